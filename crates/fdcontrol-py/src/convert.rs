//! The one place where Python values become Rust values and back.
//!
//! numpy arrays may be C- or F-ordered (or strided); they are read through an `ndarray`
//! view. Matrices are copied once into the column-major `DMatrix`. Time series (`N` samples
//! as rows) are used in place when C-contiguous, which is the row-major, sample-major layout
//! of the core, and copied once otherwise ([`contiguous`]). Every error names the argument
//! and what was expected.

use std::borrow::Cow;

use fdcontrol_core::{Discretization, MAX_WORK_ENTRIES, METHODS};
use nalgebra::DMatrix;
use numpy::ndarray::{Array2, ArrayView2};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyReadwriteArray2,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use crate::errors::{Failure, py_error};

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

/// The error for an argument that is not what `want` describes (e.g. "a 2-D float64
/// array"): `ShapeError` for an array of another number of dimensions than `ndim`,
/// `InputError` for another dtype or a value that is not a numpy array.
fn not_an_array(name: &str, obj: &Bound<'_, PyAny>, ndim: usize, want: &str) -> PyErr {
    let py = obj.py();
    let found_ndim = obj.getattr("ndim").and_then(|v| v.extract::<usize>());
    let dtype = obj.getattr("dtype").map(|d| d.to_string());
    match (found_ndim, dtype) {
        (Ok(found), Ok(_)) if found != ndim => py_error(
            py,
            "ShapeError",
            format!("`{name}` must be {want}; got {found} dimensions"),
        ),
        (Ok(_), Ok(dtype)) => py_error(
            py,
            "InputError",
            format!("`{name}` must be {want}; got dtype {dtype}"),
        ),
        _ => py_error(
            py,
            "InputError",
            format!(
                "`{name}` must be {want} (a numpy array); got {}",
                type_name(obj)
            ),
        ),
    }
}

/// Name of the Python type of `obj`.
fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".to_owned())
}

/// Read access to a float64 array, or an `InputError` naming the argument.
fn readonly<'py, D: numpy::ndarray::Dimension>(
    name: &str,
    array: &Bound<'py, numpy::PyArray<f64, D>>,
) -> PyResult<numpy::PyReadonlyArray<'py, f64, D>> {
    array.try_readonly().map_err(|e| {
        py_error(
            array.py(),
            "InputError",
            format!("`{name}` cannot be read: {e}"),
        )
    })
}

/// Reads argument `name` as a 2-D float64 numpy array of any memory order.
///
/// Anything else raises `fdcontrol.errors.ShapeError` (wrong number of dimensions) or
/// `InputError` (wrong type or dtype), naming the argument and what was found.
///
/// The shape is checked against [`MAX_WORK_ENTRIES`] before anything is copied, so a view
/// that holds little memory but claims a huge shape (`np.broadcast_to(x, (6, 2**40))`, zero
/// strides) is a `ShapeError`, not an allocation that aborts the interpreter.
pub fn matrix_arg(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<DMatrix<f64>> {
    let array = obj
        .cast::<PyArray2<f64>>()
        .map_err(|_| not_an_array(name, obj, 2, "a 2-D float64 array"))?;
    let (rows, cols) = (array.shape()[0], array.shape()[1]);
    if rows.checked_mul(cols).is_none_or(|n| n > MAX_WORK_ENTRIES) {
        return Err(py_error(
            obj.py(),
            "ShapeError",
            format!(
                "`{name}` has shape ({rows}, {cols}): more than the budget of \
                 {MAX_WORK_ENTRIES} entries per matrix"
            ),
        ));
    }
    Ok(matrix_from_numpy(&readonly(name, array)?))
}

/// The shape of a 2-D numpy array without reading it (`(0, 0)` for anything else, which
/// [`matrix_arg`] then refuses with its own message).
pub fn shape_of(obj: &Bound<'_, PyAny>) -> (usize, usize) {
    obj.cast::<PyArray2<f64>>()
        .map_or((0, 0), |a| (a.shape()[0], a.shape()[1]))
}

/// A required size: the number and what it is, e.g. `(4, "ny")`.
pub type Size<'a> = (usize, &'a str);

