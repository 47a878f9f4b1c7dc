//! The loads of a real slope analysis (issue 14, contract 1.1 §2): water pressure in the
//! joints, a pseudo-static seismic coefficient, bolts and applied forces. Each test computes
//! its limit-equilibrium formula here and checks the strength-reduction factor (and the
//! `kinematics` cross-check) against it with the tolerance.

use crate::physics::run_value;
use serde_json::{json, Value};
use slopedem_solver::result::ResultDoc;

const G: f64 = 9.81;
const RHO: f64 = 2600.0;
const GAMMA_W: f64 = 9810.0;
/// The real incline of the issue: 35°, dipping toward +x (azimuth 90), gravity along −z.
const PSI: f64 = 35.0;
const PHI: f64 = 30.0;

/// Unit normal of the incline (up and out of the slope).
fn normal() -> [f64; 3] {
    let p = PSI.to_radians();
    [p.sin(), 0.0, p.cos()]
}

fn along_normal(s: f64) -> [f64; 3] {
    normal().map(|c| c * s)
}

/// A 4×4×1 m block on a fixed 35° incline through the origin (gravity −z), φ 30°, cohesion
/// `c` Pa, kn 1e10, searched by strength reduction.
fn incline(c: f64) -> Value {
    let rot = json!({"axis": [0, 1, 0], "angle_deg": PSI});
    json!({
        "version": 1,
        "label": "4x4x1 block on a real 35 degree incline",
        "gravity": [0.0, 0.0, -G],
        "materials": {"rock": {"density": RHO}},
        "joints": {"default": {"kn": 1e10, "ks": 5e9, "friction_deg": PHI, "cohesion": c}},
        "blocks": [
            {"id": "base", "material": "rock", "fixed": true,
             "box": {"center": along_normal(-1.0), "size": [24, 12, 2], "rotation": rot}},
            {"id": "b1", "material": "rock",
             "box": {"center": along_normal(0.5), "size": [4, 4, 1], "rotation": rot}}
        ],
        "control": {"duration": 2.0, "record_every": 20, "analysis": "fos",
                    "damping": {"contact": 0.3},
                    "fos": {"tolerance": 0.005}}
    })
}

/// Weight W, base area A, sin ψ, cos ψ, tan φ of the incline block.
fn block_terms() -> (f64, f64, f64, f64, f64) {
    let p = PSI.to_radians();
    (
        RHO * G * 16.0,
        16.0,
        p.sin(),
        p.cos(),
        PHI.to_radians().tan(),
    )
}

fn factor(r: &ResultDoc) -> f64 {
    r.fos.as_ref().expect("a fos report").factor
}

/// The lowest limit-equilibrium factor of `kinematics` (with the loads).
fn kinematics_factor(r: &ResultDoc) -> f64 {
    let k = r.kinematics.as_ref().expect("a kinematics report");
    k.summary
        .as_ref()
        .and_then(|s| s.min_factor.as_ref())
        .expect("a removable body")
        .factor
}

fn check(name: &str, r: &ResultDoc, want: f64, srm_tol: f64, le_tol: f64) {
    let (srm, le) = (factor(r), kinematics_factor(r));
    println!("{name}: strength reduction {srm:.4}, kinematics {le:.4}, formula {want:.4}");
    assert!(
        (srm - want).abs() <= srm_tol * want,
        "{name}: SRM {srm} vs {want}"
    );
    assert!(
        (le - want).abs() <= le_tol * want,
        "{name}: kinematics {le} vs {want}"
    );
}

#[test]
fn water_on_the_incline_reduces_the_factor_by_the_uplift() {
    let c = 15e3;
    let (w, a, s, co, t) = block_terms();
    // The water level is 0.1 m above the highest point of the block's base (its upper edge,
    // 2 m up the 35° plane from the base's centroid at the origin).
    let h = 2.0 * s + 0.1;
    let u = GAMMA_W * a * (h - 0.0);
    let want = (c * a + (w * co - u) * t) / (w * s);
    let mut v = incline(c);
    v["loads"] = json!({"water": {"level": h}});
    let r = run_value(&v, None);
    check("water", &r, want, 0.01, 0.005);
    let water = r
        .loads
        .as_ref()
        .and_then(|l| l.water.as_ref())
        .expect("loads.water");
    let uplift = water.uplift["default"];
    assert!((uplift - u).abs() <= 1e-9 * u, "uplift {uplift} vs {u}");
}

