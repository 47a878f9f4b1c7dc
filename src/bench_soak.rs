//! `slopedem bench soak` (issue 19): a live `slopedem serve` (this binary, a child process,
//! `--workers 2`) on a fresh SQLite file, under random valid, invalid, huge and slow requests
//! and cancels for `--seconds`, killed with SIGKILL and restarted every `--restart-every`
//! seconds. At the end it lets the queue drain, reads every job back, kills the server once
//! more and runs `PRAGMA integrity_check` on the file. It prints one JSON document: counts by
//! status code, the server's RSS curve, `/healthz` latency, what became of every acknowledged
//! job (lost, duplicated, unfinished, by final status) and the integrity check.
//!
//! A submission is acknowledged when it got 202. Each valid submission carries an
//! `Idempotency-Key` (also its label): one whose answer was lost to a kill is retried with the
//! same key after the restart, and must come back as the same job, never as a second one.

use anyhow::{bail, Context as _};
use serde_json::{json, Value};
use std::collections::{BTreeMap, HashMap};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

/// The scene valid submissions vary.
const SCENE: &str = include_str!("../examples/sliding-block.json");

/// `slopedem bench soak` arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchSoakArgs {
    /// How long to fire requests, s.
    #[arg(long, default_value_t = 600)]
    pub seconds: u64,
    /// Seconds between kill -9 restarts of the server.
    #[arg(long, default_value_t = 60)]
    pub restart_every: u64,
    /// Concurrent clients.
    #[arg(long, default_value_t = 4)]
    pub clients: u32,
    /// Directory for the database (default: a temporary one, removed at the end).
    #[arg(long)]
    pub dir: Option<PathBuf>,
    /// Seed of the request mix.
    #[arg(long, default_value_t = 19)]
    pub seed: u64,
}

/// What every task shares: where the server is, and what was seen.
struct Soak {
    addr: Mutex<SocketAddr>,
    pid: Mutex<u32>,
    statuses: Mutex<BTreeMap<String, u64>>,
    acked: Mutex<HashMap<String, String>>,
    health_ms: Mutex<Vec<f64>>,
    rss: Mutex<Vec<(f64, u64)>>,
    t0: Instant,
}

impl Soak {
    fn addr(&self) -> SocketAddr {
        *self.addr.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn count(&self, key: String) {
        *self
            .statuses
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .entry(key)
            .or_insert(0) += 1;
    }

    fn ack(&self, key: &str, id: &str) -> Option<String> {
        let mut acked = self.acked.lock().unwrap_or_else(|e| e.into_inner());
        match acked.get(key) {
            Some(old) if old != id => Some(old.clone()),
            _ => {
                acked.insert(key.to_string(), id.to_string());
                None
            }
        }
    }

    fn random_acked(&self, r: u64) -> Option<String> {
        let acked = self.acked.lock().unwrap_or_else(|e| e.into_inner());
        (!acked.is_empty()).then(|| acked.values().nth(r as usize % acked.len()).cloned())?
    }
}

/// A small deterministic generator (xorshift64*), one per client.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    fn below(&mut self, n: u64) -> u64 {
        self.next() % n.max(1)
    }
}

/// Runs the soak and prints its report.
pub fn bench_soak(args: BenchSoakArgs) -> anyhow::Result<()> {
    let tmp = tempfile_dir(&args)?;
    let db = tmp.path.join("soak.db");
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    let report = rt.block_on(run(&args, &db))?;
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}

/// The database directory: `--dir`, or a temporary one removed on drop.
struct Dir {
    path: PathBuf,
    remove: bool,
}

impl Drop for Dir {
    fn drop(&mut self) {
        if self.remove {
            let _ = std::fs::remove_dir_all(&self.path);
        }
    }
}

fn tempfile_dir(args: &BenchSoakArgs) -> anyhow::Result<Dir> {
    if let Some(d) = &args.dir {
        std::fs::create_dir_all(d)?;
        return Ok(Dir {
            path: d.clone(),
            remove: false,
        });
    }
    let path = std::env::temp_dir().join(format!("slopedem-soak-{}", std::process::id()));
    std::fs::create_dir_all(&path)?;
    Ok(Dir { path, remove: true })
}

