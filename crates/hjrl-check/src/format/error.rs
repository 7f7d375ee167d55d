//! `InputError`: why an input could not be read or checked (exit code 2).
//!
//! Every error names the file and the field (a path such as `grid.axes[0].lo`) it is about.

use super::npy::NpyError;
use std::fmt;
use std::path::{Path, PathBuf};

/// An input that cannot be used: unreadable, malformed, inconsistent or over a limit.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InputError {
    /// The file the error is about, when known.
    pub file: Option<PathBuf>,
    /// The field inside the file (`grid.axes[0].nodes`), empty for the whole file.
    pub field: String,
    pub kind: InputErrorKind,
}

/// What is wrong with an input.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum InputErrorKind {
    #[error("cannot read: {0}")]
    Io(String),
    #[error("malformed JSON: {0}")]
    Json(String),
    #[error("unknown schema `{found}`, expected `{expected}`")]
    Schema {
        found: String,
        expected: &'static str,
    },
    #[error("{0}")]
    Invalid(String),
    #[error("limit exceeded: {0}")]
    Limit(String),
    #[error("{0}")]
    Npy(NpyError),
    #[error("sha256 mismatch: the certificate says {expected}, the file has {found}")]
    Hash { expected: String, found: String },
    #[error("refused path: {0}")]
    Path(String),
}

impl InputError {
    /// An error about `field` with no file attached yet.
    pub fn new(field: impl Into<String>, kind: InputErrorKind) -> Self {
        InputError {
            file: None,
            field: field.into(),
            kind,
        }
    }
    /// An `Invalid` error about `field`.
    pub fn invalid(field: impl Into<String>, msg: impl Into<String>) -> Self {
        Self::new(field, InputErrorKind::Invalid(msg.into()))
    }
    /// Attaches the file (keeps an already attached one).
    pub fn in_file(mut self, file: &Path) -> Self {
        if self.file.is_none() {
            self.file = Some(file.to_path_buf());
        }
        self
    }
    /// Prefixes the field with `prefix` (e.g. `problem` for a problem inside a certificate).
    pub fn under(mut self, prefix: &str) -> Self {
        self.field = if self.field.is_empty() {
            prefix.to_string()
        } else {
            format!("{prefix}.{}", self.field)
        };
        self
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(file) = &self.file {
            write!(f, "{}: ", file.display())?;
        }
        if !self.field.is_empty() {
            write!(f, "{}: ", self.field)?;
        }
        write!(f, "{}", self.kind)
    }
}

impl std::error::Error for InputError {}
