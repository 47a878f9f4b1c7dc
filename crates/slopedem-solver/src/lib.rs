//! slopedem-solver: a face-to-face discrete element solver for rigid convex polyhedral rock
//! blocks and the seed's deformable 25-point boxes (Li & Wang 2004, "Selection study of
//! computational parameters for DEM in geomechanics").
//!
//! A pure, synchronous library: it knows nothing of HTTP, SQL or async. [`scene`] reads and
//! validates the scene document, [`slope`] cuts a slope form into blocks, [`assembly`] turns
//! either form into the blocks and contact faces set-up starts from, [`geometry`] holds convex polyhedra and their mass
//! properties, [`contact`] finds the contact faces at set-up and places their lumped points,
//! [`deformable`] is the BPEC mass–spring system of a deformable box,
//! [`joint`] resolves joint stiffness and strength, [`dynamics`] compiles a
//! [`dynamics::StepPlan`] and integrates the motion, [`analysis`] drives a run and its stop
//! criteria, and [`result`] is the document it returns. The `slopedem` service and CLI and
//! the `slopedem-bench` benchmarks wrap it.

#![warn(missing_docs)]
#![deny(unsafe_op_in_unsafe_fn)]

pub mod analysis;
pub mod assembly;
pub mod budget;
pub mod contact;
pub mod deformable;
pub mod dynamics;
pub mod finite;
pub mod geometry;
pub mod interrupt;
pub mod joint;
pub mod loads;
pub mod memory;
pub mod result;
pub mod scene;
pub mod slope;

/// Version of the solver, stored with every job and printed in every result.
pub const SOLVER_VERSION: &str = env!("CARGO_PKG_VERSION");
