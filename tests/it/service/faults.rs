//! Cancel, wall-time limits, clean shutdown and crash recovery, against the real solver.

use super::harness::{
    config, in_process, sliding_block_with, Client, Server, TestDb, SLIDING_BLOCK,
};
use serde_json::json;
use slopedem_solver::result::EnergyRecord;
use std::time::{Duration, Instant};

/// The sliding block, running until stopped (minutes here; 50 M steps at most, so its
/// 1,000,002 energy records stay within the default `--max-job-records`).
pub fn endless_scene() -> String {
    sliding_block_with(json!({"duration": 1.0e5, "max_steps": 50_000_000u64, "record_every": 50}))
}

/// The sliding block with `max_steps` chosen so that the run takes about `seconds` here.
pub fn scene_taking(seconds: f64) -> String {
    // The step cost is timed on 200,000 steps of the same scene: the example's 3,928 steps
    // timed mostly its set-up, and a clean-clone CI run got a job 6 times shorter than asked
    // (0.16 s for 1 s), done before its first progress flush could show it running.
    const PROBE_STEPS: u64 = 200_000;
    let probe = sliding_block_with(
        json!({"duration": 1.0e5, "max_steps": PROBE_STEPS, "record_every": 20}),
    );
    let t0 = Instant::now();
    let run = in_process(&probe);
    let per_step = t0.elapsed().as_secs_f64() / run.steps.max(1) as f64;
    let steps = ((seconds / per_step) as u64).clamp(2_000, 40_000_000);
    sliding_block_with(json!({"duration": 1.0e5, "max_steps": steps, "record_every": 20}))
}

