//! The flat instruction tape: expressions compiled once, in post-order, into a list of [`Op`]s
//! that a small stack machine runs. A tape holds several expressions (a plant's `n` drift
//! components) one after the other, each ending in an [`Op::Output`] into its slot.
//!
//! The stack's depth is known at compile time, so the caller preallocates it
//! ([`Tape::stack_size`]) and an evaluation allocates nothing. The same tape runs on `f64`
//! ([`Tape::evaluate`], with the configured [`MathLibrary`]) and on [`Interval`]s
//! ([`Tape::evaluate_intervals`]), so the certificate's bounds are of exactly the expressions the
//! stepper evaluates.

use super::interval::Interval;
use super::parse::{Kind, Node};
use super::{bad, Function};
use crate::error::{EngineError, Result};
use crate::math::MathLibrary;

/// The most instructions one tape may hold.
pub const MAX_INSTRUCTIONS: usize = 1 << 16;

/// The deepest stack a tape may need (what an evaluation keeps on the caller's stack).
pub const MAX_STACK: usize = 64;

/// Integer powers up to this exponent are repeated multiplications (the same bits as writing
/// `x*x*x`); larger ones call `powi`.
pub const MAX_MULTIPLIED_POWER: i32 = 16;

/// One instruction of the tape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Op {
    /// Push a literal.
    Number(f64),
    /// Push the state variable of this index.
    State(u32),
    /// Push the parameter of this index.
    Parameter(u32),
    /// Push `t`.
    Time,
    /// Negate the top.
    Neg,
    /// `a + b` (`b` on top).
    Add,
    /// `a - b`.
    Sub,
    /// `a * b`.
    Mul,
    /// `a / b`.
    Div,
    /// The top to an integer power.
    PowInt(i32),
    /// `a ^ b`.
    Pow,
    /// A function of the top `arity` values.
    Call(Function),
    /// Pop the top into the output slot of this index.
    Output(u32),
}

/// Several expressions compiled into one tape.
#[derive(Debug, Clone, PartialEq)]
pub struct Tape {
    ops: Vec<Op>,
    /// For each instruction, the expression it comes from and the character it points to.
    origins: Vec<(u32, u32)>,
    /// Each expression's name and text (for errors).
    sources: Vec<(String, String)>,
    depth: usize,
}

/// Compiling `node` of expression `source` onto `tape`, tracking the stack's depth.
struct Emitter<'a> {
    tape: &'a mut Tape,
    source: u32,
    depth: usize,
}

impl Emitter<'_> {
    fn push(&mut self, op: Op, at: usize, effect: isize) {
        self.tape.ops.push(op);
        self.tape.origins.push((self.source, at as u32));
        self.depth = (self.depth as isize + effect) as usize;
        self.tape.depth = self.tape.depth.max(self.depth);
    }

    fn emit(&mut self, node: &Node) {
        let at = node.at;
        match &node.kind {
            Kind::Number(v) => self.push(Op::Number(*v), at, 1),
            Kind::State(i) => self.push(Op::State(*i as u32), at, 1),
            Kind::Parameter(i) => self.push(Op::Parameter(*i as u32), at, 1),
            Kind::Time => self.push(Op::Time, at, 1),
            Kind::Neg(a) => {
                self.emit(a);
                self.push(Op::Neg, at, 0);
            }
            Kind::Add(a, b) | Kind::Sub(a, b) | Kind::Mul(a, b) | Kind::Div(a, b) | Kind::Pow(a, b) => {
                self.emit(a);
                self.emit(b);
                let op = match &node.kind {
                    Kind::Add(..) => Op::Add,
                    Kind::Sub(..) => Op::Sub,
                    Kind::Mul(..) => Op::Mul,
                    Kind::Div(..) => Op::Div,
                    _ => Op::Pow,
                };
                self.push(op, at, -1);
            }
            Kind::PowInt(a, n) => {
                self.emit(a);
                self.push(Op::PowInt(*n), at, 0);
            }
            Kind::Call(function, arguments) => {
                for argument in arguments {
                    self.emit(argument);
                }
                self.push(Op::Call(*function), at, 1 - arguments.len() as isize);
            }
        }
    }
}

