//! The step protocol: [`Simulation`] owns the model and the order of the passes of a step,
//! with its state explicit (modelled on rapier's `PhysicsPipeline::step`). Drivers (the
//! analysis, the benchmarks) say which steps they want to look at and what to do there;
//! none of them knows the order of kick, drift and synchronise.
//!
//! Step n (central differences, seed eq. 2–3):
//! 1. forces at x(n): the contact pass (each lumped point's spring, strength and damping);
//! 2. kick: v(n+½) = v(n−½) + F(n)·Δt/m (the opening kick is a half step, v(½) = v0 + a0·Δt/2),
//!    with the scene's block terms (gravity, mass damping, future loads: `terms.rs`);
//! 3. when the step is looked at: the state at step n is complete (kinetic energy from
//!    v(n) = (v(n−½) + v(n+½))/2, slip flags, elastic energy) and the driver's `at` runs;
//!    if it stops, velocities are synchronised to v(n) and the run ends at x(n);
//! 4. drift: x(n+1) = x(n) + v(n+½)·Δt and the free-rotor turn (fused with the kick on steps
//!    that are not looked at, a separate pass otherwise); n ← n + 1.
//!
//! What ends a run is the driver's: stop rules and the factor-of-safety trial rule live in
//! [`crate::analysis`] (`analysis::stop`, a new stop rule goes there), and the
//! [`DivergenceGuard`] is a type a driver holds and consults at looked steps.

use super::setup::Built;
use super::stepper::{StepMode, Stepper};
use super::v3;
use super::Model;
use std::ops::ControlFlow;

/// A model running under the step protocol (see the module docs).
#[derive(Debug, Clone)]
pub struct Simulation {
    built: Built,
    stepper: Stepper,
    step: u64,
    /// The step after the last looked one (the base-motion work account's start).
    last_look: u64,
}

/// The energy account of the state at a looked step, J.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnergyTotals {
    /// Kinetic energy Ek of the free blocks (seed eq. 22).
    pub kinetic: f64,
    /// Elastic energy in the lumped points' springs and deformable blocks' internal springs.
    pub elastic: f64,
    /// Work dissipated by Mohr–Coulomb slip since the start.
    pub dissipated: f64,
    /// Work done by gravity (and the seismic coefficient) since the start, Σ m·g·(x − x0).
    pub gravity_work: f64,
    /// Work done by water, point loads and bolts since the start (`loads.rs`), J.
    pub loads_work: f64,
}

impl Simulation {
    /// Starts the protocol at step 0 on `built` with time step `dt`, s (the slip and load work
    /// accounts start at zero).
    pub fn new(mut built: Built, dt: f64) -> Self {
        built.model.contacts.dissipated.fill(0.0);
        built.model.loads.work = 0.0;
        built.model.loads.water.work.fill(0.0);
        let stepper = Stepper::new(&built.model, built.plan, dt);
        Simulation {
            built,
            stepper,
            step: 0,
            last_look: 0,
        }
    }

    /// The step whose forces come next (after `at` of a looked step: that step).
    pub fn step(&self) -> u64 {
        self.step
    }

    /// Simulated time of [`Simulation::step`], s.
    pub fn time(&self) -> f64 {
        self.step as f64 * self.stepper.dt
    }

    /// The time step, s.
    pub fn dt(&self) -> f64 {
        self.stepper.dt
    }

    /// The model and its bookkeeping.
    pub fn built(&self) -> &Built {
        &self.built
    }

    /// The model.
    pub fn model(&self) -> &Model {
        &self.built.model
    }

    /// Ends the protocol, handing the model back.
    pub fn into_built(self) -> Built {
        self.built
    }

    /// Runs one step (see the module docs). When `look`, `at` sees the complete state at this
    /// step; `Break` ends the run there (velocities synchronised to the step) and is returned.
    pub fn advance<B>(
        &mut self,
        look: bool,
        at: impl FnOnce(&Self) -> ControlFlow<B>,
    ) -> ControlFlow<B> {
        let mode = StepMode {
            save: look,
            energy: look,
            track: look,
            drift: !look,
        };
        let first = self.step == 0;
        let m = &mut self.built.model;
        if let Some(rec) = &m.loads.base {
            m.loads.base_now = rec.acceleration(self.step as f64 * self.stepper.dt);
        }
        self.stepper.forces_and_kick(m, first, mode);
        if look {
            self.base_work();
            if let ControlFlow::Break(b) = at(self) {
                self.stepper.synchronise(&mut self.built.model);
                return ControlFlow::Break(b);
            }
            self.stepper.drift(&mut self.built.model);
        }
        self.step += 1;
        ControlFlow::Continue(())
    }

    /// Adds the work of the base motion's inertial force −m·a since the last looked step to the
    /// loads' account: −a·Σ m·v at the half-step velocities, times the steps since then × dt.
    fn base_work(&mut self) {
        let m = &mut self.built.model;
        if m.loads.base.is_none() {
            return;
        }
        let b = &m.blocks;
        let mut p = [0.0; 3];
        for i in 0..b.n_free {
            p = v3::add(p, v3::scale(b.vel[i], b.mass[i]));
        }
        let steps = (self.step + 1 - self.last_look) as f64;
        m.loads.work -= v3::dot(m.loads.base_now, p) * steps * self.stepper.dt;
        self.last_look = self.step + 1;
    }

