//! Whole runs: a typed `RunRequest`, `run` and `run_many` (GIL released), and the typed
//! `RunResult`, `Trajectories` and `Divergence` they return.

use crate::config::PyConfig;
use crate::conversions::rows;
use crate::errors::{OrPyErr, ShapeError, SnapshotError};
use crate::interrupts::interruptible;
use crate::records::record;
use lylatherm_core::run::{Recording, RunResult};
use lylatherm_core::{Config, Divergence, InitialWeights, RunSpec};
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyTuple};
use std::sync::Arc;

record! {
    /// When and why a run diverged: the step that would have produced a bad value was not
    /// committed.
    struct PyDivergence(Divergence) as "Divergence";
    fields {
        /// Index k of the step that failed.
        step: "int" = |d, py| d.step;
        /// Its time t_k = k dt (s).
        time: "float" = |d, py| d.time;
        /// "state_not_finite", "state_out_of_bound", "weights_not_finite" or "output_not_finite".
        reason: "str" = |d, py| d.reason.name();
    }
    methods {}
}

/// A divergence as its Python record (None when the run did not diverge).
pub fn divergence(d: Option<Divergence>) -> Option<PyDivergence> {
    d.map(|inner| PyDivergence { inner })
}

record! {
    /// Recorded values at the start of every `stride`-th step (rows are time, columns the
    /// plant's coordinates).
    struct PyTrajectories(Recording) as "Trajectories";
    fields {
        /// Recording stride in inner steps.
        stride: "int" = |r, py| r.stride;
        /// Time t_k (s), shape (m,).
        t: "npt.NDArray[np.float64]" = |r, py| r.time.clone().into_pyarray(py);
        /// Plant state x, (m, n).
        x: "npt.NDArray[np.float64]" = |r, py| rows(py, r.x.clone(), r.dimension)?;
        /// Desired state x_d, (m, n).
        x_d: "npt.NDArray[np.float64]" = |r, py| rows(py, r.x_desired.clone(), r.dimension)?;
        /// Tracking error e = x - x_d, (m, n).
        e: "npt.NDArray[np.float64]" = |r, py| rows(py, r.e.clone(), r.dimension)?;
        /// Control input u, (m, n).
        u: "npt.NDArray[np.float64]" = |r, py| rows(py, r.u.clone(), r.dimension)?;
        /// Temperature T = e^T mu, (m,).
        T: "npt.NDArray[np.float64]" = |r, py| r.temperature.clone().into_pyarray(py);
        /// |theta|, (m,).
        theta_norm: "npt.NDArray[np.float64]" = |r, py| r.theta_norm.clone().into_pyarray(py);
        /// |f(x) - Phi(x, theta)|, (m,).
        f_error: "npt.NDArray[np.float64]" = |r, py| r.approximation_error.clone().into_pyarray(py);
    }
    methods {}
}

/// A run's result together with the configuration it ran.
#[derive(Clone, serde::Serialize, serde::Deserialize)]
pub struct ResultWithConfig {
    result: RunResult,
    config: Config,
}

