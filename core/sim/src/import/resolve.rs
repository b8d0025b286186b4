//! The original's evaluation of the parameter values: a literal pass, then the deferred
//! values resolved in passes with its skip rule, the map made available once only
//! map-related values remain.

use std::collections::{BTreeMap, BTreeSet};

use super::error::ImportError;
use super::matlab::{Env, EvalError, Node, Value, eval_outputs, parse_body, strip_continuations};
use super::xml::Param;

/// The original's limit on resolution passes.
const MAX_PASSES: usize = 100;

/// Every parameter's value, by full dotted name.
pub(crate) struct Resolved {
    pub values: BTreeMap<String, Value>,
    /// The parsed expression of each parameter (by index into the parameter list).
    pub nodes: Vec<Option<Node>>,
    /// Parameters whose evaluation drew from `rand`.
    pub random: BTreeSet<String>,
    /// Every module name.
    pub modules: BTreeSet<String>,
}

/// The values the evaluator sees.
pub(crate) struct Store<'a> {
    pub values: &'a BTreeMap<String, Value>,
    pub pending: &'a BTreeSet<String>,
    pub modules: &'a BTreeSet<String>,
    pub map_ready: bool,
    /// No references at all (the literal pass).
    pub literal: bool,
    pub rand: &'a mut dyn FnMut() -> f64,
    pub draws: usize,
}

impl Env for Store<'_> {
    fn lookup(&mut self, name: &str) -> Result<Value, EvalError> {
        if self.literal {
            return Err(EvalError::NotYet(name.into()));
        }
        if let Some(v) = self.values.get(name) {
            return Ok(v.clone());
        }
        if self.pending.contains(name) {
            return Err(EvalError::NotYet(name.into()));
        }
        if self.modules.contains(name) {
            return Err(EvalError::Other(format!(
                "`{name}` is a module, not a value"
            )));
        }
        Err(EvalError::UnknownReference(name.into()))
    }

    fn map_ready(&self) -> bool {
        self.map_ready
    }

    fn rand(&mut self) -> f64 {
        self.draws += 1;
        (self.rand)()
    }
}

fn element_error(file: &str, p: &Param, message: String) -> ImportError {
    ImportError::Element {
        file: file.to_string(),
        line: p.line,
        element: p.name.clone(),
        message,
    }
}

/// The least pending name (in set order) that occurs in `text`, as
/// `pending.iter().find(|n| text.contains(n))` but without visiting every pending name: every
/// name starts with `CoFlyers.` and holds only tag-name characters, so each occurrence lies in
/// the run of such characters after a `CoFlyers.` of the text. Linear in the text per value,
/// where the scan of every name made a file of many references quadratic.
fn first_pending_in(text: &str, pending: &BTreeSet<String>) -> Option<String> {
    const ROOT: &str = "CoFlyers.";
    let tag_char =
        |c: u8| c.is_ascii_alphanumeric() || c >= 0x80 || matches!(c, b'_' | b'.' | b'-' | b':');
    let bytes = text.as_bytes();
    let mut best: Option<&String> = None;
    for (start, _) in text.match_indices(ROOT) {
        let run = bytes[start..].iter().take_while(|&&c| tag_char(c)).count();
        for end in start + ROOT.len()..=start + run {
            if let Some(name) = text.get(start..end).and_then(|t| pending.get(t))
                && best.is_none_or(|b| name < b)
            {
                best = Some(name);
            }
        }
    }
    best.cloned()
}

/// A pending value is map-related: the map is generated once only these remain.
fn map_related(p: &Param, text: &str) -> bool {
    p.name.contains(".map.") || text.contains("map3d_faces") || text.contains("map3d_struct")
}

