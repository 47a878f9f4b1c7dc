//! Base motion (issue 15, contract 1.1 §3): a rigid base moving with an acceleration record,
//! computed in the base's frame. Each test integrates Newmark's rigid-plastic sliding block
//! for the same piecewise-linear record here, finely and event by event, and compares.

use crate::physics::run_value;
use serde_json::{json, Value};
use slopedem_solver::result::ResultDoc;

const G: f64 = 9.81;

/// A 1 m cube (ρ 2600) on a fixed base inclined at `theta_deg` (dipping toward +x, gravity
/// −z), φ `phi_deg`, kn 1e10, contact damping 0.3; `base` is the `loads.base_motion` object.
fn cube_on_incline(theta_deg: f64, phi_deg: f64, duration: f64, base: Value) -> Value {
    let t = theta_deg.to_radians();
    let n = [t.sin(), 0.0, t.cos()];
    let rot = json!({"axis": [0, 1, 0], "angle_deg": theta_deg});
    json!({
        "version": 1,
        "label": format!("1 m cube on {theta_deg} deg under base motion"),
        "gravity": [0.0, 0.0, -G],
        "materials": {"rock": {"density": 2600.0}},
        "joints": {"default": {"kn": 1e10, "ks": 5e9, "friction_deg": phi_deg}},
        "blocks": [
            {"id": "base", "material": "rock", "fixed": true,
             "box": {"center": n.map(|c| -c), "size": [30, 6, 2], "rotation": rot}},
            {"id": "b1", "material": "rock",
             "box": {"center": n.map(|c| 0.5 * c), "size": [1, 1, 1], "rotation": rot}}
        ],
        // Contact damping settles the elastic rattle of the block on its springs after each
        // slip (it does not change the rigid-plastic slip, which Mohr–Coulomb caps).
        "control": {"duration": duration, "record_every": 1, "stop": {"mode": "none"},
                    "damping": {"contact": 0.3}},
        "loads": {"base_motion": base}
    })
}

/// The piecewise-linear record `samples` (spacing `dt`, zero after the end) at time t.
fn record_at(samples: &[f64], dt: f64, t: f64) -> f64 {
    let x = t / dt;
    let k = x.floor() as usize;
    let at = |i: usize| samples.get(i).copied().unwrap_or(0.0);
    at(k) + (x - k as f64) * (at(k + 1) - at(k))
}

/// Newmark's rigid-plastic block sliding down only: relative acceleration a_b(t) − a_y while
/// it slides (a_b the base's acceleration up the slope, the block lagging down it), until
/// the relative velocity returns to zero. Returns the permanent down-slope displacement and
/// the (start, stop) times of every slip, integrated at 1 µs (the record is piecewise linear:
/// the error is O(1e-6) relative).
fn newmark(samples: &[f64], dt: f64, a_y: f64, t_end: f64) -> (f64, Vec<(f64, f64)>) {
    let h = 1e-6;
    let (mut t, mut v, mut u) = (0.0, 0.0f64, 0.0);
    let mut slips = Vec::new();
    let mut start = None;
    while t < t_end {
        let a = record_at(samples, dt, t + 0.5 * h) - a_y;
        if v > 0.0 || a > 0.0 {
            if start.is_none() {
                start = Some(t);
            }
            let v1 = (v + a * h).max(0.0);
            u += 0.5 * (v + v1) * h;
            v = v1;
            if v == 0.0 {
                slips.push((start.take().unwrap(), t + h));
            }
        }
        t += h;
    }
    (u, slips)
}

/// The (start, stop) times of the block's slips from the result's sliding-block counts.
fn slips_of(r: &ResultDoc) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut start = None;
    for e in &r.energy {
        match (e.sliding_blocks > 0, start) {
            (true, None) => start = Some(e.time),
            (false, Some(s)) => {
                out.push((s, e.time));
                start = None;
            }
            _ => {}
        }
    }
    out
}

