//! Robust modifications of the update law and anti-windup under actuator limits
//! (`docs/model.md`, section 8). Each is off by default, and off it changes no arithmetic.
//!
//! - **Anti-windup** ([`AntiWindup`]): under `u_max`, `"freeze"` drops the gradient term
//!   `Phi'^T e` of eq. (Developed varrho) in every step in which a component of `u` saturates;
//!   `"augmented"` is the augmented-error scheme (Monopoli 1975; Karason and Annaswamy 1994):
//!   the adaptation and the temperature law use `eps = e - e_D` with
//!
//!   ```text
//!   e_D' = -g e_D + (u_sat - u_cmd),   e_D(0) = 0,   g = ke + 1/2 (p+1) gamma kT c
//!   ```
//!
//!   With the filter's gain equal to the loop's gain `g`, `eps` obeys the unsaturated error
//!   equation exactly, so the paper's theorem holds for `(eps, theta~)` whatever the limit.
//!   `"augmented-freeze"` also drops `Phi'^T eps` in a saturated step: measured, it keeps every
//!   run of the scripted study bounded where the augmented error alone let the plant's state wander
//!   out of the approximation domain under a low `kT` (section 8.1; `LyLATherm-Disturbed-v2`).
//!   The certificate covers it with a larger constant: the cross term the frozen gradient leaves
//!   is bounded through the projection ([`Freeze::cross_term`]).
//! - **Dead zone** (`dead_zone`): no update of `theta` (drift, leakage and noise) in a step in
//!   which the adaptation's error is shorter than the width.
//! - **e-modification** (`e_modification`): the leakage `-sigma theta` of eq. (Developed
//!   varrho) becomes `-(sigma + sigma_e |e|) theta` (Narendra and Annaswamy 1987).
//!
//! Each modification owns its term of the extended certificate ([`terms::Term`]: [`DeadZone`],
//! [`EModification`], [`Freeze`]); [`terms`] is the vocabulary every part's term is written in.

use crate::fields::{define_blocks, named_enum};
use terms::{Loop, Term, Terms};

pub mod terms;

/// What the adaptation does while the actuator saturates (`docs/model.md`, section 8.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum AntiWindup {
    /// Nothing: the adaptation sees the error the saturated input leaves (the paper's law).
    Off,
    /// Drop `Phi'^T e` from the drift in every saturated step (leakage and noise stay).
    Freeze,
    /// The augmented error `eps = e - e_D`, `e_D' = -g e_D + (u_sat - u_cmd)`.
    Augmented,
    /// The augmented error, and no `Phi'^T eps` in a saturated step (the two together).
    AugmentedFreeze,
}

named_enum!(AntiWindup, "anti_windup", {
    AntiWindup::Off => "off",
    AntiWindup::Freeze => "freeze",
    AntiWindup::Augmented => "augmented",
    AntiWindup::AugmentedFreeze => "augmented-freeze",
});

/// The modifications of one configuration, read once when a run is built.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Modifications {
    /// The anti-windup scheme.
    pub anti_windup: AntiWindup,
    /// `w^2`, the squared dead-zone width (0: no dead zone).
    pub dead_zone_sq: f64,
    /// `sigma_e` of the e-modification (0: the paper's leakage).
    pub e_modification: f64,
}

impl Modifications {
    /// None of them: the paper's law.
    pub const NONE: Self = Self { anti_windup: AntiWindup::Off, dead_zone_sq: 0.0, e_modification: 0.0 };

    /// From the configuration's fields `anti_windup`, `dead_zone` and `e_modification`.
    pub fn new(anti_windup: AntiWindup, dead_zone: f64, e_modification: f64) -> Self {
        Self { anti_windup, dead_zone_sq: dead_zone * dead_zone, e_modification }
    }

    /// Whether the weights are updated in a step whose adaptation error has squared norm
    /// `error_sq`: outside the dead zone.
    #[inline(always)]
    pub fn adapts(&self, error_sq: f64) -> bool {
        !(self.dead_zone_sq > 0.0 && error_sq < self.dead_zone_sq)
    }

    /// Whether the gradient term `Phi'^T e` acts in a step (the freezes drop it while saturated).
    #[inline(always)]
    pub fn gradient_acts(&self, saturated: bool) -> bool {
        !(saturated && matches!(self.anti_windup, AntiWindup::Freeze | AntiWindup::AugmentedFreeze))
    }

    /// The leakage factor: `sigma`, plus `sigma_e |e|` under the e-modification.
    #[inline(always)]
    pub fn leakage(&self, sigma: f64, error_sq: f64) -> f64 {
        if self.e_modification > 0.0 {
            sigma + self.e_modification * error_sq.sqrt()
        } else {
            sigma
        }
    }

    /// Whether the augmented error `e_D` is integrated.
    #[inline(always)]
    pub fn augmented(&self) -> bool {
        matches!(self.anti_windup, AntiWindup::Augmented | AntiWindup::AugmentedFreeze)
    }
}

