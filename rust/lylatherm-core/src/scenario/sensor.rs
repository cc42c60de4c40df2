//! Sensor noise (`docs/model.md`, section 6): the controller (`Phi`, `e`, the law) sees `x + n`,
//! `n` white Gaussian per coordinate and step; the plant and the metrics use the true `x`.

use super::{Ingredient, Numerics};
use crate::fields::define_blocks;
use crate::plant::{Plant, PlantConfig, Reference, Vector};
use crate::randomness::{fill_standard_normals, Generator, StreamId};
use crate::robust::terms::{AtAction, Loop, Term};

/// The ingredient's rows of the configuration table (see [`crate::scenario_fields!`]).
#[macro_export]
#[doc(hidden)]
macro_rules! sensor_fields {
    ($callback:ident { $($rows:tt)* } $($rest:ident)*) => {
        $crate::chain_fields! { $callback { $($rows)*
            @scenario sensor: SensorNoise, SensorNoiseConfig {
                sensor_noise_std: f64 = 0.0, $crate::fields::Check::Range(0.0, 1e6),
                    "Sensor noise: the controller (Phi, e, the law) sees x + n with n white Gaussian of this standard deviation per coordinate and step; the plant and the metrics use the true x.";
            }
        } $($rest)* }
    };
}

crate::sensor_fields! { define_blocks {} }

/// The sensor noise's state.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SensorNoise {
    /// The noise `n_k` of the current step, drawn one step ahead (zeros when off).
    pub noise: Vec<f64>,
    /// Its stream.
    pub stream: Generator,
}

/// The sensor noise's draws.
const STREAM: StreamId = StreamId(3);

impl Ingredient for SensorNoise {
    type Config = SensorNoiseConfig;
    const NAME: &'static str = "sensor_noise";
    const STREAMS: &'static [StreamId] = &[STREAM];
    const MEASURES: bool = true;

    fn is_active(config: &Self::Config) -> bool {
        config.sensor_noise_std > 0.0
    }

    fn new(config: &Self::Config, numerics: Numerics, _plant: &impl PlantConfig, seed: u64, n: usize) -> Self {
        let mut stream = STREAM.generator(seed);
        let mut noise = vec![0.0; n];
        if <Self as Ingredient>::is_active(config) {
            fill_standard_normals(&mut stream, &mut noise, config.sensor_noise_std, numerics.math);
        }
        Self { noise, stream }
    }

    fn fits(&self, n: usize) -> bool {
        self.noise.len() == n && self.noise.iter().all(|v| v.is_finite())
    }

    #[inline]
    fn measure<const N: usize>(&self, x: Vector<N>) -> Vector<N> {
        x + Vector::<N>::from_column_slice(&self.noise)
    }

    #[inline]
    fn advance<const N: usize, P: Plant<N>, R: Reference<N>>(
        &mut self,
        config: &Self::Config,
        numerics: Numerics,
        _plant_config: &impl PlantConfig,
        _t_next: f64,
        _world: (&mut P, &mut R),
    ) {
        fill_standard_normals(&mut self.stream, &mut self.noise, config.sensor_noise_std, numerics.math);
    }
}

/// The sensor noise's term (`docs/model.md`, section 8.4): the `-g n` term of the error
/// equation as a diffusion, `1/2 n g^2 s^2 dt`, and the weight noise's Ito term at the measured
/// error.
impl Term for SensorNoise {
    type Block = SensorNoiseConfig;
    const NAME: &'static str = <Self as Ingredient>::NAME;

    fn is_active(block: &Self::Block, _constants: &Loop) -> bool {
        <Self as Ingredient>::is_active(block)
    }

    fn add_at_action(block: &Self::Block, constants: &Loop, action: &AtAction, constant: &mut f64) {
        let (s, g) = (block.sensor_noise_std, action.gain);
        *constant += 0.5 * constants.n * g * g * s * s * action.dt;
        // The law's T is taken at the measured error e + n, so the weight noise's Ito term
        // averages 1/2 gamma (p+1) kT c (|e|^2 + n s^2); the compensation cancels only the
        // c |e|^2 part. With c at its a-priori bound.
        *constant += action.ito * constants.n * s * s;
    }
}
