//! `/v1/jobs`: submit, list, look up, cancel, and the scene as received.

use super::error::ApiError;
use super::params::{JobIdPath, QueryParams};
use super::views::{JobList, JobView};
use super::{AppState, Routes};
use crate::store::{CancelOutcome, JobCursor, JobFilter, JobStatus, NewJob, Submitted};
use axum::body::Bytes;
use axum::extract::{FromRequest as _, Request, State};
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
///
/// The body is read only once a submission slot is free (the socket holds it meanwhile), and
/// must arrive within `--body-timeout-secs`.
async fn submit(State(state): State<AppState>, request: Request) -> Result<Response, ApiError> {
    let headers = request.headers().clone();
    json_content_type(&headers)?;
    let key = idempotency_key(&headers)?;
    let _slot = match tokio::time::timeout(
        state.submit_queue_wait,
        state.submits.clone().acquire_owned(),
    )
    .await
    {
        Ok(Ok(permit)) => permit,
        Ok(Err(_)) | Err(_) => {
            return Err(ApiError::TooManySubmissions {
                limit: state.max_concurrent_submits,
            })
        }
    };
    let body = match tokio::time::timeout(state.body_timeout, Bytes::from_request(request, &state))
        .await
    {
        Ok(Ok(body)) => body,
        Ok(Err(r)) => return Err(ApiError::from_body_rejection(r, state.max_body_bytes)),
        Err(_) => {
            return Err(ApiError::BodyTimeout {
                seconds: state.body_timeout.as_secs_f64(),
            })
        }
    };
    // Parsing and validating a large scene is CPU work: keep it off the async threads. The size
    // limits are checked before any polyhedron is built, the budgets after validation.
    let limits = state.limits;
    let (text, label, body_hash, scene_hash, block_ids) = tokio::task::spawn_blocking(move || {
        let text = match String::from_utf8(body.to_vec()) {
            Ok(t) => t,
            Err(e) => {
                return Err(ApiError::MalformedJson {
                    path: String::new(),
                    message: format!("the body is not UTF-8 text: {e}"),
                })
            }
        };
        let scene = slopedem_solver::budget::parse_scene_within(&text, &limits)?;
        check_name_lengths(&scene)?;
        let body_hash = sha256_hex(text.as_bytes());
        let scene_hash = scene.canonical_hash();
        let block_ids = scene.blocks.as_ref().map(|blocks| {
            serde_json::to_string(&blocks.iter().map(|b| b.id.as_str()).collect::<Vec<_>>())
                .unwrap_or_default()
        });
        // The parsed scene is dropped here too: freeing a large one is not async work either.
        Ok((text, scene.label, body_hash, scene_hash, block_ids))
    })
    .await
    .map_err(|e| ApiError::Internal(format!("validating the scene failed: {e}")))??;
    let job = NewJob {
        id: Uuid::now_v7(),
        label,
        scene: text,
        scene_hash,
        body_hash,
        block_ids,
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

/// Longest scene `label` accepted, bytes (it is listed with every job).
pub const MAX_LABEL_BYTES: usize = 1024;
/// Longest block id, material name or joint name accepted, bytes.
pub const MAX_ID_BYTES: usize = 256;

/// Rejects (422) a label or a name longer than the limits above.
fn check_name_lengths(scene: &slopedem_solver::scene::Scene) -> Result<(), ApiError> {
    let too_long = |path: String, what: &str, len: usize, limit: usize| ApiError::InvalidScene {
        path,
        message: format!("{what} is {len} bytes long; at most {limit} are accepted"),
    };
    if scene.label.len() > MAX_LABEL_BYTES {
        return Err(too_long(
            "label".into(),
            "the label",
            scene.label.len(),
            MAX_LABEL_BYTES,
        ));
    }
    for (map, names) in [
        ("materials", scene.materials.keys().collect::<Vec<_>>()),
        ("joints", scene.joints.keys().collect()),
    ] {
        if let Some(name) = names.into_iter().find(|n| n.len() > MAX_ID_BYTES) {
            let shown: String = name.chars().take(32).collect();
            return Err(too_long(
                format!("{map}.{shown}…"),
                "the name",
                name.len(),
                MAX_ID_BYTES,
            ));
        }
    }
    for (i, b) in scene.blocks.iter().flatten().enumerate() {
        if b.id.len() > MAX_ID_BYTES {
            return Err(too_long(
                format!("blocks[{i}].id"),
                "the block id",
                b.id.len(),
                MAX_ID_BYTES,
            ));
        }
    }
    Ok(())
}

/// Accepts `application/json` (any parameters, any case) or no Content-Type at all.
fn json_content_type(headers: &HeaderMap) -> Result<(), ApiError> {
    let Some(value) = headers.get(header::CONTENT_TYPE) else {
        return Ok(());
    };
    let given = String::from_utf8_lossy(value.as_bytes()).into_owned();
    let media = given.split(';').next().unwrap_or("").trim();
    if media.eq_ignore_ascii_case("application/json") {
        Ok(())
    } else {
        Err(ApiError::UnsupportedMediaType { given })
    }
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
        // Exactly as openapi.yaml's pattern says: names separated by commas, nothing else.
        for part in raw.split(',') {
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

/// Accepts exactly openapi.yaml's pattern `^j1\.0*[1-9a-f][0-9a-f]{0,14}$`.
fn decode_cursor(raw: &str) -> Result<JobCursor, ApiError> {
    raw.strip_prefix("j1.")
        .filter(|hex| hex.bytes().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f')))
        .map(|hex| hex.trim_start_matches('0'))
        .filter(|digits| (1..=15).contains(&digits.len()))
        .and_then(|digits| i64::from_str_radix(digits, 16).ok())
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
        assert_eq!(decode_cursor("j1.00ff").ok(), Some(JobCursor(255)));
        for junk in [
            "",
            "12",
            "j1.",
            "j1.zz",
            "j1.-5",
            "j1.0",
            "j1.+5",
            "j1.A",
            " j1.5",
            "j1.5 ",
            "j1.1000000000000000",
        ] {
            assert!(decode_cursor(junk).is_err(), "{junk}");
        }
    }
}
