//! A cooperative stop for the long loops of set-up (issue 19, item 4): polyhedra, the slope's
//! cut, the contact search, lumped-point placement and the equilibrium solve, which run before
//! the step loop and its [`crate::analysis::Observer`] ever see a step.
//!
//! The caller gives [`crate::analysis::RunOptions::interrupt`] (a sync probe, e.g. reading an
//! atomic flag) and `max_wall_seconds`; [`crate::analysis::run`] installs both in the run's own
//! rayon pool (every pool thread and the thread that enters it see the same [`Probe`]), so
//! set-up code asks [`requested`] without any parameter being threaded through it. A loop that
//! sees it stops early and returns what it has (possibly nonsense); the stage's caller,
//! [`crate::analysis::dynamic::prepare`], checks [`check`] after every stage and ends the run
//! with [`RunError::Cancelled`] or [`RunError::WallTimeExceeded`] at step 0 before anything
//! reads that output. Checks cost a thread-local read and the caller's probe; loops make them
//! once per block, cell, contact or iteration, never per step of the run.

use crate::analysis::RunError;
use std::cell::RefCell;
use std::sync::Arc;
use std::time::Instant;

/// A caller's request to stop: true when the run should end (a cancel, a shutdown). Called
/// from any of the run's threads; keep it cheap (an atomic load).
#[derive(Clone, Default)]
pub struct Interrupt(Option<Arc<dyn Fn() -> bool + Send + Sync>>);

impl Interrupt {
    /// A probe the run polls during set-up and between steps.
    pub fn new(probe: impl Fn() -> bool + Send + Sync + 'static) -> Interrupt {
        Interrupt(Some(Arc::new(probe)))
    }

    /// Whether the caller asks to stop.
    pub fn requested(&self) -> bool {
        self.0.as_ref().is_some_and(|p| p())
    }
}

impl std::fmt::Debug for Interrupt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(if self.0.is_some() {
            "Interrupt(probe)"
        } else {
            "Interrupt(none)"
        })
    }
}

/// What one run's threads poll: the caller's probe and the wall-time deadline.
#[derive(Debug, Clone, Default)]
pub struct Probe {
    /// The caller's probe.
    pub interrupt: Interrupt,
    /// When the wall-time limit passes, and the limit, s.
    pub deadline: Option<(Instant, f64)>,
}

impl Probe {
    /// The probe of a run started now with `limit_seconds` of wall time.
    pub fn new(interrupt: Interrupt, limit_seconds: Option<f64>) -> Probe {
        let deadline = limit_seconds.and_then(|s| {
            let d = std::time::Duration::try_from_secs_f64(s).ok()?;
            Some((Instant::now().checked_add(d)?, s))
        });
        Probe {
            interrupt,
            deadline,
        }
    }

    /// Why the run must stop now, if it must (at `step`).
    pub fn stop(&self, step: u64) -> Option<RunError> {
        if self.interrupt.requested() {
            return Some(RunError::Cancelled { step });
        }
        match self.deadline {
            Some((at, limit_seconds)) if Instant::now() >= at => Some(RunError::WallTimeExceeded {
                limit_seconds,
                step,
            }),
            _ => None,
        }
    }
}

thread_local! {
    static PROBE: RefCell<Option<Probe>> = const { RefCell::new(None) };
}

/// Makes `probe` the probe of the current thread (a pool thread's start handler, or the thread
/// that runs set-up outside a pool); None removes it.
pub fn install(probe: Option<Probe>) {
    PROBE.with(|p| *p.borrow_mut() = probe);
}

/// Whether the run on this thread must stop (a cancel, a shutdown, its wall time). False on a
/// thread without a probe (tests, benchmarks, a caller of a stage function alone).
pub fn requested() -> bool {
    PROBE.with(|p| p.borrow().as_ref().is_some_and(|p| p.stop(0).is_some()))
}

/// [`requested`] as the run's error, at `step`: `Err` when the run must stop.
pub fn check(step: u64) -> Result<(), RunError> {
    PROBE.with(|p| match p.borrow().as_ref().and_then(|p| p.stop(step)) {
        Some(e) => Err(e),
        None => Ok(()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicBool, Ordering};

    #[test]
    fn a_probe_reports_the_callers_stop_then_the_deadline() {
        let flag = Arc::new(AtomicBool::new(false));
        let f = flag.clone();
        install(Some(Probe::new(
            Interrupt::new(move || f.load(Ordering::Relaxed)),
            Some(3600.0),
        )));
        assert!(!requested());
        assert_eq!(check(0), Ok(()));
        flag.store(true, Ordering::Relaxed);
        assert!(requested());
        assert_eq!(check(7), Err(RunError::Cancelled { step: 7 }));
        install(Some(Probe::new(Interrupt::default(), Some(1e-9))));
        std::thread::sleep(std::time::Duration::from_millis(1));
        assert!(matches!(
            check(0),
            Err(RunError::WallTimeExceeded { step: 0, .. })
        ));
        install(None);
        assert!(!requested());
    }
}
