//! The error type of this crate.

use std::path::PathBuf;

/// Why writing a run output failed.
#[derive(Debug, thiserror::Error)]
pub enum LabError {
    /// A file system operation failed.
    #[error("{}: {error}", path.display())]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    /// Writing a CSV table failed.
    #[error("{}: CSV: {error}", path.display())]
    Csv { path: PathBuf, error: csv::Error },
    /// Encoding or decoding JSON failed.
    #[error("{}: JSON: {error}", path.display())]
    Json {
        path: PathBuf,
        error: serde_json::Error,
    },
    /// Writing the MCAP recording failed.
    #[error("{}: MCAP: {error}", path.display())]
    Mcap {
        path: PathBuf,
        error: mcap::McapError,
    },
    /// The embedded plot font could not be loaded or renders nothing.
    #[error("the embedded plot font is unusable: {0}")]
    Font(String),
    /// Drawing or encoding a plot failed.
    #[error("{}: plot: {message}", path.display())]
    Plot { path: PathBuf, message: String },
    /// The input data is inconsistent (e.g. a trajectory whose state count is not agents × frames).
    #[error("invalid input: {0}")]
    InvalidInput(String),
}

impl LabError {
    /// Wraps an I/O error with the path it concerns.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            error: source,
        }
    }
}
