//! The Lyapunov certificate (`docs/model.md`, section 3): the gain condition of the stability
//! theorem (eq. gain condition) and the discrete-step condition of the Euler loop, and the
//! admissible range of `kT` they leave. The shield that keeps actions inside that range is
//! [`crate::shield::Shield`].
//!
//! For the law family `|dmu/dtheta| <= 2 ctheta r |e|` with `r = sqrt(theta_bar^2 + eps)`, so in
//! eq. (bound on the partial of mu) `c2 = 2 ctheta r`, `c1 = c0' = 0`, and the theorem needs
//! `b0 = min(ke/2 - 1/2 gamma c2 (p+1) kT (theta_bar + r), sigma/2) > b2` (the paper writes
//! `gamma c2 (p+1) kT theta_bar`, which takes `|theta~| <= 2 theta_bar`; the projection only keeps
//! `|theta_hat| <= r`, so `|theta~| <= theta_bar + r`).
//! The Euler error dynamics have the effective gain `g = ke + 1/2 (p+1) gamma kT c` (just `ke`
//! without the Ito compensation term); the step is free of sign flips while `dt g < 1`.

use crate::config::Config;
use crate::law::Action;
use crate::plant::drift_bound;
use crate::robust::terms::{AtAction, Loop, Term, Terms};
use crate::robust::{self, CertificateScope, DeadZone, Freeze};
use crate::{scenario, update_law};

/// The margins of one configuration and action. Positive margins hold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Certificate {
    /// `b0 = min(ke/2 - 1/2 gamma c2 (p+1) kT (theta_bar + r), sigma/2)`.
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
    /// Both conditions hold for this action (under `certificate_scope = "extended"`: the
    /// extended gain condition, and every active ingredient covered).
    pub admissible: bool,
    /// The theorem re-derived under the configured ingredients and modifications
    /// (`docs/model.md`, section 8.4); the fields above follow it under
    /// `certificate_scope = "extended"`.
    pub extended: Extension,
    /// The theorem's whole gain condition, with the network's Taylor remainder
    /// (`docs/model.md`, section 3.2).
    pub whole: WholeCondition,
    /// Which level holds: the whole theorem, only its necessary part, or neither.
    pub level: Level,
    /// The bounds a declared plant's user supplied instead of the computed ones (issue 47):
    /// assumptions of this certificate ([`crate::plant::expression::AssumedBounds`]).
    pub assumed: crate::plant::expression::AssumedBounds,
}

/// How much of the stability theorem holds for an action (`docs/model.md`, section 3.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// The necessary part fails: `b0 <= b2`, the step condition fails, or (under
    /// `certificate_scope = "extended"`) an active ingredient is not covered.
    Inadmissible,
    /// `b0 > b2` and the step condition hold (the shield's admissible set), but the whole gain
    /// condition with the Taylor remainder `rho` fails, or an active ingredient or switch is not
    /// covered: the theorem does not apply, nothing is guaranteed.
    NecessaryOnly,
    /// The whole theorem holds: the gain condition with `rho` at the a-priori `|z(0)|`, every
    /// active ingredient covered, no proof-breaking switch; UUB-p with the radius and probability
    /// of [`WholeCondition`], under the named assumption `eps_bar` (and, with saturation covered,
    /// the assumption `deficit_bound`).
    Certified,
}

impl Level {
    /// Its name in reports: `"inadmissible"`, `"necessary-only"`, `"certified"`.
    pub fn name(self) -> &'static str {
        match self {
            Level::Inadmissible => "inadmissible",
            Level::NecessaryOnly => "necessary-only",
            Level::Certified => "certified",
        }
    }

    /// Its code in numeric reports: 0, 1, 2 in the order above.
    pub fn code(self) -> i64 {
        self as i64
    }
}

/// The stability theorem's whole gain condition (paper, eq. gain condition):
/// `b0 >= b2 + rho(sqrt(alpha2/alpha1 (|z(0)|^2 + b1/b2)))` with `rho(s) = rho0(s + x_d_bar) s`
/// and `rho0(|x|) = a2 |x|^2 + a1 |x| + a0` the bound of the network's Taylor remainder
/// ([`crate::network::NetworkShape::remainder_bound`]), and what it gives (`docs/model.md`,
/// section 3.2). `b0` and `b1` are the extended certificate's (the nominal ones when no
/// ingredient is active).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WholeCondition {
    /// `[a0, a1, a2]` of `rho0`.
    pub remainder: [f64; 3],
    /// `eps_bar`, the assumed approximation bound (the configuration's `eps_bar`).
    pub eps_bar: f64,
    /// `b1 = eps_bar^2 / (2 ke) + b1_known`.
    pub b1: f64,
    /// `b0 - b2` with the `b0` this condition uses.
    pub gap: f64,
    /// `alpha1 = 1/2 min(1, 1/gamma)`.
    pub alpha1: f64,
    /// `alpha2` (the extended certificate's).
    pub alpha2: f64,
    /// The a-priori `|z(0)|`: `|e(0)| <= |x0| + x0_spread sqrt(n) + x_d_bar` and
    /// `|theta~(0)| <= theta_bar + r` (the initial weights inside the ball).
    pub initial_norm: f64,
    /// `V(z(0))` at those bounds.
    pub initial_energy: f64,
    /// The gain condition's argument `s0 = sqrt(alpha2/alpha1 (|z(0)|^2 + b1/b2))`.
    pub argument: f64,
    /// `rho(s0)`.
    pub remainder_term: f64,
    /// `b0 - b2 - rho(s0)`: the whole condition holds when `>= 0` (and the set margin `> 0`);
    /// the amount it fails by when negative.
    pub margin: f64,
    /// `b0 - b2 - rho(sqrt(alpha2/alpha1 b1/b2))`: the set `S` exists (is not empty) when `> 0`.
    pub set_margin: f64,
    /// The radius `rho^-1(b0 - b2)` of the domain `D` (`inf` when `rho = 0`; NaN when
    /// `b0 <= b2`); `Omega`'s is this plus `x_d_bar`.
    pub domain_radius: f64,
    /// The smallest and largest `lambda` the theorem allows: `alpha2 b1 / b2` and
    /// `alpha1 domain_radius^2`.
    pub lambda_range: (f64, f64),
    /// When the condition holds: the radius `sqrt(lambda / alpha1)` of the theorem's bound at
    /// 95% if it gives one (as `t -> inf`), otherwise at `lambda = alpha1 domain_radius^2`
    /// (NaN when it does not hold).
    pub certified_radius: f64,
    /// The probability `1 - theta(lambda, t -> inf)` that goes with `certified_radius`
    /// (0.95, or lower at the largest `lambda`; clipped at 0; NaN when it does not hold).
    pub certified_probability: f64,
    /// What blocks the whole condition when it fails (`None` when it holds).
    pub blocking_term: Option<&'static str>,
    /// The value of the blocking part of `rho(s0)` (NaN when the block is not the remainder).
    pub blocking_value: f64,
    /// The whole condition holds (every part above; not the coverage of the ingredients).
    pub holds: bool,
}

impl WholeCondition {
    /// `rho(s) = rho0(s + x_d_bar) s` with `x_d_bar` `reference_bound`.
    pub fn rho(remainder: [f64; 3], reference_bound: f64, s: f64) -> f64 {
        if s == 0.0 {
            return 0.0;
        }
        let x = s + reference_bound;
        (remainder[2] * x * x + remainder[1] * x + remainder[0]) * s
    }

    /// `rho^-1(value)`: `inf` when `rho = 0`, by bisection otherwise (`rho` increases strictly).
    fn rho_inverse(remainder: [f64; 3], reference_bound: f64, value: f64) -> f64 {
        if remainder.iter().all(|a| *a == 0.0) {
            return f64::INFINITY;
        }
        if remainder.iter().any(|a| !a.is_finite()) {
            return 0.0;
        }
        let rho = |s: f64| Self::rho(remainder, reference_bound, s);
        let mut high = 1.0;
        while rho(high) < value && high < 1e300 {
            high *= 2.0;
        }
        let mut low = 0.0;
        for _ in 0..200 {
            let mid = 0.5 * (low + high);
            if rho(mid) < value {
                low = mid;
            } else {
                high = mid;
            }
        }
        low
    }

