//! Slope scenes (issues 6 and 7): the slope form cut into blocks and run, against the limit
//! equilibrium formulas of planar sliding and of the Hoek–Bray wedge, evaluated here from the
//! geometry. Each test states the formula it checks.

use crate::physics::run_value;
use serde_json::{json, Value};
use slopedem_solver::analysis::kinematics;
use slopedem_solver::result::{BlockResult, ResultDoc};
use slopedem_solver::scene::parse_scene;

const G: f64 = 9.81;
const RHO: f64 = 2600.0;

/// The kinematic report of a scene, as JSON.
fn kinematics(scene: &slopedem_solver::scene::Scene) -> Option<Value> {
    kinematics::kinematics(scene).map(|k| serde_json::to_value(k).expect("serialises"))
}

fn tan(deg: f64) -> f64 {
    deg.to_radians().tan()
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

fn free_blocks(r: &ResultDoc) -> Vec<&BlockResult> {
    r.blocks.iter().filter(|b| !b.fixed).collect()
}

/// Angle in degrees between `v` and the direction of trend/plunge (degrees).
fn angle_to(v: [f64; 3], trend: f64, plunge: f64) -> f64 {
    let (t, p) = (trend.to_radians(), plunge.to_radians());
    let d = [t.sin() * p.cos(), t.cos() * p.cos(), -p.sin()];
    let c = (v[0] * d[0] + v[1] * d[1] + v[2] * d[2]) / norm(v);
    c.clamp(-1.0, 1.0).acos().to_degrees()
}

fn read_example(name: &str) -> Value {
    let path = format!("{}/examples/{name}", env!("CARGO_MANIFEST_DIR"));
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

fn strong() -> Value {
    json!({ "kn": 1e10, "ks": 5e9, "friction_deg": 45, "cohesion": 1e6, "tensile_strength": 1e6 })
}

/// Daylight point of the planar example's joint: half way down the 1.5:1 face.
const XD: f64 = 20.0 + 20.0 / 1.5;
const PSI: f64 = 35.0;

/// One 35/090 joint daylighting at z = 20 in a 1.5:1 face (crest z = 40 from x = 0 to 20, toe
/// at x = 40), sides free: the block above it is a triangular prism 20 m long.
fn planar_scene(joint: Value, control: Value) -> Value {
    json!({
        "version": 1,
        "label": "planar block",
        "gravity": [0.0, 0.0, -G],
        "materials": { "rock": { "density": RHO } },
        "joints": { "bedding": joint, "intact": strong() },
        "slope": {
            "domain": { "min": [0, 0, 0], "max": [45, 20, 40] },
            "surface": [[0, 40], [20, 40], [40, 10], [60, 10]],
            "material": "rock", "intact": "intact",
            "planes": [ { "dip_deg": PSI, "dip_direction_deg": 90, "through": [XD, 10, 20], "joint": "bedding" } ],
            "fixed": { "bottom": true, "back": true, "sides": false }
        },
        "contacts": { "joint": "intact" },
        "control": control
    })
}

/// Weight (N) and base area (m²) of the planar block, from its triangle (xt, 40), (20, 40),
/// (XD, 20), xt = XD − 20/tan ψ, extruded 20 m.
fn planar_block() -> (f64, f64) {
    let xt = XD - 20.0 / tan(PSI);
    let volume = 0.5 * (20.0 - xt) * 20.0 * 20.0;
    let area = ((XD - xt).powi(2) + 20.0f64.powi(2)).sqrt() * 20.0;
    (RHO * G * volume, area)
}

/// RocPlane's factor: (c·A + W·cos ψ·tan φ)/(W·sin ψ).
fn planar_factor(c: f64, phi: f64) -> f64 {
    let (w, a) = planar_block();
    let psi = PSI.to_radians();
    (c * a + w * psi.cos() * tan(phi)) / (w * psi.sin())
}

fn joint(phi: f64, c: f64, t: f64) -> Value {
    json!({ "kn": 1e10, "ks": 5e9, "friction_deg": phi, "cohesion": c, "tensile_strength": t })
}

#[test]
fn single_daylighting_plane_slides_when_phi_is_below_its_dip_and_stands_above() {
    let control = json!({ "duration": 0.5, "record_every": 50, "damping": { "contact": 0.3 } });
    for phi in [30.0, 40.0] {
        let v = planar_scene(joint(phi, 0.0, 0.0), control.clone());
        let r = run_value(&v, None);
        let free = free_blocks(&r);
        assert_eq!(free.len(), 1, "one free block, the planar block");
        let gen = serde_json::to_value(r.diagnostics.generated.as_ref().unwrap()).unwrap();
        assert_eq!(gen["pairs_by_joint"], json!({ "bedding": 1 }));
        let b = free[0];
        let d = norm(b.displacement);
        // Sliding block: s = ½·g·(sin ψ − cos ψ·tan φ)·t² down the dip.
        let psi = PSI.to_radians();
        let exact = 0.5 * G * (psi.sin() - psi.cos() * tan(phi)).max(0.0) * r.time * r.time;
        println!(
            "phi {phi}: {} displacement {d:.5} m (free sliding {exact:.5} m), sliding {}, {} steps, wall {:.3} s",
            b.id, b.sliding, r.steps, r.wall_seconds
        );
        if phi < PSI {
            assert!(b.sliding);
            assert!(angle_to(b.displacement, 90.0, PSI) < 0.5, "down the dip");
            assert!((d - exact).abs() < 0.05 * exact, "{d} vs {exact}");
        } else {
            assert!(!b.sliding);
            assert!(d < 1e-4, "stands: {d}");
        }
        // Markland's planar test says the same: the plane daylights, possible iff φ < ψ.
        let k = kinematics(&parse_scene(&v.to_string()).unwrap()).unwrap();
        assert_eq!(k["planar"][0]["possible"], phi < PSI);
    }
}

/// Upward unit normal of a plane (x east, y north, z up).
fn up(dip: f64, dd: f64) -> [f64; 3] {
    let (d, a) = (dip.to_radians(), dd.to_radians());
    [a.sin() * d.sin(), a.cos() * d.sin(), d.cos()]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Hoek & Bray's dry wedge, friction only: FS = A·tan φ_A + B·tan φ_B with
/// A = (cos ψ_a − cos ψ_b·cos θ)/(sin ψ_i·sin² θ), B = (cos ψ_b − cos ψ_a·cos θ)/(sin ψ_i·sin² θ),
/// ψ_i the plunge of the line of intersection, θ the angle between the normals. Returns
/// (A, B, trend, plunge) of planes 40/130 (A) and 60/220 (B), 3DEC's sliding wedge.
fn hoek_bray() -> (f64, f64, f64, f64) {
    let (na, nb) = (up(40.0, 130.0), up(60.0, 220.0));
    let mut l = cross(na, nb);
    let n = norm(l);
    l = l.map(|x| x / n);
    if l[2] > 0.0 {
        l = l.map(|x| -x);
    }
    let plunge = (-l[2]).asin();
    let trend = l[0].atan2(l[1]).to_degrees().rem_euclid(360.0);
    let ct = dot(na, nb);
    let s2 = 1.0 - ct * ct;
    let (ca, cb) = (40f64.to_radians().cos(), 60f64.to_radians().cos());
    let a = (ca - cb * ct) / (plunge.sin() * s2);
    let b = (cb - ca * ct) / (plunge.sin() * s2);
    (a, b, trend, plunge.to_degrees())
}

/// The two planes through a point half way up a 72° face (local (25, 25)) facing 160°, so that
/// their line of intersection (trend ≈ 156°) daylights: one free tetrahedral wedge.
fn wedge_scene(ja: Value, jb: Value, control: Value) -> Value {
    let az = 160f64.to_radians();
    let q = [25.0 * az.sin(), 25.0 * az.cos(), 25.0];
    json!({
        "version": 1,
        "label": "3DEC sliding wedge",
        "gravity": [0.0, 0.0, -G],
        "materials": { "rock": { "density": RHO } },
        "joints": { "ja": ja, "jb": jb, "intact": strong() },
        "slope": {
            "domain": { "min": [0, -30, 0], "max": [60, 30, 40] },
            "surface": [[0, 40], [20, 40], [30, 10], [60, 10]],
            "material": "rock", "intact": "intact", "x_azimuth_deg": 160.0,
            "planes": [
                { "dip_deg": 40, "dip_direction_deg": 130, "through": q, "joint": "ja" },
                { "dip_deg": 60, "dip_direction_deg": 220, "through": q, "joint": "jb" }
            ]
        },
        "contacts": { "joint": "intact" },
        "control": control
    })
}

#[test]
fn wedge_slides_below_the_hoek_bray_critical_angle_and_stands_above() {
    let (a, b, trend, plunge) = hoek_bray();
    // Equal φ on both planes: FS = (A + B)·tan φ = 1 at the critical angle.
    let critical = (1.0 / (a + b)).atan().to_degrees();
    println!(
        "Hoek-Bray: A {a:.5}, B {b:.5}, line {trend:.2}/{plunge:.2}, critical phi {critical:.3}"
    );
    assert!((critical - 33.357).abs() < 0.01);
    let control = json!({ "duration": 0.5, "record_every": 50, "damping": { "contact": 0.3 } });
    for phi in [critical - 3.0, critical + 3.0] {
        let v = wedge_scene(joint(phi, 0.0, 0.0), joint(phi, 0.0, 0.0), control.clone());
        let r = run_value(&v, None);
        let free = free_blocks(&r);
        assert_eq!(free.len(), 1, "one free block, the wedge");
        let w = free[0];
        let d = norm(w.displacement);
        // Sliding along the line: s = ½·g·sin ψ_i·(1 − FS)·t².
        let fs = (a + b) * tan(phi);
        let exact = 0.5 * G * plunge.to_radians().sin() * (1.0 - fs).max(0.0) * r.time * r.time;
        println!(
            "phi {phi:.3} (FS {fs:.4}): displacement {d:.5} m (rigid wedge {exact:.5} m), sliding {}, wall {:.3} s",
            w.sliding, r.wall_seconds
        );
        if phi < critical {
            assert!(w.sliding);
            let off = angle_to(w.displacement, trend, plunge);
            assert!(off < 1.0, "along the line of intersection: {off} deg off");
            assert!((d - exact).abs() < 0.1 * exact, "{d} vs {exact}");
        } else {
            assert!(!w.sliding);
            assert!(d < 1e-3, "stands: {d}");
        }
    }
}

/// Strength-reduction control for the issue-7 checks: contact damping (mass damping would
/// resist the rigid sliding of a failed trial), bisection to 0.005.
fn fos_control() -> Value {
    json!({
        "duration": 2.0, "record_every": 20, "damping": { "contact": 0.3 },
        "analysis": "fos",
        "fos": { "tolerance": 0.005, "min": 0.5, "max": 3.0, "failure_displacement": 0.01 }
    })
}

fn report_fos(name: &str, r: &ResultDoc, le: f64) -> f64 {
    let f = r.fos.as_ref().expect("fos result");
    println!(
        "{name}: strength reduction {:.5} (bracket [{:.5}, {:.5}], {} trials, wall {:.3} s), limit equilibrium {le:.5}, error {:.3}%",
        f.factor,
        f.bracket[0],
        f.bracket[1],
        f.trials.len(),
        r.wall_seconds,
        100.0 * (f.factor - le) / le
    );
    for t in &f.trials {
        println!(
            "  F {:.5}: {} after {} steps, max displacement {:.3e} m, {:.3} s",
            t.factor, t.verdict, t.steps, t.max_displacement, t.wall_seconds
        );
    }
    f.factor
}

#[test]
fn planar_block_strength_reduction_factor_is_the_limit_equilibrium_factor() {
    // c = 30 kPa, φ = 30°; the joint's tensile strength equals its cohesion (a cemented
    // joint; nothing is in tension, so limit equilibrium does not depend on it).
    let (c, phi) = (3e4, 30.0);
    let le = planar_factor(c, phi);
    let v = planar_scene(joint(phi, c, c), fos_control());
    let r = run_value(&v, None);
    let f = report_fos("planar, c 30 kPa, phi 30", &r, le);
    assert!((f - le).abs() < 0.01 * le, "{f} vs {le}");
    assert_eq!(r.fos.as_ref().unwrap().mechanism.len(), 1);
    // The result's kinematic report: the limit equilibrium of the generated block is the
    // same formula, and the two factors agree, so no warning compares them.
    let k = serde_json::to_value(
        r.kinematics
            .as_ref()
            .expect("kinematics beside fos in the result"),
    )
    .unwrap();
    assert_eq!(
        k,
        kinematics(&parse_scene(&v.to_string()).unwrap()).unwrap()
    );
    assert!(
        !r.diagnostics
            .warnings
            .iter()
            .any(|w| w.contains("limit equilibrium gives")),
        "{:?}",
        r.diagnostics.warnings
    );
    let kf = k["summary"]["min_factor"]["factor"].as_f64().unwrap();
    assert!((kf - le).abs() < 1e-9 * le, "{kf} vs {le}");
    assert_eq!(k["summary"]["min_factor"]["mode"], "planar");
}

#[test]
fn planar_block_without_tensile_strength_keeps_its_cohesion() {
    // The same block with c = 100 kPa and no tensile strength: the base is in compression
    // everywhere, so the factor is still (cA + W cos ψ tan φ)/(W sin ψ).
    let (c, phi) = (1e5, 30.0);
    let le = planar_factor(c, phi);
    let r = run_value(&planar_scene(joint(phi, c, 0.0), fos_control()), None);
    let f = report_fos("planar, c 100 kPa, no tension", &r, le);
    assert!((f - le).abs() < 0.01 * le, "{f} vs {le}");
}

#[test]
fn wedge_strength_reduction_factor_is_hoek_bray_and_it_slides_along_the_intersection() {
    // Different friction on the two planes: FS = A·tan φ_A + B·tan φ_B.
    let (a, b, trend, plunge) = hoek_bray();
    let (phi_a, phi_b) = (38.0, 32.0);
    let le = a * tan(phi_a) + b * tan(phi_b);
    let v = wedge_scene(
        joint(phi_a, 0.0, 0.0),
        joint(phi_b, 0.0, 0.0),
        fos_control(),
    );
    let r = run_value(&v, None);
    let f = report_fos("wedge 40/130 phi 38, 60/220 phi 32", &r, le);
    assert!((f - le).abs() < 0.01 * le, "{f} vs {le}");
    // The mechanism: the failed trial just above the factor moves the wedge along the line
    // of intersection.
    let fos = r.fos.as_ref().unwrap();
    assert_eq!(fos.mechanism.len(), 1);
    // The result shows a failed trial above the factor in which the wedge moved beyond the
    // failure threshold.
    let shown = &fos.trials[fos.shown_trial as usize - 1];
    assert_eq!(shown.verdict, "failed");
    assert!(
        shown.factor >= fos.bracket[1] && shown.max_displacement > 0.01,
        "{shown:?}"
    );
    let w = r.blocks.iter().find(|b| b.id == fos.mechanism[0]).unwrap();
    let off = angle_to(w.displacement, trend, plunge);
    println!(
        "mechanism {}: displacement {:?}, {off:.3} deg off the line {trend:.2}/{plunge:.2}",
        w.id, w.displacement
    );
    assert!(norm(w.displacement) > 0.005);
    assert!(off < 2.0, "{off} deg off the line of intersection");
    // The result's kinematic report finds the same wedge with the same factor.
    let k = serde_json::to_value(
        r.kinematics
            .as_ref()
            .expect("kinematics beside fos in the result"),
    )
    .unwrap();
    let blk = &k["blocks"][0];
    assert_eq!(blk["mode"], "wedge");
    assert_eq!(blk["blocks"][0], json!(w.id));
    assert!((blk["factor"].as_f64().unwrap() - le).abs() < 1e-9 * le);
}

#[test]
fn wedge_factor_with_the_default_damping_is_hoek_bray() {
    let (a, b, _, _) = hoek_bray();
    let le = (a + b) * tan(36.0);
    let mut control = fos_control();
    control["damping"] = json!({ "mass": 0.0, "contact": 0.0 });
    let r = run_value(
        &wedge_scene(joint(36.0, 0.0, 0.0), joint(36.0, 0.0, 0.0), control),
        None,
    );
    let f = report_fos("wedge phi 36, default damping", &r, le);
    assert!((f - le).abs() < 0.01 * le, "{f} vs {le}");
}

#[test]
fn stable_and_failing_example_slopes_end_on_the_right_side_of_one() {
    // examples/wedge-slope.json: φ 36° > the critical 33.4°, FS = (A + B)·tan 36° > 1.
    let (a, b, _, _) = hoek_bray();
    let r = run_value(&read_example("wedge-slope.json"), None);
    let f = report_fos("examples/wedge-slope.json", &r, (a + b) * tan(36.0));
    assert!(f > 1.0);
    // examples/planar-slope.json: φ 30° < ψ 35°, c 0: FS = tan 30°/tan 35° < 1.
    let mut v = read_example("planar-slope.json");
    v["control"]["analysis"] = json!("fos");
    v["control"]["fos"] = json!({ "tolerance": 0.005, "min": 0.5, "max": 2.0 });
    let r = run_value(&v, None);
    let f = report_fos(
        "examples/planar-slope.json as fos",
        &r,
        tan(30.0) / tan(PSI),
    );
    assert!(f < 1.0);
}

#[test]
fn toppling_example_topples_where_markland_says_it_can() {
    let v = read_example("toppling-slope.json");
    // Goodman–Bray: joints 70/270 dip into the 60/090 face and (90 − 70) + φ 20 = 40 < 60.
    let k = kinematics(&parse_scene(&v.to_string()).unwrap()).unwrap();
    assert_eq!(k["possible"]["toppling"], json!(["joint_sets[0]"]));
    assert_eq!(k["possible"]["planar"], json!([]));
    let r = run_value(&v, None);
    // The columns turn outward, about +y (the face dips to +x): the top moves out.
    let turned: Vec<f64> = free_blocks(&r)
        .iter()
        .map(|b| b.rotation[1])
        .filter(|&ry| ry > 0.03)
        .collect();
    let against = free_blocks(&r)
        .iter()
        .filter(|b| b.rotation[1] < -0.01)
        .count();
    println!(
        "toppling: {} of {} free blocks turned outward by > 0.03 rad (largest {:.3}), {against} the other way, wall {:.2} s",
        turned.len(),
        free_blocks(&r).len(),
        turned.iter().cloned().fold(0.0, f64::max),
        r.wall_seconds
    );
    assert!(turned.len() >= 10);
    assert_eq!(against, 0);
}

#[test]
fn open_pit_example_generates_runs_and_reports_its_kinematics() {
    let v = read_example("open-pit.json");
    let scene = parse_scene(&v.to_string()).unwrap();
    let k = kinematics(&scene).unwrap();
    // Four 70° bench faces facing east: one orientation for the tests.
    assert_eq!(k["faces"].as_array().unwrap().len(), 4);
    assert_eq!(k["planar"].as_array().unwrap().len(), 3);
    // Bedding 35/090 daylights with φ 30 < 35; the 80/270 set topples: 10 + 32 < 70.
    assert_eq!(k["possible"]["planar"], json!(["joint_sets[0]"]));
    assert_eq!(k["possible"]["toppling"], json!(["joint_sets[1]"]));
    let s = &k["summary"];
    println!("open pit kinematics: {s}");
    assert!(s["removable"].as_u64().unwrap() > 0);
    let r = run_value(&v, None);
    let gen = serde_json::to_value(r.diagnostics.generated.as_ref().unwrap()).unwrap();
    println!(
        "open pit: {} blocks ({} free), {} contacts, {} LPs, {} steps, {:?}, wall {:.2} s",
        gen["blocks"],
        gen["free_blocks"],
        r.diagnostics.contacts,
        r.diagnostics.lumped_points,
        r.steps,
        r.outcome,
        r.wall_seconds
    );
    assert_eq!(gen["persistence"].as_array().unwrap().len(), 3);
    assert_ne!(r.outcome.as_str(), "diverged");
}

#[test]
fn ten_thousand_block_slope_generates_with_every_block_valid() {
    // The benchmark slope (`slopedem bench slope --blocks 10000` times it).
    let scene = slopedem_bench::slope::slope_scene(1.45);
    let assembly = slopedem_solver::slope::generate(&scene).unwrap();
    let blocks = &assembly.polyhedra;
    let gen = serde_json::to_value(&assembly.slope.as_ref().unwrap().generated).unwrap();
    println!(
        "{} blocks, {} free, {} pairs, smallest {}, thinnest {}",
        blocks.len(),
        gen["free_blocks"],
        gen["pairs"],
        gen["smallest_block"],
        gen["thinnest_block"]
    );
    assert!(blocks.len() >= 10_000, "{}", blocks.len());
    let rock = gen["rock_volume"].as_f64().unwrap();
    let total = gen["block_volume_total"].as_f64().unwrap();
    let dropped = gen["slivers"]["dropped_volume"].as_f64().unwrap();
    assert!((total + dropped - rock).abs() < 1e-9 * rock);
}
