//! Named, typed, checked fields: the machinery behind the one table of configuration fields
//! ([`crate::config`]).
//!
//! A field has a Rust type that implements [`Field`]: it converts to and from a [`Value`] (the
//! form in which a field crosses the Python boundary or an override list) and is checked
//! against a [`Check`]. The binding converts Python objects to [`Value`]s by the field's
//! [`Kind`], so a value of the wrong type is refused by name before any range is looked at.

use crate::error::{check_positive, check_range, EngineError, Result};

/// The kinds of value a field can hold (what the binding extracts from Python).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A real number (`float`).
    Real,
    /// A non-negative integer (`int`).
    Count,
    /// `True` or `False`.
    Flag,
    /// One of a fixed set of names (`str`).
    Name,
    /// A non-negative integer or nothing (`int | None`).
    OptionalCount,
    /// Two real numbers (`tuple[float, float]`).
    Pair,
    /// A list of real numbers (`list[float]`).
    Reals,
}

impl Kind {
    /// The Python annotation of the kind (used in the type stubs and in error messages).
    pub fn python_type(self) -> &'static str {
        match self {
            Kind::Real => "float",
            Kind::Count => "int",
            Kind::Flag => "bool",
            Kind::Name => "str",
            Kind::OptionalCount => "int | None",
            Kind::Pair => "tuple[float, float]",
            Kind::Reals => "list[float]",
        }
    }
}

/// A field's value in a type-erased form.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// [`Kind::Real`].
    Real(f64),
    /// [`Kind::Count`].
    Count(usize),
    /// [`Kind::Flag`].
    Flag(bool),
    /// [`Kind::Name`].
    Name(String),
    /// [`Kind::OptionalCount`].
    OptionalCount(Option<usize>),
    /// [`Kind::Pair`].
    Pair(f64, f64),
    /// [`Kind::Reals`].
    Reals(Vec<f64>),
}

impl Value {
    fn kind(&self) -> Kind {
        match self {
            Value::Real(_) => Kind::Real,
            Value::Count(_) => Kind::Count,
            Value::Flag(_) => Kind::Flag,
            Value::Name(_) => Kind::Name,
            Value::OptionalCount(_) => Kind::OptionalCount,
            Value::Pair(..) => Kind::Pair,
            Value::Reals(_) => Kind::Reals,
        }
    }
}

/// The range a field's value must lie in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Check {
    /// No range (names, flags, vectors checked elsewhere).
    Any,
    /// A real in `(0, hi]`.
    Positive(f64),
    /// A real in `[lo, hi]`.
    Range(f64, f64),
    /// A count in `[lo, hi]`.
    Count(usize, usize),
    /// A real in `(0, inf]`: infinity means "no limit".
    PositiveOrInfinite,
}

