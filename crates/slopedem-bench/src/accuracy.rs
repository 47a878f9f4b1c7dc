//! `slopedem bench accuracy` (issue 4): a suite of scenes with exact answers, run over a sweep
//! of time steps (and lumped-point refinements), each compared with a reference value derived
//! here from its formula. Prints one JSON line per case and setting, then the observed
//! convergence order per case, and writes docs/accuracy.md and docs/accuracy.svg.
//!
//! The cases, and what the reference is:
//! - sliding block on an incline (friction, frictionless, cohesion failing then residual
//!   friction): x(t) = ½·g·(sin θ − tan φ·cos θ)·t²;
//! - Itasca's 3DEC verification block (ρ 2000, kn = ks = 10 MPa/m, g 10, 10 m wide): stable,
//!   sliding and toppling regimes by the rigid-block statics (tan θ against tan φ and b/h),
//!   the sliding displacement by the formula above, and the regime of the lumped-point model
//!   for lp_refine 0..4 (its support polygon ends at (1 − 1/(3·2^r))·b/2);
//! - toppling threshold of a b×b×h block, by bisection on the incline angle, against atan(b/h);
//! - vibration of a block bonded to its joint: the eigenvalues of the 6×6 LP stiffness
//!   K = Σ Jᵀ·k·J with the block's mass matrix (vertical, sway–rocking, torsion), and the log
//!   decrement 2πζ/sqrt(1 − ζ²) of the mass-damped vertical mode;
//! - a column of blocks: settlement Σ W_above/(kn·A) and joint stress W_above/A under gravity,
//!   and the compression-wave travel time L·N/c, c = sqrt(kn·L/ρ), by the pulse's centroid;
//! - energy: the rebound height of an undamped elastic bounce (= drop height), and the free
//!   rotation of a 1×1×2 box (|L|, energy and the precession of its axis at |L|/I1).

use super::harness::{
    block, centroid, cores, gaussian_lowpass, lp_stiffness, md_table, modes, norm3, observed_order,
    print_line, prony_mode, prony_stride, reference_lps, run_scene, run_value, scene_of, sci,
    trace, BlockOnBase, EnergyAlarm, EnergyTrace,
};
use anyhow::Context;
use serde::Serialize;
use serde_json::json;
use slopedem_solver::analysis::stop::SceneStop;
use slopedem_solver::analysis::{dynamic, NoObserver, RunError, RunOptions};
use slopedem_solver::dynamics::Simulation;
use std::f64::consts::PI;
use std::path::Path;
use std::time::Instant;

/// How much of the suite to run.
#[derive(Debug, Clone)]
pub struct AccuracyConfig {
    /// dt_factor values of the time-step sweep.
    pub dt_factors: Vec<f64>,
    /// lp_refine values of the toppling-threshold sweep.
    pub lp_refines: Vec<u32>,
    /// lp_refine values of the 3DEC regime table.
    pub regime_refines: Vec<u32>,
    /// Periods of each vibration mode to record.
    pub vibration_periods: f64,
    /// Bisection tolerance of the toppling threshold, degrees.
    pub topple_tolerance_deg: f64,
    /// Duration of one toppling trial, s.
    pub topple_duration: f64,
    /// Simulated time of the column under gravity (static state), s.
    pub stack_duration: f64,
    /// Simulated time of the free rotation, s.
    pub rotation_duration: f64,
    /// Print every record as a JSON line as it is made.
    pub print: bool,
}

impl AccuracyConfig {
    /// The full suite of `slopedem bench accuracy`.
    pub fn full() -> Self {
        AccuracyConfig {
            dt_factors: vec![0.2, 0.1, 0.05, 0.02, 0.01],
            lp_refines: vec![0, 1, 2, 3, 4],
            regime_refines: vec![0, 1, 2, 3, 4],
            vibration_periods: 20.0,
            topple_tolerance_deg: 0.01,
            topple_duration: 4.0,
            stack_duration: 0.3,
            rotation_duration: 100.0,
            print: true,
        }
    }

    /// A reduced sweep for the test suite: three time steps, lp_refine 0..2, short runs.
    pub fn reduced() -> Self {
        AccuracyConfig {
            dt_factors: vec![0.2, 0.1, 0.05],
            lp_refines: vec![0, 1, 2],
            regime_refines: vec![0, 2],
            vibration_periods: 6.0,
            topple_tolerance_deg: 0.05,
            topple_duration: 2.5,
            stack_duration: 0.3,
            rotation_duration: 20.0,
            print: false,
        }
    }
}

/// One case at one setting (one JSON line of the benchmark).
#[derive(Debug, Clone, Serialize)]
pub struct Record {
    /// Case name.
    pub case: String,
    /// dt_factor (automatic dt = dt_factor·π·critical_dt).
    pub dt_factor: f64,
    /// contacts.lp_refine.
    pub lp_refine: u32,
    /// Relative error |measured − exact| / |exact|.
    pub error: f64,
    /// Steps taken (summed over the trials of a bisection).
    pub steps: u64,
    /// Lumped points of the scene.
    pub lumped_points: usize,
    /// Wall time, s (summed over the trials of a bisection).
    pub wall_seconds: f64,
    /// Cores of the machine.
    pub cores: usize,
    /// The time step, s.
    pub dt: f64,
    /// What slopedem gave.
    pub measured: f64,
    /// The reference value from the formula.
    pub exact: f64,
    /// What is compared, with its unit.
    pub quantity: String,
}

/// The 3DEC regime of one case at one lp_refine.
#[derive(Debug, Clone, Serialize)]
pub struct RegimeRow {
    /// Case: stable, sliding or toppling.
    pub case: String,
    /// Joint stiffness kn = ks, N/m³.
    pub kn: f64,
    /// Block height, m.
    pub h: f64,
    /// Friction angle, degrees.
    pub phi_deg: f64,
    /// Incline, degrees.
    pub theta_deg: f64,
    /// lp_refine.
    pub lp_refine: u32,
    /// Regime of the exact rigid block.
    pub exact: String,
    /// Regime the lumped-point support polygon predicts (rigid block on its LPs).
    pub lp_statics: String,
    /// Regime of the elastic block on a continuous no-tension face, with P-Δ.
    pub elastic_statics: String,
    /// Regime slopedem ran into.
    pub run: String,
    /// Rotation at the end, rad.
    pub rotation: f64,
    /// Displacement along the slope at the end, m.
    pub displacement: f64,
    /// Outcome and stop reason.
    pub outcome: String,
    /// The solver's own set-up warning about the support polygon, if any.
    pub warning: String,
}

/// One toppling threshold found by bisection.
#[derive(Debug, Clone, Serialize)]
pub struct ThresholdRow {
    /// b/h.
    pub b_over_h: f64,
    /// lp_refine.
    pub lp_refine: u32,
    /// Threshold found, degrees.
    pub measured_deg: f64,
    /// atan((1 − 1/(3·2^r))·b/h): where the LP support polygon ends, degrees.
    pub lp_statics_deg: f64,
    /// atan(b/h), degrees.
    pub exact_deg: f64,
    /// Relative error against atan(b/h).
    pub error: f64,
    /// Trials run.
    pub trials: u32,
    /// Wall time of the bisection, s.
    pub wall_seconds: f64,
}

/// Observed convergence of one case.
#[derive(Debug, Clone, Serialize)]
pub struct OrderRow {
    /// Case name.
    pub case: String,
    /// Against what: "dt" or "2^-r".
    pub against: String,
    /// What the theory says.
    pub expected: String,
    /// Least-squares slope of ln(error) against ln(dt) (or ln 2^-r); None when every error
    /// is at round-off.
    pub observed_order: Option<f64>,
    /// ok / MISMATCH / exact / plateau.
    pub verdict: String,
}

/// Everything one suite run produced.
#[derive(Debug, Clone, Default)]
pub struct Suite {
    /// Every record in order.
    pub records: Vec<Record>,
    /// 3DEC regimes.
    pub regimes: Vec<RegimeRow>,
    /// Toppling thresholds.
    pub thresholds: Vec<ThresholdRow>,
    /// Orders per case.
    pub orders: Vec<OrderRow>,
    /// Wall time of the whole suite, s.
    pub wall_seconds: f64,
    /// Bisection tolerance used for the thresholds, degrees.
    pub topple_tolerance_deg: f64,
    /// Duration of one toppling trial, s.
    pub topple_duration: f64,
}

/// What the theory says about a case's error as the setting is refined.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Expect {
    /// Error ∝ h^p.
    Order(f64),
    /// Error independent of dt (a modelling error, e.g. the elastic start-up of a sliding
    /// block, or a static state).
    Plateau,
    /// Exact for the scheme: error at round-off (or at the measurement's own floor).
    Exact,
}

