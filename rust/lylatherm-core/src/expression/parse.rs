//! The expression language's parser: text to a tree of [`Node`]s, each with the character where
//! it starts, so that every later error (an unknown symbol, a non-finite value, a kink of the
//! reference) can point into the text. The grammar is `docs/expressions.md`'s:
//!
//! ```text
//! sum     := product (("+" | "-") product)*
//! product := unary (("*" | "/") unary)*
//! unary   := "-" unary | "+" unary | power
//! power   := atom (("^" | "**") unary)?          (right-associative: 2^3^2 = 2^9)
//! atom    := number | name | name "(" sum ("," sum)* ")" | "(" sum ")"
//! ```

use super::{bad, Function, Names, Role};
use crate::error::Result;

/// How deeply parentheses, calls and powers may nest (the parser recurses once per level).
pub const MAX_NESTING: usize = 200;

/// The deepest tree accepted (a sum of 1,000 terms is 1,000 deep): every pass over a tree
/// recurses once per level.
pub const MAX_DEPTH: usize = 1000;

/// The longest expression text accepted, in characters.
pub const MAX_TEXT: usize = 100_000;

/// One node of an expression tree.
#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    /// What it computes.
    pub kind: Kind,
    /// The character (0-based) of the text where it starts.
    pub at: usize,
    /// The depth of the tree below it (1 for a leaf).
    pub depth: usize,
}

/// The kinds of [`Node`].
#[derive(Debug, Clone, PartialEq)]
pub enum Kind {
    /// A literal number.
    Number(f64),
    /// The state variable of this index.
    State(usize),
    /// The parameter of this index.
    Parameter(usize),
    /// The time `t` (only in the reference).
    Time,
    /// `-a`.
    Neg(Box<Node>),
    /// `a + b`.
    Add(Box<Node>, Box<Node>),
    /// `a - b`.
    Sub(Box<Node>, Box<Node>),
    /// `a * b`.
    Mul(Box<Node>, Box<Node>),
    /// `a / b`.
    Div(Box<Node>, Box<Node>),
    /// `a ^ n` with a literal integer `n`.
    PowInt(Box<Node>, i32),
    /// `a ^ b` otherwise.
    Pow(Box<Node>, Box<Node>),
    /// A function of its arguments.
    Call(Function, Vec<Node>),
}

