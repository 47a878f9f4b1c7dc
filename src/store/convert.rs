//! Conversions both stores share: job ids and statuses read back from a row, integer columns
//! (SQL has signed 64-bit integers only), and the summary document stored beside a result.

use super::{JobStatus, StoreError};
use slopedem_solver::result::ResultDoc;
use uuid::Uuid;

/// The result document without its long arrays (energy, blocks): what a done job's result row
/// stores. The energy series is in the store already (streamed while the job ran) and the blocks
/// go to their own table, so `/result` is assembled from the three (issue 19, item 1). Both
/// stores make it before they open the finish transaction, so the write lock (SQLite's `BEGIN
/// IMMEDIATE`, PostgreSQL's row lock) is not held while anything is serialised.
pub(super) fn summary_json(doc: &ResultDoc) -> Result<String, StoreError> {
    // Every field but the long arrays, copied (exhaustive: a new field must be decided on).
    let ResultDoc {
        label,
        outcome,
        stop_reason,
        steps,
        time,
        dt,
        critical_dt,
        wall_seconds,
        energy: _,
        blocks: _,
        joints,
        diagnostics,
        fos,
        initial,
        kinematics,
        loads,
        bolts,
        base_motion,
        // Streamed to the history table as the job ran (the worker's result has none).
        histories: _,
    } = doc;
    let lean = ResultDoc {
        label: label.clone(),
        outcome: *outcome,
        stop_reason: stop_reason.clone(),
        steps: *steps,
        time: *time,
        dt: *dt,
        critical_dt: *critical_dt,
        wall_seconds: *wall_seconds,
        energy: Vec::new(),
        blocks: Vec::new(),
        joints: joints.clone(),
        diagnostics: diagnostics.clone(),
        fos: fos.clone(),
        initial: initial.clone(),
        kinematics: kinematics.clone(),
        loads: loads.clone(),
        bolts: bolts.clone(),
        base_motion: base_motion.clone(),
        histories: Default::default(),
    };
    let mut v = serde_json::to_value(&lean).map_err(|e| StoreError::Corrupt(e.to_string()))?;
    if let Some(o) = v.as_object_mut() {
        o.remove("energy");
        o.remove("blocks");
    }
    serde_json::to_string(&v).map_err(|e| StoreError::Corrupt(e.to_string()))
}

/// A history record's twelve state values (dx … wz) as the 96 little-endian bytes the
/// stores keep in one column: exact for every double, -0.0 and all.
pub(super) fn history_state_bytes(r: &slopedem_solver::result::HistoryRecord) -> Vec<u8> {
    r.values().iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// The record of a stored history row.
pub(super) fn history_record(
    step: i64,
    time: f64,
    state: &[u8],
) -> Result<slopedem_solver::result::HistoryRecord, StoreError> {
    if state.len() != 96 {
        return Err(StoreError::Corrupt(format!(
            "history state of {} bytes (96 expected)",
            state.len()
        )));
    }
    let mut v = [0.0; 12];
    for (k, c) in state.chunks_exact(8).enumerate() {
        v[k] = f64::from_le_bytes(c.try_into().expect("8-byte chunk"));
    }
    Ok(slopedem_solver::result::HistoryRecord::from_values(
        to_u64(step, "history.step")?,
        time,
        v,
    ))
}

/// The rows (block_index, block_id, fixed) of a job's `history_blocks`, in block order.
pub(super) fn covered_blocks(
    rows: Vec<(i64, String, bool)>,
) -> Result<Vec<super::CoveredBlock>, StoreError> {
    rows.into_iter()
        .map(|(i, id, fixed)| {
            Ok(super::CoveredBlock {
                index: to_u32(i, "block_index")?,
                id,
                fixed,
            })
        })
        .collect()
}

/// The frame at history step `at` from its rows (block_index, time, state), in block order.
pub(super) fn frame(at: i64, rows: &[(i64, f64, Vec<u8>)]) -> Result<super::Frame, StoreError> {
    let mut time = 0.0;
    let mut blocks = Vec::with_capacity(rows.len());
    for (index, t, state) in rows {
        time = *t;
        blocks.push((
            to_u32(*index, "block_index")?,
            history_record(at, *t, state)?,
        ));
    }
    Ok(super::Frame {
        step: to_u64(at, "step")?,
        time,
        blocks,
    })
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
pub(super) fn initial_columns(b: &slopedem_solver::result::BlockResult) -> [Option<f64>; 12] {
    let (d, r) = (b.initial_displacement, b.initial_rotation);
    let e = b.strain;
    [
        d.map(|v| v[0]),
        d.map(|v| v[1]),
        d.map(|v| v[2]),
        r.map(|v| v[0]),
        r.map(|v| v[1]),
        r.map(|v| v[2]),
        e.map(|v| v[0]),
        e.map(|v| v[1]),
        e.map(|v| v[2]),
        e.map(|v| v[3]),
        e.map(|v| v[4]),
        e.map(|v| v[5]),
    ]
}

/// The optional strain columns (exx, eyy, ezz, eyz, exz, exy) read back as one strain.
pub(super) fn optional_strain(c: [Option<f64>; 6]) -> Option<[f64; 6]> {
    Some([c[0]?, c[1]?, c[2]?, c[3]?, c[4]?, c[5]?])
}

/// Three optional columns read back as one optional vector (present only when all are).
pub(super) fn optional_triple(a: Option<f64>, b: Option<f64>, c: Option<f64>) -> Option<[f64; 3]> {
    Some([a?, b?, c?])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lean_summary_is_the_document_without_its_long_arrays() {
        let mut scene =
            slopedem_solver::scene::parse_scene(include_str!("../../examples/sliding-block.json"))
                .expect("example");
        scene.control.max_steps = 200;
        let doc = slopedem_solver::analysis::run(
            scene,
            &slopedem_solver::analysis::RunOptions {
                threads: Some(1),
                max_wall_seconds: None,
                stream_energy: false,
                max_history_records: None,
                interrupt: Default::default(),
            },
            &mut slopedem_solver::analysis::NoObserver,
        )
        .expect("runs");
        assert!(!doc.energy.is_empty() && !doc.blocks.is_empty());
        // The definition: the whole document as a value, less `energy` and `blocks`.
        let mut whole = serde_json::to_value(&doc).unwrap();
        let o = whole.as_object_mut().unwrap();
        o.remove("energy");
        o.remove("blocks");
        assert_eq!(
            summary_json(&doc).unwrap(),
            serde_json::to_string(&whole).unwrap()
        );
    }
}
