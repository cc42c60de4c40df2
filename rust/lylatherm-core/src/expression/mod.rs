//! The expression language of a plant declared without Rust (`docs/expressions.md`): a drift
//! `f(x)` and a reference `x_d(t)` written as text, over named states, named parameters and `t`.
//!
//! - [`parse`]: text to a tree whose nodes know their place in the text;
//! - [`tape`]: the tree compiled once into a flat instruction tape, evaluated by a small stack
//!   machine into buffers the caller preallocates, with the configured [`MathLibrary`] for
//!   every transcendental function: the oracle, and where a non-finite value is located;
//! - [`program`]: the same expressions compiled into a register program with common
//!   subexpressions shared and literals folded, the same bits as the tape: what the stepper
//!   runs (no allocation in the inner step);
//! - [`derivative`]: `x_d'(t)` derived symbolically from `x_d(t)`;
//! - [`interval`]: the same tape over intervals, for the certificate's bounds `|f| <= f_bar` on
//!   the state ball and `|x_d|`, `|x_d'|` over `[0, t_f]`.
//!
//! [`System::compile`] does all of it from a [`Declaration`] and refuses bad input with
//! [`EngineError::BadExpression`] (naming the expression and the character),
//! [`EngineError::ParameterOutOfRange`] or [`EngineError::WrongLength`].

pub mod derivative;
pub mod interval;
pub mod parse;
pub mod program;
pub mod tape;

use crate::error::{check_finite, EngineError, Readable, Result};
use crate::math::MathLibrary;
use interval::Interval;
use program::Program;
use tape::{Tape, MAX_STACK};

/// The functions of the language. The last three are the slopes of `abs`, `min` and `max`,
/// which only [`derivative`] writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Function {
    /// `sqrt(u)`.
    Sqrt,
    /// `exp(u)`.
    Exp,
    /// `log(u)`, the natural logarithm.
    Log,
    /// `sin(u)`.
    Sin,
    /// `cos(u)`.
    Cos,
    /// `tan(u)`.
    Tan,
    /// `tanh(u)`.
    Tanh,
    /// `abs(u)`.
    Abs,
    /// `min(a, b)`.
    Min,
    /// `max(a, b)`.
    Max,
    /// The slope of `|u|`: `(u, u')`.
    AbsSlope,
    /// The slope of `min(a, b)`: `(a, b, a', b')`.
    MinSlope,
    /// The slope of `max(a, b)`: `(a, b, a', b')`.
    MaxSlope,
}

/// `a` if `take_a`, `b` if `take_b`, and at a tie `a` when the two agree, NaN when not.
#[inline(always)]
fn select(take_a: bool, take_b: bool, a: f64, b: f64) -> f64 {
    if take_a {
        a
    } else if take_b || a == b {
        b
    } else {
        f64::NAN
    }
}

impl Function {
    /// The names a user writes, for error messages.
    pub const NAMES: &'static str = "sqrt, exp, log (or ln), sin, cos, tan, tanh, abs, min, max";

    /// The function a user's name denotes (SymPy's `Abs`, `Min`, `Max` and `ln` too).
    pub fn from_name(name: &str) -> Option<Self> {
        Some(match name {
            "sqrt" => Self::Sqrt,
            "exp" => Self::Exp,
            "log" | "ln" => Self::Log,
            "sin" => Self::Sin,
            "cos" => Self::Cos,
            "tan" => Self::Tan,
            "tanh" => Self::Tanh,
            "abs" | "Abs" => Self::Abs,
            "min" | "Min" => Self::Min,
            "max" | "Max" => Self::Max,
            _ => return None,
        })
    }

    /// How many arguments it takes.
    pub fn arity(self) -> usize {
        match self {
            Self::Min | Self::Max | Self::AbsSlope => 2,
            Self::MinSlope | Self::MaxSlope => 4,
            _ => 1,
        }
    }

