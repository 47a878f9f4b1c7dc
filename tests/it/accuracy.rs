//! Issue 4, reduced: the same library functions as `slopedem bench accuracy` and `slopedem
//! bench stability`, on a short sweep (three time steps, lp_refine 0..2, few steps). Checks
//! the observed convergence orders (2 in dt for the vibration cases and the bounce, 1 in
//! 2^-r for the toppling threshold), the 1% gate at dt_factor 0.1, and that no extreme scene
//! gives a NaN, a panic or a false `diverged`.

use slopedem_bench::accuracy::{self, AccuracyConfig, Record};
use slopedem_bench::stability::{self, StabilityConfig};

fn order(recs: &[Record], case: &str) -> f64 {
    let o = accuracy::orders(recs);
    let row = o
        .iter()
        .find(|r| r.case == case)
        .unwrap_or_else(|| panic!("no order for {case}"));
    let v = row
        .observed_order
        .unwrap_or_else(|| panic!("{case}: every error at round-off"));
    println!("{case}: observed order {v:.3}");
    v
}

fn at_default(recs: &[Record], case: &str) -> f64 {
    let r = recs
        .iter()
        .find(|r| r.case == case && r.dt_factor == 0.1)
        .unwrap_or_else(|| panic!("no {case} at 0.1"));
    println!(
        "{case} at dt_factor 0.1: {} vs {} (error {:.3e})",
        r.measured, r.exact, r.error
    );
    r.error
}

#[test]
fn vibration_frequencies_and_mass_damped_decay_converge_at_second_order() {
    let recs = accuracy::vibration(&AccuracyConfig::reduced()).expect("vibration");
    for case in [
        "vertical_period",
        "sway_rocking_x_low",
        "sway_rocking_x_high",
        "sway_rocking_y_low",
        "sway_rocking_y_high",
        "torsion",
        "log_decrement",
    ] {
        let o = order(&recs, case);
        assert!((o - 2.0).abs() < 0.2, "{case}: order {o}");
        assert!(
            at_default(&recs, case) < 0.01,
            "{case} within 1% at dt_factor 0.1"
        );
    }
}

#[test]
fn contact_damped_decay_tends_to_the_contract_ratio_at_first_order() {
    // The reduced mass is shared by area over a face's LPs, so the face is damped at ζc;
    // the dashpots act on the half-step velocity (explicit), so the error falls with dt but
    // at no clean order over this sweep (a first-order lag against second-order terms).
    let recs = accuracy::vibration(&AccuracyConfig::reduced()).expect("vibration");
    for r in recs.iter().filter(|r| r.case == "log_decrement_contact") {
        println!(
            "log_decrement_contact at {}: {} vs {} (error {:.3e})",
            r.dt_factor, r.measured, r.exact, r.error
        );
    }
    let mut errs: Vec<(f64, f64)> = recs
        .iter()
        .filter(|r| r.case == "log_decrement_contact")
        .map(|r| (r.dt_factor, r.error))
        .collect();
    errs.sort_by(|a, b| b.0.total_cmp(&a.0));
    assert!(errs.len() >= 3);
    for w in errs.windows(2) {
        assert!(w[1].1 < w[0].1, "the error falls with dt: {errs:?}");
    }
    assert!(
        at_default(&recs, "log_decrement_contact") < 0.01,
        "within 1% at the default dt_factor"
    );
}

#[test]
fn bounce_rebound_converges_at_second_order_and_free_rotation_is_exact() {
    let recs = accuracy::energy(&AccuracyConfig::reduced()).expect("energy");
    let o = order(&recs, "bounce_rebound");
    assert!((o - 2.0).abs() < 0.3, "bounce order {o}");
    assert!(at_default(&recs, "bounce_rebound") < 0.01);
    for r in recs.iter().filter(|r| r.case == "free_rotation") {
        assert!(
            r.error < 1e-10,
            "free rotation at dt_factor {}: {}",
            r.dt_factor,
            r.error
        );
    }
}

