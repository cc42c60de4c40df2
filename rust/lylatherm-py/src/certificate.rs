//! The certificate's margins (`docs/model.md`, section 3) for a configuration and an action.

use crate::config::PyConfig;
use crate::errors::OrPyErr;
use crate::records::record;
use lylatherm_core::certificate::{admissible_k_t, certify_with_bound, Certificate};
use lylatherm_core::{Action, TemperatureLaw};
use pyo3::prelude::*;

/// A law `(c0, cx, ctheta, ce)` as the core's type.
pub fn law_from(law: (f64, f64, f64, f64)) -> TemperatureLaw {
    TemperatureLaw { c0: law.0, cx: law.1, ctheta: law.2, ce: law.3 }
}

record! {
    /// The margins of the gain condition and of the discrete-step condition for one action
    /// (positive margins hold), and the admissible range of kT for its law.
    struct PyCertificate(Certificate) as "Certificate";
    fields {
        /// b0 = min(ke/2 - 1/2 gamma c2 (p+1) kT (theta_bar + r), sigma/2).
        b0: "float" = |c, py| c.b0;
        /// b0 - b2: the gain condition holds when > 0.
        gain_margin: "float" = |c, py| c.gain_margin;
        /// A-priori bound of the law coefficient c with |theta| <= r and |x| <= x_bound.
        law_coefficient_bound: "float" = |c, py| c.law_coefficient_bound;
        /// 1 - dt g with c at its a-priori bound: the discrete-step condition holds when > 0.
        step_margin: "float" = |c, py| c.step_margin;
        /// Largest kT the gain condition allows (inf when ctheta = 0).
        k_t_max_gain: "float" = |c, py| c.k_t_max_gain;
        /// Largest kT the discrete-step condition allows.
        k_t_max_step: "float" = |c, py| c.k_t_max_step;
        /// min(k_t_max_gain, k_t_max_step): the admissible range is [0, k_t_max].
        k_t_max: "float" = |c, py| c.k_t_max;
        /// x_d_bar, the reference's bound.
        reference_bound: "float" = |c, py| c.reference_bound;
        /// A-priori bound of |f(x)| over |x| <= x_bound.
        drift_bound: "float" = |c, py| c.drift_bound;
        /// Above this RMS of |f - Phi| over a stretch the approximation has blown up: 100 times the a-priori bound of |f| over |x| <= state_bound.
        approximation_limit: "float" = |c, py| c.approximation_limit;
        /// Both conditions hold for this action (under certificate_scope = "extended": the extended gain condition, and every active ingredient covered).
        admissible: "bool" = |c, py| c.admissible;
        /// The extended certificate's b0 (docs/model.md section 8.4): a quarter of ke or sigma where an ingredient's cross term takes the other quarter.
        extended_b0: "float" = |c, py| c.extended.b0;
        /// The extended b0 - b2.
        extended_gain_margin: "float" = |c, py| c.extended.gain_margin;
        /// The largest kT the extended gain condition allows.
        extended_k_t_max_gain: "float" = |c, py| c.extended.k_t_max_gain;
        /// The computable part of b1 (without the approximation bound eps_bar): sigma theta_bar^2 / 2 and every active ingredient's term.
        b1_known: "float" = |c, py| c.extended.b1_known;
        /// sqrt(2 alpha2 b1_known / b2): the theorem's ultimate bound of |e| is at least this.
        ultimate_error_bound: "float" = |c, py| c.extended.ultimate_error_bound;
        /// alpha2 of V <= alpha2 |z|^2 (with the Ornstein-Uhlenbeck state when it is in z).
        alpha2: "float" = |c, py| c.extended.alpha2;
        /// The active scenario ingredients and modifications, by name.
        ingredients: "list[str]" = |c, py| c.extended.active_ingredients().map(|i| i.name()).collect::<Vec<_>>();
        /// The active ones the extended certificate covers.
        covered: "list[str]" = |c, py| c.extended.active_ingredients().filter(|i| c.extended.covers(*i)).map(|i| i.name()).collect::<Vec<_>>();
        /// The active ones it does not cover, each with the reason.
        not_covered: "dict[str, str]" = |c, py| c.extended.uncovered().map(|(i, r)| (i.name(), r)).collect::<std::collections::BTreeMap<_, _>>();
        /// Every active ingredient is covered and the extended conditions hold.
        extended_admissible: "bool" = |c, py| c.extended.admissible;
        /// Which level holds (docs/model.md section 3.2): "certified" (the whole theorem), "necessary-only" (b0 > b2 and the step condition, the shield's admissible set, but not the whole gain condition: nothing is guaranteed) or "inadmissible".
        level: "str" = |c, py| c.level.name();
        /// a0 of the bound rho0(|x|) = a2 |x|^2 + a1 |x| + a0 of the network's Taylor remainder (docs/model.md section 3.1).
        remainder_a0: "float" = |c, py| c.whole.remainder[0];
        /// a1 of rho0.
        remainder_a1: "float" = |c, py| c.whole.remainder[1];
        /// a2 of rho0.
        remainder_a2: "float" = |c, py| c.whole.remainder[2];
        /// The assumed bound eps_bar of the ideal network's approximation error (the configuration's eps_bar; an assumption, not a fit).
        eps_bar: "float" = |c, py| c.whole.eps_bar;
        /// The theorem's b1 = eps_bar^2 / (2 ke) + b1_known.
        b1: "float" = |c, py| c.whole.b1;
        /// alpha1 = 1/2 min(1, 1/gamma).
        alpha1: "float" = |c, py| c.whole.alpha1;
        /// The a-priori |z(0)| the gain condition is evaluated at: |e(0)| <= |x0| + x0_spread sqrt(n) + x_d_bar, |theta~(0)| <= theta_bar + r.
        initial_norm: "float" = |c, py| c.whole.initial_norm;
        /// The gain condition's argument s0 = sqrt(alpha2/alpha1 (|z(0)|^2 + b1/b2)).
        whole_argument: "float" = |c, py| c.whole.argument;
        /// rho(s0) = rho0(s0 + x_d_bar) s0, the Taylor remainder's term.
        remainder_term: "float" = |c, py| c.whole.remainder_term;
        /// b0 - b2 - rho(s0): the whole gain condition holds when >= 0; the amount it fails by when negative.
        whole_margin: "float" = |c, py| c.whole.margin;
        /// b0 - b2 - rho(sqrt(alpha2/alpha1 b1/b2)): the set S of the theorem exists when > 0.
        set_margin: "float" = |c, py| c.whole.set_margin;
        /// rho^-1(b0 - b2), the radius of the domain D (inf when rho = 0, NaN when b0 <= b2).
        domain_radius: "float" = |c, py| c.whole.domain_radius;
        /// The largest lambda the theorem allows, alpha1 domain_radius^2 (the smallest is alpha2 b1 / b2).
        lambda_max: "float" = |c, py| c.whole.lambda_range.1;
        /// When certified: the radius of the theorem's bound of |z| (at 95% when it gives one, as t -> inf); NaN otherwise.
        certified_radius: "float" = |c, py| c.whole.certified_radius;
        /// When certified: the probability that goes with certified_radius; NaN otherwise.
        certified_probability: "float" = |c, py| c.whole.certified_probability;
        /// What blocks the whole condition ("" when it holds and every ingredient is covered).
        blocking_term: "str" = |c, py| c.whole.blocking_term.unwrap_or("");
        /// The value of the blocking part of rho(s0) (NaN when the block is not the remainder).
        blocking_value: "float" = |c, py| c.whole.blocking_value;
        /// The bounds a declared plant's user supplied instead of the computed ones (drift_bound, reference_bound, reference_velocity_bound), each an assumption of this certificate; empty when every bound is computed.
        assumptions: "list[str]" = |c, py| c.assumed.described();
    }
    methods {}
}

