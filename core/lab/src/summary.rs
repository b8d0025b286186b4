//! `summary.json`: what was run, its averaged results and how fast it ran.

use std::collections::BTreeMap;
use std::path::Path;

use coflyers_sim::record::Averages;
use serde::{Deserialize, Serialize};

use crate::{LabError, atomic};

/// File name inside a run directory.
pub const FILE_NAME: &str = "summary.json";

/// Counts and wall-clock time of a finished run, the inputs of [`RunSummary::new`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RunTiming {
    /// Simulated time, s.
    pub simulated_time_s: f64,
    /// Motion-model (inner) steps taken.
    pub motion_steps: u64,
    /// Upper-control (algorithm) steps taken.
    pub upper_steps: u64,
    /// Wall-clock time of the simulation loop, s.
    pub wall_time_s: f64,
}

/// The content of `summary.json`. Non-finite numbers are written as `null` and read back as NaN.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    pub scenario: String,
    pub seed: u64,
    pub n_agents: usize,
    #[serde(with = "crate::nan_null")]
    pub simulated_time_s: f64,
    pub motion_steps: u64,
    pub upper_steps: u64,
    #[serde(with = "crate::nan_null")]
    pub fitness: f64,
    /// Every averaged metric by name.
    #[serde(with = "crate::nan_null::map")]
    pub metrics: BTreeMap<String, f64>,
    #[serde(with = "crate::nan_null")]
    pub wall_time_s: f64,
    /// Motion steps per wall-clock second (NaN if the wall time is not positive).
    #[serde(with = "crate::nan_null")]
    pub motion_steps_per_s: f64,
    /// Agent motion steps (motion steps × agents) per wall-clock second.
    #[serde(with = "crate::nan_null")]
    pub drone_steps_per_s: f64,
    /// Free-form extra fields (parameters, host, version…).
    #[serde(default)]
    pub extra: BTreeMap<String, serde_json::Value>,
}

impl RunSummary {
    /// Builds a summary, deriving the throughput fields from `timing`.
    pub fn new(
        scenario: &str,
        seed: u64,
        n_agents: usize,
        averages: &Averages,
        timing: RunTiming,
    ) -> Self {
        let per_s = |count: f64| {
            if timing.wall_time_s > 0.0 {
                count / timing.wall_time_s
            } else {
                f64::NAN
            }
        };
        Self {
            scenario: scenario.to_owned(),
            seed,
            n_agents,
            simulated_time_s: timing.simulated_time_s,
            motion_steps: timing.motion_steps,
            upper_steps: timing.upper_steps,
            fitness: averages.fitness,
            metrics: averages.means.iter().cloned().collect(),
            wall_time_s: timing.wall_time_s,
            motion_steps_per_s: per_s(timing.motion_steps as f64),
            drone_steps_per_s: per_s(timing.motion_steps as f64 * n_agents as f64),
            extra: BTreeMap::new(),
        }
    }

    /// Writes the summary as pretty JSON to `path` (atomically).
    pub fn write(&self, path: &Path) -> Result<(), LabError> {
        let json_err = |source| LabError::Json {
            path: path.to_owned(),
            error: source,
        };
        atomic::write_atomic(path, |out| {
            serde_json::to_writer_pretty(&mut *out, self).map_err(json_err)?;
            std::io::Write::write_all(out, b"\n").map_err(|e| LabError::io(path, e))
        })
    }

    /// Reads a summary written by [`RunSummary::write`].
    pub fn read(path: &Path) -> Result<Self, LabError> {
        let text = std::fs::read(path).map_err(|e| LabError::io(path, e))?;
        serde_json::from_slice(&text).map_err(|source| LabError::Json {
            path: path.to_owned(),
            error: source,
        })
    }
}
