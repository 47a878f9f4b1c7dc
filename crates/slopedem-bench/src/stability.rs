//! `slopedem bench stability` (issue 4): stiff and extreme scenes. For each scene: a run at
//! the automatic time step (does it stay bounded, what is its outcome), the reported
//! critical_dt, the exact stability limit 2/ω_max of the linearised closed-joint model
//! (eigenvalues of M^-½·K·M^-½, where the model is small enough for a dense eigensolver), and
//! the largest stable fixed dt measured by a sweep from 0.5× to 3× the reported critical_dt
//! and a bisection. The reported critical_dt must not exceed the measured one. Writes
//! docs/stability.md.

use super::harness::{
    cores, linear_frequencies, md_table, print_line, run_scene, scene_of, sci, BlockOnBase,
};
use anyhow::Context;
use rand::{Rng, SeedableRng};
use serde::Serialize;
use serde_json::{json, Value};
use slopedem_solver::analysis::{dynamic, NoObserver};
use slopedem_solver::dynamics::Simulation;
use slopedem_solver::result::{Outcome, ResultDoc};
use std::ops::ControlFlow;
use std::path::Path;
use std::time::Instant;

/// How much to run.
#[derive(Debug, Clone)]
pub struct StabilityConfig {
    /// Steps of one fixed-dt trial.
    pub trial_steps: u64,
    /// Bisection steps after the sweep.
    pub bisect_iters: u32,
    /// Step limit of the automatic-dt run.
    pub auto_max_steps: u64,
    /// Blocks per side of the random-velocity grid (10: 1,000 blocks).
    pub big_grid: usize,
    /// Steps of the random-velocity grid at the first of `big_factors`.
    pub big_steps: u64,
    /// dt_factors of the random-velocity grid (same simulated time for each).
    pub big_factors: Vec<f64>,
    /// Multiples of the reported critical dt to sweep.
    pub sweep: Vec<f64>,
    /// Print JSON lines as results come.
    pub print: bool,
}

impl StabilityConfig {
    /// The full bench.
    pub fn full() -> Self {
        StabilityConfig {
            trial_steps: 3000,
            bisect_iters: 8,
            auto_max_steps: 20_000,
            big_grid: 10,
            big_steps: 10_000,
            big_factors: vec![0.1, 0.05],
            sweep: vec![0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 2.5, 3.0],
            print: true,
        }
    }

    /// A reduced run for the test suite: few steps, no bisection to speak of.
    pub fn reduced() -> Self {
        StabilityConfig {
            trial_steps: 300,
            bisect_iters: 0,
            auto_max_steps: 1500,
            big_grid: 4,
            big_steps: 300,
            big_factors: vec![0.1],
            sweep: vec![0.5, 3.0],
            print: false,
        }
    }
}

/// One scene of the bench.
#[derive(Debug, Clone)]
pub struct StabScene {
    /// Short name.
    pub name: String,
    /// What it is.
    pub what: String,
    /// The scene document (its control is replaced for the trials).
    pub value: Value,
    /// Threads (None: all cores).
    pub threads: Option<usize>,
    /// Measure the largest stable dt (sweep + bisection).
    pub measure: bool,
    /// Report the sweep trial by trial.
    pub sweep_table: bool,
    /// Compute the exact linear limit (dense eigenvalues).
    pub exact: bool,
}

/// One fixed-dt trial.
#[derive(Debug, Clone, Serialize)]
pub struct Trial {
    /// dt / reported critical_dt.
    pub ratio: f64,
    /// dt, s.
    pub dt: f64,
    /// Outcome.
    pub outcome: String,
    /// Steps run.
    pub steps: u64,
    /// Why it stopped.
    pub stop_reason: String,
    /// Every number of the result finite.
    pub finite: bool,
}

