//! The configuration as a typed Python object (`Config`), built from a preset and overrides.
//!
//! The getters are generated from the core's one table of fields (`config_fields!`), so a field
//! added there appears here with no second edit. A `Config` is also a read-only mapping
//! (`config["dt"]`, `dict(config)`), with the derived `steps`, `parameter_count` and
//! `dimension` among its keys.

use crate::conversions::{value_from_py, value_to_py};
use crate::errors::{wrong_type, OrPyErr, UnknownNameError};
use crate::plant::PyPlant;
use lylatherm_core::fields::Field;
use lylatherm_core::law::PAPER_K_T;
use lylatherm_core::{Case, Config, Preset, TemperatureLaw};
use pyo3::exceptions::PyKeyError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyTuple};

/// The keys a `Config` maps beyond its fields: values derived from them.
const DERIVED: [&str; 3] = lylatherm_core::config::DERIVED_KEYS;

fn unknown_field(config: &Config, key: &str) -> PyErr {
    let mut names: Vec<&str> = Config::FIELDS.iter().map(|f| f.name).collect();
    names.extend(config.declared_parameter_names());
    UnknownNameError::new_err(format!("unknown configuration field {key:?}: allowed {}", names.join(", ")))
}

/// Applies `overrides` (field name to Python value) to `config`: `plant` first, because it
/// resets `x0`, then the rest in order. Validates the result.
pub fn apply_overrides(config: &mut Config, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<()> {
    if let Some(overrides) = overrides {
        let mut items: Vec<(String, Bound<'_, PyAny>)> = Vec::with_capacity(overrides.len());
        for (key, value) in overrides.iter() {
            let key: String = key
                .extract()
                .map_err(|_| wrong_type(key.py(), format!("configuration field names must be strings, got {key:?}")))?;
            items.push((key, value));
        }
        items.sort_by_key(|(key, _)| key != "plant");
        for (key, value) in items {
            if key == "plant" {
                if let Ok(plant) = value.cast::<PyPlant>() {
                    // A plant declared as expressions (issue 47): its declaration, compiled.
                    config.declare(plant.get().declared.clone()).or_py()?;
                    continue;
                }
            }
            if !Config::FIELDS.iter().any(|f| f.name == key)
                && config.declared_parameter_names().contains(&key.as_str())
            {
                // A declared plant's parameter, by its declared name.
                let value = value_from_py(&key, lylatherm_core::fields::Kind::Real, &value)?;
                config.set(&key, value).or_py()?;
                continue;
            }
            let info = Config::FIELDS.iter().find(|f| f.name == key).ok_or_else(|| unknown_field(config, &key))?;
            let value = value_from_py(info.name, info.kind, &value)?;
            config.set(info.name, value).or_py()?;
        }
    }
    config.validate().or_py()
}

/// A validated `Config` from a preset name and a dict of overrides.
pub fn config_from(preset: &str, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Config> {
    let mut config = Config::preset(Preset::from_name(preset).or_py()?);
    apply_overrides(&mut config, overrides)?;
    Ok(config)
}

/// The validated configuration of a closed loop: every gain, size, convention and plant
/// parameter (one property per field), and a read-only mapping of the same.
#[pyclass(module = "lylatherm_env._core", name = "Config", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct PyConfig {
    pub inner: Config,
}

macro_rules! config_class {
    (
        $($name:ident: $ty:ty = $default:expr, $check:expr, $doc:literal;)*
        $(@plant $variant:ident: $Parameters:ident {
            $($lname:ident: $lty:ty = $ldefault:expr, $lcheck:expr, $ldoc:literal;)*
        })*
        $(@block $block:ident: $Block:ident {
            $($bname:ident: $bty:ty = $bdefault:expr, $bcheck:expr, $bdoc:literal;)*
        })*
        $(@scenario $part:ident: $State:ident, $PartBlock:ident {
            $($pname:ident: $pty:ty = $pdefault:expr, $pcheck:expr, $pdoc:literal;)*
        })*
    ) => {
        #[pymethods]
        impl PyConfig {
            /// The preset `preset` ("paper" or "published-code") with `overrides` applied,
            /// validated.
            #[new]
            #[pyo3(signature = (preset = "paper", **overrides))]
            fn new(preset: &str, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
                Ok(Self { inner: config_from(preset, overrides)? })
            }

            $(
                #[doc = $doc]
                #[getter]
                fn $name<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
                    value_to_py(py, Field::to_value(&self.inner.$name))
                }
            )*

            $($(
                #[doc = $ldoc]
                #[doc = ""]
                #[doc = "(Another plant's parameter reads as its table value.)"]
                #[getter]
                fn $lname<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
                    let value = self.inner.plant_parameters.get(stringify!($lname)).expect("a plant's field");
                    value_to_py(py, value)
                }
            )*)*

            $($(
                #[doc = $bdoc]
                #[getter]
                fn $bname<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
                    value_to_py(py, Field::to_value(&self.inner.$block.$bname))
                }
            )*)*

            $($(
                #[doc = $pdoc]
                #[getter]
                fn $pname<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
                    value_to_py(py, Field::to_value(&self.inner.scenario.$part.$pname))
                }
            )*)*

            /// Number of Euler-Maruyama steps of a whole run.
            #[getter]
            fn steps(&self) -> usize {
                self.inner.steps()
            }

            /// Number of network parameters p.
            #[getter]
            fn parameter_count(&self) -> usize {
                self.inner.parameter_count()
            }

            /// The plant's dimension n.
            #[getter]
            fn dimension(&self) -> usize {
                self.inner.dimension()
            }

            /// A copy with `overrides` applied (validated).
            #[pyo3(signature = (**overrides))]
            fn replace(&self, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
                let mut inner = self.inner.clone();
                apply_overrides(&mut inner, overrides)?;
                Ok(Self { inner })
            }

            /// Checks an initial state for this configuration (the plant's length, finite,
            /// `|x0| <= state_bound`), raising the engine's error.
            fn check_initial_state(&self, x0: Vec<f64>) -> PyResult<()> {
                self.inner.check_initial_state(&x0).or_py()
            }

            /// The field names, a declared plant's parameters (after `x0`) and the derived keys.
            fn keys(&self) -> Vec<String> {
                let fields = Config::FIELDS.iter().map(|f| f.name);
                let after_x0 = Config::FIELDS.iter().position(|f| f.name == "x0").map_or(0, |i| i + 1);
                let mut keys: Vec<String> = fields.clone().take(after_x0).map(str::to_owned).collect();
                keys.extend(self.inner.declared_parameter_names().into_iter().map(str::to_owned));
                keys.extend(fields.skip(after_x0).chain(DERIVED).map(str::to_owned));
                keys
            }

            /// The plant declared as expressions this configuration runs (None for a compiled
            /// plant).
            #[getter]
            fn declared_plant(&self) -> Option<PyPlant> {
                use lylatherm_core::plant::PlantConfig;
                self.inner.declared().map(|declared| PyPlant { declared: declared.clone() })
            }

            /// Every key with its value, as a plain dict.
            fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
                let d = PyDict::new(py);
                for key in self.keys() {
                    d.set_item(&key, self.__getitem__(py, &key)?)?;
                }
                Ok(d)
            }

            /// `(key, value)` pairs.
            fn items<'py>(&self, py: Python<'py>) -> PyResult<Vec<(String, Bound<'py, PyAny>)>> {
                self.keys().into_iter().map(|k| { let v = self.__getitem__(py, &k)?; Ok((k, v)) }).collect()
            }

            /// The value of `key`, or `default` when there is no such key.
            #[pyo3(signature = (key, default = None))]
            fn get<'py>(&self, py: Python<'py>, key: &str, default: Option<Bound<'py, PyAny>>) -> PyResult<Bound<'py, PyAny>> {
                match self.__getitem__(py, key) {
                    Ok(v) => Ok(v),
                    Err(_) => Ok(default.unwrap_or_else(|| py.None().into_bound(py))),
                }
            }

            fn __getitem__<'py>(&self, py: Python<'py>, key: &str) -> PyResult<Bound<'py, PyAny>> {
                match key {
                    "steps" => Ok(self.inner.steps().into_pyobject(py)?.into_any()),
                    "parameter_count" => Ok(self.inner.parameter_count().into_pyobject(py)?.into_any()),
                    "dimension" => Ok(self.inner.dimension().into_pyobject(py)?.into_any()),
                    _ => match self.inner.get(key) {
                        Some(value) => value_to_py(py, value),
                        None => Err(PyKeyError::new_err(key.to_owned())),
                    },
                }
            }

            fn __contains__(&self, key: &str) -> bool {
                DERIVED.contains(&key) || self.inner.get(key).is_some()
            }

            fn __len__(&self) -> usize {
                Config::FIELDS.len() + self.inner.declared_parameter_names().len() + DERIVED.len()
            }

            fn __iter__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
                self.keys().into_pyobject(py)?.try_iter().map(|i| i.into_any())
            }

            fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
                // The fields that differ from the paper preset.
                let paper = Config::paper();
                let mut parts = Vec::new();
                for info in Config::FIELDS {
                    let value = self.inner.get(info.name).expect("a listed field");
                    if paper.get(info.name).as_ref() != Some(&value) {
                        parts.push(format!("{}={}", info.name, value_to_py(py, value)?.repr()?));
                    }
                }
                Ok(format!("Config({})", parts.join(", ")))
            }

            /// The configuration as bytes (`config_from_bytes` reads them).
            fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
                PyBytes::new(py, &self.inner.to_bytes())
            }

            /// Pickle support.
            fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
                let restore = py.import("lylatherm_env._core")?.getattr("config_from_bytes")?;
                Ok((restore, PyTuple::new(py, [self.to_bytes(py)])?))
            }
        }
    };
}

