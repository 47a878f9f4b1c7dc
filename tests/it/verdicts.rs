//! Verdicts that hold at any joint stiffness (issue 12): each test names the numbered item it
//! covers and compares with a formula computed here.

use super::physics::{incline, run_value};
use serde_json::json;
use slopedem_solver::dynamics::v3::{cross, dot};
use slopedem_solver::result::{BlockResult, Outcome, ResultDoc};

const G: f64 = 9.81;
const RHO: f64 = 2600.0;

fn block<'a>(r: &'a ResultDoc, id: &str) -> &'a BlockResult {
    r.blocks.iter().find(|b| b.id == id).expect("block")
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// A b×b×h slab bonded under a fixed roof, gravity `tilt` off the face normal, so the joint
/// carries a tension W·cos(tilt) and a shear W·sin(tilt). Cohesion and tensile strength are
/// given as multiples of D = W·cos(tilt)/A (the tension per area).
fn hanging_slab(tilt_deg: f64, c_over_d: f64, t_over_d: f64, phi_deg: f64) -> serde_json::Value {
    let (b, h) = (2.0, 0.1);
    let t = tilt_deg.to_radians();
    let w = RHO * G * b * b * h;
    let d = w * t.cos() / (b * b);
    json!({
        "version": 1,
        "label": "hanging slab",
        "gravity": [G * t.sin(), 0.0, -G * t.cos()],
        "materials": {"rock": {"density": RHO}},
        "joints": {"default": {"kn": 1e10, "ks": 5e9, "friction_deg": phi_deg,
                               "cohesion": c_over_d * d, "tensile_strength": t_over_d * d}},
        "blocks": [
            {"id": "roof", "material": "rock", "fixed": true,
             "box": {"center": [0, 0, 0.5], "size": [10, 10, 1]}},
            {"id": "slab", "material": "rock",
             "box": {"center": [0, 0, -h / 2.0], "size": [b, b, h]}}
        ],
        "control": {"duration": 0.3, "record_every": 50}
    })
}

/// Item 5: the Coulomb strength uses the spring's normal force, tension negative down to
/// −t·A: c·A + tan φ·Fn. With tan φ = 2 and a tension equal to the shear demand D·A,
/// the factor of safety is (c − 2·D)/D: 0.5 at c = 2.5·D, so it falls; the old rule
/// c·A + tan φ·max(Fn, 0) gave 2.5 and held it. At c = 12·D it hangs: the start at rest
/// overshoots the loads (the LP tension peaks near 3.2·D, hence t = 10·D), and
/// (12 − 2·3.2)·D still exceeds the shear's peak 2·D.
#[test]
fn tension_reduces_the_coulomb_strength() {
    let phi = 2f64.atan().to_degrees();
    for (c_over_d, holds) in [(2.5, false), (12.0, true)] {
        let fs = (c_over_d - 2.0) / 1.0;
        let r = run_value(&hanging_slab(45.0, c_over_d, 10.0, phi), Some(1));
        let d = norm(block(&r, "slab").displacement);
        println!(
            "c/D {c_over_d}: FS {fs}, displacement {d:.3e} m, outcome {:?}",
            r.outcome
        );
        assert!(fs < 1.0 || holds, "test set-up: FS {fs}");
        if holds {
            assert!(d < 1e-4, "FS {fs} must hold: moved {d} m");
        } else {
            // Falls away: at least a quarter of free fall over the run.
            assert!(
                d > 0.25 * 0.5 * G * r.time * r.time,
                "FS {fs} must fail: moved {d} m"
            );
        }
    }
}

