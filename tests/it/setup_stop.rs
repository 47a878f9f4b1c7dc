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
