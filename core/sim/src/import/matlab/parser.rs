//! Recursive-descent parser of the MATLAB subset (grammar in the parent module).

use crate::scenario::limits::MAX_EXPRESSION_DEPTH;

/// A parsed MATLAB expression.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Node {
    Num(f64),
    Str(String),
    /// A bare or dotted name (`pi`, `map3d_faces`, `CoFlyers.map.x_range`).
    Name(String),
    /// `name(args)`: a function call or the indexing of a referenced value.
    Call(String, Vec<Node>),
    /// A bare `:` as an index (all elements).
    Colon,
    Neg(Box<Node>),
    Bin(BinOp, Box<Node>, Box<Node>),
    /// `start:stop` or `start:step:stop`.
    Range(Box<Node>, Option<Box<Node>>, Box<Node>),
    /// `[...]`: rows of elements.
    Matrix(Vec<Vec<Node>>),
    Transpose(Box<Node>),
}

/// A binary operator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum BinOp {
    Add,
    Sub,
    /// `*` (matrix product unless one side is a scalar).
    Mul,
    /// `/` (right division by a scalar only).
    Div,
    ElemMul,
    ElemDiv,
    Pow,
    ElemPow,
}

/// Malformed text: 1-based column (in characters) and what is wrong.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct ParseError {
    pub column: usize,
    pub message: String,
}

/// Parses a value as MATLAB reads `[V]`: rows separated by `;`, elements by `,` or blanks.
pub(crate) fn parse_body(text: &str) -> Result<Node, ParseError> {
    let mut p = Parser {
        chars: text.chars().collect(),
        pos: 0,
        ctx: vec![true],
        depth: 0,
    };
    let node = p.body(None)?;
    p.skip_all_ws();
    if p.pos < p.chars.len() {
        return Err(p.error(format!("unexpected `{}`", p.chars[p.pos])));
    }
    Ok(node)
}

struct Parser {
    chars: Vec<char>,
    pos: usize,
    /// Bracket contexts: true inside `[...]` (blanks separate elements), false inside `(...)`.
    ctx: Vec<bool>,
    /// Current nesting (expressions and unary signs being parsed), bounded by
    /// [`MAX_EXPRESSION_DEPTH`] so that hostile text cannot overflow the stack.
    depth: usize,
}

fn starts_operand(c: char) -> bool {
    c.is_ascii_alphanumeric() || matches!(c, '_' | '(' | '[' | '\'' | '.')
}

impl Parser {
    fn error(&self, message: impl Into<String>) -> ParseError {
        ParseError {
            column: self.pos + 1,
            message: message.into(),
        }
    }

    fn peek(&self) -> Option<char> {
        self.chars.get(self.pos).copied()
    }

    fn peek_at(&self, k: usize) -> Option<char> {
        self.chars.get(self.pos + k).copied()
    }

    fn in_brackets(&self) -> bool {
        self.ctx.last() == Some(&true)
    }

    /// Skips blanks (and line breaks outside brackets); true if anything was skipped.
    fn skip_blanks(&mut self) -> bool {
        let start = self.pos;
        let brackets = self.in_brackets();
        while let Some(c) = self.peek() {
            if c == ' ' || c == '\t' || c == '\r' || (c == '\n' && !brackets) {
                self.pos += 1;
            } else {
                break;
            }
        }
        self.pos > start
    }

    fn skip_all_ws(&mut self) {
        while self.peek().is_some_and(char::is_whitespace) {
            self.pos += 1;
        }
    }

    /// Rows up to `close` (or the end of the text when `close` is `None`).
    fn body(&mut self, close: Option<char>) -> Result<Node, ParseError> {
        let mut rows: Vec<Vec<Node>> = Vec::new();
        let mut row: Vec<Node> = Vec::new();
        loop {
            let blank = self.skip_blanks();
            match self.peek() {
                None => {
                    if let Some(c) = close {
                        return Err(self.error(format!("expected `{c}`, found the end")));
                    }
                    break;
                }
                Some(c) if Some(c) == close => {
                    self.pos += 1;
                    break;
                }
                Some(';' | '\n') => {
                    self.pos += 1;
                    rows.push(std::mem::take(&mut row));
                }
                Some(',') => {
                    if row.is_empty() {
                        return Err(self.error("unexpected `,`"));
                    }
                    self.pos += 1;
                    self.skip_blanks();
                    row.push(self.expr()?);
                }
                Some(c) => {
                    let separated = row.is_empty() || blank || matches!(c, '+' | '-');
                    if !separated || !(starts_operand(c) || matches!(c, '+' | '-')) {
                        return Err(self.error(format!("unexpected `{c}`")));
                    }
                    row.push(self.expr()?);
                }
            }
        }
        rows.push(row);
        rows.retain(|r| !r.is_empty());
        Ok(Node::Matrix(rows))
    }

