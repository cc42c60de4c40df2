//! The Wiener streams' normals and the vector level, for checking and benchmarking.

use lylatherm_core::cpu::{self, Simd};
use lylatherm_core::randomness::{self, NoiseStream};
use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::errors::OrPyErr;

/// The first `count` standard normals of the Wiener stream of `seed`, drawn in one fill by the
/// generator `noise_stream` names ("sequential" or "lanes"). The GIL is released while they are
/// drawn.
#[pyfunction]
#[pyo3(signature = (seed, count, noise_stream = "sequential"))]
pub fn standard_normals<'py>(
    py: Python<'py>,
    seed: u64,
    count: usize,
    noise_stream: &str,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let stream = NoiseStream::from_name(noise_stream).or_py()?;
    let values = py.detach(|| randomness::standard_normals(seed, count, stream)).or_py()?;
    Ok(values.into_pyarray(py))
}

/// The vector instructions in use: "baseline", "avx2" or "avx512" (every level gives the same
/// bits; the environment variable `LYLATHERM_SIMD` caps it at start-up).
#[pyfunction]
pub fn simd_level() -> &'static str {
    cpu::simd().name()
}

/// Uses the vector level `level` ("baseline", "avx2" or "avx512"), or the widest this CPU has
/// if that is less; returns the level now in use.
#[pyfunction]
pub fn set_simd_level(level: &str) -> PyResult<&'static str> {
    let wanted = Simd::from_name(level).ok_or_else(|| {
        PyValueError::new_err(format!(
            "level = {level:?} is not a vector level: allowed \"baseline\", \"avx2\", \"avx512\""
        ))
    })?;
    Ok(cpu::set_simd(wanted).name())
}

/// Adds the functions above, `NOISE_STREAMS` and `MATH_LIBRARIES` (the accepted names of the
/// fields `noise_stream` and `math_library`) to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("NOISE_STREAMS", pyo3::types::PyTuple::new(m.py(), NoiseStream::NAMES)?)?;
    m.add("MATH_LIBRARIES", pyo3::types::PyTuple::new(m.py(), lylatherm_core::math::MathLibrary::NAMES)?)?;
    m.add_function(wrap_pyfunction!(standard_normals, m)?)?;
    m.add_function(wrap_pyfunction!(simd_level, m)?)?;
    m.add_function(wrap_pyfunction!(set_simd_level, m)?)?;
    Ok(())
}