impl Tape {
    /// Compiles `expressions` (each `(name, text, tree)`) in order, expression `i` writing
    /// output slot `i`. Refuses a tape above [`MAX_INSTRUCTIONS`] or [`MAX_STACK`].
    pub fn compile(expressions: &[(String, String, Node)]) -> Result<Self> {
        let mut tape = Self { ops: Vec::new(), origins: Vec::new(), sources: Vec::new(), depth: 0 };
        for (index, (name, text, node)) in expressions.iter().enumerate() {
            tape.sources.push((name.clone(), text.clone()));
            let start = tape.ops.len();
            let mut emitter = Emitter { tape: &mut tape, source: index as u32, depth: 0 };
            emitter.emit(node);
            emitter.push(Op::Output(index as u32), node.at, -1);
            let (instructions, depth) = (tape.ops.len() - start, tape.depth);
            if tape.ops.len() > MAX_INSTRUCTIONS {
                return Err(bad(
                    name,
                    text,
                    None,
                    format!(
                        "{instructions} instructions (with the expressions before it, {}), above the engine's limit of \
                         {MAX_INSTRUCTIONS}: the expression is too large",
                        tape.ops.len()
                    ),
                ));
            }
            if depth > MAX_STACK {
                return Err(bad(
                    name,
                    text,
                    Some(node.at),
                    format!(
                        "a stack {depth} values deep, above the engine's limit of {MAX_STACK}: the expression is too \
                         large (write long sums and products without nested parentheses)"
                    ),
                ));
            }
        }
        Ok(tape)
    }

    /// The stack an evaluation needs (at most [`MAX_STACK`]).
    pub fn stack_size(&self) -> usize {
        self.depth
    }

    /// The number of instructions.
    pub fn len(&self) -> usize {
        self.ops.len()
    }

    /// Whether the tape holds no expression.
    pub fn is_empty(&self) -> bool {
        self.ops.is_empty()
    }

    /// The number of expressions (output slots).
    pub fn outputs(&self) -> usize {
        self.sources.len()
    }

    /// Evaluates every expression at the state `x`, parameters `p` and time `t` into `out`,
    /// with `stack` (at least [`Tape::stack_size`] long) as scratch. Allocates nothing.
    #[inline]
    pub fn evaluate(&self, math: MathLibrary, x: &[f64], p: &[f64], t: f64, stack: &mut [f64], out: &mut [f64]) {
        self.run::<false>(math, x, p, t, stack, out, 0);
    }

