//! The Euler-Maruyama stepper of the closed loop for one plant type.
//!
//! Within step `k` every quantity is evaluated at `(t_k, x_k, theta_k)`, `t_k = k dt`; then `x`
//! and `theta` advance together:
//!
//! ```text
//! e          = x - x_d
//! u          = x_d' - ke e - Phi(x, theta) - 1/2 (p+1) gamma kT mu          (Ito compensation on)
//! rho        = Phi'^T e + 1/2 (p+1) gamma kT (dmu/dtheta)^T e - sigma theta
//! theta_next = theta + gamma proj(rho) dt + gamma proj(sqrt(kT T) dW)
//! x_next     = x + (f(x) + u) dt
//! ```
//!
//! Both projections act at the current `theta`; the optional post-step clamp then rescales a
//! `theta` with `|theta|^2 > theta_bar^2 + eps` onto that sphere.
//!
//! The robust modifications ([`crate::robust`], `docs/model.md` section 8) act here: under the
//! augmented-error anti-windup the update and the law use `eps = e - e_D`, and `e_D` advances
//! with the step, `e_D_next = e_D + (-g e_D + u_sat - u_cmd) dt` with `g = ke + 1/2 (p+1) gamma kT c`;
//! the freeze drops `Phi'^T e` in a saturated step; the dead zone leaves `theta` unchanged in a
//! step with `|eps| < w`; the e-modification adds `-sigma_e |eps| theta` to `rho`.
//!
//! With `adaptive_substeps > 0`, a step whose stiffness test fails
//! ([`ClosedLoop::split_depth`]) is taken as `2^depth` such steps of `dt / 2^depth` along a
//! Brownian bridge of its Wiener increment ([`ClosedLoop::split_step`]; `docs/model.md`,
//! section 4). A step is evaluated ([`ClosedLoop::evaluate`]), integrated
//! ([`ClosedLoop::integrate`]) and committed ([`ClosedLoop::commit`]); a split step evaluates
//! and integrates each sub-step and commits once.
//!
//! The state the update law moves is kept in named parts with private fields, each changed only
//! through the operations the step performs on it: [`Weights`] (`theta_k`, `theta_{k+1}`,
//! `|theta|^2` and the projection's ball), [`Noise`] (`dW` and its generator), [`SplitStep`]
//! (the adaptive step's Brownian bridge, in `adaptive.rs`), [`OffTrajectory`] (the weights
//! `off_rms` is evaluated with) and [`AugmentedError`] (`e_D`). The adaptive step and the
//! snapshots (`snapshot.rs`, through [`Evolving`]) go through methods of [`ClosedLoop`].

use super::adaptive::SplitStep;
use super::parts::{AugmentedError, Noise, OffTrajectory, Weights};
use super::InitialWeights;
use crate::config::Config;
use crate::error::{check_finite, check_length, EngineError, Result};
use crate::law::Action;
use crate::network::{dot, Network};
use crate::plant::{Plant, Reference, Vector};
use crate::randomness::{bridge_stream, weight_stream, Generator, WienerGenerator};
use crate::report::{Divergence, DivergenceReason, Interval, StepObserver, StepRecord, Totals};
use crate::robust::Modifications;
use crate::scenario::{Active, Numerics, Scenario};
use crate::update_law::Feedforward;
use std::sync::atomic::{AtomicBool, Ordering};

/// The stepper looks at its interrupt flag after about this much work, counted in parameters
/// times steps (4,096 steps of the paper's 995 parameters, about 10 ms of S2), so that a run
/// with a wide network is stopped as promptly as a narrow one.
const INTERRUPT_WORK: usize = 4096 * 1024;

/// Steps between two looks at the interrupt flag for `p` parameters: `INTERRUPT_WORK / p`, at
/// least 1 and at most 4,096.
#[inline]
pub(crate) fn interrupt_every(p: usize) -> usize {
    (INTERRUPT_WORK / p.max(1)).clamp(1, 4096)
}

/// Everything the update needs at one state `(t, x, theta)` (see [`ClosedLoop::evaluate`]).
#[derive(Debug, Clone, Copy)]
pub(super) struct Evaluation<const N: usize> {
    pub(super) x: Vector<N>,
    pub(super) x_desired: Vector<N>,
    pub(super) e: Vector<N>,
    pub(super) f: Vector<N>,
    pub(super) phi: Vector<N>,
    pub(super) u: Vector<N>,
    pub(super) e_sq: f64,
    /// `|e|^2` as the controller measures it.
    pub(super) e_seen_sq: f64,
    /// The law coefficient `c` and the temperature `T = |e|^2 c`.
    pub(super) c: f64,
    pub(super) temperature: f64,
    /// `1/2 (p+1) gamma kT`.
    pub(super) compensation: f64,
    /// The factor `a` of the drift `rho = Phi'^T e + a theta`.
    pub(super) a: f64,
    /// `sqrt(kT T)` (0 without noise).
    pub(super) diffusion: f64,
    pub(super) saturated: bool,
    /// `u_sat - u_cmd` under the augmented-error anti-windup (zero otherwise).
    pub(super) deficit: Vector<N>,
    /// The weights are updated in this step (outside the dead zone).
    pub(super) adapts: bool,
    /// `Phi'^T e` acts in this step (computed by the reverse pass).
    pub(super) gradient: bool,
}

