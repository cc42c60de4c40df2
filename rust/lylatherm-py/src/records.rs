//! Typed read-only records: a pyclass whose getters are declared once, in a table of
//! `name: type = |value, py| expression` rows, and that is also a read-only mapping of the same
//! names (`record["name"]`, `record.keys()`, `record.to_dict()`).

/// Declares a frozen pyclass wrapping `$inner` with one getter per row, the mapping methods,
/// `__repr__`, and the extra methods given after `methods`.
macro_rules! record {
    (
        $(#[doc = $class_doc:literal])*
        struct $py_type:ident($inner:ty) as $name:literal;
        fields {
            $($(#[doc = $doc:literal])* $field:ident: $annotation:literal = |$value:ident, $py:ident| $expr:expr;)*
        }
        methods { $($methods:tt)* }
    ) => {
        $(#[doc = $class_doc])*
        #[pyo3::pyclass(module = "lylatherm_env._core", name = $name, frozen)]
        #[derive(Clone)]
        pub struct $py_type {
            /// The core value this record shows.
            pub inner: $inner,
        }

        #[pyo3::pymethods]
        impl $py_type {
            $(
                $(#[doc = $doc])*
                #[getter]
                #[allow(non_snake_case)]
                fn $field<'py>(&self, py: pyo3::Python<'py>) -> pyo3::PyResult<pyo3::Bound<'py, pyo3::PyAny>> {
                    #[allow(unused_variables)]
                    let ($value, $py) = (&self.inner, py);
                    pyo3::IntoPyObjectExt::into_bound_py_any($expr, py)
                }
            )*

            /// The field names.
            fn keys(&self) -> Vec<&'static str> {
                vec![$(stringify!($field)),*]
            }

            /// Every field with its value, as a plain dict.
            fn to_dict<'py>(&self, py: pyo3::Python<'py>) -> pyo3::PyResult<pyo3::Bound<'py, pyo3::types::PyDict>> {
                let d = pyo3::types::PyDict::new(py);
                $(pyo3::types::PyDictMethods::set_item(&d, stringify!($field), self.$field(py)?)?;)*
                Ok(d)
            }

            fn __getitem__<'py>(&self, py: pyo3::Python<'py>, key: &str) -> pyo3::PyResult<pyo3::Bound<'py, pyo3::PyAny>> {
                match key {
                    $(stringify!($field) => self.$field(py),)*
                    _ => Err(pyo3::exceptions::PyKeyError::new_err(key.to_owned())),
                }
            }

            fn __contains__(&self, key: &str) -> bool {
                [$(stringify!($field)),*].contains(&key)
            }

            fn __repr__(&self, py: pyo3::Python<'_>) -> pyo3::PyResult<String> {
                let mut parts: Vec<String> = Vec::new();
                $(parts.push(format!("{}={}", stringify!($field), $crate::records::short_repr(&self.$field(py)?)?));)*
                Ok(format!("{}({})", $name, parts.join(", ")))
            }

            $($methods)*
        }

        impl $py_type {
            /// The Python annotation of every field (for the stub test).
            #[allow(dead_code)]
            pub const ANNOTATIONS: &'static [(&'static str, &'static str)] = &[$((stringify!($field), $annotation)),*];
        }
    };
}
pub(crate) use record;

/// `repr(value)`, but an array as `array(shape=...)` and a nested record or configuration by its
/// class name only, so that a record's `repr` stays one readable line.
pub fn short_repr(value: &pyo3::Bound<'_, pyo3::PyAny>) -> pyo3::PyResult<String> {
    use pyo3::types::{PyAnyMethods, PyTypeMethods};
    if value.hasattr("shape")? {
        return Ok(format!("array(shape={})", value.getattr("shape")?.repr()?));
    }
    if value.hasattr("keys")? && !value.is_instance_of::<pyo3::types::PyDict>() {
        return Ok(format!("{}(...)", value.get_type().name()?));
    }
    Ok(value.repr()?.to_string())
}
