//! The one error type of scene input: what is wrong, and where (a JSON path).

use serde::Serialize;

/// Whether the document could not be read as JSON at all, or was JSON but not a valid scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SceneErrorKind {
    /// Not well-formed JSON (HTTP 400).
    MalformedJson,
    /// Well-formed JSON that is not an acceptable scene (HTTP 422).
    InvalidScene,
}

/// A rejected scene: `path` is the JSON path of the offending value, e.g.
/// `blocks[3].polyhedron.faces[2]` or `joints.default.friction_deg` (empty for the root).
#[derive(Debug, Clone, PartialEq, thiserror::Error, Serialize)]
#[error("{}{message}", if path.is_empty() { String::new() } else { format!("{path}: ") })]
pub struct SceneError {
    /// Malformed JSON or invalid scene.
    pub kind: SceneErrorKind,
    /// JSON path of the offending value.
    pub path: String,
    /// What is wrong, in words an engineer can act on.
    pub message: String,
}

impl SceneError {
    /// An invalid-scene error at `path`.
    pub fn invalid(path: impl Into<String>, message: impl Into<String>) -> Self {
        SceneError {
            kind: SceneErrorKind::InvalidScene,
            path: path.into(),
            message: message.into(),
        }
    }

    /// Maps a serde error (with its path) to a scene error.
    pub(crate) fn from_serde(e: serde_path_to_error::Error<serde_json::Error>) -> Self {
        let path = e.path().to_string();
        let path = if path == "." { String::new() } else { path };
        let inner = e.into_inner();
        let kind = match inner.classify() {
            serde_json::error::Category::Data => SceneErrorKind::InvalidScene,
            _ => SceneErrorKind::MalformedJson,
        };
        // serde's message ends with " at line L column C"; keep it, it helps find the spot.
        SceneError {
            kind,
            path,
            message: inner.to_string(),
        }
    }
}
