//! The Euler-Maruyama stepper of the whole closed loop: eq. (controller), the plant, and
//! eq. (Developed Lb-ThNN) advanced together.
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

use crate::config::{Config, Feedforward};
use crate::error::{check_finite, check_length, EngineError, Result};
use crate::law::Action;
use crate::network::{dot, Network};
use crate::plant::{desired, desired_rate, drift, State, N};
use crate::randomness::{fill_standard_normals, noise_stream, weight_stream, Generator};

/// Why a run diverged (SPEC section 1).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum DivergenceReason {
    /// `x` stopped being finite.
    StateNotFinite,
    /// `|x|` exceeded the configured bound.
    StateOutOfBound,
    /// A weight stopped being finite.
    WeightsNotFinite,
    /// The network output stopped being finite.
    OutputNotFinite,
}

impl DivergenceReason {
    /// A short name: `state_not_finite`, `state_out_of_bound`, `weights_not_finite`,
    /// `output_not_finite`.
    pub fn name(self) -> &'static str {
        match self {
            Self::StateNotFinite => "state_not_finite",
            Self::StateOutOfBound => "state_out_of_bound",
            Self::WeightsNotFinite => "weights_not_finite",
            Self::OutputNotFinite => "output_not_finite",
        }
    }
}

/// When and why a run diverged. The step that would have produced the bad value was not
/// committed: the state stays the finite one at the start of `step`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Divergence {
    /// Index `k` of the step that failed.
    pub step: usize,
    /// Its time `t_k = k dt` (s).
    pub time: f64,
    /// What failed.
    pub reason: DivergenceReason,
}

/// Where the initial weights come from.
#[derive(Debug, Clone, PartialEq)]
pub enum InitialWeights {
    /// Kaiming-normal from the run's weight stream.
    Kaiming,
    /// An explicit vector in the canonical layout.
    Explicit(Vec<f64>),
}

/// Everything one step exposes to an observer (the values at the start of step `k`).
#[derive(Debug, Clone, Copy)]
pub struct StepRecord {
    /// Step index.
    pub step: usize,
    /// `t_k` (s).
    pub time: f64,
    /// Plant state `x_k`.
    pub x: State,
    /// Desired state `x_d(t_k)`.
    pub x_desired: State,
    /// Tracking error `e = x - x_d`.
    pub e: State,
    /// Control input `u`.
    pub u: State,
    /// Temperature `T = e^T mu`.
    pub temperature: f64,
    /// `|theta_k|`.
    pub theta_norm: f64,
    /// `|f(x_k) - Phi(x_k, theta_k)|`.
    pub approximation_error: f64,
}

/// Receives every step's [`StepRecord`]. The no-op `()` observer compiles away.
pub trait StepObserver {
    /// Called once per committed step.
    fn observe(&mut self, record: &StepRecord);
}

impl StepObserver for () {
    #[inline(always)]
    fn observe(&mut self, _record: &StepRecord) {}
}

impl<F: FnMut(&StepRecord)> StepObserver for F {
    #[inline(always)]
    fn observe(&mut self, record: &StepRecord) {
        self(record)
    }
}

/// Sums over a stretch of steps (an env interval or a whole run).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Totals {
    /// Steps committed.
    pub steps: usize,
    /// `sum_k |e_k|^2`.
    pub sum_e_sq: f64,
    /// `sum_k |f(x_k) - Phi(x_k, theta_k)|^2`.
    pub sum_f_sq: f64,
    /// `sum_k T_k`.
    pub sum_temperature: f64,
    /// `max_k T_k`.
    pub max_temperature: f64,
    /// `max_k c_k`, the measured law coefficient (SPEC section 3).
    pub max_law_coefficient: f64,
    /// Steps in which a projection changed the drift or the diffusion.
    pub projected_steps: usize,
    /// Post-step clamps.
    pub clamps: usize,
    /// `max_k |theta_k|` (including the state after the last step).
    pub max_theta_norm: f64,
    /// `|e|` at the last committed step.
    pub last_e_norm: f64,
    /// `|f - Phi|` at the last committed step.
    pub last_f_norm: f64,
}

impl Totals {
    fn merge(&mut self, other: &Totals) {
        self.steps += other.steps;
        self.sum_e_sq += other.sum_e_sq;
        self.sum_f_sq += other.sum_f_sq;
        self.sum_temperature += other.sum_temperature;
        self.max_temperature = self.max_temperature.max(other.max_temperature);
        self.max_law_coefficient = self.max_law_coefficient.max(other.max_law_coefficient);
        self.projected_steps += other.projected_steps;
        self.clamps += other.clamps;
        self.max_theta_norm = self.max_theta_norm.max(other.max_theta_norm);
        if other.steps > 0 {
            self.last_e_norm = other.last_e_norm;
            self.last_f_norm = other.last_f_norm;
        }
    }
}

