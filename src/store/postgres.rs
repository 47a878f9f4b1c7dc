//! The PostgreSQL job store: one database shared by any number of `slopedem serve` processes
//! on any number of hosts (contract scene-v1.1 §6).
//!
//! - **Claims** take the oldest queued job with `SELECT … FOR UPDATE SKIP LOCKED` and turn it
//!   into `running` in the same transaction, with a new row in `leases` (a fresh `token`, the
//!   host, the attempt) and a lease that runs out `lease` after the claim unless renewed.
//! - **Fencing.** Every write of a running job (progress batches, renewals, finish, requeue)
//!   is an `UPDATE … WHERE seq = $job AND status = 'running' AND lease_token = $token AND
//!   lease_expires_at > now()`: a worker whose lease ran out, or was taken over, writes nothing
//!   and learns it has lost the job. Tokens never repeat, so a later claim of the same job (even
//!   with the same attempt number after a clean requeue) never accepts an older worker's write.
//! - **Expiry.** A job whose lease ran out (its host died or lost the database) is put back in
//!   the queue by whichever host claims next: partial history removed, attempt counted, failed
//!   for good after [`MAX_ATTEMPTS`], cancelled if a cancel was asked for — the same rules as the
//!   SQLite store's crash recovery at start-up.
//! - **Bulk writes**: energy records, slide-flag transitions and final blocks go in as one
//!   `INSERT … SELECT FROM UNNEST($arrays)` per batch (one statement, one round trip, binary
//!   floats), inside the batch's transaction.
//!
//! Times are the database's (`now()`), so hosts' clocks do not matter.

use super::convert::{
    covered_blocks, frame, history_record, history_state_bytes, initial_columns, optional_strain,
    optional_triple, parse_id, parse_status, summary_json, to_i64, to_u32, to_u64,
};
use super::{
    BlockFlag, CancelOutcome, ClaimedJob, EnergyQuery, Finish, Frame, HistoryCoverage,
    HistoryQuery, HistoryRow, JobCursor, JobFilter, JobPage, JobProgress, JobRecord, JobStatus,
    JobStore, Lease, LeaseState, NewJob, ProgressBatch, Recovery, Requeued, SlideTransition,
    StoreError, StoreFuture, Submitted, MAX_ATTEMPTS,
};
use slopedem_solver::result::{BlockResult, EnergyRecord, HistoryRecord};
use sqlx::postgres::{PgConnectOptions, PgPoolOptions, PgRow};
use sqlx::{PgPool, Row};
use std::collections::BTreeMap;
use std::str::FromStr;
use std::time::Duration;
use uuid::Uuid;

/// The migrations in migrations/postgres/, embedded at build time.
static MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!("migrations/postgres");

/// A timestamp column as the API shows it: RFC 3339 UTC with milliseconds.
macro_rules! ts {
    ($col:literal) => {
        concat!(
            "to_char(",
            $col,
            " AT TIME ZONE 'UTC', 'YYYY-MM-DD\"T\"HH24:MI:SS.MS\"Z\"') AS ",
            $col
        )
    };
}

/// The job columns every job query selects, in the order [`job_from_row`] reads them.
macro_rules! job_cols {
    () => {
        concat!(
            "seq, id::text AS id, status, label, scene_hash, solver_version, attempts, cancel_requested, \
             error, outcome, progress_trial, progress_step, progress_time, progress_kinetic, \
             progress_bracket_lo, progress_bracket_hi, ",
            ts!("created_at"),
            ", ",
            ts!("started_at"),
            ", ",
            ts!("finished_at")
        )
    };
}

/// The fence of every write by a worker: its lease is current and has not run out.
/// `$1` is the job's key, `$2` the lease token.
const FENCE: &str =
    "seq = $1 AND status = 'running' AND lease_token = $2 AND lease_expires_at > now()";

/// How the PostgreSQL store behaves.
#[derive(Debug, Clone)]
pub struct PgOptions {
    /// How long a claim holds without renewal (`--lease-seconds`).
    pub lease: Duration,
    /// Names this process in the lease records (`--host-id`).
    pub host: String,
    /// Pool size.
    pub max_connections: u32,
}

impl Default for PgOptions {
    fn default() -> Self {
        PgOptions {
            lease: Duration::from_secs(30),
            host: default_host_id(),
            max_connections: 8,
        }
    }
}

/// `<hostname>-<pid>`: unique among the processes sharing a database.
pub fn default_host_id() -> String {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "host".to_string());
    format!("{host}-{}", std::process::id())
}

/// True when `db` names a PostgreSQL database (`postgres://…` or `postgresql://…`).
pub fn is_postgres_url(db: &str) -> bool {
    db.starts_with("postgres://") || db.starts_with("postgresql://")
}

/// A job store in a PostgreSQL database.
#[derive(Debug, Clone)]
pub struct PgStore {
    pool: PgPool,
    lease_seconds: f64,
    host: String,
}

type Tx = sqlx::Transaction<'static, sqlx::Postgres>;

impl PgStore {
    /// Connects to `url` and applies the migrations (concurrent starts are serialised by the
    /// migrator's advisory lock).
    pub async fn open(url: &str, options: PgOptions) -> Result<PgStore, StoreError> {
        let connect = PgConnectOptions::from_str(url)?
            .application_name("slopedem")
            // A fenced write must not wait on a stuck lock for longer than a lease or so.
            .options([("lock_timeout", "10s")]);
        let pool = PgPoolOptions::new()
            .max_connections(options.max_connections.max(2))
            .min_connections(1)
            .acquire_timeout(Duration::from_secs(10))
            .connect_with(connect)
            .await?;
        MIGRATOR.run(&pool).await?;
        Ok(PgStore {
            pool,
            lease_seconds: options.lease.as_secs_f64().max(0.001),
            host: options.host,
        })
    }

    /// The pool, for tests and benchmarks that inspect the lease records.
    pub fn pool(&self) -> &PgPool {
        &self.pool
    }

    async fn job_by_id(&self, id: Uuid) -> Result<Option<JobRecord>, StoreError> {
        let row = sqlx::query(concat!(
            "SELECT ",
            job_cols!(),
            " FROM jobs WHERE id = $1::uuid"
        ))
        .bind(id.to_string())
        .fetch_optional(&self.pool)
        .await?;
        row.as_ref().map(job_from_row).transpose()
    }