    /// Its value at `a` (of length [`Function::arity`]). `min` and `max` of a NaN are NaN.
    #[inline(always)]
    pub fn apply(self, math: MathLibrary, a: &[f64]) -> f64 {
        match self {
            Self::Sqrt => a[0].sqrt(),
            Self::Exp => math.exp(a[0]),
            Self::Log => math.ln(a[0]),
            Self::Sin => math.sin(a[0]),
            Self::Cos => math.cos(a[0]),
            Self::Tan => math.tan(a[0]),
            Self::Tanh => math.tanh(a[0]),
            Self::Abs => a[0].abs(),
            Self::Min => select(a[0] < a[1], a[1] < a[0], a[0], a[1]),
            Self::Max => select(a[0] > a[1], a[1] > a[0], a[0], a[1]),
            Self::AbsSlope => select(a[0] > 0.0, a[0] < 0.0, a[1], -a[1]),
            Self::MinSlope => select(a[0] < a[1], a[1] < a[0], a[2], a[3]),
            Self::MaxSlope => select(a[0] > a[1], a[1] > a[0], a[2], a[3]),
        }
    }

    /// Its interval over the intervals `a`.
    pub fn apply_intervals(self, a: &[Interval]) -> Interval {
        match self {
            Self::Sqrt => a[0].sqrt(),
            Self::Exp => a[0].exp(),
            Self::Log => a[0].ln(),
            Self::Sin => a[0].sin(),
            Self::Cos => a[0].cos(),
            Self::Tan => a[0].tan(),
            Self::Tanh => a[0].tanh(),
            Self::Abs => a[0].abs(),
            Self::Min => a[0].min(a[1]),
            Self::Max => a[0].max(a[1]),
            Self::AbsSlope => Interval::abs_slope(a[0], a[1]),
            Self::MinSlope => Interval::select_slope(true, a[0], a[1], a[2], a[3]),
            Self::MaxSlope => Interval::select_slope(false, a[0], a[1], a[2], a[3]),
        }
    }
}

/// Which expression is parsed: the drift names states and parameters, the reference `t` and
/// parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// A component of `f(x)`.
    Drift,
    /// A component of `x_d(t)`.
    Reference,
}

/// The names an expression may use.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Names {
    /// The states, in order.
    pub states: Vec<String>,
    /// The parameters, in order.
    pub parameters: Vec<String>,
}

impl Names {
    /// The names allowed in an expression of `role`, for error messages.
    pub fn allowed(&self, role: Role) -> String {
        let mut names: Vec<&str> = match role {
            Role::Drift => self.states.iter().map(String::as_str).collect(),
            Role::Reference => vec!["t"],
        };
        names.extend(self.parameters.iter().map(String::as_str));
        names.push("pi");
        names.join(", ")
    }
}

/// The error of expression `name` (whose text is `text`) at character `at`.
pub(crate) fn bad(name: &str, text: &str, at: Option<usize>, reason: String) -> EngineError {
    EngineError::BadExpression { expression: name.to_owned(), text: text.to_owned(), position: at, reason }
}

/// A named parameter: its default and the closed range it may be set in.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Parameter {
    /// The name the expressions use.
    pub name: String,
    /// Its value when none is set.
    pub default: f64,
    /// The smallest value allowed (may be `-inf`).
    pub low: f64,
    /// The largest value allowed (may be `inf`).
    pub high: f64,
}

/// A plant and its reference as the user writes them: what [`System::compile`] compiles and
/// what a plant declared as expressions serialises as.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Declaration {
    /// The states' names, in order (their number is the dimension `n`).
    pub states: Vec<String>,
    /// The parameters.
    pub parameters: Vec<Parameter>,
    /// `f(x)`, one expression per state.
    pub drift: Vec<String>,
    /// `x_d(t)`, one expression per state.
    pub reference: Vec<String>,
    /// The default initial state.
    pub x0: Vec<f64>,
}