/// Items 4 and 12: faces coplanar within `contacts.tolerance` touch; their springs start
/// unloaded whatever the gap inside the tolerance. A block 0.5 µm above its base (tolerance
/// 1e-6 m), bonded with cohesion enough to hold it on an incline it would slide down
/// without cohesion, keeps its bond: it neither diverges (tension 1 MPa pulled across the gap
/// before) nor slides (cohesion only, the gap opened the LPs at step 0 before).
#[test]
fn a_gap_inside_the_tolerance_starts_touching_and_bonded() {
    for tension in [1e6, 0.0] {
        let mut v = incline(30.0, 20.0, 1.0, 1.0, 1e10, 5e9);
        v["joints"]["default"]["cohesion"] = json!(1e5);
        v["joints"]["default"]["tensile_strength"] = json!(tension);
        v["blocks"][1]["box"]["center"] = json!([0.0, 0.0, 0.5 + 0.5e-6]);
        let r = run_value(&v, Some(1));
        let b = block(&r, "b1");
        // Cohesive capacity 1e5 N against a drive of W·(sin30 − tan20·cos30) ≈ 4.7e3 N.
        println!(
            "t {tension:e}: outcome {:?}, displacement {:?}",
            r.outcome, b.displacement
        );
        assert_ne!(r.outcome, Outcome::Diverged, "t {tension}");
        assert!(
            norm(b.displacement) < 1e-4,
            "t {tension}: moved {:?}",
            b.displacement
        );
        assert!(!b.sliding, "t {tension}: flagged sliding");
    }
}

/// Item 11: a bond opens at a real separation, however small, beyond the round-off of the
/// geometry. A 1 m cube on a 30° incline, bonded by cohesion, is thrown off its base by
/// 2.5e-10 m (initial normal velocity sqrt(2·g·cos30·h)) and lands again: its LPs opened, so
/// the cohesion is gone and it slides by ½·g·(sin30 − tan20·cos30)·t². The old rule kept
/// the bond until the gap passed 1e-9·sqrt(face area). The joint is stiff (kn 1e14) so that
/// the time step (1e-6 s) resolves the 1.5e-5 s flight, and contact-damped (ζc 0.1) so that
/// the landing does not set it hopping (in flight no LP is loaded, so it is not flagged).
#[test]
fn a_bond_opens_at_a_real_separation_and_the_block_then_slides() {
    let th = 30f64.to_radians();
    let lift = 2.5e-10;
    let v0 = (2.0 * G * th.cos() * lift).sqrt();
    let mut v = incline(30.0, 20.0, 1.0, 1.0, 1e14, 5e13);
    v["joints"]["default"]["cohesion"] = json!(1e5);
    v["control"]["duration"] = json!(0.3);
    v["control"]["damping"] = json!({"contact": 0.1});
    v["blocks"][1]["velocity"] = json!([0.0, 0.0, v0]);
    let r = run_value(&v, Some(1));
    let b = block(&r, "b1");
    let exact = 0.5 * G * (th.sin() - 20f64.to_radians().tan() * th.cos()) * r.time * r.time;
    let err = (b.displacement[0] - exact).abs() / exact;
    println!(
        "slid {:.5} m, exact {exact:.5} m, error {err:.2e}",
        b.displacement[0]
    );
    assert!(
        err < 0.01,
        "slides frictionally after the bond opened: error {err}"
    );
    assert!(b.sliding);
}

/// Item 3: the sliding flag holds at any stiffness. The "loaded LP" test compared the
/// overlap with 1e-9·sqrt(area); at kn 1e14 the static overlap is W/(kn·A) ≈ 2.6e-10 m, so a
/// sliding block was never flagged. Also at soft kn 1e7 (overlap 2.6e-3 m) and between.
/// (At kn 1e6 the sudden start at rest rocks the cube by 0.2 rad within the run; that case
/// waits for the equilibrium start of issue 13.)
#[test]
fn a_sliding_block_is_flagged_at_every_stiffness() {
    for kn in [1e7, 1e10, 1e14, 1e15] {
        let mut v = incline(30.0, 20.0, 1.0, 1.0, kn, kn / 2.0);
        // A few hundred thousand steps at most: the run only has to start sliding.
        v["control"]["duration"] = json!(if kn > 1e12 { 0.02 } else { 0.3 });
        let r = run_value(&v, Some(1));
        let b = block(&r, "b1");
        let exact = 0.5
            * G
            * (30f64.to_radians().sin() - 20f64.to_radians().tan() * 30f64.to_radians().cos())
            * r.time
            * r.time;
        println!(
            "kn {kn:e}: flagged {}, displacement {:.3e} vs {exact:.3e}",
            b.sliding, b.displacement[0]
        );
        assert!(b.sliding, "kn {kn:e}: sliding block not flagged");
        assert!(b.first_sliding_step.is_some());
    }
}