    async fn job_key(&self, id: Uuid) -> Result<Option<i64>, StoreError> {
        Ok(
            sqlx::query_scalar::<_, i64>("SELECT seq FROM jobs WHERE id = $1::uuid")
                .bind(id.to_string())
                .fetch_optional(&self.pool)
                .await?,
        )
    }

    async fn do_submit(&self, job: NewJob) -> Result<Submitted, StoreError> {
        let row = sqlx::query(concat!(
            "INSERT INTO jobs (id, label, scene, scene_hash, body_hash, idempotency_key, solver_version, block_ids) ",
            "VALUES ($1::uuid, $2, $3, $4, $5, $6, $7, $8) ON CONFLICT (idempotency_key) DO NOTHING RETURNING ",
            job_cols!()
        ))
        .bind(job.id.to_string())
        .bind(&job.label)
        .bind(&job.scene)
        .bind(&job.scene_hash)
        .bind(&job.body_hash)
        .bind(job.idempotency_key.as_deref())
        .bind(&job.solver_version)
        .bind(job.block_ids.as_deref())
        .fetch_optional(&self.pool)
        .await?;
        if let Some(row) = row {
            return Ok(Submitted::Created(job_from_row(&row)?));
        }
        let row = sqlx::query(concat!(
            "SELECT body_hash, ",
            job_cols!(),
            " FROM jobs WHERE idempotency_key = $1"
        ))
        .bind(job.idempotency_key.as_deref())
        .fetch_one(&self.pool)
        .await?;
        let body_hash: String = row.try_get("body_hash")?;
        let existing = job_from_row(&row)?;
        Ok(if body_hash == job.body_hash {
            Submitted::Existing(existing)
        } else {
            Submitted::KeyConflict {
                existing: existing.id,
            }
        })
    }

    async fn do_list(&self, filter: JobFilter) -> Result<JobPage, StoreError> {
        let statuses: Vec<String> = filter
            .statuses
            .iter()
            .map(|s| s.as_str().to_string())
            .collect();
        let limit = i64::from(filter.limit.max(1));
        let rows = sqlx::query(concat!(
            "SELECT ",
            job_cols!(),
            " FROM jobs WHERE ($1::bigint IS NULL OR seq < $1) ",
            "AND (cardinality($2::text[]) = 0 OR status = ANY($2)) ORDER BY seq DESC LIMIT $3"
        ))
        .bind(filter.after.map(|c| c.0))
        .bind(&statuses)
        .bind(limit + 1)
        .fetch_all(&self.pool)
        .await?;
        let mut jobs = Vec::with_capacity(rows.len());
        let mut keys = Vec::with_capacity(rows.len());
        for row in &rows {
            keys.push(row.try_get::<i64, _>("seq")?);
            jobs.push(job_from_row(row)?);
        }
        let next = if jobs.len() as i64 > limit {
            jobs.truncate(limit as usize);
            Some(JobCursor(keys[limit as usize - 1]))
        } else {
            None
        };
        Ok(JobPage { jobs, next })
    }

    async fn do_cancel(&self, id: Uuid) -> Result<CancelOutcome, StoreError> {
        // A queued job ends at once; a running one is flagged, and whichever host runs it
        // sees the flag at its next write or renewal (or its reaper does, if it died).
        let row = sqlx::query(concat!(
            "UPDATE jobs SET ",
            "status = CASE status WHEN 'queued' THEN 'cancelled' ELSE status END, ",
            "error = CASE status WHEN 'queued' THEN 'cancelled by request before it started' ELSE error END, ",
            "finished_at = CASE status WHEN 'queued' THEN now() ELSE finished_at END, ",
            "cancel_requested = true ",
            "WHERE id = $1::uuid AND status IN ('queued', 'running') RETURNING ",
            job_cols!()
        ))
        .bind(id.to_string())
        .fetch_optional(&self.pool)
        .await?;
        match row {
            Some(row) => {
                let job = job_from_row(&row)?;
                Ok(if job.status == JobStatus::Cancelled {
                    CancelOutcome::Cancelled(job)
                } else {
                    CancelOutcome::Requested(job)
                })
            }
            None => Ok(match self.job_by_id(id).await? {
                None => CancelOutcome::NotFound,
                Some(job) => CancelOutcome::AlreadyFinished(job),
            }),
        }
    }

    /// Puts every running job whose lease has run out back in the queue (or ends it), with
    /// its partial history removed, in one transaction. Rows another host is reaping right
    /// now are skipped.
    async fn reap_expired(&self) -> Result<Recovery, StoreError> {
        let mut tx = self.pool.begin().await?;
        let rows = sqlx::query(
            "WITH expired AS ( \
                 SELECT seq, lease_token FROM jobs \
                 WHERE status = 'running' AND lease_expires_at <= now() \
                 ORDER BY seq FOR UPDATE SKIP LOCKED), \
             upd AS ( \
                 UPDATE jobs j SET \
                   status = CASE WHEN j.cancel_requested THEN 'cancelled' \
                     WHEN j.attempts >= $1 THEN 'failed' ELSE 'queued' END, \
                   error = CASE WHEN j.cancel_requested THEN 'cancelled by request' \
                     WHEN j.attempts >= $1 THEN 'its host stopped renewing the lease (died or lost the database) ' \
                       || j.attempts || ' times; not retried' \
                     ELSE 'its host stopped renewing the lease (died or lost the database); requeued' END, \
                   finished_at = CASE WHEN j.cancel_requested OR j.attempts >= $1 THEN now() ELSE NULL END, \
                   lease_token = NULL, lease_host = NULL, lease_expires_at = NULL \
                 FROM expired e WHERE j.seq = e.seq \
                 RETURNING j.seq, j.id::text AS id, j.status, e.lease_token), \
             ended AS ( \
                 UPDATE leases SET ended_at = now(), end_reason = 'expired' \
                 WHERE token IN (SELECT lease_token FROM upd)) \
             SELECT seq, id, status FROM upd ORDER BY seq",
        )
        .bind(i64::from(MAX_ATTEMPTS))
        .fetch_all(&mut *tx)
        .await?;
        let mut recovery = Recovery::default();
        let mut cleared = Vec::new();
        for row in &rows {
            let id = parse_id(&row.try_get::<String, _>("id")?)?;
            if parse_status(&row.try_get::<String, _>("status")?)? == JobStatus::Queued {
                cleared.push(row.try_get::<i64, _>("seq")?);
                recovery.requeued.push(id);
            } else {
                recovery.failed.push(id);
            }
        }
        if !cleared.is_empty() {
            clear_history(&mut tx, &cleared).await?;
        }
        tx.commit().await?;
        if !rows.is_empty() {
            tracing::warn!(requeued = ?recovery.requeued, failed = ?recovery.failed, "leases ran out");
        }
        Ok(recovery)
    }

