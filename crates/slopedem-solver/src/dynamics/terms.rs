//! Block terms: the single way in for a load on a free block.
//!
//! The block pass (seed eq. 2) sums, for every free block, the forces and moments of its
//! contacts and turns them into the new half-step momentum. Everything else that acts on a
//! block is a [`BlockTerm`]: an explicit load ([`BlockTerm::load`]: a force in N and a moment
//! in N·m added before the contact forces) or a velocity-dependent term integrated with the
//! kick ([`BlockTerm::kick_velocity`], [`BlockTerm::kick_momentum`]: the centred update
//! v(n+½) from v(n−½) and the total force). Today's users are [`Gravity`] (a load, m·g, with
//! the seismic coefficient's acceleration added: [`super::Model::body`]), [`MassDamping`] (the
//! centred update of seed eq. 1 with cβ = 0, see `damping.rs`) and
//! [`super::loads::Anchored`] (point loads and bolts, see `loads/`). Water acts on contact
//! faces, so it is a pass over the wet contacts after the contact pass instead (`loads/`,
//! `loads::water_forces`).
//!
//! The terms of a scene are a tuple type chosen once per step by the plan
//! ([`super::StepPlan`], resolved in `stepper.rs`), so the block pass is monomorphised on
//! them: no dynamic call per block per step, no allocation, and a term the scene does not have
//! is not in the kernel at all (`()` is "no term"; its methods are empty and inline away).
//!
//! ## Adding a load
//! A moving base or the internal springs of deformable blocks (water, bolts, forces and the
//! seismic coefficient are in `loads/`):
//! 1. keep its data in the [`super::Model`] (per block, or per contact and gathered per
//!    block at set-up), laid out for the step loop;
//! 2. write a type that borrows that data and implements [`BlockTerm`] (`load` for a force,
//!    `kick_*` for a term that must be integrated implicitly; at most one term of a tuple
//!    answers `kick_*`);
//! 3. add a flag to [`super::StepPlan`] (false when the scene has none, listed by
//!    `left_out`) and an arm to `Stepper::block_terms`' dispatch that puts the term in the
//!    tuple only when the flag is set.
//!
//! Forces are added to the sum in a fixed order (terms first, then contacts in gather order),
//! so results stay bit-identical across thread counts.

use super::damping::DampingMatrices;
use super::v3::{add, mat_vec, scale};

/// One term of the block pass (see the module docs). Every method has an empty default.
pub trait BlockTerm: Sync {
    /// Adds this term's force, N, and moment, N·m (world frame, about the centroid), on free
    /// block `i` of mass `mass`, kg, to `force` and `moment`.
    #[inline(always)]
    fn load(&self, _i: usize, _mass: f64, _force: &mut [f64; 3], _moment: &mut [f64; 3]) {}

    /// The new velocity v(n+½), m/s, of free block `i` from v(n−½) = `v` and the total force
    /// `force`, N, when this term integrates the translational kick itself (`half`: the
    /// opening half step); `None` leaves the explicit kick v + F·h/m.
    #[inline(always)]
    fn kick_velocity(
        &self,
        _i: usize,
        _half: bool,
        _v: [f64; 3],
        _force: [f64; 3],
    ) -> Option<[f64; 3]> {
        None
    }

    /// The rotational analogue of [`BlockTerm::kick_velocity`]: the new angular momentum
    /// L(n+½), kg·m²/s, from L(n−½) = `l` and the total moment `moment`, N·m.
    #[inline(always)]
    fn kick_momentum(
        &self,
        _i: usize,
        _half: bool,
        _l: [f64; 3],
        _moment: [f64; 3],
    ) -> Option<[f64; 3]> {
        None
    }
}

/// No term.
impl BlockTerm for () {}

/// Two terms: loads in order, the first one that integrates the kick.
impl<A: BlockTerm, B: BlockTerm> BlockTerm for (A, B) {
    #[inline(always)]
    fn load(&self, i: usize, mass: f64, force: &mut [f64; 3], moment: &mut [f64; 3]) {
        self.0.load(i, mass, force, moment);
        self.1.load(i, mass, force, moment);
    }
    #[inline(always)]
    fn kick_velocity(&self, i: usize, half: bool, v: [f64; 3], f: [f64; 3]) -> Option<[f64; 3]> {
        match self.0.kick_velocity(i, half, v, f) {
            Some(x) => Some(x),
            None => self.1.kick_velocity(i, half, v, f),
        }
    }
    #[inline(always)]
    fn kick_momentum(&self, i: usize, half: bool, l: [f64; 3], m: [f64; 3]) -> Option<[f64; 3]> {
        match self.0.kick_momentum(i, half, l, m) {
            Some(x) => Some(x),
            None => self.1.kick_momentum(i, half, l, m),
        }
    }
}

/// Gravity: the body force m·g, N (scene `gravity`, m/s²).
#[derive(Debug, Clone, Copy)]
pub struct Gravity(pub [f64; 3]);

impl BlockTerm for Gravity {
    #[inline(always)]
    fn load(&self, _i: usize, mass: f64, force: &mut [f64; 3], _moment: &mut [f64; 3]) {
        *force = add(*force, scale(self.0, mass));
    }
}

/// Mass-proportional damping (contract `control.damping.mass`): the centred update
/// v⁺ = A·v⁻ + B·F, L⁺ = A_r·L⁻ + B_r·M with the per-block matrices of `damping.rs`.
#[derive(Debug, Clone, Copy)]
pub struct MassDamping<'a>(pub &'a [DampingMatrices]);

impl BlockTerm for MassDamping<'_> {
    #[inline(always)]
    fn kick_velocity(&self, i: usize, half: bool, v: [f64; 3], f: [f64; 3]) -> Option<[f64; 3]> {
        let d = &self.0[i];
        let (a, b) = if half {
            (&d.at_half, &d.bt_half)
        } else {
            (&d.at, &d.bt)
        };
        Some(add(mat_vec(a, v), mat_vec(b, f)))
    }
    #[inline(always)]
    fn kick_momentum(&self, i: usize, half: bool, l: [f64; 3], m: [f64; 3]) -> Option<[f64; 3]> {
        let d = &self.0[i];
        let (a, b) = if half {
            (&d.ar_half, &d.br_half)
        } else {
            (&d.ar, &d.br)
        };
        Some(add(mat_vec(a, l), mat_vec(b, m)))
    }
}

/// The additive identity the force sum starts from: −0.0 + x is x for every x, so a first
/// load adds to it bit-exactly (the sum starts at that load's value).
pub(crate) const ZERO_FORCE: [f64; 3] = [-0.0; 3];
