//! Block histories (issue 15, contract 1.1 §4, `control.history`) from the solver and
//! `slopedem run`: which steps are recorded, what each record holds (checked against the
//! formula of a block sliding from its equilibrium start), that the last record is the final
//! state, bad specs named by their JSON path, and the storage bound.

use crate::physics::{incline, run_value};
use serde_json::{json, Value};
use slopedem_solver::analysis::{run, NoObserver, RunError, RunOptions};
use slopedem_solver::result::{HistoryRecord, ResultDoc};
use slopedem_solver::scene::parse_scene;

const G: f64 = 9.81;

/// The sliding block of `incline` (30°, φ 20°, kn 1e10) from its equilibrium start, with
/// `history`.
fn sliding(history: Value) -> Value {
    let mut v = incline(30.0, 20.0, 1.0, 1.0, 1e10, 5e9);
    v["control"]["initial"] = json!("equilibrium");
    v["control"]["stop"] = json!({"mode": "none"});
    v["control"]["history"] = history;
    v
}

fn history<'a>(r: &'a ResultDoc, id: &str) -> &'a [HistoryRecord] {
    r.histories
        .get(id)
        .unwrap_or_else(|| panic!("no history of {id}: {:?}", r.histories.keys()))
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// From the equilibrium start every contact force is already at its static value, so the
/// block slides with a = g·(sin θ − cos θ·tan φ) from t = 0: u = ½·a·t², v = a·t at every
/// record (leapfrog is exact under a constant force).
#[test]
fn a_sliding_block_history_is_half_a_t_squared_at_every_record() {
    let r = run_value(&sliding(json!({"blocks": ["b1"], "every": 7})), Some(1));
    let (t, phi) = (30f64.to_radians(), 20f64.to_radians());
    let a = G * (t.sin() - t.cos() * phi.tan());
    let h = history(&r, "b1");
    let end = 0.5 * a * r.time * r.time;
    for rec in h {
        let u = 0.5 * a * rec.time * rec.time;
        assert!(
            (norm(rec.displacement) - u).abs() <= 1e-9 * end,
            "step {}: |u| {} vs ½at² {u}",
            rec.step,
            norm(rec.displacement)
        );
        assert!(
            (norm(rec.velocity) - a * rec.time).abs() <= 1e-9 * a * r.time,
            "step {}: |v| {} vs at {}",
            rec.step,
            norm(rec.velocity),
            a * rec.time
        );
        assert!((rec.time - rec.step as f64 * r.dt).abs() <= 1e-12 * r.time.max(rec.time));
    }
    // Every 7th step, the first and the last.
    let steps: Vec<u64> = h.iter().map(|x| x.step).collect();
    let mut expected: Vec<u64> = (0..=r.steps).step_by(7).collect();
    if *expected.last().unwrap() != r.steps {
        expected.push(r.steps);
    }
    assert_eq!(steps, expected);
    assert!(!r.histories.contains_key("base"), "only the listed block");
}

/// The last record of every block is its final state, bit for bit (one pose function serves
/// both), also for blocks that rotate; `"all"` includes the fixed base as zeros.
#[test]
fn the_last_record_is_the_final_state_and_all_includes_fixed_blocks() {
    let text = include_str!("../../examples/toppling-column.json");
    let mut v: Value = serde_json::from_str(text).expect("example");
    v["control"]["history"] = json!({"blocks": "all", "every": 25});
    let r = run_value(&v, Some(2));
    assert_eq!(r.histories.len(), r.blocks.len());
    let mut turned = 0.0f64;
    for b in &r.blocks {
        let last = history(&r, &b.id).last().expect("a record");
        assert_eq!(last.step, r.steps, "{}", b.id);
        assert_eq!(last.displacement, b.displacement, "{}", b.id);
        assert_eq!(last.rotation, b.rotation, "{}", b.id);
        assert_eq!(last.velocity, b.velocity, "{}", b.id);
        assert_eq!(last.angular_velocity, b.angular_velocity, "{}", b.id);
        if b.fixed {
            assert!(history(&r, &b.id).iter().all(|x| x.values() == [0.0; 12]));
        }
        turned = turned.max(norm(b.rotation));
    }
    assert!(
        turned > 0.1,
        "the column topples: the check covers rotation ({turned})"
    );
    // "free" leaves the fixed blocks out.
    v["control"]["history"] = json!({"blocks": "free", "every": 25});
    let free = run_value(&v, Some(2));
    let fixed = r.blocks.iter().filter(|b| b.fixed).count();
    assert!(fixed > 0);
    assert_eq!(free.histories.len(), r.blocks.len() - fixed);
    assert_eq!(free.histories, {
        let mut h = r.histories.clone();
        h.retain(|id, _| !r.blocks.iter().any(|b| b.fixed && &b.id == id));
        h
    });
}

