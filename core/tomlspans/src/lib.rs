//! TOML text parsed with the line of every dotted key, so that scenario files and fleet files
//! can both name `file:line: key` in their errors. Array elements are keyed `key[i]`.

use std::collections::BTreeMap;

use toml::de::{DeTable, DeValue};

/// Dotted key → 1-based line.
pub type KeyLines = BTreeMap<String, usize>;

/// A TOML syntax error with its 1-based line and column (in characters).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SyntaxError {
    pub line: usize,
    pub column: usize,
    /// The parser's message, trimmed.
    pub message: String,
}

/// Parses `text` into its value table and the line of every key.
pub fn parse(text: &str) -> Result<(toml::Table, KeyLines), SyntaxError> {
    let starts = LineStarts::new(text);
    let syntax = |e: toml::de::Error| {
        let (line, column) = e.span().map_or((1, 1), |s| starts.line_col(text, s.start));
        SyntaxError {
            line,
            column,
            message: e.message().trim().to_string(),
        }
    };
    let doc = DeTable::parse(text).map_err(syntax)?;
    let mut lines = KeyLines::new();
    collect_table(doc.get_ref(), "", &starts, &mut lines);
    let table = toml::from_str::<toml::Table>(text).map_err(syntax)?;
    Ok((table, lines))
}

/// The line of `key`, or of its nearest ancestor (`a.b[0]` → `a.b` → `a`).
pub fn nearest_line(lines: &KeyLines, key: &str) -> Option<usize> {
    let mut k = key;
    loop {
        if let Some(&line) = lines.get(k) {
            return Some(line);
        }
        k = &k[..k.rfind(['.', '['])?];
    }
}

fn collect_table(t: &DeTable<'_>, prefix: &str, starts: &LineStarts, out: &mut KeyLines) {
    for (k, v) in t.iter() {
        let key = if prefix.is_empty() {
            k.get_ref().to_string()
        } else {
            format!("{prefix}.{}", k.get_ref())
        };
        let line = starts.line(k.span().start);
        out.insert(key.clone(), line);
        collect_value(v.get_ref(), &key, line, starts, out);
    }
}

/// `line` is the line of `key`. An array element on the line of its array is left out:
/// [`nearest_line`] finds that line through the array, and a one-line array of millions of
/// numbers then costs no entry per number.
fn collect_value(v: &DeValue<'_>, key: &str, line: usize, starts: &LineStarts, out: &mut KeyLines) {
    match v {
        DeValue::Table(t) => collect_table(t, key, starts, out),
        DeValue::Array(a) => {
            for (i, item) in a.iter().enumerate() {
                let item_line = starts.line(item.span().start);
                let nested = matches!(item.get_ref(), DeValue::Table(_) | DeValue::Array(_));
                if item_line == line && !nested {
                    continue;
                }
                let k = format!("{key}[{i}]");
                if item_line != line {
                    out.insert(k.clone(), item_line);
                }
                collect_value(item.get_ref(), &k, item_line, starts, out);
            }
        }
        _ => {}
    }
}

/// Byte offsets of the line starts, for offset → line/column.
struct LineStarts(Vec<usize>);

impl LineStarts {
    fn new(text: &str) -> Self {
        Self(
            std::iter::once(0)
                .chain(text.match_indices('\n').map(|(i, _)| i + 1))
                .collect(),
        )
    }

    /// 1-based line of a byte offset.
    fn line(&self, offset: usize) -> usize {
        self.0.partition_point(|&s| s <= offset)
    }

    /// 1-based line and column (in characters) of a byte offset.
    fn line_col(&self, text: &str, offset: usize) -> (usize, usize) {
        let line = self.line(offset).max(1);
        let start = self.0[line - 1];
        let offset = offset.min(text.len());
        let column = text.get(start..offset).map_or(1, |s| s.chars().count() + 1);
        (line, column)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_nested_tables_and_array_elements_have_their_lines() {
        let text = "a = 1\n[t]\nb = [\n  2,\n  3,\n]\n[[arr]]\nc = \"x\"\n";
        let (table, lines) = parse(text).unwrap();
        assert_eq!(table["a"].as_integer(), Some(1));
        assert_eq!(lines["a"], 1);
        assert_eq!(lines["t"], 2);
        assert_eq!(lines["t.b"], 3);
        assert_eq!(lines["t.b[1]"], 5);
        assert_eq!(lines["arr[0].c"], 8);
        assert_eq!(nearest_line(&lines, "t.b[1].zz"), Some(5));
        assert_eq!(nearest_line(&lines, "nope"), None);
    }

    #[test]
    fn syntax_errors_name_line_and_column() {
        let e = parse("a = 1\nb = = 2\n").unwrap_err();
        assert_eq!(e.line, 2);
        assert!(e.column > 1, "{e:?}");
        assert!(!e.message.is_empty() && e.message == e.message.trim());
    }
}