/// A Rust type that can be a configuration field.
pub trait Field: Sized {
    /// What the binding extracts from Python for this type.
    const KIND: Kind;
    /// The type-erased value.
    fn to_value(&self) -> Value;
    /// From a type-erased value; a value of another kind is a [`EngineError::WrongType`].
    fn from_value(field: &'static str, value: Value) -> Result<Self>;
    /// Checks the value against `check`, naming `field` in the error.
    fn check(&self, field: &'static str, check: Check) -> Result<()> {
        let _ = (field, check);
        Ok(())
    }
}

fn wrong_type(field: &'static str, expected: Kind, got: &Value) -> EngineError {
    EngineError::WrongType { field, expected: expected.python_type(), got: got.kind().python_type() }
}

impl Field for f64 {
    const KIND: Kind = Kind::Real;
    fn to_value(&self) -> Value {
        Value::Real(*self)
    }
    fn from_value(field: &'static str, value: Value) -> Result<Self> {
        match value {
            Value::Real(v) => Ok(v),
            Value::Count(v) => Ok(v as f64),
            other => Err(wrong_type(field, Self::KIND, &other)),
        }
    }
    fn check(&self, field: &'static str, check: Check) -> Result<()> {
        match check {
            Check::Positive(hi) => check_positive(field, *self, hi),
            Check::Range(lo, hi) => check_range(field, *self, lo, hi),
            Check::PositiveOrInfinite if *self == f64::INFINITY || (self.is_finite() && *self > 0.0) => Ok(()),
            Check::PositiveOrInfinite => {
                Err(EngineError::OutOfRange { field, value: *self, allowed: "(0, inf]".into() })
            }
            Check::Any | Check::Count(..) => check_range(field, *self, f64::NEG_INFINITY, f64::INFINITY),
        }
    }
}

impl Field for usize {
    const KIND: Kind = Kind::Count;
    fn to_value(&self) -> Value {
        Value::Count(*self)
    }
    fn from_value(field: &'static str, value: Value) -> Result<Self> {
        match value {
            Value::Count(v) => Ok(v),
            other => Err(wrong_type(field, Self::KIND, &other)),
        }
    }
    fn check(&self, field: &'static str, check: Check) -> Result<()> {
        match check {
            Check::Count(lo, hi) if !(lo..=hi).contains(self) => {
                Err(EngineError::CountOutOfRange { field, value: *self, allowed: format!("[{lo}, {hi}]") })
            }
            _ => Ok(()),
        }
    }
}

impl Field for bool {
    const KIND: Kind = Kind::Flag;
    fn to_value(&self) -> Value {
        Value::Flag(*self)
    }
    fn from_value(field: &'static str, value: Value) -> Result<Self> {
        match value {
            Value::Flag(v) => Ok(v),
            other => Err(wrong_type(field, Self::KIND, &other)),
        }
    }
}

impl Field for String {
    const KIND: Kind = Kind::Name;
    fn to_value(&self) -> Value {
        Value::Name(self.clone())
    }
    fn from_value(field: &'static str, value: Value) -> Result<Self> {
        match value {
            Value::Name(v) => Ok(v),
            other => Err(wrong_type(field, Self::KIND, &other)),
        }
    }
}

impl Field for Option<usize> {
    const KIND: Kind = Kind::OptionalCount;
    fn to_value(&self) -> Value {
        Value::OptionalCount(*self)
    }
    fn from_value(field: &'static str, value: Value) -> Result<Self> {
        match value {
            Value::OptionalCount(v) => Ok(v),
            Value::Count(v) => Ok(Some(v)),
            other => Err(wrong_type(field, Self::KIND, &other)),
        }
    }
}

impl Field for (f64, f64) {
    const KIND: Kind = Kind::Pair;
    fn to_value(&self) -> Value {
        Value::Pair(self.0, self.1)
    }
    fn from_value(field: &'static str, value: Value) -> Result<Self> {
        match value {
            Value::Pair(a, b) => Ok((a, b)),
            other => Err(wrong_type(field, Self::KIND, &other)),
        }
    }
}

impl Field for Vec<f64> {
    const KIND: Kind = Kind::Reals;
    fn to_value(&self) -> Value {
        Value::Reals(self.clone())
    }
    fn from_value(field: &'static str, value: Value) -> Result<Self> {
        match value {
            Value::Reals(v) => Ok(v),
            other => Err(wrong_type(field, Self::KIND, &other)),
        }
    }
}

/// Implements [`Field`] for an enum of names: each variant with the name it is given by and,
/// optionally, other names it is accepted under.
macro_rules! named_enum {
    ($ty:ty, $field:literal, { $($variant:path => $name:literal $(| $alias:literal)*),+ $(,)? }) => {
        impl $ty {
            /// Parses one of the accepted names.
            pub fn from_name(name: &str) -> $crate::error::Result<Self> {
                match name {
                    $($name $(| $alias)* => Ok($variant),)+
                    _ => Err($crate::error::EngineError::UnknownName {
                        field: $field,
                        value: name.to_owned(),
                        allowed: concat!($("\"", $name, "\"", ", "),+).into(),
                    }),
                }
            }

            /// The name [`Self::from_name`] accepts.
            pub fn name(self) -> &'static str {
                match self {
                    $($variant => $name,)+
                }
            }

            /// Every accepted name.
            pub const NAMES: &'static [&'static str] = &[$($name),+];
        }