/// Starts `slopedem serve` on the database; returns the child and its address.
fn spawn_server(db: &Path) -> anyhow::Result<(std::process::Child, SocketAddr)> {
    use std::io::BufRead;
    let mut child = std::process::Command::new(std::env::current_exe()?)
        .args([
            "serve",
            "--bind",
            "127.0.0.1:0",
            "--workers",
            "2",
            "--threads",
            "1",
        ])
        .args(["--max-job-seconds", "8", "--max-body-mb", "4"])
        .args([
            "--header-read-timeout-secs",
            "2",
            "--body-timeout-secs",
            "3",
        ])
        .arg("--db")
        .arg(db)
        .env("RUST_LOG", "error")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .context("starting slopedem serve")?;
    let mut line = String::new();
    std::io::BufReader::new(child.stdout.take().context("stdout")?).read_line(&mut line)?;
    let url = line
        .trim()
        .strip_prefix("slopedem listening on http://")
        .with_context(|| format!("unexpected first line {line:?}"))?;
    Ok((child, url.parse()?))
}

async fn run(args: &BenchSoakArgs, db: &Path) -> anyhow::Result<Value> {
    let (mut child, addr) = spawn_server(db)?;
    let soak = Arc::new(Soak {
        addr: Mutex::new(addr),
        pid: Mutex::new(child.id()),
        statuses: Mutex::default(),
        acked: Mutex::default(),
        health_ms: Mutex::default(),
        rss: Mutex::default(),
        t0: Instant::now(),
    });
    let end = soak.t0 + Duration::from_secs(args.seconds);
    let mut tasks = Vec::new();
    for c in 0..args.clients {
        let (soak, seed) = (
            soak.clone(),
            args.seed.wrapping_mul(31).wrapping_add(u64::from(c)),
        );
        tasks.push(tokio::spawn(client(soak, Rng(seed | 1), end)));
    }
    tasks.push(tokio::spawn(health(soak.clone(), end)));
    tasks.push(tokio::spawn(rss(soak.clone(), end)));
    let mut restarts = 0u32;
    let mut next = soak.t0 + Duration::from_secs(args.restart_every);
    while next < end {
        tokio::time::sleep_until(next.into()).await;
        child.kill()?;
        child.wait()?;
        let (c, a) = spawn_server(db)?;
        child = c;
        *soak.addr.lock().unwrap_or_else(|e| e.into_inner()) = a;
        *soak.pid.lock().unwrap_or_else(|e| e.into_inner()) = child.id();
        restarts += 1;
        next += Duration::from_secs(args.restart_every);
    }
    for t in tasks {
        t.await?;
    }
    let jobs = drain(&soak, Duration::from_secs(300)).await?;
    let labels = listed_labels(soak.addr()).await?;
    child.kill()?;
    child.wait()?;
    let integrity = integrity_check(db).await?;
    Ok(report(&soak, args, restarts, jobs, labels, integrity))
}

/// The labels of every stored job (the whole list, page by page), with their counts.
async fn listed_labels(addr: SocketAddr) -> anyhow::Result<BTreeMap<String, u64>> {
    let mut labels = BTreeMap::new();
    let mut cursor: Option<String> = None;
    loop {
        let path = match &cursor {
            Some(c) => format!("/v1/jobs?limit=200&cursor={c}"),
            None => "/v1/jobs?limit=200".to_string(),
        };
        let (status, body) = request(addr, "GET", &path, &[], b"").await?;
        if status != 200 {
            bail!("GET {path} answered {status}");
        }
        let page: Value = serde_json::from_slice(&body)?;
        for j in page["jobs"].as_array().into_iter().flatten() {
            let label = j["label"].as_str().unwrap_or_default().to_string();
            *labels.entry(label).or_insert(0) += 1;
        }
        match page["next_cursor"].as_str() {
            Some(c) => cursor = Some(c.to_string()),
            None => return Ok(labels),
        }
    }
}

/// One client: random requests until `end`.
async fn client(soak: Arc<Soak>, mut rng: Rng, end: Instant) {
    let mut retry: Option<(String, String)> = None;
    while Instant::now() < end {
        let r = rng.below(100);
        let key = match retry.take() {
            Some(k) => k,
            None if r < 30 => (format!("soak-{:016x}", rng.next()), valid_scene(&mut rng)),
            None => {
                other_request(&soak, &mut rng, r).await;
                continue;
            }
        };
        let outcome = submit(&soak, &key.0, &key.1).await;
        if outcome.is_err() {
            // The server was killed mid-request: the same key again, once it is back.
            tokio::time::sleep(Duration::from_millis(500)).await;
            retry = Some(key);
        }
    }
}