/// What one scene gave.
#[derive(Debug, Clone, Serialize)]
pub struct SceneReport {
    /// Scene name.
    pub scene: String,
    /// Description.
    pub what: String,
    /// Lumped points.
    pub lumped_points: usize,
    /// Resolved kn of the default joint, N/m³.
    pub kn: f64,
    /// Automatic dt, s.
    pub dt: f64,
    /// Reported critical_dt, s.
    pub critical_dt: Option<f64>,
    /// 2/ω_max of the linearised closed-joint model, s.
    pub exact_critical_dt: Option<f64>,
    /// Largest stable fixed dt found, s.
    pub measured_critical_dt: Option<f64>,
    /// Smallest diverging fixed dt found, s.
    pub diverging_dt: Option<f64>,
    /// critical_dt ≤ measured (and ≤ exact).
    pub conservative: Option<bool>,
    /// Outcome of the automatic-dt run.
    pub outcome: String,
    /// Its stop reason.
    pub stop_reason: String,
    /// Not diverged and every number finite.
    pub bounded: bool,
    /// Every number finite.
    pub finite: bool,
    /// Steps of the automatic-dt run.
    pub steps: u64,
    /// Peak kinetic energy, J.
    pub peak_kinetic: f64,
    /// Wall time of the automatic-dt run, s.
    pub wall_seconds: f64,
    /// The fixed-dt trials, in the order run.
    pub trials: Vec<Trial>,
    /// Cores of the machine.
    pub cores: usize,
}

/// The energy check of the random-velocity grid.
#[derive(Debug, Clone, Serialize)]
pub struct EnergyReport {
    /// Free blocks.
    pub blocks: usize,
    /// Lumped points.
    pub lumped_points: usize,
    /// dt_factor of the automatic dt.
    pub dt_factor: f64,
    /// Steps.
    pub steps: u64,
    /// dt, s.
    pub dt: f64,
    /// Initial kinetic energy, J.
    pub initial_kinetic: f64,
    /// Largest kinetic energy seen / initial.
    pub max_kinetic_ratio: f64,
    /// Largest |E(t) − E(0)| / E(0), E = kinetic + elastic + slip work − gravity work.
    pub max_balance_drift: f64,
    /// Energy dissipated by slip at the end / E(0).
    pub dissipated_ratio: f64,
    /// Outcome of the same scene through the driver.
    pub outcome: String,
    /// Its stop reason.
    pub stop_reason: String,
    /// Every number of the driver's result finite.
    pub finite: bool,
    /// Wall time of the driver run, s.
    pub wall_seconds: f64,
}

/// Everything the bench produced.
#[derive(Debug, Clone)]
pub struct StabilityReport {
    /// Per scene.
    pub scenes: Vec<SceneReport>,
    /// The random-velocity grid, per dt_factor.
    pub energy: Vec<EnergyReport>,
    /// Wall time, s.
    pub wall_seconds: f64,
}

fn auto_control(max_steps: u64) -> Value {
    json!({"duration": 1.0e6, "max_steps": max_steps, "dt_factor": 0.1, "record_every": 10,
           "damping": {"mass": 0.1}, "stop": {"mode": "nonsliding_energy", "tolerance": 1e-6}})
}

fn cube(joint: Value, theta: f64, size: [f64; 3], max_steps: u64) -> Value {
    BlockOnBase {
        size,
        theta_deg: theta,
        joint,
        control: auto_control(max_steps),
        ..Default::default()
    }
    .value()
}

/// The bench grid ([`super::grid::grid_scene`]: n×n×n unit cubes on a fixed base, kn 1e10,
/// ks 5e9, φ 30°) as a scene document with `control`, and with seeded random velocities and
/// spins (±0.05 m/s, ±0.05 rad/s) when `velocities` gives a seed.
pub fn grid_value(n: usize, control: Value, velocities: Option<u64>) -> Value {
    let mut v =
        serde_json::to_value(super::grid::grid_scene(n, n, n, 1)).expect("scene serialises");
    v["label"] = json!(format!("{n}x{n}x{n} grid"));
    v["control"] = control;
    if let Some(seed) = velocities {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let blocks = v["blocks"].as_array_mut().expect("a block list");
        for b in blocks.iter_mut().filter(|b| b["fixed"] != json!(true)) {
            let v: Vec<f64> = (0..3).map(|_| rng.random_range(-0.05..0.05)).collect();
            let w: Vec<f64> = (0..3).map(|_| rng.random_range(-0.05..0.05)).collect();
            b["velocity"] = json!(v);
            b["angular_velocity"] = json!(w);
        }
    }
    v
}

