//! One dynamic run: set-up, time step, the driver of the step protocol with its records,
//! sliding flags, stop rules ([`super::stop`]: seed eq. 24, 25 and the strength-reduction
//! trial rule) and divergence guard, and the result document.
//!
//! [`drive`] is the only loop over steps in the analysis: it asks the
//! [`Simulation`] for a step at a time, looks at record and check steps, and leaves the order
//! of the passes to it.

use super::history::{HistoryPlan, HistoryRecorder};
use super::kinematics::KinematicsReport;
use super::stop::{RunEnd, SceneStop, StopRule};
use super::{Control, Observer, Progress, RunError, RunOptions};
use crate::dynamics::equilibrium::{EquilibriumOptions, StrengthRule};
use crate::dynamics::start_from_equilibrium;
use crate::dynamics::{frequency_bound, v3, Built, DivergenceGuard, Simulation, TimeStepBound};
use crate::result::{
    BlockResult, Diagnostics, EnergyRecord, HistoryRecord, JointReport, Outcome, ResultDoc,
    Settings,
};
use crate::scene::{Analysis, Initial, Scene};
use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::time::Instant;

/// How blocks are flagged sliding (reported in `diagnostics.settings.sliding_rule`).
pub const SLIDING_RULE: &str = "a free block is flagged sliding at a record step when, on at least one of its contact faces, every loaded lumped point (closed, |normal gap| above the contact's round-off floor) is at its Mohr-Coulomb limit, at least one is loaded, and the block's centroid moves at least half the slip speed of that face (the slider, not the block it slides on; neither while they do not move relative to each other); flags are re-evaluated at every record step";

/// Everything a finished dynamic run knows, for building results (also used by the FoS driver).
pub struct Run {
    /// The built model in its final state.
    pub built: Built,
    /// The time step.
    pub dt: f64,
    /// Energy records (empty when [`RunOptions::stream_energy`]: they went to the observer).
    pub energy: Vec<EnergyRecord>,
    /// First sliding step per block (scene order).
    pub first_sliding: Vec<Option<u64>>,
    /// How it ended.
    pub end: RunEnd,
    /// Peak kinetic energy, J.
    pub peak_kinetic: f64,
    /// Block histories by id (`control.history`; empty when streaming or none asked for).
    pub histories: BTreeMap<String, Vec<HistoryRecord>>,
}

/// A scene set up for its step loop: the model, its time step and what was found on the way.
pub struct Prepared {
    /// The scene without its block list (released once the polyhedra were built); what the
    /// run and its result document read (control, joints, contacts, label, slope form).
    pub scene: Scene,
    /// The model and its bookkeeping.
    pub built: Built,
    /// The frequency bound.
    pub bound: TimeStepBound,
    /// The time step, s.
    pub dt: f64,
    /// Set-up warnings (including the time-step ones).
    pub warnings: Vec<String>,
    /// Set-up wall time, s.
    pub setup_seconds: f64,
    /// The kinematic and limit-equilibrium check of a slope scene, made from the same
    /// assembly before set-up consumed it.
    pub kinematics: Option<KinematicsReport>,
}

/// Builds the model of `scene`, moves it to its static equilibrium when the run starts from
/// one (`control.initial`, [`Scene::initial`]) and chooses its time step (contract
/// "Control"). The scene's
/// block list is released once its polyhedra are built ([`crate::assembly::assemble`]); the
/// rest is kept in [`Prepared::scene`]. The kinematic check reads the assembly first
/// (the same blocks and contact faces), then set-up ([`crate::dynamics::build_model`])
/// consumes it.
///
/// Every stage stops early when the run is asked to stop ([`crate::interrupt`]); its output is
/// then not used: the check after it ends the run (cancelled, or over its wall time, at step 0).
pub fn prepare(scene: Scene) -> Result<Prepared, RunError> {
    prepare_observed(scene, &mut super::NoObserver)
}

