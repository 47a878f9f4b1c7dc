//! Dynamics of the block system: the model laid out for the step loop (structure of arrays),
//! the [`StepPlan`] compiled from the scene, the [`Simulation`] that owns the step protocol
//! (the order of forces, kick, drift and synchronise), the contact kernel (lumped-point
//! forces), the integrator (central differences, seed eq. 2–3, with a free-rotor splitting
//! for rotation), the [`BlockTerm`]s (gravity, mass damping: the one way in for a load), the
//! [`DivergenceGuard`] and the guaranteed time-step bound.
//!
//! Where things go: the static loads of `loads` are in [`loads`] (water in the contact pass,
//! forces and bolts through the [`loads::Anchored`] term, the seismic coefficient with
//! gravity); a new load on the blocks (a moving base, deformable blocks' springs) is a
//! [`BlockTerm`] (see [`terms`]); a new stop rule
//! is an `analysis::stop::StopRule`; neither touches the protocol in [`Simulation::advance`].
//!
//! One step is a pass over the contacts (each contact's lumped points, writing one force and
//! two moments per contact) and a pass over the free blocks (gathering those in a fixed order,
//! then integrating). Nothing is searched, hashed or allocated inside a step.

mod damping;
pub mod deformable;
pub mod equilibrium;
mod integrate;
mod kernel;
mod lanes;
pub mod loads;
mod model;
mod par;
mod plan;
pub(crate) mod setup;
mod simulation;
pub mod start;
mod stepper;
pub mod terms;
mod timestep;
pub mod v3;

pub use integrate::free_rotor;
pub(crate) use integrate::world_omega;
pub use model::{BlockState, Contacts, LumpedPoints, Model, LANES};
pub use plan::{StepPlan, StrengthLoss};
pub use setup::{build_model, Built};
pub use simulation::{Divergence, DivergenceGuard, EnergyTotals, Simulation};
pub use start::{start_from_equilibrium, static_loads, Start};
pub use terms::{BlockTerm, Gravity, MassDamping};
pub use timestep::{frequency_bound, TimeStepBound};
