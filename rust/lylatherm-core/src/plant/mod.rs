//! The controlled system: a [`Plant`] `x' = f(x) + g(x) u` with `g = I` (eq. dynamical system)
//! and the [`Reference`] `x_d(t)` it tracks (Assumption: bounded desired trajectory).
//!
//! Each plant's parameters are rows of the configuration table in its own file (`paper_a1`,
//! `lorenz_rho`, ...), grouped into a struct of that file (`PaperParameters`, ...): the
//! variants of [`PlantParameters`], the run's `Config` holding the configured plant's variant
//! only. Each plant is a struct built from its parameters through [`PlantConfig`], so a scenario
//! can change them and a snapshot carries them. No plant imports the run's `Config`: it is one
//! [`PlantConfig`] among any others (`config.rs` implements it; the tests below use a table of
//! their own).
//! The dimension `N` is a const generic: the stepper is compiled once per plant, and the paper
//! plant's code is the same arithmetic as a plant written with literal coefficients.
//!
//! The plants, chosen by the configuration field `plant`:
//! - `"paper"` ([`paper`]): the five-dimensional plant and trajectory of the paper's Simulation
//!   section;
//! - `"lorenz"` ([`lorenz`]): the Lorenz system (n = 3) tracking a periodic orbit;
//! - `"vdp-ring-<n>"` ([`vdp_ring`]): a ring of `n / 2` coupled Van der Pol oscillators tracking a
//!   travelling wave, one plant of any even dimension, registered at n = 4, 6, 10, 20 and 50;
//! - `"declared-<n>"` ([`expression`]): a plant declared as expressions (`docs/expressions.md`),
//!   registered at n = 1 to 6 and 10.

use crate::error::{EngineError, Result};
use crate::fields::{named_enum, Field, Value};
use crate::math::MathLibrary;
use nalgebra::SVector;

/// The names of a plant's rows of the configuration table: its `PARAMETER_FIELDS`.
macro_rules! parameter_names {
    (@plant $variant:ident: $Parameters:ident {
        $($name:ident: $ty:ty = $default:expr, $check:expr, $doc:literal;)*
    }) => {
        &[$(stringify!($name)),*]
    };
}