/// Reads argument `name` as a 1-D float64 numpy array (any stride), of length `len` when
/// given; returns a copy of its entries.
pub fn vector_arg(name: &str, obj: &Bound<'_, PyAny>, len: Option<Size<'_>>) -> PyResult<Vec<f64>> {
    let want = match len {
        Some((n, meaning)) => format!("a 1-D float64 array of shape ({n},) ({meaning})"),
        None => "a 1-D float64 array".to_owned(),
    };
    let array = obj
        .cast::<PyArray1<f64>>()
        .map_err(|_| not_an_array(name, obj, 1, &want))?;
    let array = readonly(name, array)?;
    let found = array.len();
    if let Some((n, meaning)) = len
        && found != n
    {
        return Err(py_error(
            obj.py(),
            "ShapeError",
            format!("`{name}` has shape ({found},), expected ({n},) ({meaning})"),
        ));
    }
    Ok(array.as_array().iter().copied().collect())
}

/// Reads argument `name` as a time series: a 2-D float64 numpy array of any memory order
/// with one sample per row. `rows` (when given) is the required number of samples, `cols`
/// (when given) the required number of channels; the error for a mismatch spells out the
/// expected shape, e.g. "expected (N, 4) (N samples x ny = 4)".
pub fn series_arg<'py>(
    name: &str,
    obj: &Bound<'py, PyAny>,
    rows: Option<Size<'_>>,
    cols: Option<Size<'_>>,
) -> PyResult<PyReadonlyArray2<'py, f64>> {
    let (row_dim, row_words) = match rows {
        Some((n, meaning)) => (n.to_string(), format!("N = {n} samples {meaning}")),
        None => ("N".to_owned(), "N samples".to_owned()),
    };
    let (col_dim, col_words) = match cols {
        Some((n, meaning)) => (n.to_string(), format!("{meaning} = {n}")),
        None => ("channels".to_owned(), "any number of channels".to_owned()),
    };
    let expected = format!("({row_dim}, {col_dim}) ({row_words} x {col_words})");
    let array = obj
        .cast::<PyArray2<f64>>()
        .map_err(|_| not_an_array(name, obj, 2, &format!("a 2-D float64 array {expected}")))?;
    let array = readonly(name, array)?;
    let (found_rows, found_cols) = (array.shape()[0], array.shape()[1]);
    let rows_ok = rows.is_none_or(|(n, _)| n == found_rows);
    let cols_ok = cols.is_none_or(|(n, _)| n == found_cols);
    if !(rows_ok && cols_ok) {
        return Err(py_error(
            obj.py(),
            "ShapeError",
            format!("`{name}` has shape ({found_rows}, {found_cols}), expected {expected}"),
        ));
    }
    Ok(array)
}

/// The samples of `view` as one row-major slice: `view`'s own memory when it is C-contiguous
/// (no copy), otherwise a copy in row-major order. Needs no GIL.
pub fn contiguous<'a>(
    name: &'static str,
    view: &ArrayView2<'a, f64>,
) -> Result<Cow<'a, [f64]>, Failure> {
    if let Some(slice) = view.to_slice() {
        return Ok(Cow::Borrowed(slice));
    }
    let mut copy = Vec::new();
    copy.try_reserve_exact(view.len())
        .map_err(|_| Failure::Memory {
            name,
            len: Some(view.len()),
        })?;
    copy.extend(view.iter().copied());
    Ok(Cow::Owned(copy))
}

/// A new zeroed C-ordered float64 array of shape `(rows, cols)`, allocated by numpy.
///
/// `numpy.zeros` takes its memory from `calloc`, so a large output is not written twice
/// (zeroed, then filled): its pages are zero until the runtime writes them.
pub fn new_series(py: Python<'_>, rows: usize, cols: usize) -> PyResult<Bound<'_, PyArray2<f64>>> {
    let array = py.import("numpy")?.call_method1("zeros", ((rows, cols),))?;
    Ok(array.cast_into::<PyArray2<f64>>()?)
}

/// Exclusive write access to an array made by [`new_series`].
pub fn writable<'py>(
    name: &str,
    array: &Bound<'py, PyArray2<f64>>,
) -> PyResult<PyReadwriteArray2<'py, f64>> {
    array.try_readwrite().map_err(|e| {
        py_error(
            array.py(),
            "InputError",
            format!("`{name}` cannot be written: {e}"),
        )
    })
}

/// The row-major memory of a C-contiguous array from [`writable`].
pub fn slice_mut<'a>(
    name: &str,
    array: &'a mut PyReadwriteArray2<'_, f64>,
) -> PyResult<&'a mut [f64]> {
    let py = array.py();
    array
        .as_slice_mut()
        .map_err(|e| py_error(py, "InputError", format!("`{name}` cannot be written: {e}")))
}

/// Copies a slice into a new 1-D numpy array.
pub fn vector_to_numpy<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v)
}

