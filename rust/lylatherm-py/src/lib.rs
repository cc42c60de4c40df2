//! The thin PyO3 binding of `lylatherm-core`: conversions between Python values and the core's
//! types, the mapping of `EngineError` to Python exceptions, and GIL release around every call
//! that steps the loop. No simulation logic lives here.

use lylatherm_core::certificate::{admissible_k_t, certify_with_bound, step_margin_at};
use lylatherm_core::run::{default_off_trajectory_points, RunResult};
use lylatherm_core::simulation::{Divergence, Interval, Totals};
use lylatherm_core::{
    Action, Activation, Config, EngineError, Feedforward, InitialWeights, Network, Preset, ProjectionKind, RunSpec,
    Simulation, SimulationBatch, TemperatureLaw,
};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyTuple};
use std::sync::Arc;

pyo3::create_exception!(_core, LyLAThermError, PyValueError, "Root of every error the engine raises (a ValueError).");
pyo3::create_exception!(_core, OutOfRangeError, LyLAThermError, "A value is NaN, infinite, or outside its allowed range.");
pyo3::create_exception!(_core, ShapeError, LyLAThermError, "An array has the wrong length or shape.");
pyo3::create_exception!(_core, UnknownNameError, LyLAThermError, "An unknown preset, case, option or field name.");
pyo3::create_exception!(_core, RunFinishedError, LyLAThermError, "The run has diverged or reached t_f; reset it.");

/// The one place where engine errors become Python exceptions.
struct Error(EngineError);

impl From<EngineError> for Error {
    fn from(e: EngineError) -> Self {
        Self(e)
    }
}

impl From<Error> for PyErr {
    fn from(Error(e): Error) -> PyErr {
        let message = e.to_string();
        match e {
            EngineError::OutOfRange { .. }
            | EngineError::CountOutOfRange { .. }
            | EngineError::NotFinite { .. }
            | EngineError::WeightsOutsideBall { .. } => OutOfRangeError::new_err(message),
            EngineError::WrongLength { .. } => ShapeError::new_err(message),
            EngineError::UnknownName { .. } => UnknownNameError::new_err(message),
            EngineError::BadSnapshot { .. } => OutOfRangeError::new_err(message),
            EngineError::RunFinished { .. } => RunFinishedError::new_err(message),
        }
    }
}


fn unknown_key(key: &str) -> PyErr {
    UnknownNameError::new_err(format!(
        "unknown configuration field {key:?}: allowed {}",
        CONFIG_FIELDS.join(", ")
    ))
}

/// Every override key `config_from` accepts.
const CONFIG_FIELDS: &[&str] = &[
    "k_e", "gamma", "sigma", "theta_bar", "eps_rel", "dt", "t_f", "k_t", "c0", "cx", "ctheta", "ce",
    "activation", "hidden_layers", "width", "feedforward", "ito_compensation", "adaptation_gradient",
    "mu_gradient_scale", "projection", "post_step_clamp", "published_step_count",
    "off_trajectory_after_update", "off_trajectory_box", "state_bound", "x0", "certificate_rate",
];

fn field<'py, T: FromPyObjectOwned<'py>>(value: &Bound<'py, PyAny>, key: &'static str) -> PyResult<T> {
    value.extract::<T>().map_err(|_| {
        OutOfRangeError::new_err(format!("{key} has the wrong type: got {}", value.get_type().name().map(|n| n.to_string()).unwrap_or_default()))
    })
}

use pyo3::conversion::FromPyObjectOwned;

