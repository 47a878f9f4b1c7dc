//! Physics of the solver against analytic solutions (issue 2). Each test states the formula
//! it checks and the tolerance the issue gives.

use serde_json::{json, Value};
use slopedem_solver::analysis::{run, NoObserver, RunOptions};
use slopedem_solver::result::{Outcome, ResultDoc};
use slopedem_solver::scene::parse_scene;

const G: f64 = 9.81;

/// Runs a scene document given as a JSON value.
pub fn run_value(v: &Value, threads: Option<usize>) -> ResultDoc {
    let scene = parse_scene(&v.to_string()).unwrap_or_else(|e| panic!("scene rejected: {e}"));
    let r = run(
        scene,
        &RunOptions {
            threads,
            max_wall_seconds: None,
            stream_energy: false,
            max_history_records: None,
            interrupt: Default::default(),
        },
        &mut NoObserver,
    )
    .expect("run");
    assert!(r.is_finite(), "result has non-finite numbers");
    r
}

fn block<'a>(r: &'a ResultDoc, id: &str) -> &'a slopedem_solver::result::BlockResult {
    r.blocks
        .iter()
        .find(|b| b.id == id)
        .expect("block in result")
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// A b×b×h block on a fixed base; gravity tilted by `theta_deg` so that the base acts as an
/// incline rising against +x (the block tends to move along +x).
pub fn incline(theta_deg: f64, phi_deg: f64, b: f64, h: f64, kn: f64, ks: f64) -> Value {
    let t = theta_deg.to_radians();
    json!({
        "version": 1,
        "label": format!("block {b}x{b}x{h} on {theta_deg} deg, phi {phi_deg}"),
        "gravity": [G * t.sin(), 0.0, -G * t.cos()],
        "materials": {"rock": {"density": 2600.0}},
        "joints": {"default": {"kn": kn, "ks": ks, "friction_deg": phi_deg}},
        "blocks": [
            {"id": "base", "material": "rock", "fixed": true,
             "box": {"center": [0, 0, -0.5], "size": [40, 4, 1]}},
            {"id": "b1", "material": "rock",
             "box": {"center": [0, 0, h / 2.0], "size": [b, b, h]}}
        ],
        "control": {"duration": 0.5, "dt_factor": 0.1, "record_every": 10}
    })
}

fn sliding_displacement(theta_deg: f64, phi_deg: f64, t: f64) -> f64 {
    let th = theta_deg.to_radians();
    0.5 * G * (th.sin() - phi_deg.to_radians().tan() * th.cos()) * t * t
}

#[test]
fn sliding_block_matches_half_a_t_squared_and_transient_shrinks_with_kn() {
    let mut errors = Vec::new();
    for kn in [1e9, 1e10, 1e11] {
        let r = run_value(&incline(30.0, 20.0, 1.0, 1.0, kn, kn / 2.0), Some(1));
        let b = block(&r, "b1");
        let exact = sliding_displacement(30.0, 20.0, r.time);
        let err = (b.displacement[0] - exact).abs() / exact;
        println!("kn {kn:e}: displacement {:.6} m, exact {exact:.6} m, error {err:.3e}, steps {}, wall {:.3} s",
            b.displacement[0], r.steps, r.wall_seconds);
        assert!(b.sliding, "flagged sliding");
        assert!(b.first_sliding_step.is_some());
        assert_eq!(r.outcome, Outcome::Unconverged);
        errors.push(err);
    }
    assert!(errors[1] < 0.01, "kn 1e10 within 1%: {}", errors[1]);
    assert!(
        errors[2] < errors[1] && errors[1] < errors[0],
        "start-up transient shrinks as kn grows: {errors:?}"
    );
}

#[test]
fn stuck_block_creeps_less_than_0_1_mm_with_mass_damping() {
    let mut v = incline(30.0, 35.0, 1.0, 1.0, 1e10, 5e9);
    v["control"]["damping"] = json!({"mass": 0.1});
    let r = run_value(&v, None);
    let b = block(&r, "b1");
    println!(
        "damped creep {:.3e} m, sliding {}, first {:?}",
        b.displacement[0], b.sliding, b.first_sliding_step
    );
    assert!(
        b.displacement[0].abs() < 1e-4,
        "creep {}",
        b.displacement[0]
    );
    assert!(!b.sliding);
    // Undamped, the sudden load rocks the cube on its 4 LPs and it walks a little: report it.
    let r = run_value(&incline(30.0, 35.0, 1.0, 1.0, 1e10, 5e9), None);
    let walk = block(&r, "b1").displacement[0];
    println!("undamped walk {walk:.3e} m");
    assert!(
        walk.abs() < 2e-3,
        "undamped walk stays sub-millimetric-ish: {walk}"
    );
}

