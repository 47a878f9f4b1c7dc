//! Results of a done job: final blocks, the summary, and the full result document.

use super::error::ApiError;
use super::params::{JobIdPath, QueryParams};
use super::views::BlockList;
use super::{AppState, Routes};
use crate::store::JobStatus;
use axum::extract::State;
use axum::http::{header, HeaderName};
use axum::response::{IntoResponse, Response};
use axum::Json;
use slopedem_solver::result::BlockResult;
use uuid::Uuid;

pub(super) fn routes(r: Routes) -> Routes {
    r.get("/v1/jobs/{id}/blocks", blocks)
        .get("/v1/jobs/{id}/geometry", geometry)
        .get("/v1/jobs/{id}/summary", summary)
        .get("/v1/jobs/{id}/result", result)
}

/// 404 for an unknown job, 409 for one that is not done.
async fn require_done(state: &AppState, id: Uuid, what: &'static str) -> Result<(), ApiError> {
    let job = state
        .store
        .job(id)
        .await?
        .ok_or(ApiError::JobNotFound { id: id.to_string() })?;
    if job.status != JobStatus::Done {
        return Err(ApiError::NotReady {
            id: id.to_string(),
            status: job.status.as_str(),
            what,
        });
    }
    Ok(())
}

/// Floats per block of `GET /v1/jobs/{id}/blocks?format=f32`: displacement (3), rotation
/// vector (3), velocity (3) and the flags (1: bit 0 sliding, bit 1 fixed).
pub const POSE_FLOATS: usize = 10;

/// `GET /v1/jobs/{id}/blocks?format=json|f32`: the final state of every block, as JSON or as
/// [`POSE_FLOATS`] little-endian f32 per block in scene order (40 bytes a block: 4 MB for
/// 10^5 blocks, where the JSON is about 40 MB).
async fn blocks(
    State(state): State<AppState>,
    JobIdPath(id): JobIdPath,
    params: QueryParams,
) -> Result<Response, ApiError> {
    params.allow_only(&["format"])?;
    let f32 = params.choice("format", &["json", "f32"])? == Some("f32");
    require_done(&state, id, "block results").await?;
    let blocks = state.store.blocks(id).await?;
    if !f32 {
        let list = BlockList {
            job: id.to_string(),
            blocks,
        };
        return Ok(Json(list).into_response());
    }
    let count = blocks.len();
    let body = tokio::task::spawn_blocking(move || pose_bytes(&blocks))
        .await
        .map_err(|e| ApiError::Internal(format!("encoding poses failed: {e}")))?;
    Ok((
        [
            (header::CONTENT_TYPE, "application/octet-stream".to_string()),
            (BLOCK_COUNT, count.to_string()),
            (FLOATS_PER_BLOCK, POSE_FLOATS.to_string()),
        ],
        body,
    )
        .into_response())
}

/// Response header: the number of blocks of an f32 pose list.
const BLOCK_COUNT: HeaderName = HeaderName::from_static("x-block-count");
/// Response header: floats per block of an f32 pose list.
const FLOATS_PER_BLOCK: HeaderName = HeaderName::from_static("x-floats-per-block");

/// The f32 pose list of `GET /v1/jobs/{id}/blocks?format=f32`.
fn pose_bytes(blocks: &[BlockResult]) -> Vec<u8> {
    let mut out = Vec::with_capacity(blocks.len() * POSE_FLOATS * 4);
    for b in blocks {
        let flags = f64::from(u8::from(b.sliding) | (u8::from(b.fixed) << 1));
        let values = b.displacement.iter().chain(&b.rotation).chain(&b.velocity);
        for v in values.chain(std::iter::once(&flags)) {
            out.extend_from_slice(&(*v as f32).to_le_bytes());
        }
    }
    out
}

/// `GET /v1/jobs/{id}/geometry`: every block's polyhedron at set-up (contract 1.1 §5), as
/// stored by the worker once set-up assembled the blocks; 409 before that.
async fn geometry(
    State(state): State<AppState>,
    JobIdPath(id): JobIdPath,
) -> Result<Response, ApiError> {
    let job = state
        .store
        .job(id)
        .await?
        .ok_or(ApiError::JobNotFound { id: id.to_string() })?;
    let text = state
        .store
        .geometry(id)
        .await?
        .ok_or(ApiError::GeometryNotReady {
            id: id.to_string(),
            status: job.status.as_str(),
        })?;
    Ok(([(header::CONTENT_TYPE, "application/json")], text).into_response())
}

/// `GET /v1/jobs/{id}/summary`: the result document without its energy and blocks arrays.
async fn summary(
    State(state): State<AppState>,
    JobIdPath(id): JobIdPath,
) -> Result<Response, ApiError> {
    require_done(&state, id, "the result summary").await?;
    let text = state
        .store
        .result_summary(id)
        .await?
        .ok_or_else(|| missing(id))?;
    Ok(([(header::CONTENT_TYPE, "application/json")], text).into_response())
}

/// `GET /v1/jobs/{id}/result`: the full result document (contract section 2), as stored.
async fn result(
    State(state): State<AppState>,
    JobIdPath(id): JobIdPath,
) -> Result<Response, ApiError> {
    require_done(&state, id, "the result document").await?;
    let text = state
        .store
        .result_document(id)
        .await?
        .ok_or_else(|| missing(id))?;
    Ok(([(header::CONTENT_TYPE, "application/json")], text).into_response())
}

fn missing(id: Uuid) -> ApiError {
    ApiError::Internal(format!("job {id} is done but has no stored result"))
}