/// Format version of [`Simulation::to_snapshot`]; bumped whenever the layout changes.
pub const SNAPSHOT_VERSION: u32 = 1;

/// Everything that evolves in a run (the rest is derived from the configuration), in the form
/// [`Simulation::to_snapshot`] serialises.
#[derive(serde::Serialize, serde::Deserialize)]
struct Snapshot {
    version: u32,
    config: Config,
    step: usize,
    x: [f64; N],
    x_desired_integrated: [f64; N],
    theta: Vec<f64>,
    theta_sq: f64,
    noise: Generator,
    divergence: Option<Divergence>,
    totals: Totals,
    off_trajectory_weights: Option<Vec<f64>>,
    off_trajectory_taken: bool,
}

/// What [`Simulation::advance`] returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Sums over the committed steps of this call.
    pub totals: Totals,
    /// Set when the run diverged during this call.
    pub divergence: Option<Divergence>,
    /// The run has reached its final step count.
    pub finished: bool,
}

/// One closed-loop run: its state, its noise generator and the scratch of its inner step.
///
/// Construction allocates everything; [`Simulation::advance`] never allocates. `Clone` copies
/// the whole state, generator included, so a clone continues bit-identically.
#[derive(Debug, Clone)]
pub struct Simulation {
    config: Config,
    network: Network,
    /// `1/2 (p + 1) gamma`: the Ito-compensation factor without `kT`.
    half_p1_gamma: f64,
    eps: f64,
    radius_sq: f64,
    total_steps: usize,
    step: usize,
    x: State,
    /// `x_d[k]` of the integrated feed-forward (unused with the analytic one).
    x_desired_integrated: State,
    theta: Vec<f64>,
    theta_next: Vec<f64>,
    theta_sq: f64,
    increment: Vec<f64>,
    noise: Generator,
    divergence: Option<Divergence>,
    totals: Totals,
    /// Buffer for the weights after `config.off_trajectory_after_update` updates.
    off_trajectory_weights: Option<Vec<f64>>,
    /// Whether that buffer has been filled.
    off_trajectory_taken: bool,
}

impl Simulation {
    /// Validates `config` and the initial weights, and sets up a run at `t = 0` whose streams
    /// come from `seed` (see [`crate::randomness`]).
    pub fn new(config: Config, seed: u64, initial_weights: InitialWeights) -> Result<Self> {
        config.validate()?;
        let network = Network::new(config.network)?;
        let p = network.parameter_count();
        let theta = match initial_weights {
            InitialWeights::Kaiming => {
                let mut theta = vec![0.0; p];
                network.kaiming_normal(&mut weight_stream(seed), &mut theta);
                theta
            }
            InitialWeights::Explicit(theta) => {
                check_length("initial_weights", &theta, p)?;
                check_finite("initial_weights", &theta)?;
                theta
            }
        };
        let theta_sq = dot(&theta, &theta);
        let radius_sq = config.theta_bar * config.theta_bar + config.eps();
        if theta_sq > radius_sq * (1.0 + 1e-12) {
            return Err(EngineError::WeightsOutsideBall { norm: theta_sq.sqrt(), limit: radius_sq.sqrt() });
        }
        let mut simulation = Self {
            half_p1_gamma: 0.5 * (p as f64 + 1.0) * config.gamma,
            eps: config.eps(),
            radius_sq,
            total_steps: config.steps(),
            step: 0,
            x: State::from(config.x0),
            x_desired_integrated: State::zeros(),
            theta_next: vec![0.0; p],
            theta_sq,
            increment: vec![0.0; p],
            noise: noise_stream(seed),
            divergence: None,
            totals: Totals { max_theta_norm: theta_sq.sqrt(), ..Default::default() },
            off_trajectory_weights: config.off_trajectory_after_update.map(|_| vec![0.0; p]),
            off_trajectory_taken: false,
            theta,
            network,
            config,
        };
        simulation.snapshot_off_trajectory_weights();
        Ok(simulation)
    }