/// The scenes of the bench.
pub fn scenes(cfg: &StabilityConfig) -> Vec<StabScene> {
    let ms = cfg.auto_max_steps;
    let mut v = Vec::new();
    let mut add = |name: &str,
                   what: &str,
                   value: Value,
                   measure: bool,
                   sweep_table: bool,
                   exact: bool,
                   threads: Option<usize>| {
        v.push(StabScene {
            name: name.into(),
            what: what.into(),
            value,
            threads,
            measure,
            sweep_table,
            exact,
        });
    };
    let e = 1e10;
    for ratio in [1.0, 10.0, 100.0, 1000.0] {
        add(
            &format!("rock_LKn/E={ratio}"),
            &format!(
                "1 m cube, `rock` form E = 10 GPa, L = 1 m, joint_kn = {ratio}·E/L, ks_ratio 0.5"
            ),
            cube(
                json!({"friction_deg": 30, "rock": {"young": e, "block_size": 1.0, "joint_kn": ratio * e, "ks_ratio": 0.5}}),
                0.0,
                [1.0; 3],
                ms,
            ),
            true,
            false,
            true,
            Some(1),
        );
    }
    for kn in [1e10, 1e12, 1e13, 1e14, 1e15] {
        let name = if kn == 1e10 {
            "cube".to_string()
        } else {
            format!("kn={kn:e}")
        };
        add(
            &name,
            &format!("1 m cube, kn = {kn:e} N/m³ given directly, ks = kn/2"),
            cube(
                json!({"kn": kn, "ks": kn / 2.0, "friction_deg": 30}),
                0.0,
                [1.0; 3],
                ms,
            ),
            true,
            kn == 1e10,
            true,
            Some(1),
        );
    }
    add(
        "slab_face",
        "1×1×0.01 m slab lying on its face",
        cube(
            json!({"kn": 1e10, "ks": 5e9, "friction_deg": 30}),
            0.0,
            [1.0, 1.0, 0.01],
            ms,
        ),
        true,
        false,
        true,
        Some(1),
    );
    add(
        "slab_edge",
        "1 m × 1 m × 5 mm slab standing on its 1 m × 5 mm edge",
        cube(
            json!({"kn": 1e10, "ks": 5e9, "friction_deg": 30}),
            0.0,
            [1.0, 0.005, 1.0],
            ms,
        ),
        true,
        false,
        true,
        Some(1),
    );
    let ratio = json!({
        "version": 1, "label": "0.1 m cube on a 10 m cube",
        "gravity": [0, 0, -9.81],
        "materials": {"rock": {"density": 2600.0}},
        "joints": {"default": {"kn": 1e10, "ks": 5e9, "friction_deg": 30}},
        "blocks": [
            {"id": "base", "material": "rock", "fixed": true, "box": {"center": [0, 0, -1], "size": [40, 40, 2]}},
            {"id": "big", "material": "rock", "box": {"center": [0, 0, 5], "size": [10, 10, 10]}},
            {"id": "small", "material": "rock", "box": {"center": [0, 0, 10.05], "size": [0.1, 0.1, 0.1]}}
        ],
        "control": auto_control(ms),
    });
    add(
        "mass_ratio_1e6",
        "0.1 m cube on a free 10 m cube on a fixed base (mass ratio 10⁶)",
        ratio,
        true,
        false,
        true,
        Some(1),
    );
    add(
        "phi_0",
        "1 m cube on 30°, φ = 0",
        cube(
            json!({"kn": 1e10, "ks": 5e9, "friction_deg": 0}),
            30.0,
            [1.0; 3],
            ms,
        ),
        true,
        false,
        true,
        Some(1),
    );
    add(
        "phi_89",
        "1 m cube on 30°, φ = 89°",
        cube(
            json!({"kn": 1e10, "ks": 5e9, "friction_deg": 89}),
            30.0,
            [1.0; 3],
            ms,
        ),
        true,
        false,
        true,
        Some(1),
    );
    add(
        "cohesion_1e9",
        "1 m cube on 30°, φ 20°, cohesion = tensile strength = 1e9 Pa",
        cube(
            json!({"kn": 1e10, "ks": 5e9, "friction_deg": 20, "cohesion": 1e9, "tensile_strength": 1e9}),
            30.0,
            [1.0; 3],
            ms,
        ),
        true,
        false,
        true,
        Some(1),
    );
    add(
        "grid_5x5x5",
        "5×5×5 grid of unit cubes on a base (kn 1e10, ks 5e9)",
        grid_value(5, auto_control(ms), None),
        true,
        true,
        true,
        None,
    );
    v
}

