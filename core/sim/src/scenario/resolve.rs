//! Resolving expression values (strings starting with `=`) in dependency order, after the
//! overrides: each is replaced by its number or numeric array. Cycles and unknown references
//! are errors naming the file, line and key.

use std::collections::BTreeMap;

use super::error::ConfigError;
use super::expr::{Expr, ExprError, ExprValue, Reference};
use super::places::{Places, covers};

/// The per-agent formula fields, which stay text (they use the agent index `k`).
pub(crate) const FORMULA_KEYS: [&str; 3] = ["initial.x", "initial.y", "initial.z"];

#[derive(Clone, Debug)]
enum Step {
    Key(String),
    Index(usize),
}

struct Site {
    path: Vec<Step>,
    expr: Expr,
}

#[derive(Clone, Copy, PartialEq)]
enum State {
    Active,
    Done,
}

/// Replaces every expression value of `table` by its value.
pub(crate) fn resolve(table: &mut toml::Table, places: &Places) -> Result<(), ConfigError> {
    let mut sites = BTreeMap::new();
    collect(table, &mut Vec::new(), String::new(), places, &mut sites)?;
    if is_formula(table) {
        for k in FORMULA_KEYS {
            sites.remove(k);
        }
    }
    let mut r = Resolver {
        sites,
        state: BTreeMap::new(),
        stack: Vec::new(),
        places,
    };
    let keys: Vec<String> = r.sites.keys().cloned().collect();
    for key in keys {
        r.visit(&key, table)?;
    }
    Ok(())
}

fn is_formula(table: &toml::Table) -> bool {
    let kind = table
        .get("initial")
        .and_then(|i| i.get("kind"))
        .and_then(|k| k.as_str());
    kind == Some("formula")
}

fn collect(
    v: &toml::Table,
    path: &mut Vec<Step>,
    prefix: String,
    places: &Places,
    out: &mut BTreeMap<String, Site>,
) -> Result<(), ConfigError> {
    for (k, value) in v {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        path.push(Step::Key(k.clone()));
        collect_value(value, path, key, places, out)?;
        path.pop();
    }
    Ok(())
}

fn collect_value(
    value: &toml::Value,
    path: &mut Vec<Step>,
    key: String,
    places: &Places,
    out: &mut BTreeMap<String, Site>,
) -> Result<(), ConfigError> {
    match value {
        toml::Value::String(s) => {
            if let Some(text) = s.strip_prefix('=') {
                let expr = Expr::parse(text).map_err(|e| ConfigError::Expression {
                    place: places.place(&key),
                    expr: s.clone(),
                    message: e.to_string(),
                })?;
                out.insert(
                    key,
                    Site {
                        path: path.clone(),
                        expr,
                    },
                );
            }
        }
        toml::Value::Table(t) => collect(t, path, key, places, out)?,
        toml::Value::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                path.push(Step::Index(i));
                collect_value(item, path, format!("{key}[{i}]"), places, out)?;
                path.pop();
            }
        }
        _ => {}
    }
    Ok(())
}

struct Resolver<'a> {
    sites: BTreeMap<String, Site>,
    state: BTreeMap<String, State>,
    stack: Vec<String>,
    places: &'a Places,
}

impl Resolver<'_> {
    fn visit(&mut self, key: &str, table: &mut toml::Table) -> Result<(), ConfigError> {
        match self.state.get(key) {
            Some(State::Done) => return Ok(()),
            Some(State::Active) => {
                let start = self
                    .stack
                    .iter()
                    .position(|k| k == key)
                    .expect("an active key is on the stack");
                let mut cycle = self.stack[start..].to_vec();
                cycle.push(key.to_string());
                return Err(ConfigError::Cycle {
                    place: self.places.place(key),
                    cycle,
                });
            }
            None => {}
        }
        self.state.insert(key.to_string(), State::Active);
        self.stack.push(key.to_string());
        let deps: Vec<String> = {
            let site = &self.sites[key];
            let refs = site.expr.references();
            self.sites
                .keys()
                .filter(|k| refs.iter().any(|r| depends(r, k)))
                .cloned()
                .collect()
        };
        for dep in deps {
            self.visit(&dep, table)?;
        }
        let site = &self.sites[key];
        let value = evaluate(&site.expr, table).map_err(|message| ConfigError::Expression {
            place: self.places.place(key),
            expr: format!("={}", site.expr.text()),
            message,
        })?;
        write(table, &site.path, value);
        self.stack.pop();
        self.state.insert(key.to_string(), State::Done);
        Ok(())
    }
}

