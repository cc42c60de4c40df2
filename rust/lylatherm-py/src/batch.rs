//! Many steppable runs of one configuration (`SimulationBatch`, the batched environments' engine),
//! advanced together on worker threads with the GIL released.

use crate::certificate::law_from;
use crate::config::PyConfig;
use crate::errors::{OrPyErr, OutOfRangeError, ShapeError};
use crate::interrupts::interruptible;
use crate::report::{PyBatchReport, ReportRow};
use crate::single::{initial_weights, is_interruptible, shield_from, PySimulation};
use lylatherm_core::certificate::Certifier;
use lylatherm_core::{Action, Config, Simulation, SimulationBatch};
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyTuple};
use std::sync::atomic::AtomicBool;

/// Many steppable runs of one configuration, advanced together on worker threads. Slot `i` is
/// bit-identical to a lone `Simulation` driven the same way.
#[pyclass(module = "lylatherm_env._core", name = "SimulationBatch")]
pub struct PySimulationBatch {
    /// The certificate of the slots' configuration, prepared once (the shield's, every interval).
    certifier: Certifier,
    inner: SimulationBatch,
}

impl PySimulationBatch {
    /// The slots' configuration.
    fn slot_config(&self) -> &Config {
        self.certifier.config()
    }

    /// The report of `rows` with every slot's current state.
    fn report(&self, rows: Vec<ReportRow>) -> PyBatchReport {
        let n = self.slot_config().dimension();
        let (mut x, mut x_d) = (vec![0.0; n * rows.len()], vec![0.0; n * rows.len()]);
        let mut x_measured = vec![0.0; n * rows.len()];
        for i in 0..rows.len() {
            if let Ok(Some(run)) = self.inner.get(i) {
                x[n * i..n * (i + 1)].copy_from_slice(run.state());
                run.desired_state_into(&mut x_d[n * i..n * (i + 1)]);
                run.measured_state_into(&mut x_measured[n * i..n * (i + 1)]);
            }
        }
        PyBatchReport { rows, dimension: n, x, x_d, x_measured }
    }

    fn slot(&self, index: usize) -> PyResult<Option<&Simulation>> {
        self.inner.get(index).or_py()
    }
}

#[pymethods]
impl PySimulationBatch {
    /// `num_envs` empty slots of `config`, stepped on `threads` threads (0: one per core; never
    /// more than `num_envs`).
    /// Refused up front when `num_envs` runs would need more than `memory_limit` bytes.
    #[new]
    #[pyo3(signature = (config, num_envs, threads = 0, memory_limit = None))]
    fn new(config: &PyConfig, num_envs: usize, threads: usize, memory_limit: Option<usize>) -> PyResult<Self> {
        let limit = memory_limit.unwrap_or(lylatherm_core::error::DEFAULT_MEMORY_LIMIT);
        let bytes = num_envs as f64 * Simulation::estimated_bytes(&config.inner);
        lylatherm_core::error::check_memory(|| format!("a batch of {num_envs} runs"), bytes, limit).or_py()?;
        Ok(Self { certifier: Certifier::of(&config.inner), inner: SimulationBatch::new(num_envs, threads).or_py()? })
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

    /// The batch's configuration.
    #[getter]
    fn config(&self) -> PyConfig {
        PyConfig { inner: self.slot_config().clone() }
    }

    /// Starts slot `index` afresh from `seed` (Kaiming or explicit initial weights; the
    /// configured or drawn initial state, or an explicit `x0`).
    #[pyo3(signature = (index, seed, initial_weights = None, x0 = None))]
    fn reset(
        &mut self,
        index: usize,
        seed: u64,
        initial_weights: Option<PyReadonlyArray1<'_, f64>>,
        x0: Option<PyReadonlyArray1<'_, f64>>,
    ) -> PyResult<()> {
        self.slot(index)?;
        let weights = self::initial_weights(initial_weights)?;
        let x0 = x0.as_ref().map(|a| a.as_slice()).transpose()?;
        let simulation = Simulation::with_initial_state(self.slot_config().clone(), seed, weights, x0).or_py()?;
        self.inner.set(index, simulation).or_py()
    }

    /// A copy of slot `index` as a `Simulation` (None when empty).
    fn get(&self, index: usize) -> PyResult<Option<PySimulation>> {
        Ok(self.slot(index)?.map(|s| PySimulation::of(s.clone())))
    }

    /// Puts a copy of `run` into slot `index`.
    fn set(&mut self, index: usize, run: PyRef<'_, PySimulation>) -> PyResult<()> {
        if run.inner.config() != self.slot_config() {
            return Err(OutOfRangeError::new_err("run has a different configuration from this batch"));
        }
        self.inner.set(index, run.inner.clone()).or_py()
    }

    /// The largest admissible kT of each law (rows of `laws`, (M, 4)) under this batch's
    /// configuration.
    fn admissible_k_t<'py>(
        &self,
        py: Python<'py>,
        laws: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        if laws.shape().len() != 2 || laws.shape()[1] != 4 {
            return Err(ShapeError::new_err(format!("laws has shape {:?}, expected [m, 4]", laws.shape())));
        }
        let laws = laws.as_array();
        let mut out = Vec::with_capacity(laws.nrows());
        for row in laws.rows() {
            let law = law_from((row[0], row[1], row[2], row[3]));
            law.validate().or_py()?;
            out.push(self.certifier.admissible_k_t(&law));
        }
        Ok(out.into_pyarray(py))
    }

