//! `slopedem bench http`: a small load generator for the service and a store benchmark.
//!
//! It starts the real service in-process on 127.0.0.1 (port picked by the OS) with a fresh
//! SQLite file, or the PostgreSQL database given by `--db postgres://…` (use an empty,
//! throwaway database: the benchmark leaves its jobs there), and no workers (so the solver
//! does not compete for the cores), then measures
//! requests per second of `POST /v1/jobs` (a small scene) and `GET /v1/jobs/{id}` with a
//! fixed number of keep-alive HTTP/1.1 connections, and finally the time to store and read
//! back a long energy series through the store API. It prints one JSON line.
//! All traffic goes to the loopback address; every loop is bounded by `--requests`.

use crate::store::{self, EnergyQuery, JobProgress, NewJob, ProgressBatch};
use anyhow::{bail, Context as _};
use slopedem_solver::result::EnergyRecord;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use tokio::io::{AsyncBufReadExt, AsyncReadExt, AsyncWriteExt, BufReader};
use tokio::net::TcpStream;

/// The scene every `POST /v1/jobs` of the benchmark submits.
const SMALL_SCENE: &str = include_str!("../examples/sliding-block.json");

/// `slopedem bench http` arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchHttpArgs {
    /// Requests per measured route.
    #[arg(long, default_value_t = 20_000)]
    pub requests: u64,
    /// Concurrent keep-alive connections.
    #[arg(long, default_value_t = 16, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub concurrency: u32,
    /// Energy records to store and read back (0 skips the store benchmark).
    #[arg(long, default_value_t = 1_000_000)]
    pub energy_records: u64,
    /// Records per transaction when storing them (a running job flushes a few times a second).
    #[arg(long, default_value_t = 5_000, value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
    pub energy_batch: u32,
    /// SQLite durability of the measured service: `full` (what `serve` uses) or `normal`
    /// (to measure what durable commits cost).
    #[arg(long, value_enum, default_value_t = store::Durability::Full)]
    pub synchronous: store::Durability,
    /// Directory for the benchmark's database files (default: a new one under the system
    /// temp directory, removed afterwards).
    #[arg(long)]
    pub dir: Option<PathBuf>,
    /// A PostgreSQL URL (`postgres://…`, an empty throwaway database) to measure instead of
    /// SQLite files in `--dir`.
    #[arg(long)]
    pub db: Option<String>,
}

/// Result of one HTTP measurement.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RouteRate {
    /// Requests sent.
    pub requests: u64,
    /// Wall time, s.
    pub seconds: f64,
    /// Requests per second.
    pub per_second: f64,
    /// Median latency, ms.
    pub p50_ms: f64,
    /// 99th-percentile latency, ms.
    pub p99_ms: f64,
}

/// Result of the store benchmark.
#[derive(Debug, Clone, serde::Serialize)]
pub struct EnergyStoreTiming {
    /// Records written and read.
    pub records: u64,
    /// Records per write transaction.
    pub batch: u32,
    /// Time to store all records, s.
    pub write_seconds: f64,
    /// Time to read them all back in pages of the API's largest limit, s.
    pub read_seconds: f64,
    /// Database file size after the run, bytes (with the WAL); on PostgreSQL the energy
    /// table's size with its index.
    pub db_bytes: u64,
    /// Records stored per second.
    pub write_per_second: f64,
    /// Records read back per second.
    pub read_per_second: f64,
}

/// Runs the benchmark and prints one JSON line.
pub fn bench_http(args: BenchHttpArgs) -> anyhow::Result<()> {
    let (dir, remove) = match &args.dir {
        Some(d) => (d.clone(), false),
        None => {
            let nanos = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_nanos());
            (
                std::env::temp_dir().join(format!("slopedem-bench-{}-{nanos}", std::process::id())),
                true,
            )
        }
    };
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let outcome = runtime.block_on(run_all(&args, &dir));
    if remove {
        let _ = std::fs::remove_dir_all(&dir);
    }
    let line = outcome?;
    println!("{line}");
    Ok(())
}

