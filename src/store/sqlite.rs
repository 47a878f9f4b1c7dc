//! The SQLite job store: every SQL statement of the service is in this file.
//!
//! Pragmas are set through [`SqliteConnectOptions`] so that every pooled connection has them
//! (WAL, synchronous FULL, a busy timeout, foreign keys). FULL makes every commit durable
//! against power loss: WAL is synced on each commit, so an acknowledged submission (202) or
//! a finished job survives a power cut, as the README promises; NORMAL syncs only at
//! checkpoints and may lose the last commits. Write transactions start with
//! `BEGIN IMMEDIATE`, so they take the write lock up front and wait on the busy timeout
//! instead of failing on a lock upgrade. Job claims are one `UPDATE … RETURNING`.

use super::convert::{
    covered_blocks, frame, history_record, history_state_bytes, initial_columns, optional_strain,
    optional_triple, parse_id, parse_status, summary_json, to_i64, to_u32, to_u64,
};
use super::{
    BlockFlag, CancelOutcome, ClaimedJob, Durability, EnergyQuery, Finish, Frame, HistoryCoverage,
    HistoryQuery, HistoryRow, JobCursor, JobFilter, JobPage, JobProgress, JobRecord, JobStatus,
    JobStore, Lease, LeaseState, NewJob, ProgressBatch, Recovery, Requeued, SlideTransition,
    StoreError, StoreFuture, Submitted, MAX_ATTEMPTS,
};
use slopedem_solver::result::{BlockResult, EnergyRecord, HistoryRecord};
use sqlx::sqlite::{
    SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteRow, SqliteSynchronous,
};
use sqlx::{AssertSqlSafe, Row, SqlitePool};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::OnceLock;
use std::time::Duration;
use uuid::Uuid;

/// The migrations in migrations/, embedded at build time.
static MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!();

/// How long a statement waits for another connection's write lock before failing.
const BUSY_TIMEOUT: Duration = Duration::from_secs(10);

/// The current time as stored: RFC 3339 UTC with milliseconds.
macro_rules! now_sql {
    () => {
        "strftime('%Y-%m-%dT%H:%M:%fZ', 'now')"
    };
}

/// The job columns every job query selects, in the order [`job_from_row`] reads them.
macro_rules! job_cols {
    () => {
        "seq, id, status, label, scene_hash, solver_version, attempts, cancel_requested, error, outcome, \
         progress_trial, progress_step, progress_time, progress_kinetic, progress_bracket_lo, progress_bracket_hi, \
         created_at, started_at, finished_at"
    };
}

/// A job store in one SQLite file.
#[derive(Debug, Clone)]
pub struct SqliteStore {
    pool: SqlitePool,
    /// Held by every write, so this server's writers take SQLite's one write lock in arrival
    /// order (tokio's mutex is fair). Without it a waiting writer polls the lock with SQLite's
    /// busy handler, sleeping longer each time, while a running job's batches retake it: a
    /// submission waited 2.4 s beside a job storing 300,000 records a second (issue 19, item
    /// 1). With it, a write waits for the writes ahead of it, each one transaction.
    writer: std::sync::Arc<tokio::sync::Mutex<()>>,
}

impl SqliteStore {
    /// Opens (creating if missing) the database file at `path` and applies the migrations,
    /// with durable commits.
    pub async fn open(path: &Path) -> Result<SqliteStore, StoreError> {
        SqliteStore::open_with(path, Durability::Full).await
    }

    /// [`SqliteStore::open`] with a chosen durability.
    pub async fn open_with(path: &Path, durability: Durability) -> Result<SqliteStore, StoreError> {
        let synchronous = match durability {
            Durability::Full => SqliteSynchronous::Full,
            Durability::Normal => SqliteSynchronous::Normal,
        };
        let options = SqliteConnectOptions::new()
            .filename(path)
            .create_if_missing(true)
            .journal_mode(SqliteJournalMode::Wal)
            .synchronous(synchronous)
            .busy_timeout(BUSY_TIMEOUT)
            .foreign_keys(true)
            .row_buffer_size(4096);
        let pool = SqlitePoolOptions::new()
            .max_connections(8)
            .min_connections(1)
            .connect_with(options)
            .await?;
        MIGRATOR.run(&pool).await?;
        Ok(SqliteStore {
            pool,
            writer: Default::default(),
        })
    }

