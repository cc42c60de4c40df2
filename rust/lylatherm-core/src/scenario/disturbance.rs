//! Disturbances (`docs/model.md`, section 6): an additive `d(t)` in the plant, `x' = f(x) + u + d`,
//! the sum of piecewise-constant events (steps or pulses at Poisson times, each coordinate's
//! amplitude uniform in `[-A, A]`) and a band-limited noise (an Ornstein-Uhlenbeck process),
//! each from a stream of its own.

use super::{next_event, uniform, Ingredient, Numerics, Scratch};
use crate::error::{EngineError, Result};
use crate::fields::define_blocks;
use crate::plant::{Plant, PlantConfig, PlantKind, Reference, Vector};
use crate::randomness::{fill_standard_normals, Generator, StreamId};
use crate::robust::terms::{Loop, Term, Terms};

/// The ingredient's rows of the configuration table (see [`crate::scenario_fields!`]).
#[macro_export]
#[doc(hidden)]
macro_rules! disturbance_fields {
    ($callback:ident { $($rows:tt)* } $($rest:ident)*) => {
        $crate::chain_fields! { $callback { $($rows)*
            @scenario disturbance: Disturbance, DisturbanceConfig {
                disturbance_rate: f64 = 0.0, $crate::fields::Check::Range(0.0, 1e6),
                    "Disturbance events per second (Poisson): each adds d ~ U(-A, A)^n to the plant (x' = f(x) + u + d) for disturbance_duration.";
                disturbance_amplitude: f64 = 0.0, $crate::fields::Check::Range(0.0, 1e9), "Disturbance events: the amplitude A of each coordinate.";
                disturbance_duration: f64 = f64::INFINITY, $crate::fields::Check::PositiveOrInfinite,
                    "Disturbance events: how long each lasts (s); inf: a step that holds until the next event.";
                disturbance_noise_std: f64 = 0.0, $crate::fields::Check::Range(0.0, 1e9),
                    "Band-limited disturbance: the stationary standard deviation of an Ornstein-Uhlenbeck noise added to the plant (0: off).";
                disturbance_noise_bandwidth: f64 = 1.0, $crate::fields::Check::Positive(1e6), "Band-limited disturbance: its corner frequency (Hz).";
            }
        } $($rest)* }
    };
}

crate::disturbance_fields! { define_blocks {} }

/// The disturbance's state.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Disturbance {
    /// The event part of `d`.
    pub event: Vec<f64>,
    /// When the current event ends (s).
    pub event_until: f64,
    /// When the next event starts (s).
    pub next_event: f64,
    /// The band-limited part of `d` (the Ornstein-Uhlenbeck state).
    pub noise: Vec<f64>,
    /// The events' stream: their times and amplitudes.
    pub event_stream: Generator,
    /// The band-limited noise's stream.
    pub noise_stream: Generator,
    /// Scratch for the band-limited noise's draws (not part of the state).
    #[serde(skip)]
    scratch: Scratch,
}

/// The events' times and amplitudes.
const EVENT_STREAM: StreamId = StreamId(4);
/// The band-limited noise.
const NOISE_STREAM: StreamId = StreamId(5);

impl Disturbance {
    /// `|d|` now.
    pub fn norm(&self) -> f64 {
        self.event.iter().zip(&self.noise).map(|(a, b)| (a + b) * (a + b)).sum::<f64>().sqrt()
    }
}

impl Ingredient for Disturbance {
    type Config = DisturbanceConfig;
    const NAME: &'static str = "disturbance";
    const STREAMS: &'static [StreamId] = &[EVENT_STREAM, NOISE_STREAM];

    /// On when either part is: the events ([`DisturbanceEvents`]) or the band-limited noise
    /// ([`DisturbanceNoise`]), as the certificate counts them.
    fn is_active(config: &Self::Config) -> bool {
        config.events() || config.band_limited()
    }

    fn validate(config: &Self::Config, _plant: PlantKind) -> Result<()> {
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
        Ok(())
    }

    fn new(config: &Self::Config, numerics: Numerics, _plant: &impl PlantConfig, seed: u64, n: usize) -> Self {
        let mut event_stream = EVENT_STREAM.generator(seed);
        let mut noise_stream = NOISE_STREAM.generator(seed);
        let mut noise = vec![0.0; n];
        if config.disturbance_noise_std > 0.0 {
            // Start from the stationary distribution, so the noise is stationary from t = 0.
            fill_standard_normals(&mut noise_stream, &mut noise, config.disturbance_noise_std, numerics.math);
        }
        let next = next_event(&mut event_stream, 0.0, config.disturbance_rate, numerics.math);
        Self {
            event: vec![0.0; n],
            event_until: f64::INFINITY,
            next_event: next,
            noise,
            event_stream,
            noise_stream,
            scratch: Scratch(vec![0.0; n]),
        }
    }

