//! What the stepper produces over a stretch of steps: the sums over its steps ([`Totals`]),
//! its divergence, and what each step shows an observer ([`StepRecord`]). The shield and the
//! certificate's margins are another layer's ([`crate::shield`]).

/// Why a run diverged (`docs/model.md`, section 4).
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

/// Everything one step exposes to an observer (the values at the start of step `k`). The
/// vectors have the plant's dimension.
#[derive(Debug, Clone, Copy)]
pub struct StepRecord<'a> {
    /// Step index.
    pub step: usize,
    /// `t_k` (s).
    pub time: f64,
    /// Plant state `x_k`.
    pub x: &'a [f64],
    /// Desired state `x_d(t_k)`.
    pub x_desired: &'a [f64],
    /// Tracking error `e = x - x_d`.
    pub e: &'a [f64],
    /// Control input `u` (eq. controller).
    pub u: &'a [f64],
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
    fn observe(&mut self, record: &StepRecord<'_>);
}

impl StepObserver for () {
    #[inline(always)]
    fn observe(&mut self, _record: &StepRecord<'_>) {}
}

impl<F: FnMut(&StepRecord<'_>)> StepObserver for F {
    #[inline(always)]
    fn observe(&mut self, record: &StepRecord<'_>) {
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
    /// `sum_k |u_k|^2`, the control effort.
    pub sum_u_sq: f64,
    /// `sum_k |u_k - u_(k-1)|^2`, the chatter (the run's first step adds 0).
    pub sum_du_sq: f64,
    /// `sum_k T_k`.
    pub sum_temperature: f64,
    /// `max_k T_k`.
    pub max_temperature: f64,
    /// `max_k c_k`, the measured law coefficient (`docs/model.md`, section 3).
    pub max_law_coefficient: f64,
    /// Steps in which a projection changed the drift or the diffusion.
    pub projected_steps: usize,
    /// Post-step clamps.
    pub clamps: usize,
    /// Steps in which the actuator limit cut a component of `u`.
    pub saturated_steps: usize,
    /// Steps the adaptive step split into sub-steps.
    pub split_steps: usize,
    /// Sub-steps taken by the split steps (each split step counts its `2^depth`).
    pub substeps: usize,
    /// `max_k |theta_k|` (including the state after the last step).
    pub max_theta_norm: f64,
    /// `max_k |e_k|` (the true error), for the UUB-p estimate `P(sup |e| <= l)`.
    pub max_e_norm: f64,
    /// `max_k |f(x_k) - Phi(x_k, theta_k)|`.
    pub max_f_norm: f64,
    /// `|e|` at the last committed step.
    pub last_e_norm: f64,
    /// `|f - Phi|` at the last committed step.
    pub last_f_norm: f64,
}

impl Totals {
    /// Adds the sums of a later stretch.
    pub(crate) fn merge(&mut self, other: &Totals) {
        self.steps += other.steps;
        self.sum_e_sq += other.sum_e_sq;
        self.sum_f_sq += other.sum_f_sq;
        self.sum_u_sq += other.sum_u_sq;
        self.sum_du_sq += other.sum_du_sq;
        self.sum_temperature += other.sum_temperature;
        self.max_temperature = self.max_temperature.max(other.max_temperature);
        self.max_law_coefficient = self.max_law_coefficient.max(other.max_law_coefficient);
        self.projected_steps += other.projected_steps;
        self.clamps += other.clamps;
        self.saturated_steps += other.saturated_steps;
        self.split_steps += other.split_steps;
        self.substeps += other.substeps;
        self.max_theta_norm = self.max_theta_norm.max(other.max_theta_norm);
        self.max_e_norm = self.max_e_norm.max(other.max_e_norm);
        self.max_f_norm = self.max_f_norm.max(other.max_f_norm);
        if other.steps > 0 {
            self.last_e_norm = other.last_e_norm;
            self.last_f_norm = other.last_f_norm;
        }
    }

    /// The mean of a sum over the committed steps (over 1 step when none was committed).
    #[inline]
    pub fn mean(&self, sum: f64) -> f64 {
        sum / self.steps.max(1) as f64
    }

    /// `sqrt(mean_k |e_k|^2)`.
    pub fn rms_e(&self) -> f64 {
        self.mean(self.sum_e_sq).sqrt()
    }

    /// `sqrt(mean_k |f(x_k) - Phi(x_k, theta_k)|^2)`.
    pub fn rms_f(&self) -> f64 {
        self.mean(self.sum_f_sq).sqrt()
    }
}

/// What [`crate::Simulation::advance`] returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Sums over the committed steps of this call.
    pub totals: Totals,
    /// Set when the run diverged during this call.
    pub divergence: Option<Divergence>,
    /// The run has reached its final step count.
    pub finished: bool,
}
