//! `/v1/jobs`: submit, list, look up, cancel, and the scene as received.

use super::error::ApiError;
use super::params::{JobIdPath, QueryParams};
use super::views::{JobList, JobView};
use super::{AppState, Routes};
use crate::store::{CancelOutcome, JobCursor, JobFilter, JobStatus, NewJob, Submitted};
use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::State;
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use uuid::Uuid;

pub(super) fn routes(r: Routes) -> Routes {
    r.post("/v1/jobs", submit)
        .get("/v1/jobs", list)
        .get("/v1/jobs/{id}", get_job)
        .post("/v1/jobs/{id}/cancel", cancel)
        .get("/v1/jobs/{id}/scene", scene)
}

/// Header a client sends to make a submission safe to retry.
const IDEMPOTENCY_KEY: &str = "Idempotency-Key";
/// Longest accepted idempotency key.
const MAX_KEY_LEN: usize = 255;
/// Default and largest page of the job list.
const LIST_DEFAULT: u32 = 50;
const LIST_MAX: u32 = 1000;

/// `POST /v1/jobs`: validates the scene and queues it (202), or answers a retry (200).
async fn submit(
    State(state): State<AppState>,
    headers: HeaderMap,
    body: Result<Bytes, BytesRejection>,
) -> Result<Response, ApiError> {
    let body = body.map_err(|r| ApiError::from_body_rejection(r, state.max_body_bytes))?;
    let key = idempotency_key(&headers)?;
    // Parsing and validating a large scene is CPU work: keep it off the async threads.
    let (text, scene, body_hash) = tokio::task::spawn_blocking(move || {
        let text = match String::from_utf8(body.to_vec()) {
            Ok(t) => t,
            Err(e) => {
                return Err(ApiError::MalformedJson {
                    path: String::new(),
                    message: format!("the body is not UTF-8 text: {e}"),
                })
            }
        };
        let scene = slopedem_solver::scene::parse_scene(&text)?;
        let body_hash = sha256_hex(text.as_bytes());
        Ok((text, scene, body_hash))
    })
    .await
    .map_err(|e| ApiError::Internal(format!("validating the scene failed: {e}")))??;
    let job = NewJob {
        id: Uuid::now_v7(),
        label: scene.label.clone(),
        scene: text,
        scene_hash: scene.canonical_hash(),
        body_hash,
        idempotency_key: key.clone(),
        solver_version: slopedem_solver::SOLVER_VERSION.to_string(),
    };
    match state.store.submit(job).await? {
        Submitted::Created(job) => {
            state.queue.notify_one();
            Ok(job_response(StatusCode::ACCEPTED, job.into()))
        }
        Submitted::Existing(job) => Ok(job_response(StatusCode::OK, job.into())),
        Submitted::KeyConflict { existing } => Err(ApiError::IdempotencyConflict {
            key: key.unwrap_or_default(),
            existing: existing.to_string(),
        }),
    }
}

fn job_response(status: StatusCode, job: JobView) -> Response {
    let location = HeaderValue::from_str(&format!("/v1/jobs/{}", job.id)).ok();
    let mut response = (status, Json(job)).into_response();
    if let Some(location) = location {
        response.headers_mut().insert(header::LOCATION, location);
    }
    response
}

fn idempotency_key(headers: &HeaderMap) -> Result<Option<String>, ApiError> {
    let Some(value) = headers.get(IDEMPOTENCY_KEY) else {
        return Ok(None);
    };
    let bad = |message: String| ApiError::InvalidHeader {
        name: IDEMPOTENCY_KEY,
        message,
    };
    let key = value
        .to_str()
        .map_err(|_| bad("Idempotency-Key must be visible ASCII".to_string()))?
        .trim();
    if key.is_empty() || key.len() > MAX_KEY_LEN {
        return Err(bad(format!(
            "Idempotency-Key must be 1 to {MAX_KEY_LEN} characters, got {}",
            key.len()
        )));
    }
    Ok(Some(key.to_string()))
}

fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// `GET /v1/jobs/{id}`.
async fn get_job(
    State(state): State<AppState>,
    JobIdPath(id): JobIdPath,
) -> Result<Json<JobView>, ApiError> {
    let job = state
        .store
        .job(id)
        .await?
        .ok_or(ApiError::JobNotFound { id: id.to_string() })?;
    Ok(Json(job.into()))
}

/// `GET /v1/jobs/{id}/scene`: the scene exactly as it was submitted.
async fn scene(
    State(state): State<AppState>,
    JobIdPath(id): JobIdPath,
) -> Result<Response, ApiError> {
    let text = state
        .store
        .scene(id)
        .await?
        .ok_or(ApiError::JobNotFound { id: id.to_string() })?;
    Ok(([(header::CONTENT_TYPE, "application/json")], text).into_response())
}

/// `GET /v1/jobs?status=&limit=&cursor=`: newest first.
async fn list(
    State(state): State<AppState>,
    params: QueryParams,
) -> Result<Json<JobList>, ApiError> {
    params.allow_only(&["status", "limit", "cursor"])?;
    let mut statuses = Vec::new();
    if let Some(raw) = params.get("status") {
        for part in raw.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let st = JobStatus::parse(part).ok_or_else(|| {
                ApiError::param(
                    "status",
                    format!("unknown status {part:?}; use queued, running, done, failed or cancelled (comma-separated)"),
                )
            })?;
            statuses.push(st);
        }
    }
    let limit = params.u32_in("limit", 1, LIST_MAX)?.unwrap_or(LIST_DEFAULT);
    let after = params.get("cursor").map(decode_cursor).transpose()?;
    let page = state
        .store
        .list_jobs(JobFilter {
            statuses,
            limit,
            after,
        })
        .await?;
    Ok(Json(JobList {
        jobs: page.jobs.into_iter().map(JobView::from).collect(),
        next_cursor: page.next.map(encode_cursor),
    }))
}

/// Cursors are opaque to clients; this is their only encoder.
fn encode_cursor(c: JobCursor) -> String {
    format!("j1.{:x}", c.0)
}

fn decode_cursor(raw: &str) -> Result<JobCursor, ApiError> {
    raw.strip_prefix("j1.")
        .and_then(|hex| i64::from_str_radix(hex, 16).ok())
        .filter(|v| *v > 0)
        .map(JobCursor)
        .ok_or_else(|| {
            ApiError::param(
                "cursor",
                format!("cursor {raw:?} is not one this server gave out"),
            )
        })
}

/// `POST /v1/jobs/{id}/cancel`: a queued job is cancelled at once (200); a running one is
/// asked to stop (202) and ends as cancelled within a second; a finished one is 409.
async fn cancel(
    State(state): State<AppState>,
    JobIdPath(id): JobIdPath,
) -> Result<Response, ApiError> {
    match state.store.request_cancel(id).await? {
        CancelOutcome::NotFound => Err(ApiError::JobNotFound { id: id.to_string() }),
        CancelOutcome::Cancelled(job) => Ok(job_response(StatusCode::OK, job.into())),
        CancelOutcome::Requested(job) => Ok(job_response(StatusCode::ACCEPTED, job.into())),
        CancelOutcome::AlreadyFinished(job) => Err(ApiError::JobFinished {
            id: id.to_string(),
            status: job.status.as_str(),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cursor_round_trips_and_rejects_junk() {
        let c = JobCursor(12345);
        assert_eq!(decode_cursor(&encode_cursor(c)).ok(), Some(c));
        for junk in ["", "12", "j1.", "j1.zz", "j1.-5", "j1.0"] {
            assert!(decode_cursor(junk).is_err(), "{junk}");
        }
    }
}