    /// The stack machine; with `CHECK`, it stops at the first instruction at or after `from`
    /// whose result is not finite and returns its index.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn run<const CHECK: bool>(
        &self,
        math: MathLibrary,
        x: &[f64],
        p: &[f64],
        t: f64,
        stack: &mut [f64],
        out: &mut [f64],
        from: usize,
    ) -> Option<usize> {
        let stack = &mut stack[..self.depth];
        let mut top = 0usize;
        for (index, op) in self.ops.iter().enumerate() {
            match *op {
                Op::Number(v) => {
                    stack[top] = v;
                    top += 1;
                }
                Op::State(i) => {
                    stack[top] = x[i as usize];
                    top += 1;
                }
                Op::Parameter(i) => {
                    stack[top] = p[i as usize];
                    top += 1;
                }
                Op::Time => {
                    stack[top] = t;
                    top += 1;
                }
                Op::Neg => stack[top - 1] = -stack[top - 1],
                Op::Add => {
                    top -= 1;
                    stack[top - 1] += stack[top];
                }
                Op::Sub => {
                    top -= 1;
                    stack[top - 1] -= stack[top];
                }
                Op::Mul => {
                    top -= 1;
                    stack[top - 1] *= stack[top];
                }
                Op::Div => {
                    top -= 1;
                    stack[top - 1] /= stack[top];
                }
                Op::PowInt(n) => stack[top - 1] = power(stack[top - 1], n),
                Op::Pow => {
                    top -= 1;
                    stack[top - 1] = math.pow(stack[top - 1], stack[top]);
                }
                Op::Call(function) => {
                    let arity = function.arity();
                    top -= arity - 1;
                    stack[top - 1] = function.apply(math, &stack[top - 1..top - 1 + arity]);
                }
                Op::Output(i) => {
                    top -= 1;
                    out[i as usize] = stack[top];
                    continue;
                }
            }
            if CHECK && index >= from && !stack[top - 1].is_finite() {
                return Some(index);
            }
        }
        None
    }

    /// Evaluates into `out` and checks every output is finite; otherwise the error names the
    /// expression and the character of the first operation whose result was not finite.
    /// `what` says where it was evaluated (`"at x0"`, `"at t = 0"`).
    pub fn evaluate_checked(
        &self,
        math: MathLibrary,
        x: &[f64],
        p: &[f64],
        t: f64,
        what: &str,
        out: &mut [f64],
    ) -> Result<()> {
        let mut stack = vec![0.0; self.depth];
        self.evaluate(math, x, p, t, &mut stack, out);
        let Some(slot) = out.iter().position(|v| !v.is_finite()) else {
            return Ok(());
        };
        let value = out[slot];
        let mut scratch = vec![0.0; out.len()];
        // The first non-finite intermediate result of that expression (an earlier one may
        // have been finite again after, say, exp(-inf) = 0).
        let mut culprit = None;
        let mut first = 0;
        while let Some(found) = self.run::<true>(math, x, p, t, &mut stack, &mut scratch, first) {
            if self.origins[found].0 as usize == slot {
                culprit = Some(found);
                break;
            }
            first = found + 1;
        }
        let (name, text) = &self.sources[slot];
        let (at, reason) = match culprit {
            Some(index) => (
                Some(self.origins[index].1 as usize),
                format!("not finite {what} ({}), from here", crate::error::Readable(value)),
            ),
            None => (None, format!("not finite {what} ({})", crate::error::Readable(value))),
        };
        Err(bad(name, text, at, reason))
    }

    /// Evaluates every expression over the box `x` (one interval per state), the parameters
    /// `p` (points) and the time interval `t` into `out`: each output interval holds every
    /// value [`Tape::evaluate`] gives inside the box, with either math library.
    pub fn evaluate_intervals(
        &self,
        x: &[Interval],
        p: &[f64],
        t: Interval,
        stack: &mut Vec<Interval>,
        out: &mut [Interval],
    ) {
        stack.clear();
        for op in &self.ops {
            let value = match *op {
                Op::Number(v) => Interval::point(v),
                Op::State(i) => x[i as usize],
                Op::Parameter(i) => Interval::point(p[i as usize]),
                Op::Time => t,
                Op::Neg => stack.pop().expect("an operand").negated(),
                Op::Add | Op::Sub | Op::Mul | Op::Div | Op::Pow => {
                    let b = stack.pop().expect("an operand");
                    let a = stack.pop().expect("an operand");
                    match *op {
                        Op::Add => a.plus(b),
                        Op::Sub => a.minus(b),
                        Op::Mul => a.times(b),
                        Op::Div => a.over(b),
                        _ => a.pow(b),
                    }
                }
                Op::PowInt(n) => stack.pop().expect("an operand").powi(n),
                Op::Call(function) => {
                    let first = stack.len() - function.arity();
                    let value = function.apply_intervals(&stack[first..]);
                    stack.truncate(first);
                    value
                }
                Op::Output(i) => {
                    out[i as usize] = stack.pop().expect("an operand");
                    continue;
                }
            };
            stack.push(value);
        }
    }

    /// The error for expression `slot` at instruction-free position `at` (for checks made
    /// outside the tape, such as a reference's kink).
    pub fn error(&self, slot: usize, at: Option<usize>, reason: String) -> EngineError {
        let (name, text) = &self.sources[slot];
        bad(name, text, at, reason)
    }
}

/// `v^n` as written out: `n - 1` multiplications left to right for `|n| <= 16` (the same bits
/// as `v*v*...*v`), `1 / v^|n|` for negative `n`, `powi` beyond.
#[inline(always)]
pub fn power(v: f64, n: i32) -> f64 {
    let m = n.unsigned_abs() as i32;
    let positive = if m == 0 {
        1.0
    } else if m <= MAX_MULTIPLIED_POWER {
        let mut r = v;
        for _ in 1..m {
            r *= v;
        }
        r
    } else {
        v.powi(m)
    };
    if n < 0 {
        1.0 / positive
    } else {
        positive
    }
}

/// A compiled expression's value, for tests and the plant: compiles one tree into a tape.
pub fn compile_one(name: &str, text: &str, node: Node) -> Result<Tape> {
    Tape::compile(&[(name.to_owned(), text.to_owned(), node)])
}
