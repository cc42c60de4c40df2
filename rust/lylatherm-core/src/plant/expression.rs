//! Plants declared as expressions (issue 47, `docs/expressions.md`): a [`Declaration`] compiled
//! once into a [`Declared`] plant, stepped by the same stepper as the compiled plants.
//!
//! A declared plant of dimension `n` runs as the registered plant `"declared-<n>"`
//! ([`ExpressionPlant`] and [`ExpressionReference`] at that `N`). The configuration carries the
//! compiled declaration and its parameters' values in the `Declared` variant of
//! [`PlantParameters`] ([`DeclaredParameters`]): a snapshot or a batch serialises the declaration
//! (its text), and decoding compiles it again. The parameters are configuration fields by their
//! declared names.
//!
//! The plant and its reference keep the parameters' values inline (at most [`MAX_PARAMETERS`]),
//! so a scenario that changes one rebuilds them without allocating, and evaluate their
//! programs ([`crate::expression::program`]) on a register file on the stack: the inner step
//! allocates nothing. The reference and its derivative are one program, evaluated in one pass
//! ([`Reference::position_and_velocity`]).

use super::{Plant, PlantConfig, PlantParameters, Reference, Vector};
use crate::error::{EngineError, Result};
use crate::expression::{Declaration, System};
use crate::fields::Value;
use crate::math::MathLibrary;
use std::sync::Arc;

/// The most parameters a declared plant may have.
pub const MAX_PARAMETERS: usize = 32;

/// Bounds a user supplies instead of the engine's interval arithmetic: each is an assumption,
/// which the certificate reports as one (`Certificate::assumptions`).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct AssumedBounds {
    /// `|f(x)| <= drift` over the state bound `|x| <= state_bound`.
    pub drift: Option<f64>,
    /// `|x_d(t)| <= reference` over `[0, t_f]`.
    pub reference: Option<f64>,
    /// `|x_d'(t)| <= reference_velocity` over `[0, t_f]`.
    pub reference_velocity: Option<f64>,
}

impl AssumedBounds {
    /// Checks that every supplied bound is a finite number `>= 0`.
    pub fn check(&self) -> Result<()> {
        for (field, value) in [
            ("drift_bound", self.drift),
            ("reference_bound", self.reference),
            ("reference_velocity_bound", self.reference_velocity),
        ] {
            if let Some(v) = value {
                crate::error::check_range(field, v, 0.0, f64::MAX)?;
            }
        }
        Ok(())
    }

    /// The supplied bounds, described, for the certificate's list of assumptions.
    pub fn described(&self) -> Vec<String> {
        let mut out = Vec::new();
        let mut add = |what: &str, value: Option<f64>| {
            if let Some(v) = value {
                out.push(format!("{what} <= {v} (supplied with the declared plant, not computed)"));
            }
        };
        add("drift_bound: |f(x)| over |x| <= state_bound", self.drift);
        add("reference_bound: |x_d(t)| over [0, t_f]", self.reference);
        add("reference_velocity_bound: |x_d'(t)| over [0, t_f]", self.reference_velocity);
        out
    }
}

/// What a declared plant is: its name, its compiled [`Declaration`] and any bounds its user
/// supplied.
struct Inner {
    name: String,
    system: System,
    assumed: AssumedBounds,
}

/// What a declared plant serialises as: its name, its declaration (the text) and its supplied
/// bounds.
#[derive(serde::Serialize, serde::Deserialize)]
struct Written {
    name: String,
    declaration: Declaration,
    assumed: AssumedBounds,
}

/// A compiled [`Declaration`], shared by every plant, reference and configuration built from it.
/// It serialises as its name, its declaration and its supplied bounds, and deserialises by
/// compiling the declaration again.
#[derive(Clone)]
pub struct Declared(Arc<Inner>);

impl Declared {
    /// Compiles `declaration` ([`System::compile`]) as the plant `"declared"`, with no
    /// supplied bounds.
    pub fn compile(declaration: Declaration) -> Result<Self> {
        Self::new("declared", declaration, AssumedBounds::default())
    }