/// A validated `Config` from a preset name and a dict of overrides.
fn config_from(preset: &str, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Config> {
    let mut c = Config::preset(Preset::from_name(preset).map_err(Error)?);
    if let Some(overrides) = overrides {
        for (key, value) in overrides.iter() {
            let key: String = key.extract()?;
            match key.as_str() {
                "k_e" => c.k_e = field(&value, "k_e")?,
                "gamma" => c.gamma = field(&value, "gamma")?,
                "sigma" => c.sigma = field(&value, "sigma")?,
                "theta_bar" => c.theta_bar = field(&value, "theta_bar")?,
                "eps_rel" => c.eps_rel = field(&value, "eps_rel")?,
                "dt" => c.dt = field(&value, "dt")?,
                "t_f" => c.t_f = field(&value, "t_f")?,
                "k_t" => c.action.k_t = field(&value, "k_t")?,
                "c0" => c.action.law.c0 = field(&value, "c0")?,
                "cx" => c.action.law.cx = field(&value, "cx")?,
                "ctheta" => c.action.law.ctheta = field(&value, "ctheta")?,
                "ce" => c.action.law.ce = field(&value, "ce")?,
                "activation" => c.network.activation = Activation::from_name(&field::<String>(&value, "activation")?).map_err(Error)?,
                "hidden_layers" => c.network.hidden_layers = field(&value, "hidden_layers")?,
                "width" => c.network.width = field(&value, "width")?,
                "feedforward" => c.feedforward = Feedforward::from_name(&field::<String>(&value, "feedforward")?).map_err(Error)?,
                "ito_compensation" => c.ito_compensation = field(&value, "ito_compensation")?,
                "adaptation_gradient" => c.adaptation_gradient = field(&value, "adaptation_gradient")?,
                "mu_gradient_scale" => c.mu_gradient_scale = field(&value, "mu_gradient_scale")?,
                "projection" => c.projection = ProjectionKind::from_name(&field::<String>(&value, "projection")?).map_err(Error)?,
                "post_step_clamp" => c.post_step_clamp = field(&value, "post_step_clamp")?,
                "published_step_count" => c.published_step_count = field(&value, "published_step_count")?,
                "off_trajectory_after_update" => c.off_trajectory_after_update = field(&value, "off_trajectory_after_update")?,
                "off_trajectory_box" => c.off_trajectory_box = field(&value, "off_trajectory_box")?,
                "state_bound" => c.state_bound = field(&value, "state_bound")?,
                "x0" => c.x0 = field(&value, "x0")?,
                "certificate_rate" => c.certificate_rate = field(&value, "certificate_rate")?,
                other => return Err(unknown_key(other)),
            }
        }
    }
    c.validate().map_err(Error)?;
    Ok(c)
}

fn config_dict<'py>(py: Python<'py>, c: &Config) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("k_e", c.k_e)?;
    d.set_item("gamma", c.gamma)?;
    d.set_item("sigma", c.sigma)?;
    d.set_item("theta_bar", c.theta_bar)?;
    d.set_item("eps_rel", c.eps_rel)?;
    d.set_item("dt", c.dt)?;
    d.set_item("t_f", c.t_f)?;
    d.set_item("k_t", c.action.k_t)?;
    d.set_item("c0", c.action.law.c0)?;
    d.set_item("cx", c.action.law.cx)?;
    d.set_item("ctheta", c.action.law.ctheta)?;
    d.set_item("ce", c.action.law.ce)?;
    d.set_item("activation", c.network.activation.name())?;
    d.set_item("hidden_layers", c.network.hidden_layers)?;
    d.set_item("width", c.network.width)?;
    d.set_item("feedforward", c.feedforward.name())?;
    d.set_item("ito_compensation", c.ito_compensation)?;
    d.set_item("adaptation_gradient", c.adaptation_gradient)?;
    d.set_item("mu_gradient_scale", c.mu_gradient_scale)?;
    d.set_item("projection", c.projection.name())?;
    d.set_item("post_step_clamp", c.post_step_clamp)?;
    d.set_item("published_step_count", c.published_step_count)?;
    d.set_item("off_trajectory_after_update", c.off_trajectory_after_update)?;
    d.set_item("off_trajectory_box", c.off_trajectory_box)?;
    d.set_item("state_bound", c.state_bound)?;
    d.set_item("x0", c.x0.to_vec())?;
    d.set_item("certificate_rate", c.certificate_rate)?;
    d.set_item("steps", c.steps())?;
    d.set_item("parameter_count", c.parameter_count())?;
    Ok(d)
}

fn action_from(k_t: f64, law: (f64, f64, f64, f64)) -> Action {
    Action { k_t, law: TemperatureLaw { c0: law.0, cx: law.1, ctheta: law.2, ce: law.3 } }
}

fn divergence_dict<'py>(py: Python<'py>, d: &Option<Divergence>) -> PyResult<Option<Bound<'py, PyDict>>> {
    match d {
        None => Ok(None),
        Some(d) => {
            let out = PyDict::new(py);
            out.set_item("step", d.step)?;
            out.set_item("time", d.time)?;
            out.set_item("reason", d.reason.name())?;
            Ok(Some(out))
        }
    }
}

