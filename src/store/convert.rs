//! Conversions both stores share: job ids and statuses read back from a row, integer columns
//! (SQL has signed 64-bit integers only), and the summary document stored beside a result.

use super::{JobStatus, StoreError};
use slopedem_solver::result::ResultDoc;
use uuid::Uuid;

/// The result document without its long arrays (energy, blocks).
pub(super) fn summary_json(doc: &ResultDoc) -> Result<String, StoreError> {
    let mut v = serde_json::to_value(doc).map_err(|e| StoreError::Corrupt(e.to_string()))?;
    if let Some(o) = v.as_object_mut() {
        o.remove("energy");
        o.remove("blocks");
    }
    serde_json::to_string(&v).map_err(|e| StoreError::Corrupt(e.to_string()))
}

/// A stored job id.
pub(super) fn parse_id(s: &str) -> Result<Uuid, StoreError> {
    Uuid::parse_str(s).map_err(|e| StoreError::Corrupt(format!("job id {s:?}: {e}")))
}

/// A stored job status.
pub(super) fn parse_status(s: &str) -> Result<JobStatus, StoreError> {
    JobStatus::parse(s).ok_or_else(|| StoreError::Corrupt(format!("job status {s:?}")))
}

/// A count or step for an INTEGER column.
pub(super) fn to_i64(v: u64, what: &str) -> Result<i64, StoreError> {
    i64::try_from(v).map_err(|_| StoreError::OutOfRange(format!("{what} = {v}")))
}

/// An INTEGER column read back as a count or step.
pub(super) fn to_u64(v: i64, what: &str) -> Result<u64, StoreError> {
    u64::try_from(v).map_err(|_| StoreError::Corrupt(format!("{what} = {v}")))
}

/// An INTEGER column read back as a 32-bit count.
pub(super) fn to_u32(v: i64, what: &str) -> Result<u32, StoreError> {
    u32::try_from(v).map_err(|_| StoreError::Corrupt(format!("{what} = {v}")))
}

/// The six optional start columns of a stored block (idx..irz) from its result: the
/// equilibrium start's displacement and rotation, or six NULLs for a run started at rest.
pub(super) fn initial_columns(b: &slopedem_solver::result::BlockResult) -> [Option<f64>; 6] {
    let (d, r) = (b.initial_displacement, b.initial_rotation);
    [
        d.map(|v| v[0]),
        d.map(|v| v[1]),
        d.map(|v| v[2]),
        r.map(|v| v[0]),
        r.map(|v| v[1]),
        r.map(|v| v[2]),
    ]
}

/// Three optional columns read back as one optional vector (present only when all are).
pub(super) fn optional_triple(a: Option<f64>, b: Option<f64>, c: Option<f64>) -> Option<[f64; 3]> {
    Some([a?, b?, c?])
}
