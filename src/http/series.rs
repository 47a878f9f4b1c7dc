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
const MAX_TRIAL: u32 = 1_000_000;
/// The CSV header row.
pub const ENERGY_CSV_HEADER: &str = "step,time,kinetic,kinetic_nonsliding,sliding_blocks";
/// Response header carrying `next_from_step` for CSV pages.
const NEXT_FROM_STEP: HeaderName = HeaderName::from_static("x-next-from-step");
/// Response header carrying `partial` for CSV pages.
const PARTIAL: HeaderName = HeaderName::from_static("x-partial");
/// Response header carrying `attempt` for CSV pages.
const ATTEMPT: HeaderName = HeaderName::from_static("x-attempt");

async fn load_job(state: &AppState, id: uuid::Uuid) -> Result<JobRecord, ApiError> {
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
    let csv = match params.choice("format", &["json", "csv"])? {
        Some(f) => f == "csv",
        None => headers
            .get(header::ACCEPT)
            .and_then(|v| v.to_str().ok())
            .is_some_and(|accept| accept.split(',').any(|m| m.trim().starts_with("text/csv"))),
    };
    let max = i64::MAX as u64;
    let from_step = params.u64_in("from_step", 0, max)?.unwrap_or(0);
    // A to_step before from_step is an empty range: an empty page with nothing to follow.
    let to_step = params.u64_in("to_step", 0, max)?;
    let default_limit = if csv {
        ENERGY_CSV_DEFAULT_LIMIT
    } else {
        ENERGY_DEFAULT_LIMIT
    };
    let limit = params
        .u32_in("limit", 1, ENERGY_MAX_LIMIT)?
        .unwrap_or(default_limit);
    let trial = params.u32_in("trial", 0, MAX_TRIAL)?.unwrap_or(0);

    // Read the status first: if the job was finished then, every record is already stored.
    let job = load_job(&state, id).await?;
    let mut records = state
        .store
        .energy(
            id,
            EnergyQuery {
                trial,
                from_step,
                to_step,
                limit: limit + 1,
            },
        )
        .await?;
    let next_from_step = if records.len() > limit as usize {
        let next = records[limit as usize].step;
        records.truncate(limit as usize);
        Some(next)
    } else if job.status.is_terminal() {
        None
    } else {
        // More may come: continue after the last record returned.
        let next = records.last().map_or(from_step, |r| r.step + 1);
        to_step.is_none_or(|to| next <= to).then_some(next)
    };

    // Retention: a failed or cancelled job keeps the history its last attempt stored, marked
    // partial; a requeued attempt's history is removed before the job runs again.
    let partial = matches!(job.status, JobStatus::Failed | JobStatus::Cancelled);
    if csv {
        let mut body = String::with_capacity(64 * (records.len() + 1));
        body.push_str(ENERGY_CSV_HEADER);
        body.push('\n');
        for r in &records {
            push_csv_row(&mut body, r);
        }
        let mut response =
            ([(header::CONTENT_TYPE, "text/csv; charset=utf-8")], body).into_response();
        if let Some(next) = next_from_step {
            if let Ok(v) = HeaderValue::from_str(&next.to_string()) {
                response.headers_mut().insert(NEXT_FROM_STEP, v);
            }
        }
        let h = response.headers_mut();
        h.insert(
            PARTIAL,
            HeaderValue::from_static(if partial { "true" } else { "false" }),
        );
        h.insert(ATTEMPT, HeaderValue::from(job.attempts));
        Ok(response)
    } else {
        Ok(Json(EnergyPage {
            job: id.to_string(),
            trial,
            records,
            next_from_step,
            partial,
            attempt: job.attempts,
        })
        .into_response())
    }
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
