//! The Lorenz system (n = 3, `g = I`) tracking a periodic orbit: a second plant for the same
//! controller, with a drift whose size grows quadratically with the state.
//!
//! ```text
//! f = [sigma (x2 - x1), x1 (rho - x3) - x2, x1 x2 - beta x3]     (sigma = 10, rho = 28, beta = 8/3)
//! x_d(t) = [r sin(w t), r cos(w t), h + (r/2) sin(2 w t)]       (r = 5, w = 1 rad/s, h = 25)
//! x(0) = x_d(0) + [0.5, 0.5, 0.5] = [0.5, 5.5, 25.5]
//! ```
//!
//! The reference circles the attractor's height at a radius the controller can follow; its
//! derivative is analytic. The initial state is half a unit off the reference in each
//! coordinate: from a state near the attractor's height, an initial error of tens of units lets
//! the adaptation gradient throw the weights far in the first milliseconds, and most Kaiming
//! draws then diverge (measured over 30 s and seeds 0-15: from `[1, 1, 1]` 14 of 16 diverge
//! under S1 and 16 of 16 under S2; from this `x(0)`, none). The parameters are the
//! configuration fields `lorenz_sigma`, `lorenz_rho`, `lorenz_beta`, `lorenz_radius`,
//! `lorenz_frequency` and `lorenz_height`.

use super::{Plant, PlantConfig, PlantParameters, Reference, Vector};
use crate::fields::define_blocks;

/// The Lorenz system's dimension `n`.
pub const DIMENSION: usize = 3;

/// The default initial condition `x(0) = x_d(0) + [0.5, 0.5, 0.5]` (module documentation).
pub const X0: [f64; DIMENSION] = [0.5, 5.5, 25.5];

/// This plant's rows of the configuration table (its and its reference's parameters: the
/// `Lorenz` variant of [`PlantParameters`](crate::plant::PlantParameters), the struct
/// [`LorenzParameters`]), handed along the chain of [`crate::chain_fields!`] into
/// [`crate::config_fields!`].
#[macro_export]
#[doc(hidden)]
macro_rules! lorenz_fields {
    ($callback:ident { $($rows:tt)* } $($rest:ident)*) => {
        $crate::chain_fields! { $callback { $($rows)*
            @plant Lorenz: LorenzParameters {
            lorenz_sigma: f64 = 10.0, $crate::fields::Check::Range(-1e6, 1e6), "Lorenz plant: the Prandtl number sigma.";
            lorenz_rho: f64 = 28.0, $crate::fields::Check::Range(-1e6, 1e6), "Lorenz plant: the Rayleigh number rho.";
            lorenz_beta: f64 = 8.0 / 3.0, $crate::fields::Check::Range(-1e6, 1e6), "Lorenz plant: the geometric factor beta.";
            lorenz_radius: f64 = 5.0, $crate::fields::Check::Range(0.0, 1e6), "Lorenz reference: radius r of the circle in the x1, x2 plane.";
            lorenz_frequency: f64 = 1.0, $crate::fields::Check::Range(-1e6, 1e6), "Lorenz reference: angular frequency w (rad/s).";
            lorenz_height: f64 = 25.0, $crate::fields::Check::Range(-1e6, 1e6), "Lorenz reference: mean height h of x3.";
            }
        } $($rest)* }
    };
}

crate::lorenz_fields! { define_blocks {} }

/// The configuration fields of this plant (and of its reference): the names of its rows.
pub const PARAMETER_FIELDS: &[&str] = crate::lorenz_fields!(parameter_names {});

/// The Lorenz drift with its classic parameters named.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LorenzPlant {
    /// The Prandtl number `sigma`.
    pub sigma: f64,
    /// The Rayleigh number `rho`.
    pub rho: f64,
    /// The geometric factor `beta`.
    pub beta: f64,
}

impl Plant<DIMENSION> for LorenzPlant {
    fn default_x0() -> [f64; DIMENSION] {
        X0
    }
    const PARAMETER_FIELDS: &'static [&'static str] = PARAMETER_FIELDS;

    fn default_parameters() -> PlantParameters {
        PlantParameters::Lorenz(LorenzParameters::default())
    }

    fn from_config(c: &impl PlantConfig) -> Self {
        Self { sigma: c.parameter("lorenz_sigma"), rho: c.parameter("lorenz_rho"), beta: c.parameter("lorenz_beta") }
    }

    #[inline]
    fn drift(&self, x: &Vector<DIMENSION>) -> Vector<DIMENSION> {
        let [x1, x2, x3] = [x[0], x[1], x[2]];
        Vector::<DIMENSION>::new(self.sigma * (x2 - x1), x1 * (self.rho - x3) - x2, x1 * x2 - self.beta * x3)
    }

    /// `|x2 - x1| <= sqrt(2) R`, `|x1 x3|, |x1 x2| <= R^2 / 2`, `|x_i| <= R`.
    fn drift_bound(&self, radius: f64) -> f64 {
        let r = radius;
        let terms = [
            self.sigma.abs() * std::f64::consts::SQRT_2 * r,
            self.rho.abs() * r + 0.5 * r * r + r,
            0.5 * r * r + self.beta.abs() * r,
        ];
        terms.iter().map(|t| t * t).sum::<f64>().sqrt()
    }
}

/// The periodic orbit the Lorenz plant tracks (module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LorenzReference {
    /// Radius `r` of the circle in the `x1, x2` plane.
    pub radius: f64,
    /// Angular frequency `w` (rad/s).
    pub frequency: f64,
    /// Mean height `h` of `x3`.
    pub height: f64,
    /// Where `sin` and `cos` come from.
    pub math: crate::math::MathLibrary,
}

impl Reference<DIMENSION> for LorenzReference {
    fn from_config(c: &impl PlantConfig) -> Self {
        Self {
            radius: c.parameter("lorenz_radius"),
            frequency: c.parameter("lorenz_frequency"),
            height: c.parameter("lorenz_height"),
            math: c.math_library(),
        }
    }

    #[inline]
    fn position(&self, t: f64) -> Vector<DIMENSION> {
        let (r, w, m) = (self.radius, self.frequency, self.math);
        Vector::<DIMENSION>::new(r * m.sin(w * t), r * m.cos(w * t), self.height + 0.5 * r * m.sin(2.0 * w * t))
    }

    #[inline]
    fn velocity(&self, t: f64) -> Vector<DIMENSION> {
        let (r, w, m) = (self.radius, self.frequency, self.math);
        Vector::<DIMENSION>::new(r * w * m.cos(w * t), -r * w * m.sin(w * t), r * w * m.cos(2.0 * w * t))
    }

    fn bound(&self) -> f64 {
        let r = self.radius.abs();
        (r * r + (self.height.abs() + 0.5 * r).powi(2)).sqrt()
    }

    fn velocity_bound(&self) -> f64 {
        std::f64::consts::SQRT_2 * (self.radius * self.frequency).abs()
    }
}