#[test]
fn a_seismic_coefficient_out_of_the_slope_adds_its_drive() {
    let c = 15e3;
    let (w, a, s, co, t) = block_terms();
    let k = 0.1;
    let want = (c * a + (w * co - k * w * s) * t) / (w * s + k * w * co);
    let mut v = incline(c);
    v["loads"] = json!({"seismic": {"horizontal": k, "direction_deg": 90.0}});
    let r = run_value(&v, None);
    check("seismic", &r, want, 0.01, 0.005);
}

#[test]
fn a_pretensioned_bolt_normal_to_the_plane_adds_its_tension_to_the_normal_force() {
    let c = 5e3;
    let (w, a, s, co, t) = block_terms();
    let tension = 100e3;
    let want = (c * a + (w * co + tension) * t) / (w * s);
    let mut v = incline(c);
    v["loads"] = json!({"bolts": [{
        "id": "B1", "head": along_normal(0.9), "anchor": along_normal(-1.5),
        "stiffness": 1e8, "capacity": tension, "pretension": tension
    }]});
    let r = run_value(&v, None);
    check("bolt", &r, want, 0.01, 0.005);
    let b = &r.bolts[0];
    println!("bolt at the end: {b:?}");
    assert_eq!(b.id, "B1");
    assert!((b.axial_force - tension).abs() <= 0.01 * tension, "{b:?}");
}

/// Hoek–Bray's planar slope (Rock Slope Engineering, the 60 m example): face 50°, sliding
/// plane 35°, a vertical tension crack in the upper surface at the critical depth
/// z = H(1 − sqrt(cot ψf·tan ψp)), c = 10 t/m², φ 35°, γr 2.6 and γw 1.0 t/m³. Returns the
/// scene with `zw` metres of water in the crack (the phreatic line runs straight from its top
/// to the toe, Hoek–Bray's triangular U) and seismic coefficient `alpha`, and the Hoek–Bray
/// factor FS = (cA + (W(cos ψp − α sin ψp) − U − V sin ψp) tan φ)/(W(sin ψp + α cos ψp) + V cos ψp).
fn hoek_bray_slope(water_in_crack: bool, alpha: f64) -> (Value, f64) {
    let (h, pf, pp) = (60.0f64, 50f64.to_radians(), 35f64.to_radians());
    let z = h * (1.0 - (pp.tan() / pf.tan()).sqrt());
    let zw = if water_in_crack { z } else { 0.0 };
    let (x_toe, width) = (120.0, 10.0);
    let x_crest = x_toe - h / pf.tan();
    let x_crack = x_toe - (h - z) / pp.tan();
    let c = 10.0 * 1000.0 * G;
    let (gr, gw) = (RHO * G, 1000.0 * G);
    let w = 0.5 * gr * h * h * ((1.0 - (z / h).powi(2)) / pp.tan() - 1.0 / pf.tan());
    let a = (h - z) / pp.sin();
    let (u, v) = (0.5 * gw * zw * a, 0.5 * gw * zw * zw);
    let t = 35f64.to_radians().tan();
    let fs = (c * a + (w * (pp.cos() - alpha * pp.sin()) - u - v * pp.sin()) * t)
        / (w * (pp.sin() + alpha * pp.cos()) + v * pp.cos());
    let mut loads = json!({});
    if water_in_crack {
        loads["water"] =
            json!({"unit_weight": gw, "profile": [[x_crack, h - z + zw], [x_toe, 0.0]]});
    }
    if alpha > 0.0 {
        loads["seismic"] = json!({"horizontal": alpha});
    }
    let k = json!({"kn": 1e10, "ks": 5e9});
    let joint = |phi: f64, c: f64| {
        let mut j = k.clone();
        j["friction_deg"] = json!(phi);
        j["cohesion"] = json!(c);
        j
    };
    let mut intact = joint(45.0, 1e7);
    intact["tensile_strength"] = json!(1e7);
    intact["drained"] = json!(true);
    let scene = json!({
        "version": 1,
        "label": "Hoek-Bray planar slope, 60 m",
        "gravity": [0.0, 0.0, -G],
        "materials": {"rock": {"density": RHO}},
        "joints": {"bedding": joint(35.0, c), "crack": joint(0.0, 0.0), "intact": intact},
        "slope": {
            "domain": {"min": [0, 0, -20], "max": [160, width, h]},
            "surface": [[0, h], [x_crest, h], [x_toe, 0], [160, 0]],
            "material": "rock",
            "planes": [
                {"dip_deg": 35, "dip_direction_deg": 90, "through": [x_toe, 5, 0], "joint": "bedding"},
                {"dip_deg": 90, "dip_direction_deg": 90, "through": [x_crack, 5, h], "joint": "crack"}
            ],
            "fixed": {"bottom": true, "back": true, "sides": false},
            "intact": "intact"
        },
        "contacts": {"joint": "intact"},
        "control": {"duration": 5.0, "record_every": 50, "analysis": "fos",
                    "damping": {"contact": 0.3}, "fos": {"tolerance": 0.01}},
        "loads": loads
    });
    (scene, fs)
}

