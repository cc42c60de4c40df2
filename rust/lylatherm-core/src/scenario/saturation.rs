//! Actuator limits (`docs/model.md`, section 6): each component of `u` saturates at `+-u_max`.
//! The anti-windup that answers them is the controller's (`crate::robust`), which reads the
//! deficit `u_sat - u_cmd` the stepper takes from this hook.

use super::{Ingredient, Numerics};
use crate::fields::define_blocks;
use crate::plant::{PlantConfig, Vector};
use crate::randomness::StreamId;

/// The ingredient's rows of the configuration table (see [`crate::scenario_fields!`]).
#[macro_export]
#[doc(hidden)]
macro_rules! saturation_fields {
    ($callback:ident { $($rows:tt)* } $($rest:ident)*) => {
        $crate::chain_fields! { $callback { $($rows)*
            @scenario saturation: ActuatorLimit, ActuatorLimitConfig {
                u_max: f64 = f64::INFINITY, $crate::fields::Check::PositiveOrInfinite,
                    "Actuator limit: each component of u saturates at +-u_max (inf: no limit).";
            }
        } $($rest)* }
    };
}

crate::saturation_fields! { define_blocks {} }

/// The actuator limit has no state and draws nothing.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct ActuatorLimit;

impl Ingredient for ActuatorLimit {
    type Config = ActuatorLimitConfig;
    const NAME: &'static str = "saturation";
    const STREAMS: &'static [StreamId] = &[];

    fn is_active(config: &Self::Config) -> bool {
        config.u_max.is_finite()
    }

    fn new(_config: &Self::Config, _numerics: Numerics, _plant: &impl PlantConfig, _seed: u64, _n: usize) -> Self {
        ActuatorLimit
    }

    /// `u_i <- clamp(u_i, -u_max, u_max)`.
    #[inline]
    fn control<const N: usize>(&self, config: &Self::Config, u: &mut Vector<N>) -> bool {
        let limited = u.map(|v| v.clamp(-config.u_max, config.u_max));
        let saturated = limited != *u;
        *u = limited;
        saturated
    }
}
