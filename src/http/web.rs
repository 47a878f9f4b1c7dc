//! The browser view (issue 16): `GET /` (the job list and the submit form) and
//! `GET /jobs/{job}` (one job), their assets and the example scenes, all embedded in the
//! binary and served without a token. The page is a static shell: it calls the public /v1
//! API itself (with the token it asks for, kept in sessionStorage), so these routes read
//! nothing from the store and reveal nothing about which jobs exist.

use super::error::ApiError;
use super::Routes;
use axum::extract::Path;
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::Json;

/// The one HTML page; the script reads the path to know which view to show.
const PAGE: &str = include_str!("../web/index.html");

/// Embedded assets: name, content type, bytes.
const ASSETS: &[(&str, &str, &[u8])] = &[
    ("app.js", JS, include_bytes!("../web/app.js")),
    ("charts.js", JS, include_bytes!("../web/charts.js")),
    ("view3d.js", JS, include_bytes!("../web/view3d.js")),
    ("stereonet.js", JS, include_bytes!("../web/stereonet.js")),
    (
        "app.css",
        "text/css; charset=utf-8",
        include_bytes!("../web/app.css"),
    ),
    (
        "three.module.js",
        JS,
        include_bytes!("../web/vendor/three/three.module.js"),
    ),
    (
        "three.core.js",
        JS,
        include_bytes!("../web/vendor/three/three.core.js"),
    ),
    (
        "OrbitControls.js",
        JS,
        include_bytes!("../web/vendor/three/OrbitControls.js"),
    ),
    (
        "three-LICENSE.txt",
        TEXT,
        include_bytes!("../web/vendor/three/LICENSE"),
    ),
];
const JS: &str = "text/javascript; charset=utf-8";
const TEXT: &str = "text/plain; charset=utf-8";

/// The example scenes of the repository (examples/NAME.json).
pub const EXAMPLES: &[(&str, &str)] = &[
    (
        "deformable-column",
        include_str!("../../examples/deformable-column.json"),
    ),
    ("open-pit", include_str!("../../examples/open-pit.json")),
    (
        "planar-slope",
        include_str!("../../examples/planar-slope.json"),
    ),
    (
        "sliding-block",
        include_str!("../../examples/sliding-block.json"),
    ),
    (
        "stack-of-five",
        include_str!("../../examples/stack-of-five.json"),
    ),
    (
        "stuck-block",
        include_str!("../../examples/stuck-block.json"),
    ),
    (
        "toppling-column",
        include_str!("../../examples/toppling-column.json"),
    ),
    (
        "toppling-slope",
        include_str!("../../examples/toppling-slope.json"),
    ),
    (
        "wedge-slope",
        include_str!("../../examples/wedge-slope.json"),
    ),
];

pub(super) fn routes(r: Routes) -> Routes {
    r.get("/", page)
        .get("/jobs/{job}", page)
        .get("/assets/{name}", asset)
        .get("/examples", example_list)
        .get("/examples/{name}", example)
}

/// The page must never be cached across versions, and must load nothing from elsewhere.
const CSP: &str = "default-src 'self'; img-src 'self' data: blob:; style-src 'self' 'unsafe-inline'; script-src 'self'; connect-src 'self'";

async fn page() -> Response {
    (
        [
            (header::CONTENT_TYPE, "text/html; charset=utf-8"),
            (header::CONTENT_SECURITY_POLICY, CSP),
            (header::CACHE_CONTROL, "no-cache"),
        ],
        PAGE,
    )
        .into_response()
}

async fn asset(Path(name): Path<String>) -> Result<Response, ApiError> {
    let (_, content_type, bytes) =
        ASSETS
            .iter()
            .find(|(n, _, _)| *n == name)
            .ok_or(ApiError::NameNotFound {
                what: "asset",
                name: name.clone(),
            })?;
    Ok((
        [
            (header::CONTENT_TYPE, *content_type),
            (header::CACHE_CONTROL, "no-cache"),
        ],
        *bytes,
    )
        .into_response())
}

/// `{"examples": ["open-pit", ...]}`.
#[derive(serde::Serialize)]
struct ExampleList {
    examples: Vec<&'static str>,
}

async fn example_list() -> Json<ExampleList> {
    Json(ExampleList {
        examples: EXAMPLES.iter().map(|(n, _)| *n).collect(),
    })
}

async fn example(Path(name): Path<String>) -> Result<Response, ApiError> {
    let stem = name.strip_suffix(".json").unwrap_or(&name);
    let (_, text) = EXAMPLES
        .iter()
        .find(|(n, _)| *n == stem)
        .ok_or(ApiError::NameNotFound {
            what: "example",
            name: name.clone(),
        })?;
    Ok(([(header::CONTENT_TYPE, "application/json")], *text).into_response())
}
