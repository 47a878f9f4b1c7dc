//! Deformable blocks (issue 18, the seed's BPEC model): each test states the formula it checks
//! and the tolerance. The scenes and measurements are `slopedem_bench::deformable`'s
//! (docs/deformable.md reports the same runs).

use serde_json::json;
use slopedem_bench::deformable::{self as bpec, Bar, Column, G, RHO};
use slopedem_solver::result::Outcome;

/// Settlement of the centroid at height z of a column of height H under its own weight, with
/// the joints' compliance: ρg(H·z − z²/2)/E + Σ over the joints below of W_above/(Kn·A).
fn settlement(n: usize, k: usize, young: f64, kn: f64) -> f64 {
    let (h, z) = (n as f64, k as f64 + 0.5);
    let rock = RHO * G * (h * z - 0.5 * z * z) / young;
    // Joint j (below cube j, 0 the base's) carries the n − j cubes above it; unit cubes.
    let joints: f64 = (0..=k).map(|j| (n - j) as f64 * RHO * G / kn).sum();
    rock + joints
}

#[test]
fn a_column_of_ten_cubes_settles_as_the_continuum_under_its_own_weight() {
    // E 1 GPa, ν 0, kn 1e14 (L·Kn/E 1e5), damped to rest.
    let c = Column {
        n: 10,
        young: 1e9,
        kn_ratio: 1e5,
        indent: 0.0,
        zeta: 0.1,
        duration: 0.2,
    };
    let run = bpec::column(&c);
    let top = -run.uz[9];
    let continuum = RHO * G * (10.0 * 9.5 - 9.5 * 9.5 / 2.0) / c.young;
    let err = (top - continuum).abs() / continuum;
    println!(
        "top settlement {top:.6e} m, continuum {continuum:.6e} m, error {err:.2e}; dt {:.3e} s, {} steps, {:.2} s, largest speed {:.2e} m/s",
        run.dt, run.steps, run.wall_seconds, run.max_speed
    );
    assert!(err < 0.03, "settlement {top:e} vs {continuum:e}");
    // At rest: the speed left is a small share of the settlement per fundamental period.
    let period = 4.0 * 10.0 / (c.young / RHO).sqrt();
    assert!(
        run.max_speed * period < 1e-3 * continuum,
        "{}",
        run.max_speed
    );
    assert_ne!(run.outcome, Outcome::Diverged);
}

#[test]
fn finite_joints_add_their_compliance_and_a_long_column_has_the_seeds_modulus() {
    // Eq. (10): 1/E_q = 1/E + 1/(L·Kn), measured between the centroids of cubes 4 and 14 of
    // a column of 20 (the stress at the span's middle over the strain), within 2%; and every
    // cube's settlement adds Σ W_above/(Kn·A) to the rock's, within 3%.
    let young = 1e9;
    for ratio in [1.0, 10.0, 100.0] {
        let c = Column {
            n: 20,
            young,
            kn_ratio: ratio,
            indent: 0.0,
            zeta: 0.03,
            duration: 0.6,
        };
        let run = bpec::column(&c);
        let kn = ratio * young;
        let eq = 1.0 / (1.0 / young + 1.0 / kn);
        let measured = bpec::measured_modulus(&c, &run, 4, 14);
        let err = (measured - eq).abs() / eq;
        println!(
            "L·Kn/E {ratio}: E_q {measured:.5e} Pa, eq. (10) {eq:.5e} Pa, error {err:.2e}; dt {:.3e} s, {} steps, {:.2} s",
            run.dt, run.steps, run.wall_seconds
        );
        assert!(err < 0.02, "L·Kn/E {ratio}: {measured:e} vs {eq:e}");
        for k in [0, 9, 19] {
            let want = settlement(20, k, young, kn);
            let got = -run.uz[k];
            assert!(
                (got - want).abs() < 0.03 * want,
                "L·Kn/E {ratio}, cube {k}: {got:e} vs {want:e}"
            );
        }
    }
}

