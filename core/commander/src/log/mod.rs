//! The flight log: fixed-size tick records leave the loop through a lock-free ring
//! ([`ring`]) to a writer thread ([`writer`]) that appends CRC-checked frames to a file
//! ([`file`] documents the format); [`reader`] reads it back (stopping cleanly at a torn tail)
//! and [`export`] turns it into CSV or MCAP.

pub mod event;
pub mod export;
pub mod file;
pub mod identity;
pub mod reader;
pub mod record;
pub mod ring;
mod sink;
pub mod writer;

use std::path::PathBuf;

pub use file::LogHeader;
pub use identity::PluginIdentity;
pub use reader::{FlightLogReader, Frame};
pub use ring::{LogConsumer, LogProducer, MAX_RING_SLOTS, log_ring};
pub use writer::{EventLog, FlightLog, LogSummary, WriterHandle};

/// Set in [`record::DroneTick::safety_flags`] by the loop for a row whose drone was **not**
/// given to the plugin this tick (lost, or otherwise left out). Replay passes the other rows'
/// observations, in row order, to the plugin.
pub const DRONE_NOT_IN_PLUGIN: u32 = 1 << 31;

/// The same marker in [`record::DroneTick::observation`]`.flags` (the loop's `OBS_EXCLUDED`);
/// replay honours either.
pub const OBSERVATION_NOT_IN_PLUGIN: u32 = 1 << 31;

/// True if the loop gave this row's observation to the plugin (neither marker set).
pub fn row_in_plugin(row: &record::DroneTick) -> bool {
    row.safety_flags & DRONE_NOT_IN_PLUGIN == 0
        && row.observation.flags & OBSERVATION_NOT_IN_PLUGIN == 0
}

/// A flight-log failure, naming the file.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    #[error("{path}: {op}")]
    Io {
        path: PathBuf,
        op: &'static str,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Format { path: PathBuf, message: String },
    /// A bad frame with more data after it (not a torn tail): nothing after it is trusted.
    #[error("{path}: byte {offset}: {message}")]
    Corrupt {
        path: PathBuf,
        offset: u64,
        message: String,
    },
    #[error("{path}: {what} JSON")]
    Json {
        path: PathBuf,
        what: &'static str,
        source: serde_json::Error,
    },
    #[error("{path}: export: {message}")]
    Export { path: PathBuf, message: String },
    #[error("{path}: the log writer thread panicked")]
    WriterPanicked { path: PathBuf },
}
