//! The one error type of the engine.
//!
//! Every variant names the offending field so that a caller (or the Python binding, which maps
//! each variant to an exception class) can say exactly what was wrong and what is allowed.

use thiserror::Error;

/// Everything the engine can refuse. No variant is ever produced after state has changed: each
/// check runs before the call it guards touches the simulation.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum EngineError {
    /// A scalar is outside its allowed range (this includes NaN and infinities).
    #[error("{field} = {} is out of range: allowed {allowed}", Readable(*value))]
    OutOfRange {
        /// Name of the configuration field or action component.
        field: &'static str,
        /// The value that was given.
        value: f64,
        /// Human-readable allowed range, for example `(0, inf)`.
        allowed: String,
    },
    /// An integer (a size, a count, a stride) is outside its allowed range.
    #[error("{field} = {value} is out of range: allowed {allowed}")]
    CountOutOfRange {
        /// Name of the field.
        field: &'static str,
        /// The value that was given.
        value: usize,
        /// Human-readable allowed range.
        allowed: String,
    },
    /// An array has the wrong number of elements.
    #[error("{field} has length {got}, expected {expected}")]
    WrongLength {
        /// Name of the array.
        field: &'static str,
        /// Required number of elements.
        expected: usize,
        /// Number of elements given.
        got: usize,
    },
    /// An array holds a NaN or an infinity.
    #[error("{field}[{index}] = {} is not finite", Readable(*value))]
    NotFinite {
        /// Name of the array.
        field: &'static str,
        /// Flat index of the first offending element.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// Initial weights outside the ball the projection keeps them in (Lemma 1 needs
    /// `theta(0)` in `Pi_eps`).
    #[error("initial_weights has norm {}, outside the projection ball: allowed at most {}", Readable(*norm), Readable(*limit))]
    WeightsOutsideBall {
        /// Euclidean norm of the given weights.
        norm: f64,
        /// `sqrt(theta_bar^2 + eps)`.
        limit: f64,
    },
    /// A snapshot (see [`crate::simulation::Simulation::to_snapshot`]) that cannot be restored.
    #[error("state is not a valid snapshot: {reason}")]
    BadSnapshot {
        /// What is wrong with it.
        reason: String,
    },
    /// A name (preset, activation, projection, feed-forward, ...) that the engine does not know.
    #[error("unknown {field} {value:?}: allowed {allowed}")]
    UnknownName {
        /// What kind of name it was.
        field: &'static str,
        /// The name given.
        value: String,
        /// The accepted names.
        allowed: std::borrow::Cow<'static, str>,
    },
    /// A value of the wrong type (a name where a number belongs, ...).
    #[error("{field} has the wrong type: expected {expected}, got {got}")]
    WrongType {
        /// Name of the field.
        field: &'static str,
        /// The Python type the field takes.
        expected: &'static str,
        /// The Python type that was given.
        got: &'static str,
    },
    /// A field that does not apply to this configuration (a parameter of another plant).
    #[error("{field} applies to plant {applies_to:?}, but this configuration's plant is {configured:?}: set plant = {applies_to:?}, or leave {field} out")]
    Inapplicable {
        /// Name of the field.
        field: &'static str,
        /// The plant it belongs to.
        applies_to: &'static str,
        /// The configured plant.
        configured: &'static str,
    },
    /// An expression of a plant declared as expressions that the engine cannot use: an unknown
    /// symbol, a syntax error, a non-finite value where it is evaluated, a reference not
    /// differentiable there, or an expression too large for the engine.
    #[error("{expression} = {text:?}: {reason}{}", Place(*position, text))]
    BadExpression {
        /// Which expression (`drift of x3`, `reference of x1`, ...).
        expression: String,
        /// Its text.
        text: String,
        /// The character (0-based) the problem is at, when it is at one place.
        position: Option<usize>,
        /// What is wrong.
        reason: String,
    },
    /// A parameter of a plant declared as expressions set outside its declared range.
    #[error("parameter {parameter} = {} is out of range: allowed {allowed}", Readable(*value))]
    ParameterOutOfRange {
        /// The parameter's name.
        parameter: String,
        /// The value that was given.
        value: f64,
        /// Its declared range.
        allowed: String,
    },
    /// The call was interrupted (Ctrl-C): the run stopped between two steps.
    #[error("interrupted")]
    Interrupted,
    /// A request that would need more memory than the configured limit.
    #[error("{what} needs {} of memory: above the limit of {} (raise it with lylatherm_env.set_memory_limit)", Bytes(*bytes), Bytes(*limit))]
    TooLarge {
        /// What was asked for.
        what: String,
        /// The estimated size in bytes.
        bytes: f64,
        /// The limit in bytes.
        limit: f64,
    },
    /// The simulation has diverged or reached its final time and cannot advance further.
    #[error("the run cannot advance: {reason}; reset it first")]
    RunFinished {
        /// Why: `diverged at step ...` or `reached t_f`.
        reason: String,
    },
}

