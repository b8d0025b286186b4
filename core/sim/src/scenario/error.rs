//! Errors of loading a scenario: every one names the file, line and dotted key it is about.

use std::fmt;
use std::path::PathBuf;

use super::SourceMap;

/// Where a value came from: `file:line: dotted.key`, `file: dotted.key` when the line is
/// unknown (a default), or `--set: dotted.key` for a command-line override.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Place {
    /// File label (`<scenario>` for text without a file, `--set` for overrides).
    pub source: String,
    /// 1-based line, where known.
    pub line: Option<usize>,
    /// Dotted key, e.g. `swarm.vasarhelyi.v_flock` or `map.x_range[0]`.
    pub key: String,
}

impl fmt::Display for Place {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(line) => write!(f, "{}:{line}: {}", self.source, self.key),
            None => write!(f, "{}: {}", self.source, self.key),
        }
    }
}

impl SourceMap {
    /// The place of `key`: its own line, else the line of its nearest enclosing key.
    pub fn place(&self, key: &str) -> Place {
        let source = self
            .file
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_else(|| "<scenario>".into());
        Place {
            source,
            line: nearest_line(&self.lines, key),
            key: key.to_string(),
        }
    }
}

pub(crate) use coflyers_tomlspans::nearest_line;

/// A scenario that cannot be loaded, with the place it went wrong.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file cannot be read (the message holds the I/O error, so it is not a `source`).
    #[error("{}: cannot read the scenario: {error}", file.display())]
    Io {
        file: PathBuf,
        error: std::io::Error,
    },
    /// The text is not valid TOML.
    #[error("{file}:{line}:{column}: TOML syntax error: {message}")]
    Syntax {
        file: String,
        line: usize,
        column: usize,
        message: String,
    },
    /// A key that the schema does not have.
    #[error("{place}: unknown key{}", hint(expected))]
    UnknownKey { place: Place, expected: String },
    /// A value of the wrong type.
    #[error("{place}: expected {expected}, found {found}")]
    Type {
        place: Place,
        expected: String,
        found: String,
    },
    /// A required key is absent.
    #[error("{place}: missing required key")]
    Missing { place: Place },
    /// A value of the right type that is not allowed (e.g. a negative time step).
    #[error("{place}: {message}")]
    Invalid { place: Place, message: String },
    /// An expression that does not parse or evaluate (unknown reference, bad index, ...).
    #[error("{place}: bad expression `{expr}`: {message}")]
    Expression {
        place: Place,
        expr: String,
        message: String,
    },
    /// Expressions that refer to each other in a circle; `cycle` starts and ends with the same key.
    #[error("{place}: expressions form a cycle: {}", cycle.join(" -> "))]
    Cycle { place: Place, cycle: Vec<String> },
    /// A `--set key=value` override that cannot be applied.
    #[error("--set {spec}: {message}")]
    Override { spec: String, message: String },
}

fn hint(expected: &str) -> String {
    if expected.is_empty() {
        String::new()
    } else {
        format!(" ({expected})")
    }
}

impl ConfigError {
    /// The place the error is about, if it is about one key.
    pub fn place(&self) -> Option<&Place> {
        match self {
            Self::UnknownKey { place, .. }
            | Self::Type { place, .. }
            | Self::Missing { place }
            | Self::Invalid { place, .. }
            | Self::Expression { place, .. }
            | Self::Cycle { place, .. } => Some(place),
            Self::Io { .. } | Self::Syntax { .. } | Self::Override { .. } => None,
        }
    }

    /// A semantic error at `place`.
    pub fn invalid(place: Place, message: impl Into<String>) -> Self {
        Self::Invalid {
            place,
            message: message.into(),
        }
    }
}
