//! Stop rules: what ends a run at a record step. [`SceneStop`] is the scene's
//! `control.stop` (seed eq. 24, 25), [`TrialStop`] the rule of a strength-reduction trial
//! (and of the equilibrium stage of a factor-of-safety search).
//!
//! A new stop rule is a type implementing [`StopRule`], handed to
//! [`super::dynamic::drive`]; the step protocol itself ([`crate::dynamics::Simulation`]) and
//! the divergence guard do not change.

use crate::dynamics::{Model, Simulation};
use crate::result::{EnergyRecord, Outcome};
use crate::scene::{Stop, StopMode};

/// Share of `failure_displacement` a flagged block may creep over the confirmation window of
/// a strength-reduction trial and still count as at rest.
pub const HOLD_CREEP: f64 = 1e-3;

/// The energy scales of "at rest" for a strength-reduction trial, J: relative to the scene's
/// own elastic energy, and above the round-off floor of its springs, never a fixed number of
/// joules (issue 12).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RestScale {
    /// Elastic energy of the springs at the start (the equilibrium's; 0 for a start at rest,
    /// where the peak kinetic energy of the settling transient is the scale instead), J.
    pub elastic: f64,
    /// The energy of round-off-sized gaps, Σ ½·kn·Ai·g², g the contact's round-off floor
    /// (`Contacts::roundoff_gap`): the kinetic energy of the jitter that rounding leaves in a
    /// stiff assembly at rest, J.
    pub roundoff: f64,
}

impl RestScale {
    /// The scales of a built model.
    pub fn of(built: &crate::dynamics::Built) -> Self {
        let m = &built.model;
        let mut roundoff = 0.0;
        for c in 0..m.n_contacts() {
            let g = m.contacts.roundoff_gap[c];
            let a: f64 = m.lps.area
                [m.contacts.lp_start[c] as usize..m.contacts.lp_start[c + 1] as usize]
                .iter()
                .sum();
            roundoff += 0.5 * m.contacts.kn[c] * a * g * g;
        }
        RestScale {
            elastic: built.initial_elastic_energy.max(0.0),
            roundoff,
        }
    }
}

/// The state a run ends in, before it becomes a result document.
#[derive(Debug, Clone)]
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

/// Decides, at each record step, whether a run is over.
pub trait StopRule {
    /// At record step `record.step` (`last`: the step budget ends here; `peak`: the largest
    /// Ek seen, J): `Some` ends the run.
    fn at_record(
        &mut self,
        sim: &Simulation,
        record: &EnergyRecord,
        peak: f64,
        last: bool,
    ) -> Option<RunEnd>;

    /// The step budget ran out without a stop (`reason` says which budget).
    fn out_of_steps(&mut self, sim: &Simulation, reason: String) -> RunEnd;

    /// The largest displacement known so far, m (reported when the run diverges).
    fn displacement(&self) -> f64 {
        0.0
    }

    /// Whether the rule ends runs itself (false for `stop.mode: none`: the budget reason says
    /// so).
    fn can_stop(&self) -> bool {
        true
    }
}

/// The scene's stop rule (contract `control.stop`).
#[derive(Debug, Clone)]
pub struct SceneStop {
    stop: Stop,
    previous_kinetic: Option<f64>,
    /// Consecutive records at which the criterion held, with the flagged count of the first.
    held: Option<(u32, u32)>,
}

/// Consecutive records at which `nonsliding_energy` must hold, with the same number of
/// blocks flagged, before it stops the run: a block whose lumped points slip for one record
/// while the load comes on is not a sliding block (issue 12 item 7).
pub const CONFIRM_RECORDS: u32 = 3;

impl SceneStop {
    /// The rule of `control.stop`.
    pub fn new(stop: Stop) -> Self {
        SceneStop {
            stop,
            previous_kinetic: None,
            held: None,
        }
    }

    /// Whether the criterion is met at `r` (`peak`: the largest Ek seen, J).
    fn met(&self, r: &EnergyRecord, peak: f64) -> bool {
        let ek = r.kinetic;
        match self.stop.mode {
            StopMode::None => false,
            // Seed eq. 24: E'k ≤ tolerance × the peak Ek.
            StopMode::NonslidingEnergy => r.kinetic_nonsliding <= self.stop.tolerance * peak,
            // Seed eq. 25: |Ek(n) − Ek(n−1)| / Ek(n) < epsilon.
            StopMode::RelativeChange => match self.previous_kinetic {
                Some(p) if ek == 0.0 => p == 0.0,
                Some(p) => ((ek - p) / ek).abs() < self.stop.epsilon,
                None => false,
            },
        }
    }