    async fn do_claim(&self) -> Result<Option<ClaimedJob>, StoreError> {
        self.reap_expired().await?;
        let mut tx = self.pool.begin().await?;
        let key: Option<i64> = sqlx::query_scalar(
            "SELECT seq FROM jobs WHERE status = 'queued' ORDER BY seq LIMIT 1 FOR UPDATE SKIP LOCKED",
        )
        .fetch_optional(&mut *tx)
        .await?;
        let Some(key) = key else {
            tx.rollback().await?;
            return Ok(None);
        };
        let token: i64 = sqlx::query_scalar(
            "INSERT INTO leases (job, attempt, host, claimed_at, expires_at) \
             SELECT seq, attempts + 1, $2, now(), now() + $3 * interval '1 second' FROM jobs WHERE seq = $1 \
             RETURNING token",
        )
        .bind(key)
        .bind(&self.host)
        .bind(self.lease_seconds)
        .fetch_one(&mut *tx)
        .await?;
        let row = sqlx::query(
            "UPDATE jobs SET status = 'running', attempts = attempts + 1, started_at = now(), \
             finished_at = NULL, error = NULL, outcome = NULL, \
             progress_trial = 0, progress_step = 0, progress_time = 0.0, progress_kinetic = 0.0, \
             progress_bracket_lo = NULL, progress_bracket_hi = NULL, \
             lease_token = $2, lease_host = $3, lease_expires_at = now() + $4 * interval '1 second' \
             WHERE seq = $1 RETURNING id::text AS id, attempts, scene",
        )
        .bind(key)
        .bind(token)
        .bind(&self.host)
        .bind(self.lease_seconds)
        .fetch_one(&mut *tx)
        .await?;
        tx.commit().await?;
        Ok(Some(ClaimedJob {
            lease: Lease {
                id: parse_id(&row.try_get::<String, _>("id")?)?,
                key,
                attempt: to_u32(row.try_get("attempts")?, "attempts")?,
                token,
            },
            scene: row.try_get("scene")?,
        }))
    }

    /// Extends the lease (and records the write in `leases`) under the fence; None when the
    /// lease is no longer this worker's.
    async fn renew_in(
        &self,
        tx: &mut Tx,
        lease: &Lease,
        progress: Option<&JobProgress>,
    ) -> Result<Option<bool>, StoreError> {
        let cancel: Option<bool> = match progress {
            None => {
                sqlx::query_scalar(sqlx::AssertSqlSafe(format!(
                    "UPDATE jobs SET lease_expires_at = now() + $3 * interval '1 second' \
                     WHERE {FENCE} RETURNING cancel_requested"
                )))
                .bind(lease.key)
                .bind(lease.token)
                .bind(self.lease_seconds)
                .fetch_optional(&mut **tx)
                .await?
            }
            Some(p) => {
                sqlx::query_scalar(sqlx::AssertSqlSafe(format!(
                    "UPDATE jobs SET lease_expires_at = now() + $3 * interval '1 second', \
                     progress_trial = $4, progress_step = $5, progress_time = $6, progress_kinetic = $7, \
                     progress_bracket_lo = $8, progress_bracket_hi = $9 \
                     WHERE {FENCE} RETURNING cancel_requested"
                )))
                .bind(lease.key)
                .bind(lease.token)
                .bind(self.lease_seconds)
                .bind(i64::from(p.trial))
                .bind(to_i64(p.step, "progress.step")?)
                .bind(p.time)
                .bind(p.kinetic)
                .bind(p.bracket.map(|b| b[0]))
                .bind(p.bracket.map(|b| b[1]))
                .fetch_optional(&mut **tx)
                .await?
            }
        };
        if cancel.is_some() {
            sqlx::query(
                "UPDATE leases SET expires_at = now() + $2 * interval '1 second', last_write_at = now() \
                 WHERE token = $1",
            )
            .bind(lease.token)
            .bind(self.lease_seconds)
            .execute(&mut **tx)
            .await?;
        }
        Ok(cancel)
    }

    async fn do_renew(&self, lease: &Lease) -> Result<LeaseState, StoreError> {
        let mut tx = self.pool.begin().await?;
        let Some(cancel_requested) = self.renew_in(&mut tx, lease, None).await? else {
            tx.rollback().await?;
            return Ok(LeaseState::Lost);
        };
        tx.commit().await?;
        Ok(LeaseState::Held { cancel_requested })
    }

    async fn do_record(
        &self,
        lease: &Lease,
        batch: &ProgressBatch,
    ) -> Result<LeaseState, StoreError> {
        let mut tx = self.pool.begin().await?;
        let Some(cancel_requested) = self.renew_in(&mut tx, lease, Some(&batch.progress)).await?
        else {
            tx.rollback().await?;
            return Ok(LeaseState::Lost);
        };
        insert_energy(&mut tx, lease.key, &batch.energy).await?;
        insert_slide_flags(&mut tx, lease.key, &batch.slide_flags).await?;
        if let Some(c) = &batch.history_coverage {
            insert_coverage(&mut tx, lease.key, c).await?;
        }
        insert_history(&mut tx, lease.key, &batch.history).await?;
        if let Some(doc) = &batch.geometry {
            sqlx::query(
                "INSERT INTO geometry (job, document) VALUES ($1, $2) \
                 ON CONFLICT (job) DO UPDATE SET document = excluded.document",
            )
            .bind(lease.key)
            .bind(&**doc)
            .execute(&mut *tx)
            .await?;
        }
        tx.commit().await?;
        Ok(LeaseState::Held { cancel_requested })
    }

