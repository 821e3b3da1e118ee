//! Maps errors onto the exception classes of `fdcontrol.errors`.

use fdcontrol_core::CoreError;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyType;

/// Name of the `fdcontrol.errors` class that stands for this error.
fn class_name(err: &CoreError) -> &'static str {
    match err {
        CoreError::Shape { .. } | CoreError::Length { .. } => "ShapeError",
        CoreError::NonFinite { .. } => "NonFiniteError",
        CoreError::Parameter { .. } => "ParameterError",
        CoreError::Singular { .. } => "SingularMatrixError",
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn core_errors_become_value_errors_of_the_right_class() {
        Python::initialize();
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
}
