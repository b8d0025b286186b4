//! Run outputs of coflyers-rs: CSV tables, a JSON summary, an MCAP recording for Foxglove
//! Studio and PNG plots, written into one directory per run; parameter tuning ([`tune`]) and
//! batch sweeps ([`batch`]).
//!
//! Every file is written to a temporary name in its directory and renamed when complete, so a
//! crash never leaves a half-written output. [`write_run`] writes them all, each independently.

pub mod atomic;
pub mod batch;
pub mod bounds;
pub mod error;
pub mod foxglove;
pub mod limits;
pub mod mcap_writer;
pub mod metrics_csv;
pub mod orientation;
pub mod plot;
pub mod run;
pub mod run_dir;
pub mod summary;
pub mod trajectory_csv;
pub mod tune;
pub mod utc;

mod nan_null;
mod validate;

pub use error::LabError;
pub use run::{FileError, RunRecord, Written, write_run};
pub use summary::{RunSummary, RunTiming};