/// [`prepare`], showing the assembled geometry to `observer` when it asks for it
/// ([`Observer::wants_geometry`]).
pub fn prepare_observed(
    mut scene: Scene,
    observer: &mut dyn Observer,
) -> Result<Prepared, RunError> {
    use crate::interrupt::check;
    let t0 = Instant::now();
    // Resolved while the block list is still there (a deformable block changes the default),
    // since assembling takes it out of the scene.
    scene.control.initial = Some(scene.initial());
    let assembly = crate::assembly::assemble(&mut scene);
    check(0)?;
    let assembly = assembly?;
    if let Some(crate::scene::HistorySpec {
        blocks: crate::scene::HistoryBlocks::List(ids),
        ..
    }) = &scene.control.history
    {
        // Generated slope blocks have ids only now; explicit ones were checked at validation.
        crate::scene::check_history_ids(ids, &assembly.ids)?;
    }
    if observer.wants_geometry() {
        observer.on_geometry(&crate::geometry::GeometryDoc::of(&assembly));
    }
    // The limit-equilibrium cross-check: always for the slope form, and for explicit blocks
    // when their factor of safety is searched.
    let kinematics = (assembly.slope.is_some() || scene.control.analysis == Analysis::Fos)
        .then(|| super::kinematics::report(&scene, &assembly))
        .flatten();
    check(0)?;
    let built = crate::dynamics::build_model(&scene, assembly, None);
    check(0)?;
    let mut built = built?;
    if scene.initial() == Initial::Equilibrium {
        // A factor-of-safety search treats joints as perfectly plastic (bonds lost only where
        // an LP opens), a dynamic run by the contract's peak-then-residual rule.
        let rule = match scene.control.analysis {
            Analysis::Fos => StrengthRule::LostOnOpen,
            Analysis::Dynamic => StrengthRule::LostOnSlipOrOpen,
        };
        let w = start_from_equilibrium(&mut built, &EquilibriumOptions::default(), rule);
        check(0)?;
        built.warnings.extend(w);
    }
    let mut p = choose_time_step(scene, built, t0)?;
    p.kinematics = kinematics;
    Ok(p)
}

/// The time step of a built scene (contract "Control"), with its warnings.
fn choose_time_step(scene: Scene, mut built: Built, t0: Instant) -> Result<Prepared, RunError> {
    let mut warnings = std::mem::take(&mut built.warnings);
    let bound = frequency_bound(&built.model, built.plan.rotation);
    let c = &scene.control;
    // Spin of free blocks counts as a frequency for accuracy (not stability).
    let spin = (0..built.model.blocks.n_free)
        .map(|i| v3::dot(built.model.blocks.omega[i], built.model.blocks.omega[i]).sqrt())
        .fold(0.0, f64::max);
    let dt = match c.dt {
        Some(dt) => {
            if let Some(crit) = bound.critical_dt {
                if dt > crit {
                    warnings.push(format!(
                        "control.dt = {dt:e} s is above the critical time step {crit:e} s (2/omega_max): expect the run to diverge"
                    ));
                }
            }
            dt
        }
        None => bounded_by_record(&scene, automatic_time_step(c, &bound, spin, &mut warnings)),
    };
    built.set_time_step(c.damping.mass, dt)?;
    Ok(Prepared {
        scene,
        built,
        bound,
        dt,
        warnings,
        setup_seconds: t0.elapsed().as_secs_f64(),
        kinematics: None,
    })
}

/// dt = dt_factor·π·critical_dt (= dt_factor·2π/ω_max, the seed paper's rule), bounded by
/// the fastest spin; duration/1000 when nothing is elastic or spinning.
fn automatic_time_step(
    c: &crate::scene::Control,
    bound: &TimeStepBound,
    spin: f64,
    warnings: &mut Vec<String>,
) -> f64 {
    let mut dt = f64::INFINITY;
    if let Some(crit) = bound.critical_dt {
        dt = c.dt_factor * std::f64::consts::PI * crit;
    }
    if spin > 0.0 {
        dt = dt.min(c.dt_factor * 2.0 * std::f64::consts::PI / spin);
    }
    if !dt.is_finite() {
        dt = c.duration / 1000.0;
        warnings.push(
            "nothing elastic and nothing spinning: dt = duration/1000 (leapfrog is exact under constant gravity)".into(),
        );
    }
    dt
}

/// The automatic step bounded by the base-motion record's sample spacing (contract 1.1 §3).
fn bounded_by_record(scene: &Scene, dt: f64) -> f64 {
    match scene.base_motion() {
        Some(b) if scene.control.dt.is_none() => dt.min(b.dt),
        _ => dt,
    }
}

