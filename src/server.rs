//! The service wiring (contract sections 3 and 4): [`start`] joins [`crate::http`],
//! [`crate::store`] and [`crate::worker`], and is what both `slopedem serve` and the
//! integration tests run.

use crate::{store, worker};
use anyhow::Context as _;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::{watch, Notify};

/// Default database file when `--db` is not given.
pub const DEFAULT_DB: &str = "slopedem-data/slopedem.db";

/// Flags of `slopedem serve`.
#[derive(Debug, Clone, clap::Args)]
pub struct ServeArgs {
    /// SQLite database file, created if missing; or a PostgreSQL URL
    /// (`postgres://USER:PASSWORD@HOST:PORT/DATABASE`) shared by any number of servers.
    #[arg(long, env = "SLOPEDEM_DB", default_value = DEFAULT_DB)]
    pub db: PathBuf,
    /// Address to bind (use 0.0.0.0:8080 in a container).
    #[arg(long, env = "SLOPEDEM_BIND", default_value = "127.0.0.1:8080")]
    pub bind: String,
    /// Jobs run at a time.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(0..=256))]
    pub workers: u32,
    /// Solver threads per running job (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub threads: Option<u32>,
    /// Wall-time limit per job in seconds; a job over it ends as failed (the scene's
    /// `control.max_wall_seconds` applies too; the smaller wins).
    #[arg(long, value_parser = positive_seconds)]
    pub max_job_seconds: Option<f64>,
    /// Largest accepted request body, MiB.
    #[arg(long, default_value_t = 64, value_parser = clap::value_parser!(u32).range(1..=4096))]
    pub max_body_mb: u32,
    /// When set, every /v1 route requires `Authorization: Bearer <token>` (/healthz stays open).
    #[arg(long, env = "SLOPEDEM_API_TOKEN", hide_env_values = true)]
    pub api_token: Option<String>,
    /// Seconds to receive a request's complete head (request line and headers), counted from
    /// when the connection is ready for a request; the connection is closed after it.
    #[arg(long, default_value_t = 10.0, value_parser = positive_seconds)]
    pub header_read_timeout_secs: f64,
    /// Seconds to receive a whole request body; later is 408 `body_timeout`.
    #[arg(long, default_value_t = 30.0, value_parser = positive_seconds)]
    pub body_timeout_secs: f64,
    /// Seconds a connection may stay without a byte in or out (and no request being handled)
    /// before it is closed.
    #[arg(long, default_value_t = 60.0, value_parser = positive_seconds)]
    pub idle_timeout_secs: f64,
    /// Open connections at most; one more is answered 503 `too_many_connections` and closed.
    #[arg(long, default_value_t = 512, value_parser = clap::value_parser!(u32).range(1..=65536))]
    pub max_connections: u32,
    /// `POST /v1/jobs` requests whose body is read and validated at once; more wait up to
    /// 10 s for a slot, then get 503 `too_many_submissions`.
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub max_concurrent_submits: u32,
    /// Estimated memory of one job, MiB: a scene estimated over it (blocks, contacts, lumped
    /// points, energy records) is rejected at submit with 422 naming the field that drives it.
    #[arg(long, default_value_t = 8192, value_parser = clap::value_parser!(u64).range(1..=1 << 30))]
    pub max_job_memory_mb: u64,
    /// Energy records of one run (or one factor-of-safety trial): a scene that could store more
    /// is rejected at submit (422, `control.record_every`); a running job that reaches it ends
    /// failed.
    #[arg(long, default_value_t = 2_000_000, value_parser = clap::value_parser!(u64).range(1..))]
    pub max_job_records: u64,
    /// Block-history records of one job (`control.history`: blocks × steps / every, over every
    /// run of a search; about 150 bytes each on disk): a scene that could store more is
    /// rejected at submit when its `control.dt` is given (422, `control.history`), else ends
    /// failed right after set-up, before its first step, with the same message.
    #[arg(long, default_value_t = 20_000_000, value_parser = clap::value_parser!(u64).range(1..))]
    pub max_job_history_records: u64,
    /// Vertices of all blocks of a scene (8 per box), checked before any polyhedron is built.
    #[arg(long, default_value_t = 16_000_000, value_parser = clap::value_parser!(u64).range(4..))]
    pub max_vertices: u64,
    /// Vertices of one polyhedron block (its faces: at most twice that), checked before its
    /// O(vertices × faces) validation runs.
    #[arg(long, default_value_t = 1024, value_parser = clap::value_parser!(u64).range(4..))]
    pub max_block_vertices: u64,
    /// PostgreSQL only: how long a claimed job stays this server's without renewal (renewed
    /// three times per lease while it runs); a job whose server died runs again elsewhere once
    /// its lease has run out.
    #[arg(long, env = "SLOPEDEM_LEASE_SECONDS", default_value_t = 30.0, value_parser = positive_seconds)]
    pub lease_seconds: f64,
    /// PostgreSQL only: this server's name in the lease records (default: hostname-pid).
    #[arg(long, env = "SLOPEDEM_HOST_ID")]
    pub host_id: Option<String>,
}

