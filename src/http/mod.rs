//! The HTTP API (axum): one router per resource, one error type ([`ApiError`]), bearer-token
//! check on every /v1 path (before routing, so unknown /v1 routes and wrong methods ask for
//! the token first), URI length and body limits, panics caught into the error shape.
//!
//! Routes are added through [`Routes`], which records every (method, path) it serves, so
//! [`route_table`] is exactly what the router answers (the OpenAPI test checks it against
//! openapi.yaml).

pub mod error;
mod history;
mod jobs;
mod meta;
pub mod params;
mod results;
mod series;
pub mod views;
mod web;

pub use error::ApiError;

use crate::store::DynStore;
use axum::extract::{DefaultBodyLimit, Request, State};
use axum::handler::Handler;
use axum::http::{header, Method, Uri};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::MethodRouter;
use axum::Router;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::{Notify, Semaphore};

/// Longest request URI (path and query) accepted, bytes; longer is 414.
pub const MAX_URI_BYTES: usize = 8 * 1024;

/// What every handler can reach.
#[derive(Clone)]
pub struct AppState {
    /// The job store.
    pub store: DynStore,
    /// Woken on every submission so an idle worker claims at once.
    pub queue: Arc<Notify>,
    /// When set, every /v1 route requires `Authorization: Bearer <token>`.
    pub api_token: Option<Arc<str>>,
    /// Largest accepted request body, bytes.
    pub max_body_bytes: usize,
    /// Time allowed to receive a whole request body (`--body-timeout-secs`).
    pub body_timeout: Duration,
    /// Submissions being received or validated at once (`--max-concurrent-submits`).
    pub submits: Arc<Semaphore>,
    /// The size of `submits`.
    pub max_concurrent_submits: usize,
    /// How long a submission waits for a slot before 503 `too_many_submissions`.
    pub submit_queue_wait: Duration,
    /// Resource budgets a scene must fit (`--max-job-memory-mb`, `--max-job-records`, ...).
    pub limits: slopedem_solver::budget::Limits,
}

/// One route the router serves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RouteSpec {
    /// HTTP method, upper case.
    pub method: &'static str,
    /// Path template in OpenAPI (and axum 0.8) syntax, e.g. `/v1/jobs/{id}`.
    pub path: &'static str,
    /// Whether the route requires the bearer token (when one is configured).
    pub authenticated: bool,
}

/// A router under construction that remembers the routes it was given.
pub(crate) struct Routes {
    router: Router<AppState>,
    table: Vec<RouteSpec>,
    authenticated: bool,
}

impl Routes {
    fn new(authenticated: bool) -> Routes {
        Routes {
            router: Router::new(),
            table: Vec::new(),
            authenticated,
        }
    }

    fn add(
        mut self,
        method: &'static str,
        path: &'static str,
        route: MethodRouter<AppState>,
    ) -> Routes {
        self.router = self.router.route(path, route);
        self.table.push(RouteSpec {
            method,
            path,
            authenticated: self.authenticated,
        });
        self
    }

    /// Adds a GET route.
    pub(crate) fn get<H: Handler<T, AppState>, T: 'static>(
        self,
        path: &'static str,
        handler: H,
    ) -> Routes {
        self.add("GET", path, axum::routing::get(handler))
    }

    /// Adds a POST route.
    pub(crate) fn post<H: Handler<T, AppState>, T: 'static>(
        self,
        path: &'static str,
        handler: H,
    ) -> Routes {
        self.add("POST", path, axum::routing::post(handler))
    }
}

fn build() -> (Router<AppState>, Router<AppState>, Vec<RouteSpec>) {
    let v1 = history::routes(results::routes(series::routes(jobs::routes(Routes::new(
        true,
    )))));
    let open = web::routes(meta::routes(Routes::new(false)));
    let mut table = v1.table;
    table.extend(open.table);
    (v1.router, open.router, table)
}

/// Every (method, path) the router serves.
pub fn route_table() -> Vec<RouteSpec> {
    build().2
}

/// The whole API with its layers, ready to serve.
pub fn router(state: AppState) -> Router {
    let (v1, open, _) = build();
    v1.merge(open)
        .fallback(route_not_found)
        .method_not_allowed_fallback(method_not_allowed)
        .layer(middleware::from_fn_with_state(state.clone(), require_token))
        .layer(middleware::from_fn(limit_uri))
        .layer(DefaultBodyLimit::max(state.max_body_bytes))
        .layer(tower_http::catch_panic::CatchPanicLayer::custom(
            panic_response,
        ))
        .layer(tower_http::trace::TraceLayer::new_for_http())
        .with_state(state)
}

/// Rejects a URI over [`MAX_URI_BYTES`] (414).
async fn limit_uri(request: Request, next: Next) -> Response {
    let len = request
        .uri()
        .path_and_query()
        .map_or(0, |pq| pq.as_str().len());
    if len > MAX_URI_BYTES {
        return ApiError::UriTooLong {
            len,
            limit: MAX_URI_BYTES,
        }
        .into_response();
    }
    next.run(request).await
}

/// Whether a request path is under /v1 (and so needs the token when one is set).
fn is_v1(path: &str) -> bool {
    path == "/v1" || path.starts_with("/v1/")
}

/// Rejects /v1 requests without the configured bearer token. It runs before routing, so a
/// client without the token learns nothing about which /v1 routes exist.
async fn require_token(State(state): State<AppState>, request: Request, next: Next) -> Response {
    if let (Some(token), true) = (&state.api_token, is_v1(request.uri().path())) {
        let given = request
            .headers()
            .get(header::AUTHORIZATION)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.strip_prefix("Bearer "))
            .map(str::trim);
        if !given.is_some_and(|g| constant_time_eq(g.as_bytes(), token.as_bytes())) {
            return ApiError::Unauthorized.into_response();
        }
    }
    next.run(request).await
}

/// Compares without an early exit, so response time does not reveal a matching prefix.
fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

async fn route_not_found(uri: Uri) -> ApiError {
    ApiError::RouteNotFound {
        path: uri.path().to_string(),
    }
}

async fn method_not_allowed(method: Method, uri: Uri) -> ApiError {
    ApiError::MethodNotAllowed {
        method: method.to_string(),
        path: uri.path().to_string(),
    }
}

fn panic_response(panic: Box<dyn std::any::Any + Send + 'static>) -> Response {
    let what = if let Some(s) = panic.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = panic.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".to_string()
    };
    ApiError::Internal(format!("a request handler panicked: {what}")).into_response()
}
