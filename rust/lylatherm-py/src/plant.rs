//! `Plant`: a plant and its reference declared as expressions (issue 47, `docs/expressions.md`).
//!
//! The declaration is compiled once, here, into the core's tapes ([`Declared`]); a configuration
//! with `plant=<a Plant>` runs it like any compiled plant (the stepper never calls Python). A
//! `Plant` pickles as its expressions, and compiles them again when unpickled. The Python
//! package's `lylatherm_env.Plant` derives from it and adds SymPy expressions and TOML files.

use crate::errors::{wrong_type, OrPyErr};
use lylatherm_core::expression::{Declaration, Parameter};
use lylatherm_core::math::MathLibrary;
use lylatherm_core::plant::expression::{AssumedBounds, Declared};
use lylatherm_core::plant::PlantKind;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

/// A plant `x' = f(x) + u` and its reference `x_d(t)`, declared as expressions and compiled once
/// into the engine (`docs/expressions.md`).
#[pyclass(module = "lylatherm_env._core", name = "Plant", subclass, frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct PyPlant {
    pub declared: Declared,
}

/// `(default, low, high)` of one parameter: a number (a default with no range) or a triple.
fn parameter_of(name: &str, value: &Bound<'_, PyAny>) -> PyResult<Parameter> {
    let number = |v: &Bound<'_, PyAny>, what: &str| -> PyResult<f64> {
        if v.is_instance_of::<pyo3::types::PyBool>() || v.is_instance_of::<pyo3::types::PyString>() {
            return Err(wrong_type(v.py(), format!("parameter {name}: its {what} must be a number, got {v:?}")));
        }
        v.extract::<f64>()
            .map_err(|_| wrong_type(v.py(), format!("parameter {name}: its {what} must be a number, got {v:?}")))
    };
    if let Ok(default) = number(value, "default") {
        return Ok(Parameter { name: name.to_owned(), default, low: f64::NEG_INFINITY, high: f64::INFINITY });
    }
    let items: Vec<Bound<'_, PyAny>> = match value.try_iter() {
        Ok(items) if !value.is_instance_of::<pyo3::types::PyString>() => items.collect::<PyResult<_>>()?,
        _ => Vec::new(),
    };
    if items.len() != 3 {
        return Err(wrong_type(
            value.py(),
            format!("parameter {name}: expected a number or (default, low, high), got {value:?}"),
        ));
    }
    Ok(Parameter {
        name: name.to_owned(),
        default: number(&items[0], "default")?,
        low: number(&items[1], "low")?,
        high: number(&items[2], "high")?,
    })
}

impl PyPlant {
    fn declaration(&self) -> &Declaration {
        self.declared.declaration()
    }

    /// The parameters' values: the defaults, with `values` (name to number) on top, checked.
    fn values(&self, values: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<f64>> {
        let system = self.declared.system();
        let mut out = system.defaults();
        if let Some(values) = values {
            for (key, value) in values.iter() {
                let key: String = key.extract()?;
                let index = system.parameter_index(&key).ok_or_else(|| {
                    crate::errors::UnknownNameError::new_err(format!(
                        "unknown parameter {key:?} of the plant {:?}: allowed {}",
                        self.declared.name(),
                        self.fields().join(", ")
                    ))
                })?;
                out[index] = parameter_of(&key, &value)?.default;
            }
        }
        system.check_parameters(&out).or_py()?;
        Ok(out)
    }
}

#[pymethods]
impl PyPlant {
    /// Compiles the plant `name`: `states` (their names, in order), `drift` (`f(x)`, one
    /// expression per state), `reference` (`x_d(t)`, one per state; the engine derives `x_d'`),
    /// `x0` (the default initial state) and `parameters` (`{name: (default, low, high)}`, or
    /// `{name: default}` for an unbounded one). `drift_bound`, `reference_bound` and
    /// `reference_velocity_bound` replace the certificate's computed bounds, as assumptions.
    #[new]
    #[pyo3(signature = (name, states, drift, reference, x0, parameters = None, drift_bound = None, reference_bound = None, reference_velocity_bound = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        name: &str,
        states: Vec<String>,
        drift: Vec<String>,
        reference: Vec<String>,
        x0: Vec<f64>,
        parameters: Option<&Bound<'_, PyDict>>,
        drift_bound: Option<f64>,
        reference_bound: Option<f64>,
        reference_velocity_bound: Option<f64>,
    ) -> PyResult<Self> {
        let mut declared_parameters = Vec::new();
        if let Some(parameters) = parameters {
            for (key, value) in parameters.iter() {
                let key: String = key
                    .extract()
                    .map_err(|_| wrong_type(key.py(), format!("parameter names must be strings, got {key:?}")))?;
                declared_parameters.push(parameter_of(&key, &value)?);
            }
        }
        let declaration = Declaration { states, parameters: declared_parameters, drift, reference, x0 };
        let assumed = AssumedBounds {
            drift: drift_bound,
            reference: reference_bound,
            reference_velocity: reference_velocity_bound,
        };
        let declared = Declared::new(name, declaration, assumed).or_py()?;
        PlantKind::declared(declared.system().dimension()).or_py()?;
        Ok(Self { declared })
    }

    /// The plant's name.
    #[getter]
    fn name(&self) -> &str {
        self.declared.name()
    }

    /// The states' names, in order.
    #[getter]
    fn states(&self) -> Vec<String> {
        self.declaration().states.clone()
    }

