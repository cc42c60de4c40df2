//! The one place where engine errors become Python exceptions.
//!
//! Every class derives from `LyLAThermError`, a `ValueError`; `WrongTypeError` is also a
//! `TypeError`. The classes live in `lylatherm_env._core` under their own names, so they
//! pickle (an error raised in a worker process arrives intact).

use lylatherm_core::EngineError;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};

pyo3::create_exception!(
    lylatherm_env._core,
    LyLAThermError,
    PyValueError,
    "Root of every error the engine raises (a ValueError)."
);
pyo3::create_exception!(
    lylatherm_env._core,
    OutOfRangeError,
    LyLAThermError,
    "A value is NaN, infinite, or outside its allowed range."
);
pyo3::create_exception!(lylatherm_env._core, ShapeError, LyLAThermError, "An array has the wrong length or shape.");
pyo3::create_exception!(
    lylatherm_env._core,
    UnknownNameError,
    LyLAThermError,
    "An unknown preset, case, option or field name."
);
pyo3::create_exception!(
    lylatherm_env._core,
    ExpressionError,
    LyLAThermError,
    "An expression of a declared plant that cannot be compiled or evaluated (names the expression and the character)."
);
pyo3::create_exception!(
    lylatherm_env._core,
    RunFinishedError,
    LyLAThermError,
    "The run has diverged or reached t_f; reset it."
);
pyo3::create_exception!(
    lylatherm_env._core,
    SnapshotError,
    LyLAThermError,
    "Bytes or a state that are not a valid snapshot."
);

/// `WrongTypeError(LyLAThermError, TypeError)`: a value of the wrong type. Two bases, so it is
/// made with Python's `type()` once per interpreter.
pub fn wrong_type_error(py: Python<'_>) -> PyResult<&Bound<'_, PyType>> {
    static TYPE: PyOnceLock<Py<PyType>> = PyOnceLock::new();
    TYPE.get_or_try_init(py, || {
        let bases = PyTuple::new(
            py,
            [py.get_type::<LyLAThermError>().into_any(), py.get_type::<pyo3::exceptions::PyTypeError>().into_any()],
        )?;
        let namespace = PyDict::new(py);
        namespace.set_item("__module__", "lylatherm_env._core")?;
        namespace.set_item("__doc__", "A value of the wrong type (a LyLAThermError and a TypeError).")?;
        let class = py.import("builtins")?.getattr("type")?.call1(("WrongTypeError", bases, namespace))?;
        Ok::<_, PyErr>(class.cast_into::<PyType>()?.unbind())
    })
    .map(|t| t.bind(py))
}

/// A `WrongTypeError` with `message`.
pub fn wrong_type(py: Python<'_>, message: String) -> PyErr {
    match wrong_type_error(py) {
        Ok(class) => PyErr::from_type(class.clone(), message),
        Err(e) => e,
    }
}

/// An engine error on its way to Python (the `?` operator converts through it).
pub struct Error(pub EngineError);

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
            | EngineError::WeightsOutsideBall { .. }
            | EngineError::Inapplicable { .. }
            | EngineError::TooLarge { .. }
            | EngineError::ParameterOutOfRange { .. } => OutOfRangeError::new_err(message),
            EngineError::BadExpression { .. } => ExpressionError::new_err(message),
            EngineError::Interrupted => pyo3::exceptions::PyKeyboardInterrupt::new_err(message),
            EngineError::WrongLength { .. } => ShapeError::new_err(message),
            EngineError::UnknownName { .. } => UnknownNameError::new_err(message),
            EngineError::BadSnapshot { .. } => SnapshotError::new_err(message),
            EngineError::RunFinished { .. } => RunFinishedError::new_err(message),
            EngineError::WrongType { .. } => Python::attach(|py| wrong_type(py, message)),
        }
    }
}

/// Converts a core result, mapping its error.
pub trait OrPyErr<T> {
    /// The value, or the error as a Python exception.
    fn or_py(self) -> PyResult<T>;
}

impl<T> OrPyErr<T> for lylatherm_core::Result<T> {
    fn or_py(self) -> PyResult<T> {
        self.map_err(|e| Error(e).into())
    }
}

/// Adds the exception classes to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("LyLAThermError", py.get_type::<LyLAThermError>())?;
    m.add("OutOfRangeError", py.get_type::<OutOfRangeError>())?;
    m.add("ShapeError", py.get_type::<ShapeError>())?;
    m.add("UnknownNameError", py.get_type::<UnknownNameError>())?;
    m.add("RunFinishedError", py.get_type::<RunFinishedError>())?;
    m.add("ExpressionError", py.get_type::<ExpressionError>())?;
    m.add("SnapshotError", py.get_type::<SnapshotError>())?;
    m.add("WrongTypeError", wrong_type_error(py)?)?;
    Ok(())
}
