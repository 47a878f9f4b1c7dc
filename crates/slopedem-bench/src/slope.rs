//! `slopedem bench slope --blocks N` (issue 6): generation of a jointed slope of about N blocks
//! timed apart from the model set-up, one JSON line out.

use super::{peak_rss_bytes, SlopeArgs};
use serde_json::json;
use slopedem_solver::analysis::kinematics;
use slopedem_solver::dynamics::equilibrium::{EquilibriumOptions, StrengthRule};
use slopedem_solver::dynamics::{build_model, frequency_bound, start_from_equilibrium};
use slopedem_solver::scene::{parse_scene, Scene};
use std::time::Instant;

/// Joint-set spacing that gives about 10,000 blocks in [`slope_scene`]; the block count
/// scales as spacing⁻³.
pub const SPACING_FOR_10K: f64 = 1.45;

/// The benchmark slope: a 60 × 20 × 40 m domain, crest at z = 40 from x = 0 to 20, a 1.5:1
/// face down to a toe bench at z = 10 from x = 40; three joint sets (35/090, 80/270, 75/010),
/// all `spacing` apart; sides, back and bottom fixed.
pub fn slope_scene(spacing: f64) -> Scene {
    parse_scene(&slope_document(spacing).to_string()).expect("the benchmark slope is a valid scene")
}

/// The scene document of [`slope_scene`], as JSON (e.g. to submit it to the service).
pub fn slope_document(spacing: f64) -> serde_json::Value {
    let j = |phi: f64| json!({ "kn": 1e10, "ks": 5e9, "friction_deg": phi });
    json!({
        "version": 1,
        "label": format!("bench slope, joint spacing {spacing} m"),
        "gravity": [0.0, 0.0, -9.81],
        "materials": { "rock": { "density": 2600.0 } },
        "joints": { "bedding": j(20.0), "cross": j(30.0), "j1": j(25.0),
                    "intact": { "kn": 1e10, "ks": 5e9, "friction_deg": 45.0, "cohesion": 1e6, "tensile_strength": 1e6 } },
        "slope": {
            "domain": { "min": [0, 0, 0], "max": [60, 20, 40] },
            "surface": [[0, 40], [20, 40], [40, 10], [60, 10]],
            "material": "rock",
            "intact": "intact",
            "joint_sets": [
                { "dip_deg": 35, "dip_direction_deg": 90, "spacing": spacing, "joint": "bedding" },
                { "dip_deg": 80, "dip_direction_deg": 270, "spacing": spacing, "origin": [0.3, 0, 0], "joint": "cross" },
                { "dip_deg": 75, "dip_direction_deg": 10, "spacing": spacing, "origin": [0, 0.2, 0], "joint": "j1" }
            ]
        },
        "contacts": { "joint": "intact" },
        "control": { "duration": 1.0 }
    })
}

/// Runs the slope benchmark and prints its JSON line: `cores`, `threads`, `target_blocks`,
/// `spacing`, `blocks`, `free_blocks`, `pairs`, `contacts`, `lumped_points`,
/// `generate_seconds` (the assembly: cutting, slivers, fixing, the one contact search and the
/// joints, [`slopedem_solver::slope::generate`]), `setup_seconds` (the model from that
/// assembly: lumped points, mass properties, the time-step bound), `kinematics_seconds`
/// (with `--kinematics`: [`kinematics::report`] on the same assembly, as a run makes it; else
/// null), `removable_bodies` (likewise), `equilibrium_seconds` and `initial` (the
/// equilibrium start a slope run makes by default: [`start_from_equilibrium`] on the built
/// model, with its method, residual and iterations), `peak_rss_before_equilibrium_bytes`,
/// `peak_rss_bytes`.
pub fn bench_slope(args: &SlopeArgs) -> anyhow::Result<()> {
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let threads = args.threads.unwrap_or(cores);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let target = args.blocks.max(1);
    let spacing = SPACING_FOR_10K * (1e4 / target as f64).cbrt();
    let line = pool.install(|| -> anyhow::Result<serde_json::Value> {
        let mut scene = slope_scene(spacing);
        scene.slope.as_mut().expect("slope").max_blocks = Some(target.saturating_mul(20).max(1000));
        let t0 = Instant::now();
        let assembly = slopedem_solver::slope::generate(&scene)?;
        let generate_seconds = t0.elapsed().as_secs_f64();
        let blocks = assembly.polyhedra.len();
        let generated = assembly.slope.as_ref().expect("a slope").generated.clone();
        let (kinematics_seconds, removable) = if args.kinematics {
            let t2 = Instant::now();
            let k = kinematics::report(&scene, &assembly);
            let removable = k
                .as_ref()
                .and_then(|k| k.summary.as_ref())
                .map(|s| s.removable);
            (Some(t2.elapsed().as_secs_f64()), removable)
        } else {
            (None, None)
        };
        let t1 = Instant::now();
        let mut built = build_model(&scene, assembly, None)?;
        let _bound = frequency_bound(&built.model, built.plan.rotation);
        let setup_seconds = t1.elapsed().as_secs_f64();
        let (contacts, lps) = (built.model.n_contacts(), built.model.n_lps());
        let rss_before_equilibrium = peak_rss_bytes();
        let t3 = Instant::now();
        let warnings = start_from_equilibrium(
            &mut built,
            &EquilibriumOptions::default(),
            StrengthRule::LostOnSlipOrOpen,
        );
        let equilibrium_seconds = t3.elapsed().as_secs_f64();
        let initial = built.start.take().map(|s| s.report);
        drop(built);
        let timed = match args.steps {
            Some(n) => {
                let mut sc = slope_scene(spacing);
                sc.slope.as_mut().expect("slope").max_blocks =
                    Some(target.saturating_mul(20).max(1000));
                Some(crate::grid::timed_steps(
                    slopedem_solver::analysis::dynamic::prepare(sc)?,
                    n,
                )?)
            }
            None => None,
        };
        Ok(json!({
            "bench": "slope",
            "cores": cores,
            "threads": threads,
            "target_blocks": target,
            "spacing": spacing,
            "blocks": blocks,
            "free_blocks": generated.free_blocks,
            "pairs": generated.pairs,
            "contacts": contacts,
            "lumped_points": lps,
            "generate_seconds": generate_seconds,
            "setup_seconds": setup_seconds,
            "kinematics_seconds": kinematics_seconds,
            "equilibrium_seconds": equilibrium_seconds,
            "initial": initial,
            "initial_warnings": warnings,
            "peak_rss_before_equilibrium_bytes": rss_before_equilibrium,
            "removable_bodies": removable,
            "peak_rss_bytes": peak_rss_bytes(),
            "steps": timed,
        }))
    })?;
    println!("{line}");
    Ok(())
}
