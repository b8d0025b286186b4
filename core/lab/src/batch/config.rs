//! BATCH files: a grid or a list of points over dotted scenario parameters.
//!
//! ```toml
//! name = "noise_upper"            # names the output directory (default: the file stem)
//! scenario = "vasarhelyi.toml"    # relative to this file
//! repeats = 1                     # K runs per point, seeds seed + 0..K
//! seed = 0                        # seed of repeat 0 (the scenario's `seed` is replaced)
//! set = { time_max = 100 }        # overrides applied before each point's values
//!
//! [[axes]]                        # a grid; the first axis varies fastest
//! name = "noise.velocity_noise"
//! linspace = [0, 0.5, 26]         # MATLAB's linspace(a, b, n)
//! [[axes]]
//! name = "sample_time_control_upper"
//! values = [0.01, 0.05, 0.1]
//!
//! # or, instead of axes, an explicit list:
//! # [points]
//! # names = ["swarm.vasarhelyi.v_flock", "number"]
//! # values = [[0.2, 16], [0.3, 32]]
//! ```

use std::path::{Path, PathBuf};

use coflyers_sim::scenario::Override;
use serde::Deserialize;
use toml::Spanned;

use super::error::BatchError;
use crate::limits::{MAX_BATCH_POINTS, MAX_BATCH_RUNS, MAX_REPEATS};
use crate::tune::FilePlace;
use crate::tune::place::{self, flatten};

/// How the points are given.
#[derive(Clone, Debug, PartialEq)]
pub enum Layout {
    /// A full grid over `axes` (first axis fastest), with the number of values per axis.
    Grid(Vec<usize>),
    /// An explicit list.
    List,
}

/// A validated BATCH file.
#[derive(Clone, Debug, PartialEq)]
pub struct BatchConfig {
    /// The BATCH file.
    pub file: PathBuf,
    /// Names the output directory `batch-<name>-<time>`.
    pub name: String,
    /// The scenario, resolved against the BATCH file's directory.
    pub scenario: PathBuf,
    /// Dotted parameter names, one per column of `points`.
    pub names: Vec<String>,
    /// Where each name is written.
    pub places: Vec<FilePlace>,
    /// Every point, in run order.
    pub points: Vec<Vec<f64>>,
    pub layout: Layout,
    /// K ≥ 1 runs per point.
    pub repeats: usize,
    /// Repeat k runs with scenario seed `seed + k`.
    pub seed: u64,
    /// Overrides applied before each point's values.
    pub set: Vec<Override>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    name: Option<String>,
    scenario: Spanned<String>,
    axes: Option<Spanned<Vec<RawAxis>>>,
    points: Option<Spanned<RawPoints>>,
    repeats: Option<Spanned<i64>>,
    seed: Option<u64>,
    set: Option<toml::Table>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAxis {
    name: Spanned<String>,
    linspace: Option<Spanned<(f64, f64, i64)>>,
    values: Option<Spanned<Vec<f64>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPoints {
    names: Spanned<Vec<Spanned<String>>>,
    values: Spanned<Vec<Spanned<Vec<f64>>>>,
}

/// MATLAB's `linspace(a, b, n)`: `a + (0:n-2)·(b−a)/(n−1)`, then exactly `b`.
pub fn linspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    match n {
        0 => vec![],
        1 => vec![b],
        _ => {
            let step = (b - a) / (n - 1) as f64;
            (0..n - 1).map(|i| a + i as f64 * step).chain([b]).collect()
        }
    }
}

impl BatchConfig {
    /// Reads and validates the BATCH file at `path`.
    pub fn from_file(path: &Path) -> Result<Self, BatchError> {
        let text = std::fs::read_to_string(path).map_err(|source| BatchError::Io {
            file: path.to_path_buf(),
            error: source,
        })?;
        Self::from_str(&text, path)
    }

