//! Drivers: one dynamic run of a scene and factor-of-safety searches, with the stop rules of
//! the seed paper (eq. 24, 25) and of strength-reduction trials ([`stop`]), the divergence
//! guard and the result document; and the kinematic / limit-equilibrium check of slope scenes
//! ([`kinematics`]). Every run goes through [`dynamic::drive`], which drives a
//! [`crate::dynamics::Simulation`] (the one place the step protocol lives).
//!
//! A caller (the CLI, the service's worker, a benchmark) passes an [`Observer`] that sees the
//! energy records and slide-flag transitions as they happen and can cancel the run.

pub mod dynamic;
pub mod fos;
pub mod history;
pub mod kinematics;
pub mod stop;

use crate::geometry::GeometryDoc;
use crate::result::{EnergyRecord, ResultDoc};
use crate::scene::Analysis;
use crate::scene::{Scene, SceneError};
pub use history::HistoryFrame;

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
    /// Whether [`Observer::on_geometry`] should be called (building the document costs a
    /// pass over every polyhedron, so only observers that store it ask for it).
    fn wants_geometry(&self) -> bool {
        false
    }
    /// Every block's polyhedron at set-up (contract 1.1 §5), once per run, after the blocks
    /// are assembled and before the model is built.
    fn on_geometry(&mut self, _geometry: &GeometryDoc) {}
    /// The recorded blocks' states at one history step (contract 1.1 §4, `control.history`),
    /// in step order within a trial.
    fn on_history(&mut self, _frame: &HistoryFrame<'_>) {}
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
    /// Energy records and block histories go to the observer only: no run keeps them, and
    /// the result's `energy` and `histories` stay empty (the service stores them as they come
    /// and assembles `/result` from its store, issue 19 item 1). Off (the default): the
    /// result holds them.
    pub stream_energy: bool,
    /// Refuse, before the first step, a `control.history` that could store more records
    /// than this (None: no limit). See `history::check_budget`.
    pub max_history_records: Option<u64>,
    /// The caller's stop probe, polled through set-up (polyhedra, the cut, the contact search,
    /// lumped points, the equilibrium solve) and between steps of every run and trial: when it
    /// says stop, the run ends with [`RunError::Cancelled`] (step 0 during set-up). The wall
    /// time (`max_wall_seconds`) is checked at the same places. See [`crate::interrupt`].
    pub interrupt: crate::interrupt::Interrupt,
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

/// Runs a validated scene to its end and returns the result document. The run owns its
/// scene: its block list is released once the model is built (the run needs only the
/// model; for a million blocks that is ~300 MB less held through the run), and a
/// factor-of-safety search keeps the equilibrium model it re-runs its trials from.
/// `diagnostics.settings.scene_hash` is the whole scene's.
pub fn run(
    scene: Scene,
    options: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<ResultDoc, RunError> {
    let hash = scene.canonical_hash();
    let limit = match (options.max_wall_seconds, scene.control.max_wall_seconds) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    };
    let probe = crate::interrupt::Probe::new(options.interrupt.clone(), limit);
    let pool = thread_pool(options, probe)?;
    pool.install(|| {
        let mut doc = match scene.control.analysis {
            Analysis::Dynamic => dynamic::run_dynamic(scene, hash, options, observer),
            Analysis::Fos => fos::run_fos(scene, hash, options, observer),
        }?;
        attach_kinematics(&mut doc);
        Ok(doc)
    })
}

/// The thread pool a run works in (`options.threads`, else one thread per core), each of its
/// threads polling `probe` ([`crate::interrupt`]).
fn thread_pool(
    options: &RunOptions,
    probe: crate::interrupt::Probe,
) -> Result<rayon::ThreadPool, RunError> {
    let mut builder = rayon::ThreadPoolBuilder::new()
        .start_handler(move |_| crate::interrupt::install(Some(probe.clone())))
        .exit_handler(|_| crate::interrupt::install(None));
    if let Some(t) = options.threads {
        builder = builder.num_threads(t.max(1));
    }
    builder
        .build()
        .map_err(|e| RunError::ThreadPool(e.to_string()))
}

/// Share by which the strength-reduction factor and the lowest limit-equilibrium factor may
/// differ before the result warns (issue 7).
pub const FOS_LE_DISAGREEMENT: f64 = 0.05;

/// Warns, in a result with the kinematic and limit-equilibrium check of a slope scene (made at
/// set-up from the run's own assembly), where the strength-reduction factor and the lowest
/// limit-equilibrium factor disagree by more than [`FOS_LE_DISAGREEMENT`].
fn attach_kinematics(doc: &mut ResultDoc) {
    let Some(k) = doc.kinematics.take() else {
        return;
    };
    if let Some(e) = &k.error {
        doc.diagnostics
            .warnings
            .push(format!("kinematics: no limit-equilibrium check ({e})"));
    }
    let le = k.summary.as_ref().and_then(|s| s.min_factor.as_ref());
    // Only a bracketed factor is compared: at either end of the search range it is a bound.
    let bracketed = doc.fos.as_ref().filter(|f| f.bracket[0] < f.bracket[1]);
    if let (Some(f), Some(le)) = (bracketed, le) {
        let le_f = le.factor;
        // Relative to the limit-equilibrium factor; a falling body (0) against the larger.
        let base = if le_f > 0.0 { le_f } else { f.factor.abs() };
        let gap = (f.factor - le_f).abs() / base.max(1e-12);
        if gap > FOS_LE_DISAGREEMENT {
            doc.diagnostics.warnings.push(format!(
                "fos: strength reduction gives {:.3} but limit equilibrium gives {le_f:.3} ({} of block(s) {}), {:.1}% apart: the strength-reduction factor covers the whole slope and progressive or multi-block mechanisms, limit equilibrium one removable body with its neighbours fixed",
                f.factor,
                le.mode,
                le.blocks.join(", "),
                100.0 * gap
            ));
        }
    }
    doc.kinematics = Some(k);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::parse_scene;

    /// A result document as JSON without its wall-clock timings (`*_seconds`).
    fn without_timings(doc: &ResultDoc) -> serde_json::Value {
        fn strip(v: &mut serde_json::Value) {
            match v {
                serde_json::Value::Object(m) => {
                    m.retain(|k, _| !k.ends_with("_seconds"));
                    m.values_mut().for_each(strip);
                }
                serde_json::Value::Array(a) => a.iter_mut().for_each(strip),
                _ => {}
            }
        }
        let mut v = serde_json::to_value(doc).expect("result serialises");
        strip(&mut v);
        v
    }

    #[test]
    fn a_run_releases_the_block_list_and_keeps_the_whole_scene_hash() {
        let scene =
            parse_scene(include_str!("../../../../examples/stack-of-five.json")).expect("scene");
        let first = run(scene.clone(), &RunOptions::default(), &mut NoObserver).expect("run");
        let again = run(scene.clone(), &RunOptions::default(), &mut NoObserver).expect("run");
        assert_eq!(without_timings(&again), without_timings(&first));
        assert_eq!(
            again.diagnostics.settings.scene_hash,
            scene.canonical_hash(),
            "the hash is the whole scene's"
        );
        // Set-up really takes the list: the prepared scene has no blocks.
        let p = dynamic::prepare(scene.clone()).expect("prepare");
        assert!(p.scene.blocks.is_none());
        assert_eq!(
            p.built.ids.len(),
            scene.blocks.as_ref().map_or(0, |b| b.len())
        );
    }

    /// examples/planar-slope.json (one 35/090 plane daylighting, φ 30, c 0) as `analysis`.
    fn planar_slope(analysis: &str) -> Scene {
        let mut v: serde_json::Value =
            serde_json::from_str(include_str!("../../../../examples/planar-slope.json"))
                .expect("json");
        v["control"]["analysis"] = serde_json::json!(analysis);
        v["control"]["duration"] = serde_json::json!(0.3);
        v["control"]["fos"] = serde_json::json!({ "tolerance": 0.05, "min": 0.5, "max": 2.0 });
        parse_scene(&v.to_string()).expect("scene")
    }

    #[test]
    fn a_slope_result_carries_kinematics_and_warns_when_the_factors_disagree() {
        let scene = planar_slope("fos");
        let mut doc = run(scene.clone(), &RunOptions::default(), &mut NoObserver).expect("run");
        let k = doc.kinematics.clone().expect("kinematics");
        let le = k
            .summary
            .as_ref()
            .and_then(|s| s.min_factor.as_ref())
            .expect("a removable block")
            .factor;
        let f = doc.fos.as_ref().expect("fos").factor;
        let compared = |d: &ResultDoc| {
            d.diagnostics
                .warnings
                .iter()
                .any(|w| w.contains("limit equilibrium gives"))
        };
        assert_eq!(compared(&doc), (f - le).abs() > FOS_LE_DISAGREEMENT * le);
        // Move the factor 10% away: the warning names both numbers.
        doc.diagnostics.warnings.clear();
        doc.fos.as_mut().unwrap().factor = 1.1 * le;
        attach_kinematics(&mut doc);
        let w = doc
            .diagnostics
            .warnings
            .iter()
            .find(|w| w.contains("limit equilibrium gives"))
            .expect("warning");
        assert!(
            w.contains(&format!("{:.3}", 1.1 * le)) && w.contains(&format!("{le:.3}")),
            "{w}"
        );
        // A factor that is only a bound (stable even at fos.max) is not compared.
        doc.diagnostics.warnings.clear();
        let f = doc.fos.as_mut().unwrap();
        f.bracket = [2.0, 2.0];
        f.factor = 2.0;
        attach_kinematics(&mut doc);
        assert!(!compared(&doc), "{:?}", doc.diagnostics.warnings);
        // A dynamic run of the same slope carries the report too, with nothing to compare.
        let dynamic = run(
            planar_slope("dynamic"),
            &RunOptions::default(),
            &mut NoObserver,
        )
        .expect("run");
        assert_eq!(dynamic.kinematics.as_ref(), Some(&k));
        assert!(!compared(&dynamic));
    }
}