    /// Runs `f` one nesting level deeper, or fails at [`MAX_EXPRESSION_DEPTH`].
    fn nested(&mut self, f: fn(&mut Self) -> Result<Node, ParseError>) -> Result<Node, ParseError> {
        if self.depth >= MAX_EXPRESSION_DEPTH {
            return Err(self.error(format!("nested deeper than {MAX_EXPRESSION_DEPTH} levels")));
        }
        self.depth += 1;
        let node = f(self);
        self.depth -= 1;
        node
    }

    /// A range, or a plain expression.
    fn expr(&mut self) -> Result<Node, ParseError> {
        self.nested(Self::range)
    }

    fn range(&mut self) -> Result<Node, ParseError> {
        let first = self.add()?;
        let save = self.pos;
        self.skip_blanks();
        if self.peek() != Some(':') {
            self.pos = save;
            return Ok(first);
        }
        self.pos += 1;
        self.skip_blanks();
        let second = self.add()?;
        let save = self.pos;
        self.skip_blanks();
        if self.peek() == Some(':') {
            self.pos += 1;
            self.skip_blanks();
            let third = self.add()?;
            return Ok(Node::Range(
                Box::new(first),
                Some(Box::new(second)),
                Box::new(third),
            ));
        }
        self.pos = save;
        Ok(Node::Range(Box::new(first), None, Box::new(second)))
    }

    fn add(&mut self) -> Result<Node, ParseError> {
        let mut lhs = self.mul()?;
        loop {
            let save = self.pos;
            let blank = self.skip_blanks();
            let op = match self.peek() {
                Some('+') => BinOp::Add,
                Some('-') => BinOp::Sub,
                _ => {
                    self.pos = save;
                    return Ok(lhs);
                }
            };
            // `[1 -2]`: a signed new element, not a difference.
            let tight = self.peek_at(1).is_some_and(|c| !c.is_whitespace());
            if self.in_brackets() && blank && tight {
                self.pos = save;
                return Ok(lhs);
            }
            self.pos += 1;
            self.skip_blanks();
            lhs = Node::Bin(op, Box::new(lhs), Box::new(self.mul()?));
        }
    }

    fn mul(&mut self) -> Result<Node, ParseError> {
        let mut lhs = self.unary()?;
        loop {
            let save = self.pos;
            self.skip_blanks();
            let (op, len) = match (self.peek(), self.peek_at(1)) {
                (Some('*'), _) => (BinOp::Mul, 1),
                (Some('/'), _) => (BinOp::Div, 1),
                (Some('.'), Some('*')) => (BinOp::ElemMul, 2),
                (Some('.'), Some('/')) => (BinOp::ElemDiv, 2),
                _ => {
                    self.pos = save;
                    return Ok(lhs);
                }
            };
            self.pos += len;
            self.skip_blanks();
            lhs = Node::Bin(op, Box::new(lhs), Box::new(self.unary()?));
        }
    }

    fn unary(&mut self) -> Result<Node, ParseError> {
        self.skip_blanks();
        match self.peek() {
            Some('-') => {
                self.pos += 1;
                self.skip_blanks();
                Ok(Node::Neg(Box::new(self.nested(Self::unary)?)))
            }
            Some('+') => {
                self.pos += 1;
                self.skip_blanks();
                self.nested(Self::unary)
            }
            _ => self.power(),
        }
    }

    fn power(&mut self) -> Result<Node, ParseError> {
        let mut lhs = self.postfix()?;
        loop {
            let save = self.pos;
            self.skip_blanks();
            let (op, len) = match (self.peek(), self.peek_at(1)) {
                (Some('^'), _) => (BinOp::Pow, 1),
                (Some('.'), Some('^')) => (BinOp::ElemPow, 2),
                _ => {
                    self.pos = save;
                    return Ok(lhs);
                }
            };
            self.pos += len;
            self.skip_blanks();
            let mut negate = false;
            while let Some(c @ ('-' | '+')) = self.peek() {
                negate ^= c == '-';
                self.pos += 1;
                self.skip_blanks();
            }
            let mut rhs = self.postfix()?;
            if negate {
                rhs = Node::Neg(Box::new(rhs));
            }
            lhs = Node::Bin(op, Box::new(lhs), Box::new(rhs));
        }
    }