/// Description of a case for the report.
pub struct CaseInfo {
    /// Case name.
    pub name: &'static str,
    /// What it is, in words.
    pub title: &'static str,
    /// The reference formula.
    pub formula: &'static str,
    /// Convergence expectation.
    pub expect: Expect,
    /// Whether it enters the 1% summary table.
    pub exact_case: bool,
}

/// The cases of the suite, in report order.
pub const CASES: &[CaseInfo] = &[
    CaseInfo { name: "sliding_friction", title: "1 m cube on 30°, φ 20°, kn 1e10: displacement after 0.5 s", formula: "x = ½·g·(sin θ − tan φ·cos θ)·t²", expect: Expect::Plateau, exact_case: true },
    CaseInfo { name: "sliding_frictionless", title: "1 m cube on 30°, φ 0: displacement after 0.5 s", formula: "x = ½·g·sin θ·t²", expect: Expect::Exact, exact_case: true },
    CaseInfo { name: "sliding_cohesion", title: "2×2×0.5 m slab on 30°, φ 20°, c = t sized for a peak capacity of 0.8× the drive: fails at once, then slides on residual friction", formula: "x = ½·g·(sin θ − tan φ·cos θ)·t²", expect: Expect::Plateau, exact_case: true },
    CaseInfo { name: "itasca_sliding", title: "3DEC block (ρ 2000, kn = ks = 1e7, g 10, 10×10×5 m) on 40°, φ 20°, contact damping 0.2: displacement after 1 s. Not a 1% case: with joints this soft the start-up (the springs loading over ~0.1 s while the block already moves) adds a velocity offset that a rigid block does not have", formula: "x = ½·g·(sin θ − tan φ·cos θ)·t²", expect: Expect::Plateau, exact_case: false },
    CaseInfo { name: "sliding_friction_equilibrium", title: "the 1 m cube on 30°, φ 20°, kn 1e10, started from the static equilibrium (control.initial): displacement after 0.5 s", formula: "x = ½·g·(sin θ − tan φ·cos θ)·t²", expect: Expect::Exact, exact_case: true },
    CaseInfo { name: "itasca_sliding_equilibrium", title: "the 3DEC block (kn = ks = 1e7) started from the static equilibrium: displacement after 1 s; the at-rest start-up offset is gone, what remains (0.1%) is the 10 m block rocking on its four LPs as it starts to slide", formula: "x = ½·g·(sin θ − tan φ·cos θ)·t²", expect: Expect::Plateau, exact_case: true },
    CaseInfo { name: "itasca_sliding_accel", title: "same block: sliding acceleration once the start-up is over, (v(2 s) − v(1 s))/1 s", formula: "a = g·(sin θ − tan φ·cos θ)", expect: Expect::Exact, exact_case: true },
    CaseInfo { name: "vertical_period", title: "1×1.5×2 m block bonded to its joint (g = 0): vertical period", formula: "T = 2π/ω, ω² eigenvalue of M⁻¹·K, K = Σ Jᵀ·k·J over the 4 LPs", expect: Expect::Order(2.0), exact_case: true },
    CaseInfo { name: "sway_rocking_x_low", title: "same block: lower sway–rocking frequency in the x–z plane", formula: "f = ω/2π from the 6×6 eigenproblem", expect: Expect::Order(2.0), exact_case: true },
    CaseInfo { name: "sway_rocking_x_high", title: "same block: upper sway–rocking frequency in the x–z plane", formula: "f = ω/2π from the 6×6 eigenproblem", expect: Expect::Order(2.0), exact_case: true },
    CaseInfo { name: "sway_rocking_y_low", title: "same block: lower sway–rocking frequency in the y–z plane", formula: "f = ω/2π from the 6×6 eigenproblem", expect: Expect::Order(2.0), exact_case: true },
    CaseInfo { name: "sway_rocking_y_high", title: "same block: upper sway–rocking frequency in the y–z plane", formula: "f = ω/2π from the 6×6 eigenproblem", expect: Expect::Order(2.0), exact_case: true },
    CaseInfo { name: "torsion", title: "same block: torsion frequency", formula: "f = ω/2π, ω² = ks·Σ Aᵢ·rᵢ² / Izz", expect: Expect::Order(2.0), exact_case: true },
    CaseInfo { name: "log_decrement", title: "same block, mass damping ζ = 0.05: log decrement of the vertical mode", formula: "δ = 2π·ζ/sqrt(1 − ζ²)", expect: Expect::Order(2.0), exact_case: true },
    CaseInfo { name: "log_decrement_contact", title: "same block, contact damping ζc = 0.05 (4 LPs, the reduced mass shared by area): log decrement of the vertical mode against the contract's \"a block vibrating on its joint then decays as exp(−ζ·ω·t)\". The dashpots act on the half-step velocity (lagged, explicit), so the error is first order in dt", formula: "δ = 2π·ζc/sqrt(1 − ζc²)", expect: Expect::Order(1.0), exact_case: true },
    CaseInfo { name: "stack_settlement", title: "column of 20 unit cubes on a base under gravity (kn 1e10, mass damping 0.05): settlement of every block", formula: "u_k = Σ_{j ≤ k} (N − j)·W/(kn·A)", expect: Expect::Plateau, exact_case: true },
    CaseInfo { name: "stack_settlement_equilibrium", title: "the same column started from the static equilibrium, undamped for 0.2 s: settlement of every block (equilibrium plus motion since)", formula: "u_k = Σ_{j ≤ k} (N − j)·W/(kn·A)", expect: Expect::Exact, exact_case: true },
    CaseInfo { name: "stack_stress", title: "same column: normal stress in every joint", formula: "σ_j = (N − j)·ρ·g·L", expect: Expect::Plateau, exact_case: true },
    CaseInfo { name: "travel_time", title: "column of 60 bonded unit cubes, g = 0: compression pulse (initial velocity of the top block) from block 1 to block 21", formula: "t = L·N/c, c = sqrt(kn·L/ρ), N = 20", expect: Expect::Exact, exact_case: true },
    CaseInfo { name: "bounce_rebound", title: "1 m cube dropped from about 10 mm onto its base, undamped: rebound height, mean relative error over 8 drop heights that put the first contact at 8 evenly spaced phases within a step", formula: "h = drop height (energy conservation)", expect: Expect::Order(2.0), exact_case: true },
    CaseInfo { name: "free_rotation", title: "1×1×2 m box spinning freely (ω0 = (0.3, 0, 1) rad/s) for 100 s: |L|, energy, axis", formula: "L, E constant; axis precesses about L at |L|/I1", expect: Expect::Exact, exact_case: true },
    CaseInfo { name: "toppling_bh0.5", title: "toppling threshold of a 1×1×2 m block (b/h = 0.5), bisection on the incline", formula: "θc = atan(b/h)", expect: Expect::Order(1.0), exact_case: false },
    CaseInfo { name: "toppling_bh1", title: "toppling threshold of a 1 m cube (b/h = 1), bisection on the incline", formula: "θc = atan(b/h)", expect: Expect::Order(1.0), exact_case: false },
];

/// Collects records (and prints each as a JSON line when asked).
struct Sink<'a> {
    out: &'a mut Vec<Record>,
    print: bool,
}

impl Sink<'_> {
    fn push(&mut self, r: Record) {
        if self.print {
            print_line(&r);
        }
        self.out.push(r);
    }
}

#[allow(clippy::too_many_arguments)]
fn record(
    case: &str,
    dt_factor: f64,
    lp_refine: u32,
    measured: f64,
    exact: f64,
    quantity: &str,
    steps: u64,
    lps: usize,
    wall: f64,
    dt: f64,
) -> Record {
    Record {
        case: case.to_string(),
        dt_factor,
        lp_refine,
        error: ((measured - exact) / exact).abs(),
        steps,
        lumped_points: lps,
        wall_seconds: wall,
        cores: cores(),
        dt,
        measured,
        exact,
        quantity: quantity.to_string(),
    }
}

fn sliding_accel(g: f64, theta_deg: f64, phi_deg: f64) -> f64 {
    let t = theta_deg.to_radians();
    g * (t.sin() - phi_deg.to_radians().tan() * t.cos())
}