/// Histories are bit-identical for any thread count, and asking for one changes nothing else.
#[test]
fn histories_do_not_depend_on_threads_and_change_nothing_else() {
    let text = include_str!("../../examples/stack-of-five.json");
    let plain: Value = serde_json::from_str(text).expect("example");
    let mut v = plain.clone();
    v["control"]["history"] = json!({"blocks": "all"});
    let one = run_value(&v, Some(1));
    let two = run_value(&v, Some(2));
    assert_eq!(one.histories, two.histories);
    let without = run_value(&plain, Some(2));
    assert_eq!(without.blocks, two.blocks);
    assert_eq!(without.energy, two.energy);
    assert_eq!(without.steps, two.steps);
    // `every` defaults to record_every: a record at every energy record's step.
    let steps: Vec<u64> = history(&two, "s0").iter().map(|x| x.step).collect();
    let energy: Vec<u64> = two.energy.iter().map(|e| e.step).collect();
    assert_eq!(steps, energy);
}

/// A factor-of-safety search writes the histories of the trial the result shows.
#[test]
fn a_search_shows_the_history_of_its_shown_trial() {
    let text = include_str!("../../examples/planar-slope.json");
    let mut v: Value = serde_json::from_str(text).expect("example");
    v["control"]["analysis"] = json!("fos");
    v["control"]["history"] = json!({"blocks": "free", "every": 200});
    let r = run_value(&v, Some(2));
    assert!(r.fos.is_some());
    assert!(!r.histories.is_empty());
    for b in r.blocks.iter().filter(|b| !b.fixed) {
        let last = history(&r, &b.id).last().expect("a record");
        assert_eq!(
            (last.step, last.displacement),
            (r.steps, b.displacement),
            "{}",
            b.id
        );
    }
}

fn rejected(v: &Value) -> (String, String) {
    match parse_scene(&v.to_string()) {
        Ok(_) => panic!("accepted: {v}"),
        Err(e) => (e.path, e.message),
    }
}

#[test]
fn bad_history_specs_are_named_by_their_path() {
    let cases = [
        (
            json!({"blocks": ["b1", "nope"]}),
            "control.history.blocks[1]",
            "nope",
        ),
        (
            json!({"blocks": ["b1", "b1"]}),
            "control.history.blocks[1]",
            "twice",
        ),
        (json!({"blocks": []}), "control.history.blocks", "no block"),
        (
            json!({"blocks": "some"}),
            "control.history.blocks",
            "\"all\", \"free\"",
        ),
        (
            json!({"blocks": 3}),
            "control.history.blocks",
            "\"all\", \"free\"",
        ),
        (
            json!({"blocks": "all", "every": 0}),
            "control.history.every",
            ">= 1",
        ),
        (
            json!({"blocks": "all", "every": -1}),
            "control.history.every",
            "",
        ),
        (
            json!({"blocks": "all", "evry": 2}),
            "control.history.evry",
            "unknown field",
        ),
        (json!({"every": 2}), "control.history", "blocks"),
        (json!(["b1"]), "control.history", "an object or null"),
    ];
    for (h, path, words) in cases {
        let (p, m) = rejected(&sliding(h.clone()));
        assert_eq!(p, path, "{h}: {m}");
        assert!(m.contains(words), "{h}: {m}");
    }
}

