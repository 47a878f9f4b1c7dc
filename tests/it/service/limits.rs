//! Issue 19, items 2, 4, 5, 7 and 10: resource budgets at submit (422 naming the field that
//! drives the estimate), the record budget of a running job, the retention of partial
//! history, the slope form's static checks at submit, polyhedron size limits, and a cancel
//! during set-up.

use super::harness::{config, Client, Server, TestDb, SLIDING_BLOCK};
use serde_json::{json, Value};
use std::time::{Duration, Instant};

fn scene_with(patch: impl FnOnce(&mut Value)) -> String {
    let mut v: Value = serde_json::from_str(SLIDING_BLOCK).unwrap();
    patch(&mut v);
    v.to_string()
}

async fn assert_422(c: &Client, body: &str, path: &str, words: &[&str]) {
    let t0 = Instant::now();
    let r = c.post("/v1/jobs", &[], Some(body)).await;
    assert_eq!((r.status, r.code()), (422, "invalid_scene"), "{}", r.text);
    assert_eq!(r.path(), Some(path), "{}", r.text);
    let message = r.json["error"]["message"].as_str().unwrap_or_default();
    for w in words {
        assert!(message.contains(w), "{w:?} not in {message:?}");
    }
    assert!(t0.elapsed() < Duration::from_secs(5), "{:?}", t0.elapsed());
}

/// A grid of `n`^3 unit boxes resting on a fixed base (the sliding block's materials).
fn grid(n: usize, lp_refine: u32) -> String {
    scene_with(|v| {
        let mut blocks = vec![v["blocks"][0].clone()];
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    blocks.push(json!({
                        "id": format!("g{i}_{j}_{k}"),
                        "material": "rock",
                        "box": {"center": [i as f64, j as f64, k as f64 + 0.5], "size": [1, 1, 1]}
                    }));
                }
            }
        }
        v["blocks"] = Value::Array(blocks);
        v["contacts"]["lp_refine"] = lp_refine.into();
    })
}

async fn budgets_are_checked_at_submit_and_name_the_driving_field(db: TestDb) {
    let mut cfg = config(&db.path);
    cfg.workers = 0;
    cfg.limits.max_block_vertices = 16;
    cfg.limits.max_vertices = 1000;
    let server = Server::start(cfg);
    let c = Client::new(&server);

    // The default max_steps with record_every 1: 10 M records, over the 2 M default.
    let every_step = scene_with(|v| {
        v["control"]["record_every"] = 1.into();
        v["control"].as_object_mut().unwrap().remove("max_steps");
    });
    assert_422(
        &c,
        &every_step,
        "control.record_every",
        &["10000002", "2000000", "--max-job-records"],
    )
    .await;
    // A fixed dt bounds the steps by duration / dt: 0.5 s / 1e-5 s = 50,000 records, accepted.
    let fixed_dt = scene_with(|v| {
        v["control"]["record_every"] = 1.into();
        v["control"]["dt"] = 1e-5.into();
    });
    let r = c.post("/v1/jobs", &[], Some(&fixed_dt)).await;
    assert_eq!(r.status, 202, "{}", r.text);

    // One polyhedron over --max-block-vertices: refused before its validation runs (these
    // vertices would not even make a valid solid).
    let many = scene_with(|v| {
        let vertices: Vec<Value> = (0..17).map(|i| json!([i, 0, 0])).collect();
        v["blocks"][1] = json!({"id": "p", "material": "rock",
            "polyhedron": {"vertices": vertices, "faces": [[0, 1, 2]]}});
    });
    assert_422(
        &c,
        &many,
        "blocks[1].polyhedron.vertices",
        &["17", "16", "--max-block-vertices"],
    )
    .await;
    // Faces that list more indices than a closed polyhedron of 16 vertices can (6 x 16).
    let listed = scene_with(|v| {
        let vertices: Vec<Value> = (0..8).map(|i| json!([i, 0, 0])).collect();
        let face: Vec<usize> = (0..8).collect();
        v["blocks"][1] = json!({"id": "p", "material": "rock",
            "polyhedron": {"vertices": vertices, "faces": vec![face; 13]}});
    });
    assert_422(&c, &listed, "blocks[1].polyhedron.faces", &["104", "96"]).await;
    // All blocks' vertices over --max-vertices (8 per box): 5^3 + 1 boxes are 1008.
    assert_422(&c, &grid(5, 0), "blocks", &["1008", "--max-vertices"]).await;
    server.shutdown();

    // lp_refine 5 on a 14^3 grid: issue 19 measured 1.65 GB; over a 1 GiB budget.
    let mut cfg = config(&db.path);
    cfg.workers = 0;
    cfg.limits.max_job_memory_bytes = 1 << 30;
    let server = Server::start(cfg);
    let c = Client::new(&server);
    assert_422(
        &c,
        &grid(14, 5),
        "contacts.lp_refine",
        &["lumped points", "1024 MiB", "--max-job-memory-mb"],
    )
    .await;
    // The same grid without refinement fits.
    let r = c.post("/v1/jobs", &[], Some(&grid(14, 0))).await;
    assert_eq!(r.status, 202, "{}", r.text);
    server.shutdown();
}

