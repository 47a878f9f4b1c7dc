//! The job store: jobs, their energy history, slide-flag transitions, final blocks and
//! results. Routes and workers see only the [`JobStore`] trait and the plain types here; every
//! SQL statement lives in [`sqlite`] (one server per database file) or [`postgres`] (any
//! number of servers on any number of hosts sharing one database, with leases); [`open`]
//! picks one from `--db`.
//!
//! Invariants every implementation keeps:
//! - a claim is one atomic statement, so two workers never run the same job;
//! - every multi-row write is one transaction, so a reader never sees half a batch;
//! - every write by a worker is fenced by its [`Lease`] (job and attempt number, and on
//!   PostgreSQL a claim token and an expiry), so a worker that lost its job (requeued after a
//!   crash, or taken over after its lease ran out) cannot write into the new attempt's history.

mod convert;
pub mod postgres;
pub mod sqlite;

use slopedem_solver::result::{BlockResult, EnergyRecord, HistoryRecord, ResultDoc};
use std::future::Future;
use std::pin::Pin;
use uuid::Uuid;

pub use postgres::{PgOptions, PgStore};
pub use sqlite::SqliteStore;

/// A job is failed for good once it has been claimed this many times without finishing.
pub const MAX_ATTEMPTS: u32 = 3;

/// The future every store method returns.
pub type StoreFuture<'a, T> = Pin<Box<dyn Future<Output = Result<T, StoreError>> + Send + 'a>>;

/// A storage failure (the database is unreachable, full, corrupt, or a row is malformed).
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// The database driver failed.
    #[error("database: {0}")]
    Database(#[from] sqlx::Error),
    /// Migrations could not be applied.
    #[error("migrations: {0}")]
    Migrate(#[from] sqlx::migrate::MigrateError),
    /// A stored value is not what the schema promises.
    #[error("corrupt row: {0}")]
    Corrupt(String),
    /// A value cannot be stored (e.g. a step number beyond i64).
    #[error("value out of range: {0}")]
    OutOfRange(String),
}

/// Life-cycle state of a job.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JobStatus {
    /// Waiting for a worker.
    Queued,
    /// A worker is running the solver.
    Running,
    /// Finished with a result document.
    Done,
    /// Ended without a result; `error` says why.
    Failed,
    /// Cancelled by a user.
    Cancelled,
}

impl JobStatus {
    /// Every status, in life-cycle order.
    pub const ALL: [JobStatus; 5] = [
        JobStatus::Queued,
        JobStatus::Running,
        JobStatus::Done,
        JobStatus::Failed,
        JobStatus::Cancelled,
    ];

    /// The contract's name of the status.
    pub fn as_str(self) -> &'static str {
        match self {
            JobStatus::Queued => "queued",
            JobStatus::Running => "running",
            JobStatus::Done => "done",
            JobStatus::Failed => "failed",
            JobStatus::Cancelled => "cancelled",
        }
    }

    /// Parses a contract status name.
    pub fn parse(s: &str) -> Option<JobStatus> {
        JobStatus::ALL.into_iter().find(|st| st.as_str() == s)
    }

    /// True for done, failed and cancelled: the job will not change any more.
    pub fn is_terminal(self) -> bool {
        matches!(
            self,
            JobStatus::Done | JobStatus::Failed | JobStatus::Cancelled
        )
    }
}

/// Live progress of a running job, as last flushed by its worker.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct JobProgress {
    /// Strength-reduction trial (0 for a dynamic run).
    pub trial: u32,
    /// Steps done.
    pub step: u64,
    /// Simulated time, s.
    pub time: f64,
    /// Kinetic energy at the last record, J.
    pub kinetic: f64,
    /// Current [stable, failed] bracket of a factor-of-safety search (None otherwise).
    pub bracket: Option<[f64; 2]>,
}

