//! Plant changes (`docs/model.md`, section 6): one named plant parameter jumps at Poisson times
//! to values drawn uniformly in a range, or drifts linearly inside it; the plant and its
//! reference are rebuilt with the new value ([`crate::plant::WithParameter`]).

use super::{next_event, uniform, Ingredient, Numerics};
use crate::error::{EngineError, Result};
use crate::fields::define_blocks;
use crate::plant::{Plant, PlantConfig, PlantKind, Reference, WithParameter};
use crate::randomness::{Generator, StreamId};
use crate::robust::terms::{Loop, Term, Terms};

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

    /// On when the parameter moves: it jumps ([`PlantJumps`]) or drifts ([`PlantDrift`]). A named
    /// `change_field` with neither a rate nor a drift changes nothing (the plant keeps its own
    /// value), as the certificate counts it.
    fn is_active(config: &Self::Config) -> bool {
        config.jumps() || config.drifts()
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

impl PlantChangeConfig {
    /// Whether the parameter jumps: a field named and a rate.
    pub fn jumps(&self) -> bool {
        !self.change_field.is_empty() && self.change_rate > 0.0
    }

    /// Whether the parameter drifts: a field named and a drift.
    pub fn drifts(&self) -> bool {
        !self.change_field.is_empty() && self.change_drift != 0.0
    }

    /// The values the changing parameter is probed at: its own, and 65 points of `change_range`
    /// from end to end.
    fn probed_values(&self, plant: &impl PlantConfig) -> impl Iterator<Item = f64> {
        let (low, high) = self.change_range;
        let own = plant.parameter(&self.change_field);
        std::iter::once(own).chain((0..=PROBES).map(move |i| low + (high - low) * (i as f64 / PROBES as f64)))
    }

    /// `x_d_bar` over the values the parameter takes: the reference's own bound when no
    /// parameter moves, otherwise its largest over [`PlantChangeConfig::probed_values`] (exact for
    /// a bound convex in the parameter, as the registered references' are: radius, height and
    /// amplitude enter it through `|.|` and Euclidean norms, the frequencies not at all).
    pub fn reference_bound(&self, plant: &impl PlantConfig) -> f64 {
        let own = crate::plant::reference_bound(plant);
        if !(self.jumps() || self.drifts()) {
            return own;
        }
        self.probed_values(plant).fold(own, |bound, value| {
            bound.max(crate::plant::reference_bound(&WithParameter { base: plant, field: &self.change_field, value }))
        })
    }

    /// Whether the changing parameter is one of the reference's: `x_d(t)` or `x_d'(t)` differs
    /// between two of the probed values at one of 64 times over `[0, horizon]` (then a change
    /// moves `e` as well as `f`).
    pub fn moves_reference(&self, plant: &impl PlantConfig, horizon: f64) -> bool {
        if !(self.jumps() || self.drifts()) {
            return false;
        }
        let at = |value: f64, t: f64| {
            crate::plant::reference_at(&WithParameter { base: plant, field: &self.change_field, value }, t)
        };
        let times: Vec<f64> = (0..64).map(|i| horizon * (i as f64 / 63.0)).collect();
        let first: Vec<_> = times.iter().map(|&t| at(plant.parameter(&self.change_field), t)).collect();
        self.probed_values(plant).any(|value| times.iter().zip(&first).any(|(&t, seen)| at(value, t) != *seen))
    }
}

/// How many intervals of `change_range` the certificate probes the reference at.
const PROBES: usize = 64;

/// The jumps' term (`docs/model.md`, section 8.4): `theta*` jumps within the ball at Poisson
/// times; the jump-diffusion generator adds `lambda E[V(z + jump) - V(z)]`, a cross term
/// `2 lambda theta_bar / gamma |theta~|` and `2 lambda theta_bar^2 / gamma`. When the parameter
/// is one of the reference's, `x_d` jumps too, so `e` jumps by at most `Delta = 2 x_d_bar`
/// (both references within `x_d_bar`, the bound over the range): a cross term
/// `lambda Delta |e|` and `lambda Delta^2 / 2`, as for the reference's switches.
pub struct PlantJumps;

impl Term for PlantJumps {
    type Block = PlantChangeConfig;
    const NAME: &'static str = "plant_jumps";

    fn is_active(block: &Self::Block, _constants: &Loop) -> bool {
        block.jumps()
    }

    fn add(block: &Self::Block, constants: &Loop, _covered: bool, terms: &mut Terms) {
        let (rate, theta_bar, gamma) = (block.change_rate, constants.theta_bar, constants.gamma);
        terms.theta_cross += 2.0 * rate * theta_bar / gamma;
        terms.constant += 2.0 * rate * theta_bar * theta_bar / gamma;
        let jump = constants.reference_jump;
        if jump > 0.0 {
            terms.e_cross += rate * jump;
            terms.constant += 0.5 * rate * jump * jump;
        }
    }
}

/// The drift's term: none the certificate can write, so never covered.
pub struct PlantDrift;

impl Term for PlantDrift {
    type Block = PlantChangeConfig;
    const NAME: &'static str = "plant_drift";

    fn is_active(block: &Self::Block, _constants: &Loop) -> bool {
        block.drifts()
    }

    fn coverage(_block: &Self::Block, _constants: &Loop) -> std::result::Result<(), &'static str> {
        Err("the rate at which theta* moves with the parameter is not bounded by the configuration")
    }
}