fn positive_seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("expected a positive number of seconds, got {s:?}")),
    }
}

/// Everything [`start`] needs; [`ServiceConfig::new`] gives the defaults of `slopedem serve`.
#[derive(Debug, Clone)]
pub struct ServiceConfig {
    /// SQLite database file, or a PostgreSQL URL (`postgres://…`).
    pub db: PathBuf,
    /// Address to bind; port 0 picks a free one (see [`RunningService::addr`]).
    pub bind: String,
    /// Jobs run at a time (0: accept and store jobs, run none).
    pub workers: usize,
    /// Solver threads (None: all cores).
    pub threads: Option<usize>,
    /// Wall-time limit per job, s.
    pub max_job_seconds: Option<f64>,
    /// Largest accepted request body, bytes.
    pub max_body_bytes: usize,
    /// Bearer token for /v1 routes.
    pub api_token: Option<String>,
    /// How often a running job's history and progress are written.
    pub flush_interval: Duration,
    /// How often idle workers look for queued jobs when not woken.
    pub poll_interval: Duration,
    /// Time to receive a request's head (`--header-read-timeout-secs`).
    pub header_read_timeout: Duration,
    /// Time to receive a request body (`--body-timeout-secs`).
    pub body_timeout: Duration,
    /// Longest silence on a connection (`--idle-timeout-secs`).
    pub idle_timeout: Duration,
    /// Open connections at most (`--max-connections`).
    pub max_connections: usize,
    /// Submissions received and validated at once (`--max-concurrent-submits`).
    pub max_concurrent_submits: usize,
    /// How long a submission waits for one of those slots before 503 (10 s).
    pub submit_queue_wait: Duration,
    /// When commits reach the disk (always [`store::Durability::Full`] for `serve`).
    pub durability: store::Durability,
    /// PostgreSQL: how long a claim holds without renewal.
    pub lease: Duration,
    /// PostgreSQL: this server's name in the lease records (None: hostname-pid).
    pub host_id: Option<String>,
    /// Resource budgets checked at submit, and the record budget of a running job.
    pub limits: slopedem_solver::budget::Limits,
}

impl ServiceConfig {
    /// Defaults: 127.0.0.1:8080, one worker, all cores, 64 MiB bodies, no token.
    pub fn new(db: impl Into<PathBuf>) -> ServiceConfig {
        ServiceConfig {
            db: db.into(),
            bind: "127.0.0.1:8080".to_string(),
            workers: 1,
            threads: None,
            max_job_seconds: None,
            max_body_bytes: 64 << 20,
            api_token: None,
            flush_interval: Duration::from_millis(200),
            poll_interval: Duration::from_millis(250),
            header_read_timeout: Duration::from_secs(10),
            body_timeout: Duration::from_secs(30),
            idle_timeout: Duration::from_secs(60),
            max_connections: 512,
            max_concurrent_submits: 2,
            submit_queue_wait: Duration::from_secs(10),
            durability: store::Durability::Full,
            lease: Duration::from_secs(30),
            host_id: None,
            limits: slopedem_solver::budget::Limits::default(),
        }
    }
}