/// Whether the value of reference `r` needs the expression at `key`: the referenced key
/// itself or, unless `r` picks one element, anything inside it.
fn depends(r: &Reference, key: &str) -> bool {
    match r.index {
        Some(i) => key == r.name || covers(&format!("{}[{i}]", r.name), key),
        None => covers(&r.name, key),
    }
}

/// Evaluates `expr` against the numeric values of `table`.
pub(crate) fn evaluate(expr: &Expr, table: &toml::Table) -> Result<ExprValue, String> {
    evaluate_with(expr, table, &|_| None)
}

/// Evaluates `expr`; names are looked up in `vars` first, then in `table`.
pub(crate) fn evaluate_with(
    expr: &Expr,
    table: &toml::Table,
    vars: &dyn Fn(&str) -> Option<f64>,
) -> Result<ExprValue, String> {
    expr.eval(&mut |r: &Reference| {
        if let Some(x) = vars(&r.name) {
            return r.select(ExprValue::Scalar(x));
        }
        let v =
            lookup(table, &r.name).ok_or_else(|| ExprError::UnknownReference(r.name.clone()))?;
        // An indexed element is read on its own: its siblings may be unresolved expressions.
        match (r.index, v) {
            (Some(i), toml::Value::Array(items)) if i < items.len() => {
                numeric(&items[i]).ok_or_else(|| not_numeric(&r.to_string(), &items[i]))
            }
            _ => r.select(numeric(v).ok_or_else(|| not_numeric(&r.name, v))?),
        }
    })
    .map_err(|e| e.to_string())
}

fn not_numeric(name: &str, v: &toml::Value) -> ExprError {
    let kind = match v {
        toml::Value::String(_) => "a string",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a date",
        toml::Value::Table(_) => "a table",
        toml::Value::Array(_) => "an array of non-numbers",
        toml::Value::Integer(_) | toml::Value::Float(_) => "a number",
    };
    ExprError::Eval(format!(
        "`{name}` is {kind}, not a number or an array of numbers"
    ))
}

fn lookup<'t>(table: &'t toml::Table, name: &str) -> Option<&'t toml::Value> {
    let (parents, last) = match name.rsplit_once('.') {
        Some((p, l)) => (Some(p), l),
        None => (None, name),
    };
    let mut t = table;
    for part in parents.into_iter().flat_map(|p| p.split('.')) {
        t = t.get(part)?.as_table()?;
    }
    t.get(last)
}

fn numeric(v: &toml::Value) -> Option<ExprValue> {
    fn num(v: &toml::Value) -> Option<f64> {
        match v {
            toml::Value::Integer(i) => Some(*i as f64),
            toml::Value::Float(x) => Some(*x),
            _ => None,
        }
    }
    match v {
        toml::Value::Array(items) => items
            .iter()
            .map(num)
            .collect::<Option<Vec<_>>>()
            .map(ExprValue::Array),
        v => num(v).map(ExprValue::Scalar),
    }
}

/// A TOML number: an integer when the value is integral (so integer fields accept it), else a
/// float.
pub(crate) fn to_toml(x: f64) -> toml::Value {
    const EXACT: f64 = 9_007_199_254_740_992.0; // 2^53
    if x.fract() == 0.0 && x.abs() <= EXACT && !(x == 0.0 && x.is_sign_negative()) {
        toml::Value::Integer(x as i64)
    } else {
        toml::Value::Float(x)
    }
}

fn write(table: &mut toml::Table, path: &[Step], value: ExprValue) {
    let new = match value {
        ExprValue::Scalar(x) => to_toml(x),
        ExprValue::Array(v) => toml::Value::Array(v.into_iter().map(to_toml).collect()),
    };
    let (Step::Key(first), rest) = path.split_first().expect("a site has a path") else {
        unreachable!("paths start with a key")
    };
    let mut slot = table.get_mut(first).expect("the site exists");
    for step in rest {
        slot = match step {
            Step::Key(k) => slot.get_mut(k.as_str()),
            Step::Index(i) => slot.get_mut(*i),
        }
        .expect("the site exists");
    }
    *slot = new;
}
