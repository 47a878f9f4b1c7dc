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

use super::dynamic::{displacement, prepare, result_document, step_loop, Run, Stage, TrialStop};
use super::{Control, Observer, Progress, RunError, RunOptions};
use crate::dynamics::StrengthLoss;
use crate::result::{EnergyRecord, FosReport, FosTrial, ResultDoc};
use crate::scene::{Scene, StopMode};
use rayon::prelude::*;
use std::time::Instant;

/// Mass damping used by the search when the scene has none (dynamic relaxation needs some).
pub const FOS_DEFAULT_MASS_DAMPING: f64 = 0.5;

/// Buffers what one trial tells its observer, to be replayed in trial order.
#[derive(Default)]
struct Recorded {
    energy: Vec<(u32, EnergyRecord)>,
    flags: Vec<(u32, u64, usize, String, bool)>,
}

impl Observer for Recorded {
    fn on_energy(&mut self, trial: u32, record: &EnergyRecord) {
        self.energy.push((trial, *record));
    }
    fn on_slide_flag(&mut self, trial: u32, step: u64, block: usize, id: &str, sliding: bool) {
        self.flags
            .push((trial, step, block, id.to_string(), sliding));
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
    }
}

struct TrialResult {
    index: u32,
    run: Run,
    summary: FosTrial,
    recorded: Recorded,
}

