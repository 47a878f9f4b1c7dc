//! The JSON shapes the routes return (their schemas are in openapi.yaml, components.schemas).

use crate::store::{BlockFlag, JobProgress, JobRecord};
use serde::Serialize;
use slopedem_solver::result::{BlockResult, EnergyRecord, HistoryRecord};

/// A job as the API shows it (`Job` in openapi.yaml).
#[derive(Debug, Serialize)]
pub struct JobView {
    /// Job id.
    pub id: String,
    /// queued | running | done | failed | cancelled.
    pub status: &'static str,
    /// The scene's label.
    pub label: String,
    /// The result's outcome once done.
    pub outcome: Option<String>,
    /// Progress as last flushed by the worker.
    pub progress: JobProgress,
    /// Submission time (RFC 3339, UTC).
    pub created_at: String,
    /// Start of the current or last attempt.
    pub started_at: Option<String>,
    /// End time.
    pub finished_at: Option<String>,
    /// Why the job failed or was cancelled.
    pub error: Option<String>,
    /// Times a worker has claimed the job.
    pub attempts: u32,
    /// A cancel was requested and the worker has not stopped yet (or just has).
    pub cancel_requested: bool,
    /// SHA-256 of the scene's canonical JSON.
    pub scene_hash: String,
    /// slopedem version that accepted the job.
    pub solver_version: String,
}

impl From<JobRecord> for JobView {
    fn from(j: JobRecord) -> Self {
        JobView {
            id: j.id.to_string(),
            status: j.status.as_str(),
            label: j.label,
            outcome: j.outcome,
            progress: j.progress,
            created_at: j.created_at,
            started_at: j.started_at,
            finished_at: j.finished_at,
            error: j.error,
            attempts: j.attempts,
            cancel_requested: j.cancel_requested,
            scene_hash: j.scene_hash,
            solver_version: j.solver_version,
        }
    }
}

/// A page of jobs (`JobList`).
#[derive(Debug, Serialize)]
pub struct JobList {
    /// Jobs, newest first.
    pub jobs: Vec<JobView>,
    /// Pass as `cursor` for the next page; null on the last page.
    pub next_cursor: Option<String>,
}

/// A page of energy records (`EnergyPage`).
#[derive(Debug, Serialize)]
pub struct EnergyPage {
    /// Job id.
    pub job: String,
    /// Strength-reduction trial.
    pub trial: u32,
    /// Records in step order.
    pub records: Vec<EnergyRecord>,
    /// Where to continue: the next stored record's step, or (while the job runs) the step
    /// after the last one returned; null when nothing more will be stored and all of it was
    /// returned (see `partial` for whether that is the whole run).
    pub next_from_step: Option<u64>,
    /// True when the job ended failed or cancelled: the series is the partial history of the
    /// attempt that stopped (kept, never extended), not a complete run.
    pub partial: bool,
    /// The attempt whose history this is (1 for the first claim; 0 while never claimed).
    pub attempt: u32,
}

/// A page of one block's history (`HistoryPage`, contract 1.1 §4).
#[derive(Debug, Serialize)]
pub struct HistoryPage {
    /// Job id.
    pub job: String,
    /// Strength-reduction trial.
    pub trial: u32,
    /// Block id.
    pub block: String,
    /// Records in step order.
    pub records: Vec<HistoryRecord>,
    /// Where to continue, as in [`EnergyPage`].
    pub next_from_step: Option<u64>,
    /// True when the job ended failed or cancelled (the attempt's partial history).
    pub partial: bool,
    /// The attempt whose history this is.
    pub attempt: u32,
}

/// Every block's pose at one history step (`FramePage`, contract 1.1 §4).
#[derive(Debug, Serialize)]
pub struct FramePage {
    /// Job id.
    pub job: String,
    /// Strength-reduction trial.
    pub trial: u32,
    /// The history step served: the last one at or before the step asked for.
    pub step: u64,
    /// Its time, s.
    pub time: f64,
    /// True when the job ended failed or cancelled.
    pub partial: bool,
    /// Every block, in scene order.
    pub blocks: Vec<FrameBlock>,
}

/// One block's pose in a [`FramePage`].
#[derive(Debug, Serialize)]
pub struct FrameBlock {
    /// Index in the result's block list.
    pub index: u32,
    /// Block id.
    pub id: String,
    /// Centroid displacement from the start, m.
    pub displacement: [f64; 3],
    /// Rotation vector from the start orientation, rad.
    pub rotation: [f64; 3],
    /// Centroid velocity at the step, m/s.
    pub velocity: [f64; 3],
}

/// Final block results (`BlockList`).
#[derive(Debug, Serialize)]
pub struct BlockList {
    /// Job id.
    pub job: String,
    /// One entry per block, in scene order.
    pub blocks: Vec<BlockResult>,
}

/// Slide flags of every block at one step (`Slides`).
#[derive(Debug, Serialize)]
pub struct Slides {
    /// Job id.
    pub job: String,
    /// Strength-reduction trial.
    pub trial: u32,
    /// The step.
    pub step: u64,
    /// Number of blocks flagged sliding at that step.
    pub sliding_blocks: usize,
    /// Every known block with its flag.
    pub blocks: Vec<BlockFlag>,
}

/// `GET /healthz` (`Health`).
#[derive(Debug, Serialize)]
pub struct Health {
    /// Always "ok" on a 200.
    pub status: &'static str,
    /// slopedem version.
    pub solver_version: &'static str,
}