#[test]
fn frictionless_block_accelerates_at_g_sin_theta() {
    let r = run_value(&incline(30.0, 0.0, 1.0, 1.0, 1e10, 5e9), None);
    let b = block(&r, "b1");
    let exact = 0.5 * G * 0.5 * r.time * r.time;
    let err = (b.displacement[0] - exact).abs() / exact;
    println!(
        "frictionless: {:.6} vs {exact:.6}, error {err:.2e}",
        b.displacement[0]
    );
    assert!(err < 0.01);
    // No shear force at all: the velocity along the slope is g·sin θ·t to round-off
    // (the normal transient does not leak into it).
    let v_exact = G * 0.5 * r.time;
    assert!(
        (b.velocity[0] - v_exact).abs() / v_exact < 1e-9,
        "{} vs {v_exact}",
        b.velocity[0]
    );
    assert!(b.sliding);
}

/// A 2×2×0.5 m slab on 30°, φ 20°, cohesion c = tensile strength, contact damping 0.3. The slab
/// is flat so that the overturning moment leaves every LP in compression (a cube's heel LP
/// would be pulled open, losing its cohesion first: progressive failure of the LP model).
fn cohesive_incline(c: f64) -> Value {
    let mut v = incline(30.0, 20.0, 2.0, 0.5, 1e10, 5e9);
    v["joints"]["default"]["cohesion"] = json!(c);
    v["joints"]["default"]["tensile_strength"] = json!(c);
    v["control"]["damping"] = json!({"contact": 0.3});
    v
}

#[test]
fn cohesive_block_sticks_below_capacity_and_slides_frictionally_after_failure() {
    let th = 30f64.to_radians();
    let (w, a) = (2600.0 * G * 2.0, 4.0); // 2 m³, 4 m²
    let drive = w * th.sin();
    let friction = w * th.cos() * 20f64.to_radians().tan();
    // Cohesion for a capacity c·A + friction of `ratio` × the driving force.
    let cohesion_for = |ratio: f64| (ratio * drive - friction) / a;
    // Gravity is switched on at once, so the shear springs overshoot the static load by
    // exp(−πζ/sqrt(1−ζ²)) = 37% at ζ = 0.3, and the least-compressed LP takes less friction:
    // with capacity twice the driving force the slab sticks.
    let r = run_value(&cohesive_incline(cohesion_for(2.0)), None);
    let b = block(&r, "b1");
    println!(
        "capacity 2.0 x drive: displacement {:.3e}",
        b.displacement[0]
    );
    assert!(b.displacement[0].abs() < 1e-5);
    assert!(!b.sliding && b.first_sliding_step.is_none());
    // Capacity below the driving force: it fails, loses its cohesion for good, and slides with
    // the frictional acceleration g·(sin θ − tan φ·cos θ).
    let r = run_value(&cohesive_incline(cohesion_for(0.8)), None);
    let b = block(&r, "b1");
    let exact = sliding_displacement(30.0, 20.0, r.time);
    let err = (b.displacement[0] - exact).abs() / exact;
    println!(
        "capacity 0.8 x drive: displacement {:.6} vs {exact:.6}, error {err:.3e}",
        b.displacement[0]
    );
    assert!(b.sliding);
    assert!(err < 0.01);
}

fn rotation_angle(r: &ResultDoc) -> f64 {
    norm(block(r, "b1").rotation)
}