/// A small seeded perturbation of every free block (each velocity component uniform in
/// ±`amp` m/s, each angular velocity component in ±`amp` rad/s), so that every mode, the
/// fastest included, is excited in a fixed-dt trial.
fn perturbed(value: &Value, seed: u64, amp: f64) -> Value {
    let mut v = value.clone();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    if let Some(blocks) = v["blocks"].as_array_mut() {
        for b in blocks.iter_mut() {
            if b["fixed"].as_bool() == Some(true) {
                continue;
            }
            let mut add = |key: &str, rng: &mut rand_chacha::ChaCha8Rng| {
                let old: Vec<f64> = b[key]
                    .as_array()
                    .map(|a| a.iter().filter_map(Value::as_f64).collect())
                    .unwrap_or_else(|| vec![0.0; 3]);
                let new: Vec<f64> = old
                    .iter()
                    .map(|x| x + amp * rng.random_range(-1.0..1.0))
                    .collect();
                b[key] = json!(new);
            };
            add("velocity", &mut rng);
            add("angular_velocity", &mut rng);
        }
    }
    v
}

fn trial(sc: &StabScene, crit: f64, ratio: f64, steps: u64) -> anyhow::Result<Trial> {
    // 1% of g·critical_dt: the velocity scale of the static overlap (g/ω) times ~0.02, so the
    // perturbation rings without opening loaded lumped points, stiff joints included.
    let g = sc.value["gravity"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(Value::as_f64)
                .map(|x| x * x)
                .sum::<f64>()
                .sqrt()
        })
        .unwrap_or(9.81);
    let mut v = perturbed(&sc.value, 7, 0.01 * g * crit);
    let dt = ratio * crit;
    v["control"] = json!({"duration": dt * steps as f64 * (1.0 + 1e-9), "max_steps": steps, "dt": dt, "record_every": 10});
    let scene = scene_of(&v)?;
    let r = run_scene(scene, sc.threads, &mut NoObserver)?;
    Ok(Trial {
        ratio,
        dt,
        outcome: r.outcome.as_str().to_string(),
        steps: r.steps,
        stop_reason: r.stop_reason.clone(),
        finite: r.is_finite(),
    })
}

