//! Drivers: one dynamic run of a scene (and, later, factor-of-safety searches), with the stop
//! criteria of the seed paper (eq. 24, 25), divergence detection and the result document.
//!
//! A caller (the CLI, the service's worker, a benchmark) passes an [`Observer`] that sees the
//! energy records and slide-flag transitions as they happen and can cancel the run.

pub mod dynamic;
pub mod fos;

use crate::result::{EnergyRecord, ResultDoc};
use crate::scene::Analysis;
use crate::scene::{Scene, SceneError};

/// What a caller can tell the running solver after each step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Control {
    /// Keep going.
    Continue,
    /// Stop now; the run ends with [`RunError::Cancelled`].
    Cancel,
}

/// Live progress of a run, passed to [`Observer::on_step`] after every step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Steps done.
    pub step: u64,
    /// Simulated time, s.
    pub time: f64,
    /// Kinetic energy at the last record, J.
    pub kinetic: f64,
    /// Strength-reduction trial index (0 for a dynamic run and the equilibrium stage).
    pub trial: u32,
    /// Current [stable, failed] bracket of a factor-of-safety search.
    pub bracket: Option<[f64; 2]>,
}

/// Sees a run as it happens. Every method has a no-op default.
pub trait Observer: Send {
    /// A new energy record (in step order).
    fn on_energy(&mut self, _trial: u32, _record: &EnergyRecord) {}
    /// Block `block` (index into the result's block list, id `id`) changed its sliding flag
    /// at `step`. Flags start false for every block at step 0.
    fn on_slide_flag(&mut self, _trial: u32, _step: u64, _block: usize, _id: &str, _sliding: bool) {
    }
    /// Called after every step; return [`Control::Cancel`] to stop. Keep it cheap (it runs
    /// every step): rate-limit any I/O inside.
    fn on_step(&mut self, _progress: &Progress) -> Control {
        Control::Continue
    }
}

/// An observer that ignores everything.
pub struct NoObserver;
impl Observer for NoObserver {}

/// How to run, beyond what the scene says.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Threads for the step loop (None: all cores). Results do not depend on it.
    pub threads: Option<usize>,
    /// Wall-clock limit in seconds (the smaller of this and `control.max_wall_seconds` applies).
    pub max_wall_seconds: Option<f64>,
}

/// Why a run produced no result document.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RunError {
    /// The scene was rejected during set-up (e.g. a slope that cuts into no blocks).
    #[error("{0}")]
    Scene(#[from] SceneError),
    /// The observer cancelled the run.
    #[error("cancelled at step {step}")]
    Cancelled {
        /// Step at which it stopped.
        step: u64,
    },
    /// The wall-time limit was reached.
    #[error("wall-time limit of {limit_seconds} s reached at step {step}")]
    WallTimeExceeded {
        /// The limit, s.
        limit_seconds: f64,
        /// Step at which it stopped.
        step: u64,
    },
    /// The thread pool could not be built.
    #[error("thread pool: {0}")]
    ThreadPool(String),
}

/// Runs a validated scene to its end and returns the result document.
pub fn run(
    scene: &Scene,
    options: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<ResultDoc, RunError> {
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(t) = options.threads {
        builder = builder.num_threads(t.max(1));
    }
    let pool = builder
        .build()
        .map_err(|e| RunError::ThreadPool(e.to_string()))?;
    pool.install(|| match scene.control.analysis {
        Analysis::Dynamic => dynamic::run_dynamic(scene, options, observer),
        Analysis::Fos => fos::run_fos(scene, options, observer),
    })
}