impl Node {
    pub(super) fn new(kind: Kind, at: usize) -> Self {
        let below = match &kind {
            Kind::Number(_) | Kind::State(_) | Kind::Parameter(_) | Kind::Time => 0,
            Kind::Neg(a) | Kind::PowInt(a, _) => a.depth,
            Kind::Add(a, b) | Kind::Sub(a, b) | Kind::Mul(a, b) | Kind::Div(a, b) | Kind::Pow(a, b) => {
                a.depth.max(b.depth)
            }
            Kind::Call(_, arguments) => arguments.iter().map(|a| a.depth).max().unwrap_or(0),
        };
        Self { kind, at, depth: below + 1 }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Token {
    Number(f64),
    /// A name: the character range in the text.
    Name(usize, usize),
    Plus,
    Minus,
    Star,
    Slash,
    Caret,
    Open,
    Close,
    Comma,
    End,
}

/// Parses `text` (the expression called `label`) against `names`.
pub fn parse(label: &str, text: &str, names: &Names, role: Role) -> Result<Node> {
    let chars: Vec<char> = text.chars().collect();
    if chars.len() > MAX_TEXT {
        return Err(bad(
            label,
            text,
            None,
            format!("{} characters, above the engine's limit of {MAX_TEXT}: the expression is too large", chars.len()),
        ));
    }
    let tokens = tokenize(label, text, &chars)?;
    let mut parser = Parser { label, text, chars: &chars, tokens: &tokens, next: 0, names, role, depth: 0 };
    let node = parser.sum()?;
    match parser.peek() {
        (Token::End, _) => Ok(node),
        (_, at) => Err(bad(label, text, Some(at), "unexpected text after the end of the expression".into())),
    }
}

fn tokenize(label: &str, text: &str, chars: &[char]) -> Result<Vec<(Token, usize)>> {
    let mut tokens = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        let start = i;
        let token = match c {
            ' ' | '\t' | '\n' | '\r' => {
                i += 1;
                continue;
            }
            '+' => Token::Plus,
            '-' => Token::Minus,
            '*' if chars.get(i + 1) == Some(&'*') => {
                i += 1;
                Token::Caret
            }
            '*' => Token::Star,
            '/' => Token::Slash,
            '^' => Token::Caret,
            '(' => Token::Open,
            ')' => Token::Close,
            ',' => Token::Comma,
            '0'..='9' | '.' => {
                let mut end = i;
                while end < chars.len() && (chars[end].is_ascii_digit() || chars[end] == '.') {
                    end += 1;
                }
                if end < chars.len() && (chars[end] == 'e' || chars[end] == 'E') {
                    let mut exponent = end + 1;
                    if exponent < chars.len() && (chars[exponent] == '+' || chars[exponent] == '-') {
                        exponent += 1;
                    }
                    if exponent < chars.len() && chars[exponent].is_ascii_digit() {
                        end = exponent;
                        while end < chars.len() && chars[end].is_ascii_digit() {
                            end += 1;
                        }
                    }
                }
                let literal: String = chars[i..end].iter().collect();
                let value: f64 = literal
                    .parse()
                    .map_err(|_| bad(label, text, Some(start), format!("{literal:?} is not a number")))?;
                if !value.is_finite() {
                    return Err(bad(label, text, Some(start), format!("{literal:?} is not a finite number")));
                }
                i = end;
                tokens.push((Token::Number(value), start));
                continue;
            }
            c if c.is_ascii_alphabetic() || c == '_' => {
                let mut end = i;
                while end < chars.len() && (chars[end].is_ascii_alphanumeric() || chars[end] == '_') {
                    end += 1;
                }
                i = end;
                tokens.push((Token::Name(start, end), start));
                continue;
            }
            other => return Err(bad(label, text, Some(start), format!("unexpected character {other:?}"))),
        };
        tokens.push((token, start));
        i += 1;
    }
    tokens.push((Token::End, chars.len()));
    Ok(tokens)
}

struct Parser<'a> {
    label: &'a str,
    text: &'a str,
    chars: &'a [char],
    tokens: &'a [(Token, usize)],
    next: usize,
    names: &'a Names,
    role: Role,
    depth: usize,
}

