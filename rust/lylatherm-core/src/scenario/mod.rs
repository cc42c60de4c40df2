//! Scenario ingredients: what the world does to the closed loop beyond the paper's task
//! (`docs/model.md`, section 6), each a part of its own.
//!
//! - **Initial conditions** ([`initial`]): `x(0)` drawn around `x0`, the Kaiming weights scaled
//!   by a random factor (at construction).
//! - **Sensor noise** ([`sensor`]): the controller sees `x + n`, `n` white Gaussian.
//! - **Actuator limits** ([`saturation`]): each component of `u` saturates at `u_max`.
//! - **Disturbances** ([`disturbance`]): an additive `d(t)` in the plant: piecewise-constant
//!   events (steps or pulses at Poisson times with uniform amplitudes) plus band-limited noise
//!   (an Ornstein-Uhlenbeck process).
//! - **Plant changes** ([`change`]): one named plant parameter jumps at Poisson times to uniform
//!   values within a range, or drifts linearly.
//! - **Switching references** ([`switching`]): the reference's amplitude and frequency switch at
//!   Poisson times, with its phase continuous and `x_d'` analytic.
//!
//! An ingredient is one file: its rows of the configuration table (a `<part>_fields!` macro, so
//! [`crate::config_fields!`] and the Python binding see them with no second edit), the block
//! they make (its configuration struct), its state (part of a run's snapshot), its streams'
//! fixed identities, and its hooks into the step ([`Ingredient`]: measure, control, dynamics,
//! reference, between steps). The registry is [`crate::scenario_fields!`]: one entry per
//! ingredient, from which [`ScenarioConfig`], [`Scenario`], [`Active`] and the dispatch of every
//! hook are generated.
//!
//! Every ingredient is off by default and then draws nothing and changes no arithmetic, so the
//! paper's task keeps its bits. Each draws from streams of its own ([`crate::randomness`]), so
//! turning one on shifts none of the others.

use crate::error::Result;
use crate::math::MathLibrary;
use crate::plant::{Plant, PlantConfig, PlantKind, Reference, Vector};
use crate::randomness::{Generator, StreamId};
use rand::RngExt;

pub mod change;
pub mod disturbance;
pub mod initial;
pub mod saturation;
pub mod sensor;
pub mod switching;

/// The registry of scenario ingredients: each entry is an ingredient's `<part>_fields!` macro
/// (defined in its file, next to its state and hooks), in the order of the configuration table
/// and of the snapshot. Adding an ingredient is its file, its `pub mod` line above and its entry
/// here; a new entry changes the snapshot's layout, which `tests/snapshot.rs` makes a version bump.
#[macro_export]
#[doc(hidden)]
macro_rules! scenario_fields {
    ($callback:ident { $($rows:tt)* } $($rest:ident)*) => {
        $crate::chain_fields! { $callback { $($rows)* }
            initial_fields
            sensor_fields
            saturation_fields
            disturbance_fields
            change_fields
            switching_fields
            $($rest)*
        }
    };
}

/// What the scenario's hooks need from the run's numerics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Numerics {
    /// The Euler-Maruyama step `dt` (s).
    pub dt: f64,
    /// Where `exp` and `ln` come from.
    pub math: MathLibrary,
}

/// A scenario ingredient: its state (this type, part of a run's snapshot), its configuration
/// block, its streams and its hooks into the step. Each hook's default does nothing, so an
/// ingredient writes only the hooks it has; a hook runs only while the ingredient is active.
pub trait Ingredient: Sized {
    /// The ingredient's configuration block.
    type Config;

    /// The ingredient's name (the certificate and the docs use it).
    const NAME: &'static str;

    /// Its streams' fixed identities (never reused: `scenario::tests` checks that no two
    /// streams of a run share one).
    const STREAMS: &'static [StreamId];

    /// Whether the hook [`Ingredient::measure`] changes what the controller sees.
    const MEASURES: bool = false;

    /// Whether `config` switches the ingredient on.
    fn is_active(config: &Self::Config) -> bool;

    /// Checks the block's fields against each other and the configured plant (the field-by-field
    /// ranges are the table's).
    fn validate(config: &Self::Config, plant: PlantKind) -> Result<()> {
        let _ = (config, plant);
        Ok(())
    }

    /// The ingredient's state at `t = 0` for a run of dimension `n` from `seed`; `plant` holds the
    /// plant's parameters.
    fn new(config: &Self::Config, numerics: Numerics, plant: &impl PlantConfig, seed: u64, n: usize) -> Self;

    /// Whether a decoded state fits a run of dimension `n` (its vectors' lengths, finite values).
    fn fits(&self, n: usize) -> bool {
        let _ = n;
        true
    }

    /// At construction: draws the initial state `x0` and the initial weights' scale, in place.
    fn initial_conditions(config: &Self::Config, numerics: Numerics, seed: u64, x0: &mut [f64], scale: &mut f64) {
        let _ = (config, numerics, seed, x0, scale);
    }

    /// What the controller measures, given the state `x` (or what an earlier ingredient made of it).
    #[inline]
    fn measure<const N: usize>(&self, x: Vector<N>) -> Vector<N> {
        x
    }