/// The certificate of `config` for the action (`k_t`, `law`), with the a-priori bound taken at
/// `|x| <= x_bound` (default: the configuration's `state_bound`).
#[pyfunction]
#[pyo3(signature = (config, k_t, law, x_bound = None))]
pub fn certify(
    config: &PyConfig,
    k_t: f64,
    law: (f64, f64, f64, f64),
    x_bound: Option<f64>,
) -> PyResult<PyCertificate> {
    let action = Action { k_t, law: law_from(law) };
    action.validate().or_py()?;
    let bound = x_bound.unwrap_or(config.inner.numerics.state_bound);
    lylatherm_core::error::check_positive_bound("x_bound", bound).or_py()?;
    Ok(PyCertificate { inner: certify_with_bound(&config.inner, &action, bound) })
}

/// The largest admissible kT for `law` under `config`.
#[pyfunction]
pub fn admissible_k_t_for(config: &PyConfig, law: (f64, f64, f64, f64)) -> PyResult<f64> {
    let law = law_from(law);
    law.validate().or_py()?;
    Ok(admissible_k_t(&config.inner, &law))
}

/// Adds `Certificate` and the functions above to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyCertificate>()?;
    m.add_function(wrap_pyfunction!(certify, m)?)?;
    m.add_function(wrap_pyfunction!(admissible_k_t_for, m)?)?;
    Ok(())
}