    /// The end at `r`, once the criterion is met.
    fn end(&self, r: &EnergyRecord, peak: f64) -> RunEnd {
        let (n, count) = (r.step, r.sliding_blocks);
        let what = match self.stop.mode {
            StopMode::NonslidingEnergy => format!(
                "E'k = {:.3e} J fell below {:e} x the peak kinetic energy {:.3e} J at step {n}",
                r.kinetic_nonsliding, self.stop.tolerance, peak
            ),
            _ => format!(
                "relative change of Ek between records fell below {:e} at step {n}",
                self.stop.epsilon
            ),
        };
        let moving = self.stop.mode == StopMode::RelativeChange && ek_moving(r, peak, &self.stop);
        let (outcome, stop_reason) = if count > 0 {
            (
                Outcome::Sliding,
                format!("{what}; {count} block(s) flagged sliding"),
            )
        } else if moving {
            // Seed eq. 25 stops when Ek no longer changes: a block in free flight at constant
            // speed meets it, but motion is not rest (issue 12 item 9).
            (
                Outcome::Unconverged,
                format!(
                    "{what}, but the blocks are in steady motion, not at rest (Ek {:.3e} J is {:.1e} x its peak)",
                    r.kinetic,
                    r.kinetic / peak.max(f64::MIN_POSITIVE)
                ),
            )
        } else {
            (Outcome::Stable, what)
        };
        RunEnd {
            outcome,
            stop_reason,
            steps: n,
            failed: false,
            max_displacement: 0.0,
        }
    }
}

impl StopRule for SceneStop {
    fn at_record(
        &mut self,
        _sim: &Simulation,
        r: &EnergyRecord,
        peak: f64,
        last: bool,
    ) -> Option<RunEnd> {
        let met = r.step >= self.stop.min_steps && !last && self.met(r, peak);
        self.held = match (met, self.held) {
            (false, _) => None,
            (true, Some((n, count))) if count == r.sliding_blocks => Some((n + 1, count)),
            (true, _) => Some((1, r.sliding_blocks)),
        };
        let needed = match self.stop.mode {
            StopMode::NonslidingEnergy => CONFIRM_RECORDS,
            _ => 1,
        };
        let end = self
            .held
            .is_some_and(|(n, _)| n >= needed)
            .then(|| self.end(r, peak));
        self.previous_kinetic = Some(r.kinetic);
        end
    }

    fn out_of_steps(&mut self, sim: &Simulation, reason: String) -> RunEnd {
        RunEnd {
            outcome: Outcome::Unconverged,
            stop_reason: reason,
            steps: sim.step(),
            failed: false,
            max_displacement: 0.0,
        }
    }

    fn can_stop(&self) -> bool {
        self.stop.mode != StopMode::None
    }
}

/// Whether the blocks still move at a record: Ek above `stop.tolerance` × its peak.
fn ek_moving(r: &EnergyRecord, peak: f64, stop: &Stop) -> bool {
    r.kinetic > stop.tolerance * peak
}

/// The stop rule of a strength-reduction trial: stable when the kinetic energy falls below
/// [`TrialStop::rest_energy`] with no block moved more than `failure_displacement` from
/// `reference` (blocks flagged at their strength limit must also stay put, moving less than
/// [`HOLD_CREEP`] × the threshold over a window as long as the trial so far); failed as soon
/// as a block moved beyond the threshold, or when it does not settle within the budget.
#[derive(Debug, Clone)]
pub struct TrialStop {
    /// Failure threshold, m.
    pub failure_displacement: f64,
    /// Free-block positions at the start of the trial (model order), m.
    pub reference: Vec<[f64; 3]>,
    /// `control.stop.tolerance`: at rest when Ek ≤ tolerance × peak Ek.
    pub tolerance: f64,
    /// `control.stop.min_steps`: no verdict "stable" before this step.
    pub min_steps: u64,
    /// The energy scales of rest.
    pub scale: RestScale,
    /// The step where the blocks came to rest while flagged, and where they stood.
    hold: Option<(u64, Vec<[f64; 3]>)>,
    /// Largest displacement from `reference` at the last record, m.
    max_displacement: f64,
}

impl TrialStop {
    /// The rule for a trial starting from the free-block positions `reference`.
    pub fn new(
        failure_displacement: f64,
        reference: Vec<[f64; 3]>,
        stop: &Stop,
        scale: RestScale,
    ) -> Self {
        TrialStop {
            failure_displacement,
            reference,
            tolerance: stop.tolerance,
            min_steps: stop.min_steps,
            scale,
            hold: None,
            max_displacement: 0.0,
        }
    }

