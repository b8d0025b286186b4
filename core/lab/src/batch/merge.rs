//! `coflyers batch merge OUT.csv SHARD.csv...`: shards back into the unsharded table.
//!
//! Rows are keyed by their `run` column and written in run order. Every header must be the
//! same (a shard without rows is skipped), no run may appear twice, and the runs must be
//! `0..total` without a gap, where `total` is given or else the largest run + 1.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::error::BatchError;
use super::results_csv::write_records;

/// Merges the CSV `shards` into `out`; returns the number of rows written.
pub fn merge(out: &Path, shards: &[PathBuf], total: Option<usize>) -> Result<usize, BatchError> {
    let mut header: Option<(Vec<String>, &Path)> = None;
    let mut rows: BTreeMap<usize, (Vec<String>, &Path)> = BTreeMap::new();
    let mut duplicates = Vec::new();
    for path in shards {
        let csv_err = |e: csv::Error| BatchError::Merge(format!("{}: {e}", path.display()));
        let mut reader = csv::Reader::from_path(path).map_err(csv_err)?;
        let h: Vec<String> = reader
            .headers()
            .map_err(csv_err)?
            .iter()
            .map(String::from)
            .collect();
        if h.first().map(String::as_str) != Some("run") {
            return Err(BatchError::Merge(format!(
                "{}: the first column must be `run`",
                path.display()
            )));
        }
        let mut any = false;
        for (line, rec) in reader.records().enumerate() {
            let rec: Vec<String> = rec.map_err(csv_err)?.iter().map(String::from).collect();
            any = true;
            let run: usize = rec[0].parse().map_err(|_| {
                BatchError::Merge(format!(
                    "{}:{}: `run` is not an index: {}",
                    path.display(),
                    line + 2,
                    rec[0]
                ))
            })?;
            if let Some((_, first)) = rows.get(&run) {
                duplicates.push(format!(
                    "{run} ({} and {})",
                    first.display(),
                    path.display()
                ));
            } else {
                rows.insert(run, (rec, path.as_path()));
            }
        }
        if !any {
            continue;
        }
        match &header {
            None => header = Some((h, path.as_path())),
            Some((first, at)) if *first != h => {
                return Err(BatchError::Merge(format!(
                    "{}: the header differs from {}'s",
                    path.display(),
                    at.display()
                )));
            }
            Some(_) => {}
        }
    }
    if !duplicates.is_empty() {
        return Err(BatchError::Merge(format!(
            "runs present more than once: {}",
            duplicates.join(", ")
        )));
    }
    let expected = total.unwrap_or_else(|| rows.keys().next_back().map_or(0, |r| r + 1));
    let missing: Vec<usize> = (0..expected).filter(|r| !rows.contains_key(r)).collect();
    if !missing.is_empty() {
        return Err(BatchError::Merge(format!(
            "{} of {expected} runs missing: {}",
            missing.len(),
            ranges(&missing)
        )));
    }
    if let Some((&r, (_, path))) = rows.range(expected..).next() {
        return Err(BatchError::Merge(format!(
            "run {r} in {} is beyond the expected {expected} runs",
            path.display()
        )));
    }
    let Some((header, _)) = header else {
        return Err(BatchError::Merge("no rows in any shard".into()));
    };
    let mut records = vec![header];
    let n = rows.len();
    records.extend(rows.into_values().map(|(r, _)| r));
    write_records(out, &records)?;
    Ok(n)
}

/// `1, 3-5, 9`.
fn ranges(runs: &[usize]) -> String {
    let mut parts = Vec::new();
    let mut i = 0;
    while i < runs.len() {
        let mut j = i;
        while j + 1 < runs.len() && runs[j + 1] == runs[j] + 1 {
            j += 1;
        }
        parts.push(if i == j {
            runs[i].to_string()
        } else {
            format!("{}-{}", runs[i], runs[j])
        });
        i = j + 1;
    }
    parts.join(", ")
}