#[test]
fn a_p_wave_crosses_a_bar_of_forty_cubes_at_the_equivalent_speed() {
    // v = sqrt(E_q/ρ) (seed eq. 13) with E_q from eq. (10), within 2%.
    for ratio in [1.0, 10.0] {
        let bar = Bar::standard(ratio);
        let w = bpec::wave(&bar);
        let eq: f64 = 1.0 / (1.0 / bar.young + 1.0 / (ratio * bar.young));
        let c = (eq / RHO).sqrt();
        let err = (w.speed - c).abs() / c;
        println!(
            "L·Kn/E {ratio}: pulse speed {:.2} m/s, sqrt(E_q/ρ) {c:.2} m/s, error {err:.2e}; peaks at {:.4e} and {:.4e} s, dt {:.3e} s",
            w.speed, w.peak[0], w.peak[1], w.dt
        );
        assert!(err < 0.02, "L·Kn/E {ratio}: {} vs {c}", w.speed);
    }
}

#[test]
fn an_indented_column_keeps_its_settlement_at_a_larger_automatic_step() {
    // Seed section 4.1 and Fig. 7: at L·Kn/E = 100 the automatic step stays stable; with
    // η = 0.1 and K_n = E/(η·L) the settlement is the same within 3% and the step larger.
    let base = Column {
        n: 10,
        young: 1e9,
        kn_ratio: 100.0,
        indent: 0.0,
        zeta: 0.1,
        duration: 0.2,
    };
    let stiff = bpec::column(&base);
    let indented = bpec::column(&Column {
        indent: 0.1,
        ..base
    });
    let continuum = RHO * G * (10.0 * 9.5 - 9.5 * 9.5 / 2.0) / base.young;
    for (name, r) in [("L·Kn/E 100", &stiff), ("η 0.1", &indented)] {
        println!(
            "{name}: top settlement {:.6e} m (continuum {continuum:.6e}), dt {:.3e} s, {} steps, {:.2} s",
            -r.uz[9], r.dt, r.steps, r.wall_seconds
        );
        assert_ne!(r.outcome, Outcome::Diverged, "{name}");
    }
    let (a, b) = (-stiff.uz[9], -indented.uz[9]);
    assert!((a - b).abs() < 0.03 * a, "{a:e} vs {b:e}");
    assert!(indented.dt > stiff.dt, "{} vs {}", indented.dt, stiff.dt);
}

#[test]
fn a_stiff_deformable_block_slides_as_the_rigid_block() {
    // E → ∞: the deformable block's slide after 0.5 s matches the rigid block's within 0.5%.
    let t = 0.5;
    let rigid = bpec::run_value(&bpec::incline(None, t));
    let stiff = bpec::run_value(&bpec::incline(Some(1e13), t));
    let x = |r: &slopedem_solver::result::ResultDoc| {
        let b = r.blocks.iter().find(|b| b.id == "b1").expect("b1");
        assert!(b.sliding, "flagged sliding");
        b.displacement[0]
    };
    let (xr, xd) = (x(&rigid), x(&stiff));
    let th = 30f64.to_radians();
    let exact = 0.5 * G * (th.sin() - 20f64.to_radians().tan() * th.cos()) * t * t;
    println!("rigid {xr:.6} m, deformable {xd:.6} m, ½·a·t² {exact:.6} m");
    assert!((xd - xr).abs() < 0.005 * xr, "{xd} vs {xr}");
}

#[test]
fn a_deformable_block_reports_the_mean_strain_of_its_load() {
    // A cube standing on a rigid base under its own weight, damped to rest: its mean strain is
    // that of its mid-height, ε_zz = −ρ·g·L/(2E) (within 1%), and none across (ν 0). (A free
    // block under equal and opposite face loads, σ/E on each axis, −ν·σ/E across and τ/G in
    // shear, is the solver's unit test `deformable::tests`.)
    let c = Column {
        n: 1,
        young: 1e9,
        kn_ratio: 1e5,
        indent: 0.0,
        zeta: 0.1,
        duration: 0.2,
    };
    let r = bpec::run_value(&c.scene());
    let b = r.blocks.iter().find(|b| b.id == "c0").expect("c0");
    let strain = b.strain.expect("a deformable block reports its strain");
    let want = -RHO * G * 0.5 / c.young;
    assert!((strain[2] - want).abs() < 0.01 * want.abs(), "{strain:?}");
    for k in [0, 1, 3, 4, 5] {
        assert!(strain[k].abs() < 1e-6 * want.abs(), "{strain:?}");
    }
    // A rigid block has none.
    let rigid = bpec::run_value(&bpec::incline(None, 0.01));
    assert!(rigid.blocks.iter().all(|b| b.strain.is_none()));
}