/// Runs one scene: automatic dt, then (if asked) the fixed-dt sweep and bisection.
pub fn run_one(sc: &StabScene, cfg: &StabilityConfig) -> anyhow::Result<SceneReport> {
    let scene = scene_of(&sc.value)?;
    let t0 = Instant::now();
    let r: ResultDoc = run_scene(scene.clone(), sc.threads, &mut NoObserver)
        .with_context(|| format!("scene {}", sc.name))?;
    let wall = t0.elapsed().as_secs_f64();
    let finite = r.is_finite();
    let kn = r.joints.get("default").map(|j| j.kn).unwrap_or(0.0);
    let exact_critical_dt = if sc.exact {
        let p = dynamic::prepare(scene)?;
        let w = linear_frequencies(&p.built);
        w.last().filter(|x| **x > 0.0).map(|x| 2.0 / x)
    } else {
        None
    };
    let mut trials = Vec::new();
    let (mut measured, mut diverging) = (None, None);
    if let (true, Some(crit)) = (sc.measure, r.critical_dt) {
        let mut ratios = cfg.sweep.clone();
        let mut extra = [4.0, 6.0, 8.0, 12.0, 16.0].into_iter();
        let mut i = 0;
        let (mut lo, mut hi): (Option<f64>, Option<f64>) = (None, None);
        while i < ratios.len() {
            let t = trial(sc, crit, ratios[i], cfg.trial_steps)?;
            let div = t.outcome == Outcome::Diverged.as_str();
            if div {
                hi = Some(hi.map_or(t.ratio, |h: f64| h.min(t.ratio)));
            } else if hi.is_none() || t.ratio < hi.unwrap_or(f64::MAX) {
                lo = Some(lo.map_or(t.ratio, |l: f64| l.max(t.ratio)));
            }
            trials.push(t);
            i += 1;
            if i == ratios.len() && hi.is_none() {
                if let Some(x) = extra.next() {
                    ratios.push(x);
                }
            }
        }
        if let (Some(mut l), Some(mut h)) = (lo, hi) {
            if l < h {
                for _ in 0..cfg.bisect_iters {
                    let mid = 0.5 * (l + h);
                    let t = trial(sc, crit, mid, cfg.trial_steps)?;
                    if t.outcome == Outcome::Diverged.as_str() {
                        h = mid;
                    } else {
                        l = mid;
                    }
                    trials.push(t);
                }
            }
            measured = Some(l * crit);
            diverging = Some(h * crit);
        } else if let Some(l) = lo {
            measured = Some(l * crit);
        }
    }
    let conservative = match (r.critical_dt, measured) {
        (Some(c), Some(m)) => {
            Some(c <= m * (1.0 + 1e-12) && exact_critical_dt.is_none_or(|e| c <= e * (1.0 + 1e-12)))
        }
        _ => None,
    };
    let rep = SceneReport {
        scene: sc.name.clone(),
        what: sc.what.clone(),
        lumped_points: r.diagnostics.lumped_points,
        kn,
        dt: r.dt,
        critical_dt: r.critical_dt,
        exact_critical_dt,
        measured_critical_dt: measured,
        diverging_dt: diverging,
        conservative,
        outcome: r.outcome.as_str().to_string(),
        stop_reason: r.stop_reason.clone(),
        bounded: r.outcome != Outcome::Diverged && finite,
        finite,
        steps: r.steps,
        peak_kinetic: r.diagnostics.peak_kinetic,
        wall_seconds: wall,
        trials,
        cores: cores(),
    };
    if cfg.print {
        print_line(&json!({
            "bench": "stability", "scene": rep.scene, "lumped_points": rep.lumped_points, "kn": rep.kn,
            "dt": rep.dt, "critical_dt": rep.critical_dt, "exact_critical_dt": rep.exact_critical_dt,
            "measured_critical_dt": rep.measured_critical_dt, "conservative": rep.conservative,
            "outcome": rep.outcome, "bounded": rep.bounded, "finite": rep.finite, "steps": rep.steps,
            "wall_seconds": rep.wall_seconds, "trials": rep.trials.len(), "cores": rep.cores,
        }));
    }
    Ok(rep)
}