async fn slope_form_static_checks_run_at_submit(db: TestDb) {
    let mut cfg = config(&db.path);
    cfg.workers = 0;
    let server = Server::start(cfg);
    let c = Client::new(&server);
    let slope: Value =
        serde_json::from_str(include_str!("../../../examples/planar-slope.json")).unwrap();
    let with = |patch: &dyn Fn(&mut Value)| {
        let mut v = slope.clone();
        patch(&mut v);
        v.to_string()
    };
    assert_422(
        &c,
        &with(&|v| v["slope"]["domain"]["max"][2] = v["slope"]["domain"]["min"][2].clone()),
        "slope.domain.max",
        &["z"],
    )
    .await;
    assert_422(
        &c,
        &with(&|v| {
            let x0 = v["slope"]["surface"][0][0].clone();
            v["slope"]["surface"][1][0] = x0;
        }),
        "slope.surface[1]",
        &["increase"],
    )
    .await;
    assert_422(
        &c,
        &with(&|v| {
            v["slope"]["joint_sets"] =
                json!([{"dip_deg": 95, "dip_direction_deg": 90, "spacing": 2.0, "joint": "bedding"}])
        }),
        "slope.joint_sets[0].dip_deg",
        &["90"],
    )
    .await;
    assert_422(
        &c,
        &with(&|v| v["slope"]["planes"] = json!([{"dip_deg": -5, "dip_direction_deg": 90, "through": [0, 0, 0], "joint": v["slope"]["intact"].clone()}])),
        "slope.planes[0].dip_deg",
        &["90"],
    )
    .await;
    // Nothing was accepted.
    let list = c.get("/v1/jobs", &[], "").await;
    assert_eq!(
        list.json["jobs"].as_array().unwrap().len(),
        0,
        "{}",
        list.text
    );
    server.shutdown();
}

async fn a_job_over_its_record_budget_fails_and_keeps_its_history_marked_partial(db: TestDb) {
    // Accepted under the default budget (5,000 steps / record_every 1)...
    let long = scene_with(|v| {
        v["control"]["record_every"] = 1.into();
        v["control"]["max_steps"] = 5000.into();
        v["control"]["duration"] = 1000.0.into();
    });
    let mut cfg = config(&db.path);
    cfg.workers = 0;
    let server = Server::start(cfg);
    let c = Client::new(&server);
    let id = c.submit(&long).await;
    server.shutdown();
    // ...then run by a server whose budget is 300 records a run.
    let mut cfg = config(&db.path);
    cfg.limits.max_job_records = 300;
    let server = Server::start(cfg);
    let c = Client::new(&server);
    let job = c.wait_finished(&id, Duration::from_secs(60)).await;
    assert_eq!(job["status"], "failed", "{job}");
    let error = job["error"].as_str().unwrap();
    assert!(
        error.contains("record budget")
            && error.contains("--max-job-records")
            && error.contains("300"),
        "{error}"
    );
    // Retention: the partial history is kept, at most the budget, and marked partial.
    let page = c.get("/v1/jobs/{id}/energy", &[&id], "limit=100000").await;
    assert_eq!(page.status, 200, "{}", page.text);
    assert_eq!(page.json["records"].as_array().unwrap().len(), 300);
    assert_eq!(page.json["partial"], true, "{}", page.text);
    assert_eq!(page.json["attempt"], 1, "{}", page.text);
    assert!(page.json["next_from_step"].is_null(), "{}", page.text);
    let csv = c.get("/v1/jobs/{id}/energy", &[&id], "format=csv").await;
    assert_eq!(csv.status, 200);
    server.shutdown();

    // A done job's series is complete: not partial.
    let mut cfg = config(&db.path);
    cfg.limits.max_job_records = 300;
    let server = Server::start(cfg);
    let c = Client::new(&server);
    let short = scene_with(|v| v["control"]["max_steps"] = 2000.into());
    let id = c.submit(&short).await;
    let job = c.wait_finished(&id, Duration::from_secs(120)).await;
    assert_eq!(job["status"], "done", "{job}");
    let page = c.get("/v1/jobs/{id}/energy", &[&id], "limit=10").await;
    assert_eq!(page.json["partial"], false, "{}", page.text);
    server.shutdown();
}

