//! The passes of one step, with the [`StepPlan`]'s choices resolved to monomorphised kernels.
//! Their order (kick, drift, synchronise) is [`super::Simulation`]'s alone.

use super::deformable::{group_flags, internal_pass, Internal};
use super::integrate::{self, KickMode};
use super::kernel::contact_pass;
use super::loads::{anchor_pass, water_pass, Anchored};
use super::model::Model;
use super::par::chunk_bounds;
use super::plan::StepPlan;
use super::terms::{Gravity, MassDamping};

/// Contacts per parallel task (fixed, so results never depend on the thread count).
const CONTACT_CHUNK: usize = 512;
/// Free blocks per parallel task.
const BLOCK_CHUNK: usize = 1024;
/// What a step must compute besides the motion itself.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct StepMode {
    /// Save the pre-kick velocities (the step may be the last).
    pub save: bool,
    /// Per-block kinetic energy at the step.
    pub energy: bool,
    /// Slip bookkeeping and sliding flags.
    pub track: bool,
    /// Drift in the same pass (a step that cannot be the last).
    pub drift: bool,
}

/// Runs steps of a model with a fixed plan and time step.
#[derive(Debug, Clone)]
pub(crate) struct Stepper {
    /// Time step, s.
    pub(crate) dt: f64,
    /// The plan.
    pub(crate) plan: StepPlan,
    contact_chunks: Vec<usize>,
    block_chunks: Vec<usize>,
}

impl Stepper {
    /// Prepares the fixed parallel chunks of `model`. A model of at most one chunk (under
    /// about 2,000 LPs) steps on the calling thread; measured on this 2-core machine (issue
    /// 20), two threads beat one from the first size with two chunks (the 7³ grid) up, so no
    /// larger size is forced onto one thread.
    pub(crate) fn new(model: &Model, plan: StepPlan, dt: f64) -> Self {
        Stepper {
            dt,
            plan,
            contact_chunks: chunk_bounds(model.n_contacts(), CONTACT_CHUNK),
            block_chunks: chunk_bounds(model.blocks.n_free, BLOCK_CHUNK),
        }
    }

    /// Forces at the current positions, then the kick of every free block (and its drift, when
    /// `mode.drift`). `first` marks the opening half-step kick (no shear increment yet).
    pub(crate) fn forces_and_kick(&self, m: &mut Model, first: bool, mode: StepMode) {
        let dt_shear = if first { 0.0 } else { self.dt };
        let p = self.plan;
        let track = mode.track && p.sliding_flags;
        if p.deformable {
            if p.rotation {
                internal_pass::<true>(m)
            } else {
                internal_pass::<false>(m)
            }
        }
        macro_rules! pass {
            ($r:literal, $c:literal, $d:literal, $t:literal) => {
                contact_pass::<$r, $c, $d, $t>(
                    &m.blocks,
                    &mut m.contacts,
                    &mut m.lps,
                    &self.contact_chunks,
                    dt_shear,
                    p.strength_loss,
                )
            };
        }
        match (p.rotation, p.cohesion, p.contact_damping, track) {
            (false, false, false, false) => pass!(false, false, false, false),
            (false, false, false, true) => pass!(false, false, false, true),
            (false, false, true, false) => pass!(false, false, true, false),
            (false, false, true, true) => pass!(false, false, true, true),
            (false, true, false, false) => pass!(false, true, false, false),
            (false, true, false, true) => pass!(false, true, false, true),
            (false, true, true, false) => pass!(false, true, true, false),
            (false, true, true, true) => pass!(false, true, true, true),
            (true, false, false, false) => pass!(true, false, false, false),
            (true, false, false, true) => pass!(true, false, false, true),
            (true, false, true, false) => pass!(true, false, true, false),
            (true, false, true, true) => pass!(true, false, true, true),
            (true, true, false, false) => pass!(true, true, false, false),
            (true, true, false, true) => pass!(true, true, false, true),
            (true, true, true, false) => pass!(true, true, true, false),
            (true, true, true, true) => pass!(true, true, true, true),
        }
        if p.water {
            if p.rotation {
                water_pass::<true>(m, &self.contact_chunks, dt_shear)
            } else {
                water_pass::<false>(m, &self.contact_chunks, dt_shear)
            }
        }
        if p.anchors {
            anchor_pass(m, dt_shear);
        }
        let km = KickMode {
            first,
            save: mode.save,
            energy: mode.energy,
            track,
            drift: mode.drift,
        };
        self.block_terms(m, km);
        if p.deformable && track {
            group_flags(m);
        }
    }

    /// The block pass with the scene's [`super::terms::BlockTerm`]s: the plan picks the tuple
    /// of terms, and the pass is monomorphised on it (a new load adds a flag and an arm here).
    fn block_terms(&self, m: &mut Model, km: KickMode) {
        let md = self.plan.mass_damping && !m.mass_damping.is_empty();
        let gravity = Gravity(m.body());
        let (b, c) = (&mut m.blocks, &m.contacts);
        let damping = MassDamping(&m.mass_damping);
        let anchored = Anchored::of(&m.loads);
        let internal = Internal(&m.deformable.force);
        let (dt, ch) = (self.dt, &self.block_chunks[..]);
        macro_rules! pass {
            ($rot:literal, $terms:expr) => {
                integrate::block_pass::<$rot, _>(b, c, &$terms, dt, ch, km)
            };
        }
        // Loads first, then the one term that integrates the kick (mass damping).
        macro_rules! damped {
            ($rot:literal, $loads:expr) => {
                if md {
                    pass!($rot, (gravity, ($loads, damping)))
                } else {
                    pass!($rot, (gravity, ($loads, ())))
                }
            };
        }
        macro_rules! loads {
            ($rot:literal) => {
                match (self.plan.anchors, self.plan.deformable) {
                    (false, false) => damped!($rot, ()),
                    (true, false) => damped!($rot, anchored),
                    (false, true) => damped!($rot, internal),
                    (true, true) => damped!($rot, (anchored, internal)),
                }
            };
        }
        if self.plan.rotation {
            loads!(true)
        } else {
            loads!(false)
        }
    }

    /// Moves every free block over one step with its new half-step velocities.
    pub(crate) fn drift(&self, m: &mut Model) {
        if self.plan.rotation {
            integrate::drift::<true>(&mut m.blocks, self.dt, &self.block_chunks)
        } else {
            integrate::drift::<false>(&mut m.blocks, self.dt, &self.block_chunks)
        }
    }

    /// Ends the run on the step just kicked (which must have had `save`): velocities at the
    /// step itself.
    pub(crate) fn synchronise(&self, m: &mut Model) {
        integrate::synchronise(&mut m.blocks, self.plan.rotation)
    }
}
