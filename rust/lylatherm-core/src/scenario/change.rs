//! Plant changes (`docs/model.md`, section 6): one named plant parameter jumps at Poisson times
//! to values drawn uniformly in a range, or drifts linearly inside it; the plant and its
//! reference are rebuilt with the new value ([`crate::plant::WithParameter`]).

use super::{next_event, uniform, Ingredient, Numerics};
use crate::error::{EngineError, Result};
use crate::fields::define_blocks;
use crate::plant::{Plant, PlantConfig, PlantKind, Reference, WithParameter};
use crate::randomness::{Generator, StreamId};

/// The ingredient's rows of the configuration table (see [`crate::scenario_fields!`]).
#[macro_export]
#[doc(hidden)]
macro_rules! change_fields {
    ($callback:ident { $($rows:tt)* } $($rest:ident)*) => {
        $crate::chain_fields! { $callback { $($rows)*
            @scenario change: PlantChange, PlantChangeConfig {
                change_field: String = String::new(), $crate::fields::Check::Any,
                    "Plant changes: the plant parameter field that changes (for example \"paper_a1\" or \"lorenz_rho\"; empty: none).";
                change_rate: f64 = 0.0, $crate::fields::Check::Range(0.0, 1e6), "Plant changes: jumps per second (Poisson), each to a value drawn uniformly in change_range.";
                change_range: (f64, f64) = (0.0, 0.0), $crate::fields::Check::Any, "Plant changes: the range [low, high] of the changing parameter's values.";
                change_drift: f64 = 0.0, $crate::fields::Check::Range(-1e6, 1e6), "Plant changes: a linear drift of the parameter (units per second), kept inside change_range.";
            }
        } $($rest)* }
    };
}

crate::change_fields! { define_blocks {} }

/// The changing parameter's state.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PlantChange {
    /// The current value of the changing plant parameter (NaN when none changes).
    pub parameter: f64,
    /// When the parameter next jumps (s).
    pub next_change: f64,
    /// The jumps' stream: their times and values.
    pub stream: Generator,
}

/// The jumps' times and values.
const STREAM: StreamId = StreamId(6);

impl Ingredient for PlantChange {
    type Config = PlantChangeConfig;
    const NAME: &'static str = "plant_change";
    const STREAMS: &'static [StreamId] = &[STREAM];

    fn is_active(config: &Self::Config) -> bool {
        !config.change_field.is_empty()
    }

    fn validate(config: &Self::Config, plant: PlantKind) -> Result<()> {
        let (c_low, c_high) = config.change_range;
        crate::error::check_range("change_range.low", c_low, -1e6, 1e6)?;
        crate::error::check_range("change_range.high", c_high, c_low, 1e6)?;
        if config.change_field.is_empty() {
            if config.change_rate > 0.0 || config.change_drift != 0.0 {
                return Err(EngineError::OutOfRange {
                    field: if config.change_rate > 0.0 { "change_rate" } else { "change_drift" },
                    value: if config.change_rate > 0.0 { config.change_rate } else { config.change_drift },
                    allowed: "0 while change_field is empty (name the plant parameter that changes)".into(),
                });
            }
        } else if !plant.is_declared() && !plant.parameter_fields().contains(&config.change_field.as_str()) {
            // (A declared plant's parameters are its declaration's: Config::validate checks them.)
            return Err(EngineError::UnknownName {
                field: "change_field",
                value: config.change_field.clone(),
                allowed: format!(
                    "\"\" or a parameter of the {} plant ({})",
                    plant.name(),
                    plant.parameter_fields().join(", ")
                )
                .into(),
            });
        }
        Ok(())
    }

    fn new(config: &Self::Config, numerics: Numerics, plant: &impl PlantConfig, seed: u64, _n: usize) -> Self {
        let mut stream = STREAM.generator(seed);
        let parameter = if config.change_field.is_empty() { f64::NAN } else { plant.parameter(&config.change_field) };
        let next_change = next_event(&mut stream, 0.0, config.change_rate, numerics.math);
        Self { parameter, next_change, stream }
    }

    /// A jump when its time has come, then the drift `dt change_drift` kept inside the range;
    /// the plant is rebuilt when either moved the parameter.
    fn advance<const N: usize, P: Plant<N>, R: Reference<N>>(
        &mut self,
        config: &Self::Config,
        numerics: Numerics,
        plant_config: &impl PlantConfig,
        t_next: f64,
        world: (&mut P, &mut R),
    ) {
        let mut changed = false;
        if t_next >= self.next_change {
            self.parameter = uniform(&mut self.stream, config.change_range);
            self.next_change = next_event(&mut self.stream, t_next, config.change_rate, numerics.math);
            changed = true;
        }
        if config.change_drift != 0.0 {
            let (low, high) = config.change_range;
            self.parameter = (self.parameter + config.change_drift * numerics.dt).clamp(low, high);
            changed = true;
        }
        if changed {
            self.rebuild(config, plant_config, world);
        }
    }

    /// `plant` and `reference` with the changing parameter at its current value (nothing when
    /// no parameter changes).
    fn rebuild<const N: usize, P: Plant<N>, R: Reference<N>>(
        &self,
        config: &Self::Config,
        plant_config: &impl PlantConfig,
        (plant, reference): (&mut P, &mut R),
    ) {
        if self.parameter.is_finite() && !config.change_field.is_empty() {
            let changed = WithParameter { base: plant_config, field: &config.change_field, value: self.parameter };
            *plant = P::from_config(&changed);
            *reference = R::from_config(&changed);
        }
    }
}
