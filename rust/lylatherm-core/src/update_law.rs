//! The update law's configuration (eq. controller, eq. Developed Lb-ThNN): the `law` block of
//! the configuration table, with the conventions the published-code preset changes
//! (`docs/model.md`, sections 1.4, 1.5 and 2). The law's arithmetic is the stepper's
//! (`simulation::closed_loop`); the projection's is [`crate::projection`]. The switches that
//! break the stability proof own their (never covered) terms of the extended certificate:
//! [`ItoCompensationOff`], [`AdaptationGradientOff`], [`ProjectionWithoutClamp`].

use crate::fields::define_blocks;
use crate::robust::terms::{Loop, Term};

/// How the desired trajectory and the controller's feed-forward are formed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Feedforward {
    /// `x_d(t)` is the reference and the feed-forward its analytic derivative (the paper).
    Analytic,
    /// The published code: the reference formula is a velocity `v(t)`; `x_d[0] = 0`,
    /// `x_d[k+1] = x_d[k] + dt v(t_(k+1))`, feed-forward `v(t_k)` for `k >= 1` and `0` at `k = 0`
    /// (`docs/model.md`, section 2, item 3).
    Integrated,
}

crate::fields::named_enum!(Feedforward, "feedforward", {
    Feedforward::Analytic => "analytic",
    Feedforward::Integrated => "integrated",
});

/// The update law's rows of the configuration table, the `law` block (see [`crate::run_fields!`]).
#[macro_export]
#[doc(hidden)]
macro_rules! update_law_fields {
    ($callback:ident { $($rows:tt)* } $($rest:ident)*) => {
        $crate::chain_fields! { $callback { $($rows)*
            // -- the controller and the update law (eq. controller, eq. Developed Lb-ThNN), with the conventions the published-code preset changes (docs/model.md section 2)
            @block law: UpdateLawConfig {
                k_e: f64 = 100.0, $crate::fields::Check::Positive(1e9), "Control gain ke of eq. (controller) (1/s).";
                gamma: f64 = 1.0, $crate::fields::Check::Positive(1e9), "Learning rate gamma of eq. (Developed Lb-ThNN).";
                sigma: f64 = 0.001, $crate::fields::Check::Range(0.0, 1e9), "Forgetting factor sigma of eq. (Developed varrho).";
                theta_bar: f64 = 100.0, $crate::fields::Check::Positive(1e150), "Projection radius theta_bar (eq. projection definition).";
                eps_rel: f64 = 0.1, $crate::fields::Check::Positive(1e6), "Boundary-layer width relative to theta_bar^2: eps = eps_rel theta_bar^2.";
                feedforward: $crate::update_law::Feedforward = $crate::update_law::Feedforward::Analytic, $crate::fields::Check::Any,
                    "Desired trajectory and feed-forward: \"analytic\" (x_d and x_d' from the reference) or \"integrated\" (the published code).";
                ito_compensation: bool = true, $crate::fields::Check::Any, "Include -1/2 (p+1) gamma kT mu in eq. (controller).";
                weight_noise: bool = true, $crate::fields::Check::Any, "Include the diffusion gamma sqrt(kT T) dW in the update law (false, with kT > 0: the deterministic loop that keeps the Ito compensation gain, an ablation).";
                adaptation_gradient: bool = true, $crate::fields::Check::Any, "Include Phi'^T e in the drift of the update law (the published script's gradient is identically zero).";
                mu_gradient_scale: f64 = 1.0, $crate::fields::Check::Range(0.0, 1e6), "Factor on (dmu/dtheta)^T e in the drift: 1 in the paper, 1/2 in the published code.";
                projection: $crate::projection::ProjectionKind = $crate::projection::ProjectionKind::Krstic, $crate::fields::Check::Any,
                    "Projection operator: \"krstic\" (with boundary layer, the paper) or \"radial-shrink\" (the published code).";
                post_step_clamp: bool = true, $crate::fields::Check::Any, "Rescale theta back onto |theta|^2 = theta_bar^2 + eps after a step that overshoots.";
            }
        } $($rest)* }
    };
}

crate::update_law_fields! { define_blocks {} }

/// `ito_compensation = false`: a switch that removes a cancellation of the proof, so its term is
/// never covered (`docs/model.md`, section 8.4).
pub struct ItoCompensationOff;

impl Term for ItoCompensationOff {
    type Block = UpdateLawConfig;
    const NAME: &'static str = "ito_compensation_off";

    fn is_active(block: &UpdateLawConfig, _constants: &Loop) -> bool {
        !block.ito_compensation
    }

    fn coverage(_block: &UpdateLawConfig, _constants: &Loop) -> Result<(), &'static str> {
        Err("without -1/2 (p+1) gamma kT mu in the controller the Ito term 1/2 gamma (p+1) kT T of the weight noise is not cancelled in LV (the proof's cancellation), so the theorem's LV bound does not hold")
    }
}

/// `adaptation_gradient = false`: a switch that removes the gradient's cancellation, never
/// covered.
pub struct AdaptationGradientOff;

impl Term for AdaptationGradientOff {
    type Block = UpdateLawConfig;
    const NAME: &'static str = "adaptation_gradient_off";

    fn is_active(block: &UpdateLawConfig, _constants: &Loop) -> bool {
        !block.adaptation_gradient
    }

    fn coverage(_block: &UpdateLawConfig, _constants: &Loop) -> Result<(), &'static str> {
        Err("without Phi'^T e in the update law the cross term e^T Phi' theta~ of LV is not cancelled (the proof's cancellation), and nothing bounds it")
    }
}

/// `projection = "radial-shrink"` with `post_step_clamp = false`: nothing keeps `|theta| <= r`,
/// never covered (the radial shrink with the clamp is).
pub struct ProjectionWithoutClamp;

impl Term for ProjectionWithoutClamp {
    type Block = UpdateLawConfig;
    const NAME: &'static str = "projection_without_clamp";

    fn is_active(block: &UpdateLawConfig, _constants: &Loop) -> bool {
        block.projection == crate::projection::ProjectionKind::RadialShrink && !block.post_step_clamp
    }

    fn coverage(_block: &UpdateLawConfig, _constants: &Loop) -> Result<(), &'static str> {
        Err("the radial shrink without the post-step clamp does not keep |theta| <= r = sqrt(theta_bar^2 + eps): the projection lemma, |theta~| <= theta_bar + r and the remainder bound rho0 need it")
    }
}