    /// Ends the lease record of an attempt.
    async fn end_lease(tx: &mut Tx, lease: &Lease, reason: &str) -> Result<(), StoreError> {
        sqlx::query(
            "UPDATE leases SET ended_at = now(), last_write_at = now(), end_reason = $2 WHERE token = $1",
        )
        .bind(lease.token)
        .bind(reason)
        .execute(&mut **tx)
        .await?;
        Ok(())
    }

    async fn do_finish(
        &self,
        lease: &Lease,
        how: Finish<'_>,
    ) -> Result<Option<JobStatus>, StoreError> {
        // Serialised before the transaction takes the job's row lock (issue 19, item 1).
        let texts = match how {
            Finish::Done(doc) => Some(summary_json(doc)?),
            _ => None,
        };
        let mut tx = self.pool.begin().await?;
        let status: Option<String> = match how {
            Finish::Done(doc) => {
                sqlx::query_scalar(sqlx::AssertSqlSafe(format!(
                    "UPDATE jobs SET \
                     status = CASE WHEN cancel_requested THEN 'cancelled' ELSE 'done' END, \
                     outcome = CASE WHEN cancel_requested THEN NULL ELSE $3 END, \
                     error = CASE WHEN cancel_requested THEN 'cancelled by request' ELSE NULL END, \
                     progress_step = CASE WHEN cancel_requested THEN progress_step ELSE $4 END, \
                     progress_time = CASE WHEN cancel_requested THEN progress_time ELSE $5 END, \
                     finished_at = now(), lease_token = NULL, lease_host = NULL, lease_expires_at = NULL \
                     WHERE {FENCE} RETURNING status"
                )))
                .bind(lease.key)
                .bind(lease.token)
                .bind(doc.outcome.as_str())
                .bind(to_i64(doc.steps, "steps")?)
                .bind(doc.time)
                .fetch_optional(&mut *tx)
                .await?
            }
            Finish::Failed(reason) | Finish::Cancelled(reason) => {
                let status = if matches!(how, Finish::Failed(_)) {
                    "failed"
                } else {
                    "cancelled"
                };
                sqlx::query_scalar(sqlx::AssertSqlSafe(format!(
                    "UPDATE jobs SET status = $3, error = $4, finished_at = now(), \
                     lease_token = NULL, lease_host = NULL, lease_expires_at = NULL \
                     WHERE {FENCE} RETURNING status"
                )))
                .bind(lease.key)
                .bind(lease.token)
                .bind(status)
                .bind(reason)
                .fetch_optional(&mut *tx)
                .await?
            }
        };
        let Some(status) = status else {
            tx.rollback().await?;
            return Ok(None);
        };
        let status = parse_status(&status)?;
        if let (JobStatus::Done, Finish::Done(doc), Some(summary)) = (status, how, texts) {
            insert_blocks(&mut tx, lease.key, &doc.blocks).await?;
            sqlx::query(
                "INSERT INTO results (job, outcome, stop_reason, steps, summary) \
                 VALUES ($1, $2, $3, $4, $5)",
            )
            .bind(lease.key)
            .bind(doc.outcome.as_str())
            .bind(&doc.stop_reason)
            .bind(to_i64(doc.steps, "steps")?)
            .bind(summary)
            .execute(&mut *tx)
            .await?;
        }
        Self::end_lease(&mut tx, lease, status.as_str()).await?;
        tx.commit().await?;
        Ok(Some(status))
    }

    async fn do_requeue(
        &self,
        lease: &Lease,
        counts: bool,
        reason: &str,
    ) -> Result<Requeued, StoreError> {
        let mut tx = self.pool.begin().await?;
        let status: Option<String> = sqlx::query_scalar(sqlx::AssertSqlSafe(format!(
            "UPDATE jobs SET \
             status = CASE WHEN cancel_requested THEN 'cancelled' \
               WHEN $3 AND attempts >= $4 THEN 'failed' ELSE 'queued' END, \
             error = CASE WHEN cancel_requested THEN 'cancelled by request' \
               WHEN $3 AND attempts >= $4 THEN $5 || ' (attempt ' || attempts || ' of ' || $4 || ', not retried)' \
               ELSE $5 END, \
             finished_at = CASE WHEN cancel_requested OR ($3 AND attempts >= $4) THEN now() ELSE NULL END, \
             attempts = CASE WHEN $3 THEN attempts ELSE attempts - 1 END, \
             lease_token = NULL, lease_host = NULL, lease_expires_at = NULL \
             WHERE {FENCE} RETURNING status"
        )))
        .bind(lease.key)
        .bind(lease.token)
        .bind(counts)
        .bind(i64::from(MAX_ATTEMPTS))
        .bind(reason)
        .fetch_optional(&mut *tx)
        .await?;
        let Some(status) = status else {
            tx.rollback().await?;
            return Ok(Requeued::Lost);
        };
        let status = parse_status(&status)?;
        if status == JobStatus::Queued {
            clear_history(&mut tx, &[lease.key]).await?;
        }
        Self::end_lease(
            &mut tx,
            lease,
            if status == JobStatus::Queued {
                "requeued"
            } else {
                status.as_str()
            },
        )
        .await?;
        tx.commit().await?;
        Ok(if status == JobStatus::Queued {
            Requeued::Queued
        } else {
            Requeued::Failed
        })
    }

    async fn do_energy(&self, id: Uuid, q: EnergyQuery) -> Result<Vec<EnergyRecord>, StoreError> {
        let to_step = match q.to_step {
            Some(s) => to_i64(s, "to_step")?,
            None => i64::MAX,
        };
        let rows: Vec<(i64, f64, f64, f64, i64)> = sqlx::query_as(
            "SELECT step, time, kinetic, kinetic_nonsliding, sliding_blocks FROM energy \
             WHERE job = (SELECT seq FROM jobs WHERE id = $1::uuid) AND trial = $2 AND step >= $3 AND step <= $4 \
             ORDER BY step LIMIT $5",
        )
        .bind(id.to_string())
        .bind(i64::from(q.trial))
        .bind(to_i64(q.from_step, "from_step")?)
        .bind(to_step)
        .bind(i64::from(q.limit))
        .fetch_all(&self.pool)
        .await?;
        rows.into_iter()
            .map(|(step, time, kinetic, kinetic_nonsliding, sliding)| {
                Ok(EnergyRecord {
                    step: to_u64(step, "step")?,
                    time,
                    kinetic,
                    kinetic_nonsliding,
                    sliding_blocks: to_u32(sliding, "sliding_blocks")?,
                })
            })
            .collect()
    }