/// The result of one integration: the next state (weights in `theta_next`), not yet committed.
#[derive(Debug, Clone, Copy)]
pub(super) struct Outcome<const N: usize> {
    pub(super) x_next: Vector<N>,
    pub(super) next_sq: f64,
    pub(super) projected: bool,
    pub(super) clamped: bool,
    /// `e_D` at the end of the step (unchanged without the augmented error).
    pub(super) augmented_error_next: Vector<N>,
}

/// Checks that every point (`m x n`, row-major) lies within `|z| <= state_bound`, where the
/// plant's drift is meant to be evaluated (far outside, `f` overflows and the RMS means nothing).
pub(crate) fn check_points_in_bound(points: &[f64], n: usize, state_bound: f64) -> Result<()> {
    for (i, z) in points.chunks_exact(n).enumerate() {
        // Scaled, so that a huge point's norm does not overflow.
        let scale = z.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let norm =
            if scale > 0.0 { scale * z.iter().map(|v| (v / scale) * (v / scale)).sum::<f64>().sqrt() } else { 0.0 };
        if norm > state_bound {
            return Err(EngineError::OutOfRange {
                field: "off_trajectory_points",
                value: norm,
                allowed: format!("|z| <= state_bound = {state_bound} for every point (row {i} is outside)"),
            });
        }
    }
    Ok(())
}

/// One run of plant `P` (dimension `N`) tracking reference `R`: its state in named parts, its
/// noise generator and the scratch of its inner step. Construction allocates; stepping never
/// does.
///
/// The world the controller acts on (the plant, the reference and the scenario ingredients),
/// the network of eq. (DNN), the loop's state at `t_k` (`step`, `x`, the integrated `x_d`, the
/// previous `u`), and the parts the update law (eq. Developed Lb-ThNN) moves: the `Weights`,
/// the `Noise`, the adaptive step's `SplitStep`, the `OffTrajectory` set and the
/// `AugmentedError` (see the module's documentation). Each step is evaluated, integrated and
/// committed.
#[derive(Debug, Clone)]
pub struct ClosedLoop<const N: usize, P: Plant<N>, R: Reference<N>> {
    config: Config,
    plant: P,
    reference: R,
    /// Which scenario ingredients are on.
    active: Active,
    /// What the scenario's hooks need of `config`'s numerics.
    numerics: Numerics,
    /// The scenario ingredients' state.
    scenario: Scenario,
    /// The robust modifications of the update law.
    modifications: Modifications,
    network: Network,
    /// `1/2 (p + 1) gamma`: the Ito-compensation factor without `kT`.
    half_p1_gamma: f64,
    total_steps: usize,
    /// `k`, the steps committed so far.
    step: usize,
    /// `x_k`.
    x: Vector<N>,
    /// `x_d[k]` of the integrated feed-forward (unused with the analytic one).
    x_desired_integrated: Vector<N>,
    /// The control input of the previous step (for the chatter sum), `None` before the first.
    previous_u: Option<Vector<N>>,
    /// `theta_k`, `theta_{k+1}` and the projection's ball.
    weights: Weights,
    /// `dW` and its generator.
    noise: Noise,
    /// The adaptive step's Brownian bridge and saved weights.
    split: SplitStep,
    /// The weights `off_rms` is evaluated with.
    off_trajectory: OffTrajectory,
    /// `e_D` of the augmented-error anti-windup.
    augmented_error: AugmentedError<N>,
    divergence: Option<Divergence>,
    totals: Totals,
}

/// Everything of a run that evolves apart from `theta` (which a restored run is built with),
/// by value: what a snapshot holds besides the configuration (`snapshot.rs`).
pub(super) struct Evolving<const N: usize> {
    pub(super) step: usize,
    pub(super) x: Vector<N>,
    pub(super) x_desired_integrated: Vector<N>,
    pub(super) previous_u: Option<Vector<N>>,
    /// `|theta|^2` as the run holds it (its bits, not recomputed).
    pub(super) theta_sq: f64,
    pub(super) noise: WienerGenerator,
    pub(super) bridge: Generator,
    pub(super) divergence: Option<Divergence>,
    pub(super) totals: Totals,
    pub(super) off_trajectory_weights: Option<Vec<f64>>,
    pub(super) off_trajectory_taken: bool,
    pub(super) scenario: Scenario,
    /// `e_D` of the augmented-error anti-windup.
    pub(super) augmented_error: Vector<N>,
}

