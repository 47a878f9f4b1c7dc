//! `GET /v1/jobs/{id}/history` and `/frames` (issue 15, contract 1.1 §4): a sliding block's
//! stored history is ½·a·t² at every record, pages in JSON and CSV without gaps or overlaps
//! and equals what `slopedem run` writes; the frame at the last step is `/blocks`; what is not
//! stored is a 409 naming `control.history`; the storage bound is enforced.

use super::harness::{config, Client, Reply, Server, TestDb};
use serde_json::{json, Value};
use slopedem_solver::result::HistoryRecord;
use std::time::Duration;

const G: f64 = 9.81;

/// A 1 m cube sliding on a fixed 30° base (φ 20°) from its equilibrium start, plus a second
/// free cube far away that rests on the base, with `history`.
fn sliding(history: Value) -> Value {
    let mut v = crate::physics::incline(30.0, 20.0, 1.0, 1.0, 1e10, 5e9);
    v["control"]["initial"] = json!("equilibrium");
    v["control"]["stop"] = json!({"mode": "none"});
    v["control"]["duration"] = json!(0.2);
    v["control"]["history"] = history;
    v
}

fn records(page: &Value) -> Vec<HistoryRecord> {
    serde_json::from_value(page["records"].clone()).expect("typed records")
}

/// Reads every JSON page of `block`'s history, `limit` at a time.
async fn json_pages(client: &Client, id: &str, block: &str, limit: u32) -> Vec<HistoryRecord> {
    let (mut all, mut from) = (Vec::new(), 0u64);
    loop {
        let q = format!("block={block}&limit={limit}&from_step={from}");
        let r = client.get("/v1/jobs/{id}/history", &[id], &q).await;
        assert_eq!(r.status, 200, "{}", r.text);
        assert_eq!(r.json["block"], block);
        let page = records(&r.json);
        assert!(page.len() <= limit as usize);
        assert!(
            page.iter().all(|x| x.step >= from),
            "a page starts at from_step"
        );
        all.extend(page);
        match r.json["next_from_step"].as_u64() {
            Some(next) => from = next,
            None => return all,
        }
    }
}

/// The same through CSV pages (`format=csv`, `X-Next-From-Step`).
async fn csv_pages(client: &Client, id: &str, block: &str, limit: u32) -> Vec<HistoryRecord> {
    let (mut all, mut from) = (Vec::new(), 0u64);
    loop {
        let q = format!("block={block}&limit={limit}&from_step={from}&format=csv");
        let r: Reply = client.get("/v1/jobs/{id}/history", &[id], &q).await;
        assert_eq!(r.status, 200, "{}", r.text);
        let mut lines = r.text.lines();
        assert_eq!(
            lines.next(),
            Some("step,time,dx,dy,dz,rx,ry,rz,vx,vy,vz,wx,wy,wz")
        );
        for line in lines {
            let f: Vec<&str> = line.split(',').collect();
            assert_eq!(f.len(), 14, "{line}");
            let mut v = [0.0; 12];
            for k in 0..12 {
                v[k] = f[k + 2].parse().expect("a number");
            }
            let rec = HistoryRecord::from_values(
                f[0].parse().expect("step"),
                f[1].parse().expect("time"),
                v,
            );
            all.push(rec);
        }
        match r.headers.get("x-next-from-step") {
            Some(next) => from = next.to_str().unwrap().parse().unwrap(),
            None => return all,
        }
    }
}