    /// Limits the commanded control `u` in place; `true` when it changed.
    #[inline]
    fn control<const N: usize>(&self, config: &Self::Config, u: &mut Vector<N>) -> bool {
        let _ = (config, u);
        false
    }

    /// The plant's rate `f(x) + u` with what the ingredient adds to it.
    #[inline]
    fn dynamics<const N: usize>(&self, rate: Vector<N>) -> Vector<N> {
        rate
    }

    /// `(x_d(t), x_d'(t))` when the ingredient replaces the reference's own.
    #[inline]
    fn reference<const N: usize, R: Reference<N>>(&self, reference: &R, t: f64) -> Option<(Vector<N>, Vector<N>)> {
        let _ = (reference, t);
        None
    }

    /// Between step `k` and step `k + 1`, at time `t_next`; `plant` and `reference` may be rebuilt.
    #[inline]
    fn advance<const N: usize, P: Plant<N>, R: Reference<N>>(
        &mut self,
        config: &Self::Config,
        numerics: Numerics,
        plant_config: &impl PlantConfig,
        t_next: f64,
        world: (&mut P, &mut R),
    ) {
        let _ = (config, numerics, plant_config, t_next, world);
    }

    /// `plant` and `reference` as the ingredient's state has them (after a snapshot is restored).
    fn rebuild<const N: usize, P: Plant<N>, R: Reference<N>>(
        &self,
        config: &Self::Config,
        plant_config: &impl PlantConfig,
        world: (&mut P, &mut R),
    ) {
        let _ = (config, plant_config, world);
    }
}

/// Generates, from the registry's rows, the scenario's configuration block, its state, the
/// active flags and the dispatch of every hook to the ingredients in registry order.
macro_rules! define_scenario {
    ($(@scenario $part:ident: $State:ident, $Block:ident {
        $($name:ident: $ty:ty = $default:expr, $check:expr, $doc:literal;)*
    })*) => {
        /// The scenario's block of the configuration: one block per ingredient.
        #[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
        pub struct ScenarioConfig {
            $(#[doc = concat!("The ", stringify!($part), " ingredient's block.")] pub $part: $part::$Block,)*
        }

        /// Which ingredients a configuration switches on (decided once, so the step branches
        /// on flags).
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub struct Active {
            $(#[doc = concat!("The ", stringify!($part), " ingredient is on.")] pub $part: bool,)*
        }

        /// The state of every scenario ingredient of one run (part of its snapshot).
        #[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
        pub struct Scenario {
            $(#[doc = concat!("The ", stringify!($part), " ingredient's state.")] pub $part: $part::$State,)*
        }

        impl Active {
            /// No ingredient on (the paper's task).
            pub const NONE: Active = Active { $($part: false,)* };

            /// The ingredients `config` switches on.
            pub fn of(config: &ScenarioConfig) -> Self {
                Self { $($part: <$part::$State as Ingredient>::is_active(&config.$part),)* }
            }

            /// The names of the active ingredients, in registry order.
            pub fn names(self) -> Vec<&'static str> {
                let mut names = Vec::new();
                $(if self.$part { names.push(<$part::$State as Ingredient>::NAME); })*
                names
            }
        }

        impl ScenarioConfig {
            /// Checks every ingredient's block (the conditions between the scenario and the
            /// other blocks are [`crate::Config::validate`]'s).
            pub fn validate(&self, plant: PlantKind) -> Result<()> {
                $(<$part::$State as Ingredient>::validate(&self.$part, plant)?;)*
                Ok(())
            }
        }

        impl Scenario {
            /// Every ingredient's name, in registry order.
            pub const NAMES: &'static [&'static str] = &[$(<$part::$State as Ingredient>::NAME,)*];

            /// Every ingredient's streams, in registry order.
            pub const STREAMS: &'static [&'static [StreamId]] = &[$(<$part::$State as Ingredient>::STREAMS,)*];

            /// The scenario of a run of dimension `n` from `seed` at `t = 0`.
            pub fn new(
                config: &ScenarioConfig,
                numerics: Numerics,
                plant: &impl PlantConfig,
                seed: u64,
                n: usize,
            ) -> Self {
                Self { $($part: <$part::$State as Ingredient>::new(&config.$part, numerics, plant, seed, n),)* }
            }

            /// Whether a decoded scenario fits a run of dimension `n`.
            pub fn fits(&self, n: usize) -> bool {
                true $(&& self.$part.fits(n))*
            }

            /// Draws `x(0)` around `x0` and the initial weight scale (`(x0, 1)` when no
            /// ingredient draws them).
            pub fn initial_conditions(
                config: &ScenarioConfig,
                numerics: Numerics,
                x0: &[f64],
                seed: u64,
            ) -> (Vec<f64>, f64) {
                let (mut x0, mut scale) = (x0.to_vec(), 1.0);
                $(<$part::$State as Ingredient>::initial_conditions(&config.$part, numerics, seed, &mut x0, &mut scale);)*
                (x0, scale)
            }

            /// What the controller measures of `x`, or `None` when no active ingredient changes it.
            #[inline(always)]
            pub fn measured<const N: usize>(&self, active: Active, x: Vector<N>) -> Option<Vector<N>> {
                let mut seen: Option<Vector<N>> = None;
                $(if <$part::$State as Ingredient>::MEASURES && active.$part {
                    seen = Some(self.$part.measure(seen.unwrap_or(x)));
                })*
                seen
            }

            /// Limits the commanded control `u` in place; `true` when an ingredient changed it.
            #[inline(always)]
            pub fn control<const N: usize>(&self, config: &ScenarioConfig, active: Active, u: &mut Vector<N>) -> bool {
                let mut changed = false;
                $(if active.$part {
                    changed |= self.$part.control(&config.$part, u);
                })*
                changed
            }

            /// The plant's rate `f(x) + u` with what the active ingredients add to it.
            #[inline(always)]
            pub fn dynamics<const N: usize>(&self, active: Active, rate: Vector<N>) -> Vector<N> {
                let mut rate = rate;
                $(if active.$part {
                    rate = self.$part.dynamics(rate);
                })*
                rate
            }

            /// `(x_d(t), x_d'(t))` of `reference` under the active ingredients.
            #[inline(always)]
            pub fn reference_at<const N: usize, R: Reference<N>>(
                &self,
                active: Active,
                reference: &R,
                t: f64,
            ) -> (Vector<N>, Vector<N>) {
                $(if active.$part {
                    if let Some(desired) = self.$part.reference(reference, t) {
                        return desired;
                    }
                })*
                reference.position_and_velocity(t)
            }

            /// Everything that happens between step `k` and step `k + 1` at time `t_next`.
            #[inline(always)]
            pub fn advance<const N: usize, P: Plant<N>, R: Reference<N>>(
                &mut self,
                config: &ScenarioConfig,
                numerics: Numerics,
                plant_config: &impl PlantConfig,
                active: Active,
                t_next: f64,
                (plant, reference): (&mut P, &mut R),
            ) {
                $(if active.$part {
                    self.$part.advance(&config.$part, numerics, plant_config, t_next, (&mut *plant, &mut *reference));
                })*
            }

            /// `plant` and `reference` as the ingredients' state has them (after a restore).
            pub fn rebuild<const N: usize, P: Plant<N>, R: Reference<N>>(
                &self,
                config: &ScenarioConfig,
                plant_config: &impl PlantConfig,
                (plant, reference): (&mut P, &mut R),
            ) {
                $(self.$part.rebuild(&config.$part, plant_config, (&mut *plant, &mut *reference));)*
            }
        }
    };
}

