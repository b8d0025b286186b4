//! The expression language of scenario values (strings starting with `=`) and of per-agent
//! formulas.
//!
//! A small hand-written recursive-descent parser and a tree-walking evaluator. Grammar, with
//! MATLAB's precedence (`^` binds tighter than unary minus, all binary operators are
//! left-associative):
//!
//! ```text
//! expr    := term (('+' | '-') term)*
//! term    := unary (('*' | '/') unary)*
//! unary   := ('-' | '+') unary | power
//! power   := primary ('^' expo)*
//! expo    := ('-' | '+') expo | primary
//! primary := number | 'pi' | '(' expr ')' | '[' [expr (',' expr)*] ']'
//!          | func '(' expr (',' expr)* ')' | name ['[' integer ']']
//! name    := ident ('.' ident)*          (a dotted scenario key, e.g. swarm.vasarhelyi.v_flock)
//! ```
//!
//! Functions: `sqrt floor ceil round abs sin cos` (one argument), `min max` (two arguments,
//! or one array), `mod` (MATLAB: `mod(a, b) = a - floor(a/b)*b`, `mod(a, 0) = a`). Values are
//! numbers or numeric arrays; operators and functions apply element-wise, broadcasting a number
//! over an array. Evaluation follows the source's operator order exactly, so a result equals
//! MATLAB's for the same expression bit for bit. Indexing `name[i]` is 0-based.

use std::fmt;

mod parser;

use parser::Parser;

/// A number or a numeric array.
#[derive(Clone, Debug, PartialEq)]
pub enum ExprValue {
    Scalar(f64),
    Array(Vec<f64>),
}

/// A reference to a scenario value by dotted key, optionally indexed (0-based).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Reference {
    /// Dotted key, e.g. `map.x_range`.
    pub name: String,
    /// Element index for `name[i]`.
    pub index: Option<usize>,
}

impl fmt::Display for Reference {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.index {
            Some(i) => write!(f, "{}[{i}]", self.name),
            None => f.write_str(&self.name),
        }
    }
}

/// Why an expression cannot be parsed or evaluated.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ExprError {
    /// Malformed text; `column` is 1-based, in characters.
    #[error("at column {column}: {message}")]
    Syntax { column: usize, message: String },
    /// The name resolves to nothing.
    #[error("unknown reference `{0}`")]
    UnknownReference(String),
    /// Wrong value kind, bad index, wrong argument count, ...
    #[error("{0}")]
    Eval(String),
}

/// A parsed expression.
#[derive(Clone, Debug, PartialEq)]
pub struct Expr {
    text: String,
    root: Node,
}

