//! Writing: the model as the text of a controller file, laid out exactly as fdcontrol's
//! Python writer lays it out, so that both write the same bytes for the same file.
//!
//! The layout: two-space indentation; objects one key per line (keys in the order of the
//! format, provenance keys in their own order); an array on one line (`[1.0, 2.0]`) unless it
//! holds an array or an object, then one element per line; numbers as Python's `repr` writes
//! them, the shortest form that reads back to the same double (`0.1`, `1.0`, `-0.0`, `1e-05`,
//! `1e+16`); strings escaped as Python's `json.dumps` does, keys ASCII-only (`\u00fc`),
//! values with their non-ASCII characters as they are.

use fdcontrol_core::ControllerMatrices;
use nalgebra::DMatrix;
use serde_json::{Map, Number, Value};

use crate::model::{ControllerFile, CusumSettings};
use crate::signals::Signal;
use crate::{FORMAT, Schedule};

impl ControllerFile {
    /// The file as JSON text, without a final newline (see the module documentation for the
    /// layout).
    pub fn to_json(&self) -> String {
        let mut out = String::new();
        dump(&mut out, &self.document(), "");
        out
    }

    /// The text of the file: [`ControllerFile::to_json`] and a final newline, byte for byte
    /// what fdcontrol's Python `save_controller` writes for the same file.
    pub fn to_text(&self) -> String {
        let mut text = self.to_json();
        text.push('\n');
        text
    }

    /// The file as a JSON value, keys in the order of the format.
    fn document(&self) -> Value {
        let mut doc = Map::new();
        doc.insert("format".into(), FORMAT.into());
        doc.insert("version".into(), self.version().into());
        if let Some(c) = self.continuous() {
            doc.insert("continuous".into(), matrices(Map::new(), c.matrices()));
        }
        if let Some(d) = self.discrete() {
            let mut head = Map::new();
            head.insert("dt".into(), d.dt().into());
            head.insert("method".into(), d.method().name().into());
            doc.insert("discrete".into(), matrices(head, d.controller().matrices()));
        }
        if let Some(s) = self.schedule() {
            doc.insert("schedule".into(), schedule(s));
        }
        let s = self.signals();
        let mut signals = Map::new();
        for (key, list) in [("y", &s.y), ("u", &s.u), ("r", &s.r)] {
            signals.insert(key.into(), Value::Array(list.iter().map(signal).collect()));
        }
        doc.insert("signals".into(), Value::Object(signals));
        let cusum = self.cusum().map(|all| all.iter().map(cusum).collect());
        doc.insert("cusum".into(), cusum.map_or(Value::Null, Value::Array));
        if !self.provenance().is_empty() {
            doc.insert(
                "provenance".into(),
                Value::Object(self.provenance().clone()),
            );
        }
        Value::Object(doc)
    }
}

/// `head` followed by the eight matrices of eq. (4) by name.
fn matrices(mut head: Map<String, Value>, m: &ControllerMatrices) -> Value {
    for (key, mat) in m.named() {
        head.insert(key.into(), matrix(mat));
    }
    Value::Object(head)
}

/// The schedule: parameter, signal, unit, breakpoints, `dt`, method, then one form of eight
/// matrices per breakpoint.
fn schedule(s: &Schedule) -> Value {
    let mut out = Map::new();
    for (key, value) in [
        ("parameter", s.parameter()),
        ("signal", s.signal()),
        ("unit", s.unit()),
    ] {
        out.insert(key.into(), value.into());
    }
    let k = s.controller();
    out.insert("breakpoints".into(), k.breakpoints().to_vec().into());
    out.insert("dt".into(), s.dt().into());
    out.insert("method".into(), s.method().name().into());
    let forms = k
        .controllers()
        .iter()
        .map(|c| matrices(Map::new(), c.matrices()))
        .collect();
    out.insert("discrete".into(), Value::Array(forms));
    Value::Object(out)
}

/// `{"shape": [rows, cols], "data": [row-major entries]}`.
pub(crate) fn matrix(m: &DMatrix<f64>) -> Value {
    let data = (0..m.nrows())
        .flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)]))
        .map(Value::from)
        .collect();
    let mut out = Map::new();
    out.insert("shape".into(), Value::from(vec![m.nrows(), m.ncols()]));
    out.insert("data".into(), Value::Array(data));
    Value::Object(out)
}

fn signal(s: &Signal) -> Value {
    let mut out = Map::new();
    out.insert("name".into(), s.name.clone().into());
    out.insert("unit".into(), s.unit.clone().into());
    Value::Object(out)
}