/// Builds [`PlantParameters`] from every plant's rows (`@plant Variant: Type { rows }`).
macro_rules! define_plant_parameters {
    ($(@plant $variant:ident: $Parameters:ident {
        $($name:ident: $ty:ty = $default:expr, $check:expr, $doc:literal;)*
    })*) => {
        /// The configured plant's parameters (and its reference's): one variant per plant
        /// family, each the struct of that plant's file with its rows of the configuration table
        /// (the sizes of a plant generic in its dimension share one). The flat field names
        /// (`paper_a1`, `lorenz_rho`, ...) reach them: another plant's fields read as their
        /// table values and cannot be set.
        #[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
        pub enum PlantParameters {
            $(#[doc = concat!("[`", stringify!($Parameters), "`]")] $variant($Parameters),)*
            /// A plant declared as expressions ([`expression::DeclaredParameters`]): its
            /// parameters are named by its declaration.
            Declared(expression::DeclaredParameters),
        }

        impl PlantParameters {
            /// The value of the plant parameter field `name`: the configured plant's own, or
            /// the table value of another plant's; `None` for a name that is no plant's field.
            pub fn get(&self, name: &str) -> Option<Value> {
                self.own(name).or_else(|| Self::table_value(name))
            }

            /// The value of the configured plant's own field `name` (`None` for any other name).
            fn own(&self, name: &str) -> Option<Value> {
                match (self, name) {
                    $($((Self::$variant(own), stringify!($name)) => Some(Field::to_value(&own.$name)),)*)*
                    (Self::Declared(own), _) => own.get(name),
                    _ => None,
                }
            }

            /// Sets the configured plant's field `name`: `Ok(false)` for a name that is no
            /// plant's field. Another plant's field is refused ([`EngineError::Inapplicable`])
            /// unless `value` is the table value it reads as, so a configuration's own fields
            /// (`dict(config)` in Python) set back give the same configuration.
            pub fn set(&mut self, name: &str, value: Value) -> Result<bool> {
                match (self, name) {
                    $($((Self::$variant(own), stringify!($name)) => {
                        own.$name = <$ty as Field>::from_value(stringify!($name), value)?;
                        Ok(true)
                    })*)*
                    (Self::Declared(own), _) if own.get(name).is_some() => own.set(name, value),
                    (own, _) => match Self::owner(name) {
                        Some(_) if Self::table_value(name) == Some(value) => Ok(true),
                        Some((field, owner)) => Err(EngineError::Inapplicable {
                            field,
                            applies_to: owner.name(),
                            configured: own.family(),
                        }),
                        None => Ok(false),
                    },
                }
            }

            /// Checks every field of the configured plant against its row of the table.
            pub fn check(&self) -> Result<()> {
                match self {
                    $(Self::$variant(own) => {
                        $(Field::check(&own.$name, stringify!($name), $check)?;)*
                    })*
                    Self::Declared(own) => own.check()?,
                }
                Ok(())
            }

            /// The table value of any plant's parameter field.
            pub fn table_value(name: &str) -> Option<Value> {
                match name {
                    $($(stringify!($name) => Some(Field::to_value(&{ let v: $ty = $default; v })),)*)*
                    _ => None,
                }
            }

            /// The name of the variant (`"Paper"`, `"VdpRing"`, ...).
            fn variant(&self) -> &'static str {
                match self {
                    $(Self::$variant(_) => stringify!($variant),)*
                    Self::Declared(_) => "Declared",
                }
            }
        }
    };
}

crate::plant_fields! { define_plant_parameters {} }

impl PlantParameters {
    /// The table values of the parameters of `kind` (what setting the field `plant` puts in).
    pub fn of(kind: PlantKind) -> Self {
        crate::with_plant!(kind, |N, P, _R| <P as Plant<N>>::default_parameters())
    }

    /// Whether these are parameters of `kind`'s family (the variant `kind` builds from).
    pub fn are_for(&self, kind: PlantKind) -> bool {
        self.variant() == Self::of(kind).variant()
    }

    /// The real value of the configured plant's field `name`, one of its `PARAMETER_FIELDS`.
    ///
    /// # Panics
    /// For a name that is not one of the configured plant's real-valued fields (a plant reads
    /// only its own `PARAMETER_FIELDS`).
    pub fn real(&self, name: &str) -> f64 {
        match self.own(name) {
            Some(Value::Real(value)) => value,
            other => panic!("{name} is no real-valued field of the {} plant ({other:?})", self.family()),
        }
    }

    /// The first registered plant whose field `name` is, with the name as the table spells it.
    fn owner(name: &str) -> Option<(&'static str, PlantKind)> {
        PlantKind::ALL
            .iter()
            .find_map(|&kind| kind.parameter_fields().iter().find(|&&field| field == name).map(|&field| (field, kind)))
    }

    /// The name of the first registered plant of this family (for error messages).
    fn family(&self) -> &'static str {
        if let Self::Declared(_) = self {
            return "declared";
        }
        PlantKind::ALL.iter().find(|&&kind| self.are_for(kind)).map_or("?", |kind| kind.name())
    }
}

impl Default for PlantParameters {
    /// The paper plant's table values.
    fn default() -> Self {
        Self::of(PlantKind::Paper)
    }
}

pub mod expression;
pub mod lorenz;
pub mod paper;
pub mod vdp_ring;

use lorenz::LorenzParameters;
use paper::PaperParameters;
use vdp_ring::VdpParameters;