record! {
    /// The metrics of one whole run (`docs/model.md`, section 4), its weights and, when a
    /// recording stride was given, its trajectories.
    struct PyRunResult(ResultWithConfig) as "RunResult";
    fields {
        /// sqrt(mean_k |e_k|^2) over the committed steps (NaN when no step was committed).
        rms_e: "float" = |r, py| r.result.metrics.rms_e;
        /// sqrt(mean_k |f(x_k) - Phi(x_k, theta_k)|^2).
        rms_f: "float" = |r, py| r.result.metrics.rms_f;
        /// |e| at the last committed step.
        final_e: "float" = |r, py| r.result.metrics.final_e;
        /// |f - Phi| at the last committed step.
        final_f: "float" = |r, py| r.result.metrics.final_f;
        /// Off-trajectory RMS of |f - Phi| over the fixed (or given) points.
        off_rms: "float" = |r, py| r.result.metrics.off_rms;
        /// Post-step clamps onto |theta|^2 = theta_bar^2 + eps.
        clamps: "int" = |r, py| r.result.metrics.clamps;
        /// Steps in which a projection acted.
        projected_steps: "int" = |r, py| r.result.metrics.projected_steps;
        /// Steps the adaptive step split into sub-steps (adaptive_substeps > 0).
        split_steps: "int" = |r, py| r.result.metrics.split_steps;
        /// Sub-steps taken by the split steps.
        substeps: "int" = |r, py| r.result.metrics.substeps;
        /// max |theta| over the run.
        max_theta_norm: "float" = |r, py| r.result.metrics.max_theta_norm;
        /// max T over the run.
        max_temperature: "float" = |r, py| r.result.metrics.max_temperature;
        /// Steps committed (fewer than the run's count when it diverged).
        steps: "int" = |r, py| r.result.metrics.steps;
        /// Whether the run diverged.
        diverged: "bool" = |r, py| r.result.metrics.divergence.is_some();
        /// Whether the approximation blew up without the state diverging: rms_f above 100 times the a-priori bound of |f| inside the state bound (the weights wound up).
        approximation_blown_up: "bool" = |r, py| r.result.metrics.divergence.is_none() && lylatherm_core::certificate::approximation_blown_up(&r.config, r.result.metrics.rms_f);
        /// When and why the run diverged, or None.
        divergence: "Divergence | None" = |r, py| divergence(r.result.metrics.divergence);
        /// Initial weights, canonical layout, (p,).
        initial_weights: "npt.NDArray[np.float64]" = |r, py| r.result.initial_weights.clone().into_pyarray(py);
        /// Weights after the last committed step, canonical layout, (p,).
        final_weights: "npt.NDArray[np.float64]" = |r, py| r.result.final_weights.clone().into_pyarray(py);
        /// The configuration the run used.
        config: "Config" = |r, py| PyConfig { inner: r.config.clone() };
        /// Recorded trajectories when a recording stride was given, else None.
        trajectories: "Trajectories | None" = |r, py| r.result.recording.clone().map(|inner| PyTrajectories { inner });
    }
    methods {
        /// Pickle support: the result as bytes.
        fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
            let restore = py.import("lylatherm_env._core")?.getattr("run_result_from_bytes")?;
            let bytes = postcard::to_allocvec(&self.inner).expect("serialising plain data into a Vec cannot fail");
            Ok((restore, PyTuple::new(py, [PyBytes::new(py, &bytes)])?))
        }
    }
}

/// A `RunResult` from its pickled bytes.
#[pyfunction]
pub fn run_result_from_bytes(data: &[u8]) -> PyResult<PyRunResult> {
    let inner: ResultWithConfig =
        postcard::from_bytes(data).map_err(|e| SnapshotError::new_err(format!("not a pickled RunResult ({e})")))?;
    Ok(PyRunResult { inner })
}

/// One whole run, fully described and validated: what `run` and `run_many` take.
#[pyclass(module = "lylatherm_env._core", name = "RunRequest", frozen)]
pub struct PyRunRequest {
    spec: RunSpec,
}

#[pymethods]
impl PyRunRequest {
    /// A run of `config` from `seed`; `initial_weights` (p,), `increments` (steps, p),
    /// `off_trajectory_points` (m, n) and `record_stride` are optional. Everything is checked
    /// here, before any run starts.
    #[new]
    #[pyo3(signature = (config, seed = 0, initial_weights = None, increments = None, off_trajectory_points = None, record_stride = None, memory_limit = None))]
    fn new(
        config: &PyConfig,
        seed: u64,
        initial_weights: Option<PyReadonlyArray1<'_, f64>>,
        increments: Option<PyReadonlyArray2<'_, f64>>,
        off_trajectory_points: Option<PyReadonlyArray2<'_, f64>>,
        record_stride: Option<usize>,
        memory_limit: Option<usize>,
    ) -> PyResult<Self> {
        let config = config.inner.clone();
        let initial_weights = match &initial_weights {
            Some(w) => InitialWeights::Explicit(w.as_slice()?.to_vec()),
            None => InitialWeights::Kaiming,
        };
        let increments = match &increments {
            Some(dw) => {
                let (steps, p) = (config.steps(), config.parameter_count());
                if dw.shape() != [steps, p] {
                    return Err(ShapeError::new_err(format!(
                        "increments has shape {:?}, expected [{steps}, {p}] (steps x p)",
                        dw.shape()
                    )));
                }
                Some(Arc::<[f64]>::from(dw.as_slice()?))
            }
            None => None,
        };
        let off_trajectory_points = match &off_trajectory_points {
            Some(z) => {
                let n = config.dimension();
                if z.shape().len() != 2 || z.shape()[1] != n || z.shape()[0] == 0 {
                    return Err(ShapeError::new_err(format!(
                        "off_trajectory_points has shape {:?}, expected [m, {n}]",
                        z.shape()
                    )));
                }
                Some(Arc::<[f64]>::from(z.as_slice()?))
            }
            None => None,
        };
        let memory_limit = memory_limit.unwrap_or(lylatherm_core::error::DEFAULT_MEMORY_LIMIT);
        let spec =
            RunSpec { config, seed, initial_weights, increments, off_trajectory_points, record_stride, memory_limit };
        lylatherm_core::run::validate(&spec).or_py()?;
        Ok(Self { spec })
    }

