//! Block histories of a job (contract 1.1 §4): one block's records over time (JSON pages or
//! CSV), and every block's pose at one step. Both are readable while the job runs; they grow
//! batch by batch, in the same transactions as the energy.

use super::error::ApiError;
use super::params::{JobIdPath, QueryParams};
use super::results::{push_pose, BLOCK_COUNT, FLOATS_PER_BLOCK, POSE_FLOATS};
use super::series::{csv_page, is_partial, load_job, PageParams, MAX_TRIAL};
use super::views::{FrameBlock, FramePage, HistoryPage};
use super::{AppState, Routes};
use crate::store::{CoveredBlock, HistoryCoverage, HistoryQuery};
use axum::extract::State;
use axum::http::{header, HeaderMap, HeaderName};
use axum::response::{IntoResponse, Response};
use axum::Json;
use slopedem_solver::result::HistoryRecord;
use std::collections::{HashMap, HashSet};
use std::fmt::Write as _;

pub(super) fn routes(r: Routes) -> Routes {
    r.get("/v1/jobs/{id}/history", history)
        .get("/v1/jobs/{id}/frames", frames)
}

/// The CSV header row of a block history (contract 1.1 §4).
pub const HISTORY_CSV_HEADER: &str = "step,time,dx,dy,dz,rx,ry,rz,vx,vy,vz,wx,wy,wz";

/// What the job's history covers, or 409 naming `control.history` when nothing is stored.
async fn coverage(state: &AppState, id: uuid::Uuid) -> Result<HistoryCoverage, ApiError> {
    state
        .store
        .history_coverage(id)
        .await?
        .ok_or_else(|| not_stored(id))
}

/// 409 naming `control.history`: the job has stored no block history.
fn not_stored(id: uuid::Uuid) -> ApiError {
    ApiError::HistoryNotStored {
        id: id.to_string(),
        what: "no block history is stored (yet); a scene stores one when it sets control.history, e.g. {\"blocks\": \"all\"}".into(),
    }
}

/// `GET /v1/jobs/{id}/history?block=&from_step=&to_step=&limit=&trial=&format=`.
async fn history(
    State(state): State<AppState>,
    JobIdPath(id): JobIdPath,
    headers: HeaderMap,
    params: QueryParams,
) -> Result<Response, ApiError> {
    params.allow_only(&["block", "from_step", "to_step", "limit", "trial", "format"])?;
    let page = PageParams::of(&params, &headers)?;
    // The status first: if the job was finished then, every record is already stored. An
    // unknown job is 404 whatever else the request lacks.
    let job = load_job(&state, id).await?;
    let block = params
        .get("block")
        .ok_or_else(|| ApiError::param("block", "give the id of a block whose history is stored"))?
        .to_string();
    let Some(block_index) = state
        .store
        .history_block(id, &block)
        .await?
        .ok_or_else(|| not_stored(id))?
    else {
        return Err(ApiError::HistoryNotStored {
            id: id.to_string(),
            what: format!("block \"{block}\" has no history: control.history does not list it"),
        });
    };
    let query = HistoryQuery {
        trial: page.trial,
        block_index,
        from_step: page.from_step,
        to_step: page.to_step,
        limit: page.limit + 1,
    };
    let mut records = state.store.history(id, query).await?;
    let next_from_step = page.next_from_step(&mut records, |r| r.step, &job);
    let partial = is_partial(&job);
    if page.csv {
        let mut body = String::with_capacity(200 * (records.len() + 1));
        body.push_str(HISTORY_CSV_HEADER);
        body.push('\n');
        for r in &records {
            push_csv_row(&mut body, r);
        }
        return Ok(csv_page(body, next_from_step, partial, job.attempts));
    }
    Ok(Json(HistoryPage {
        job: id.to_string(),
        trial: page.trial,
        block,
        records,
        next_from_step,
        partial,
        attempt: job.attempts,
    })
    .into_response())
}

/// One CSV line: floats in Rust's shortest round-trip form, as the energy CSV.
fn push_csv_row(out: &mut String, r: &HistoryRecord) {
    let _ = write!(out, "{},{:?}", r.step, r.time);
    for v in r.values() {
        let _ = write!(out, ",{v:?}");
    }
    out.push('\n');
}

/// `GET /v1/jobs/{id}/frames?step=&trial=&format=`: every block's pose at the last history
/// step ≤ `step` (default: the last stored). Needs `control.history.blocks: "all"`, else 409.
/// `format=f32` gives the poses as `/blocks?format=f32` does (10 little-endian f32 a block,
/// the flags with each block's slide flag at that step), 40 bytes a block.
async fn frames(
    State(state): State<AppState>,
    JobIdPath(id): JobIdPath,
    params: QueryParams,
) -> Result<Response, ApiError> {
    params.allow_only(&["step", "trial", "format"])?;
    let step = params.u64_in("step", 0, i64::MAX as u64)?;
    let trial = params.u32_in("trial", 0, MAX_TRIAL)?.unwrap_or(0);
    let f32 = params.choice("format", &["json", "f32"])? == Some("f32");
    let job = load_job(&state, id).await?;
    let cover = coverage(&state, id).await?;
    if !cover.all {
        return Err(ApiError::HistoryNotStored {
            id: id.to_string(),
            what: format!(
                "frames need control.history.blocks = \"all\"; this job's history covers {} listed block(s)",
                cover.blocks.len()
            ),
        });
    }
    let Some(frame) = state
        .store
        .frame(id, trial, step.unwrap_or(i64::MAX as u64))
        .await?
    else {
        return Err(ApiError::HistoryNotStored {
            id: id.to_string(),
            what: format!("no history step of trial {trial} is stored (yet)"),
        });
    };
    let covered: HashMap<u32, &CoveredBlock> = cover.blocks.iter().map(|b| (b.index, b)).collect();
    if f32 {
        let flags = state
            .store
            .slide_flags_at(id, trial, frame.step, &[])
            .await?;
        let sliding: HashSet<u32> = flags
            .iter()
            .filter(|f| f.sliding)
            .map(|f| f.index)
            .collect();
        let mut body = Vec::with_capacity(frame.blocks.len() * POSE_FLOATS * 4);
        for (index, r) in &frame.blocks {
            let fixed = covered.get(index).is_some_and(|b| b.fixed);
            push_pose(
                &mut body,
                [&r.displacement, &r.rotation, &r.velocity],
                sliding.contains(index),
                fixed,
            );
        }
        return Ok((
            [
                (header::CONTENT_TYPE, "application/octet-stream".to_string()),
                (BLOCK_COUNT, frame.blocks.len().to_string()),
                (FLOATS_PER_BLOCK, POSE_FLOATS.to_string()),
                (FRAME_STEP, frame.step.to_string()),
                (FRAME_TIME, format!("{:?}", frame.time)),
            ],
            body,
        )
            .into_response());
    }
    let blocks = frame
        .blocks
        .iter()
        .map(|(index, r)| FrameBlock {
            index: *index,
            id: covered
                .get(index)
                .map_or_else(String::new, |b| b.id.clone()),
            displacement: r.displacement,
            rotation: r.rotation,
            velocity: r.velocity,
        })
        .collect();
    Ok(Json(FramePage {
        job: id.to_string(),
        trial,
        step: frame.step,
        time: frame.time,
        partial: is_partial(&job),
        blocks,
    })
    .into_response())
}

/// Response header of an f32 frame: the history step served.
const FRAME_STEP: HeaderName = HeaderName::from_static("x-step");
/// Response header of an f32 frame: its time, s.
const FRAME_TIME: HeaderName = HeaderName::from_static("x-time");
