//! The one place where numpy arrays become nalgebra matrices and back.
//!
//! numpy arrays may be C- or F-ordered (or strided); they are read through an `ndarray`
//! view, so nothing is copied before the single copy into the column-major `DMatrix`.

use nalgebra::DMatrix;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyArrayMethods, PyReadonlyArray2};
use pyo3::prelude::*;

use crate::errors::py_error;

/// Copies a 2-D float64 numpy array into a `DMatrix`.
pub fn matrix_from_numpy(array: &PyReadonlyArray2<'_, f64>) -> DMatrix<f64> {
    let view = array.as_array();
    let (rows, cols) = view.dim();
    DMatrix::from_fn(rows, cols, |i, j| view[[i, j]])
}

/// Copies a `DMatrix` into a new C-ordered numpy array.
pub fn matrix_to_numpy<'py>(py: Python<'py>, m: &DMatrix<f64>) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m[(i, j)]).into_pyarray(py)
}

/// Reads argument `name` as a 2-D float64 numpy array of any memory order.
///
/// Anything else raises `fdcontrol.errors.ShapeError` (wrong number of dimensions) or
/// `InputError` (wrong type or dtype), naming the argument and what was found.
pub fn matrix_arg(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<DMatrix<f64>> {
    let py = obj.py();
    if let Ok(array) = obj.cast::<PyArray2<f64>>() {
        let readonly = array
            .try_readonly()
            .map_err(|e| py_error(py, "InputError", format!("`{name}` cannot be read: {e}")))?;
        return Ok(matrix_from_numpy(&readonly));
    }
    let ndim = obj.getattr("ndim").and_then(|v| v.extract::<usize>());
    let dtype = obj.getattr("dtype").map(|d| d.to_string());
    Err(match (ndim, dtype) {
        (Ok(ndim), Ok(_)) if ndim != 2 => py_error(
            py,
            "ShapeError",
            format!("`{name}` must be a 2-D float64 array; got {ndim} dimensions"),
        ),
        (Ok(_), Ok(dtype)) => py_error(
            py,
            "InputError",
            format!("`{name}` must be a 2-D float64 array; got dtype {dtype}"),
        ),
        _ => {
            let type_name = obj
                .get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_else(|_| "?".to_owned());
            py_error(
                py,
                "InputError",
                format!("`{name}` must be a 2-D float64 numpy array; got {type_name}"),
            )
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use numpy::PyUntypedArrayMethods;

    #[test]
    fn c_and_fortran_ordered_arrays_convert_alike() {
        Python::initialize();
        Python::attach(|py| {
            let np = py.import("numpy").unwrap();
            let c_order = np
                .call_method1("arange", (6.0,))
                .unwrap()
                .call_method1("reshape", (2, 3))
                .unwrap();
            let f_order = np.call_method1("asfortranarray", (&c_order,)).unwrap();
            let strided = np
                .call_method1("arange", (12.0,))
                .unwrap()
                .call_method1("reshape", (2, 6))
                .unwrap()
                .get_item((
                    pyo3::types::PySlice::full(py),
                    pyo3::types::PySlice::new(py, 0, 6, 2),
                ))
                .unwrap();
            let want = [
                DMatrix::from_row_slice(2, 3, &[0., 1., 2., 3., 4., 5.]),
                DMatrix::from_row_slice(2, 3, &[0., 1., 2., 3., 4., 5.]),
                DMatrix::from_row_slice(2, 3, &[0., 2., 4., 6., 8., 10.]),
            ];
            for (obj, want) in [c_order, f_order, strided].into_iter().zip(want) {
                let m = matrix_arg("x", &obj).unwrap();
                assert_eq!(m, want);
                let back = matrix_to_numpy(py, &m);
                assert_eq!(back.shape(), &[2, 3]);
                assert!(back.is_c_contiguous());
                let array: PyReadonlyArray2<'_, f64> = obj.extract().unwrap();
                assert_eq!(back.readonly().as_array(), array.as_array());
            }
        });
    }

    #[test]
    fn wrong_dimensions_dtype_or_type_name_the_argument() {
        Python::initialize();
        Python::attach(|py| {
            let np = py.import("numpy").unwrap();
            let one_d = np.call_method1("zeros", (3,)).unwrap();
            let ints = np
                .call_method1("eye", (2,))
                .unwrap()
                .call_method1("astype", ("int64",))
                .unwrap();
            let list = pyo3::types::PyList::new(py, [1.0, 2.0]).unwrap().into_any();
            for (obj, needle) in [(one_d, "1 dimensions"), (ints, "int64"), (list, "list")] {
                let err = matrix_arg("b_y", &obj).unwrap_err();
                let message = err.value(py).to_string();
                assert!(message.contains("`b_y`"), "{message}");
                assert!(message.contains(needle), "{message}");
                assert!(err.is_instance_of::<pyo3::exceptions::PyValueError>(py));
            }
        });
    }
}