    /// `f(x)`, one expression per state.
    #[getter]
    fn drift(&self) -> Vec<String> {
        self.declaration().drift.clone()
    }

    /// `x_d(t)`, one expression per state.
    #[getter]
    fn reference(&self) -> Vec<String> {
        self.declaration().reference.clone()
    }

    /// The default initial state.
    #[getter]
    fn x0(&self) -> Vec<f64> {
        self.declaration().x0.clone()
    }

    /// `{name: (default, low, high)}`, in order.
    #[getter]
    fn parameters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for p in &self.declaration().parameters {
            d.set_item(&p.name, (p.default, p.low, p.high))?;
        }
        Ok(d)
    }

    /// The parameters' names: the configuration fields this plant adds (`simulate(plant=p,
    /// <name>=value)`, `change_field`, `reset(options={"config": {...}})`).
    #[getter]
    fn fields(&self) -> Vec<String> {
        self.declaration().parameters.iter().map(|p| p.name.clone()).collect()
    }

    /// The dimension n.
    #[getter]
    fn dimension(&self) -> usize {
        self.declared.system().dimension()
    }

    /// The registered plant it runs as (`"declared-<n>"`, the configuration's `plant`).
    #[getter]
    fn kind(&self) -> PyResult<&'static str> {
        Ok(PlantKind::declared(self.dimension()).or_py()?.name())
    }

    /// The supplied `|f|` bound (an assumption), or None.
    #[getter]
    fn drift_bound(&self) -> Option<f64> {
        self.declared.assumed().drift
    }

    /// The supplied `|x_d|` bound (an assumption), or None.
    #[getter]
    fn reference_bound(&self) -> Option<f64> {
        self.declared.assumed().reference
    }

    /// The supplied `|x_d'|` bound (an assumption), or None.
    #[getter]
    fn reference_velocity_bound(&self) -> Option<f64> {
        self.declared.assumed().reference_velocity
    }

    /// `f(x)` with the parameters at their defaults and `parameters` (name to value) on top.
    #[pyo3(signature = (x, parameters = None))]
    fn drift_at(&self, x: Vec<f64>, parameters: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<f64>> {
        let values = self.values(parameters)?;
        let system = self.declared.system();
        if x.len() != system.dimension() {
            return Err(crate::errors::ShapeError::new_err(format!(
                "x has length {}, expected {} (the plant's states {})",
                x.len(),
                system.dimension(),
                self.declaration().states.join(", ")
            )));
        }
        let mut stack = vec![0.0; system.stack_size()];
        let mut out = vec![0.0; system.dimension()];
        system.drift_into(MathLibrary::System, &x, &values, &mut stack, &mut out);
        Ok(out)
    }

    /// `(x_d(t), x_d'(t))`, the derivative the engine's.
    #[pyo3(signature = (t, parameters = None))]
    fn reference_at(&self, t: f64, parameters: Option<&Bound<'_, PyDict>>) -> PyResult<(Vec<f64>, Vec<f64>)> {
        let values = self.values(parameters)?;
        let system = self.declared.system();
        let mut stack = vec![0.0; system.stack_size()];
        let (mut position, mut velocity) = (vec![0.0; system.dimension()], vec![0.0; system.dimension()]);
        system.position_into(MathLibrary::System, t, &values, &mut stack, &mut position);
        system.velocity_into(MathLibrary::System, t, &values, &mut stack, &mut velocity);
        Ok((position, velocity))
    }

    /// The interval bounds the certificate would compute (never the supplied ones):
    /// `{"drift": bound of |f| over |x| <= state_bound, "reference": of |x_d| over [0, t_f],
    /// "reference_velocity": of |x_d'| over [0, t_f]}`.
    #[pyo3(signature = (state_bound, t_f, parameters = None))]
    fn bounds<'py>(
        &self,
        py: Python<'py>,
        state_bound: f64,
        t_f: f64,
        parameters: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        lylatherm_core::error::check_positive_bound("state_bound", state_bound).or_py()?;
        lylatherm_core::error::check_positive_bound("t_f", t_f).or_py()?;
        let values = self.values(parameters)?;
        let system = self.declared.system();
        let drift = py.detach(|| system.drift_bound(&values, state_bound));
        let (reference, velocity) = py.detach(|| system.reference_bounds(&values, t_f)).or_py()?;
        let d = PyDict::new(py);
        d.set_item("drift", drift)?;
        d.set_item("reference", reference)?;
        d.set_item("reference_velocity", velocity)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let d = self.declaration();
        let parameters: Vec<String> = d
            .parameters
            .iter()
            .map(|p| format!("{:?}: ({:?}, {:?}, {:?})", p.name, p.default, p.low, p.high))
            .collect();
        format!(
            "Plant({:?}, states={:?}, drift={:?}, reference={:?}, x0={:?}, parameters={{{}}})",
            self.declared.name(),
            d.states,
            d.drift,
            d.reference,
            d.x0,
            parameters.join(", ")
        )
    }

    /// Pickle support: the plant as its expressions, compiled again when unpickled.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let py = slf.py();
        let this = slf.get();
        let assumed = this.declared.assumed();
        let args = (
            this.name(),
            this.states(),
            this.drift(),
            this.reference(),
            this.x0(),
            this.parameters(py)?,
            assumed.drift,
            assumed.reference,
            assumed.reference_velocity,
        )
            .into_pyobject(py)?;
        Ok((slf.get_type().into_any(), args))
    }
}

/// Adds `Plant` to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyPlant>()
}