/// Runs the strength-reduction search and returns the result document with `fos`.
pub fn run_fos(
    scene: &Scene,
    options: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<ResultDoc, RunError> {
    let t0 = Instant::now();
    let spec = scene.control.fos.unwrap_or_default();
    let mut sc = scene.clone();
    let mut warnings = Vec::new();
    if sc.control.damping.mass == 0.0 && sc.control.damping.contact == 0.0 {
        sc.control.damping.mass = FOS_DEFAULT_MASS_DAMPING;
        warnings.push(format!(
            "fos: the scene has no damping; the search uses mass damping {FOS_DEFAULT_MASS_DAMPING} of critical to reach equilibrium"
        ));
    }
    sc.control.stop.mode = StopMode::NonslidingEnergy;
    let mut p = prepare(&sc)?;
    p.built.plan.strength_loss = StrengthLoss::Never;
    let (bound, dt, setup_seconds) = (p.bound, p.dt, p.setup_seconds);
    warnings.extend(p.warnings);
    let kinematics = p.kinematics.take();

    // 1. Equilibrium at full strength, judged like a trial at F = 1 (the kinetic energy of
    // every block, flagged or not, must die out): with E'k alone a scene whose only free block
    // is flagged while it settles would count as at rest at once.
    let start: Vec<[f64; 3]> = p.built.model.blocks.pos[..p.built.model.blocks.n_free].to_vec();
    let settle = Stage {
        trial: 0,
        fos: Some(TrialStop {
            failure_displacement: spec.failure_displacement,
            reference: start,
        }),
    };
    let eq = step_loop(&sc, p.built, dt, options, observer, &settle, t0)?;
    if eq.end.outcome != crate::result::Outcome::Stable {
        warnings.push(format!(
            "fos: at full strength the scene did not come to rest ({}: {}); trials start from that state",
            eq.end.outcome.as_str(),
            eq.end.stop_reason
        ));
    }
    let mut base = eq.built;
    base.plan.strength_loss = StrengthLoss::Open;
    let tan_phi0 = base.model.contacts.tan_phi.clone();
    let cohesion0 = base.model.lps.cohesion.clone();
    let tension0 = base.model.lps.tension.clone();
    let n_free = base.model.blocks.n_free;
    let reference: Vec<[f64; 3]> = base.model.blocks.pos[..n_free].to_vec();

    let run_trial = |factor: f64, index: u32| -> Result<TrialResult, RunError> {
        let t = Instant::now();
        let mut b = base.clone();
        for (x, x0) in b.model.contacts.tan_phi.iter_mut().zip(&tan_phi0) {
            *x = x0 / factor;
        }
        for (x, x0) in b.model.lps.cohesion.iter_mut().zip(&cohesion0) {
            *x = x0 / factor;
        }
        for (x, x0) in b.model.lps.tension.iter_mut().zip(&tension0) {
            *x = x0 / factor;
        }
        let stage = Stage {
            trial: index,
            fos: Some(TrialStop {
                failure_displacement: spec.failure_displacement,
                reference: reference.clone(),
            }),
        };
        let mut recorded = Recorded::default();
        let run = step_loop(&sc, b, dt, options, &mut recorded, &stage, t)?;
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
    };

    let width = rayon::current_num_threads().max(1);
    let mut trials: Vec<FosTrial> = Vec::new();
    let mut next_index = 1u32;
    let mut lo = spec.min; // stable side
    let mut hi = spec.max; // failed side
    let mut lo_known = false;
    let mut hi_known = false;
    // The failed trial at the bracket's upper end (None when that trial is `moved_run`).
    let mut hi_run: Option<(u32, Run)> = None;
    // The failed trial with the smallest factor in which a block moved beyond the threshold
    // (the developed mechanism: a trial barely above the factor may only creep).
    let mut moved_run: Option<(f64, u32, Run)> = None;
    let mut lo_run: Option<(u32, Run)> = None;
    // Round 0 evaluates the two ends; later rounds `width` interior points.
    let mut candidates = vec![spec.min, spec.max];
    loop {
        if trials.len() as u32 + candidates.len() as u32 > spec.max_trials {
            let room = spec.max_trials.saturating_sub(trials.len() as u32) as usize;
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
            bracket: Some([lo, hi]),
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
        let results: Vec<Result<TrialResult, RunError>> =
            indexed.par_iter().map(|&(f, i)| run_trial(f, i)).collect();
        let mut round = Vec::new();
        for r in results {
            round.push(r?);
        }
        for r in round {
            let TrialResult {
                index,
                run,
                summary,
                recorded,
            } = r;
            recorded.replay(observer);
            let f = summary.factor;
            if !run.end.failed {
                if f >= lo || !lo_known {
                    lo = f;
                    lo_known = true;
                    lo_run = Some((index, run));
                }
            } else {
                let moved = run.end.max_displacement > spec.failure_displacement;
                let closest = f <= hi || !hi_known;
                if closest {
                    hi = f;
                    hi_known = true;
                }
                if moved && moved_run.as_ref().is_none_or(|(m, _, _)| f < *m) {
                    moved_run = Some((f, index, run));
                    if closest {
                        hi_run = None;
                    }
                } else if closest {
                    hi_run = Some((index, run));
                }
            }
            trials.push(summary);
        }
        if trials.len() == 2 {
            // Both ends evaluated.
            if !lo_known {
                warnings.push(format!("fos: the scene fails even at the lowest trial factor {}: the factor is below it", spec.min));
                break;
            }
            if !hi_known {
                warnings.push(format!("fos: the scene is stable even at the highest trial factor {}: the factor is above it", spec.max));
                break;
            }
        }
        if lo_known && hi_known && lo > hi {
            warnings.push(format!(
                "fos: the trials are not monotonic (stable at {lo}, failed at {hi}); the factor is uncertain in between"
            ));
            break;
        }
        if hi - lo <= spec.tolerance {
            break;
        }
        candidates = (1..=width)
            .map(|k| lo + (hi - lo) * k as f64 / (width + 1) as f64)
            .collect();
    }
    let factor = match (lo_known, hi_known) {
        (true, true) => 0.5 * (lo + hi),
        (true, false) => spec.max,
        _ => spec.min,
    };
    // The result describes the failure mechanism at a factor just above the reported one (the
    // contract): the failed trial nearest above it in which a block moved beyond the threshold,
    // when that is within one `tolerance` of the bracket's upper end (the trial right at the
    // upper end may only creep), else the failed trial at the upper end; when no trial failed,
    // the most reduced stable one.
    let developed = moved_run
        .filter(|(f, _, _)| *f <= hi + spec.tolerance)
        .map(|(_, i, r)| (i, r));
    let (shown_trial, shown) = developed
        .or(hi_run)
        .or(lo_run)
        .expect("at least one trial ran");
    let mechanism: Vec<String> = {
        let m = &shown.built.model;
        (0..n_free)
            .filter(|&i| {
                m.blocks.sliding[i] || displacement(m, &reference, i) > spec.failure_displacement
            })
            .map(|i| shown.built.ids[shown.built.scene_of(i)].clone())
            .collect()
    };
    let wall = t0.elapsed().as_secs_f64();
    let mut doc = result_document(&sc, shown, &bound, dt, warnings, setup_seconds, wall);
    doc.kinematics = kinematics;
    doc.fos = Some(FosReport {
        factor,
        bracket: [lo, hi],
        trials,
        mechanism,
        shown_trial,
    });
    doc.diagnostics.settings.scene_hash = scene.canonical_hash();
    Ok(doc)
}
