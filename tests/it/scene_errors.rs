//! Every rejection names the JSON path and says what is wrong; `slopedem run` exits 2 with it.

use serde_json::{json, Value};
use slopedem_solver::scene::{parse_scene, SceneErrorKind};

fn base() -> Value {
    json!({
        "version": 1,
        "gravity": [0, 0, -9.81],
        "materials": {"rock": {"density": 2600.0}},
        "joints": {"default": {"kn": 1e10, "ks": 5e9, "friction_deg": 30}},
        "blocks": [
            {"id": "base", "material": "rock", "fixed": true, "box": {"center": [0, 0, -0.5], "size": [4, 4, 1]}},
            {"id": "b1", "material": "rock", "box": {"center": [0, 0, 0.5], "size": [1, 1, 1]}}
        ],
        "control": {"duration": 0.1}
    })
}

/// A unit cube as a polyhedron, faces counter-clockwise seen from outside.
fn cube_poly() -> Value {
    json!({
        "vertices": [[0,0,0],[1,0,0],[1,1,0],[0,1,0],[0,0,1],[1,0,1],[1,1,1],[0,1,1]],
        "faces": [[0,3,2,1],[4,5,6,7],[0,1,5,4],[1,2,6,5],[2,3,7,6],[3,0,4,7]]
    })
}

fn rejected(v: &Value) -> (String, String) {
    let e = parse_scene(&v.to_string()).expect_err("scene should be rejected");
    assert_eq!(e.kind, SceneErrorKind::InvalidScene);
    (e.path, e.message)
}

#[test]
fn a_valid_scene_and_a_valid_polyhedron_are_accepted() {
    parse_scene(&base().to_string()).unwrap();
    let mut v = base();
    v["blocks"][1] = json!({"id": "p", "material": "rock", "polyhedron": cube_poly()});
    parse_scene(&v.to_string()).unwrap();
}

#[test]
fn unknown_material_and_joint_are_named() {
    let mut v = base();
    v["blocks"][1]["material"] = json!("granite");
    let (p, m) = rejected(&v);
    assert_eq!(p, "blocks[1].material");
    assert!(m.contains("granite"));
    let mut v = base();
    v["contacts"] = json!({"joint": "fault"});
    assert_eq!(rejected(&v).0, "contacts.joint");
    let mut v = base();
    v["contacts"] = json!({"pairs": [{"a": "base", "b": "b1", "joint": "nope"}]});
    assert_eq!(rejected(&v).0, "contacts.pairs[0].joint");
    let mut v = base();
    v["contacts"] = json!({"pairs": [{"a": "base", "b": "zz", "joint": "default"}]});
    assert_eq!(rejected(&v).0, "contacts.pairs[0].b");
}

#[test]
fn duplicate_ids_density_friction_and_numbers() {
    let mut v = base();
    v["blocks"][1]["id"] = json!("base");
    let (p, m) = rejected(&v);
    assert_eq!(p, "blocks[1].id");
    assert!(m.contains("duplicate"));
    let mut v = base();
    v["materials"]["rock"]["density"] = json!(0.0);
    assert_eq!(rejected(&v).0, "materials.rock.density");
    let mut v = base();
    v["joints"]["default"]["friction_deg"] = json!(90.0);
    assert_eq!(rejected(&v).0, "joints.default.friction_deg");
    let mut v = base();
    v["joints"]["default"]["friction_deg"] = json!(-1.0);
    assert_eq!(rejected(&v).0, "joints.default.friction_deg");
    // 89° is fine (tan φ = 57, no overflow).
    let mut v = base();
    v["joints"]["default"]["friction_deg"] = json!(89.0);
    parse_scene(&v.to_string()).unwrap();
    // A number too large for f64 is not finite: rejected at its path.
    let text = base()
        .to_string()
        .replace("\"duration\":0.1", "\"duration\":1e999");
    let e = parse_scene(&text).unwrap_err();
    assert!(e.path.starts_with("control"), "{e}");
    let mut v = base();
    v["control"]["dt_factor"] = json!(0.5);
    assert_eq!(rejected(&v).0, "control.dt_factor");
    let mut v = base();
    v["blocks"][1]["box"]["size"][2] = json!(0.0);
    assert_eq!(rejected(&v).0, "blocks[1].box.size[2]");
}

