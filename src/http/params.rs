//! Request parts every route reads the same way: the job id in the path and the query
//! parameters, each rejection naming the parameter.

use super::error::ApiError;
use axum::extract::{FromRequestParts, Path};
use axum::http::request::Parts;
use uuid::Uuid;

/// The `{id}` path parameter as a job id; anything that is not a UUID is an unknown job (404).
#[derive(Debug, Clone, Copy)]
pub struct JobIdPath(pub Uuid);

impl<S: Send + Sync> FromRequestParts<S> for JobIdPath {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, Self::Rejection> {
        let Path(raw) = Path::<String>::from_request_parts(parts, state).await?;
        Uuid::try_parse(&raw)
            .map(JobIdPath)
            .map_err(|_| ApiError::JobNotFound { id: raw })
    }
}

/// The query string as name/value pairs, with typed getters that name the parameter in
/// every rejection. Unknown parameters are rejected too (a misspelt `from_stpe` would
/// otherwise be silently ignored).
#[derive(Debug, Clone, Default)]
pub struct QueryParams {
    pairs: Vec<(String, String)>,
}

impl<S: Send + Sync> FromRequestParts<S> for QueryParams {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, _state: &S) -> Result<Self, Self::Rejection> {
        let query = parts.uri.query().unwrap_or("");
        let pairs: Vec<(String, String)> = form_urlencoded::parse(query.as_bytes())
            .into_owned()
            .collect();
        Ok(QueryParams { pairs })
    }
}

impl QueryParams {
    /// Rejects any parameter not in `known`, and any given twice.
    pub fn allow_only(&self, known: &[&str]) -> Result<(), ApiError> {
        for (i, (name, _)) in self.pairs.iter().enumerate() {
            if !known.contains(&name.as_str()) {
                return Err(ApiError::param(
                    name.clone(),
                    format!(
                        "unknown query parameter {name:?}; this route takes {}",
                        known.join(", ")
                    ),
                ));
            }
            if self.pairs[..i].iter().any(|(n, _)| n == name) {
                return Err(ApiError::param(
                    name.clone(),
                    format!("query parameter {name:?} is given twice"),
                ));
            }
        }
        Ok(())
    }

    /// The raw value of a parameter.
    pub fn get(&self, name: &str) -> Option<&str> {
        self.pairs
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_str())
    }

    /// An unsigned integer parameter within `min..=max`.
    pub fn u64_in(&self, name: &str, min: u64, max: u64) -> Result<Option<u64>, ApiError> {
        let Some(raw) = self.get(name) else {
            return Ok(None);
        };
        let value: u64 = raw.trim().parse().map_err(|_| {
            ApiError::param(
                name,
                format!("query parameter {name} must be a whole number, got {raw:?}"),
            )
        })?;
        if value < min || value > max {
            return Err(ApiError::param(
                name,
                format!("query parameter {name} must be between {min} and {max}, got {value}"),
            ));
        }
        Ok(Some(value))
    }

    /// A `u32` parameter within `min..=max`.
    pub fn u32_in(&self, name: &str, min: u32, max: u32) -> Result<Option<u32>, ApiError> {
        // The bounds fit in u32, so the value does too.
        Ok(self
            .u64_in(name, u64::from(min), u64::from(max))?
            .map(|v| v as u32))
    }

    /// A parameter that must be one of `choices`.
    pub fn choice(
        &self,
        name: &str,
        choices: &[&'static str],
    ) -> Result<Option<&'static str>, ApiError> {
        let Some(raw) = self.get(name) else {
            return Ok(None);
        };
        choices
            .iter()
            .copied()
            .find(|c| *c == raw)
            .map(Some)
            .ok_or_else(|| {
                ApiError::param(
                    name,
                    format!(
                        "query parameter {name} must be one of {}, got {raw:?}",
                        choices.join(", ")
                    ),
                )
            })
    }
}