fn totals_dict<'py>(py: Python<'py>, t: &Totals) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("steps", t.steps)?;
    d.set_item("sum_e_sq", t.sum_e_sq)?;
    d.set_item("sum_f_sq", t.sum_f_sq)?;
    d.set_item("sum_temperature", t.sum_temperature)?;
    d.set_item("max_temperature", t.max_temperature)?;
    d.set_item("max_law_coefficient", t.max_law_coefficient)?;
    d.set_item("projected_steps", t.projected_steps)?;
    d.set_item("clamps", t.clamps)?;
    d.set_item("max_theta_norm", t.max_theta_norm)?;
    d.set_item("last_e_norm", t.last_e_norm)?;
    d.set_item("last_f_norm", t.last_f_norm)?;
    Ok(d)
}

fn rows<'py>(py: Python<'py>, flat: Vec<f64>, cols: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let m = flat.len() / cols;
    flat.into_pyarray(py).reshape([m, cols])
}

fn result_dict<'py>(py: Python<'py>, r: RunResult) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let m = r.metrics;
    d.set_item("rms_e", m.rms_e)?;
    d.set_item("rms_f", m.rms_f)?;
    d.set_item("final_e", m.final_e)?;
    d.set_item("final_f", m.final_f)?;
    d.set_item("off_rms", m.off_rms)?;
    d.set_item("clamps", m.clamps)?;
    d.set_item("projected_steps", m.projected_steps)?;
    d.set_item("max_theta_norm", m.max_theta_norm)?;
    d.set_item("max_temperature", m.max_temperature)?;
    d.set_item("steps", m.steps)?;
    d.set_item("divergence", divergence_dict(py, &m.divergence)?)?;
    d.set_item("final_weights", r.final_weights.into_pyarray(py))?;
    d.set_item("initial_weights", r.initial_weights.into_pyarray(py))?;
    if let Some(rec) = r.recording {
        let t = PyDict::new(py);
        t.set_item("stride", rec.stride)?;
        t.set_item("t", rec.time.into_pyarray(py))?;
        t.set_item("x", rows(py, rec.x, 5)?)?;
        t.set_item("x_d", rows(py, rec.x_desired, 5)?)?;
        t.set_item("e", rows(py, rec.e, 5)?)?;
        t.set_item("u", rows(py, rec.u, 5)?)?;
        t.set_item("T", rec.temperature.into_pyarray(py))?;
        t.set_item("theta_norm", rec.theta_norm.into_pyarray(py))?;
        t.set_item("f_error", rec.approximation_error.into_pyarray(py))?;
        d.set_item("trajectories", t)?;
    }
    Ok(d)
}

/// One whole run, fully described: the Python tuple
/// `(preset, overrides, seed, initial_weights, increments, off_trajectory_points, record_stride)`.
#[derive(FromPyObject)]
struct RunRequestTuple<'py>(
    String,
    Option<Bound<'py, PyDict>>,
    u64,
    Option<PyReadonlyArray1<'py, f64>>,
    Option<PyReadonlyArray2<'py, f64>>,
    Option<PyReadonlyArray2<'py, f64>>,
    Option<usize>,
);

/// The named form of [`RunRequestTuple`].
struct RunRequest<'py> {
    preset: String,
    overrides: Option<Bound<'py, PyDict>>,
    seed: u64,
    initial_weights: Option<PyReadonlyArray1<'py, f64>>,
    increments: Option<PyReadonlyArray2<'py, f64>>,
    off_trajectory_points: Option<PyReadonlyArray2<'py, f64>>,
    record_stride: Option<usize>,
}

impl<'py> From<RunRequestTuple<'py>> for RunRequest<'py> {
    fn from(t: RunRequestTuple<'py>) -> Self {
        Self { preset: t.0, overrides: t.1, seed: t.2, initial_weights: t.3, increments: t.4, off_trajectory_points: t.5, record_stride: t.6 }
    }
}

fn spec_from(request: &RunRequest<'_>) -> PyResult<RunSpec> {
    let config = config_from(&request.preset, request.overrides.as_ref())?;
    let initial_weights = match &request.initial_weights {
        Some(w) => InitialWeights::Explicit(w.as_slice()?.to_vec()),
        None => InitialWeights::Kaiming,
    };
    let increments = match &request.increments {
        Some(dw) => {
            let shape = dw.shape();
            let (steps, p) = (config.steps(), config.parameter_count());
            if shape != [steps, p] {
                return Err(ShapeError::new_err(format!("increments has shape {shape:?}, expected [{steps}, {p}] (steps x p)")));
            }
            Some(Arc::<[f64]>::from(dw.as_slice()?))
        }
        None => None,
    };
    let off_trajectory_points = match &request.off_trajectory_points {
        Some(z) => {
            if z.shape().len() != 2 || z.shape()[1] != 5 || z.shape()[0] == 0 {
                return Err(ShapeError::new_err(format!("off_trajectory_points has shape {:?}, expected [m, 5]", z.shape())));
            }
            Some(Arc::<[f64]>::from(z.as_slice()?))
        }
        None => None,
    };
    let spec = RunSpec { config, seed: request.seed, initial_weights, increments, off_trajectory_points, record_stride: request.record_stride };
    lylatherm_core::run::validate(&spec).map_err(Error)?;
    Ok(spec)
}

