//! The raw layer of the reader: serde structs that are exactly the JSON of the format (unknown
//! keys rejected at every level, nothing validated yet), and a JSON value reader that rejects
//! a key repeated in an object at any depth (serde_json's recursion limit of 128 bounds the
//! nesting).

use crate::DiscreteOrigin;
use serde::Deserialize;
use serde::de::IgnoredAny;
use serde_json::{Map, Value};

/// `{"shape": [rows, cols], "data": [row-major entries]}`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawMatrix {
    pub(crate) shape: [usize; 2],
    pub(crate) data: Vec<f64>,
}

/// The eight matrices of eq. (4) (the `continuous` form, and each form of a schedule).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawContinuous {
    pub(crate) a: RawMatrix,
    pub(crate) b_u: RawMatrix,
    pub(crate) b_y: RawMatrix,
    pub(crate) c: RawMatrix,
    pub(crate) d: RawMatrix,
    pub(crate) c_r: RawMatrix,
    pub(crate) d_ru: RawMatrix,
    pub(crate) d_ry: RawMatrix,
}

/// How the discrete form was obtained, read by its name ([`DiscreteOrigin::NAMES`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct RawMethod(pub(crate) DiscreteOrigin);

impl<'de> Deserialize<'de> for RawMethod {
    fn deserialize<D: serde::Deserializer<'de>>(de: D) -> Result<Self, D::Error> {
        let name = String::deserialize(de)?;
        DiscreteOrigin::from_name(&name)
            .map(RawMethod)
            .ok_or_else(|| serde::de::Error::unknown_variant(&name, &DiscreteOrigin::NAMES))
    }
}

/// The eight discrete matrices with `dt` and `method` (written out: `deny_unknown_fields`
/// does not combine with `flatten`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawDiscrete {
    pub(crate) dt: f64,
    pub(crate) method: RawMethod,
    pub(crate) a: RawMatrix,
    pub(crate) b_u: RawMatrix,
    pub(crate) b_y: RawMatrix,
    pub(crate) c: RawMatrix,
    pub(crate) d: RawMatrix,
    pub(crate) c_r: RawMatrix,
    pub(crate) d_ru: RawMatrix,
    pub(crate) d_ry: RawMatrix,
}

/// The schedule of format version 2: the parameter, its column and unit, the breakpoints,
/// the sample time and method of every form, and one form (the eight matrices) per breakpoint.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSchedule {
    pub(crate) parameter: String,
    pub(crate) signal: String,
    pub(crate) unit: String,
    pub(crate) breakpoints: Vec<f64>,
    pub(crate) dt: f64,
    pub(crate) method: RawMethod,
    pub(crate) discrete: Vec<RawContinuous>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSignal {
    pub(crate) name: String,
    pub(crate) unit: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSignals {
    pub(crate) y: Vec<RawSignal>,
    pub(crate) u: Vec<RawSignal>,
    pub(crate) r: Vec<RawSignal>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawCusum {
    pub(crate) mu0: f64,
    pub(crate) sigma: f64,
    pub(crate) k: f64,
    pub(crate) h: f64,
    pub(crate) reset: bool,
    pub(crate) head_start: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawFile {
    /// Checked before (`crate::read`), as the first thing.
    #[serde(rename = "format")]
    _format: IgnoredAny,
    /// Checked before, with `format`.
    #[serde(rename = "version")]
    _version: IgnoredAny,
    #[serde(default)]
    pub(crate) continuous: Option<RawContinuous>,
    #[serde(default)]
    pub(crate) discrete: Option<RawDiscrete>,
    #[serde(default)]
    pub(crate) schedule: Option<RawSchedule>,
    pub(crate) signals: RawSignals,
    #[serde(default)]
    pub(crate) cusum: Option<Vec<RawCusum>>,
    #[serde(default, deserialize_with = "strict_object")]
    pub(crate) provenance: Option<Map<String, Value>>,
}

/// Reads a JSON object like `Map<String, Value>` does, but a key repeated in it or in any
/// object nested in it is an error (serde_json's own maps keep the last one silently).
fn strict_object<'de, D: serde::Deserializer<'de>>(
    de: D,
) -> Result<Option<Map<String, Value>>, D::Error> {
    match StrictValue::deserialize(de)?.0 {
        Value::Object(map) => Ok(Some(map)),
        other => Err(serde::de::Error::invalid_type(
            serde::de::Unexpected::Other(json_kind(&other)),
            &"an object",
        )),
    }
}

fn json_kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

/// A JSON value whose objects have unique keys at every depth.
struct StrictValue(Value);

impl<'de> Deserialize<'de> for StrictValue {
    fn deserialize<D: serde::Deserializer<'de>>(de: D) -> Result<Self, D::Error> {
        de.deserialize_any(StrictVisitor).map(StrictValue)
    }
}

struct StrictVisitor;

impl<'de> serde::de::Visitor<'de> for StrictVisitor {
    type Value = Value;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("any JSON value")
    }
    fn visit_bool<E>(self, v: bool) -> Result<Value, E> {
        Ok(Value::Bool(v))
    }
    fn visit_i64<E>(self, v: i64) -> Result<Value, E> {
        Ok(Value::from(v))
    }
    fn visit_u64<E>(self, v: u64) -> Result<Value, E> {
        Ok(Value::from(v))
    }
    fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Value, E> {
        serde_json::Number::from_f64(v)
            .map(Value::Number)
            .ok_or_else(|| E::custom("a non-finite number"))
    }
    fn visit_str<E>(self, v: &str) -> Result<Value, E> {
        Ok(Value::String(v.to_owned()))
    }
    fn visit_string<E>(self, v: String) -> Result<Value, E> {
        Ok(Value::String(v))
    }
    fn visit_unit<E>(self) -> Result<Value, E> {
        Ok(Value::Null)
    }
    fn visit_none<E>(self) -> Result<Value, E> {
        Ok(Value::Null)
    }
    fn visit_some<D: serde::Deserializer<'de>>(self, de: D) -> Result<Value, D::Error> {
        StrictValue::deserialize(de).map(|v| v.0)
    }
    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Value, A::Error> {
        let mut items = Vec::new();
        while let Some(StrictValue(v)) = seq.next_element()? {
            items.push(v);
        }
        Ok(Value::Array(items))
    }
    fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<Value, A::Error> {
        let mut out = Map::new();
        while let Some(key) = map.next_key::<String>()? {
            let StrictValue(value) = map.next_value()?;
            if out.contains_key(&key) {
                return Err(serde::de::Error::custom(format!("duplicate key `{key}`")));
            }
            out.insert(key, value);
        }
        Ok(Value::Object(out))
    }
}