#[test]
fn four_regimes_of_a_block_on_an_incline() {
    // (θ, φ, b, h): stable (θ < φ, tan θ < (2/3)·b/h), slide (θ > φ, tan θ < (2/3)·b/h),
    // topple (θ < φ, tan θ > b/h), slide and topple (θ > φ, tan θ > b/h).
    let stable = run_value(&incline(30.0, 40.0, 1.0, 1.0, 1e10, 5e9), None);
    let slide = run_value(&incline(30.0, 20.0, 1.0, 1.0, 1e10, 5e9), None);
    let topple = run_value(&incline(30.0, 40.0, 0.5, 2.0, 1e10, 5e9), None);
    let both = run_value(&incline(30.0, 20.0, 0.5, 2.0, 1e10, 5e9), None);
    for (name, r) in [
        ("stable", &stable),
        ("slide", &slide),
        ("topple", &topple),
        ("slide+topple", &both),
    ] {
        let b = block(r, "b1");
        println!(
            "{name}: disp {:?} rot {:.4} sliding {} first {:?}",
            b.displacement,
            rotation_angle(r),
            b.sliding,
            b.first_sliding_step
        );
    }
    assert!(rotation_angle(&stable) < 1e-3 && block(&stable, "b1").displacement[0].abs() < 1e-3);
    assert!(!block(&stable, "b1").sliding);
    assert!(block(&slide, "b1").sliding && rotation_angle(&slide) < 0.01);
    assert!(block(&slide, "b1").displacement[0] > 0.1);
    assert!(rotation_angle(&topple) > 0.1, "topples");
    assert!(!block(&topple, "b1").sliding && block(&topple, "b1").first_sliding_step.is_none());
    assert!(rotation_angle(&both) > 0.1, "topples");
    // Slide and topple: it topples first and its pivot slips later. Only the start-up
    // transient (gravity switched on at once, t < 0.1 s) makes the LPs slip early; after it,
    // no record is flagged until the block has turned well over.
    let flagged_after = |r: &ResultDoc, t0: f64| {
        r.energy
            .iter()
            .find(|e| e.time > t0 && e.sliding_blocks > 0)
            .map(|e| e.time)
    };
    assert_eq!(
        flagged_after(&topple, 0.1),
        None,
        "pure toppling never slips"
    );
    let t_slip = flagged_after(&both, 0.1).expect("the pivot slips within 0.5 s");
    let mut early = incline(30.0, 20.0, 0.5, 2.0, 1e10, 5e9);
    early["control"]["duration"] = json!(t_slip);
    let e = run_value(&early, None);
    println!(
        "slide+topple: pivot first slips at t = {t_slip:.3} s, rotation then {:.4} rad",
        rotation_angle(&e)
    );
    assert!(
        rotation_angle(&e) > 0.1,
        "turned before the pivot slips: {}",
        rotation_angle(&e)
    );
}

#[test]
fn lp_refine_decides_near_the_toppling_threshold_the_exact_way() {
    // b/h = 0.8 on 30°: tan θ = 0.577 < b/h (exact: stands) but > (2/3)·b/h = 0.533 (4 LPs
    // topple). lp_refine 1 puts the outer LP at 5/6 of b/2: (5/6)·0.8 = 0.667 > 0.577.
    let coarse = run_value(&incline(30.0, 40.0, 0.8, 1.0, 1e10, 5e9), None);
    let mut v = incline(30.0, 40.0, 0.8, 1.0, 1e10, 5e9);
    v["contacts"] = json!({"lp_refine": 1});
    let fine = run_value(&v, None);
    println!(
        "coarse rot {:.4}, warnings {:?}",
        rotation_angle(&coarse),
        coarse.diagnostics.warnings
    );
    println!("refined rot {:.5}", rotation_angle(&fine));
    assert!(rotation_angle(&coarse) > 0.05, "4 LPs topple");
    assert!(coarse
        .diagnostics
        .warnings
        .iter()
        .any(|w| w.contains("lp_refine >= 1")));
    assert!(
        rotation_angle(&fine) < 1e-3,
        "refined LPs stand, as the exact block"
    );
    assert!(!fine
        .diagnostics
        .warnings
        .iter()
        .any(|w| w.contains("lumped points")));
}