/// Case 1 (and the 3DEC sliding block): sliding displacement after a fixed time.
pub fn sliding(cfg: &AccuracyConfig) -> anyhow::Result<Vec<Record>> {
    let mut out = Vec::new();
    let mut sink = Sink {
        out: &mut out,
        print: cfg.print,
    };
    let g = 9.81;
    for &f in &cfg.dt_factors {
        // (case, scene, acceleration)
        let mut cases = Vec::new();
        let base = |phi: f64| BlockOnBase {
            theta_deg: 30.0,
            joint: json!({"kn": 1e10, "ks": 5e9, "friction_deg": phi}),
            control: json!({"duration": 0.5, "dt_factor": f, "record_every": 100}),
            ..Default::default()
        };
        cases.push((
            "sliding_friction",
            base(20.0).value(),
            sliding_accel(g, 30.0, 20.0),
        ));
        cases.push((
            "sliding_frictionless",
            base(0.0).value(),
            sliding_accel(g, 30.0, 0.0),
        ));
        // Cohesive slab: capacity c·A + friction = 0.8 × the driving force (c = tensile
        // strength), so it fails at once and slides on residual friction. Flat, so that the
        // overturning moment leaves every LP in compression.
        let th = 30f64.to_radians();
        let (w, a) = (2600.0 * g * 2.0, 4.0);
        let c = (0.8 * w * th.sin() - w * th.cos() * 20f64.to_radians().tan()) / a;
        let slab = BlockOnBase {
            size: [2.0, 2.0, 0.5],
            theta_deg: 30.0,
            joint: json!({"kn": 1e10, "ks": 5e9, "friction_deg": 20.0, "cohesion": c, "tensile_strength": c}),
            control: json!({"duration": 0.5, "dt_factor": f, "record_every": 100, "damping": {"contact": 0.3}}),
            ..Default::default()
        };
        cases.push((
            "sliding_cohesion",
            slab.value(),
            sliding_accel(g, 30.0, 20.0),
        ));
        // Itasca's block: 10 m wide, 5 m high, on 40°, φ 20°, soft joints; contact damping
        // calms the normal start-up (slipping LPs carry exactly their Mohr–Coulomb limit).
        let itasca = BlockOnBase {
            size: [10.0, 10.0, 5.0],
            theta_deg: 40.0,
            g: 10.0,
            density: 2000.0,
            joint: json!({"kn": 1e7, "ks": 1e7, "friction_deg": 20.0}),
            control: json!({"duration": 1.0, "dt_factor": f, "record_every": 100, "damping": {"contact": 0.2}}),
            ..Default::default()
        };
        // The same two sliding blocks started from the static equilibrium (issue 13): no
        // start-up transient, so the soft block slides as a rigid one from t = 0.
        let mut friction_eq = base(20.0);
        friction_eq.control["initial"] = json!("equilibrium");
        cases.push((
            "sliding_friction_equilibrium",
            friction_eq.value(),
            sliding_accel(g, 30.0, 20.0),
        ));
        let mut itasca_eq = itasca.clone();
        itasca_eq.control["initial"] = json!("equilibrium");
        cases.push((
            "itasca_sliding_equilibrium",
            itasca_eq.value(),
            sliding_accel(10.0, 40.0, 20.0),
        ));
        let mut itasca2 = itasca.clone();
        itasca2.control["duration"] = json!(2.0);
        cases.push((
            "itasca_sliding",
            itasca.value(),
            sliding_accel(10.0, 40.0, 20.0),
        ));
        let mut v1 = None;
        for (name, v, acc) in cases {
            let (r, wall) = run_value(&v)?;
            let b = block(&r, "b1")?;
            let x = b.displacement[0];
            let exact = 0.5 * acc * r.time * r.time;
            if name == "itasca_sliding" {
                v1 = Some((b.velocity[0], r.time, wall, r.steps));
            }
            sink.push(record(
                name,
                f,
                0,
                x,
                exact,
                "displacement along the slope, m",
                r.steps,
                r.diagnostics.lumped_points,
                wall,
                r.dt,
            ));
        }
        // The acceleration once sliding: the start-up's velocity offset cancels.
        let (r, wall) = run_value(&itasca2.value())?;
        let (va, ta, wa, sa) = v1.context("itasca run")?;
        let acc = (block(&r, "b1")?.velocity[0] - va) / (r.time - ta);
        sink.push(record(
            "itasca_sliding_accel",
            f,
            0,
            acc,
            sliding_accel(10.0, 40.0, 20.0),
            "acceleration along the slope, m/s²",
            r.steps + sa,
            r.diagnostics.lumped_points,
            wall + wa,
            r.dt,
        ));
    }
    Ok(out)
}

/// The vibration block: size, density, joint stiffness.
const VIB_SIZE: [f64; 3] = [1.0, 1.5, 2.0];
const VIB_KN: f64 = 1e10;
const VIB_KS: f64 = 5e9;
const VIB_RHO: f64 = 2600.0;

/// Reference modes of the vibration block from its own LP stiffness: (name, mode).
pub fn vibration_reference() -> Vec<(String, super::harness::Mode)> {
    let [a, b, h] = VIB_SIZE;
    let corners = [
        [-a / 2.0, -b / 2.0],
        [a / 2.0, -b / 2.0],
        [a / 2.0, b / 2.0],
        [-a / 2.0, b / 2.0],
    ];
    let lps: Vec<([f64; 3], f64)> = reference_lps(&corners, 0)
        .into_iter()
        .map(|(p, ar)| ([p[0], p[1], -h / 2.0], ar))
        .collect();
    let k = lp_stiffness(&lps, [0.0, 0.0, 1.0], VIB_KN, VIB_KS);
    let m = VIB_RHO * a * b * h;
    let md = [
        m,
        m,
        m,
        m * (b * b + h * h) / 12.0,
        m * (a * a + h * h) / 12.0,
        m * (a * a + b * b) / 12.0,
    ];
    let all = modes(&k, md);
    let dominant = |md: &super::harness::Mode| {
        (0..6)
            .max_by(|&i, &j| md.weighted[i].abs().total_cmp(&md.weighted[j].abs()))
            .unwrap_or(0)
    };
    let mut named = Vec::new();
    let (mut x_seen, mut y_seen) = (0, 0);
    for md in all {
        let name = match dominant(&md) {
            2 => "vertical_period".to_string(),
            5 => "torsion".to_string(),
            0 | 4 => {
                x_seen += 1;
                if x_seen == 1 {
                    "sway_rocking_x_low"
                } else {
                    "sway_rocking_x_high"
                }
                .to_string()
            }
            _ => {
                y_seen += 1;
                if y_seen == 1 {
                    "sway_rocking_y_low"
                } else {
                    "sway_rocking_y_high"
                }
                .to_string()
            }
        };
        named.push((name, md));
    }
    named
}

fn vibration_scene(
    mode: &super::harness::Mode,
    dt_factor: f64,
    periods: f64,
    damping: serde_json::Value,
) -> serde_json::Value {
    // Amplitude 1 µm (and 1 µrad): linear, and far from opening any LP.
    let amp = 1e-6;
    let u = mode.shape[0..3].iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let r = mode.shape[3..6].iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let s = amp * mode.omega / u.max(r);
    let sh = mode.shape;
    BlockOnBase {
        size: VIB_SIZE,
        g: 0.0,
        density: VIB_RHO,
        // Bonded: zero gravity, so the joint needs tensile strength to stay linear.
        joint: json!({"kn": VIB_KN, "ks": VIB_KS, "friction_deg": 30.0, "cohesion": 1e9, "tensile_strength": 1e9}),
        velocity: [s * sh[0], s * sh[1], s * sh[2]],
        angular_velocity: [s * sh[3], s * sh[4], s * sh[5]],
        control: json!({"duration": periods * 2.0 * PI / mode.omega, "dt_factor": dt_factor, "record_every": 1,
                        "damping": damping}),
        ..Default::default()
    }
    .value()
}

/// Runs one vibration scene and fits its kinetic energy: (θ, ln|z|) per step, and the run.
fn vibration_fit(
    v: &serde_json::Value,
    omega_ref: f64,
) -> anyhow::Result<((f64, f64), slopedem_solver::result::ResultDoc, f64)> {
    let scene = scene_of(v)?;
    let mut tr = EnergyTrace::default();
    let t0 = Instant::now();
    let r = run_scene(scene, Some(1), &mut tr)?;
    let wall = t0.elapsed().as_secs_f64();
    // Skip the opening records (the first kick is a half step).
    let y = &tr.kinetic[2.min(tr.kinetic.len())..];
    let fit = prony_mode(y, prony_stride(omega_ref * r.dt))
        .context("no oscillation found in the kinetic energy")?;
    Ok((fit, r, wall))
}

