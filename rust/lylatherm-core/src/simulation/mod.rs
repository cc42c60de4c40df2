//! The closed loop, stepped: eq. (controller), the plant and eq. (Developed Lb-ThNN) advanced
//! together by Euler-Maruyama.
//!
//! [`ClosedLoop`] is the stepper for one plant type (its dimension a const generic);
//! [`Simulation`] is one run of whichever plant the configuration names, the type the rest of
//! the engine and the binding use.

use crate::config::Config;
use crate::error::Result;
use crate::law::Action;
use crate::plant::PlantKind;
use crate::report::{Divergence, Interval, StepObserver, Totals};
use std::sync::atomic::AtomicBool;

/// An interrupt flag nobody sets.
static NEVER: AtomicBool = AtomicBool::new(false);

mod adaptive;
mod closed_loop;
mod parts;
mod snapshot;

pub(crate) use closed_loop::check_points_in_bound;
pub use closed_loop::ClosedLoop;
pub use snapshot::SNAPSHOT_VERSION;

/// Where the initial weights come from.
#[derive(Debug, Clone, PartialEq)]
pub enum InitialWeights {
    /// Kaiming-normal from the run's weight stream.
    Kaiming,
    /// An explicit vector in the canonical layout.
    Explicit(Vec<f64>),
}

