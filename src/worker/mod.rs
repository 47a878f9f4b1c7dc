//! The queue's consumers: `--workers N` tasks, each claiming one job at a time and running its
//! solver on a blocking thread (`spawn_blocking`), where [`slopedem_solver::analysis::run`] enters its own
//! rayon pool of `--threads` threads, so solver threads never starve tokio; meanwhile a writer
//! task stores the job's history in batched transactions.
//!
//! A job attempt ends in exactly one of: done (result stored), failed (reason stored),
//! cancelled (on request), or requeued (server shutdown, store failure; partial history
//! removed). Wall-time limits (`--max-job-seconds`, `control.max_wall_seconds`) end it as failed.

mod observer;

pub use observer::{JobObserver, Seen, StopCause, StopFlag};

use crate::store::{
    ClaimedJob, DynStore, Finish, JobProgress, LeaseState, ProgressBatch, Requeued,
};
use slopedem_solver::analysis::{RunError, RunOptions};
use slopedem_solver::result::ResultDoc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::sync::{mpsc, watch, Notify};
use tokio::task::JoinHandle;

/// How often a running job's row is read for a cancel request on a store without leases.
const CANCEL_POLL: Duration = Duration::from_millis(250);

/// How the workers behave.
#[derive(Debug, Clone)]
pub struct WorkerConfig {
    /// Jobs run at a time.
    pub workers: usize,
    /// Solver threads per running job.
    pub threads: usize,
    /// Wall-time limit per job, s (`--max-job-seconds`).
    pub max_job_seconds: Option<f64>,
    /// How often a running job's history and progress are written.
    pub flush_interval: Duration,
    /// How often an idle worker looks for work when not woken.
    pub poll_interval: Duration,
    /// Energy records one run (or one trial) may store (`--max-job-records`); a job that
    /// reaches it ends failed.
    pub max_job_records: u64,
    /// Block-history records a job may store (`--max-job-history-records`); a job whose
    /// `control.history` could store more ends failed before its first step, naming it.
    pub max_job_history_records: u64,
}

/// Everything the worker tasks share.
struct Shared {
    store: DynStore,
    config: WorkerConfig,
    queue: Arc<Notify>,
    /// Set once on shutdown; read by every running solver's observer.
    stopping: Arc<AtomicBool>,
    stop_rx: watch::Receiver<bool>,
}

/// The running worker tasks.
pub struct Workers {
    handles: Vec<JoinHandle<()>>,
}

impl Workers {
    /// Starts `config.workers` worker tasks. They stop claiming once `stop` turns true,
    /// cancel their running solver and give its job back to the queue.
    pub fn spawn(
        store: DynStore,
        config: WorkerConfig,
        queue: Arc<Notify>,
        stopping: Arc<AtomicBool>,
        stop_rx: watch::Receiver<bool>,
    ) -> Workers {
        let n = config.workers;
        let shared = Arc::new(Shared {
            store,
            config,
            queue,
            stopping,
            stop_rx,
        });
        let handles = (0..n)
            .map(|i| tokio::spawn(worker_loop(shared.clone(), i)))
            .collect();
        Workers { handles }
    }

    /// Waits for every worker task to end (after shutdown was signalled).
    pub async fn join(self) {
        for h in self.handles {
            if let Err(e) = h.await {
                tracing::error!(error = %e, "worker task ended abnormally");
            }
        }
    }
}

async fn worker_loop(shared: Arc<Shared>, n: usize) {
    let mut stop_rx = shared.stop_rx.clone();
    loop {
        if shared.stopping.load(Ordering::Acquire) {
            break;
        }
        match shared.store.claim_next().await {
            Ok(Some(job)) => {
                tracing::info!(worker = n, job = %job.lease.id, attempt = job.lease.attempt, "claimed job");
                run_job(&shared, job).await;
                continue;
            }
            Ok(None) => {}
            Err(e) => tracing::error!(worker = n, error = %e, "claiming a job failed"),
        }
        tokio::select! {
            _ = shared.queue.notified() => {}
            _ = tokio::time::sleep(shared.config.poll_interval) => {}
            _ = stop_rx.changed() => {}
        }
    }
    tracing::debug!(worker = n, "worker stopped");
}

/// The wall-time limit of a job and where it came from.
fn wall_limit(
    config: &WorkerConfig,
    scene: &slopedem_solver::scene::Scene,
) -> Option<(f64, &'static str)> {
    let service = config.max_job_seconds.map(|s| (s, "--max-job-seconds"));
    let scene = scene
        .control
        .max_wall_seconds
        .map(|s| (s, "control.max_wall_seconds"));
    match (service, scene) {
        (Some(a), Some(b)) => Some(if b.0 < a.0 { b } else { a }),
        (a, b) => a.or(b),
    }
}