/// Case 4: frequencies of a block bonded to its joint, and the log decrement at ζ = 0.05.
pub fn vibration(cfg: &AccuracyConfig) -> anyhow::Result<Vec<Record>> {
    let mut out = Vec::new();
    let mut sink = Sink {
        out: &mut out,
        print: cfg.print,
    };
    let reference = vibration_reference();
    for &f in &cfg.dt_factors {
        for (name, mode) in &reference {
            let v = vibration_scene(mode, f, cfg.vibration_periods, json!({}));
            let ((theta, _), r, wall) = vibration_fit(&v, mode.omega)?;
            let omega_h = theta / r.dt;
            let (measured, exact, q) = if name == "vertical_period" {
                (2.0 * PI / omega_h, 2.0 * PI / mode.omega, "period, s")
            } else {
                (
                    omega_h / (2.0 * PI),
                    mode.omega / (2.0 * PI),
                    "frequency, Hz",
                )
            };
            sink.push(record(
                name,
                f,
                0,
                measured,
                exact,
                q,
                r.steps,
                r.diagnostics.lumped_points,
                wall,
                r.dt,
            ));
        }
        // Damped vertical mode.
        let zeta = 0.05;
        let (_, vert) = reference
            .iter()
            .find(|(n, _)| n == "vertical_period")
            .context("vertical mode")?;
        let decrement = |z: f64| 2.0 * PI * z / (1.0 - z * z).sqrt();
        // Mass damping, then contact damping at the same nominal ratio.
        for (case, damping) in [
            ("log_decrement", "mass"),
            ("log_decrement_contact", "contact"),
        ] {
            let v = vibration_scene(
                vert,
                f,
                cfg.vibration_periods.min(10.0),
                json!({ damping: zeta }),
            );
            let ((theta, lnz), r, wall) = vibration_fit(&v, vert.omega)?;
            let delta = -lnz * 2.0 * PI / theta;
            sink.push(record(
                case,
                f,
                0,
                delta,
                decrement(zeta),
                "log decrement per period",
                r.steps,
                r.diagnostics.lumped_points,
                wall,
                r.dt,
            ));
        }
    }
    Ok(out)
}

/// Number of blocks of the static column, and of the column the pulse runs through.
const STACK_N: usize = 20;
const PULSE_COLUMN: usize = 60;
const PULSE_BLOCKS: usize = 20;

fn column_value(
    n: usize,
    g: f64,
    joint: serde_json::Value,
    control: serde_json::Value,
    top_velocity: f64,
) -> serde_json::Value {
    let mut blocks = vec![json!({"id": "base", "material": "rock", "fixed": true,
                                  "box": {"center": [0.0, 0.0, -0.5], "size": [4.0, 4.0, 1.0]}})];
    for k in 0..n {
        let mut b = json!({"id": format!("s{k}"), "material": "rock",
                           "box": {"center": [0.0, 0.0, k as f64 + 0.5], "size": [1.0, 1.0, 1.0]}});
        if k + 1 == n && top_velocity != 0.0 {
            b["velocity"] = json!([0.0, 0.0, -top_velocity]);
        }
        blocks.push(b);
    }
    json!({
        "version": 1, "label": format!("column of {n} unit cubes"),
        "gravity": [0.0, 0.0, -g],
        "materials": {"rock": {"density": 2600.0}},
        "joints": {"default": joint},
        "blocks": blocks,
        "control": control,
    })
}

/// Case 5: the column — static settlement and joint stress, and the pulse's travel time.
pub fn column(cfg: &AccuracyConfig) -> anyhow::Result<Vec<Record>> {
    let mut out = Vec::new();
    let mut sink = Sink {
        out: &mut out,
        print: cfg.print,
    };
    let (g, rho, kn, l): (f64, f64, f64, f64) = (9.81, 2600.0, 1e10, 1.0);
    let area = l * l;
    let w = rho * g * l * l * l;
    for &f in &cfg.dt_factors {
        // Static column: mass damping 0.05 (its lowest mode is then close to critical).
        let v = column_value(
            STACK_N,
            g,
            json!({"kn": kn, "ks": kn / 2.0, "friction_deg": 30.0}),
            json!({"duration": cfg.stack_duration, "dt_factor": f, "record_every": 100, "damping": {"mass": 0.05}}),
            0.0,
        );
        let scene = scene_of(&v)?;
        let t0 = Instant::now();
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
        let run = pool.install(|| -> anyhow::Result<_> {
            let p = dynamic::prepare(scene)?;
            let dt = p.dt;
            let mut rule = SceneStop::new(p.scene.control.stop);
            let sim = Simulation::new(p.built, dt);
            let options = RunOptions::default();
            Ok((
                dynamic::drive(&p.scene, sim, &mut rule, 0, &options, &mut NoObserver, t0)?,
                dt,
            ))
        })?;
        let wall = t0.elapsed().as_secs_f64();
        let (run, dt) = run;
        let m = &run.built.model;
        let lps = m.n_lps();
        let mut worst_u = (0.0f64, 0.0, 1.0);
        for k in 0..STACK_N {
            let s = run
                .built
                .ids
                .iter()
                .position(|id| id == &format!("s{k}"))
                .context("column block")?;
            let mi = run.built.model_index[s];
            let u = m.blocks.pos[mi][2] - m.blocks.pos0[mi][2];
            let exact: f64 = -(0..=k)
                .map(|j| (STACK_N - j) as f64 * w / (kn * area))
                .sum::<f64>();
            let e = ((u - exact) / exact).abs();
            if e >= worst_u.0 {
                worst_u = (e, u, exact);
            }
        }
        let mut worst_s = (0.0f64, 0.0, 1.0);
        let c = &m.contacts;
        for ci in 0..c.a.len() {
            // The upper block of the joint (b: a is the lower one or the fixed base).
            let sb = run.built.scene_of(c.b[ci] as usize);
            let k: usize = run.built.ids[sb]
                .trim_start_matches('s')
                .parse()
                .context("column id")?;
            let n = m.normal(ci);
            let f = c.force[ci];
            // Contact area: Σ Ai over its LPs (padding LPs have area 0).
            let a: f64 = (c.lp_start[ci] as usize..c.lp_start[ci + 1] as usize)
                .map(|i| m.lps.area[i])
                .sum::<f64>();
            let sigma = (f[0] * n[0] + f[1] * n[1] + f[2] * n[2]) / a;
            let exact = (STACK_N - k) as f64 * rho * g * l;
            let e = ((sigma - exact) / exact).abs();
            if e >= worst_s.0 {
                worst_s = (e, sigma, exact);
            }
        }
        let steps = run.end.steps;
        sink.push(record(
            "stack_settlement",
            f,
            0,
            worst_u.1,
            worst_u.2,
            "settlement of the worst block, m",
            steps,
            lps,
            wall,
            dt,
        ));
        sink.push(record(
            "stack_stress",
            f,
            0,
            worst_s.1,
            worst_s.2,
            "normal stress of the worst joint, Pa",
            steps,
            lps,
            wall,
            dt,
        ));

        // The same column started from the static equilibrium, undamped for 0.2 s: the
        // settlement (equilibrium plus what follows) with no ringing to damp out.
        let v = column_value(
            STACK_N,
            g,
            json!({"kn": kn, "ks": kn / 2.0, "friction_deg": 30.0}),
            json!({"duration": 0.2, "dt_factor": f, "record_every": 100, "initial": "equilibrium"}),
            0.0,
        );
        let (r, wall) = run_value(&v)?;
        let mut worst = (0.0f64, 0.0, 1.0);
        for k in 0..STACK_N {
            let b = block(&r, &format!("s{k}"))?;
            let u0 = b.initial_displacement.context("initial displacement")?;
            let u = u0[2] + b.displacement[2];
            let exact: f64 = -(0..=k)
                .map(|j| (STACK_N - j) as f64 * w / (kn * area))
                .sum::<f64>();
            let e = ((u - exact) / exact).abs();
            if e >= worst.0 {
                worst = (e, u, exact);
            }
        }
        sink.push(record(
            "stack_settlement_equilibrium",
            f,
            0,
            worst.1,
            worst.2,
            "settlement of the worst block, m",
            r.steps,
            r.diagnostics.lumped_points,
            wall,
            r.dt,
        ));

        // Travel time: a compression pulse from the top block down a bonded column.
        let v = column_value(
            PULSE_COLUMN,
            0.0,
            json!({"kn": kn, "ks": kn / 2.0, "friction_deg": 30.0, "cohesion": 1e9, "tensile_strength": 1e9}),
            json!({"duration": 1.0, "dt_factor": f, "record_every": 1000}),
            1e-3,
        );
        let scene = scene_of(&v)?;
        let tau = (rho * l / kn).sqrt();
        let c_wave = (kn * l / rho).sqrt();
        let exact = l * PULSE_BLOCKS as f64 / c_wave;
        // Window: until the reflection from the base comes back to block 21, less a margin.
        let window = (2.0 * PULSE_COLUMN as f64 - PULSE_BLOCKS as f64 - 2.0 - 10.0) * tau;
        let prepared = dynamic::prepare(scene.clone())?;
        let dt = prepared.dt;
        let steps = (window / dt).floor() as u64;
        let first = format!("s{}", PULSE_COLUMN - 1);
        let last = format!("s{}", PULSE_COLUMN - 1 - PULSE_BLOCKS);
        let built0 = prepared.built;
        let i1 = built0.model_index[built0
            .ids
            .iter()
            .position(|s| *s == first)
            .context("top block")?];
        let i2 = built0.model_index[built0
            .ids
            .iter()
            .position(|s| *s == last)
            .context("block 21")?];
        let mut v1 = Vec::with_capacity(steps as usize + 1);
        let mut v2 = Vec::with_capacity(steps as usize + 1);
        let tr = trace(&scene, steps, |_, b| {
            // Half-step velocities v(n+½), downward positive: the scheme's own velocities.
            v1.push(-b.model.blocks.vel[i1][2]);
            v2.push(-b.model.blocks.vel[i2][2]);
        })?;
        let sigma = 3.0 * tau;
        let t0 = 0.5 * tr.dt;
        let w = (5.0 * sigma / tr.dt).ceil();
        let smooth_t0 = t0 - w * tr.dt;
        let travel = centroid(&gaussian_lowpass(&v2, tr.dt, sigma), smooth_t0, tr.dt)
            - centroid(&gaussian_lowpass(&v1, tr.dt, sigma), smooth_t0, tr.dt);
        sink.push(record(
            "travel_time",
            f,
            0,
            travel,
            exact,
            "centroid travel time block 1 → 21, s",
            tr.steps,
            tr.lumped_points,
            tr.wall_seconds,
            tr.dt,
        ));
    }
    Ok(out)
}