#[test]
fn stack_of_five_settles_to_the_series_spring_solution() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/stack-of-five.json"
    ))
    .unwrap();
    let expect: Value = serde_json::from_str(
        &std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/examples/stack-of-five.expect.json"
        ))
        .unwrap(),
    )
    .unwrap();
    let v: Value = serde_json::from_str(&text).unwrap();
    let r = run_value(&v, None);
    println!(
        "stack: outcome {:?}, {} steps, {}",
        r.outcome, r.steps, r.stop_reason
    );
    assert_eq!(r.outcome, Outcome::Stable);
    assert!(r.stop_reason.contains("E'k"));
    // Own formula: block k settles by Σ_{j ≤ k} W_above(j)/(kn·A), W_above(j) = (5 − j)·W.
    let w = 2600.0 * G;
    let kn = 1e9;
    for k in 0..5 {
        let exact: f64 = -(0..=k).map(|j| (5 - j) as f64 * w / kn).sum::<f64>();
        let id = format!("s{k}");
        let got = block(&r, &id).displacement[2];
        let file = expect["settlement"][&id].as_f64().unwrap();
        assert!(
            (exact - file).abs() < 1e-9 * exact.abs(),
            "expect file agrees with the formula"
        );
        let err = (got - exact).abs() / exact.abs();
        println!("{id}: {got:.6e} vs {exact:.6e} ({err:.2e})");
        assert!(err < 0.01);
    }
}

/// Local maxima of a sampled series, refined by a parabola through the three samples.
fn peaks(t: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    for i in 1..y.len() - 1 {
        if y[i] > y[i - 1] && y[i] >= y[i + 1] {
            let (a, b, c) = (y[i - 1], y[i], y[i + 1]);
            let den = a - 2.0 * b + c;
            let off = if den != 0.0 { 0.5 * (a - c) / den } else { 0.0 };
            let dt = t[i + 1] - t[i];
            out.push((t[i] + off * dt, b - 0.25 * (a - c) * off));
        }
    }
    out
}

fn bounce(mass_damping: f64, periods: f64) -> (ResultDoc, f64, f64) {
    let m: f64 = 2600.0;
    let k: f64 = 1e10; // kn·A, A = 1
    let omega = (k / m).sqrt();
    let period = 2.0 * std::f64::consts::PI / omega;
    let v = json!({
        "version": 1, "gravity": [0, 0, -G],
        "materials": {"rock": {"density": 2600.0}},
        "joints": {"default": {"kn": k, "ks": 5e9, "friction_deg": 30}},
        "blocks": [
            {"id": "base", "material": "rock", "fixed": true, "box": {"center": [0, 0, -0.5], "size": [4, 4, 1]}},
            {"id": "b1", "material": "rock", "box": {"center": [0, 0, 0.5], "size": [1, 1, 1]}}
        ],
        "control": {"duration": periods * period, "dt_factor": 0.02, "record_every": 1,
                    "damping": {"mass": mass_damping}}
    });
    (run_value(&v, None), omega, period)
}

#[test]
fn undamped_bounce_peak_energy_and_period() {
    let (r, _omega, period) = bounce(0.0, 20.0);
    let w = 2600.0 * G;
    let ek_peak = w * w / (2.0 * 1e10);
    let t: Vec<f64> = r.energy.iter().map(|e| e.time).collect();
    let y: Vec<f64> = r.energy.iter().map(|e| e.kinetic).collect();
    let p = peaks(&t, &y);
    // Ek peaks twice per period (down and up through equilibrium).
    assert!(p.len() >= 38, "{} peaks", p.len());
    let first = p[0].1;
    let last = p[p.len() - 1].1;
    println!("peak Ek first {first:.6e}, last {last:.6e}, exact {ek_peak:.6e}");
    assert!((first - ek_peak).abs() / ek_peak < 0.01);
    assert!((last - first).abs() / first < 0.01, "drift over 20 periods");
    let measured = 2.0 * (p[p.len() - 1].0 - p[0].0) / (p.len() - 1) as f64;
    println!("period {measured:.6e} vs {period:.6e}");
    assert!((measured - period).abs() / period < 0.01);
}

#[test]
fn mass_damped_bounce_decays_as_exp_minus_zeta_omega_t() {
    let zeta = 0.05;
    let (r, omega, _) = bounce(zeta, 6.0);
    let t: Vec<f64> = r.energy.iter().map(|e| e.time).collect();
    // Displacement amplitude ∝ sqrt(peak Ek): Ek peaks decay as exp(−2ζωt).
    let y: Vec<f64> = r.energy.iter().map(|e| e.kinetic).collect();
    let p = peaks(&t, &y);
    assert!(p.len() >= 8);
    let (t0, e0) = p[0];
    let (t1, e1) = p[p.len() - 1];
    let rate = -(e1 / e0).ln() / (2.0 * (t1 - t0));
    println!("decay rate {rate:.4} vs zeta·omega {:.4}", zeta * omega);
    assert!((rate - zeta * omega).abs() / (zeta * omega) < 0.05);
}

