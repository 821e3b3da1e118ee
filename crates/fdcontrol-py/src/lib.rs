//! `fdcontrol._core`: the Rust runtime seen from Python. Glue only: convert the arguments,
//! call `fdcontrol-core` and `fdcontrol-file`, map their errors onto `fdcontrol.errors`.
//!
//! One module per job: `controller` (eq. (4), continuous and sampled), `scheduled` (the
//! sampled controller scheduled on a measured parameter), `simulate` (the plant
//! of eqs. (1)-(3) alone and in closed loop), `sensor_faults` (closed-loop runs with faulty
//! sensors), `cusum` (residual evaluation), `file` and `document` (the controller file),
//! `convert` and `json` (Python values to Rust and back), `errors` (the exceptions), `replay` (`fdcontrol replay`: the replay of `fdcontrol-cli`), `columns` (the
//! same replay of numpy columns, for the fleet replay of Parquet logs).
//! Batch calls take `(N, width)` float64 arrays of any memory order, release the GIL while
//! they run, and return new C-ordered arrays.
#![deny(missing_docs)]

mod columns;
mod controller;
mod convert;
mod cusum;
mod document;
mod errors;
mod file;
mod json;
mod replay;
mod scheduled;
mod sensor_faults;
mod shared;
mod simulate;

use fdcontrol_core::{
    ALGEBRAIC_LOOP_RCOND, CONTROLLER_MATRIX_NAMES, Discretization, METHODS, SAMPLES_RULE,
};
use fdcontrol_file::{
    DISCRETE_DESIGN, DT_MATCH_RTOL, FORMAT, MAX_FILE_BYTES, MAX_PROVENANCE_DEPTH, SCHEDULE_VERSION,
    SUPPORTED_VERSIONS, VERSION,
};
use numpy::PyArray2;
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use convert::{float_arg, matrix_arg, matrix_to_numpy, method_arg, shape_of};
use errors::to_pyerr;

/// Two numpy matrices, e.g. `(Ad, Bd)`.
type MatrixPair<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>);

/// `(Ad, Bd)` of `x' = A x + B w` with `w` held over a sample of `dt` seconds, by `method`
/// ("zoh": `Ad = e^(A dt)`, `Bd = ∫_0^dt e^(A s) ds B`; "rk4": one classical Runge-Kutta
/// step), through the core's one discretisation.
#[pyfunction]
#[pyo3(signature = (a, b, dt, method))]
fn discretize<'py>(
    py: Python<'py>,
    a: &Bound<'py, PyAny>,
    b: &Bound<'py, PyAny>,
    dt: &Bound<'py, PyAny>,
    method: &Bound<'py, PyAny>,
) -> PyResult<MatrixPair<'py>> {
    let method = method_arg(method)?;
    discretize_with(py, a, b, float_arg("dt", dt)?, method)
}

/// Zero-order-hold discretisation of `x' = A x + B u` at sample time `dt` seconds:
/// `discretize(a, b, dt, "zoh")`.
#[pyfunction]
#[pyo3(signature = (a, b, dt))]
fn c2d_zoh<'py>(
    py: Python<'py>,
    a: &Bound<'py, PyAny>,
    b: &Bound<'py, PyAny>,
    dt: &Bound<'py, PyAny>,
) -> PyResult<MatrixPair<'py>> {
    discretize_with(py, a, b, float_arg("dt", dt)?, Discretization::Zoh)
}

fn discretize_with<'py>(
    py: Python<'py>,
    a: &Bound<'py, PyAny>,
    b: &Bound<'py, PyAny>,
    dt: f64,
    method: Discretization,
) -> PyResult<MatrixPair<'py>> {
    let (n, m) = (shape_of(a).0, shape_of(b).1);
    fdcontrol_core::check_discretization_work(n, m, method).map_err(|e| to_pyerr(py, e))?;
    let a = matrix_arg("A", a)?;
    let b = matrix_arg("B", b)?;
    let (ad, bd) = py
        .detach(|| fdcontrol_core::discretize(&a, &b, dt, method))
        .map_err(|e| to_pyerr(py, e))?;
    Ok((matrix_to_numpy(py, &ad), matrix_to_numpy(py, &bd)))
}

/// The constants defined once in Rust and shared with Python.
fn add_constants(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("SAMPLES_RULE", SAMPLES_RULE)?;
    m.add("FILE_FORMAT", FORMAT)?;
    m.add("FILE_VERSION", VERSION)?;
    m.add("FILE_SCHEDULE_VERSION", SCHEDULE_VERSION)?;
    m.add("FILE_VERSIONS", PyTuple::new(py, SUPPORTED_VERSIONS)?)?;
    m.add("DT_MATCH_RTOL", DT_MATCH_RTOL)?;
    m.add("MAX_CONTROLLER_FILE_BYTES", MAX_FILE_BYTES)?;
    m.add("MAX_PROVENANCE_DEPTH", MAX_PROVENANCE_DEPTH)?;
    m.add("MAX_WORK_ENTRIES", fdcontrol_core::MAX_WORK_ENTRIES)?;
    m.add("MAX_EXPM_ORDER", fdcontrol_core::MAX_EXPM_ORDER)?;
    m.add("ALGEBRAIC_LOOP_RCOND", ALGEBRAIC_LOOP_RCOND)?;
    m.add(
        "CONTROLLER_MATRIX_NAMES",
        PyTuple::new(py, CONTROLLER_MATRIX_NAMES)?,
    )?;
    m.add("METHODS", PyTuple::new(py, METHODS)?)?;
    m.add("DISCRETE_DESIGN", DISCRETE_DESIGN)?;
    Ok(())
}

/// The extension module `fdcontrol._core`.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    add_constants(m)?;
    m.add_function(wrap_pyfunction!(discretize, m)?)?;
    m.add_function(wrap_pyfunction!(c2d_zoh, m)?)?;
    m.add_function(wrap_pyfunction!(file::parse_controller_file, m)?)?;
    m.add_function(wrap_pyfunction!(file::write_controller_file, m)?)?;
    m.add_class::<controller::PyObserverController>()?;
    m.add_class::<controller::PyDiscreteController>()?;
    m.add_class::<scheduled::PyScheduledController>()?;
    m.add_class::<simulate::PyPlant>()?;
    m.add_class::<simulate::PyPlantSimulator>()?;
    m.add_class::<simulate::PyClosedLoop>()?;
    m.add_function(wrap_pyfunction!(sensor_faults::run_with_sensor_faults, m)?)?;
    m.add_class::<cusum::PyCusum>()?;
    m.add_function(wrap_pyfunction!(cusum::py_calibrate, m)?)?;
    m.add_function(wrap_pyfunction!(replay::replay_main, m)?)?;
    m.add_function(wrap_pyfunction!(columns::replay_columns, m)?)?;
    Ok(())
}

/// Test support: starts the embedded interpreter with the packages of an activated virtual
/// environment. An embedded interpreter does not see a venv (its executable is the test
/// binary, not the venv's `python`), so `$VIRTUAL_ENV`'s site-packages (and its `.pth` files)
/// are added as `python -m venv` would; without `$VIRTUAL_ENV` nothing changes.
#[cfg(test)]
pub(crate) fn test_python() {
    Python::initialize();
    Python::attach(|py| {
        let code = c"import os, site, sys
venv = os.environ.get('VIRTUAL_ENV')
if venv:
    version = f'python{sys.version_info[0]}.{sys.version_info[1]}'
    site.addsitedir(os.path.join(venv, 'lib', version, 'site-packages'))
";
        if let Err(err) = py.run(code, None, None) {
            err.print(py);
        }
    });
}
