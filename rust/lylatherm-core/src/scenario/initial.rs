//! Initial conditions (`docs/model.md`, section 6): `x(0)` drawn uniformly within
//! `x0 +- x0_spread` and the Kaiming initial weights scaled by a log-uniform factor, at every run,
//! from a stream of their own.

use super::{uniform, Ingredient, Numerics};
use crate::error::Result;
use crate::fields::define_blocks;
use crate::plant::{PlantConfig, PlantKind};
use crate::randomness::StreamId;
use crate::robust::terms::{Loop, Term};

/// The ingredient's rows of the configuration table (see [`crate::scenario_fields!`]).
#[macro_export]
#[doc(hidden)]
macro_rules! initial_fields {
    ($callback:ident { $($rows:tt)* } $($rest:ident)*) => {
        $crate::chain_fields! { $callback { $($rows)*
            @scenario initial: InitialConditions, InitialConditionsConfig {
                x0_spread: f64 = 0.0, $crate::fields::Check::Range(0.0, 1e6),
                    "Initial conditions: each coordinate of x(0) is drawn uniformly within x0 +- x0_spread at every run (0: x0 itself).";
                weight_scale_range: (f64, f64) = (1.0, 1.0), $crate::fields::Check::Any,
                    "Initial conditions: the Kaiming initial weights are multiplied by a factor drawn log-uniformly in [low, high] at every run ((1, 1): unscaled).";
            }
        } $($rest)* }
    };
}

crate::initial_fields! { define_blocks {} }

/// The initial conditions draw at construction only: no state between steps.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct InitialConditions;

/// `x(0)` and the initial weight scale.
const STREAM: StreamId = StreamId(2);

impl Ingredient for InitialConditions {
    type Config = InitialConditionsConfig;
    const NAME: &'static str = "initial_conditions";
    const STREAMS: &'static [StreamId] = &[STREAM];

    fn is_active(config: &Self::Config) -> bool {
        config.x0_spread > 0.0 || config.weight_scale_range != (1.0, 1.0)
    }

    fn validate(config: &Self::Config, _plant: PlantKind) -> Result<()> {
        let (low, high) = config.weight_scale_range;
        crate::error::check_positive("weight_scale_range.low", low, 1e3)?;
        crate::error::check_range("weight_scale_range.high", high, low, 1e3)
    }

    fn new(_config: &Self::Config, _numerics: Numerics, _plant: &impl PlantConfig, _seed: u64, _n: usize) -> Self {
        InitialConditions
    }

    /// Each coordinate of `x0` moved by `U(-x0_spread, x0_spread)`, then the scale
    /// `exp(U(ln low, ln high))` (`low` itself when `low = high`), in that order from the stream.
    fn initial_conditions(config: &Self::Config, numerics: Numerics, seed: u64, x0: &mut [f64], scale: &mut f64) {
        let mut rng = STREAM.generator(seed);
        if config.x0_spread > 0.0 {
            for v in x0.iter_mut() {
                *v += uniform(&mut rng, (-config.x0_spread, config.x0_spread));
            }
        }
        let (low, high) = config.weight_scale_range;
        let math = numerics.math;
        *scale = if low == high { low } else { math.exp(uniform(&mut rng, (math.ln(low), math.ln(high)))) };
    }
}

/// Only `V(z(0))` changes: the whole condition's `|z(0)|` takes `x0_spread`
/// (`certificate::WholeCondition::initial_norm`); no term in `LV`.
impl Term for InitialConditions {
    type Block = InitialConditionsConfig;
    const NAME: &'static str = <Self as Ingredient>::NAME;

    fn is_active(block: &Self::Block, _constants: &Loop) -> bool {
        <Self as Ingredient>::is_active(block)
    }
}