/// Runs one whole run (GIL released) and returns its metrics, weights and trajectories.
#[pyfunction]
#[pyo3(signature = (preset, overrides, seed, initial_weights=None, increments=None, off_trajectory_points=None, record_stride=None))]
fn run<'py>(
    py: Python<'py>,
    preset: String,
    overrides: Option<Bound<'py, PyDict>>,
    seed: u64,
    initial_weights: Option<PyReadonlyArray1<'py, f64>>,
    increments: Option<PyReadonlyArray2<'py, f64>>,
    off_trajectory_points: Option<PyReadonlyArray2<'py, f64>>,
    record_stride: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    let request = RunRequest { preset, overrides, seed, initial_weights, increments, off_trajectory_points, record_stride };
    let spec = spec_from(&request)?;
    let result = py.detach(|| lylatherm_core::run(&spec)).map_err(Error)?;
    result_dict(py, result)
}

/// Runs many independent runs on `threads` threads (0: one per core), GIL released. Every
/// request is validated before any run starts.
#[pyfunction]
#[pyo3(signature = (requests, threads=0))]
fn run_many<'py>(py: Python<'py>, requests: Vec<RunRequestTuple<'py>>, threads: usize) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let specs = requests.into_iter().map(|r| spec_from(&r.into())).collect::<PyResult<Vec<_>>>()?;
    let results = py.detach(|| lylatherm_core::run_batch(&specs, threads));
    results.into_iter().map(|r| result_dict(py, r.map_err(Error)?)).collect()
}

/// The configuration a preset plus overrides resolves to, as a dict (validated).
#[pyfunction]
#[pyo3(signature = (preset, overrides=None))]
fn resolve_config<'py>(py: Python<'py>, preset: &str, overrides: Option<Bound<'py, PyDict>>) -> PyResult<Bound<'py, PyDict>> {
    config_dict(py, &config_from(preset, overrides.as_ref())?)
}

/// The fixed off-trajectory points of a configuration, `90 x 5`.
#[pyfunction]
#[pyo3(signature = (preset, overrides=None))]
fn off_trajectory_points<'py>(py: Python<'py>, preset: &str, overrides: Option<Bound<'py, PyDict>>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    rows(py, default_off_trajectory_points(&config_from(preset, overrides.as_ref())?), 5)
}

/// PyTorch-ordered weights to the canonical layout.
#[pyfunction]
#[pyo3(signature = (weights, preset="published-code", overrides=None))]
fn torch_to_canonical<'py>(py: Python<'py>, weights: PyReadonlyArray1<'py, f64>, preset: &str, overrides: Option<Bound<'py, PyDict>>) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let network = Network::new(config_from(preset, overrides.as_ref())?.network).map_err(Error)?;
    Ok(network.from_torch_layout(weights.as_slice()?).map_err(Error)?.into_pyarray(py))
}

/// Canonical weights to the PyTorch order.
#[pyfunction]
#[pyo3(signature = (weights, preset="published-code", overrides=None))]
fn canonical_to_torch<'py>(py: Python<'py>, weights: PyReadonlyArray1<'py, f64>, preset: &str, overrides: Option<Bound<'py, PyDict>>) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let network = Network::new(config_from(preset, overrides.as_ref())?.network).map_err(Error)?;
    Ok(network.to_torch_layout(weights.as_slice()?).map_err(Error)?.into_pyarray(py))
}

/// The certificate of SPEC section 3 for a configuration and an action.
#[pyfunction]
#[pyo3(signature = (preset, overrides, k_t, law, x_bound=None))]
fn certify<'py>(py: Python<'py>, preset: &str, overrides: Option<Bound<'py, PyDict>>, k_t: f64, law: (f64, f64, f64, f64), x_bound: Option<f64>) -> PyResult<Bound<'py, PyDict>> {
    let config = config_from(preset, overrides.as_ref())?;
    let action = action_from(k_t, law);
    action.validate().map_err(Error)?;
    let c = certify_with_bound(&config, &action, x_bound.unwrap_or(config.state_bound));
    let d = PyDict::new(py);
    d.set_item("b0", c.b0)?;
    d.set_item("gain_margin", c.gain_margin)?;
    d.set_item("law_coefficient_bound", c.law_coefficient_bound)?;
    d.set_item("step_margin", c.step_margin)?;
    d.set_item("k_t_max_gain", c.k_t_max_gain)?;
    d.set_item("k_t_max_step", c.k_t_max_step)?;
    d.set_item("k_t_max", c.k_t_max)?;
    d.set_item("admissible", c.admissible)?;
    Ok(d)
}

