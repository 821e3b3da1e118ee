//! Maps errors onto the exception classes of `fdcontrol.errors`.

use fdcontrol_core::CoreError;
use pyo3::exceptions::{PyMemoryError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyType;

/// Name of the `fdcontrol.errors` class that stands for this error.
fn class_name(err: &CoreError) -> &'static str {
    match err {
        CoreError::Shape { .. } | CoreError::Length { .. } => "ShapeError",
        CoreError::NonFinite { .. } => "NonFiniteError",
        CoreError::Parameter { .. } => "ParameterError",
        CoreError::Singular { .. } => "SingularMatrixError",
        // A kind added to the core later: still an input error of fdcontrol's.
        _ => "InputError",
    }
}

/// An exception of class `fdcontrol.errors.<class>` carrying `message`.
///
/// Falls back to a plain `ValueError` with the same message should `fdcontrol.errors` be
/// unavailable, so an error is never lost.
pub fn py_error(py: Python<'_>, class: &str, message: String) -> PyErr {
    let class = py
        .import("fdcontrol.errors")
        .and_then(|module| module.getattr(class))
        .and_then(|obj| obj.cast_into::<PyType>().map_err(PyErr::from));
    match class {
        Ok(class) => PyErr::from_type(class, message),
        Err(_) => PyValueError::new_err(message),
    }
}

/// Turns a core error into the matching `fdcontrol.errors` exception (all are `ValueError`s).
pub fn to_pyerr(py: Python<'_>, err: CoreError) -> PyErr {
    py_error(py, class_name(&err), err.to_string())
}

/// What can go wrong while the GIL is released: an error of the core, or an output buffer
/// that cannot be allocated. Turned into a Python exception by [`Failure::into_pyerr`] once
/// the GIL is held again.
#[derive(Debug, Clone, PartialEq)]
pub enum Failure {
    /// An error of `fdcontrol-core`.
    Core(CoreError),
    /// `len` values of the array `name` cannot be allocated (or `len` overflows).
    Memory {
        /// Name of the array, e.g. `"u"`.
        name: &'static str,
        /// Number of `f64` values requested, `None` when the count itself overflows.
        len: Option<usize>,
    },
}

impl From<CoreError> for Failure {
    fn from(err: CoreError) -> Self {
        Failure::Core(err)
    }
}

impl Failure {
    /// The matching Python exception: a `fdcontrol.errors` class for core errors, a
    /// `MemoryError` naming the array for allocation failures.
    pub fn into_pyerr(self, py: Python<'_>) -> PyErr {
        match self {
            Failure::Core(err) => to_pyerr(py, err),
            Failure::Memory {
                name,
                len: Some(len),
            } => PyMemoryError::new_err(format!(
                "`{name}` needs {len} float64 values, which cannot be allocated"
            )),
            Failure::Memory { name, len: None } => PyMemoryError::new_err(format!(
                "`{name}` would need more float64 values than fit in memory"
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn core_errors_become_value_errors_of_the_right_class() {
        crate::test_python();
        Python::attach(|py| {
            let have_package = py.import("fdcontrol.errors").is_ok();
            let cases = [
                (CoreError::shape("b_y", 3, 2, "10x4"), "ShapeError"),
                (CoreError::length("y", 3, "4 (ny)"), "ShapeError"),
                (
                    CoreError::parameter("dt", -1.0, "must be > 0"),
                    "ParameterError",
                ),
                (
                    CoreError::Singular {
                        what: "I - D*d".into(),
                    },
                    "SingularMatrixError",
                ),
            ];
            for (err, class) in cases {
                let message = err.to_string();
                let pyerr = to_pyerr(py, err);
                assert!(pyerr.is_instance_of::<PyValueError>(py));
                assert_eq!(pyerr.value(py).to_string(), message);
                let type_name = pyerr.get_type(py).name().unwrap().to_string();
                if have_package {
                    assert_eq!(type_name, class);
                } else {
                    assert_eq!(type_name, "ValueError");
                }
            }
        });
    }

    #[test]
    fn failures_map_to_their_exceptions() {
        crate::test_python();
        Python::attach(|py| {
            let core = Failure::from(CoreError::length("y", 3, "4 (ny)")).into_pyerr(py);
            assert!(core.is_instance_of::<PyValueError>(py));
            assert_eq!(
                core.value(py).to_string(),
                "`y` has length 3, expected 4 (ny)"
            );
            let sized = Failure::Memory {
                name: "u",
                len: Some(7),
            }
            .into_pyerr(py);
            assert!(sized.is_instance_of::<PyMemoryError>(py));
            assert!(sized.value(py).to_string().contains("`u` needs 7 float64"));
            let overflow = Failure::Memory {
                name: "r",
                len: None,
            }
            .into_pyerr(py);
            assert!(overflow.is_instance_of::<PyMemoryError>(py));
            assert!(overflow.value(py).to_string().contains("`r`"));
        });
    }
}