/// Runs a dynamic analysis of `scene` (whose canonical hash is `scene_hash`): set-up, the
/// step loop under the scene's stop rule, the result document (with the slope's kinematic
/// check, when it has one).
pub(super) fn run_dynamic(
    scene: Scene,
    scene_hash: String,
    options: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<ResultDoc, RunError> {
    let t0 = Instant::now();
    let p = prepare_observed(scene, observer)?;
    check_history_budget(&p, options)?;
    let mut rule = SceneStop::new(p.scene.control.stop);
    let sim = Simulation::new(p.built, p.dt);
    let run = drive(&p.scene, sim, &mut rule, 0, options, observer, t0)?;
    let wall_seconds = t0.elapsed().as_secs_f64();
    let mut doc = result_document(
        &p.scene,
        scene_hash,
        run,
        &p.bound,
        p.warnings,
        p.setup_seconds,
        wall_seconds,
    );
    doc.kinematics = p.kinematics;
    Ok(doc)
}

/// Refuses a prepared scene whose `control.history` could store more records than
/// [`RunOptions::max_history_records`] (now that the time step, and so the step count, is
/// known).
pub(super) fn check_history_budget(p: &Prepared, options: &RunOptions) -> Result<(), RunError> {
    match HistoryPlan::of(&p.scene, &p.built)? {
        Some(plan) => {
            let n_steps = Budget::new(&p.scene, p.dt, options).n_steps;
            super::history::check_budget(&p.scene, &plan, n_steps, options.max_history_records)
        }
        None => Ok(()),
    }
}

/// Which steps a run looks at, and when it must end (contract "Control").
#[derive(Debug, Clone, Copy)]
struct Budget {
    /// The last step.
    n_steps: u64,
    /// Steps between energy records.
    record_every: u64,
    /// Steps between divergence checks.
    check_every: u64,
    /// Wall-clock limit, s.
    wall_limit: Option<f64>,
    /// No stop rule ends the run before this time, s: the end of the base-motion record.
    shaking_until: f64,
}

impl Budget {
    fn new(scene: &Scene, dt: f64, options: &RunOptions) -> Self {
        let c = &scene.control;
        Budget {
            n_steps: c
                .max_steps
                .min(((c.duration / dt) - 1e-9).ceil().max(1.0) as u64),
            record_every: c.record_every,
            check_every: c.record_every.min(DivergenceGuard::MAX_INTERVAL),
            wall_limit: match (options.max_wall_seconds, c.max_wall_seconds) {
                (Some(a), Some(b)) => Some(a.min(b)),
                (a, b) => a.or(b),
            },
            shaking_until: scene.base_motion().map_or(0.0, |b| b.duration()),
        }
    }

    /// Why a run that reached its last step without a stop ended.
    fn reason(&self, scene: &Scene, sim: &Simulation, can_stop: bool) -> String {
        let c = &scene.control;
        let (n, dt) = (self.n_steps, sim.dt());
        if n == c.max_steps && (n as f64) * dt < c.duration * (1.0 - 1e-12) {
            format!(
                "max_steps = {} reached at t = {:.6} s",
                c.max_steps,
                sim.time()
            )
        } else if !can_stop {
            format!("duration {} s reached (stop mode none)", c.duration)
        } else {
            format!(
                "duration {} s reached before the stop criterion was met",
                c.duration
            )
        }
    }
}

/// The energy records, sliding flags and peak kinetic energy of a run as it goes.
struct Recorder {
    trial: u32,
    /// Whether `energy` keeps the records (else they go to the observer only).
    keep: bool,
    energy: Vec<EnergyRecord>,
    /// Step of the last record.
    last_step: Option<u64>,
    flags: Vec<bool>,
    first_sliding: Vec<Option<u64>>,
    peak: f64,
    last_kinetic: f64,
    /// The block histories, when the scene asks for them.
    history: Option<HistoryRecorder>,
}

impl Recorder {
    fn new(sim: &Simulation, trial: u32, keep: bool, history: Option<HistoryPlan>) -> Self {
        let built = sim.built();
        Recorder {
            history: history.map(|plan| HistoryRecorder::new(plan, keep)),
            trial,
            keep,
            energy: Vec::new(),
            last_step: None,
            flags: vec![false; built.model.blocks.n_free],
            first_sliding: vec![None; built.ids.len()],
            peak: 0.0,
            last_kinetic: sim.initial_kinetic(),
        }
    }

    /// Notes the kinetic energy of a looked step, J.
    fn kinetic(&mut self, ek: f64) {
        self.peak = self.peak.max(if ek.is_finite() { ek } else { 0.0 });
        self.last_kinetic = if ek.is_finite() {
            ek
        } else {
            self.last_kinetic
        };
    }

    /// The energy record of a record step, with the slide-flag transitions since the last.
    fn record(&mut self, sim: &Simulation, ek: f64, observer: &mut dyn Observer) -> EnergyRecord {
        let (built, n) = (sim.built(), sim.step());
        let b = &built.model.blocks;
        let mut sliding_ek = 0.0;
        let mut count = 0u32;
        for (i, (&s, &ek)) in b.sliding[..b.n_free].iter().zip(&b.kinetic).enumerate() {
            if s {
                sliding_ek += ek;
                count += u32::from(built.model_index[built.scene_of(i)] == i);
            }
            if s != self.flags[i] {
                self.flags[i] = s;
                let scene_idx = built.scene_of(i);
                if built.model_index[scene_idx] != i {
                    // A deformable block's other points share its centroid point's flag.
                    continue;
                }
                if s && self.first_sliding[scene_idx].is_none() {
                    self.first_sliding[scene_idx] = Some(n);
                }
                observer.on_slide_flag(self.trial, n, scene_idx, &built.ids[scene_idx], s);
            }
        }
        let rec = EnergyRecord {
            step: n,
            time: sim.time(),
            kinetic: ek,
            kinetic_nonsliding: (ek - sliding_ek).max(0.0),
            sliding_blocks: count,
        };
        self.push(rec, observer);
        rec
    }

    /// Whether step `n` is a history step.
    fn history_due(&self, n: u64) -> bool {
        self.history.as_ref().is_some_and(|h| h.due(n))
    }

    /// Records the block histories at the simulation's step, when the scene asks for them.
    fn history(&mut self, sim: &Simulation, observer: &mut dyn Observer) {
        if let Some(h) = &mut self.history {
            h.record(sim, self.trial, observer);
        }
    }

    /// Hands a record to the observer, and keeps it unless streaming.
    fn push(&mut self, rec: EnergyRecord, observer: &mut dyn Observer) {
        observer.on_energy(self.trial, &rec);
        self.last_step = Some(rec.step);
        if self.keep {
            self.energy.push(rec);
        }
    }

    /// The run ended at the simulation's step: record there if a divergence between records
    /// stopped it, and hand everything over.
    fn finish(mut self, sim: Simulation, end: RunEnd, observer: &mut dyn Observer) -> Run {
        let n = sim.step();
        if self.last_step != Some(n) {
            let ek: f64 = sim.model().blocks.kinetic.iter().sum();
            if ek.is_finite() {
                let rec = EnergyRecord {
                    step: n,
                    time: sim.time(),
                    kinetic: ek,
                    kinetic_nonsliding: ek,
                    sliding_blocks: 0,
                };
                self.push(rec, observer);
            }
        }
        Run {
            dt: sim.dt(),
            built: sim.into_built(),
            energy: self.energy,
            first_sliding: self.first_sliding,
            end,
            peak_kinetic: self.peak,
            histories: self
                .history
                .map(HistoryRecorder::into_histories)
                .unwrap_or_default(),
        }
    }
}

/// Drives `sim` to its end under `rule`: records every `record_every` steps and at the first
/// and last step, a divergence check at least every [`DivergenceGuard::MAX_INTERVAL`] steps,
/// the observer told of records, flags (tagged `trial`) and every step, the wall-clock
/// limit. The step loop of every dynamic run, strength-reduction trial and timed benchmark.
pub fn drive(
    scene: &Scene,
    mut sim: Simulation,
    rule: &mut impl StopRule,
    trial: u32,
    options: &RunOptions,
    observer: &mut dyn Observer,
    t_start: Instant,
) -> Result<Run, RunError> {
    let budget = Budget::new(scene, sim.dt(), options);
    let mut guard = DivergenceGuard::new(&sim);
    let plan = HistoryPlan::of(scene, sim.built())?;
    let mut rec = Recorder::new(&sim, trial, !options.stream_energy, plan);
    loop {
        let n = sim.step();
        let last = n == budget.n_steps;
        let record = last || n.is_multiple_of(budget.record_every);
        let history = rec.history_due(n);
        let look = record || history || n.is_multiple_of(budget.check_every);
        let flow = sim.advance(look, |s| {
            let totals = s.totals();
            let ek = totals.kinetic;
            let mut end = guard.check(&totals).err().map(|d| RunEnd {
                outcome: Outcome::Diverged,
                stop_reason: d.reason(s),
                steps: n,
                failed: true,
                max_displacement: rule.displacement(),
            });
            rec.kinetic(ek);
            if record && end.is_none() {
                let r = rec.record(s, ek, observer);
                end = rule.at_record(s, &r, rec.peak, last);
                if s.time() < budget.shaking_until {
                    // The base still moves: rest now is not rest after the shaking.
                    end = None;
                }
            }
            if end.is_none() && last {
                end = Some(rule.out_of_steps(s, budget.reason(scene, s, rule.can_stop())));
            }
            if history || end.is_some() {
                // Every history step, and the step the run ends on (whatever ends it).
                rec.history(s, observer);
            }
            end.map_or(ControlFlow::Continue(()), ControlFlow::Break)
        });
        if let ControlFlow::Break(end) = flow {
            return Ok(rec.finish(sim, end, observer));
        }
        let n = sim.step();
        let progress = Progress {
            step: n,
            time: sim.time(),
            kinetic: rec.last_kinetic,
            trial,
            bracket: None,
        };
        if observer.on_step(&progress) == Control::Cancel {
            return Err(RunError::Cancelled { step: n });
        }
        if n.is_multiple_of(budget.check_every) {
            // The caller's probe: a search's trials run with observers that cannot cancel.
            crate::interrupt::check(n)?;
        }
        if let Some(limit) = budget.wall_limit {
            if n.is_multiple_of(budget.check_every) && t_start.elapsed().as_secs_f64() > limit {
                return Err(RunError::WallTimeExceeded {
                    limit_seconds: limit,
                    step: n,
                });
            }
        }
    }
}

fn finite_or_zero(v: [f64; 3], bad: &mut bool) -> [f64; 3] {
    if v.iter().all(|x| x.is_finite()) {
        v
    } else {
        *bad = true;
        [0.0; 3]
    }
}

/// The final state of every block (scene order), with a warning for any block whose state
/// became non-finite (reported as zeros).
fn block_results(run: &Run, warnings: &mut Vec<String>) -> Vec<BlockResult> {
    let built = &run.built;
    let b = &built.model.blocks;
    let mut blocks = Vec::with_capacity(built.ids.len());
    for (s, id) in built.ids.iter().enumerate() {
        let mi = built.model_index[s];
        if built.fixed[s] {
            blocks.push(BlockResult {
                id: id.clone(),
                fixed: true,
                sliding: false,
                first_sliding_step: None,
                displacement: [0.0; 3],
                rotation: [0.0; 3],
                velocity: [0.0; 3],
                angular_velocity: [0.0; 3],
                initial_displacement: built.start.as_ref().map(|_| [0.0; 3]),
                initial_rotation: built.start.as_ref().map(|_| [0.0; 3]),
                strain: None,
            });
            continue;
        }
        let mut bad = false;
        let p = super::history::pose(built, s, super::history::Velocities::Synchronised);
        let disp = finite_or_zero(p.displacement, &mut bad);
        let rotation = finite_or_zero(p.rotation, &mut bad);
        let velocity = finite_or_zero(p.velocity, &mut bad);
        let angular_velocity = finite_or_zero(p.angular_velocity, &mut bad);
        let strain = built.model.deformable.of_scene(s).map(|blk| {
            let e = blk.strain(b);
            if e.iter().all(|x| x.is_finite()) {
                e
            } else {
                bad = true;
                [0.0; 6]
            }
        });
        if bad {
            warnings.push(format!(
                "block \"{id}\": its state became non-finite; its displacement, rotation, velocities (and strain) are reported as zeros"
            ));
        }
        blocks.push(BlockResult {
            id: id.clone(),
            fixed: false,
            sliding: b.sliding[mi] && run.end.outcome != Outcome::Diverged,
            first_sliding_step: run.first_sliding[s],
            displacement: disp,
            rotation,
            velocity,
            angular_velocity,
            initial_displacement: built.start.as_ref().map(|st| st.displacement[mi]),
            initial_rotation: built.start.as_ref().map(|st| st.rotation[mi]),
            strain,
        });
    }
    blocks
}

/// The resolved joints: stiffness, strength, form and how many contacts use each.
fn joint_reports(scene: &Scene, built: &Built) -> BTreeMap<String, JointReport> {
    let mut joints = BTreeMap::new();
    for (j, name) in built.joint_names.iter().enumerate() {
        let spec = &scene.joints[name];
        let law = &built.joint_laws[j];
        joints.insert(
            name.clone(),
            JointReport {
                kn: law.kn,
                ks: law.ks,
                pi1: built.deformable_pi1[j].or(law.pi1),
                friction_deg: spec.friction_deg,
                cohesion: spec.cohesion,
                tensile_strength: spec.tensile_strength,
                stiffness_form: crate::joint::stiffness_form(spec).to_string(),
                contacts: built.joint_contacts[j],
            },
        );
    }
    joints
}

/// The settings the run used, every default resolved.
fn settings(scene: &Scene, scene_hash: String) -> Settings {
    let c = &scene.control;
    Settings {
        solver_version: crate::SOLVER_VERSION.to_string(),
        scene_hash,
        dt_automatic: c.dt.is_none(),
        dt_factor: c.dt_factor,
        lp_rule: serde_json::to_value(scene.contacts.lp_rule)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default(),
        lp_refine: scene.contacts.lp_refine,
        damping_mass: c.damping.mass,
        damping_contact: c.damping.contact,
        stop: c.stop.into(),
        record_every: c.record_every,
        rotation: c.rotation,
        sliding_rule: SLIDING_RULE.to_string(),
        initial: scene.initial().as_str().to_string(),
    }
}

/// Builds the result document of a finished run of `scene` (canonical hash `scene_hash`).
pub fn result_document(
    scene: &Scene,
    scene_hash: String,
    run: Run,
    bound: &TimeStepBound,
    mut warnings: Vec<String>,
    setup_seconds: f64,
    wall_seconds: f64,
) -> ResultDoc {
    let blocks = block_results(&run, &mut warnings);
    let joints = joint_reports(scene, &run.built);
    let (built, dt) = (&run.built, run.dt);
    let m = &built.model;
    let diagnostics = Diagnostics {
        contacts: m.n_contacts(),
        lumped_points: m.n_lps(),
        blocks: built.ids.len(),
        free_blocks: m.blocks.n_free,
        left_out: built.plan.left_out(),
        warnings,
        settings: settings(scene, scene_hash),
        omega_max: bound.omega_max,
        peak_kinetic: run.peak_kinetic,
        setup_seconds,
        generated: built.generated.clone(),
    };
    ResultDoc {
        label: scene.label.clone(),
        outcome: run.end.outcome,
        stop_reason: run.end.stop_reason,
        steps: run.end.steps,
        time: run.end.steps as f64 * dt,
        dt,
        critical_dt: bound.critical_dt,
        wall_seconds,
        energy: run.energy,
        histories: run.histories,
        blocks,
        joints,
        diagnostics,
        fos: None,
        initial: built.start.as_ref().map(|s| s.report.clone()),
        kinematics: None,
        loads: loads_report(scene, built),
        bolts: bolt_reports(scene, built),
        base_motion: built.model.loads.base.as_ref().map(|r| {
            let (pga, pgv, pgd) = r.peaks();
            crate::result::BaseMotionReport {
                duration: r.duration(),
                pga,
                pgv,
                pgd,
            }
        }),
    }
}

/// `loads` of the result: the water's uplift per joint, the seismic acceleration, the forces.
fn loads_report(scene: &Scene, built: &Built) -> Option<crate::result::LoadsReport> {
    let spec = scene.loads.as_ref()?;
    let m = &built.model;
    let water = spec.water.as_ref().map(|w| {
        let mut uplift: BTreeMap<String, f64> =
            built.joint_names.iter().map(|j| (j.clone(), 0.0)).collect();
        let wet = &m.loads.water;
        for (ci, u) in wet.uplift.iter().enumerate() {
            let j = &built.joint_names[m.contacts.joint[ci] as usize];
            *uplift.get_mut(j).expect("every joint listed") += u;
        }
        crate::result::WaterReport {
            unit_weight: w.unit_weight,
            wet_contacts: wet.wet,
            uplift,
        }
    });
    Some(crate::result::LoadsReport {
        water,
        seismic_acceleration: m.loads.seismic,
        forces: spec.forces.len(),
    })
}

/// `bolts[]` of the result: every bolt's state at the last step.
fn bolt_reports(scene: &Scene, built: &Built) -> Vec<crate::result::BoltReport> {
    let Some(spec) = scene.loads.as_ref() else {
        return Vec::new();
    };
    spec.bolts
        .iter()
        .zip(&built.model.loads.anchors.bolts)
        .map(|(s, b)| crate::result::BoltReport {
            id: s.id.clone(),
            axial_force: b.force,
            yielded: b.yielded,
            elongation: b.elongation,
            shear_force: b
                .dowel
                .as_ref()
                .map_or(0.0, |d| crate::dynamics::v3::dot(d.force, d.force).sqrt()),
        })
        .collect()
}
