//! Issue 19, "no panics": random valid-looking scenes (a fixed base and a few stacked boxes, random
//! densities, stiffness, strength, time-step factor, damping, LP rules, stop rules, analysis
//! kind) within validation's ranges, each run for a few hundred steps through
//! `slopedem_solver::analysis::run`. Whatever the values, the run must not panic: it returns a
//! result document or a typed error, and a scene validation rejects is a typed error too.

use proptest::prelude::*;
use serde_json::{json, Value};
use slopedem_solver::analysis::{run, NoObserver, RunError, RunOptions};

/// A log-uniform value in [lo, hi].
fn log_range(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
    (lo.ln()..hi.ln()).prop_map(f64::exp)
}

#[derive(Debug, Clone)]
struct BoxSpec {
    size: [f64; 3],
    offset: [f64; 2],
    velocity: [f64; 3],
}

fn box_spec() -> impl Strategy<Value = BoxSpec> {
    (
        [0.2f64..2.0, 0.2f64..2.0, 0.2f64..2.0],
        [-0.4f64..0.4, -0.4f64..0.4],
        prop_oneof![
            3 => Just([0.0, 0.0, 0.0]),
            1 => [-2.0f64..2.0, -2.0f64..2.0, -2.0f64..2.0],
        ],
    )
        .prop_map(|(size, offset, velocity)| BoxSpec {
            size,
            offset,
            velocity,
        })
}

fn scene() -> impl Strategy<Value = Value> {
    let materials = (log_range(1e-3, 1e5), log_range(1e-3, 1e5));
    let joint = (
        log_range(1e3, 1e13),
        0.0f64..1.5,
        0.0f64..89.9,
        prop_oneof![Just(0.0), log_range(1.0, 1e7)],
        prop_oneof![Just(0.0), log_range(1.0, 1e7)],
    );
    let control = (
        0.001f64..0.3,
        0.0f64..10.0,
        0.0f64..1.0,
        1u64..40,
        200u64..400,
        0usize..3,
        any::<bool>(),
        prop_oneof![4 => Just(false), 1 => Just(true)],
    );
    let contacts = (any::<bool>(), 0u32..3, prop_oneof![Just(0.0), 0.0f64..0.01]);
    let columns = prop::collection::vec(prop::collection::vec(box_spec(), 1..3), 1..3);
    let gravity = prop_oneof![
        3 => Just([0.0, 0.0, -9.81]),
        1 => [-5.0f64..5.0, -5.0f64..5.0, -15.0f64..0.0],
    ];
    (materials, joint, control, contacts, columns, gravity).prop_map(
        |(
            (rho_a, rho_b),
            (kn, ks_ratio, phi, c, t),
            (dt_factor, mass, contact, record_every, max_steps, stop, rotation, fos),
            (corner, refine, max_gap),
            columns,
            gravity,
        )| {
            let mut blocks = vec![json!({
                "id": "base", "material": "a", "fixed": true,
                "box": {"center": [0.0, 0.0, -0.5], "size": [20.0, 20.0, 1.0]}
            })];
            for (ci, column) in columns.iter().enumerate() {
                let x0 = ci as f64 * 5.0 - 2.5;
                let mut z = 0.0;
                for (k, b) in column.iter().enumerate() {
                    let center = [
                        x0 + b.offset[0] * (k as f64),
                        b.offset[1] * (k as f64),
                        z + b.size[2] / 2.0,
                    ];
                    z += b.size[2];
                    blocks.push(json!({
                        "id": format!("b{ci}_{k}"),
                        "material": if k % 2 == 0 { "a" } else { "b" },
                        "box": {"center": center, "size": b.size},
                        "velocity": b.velocity,
                    }));
                }
            }
            let stop = match stop {
                0 => json!({"mode": "none"}),
                1 => json!({"mode": "nonsliding_energy", "min_steps": 50}),
                _ => json!({"mode": "relative_change", "min_steps": 50}),
            };
            let mut control = json!({
                "duration": 10.0,
                "max_steps": max_steps,
                "dt_factor": dt_factor,
                "damping": {"mass": mass, "contact": contact},
                "record_every": record_every,
                "rotation": rotation,
                "stop": stop,
            });
            if fos {
                control["analysis"] = json!("fos");
                control["fos"] = json!({"max_trials": 3, "tolerance": 0.5});
            }
            json!({
                "version": 1,
                "gravity": gravity,
                "materials": {"a": {"density": rho_a}, "b": {"density": rho_b}},
                "joints": {"default": {
                    "kn": kn, "ks": kn * ks_ratio, "friction_deg": phi,
                    "cohesion": c, "tensile_strength": t
                }},
                "blocks": blocks,
                "contacts": {
                    "lp_rule": if corner { "corner_midpoint" } else { "triangle_centroid" },
                    "lp_refine": if corner { 0 } else { refine },
                    "max_gap": max_gap,
                },
                "control": control,
            })
        },
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn random_scenes_run_without_panicking(scene in scene()) {
        let text = scene.to_string();
        let parsed = match slopedem_solver::scene::parse_scene(&text) {
            Ok(s) => s,
            // A typed rejection naming its field is an acceptable answer.
            Err(e) => {
                prop_assert!(!e.message.is_empty());
                return Ok(());
            }
        };
        let options = RunOptions { threads: Some(1), max_wall_seconds: None, stream_energy: false, max_history_records: None, interrupt: Default::default() };
        match run(parsed, &options, &mut NoObserver) {
            Ok(doc) => {
                prop_assert!(doc.steps <= 400 * 4, "{} steps", doc.steps);
            }
            Err(RunError::Scene(e)) => prop_assert!(!e.message.is_empty()),
            Err(e) => prop_assert!(false, "unexpected error {e}"),
        }
    }
}