#[test]
fn a_rectangular_pulse_on_a_flat_base_gives_newmarks_displacement() {
    // 1 g along x for 0.2 s, samples at 1 ms, then zero: the block lags the base by
    // u = V²/(2gN)(1 − N/A) with V = A·t0, N = tan φ, A = 1 (0.1436 m for an ideal step), and
    // stops at t0·A/N.
    let dt = 1e-3;
    let mut samples = vec![1.0; 201];
    samples.push(0.0);
    let base = json!({"dt": dt, "scale": G, "acceleration": {"x": samples}});
    let r = run_value(&cube_on_incline(0.0, 30.0, 0.6, base), None);
    let scaled: Vec<f64> = samples.iter().map(|a| a * G).collect();
    let a_y = 30f64.to_radians().tan() * G;
    // Sliding "down" is −x here (the block lags the base): the base pushes along +x.
    let (u, slips) = newmark(&scaled, dt, a_y, 0.6);
    let ideal = {
        let (v, n) = (G * 0.2, 30f64.to_radians().tan());
        v * v / (2.0 * G * n) * (1.0 - n)
    };
    let b = r.blocks.iter().find(|b| b.id == "b1").unwrap();
    let got = -b.displacement[0];
    let stop = slips_of(&r).first().map(|s| s.1).unwrap_or(0.0);
    println!(
        "pulse: displacement {got:.5} m, Newmark {u:.5} m (ideal step {ideal:.5}); stop {stop:.4} s vs {:.4} s; base {:?}",
        slips[0].1, r.base_motion
    );
    assert!((got - u).abs() <= 0.02 * u, "{got} vs {u}");
    assert!(
        (stop - slips[0].1).abs() <= 0.02 * slips[0].1,
        "stop {stop} vs {}",
        slips[0].1
    );
    assert!(
        (u - ideal).abs() < 0.01 * ideal,
        "the record is the step within 1%: {u} vs {ideal}"
    );
    let bm = r.base_motion.as_ref().expect("base_motion in the result");
    assert!((bm.pga - G).abs() < 1e-12 && (bm.duration - 0.201).abs() < 1e-12);
    assert!((bm.pgv - G * 0.2005).abs() < 1e-9, "pgv {}", bm.pgv);
}

#[test]
fn a_sine_along_an_incline_gives_the_event_by_event_displacement_and_slip_times() {
    // 0.5 g·sin(2π·1 Hz·t) up a 20° incline for 5 s, φ 30°: the block slips down the slope
    // whenever the base's up-slope acceleration exceeds a_y = g(cos θ tan φ − sin θ).
    let (theta, phi) = (20f64.to_radians(), 30f64.to_radians());
    let dt = 1e-3;
    let samples: Vec<f64> = (0..=5000)
        .map(|k| 0.5 * G * (2.0 * std::f64::consts::PI * k as f64 * dt).sin())
        .collect();
    let up = [-theta.cos(), 0.0, theta.sin()];
    let comp = |c: f64| samples.iter().map(|a| a * c).collect::<Vec<f64>>();
    let base = json!({"dt": dt, "acceleration": {"x": comp(up[0]), "z": comp(up[2])}});
    let r = run_value(&cube_on_incline(20.0, 30.0, 5.0, base), None);
    let a_y = G * (theta.cos() * phi.tan() - theta.sin());
    let (u, slips) = newmark(&samples, dt, a_y, 5.0);
    let b = r.blocks.iter().find(|b| b.id == "b1").unwrap();
    let down = [theta.cos(), 0.0, -theta.sin()];
    let got: f64 = (0..3).map(|k| b.displacement[k] * down[k]).sum();
    println!("sine: displacement {got:.4} m vs {u:.4} m; slips {slips:?}");
    assert!((got - u).abs() <= 0.02 * u, "{got} vs {u}");
    let dem = slips_of(&r);
    assert_eq!(dem.len(), slips.len(), "{dem:?} vs {slips:?}");
    for (k, (d, s)) in dem.iter().zip(&slips).enumerate() {
        // Times within each cycle (cycle k starts at k s).
        let within = |t: f64| t - k as f64;
        println!(
            "cycle {k}: start {:.4} vs {:.4}, stop {:.4} vs {:.4}",
            within(d.0),
            within(s.0),
            within(d.1),
            within(s.1)
        );
        assert!(
            (within(d.0) - within(s.0)).abs() <= 0.02 * within(s.0),
            "cycle {k} start"
        );
        assert!(
            (within(d.1) - within(s.1)).abs() <= 0.02 * within(s.1),
            "cycle {k} stop"
        );
    }
}