    /// The run's configuration.
    #[getter]
    fn config(&self) -> PyConfig {
        PyConfig { inner: self.spec.config.clone() }
    }

    /// The run's seed.
    #[getter]
    fn seed(&self) -> u64 {
        self.spec.seed
    }
}

fn result(config: &Config, r: RunResult) -> PyRunResult {
    PyRunResult { inner: ResultWithConfig { result: r, config: config.clone() } }
}

/// Runs one whole run (GIL released; Ctrl-C stops it).
#[pyfunction]
pub fn run(py: Python<'_>, request: &PyRunRequest) -> PyResult<PyRunResult> {
    let spec = &request.spec;
    let r = interruptible(py, |interrupt| lylatherm_core::run::run_interruptible(spec, interrupt))?.or_py()?;
    Ok(result(&spec.config, r))
}

/// Runs many independent runs on `threads` threads (0: one per core), GIL released, Ctrl-C
/// stopping them. Results come back in the order of `requests`, bit-identical to running them
/// one by one.
#[pyfunction]
#[pyo3(signature = (requests, threads = 0))]
pub fn run_many(py: Python<'_>, requests: Vec<PyRef<'_, PyRunRequest>>, threads: usize) -> PyResult<Vec<PyRunResult>> {
    let specs: Vec<RunSpec> = requests.iter().map(|r| r.spec.clone()).collect();
    let results =
        interruptible(py, |interrupt| lylatherm_core::run::run_batch_interruptible(&specs, threads, interrupt))?;
    specs.iter().zip(results).map(|(spec, r)| Ok(result(&spec.config, r.or_py()?))).collect()
}

/// The fixed off-trajectory points of a configuration, `90 x n`.
#[pyfunction]
pub fn off_trajectory_points<'py>(py: Python<'py>, config: &PyConfig) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    rows(py, lylatherm_core::run::default_off_trajectory_points(&config.inner), config.inner.dimension())
}

/// The published initial weights in PyTorch's order (995,) (the crate's shipped copy).
#[pyfunction]
pub fn published_initial_weights_torch<'py>(py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
    lylatherm_core::published::initial_weights_torch_layout().into_pyarray(py)
}

/// The network of `config`, or of the published-code preset when `None`.
fn network_of(config: Option<&PyConfig>) -> PyResult<lylatherm_core::Network> {
    let shape = config.map_or_else(|| Config::published_code().network_shape(), |c| c.inner.network_shape());
    lylatherm_core::Network::new(shape).or_py()
}

/// PyTorch-ordered weights to the canonical layout of `config`'s network (default: the
/// published-code preset's).
#[pyfunction]
#[pyo3(signature = (weights, config = None))]
pub fn torch_to_canonical<'py>(
    py: Python<'py>,
    weights: PyReadonlyArray1<'py, f64>,
    config: Option<&PyConfig>,
) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
    Ok(network_of(config)?.from_torch_layout(weights.as_slice()?).or_py()?.into_pyarray(py))
}

/// Canonical weights to PyTorch's order for `config`'s network (default: the published-code
/// preset's).
#[pyfunction]
#[pyo3(signature = (weights, config = None))]
pub fn canonical_to_torch<'py>(
    py: Python<'py>,
    weights: PyReadonlyArray1<'py, f64>,
    config: Option<&PyConfig>,
) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
    Ok(network_of(config)?.to_torch_layout(weights.as_slice()?).or_py()?.into_pyarray(py))
}

/// Adds the classes and functions above to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyDivergence>()?;
    m.add_class::<PyTrajectories>()?;
    m.add_class::<PyRunResult>()?;
    m.add_class::<PyRunRequest>()?;
    m.add_function(wrap_pyfunction!(run_result_from_bytes, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(run_many, m)?)?;
    m.add_function(wrap_pyfunction!(off_trajectory_points, m)?)?;
    m.add_function(wrap_pyfunction!(published_initial_weights_torch, m)?)?;
    m.add_function(wrap_pyfunction!(torch_to_canonical, m)?)?;
    m.add_function(wrap_pyfunction!(canonical_to_torch, m)?)?;
    Ok(())
}