    async fn do_coverage(&self, id: Uuid) -> Result<Option<HistoryCoverage>, StoreError> {
        let Some(key) = self.job_key(id).await? else {
            return Ok(None);
        };
        let all: Option<bool> =
            sqlx::query_scalar("SELECT all_blocks FROM history_coverage WHERE job = $1")
                .bind(key)
                .fetch_optional(&self.pool)
                .await?;
        let Some(all) = all else { return Ok(None) };
        let rows: Vec<(i64, String, bool)> = sqlx::query_as(
            "SELECT block_index, block_id, fixed FROM history_blocks WHERE job = $1 ORDER BY block_index",
        )
        .bind(key)
        .fetch_all(&self.pool)
        .await?;
        Ok(Some(HistoryCoverage {
            all,
            blocks: covered_blocks(rows)?,
        }))
    }

    async fn do_history_block(
        &self,
        id: Uuid,
        block: &str,
    ) -> Result<Option<Option<u32>>, StoreError> {
        let Some(key) = self.job_key(id).await? else {
            return Ok(None);
        };
        let stored: Option<(Option<i64>,)> = sqlx::query_as(
            "SELECT (SELECT block_index FROM history_blocks WHERE job = $1 AND block_id = $2) \
             FROM history_coverage WHERE job = $1",
        )
        .bind(key)
        .bind(block)
        .fetch_optional(&self.pool)
        .await?;
        stored
            .map(|(index,)| index.map(|i| to_u32(i, "block_index")).transpose())
            .transpose()
    }

    async fn do_history(
        &self,
        id: Uuid,
        q: HistoryQuery,
    ) -> Result<Vec<HistoryRecord>, StoreError> {
        let to_step = match q.to_step {
            Some(s) => to_i64(s, "to_step")?,
            None => i64::MAX,
        };
        let rows: Vec<(i64, f64, Vec<u8>)> = sqlx::query_as(
            "SELECT step, time, state FROM histories \
             WHERE job = (SELECT seq FROM jobs WHERE id = $1::uuid) AND trial = $2 AND block_index = $3 \
             AND step >= $4 AND step <= $5 ORDER BY step LIMIT $6",
        )
        .bind(id.to_string())
        .bind(i64::from(q.trial))
        .bind(i64::from(q.block_index))
        .bind(to_i64(q.from_step, "from_step")?)
        .bind(to_step)
        .bind(i64::from(q.limit))
        .fetch_all(&self.pool)
        .await?;
        rows.iter()
            .map(|(step, time, state)| history_record(*step, *time, state))
            .collect()
    }

    async fn do_frame(&self, id: Uuid, trial: u32, step: u64) -> Result<Option<Frame>, StoreError> {
        let Some(key) = self.job_key(id).await? else {
            return Ok(None);
        };
        let at: Option<i64> = sqlx::query_scalar(
            "SELECT MAX(step) FROM histories WHERE job = $1 AND trial = $2 AND step <= $3",
        )
        .bind(key)
        .bind(i64::from(trial))
        .bind(to_i64(step, "step")?)
        .fetch_one(&self.pool)
        .await?;
        let Some(at) = at else { return Ok(None) };
        let rows: Vec<(i64, f64, Vec<u8>)> = sqlx::query_as(
            "SELECT block_index, time, state FROM histories \
             WHERE job = $1 AND trial = $2 AND step = $3 ORDER BY block_index",
        )
        .bind(key)
        .bind(i64::from(trial))
        .bind(at)
        .fetch_all(&self.pool)
        .await?;
        frame(at, &rows).map(Some)
    }

    async fn do_blocks(&self, id: Uuid) -> Result<Vec<BlockResult>, StoreError> {
        let rows = sqlx::query(
            "SELECT block_id, fixed, sliding, first_sliding_step, dx, dy, dz, rx, ry, rz, vx, vy, vz, wx, wy, wz, \
             idx, idy, idz, irx, iry, irz, exx, eyy, ezz, eyz, exz, exy FROM blocks WHERE job = (SELECT seq FROM jobs WHERE id = $1::uuid) ORDER BY block_index",
        )
        .bind(id.to_string())
        .fetch_all(&self.pool)
        .await?;
        rows.iter()
            .map(|r| {
                let v = |a: &str, b: &str, c: &str| -> Result<[f64; 3], StoreError> {
                    Ok([r.try_get(a)?, r.try_get(b)?, r.try_get(c)?])
                };
                let o = |a: &str, b: &str, c: &str| -> Result<Option<[f64; 3]>, StoreError> {
                    Ok(optional_triple(r.try_get(a)?, r.try_get(b)?, r.try_get(c)?))
                };
                Ok(BlockResult {
                    id: r.try_get("block_id")?,
                    fixed: r.try_get("fixed")?,
                    sliding: r.try_get("sliding")?,
                    first_sliding_step: r
                        .try_get::<Option<i64>, _>("first_sliding_step")?
                        .map(|s| to_u64(s, "first_sliding_step"))
                        .transpose()?,
                    displacement: v("dx", "dy", "dz")?,
                    rotation: v("rx", "ry", "rz")?,
                    velocity: v("vx", "vy", "vz")?,
                    angular_velocity: v("wx", "wy", "wz")?,
                    initial_displacement: o("idx", "idy", "idz")?,
                    initial_rotation: o("irx", "iry", "irz")?,
                    strain: optional_strain([
                        r.try_get("exx")?,
                        r.try_get("eyy")?,
                        r.try_get("ezz")?,
                        r.try_get("eyz")?,
                        r.try_get("exz")?,
                        r.try_get("exy")?,
                    ]),
                })
            })
            .collect()
    }

