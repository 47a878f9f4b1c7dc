//! `control.history` (contract 1.1 §4): which blocks' states a run stores over time, and how
//! often. The recording itself is [`crate::analysis::history`].

use super::SceneError;
use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::ser::Serializer;
use serde::{Deserialize, Serialize};
use std::collections::HashSet;

/// Most block ids `control.history.blocks` may list (use `"free"` or `"all"` beyond it).
pub const MAX_HISTORY_IDS: usize = 100_000;

/// `control.history`: `{"blocks": ["b1", "b2"] | "free" | "all", "every": N}`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct HistorySpec {
    /// The blocks whose states are stored.
    pub blocks: HistoryBlocks,
    /// One record every that many steps (the first and last step always); default
    /// `control.record_every`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub every: Option<u64>,
}

/// Which blocks a history covers.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum HistoryBlocks {
    /// Every block, fixed ones included (their records are zeros): what `/frames` needs.
    All,
    /// Every free block.
    Free,
    /// The listed block ids, stored in scene order.
    List(Vec<String>),
}

impl Serialize for HistoryBlocks {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            HistoryBlocks::All => s.serialize_str("all"),
            HistoryBlocks::Free => s.serialize_str("free"),
            HistoryBlocks::List(ids) => ids.serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for HistoryBlocks {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = HistoryBlocks;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("\"all\", \"free\" or a list of block ids")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<HistoryBlocks, E> {
                match v {
                    "all" => Ok(HistoryBlocks::All),
                    "free" => Ok(HistoryBlocks::Free),
                    _ => Err(E::invalid_value(de::Unexpected::Str(v), &self)),
                }
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<HistoryBlocks, A::Error> {
                let mut ids = Vec::new();
                while let Some(id) = seq.next_element::<String>()? {
                    if ids.len() == MAX_HISTORY_IDS {
                        return Err(de::Error::custom(format!(
                            "lists more than {MAX_HISTORY_IDS} block ids; use \"free\" or \"all\""
                        )));
                    }
                    ids.push(id);
                }
                Ok(HistoryBlocks::List(ids))
            }
        }
        d.deserialize_any(V)
    }
}

impl HistorySpec {
    /// Steps between records: `every`, else `record_every`.
    pub fn interval(&self, record_every: u64) -> u64 {
        self.every.unwrap_or(record_every)
    }
}

/// Checks what the document alone can: `every` ≥ 1, a non-empty list without repeats, and
/// (for explicit blocks, `known` = their ids) that every listed id is a block. Generated
/// slope blocks are checked once they exist ([`check_ids`]).
pub(super) fn validate(h: &HistorySpec, known: Option<&[String]>) -> Result<(), SceneError> {
    if h.every == Some(0) {
        return Err(SceneError::invalid("control.history.every", "must be >= 1"));
    }
    if let HistoryBlocks::List(ids) = &h.blocks {
        if ids.is_empty() {
            return Err(SceneError::invalid(
                "control.history.blocks",
                "lists no block; give block ids, \"free\" or \"all\"",
            ));
        }
        if let Some(known) = known {
            check_ids(ids, known)?;
        }
    }
    Ok(())
}

/// Every id in `ids` names one of `known`, and none is listed twice.
pub fn check_ids(ids: &[String], known: &[String]) -> Result<(), SceneError> {
    let known: HashSet<&str> = known.iter().map(String::as_str).collect();
    let mut seen = HashSet::with_capacity(ids.len());
    for (i, id) in ids.iter().enumerate() {
        let path = format!("control.history.blocks[{i}]");
        if !known.contains(id.as_str()) {
            return Err(SceneError::invalid(
                path,
                format!("no block has id \"{id}\""),
            ));
        }
        if !seen.insert(id.as_str()) {
            return Err(SceneError::invalid(
                path,
                format!("\"{id}\" is listed twice"),
            ));
        }
    }
    Ok(())
}