#[test]
fn unknown_fields_and_wrong_types_are_named() {
    let mut v = base();
    v["joints"]["default"]["frictoin_deg"] = json!(30);
    let e = parse_scene(&v.to_string()).unwrap_err();
    assert_eq!(e.kind, SceneErrorKind::InvalidScene);
    assert!(e.path.starts_with("joints.default"), "{}", e.path);
    assert!(e.message.contains("frictoin_deg"));
    let mut v = base();
    v["blocks"][1]["box"]["center"] = json!("here");
    let e = parse_scene(&v.to_string()).unwrap_err();
    assert_eq!(e.path, "blocks[1].box.center");
    let e = parse_scene("{\"version\": 1,").unwrap_err();
    assert_eq!(e.kind, SceneErrorKind::MalformedJson);
}

#[test]
fn bad_polyhedra_name_the_face() {
    // Not closed: drop the top face.
    let mut p = cube_poly();
    p["faces"].as_array_mut().unwrap().remove(1);
    let mut v = base();
    v["blocks"][1] = json!({"id": "p", "material": "rock", "polyhedron": p});
    let (path, m) = rejected(&v);
    println!("not closed: {path}: {m}");
    assert!(path.starts_with("blocks[1].polyhedron"), "{path}");
    // Wrongly wound: reverse face 2.
    let mut p = cube_poly();
    p["faces"][2] = json!([4, 5, 1, 0]);
    let mut v = base();
    v["blocks"][1] = json!({"id": "p", "material": "rock", "polyhedron": p});
    let (path, m) = rejected(&v);
    println!("wound: {path}: {m}");
    assert!(path.starts_with("blocks[1].polyhedron.faces["), "{path}");
    // Not convex: push vertex 6 inward (the faces through it stop being planar/convex).
    let mut p = cube_poly();
    p["vertices"][6] = json!([0.5, 0.5, 0.5]);
    let mut v = base();
    v["blocks"][1] = json!({"id": "p", "material": "rock", "polyhedron": p});
    let (path, m) = rejected(&v);
    println!("concave: {path}: {m}");
    assert!(path.starts_with("blocks[1].polyhedron"), "{path}");
    // Zero volume: all vertices in one plane.
    let mut p = cube_poly();
    for i in 4..8 {
        p["vertices"][i][2] = json!(0.0);
    }
    let mut v = base();
    v["blocks"][1] = json!({"id": "p", "material": "rock", "polyhedron": p});
    let (path, m) = rejected(&v);
    println!("flat: {path}: {m}");
    assert!(path.starts_with("blocks[1].polyhedron"), "{path}");
    // Index out of range names the face.
    let mut p = cube_poly();
    p["faces"][3][0] = json!(42);
    let mut v = base();
    v["blocks"][1] = json!({"id": "p", "material": "rock", "polyhedron": p});
    assert_eq!(rejected(&v).0, "blocks[1].polyhedron.faces[3]");
}

#[test]
fn slopedem_run_exits_2_with_the_path_on_a_rejected_scene() {
    let dir = tempfile::tempdir().unwrap();
    let mut v = base();
    v["joints"]["default"]["friction_deg"] = json!(95);
    let path = dir.path().join("bad.json");
    std::fs::write(&path, v.to_string()).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_slopedem"))
        .arg("run")
        .arg(&path)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("joints.default.friction_deg"), "{err}");
}

#[test]
fn slopedem_run_warns_about_a_scene_over_the_service_budget_and_runs_it() {
    let dir = tempfile::tempdir().unwrap();
    let mut v: serde_json::Value =
        serde_json::from_str(include_str!("../../examples/sliding-block.json")).unwrap();
    // Up to 3,000,002 records by max_steps (the run itself ends at its duration, ~4,000 steps).
    v["control"]["record_every"] = json!(1);
    v["control"]["max_steps"] = json!(3_000_000);
    let path = dir.path().join("long.json");
    std::fs::write(&path, v.to_string()).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_slopedem"))
        .args(["run", "--threads", "1", "--out"])
        .arg(dir.path().join("r.json"))
        .arg(&path)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("warning: control.record_every") && err.contains("3000002"),
        "{err}"
    );
    // Within budget: no warning.
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/sliding-block.json");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_slopedem"))
        .args(["run", scene, "--threads", "1", "--out"])
        .arg(dir.path().join("r2.json"))
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(!String::from_utf8_lossy(&out.stderr).contains("warning"));
}

