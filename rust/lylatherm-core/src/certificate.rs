//! The Lyapunov certificate (`docs/model.md`, section 3): the gain condition of the stability
//! theorem (eq. gain condition) and the discrete-step condition of the Euler loop, and the
//! admissible range of `kT` they leave. The shield that keeps actions inside that range is
//! [`crate::shield::Shield`].
//!
//! For the law family `|dmu/dtheta| <= 2 ctheta r |e|` with `r = sqrt(theta_bar^2 + eps)`, so in
//! eq. (bound on the partial of mu) `c2 = 2 ctheta r`, `c1 = c0' = 0`, and the theorem needs
//! `b0 = min(ke/2 - gamma c2 (p+1) kT theta_bar, sigma/2) > b2`.
//! The Euler error dynamics have the effective gain `g = ke + 1/2 (p+1) gamma kT c` (just `ke`
//! without the Ito compensation term); the step is free of sign flips while `dt g < 1`.

use crate::config::Config;
use crate::law::Action;
use crate::plant::{drift_bound, reference_bound};

/// The margins of one configuration and action. Positive margins hold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Certificate {
    /// `b0 = min(ke/2 - gamma c2 (p+1) kT theta_bar, sigma/2)`.
    pub b0: f64,
    /// `b0 - b2` (gain condition holds when `> 0`).
    pub gain_margin: f64,
    /// A-priori bound of the law coefficient `c` with `|theta| <= r`, `|x| <= x_bound` and
    /// `|e| <= x_bound + max |x_d|`.
    pub law_coefficient_bound: f64,
    /// `1 - dt g` with `c` at its a-priori bound (discrete-step condition holds when `> 0`).
    pub step_margin: f64,
    /// Largest `kT` the gain condition allows for this law (`inf` when `ctheta = 0`; negative
    /// when no `kT` is admissible because `sigma/2 <= b2`).
    pub k_t_max_gain: f64,
    /// Largest `kT` the discrete-step condition allows (a priori; negative when `dt ke >= 1`).
    pub k_t_max_step: f64,
    /// `min(k_t_max_gain, k_t_max_step)`: the admissible range is `[0, k_t_max]` when `>= 0`.
    pub k_t_max: f64,
    /// `x_d_bar`, the reference's bound (the paper's assumption on `x_d`).
    pub reference_bound: f64,
    /// An a-priori bound of the plant's drift `|f(x)|` over `|x| <= x_bound`: what the network
    /// has to cancel inside the state bound.
    pub drift_bound: f64,
    /// Above this RMS of `|f - Phi|` the approximation has blown up ([`approximation_limit`]).
    pub approximation_limit: f64,
    /// Both conditions hold for this action.
    pub admissible: bool,
}

/// The effective gain `g` of the Euler error dynamics at law coefficient `c`.
pub fn effective_gain(config: &Config, action: &Action, law_coefficient: f64) -> f64 {
    let compensation = if config.ito_compensation {
        0.5 * (config.parameter_count() as f64 + 1.0) * config.gamma * action.k_t * law_coefficient
    } else {
        0.0
    };
    config.k_e + compensation
}

/// `1 - dt g` at a measured law coefficient `c` (for example the largest `c` of an interval).
pub fn step_margin_at(config: &Config, action: &Action, law_coefficient: f64) -> f64 {
    1.0 - config.dt * effective_gain(config, action, law_coefficient)
}

/// The certificate with the a-priori bound taken at `|x| <= x_bound`.
pub fn certify_with_bound(config: &Config, action: &Action, x_bound: f64) -> Certificate {
    let p1 = config.parameter_count() as f64 + 1.0;
    let r = config.weight_radius();
    let law = &action.law;
    let c2 = 2.0 * law.ctheta * r;
    let gain_term = config.k_e / 2.0 - config.gamma * c2 * p1 * action.k_t * config.theta_bar;
    let b0 = gain_term.min(config.sigma / 2.0);
    let gain_margin = b0 - config.certificate_rate;
    let k_t_max_gain = if config.sigma / 2.0 <= config.certificate_rate || config.k_e / 2.0 <= config.certificate_rate {
        -1.0
    } else if c2 > 0.0 {
        (config.k_e / 2.0 - config.certificate_rate) / (config.gamma * c2 * p1 * config.theta_bar)
    } else {
        f64::INFINITY
    };
    let reference_bound = reference_bound(config);
    let e_bound = x_bound + reference_bound;
    let c_bound = law.coefficient(x_bound * x_bound, r * r, e_bound * e_bound);
    let step_margin = step_margin_at(config, action, c_bound);
    let k_t_max_step = if config.dt * config.k_e >= 1.0 {
        -1.0
    } else if config.ito_compensation && c_bound > 0.0 {
        (1.0 / config.dt - config.k_e) / (0.5 * p1 * config.gamma * c_bound)
    } else {
        f64::INFINITY
    };
    let k_t_max = k_t_max_gain.min(k_t_max_step);
    Certificate {
        b0,
        gain_margin,
        law_coefficient_bound: c_bound,
        step_margin,
        k_t_max_gain,
        k_t_max_step,
        k_t_max,
        reference_bound,
        drift_bound: drift_bound(config, x_bound),
        approximation_limit: approximation_limit(config),
        admissible: gain_margin > 0.0 && step_margin > 0.0,
    }
}