/// The random-velocity grid: the energy balance over the run, through the solver's own
/// stepper, at each dt_factor of `cfg.big_factors` over the same simulated time
/// (`cfg.big_steps` steps at the first), and the scene at the first factor through the driver.
pub fn energy_grid(cfg: &StabilityConfig) -> anyhow::Result<Vec<EnergyReport>> {
    let n = cfg.big_grid;
    let mut out = Vec::new();
    for (k, &factor) in cfg.big_factors.iter().enumerate() {
        let steps = (cfg.big_steps as f64 * cfg.big_factors[0] / factor).round() as u64;
        let control = json!({"duration": 1.0e6, "max_steps": steps, "dt_factor": factor, "record_every": 100});
        let v = grid_value(n, control, Some(42));
        let scene = scene_of(&v)?;
        // Own energy accounting with the driver's set-up and step protocol.
        let p = dynamic::prepare(scene.clone())?;
        let dt = p.dt;
        let mut sim = Simulation::new(p.built, dt);
        let (mut e0, mut ek0) = (0.0, 0.0);
        let (mut max_drift, mut max_ek, mut diss_end) = (0.0f64, 0.0f64, 0.0);
        let every = (100.0 * cfg.big_factors[0] / factor).round().max(1.0) as u64;
        let t0 = Instant::now();
        loop {
            let step = sim.step();
            let check = step.is_multiple_of(every) || step == steps;
            let flow = sim.advance(check, |s| {
                let t = s.totals();
                let e = t.kinetic + t.elastic + t.dissipated - t.gravity_work;
                if step == 0 {
                    e0 = e;
                    ek0 = t.kinetic;
                }
                max_drift = max_drift.max(((e - e0) / e0).abs());
                max_ek = max_ek.max(t.kinetic);
                diss_end = t.dissipated;
                if step == steps {
                    ControlFlow::Break(())
                } else {
                    ControlFlow::Continue(())
                }
            });
            if flow.is_break() {
                break;
            }
        }
        let mut wall = t0.elapsed().as_secs_f64();
        let lps = sim.model().n_lps();
        let blocks = sim.model().blocks.n_free;
        let (mut outcome, mut reason, mut finite) =
            ("—".to_string(), "(balance run only)".to_string(), true);
        if k == 0 {
            let t1 = Instant::now();
            let r = run_scene(scene, None, &mut NoObserver)?;
            wall = t1.elapsed().as_secs_f64();
            outcome = r.outcome.as_str().to_string();
            reason = r.stop_reason.clone();
            finite = r.is_finite();
        }
        let rep = EnergyReport {
            blocks,
            lumped_points: lps,
            dt_factor: factor,
            steps,
            dt,
            initial_kinetic: ek0,
            max_kinetic_ratio: max_ek / ek0,
            max_balance_drift: max_drift,
            dissipated_ratio: diss_end / e0,
            outcome,
            stop_reason: reason,
            finite,
            wall_seconds: wall,
        };
        if cfg.print {
            print_line(
                &json!({"bench": "stability", "scene": format!("grid_{n}^3_random_velocities"), "energy": rep, "cores": cores()}),
            );
        }
        out.push(rep);
    }
    Ok(out)
}

/// Runs the whole bench.
pub fn run_stability(cfg: &StabilityConfig) -> anyhow::Result<StabilityReport> {
    let t0 = Instant::now();
    let mut out = Vec::new();
    for sc in scenes(cfg) {
        out.push(run_one(&sc, cfg)?);
    }
    let energy = energy_grid(cfg)?;
    Ok(StabilityReport {
        scenes: out,
        energy,
        wall_seconds: t0.elapsed().as_secs_f64(),
    })
}

fn opt(x: Option<f64>) -> String {
    x.map(sci).unwrap_or_else(|| "—".into())
}