        impl $crate::fields::Field for $ty {
            const KIND: $crate::fields::Kind = $crate::fields::Kind::Name;
            fn to_value(&self) -> $crate::fields::Value {
                $crate::fields::Value::Name(self.name().to_owned())
            }
            fn from_value(field: &'static str, value: $crate::fields::Value) -> $crate::error::Result<Self> {
                match value {
                    $crate::fields::Value::Name(name) => Self::from_name(&name),
                    other => Err($crate::error::EngineError::WrongType {
                        field,
                        expected: "str",
                        got: other.kind_name(),
                    }),
                }
            }
        }
    };
}
pub(crate) use named_enum;

/// Generates configuration blocks from their rows of the table ([`crate::config_fields!`]): a
/// struct per block with one public field per row, defaulting to the rows' table values. It
/// takes the run's blocks (`@block name: Type { rows }`, [`crate::run_fields!`]), a scenario
/// ingredient's block (`@scenario part: State, Type { rows }`, its `<part>_fields!`) and a plant's
/// parameters (`@plant Variant: Type { rows }`, its `<plant>_fields!`).
macro_rules! define_blocks {
    ($(@block $block:ident: $Block:ident { $($rows:tt)* })*) => {
        $($crate::fields::define_blocks!(@struct $Block,
            concat!("The run's `", stringify!($block), "` block of the configuration."), { $($rows)* });)*
    };
    (@scenario $part:ident: $State:ident, $Block:ident { $($rows:tt)* }) => {
        $crate::fields::define_blocks!(@struct $Block,
            concat!("The `", stringify!($part), "` ingredient's block of the configuration."), { $($rows)* });
    };
    (@plant $variant:ident: $Parameters:ident { $($rows:tt)* }) => {
        $crate::fields::define_blocks!(@struct $Parameters,
            concat!("The parameters of the plant `", stringify!($variant), "` and of its reference: ",
                    "the variant `PlantParameters::", stringify!($variant), "`."), { $($rows)* });
    };
    (@struct $Block:ident, $what:expr, {
        $($name:ident: $ty:ty = $default:expr, $check:expr, $doc:literal;)*
    }) => {
        #[doc = $what]
        /// Its rows of the table ([`crate::config_fields!`]; the meanings are `docs/model.md`,
        /// section 7).
        #[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
        pub struct $Block {
            $(#[doc = $doc] pub $name: $ty,)*
        }

        impl Default for $Block {
            /// Every field at its table value (the paper preset; an ingredient off).
            fn default() -> Self {
                Self { $($name: $default,)* }
            }
        }
    };
}
pub(crate) use define_blocks;

impl Value {
    /// The Python annotation of this value's kind.
    pub fn kind_name(&self) -> &'static str {
        self.kind().python_type()
    }
}

/// One row of a field table, as the binding and the documentation see it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldInfo {
    /// The field's name (a configuration key).
    pub name: &'static str,
    /// What kind of value it holds.
    pub kind: Kind,
    /// What it means, with its unit.
    pub doc: &'static str,
}

/// Hands a table of field rows along a chain of macros, each of which appends its own rows, and
/// at the end to `$callback`: how the parts that own their rows (the scenario ingredients,
/// `crate::scenario`) join the one table of [`crate::config_fields!`].
///
/// `chain_fields! { callback { rows } next_1 next_2 ... }` calls `next_1! { callback { rows }
/// next_2 ... }`; each `next_i!` appends its rows and calls `chain_fields!` again; with no macro
/// left, `callback! { rows }`.
#[macro_export]
#[doc(hidden)]
macro_rules! chain_fields {
    ($callback:ident { $($rows:tt)* }) => {
        $callback! { $($rows)* }
    };
    ($callback:ident { $($rows:tt)* } $next:ident $($rest:ident)*) => {
        $crate::$next! { $callback { $($rows)* } $($rest)* }
    };
}
