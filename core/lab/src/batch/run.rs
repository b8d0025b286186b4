//! Running a batch: every (point, repeat) of the shard in parallel, rows in run order.

use std::time::Instant;

use coflyers_sim::scenario::Override;
use rayon::prelude::*;

use super::config::BatchConfig;
use super::error::BatchError;
use super::shard::Shard;
use crate::tune::Evaluate;
use crate::tune::place;

/// One simulation of a batch.
#[derive(Clone, Debug, PartialEq)]
pub struct BatchRow {
    /// Run index `point · K + repeat`, 0-based.
    pub run: usize,
    pub point: usize,
    pub repeat: usize,
    /// The scenario seed of this run.
    pub seed: u64,
    /// The point's parameter values.
    pub params: Vec<f64>,
    pub fitness: f64,
    /// Every averaged metric, named in [`BatchResult::metric_names`].
    pub metrics: Vec<f64>,
    /// Wall time of the simulation, s (kept out of the results CSV).
    pub wall_s: f64,
}

/// The rows of one batch run (or shard), in run order.
#[derive(Clone, Debug, PartialEq)]
pub struct BatchResult {
    pub metric_names: Vec<String>,
    pub rows: Vec<BatchRow>,
}

/// Told about progress from worker threads.
pub trait BatchObserver: Sync {
    /// One simulation finished.
    fn evaluated(&self, _row: &BatchRow) {}
}

impl BatchObserver for crate::tune::Quiet {}

/// The runs of `shard`: (run, point, repeat).
pub fn shard_runs(config: &BatchConfig, shard: Shard) -> Vec<(usize, usize, usize)> {
    (0..config.total_runs())
        .filter(|&r| shard.contains(r))
        .map(|r| (r, r / config.repeats, r % config.repeats))
        .collect()
}

/// Runs the `shard` of `config` with `evaluate`, in parallel on the current rayon pool.
pub fn run_batch(
    config: &BatchConfig,
    evaluate: &Evaluate<'_>,
    shard: Shard,
    observer: &dyn BatchObserver,
) -> Result<BatchResult, BatchError> {
    let jobs = shard_runs(config, shard);
    let results: Vec<Result<(BatchRow, Vec<String>), BatchError>> = jobs
        .par_iter()
        .map(|&(run, point, repeat)| {
            let overrides: Vec<Override> = config
                .set
                .iter()
                .cloned()
                .chain(
                    config
                        .names
                        .iter()
                        .zip(&config.points[point])
                        .map(|(n, &v)| Override::new(n.clone(), place::number(v))),
                )
                .collect();
            let seed = config.seed + repeat as u64;
            let t0 = Instant::now();
            let averages =
                evaluate(&overrides, seed).map_err(|message| BatchError::Evaluation {
                    run,
                    point,
                    repeat,
                    message,
                })?;
            let (names, metrics) = averages.means.into_iter().unzip();
            let row = BatchRow {
                run,
                point,
                repeat,
                seed,
                params: config.points[point].clone(),
                fitness: averages.fitness,
                metrics,
                wall_s: t0.elapsed().as_secs_f64(),
            };
            observer.evaluated(&row);
            Ok((row, names))
        })
        .collect();
    let mut metric_names: Option<Vec<String>> = None;
    let mut rows = Vec::with_capacity(results.len());
    for r in results {
        let (row, names) = r?;
        match &metric_names {
            None => metric_names = Some(names),
            Some(m) if *m != names => {
                return Err(BatchError::Evaluation {
                    run: row.run,
                    point: row.point,
                    repeat: row.repeat,
                    message: format!("metrics {names:?} differ from the first run's {m:?}"),
                });
            }
            Some(_) => {}
        }
        rows.push(row);
    }
    Ok(BatchResult {
        metric_names: metric_names.unwrap_or_default(),
        rows,
    })
}
