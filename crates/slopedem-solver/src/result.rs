//! The result document (contract section 2), plus what slopedem adds so that an engineer can
//! see what was computed, with what settings, and how far to trust it.
//!
//! Every float in here is finite: the driver checks the state before it builds a result, and
//! [`ResultDoc::is_finite`] (on the typed fields, nothing serialised) is a last guard used by
//! tests and the service.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Stop criterion met, no block flagged sliding.
    Stable,
    /// Stop criterion met on the non-sliding blocks, some blocks flagged sliding.
    Sliding,
    /// Duration or max_steps reached first (or stop mode `none`).
    Unconverged,
    /// Numerical blow-up detected; `stop_reason` names the step and the block.
    Diverged,
}

impl Outcome {
    /// The contract's name of the outcome.
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Stable => "stable",
            Outcome::Sliding => "sliding",
            Outcome::Unconverged => "unconverged",
            Outcome::Diverged => "diverged",
        }
    }
}

/// One energy record (seed eq. 22–24).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EnergyRecord {
    /// Step number (0 is the initial state).
    pub step: u64,
    /// Simulated time, s.
    pub time: f64,
    /// Ek = Σ ½·m·|v|² + ½·ωᵀ·I·ω over the free blocks, J (velocities at the step, i.e. the
    /// mean of the two leapfrog half-step values).
    pub kinetic: f64,
    /// E'k = Ek − Ek of the blocks flagged sliding, J.
    pub kinetic_nonsliding: f64,
    /// Number of blocks flagged sliding.
    pub sliding_blocks: u32,
}

/// One block's state at one step (contract 1.1 §4, `control.history`), measured like
/// [`BlockResult`]: from the start state (the equilibrium start, when the run has one), the
/// velocities at the step itself.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HistoryRecord {
    /// Step index.
    pub step: u64,
    /// Simulated time, s.
    pub time: f64,
    /// Displacement of the centroid, m.
    pub displacement: [f64; 3],
    /// Rotation vector (axis × angle, rad) from the start orientation.
    pub rotation: [f64; 3],
    /// Velocity of the centroid, m/s.
    pub velocity: [f64; 3],
    /// Angular velocity, rad/s, world frame.
    pub angular_velocity: [f64; 3],
}

impl HistoryRecord {
    /// The twelve state values in the order of the CSV columns dx … wz.
    pub fn values(&self) -> [f64; 12] {
        let mut v = [0.0; 12];
        v[0..3].copy_from_slice(&self.displacement);
        v[3..6].copy_from_slice(&self.rotation);
        v[6..9].copy_from_slice(&self.velocity);
        v[9..12].copy_from_slice(&self.angular_velocity);
        v
    }

    /// The record with `values` in the order of [`HistoryRecord::values`].
    pub fn from_values(step: u64, time: f64, v: [f64; 12]) -> Self {
        HistoryRecord {
            step,
            time,
            displacement: [v[0], v[1], v[2]],
            rotation: [v[3], v[4], v[5]],
            velocity: [v[6], v[7], v[8]],
            angular_velocity: [v[9], v[10], v[11]],
        }
    }
}

/// Final state of one block.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlockResult {
    /// Block id.
    pub id: String,
    /// Whether the block is a fixed boundary.
    #[serde(default)]
    pub fixed: bool,
    /// Sliding flag at the last step.
    pub sliding: bool,
    /// First step at which the block was flagged sliding, if ever.
    pub first_sliding_step: Option<u64>,
    /// Displacement of the centroid, m.
    pub displacement: [f64; 3],
    /// Rotation vector (axis × angle, rad) from the initial orientation.
    pub rotation: [f64; 3],
    /// Velocity of the centroid, m/s.
    pub velocity: [f64; 3],
    /// Angular velocity, rad/s, world frame.
    pub angular_velocity: [f64; 3],
    /// Centroid displacement of the equilibrium start from the given geometry, m (contract
    /// 1.1 §1; present when the run started from `equilibrium`; `displacement` is measured
    /// from the equilibrium state). Zero for fixed and unsupported blocks.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial_displacement: Option<[f64; 3]>,
    /// Rotation vector (axis × angle, rad) of the equilibrium start from the given
    /// orientation; present with `initial_displacement`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial_rotation: Option<[f64; 3]>,
    /// Mean strain of a deformable block (contract 1.1 §7), world frame, [exx, eyy, ezz, eyz,
    /// exz, exy] (tensor components; positive in extension); absent for a rigid block.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub strain: Option<[f64; 6]>,
}