/// A slope cut by three joint sets 0.7 m apart: many seconds of set-up (cutting, the contact
/// search, lumped points) on this machine, then 20 steps.
fn slow_set_up_slope() -> String {
    let mut slope: Value =
        serde_json::from_str(include_str!("../../../examples/planar-slope.json")).unwrap();
    slope["control"]["max_steps"] = 20.into();
    slope["slope"]["joint_sets"] = json!([
        {"dip_deg": 80, "dip_direction_deg": 90, "spacing": 0.7, "joint": "bedding"},
        {"dip_deg": 80, "dip_direction_deg": 0, "spacing": 0.7, "joint": "bedding"},
        {"dip_deg": 10, "dip_direction_deg": 45, "spacing": 0.7, "joint": "bedding"}
    ]);
    slope.to_string()
}

async fn a_job_cancelled_during_set_up_ends_cancelled(db: TestDb) {
    let server = Server::start(config(&db.path));
    let c = Client::new(&server);
    let id = c.submit(&slow_set_up_slope()).await;
    c.wait_for(&id, Duration::from_secs(30), |j| j["status"] == "running")
        .await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    let t0 = Instant::now();
    let r = c.post("/v1/jobs/{id}/cancel", &[&id], None).await;
    assert_eq!(r.status, 202, "cancelled while running: {}", r.text);
    let job = c.wait_finished(&id, Duration::from_secs(300)).await;
    // Set-up polls the cancel (the job's row every 250 ms on SQLite, the lease heartbeat on
    // PostgreSQL): it ends within a few seconds, not when set-up is over.
    let took = t0.elapsed();
    assert_eq!(job["status"], "cancelled", "{job}");
    assert_eq!(job["error"], "cancelled by request during set-up", "{job}");
    assert!(took < Duration::from_secs(5), "the cancel took {took:?}");
    server.shutdown();
}

async fn a_wall_time_limit_ends_set_up_as_failed(db: TestDb) {
    let mut cfg = config(&db.path);
    cfg.max_job_seconds = Some(1.0);
    let server = Server::start(cfg);
    let c = Client::new(&server);
    let id = c.submit(&slow_set_up_slope()).await;
    let t0 = Instant::now();
    let job = c.wait_finished(&id, Duration::from_secs(300)).await;
    assert_eq!(job["status"], "failed", "{job}");
    assert_eq!(
        job["error"], "wall-time limit of 1 s (--max-job-seconds) reached during set-up",
        "{job}"
    );
    assert!(t0.elapsed() < Duration::from_secs(6), "{:?}", t0.elapsed());
    server.shutdown();
}

async fn a_shutdown_during_set_up_requeues_the_job_at_once(db: TestDb) {
    let server = Server::start(config(&db.path));
    let c = Client::new(&server);
    let id = c.submit(&slow_set_up_slope()).await;
    c.wait_for(&id, Duration::from_secs(30), |j| j["status"] == "running")
        .await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    let t0 = Instant::now();
    server.shutdown();
    let took = t0.elapsed();
    assert!(took < Duration::from_secs(5), "shutdown took {took:?}");
    let mut cfg = config(&db.path);
    cfg.workers = 0;
    let server = Server::start(cfg);
    let c = Client::new(&server);
    let job = c.get("/v1/jobs/{id}", &[&id], "").await;
    assert_eq!(job.json["status"], "queued", "{}", job.text);
    server.shutdown();
}

crate::both_stores!(
    budgets_are_checked_at_submit_and_name_the_driving_field,
    slope_form_static_checks_run_at_submit,
    a_job_over_its_record_budget_fails_and_keeps_its_history_marked_partial,
    a_job_cancelled_during_set_up_ends_cancelled,
    a_wall_time_limit_ends_set_up_as_failed,
    a_shutdown_during_set_up_requeues_the_job_at_once,
);