/// Item 3, the other side: a block that sticks is not flagged at the end, at any stiffness
/// (mass-damped, as the sudden start at rest rocks it; issue 13 removes that transient).
#[test]
fn a_sticking_block_is_not_flagged_at_any_stiffness() {
    for kn in [1e7, 1e10, 1e14] {
        let mut v = incline(20.0, 35.0, 1.0, 1.0, kn, kn / 2.0);
        v["control"]["duration"] = json!(if kn > 1e12 { 0.02 } else { 0.3 });
        v["control"]["damping"] = json!({"mass": 0.1});
        let r = run_value(&v, Some(1));
        let b = block(&r, "b1");
        println!(
            "kn {kn:e}: flagged {}, displacement {:.3e}",
            b.sliding,
            norm(b.displacement)
        );
        assert!(!b.sliding, "kn {kn:e}: sticking block flagged");
    }
}

/// The gap δ of LP `l` of contact `c` as the kernel forms it at the current state, m.
fn gap(m: &slopedem_solver::dynamics::Model, c: usize, l: usize) -> f64 {
    let (a, b) = (m.contacts.a[c] as usize, m.contacts.b[c] as usize);
    let n = m.normal(c);
    let (ra, rb) = m.arms(c, l);
    (0..3)
        .map(|k| n[k] * ((m.blocks.pos[a][k] - m.blocks.pos[b][k]) + ra[k] - rb[k]))
        .sum()
}

/// Item 12: faces that touch start closed. Their gap at set-up is exactly zero, not a
/// rounding error of either sign (−1e-17 m opened the LP and skipped its dashpot for the
/// first half step), also for coordinates that do not round exactly, with refined LPs, and
/// for a gap or an overlap inside `contacts.tolerance`.
#[test]
fn touching_faces_start_with_exactly_zero_gap() {
    for offset in [0.0, 0.5e-6, -0.5e-6] {
        let mut v = incline(30.0, 20.0, 0.7, 0.3, 1e10, 5e9);
        v["blocks"][1]["box"]["center"] = json!([0.1 + 0.2, 1.0 / 3.0, 0.15 + offset]);
        v["contacts"] = json!({"lp_refine": 2});
        let mut scene = slopedem_solver::scene::parse_scene(&v.to_string()).unwrap();
        let assembly = slopedem_solver::assembly::assemble(&mut scene).unwrap();
        let built = slopedem_solver::dynamics::build_model(&scene, assembly, None).unwrap();
        let m = &built.model;
        assert_eq!(m.n_contacts(), 1);
        let (l0, l1) = (
            m.contacts.lp_start[0] as usize,
            m.contacts.lp_start[1] as usize,
        );
        let mut real = 0;
        for l in (l0..l1).filter(|&l| m.lps.is_real(l)) {
            assert_eq!(gap(m, 0, l), 0.0, "offset {offset:e}: LP {l}");
            real += 1;
        }
        assert_eq!(real, 4 * 16, "offset {offset:e}");
    }
}

/// A small column standing on a free slab on a fixed base, tilted so that it rocks and the
/// slab slides: contacts between two free blocks whose normals turn.
fn column_on_a_free_slab() -> serde_json::Value {
    let t = 25f64.to_radians();
    json!({
        "version": 1,
        "label": "column on a free slab",
        "gravity": [G * t.sin(), 0.0, -G * t.cos()],
        "materials": {"rock": {"density": RHO}},
        "joints": {"default": {"kn": 1e9, "ks": 5e8, "friction_deg": 30.0}},
        "blocks": [
            {"id": "base", "material": "rock", "fixed": true,
             "box": {"center": [0, 0, -0.5], "size": [20, 4, 1]}},
            {"id": "slab", "material": "rock",
             "box": {"center": [0, 0, 0.1], "size": [2, 2, 0.2]}},
            {"id": "column", "material": "rock",
             "box": {"center": [0.2, 0.1, 0.2 + 0.3], "size": [0.4, 0.5, 0.6]}}
        ],
        "control": {"duration": 0.4, "record_every": 20}
    })
}