#[test]
fn zero_base_motion_gives_the_static_run_bit_for_bit() {
    // A record of zeros with a spacing above the automatic step (which then stays as it is).
    let base = json!({"dt": 1.0, "acceleration": {"x": [0.0, 0.0, 0.0]}});
    let shaken = run_value(&cube_on_incline(20.0, 30.0, 0.3, base), None);
    let mut v = cube_on_incline(20.0, 30.0, 0.3, json!(null));
    v.as_object_mut().unwrap().remove("loads");
    v["control"]["initial"] = json!("equilibrium");
    let still = run_value(&v, None);
    fn json(x: &impl serde::Serialize) -> String {
        serde_json::to_string(x).unwrap()
    }
    assert_eq!(json(&shaken.blocks), json(&still.blocks));
    assert_eq!(json(&shaken.energy), json(&still.energy));
    assert_eq!(shaken.dt, still.dt);
}

#[test]
fn bad_records_are_named_by_their_path() {
    use slopedem_solver::scene::parse_scene;
    let scene = |base: Value| cube_on_incline(0.0, 30.0, 0.1, base).to_string();
    let path = |text: String| parse_scene(&text).expect_err("rejected").path;
    assert_eq!(
        path(scene(json!({"dt": 0.0, "acceleration": {"x": [0.0, 1.0]}}))),
        "loads.base_motion.dt"
    );
    assert_eq!(
        path(scene(json!({"dt": 0.01, "acceleration": {}}))),
        "loads.base_motion.acceleration"
    );
    let text = scene(json!({"dt": 0.01, "acceleration": {"x": [0.0, 1.0]}}))
        .replace("[0.0,1.0]", "[0.0,1e999]");
    assert!(path(text).starts_with("loads.base_motion.acceleration.x"));
    let huge = vec![0.0; slopedem_solver::scene::MAX_RECORD_SAMPLES + 1];
    assert_eq!(
        path(scene(json!({"dt": 0.01, "acceleration": {"y": huge}}))),
        "loads.base_motion.acceleration.y"
    );
    let mut fos = cube_on_incline(
        0.0,
        30.0,
        0.1,
        json!({"dt": 0.01, "acceleration": {"x": [1.0]}}),
    );
    fos["control"]["analysis"] = json!("fos");
    assert_eq!(path(fos.to_string()), "loads.base_motion");
}

#[test]
fn a_record_file_given_on_the_command_line_runs_as_the_same_samples_in_the_scene() {
    let dir = tempfile::tempdir().unwrap();
    let samples: Vec<f64> = (0..=100).map(|k| 3.0 * (k as f64 * 0.05).sin()).collect();
    let csv: String = std::iter::once("time,accel\n".to_string())
        .chain(
            samples
                .iter()
                .enumerate()
                .map(|(k, a)| format!("{},{a}\n", k as f64 * 0.001)),
        )
        .collect();
    std::fs::write(dir.path().join("x.csv"), csv).unwrap();
    let inline = cube_on_incline(
        0.0,
        30.0,
        0.12,
        json!({"dt": 0.001, "acceleration": {"x": samples}}),
    );
    let mut bare = inline.clone();
    bare.as_object_mut().unwrap().remove("loads");
    let run = |scene: &Value, extra: &[String]| -> Value {
        let path = dir.path().join("scene.json");
        std::fs::write(&path, scene.to_string()).unwrap();
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_slopedem"))
            .arg("run")
            .arg(&path)
            .args(extra)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let a = run(&inline, &[]);
    let file = format!("x={}", dir.path().join("x.csv").display());
    let b = run(&bare, &["--record".to_string(), file]);
    assert_eq!(a["blocks"], b["blocks"]);
    assert_eq!(a["base_motion"], b["base_motion"]);
}