async fn run_all(args: &BenchHttpArgs, dir: &Path) -> anyhow::Result<serde_json::Value> {
    let pg = args
        .db
        .as_deref()
        .filter(|d| store::postgres::is_postgres_url(d));
    if let (Some(d), None) = (&args.db, pg) {
        bail!("--db takes a postgres:// URL (SQLite files go in --dir), got {d:?}");
    }
    // On PostgreSQL the energy benchmark runs first, while its job is the only one to claim.
    let energy = match (args.energy_records, pg) {
        (0, _) => None,
        (n, Some(url)) => {
            Some(bench_energy_store_on(StoreAt::Postgres(url), n, args.energy_batch).await?)
        }
        (_, None) => None,
    };
    let http_db = pg.map_or_else(|| dir.join("http.db"), PathBuf::from);
    let mut config = crate::ServiceConfig::new(http_db);
    config.bind = "127.0.0.1:0".to_string();
    config.workers = 0;
    config.durability = args.synchronous;
    let service = crate::start(config).await?;
    let addr = service.addr();
    let body = SMALL_SCENE.as_bytes().to_vec();
    let post = measure(addr, args.requests, args.concurrency, move |_| Request {
        method: "POST",
        path: "/v1/jobs".to_string(),
        body: body.clone(),
    })
    .await
    .context("POST /v1/jobs")?;
    let ids = first_job_ids(addr).await?;
    let get = measure(addr, args.requests, args.concurrency, move |i| Request {
        method: "GET",
        path: format!("/v1/jobs/{}", ids[(i as usize) % ids.len()]),
        body: Vec::new(),
    })
    .await
    .context("GET /v1/jobs/{id}")?;
    service.shutdown().await?;

    let energy = match (args.energy_records, pg) {
        (0, _) | (_, Some(_)) => energy,
        (n, None) => Some(bench_energy_store(&dir.join("energy.db"), n, args.energy_batch).await?),
    };
    Ok(serde_json::json!({
        "bench": "http",
        "store": if pg.is_some() { "postgres" } else { "sqlite" },
        "cores": std::thread::available_parallelism().map_or(1, |n| n.get()),
        "concurrency": args.concurrency,
        "synchronous": format!("{:?}", args.synchronous).to_ascii_uppercase(),
        "post_jobs": post,
        "get_job": get,
        "energy_store": energy,
    }))
}

/// Stores `records` energy records of one job in transactions of `batch`, as a running job's
/// writer does, then reads them all back through [`store::JobStore::energy`] in pages of 100,000.
pub async fn bench_energy_store(
    db: &Path,
    records: u64,
    batch: u32,
) -> anyhow::Result<EnergyStoreTiming> {
    bench_energy_store_on(StoreAt::Sqlite(db), records, batch).await
}

