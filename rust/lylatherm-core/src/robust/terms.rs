//! The vocabulary of the extended certificate's terms (`docs/model.md`, section 8.4): what a
//! scenario ingredient, a robust modification or a switch of the law adds to the generator `LV`
//! of the Lyapunov function, written by the part itself. Each part implements [`Term`] next to
//! its own code (as it implements `scenario::Ingredient` for its hooks into the step); the
//! certificate (`certificate::Ingredient`) lists the parts once and sums their terms in that
//! order.
//!
//! A term speaks in the loop's constants ([`Loop`]) and adds to [`Terms`]: a coefficient `a` of a
//! cross term `a |e|`, a coefficient `b` of a cross term `b |theta~|`, a constant of `b1`, the
//! Ornstein-Uhlenbeck state's part of `V`, or a shift of the theorem's domain for `x`.

use crate::robust::AntiWindup;

/// The loop's constants the terms are written in, read once from the configuration by the
/// certificate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Loop {
    /// `n`, the plant's dimension.
    pub n: f64,
    /// The control gain `ke`.
    pub k_e: f64,
    /// The learning rate `gamma`.
    pub gamma: f64,
    /// The leakage `sigma`.
    pub sigma: f64,
    /// The projection radius `theta_bar` (the ideal weights' bound).
    pub theta_bar: f64,
    /// `r = sqrt(theta_bar^2 + eps)`, the projection ball's radius: `|theta~| <= theta_bar + r`.
    pub radius: f64,
    /// `x_d_bar`, the reference's bound (with the switching reference's largest amplitude).
    pub reference_bound: f64,
    /// `L`, the network's a-priori bound of `|Phi'|` (the Jacobian in the weights) over
    /// `|x| <= state_bound` and the ball `|theta| <= r`.
    pub weight_jacobian: f64,
    /// The assumed approximation bound `eps_bar`.
    pub eps_bar: f64,
    /// The chosen decay rate `b2`.
    pub rate: f64,
    /// The assumed `sup |u_sat - u_cmd|` (`deficit_bound`; infinite when none is assumed).
    pub deficit_bound: f64,
    /// The anti-windup scheme.
    pub anti_windup: AntiWindup,
    /// Whether the actuator saturates (`u_max` finite).
    pub saturates: bool,
    /// The sensor noise's standard deviation (0 without it).
    pub sensor_noise_std: f64,
    /// How far `x_d` can jump when the changing plant parameter jumps: `2 x_d_bar` when the
    /// parameter is one of the reference's, 0 otherwise.
    pub reference_jump: f64,
}

/// What the active parts add, in the order of the certificate's listing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Terms {
    /// `a` of the cross terms `a |e|` in `LV`.
    pub e_cross: f64,
    /// `b` of the cross terms `b |theta~|` in `LV`.
    pub theta_cross: f64,
    /// The constant part of `b1` that does not depend on the action (the sensor noise's,
    /// which does, is [`Term::add_at_action`]).
    pub constant: f64,
    /// When the Ornstein-Uhlenbeck state `eta` joins `z`: its term `4 n s^2 / ke` of `b1` (from
    /// `(a + |eta|) |e| <= ke/4 |e|^2 + 2 a^2/ke + 2 |eta|^2/ke` and `V_eta = 2 |eta|^2 / (ke w)`).
    pub noise_state: Option<f64>,
    /// `alpha2` of `V <= alpha2 |z|^2`.
    pub alpha2: f64,
    /// What joins `x_d_bar` in the theorem's domain for `x` (the augmented error's
    /// `|e_D| <= deficit_bound / ke`).
    pub domain_shift: f64,
}

impl Terms {
    /// The nominal loop's: no cross term, `b1 = sigma theta_bar^2 / 2`,
    /// `alpha2 = 1/2 max(1, 1/gamma)`.
    pub fn nominal(constants: &Loop) -> Self {
        Self {
            e_cross: 0.0,
            theta_cross: 0.0,
            constant: 0.5 * constants.sigma * constants.theta_bar * constants.theta_bar,
            noise_state: None,
            alpha2: 0.5 * (1.0f64).max(1.0 / constants.gamma),
            domain_shift: 0.0,
        }
    }
}

/// What an action sets that the terms depend on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AtAction {
    /// The effective gain `g` of the Euler error dynamics at the a-priori `c`.
    pub gain: f64,
    /// The step `dt`.
    pub dt: f64,
    /// `1/2 gamma (p+1) kT c` with `c` at its a-priori bound: the weight noise's Ito coefficient.
    pub ito: f64,
}

/// A part's term in the extended certificate (`docs/model.md`, section 8.4): when it is active,
/// whether the certificate covers it, and what it adds to `LV`.
pub trait Term {
    /// The configuration block it reads.
    type Block;

    /// Its name in reports (`Certificate.ingredients`, `.covered`, `.not_covered`).
    const NAME: &'static str;

    /// Whether its bound of a cross term takes `|x| <= state_bound` (through `L`): then it is not
    /// covered where the ultimate bound it leads to leaves the state bound.
    const WITHIN_STATE_BOUND: bool = false;

    /// Whether `block` switches it on.
    fn is_active(block: &Self::Block, constants: &Loop) -> bool;

    /// Whether the certificate covers it when active, and if not, why.
    fn coverage(block: &Self::Block, constants: &Loop) -> Result<(), &'static str> {
        let _ = (block, constants);
        Ok(())
    }

    /// Adds its terms when active (`covered`: whether [`Term::coverage`] holds).
    fn add(block: &Self::Block, constants: &Loop, covered: bool, terms: &mut Terms) {
        let _ = (block, constants, covered, terms);
    }

    /// Adds its part of `b1` that depends on the action, when active.
    fn add_at_action(block: &Self::Block, constants: &Loop, action: &AtAction, constant: &mut f64) {
        let _ = (block, constants, action, constant);
    }
}