/// Defines [`Simulation`], one variant per registered plant ([`crate::for_each_plant!`]), and
/// the dispatch over it: `on_loop!` (the stepper inside, whatever its plant) and
/// `build_loop!` (a stepper of the kind's plant).
macro_rules! define_simulation {
    (() [$($(#[$doc:meta])* $variant:ident => $name:literal, $dimension:expr, $plant:ty, $reference:ty;)*]) => {
        /// One closed-loop run of the configured plant.
        ///
        /// Construction allocates everything; [`Simulation::advance`] never allocates. `Clone`
        /// copies the whole state, generator included, so a clone continues bit-identically.
        // The variants differ in size (the ring of n = 50 holds its vectors inline): a
        // `Simulation` lives once per run, and boxing would add an indirection for nothing.
        #[allow(clippy::large_enum_variant)]
        #[derive(Debug, Clone)]
        pub enum Simulation {
            $(
                #[doc = concat!("`plant = \"", $name, "\"`.")]
                $variant(ClosedLoop<{ $dimension }, $plant, $reference>),
            )*
        }

        /// Evaluates `$body` on the stepper inside a [`Simulation`], whatever its plant.
        macro_rules! on_loop {
            ($simulation:expr, $s:ident => $body:expr) => {
                match $simulation {
                    $(Simulation::$variant($s) => $body,)*
                }
            };
        }

        /// The [`Simulation`] of `kind` built by `$build` (a `ClosedLoop` constructor call).
        macro_rules! build_loop {
            ($kind:expr, $build:expr) => {
                match $kind {
                    $(PlantKind::$variant => Simulation::$variant($build),)*
                }
            };
        }
    };
}

crate::for_each_plant!([define_simulation]());

impl Simulation {
    /// Validates `config` and the initial weights, and sets up a run at `t = 0` whose streams
    /// come from `seed` (see [`crate::randomness`]).
    pub fn new(config: Config, seed: u64, initial_weights: InitialWeights) -> Result<Self> {
        Self::with_initial_state(config, seed, initial_weights, None)
    }

    /// [`Simulation::new`] from an explicit initial state `x0` (checked: the plant's length,
    /// finite, `|x0| <= state_bound`) instead of the configured or drawn one.
    pub fn with_initial_state(
        config: Config,
        seed: u64,
        initial_weights: InitialWeights,
        x0: Option<&[f64]>,
    ) -> Result<Self> {
        config.validate()?;
        Ok(build_loop!(config.plant, ClosedLoop::new(config, seed, initial_weights, x0)?))
    }

    /// The whole evolving state (configuration, step, plant state, weights, noise generator,
    /// totals, divergence) as bytes; [`Simulation::from_snapshot`] continues bit-identically.
    pub fn to_snapshot(&self) -> Vec<u8> {
        on_loop!(self, s => s.to_snapshot())
    }

    /// A run restored from [`Simulation::to_snapshot`] bytes. The bytes are checked (format,
    /// version, configuration, sizes, finiteness, step range) before anything is built.
    pub fn from_snapshot(bytes: &[u8]) -> Result<Self> {
        let restore = || -> Result<Self> {
            let snapshot = snapshot::decode(bytes)?;
            Ok(build_loop!(snapshot.config.plant, ClosedLoop::restore(snapshot)?))
        };
        restore().map_err(crate::error::EngineError::into_bad_snapshot)
    }

    /// The configuration of this run.
    pub fn config(&self) -> &Config {
        on_loop!(self, s => s.config())
    }

    /// The plant's dimension `n`.
    pub fn dimension(&self) -> usize {
        on_loop!(self, s => s.dimension())
    }

    /// Number of parameters `p`.
    pub fn parameter_count(&self) -> usize {
        on_loop!(self, s => s.parameter_count())
    }

    /// Steps committed so far (`k` of the next step).
    pub fn step_index(&self) -> usize {
        on_loop!(self, s => s.step_index())
    }

    /// Steps of the whole run.
    pub fn total_steps(&self) -> usize {
        on_loop!(self, s => s.total_steps())
    }

    /// Current time `t_k = k dt` (s).
    pub fn time(&self) -> f64 {
        on_loop!(self, s => s.time())
    }

    /// Current plant state `x`.
    pub fn state(&self) -> &[f64] {
        on_loop!(self, s => s.state())
    }

    /// The state the controller measures, `x + n` under sensor noise, into `out` (length `n`).
    pub fn measured_state_into(&self, out: &mut [f64]) {
        on_loop!(self, s => s.measured_state_into(out))
    }

    /// An estimate of the memory one run of `config` holds (its weight vectors, network
    /// buffers and snapshot), for up-front checks of large batches.
    pub fn estimated_bytes(config: &Config) -> f64 {
        let p = config.parameter_count() as f64;
        let neurons = (config.network.hidden_layers * config.network.width + 2 * config.dimension()) as f64;
        8.0 * (5.0 * p + 4.0 * neurons) + 4096.0
    }

    /// The scenario ingredients' state (disturbance, changing parameter, reference factors).
    pub fn scenario(&self) -> &crate::scenario::Scenario {
        on_loop!(self, s => s.scenario())
    }

    /// The desired state `x_d` at the current step, written into `out` (length `n`).
    pub fn desired_state_into(&self, out: &mut [f64]) {
        on_loop!(self, s => s.desired_state_into(out))
    }

    /// The desired state `x_d` at the current step.
    pub fn desired_state(&self) -> Vec<f64> {
        let mut out = vec![0.0; self.dimension()];
        self.desired_state_into(&mut out);
        out
    }

    /// Current weights (canonical layout).
    pub fn weights(&self) -> &[f64] {
        on_loop!(self, s => s.weights())
    }

    /// `|theta|`.
    pub fn weight_norm(&self) -> f64 {
        on_loop!(self, s => s.weight_norm())
    }

    /// Set once the run has diverged.
    pub fn divergence(&self) -> Option<Divergence> {
        on_loop!(self, s => s.divergence())
    }

    /// Whether every step of the run has been taken.
    pub fn is_finished(&self) -> bool {
        on_loop!(self, s => s.is_finished())
    }

    /// Sums over every committed step so far.
    pub fn totals(&self) -> &Totals {
        on_loop!(self, s => s.totals())
    }

    /// The weights `off_rms` is evaluated with: those after `off_trajectory_after_update`
    /// updates when configured and reached, else the current ones.
    pub fn off_trajectory_weights(&self) -> &[f64] {
        on_loop!(self, s => s.off_trajectory_weights())
    }

    /// `sqrt(mean_i |f(z_i) - Phi(z_i, w)|^2)` over the points (`m x n`, row-major) with the
    /// weights `w` of [`Simulation::off_trajectory_weights`].
    pub fn off_trajectory_rms(&mut self, points: &[f64]) -> Result<f64> {
        on_loop!(self, s => s.off_trajectory_rms(points))
    }

    /// Checks whether the run can take another step.
    pub fn check_can_advance(&self) -> Result<()> {
        on_loop!(self, s => s.check_can_advance())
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
        self.advance_interruptible(steps, action, increments, observer, &NEVER)
    }

    /// [`Simulation::advance`] that stops early, with [`crate::EngineError::Interrupted`], when
    /// `interrupt` is set (it is looked at every few thousand steps). The steps taken before
    /// the stop are committed and counted in the totals.
    pub fn advance_interruptible<O: StepObserver>(
        &mut self,
        steps: usize,
        action: &Action,
        increments: Option<&[f64]>,
        observer: &mut O,
        interrupt: &AtomicBool,
    ) -> Result<Interval> {
        on_loop!(self, s => s.advance(steps, action, increments, observer, interrupt))
    }
}
