//! Time series of a job: energy records (JSON or CSV) and slide flags at a step. Both are
//! readable while the job runs; they grow batch by batch.

use super::error::ApiError;
use super::params::{JobIdPath, QueryParams};
use super::views::{EnergyPage, Slides};
use super::{AppState, Routes};
use crate::store::{EnergyQuery, JobRecord, JobStatus};
use axum::extract::State;
use axum::http::{header, HeaderMap, HeaderName, HeaderValue};
use axum::response::{IntoResponse, Response};
use axum::Json;
use slopedem_solver::result::EnergyRecord;
use std::fmt::Write as _;

pub(super) fn routes(r: Routes) -> Routes {
    r.get("/v1/jobs/{id}/energy", energy)
        .get("/v1/jobs/{id}/slides", slides)
}

/// Default page size for JSON.
pub const ENERGY_DEFAULT_LIMIT: u32 = 1000;
/// Default page size for CSV (a spreadsheet download wants the whole series).
pub const ENERGY_CSV_DEFAULT_LIMIT: u32 = 100_000;
/// Largest page.
pub const ENERGY_MAX_LIMIT: u32 = 100_000;
/// Largest trial index accepted.
pub(super) const MAX_TRIAL: u32 = 1_000_000;
/// The CSV header row.
pub const ENERGY_CSV_HEADER: &str = "step,time,kinetic,kinetic_nonsliding,sliding_blocks";
/// Response header carrying `next_from_step` for CSV pages.
const NEXT_FROM_STEP: HeaderName = HeaderName::from_static("x-next-from-step");
/// Response header carrying `partial` for CSV pages.
const PARTIAL: HeaderName = HeaderName::from_static("x-partial");
/// Response header carrying `attempt` for CSV pages.
const ATTEMPT: HeaderName = HeaderName::from_static("x-attempt");

pub(super) async fn load_job(state: &AppState, id: uuid::Uuid) -> Result<JobRecord, ApiError> {
    state
        .store
        .job(id)
        .await?
        .ok_or(ApiError::JobNotFound { id: id.to_string() })
}

/// `GET /v1/jobs/{id}/energy?from_step=&to_step=&limit=&trial=&format=`.
async fn energy(
    State(state): State<AppState>,
    JobIdPath(id): JobIdPath,
    headers: HeaderMap,
    params: QueryParams,
) -> Result<Response, ApiError> {
    params.allow_only(&["from_step", "to_step", "limit", "trial", "format"])?;
    let page = PageParams::of(&params, &headers)?;

    // Read the status first: if the job was finished then, every record is already stored.
    let job = load_job(&state, id).await?;
    let mut records = state
        .store
        .energy(
            id,
            EnergyQuery {
                trial: page.trial,
                from_step: page.from_step,
                to_step: page.to_step,
                limit: page.limit + 1,
            },
        )
        .await?;
    let next_from_step = page.next_from_step(&mut records, |r| r.step, &job);
    let partial = is_partial(&job);
    if page.csv {
        let mut body = String::with_capacity(64 * (records.len() + 1));
        body.push_str(ENERGY_CSV_HEADER);
        body.push('\n');
        for r in &records {
            push_csv_row(&mut body, r);
        }
        Ok(csv_page(body, next_from_step, partial, job.attempts))
    } else {
        Ok(Json(EnergyPage {
            job: id.to_string(),
            trial: page.trial,
            records,
            next_from_step,
            partial,
            attempt: job.attempts,
        })
        .into_response())
    }
}

/// The paging parameters every series route takes: `from_step`, `to_step`, `limit`,
/// `trial`, and JSON or CSV (`format`, else the `Accept` header).
pub(super) struct PageParams {
    /// CSV rather than JSON.
    pub csv: bool,
    /// First step (inclusive).
    pub from_step: u64,
    /// Last step (inclusive); a to_step before from_step is an empty range.
    pub to_step: Option<u64>,
    /// Records per page.
    pub limit: u32,
    /// Strength-reduction trial.
    pub trial: u32,
}

impl PageParams {
    /// Reads and checks the parameters (each error names its parameter).
    pub fn of(params: &QueryParams, headers: &HeaderMap) -> Result<PageParams, ApiError> {
        let csv = match params.choice("format", &["json", "csv"])? {
            Some(f) => f == "csv",
            None => headers
                .get(header::ACCEPT)
                .and_then(|v| v.to_str().ok())
                .is_some_and(|accept| accept.split(',').any(|m| m.trim().starts_with("text/csv"))),
        };
        let max = i64::MAX as u64;
        let default_limit = if csv {
            ENERGY_CSV_DEFAULT_LIMIT
        } else {
            ENERGY_DEFAULT_LIMIT
        };
        Ok(PageParams {
            csv,
            from_step: params.u64_in("from_step", 0, max)?.unwrap_or(0),
            to_step: params.u64_in("to_step", 0, max)?,
            limit: params
                .u32_in("limit", 1, ENERGY_MAX_LIMIT)?
                .unwrap_or(default_limit),
            trial: params.u32_in("trial", 0, MAX_TRIAL)?.unwrap_or(0),
        })
    }