/// Evaluates every parameter as the original does; `rand` is the stream `rand(...)` draws.
pub(crate) fn resolve(
    params: &[Param],
    modules: BTreeSet<String>,
    file: &str,
    rand: &mut dyn FnMut() -> f64,
) -> Result<Resolved, ImportError> {
    let mut values = BTreeMap::new();
    let mut nodes: Vec<Option<Node>> = vec![None; params.len()];
    let mut texts: Vec<String> = vec![String::new(); params.len()];
    let mut random = BTreeSet::new();
    // Literal pass.
    let mut pending: Vec<usize> = Vec::new();
    let no_pending = BTreeSet::new();
    for (i, p) in params.iter().enumerate() {
        if p.keep_text {
            values.insert(p.name.clone(), Value::Str(p.text.clone()));
            continue;
        }
        let text = strip_continuations(&p.text);
        let node = parse_body(&text).map_err(|e| {
            element_error(
                file,
                p,
                format!(
                    "bad expression `{}`: at column {}: {}",
                    p.text.trim(),
                    e.column,
                    e.message
                ),
            )
        })?;
        let outputs = p.outputs();
        let mut store = Store {
            values: &values,
            pending: &no_pending,
            modules: &modules,
            map_ready: false,
            literal: true,
            rand: &mut *rand,
            draws: 0,
        };
        let result = if outputs.len() > 1 {
            Err(EvalError::NotYet(p.name.clone()))
        } else {
            eval_outputs(&node, 1, &mut store)
        };
        let draws = store.draws;
        match result {
            Ok(vals) => {
                if draws > 0 {
                    random.insert(p.name.clone());
                }
                for (name, v) in outputs.into_iter().zip(vals) {
                    values.insert(name, v);
                }
            }
            Err(_) => pending.push(i),
        }
        nodes[i] = Some(node);
        texts[i] = text;
    }
    // Deferred passes.
    let mut pending_names: BTreeSet<String> =
        pending.iter().map(|&i| params[i].name.clone()).collect();
    let mut output_names: BTreeSet<String> =
        pending.iter().flat_map(|&i| params[i].outputs()).collect();
    let mut last_error: BTreeMap<usize, EvalError> = BTreeMap::new();
    let mut blocked_by: BTreeMap<usize, String> = BTreeMap::new();
    let mut map_ready = false;
    for _pass in 0..MAX_PASSES {
        if pending.is_empty() {
            break;
        }
        let mut progress = false;
        let mut still = Vec::new();
        for &i in &pending {
            let p = &params[i];
            let text = &texts[i];
            if let Some(b) = first_pending_in(text, &pending_names) {
                blocked_by.insert(i, b);
                still.push(i);
                continue;
            }
            blocked_by.remove(&i);
            let outputs = p.outputs();
            let mut store = Store {
                values: &values,
                pending: &output_names,
                modules: &modules,
                map_ready,
                literal: false,
                rand: &mut *rand,
                draws: 0,
            };
            let node = nodes[i].as_ref().expect("parsed in the literal pass");
            let result = eval_outputs(node, outputs.len(), &mut store);
            let draws = store.draws;
            match result {
                Ok(vals) => {
                    if draws > 0 {
                        random.insert(p.name.clone());
                    }
                    pending_names.remove(&p.name);
                    for (name, v) in outputs.into_iter().zip(vals) {
                        output_names.remove(&name);
                        values.insert(name, v);
                    }
                    progress = true;
                }
                Err(e) => {
                    last_error.insert(i, e);
                    still.push(i);
                }
            }
        }
        pending = still;
        if !map_ready && pending.iter().all(|&i| map_related(&params[i], &texts[i])) {
            map_ready = true;
            progress = true;
        }
        if !progress {
            break;
        }
    }
    if let Some(&first) = pending.first() {
        return Err(unresolved(
            first,
            params,
            &texts,
            &blocked_by,
            &last_error,
            file,
        ));
    }
    Ok(Resolved {
        values,
        nodes,
        random,
        modules,
    })
}

/// The error for a value that never resolves: a circle of references, or the evaluation error.
fn unresolved(
    first: usize,
    params: &[Param],
    texts: &[String],
    blocked_by: &BTreeMap<usize, String>,
    last_error: &BTreeMap<usize, EvalError>,
    file: &str,
) -> ImportError {
    let index_of = |name: &str| params.iter().position(|p| p.name == name);
    let mut chain = vec![first];
    let mut at = first;
    while let Some(b) = blocked_by.get(&at).and_then(|n| index_of(n)) {
        if let Some(start) = chain.iter().position(|&c| c == b) {
            let cycle: Vec<&str> = chain[start..]
                .iter()
                .chain(std::iter::once(&b))
                .map(|&c| params[c].name.as_str())
                .collect();
            let p = &params[chain[start]];
            return element_error(
                file,
                p,
                format!(
                    "circular reference: {} (line {})",
                    cycle.join(" → "),
                    chain[start..]
                        .iter()
                        .map(|&c| params[c].line.to_string())
                        .collect::<Vec<_>>()
                        .join(", line ")
                ),
            );
        }
        chain.push(b);
        at = b;
    }
    let p = &params[at];
    let why = last_error
        .get(&at)
        .map_or_else(|| "cannot be resolved".to_string(), ToString::to_string);
    element_error(
        file,
        p,
        format!("cannot evaluate `{}`: {why}", texts[at].trim()),
    )
}
