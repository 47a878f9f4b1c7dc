//! The equilibrium start (issue 13, contract 1.1 §1 `control.initial`): runs that start from
//! the static elastic equilibrium show no penalty-spring ringing, and nothing that should
//! stand creeps. Each test states the formula it checks and the tolerance.

use super::physics::{incline, run_value};
use serde_json::{json, Value};
use slopedem_solver::result::{Outcome, ResultDoc};

const G: f64 = 9.81;

fn block<'a>(r: &'a ResultDoc, id: &str) -> &'a slopedem_solver::result::BlockResult {
    r.blocks.iter().find(|b| b.id == id).expect("block")
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// ½·g·(sin θ − tan φ·cos θ)·t², the rigid sliding distance.
fn sliding_distance(theta_deg: f64, phi_deg: f64, t: f64) -> f64 {
    let th = theta_deg.to_radians();
    0.5 * G * (th.sin() - phi_deg.to_radians().tan() * th.cos()) * t * t
}

fn from_equilibrium(mut v: Value) -> Value {
    v["control"]["initial"] = json!("equilibrium");
    v
}

#[test]
fn sliding_block_from_equilibrium_follows_half_a_t_squared_within_0_1_percent() {
    let mut v = from_equilibrium(incline(30.0, 20.0, 1.0, 1.0, 1e9, 5e8));
    v["control"]["record_every"] = json!(1);
    let r = run_value(&v, Some(1));
    let init = r.initial.as_ref().expect("initial report");
    println!("initial {init:?}");
    assert_eq!(r.diagnostics.settings.initial, "equilibrium");
    assert!(init.residual < 1e-10, "residual {}", init.residual);
    // The joints cannot hold it: it starts balanced but for its acceleration.
    assert_eq!(init.sliding_blocks, vec!["b1".to_string()]);
    let b = block(&r, "b1");
    let exact = sliding_distance(30.0, 20.0, r.time);
    let err = (b.displacement[0] - exact).abs() / exact;
    println!(
        "t = {} s: {:.6e} m against {exact:.6e} m, error {err:.2e}",
        r.time, b.displacement[0]
    );
    assert!(err < 1e-3, "final displacement within 0.1%: {err:e}");
    assert!(b.sliding, "flagged sliding");
    // The recorded history: the kinetic energy ½·m·v², v = a·t, within 0.2% after 0.1 s
    // (the energy record carries Ek; the displacement follows from it with the same error).
    let th = 30f64.to_radians();
    let a = G * (th.sin() - 20f64.to_radians().tan() * th.cos());
    let m = 2600.0;
    let mut worst: f64 = 0.0;
    for rec in r.energy.iter().filter(|e| e.time >= 0.1) {
        // Ek at a record is the energy at its step (the mean of the two half steps): v = a·t.
        let v = a * rec.time;
        let e = 0.5 * m * v * v;
        worst = worst.max((rec.kinetic - e).abs() / e);
    }
    println!("worst relative Ek error after 0.1 s: {worst:.2e}");
    assert!(
        worst < 2e-3,
        "every record after 0.1 s within 0.2%: {worst:e}"
    );
}

#[test]
fn sticking_block_from_equilibrium_moves_less_than_a_micrometre_undamped() {
    let mut v = from_equilibrium(incline(30.0, 35.0, 1.0, 1.0, 1e9, 5e8));
    v["control"]["duration"] = json!(1.0);
    let r = run_value(&v, None);
    let b = block(&r, "b1");
    let d = norm(b.displacement);
    println!(
        "moved {d:.3e} m from equilibrium (equilibrium itself {:?}), flagged {:?}",
        b.initial_displacement, b.first_sliding_step
    );
    assert!(d < 1e-6, "moves less than 1e-6 m: {d:e}");
    assert!(
        !b.sliding && b.first_sliding_step.is_none(),
        "never flagged"
    );
    let init = r.initial.as_ref().expect("initial");
    assert!(init.residual < 1e-10, "residual {}", init.residual);
    // The state is admissible: the weight's line meets the base at e = tan θ·h/2 from the
    // centre, outside the kern of the four LPs (at ±a/3 on the axes of an a×a face: the kern
    // of a linear distribution is Σx²/(n·x_max) = a/6), so the uphill LP opens; the two LPs
    // on the other axis then carry too little normal force for their share of the shear and
    // slip, and the downhill LP holds the rest.
    let (h, a) = (1.0, 1.0);
    let e = 30f64.to_radians().tan() * h / 2.0;
    assert!(e > a / 6.0);
    assert!(init.admissible, "{init:?}");
    assert_eq!((init.open_lps, init.slipping_lps), (1, 2), "{init:?}");
    assert!(init.sliding_blocks.is_empty());
    let u = b.initial_displacement.expect("initial displacement");
    // max_displacement = |u| + |θ|·L, L = sqrt(2·tr I/m) = 1 m for the unit cube.
    let th = b.initial_rotation.expect("initial rotation");
    let expect = norm(u) + norm(th) * 1.0;
    assert!(
        (init.max_displacement - expect).abs() <= 1e-12 * expect,
        "{} vs {expect}",
        init.max_displacement
    );
}