#[test]
fn slopedem_run_writes_the_result_document() {
    let dir = tempfile::tempdir().unwrap();
    let out_path = dir.path().join("r.json");
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/sliding-block.json");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_slopedem"))
        .args(["run", scene, "--threads", "1", "--out"])
        .arg(&out_path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: slopedem_solver::result::ResultDoc =
        serde_json::from_str(&std::fs::read_to_string(&out_path).unwrap()).unwrap();
    assert_eq!(r.outcome.as_str(), "unconverged");
    assert!(r.blocks.iter().any(|b| b.id == "b1" && b.sliding));
}

#[test]
fn a_factor_of_safety_search_names_its_bad_settings() {
    let mut v = base();
    v["control"]["analysis"] = json!("fos");
    for (fos, path) in [
        (json!({ "max_trials": 1 }), "control.fos.max_trials"),
        (json!({ "min": 2.0, "max": 1.0 }), "control.fos.max"),
        (json!({ "tolerance": 0.0 }), "control.fos.tolerance"),
        (
            json!({ "failure_displacement": -1.0 }),
            "control.fos.failure_displacement",
        ),
    ] {
        v["control"]["fos"] = fos.clone();
        let (p, m) = rejected(&v);
        assert_eq!(p, path, "{fos}: {m}");
    }
    v["control"]["fos"] = json!({ "max_trials": 2 });
    parse_scene(&v.to_string()).expect("two trials are enough to try both ends");
}

/// Issue 19, item 12: a subnormal density, or a block whose mass or inertia vanishes, made
/// the solver's mass matrix singular and panicked in set-up of a factor-of-safety run. Both
/// are rejected at validation, naming the field; a reasonable tiny block still passes.
#[test]
fn vanishing_densities_and_masses_are_rejected_not_run_into_a_panic() {
    let mut v = base();
    v["control"]["analysis"] = json!("fos");
    v["control"]["damping"] = json!({"mass": 0.1, "contact": 0.0});
    v["materials"]["rock"]["density"] = json!(1e-320);
    let (path, message) = rejected(&v);
    assert_eq!(path, "materials.rock.density", "{message}");
    assert!(message.contains("subnormal"), "{message}");

    // Normal density, but a block so small its mass and inertia underflow.
    v["materials"]["rock"]["density"] = json!(1e-290);
    v["blocks"][1]["box"]["size"] = json!([1e-4, 1e-4, 1e-4]);
    let (path, message) = rejected(&v);
    assert_eq!(path, "blocks[1]", "{message}");
    assert!(message.contains("mass"), "{message}");

    // Small but physical: a 1 mm grain of rock is fine.
    v["materials"]["rock"]["density"] = json!(2600.0);
    v["blocks"][1]["box"]["size"] = json!([1e-3, 1e-3, 1e-3]);
    parse_scene(&v.to_string()).unwrap();
}