#[derive(Clone, Debug, PartialEq)]
enum Node {
    Num(f64),
    Ref(Reference),
    Neg(Box<Node>),
    Bin(Op, Box<Node>, Box<Node>),
    Call(Func, Vec<Node>),
    Array(Vec<Node>),
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Op {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Func {
    Sqrt,
    Floor,
    Ceil,
    Round,
    Abs,
    Sin,
    Cos,
    Min,
    Max,
    Mod,
}

impl Func {
    fn from_name(name: &str) -> Option<Self> {
        Some(match name {
            "sqrt" => Self::Sqrt,
            "floor" => Self::Floor,
            "ceil" => Self::Ceil,
            "round" => Self::Round,
            "abs" => Self::Abs,
            "sin" => Self::Sin,
            "cos" => Self::Cos,
            "min" => Self::Min,
            "max" => Self::Max,
            "mod" => Self::Mod,
            _ => return None,
        })
    }
}

impl Expr {
    /// Parses `text` (without the leading `=` of a scenario value).
    pub fn parse(text: &str) -> Result<Self, ExprError> {
        let mut p = Parser {
            chars: text.chars().collect(),
            pos: 0,
            depth: 0,
        };
        let root = p.expr()?;
        p.skip_ws();
        if p.pos < p.chars.len() {
            return Err(p.error(format!("unexpected `{}`", p.chars[p.pos])));
        }
        Ok(Self {
            text: text.to_string(),
            root,
        })
    }

    /// The source text.
    pub fn text(&self) -> &str {
        &self.text
    }

    /// Every reference, in source order (repeats included).
    pub fn references(&self) -> Vec<&Reference> {
        fn walk<'a>(n: &'a Node, out: &mut Vec<&'a Reference>) {
            match n {
                Node::Num(_) => {}
                Node::Ref(r) => out.push(r),
                Node::Neg(a) => walk(a, out),
                Node::Bin(_, a, b) => {
                    walk(a, out);
                    walk(b, out);
                }
                Node::Call(_, args) | Node::Array(args) => args.iter().for_each(|a| walk(a, out)),
            }
        }
        let mut out = Vec::new();
        walk(&self.root, &mut out);
        out
    }

    /// Evaluates, asking `lookup` for the value of each reference (it may apply the index
    /// itself, or return the whole value and let [`Reference::select`] do it). Operands are
    /// evaluated left to right.
    pub fn eval(&self, lookup: &mut Lookup<'_>) -> Result<ExprValue, ExprError> {
        eval(&self.root, lookup)
    }

    /// Evaluates to a single number.
    pub fn eval_scalar(&self, lookup: &mut Lookup<'_>) -> Result<f64, ExprError> {
        match self.eval(lookup)? {
            ExprValue::Scalar(x) => Ok(x),
            ExprValue::Array(v) => Err(ExprError::Eval(format!(
                "expected a number, found an array of {}",
                v.len()
            ))),
        }
    }
}

/// Resolves a reference to its value (index applied); [`ExprError::UnknownReference`] when the
/// name means nothing.
pub type Lookup<'a> = dyn FnMut(&Reference) -> Result<ExprValue, ExprError> + 'a;

impl Reference {
    /// `value`, or its element `index` when the reference is indexed.
    pub fn select(&self, value: ExprValue) -> Result<ExprValue, ExprError> {
        match (self.index, value) {
            (None, v) => Ok(v),
            (Some(i), ExprValue::Array(a)) => {
                a.get(i).map(|x| ExprValue::Scalar(*x)).ok_or_else(|| {
                    ExprError::Eval(format!(
                        "index {i} out of range for `{}` ({} elements)",
                        self.name,
                        a.len()
                    ))
                })
            }
            (Some(_), ExprValue::Scalar(_)) => Err(ExprError::Eval(format!(
                "`{}` is a number, not an array",
                self.name
            ))),
        }
    }
}

fn eval(n: &Node, lookup: &mut Lookup<'_>) -> Result<ExprValue, ExprError> {
    Ok(match n {
        Node::Num(x) => ExprValue::Scalar(*x),
        Node::Ref(r) => lookup(r)?,
        Node::Neg(a) => map1(eval(a, lookup)?, |x| -x),
        Node::Bin(op, a, b) => {
            let a = eval(a, lookup)?;
            let b = eval(b, lookup)?;
            let f: fn(f64, f64) -> f64 = match op {
                Op::Add => |x, y| x + y,
                Op::Sub => |x, y| x - y,
                Op::Mul => |x, y| x * y,
                Op::Div => |x, y| x / y,
                Op::Pow => f64::powf,
            };
            map2(a, b, f)?
        }
        Node::Array(items) => {
            let mut out = Vec::with_capacity(items.len());
            for item in items {
                match eval(item, lookup)? {
                    ExprValue::Scalar(x) => out.push(x),
                    ExprValue::Array(v) => out.extend(v),
                }
            }
            ExprValue::Array(out)
        }
        Node::Call(func, args) => {
            let mut vals = Vec::with_capacity(args.len());
            for a in args {
                vals.push(eval(a, lookup)?);
            }
            call(*func, vals)?
        }
    })
}

fn call(func: Func, mut args: Vec<ExprValue>) -> Result<ExprValue, ExprError> {
    let one: Option<fn(f64) -> f64> = match func {
        Func::Sqrt => Some(f64::sqrt),
        Func::Floor => Some(f64::floor),
        Func::Ceil => Some(f64::ceil),
        Func::Round => Some(f64::round), // half away from zero, as MATLAB
        Func::Abs => Some(f64::abs),
        Func::Sin => Some(f64::sin),
        Func::Cos => Some(f64::cos),
        Func::Min | Func::Max | Func::Mod => None,
    };
    let name = format!("{func:?}").to_lowercase();
    if let Some(f) = one {
        if args.len() != 1 {
            return Err(ExprError::Eval(format!(
                "{name} takes 1 argument, got {}",
                args.len()
            )));
        }
        return Ok(map1(args.remove(0), f));
    }
    let two: fn(f64, f64) -> f64 = match func {
        Func::Min => f64::min,
        Func::Max => f64::max,
        _ => |a, b| if b == 0.0 { a } else { a - (a / b).floor() * b },
    };
    match (func, args.len()) {
        (Func::Min | Func::Max, 1) => match args.remove(0) {
            ExprValue::Array(v) if !v.is_empty() => Ok(ExprValue::Scalar(
                v[1..].iter().fold(v[0], |acc, &x| two(acc, x)),
            )),
            ExprValue::Array(_) => Err(ExprError::Eval(format!("{name} of an empty array"))),
            s @ ExprValue::Scalar(_) => Ok(s),
        },
        (_, 2) => {
            let b = args.pop().expect("two arguments");
            let a = args.pop().expect("two arguments");
            map2(a, b, two)
        }
        (_, n) => Err(ExprError::Eval(format!(
            "{name} takes 2 arguments, got {n}"
        ))),
    }
}

fn map1(v: ExprValue, f: fn(f64) -> f64) -> ExprValue {
    match v {
        ExprValue::Scalar(x) => ExprValue::Scalar(f(x)),
        ExprValue::Array(a) => ExprValue::Array(a.into_iter().map(f).collect()),
    }
}

fn map2(a: ExprValue, b: ExprValue, f: fn(f64, f64) -> f64) -> Result<ExprValue, ExprError> {
    use ExprValue::{Array, Scalar};
    Ok(match (a, b) {
        (Scalar(x), Scalar(y)) => Scalar(f(x, y)),
        (Scalar(x), Array(v)) => Array(v.into_iter().map(|y| f(x, y)).collect()),
        (Array(v), Scalar(y)) => Array(v.into_iter().map(|x| f(x, y)).collect()),
        (Array(v), Array(w)) if v.len() == w.len() => {
            Array(v.into_iter().zip(w).map(|(x, y)| f(x, y)).collect())
        }
        (Array(v), Array(w)) => {
            return Err(ExprError::Eval(format!(
                "arrays of different lengths ({} and {})",
                v.len(),
                w.len()
            )));
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(r: &Reference) -> Result<ExprValue, ExprError> {
        let v = match r.name.as_str() {
            "a.b" => ExprValue::Scalar(2.0),
            "r" => ExprValue::Array(vec![-15.0, 15.0]),
            _ => return Err(ExprError::UnknownReference(r.name.clone())),
        };
        r.select(v)
    }

    fn ev(text: &str) -> ExprValue {
        Expr::parse(text).unwrap().eval(&mut table).unwrap()
    }

    fn num(text: &str) -> f64 {
        match ev(text) {
            ExprValue::Scalar(x) => x,
            v => panic!("{text}: {v:?}"),
        }
    }

    #[test]
    fn precedence_is_matlab_s() {
        assert_eq!(num("1 + 2 * 3"), 7.0);
        assert_eq!(num("-2^2"), -4.0);
        assert_eq!(num("2^3^2"), 64.0);
        assert_eq!(num("2^-1"), 0.5);
        assert_eq!(num("8 / 2 / 2"), 2.0);
        assert_eq!(num("10 - 2 - 3"), 5.0);
        assert_eq!(num("1.2 * a.b"), 2.4);
        assert_eq!(num("15 * pi / 180"), 15.0 * std::f64::consts::PI / 180.0);
    }

    #[test]
    fn functions_and_indexing() {
        assert_eq!(num("mod(-1, 8)"), 7.0);
        assert_eq!(num("mod(5, 0)"), 5.0);
        assert_eq!(num("mod(10, 8)"), 2.0);
        assert_eq!(num("ceil(sqrt(64))"), 8.0);
        assert_eq!(num("round(-2.5)"), -3.0);
        assert_eq!(num("min(3, a.b)"), 2.0);
        assert_eq!(num("max(r)"), 15.0);
        assert_eq!(num("r[0] + 1"), -14.0);
        assert_eq!(ev("[1, 2] * 2"), ExprValue::Array(vec![2.0, 4.0]));
        assert_eq!(ev("-r"), ExprValue::Array(vec![15.0, -15.0]));
        assert_eq!(num("1e-3 * 1000"), 1.0);
    }

    #[test]
    fn errors_say_what_and_where() {
        let e = Expr::parse("1 + * 2").unwrap_err();
        assert_eq!(e.to_string(), "at column 5: unexpected `*`");
        let e = Expr::parse("foo(1)").unwrap_err();
        assert_eq!(e.to_string(), "at column 1: unknown function `foo`");
        let e = Expr::parse("(1 + 2").unwrap_err();
        assert_eq!(e.to_string(), "at column 7: expected `)`, found the end");
        let err = Expr::parse("r[2]").unwrap().eval(&mut table).unwrap_err();
        assert_eq!(err.to_string(), "index 2 out of range for `r` (2 elements)");
        let err = Expr::parse("a.b[0]").unwrap().eval(&mut table).unwrap_err();
        assert_eq!(err.to_string(), "`a.b` is a number, not an array");
        let err = Expr::parse("x.y + 1")
            .unwrap()
            .eval(&mut table)
            .unwrap_err();
        assert_eq!(err, ExprError::UnknownReference("x.y".into()));
    }

    #[test]
    fn references_in_order() {
        let x = Expr::parse("a.b * map.x_range[1] + a.b").unwrap();
        let names: Vec<String> = x.references().iter().map(|r| r.to_string()).collect();
        assert_eq!(names, ["a.b", "map.x_range[1]", "a.b"]);
    }
}