    /// Compiles `declaration` as the plant `name`, with at most [`MAX_PARAMETERS`] parameters
    /// and the bounds `assumed` in place of the computed ones.
    pub fn new(name: &str, declaration: Declaration, assumed: AssumedBounds) -> Result<Self> {
        if declaration.parameters.len() > MAX_PARAMETERS {
            return Err(EngineError::CountOutOfRange {
                field: "parameters",
                value: declaration.parameters.len(),
                allowed: format!("at most {MAX_PARAMETERS} parameters"),
            });
        }
        if name.is_empty() || name.len() > 200 || name.chars().any(char::is_control) {
            return Err(EngineError::UnknownName {
                field: "plant name",
                value: name.chars().take(40).collect(),
                allowed: "1 to 200 printable characters".into(),
            });
        }
        assumed.check()?;
        Ok(Self(Arc::new(Inner { name: name.to_owned(), system: System::compile(declaration)?, assumed })))
    }

    /// The compiled system.
    pub fn system(&self) -> &System {
        &self.0.system
    }

    /// What it was compiled from.
    pub fn declaration(&self) -> &Declaration {
        self.0.system.declaration()
    }

    /// The plant's name.
    pub fn name(&self) -> &str {
        &self.0.name
    }

    /// The bounds supplied instead of computed.
    pub fn assumed(&self) -> AssumedBounds {
        self.0.assumed
    }
}

impl std::fmt::Debug for Declared {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_tuple("Declared").field(&self.0.name).field(self.declaration()).field(&self.0.assumed).finish()
    }
}

impl PartialEq for Declared {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
            || (self.0.name == other.0.name
                && self.declaration() == other.declaration()
                && self.0.assumed == other.0.assumed)
    }
}

impl serde::Serialize for Declared {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> std::result::Result<S::Ok, S::Error> {
        let written =
            Written { name: self.0.name.clone(), declaration: self.declaration().clone(), assumed: self.0.assumed };
        serde::Serialize::serialize(&written, serializer)
    }
}

impl<'de> serde::Deserialize<'de> for Declared {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> std::result::Result<Self, D::Error> {
        let written = <Written as serde::Deserialize>::deserialize(deserializer)?;
        Declared::new(&written.name, written.declaration, written.assumed).map_err(serde::de::Error::custom)
    }
}

/// The `Declared` variant of [`PlantParameters`]: the declaration (none in a configuration
/// whose `plant` was set to `"declared-<n>"` by name, which does not validate) and the values of
/// its parameters.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct DeclaredParameters {
    /// The compiled declaration.
    pub declared: Option<Declared>,
    /// Each parameter's value, in the declaration's order.
    pub values: Vec<f64>,
}

impl DeclaredParameters {
    /// `declared` with its parameters at their defaults.
    pub fn new(declared: Declared) -> Self {
        let values = declared.system().defaults();
        Self { declared: Some(declared), values }
    }

    /// The value of the parameter `name` (`None` for a name that is not one).
    pub fn get(&self, name: &str) -> Option<Value> {
        let index = self.declared.as_ref()?.system().parameter_index(name)?;
        Some(Value::Real(self.values[index]))
    }

    /// Sets the parameter `name` (checked by [`DeclaredParameters::check`]): `Ok(false)` for a
    /// name that is not one.
    pub fn set(&mut self, name: &str, value: Value) -> Result<bool> {
        let Some(index) = self.declared.as_ref().and_then(|d| d.system().parameter_index(name)) else {
            return Ok(false);
        };
        self.values[index] = match value {
            Value::Real(v) => v,
            Value::Count(v) => v as f64,
            _ => {
                return Err(EngineError::WrongType {
                    field: "declared parameter",
                    expected: "float",
                    got: "another type",
                })
            }
        };
        Ok(true)
    }

    /// Checks that there is a declaration and that every parameter is inside its range.
    pub fn check(&self) -> Result<()> {
        let Some(declared) = &self.declared else {
            return Err(EngineError::UnknownName {
                field: "plant",
                value: "declared-<n> without a declaration".into(),
                allowed: "a declared plant built from its declaration (Config::declare), not by name".into(),
            });
        };
        declared.system().check_parameters(&self.values)
    }