impl From<ServeArgs> for ServiceConfig {
    fn from(a: ServeArgs) -> Self {
        ServiceConfig {
            bind: a.bind,
            workers: a.workers as usize,
            threads: a.threads.map(|t| t as usize),
            max_job_seconds: a.max_job_seconds,
            max_body_bytes: (a.max_body_mb as usize) << 20,
            api_token: a.api_token.filter(|t| !t.is_empty()),
            header_read_timeout: Duration::from_secs_f64(a.header_read_timeout_secs),
            body_timeout: Duration::from_secs_f64(a.body_timeout_secs),
            idle_timeout: Duration::from_secs_f64(a.idle_timeout_secs),
            max_connections: a.max_connections as usize,
            max_concurrent_submits: a.max_concurrent_submits as usize,
            lease: Duration::from_secs_f64(a.lease_seconds),
            host_id: a.host_id.filter(|h| !h.is_empty()),
            limits: slopedem_solver::budget::Limits {
                max_job_memory_bytes: a.max_job_memory_mb.saturating_mul(1 << 20),
                max_job_records: a.max_job_records,
                max_job_history_records: a.max_job_history_records,
                max_vertices: a.max_vertices,
                max_block_vertices: a.max_block_vertices,
            },
            ..ServiceConfig::new(a.db)
        }
    }
}

/// A started service: HTTP server, workers and store. Stop it with
/// [`RunningService::shutdown`]; merely dropping it leaves its tasks running until the tokio
/// runtime ends (and releases the database lock).
pub struct RunningService {
    addr: SocketAddr,
    /// Held while the service runs: one server per SQLite file (None on PostgreSQL, which
    /// any number of servers share).
    _db_lock: Option<std::fs::File>,
    store: store::DynStore,
    stopping: Arc<AtomicBool>,
    stop_tx: watch::Sender<bool>,
    server: tokio::task::JoinHandle<std::io::Result<()>>,
    workers: worker::Workers,
}

impl RunningService {
    /// The address the server listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The store, for inspection.
    pub fn store(&self) -> &store::DynStore {
        &self.store
    }

    /// Clean stop (SIGTERM): stop claiming, cancel running solvers cooperatively and requeue
    /// their jobs, finish in-flight requests, close the database.
    pub async fn shutdown(self) -> anyhow::Result<()> {
        self.stopping.store(true, Ordering::Release);
        let _ = self.stop_tx.send(true);
        self.workers.join().await;
        match tokio::time::timeout(Duration::from_secs(10), self.server).await {
            Ok(joined) => joined.context("HTTP server task")?.context("HTTP server")?,
            Err(_) => tracing::warn!("HTTP connections still open after 10 s; closing anyway"),
        }
        self.store.close().await?;
        Ok(())
    }
}

