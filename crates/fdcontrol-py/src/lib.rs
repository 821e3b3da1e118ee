//! `fdcontrol._core`: the Rust runtime seen from Python. Glue only: convert the arguments,
//! call `fdcontrol-core`, map its errors onto `fdcontrol.errors`.
//!
//! One module per job: [`controller`] (eq. (4), continuous and sampled), [`simulate`] (the
//! plant of eqs. (1)-(3) alone and in closed loop), [`cusum`] (residual evaluation). Batch
//! calls take `(N, width)` float64 arrays of any memory order, release the GIL while they
//! run, and return new C-ordered arrays.

mod controller;
mod convert;
mod cusum;
mod errors;
mod simulate;

use numpy::PyArray2;
use pyo3::prelude::*;

use convert::{matrix_arg, matrix_to_numpy};
use errors::to_pyerr;

/// Two numpy matrices, e.g. `(Ad, Bd)`.
type MatrixPair<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>);

/// Zero-order-hold discretisation of `x' = A x + B u` at sample time `dt` seconds.
///
/// Returns `(Ad, Bd)` with `Ad = e^(A dt)` and `Bd = ∫_0^dt e^(A s) ds B`, read off the
/// exponential of the augmented matrix `[[A, B], [0, 0]] dt`.
#[pyfunction]
#[pyo3(signature = (a, b, dt))]
fn c2d_zoh<'py>(
    py: Python<'py>,
    a: &Bound<'py, PyAny>,
    b: &Bound<'py, PyAny>,
    dt: f64,
) -> PyResult<MatrixPair<'py>> {
    let a = matrix_arg("A", a)?;
    let b = matrix_arg("B", b)?;
    let (ad, bd) = py
        .detach(|| fdcontrol_core::state_space::zoh_matrices(&a, &b, dt))
        .map_err(|e| to_pyerr(py, e))?;
    Ok((matrix_to_numpy(py, &ad), matrix_to_numpy(py, &bd)))
}

/// The extension module `fdcontrol._core`.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(c2d_zoh, m)?)?;
    m.add_class::<controller::PyController>()?;
    m.add_class::<controller::PyDiscreteController>()?;
    m.add_class::<simulate::PyPlant>()?;
    m.add_class::<simulate::PyPlantSimulator>()?;
    m.add_class::<simulate::PyClosedLoop>()?;
    m.add_class::<cusum::PyCusum>()?;
    m.add_function(wrap_pyfunction!(cusum::py_calibrate, m)?)?;
    Ok(())
}