    /// Pickle support: configuration, size, threads and every slot's snapshot.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let restore = py.import("lylatherm_env._core")?.getattr("batch_from_snapshot")?;
        let mut slots: Vec<Option<Bound<'py, PyBytes>>> = Vec::with_capacity(self.inner.len());
        for i in 0..self.inner.len() {
            slots.push(self.slot(i)?.map(|s| PyBytes::new(py, &s.to_snapshot())));
        }
        let args = (PyBytes::new(py, &self.slot_config().to_bytes()), self.inner.len(), self.inner.threads(), slots);
        Ok((restore, args.into_pyobject(py)?))
    }

    /// Every slot's current state, as a report in which no slot was stepped.
    fn states(&self) -> PyBatchReport {
        let rows = (0..self.inner.len()).map(|i| ReportRow::idle(self.inner.get(i).ok().flatten())).collect();
        self.report(rows)
    }

    /// One interval of every slot with `mask[i]`: the shield ("clip", "report" or "off") turns
    /// the requested action (`k_t[i]`, `law[i]`) into the applied one, and the slot advances up
    /// to `steps` inner steps holding it (GIL released, slots in parallel). Everything is
    /// checked before any slot moves.
    #[pyo3(signature = (steps, k_t, law, mask, shield = "clip"))]
    fn advance(
        &mut self,
        py: Python<'_>,
        steps: usize,
        k_t: PyReadonlyArray1<'_, f64>,
        law: PyReadonlyArray2<'_, f64>,
        mask: PyReadonlyArray1<'_, bool>,
        shield: &str,
    ) -> PyResult<PyBatchReport> {
        let n = self.inner.len();
        let shield = shield_from(shield)?;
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
        let requested: Vec<Option<Action>> = (0..n)
            .map(|i| {
                mask[i].then(|| Action {
                    k_t: k_t[i],
                    law: law_from((law[[i, 0]], law[[i, 1]], law[[i, 2]], law[[i, 3]])),
                })
            })
            .collect();
        let (batch, certifier) = (&mut self.inner, &self.certifier);
        let runs = requested.iter().filter(|r| r.is_some()).count();
        let reports = if is_interruptible(steps, certifier.config().parameter_count(), runs) {
            interruptible(py, |interrupt| batch.advance_shielded(steps, &requested, shield, certifier, interrupt))?
        } else {
            py.detach(|| batch.advance_shielded(steps, &requested, shield, certifier, &AtomicBool::new(false)))
        }
        .or_py()?;
        let rows = reports
            .into_iter()
            .enumerate()
            .map(|(i, report)| {
                let run = self.inner.get(i).ok().flatten();
                match (report, run) {
                    (Some(report), Some(run)) => ReportRow::new(report, run),
                    _ => ReportRow::idle(run),
                }
            })
            .collect();
        Ok(self.report(rows))
    }
}

/// A `SimulationBatch` from the parts its `__reduce__` gives.
#[pyfunction]
pub fn batch_from_snapshot(
    config: &[u8],
    num_envs: usize,
    threads: usize,
    slots: Vec<Option<Vec<u8>>>,
) -> PyResult<PySimulationBatch> {
    let config = Config::from_bytes(config).or_py()?;
    if slots.len() != num_envs {
        return Err(ShapeError::new_err(format!("slots has length {}, expected {num_envs}", slots.len())));
    }
    let mut inner = SimulationBatch::new(num_envs, threads).or_py()?;
    for (i, slot) in slots.iter().enumerate() {
        if let Some(bytes) = slot {
            let simulation = Simulation::from_snapshot(bytes).or_py()?;
            if simulation.config() != &config {
                return Err(OutOfRangeError::new_err(format!("slot {i} has a different configuration from the batch")));
            }
            inner.set(i, simulation).or_py()?;
        }
    }
    Ok(PySimulationBatch { certifier: Certifier::of(&config), inner })
}

/// Adds `SimulationBatch`, `BatchReport` and `batch_from_snapshot` to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PySimulationBatch>()?;
    m.add_class::<PyBatchReport>()?;
    m.add_function(wrap_pyfunction!(batch_from_snapshot, m)?)?;
    Ok(())
}
