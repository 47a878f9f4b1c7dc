//! Factor of safety by strength reduction (issue 7) against limit equilibrium.

use serde_json::json;

use crate::physics::run_value;

/// A thin slab (4 × 4 × 0.02 m) on a 30° plane, φ 20°, cohesion (= tensile strength) sized
/// for a limit-equilibrium factor of 1.3, searched by strength reduction. Returns the scene and
/// that factor, (cA + W cos ψ tan φ)/(W sin ψ). Also used by the service's FoS job test.
pub fn cohesive_slab_fos_scene() -> (serde_json::Value, f64) {
    let (psi, phi, b, h) = (30f64.to_radians(), 20f64.to_radians(), 4.0, 0.02);
    let w = 2600.0 * 9.81 * b * b * h;
    let a = b * b;
    let c = (1.3 * w * psi.sin() - w * psi.cos() * phi.tan()) / a;
    let le = (c * a + w * psi.cos() * phi.tan()) / (w * psi.sin());
    let v = json!({
        "version": 1,
        "label": "fos slab",
        "gravity": [9.81 * psi.sin(), 0.0, -9.81 * psi.cos()],
        "materials": {"rock": {"density": 2600.0}},
        "joints": {"default": {"kn": 1e10, "ks": 5e9, "friction_deg": 20.0, "cohesion": c, "tensile_strength": c}},
        "blocks": [
            {"id": "base", "material": "rock", "fixed": true, "box": {"center": [0, 0, -0.5], "size": [40, 8, 1]}},
            {"id": "slab", "material": "rock", "box": {"center": [0, 0, h / 2.0], "size": [b, b, h]}}
        ],
        "control": {"duration": 1.0, "record_every": 10, "analysis": "fos",
                    "damping": {"contact": 0.3}, "stop": {"mode": "nonsliding_energy", "tolerance": 1e-6}}
    });
    (v, le)
}

#[test]
fn strength_reduction_factor_of_a_cohesive_planar_block_is_the_limit_equilibrium_one() {
    // The slab is thin: the overturning moment is negligible, so every LP carries the same
    // normal stress, as limit equilibrium assumes.
    let (v, le) = cohesive_slab_fos_scene();
    let r = run_value(&v, None);
    let fos = r.fos.as_ref().expect("fos report");
    println!(
        "SRM {:.4} bracket {:?} vs LE {le:.4}; {} trials, {:.3} s",
        fos.factor,
        fos.bracket,
        fos.trials.len(),
        r.wall_seconds
    );
    assert!((fos.factor - le).abs() / le < 0.01);
    assert!(fos.bracket[1] - fos.bracket[0] <= 0.01 + 1e-12);
    assert!(fos.bracket[0] <= le * 1.01 && le <= fos.bracket[1] * 1.01);
    assert_eq!(fos.mechanism, vec!["slab".to_string()]);
    // Every trial below the bracket is stable and every one above failed.
    for t in &fos.trials {
        if t.factor <= fos.bracket[0] {
            assert_eq!(t.verdict, "stable", "{t:?}");
        }
        if t.factor >= fos.bracket[1] {
            assert_eq!(t.verdict, "failed", "{t:?}");
        }
    }
}

#[test]
fn a_block_that_fails_at_every_factor_reports_the_lower_end() {
    // Frictionless, cohesionless: no strength to reduce; fails at once.
    let v = json!({
        "version": 1,
        "gravity": [4.905, 0.0, -8.4957],
        "materials": {"rock": {"density": 2600.0}},
        "joints": {"default": {"kn": 1e10, "ks": 5e9, "friction_deg": 0.0}},
        "blocks": [
            {"id": "base", "material": "rock", "fixed": true, "box": {"center": [0, 0, -0.5], "size": [40, 8, 1]}},
            {"id": "b", "material": "rock", "box": {"center": [0, 0, 0.5], "size": [1, 1, 1]}}
        ],
        "control": {"duration": 0.5, "analysis": "fos", "fos": {"min": 0.5, "max": 2.0}}
    });
    let r = run_value(&v, None);
    let fos = r.fos.as_ref().unwrap();
    assert_eq!(fos.factor, 0.5);
    assert!(r
        .diagnostics
        .warnings
        .iter()
        .any(|w| w.contains("fails even at the lowest")));
}
