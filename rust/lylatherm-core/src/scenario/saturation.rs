//! Actuator limits (`docs/model.md`, section 6): each component of `u` saturates at `+-u_max`.
//! The anti-windup that answers them is the controller's (`crate::robust`), which reads the
//! deficit `u_sat - u_cmd` the stepper takes from this hook.

use super::{Ingredient, Numerics};
use crate::fields::define_blocks;
use crate::plant::{PlantConfig, Vector};
use crate::randomness::StreamId;
use crate::robust::terms::{Loop, Term, Terms};
use crate::robust::AntiWindup;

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

/// Saturation's term (`docs/model.md`, section 8.1): covered only with the augmented error, and
/// there only under the assumed deficit bound, whose `|e_D| <= deficit_bound / ke` joins
/// `x_d_bar` in the theorem's domain.
impl Term for ActuatorLimit {
    type Block = ActuatorLimitConfig;
    const NAME: &'static str = <Self as Ingredient>::NAME;

    fn is_active(block: &Self::Block, _constants: &Loop) -> bool {
        <Self as Ingredient>::is_active(block)
    }

    fn coverage(_block: &Self::Block, constants: &Loop) -> std::result::Result<(), &'static str> {
        if !matches!(constants.anti_windup, AntiWindup::Augmented | AntiWindup::AugmentedFreeze) {
            Err("the deficit u_sat - u_cmd enters the error equation and is not cancelled; covered with anti_windup = \"augmented\" or \"augmented-freeze\"")
        } else if !constants.deficit_bound.is_finite() {
            Err("the augmented error bounds (eps, theta~), but the theorem's domain for x needs |e| <= |eps| + sup |e_D|, and nothing bounds sup |e_D| <= sup |u_sat - u_cmd| / ke a priori; covered under the explicit hypothesis deficit_bound (an assumed sup |u_sat - u_cmd|)")
        } else {
            Ok(())
        }
    }

    fn add(_block: &Self::Block, constants: &Loop, covered: bool, terms: &mut Terms) {
        if covered {
            terms.domain_shift = constants.deficit_bound / constants.k_e;
        }
    }
}