/// A valid scene: short runs mostly, a slow one (until the wall-time limit) sometimes.
fn valid_scene(rng: &mut Rng) -> String {
    let mut v: Value = serde_json::from_str(SCENE).unwrap_or(Value::Null);
    if rng.below(60) == 0 {
        v["control"]["duration"] = json!(1e9);
        v["control"]["max_steps"] = json!(20_000_000);
        v["control"]["record_every"] = json!(100);
    } else {
        v["control"]["max_steps"] = json!(200 + rng.below(3000));
    }
    v.to_string()
}

/// Submits with an idempotency key; Err when no answer came (the server went away).
async fn submit(soak: &Soak, key: &str, scene: &str) -> Result<(), ()> {
    let mut v: Value = serde_json::from_str(scene).map_err(|_| ())?;
    v["label"] = json!(key);
    let body = v.to_string();
    let headers = [("Idempotency-Key", key)];
    match request(soak.addr(), "POST", "/v1/jobs", &headers, body.as_bytes()).await {
        Ok((status, body)) => {
            soak.count(status.to_string());
            if status == 202 || status == 200 {
                let id = serde_json::from_slice::<Value>(&body)
                    .ok()
                    .and_then(|v| v["id"].as_str().map(str::to_string));
                if let Some(id) = id {
                    if let Some(old) = soak.ack(key, &id) {
                        soak.count(format!("duplicate:{key}:{old}:{id}"));
                    }
                }
            }
            Ok(())
        }
        Err(_) => {
            soak.count("transport_error".into());
            Err(())
        }
    }
}

/// Everything but a valid submission: invalid, huge and slow requests, cancels and reads.
async fn other_request(soak: &Soak, rng: &mut Rng, r: u64) {
    let addr = soak.addr();
    let ct = [("Content-Type", "application/json")];
    let result = match r {
        30..=37 => request(addr, "POST", "/v1/jobs", &[], b"{\"version\": 1,").await,
        38..=41 => {
            request(
                addr,
                "POST",
                "/v1/jobs",
                &[],
                format!("{SCENE} xyz").as_bytes(),
            )
            .await
        }
        42..=44 => {
            let h = [("Content-Type", "text/plain")];
            request(addr, "POST", "/v1/jobs", &h, SCENE.as_bytes()).await
        }
        45..=49 => {
            let bad = SCENE.replace("2600.0", "-1.0");
            request(addr, "POST", "/v1/jobs", &ct, bad.as_bytes()).await
        }
        50..=52 => {
            // Over the record budget: the default max_steps recorded every step.
            let mut v: Value = serde_json::from_str(SCENE).unwrap_or(Value::Null);
            v["control"]["record_every"] = json!(1);
            v["control"]["max_steps"] = json!(50_000_000);
            request(addr, "POST", "/v1/jobs", &ct, v.to_string().as_bytes()).await
        }
        53..=54 => {
            let huge = vec![b' '; 5 << 20];
            request(addr, "POST", "/v1/jobs", &ct, &huge).await
        }
        55..=56 => slow_headers(addr).await,
        57..=58 => slow_body(addr).await,
        59..=68 => match soak.random_acked(rng.next()) {
            Some(id) => request(addr, "POST", &format!("/v1/jobs/{id}/cancel"), &[], b"").await,
            None => continue_later().await,
        },
        69..=88 => match soak.random_acked(rng.next()) {
            Some(id) => {
                let route = [
                    "",
                    "/energy?limit=500",
                    "/slides?step=100",
                    "/summary",
                    "/result",
                ][rng.below(5) as usize];
                request(addr, "GET", &format!("/v1/jobs/{id}{route}"), &[], b"").await
            }
            None => continue_later().await,
        },
        89..=94 => request(addr, "GET", "/v1/jobs?limit=50", &[], b"").await,
        _ => request(addr, "GET", "/v1/nope", &[], b"").await,
    };
    match result {
        Ok((SKIPPED, _)) => soak.count("skipped (no acknowledged job yet)".into()),
        Ok((CLOSED, _)) => soak.count("closed without an answer (slow head)".into()),
        Ok((status, _)) => soak.count(status.to_string()),
        Err(_) => soak.count("transport_error".into()),
    }
}

/// Pseudo-statuses of [`other_request`]: nothing was sent, or the server closed silently.
const SKIPPED: u16 = 0;
const CLOSED: u16 = 1;

async fn continue_later() -> anyhow::Result<(u16, Vec<u8>)> {
    tokio::time::sleep(Duration::from_millis(50)).await;
    Ok((SKIPPED, Vec::new()))
}