/// The largest admissible `kT` for `law` under `config`: the certificate's
/// `k_t_max`, which does not depend on the action's own `kT`. Negative when no `kT` is
/// admissible; infinite when neither condition bounds `kT` (for example the zero law).
pub fn admissible_k_t(config: &Config, law: &crate::law::TemperatureLaw) -> f64 {
    certify(config, &Action { k_t: 0.0, law: *law }).k_t_max
}

/// How many times the a-priori drift bound the RMS of `|f - Phi|` may reach before the
/// approximation counts as blown up ([`approximation_limit`]).
pub const APPROXIMATION_LIMIT_FACTOR: f64 = 100.0;

/// Above this RMS of `|f(x) - Phi(x, theta)|` over a stretch of steps the approximation has
/// blown up: `100` times the a-priori bound of `|f|` over `|x| <= state_bound`. The network's
/// output is then far outside anything the drift it learns could be (the weights have wound up,
/// for example under actuator saturation), even though `x` stays bounded and the run has not
/// diverged. Reported by `RunResult.approximation_blown_up` and the environments'
/// `info["approximation_blown_up"]`.
pub fn approximation_limit(config: &Config) -> f64 {
    APPROXIMATION_LIMIT_FACTOR * drift_bound(config, config.state_bound)
}

/// Whether an RMS of `|f - Phi|` means the approximation has blown up (above
/// [`approximation_limit`], or not finite).
pub fn approximation_blown_up(config: &Config, rms_f: f64) -> bool {
    rms_f.is_infinite() || rms_f > approximation_limit(config)
}

/// The certificate with the a-priori bound at the configured divergence bound `|x| <= state_bound`.
pub fn certify(config: &Config, action: &Action) -> Certificate {
    certify_with_bound(config, action, config.state_bound)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::law::Case;

    #[test]
    fn paper_s4_violates_the_gain_condition_and_s2_satisfies_it() {
        let config = Config::paper();
        let s4 = certify(&config, &Case::S4.action(0.03));
        assert!(s4.gain_margin < 0.0);
        // ke/2 - 2 * 0.01 * r * 996 * 0.03 * 100 with r = sqrt(11000)
        let expected = 50.0 - 2.0 * 0.01 * 11000f64.sqrt() * 996.0 * 0.03 * 100.0;
        assert!((s4.b0 - expected).abs() < 1e-9);
        let s2 = certify(&config, &Case::S2.action(0.03));
        assert!(s2.gain_margin > 0.0 && s2.k_t_max_gain.is_infinite());
        assert!(s2.step_margin > 0.0 && s2.admissible);
        // At kT_max_step the a-priori step margin is exactly zero.
        let edge = certify(&config, &Action { k_t: s2.k_t_max_step, ..Case::S2.action(0.03) });
        assert!(edge.step_margin.abs() < 1e-12);
    }

    #[test]
    fn admissible_k_t_is_the_edge_of_the_admissible_set() {
        let config = Config::paper();
        for case in [Case::S2, Case::S3, Case::S4] {
            let law = case.action(0.03).law;
            let k = admissible_k_t(&config, &law);
            assert!(k > 0.0 && k.is_finite());
            assert!(certify(&config, &Action { k_t: k * (1.0 - 1e-9), law }).admissible, "{case:?}");
            assert!(!certify(&config, &Action { k_t: k * (1.0 + 1e-9), law }).admissible, "{case:?}");
        }
        assert!(admissible_k_t(&config, &Case::S1.action(0.0).law).is_infinite());
    }

    #[test]
    fn coarse_step_breaks_the_discrete_condition_for_s2() {
        let config = Config { dt: 5e-3, ..Config::paper() };
        let c = certify(&config, &Case::S2.action(0.03));
        // g = 100 + 498 * 0.03 * 9 = 234.46; dt g = 1.17
        assert!((c.step_margin - (1.0 - 5e-3 * (100.0 + 498.0 * 0.03 * 9.0))).abs() < 1e-12);
        assert!(!c.admissible);
    }
}
