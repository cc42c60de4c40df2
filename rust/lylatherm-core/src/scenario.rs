//! Scenario ingredients: what the world does to the closed loop beyond the paper's task
//! (`docs/model.md`, section 6).
//!
//! - **Initial conditions**: `x(0)` drawn around `x0`, the Kaiming weights scaled by a random
//!   factor (at construction).
//! - **Sensor noise**: the controller sees `x + n`, `n` white Gaussian.
//! - **Actuator limits**: each component of `u` saturates at `u_max`.
//! - **Disturbances**: an additive `d(t)` in the plant: piecewise-constant events (steps or
//!   pulses at Poisson times with uniform amplitudes) plus band-limited noise (an
//!   Ornstein-Uhlenbeck process).
//! - **Plant changes**: one named plant parameter jumps at Poisson times to uniform values within
//!   a range, or drifts linearly.
//! - **Switching references**: the reference's amplitude and frequency switch at Poisson times,
//!   with its phase continuous and `x_d'` analytic.
//!
//! Every ingredient is off by default and then draws nothing and changes no arithmetic, so the
//! paper's task keeps its bits. Each draws from its own stream ([`crate::randomness`]), so
//! turning one on shifts none of the others.

use crate::error::Result;
use crate::math::MathLibrary;
use crate::plant::{Plant, PlantConfig, PlantKind, Reference, Vector, WithParameter};
use crate::randomness::{fill_standard_normals, scenario_stream, Generator, ScenarioStream};
use rand::RngExt;

/// The scenario's block of the configuration: the fields of its ingredients (`docs/model.md`,
/// section 6; each row's meaning is in `config_fields!`), with the run's step and math library.
/// [`crate::Config::scenario`] builds it from the flat fields users set.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioConfig {
    /// Initial conditions: `x(0)` drawn within `x0 +- x0_spread`.
    pub x0_spread: f64,
    /// Initial conditions: the range of the initial weights' log-uniform scale.
    pub weight_scale_range: (f64, f64),
    /// Sensor noise: its standard deviation per coordinate and step.
    pub sensor_noise_std: f64,
    /// Actuator limit per component of `u` (`inf`: none).
    pub u_max: f64,
    /// Disturbance events per second (Poisson).
    pub disturbance_rate: f64,
    /// Disturbance events: the amplitude of each coordinate.
    pub disturbance_amplitude: f64,
    /// Disturbance events: how long each lasts (s).
    pub disturbance_duration: f64,
    /// Band-limited disturbance: its stationary standard deviation.
    pub disturbance_noise_std: f64,
    /// Band-limited disturbance: its corner frequency (Hz).
    pub disturbance_noise_bandwidth: f64,
    /// Plant changes: the plant parameter field that changes (empty: none).
    pub change_field: String,
    /// Plant changes: jumps per second (Poisson).
    pub change_rate: f64,
    /// Plant changes: the range of the parameter's values.
    pub change_range: (f64, f64),
    /// Plant changes: a linear drift of the parameter (units per second).
    pub change_drift: f64,
    /// Switching reference: switches per second (Poisson).
    pub reference_switch_rate: f64,
    /// Switching reference: the range of the amplitude factor.
    pub reference_amplitude_range: (f64, f64),
    /// Switching reference: the range of the frequency factor.
    pub reference_frequency_range: (f64, f64),
    /// The Euler-Maruyama step `dt` (s).
    pub dt: f64,
    /// Where `exp` and `ln` come from.
    pub math_library: MathLibrary,
}

/// The state of every scenario ingredient of one run (part of its snapshot).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Scenario {
    /// The sensor noise `n_k` of the current step, drawn one step ahead (zeros when off).
    pub sensor_noise: Vec<f64>,
    /// The event part of the disturbance.
    pub disturbance_event: Vec<f64>,
    /// When the current disturbance event ends (s).
    pub disturbance_until: f64,
    /// When the next disturbance event starts (s).
    pub next_disturbance: f64,
    /// The band-limited part of the disturbance (the Ornstein-Uhlenbeck state).
    pub disturbance_noise: Vec<f64>,
    /// The current value of the changing plant parameter (NaN when none changes).
    pub parameter: f64,
    /// When the plant parameter next jumps (s).
    pub next_change: f64,
    /// The reference's current amplitude and frequency factors.
    pub reference_amplitude: f64,
    /// See `reference_amplitude`.
    pub reference_frequency: f64,
    /// The reference's phase at the last switch and the time of that switch (s).
    pub reference_phase: (f64, f64),
    /// When the reference next switches (s).
    pub next_switch: f64,
    /// The streams of the ingredients, in [`ScenarioStream`] order.
    pub streams: Vec<Generator>,
    /// Scratch for the band-limited noise's draws (not part of the state).
    #[serde(skip)]
    scratch: Scratch,
}

