//! The real binary: `slopedem serve` stops cleanly on SIGTERM (running job requeued, exit 0),
//! and after `kill -9` the next server finishes the job with clean history.

use super::faults::{endless_scene, scene_taking};
use super::harness::{config, spawn_serve, Client, Server, TestDb};
use slopedem_solver::analysis::{run, NoObserver, RunOptions};
use std::path::Path;
use std::process::{Child, Command};
use std::time::{Duration, Instant};

/// A `slopedem serve` child process, killed if the test ends early.
struct ServeProcess {
    child: Child,
    url: String,
}

impl ServeProcess {
    fn start(db: &Path) -> ServeProcess {
        let args = [
            "--workers",
            "1",
            "--threads",
            "1",
            "--lease-seconds",
            "5",
            "--db",
        ];
        let mut args: Vec<&std::ffi::OsStr> = args.iter().map(std::ffi::OsStr::new).collect();
        args.push(db.as_os_str());
        let (child, url) = spawn_serve(&args);
        ServeProcess { child, url }
    }

    fn signal(&self, sig: libc::c_int) {
        let pid = libc::pid_t::try_from(self.child.id()).expect("pid fits");
        // SAFETY: kill(2) with the pid of our own child and a valid signal number.
        let rc = unsafe { libc::kill(pid, sig) };
        assert_eq!(rc, 0, "kill({pid}, {sig}) failed");
    }

    fn wait(&mut self, timeout: Duration) -> std::process::ExitStatus {
        let t0 = Instant::now();
        loop {
            if let Some(status) = self.child.try_wait().expect("try_wait") {
                return status;
            }
            assert!(
                t0.elapsed() < timeout,
                "slopedem serve did not exit within {timeout:?}"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for ServeProcess {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

async fn wait_running_with_history(c: &Client, id: &str) {
    c.wait_for(id, Duration::from_secs(30), |j| {
        j["status"] == "running" && j["progress"]["step"].as_u64() > Some(0)
    })
    .await;
    let t0 = Instant::now();
    while c.get("/v1/jobs/{id}/energy", &[id], "limit=1").await.json["records"]
        .as_array()
        .unwrap()
        .is_empty()
    {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "no energy history appeared"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

async fn sigterm_requeues_the_running_job_and_exits_zero(db: TestDb) {
    let mut serve = ServeProcess::start(&db.path);
    let c = Client::for_url(&serve.url);
    assert_eq!(c.get("/healthz", &[], "").await.status, 200);
    let id = c.submit(&endless_scene()).await;
    wait_running_with_history(&c, &id).await;
    serve.signal(libc::SIGTERM);
    let status = serve.wait(Duration::from_secs(5));
    assert!(status.success(), "exit status {status}");

    let mut cfg = config(&db.path);
    cfg.workers = 0;
    let server = Server::start(cfg);
    let c = Client::new(&server);
    let job = c.get("/v1/jobs/{id}", &[&id], "").await.json;
    assert_eq!(
        (job["status"].as_str(), job["attempts"].as_u64()),
        (Some("queued"), Some(0)),
        "{job}"
    );
    assert!(
        c.get("/v1/jobs/{id}/energy", &[&id], "").await.json["records"]
            .as_array()
            .unwrap()
            .is_empty()
    );
    server.shutdown();
}

async fn after_kill_9_the_next_server_finishes_the_job_with_clean_history(db: TestDb) {
    let scene = scene_taking(1.0);
    let mut serve = ServeProcess::start(&db.path);
    let c = Client::for_url(&serve.url);
    let id = c.submit(&scene).await;
    wait_running_with_history(&c, &id).await;
    serve.signal(libc::SIGKILL);
    serve.wait(Duration::from_secs(5));

    let server = Server::start(config(&db.path));
    let c = Client::new(&server);
    let job = c.wait_finished(&id, Duration::from_secs(60)).await;
    assert_eq!(
        (job["status"].as_str(), job["attempts"].as_u64()),
        (Some("done"), Some(2)),
        "{job}"
    );
    let got: Vec<slopedem_solver::result::EnergyRecord> = c
        .all_energy(&id, 100_000)
        .await
        .into_iter()
        .map(|r| serde_json::from_value(r).unwrap())
        .collect();
    let parsed = slopedem_solver::scene::parse_scene(&scene).unwrap();
    let expected = run(
        parsed,
        &RunOptions {
            threads: Some(1),
            max_wall_seconds: None,
            stream_energy: false,
            max_history_records: None,
            interrupt: Default::default(),
        },
        &mut NoObserver,
    )
    .unwrap();
    assert_eq!(got, expected.energy, "the history is the run's, once");
    server.shutdown();
}

#[test]
fn bench_http_prints_one_json_line_with_rates_and_store_timings() {
    let out = Command::new(env!("CARGO_BIN_EXE_slopedem"))
        .args([
            "bench",
            "http",
            "--requests",
            "200",
            "--concurrency",
            "4",
            "--energy-records",
            "20000",
        ])
        .output()
        .expect("slopedem bench http");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let line: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON line");
    assert_eq!(line["bench"], "http");
    assert!(line["cores"].as_u64().unwrap() >= 1);
    for route in ["get_job", "post_jobs"] {
        assert_eq!(line[route]["requests"], 200, "{route}");
        assert!(line[route]["per_second"].as_f64().unwrap() > 0.0, "{route}");
    }
    assert_eq!(line["energy_store"]["records"], 20000);
    assert!(line["energy_store"]["read_seconds"].as_f64().unwrap() > 0.0);
}

#[test]
fn bench_soak_loses_and_duplicates_no_job_across_kill_9_restarts() {
    let out = Command::new(env!("CARGO_BIN_EXE_slopedem"))
        .args(["bench", "soak", "--seconds", "16", "--restart-every", "6"])
        .output()
        .expect("slopedem bench soak");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).expect("a JSON report");
    assert_eq!(r["bench"], "soak");
    assert_eq!(r["restarts_kill_9"], 2, "{r}");
    let jobs = &r["jobs"];
    assert!(jobs["acknowledged"].as_u64().unwrap() > 0, "{r}");
    for k in ["lost", "duplicated", "unfinished", "failed_without_reason"] {
        assert_eq!(jobs[k], 0, "{k}: {r}");
    }
    assert_eq!(jobs["stored"], jobs["acknowledged"], "{r}");
    assert_eq!(r["integrity_check"], "ok", "{r}");
    let codes = r["requests_by_status"].as_object().unwrap();
    assert!(codes.keys().all(|k| !k.starts_with('5')), "{r}");
    for k in ["202", "400", "413", "415", "422"] {
        assert!(codes.contains_key(k), "no {k}: {r}");
    }
}

crate::both_stores!(
    sigterm_requeues_the_running_job_and_exits_zero,
    after_kill_9_the_next_server_finishes_the_job_with_clean_history,
);