/// Case 6: the undamped elastic bounce and the free rotation of a 1×1×2 box.
pub fn energy(cfg: &AccuracyConfig) -> anyhow::Result<Vec<Record>> {
    let mut out = Vec::new();
    let mut sink = Sink {
        out: &mut out,
        print: cfg.print,
    };
    let (g, h_drop, kn, rho): (f64, f64, f64, f64) = (9.81, 0.01, 1e10, 2600.0);
    let m = rho;
    for &f in &cfg.dt_factors {
        // Bounce: fall h, half a period on the springs, then half the fall time back up. The
        // impulse of the first and last contact steps is off by k·v·(s − dt/2)²/2 (s: where
        // in its step the contact opens or closes), so the rebound error is C(s)·(ω·dt)² with
        // C depending on that phase: it is averaged over 8 drop heights that put the first
        // contact at phases j/8 of a step (leapfrog is exact in free fall: x_n = x0 − g·t_n²/2).
        let bounce = |h: f64| {
            let t_fall = (2.0 * h / g).sqrt();
            let t_contact = PI * (m / kn).sqrt();
            BlockOnBase {
                gap: h,
                joint: json!({"kn": kn, "ks": kn / 2.0, "friction_deg": 30.0}),
                control: json!({"duration": 1.5 * t_fall + t_contact, "dt_factor": f, "record_every": 100}),
                ..Default::default()
            }
            .value()
        };
        let dt = dynamic::prepare(scene_of(&bounce(h_drop))?)?.dt;
        let n0 = ((2.0 * h_drop / g).sqrt() / dt).round();
        let (mut err, mut ratio, mut steps, mut wall, mut lps) = (0.0, 0.0, 0u64, 0.0, 0usize);
        let phases = 8;
        for j in 0..phases {
            let t_hit = (n0 + j as f64 / phases as f64) * dt;
            let h = 0.5 * g * t_hit * t_hit;
            let (r, w) = run_value(&bounce(h))?;
            let b = block(&r, "b1")?;
            // In free flight: gap + v²/(2g) is the height of the apex above the contact plane.
            let rebound = h + b.displacement[2] + b.velocity[2] * b.velocity[2] / (2.0 * g);
            err += ((rebound - h) / h).abs() / phases as f64;
            ratio += rebound / h / phases as f64;
            steps += r.steps;
            wall += w;
            lps = r.diagnostics.lumped_points;
        }
        let mut rec = record(
            "bounce_rebound",
            f,
            0,
            ratio,
            1.0,
            "rebound / drop height, mean over 8 contact phases",
            steps / phases,
            lps,
            wall / phases as f64,
            dt,
        );
        rec.error = err;
        sink.push(rec);

        // Free rotation of a symmetric top.
        let w0 = [0.3, 0.0, 1.0];
        let v = json!({
            "version": 1, "gravity": [0, 0, 0],
            "materials": {"rock": {"density": rho}},
            "joints": {"default": {"kn": 1e10, "ks": 5e9, "friction_deg": 30}},
            "blocks": [{"id": "b1", "material": "rock", "box": {"center": [0, 0, 0], "size": [1, 1, 2]},
                        "angular_velocity": w0}],
            "control": {"duration": cfg.rotation_duration, "dt_factor": f, "record_every": 1000}
        });
        let (r, wall) = run_value(&v)?;
        let mass = rho * 2.0;
        let (i1, i3) = (mass * (1.0 + 4.0) / 12.0, mass * 2.0 / 12.0);
        let ib = nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(i1, i1, i3));
        let l0 = ib * nalgebra::Vector3::from(w0);
        let e0 = 0.5 * l0.dot(&nalgebra::Vector3::from(w0));
        let b = block(&r, "b1")?;
        let rm = *nalgebra::Rotation3::new(nalgebra::Vector3::from(b.rotation)).matrix();
        let wv = nalgebra::Vector3::from(b.angular_velocity);
        let l = rm * ib * rm.transpose() * wv;
        let e = 0.5 * l.dot(&wv);
        let axis = nalgebra::Unit::new_normalize(l0);
        let expect = nalgebra::Rotation3::from_axis_angle(&axis, l0.norm() / i1 * r.time)
            * nalgebra::Vector3::z();
        let got = rm * nalgebra::Vector3::z();
        let err = ((l - l0).norm() / l0.norm())
            .max(((e - e0) / e0).abs())
            .max((got - expect).norm());
        // Reported as measured = 1 + error against exact = 1 (a combined relative error).
        sink.push(record(
            "free_rotation",
            f,
            0,
            1.0 + err,
            1.0,
            "max(ΔL/L, ΔE/E, Δaxis), relative",
            r.steps,
            0,
            wall,
            r.dt,
        ));
    }
    Ok(out)
}

/// Regime of a rigid block by statics: toppling when tan θ exceeds the lever ratio (b/h for
/// the exact block, the support polygon's for the LP model), sliding when tan θ > tan φ.
fn regime_statics(theta_deg: f64, phi_deg: f64, lever: f64) -> &'static str {
    let t = theta_deg.to_radians().tan();
    if t > lever {
        "toppling"
    } else if t > phi_deg.to_radians().tan() {
        "sliding"
    } else {
        "stable"
    }
}

/// Regime of the elastic block with a continuous no-tension face (Winkler springs kn per unit
/// area) including the P-Δ effect of its own tilt: the weight line meets the base at
/// e(α) = (h/2)·(tan θ + α) from the centre; a face of width b and depth d under the normal
/// load N tilts by α = N·e/(kn·d·b³/12) while fully closed (e ≤ b/6) and by α = 2N/(kn·d·x²),
/// x = 3·(b/2 − e), once its heel opens. The fixed-point iteration from α = 0 increases
/// monotonically: it converges to the equilibrium if there is one, and otherwise carries e
/// past b/2 (no equilibrium: the block topples however finely the face is discretised).
pub fn elastic_face_regime(
    b: f64,
    h: f64,
    theta_deg: f64,
    phi_deg: f64,
    kn: f64,
    density: f64,
    g: f64,
) -> &'static str {
    let th = theta_deg.to_radians();
    let n = density * g * b * b * h * th.cos();
    let mut alpha = 0.0f64;
    for _ in 0..100_000 {
        let e = 0.5 * h * (th.tan() + alpha);
        if e >= 0.5 * b {
            return "toppling";
        }
        let next = if e <= b / 6.0 {
            n * e / (kn * b * b * b * b / 12.0)
        } else {
            let x = 3.0 * (0.5 * b - e);
            2.0 * n / (kn * b * x * x)
        };
        if (next - alpha).abs() <= 1e-13 * next.abs().max(1e-300) {
            return regime_statics(theta_deg, phi_deg, f64::INFINITY);
        }
        alpha = next;
    }
    "toppling"
}