/// A scratch buffer: never part of the state, so every two are equal.
#[derive(Debug, Clone, Default)]
struct Scratch(Vec<f64>);

impl PartialEq for Scratch {
    fn eq(&self, _other: &Self) -> bool {
        true
    }
}

/// Which ingredients a configuration switches on (decided once, so the step branches on flags).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Active {
    /// `sensor_noise_std > 0`.
    pub sensor: bool,
    /// `u_max < inf`.
    pub saturation: bool,
    /// `disturbance_rate > 0` or `disturbance_noise_std > 0`.
    pub disturbance: bool,
    /// `change_field` names a parameter (jumps or drift).
    pub change: bool,
    /// `reference_switch_rate > 0`.
    pub switching: bool,
}

impl Active {
    /// No ingredient on (the paper's task).
    pub const NONE: Active =
        Active { sensor: false, saturation: false, disturbance: false, change: false, switching: false };

    /// The ingredients `config` switches on.
    pub fn of(config: &ScenarioConfig) -> Self {
        Self {
            sensor: config.sensor_noise_std > 0.0,
            saturation: config.u_max.is_finite(),
            disturbance: config.disturbance_rate > 0.0 || config.disturbance_noise_std > 0.0,
            change: !config.change_field.is_empty(),
            switching: config.reference_switch_rate > 0.0,
        }
    }
}

/// A time `Exp(rate)` after `now` (never, when `rate = 0`).
fn next_event(rng: &mut Generator, now: f64, rate: f64, math: MathLibrary) -> f64 {
    if rate > 0.0 {
        // 1 - U in (0, 1], so the log is finite.
        let u: f64 = 1.0 - rng.random::<f64>();
        now - math.ln(u) / rate
    } else {
        f64::INFINITY
    }
}

/// `U(low, high)` from `rng`.
fn uniform(rng: &mut Generator, (low, high): (f64, f64)) -> f64 {
    low + (high - low) * rng.random::<f64>()
}

impl Scenario {
    /// The scenario of a run of dimension `n` from `seed` at `t = 0`; `plant` holds the
    /// changing parameter's initial value.
    pub fn new(config: &ScenarioConfig, plant: &impl PlantConfig, seed: u64, n: usize) -> Self {
        let mut streams: Vec<Generator> = ScenarioStream::ALL.iter().map(|&s| scenario_stream(seed, s)).collect();
        let active = Active::of(config);
        let mut sensor_noise = vec![0.0; n];
        if active.sensor {
            fill_standard_normals(
                &mut streams[ScenarioStream::Sensor.slot()],
                &mut sensor_noise,
                config.sensor_noise_std,
                config.math_library,
            );
        }
        let mut disturbance_noise = vec![0.0; n];
        if config.disturbance_noise_std > 0.0 {
            // Start from the stationary distribution, so the noise is stationary from t = 0.
            let rng = &mut streams[ScenarioStream::DisturbanceNoise.slot()];
            fill_standard_normals(rng, &mut disturbance_noise, config.disturbance_noise_std, config.math_library);
        }
        let next_disturbance = next_event(
            &mut streams[ScenarioStream::DisturbanceEvents.slot()],
            0.0,
            config.disturbance_rate,
            config.math_library,
        );
        let parameter = if config.change_field.is_empty() { f64::NAN } else { plant.parameter(&config.change_field) };
        let next_change =
            next_event(&mut streams[ScenarioStream::PlantChanges.slot()], 0.0, config.change_rate, config.math_library);
        let next_switch = next_event(
            &mut streams[ScenarioStream::Reference.slot()],
            0.0,
            config.reference_switch_rate,
            config.math_library,
        );
        Self {
            sensor_noise,
            disturbance_event: vec![0.0; n],
            disturbance_until: f64::INFINITY,
            next_disturbance,
            disturbance_noise,
            parameter,
            next_change,
            reference_amplitude: 1.0,
            reference_frequency: 1.0,
            reference_phase: (0.0, 0.0),
            next_switch,
            streams,
            scratch: Scratch(vec![0.0; n]),
        }
    }

