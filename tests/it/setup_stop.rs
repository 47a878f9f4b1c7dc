//! Issue 19, item 4: set-up (polyhedra, the contact search, lumped points, the equilibrium
//! solve) stops on the caller's probe and on the wall-time limit, ending the run at step 0,
//! instead of running to its end first. The scene is 29,791 coincident boxes, which the
//! service rejects at validation; built here without validation, its contact search is
//! quadratic (78 s in the issue).

use slopedem_solver::analysis::{run, NoObserver, RunError, RunOptions};
use slopedem_solver::interrupt::Interrupt;
use slopedem_solver::scene::Scene;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// 29,791 copies of one box on a fixed base, not validated.
fn coincident_boxes() -> Scene {
    let mut v: serde_json::Value =
        serde_json::from_str(include_str!("../../examples/sliding-block.json")).unwrap();
    let b1 = v["blocks"][1].clone();
    let mut blocks = vec![v["blocks"][0].clone()];
    for i in 0..29_791 {
        let mut b = b1.clone();
        b["id"] = format!("c{i}").into();
        blocks.push(b);
    }
    v["blocks"] = serde_json::Value::Array(blocks);
    serde_json::from_value(v).expect("the document deserialises")
}

fn options(interrupt: Interrupt, max_wall_seconds: Option<f64>) -> RunOptions {
    RunOptions {
        threads: Some(2),
        max_wall_seconds,
        stream_energy: true,
        max_history_records: None,
        interrupt,
    }
}

#[test]
fn a_stop_request_ends_set_up_at_step_0() {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    let stopper = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(500));
        f.store(true, Ordering::Relaxed);
        Instant::now()
    });
    let probe = {
        let flag = flag.clone();
        Interrupt::new(move || flag.load(Ordering::Relaxed))
    };
    let r = run(coincident_boxes(), &options(probe, None), &mut NoObserver);
    let asked = stopper.join().unwrap();
    assert_eq!(r.err(), Some(RunError::Cancelled { step: 0 }));
    let late = asked.elapsed();
    assert!(
        late < Duration::from_secs(2),
        "stopped {late:?} after asked"
    );
}

#[test]
fn the_wall_time_limit_ends_set_up_at_step_0() {
    let t0 = Instant::now();
    let r = run(
        coincident_boxes(),
        &options(Interrupt::default(), Some(0.5)),
        &mut NoObserver,
    );
    assert!(
        matches!(r, Err(RunError::WallTimeExceeded { step: 0, .. })),
        "{:?}",
        r.err()
    );
    assert!(t0.elapsed() < Duration::from_secs(3), "{:?}", t0.elapsed());
}

/// Cancels at the first step of a strength-reduction trial it is told of (trial >= 1).
#[derive(Default)]
struct CancelInATrial {
    records: u64,
}

impl slopedem_solver::analysis::Observer for CancelInATrial {
    fn on_energy(&mut self, _trial: u32, _record: &slopedem_solver::result::EnergyRecord) {
        self.records += 1;
    }
    fn on_step(
        &mut self,
        p: &slopedem_solver::analysis::Progress,
    ) -> slopedem_solver::analysis::Control {
        if p.trial >= 1 && p.step > 0 {
            slopedem_solver::analysis::Control::Cancel
        } else {
            slopedem_solver::analysis::Control::Continue
        }
    }
}

#[test]
fn a_streaming_search_tells_its_observer_while_trials_run() {
    // Streaming, a trial's steps and records reach the caller's observer as the trial runs
    // (nothing is held until the round ends), so a cancel stops the trial mid-run.
    let scene = crate::fos::cohesive_slab_fos_scene().0.to_string();
    let scene = slopedem_solver::scene::parse_scene(&scene).unwrap();
    let mut o = CancelInATrial::default();
    let r = run(scene.clone(), &options(Interrupt::default(), None), &mut o);
    match r {
        Err(RunError::Cancelled { step }) => assert!(step > 0, "cancelled at step {step}"),
        other => panic!("{:?}", other.err()),
    }
    // Not streaming (the behaviour before, and still `slopedem run`'s), each trial's calls
    // are recorded and replayed in trial order once its round ends: the observer never sees
    // a trial's steps, so it cannot stop one, and the search runs to its end.
    let mut o = CancelInATrial::default();
    let mut opts = options(Interrupt::default(), None);
    opts.stream_energy = false;
    let doc = run(scene, &opts, &mut o).expect("the search ends");
    assert!(doc.fos.is_some() && o.records > 0);
}