    /// The escape risk `theta` of the theorem (paper, eq. Escape risk) for a `lambda` in
    /// [`WholeCondition::lambda_range`] at time `t`, with the rate `b2 / alpha2` of Lemma 1 in the
    /// exponential (the paper prints `exp(-b1 t)`; the lemma for `LV <= -(b2/alpha2) V + b1` gives
    /// `exp(-b2 t / alpha2)`, which its last term `alpha2 b1 / (lambda b2)` matches).
    pub fn escape_risk(&self, b2: f64, lambda: f64, t: f64) -> f64 {
        let escape = self.initial_energy / (self.alpha1 * self.domain_radius * self.domain_radius);
        escape + self.initial_energy * (-b2 * t / self.alpha2).exp() / lambda + self.alpha2 * self.b1 / (lambda * b2)
    }
}

/// The one listing of the parts the extended certificate speaks about: each entry is a variant
/// of [`Ingredient`], the part's [`Term`] (written next to the part: its name, when it is active,
/// whether it is covered, what it adds to `LV`) and the configuration block the term reads. The
/// order is the order of the bit masks of [`Extension`], of the names in reports, and of the sum
/// of the terms.
macro_rules! ingredients {
    ($($(#[$doc:meta])* $variant:ident: $term:ty = $($block:ident).+;)*) => {
        /// A scenario ingredient, robust modification or switch of the law the extended
        /// certificate speaks about; each owns its term ([`Term`], next to the part).
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub enum Ingredient {
            $($(#[$doc])* $variant,)*
        }

        impl Ingredient {
            /// How many there are.
            pub const COUNT: usize = [$(stringify!($variant)),*].len();

            /// Every ingredient, in the order of the bit masks of [`Extension`].
            pub const ALL: [Ingredient; Ingredient::COUNT] = [$(Ingredient::$variant,)*];

            /// Its name in reports (its term's [`Term::NAME`]).
            pub fn name(self) -> &'static str {
                match self {
                    $(Ingredient::$variant => <$term as Term>::NAME,)*
                }
            }

            /// Whether its bound takes `|x| <= state_bound` ([`Term::WITHIN_STATE_BOUND`]).
            fn within_state_bound(self) -> bool {
                match self {
                    $(Ingredient::$variant => <$term as Term>::WITHIN_STATE_BOUND,)*
                }
            }

            /// Whether `config` switches it on, with the loop's constants `constants`.
            fn is_active_in(self, config: &Config, constants: &Loop) -> bool {
                match self {
                    $(Ingredient::$variant => <$term as Term>::is_active(&config.$($block).+, constants),)*
                }
            }

            /// Whether the certificate covers it, with the loop's constants `constants`.
            fn coverage_in(self, config: &Config, constants: &Loop) -> std::result::Result<(), &'static str> {
                match self {
                    $(Ingredient::$variant => <$term as Term>::coverage(&config.$($block).+, constants),)*
                }
            }

            /// Adds its terms ([`Term::add`]).
            fn add(self, config: &Config, constants: &Loop, covered: bool, terms: &mut Terms) {
                match self {
                    $(Ingredient::$variant => <$term as Term>::add(&config.$($block).+, constants, covered, terms),)*
                }
            }

            /// Adds its part of `b1` at the action ([`Term::add_at_action`]).
            fn add_at_action(self, config: &Config, constants: &Loop, action: &AtAction, constant: &mut f64) {
                match self {
                    $(Ingredient::$variant => <$term as Term>::add_at_action(&config.$($block).+, constants, action, constant),)*
                }
            }
        }
    };
}

ingredients! {
    /// `x0_spread`, `weight_scale_range`: only `V(z(0))` changes.
    InitialConditions: scenario::initial::InitialConditions = scenario.initial;
    /// `sensor_noise_std`: the `-g n` term, as a diffusion, in probability, and the weight noise's
    /// Ito term at the measured error.
    SensorNoise: scenario::sensor::SensorNoise = scenario.sensor;
    /// `u_max` (covered with `anti_windup = "augmented"` or `"augmented-freeze"`, under the
    /// assumed `deficit_bound`).
    Saturation: scenario::saturation::ActuatorLimit = scenario.saturation;
    /// `disturbance_rate` with `disturbance_amplitude`: `|d| <= A sqrt(n)`.
    DisturbanceEvents: scenario::disturbance::DisturbanceEvents = scenario.disturbance;
    /// `disturbance_noise_std`: the Ornstein-Uhlenbeck state joins the Lyapunov function.
    DisturbanceNoise: scenario::disturbance::DisturbanceNoise = scenario.disturbance;
    /// `change_rate`: `theta*` jumps within the ball at Poisson times.
    PlantJumps: scenario::change::PlantJumps = scenario.change;
    /// `change_drift`: `theta*` moves at a rate the configuration does not bound.
    PlantDrift: scenario::change::PlantDrift = scenario.change;
    /// `reference_switch_rate`: `x_d` jumps at Poisson times.
    ReferenceSwitches: scenario::switching::SwitchingReference = scenario.switching;
    /// `dead_zone`.
    DeadZone: robust::DeadZone = robust;
    /// `e_modification` (covered when `sigma > 0`).
    EModification: robust::EModification = robust;
    /// `anti_windup = "freeze"` or `"augmented-freeze"` under `u_max`: the cross term the frozen
    /// gradient leaves, bounded through the projection.
    Freeze: robust::Freeze = robust;
    /// `ito_compensation = false`: a switch of the law that removes a cancellation of the proof
    /// (never covered).
    NoItoCompensation: update_law::ItoCompensationOff = law;
    /// `adaptation_gradient = false`: a switch that removes the gradient's cancellation (never
    /// covered).
    NoAdaptationGradient: update_law::AdaptationGradientOff = law;
    /// `projection = "radial-shrink"` with `post_step_clamp = false`: nothing keeps
    /// `|theta| <= r` (never covered).
    UnclampedProjection: update_law::ProjectionWithoutClamp = law;
}

impl Ingredient {
    fn bit(self) -> u32 {
        1 << (self as u32)
    }

    /// Whether `config` switches it on.
    pub fn is_active(self, config: &Config) -> bool {
        self.is_active_in(config, &loop_constants(config, reference_bound(config)))
    }

    /// Whether the extended certificate covers it under `config` (when active), and if not, why.
    pub fn coverage(self, config: &Config) -> std::result::Result<(), &'static str> {
        self.coverage_in(config, &loop_constants(config, reference_bound(config)))
    }
}

/// The loop's constants the terms are written in ([`Loop`]), with `x_d_bar` `reference_bound`.
fn loop_constants(config: &Config, reference_bound: f64) -> Loop {
    let radius = config.weight_radius();
    Loop {
        n: config.dimension() as f64,
        k_e: config.law.k_e,
        gamma: config.law.gamma,
        sigma: config.law.sigma,
        theta_bar: config.law.theta_bar,
        radius,
        reference_bound,
        weight_jacobian: config.network_shape().weight_jacobian_bound(radius, config.numerics.state_bound),
        eps_bar: config.certificate.eps_bar,
        rate: config.certificate.certificate_rate,
        deficit_bound: config.certificate.deficit_bound,
        anti_windup: config.robust.anti_windup,
        saturates: config.scenario.saturation.u_max.is_finite(),
        sensor_noise_std: config.scenario.sensor.sensor_noise_std,
        reference_jump: if config.scenario.change.moves_reference(config, config.numerics.t_f) {
            2.0 * reference_bound
        } else {
            0.0
        },
    }
}

/// The certificate re-derived under the scenario ingredients and the robust modifications
/// (`docs/model.md`, section 8.4). Part of the margins is reserved for the ingredients' cross
/// terms; their constants enter `b1`. The approximation bound `eps_bar` of the paper's `b1` is not
/// computable from the configuration, so `b1_known` and the bounds from it leave it out: the
/// theorem's `b1` is `b1_known + eps_bar^2 / (2 ke)` (or twice that term with a reserve).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extension {
    /// `min(ke/2 or ke/4 - 1/2 gamma c2 (p+1) kT (theta_bar + r), sigma/2 or sigma/4)`: a quarter where an
    /// ingredient's cross term takes the other quarter.
    pub b0: f64,
    /// `b0 - b2`.
    pub gain_margin: f64,
    /// The largest `kT` this gain condition allows.
    pub k_t_max_gain: f64,
    /// The computable part of `b1`: `sigma theta_bar^2 / 2` and every active ingredient's term.
    pub b1_known: f64,
    /// The ultimate bound of `|e|` that `b1_known` gives, `sqrt(2 alpha2 b1_known / b2)`: the
    /// theorem's bound is at least this.
    pub ultimate_error_bound: f64,
    /// `alpha2` of `V <= alpha2 |z|^2` (with the Ornstein-Uhlenbeck state when it is in `z`).
    pub alpha2: f64,
    /// The active ingredients (bits in [`Ingredient::ALL`] order).
    pub active: u32,
    /// The active ingredients it covers.
    pub covered: u32,
    /// Why each active ingredient it does not cover is not covered ([`Ingredient::ALL`] order).
    pub reasons: [Option<&'static str>; Ingredient::COUNT],
    /// The extended gain condition and the step condition hold, and every active ingredient is
    /// covered.
    pub admissible: bool,
}

impl Extension {
    /// The active ingredients.
    pub fn active_ingredients(&self) -> impl Iterator<Item = Ingredient> + '_ {
        Ingredient::ALL.into_iter().filter(|i| self.active & i.bit() != 0)
    }

    /// The active ingredients it does not cover, each with the reason.
    pub fn uncovered(&self) -> impl Iterator<Item = (Ingredient, &'static str)> + '_ {
        Ingredient::ALL.into_iter().zip(self.reasons).filter_map(|(i, r)| r.map(|r| (i, r)))
    }

    /// Whether every active ingredient is covered.
    pub fn covers_all(&self) -> bool {
        self.active == self.covered
    }

    /// Whether `ingredient` is active and covered.
    pub fn covers(&self, ingredient: Ingredient) -> bool {
        self.covered & ingredient.bit() != 0
    }
}

/// The parts of the extended certificate (`docs/model.md`, section 8.4) that depend on the
/// configuration only: which ingredients are active and covered, the cross terms' coefficients
/// and the constant part of `b1`, summed from the active ingredients' terms in the listing's
/// order. Part of the margins is reserved for the ingredients' cross terms; their constants
/// enter `b1`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PreparedExtension {
    /// The loop's constants.
    constants: Loop,
    /// The active ingredients (bits in [`Ingredient::ALL`] order).
    active: u32,
    /// The active ingredients the certificate covers.
    covered: u32,
    /// Why each active ingredient it does not cover is not covered.
    reasons: [Option<&'static str>; Ingredient::COUNT],
    /// The sum of `b1`'s terms that do not depend on the action.
    constants_before_action: f64,
    /// The terms of `b1` after the action's, in the order they are added: the reserve of the
    /// cross terms in `e` and the one in `theta~`.
    constants_after_action: [Option<f64>; 2],
    /// `ke/2`, or `ke/4` when the cross terms in `e` take the other quarter.
    e_share: f64,
    /// `sigma/2`, or `sigma/4` when the cross terms in `theta~` take the other quarter.
    sigma_share: f64,
    /// `alpha2` of `V <= alpha2 |z|^2`.
    alpha2: f64,
    /// What joins `x_d_bar` in the theorem's domain for `x` ([`Terms::domain_shift`]).
    domain_shift: f64,
}

impl PreparedExtension {
    /// The configuration's part, with `x_d_bar` `reference_bound`.
    fn of(config: &Config, reference_bound: f64) -> Self {
        let constants = loop_constants(config, reference_bound);
        let (k_e, sigma) = (constants.k_e, constants.sigma);
        let (mut active, mut covered) = (0u32, 0u32);
        let mut reasons = [None; Ingredient::COUNT];
        let mut terms = Terms::nominal(&constants);
        for (i, ingredient) in Ingredient::ALL.into_iter().enumerate() {
            if ingredient.is_active_in(config, &constants) {
                active |= ingredient.bit();
                let coverage = ingredient.coverage_in(config, &constants);
                match coverage {
                    Ok(()) => covered |= ingredient.bit(),
                    Err(reason) => reasons[i] = Some(reason),
                }
                ingredient.add(config, &constants, coverage.is_ok(), &mut terms);
            }
        }
        // a |e|: the cross terms in e; b |theta~|: the cross terms in theta~.
        let (a, b) = (terms.e_cross, terms.theta_cross);
        let e_term = if let Some(noise) = terms.noise_state {
            // (a + |eta|) |e| <= ke/4 |e|^2 + 2 a^2/ke + 2 |eta|^2/ke.
            Some(2.0 * a * a / k_e + noise)
        } else if a > 0.0 {
            Some(a * a / k_e)
        } else {
            None
        };
        let theta_term = (b > 0.0).then(|| b * b / sigma.max(f64::MIN_POSITIVE));
        Self {
            constants,
            active,
            covered,
            reasons,
            constants_before_action: terms.constant,
            constants_after_action: [e_term, theta_term],
            e_share: if a > 0.0 || terms.noise_state.is_some() { k_e / 4.0 } else { k_e / 2.0 },
            sigma_share: if b > 0.0 { sigma / 4.0 } else { sigma / 2.0 },
            alpha2: terms.alpha2,
            domain_shift: terms.domain_shift,
        }
    }
}

/// The constant a dead zone adds to `b1` under `config` ([`DeadZone::constant`]), with `alpha2`.
pub fn dead_zone_constant(config: &Config, alpha2: f64) -> f64 {
    DeadZone::constant(config.robust.dead_zone, &loop_constants(config, reference_bound(config)), alpha2)
}

/// The coefficient `a` of the cross term a frozen gradient leaves in `LV` while saturated under
/// `config` ([`Freeze::cross_term`]).
pub fn frozen_cross_term(config: &Config) -> f64 {
    Freeze::cross_term(&loop_constants(config, reference_bound(config)))
}

/// The certificate of one configuration at one state bound, prepared: everything in it that does
/// not depend on the action (the parameter count, the weight ball's radius, `x_d_bar`, the drift
/// bound, the ingredients' part of the extension), computed once by [`Certifier::new`]. Its
/// [`Certifier::certify`] is then a few arithmetic operations, cheap enough for the shield to
/// call on every interval ([`crate::shield::Shield`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Certifier {
    /// The configuration.
    config: Config,
    /// `p + 1`.
    p1: f64,
    /// `r = sqrt(theta_bar^2 + eps)`, the projection ball's radius.
    radius: f64,
    /// `|x|^2, |theta|^2, |e|^2` at their a-priori bounds (`|x| <= x_bound`, `|theta| <= r`,
    /// `|e| <= x_bound + x_d_bar`).
    squared_bounds: (f64, f64, f64),
    /// `x_d_bar`.
    reference_bound: f64,
    /// The drift bound over `|x| <= x_bound`.
    drift_bound: f64,
    /// [`approximation_limit`].
    approximation_limit: f64,
    /// The extension's configuration part.
    extension: PreparedExtension,
    /// `[a0, a1, a2]` of the network's remainder bound `rho0`.
    remainder: [f64; 3],
    /// The a-priori `|e(0)|^2` and `|theta~(0)|^2` ([`WholeCondition::initial_norm`]).
    initial_squares: (f64, f64),
}