    async fn do_slides(
        &self,
        id: Uuid,
        trial: u32,
        step: u64,
        scene_blocks: &[String],
    ) -> Result<Vec<BlockFlag>, StoreError> {
        let Some(key) = self.job_key(id).await? else {
            return Ok(Vec::new());
        };
        let mut flags: BTreeMap<u32, BlockFlag> = BTreeMap::new();
        let finals = sqlx::query(
            "SELECT block_index, block_id FROM blocks WHERE job = $1 ORDER BY block_index",
        )
        .bind(key)
        .fetch_all(&self.pool)
        .await?;
        let unflagged = |index: u32, id: String| BlockFlag {
            index,
            id,
            sliding: false,
            since_step: None,
        };
        if finals.is_empty() {
            for (i, id) in scene_blocks.iter().enumerate() {
                let index =
                    u32::try_from(i).map_err(|_| StoreError::OutOfRange("block index".into()))?;
                flags.insert(index, unflagged(index, id.clone()));
            }
        } else {
            for r in &finals {
                let index = to_u32(r.try_get("block_index")?, "block_index")?;
                flags.insert(index, unflagged(index, r.try_get("block_id")?));
            }
        }
        let step = to_i64(step, "step")?;
        // The last transition at or before `step` of every block.
        let rows = sqlx::query(
            "SELECT DISTINCT ON (block_index) block_index, block_id, sliding, step FROM slide_flags \
             WHERE job = $1 AND trial = $2 AND step <= $3 ORDER BY block_index, step DESC",
        )
        .bind(key)
        .bind(i64::from(trial))
        .bind(step)
        .fetch_all(&self.pool)
        .await?;
        for r in &rows {
            let index = to_u32(r.try_get("block_index")?, "block_index")?;
            flags.insert(
                index,
                BlockFlag {
                    index,
                    id: r.try_get("block_id")?,
                    sliding: r.try_get("sliding")?,
                    since_step: Some(to_u64(r.try_get("step")?, "step")?),
                },
            );
        }
        // Blocks that changed only after `step` are known and not sliding yet.
        let later = sqlx::query(
            "SELECT block_index, MIN(block_id) AS block_id FROM slide_flags \
             WHERE job = $1 AND trial = $2 AND step > $3 GROUP BY block_index",
        )
        .bind(key)
        .bind(i64::from(trial))
        .bind(step)
        .fetch_all(&self.pool)
        .await?;
        for r in &later {
            let index = to_u32(r.try_get("block_index")?, "block_index")?;
            let id: String = r.try_get("block_id")?;
            flags.entry(index).or_insert_with(|| unflagged(index, id));
        }
        Ok(flags.into_values().collect())
    }

    async fn do_summary(&self, id: Uuid) -> Result<Option<String>, StoreError> {
        let sql =
            "SELECT summary FROM results WHERE job = (SELECT seq FROM jobs WHERE id = $1::uuid)";
        Ok(sqlx::query_scalar(sql)
            .bind(id.to_string())
            .fetch_optional(&self.pool)
            .await?)
    }
}

impl JobStore for PgStore {
    fn ping(&self) -> StoreFuture<'_, ()> {
        Box::pin(async move {
            sqlx::query("SELECT 1").execute(&self.pool).await?;
            Ok(())
        })
    }

    fn submit(&self, job: NewJob) -> StoreFuture<'_, Submitted> {
        Box::pin(self.do_submit(job))
    }

    fn job(&self, id: Uuid) -> StoreFuture<'_, Option<JobRecord>> {
        Box::pin(self.job_by_id(id))
    }

    fn scene(&self, id: Uuid) -> StoreFuture<'_, Option<String>> {
        Box::pin(async move {
            Ok(
                sqlx::query_scalar("SELECT scene FROM jobs WHERE id = $1::uuid")
                    .bind(id.to_string())
                    .fetch_optional(&self.pool)
                    .await?,
            )
        })
    }

    fn block_ids(&self, id: Uuid) -> StoreFuture<'_, Option<String>> {
        Box::pin(async move {
            let v: Option<Option<String>> =
                sqlx::query_scalar("SELECT block_ids FROM jobs WHERE id = $1::uuid")
                    .bind(id.to_string())
                    .fetch_optional(&self.pool)
                    .await?;
            Ok(v.flatten())
        })
    }

    fn list_jobs(&self, filter: JobFilter) -> StoreFuture<'_, JobPage> {
        Box::pin(self.do_list(filter))
    }

    fn request_cancel(&self, id: Uuid) -> StoreFuture<'_, CancelOutcome> {
        Box::pin(self.do_cancel(id))
    }

    fn claim_next(&self) -> StoreFuture<'_, Option<ClaimedJob>> {
        Box::pin(self.do_claim())
    }

    fn lease_duration(&self) -> Option<Duration> {
        Some(Duration::from_secs_f64(self.lease_seconds))
    }

    fn renew<'a>(&'a self, lease: &'a Lease) -> StoreFuture<'a, LeaseState> {
        Box::pin(self.do_renew(lease))
    }

    fn record_progress<'a>(
        &'a self,
        lease: &'a Lease,
        batch: &'a ProgressBatch,
    ) -> StoreFuture<'a, LeaseState> {
        Box::pin(self.do_record(lease, batch))
    }

    fn finish<'a>(
        &'a self,
        lease: &'a Lease,
        how: Finish<'a>,
    ) -> StoreFuture<'a, Option<JobStatus>> {
        Box::pin(self.do_finish(lease, how))
    }

    fn requeue<'a>(
        &'a self,
        lease: &'a Lease,
        counts_as_attempt: bool,
        reason: &'a str,
    ) -> StoreFuture<'a, Requeued> {
        Box::pin(self.do_requeue(lease, counts_as_attempt, reason))
    }

    /// Several servers share the database, so start-up does not touch jobs other hosts are
    /// running: only jobs whose lease has run out are recovered (claims do the same).
    fn recover_interrupted(&self) -> StoreFuture<'_, Recovery> {
        Box::pin(self.reap_expired())
    }

    fn energy(&self, id: Uuid, query: EnergyQuery) -> StoreFuture<'_, Vec<EnergyRecord>> {
        Box::pin(self.do_energy(id, query))
    }

    fn blocks(&self, id: Uuid) -> StoreFuture<'_, Vec<BlockResult>> {
        Box::pin(self.do_blocks(id))
    }

    fn slide_flags_at<'a>(
        &'a self,
        id: Uuid,
        trial: u32,
        step: u64,
        scene_blocks: &'a [String],
    ) -> StoreFuture<'a, Vec<BlockFlag>> {
        Box::pin(self.do_slides(id, trial, step, scene_blocks))
    }

    fn result_summary(&self, id: Uuid) -> StoreFuture<'_, Option<String>> {
        Box::pin(self.do_summary(id))
    }

    fn geometry(&self, id: Uuid) -> StoreFuture<'_, Option<String>> {
        Box::pin(async move {
            Ok(sqlx::query_scalar(
                "SELECT document FROM geometry WHERE job = (SELECT seq FROM jobs WHERE id = $1::uuid)",
            )
            .bind(id.to_string())
            .fetch_optional(&self.pool)
            .await?)
        })
    }

    fn history_coverage(&self, id: Uuid) -> StoreFuture<'_, Option<HistoryCoverage>> {
        Box::pin(self.do_coverage(id))
    }

    fn history_block<'a>(
        &'a self,
        id: Uuid,
        block: &'a str,
    ) -> StoreFuture<'a, Option<Option<u32>>> {
        Box::pin(self.do_history_block(id, block))
    }

    fn history(&self, id: Uuid, query: HistoryQuery) -> StoreFuture<'_, Vec<HistoryRecord>> {
        Box::pin(self.do_history(id, query))
    }

    fn frame(&self, id: Uuid, trial: u32, step: u64) -> StoreFuture<'_, Option<Frame>> {
        Box::pin(self.do_frame(id, trial, step))
    }

    fn close(&self) -> StoreFuture<'_, ()> {
        Box::pin(async move {
            self.pool.close().await;
            Ok(())
        })
    }
}

