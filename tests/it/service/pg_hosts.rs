//! Two `slopedem serve` processes (the real binary) on one PostgreSQL database: 12 jobs
//! submitted to both, one host killed with SIGKILL while it runs jobs. Every job ends done
//! exactly once, with a clean energy history and the in-process run's result, and the lease
//! records show that no job ever ran on two hosts at once.

use super::faults::scene_taking;
use super::harness::{in_process, spawn_serve, Client, TestDb};
use slopedem_solver::result::EnergyRecord;
use std::collections::BTreeMap;
use std::process::Child;
use std::time::{Duration, Instant};

/// The lease of the two hosts (short, so the killed host's jobs come back soon).
const LEASE_SECONDS: &str = "3";

struct Host {
    child: Child,
    url: String,
}

impl Host {
    fn start(db: &str, name: &str) -> Host {
        let args = [
            "--workers",
            "2",
            "--threads",
            "1",
            "--lease-seconds",
            LEASE_SECONDS,
            "--host-id",
            name,
            "--db",
            db,
        ];
        let args: Vec<&std::ffi::OsStr> = args.iter().map(std::ffi::OsStr::new).collect();
        let (child, url) = spawn_serve(&args);
        Host { child, url }
    }

    fn kill_9(&mut self) {
        let pid = libc::pid_t::try_from(self.child.id()).expect("pid fits");
        // SAFETY: kill(2) with the pid of our own child and a valid signal number.
        let rc = unsafe { libc::kill(pid, libc::SIGKILL) };
        assert_eq!(rc, 0, "kill -9 {pid}");
        self.child.wait().expect("killed host reaped");
    }
}

