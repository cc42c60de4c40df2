//! Conversions between Python objects and the core's values: configuration field values by
//! their kind, and flat vectors as NumPy arrays.

use crate::errors::{wrong_type, OutOfRangeError};
use lylatherm_core::fields::{Kind, Value};
use numpy::{IntoPyArray, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyFloat, PyInt, PyString};

/// The Python type name of `value`, for error messages.
fn type_name(value: &Bound<'_, PyAny>) -> String {
    value.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into())
}

fn expected(field: &str, kind: Kind, value: &Bound<'_, PyAny>) -> PyErr {
    wrong_type(
        value.py(),
        format!("{field} has the wrong type: expected {}, got {}", kind.python_type(), type_name(value)),
    )
}

/// A real number: a Python or NumPy float or integer, never a bool or a string.
fn real(field: &str, value: &Bound<'_, PyAny>) -> PyResult<f64> {
    if value.is_instance_of::<PyBool>() || value.is_instance_of::<PyString>() {
        return Err(expected(field, Kind::Real, value));
    }
    if value.is_instance_of::<PyFloat>() || value.is_instance_of::<PyInt>() || value.hasattr("__float__")? {
        return value.extract::<f64>().map_err(|_| expected(field, Kind::Real, value));
    }
    Err(expected(field, Kind::Real, value))
}

/// A count: a Python or NumPy integer `>= 0`, never a bool or a float.
fn count(field: &str, value: &Bound<'_, PyAny>) -> PyResult<usize> {
    if value.is_instance_of::<PyBool>() || !value.hasattr("__index__")? {
        return Err(expected(field, Kind::Count, value));
    }
    let integer: i128 = value.extract().map_err(|_| expected(field, Kind::Count, value))?;
    usize::try_from(integer)
        .map_err(|_| OutOfRangeError::new_err(format!("{field} = {integer} is out of range: allowed [0, inf)")))
}

/// A sequence of real numbers (a list, a tuple or a NumPy array), never a string.
fn reals(field: &str, kind: Kind, value: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    if value.is_instance_of::<PyString>() {
        return Err(expected(field, kind, value));
    }
    let items: Vec<Bound<'_, PyAny>> =
        value.try_iter().map_err(|_| expected(field, kind, value))?.collect::<PyResult<_>>()?;
    items.iter().enumerate().map(|(i, item)| real(&format!("{field}[{i}]"), item)).collect()
}

/// The value of a field of kind `kind` from a Python object, or a `WrongTypeError` naming the
/// field and both types.
pub fn value_from_py(field: &str, kind: Kind, value: &Bound<'_, PyAny>) -> PyResult<Value> {
    Ok(match kind {
        Kind::Real => Value::Real(real(field, value)?),
        Kind::Count => Value::Count(count(field, value)?),
        Kind::Flag => {
            // Python bools and NumPy bools; not integers.
            let is_bool = value.is_instance_of::<PyBool>() || type_name(value) == "bool" || type_name(value) == "bool_";
            if !is_bool {
                return Err(expected(field, kind, value));
            }
            Value::Flag(value.is_truthy()?)
        }
        Kind::Name => Value::Name(value.cast::<PyString>().map_err(|_| expected(field, kind, value))?.to_string()),
        Kind::OptionalCount => Value::OptionalCount(if value.is_none() { None } else { Some(count(field, value)?) }),
        Kind::Pair => {
            let values = reals(field, kind, value)?;
            if values.len() != 2 {
                return Err(crate::errors::ShapeError::new_err(format!(
                    "{field} has length {}, expected 2",
                    values.len()
                )));
            }
            Value::Pair(values[0], values[1])
        }
        Kind::Reals => Value::Reals(reals(field, kind, value)?),
    })
}

/// A field value as the Python object its kind stands for.
pub fn value_to_py<'py>(py: Python<'py>, value: Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match value {
        Value::Real(v) => v.into_pyobject(py)?.into_any(),
        Value::Count(v) => v.into_pyobject(py)?.into_any(),
        Value::Flag(v) => v.into_pyobject(py)?.to_owned().into_any(),
        Value::Name(v) => v.into_pyobject(py)?.into_any(),
        Value::OptionalCount(v) => v.into_pyobject(py)?.into_any(),
        Value::Pair(a, b) => (a, b).into_pyobject(py)?.into_any(),
        Value::Reals(v) => v.into_pyobject(py)?.into_any(),
    })
}

/// A flat row-major vector as an `(m, cols)` array (no copy).
pub fn rows<'py>(py: Python<'py>, flat: Vec<f64>, cols: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let m = flat.len() / cols.max(1);
    flat.into_pyarray(py).reshape([m, cols])
}