impl Certifier {
    /// The certificate of `config` with the a-priori bound taken at `|x| <= x_bound`, prepared.
    pub fn new(config: &Config, x_bound: f64) -> Self {
        let radius = config.weight_radius();
        let reference_bound = reference_bound(config);
        let e_bound = x_bound + reference_bound;
        Self {
            config: config.clone(),
            p1: config.parameter_count() as f64 + 1.0,
            radius,
            squared_bounds: (x_bound * x_bound, radius * radius, e_bound * e_bound),
            reference_bound,
            drift_bound: drift_bound(config, x_bound),
            approximation_limit: approximation_limit(config),
            extension: PreparedExtension::of(config, reference_bound),
            remainder: config.network_shape().remainder_bound(radius),
            initial_squares: {
                let n = config.dimension() as f64;
                let x0 = config.x0.iter().map(|v| v * v).sum::<f64>().sqrt();
                let e0 = x0 + config.scenario.initial.x0_spread * n.sqrt() + reference_bound;
                let theta0 = config.law.theta_bar + radius;
                (e0 * e0, theta0 * theta0)
            },
        }
    }

    /// The certificate at the configured divergence bound `|x| <= state_bound`, prepared.
    pub fn of(config: &Config) -> Self {
        Self::new(config, config.numerics.state_bound)
    }

