//! `replay_columns`: the column replay of `fdcontrol-cli` (the row loop of `fdcontrol-replay`
//! on in-memory columns) fed by a Python iterator of numpy batches, its output handed to a
//! Python callable block by block. The GIL is released while rows are replayed and taken
//! again only to fetch a batch or hand over a block.

use std::ffi::OsString;
use std::io;

use fdcontrol_cli::{Batch, Batches, Block, Outputs, Raised, Report};
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::exceptions::PyStopIteration;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyType};

/// The batches of a Python iterator; the first Python error met is kept for the caller.
struct PyBatches {
    iter: Py<PyAny>,
    error: Option<PyErr>,
}

/// A float64 or bool column of a batch, copied.
fn column<'py, T: numpy::Element + Copy>(value: &Bound<'py, PyAny>) -> PyResult<Vec<T>> {
    let array: PyReadonlyArray1<'py, T> = value.extract()?;
    Ok(array.as_array().iter().copied().collect())
}

/// An optional mask: `None` is an empty column (no missing value).
fn mask(value: &Bound<'_, PyAny>) -> PyResult<Vec<bool>> {
    if value.is_none() {
        Ok(Vec::new())
    } else {
        column::<bool>(value)
    }
}

/// A batch as Python gives it: `(t, t_missing, [y...], [y_missing...])`.
type PyBatch<'py> = (
    Bound<'py, PyAny>,
    Bound<'py, PyAny>,
    Vec<Bound<'py, PyAny>>,
    Vec<Bound<'py, PyAny>>,
);

/// `(t, t_missing, [y...], [y_missing...])` as a [`Batch`].
fn batch(item: &Bound<'_, PyAny>) -> PyResult<Batch> {
    let (t, t_missing, y, y_missing): PyBatch<'_> = item.extract()?;
    Ok(Batch {
        t: column::<f64>(&t)?,
        t_missing: mask(&t_missing)?,
        y: y.iter().map(column::<f64>).collect::<PyResult<_>>()?,
        y_missing: y_missing.iter().map(mask).collect::<PyResult<_>>()?,
    })
}

impl Batches for PyBatches {
    fn next_batch(&mut self) -> io::Result<Option<Batch>> {
        let next = Python::attach(|py| {
            let iter = self.iter.bind(py);
            match iter.call_method0("__next__") {
                Ok(item) => batch(&item).map(Some),
                Err(e) if e.is_instance_of::<PyStopIteration>(py) => Ok(None),
                Err(e) => Err(e),
            }
        });
        next.map_err(|e| {
            let message = e.to_string();
            self.error.get_or_insert(e);
            io::Error::other(message)
        })
    }
}

/// Hands the output to a Python callable `emit(kind, columns)`; keeps its first error.
struct PyOutputs {
    emit: Py<PyAny>,
    rows: bool,
    error: Option<PyErr>,
}

impl PyOutputs {
    fn call(
        &mut self,
        build: impl FnOnce(Python<'_>) -> PyResult<(String, Py<PyDict>)>,
    ) -> io::Result<()> {
        let done = Python::attach(|py| {
            let (kind, columns) = build(py)?;
            self.emit.bind(py).call1((kind, columns)).map(drop)
        });
        done.map_err(|e| {
            let message = e.to_string();
            self.error.get_or_insert(e);
            io::Error::other(message)
        })
    }
}

impl Outputs for PyOutputs {
    fn wants_rows(&self) -> bool {
        self.rows
    }

    fn rows(&mut self, block: &Block) -> io::Result<()> {
        self.call(|py| {
            let d = PyDict::new(py);
            for (name, values) in block.names.iter().zip(&block.values) {
                d.set_item(name, PyArray1::from_slice(py, values))?;
            }
            if !block.alarm.is_empty() {
                d.set_item("alarm", PyArray1::from_slice(py, &block.alarm))?;
            }
            Ok(("rows".to_owned(), d.unbind()))
        })
    }

    fn alarms(&mut self, alarms: &[Raised]) -> io::Result<()> {
        self.call(|py| Ok(("alarms".to_owned(), alarm_columns(py, alarms)?.unbind())))
    }
}

/// The alarms as columns: `channel`, `sample`, `line`, `t`, `up`, `statistic`,
/// `onset_sample` (-1: none) and `onset_t` (NaN: unknown).
fn alarm_columns<'py>(py: Python<'py>, alarms: &[Raised]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let ints = |f: fn(&Raised) -> i64| alarms.iter().map(f).collect::<Vec<i64>>();
    let floats = |f: fn(&Raised) -> f64| alarms.iter().map(f).collect::<Vec<f64>>();
    let count = |v: u64| i64::try_from(v).unwrap_or(i64::MAX);
    d.set_item(
        "channel",
        PyArray1::from_vec(py, ints(|a| a.channel as i64)),
    )?;
    d.set_item(
        "sample",
        PyArray1::from_vec(py, ints(|a| i64::try_from(a.sample).unwrap_or(i64::MAX))),
    )?;
    d.set_item(
        "line",
        PyArray1::from_vec(py, ints(|a| i64::try_from(a.line).unwrap_or(i64::MAX))),
    )?;
    d.set_item("t", PyArray1::from_vec(py, floats(|a| a.t)))?;
    let up: Vec<bool> = alarms.iter().map(|a| a.up).collect();
    d.set_item("up", PyArray1::from_vec(py, up))?;
    d.set_item("statistic", PyArray1::from_vec(py, floats(|a| a.statistic)))?;
    let onset: Vec<i64> = alarms
        .iter()
        .map(|a| a.onset_sample.map_or(-1, count))
        .collect();
    d.set_item("onset_sample", PyArray1::from_vec(py, onset))?;
    d.set_item(
        "onset_t",
        PyArray1::from_vec(py, floats(|a| a.onset_t.unwrap_or(f64::NAN))),
    )?;
    Ok(d)
}

