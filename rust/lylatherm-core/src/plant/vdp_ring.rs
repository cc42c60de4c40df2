//! A ring of `m` coupled Van der Pol oscillators, fully actuated (`g = I`): a plant of any even
//! dimension `n = 2m`, tracking a travelling wave.
//!
//! ```text
//! x = [q_1, p_1, ..., q_m, p_m]
//! q_i' = p_i
//! p_i' = mu (1 - q_i^2) p_i - q_i + kappa (q_(i-1) - 2 q_i + q_(i+1))      (indices mod m)
//! q_d,i(t) = A sin(w t + a_i),  p_d,i(t) = A w cos(w t + a_i),  a_i = 2 pi (i - 1) / m
//! x(0) = x_d(0) + 0.1 in every coordinate (with the default A = 2, w = 1)
//! ```
//!
//! `mu = 1`, `kappa = 1`, `A = 2` (about the amplitude of the uncoupled limit cycle) and `w = 1`
//! by default: the configuration fields `vdp_mu`, `vdp_coupling`, `vdp_amplitude` and
//! `vdp_frequency`. The reference is a wave that travels once round the ring per period; it
//! is `q_d' = p_d`, so the desired trajectory is one the unforced kinematics allow.
//!
//! The dimension is the const generic `N` (even, at least 4): the stepper is compiled once per
//! registered size (`plant/mod.rs`), and everything else (the network's input and output, the
//! observation, the certificate) follows it. `x_d(t)` costs two calls of `sin`/`cos` whatever
//! `m`: `sin(w t + a_i) = sin(w t) cos(a_i) + cos(w t) sin(a_i)`, the `a_i` parts computed once.

use super::{Plant, PlantConfig, PlantParameters, Reference, Vector};
use crate::fields::define_blocks;
use crate::math::MathLibrary;

/// This plant's rows of the configuration table (its and its reference's parameters, shared by
/// every size: the `VdpRing` variant of [`PlantParameters`](crate::plant::PlantParameters), the
/// struct [`VdpParameters`]), handed along the chain of [`crate::chain_fields!`] into
/// [`crate::config_fields!`].
#[macro_export]
#[doc(hidden)]
macro_rules! vdp_ring_fields {
    ($callback:ident { $($rows:tt)* } $($rest:ident)*) => {
        $crate::chain_fields! { $callback { $($rows)*
            @plant VdpRing: VdpParameters {
            vdp_mu: f64 = 1.0, $crate::fields::Check::Range(-1e6, 1e6), "Van der Pol ring: the damping mu of mu (1 - q_i^2) p_i in every oscillator.";
            vdp_coupling: f64 = 1.0, $crate::fields::Check::Range(-1e6, 1e6), "Van der Pol ring: the coupling kappa of kappa (q_(i-1) - 2 q_i + q_(i+1)).";
            vdp_amplitude: f64 = 2.0, $crate::fields::Check::Range(0.0, 1e6), "Van der Pol ring reference: the amplitude A of q_d,i = A sin(w t + 2 pi (i - 1) / m).";
            vdp_frequency: f64 = 1.0, $crate::fields::Check::Range(-1e6, 1e6), "Van der Pol ring reference: the angular frequency w (rad/s).";
            }
        } $($rest)* }
    };
}

crate::vdp_ring_fields! { define_blocks {} }

/// The configuration fields of this plant (and of its reference): the names of its rows.
pub const PARAMETER_FIELDS: &[&str] = crate::vdp_ring_fields!(parameter_names {});

/// The default amplitude `A` and frequency `w` of the reference (the fields' table values).
const DEFAULT_AMPLITUDE: f64 = 2.0;
const DEFAULT_FREQUENCY: f64 = 1.0;

/// How far `x(0)` starts from `x_d(0)`, in every coordinate.
const INITIAL_OFFSET: f64 = 0.1;