    /// Cuts `records` (read with `limit + 1`) to the page and says where the next one starts:
    /// the next stored record's step; while the job runs, the step after the last returned
    /// (more may come); null when the job has ended and nothing is left.
    pub fn next_from_step<R>(
        &self,
        records: &mut Vec<R>,
        step: impl Fn(&R) -> u64,
        job: &JobRecord,
    ) -> Option<u64> {
        let limit = self.limit as usize;
        if records.len() > limit {
            let next = step(&records[limit]);
            records.truncate(limit);
            Some(next)
        } else if job.status.is_terminal() {
            None
        } else {
            let next = records.last().map_or(self.from_step, |r| step(r) + 1);
            self.to_step.is_none_or(|to| next <= to).then_some(next)
        }
    }
}

/// Retention: a failed or cancelled job keeps the history its last attempt stored, marked
/// partial; a requeued attempt's history is removed before the job runs again.
pub(super) fn is_partial(job: &JobRecord) -> bool {
    matches!(job.status, JobStatus::Failed | JobStatus::Cancelled)
}

/// A CSV page, with `next_from_step`, `partial` and `attempt` as response headers.
pub(super) fn csv_page(body: String, next: Option<u64>, partial: bool, attempt: u32) -> Response {
    let mut response = ([(header::CONTENT_TYPE, "text/csv; charset=utf-8")], body).into_response();
    let h = response.headers_mut();
    if let Some(next) = next {
        if let Ok(v) = HeaderValue::from_str(&next.to_string()) {
            h.insert(NEXT_FROM_STEP, v);
        }
    }
    h.insert(
        PARTIAL,
        HeaderValue::from_static(if partial { "true" } else { "false" }),
    );
    h.insert(ATTEMPT, HeaderValue::from(attempt));
    response
}

/// One CSV line. Floats use Rust's shortest round-trip form (exponent only for very large or
/// small values), which every spreadsheet reads back to the same double.
fn push_csv_row(out: &mut String, r: &EnergyRecord) {
    let _ = writeln!(
        out,
        "{},{:?},{:?},{:?},{}",
        r.step, r.time, r.kinetic, r.kinetic_nonsliding, r.sliding_blocks
    );
}

/// `GET /v1/jobs/{id}/slides?step=&trial=`: the flag of every block at `step` (default: the
/// last step stored), rebuilt from the stored transitions.
async fn slides(
    State(state): State<AppState>,
    JobIdPath(id): JobIdPath,
    params: QueryParams,
) -> Result<Json<Slides>, ApiError> {
    params.allow_only(&["step", "trial"])?;
    let step = params.u64_in("step", 0, i64::MAX as u64)?;
    let trial = params.u32_in("trial", 0, MAX_TRIAL)?.unwrap_or(0);
    let job = load_job(&state, id).await?;
    let step = step.unwrap_or(job.progress.step);
    let p = job.progress;
    let reached =
        job.status.is_terminal() || trial < p.trial || (trial == p.trial && step <= p.step);
    if !reached {
        return Err(ApiError::StepNotReached {
            id: id.to_string(),
            step,
            trial,
            reached: p.step,
        });
    }
    let scene_blocks = if job.status == JobStatus::Done {
        Vec::new()
    } else {
        scene_block_ids(&state, id).await?
    };
    let blocks = state
        .store
        .slide_flags_at(id, trial, step, &scene_blocks)
        .await?;
    Ok(Json(Slides {
        job: id.to_string(),
        trial,
        step,
        sliding_blocks: blocks.iter().filter(|b| b.sliding).count(),
        blocks,
    }))
}

/// Block ids of a scene given in the explicit `blocks` form (a slope form yields none: its
/// blocks are known once generated). They were stored at submit; jobs stored before that
/// have them read from the scene, with a parser that keeps only the ids. Either way the
/// parsing runs on a blocking thread, never on the async runtime.
async fn scene_block_ids(state: &AppState, id: uuid::Uuid) -> Result<Vec<String>, ApiError> {
    let (text, stored) = match state.store.block_ids(id).await? {
        Some(ids) => (ids, true),
        None => match state.store.scene(id).await? {
            Some(scene) => (scene, false),
            None => return Ok(Vec::new()),
        },
    };
    tokio::task::spawn_blocking(move || {
        if stored {
            serde_json::from_str::<Vec<String>>(&text).unwrap_or_default()
        } else {
            block_ids_of_scene(&text)
        }
    })
    .await
    .map_err(|e| ApiError::Internal(format!("reading block ids failed: {e}")))
}

/// The ids of `blocks[*].id` in a scene text, everything else skipped unparsed.
fn block_ids_of_scene(text: &str) -> Vec<String> {
    #[derive(serde::Deserialize)]
    struct Ids {
        #[serde(default)]
        blocks: Option<Vec<Id>>,
    }
    #[derive(serde::Deserialize)]
    struct Id {
        id: String,
    }
    serde_json::from_str::<Ids>(text)
        .ok()
        .and_then(|s| s.blocks)
        .map(|b| b.into_iter().map(|i| i.id).collect())
        .unwrap_or_default()
}
