//! Errors of tuning and of reading TUNE files.

use std::path::PathBuf;

use super::place::FilePlace;
use crate::LabError;

/// Why a tuning run could not be set up, run or resumed.
#[derive(Debug, thiserror::Error)]
pub enum TuneError {
    /// The TUNE file cannot be read.
    #[error("{}: cannot read: {error}", file.display())]
    Io {
        file: PathBuf,
        error: std::io::Error,
    },
    /// The TUNE file is not valid TOML or does not fit the schema.
    #[error("{place}: {message}")]
    Schema { place: FilePlace, message: String },
    /// A value of the TUNE file is not allowed (bounds, unknown parameter, ...).
    #[error("{place}: {message}")]
    Invalid { place: FilePlace, message: String },
    /// An evaluation failed.
    #[error("generation {generation}, candidate {candidate}, repeat {repeat}: {message}")]
    Evaluation {
        generation: usize,
        candidate: usize,
        repeat: usize,
        message: String,
    },
    /// The checkpoint cannot be used to resume this TUNE file.
    #[error("{}: cannot resume: {message}", file.display())]
    Resume { file: PathBuf, message: String },
    /// Writing an output failed.
    #[error(transparent)]
    Output(#[from] LabError),
}