impl<const N: usize, P: Plant<N>, R: Reference<N>> ClosedLoop<N, P, R> {
    /// Sets up a run of a validated `config` (whose plant is `P`) at `t = 0` whose streams come
    /// from `seed`; `x0`, when given, replaces the configured (or drawn) initial state.
    pub fn new(config: Config, seed: u64, initial_weights: InitialWeights, x0: Option<&[f64]>) -> Result<Self> {
        debug_assert_eq!(config.dimension(), N);
        let network = Network::new(config.network_shape())?.with_math(config.numerics.math_library);
        let p = network.parameter_count();
        let numerics = config.scenario_numerics();
        let (drawn_x0, weight_scale) = Scenario::initial_conditions(&config.scenario, numerics, &config.x0, seed);
        let x0 = match x0 {
            Some(x0) => {
                config.check_initial_state(x0)?;
                x0.to_vec()
            }
            None => drawn_x0,
        };
        let drawn = matches!(initial_weights, InitialWeights::Kaiming);
        let theta = match initial_weights {
            InitialWeights::Kaiming => {
                let mut theta = vec![0.0; p];
                network.kaiming_normal(&mut weight_stream(seed), &mut theta);
                if weight_scale != 1.0 {
                    theta.iter_mut().for_each(|w| *w *= weight_scale);
                }
                theta
            }
            InitialWeights::Explicit(theta) => {
                check_length("initial_weights", &theta, p)?;
                check_finite("initial_weights", &theta)?;
                theta
            }
        };
        let weights = Weights::new(theta, config.law.theta_bar, config.eps());
        let (theta_sq, radius_sq) = (weights.norm_sq(), weights.radius_sq());
        if theta_sq > radius_sq * (1.0 + 1e-12) {
            if drawn {
                // Nobody gave these weights: name the fields that make the ball too small.
                return Err(EngineError::OutOfRange {
                    field: "theta_bar",
                    value: config.law.theta_bar,
                    allowed: format!(
                        "a projection ball that holds the Kaiming initial weights: drawn (scale {}), they have norm \
                         {:.4}, outside the ball's radius sqrt(theta_bar^2 + eps) = {:.4}; raise theta_bar or lower \
                         weight_scale_range",
                        weight_scale,
                        theta_sq.sqrt(),
                        radius_sq.sqrt()
                    ),
                });
            }
            return Err(EngineError::WeightsOutsideBall { norm: theta_sq.sqrt(), limit: radius_sq.sqrt() });
        }
        let modifications = config.modifications();
        let mut run = Self {
            plant: P::from_config(&config),
            reference: R::from_config(&config),
            active: Active::of(&config.scenario),
            scenario: Scenario::new(&config.scenario, numerics, &config, seed, N),
            numerics,
            modifications,
            half_p1_gamma: 0.5 * (p as f64 + 1.0) * config.law.gamma,
            total_steps: config.steps(),
            step: 0,
            x: Vector::<N>::from_column_slice(&x0),
            x_desired_integrated: Vector::<N>::zeros(),
            previous_u: None,
            weights,
            noise: Noise::new(WienerGenerator::new(config.numerics.noise_stream, seed), p),
            split: SplitStep::new(bridge_stream(seed), if config.numerics.adaptive_substeps > 0 { p } else { 0 }),
            off_trajectory: OffTrajectory::new(config.metrics.off_trajectory_after_update, p),
            augmented_error: AugmentedError::new(modifications.augmented()),
            divergence: None,
            totals: Totals { max_theta_norm: theta_sq.sqrt(), ..Default::default() },
            network,
            config,
        };
        run.off_trajectory.take(run.step, run.weights.current());
        Ok(run)
    }

    /// The configuration of this run.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// The plant's dimension `n`.
    pub fn dimension(&self) -> usize {
        N
    }

    /// Number of parameters `p`.
    pub fn parameter_count(&self) -> usize {
        self.weights.len()
    }

    /// Steps committed so far (`k` of the next step).
    pub fn step_index(&self) -> usize {
        self.step
    }

    /// Steps of the whole run.
    pub fn total_steps(&self) -> usize {
        self.total_steps
    }

    /// Current time `t_k = k dt` (s).
    pub fn time(&self) -> f64 {
        self.step as f64 * self.config.numerics.dt
    }

    /// Current plant state.
    pub fn state(&self) -> &[f64] {
        self.x.as_slice()
    }