    /// The configuration it was prepared from.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// The effective gain `g` of the Euler error dynamics at law coefficient `c`.
    pub fn effective_gain(&self, action: &Action, law_coefficient: f64) -> f64 {
        let config = &self.config;
        let compensation = if config.law.ito_compensation {
            0.5 * self.p1 * config.law.gamma * action.k_t * law_coefficient
        } else {
            0.0
        };
        config.law.k_e + compensation
    }

    /// `1 - dt g` at a measured law coefficient `c` (for example the largest `c` of an interval).
    pub fn step_margin_at(&self, action: &Action, law_coefficient: f64) -> f64 {
        1.0 - self.config.numerics.dt * self.effective_gain(action, law_coefficient)
    }

    /// The largest admissible `kT` for `law`: the certificate's `k_t_max`, which does not depend
    /// on the action's own `kT`. Negative when no `kT` is admissible; infinite when neither
    /// condition bounds `kT` (for example the zero law).
    pub fn admissible_k_t(&self, law: &crate::law::TemperatureLaw) -> f64 {
        self.certify(&Action { k_t: 0.0, law: *law }).k_t_max
    }

    /// The coefficient of `kT` in the gain condition's `b0`: `1/2 gamma c2 (p+1) (theta_bar + r)`
    /// with `c2 = 2 ctheta r`, from the term `1/2 gamma c2 (p+1) kT |theta~| |e|^2` of `LV` and
    /// `|theta~| <= |theta*| + |theta_hat| <= theta_bar + r` (the projection keeps `|theta_hat| <= r`,
    /// not `theta_bar`).
    ///
    /// The drift scales that term's `(dmu/dtheta)^T e` by `mu_gradient_scale` (`c`; 1 in the paper,
    /// 1/2 in the published code). The term is not a cancellation of `LV`, only bounded in size, so
    /// its bound scales with `c`: the coefficient takes `max(c, 1)`, exact at the paper's `c = 1`,
    /// conservative below it and sound above it (`c > 1` made the certificate admit too much).
    pub fn gain_coefficient(&self, law: &crate::law::TemperatureLaw) -> f64 {
        let c2 = 2.0 * law.ctheta * self.radius;
        let scale = self.config.law.mu_gradient_scale.max(1.0);
        0.5 * self.config.law.gamma * c2 * self.p1 * (self.config.law.theta_bar + self.radius) * scale
    }

    /// The certificate for `action`.
    pub fn certify(&self, action: &Action) -> Certificate {
        let config = &self.config;
        let p1 = self.p1;
        let law = &action.law;
        let coefficient = self.gain_coefficient(law);
        let gain_term = config.law.k_e / 2.0 - coefficient * action.k_t;
        let b0 = gain_term.min(config.law.sigma / 2.0);
        let gain_margin = b0 - config.certificate.certificate_rate;
        let k_t_max_gain = if config.law.sigma / 2.0 <= config.certificate.certificate_rate
            || config.law.k_e / 2.0 <= config.certificate.certificate_rate
        {
            -1.0
        } else if coefficient > 0.0 {
            (config.law.k_e / 2.0 - config.certificate.certificate_rate) / coefficient
        } else {
            f64::INFINITY
        };
        let (x_sq, theta_sq, e_sq) = self.squared_bounds;
        let c_bound = law.coefficient(x_sq, theta_sq, e_sq);
        let step_margin = self.step_margin_at(action, c_bound);
        let k_t_max_step = if config.numerics.dt * config.law.k_e >= 1.0 {
            -1.0
        } else if config.law.ito_compensation && c_bound > 0.0 {
            (1.0 / config.numerics.dt - config.law.k_e) / (0.5 * p1 * config.law.gamma * c_bound)
        } else {
            f64::INFINITY
        };
        let extended = self.extend(action, c_bound, step_margin);
        let (b0, gain_margin, k_t_max_gain, admissible) = match config.certificate.certificate_scope {
            CertificateScope::Nominal => (b0, gain_margin, k_t_max_gain, gain_margin > 0.0 && step_margin > 0.0),
            CertificateScope::Extended => {
                (extended.b0, extended.gain_margin, extended.k_t_max_gain, extended.admissible)
            }
        };
        let k_t_max = k_t_max_gain.min(k_t_max_step);
        let whole = self.whole_condition(&extended);
        let level = if !admissible {
            Level::Inadmissible
        } else if whole.holds && extended.covers_all() {
            Level::Certified
        } else {
            Level::NecessaryOnly
        };
        let whole = if level == Level::NecessaryOnly && whole.holds {
            WholeCondition {
                blocking_term: Some("an active ingredient or switch the certificate does not cover (not_covered)"),
                ..whole
            }
        } else {
            whole
        };
        Certificate {
            b0,
            gain_margin,
            law_coefficient_bound: c_bound,
            step_margin,
            k_t_max_gain,
            k_t_max_step,
            k_t_max,
            reference_bound: self.reference_bound,
            drift_bound: self.drift_bound,
            approximation_limit: self.approximation_limit,
            admissible,
            extended,
            whole,
            level,
            assumed: crate::plant::assumed_bounds(&self.config),
        }
    }

