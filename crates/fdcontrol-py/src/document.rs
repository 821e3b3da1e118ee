//! The Python form of a controller file (a dict, see `fdcontrol._core.parse_controller_file`)
//! into the validated model of `fdcontrol-file`, every problem a [`FileError`] naming its path.

use fdcontrol_core::{CONTROLLER_MATRIX_NAMES, ControllerMatrices};
use fdcontrol_file::{
    ControllerFile, CusumSettings, DiscreteForm, DiscreteOrigin, FileError, Provenance, Schedule,
    Signal, Signals, check_format, check_scheduled, check_version, continuous_form,
};
use nalgebra::DMatrix;
use numpy::{PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyList, PyString, PyTuple};

use crate::convert::matrix_from_numpy;
use crate::json::{dict_from_py, from_py, str_from_py, type_name};

/// The keys of the document, in the order of the file.
const DOC_KEYS: [&str; 8] = [
    "format",
    "version",
    "continuous",
    "discrete",
    "schedule",
    "signals",
    "cusum",
    "provenance",
];
/// The keys of a schedule.
const SCHEDULE_KEYS: [&str; 7] = [
    "parameter",
    "signal",
    "unit",
    "breakpoints",
    "dt",
    "method",
    "discrete",
];
/// The keys of one CUSUM entry.
const CUSUM_KEYS: [&str; 6] = ["mu0", "sigma", "k", "h", "reset", "head_start"];

/// Validates the document `doc` exactly as the reader validates a file, in the same order:
/// `format` and `version` (each optional here), the keys, each form, the signals, the
/// CUSUM settings and the provenance.
pub fn file_from_py(doc: &Bound<'_, PyAny>) -> Result<ControllerFile, FileError> {
    let doc = doc.cast::<PyDict>().map_err(|_| {
        FileError::invalid(
            ".",
            format!("the document must be a dict, got {}", type_name(doc)),
        )
    })?;
    if let Some(v) = item(doc, "format")? {
        check_format(Some(&from_py(&v, "format", 1)?))?;
    }
    let version = match item(doc, "version")? {
        Some(v) => Some(check_version(Some(&from_py(&v, "version", 1)?))?),
        None => None,
    };
    check_keys(doc, ".", &["signals"], &DOC_KEYS)?;
    let continuous = present(doc, "continuous")?
        .map(|v| continuous_form(matrices_from_py(&v, "continuous", "continuous")?))
        .transpose()?;
    let discrete = present(doc, "discrete")?
        .map(|v| discrete_from_py(&v))
        .transpose()?;
    let signals = signals_from_py(&required(doc, ".", "signals")?)?;
    let cusum = present(doc, "cusum")?
        .map(|v| cusum_from_py(&v))
        .transpose()?;
    let provenance = present(doc, "provenance")?
        .map(|v| provenance_from_py(&v))
        .transpose()?
        .unwrap_or_default();
    let Some(schedule) = present(doc, "schedule")? else {
        return ControllerFile::new(continuous, discrete, signals, cusum, provenance);
    };
    check_scheduled(version, continuous.is_some(), discrete.is_some())?;
    let schedule = schedule_from_py(&schedule)?;
    ControllerFile::scheduled(schedule, signals, cusum, provenance)
}

/// `{"parameter", "signal", "unit", "breakpoints": [float], "dt", "method", "discrete":
/// [{name: array}]}`.
fn schedule_from_py(obj: &Bound<'_, PyAny>) -> Result<Schedule, FileError> {
    let dict = dict_at(obj, "schedule", &SCHEDULE_KEYS, &[])?;
    let text = |key: &str| -> Result<String, FileError> {
        let field = format!("schedule.{key}");
        let value = required(dict, "schedule", key)?;
        let s = value.cast::<PyString>().map_err(|_| {
            FileError::invalid(&field, format!("must be a str, got {}", type_name(&value)))
        })?;
        str_from_py(s, &field)
    };
    let names = (text("parameter")?, text("signal")?, text("unit")?);
    let breakpoints = list_at(
        &required(dict, "schedule", "breakpoints")?,
        "schedule.breakpoints",
    )?
    .iter()
    .enumerate()
    .map(|(j, b)| number(b, &format!("schedule.breakpoints[{j}]")))
    .collect::<Result<Vec<f64>, _>>()?;
    let dt = number(&required(dict, "schedule", "dt")?, "schedule.dt")?;
    let method = method_from_py(&required(dict, "schedule", "method")?, "schedule.method")?;
    let forms = list_at(
        &required(dict, "schedule", "discrete")?,
        "schedule.discrete",
    )?
    .iter()
    .enumerate()
    .map(|(j, form)| {
        let path = format!("schedule.discrete[{j}]");
        matrices_from_py(form, &path, &path)
    })
    .collect::<Result<Vec<_>, _>>()?;
    Schedule::new(names, breakpoints, forms, dt, method)
}