#[test]
fn fixed_dt_three_times_critical_diverges_with_a_finite_result() {
    for theta in [0.0, 30.0] {
        let probe = run_value(&incline(theta, 20.0, 1.0, 1.0, 1e10, 5e9), None);
        let crit = probe.critical_dt.unwrap();
        let mut v = incline(theta, 20.0, 1.0, 1.0, 1e10, 5e9);
        v["control"]["dt"] = json!(3.0 * crit);
        let r = run_value(&v, None);
        println!("theta {theta}: {}", r.stop_reason);
        assert_eq!(r.outcome, Outcome::Diverged);
        assert!(r.stop_reason.contains("step") && r.stop_reason.contains("\"b1\""));
        assert!(r
            .diagnostics
            .warnings
            .iter()
            .any(|w| w.contains("above the critical time step")));
        assert!(r.is_finite());
        // It stopped early, at the step it names, rather than running on into overflow.
        assert!(r.steps < 1000, "stopped at step {}", r.steps);
    }
}

fn rot_matrix(rv: [f64; 3]) -> nalgebra::Matrix3<f64> {
    *nalgebra::Rotation3::new(nalgebra::Vector3::from(rv)).matrix()
}

#[test]
fn free_box_keeps_angular_momentum_and_energy_and_precesses_at_the_analytic_rate() {
    let w0 = [0.3, 0.0, 1.0];
    let v = json!({
        "version": 1, "gravity": [0, 0, 0],
        "materials": {"rock": {"density": 2600.0}},
        "joints": {"default": {"kn": 1e10, "ks": 5e9, "friction_deg": 30}},
        "blocks": [{"id": "b1", "material": "rock", "box": {"center": [0, 0, 0], "size": [1, 1, 2]},
                    "angular_velocity": w0}],
        "control": {"duration": 100.0, "dt_factor": 0.1, "record_every": 100}
    });
    let r = run_value(&v, None);
    let m = 2600.0 * 2.0;
    let (i1, i3) = (m * (1.0 + 4.0) / 12.0, m * 2.0 / 12.0);
    let ib = nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(i1, i1, i3));
    let l0 = ib * nalgebra::Vector3::from(w0);
    let e0 = 0.5 * l0.dot(&nalgebra::Vector3::from(w0));
    let b = block(&r, "b1");
    let rm = rot_matrix(b.rotation);
    let iw = rm * ib * rm.transpose();
    let w = nalgebra::Vector3::from(b.angular_velocity);
    let l = iw * w;
    let e = 0.5 * l.dot(&w);
    println!(
        "t {} s in {} steps: |L| {:.12e} vs {:.12e}, E {e:.12e} vs {e0:.12e}",
        r.time,
        r.steps,
        l.norm(),
        l0.norm()
    );
    assert!((l - l0).norm() / l0.norm() < 1e-6);
    assert!((e - e0).abs() / e0 < 1e-6);
    // Precession: the body's symmetry axis turns about L at |L|/I1.
    let rate = l0.norm() / i1;
    let axis = nalgebra::Unit::new_normalize(l0);
    let expect =
        nalgebra::Rotation3::from_axis_angle(&axis, rate * r.time) * nalgebra::Vector3::z();
    let got = rm * nalgebra::Vector3::z();
    println!("symmetry axis {got:?} vs {expect:?}");
    assert!((got - expect).norm() < 1e-6);
}

fn grid_scene(n: usize, ks_over_kn: f64) -> Value {
    let mut blocks = vec![json!({"id": "base", "material": "rock", "fixed": true,
        "box": {"center": [n as f64 / 2.0, n as f64 / 2.0, -0.5], "size": [n as f64 + 2.0, n as f64 + 2.0, 1.0]}})];
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                blocks.push(json!({"id": format!("g{i}_{j}_{k}"), "material": "rock",
                    "box": {"center": [i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5], "size": [1, 1, 1]}}));
            }
        }
    }
    json!({
        "version": 1, "gravity": [0, 0, -G],
        "materials": {"rock": {"density": 2600.0}},
        "joints": {"default": {"kn": 1e10, "ks": 1e10 * ks_over_kn, "friction_deg": 30}},
        "blocks": blocks,
        "control": {"duration": 0.05, "dt_factor": 0.1, "record_every": 10}
    })
}

