//! `slopedem bench history`: what `control.history` costs a job (issue 15). It starts the
//! real service in-process on a fresh SQLite file with one worker, runs the benchmark's
//! jointed slope (`slopedem bench slope`'s generator, about `--blocks` blocks) for `--steps`
//! steps without a history and with `{"blocks": "all", "every": E}`, alternately `--repeats`
//! times, and prints one JSON line: the median job wall times (claim to finish), their ratio,
//! the history records stored, and the bytes they took in the database file (growth of
//! `page_count × page_size` over the job, less that of the run without a history).

use crate::store::{JobStatus, NewJob};
use anyhow::{bail, Context as _};
use serde_json::json;
use sqlx::sqlite::SqliteConnectOptions;
use sqlx::ConnectOptions as _;
use std::time::{Duration, Instant};

/// Options of `slopedem bench history`.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchHistoryArgs {
    /// Target number of blocks of the slope.
    #[arg(long, default_value_t = 10_000)]
    pub blocks: u64,
    /// Steps of each run.
    #[arg(long, default_value_t = 200)]
    pub steps: u64,
    /// `control.history.every` (and `record_every`) of the run with a history.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..))]
    pub every: u64,
    /// Runs of each kind (alternating), at least 1.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u64).range(1..=100))]
    pub repeats: u64,
    /// Solver threads (default all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// One measured job.
struct Measured {
    seconds: f64,
    db_bytes: i64,
    records: i64,
}

/// Runs the benchmark and prints its JSON line.
pub fn bench_history(args: BenchHistoryArgs) -> anyhow::Result<()> {
    let rt = tokio::runtime::Runtime::new()?;
    let line = rt.block_on(run(&args))?;
    println!("{line}");
    Ok(())
}

async fn run(args: &BenchHistoryArgs) -> anyhow::Result<serde_json::Value> {
    let dir = std::env::temp_dir().join(format!("slopedem-bench-history-{}", uuid::Uuid::now_v7()));
    std::fs::create_dir_all(&dir)?;
    let result = measure(args, &dir).await;
    let _ = std::fs::remove_dir_all(&dir);
    result
}

async fn measure(
    args: &BenchHistoryArgs,
    dir: &std::path::Path,
) -> anyhow::Result<serde_json::Value> {
    let db = dir.join("history.db");
    let mut config = crate::ServiceConfig::new(db.clone());
    config.bind = "127.0.0.1:0".into();
    config.workers = 1;
    config.threads = args.threads;
    config.poll_interval = Duration::from_millis(20);
    config.max_body_bytes = 1 << 30;
    let service = crate::start(config).await?;
    let mut reader = SqliteConnectOptions::new()
        .filename(&db)
        .read_only(true)
        .connect()
        .await?;
    let spacing = slopedem_bench::slope::SPACING_FOR_10K * (1e4 / args.blocks as f64).cbrt();
    let mut scene = slopedem_bench::slope::slope_document(spacing);
    scene["control"] = json!({"duration": 1e9, "max_steps": args.steps,
        "record_every": args.every, "initial": "at_rest", "stop": {"mode": "none"}});
    let mut with = scene.clone();
    with["control"]["history"] = json!({"blocks": "all", "every": args.every});
    let (mut plain_runs, mut history_runs) = (Vec::new(), Vec::new());
    let mut blocks = 0;
    for _ in 0..args.repeats {
        plain_runs.push(job(&service, &mut reader, &scene).await?);
        let m = job(&service, &mut reader, &with).await?;
        blocks = m.records as u64 / (args.steps.div_ceil(args.every) + 1);
        history_runs.push(m);
    }
    service.shutdown().await?;
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let plain_s = median(&mut plain_runs.iter().map(|m| m.seconds).collect());
    let history_s = median(&mut history_runs.iter().map(|m| m.seconds).collect());
    let plain_bytes = median(&mut plain_runs.iter().map(|m| m.db_bytes as f64).collect());
    let history_bytes = median(&mut history_runs.iter().map(|m| m.db_bytes as f64).collect());
    let records = history_runs[0].records;
    Ok(json!({
        "bench": "history",
        "cores": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
        "threads": args.threads,
        "blocks": blocks,
        "steps": args.steps,
        "every": args.every,
        "repeats": args.repeats,
        "history_records": records,
        "job_seconds_without": plain_s,
        "job_seconds_with": history_s,
        "ratio": history_s / plain_s,
        "db_bytes_without": plain_bytes,
        "db_bytes_with": history_bytes,
        "bytes_per_record": (history_bytes - plain_bytes) / records.max(1) as f64,
    }))
}

/// Submits `scene` through the store, waits for its worker, and measures it.
async fn job(
    service: &crate::RunningService,
    reader: &mut sqlx::SqliteConnection,
    scene: &serde_json::Value,
) -> anyhow::Result<Measured> {
    let text = scene.to_string();
    let parsed = slopedem_solver::scene::parse_scene(&text).context("bench scene")?;
    let id = uuid::Uuid::now_v7();
    let before = db_bytes(reader).await?;
    service
        .store()
        .submit(NewJob {
            id,
            label: "bench history".into(),
            scene: text,
            scene_hash: parsed.canonical_hash(),
            body_hash: id.to_string(),
            idempotency_key: None,
            solver_version: slopedem_solver::SOLVER_VERSION.into(),
            block_ids: None,
        })
        .await?;
    let mut started = None;
    let t0 = Instant::now();
    loop {
        let job = service.store().job(id).await?.context("the job")?;
        if job.status == JobStatus::Running && started.is_none() {
            started = Some(Instant::now());
        }
        if job.status.is_terminal() {
            if job.status != JobStatus::Done {
                bail!("bench job ended {}: {:?}", job.status.as_str(), job.error);
            }
            break;
        }
        if t0.elapsed() > Duration::from_secs(3600) {
            bail!("bench job still {} after an hour", job.status.as_str());
        }
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    let seconds = started.unwrap_or(t0).elapsed().as_secs_f64();
    let records: i64 = sqlx::query_scalar(
        "SELECT COUNT(*) FROM histories WHERE job = (SELECT seq FROM jobs WHERE id = ?1)",
    )
    .bind(id.to_string())
    .fetch_one(&mut *reader)
    .await?;
    Ok(Measured {
        seconds,
        db_bytes: db_bytes(reader).await? - before,
        records,
    })
}

/// The database's size as this connection sees it (the WAL's pages included).
async fn db_bytes(reader: &mut sqlx::SqliteConnection) -> anyhow::Result<i64> {
    let pages: i64 = sqlx::query_scalar("PRAGMA page_count")
        .fetch_one(&mut *reader)
        .await?;
    let size: i64 = sqlx::query_scalar("PRAGMA page_size")
        .fetch_one(&mut *reader)
        .await?;
    Ok(pages * size)
}