    fn postfix(&mut self) -> Result<Node, ParseError> {
        let mut node = self.primary()?;
        while self.peek() == Some('\'') {
            self.pos += 1;
            node = Node::Transpose(Box::new(node));
        }
        Ok(node)
    }

    fn primary(&mut self) -> Result<Node, ParseError> {
        self.skip_blanks();
        let Some(c) = self.peek() else {
            return Err(self.error("unexpected end of expression"));
        };
        if c.is_ascii_digit() || (c == '.' && self.peek_at(1).is_some_and(|d| d.is_ascii_digit())) {
            return self.number();
        }
        match c {
            '(' => {
                self.pos += 1;
                self.ctx.push(false);
                self.skip_blanks();
                let inner = self.expr()?;
                self.skip_blanks();
                if self.peek() != Some(')') {
                    return Err(self.expected(')'));
                }
                self.pos += 1;
                self.ctx.pop();
                Ok(inner)
            }
            '[' => {
                self.pos += 1;
                self.ctx.push(true);
                let m = self.body(Some(']'))?;
                self.ctx.pop();
                Ok(m)
            }
            '\'' => self.string(),
            c if c.is_ascii_alphabetic() || c == '_' => self.name(),
            c => Err(self.error(format!("unexpected `{c}`"))),
        }
    }

    fn expected(&self, c: char) -> ParseError {
        let found = self
            .peek()
            .map_or("the end".to_string(), |f| format!("`{f}`"));
        self.error(format!("expected `{c}`, found {found}"))
    }

    fn string(&mut self) -> Result<Node, ParseError> {
        let start = self.pos;
        self.pos += 1;
        let mut s = String::new();
        loop {
            match self.peek() {
                None => {
                    self.pos = start;
                    return Err(self.error("unterminated string"));
                }
                Some('\'') if self.peek_at(1) == Some('\'') => {
                    s.push('\'');
                    self.pos += 2;
                }
                Some('\'') => {
                    self.pos += 1;
                    return Ok(Node::Str(s));
                }
                Some(c) => {
                    s.push(c);
                    self.pos += 1;
                }
            }
        }
    }

    fn number(&mut self) -> Result<Node, ParseError> {
        let start = self.pos;
        let digits = |p: &mut Self| {
            while p.peek().is_some_and(|c| c.is_ascii_digit()) {
                p.pos += 1;
            }
        };
        digits(self);
        // `1.*x` is `1 .* x`.
        if self.peek() == Some('.') && !matches!(self.peek_at(1), Some('*' | '/' | '^' | '\'')) {
            self.pos += 1;
            digits(self);
        }
        if matches!(self.peek(), Some('e' | 'E')) {
            let save = self.pos;
            self.pos += 1;
            if matches!(self.peek(), Some('+' | '-')) {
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
            .peek()
            .is_some_and(|c| c.is_ascii_alphanumeric() || c == '_')
        {
            self.pos += 1;
        }
        self.chars[start..self.pos].iter().collect()
    }

    fn name(&mut self) -> Result<Node, ParseError> {
        let mut name = self.ident();
        while self.peek() == Some('.')
            && self
                .peek_at(1)
                .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        {
            self.pos += 1;
            name.push('.');
            name.push_str(&self.ident());
        }
        if self.peek() != Some('(') {
            return Ok(Node::Name(name));
        }
        self.pos += 1;
        self.ctx.push(false);
        let mut args = Vec::new();
        self.skip_blanks();
        if self.peek() == Some(')') {
            self.pos += 1;
            self.ctx.pop();
            return Ok(Node::Call(name, args));
        }
        loop {
            self.skip_blanks();
            let save = self.pos;
            if self.peek() == Some(':') {
                self.pos += 1;
                self.skip_blanks();
                if matches!(self.peek(), Some(',' | ')')) {
                    args.push(Node::Colon);
                } else {
                    self.pos = save;
                    return Err(self.error("unexpected `:`"));
                }
            } else {
                args.push(self.expr()?);
            }
            self.skip_blanks();
            match self.peek() {
                Some(',') => self.pos += 1,
                Some(')') => {
                    self.pos += 1;
                    self.ctx.pop();
                    return Ok(Node::Call(name, args));
                }
                _ => return Err(self.expected(')')),
            }
        }
    }
}