/// Checked at compile time for each registered size: the state is `m` pairs `(q_i, p_i)`,
/// `m >= 2`.
const fn oscillators<const N: usize>() -> usize {
    assert!(N.is_multiple_of(2) && N >= 4, "a Van der Pol ring has an even dimension n = 2m >= 4");
    N / 2
}

/// The ring's drift.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VdpRing<const N: usize> {
    /// The damping parameter `mu` of every oscillator.
    pub mu: f64,
    /// The coupling `kappa` to both neighbours.
    pub coupling: f64,
}

impl<const N: usize> VdpRing<N> {
    /// The number of oscillators `m = n / 2`.
    pub const OSCILLATORS: usize = oscillators::<N>();
}

impl<const N: usize> Plant<N> for VdpRing<N> {
    const PARAMETER_FIELDS: &'static [&'static str] = PARAMETER_FIELDS;

    fn default_parameters() -> PlantParameters {
        PlantParameters::VdpRing(VdpParameters::default())
    }

    /// `x_d(0) + 0.1` of the default reference (portable `sin`/`cos`, so the default is the
    /// same on every platform).
    fn default_x0() -> [f64; N] {
        let reference = VdpWave::<N>::new(DEFAULT_AMPLITUDE, DEFAULT_FREQUENCY, MathLibrary::Portable);
        let x_d = reference.position(0.0);
        std::array::from_fn(|k| x_d[k] + INITIAL_OFFSET)
    }

    fn from_config(c: &impl PlantConfig) -> Self {
        Self { mu: c.parameter("vdp_mu"), coupling: c.parameter("vdp_coupling") }
    }

    #[inline]
    fn drift(&self, x: &Vector<N>) -> Vector<N> {
        let m = Self::OSCILLATORS;
        let mut f = Vector::<N>::zeros();
        for i in 0..m {
            let (q, p) = (x[2 * i], x[2 * i + 1]);
            let (before, after) = (x[2 * ((i + m - 1) % m)], x[2 * ((i + 1) % m)]);
            f[2 * i] = p;
            f[2 * i + 1] = self.mu * (1.0 - q * q) * p - q + self.coupling * (before - 2.0 * q + after);
        }
        f
    }

    /// With `|q|^2 + |p|^2 <= R^2`: `|q_i^2 p| <= |q|^2 |p| <= 2 R^3 / (3 sqrt 3)` (the maximum of
    /// `a^2 b` on `a^2 + b^2 = R^2`), the ring's Laplacian has norm at most 4, so
    /// `|p'| <= (|mu| + 1 + 4 |kappa|) R + |mu| 2 R^3 / (3 sqrt 3)` and `|q'| = |p| <= R`.
    fn drift_bound(&self, radius: f64) -> f64 {
        let r = radius;
        let cubic = 2.0 * r * r * r / (3.0 * 3f64.sqrt());
        let velocity = (self.mu.abs() + 1.0 + 4.0 * self.coupling.abs()) * r + self.mu.abs() * cubic;
        (r * r + velocity * velocity).sqrt()
    }
}

/// The travelling wave the ring tracks (module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VdpWave<const N: usize> {
    /// The amplitude `A` of every `q_d,i`.
    pub amplitude: f64,
    /// The angular frequency `w` (rad/s).
    pub frequency: f64,
    /// Where `sin` and `cos` come from.
    pub math: MathLibrary,
    /// `cos(a_i)` and `sin(a_i)` of each oscillator's phase offset, at `2i` and `2i + 1`.
    offsets: Vector<N>,
}

impl<const N: usize> VdpWave<N> {
    /// The wave of amplitude `A` and frequency `w`.
    pub fn new(amplitude: f64, frequency: f64, math: MathLibrary) -> Self {
        let m = VdpRing::<N>::OSCILLATORS;
        let mut offsets = Vector::<N>::zeros();
        for i in 0..m {
            let a = 2.0 * std::f64::consts::PI * i as f64 / m as f64;
            offsets[2 * i] = math.cos(a);
            offsets[2 * i + 1] = math.sin(a);
        }
        Self { amplitude, frequency, math, offsets }
    }

