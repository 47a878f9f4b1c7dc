//! slopedem: a face-to-face discrete element solver for rigid convex polyhedral rock blocks
//! (Li & Wang 2004, "Selection study of computational parameters for DEM in geomechanics"),
//! and the service that runs it.
//!
//! The solver is a pure, synchronous library: [`scene`] reads and validates the scene
//! document, [`geometry`] holds convex polyhedra and their mass properties, [`contact`] finds
//! the contact faces at set-up and places their lumped points, [`joint`] resolves joint
//! stiffness and strength, [`dynamics`] compiles a [`dynamics::StepPlan`] and integrates the
//! motion, [`analysis`] drives a run and its stop criteria, and [`result`] is the document it
//! returns. [`service`] (HTTP + SQLite) and [`bench`] wrap it; nothing in the solver modules
//! knows about either.

pub mod analysis;
pub mod bench;
pub mod contact;
pub mod dynamics;
pub mod geometry;
pub mod joint;
pub mod result;
pub mod scene;
pub mod service;

/// Version of the solver, stored with every job and printed in every result.
pub const SOLVER_VERSION: &str = env!("CARGO_PKG_VERSION");
