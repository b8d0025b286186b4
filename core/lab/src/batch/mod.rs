//! Batch sweeps (the original's `main_batch_processing`, spec §7.3): a grid or a list of
//! points over dotted scenario parameters, K repeats each, run in parallel with rayon, rows in
//! a fixed order (first axis fastest), sliceable into shards that merge back into exactly the
//! unsharded table.

pub mod config;
pub mod error;
pub mod heatmap;
pub mod merge;
pub mod results_csv;
pub mod run;
pub mod shard;

pub use config::{BatchConfig, Layout, linspace};
pub use error::BatchError;
pub use merge::merge;
pub use run::{BatchObserver, BatchResult, BatchRow, run_batch, shard_runs};
pub use shard::Shard;
