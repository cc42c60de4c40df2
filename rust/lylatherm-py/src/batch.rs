//! Many steppable runs (`SimulationBatch`, the batched environments' engine), advanced together
//! on worker threads with the GIL released. Each slot holds its own configuration (an instance:
//! plant parameters, scenario settings) and its own prepared certifier; slots of one
//! configuration share one certifier.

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
use std::sync::Arc;

/// Many steppable runs, advanced together on worker threads; each slot has its own
/// configuration (by default the batch's). Slot `i` is bit-identical to a lone `Simulation` of
/// its configuration driven the same way.
#[pyclass(module = "lylatherm_env._core", name = "SimulationBatch")]
pub struct PySimulationBatch {
    /// The batch's configuration (every slot's until a reset or `set` gives it another).
    base: Arc<Certifier>,
    /// Each slot's configuration's certificate, prepared once (the shield's, every interval);
    /// shared by the slots of one configuration.
    certifiers: Vec<Arc<Certifier>>,
    /// The memory limit the batch was made under (checked again when a slot changes configuration).
    memory_limit: usize,
    inner: SimulationBatch,
}

impl PySimulationBatch {
    /// A batch of `num_envs` empty slots of `config`, every slot's certifier `config`'s.
    fn empty(config: &Config, num_envs: usize, threads: usize, memory_limit: usize) -> PyResult<Self> {
        let base = Arc::new(Certifier::of(config));
        Ok(Self {
            certifiers: vec![base.clone(); num_envs],
            base,
            memory_limit,
            inner: SimulationBatch::new(num_envs, threads).or_py()?,
        })
    }

    /// The batch's configuration.
    fn slot_config(&self) -> &Config {
        self.base.config()
    }

    /// The certifier of `config` for slot `index`: the slot's own when unchanged, another
    /// slot's of the same configuration, or a new one. Refuses a configuration of another
    /// dimension than the batch's, or one that would take the batch over its memory limit.
    fn certifier_for(&self, index: usize, config: &Config) -> PyResult<Arc<Certifier>> {
        self.slot(index)?;
        if self.certifiers[index].config() == config {
            return Ok(self.certifiers[index].clone());
        }
        let (n, dimension) = (self.slot_config().dimension(), config.dimension());
        if dimension != n {
            return Err(OutOfRangeError::new_err(format!(
                "slot {index}: the configuration's plant has dimension {dimension}, the batch's {n}: \
                 every slot of a batch has the dimension of its observations (allowed: plants of dimension {n})"
            )));
        }
        let bytes: f64 = self
            .certifiers
            .iter()
            .enumerate()
            .map(|(i, c)| Simulation::estimated_bytes(if i == index { config } else { c.config() }))
            .sum();
        lylatherm_core::error::check_memory(
            || format!("a batch of {} runs", self.inner.len()),
            bytes,
            self.memory_limit,
        )
        .or_py()?;
        match self.certifiers.iter().find(|c| c.config() == config) {
            Some(shared) => Ok(shared.clone()),
            None => Ok(Arc::new(Certifier::of(config))),
        }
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
        Self::empty(&config.inner, num_envs, threads, limit)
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

    /// The batch's configuration (every slot's until a reset or `set` gives it another).
    #[getter]
    fn config(&self) -> PyConfig {
        PyConfig { inner: self.slot_config().clone() }
    }

    /// Slot `index`'s configuration.
    fn config_of(&self, index: usize) -> PyResult<PyConfig> {
        self.slot(index)?;
        Ok(PyConfig { inner: self.certifiers[index].config().clone() })
    }

    /// Starts slot `index` afresh from `seed` (Kaiming or explicit initial weights; the
    /// configured or drawn initial state, or an explicit `x0`). `config` moves the slot to
    /// that configuration (same plant dimension as the batch's), kept by later resets; None
    /// keeps the slot's. On error the slot is unchanged.
    #[pyo3(signature = (index, seed, initial_weights = None, x0 = None, config = None))]
    fn reset(
        &mut self,
        index: usize,
        seed: u64,
        initial_weights: Option<PyReadonlyArray1<'_, f64>>,
        x0: Option<PyReadonlyArray1<'_, f64>>,
        config: Option<&PyConfig>,
    ) -> PyResult<()> {
        self.slot(index)?;
        let certifier = match config {
            Some(config) => self.certifier_for(index, &config.inner)?,
            None => self.certifiers[index].clone(),
        };
        let weights = self::initial_weights(initial_weights)?;
        let x0 = x0.as_ref().map(|a| a.as_slice()).transpose()?;
        let simulation = Simulation::with_initial_state(certifier.config().clone(), seed, weights, x0).or_py()?;
        self.inner.set(index, simulation).or_py()?;
        self.certifiers[index] = certifier;
        Ok(())
    }

    /// A copy of slot `index` as a `Simulation` (None when empty).
    fn get(&self, index: usize) -> PyResult<Option<PySimulation>> {
        Ok(self.slot(index)?.map(|s| PySimulation::of(s.clone())))
    }

    /// Puts a copy of `run` into slot `index`; the slot takes the run's configuration (of the
    /// batch's plant dimension).
    fn set(&mut self, index: usize, run: PyRef<'_, PySimulation>) -> PyResult<()> {
        let certifier = self.certifier_for(index, run.inner.config())?;
        self.inner.set(index, run.inner.clone()).or_py()?;
        self.certifiers[index] = certifier;
        Ok(())
    }

    /// The largest admissible kT of each law (rows of `laws`, (M, 4)) under the batch's
    /// configuration, or slot `index`'s.
    #[pyo3(signature = (laws, index = None))]
    fn admissible_k_t<'py>(
        &self,
        py: Python<'py>,
        laws: PyReadonlyArray2<'py, f64>,
        index: Option<usize>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let certifier = match index {
            Some(index) => {
                self.slot(index)?;
                &self.certifiers[index]
            }
            None => &self.base,
        };
        if laws.shape().len() != 2 || laws.shape()[1] != 4 {
            return Err(ShapeError::new_err(format!("laws has shape {:?}, expected [m, 4]", laws.shape())));
        }
        let laws = laws.as_array();
        let mut out = Vec::with_capacity(laws.nrows());
        for row in laws.rows() {
            let law = law_from((row[0], row[1], row[2], row[3]));
            law.validate().or_py()?;
            out.push(certifier.admissible_k_t(&law));
        }
        Ok(out.into_pyarray(py))
    }