/// How the initial state was found (contract 1.1 §1, `control.initial: "equilibrium"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InitialReport {
    /// The linear solver: `"cholesky"` (sparse LLᵀ, faer) or `"pcg"` (block-Jacobi
    /// conjugate gradient); `"none"` when no system was solved (no supported free block, or
    /// the solve failed: see `error`; the run then starts as given).
    pub method: String,
    /// ‖K·u − f‖/‖f‖ of the linear system (0 when there is no load).
    pub residual: f64,
    /// Wall time of the solve and its corrections, s.
    pub seconds: f64,
    /// Largest equilibrium displacement of a block from the given geometry, |u| + |θ|·L
    /// (L the block's size), m.
    pub max_displacement: f64,
    /// Unknowns solved for (6 per supported free block).
    pub unknowns: usize,
    /// PCG iterations (0 for Cholesky).
    pub iterations: usize,
    /// Modified-Newton corrections that balanced the geometrically exact contact forces.
    pub corrections: usize,
    /// Largest out-of-balance force of a block at the start, relative to the largest block
    /// load.
    pub imbalance: f64,
    /// Elastic energy in the springs at the start, J.
    pub elastic_energy: f64,
    /// Free blocks that no chain of contacts ties to a fixed block: no static equilibrium,
    /// they start as given (a warning names them too).
    pub unsupported: Vec<String>,
    /// Whether every LP is within its strength at the start (the linear equilibrium went on
    /// to open the LPs it asked for tension they lack and to slip those beyond Mohr–Coulomb);
    /// false: the joints cannot carry the static loads (a block slides) and the run starts
    /// from the linear equilibrium.
    #[serde(default)]
    pub admissible: bool,
    /// LPs open at the start.
    #[serde(default)]
    pub open_lps: usize,
    /// LPs at their Mohr–Coulomb limit at the start.
    #[serde(default)]
    pub slipping_lps: usize,
    /// Rounds of the search for the admissible state (0: the linear state was admissible).
    #[serde(default)]
    pub rounds: usize,
    /// Free blocks the joints cannot hold (every LP open or slipping): the start balances
    /// them but for their acceleration along the directions their contacts leave free, so
    /// they start sliding without a transient.
    #[serde(default)]
    pub sliding_blocks: Vec<String>,
    /// Why no equilibrium was found (singular or ill-conditioned system), when it was not.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

impl InitialReport {
    fn is_finite(&self) -> bool {
        [
            self.residual,
            self.seconds,
            self.max_displacement,
            self.imbalance,
            self.elastic_energy,
        ]
        .iter()
        .all(|x| x.is_finite())
    }
}

/// Resolved stiffness of one joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointReport {
    /// Normal stiffness per unit area, N/m³.
    pub kn: f64,
    /// Shear stiffness per unit area, N/m³.
    pub ks: f64,
    /// π1 = E/(L·Kn) where defined (rock and infill forms), else null.
    pub pi1: Option<f64>,
    /// Friction angle, degrees.
    pub friction_deg: f64,
    /// Peak cohesion, Pa.
    pub cohesion: f64,
    /// Peak tensile strength, Pa.
    pub tensile_strength: f64,
    /// Which stiffness form the scene used: direct, wave, rock or infill.
    pub stiffness_form: String,
    /// Number of contact faces that use this joint.
    pub contacts: usize,
}

/// Counts, settings and warnings: how the run was set up and how far to trust it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Diagnostics {
    /// Number of contact faces.
    pub contacts: usize,
    /// Number of lumped points.
    pub lumped_points: usize,
    /// Number of blocks, and of free blocks.
    pub blocks: usize,
    /// Free (integrated) blocks.
    pub free_blocks: usize,
    /// What the step plan left out of the hot loop for this scene.
    pub left_out: Vec<String>,
    /// Things the engineer should read before signing.
    pub warnings: Vec<String>,
    /// Settings the run actually used (defaults resolved).
    pub settings: Settings,
    /// The upper bound ω_max of the highest natural frequency used for dt, rad/s.
    pub omega_max: f64,
    /// Largest |Ek − E_budget| style check: the peak kinetic energy seen, J.
    pub peak_kinetic: f64,
    /// Set-up time (geometry, contacts, LPs), s.
    pub setup_seconds: f64,
    /// Blocks generated from a slope form, when the scene used one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub generated: Option<crate::slope::GeneratedReport>,
}