    /// The whole gain condition (`docs/model.md`, section 3.2) with the extended certificate's
    /// `b0` and `b1` (the nominal ones when no ingredient is active).
    fn whole_condition(&self, extended: &Extension) -> WholeCondition {
        let config = &self.config;
        let (gamma, k_e, b2) = (config.law.gamma, config.law.k_e, config.certificate.certificate_rate);
        let eps_bar = config.certificate.eps_bar;
        let b1 = eps_bar * eps_bar / (2.0 * k_e) + extended.b1_known;
        let alpha1 = 0.5 * (1.0f64).min(1.0 / gamma);
        let alpha2 = extended.alpha2;
        let (e0_sq, theta0_sq) = self.initial_squares;
        let initial_energy = 0.5 * e0_sq + 0.5 * theta0_sq / gamma;
        let gap = extended.gain_margin;
        // Under the augmented error the theorem bounds eps = e - e_D: |x| <= |eps| + |e_D| + x_d_bar,
        // with |e_D| <= deficit_bound / ke under the hypothesis (section 8.1; the saturation's term).
        let (a, xd) = (self.remainder, self.reference_bound + self.extension.domain_shift);
        let argument = (alpha2 / alpha1 * (e0_sq + theta0_sq + b1 / b2)).sqrt();
        let remainder_term = WholeCondition::rho(a, xd, argument);
        let margin = gap - remainder_term;
        let set_margin = gap - WholeCondition::rho(a, xd, (alpha2 / alpha1 * b1 / b2).sqrt());
        let holds = gap > 0.0 && margin >= 0.0 && set_margin > 0.0;
        let domain_radius = if gap > 0.0 { WholeCondition::rho_inverse(a, xd, gap) } else { f64::NAN };
        let lambda_range = (alpha2 * b1 / b2, alpha1 * domain_radius * domain_radius);
        let mut whole = WholeCondition {
            remainder: a,
            eps_bar,
            b1,
            gap,
            alpha1,
            alpha2,
            initial_norm: (e0_sq + theta0_sq).sqrt(),
            initial_energy,
            argument,
            remainder_term,
            margin,
            set_margin,
            domain_radius,
            lambda_range,
            certified_radius: f64::NAN,
            certified_probability: f64::NAN,
            blocking_term: None,
            blocking_value: f64::NAN,
            holds,
        };
        if holds {
            // A 95% radius when the theorem gives one, otherwise the largest lambda's.
            let escape = initial_energy / (alpha1 * domain_radius * domain_radius);
            let lambda_95 = alpha2 * b1 / (b2 * (0.05 - escape));
            let (lambda, probability) = if escape < 0.05 && lambda_95 <= lambda_range.1 {
                (lambda_95, 0.95)
            } else {
                let lambda = lambda_range.1;
                (lambda, (1.0 - whole.escape_risk(b2, lambda, f64::INFINITY)).max(0.0))
            };
            whole.certified_radius = (lambda / alpha1).sqrt();
            whole.certified_probability = probability;
        } else if gap <= 0.0 {
            whole.blocking_term = Some("b0 - b2 itself (with the ingredients' reserved margins) is not positive");
        } else {
            let x = argument + xd;
            let parts = [
                ("the remainder's a0 s", a[0] * argument),
                ("the remainder's a1 (s + x_d_bar) s", a[1] * x * argument),
                ("the remainder's a2 (s + x_d_bar)^2 s", a[2] * x * x * argument),
            ];
            let (name, value) =
                parts
                    .into_iter()
                    .fold(parts[0], |best, part| if part.1 > best.1 || best.1.is_nan() { part } else { best });
            whole.blocking_term = Some(name);
            whole.blocking_value = value;
        }
        whole
    }

    /// The extended certificate for `action` (`docs/model.md`, section 8.4), with `c` at its
    /// a-priori bound `c_bound` and the nominal step margin `step_margin`.
    fn extend(&self, action: &Action, c_bound: f64, step_margin: f64) -> Extension {
        let (config, prepared) = (&self.config, &self.extension);
        let b2 = config.certificate.certificate_rate;
        let mut constants = prepared.constants_before_action;
        let at_action = AtAction {
            gain: self.effective_gain(action, c_bound),
            dt: config.numerics.dt,
            ito: 0.5 * config.law.gamma * self.p1 * action.k_t * c_bound,
        };
        for ingredient in Ingredient::ALL {
            if prepared.active & ingredient.bit() != 0 {
                ingredient.add_at_action(config, &prepared.constants, &at_action, &mut constants);
            }
        }
        for term in prepared.constants_after_action.into_iter().flatten() {
            constants += term;
        }
        let (e_share, sigma_share) = (prepared.e_share, prepared.sigma_share);
        let coefficient = self.gain_coefficient(&action.law);
        let b0 = (e_share - coefficient * action.k_t).min(sigma_share);
        let gain_margin = b0 - b2;
        let k_t_max_gain = if sigma_share <= b2 || e_share <= b2 {
            -1.0
        } else if coefficient > 0.0 {
            (e_share - b2) / coefficient
        } else {
            f64::INFINITY
        };
        let ultimate_error_bound = (2.0 * prepared.alpha2 * constants / b2).sqrt();
        let (mut covered, mut reasons) = (prepared.covered, prepared.reasons);
        if ultimate_error_bound + self.reference_bound > config.numerics.state_bound {
            for ingredient in Ingredient::ALL {
                if ingredient.within_state_bound() && covered & ingredient.bit() != 0 {
                    covered &= !ingredient.bit();
                    reasons[ingredient as usize] = Some(
                        "its cross term e^T Phi' theta~ is bounded with L over |x| <= state_bound, but the bound it leads to, sqrt(2 alpha2 b1_known / b2) + x_d_bar, lies beyond state_bound: the argument is not consistent and nothing is certified",
                    );
                }
            }
        }
        Extension {
            b0,
            gain_margin,
            k_t_max_gain,
            b1_known: constants,
            ultimate_error_bound,
            alpha2: prepared.alpha2,
            active: prepared.active,
            covered,
            reasons,
            admissible: gain_margin > 0.0 && step_margin > 0.0 && prepared.active == covered,
        }
    }
}

/// The effective gain `g` of the Euler error dynamics at law coefficient `c`.
pub fn effective_gain(config: &Config, action: &Action, law_coefficient: f64) -> f64 {
    Certifier::of(config).effective_gain(action, law_coefficient)
}

/// `1 - dt g` at a measured law coefficient `c` (for example the largest `c` of an interval).
pub fn step_margin_at(config: &Config, action: &Action, law_coefficient: f64) -> f64 {
    Certifier::of(config).step_margin_at(action, law_coefficient)
}

/// The certificate with the a-priori bound taken at `|x| <= x_bound`.
pub fn certify_with_bound(config: &Config, action: &Action, x_bound: f64) -> Certificate {
    Certifier::new(config, x_bound).certify(action)
}

/// The largest admissible `kT` for `law` under `config` ([`Certifier::admissible_k_t`]).
pub fn admissible_k_t(config: &Config, law: &crate::law::TemperatureLaw) -> f64 {
    Certifier::of(config).admissible_k_t(law)
}

/// How many times the a-priori drift bound the RMS of `|f - Phi|` may reach before the
/// approximation counts as blown up ([`approximation_limit`]).
pub const APPROXIMATION_LIMIT_FACTOR: f64 = 100.0;

/// `x_d_bar` of the configured reference: its own bound (over the changing parameter's range
/// when a plant change moves one of the reference's parameters), times the largest amplitude
/// factor when the reference switches (`docs/model.md`, section 6).
fn reference_bound(config: &Config) -> f64 {
    let bound = config.scenario.change.reference_bound(config);
    if config.scenario.switching.reference_switch_rate > 0.0 {
        bound * config.scenario.switching.reference_amplitude_range.1
    } else {
        bound
    }
}

/// Above this RMS of `|f(x) - Phi(x, theta)|` over a stretch of steps the approximation has
/// blown up: `100` times the a-priori bound of `|f|` over `|x| <= state_bound`. The network's
/// output is then far outside anything the drift it learns could be (the weights have wound up,
/// for example under actuator saturation), even though `x` stays bounded and the run has not
/// diverged. Reported by `RunResult.approximation_blown_up` and the environments'
/// `info["approximation_blown_up"]`.
pub fn approximation_limit(config: &Config) -> f64 {
    APPROXIMATION_LIMIT_FACTOR * drift_bound(config, config.numerics.state_bound)
}

/// Whether an RMS of `|f - Phi|` means the approximation has blown up (above
/// [`approximation_limit`], or not finite).
pub fn approximation_blown_up(config: &Config, rms_f: f64) -> bool {
    rms_f.is_infinite() || rms_f > approximation_limit(config)
}

