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

/// Which plant (and reference) a configuration simulates: the field `plant`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum PlantKind {
    /// The paper's five-dimensional plant and desired trajectory ([`paper`]).
    Paper,
    /// The Lorenz system tracking a periodic orbit ([`lorenz`]).
    Lorenz,
}

named_enum!(PlantKind, "plant", { PlantKind::Paper => "paper", PlantKind::Lorenz => "lorenz" });

/// Evaluates `$body` with `$N`, `$P` and `$R` bound to the dimension, plant type and reference
/// type of the plant kind `$kind` (the one place that maps a kind to its types).
#[macro_export]
macro_rules! with_plant {
    ($kind:expr, |$N:ident, $P:ident, $R:ident| $body:expr) => {
        match $kind {
            $crate::plant::PlantKind::Paper => {
                const $N: usize = $crate::plant::paper::DIMENSION;
                type $P = $crate::plant::paper::PaperPlant;
                type $R = $crate::plant::paper::PaperReference;
                $body
            }
            $crate::plant::PlantKind::Lorenz => {
                const $N: usize = $crate::plant::lorenz::DIMENSION;
                type $P = $crate::plant::lorenz::LorenzPlant;
                type $R = $crate::plant::lorenz::LorenzReference;
                $body
            }
        }
    };
}

impl PlantKind {
    /// The plant's dimension `n` (also the network's input and output size).
    pub fn dimension(self) -> usize {
        with_plant!(self, |N, _P, _R| N)
    }

    /// The plant's default initial state `x(0)`.
    pub fn default_x0(self) -> Vec<f64> {
        match self {
            PlantKind::Paper => paper::X0.to_vec(),
            PlantKind::Lorenz => lorenz::X0.to_vec(),
        }
    }

    /// The configuration fields that hold this plant's and its reference's parameters.
    pub fn parameter_fields(self) -> &'static [&'static str] {
        match self {
            PlantKind::Paper => paper::PARAMETER_FIELDS,
            PlantKind::Lorenz => lorenz::PARAMETER_FIELDS,
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Both plants and references: `x_d'` against central differences of `x_d`, the bounds
    /// over a long stretch of time, and the drift bound at random points in the ball.
    #[test]
    fn references_and_drift_bounds_hold_for_every_plant() {
        for kind in [PlantKind::Paper, PlantKind::Lorenz] {
            let mut config = Config::paper();
            config.set("plant", crate::fields::Value::Name(kind.name().into())).unwrap();
            let (bound, rate_bound) = with_plant!(kind, |N, _P, R| {
                let r = <R as Reference<N>>::from_config(&config);
                (r.bound(), r.velocity_bound())
            });
            for i in 0..2000 {
                let t = i as f64 * 0.0173;
                let h = 1e-5;
                let (up, _) = reference_at(&config, t + h);
                let (down, _) = reference_at(&config, t - h);
                let (x_d, rate) = reference_at(&config, t);
                let fd: Vec<f64> = up.iter().zip(&down).map(|(a, b)| (a - b) / (2.0 * h)).collect();
                let err = fd.iter().zip(&rate).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
                assert!(err < 1e-7, "{kind:?} t = {t}: x_d' off by {err}");
                let norm = |v: &[f64]| v.iter().map(|a| a * a).sum::<f64>().sqrt();
                assert!(norm(&x_d) <= bound + 1e-12, "{kind:?}: |x_d| > bound");
                assert!(norm(&rate) <= rate_bound + 1e-12, "{kind:?}: |x_d'| > bound");
            }
            let n = kind.dimension();
            let radius = 7.0;
            let drift_bound = drift_bound(&config, radius);
            let mut rng = crate::randomness::weight_stream(3);
            for _ in 0..5000 {
                let z: Vec<f64> = (0..n)
                    .map(|_| rand_distr::Distribution::<f64>::sample(&rand_distr::StandardNormal, &mut rng))
                    .collect();
                let scale = radius / z.iter().map(|a| a * a).sum::<f64>().sqrt();
                let x: Vec<f64> = z.iter().map(|a| a * scale).collect();
                let f = drift_at(&config, &x);
                assert!(f.iter().map(|a| a * a).sum::<f64>().sqrt() <= drift_bound, "{kind:?}: |f| above its bound");
            }
        }
    }
}