/// The largest admissible `kT` for `law` under a configuration (SPEC section 3).
#[pyfunction]
#[pyo3(signature = (preset, overrides, law))]
fn admissible_k_t_for(preset: &str, overrides: Option<Bound<'_, PyDict>>, law: (f64, f64, f64, f64)) -> PyResult<f64> {
    let config = config_from(preset, overrides.as_ref())?;
    let law = action_from(0.0, law).law;
    law.validate().map_err(Error)?;
    Ok(admissible_k_t(&config, &law))
}

/// A steppable closed-loop run (the environment's engine).
#[pyclass(module = "lylatherm_env._core")]
#[derive(Clone)]
struct Loop {
    inner: Simulation,
}

fn interval_dict<'py>(py: Python<'py>, simulation: &Simulation, action: &Action, interval: &Interval) -> PyResult<Bound<'py, PyDict>> {
    let d = totals_dict(py, &interval.totals)?;
    d.set_item("divergence", divergence_dict(py, &interval.divergence)?)?;
    d.set_item("finished", interval.finished)?;
    let certificate = lylatherm_core::certify(simulation.config(), action);
    d.set_item("gain_margin", certificate.gain_margin)?;
    d.set_item("step_margin", certificate.step_margin)?;
    d.set_item(
        "step_margin_measured",
        step_margin_at(simulation.config(), action, interval.totals.max_law_coefficient),
    )?;
    Ok(d)
}

#[pymethods]
impl Loop {
    /// A run of `preset` plus `overrides` from `seed`, with Kaiming or explicit initial weights.
    #[new]
    #[pyo3(signature = (preset, overrides, seed, initial_weights=None))]
    fn new(preset: &str, overrides: Option<Bound<'_, PyDict>>, seed: u64, initial_weights: Option<PyReadonlyArray1<'_, f64>>) -> PyResult<Self> {
        let config = config_from(preset, overrides.as_ref())?;
        let weights = match initial_weights {
            Some(w) => InitialWeights::Explicit(w.as_slice()?.to_vec()),
            None => InitialWeights::Kaiming,
        };
        Ok(Self { inner: Simulation::new(config, seed, weights).map_err(Error)? })
    }

    /// Advances up to `steps` inner steps holding (`k_t`, `law`); GIL released. Returns the
    /// interval's sums, divergence and whether the run finished.
    #[pyo3(signature = (steps, k_t, law, increments=None))]
    fn advance<'py>(&mut self, py: Python<'py>, steps: usize, k_t: f64, law: (f64, f64, f64, f64), increments: Option<PyReadonlyArray2<'py, f64>>) -> PyResult<Bound<'py, PyDict>> {
        let action = action_from(k_t, law);
        let increments = increments.as_ref().map(|a| a.as_slice()).transpose()?;
        let simulation = &mut self.inner;
        let interval = py.detach(|| simulation.advance(steps, &action, increments, &mut ())).map_err(Error)?;
        interval_dict(py, &self.inner, &action, &interval)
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

    /// Plant state x (5,).
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.state().as_slice().to_vec().into_pyarray(py)
    }

    /// Desired state x_d at the current step (5,).
    #[getter]
    fn desired_state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.desired_state().as_slice().to_vec().into_pyarray(py)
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

