//! The solver-side half of a job: an [`Observer`] that buffers energy records and slide-flag
//! transitions, hands them to the job's writer task a few times a second, and stops the
//! solver cooperatively when asked (cancel, shutdown, wall time, lost lease).

use crate::store::{
    CoveredBlock, HistoryCoverage, HistoryRow, JobProgress, ProgressBatch, SlideTransition,
};
use slopedem_solver::analysis::{Control, HistoryFrame, Observer, Progress};
use slopedem_solver::geometry::GeometryDoc;
use slopedem_solver::result::EnergyRecord;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::sync::mpsc;

/// Flush early when this many records and transitions are buffered, whatever the time.
const MAX_BUFFERED: usize = 20_000;

/// Why a job's solver was told to stop. The first cause set wins.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum StopCause {
    /// Not asked to stop.
    None = 0,
    /// A user cancelled the job.
    Cancel = 1,
    /// The server is shutting down.
    Shutdown = 2,
    /// The wall-time limit passed.
    WallTime = 3,
    /// The job is no longer this worker's (or its writer is gone).
    LeaseLost = 4,
    /// The store failed while writing the job's history.
    StoreFailed = 5,
    /// A run (or a factor-of-safety trial) reached `--max-job-records` energy records.
    RecordBudget = 6,
}

/// A stop cause shared between the solver thread and the job's writer task.
#[derive(Debug, Default)]
pub struct StopFlag(AtomicU8);

impl StopFlag {
    /// Sets `cause` unless a cause is already set.
    pub fn raise(&self, cause: StopCause) {
        let _ = self.0.compare_exchange(
            StopCause::None as u8,
            cause as u8,
            Ordering::AcqRel,
            Ordering::Acquire,
        );
    }

    /// The cause set, if any.
    pub fn get(&self) -> StopCause {
        match self.0.load(Ordering::Acquire) {
            1 => StopCause::Cancel,
            2 => StopCause::Shutdown,
            3 => StopCause::WallTime,
            4 => StopCause::LeaseLost,
            5 => StopCause::StoreFailed,
            6 => StopCause::RecordBudget,
            _ => StopCause::None,
        }
    }
}

/// What the observer saw, returned with the solver's result.
#[derive(Debug, Clone, Default)]
pub struct Seen {
    /// Energy records per trial (those stored: at most the record budget each).
    pub records: BTreeMap<u32, u64>,
    /// The trial and step at which the record budget was reached, if it was.
    pub over_budget: Option<(u32, u64)>,
    /// Trials that sent a record with a non-finite value (not stored): when it is the trial
    /// the result shows, its energy series is not finite and the job cannot end done.
    pub non_finite: std::collections::BTreeSet<u32>,
}

/// The observer a worker passes to [`slopedem_solver::analysis::run`].
pub struct JobObserver {
    tx: mpsc::Sender<ProgressBatch>,
    stop: Arc<StopFlag>,
    shutdown: Arc<AtomicBool>,
    deadline: Option<Instant>,
    max_records: u64,
    flush_every: Duration,
    last_flush: Instant,
    batch: ProgressBatch,
    seen: Seen,
    /// Whether the scene's history covers `"all"` blocks (stored with its coverage).
    history_all: bool,
    /// Whether the history's coverage has been handed to the writer.
    coverage_sent: bool,
}

impl JobObserver {
    /// An observer that sends batches on `tx` every `flush_every`, and stops the solver when
    /// `stop` is raised or `shutdown` is set.
    pub fn new(
        tx: mpsc::Sender<ProgressBatch>,
        stop: Arc<StopFlag>,
        shutdown: Arc<AtomicBool>,
        flush_every: Duration,
    ) -> JobObserver {
        JobObserver {
            tx,
            stop,
            shutdown,
            deadline: None,
            max_records: u64::MAX,
            flush_every,
            last_flush: Instant::now(),
            batch: ProgressBatch::default(),
            seen: Seen::default(),
            history_all: false,
            coverage_sent: false,
        }
    }

    /// Marks the job's history as covering every block (`control.history.blocks: "all"`),
    /// which `/frames` needs.
    pub fn set_history_all(&mut self, all: bool) {
        self.history_all = all;
    }

    /// Stops the solver (with [`StopCause::WallTime`]) once `deadline` passes.
    pub fn set_deadline(&mut self, deadline: Instant) {
        self.deadline = Some(deadline);
    }

    /// Stops the solver (with [`StopCause::RecordBudget`]) when a run or trial would store more
    /// than `max` energy records; the records beyond it are not stored.
    pub fn set_record_budget(&mut self, max: u64) {
        self.max_records = max;
    }

