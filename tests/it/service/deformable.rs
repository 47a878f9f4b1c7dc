//! Deformable blocks through the service (contract 1.1 §7): a job of two deformable cubes on a
//! fixed base stores and serves each deformable block's `strain` (and none for the rigid
//! base), with the joint's π1 of its deformable contacts; a deformable scene asking for the
//! equilibrium start is rejected at submit, naming `control.initial`.

use super::harness::{config, Client, Server, TestDb};
use serde_json::{json, Value};
use std::time::Duration;

/// Young's modulus of the cubes, Pa, and the joints' kn, Pa/m (L·Kn/E = 1000).
const YOUNG: f64 = 1e8;
const KN: f64 = 1e11;

/// Two 1 m deformable cubes (ν 0.25) stacked on a fixed base, 0.02 s under gravity: under
/// half the column's first period (4H/c ≈ 0.04 s), so both are in compression at the end
/// (about 850 steps).
fn two_cubes(control: Value) -> String {
    let cube = |id: &str, z: f64| {
        json!({"id": id, "material": "rock", "box": {"center": [0, 0, z], "size": [1, 1, 1]},
               "deformable": {"young": YOUNG, "poisson": 0.25}})
    };
    json!({
        "version": 1,
        "label": "two deformable cubes on a fixed base",
        "gravity": [0, 0, -9.81],
        "materials": {"rock": {"density": 2600}},
        "joints": {"default": {"kn": KN, "ks": 0.5 * KN, "friction_deg": 40}},
        "blocks": [
            {"id": "base", "material": "rock", "fixed": true,
             "box": {"center": [0, 0, -0.5], "size": [3, 3, 1]}},
            cube("c0", 0.5),
            cube("c1", 1.5),
        ],
        "control": control,
    })
    .to_string()
}

/// A block's `strain` as six finite numbers.
fn strain_of(b: &Value) -> [f64; 6] {
    let s = b["strain"]
        .as_array()
        .unwrap_or_else(|| panic!("{} has no strain: {b}", b["id"]));
    assert_eq!(s.len(), 6, "{b}");
    let mut e = [0.0; 6];
    for (k, x) in s.iter().enumerate() {
        e[k] = x.as_f64().expect("a number");
        assert!(e[k].is_finite(), "{b}");
    }
    e
}

async fn a_deformable_job_serves_the_strain_of_its_deformable_blocks(db: TestDb) {
    let server = Server::start(config(&db.path));
    let client = Client::new(&server);
    let id = client
        .submit(&two_cubes(
            json!({"duration": 0.02, "damping": {"mass": 0.1}}),
        ))
        .await;
    let job = client.wait_finished(&id, Duration::from_secs(120)).await;
    assert_eq!(job["status"], "done", "{job}");

    let result = client.get("/v1/jobs/{id}/result", &[&id], "").await;
    assert_eq!(result.status, 200, "{}", result.text);
    let blocks = result.json["blocks"].as_array().expect("blocks");
    let by_id = |id: &str| {
        blocks
            .iter()
            .find(|b| b["id"] == id)
            .unwrap_or_else(|| panic!("{id} in the result"))
    };
    let base = by_id("base");
    assert!(
        base.get("strain").is_none(),
        "a rigid block has no strain: {base}"
    );
    for id in ["c0", "c1"] {
        let e = strain_of(by_id(id));
        // Compressed vertically under the weight above; with ν 0.25 it bulges sideways.
        assert!(e[2] < 0.0, "{id}: ezz {e:?}");
        assert!(e[0] > 0.0 && e[1] > 0.0, "{id}: {e:?}");
    }
    // The default start of a deformable scene is at_rest.
    assert_eq!(
        result.json["diagnostics"]["settings"]["initial"], "at_rest",
        "{}",
        result.json["diagnostics"]["settings"]
    );
    // π1 of the joint: E/(L·Kn) of its deformable contacts (both of them LP to LP or LP to
    // the base, all with the joint's kn: no indentation).
    let pi1 = result.json["joints"]["default"]["pi1"]
        .as_f64()
        .expect("pi1 of a joint of deformable contacts");
    let want = YOUNG / KN;
    assert!((pi1 - want).abs() < 1e-9 * want, "pi1 {pi1} vs {want}");

    // The stored block states carry the same strain.
    let stored = client.get("/v1/jobs/{id}/blocks", &[&id], "").await;
    assert_eq!(stored.status, 200, "{}", stored.text);
    for b in stored.json["blocks"].as_array().expect("blocks") {
        assert_eq!(
            b.get("strain"),
            by_id(b["id"].as_str().expect("id")).get("strain")
        );
    }
    server.shutdown();
}

async fn a_deformable_scene_asking_for_the_equilibrium_start_is_422(db: TestDb) {
    let mut cfg = config(&db.path);
    cfg.workers = 0;
    let server = Server::start(cfg);
    let client = Client::new(&server);
    let r = client
        .post(
            "/v1/jobs",
            &[],
            Some(&two_cubes(
                json!({"duration": 0.02, "initial": "equilibrium"}),
            )),
        )
        .await;
    assert_eq!(r.status, 422, "{}", r.text);
    assert_eq!(r.code(), "invalid_scene", "{}", r.text);
    assert_eq!(r.path(), Some("control.initial"), "{}", r.text);
    // Nothing was queued.
    let list = client.get("/v1/jobs", &[], "").await;
    assert_eq!(list.status, 200, "{}", list.text);
    assert_eq!(
        list.json["jobs"].as_array().map(Vec::len),
        Some(0),
        "{}",
        list.text
    );
    server.shutdown();
}

crate::both_stores!(
    a_deformable_job_serves_the_strain_of_its_deformable_blocks,
    a_deformable_scene_asking_for_the_equilibrium_start_is_422,
);