#[test]
fn coincident_blocks_are_rejected_with_the_pair_named_in_linear_time() {
    // A copy of b1 shifted by a hair: the same block twice.
    let mut v = base();
    v["blocks"].as_array_mut().unwrap().push(json!({"id": "b2", "material": "rock", "box": {"center": [0, 0, 0.5000001], "size": [1, 1, 1]}}));
    let (path, message) = rejected(&v);
    assert_eq!(path, "blocks[2]");
    assert!(
        message.contains("\"b1\"") && message.contains("blocks[1]"),
        "{message}"
    );
    // A smaller block inside a larger one, centred on it.
    let mut v = base();
    v["blocks"].as_array_mut().unwrap().push(json!({"id": "small", "material": "rock", "box": {"center": [0, 0, 0.5], "size": [0.5, 0.5, 0.5]}}));
    assert_eq!(rejected(&v).0, "blocks[2]");
    // Side by side (touching faces) is fine, and so is a grid of them.
    let mut blocks = vec![v["blocks"][0].clone()];
    for i in 0..20 {
        for j in 0..20 {
            blocks.push(json!({"id": format!("g{i}_{j}"), "material": "rock",
                "box": {"center": [i as f64 * 0.2 - 1.9, j as f64 * 0.2 - 1.9, 0.1], "size": [0.2, 0.2, 0.2]}}));
        }
    }
    v["blocks"] = Value::Array(blocks);
    parse_scene(&v.to_string()).expect("a grid of touching boxes is valid");
    // Issue 19: 29,791 coincident boxes took 78 s in the contact search; now a quick 422.
    let mut v = base();
    let b1 = v["blocks"][1].clone();
    let mut blocks = vec![v["blocks"][0].clone()];
    for i in 0..29_791 {
        let mut b = b1.clone();
        b["id"] = json!(format!("c{i}"));
        blocks.push(b);
    }
    v["blocks"] = Value::Array(blocks);
    let t0 = std::time::Instant::now();
    assert_eq!(rejected(&v).0, "blocks[2]");
    assert!(
        t0.elapsed() < std::time::Duration::from_secs(2),
        "{:?}",
        t0.elapsed()
    );
}

/// The scene with one bolt from `head` to `anchor` (base: the fixed 4×4×1 slab under the
/// origin; b1: the unit cube on it).
fn with_bolt(head: [f64; 3], anchor: [f64; 3]) -> Value {
    let mut v = base();
    v["loads"] = json!({"bolts": [{"id": "B1", "head": head, "anchor": anchor,
                                    "stiffness": 1e8, "capacity": 1e5}]});
    v
}

#[test]
fn bad_loads_are_named_by_their_path() {
    // Water needs gravity along −z.
    let mut v = base();
    v["gravity"] = json!([1.0, 0.0, -9.81]);
    v["loads"] = json!({"water": {"level": 1.0}});
    let (p, m) = rejected(&v);
    assert_eq!(p, "loads.water");
    assert!(m.contains("gravity"), "{m}");
    // A level that is not finite cannot be written in JSON; an absurd one overflows to an error.
    let mut v = base();
    v["loads"] = json!({"water": {"level": 1.0}});
    let text = v.to_string().replace("\"level\":1.0", "\"level\":1e999");
    let e = parse_scene(&text).expect_err("1e999 is rejected");
    assert_eq!(e.path, "loads.water.level", "{e}");
    // A profile whose x does not increase.
    let mut v = base();
    v["loads"] = json!({"water": {"profile": [[0.0, 1.0], [0.0, 2.0]]}});
    assert_eq!(rejected(&v).0, "loads.water.profile[1]");
    // A bolt end in no block, on two blocks, both ends in one block; a negative capacity.
    let (p, m) = rejected(&with_bolt([0.0, 0.0, 0.5], [9.0, 9.0, 9.0]));
    assert_eq!(p, "loads.bolts[0].anchor");
    assert!(m.contains("no block"), "{m}");
    let (p, m) = rejected(&with_bolt([0.0, 0.0, 0.0], [0.0, 0.0, -0.5]));
    assert_eq!(p, "loads.bolts[0].head");
    assert!(m.contains("two blocks"), "{m}");
    let (p, m) = rejected(&with_bolt([0.0, 0.0, 0.5], [0.1, 0.1, 0.6]));
    assert_eq!(p, "loads.bolts[0]");
    assert!(m.contains("both ends"), "{m}");
    let mut v = with_bolt([0.0, 0.0, 0.5], [0.0, 0.0, -0.5]);
    v["loads"]["bolts"][0]["capacity"] = json!(-1.0);
    assert_eq!(rejected(&v).0, "loads.bolts[0].capacity");
    // A force on a fixed or unknown block; a seismic coefficient without a direction.
    let mut v = base();
    v["loads"] = json!({"forces": [{"block": "base", "force": [0, 0, -1]}]});
    assert_eq!(rejected(&v).0, "loads.forces[0].block");
    let mut v = base();
    v["loads"] = json!({"seismic": {"horizontal": 0.1}});
    assert_eq!(rejected(&v).0, "loads.seismic.direction_deg");
    // More bolts than the documented bound.
    let mut v = with_bolt([0.0, 0.0, 0.5], [0.0, 0.0, -0.5]);
    let bolt = v["loads"]["bolts"][0].clone();
    let many: Vec<Value> = (0..=slopedem_solver::scene::MAX_BOLTS)
        .map(|k| {
            let mut b = bolt.clone();
            b["id"] = json!(format!("B{k}"));
            b
        })
        .collect();
    v["loads"]["bolts"] = json!(many);
    assert_eq!(rejected(&v).0, "loads.bolts");
    // The same bolt, well placed, is accepted.
    parse_scene(&with_bolt([0.0, 0.0, 0.5], [0.0, 0.0, -0.5]).to_string()).unwrap();
}