    /// Sends what is buffered (and the progress now). Blocks while the writer is behind.
    pub fn flush(&mut self) {
        self.last_flush = Instant::now();
        let progress = self.batch.progress;
        let batch = std::mem::replace(
            &mut self.batch,
            ProgressBatch {
                progress,
                ..ProgressBatch::default()
            },
        );
        if self.tx.blocking_send(batch).is_err() {
            // The writer is gone (the server stopped): nothing will be stored, so stop.
            self.stop.raise(StopCause::LeaseLost);
        }
    }

    /// Flushes the rest and returns what was seen; the channel closes when this is dropped.
    pub fn finish(mut self) -> Seen {
        self.flush();
        std::mem::take(&mut self.seen)
    }

    fn buffered(&self) -> usize {
        self.batch.energy.len() + self.batch.slide_flags.len() + self.batch.history.len()
    }
}

impl Observer for JobObserver {
    fn on_energy(&mut self, trial: u32, record: &EnergyRecord) {
        // No NaN or infinity is ever stored; a diverging run is reported by its result.
        if !(record.time.is_finite()
            && record.kinetic.is_finite()
            && record.kinetic_nonsliding.is_finite())
        {
            self.seen.non_finite.insert(trial);
            return;
        }
        let stored = self.seen.records.entry(trial).or_insert(0);
        if *stored >= self.max_records {
            // Over budget: store nothing more of this run and stop it at the next step.
            self.seen.over_budget.get_or_insert((trial, record.step));
            self.stop.raise(StopCause::RecordBudget);
            return;
        }
        *stored += 1;
        self.batch.energy.push((trial, *record));
        self.batch.progress.kinetic = record.kinetic;
    }

    fn on_slide_flag(&mut self, trial: u32, step: u64, block: usize, id: &str, sliding: bool) {
        let block_index = u32::try_from(block).unwrap_or(u32::MAX);
        self.batch.slide_flags.push(SlideTransition {
            trial,
            step,
            block_index,
            block_id: id.to_string(),
            sliding,
        });
    }

    /// Each record becomes a row of the batch; the first frame also carries the coverage.
    fn on_history(&mut self, frame: &HistoryFrame<'_>) {
        if !self.coverage_sent {
            self.coverage_sent = true;
            self.batch.history_coverage = Some(HistoryCoverage {
                all: self.history_all,
                blocks: frame
                    .blocks
                    .iter()
                    .zip(frame.ids)
                    .zip(frame.fixed)
                    .map(|((&b, id), &fixed)| CoveredBlock {
                        index: u32::try_from(b).unwrap_or(u32::MAX),
                        id: id.clone(),
                        fixed,
                    })
                    .collect(),
            });
        }
        self.batch
            .history
            .extend(
                frame
                    .blocks
                    .iter()
                    .zip(frame.records)
                    .map(|(&b, r)| HistoryRow {
                        trial: frame.trial,
                        block_index: u32::try_from(b).unwrap_or(u32::MAX),
                        record: *r,
                    }),
            );
    }

    fn wants_geometry(&self) -> bool {
        true
    }

    /// Serialised here, on the solver's thread, and flushed at once so the geometry route
    /// answers as soon as set-up has assembled the blocks.
    fn on_geometry(&mut self, geometry: &GeometryDoc) {
        match serde_json::to_string(geometry) {
            Ok(text) => {
                self.batch.geometry = Some(text.into());
                self.flush();
            }
            Err(e) => tracing::warn!(error = %e, "geometry document not stored"),
        }
    }

    fn on_step(&mut self, progress: &Progress) -> Control {
        let last = self.batch.progress;
        self.batch.progress = JobProgress {
            trial: progress.trial,
            step: progress.step,
            time: if progress.time.is_finite() {
                progress.time
            } else {
                last.time
            },
            kinetic: if progress.kinetic.is_finite() {
                progress.kinetic
            } else {
                last.kinetic
            },
            // A search's bracket only narrows; keep the last one between rounds.
            bracket: progress
                .bracket
                .filter(|b| b.iter().all(|x| x.is_finite()))
                .or(last.bracket),
        };
        if self.shutdown.load(Ordering::Relaxed) {
            self.stop.raise(StopCause::Shutdown);
        }
        let now = Instant::now();
        if self.deadline.is_some_and(|d| now >= d) {
            self.stop.raise(StopCause::WallTime);
        }
        if self.stop.get() != StopCause::None {
            return Control::Cancel;
        }
        if now.duration_since(self.last_flush) >= self.flush_every
            || self.buffered() >= MAX_BUFFERED
        {
            self.flush();
        }
        Control::Continue
    }
}
