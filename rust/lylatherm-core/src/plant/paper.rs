//! The five-dimensional plant of the paper's Simulation section and its desired trajectory.
//!
//! ```text
//! f1 = a1 tanh(b1 x1) x5^2 + cos(x4)                 (a1 = 5,  b1 = 50)
//! f2 = cos(b2 x3) + a2 sin(x1 x2) sin(x4 x5)         (a2 = 2,  b2 = 20)
//! f3 = a3 exp(-b3 x4^2) x3 - c3 x3^3                 (a3 = 10, b3 = 25, c3 = 0.1)
//! f4 = a4 sin(b4 (x1 x5 - x2 x3))                    (a4 = 2,  b4 = 15)
//! f5 = -x1 x5 + a5 tanh(b5 (x2 - x4))                (a5 = 5,  b5 = 20)
//! x_d(t) = [sin 2t, -cos t, sin 3t + cos(-2t), sin t - cos(-0.5 t), sin(-t)]
//! ```
//!
//! The coefficients are the configuration fields `paper_a1` .. `paper_b5`; with their defaults
//! the arithmetic is exactly the paper's formula with literal coefficients.

use super::{Plant, PlantConfig, PlantParameters, Reference, Vector};
use crate::fields::define_blocks;
use crate::math::MathLibrary;

/// The paper plant's dimension `n`.
pub const DIMENSION: usize = 5;

/// The paper's initial condition `x(0) = [0, -1, 3, -3, 3]`.
pub const X0: [f64; DIMENSION] = [0.0, -1.0, 3.0, -3.0, 3.0];

/// This plant's rows of the configuration table (its parameters: the `Paper` variant of
/// [`PlantParameters`](crate::plant::PlantParameters), the struct [`PaperParameters`]), handed
/// along the chain of [`crate::chain_fields!`] into [`crate::config_fields!`].
#[macro_export]
#[doc(hidden)]
macro_rules! paper_fields {
    ($callback:ident { $($rows:tt)* } $($rest:ident)*) => {
        $crate::chain_fields! { $callback { $($rows)*
            @plant Paper: PaperParameters {
            paper_a1: f64 = 5.0, $crate::fields::Check::Range(-1e6, 1e6), "Paper plant: gain a1 of a1 tanh(b1 x1) x5^2 in f1.";
            paper_b1: f64 = 50.0, $crate::fields::Check::Range(-1e6, 1e6), "Paper plant: steepness b1 of tanh(b1 x1) in f1.";
            paper_a2: f64 = 2.0, $crate::fields::Check::Range(-1e6, 1e6), "Paper plant: gain a2 of sin(x1 x2) sin(x4 x5) in f2.";
            paper_b2: f64 = 20.0, $crate::fields::Check::Range(-1e6, 1e6), "Paper plant: frequency b2 of cos(b2 x3) in f2.";
            paper_a3: f64 = 10.0, $crate::fields::Check::Range(-1e6, 1e6), "Paper plant: gain a3 of exp(-b3 x4^2) x3 in f3.";
            paper_b3: f64 = 25.0, $crate::fields::Check::Range(0.0, 1e6), "Paper plant: width parameter b3 of exp(-b3 x4^2) in f3.";
            paper_c3: f64 = 0.1, $crate::fields::Check::Range(-1e6, 1e6), "Paper plant: cubic damping c3 of -c3 x3^3 in f3.";
            paper_a4: f64 = 2.0, $crate::fields::Check::Range(-1e6, 1e6), "Paper plant: gain a4 of f4 = a4 sin(b4 (x1 x5 - x2 x3)).";
            paper_b4: f64 = 15.0, $crate::fields::Check::Range(-1e6, 1e6), "Paper plant: frequency b4 in f4.";
            paper_a5: f64 = 5.0, $crate::fields::Check::Range(-1e6, 1e6), "Paper plant: gain a5 of tanh(b5 (x2 - x4)) in f5.";
            paper_b5: f64 = 20.0, $crate::fields::Check::Range(-1e6, 1e6), "Paper plant: steepness b5 of tanh(b5 (x2 - x4)) in f5.";
            }
        } $($rest)* }
    };
}

crate::paper_fields! { define_blocks {} }

