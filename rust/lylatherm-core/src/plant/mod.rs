//! The controlled system: a [`Plant`] `x' = f(x) + g(x) u` with `g = I` (eq. dynamical system)
//! and the [`Reference`] `x_d(t)` it tracks (Assumption: bounded desired trajectory).
//!
//! Each plant is a struct with named parameters, built from its configuration fields
//! (`paper_a1`, `lorenz_rho`, ...), so a scenario can change them and a snapshot carries them.
//! The dimension `N` is a const generic: the stepper is compiled once per plant, and the paper
//! plant's code is the same arithmetic as a plant written with literal coefficients.
//!
//! The plants, chosen by the configuration field `plant`:
//! - `"paper"` ([`paper`]): the five-dimensional plant and trajectory of the paper's Simulation
//!   section;
//! - `"lorenz"` ([`lorenz`]): the Lorenz system (n = 3) tracking a periodic orbit.

use crate::config::Config;
use crate::fields::named_enum;
use nalgebra::SVector;

pub mod lorenz;
pub mod paper;

/// A plant state, tracking error, control input or any other `n`-vector.
pub type Vector<const N: usize> = SVector<f64, N>;

/// A control-affine plant `x' = f(x) + u` (eq. dynamical system with `g = I`): the drift `f`
/// is what the network learns to cancel.
pub trait Plant<const N: usize>: Clone + std::fmt::Debug + Send + Sync + 'static {
    /// The plant's dimension `n` (also the network's input and output size).
    const DIMENSION: usize = N;

    /// The default initial state `x(0)` (what setting the field `plant` puts into `x0`).
    const X0: [f64; N];

    /// The configuration fields that hold this plant's and its reference's parameters.
    const PARAMETER_FIELDS: &'static [&'static str];

    /// The plant with the parameters of `config` (its own named fields).
    fn from_config(config: &Config) -> Self;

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
    fn from_config(config: &Config) -> Self;

    /// `x_d(t)`.
    fn position(&self, t: f64) -> Vector<N>;

    /// `x_d'(t)`, analytic.
    fn velocity(&self, t: f64) -> Vector<N>;

    /// `x_d_bar >= sup_t |x_d(t)|` (the certificate bounds `|e| <= |x| + x_d_bar`).
    fn bound(&self) -> f64;

    /// `x_d_dot_bar >= sup_t |x_d'(t)|`.
    fn velocity_bound(&self) -> f64;
}

/// The plant registry: one line per plant, `Variant => "name", module, PlantType,
/// ReferenceType;` (its dimension is the module's `DIMENSION`). `for_each_plant!([callback]
/// (args))` hands `(args)` and the list to `callback!`; from it come [`PlantKind`] (and its
/// names), [`with_plant!`], and the variants of `simulation::Simulation`. Adding a plant is its
/// own file (`plant/<module>.rs`, with `pub mod` below) and one line here.
#[macro_export]
macro_rules! for_each_plant {
    ([$($callback:tt)*] $args:tt) => {
        $($callback)*! { $args [
            /// The paper's five-dimensional plant and desired trajectory ([`plant::paper`](crate::plant::paper)).
            Paper => "paper", paper, PaperPlant, PaperReference;
            /// The Lorenz system tracking a periodic orbit ([`plant::lorenz`](crate::plant::lorenz)).
            Lorenz => "lorenz", lorenz, LorenzPlant, LorenzReference;
        ] }
    };
}

/// Defines [`PlantKind`] from the registry.
macro_rules! define_plant_kind {
    (() [$($(#[$doc:meta])* $variant:ident => $name:literal, $module:ident, $plant:ident, $reference:ident;)*]) => {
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
     [$($(#[$doc:meta])* $variant:ident => $name:literal, $module:ident, $plant:ident, $reference:ident;)*]) => {
        match $kind {
            $($crate::plant::PlantKind::$variant => {
                const $N: usize = $crate::plant::$module::DIMENSION;
                type $P = $crate::plant::$module::$plant;
                type $R = $crate::plant::$module::$reference;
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
        with_plant!(self, |N, P, _R| <P as Plant<N>>::X0.to_vec())
    }

    /// The configuration fields that hold this plant's and its reference's parameters.
    pub fn parameter_fields(self) -> &'static [&'static str] {
        with_plant!(self, |N, P, _R| <P as Plant<N>>::PARAMETER_FIELDS)
    }
}

/// `x_d_bar` of the configured reference: its own bound, times the largest amplitude factor when
/// the reference switches (`docs/model.md`, section 6).
pub fn reference_bound(config: &Config) -> f64 {
    let bound = with_plant!(config.plant, |N, _P, R| <R as Reference<N>>::from_config(config).bound());
    if config.reference_switch_rate > 0.0 {
        bound * config.reference_amplitude_range.1
    } else {
        bound
    }
}

/// The configured plant's a-priori drift bound over `|x| <= radius`.
pub fn drift_bound(config: &Config, radius: f64) -> f64 {
    with_plant!(config.plant, |N, P, _R| <P as Plant<N>>::from_config(config).drift_bound(radius))
}

/// `f(x)` of the configured plant at one point (for tests and users; the stepper holds its own
/// plant). `x` must have the plant's dimension.
pub fn drift_at(config: &Config, x: &[f64]) -> Vec<f64> {
    with_plant!(config.plant, |N, P, _R| {
        let plant = <P as Plant<N>>::from_config(config);
        plant.drift(&Vector::<N>::from_column_slice(x)).as_slice().to_vec()
    })
}

/// `x_d(t)` and `x_d'(t)` of the configured reference (for tests and users).
pub fn reference_at(config: &Config, t: f64) -> (Vec<f64>, Vec<f64>) {
    with_plant!(config.plant, |N, _P, R| {
        let reference = <R as Reference<N>>::from_config(config);
        (reference.position(t).as_slice().to_vec(), reference.velocity(t).as_slice().to_vec())
    })
}

// The contract every registered plant keeps (derivatives, bounds, the stepper, snapshots,
// batches): tests/plant_contract.rs, over PlantKind::ALL.