/// The plants' rows of the configuration table: each plant's `<plant>_fields!` macro, defined
/// in its file, in table order (a plant generic in its dimension has one entry for every size).
/// A plant's rows are plain fields of `Config`, read through [`PlantConfig::parameter`].
#[macro_export]
#[doc(hidden)]
macro_rules! plant_fields {
    ($callback:ident { $($rows:tt)* } $($rest:ident)*) => {
        $crate::chain_fields! { $callback { $($rows)* } paper_fields lorenz_fields vdp_ring_fields $($rest)* }
    };
}

/// A plant state, tracking error, control input or any other `n`-vector.
pub type Vector<const N: usize> = SVector<f64, N>;

/// Where a plant and its reference read their configuration: which plant, its real-valued
/// parameter fields (the names in [`Plant::PARAMETER_FIELDS`]) and the math library.
pub trait PlantConfig {
    /// The configured plant.
    fn plant(&self) -> PlantKind;

    /// The value of the real-valued field `name`, one of the plant's `PARAMETER_FIELDS`.
    fn parameter(&self, name: &str) -> f64;

    /// Where `sin`, `cos`, `exp`, `ln` and `tanh` come from.
    fn math_library(&self) -> MathLibrary;

    /// The declaration of a plant declared as expressions (`None` for a compiled plant).
    fn declared(&self) -> Option<&expression::Declared> {
        None
    }

    /// The time the reference's bounds must cover, `t_f` (0 when unknown; only a declared
    /// plant's reference reads it).
    fn horizon(&self) -> f64 {
        0.0
    }
}

/// `base` with the real-valued field `field` at `value`: what a plant and its reference are
/// rebuilt from when a scenario changes one of their parameters (`docs/model.md`, section 6).
#[derive(Debug, Clone, Copy)]
pub struct WithParameter<'a, C: PlantConfig> {
    /// Every other field's value.
    pub base: &'a C,
    /// The field that differs.
    pub field: &'a str,
    /// Its value.
    pub value: f64,
}

impl<C: PlantConfig> PlantConfig for WithParameter<'_, C> {
    fn plant(&self) -> PlantKind {
        self.base.plant()
    }

    fn parameter(&self, name: &str) -> f64 {
        if name == self.field {
            self.value
        } else {
            self.base.parameter(name)
        }
    }

    fn math_library(&self) -> MathLibrary {
        self.base.math_library()
    }

    fn declared(&self) -> Option<&expression::Declared> {
        self.base.declared()
    }

    fn horizon(&self) -> f64 {
        self.base.horizon()
    }
}

/// A control-affine plant `x' = f(x) + u` (eq. dynamical system with `g = I`): the drift `f`
/// is what the network learns to cancel.
pub trait Plant<const N: usize>: Clone + std::fmt::Debug + Send + Sync + 'static {
    /// The plant's dimension `n` (also the network's input and output size).
    const DIMENSION: usize = N;

    /// The default initial state `x(0)` (what setting the field `plant` puts into `x0`).
    fn default_x0() -> [f64; N];

    /// The configuration fields that hold this plant's and its reference's parameters.
    const PARAMETER_FIELDS: &'static [&'static str];

    /// Its parameters at their table values: its variant of [`PlantParameters`].
    fn default_parameters() -> PlantParameters;

    /// The plant with the parameters of `config` (its own named fields).
    fn from_config(config: &impl PlantConfig) -> Self;

    /// The drift `f(x)`.
    fn drift(&self, x: &Vector<N>) -> Vector<N>;

    /// An a-priori bound of `|f(x)|` over `|x| <= radius`: the size of the drift the network
    /// has to cancel inside the certificate's state bound.
    fn drift_bound(&self, radius: f64) -> f64;
}