impl Drop for Host {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// One row of the lease history.
#[derive(Debug, sqlx::FromRow)]
struct LeaseRow {
    job: String,
    token: i64,
    attempt: i64,
    host: String,
    claimed_at: f64,
    expires_at: f64,
    last_write_at: Option<f64>,
    ended_at: Option<f64>,
    end_reason: Option<String>,
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_hosts_one_killed_every_job_done_once_never_on_two_hosts_at_once() {
    let db = TestDb::postgres();
    let scene = scene_taking(1.5);
    let expected = in_process(&scene);
    let mut a = Host::start(db.url(), "host-a");
    let b = Host::start(db.url(), "host-b");
    let (ca, cb) = (Client::for_url(&a.url), Client::for_url(&b.url));
    let mut ids = Vec::new();
    for i in 0..12 {
        let c = if i % 2 == 0 { &ca } else { &cb };
        ids.push(c.submit(&scene).await);
    }

    // Kill host-a once it is running jobs with stored history.
    let pool = sqlx::PgPool::connect(db.url()).await.expect("connect");
    let t0 = Instant::now();
    let victims: Vec<String> = loop {
        let running: Vec<String> = sqlx::query_scalar(
            "SELECT id::text FROM jobs j WHERE status = 'running' AND lease_host = 'host-a' \
             AND EXISTS (SELECT 1 FROM energy e WHERE e.job = j.seq)",
        )
        .fetch_all(&pool)
        .await
        .unwrap();
        if !running.is_empty() {
            break running;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "host-a never ran a job"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    };
    a.kill_9();
    let killed_at: f64 = sqlx::query_scalar("SELECT extract(epoch FROM now())::float8")
        .fetch_one(&pool)
        .await
        .unwrap();

    // Everything finishes through the survivor.
    for id in &ids {
        let job = cb.wait_finished(id, Duration::from_secs(180)).await;
        assert_eq!(job["status"], "done", "{job}");
    }
    for id in &ids {
        let series: Vec<EnergyRecord> = cb
            .all_energy(id, 100_000)
            .await
            .into_iter()
            .map(|r| serde_json::from_value(r).expect("energy record"))
            .collect();
        assert_eq!(
            series, expected.energy,
            "job {id}: the run's history, every step once"
        );
        let summary = cb.get("/v1/jobs/{id}/summary", &[id], "").await;
        assert_eq!(summary.json["outcome"], expected.outcome.as_str(), "{id}");
        assert_eq!(summary.json["steps"], expected.steps, "{id}");
        let blocks = cb.get("/v1/jobs/{id}/blocks", &[id], "").await;
        for (got, want) in blocks.json["blocks"]
            .as_array()
            .expect("blocks")
            .iter()
            .zip(&expected.blocks)
        {
            for k in 0..3 {
                assert_eq!(
                    got["displacement"][k].as_f64().unwrap().to_bits(),
                    want.displacement[k].to_bits(),
                    "job {id} block {}",
                    want.id
                );
            }
        }
    }

    // The lease records.
    let rows: Vec<LeaseRow> = sqlx::query_as(
        "SELECT j.id::text AS job, l.token, l.attempt, l.host, \
         extract(epoch FROM l.claimed_at)::float8 AS claimed_at, \
         extract(epoch FROM l.expires_at)::float8 AS expires_at, \
         extract(epoch FROM l.last_write_at)::float8 AS last_write_at, \
         extract(epoch FROM l.ended_at)::float8 AS ended_at, l.end_reason \
         FROM leases l JOIN jobs j ON j.seq = l.job ORDER BY l.job, l.token",
    )
    .fetch_all(&pool)
    .await
    .unwrap();
    let mut by_job: BTreeMap<&str, Vec<&LeaseRow>> = BTreeMap::new();
    for r in &rows {
        by_job.entry(r.job.as_str()).or_default().push(r);
    }
    assert_eq!(by_job.len(), 12, "every job was claimed");
    let mut taken_over = 0;
    for (job, leases) in &by_job {
        let done: Vec<_> = leases
            .iter()
            .filter(|l| l.end_reason.as_deref() == Some("done"))
            .collect();
        assert_eq!(
            done.len(),
            1,
            "job {job} ended done exactly once: {leases:#?}"
        );
        let last = leases.last().unwrap();
        assert_eq!(
            last.end_reason.as_deref(),
            Some("done"),
            "{job}: {leases:#?}"
        );
        if last.claimed_at >= killed_at || last.host == "host-b" {
            assert_eq!(
                last.host, "host-b",
                "{job}: after the kill only host-b runs"
            );
        }
        let attempts: i64 = sqlx::query_scalar("SELECT attempts FROM jobs WHERE id = $1::uuid")
            .bind(job)
            .fetch_one(&pool)
            .await
            .unwrap();
        assert_eq!(
            attempts,
            leases.len() as i64,
            "{job}: one attempt per claim"
        );
        for (n, l) in leases.iter().enumerate() {
            assert_eq!(l.attempt, n as i64 + 1, "{job}: attempts count up");
            let ended = l.ended_at.expect("every lease has ended");
            if l.end_reason.as_deref() == Some("expired") {
                assert_eq!(
                    l.host, "host-a",
                    "{job}: only the killed host's leases expire"
                );
                assert!(
                    l.expires_at <= ended,
                    "{job}: lease {} reaped before it ran out",
                    l.token
                );
            }
        }
        // One holder at a time: a lease ends, and its last write happens, before the next
        // claim of the same job.
        for w in leases.windows(2) {
            let (prev, next) = (w[0], w[1]);
            let prev_end = prev.ended_at.unwrap();
            assert!(
                prev_end <= next.claimed_at,
                "{job}: lease {} ({}) overlaps lease {} ({})",
                prev.token,
                prev.host,
                next.token,
                next.host
            );
            if let Some(w) = prev.last_write_at {
                assert!(w <= next.claimed_at, "{job}: a write after the takeover");
            }
            taken_over += 1;
        }
    }
    for v in &victims {
        let leases = &by_job[v.as_str()];
        assert_eq!(
            leases
                .iter()
                .map(|l| (l.host.as_str(), l.end_reason.as_deref()))
                .collect::<Vec<_>>(),
            vec![("host-a", Some("expired")), ("host-b", Some("done"))],
            "job {v} was running on host-a when it was killed"
        );
    }
    assert!(taken_over >= victims.len());
    // Time-overlap of the whole history per host: host-a never held a lease after its death
    // plus one lease time (its last renewal).
    let lease_s: f64 = LEASE_SECONDS.parse().unwrap();
    for r in rows.iter().filter(|r| r.host == "host-a") {
        assert!(r.claimed_at <= killed_at, "host-a claimed after it died");
        assert!(r.expires_at <= killed_at + lease_s + 0.5);
    }
    pool.close().await;
}