/// The configuration fields of this plant (and of its reference): the names of its rows.
pub const PARAMETER_FIELDS: &[&str] = crate::paper_fields!(parameter_names {});

/// The drift of the paper's plant with its coefficients named (module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperPlant {
    /// Gain of `tanh(b1 x1) x5^2` in `f1`.
    pub a1: f64,
    /// Steepness of `tanh(b1 x1)` in `f1`.
    pub b1: f64,
    /// Gain of `sin(x1 x2) sin(x4 x5)` in `f2`.
    pub a2: f64,
    /// Frequency of `cos(b2 x3)` in `f2`.
    pub b2: f64,
    /// Gain of `exp(-b3 x4^2) x3` in `f3`.
    pub a3: f64,
    /// Width parameter of `exp(-b3 x4^2)` in `f3`.
    pub b3: f64,
    /// Coefficient of the cubic damping `-c3 x3^3` in `f3`.
    pub c3: f64,
    /// Gain of `f4`.
    pub a4: f64,
    /// Frequency of `sin(b4 (x1 x5 - x2 x3))` in `f4`.
    pub b4: f64,
    /// Gain of `tanh(b5 (x2 - x4))` in `f5`.
    pub a5: f64,
    /// Steepness of `tanh(b5 (x2 - x4))` in `f5`.
    pub b5: f64,
    /// Where `tanh`, `sin`, `cos` and `exp` come from.
    pub math: MathLibrary,
}

impl Plant<DIMENSION> for PaperPlant {
    fn default_x0() -> [f64; DIMENSION] {
        X0
    }
    const PARAMETER_FIELDS: &'static [&'static str] = PARAMETER_FIELDS;

    fn default_parameters() -> PlantParameters {
        PlantParameters::Paper(PaperParameters::default())
    }

    fn from_config(c: &impl PlantConfig) -> Self {
        Self {
            a1: c.parameter("paper_a1"),
            b1: c.parameter("paper_b1"),
            a2: c.parameter("paper_a2"),
            b2: c.parameter("paper_b2"),
            a3: c.parameter("paper_a3"),
            b3: c.parameter("paper_b3"),
            c3: c.parameter("paper_c3"),
            a4: c.parameter("paper_a4"),
            b4: c.parameter("paper_b4"),
            a5: c.parameter("paper_a5"),
            b5: c.parameter("paper_b5"),
            math: c.math_library(),
        }
    }

    #[inline]
    fn drift(&self, x: &Vector<DIMENSION>) -> Vector<DIMENSION> {
        let [x1, x2, x3, x4, x5] = [x[0], x[1], x[2], x[3], x[4]];
        let m = self.math;
        Vector::<DIMENSION>::new(
            self.a1 * m.tanh(self.b1 * x1) * x5 * x5 + m.cos(x4),
            m.cos(self.b2 * x3) + self.a2 * m.sin(x1 * x2) * m.sin(x4 * x5),
            self.a3 * m.exp(-self.b3 * x4 * x4) * x3 - self.c3 * x3 * x3 * x3,
            self.a4 * m.sin(self.b4 * (x1 * x5 - x2 * x3)),
            -x1 * x5 + self.a5 * m.tanh(self.b5 * (x2 - x4)),
        )
    }

    /// Term by term with `|tanh|, |sin|, |cos|, exp(-b3 x4^2) <= 1` (for `b3 >= 0`),
    /// `|x_i| <= R` and `|x_i x_j| <= R^2 / 2` for `i != j`.
    fn drift_bound(&self, radius: f64) -> f64 {
        let r = radius;
        let exp_bound = if self.b3 >= 0.0 { 1.0 } else { self.math.exp(-self.b3 * r * r) };
        let terms = [
            self.a1.abs() * r * r + 1.0,
            1.0 + self.a2.abs(),
            self.a3.abs() * exp_bound * r + self.c3.abs() * r * r * r,
            self.a4.abs(),
            0.5 * r * r + self.a5.abs(),
        ];
        terms.iter().map(|t| t * t).sum::<f64>().sqrt()
    }
}

/// The paper's desired trajectory (module documentation). In the published-code preset the same
/// formula is used as a velocity (the `feedforward = "integrated"` convention).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperReference {
    /// Where `sin` and `cos` come from.
    pub math: MathLibrary,
}