/// One job as stored (without its scene text, see [`JobStore::scene`]).
#[derive(Debug, Clone, PartialEq)]
pub struct JobRecord {
    /// Job id (UUID v7: ids sort by submission time).
    pub id: Uuid,
    /// Life-cycle state.
    pub status: JobStatus,
    /// The scene's label.
    pub label: String,
    /// SHA-256 of the scene's canonical JSON.
    pub scene_hash: String,
    /// slopedem version that accepted the job.
    pub solver_version: String,
    /// Times a worker has claimed the job.
    pub attempts: u32,
    /// Whether a user asked to cancel the running job.
    pub cancel_requested: bool,
    /// Why the job failed (or was cancelled).
    pub error: Option<String>,
    /// The result's outcome once done (`stable`, `sliding`, `unconverged`, `diverged`).
    pub outcome: Option<String>,
    /// Progress as last flushed.
    pub progress: JobProgress,
    /// Submission time, RFC 3339 UTC.
    pub created_at: String,
    /// Start of the current (or last) attempt.
    pub started_at: Option<String>,
    /// End time of a finished job.
    pub finished_at: Option<String>,
}

/// A job to create.
#[derive(Debug, Clone)]
pub struct NewJob {
    /// The new job's id.
    pub id: Uuid,
    /// The scene's label.
    pub label: String,
    /// The request body as received.
    pub scene: String,
    /// SHA-256 of the scene's canonical JSON.
    pub scene_hash: String,
    /// SHA-256 of the request body bytes, compared on an idempotent retry.
    pub body_hash: String,
    /// The client's `Idempotency-Key`, if any.
    pub idempotency_key: Option<String>,
    /// slopedem version.
    pub solver_version: String,
    /// Ids of the scene's explicit blocks in order, as a JSON array (None for the slope form).
    pub block_ids: Option<String>,
}

/// What [`JobStore::submit`] did.
#[derive(Debug, Clone, PartialEq)]
pub enum Submitted {
    /// A new job was queued.
    Created(JobRecord),
    /// The idempotency key was used before with the same body: this is that job.
    Existing(JobRecord),
    /// The idempotency key was used before with a different body.
    KeyConflict {
        /// The job that holds the key.
        existing: Uuid,
    },
}

/// What [`JobStore::request_cancel`] did.
#[derive(Debug, Clone, PartialEq)]
pub enum CancelOutcome {
    /// No such job.
    NotFound,
    /// A queued job was cancelled at once.
    Cancelled(JobRecord),
    /// A running job was asked to stop; its worker ends it as cancelled.
    Requested(JobRecord),
    /// The job had already finished; nothing changed.
    AlreadyFinished(JobRecord),
}

/// A page request for [`JobStore::list_jobs`]: newest first.
#[derive(Debug, Clone, Default)]
pub struct JobFilter {
    /// Only jobs in one of these states (empty: all).
    pub statuses: Vec<JobStatus>,
    /// Page size.
    pub limit: u32,
    /// Continue after this position (from a previous page's `next`).
    pub after: Option<JobCursor>,
}

/// An opaque position in the job list.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct JobCursor(pub i64);

/// A page of jobs.
#[derive(Debug, Clone)]
pub struct JobPage {
    /// The jobs, newest first.
    pub jobs: Vec<JobRecord>,
    /// Where the next page starts, if there is one.
    pub next: Option<JobCursor>,
}

/// The right of one worker to write into one attempt of one job.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Lease {
    /// The job.
    pub id: Uuid,
    /// The store's internal row key of the job.
    pub key: i64,
    /// Attempt number (1 for the first claim); writes with a stale attempt are refused.
    pub attempt: u32,
    /// The claim's own token (PostgreSQL: `leases.token`, never reused; SQLite: the attempt).
    pub token: i64,
}

/// A job handed to a worker by [`JobStore::claim_next`].
#[derive(Debug, Clone)]
pub struct ClaimedJob {
    /// The worker's lease on the job.
    pub lease: Lease,
    /// The scene as received.
    pub scene: String,
}

/// One slide-flag transition.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SlideTransition {
    /// Strength-reduction trial.
    pub trial: u32,
    /// Step of the change.
    pub step: u64,
    /// Index of the block in the result's block list.
    pub block_index: u32,
    /// Block id.
    pub block_id: String,
    /// New flag.
    pub sliding: bool,
}

