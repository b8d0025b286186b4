//! The error type of this crate.

use std::path::PathBuf;

/// Why writing a run output failed.
#[derive(Debug, thiserror::Error)]
pub enum LabError {
    /// A file system operation failed.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Writing a CSV table failed.
    #[error("{}: CSV: {source}", path.display())]
    Csv {
        path: PathBuf,
        #[source]
        source: csv::Error,
    },
    /// Encoding or decoding JSON failed.
    #[error("{}: JSON: {source}", path.display())]
    Json {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    /// Writing the MCAP recording failed.
    #[error("{}: MCAP: {source}", path.display())]
    Mcap {
        path: PathBuf,
        #[source]
        source: mcap::McapError,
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
            source,
        }
    }
}