    /// Checks what a run of dimension `n` from `x0` with `math` needs: the declaration's
    /// dimension, and `f(x0)`, `x_d(0)`, `x_d'(0)` finite.
    pub fn check_run(&self, n: usize, math: MathLibrary, x0: &[f64]) -> Result<()> {
        self.check()?;
        let system = self.declared.as_ref().expect("checked").system();
        if system.dimension() != n {
            return Err(EngineError::BadSnapshot {
                reason: format!("a declaration of {} states under a plant of dimension {n}", system.dimension()),
            });
        }
        system.check_start(math, &self.values, x0)
    }
}

impl DeclaredParameters {
    /// Checks that the scenario's `change_field` (when not empty) names one of the parameters.
    pub fn check_change_field(&self, field: &str) -> Result<()> {
        if field.is_empty() || self.get(field).is_some() {
            return Ok(());
        }
        let names: Vec<&str> =
            self.declared.iter().flat_map(|d| d.declaration().parameters.iter().map(|p| p.name.as_str())).collect();
        Err(EngineError::UnknownName {
            field: "change_field",
            value: field.to_owned(),
            allowed: format!("\"\" or a parameter of the declared plant ({})", names.join(", ")).into(),
        })
    }
}

fn declared_of(config: &impl PlantConfig) -> Declared {
    config.declared().cloned().expect("a declared plant's configuration carries its declaration (validated)")
}

/// The parameters' values as the configuration holds them (a scenario's change included).
fn values_of(declared: &Declared, config: &impl PlantConfig) -> [f64; MAX_PARAMETERS] {
    let mut values = [0.0; MAX_PARAMETERS];
    for (slot, parameter) in values.iter_mut().zip(&declared.declaration().parameters) {
        *slot = config.parameter(&parameter.name);
    }
    values
}

/// The drift of a declared plant of dimension `N`.
#[derive(Debug, Clone)]
pub struct ExpressionPlant<const N: usize> {
    declared: Declared,
    values: [f64; MAX_PARAMETERS],
    math: MathLibrary,
}

impl<const N: usize> Plant<N> for ExpressionPlant<N> {
    /// Zeros: a declared plant's `x0` is its declaration's ([`Declaration::x0`]), which
    /// declaring it puts into the configuration.
    fn default_x0() -> [f64; N] {
        [0.0; N]
    }

    /// None of the table's: a declared plant's parameters are named by its declaration.
    const PARAMETER_FIELDS: &'static [&'static str] = &[];

    fn default_parameters() -> PlantParameters {
        PlantParameters::Declared(DeclaredParameters::default())
    }

    fn from_config(config: &impl PlantConfig) -> Self {
        let declared = declared_of(config);
        Self { values: values_of(&declared, config), declared, math: config.math_library() }
    }

    #[inline]
    fn drift(&self, x: &Vector<N>) -> Vector<N> {
        let mut f = Vector::<N>::zeros();
        self.declared.system().drift(self.math, x.as_slice(), &self.values, f.as_mut_slice());
        f
    }

    /// Interval arithmetic over the ball ([`System::drift_bound`]), or the bound supplied
    /// with the plant ([`AssumedBounds::drift`], an assumption over the state bound).
    fn drift_bound(&self, radius: f64) -> f64 {
        if let Some(bound) = self.declared.assumed().drift {
            return bound;
        }
        let count = self.declared.declaration().parameters.len();
        self.declared.system().drift_bound(&self.values[..count], radius)
    }
}

/// The reference of a declared plant of dimension `N`, with its derivative derived by the
/// engine.
#[derive(Debug, Clone)]
pub struct ExpressionReference<const N: usize> {
    declared: Declared,
    values: [f64; MAX_PARAMETERS],
    math: MathLibrary,
    /// The run's final time: the bounds cover `[0, horizon]`.
    horizon: f64,
}

impl<const N: usize> ExpressionReference<N> {
    /// `(x_d_bar, x_d_dot_bar)`: the supplied bounds where given, interval arithmetic for the
    /// rest.
    fn bounds(&self) -> (f64, f64) {
        let assumed = self.declared.assumed();
        if let (Some(position), Some(velocity)) = (assumed.reference, assumed.reference_velocity) {
            return (position, velocity);
        }
        let count = self.declared.declaration().parameters.len();
        let (position, velocity) = self
            .declared
            .system()
            .reference_bounds(&self.values[..count], self.horizon)
            .unwrap_or((f64::INFINITY, f64::INFINITY));
        (assumed.reference.unwrap_or(position), assumed.reference_velocity.unwrap_or(velocity))
    }
}