    /// Draws `x(0)` around `x0` and the initial weight scale, from the initial-conditions stream.
    /// Returns `(x0, weight scale)`; both are the configuration's own values when off.
    pub fn initial_conditions(config: &ScenarioConfig, x0: &[f64], seed: u64) -> (Vec<f64>, f64) {
        let mut rng = scenario_stream(seed, ScenarioStream::Initial);
        let mut x0 = x0.to_vec();
        if config.x0_spread > 0.0 {
            for v in x0.iter_mut() {
                *v += uniform(&mut rng, (-config.x0_spread, config.x0_spread));
            }
        }
        let (low, high) = config.weight_scale_range;
        let math = config.math_library;
        let scale = if low == high { low } else { math.exp(uniform(&mut rng, (math.ln(low), math.ln(high)))) };
        (x0, scale)
    }

    /// The disturbance `d(t)` now (the event part plus the noise part).
    #[inline]
    pub fn disturbance<const N: usize>(&self) -> Vector<N> {
        Vector::<N>::from_column_slice(&self.disturbance_event)
            + Vector::<N>::from_column_slice(&self.disturbance_noise)
    }

    /// `|d|` now.
    pub fn disturbance_norm(&self) -> f64 {
        self.disturbance_event.iter().zip(&self.disturbance_noise).map(|(a, b)| (a + b) * (a + b)).sum::<f64>().sqrt()
    }

    /// The reference's phase `phi(t) = phase_at_switch + w (t - time_at_switch)`.
    #[inline]
    pub fn reference_phase_at(&self, t: f64) -> f64 {
        let (phase, since) = self.reference_phase;
        phase + self.reference_frequency * (t - since)
    }

    /// `(x_d(t), x_d'(t))` of `reference` under the switching amplitude and frequency:
    /// `A r(phi(t))` and `A w r'(phi(t))`.
    #[inline]
    pub fn reference_at<const N: usize, R: Reference<N>>(&self, reference: &R, t: f64) -> (Vector<N>, Vector<N>) {
        let phi = self.reference_phase_at(t);
        let a = self.reference_amplitude;
        (reference.position(phi) * a, reference.velocity(phi) * (a * self.reference_frequency))
    }

    /// Everything that happens between step `k` and step `k + 1` at time `t_next`: the next
    /// sensor noise, the disturbance processes, plant changes and reference switches. `plant`
    /// and `reference` are rebuilt when their parameter changes ([`Scenario::rebuild`]).
    pub fn advance<const N: usize, P: Plant<N>, R: Reference<N>>(
        &mut self,
        config: &ScenarioConfig,
        plant_config: &impl PlantConfig,
        active: Active,
        t_next: f64,
        (plant, reference): (&mut P, &mut R),
    ) {
        if active.sensor {
            let rng = &mut self.streams[ScenarioStream::Sensor.slot()];
            fill_standard_normals(rng, &mut self.sensor_noise, config.sensor_noise_std, config.math_library);
        }
        if active.disturbance {
            self.advance_disturbance(config, t_next);
        }
        if active.change {
            let mut changed = false;
            if t_next >= self.next_change {
                let rng = &mut self.streams[ScenarioStream::PlantChanges.slot()];
                self.parameter = uniform(rng, config.change_range);
                self.next_change = next_event(rng, t_next, config.change_rate, config.math_library);
                changed = true;
            }
            if config.change_drift != 0.0 {
                let (low, high) = config.change_range;
                self.parameter = (self.parameter + config.change_drift * config.dt).clamp(low, high);
                changed = true;
            }
            if changed {
                self.rebuild(config, plant_config, (plant, reference));
            }
        }
        if active.switching && t_next >= self.next_switch {
            let phase = self.reference_phase_at(t_next);
            let rng = &mut self.streams[ScenarioStream::Reference.slot()];
            self.reference_amplitude = uniform(rng, config.reference_amplitude_range);
            self.reference_frequency = uniform(rng, config.reference_frequency_range);
            self.reference_phase = (phase, t_next);
            self.next_switch = next_event(rng, t_next, config.reference_switch_rate, config.math_library);
        }
    }