    fn fits(&self, n: usize) -> bool {
        let fits = |v: &Vec<f64>| v.len() == n && v.iter().all(|a| a.is_finite());
        fits(&self.event) && fits(&self.noise)
    }

    /// `f(x) + u + d` with `d` the event part plus the noise part.
    #[inline]
    fn dynamics<const N: usize>(&self, rate: Vector<N>) -> Vector<N> {
        rate + (Vector::<N>::from_column_slice(&self.event) + Vector::<N>::from_column_slice(&self.noise))
    }

    fn advance<const N: usize, P: Plant<N>, R: Reference<N>>(
        &mut self,
        config: &Self::Config,
        numerics: Numerics,
        _plant_config: &impl PlantConfig,
        t_next: f64,
        _world: (&mut P, &mut R),
    ) {
        if t_next >= self.event_until {
            self.event.iter_mut().for_each(|v| *v = 0.0);
            self.event_until = f64::INFINITY;
        }
        if t_next >= self.next_event {
            let rng = &mut self.event_stream;
            let amplitude = config.disturbance_amplitude;
            for v in self.event.iter_mut() {
                *v = uniform(rng, (-amplitude, amplitude));
            }
            self.event_until = t_next + config.disturbance_duration;
            self.next_event = next_event(rng, t_next, config.disturbance_rate, numerics.math);
        }
        if config.disturbance_noise_std > 0.0 {
            // Exact discretisation of d eta = -w eta dt + s sqrt(2 w) dW: stationary std s.
            let w = 2.0 * std::f64::consts::PI * config.disturbance_noise_bandwidth;
            let decay = numerics.math.exp(-w * numerics.dt);
            let scratch = &mut self.scratch.0;
            scratch.resize(self.noise.len(), 0.0); // allocates only after a restore
            let scale = config.disturbance_noise_std * (1.0 - decay * decay).sqrt();
            fill_standard_normals(&mut self.noise_stream, scratch, scale, numerics.math);
            for (v, dz) in self.noise.iter_mut().zip(scratch.iter()) {
                *v = decay * *v + dz;
            }
        }
    }
}

impl DisturbanceConfig {
    /// Whether the events move the plant: a rate and a non-zero amplitude (with `A = 0` every
    /// event adds `d = 0`).
    pub fn events(&self) -> bool {
        self.disturbance_rate > 0.0 && self.disturbance_amplitude > 0.0
    }

    /// Whether the band-limited noise is on.
    pub fn band_limited(&self) -> bool {
        self.disturbance_noise_std > 0.0
    }
}

/// The events' term (`docs/model.md`, section 8.4): `|d| <= A sqrt(n)`, a cross term
/// `A sqrt(n) |e|`.
pub struct DisturbanceEvents;

impl Term for DisturbanceEvents {
    type Block = DisturbanceConfig;
    const NAME: &'static str = "disturbance_events";

    fn is_active(block: &Self::Block, _constants: &Loop) -> bool {
        block.events()
    }

    fn add(block: &Self::Block, constants: &Loop, _covered: bool, terms: &mut Terms) {
        terms.e_cross += block.disturbance_amplitude * constants.n.sqrt();
    }
}

/// The band-limited noise's term (`docs/model.md`, section 8.4): the Ornstein-Uhlenbeck state
/// `eta` joins the Lyapunov function with `V_eta = 2 |eta|^2 / (ke w)`, `w = 2 pi bandwidth`.
pub struct DisturbanceNoise;

impl Term for DisturbanceNoise {
    type Block = DisturbanceConfig;
    const NAME: &'static str = "disturbance_noise";

    fn is_active(block: &Self::Block, _constants: &Loop) -> bool {
        block.band_limited()
    }

    fn add(block: &Self::Block, constants: &Loop, _covered: bool, terms: &mut Terms) {
        let (n, s, k_e) = (constants.n, block.disturbance_noise_std, constants.k_e);
        terms.noise_state = Some(4.0 * n * s * s / k_e);
        let w = 2.0 * std::f64::consts::PI * block.disturbance_noise_bandwidth;
        terms.alpha2 = terms.alpha2.max(2.0 / (k_e * w));
    }
}