    /// The divergence report, or None.
    #[getter]
    fn divergence<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        divergence_dict(py, &self.inner.divergence())
    }

    /// Whether every step of the run has been taken.
    #[getter]
    fn finished(&self) -> bool {
        self.inner.is_finished()
    }

    /// The resolved configuration as a dict.
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        config_dict(py, self.inner.config())
    }

    /// Sums over every step so far.
    fn totals<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        totals_dict(py, self.inner.totals())
    }

    /// Off-trajectory RMS of |f - Phi| over `points` (m x 5).
    fn off_trajectory_rms(&mut self, points: PyReadonlyArray2<'_, f64>) -> PyResult<f64> {
        if points.shape()[1] != 5 {
            return Err(ShapeError::new_err(format!("points has shape {:?}, expected [m, 5]", points.shape())));
        }
        Ok(self.inner.off_trajectory_rms(points.as_slice()?).map_err(Error)?)
    }

    /// The largest admissible `kT` for `law` under this run's configuration (SPEC section 3).
    fn admissible_k_t(&self, law: (f64, f64, f64, f64)) -> PyResult<f64> {
        let law = action_from(0.0, law).law;
        law.validate().map_err(Error)?;
        Ok(admissible_k_t(self.inner.config(), &law))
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
    /// `loop_from_snapshot` continues it bit-identically.
    fn to_snapshot<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.inner.to_snapshot())
    }

    /// Pickle support: the snapshot bytes.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let restore = py.import("lylatherm_env._core")?.getattr("loop_from_snapshot")?;
        Ok((restore, PyTuple::new(py, [self.to_snapshot(py)])?))
    }
}

/// A `Loop` from `Loop.to_snapshot()` bytes (checked before anything is built).
#[pyfunction]
fn loop_from_snapshot(snapshot: &[u8]) -> PyResult<Loop> {
    Ok(Loop { inner: Simulation::from_snapshot(snapshot).map_err(Error)? })
}

/// A `LoopBatch` from the parts its `__reduce__` gives.
#[pyfunction]
fn batch_from_snapshot(config: &[u8], num_envs: usize, threads: usize, slots: Vec<Option<Vec<u8>>>) -> PyResult<LoopBatch> {
    let config = Config::from_bytes(config).map_err(Error)?;
    if slots.len() != num_envs {
        return Err(ShapeError::new_err(format!("slots has length {}, expected {num_envs}", slots.len())));
    }
    let mut inner = SimulationBatch::new(num_envs, threads).map_err(Error)?;
    for (i, slot) in slots.iter().enumerate() {
        if let Some(bytes) = slot {
            let simulation = Simulation::from_snapshot(bytes).map_err(Error)?;
            if simulation.config() != &config {
                return Err(OutOfRangeError::new_err(format!("slot {i} has a different configuration from the batch")));
            }
            inner.set(i, simulation).map_err(Error)?;
        }
    }
    Ok(LoopBatch { config, inner })
}


/// Many steppable runs of one configuration, advanced together on worker threads (the
/// batched environments' engine). Slot `i` is bit-identical to a lone `Loop` driven the same way.
#[pyclass(module = "lylatherm_env._core")]
struct LoopBatch {
    config: Config,
    inner: SimulationBatch,
}

/// Per-slot numbers of one `LoopBatch.advance`, gathered while the GIL is released.
#[derive(Default)]
struct BatchColumns {
    stepped: Vec<bool>,
    steps: Vec<u64>,
    sum_e_sq: Vec<f64>,
    sum_f_sq: Vec<f64>,
    sum_temperature: Vec<f64>,
    max_temperature: Vec<f64>,
    max_law_coefficient: Vec<f64>,
    projected_steps: Vec<u64>,
    clamps: Vec<u64>,
    finished: Vec<bool>,
    gain_margin: Vec<f64>,
    step_margin: Vec<f64>,
    step_margin_measured: Vec<f64>,
}

impl LoopBatch {
    /// The current x, x_d, |theta| and t of every slot (zeros for empty slots).
    fn state_arrays<'py>(&self, py: Python<'py>, d: &Bound<'py, PyDict>) -> PyResult<()> {
        let n = self.inner.len();
        let (mut x, mut x_d) = (vec![0.0; 5 * n], vec![0.0; 5 * n]);
        let (mut norm, mut time) = (vec![0.0; n], vec![0.0; n]);
        let mut divergences = Vec::with_capacity(n);
        for i in 0..n {
            let slot = self.inner.get(i).map_err(Error)?;
            if let Some(s) = slot {
                x[5 * i..5 * i + 5].copy_from_slice(s.state().as_slice());
                x_d[5 * i..5 * i + 5].copy_from_slice(s.desired_state().as_slice());
                norm[i] = s.weight_norm();
                time[i] = s.time();
                divergences.push(divergence_dict(py, &s.divergence())?);
            } else {
                divergences.push(None);
            }
        }
        d.set_item("x", rows(py, x, 5)?)?;
        d.set_item("x_d", rows(py, x_d, 5)?)?;
        d.set_item("theta_norm", norm.into_pyarray(py))?;
        d.set_item("time", time.into_pyarray(py))?;
        d.set_item("divergence", divergences)?;
        Ok(())
    }
}