    /// `plant` and `reference` with the changing parameter at its current value (nothing when
    /// no parameter changes).
    pub fn rebuild<const N: usize, P: Plant<N>, R: Reference<N>>(
        &self,
        config: &ScenarioConfig,
        plant_config: &impl PlantConfig,
        (plant, reference): (&mut P, &mut R),
    ) {
        if self.parameter.is_finite() && !config.change_field.is_empty() {
            let changed = WithParameter { base: plant_config, field: &config.change_field, value: self.parameter };
            *plant = P::from_config(&changed);
            *reference = R::from_config(&changed);
        }
    }

    fn advance_disturbance(&mut self, config: &ScenarioConfig, t_next: f64) {
        if t_next >= self.disturbance_until {
            self.disturbance_event.iter_mut().for_each(|v| *v = 0.0);
            self.disturbance_until = f64::INFINITY;
        }
        if t_next >= self.next_disturbance {
            let rng = &mut self.streams[ScenarioStream::DisturbanceEvents.slot()];
            let amplitude = config.disturbance_amplitude;
            for v in self.disturbance_event.iter_mut() {
                *v = uniform(rng, (-amplitude, amplitude));
            }
            self.disturbance_until = t_next + config.disturbance_duration;
            self.next_disturbance = next_event(rng, t_next, config.disturbance_rate, config.math_library);
        }
        if config.disturbance_noise_std > 0.0 {
            // Exact discretisation of d eta = -w eta dt + s sqrt(2 w) dW: stationary std s.
            let w = 2.0 * std::f64::consts::PI * config.disturbance_noise_bandwidth;
            let decay = config.math_library.exp(-w * config.dt);
            let rng = &mut self.streams[ScenarioStream::DisturbanceNoise.slot()];
            let scratch = &mut self.scratch.0;
            scratch.resize(self.disturbance_noise.len(), 0.0); // allocates only after a restore
            let scale = config.disturbance_noise_std * (1.0 - decay * decay).sqrt();
            fill_standard_normals(rng, scratch, scale, config.math_library);
            for (v, dz) in self.disturbance_noise.iter_mut().zip(scratch.iter()) {
                *v = decay * *v + dz;
            }
        }
    }
}

impl ScenarioConfig {
    /// Checks the scenario's fields against each other and `change_field` against the
    /// parameters of `plant` (the conditions between the scenario and the other blocks are
    /// [`crate::Config::validate`]'s).
    pub fn validate(&self, plant: PlantKind) -> Result<()> {
        use crate::error::EngineError;
        let config = self;
        let (low, high) = config.weight_scale_range;
        crate::error::check_positive("weight_scale_range.low", low, 1e3)?;
        crate::error::check_range("weight_scale_range.high", high, low, 1e3)?;
        if config.disturbance_rate > 0.0
            && !config.disturbance_duration.is_finite()
            && config.disturbance_duration != f64::INFINITY
        {
            return Err(EngineError::OutOfRange {
                field: "disturbance_duration",
                value: config.disturbance_duration,
                allowed: "(0, inf]".into(),
            });
        }
        let (a_low, a_high) = config.reference_amplitude_range;
        crate::error::check_range("reference_amplitude_range.low", a_low, 0.0, 1e3)?;
        crate::error::check_range("reference_amplitude_range.high", a_high, a_low, 1e3)?;
        let (w_low, w_high) = config.reference_frequency_range;
        crate::error::check_range("reference_frequency_range.low", w_low, 0.0, 1e3)?;
        crate::error::check_range("reference_frequency_range.high", w_high, w_low, 1e3)?;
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
        } else if !plant.parameter_fields().contains(&config.change_field.as_str()) {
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
}
