//! The controller file seen from Python: `parse_controller_file` (text to plain Python data)
//! and `write_controller_file` (that data to the text), both through `fdcontrol-file`, every
//! problem a `fdcontrol.errors.ControllerFileError`.

use fdcontrol_core::ControllerMatrices;
use fdcontrol_file::{ControllerFile, FORMAT, FileError, Schedule, Signal};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};

use crate::convert::matrix_to_numpy;
use crate::document::file_from_py;
use crate::errors::py_error;
use crate::json::object_to_py;

/// A file error as a `fdcontrol.errors.ControllerFileError` with `message`.
fn file_error(py: Python<'_>, message: String) -> PyErr {
    py_error(py, "ControllerFileError", message)
}

/// Reads and validates the controller file `text` (format version 1) with the strict reader
/// of `fdcontrol-replay`, and returns it as plain Python data:
///
/// `{"format": str, "version": int, "continuous": {name: (rows, cols) float64 array} | None,
/// "discrete": {"dt": seconds, "method": "zoh" | "rk4", "matrices": {name: array}} | None,
/// "schedule": {"parameter": str, "signal": str, "unit": str, "breakpoints": [float], "dt":
/// seconds, "method": str, "discrete": [{name: array}]} | None,
/// "signals": {"y" | "u" | "r": [{"name": str, "unit": str}]}, "cusum": [{"mu0", "sigma",
/// "k", "h", "reset", "head_start"}] | None, "provenance": dict}`, the matrices named as in
/// `CONTROLLER_MATRIX_NAMES`.
///
/// Raises `ControllerFileError` with the message `fdcontrol-replay` prints,
/// `"{source}: ..."` naming the JSON path, and the line and column while reading the text.
///
/// `text` may also be the file's bytes (`bytes`), judged as `fdcontrol-replay` judges them:
/// at most `MAX_CONTROLLER_FILE_BYTES`, UTF-8, then the text.
#[pyfunction]
#[pyo3(signature = (text, source = "<text>"))]
pub fn parse_controller_file<'py>(
    py: Python<'py>,
    text: &Bound<'py, PyAny>,
    source: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let parsed = match text.cast::<PyBytes>() {
        Ok(bytes) => fdcontrol_file::parse_bytes(bytes.as_bytes()),
        Err(_) => fdcontrol_file::parse(&text.extract::<String>()?),
    };
    let file = parsed.map_err(|e| file_error(py, e.in_source(source)))?;
    file_to_py(py, &file)
}

/// The text of the controller file `doc` (a dict as returned by `parse_controller_file`;
/// `format` and `version` may be left out, `continuous`, `discrete`, `cusum` and
/// `provenance` left out or None), validated as the reader validates a file: exactly what
/// the Rust writer writes, with its final newline.
///
/// Raises `ControllerFileError` naming the offending field, with the reader's messages.
#[pyfunction]
pub fn write_controller_file(py: Python<'_>, doc: &Bound<'_, PyAny>) -> PyResult<String> {
    let file = file_from_py(doc).map_err(|e: FileError| file_error(py, e.to_string()))?;
    Ok(file.to_text())
}

/// The validated file as plain Python data (see [`parse_controller_file`]).
fn file_to_py<'py>(py: Python<'py>, file: &ControllerFile) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("format", FORMAT)?;
    out.set_item("version", file.version())?;
    match file.continuous() {
        Some(c) => out.set_item("continuous", matrices_to_py(py, c.matrices())?)?,
        None => out.set_item("continuous", py.None())?,
    }
    match file.discrete() {
        Some(d) => {
            let form = PyDict::new(py);
            form.set_item("dt", d.dt())?;
            form.set_item("method", d.method().name())?;
            form.set_item("matrices", matrices_to_py(py, d.controller().matrices())?)?;
            out.set_item("discrete", form)?;
        }
        None => out.set_item("discrete", py.None())?,
    }
    match file.schedule() {
        Some(s) => out.set_item("schedule", schedule_to_py(py, s)?)?,
        None => out.set_item("schedule", py.None())?,
    }
    let s = file.signals();
    let signals = PyDict::new(py);
    for (key, list) in [("y", &s.y), ("u", &s.u), ("r", &s.r)] {
        signals.set_item(key, signals_to_py(py, list)?)?;
    }
    out.set_item("signals", signals)?;
    match file.cusum() {
        Some(all) => out.set_item("cusum", cusum_to_py(py, all)?)?,
        None => out.set_item("cusum", py.None())?,
    }
    out.set_item("provenance", object_to_py(py, file.provenance())?)?;
    Ok(out)
}

/// `{"parameter", "signal", "unit", "breakpoints": [float], "dt", "method", "discrete":
/// [{name: array}]}`.
fn schedule_to_py<'py>(py: Python<'py>, s: &Schedule) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("parameter", s.parameter())?;
    out.set_item("signal", s.signal())?;
    out.set_item("unit", s.unit())?;
    let k = s.controller();
    out.set_item("breakpoints", PyList::new(py, k.breakpoints())?)?;
    out.set_item("dt", s.dt())?;
    out.set_item("method", s.method().name())?;
    let forms = PyList::empty(py);
    for c in k.controllers() {
        forms.append(matrices_to_py(py, c.matrices())?)?;
    }
    out.set_item("discrete", forms)?;
    Ok(out)
}

/// The eight matrices by name, each a new C-ordered float64 array.
fn matrices_to_py<'py>(py: Python<'py>, m: &ControllerMatrices) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    for (name, matrix) in m.named() {
        out.set_item(name, matrix_to_numpy(py, matrix))?;
    }
    Ok(out)
}

fn signals_to_py<'py>(py: Python<'py>, list: &[Signal]) -> PyResult<Bound<'py, PyList>> {
    let out = PyList::empty(py);
    for s in list {
        let item = PyDict::new(py);
        item.set_item("name", &s.name)?;
        item.set_item("unit", &s.unit)?;
        out.append(item)?;
    }
    Ok(out)
}

fn cusum_to_py<'py>(
    py: Python<'py>,
    all: &[fdcontrol_file::CusumSettings],
) -> PyResult<Bound<'py, PyList>> {
    let out = PyList::empty(py);
    for c in all {
        let item = PyDict::new(py);
        item.set_item("mu0", c.mu0)?;
        item.set_item("sigma", c.sigma)?;
        item.set_item("k", c.k)?;
        item.set_item("h", c.h)?;
        item.set_item("reset", c.reset)?;
        item.set_item("head_start", c.head_start)?;
        out.append(item)?;
    }
    Ok(out)
}