/// Item 10: the order of the block list does not change the result. Contacts between two
/// free blocks took their normal from the lower-index block, so listing the same blocks in
/// another order changed the answer (here by 4.7e-4 of the largest displacement); with the
/// bisector normal every permutation agrees to 1e-9 relative (measured 1.4e-12: the
/// remainder is the summation order of the contact forces).
#[test]
fn the_block_order_does_not_change_the_result() {
    let v = column_on_a_free_slab();
    let reference = run_value(&v, Some(1));
    let scale = reference
        .blocks
        .iter()
        .map(|b| norm(b.displacement).max(norm(b.rotation)))
        .fold(0.0, f64::max);
    assert!(scale > 1e-3, "the scene moves: {scale}");
    for order in [[2, 1, 0], [1, 2, 0], [0, 2, 1]] {
        let mut w = v.clone();
        let blocks = v["blocks"].as_array().unwrap();
        w["blocks"] = json!(order.iter().map(|&i| blocks[i].clone()).collect::<Vec<_>>());
        let r = run_value(&w, Some(1));
        let mut worst = 0f64;
        for b in &reference.blocks {
            let o = block(&r, &b.id);
            for k in 0..3 {
                worst = worst.max((o.displacement[k] - b.displacement[k]).abs() / scale);
                worst = worst.max((o.rotation[k] - b.rotation[k]).abs() / scale);
            }
            assert_eq!(o.sliding, b.sliding, "{}: flag", b.id);
        }
        println!("order {order:?}: largest difference {worst:.2e} of {scale:.3e}");
        assert!(worst < 1e-9, "order {order:?}: {worst:e}");
    }
}

/// Item 6: a block slides (φ 10°) on a free slab that is held by its base (φ 60°), on a 30°
/// incline. The slipping face flags the slider, not the slab it slides on (the slab moves
/// far less than half the slip speed), so the slab is neither flagged nor dropped from E'k.
#[test]
fn a_slipping_contact_flags_the_slider_not_the_block_under_it() {
    let t = 30f64.to_radians();
    let v = json!({
        "version": 1,
        "label": "slider on a held slab",
        "gravity": [G * t.sin(), 0.0, -G * t.cos()],
        "materials": {"rock": {"density": RHO}},
        "joints": {
            "rough": {"kn": 1e10, "ks": 5e9, "friction_deg": 60.0},
            "smooth": {"kn": 1e10, "ks": 5e9, "friction_deg": 10.0}
        },
        "blocks": [
            {"id": "base", "material": "rock", "fixed": true,
             "box": {"center": [0, 0, -0.5], "size": [40, 6, 1]}},
            {"id": "slab", "material": "rock",
             "box": {"center": [0, 0, 0.25], "size": [6, 3, 0.5]}},
            {"id": "slider", "material": "rock",
             "box": {"center": [-1.5, 0, 1.0], "size": [1, 1, 1]}}
        ],
        "contacts": {"joint": "rough", "pairs": [{"a": "slab", "b": "slider", "joint": "smooth"}]},
        "control": {"duration": 0.4, "record_every": 20, "initial": "equilibrium"}
    });
    let r = run_value(&v, None);
    let (slab, slider) = (block(&r, "slab"), block(&r, "slider"));
    println!(
        "slider moved {:.3e} m, flagged {}; slab moved {:.3e} m, flagged {} (first {:?})",
        norm(slider.displacement),
        slider.sliding,
        norm(slab.displacement),
        slab.sliding,
        slab.first_sliding_step
    );
    // The slider runs ½·g·(sin θ − tan φ cos θ)·t² down the slab.
    let a = G * (t.sin() - 10f64.to_radians().tan() * t.cos());
    assert!(slider.displacement[0] > 0.4 * a * r.time * r.time);
    assert!(slider.sliding && slider.first_sliding_step.is_some());
    assert!(norm(slab.displacement) < 1e-3 * norm(slider.displacement));
    assert!(
        !slab.sliding && slab.first_sliding_step.is_none(),
        "the slab under the slider is not sliding"
    );
}

