//! One steppable run (`Simulation`, the single environment's engine) and its running `Totals`.

use crate::certificate::law_from;
use crate::config::PyConfig;
use crate::errors::{OrPyErr, ShapeError};
use crate::interrupts::interruptible;
use crate::records::record;
use crate::report::{PyIntervalReport, ReportRow};
use crate::run::{divergence, PyDivergence};
use lylatherm_core::certificate::Certifier;
use lylatherm_core::report::Totals;
use lylatherm_core::{Action, InitialWeights, Shield, Simulation};
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyTuple};
use std::sync::atomic::AtomicBool;

record! {
    /// Sums over every committed step of a run so far.
    struct PyTotals(Totals) as "Totals";
    fields {
        /// Steps committed.
        steps: "int" = |t, py| t.steps;
        /// sum_k |e_k|^2.
        sum_e_sq: "float" = |t, py| t.sum_e_sq;
        /// sum_k |f(x_k) - Phi(x_k, theta_k)|^2.
        sum_f_sq: "float" = |t, py| t.sum_f_sq;
        /// sum_k |u_k|^2.
        sum_u_sq: "float" = |t, py| t.sum_u_sq;
        /// sum_k |u_k - u_(k-1)|^2.
        sum_du_sq: "float" = |t, py| t.sum_du_sq;
        /// sum_k T_k.
        sum_temperature: "float" = |t, py| t.sum_temperature;
        /// max_k T_k.
        max_temperature: "float" = |t, py| t.max_temperature;
        /// max_k c_k.
        max_law_coefficient: "float" = |t, py| t.max_law_coefficient;
        /// Steps in which a projection acted.
        projected_steps: "int" = |t, py| t.projected_steps;
        /// Steps the adaptive step split into sub-steps.
        split_steps: "int" = |t, py| t.split_steps;
        /// Sub-steps taken by the split steps.
        substeps: "int" = |t, py| t.substeps;
        /// Post-step clamps.
        clamps: "int" = |t, py| t.clamps;
        /// max_k |theta_k|.
        max_theta_norm: "float" = |t, py| t.max_theta_norm;
        /// max_k |e_k| (the true error).
        max_e_norm: "float" = |t, py| t.max_e_norm;
        /// max_k |f - Phi|.
        max_f_norm: "float" = |t, py| t.max_f_norm;
        /// |e| at the last committed step.
        last_e_norm: "float" = |t, py| t.last_e_norm;
        /// |f - Phi| at the last committed step.
        last_f_norm: "float" = |t, py| t.last_f_norm;
        /// sqrt(mean |e|^2) over the committed steps.
        rms_e: "float" = |t, py| t.rms_e();
        /// sqrt(mean |f - Phi|^2) over the committed steps.
        rms_f: "float" = |t, py| t.rms_f();
    }
    methods {}
}

/// Calls of at least this much work, in inner steps times `p + 1` (50,000 steps of the paper's
/// network, about 0.15 s of S2), can be stopped by Ctrl-C; smaller ones return within that
/// time anyway and skip the watcher's thread. Counting work, not steps, makes a wide network's
/// step (4 s at 725,705 parameters) interruptible too.
pub const INTERRUPTIBLE_WORK: usize = 50_000 * 1000;

/// Whether `steps` inner steps of runs with `p` parameters (`runs` of them) take the
/// interruptible path.
pub fn is_interruptible(steps: usize, p: usize, runs: usize) -> bool {
    steps.saturating_mul(p + 1).saturating_mul(runs) >= INTERRUPTIBLE_WORK
}

/// Parses a shield name.
pub fn shield_from(name: &str) -> PyResult<Shield> {
    Shield::from_name(name).or_py()
}

/// Initial weights from an optional array.
pub fn initial_weights(weights: Option<PyReadonlyArray1<'_, f64>>) -> PyResult<InitialWeights> {
    Ok(match weights {
        Some(w) => InitialWeights::Explicit(w.as_slice()?.to_vec()),
        None => InitialWeights::Kaiming,
    })
}

/// A steppable closed-loop run (the single environment's engine).
#[pyclass(module = "lylatherm_env._core", name = "Simulation")]
#[derive(Clone)]
pub struct PySimulation {
    pub inner: Simulation,
    /// The certificate of its configuration, prepared once (the shield's, every interval).
    certifier: Certifier,
}

impl PySimulation {
    /// The Python object of `inner`.
    pub fn of(inner: Simulation) -> Self {
        let certifier = Certifier::of(inner.config());
        Self { inner, certifier }
    }
}

#[pymethods]
impl PySimulation {
    /// A run of `config` from `seed`, with Kaiming or explicit initial weights, and the
    /// configured (or drawn) initial state or an explicit `x0`.
    #[new]
    #[pyo3(signature = (config, seed, initial_weights = None, x0 = None))]
    fn new(
        config: &PyConfig,
        seed: u64,
        initial_weights: Option<PyReadonlyArray1<'_, f64>>,
        x0: Option<PyReadonlyArray1<'_, f64>>,
    ) -> PyResult<Self> {
        let weights = self::initial_weights(initial_weights)?;
        let x0 = x0.as_ref().map(|a| a.as_slice()).transpose()?;
        Ok(Self::of(Simulation::with_initial_state(config.inner.clone(), seed, weights, x0).or_py()?))
    }