    /// The energy account at a looked step (inside `at`).
    pub fn totals(&self) -> EnergyTotals {
        let m = &self.built.model;
        EnergyTotals {
            kinetic: m.blocks.kinetic.iter().sum(),
            elastic: m.contacts.elastic.iter().sum::<f64>() + m.deformable.elastic_energy(),
            dissipated: m.contacts.dissipated.iter().sum(),
            gravity_work: gravity_work(m),
            loads_work: m.loads.work(),
        }
    }

    /// Kinetic energy of the initial state, Σ ½·m·|v0|² + ½·L0·ω0, J.
    pub fn initial_kinetic(&self) -> f64 {
        let b = &self.built.model.blocks;
        (0..b.n_free)
            .map(|i| {
                let v = b.vel[i];
                let mut e = 0.5 * b.mass[i] * v3::dot(v, v);
                e += 0.5 * v3::dot(b.ang_mom[i], b.omega[i]);
                e
            })
            .sum()
    }
}

/// Work done by gravity since set-up, Σ m·g·(x − x0), J.
fn gravity_work(m: &Model) -> f64 {
    let b = &m.blocks;
    (0..b.n_free)
        .map(|i| b.mass[i] * v3::dot(m.static_body(), v3::sub(b.pos[i], b.pos0[i])))
        .sum()
}

/// The divergence guard: a run has diverged when its mechanical energy plus the work
/// dissipated by slip exceeds the energy put in (initial motion and overlaps, gravity's work)
/// by more than [`DivergenceGuard::SHARE`] of all the energy that has been in play, or when
/// its state is not finite. A stable leapfrog run keeps that balance to O((ω·Δt)²); an
/// unstable mode grows geometrically and crosses it within a few checks.
#[derive(Debug, Clone)]
pub struct DivergenceGuard {
    /// Energy put in by the initial state (motion and overlaps), J.
    budget: f64,
    /// The largest energy in play so far, J.
    in_play: f64,
    /// An energy scale for "nothing should move", Σ m·(|g|·L + |v0|²), J.
    scale: f64,
}

/// Why the guard tripped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Divergence {
    /// Energy that appeared without a source, J (non-finite for a non-finite state).
    pub gained: f64,
    /// Energy in play, J.
    pub in_play: f64,
    /// Kinetic energy at the step, J.
    pub kinetic: f64,
}

impl DivergenceGuard {
    /// Share of the energy in play that may appear without a source.
    pub const SHARE: f64 = 0.2;
    /// Steps between checks at most (a driver also checks at its records): an unstable mode
    /// grows by a bounded factor per step, so a short interval catches it while the state is
    /// still finite.
    pub const MAX_INTERVAL: u64 = 16;

    /// The guard of a simulation at its start.
    pub fn new(sim: &Simulation) -> Self {
        let built = sim.built();
        let m = &built.model;
        let b = &m.blocks;
        let g = v3::dot(m.static_body(), m.static_body()).sqrt();
        let scale: f64 = (0..b.n_free)
            .map(|i| b.mass[i] * (g * built.length_scale + v3::dot(b.vel[i], b.vel[i])))
            .sum();
        DivergenceGuard {
            budget: sim.initial_kinetic() + built.initial_elastic_energy,
            in_play: 0.0,
            scale: scale.max(1e-300),
        }
    }

    /// Checks the energy account of a looked step.
    pub fn check(&mut self, t: &EnergyTotals) -> Result<(), Divergence> {
        let work = t.gravity_work + t.loads_work;
        let (ek, elastic, dissipated) = (t.kinetic, t.elastic, t.dissipated);
        let gained = ek + elastic + dissipated - work - self.budget;
        self.in_play = self
            .in_play
            .max(ek + elastic + dissipated + work.abs())
            .max(self.budget);
        if !(ek.is_finite() && elastic.is_finite())
            || gained > Self::SHARE * self.in_play + 1e-9 * self.scale
        {
            return Err(Divergence {
                gained,
                in_play: self.in_play,
                kinetic: ek,
            });
        }
        Ok(())
    }
}

impl Divergence {
    /// The stop reason: the step, and the fastest (or first non-finite) block.
    pub fn reason(&self, sim: &Simulation) -> String {
        let built = sim.built();
        let b = &built.model.blocks;
        let (n, time) = (sim.step(), sim.time());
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
        let (ek, gained, in_play) = (self.kinetic, self.gained, self.in_play);
        if !ek.is_finite() || !gained.is_finite() {
            format!("diverged at step {n} (t = {time:.6e} s): non-finite state in block \"{id}\"")
        } else {
            format!(
                "diverged at step {n} (t = {time:.6e} s): {gained:.4e} J of energy appeared without a source ({:.0}% of the {in_play:.4e} J in play; kinetic {ek:.4e} J); fastest block \"{id}\"",
                100.0 * gained / in_play.max(1e-300)
            )
        }
    }
}
