//! TUNE files: what to tune, in which bounds, on which scenario, for how long.
//!
//! ```toml
//! name = "vasarhelyi"              # names the output directory (default: the file stem)
//! scenario = "vasarhelyi.toml"     # relative to this file
//! repeats = 1                      # K runs per candidate, seeds repeat_seed + 0..K
//! statistic = "mean"               # or "median", "max"
//! seed = 1                         # the optimiser's seed
//! repeat_seed = 0                  # seed of repeat 0 (the scenario's `seed` is replaced)
//! population = 11                  # default 4 + floor(3 ln n)
//! max_generations = 50
//! sigma0 = 0.3                     # initial step in the unit box (default 0.3)
//! set = { time_max = 100 }         # overrides applied to the scenario before each candidate
//!
//! [[parameters]]
//! name = "swarm.vasarhelyi.r_rep_0"
//! lower = 0.2
//! upper = 2.0
//! start = 1.0                      # optional; default the middle of the bounds
//! ```

use std::path::{Path, PathBuf};

use coflyers_sim::scenario::Override;
use serde::Deserialize;
use toml::Spanned;

use super::cmaes::default_population;
use super::error::TuneError;
use super::place::{self, FilePlace};
use super::statistic::Statistic;
use crate::limits::{MAX_GENERATIONS, MAX_POPULATION, MAX_REPEATS};

/// One tuned parameter.
#[derive(Clone, Debug, PartialEq)]
pub struct TuneParam {
    /// Dotted scenario key, e.g. `swarm.vasarhelyi.r_rep_0`.
    pub name: String,
    /// Inclusive bounds, `lower < upper`.
    pub lower: f64,
    pub upper: f64,
    /// Starting value of the search mean (default: the middle of the bounds).
    pub start: Option<f64>,
    /// Where `name` is written (for errors found later, e.g. against the plugin).
    pub place: FilePlace,
    /// Where `lower` and `upper` are written.
    pub lower_place: FilePlace,
    pub upper_place: FilePlace,
}

/// What is wrong with a parameter, and which of its keys the error is about.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ParamProblem {
    /// The name (unknown parameter, not a number, ...).
    Name(String),
    /// The lower bound (e.g. below the declared range).
    Lower(String),
    /// The upper bound.
    Upper(String),
}

/// A validated TUNE file.
#[derive(Clone, Debug, PartialEq)]
pub struct TuneConfig {
    /// The TUNE file.
    pub file: PathBuf,
    /// Names the output directory `tune-<name>-<time>`.
    pub name: String,
    /// The scenario, resolved against the TUNE file's directory.
    pub scenario: PathBuf,
    pub parameters: Vec<TuneParam>,
    /// K ≥ 1 evaluations per candidate.
    pub repeats: usize,
    pub statistic: Statistic,
    /// The optimiser's seed.
    pub seed: u64,
    /// Repeat k runs with scenario seed `repeat_seed + k` (the same seeds for every candidate).
    pub repeat_seed: u64,
    /// λ candidates per generation.
    pub population: usize,
    pub max_generations: usize,
    /// Initial step size in the unit box.
    pub sigma0: f64,
    /// Overrides applied before the candidate's parameters.
    pub set: Vec<Override>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    name: Option<String>,
    scenario: Spanned<String>,
    parameters: Spanned<Vec<RawParam>>,
    repeats: Option<Spanned<i64>>,
    statistic: Option<Statistic>,
    seed: Option<u64>,
    repeat_seed: Option<u64>,
    population: Option<Spanned<i64>>,
    max_generations: Spanned<i64>,
    sigma0: Option<Spanned<f64>>,
    set: Option<toml::Table>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawParam {
    name: Spanned<String>,
    lower: Spanned<f64>,
    upper: Spanned<f64>,
    start: Option<Spanned<f64>>,
}

/// A `toml::de::Error` as a schema error at its line.
pub(crate) fn schema_error(file: &Path, text: &str, e: &toml::de::Error) -> FilePlace {
    FilePlace {
        file: file.display().to_string(),
        line: e.span().map(|s| place::line_of(text, s.start)),
        key: "(file)".into(),
    }
}

impl TuneConfig {
    /// Reads and validates the TUNE file at `path`.
    pub fn from_file(path: &Path) -> Result<Self, TuneError> {
        let text = std::fs::read_to_string(path).map_err(|source| TuneError::Io {
            file: path.to_path_buf(),
            error: source,
        })?;
        Self::from_str(&text, path)
    }

