//! `metrics.csv`: one row per upper-control step, one column per metric.

use std::fmt::Write as _;
use std::io::Write;
use std::path::Path;

use coflyers_sim::record::MetricSeries;

use crate::{LabError, atomic, validate};

/// File name inside a run directory.
pub const FILE_NAME: &str = "metrics.csv";

/// Writes `metrics` to `path` (atomically): columns `step,t_s,<metric names...>`.
pub fn write(path: &Path, metrics: &MetricSeries) -> Result<(), LabError> {
    validate::metrics(metrics)?;
    atomic::write_atomic(path, |out| {
        write_to(out, metrics).map_err(|source| LabError::Csv {
            path: path.to_owned(),
            error: source,
        })
    })
}

/// Streams the table to any writer.
pub fn write_to<W: Write>(out: W, metrics: &MetricSeries) -> Result<(), csv::Error> {
    let mut csv = csv::Writer::from_writer(out);
    let header = ["step", "t_s"]
        .into_iter()
        .chain(metrics.names.iter().map(String::as_str));
    csv.write_record(header)?;
    let mut fields = vec![String::new(); metrics.names.len() + 2];
    for k in 0..metrics.len() {
        fields.iter_mut().for_each(String::clear);
        let _ = write!(fields[0], "{k}");
        let _ = write!(fields[1], "{}", metrics.times_s[k]);
        for (f, v) in fields[2..].iter_mut().zip(metrics.row(k)) {
            let _ = write!(f, "{v}");
        }
        csv.write_record(&fields)?;
    }
    csv.flush()?;
    Ok(())
}