async fn history_pages_and_frames(db: TestDb) {
    let server = Server::start(config(&db.path));
    let client = Client::new(&server);
    let scene = sliding(json!({"blocks": "all", "every": 3}));
    let id = client.submit(&scene.to_string()).await;
    let job = client.wait_finished(&id, Duration::from_secs(120)).await;
    assert_eq!(job["status"], "done", "{job}");

    // What `slopedem run` would write for the same scene.
    let cli = crate::physics::run_value(&scene, Some(1));
    let expected = &cli.histories["b1"];
    assert!(expected.len() > 100, "several pages: {}", expected.len());

    let by_json = json_pages(&client, &id, "b1", 97).await;
    assert_eq!(
        &by_json, expected,
        "JSON pages: no gap, no overlap, the same records"
    );
    let by_csv = csv_pages(&client, &id, "b1", 250).await;
    assert_eq!(&by_csv, expected, "CSV pages round-trip every double");
    let steps: Vec<u64> = by_json.iter().map(|r| r.step).collect();
    assert!(steps.windows(2).all(|w| w[1] > w[0]));

    // ½·a·t² at every record (the equilibrium start holds the block at its static forces).
    let (t, phi) = (30f64.to_radians(), 20f64.to_radians());
    let a = G * (t.sin() - t.cos() * phi.tan());
    let end = 0.5 * a * cli.time * cli.time;
    for r in &by_json {
        let u = (r.displacement.iter().map(|x| x * x).sum::<f64>()).sqrt();
        assert!(
            (u - 0.5 * a * r.time * r.time).abs() <= 1e-9 * end,
            "step {}",
            r.step
        );
    }

    // The frame at the last step is /blocks; an earlier step gives the last history step ≤ it.
    let blocks = client.get("/v1/jobs/{id}/blocks", &[&id], "").await.json;
    let last = client.get("/v1/jobs/{id}/frames", &[&id], "").await;
    assert_eq!(last.status, 200, "{}", last.text);
    assert_eq!(last.json["step"], job["progress"]["step"]);
    let frame = last.json["blocks"].as_array().expect("blocks");
    let listed = blocks["blocks"].as_array().expect("blocks");
    assert_eq!(frame.len(), listed.len());
    for (f, b) in frame.iter().zip(listed) {
        assert_eq!(f["id"], b["id"]);
        assert_eq!(f["displacement"], b["displacement"], "{}", b["id"]);
        assert_eq!(f["rotation"], b["rotation"], "{}", b["id"]);
        assert_eq!(f["velocity"], b["velocity"], "{}", b["id"]);
    }
    // The f32 frame carries the same numbers, and each block's slide flag at that step.
    let url = format!("{}/v1/jobs/{id}/frames?step=100&format=f32", server.url());
    let r = reqwest::get(&url).await.expect("f32 frame");
    assert_eq!(r.status(), 200);
    assert_eq!(r.headers()["x-step"], "99");
    assert_eq!(r.headers()["x-floats-per-block"], "10");
    let bytes = r.bytes().await.expect("body");
    let f: Vec<f32> = bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    assert_eq!(f.len(), 10 * listed.len());
    let slides = client
        .get("/v1/jobs/{id}/slides", &[&id], "step=99")
        .await
        .json;
    let at_99 = by_json
        .iter()
        .find(|r| r.step == 99)
        .expect("step 99 recorded");
    for k in 0..3 {
        assert_eq!(f[10 + k], at_99.displacement[k] as f32);
        assert_eq!(f[13 + k], at_99.rotation[k] as f32);
        assert_eq!(f[16 + k], at_99.velocity[k] as f32);
    }
    let sliding = slides["blocks"][1]["sliding"] == true;
    assert!(sliding, "b1 slides from the start: {slides}");
    assert_eq!(
        (f[9], f[19]),
        (2.0, 1.0),
        "the base fixed, b1 sliding at step 99"
    );
    let mid = client.get("/v1/jobs/{id}/frames", &[&id], "step=100").await;
    assert_eq!(
        mid.json["step"], 99,
        "the last history step at or before 100"
    );
    let b1 = &mid.json["blocks"][1];
    assert_eq!(b1["id"], "b1");
    assert_eq!(b1["displacement"], json!(at_99.displacement));

    // A range: to_step bounds the page and the page says nothing follows.
    let r = client
        .get(
            "/v1/jobs/{id}/history",
            &[&id],
            "block=b1&from_step=30&to_step=60",
        )
        .await;
    let page = records(&r.json);
    assert_eq!(
        page.iter().map(|x| x.step).collect::<Vec<_>>(),
        (30..=60).step_by(3).collect::<Vec<_>>()
    );
    assert!(r.json["next_from_step"].is_null());
    server.shutdown();
}