/// The largest dimension a declared plant may have.
pub const MAX_DIMENSION: usize = 1024;

/// Words a state or parameter may not be called.
const RESERVED: &[&str] =
    &["t", "pi", "sqrt", "exp", "log", "ln", "sin", "cos", "tan", "tanh", "abs", "Abs", "min", "Min", "max", "Max"];

/// How many interval evaluations [`System::drift_bound`] spends refining its bound.
pub const DRIFT_BOUND_BOXES: usize = 1024;

/// The widest piece of `[0, t_end]` that [`System::reference_bounds`] evaluates as one interval.
pub const REFERENCE_PIECE: f64 = 0.01;

/// A [`Declaration`] compiled: the drift's tape, the reference's and its derivative's, and
/// the stepper's programs (`None` for one too large for [`program::MAX_REGISTERS`], whose
/// tapes run instead).
#[derive(Debug, Clone, PartialEq)]
pub struct System {
    declaration: Declaration,
    drift: Tape,
    position: Tape,
    velocity: Tape,
    /// `f(x)`.
    drift_program: Option<Program>,
    /// `x_d(t)`.
    position_program: Option<Program>,
    /// `x_d(t)` into slots `0..n` and `x_d'(t)` into `n..2n`, in one pass.
    reference_program: Option<Program>,
}

fn check_name(kind: &'static str, name: &str, seen: &mut Vec<String>) -> Result<()> {
    let mut chars = name.chars();
    let valid = chars.next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_');
    if !valid {
        return Err(EngineError::UnknownName {
            field: kind,
            value: name.to_owned(),
            allowed: "a name of letters, digits and _, starting with a letter or _".into(),
        });
    }
    if RESERVED.contains(&name) {
        return Err(EngineError::UnknownName {
            field: kind,
            value: name.to_owned(),
            allowed: format!("any name but {}", RESERVED.join(", ")).into(),
        });
    }
    if seen.iter().any(|s| s == name) {
        return Err(EngineError::UnknownName {
            field: kind,
            value: name.to_owned(),
            allowed: "a name not already given to a state or parameter".into(),
        });
    }
    seen.push(name.to_owned());
    Ok(())
}

/// `sqrt(sum |v_i|^2)` over the intervals' magnitudes, rounded up.
fn norm_bound(values: &[Interval]) -> f64 {
    let sum: f64 = values.iter().map(|v| v.magnitude() * v.magnitude()).sum();
    (sum.sqrt() * (1.0 + 4.0 * f64::EPSILON)).next_up()
}

/// A box of the state space with its bound, ordered by the bound.
struct Scored(f64, Vec<Interval>);