/// The certificate with the a-priori bound at the configured divergence bound `|x| <= state_bound`.
pub fn certify(config: &Config, action: &Action) -> Certificate {
    certify_with_bound(config, action, config.numerics.state_bound)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::law::Case;
    use crate::robust::AntiWindup;

    #[test]
    fn paper_s4_violates_the_gain_condition_and_s2_satisfies_it() {
        let config = Config::paper();
        let s4 = certify(&config, &Case::S4.action(0.03));
        assert!(s4.gain_margin < 0.0);
        // ke/2 - 1/2 * (2 * 0.01 * r) * 996 * 0.03 * (100 + r) with r = sqrt(11000)
        let r = 11000f64.sqrt();
        let expected = 50.0 - 0.5 * 2.0 * 0.01 * r * 996.0 * 0.03 * (100.0 + r);
        assert!((s4.b0 - expected).abs() < 1e-9);
        let s2 = certify(&config, &Case::S2.action(0.03));
        assert!(s2.gain_margin > 0.0 && s2.k_t_max_gain.is_infinite());
        assert!(s2.step_margin > 0.0 && s2.admissible);
        // At kT_max_step the a-priori step margin is exactly zero.
        let edge = certify(&config, &Action { k_t: s2.k_t_max_step, ..Case::S2.action(0.03) });
        assert!(edge.step_margin.abs() < 1e-12);
    }

    /// `|theta~| <= theta_bar + r`, not `2 theta_bar`: S4's largest admissible `kT` is 2.336e-4,
    /// 2.4% below the 2.393e-4 that `2 theta_bar` gave.
    #[test]
    fn s4s_largest_k_t_takes_theta_bar_plus_r() {
        let config = Config::paper();
        let k = certify(&config, &Case::S4.action(0.03)).k_t_max_gain;
        let r = 11000f64.sqrt();
        // (ke/2 - b2) / (1/2 gamma (2 ctheta r) (p+1) (theta_bar + r))
        assert!((k - (50.0 - 2.5e-4) / (0.01 * r * 996.0 * (100.0 + r))).abs() < 1e-15);
        assert!((k - 2.336e-4).abs() < 1e-7, "{k}");
        let old = (50.0 - 2.5e-4) / (2.0 * 0.01 * r * 996.0 * 100.0);
        assert!((old - 2.393e-4).abs() < 1e-7 && k < old);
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
    fn the_extension_is_the_nominal_certificate_without_ingredients() {
        let config = Config::paper();
        let c = certify(&config, &Case::S4.action(1e-4));
        assert_eq!(c.extended.b0, c.b0);
        assert_eq!(c.extended.k_t_max_gain, c.k_t_max_gain);
        assert_eq!(c.extended.active, 0);
        // b1 = sigma theta_bar^2 / 2 = 5, the error bound sqrt(2 alpha2 b1 / b2), alpha2 = 1/2.
        assert!((c.extended.b1_known - 5.0).abs() < 1e-12);
        assert!((c.extended.ultimate_error_bound - (5.0f64 / 2.5e-4).sqrt()).abs() < 1e-9);
    }

    #[test]
    fn each_ingredient_adds_its_documented_term() {
        let base = Config::paper();
        let n = 5.0f64;
        let b1 = |config: &Config| certify(config, &Case::S2.action(0.03)).extended.b1_known;
        // Events: a = A sqrt(n), b1 += a^2 / ke, the e-share halves.
        let mut events = base.clone();
        (events.scenario.disturbance.disturbance_rate, events.scenario.disturbance.disturbance_amplitude) = (0.5, 30.0);
        assert!((b1(&events) - 5.0 - (30.0 * n.sqrt()).powi(2) / 100.0).abs() < 1e-9);
        let c = certify(&events, &Case::S4.action(1e-5));
        assert!(
            (c.extended.b0 - (25.0 - 0.01 * 11000f64.sqrt() * 996.0 * 1e-5 * (100.0 + 11000f64.sqrt())).min(0.0005))
                .abs()
                < 1e-12
        );
        // Sensor noise: 1/2 n g^2 s^2 dt with g at the a-priori c.
        let mut noisy = base.clone();
        noisy.scenario.sensor.sensor_noise_std = 0.01;
        let cert = certify(&noisy, &Case::S2.action(0.03));
        let g = effective_gain(&noisy, &Case::S2.action(0.03), cert.law_coefficient_bound);
        // ... and the law's T at the measured error: 1/2 gamma (p+1) kT c n s^2 with c = 9.
        let ito = 0.5 * 996.0 * 0.03 * 9.0 * n * 1e-4;
        assert!((b1(&noisy) - 5.0 - 0.5 * n * g * g * 1e-4 * 1e-4 - ito).abs() < 1e-12);
        assert!(cert.extended.covers(Ingredient::SensorNoise) && cert.extended.covers_all());
        // Jumps of theta*: b = 2 lambda theta_bar / gamma, b1 += 2 lambda theta_bar^2/gamma + b^2/sigma.
        let mut jumps = base.clone();
        let change = &mut jumps.scenario.change;
        (change.change_field, change.change_rate, change.change_range) = ("paper_a1".into(), 0.3, (0.0, 10.0));
        let b = 2.0 * 0.3 * 100.0;
        assert!((b1(&jumps) - 5.0 - 2.0 * 0.3 * 1e4 - b * b / 0.001).abs() < 1e-6);
        // Saturation: covered only with the augmented error.
        let mut saturated = base.clone();
        saturated.scenario.saturation.u_max = 100.0;
        let ext = certify(&saturated, &Case::S2.action(0.03)).extended;
        assert!(!ext.covers_all() && !ext.admissible);
        let mut augmented = {
            let mut changed = saturated;
            changed.robust.anti_windup = AntiWindup::Augmented;
            changed
        };
        // ... and there only under the hypothesis deficit_bound on sup |u_sat - u_cmd|.
        let ext = certify(&augmented, &Case::S2.action(0.03)).extended;
        assert!(!ext.covers(Ingredient::Saturation) && !ext.admissible);
        assert!(ext.uncovered().next().unwrap().1.contains("deficit_bound"));
        augmented.certificate.deficit_bound = 300.0;
        let c = certify(&augmented, &Case::S2.action(0.03));
        assert!(c.extended.admissible && c.extended.covers(Ingredient::Saturation));
        // |e_D| <= deficit_bound / ke joins x_d_bar in the theorem's domain: rho0(s + x_d_bar + 3) s.
        let [a0, a1, a2] = c.whole.remainder;
        let x = c.whole.argument + c.reference_bound + 3.0;
        let rho = (a2 * x * x + a1 * x + a0) * c.whole.argument;
        assert!((c.whole.remainder_term - rho).abs() <= 1e-12 * rho);
    }

    #[test]
    fn the_extended_scope_drives_the_admissible_set() {
        let mut config = {
            let mut changed = Config::paper();
            changed.certificate.certificate_scope = CertificateScope::Extended;
            changed
        };
        (config.scenario.disturbance.disturbance_rate, config.scenario.disturbance.disturbance_amplitude) = (0.5, 30.0);
        let nominal = admissible_k_t(
            &{
                let mut changed = config.clone();
                changed.certificate.certificate_scope = CertificateScope::Nominal;
                changed
            },
            &Case::S4.action(0.0).law,
        );
        let extended = admissible_k_t(&config, &Case::S4.action(0.0).law);
        // ke/4 instead of ke/2 in the gain condition: about half the kT.
        assert!(extended < nominal && extended > 0.0);
        let r = 11000f64.sqrt();
        assert!((extended - (25.0 - 2.5e-4) / (0.01 * r * 996.0 * (100.0 + r))).abs() < 1e-12);
    }

    /// The whole gain condition by hand, from the remainder's coefficients and the theorem's
    /// formulas (`docs/model.md`, section 3.2).
    fn whole_margin_by_hand(config: &Config, c: &Certificate) -> f64 {
        let [a0, a1, a2] = config.network_shape().remainder_bound(config.weight_radius());
        let n = config.dimension() as f64;
        let x0 = config.x0.iter().map(|v| v * v).sum::<f64>().sqrt();
        let e0 = x0 + config.scenario.initial.x0_spread * n.sqrt() + c.reference_bound;
        let theta0 = config.law.theta_bar + config.weight_radius();
        let (gamma, b2) = (config.law.gamma, config.certificate.certificate_rate);
        let ratio = (1.0f64).max(1.0 / gamma) / (1.0f64).min(1.0 / gamma);
        let b1 = config.certificate.eps_bar.powi(2) / (2.0 * config.law.k_e) + c.extended.b1_known;
        let s = (ratio * (e0 * e0 + theta0 * theta0 + b1 / b2)).sqrt();
        let x = s + c.reference_bound;
        c.extended.gain_margin - (a2 * x * x + a1 * x + a0) * s
    }

    #[test]
    fn the_paper_preset_is_necessary_only_blocked_by_the_remainder() {
        let config = Config::paper();
        for (action, level) in [
            (Case::S2.action(0.03), Level::NecessaryOnly),
            (Case::S1.action(0.0), Level::NecessaryOnly),
            (Case::S4.action(0.03), Level::Inadmissible),
        ] {
            let c = certify(&config, &action);
            assert_eq!(c.level, level, "{action:?}");
            assert!(!c.whole.holds && c.whole.margin < 0.0 && c.whole.set_margin < 0.0);
        }
        let c = certify(&config, &Case::S2.action(0.03));
        assert!(c.admissible);
        let expected = whole_margin_by_hand(&config, &c);
        assert!((c.whole.margin - expected).abs() <= 1e-12 * expected.abs(), "{} against {expected}", c.whole.margin);
        // About 1e41 against b0 - b2 = 2.5e-4: the remainder's quadratic term blocks it.
        assert!(c.whole.margin < -1e40, "{}", c.whole.margin);
        assert_eq!(c.whole.blocking_term, Some("the remainder's a2 (s + x_d_bar)^2 s"));
        // b1 = sigma theta_bar^2 / 2 = 5 with eps_bar = 0, the domain D is tiny.
        assert!((c.whole.b1 - 5.0).abs() < 1e-12);
        assert!(c.whole.domain_radius > 0.0 && c.whole.domain_radius < 1e-30);
        assert!(c.whole.certified_radius.is_nan());
    }

    /// A small network in a small weight ball with large gains: the whole theorem holds.
    fn certified_configuration() -> Config {
        let mut config = Config::paper();
        (config.network.hidden_layers, config.network.width, config.law.theta_bar) = (1, 2, 1.0);
        (config.law.k_e, config.law.sigma, config.certificate.certificate_rate) = (2000.0, 2000.0, 100.0);
        config
    }

    #[test]
    fn a_small_network_in_a_small_ball_is_certified() {
        let config = certified_configuration();
        let c = certify(&config, &Case::S2.action(0.03));
        assert_eq!(c.level, Level::Certified);
        let expected = whole_margin_by_hand(&config, &c);
        assert!(c.whole.margin > 0.0 && (c.whole.margin - expected).abs() <= 1e-9 * expected.abs());
        assert!(c.whole.set_margin > c.whole.margin && c.whole.blocking_term.is_none());
        // rho(domain_radius) = b0 - b2, and the radius at 95% inside it.
        let rho = WholeCondition::rho(c.whole.remainder, c.reference_bound, c.whole.domain_radius);
        assert!((rho - c.whole.gap).abs() <= 1e-9 * c.whole.gap);
        assert!(c.whole.certified_probability > 0.0 && c.whole.certified_probability <= 0.95);
        assert!(c.whole.certified_radius <= c.whole.domain_radius * (1.0 + 1e-12));
        let lambda = c.whole.alpha1 * c.whole.certified_radius.powi(2);
        let risk = c.whole.escape_risk(100.0, lambda, f64::INFINITY);
        assert!((1.0 - risk - c.whole.certified_probability).abs() < 1e-9);
        // A large assumed eps_bar blocks it: b1 grows by eps_bar^2 / (2 ke).
        let mut rough = config.clone();
        rough.certificate.eps_bar = 1e4;
        let c = certify(&rough, &Case::S2.action(0.03));
        assert_eq!(c.level, Level::NecessaryOnly);
        assert!((c.whole.b1 - 1e8 / 4000.0 - c.extended.b1_known).abs() < 1e-6);
        assert!((c.whole.margin - whole_margin_by_hand(&rough, &c)).abs() <= 1e-9 * c.whole.margin.abs());
    }

    /// The switches that break the proof are active and never covered, each with its reason;
    /// under the nominal scope the shield's set is unchanged (the published-code preset keeps its
    /// margins) but nothing is certified.
    #[test]
    fn the_proof_breaking_switches_are_not_covered() {
        let paper = Config::paper();
        let base = certify(&paper, &Case::S2.action(0.03));
        for (ingredient, change) in [
            (Ingredient::NoItoCompensation, (|c: &mut Config| c.law.ito_compensation = false) as fn(&mut Config)),
            (Ingredient::NoAdaptationGradient, |c: &mut Config| c.law.adaptation_gradient = false),
            (Ingredient::UnclampedProjection, |c: &mut Config| {
                (c.law.projection, c.law.post_step_clamp) = (crate::projection::ProjectionKind::RadialShrink, false)
            }),
        ] {
            let mut config = paper.clone();
            change(&mut config);
            let c = certify(&config, &Case::S2.action(0.03));
            assert_eq!(c.extended.active, ingredient.bit(), "{ingredient:?}");
            assert!(!c.extended.covers_all() && !c.extended.admissible);
            let (named, reason) = c.extended.uncovered().next().unwrap();
            assert_eq!(named, ingredient);
            assert!(!reason.is_empty());
            assert_eq!(c.level, Level::NecessaryOnly);
            if ingredient != Ingredient::NoItoCompensation {
                // The nominal margins do not move (the Ito switch changes the step's gain).
                assert_eq!(
                    (c.b0, c.gain_margin, c.step_margin, c.admissible),
                    (base.b0, base.gain_margin, base.step_margin, base.admissible)
                );
            }
            config.certificate.certificate_scope = CertificateScope::Extended;
            let c = certify(&config, &Case::S2.action(0.03));
            assert!(!c.admissible && c.level == Level::Inadmissible);
        }
        // The clamp alone keeps |theta| <= r: the radial shrink with it is covered.
        let mut clamped = paper.clone();
        clamped.law.projection = crate::projection::ProjectionKind::RadialShrink;
        assert_eq!(certify(&clamped, &Case::S2.action(0.03)).extended.active, 0);
        // The published code has all three.
        let published = certify(&Config::published_code(), &Case::S2.action(0.03));
        let names: Vec<_> = published.extended.uncovered().map(|(i, _)| i.name()).collect();
        assert_eq!(names, ["ito_compensation_off", "adaptation_gradient_off", "projection_without_clamp"]);
        // A small network that the whole condition certifies loses it with any one switch.
        let mut small = certified_configuration();
        assert_eq!(certify(&small, &Case::S2.action(0.03)).level, Level::Certified);
        small.law.adaptation_gradient = false;
        let c = certify(&small, &Case::S2.action(0.03));
        assert!(c.whole.holds && c.level == Level::NecessaryOnly);
        assert_eq!(
            c.whole.blocking_term,
            Some("an active ingredient or switch the certificate does not cover (not_covered)")
        );
    }

    /// LyLATherm-Noisy-v0 at the top of its range: the noise's Ito term at the measured error,
    /// 1/2 gamma (p+1) kT c n s^2 = 4.95, outweighs the -g n term's 1/2 n g^2 s^2 dt = 2.50, and
    /// the computable ultimate bound of |e| is 223, not 173.
    #[test]
    fn sensor_noise_adds_the_weight_noises_ito_term_at_the_measured_error() {
        let mut config = Config::paper();
        (config.scenario.sensor.sensor_noise_std, config.scenario.initial.x0_spread) = (0.01, 0.5);
        config.scenario.initial.weight_scale_range = (0.5, 1.5);
        let k_t = 2.209;
        let c = certify(&config, &Case::S2.action(k_t));
        let g = 100.0 + 0.5 * 996.0 * k_t * 9.0;
        let ito = 0.5 * 996.0 * k_t * 9.0 * 5.0 * 1e-4;
        let gain = 0.5 * 5.0 * g * g * 1e-4 * 1e-4;
        assert!((ito - 4.95).abs() < 0.01 && (gain - 2.50).abs() < 0.01);
        assert!((c.extended.b1_known - 5.0 - ito - gain).abs() < 1e-9);
        assert!((c.extended.ultimate_error_bound - 223.0).abs() < 1.0, "{}", c.extended.ultimate_error_bound);
    }

    /// Under "augmented-freeze" the cross term's L assumes |x| <= state_bound, but the bound it
    /// gives is about 1e25: not covered.
    #[test]
    fn augmented_freeze_is_not_covered_where_its_bound_leaves_the_state_bound() {
        let mut config = Config::paper();
        config.scenario.saturation.u_max = 100.0;
        (config.robust.anti_windup, config.certificate.deficit_bound) = (AntiWindup::AugmentedFreeze, 300.0);
        let ext = certify(&config, &Case::S2.action(0.03)).extended;
        assert!(ext.ultimate_error_bound > 1e24);
        assert!(ext.covers(Ingredient::Saturation) && !ext.covers(Ingredient::Freeze) && !ext.admissible);
        let (named, reason) = ext.uncovered().next().unwrap();
        assert!(named == Ingredient::Freeze && reason.contains("state_bound"));
        // A small network in a small ball keeps the bound inside |x| <= 1000: covered.
        let mut small = certified_configuration();
        small.scenario.saturation.u_max = 100.0;
        (small.robust.anti_windup, small.certificate.deficit_bound) = (AntiWindup::AugmentedFreeze, 300.0);
        let ext = certify(&small, &Case::S2.action(0.03)).extended;
        assert!(ext.ultimate_error_bound < 1000.0 && ext.covers(Ingredient::Freeze), "{}", ext.ultimate_error_bound);
    }

    /// The dead zone's constant w (L (theta_bar + r) + eps_bar) + (b2/alpha2) (theta_bar + r)^2 /
    /// (2 gamma); not covered under sensor noise, nor where the bound leaves the state bound.
    #[test]
    fn the_dead_zone_adds_its_constant_and_is_covered_only_where_the_argument_holds() {
        let mut paper = Config::paper();
        paper.robust.dead_zone = 0.01;
        let c = certify(&paper, &Case::S2.action(0.03));
        let r = 11000f64.sqrt();
        let l = paper.network_shape().weight_jacobian_bound(r, 1000.0);
        let rate_term = (2.5e-4 / 0.5) * (100.0 + r).powi(2) / 2.0;
        assert!((rate_term - 10.5).abs() < 0.05);
        let expected = 5.0 + 0.01 * l * (100.0 + r) + rate_term;
        assert!((c.extended.b1_known - expected).abs() <= 1e-12 * expected);
        assert!(!c.extended.covers(Ingredient::DeadZone));
        let mut noisy = paper.clone();
        noisy.scenario.sensor.sensor_noise_std = 0.01;
        let (named, reason) = certify(&noisy, &Case::S2.action(0.03)).extended.uncovered().next().unwrap();
        assert!(named == Ingredient::DeadZone && reason.contains("sensor noise"));
        let mut small = certified_configuration();
        (small.robust.dead_zone, small.certificate.eps_bar) = (0.01, 1.0);
        let c = certify(&small, &Case::S2.action(0.03));
        let r = small.weight_radius();
        let l = small.network_shape().weight_jacobian_bound(r, 1000.0);
        let expected = 1000.0 + 0.01 * (l * (1.0 + r) + 1.0) + (100.0 / 0.5) * (1.0 + r).powi(2) / 2.0;
        assert!((c.extended.b1_known - expected).abs() <= 1e-12 * expected);
        assert!(c.extended.covers(Ingredient::DeadZone) && c.extended.admissible);
    }

    /// A `change_field` that is one of the reference's parameters moves `x_d_bar` and `e`:
    /// `x_d_bar` is the bound over the range, and a jump adds the reference switches' terms with
    /// `Delta = 2 x_d_bar`. A plant parameter moves neither.
    #[test]
    fn a_reference_parameter_that_jumps_moves_x_d_bar_and_e() {
        use crate::fields::Value;
        let mut lorenz = Config::paper();
        lorenz.set("plant", Value::Name(crate::plant::PlantKind::Lorenz.name().into())).unwrap();
        lorenz.validate().unwrap();
        // The Lorenz reference's bound sqrt(r^2 + (|h| + r/2)^2), r = 5, h = 25.
        let own = |r: f64, h: f64| (r * r + (h + 0.5 * r).powi(2)).sqrt();
        let base = certify(&lorenz, &Case::S2.action(0.03));
        assert!((base.reference_bound - own(5.0, 25.0)).abs() < 1e-12);
        let (rate, theta_bar, sigma, k_e) = (0.3f64, 100.0f64, 0.001f64, 100.0f64);
        let theta_terms = 2.0 * rate * theta_bar * theta_bar + (2.0 * rate * theta_bar).powi(2) / sigma;
        let mut plant_field = lorenz.clone();
        let change = &mut plant_field.scenario.change;
        (change.change_field, change.change_rate, change.change_range) = ("lorenz_rho".into(), rate, (20.0, 30.0));
        plant_field.validate().unwrap();
        let c = certify(&plant_field, &Case::S2.action(0.03));
        assert_eq!(c.reference_bound, base.reference_bound);
        assert!((c.extended.b1_known - 5.0 - theta_terms).abs() < 1e-6 * theta_terms);
        for (field, range, bound) in [
            ("lorenz_radius", (2.0, 8.0), own(8.0, 25.0)),
            ("lorenz_height", (-40.0, 10.0), own(5.0, 40.0)),
            ("lorenz_frequency", (0.5, 2.0), own(5.0, 25.0)),
        ] {
            let mut config = plant_field.clone();
            (config.scenario.change.change_field, config.scenario.change.change_range) = (field.into(), range);
            config.validate().unwrap();
            let c = certify(&config, &Case::S2.action(0.03));
            assert!((c.reference_bound - bound).abs() < 1e-9, "{field}: {} against {bound}", c.reference_bound);
            let jump = 2.0 * bound;
            let a = rate * jump;
            let expected = 5.0 + theta_terms + 0.5 * rate * jump * jump + a * a / k_e;
            assert!((c.extended.b1_known - expected).abs() < 1e-9 * expected, "{field}: {}", c.extended.b1_known);
            // The e-share is reserved too: ke/4.
            assert!(c.extended.b0 <= 25.0);
        }
    }

    /// At the defaults `sigma/4 = b2` (`docs/model.md`, section 8.4): with any jump rate the
    /// reserved `b0 - b2` is exactly 0, so the extended certificate admits no `kT`, for any law;
    /// a slightly larger `sigma` admits some.
    #[test]
    fn any_jump_rate_leaves_no_admissible_k_t_at_the_defaults() {
        let mut config = Config::paper();
        config.certificate.certificate_scope = CertificateScope::Extended;
        let change = &mut config.scenario.change;
        (change.change_field, change.change_rate, change.change_range) = ("paper_a1".into(), 1e-6, (0.0, 10.0));
        assert_eq!(config.law.sigma / 4.0, config.certificate.certificate_rate);
        for case in [Case::S1, Case::S2, Case::S3, Case::S4] {
            let c = certify(&config, &case.action(0.0));
            assert_eq!(c.extended.gain_margin, 0.0);
            assert!(!c.admissible && c.k_t_max_gain < 0.0 && admissible_k_t(&config, &case.action(0.0).law) < 0.0);
        }
        config.law.sigma *= 1.01;
        assert!(admissible_k_t(&config, &Case::S2.action(0.0).law) > 0.0);
    }

    #[test]
    fn coarse_step_breaks_the_discrete_condition_for_s2() {
        let config = {
            let mut changed = Config::paper();
            changed.numerics.dt = 5e-3;
            changed
        };
        let c = certify(&config, &Case::S2.action(0.03));
        // g = 100 + 498 * 0.03 * 9 = 234.46; dt g = 1.17
        assert!((c.step_margin - (1.0 - 5e-3 * (100.0 + 498.0 * 0.03 * 9.0))).abs() < 1e-12);
        assert!(!c.admissible);
    }
}