/// What a worker flushes a few times a second: new records and transitions, and progress.
#[derive(Debug, Clone, Default)]
pub struct ProgressBatch {
    /// Energy records since the last flush, with their trial.
    pub energy: Vec<(u32, EnergyRecord)>,
    /// Slide-flag transitions since the last flush.
    pub slide_flags: Vec<SlideTransition>,
    /// Progress now.
    pub progress: JobProgress,
    /// The geometry document (JSON text), in the first batch after set-up assembled the
    /// blocks.
    pub geometry: Option<std::sync::Arc<str>>,
    /// Block-history records since the last flush (contract 1.1 §4).
    pub history: Vec<HistoryRow>,
    /// What the job's history covers, in the batch with its first history records.
    pub history_coverage: Option<HistoryCoverage>,
}

/// One block's state at one history step, as the worker stores it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HistoryRow {
    /// Strength-reduction trial.
    pub trial: u32,
    /// Index of the block in the result's block list.
    pub block_index: u32,
    /// The record.
    pub record: HistoryRecord,
}

/// The blocks a job's history covers (`control.history.blocks`, resolved).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct HistoryCoverage {
    /// `blocks` was `"all"`: every block, so `/frames` can serve a whole pose set.
    pub all: bool,
    /// Every recorded block: its index in the result's block list, id and whether fixed.
    pub blocks: Vec<CoveredBlock>,
}

/// One block a history covers.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CoveredBlock {
    /// Index in the result's block list.
    pub index: u32,
    /// Block id.
    pub id: String,
    /// Whether it is a fixed block (its records are zeros).
    pub fixed: bool,
}

/// A range of one block's history to read.
#[derive(Debug, Clone, Copy)]
pub struct HistoryQuery {
    /// Strength-reduction trial.
    pub trial: u32,
    /// Index of the block in the result's block list.
    pub block_index: u32,
    /// First step (inclusive).
    pub from_step: u64,
    /// Last step (inclusive).
    pub to_step: Option<u64>,
    /// At most this many records.
    pub limit: u32,
}

/// Every recorded block's state at one history step.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// The history step.
    pub step: u64,
    /// Its time, s.
    pub time: f64,
    /// (index in the result's block list, record), in block order.
    pub blocks: Vec<(u32, HistoryRecord)>,
}

/// Whether a worker still holds its job after a flush.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LeaseState {
    /// Still running; `cancel_requested` tells whether a user asked to stop it.
    Held {
        /// A user asked to cancel.
        cancel_requested: bool,
    },
    /// The job is no longer this worker's (requeued, cancelled or gone): stop, write nothing.
    Lost,
}

/// How a job attempt ended, for [`JobStore::finish`].
#[derive(Debug, Clone, Copy)]
pub enum Finish<'a> {
    /// Solved: store blocks and result (or end as cancelled if a cancel arrived meanwhile).
    Done(&'a ResultDoc),
    /// Failed for good with this reason.
    Failed(&'a str),
    /// Stopped on a user's request; the text says when.
    Cancelled(&'a str),
}

/// What became of a job that was given back with [`JobStore::requeue`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Requeued {
    /// Queued again, partial history removed.
    Queued,
    /// Out of attempts: failed for good.
    Failed,
    /// The lease was stale; nothing changed.
    Lost,
}

/// What start-up recovery did with jobs left running by a crashed server.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Recovery {
    /// Jobs put back in the queue (partial history removed).
    pub requeued: Vec<Uuid>,
    /// Jobs that had used all their attempts and are now failed.
    pub failed: Vec<Uuid>,
}

/// A range of energy records to read.
#[derive(Debug, Clone, Copy)]
pub struct EnergyQuery {
    /// Strength-reduction trial.
    pub trial: u32,
    /// First step (inclusive).
    pub from_step: u64,
    /// Last step (inclusive).
    pub to_step: Option<u64>,
    /// At most this many records.
    pub limit: u32,
}