#[test]
fn deformable_input_errors_name_their_field() {
    let scene = |deformable: serde_json::Value, extra: serde_json::Value| {
        let mut s = json!({
            "version": 1, "gravity": [0, 0, -9.81],
            "materials": {"rock": {"density": 2600}},
            "joints": {"default": {"kn": 1e10, "ks": 5e9, "friction_deg": 30}},
            "blocks": [
                {"id": "base", "material": "rock", "fixed": true,
                 "box": {"center": [0, 0, -0.5], "size": [4, 4, 1]}},
                {"id": "b", "material": "rock", "box": {"center": [0, 0, 0.5], "size": [1, 1, 1]},
                 "deformable": deformable}
            ],
            "control": {"duration": 0.01}
        });
        for (k, v) in extra.as_object().expect("object") {
            s[k] = v.clone();
        }
        s.to_string()
    };
    let good = json!({"young": 1e9, "poisson": 0.25});
    let cases = [
        (
            scene(json!({"young": -1.0, "poisson": 0.2}), json!({})),
            "blocks[1].deformable.young",
        ),
        (
            scene(json!({"young": 1e9, "poisson": 0.5}), json!({})),
            "blocks[1].deformable.poisson",
        ),
        (
            scene(
                json!({"young": 1e9, "poisson": 0.2, "indent": 0.3}),
                json!({}),
            ),
            "blocks[1].deformable.indent",
        ),
        (
            scene(json!({"young": 1e9}), json!({})),
            "blocks[1].deformable",
        ),
        (
            scene(
                good.clone(),
                json!({"control": {"duration": 0.01, "initial": "equilibrium"}}),
            ),
            "control.initial",
        ),
        (
            scene(
                good.clone(),
                json!({"loads": {"forces": [{"block": "b", "force": [1, 0, 0]}]}}),
            ),
            "loads.forces[0].block",
        ),
    ];
    for (text, path) in cases {
        let e = slopedem_solver::scene::parse_scene(&text).expect_err(path);
        assert_eq!(e.path, path, "{e}");
    }
    // Only a free box can be deformable.
    let mut s: serde_json::Value = serde_json::from_str(&scene(good, json!({}))).expect("json");
    s["blocks"][0]["deformable"] = json!({"young": 1e9, "poisson": 0.2});
    let e = slopedem_solver::scene::parse_scene(&s.to_string()).expect_err("fixed");
    assert_eq!(e.path, "blocks[0].deformable", "{e}");
}

