//! slopedem: the REST service and command line around the `slopedem-solver` library.
//!
//! [`http`] (axum routes, one error type), [`store`] (every SQL statement, behind the
//! [`store::JobStore`] trait) and [`worker`] (the queue's consumers running the solver);
//! [`start`] wires them together and is what both `slopedem serve` and the integration tests
//! run. [`bench_http`] is `slopedem bench http`, the one benchmark that needs the service.

#![warn(missing_docs)]

pub mod bench_history;
pub mod bench_http;
pub mod bench_soak;
pub mod http;
pub mod net;
mod server;
pub mod store;
pub mod worker;

pub use server::*;