    /// Current weights (canonical layout).
    pub fn weights(&self) -> &[f64] {
        self.weights.current()
    }

    /// The state the controller measures: `x + n` under sensor noise, else `x`.
    pub fn measured_state_into(&self, out: &mut [f64]) {
        out.copy_from_slice(self.measured().as_slice());
    }

    /// The scenario ingredients' state.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    #[inline]
    fn measured(&self) -> Vector<N> {
        self.scenario.measured(self.active, self.x).unwrap_or(self.x)
    }

    /// `x_d` and `x_d'` at time `t` of the analytic convention, switching or not.
    #[inline]
    fn reference_at(&self, t: f64) -> (Vector<N>, Vector<N>) {
        self.scenario.reference_at(self.active, &self.reference, t)
    }

    /// `|theta|`.
    pub fn weight_norm(&self) -> f64 {
        self.weights.norm_sq().sqrt()
    }

    /// The desired state at the current step, into `out`.
    pub fn desired_state_into(&self, out: &mut [f64]) {
        let x_desired = match self.config.law.feedforward {
            Feedforward::Analytic => self.reference_at(self.time()).0,
            Feedforward::Integrated => self.x_desired_integrated,
        };
        out.copy_from_slice(x_desired.as_slice());
    }

    /// Set once the run has diverged.
    pub fn divergence(&self) -> Option<Divergence> {
        self.divergence
    }

    /// Whether every step of the run has been taken.
    pub fn is_finished(&self) -> bool {
        self.step >= self.total_steps
    }

    /// Sums over every committed step so far.
    pub fn totals(&self) -> &Totals {
        &self.totals
    }

    /// The weights `off_rms` is evaluated with (see [`super::Simulation::off_trajectory_weights`]).
    pub fn off_trajectory_weights(&self) -> &[f64] {
        self.off_trajectory.weights(self.weights.current())
    }

    /// `sqrt(mean_i |f(z_i) - Phi(z_i, w)|^2)` over the points (`m x N`, row-major).
    pub fn off_trajectory_rms(&mut self, points: &[f64]) -> Result<f64> {
        if points.is_empty() || !points.len().is_multiple_of(N) {
            return Err(EngineError::WrongLength {
                field: "off_trajectory_points",
                expected: N * (points.len() / N).max(1),
                got: points.len(),
            });
        }
        check_finite("off_trajectory_points", points)?;
        check_points_in_bound(points, N, self.config.numerics.state_bound)?;
        let weights = self.off_trajectory.weights(self.weights.current());
        let mut sum = 0.0;
        for z in points.chunks_exact(N) {
            let z = Vector::<N>::from_column_slice(z);
            let phi = Vector::<N>::from_column_slice(self.network.forward(z.as_slice(), weights));
            sum += (self.plant.drift(&z) - phi).norm_squared();
        }
        Ok((sum / (points.len() / N) as f64).sqrt())
    }

    /// Checks whether the run can take another step.
    pub fn check_can_advance(&self) -> Result<()> {
        if let Some(d) = self.divergence {
            return Err(EngineError::RunFinished {
                reason: format!("diverged at step {} (t = {} s, {})", d.step, d.time, d.reason.name()),
            });
        }
        if self.is_finished() {
            return Err(EngineError::RunFinished { reason: format!("reached t_f after {} steps", self.total_steps) });
        }
        Ok(())
    }

    /// See [`super::Simulation::advance_interruptible`].
    pub fn advance<O: StepObserver>(
        &mut self,
        steps: usize,
        action: &Action,
        increments: Option<&[f64]>,
        observer: &mut O,
        interrupt: &AtomicBool,
    ) -> Result<Interval> {
        self.check_can_advance()?;
        action.validate()?;
        let p = self.weights.len();
        if let Some(dw) = increments {
            check_length("increments", dw, steps * p)?;
            check_finite("increments", dw)?;
        }
        let mut interval = Interval { totals: Totals::default(), divergence: None, finished: false };
        let steps = steps.min(self.total_steps - self.step);
        #[cfg(target_arch = "x86_64")]
        let interrupted = if crate::cpu::simd() >= crate::cpu::Simd::Avx2 {
            #[allow(unsafe_code)]
            // SAFETY: the CPU has AVX2 (`crate::cpu` checked), the only feature the copy enables.
            unsafe {
                self.run_steps_avx2(steps, action, increments, &mut interval, observer, interrupt)
            }
        } else {
            self.run_steps(steps, action, increments, &mut interval, observer, interrupt)
        };
        #[cfg(not(target_arch = "x86_64"))]
        let interrupted = self.run_steps(steps, action, increments, &mut interval, observer, interrupt);
        interval.finished = self.is_finished();
        self.totals.merge(&interval.totals);
        if interrupted {
            return Err(EngineError::Interrupted);
        }
        Ok(interval)
    }