#[test]
fn the_hoek_bray_slope_dry_wet_shaken_and_both_matches_the_formula() {
    for (name, wet, alpha) in [
        ("dry", false, 0.0),
        ("crack full of water", true, 0.0),
        ("alpha 0.08", false, 0.08),
        ("both", true, 0.08),
    ] {
        let (v, want) = hoek_bray_slope(wet, alpha);
        let r = run_value(&v, None);
        check(name, &r, want, 0.02, 0.005);
        let k = r.kinematics.as_ref().unwrap();
        let body = &k.blocks[0];
        if wet || alpha > 0.0 {
            let without = body
                .factor_without_loads
                .expect("the factor without the loads");
            let (_, dry) = hoek_bray_slope(false, 0.0);
            assert!(
                (without - dry).abs() <= 0.005 * dry,
                "{name}: without loads {without} vs {dry}"
            );
        }
    }
}

#[test]
fn a_force_up_the_slope_at_the_centroid_reduces_the_drive() {
    let c = 15e3;
    let (w, a, s, co, t) = block_terms();
    // 50 kN up the dip at the centroid: FS = (cA + W cos ψ tan φ)/(W sin ψ − P).
    let p = 50e3;
    let up_dip = [-co, 0.0, s].map(|x| x * p);
    let want = (c * a + w * co * t) / (w * s - p);
    let mut v = incline(c);
    v["loads"] = json!({"forces": [{"block": "b1", "force": up_dip}]});
    let r = run_value(&v, None);
    check("force", &r, want, 0.01, 0.005);
}

#[test]
fn a_dowel_across_the_sliding_plane_resists_with_its_shear_capacity() {
    // A slack bar normal to the plane (no pretension, a soft axial spring) whose dowel carries
    // at most S across the bar. Strength reduction leaves the dowel's capacity alone, so at
    // the limit (cA + N tan φ)/F + S = W sin ψ: F = (cA + W cos ψ tan φ)/(W sin ψ − S).
    let c = 5e3;
    let (w, a, s, co, t) = block_terms();
    let cap = 50e3;
    let want = (c * a + w * co * t) / (w * s - cap);
    let mut v = incline(c);
    v["loads"] = json!({"bolts": [{
        "id": "D1", "head": along_normal(0.9), "anchor": along_normal(-1.5),
        "stiffness": 1.0, "capacity": 1e3, "shear_stiffness": 1e8, "shear_capacity": cap
    }]});
    let r = run_value(&v, None);
    let srm = factor(&r);
    println!(
        "dowel: strength reduction {srm:.4}, formula {want:.4}; bolt {:?}",
        r.bolts[0]
    );
    assert!(
        (srm - want).abs() <= 0.01 * want,
        "dowel: SRM {srm} vs {want}"
    );
}
