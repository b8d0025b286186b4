//! `results.csv` (one row per simulation: run, point, repeat, seed, every parameter, fitness,
//! every averaged metric) and `timings.csv` (run, wall_s).
//!
//! Wall times live in their own file so that `results.csv` is the same bytes whatever the
//! thread count or sharding: a sharded batch merges into exactly the unsharded table.

use std::path::Path;

use super::config::BatchConfig;
use super::run::BatchResult;
use crate::{LabError, atomic};

/// File names inside a batch directory.
pub const RESULTS_FILE: &str = "results.csv";
pub const TIMINGS_FILE: &str = "timings.csv";

/// The header of `results.csv`.
pub fn header(config: &BatchConfig, metric_names: &[String]) -> Vec<String> {
    let mut h: Vec<String> = ["run", "point", "repeat", "seed"]
        .map(String::from)
        .to_vec();
    h.extend(config.names.iter().cloned());
    h.push("fitness".into());
    h.extend(metric_names.iter().cloned());
    h
}

/// Writes `records` (header first) to `path` as CSV, atomically.
pub(crate) fn write_records(path: &Path, records: &[Vec<String>]) -> Result<(), LabError> {
    atomic::write_atomic(path, |out| {
        let mut w = csv::Writer::from_writer(out);
        for r in records {
            w.write_record(r).map_err(|source| LabError::Csv {
                path: path.to_path_buf(),
                error: source,
            })?;
        }
        w.flush().map_err(|e| LabError::io(path, e))
    })
}

/// Writes `results.csv` of `result` to `path`.
pub fn write_results(
    path: &Path,
    config: &BatchConfig,
    result: &BatchResult,
) -> Result<(), LabError> {
    let mut records = vec![header(config, &result.metric_names)];
    for row in &result.rows {
        let mut r = vec![
            row.run.to_string(),
            row.point.to_string(),
            row.repeat.to_string(),
            row.seed.to_string(),
        ];
        r.extend(row.params.iter().map(f64::to_string));
        r.push(row.fitness.to_string());
        r.extend(row.metrics.iter().map(f64::to_string));
        records.push(r);
    }
    write_records(path, &records)
}

/// Writes `timings.csv` (run, wall_s) of `result` to `path`.
pub fn write_timings(path: &Path, result: &BatchResult) -> Result<(), LabError> {
    let mut records = vec![vec!["run".to_string(), "wall_s".into()]];
    records.extend(
        result
            .rows
            .iter()
            .map(|r| vec![r.run.to_string(), r.wall_s.to_string()]),
    );
    write_records(path, &records)
}

/// `(point, fitness)` of every row of a `results.csv` (for the heat map of a merged table).
pub fn read_point_fitness(path: &Path) -> Result<Vec<(usize, f64)>, LabError> {
    let bad = |m: String| LabError::InvalidInput(format!("{}: {m}", path.display()));
    let csv_err = |source| LabError::Csv {
        path: path.to_path_buf(),
        error: source,
    };
    let mut reader = csv::Reader::from_path(path).map_err(csv_err)?;
    let headers = reader.headers().map_err(csv_err)?.clone();
    let col = |name: &str| {
        headers
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| bad(format!("no `{name}` column")))
    };
    let (pc, fc) = (col("point")?, col("fitness")?);
    let mut out = Vec::new();
    for rec in reader.records() {
        let rec = rec.map_err(csv_err)?;
        let p = rec[pc]
            .parse()
            .map_err(|_| bad(format!("bad point `{}`", &rec[pc])))?;
        let f = rec[fc]
            .parse()
            .map_err(|_| bad(format!("bad fitness `{}`", &rec[fc])))?;
        out.push((p, f));
    }
    Ok(out)
}
