//! The one error type of the mesh runtime: what was being done, and what went wrong.

use std::fmt;

/// Anything that went wrong talking to the mesh, with what was being done.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshError {
    /// What was being done, e.g. `mesh prefix`.
    pub context: String,
    /// What went wrong, in words.
    pub cause: String,
}

impl MeshError {
    /// An error of `cause` while doing `context`.
    pub fn new(context: impl Into<String>, cause: impl fmt::Display) -> Self {
        MeshError {
            context: context.into(),
            cause: cause.to_string(),
        }
    }
}

impl fmt::Display for MeshError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.context, self.cause)
    }
}

impl std::error::Error for MeshError {}