/// docs/stability.md.
pub fn markdown(rep: &StabilityReport) -> String {
    let mut s = String::new();
    s.push_str("# Stability on stiff and extreme scenes\n\n");
    s.push_str(&format!(
        "Generated by `slopedem bench stability` (slopedem {}, {} cores, wall time {:.1} s). Do not edit by hand.\n\n",
        slopedem_solver::SOLVER_VERSION,
        cores(),
        rep.wall_seconds
    ));
    s.push_str("Each scene is run once at the automatic time step (dt_factor 0.1, mass damping 0.1, stop on E'k < 1e-6·peak, at most the step limit) and then with fixed time steps (no damping, 3000 steps, a seeded perturbation of every free block's velocity and angular velocity, each component uniform in ±0.01·|g|·critical_dt, so that every mode is excited without opening loaded lumped points) from 0.5× to 3× the reported critical_dt (further if none diverges), and bisected between the largest stable and the smallest diverging multiple. A trial is unstable when the solver ends it `diverged`. `exact` is 2/ω_max of the linearised model with every lumped point closed (dense eigenvalues of M^-½·K·M^-½, K = Σ Jᵀ·k·J). The reported critical_dt is conservative when it is at most the measured (and the exact) limit.\n\n");
    s.push_str("## Summary\n\n");
    let rows: Vec<Vec<String>> = rep
        .scenes
        .iter()
        .map(|r| {
            vec![
                format!("`{}`", r.scene),
                r.what.clone(),
                r.lumped_points.to_string(),
                sci(r.kn),
                sci(r.dt),
                opt(r.critical_dt),
                opt(r.exact_critical_dt),
                opt(r.measured_critical_dt),
                match (r.critical_dt, r.measured_critical_dt) {
                    (Some(c), Some(m)) => format!("{:.2}", m / c),
                    _ => "—".into(),
                },
                match r.conservative {
                    Some(true) => "yes".into(),
                    Some(false) => "**NO**".into(),
                    None => "—".into(),
                },
                r.outcome.clone(),
                if r.bounded {
                    "yes".into()
                } else {
                    "**no**".into()
                },
                if r.finite {
                    "none".into()
                } else {
                    "**NaN/inf**".into()
                },
            ]
        })
        .collect();
    s.push_str(&md_table(
        &[
            "scene",
            "what",
            "LPs",
            "kn, N/m³",
            "automatic dt, s",
            "reported critical_dt, s",
            "exact 2/ω_max, s",
            "measured largest stable dt, s",
            "measured / reported",
            "reported conservative",
            "outcome (automatic dt)",
            "bounded",
            "non-finite",
        ],
        &rows,
    ));
    s.push_str("\n### Stop reasons at the automatic dt\n\n");
    let rows: Vec<Vec<String>> = rep
        .scenes
        .iter()
        .map(|r| {
            vec![
                format!("`{}`", r.scene),
                r.steps.to_string(),
                sci(r.peak_kinetic),
                r.stop_reason.clone(),
                format!("{:.3}", r.wall_seconds),
            ]
        })
        .collect();
    s.push_str(&md_table(
        &[
            "scene",
            "steps",
            "peak kinetic energy, J",
            "stop reason",
            "wall, s",
        ],
        &rows,
    ));
    for r in rep
        .scenes
        .iter()
        .filter(|r| r.scene == "cube" || r.scene.starts_with("grid"))
    {
        s.push_str(&format!("\n## Fixed dt on `{}`: {}\n\n", r.scene, r.what));
        let rows: Vec<Vec<String>> = r
            .trials
            .iter()
            .map(|t| {
                vec![
                    format!("{:.4}", t.ratio),
                    sci(t.dt),
                    t.outcome.clone(),
                    t.steps.to_string(),
                    if t.finite {
                        "yes".into()
                    } else {
                        "**no**".into()
                    },
                    t.stop_reason.clone(),
                ]
            })
            .collect();
        s.push_str(&md_table(
            &[
                "dt / reported critical_dt",
                "dt, s",
                "outcome",
                "steps",
                "finite",
                "stop reason",
            ],
            &rows,
        ));
    }
    if let Some(e) = rep.energy.first() {
        s.push_str(&format!(
            "\n## {} blocks with random initial velocities\n\nA {n}×{n}×{n} grid of unit cubes on a base (kn 1e10, ks 5e9, φ 30°), every block given a seeded random velocity (±0.05 m/s per component) and angular velocity (±0.05 rad/s), gravity on, no damping, {} steps at the automatic dt ({:.3e} s), {} lumped points; the same simulated time again at a smaller dt_factor. The balance E = kinetic + elastic + slip work − gravity work is evaluated every 100 steps (of the first row) with the solver's own set-up and stepper; the first row is also run through the driver (outcome). The blocks collide, separate and slide, so the balance error is that of the contact onsets (as for the bounce in docs/accuracy.md, O(dt²) per impact).\n\n",
            e.blocks,
            e.steps,
            e.dt,
            e.lumped_points,
            n = (e.blocks as f64).cbrt().round()
        ));
    }
    let rows: Vec<Vec<String>> = rep
        .energy
        .iter()
        .map(|e| {
            vec![
                format!("{}", e.dt_factor),
                e.steps.to_string(),
                sci(e.initial_kinetic),
                format!("{:.4}", e.max_kinetic_ratio),
                format!("{:.3e}", e.max_balance_drift),
                format!("{:.4}", e.dissipated_ratio),
                format!("{}: {}", e.outcome, e.stop_reason),
                if e.finite {
                    "yes".into()
                } else {
                    "**no**".into()
                },
                format!("{:.2}", e.wall_seconds),
            ]
        })
        .collect();
    s.push_str(&md_table(
        &[
            "dt_factor",
            "steps",
            "initial kinetic energy, J",
            "max kinetic / initial",
            "max abs(E(t) − E(0)) / E(0)",
            "slip work / E(0)",
            "outcome (driver)",
            "finite",
            "wall, s",
        ],
        &rows,
    ));
    s
}