fn assert_history_409(r: &Reply, words: &str) {
    assert_eq!(r.status, 409, "{}", r.text);
    assert_eq!(r.code(), "history_not_stored");
    assert_eq!(r.path(), Some("control.history"));
    let message = r.json["error"]["message"].as_str().expect("a message");
    assert!(message.contains(words), "{message}");
}

async fn what_is_not_stored_is_409_naming_control_history(db: TestDb) {
    let server = Server::start(config(&db.path));
    let client = Client::new(&server);
    let listed = client
        .submit(&sliding(json!({"blocks": ["b1"], "every": 50})).to_string())
        .await;
    let mut plain = sliding(Value::Null);
    plain["control"].as_object_mut().unwrap().remove("history");
    let none = client.submit(&plain.to_string()).await;
    for id in [&listed, &none] {
        let job = client.wait_finished(id, Duration::from_secs(120)).await;
        assert_eq!(job["status"], "done", "{job}");
    }
    let r = client
        .get("/v1/jobs/{id}/frames", &[&listed], "step=0")
        .await;
    assert_history_409(&r, "\"all\"");
    let r = client
        .get("/v1/jobs/{id}/history", &[&listed], "block=base")
        .await;
    assert_history_409(&r, "base");
    let ok = client
        .get("/v1/jobs/{id}/history", &[&listed], "block=b1")
        .await;
    assert_eq!(ok.status, 200, "{}", ok.text);
    let r = client
        .get("/v1/jobs/{id}/history", &[&none], "block=b1")
        .await;
    assert_history_409(&r, "control.history");
    let r = client.get("/v1/jobs/{id}/frames", &[&none], "").await;
    assert_history_409(&r, "control.history");
    let r = client.get("/v1/jobs/{id}/history", &[&listed], "").await;
    assert_eq!((r.status, r.path()), (400, Some("block")), "{}", r.text);
    let r = client
        .get("/v1/jobs/{id}/history", &[&listed], "block=b1&limit=0")
        .await;
    assert_eq!((r.status, r.path()), (400, Some("limit")), "{}", r.text);
    let unknown = uuid::Uuid::now_v7().to_string();
    let r = client
        .get("/v1/jobs/{id}/history", &[&unknown], "block=b1")
        .await;
    assert_eq!(r.status, 404, "{}", r.text);
    server.shutdown();
}

/// `--max-job-history-records`: refused at submit when `control.dt` makes the count known
/// (422), else the job ends failed before its first step with the same path; under it, runs.
async fn a_history_over_the_limit_is_refused(db: TestDb) {
    let mut cfg = config(&db.path);
    cfg.limits.max_job_history_records = 100;
    let server = Server::start(cfg);
    let client = Client::new(&server);
    let mut fixed_dt = sliding(json!({"blocks": "all", "every": 1}));
    fixed_dt["control"]["dt"] = json!(1e-4);
    let r = client
        .post("/v1/jobs", &[], Some(&fixed_dt.to_string()))
        .await;
    assert_eq!(r.status, 422, "{}", r.text);
    assert_eq!(r.path(), Some("control.history"), "{}", r.text);

    let automatic = sliding(json!({"blocks": "all", "every": 1}));
    let id = client.submit(&automatic.to_string()).await;
    let job = client.wait_finished(&id, Duration::from_secs(120)).await;
    assert_eq!(job["status"], "failed", "{job}");
    let error = job["error"].as_str().expect("an error");
    assert!(
        error.contains("control.history") && error.contains("100"),
        "{error}"
    );
    assert_eq!(
        job["progress"]["step"], 0,
        "refused before the first step: {job}"
    );

    let small = sliding(json!({"blocks": ["b1"], "every": 1000}));
    let id = client.submit(&small.to_string()).await;
    let job = client.wait_finished(&id, Duration::from_secs(120)).await;
    assert_eq!(job["status"], "done", "{job}");
    server.shutdown();
}

crate::both_stores!(
    history_pages_and_frames,
    what_is_not_stored_is_409_naming_control_history,
    a_history_over_the_limit_is_refused,
);