    /// One interval: the shield ("clip", "report" or "off") turns the requested action
    /// (`k_t`, `law`) into the applied one, and the run advances up to `steps` inner steps
    /// holding it (GIL released). `increments` (steps, p) replace the generator's draws.
    /// Everything is checked first; on error nothing has changed.
    #[pyo3(signature = (steps, k_t, law, shield = "clip", increments = None))]
    fn advance(
        &mut self,
        py: Python<'_>,
        steps: usize,
        k_t: f64,
        law: (f64, f64, f64, f64),
        shield: &str,
        increments: Option<PyReadonlyArray2<'_, f64>>,
    ) -> PyResult<PyIntervalReport> {
        let shield = shield_from(shield)?;
        let requested = Action { k_t, law: law_from(law) };
        let increments = increments.as_ref().map(|a| a.as_slice()).transpose()?;
        let (simulation, certifier) = (&mut self.inner, &self.certifier);
        let report = if is_interruptible(steps, simulation.parameter_count(), 1) {
            interruptible(py, |interrupt| {
                shield.advance(simulation, certifier, steps, &requested, increments, interrupt)
            })?
        } else {
            py.detach(|| shield.advance(simulation, certifier, steps, &requested, increments, &AtomicBool::new(false)))
        }
        .or_py()?;
        let run = &self.inner;
        let mut x_measured = vec![0.0; run.dimension()];
        run.measured_state_into(&mut x_measured);
        Ok(PyIntervalReport {
            row: ReportRow::new(report, run),
            x: run.state().to_vec(),
            x_d: run.desired_state(),
            x_measured,
        })
    }

    /// Current time (s).
    #[getter]
    fn time(&self) -> f64 {
        self.inner.time()
    }

    /// Steps committed so far.
    #[getter]
    fn step_index(&self) -> usize {
        self.inner.step_index()
    }

    /// Steps of the whole run.
    #[getter]
    fn total_steps(&self) -> usize {
        self.inner.total_steps()
    }

    /// Number of parameters p.
    #[getter]
    fn parameter_count(&self) -> usize {
        self.inner.parameter_count()
    }

    /// The plant's dimension n.
    #[getter]
    fn dimension(&self) -> usize {
        self.inner.dimension()
    }

    /// Plant state x (n,).
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.state().to_vec().into_pyarray(py)
    }

    /// The state the controller measures (x + n under sensor noise, else x) (n,).
    #[getter]
    fn measured_state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let mut out = vec![0.0; self.inner.dimension()];
        self.inner.measured_state_into(&mut out);
        out.into_pyarray(py)
    }

    /// Desired state x_d at the current step (n,).
    #[getter]
    fn desired_state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.desired_state().into_pyarray(py)
    }

    /// Current weights, canonical layout (p,).
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.weights().to_vec().into_pyarray(py)
    }

    /// |theta|.
    #[getter]
    fn weight_norm(&self) -> f64 {
        self.inner.weight_norm()
    }

    /// When and why the run diverged, or None.
    #[getter]
    fn divergence(&self) -> Option<PyDivergence> {
        divergence(self.inner.divergence())
    }

    /// Whether every step of the run has been taken.
    #[getter]
    fn finished(&self) -> bool {
        self.inner.is_finished()
    }

    /// The run's configuration.
    #[getter]
    fn config(&self) -> PyConfig {
        PyConfig { inner: self.inner.config().clone() }
    }

    /// Sums over every step so far.
    fn totals(&self) -> PyTotals {
        PyTotals { inner: *self.inner.totals() }
    }

    /// Off-trajectory RMS of |f - Phi| over `points` (m, n).
    fn off_trajectory_rms(&mut self, points: PyReadonlyArray2<'_, f64>) -> PyResult<f64> {
        let n = self.inner.dimension();
        if points.shape()[1] != n {
            return Err(ShapeError::new_err(format!("points has shape {:?}, expected [m, {n}]", points.shape())));
        }
        self.inner.off_trajectory_rms(points.as_slice()?).or_py()
    }

    /// The largest admissible kT for `law` under this run's configuration.
    fn admissible_k_t(&self, law: (f64, f64, f64, f64)) -> PyResult<f64> {
        let law = law_from(law);
        law.validate().or_py()?;
        Ok(self.certifier.admissible_k_t(&law))
    }

    /// An independent copy that continues bit-identically (generator state included).
    fn copy(&self) -> Self {
        self.clone()
    }

    fn __copy__(&self) -> Self {
        self.clone()
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Self {
        self.clone()
    }

    /// The whole run as bytes (configuration, state, weights, generator, totals);
    /// `simulation_from_snapshot` continues it bit-identically.
    fn to_snapshot<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.inner.to_snapshot())
    }

    /// Pickle support: the snapshot bytes.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let restore = py.import("lylatherm_env._core")?.getattr("simulation_from_snapshot")?;
        Ok((restore, PyTuple::new(py, [self.to_snapshot(py)])?))
    }
}

/// A `Simulation` from `Loop.to_snapshot()` bytes (checked before anything is built).
#[pyfunction]
pub fn simulation_from_snapshot(snapshot: &[u8]) -> PyResult<PySimulation> {
    Ok(PySimulation::of(Simulation::from_snapshot(snapshot).or_py()?))
}

/// Adds `Simulation`, `Totals`, `IntervalReport` and `simulation_from_snapshot` to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PySimulation>()?;
    m.add_class::<PyTotals>()?;
    m.add_class::<crate::report::PyIntervalReport>()?;
    m.add_function(wrap_pyfunction!(simulation_from_snapshot, m)?)?;
    Ok(())
}