/// Which certificate the shield and the margins use (`docs/model.md`, section 8.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum CertificateScope {
    /// The paper's theorem for the nominal loop (section 3), whatever the scenario.
    Nominal,
    /// The theorem re-derived under the configured scenario ingredients and modifications:
    /// reserved margins, the ingredients' terms in `b1`, and an action is admissible only when
    /// every active ingredient is covered.
    Extended,
}

named_enum!(CertificateScope, "certificate_scope", {
    CertificateScope::Nominal => "nominal",
    CertificateScope::Extended => "extended",
});

/// The certificate's rows of the configuration table, the `certificate` block (see [`crate::run_fields!`]).
#[macro_export]
#[doc(hidden)]
macro_rules! certificate_fields {
    ($callback:ident { $($rows:tt)* } $($rest:ident)*) => {
        $crate::chain_fields! { $callback { $($rows)*
            // -- the certificate (docs/model.md sections 3 and 8.4)
            @block certificate: CertificateConfig {
                certificate_rate: f64 = 2.5e-4, $crate::fields::Check::Positive(1e9), "The chosen decay rate b2 > 0 of the gain condition.";
                eps_bar: f64 = 0.0, $crate::fields::Check::Range(0.0, 1e12),
                    "An assumption, not a measurement: the bound eps_bar of the ideal network's approximation error |f - Phi(x, theta*)| over the approximation domain, which the theorem's b1 needs (docs/model.md section 3.2). The default 0 is the most favourable value (the network represents f exactly there); no offline fit of theta* backs it. A larger value only enlarges b1.";
                deficit_bound: f64 = f64::INFINITY, $crate::fields::Check::PositiveOrInfinite,
                    "An assumption: the bound sup |u_sat - u_cmd| of the actuator's deficit under which the certificate covers saturation with anti_windup = \"augmented\" or \"augmented-freeze\" (then |e_D| <= deficit_bound / ke enters the theorem's domain; docs/model.md section 8.1). inf (the default): none assumed, saturation not covered.";
                certificate_scope: $crate::robust::CertificateScope = $crate::robust::CertificateScope::Nominal, $crate::fields::Check::Any,
                    "Which certificate the shield and the margins use: \"nominal\" (the paper's theorem for the nominal loop: every v0 task) or \"extended\" (the theorem re-derived under the configured scenario ingredients and modifications, docs/model.md section 8.4).";
            }
        } $($rest)* }
    };
}

crate::certificate_fields! { define_blocks {} }

/// The robust modifications' rows of the configuration table, the `robust` block (see [`crate::run_fields!`]).
#[macro_export]
#[doc(hidden)]
macro_rules! robust_fields {
    ($callback:ident { $($rows:tt)* } $($rest:ident)*) => {
        $crate::chain_fields! { $callback { $($rows)*
            // -- robust modifications of the update law and anti-windup (docs/model.md section 8), each off by default
            @block robust: RobustConfig {
                anti_windup: $crate::robust::AntiWindup = $crate::robust::AntiWindup::Off, $crate::fields::Check::Any,
                    "Anti-windup under u_max: \"off\" (the paper's law), \"freeze\" (no Phi'^T e in a saturated step), \"augmented\" (the adaptation and the law use e - e_D with e_D' = -g e_D + (u_sat - u_cmd), g = ke + 1/2 (p+1) gamma kT c the loop's gain) or \"augmented-freeze\" (both).";
                dead_zone: f64 = 0.0, $crate::fields::Check::Range(0.0, 1e6),
                    "Dead zone: no update of theta in a step whose adaptation error |e| is below this width (0: none).";
                e_modification: f64 = 0.0, $crate::fields::Check::Range(0.0, 1e9),
                    "e-modification: the leakage -sigma theta becomes -(sigma + e_modification |e|) theta (0: the paper's).";
            }
        } $($rest)* }
    };
}

crate::robust_fields! { define_blocks {} }

/// The dead zone's term (`docs/model.md`, section 8.2).
pub struct DeadZone;

impl Term for DeadZone {
    type Block = RobustConfig;
    const NAME: &'static str = "dead_zone";
    const WITHIN_STATE_BOUND: bool = true;

    fn is_active(block: &RobustConfig, _constants: &Loop) -> bool {
        block.dead_zone > 0.0
    }

    fn coverage(_block: &RobustConfig, constants: &Loop) -> Result<(), &'static str> {
        if constants.sensor_noise_std > 0.0 {
            Err("under sensor noise the zone |e~| < w is one of the measured error e~ = e + n, which does not bound the true |e| the argument needs inside the zone")
        } else {
            Ok(())
        }
    }

    fn add(block: &RobustConfig, constants: &Loop, covered: bool, terms: &mut Terms) {
        if covered {
            terms.constant += DeadZone::constant(block.dead_zone, constants, terms.alpha2);
        }
    }
}