/// The flag of one block at a given step.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BlockFlag {
    /// Index of the block in the result's block list.
    pub index: u32,
    /// Block id.
    pub id: String,
    /// Whether the block is flagged sliding at that step.
    pub sliding: bool,
    /// Step of the last transition at or before that step (null: never changed).
    pub since_step: Option<u64>,
}

/// Storage of jobs and their results. See the module doc for the invariants.
pub trait JobStore: Send + Sync + 'static {
    /// Checks that the database answers.
    fn ping(&self) -> StoreFuture<'_, ()>;

    /// Queues a new job, or resolves an idempotent retry (same key and body hash).
    fn submit(&self, job: NewJob) -> StoreFuture<'_, Submitted>;

    /// One job, or None.
    fn job(&self, id: Uuid) -> StoreFuture<'_, Option<JobRecord>>;

    /// The scene text of a job as received, or None.
    fn scene(&self, id: Uuid) -> StoreFuture<'_, Option<String>>;

    /// The block ids stored at submit (a JSON array), or None: no such job, a slope-form
    /// scene, or a job stored before they were kept.
    fn block_ids(&self, id: Uuid) -> StoreFuture<'_, Option<String>>;

    /// A page of jobs, newest first.
    fn list_jobs(&self, filter: JobFilter) -> StoreFuture<'_, JobPage>;

    /// Cancels a queued job at once, or asks the worker of a running job to stop.
    fn request_cancel(&self, id: Uuid) -> StoreFuture<'_, CancelOutcome>;

    /// Claims the oldest queued job in one atomic statement or transaction (attempts + 1), or
    /// None.
    fn claim_next(&self) -> StoreFuture<'_, Option<ClaimedJob>>;

    /// How long a claim holds without renewal; None when claims do not expire (SQLite: one
    /// server per file, recovery at start-up). A worker renews its lease with [`JobStore::renew`]
    /// a few times per lease duration while it runs.
    fn lease_duration(&self) -> Option<std::time::Duration> {
        None
    }

    /// Extends the lease of a running job (fenced like every write), and tells whether a cancel
    /// was asked for. Stores without expiring leases answer from the job's row.
    fn renew<'a>(&'a self, lease: &'a Lease) -> StoreFuture<'a, LeaseState> {
        Box::pin(async move {
            Ok(match self.job(lease.id).await? {
                Some(j) if j.status == JobStatus::Running && j.attempts == lease.attempt => {
                    LeaseState::Held {
                        cancel_requested: j.cancel_requested,
                    }
                }
                _ => LeaseState::Lost,
            })
        })
    }

    /// Writes a batch (records, transitions, progress) in one transaction, fenced by the lease.
    fn record_progress<'a>(
        &'a self,
        lease: &'a Lease,
        batch: &'a ProgressBatch,
    ) -> StoreFuture<'a, LeaseState>;

    /// Ends an attempt: for `Done`, the blocks and the summary (serialised before the write lock
    /// is taken) are written in the same transaction as the status; the energy series is in the
    /// store already (written batch by batch while the job ran), and the document's own
    /// `energy` is not stored. Returns the final status, or None if the lease was stale.
    fn finish<'a>(
        &'a self,
        lease: &'a Lease,
        how: Finish<'a>,
    ) -> StoreFuture<'a, Option<JobStatus>>;

    /// Gives a job back to the queue with its partial history removed, in one transaction.
    /// `counts_as_attempt: false` (a clean shutdown) does not use up one of its attempts; a job
    /// out of attempts becomes failed with `reason`.
    fn requeue<'a>(
        &'a self,
        lease: &'a Lease,
        counts_as_attempt: bool,
        reason: &'a str,
    ) -> StoreFuture<'a, Requeued>;

    /// At start-up: every job left `running` by a crashed server is requeued with its partial
    /// history removed (or failed, when out of attempts), in one transaction. On a store shared
    /// by several servers (PostgreSQL), only jobs whose lease has run out count as left by a
    /// crashed server.
    fn recover_interrupted(&self) -> StoreFuture<'_, Recovery>;

    /// Energy records of a job in step order.
    fn energy(&self, id: Uuid, query: EnergyQuery) -> StoreFuture<'_, Vec<EnergyRecord>>;

    /// Final block results of a done job (empty otherwise), in block order.
    fn blocks(&self, id: Uuid) -> StoreFuture<'_, Vec<BlockResult>>;

    /// The flag of every known block at `step` of `trial`, reconstructed from the transitions.
    /// Blocks come from the final results when the job is done, else from the scene's
    /// explicit block list (`scene_blocks`), plus any block that has a transition.
    fn slide_flags_at<'a>(
        &'a self,
        id: Uuid,
        trial: u32,
        step: u64,
        scene_blocks: &'a [String],
    ) -> StoreFuture<'a, Vec<BlockFlag>>;

    /// The result summary (JSON text: the result document without energy and blocks); the
    /// whole document is assembled from it, [`JobStore::energy`] and [`JobStore::blocks`].
    fn result_summary(&self, id: Uuid) -> StoreFuture<'_, Option<String>>;

    /// The geometry document of a job (JSON text), once its worker has stored it.
    fn geometry(&self, id: Uuid) -> StoreFuture<'_, Option<String>>;

    /// What a job's history covers, once its worker has stored the first history records.
    fn history_coverage(&self, id: Uuid) -> StoreFuture<'_, Option<HistoryCoverage>>;

    /// One block of a job's history, by id, without reading the others: None when no history
    /// is stored (yet), `Some(None)` when the history does not cover the block, else its
    /// index in the result's block list.
    fn history_block<'a>(
        &'a self,
        id: Uuid,
        block: &'a str,
    ) -> StoreFuture<'a, Option<Option<u32>>>;

    /// A page of one block's history, in step order.
    fn history(&self, id: Uuid, query: HistoryQuery) -> StoreFuture<'_, Vec<HistoryRecord>>;

    /// Every recorded block at the last history step ≤ `step` of `trial` (None: no history
    /// step so far).
    fn frame(&self, id: Uuid, trial: u32, step: u64) -> StoreFuture<'_, Option<Frame>>;

    /// Closes the store (waits for open connections to be returned).
    fn close(&self) -> StoreFuture<'_, ()>;
}