    /// The whole evolving state (configuration, step, plant state, weights, noise generator,
    /// totals, divergence) as bytes; [`Simulation::from_snapshot`] continues bit-identically.
    pub fn to_snapshot(&self) -> Vec<u8> {
        let snapshot = Snapshot {
            version: SNAPSHOT_VERSION,
            config: self.config.clone(),
            step: self.step,
            x: self.x.into(),
            x_desired_integrated: self.x_desired_integrated.into(),
            theta: self.theta.clone(),
            theta_sq: self.theta_sq,
            noise: self.noise.clone(),
            divergence: self.divergence,
            totals: self.totals,
            off_trajectory_weights: self.off_trajectory_weights.clone(),
            off_trajectory_taken: self.off_trajectory_taken,
        };
        postcard::to_allocvec(&snapshot).expect("serialising plain data into a Vec cannot fail")
    }

    /// A run restored from [`Simulation::to_snapshot`] bytes. The bytes are checked (format,
    /// version, configuration, sizes, finiteness, step range) before anything is built.
    pub fn from_snapshot(bytes: &[u8]) -> Result<Self> {
        let bad = |reason: String| EngineError::BadSnapshot { reason };
        let s: Snapshot = postcard::from_bytes(bytes).map_err(|e| bad(format!("cannot decode ({e})")))?;
        if s.version != SNAPSHOT_VERSION {
            return Err(bad(format!("version {} (this engine reads {SNAPSHOT_VERSION})", s.version)));
        }
        s.config.validate()?;
        let mut simulation = Self::new(s.config, 0, InitialWeights::Explicit(s.theta))?;
        if s.step > simulation.total_steps {
            return Err(bad(format!("step {} beyond the run's {} steps", s.step, simulation.total_steps)));
        }
        let p = simulation.theta.len();
        if let Some(w) = &s.off_trajectory_weights {
            check_length("off_trajectory_weights", w, p)?;
            check_finite("off_trajectory_weights", w)?;
        }
        if simulation.off_trajectory_weights.is_some() != s.off_trajectory_weights.is_some() {
            return Err(bad("off-trajectory buffer does not match the configuration".into()));
        }
        check_finite("x", &s.x)?;
        check_finite("x_desired_integrated", &s.x_desired_integrated)?;
        if !s.theta_sq.is_finite() {
            return Err(bad(format!("theta_sq = {} is not finite", s.theta_sq)));
        }
        simulation.step = s.step;
        simulation.x = State::from(s.x);
        simulation.x_desired_integrated = State::from(s.x_desired_integrated);
        simulation.theta_sq = s.theta_sq;
        simulation.noise = s.noise;
        simulation.divergence = s.divergence;
        simulation.totals = s.totals;
        simulation.off_trajectory_weights = s.off_trajectory_weights;
        simulation.off_trajectory_taken = s.off_trajectory_taken;
        Ok(simulation)
    }

    /// The configuration of this run.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// Number of parameters `p`.
    pub fn parameter_count(&self) -> usize {
        self.theta.len()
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
        self.step as f64 * self.config.dt
    }

    /// Current plant state.
    pub fn state(&self) -> &State {
        &self.x
    }

    /// Current weights (canonical layout).
    pub fn weights(&self) -> &[f64] {
        &self.theta
    }

    /// `|theta|`.
    pub fn weight_norm(&self) -> f64 {
        self.theta_sq.sqrt()
    }

