//! Where each key of a scenario being loaded came from: a line of the file or a `--set`.

use std::collections::BTreeMap;
use std::path::Path;

use super::SourceMap;
use super::error::{Place, nearest_line};

/// Source label of values given on the command line.
pub(crate) const OVERRIDE_SOURCE: &str = "--set";

/// The span table of the file plus the keys replaced by overrides.
#[derive(Clone, Debug)]
pub(crate) struct Places {
    pub(crate) file: Option<std::path::PathBuf>,
    /// Dotted key → 1-based line in the file.
    pub(crate) lines: BTreeMap<String, usize>,
    /// Keys whose value (and everything below) now comes from an override.
    pub(crate) overridden: Vec<String>,
}

impl Places {
    pub(crate) fn new(file: Option<&Path>, lines: BTreeMap<String, usize>) -> Self {
        Self {
            file: file.map(Path::to_path_buf),
            lines,
            overridden: Vec::new(),
        }
    }

    /// The file label used in messages.
    pub(crate) fn label(&self) -> String {
        self.file
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_else(|| "<scenario>".into())
    }

    fn is_overridden(&self, key: &str) -> bool {
        self.overridden.iter().any(|o| covers(o, key))
    }

    /// Where `key` came from now.
    pub(crate) fn place(&self, key: &str) -> Place {
        if self.is_overridden(key) {
            return Place {
                source: OVERRIDE_SOURCE.into(),
                line: None,
                key: key.into(),
            };
        }
        Place {
            source: self.label(),
            line: nearest_line(&self.lines, key),
            key: key.into(),
        }
    }

    /// The lines of the keys that still come from the file.
    pub(crate) fn source_map(&self) -> SourceMap {
        let lines = self
            .lines
            .iter()
            .filter(|(k, _)| !self.is_overridden(k))
            .map(|(k, &l)| (k.clone(), l))
            .collect();
        SourceMap {
            file: self.file.clone(),
            lines,
        }
    }
}

/// Whether `outer` is `key` or one of its enclosing keys.
pub(crate) fn covers(outer: &str, key: &str) -> bool {
    key.strip_prefix(outer)
        .is_some_and(|rest| rest.is_empty() || rest.starts_with(['.', '[']))
}
