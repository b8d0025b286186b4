//! `checkpoint.json`: every evaluated generation, written atomically after each one.
//!
//! It holds the fitness values (as exact bit patterns beside the readable numbers) rather than
//! the optimiser's internals: resuming replays them through ask/tell, which rebuilds the state
//! bit for bit, and checks that the replayed candidates are the recorded ones.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::error::TuneError;
use super::history::History;
use crate::{LabError, atomic};

/// File name inside a tuning directory.
pub const CHECKPOINT_FILE: &str = "checkpoint.json";

#[derive(Serialize, Deserialize)]
struct File {
    format: u32,
    fingerprint: String,
    generations: Vec<Vec<Entry>>,
}

#[derive(Serialize, Deserialize)]
struct Entry {
    params: Vec<f64>,
    statistic: f64,
    fitness: Vec<f64>,
    params_bits: Vec<u64>,
    fitness_bits: Vec<u64>,
}

/// Writes `history` with `fingerprint` to `path`, atomically.
pub fn write(path: &Path, fingerprint: &str, history: &History) -> Result<(), LabError> {
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect();
    let file = File {
        format: 1,
        fingerprint: fingerprint.to_string(),
        generations: history
            .generations
            .iter()
            .map(|g| {
                g.iter()
                    .map(|c| Entry {
                        params: c.params.clone(),
                        statistic: c.statistic,
                        fitness: c.fitness.clone(),
                        params_bits: bits(&c.params),
                        fitness_bits: bits(&c.fitness),
                    })
                    .collect()
            })
            .collect(),
    };
    atomic::write_atomic(path, |out| {
        serde_json::to_writer_pretty(&mut *out, &file).map_err(|source| LabError::Json {
            path: path.to_path_buf(),
            error: source,
        })
    })
}

/// One recorded candidate: its parameter values and each repeat's fitness, exactly.
pub type Recorded = (Vec<f64>, Vec<f64>);

/// Reads the checkpoint at `path`; it must have been written for `fingerprint`.
///
/// The statistics are not read back: the caller recomputes them from the exact fitness values.
pub fn read(path: &Path, fingerprint: &str) -> Result<Vec<Vec<Recorded>>, TuneError> {
    let fail = |message: String| TuneError::Resume {
        file: path.to_path_buf(),
        message,
    };
    let text = std::fs::read_to_string(path).map_err(|e| fail(e.to_string()))?;
    let file: File = serde_json::from_str(&text).map_err(|e| fail(e.to_string()))?;
    if file.format != 1 {
        return Err(fail(format!("unknown format {}", file.format)));
    }
    if file.fingerprint != fingerprint {
        return Err(fail(
            "it was written for a different TUNE file (parameters, bounds, seeds, repeats, \
             statistic, population, sigma0, scenario or overrides differ)"
                .into(),
        ));
    }
    let from = |v: &[u64]| v.iter().map(|&b| f64::from_bits(b)).collect();
    Ok(file
        .generations
        .iter()
        .map(|g| {
            g.iter()
                .map(|e| (from(&e.params_bits), from(&e.fitness_bits)))
                .collect()
        })
        .collect())
}