    /// Parses and validates BATCH `text`; `path` names it and anchors the scenario path.
    pub fn from_str(text: &str, path: &Path) -> Result<Self, BatchError> {
        let raw: Raw = toml::from_str(text).map_err(|e| BatchError::Schema {
            place: crate::tune::config::schema_error(path, text, &e),
            message: e.message().to_string(),
        })?;
        let invalid = |offset: usize, key: &str, message: String| BatchError::Invalid {
            place: place::at(path, text, offset, key),
            message,
        };
        let (names, places, points, layout) = match (raw.axes, raw.points) {
            (Some(_), Some(p)) => {
                return Err(invalid(
                    p.span().start,
                    "points",
                    "give either [[axes]] or [points], not both".into(),
                ));
            }
            (None, None) => {
                return Err(invalid(
                    0,
                    "axes",
                    "no points: give [[axes]] (a grid) or [points] (a list)".into(),
                ));
            }
            (Some(axes), None) => grid(axes, &invalid, path, text)?,
            (None, Some(p)) => list(p, &invalid, path, text)?,
        };
        for (i, n) in names.iter().enumerate() {
            if names[..i].contains(n) {
                return Err(BatchError::Invalid {
                    place: places[i].clone(),
                    message: format!("`{n}` is listed twice"),
                });
            }
        }
        let repeats = match &raw.repeats {
            None => 1,
            Some(s) if (1..=MAX_REPEATS as i64).contains(s.get_ref()) => *s.get_ref() as usize,
            Some(s) => {
                return Err(invalid(
                    s.span().start,
                    "repeats",
                    format!("must be in 1..={MAX_REPEATS}, found {}", s.get_ref()),
                ));
            }
        };
        if points.len() * repeats > MAX_BATCH_RUNS {
            return Err(invalid(
                raw.repeats.as_ref().map_or(0, |s| s.span().start),
                "repeats",
                format!(
                    "{} points × {repeats} repeats = {} runs, above the limit of {MAX_BATCH_RUNS}",
                    points.len(),
                    points.len() * repeats
                ),
            ));
        }
        let set = raw
            .set
            .as_ref()
            .map(flatten)
            .unwrap_or_default()
            .into_iter()
            .map(|(k, v)| Override::new(k, v))
            .collect();
        let dir = path.parent().unwrap_or(Path::new(""));
        Ok(Self {
            file: path.to_path_buf(),
            name: raw.name.unwrap_or_else(|| crate::tune::config::stem(path)),
            scenario: dir.join(raw.scenario.get_ref()),
            names,
            places,
            points,
            layout,
            repeats,
            seed: raw.seed.unwrap_or(0),
            set,
        })
    }

    /// Number of runs (points × repeats).
    pub fn total_runs(&self) -> usize {
        self.points.len() * self.repeats
    }