    /// The vector whose oscillator `i` holds `pair(sin(w t + a_i), cos(w t + a_i))`: `x_d(t)` and
    /// `x_d'(t)` from one `sin` and one `cos` of `w t`.
    #[inline]
    fn per_oscillator(&self, t: f64, pair: impl Fn(f64, f64) -> (f64, f64)) -> Vector<N> {
        let (sin, cos) = (self.math.sin(self.frequency * t), self.math.cos(self.frequency * t));
        let mut out = Vector::<N>::zeros();
        for i in 0..VdpRing::<N>::OSCILLATORS {
            let (cos_a, sin_a) = (self.offsets[2 * i], self.offsets[2 * i + 1]);
            let (q, p) = pair(sin * cos_a + cos * sin_a, cos * cos_a - sin * sin_a);
            out[2 * i] = q;
            out[2 * i + 1] = p;
        }
        out
    }
}

impl<const N: usize> Reference<N> for VdpWave<N> {
    fn from_config(c: &impl PlantConfig) -> Self {
        Self::new(c.parameter("vdp_amplitude"), c.parameter("vdp_frequency"), c.math_library())
    }

    #[inline]
    fn position(&self, t: f64) -> Vector<N> {
        let (a, w) = (self.amplitude, self.frequency);
        self.per_oscillator(t, |s, c| (a * s, a * w * c))
    }

    #[inline]
    fn velocity(&self, t: f64) -> Vector<N> {
        let (a, w) = (self.amplitude, self.frequency);
        self.per_oscillator(t, |s, c| (a * w * c, -a * w * w * s))
    }

    /// `|x_d|^2 = A^2 sum_i (sin^2 + w^2 cos^2) <= m A^2 max(1, w^2)`.
    fn bound(&self) -> f64 {
        let m = VdpRing::<N>::OSCILLATORS as f64;
        self.amplitude.abs() * m.sqrt() * self.frequency.abs().max(1.0)
    }

    /// `|x_d'| = |w| |x_d| <= |w| m^(1/2) A max(1, w^2)^(1/2)`.
    fn velocity_bound(&self) -> f64 {
        self.frequency.abs() * self.bound()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_drift_is_the_van_der_pol_ring() {
        // m = 3, by hand: oscillator 2's neighbours are 1 and 3.
        let plant = VdpRing::<6> { mu: 0.7, coupling: 0.3 };
        let x = Vector::<6>::from_column_slice(&[0.5, -1.0, 1.5, 2.0, -0.25, 0.75]);
        let f = plant.drift(&x);
        let expected = [
            -1.0,
            -(0.7 * (1.0 - 0.25)) - 0.5 + 0.3 * (-0.25 - 1.0 + 1.5),
            2.0,
            0.7 * (1.0 - 2.25) * 2.0 - 1.5 + 0.3 * (0.5 - 3.0 - 0.25),
            0.75,
            0.7 * (1.0 - 0.0625) * 0.75 + 0.25 + 0.3 * (1.5 + 0.5 + 0.5),
        ];
        for (got, want) in f.iter().zip(expected) {
            assert!((got - want).abs() < 1e-15, "{got} against {want}");
        }
    }

    #[test]
    fn the_wave_is_the_sum_formula_and_its_own_kinematics() {
        let wave = VdpWave::<8>::new(1.5, 2.0, MathLibrary::System);
        for k in 0..50 {
            let t = 0.137 * k as f64;
            let (x_d, v) = (wave.position(t), wave.velocity(t));
            for i in 0..4 {
                let phase = 2.0 * t + std::f64::consts::FRAC_PI_2 * i as f64;
                assert!((x_d[2 * i] - 1.5 * phase.sin()).abs() < 1e-12);
                assert!((x_d[2 * i + 1] - 3.0 * phase.cos()).abs() < 1e-12);
                assert_eq!(v[2 * i], x_d[2 * i + 1], "q_d' = p_d");
            }
        }
    }
}
