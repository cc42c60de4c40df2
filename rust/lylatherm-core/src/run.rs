//! Whole runs: the metrics of one run (`docs/model.md`, section 4), optional recorded
//! trajectories, and batches of independent runs across threads.

use crate::config::Config;
use crate::error::{check_finite, EngineError, Result};
use crate::law::Action;
use crate::randomness::{numpy_legacy_uniform, OFF_TRAJECTORY_POINTS, OFF_TRAJECTORY_SEED};
use crate::report::{Divergence, StepObserver, StepRecord, Totals};
use crate::simulation::{InitialWeights, Simulation};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Everything that defines one whole run.
#[derive(Debug, Clone)]
pub struct RunSpec {
    /// The loop; `config.action()` is the action held over the whole run.
    pub config: Config,
    /// Seed of the weight and noise streams.
    pub seed: u64,
    /// Initial weights.
    pub initial_weights: InitialWeights,
    /// Explicit Wiener increments `dW`, `steps x p` row-major (row `k` in step `k`).
    pub increments: Option<Arc<[f64]>>,
    /// Off-trajectory points, `m x n` row-major; `None` uses the configured fixed points.
    pub off_trajectory_points: Option<Arc<[f64]>>,
    /// Record every `stride`-th step (`None`: no recording).
    pub record_stride: Option<usize>,
    /// The most memory the run may take for its recording (bytes).
    pub memory_limit: usize,
}

impl RunSpec {
    /// A run of `config` from `seed` with Kaiming initial weights and nothing recorded.
    pub fn new(config: Config, seed: u64) -> Self {
        Self {
            config,
            seed,
            initial_weights: InitialWeights::Kaiming,
            increments: None,
            off_trajectory_points: None,
            record_stride: None,
            memory_limit: crate::error::DEFAULT_MEMORY_LIMIT,
        }
    }
}

/// The metrics of a run (`docs/model.md`, section 4).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunMetrics {
    /// `sqrt(mean_k |e_k|^2)` over the committed steps.
    pub rms_e: f64,
    /// `sqrt(mean_k |f(x_k) - Phi(x_k, theta_k)|^2)`.
    pub rms_f: f64,
    /// `|e|` at the last committed step.
    pub final_e: f64,
    /// `|f - Phi|` at the last committed step.
    pub final_f: f64,
    /// Off-trajectory RMS approximation error.
    pub off_rms: f64,
    /// Post-step clamps.
    pub clamps: usize,
    /// Steps in which a projection acted.
    pub projected_steps: usize,
    /// Steps the adaptive step split.
    pub split_steps: usize,
    /// Sub-steps taken by the split steps.
    pub substeps: usize,
    /// `max |theta|` over the run.
    pub max_theta_norm: f64,
    /// `max T` over the run.
    pub max_temperature: f64,
    /// Steps committed.
    pub steps: usize,
    /// Set when the run diverged.
    pub divergence: Option<Divergence>,
}

impl RunMetrics {
    /// Metrics from a run's totals and its off-trajectory RMS.
    /// A run that committed no step (it diverged at step 0) has NaN tracking metrics.
    pub fn from_totals(totals: &Totals, off_rms: f64, divergence: Option<Divergence>) -> Self {
        let empty = totals.steps == 0;
        let or_nan = |v: f64| if empty { f64::NAN } else { v };
        Self {
            rms_e: or_nan(totals.rms_e()),
            rms_f: or_nan(totals.rms_f()),
            final_e: or_nan(totals.last_e_norm),
            final_f: or_nan(totals.last_f_norm),
            off_rms,
            clamps: totals.clamps,
            projected_steps: totals.projected_steps,
            split_steps: totals.split_steps,
            substeps: totals.substeps,
            max_theta_norm: totals.max_theta_norm,
            max_temperature: totals.max_temperature,
            steps: totals.steps,
            divergence,
        }
    }
}