/// Creates the database's directory if needed, opens the store (running migrations),
/// requeues jobs a crashed server left running, binds the address and starts the HTTP server
/// and the workers.
pub async fn start(config: ServiceConfig) -> anyhow::Result<RunningService> {
    let postgres = store::is_postgres(&config.db);
    let shown = if postgres {
        redact_url(&config.db.to_string_lossy())
    } else {
        config.db.display().to_string()
    };
    let db_lock = if postgres {
        None
    } else {
        if let Some(dir) = config.db.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        Some(lock_database(&config.db)?)
    };
    let pg = store::PgOptions {
        lease: config.lease,
        host: config
            .host_id
            .clone()
            .unwrap_or_else(store::postgres::default_host_id),
        max_connections: (config.workers as u32 + 8).min(64),
    };
    let store = store::open_db(&config.db, pg, config.durability)
        .await
        .with_context(|| format!("opening {shown}"))?;
    let recovery = store
        .recover_interrupted()
        .await
        .context("recovering interrupted jobs")?;
    if !recovery.requeued.is_empty() || !recovery.failed.is_empty() {
        tracing::warn!(requeued = ?recovery.requeued, failed = ?recovery.failed, "jobs interrupted by a previous run");
    }
    let threads = config
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let listener = tokio::net::TcpListener::bind(&config.bind)
        .await
        .with_context(|| format!("binding {}", config.bind))?;
    let addr = listener.local_addr()?;

    let queue = Arc::new(Notify::new());
    let stopping = Arc::new(AtomicBool::new(false));
    let (stop_tx, stop_rx) = watch::channel(false);
    let state = crate::http::AppState {
        store: store.clone(),
        queue: queue.clone(),
        api_token: config.api_token.as_deref().map(Arc::from),
        max_body_bytes: config.max_body_bytes,
        body_timeout: config.body_timeout,
        submits: Arc::new(tokio::sync::Semaphore::new(config.max_concurrent_submits)),
        max_concurrent_submits: config.max_concurrent_submits,
        submit_queue_wait: config.submit_queue_wait,
        limits: config.limits,
    };
    let app = crate::http::router(state);
    let limits = crate::net::ConnLimits {
        header_read_timeout: config.header_read_timeout,
        idle_timeout: config.idle_timeout,
        max_connections: config.max_connections,
    };
    let server = tokio::spawn(crate::net::serve(listener, app, limits, stop_rx.clone()));
    let workers = worker::Workers::spawn(
        store.clone(),
        worker::WorkerConfig {
            workers: config.workers,
            threads,
            max_job_seconds: config.max_job_seconds,
            flush_interval: config.flush_interval,
            poll_interval: config.poll_interval,
            max_job_records: config.limits.max_job_records,
            max_job_history_records: config.limits.max_job_history_records,
        },
        queue,
        stopping.clone(),
        stop_rx,
    );
    tracing::info!(%addr, db = %shown, workers = config.workers, threads, "slopedem service started");
    Ok(RunningService {
        _db_lock: db_lock,
        addr,
        store,
        stopping,
        stop_tx,
        server,
        workers,
    })
}

/// A database URL without its password, for logs and errors.
fn redact_url(url: &str) -> String {
    match (url.find("://"), url.rfind('@')) {
        (Some(scheme), Some(at)) if at > scheme => {
            let user_info = &url[scheme + 3..at];
            let user = user_info.split(':').next().unwrap_or("");
            format!("{}{user}:***{}", &url[..scheme + 3], &url[at..])
        }
        _ => url.to_string(),
    }
}

/// Takes an exclusive lock on `<db>.lock`: start-up recovery requeues every `running` job,
/// which is only right when no other server is using the same database file. The operating
/// system releases the lock when the process ends, however it ends.
fn lock_database(db: &std::path::Path) -> anyhow::Result<std::fs::File> {
    let mut name = db.as_os_str().to_owned();
    name.push(".lock");
    let path = PathBuf::from(name);
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .with_context(|| format!("opening {}", path.display()))?;
    match file.try_lock() {
        Ok(()) => Ok(file),
        Err(std::fs::TryLockError::WouldBlock) => anyhow::bail!(
            "{} is in use by another slopedem server (lock {}); one server per database file",
            db.display(),
            path.display()
        ),
        Err(std::fs::TryLockError::Error(e)) => {
            Err(e).with_context(|| format!("locking {}", path.display()))
        }
    }
}

/// `slopedem serve`: runs the service until SIGTERM or Ctrl-C, then stops cleanly.
pub fn serve(args: ServeArgs) -> anyhow::Result<()> {
    let _ = tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| {
                tracing_subscriber::EnvFilter::new("info,tower_http=warn,sqlx=warn")
            }),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .try_init();
    let config = ServiceConfig::from(args);
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("starting tokio")?;
    runtime.block_on(async {
        let service = start(config).await?;
        println!("slopedem listening on http://{}", service.addr());
        wait_for_signal().await;
        tracing::info!("stopping: no new claims, running jobs go back to the queue");
        service.shutdown().await
    })
}

/// Resolves on SIGTERM or Ctrl-C (SIGINT).
async fn wait_for_signal() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        match signal(SignalKind::terminate()) {
            Ok(mut term) => {
                tokio::select! {
                    _ = term.recv() => {}
                    _ = tokio::signal::ctrl_c() => {}
                }
            }
            Err(_) => {
                let _ = tokio::signal::ctrl_c().await;
            }
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
    }
}