/// Reads argument `name` as a real number (a Python `float`, `int` or anything with
/// `__float__`), or raises `InputError`.
pub fn float_arg(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<f64> {
    obj.extract::<f64>().map_err(|_| {
        py_error(
            obj.py(),
            "InputError",
            format!("`{name}` must be a real number; got {}", type_name(obj)),
        )
    })
}

/// Reads argument `name` as a `bool`, or raises `InputError`.
pub fn bool_arg(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<bool> {
    obj.extract::<bool>().map_err(|_| {
        py_error(
            obj.py(),
            "InputError",
            format!("`{name}` must be True or False; got {}", type_name(obj)),
        )
    })
}

/// Reads the argument `method`: `"zoh"` (exact zero-order hold) or `"rk4"` (one classical
/// Runge-Kutta step per sample); anything else raises `ParameterError`.
pub fn method_arg(obj: &Bound<'_, PyAny>) -> PyResult<Discretization> {
    match obj
        .extract::<&str>()
        .ok()
        .and_then(Discretization::from_name)
    {
        Some(method) => Ok(method),
        None => {
            let shown = obj
                .repr()
                .map(|r| r.to_string())
                .unwrap_or_else(|_| type_name(obj));
            Err(py_error(
                obj.py(),
                "ParameterError",
                format!(
                    "`method` = {shown} is invalid: expected \"{}\" or \"{}\"",
                    METHODS[0], METHODS[1]
                ),
            ))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use numpy::PyUntypedArrayMethods;

    #[test]
    fn c_and_fortran_ordered_arrays_convert_alike() {
        crate::test_python();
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
        crate::test_python();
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

    /// `numpy.<f>(*args)`.
    fn np_call<'py>(
        py: Python<'py>,
        f: &str,
        args: impl pyo3::call::PyCallArgs<'py>,
    ) -> Bound<'py, PyAny> {
        py.import("numpy").unwrap().call_method1(f, args).unwrap()
    }

    /// `numpy.arange(rows * cols, dtype=float).reshape(rows, cols)`.
    fn grid<'py>(py: Python<'py>, rows: usize, cols: usize) -> Bound<'py, PyAny> {
        np_call(py, "arange", ((rows * cols) as f64,))
            .call_method1("reshape", (rows, cols))
            .unwrap()
    }

    fn message(py: Python<'_>, err: &PyErr) -> String {
        err.value(py).to_string()
    }

    fn class(py: Python<'_>, err: &PyErr) -> String {
        err.get_type(py).name().unwrap().to_string()
    }

    #[test]
    fn vectors_of_any_stride_and_named_length_errors() {
        crate::test_python();
        Python::attach(|py| {
            let strided = np_call(py, "arange", (6.0,))
                .get_item(pyo3::types::PySlice::new(py, 0, 6, 2))
                .unwrap();
            assert_eq!(
                vector_arg("x0", &strided, Some((3, "n"))).unwrap(),
                vec![0.0, 2.0, 4.0]
            );
            assert_eq!(vector_arg("k", &strided, None).unwrap().len(), 3);
            let err = vector_arg("x0", &strided, Some((4, "n"))).unwrap_err();
            assert_eq!(message(py, &err), "`x0` has shape (3,), expected (4,) (n)");
            let err = vector_arg("y", &grid(py, 1, 4), Some((4, "ny"))).unwrap_err();
            assert!(err.is_instance_of::<pyo3::exceptions::PyValueError>(py));
            let text = message(py, &err);
            assert!(text.contains("`y`") && text.contains("(4,)"), "{text}");
            assert!(text.contains("2 dimensions"), "{text}");
            let ints = np_call(py, "arange", (3,));
            let err = vector_arg("r", &ints, Some((3, "nr"))).unwrap_err();
            assert!(message(py, &err).contains("int64"));
            let float = pyo3::types::PyFloat::new(py, 1.0).into_any();
            let err = vector_arg("r", &float, None).unwrap_err();
            assert!(message(py, &err).contains("got float"));
        });
    }

    #[test]
    fn series_are_borrowed_when_c_ordered_and_copied_row_major_otherwise() {
        crate::test_python();
        Python::attach(|py| {
            let c_order = grid(py, 3, 2);
            let f_order = np_call(py, "asfortranarray", (&c_order,));
            let transposed = grid(py, 2, 3).getattr("T").unwrap();
            let want_c = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0];
            let want_t = [0.0, 3.0, 1.0, 4.0, 2.0, 5.0];
            for (obj, want, borrowed) in [
                (&c_order, &want_c, true),
                (&f_order, &want_c, false),
                (&transposed, &want_t, false),
            ] {
                let series = series_arg("y", obj, None, Some((2, "ny"))).unwrap();
                let view = series.as_array();
                let rows = contiguous("y", &view).unwrap();
                assert_eq!(matches!(rows, Cow::Borrowed(_)), borrowed);
                assert_eq!(&rows[..], &want[..]);
            }
        });
    }

    #[test]
    fn series_errors_spell_out_the_expected_shape() {
        crate::test_python();
        Python::attach(|py| {
            let err = series_arg("y", &grid(py, 3, 2), None, Some((4, "ny"))).unwrap_err();
            assert_eq!(class(py, &err), "ShapeError");
            assert_eq!(
                message(py, &err),
                "`y` has shape (3, 2), expected (N, 4) (N samples x ny = 4)"
            );
            let err =
                series_arg("f", &grid(py, 3, 2), Some((5, "as `d`")), Some((2, "nf"))).unwrap_err();
            assert_eq!(
                message(py, &err),
                "`f` has shape (3, 2), expected (5, 2) (N = 5 samples as `d` x nf = 2)"
            );
            let one_d = np_call(py, "zeros", (4,));
            let err = series_arg("y", &one_d, None, Some((4, "ny"))).unwrap_err();
            assert_eq!(class(py, &err), "ShapeError");
            assert!(message(py, &err).contains("(N, 4)"));
            let float32 = grid(py, 2, 2).call_method1("astype", ("float32",)).unwrap();
            let err = series_arg("r", &float32, None, None).unwrap_err();
            assert_eq!(class(py, &err), "InputError");
            assert!(message(py, &err).contains("float32"));
            let empty = np_call(py, "zeros", ((0, 4),));
            let series = series_arg("y", &empty, None, Some((4, "ny"))).unwrap();
            assert!(contiguous("y", &series.as_array()).unwrap().is_empty());
        });
    }

    #[test]
    fn new_series_are_zeroed_writable_and_c_ordered() {
        crate::test_python();
        Python::attach(|py| {
            let out = new_series(py, 2, 3).unwrap();
            assert_eq!(out.shape(), &[2, 3]);
            assert!(out.is_c_contiguous());
            {
                let mut guard = writable("u", &out).unwrap();
                let slice = slice_mut("u", &mut guard).unwrap();
                assert_eq!(slice, &[0.0; 6]);
                slice[3] = 4.0;
                assert!(writable("u", &out).is_err());
            }
            assert_eq!(out.readonly().as_array()[[1, 0]], 4.0);
            let empty = new_series(py, 0, 2).unwrap();
            let mut guard = writable("r", &empty).unwrap();
            assert!(slice_mut("r", &mut guard).unwrap().is_empty());
        });
    }

    #[test]
    fn copies_that_cannot_be_allocated_are_memory_failures() {
        crate::test_python();
        Python::attach(|py| {
            // A broadcast view: 2^58 logical entries (2^61 bytes) of one float, never
            // materialised; its row-major copy cannot be allocated.
            let huge = np_call(py, "broadcast_to", (0.0, (1_usize << 56, 4)));
            let series = series_arg("y", &huge, None, Some((4, "ny"))).unwrap();
            let err = contiguous("y", &series.as_array()).unwrap_err();
            assert_eq!(
                err,
                Failure::Memory {
                    name: "y",
                    len: Some(1 << 58)
                }
            );
        });
    }

    #[test]
    fn scalars_and_methods_name_the_argument() {
        crate::test_python();
        Python::attach(|py| {
            let text = pyo3::types::PyString::new(py, "0.1").into_any();
            let int = 3_i64.into_pyobject(py).unwrap().into_any();
            assert_eq!(float_arg("dt", &int).unwrap(), 3.0);
            let err = float_arg("dt", &text).unwrap_err();
            assert_eq!(class(py, &err), "InputError");
            assert_eq!(message(py, &err), "`dt` must be a real number; got str");
            assert!(bool_arg("reset", &int).is_err());
            let yes = pyo3::types::PyBool::new(py, true).to_owned().into_any();
            assert!(bool_arg("reset", &yes).unwrap());
            for (name, want) in [("zoh", Discretization::Zoh), ("rk4", Discretization::Rk4)] {
                let obj = pyo3::types::PyString::new(py, name).into_any();
                assert_eq!(method_arg(&obj).unwrap(), want);
            }
            let bad = pyo3::types::PyString::new(py, "euler").into_any();
            let err = method_arg(&bad).unwrap_err();
            assert_eq!(class(py, &err), "ParameterError");
            assert_eq!(
                message(py, &err),
                "`method` = 'euler' is invalid: expected \"zoh\" or \"rk4\""
            );
            assert!(message(py, &method_arg(&int).unwrap_err()).contains("= 3 is invalid"));
        });
    }
}
