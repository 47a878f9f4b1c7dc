//! One integration-test binary (each tests/*.rs would link its own), with a module per area.

mod accuracy;
mod deformable;
mod earthquake;
mod fos;
mod history;
mod initial;
mod loads;
mod physics;
mod property;
mod scene_errors;
mod service;
mod setup_stop;
mod slope;
mod verdicts;