/// `dict[key]`, `None` when the key is absent.
fn item<'py>(dict: &Bound<'py, PyDict>, key: &str) -> Result<Option<Bound<'py, PyAny>>, FileError> {
    dict.get_item(key)
        .map_err(|e| FileError::invalid(key, e.to_string()))
}

/// `dict[key]`, `None` when the key is absent or its value is `None`.
fn present<'py>(
    dict: &Bound<'py, PyDict>,
    key: &str,
) -> Result<Option<Bound<'py, PyAny>>, FileError> {
    Ok(item(dict, key)?.filter(|v| !v.is_none()))
}

/// `dict[key]` of the dict at `path`, which [`check_keys`] has shown present.
fn required<'py>(
    dict: &Bound<'py, PyDict>,
    path: &str,
    key: &str,
) -> Result<Bound<'py, PyAny>, FileError> {
    item(dict, key)?.ok_or_else(|| FileError::invalid(path, format!("missing field `{key}`")))
}

/// `obj` as a dict at `path` with every key of `required` and no key outside `allowed`
/// (`required` when empty).
fn dict_at<'a, 'py>(
    obj: &'a Bound<'py, PyAny>,
    path: &str,
    required: &[&str],
    allowed: &[&str],
) -> Result<&'a Bound<'py, PyDict>, FileError> {
    let dict = obj
        .cast::<PyDict>()
        .map_err(|_| FileError::invalid(path, format!("must be a dict, got {}", type_name(obj))))?;
    check_keys(dict, path, required, allowed)?;
    Ok(dict)
}

/// Unknown and missing keys of the dict at `path`, named as the reader names them.
fn check_keys(
    dict: &Bound<'_, PyDict>,
    path: &str,
    required: &[&str],
    allowed: &[&str],
) -> Result<(), FileError> {
    let allowed = if allowed.is_empty() {
        required
    } else {
        allowed
    };
    for key in dict.keys() {
        let known = key
            .cast::<PyString>()
            .ok()
            .and_then(|k| k.to_str().ok().map(|k| allowed.contains(&k)))
            .unwrap_or(false);
        if !known {
            let shown = key.repr().map(|r| r.to_string()).unwrap_or_default();
            let expected: Vec<String> = allowed.iter().map(|k| format!("`{k}`")).collect();
            return Err(FileError::invalid(
                path,
                format!(
                    "unknown field {shown}, expected one of {}",
                    expected.join(", ")
                ),
            ));
        }
    }
    for key in required {
        if item(dict, key)?.is_none() {
            return Err(FileError::invalid(path, format!("missing field `{key}`")));
        }
    }
    Ok(())
}

/// The dict of the eight matrices at `path`; the matrices are named `{prefix}.<name>`, as in
/// the file.
fn matrices_from_py(
    obj: &Bound<'_, PyAny>,
    path: &str,
    prefix: &str,
) -> Result<ControllerMatrices, FileError> {
    let dict = dict_at(obj, path, &CONTROLLER_MATRIX_NAMES, &[])?;
    let mut all = Vec::with_capacity(CONTROLLER_MATRIX_NAMES.len());
    for name in CONTROLLER_MATRIX_NAMES {
        let value = required(dict, path, name)?;
        all.push(matrix_from_py(&value, &format!("{prefix}.{name}"))?);
    }
    let Ok([a, b_u, b_y, c, d, c_r, d_ru, d_ry]) = <[DMatrix<f64>; 8]>::try_from(all) else {
        return Err(FileError::invalid(path, "must hold the eight matrices"));
    };
    Ok(ControllerMatrices {
        a,
        b_u,
        b_y,
        c,
        d,
        c_r,
        d_ru,
        d_ry,
    })
}

/// A 2-D float64 numpy array (any memory order) at `path`.
fn matrix_from_py(obj: &Bound<'_, PyAny>, path: &str) -> Result<DMatrix<f64>, FileError> {
    let array = obj.cast::<PyArray2<f64>>().map_err(|_| {
        let found = match obj.cast::<numpy::PyUntypedArray>() {
            Ok(a) => format!(
                "an array of {} dimensions and dtype {}",
                a.ndim(),
                a.dtype()
            ),
            Err(_) => format!("a {}", type_name(obj)),
        };
        FileError::invalid(
            path,
            format!("must be a 2-D float64 numpy array, got {found}"),
        )
    })?;
    let readonly = array
        .try_readonly()
        .map_err(|e| FileError::invalid(path, format!("cannot be read: {e}")))?;
    Ok(matrix_from_numpy(&readonly))
}

/// `{"dt": seconds, "method": "zoh" | "rk4" | "discrete-design", "matrices": {...}}`.
fn discrete_from_py(obj: &Bound<'_, PyAny>) -> Result<DiscreteForm, FileError> {
    let dict = dict_at(obj, "discrete", &["dt", "method", "matrices"], &[])?;
    let dt = number(&required(dict, "discrete", "dt")?, "discrete.dt")?;
    let method = method_from_py(&required(dict, "discrete", "method")?, "discrete.method")?;
    let matrices = required(dict, "discrete", "matrices")?;
    let m = matrices_from_py(&matrices, "discrete.matrices", "discrete")?;
    DiscreteForm::new(m, dt, method)
}