/// `sqrt(1 + 1 + 4 + 4 + 1)`: each coordinate of `x_d` is at most 1, 1, 2, 2, 1 in size.
const POSITION_BOUND: f64 = 3.316_624_790_355_4;

/// `sqrt(4 + 1 + 25 + 2.25 + 1)`: each coordinate of `x_d'` is at most 2, 1, 5, 1.5, 1.
const VELOCITY_BOUND: f64 = 5.766_281_297_335_398;

impl Reference<DIMENSION> for PaperReference {
    fn from_config(config: &impl PlantConfig) -> Self {
        Self { math: config.math_library() }
    }

    #[inline]
    fn position(&self, t: f64) -> Vector<DIMENSION> {
        let m = self.math;
        Vector::<DIMENSION>::new(
            m.sin(2.0 * t),
            -m.cos(t),
            m.sin(3.0 * t) + m.cos(-2.0 * t),
            m.sin(t) - m.cos(-0.5 * t),
            m.sin(-t),
        )
    }

    #[inline]
    fn velocity(&self, t: f64) -> Vector<DIMENSION> {
        let m = self.math;
        Vector::<DIMENSION>::new(
            2.0 * m.cos(2.0 * t),
            m.sin(t),
            3.0 * m.cos(3.0 * t) - 2.0 * m.sin(2.0 * t),
            m.cos(t) + 0.5 * m.sin(0.5 * t),
            -m.cos(t),
        )
    }

    fn bound(&self) -> f64 {
        POSITION_BOUND
    }

    fn velocity_bound(&self) -> f64 {
        VELOCITY_BOUND
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's coefficients, as the literal formula writes them.
    const PAPER: PaperPlant = PaperPlant {
        a1: 5.0,
        b1: 50.0,
        a2: 2.0,
        b2: 20.0,
        a3: 10.0,
        b3: 25.0,
        c3: 0.1,
        a4: 2.0,
        b4: 15.0,
        a5: 5.0,
        b5: 20.0,
        math: MathLibrary::System,
    };

    #[test]
    fn drift_at_initial_condition() {
        // Hand-evaluated: f1 = 5 tanh(0) 9 + cos(-3) = cos 3; f3 = 10 e^{-225} 3 - 2.7.
        let f = PAPER.drift(&Vector::<5>::from(X0));
        assert!((f[0] - 3.0f64.cos()).abs() < 1e-15);
        assert!((f[2] - (30.0 * (-225.0f64).exp() - 2.7)).abs() < 1e-15);
        assert!((f[4] - (5.0 * 40.0f64.tanh())).abs() < 1e-15);
    }

    /// The named coefficients with their defaults give exactly the literal formula's bits.
    #[test]
    fn default_coefficients_are_the_literal_formula_bit_for_bit() {
        let plant = PAPER;
        let mut rng = crate::randomness::weight_stream(11);
        for _ in 0..10_000 {
            let x = Vector::<5>::from_fn(|_, _| {
                3.0 * rand_distr::Distribution::<f64>::sample(&rand_distr::StandardNormal, &mut rng)
            });
            let [x1, x2, x3, x4, x5] = [x[0], x[1], x[2], x[3], x[4]];
            let literal = [
                5.0 * (50.0 * x1).tanh() * x5 * x5 + x4.cos(),
                (20.0 * x3).cos() + 2.0 * (x1 * x2).sin() * (x4 * x5).sin(),
                10.0 * (-25.0 * x4 * x4).exp() * x3 - 0.1 * x3 * x3 * x3,
                2.0 * (15.0 * (x1 * x5 - x2 * x3)).sin(),
                -x1 * x5 + 5.0 * (20.0 * (x2 - x4)).tanh(),
            ];
            let f = plant.drift(&x);
            for i in 0..5 {
                assert_eq!(f[i].to_bits(), literal[i].to_bits());
            }
        }
    }

    #[test]
    fn the_bounds_are_the_square_roots_they_claim() {
        assert!((POSITION_BOUND - 11f64.sqrt()).abs() < 1e-15);
        assert!((VELOCITY_BOUND - 33.25f64.sqrt()).abs() < 1e-15);
    }
}