fn cusum(c: &CusumSettings) -> Value {
    let mut out = Map::new();
    for (key, value) in [("mu0", c.mu0), ("sigma", c.sigma), ("k", c.k), ("h", c.h)] {
        out.insert(key.into(), value.into());
    }
    out.insert("reset".into(), c.reset.into());
    out.insert("head_start".into(), c.head_start.into());
    Value::Object(out)
}

/// Appends `value` laid out at `indent` (the indentation of its line).
fn dump(out: &mut String, value: &Value, indent: &str) {
    let inner = format!("{indent}  ");
    match value {
        Value::Object(map) if !map.is_empty() => {
            out.push_str("{\n");
            for (i, (key, v)) in map.iter().enumerate() {
                separate(out, i, &inner);
                string(out, key, true);
                out.push_str(": ");
                dump(out, v, &inner);
            }
            close(out, indent, '}');
        }
        Value::Array(items) if items.iter().any(|v| v.is_array() || v.is_object()) => {
            out.push_str("[\n");
            for (i, v) in items.iter().enumerate() {
                separate(out, i, &inner);
                dump(out, v, &inner);
            }
            close(out, indent, ']');
        }
        _ => one_line(out, value),
    }
}

/// Starts the line of the `i`-th member of an object or array.
fn separate(out: &mut String, i: usize, inner: &str) {
    if i > 0 {
        out.push_str(",\n");
    }
    out.push_str(inner);
}

/// Ends an object or array opened at `indent`.
fn close(out: &mut String, indent: &str, bracket: char) {
    out.push('\n');
    out.push_str(indent);
    out.push(bracket);
}

/// A scalar, an empty object, or an array of scalars, on one line.
fn one_line(out: &mut String, value: &Value) {
    match value {
        Value::Null => out.push_str("null"),
        Value::Bool(b) => out.push_str(if *b { "true" } else { "false" }),
        Value::Number(n) => out.push_str(&number(n)),
        Value::String(s) => string(out, s, false),
        Value::Array(items) => {
            out.push('[');
            for (i, v) in items.iter().enumerate() {
                if i > 0 {
                    out.push_str(", ");
                }
                one_line(out, v);
            }
            out.push(']');
        }
        Value::Object(_) => out.push_str("{}"),
    }
}

/// An integer as it is, a double as Python's `repr` writes it.
fn number(n: &Number) -> String {
    match (n.as_u64(), n.as_i64(), n.as_f64()) {
        (Some(u), _, _) => u.to_string(),
        (None, Some(i), _) => i.to_string(),
        (None, None, Some(v)) => python_float(v),
        (None, None, None) => n.to_string(),
    }
}

/// `v` (finite) as Python's `repr(float)` writes it: the shortest digits that read back to
/// `v`, positional for decimal exponents in `[-4, 16)` (always with a fractional part),
/// else scientific with a signed exponent of at least two digits.
pub(crate) fn python_float(v: f64) -> String {
    if v == 0.0 {
        return if v.is_sign_negative() { "-0.0" } else { "0.0" }.to_owned();
    }
    // Rust's `{:e}` is the shortest round-trip form: `d.ddde<exp>`.
    let sci = format!("{:e}", v.abs());
    let (mantissa, exp) = sci.split_once('e').unwrap_or((&sci, "0"));
    let exp: i32 = exp.parse().unwrap_or(0);
    let sign = if v < 0.0 { "-" } else { "" };
    if !(-4..16).contains(&exp) {
        let exp_sign = if exp < 0 { '-' } else { '+' };
        return format!("{sign}{mantissa}e{exp_sign}{:02}", exp.unsigned_abs());
    }
    let digits: String = mantissa.chars().filter(|c| *c != '.').collect();
    match usize::try_from(exp) {
        Ok(e) if digits.len() > e + 1 => {
            format!("{sign}{}.{}", &digits[..=e], &digits[e + 1..])
        }
        Ok(e) => format!("{sign}{digits}{}.0", "0".repeat(e + 1 - digits.len())),
        Err(_) => format!(
            "{sign}0.{}{digits}",
            "0".repeat(exp.unsigned_abs() as usize - 1)
        ),
    }
}

/// Appends `s` as a JSON string escaped as Python's `json.dumps` does: `"`, `\` and control
/// characters always (`\n`, `\u001b`), every non-ASCII character too when `ascii` (as UTF-16
/// `\uXXXX` units).
fn string(out: &mut String, s: &str, ascii: bool) {
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            '\u{8}' => out.push_str("\\b"),
            '\u{c}' => out.push_str("\\f"),
            c if u32::from(c) < 0x20 || (ascii && !(' '..='~').contains(&c)) => {
                let mut units = [0u16; 2];
                for unit in c.encode_utf16(&mut units) {
                    out.push_str(&format!("\\u{unit:04x}"));
                }
            }
            c => out.push(c),
        }
    }
    out.push('"');
}

#[cfg(test)]
mod tests;
