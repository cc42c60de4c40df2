//! The thin PyO3 binding of `lylatherm-core` (`lylatherm_env._core`): conversions between
//! Python values and the core's types, the mapping of engine errors to Python exceptions, and
//! GIL release around every call that steps the loop. No simulation logic lives here.
//!
//! - [`errors`]: the exception classes and the one mapping from `EngineError`.
//! - [`conversions`]: field values and arrays between Python and the core.
//! - [`interrupts`]: long calls that Ctrl-C stops.
//! - [`records`]: the `record!` macro behind the typed read-only records.
//! - [`config`]: `Config`, its getters generated from the core's table of fields.
//! - [`plant`]: `Plant`, a plant and its reference declared as expressions.
//! - [`certificate`]: `certify`, `Certificate`, the admissible `kT`.
//! - [`run`]: `RunRequest`, `run`, `run_many`, `RunResult`, `Trajectories`, `Divergence`.
//! - [`report`]: `IntervalReport` and `BatchReport`, generated from one table.
//! - [`single`]: `Simulation`, one steppable run, and `Totals`.
//! - [`batch`]: `SimulationBatch`, runs stepped together.
//! - [`normals`]: the Wiener streams' normals, the vector level.

use pyo3::prelude::*;

mod batch;
mod certificate;
mod config;
mod conversions;
mod errors;
mod interrupts;
mod normals;
mod plant;
mod records;
mod report;
mod run;
mod single;

/// The Python annotations of every typed record's fields, by class name (what the stub test
/// compares with `_core.pyi`).
fn record_annotations(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let d = pyo3::types::PyDict::new(m.py());
    d.set_item("Certificate", certificate::PyCertificate::ANNOTATIONS.to_vec())?;
    d.set_item("Divergence", run::PyDivergence::ANNOTATIONS.to_vec())?;
    d.set_item("Trajectories", run::PyTrajectories::ANNOTATIONS.to_vec())?;
    d.set_item("RunResult", run::PyRunResult::ANNOTATIONS.to_vec())?;
    d.set_item("Totals", single::PyTotals::ANNOTATIONS.to_vec())?;
    d.set_item("IntervalReport", report::PyIntervalReport::ANNOTATIONS.to_vec())?;
    d.set_item("BatchReport", report::PyBatchReport::ANNOTATIONS.to_vec())?;
    m.add("RECORD_SCHEMAS", d)
}

/// The compiled core of lylatherm_env.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // Load NumPy's C API now: loaded lazily inside a long call, a Ctrl-C during the import
    // would surface as a panic.
    let _ = numpy::PyArray1::<f64>::zeros(m.py(), [0], false);
    errors::register(m)?;
    config::register(m)?;
    plant::register(m)?;
    certificate::register(m)?;
    run::register(m)?;
    single::register(m)?;
    batch::register(m)?;
    normals::register(m)?;
    record_annotations(m)
}