/// A desired trajectory `x_d(t)` with its analytic derivative and the bounds
/// `|x_d| <= x_d_bar`, `|x_d'| <= x_d_dot_bar` of the paper's assumption.
pub trait Reference<const N: usize>: Clone + std::fmt::Debug + Send + Sync + 'static {
    /// The reference with the parameters of `config`.
    fn from_config(config: &impl PlantConfig) -> Self;

    /// `x_d(t)`.
    fn position(&self, t: f64) -> Vector<N>;

    /// `x_d'(t)`, analytic.
    fn velocity(&self, t: f64) -> Vector<N>;

    /// `(x_d(t), x_d'(t))`, what the stepper asks for each step: the two calls, unless a
    /// reference evaluates both in one pass (a declared plant's).
    #[inline(always)]
    fn position_and_velocity(&self, t: f64) -> (Vector<N>, Vector<N>) {
        (self.position(t), self.velocity(t))
    }

    /// `x_d_bar >= sup_t |x_d(t)|` (the certificate bounds `|e| <= |x| + x_d_bar`).
    fn bound(&self) -> f64;

    /// `x_d_dot_bar >= sup_t |x_d'(t)|`.
    fn velocity_bound(&self) -> f64;
}

/// The plant registry: one line per plant, `Variant => "name", dimension, PlantType,
/// ReferenceType;`. `for_each_plant!([callback] (args))` hands `(args)` and the list to
/// `callback!`; from it come [`PlantKind`] (and its names), [`with_plant!`], and the variants of
/// `simulation::Simulation`. Adding a plant is its own file (`plant/<module>.rs`, with its rows
/// of the configuration table in a `<module>_fields!` macro), its `pub mod` line and its entry in
/// [`plant_fields!`](crate::plant_fields) above, and one line here; a plant generic in its
/// dimension (the Van der Pol ring) is one line per compiled size.
#[macro_export]
macro_rules! for_each_plant {
    ([$($callback:tt)*] $args:tt) => {
        $($callback)*! { $args [
            /// The paper's five-dimensional plant and desired trajectory ([`plant::paper`](crate::plant::paper)).
            Paper => "paper", $crate::plant::paper::DIMENSION, $crate::plant::paper::PaperPlant, $crate::plant::paper::PaperReference;
            /// The Lorenz system tracking a periodic orbit ([`plant::lorenz`](crate::plant::lorenz)).
            Lorenz => "lorenz", $crate::plant::lorenz::DIMENSION, $crate::plant::lorenz::LorenzPlant, $crate::plant::lorenz::LorenzReference;
            /// A ring of 2 Van der Pol oscillators ([`plant::vdp_ring`](crate::plant::vdp_ring)).
            VdpRing4 => "vdp-ring-4", 4, $crate::plant::vdp_ring::VdpRing<4>, $crate::plant::vdp_ring::VdpWave<4>;
            /// A ring of 3 Van der Pol oscillators.
            VdpRing6 => "vdp-ring-6", 6, $crate::plant::vdp_ring::VdpRing<6>, $crate::plant::vdp_ring::VdpWave<6>;
            /// A ring of 5 Van der Pol oscillators.
            VdpRing10 => "vdp-ring-10", 10, $crate::plant::vdp_ring::VdpRing<10>, $crate::plant::vdp_ring::VdpWave<10>;
            /// A ring of 10 Van der Pol oscillators.
            VdpRing20 => "vdp-ring-20", 20, $crate::plant::vdp_ring::VdpRing<20>, $crate::plant::vdp_ring::VdpWave<20>;
            /// A ring of 25 Van der Pol oscillators.
            VdpRing50 => "vdp-ring-50", 50, $crate::plant::vdp_ring::VdpRing<50>, $crate::plant::vdp_ring::VdpWave<50>;
            /// A plant declared as expressions, n = 1 ([`plant::expression`](crate::plant::expression)).
            Declared1 => "declared-1", 1, $crate::plant::expression::ExpressionPlant<1>, $crate::plant::expression::ExpressionReference<1>;
            /// A plant declared as expressions, n = 2.
            Declared2 => "declared-2", 2, $crate::plant::expression::ExpressionPlant<2>, $crate::plant::expression::ExpressionReference<2>;
            /// A plant declared as expressions, n = 3.
            Declared3 => "declared-3", 3, $crate::plant::expression::ExpressionPlant<3>, $crate::plant::expression::ExpressionReference<3>;
            /// A plant declared as expressions, n = 4.
            Declared4 => "declared-4", 4, $crate::plant::expression::ExpressionPlant<4>, $crate::plant::expression::ExpressionReference<4>;
            /// A plant declared as expressions, n = 5.
            Declared5 => "declared-5", 5, $crate::plant::expression::ExpressionPlant<5>, $crate::plant::expression::ExpressionReference<5>;
            /// A plant declared as expressions, n = 6.
            Declared6 => "declared-6", 6, $crate::plant::expression::ExpressionPlant<6>, $crate::plant::expression::ExpressionReference<6>;
            /// A plant declared as expressions, n = 10.
            Declared10 => "declared-10", 10, $crate::plant::expression::ExpressionPlant<10>, $crate::plant::expression::ExpressionReference<10>;
        ] }
    };
}

