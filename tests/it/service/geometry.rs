//! `GET /v1/jobs/{id}/geometry` (contract 1.1 §5) and `GET /v1/jobs/{id}/blocks?format=f32`:
//! 409 before set-up, then every block's polyhedron in the result's order, generated slope
//! blocks included; the f32 poses carry the same numbers as the JSON blocks.

use super::harness::{config, Client, Server, TestDb};
use std::time::Duration;

const PLANAR_SLOPE: &str = include_str!("../../../examples/planar-slope.json");

async fn geometry_before_set_up_is_409_and_after_it_is_every_block(db: TestDb) {
    let mut cfg = config(&db.path);
    cfg.workers = 0;
    let server = Server::start(cfg);
    let client = Client::new(&server);
    let id = client.submit(PLANAR_SLOPE).await;
    let early = client.get("/v1/jobs/{id}/geometry", &[&id], "").await;
    assert_eq!(early.status, 409, "{}", early.text);
    assert_eq!(early.code(), "geometry_not_ready");
    assert_eq!(early.path(), Some("id"));
    server.shutdown();

    // The same store with a worker: the job runs and its geometry is stored.
    let server = Server::start(config(&db.path));
    let client = Client::new(&server);
    let job = client.wait_finished(&id, Duration::from_secs(120)).await;
    assert_eq!(job["status"], "done", "{job}");
    let geometry = client.get("/v1/jobs/{id}/geometry", &[&id], "").await;
    assert_eq!(geometry.status, 200, "{}", geometry.text);
    let doc: slopedem_solver::geometry::GeometryDoc =
        serde_json::from_str(&geometry.text).expect("a typed geometry document");
    let blocks = client.get("/v1/jobs/{id}/blocks", &[&id], "").await.json;
    let blocks = blocks["blocks"].as_array().expect("blocks");
    assert_eq!(doc.blocks.len(), blocks.len());
    assert!(doc.blocks.len() >= 2, "a slope cuts several blocks");
    for (g, b) in doc.blocks.iter().zip(blocks) {
        assert_eq!(g.id, b["id"].as_str().expect("id"));
        assert_eq!(g.fixed, b["fixed"].as_bool().expect("fixed"));
        assert!(g.vertices.len() >= 4 && g.faces.len() >= 4, "{}", g.id);
    }
    // The same as `slopedem run --geometry` would give: the document of the same assembly.
    let mut scene = slopedem_solver::scene::parse_scene(PLANAR_SLOPE).expect("scene");
    let assembly = slopedem_solver::assembly::assemble(&mut scene).expect("assembles");
    assert_eq!(doc, slopedem_solver::geometry::GeometryDoc::of(&assembly));

    // Poses as f32: 10 per block, in the same order.
    let url = format!("{}/v1/jobs/{id}/blocks?format=f32", server.url());
    let r = reqwest::get(&url).await.expect("f32 poses");
    assert_eq!(r.status(), 200);
    assert_eq!(r.headers()["content-type"], "application/octet-stream");
    assert_eq!(r.headers()["x-floats-per-block"], "10");
    let bytes = r.bytes().await.expect("body");
    assert_eq!(bytes.len(), blocks.len() * 40);
    let f: Vec<f32> = bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    for (i, b) in blocks.iter().enumerate() {
        let o = &f[i * 10..i * 10 + 10];
        let d = b["displacement"].as_array().expect("displacement");
        for k in 0..3 {
            assert_eq!(o[k], d[k].as_f64().expect("number") as f32);
        }
        let flags = u8::from(b["sliding"] == true) | (u8::from(b["fixed"] == true) << 1);
        assert_eq!(o[9], f32::from(flags), "{}", b["id"]);
    }
    let bad = client
        .get("/v1/jobs/{id}/blocks", &[&id], "format=xml")
        .await;
    assert_eq!(bad.status, 400);
    assert_eq!(bad.path(), Some("format"));
    server.shutdown();
}

crate::both_stores!(geometry_before_set_up_is_409_and_after_it_is_every_block,);

/// `slopedem run SCENE --geometry FILE` writes the document the service serves.
#[test]
fn slopedem_run_writes_the_same_geometry_document() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scene = dir.path().join("planar-slope.json");
    std::fs::write(&scene, PLANAR_SLOPE).expect("write scene");
    let geometry = dir.path().join("geometry.json");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_slopedem"))
        .arg("run")
        .arg(&scene)
        .arg("--out")
        .arg(dir.path().join("result.json"))
        .arg("--geometry")
        .arg(&geometry)
        .output()
        .expect("slopedem run");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&geometry).expect("geometry written");
    let doc: slopedem_solver::geometry::GeometryDoc = serde_json::from_str(&text).expect("typed");
    let mut parsed = slopedem_solver::scene::parse_scene(PLANAR_SLOPE).expect("scene");
    let assembly = slopedem_solver::assembly::assemble(&mut parsed).expect("assembles");
    assert_eq!(doc, slopedem_solver::geometry::GeometryDoc::of(&assembly));
    // An unwritable path fails the run and says why.
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_slopedem"))
        .arg("run")
        .arg(&scene)
        .arg("--out")
        .arg(dir.path().join("result2.json"))
        .arg("--geometry")
        .arg(dir.path().join("no-such-dir/geometry.json"))
        .output()
        .expect("slopedem run");
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("cannot write"));
}