/// Trajectories recorded every `stride` steps (values at the start of each recorded step).
/// Vectors are stored `m x n` row-major, `n` the plant's dimension.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Recording {
    /// Recording stride.
    pub stride: usize,
    /// The plant's dimension `n` (the number of columns of the vector recordings).
    pub dimension: usize,
    /// `t_k` (s).
    pub time: Vec<f64>,
    /// `x_k`, `m x n` row-major.
    pub x: Vec<f64>,
    /// `x_d(t_k)`, `m x n`.
    pub x_desired: Vec<f64>,
    /// `e_k`, `m x n`.
    pub e: Vec<f64>,
    /// `u_k`, `m x n`.
    pub u: Vec<f64>,
    /// `T_k`.
    pub temperature: Vec<f64>,
    /// `|theta_k|`.
    pub theta_norm: Vec<f64>,
    /// `|f(x_k) - Phi(x_k, theta_k)|`.
    pub approximation_error: Vec<f64>,
}

impl Recording {
    /// An empty recording of `dimension`-vectors with room for `steps` steps at `stride`.
    pub fn with_capacity(stride: usize, dimension: usize, steps: usize) -> Self {
        let (m, n) = (steps / stride + 1, dimension);
        Self {
            stride,
            dimension,
            time: Vec::with_capacity(m),
            x: Vec::with_capacity(m * n),
            x_desired: Vec::with_capacity(m * n),
            e: Vec::with_capacity(m * n),
            u: Vec::with_capacity(m * n),
            temperature: Vec::with_capacity(m),
            theta_norm: Vec::with_capacity(m),
            approximation_error: Vec::with_capacity(m),
        }
    }

    /// Number of recorded steps.
    pub fn len(&self) -> usize {
        self.time.len()
    }

    /// Whether nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }
}

impl StepObserver for Recording {
    #[inline]
    fn observe(&mut self, r: &StepRecord<'_>) {
        if r.step.is_multiple_of(self.stride) {
            self.time.push(r.time);
            self.x.extend_from_slice(r.x);
            self.x_desired.extend_from_slice(r.x_desired);
            self.e.extend_from_slice(r.e);
            self.u.extend_from_slice(r.u);
            self.temperature.push(r.temperature);
            self.theta_norm.push(r.theta_norm);
            self.approximation_error.push(r.approximation_error);
        }
    }
}

/// What [`run`] returns.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunResult {
    /// The run's metrics.
    pub metrics: RunMetrics,
    /// Recorded trajectories, when a stride was given.
    pub recording: Option<Recording>,
    /// Weights after the last committed step (canonical layout).
    pub final_weights: Vec<f64>,
    /// Initial weights (canonical layout).
    pub initial_weights: Vec<f64>,
}

/// The configured off-trajectory points of `config`, `90 x n` row-major
/// (see [`Config::off_trajectory_box`]).
pub fn default_off_trajectory_points(config: &Config) -> Vec<f64> {
    let (low, high) = config.metrics.off_trajectory_box;
    let n = config.dimension();
    let raw = numpy_legacy_uniform(OFF_TRAJECTORY_SEED, n * OFF_TRAJECTORY_POINTS);
    let mut points = vec![0.0; n * OFF_TRAJECTORY_POINTS];
    for i in 0..OFF_TRAJECTORY_POINTS {
        for j in 0..n {
            points[i * n + j] = low + (high - low) * raw[j * OFF_TRAJECTORY_POINTS + i];
        }
    }
    points
}