/// Removes the partial history of the given jobs (energy, transitions, any final rows) and
/// resets their progress.
async fn clear_history(tx: &mut Tx, keys: &[i64]) -> Result<(), StoreError> {
    for sql in [
        "DELETE FROM energy WHERE job = ANY($1)",
        "DELETE FROM slide_flags WHERE job = ANY($1)",
        "DELETE FROM blocks WHERE job = ANY($1)",
        "DELETE FROM results WHERE job = ANY($1)",
        "DELETE FROM geometry WHERE job = ANY($1)",
        "DELETE FROM histories WHERE job = ANY($1)",
        "DELETE FROM history_blocks WHERE job = ANY($1)",
        "DELETE FROM history_coverage WHERE job = ANY($1)",
        "UPDATE jobs SET progress_trial = 0, progress_step = 0, progress_time = 0.0, progress_kinetic = 0.0, \
         progress_bracket_lo = NULL, progress_bracket_hi = NULL WHERE seq = ANY($1)",
    ] {
        sqlx::query(sql).bind(keys).execute(&mut **tx).await?;
    }
    Ok(())
}

/// One batch of energy records: one `INSERT … SELECT FROM UNNEST` of column arrays.
async fn insert_energy(
    tx: &mut Tx,
    key: i64,
    records: &[(u32, EnergyRecord)],
) -> Result<(), StoreError> {
    if records.is_empty() {
        return Ok(());
    }
    let n = records.len();
    let (mut trial, mut step, mut time) = (
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    );
    let (mut kinetic, mut nonsliding, mut sliding) = (
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    );
    for (t, r) in records {
        trial.push(i64::from(*t));
        step.push(to_i64(r.step, "energy.step")?);
        time.push(r.time);
        kinetic.push(r.kinetic);
        nonsliding.push(r.kinetic_nonsliding);
        sliding.push(i64::from(r.sliding_blocks));
    }
    sqlx::query(
        "INSERT INTO energy (job, trial, step, time, kinetic, kinetic_nonsliding, sliding_blocks) \
         SELECT $1, * FROM UNNEST($2::int8[], $3::int8[], $4::float8[], $5::float8[], $6::float8[], $7::int8[]) \
         ON CONFLICT (job, trial, step) DO UPDATE SET time = excluded.time, kinetic = excluded.kinetic, \
         kinetic_nonsliding = excluded.kinetic_nonsliding, sliding_blocks = excluded.sliding_blocks",
    )
    .bind(key)
    .bind(trial)
    .bind(step)
    .bind(time)
    .bind(kinetic)
    .bind(nonsliding)
    .bind(sliding)
    .execute(&mut **tx)
    .await?;
    Ok(())
}

/// What the job's history covers (once, with its first history records).
async fn insert_coverage(tx: &mut Tx, key: i64, c: &HistoryCoverage) -> Result<(), StoreError> {
    sqlx::query(
        "INSERT INTO history_coverage (job, all_blocks) VALUES ($1, $2) \
         ON CONFLICT (job) DO UPDATE SET all_blocks = excluded.all_blocks",
    )
    .bind(key)
    .bind(c.all)
    .execute(&mut **tx)
    .await?;
    let index: Vec<i64> = c.blocks.iter().map(|b| i64::from(b.index)).collect();
    let id: Vec<&str> = c.blocks.iter().map(|b| b.id.as_str()).collect();
    let fixed: Vec<bool> = c.blocks.iter().map(|b| b.fixed).collect();
    sqlx::query(
        "INSERT INTO history_blocks (job, block_index, block_id, fixed) \
         SELECT $1, * FROM UNNEST($2::int8[], $3::text[], $4::bool[]) \
         ON CONFLICT (job, block_id) DO UPDATE SET block_index = excluded.block_index, \
         fixed = excluded.fixed",
    )
    .bind(key)
    .bind(index)
    .bind(id)
    .bind(fixed)
    .execute(&mut **tx)
    .await?;
    Ok(())
}