#[test]
fn grid_with_ks_equal_kn_is_stable_at_the_automatic_dt() {
    let r = run_value(&grid_scene(5, 1.0), None);
    println!(
        "5x5x5: {} contacts, {} LPs, dt {:e}, {} steps, peak Ek {:e}, outcome {:?}",
        r.diagnostics.contacts,
        r.diagnostics.lumped_points,
        r.dt,
        r.steps,
        r.diagnostics.peak_kinetic,
        r.outcome
    );
    assert_eq!(r.diagnostics.contacts, 3 * 25 * 4 + 25);
    assert_ne!(r.outcome, Outcome::Diverged);
    // Bounded: the energy gravity could supply over the settlement is tiny.
    let top = r
        .blocks
        .iter()
        .map(|b| b.displacement[2].abs())
        .fold(0.0, f64::max);
    assert!(top < 1e-4, "settlement stays elastic-small: {top}");
}

#[test]
fn results_are_byte_identical_for_one_and_two_threads() {
    let mut docs = Vec::new();
    for threads in [1, 2] {
        let mut r = run_value(&grid_scene(4, 0.5), Some(threads));
        r.wall_seconds = 0.0;
        r.diagnostics.setup_seconds = 0.0;
        docs.push(serde_json::to_string(&r).unwrap());
    }
    assert_eq!(docs[0], docs[1]);
}

#[test]
fn every_shared_example_runs_and_agrees_with_its_expectation() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/examples");
    let mut n = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        if !name.ends_with(".expect.json") {
            continue;
        }
        let scene_path = path.with_file_name(name.replace(".expect.json", ".json"));
        let v: Value =
            serde_json::from_str(&std::fs::read_to_string(&scene_path).unwrap()).unwrap();
        let expect: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        let r = run_value(&v, None);
        n += 1;
        println!("{name}: {:?} {}", r.outcome, r.stop_reason);
        if let Some(id) = expect.get("block").and_then(Value::as_str) {
            let b = block(&r, id);
            if let Some(d) = expect.get("displacement").and_then(Value::as_f64) {
                let axis = expect["axis"].as_u64().unwrap() as usize;
                let accel = expect["accel"].as_f64().unwrap();
                // Check against the file's acceleration at the result's own time.
                let exact = 0.5 * accel * r.time * r.time;
                if d > 0.0 {
                    assert!(
                        (b.displacement[axis] - exact).abs() / exact < 0.01,
                        "{name}: {} vs {exact}",
                        b.displacement[axis]
                    );
                } else {
                    assert!(
                        b.displacement[axis].abs() < 1e-4,
                        "{name}: {}",
                        b.displacement[axis]
                    );
                }
            }
            if let Some(s) = expect.get("sliding").and_then(Value::as_bool) {
                assert_eq!(b.sliding, s, "{name}: sliding flag");
            }
            if let Some(t) = expect.get("topples").and_then(Value::as_bool) {
                assert_eq!(
                    norm(b.rotation) > 0.05,
                    t,
                    "{name}: topples (rotation {})",
                    norm(b.rotation)
                );
            }
            if expect.get("slides").and_then(Value::as_bool) == Some(false) {
                assert!(!b.sliding, "{name}: does not slide");
            }
        }
        if let Some(s) = expect.get("settlement").and_then(Value::as_object) {
            for (id, want) in s {
                let want = want.as_f64().unwrap();
                let got = block(&r, id).displacement[2];
                assert!(
                    (got - want).abs() / want.abs() < 0.01,
                    "{name} {id}: {got} vs {want}"
                );
            }
        }
        if let Some(o) = expect.get("outcome").and_then(Value::as_str) {
            assert_eq!(r.outcome.as_str(), o, "{name}: outcome");
        }
        // Strength-reduction factor against a limit-equilibrium value (relative tolerance).
        if let Some(want) = expect.get("fos").and_then(Value::as_f64) {
            let tol = expect["fos_tolerance"].as_f64().unwrap_or(0.01);
            let fos = r
                .fos
                .as_ref()
                .unwrap_or_else(|| panic!("{name}: the result has no fos"));
            println!(
                "{name}: factor {} (bracket {:?}, {} trials) vs {want}",
                fos.factor,
                fos.bracket,
                fos.trials.len()
            );
            assert!(
                (fos.factor - want).abs() <= tol * want,
                "{name}: factor {} vs {want}",
                fos.factor
            );
        }
        // Markland's tests: which joint orientations can slide or topple against the faces.
        if let Some(p) = expect.get("kinematics_possible").and_then(Value::as_object) {
            let k = serde_json::to_value(
                r.kinematics
                    .as_ref()
                    .unwrap_or_else(|| panic!("{name}: the result has no kinematics")),
            )
            .unwrap();
            for (mode, want) in p {
                assert_eq!(
                    &k["possible"][mode], want,
                    "{name}: kinematics.possible.{mode}"
                );
            }
        }
        // Newmark's permanent displacement of a block under base motion, along a direction.
        if let Some(m) = expect.get("newmark") {
            let d = block(&r, m["block"].as_str().unwrap()).displacement;
            let dir: Vec<f64> = m["direction"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect();
            let got: f64 = (0..3).map(|k| d[k] * dir[k]).sum();
            let want = m["displacement"].as_f64().unwrap();
            let tol = m["tolerance"].as_f64().unwrap();
            println!("{name}: Newmark displacement {got:.5} m vs {want:.5} m");
            assert!((got - want).abs() <= tol * want, "{name}: {got} vs {want}");
        }
        // Failure mechanism: the block's displacement points along trend/plunge.
        if let Some(m) = expect.get("mechanism") {
            let d = block(&r, m["block"].as_str().unwrap()).displacement;
            let (t, p) = (
                m["trend_deg"].as_f64().unwrap().to_radians(),
                m["plunge_deg"].as_f64().unwrap().to_radians(),
            );
            let want = [t.sin() * p.cos(), t.cos() * p.cos(), -p.sin()];
            let cos = (d[0] * want[0] + d[1] * want[1] + d[2] * want[2]) / norm(d);
            let angle = cos.clamp(-1.0, 1.0).acos().to_degrees();
            println!("{name}: displacement {d:?} is {angle:.3} deg off the expected direction");
            assert!(
                angle <= m["tolerance_deg"].as_f64().unwrap(),
                "{name}: displacement {d:?} is {angle} deg off"
            );
        }
    }
    assert!(n >= 8, "found {n} examples");
}