lylatherm_core::config_fields!(config_class);

/// A `Config` from `Config.to_bytes()` (checked).
#[pyfunction]
pub fn config_from_bytes(data: &[u8]) -> PyResult<PyConfig> {
    Ok(PyConfig { inner: Config::from_bytes(data).or_py()? })
}

/// The configuration a preset plus overrides resolves to (validated).
#[pyfunction]
#[pyo3(signature = (preset, overrides = None))]
pub fn resolve_config(preset: &str, overrides: Option<Bound<'_, PyDict>>) -> PyResult<PyConfig> {
    Ok(PyConfig { inner: config_from(preset, overrides.as_ref())? })
}

/// The paper's cases S1..S4 as `{name: {coefficient: value}}`, in order (`law::Case`).
fn cases(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let cases = PyDict::new(py);
    for case in Case::ALL {
        let law = PyDict::new(py);
        for (name, value) in TemperatureLaw::COEFFICIENTS.iter().zip(case.law().coefficients()) {
            law.set_item(name, value)?;
        }
        cases.set_item(case.name(), law)?;
    }
    Ok(cases)
}

/// Adds `Config`, `CONFIG_FIELDS`, `CONFIG_SCHEMA`, `CASES`, `PAPER_K_T` and the functions
/// above to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyConfig>()?;
    let names: Vec<&str> = Config::FIELDS.iter().map(|f| f.name).collect();
    m.add("CONFIG_FIELDS", names)?;
    let schema: Vec<(&str, &str, &str)> =
        Config::FIELDS.iter().map(|f| (f.name, f.kind.python_type(), f.doc)).collect();
    m.add("CONFIG_SCHEMA", schema)?;
    m.add("CASES", cases(m.py())?)?;
    m.add("PAPER_K_T", PAPER_K_T)?;
    m.add_function(wrap_pyfunction!(config_from_bytes, m)?)?;
    m.add_function(wrap_pyfunction!(resolve_config, m)?)?;
    Ok(())
}