/// Item 8: the factor of safety is bit-identical for one and two threads (a fixed trial
/// schedule, threads used inside it).
#[test]
fn the_factor_of_safety_does_not_depend_on_the_thread_count() {
    let (v, _) = super::fos::cohesive_slab_fos_scene();
    let one = run_value(&v, Some(1));
    let two = run_value(&v, Some(2));
    let (f1, f2) = (one.fos.as_ref().unwrap(), two.fos.as_ref().unwrap());
    println!(
        "factor {} / {}, {} trials",
        f1.factor,
        f2.factor,
        f1.trials.len()
    );
    assert_eq!(f1.factor.to_bits(), f2.factor.to_bits());
    assert_eq!(f1.bracket, f2.bracket);
    let factors = |f: &slopedem_solver::result::FosReport| -> Vec<u64> {
        f.trials.iter().map(|t| t.factor.to_bits()).collect()
    };
    assert_eq!(factors(f1), factors(f2), "the same trial list");
    assert_eq!(one.blocks, two.blocks);
}

/// Item 9: `relative_change` (seed eq. 25) stops a block in free flight at constant speed,
/// whose Ek does not change, but that motion is not rest: the outcome is not `stable`.
#[test]
fn relative_change_does_not_call_steady_motion_stable() {
    let v = json!({
        "version": 1,
        "label": "free flight",
        "gravity": [0.0, 0.0, 0.0],
        "materials": {"rock": {"density": RHO}},
        "joints": {"default": {"kn": 1e10, "ks": 5e9, "friction_deg": 30.0}},
        "blocks": [
            {"id": "base", "material": "rock", "fixed": true,
             "box": {"center": [0, 0, -0.5], "size": [4, 4, 1]}},
            {"id": "flyer", "material": "rock", "velocity": [1.0, 0.0, 0.0],
             "box": {"center": [0, 0, 5.0], "size": [1, 1, 1]}}
        ],
        "control": {"duration": 1.0, "dt": 1e-3, "record_every": 10,
                    "stop": {"mode": "relative_change", "epsilon": 1e-4, "min_steps": 50}}
    });
    let r = run_value(&v, None);
    println!("{:?}: {}", r.outcome, r.stop_reason);
    assert_ne!(r.outcome, Outcome::Stable);
    assert!(r.stop_reason.contains("steady motion"), "{}", r.stop_reason);
    // A block that really comes to rest is still `stable` under the same rule.
    let mut rest = v.clone();
    rest["blocks"][1]["velocity"] = json!([0.0, 0.0, 0.0]);
    let r = run_value(&rest, None);
    assert_eq!(r.outcome, Outcome::Stable, "{}", r.stop_reason);
}

/// Item 7: `nonsliding_energy` stops as `sliding` only when the flags hold over
/// [`CONFIRM_RECORDS`] consecutive records, so a stuck block flagged at a single record
/// (its LPs slipping for a moment while gravity comes on, started at rest) is not reported
/// sliding; a real slider still is.
#[test]
fn nonsliding_energy_needs_the_flags_to_hold_over_several_records() {
    use slopedem_solver::analysis::stop::CONFIRM_RECORDS;
    const { assert!(CONFIRM_RECORDS >= 2) };
    // The undamped stuck cube on 30°, φ 35° started at rest rocks on its four LPs, and
    // its LPs slip for moments (the ringing of issue 13).
    let mut stuck = incline(30.0, 35.0, 1.0, 1.0, 1e10, 5e9);
    stuck["control"]["stop"] =
        json!({"mode": "nonsliding_energy", "tolerance": 1e-3, "min_steps": 20});
    stuck["control"]["record_every"] = json!(1);
    stuck["control"]["damping"] = json!({"mass": 0.3});
    let r = run_value(&stuck, None);
    // Records at which it was flagged, and the longest run of consecutive flagged records.
    let (mut run, mut longest) = (0u32, 0u32);
    for e in &r.energy {
        run = if e.sliding_blocks > 0 { run + 1 } else { 0 };
        longest = longest.max(run);
    }
    println!(
        "{:?}: {} (longest flagged run {longest} records)",
        r.outcome, r.stop_reason
    );
    if r.outcome == Outcome::Sliding {
        assert!(
            longest >= CONFIRM_RECORDS,
            "stopped on a flag that did not hold"
        );
    }
    // The stop record and the two before it all had the block flagged when sliding.
    let slide = incline(30.0, 20.0, 1.0, 1.0, 1e10, 5e9);
    let mut s = slide.clone();
    s["control"]["stop"] = json!({"mode": "nonsliding_energy", "tolerance": 1e-3, "min_steps": 20});
    s["control"]["record_every"] = json!(1);
    let r = run_value(&s, None);
    assert_eq!(r.outcome, Outcome::Sliding, "{}", r.stop_reason);
    let n = r.energy.len();
    let last = &r.energy[n - CONFIRM_RECORDS as usize..];
    assert!(last.iter().all(|e| e.sliding_blocks == 1), "{last:?}");
}