impl<const N: usize> Reference<N> for ExpressionReference<N> {
    fn from_config(config: &impl PlantConfig) -> Self {
        let declared = declared_of(config);
        Self { values: values_of(&declared, config), declared, math: config.math_library(), horizon: config.horizon() }
    }

    #[inline]
    fn position(&self, t: f64) -> Vector<N> {
        let mut out = Vector::<N>::zeros();
        self.declared.system().position(self.math, t, &self.values, out.as_mut_slice());
        out
    }

    #[inline]
    fn velocity(&self, t: f64) -> Vector<N> {
        self.position_and_velocity(t).1
    }

    /// Both in one pass of the reference's program ([`System::reference`]).
    #[inline]
    fn position_and_velocity(&self, t: f64) -> (Vector<N>, Vector<N>) {
        let (mut position, mut velocity) = (Vector::<N>::zeros(), Vector::<N>::zeros());
        self.declared.system().reference(self.math, t, &self.values, position.as_mut_slice(), velocity.as_mut_slice());
        (position, velocity)
    }

    /// Interval arithmetic over `[0, t_f]` ([`System::reference_bounds`]); infinite when the
    /// reference has no finite bound there.
    fn bound(&self) -> f64 {
        self.bounds().0
    }

    fn velocity_bound(&self) -> f64 {
        self.bounds().1
    }
}

/// The registered plants written as declarations, for tests and examples: each evaluates the
/// same operations in the same order as its compiled plant.
pub mod examples {
    use crate::expression::{Declaration, Parameter};

    fn parameter(name: &str, default: f64, low: f64, high: f64) -> Parameter {
        Parameter { name: name.into(), default, low, high }
    }

    fn strings(items: &[&str]) -> Vec<String> {
        items.iter().map(|s| s.to_string()).collect()
    }

    /// The paper's plant and reference (`plant/paper.rs`).
    pub fn paper() -> Declaration {
        let wide = 1e6;
        Declaration {
            states: strings(&["x1", "x2", "x3", "x4", "x5"]),
            parameters: vec![
                parameter("a1", 5.0, -wide, wide),
                parameter("b1", 50.0, -wide, wide),
                parameter("a2", 2.0, -wide, wide),
                parameter("b2", 20.0, -wide, wide),
                parameter("a3", 10.0, -wide, wide),
                parameter("b3", 25.0, 0.0, wide),
                parameter("c3", 0.1, -wide, wide),
                parameter("a4", 2.0, -wide, wide),
                parameter("b4", 15.0, -wide, wide),
                parameter("a5", 5.0, -wide, wide),
                parameter("b5", 20.0, -wide, wide),
            ],
            drift: strings(&[
                "a1 * tanh(b1 * x1) * x5 * x5 + cos(x4)",
                "cos(b2 * x3) + a2 * sin(x1 * x2) * sin(x4 * x5)",
                "a3 * exp(-b3 * x4 * x4) * x3 - c3 * x3 * x3 * x3",
                "a4 * sin(b4 * (x1 * x5 - x2 * x3))",
                "-x1 * x5 + a5 * tanh(b5 * (x2 - x4))",
            ]),
            reference: strings(&["sin(2*t)", "-cos(t)", "sin(3*t) + cos(-2*t)", "sin(t) - cos(-0.5*t)", "sin(-t)"]),
            x0: vec![0.0, -1.0, 3.0, -3.0, 3.0],
        }
    }

    /// A scalar plant of none of the registered kinds (n = 1): `x' = -a x + sin(x)` tracking
    /// `r sin(w t)`.
    pub fn scalar() -> Declaration {
        Declaration {
            states: strings(&["x"]),
            parameters: vec![
                parameter("a", 1.0, 0.0, 10.0),
                parameter("r", 1.0, 0.0, 10.0),
                parameter("w", 1.0, 0.0, 10.0),
            ],
            drift: strings(&["-a * x + sin(x)"]),
            reference: strings(&["r * sin(w * t)"]),
            x0: vec![0.5],
        }
    }

