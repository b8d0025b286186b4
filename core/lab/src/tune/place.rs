//! Places in a TUNE/BATCH file (`file:line: key`) and reading such a file with spans.

use std::fmt;
use std::path::Path;

/// Where a value of a TUNE or BATCH file is: file, 1-based line (where known) and dotted key.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FilePlace {
    /// The file as given.
    pub file: String,
    /// 1-based line, where known.
    pub line: Option<usize>,
    /// Dotted key, e.g. `parameters[2].name`.
    pub key: String,
}

impl fmt::Display for FilePlace {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(line) => write!(f, "{}:{line}: {}", self.file, self.key),
            None => write!(f, "{}: {}", self.file, self.key),
        }
    }
}

/// 1-based line of byte `offset` in `text`.
pub fn line_of(text: &str, offset: usize) -> usize {
    let end = offset.min(text.len());
    text.as_bytes()[..end]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// A place in `file` at the span start `offset` of `text`.
pub(crate) fn at(file: &Path, text: &str, offset: usize, key: impl Into<String>) -> FilePlace {
    FilePlace {
        file: file.display().to_string(),
        line: Some(line_of(text, offset)),
        key: key.into(),
    }
}

/// Flattens a table of dotted keys (quoted `"a.b.c" = 1` or nested `[a.b] c = 1`) into
/// `(dotted key, value)` pairs, in key order.
pub fn flatten(table: &toml::Table) -> Vec<(String, toml::Value)> {
    let mut out = Vec::new();
    flatten_into(table, "", &mut out);
    out
}

fn flatten_into(table: &toml::Table, prefix: &str, out: &mut Vec<(String, toml::Value)>) {
    for (k, v) in table {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(t) => flatten_into(t, &key, out),
            v => out.push((key, v.clone())),
        }
    }
}

/// `v` as a TOML value: an integer when it is integral (so integer settings such as `number`
/// can be swept), else a float. Float settings accept integers, so nothing is lost.
pub fn number(v: f64) -> toml::Value {
    if v.fract() == 0.0 && v.abs() < 9.0e15 {
        toml::Value::Integer(v as i64)
    } else {
        toml::Value::Float(v)
    }
}