/// Where a cell cannot be right, the result says so: joints so soft that a block settles
/// more than 1% of its size under its own weight (m·g/Σ kn·A) are outside the
/// small-displacement contact model (faces fixed at set-up), whatever the block size.
#[test]
fn joints_too_soft_for_the_contact_model_are_warned_at_every_size() {
    for size in [0.1, 1.0, 100.0] {
        for (kn, warned) in [(1e6, true), (1e10, false)] {
            // m·g/(kn·A) / L = ρ·g/kn: 2.6% at kn 1e6, 2.6e-6 at kn 1e10, for any L.
            let ratio = RHO * G / kn;
            assert_eq!(ratio > 0.01, warned);
            let mut v = incline(0.0, 30.0, size, size, kn, kn / 2.0);
            v["blocks"][0]["box"]["size"] = json!([40.0 * size, 4.0 * size, 1.0]);
            v["control"]["duration"] = json!(0.01 * size.sqrt());
            let r = run_value(&v, None);
            let w = r
                .diagnostics
                .warnings
                .iter()
                .find(|w| w.contains("joints too soft"));
            assert_eq!(
                w.is_some(),
                warned,
                "kn {kn:e}, L {size}: {:?}",
                r.diagnostics.warnings
            );
            if let Some(w) = w {
                assert!(w.contains(&format!("{:.1}%", 100.0 * ratio)), "{w}");
            }
        }
    }
}

/// An L×L×2L column on a wide fixed base, gravity `theta` (rad) off the vertical, lp_refine 3,
/// from the equilibrium start.
fn column(kn: f64, theta: f64, l: f64) -> serde_json::Value {
    json!({
        "version": 1, "label": "column near its toppling angle",
        "gravity": [G * theta.sin(), 0.0, -G * theta.cos()],
        "materials": {"rock": {"density": RHO}},
        "joints": {"default": {"kn": kn, "ks": kn / 2.0, "friction_deg": 80.0}},
        "blocks": [
            {"id": "base", "material": "rock", "fixed": true,
             "box": {"center": [0.0, 0.0, -l / 2.0], "size": [40.0 * l, 40.0 * l, l]}},
            {"id": "b1", "material": "rock",
             "box": {"center": [0.0, 0.0, l], "size": [l, l, 2.0 * l]}}
        ],
        "contacts": {"lp_refine": 3},
        "control": {"duration": 2.0 * l.sqrt(), "record_every": 200, "initial": "equilibrium",
                    "damping": {"contact": 0.1}}
    })
}

