//! The one error type of the HTTP API, and the one place it becomes a response:
//! `{"error": {"code": "...", "message": "...", "path": "..." | null}}`.
//!
//! `path` names the offending field: a JSON path into the scene (`blocks[3].polyhedron.faces[2]`),
//! a query parameter (`limit`), a path parameter (`id`) or a header (`Idempotency-Key`); it is
//! null only when no single field is at fault (a missing token, an internal error).

use crate::store::StoreError;
use axum::extract::rejection::{BytesRejection, PathRejection};
use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use serde::Serialize;
use slopedem_solver::scene::{SceneError, SceneErrorKind};

/// Everything a request can fail with.
#[derive(Debug, thiserror::Error)]
pub enum ApiError {
    /// The body is not well-formed JSON (or not UTF-8).
    #[error("{message}")]
    MalformedJson {
        /// Where the parser stopped ("" for the document root).
        path: String,
        /// The parser's message, with line and column.
        message: String,
    },
    /// Well-formed JSON that is not an acceptable scene.
    #[error("{message}")]
    InvalidScene {
        /// JSON path of the offending value.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// The body is larger than `--max-body-mb`.
    #[error("request body is larger than the limit of {limit_bytes} bytes (--max-body-mb)")]
    PayloadTooLarge {
        /// The limit in bytes.
        limit_bytes: usize,
    },
    /// No job has this id.
    #[error("no job with id {id}")]
    JobNotFound {
        /// The id as given.
        id: String,
    },
    /// No embedded asset or example scene has this name.
    #[error("no {what} named {name:?}")]
    NameNotFound {
        /// What was looked for ("asset", "example").
        what: &'static str,
        /// The name as given.
        name: String,
    },
    /// No route matches the request path.
    #[error("no route {path}; see /openapi.yaml")]
    RouteNotFound {
        /// The request path.
        path: String,
    },
    /// The route exists but not for this method.
    #[error("method {method} is not allowed on {path}")]
    MethodNotAllowed {
        /// The request method.
        method: String,
        /// The request path.
        path: String,
    },
    /// A query parameter is unknown, malformed or out of range.
    #[error("{message}")]
    InvalidParameter {
        /// The parameter name.
        name: String,
        /// What is wrong with it.
        message: String,
    },
    /// A request header is malformed.
    #[error("{message}")]
    InvalidHeader {
        /// The header name.
        name: &'static str,
        /// What is wrong with it.
        message: String,
    },
    /// Cancel of a job that has already finished.
    #[error("job {id} has already finished ({status}); there is nothing to cancel")]
    JobFinished {
        /// Job id.
        id: String,
        /// Its final status.
        status: &'static str,
    },
    /// The idempotency key was used before with a different body.
    #[error("Idempotency-Key {key:?} was already used for job {existing} with a different body")]
    IdempotencyConflict {
        /// The key.
        key: String,
        /// The job that holds it.
        existing: String,
    },
    /// Results asked for before the job is done.
    #[error("job {id} is {status}; {what} are available once it is done")]
    NotReady {
        /// Job id.
        id: String,
        /// Its status.
        status: &'static str,
        /// What was asked for.
        what: &'static str,
    },
    /// Slide flags asked for at a step the running job has not reached (or flushed) yet.
    #[error("job {id} has reached step {reached} of trial {trial} so far; step {step} is not available yet")]
    StepNotReached {
        /// Job id.
        id: String,
        /// The step asked for.
        step: u64,
        /// The trial asked for.
        trial: u32,
        /// The last step stored.
        reached: u64,
    },
    /// The geometry asked for before the job's set-up has assembled its blocks.
    #[error("job {id} is {status} and its set-up has not stored the geometry (yet); it is available once set-up is done")]
    GeometryNotReady {
        /// Job id.
        id: String,
        /// Its status.
        status: &'static str,
    },
    /// A history (or frame) asked for that the job's `control.history` does not store.
    #[error("job {id}: {what}")]
    HistoryNotStored {
        /// Job id.
        id: String,
        /// What is missing, and what the scene would need to ask for.
        what: String,
    },
    /// A bearer token is required and was missing or wrong.
    #[error("missing or wrong bearer token: send Authorization: Bearer <token>")]
    Unauthorized,
    /// The body is declared as something other than JSON.
    #[error("Content-Type {given:?} is not accepted; send application/json (or no Content-Type)")]
    UnsupportedMediaType {
        /// The Content-Type as given.
        given: String,
    },
    /// The body did not arrive within `--body-timeout-secs`.
    #[error("the request body did not arrive within {seconds} s (--body-timeout-secs)")]
    BodyTimeout {
        /// The limit, s.
        seconds: f64,
    },
    /// The request URI is longer than [`crate::http::MAX_URI_BYTES`].
    #[error("the request URI is {len} bytes; at most {limit} are accepted")]
    UriTooLong {
        /// Its length.
        len: usize,
        /// The limit.
        limit: usize,
    },
    /// Too many submissions are being received or validated at once.
    #[error("{limit} submissions are already being received or validated (--max-concurrent-submits); retry in a moment")]
    TooManySubmissions {
        /// The limit.
        limit: usize,
    },
    /// The store failed.
    #[error("storage error: {0}")]
    Store(#[from] StoreError),
    /// A bug or an unexpected state; details are in the server log.
    #[error("internal error: {0}")]
    Internal(String),
}

/// The JSON body of every error response.
#[derive(Debug, Serialize)]
struct ErrorBody<'a> {
    error: ErrorDetail<'a>,
}

#[derive(Debug, Serialize)]
struct ErrorDetail<'a> {
    code: &'static str,
    message: String,
    path: Option<&'a str>,
}