/// `slopedem bench stability`.
pub fn bench_stability(args: &super::StabilityArgs) -> anyhow::Result<()> {
    if args.verdicts {
        let t0 = Instant::now();
        let kn: Vec<f64> = if args.kn.is_empty() {
            super::verdicts::KN.to_vec()
        } else {
            args.kn.clone()
        };
        let sizes: Vec<f64> = if args.sizes.is_empty() {
            super::verdicts::SIZES.to_vec()
        } else {
            args.sizes.clone()
        };
        let cases: Vec<&str> = args.cases.iter().map(String::as_str).collect();
        let cells = if args.from_jsonl.is_empty() {
            super::verdicts::sweep(&kn, &sizes, &cases)?
        } else {
            super::verdicts::read_cells(&args.from_jsonl)?
        };
        std::fs::create_dir_all(&args.out_dir)?;
        let md = args.out_dir.join("stability-verdicts.md");
        let wall = t0.elapsed().as_secs_f64();
        std::fs::write(&md, super::verdicts::markdown(&cells))
            .with_context(|| format!("writing {}", md.display()))?;
        let right = cells.iter().filter(|c| c.right).count();
        print_line(
            &json!({"bench": "stability-verdicts", "cells": cells.len(), "right": right, "wall_seconds": wall, "cores": cores(), "markdown": md}),
        );
        return Ok(());
    }
    let mut cfg = if args.quick {
        StabilityConfig::reduced()
    } else {
        StabilityConfig::full()
    };
    cfg.print = true;
    let rep = run_stability(&cfg)?;
    std::fs::create_dir_all(&args.out_dir)?;
    let md = args.out_dir.join("stability.md");
    write_markdown(&rep, &md)?;
    print_line(
        &json!({"bench": "stability", "wall_seconds": rep.wall_seconds, "cores": cores(), "markdown": md}),
    );
    Ok(())
}

/// Writes the report of an already-run bench (for callers that run it themselves), keeping
/// the deformable blocks' section of an existing file (`slopedem bench deformable` writes it).
pub fn write_markdown(rep: &StabilityReport, path: &Path) -> anyhow::Result<()> {
    let mut text = markdown(rep);
    if let Some(kept) = std::fs::read_to_string(path)
        .ok()
        .and_then(|old| super::deformable::generated_section(&old))
    {
        text.push_str(&kept);
    }
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}