/// The first alarm of a channel as a dict, or `None`.
fn first_alarm(py: Python<'_>, first: Option<&Raised>) -> PyResult<Py<PyAny>> {
    let Some(a) = first else {
        return Ok(py.None());
    };
    let d = PyDict::new(py);
    d.set_item("t", a.t)?;
    d.set_item("line", a.line)?;
    d.set_item("sample", a.sample)?;
    d.set_item("direction", if a.up { "up" } else { "down" })?;
    d.set_item("statistic", a.statistic)?;
    d.set_item("onset_sample", a.onset_sample)?;
    d.set_item("onset_t", a.onset_t)?;
    Ok(d.into_any().unbind())
}

/// The report as a dict (the numbers of `fdcontrol-replay`'s summary).
fn report_dict<'py>(py: Python<'py>, report: &Report) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("columns", PyList::new(py, &report.columns)?)?;
    d.set_item("rows", report.rows)?;
    d.set_item("skipped", report.skipped)?;
    d.set_item("held", report.held)?;
    d.set_item("irregular", report.irregular)?;
    d.set_item("first_irregular", report.first_irregular)?;
    d.set_item("span", report.span)?;
    d.set_item("dt", report.dt)?;
    d.set_item("controller", &report.controller)?;
    d.set_item("monitored", report.monitored)?;
    let channels = PyList::empty(py);
    for c in &report.channels {
        let ch = PyDict::new(py);
        ch.set_item("name", &c.name)?;
        ch.set_item("up", c.up)?;
        ch.set_item("down", c.down)?;
        ch.set_item("first", first_alarm(py, c.first.as_ref())?)?;
        channels.append(ch)?;
    }
    d.set_item("channels", channels)?;
    d.set_item("warnings", PyList::new(py, &report.warnings)?)?;
    d.set_item("text", &report.text)?;
    Ok(d)
}

/// `fdcontrol.errors.ReplayError(message)` with its `status` (2 bad input, 1 I/O).
fn replay_error(py: Python<'_>, status: u8, message: String) -> PyErr {
    let class = py
        .import("fdcontrol.errors")
        .and_then(|m| m.getattr("ReplayError"))
        .and_then(|c| c.cast_into::<PyType>().map_err(PyErr::from));
    let made = class.and_then(|c| {
        let err = c.call1((message.clone(),))?;
        err.setattr("status", status)?;
        Ok(PyErr::from_value(err))
    });
    made.unwrap_or_else(|e| e)
}

/// Replays the batches of `batches` (an iterator of `(t, t_missing, [y...], [y_missing...])`:
/// float64 arrays, bool masks of missing values or `None`; the measurements in the controller
/// file's order) through the controller file `controller`, with `fdcontrol-replay`'s row
/// options `options` (`--dt`, `--method`, `--time-tolerance`, `--irregular`,
/// `--on-bad-row`), naming the input `name` in messages. Calls `emit("alarms", columns)` with
/// the alarms as they are raised and, when `rows`, `emit("rows", columns)` with the replayed
/// rows (the replay CSV's columns), in blocks; returns the summary's numbers as a dict.
/// Raises `fdcontrol.errors.ReplayError` with `fdcontrol-replay`'s message and status, or
/// the exception the iterator or `emit` raised.
#[pyfunction]
#[pyo3(signature = (controller, name, batches, emit, options = Vec::new(), rows = false))]
pub fn replay_columns<'py>(
    py: Python<'py>,
    controller: &str,
    name: &str,
    batches: &Bound<'py, PyAny>,
    emit: Py<PyAny>,
    options: Vec<OsString>,
    rows: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let mut input = PyBatches {
        iter: batches.try_iter()?.into_any().unbind(),
        error: None,
    };
    let mut outputs = PyOutputs {
        emit,
        rows,
        error: None,
    };
    let result = py.detach(|| {
        fdcontrol_cli::replay_columns(controller, name, &options, &mut input, &mut outputs)
    });
    if let Some(e) = input.error.take().or_else(|| outputs.error.take()) {
        return Err(e);
    }
    match result {
        Ok(report) => report_dict(py, &report),
        Err(f) => Err(replay_error(py, f.status, f.message)),
    }
}