impl ApiError {
    /// The HTTP status of the error.
    pub fn status(&self) -> StatusCode {
        match self {
            ApiError::MalformedJson { .. }
            | ApiError::InvalidParameter { .. }
            | ApiError::InvalidHeader { .. } => StatusCode::BAD_REQUEST,
            ApiError::InvalidScene { .. } => StatusCode::UNPROCESSABLE_ENTITY,
            ApiError::PayloadTooLarge { .. } => StatusCode::PAYLOAD_TOO_LARGE,
            ApiError::JobNotFound { .. }
            | ApiError::NameNotFound { .. }
            | ApiError::RouteNotFound { .. } => StatusCode::NOT_FOUND,
            ApiError::MethodNotAllowed { .. } => StatusCode::METHOD_NOT_ALLOWED,
            ApiError::JobFinished { .. }
            | ApiError::IdempotencyConflict { .. }
            | ApiError::NotReady { .. }
            | ApiError::GeometryNotReady { .. }
            | ApiError::HistoryNotStored { .. }
            | ApiError::StepNotReached { .. } => StatusCode::CONFLICT,
            ApiError::Unauthorized => StatusCode::UNAUTHORIZED,
            ApiError::UnsupportedMediaType { .. } => StatusCode::UNSUPPORTED_MEDIA_TYPE,
            ApiError::BodyTimeout { .. } => StatusCode::REQUEST_TIMEOUT,
            ApiError::UriTooLong { .. } => StatusCode::URI_TOO_LONG,
            ApiError::TooManySubmissions { .. } => StatusCode::SERVICE_UNAVAILABLE,
            ApiError::Store(_) | ApiError::Internal(_) => StatusCode::INTERNAL_SERVER_ERROR,
        }
    }

