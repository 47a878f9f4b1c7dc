//! Factor of safety by strength reduction (`control.analysis: "fos"`).
//!
//! 1. Equilibrium at full strength: the scene is run until it is at rest by the trials' rule
//!    below (F = 1), with every bond kept through the settling transient.
//! 2. Trials: from that equilibrium state, every joint's cohesion, tensile strength and tan φ
//!    are divided by a trial factor F and the run goes on until it is stable (Ek below the
//!    stop tolerance × its peak, no block moved more than `failure_displacement`, and blocks
//!    flagged at their strength limit staying put over a confirmation window) or has failed
//!    (a block moved beyond it, or it did not settle within the step budget).
//! 3. The factor is bracketed between `min` and `max` and the bracket narrowed until it is
//!    narrower than `tolerance`; each round evaluates as many interior factors as the pool has
//!    threads, in parallel (each trial is itself deterministic, so the search is too).
//!
//! Trials treat joints as perfectly plastic Mohr–Coulomb: cohesion is kept through slip and
//! lost only where an LP opens. That is the assumption of limit equilibrium (the peak strength
//! is mobilised along the whole surface at once); with the contract's peak-then-residual rule
//! the least-loaded lumped points fail first and the factor measures progressive failure
//! instead. The dynamic analysis keeps the contract's rule.

use super::dynamic::{drive, prepare_observed, result_document, Prepared, Run};
use super::stop::{displacement, RestScale, TrialStop};
use super::{Control, HistoryFrame, Observer, Progress, RunError, RunOptions};
use crate::dynamics::{Built, Simulation, StrengthLoss};
use crate::result::{EnergyRecord, FosReport, FosTrial, HistoryRecord, Outcome, ResultDoc};
use crate::scene::{FosSpec, Scene, StopMode};
use rayon::prelude::*;
use std::time::Instant;

/// Interior factors each round of the search evaluates (in parallel, as far as the pool
/// has threads): fixed, so the search does not depend on the thread count. Each round
/// narrows the bracket 4-fold.
pub const FOS_ROUND_WIDTH: usize = 3;

/// Mass damping used by the search when the scene has none (dynamic relaxation needs some).
pub const FOS_DEFAULT_MASS_DAMPING: f64 = 0.5;

/// Buffers what one trial tells its observer, to be replayed in trial order.
#[derive(Default)]
struct Recorded {
    energy: Vec<(u32, EnergyRecord)>,
    flags: Vec<(u32, u64, usize, String, bool)>,
    /// The trial's recorded blocks (scene indices, ids, fixed: the same at every step).
    history_blocks: (Vec<usize>, Vec<String>, Vec<bool>),
    /// Each history step's records.
    history: Vec<(u32, Vec<HistoryRecord>)>,
}

impl Observer for Recorded {
    fn on_energy(&mut self, trial: u32, record: &EnergyRecord) {
        self.energy.push((trial, *record));
    }
    fn on_slide_flag(&mut self, trial: u32, step: u64, block: usize, id: &str, sliding: bool) {
        self.flags
            .push((trial, step, block, id.to_string(), sliding));
    }
    fn on_history(&mut self, frame: &HistoryFrame<'_>) {
        if self.history.is_empty() {
            self.history_blocks = (
                frame.blocks.to_vec(),
                frame.ids.to_vec(),
                frame.fixed.to_vec(),
            );
        }
        self.history.push((frame.trial, frame.records.to_vec()));
    }
}

impl Recorded {
    fn replay(self, to: &mut dyn Observer) {
        for (t, r) in &self.energy {
            to.on_energy(*t, r);
        }
        for (t, s, b, id, f) in &self.flags {
            to.on_slide_flag(*t, *s, *b, id, *f);
        }
        let (blocks, ids, fixed) = &self.history_blocks;
        for (trial, records) in &self.history {
            to.on_history(&HistoryFrame {
                trial: *trial,
                blocks,
                ids,
                fixed,
                records,
            });
        }
    }
}

/// A trial's observer when the run streams its energy ([`RunOptions::stream_energy`]): the
/// caller's observer, shared by the round's parallel trials, sees every record and flag as the
/// trial makes it (nothing is buffered) and every [`FORWARD_EVERY`]th step, where it can stop
/// the trial. Calls of different trials interleave; each trial's own stay in order.
struct Forward<'a, 'o, 'd>(&'a std::sync::Mutex<&'o mut (dyn Observer + 'd)>);

