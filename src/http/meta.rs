//! Routes outside /v1 that need no token: health check and the API description.

use super::error::ApiError;
use super::views::Health;
use super::{AppState, Routes};
use axum::extract::State;
use axum::http::header;
use axum::response::IntoResponse;
use axum::Json;

/// openapi.yaml at the repository top, served as is.
pub const OPENAPI_YAML: &str = include_str!("../../openapi.yaml");

pub(super) fn routes(r: Routes) -> Routes {
    r.get("/healthz", healthz).get("/openapi.yaml", openapi)
}

/// `GET /healthz`: 200 when the store answers.
async fn healthz(State(state): State<AppState>) -> Result<Json<Health>, ApiError> {
    state.store.ping().await?;
    Ok(Json(Health {
        status: "ok",
        solver_version: slopedem_solver::SOLVER_VERSION,
    }))
}

/// `GET /openapi.yaml`.
async fn openapi() -> impl IntoResponse {
    ([(header::CONTENT_TYPE, "application/yaml")], OPENAPI_YAML)
}