/// Where the rigid-block toppling verdict cannot be right, the result says so. A column
/// b = L wide with its centroid h = L above its base, at 0.9 of the LP model's toppling angle
/// (toe d = (1 − 1/24)·L/2, tan θc = d/h), has its weight line at e = h·tan θ, beyond the
/// kern L/6: on tensionless springs kn only a strip c = 3·(d − e) bears, and the block tilts
/// by ϑ = 2·N/(kn·L·c²) (N the normal weight, doubled for a load applied at once). Tilting
/// moves the weight line by h·ϑ towards the toe, and the springs hold the block only while
/// ϑ·h/(d − e) < 4/27 (x·(1 − x)² = k has a root only for k ≤ 4/27). At kn 1e8 (k ≈ 1.3) the
/// elastic column topples where the rigid one stands, and the result warns; at kn 1e10
/// (k ≈ 0.013) it stands, and nothing is said.
#[test]
fn a_soft_column_near_its_toppling_angle_is_warned_and_a_stiff_one_is_not() {
    let l: f64 = 1.0;
    let (d, h) = ((1.0 - 1.0 / 24.0) * l / 2.0, l);
    let theta = 0.9 * (d / h).atan();
    let e = h * theta.tan();
    assert!(e > l / 6.0 && e < d, "test set-up: e {e}");
    for (kn, warned) in [(1e8, true), (1e10, false)] {
        let n = 2.0 * RHO * G * l * l * 2.0 * l * theta.cos();
        let c = 3.0 * (d - e);
        let tilt = 2.0 * n / (kn * l * c * c);
        let k = tilt * h / (d - e);
        println!("kn {kn:e}: rocking tilt {tilt:.3e} rad, k = {k:.4} (limit 4/27)");
        assert_eq!(k > 4.0 / 27.0, warned, "test set-up: k {k}");
        let r = run_value(&column(kn, theta, l), Some(1));
        let w: Vec<&String> = r
            .diagnostics
            .warnings
            .iter()
            .filter(|w| w.contains("rocks on its contact face"))
            .collect();
        let turn = norm(block(&r, "b1").rotation);
        println!("  turned {turn:.3e} rad; {w:?}");
        assert_eq!(w.len(), usize::from(warned), "{:?}", r.diagnostics.warnings);
        if warned {
            assert!(w[0].contains("cannot be trusted"), "{}", w[0]);
            // The warning is real: the elastic column topples.
            assert!(turn > 0.5, "turned {turn}");
        } else {
            assert!(turn < 0.02, "turned {turn}");
        }
    }
}

/// The upward unit normal of a plane (the solver's convention, `slope::dip_normal`).
fn up(dip: f64, dd: f64) -> [f64; 3] {
    let n = slopedem_solver::slope::dip_normal(dip, dd);
    [n.x, n.y, n.z]
}

fn along(p: [f64; 3], s: f64, d: [f64; 3]) -> [f64; 3] {
    [p[0] + s * d[0], p[1] + s * d[1], p[2] + s * d[2]]
}

/// Faces of a convex polyhedron turned counter-clockwise seen from outside.
fn outward(v: &[[f64; 3]], faces: Vec<Vec<usize>>) -> serde_json::Value {
    let k = v.len() as f64;
    let mid = [0, 1, 2].map(|i| v.iter().map(|p| p[i]).sum::<f64>() / k);
    let faces: Vec<Vec<usize>> = faces
        .into_iter()
        .map(|mut f| {
            let (a, b, c) = (v[f[0]], v[f[1]], v[f[2]]);
            let n = cross(
                [b[0] - a[0], b[1] - a[1], b[2] - a[2]],
                [c[0] - a[0], c[1] - a[1], c[2] - a[2]],
            );
            if dot(n, [a[0] - mid[0], a[1] - mid[1], a[2] - mid[2]]) < 0.0 {
                f.reverse();
            }
            f
        })
        .collect();
    json!({"vertices": v, "faces": faces})
}

