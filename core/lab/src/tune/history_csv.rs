//! `history.csv`: one row per candidate — generation, candidate, cumulative evaluations, every
//! parameter, every repeat's fitness, the statistic and the best statistic so far.

use std::io::Write;
use std::path::Path;

use super::config::TuneConfig;
use super::history::History;
use crate::{LabError, atomic};

/// File name inside a tuning directory.
pub const HISTORY_FILE: &str = "history.csv";

/// Writes the whole `history` to `path`, atomically.
pub fn write(path: &Path, config: &TuneConfig, history: &History) -> Result<(), LabError> {
    let io = |e: std::io::Error| LabError::io(path, e);
    atomic::write_atomic(path, |out| {
        let mut header = vec![
            "generation".to_string(),
            "candidate".into(),
            "evaluations".into(),
        ];
        header.extend(config.parameters.iter().map(|p| p.name.clone()));
        header.extend((0..config.repeats).map(|k| format!("fitness_{k}")));
        header.push(config.statistic.name().into());
        header.push("best_so_far".into());
        writeln!(out, "{}", header.join(",")).map_err(io)?;
        let (mut evaluations, mut best) = (0usize, f64::INFINITY);
        for c in history.candidates() {
            evaluations += c.fitness.len();
            if c.statistic < best {
                best = c.statistic;
            }
            let mut row = vec![
                c.generation.to_string(),
                c.index.to_string(),
                evaluations.to_string(),
            ];
            row.extend(c.params.iter().map(f64::to_string));
            row.extend(c.fitness.iter().map(f64::to_string));
            row.push(c.statistic.to_string());
            row.push(best.to_string());
            writeln!(out, "{}", row.join(",")).map_err(io)?;
        }
        Ok(())
    })
}