#[test]
fn at_rest_is_the_version_1_start_and_stays_the_default_for_explicit_blocks() {
    let v = incline(30.0, 35.0, 1.0, 1.0, 1e9, 5e8);
    let r = run_value(&v, None);
    assert_eq!(r.diagnostics.settings.initial, "at_rest");
    assert!(r.initial.is_none());
    assert!(block(&r, "b1").initial_displacement.is_none());
    // And the at-rest start of a stuck block rings: it moves more than the equilibrium start
    // lets it (the transient this issue removes).
    let d_rest = norm(block(&r, "b1").displacement);
    let eq = run_value(&from_equilibrium(v), None);
    let d_eq = norm(block(&eq, "b1").displacement);
    println!("at rest {d_rest:.3e} m, from equilibrium {d_eq:.3e} m");
    assert!(d_eq < 1e-3 * d_rest, "{d_eq:e} vs {d_rest:e}");
}

#[test]
fn a_floating_block_starts_as_given_with_a_warning_naming_it() {
    let mut v = from_equilibrium(incline(30.0, 35.0, 1.0, 1.0, 1e9, 5e8));
    v["blocks"].as_array_mut().unwrap().push(json!({
        "id": "floater", "material": "rock",
        "box": {"center": [10, 0, 5], "size": [1, 1, 1]}
    }));
    v["control"]["duration"] = json!(0.05);
    let r = run_value(&v, None);
    let init = r.initial.as_ref().expect("initial");
    assert_eq!(init.unsupported, vec!["floater".to_string()]);
    assert!(
        r.diagnostics
            .warnings
            .iter()
            .any(|w| w.contains("no static equilibrium") && w.contains("\"floater\"")),
        "{:?}",
        r.diagnostics.warnings
    );
    assert_eq!(block(&r, "floater").initial_displacement, Some([0.0; 3]));
    // It falls freely from where it was given: ½·g·t² along gravity.
    let t = r.time;
    let d = norm(block(&r, "floater").displacement);
    assert!(
        (d - 0.5 * G * t * t).abs() < 1e-6,
        "{d} vs {}",
        0.5 * G * t * t
    );
    // The supported block did start from its equilibrium.
    assert!(norm(block(&r, "b1").initial_displacement.unwrap()) > 0.0);
}

#[test]
fn a_singular_equilibrium_is_named_and_the_run_starts_at_rest() {
    // ks = 0: the springs do not restrain sliding, the stiffness is singular.
    let mut v = from_equilibrium(incline(30.0, 35.0, 1.0, 1.0, 1e9, 5e8));
    v["joints"]["default"]["ks"] = json!(0.0);
    v["control"]["duration"] = json!(0.01);
    let r = run_value(&v, None);
    let init = r.initial.as_ref().expect("initial");
    assert_eq!(init.method, "none");
    let e = init.error.as_deref().expect("error named");
    assert!(e.contains("singular"), "{e}");
    assert!(r
        .diagnostics
        .warnings
        .iter()
        .any(|w| w.contains("starts at rest")));
    assert_ne!(r.outcome, Outcome::Diverged);
    assert!(r.is_finite());
}