    /// The steps of [`ClosedLoop::advance`]; whether it stopped for an interrupt. Inlined into
    /// both the portable copy and the AVX2 copy ([`ClosedLoop::run_steps_avx2`]).
    #[inline(always)]
    fn run_steps<O: StepObserver>(
        &mut self,
        steps: usize,
        action: &Action,
        increments: Option<&[f64]>,
        interval: &mut Interval,
        observer: &mut O,
        interrupt: &AtomicBool,
    ) -> bool {
        let p = self.weights.len();
        let every = interrupt_every(p);
        let mut until_check = every;
        for i in 0..steps {
            until_check -= 1;
            if until_check == 0 {
                until_check = every;
                if interrupt.load(Ordering::Relaxed) {
                    return true;
                }
            }
            let row = increments.map(|dw| &dw[i * p..(i + 1) * p]);
            if let Err(divergence) = self.step_once(action, row, &mut interval.totals, observer) {
                self.divergence = Some(divergence);
                interval.divergence = Some(divergence);
                break;
            }
        }
        false
    }

    /// [`ClosedLoop::run_steps`] compiled for AVX2: the same IEEE operations in the same order
    /// (no fused multiply-add), in three-operand, four-lane instructions, so the same bits.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn run_steps_avx2<O: StepObserver>(
        &mut self,
        steps: usize,
        action: &Action,
        increments: Option<&[f64]>,
        interval: &mut Interval,
        observer: &mut O,
        interrupt: &AtomicBool,
    ) -> bool {
        self.run_steps(steps, action, increments, interval, observer, interrupt)
    }

    /// One step `k -> k + 1` of the closed loop: one Euler-Maruyama step of size `dt`, or, when
    /// `adaptive_substeps > 0` and the stiffness test fails ([`ClosedLoop::split_depth`]),
    /// `2^depth` equal sub-steps along the same Wiener increment ([`ClosedLoop::split_step`]).
    /// Either way the step's sums and record are those of the state at `t_k` (Euler's left
    /// point). On `Err` nothing was committed.
    #[inline(always)]
    fn step_once<O: StepObserver>(
        &mut self,
        action: &Action,
        increment_row: Option<&[f64]>,
        totals: &mut Totals,
        observer: &mut O,
    ) -> std::result::Result<(), Divergence> {
        let k = self.step;
        let dt = self.config.numerics.dt;
        let t = k as f64 * dt;
        let noisy = action.k_t > 0.0 && self.config.law.weight_noise;
        if noisy {
            self.noise.draw(increment_row, dt.sqrt(), self.config.numerics.math_library);
        }
        let at_start = self.evaluate(action, t, noisy).map_err(|reason| Divergence { step: k, time: t, reason })?;
        let depth = if self.config.numerics.adaptive_substeps > 0 { self.split_depth(&at_start) } else { 0 };
        let outcome = if depth == 0 {
            self.integrate(&at_start, dt, noisy).map_err(|reason| Divergence { step: k, time: t, reason })?
        } else {
            self.split_step(action, &at_start, depth, noisy, totals)?
        };
        self.commit(at_start, outcome, totals, observer);
        Ok(())
    }

    /// Every quantity of the update at the current `(x, theta)` and time `t`: the forward pass
    /// (eq. DNN) with the plant and the reference between its layers, `e`, the law's `c` and
    /// `T`, the control `u` (eq. controller), and the reverse pass for `Phi'^T e`.
    #[inline(always)]
    pub(super) fn evaluate(
        &mut self,
        action: &Action,
        t: f64,
        noisy: bool,
    ) -> std::result::Result<Evaluation<N>, DivergenceReason> {
        let cfg = &self.config;
        let k = self.step;
        let x = self.x;
        let active = self.active;
        // What the controller sees (x + n under sensor noise); the plant integrates the true x.
        let x_measured = self.scenario.measured(active, x);
        let x_seen = x_measured.unwrap_or(x);
        let x_desired_integrated = self.x_desired_integrated;
        let (plant, reference, scenario) = (&self.plant, &self.reference, &self.scenario);
        let mut world = (Vector::<N>::zeros(), Vector::<N>::zeros(), Vector::<N>::zeros());
        // Between the network's layers (see Network::forward_with): the plant and the reference
        // after the first. (dW = sqrt(dt) z is drawn before, in one call: measured, that beats
        // spreading the draws between the layers since the forward pass keeps its layers'
        // values in registers.)
        let phi = self.network.forward_with(x_seen.as_slice(), self.weights.current(), |l| {
            if l == 0 {
                let (x_desired, feedforward) = match cfg.law.feedforward {
                    Feedforward::Analytic => scenario.reference_at(active, reference, t),
                    Feedforward::Integrated => {
                        (x_desired_integrated, if k == 0 { Vector::<N>::zeros() } else { reference.position(t) })
                    }
                };
                world = (x_desired, feedforward, plant.drift(&x));
            }
        });
        let phi = Vector::<N>::from_column_slice(phi);
        let (x_desired, feedforward, f) = world;
        let e = x - x_desired;
        let e_seen = if x_measured.is_some() { x_seen - x_desired } else { e };
        if !phi.iter().all(|v| v.is_finite()) {
            return Err(DivergenceReason::OutputNotFinite);
        }
        let e_sq = e.norm_squared();
        let e_seen_sq = if x_measured.is_some() { e_seen.norm_squared() } else { e_sq };
        // The adaptation's error: eps = e~ - e_D under the augmented error, else e~.
        let modifications = self.modifications;
        let (e_adapt, e_adapt_sq) = self.augmented_error.adaptation_error(e_seen, e_seen_sq);
        let law = &action.law;
        let law_values = law.evaluate(x_seen.norm_squared(), self.weights.norm_sq(), e_adapt_sq);
        let (c, temperature) = (law_values.coefficient, law_values.temperature);
        let compensation = self.half_p1_gamma * action.k_t; // 1/2 (p+1) gamma kT
        let mut u = feedforward - cfg.law.k_e * e_seen - phi;
        if cfg.law.ito_compensation {
            u -= (compensation * c) * e_seen; // - 1/2 (p+1) gamma kT mu
        }
        // The actuator limits (the scenario's control hook); the deficit u_sat - u_cmd feeds
        // the augmented error's filter.
        let commanded = u;
        let saturated = scenario.control(&cfg.scenario, active, &mut u);
        let deficit = if saturated && self.augmented_error.is_on() { u - commanded } else { Vector::<N>::zeros() };
        // Drift rho = Phi'^T e + a theta, with a = 1/2 (p+1) gamma kT s 2 ctheta |e|^2 - sigma.
        let adapts = modifications.adapts(e_adapt_sq);
        let gradient = cfg.law.adaptation_gradient && adapts && modifications.gradient_acts(saturated);
        if gradient {
            self.network.backpropagate(self.weights.current(), e_adapt.as_slice());
        }
        let a = law.theta_gradient_factor(compensation * cfg.law.mu_gradient_scale, e_adapt_sq)
            - modifications.leakage(cfg.law.sigma, e_adapt_sq);
        let diffusion = if noisy && adapts { action.diffusion(temperature) } else { 0.0 };
        Ok(Evaluation {
            x,
            x_desired,
            e,
            f,
            phi,
            u,
            e_sq,
            e_seen_sq,
            c,
            temperature,
            compensation,
            a,
            diffusion,
            saturated,
            deficit,
            adapts,
            gradient,
        })
    }

    /// One Euler-Maruyama step of size `h` from the evaluated state, with the Wiener increment
    /// `dW` of [`Noise`]: eq. (Developed Lb-ThNN) with both projections (eq. projection
    /// definition) at `theta_k`, the optional post-step clamp, `e_D`'s filter and the plant's
    /// step. The weights are written to `theta_{k+1}` of [`Weights`] and `x_next` is returned;
    /// nothing is committed.
    #[inline(always)]
    pub(super) fn integrate(
        &mut self,
        ev: &Evaluation<N>,
        h: f64,
        noisy: bool,
    ) -> std::result::Result<Outcome<N>, DivergenceReason> {
        let cfg = &self.config;
        // The filter's gain is the loop's gain g = ke + 1/2 (p+1) gamma kT c (section 8.1).
        let augmented_error_next = self.augmented_error.advanced(
            ev.deficit,
            || cfg.law.k_e + if cfg.law.ito_compensation { ev.compensation * ev.c } else { 0.0 },
            h,
        );
        let theta_sq = self.weights.norm_sq();
        let projection_may_act = ev.adapts && cfg.law.projection.may_act(theta_sq, cfg.law.theta_bar);
        let mut theta_dot_increment = 0.0;
        if noisy && projection_may_act {
            theta_dot_increment = dot(self.weights.current(), self.noise.increment());
        }
        // proj(m) = m - beta theta for m = gamma h rho and m = gamma sqrt(kT T) dW.
        let (mut beta_drift, mut beta_noise) = (0.0, 0.0);
        let mut projected = false;
        if projection_may_act {
            let eps = self.weights.eps();
            let theta_dot_gradient = if ev.gradient { self.network.theta_dot_gradient() } else { 0.0 };
            let theta_dot_drift = cfg.law.gamma * h * (theta_dot_gradient + ev.a * theta_sq);
            beta_drift = cfg.law.projection.beta(theta_dot_drift, theta_sq, cfg.law.theta_bar, eps);
            if noisy {
                let theta_dot_noise = cfg.law.gamma * ev.diffusion * theta_dot_increment;
                beta_noise = cfg.law.projection.beta(theta_dot_noise, theta_sq, cfg.law.theta_bar, eps);
            }
            projected = beta_drift != 0.0 || beta_noise != 0.0;
        }
        // theta_next = alpha theta + gamma h Phi'^T e + gamma sqrt(kT T) dW, one pass (Network::update_weights).
        let next_sq = if ev.adapts {
            let alpha = 1.0 + cfg.law.gamma * h * ev.a - beta_drift - beta_noise;
            let gradient_coefficient = if ev.gradient { cfg.law.gamma * h } else { 0.0 };
            let noise_coefficient = cfg.law.gamma * ev.diffusion;
            let noise_term = if noisy { Some((self.noise.increment(), noise_coefficient)) } else { None };
            let (theta, theta_next) = self.weights.current_and_next();
            self.network.update_weights(theta, theta_next, alpha, gradient_coefficient, noise_term)
        } else {
            // Inside the dead zone: theta stays.
            self.weights.keep()
        };
        if !next_sq.is_finite() {
            return Err(DivergenceReason::WeightsNotFinite);
        }
        let (next_sq, clamped) =
            if cfg.law.post_step_clamp { self.weights.clamp_next(next_sq) } else { (next_sq, false) };
        let (x, f, u) = (ev.x, ev.f, ev.u);
        let x_next = x + self.scenario.dynamics(self.active, f + u) * h;
        if !x_next.iter().all(|v| v.is_finite()) {
            return Err(DivergenceReason::StateNotFinite);
        }
        if x_next.norm() > cfg.numerics.state_bound {
            return Err(DivergenceReason::StateOutOfBound);
        }
        Ok(Outcome { x_next, next_sq, projected, clamped, augmented_error_next })
    }

    /// Commits step `k`: its sums and record from the state at `t_k`, then `x_{k+1}`,
    /// `theta_{k+1}`, `e_D` and the scenario's advance to `t_{k+1}`, and the off-trajectory
    /// copy when `k + 1` is its step.
    #[inline(always)]
    fn commit<O: StepObserver>(
        &mut self,
        ev: Evaluation<N>,
        outcome: Outcome<N>,
        totals: &mut Totals,
        observer: &mut O,
    ) {
        let k = self.step;
        let dt = self.config.numerics.dt;
        let f_err = ev.f - ev.phi;
        let f_sq = f_err.norm_squared();
        let u = ev.u;
        totals.steps += 1;
        totals.sum_e_sq += ev.e_sq;
        totals.sum_f_sq += f_sq;
        totals.sum_u_sq += u.norm_squared();
        totals.sum_du_sq += self.previous_u.map_or(0.0, |previous| (u - previous).norm_squared());
        totals.sum_temperature += ev.temperature;
        totals.max_temperature = totals.max_temperature.max(ev.temperature);
        totals.max_law_coefficient = totals.max_law_coefficient.max(ev.c);
        totals.projected_steps += outcome.projected as usize;
        totals.clamps += outcome.clamped as usize;
        totals.saturated_steps += ev.saturated as usize;
        totals.last_e_norm = ev.e_sq.sqrt();
        totals.last_f_norm = f_sq.sqrt();
        totals.max_e_norm = totals.max_e_norm.max(totals.last_e_norm);
        totals.max_f_norm = totals.max_f_norm.max(totals.last_f_norm);
        observer.observe(&StepRecord {
            step: k,
            time: k as f64 * dt,
            x: ev.x.as_slice(),
            x_desired: ev.x_desired.as_slice(),
            e: ev.e.as_slice(),
            u: u.as_slice(),
            temperature: ev.temperature,
            theta_norm: self.weights.norm_sq().sqrt(),
            approximation_error: f_sq.sqrt(),
        });
        self.weights.advance(outcome.next_sq);
        totals.max_theta_norm = totals.max_theta_norm.max(outcome.next_sq.sqrt());
        self.x = outcome.x_next;
        self.augmented_error.set(outcome.augmented_error_next);
        self.previous_u = Some(u);
        if self.config.law.feedforward == Feedforward::Integrated {
            self.x_desired_integrated += dt * self.reference.position((k + 1) as f64 * dt);
        }
        self.step = k + 1;
        if self.active.any() {
            let t_next = self.step as f64 * dt;
            let world = (&mut self.plant, &mut self.reference);
            self.scenario.advance(&self.config.scenario, self.numerics, &self.config, self.active, t_next, world);
        }
        self.off_trajectory.take(self.step, self.weights.current());
    }

    // The split step's moves (`adaptive.rs`): within a step, the loop's state moves to each
    // sub-step's end uncommitted, and back to `t_k` before the step is committed.

    /// The network, whose reverse pass the stiffness test reads.
    #[inline(always)]
    pub(super) fn network(&self) -> &Network {
        &self.network
    }

    /// Starts a split step: saves `theta_k` and, when `noisy`, moves the step's `dW` to the
    /// bridge's remainder. Returns `(x_k, |theta_k|^2)` for [`ClosedLoop::end_split`].
    #[inline]
    pub(super) fn begin_split(&mut self, noisy: bool) -> (Vector<N>, f64) {
        self.split.begin(&self.weights, &mut self.noise, noisy);
        (self.x, self.weights.norm_sq())
    }

    /// The next sub-increment of the Brownian bridge into `dW` (see
    /// [`SplitStep::bridge_increment`]): of length `h` with `left` seconds of the step left.
    #[inline]
    pub(super) fn bridge_increment(&mut self, h: f64, left: f64, last: bool) {
        self.split.bridge_increment(&mut self.noise, h, left, last, self.config.numerics.math_library);
    }

    /// Moves to a sub-step's end (`theta` and `x`), not committed.
    #[inline]
    pub(super) fn move_within_step(&mut self, outcome: &Outcome<N>) {
        self.weights.advance(outcome.next_sq);
        self.x = outcome.x_next;
    }

    /// Ends a split step: back to the state `start` at `t_k` from [`ClosedLoop::begin_split`]
    /// (`theta_{k+1}` keeps the last sub-step's weights, which the commit moves to).
    #[inline]
    pub(super) fn end_split(&mut self, start: (Vector<N>, f64), noisy: bool) {
        self.x = start.0;
        self.split.end(&mut self.weights, &mut self.noise, start.1, noisy);
    }

    /// `e_D` now (a split step leaves it to the commit).
    #[inline]
    pub(super) fn augmented_error(&self) -> Vector<N> {
        self.augmented_error.value()
    }

    // A snapshot's state (`snapshot.rs`).

    /// Everything that evolves, apart from `theta` ([`ClosedLoop::weights`]).
    pub(super) fn evolving(&self) -> Evolving<N> {
        let (off_trajectory_weights, off_trajectory_taken) = self.off_trajectory.stored();
        Evolving {
            step: self.step,
            x: self.x,
            x_desired_integrated: self.x_desired_integrated,
            previous_u: self.previous_u,
            theta_sq: self.weights.norm_sq(),
            noise: self.noise.generator().clone(),
            bridge: self.split.bridge().clone(),
            divergence: self.divergence,
            totals: self.totals,
            off_trajectory_weights: off_trajectory_weights.cloned(),
            off_trajectory_taken,
            scenario: self.scenario.clone(),
            augmented_error: self.augmented_error.value(),
        }
    }

    /// Whether the run keeps an off-trajectory copy of the weights (its configuration asks).
    pub(super) fn has_off_trajectory_buffer(&self) -> bool {
        self.off_trajectory.has_buffer()
    }

    /// Takes up the evolving state of a run of the same configuration, built with its `theta`
    /// (every part checked by the caller); the scenario rebuilds the plant's and the
    /// reference's changed parameters.
    pub(super) fn resume(&mut self, state: Evolving<N>) {
        self.step = state.step;
        self.x = state.x;
        self.x_desired_integrated = state.x_desired_integrated;
        self.previous_u = state.previous_u;
        self.augmented_error.set(state.augmented_error);
        self.weights.restore_norm_sq(state.theta_sq);
        self.noise.restore_generator(state.noise);
        self.split.restore_bridge(state.bridge);
        self.divergence = state.divergence;
        self.totals = state.totals;
        self.off_trajectory.restore(state.off_trajectory_weights, state.off_trajectory_taken);
        state.scenario.rebuild(&self.config.scenario, &self.config, (&mut self.plant, &mut self.reference));
        self.scenario = state.scenario;
    }
}

#[cfg(test)]
mod tests {
    use super::interrupt_every;

    /// The flag is looked at after about the same work whatever the network's size: every
    /// 4,096 steps of the paper's network, every few steps of a wide one, every step at most.
    #[test]
    fn the_interrupt_check_follows_the_work() {
        assert_eq!(interrupt_every(995), 4096);
        assert_eq!(interrupt_every(725_705), 5);
        assert_eq!(interrupt_every(10_000_000), 1);
        assert_eq!(interrupt_every(0), 4096);
    }
}
