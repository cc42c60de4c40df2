//! The five-dimensional plant of the paper's Simulation section and its desired trajectory.

use nalgebra::SVector;

/// Dimension of the plant state (the paper's `n`).
pub const N: usize = 5;

/// A plant state, tracking error, control input or any other `n`-vector.
pub type State = SVector<f64, N>;

/// The paper's initial condition `x(0) = [0, -1, 3, -3, 3]`.
pub const X0: [f64; N] = [0.0, -1.0, 3.0, -3.0, 3.0];

/// The drift `f(x)` of the plant `x' = f(x) + g(x) u`, `g = I` (Simulation section).
#[inline]
pub fn drift(x: &State) -> State {
    let [x1, x2, x3, x4, x5] = [x[0], x[1], x[2], x[3], x[4]];
    State::new(
        5.0 * (50.0 * x1).tanh() * x5 * x5 + x4.cos(),
        (20.0 * x3).cos() + 2.0 * (x1 * x2).sin() * (x4 * x5).sin(),
        10.0 * (-25.0 * x4 * x4).exp() * x3 - 0.1 * x3 * x3 * x3,
        2.0 * (15.0 * (x1 * x5 - x2 * x3)).sin(),
        -x1 * x5 + 5.0 * (20.0 * (x2 - x4)).tanh(),
    )
}

/// The paper's desired trajectory `x_d(t)`
/// `[sin 2t, -cos t, sin 3t + cos(-2t), sin t - cos(-0.5t), sin(-t)]`.
///
/// In the published-code preset the same formula is used as a velocity (SPEC section 2 item 3).
#[inline]
pub fn desired(t: f64) -> State {
    State::new(
        (2.0 * t).sin(),
        -t.cos(),
        (3.0 * t).sin() + (-2.0 * t).cos(),
        t.sin() - (-0.5 * t).cos(),
        (-t).sin(),
    )
}

/// The analytic time derivative `x_d'(t)` of [`desired`].
#[inline]
pub fn desired_rate(t: f64) -> State {
    State::new(
        2.0 * (2.0 * t).cos(),
        t.sin(),
        3.0 * (3.0 * t).cos() - 2.0 * (2.0 * t).sin(),
        t.cos() + 0.5 * (0.5 * t).sin(),
        -t.cos(),
    )
}

/// An upper bound of `|x_d(t)|` over all t (used by the certificate): `sqrt(1+1+4+4+1)`.
pub const DESIRED_NORM_BOUND: f64 = 3.316_624_790_355_4;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn desired_rate_matches_central_differences() {
        for &t in &[0.0, 0.37, 1.5, 7.25, 29.9] {
            let h = 1e-5;
            let fd = (desired(t + h) - desired(t - h)) / (2.0 * h);
            let err = (fd - desired_rate(t)).norm();
            assert!(err < 1e-8, "t = {t}: error {err}");
            assert!(desired(t).norm() <= DESIRED_NORM_BOUND + 1e-12);
        }
    }

    #[test]
    fn drift_at_initial_condition() {
        // Hand-evaluated: f1 = 5 tanh(0) 9 + cos(-3) = cos 3; f3 = 10 e^{-225} 3 - 2.7.
        let f = drift(&State::from(X0));
        assert!((f[0] - 3.0f64.cos()).abs() < 1e-15);
        assert!((f[2] - (30.0 * (-225.0f64).exp() - 2.7)).abs() < 1e-15);
        assert!((f[4] - (5.0 * 40.0f64.tanh())).abs() < 1e-15);
    }
}
