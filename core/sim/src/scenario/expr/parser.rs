//! The recursive-descent parser of the expression language (grammar in the parent module).

use super::{ExprError, Func, Node, Op, Reference};
use crate::scenario::limits::MAX_EXPRESSION_DEPTH;

pub(super) struct Parser {
    pub(super) chars: Vec<char>,
    pub(super) pos: usize,
    /// Current nesting (expressions and unary signs being parsed), bounded by
    /// [`MAX_EXPRESSION_DEPTH`] so that hostile text cannot overflow the stack.
    pub(super) depth: usize,
}

impl Parser {
    pub(super) fn error(&self, message: impl Into<String>) -> ExprError {
        ExprError::Syntax {
            column: self.pos + 1,
            message: message.into(),
        }
    }

    pub(super) fn skip_ws(&mut self) {
        while self.chars.get(self.pos).is_some_and(|c| c.is_whitespace()) {
            self.pos += 1;
        }
    }

    /// Skips whitespace, then consumes `c` if it is next.
    fn eat(&mut self, c: char) -> bool {
        self.skip_ws();
        if self.chars.get(self.pos) == Some(&c) {
            self.pos += 1;
            true
        } else {
            false
        }
    }

    fn expect(&mut self, c: char) -> Result<(), ExprError> {
        if self.eat(c) {
            Ok(())
        } else {
            let found = self
                .chars
                .get(self.pos)
                .map_or("the end".to_string(), |c| format!("`{c}`"));
            Err(self.error(format!("expected `{c}`, found {found}")))
        }
    }

    /// Runs `f` one nesting level deeper, or fails at [`MAX_EXPRESSION_DEPTH`].
    fn nested(&mut self, f: fn(&mut Self) -> Result<Node, ExprError>) -> Result<Node, ExprError> {
        if self.depth >= MAX_EXPRESSION_DEPTH {
            return Err(self.error(format!("nested deeper than {MAX_EXPRESSION_DEPTH} levels")));
        }
        self.depth += 1;
        let node = f(self);
        self.depth -= 1;
        node
    }

    pub(super) fn expr(&mut self) -> Result<Node, ExprError> {
        self.nested(Self::sum)
    }

    fn sum(&mut self) -> Result<Node, ExprError> {
        let mut lhs = self.term()?;
        loop {
            let op = if self.eat('+') {
                Op::Add
            } else if self.eat('-') {
                Op::Sub
            } else {
                return Ok(lhs);
            };
            lhs = Node::Bin(op, Box::new(lhs), Box::new(self.term()?));
        }
    }

    fn term(&mut self) -> Result<Node, ExprError> {
        let mut lhs = self.unary()?;
        loop {
            let op = if self.eat('*') {
                Op::Mul
            } else if self.eat('/') {
                Op::Div
            } else {
                return Ok(lhs);
            };
            lhs = Node::Bin(op, Box::new(lhs), Box::new(self.unary()?));
        }
    }

    fn unary(&mut self) -> Result<Node, ExprError> {
        if self.eat('-') {
            Ok(Node::Neg(Box::new(self.nested(Self::unary)?)))
        } else if self.eat('+') {
            self.nested(Self::unary)
        } else {
            self.power()
        }
    }

    fn power(&mut self) -> Result<Node, ExprError> {
        let mut lhs = self.primary()?;
        while self.eat('^') {
            lhs = Node::Bin(Op::Pow, Box::new(lhs), Box::new(self.expo()?));
        }
        Ok(lhs)
    }

    fn expo(&mut self) -> Result<Node, ExprError> {
        if self.eat('-') {
            Ok(Node::Neg(Box::new(self.nested(Self::expo)?)))
        } else if self.eat('+') {
            self.nested(Self::expo)
        } else {
            self.primary()
        }
    }

    fn primary(&mut self) -> Result<Node, ExprError> {
        self.skip_ws();
        let Some(&c) = self.chars.get(self.pos) else {
            return Err(self.error("unexpected end of expression"));
        };
        if c.is_ascii_digit() || c == '.' {
            return self.number();
        }
        if c == '(' {
            self.pos += 1;
            let inner = self.expr()?;
            self.expect(')')?;
            return Ok(inner);
        }
        if c == '[' {
            self.pos += 1;
            let items = self.list(']')?;
            return Ok(Node::Array(items));
        }
        if c.is_ascii_alphabetic() || c == '_' {
            return self.name();
        }
        Err(self.error(format!("unexpected `{c}`")))
    }

    /// Comma-separated expressions up to `close` (already past the opening bracket).
    fn list(&mut self, close: char) -> Result<Vec<Node>, ExprError> {
        let mut items = Vec::new();
        if self.eat(close) {
            return Ok(items);
        }
        loop {
            items.push(self.expr()?);
            if self.eat(close) {
                return Ok(items);
            }
            self.expect(',')?;
        }
    }

    fn number(&mut self) -> Result<Node, ExprError> {
        let start = self.pos;
        let digits = |p: &mut Self| {
            while p.chars.get(p.pos).is_some_and(|c| c.is_ascii_digit()) {
                p.pos += 1;
            }
        };
        digits(self);
        if self.chars.get(self.pos) == Some(&'.') {
            self.pos += 1;
            digits(self);
        }
        if matches!(self.chars.get(self.pos), Some('e' | 'E')) {
            let save = self.pos;
            self.pos += 1;
            if matches!(self.chars.get(self.pos), Some('+' | '-')) {
                self.pos += 1;
            }
            let exp_start = self.pos;
            digits(self);
            if self.pos == exp_start {
                self.pos = save;
            }
        }
        let text: String = self.chars[start..self.pos].iter().collect();
        text.parse::<f64>().map(Node::Num).map_err(|_| {
            self.pos = start;
            self.error(format!("bad number `{text}`"))
        })
    }

    fn ident(&mut self) -> String {
        let start = self.pos;
        while self
            .chars
            .get(self.pos)
            .is_some_and(|c| c.is_ascii_alphanumeric() || *c == '_')
        {
            self.pos += 1;
        }
        self.chars[start..self.pos].iter().collect()
    }

    fn name(&mut self) -> Result<Node, ExprError> {
        let start = self.pos;
        let mut name = self.ident();
        while self.chars.get(self.pos) == Some(&'.') {
            self.pos += 1;
            let part = self.ident();
            if part.is_empty() {
                return Err(self.error(format!("expected a key after `{name}.`")));
            }
            name.push('.');
            name.push_str(&part);
        }
        // A call: a function name directly followed (after blanks) by `(`.
        let after = self.pos;
        if self.eat('(') {
            let Some(func) = Func::from_name(&name) else {
                self.pos = start;
                return Err(self.error(format!("unknown function `{name}`")));
            };
            let args = self.list(')')?;
            return Ok(Node::Call(func, args));
        }
        self.pos = after;
        if name == "pi" {
            return Ok(Node::Num(std::f64::consts::PI));
        }
        let mut index = None;
        if self.chars.get(self.pos) == Some(&'[') {
            self.pos += 1;
            self.skip_ws();
            let digits_start = self.pos;
            while self.chars.get(self.pos).is_some_and(|c| c.is_ascii_digit()) {
                self.pos += 1;
            }
            let text: String = self.chars[digits_start..self.pos].iter().collect();
            let i = text
                .parse::<usize>()
                .map_err(|_| self.error("expected a 0-based integer index"))?;
            self.expect(']')?;
            index = Some(i);
        }
        Ok(Node::Ref(Reference { name, index }))
    }
}