impl Parser<'_> {
    fn peek(&self) -> (Token, usize) {
        self.tokens[self.next]
    }

    fn take(&mut self) -> (Token, usize) {
        let token = self.tokens[self.next];
        if token.0 != Token::End {
            self.next += 1;
        }
        token
    }

    fn error(&self, at: usize, reason: String) -> crate::error::EngineError {
        bad(self.label, self.text, Some(at), reason)
    }

    /// A new node, refused when its tree is deeper than [`MAX_DEPTH`].
    fn node(&self, kind: Kind, at: usize) -> Result<Node> {
        let node = Node::new(kind, at);
        if node.depth > MAX_DEPTH {
            return Err(self.error(
                at,
                format!(
                    "a tree deeper than the engine's limit of {MAX_DEPTH} levels (a sum or product of more than \
                     {MAX_DEPTH} terms): the expression is too large"
                ),
            ));
        }
        Ok(node)
    }

    fn nested<T>(&mut self, at: usize, inner: impl FnOnce(&mut Self) -> Result<T>) -> Result<T> {
        self.depth += 1;
        if self.depth > MAX_NESTING {
            return Err(self.error(
                at,
                format!(
                    "nested more than {MAX_NESTING} levels deep, above the engine's limit: the expression is too large"
                ),
            ));
        }
        let result = inner(self);
        self.depth -= 1;
        result
    }

    fn sum(&mut self) -> Result<Node> {
        let mut left = self.product()?;
        loop {
            let (token, at) = self.peek();
            let make: fn(Box<Node>, Box<Node>) -> Kind = match token {
                Token::Plus => Kind::Add,
                Token::Minus => Kind::Sub,
                _ => return Ok(left),
            };
            self.take();
            let right = self.product()?;
            let start = left.at.min(at);
            left = self.node(make(Box::new(left), Box::new(right)), start)?;
        }
    }

    fn product(&mut self) -> Result<Node> {
        let mut left = self.unary()?;
        loop {
            let (token, at) = self.peek();
            let make: fn(Box<Node>, Box<Node>) -> Kind = match token {
                Token::Star => Kind::Mul,
                Token::Slash => Kind::Div,
                _ => return Ok(left),
            };
            self.take();
            let right = self.unary()?;
            let start = left.at.min(at);
            left = self.node(make(Box::new(left), Box::new(right)), start)?;
        }
    }

    fn unary(&mut self) -> Result<Node> {
        match self.peek() {
            (Token::Minus, at) => {
                self.take();
                let operand = self.nested(at, |p| p.unary())?;
                self.node(Kind::Neg(Box::new(operand)), at)
            }
            (Token::Plus, at) => {
                self.take();
                self.nested(at, |p| p.unary())
            }
            _ => self.power(),
        }
    }

    fn power(&mut self) -> Result<Node> {
        let base = self.atom()?;
        let start = base.at;
        match self.peek() {
            (Token::Caret, at) => {
                self.take();
                let exponent = self.nested(at, |p| p.unary())?;
                let kind = match exponent.kind {
                    Kind::Number(n) if n.fract() == 0.0 && n.abs() <= 1024.0 => Kind::PowInt(Box::new(base), n as i32),
                    Kind::Neg(ref inner) => match inner.kind {
                        Kind::Number(n) if n.fract() == 0.0 && n.abs() <= 1024.0 => {
                            Kind::PowInt(Box::new(base), -(n as i32))
                        }
                        _ => Kind::Pow(Box::new(base), Box::new(exponent)),
                    },
                    _ => Kind::Pow(Box::new(base), Box::new(exponent)),
                };
                self.node(kind, start)
            }
            _ => Ok(base),
        }
    }

    fn atom(&mut self) -> Result<Node> {
        match self.take() {
            (Token::Number(value), at) => Ok(Node::new(Kind::Number(value), at)),
            (Token::Open, at) => {
                let inner = self.nested(at, |p| p.sum())?;
                match self.take() {
                    (Token::Close, _) => Ok(inner),
                    (_, there) => {
                        Err(self.error(there, format!("expected \")\" to close the \"(\" at character {}", at + 1)))
                    }
                }
            }
            (Token::Name(start, end), at) => {
                let name: String = self.chars[start..end].iter().collect();
                if self.peek().0 == Token::Open {
                    let function = Function::from_name(&name).ok_or_else(|| {
                        self.error(at, format!("unknown function {name:?}: allowed {}", Function::NAMES))
                    })?;
                    self.take();
                    let arguments = self.nested(at, |p| {
                        let mut arguments = vec![p.sum()?];
                        while p.peek().0 == Token::Comma {
                            p.take();
                            arguments.push(p.sum()?);
                        }
                        Ok(arguments)
                    })?;
                    match self.take() {
                        (Token::Close, _) => {}
                        (_, there) => {
                            return Err(self.error(there, format!("expected \")\" to close the call of {name}")))
                        }
                    }
                    if arguments.len() != function.arity() {
                        return Err(self.error(
                            at,
                            format!(
                                "{name} takes {} argument{}, given {}",
                                function.arity(),
                                if function.arity() == 1 { "" } else { "s" },
                                arguments.len()
                            ),
                        ));
                    }
                    return self.node(Kind::Call(function, arguments), at);
                }
                self.symbol(&name, at)
            }
            (Token::End, at) => Err(self.error(at, "the expression ends where a value is expected".into())),
            (_, at) => Err(self.error(at, "expected a number, a name, a function call or \"(\"".into())),
        }
    }

    fn symbol(&self, name: &str, at: usize) -> Result<Node> {
        if let Some(i) = self.names.states.iter().position(|s| s == name) {
            return match self.role {
                Role::Drift => Ok(Node::new(Kind::State(i), at)),
                Role::Reference => Err(self.error(
                    at,
                    format!(
                        "the reference x_d(t) cannot depend on the state {name:?}: it names t and the parameters only"
                    ),
                )),
            };
        }
        if let Some(i) = self.names.parameters.iter().position(|s| s == name) {
            return Ok(Node::new(Kind::Parameter(i), at));
        }
        match (name, self.role) {
            ("t", Role::Reference) => Ok(Node::new(Kind::Time, at)),
            ("t", Role::Drift) => Err(self.error(
                at,
                "the drift f(x) cannot depend on the time t: it names the states and the parameters only".into(),
            )),
            ("pi", _) => Ok(Node::new(Kind::Number(std::f64::consts::PI), at)),
            _ => Err(self.error(at, format!("unknown symbol {name:?}: allowed {}", self.names.allowed(self.role)))),
        }
    }
}