/// The settings a run used, with every default resolved.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Settings {
    /// slopedem version.
    pub solver_version: String,
    /// SHA-256 of the scene's canonical JSON.
    pub scene_hash: String,
    /// Whether dt was automatic.
    pub dt_automatic: bool,
    /// dt_factor used for automatic dt.
    pub dt_factor: f64,
    /// Lumped-point rule.
    pub lp_rule: String,
    /// Lumped-point refinement.
    pub lp_refine: u32,
    /// Mass damping ζm.
    pub damping_mass: f64,
    /// Contact damping ζc.
    pub damping_contact: f64,
    /// Stop mode and its parameters.
    pub stop: StopSettings,
    /// Steps between records.
    pub record_every: u64,
    /// Rotation integrated or not.
    pub rotation: bool,
    /// The rule by which blocks are flagged sliding.
    pub sliding_rule: String,
    /// The start the run used: `"at_rest"` or `"equilibrium"` (control.initial, default
    /// resolved).
    #[serde(default)]
    pub initial: String,
}

/// `diagnostics.settings.stop`: the stop rule used, defaults resolved. Its fields are in
/// alphabetical order, so that it serialises to exactly the JSON object it always was.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct StopSettings {
    /// `relative_change` threshold (seed eq. 25).
    pub epsilon: f64,
    /// No stop before this step.
    pub min_steps: u64,
    /// Stop mode.
    pub mode: crate::scene::StopMode,
    /// `nonsliding_energy` threshold, share of the peak Ek (seed eq. 24).
    pub tolerance: f64,
}

impl From<crate::scene::Stop> for StopSettings {
    fn from(s: crate::scene::Stop) -> Self {
        StopSettings {
            epsilon: s.epsilon,
            min_steps: s.min_steps,
            mode: s.mode,
            tolerance: s.tolerance,
        }
    }
}

/// One strength-reduction trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FosTrial {
    /// Trial factor F.
    pub factor: f64,
    /// `stable` or `failed`.
    pub verdict: String,
    /// Steps run.
    pub steps: u64,
    /// Largest block displacement from the equilibrium state, m.
    pub max_displacement: f64,
    /// Wall time of the trial, s.
    pub wall_seconds: f64,
}

/// The factor of safety by strength reduction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FosReport {
    /// The factor of safety.
    pub factor: f64,
    /// [stable, failed] bracket.
    pub bracket: [f64; 2],
    /// Every trial in order.
    pub trials: Vec<FosTrial>,
    /// Blocks flagged or moved beyond `failure_displacement` in the trial the result's
    /// `energy` and `blocks` describe (the mechanism).
    pub mechanism: Vec<String>,
    /// The trial (1-based, as `?trial=N` of the energy route) that `energy`, `blocks` and
    /// `mechanism` describe, at a factor just above the reported one: the failed trial nearest
    /// above it in which a block moved beyond the threshold, when that is within one
    /// `tolerance` of the bracket's upper end, else the failed trial at the upper end, else (no
    /// trial failed) the most reduced stable one.
    #[serde(default)]
    pub shown_trial: u32,
}

/// The result document.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResultDoc {
    /// Scene label.
    pub label: String,
    /// How the run ended.
    pub outcome: Outcome,
    /// Why it stopped, in words.
    pub stop_reason: String,
    /// Steps taken.
    pub steps: u64,
    /// Simulated time reached, s.
    pub time: f64,
    /// Time step used, s.
    pub dt: f64,
    /// Stability limit of the step, 2/ω_max (reduced for contact damping), s; null when the
    /// scene has no contacts (nothing elastic, no limit).
    pub critical_dt: Option<f64>,
    /// Wall time of the run, s.
    pub wall_seconds: f64,
    /// Energy history.
    pub energy: Vec<EnergyRecord>,
    /// Final block states.
    pub blocks: Vec<BlockResult>,
    /// Resolved joints.
    pub joints: BTreeMap<String, JointReport>,
    /// Counts, settings, warnings.
    pub diagnostics: Diagnostics,
    /// Factor of safety, for `analysis: "fos"`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fos: Option<FosReport>,
    /// How the equilibrium start was found, when the run started from `equilibrium`
    /// (`diagnostics.settings.initial`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial: Option<InitialReport>,
    /// Kinematic (Markland) and limit-equilibrium (Hoek–Bray) check, for scenes in the slope
    /// form; the fields are described in [`crate::analysis::kinematics`] and docs/slope-form.md.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kinematics: Option<crate::analysis::kinematics::KinematicsReport>,
    /// The loads besides gravity that acted (contract 1.1 §2), when the scene has `loads`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loads: Option<LoadsReport>,
    /// Every bolt at the last step (contract 1.1 §2, `bolts[]`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub bolts: Vec<BoltReport>,
    /// The base-motion record's duration and peaks (contract 1.1 §3), when the scene has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base_motion: Option<BaseMotionReport>,
    /// Block histories by block id (contract 1.1 §4; `control.history`), of the run the
    /// result shows. Empty when the scene asks for none, and in the service, which stores
    /// them as they come and serves them from `/history` and `/frames`.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub histories: BTreeMap<String, Vec<HistoryRecord>>,
}