impl PartialEq for Scored {
    fn eq(&self, other: &Self) -> bool {
        self.0.total_cmp(&other.0).is_eq()
    }
}
impl Eq for Scored {}
impl PartialOrd for Scored {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Scored {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}

impl System {
    /// Checks and compiles `declaration`: names, counts, parameter ranges, every expression
    /// parsed and compiled, the reference differentiated, and the drift at `x0` and the
    /// reference and its derivative at `t = 0` finite with the default parameters (with the
    /// system math library; [`System::check_start`] checks again for another).
    pub fn compile(declaration: Declaration) -> Result<Self> {
        let n = declaration.states.len();
        if n == 0 || n > MAX_DIMENSION {
            return Err(EngineError::CountOutOfRange {
                field: "states",
                value: n,
                allowed: format!("[1, {MAX_DIMENSION}] names"),
            });
        }
        let mut seen = Vec::new();
        for state in &declaration.states {
            check_name("state name", state, &mut seen)?;
        }
        for parameter in &declaration.parameters {
            check_name("parameter name", &parameter.name, &mut seen)?;
        }
        for (field, count) in [("drift", declaration.drift.len()), ("reference", declaration.reference.len())] {
            if count != n {
                return Err(EngineError::WrongLength { field, expected: n, got: count });
            }
        }
        crate::error::check_length("x0", &declaration.x0, n)?;
        check_finite("x0", &declaration.x0)?;
        for p in &declaration.parameters {
            if p.low.is_nan() || p.high.is_nan() || p.low > p.high {
                return Err(EngineError::ParameterOutOfRange {
                    parameter: p.name.clone(),
                    value: p.default,
                    allowed: format!(
                        "a range [low, high] with low <= high, given [{}, {}]",
                        Readable(p.low),
                        Readable(p.high)
                    ),
                });
            }
        }
        let names = Names {
            states: declaration.states.clone(),
            parameters: declaration.parameters.iter().map(|p| p.name.clone()).collect(),
        };
        let mut drift = Vec::with_capacity(n);
        let mut position = Vec::with_capacity(n);
        let mut velocity = Vec::with_capacity(n);
        for (i, state) in declaration.states.iter().enumerate() {
            let name = format!("drift of {state}");
            let text = &declaration.drift[i];
            drift.push((name.clone(), text.clone(), parse::parse(&name, text, &names, Role::Drift)?));
        }
        for (i, state) in declaration.states.iter().enumerate() {
            let name = format!("reference of {state}");
            let text = &declaration.reference[i];
            let node = parse::parse(&name, text, &names, Role::Reference)?;
            velocity.push((format!("derivative of the {name}"), text.clone(), derivative::time_derivative(&node)));
            position.push((name, text.clone(), node));
        }
        let nodes = |expressions: &[(String, String, parse::Node)]| -> Vec<parse::Node> {
            expressions.iter().map(|e| e.2.clone()).collect()
        };
        let (drift_nodes, position_nodes, velocity_nodes) = (nodes(&drift), nodes(&position), nodes(&velocity));
        let both: Vec<&parse::Node> = position_nodes.iter().chain(&velocity_nodes).collect();
        let system = Self {
            drift: Tape::compile(&drift)?,
            position: Tape::compile(&position)?,
            velocity: Tape::compile(&velocity)?,
            drift_program: Program::compile(&drift_nodes.iter().collect::<Vec<_>>(), n),
            position_program: Program::compile(&position_nodes.iter().collect::<Vec<_>>(), 1),
            reference_program: Program::compile(&both, 1),
            declaration,
        };
        let defaults = system.defaults();
        system.check_parameters(&defaults)?;
        system.check_start(MathLibrary::System, &defaults, &system.declaration.x0)?;
        Ok(system)
    }

    /// What it was compiled from.
    pub fn declaration(&self) -> &Declaration {
        &self.declaration
    }

    /// The dimension `n`.
    pub fn dimension(&self) -> usize {
        self.declaration.states.len()
    }

    /// The parameters' defaults, in order.
    pub fn defaults(&self) -> Vec<f64> {
        self.declaration.parameters.iter().map(|p| p.default).collect()
    }

    /// The index of the parameter `name`.
    pub fn parameter_index(&self, name: &str) -> Option<usize> {
        self.declaration.parameters.iter().position(|p| p.name == name)
    }

    /// The stack every evaluation of this system fits in.
    pub fn stack_size(&self) -> usize {
        self.drift.stack_size().max(self.position.stack_size()).max(self.velocity.stack_size())
    }

    /// The three tapes: drift, reference, reference's derivative.
    pub fn tapes(&self) -> [&Tape; 3] {
        [&self.drift, &self.position, &self.velocity]
    }

    /// Checks that `values` has one value per parameter, each inside its range.
    pub fn check_parameters(&self, values: &[f64]) -> Result<()> {
        crate::error::check_length("parameters", values, self.declaration.parameters.len())?;
        for (p, &value) in self.declaration.parameters.iter().zip(values) {
            if !(value.is_finite() && value >= p.low && value <= p.high) {
                return Err(EngineError::ParameterOutOfRange {
                    parameter: p.name.clone(),
                    value,
                    allowed: format!("[{}, {}]", Readable(p.low), Readable(p.high)),
                });
            }
        }
        Ok(())
    }

