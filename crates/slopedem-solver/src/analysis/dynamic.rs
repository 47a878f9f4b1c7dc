//! One dynamic run: set-up, time step, the step loop with its records, sliding flags, stop
//! criteria (seed eq. 24, 25) and divergence checks, and the result document.

use super::kinematics::KinematicsReport;
use super::{Control, Observer, Progress, RunError, RunOptions};
use crate::assembly::Assembly;
use crate::dynamics::{frequency_bound, v3, Built, Model, StepMode, Stepper, TimeStepBound};
use crate::result::{
    BlockResult, Diagnostics, EnergyRecord, JointReport, Outcome, ResultDoc, Settings,
};
use crate::scene::{Scene, StopMode};
use std::collections::BTreeMap;
use std::time::Instant;

/// Steps between divergence checks at most (also bounded by `record_every`): an unstable
/// mode grows by a bounded factor per step, so a short interval catches it while the state
/// is still finite.
const MAX_CHECK_INTERVAL: u64 = 16;

/// A run has diverged when its mechanical energy plus the work dissipated by slip exceeds
/// the energy put in (initial motion and overlaps, gravity's work) by more than this share of
/// all the energy that has been in play. A stable leapfrog run conserves that balance to
/// O((ω·Δt)²); an unstable mode grows geometrically and crosses it within a few checks.
const DIVERGENCE_SHARE: f64 = 0.2;

/// How blocks are flagged sliding (reported in `diagnostics.settings.sliding_rule`).
pub const SLIDING_RULE: &str = "a free block is flagged sliding at a record step when, on at least one of its contact faces, every loaded lumped point (closed, |normal gap| > 1e-9·sqrt(face area)) is at its Mohr-Coulomb limit and at least one is loaded; flags are re-evaluated at every record step";

/// The state a run ends in, before it becomes a result document.
pub struct RunEnd {
    /// Outcome.
    pub outcome: Outcome,
    /// Why it stopped.
    pub stop_reason: String,
    /// Steps taken.
    pub steps: u64,
    /// For a strength-reduction trial: whether it failed (moved beyond the threshold, or did
    /// not settle within the step budget).
    pub failed: bool,
    /// For a strength-reduction trial: largest block displacement from the trial's start, m.
    pub max_displacement: f64,
}

/// Share of `failure_displacement` a flagged block may creep over the confirmation window of
/// a strength-reduction trial and still count as at rest.
pub const HOLD_CREEP: f64 = 1e-3;

/// Which run this is: a dynamic run, or one stage of a factor-of-safety search.
#[derive(Debug, Clone, Default)]
pub struct Stage {
    /// Trial index reported to the observer (0: the dynamic run or the equilibrium stage).
    pub trial: u32,
    /// Present for strength-reduction trials: the stop rule of a trial.
    pub fos: Option<TrialStop>,
}

/// The stop rule of a strength-reduction trial: stable when the kinetic energy falls below
/// the stop tolerance × its peak with no block moved more than `failure_displacement` from
/// `reference` (blocks flagged at their strength limit must also stay put, moving less than
/// [`HOLD_CREEP`] × the threshold over a window as long as the trial so far); failed as soon
/// as a block moved beyond the threshold.
#[derive(Debug, Clone)]
pub struct TrialStop {
    /// Failure threshold, m.
    pub failure_displacement: f64,
    /// Free-block positions at the start of the trial (model order).
    pub reference: Vec<[f64; 3]>,
}

/// Everything a finished dynamic run knows, for building results (also used by the FoS driver).
pub struct Run {
    /// The built model in its final state.
    pub built: Built,
    /// The time step.
    pub dt: f64,
    /// Energy records.
    pub energy: Vec<EnergyRecord>,
    /// First sliding step per block (scene order).
    pub first_sliding: Vec<Option<u64>>,
    /// How it ended.
    pub end: RunEnd,
    /// Peak kinetic energy, J.
    pub peak_kinetic: f64,
}

