//! Results of a done job: final blocks, the summary, and the full result document.

use super::error::ApiError;
use super::params::JobIdPath;
use super::views::BlockList;
use super::{AppState, Routes};
use crate::store::JobStatus;
use axum::extract::State;
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::Json;
use uuid::Uuid;

pub(super) fn routes(r: Routes) -> Routes {
    r.get("/v1/jobs/{id}/blocks", blocks)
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

/// `GET /v1/jobs/{id}/blocks`: the final state of every block.
async fn blocks(
    State(state): State<AppState>,
    JobIdPath(id): JobIdPath,
) -> Result<Json<BlockList>, ApiError> {
    require_done(&state, id, "block results").await?;
    let blocks = state.store.blocks(id).await?;
    Ok(Json(BlockList {
        job: id.to_string(),
        blocks,
    }))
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