    /// A damped pendulum (n = 2), none of the registered plants: `theta' = omega`,
    /// `omega' = -(g / l) sin(theta) - c omega`, tracking a swing `A sin(w t)`.
    pub fn pendulum() -> Declaration {
        Declaration {
            states: strings(&["theta", "omega"]),
            parameters: vec![
                parameter("g", 9.81, 0.0, 100.0),
                parameter("l", 1.0, 0.01, 100.0),
                parameter("c", 0.5, 0.0, 10.0),
                parameter("A", 1.0, 0.0, 3.0),
                parameter("w", 1.0, 0.0, 10.0),
            ],
            drift: strings(&["omega", "-(g / l) * sin(theta) - c * omega"]),
            reference: strings(&["A * sin(w * t)", "A * w * cos(w * t)"]),
            x0: vec![0.2, 0.0],
        }
    }

    /// The Lorenz system and its periodic orbit (`plant/lorenz.rs`); its `sigma` is named
    /// `prandtl` (`sigma` is the update law's configuration field, which a parameter may not shadow).
    pub fn lorenz() -> Declaration {
        let wide = 1e6;
        Declaration {
            states: strings(&["x1", "x2", "x3"]),
            parameters: vec![
                parameter("prandtl", 10.0, -wide, wide),
                parameter("rho", 28.0, -wide, wide),
                parameter("beta", 8.0 / 3.0, -wide, wide),
                parameter("r", 5.0, 0.0, wide),
                parameter("w", 1.0, -wide, wide),
                parameter("h", 25.0, -wide, wide),
            ],
            drift: strings(&["prandtl * (x2 - x1)", "x1 * (rho - x3) - x2", "x1 * x2 - beta * x3"]),
            reference: strings(&["r * sin(w * t)", "r * cos(w * t)", "h + 0.5 * r * sin(2 * w * t)"]),
            x0: vec![0.5, 5.5, 25.5],
        }
    }

    /// The ring of `n / 2` Van der Pol oscillators and its travelling wave
    /// (`plant/vdp_ring.rs`), the wave's phase offsets `cos(a_i)`, `sin(a_i)` as literals.
    pub fn vdp_ring(n: usize) -> Declaration {
        assert!(n >= 4 && n.is_multiple_of(2), "an even dimension of at least 4");
        let m = n / 2;
        let mut states = Vec::new();
        let (mut drift, mut reference) = (Vec::new(), Vec::new());
        for i in 0..m {
            states.push(format!("q{}", i + 1));
            states.push(format!("p{}", i + 1));
        }
        let mut x0 = Vec::new();
        for i in 0..m {
            let (before, after) = ((i + m - 1) % m + 1, (i + 1) % m + 1);
            let k = i + 1;
            drift.push(format!("p{k}"));
            drift.push(format!("mu * (1 - q{k} * q{k}) * p{k} - q{k} + kappa * (q{before} - 2 * q{k} + q{after})"));
            let a = 2.0 * std::f64::consts::PI * i as f64 / m as f64;
            let (c, s) = (a.cos(), a.sin());
            let (sin_t, cos_t) = ("sin(w * t)", "cos(w * t)");
            reference.push(format!("A * ({sin_t} * ({c:?}) + {cos_t} * ({s:?}))"));
            reference.push(format!("A * w * ({cos_t} * ({c:?}) - {sin_t} * ({s:?}))"));
            x0.push(2.0 * (s) + 0.1);
            x0.push(2.0 * c + 0.1);
        }
        Declaration {
            states,
            parameters: vec![
                parameter("mu", 1.0, -1e6, 1e6),
                parameter("kappa", 1.0, -1e6, 1e6),
                parameter("A", 2.0, 0.0, 1e6),
                parameter("w", 1.0, -1e6, 1e6),
            ],
            drift,
            reference,
            x0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::examples;
    use crate::expression::{tests::programs_match_tapes, System};

    #[test]
    fn the_stepper_programs_give_the_tapes_bits_on_the_example_plants() {
        let declarations = [examples::paper(), examples::lorenz(), examples::pendulum(), examples::scalar()];
        for declaration in declarations.into_iter().chain([4, 6, 10].map(examples::vdp_ring)) {
            let system = System::compile(declaration).unwrap();
            assert!(system.programs().iter().all(Option::is_some), "{:?}", system.declaration().drift);
            programs_match_tapes(&system, 3_000);
        }
    }
}