    /// The desired state at the current step.
    pub fn desired_state(&self) -> State {
        match self.config.feedforward {
            Feedforward::Analytic => desired(self.time()),
            Feedforward::Integrated => self.x_desired_integrated,
        }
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

    /// The weights `off_rms` is evaluated with: those after `off_trajectory_after_update`
    /// updates when configured and reached, else the current ones.
    pub fn off_trajectory_weights(&self) -> &[f64] {
        match &self.off_trajectory_weights {
            Some(w) if self.off_trajectory_taken => w,
            _ => &self.theta,
        }
    }

    /// The network evaluator (for users who want `Phi` at other points).
    pub fn network_mut(&mut self) -> &mut Network {
        &mut self.network
    }

    /// `Phi(z, theta)` for the current weights at an arbitrary point `z`.
    pub fn evaluate(&mut self, z: &State) -> State {
        State::from_column_slice(self.network.forward(z.as_slice(), &self.theta))
    }

    /// `sqrt(mean_i |f(z_i) - Phi(z_i, w)|^2)` over the points (`m x 5`, row-major) with the
    /// weights `w` of [`Simulation::off_trajectory_weights`].
    pub fn off_trajectory_rms(&mut self, points: &[f64]) -> Result<f64> {
        if points.is_empty() || !points.len().is_multiple_of(N) {
            return Err(EngineError::WrongLength {
                field: "off_trajectory_points",
                expected: N * (points.len() / N).max(1),
                got: points.len(),
            });
        }
        check_finite("off_trajectory_points", points)?;
        let weights = match &self.off_trajectory_weights {
            Some(w) if self.off_trajectory_taken => w,
            _ => &self.theta,
        };
        let mut sum = 0.0;
        for z in points.chunks_exact(N) {
            let z = State::from_column_slice(z);
            let phi = State::from_column_slice(self.network.forward(z.as_slice(), weights));
            sum += (drift(&z) - phi).norm_squared();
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

    /// Advances by up to `steps` inner steps (fewer at the end of the run or on divergence)
    /// with `action` held over the stretch.
    ///
    /// `increments`, when given, are the Wiener increments `dW` (already scaled by `sqrt(dt)`)
    /// of this stretch, `steps x p` row-major, row `i` used in the `i`-th step; otherwise the
    /// run's generator draws `p` standard normals per step, and none while `kT = 0`.
    /// Everything is checked before the first step; on error nothing has changed.
    pub fn advance<O: StepObserver>(
        &mut self,
        steps: usize,
        action: &Action,
        increments: Option<&[f64]>,
        observer: &mut O,
    ) -> Result<Interval> {
        self.check_can_advance()?;
        action.validate()?;
        if let Some(dw) = increments {
            let p = self.theta.len();
            check_length("increments", dw, steps * p)?;
            check_finite("increments", dw)?;
        }
        let mut interval = Interval { totals: Totals::default(), divergence: None, finished: false };
        let steps = steps.min(self.total_steps - self.step);
        let p = self.theta.len();
        for i in 0..steps {
            let row = increments.map(|dw| &dw[i * p..(i + 1) * p]);
            if let Err(divergence) = self.step_once(action, row, &mut interval.totals, observer) {
                self.divergence = Some(divergence);
                interval.divergence = Some(divergence);
                break;
            }
        }
        interval.finished = self.is_finished();
        self.totals.merge(&interval.totals);
        Ok(interval)
    }

    /// One Euler-Maruyama step of the closed loop. On `Err` nothing was committed.
    #[inline]
    fn step_once<O: StepObserver>(
        &mut self,
        action: &Action,
        increment_row: Option<&[f64]>,
        totals: &mut Totals,
        observer: &mut O,
    ) -> std::result::Result<(), Divergence> {
        let cfg = &self.config;
        let k = self.step;
        let dt = cfg.dt;
        let t = k as f64 * dt;
        let fail = |reason| Divergence { step: k, time: t, reason };

        let x = self.x;
        let noisy = action.k_t > 0.0;
        let draw_increments = noisy && increment_row.is_none();
        let sqrt_dt = dt.sqrt();
        if draw_increments {
            fill_standard_normals(&mut self.noise, &mut self.increment, sqrt_dt);
        }
        let x_desired_integrated = self.x_desired_integrated;
        let mut plant = (State::zeros(), State::zeros(), State::zeros());
        // Between the network's layers (see Network::forward_with): the plant and desired
        // trajectory after the first. (dW = sqrt(dt) z is drawn above in one call: measured,
        // that beats spreading the draws between the layers since the forward pass keeps its
        // layers' values in registers.)
        let phi = self.network.forward_with(x.as_slice(), &self.theta, |l| {
            if l == 0 {
                let (x_desired, feedforward) = match cfg.feedforward {
                    Feedforward::Analytic => (desired(t), desired_rate(t)),
                    Feedforward::Integrated => (x_desired_integrated, if k == 0 { State::zeros() } else { desired(t) }),
                };
                plant = (x_desired, feedforward, drift(&x));
            }
        });
        let phi = State::from_column_slice(phi);
        let (x_desired, feedforward, f) = plant;
        let e = x - x_desired;
        if !phi.iter().all(|v| v.is_finite()) {
            return Err(fail(DivergenceReason::OutputNotFinite));
        }
        let e_sq = e.norm_squared();
        let law = &action.law;
        let c = law.coefficient(x.norm_squared(), self.theta_sq, e_sq);
        let temperature = e_sq * c;
        let compensation = self.half_p1_gamma * action.k_t; // 1/2 (p+1) gamma kT
        let mut u = feedforward - cfg.k_e * e - phi;
        if cfg.ito_compensation {
            u -= (compensation * c) * e; // - 1/2 (p+1) gamma kT mu
        }

        // Drift rho = Phi'^T e + a theta, with a = 1/2 (p+1) gamma kT s 2 ctheta |e|^2 - sigma.
        if cfg.adaptation_gradient {
            self.network.backpropagate(&self.theta, e.as_slice());
        }
        let a = compensation * cfg.mu_gradient_scale * 2.0 * law.ctheta * e_sq - cfg.sigma;
        let diffusion = if noisy { (action.k_t * temperature).sqrt() } else { 0.0 };
        let projection_may_act = cfg.projection.may_act(self.theta_sq, cfg.theta_bar);
        let mut theta_dot_increment = 0.0;
        if noisy {
            if let Some(row) = increment_row {
                self.increment.copy_from_slice(row);
            }
            if projection_may_act {
                theta_dot_increment = dot(&self.theta, &self.increment);
            }
        }
        // proj(m) = m - beta theta for m = gamma dt rho and m = gamma sqrt(kT T) dW.
        let (mut beta_drift, mut beta_noise) = (0.0, 0.0);
        if projection_may_act {
            let theta_dot_gradient = if cfg.adaptation_gradient { self.network.theta_dot_gradient() } else { 0.0 };
            let theta_dot_drift = cfg.gamma * dt * (theta_dot_gradient + a * self.theta_sq);
            beta_drift = cfg.projection.beta(theta_dot_drift, self.theta_sq, cfg.theta_bar, self.eps);
            if noisy {
                let theta_dot_noise = cfg.gamma * diffusion * theta_dot_increment;
                beta_noise = cfg.projection.beta(theta_dot_noise, self.theta_sq, cfg.theta_bar, self.eps);
            }
            if beta_drift != 0.0 || beta_noise != 0.0 {
                totals.projected_steps += 1;
            }
        }
        // theta_next = alpha theta + gamma dt Phi'^T e + gamma sqrt(kT T) dW, one pass (Network::update_weights).
        let alpha = 1.0 + cfg.gamma * dt * a - beta_drift - beta_noise;
        let gradient_coefficient = if cfg.adaptation_gradient { cfg.gamma * dt } else { 0.0 };
        let noise_coefficient = cfg.gamma * diffusion;
        let noise_term = if noisy { Some((self.increment.as_slice(), noise_coefficient)) } else { None };
        let mut next_sq =
            self.network.update_weights(&self.theta, &mut self.theta_next, alpha, gradient_coefficient, noise_term);
        if !next_sq.is_finite() {
            return Err(fail(DivergenceReason::WeightsNotFinite));
        }
        let mut clamped = false;
        if cfg.post_step_clamp && next_sq > self.radius_sq {
            let scale = (self.radius_sq / next_sq).sqrt();
            for v in self.theta_next.iter_mut() {
                *v *= scale;
            }
            next_sq = dot(&self.theta_next, &self.theta_next);
            clamped = true;
        }
        let x_next = x + (f + u) * dt;
        if !x_next.iter().all(|v| v.is_finite()) {
            return Err(fail(DivergenceReason::StateNotFinite));
        }
        if x_next.norm() > cfg.state_bound {
            return Err(fail(DivergenceReason::StateOutOfBound));
        }

        // Commit.
        let f_err = f - phi;
        let f_sq = f_err.norm_squared();
        totals.steps += 1;
        totals.sum_e_sq += e_sq;
        totals.sum_f_sq += f_sq;
        totals.sum_temperature += temperature;
        totals.max_temperature = totals.max_temperature.max(temperature);
        totals.max_law_coefficient = totals.max_law_coefficient.max(c);
        totals.clamps += clamped as usize;
        totals.last_e_norm = e_sq.sqrt();
        totals.last_f_norm = f_sq.sqrt();
        observer.observe(&StepRecord {
            step: k,
            time: t,
            x,
            x_desired,
            e,
            u,
            temperature,
            theta_norm: self.theta_sq.sqrt(),
            approximation_error: f_sq.sqrt(),
        });
        std::mem::swap(&mut self.theta, &mut self.theta_next);
        self.theta_sq = next_sq;
        totals.max_theta_norm = totals.max_theta_norm.max(next_sq.sqrt());
        self.x = x_next;
        if cfg.feedforward == Feedforward::Integrated {
            self.x_desired_integrated += dt * desired((k + 1) as f64 * dt);
        }
        self.step = k + 1;
        self.snapshot_off_trajectory_weights();
        Ok(())
    }

    fn snapshot_off_trajectory_weights(&mut self) {
        if self.config.off_trajectory_after_update == Some(self.step) {
            if let Some(w) = &mut self.off_trajectory_weights {
                w.copy_from_slice(&self.theta);
                self.off_trajectory_taken = true;
            }
        }
    }
}