    /// The failed end: a block moved beyond the threshold.
    fn moved(&self, r: &EnergyRecord) -> RunEnd {
        let (n, d) = (r.step, self.max_displacement);
        RunEnd {
            outcome: if r.sliding_blocks > 0 {
                Outcome::Sliding
            } else {
                Outcome::Unconverged
            },
            stop_reason: format!(
                "failed: a block moved {d:.4e} m > failure_displacement {} m at step {n}",
                self.failure_displacement
            ),
            steps: n,
            failed: true,
            max_displacement: d,
        }
    }

    /// At rest: how it settled, or None while flagged blocks have not yet stayed put over a
    /// window as long as the trial so far. A block can rest with one face at its strength
    /// limit (a wedge whose other plane carries the rest): flagged, yet stable.
    fn settled(&mut self, m: &Model, r: &EnergyRecord) -> Option<String> {
        let (n, count) = (r.step, r.sliding_blocks);
        if count == 0 {
            return Some(String::from("with no block flagged"));
        }
        // Every block's creep from where it stood when the window opened.
        let (n0, at) = self
            .hold
            .get_or_insert_with(|| (n, m.blocks.pos[..m.blocks.n_free].to_vec()));
        let n0 = *n0;
        let creep = max_displacement(m, at);
        if n < 2 * n0.max(1) {
            None
        } else if creep <= HOLD_CREEP * self.failure_displacement {
            Some(format!(
                "with {count} block(s) at their strength limit that moved at most {creep:.2e} m over the last {} steps",
                n - n0
            ))
        } else {
            // Still creeping: watch a new window from here.
            self.hold = None;
            None
        }
    }
}

impl TrialStop {
    /// The kinetic energy below which the blocks count as at rest, J: `tolerance` × the larger
    /// of the peak kinetic energy and the elastic energy at the start, plus the round-off
    /// floor ([`RestScale`]). Relative to the scene's own energies, so the verdict does not
    /// depend on kn or on the block size.
    pub fn rest_energy(&self, peak: f64) -> f64 {
        self.tolerance * peak.max(self.scale.elastic) + self.scale.roundoff
    }
}

impl StopRule for TrialStop {
    fn at_record(
        &mut self,
        sim: &Simulation,
        r: &EnergyRecord,
        peak: f64,
        last: bool,
    ) -> Option<RunEnd> {
        let m = sim.model();
        self.max_displacement = max_displacement(m, &self.reference);
        if self.max_displacement > self.failure_displacement {
            return Some(self.moved(r));
        }
        // `min_steps` guards against an early verdict; at the end of the budget a trial at
        // rest is stable however short the budget was (a soft scene's few long steps).
        let old_enough = r.step >= self.min_steps || last;
        if !(old_enough && r.kinetic <= self.rest_energy(peak)) {
            self.hold = None;
            return None;
        }
        let how = self.settled(m, r)?;
        Some(RunEnd {
            outcome: Outcome::Stable,
            stop_reason: format!(
                "stable: Ek fell below {:e} x max(peak Ek, elastic energy) + round-off floor {how}, largest displacement {:.3e} m, at step {}",
                self.tolerance, self.max_displacement, r.step
            ),
            steps: r.step,
            failed: false,
            max_displacement: self.max_displacement,
        })
    }

    fn out_of_steps(&mut self, sim: &Simulation, reason: String) -> RunEnd {
        self.max_displacement = max_displacement(sim.model(), &self.reference);
        RunEnd {
            outcome: Outcome::Unconverged,
            stop_reason: format!("failed: did not settle; {reason}"),
            steps: sim.step(),
            failed: true,
            max_displacement: self.max_displacement,
        }
    }

    fn displacement(&self) -> f64 {
        self.max_displacement
    }
}

/// Distance of free block `i` (model order) from `reference[i]`, m.
pub(crate) fn displacement(m: &Model, reference: &[[f64; 3]], i: usize) -> f64 {
    let d = crate::dynamics::v3::sub(m.blocks.pos[i], reference[i]);
    crate::dynamics::v3::dot(d, d).sqrt()
}

/// Largest [`displacement`] of any free block, m.
fn max_displacement(m: &Model, reference: &[[f64; 3]]) -> f64 {
    (0..m.blocks.n_free)
        .map(|i| displacement(m, reference, i))
        .fold(0.0, f64::max)
}