impl DeadZone {
    /// The constant a dead zone of width `width` adds to `b1` (`docs/model.md`, section 8.2):
    /// inside the zone the weights stand still, so the gradient no longer cancels
    /// `e^T Phi' theta~` and the leakage's `-sigma |theta~|^2` is gone. With `|e| < w`,
    /// `|Phi'| <= L` over `|x| <= state_bound` and the ball, and `|theta~| <= theta_bar + r`:
    /// `w (L (theta_bar + r) + eps_bar)`, and `(b2/alpha2) (theta_bar + r)^2 / (2 gamma)` to keep
    /// `LV <= -(b2/alpha2) V + b1` without the leakage (10.5 at the defaults).
    pub fn constant(width: f64, constants: &Loop, alpha2: f64) -> f64 {
        let span = constants.theta_bar + constants.radius;
        let rate = constants.rate / alpha2;
        width * (constants.weight_jacobian * span + constants.eps_bar) + rate * span * span / (2.0 * constants.gamma)
    }
}

/// The e-modification's term (`docs/model.md`, section 8.3): the cross term
/// `1/2 sigma_e theta_bar^2 |e|`.
pub struct EModification;

impl Term for EModification {
    type Block = RobustConfig;
    const NAME: &'static str = "e_modification";

    fn is_active(block: &RobustConfig, _constants: &Loop) -> bool {
        block.e_modification > 0.0
    }

    fn coverage(_block: &RobustConfig, constants: &Loop) -> Result<(), &'static str> {
        if constants.sigma <= 0.0 {
            Err("the e-modification's leakage vanishes with e and gives no uniform rate in theta~ without sigma > 0")
        } else {
            Ok(())
        }
    }

    fn add(block: &RobustConfig, constants: &Loop, _covered: bool, terms: &mut Terms) {
        terms.e_cross += 0.5 * block.e_modification * constants.theta_bar * constants.theta_bar;
    }
}

/// The term of `anti_windup = "freeze"` or `"augmented-freeze"` (`docs/model.md`, section 8.1):
/// the cross term the frozen gradient leaves while saturated, bounded through the projection.
pub struct Freeze;

impl Term for Freeze {
    type Block = RobustConfig;
    const NAME: &'static str = "anti_windup_freeze";
    const WITHIN_STATE_BOUND: bool = true;

    fn is_active(block: &RobustConfig, constants: &Loop) -> bool {
        matches!(block.anti_windup, AntiWindup::Freeze | AntiWindup::AugmentedFreeze) && constants.saturates
    }

    fn coverage(_block: &RobustConfig, constants: &Loop) -> Result<(), &'static str> {
        if Freeze::cross_term(constants).is_finite() {
            Ok(())
        } else {
            Err("the bound of the cross term e^T Phi' theta~ a frozen gradient leaves overflows")
        }
    }

    fn add(_block: &RobustConfig, constants: &Loop, covered: bool, terms: &mut Terms) {
        if covered {
            terms.e_cross += Freeze::cross_term(constants);
        }
    }
}

impl Freeze {
    /// The coefficient `a` of the cross term a frozen gradient leaves in `LV` while saturated:
    /// `e^T Phi' theta~ <= L (theta_bar + r) |e|`, with `L` the network's a-priori bound of
    /// `|Phi'|` over `|x| <= state_bound` and the ball `|theta| <= r` and
    /// `|theta~| <= theta_bar + r`.
    pub fn cross_term(constants: &Loop) -> f64 {
        constants.weight_jacobian * (constants.theta_bar + constants.radius)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn off_changes_nothing() {
        let none = Modifications::new(AntiWindup::Off, 0.0, 0.0);
        assert_eq!(none, Modifications::NONE);
        assert!(none.adapts(0.0) && none.gradient_acts(true) && !none.augmented());
        assert_eq!(none.leakage(0.001, 4.0).to_bits(), 0.001f64.to_bits());
    }

    #[test]
    fn each_modification_acts_where_documented() {
        let m = Modifications::new(AntiWindup::Freeze, 0.1, 0.5);
        assert!(!m.adapts(0.0099) && m.adapts(0.0101));
        assert!(!m.gradient_acts(true) && m.gradient_acts(false));
        assert!((m.leakage(0.001, 4.0) - (0.001 + 0.5 * 2.0)).abs() < 1e-15);
        assert!(Modifications::new(AntiWindup::Augmented, 0.0, 0.0).augmented());
        let both = Modifications::new(AntiWindup::AugmentedFreeze, 0.0, 0.0);
        assert!(both.augmented() && !both.gradient_acts(true) && both.gradient_acts(false));
        assert!(Modifications::new(AntiWindup::Augmented, 0.0, 0.0).gradient_acts(true));
        assert_eq!(AntiWindup::from_name("augmented").unwrap(), AntiWindup::Augmented);
        assert!(AntiWindup::from_name("hedge").unwrap_err().to_string().contains("\"freeze\""));
    }
}