/// A tetrahedral wedge of edge `l` on the line of intersection of planes 40/130 and 60/220
/// (φ 40°, no cohesion), between two fixed prisms, searched for its factor of safety with
/// failure_displacement 0.01·l; and Hoek & Bray's factor (A + B)·tan φ,
/// A = (cos ψa − cos ψb·cos θ)/(sin ψi·sin² θ), B = (cos ψb − cos ψa·cos θ)/(sin ψi·sin² θ).
fn tetrahedral_wedge(kn: f64, l: f64) -> (serde_json::Value, f64) {
    let (na, nb) = (up(40.0, 130.0), up(60.0, 220.0));
    let mut dl = cross(na, nb);
    let n = dot(dl, dl).sqrt();
    dl = dl.map(|x| x / n);
    if dl[2] > 0.0 {
        dl = dl.map(|x| -x);
    }
    let flip = |u: [f64; 3], other: [f64; 3]| {
        if dot(u, other) < 0.0 {
            u.map(|x| -x)
        } else {
            u
        }
    };
    let (ua, ub) = (flip(cross(na, dl), nb), flip(cross(nb, dl), na));
    let o = [0.0; 3];
    let u = along(o, -l, dl);
    let wedge = outward(
        &[o, u, along(u, 0.5 * l, ua), along(u, 0.5 * l, ub)],
        vec![vec![0, 1, 2], vec![0, 1, 3], vec![0, 2, 3], vec![1, 2, 3]],
    );
    let (lo, hi) = (along(o, 0.5 * l, dl), along(u, -0.5 * l, dl));
    let prism = |s: [f64; 3], down: [f64; 3]| {
        let q = [lo, hi, along(hi, 1.5 * l, s), along(lo, 1.5 * l, s)];
        let mut v = q.to_vec();
        v.extend(q.iter().map(|p| along(*p, -l, down)));
        outward(
            &v,
            vec![
                vec![0, 1, 2, 3],
                vec![4, 5, 6, 7],
                vec![0, 1, 5, 4],
                vec![1, 2, 6, 5],
                vec![2, 3, 7, 6],
                vec![3, 0, 4, 7],
            ],
        )
    };
    let v = json!({
        "version": 1, "label": "tetrahedral wedge",
        "gravity": [0.0, 0.0, -G],
        "materials": {"rock": {"density": RHO}},
        "joints": {"default": {"kn": kn, "ks": kn / 2.0, "friction_deg": 40.0}},
        "blocks": [
            {"id": "a", "material": "rock", "fixed": true, "polyhedron": prism(ua, ub)},
            {"id": "b", "material": "rock", "fixed": true, "polyhedron": prism(ub, ua)},
            {"id": "wedge", "material": "rock", "polyhedron": wedge}
        ],
        "control": {"duration": 2.0 * l.sqrt(), "record_every": 20, "analysis": "fos",
                    "damping": {"contact": 0.3},
                    "fos": {"tolerance": 0.005, "min": 0.5, "max": 3.0,
                            "failure_displacement": 0.01 * l}}
    });
    let plunge = dl[2].abs().asin();
    let ct = dot(na, nb);
    let (ca, cb) = (40f64.to_radians().cos(), 60f64.to_radians().cos());
    let s = plunge.sin() * (1.0 - ct * ct);
    let hb = ((ca - cb * ct) + (cb - ca * ct)) / s * 40f64.to_radians().tan();
    (v, hb)
}

/// The wedge's factor is Hoek–Bray's within 1% from kn 1e7 to 1e13; at kn 1e6 the joints
/// are too soft for failure_displacement 0.01·L (the equilibrium settles 0.57% of L, and the
/// stable trial just below the factor moves over half the threshold, so trials fail by
/// elastic–plastic displacement and the factor comes out 4% low), and the result says so.
#[test]
fn the_wedge_factor_is_hoek_bray_and_a_wedge_on_too_soft_joints_is_warned() {
    for (kn, warned) in [(1e6, true), (1e7, false), (1e10, false), (1e13, false)] {
        let (v, hb) = tetrahedral_wedge(kn, 1.0);
        let r = run_value(&v, Some(1));
        let f = r.fos.as_ref().expect("fos").factor;
        let w = r
            .diagnostics
            .warnings
            .iter()
            .find(|w| w.contains("elastic–plastic displacement"));
        println!(
            "kn {kn:e}: F {f:.5}, Hoek-Bray {hb:.5}, error {:.3}%, wall {:.2} s, warned {}",
            100.0 * (f - hb) / hb,
            r.wall_seconds,
            w.is_some()
        );
        assert_eq!(w.is_some(), warned, "{:?}", r.diagnostics.warnings);
        if let Some(w) = w {
            assert!(w.contains("cannot be trusted"), "{w}");
        } else {
            assert!((f - hb).abs() < 0.01 * hb, "kn {kn:e}: {f} vs {hb}");
        }
    }
}