/// Half a request head, then silence past the header-read timeout: the server closes it.
async fn slow_headers(addr: SocketAddr) -> anyhow::Result<(u16, Vec<u8>)> {
    let mut s = TcpStream::connect(addr).await?;
    s.write_all(b"POST /v1/jobs HTTP/1.1\r\nHost: soak\r\n")
        .await?;
    read_response(s, Duration::from_secs(10))
        .await
        .or(Ok((CLOSED, Vec::new())))
}

/// A body sent a few bytes every half second, past the body timeout: 408.
async fn slow_body(addr: SocketAddr) -> anyhow::Result<(u16, Vec<u8>)> {
    let mut s = TcpStream::connect(addr).await?;
    s.write_all(b"POST /v1/jobs HTTP/1.1\r\nHost: soak\r\nContent-Type: application/json\r\nContent-Length: 1000\r\n\r\n")
        .await?;
    for _ in 0..10 {
        if s.write_all(b"{\"a\":  ").await.is_err() {
            break;
        }
        tokio::time::sleep(Duration::from_millis(500)).await;
    }
    read_response(s, Duration::from_secs(10)).await
}

/// `GET /healthz` every 100 ms: its latency (only answers count; a restart is not latency).
async fn health(soak: Arc<Soak>, end: Instant) {
    while Instant::now() < end {
        let t = Instant::now();
        if let Ok((200, _)) = request(soak.addr(), "GET", "/healthz", &[], b"").await {
            let ms = t.elapsed().as_secs_f64() * 1e3;
            soak.health_ms
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .push(ms);
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// The server's resident set every second.
async fn rss(soak: Arc<Soak>, end: Instant) {
    while Instant::now() < end {
        let pid = *soak.pid.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(kib) = vm_rss_kib(pid) {
            let t = soak.t0.elapsed().as_secs_f64();
            soak.rss
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .push((t, kib));
        }
        tokio::time::sleep(Duration::from_secs(1)).await;
    }
}

fn vm_rss_kib(pid: u32) -> Option<u64> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = text.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Waits until every acknowledged job is finished (at most `limit`); returns each one's final
/// view (Null when the server does not know it).
async fn drain(soak: &Soak, limit: Duration) -> anyhow::Result<HashMap<String, Value>> {
    let ids: Vec<String> = soak
        .acked
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .values()
        .cloned()
        .collect();
    let t0 = Instant::now();
    let mut seen = HashMap::new();
    loop {
        for id in &ids {
            if seen.get(id).is_some_and(|j: &Value| terminal(j)) {
                continue;
            }
            let (status, body) =
                request(soak.addr(), "GET", &format!("/v1/jobs/{id}"), &[], b"").await?;
            let job = if status == 200 {
                serde_json::from_slice(&body)?
            } else {
                Value::Null
            };
            seen.insert(id.clone(), job);
        }
        if seen.values().all(terminal) || t0.elapsed() > limit {
            return Ok(seen);
        }
        tokio::time::sleep(Duration::from_secs(1)).await;
    }
}

fn terminal(j: &Value) -> bool {
    matches!(j["status"].as_str(), Some("done" | "failed" | "cancelled")) || j.is_null()
}

async fn integrity_check(db: &Path) -> anyhow::Result<String> {
    use sqlx::sqlite::SqliteConnectOptions;
    use sqlx::ConnectOptions as _;
    let mut conn = SqliteConnectOptions::new().filename(db).connect().await?;
    let rows: Vec<String> = sqlx::query_scalar("PRAGMA integrity_check")
        .fetch_all(&mut conn)
        .await?;
    Ok(rows.join("; "))
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn report(
    soak: &Soak,
    args: &BenchSoakArgs,
    restarts: u32,
    jobs: HashMap<String, Value>,
    labels: BTreeMap<String, u64>,
    integrity: String,
) -> Value {
    // Every valid submission's label is its idempotency key: one key, one job.
    let stored_twice = labels.values().filter(|&&n| n > 1).count();
    let stored = labels.values().sum::<u64>();
    let mut health = soak
        .health_ms
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .clone();
    health.sort_by(f64::total_cmp);
    let rss = soak.rss.lock().unwrap_or_else(|e| e.into_inner()).clone();
    let max_rss = rss.iter().map(|r| r.1).max().unwrap_or(0);
    // One sample in five (every ~5 s) for the curve.
    let curve: Vec<Value> = rss
        .iter()
        .step_by(5)
        .map(|(t, kib)| json!([t.round(), kib >> 10]))
        .collect();
    let mut by_status: BTreeMap<String, u64> = BTreeMap::new();
    let (mut lost, mut unfinished, mut failed_without_reason) = (0, 0, 0);
    let mut reasons: BTreeMap<String, u64> = BTreeMap::new();
    for j in jobs.values() {
        match j["status"].as_str() {
            None => lost += 1,
            Some(s) => {
                *by_status.entry(s.to_string()).or_insert(0) += 1;
                if !terminal(j) {
                    unfinished += 1;
                }
                if s == "failed" {
                    let e = j["error"].as_str().unwrap_or("");
                    if e.is_empty() {
                        failed_without_reason += 1;
                    }
                    let head: String = e.chars().take(40).collect();
                    *reasons.entry(head).or_insert(0) += 1;
                }
            }
        }
    }
    let statuses = soak
        .statuses
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .clone();
    let duplicated = statuses
        .keys()
        .filter(|k| k.starts_with("duplicate:"))
        .count()
        + stored_twice;
    let codes: BTreeMap<&String, &u64> = statuses
        .iter()
        .filter(|(k, _)| !k.starts_with("duplicate:"))
        .collect();
    json!({
        "bench": "soak",
        "cores": std::thread::available_parallelism().map_or(1, |n| n.get()),
        "seconds": args.seconds,
        "workers": 2,
        "clients": args.clients,
        "restarts_kill_9": restarts,
        "requests_by_status": codes,
        "healthz_ms": {
            "samples": health.len(),
            "p50": percentile(&health, 0.5),
            "p99": percentile(&health, 0.99),
            "max": health.last().copied().unwrap_or(f64::NAN),
        },
        "rss_mb": {"max": max_rss >> 10, "curve_t_s_mb": curve},
        "jobs": {
            "acknowledged": jobs.len(),
            "stored": stored,
            "by_final_status": by_status,
            "lost": lost,
            "duplicated": duplicated,
            "unfinished": unfinished,
            "failed_without_reason": failed_without_reason,
            "failed_reasons": reasons,
        },
        "integrity_check": integrity,
    })
}

/// One request on its own connection (`Connection: close`); the status and the body (chunked
/// bodies decoded). Errors when the server is not there or goes away.
async fn request(
    addr: SocketAddr,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: &[u8],
) -> anyhow::Result<(u16, Vec<u8>)> {
    let mut s = tokio::time::timeout(Duration::from_secs(5), TcpStream::connect(addr)).await??;
    let mut head = format!(
        "{method} {path} HTTP/1.1\r\nHost: soak\r\nConnection: close\r\nContent-Length: {}\r\n",
        body.len()
    );
    for (k, v) in headers {
        head.push_str(&format!("{k}: {v}\r\n"));
    }
    if !body.is_empty()
        && headers
            .iter()
            .all(|(k, _)| !k.eq_ignore_ascii_case("content-type"))
    {
        head.push_str("Content-Type: application/json\r\n");
    }
    head.push_str("\r\n");
    s.write_all(head.as_bytes()).await?;
    // The server may answer (413, 415) before taking the whole body.
    let _ = s.write_all(body).await;
    read_response(s, Duration::from_secs(60)).await
}

async fn read_response(mut s: TcpStream, limit: Duration) -> anyhow::Result<(u16, Vec<u8>)> {
    let mut raw = Vec::new();
    tokio::time::timeout(limit, s.read_to_end(&mut raw)).await??;
    let split = raw
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .context("no response head")?;
    let head = String::from_utf8_lossy(&raw[..split]).to_string();
    let status: u16 = head
        .split(' ')
        .nth(1)
        .and_then(|s| s.parse().ok())
        .context("bad status line")?;
    let body = raw[split + 4..].to_vec();
    let chunked = head.lines().any(|l| {
        l.to_ascii_lowercase()
            .starts_with("transfer-encoding: chunked")
    });
    Ok((status, if chunked { dechunk(&body)? } else { body }))
}

fn dechunk(mut b: &[u8]) -> anyhow::Result<Vec<u8>> {
    let mut out = Vec::new();
    loop {
        let line = b
            .windows(2)
            .position(|w| w == b"\r\n")
            .context("chunk size")?;
        let size = usize::from_str_radix(std::str::from_utf8(&b[..line])?.trim(), 16)?;
        b = &b[line + 2..];
        if size == 0 {
            return Ok(out);
        }
        if b.len() < size + 2 {
            bail!("truncated chunk");
        }
        out.extend_from_slice(&b[..size]);
        b = &b[size + 2..];
    }
}