crate::scenario_fields! { define_scenario {} }

impl Active {
    /// Whether any ingredient is on.
    #[inline]
    pub fn any(self) -> bool {
        self != Active::NONE
    }
}

impl Scenario {
    /// `|d|` now (0 without the disturbance ingredient).
    pub fn disturbance_norm(&self) -> f64 {
        self.disturbance.norm()
    }

    /// The changing plant parameter's current value (NaN when none changes).
    pub fn plant_parameter(&self) -> f64 {
        self.change.parameter
    }

    /// The switching reference's current amplitude and frequency factors.
    pub fn reference_factors(&self) -> (f64, f64) {
        (self.switching.amplitude, self.switching.frequency)
    }
}

/// A time `Exp(rate)` after `now` (never, when `rate = 0`).
pub(crate) fn next_event(rng: &mut Generator, now: f64, rate: f64, math: MathLibrary) -> f64 {
    if rate > 0.0 {
        // 1 - U in (0, 1], so the log is finite.
        let u: f64 = 1.0 - rng.random::<f64>();
        now - math.ln(u) / rate
    } else {
        f64::INFINITY
    }
}

/// `U(low, high)` from `rng`.
pub(crate) fn uniform(rng: &mut Generator, (low, high): (f64, f64)) -> f64 {
    low + (high - low) * rng.random::<f64>()
}

/// A scratch buffer: never part of the state, so every two are equal.
#[derive(Debug, Clone, Default)]
pub(crate) struct Scratch(pub(crate) Vec<f64>);

impl PartialEq for Scratch {
    fn eq(&self, _other: &Self) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every stream of a run has its own fixed identity: the weights', the Wiener increments',
    /// the Brownian bridge's and every ingredient's (each number's first words are pinned by
    /// `randomness::tests::streams_keep_their_identities`).
    #[test]
    fn every_stream_has_its_own_fixed_identity() {
        let mut ids: Vec<u32> = vec![StreamId::WEIGHTS.0, StreamId::NOISE.0, StreamId::BRIDGE.0];
        ids.extend(Scenario::STREAMS.iter().flat_map(|streams| streams.iter().map(|s| s.0)));
        let count = ids.len();
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(ids.len(), count, "two streams share an identity: {ids:?}");
    }

    #[test]
    fn no_ingredient_is_active_by_default() {
        assert_eq!(Active::of(&ScenarioConfig::default()), Active::NONE);
        assert!(Active::NONE.names().is_empty());
        assert_eq!(Scenario::NAMES.len(), 6);
    }
}