/// Defines [`PlantKind`] from the registry.
macro_rules! define_plant_kind {
    (() [$($(#[$doc:meta])* $variant:ident => $name:literal, $dimension:expr, $plant:ty, $reference:ty;)*]) => {
        /// Which plant (and reference) a configuration simulates: the field `plant`.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
        pub enum PlantKind {
            $($(#[$doc])* $variant,)*
        }

        named_enum!(PlantKind, "plant", { $(PlantKind::$variant => $name,)* });

        impl PlantKind {
            /// Every registered plant, in the registry's order.
            pub const ALL: &'static [PlantKind] = &[$(PlantKind::$variant,)*];
        }
    };
}

for_each_plant!([define_plant_kind]());

/// Evaluates `$body` with `$N`, `$P` and `$R` bound to the dimension, plant type and reference
/// type of the plant kind `$kind` (generated from the registry, [`for_each_plant!`]).
#[macro_export]
macro_rules! with_plant {
    ($kind:expr, |$N:ident, $P:ident, $R:ident| $body:expr) => {
        $crate::for_each_plant!([$crate::__with_plant_arms]($kind, $N, $P, $R, $body))
    };
}

/// The arms of [`with_plant!`], one per registered plant.
#[doc(hidden)]
#[macro_export]
macro_rules! __with_plant_arms {
    (($kind:expr, $N:ident, $P:ident, $R:ident, $body:expr)
     [$($(#[$doc:meta])* $variant:ident => $name:literal, $dimension:expr, $plant:ty, $reference:ty;)*]) => {
        match $kind {
            $($crate::plant::PlantKind::$variant => {
                const $N: usize = $dimension;
                type $P = $plant;
                type $R = $reference;
                $body
            })*
        }
    };
}

impl PlantKind {
    /// The plant's dimension `n` (also the network's input and output size).
    pub fn dimension(self) -> usize {
        with_plant!(self, |N, P, _R| <P as Plant<N>>::DIMENSION)
    }

    /// The plant's default initial state `x(0)`.
    pub fn default_x0(self) -> Vec<f64> {
        with_plant!(self, |N, P, _R| <P as Plant<N>>::default_x0().to_vec())
    }

    /// The configuration fields that hold this plant's and its reference's parameters.
    pub fn parameter_fields(self) -> &'static [&'static str] {
        with_plant!(self, |N, P, _R| <P as Plant<N>>::PARAMETER_FIELDS)
    }

    /// Whether this is a plant declared as expressions (`"declared-<n>"`).
    pub fn is_declared(self) -> bool {
        matches!(PlantParameters::of(self), PlantParameters::Declared(_))
    }

    /// The registered size a declared plant of `n` states runs as.
    pub fn declared(n: usize) -> Result<Self> {
        let declared = || Self::ALL.iter().copied().filter(|kind| kind.is_declared());
        declared().find(|kind| kind.dimension() == n).ok_or_else(|| EngineError::CountOutOfRange {
            field: "states",
            value: n,
            allowed: format!(
                "{} states (the compiled sizes of declared plants)",
                declared().map(|kind| kind.dimension().to_string()).collect::<Vec<_>>().join(", ")
            ),
        })
    }
}

/// `x_d_bar` of the configured reference (without a scenario's switching, which the certificate
/// adds).
pub fn reference_bound(config: &impl PlantConfig) -> f64 {
    with_plant!(config.plant(), |N, _P, R| <R as Reference<N>>::from_config(config).bound())
}

/// The configured plant's a-priori drift bound over `|x| <= radius`.
pub fn drift_bound(config: &impl PlantConfig, radius: f64) -> f64 {
    with_plant!(config.plant(), |N, P, _R| <P as Plant<N>>::from_config(config).drift_bound(radius))
}

/// The bounds supplied with a declared plant in place of the computed ones (none for a
/// compiled plant).
pub fn assumed_bounds(config: &impl PlantConfig) -> expression::AssumedBounds {
    config.declared().map(expression::Declared::assumed).unwrap_or_default()
}

/// `f(x)` of the configured plant at one point (for tests and users; the stepper holds its own
/// plant). `x` must have the plant's dimension.
pub fn drift_at(config: &impl PlantConfig, x: &[f64]) -> Vec<f64> {
    with_plant!(config.plant(), |N, P, _R| {
        let plant = <P as Plant<N>>::from_config(config);
        plant.drift(&Vector::<N>::from_column_slice(x)).as_slice().to_vec()
    })
}

/// `x_d(t)` and `x_d'(t)` of the configured reference (for tests and users).
pub fn reference_at(config: &impl PlantConfig, t: f64) -> (Vec<f64>, Vec<f64>) {
    with_plant!(config.plant(), |N, _P, R| {
        let reference = <R as Reference<N>>::from_config(config);
        (reference.position(t).as_slice().to_vec(), reference.velocity(t).as_slice().to_vec())
    })
}

// The contract every registered plant keeps (derivatives, bounds, the stepper, snapshots,
// batches): tests/plant_contract.rs, over PlantKind::ALL.

#[cfg(test)]
mod tests {
    use super::*;

    /// A plant's configuration that is not the run's `Config`: a table of its own fields.
    struct Table(PlantKind, &'static [(&'static str, f64)]);

    impl PlantConfig for Table {
        fn plant(&self) -> PlantKind {
            self.0
        }

        fn parameter(&self, name: &str) -> f64 {
            self.1.iter().find(|(field, _)| *field == name).map(|(_, value)| *value).expect("a field of the table")
        }

        fn math_library(&self) -> MathLibrary {
            MathLibrary::Portable
        }
    }

    #[test]
    fn a_plant_is_built_from_any_configuration_of_its_own_fields() {
        let lorenz = Table(
            PlantKind::Lorenz,
            &[
                ("lorenz_sigma", 2.0),
                ("lorenz_rho", 3.0),
                ("lorenz_beta", 4.0),
                ("lorenz_radius", 1.0),
                ("lorenz_frequency", 1.0),
                ("lorenz_height", 0.0),
            ],
        );
        assert_eq!(drift_at(&lorenz, &[1.0, 2.0, 3.0]), vec![2.0, 1.0 * (3.0 - 3.0) - 2.0, 2.0 - 12.0]);
        assert_eq!(reference_bound(&lorenz), (1.0f64 + 0.25).sqrt());
        let ring = Table(
            PlantKind::VdpRing4,
            &[("vdp_mu", 0.0), ("vdp_coupling", 0.0), ("vdp_amplitude", 1.0), ("vdp_frequency", 1.0)],
        );
        // mu = kappa = 0: two harmonic oscillators, q' = p, p' = -q.
        assert_eq!(drift_at(&ring, &[1.0, 2.0, 3.0, 4.0]), vec![2.0, -1.0, 4.0, -3.0]);
    }
}