    /// The stable machine-readable code of the error (listed in openapi.yaml).
    pub fn code(&self) -> &'static str {
        match self {
            ApiError::MalformedJson { .. } => "malformed_json",
            ApiError::InvalidScene { .. } => "invalid_scene",
            ApiError::PayloadTooLarge { .. } => "payload_too_large",
            ApiError::JobNotFound { .. } => "job_not_found",
            ApiError::NameNotFound { .. } => "not_found",
            ApiError::RouteNotFound { .. } => "route_not_found",
            ApiError::MethodNotAllowed { .. } => "method_not_allowed",
            ApiError::InvalidParameter { .. } => "invalid_parameter",
            ApiError::InvalidHeader { .. } => "invalid_header",
            ApiError::JobFinished { .. } => "job_finished",
            ApiError::IdempotencyConflict { .. } => "idempotency_key_reused",
            ApiError::NotReady { .. } => "result_not_ready",
            ApiError::GeometryNotReady { .. } => "geometry_not_ready",
            ApiError::StepNotReached { .. } => "step_not_reached",
            ApiError::HistoryNotStored { .. } => "history_not_stored",
            ApiError::Unauthorized => "unauthorized",
            ApiError::UnsupportedMediaType { .. } => "unsupported_media_type",
            ApiError::BodyTimeout { .. } => "body_timeout",
            ApiError::UriTooLong { .. } => "uri_too_long",
            ApiError::TooManySubmissions { .. } => "too_many_submissions",
            ApiError::Store(_) => "storage_error",
            ApiError::Internal(_) => "internal",
        }
    }

    /// The offending field, if one is at fault.
    pub fn path(&self) -> Option<&str> {
        match self {
            ApiError::MalformedJson { path, .. } | ApiError::InvalidScene { path, .. } => {
                Some(path)
            }
            ApiError::PayloadTooLarge { .. } | ApiError::BodyTimeout { .. } => Some(""),
            ApiError::UnsupportedMediaType { .. } => Some("Content-Type"),
            ApiError::JobNotFound { .. }
            | ApiError::JobFinished { .. }
            | ApiError::NotReady { .. }
            | ApiError::GeometryNotReady { .. } => Some("id"),
            ApiError::InvalidParameter { name, .. } => Some(name),
            ApiError::NameNotFound { .. } => Some("name"),
            ApiError::InvalidHeader { name, .. } => Some(name),
            ApiError::IdempotencyConflict { .. } => Some("Idempotency-Key"),
            ApiError::StepNotReached { .. } => Some("step"),
            ApiError::HistoryNotStored { .. } => Some("control.history"),
            ApiError::RouteNotFound { .. }
            | ApiError::MethodNotAllowed { .. }
            | ApiError::Unauthorized
            | ApiError::UriTooLong { .. }
            | ApiError::TooManySubmissions { .. }
            | ApiError::Store(_)
            | ApiError::Internal(_) => None,
        }
    }

    /// A query-parameter error.
    pub fn param(name: impl Into<String>, message: impl Into<String>) -> ApiError {
        ApiError::InvalidParameter {
            name: name.into(),
            message: message.into(),
        }
    }
}

impl From<SceneError> for ApiError {
    fn from(e: SceneError) -> Self {
        match e.kind {
            SceneErrorKind::MalformedJson => ApiError::MalformedJson {
                path: e.path,
                message: e.message,
            },
            SceneErrorKind::InvalidScene => ApiError::InvalidScene {
                path: e.path,
                message: e.message,
            },
        }
    }
}

impl ApiError {
    /// Maps axum's body rejection: over the limit is 413, anything else 400.
    pub fn from_body_rejection(r: BytesRejection, limit_bytes: usize) -> ApiError {
        if r.status() == StatusCode::PAYLOAD_TOO_LARGE {
            ApiError::PayloadTooLarge { limit_bytes }
        } else {
            ApiError::MalformedJson {
                path: String::new(),
                message: format!("could not read the request body: {r}"),
            }
        }
    }
}

impl From<PathRejection> for ApiError {
    fn from(r: PathRejection) -> Self {
        ApiError::param("id", format!("bad path parameter: {r}"))
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let status = self.status();
        if status.is_server_error() {
            tracing::error!(error = %self, "request failed");
        }
        let message = match &self {
            // Do not leak driver details to clients; the log has them.
            ApiError::Store(_) => "storage error; see the server log".to_string(),
            other => other.to_string(),
        };
        let body = ErrorBody {
            error: ErrorDetail {
                code: self.code(),
                message,
                path: self.path(),
            },
        };
        let mut response = (status, axum::Json(body)).into_response();
        if status == StatusCode::UNAUTHORIZED {
            response
                .headers_mut()
                .insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
        }
        if status == StatusCode::SERVICE_UNAVAILABLE {
            response
                .headers_mut()
                .insert(header::RETRY_AFTER, HeaderValue::from_static("1"));
        }
        if matches!(
            status,
            StatusCode::REQUEST_TIMEOUT | StatusCode::URI_TOO_LONG
        ) {
            // The rest of the request may still be on its way: do not read it.
            response
                .headers_mut()
                .insert(header::CONNECTION, HeaderValue::from_static("close"));
        }
        response
    }
}