#[test]
fn a_spinning_deformable_block_turns_as_the_rigid_block_and_stores_no_strain() {
    // No gravity, no contacts: a 2 × 1 × 0.5 box spinning at ω about its z axis turns by ω·t;
    // its co-rotated springs see only the centrifugal stretch, ρ·ω²·L²/E ~ 1e-5, not the
    // turn's θ²/2 ~ 0.5 a fixed-frame spring would.
    let w = 2.0;
    let t = 0.5;
    let v = json!({
        "version": 1, "gravity": [0, 0, 0],
        "materials": {"rock": {"density": RHO}},
        "joints": {"default": {"kn": 1e10, "ks": 5e9, "friction_deg": 30}},
        "blocks": [{"id": "b", "material": "rock",
            "box": {"center": [1, 2, 3], "size": [2, 1, 0.5]},
            "angular_velocity": [0, 0, w],
            "deformable": {"young": 1e9, "poisson": 0.25}}],
        "control": {"duration": t, "dt_factor": 0.1, "record_every": 100}
    });
    let r = crate::physics::run_value(&v, Some(1));
    let b = r.blocks.iter().find(|b| b.id == "b").expect("b");
    let turn = w * r.time;
    assert!(
        (b.rotation[2] - turn).abs() < 1e-4 * turn,
        "{:?} vs {turn}",
        b.rotation
    );
    assert!(
        b.rotation[0].abs() + b.rotation[1].abs() < 1e-9,
        "{:?}",
        b.rotation
    );
    assert!(
        (b.angular_velocity[2] - w).abs() < 1e-4 * w,
        "{:?}",
        b.angular_velocity
    );
    assert!(norm(b.displacement) < 1e-6, "{:?}", b.displacement);
    let strain = b.strain.expect("strain");
    assert!(strain.iter().all(|e| e.abs() < 1e-4), "{strain:?}");
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

#[test]
fn deformable_results_do_not_depend_on_the_thread_count() {
    // 8 × 8 cubes on a base: 1,600 points and 1,216 LP contacts, more than one parallel chunk
    // of either pass.
    let mut blocks = vec![json!({"id": "base", "material": "rock", "fixed": true,
        "box": {"center": [4, 4, -0.5], "size": [8, 8, 1]}})];
    for i in 0..8 {
        for j in 0..8 {
            blocks.push(json!({"id": format!("b{i}_{j}"), "material": "rock",
                "box": {"center": [i as f64 + 0.5, j as f64 + 0.5, 0.5], "size": [1, 1, 1],
                        "rotation": {"axis": [0, 0, 1], "angle_deg": 0}},
                "velocity": [0.01 * i as f64, -0.02 * j as f64, 0.0],
                "deformable": {"young": 1e9, "poisson": 0.2, "indent": 0.05 * (i % 2) as f64}}));
        }
    }
    let v = json!({
        "version": 1, "gravity": [0.0, 0.0, -G],
        "materials": {"rock": {"density": RHO}},
        "joints": {"default": {"kn": 1e11, "ks": 5e10, "friction_deg": 30}},
        "blocks": blocks,
        "control": {"duration": 1.0, "max_steps": 300, "dt_factor": 0.1, "record_every": 50,
                    "damping": {"mass": 0.05, "contact": 0.02}}
    });
    let one = crate::physics::run_value(&v, Some(1));
    let two = crate::physics::run_value(&v, Some(2));
    assert_eq!(one.blocks, two.blocks);
    assert_eq!(one.energy, two.energy);
    assert!(one
        .blocks
        .iter()
        .filter(|b| !b.fixed)
        .all(|b| b.strain.is_some()));
}

/// A block of edges `size` on a 30° incline of friction φ 40°, deformable, `analysis`.
fn block_on_30_degrees(size: [f64; 3], analysis: &str) -> serde_json::Value {
    let mut v = bpec::incline(Some(1e10), 2.0);
    v["blocks"][1]["box"]["size"] = json!(size);
    v["blocks"][1]["box"]["center"] = json!([0.0, 0.0, 0.5 * size[2]]);
    v["joints"]["default"]["friction_deg"] = json!(40.0);
    v["control"]["analysis"] = json!(analysis);
    v["control"]["damping"] = json!({"mass": 0.1, "contact": 0.0});
    v
}

#[test]
fn a_deformable_blocks_factor_of_safety_is_the_rigid_blocks() {
    // F = tan φ / tan θ for a block sliding on a plane, within the search's tolerance.
    let r = crate::physics::run_value(&block_on_30_degrees([2.0, 2.0, 1.0], "fos"), None);
    let fos = r.fos.expect("a factor-of-safety result");
    let exact = 40f64.to_radians().tan() / 30f64.to_radians().tan();
    println!(
        "F {} (bracket {:?}), tan φ/tan θ {exact}",
        fos.factor, fos.bracket
    );
    assert!(
        fos.bracket[0] <= exact + 0.01 && exact <= fos.bracket[1] + 0.01,
        "{:?}",
        fos.bracket
    );
    assert_eq!(fos.mechanism, vec!["b1".to_string()]);
}

#[test]
fn a_deformable_cube_whose_weight_misses_its_lumped_points_is_warned() {
    // On 30° the weight of a cube meets its base h/2·tan 30° = 0.29·L from the centre: inside
    // the face, outside the BPEC LPs at ±L/4, so the LP model topples where the block stands.
    let warned = |size: [f64; 3]| {
        let mut v = block_on_30_degrees(size, "dynamic");
        v["control"]["duration"] = json!(0.01);
        let r = crate::physics::run_value(&v, None);
        r.diagnostics
            .warnings
            .iter()
            .any(|w| w.contains("\"b1\"") && w.contains("BPEC"))
    };
    assert!(warned([1.0, 1.0, 1.0]));
    assert!(!warned([2.0, 2.0, 1.0]));
}