/// Case 2: the 3DEC verification block's regimes for each lp_refine, with the 3DEC joint
/// stiffness (kn = ks = 1e7) and with stiff joints (1e9) that separate the effect of the LP
/// support polygon from that of the soft joint's own tilt.
pub fn itasca_regimes(cfg: &AccuracyConfig) -> anyhow::Result<(Vec<Record>, Vec<RegimeRow>)> {
    let mut out = Vec::new();
    let mut rows = Vec::new();
    let mut sink = Sink {
        out: &mut out,
        print: cfg.print,
    };
    let b = 10.0;
    let t_end = 4.0;
    let cases = [
        ("stable", 10.0, 40.1, 40.0),
        ("sliding", 5.0, 20.0, 40.0),
        ("toppling", 25.0, 40.0, 30.0),
    ];
    for kn in [1e7, 1e9] {
        for &r in &cfg.regime_refines {
            for (name, h, phi, theta) in cases {
                let value = |t: f64| {
                    BlockOnBase {
                        size: [b, b, h],
                        theta_deg: theta,
                        g: 10.0,
                        density: 2000.0,
                        joint: json!({"kn": kn, "ks": kn, "friction_deg": phi}),
                        lp_refine: r,
                        control: json!({"duration": t, "dt_factor": 0.1, "record_every": 50, "damping": {"contact": 0.2}}),
                        ..Default::default()
                    }
                    .value()
                };
                // Displacement at T/2 and T: sliding means accelerating down the slope (a
                // block kicked by the start-up that then decelerates is stable).
                let mut xs = vec![0.0];
                let (mut steps, mut wall) = (0u64, 0.0);
                let mut last = None;
                for k in 1..=2 {
                    let (res, w) = run_value(&value(t_end * k as f64 / 2.0))?;
                    xs.push(block(&res, "b1")?.displacement[0]);
                    steps += res.steps;
                    wall += w;
                    last = Some(res);
                }
                let res = last.context("regime run")?;
                let bl = block(&res, "b1")?;
                let rot = norm3(bl.rotation);
                let disp = bl.displacement[0];
                let accelerating = (xs[2] - xs[1]) > (xs[1] - xs[0]) + 1e-3;
                let run = if rot > 0.05 {
                    "toppling"
                } else if disp > 0.05 && accelerating {
                    "sliding"
                } else {
                    "stable"
                };
                let exact = regime_statics(theta, phi, b / h);
                let lever = (1.0 - 1.0 / (3.0 * 2f64.powi(r as i32))) * b / h;
                let lp = regime_statics(theta, phi, lever);
                let elastic = elastic_face_regime(b, h, theta, phi, kn, 2000.0, 10.0);
                let warning = res
                    .diagnostics
                    .warnings
                    .iter()
                    .find(|w| w.contains("lumped points"))
                    .map(|w| w.rsplit("; ").next().unwrap_or("").to_string())
                    .unwrap_or_default();
                let differs = if run == exact { 0.0 } else { 1.0 };
                let mut rec = record(
                    &format!("itasca_{name}_regime_kn{kn:e}"),
                    0.1,
                    r,
                    differs,
                    1.0,
                    "regime differs from the exact rigid block's (1) or not (0)",
                    steps,
                    res.diagnostics.lumped_points,
                    wall,
                    res.dt,
                );
                rec.error = differs;
                sink.push(rec);
                rows.push(RegimeRow {
                    case: name.to_string(),
                    kn,
                    h,
                    phi_deg: phi,
                    theta_deg: theta,
                    lp_refine: r,
                    exact: exact.to_string(),
                    lp_statics: lp.to_string(),
                    elastic_statics: elastic.to_string(),
                    run: run.to_string(),
                    rotation: rot,
                    displacement: disp,
                    outcome: format!("{}: {}", res.outcome.as_str(), res.stop_reason),
                    warning,
                });
            }
        }
    }
    Ok((out, rows))
}

/// Joint stiffness of the toppling trials, N/m³. Gravity is switched on at t = 0, so the
/// springs ring with an energy ~W²/(2·kn·A) that can throw a block standing just inside its
/// support over its toe: the threshold found dynamically sits below the static one by an
/// amount ∝ kn^-½ (0.4° at kn 1e9, 0.06° at 1e11, ≈0.03° at 1e12 for the 1 m cube with 4 LPs).
pub const TOPPLE_KN: f64 = 1e12;

/// One toppling trial: does a block of b/h on `theta_deg` topple within the trial duration?
/// Returns (toppled, steps, wall seconds, lumped points).
pub fn topple_trial(
    b_over_h: f64,
    theta_deg: f64,
    lp_refine: u32,
    duration: f64,
) -> anyhow::Result<(bool, u64, f64, usize)> {
    let (b, h) = (1.0, 1.0 / b_over_h);
    let v = BlockOnBase {
        size: [b, b, h],
        theta_deg,
        joint: json!({"kn": TOPPLE_KN, "ks": TOPPLE_KN / 2.0, "friction_deg": 80.0}),
        lp_refine,
        control: json!({"duration": duration, "dt_factor": 0.1, "record_every": 10}),
        ..Default::default()
    }
    .value();
    let scene = scene_of(&v)?;
    let m = 2600.0 * b * b * h;
    // Toppling turns potential energy into motion; a standing block keeps only its start-up
    // ringing, ~m·g·δ (δ ~ 1e-5 m here). 1e-3·m·g·h separates the two by orders of magnitude.
    let mut alarm = EnergyAlarm {
        threshold: 1e-3 * m * 9.81 * h,
        tripped: false,
        steps: 0,
    };
    let t0 = Instant::now();
    let res = run_scene(scene, Some(1), &mut alarm);
    let wall = t0.elapsed().as_secs_f64();
    let lps = 4 * 4usize.pow(lp_refine);
    match res {
        Ok(r) => {
            let rot = norm3(block(&r, "b1")?.rotation);
            Ok((
                alarm.tripped || rot > 0.1,
                r.steps,
                wall,
                r.diagnostics.lumped_points,
            ))
        }
        Err(RunError::Cancelled { step }) => Ok((true, step, wall, lps)),
        Err(e) => Err(e.into()),
    }
}

