//! Dynamics of the block system: the model laid out for the step loop (structure of arrays),
//! the [`StepPlan`] compiled from the scene, the contact kernel (lumped-point forces), the
//! integrator (central differences, seed eq. 2–3, with a free-rotor splitting for rotation),
//! damping, and the guaranteed time-step bound.
//!
//! One step is a pass over the contacts (each contact's lumped points, writing one force and
//! two moments per contact) and a pass over the free blocks (gathering those in a fixed order,
//! then integrating). Nothing is searched, hashed or allocated inside a step.

mod damping;
pub mod equilibrium;
mod integrate;
mod kernel;
mod lanes;
mod model;
mod par;
mod plan;
pub(crate) mod setup;
mod stepper;
mod timestep;
pub mod v3;

pub use integrate::free_rotor;
pub use model::{BlockState, Contacts, LumpedPoints, Model, LANES};
pub use plan::{StepPlan, StrengthLoss};
pub use setup::{build_from_blocks, build_model, build_model_taking_blocks, Built};
pub use stepper::{StepMode, Stepper};
pub use timestep::{frequency_bound, TimeStepBound};