/// The store handle routes and workers share.
pub type DynStore = std::sync::Arc<dyn JobStore>;

/// Opens the store at `path` (SQLite; created if missing) and applies the migrations, with
/// durable commits ([`Durability::Full`]).
pub async fn open(path: &std::path::Path) -> Result<DynStore, StoreError> {
    open_with(path, Durability::Full).await
}

/// [`open`] with a chosen durability (`slopedem bench http --synchronous` measures both).
pub async fn open_with(
    path: &std::path::Path,
    durability: Durability,
) -> Result<DynStore, StoreError> {
    Ok(std::sync::Arc::new(
        SqliteStore::open_with(path, durability).await?,
    ))
}

/// When a commit reaches the disk.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Durability {
    /// `synchronous=FULL`: the WAL is synced at every commit, so every acknowledged write
    /// survives power loss (the service's setting).
    #[default]
    Full,
    /// `synchronous=NORMAL`: synced at checkpoints only; the last commits can be lost on power
    /// loss (never on a process crash). Only for measuring what FULL costs.
    Normal,
}

/// Opens the store `--db` names: a `postgres://` or `postgresql://` URL is a PostgreSQL
/// database (with `pg` for its lease time and host name), anything else a SQLite file.
/// `durability` applies to SQLite (PostgreSQL commits are durable by the server's settings).
pub async fn open_db(
    db: &std::path::Path,
    pg: PgOptions,
    durability: Durability,
) -> Result<DynStore, StoreError> {
    match db.to_str().filter(|s| postgres::is_postgres_url(s)) {
        Some(url) => Ok(std::sync::Arc::new(PgStore::open(url, pg).await?)),
        None => open_with(db, durability).await,
    }
}

/// True when `--db` names a PostgreSQL database rather than a SQLite file.
pub fn is_postgres(db: &std::path::Path) -> bool {
    db.to_str().is_some_and(postgres::is_postgres_url)
}
