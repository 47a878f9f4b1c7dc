//! Results of a done job: final blocks, the summary, and the full result document, assembled
//! from the three parts the store keeps (issue 19, item 1): the summary, the energy series
//! (streamed to the store while the job ran) and the final blocks. The document is streamed:
//! its energy series is read a page at a time, so a 10^7-record result never sits in memory.

use super::error::ApiError;
use super::params::{JobIdPath, QueryParams};
use super::views::BlockList;
use super::{AppState, Routes};
use crate::store::{DynStore, EnergyQuery, JobStatus};
use axum::body::{Body, Bytes};
use axum::extract::State;
use axum::http::{header, HeaderName};
use axum::response::{IntoResponse, Response};
use axum::Json;
use slopedem_solver::result::BlockResult;
use tokio::sync::mpsc;
use uuid::Uuid;

/// Energy records read (and sent) at a time while `/result` streams.
const RESULT_PAGE: u32 = 10_000;
/// Blocks serialised into one chunk of `/result`.
const BLOCK_CHUNK: usize = 10_000;
/// Chunks buffered between the reader task and the connection.
const CHUNKS_BUFFERED: usize = 2;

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
pub(super) const BLOCK_COUNT: HeaderName = HeaderName::from_static("x-block-count");
/// Response header: floats per block of an f32 pose list.
pub(super) const FLOATS_PER_BLOCK: HeaderName = HeaderName::from_static("x-floats-per-block");

/// The f32 pose list of `GET /v1/jobs/{id}/blocks?format=f32`.
fn pose_bytes(blocks: &[BlockResult]) -> Vec<u8> {
    let mut out = Vec::with_capacity(blocks.len() * POSE_FLOATS * 4);
    for b in blocks {
        push_pose(
            &mut out,
            [&b.displacement, &b.rotation, &b.velocity],
            b.sliding,
            b.fixed,
        );
    }
    out
}

/// One block of an f32 pose list: displacement, rotation vector, velocity, then the flags
/// (bit 0 sliding, bit 1 fixed) as a float: [`POSE_FLOATS`] little-endian f32.
pub(super) fn push_pose(out: &mut Vec<u8>, state: [&[f64; 3]; 3], sliding: bool, fixed: bool) {
    let flags = f64::from(u8::from(sliding) | (u8::from(fixed) << 1));
    for v in state.into_iter().flatten().chain(std::iter::once(&flags)) {
        out.extend_from_slice(&(*v as f32).to_le_bytes());
    }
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

/// `GET /v1/jobs/{id}/result`: the full result document (contract section 2), assembled from
/// the stored summary, energy series and blocks, and streamed. The summary and the blocks are
/// read before the response starts (so a store failure there is a 500 in the error shape); a
/// store failure while the energy pages stream ends the response early (an incomplete body).
async fn result(
    State(state): State<AppState>,
    JobIdPath(id): JobIdPath,
) -> Result<Response, ApiError> {
    require_done(&state, id, "the result document").await?;
    let summary = state
        .store
        .result_summary(id)
        .await?
        .ok_or_else(|| missing(id))?;
    let trial = shown_trial(&summary).ok_or_else(|| corrupt_summary(id))?;
    let head = document_head(&summary).ok_or_else(|| corrupt_summary(id))?;
    let blocks = state.store.blocks(id).await?;
    let (tx, rx) = mpsc::channel(CHUNKS_BUFFERED);
    let store = state.store.clone();
    tokio::spawn(async move {
        let parts = DocumentParts {
            id,
            trial,
            head,
            blocks,
        };
        if let Err(Unsent::Store(e)) = parts.send(&store, &tx).await {
            tracing::error!(job = %id, error = %e, "reading the result's energy failed mid-stream");
            let _ = tx.send(Err(std::io::Error::other(e))).await;
        }
    });
    let body = Body::from_stream(tokio_stream::wrappers::ReceiverStream::new(rx));
    Ok(([(header::CONTENT_TYPE, "application/json")], body).into_response())
}

/// The trial whose energy the document shows: a search's `fos.shown_trial`, else 0. None when
/// the summary is not the JSON it should be.
fn shown_trial(summary: &str) -> Option<u32> {
    #[derive(serde::Deserialize)]
    struct Summary {
        fos: Option<Fos>,
    }
    #[derive(serde::Deserialize)]
    struct Fos {
        shown_trial: u32,
    }
    let s: Summary = serde_json::from_str(summary).ok()?;
    Some(s.fos.map_or(0, |f| f.shown_trial))
}

/// The summary object without its closing brace, ready for `,"energy":[...]`.
fn document_head(summary: &str) -> Option<String> {
    let inner = summary.trim_end().strip_suffix('}')?;
    let sep = if inner.trim_end().ends_with('{') {
        ""
    } else {
        ","
    };
    Some(format!("{inner}{sep}"))
}

/// Why the document stopped before its end.
enum Unsent {
    /// The client went away: nothing more to do.
    Gone,
    /// The store failed.
    Store(String),
}

type Chunks = mpsc::Sender<Result<Bytes, std::io::Error>>;

/// The parts of a done job's document still to send.
struct DocumentParts {
    id: Uuid,
    trial: u32,
    head: String,
    blocks: Vec<BlockResult>,
}

impl DocumentParts {
    /// Sends the document: the summary's fields, the energy series page by page, the blocks.
    async fn send(self, store: &DynStore, tx: &Chunks) -> Result<(), Unsent> {
        let mut buf = self.head.into_bytes();
        buf.extend_from_slice(b"\"energy\":[");
        let mut from_step = 0;
        let mut first = true;
        loop {
            let query = EnergyQuery {
                trial: self.trial,
                from_step,
                to_step: None,
                limit: RESULT_PAGE,
            };
            let page = store
                .energy(self.id, query)
                .await
                .map_err(|e| Unsent::Store(e.to_string()))?;
            for r in &page {
                push_item(&mut buf, &mut first, r)?;
            }
            let Some(last) = page.last() else { break };
            from_step = last.step + 1;
            if page.len() < RESULT_PAGE as usize {
                break;
            }
            chunk(tx, &mut buf).await?;
        }
        buf.extend_from_slice(b"],\"blocks\":[");
        let mut first = true;
        for blocks in self.blocks.chunks(BLOCK_CHUNK) {
            for b in blocks {
                push_item(&mut buf, &mut first, b)?;
            }
            chunk(tx, &mut buf).await?;
        }
        buf.extend_from_slice(b"]}");
        chunk(tx, &mut buf).await
    }
}

/// Appends one array item (with its comma) to `buf`.
fn push_item(
    buf: &mut Vec<u8>,
    first: &mut bool,
    item: &impl serde::Serialize,
) -> Result<(), Unsent> {
    if !std::mem::take(first) {
        buf.push(b',');
    }
    serde_json::to_writer(&mut *buf, item).map_err(|e| Unsent::Store(e.to_string()))
}

/// Sends what `buf` holds as one chunk.
async fn chunk(tx: &Chunks, buf: &mut Vec<u8>) -> Result<(), Unsent> {
    let bytes = Bytes::from(std::mem::take(buf));
    tx.send(Ok(bytes)).await.map_err(|_| Unsent::Gone)
}

fn corrupt_summary(id: Uuid) -> ApiError {
    ApiError::Internal(format!(
        "job {id}: its stored result summary is not a JSON object"
    ))
}

fn missing(id: Uuid) -> ApiError {
    ApiError::Internal(format!("job {id} is done but has no stored result"))
}
