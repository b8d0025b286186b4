//! The studio's errors.

use std::path::PathBuf;

/// Why the studio could not start or a request failed.
#[derive(Debug, thiserror::Error)]
pub enum StudioError {
    /// A non-loopback bind without a token, or a malformed option.
    #[error("{0}")]
    Config(String),
    /// The listening socket could not be opened.
    #[error("cannot listen on {addr}")]
    Bind {
        addr: String,
        #[source]
        source: std::io::Error,
    },
    /// A file of a run directory or a scenario could not be read or written.
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
    /// The async runtime could not be created.
    #[error("cannot start the async runtime")]
    Runtime(#[source] std::io::Error),
}