/// Checks everything about a run specification that [`Simulation::new`] does not.
fn validate_spec(spec: &RunSpec, p: usize) -> Result<()> {
    if let Some(dw) = &spec.increments {
        let steps = spec.config.steps();
        if dw.len() != steps * p {
            return Err(EngineError::WrongLength { field: "increments", expected: steps * p, got: dw.len() });
        }
        check_finite("increments", dw)?;
    }
    if let Some(points) = &spec.off_trajectory_points {
        let n = spec.config.dimension();
        if points.is_empty() || points.len() % n != 0 {
            return Err(EngineError::WrongLength {
                field: "off_trajectory_points",
                expected: n * (points.len() / n).max(1),
                got: points.len(),
            });
        }
        check_finite("off_trajectory_points", points)?;
        crate::simulation::check_points_in_bound(points, n, spec.config.numerics.state_bound)?;
    }
    if spec.record_stride == Some(0) {
        return Err(EngineError::CountOutOfRange { field: "record_stride", value: 0, allowed: "[1, inf)".into() });
    }
    if let Some(stride) = spec.record_stride {
        let rows = (spec.config.steps() / stride + 1) as f64;
        let bytes = rows * (4 * spec.config.dimension() + 4) as f64 * 8.0;
        crate::error::check_memory(
            || format!("a recording every {stride} steps over {} steps", spec.config.steps()),
            bytes,
            spec.memory_limit,
        )?;
    }
    Ok(())
}

/// Checks a run specification without running it.
pub fn validate(spec: &RunSpec) -> Result<()> {
    spec.config.validate()?;
    validate_spec(spec, spec.config.parameter_count())
}

/// Runs one whole run and returns its metrics. Divergence is an outcome
/// (`metrics.divergence`), not an error; errors are only for invalid input.
pub fn run(spec: &RunSpec) -> Result<RunResult> {
    run_interruptible(spec, &AtomicBool::new(false))
}

/// [`run`] that stops with [`EngineError::Interrupted`] soon after `interrupt` is set.
pub fn run_interruptible(spec: &RunSpec, interrupt: &AtomicBool) -> Result<RunResult> {
    let mut simulation = Simulation::new(spec.config.clone(), spec.seed, spec.initial_weights.clone())?;
    validate_spec(spec, simulation.parameter_count())?;
    let initial_weights = simulation.weights().to_vec();
    let steps = simulation.total_steps();
    let action: Action = spec.config.action();
    let increments = spec.increments.as_deref();
    let (interval, recording) = match spec.record_stride {
        Some(stride) => {
            let mut recording = Recording::with_capacity(stride, simulation.dimension(), steps);
            let interval = simulation.advance_interruptible(steps, &action, increments, &mut recording, interrupt)?;
            (interval, Some(recording))
        }
        None => (simulation.advance_interruptible(steps, &action, increments, &mut (), interrupt)?, None),
    };
    let points = match &spec.off_trajectory_points {
        Some(points) => points.to_vec(),
        None => default_off_trajectory_points(&spec.config),
    };
    let off_rms = simulation.off_trajectory_rms(&points)?;
    Ok(RunResult {
        metrics: RunMetrics::from_totals(simulation.totals(), off_rms, interval.divergence),
        recording,
        final_weights: simulation.weights().to_vec(),
        initial_weights,
    })
}

/// Runs many independent runs on `threads` worker threads (`0`: one per core). Results come
/// back in the order of `specs` and are bit-identical to running them one by one.
pub fn run_batch(specs: &[RunSpec], threads: usize) -> Vec<Result<RunResult>> {
    run_batch_interruptible(specs, threads, &AtomicBool::new(false))
}

/// [`run_batch`] in which every run stops with [`EngineError::Interrupted`] soon after
/// `interrupt` is set (runs not started yet do not start).
pub fn run_batch_interruptible(specs: &[RunSpec], threads: usize, interrupt: &AtomicBool) -> Vec<Result<RunResult>> {
    let one = |spec: &RunSpec| {
        if interrupt.load(Ordering::Relaxed) {
            Err(EngineError::Interrupted)
        } else {
            run_interruptible(spec, interrupt)
        }
    };
    if threads == 1 || specs.len() <= 1 {
        return specs.iter().map(one).collect();
    }
    match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
        Ok(pool) => pool.install(|| specs.par_iter().map(one).collect()),
        Err(_) => specs.iter().map(one).collect(),
    }
}