/// `base_motion` in the result: the record's duration and the peaks of the base's motion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BaseMotionReport {
    /// Duration of the record, s.
    pub duration: f64,
    /// Peak ground acceleration (magnitude), m/s².
    pub pga: f64,
    /// Peak ground velocity, m/s (the record integrated from rest).
    pub pgv: f64,
    /// Peak ground displacement, m.
    pub pgd: f64,
}

/// `loads` in the result: what the scene's loads came to on the model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoadsReport {
    /// Water pressure, when the scene has `loads.water`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub water: Option<WaterReport>,
    /// The seismic body acceleration |g|·(k_h·d + k_v·u), m/s², world frame (zero without
    /// `loads.seismic`).
    pub seismic_acceleration: [f64; 3],
    /// Number of applied point loads.
    pub forces: usize,
}

/// `loads.water` in the result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WaterReport {
    /// Unit weight of water, N/m³.
    pub unit_weight: f64,
    /// Contacts with a pore pressure.
    pub wet_contacts: usize,
    /// The uplift force Σ u·Ai on each joint, summed over its faces, N (every joint of the
    /// scene; 0 for a drained or dry one).
    pub uplift: BTreeMap<String, f64>,
}

/// One bolt at the last step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoltReport {
    /// The bolt's id.
    pub id: String,
    /// Axial force, N (≥ 0, at most the capacity).
    pub axial_force: f64,
    /// Whether the bar reached its capacity at some step.
    pub yielded: bool,
    /// Change of length since installation (the run's start), m.
    pub elongation: f64,
    /// Magnitude of the dowel's shear force, N (0 without a dowel).
    pub shear_force: f64,
}

impl ResultDoc {
    /// True when every number in the document is finite (no NaN or infinity ever leaves).
    /// Checked on the typed fields and the two free-form values (`generated`, `kinematics`),
    /// without serialising anything.
    pub fn is_finite(&self) -> bool {
        let top = [self.time, self.dt, self.wall_seconds]
            .into_iter()
            .chain(self.critical_dt)
            .all(f64::is_finite);
        top && self.energy.iter().all(EnergyRecord::is_finite)
            && self.blocks.iter().all(BlockResult::is_finite)
            && self.joints.values().all(JointReport::is_finite)
            && self.diagnostics.is_finite()
            && self.fos.as_ref().is_none_or(FosReport::is_finite)
            && self.initial.as_ref().is_none_or(InitialReport::is_finite)
            && crate::finite::all_finite(&self.kinematics)
    }
}

impl EnergyRecord {
    fn is_finite(&self) -> bool {
        [self.time, self.kinetic, self.kinetic_nonsliding]
            .iter()
            .all(|x| x.is_finite())
    }
}

impl BlockResult {
    fn is_finite(&self) -> bool {
        self.displacement
            .iter()
            .chain(&self.rotation)
            .chain(&self.velocity)
            .chain(&self.angular_velocity)
            .chain(self.initial_displacement.iter().flatten())
            .chain(self.initial_rotation.iter().flatten())
            .chain(self.strain.iter().flatten())
            .all(|x| x.is_finite())
    }
}

impl JointReport {
    fn is_finite(&self) -> bool {
        [
            self.kn,
            self.ks,
            self.friction_deg,
            self.cohesion,
            self.tensile_strength,
        ]
        .into_iter()
        .chain(self.pi1)
        .all(f64::is_finite)
    }
}

impl Diagnostics {
    fn is_finite(&self) -> bool {
        let s = &self.settings;
        [
            s.dt_factor,
            s.damping_mass,
            s.damping_contact,
            s.stop.epsilon,
            s.stop.tolerance,
            self.omega_max,
            self.peak_kinetic,
            self.setup_seconds,
        ]
        .iter()
        .all(|x| x.is_finite())
            && crate::finite::all_finite(&self.generated)
    }
}

impl FosReport {
    fn is_finite(&self) -> bool {
        let trial = |t: &FosTrial| {
            [t.factor, t.max_displacement, t.wall_seconds]
                .iter()
                .all(|x| x.is_finite())
        };
        self.factor.is_finite()
            && self.bracket.iter().all(|x| x.is_finite())
            && self.trials.iter().all(trial)
    }
}