    /// Checks that `f(x0)`, `x_d(0)` and `x_d'(0)` are finite with `math` and `values`.
    pub fn check_start(&self, math: MathLibrary, values: &[f64], x0: &[f64]) -> Result<()> {
        let mut out = vec![0.0; self.dimension()];
        self.drift.evaluate_checked(math, x0, values, 0.0, "at x0", &mut out)?;
        self.check_reference_at(math, values, 0.0)
    }

    /// Checks that `x_d(t)` and `x_d'(t)` are finite: a NaN or infinite derivative where `x_d`
    /// is finite is a reference not differentiable at `t`.
    pub fn check_reference_at(&self, math: MathLibrary, values: &[f64], t: f64) -> Result<()> {
        let mut out = vec![0.0; self.dimension()];
        self.position.evaluate_checked(math, &[], values, t, &format!("at t = {}", Readable(t)), &mut out)?;
        self.velocity.evaluate_checked(
            math,
            &[],
            values,
            t,
            &format!("at t = {}: x_d is not differentiable there", Readable(t)),
            &mut out,
        )
    }

    /// The stepper's programs: drift, reference, reference and derivative together (`None`
    /// where the tape runs instead).
    pub fn programs(&self) -> [Option<&Program>; 3] {
        [self.drift_program.as_ref(), self.position_program.as_ref(), self.reference_program.as_ref()]
    }

    /// `f(x)` into `out`, as the stepper evaluates it: the drift's program (its tape when it
    /// has none). Allocates nothing.
    #[inline]
    pub fn drift(&self, math: MathLibrary, x: &[f64], values: &[f64], out: &mut [f64]) {
        match &self.drift_program {
            Some(program) => program.evaluate(math, x, values, |i, v| out[i] = v),
            None => self.drift.evaluate(math, x, values, 0.0, &mut [0.0; MAX_STACK], out),
        }
    }

    /// `x_d(t)` into `out`, as the stepper evaluates it.
    #[inline]
    pub fn position(&self, math: MathLibrary, t: f64, values: &[f64], out: &mut [f64]) {
        match &self.position_program {
            Some(program) => program.evaluate(math, &[t], values, |i, v| out[i] = v),
            None => self.position.evaluate(math, &[], values, t, &mut [0.0; MAX_STACK], out),
        }
    }

    /// `x_d(t)` into `position` and `x_d'(t)` into `velocity`, in one pass of the reference's
    /// program (its two tapes when it has none).
    #[inline]
    pub fn reference(&self, math: MathLibrary, t: f64, values: &[f64], position: &mut [f64], velocity: &mut [f64]) {
        match &self.reference_program {
            Some(program) => {
                let n = position.len();
                program.evaluate(math, &[t], values, |i, v| if i < n { position[i] = v } else { velocity[i - n] = v })
            }
            None => {
                let stack = &mut [0.0; MAX_STACK];
                self.position.evaluate(math, &[], values, t, stack, position);
                self.velocity.evaluate(math, &[], values, t, stack, velocity);
            }
        }
    }

    /// `f(x)` into `out` by the drift's tape, with `stack` (at least [`System::stack_size`]
    /// long) as scratch.
    #[inline]
    pub fn drift_into(&self, math: MathLibrary, x: &[f64], values: &[f64], stack: &mut [f64], out: &mut [f64]) {
        self.drift.evaluate(math, x, values, 0.0, stack, out);
    }

    /// `x_d(t)` into `out` by the reference's tape.
    #[inline]
    pub fn position_into(&self, math: MathLibrary, t: f64, values: &[f64], stack: &mut [f64], out: &mut [f64]) {
        self.position.evaluate(math, &[], values, t, stack, out);
    }

    /// `x_d'(t)` into `out` by the derivative's tape.
    #[inline]
    pub fn velocity_into(&self, math: MathLibrary, t: f64, values: &[f64], stack: &mut [f64], out: &mut [f64]) {
        self.velocity.evaluate(math, &[], values, t, stack, out);
    }