/// The slope form's single block on a 35° plane with φ 45° (factor of safety
/// tan 45°/tan 35° = 1.43), undamped for 2 s with the default start.
fn slope_block_35_phi_45() -> Value {
    let mut v: Value =
        serde_json::from_str(include_str!("../../examples/planar-slope.json")).expect("json");
    v["joints"]
        .as_object_mut()
        .unwrap()
        .values_mut()
        .for_each(|j| {
            if j.get("friction_deg").is_some() {
                j["friction_deg"] = json!(45.0);
            }
        });
    v["control"] = json!({"duration": 2.0, "record_every": 100});
    v
}

#[test]
fn slope_form_block_with_fs_1_43_stands_still_from_the_default_start() {
    let v = slope_block_35_phi_45();
    let r = run_value(&v, None);
    assert_eq!(
        r.diagnostics.settings.initial, "equilibrium",
        "slope default"
    );
    let init = r.initial.as_ref().expect("initial");
    println!("initial {init:?}");
    assert!(init.residual < 1e-10, "residual {}", init.residual);
    let worst = r
        .blocks
        .iter()
        .filter(|b| !b.fixed)
        .map(|b| norm(b.displacement))
        .fold(0.0, f64::max);
    println!(
        "largest displacement from equilibrium over {} s: {worst:.3e} m; outcome {:?}",
        r.time, r.outcome
    );
    assert!(
        worst < 1e-4,
        "every block moves less than 1e-4 m: {worst:e}"
    );
    assert!(r.blocks.iter().all(|b| !b.sliding), "none flagged");
}

/// examples/stack-of-five.json with `analysis: "fos"` and the joints' stiffness set to `kn`
/// (ks = kn/2).
fn stack_fos(kn: f64) -> Value {
    let mut v: Value =
        serde_json::from_str(include_str!("../../examples/stack-of-five.json")).expect("json");
    for j in v["joints"].as_object_mut().unwrap().values_mut() {
        j["kn"] = json!(kn);
        j["ks"] = json!(kn / 2.0);
    }
    v["control"]["analysis"] = json!("fos");
    v
}

#[test]
fn a_flat_stack_on_soft_joints_cannot_fail_by_strength_reduction() {
    // Issue 12 item 1: kn 1e7 settles 3.8 cm elastically, beyond failure_displacement; from
    // the equilibrium start (the fos default) that settlement is not counted as motion.
    for kn in [1e7, 1e10] {
        let r = run_value(&stack_fos(kn), None);
        assert_eq!(r.diagnostics.settings.initial, "equilibrium", "fos default");
        let f = r.fos.as_ref().expect("fos");
        println!("kn {kn:e}: factor {} bracket {:?}", f.factor, f.bracket);
        let max = 5.0; // FosSpec's default maximum
        assert_eq!(f.bracket, [max, max], "stable at every trial factor");
        assert!(
            r.diagnostics
                .warnings
                .iter()
                .any(|w| w.contains("stable even at the highest")),
            "{:?}",
            r.diagnostics.warnings
        );
        assert!(f.trials.iter().all(|t| t.verdict == "stable"));
    }
}

/// examples/wedge-slope.json (joints 40/130 and 60/220, φ 36°) at joint stiffness `kn`.
fn wedge_fos(kn: f64) -> Value {
    let mut v: Value =
        serde_json::from_str(include_str!("../../examples/wedge-slope.json")).expect("json");
    for name in ["j1", "j2"] {
        v["joints"][name]["kn"] = json!(kn);
        v["joints"][name]["ks"] = json!(kn / 2.0);
    }
    v
}

#[test]
fn the_wedge_factor_matches_hoek_bray_on_stiff_joints() {
    // Issue 12 item 2: at kn 1e11 every trial used to be "failed" (the settle criterion met
    // the round-off floor). The Hoek–Bray factor is the kinematic check's, computed from the
    // same planes by limit equilibrium.
    for kn in [1e9, 1e11, 1e13] {
        let r = run_value(&wedge_fos(kn), None);
        let f = r.fos.as_ref().expect("fos").factor;
        let le = r
            .kinematics
            .as_ref()
            .and_then(|k| k.summary.as_ref())
            .and_then(|s| s.min_factor.as_ref())
            .expect("a removable wedge")
            .factor;
        println!("kn {kn:e}: strength reduction {f:.4}, Hoek-Bray {le:.4}");
        assert!((f - le).abs() / le < 0.01, "within 1%: {f} vs {le}");
    }
}