/// Where [`bench_energy_store_on`] stores.
#[derive(Debug, Clone, Copy)]
pub enum StoreAt<'a> {
    /// A SQLite file.
    Sqlite(&'a Path),
    /// A PostgreSQL URL (an empty database: its first queued job must be the benchmark's).
    Postgres(&'a str),
}

/// [`bench_energy_store`] on either store.
pub async fn bench_energy_store_on(
    at: StoreAt<'_>,
    records: u64,
    batch: u32,
) -> anyhow::Result<EnergyStoreTiming> {
    let store: store::DynStore = match at {
        StoreAt::Sqlite(db) => std::sync::Arc::new(store::SqliteStore::open(db).await?),
        StoreAt::Postgres(url) => {
            std::sync::Arc::new(store::PgStore::open(url, store::PgOptions::default()).await?)
        }
    };
    let id = uuid::Uuid::now_v7();
    store
        .submit(NewJob {
            id,
            label: "energy store benchmark".into(),
            scene: SMALL_SCENE.into(),
            scene_hash: String::new(),
            body_hash: String::new(),
            idempotency_key: None,
            solver_version: slopedem_solver::SOLVER_VERSION.into(),
            block_ids: None,
        })
        .await?;
    let Some(job) = store.claim_next().await? else {
        bail!("the benchmark job was not claimable")
    };
    if job.lease.id != id {
        bail!(
            "the database already has queued jobs (claimed {}): give the benchmark an empty one",
            job.lease.id
        );
    }
    let record = |step: u64| EnergyRecord {
        step,
        time: step as f64 * 1.0e-5,
        kinetic: 1.0 / (1.0 + step as f64),
        kinetic_nonsliding: 0.5 / (1.0 + step as f64),
        sliding_blocks: (step % 3) as u32,
    };
    let started = Instant::now();
    let mut step = 0;
    while step < records {
        let end = (step + u64::from(batch)).min(records);
        let batch = ProgressBatch {
            energy: (step..end).map(|s| (0, record(s))).collect(),
            slide_flags: Vec::new(),
            progress: JobProgress {
                trial: 0,
                step: end,
                time: end as f64 * 1.0e-5,
                kinetic: 0.0,
                bracket: None,
            },
            geometry: None,
            ..ProgressBatch::default()
        };
        store.record_progress(&job.lease, &batch).await?;
        step = end;
    }
    let write_seconds = started.elapsed().as_secs_f64();

    let started = Instant::now();
    let (mut from, mut read) = (0u64, 0u64);
    loop {
        let page = store
            .energy(
                id,
                EnergyQuery {
                    trial: 0,
                    from_step: from,
                    to_step: None,
                    limit: 100_000,
                },
            )
            .await?;
        let Some(last) = page.last() else { break };
        if last.step + 1 != from + page.len() as u64 || *last != record(last.step) {
            bail!(
                "energy read back differs from what was written near step {}",
                last.step
            );
        }
        read += page.len() as u64;
        from = last.step + 1;
    }
    let read_seconds = started.elapsed().as_secs_f64();
    if read != records {
        bail!("stored {records} energy records, read back {read}");
    }
    // Leave no running job behind (a shared database's other servers would wait for its lease).
    store
        .finish(
            &job.lease,
            crate::store::Finish::Failed("energy store benchmark"),
        )
        .await?;
    let db_bytes = match at {
        StoreAt::Sqlite(db) => [db.to_path_buf(), db.with_extension("db-wal")]
            .iter()
            .filter_map(|p| std::fs::metadata(p).ok())
            .map(|m| m.len())
            .sum(),
        StoreAt::Postgres(url) => {
            let pool = sqlx::PgPool::connect(url).await?;
            let bytes: i64 = sqlx::query_scalar("SELECT pg_total_relation_size('energy')")
                .fetch_one(&pool)
                .await?;
            pool.close().await;
            u64::try_from(bytes).unwrap_or(0)
        }
    };
    store.close().await?;
    Ok(EnergyStoreTiming {
        records,
        batch,
        write_seconds,
        read_seconds,
        db_bytes,
        write_per_second: records as f64 / write_seconds.max(1e-9),
        read_per_second: records as f64 / read_seconds.max(1e-9),
    })
}

/// One request of the load generator.
struct Request {
    method: &'static str,
    path: String,
    body: Vec<u8>,
}

/// Sends `total` requests over `concurrency` keep-alive connections; every response must be 2xx.
async fn measure<F>(
    addr: SocketAddr,
    total: u64,
    concurrency: u32,
    make: F,
) -> anyhow::Result<RouteRate>
where
    F: Fn(u64) -> Request + Send + Sync + Clone + 'static,
{
    let started = Instant::now();
    let mut tasks = Vec::new();
    for c in 0..u64::from(concurrency) {
        let make = make.clone();
        tasks.push(tokio::spawn(async move {
            let mut conn = Connection::open(addr).await?;
            let mut latencies = Vec::new();
            let mut i = c;
            while i < total {
                let t = Instant::now();
                let status = conn.send(&make(i)).await?;
                if !(200..300).contains(&status) {
                    bail!("request {i} answered {status}");
                }
                latencies.push(t.elapsed());
                i += u64::from(concurrency);
            }
            anyhow::Ok(latencies)
        }));
    }
    let mut latencies: Vec<Duration> = Vec::new();
    for t in tasks {
        latencies.extend(t.await??);
    }
    let seconds = started.elapsed().as_secs_f64();
    latencies.sort();
    let pct = |p: f64| {
        latencies
            .get(((latencies.len() as f64 - 1.0) * p).round() as usize)
            .map_or(0.0, |d| d.as_secs_f64() * 1e3)
    };
    Ok(RouteRate {
        requests: latencies.len() as u64,
        seconds,
        per_second: latencies.len() as f64 / seconds,
        p50_ms: pct(0.5),
        p99_ms: pct(0.99),
    })
}

/// Up to 100 job ids from the list route.
async fn first_job_ids(addr: SocketAddr) -> anyhow::Result<Vec<String>> {
    let mut conn = Connection::open(addr).await?;
    let status = conn
        .send(&Request {
            method: "GET",
            path: "/v1/jobs?limit=100".into(),
            body: Vec::new(),
        })
        .await?;
    if status != 200 {
        bail!("GET /v1/jobs answered {status}");
    }
    let list: serde_json::Value = serde_json::from_slice(&conn.body)?;
    let ids: Vec<String> = list["jobs"]
        .as_array()
        .map(|jobs| {
            jobs.iter()
                .filter_map(|j| j["id"].as_str().map(str::to_string))
                .collect()
        })
        .unwrap_or_default();
    if ids.is_empty() {
        bail!("no jobs to read");
    }
    Ok(ids)
}

/// A minimal HTTP/1.1 keep-alive client (the service always sends Content-Length).
struct Connection {
    stream: BufReader<TcpStream>,
    body: Vec<u8>,
}

impl Connection {
    async fn open(addr: SocketAddr) -> anyhow::Result<Connection> {
        let stream = TcpStream::connect(addr).await?;
        stream.set_nodelay(true)?;
        Ok(Connection {
            stream: BufReader::new(stream),
            body: Vec::new(),
        })
    }

    /// Sends one request and reads the whole response; returns the status code.
    async fn send(&mut self, req: &Request) -> anyhow::Result<u16> {
        let head = format!(
            "{} {} HTTP/1.1\r\nHost: bench\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n",
            req.method,
            req.path,
            req.body.len()
        );
        let s = self.stream.get_mut();
        s.write_all(head.as_bytes()).await?;
        s.write_all(&req.body).await?;
        let mut line = String::new();
        self.stream.read_line(&mut line).await?;
        let status: u16 = line
            .split(' ')
            .nth(1)
            .and_then(|s| s.parse().ok())
            .context("bad status line")?;
        let mut length = 0usize;
        loop {
            line.clear();
            if self.stream.read_line(&mut line).await? == 0 {
                bail!("connection closed in the headers");
            }
            let l = line.trim_end();
            if l.is_empty() {
                break;
            }
            if let Some((k, v)) = l.split_once(':') {
                if k.eq_ignore_ascii_case("content-length") {
                    length = v.trim().parse().context("bad content-length")?;
                }
            }
        }
        self.body.resize(length, 0);
        self.stream.read_exact(&mut self.body).await?;
        Ok(status)
    }
}