/// Steps between a streaming trial's calls of the caller's `on_step`.
const FORWARD_EVERY: u64 = 64;

impl Forward<'_, '_, '_> {
    fn with<T>(&self, f: impl FnOnce(&mut dyn Observer) -> T) -> T {
        let mut o = self.0.lock().unwrap_or_else(|e| e.into_inner());
        f(&mut **o)
    }
}

impl Observer for Forward<'_, '_, '_> {
    fn on_energy(&mut self, trial: u32, record: &EnergyRecord) {
        self.with(|o| o.on_energy(trial, record));
    }
    fn on_slide_flag(&mut self, trial: u32, step: u64, block: usize, id: &str, sliding: bool) {
        self.with(|o| o.on_slide_flag(trial, step, block, id, sliding));
    }
    fn on_history(&mut self, frame: &HistoryFrame<'_>) {
        self.with(|o| o.on_history(frame));
    }
    fn on_step(&mut self, progress: &Progress) -> Control {
        if progress.step.is_multiple_of(FORWARD_EVERY) {
            self.with(|o| o.on_step(progress))
        } else {
            Control::Continue
        }
    }
}

struct TrialResult {
    index: u32,
    run: Run,
    summary: FosTrial,
    recorded: Recorded,
}

/// Runs the strength-reduction search of `scene` (canonical hash `scene_hash`) and returns
/// the result document with `fos` (and the slope's kinematic check, when it has one).
pub(super) fn run_fos(
    scene: Scene,
    scene_hash: String,
    options: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<ResultDoc, RunError> {
    let t0 = Instant::now();
    let spec = scene.control.fos.unwrap_or_default();
    let (scene, mut warnings) = search_scene(scene);
    let prepared = prepare_observed(scene, observer)?;
    super::dynamic::check_history_budget(&prepared, options)?;
    let Prepared {
        scene,
        mut built,
        bound,
        dt,
        warnings: setup_warnings,
        setup_seconds,
        kinematics,
    } = prepared;
    built.plan.strength_loss = StrengthLoss::Never;
    warnings.extend(setup_warnings);
    let start_displacement = built.start.as_ref().map(|st| st.report.max_displacement);
    if let Some(st) = &built.start {
        let d = st.report.max_displacement;
        if d > spec.failure_displacement {
            warnings.push(format!(
                "fos: the elastic displacement of the equilibrium start, {d:.3e} m, exceeds fos.failure_displacement {} m: joints this soft settle further than the failure threshold, so the factor cannot be trusted; raise failure_displacement above the elastic displacement",
                spec.failure_displacement
            ));
        }
    }
    let sim = Simulation::new(built, dt);
    let trials = equilibrium(sim, &scene, &spec, options, observer, t0, &mut warnings)?;
    let mut search = search(&trials, &scene, &spec, options, observer, &mut warnings)?;
    let factor = search.factor(&spec);
    elastic_failure_warning(&search, &spec, start_displacement, &mut warnings);
    let (shown_trial, shown) = search.shown(&spec);
    let mechanism = mechanism(&shown.built, &trials.reference, spec.failure_displacement);
    let wall = t0.elapsed().as_secs_f64();
    let mut doc = result_document(
        &scene,
        scene_hash,
        shown,
        &bound,
        warnings,
        setup_seconds,
        wall,
    );
    doc.kinematics = kinematics;
    doc.fos = Some(FosReport {
        factor,
        bracket: [search.lo, search.hi],
        trials: search.trials,
        mechanism,
        shown_trial,
    });
    Ok(doc)
}

/// Share of `failure_displacement` above which the equilibrium start's elastic displacement
/// makes a factor suspect (`elastic_failure_warning`).
pub const ELASTIC_SHARE: f64 = 0.1;

/// Share of `failure_displacement` that the stable trial just below the factor may have moved
/// before `elastic_failure_warning` calls the factor suspect.
pub const PREFAILURE_SHARE: f64 = 0.5;

/// Warns when the trials fail by the joints' elastic–plastic displacement rather than by a
/// mechanism: the equilibrium start settled more than [`ELASTIC_SHARE`] of
/// `failure_displacement` at full strength, and the stable trial at the bracket's lower end
/// (a failed trial above it) already moved more than [`PREFAILURE_SHARE`] of it. Near the
/// factor the joints yield progressively and the displacement of a trial that still stands
/// grows to a multiple of the elastic one (about 14 times for the Hoek–Bray wedge), so on
/// joints this soft a trial below the factor can cross the threshold without a mechanism and
/// the factor comes out low (issue 12: a cell that cannot be right says so).
fn elastic_failure_warning(
    search: &Search,
    spec: &FosSpec,
    start_displacement: Option<f64>,
    warnings: &mut Vec<String>,
) {
    let Some(d0) = start_displacement else {
        return;
    };
    if !(search.lo_known && search.hi_known) || d0 <= ELASTIC_SHARE * spec.failure_displacement {
        return;
    }
    let below = search
        .trials
        .iter()
        .filter(|t| t.verdict == "stable" && t.factor == search.lo)
        .map(|t| t.max_displacement)
        .fold(0.0, f64::max);
    if below > PREFAILURE_SHARE * spec.failure_displacement {
        warnings.push(format!(
            "fos: the joints are soft for fos.failure_displacement {} m: the equilibrium start settled {d0:.3e} m (more than {ELASTIC_SHARE} of it) and the stable trial at F = {} already moved {below:.3e} m (more than {PREFAILURE_SHARE} of it), so trials can fail by the joints' elastic–plastic displacement rather than by a mechanism; the factor may be low and cannot be trusted; raise failure_displacement well above the elastic displacement",
            spec.failure_displacement, search.lo
        ));
    }
}

/// The scene as the search runs it: judged by the non-sliding energy, with mass damping
/// [`FOS_DEFAULT_MASS_DAMPING`] when it has no damping (with a warning).
fn search_scene(mut sc: Scene) -> (Scene, Vec<String>) {
    let mut warnings = Vec::new();
    if sc.control.damping.mass == 0.0 && sc.control.damping.contact == 0.0 {
        sc.control.damping.mass = FOS_DEFAULT_MASS_DAMPING;
        warnings.push(format!(
            "fos: the scene has no damping; the search uses mass damping {FOS_DEFAULT_MASS_DAMPING} of critical to reach equilibrium"
        ));
    }
    sc.control.stop.mode = StopMode::NonslidingEnergy;
    (sc, warnings)
}

/// What the search keeps to re-run trials: the equilibrium state and its full strengths.
struct Trials {
    /// The model at equilibrium, bonds breaking only where an LP opens.
    base: Built,
    /// Time step, s.
    dt: f64,
    /// tan φ per contact at full strength.
    tan_phi0: Vec<f64>,
    /// Cohesion per LP at full strength, Pa·m² (N).
    cohesion0: Vec<f64>,
    /// Tensile strength per LP at full strength, N.
    tension0: Vec<f64>,
    /// Free-block positions at equilibrium (model order), m.
    reference: Vec<[f64; 3]>,
    /// The energy scales of rest.
    scale: RestScale,
}

/// Stage 1, equilibrium at full strength, judged like a trial at F = 1 (the kinetic energy of every
/// block, flagged or not, must die out): with E'k alone a scene whose only free block is
/// flagged while it settles would count as at rest at once.
fn equilibrium(
    sim: Simulation,
    scene: &Scene,
    spec: &FosSpec,
    options: &RunOptions,
    observer: &mut dyn Observer,
    t0: Instant,
    warnings: &mut Vec<String>,
) -> Result<Trials, RunError> {
    let dt = sim.dt();
    let b = &sim.model().blocks;
    let start: Vec<[f64; 3]> = b.pos[..b.n_free].to_vec();
    let scale = RestScale::of(sim.built());
    let mut rule = TrialStop::new(spec.failure_displacement, start, &scene.control.stop, scale);
    // A scene that fails at full strength (F < 1) must not carry the stage's motion into the
    // trials, which measure displacement from their start: they start from the stage's start.
    let before = sim.built().clone();
    let eq = drive(scene, sim, &mut rule, 0, options, observer, t0)?;
    let mut base = if eq.end.outcome == Outcome::Stable {
        eq.built
    } else {
        warnings.push(format!(
            "fos: at full strength the scene did not come to rest ({}: {}); the trials start from the state before that stage",
            eq.end.outcome.as_str(),
            eq.end.stop_reason
        ));
        before
    };
    base.plan.strength_loss = StrengthLoss::Open;
    let n_free = base.model.blocks.n_free;
    Ok(Trials {
        tan_phi0: base.model.contacts.tan_phi.clone(),
        cohesion0: base.model.lps.cohesion.clone(),
        tension0: base.model.lps.tension.clone(),
        reference: base.model.blocks.pos[..n_free].to_vec(),
        scale,
        dt,
        base,
    })
}

impl Trials {
    /// Stage 2, one trial: every joint's c, t and tan φ divided by `factor`, run from equilibrium.
    fn run(
        &self,
        scene: &Scene,
        spec: &FosSpec,
        factor: f64,
        index: u32,
        options: &RunOptions,
        forward: Option<&mut Forward<'_, '_, '_>>,
    ) -> Result<TrialResult, RunError> {
        let t = Instant::now();
        let mut b = self.base.clone();
        for (x, x0) in b.model.contacts.tan_phi.iter_mut().zip(&self.tan_phi0) {
            *x = x0 / factor;
        }
        for (x, x0) in b.model.lps.cohesion.iter_mut().zip(&self.cohesion0) {
            *x = x0 / factor;
        }
        for (x, x0) in b.model.lps.tension.iter_mut().zip(&self.tension0) {
            *x = x0 / factor;
        }
        let reference = self.reference.clone();
        let mut rule = TrialStop::new(
            spec.failure_displacement,
            reference,
            &scene.control.stop,
            self.scale,
        );
        let mut recorded = Recorded::default();
        let sim = Simulation::new(b, self.dt);
        let observer: &mut dyn Observer = match forward {
            Some(f) => f,
            None => &mut recorded,
        };
        let run = drive(scene, sim, &mut rule, index, options, observer, t)?;
        let summary = FosTrial {
            factor,
            verdict: if run.end.failed { "failed" } else { "stable" }.to_string(),
            steps: run.end.steps,
            max_displacement: run.end.max_displacement,
            wall_seconds: t.elapsed().as_secs_f64(),
        };
        Ok(TrialResult {
            index,
            run,
            summary,
            recorded,
        })
    }
}

/// The state of the bracketing search.
struct Search {
    /// Every trial in order.
    trials: Vec<FosTrial>,
    /// Largest stable factor so far (or `fos.min`).
    lo: f64,
    /// Smallest failed factor so far (or `fos.max`).
    hi: f64,
    lo_known: bool,
    hi_known: bool,
    /// The failed trial at the bracket's upper end (None when that trial is `moved_run`).
    hi_run: Option<(u32, Run)>,
    /// The failed trial with the smallest factor in which a block moved beyond the threshold
    /// (the developed mechanism: a trial barely above the factor may only creep).
    moved_run: Option<(f64, u32, Run)>,
    /// The stable trial at the bracket's lower end.
    lo_run: Option<(u32, Run)>,
}

/// Stage 3: brackets the factor between `fos.min` and `fos.max` and narrows the bracket, each
/// round evaluating [`FOS_ROUND_WIDTH`] interior factors in parallel.
fn search(
    trials: &Trials,
    scene: &Scene,
    spec: &FosSpec,
    options: &RunOptions,
    observer: &mut dyn Observer,
    warnings: &mut Vec<String>,
) -> Result<Search, RunError> {
    // A fixed schedule (not the pool's width), so trials, brackets and the factor are the
    // same for any thread count; the round's trials run in parallel.
    let width = FOS_ROUND_WIDTH;
    let mut s = Search::new(spec);
    let mut next_index = 1u32;
    // Round 0 evaluates the two ends; later rounds `width` interior points.
    let mut candidates = vec![spec.min, spec.max];
    loop {
        if s.trials.len() as u32 + candidates.len() as u32 > spec.max_trials {
            let room = spec.max_trials.saturating_sub(s.trials.len() as u32) as usize;
            candidates.truncate(room);
        }
        if candidates.is_empty() {
            warnings.push(format!(
                "fos: max_trials = {} reached before the bracket met the tolerance",
                spec.max_trials
            ));
            break;
        }
        let progress = Progress {
            step: 0,
            time: 0.0,
            kinetic: 0.0,
            trial: next_index,
            bracket: Some([s.lo, s.hi]),
        };
        if observer.on_step(&progress) == Control::Cancel {
            return Err(RunError::Cancelled { step: 0 });
        }
        let indexed: Vec<(f64, u32)> = candidates
            .iter()
            .enumerate()
            .map(|(k, &f)| (f, next_index + k as u32))
            .collect();
        next_index += candidates.len() as u32;
        // Streaming: the trials tell the caller's observer as they go; else each trial's calls
        // are recorded and replayed in trial order (deterministic for any thread count).
        let shared = std::sync::Mutex::new(&mut *observer);
        let results: Vec<Result<TrialResult, RunError>> = indexed
            .par_iter()
            .map(|&(f, i)| {
                let mut forward = Forward(&shared);
                let forward = options.stream_energy.then_some(&mut forward);
                trials.run(scene, spec, f, i, options, forward)
            })
            .collect();
        let round = results.into_iter().collect::<Result<Vec<_>, _>>()?;
        for r in round {
            s.absorb(r, spec, observer);
        }
        if s.done(spec, warnings) {
            break;
        }
        candidates = (1..=width)
            .map(|k| s.lo + (s.hi - s.lo) * k as f64 / (width + 1) as f64)
            .collect();
    }
    Ok(s)
}

impl Search {
    fn new(spec: &FosSpec) -> Self {
        Search {
            trials: Vec::new(),
            lo: spec.min,
            hi: spec.max,
            lo_known: false,
            hi_known: false,
            hi_run: None,
            moved_run: None,
            lo_run: None,
        }
    }

    /// Takes a finished trial into the bracket (its observer calls replayed in trial order).
    fn absorb(&mut self, r: TrialResult, spec: &FosSpec, observer: &mut dyn Observer) {
        let TrialResult {
            index,
            run,
            summary,
            recorded,
        } = r;
        recorded.replay(observer);
        let f = summary.factor;
        if !run.end.failed {
            if f >= self.lo || !self.lo_known {
                self.lo = f;
                self.lo_known = true;
                self.lo_run = Some((index, run));
            }
        } else {
            let moved = run.end.max_displacement > spec.failure_displacement;
            let closest = f <= self.hi || !self.hi_known;
            if closest {
                self.hi = f;
                self.hi_known = true;
            }
            if moved && self.moved_run.as_ref().is_none_or(|(m, _, _)| f < *m) {
                self.moved_run = Some((f, index, run));
                if closest {
                    self.hi_run = None;
                }
            } else if closest {
                self.hi_run = Some((index, run));
            }
        }
        self.trials.push(summary);
    }

    /// Whether the search is over after a round (with a warning when it is not converged).
    fn done(&self, spec: &FosSpec, warnings: &mut Vec<String>) -> bool {
        let (lo, hi) = (self.lo, self.hi);
        if self.trials.len() == 2 {
            // Both ends evaluated.
            if !self.lo_known {
                warnings.push(format!("fos: the scene fails even at the lowest trial factor {}: the factor is below it", spec.min));
                return true;
            }
            if !self.hi_known {
                warnings.push(format!("fos: the scene is stable even at the highest trial factor {}: the factor is above it", spec.max));
                return true;
            }
        }
        if self.lo_known && self.hi_known && lo > hi {
            warnings.push(format!(
                "fos: the trials are not monotonic (stable at {lo}, failed at {hi}); the factor is uncertain in between"
            ));
            return true;
        }
        hi - lo <= spec.tolerance
    }

    /// The factor of safety: the bracket's middle, or the end of the range it lies beyond.
    fn factor(&self, spec: &FosSpec) -> f64 {
        match (self.lo_known, self.hi_known) {
            (true, true) => 0.5 * (self.lo + self.hi),
            (true, false) => spec.max,
            _ => spec.min,
        }
    }

    /// The trial the result shows: the failure mechanism at a factor just above the reported
    /// one (the contract): the failed trial nearest above it in which a block moved beyond
    /// the threshold, when that is within one `tolerance` of the bracket's upper end (the
    /// trial right at the upper end may only creep), else the failed trial at the upper end;
    /// when no trial failed, the most reduced stable one.
    fn shown(&mut self, spec: &FosSpec) -> (u32, Run) {
        let hi = self.hi;
        let developed = self
            .moved_run
            .take()
            .filter(|(f, _, _)| *f <= hi + spec.tolerance)
            .map(|(_, i, r)| (i, r));
        developed
            .or(self.hi_run.take())
            .or(self.lo_run.take())
            .expect("at least one trial ran")
    }
}

/// The mechanism: blocks flagged, or moved beyond `failure_displacement` from `reference`.
fn mechanism(shown: &Built, reference: &[[f64; 3]], failure_displacement: f64) -> Vec<String> {
    let m = &shown.model;
    (0..m.blocks.n_free)
        .filter(|&i| m.blocks.sliding[i] || displacement(m, reference, i) > failure_displacement)
        .map(|i| shown.scene_of(i))
        // A deformable block's points are consecutive: one name per block.
        .fold(Vec::new(), |mut v: Vec<usize>, s| {
            if v.last() != Some(&s) {
                v.push(s);
            }
            v
        })
        .into_iter()
        .map(|s| shown.ids[s].clone())
        .collect()
}