    /// Checks every parameter name with `check(name, values)`; a failure is reported at the
    /// name's place in the file.
    pub fn check_params(
        &self,
        check: impl Fn(&str, &[f64]) -> Result<(), String>,
    ) -> Result<(), BatchError> {
        for (j, name) in self.names.iter().enumerate() {
            let values: Vec<f64> = self.points.iter().map(|p| p[j]).collect();
            check(name, &values).map_err(|message| BatchError::Invalid {
                place: self.places[j].clone(),
                message,
            })?;
        }
        Ok(())
    }
}

type Parsed = (Vec<String>, Vec<FilePlace>, Vec<Vec<f64>>, Layout);
type Invalid<'a> = dyn Fn(usize, &str, String) -> BatchError + 'a;

fn grid(
    axes: Spanned<Vec<RawAxis>>,
    invalid: &Invalid<'_>,
    path: &Path,
    text: &str,
) -> Result<Parsed, BatchError> {
    if axes.get_ref().is_empty() {
        return Err(invalid(
            axes.span().start,
            "axes",
            "the grid has no axes".into(),
        ));
    }
    let axes_at = axes.span().start;
    let (mut names, mut places, mut values) = (Vec::new(), Vec::new(), Vec::new());
    for (i, a) in axes.into_inner().into_iter().enumerate() {
        let key = |k: &str| format!("axes[{i}].{k}");
        let v = match (a.linspace, a.values) {
            (Some(l), None) => {
                let (lo, hi, n) = *l.get_ref();
                if n < 1 {
                    return Err(invalid(
                        l.span().start,
                        &key("linspace"),
                        format!("the number of values must be at least 1, found {n}"),
                    ));
                }
                if n as u64 > MAX_BATCH_POINTS as u64 {
                    return Err(invalid(
                        l.span().start,
                        &key("linspace"),
                        format!("{n} values, above the limit of {MAX_BATCH_POINTS} points"),
                    ));
                }
                linspace(lo, hi, n as usize)
            }
            (None, Some(v)) if v.get_ref().is_empty() => {
                return Err(invalid(v.span().start, &key("values"), "no values".into()));
            }
            (None, Some(v)) => v.into_inner(),
            _ => {
                return Err(invalid(
                    a.name.span().start,
                    &key("name"),
                    "give exactly one of `linspace = [a, b, n]` or `values = [...]`".into(),
                ));
            }
        };
        places.push(place::at(
            path,
            text,
            a.name.span().start,
            format!("{} ({})", key("name"), a.name.get_ref()),
        ));
        names.push(a.name.into_inner());
        values.push(v);
    }
    let dims: Vec<usize> = values.iter().map(Vec::len).collect();
    let total = dims
        .iter()
        .try_fold(1usize, |t, &d| {
            t.checked_mul(d).filter(|&t| t <= MAX_BATCH_POINTS)
        })
        .ok_or_else(|| {
            let sizes: Vec<String> = dims.iter().map(usize::to_string).collect();
            invalid(
                axes_at,
                "axes",
                format!(
                    "a grid of {} points, above the limit of {MAX_BATCH_POINTS}",
                    sizes.join(" × ")
                ),
            )
        })?;
    let points = (0..total)
        .map(|mut k| {
            values
                .iter()
                .map(|axis| {
                    let v = axis[k % axis.len()];
                    k /= axis.len();
                    v
                })
                .collect()
        })
        .collect();
    Ok((names, places, points, Layout::Grid(dims)))
}

fn list(
    p: Spanned<RawPoints>,
    invalid: &Invalid<'_>,
    path: &Path,
    text: &str,
) -> Result<Parsed, BatchError> {
    let p = p.into_inner();
    if p.names.get_ref().is_empty() {
        return Err(invalid(
            p.names.span().start,
            "points.names",
            "no names".into(),
        ));
    }
    if p.values.get_ref().is_empty() {
        return Err(invalid(
            p.values.span().start,
            "points.values",
            "the list of points is empty".into(),
        ));
    }
    let n = p.names.get_ref().len();
    if p.values.get_ref().len() > MAX_BATCH_POINTS {
        return Err(invalid(
            p.values.span().start,
            "points.values",
            format!(
                "{} points, above the limit of {MAX_BATCH_POINTS}",
                p.values.get_ref().len()
            ),
        ));
    }
    let mut points = Vec::new();
    for (i, v) in p.values.into_inner().into_iter().enumerate() {
        if v.get_ref().len() != n {
            return Err(invalid(
                v.span().start,
                &format!("points.values[{i}]"),
                format!("{} values for {n} names", v.get_ref().len()),
            ));
        }
        points.push(v.into_inner());
    }
    let names: Vec<Spanned<String>> = p.names.into_inner();
    let places = names
        .iter()
        .enumerate()
        .map(|(i, s)| {
            place::at(
                path,
                text,
                s.span().start,
                format!("points.names[{i}] ({})", s.get_ref()),
            )
        })
        .collect();
    let names = names.into_iter().map(Spanned::into_inner).collect();
    Ok((names, places, points, Layout::List))
}
