//! Integration tests of the REST service (issue 3): each test starts the real server on
//! 127.0.0.1:0 with a temporary SQLite file or PostgreSQL database (every store-dependent
//! test runs on both, see `harness::both_stores!`) and talks HTTP to it; every JSON response is
//! checked against openapi.yaml by the harness.

mod bad_input;
mod browser;
mod deformable;
mod faults;
mod generated_client;
mod geometry;
mod harness;
mod history;
mod hygiene;
mod lifecycle;
mod limits;
mod load;
mod openapi;
mod pg;
mod pg_hosts;
mod pg_store;
mod process;
mod store;
mod streaming;