    /// A bound of `|f(x)|` over the ball `|x| <= radius`, sound for either math library: the
    /// drift's interval over the box `[-radius, radius]^n`, refined by splitting the box with
    /// the largest bound ([`DRIFT_BOUND_BOXES`] evaluations) and dropping boxes outside the
    /// ball. Infinite when the drift is unbounded there (a division by a state, ...), or when
    /// splitting did not remove an overestimate that overflows.
    pub fn drift_bound(&self, values: &[f64], radius: f64) -> f64 {
        let n = self.dimension();
        let mut stack = Vec::with_capacity(self.drift.stack_size());
        let mut out = vec![Interval::point(0.0); n];
        let score = |b: &[Interval], stack: &mut Vec<Interval>, out: &mut [Interval]| {
            self.drift.evaluate_intervals(b, values, Interval::point(0.0), stack, out);
            norm_bound(out)
        };
        let root = vec![Interval::new(-radius, radius); n];
        let mut heap = std::collections::BinaryHeap::new();
        heap.push(Scored(score(&root, &mut stack, &mut out), root));
        for _ in 0..DRIFT_BOUND_BOXES / 2 {
            // The box with the largest bound (an infinite one first: the dependency problem of
            // `(-b x) x` over a box holding 0 is gone once the box is split there).
            let Some(Scored(_, b)) = heap.pop() else { break };
            let widest = (0..n).max_by(|&i, &j| (b[i].hi - b[i].lo).total_cmp(&(b[j].hi - b[j].lo))).unwrap_or(0);
            let middle = 0.5 * (b[widest].lo + b[widest].hi);
            for half in [Interval::new(b[widest].lo, middle), Interval::new(middle, b[widest].hi)] {
                let mut part = b.clone();
                part[widest] = half;
                let nearest: f64 = part.iter().map(|v| v.mignitude() * v.mignitude()).sum::<f64>().sqrt();
                if nearest > radius {
                    continue;
                }
                heap.push(Scored(score(&part, &mut stack, &mut out), part));
            }
        }
        heap.peek().map_or(0.0, |top| top.0)
    }

    /// Bounds of `|x_d(t)|` and `|x_d'(t)|` over `t` in `[0, t_end]`, sound for either math
    /// library: the reference's and its derivative's intervals over pieces of at most
    /// [`REFERENCE_PIECE`]. An unbounded piece (a pole, or a kink whose slopes the interval
    /// cannot bound) is an error naming the expression and the piece.
    pub fn reference_bounds(&self, values: &[f64], t_end: f64) -> Result<(f64, f64)> {
        let n = self.dimension();
        let pieces = ((t_end / REFERENCE_PIECE).ceil() as usize).clamp(16, 1 << 20);
        let width = t_end / pieces as f64;
        let mut stack = Vec::new();
        let mut out = vec![Interval::point(0.0); n];
        let mut bounds = (0.0f64, 0.0f64);
        for k in 0..pieces {
            let lo = k as f64 * width;
            let hi = if k + 1 == pieces { t_end } else { (k + 1) as f64 * width };
            let time = Interval::new(lo, hi);
            for (tape, bound) in [(&self.position, &mut bounds.0), (&self.velocity, &mut bounds.1)] {
                tape.evaluate_intervals(&[], values, time, &mut stack, &mut out);
                if let Some(slot) = out.iter().position(|v| !v.magnitude().is_finite()) {
                    return Err(tape.error(
                        slot,
                        None,
                        format!(
                            "no finite bound over t in [{}, {}]: unbounded or not differentiable there",
                            Readable(lo),
                            Readable(hi)
                        ),
                    ));
                }
                *bound = bound.max(norm_bound(&out));
            }
        }
        Ok(bounds)
    }
}

#[cfg(test)]
pub(crate) mod tests;