#[test]
fn partly_overlapping_blocks_are_rejected_with_the_pair_named() {
    // b2 overlaps b1 by 70% of its width: b2's centroid lies inside b1.
    let mut v = base();
    v["blocks"].as_array_mut().unwrap().push(json!({"id": "b2", "material": "rock", "box": {"center": [0.3, 0.2, 0.5], "size": [1, 1, 1]}}));
    let (path, message) = rejected(&v);
    assert_eq!(path, "blocks[2]");
    assert!(
        message.contains("\"b2\"") && message.contains("blocks[1]") && message.contains("\"b1\""),
        "{message}"
    );
    // A big block listed after a small one that pokes into it: the small one's centroid is
    // inside the big one, not the other way round; found either way.
    let mut v = base();
    v["blocks"][1] = json!({"id": "small", "material": "rock", "box": {"center": [0.9, 0, 0.5], "size": [0.4, 0.4, 0.4]}});
    v["blocks"].as_array_mut().unwrap().push(
        json!({"id": "big", "material": "rock", "box": {"center": [0, 0, 0.5], "size": [2, 2, 1]}}),
    );
    let (path, message) = rejected(&v);
    assert_eq!(path, "blocks[2]", "{message}");
    assert!(message.contains("\"small\""), "{message}");
    // A shallow overlap (10% of the width) is not caught here: it crowds no cell of the
    // contact search, and set-up stays fast.
    let mut v = base();
    v["blocks"].as_array_mut().unwrap().push(json!({"id": "b2", "material": "rock", "box": {"center": [0.9, 0, 0.5], "size": [1, 1, 1]}}));
    parse_scene(&v.to_string()).expect("a shallow overlap passes validation");
    // Issue 19: 29,791 boxes jittered inside one box's volume (heavily, not exactly,
    // overlapping): a quick 422, not a quadratic contact search.
    let mut v = base();
    let mut blocks = vec![v["blocks"][0].clone()];
    let mut x = 12345u64;
    let mut jitter = || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((x >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.6
    };
    for i in 0..29_791 {
        let c = [jitter(), jitter(), 0.5 + jitter() / 3.0];
        blocks.push(json!({"id": format!("j{i}"), "material": "rock", "box": {"center": c, "size": [1, 1, 1]}}));
    }
    v["blocks"] = Value::Array(blocks);
    let t0 = std::time::Instant::now();
    let (path, _) = rejected(&v);
    assert!(path.starts_with("blocks["), "{path}");
    assert!(
        t0.elapsed() < std::time::Duration::from_secs(2),
        "{:?}",
        t0.elapsed()
    );
}

#[test]
fn loads_must_be_an_object_not_an_array_of_its_fields() {
    // serde's derived structs also take an array of their fields in order; the contract's
    // `loads` (and its parts) are objects or null.
    for loads in [
        json!([null, null]),
        json!({"water": [9810.0, 1.0]}),
        json!({"seismic": [0.1]}),
    ] {
        let mut v = base();
        v["loads"] = loads.clone();
        let e = parse_scene(&v.to_string()).expect_err("an array is rejected");
        assert!(e.path.starts_with("loads"), "{loads}: {e}");
    }
    let mut v = base();
    v["loads"] = json!(null);
    parse_scene(&v.to_string()).unwrap();
}