/// Case 3: the toppling threshold by bisection on the incline angle, per lp_refine.
pub fn toppling_threshold(
    cfg: &AccuracyConfig,
    b_over_h: f64,
) -> anyhow::Result<(Vec<Record>, Vec<ThresholdRow>)> {
    let mut out = Vec::new();
    let mut rows = Vec::new();
    let mut sink = Sink {
        out: &mut out,
        print: cfg.print,
    };
    let exact = b_over_h.atan().to_degrees();
    let name = format!("toppling_bh{b_over_h}");
    let mut previous: Option<f64> = None;
    for &r in &cfg.lp_refines {
        // Refining only adds LPs further out, so the threshold grows with r: the previous
        // one (less a margin) brackets it from below; the exact one (plus a margin) from above.
        let (mut lo, mut hi) = match previous {
            Some(p) => (p - 0.2, exact + 1.0),
            None => (0.5 * exact, exact + 3.0),
        };
        let (mut steps, mut wall, mut trials) = (0u64, 0.0, 0u32);
        let mut lps = 0;
        let mut trial = |th: f64| -> anyhow::Result<bool> {
            let (t, s, w, l) = topple_trial(b_over_h, th, r, cfg.topple_duration)?;
            steps += s;
            wall += w;
            trials += 1;
            lps = l;
            Ok(t)
        };
        anyhow::ensure!(!trial(lo)?, "{name}: the block topples already at {lo}°");
        anyhow::ensure!(trial(hi)?, "{name}: the block stands even at {hi}°");
        while hi - lo > cfg.topple_tolerance_deg {
            let mid = 0.5 * (lo + hi);
            if trial(mid)? {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        let found = 0.5 * (lo + hi);
        previous = Some(found);
        let lever = (1.0 - 1.0 / (3.0 * 2f64.powi(r as i32))) * b_over_h;
        sink.push(record(
            &name,
            0.1,
            r,
            found,
            exact,
            "toppling threshold, degrees",
            steps,
            lps,
            wall,
            0.0,
        ));
        rows.push(ThresholdRow {
            b_over_h,
            lp_refine: r,
            measured_deg: found,
            lp_statics_deg: lever.atan().to_degrees(),
            exact_deg: exact,
            error: ((found - exact) / exact).abs(),
            trials,
            wall_seconds: wall,
        });
    }
    Ok((out, rows))
}

/// The observed convergence order of every case: against dt_factor for the time-step cases,
/// against 2^-r for the toppling thresholds.
pub fn orders(records: &[Record]) -> Vec<OrderRow> {
    let mut out = Vec::new();
    for c in CASES {
        let recs: Vec<&Record> = records.iter().filter(|r| r.case == c.name).collect();
        if recs.is_empty() {
            continue;
        }
        let toppling = c.name.starts_with("toppling");
        let pts: Vec<(f64, f64)> = recs
            .iter()
            .map(|r| {
                (
                    if toppling {
                        2f64.powi(-(r.lp_refine as i32))
                    } else {
                        r.dt_factor
                    },
                    r.error,
                )
            })
            .collect();
        let ord = observed_order(&pts, 1e-11);
        let (expected, verdict) = match c.expect {
            Expect::Order(p) => (
                format!("{p}"),
                match ord {
                    Some(o) if (o - p).abs() <= 0.3 => "ok".to_string(),
                    Some(_) => "MISMATCH".to_string(),
                    None => "exact (round-off)".to_string(),
                },
            ),
            Expect::Plateau => ("none (dt-independent)".to_string(), "plateau".to_string()),
            Expect::Exact => (
                "none (exact for the scheme)".to_string(),
                "exact".to_string(),
            ),
        };
        out.push(OrderRow {
            case: c.name.to_string(),
            against: if toppling { "2^-r".into() } else { "dt".into() },
            expected,
            observed_order: ord,
            verdict,
        });
    }
    out
}

/// Runs the whole suite of `cfg`.
pub fn run_suite(cfg: &AccuracyConfig) -> anyhow::Result<Suite> {
    let t0 = Instant::now();
    let mut suite = Suite::default();
    suite.records.extend(sliding(cfg)?);
    suite.records.extend(vibration(cfg)?);
    suite.records.extend(column(cfg)?);
    suite.records.extend(energy(cfg)?);
    let (recs, regimes) = itasca_regimes(cfg)?;
    suite.records.extend(recs);
    suite.regimes = regimes;
    for bh in [0.5, 1.0] {
        let (recs, rows) = toppling_threshold(cfg, bh)?;
        suite.records.extend(recs);
        suite.thresholds.extend(rows);
    }
    suite.orders = orders(&suite.records);
    suite.topple_tolerance_deg = cfg.topple_tolerance_deg;
    suite.topple_duration = cfg.topple_duration;
    suite.wall_seconds = t0.elapsed().as_secs_f64();
    Ok(suite)
}

fn pass(e: f64) -> &'static str {
    if e <= 0.01 {
        "PASS"
    } else {
        "FAIL"
    }
}

/// docs/accuracy.md.
pub fn markdown(suite: &Suite) -> String {
    let mut s = String::new();
    s.push_str("# Accuracy: error against run time\n\n");
    s.push_str(&format!(
        "Generated by `slopedem bench accuracy` (slopedem {}, {} cores, suite wall time {:.1} s). Do not edit by hand: rerun the command after any solver change. Every reference value is computed in `crates/slopedem-bench/src/accuracy.rs` from the formula quoted here.\n\n",
        slopedem_solver::SOLVER_VERSION,
        cores(),
        suite.wall_seconds
    ));
    md_summary(&mut s, suite);
    md_orders(&mut s, suite);
    md_regimes(&mut s, suite);
    md_thresholds(&mut s, suite);
    md_cases(&mut s, suite);
    s.push_str(METHOD_NOTES);
    s
}

/// The summary table: every exact case at the default dt_factor 0.1.
fn md_summary(s: &mut String, suite: &Suite) {
    s.push_str("## Summary at the default dt_factor 0.1\n\n");
    let mut rows = Vec::new();
    for c in CASES.iter().filter(|c| c.exact_case) {
        if let Some(r) = suite
            .records
            .iter()
            .find(|r| r.case == c.name && r.dt_factor == 0.1 && r.lp_refine == 0)
        {
            rows.push(vec![
                format!("`{}`", c.name),
                r.quantity.clone(),
                sci(r.exact),
                sci(r.measured),
                format!("{:.2e}", r.error),
                pass(r.error).to_string(),
            ]);
        }
    }
    s.push_str(&md_table(
        &[
            "case",
            "quantity",
            "exact",
            "slopedem",
            "relative error",
            "within 1%",
        ],
        &rows,
    ));
    let fails = rows.iter().filter(|r| r[5] == "FAIL").count();
    s.push_str(&format!(
        "\n{} of {} exact cases are within 1% at dt_factor 0.1.\n\n",
        rows.len() - fails,
        rows.len()
    ));
}

/// The observed convergence order of every case.
fn md_orders(s: &mut String, suite: &Suite) {
    s.push_str("## Observed convergence order\n\n");
    let rows: Vec<Vec<String>> = suite
        .orders
        .iter()
        .map(|o| {
            vec![
                format!("`{}`", o.case),
                o.against.clone(),
                o.expected.clone(),
                o.observed_order
                    .map(|x| format!("{x:.2}"))
                    .unwrap_or_else(|| "—".into()),
                o.verdict.clone(),
            ]
        })
        .collect();
    s.push_str(&md_table(
        &["case", "against", "expected order", "observed", "verdict"],
        &rows,
    ));
    s.push_str("\nThe observed order is the least-squares slope of ln(error) against ln(dt_factor) (against ln 2^-r for the toppling thresholds) over the points above round-off (1e-11). `plateau` cases have an error that does not come from the time step (the elastic start-up of a sliding block, a static state); `exact` cases are exact for the scheme, so their error is round-off or the floor of the measurement.\n\n");
}

/// The 3DEC verification block: its regimes against lp_refine, and what changes them.
fn md_regimes(s: &mut String, suite: &Suite) {
    s.push_str("## 3DEC verification block: regimes and lumped points\n\n");
    s.push_str("Itasca's block: ρ 2000 kg/m³, g 10 m/s², 10 m wide and 10 m deep, on a fixed base, contact damping 0.2, 4 s; joints kn = ks = 10 MPa/m as in 3DEC's verification, and again with kn = ks = 1 GPa/m to separate the two effects below. Regimes: *exact* is the rigid block's statics (topples when tan θ > b/h, slides when tan θ > tan φ); *LP statics* is the rigid block carried on its lumped points, whose support polygon ends at (1 − 1/(3·2^r))·b/2 from the centre (topples when tan θ > (1 − 1/(3·2^r))·b/h); *elastic face* is the block on a continuous no-tension face of the given kn, with the P-Δ effect of its own tilt (see `elastic_face_regime`). slopedem's regime: toppling when the rotation exceeds 0.05 rad at 4 s, sliding when the block is more than 0.05 m down the slope and still accelerating (it moved further in the second 2 s than in the first), stable otherwise (a block the start-up kicked into motion that then decelerates is stable).\n\n");
    let rows: Vec<Vec<String>> = suite
        .regimes
        .iter()
        .map(|r| {
            vec![
                r.case.clone(),
                format!("{} m, φ {}°, θ {}°", r.h, r.phi_deg, r.theta_deg),
                sci(r.kn),
                r.lp_refine.to_string(),
                r.exact.clone(),
                r.lp_statics.clone(),
                r.elastic_statics.clone(),
                if r.run == r.exact {
                    r.run.clone()
                } else {
                    format!("**{}**", r.run)
                },
                format!("{:.4}", r.rotation),
                format!("{:.4}", r.displacement),
                if r.warning.is_empty() {
                    "—".into()
                } else {
                    r.warning.clone()
                },
            ]
        })
        .collect();
    s.push_str(&md_table(
        &[
            "case",
            "block",
            "kn = ks, N/m³",
            "lp_refine",
            "exact",
            "LP statics",
            "elastic face",
            "slopedem",
            "rotation, rad",
            "displacement, m",
            "set-up warning",
        ],
        &rows,
    ));
    s.push('\n');
    let kns: Vec<f64> = {
        let mut k: Vec<f64> = suite.regimes.iter().map(|r| r.kn).collect();
        k.dedup();
        k
    };
    for kn in kns {
        for case in ["stable", "sliding", "toppling"] {
            regime_note(s, suite, kn, case);
        }
    }
    s.push('\n');
}

/// The note on one (kn, case) row group of the regime table: where it changes regime, why,
/// and from which lp_refine on it has the exact one.
fn regime_note(s: &mut String, suite: &Suite, kn: f64, case: &str) {
    let rs: Vec<&RegimeRow> = suite
        .regimes
        .iter()
        .filter(|r| r.case == case && r.kn == kn)
        .collect();
    let bad: Vec<u32> = rs
        .iter()
        .filter(|r| r.run != r.exact)
        .map(|r| r.lp_refine)
        .collect();
    if rs.is_empty() {
        return;
    }
    if bad.is_empty() {
        s.push_str(&format!(
            "- kn {}: the `{case}` block has the exact regime at every lp_refine.\n",
            sci(kn)
        ));
        return;
    }
    let top = *bad.iter().max().unwrap_or(&0);
    let fixed = rs
        .iter()
        .filter(|r| r.run == r.exact && r.lp_refine > top)
        .map(|r| r.lp_refine)
        .min();
    let why_lp: Vec<u32> = rs
        .iter()
        .filter(|r| r.run != r.exact && r.lp_statics != r.exact)
        .map(|r| r.lp_refine)
        .collect();
    let why_el = rs
        .iter()
        .any(|r| r.run != r.exact && r.elastic_statics != r.exact);
    s.push_str(&format!(
        "- kn {}: the `{case}` block changes regime at lp_refine {:?}{}{}; {}.\n",
        sci(kn),
        bad,
        if why_lp.is_empty() { String::new() } else { format!(" (at {:?} the LP support polygon ends inside the weight line although the face does not)", why_lp) },
        if why_el { "; the elastic face with this kn has no equilibrium either (P-Δ: the soft joint's own tilt carries the weight line past the toe), so no lp_refine can give the rigid block's regime" } else { "" },
        match fixed {
            Some(f) => format!("lp_refine {f} and above give the exact regime"),
            None => "no lp_refine tried gives the exact regime".into(),
        }
    ));
}

/// The toppling threshold against lp_refine.
fn md_thresholds(s: &mut String, suite: &Suite) {
    s.push_str("## Toppling threshold against lp_refine\n\n");
    s.push_str(&format!("A b×b×h block (b = 1 m, kn {}, ks kn/2, φ 80° so that it cannot slide, no damping), the incline bisected between a standing and a toppling trial to {}°; a trial topples when its kinetic energy exceeds 1e-3·m·g·h within {} s. Exact: atan(b/h). The LP statics column is where the LP support polygon ends, atan((1 − 1/(3·2^r))·b/h): the error is O(2^-r). Gravity is switched on at t = 0, so the joint rings with an energy ~W²/(2·kn·A) that can throw a block standing just inside its support over its toe: the dynamic threshold sits below the static one by an amount ∝ kn^-½ (for the 1 m cube with 4 LPs: 0.4° at kn 1e9, 0.06° at 1e11, 0.02° at 1e12), hence the very stiff joint here; the gap between the bisection and LP statics columns is that bias, and it grows with lp_refine (the outer LPs carry smaller areas, so the toe is softer).\n\n", sci(TOPPLE_KN), suite.topple_tolerance_deg, suite.topple_duration));
    let rows: Vec<Vec<String>> = suite
        .thresholds
        .iter()
        .map(|t| {
            vec![
                format!("{}", t.b_over_h),
                t.lp_refine.to_string(),
                format!("{}", 4 * 4usize.pow(t.lp_refine)),
                format!("{:.3}", t.measured_deg),
                format!("{:.3}", t.lp_statics_deg),
                format!("{:.3}", t.exact_deg),
                format!("{:.2e}", t.error),
                t.trials.to_string(),
                format!("{:.2}", t.wall_seconds),
            ]
        })
        .collect();
    s.push_str(&md_table(
        &[
            "b/h",
            "lp_refine",
            "LPs",
            "bisection, °",
            "LP statics, °",
            "exact, °",
            "relative error",
            "trials",
            "wall, s",
        ],
        &rows,
    ));
    s.push('\n');
}

/// Every case and setting, one table per case.
fn md_cases(s: &mut String, suite: &Suite) {
    s.push_str("## Every case and setting\n\n");
    s.push_str("Error against run time: see [accuracy.svg](accuracy.svg) (one line per case; wall time of one run, or of one bisection for the toppling thresholds).\n\n");
    for c in CASES {
        let recs: Vec<&Record> = suite.records.iter().filter(|r| r.case == c.name).collect();
        if recs.is_empty() {
            continue;
        }
        s.push_str(&format!(
            "### `{}`\n\n{}. Reference: {}.\n\n",
            c.name, c.title, c.formula
        ));
        let rows: Vec<Vec<String>> = recs
            .iter()
            .map(|r| {
                vec![
                    format!("{}", r.dt_factor),
                    r.lp_refine.to_string(),
                    if r.dt > 0.0 {
                        format!("{:.3e}", r.dt)
                    } else {
                        "auto".into()
                    },
                    r.steps.to_string(),
                    r.lumped_points.to_string(),
                    format!("{:.10e}", r.measured),
                    format!("{:.10e}", r.exact),
                    format!("{:.3e}", r.error),
                    format!("{:.4}", r.wall_seconds),
                ]
            })
            .collect();
        s.push_str(&md_table(
            &[
                "dt_factor",
                "lp_refine",
                "dt, s",
                "steps",
                "LPs",
                "slopedem",
                "exact",
                "error",
                "wall, s",
            ],
            &rows,
        ));
        s.push('\n');
    }
}

const METHOD_NOTES: &str = "## How each value is measured\n\n\
- Time step: automatic, dt = dt_factor·π·critical_dt (the contract's rule), for every case; the toppling and regime runs use the default dt_factor 0.1.\n\
- Vibration: zero gravity and a bonded joint (cohesion = tensile strength = 1 GPa) keep the block linear; the initial velocity is one mode shape of the reference eigenproblem (amplitude 1 µm), so only that mode rings. The kinetic energy of a linear leapfrog mode is exactly A·ρⁿ + Re(B·ζⁿ) in the step n (ρ = |z|², ζ = z², z the scheme's root per step); a three-term linear recurrence fitted to the recorded energy (every step) gives z, hence the frequency arg(z)/dt and, with damping, the log decrement −ln|z|·2π/arg(z). The reference stiffness is assembled here from the contract's LP rule (LPs at the centroids of the triangles (C, Pi, Pi+1), springs kn·Ai, ks·Ai), not taken from the solver.\n\
- Static column: 20 unit cubes (ρ 2600, kn 1e10) under gravity with mass damping 0.05 for 0.3 s; the settlement is the block's centroid displacement, the joint stress the solver's contact force on the upper block along the normal over the contact area; the worst block and joint are reported.\n\
- Travel time: a column of 60 bonded unit cubes without gravity, the top block given 1 mm/s downward; the half-step velocities of block 1 (top) and block 21 are recorded until the reflection from the base could return to block 21. Each record is low-passed by the same Gaussian (σ = 3·sqrt(m/k)), which removes the cut-off-frequency ringing whose slow t^-3/2 decay otherwise biases a truncated centroid, and shifts both centroids alike; the travel time is the difference of the centroids Σt·v/Σv. For the lattice (and for leapfrog in time) the transfer per block is λ(s) with −d ln λ/ds = sqrt(m/k) at s = 0, so the centroid delay is exactly L/c per block: dispersion does not shift it, and neither does the time step.\n\
- Bounce: the block starts 10 mm above its base (contacts.max_gap above the gap), the run ends in free flight after the first rebound; the apex height is gap + v²/(2g), exact in free flight.\n\
- Free rotation: no contacts, dt = dt_factor·2π/|ω|; the solver's free-rotor step is exact for a symmetric top, so the error is round-off.\n\
- Sliding: the displacement along the slope at the run's final time t (= steps·dt) against the formula at that t. The error is set by the elastic start-up (gravity is switched on at t = 0 and the springs take a few periods to load), so it shrinks with stiffer joints, not with dt.\n";

/// docs/accuracy.svg: log–log error against wall time, one line per case.
pub fn svg(suite: &Suite, path: &Path) -> anyhow::Result<()> {
    use plotters::prelude::*;
    let floor = 1e-16;
    let mut lines: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for c in CASES {
        let mut pts: Vec<(f64, f64)> = suite
            .records
            .iter()
            .filter(|r| r.case == c.name && r.wall_seconds > 0.0)
            .map(|r| (r.wall_seconds, r.error.max(floor)))
            .collect();
        if pts.is_empty() {
            continue;
        }
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        lines.push((c.name.to_string(), pts));
    }
    let all: Vec<(f64, f64)> = lines.iter().flat_map(|l| l.1.iter().cloned()).collect();
    anyhow::ensure!(!all.is_empty(), "nothing to plot");
    let (xmin, xmax) = all
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let (ymin, ymax) = all
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
    let root = SVGBackend::new(path, (1100, 750)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "slopedem: relative error against wall time (dt_factor 0.2 → 0.01; lp_refine 0 → 4 for toppling)",
            ("sans-serif", 18),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d((xmin / 2.0..xmax * 2.0).log_scale(), (ymin / 10.0..ymax * 10.0).log_scale())
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    chart
        .configure_mesh()
        .x_desc("wall time per run (per bisection for toppling), s")
        .y_desc("relative error")
        .y_label_formatter(&|y| format!("{y:.0e}"))
        .x_label_formatter(&|x| format!("{x:.0e}"))
        .draw()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    for (i, (name, pts)) in lines.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(pts.iter().cloned(), color.stroke_width(2)))
            .map_err(|e| anyhow::anyhow!("{e}"))?
            .label(name.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
        chart
            .draw_series(pts.iter().map(|p| Circle::new(*p, 3, color.filled())))
            .map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 12))
        .draw()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    root.present().map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(())
}

/// `slopedem bench accuracy`: runs the suite, prints JSON lines, writes the report.
pub fn bench_accuracy(args: &super::AccuracyArgs) -> anyhow::Result<()> {
    let mut cfg = if args.quick {
        AccuracyConfig::reduced()
    } else {
        AccuracyConfig::full()
    };
    cfg.print = true;
    let suite = run_suite(&cfg)?;
    for o in &suite.orders {
        print_line(
            &json!({"case": o.case, "observed_order": o.observed_order, "against": o.against,
                           "expected": o.expected, "verdict": o.verdict}),
        );
    }
    std::fs::create_dir_all(&args.out_dir)?;
    let md = args.out_dir.join("accuracy.md");
    std::fs::write(&md, markdown(&suite)).with_context(|| format!("writing {}", md.display()))?;
    let svgp = args.out_dir.join("accuracy.svg");
    svg(&suite, &svgp)?;
    print_line(
        &json!({"bench": "accuracy", "wall_seconds": suite.wall_seconds, "cores": cores(),
                       "records": suite.records.len(), "markdown": md, "svg": svgp}),
    );
    Ok(())
}