/// The method of a discrete form at `path`, one of [`DiscreteOrigin::NAMES`].
fn method_from_py(method: &Bound<'_, PyAny>, path: &str) -> Result<DiscreteOrigin, FileError> {
    method
        .cast::<PyString>()
        .ok()
        .and_then(|s| s.to_str().ok().and_then(DiscreteOrigin::from_name))
        .ok_or_else(|| {
            let shown = method.repr().map(|r| r.to_string()).unwrap_or_default();
            let [zoh, rk4, design] = DiscreteOrigin::NAMES;
            FileError::invalid(
                path,
                format!("unknown variant {shown}, expected one of `{zoh}`, `{rk4}`, `{design}`"),
            )
        })
}

/// A real number at `path` (a bool is not one).
fn number(obj: &Bound<'_, PyAny>, path: &str) -> Result<f64, FileError> {
    if obj.is_instance_of::<PyBool>() {
        return Err(FileError::invalid(path, "must be a number, got bool"));
    }
    obj.extract::<f64>()
        .map_err(|_| FileError::invalid(path, format!("must be a number, got {}", type_name(obj))))
}

/// The items of the list (or tuple) at `path`.
fn list_at<'py>(obj: &Bound<'py, PyAny>, path: &str) -> Result<Vec<Bound<'py, PyAny>>, FileError> {
    if let Ok(list) = obj.cast::<PyList>() {
        return Ok(list.iter().collect());
    }
    if let Ok(tuple) = obj.cast::<PyTuple>() {
        return Ok(tuple.iter().collect());
    }
    Err(FileError::invalid(
        path,
        format!("must be a list, got {}", type_name(obj)),
    ))
}

/// `{"y": [...], "u": [...], "r": [...]}`, each entry `{"name": str, "unit": str}`.
fn signals_from_py(obj: &Bound<'_, PyAny>) -> Result<Signals, FileError> {
    let dict = dict_at(obj, "signals", &["y", "u", "r"], &[])?;
    let group = |key: &str| -> Result<Vec<Signal>, FileError> {
        let path = format!("signals.{key}");
        let items = list_at(&required(dict, "signals", key)?, &path)?;
        items
            .iter()
            .enumerate()
            .map(|(i, item)| signal_from_py(item, &format!("{path}[{i}]")))
            .collect()
    };
    Ok(Signals {
        y: group("y")?,
        u: group("u")?,
        r: group("r")?,
    })
}

fn signal_from_py(obj: &Bound<'_, PyAny>, path: &str) -> Result<Signal, FileError> {
    let dict = dict_at(obj, path, &["name", "unit"], &[])?;
    let text = |key: &str| -> Result<String, FileError> {
        let field = format!("{path}.{key}");
        let value = required(dict, path, key)?;
        let s = value.cast::<PyString>().map_err(|_| {
            FileError::invalid(&field, format!("must be a str, got {}", type_name(&value)))
        })?;
        str_from_py(s, &field)
    };
    Ok(Signal::new(text("name")?, text("unit")?))
}

/// A list of CUSUM entries, one per residual.
fn cusum_from_py(obj: &Bound<'_, PyAny>) -> Result<Vec<CusumSettings>, FileError> {
    let items = list_at(obj, "cusum")?;
    items
        .iter()
        .enumerate()
        .map(|(i, item)| cusum_entry_from_py(item, &format!("cusum[{i}]")))
        .collect()
}

fn cusum_entry_from_py(obj: &Bound<'_, PyAny>, path: &str) -> Result<CusumSettings, FileError> {
    let dict = dict_at(obj, path, &CUSUM_KEYS, &[])?;
    let field = |key: &str| -> Result<f64, FileError> {
        number(&required(dict, path, key)?, &format!("{path}.{key}"))
    };
    let reset = required(dict, path, "reset")?;
    let reset = reset
        .cast::<PyBool>()
        .map(|b| b.is_true())
        .map_err(|_| FileError::invalid(format!("{path}.reset"), "must be True or False"))?;
    Ok(CusumSettings {
        mu0: field("mu0")?,
        sigma: field("sigma")?,
        k: field("k")?,
        h: field("h")?,
        reset,
        head_start: field("head_start")?,
    })
}

/// The provenance dict (`str` keys, JSON-able values).
fn provenance_from_py(obj: &Bound<'_, PyAny>) -> Result<Provenance, FileError> {
    let dict = obj.cast::<PyDict>().map_err(|_| {
        FileError::invalid(
            "provenance",
            format!("must be a dict, got {}", type_name(obj)),
        )
    })?;
    dict_from_py(dict, "provenance", 1)
}