    /// `PRAGMA synchronous` of one pooled connection (2 = FULL), for checks and diagnostics.
    pub async fn synchronous(&self) -> Result<i64, StoreError> {
        Ok(sqlx::query_scalar("PRAGMA synchronous")
            .fetch_one(&self.pool)
            .await?)
    }

    async fn job_key(&self, id: Uuid) -> Result<Option<i64>, StoreError> {
        let key = sqlx::query_scalar::<_, i64>("SELECT seq FROM jobs WHERE id = ?1")
            .bind(id.to_string())
            .fetch_optional(&self.pool)
            .await?;
        Ok(key)
    }

    async fn job_by_key_or_id(&self, id: Uuid) -> Result<Option<JobRecord>, StoreError> {
        let row = sqlx::query(concat!("SELECT ", job_cols!(), " FROM jobs WHERE id = ?1"))
            .bind(id.to_string())
            .fetch_optional(&self.pool)
            .await?;
        row.as_ref().map(job_from_row).transpose()
    }

    async fn do_submit(&self, job: NewJob) -> Result<Submitted, StoreError> {
        let _writer = self.writer.lock().await;
        let row = sqlx::query(concat!(
            "INSERT INTO jobs (id, label, scene, scene_hash, body_hash, idempotency_key, solver_version, block_ids, created_at) ",
            "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ",
            now_sql!(),
            ") ON CONFLICT (idempotency_key) DO NOTHING RETURNING ",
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
        // The key is taken: the same body is a retry, another body a conflict.
        let row = sqlx::query(concat!(
            "SELECT body_hash, ",
            job_cols!(),
            " FROM jobs WHERE idempotency_key = ?1"
        ))
        .bind(job.idempotency_key.as_deref())
        .fetch_one(&self.pool)
        .await?;
        let body_hash: String = row.try_get("body_hash")?;
        let existing = job_from_row(&row)?;
        if body_hash == job.body_hash {
            Ok(Submitted::Existing(existing))
        } else {
            Ok(Submitted::KeyConflict {
                existing: existing.id,
            })
        }
    }

    async fn do_list(&self, filter: JobFilter) -> Result<JobPage, StoreError> {
        let statuses: String = if filter.statuses.is_empty() {
            String::new()
        } else {
            let mut s = String::from(",");
            for st in &filter.statuses {
                s.push_str(st.as_str());
                s.push(',');
            }
            s
        };
        let limit = i64::from(filter.limit.max(1));
        let rows = sqlx::query(concat!(
            "SELECT ",
            job_cols!(),
            " FROM jobs WHERE (?1 IS NULL OR seq < ?1) AND (?2 = '' OR instr(?2, ',' || status || ',') > 0) ",
            "ORDER BY seq DESC LIMIT ?3"
        ))
        .bind(filter.after.map(|c| c.0))
        .bind(statuses)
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
        let _writer = self.writer.lock().await;
        let row = sqlx::query(concat!(
            "UPDATE jobs SET ",
            "status = CASE status WHEN 'queued' THEN 'cancelled' ELSE status END, ",
            "error = CASE status WHEN 'queued' THEN 'cancelled by request before it started' ELSE error END, ",
            "finished_at = CASE status WHEN 'queued' THEN ",
            now_sql!(),
            " ELSE finished_at END, ",
            "cancel_requested = 1 ",
            "WHERE id = ?1 AND status IN ('queued', 'running') RETURNING ",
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
            None => Ok(match self.job_by_key_or_id(id).await? {
                None => CancelOutcome::NotFound,
                Some(job) => CancelOutcome::AlreadyFinished(job),
            }),
        }
    }

    async fn do_claim(&self) -> Result<Option<ClaimedJob>, StoreError> {
        let _writer = self.writer.lock().await;
        let row = sqlx::query(concat!(
            "UPDATE jobs SET status = 'running', attempts = attempts + 1, started_at = ",
            now_sql!(),
            ", finished_at = NULL, error = NULL, outcome = NULL, ",
            "progress_trial = 0, progress_step = 0, progress_time = 0.0, progress_kinetic = 0.0, ",
            "progress_bracket_lo = NULL, progress_bracket_hi = NULL ",
            "WHERE seq = (SELECT seq FROM jobs WHERE status = 'queued' ORDER BY seq LIMIT 1) AND status = 'queued' ",
            "RETURNING seq, id, attempts, scene"
        ))
        .fetch_optional(&self.pool)
        .await?;
        let Some(row) = row else { return Ok(None) };
        let id = parse_id(&row.try_get::<String, _>("id")?)?;
        let attempt = to_u32(row.try_get("attempts")?, "attempts")?;
        let lease = Lease {
            id,
            key: row.try_get("seq")?,
            attempt,
            token: i64::from(attempt),
        };
        Ok(Some(ClaimedJob {
            lease,
            scene: row.try_get("scene")?,
        }))
    }

    async fn do_record(
        &self,
        lease: &Lease,
        batch: &ProgressBatch,
    ) -> Result<LeaseState, StoreError> {
        let _writer = self.writer.lock().await;
        let mut tx = self.pool.begin_with("BEGIN IMMEDIATE").await?;
        let cancel: Option<bool> = sqlx::query_scalar(
            "UPDATE jobs SET progress_trial = ?1, progress_step = ?2, progress_time = ?3, progress_kinetic = ?4, \
             progress_bracket_lo = ?7, progress_bracket_hi = ?8 \
             WHERE seq = ?5 AND status = 'running' AND attempts = ?6 RETURNING cancel_requested",
        )
        .bind(i64::from(batch.progress.trial))
        .bind(to_i64(batch.progress.step, "progress.step")?)
        .bind(batch.progress.time)
        .bind(batch.progress.kinetic)
        .bind(lease.key)
        .bind(i64::from(lease.attempt))
        .bind(batch.progress.bracket.map(|b| b[0]))
        .bind(batch.progress.bracket.map(|b| b[1]))
        .fetch_optional(&mut *tx)
        .await?;
        let Some(cancel_requested) = cancel else {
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
                "INSERT INTO geometry (job, document) VALUES (?1, ?2) \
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

    async fn do_finish(
        &self,
        lease: &Lease,
        how: Finish<'_>,
    ) -> Result<Option<JobStatus>, StoreError> {
        // Serialised before the write lock is taken (issue 19, item 1).
        let texts = match how {
            Finish::Done(doc) => Some(summary_json(doc)?),
            _ => None,
        };
        let _writer = self.writer.lock().await;
        let mut tx = self.pool.begin_with("BEGIN IMMEDIATE").await?;
        let status: Option<String> = match how {
            Finish::Done(doc) => {
                sqlx::query_scalar(concat!(
                "UPDATE jobs SET ",
                "status = CASE cancel_requested WHEN 1 THEN 'cancelled' ELSE 'done' END, ",
                "outcome = CASE cancel_requested WHEN 1 THEN NULL ELSE ?1 END, ",
                "error = CASE cancel_requested WHEN 1 THEN 'cancelled by request' ELSE NULL END, ",
                "progress_step = CASE cancel_requested WHEN 1 THEN progress_step ELSE ?2 END, ",
                "progress_time = CASE cancel_requested WHEN 1 THEN progress_time ELSE ?3 END, ",
                "finished_at = ",
                now_sql!(),
                " WHERE seq = ?4 AND status = 'running' AND attempts = ?5 RETURNING status"
            ))
                .bind(doc.outcome.as_str())
                .bind(to_i64(doc.steps, "steps")?)
                .bind(doc.time)
                .bind(lease.key)
                .bind(i64::from(lease.attempt))
                .fetch_optional(&mut *tx)
                .await?
            }
            Finish::Failed(reason) | Finish::Cancelled(reason) => {
                let status = if matches!(how, Finish::Failed(_)) {
                    "failed"
                } else {
                    "cancelled"
                };
                sqlx::query_scalar(concat!(
                    "UPDATE jobs SET status = ?1, error = ?2, finished_at = ",
                    now_sql!(),
                    " WHERE seq = ?3 AND status = 'running' AND attempts = ?4 RETURNING status"
                ))
                .bind(status)
                .bind(reason)
                .bind(lease.key)
                .bind(i64::from(lease.attempt))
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
                 VALUES (?1, ?2, ?3, ?4, ?5)",
            )
            .bind(lease.key)
            .bind(doc.outcome.as_str())
            .bind(&doc.stop_reason)
            .bind(to_i64(doc.steps, "steps")?)
            .bind(summary)
            .execute(&mut *tx)
            .await?;
        }
        tx.commit().await?;
        Ok(Some(status))
    }

    async fn do_requeue(
        &self,
        lease: &Lease,
        counts: bool,
        reason: &str,
    ) -> Result<Requeued, StoreError> {
        let _writer = self.writer.lock().await;
        let mut tx = self.pool.begin_with("BEGIN IMMEDIATE").await?;
        let status: Option<String> = sqlx::query_scalar(concat!(
            "UPDATE jobs SET ",
            "status = CASE WHEN cancel_requested = 1 THEN 'cancelled' ",
            "  WHEN ?1 = 1 AND attempts >= ?2 THEN 'failed' ELSE 'queued' END, ",
            "error = CASE WHEN cancel_requested = 1 THEN 'cancelled by request' ",
            "  WHEN ?1 = 1 AND attempts >= ?2 THEN ?3 || ' (attempt ' || attempts || ' of ' || ?2 || ', not retried)' ",
            "  ELSE ?3 END, ",
            "finished_at = CASE WHEN cancel_requested = 1 OR (?1 = 1 AND attempts >= ?2) THEN ",
            now_sql!(),
            " ELSE NULL END, ",
            "attempts = CASE WHEN ?1 = 1 THEN attempts ELSE attempts - 1 END ",
            "WHERE seq = ?4 AND status = 'running' AND attempts = ?5 RETURNING status"
        ))
        .bind(i64::from(counts))
        .bind(i64::from(MAX_ATTEMPTS))
        .bind(reason)
        .bind(lease.key)
        .bind(i64::from(lease.attempt))
        .fetch_optional(&mut *tx)
        .await?;
        let Some(status) = status else {
            tx.rollback().await?;
            return Ok(Requeued::Lost);
        };
        let status = parse_status(&status)?;
        if status == JobStatus::Queued {
            clear_history(&mut tx, lease.key).await?;
        }
        tx.commit().await?;
        Ok(if status == JobStatus::Queued {
            Requeued::Queued
        } else {
            Requeued::Failed
        })
    }

    async fn do_recover(&self) -> Result<Recovery, StoreError> {
        let _writer = self.writer.lock().await;
        let mut tx = self.pool.begin_with("BEGIN IMMEDIATE").await?;
        let rows = sqlx::query(concat!(
            "UPDATE jobs SET ",
            "status = CASE WHEN cancel_requested = 1 THEN 'cancelled' WHEN attempts >= ?1 THEN 'failed' ",
            "  ELSE 'queued' END, ",
            "error = CASE WHEN cancel_requested = 1 THEN 'cancelled by request' ",
            "  WHEN attempts >= ?1 THEN 'interrupted while running ' || attempts || ' times (the server stopped or ",
            "crashed); not retried' ",
            "  ELSE 'interrupted while running (the server stopped or crashed); requeued' END, ",
            "finished_at = CASE WHEN cancel_requested = 1 OR attempts >= ?1 THEN ",
            now_sql!(),
            " ELSE NULL END ",
            "WHERE status = 'running' RETURNING seq, id, status"
        ))
        .bind(i64::from(MAX_ATTEMPTS))
        .fetch_all(&mut *tx)
        .await?;
        let mut recovery = Recovery::default();
        for row in &rows {
            let key: i64 = row.try_get("seq")?;
            let id = parse_id(&row.try_get::<String, _>("id")?)?;
            match parse_status(&row.try_get::<String, _>("status")?)? {
                JobStatus::Queued => {
                    clear_history(&mut tx, key).await?;
                    recovery.requeued.push(id);
                }
                _ => recovery.failed.push(id),
            }
        }
        tx.commit().await?;
        Ok(recovery)
    }

    async fn do_energy(&self, id: Uuid, q: EnergyQuery) -> Result<Vec<EnergyRecord>, StoreError> {
        let to_step = match q.to_step {
            Some(s) => to_i64(s, "to_step")?,
            None => i64::MAX,
        };
        let rows: Vec<(i64, f64, f64, f64, i64)> = sqlx::query_as(
            "SELECT step, time, kinetic, kinetic_nonsliding, sliding_blocks FROM energy \
             WHERE job = (SELECT seq FROM jobs WHERE id = ?1) AND trial = ?2 AND step >= ?3 AND step <= ?4 \
             ORDER BY step LIMIT ?5",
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

    async fn do_blocks(&self, id: Uuid) -> Result<Vec<BlockResult>, StoreError> {
        let rows = sqlx::query(
            "SELECT block_id, fixed, sliding, first_sliding_step, dx, dy, dz, rx, ry, rz, vx, vy, vz, wx, wy, wz, \
             idx, idy, idz, irx, iry, irz, exx, eyy, ezz, eyz, exz, exy FROM blocks WHERE job = (SELECT seq FROM jobs WHERE id = ?1) ORDER BY block_index",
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
            "SELECT block_index, block_id FROM blocks WHERE job = ?1 ORDER BY block_index",
        )
        .bind(key)
        .fetch_all(&self.pool)
        .await?;
        if finals.is_empty() {
            for (i, id) in scene_blocks.iter().enumerate() {
                let index =
                    u32::try_from(i).map_err(|_| StoreError::OutOfRange("block index".into()))?;
                flags.insert(
                    index,
                    BlockFlag {
                        index,
                        id: id.clone(),
                        sliding: false,
                        since_step: None,
                    },
                );
            }
        } else {
            for r in &finals {
                let index = to_u32(r.try_get("block_index")?, "block_index")?;
                flags.insert(
                    index,
                    BlockFlag {
                        index,
                        id: r.try_get("block_id")?,
                        sliding: false,
                        since_step: None,
                    },
                );
            }
        }
        let rows = sqlx::query(
            "SELECT f.block_index, f.block_id, f.sliding, f.step FROM slide_flags f \
             WHERE f.job = ?1 AND f.trial = ?2 AND f.step = ( \
                 SELECT MAX(g.step) FROM slide_flags g \
                 WHERE g.job = f.job AND g.trial = f.trial AND g.block_index = f.block_index AND g.step <= ?3)",
        )
        .bind(key)
        .bind(i64::from(trial))
        .bind(to_i64(step, "step")?)
        .fetch_all(&self.pool)
        .await?;
        for r in &rows {
            let index = to_u32(r.try_get("block_index")?, "block_index")?;
            let flag = BlockFlag {
                index,
                id: r.try_get("block_id")?,
                sliding: r.try_get("sliding")?,
                since_step: Some(to_u64(r.try_get("step")?, "step")?),
            };
            flags.insert(index, flag);
        }
        // Blocks that changed only after `step` are known and not sliding yet.
        let later = sqlx::query(
            "SELECT block_index, MIN(block_id) AS block_id FROM slide_flags \
             WHERE job = ?1 AND trial = ?2 AND step > ?3 GROUP BY block_index",
        )
        .bind(key)
        .bind(i64::from(trial))
        .bind(to_i64(step, "step")?)
        .fetch_all(&self.pool)
        .await?;
        for r in &later {
            let index = to_u32(r.try_get("block_index")?, "block_index")?;
            let id: String = r.try_get("block_id")?;
            flags.entry(index).or_insert(BlockFlag {
                index,
                id,
                sliding: false,
                since_step: None,
            });
        }
        Ok(flags.into_values().collect())
    }

    async fn do_summary(&self, id: Uuid) -> Result<Option<String>, StoreError> {
        let sql = "SELECT summary FROM results WHERE job = (SELECT seq FROM jobs WHERE id = ?1)";
        self.text(sql, id).await
    }

    async fn do_geometry(&self, id: Uuid) -> Result<Option<String>, StoreError> {
        let sql = "SELECT document FROM geometry WHERE job = (SELECT seq FROM jobs WHERE id = ?1)";
        self.text(sql, id).await
    }

    async fn do_coverage(&self, id: Uuid) -> Result<Option<HistoryCoverage>, StoreError> {
        let Some(key) = self.job_key(id).await? else {
            return Ok(None);
        };
        let all: Option<bool> =
            sqlx::query_scalar("SELECT all_blocks FROM history_coverage WHERE job = ?1")
                .bind(key)
                .fetch_optional(&self.pool)
                .await?;
        let Some(all) = all else { return Ok(None) };
        let rows: Vec<(i64, String, bool)> = sqlx::query_as(
            "SELECT block_index, block_id, fixed FROM history_blocks WHERE job = ?1 ORDER BY block_index",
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
            "SELECT (SELECT block_index FROM history_blocks WHERE job = ?1 AND block_id = ?2) \
             FROM history_coverage WHERE job = ?1",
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
             WHERE job = (SELECT seq FROM jobs WHERE id = ?1) AND trial = ?2 AND block_index = ?3 \
             AND step >= ?4 AND step <= ?5 ORDER BY step LIMIT ?6",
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
            "SELECT MAX(step) FROM histories WHERE job = ?1 AND trial = ?2 AND step <= ?3",
        )
        .bind(key)
        .bind(i64::from(trial))
        .bind(to_i64(step, "step")?)
        .fetch_one(&self.pool)
        .await?;
        let Some(at) = at else { return Ok(None) };
        let rows: Vec<(i64, f64, Vec<u8>)> = sqlx::query_as(
            "SELECT block_index, time, state FROM histories \
             WHERE job = ?1 AND trial = ?2 AND step = ?3 ORDER BY block_index",
        )
        .bind(key)
        .bind(i64::from(trial))
        .bind(at)
        .fetch_all(&self.pool)
        .await?;
        frame(at, &rows).map(Some)
    }

    /// One text column of the row `sql` selects for job `id`.
    async fn text(&self, sql: &'static str, id: Uuid) -> Result<Option<String>, StoreError> {
        Ok(sqlx::query_scalar(sql)
            .bind(id.to_string())
            .fetch_optional(&self.pool)
            .await?)
    }
}

impl JobStore for SqliteStore {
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
        Box::pin(self.job_by_key_or_id(id))
    }

    fn scene(&self, id: Uuid) -> StoreFuture<'_, Option<String>> {
        Box::pin(async move {
            Ok(sqlx::query_scalar("SELECT scene FROM jobs WHERE id = ?1")
                .bind(id.to_string())
                .fetch_optional(&self.pool)
                .await?)
        })
    }

    fn block_ids(&self, id: Uuid) -> StoreFuture<'_, Option<String>> {
        Box::pin(async move {
            let v: Option<Option<String>> =
                sqlx::query_scalar("SELECT block_ids FROM jobs WHERE id = ?1")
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

    fn recover_interrupted(&self) -> StoreFuture<'_, Recovery> {
        Box::pin(self.do_recover())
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
        Box::pin(self.do_geometry(id))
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

type Tx = sqlx::Transaction<'static, sqlx::Sqlite>;

/// Removes the partial history of an attempt (energy, transitions, any final rows).
async fn clear_history(tx: &mut Tx, key: i64) -> Result<(), StoreError> {
    for sql in [
        "DELETE FROM energy WHERE job = ?1",
        "DELETE FROM slide_flags WHERE job = ?1",
        "DELETE FROM blocks WHERE job = ?1",
        "DELETE FROM results WHERE job = ?1",
        "DELETE FROM geometry WHERE job = ?1",
        "DELETE FROM histories WHERE job = ?1",
        "DELETE FROM history_blocks WHERE job = ?1",
        "DELETE FROM history_coverage WHERE job = ?1",
    ] {
        sqlx::query(sql).bind(key).execute(&mut **tx).await?;
    }
    sqlx::query(
        "UPDATE jobs SET progress_trial = 0, progress_step = 0, progress_time = 0.0, progress_kinetic = 0.0, \
         progress_bracket_lo = NULL, progress_bracket_hi = NULL WHERE seq = ?1",
    )
    .bind(key)
    .execute(&mut **tx)
    .await?;
    Ok(())
}

/// Largest rows per multi-row INSERT; smaller remainders use power-of-two sizes, so only a
/// handful of distinct statements are ever prepared (and cached).
const MAX_CHUNK: usize = 512;

/// Splits `n` rows into chunks of MAX_CHUNK and then powers of two.
fn chunk_sizes(mut n: usize) -> Vec<usize> {
    let mut sizes = Vec::new();
    while n >= MAX_CHUNK {
        sizes.push(MAX_CHUNK);
        n -= MAX_CHUNK;
    }
    let mut p = MAX_CHUNK / 2;
    while n > 0 {
        if n >= p {
            sizes.push(p);
            n -= p;
        }
        p /= 2;
    }
    sizes
}

/// `INSERT INTO {head} VALUES (?, …), … {tail}` for `rows` rows of `cols` columns, cached per
/// (statement, size) in `cache`.
fn multi_insert_sql(
    cache: &'static OnceLock<Vec<String>>,
    head: &str,
    cols: usize,
    tail: &str,
    rows: usize,
) -> &'static str {
    let all = cache.get_or_init(|| {
        let mut v = Vec::new();
        let mut size = 1;
        while size <= MAX_CHUNK {
            let tuple = format!("({})", vec!["?"; cols].join(", "));
            let values = vec![tuple; size].join(", ");
            v.push(format!("INSERT INTO {head} VALUES {values} {tail}"));
            size *= 2;
        }
        v
    });
    // rows is a power of two ≤ MAX_CHUNK by construction (chunk_sizes).
    let idx = rows.trailing_zeros() as usize;
    all[idx.min(all.len() - 1)].as_str()
}

async fn insert_energy(
    tx: &mut Tx,
    key: i64,
    records: &[(u32, EnergyRecord)],
) -> Result<(), StoreError> {
    static SQL: OnceLock<Vec<String>> = OnceLock::new();
    let mut rest = records;
    for size in chunk_sizes(records.len()) {
        let (chunk, tail) = rest.split_at(size);
        rest = tail;
        let sql = multi_insert_sql(
            &SQL,
            "energy (job, trial, step, time, kinetic, kinetic_nonsliding, sliding_blocks)",
            7,
            "ON CONFLICT (job, trial, step) DO UPDATE SET time = excluded.time, kinetic = excluded.kinetic, \
             kinetic_nonsliding = excluded.kinetic_nonsliding, sliding_blocks = excluded.sliding_blocks",
            size,
        );
        let mut q = sqlx::query(AssertSqlSafe(sql));
        for (trial, r) in chunk {
            q = q
                .bind(key)
                .bind(i64::from(*trial))
                .bind(to_i64(r.step, "energy.step")?)
                .bind(r.time)
                .bind(r.kinetic)
                .bind(r.kinetic_nonsliding)
                .bind(i64::from(r.sliding_blocks));
        }
        q.execute(&mut **tx).await?;
    }
    Ok(())
}

async fn insert_slide_flags(
    tx: &mut Tx,
    key: i64,
    flags: &[SlideTransition],
) -> Result<(), StoreError> {
    static SQL: OnceLock<Vec<String>> = OnceLock::new();
    let mut rest = flags;
    for size in chunk_sizes(flags.len()) {
        let (chunk, tail) = rest.split_at(size);
        rest = tail;
        let sql = multi_insert_sql(
            &SQL,
            "slide_flags (job, trial, block_index, step, block_id, sliding)",
            6,
            "ON CONFLICT (job, trial, block_index, step) DO UPDATE SET sliding = excluded.sliding, \
             block_id = excluded.block_id",
            size,
        );
        let mut q = sqlx::query(AssertSqlSafe(sql));
        for f in chunk {
            q = q
                .bind(key)
                .bind(i64::from(f.trial))
                .bind(i64::from(f.block_index))
                .bind(to_i64(f.step, "slide_flags.step")?)
                .bind(f.block_id.as_str())
                .bind(f.sliding);
        }
        q.execute(&mut **tx).await?;
    }
    Ok(())
}

/// What the job's history covers (once, with its first history records).
async fn insert_coverage(tx: &mut Tx, key: i64, c: &HistoryCoverage) -> Result<(), StoreError> {
    sqlx::query(
        "INSERT INTO history_coverage (job, all_blocks) VALUES (?1, ?2) \
         ON CONFLICT (job) DO UPDATE SET all_blocks = excluded.all_blocks",
    )
    .bind(key)
    .bind(c.all)
    .execute(&mut **tx)
    .await?;
    static SQL: OnceLock<Vec<String>> = OnceLock::new();
    let mut rest = &c.blocks[..];
    for size in chunk_sizes(c.blocks.len()) {
        let (chunk, tail) = rest.split_at(size);
        rest = tail;
        let sql = multi_insert_sql(
            &SQL,
            "history_blocks (job, block_id, block_index, fixed)",
            4,
            "ON CONFLICT (job, block_id) DO UPDATE SET block_index = excluded.block_index, \
             fixed = excluded.fixed",
            size,
        );
        let mut q = sqlx::query(AssertSqlSafe(sql));
        for b in chunk {
            q = q
                .bind(key)
                .bind(b.id.as_str())
                .bind(i64::from(b.index))
                .bind(b.fixed);
        }
        q.execute(&mut **tx).await?;
    }
    Ok(())
}

/// One batch of history records.
async fn insert_history(tx: &mut Tx, key: i64, rows: &[HistoryRow]) -> Result<(), StoreError> {
    static SQL: OnceLock<Vec<String>> = OnceLock::new();
    let mut rest = rows;
    for size in chunk_sizes(rows.len()) {
        let (chunk, tail) = rest.split_at(size);
        rest = tail;
        let sql = multi_insert_sql(
            &SQL,
            "histories (job, trial, block_index, step, time, state)",
            6,
            "ON CONFLICT (job, trial, step, block_index) DO UPDATE SET time = excluded.time, \
             state = excluded.state",
            size,
        );
        let mut q = sqlx::query(AssertSqlSafe(sql));
        for r in chunk {
            q = q
                .bind(key)
                .bind(i64::from(r.trial))
                .bind(i64::from(r.block_index))
                .bind(to_i64(r.record.step, "histories.step")?)
                .bind(r.record.time)
                .bind(history_state_bytes(&r.record));
        }
        q.execute(&mut **tx).await?;
    }
    Ok(())
}

async fn insert_blocks(tx: &mut Tx, key: i64, blocks: &[BlockResult]) -> Result<(), StoreError> {
    for (i, b) in blocks.iter().enumerate() {
        let index = i64::try_from(i).map_err(|_| StoreError::OutOfRange("block index".into()))?;
        let first = b
            .first_sliding_step
            .map(|s| to_i64(s, "first_sliding_step"))
            .transpose()?;
        let mut q = sqlx::query(
            "INSERT INTO blocks (job, block_index, block_id, fixed, sliding, first_sliding_step, \
             dx, dy, dz, rx, ry, rz, vx, vy, vz, wx, wy, wz, idx, idy, idz, irx, iry, irz, \
             exx, eyy, ezz, eyz, exz, exy) \
             VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, \
             ?, ?, ?, ?, ?, ?)",
        )
        .bind(key)
        .bind(index)
        .bind(b.id.as_str())
        .bind(b.fixed)
        .bind(b.sliding)
        .bind(first);
        for x in b
            .displacement
            .iter()
            .chain(&b.rotation)
            .chain(&b.velocity)
            .chain(&b.angular_velocity)
        {
            q = q.bind(*x);
        }
        for x in initial_columns(b) {
            q = q.bind(x);
        }
        q.execute(&mut **tx).await?;
    }
    Ok(())
}

fn job_from_row(r: &SqliteRow) -> Result<JobRecord, StoreError> {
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

#[cfg(test)]
mod tests {
    use super::chunk_sizes;

    #[test]
    fn chunks_cover_every_row_with_few_sizes() {
        for n in [0, 1, 2, 3, 511, 512, 513, 1000, 5000] {
            let sizes = chunk_sizes(n);
            assert_eq!(sizes.iter().sum::<usize>(), n);
            assert!(sizes
                .iter()
                .all(|s| s.is_power_of_two() && *s <= super::MAX_CHUNK));
        }
    }
}