impl EngineError {
    /// The error as a [`EngineError::BadSnapshot`] (what restoring a snapshot reports, whatever
    /// part of it failed its check).
    pub fn into_bad_snapshot(self) -> Self {
        match self {
            Self::BadSnapshot { .. } => self,
            other => Self::BadSnapshot { reason: other.to_string() },
        }
    }
}

/// A number as a person reads it: plain decimals between `1e-4` and `1e6`, scientific notation
/// outside (Rust's `{}` would print `1e300` with 301 digits).
#[derive(Debug, Clone, Copy)]
pub struct Readable(pub f64);

impl std::fmt::Display for Readable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let v = self.0;
        if v.is_finite() && v != 0.0 && !(1e-4..1e6).contains(&v.abs()) {
            let short = format!("{v:e}");
            if short.len() > 12 {
                write!(f, "{v:.6e}")
            } else {
                write!(f, "{short}")
            }
        } else {
            write!(f, "{v}")
        }
    }
}

/// Where in an expression's text a problem is: ` at character 12 ("x9 + 1")`, 1-based.
#[derive(Debug, Clone, Copy)]
pub struct Place<'a>(pub Option<usize>, pub &'a str);

impl std::fmt::Display for Place<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.0 {
            None => Ok(()),
            Some(at) => {
                let here: String = self.1.chars().skip(at).take(16).collect();
                let more = if self.1.chars().count() > at + 16 { "..." } else { "" };
                write!(f, " at character {} ({here:?}{more})", at + 1)
            }
        }
    }
}

/// A size in bytes as a person reads it (`4.0 GiB`).
#[derive(Debug, Clone, Copy)]
pub struct Bytes(pub f64);

impl std::fmt::Display for Bytes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let units = ["bytes", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
        let mut value = self.0;
        let mut unit = 0;
        while value >= 1024.0 && unit + 1 < units.len() {
            value /= 1024.0;
            unit += 1;
        }
        if unit == 0 {
            write!(f, "{value:.0} bytes")
        } else {
            write!(f, "{value:.1} {}", units[unit])
        }
    }
}

/// The memory limit of a request when its caller gives none: 4 GiB.
pub const DEFAULT_MEMORY_LIMIT: usize = 4 << 30;

/// Checks that `bytes` fit `limit`, naming `what` otherwise.
pub fn check_memory(what: impl FnOnce() -> String, bytes: f64, limit: usize) -> Result<()> {
    if bytes <= limit as f64 {
        Ok(())
    } else {
        Err(EngineError::TooLarge { what: what(), bytes, limit: limit as f64 })
    }
}

/// Result alias of the engine.
pub type Result<T> = std::result::Result<T, EngineError>;

/// Checks that `value` is finite and inside `[lo, hi]` (either side may be infinite).
pub(crate) fn check_range(field: &'static str, value: f64, lo: f64, hi: f64) -> Result<()> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(())
    } else {
        Err(EngineError::OutOfRange { field, value, allowed: format!("[{}, {}]", Readable(lo), Readable(hi)) })
    }
}

/// Checks that `value` is finite and strictly positive, and at most `hi`.
pub(crate) fn check_positive(field: &'static str, value: f64, hi: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 && value <= hi {
        Ok(())
    } else {
        Err(EngineError::OutOfRange { field, value, allowed: format!("(0, {}]", Readable(hi)) })
    }
}

/// Checks that `value` is finite and strictly positive (a bound a caller supplies).
pub fn check_positive_bound(field: &'static str, value: f64) -> Result<()> {
    check_positive(field, value, f64::MAX)
}

/// Checks that every element of `values` is finite.
pub(crate) fn check_finite(field: &'static str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(index) => Err(EngineError::NotFinite { field, index, value: values[index] }),
    }
}

/// Checks that `values` has exactly `expected` elements.
pub(crate) fn check_length(field: &'static str, values: &[f64], expected: usize) -> Result<()> {
    if values.len() == expected {
        Ok(())
    } else {
        Err(EngineError::WrongLength { field, expected, got: values.len() })
    }
}