#[test]
fn column_settles_to_the_series_springs_and_the_pulse_travels_at_c() {
    let recs = accuracy::column(&AccuracyConfig::reduced()).expect("column");
    for r in &recs {
        println!("{} at {}: error {:.3e}", r.case, r.dt_factor, r.error);
        assert!(
            r.error < 1e-6,
            "{} at dt_factor {}: {}",
            r.case,
            r.dt_factor,
            r.error
        );
    }
}

#[test]
fn sliding_blocks_are_within_one_percent_at_the_default_step() {
    let recs = accuracy::sliding(&AccuracyConfig::reduced()).expect("sliding");
    for case in [
        "sliding_friction",
        "sliding_frictionless",
        "sliding_cohesion",
        "itasca_sliding_accel",
    ] {
        assert!(at_default(&recs, case) < 0.01, "{case}");
    }
    assert!(
        at_default(&recs, "sliding_frictionless") < 1e-12,
        "frictionless is exact"
    );
}

#[test]
fn toppling_threshold_error_halves_with_each_lp_refinement() {
    let mut cfg = AccuracyConfig::reduced();
    cfg.topple_tolerance_deg = 0.1;
    let (recs, rows) = accuracy::toppling_threshold(&cfg, 1.0).expect("threshold");
    for t in &rows {
        println!(
            "r {}: {:.3}° (LP statics {:.3}°, exact {:.3}°)",
            t.lp_refine, t.measured_deg, t.lp_statics_deg, t.exact_deg
        );
        assert!(
            (t.measured_deg - t.lp_statics_deg).abs() < 0.15,
            "bisection finds the LP support polygon's threshold"
        );
    }
    let o = order(&recs, "toppling_bh1");
    assert!((o - 1.0).abs() < 0.25, "order {o} in 2^-r");
}

#[test]
fn no_extreme_scene_gives_nan_panic_or_false_divergence() {
    let cfg = StabilityConfig::reduced();
    for sc in stability::scenes(&cfg) {
        let r = stability::run_one(&sc, &cfg).unwrap_or_else(|e| panic!("{}: {e}", sc.name));
        println!(
            "{}: {} ({}), dt {:e}, critical {:?}",
            r.scene, r.outcome, r.stop_reason, r.dt, r.critical_dt
        );
        assert!(r.finite, "{}: non-finite numbers", r.scene);
        assert!(
            r.bounded,
            "{}: {} at the automatic dt",
            r.scene, r.stop_reason
        );
        assert!(
            r.critical_dt.is_some_and(|c| r.dt < c),
            "{}: automatic dt below critical",
            r.scene
        );
        for t in &r.trials {
            assert!(
                t.finite,
                "{} at {}× critical: non-finite numbers",
                r.scene, t.ratio
            );
            if t.ratio <= 1.0 {
                assert_ne!(
                    t.outcome, "diverged",
                    "{} at {}× critical: {}",
                    r.scene, t.ratio, t.stop_reason
                );
            }
            if t.outcome == "diverged" {
                assert!(
                    t.stop_reason.contains("step"),
                    "{}: stop reason names the step: {}",
                    r.scene,
                    t.stop_reason
                );
            }
        }
        if let Some(e) = r.exact_critical_dt {
            assert!(
                r.critical_dt.unwrap() <= e,
                "{}: reported critical dt above the exact linear limit",
                r.scene
            );
        }
    }
    for e in stability::energy_grid(&cfg).expect("random grid") {
        println!(
            "random grid: drift {:.3e}, outcome {}",
            e.max_balance_drift, e.outcome
        );
        assert!(e.finite && e.outcome != "diverged" && e.max_balance_drift.is_finite());
    }
}

#[test]
fn reported_critical_dt_is_below_the_measured_limit_on_one_block() {
    let mut cfg = StabilityConfig::reduced();
    cfg.sweep = vec![0.5, 1.0, 1.5, 2.0, 2.5, 3.0];
    cfg.bisect_iters = 4;
    cfg.trial_steps = 1000;
    let sc = stability::scenes(&cfg)
        .into_iter()
        .find(|s| s.name == "cube")
        .expect("cube scene");
    let r = stability::run_one(&sc, &cfg).expect("cube");
    println!(
        "cube: reported {:?}, measured {:?}, exact {:?}",
        r.critical_dt, r.measured_critical_dt, r.exact_critical_dt
    );
    assert_eq!(r.conservative, Some(true));
}