/// One batch of history records, as one UNNEST insert.
async fn insert_history(tx: &mut Tx, key: i64, rows: &[HistoryRow]) -> Result<(), StoreError> {
    if rows.is_empty() {
        return Ok(());
    }
    let n = rows.len();
    let (mut trial, mut index, mut step) = (
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    );
    let (mut time, mut state) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for r in rows {
        trial.push(i64::from(r.trial));
        index.push(i64::from(r.block_index));
        step.push(to_i64(r.record.step, "histories.step")?);
        time.push(r.record.time);
        state.push(history_state_bytes(&r.record));
    }
    sqlx::query(
        "INSERT INTO histories (job, trial, block_index, step, time, state) \
         SELECT $1, * FROM UNNEST($2::int8[], $3::int8[], $4::int8[], $5::float8[], $6::bytea[]) \
         ON CONFLICT (job, trial, step, block_index) DO UPDATE SET time = excluded.time, \
         state = excluded.state",
    )
    .bind(key)
    .bind(trial)
    .bind(index)
    .bind(step)
    .bind(time)
    .bind(state)
    .execute(&mut **tx)
    .await?;
    Ok(())
}

/// One batch of slide-flag transitions, as one UNNEST insert.
async fn insert_slide_flags(
    tx: &mut Tx,
    key: i64,
    flags: &[SlideTransition],
) -> Result<(), StoreError> {
    if flags.is_empty() {
        return Ok(());
    }
    let mut trial = Vec::with_capacity(flags.len());
    let mut index = Vec::with_capacity(flags.len());
    let mut step = Vec::with_capacity(flags.len());
    let mut id = Vec::with_capacity(flags.len());
    let mut sliding = Vec::with_capacity(flags.len());
    for f in flags {
        trial.push(i64::from(f.trial));
        index.push(i64::from(f.block_index));
        step.push(to_i64(f.step, "slide_flags.step")?);
        id.push(f.block_id.as_str());
        sliding.push(f.sliding);
    }
    sqlx::query(
        "INSERT INTO slide_flags (job, trial, block_index, step, block_id, sliding) \
         SELECT $1, * FROM UNNEST($2::int8[], $3::int8[], $4::int8[], $5::text[], $6::bool[]) \
         ON CONFLICT (job, trial, block_index, step) DO UPDATE SET sliding = excluded.sliding, \
         block_id = excluded.block_id",
    )
    .bind(key)
    .bind(trial)
    .bind(index)
    .bind(step)
    .bind(id)
    .bind(sliding)
    .execute(&mut **tx)
    .await?;
    Ok(())
}

/// The final blocks of a done job, as one UNNEST insert per 50,000 blocks.
async fn insert_blocks(tx: &mut Tx, key: i64, blocks: &[BlockResult]) -> Result<(), StoreError> {
    const CHUNK: usize = 50_000;
    for (c, chunk) in blocks.chunks(CHUNK).enumerate() {
        let base = c * CHUNK;
        let mut index = Vec::with_capacity(chunk.len());
        let mut id = Vec::with_capacity(chunk.len());
        let mut fixed = Vec::with_capacity(chunk.len());
        let mut sliding = Vec::with_capacity(chunk.len());
        let mut first = Vec::with_capacity(chunk.len());
        let mut cols: [Vec<f64>; 12] = std::array::from_fn(|_| Vec::with_capacity(chunk.len()));
        let mut start: [Vec<Option<f64>>; 12] =
            std::array::from_fn(|_| Vec::with_capacity(chunk.len()));
        for (i, b) in chunk.iter().enumerate() {
            index.push(
                i64::try_from(base + i)
                    .map_err(|_| StoreError::OutOfRange("block index".into()))?,
            );
            id.push(b.id.as_str());
            fixed.push(b.fixed);
            sliding.push(b.sliding);
            first.push(
                b.first_sliding_step
                    .map(|s| to_i64(s, "first_sliding_step"))
                    .transpose()?,
            );
            let values = b
                .displacement
                .iter()
                .chain(&b.rotation)
                .chain(&b.velocity)
                .chain(&b.angular_velocity);
            for (col, x) in cols.iter_mut().zip(values) {
                col.push(*x);
            }
            for (col, x) in start.iter_mut().zip(initial_columns(b)) {
                col.push(x);
            }
        }
        let mut q = sqlx::query(
            "INSERT INTO blocks (job, block_index, block_id, fixed, sliding, first_sliding_step, \
             dx, dy, dz, rx, ry, rz, vx, vy, vz, wx, wy, wz, idx, idy, idz, irx, iry, irz, \
             exx, eyy, ezz, eyz, exz, exy) \
             SELECT $1, * FROM UNNEST($2::int8[], $3::text[], $4::bool[], $5::bool[], $6::int8[], \
             $7::float8[], $8::float8[], $9::float8[], $10::float8[], $11::float8[], $12::float8[], \
             $13::float8[], $14::float8[], $15::float8[], $16::float8[], $17::float8[], $18::float8[], \
             $19::float8[], $20::float8[], $21::float8[], $22::float8[], $23::float8[], $24::float8[], \
             $25::float8[], $26::float8[], $27::float8[], $28::float8[], $29::float8[], $30::float8[])",
        )
        .bind(key)
        .bind(index)
        .bind(id)
        .bind(fixed)
        .bind(sliding)
        .bind(first);
        for col in cols {
            q = q.bind(col);
        }
        for col in start {
            q = q.bind(col);
        }
        q.execute(&mut **tx).await?;
    }
    Ok(())
}

fn job_from_row(r: &PgRow) -> Result<JobRecord, StoreError> {
    Ok(JobRecord {
        id: parse_id(&r.try_get::<String, _>("id")?)?,
        status: parse_status(&r.try_get::<String, _>("status")?)?,
        label: r.try_get("label")?,
        scene_hash: r.try_get("scene_hash")?,
        solver_version: r.try_get("solver_version")?,
        attempts: to_u32(r.try_get("attempts")?, "attempts")?,
        cancel_requested: r.try_get("cancel_requested")?,
        error: r.try_get("error")?,
        outcome: r.try_get("outcome")?,
        progress: JobProgress {
            trial: to_u32(r.try_get("progress_trial")?, "progress_trial")?,
            step: to_u64(r.try_get("progress_step")?, "progress_step")?,
            time: r.try_get("progress_time")?,
            kinetic: r.try_get("progress_kinetic")?,
            bracket: match (
                r.try_get("progress_bracket_lo")?,
                r.try_get("progress_bracket_hi")?,
            ) {
                (Some(lo), Some(hi)) => Some([lo, hi]),
                _ => None,
            },
        },
        created_at: r.try_get("created_at")?,
        started_at: r.try_get("started_at")?,
        finished_at: r.try_get("finished_at")?,
    })
}