/// A scene set up for its step loop: the model, its time step and what was found on the way.
pub struct Prepared {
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

/// Builds the model of `scene` and chooses its time step (contract "Control").
pub fn prepare(scene: &Scene) -> Result<Prepared, RunError> {
    let t0 = Instant::now();
    let assembly = crate::assembly::assemble(scene)?;
    set_up(scene, assembly, t0)
}

/// [`prepare`] for a caller that owns its scene: the block list is taken out of `scene` and
/// released during set-up ([`crate::assembly::assemble_taking_blocks`]); the run needs
/// only the model, so `scene` (without its blocks) is still what [`step_loop`] takes.
pub fn prepare_taking_blocks(scene: &mut Scene) -> Result<Prepared, RunError> {
    let t0 = Instant::now();
    let assembly = crate::assembly::assemble_taking_blocks(scene)?;
    set_up(scene, assembly, t0)
}

/// The model of an assembled scene and its time step. A slope's kinematic check reads the
/// assembly first (the same blocks and contact faces), then set-up consumes it.
fn set_up(scene: &Scene, assembly: Assembly, t0: Instant) -> Result<Prepared, RunError> {
    let kinematics = super::kinematics::report(scene, &assembly);
    let built = crate::dynamics::build_model(scene, assembly, None)?;
    let mut p = choose_time_step(scene, built, t0)?;
    p.kinematics = kinematics;
    Ok(p)
}

/// The time step of a built scene (contract "Control"), with its warnings.
fn choose_time_step(scene: &Scene, mut built: Built, t0: Instant) -> Result<Prepared, RunError> {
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
        None => {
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
    };
    built.set_time_step(c.damping.mass, dt);
    Ok(Prepared {
        built,
        bound,
        dt,
        warnings,
        setup_seconds: t0.elapsed().as_secs_f64(),
        kinematics: None,
    })
}

/// Runs a dynamic analysis: set-up, the step loop, the result document.
pub fn run_dynamic(
    scene: &Scene,
    options: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<ResultDoc, RunError> {
    let t0 = Instant::now();
    let p = prepare(scene)?;
    run_prepared(scene, p, options, observer, t0)
}

/// [`run_dynamic`] for a caller that owns its scene: the block list is taken out of `scene`
/// and released during set-up ([`prepare_taking_blocks`]). The result is the same, except
/// that `diagnostics.settings.scene_hash` is the caller's to set (the scene is no longer
/// whole); [`super::run_owned`] does.
pub fn run_dynamic_taking_blocks(
    scene: &mut Scene,
    options: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<ResultDoc, RunError> {
    let t0 = Instant::now();
    let p = prepare_taking_blocks(scene)?;
    run_prepared(scene, p, options, observer, t0)
}

/// The step loop and the result document of a prepared scene.
fn run_prepared(
    scene: &Scene,
    p: Prepared,
    options: &RunOptions,
    observer: &mut dyn Observer,
    t0: Instant,
) -> Result<ResultDoc, RunError> {
    let run = step_loop(
        scene,
        p.built,
        p.dt,
        options,
        observer,
        &Stage::default(),
        t0,
    )?;
    let wall_seconds = t0.elapsed().as_secs_f64();
    let mut doc = result_document(
        scene,
        run,
        &p.bound,
        p.dt,
        p.warnings,
        p.setup_seconds,
        wall_seconds,
    );
    doc.kinematics = p.kinematics;
    Ok(doc)
}

/// The step loop proper. `stage` tags observer calls and, for strength-reduction trials,
/// replaces the scene's stop rule.
pub fn step_loop(
    scene: &Scene,
    mut built: Built,
    dt: f64,
    options: &RunOptions,
    observer: &mut dyn Observer,
    stage: &Stage,
    t_start: Instant,
) -> Result<Run, RunError> {
    let c = &scene.control;
    let trial = stage.trial;
    let mut max_disp = 0.0f64;
    let stepper = Stepper::new(&built.model, built.plan, dt);
    let n_free = built.model.blocks.n_free;
    let record_every = c.record_every;
    let check_every = record_every.min(MAX_CHECK_INTERVAL);
    let n_steps = c
        .max_steps
        .min(((c.duration / dt) - 1e-9).ceil().max(1.0) as u64);
    let wall_limit = match (options.max_wall_seconds, c.max_wall_seconds) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    };

    let ek0 = initial_kinetic(&built.model);
    let e_scale = energy_scale(&built.model, built.length_scale);
    let budget0 = ek0 + built.initial_elastic_energy;
    for d in built.model.contacts.dissipated.iter_mut() {
        *d = 0.0;
    }

    let mut energy = Vec::new();
    let mut flags = vec![false; n_free];
    let mut first_sliding: Vec<Option<u64>> = vec![None; built.ids.len()];
    let mut peak = 0.0f64;
    let mut in_play = 0.0f64;
    let mut prev_record_ek: Option<f64> = None;
    // Trials: the step where the blocks came to rest while flagged, and where they stood.
    let mut hold: Option<(u64, Vec<[f64; 3]>)> = None;
    let mut last_kinetic = ek0;
    let mut end: Option<RunEnd> = None;
    let mut n = 0u64;
    loop {
        let last = n == n_steps;
        let record = last || n.is_multiple_of(record_every);
        let check = record || n.is_multiple_of(check_every);
        let mode = StepMode {
            save: check,
            energy: check,
            track: check,
            drift: !check,
        };
        stepper.forces_and_kick(&mut built.model, n == 0, mode);
        let time = n as f64 * dt;
        if check {
            let b = &built.model.blocks;
            let ek: f64 = b.kinetic.iter().sum();
            let elastic: f64 = built.model.contacts.elastic.iter().sum();
            let dissipated: f64 = built.model.contacts.dissipated.iter().sum();
            let work = gravity_work(&built.model);
            // Mechanical energy plus what friction took must not exceed what was put in
            // (initial motion and overlaps) beyond a share of the energy in play.
            let gained = ek + elastic + dissipated - work - budget0;
            in_play = in_play
                .max(ek + elastic + dissipated + work.abs())
                .max(budget0);
            if !(ek.is_finite() && elastic.is_finite())
                || gained > DIVERGENCE_SHARE * in_play + 1e-9 * e_scale
            {
                let reason = divergence_reason(&built, n, time, ek, gained, in_play);
                end = Some(RunEnd {
                    outcome: Outcome::Diverged,
                    stop_reason: reason,
                    steps: n,
                    failed: true,
                    max_displacement: max_disp,
                });
            }
            peak = peak.max(if ek.is_finite() { ek } else { 0.0 });
            last_kinetic = if ek.is_finite() { ek } else { last_kinetic };
            if record && end.is_none() {
                let mut sliding_ek = 0.0;
                let mut count = 0u32;
                for (i, (&s, &ek)) in b.sliding[..n_free].iter().zip(&b.kinetic).enumerate() {
                    if s {
                        sliding_ek += ek;
                        count += 1;
                    }
                    if s != flags[i] {
                        flags[i] = s;
                        let scene_idx = built.scene_of(i);
                        if s && first_sliding[scene_idx].is_none() {
                            first_sliding[scene_idx] = Some(n);
                        }
                        observer.on_slide_flag(trial, n, scene_idx, &built.ids[scene_idx], s);
                    }
                }
                let rec = EnergyRecord {
                    step: n,
                    time,
                    kinetic: ek,
                    kinetic_nonsliding: (ek - sliding_ek).max(0.0),
                    sliding_blocks: count,
                };
                observer.on_energy(trial, &rec);
                energy.push(rec);
                if let Some(ts) = &stage.fos {
                    max_disp = max_displacement(&built.model, &ts.reference);
                    if max_disp > ts.failure_displacement {
                        end = Some(RunEnd {
                            outcome: if count > 0 { Outcome::Sliding } else { Outcome::Unconverged },
                            stop_reason: format!(
                                "failed: a block moved {max_disp:.4e} m > failure_displacement {} m at step {n}",
                                ts.failure_displacement
                            ),
                            steps: n,
                            failed: true,
                            max_displacement: max_disp,
                        });
                    } else if n >= c.stop.min_steps && ek <= c.stop.tolerance * peak {
                        // At rest. A block can rest with one face at its strength limit (a
                        // wedge whose other plane carries the rest): flagged, yet stable. Such
                        // a block must stay put over a window as long as the trial so far.
                        let settled = if count == 0 {
                            Some(String::from("with no block flagged"))
                        } else {
                            // Every block's creep from where it stood when the window opened.
                            let (n0, at) = hold.get_or_insert_with(|| {
                                (n, built.model.blocks.pos[..n_free].to_vec())
                            });
                            let n0 = *n0;
                            let creep = max_displacement(&built.model, at);
                            if n < 2 * n0.max(1) {
                                None
                            } else if creep <= HOLD_CREEP * ts.failure_displacement {
                                Some(format!(
                                    "with {count} block(s) at their strength limit that moved at most {creep:.2e} m over the last {} steps",
                                    n - n0
                                ))
                            } else {
                                // Still creeping: watch a new window from here.
                                hold = None;
                                None
                            }
                        };
                        if let Some(how) = settled {
                            end = Some(RunEnd {
                                outcome: Outcome::Stable,
                                stop_reason: format!(
                                    "stable: Ek fell below {:e} x peak {how}, largest displacement {max_disp:.3e} m, at step {n}",
                                    c.stop.tolerance
                                ),
                                steps: n,
                                failed: false,
                                max_displacement: max_disp,
                            });
                        }
                    } else {
                        hold = None;
                    }
                } else if n >= c.stop.min_steps && !last {
                    let met = match c.stop.mode {
                        StopMode::None => false,
                        StopMode::NonslidingEnergy => {
                            rec.kinetic_nonsliding <= c.stop.tolerance * peak
                        }
                        StopMode::RelativeChange => match prev_record_ek {
                            Some(p) if ek == 0.0 => p == 0.0,
                            Some(p) => ((ek - p) / ek).abs() < c.stop.epsilon,
                            None => false,
                        },
                    };
                    if met {
                        let outcome = if count > 0 {
                            Outcome::Sliding
                        } else {
                            Outcome::Stable
                        };
                        let what = match c.stop.mode {
                            StopMode::NonslidingEnergy => format!(
                                "E'k = {:.3e} J fell below {:e} x the peak kinetic energy {:.3e} J at step {n}",
                                rec.kinetic_nonsliding, c.stop.tolerance, peak
                            ),
                            _ => format!(
                                "relative change of Ek between records fell below {:e} at step {n}",
                                c.stop.epsilon
                            ),
                        };
                        let reason = if count > 0 {
                            format!("{what}; {count} block(s) flagged sliding")
                        } else {
                            what
                        };
                        end = Some(RunEnd {
                            outcome,
                            stop_reason: reason,
                            steps: n,
                            failed: false,
                            max_displacement: 0.0,
                        });
                    }
                }
                prev_record_ek = Some(ek);
            }
        }
        if end.is_none() && last {
            let reason =
                if n_steps == c.max_steps && (n_steps as f64) * dt < c.duration * (1.0 - 1e-12) {
                    format!("max_steps = {} reached at t = {:.6} s", c.max_steps, time)
                } else if c.stop.mode == StopMode::None {
                    format!("duration {} s reached (stop mode none)", c.duration)
                } else {
                    format!(
                        "duration {} s reached before the stop criterion was met",
                        c.duration
                    )
                };
            let failed = stage.fos.is_some();
            if let Some(ts) = &stage.fos {
                max_disp = max_displacement(&built.model, &ts.reference);
            }
            end = Some(RunEnd {
                outcome: Outcome::Unconverged,
                stop_reason: if failed {
                    format!("failed: did not settle; {reason}")
                } else {
                    reason
                },
                steps: n,
                failed,
                max_displacement: max_disp,
            });
        }
        if let Some(e) = end {
            stepper.synchronise(&mut built.model);
            if energy.last().map(|r| r.step) != Some(n) {
                // A divergence between records: record where it ended.
                let b = &built.model.blocks;
                let ek: f64 = b.kinetic.iter().sum();
                if ek.is_finite() {
                    let rec = EnergyRecord {
                        step: n,
                        time,
                        kinetic: ek,
                        kinetic_nonsliding: ek,
                        sliding_blocks: 0,
                    };
                    observer.on_energy(trial, &rec);
                    energy.push(rec);
                }
            }
            return Ok(Run {
                built,
                dt,
                energy,
                first_sliding,
                end: e,
                peak_kinetic: peak,
            });
        }
        if check {
            stepper.drift(&mut built.model);
        }
        n += 1;
        let progress = Progress {
            step: n,
            time: n as f64 * dt,
            kinetic: last_kinetic,
            trial,
            bracket: None,
        };
        if observer.on_step(&progress) == Control::Cancel {
            return Err(RunError::Cancelled { step: n });
        }
        if let Some(limit) = wall_limit {
            if n.is_multiple_of(check_every) && t_start.elapsed().as_secs_f64() > limit {
                return Err(RunError::WallTimeExceeded {
                    limit_seconds: limit,
                    step: n,
                });
            }
        }
    }
}

/// Largest distance of a free block from its reference position, m.
/// Distance of free block `i` (model order) from `reference[i]`, m.
pub(crate) fn displacement(m: &Model, reference: &[[f64; 3]], i: usize) -> f64 {
    let d = v3::sub(m.blocks.pos[i], reference[i]);
    v3::dot(d, d).sqrt()
}

/// Largest [`displacement`] of any free block, m.
fn max_displacement(m: &Model, reference: &[[f64; 3]]) -> f64 {
    (0..m.blocks.n_free)
        .map(|i| displacement(m, reference, i))
        .fold(0.0, f64::max)
}

fn initial_kinetic(m: &Model) -> f64 {
    let b = &m.blocks;
    (0..b.n_free)
        .map(|i| {
            let v = b.vel[i];
            let mut e = 0.5 * b.mass[i] * v3::dot(v, v);
            e += 0.5 * v3::dot(b.ang_mom[i], b.omega[i]);
            e
        })
        .sum()
}

/// Work done by gravity since the start, Σ m·g·(x − x0), J.
fn gravity_work(m: &Model) -> f64 {
    let b = &m.blocks;
    (0..b.n_free)
        .map(|i| b.mass[i] * v3::dot(m.gravity, v3::sub(b.pos[i], b.pos0[i])))
        .sum()
}

/// An energy scale for "nothing should move" tolerances: Σ m·(|g|·L + |v0|²), J.
fn energy_scale(m: &Model, length: f64) -> f64 {
    let b = &m.blocks;
    let g = v3::dot(m.gravity, m.gravity).sqrt();
    let s: f64 = (0..b.n_free)
        .map(|i| b.mass[i] * (g * length + v3::dot(b.vel[i], b.vel[i])))
        .sum();
    s.max(1e-300)
}

fn divergence_reason(
    built: &Built,
    n: u64,
    time: f64,
    ek: f64,
    gained: f64,
    in_play: f64,
) -> String {
    let b = &built.model.blocks;
    let mut worst = 0usize;
    let mut worst_e = f64::NEG_INFINITY;
    for i in 0..b.n_free {
        let e = b.kinetic[i];
        if !e.is_finite() {
            worst = i;
            break;
        }
        if e > worst_e {
            worst_e = e;
            worst = i;
        }
    }
    let id = &built.ids[built.scene_of(worst)];
    if !ek.is_finite() || !gained.is_finite() {
        format!("diverged at step {n} (t = {time:.6e} s): non-finite state in block \"{id}\"")
    } else {
        format!(
            "diverged at step {n} (t = {time:.6e} s): {gained:.4e} J of energy appeared without a source ({:.0}% of the {in_play:.4e} J in play; kinetic {ek:.4e} J); fastest block \"{id}\"",
            100.0 * gained / in_play.max(1e-300)
        )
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

/// Builds the result document of a finished run.
pub fn result_document(
    scene: &Scene,
    run: Run,
    bound: &TimeStepBound,
    dt: f64,
    mut warnings: Vec<String>,
    setup_seconds: f64,
    wall_seconds: f64,
) -> ResultDoc {
    let built = &run.built;
    let m = &built.model;
    let b = &m.blocks;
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
            });
            continue;
        }
        let mut bad = false;
        let disp = finite_or_zero(v3::sub(b.pos[mi], b.pos0[mi]), &mut bad);
        let dq = v3::qmul(b.quat[mi], v3::q_conj(b.quat0[mi]));
        let rotation = finite_or_zero(v3::q_to_rotation_vector(dq), &mut bad);
        let velocity = finite_or_zero(b.vel[mi], &mut bad);
        let angular_velocity = finite_or_zero(b.omega[mi], &mut bad);
        if bad {
            warnings.push(format!(
                "block \"{id}\": its state became non-finite; its displacement, rotation and velocities are reported as zeros"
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
        });
    }
    let mut joints = BTreeMap::new();
    for (j, name) in built.joint_names.iter().enumerate() {
        let spec = &scene.joints[name];
        let law = &built.joint_laws[j];
        joints.insert(
            name.clone(),
            JointReport {
                kn: law.kn,
                ks: law.ks,
                pi1: law.pi1,
                friction_deg: spec.friction_deg,
                cohesion: spec.cohesion,
                tensile_strength: spec.tensile_strength,
                stiffness_form: crate::joint::stiffness_form(spec).to_string(),
                contacts: built.joint_contacts[j],
            },
        );
    }
    let c = &scene.control;
    let diagnostics = Diagnostics {
        contacts: m.n_contacts(),
        lumped_points: m.n_lps(),
        blocks: built.ids.len(),
        free_blocks: b.n_free,
        left_out: built.plan.left_out(),
        warnings,
        settings: Settings {
            solver_version: crate::SOLVER_VERSION.to_string(),
            scene_hash: scene.canonical_hash(),
            dt_automatic: c.dt.is_none(),
            dt_factor: c.dt_factor,
            lp_rule: serde_json::to_value(scene.contacts.lp_rule)
                .ok()
                .and_then(|v| v.as_str().map(str::to_string))
                .unwrap_or_default(),
            lp_refine: scene.contacts.lp_refine,
            damping_mass: c.damping.mass,
            damping_contact: c.damping.contact,
            stop: serde_json::to_value(c.stop).unwrap_or_default(),
            record_every: c.record_every,
            rotation: c.rotation,
            sliding_rule: SLIDING_RULE.to_string(),
        },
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
        blocks,
        joints,
        diagnostics,
        fos: None,
        kinematics: None,
    }
}