/// What the blocking half returns.
struct SolverOutput {
    /// The wall-time limit that applied, and where it came from.
    limit: Option<(f64, &'static str)>,
    /// The solver's answer (a scene the solver rejects is `RunError::Scene`).
    result: Result<ResultDoc, RunError>,
    /// What the observer saw.
    seen: Seen,
}

async fn run_job(shared: &Shared, job: ClaimedJob) {
    let lease = job.lease;
    let store = &shared.store;
    let stop = Arc::new(StopFlag::default());
    let (tx, mut rx) = mpsc::channel::<ProgressBatch>(4);
    let observer = JobObserver::new(
        tx,
        stop.clone(),
        shared.stopping.clone(),
        shared.config.flush_interval,
    );
    let config = shared.config.clone();
    let text = job.scene;
    // The solver's set-up loops poll this (a cancel, a shutdown, a lost lease or store): set-up
    // of a big scene sends no batch and calls no observer for a long while.
    let interrupt = {
        let (stop, stopping) = (stop.clone(), shared.stopping.clone());
        slopedem_solver::interrupt::Interrupt::new(move || {
            if stopping.load(Ordering::Relaxed) {
                stop.raise(StopCause::Shutdown);
            }
            stop.get() != StopCause::None
        })
    };
    // Parsing and validation are CPU work too (and must not take a worker task down if they
    // panic), so they run on the blocking thread with the solver.
    let solver = tokio::task::spawn_blocking(move || -> SolverOutput {
        let mut observer = observer;
        let scene = match slopedem_solver::scene::parse_scene(&text) {
            Ok(s) => s,
            Err(e) => {
                return SolverOutput {
                    limit: None,
                    result: Err(RunError::Scene(e)),
                    seen: Seen::default(),
                }
            }
        };
        // Only the parsed scene is needed from here on (the run releases its block list too).
        drop(text);
        let limit = wall_limit(&config, &scene);
        if let Some(d) = limit.and_then(|(s, _)| Duration::try_from_secs_f64(s).ok()) {
            observer.set_deadline(Instant::now() + d);
        }
        observer.set_record_budget(config.max_job_records);
        observer.set_history_all(matches!(
            &scene.control.history,
            Some(h) if h.blocks == slopedem_solver::scene::HistoryBlocks::All
        ));
        let options = RunOptions {
            threads: Some(config.threads),
            max_wall_seconds: limit.map(|l| l.0),
            // Records go to the store as they come; the result keeps none (issue 19, item 1).
            stream_energy: true,
            max_history_records: Some(config.max_job_history_records),
            interrupt,
        };
        let result = slopedem_solver::analysis::run(scene, &options, &mut observer);
        SolverOutput {
            limit,
            result,
            seen: observer.finish(),
        }
    });

    // A heartbeat until the attempt has ended: on a store with expiring leases it renews the
    // lease three times per lease duration, on SQLite it reads the job's row every
    // [`CANCEL_POLL`]; either way it stops the solver when the lease is lost or a cancel was
    // asked for, also during set-up, which sends no batches for a while (the writer below
    // learns of cancels only from batches).
    let _heartbeat = {
        let (store, lease, stop) = (store.clone(), lease.clone(), stop.clone());
        let every = store
            .lease_duration()
            .map_or(CANCEL_POLL, |d| (d / 3).max(Duration::from_millis(10)));
        AbortOnDrop(tokio::spawn(async move {
            let mut tick = tokio::time::interval(every);
            tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
            tick.tick().await;
            loop {
                tick.tick().await;
                match store.renew(&lease).await {
                    Ok(LeaseState::Held { cancel_requested }) => {
                        if cancel_requested {
                            stop.raise(StopCause::Cancel);
                        }
                    }
                    Ok(LeaseState::Lost) => {
                        tracing::warn!(job = %lease.id, "lease lost; stopping the solver");
                        stop.raise(StopCause::LeaseLost);
                        return;
                    }
                    Err(e) => {
                        tracing::warn!(job = %lease.id, error = %e, "renewing the lease failed")
                    }
                }
            }
        }))
    };

    // The writer: one transaction per batch, fenced by the lease; learns of cancel requests.
    let mut store_error = None;
    while let Some(batch) = rx.recv().await {
        if matches!(stop.get(), StopCause::LeaseLost | StopCause::StoreFailed) {
            continue; // drain without writing
        }
        match store.record_progress(&lease, &batch).await {
            Ok(LeaseState::Held { cancel_requested }) => {
                if cancel_requested {
                    stop.raise(StopCause::Cancel);
                }
            }
            Ok(LeaseState::Lost) => stop.raise(StopCause::LeaseLost),
            Err(e) => {
                tracing::error!(job = %lease.id, error = %e, "writing job history failed");
                stop.raise(StopCause::StoreFailed);
                store_error = Some(e.to_string());
            }
        }
    }

    let SolverOutput {
        limit,
        result,
        seen,
    } = match solver.await {
        Ok(out) => out,
        Err(e) => {
            let reason = if e.is_panic() {
                format!("the solver panicked: {}", panic_text(e.into_panic()))
            } else {
                "the solver thread was cancelled".to_string()
            };
            tracing::error!(job = %lease.id, %reason, "job failed");
            end(store.finish(&lease, Finish::Failed(&reason)).await, &lease);
            return;
        }
    };

    let cause = stop.get();
    if cause == StopCause::LeaseLost {
        tracing::warn!(job = %lease.id, "job no longer held by this worker; its result is dropped");
        return;
    }
    if cause == StopCause::StoreFailed {
        let reason = format!(
            "storage error while running: {}",
            store_error.unwrap_or_default()
        );
        requeue(store, &lease, true, &reason).await;
        return;
    }
    if cause == StopCause::RecordBudget {
        // Whether or not the solver got to its end, the stored history is cut at the budget.
        let (trial, step) = seen.over_budget.unwrap_or_default();
        let reason = format!(
            "record budget reached: trial {trial} would store more than {} energy records \
             (--max-job-records) at step {step}; raise control.record_every",
            shared.config.max_job_records
        );
        fail_unless_cancelled(store, &lease, cause, &reason).await;
        return;
    }
    match result {
        Ok(doc) => finish_done(store, &lease, doc, &seen).await,
        Err(RunError::Cancelled { step }) => match cause {
            StopCause::Cancel => {
                let reason = format!("cancelled by request {}", at_step(step));
                end(
                    store.finish(&lease, Finish::Cancelled(&reason)).await,
                    &lease,
                );
            }
            StopCause::Shutdown => {
                requeue(
                    store,
                    &lease,
                    false,
                    "requeued: the server shut down while the job ran",
                )
                .await;
            }
            StopCause::WallTime => {
                let (limit_s, source) = limit.unwrap_or((0.0, "a wall-time limit"));
                let reason =
                    format!("wall-time limit of {limit_s} s ({source}) reached at step {step}");
                fail_unless_cancelled(store, &lease, cause, &reason).await;
            }
            StopCause::None
            | StopCause::LeaseLost
            | StopCause::StoreFailed
            | StopCause::RecordBudget => {
                let reason = format!("the solver stopped at step {step} without being asked to");
                fail_unless_cancelled(store, &lease, cause, &reason).await;
            }
        },
        Err(RunError::WallTimeExceeded {
            limit_seconds,
            step,
        }) => {
            let source = limit.map_or("a wall-time limit", |l| l.1);
            let reason = format!(
                "wall-time limit of {limit_seconds} s ({source}) reached {}",
                at_step(step)
            );
            fail_unless_cancelled(store, &lease, cause, &reason).await;
        }
        Err(RunError::Scene(e)) => {
            let reason = format!("scene rejected at set-up: {e}");
            fail_unless_cancelled(store, &lease, cause, &reason).await;
        }
        Err(e @ RunError::ThreadPool(_)) => {
            requeue(store, &lease, true, &e.to_string()).await;
        }
    }
}

/// Where a run stopped, in words: step 0 is set-up (polyhedra, contacts, the equilibrium).
fn at_step(step: u64) -> String {
    if step == 0 {
        "during set-up".to_string()
    } else {
        format!("at step {step}")
    }
}

/// Ends an attempt as failed with `reason`, unless a cancel was asked for before it ended
/// (a cancel during set-up is learnt only when set-up is over, by which time a wall-time limit
/// or a set-up error may have ended the attempt first): then it ends cancelled, and the reason
/// it would have failed with is kept in its message.
async fn fail_unless_cancelled(
    store: &DynStore,
    lease: &crate::store::Lease,
    cause: StopCause,
    reason: &str,
) {
    let cancelled = cause == StopCause::Cancel
        || matches!(
            store.renew(lease).await,
            Ok(LeaseState::Held {
                cancel_requested: true
            })
        );
    if cancelled {
        let reason = format!("cancelled by request (the attempt ended first: {reason})");
        end(store.finish(lease, Finish::Cancelled(&reason)).await, lease);
    } else {
        end(store.finish(lease, Finish::Failed(reason)).await, lease);
    }
}

async fn finish_done(store: &DynStore, lease: &crate::store::Lease, doc: ResultDoc, seen: &Seen) {
    // The records streamed to the store are not in `doc` any more: the observer saw them.
    if !doc.is_finite() || seen.non_finite.contains(&energy_trial(&doc)) {
        let reason = "the result has non-finite values (NaN or infinity); it was not stored";
        end(store.finish(lease, Finish::Failed(reason)).await, lease);
        return;
    }
    // A solver that reports energy only in its result (not through the observer) still gets
    // its series stored, as trial 0.
    if seen.records.is_empty() && !doc.energy.is_empty() {
        let batch = ProgressBatch {
            energy: doc.energy.iter().map(|r| (0, *r)).collect(),
            slide_flags: Vec::new(),
            progress: JobProgress {
                trial: 0,
                step: doc.steps,
                time: doc.time,
                kinetic: 0.0,
                bracket: None,
            },
            geometry: None,
            ..ProgressBatch::default()
        };
        if let Err(e) = store.record_progress(lease, &batch).await {
            requeue(
                store,
                lease,
                true,
                &format!("storage error while storing energy: {e}"),
            )
            .await;
            return;
        }
    }
    end(store.finish(lease, Finish::Done(&doc)).await, lease);
}

/// The trial whose energy series the result document shows: a search's shown trial, else 0.
pub fn energy_trial(doc: &ResultDoc) -> u32 {
    doc.fos.as_ref().map_or(0, |f| f.shown_trial)
}

async fn requeue(store: &DynStore, lease: &crate::store::Lease, counts: bool, reason: &str) {
    match store.requeue(lease, counts, reason).await {
        Ok(Requeued::Queued) => tracing::info!(job = %lease.id, %reason, "job requeued"),
        Ok(Requeued::Failed) => {
            tracing::warn!(job = %lease.id, %reason, "job out of attempts; failed")
        }
        Ok(Requeued::Lost) => tracing::warn!(job = %lease.id, "job no longer held by this worker"),
        Err(e) => {
            tracing::error!(job = %lease.id, error = %e, "requeueing failed; start-up recovery will")
        }
    }
}

fn end(
    outcome: Result<Option<crate::store::JobStatus>, crate::store::StoreError>,
    lease: &crate::store::Lease,
) {
    match outcome {
        Ok(Some(status)) => {
            tracing::info!(job = %lease.id, status = status.as_str(), "job finished")
        }
        Ok(None) => {
            tracing::warn!(job = %lease.id, "job no longer held by this worker; end not recorded")
        }
        Err(e) => tracing::error!(job = %lease.id, error = %e, "recording the end of a job failed"),
    }
}

/// A task aborted when this is dropped (the lease heartbeat of one attempt).
struct AbortOnDrop(JoinHandle<()>);

impl Drop for AbortOnDrop {
    fn drop(&mut self) {
        self.0.abort();
    }
}

fn panic_text(panic: Box<dyn std::any::Any + Send>) -> String {
    if let Some(s) = panic.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = panic.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_smaller_wall_limit_applies_and_names_its_source() {
        let scene_json = include_str!("../../examples/sliding-block.json");
        let mut scene: slopedem_solver::scene::Scene =
            serde_json::from_str(scene_json).expect("example parses");
        let mut config = WorkerConfig {
            workers: 1,
            threads: 1,
            max_job_seconds: Some(10.0),
            flush_interval: Duration::from_millis(200),
            poll_interval: Duration::from_millis(200),
            max_job_records: u64::MAX,
            max_job_history_records: u64::MAX,
        };
        assert_eq!(
            wall_limit(&config, &scene),
            Some((10.0, "--max-job-seconds"))
        );
        scene.control.max_wall_seconds = Some(2.0);
        assert_eq!(
            wall_limit(&config, &scene),
            Some((2.0, "control.max_wall_seconds"))
        );
        config.max_job_seconds = None;
        assert_eq!(
            wall_limit(&config, &scene),
            Some((2.0, "control.max_wall_seconds"))
        );
        scene.control.max_wall_seconds = None;
        assert_eq!(wall_limit(&config, &scene), None);
    }
}