async fn wait_running_with_history(c: &Client, id: &str) {
    c.wait_for(id, Duration::from_secs(30), |j| {
        j["status"] == "running" && j["progress"]["step"].as_u64() > Some(0)
    })
    .await;
    let t0 = Instant::now();
    loop {
        let r = c.get("/v1/jobs/{id}/energy", &[id], "limit=1").await;
        if !r.json["records"].as_array().unwrap().is_empty() {
            return;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "no energy history appeared"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

fn records(v: &[serde_json::Value]) -> Vec<EnergyRecord> {
    v.iter()
        .map(|r| serde_json::from_value(r.clone()).expect("energy record"))
        .collect()
}

fn assert_clean_series(series: &[EnergyRecord]) {
    assert!(!series.is_empty());
    assert_eq!(series[0].step, 0);
    for w in series.windows(2) {
        assert!(
            w[0].step < w[1].step,
            "steps not strictly increasing: {} then {}",
            w[0].step,
            w[1].step
        );
    }
}

async fn cancel_stops_a_running_job_within_a_second_and_the_worker_goes_on(db: TestDb) {
    let server = Server::start(config(&db.path));
    let c = Client::new(&server);
    let id = c.submit(&endless_scene()).await;
    wait_running_with_history(&c, &id).await;

    // Polling shows the history and the progress growing while the job runs.
    let count = |r: &super::harness::Reply| r.json["records"].as_array().unwrap().len();
    let before = c.get("/v1/jobs/{id}/energy", &[&id], "limit=100000").await;
    let step_before = c.get("/v1/jobs/{id}", &[&id], "").await.json["progress"]["step"]
        .as_u64()
        .unwrap();
    tokio::time::sleep(Duration::from_millis(400)).await;
    let after = c.get("/v1/jobs/{id}/energy", &[&id], "limit=100000").await;
    let job = c.get("/v1/jobs/{id}", &[&id], "").await.json;
    assert!(
        count(&after) > count(&before),
        "history did not grow: {} then {}",
        count(&before),
        count(&after)
    );
    assert!(
        job["progress"]["step"].as_u64().unwrap() > step_before,
        "progress did not grow: {job}"
    );
    let last = after.json["records"].as_array().unwrap().last().unwrap()["step"]
        .as_u64()
        .unwrap();
    let next = after.json["next_from_step"]
        .as_u64()
        .expect("a running job's series continues");
    assert!(
        next > last,
        "next_from_step {next} after the last record {last}"
    );

    let t0 = Instant::now();
    let r = c.post("/v1/jobs/{id}/cancel", &[&id], None).await;
    assert_eq!(r.status, 202, "{}", r.text);
    assert_eq!(r.json["cancel_requested"], true);
    let job = c.wait_finished(&id, Duration::from_secs(5)).await;
    let took = t0.elapsed();
    assert_eq!(job["status"], "cancelled", "{job}");
    assert!(took < Duration::from_secs(1), "cancel took {took:?}");
    assert!(
        job["error"]
            .as_str()
            .unwrap()
            .contains("cancelled by request at step"),
        "{job}"
    );

    // The partial history stays readable and clean; there is no result.
    let series = records(&c.all_energy(&id, 100_000).await);
    assert_clean_series(&series);
    assert_eq!(c.get("/v1/jobs/{id}/result", &[&id], "").await.status, 409);
    assert_eq!(
        c.post("/v1/jobs/{id}/cancel", &[&id], None).await.status,
        409
    );

    // The worker is free again.
    let next = c.submit(SLIDING_BLOCK).await;
    assert_eq!(
        c.wait_finished(&next, Duration::from_secs(60)).await["status"],
        "done"
    );
    server.shutdown();
}

async fn wall_time_limits_end_a_job_as_failed_naming_the_limit(db: TestDb) {
    let mut cfg = config(&db.path);
    cfg.max_job_seconds = Some(0.4);
    let server = Server::start(cfg);
    let c = Client::new(&server);
    let scene_limited = sliding_block_with(
        json!({"duration": 1.0e5, "max_steps": 10_000_000u64, "max_wall_seconds": 0.2}),
    );
    let by_scene = c.submit(&scene_limited).await;
    let by_service = c.submit(&endless_scene()).await;
    for (id, limit) in [
        (&by_scene, "0.2 s (control.max_wall_seconds)"),
        (&by_service, "0.4 s (--max-job-seconds)"),
    ] {
        let job = c.wait_finished(id, Duration::from_secs(20)).await;
        assert_eq!(job["status"], "failed", "{job}");
        let error = job["error"].as_str().unwrap();
        assert!(
            error.contains("wall-time limit") && error.contains(limit),
            "{error}"
        );
    }
    server.shutdown();
}

async fn clean_shutdown_requeues_the_running_job_without_using_an_attempt(db: TestDb) {
    let server = Server::start(config(&db.path));
    let c = Client::new(&server);
    let id = c.submit(&endless_scene()).await;
    wait_running_with_history(&c, &id).await;
    let t0 = Instant::now();
    server.shutdown();
    assert!(
        t0.elapsed() < Duration::from_secs(3),
        "shutdown took {:?}",
        t0.elapsed()
    );

    let mut cfg = config(&db.path);
    cfg.workers = 0;
    let server = Server::start(cfg);
    let c = Client::new(&server);
    let job = c.get("/v1/jobs/{id}", &[&id], "").await.json;
    assert_eq!(job["status"], "queued", "{job}");
    assert_eq!(job["attempts"], 0, "{job}");
    assert_eq!(job["progress"]["step"], 0, "{job}");
    let energy = c.get("/v1/jobs/{id}/energy", &[&id], "").await;
    assert!(
        energy.json["records"].as_array().unwrap().is_empty(),
        "partial history removed: {}",
        energy.text
    );
    server.shutdown();
}

async fn a_crashed_server_leaves_a_job_that_the_next_one_finishes_with_clean_history(db: TestDb) {
    let scene = scene_taking(1.0);
    let server = Server::start(config(&db.path));
    let c = Client::new(&server);
    let id = c.submit(&scene).await;
    wait_running_with_history(&c, &id).await;
    let partial = c.get("/v1/jobs/{id}/energy", &[&id], "limit=100000").await;
    assert!(!partial.json["records"].as_array().unwrap().is_empty());
    server.crash();

    let server = Server::start(config(&db.path));
    let c = Client::new(&server);
    let job = c.wait_finished(&id, Duration::from_secs(60)).await;
    assert_eq!(job["status"], "done", "{job}");
    assert_eq!(
        job["attempts"], 2,
        "one interrupted attempt, one that finished: {job}"
    );
    let series = records(&c.all_energy(&id, 100_000).await);
    assert_clean_series(&series);
    let expected = in_process(&scene);
    assert_eq!(
        series.len(),
        expected.energy.len(),
        "no record lost or duplicated"
    );
    assert_eq!(series, expected.energy);
    let blocks = c.get("/v1/jobs/{id}/blocks", &[&id], "").await;
    let b1 = &blocks.json["blocks"][1];
    assert_eq!(
        b1["displacement"][0].as_f64().unwrap().to_bits(),
        expected.blocks[1].displacement[0].to_bits()
    );
    server.shutdown();
}

crate::both_stores!(
    cancel_stops_a_running_job_within_a_second_and_the_worker_goes_on,
    wall_time_limits_end_a_job_as_failed_naming_the_limit,
    clean_shutdown_requeues_the_running_job_without_using_an_attempt,
    a_crashed_server_leaves_a_job_that_the_next_one_finishes_with_clean_history,
);