#[pymethods]
impl LoopBatch {
    /// `num_envs` empty slots of `preset` plus `overrides`, stepped on `threads` threads
    /// (0: one per core; never more than `num_envs`).
    #[new]
    #[pyo3(signature = (preset, overrides, num_envs, threads=0))]
    fn new(preset: &str, overrides: Option<Bound<'_, PyDict>>, num_envs: usize, threads: usize) -> PyResult<Self> {
        let config = config_from(preset, overrides.as_ref())?;
        Ok(Self { config, inner: SimulationBatch::new(num_envs, threads).map_err(Error)? })
    }

    /// Number of slots.
    #[getter]
    fn num_envs(&self) -> usize {
        self.inner.len()
    }

    /// Worker threads used.
    #[getter]
    fn threads(&self) -> usize {
        self.inner.threads()
    }

    /// Starts slot `index` afresh from `seed` (Kaiming or explicit initial weights).
    #[pyo3(signature = (index, seed, initial_weights=None))]
    fn reset(&mut self, index: usize, seed: u64, initial_weights: Option<PyReadonlyArray1<'_, f64>>) -> PyResult<()> {
        self.inner.get(index).map_err(Error)?;
        let weights = match initial_weights {
            Some(w) => InitialWeights::Explicit(w.as_slice()?.to_vec()),
            None => InitialWeights::Kaiming,
        };
        let simulation = Simulation::new(self.config.clone(), seed, weights).map_err(Error)?;
        Ok(self.inner.set(index, simulation).map_err(Error)?)
    }

    /// A copy of slot `index` as a `Loop` (None when empty).
    fn get(&self, index: usize) -> PyResult<Option<Loop>> {
        Ok(self.inner.get(index).map_err(Error)?.map(|s| Loop { inner: s.clone() }))
    }

    /// Puts a copy of `run` into slot `index`.
    fn set(&mut self, index: usize, run: PyRef<'_, Loop>) -> PyResult<()> {
        if run.inner.config() != &self.config {
            return Err(OutOfRangeError::new_err("run has a different configuration from this batch"));
        }
        Ok(self.inner.set(index, run.inner.clone()).map_err(Error)?)
    }