/// Every number as an f64, so that `1` and `1.0` compare equal.
fn numbers_as_f64(v: &Value) -> Value {
    match v {
        Value::Number(x) => json!(x.as_f64().expect("a finite number")),
        Value::Array(a) => Value::Array(a.iter().map(numbers_as_f64).collect()),
        Value::Object(o) => Value::Object(
            o.iter()
                .map(|(k, x)| (k.clone(), numbers_as_f64(x)))
                .collect(),
        ),
        _ => v.clone(),
    }
}

#[test]
fn the_deformable_column_example_is_the_benchs_ten_cube_column() {
    // examples/deformable-column.json is `slopedem bench deformable`'s settlement scene (and
    // tests/it/deformable.rs's), so its .expect.json holds the same run to ρg(Hz − z²/2)/E.
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/deformable-column.json"
    ))
    .unwrap();
    let example: Value = serde_json::from_str(&text).unwrap();
    let bench = slopedem_bench::deformable::ten_cubes(1e5, 0.0).scene();
    assert_eq!(numbers_as_f64(&example), numbers_as_f64(&bench));
}

#[test]
fn the_portable_and_the_simd_kernel_give_the_same_bits() {
    // The toppling slope rotates and slides 44 blocks on many faces (rounding of every kernel
    // operation matters there; a grid settling straight down would hide it). The portable
    // lanes are forced by SLOPEDEM_PORTABLE_KERNEL; on a CPU without AVX2 and FMA both runs
    // are portable and the test still holds.
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/toppling-slope.json");
    let run = |portable: bool| -> Value {
        let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_slopedem"));
        cmd.args(["run", scene]);
        if portable {
            cmd.env("SLOPEDEM_PORTABLE_KERNEL", "1");
        } else {
            cmd.env_remove("SLOPEDEM_PORTABLE_KERNEL");
        }
        let out = cmd.output().expect("slopedem run");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).expect("a result document")
    };
    let (simd, portable) = (run(false), run(true));
    assert!(simd["steps"].as_u64().unwrap() > 1000);
    for key in ["steps", "time", "energy", "blocks", "outcome"] {
        assert_eq!(simd[key], portable[key], "{key}");
    }
}
