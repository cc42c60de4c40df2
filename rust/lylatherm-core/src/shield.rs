//! The shield next to the certificate (`docs/model.md`, section 3): what it does with a
//! requested action ([`Shield::apply`]), the certificate's [`Margins`] for the action that
//! acted, and the environment's per-interval [`IntervalReport`], in which both are decided once.
//!
//! It lives above the stepper: [`Shield::advance`] decides the action, lets the
//! [`Simulation`] advance holding it, and reports.

use crate::certificate::{Certifier, Level};
use crate::error::Result;
use crate::fields::named_enum;
use crate::law::Action;
use crate::report::{Divergence, Totals};
use crate::simulation::Simulation;
use std::sync::atomic::AtomicBool;

/// What the shield does with a requested action (`docs/model.md`, section 3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Shield {
    /// Lower `kT`, when needed, to just inside the admissible set of the action's law.
    Clip,
    /// Let the action act unchanged; the report says whether the certificate covers it.
    Report,
    /// The same as `Report`, named for runs that mean to leave the admissible set.
    Off,
}

named_enum!(Shield, "shield", { Shield::Clip => "clip", Shield::Report => "report", Shield::Off => "off" });

/// The clipped `kT` sits this fraction of the admissible maximum inside the set.
pub const SHIELD_INSIDE: f64 = 1.0 - 1e-9;

impl Shield {
    /// The action that acts for `requested`, and whether the shield changed it (`certifier`:
    /// the run's certificate, prepared).
    pub fn apply(self, certifier: &Certifier, requested: &Action) -> (Action, bool) {
        if self != Shield::Clip {
            return (*requested, false);
        }
        let limit = certifier.admissible_k_t(&requested.law).max(0.0) * SHIELD_INSIDE;
        if requested.k_t > limit {
            (Action { k_t: limit, ..*requested }, true)
        } else {
            (*requested, false)
        }
    }

    /// One environment interval of `simulation` (`certifier`: its configuration's certificate,
    /// prepared once per run): the shield turns the `requested` action into the applied one
    /// ([`Shield::apply`]), the run advances up to `steps` inner steps holding
    /// it (with explicit `increments` as in [`Simulation::advance`], if given; stopping early
    /// when `interrupt` is set), and the report carries both actions, the certificate's margins
    /// for the applied one and the interval's sums. Everything is checked first; on error
    /// nothing has changed.
    pub fn advance(
        self,
        simulation: &mut Simulation,
        certifier: &Certifier,
        steps: usize,
        requested: &Action,
        increments: Option<&[f64]>,
        interrupt: &AtomicBool,
    ) -> Result<IntervalReport> {
        simulation.check_can_advance()?;
        requested.validate()?;
        debug_assert!(certifier.config() == simulation.config(), "the certifier of another configuration");
        let (action, shielded) = self.apply(certifier, requested);
        let interval = simulation.advance_interruptible(steps, &action, increments, &mut (), interrupt)?;
        Ok(IntervalReport {
            k_t_requested: requested.k_t,
            action,
            shielded,
            margins: Margins::of(certifier, &action, interval.totals.max_law_coefficient),
            totals: interval.totals,
            divergence: interval.divergence,
            finished: interval.finished,
        })
    }
}

/// The certificate's margins for the action that acted over an interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Margins {
    /// `b0 - b2` of the gain condition (holds when `> 0`).
    pub gain_margin: f64,
    /// `1 - dt g` with the law coefficient at its a-priori bound (holds when `> 0`).
    pub step_margin: f64,
    /// `1 - dt g` with the largest law coefficient measured over the interval.
    pub step_margin_measured: f64,
    /// Both a-priori conditions hold: the certificate covers the action.
    pub admissible: bool,
    /// The extended certificate covers every active ingredient (`docs/model.md`, section 8.4).
    pub covered: bool,
    /// The extended certificate's ultimate bound of `|e|` without the approximation term.
    pub ultimate_error_bound: f64,
    /// Which level of the theorem holds for the action (`docs/model.md`, section 3.2): the
    /// shield acts on the necessary part only.
    pub level: Level,
}

impl Margins {
    /// The margins of `action` under the certificate `certifier`, with `measured_coefficient`
    /// the largest law coefficient seen over the interval.
    pub fn of(certifier: &Certifier, action: &Action, measured_coefficient: f64) -> Self {
        let certificate = certifier.certify(action);
        Self {
            gain_margin: certificate.gain_margin,
            step_margin: certificate.step_margin,
            step_margin_measured: certifier.step_margin_at(action, measured_coefficient),
            admissible: certificate.admissible,
            covered: certificate.extended.covers_all(),
            ultimate_error_bound: certificate.extended.ultimate_error_bound,
            level: certificate.level,
        }
    }
}

/// One environment interval: the action requested and the action applied, what the shield did,
/// the certificate's verdict, and the interval's sums.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntervalReport {
    /// The `kT` that was asked for.
    pub k_t_requested: f64,
    /// The action that acted (`kT` after the shield, and the law).
    pub action: Action,
    /// Whether the shield lowered `kT`.
    pub shielded: bool,
    /// The certificate's margins for the applied action.
    pub margins: Margins,
    /// Sums over the interval's committed steps.
    pub totals: Totals,
    /// Set when the run diverged in this interval.
    pub divergence: Option<Divergence>,
    /// The run has reached its final step count.
    pub finished: bool,
}