    /// Pickle support: configuration, size, threads, every slot's snapshot and configuration.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let restore = py.import("lylatherm_env._core")?.getattr("batch_from_snapshot")?;
        let mut slots: Vec<Option<Bound<'py, PyBytes>>> = Vec::with_capacity(self.inner.len());
        for i in 0..self.inner.len() {
            slots.push(self.slot(i)?.map(|s| PyBytes::new(py, &s.to_snapshot())));
        }
        let configs: Vec<Bound<'py, PyBytes>> =
            self.certifiers.iter().map(|c| PyBytes::new(py, &c.config().to_bytes())).collect();
        let config = PyBytes::new(py, &self.slot_config().to_bytes());
        let args = (config, self.inner.len(), self.inner.threads(), slots, configs, self.memory_limit);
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
        let (batch, certifiers) = (&mut self.inner, &self.certifiers);
        let runs = requested.iter().filter(|r| r.is_some()).count();
        let parameters = certifiers.iter().map(|c| c.config().parameter_count()).max().unwrap_or(0);
        let reports = if is_interruptible(steps, parameters, runs) {
            interruptible(py, |interrupt| {
                batch.advance_shielded_each(steps, &requested, shield, certifiers, interrupt)
            })?
        } else {
            py.detach(|| batch.advance_shielded_each(steps, &requested, shield, certifiers, &AtomicBool::new(false)))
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

/// A `SimulationBatch` from the parts its `__reduce__` gives (`configs`: each slot's
/// configuration, default the batch's).
#[pyfunction]
#[pyo3(signature = (config, num_envs, threads, slots, configs = None, memory_limit = None))]
pub fn batch_from_snapshot(
    config: &[u8],
    num_envs: usize,
    threads: usize,
    slots: Vec<Option<Vec<u8>>>,
    configs: Option<Vec<Vec<u8>>>,
    memory_limit: Option<usize>,
) -> PyResult<PySimulationBatch> {
    let config = Config::from_bytes(config).or_py()?;
    if slots.len() != num_envs {
        return Err(ShapeError::new_err(format!("slots has length {}, expected {num_envs}", slots.len())));
    }
    if let Some(configs) = &configs {
        if configs.len() != num_envs {
            return Err(ShapeError::new_err(format!("configs has length {}, expected {num_envs}", configs.len())));
        }
    }
    let limit = memory_limit.unwrap_or(lylatherm_core::error::DEFAULT_MEMORY_LIMIT);
    let mut batch = PySimulationBatch::empty(&config, num_envs, threads, limit)?;
    for i in 0..num_envs {
        let slot_config = match &configs {
            Some(configs) => Config::from_bytes(&configs[i]).or_py()?,
            None => config.clone(),
        };
        let certifier = batch.certifier_for(i, &slot_config)?;
        if let Some(bytes) = &slots[i] {
            let simulation = Simulation::from_snapshot(bytes).or_py()?;
            if simulation.config() != certifier.config() {
                return Err(OutOfRangeError::new_err(format!("slot {i} has a different configuration from its run")));
            }
            batch.inner.set(i, simulation).or_py()?;
        }
        batch.certifiers[i] = certifier;
    }
    Ok(batch)
}

/// Adds `SimulationBatch`, `BatchReport` and `batch_from_snapshot` to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PySimulationBatch>()?;
    m.add_class::<PyBatchReport>()?;
    m.add_function(wrap_pyfunction!(batch_from_snapshot, m)?)?;
    Ok(())
}
