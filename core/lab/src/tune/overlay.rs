//! Overlay files: a TOML table of dotted scenario keys → values, e.g. the best parameters of a
//! tuning run, applied by `coflyers sim SCENARIO --overlay overlay.toml` before any `--set`.
//!
//! ```toml
//! "swarm.vasarhelyi.r_rep_0" = 1.68958
//! "swarm.vasarhelyi.p_rep" = 0.95398
//! ```
//!
//! Nested tables are accepted too (`[swarm.vasarhelyi]` then `r_rep_0 = 1.7`): every leaf that
//! is not a table becomes one override.

use std::io::Write;
use std::path::Path;

use coflyers_sim::scenario::Override;

use super::config::schema_error;
use super::error::TuneError;
use super::place::flatten;
use crate::{LabError, atomic};

/// File name inside a tuning directory.
pub const OVERLAY_FILE: &str = "overlay.toml";

/// Writes `values` (dotted key, value) to `path` under the comment lines `header`, atomically.
pub fn write(path: &Path, header: &[String], values: &[(String, f64)]) -> Result<(), LabError> {
    let io = |e: std::io::Error| LabError::io(path, e);
    atomic::write_atomic(path, |out| {
        for line in header {
            writeln!(out, "# {line}").map_err(io)?;
        }
        for (key, v) in values {
            let value = toml::Value::Float(*v);
            writeln!(out, "{} = {value}", toml::Value::String(key.clone())).map_err(io)?;
        }
        Ok(())
    })
}

/// Reads an overlay file as overrides, in key order.
pub fn read(path: &Path) -> Result<Vec<Override>, TuneError> {
    let text = std::fs::read_to_string(path).map_err(|source| TuneError::Io {
        file: path.to_path_buf(),
        error: source,
    })?;
    let table: toml::Table = toml::from_str(&text).map_err(|e| TuneError::Schema {
        place: schema_error(path, &text, &e),
        message: e.message().to_string(),
    })?;
    Ok(flatten(&table)
        .into_iter()
        .map(|(k, v)| Override::new(k, v))
        .collect())
}