/// A slope's generated blocks have ids only once the slope is cut: an unknown one is named at
/// set-up, before any step.
#[test]
fn an_unknown_generated_block_is_named_at_set_up() {
    let text = include_str!("../../examples/planar-slope.json");
    let mut v: Value = serde_json::from_str(text).expect("example");
    v["control"]["history"] = json!({"blocks": ["no-such-block"]});
    let scene = parse_scene(&v.to_string()).expect("valid until the slope is cut");
    match run(scene, &RunOptions::default(), &mut NoObserver) {
        Err(RunError::Scene(e)) => {
            assert_eq!(e.path, "control.history.blocks[0]", "{e}");
            assert!(e.message.contains("no-such-block"), "{e}");
        }
        other => panic!("expected a scene error, got {:?}", other.map(|r| r.outcome)),
    }
}

/// The storage bound: blocks × (ceil(steps / every) + 2) records, refused before the first
/// step when over the limit; at the limit it runs.
#[test]
fn a_history_over_the_record_limit_is_refused_before_it_runs() {
    let v = sliding(json!({"blocks": ["b1"], "every": 10}));
    let first = run_value(&v, Some(1));
    let records = first.steps.div_ceil(10) + 2;
    let with_limit = |limit: u64| {
        run(
            parse_scene(&v.to_string()).expect("scene"),
            &RunOptions {
                threads: Some(1),
                max_history_records: Some(limit),
                ..RunOptions::default()
            },
            &mut NoObserver,
        )
    };
    match with_limit(records - 1) {
        Err(RunError::Scene(e)) => {
            assert_eq!(e.path, "control.history", "{e}");
            assert!(e.message.contains(&records.to_string()), "{e}");
        }
        other => panic!("expected refusal, got {:?}", other.map(|r| r.outcome)),
    }
    let ok = with_limit(records).expect("at the limit it runs");
    // Steps 0, 10, … and the last: ceil(steps / 10) + 1, one fewer than the bound.
    assert_eq!(ok.histories["b1"].len() as u64, records - 1);
}

/// The service's submit-time check: with `control.dt` given the count is known from the
/// document, and the budget names `control.history`.
#[test]
fn the_budget_names_control_history_when_dt_is_given() {
    let mut v = sliding(json!({"blocks": "all", "every": 1}));
    v["control"]["dt"] = json!(1e-5);
    v["control"]["duration"] = json!(1.0);
    let scene = parse_scene(&v.to_string()).expect("scene");
    let limits = slopedem_solver::budget::Limits::default();
    let e = slopedem_solver::budget::estimate(&scene);
    // 2 blocks × (100,000 steps + 2).
    assert_eq!(e.stored_history(), 2 * (100_000 + 2));
    let tight = slopedem_solver::budget::Limits {
        max_job_history_records: 2 * (100_000 + 2) - 1,
        ..limits
    };
    let err = tight.check(&scene).expect_err("over the history limit");
    assert_eq!(err.path, "control.history", "{err}");
    assert!(limits.check(&scene).is_ok());
}

/// `slopedem run` writes `histories` into the result file.
#[test]
fn slopedem_run_writes_histories() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scene = dir.path().join("slide.json");
    std::fs::write(
        &scene,
        sliding(json!({"blocks": ["b1"], "every": 100})).to_string(),
    )
    .expect("write scene");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_slopedem"))
        .args(["run", scene.to_str().unwrap()])
        .output()
        .expect("slopedem run");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: ResultDoc = serde_json::from_slice(&out.stdout).expect("a result document");
    let h = history(&doc, "b1");
    assert_eq!(h.first().map(|x| x.step), Some(0));
    assert_eq!(
        h.last().map(|x| x.displacement),
        Some(doc.blocks[1].displacement)
    );
}
