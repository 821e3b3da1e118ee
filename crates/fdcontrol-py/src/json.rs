//! JSON values (`serde_json::Value`, the controller file's provenance) to Python objects and
//! back: `null`/`None`, booleans, integers, floats, strings, lists, dicts with `str` keys.

use fdcontrol_file::{FileError, MAX_PROVENANCE_DEPTH};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde_json::{Map, Number, Value};

/// `value` as plain Python data (dicts keep the key order).
pub fn to_py<'py>(py: Python<'py>, value: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match value {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => number_to_py(py, n)?,
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Array(items) => {
            let list = PyList::empty(py);
            for item in items {
                list.append(to_py(py, item)?)?;
            }
            list.into_any()
        }
        Value::Object(map) => object_to_py(py, map)?.into_any(),
    })
}

/// A JSON object as a Python dict.
pub fn object_to_py<'py>(
    py: Python<'py>,
    map: &Map<String, Value>,
) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    for (key, item) in map {
        dict.set_item(key, to_py(py, item)?)?;
    }
    Ok(dict)
}

fn number_to_py<'py>(py: Python<'py>, n: &Number) -> PyResult<Bound<'py, PyAny>> {
    Ok(match (n.as_u64(), n.as_i64(), n.as_f64()) {
        (Some(u), _, _) => u.into_pyobject(py)?.into_any(),
        (None, Some(i), _) => i.into_pyobject(py)?.into_any(),
        (None, None, f) => PyFloat::new(py, f.unwrap_or(f64::NAN)).into_any(),
    })
}

/// The Python value `obj` at the JSON path `path` as a JSON value, `depth` the nesting of
/// `obj` (1 for the provenance dict itself); what JSON cannot hold (NaN, an integer beyond
/// 64 bits, a non-`str` key, another type, nesting deeper than [`MAX_PROVENANCE_DEPTH`]) is
/// a [`FileError`] naming the path.
pub fn from_py(obj: &Bound<'_, PyAny>, path: &str, depth: usize) -> Result<Value, FileError> {
    if obj.is_none() {
        return Ok(Value::Null);
    }
    if let Ok(b) = obj.cast::<PyBool>() {
        return Ok(Value::Bool(b.is_true()));
    }
    if obj.is_instance_of::<PyInt>() {
        return int_from_py(obj, path);
    }
    if let Ok(f) = obj.cast::<PyFloat>() {
        return float_from_py(f.value(), path);
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(Value::String(str_from_py(s, path)?));
    }
    if obj.is_instance_of::<PyList>()
        || obj.is_instance_of::<PyTuple>()
        || obj.is_instance_of::<PyDict>()
    {
        if depth > MAX_PROVENANCE_DEPTH {
            return Err(FileError::invalid(
                path,
                format!("nests lists and dicts deeper than {MAX_PROVENANCE_DEPTH} levels"),
            ));
        }
        if let Ok(dict) = obj.cast::<PyDict>() {
            return dict_from_py(dict, path, depth).map(Value::Object);
        }
        return list_from_py(obj, path, depth);
    }
    Err(FileError::invalid(
        path,
        format!("a {} cannot be written as JSON", type_name(obj)),
    ))
}

/// A Python dict with `str` keys as a JSON object.
pub fn dict_from_py(
    dict: &Bound<'_, PyDict>,
    path: &str,
    depth: usize,
) -> Result<Map<String, Value>, FileError> {
    let mut out = Map::new();
    for (key, item) in dict.iter() {
        let key = match key.cast::<PyString>() {
            Ok(s) => str_from_py(s, path)?,
            Err(_) => {
                return Err(FileError::invalid(
                    path,
                    format!("has a key of type {}; keys must be str", type_name(&key)),
                ));
            }
        };
        let child = format!("{path}.{key}");
        let value = from_py(&item, &child, depth + 1)?;
        out.insert(key, value);
    }
    Ok(out)
}

fn list_from_py(obj: &Bound<'_, PyAny>, path: &str, depth: usize) -> Result<Value, FileError> {
    let items = obj
        .try_iter()
        .map_err(|e| FileError::invalid(path, e.to_string()))?;
    let mut out = Vec::new();
    for (i, item) in items.enumerate() {
        let item = item.map_err(|e| FileError::invalid(path, e.to_string()))?;
        out.push(from_py(&item, &format!("{path}[{i}]"), depth + 1)?);
    }
    Ok(Value::Array(out))
}

fn int_from_py(obj: &Bound<'_, PyAny>, path: &str) -> Result<Value, FileError> {
    if let Ok(i) = obj.extract::<i64>() {
        return Ok(Value::from(i));
    }
    if let Ok(u) = obj.extract::<u64>() {
        return Ok(Value::from(u));
    }
    Err(FileError::invalid(
        path,
        "is an integer outside the 64-bit range, which the file cannot hold",
    ))
}

/// A finite float as a JSON number; NaN and the infinities are errors, as in JSON.
pub fn float_from_py(v: f64, path: &str) -> Result<Value, FileError> {
    Number::from_f64(v).map(Value::Number).ok_or_else(|| {
        FileError::invalid(
            path,
            format!("is {v}, which JSON cannot hold (numbers must be finite)"),
        )
    })
}

/// A Python `str` as UTF-8 (a lone surrogate is an error).
pub fn str_from_py(s: &Bound<'_, PyString>, path: &str) -> Result<String, FileError> {
    s.to_str()
        .map(str::to_owned)
        .map_err(|_| FileError::invalid(path, "is a str that is not valid Unicode text"))
}

/// Name of the Python type of `obj`.
pub fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".to_owned())
}