    /// Parses and validates TUNE `text`; `path` names it and anchors the scenario path.
    pub fn from_str(text: &str, path: &Path) -> Result<Self, TuneError> {
        let raw: Raw = toml::from_str(text).map_err(|e| TuneError::Schema {
            place: schema_error(path, text, &e),
            message: e.message().to_string(),
        })?;
        let at = |offset: usize, key: &str| place::at(path, text, offset, key);
        let invalid = |offset: usize, key: &str, message: String| TuneError::Invalid {
            place: at(offset, key),
            message,
        };
        let params_span = raw.parameters.span();
        if raw.parameters.get_ref().is_empty() {
            return Err(invalid(
                params_span.start,
                "parameters",
                "the list of parameters is empty".into(),
            ));
        }
        let mut parameters = Vec::new();
        for (i, p) in raw.parameters.into_inner().into_iter().enumerate() {
            let key = |k: &str| format!("parameters[{i}].{k}");
            let (lo, hi) = (*p.lower.get_ref(), *p.upper.get_ref());
            if !(lo.is_finite() && hi.is_finite()) || lo >= hi {
                return Err(invalid(
                    p.lower.span().start,
                    &key("lower"),
                    format!("lower ({lo}) must be below upper ({hi})"),
                ));
            }
            let name = p.name.get_ref().clone();
            if parameters.iter().any(|q: &TuneParam| q.name == name) {
                return Err(invalid(
                    p.name.span().start,
                    &key("name"),
                    format!("`{name}` is listed twice"),
                ));
            }
            if let Some(s) = &p.start
                && !(lo..=hi).contains(s.get_ref())
            {
                return Err(invalid(
                    s.span().start,
                    &key("start"),
                    format!("start {} is outside [{lo}, {hi}]", s.get_ref()),
                ));
            }
            parameters.push(TuneParam {
                place: at(p.name.span().start, &format!("{} ({name})", key("name"))),
                lower_place: at(p.lower.span().start, &key("lower")),
                upper_place: at(p.upper.span().start, &key("upper")),
                name,
                lower: lo,
                upper: hi,
                start: p.start.map(|s| s.into_inner()),
            });
        }
        let positive = |v: &Option<Spanned<i64>>, key: &str, default: usize, max: usize| match v {
            None => Ok(default),
            Some(s) if (1..=max as i64).contains(s.get_ref()) => Ok(*s.get_ref() as usize),
            Some(s) => Err(invalid(
                s.span().start,
                key,
                format!("must be in 1..={max}, found {}", s.get_ref()),
            )),
        };
        let repeats = positive(&raw.repeats, "repeats", 1, MAX_REPEATS)?;
        let population = positive(
            &raw.population,
            "population",
            default_population(parameters.len()),
            MAX_POPULATION,
        )?;
        if population < 2 {
            return Err(invalid(
                raw.population.as_ref().map_or(0, |s| s.span().start),
                "population",
                "must be at least 2".into(),
            ));
        }
        let max_generations = positive(
            &Some(raw.max_generations),
            "max_generations",
            1,
            MAX_GENERATIONS,
        )?;
        let sigma0 = match &raw.sigma0 {
            None => 0.3,
            Some(s) if s.get_ref().is_finite() && *s.get_ref() > 0.0 => *s.get_ref(),
            Some(s) => {
                return Err(invalid(
                    s.span().start,
                    "sigma0",
                    format!("must be greater than 0, found {}", s.get_ref()),
                ));
            }
        };
        let set = raw
            .set
            .as_ref()
            .map(place::flatten)
            .unwrap_or_default()
            .into_iter()
            .map(|(k, v)| Override::new(k, v))
            .collect();
        let dir = path.parent().unwrap_or(Path::new(""));
        Ok(Self {
            file: path.to_path_buf(),
            name: raw.name.unwrap_or_else(|| stem(path)),
            scenario: dir.join(raw.scenario.get_ref()),
            parameters,
            repeats,
            statistic: raw.statistic.unwrap_or_default(),
            seed: raw.seed.unwrap_or(0),
            repeat_seed: raw.repeat_seed.unwrap_or(0),
            population,
            max_generations,
            sigma0,
            set,
        })
    }

    /// Checks every parameter with `check(name, lower, upper)` (e.g. against the plugin's
    /// declared ranges); a failure is reported at the place in the file it is about.
    pub fn check_params(
        &self,
        check: impl Fn(&str, f64, f64) -> Result<(), ParamProblem>,
    ) -> Result<(), TuneError> {
        for p in &self.parameters {
            check(&p.name, p.lower, p.upper).map_err(|problem| {
                let (place, message) = match problem {
                    ParamProblem::Name(m) => (&p.place, m),
                    ParamProblem::Lower(m) => (&p.lower_place, m),
                    ParamProblem::Upper(m) => (&p.upper_place, m),
                };
                TuneError::Invalid {
                    place: place.clone(),
                    message,
                }
            })?;
        }
        Ok(())
    }

    /// What a checkpoint must agree on to be resumed (everything but `max_generations`).
    pub fn fingerprint(&self) -> String {
        let params: Vec<_> = self
            .parameters
            .iter()
            .map(|p| (&p.name, p.lower, p.upper, p.start))
            .collect();
        let set: Vec<String> = self.set.iter().map(|o| o.to_string()).collect();
        format!(
            "{:?}",
            (
                &self.scenario,
                params,
                self.repeats,
                self.statistic,
                self.seed,
                self.repeat_seed,
                self.population,
                self.sigma0,
                set
            )
        )
    }
}

/// The file stem, or `tune`.
pub(crate) fn stem(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "tune".into())
}