    /// The largest admissible `kT` of each law (rows of `laws`, (M, 4)) under this batch's
    /// configuration (SPEC section 3).
    fn admissible_k_t<'py>(&self, py: Python<'py>, laws: PyReadonlyArray2<'py, f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        if laws.shape().len() != 2 || laws.shape()[1] != 4 {
            return Err(ShapeError::new_err(format!("laws has shape {:?}, expected [m, 4]", laws.shape())));
        }
        let laws = laws.as_array();
        let mut out = Vec::with_capacity(laws.nrows());
        for row in laws.rows() {
            let law = action_from(0.0, (row[0], row[1], row[2], row[3])).law;
            law.validate().map_err(Error)?;
            out.push(admissible_k_t(&self.config, &law));
        }
        Ok(out.into_pyarray(py))
    }

    /// Pickle support: configuration, size, threads and every slot's snapshot.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let restore = py.import("lylatherm_env._core")?.getattr("batch_from_snapshot")?;
        let mut slots: Vec<Option<Bound<'py, PyBytes>>> = Vec::with_capacity(self.inner.len());
        for i in 0..self.inner.len() {
            slots.push(self.inner.get(i).map_err(Error)?.map(|s| PyBytes::new(py, &s.to_snapshot())));
        }
        let args = (PyBytes::new(py, &self.config.to_bytes()), self.inner.len(), self.inner.threads(), slots);
        Ok((restore, args.into_pyobject(py)?))
    }

    /// The current state of every slot: `x` (N, 5), `x_d` (N, 5), `theta_norm`, `time`,
    /// `divergence` (list).
    fn states<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        self.state_arrays(py, &d)?;
        Ok(d)
    }

    /// Advances every slot with `mask[i]` by up to `steps` inner steps holding `k_t[i]` and
    /// `law[i]` (GIL released, slots in parallel). Everything is checked before any slot moves.
    /// Returns per-slot arrays of the interval sums and margins, and the slots' new state.
    fn advance<'py>(
        &mut self,
        py: Python<'py>,
        steps: usize,
        k_t: PyReadonlyArray1<'py, f64>,
        law: PyReadonlyArray2<'py, f64>,
        mask: PyReadonlyArray1<'py, bool>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let n = self.inner.len();
        if k_t.len() != n {
            return Err(ShapeError::new_err(format!("k_t has shape {:?}, expected [{n}]", k_t.shape())));
        }
        if law.shape() != [n, 4] {
            return Err(ShapeError::new_err(format!("law has shape {:?}, expected [{n}, 4]", law.shape())));
        }
        if mask.len() != n {
            return Err(ShapeError::new_err(format!("mask has shape {:?}, expected [{n}]", mask.shape())));
        }
        let (k_t, law, mask) = (k_t.as_array(), law.as_array(), mask.as_array());
        let actions: Vec<Option<Action>> = (0..n)
            .map(|i| mask[i].then(|| action_from(k_t[i], (law[[i, 0]], law[[i, 1]], law[[i, 2]], law[[i, 3]]))))
            .collect();
        let batch = &mut self.inner;
        let config = &self.config;
        let columns = py.detach(|| -> Result<BatchColumns, EngineError> {
            let intervals = batch.advance(steps, &actions)?;
            let mut c = BatchColumns::default();
            for (interval, action) in intervals.iter().zip(&actions) {
                let (t, finished, margins) = match (interval, action) {
                    (Some(iv), Some(a)) => {
                        let cert = lylatherm_core::certify(config, a);
                        (iv.totals, iv.finished, (cert.gain_margin, cert.step_margin, step_margin_at(config, a, iv.totals.max_law_coefficient)))
                    }
                    _ => (Totals::default(), false, (f64::NAN, f64::NAN, f64::NAN)),
                };
                c.stepped.push(interval.is_some());
                c.steps.push(t.steps as u64);
                c.sum_e_sq.push(t.sum_e_sq);
                c.sum_f_sq.push(t.sum_f_sq);
                c.sum_temperature.push(t.sum_temperature);
                c.max_temperature.push(t.max_temperature);
                c.max_law_coefficient.push(t.max_law_coefficient);
                c.projected_steps.push(t.projected_steps as u64);
                c.clamps.push(t.clamps as u64);
                c.finished.push(finished);
                c.gain_margin.push(margins.0);
                c.step_margin.push(margins.1);
                c.step_margin_measured.push(margins.2);
            }
            Ok(c)
        }).map_err(Error)?;
        let d = PyDict::new(py);
        d.set_item("stepped", columns.stepped.into_pyarray(py))?;
        d.set_item("steps", columns.steps.into_pyarray(py))?;
        d.set_item("sum_e_sq", columns.sum_e_sq.into_pyarray(py))?;
        d.set_item("sum_f_sq", columns.sum_f_sq.into_pyarray(py))?;
        d.set_item("sum_temperature", columns.sum_temperature.into_pyarray(py))?;
        d.set_item("max_temperature", columns.max_temperature.into_pyarray(py))?;
        d.set_item("max_law_coefficient", columns.max_law_coefficient.into_pyarray(py))?;
        d.set_item("projected_steps", columns.projected_steps.into_pyarray(py))?;
        d.set_item("clamps", columns.clamps.into_pyarray(py))?;
        d.set_item("finished", columns.finished.into_pyarray(py))?;
        d.set_item("gain_margin", columns.gain_margin.into_pyarray(py))?;
        d.set_item("step_margin", columns.step_margin.into_pyarray(py))?;
        d.set_item("step_margin_measured", columns.step_margin_measured.into_pyarray(py))?;
        self.state_arrays(py, &d)?;
        Ok(d)
    }
}

/// The compiled core of lylatherm_env.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("LyLAThermError", py.get_type::<LyLAThermError>())?;
    m.add("OutOfRangeError", py.get_type::<OutOfRangeError>())?;
    m.add("ShapeError", py.get_type::<ShapeError>())?;
    m.add("UnknownNameError", py.get_type::<UnknownNameError>())?;
    m.add("RunFinishedError", py.get_type::<RunFinishedError>())?;
    m.add("CONFIG_FIELDS", CONFIG_FIELDS.to_vec())?;
    m.add_class::<Loop>()?;
    m.add_class::<LoopBatch>()?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(run_many, m)?)?;
    m.add_function(wrap_pyfunction!(resolve_config, m)?)?;
    m.add_function(wrap_pyfunction!(off_trajectory_points, m)?)?;
    m.add_function(wrap_pyfunction!(torch_to_canonical, m)?)?;
    m.add_function(wrap_pyfunction!(canonical_to_torch, m)?)?;
    m.add_function(wrap_pyfunction!(certify, m)?)?;
    m.add_function(wrap_pyfunction!(admissible_k_t_for, m)?)?;
    m.add_function(wrap_pyfunction!(loop_from_snapshot, m)?)?;
    m.add_function(wrap_pyfunction!(batch_from_snapshot, m)?)?;
    Ok(())
}
