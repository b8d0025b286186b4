//! Errors of batch sweeps and of reading BATCH files.

use std::path::PathBuf;

use crate::LabError;
use crate::tune::FilePlace;

/// Why a batch could not be set up, run or merged.
#[derive(Debug, thiserror::Error)]
pub enum BatchError {
    /// A file cannot be read.
    #[error("{}: cannot read: {error}", file.display())]
    Io {
        file: PathBuf,
        error: std::io::Error,
    },
    /// The BATCH file is not valid TOML or does not fit the schema.
    #[error("{place}: {message}")]
    Schema { place: FilePlace, message: String },
    /// A value of the BATCH file is not allowed.
    #[error("{place}: {message}")]
    Invalid { place: FilePlace, message: String },
    /// `--shard K/N` is malformed.
    #[error("--shard {spec}: {message}")]
    Shard { spec: String, message: String },
    /// A simulation failed.
    #[error("run {run} (point {point}, repeat {repeat}): {message}")]
    Evaluation {
        run: usize,
        point: usize,
        repeat: usize,
        message: String,
    },
    /// Shards that do not merge into one complete table.
    #[error("merge: {0}")]
    Merge(String),
    /// Writing an output failed.
    #[error(transparent)]
    Output(#[from] LabError),
}
