//! The controller file, format version 1 (`docs/controller-format.md`): its data model, the
//! parser with validation, conversion to the runtime types, and the writer.
//!
//! The file carries one observer-controller of eq. (4) from the design side to a runtime, in
//! its continuous form (time in seconds), a discretised form (with its sample time `dt` in
//! seconds and method), or both; the names and units of `y`, `u` and `r`; CUSUM settings per
//! residual; and free-form provenance. Numbers are parsed correctly rounded and written in
//! the shortest form that reads back to the same double, so a file round-trips bit-exactly.
//!
//! No I/O: [`parse`] reads from a `&str` and [`ControllerFile::to_json`] returns a `String`.

use std::collections::HashSet;

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use thiserror::Error;

use crate::controller::{Controller, ControllerMatrices, DiscreteController};
use crate::cusum::{AfterAlarm, Cusum, CusumChannel};
use crate::error::CoreError;
use crate::state_space::Discretization;

/// Value of the top-level `format` key.
pub const FORMAT: &str = "fdcontrol-controller";
/// The format version this module writes.
pub const VERSION: u64 = 1;
/// The format versions this module reads.
pub const SUPPORTED_VERSIONS: [u64; 1] = [1];
/// Relative tolerance within which a requested sample time matches the file's discrete `dt`
/// (see [`ControllerFile::runtime`]).
pub const DT_MATCH_RTOL: f64 = 1e-9;

/// Why a controller file could not be read or built. Every variant names where: a JSON path
/// such as `discrete.b_y.data[3]`, and serde_json's line and column (1-based) when the
/// problem was found while reading the text.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum FileError {
    /// The text is not JSON (or is truncated).
    #[error("invalid JSON at line {line}, column {column}: {message}")]
    Syntax {
        /// Line of the error, 1-based.
        line: usize,
        /// Column of the error, 1-based.
        column: usize,
        /// serde_json's description.
        message: String,
    },
    /// A key is missing, unknown, duplicated or of the wrong type.
    #[error("`{path}` at line {line}, column {column}: {message}")]
    Field {
        /// JSON path of the offending value (`.` for the top level).
        path: String,
        /// Line, 1-based.
        line: usize,
        /// Column, 1-based.
        column: usize,
        /// What is wrong.
        message: String,
    },
    /// The file is well-typed but its content is inconsistent or out of range.
    #[error("`{path}`: {message}")]
    Invalid {
        /// JSON path of the offending value.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// The `format` key is not [`FORMAT`].
    #[error("`format` is {found}, expected \"{FORMAT}\" (not an fdcontrol controller file)")]
    Format {
        /// The value found, as JSON.
        found: String,
    },
    /// The `version` key names a version this reader does not support.
    #[error("unsupported format version {found}; this reader supports version {supported}")]
    Version {
        /// The value found, as JSON.
        found: String,
        /// The supported versions, e.g. `"1"`.
        supported: String,
    },
    /// No form of the controller can run at the requested sample time.
    #[error(
        "the controller file has only a discrete form with dt = {file_dt} s, which does not \
         match the sample time {requested_dt} s (relative tolerance {DT_MATCH_RTOL:e}), and no \
         continuous form to discretise"
    )]
    SampleTime {
        /// Sample time of the file's discrete form, seconds.
        file_dt: f64,
        /// The sample time asked for, seconds.
        requested_dt: f64,
    },
}

impl FileError {
    fn invalid(path: impl Into<String>, message: impl Into<String>) -> Self {
        FileError::Invalid {
            path: path.into(),
            message: message.into(),
        }
    }

    /// A [`CoreError`] raised while building the part of the file at `prefix`, with the
    /// argument it names appended to the path (`continuous` + `b_y` -> `continuous.b_y`).
    fn from_core(prefix: &str, e: CoreError) -> Self {
        let name = match &e {
            CoreError::Shape { name, .. }
            | CoreError::NonFinite { name, .. }
            | CoreError::Parameter { name, .. }
            | CoreError::Length { name, .. } => Some(name.as_str()),
            CoreError::Singular { .. } => None,
        };
        let path = match name {
            Some(n) if n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') => {
                format!("{prefix}.{n}")
            }
            _ => prefix.to_owned(),
        };
        FileError::invalid(path, e.to_string())
    }
}

// ---------------------------------------------------------------------------------------------
// The serde model: exactly the JSON of the format, nothing validated yet.

/// `{"shape": [rows, cols], "data": [row-major entries]}`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMatrix {
    shape: [usize; 2],
    data: Vec<f64>,
}

/// The eight matrices of eq. (4).
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawContinuous {
    a: RawMatrix,
    b_u: RawMatrix,
    b_y: RawMatrix,
    c: RawMatrix,
    d: RawMatrix,
    c_r: RawMatrix,
    d_ru: RawMatrix,
    d_ry: RawMatrix,
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
enum RawMethod {
    Zoh,
    Rk4,
}

/// The eight discrete matrices with `dt` and `method` (written out: `deny_unknown_fields`
/// does not combine with `flatten`).
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDiscrete {
    dt: f64,
    method: RawMethod,
    a: RawMatrix,
    b_u: RawMatrix,
    b_y: RawMatrix,
    c: RawMatrix,
    d: RawMatrix,
    c_r: RawMatrix,
    d_ru: RawMatrix,
    d_ry: RawMatrix,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSignal {
    name: String,
    unit: String,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSignals {
    y: Vec<RawSignal>,
    u: Vec<RawSignal>,
    r: Vec<RawSignal>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCusum {
    mu0: f64,
    sigma: f64,
    k: f64,
    h: f64,
    reset: bool,
    head_start: f64,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    format: String,
    version: u64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    continuous: Option<RawContinuous>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    discrete: Option<RawDiscrete>,
    signals: RawSignals,
    #[serde(default)]
    cusum: Option<Vec<RawCusum>>,
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "strict_object"
    )]
    provenance: Option<Map<String, Value>>,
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

// ---------------------------------------------------------------------------------------------
// The validated model.

/// A named signal with its unit (SI, spelled as in the plant model, e.g. `"m/s^2"`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Signal {
    /// Name, unique across `y`, `u` and `r` of one file.
    pub name: String,
    /// Unit; may be empty (unspecified).
    pub unit: String,
}

impl Signal {
    /// Signal `name` in `unit`.
    pub fn new(name: impl Into<String>, unit: impl Into<String>) -> Self {
        Signal {
            name: name.into(),
            unit: unit.into(),
        }
    }
}

/// Names and units of the measurements `y` (ny), controls `u` (nu) and residuals `r` (nr).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Signals {
    /// Measurements, in the order of the columns of `b_y`.
    pub y: Vec<Signal>,
    /// Controls, in the order of the rows of `c`.
    pub u: Vec<Signal>,
    /// Residuals, in the order of the rows of `c_r`.
    pub r: Vec<Signal>,
}

/// CUSUM settings of one residual channel (see [`crate::cusum`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CusumSettings {
    /// Fault-free mean of the residual (units of the residual).
    pub mu0: f64,
    /// Fault-free standard deviation (units of the residual), `> 0`.
    pub sigma: f64,
    /// Drift in units of `sigma`, `>= 0`.
    pub k: f64,
    /// Threshold in units of `sigma`, `> 0`.
    pub h: f64,
    /// Restart the statistic after an alarm (`true`) or alarm once per crossing (`false`).
    pub reset: bool,
    /// Start value of both statistics, `0 <= head_start < h`.
    pub head_start: f64,
}

impl CusumSettings {
    /// The channel parameters of the runtime.
    pub fn channel(&self) -> CusumChannel {
        CusumChannel {
            k: self.k,
            h: self.h,
            mu0: self.mu0,
            sigma: self.sigma,
            head_start: self.head_start,
        }
    }

    /// What the runtime does after an alarm.
    pub fn after_alarm(&self) -> AfterAlarm {
        if self.reset {
            AfterAlarm::Reset
        } else {
            AfterAlarm::Continue
        }
    }
}

/// The discretised form stored in a file: a validated runtime (state zero) and how it was
/// obtained.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteForm {
    controller: DiscreteController,
    method: Discretization,
}

impl DiscreteForm {
    /// Validates discrete matrices (`m.a = Ad`, `m.b_u = Bud`, `m.b_y = Byd`) at sample time
    /// `dt` seconds.
    pub fn new(m: ControllerMatrices, dt: f64, method: Discretization) -> Result<Self, FileError> {
        let controller =
            DiscreteController::new(m, dt).map_err(|e| FileError::from_core("discrete", e))?;
        Ok(DiscreteForm { controller, method })
    }

    /// The runtime, state zero.
    pub fn controller(&self) -> &DiscreteController {
        &self.controller
    }

    /// Sample time in seconds.
    pub fn dt(&self) -> f64 {
        self.controller.dt()
    }

    /// How the form was obtained from the continuous one.
    pub fn method(&self) -> Discretization {
        self.method
    }
}

/// Where the runtime chosen by [`ControllerFile::runtime`] came from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RuntimeSource {
    /// The file's discrete form, obtained by `method` at the file's `dt`.
    FileDiscrete {
        /// The method stored in the file.
        method: Discretization,
    },
    /// The continuous form, discretised here by `method` at the requested sample time.
    Discretized {
        /// The method used.
        method: Discretization,
    },
}

/// Free-form provenance (γ, plant name, creation time, ...): never used by a runtime.
pub type Provenance = Map<String, Value>;

/// A validated controller file (format version 1).
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerFile {
    continuous: Option<Controller>,
    discrete: Option<DiscreteForm>,
    signals: Signals,
    cusum: Option<Vec<CusumSettings>>,
    provenance: Provenance,
}

/// `(n, nu, ny, nr)`.
type Dims = (usize, usize, usize, usize);

impl ControllerFile {
    /// Assembles a file from its parts, checking what spans them: at least one form; both
    /// forms of the same dimensions; one signal per `y`, `u`, `r` channel with valid, unique
    /// names; `cusum` (when given) with one valid entry per residual.
    pub fn new(
        continuous: Option<Controller>,
        discrete: Option<DiscreteForm>,
        signals: Signals,
        cusum: Option<Vec<CusumSettings>>,
        provenance: Provenance,
    ) -> Result<Self, FileError> {
        let dims = match (&continuous, &discrete) {
            (None, None) => {
                return Err(FileError::invalid(
                    ".",
                    "the file has neither a `continuous` nor a `discrete` form",
                ));
            }
            (Some(c), None) => (c.n(), c.nu(), c.ny(), c.nr()),
            (None, Some(d)) => discrete_dims(d),
            (Some(c), Some(d)) => {
                let cd = (c.n(), c.nu(), c.ny(), c.nr());
                let dd = discrete_dims(d);
                if cd != dd {
                    return Err(FileError::invalid(
                        "discrete",
                        format!(
                            "dimensions (n, nu, ny, nr) = {dd:?} differ from those of \
                             `continuous`, {cd:?}"
                        ),
                    ));
                }
                cd
            }
        };
        check_signals(&signals, dims)?;
        if let Some(settings) = &cusum {
            check_cusum(settings, dims.3)?;
        }
        Ok(ControllerFile {
            continuous,
            discrete,
            signals,
            cusum,
            provenance,
        })
    }

    /// The continuous form, if the file has one.
    pub fn continuous(&self) -> Option<&Controller> {
        self.continuous.as_ref()
    }

    /// The discrete form, if the file has one.
    pub fn discrete(&self) -> Option<&DiscreteForm> {
        self.discrete.as_ref()
    }

    /// Names and units of `y`, `u`, `r`.
    pub fn signals(&self) -> &Signals {
        &self.signals
    }

    /// CUSUM settings, one per residual, if the file has them.
    pub fn cusum(&self) -> Option<&[CusumSettings]> {
        self.cusum.as_deref()
    }

    /// Provenance (empty when the file has none).
    pub fn provenance(&self) -> &Provenance {
        &self.provenance
    }

    fn dims(&self) -> Dims {
        match (&self.continuous, &self.discrete) {
            (Some(c), _) => (c.n(), c.nu(), c.ny(), c.nr()),
            (None, Some(d)) => discrete_dims(d),
            (None, None) => (0, 0, 0, 0),
        }
    }

    /// Number of controller states `n`.
    pub fn n(&self) -> usize {
        self.dims().0
    }
    /// Number of controls `nu`.
    pub fn nu(&self) -> usize {
        self.dims().1
    }
    /// Number of measurements `ny`.
    pub fn ny(&self) -> usize {
        self.dims().2
    }
    /// Number of residuals `nr`.
    pub fn nr(&self) -> usize {
        self.dims().3
    }

    /// The runtime at sample time `dt` seconds (state zero): the file's discrete form when
    /// its `dt` matches (relative [`DT_MATCH_RTOL`]); otherwise the continuous form
    /// discretised by `method`; otherwise [`FileError::SampleTime`] naming both sample times.
    pub fn runtime(
        &self,
        dt: f64,
        method: Discretization,
    ) -> Result<(DiscreteController, RuntimeSource), FileError> {
        if let Some(d) = &self.discrete
            && (d.dt() - dt).abs() <= DT_MATCH_RTOL * d.dt()
        {
            return Ok((
                d.controller.clone(),
                RuntimeSource::FileDiscrete { method: d.method },
            ));
        }
        match (&self.continuous, &self.discrete) {
            (Some(c), _) => {
                let runtime = c
                    .discretize(dt, method)
                    .map_err(|e| FileError::from_core("continuous", e))?;
                Ok((runtime, RuntimeSource::Discretized { method }))
            }
            (None, Some(d)) => Err(FileError::SampleTime {
                file_dt: d.dt(),
                requested_dt: dt,
            }),
            (None, None) => Err(FileError::invalid(".", "the file has no controller form")),
        }
    }

    /// One single-channel [`Cusum`] per residual (the file's `reset` is per channel, the
    /// runtime's per evaluator); empty when the file has no CUSUM settings.
    pub fn cusums(&self) -> Result<Vec<Cusum>, FileError> {
        let Some(settings) = &self.cusum else {
            return Ok(Vec::new());
        };
        settings
            .iter()
            .enumerate()
            .map(|(i, s)| {
                Cusum::new(vec![s.channel()], s.after_alarm())
                    .map_err(|e| cusum_error(i, &e.to_string(), &e))
            })
            .collect()
    }

    /// The file as JSON text (format version [`VERSION`], two-space indentation, matrices
    /// row-major, numbers in shortest round-trip form).
    pub fn to_json(&self) -> String {
        let raw = RawFile {
            format: FORMAT.to_owned(),
            version: VERSION,
            continuous: self.continuous.as_ref().map(|c| {
                let m = c.matrices();
                RawContinuous {
                    a: raw_matrix(&m.a),
                    b_u: raw_matrix(&m.b_u),
                    b_y: raw_matrix(&m.b_y),
                    c: raw_matrix(&m.c),
                    d: raw_matrix(&m.d),
                    c_r: raw_matrix(&m.c_r),
                    d_ru: raw_matrix(&m.d_ru),
                    d_ry: raw_matrix(&m.d_ry),
                }
            }),
            discrete: self.discrete.as_ref().map(|d| {
                let m = d.controller.matrices();
                RawDiscrete {
                    dt: d.dt(),
                    method: match d.method {
                        Discretization::Zoh => RawMethod::Zoh,
                        Discretization::Rk4 => RawMethod::Rk4,
                    },
                    a: raw_matrix(&m.a),
                    b_u: raw_matrix(&m.b_u),
                    b_y: raw_matrix(&m.b_y),
                    c: raw_matrix(&m.c),
                    d: raw_matrix(&m.d),
                    c_r: raw_matrix(&m.c_r),
                    d_ru: raw_matrix(&m.d_ru),
                    d_ry: raw_matrix(&m.d_ry),
                }
            }),
            signals: RawSignals {
                y: raw_signals(&self.signals.y),
                u: raw_signals(&self.signals.u),
                r: raw_signals(&self.signals.r),
            },
            cusum: self.cusum.as_ref().map(|all| {
                all.iter()
                    .map(|s| RawCusum {
                        mu0: s.mu0,
                        sigma: s.sigma,
                        k: s.k,
                        h: s.h,
                        reset: s.reset,
                        head_start: s.head_start,
                    })
                    .collect()
            }),
            provenance: (!self.provenance.is_empty()).then(|| self.provenance.clone()),
        };
        // Serialising plain structs of finite numbers, strings and JSON values cannot fail.
        serde_json::to_string_pretty(&raw).unwrap_or_default()
    }
}

fn discrete_dims(d: &DiscreteForm) -> Dims {
    let c = &d.controller;
    (c.n(), c.nu(), c.ny(), c.nr())
}

fn raw_matrix(m: &DMatrix<f64>) -> RawMatrix {
    let data = (0..m.nrows())
        .flat_map(|i| (0..m.ncols()).map(move |j| (i, j)))
        .map(|ij| m[ij])
        .collect();
    RawMatrix {
        shape: [m.nrows(), m.ncols()],
        data,
    }
}

fn raw_signals(s: &[Signal]) -> Vec<RawSignal> {
    s.iter()
        .map(|s| RawSignal {
            name: s.name.clone(),
            unit: s.unit.clone(),
        })
        .collect()
}

/// A CUSUM parameter error of channel `i` as `cusum[i].<name>`; the core names parameters
/// `k[0]` for a single-channel evaluator.
fn cusum_error(i: usize, message: &str, e: &CoreError) -> FileError {
    let field = match e {
        CoreError::Parameter { name, .. } => name.split('[').next().unwrap_or_default(),
        _ => "",
    };
    let path = if field.is_empty() {
        format!("cusum[{i}]")
    } else {
        format!("cusum[{i}].{field}")
    };
    FileError::invalid(path, message.replace("[0]", &format!("[{i}]")))
}

fn check_cusum(settings: &[CusumSettings], nr: usize) -> Result<(), FileError> {
    if settings.len() != nr {
        return Err(FileError::invalid(
            "cusum",
            format!(
                "has {} entries, expected one per residual (nr = {nr}), or null",
                settings.len()
            ),
        ));
    }
    for (i, s) in settings.iter().enumerate() {
        Cusum::new(vec![s.channel()], s.after_alarm())
            .map_err(|e| cusum_error(i, &e.to_string(), &e))?;
    }
    Ok(())
}

/// Why `name` is not a valid signal name, if it is not: it must be non-empty, without
/// leading or trailing whitespace, and free of control characters, commas and double quotes
/// (it becomes a CSV header cell).
pub fn signal_name_problem(name: &str) -> Option<&'static str> {
    if name.is_empty() {
        Some("is empty")
    } else if name.trim() != name {
        Some("has leading or trailing whitespace")
    } else if name.chars().any(char::is_control) {
        Some("contains a control character")
    } else if name.contains(',') || name.contains('"') {
        Some("contains a comma or a double quote")
    } else {
        None
    }
}

fn check_signals(signals: &Signals, (_, nu, ny, nr): Dims) -> Result<(), FileError> {
    let mut seen: HashSet<&str> = HashSet::new();
    for (key, list, want, dim) in [
        ("y", &signals.y, ny, "ny"),
        ("u", &signals.u, nu, "nu"),
        ("r", &signals.r, nr, "nr"),
    ] {
        if list.len() != want {
            return Err(FileError::invalid(
                format!("signals.{key}"),
                format!(
                    "has {} entries, expected {dim} = {want} (from the matrices)",
                    list.len()
                ),
            ));
        }
        for (i, s) in list.iter().enumerate() {
            let path = format!("signals.{key}[{i}].name");
            if let Some(problem) = signal_name_problem(&s.name) {
                return Err(FileError::invalid(path, format!("{:?} {problem}", s.name)));
            }
            if !seen.insert(s.name.as_str()) {
                return Err(FileError::invalid(
                    path,
                    format!(
                        "{:?} is used twice (names are unique across y, u and r)",
                        s.name
                    ),
                ));
            }
            if s.unit.chars().any(char::is_control) {
                return Err(FileError::invalid(
                    format!("signals.{key}[{i}].unit"),
                    format!("{:?} contains a control character", s.unit),
                ));
            }
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Parsing.

/// The message of a serde_json error without serde_json's own " at line L column C" suffix.
fn bare_message(e: &serde_json::Error) -> String {
    let text = e.to_string();
    let suffix = format!(" at line {} column {}", e.line(), e.column());
    text.strip_suffix(&suffix).unwrap_or(&text).to_owned()
}

fn json_error(path: &str, e: &serde_json::Error) -> FileError {
    match e.classify() {
        serde_json::error::Category::Data => FileError::Field {
            path: if path.is_empty() { "." } else { path }.to_owned(),
            line: e.line(),
            column: e.column(),
            message: bare_message(e),
        },
        _ => FileError::Syntax {
            line: e.line(),
            column: e.column(),
            message: bare_message(e),
        },
    }
}

/// Checks JSON syntax, that the top level is an object, and its `format` and `version`, before
/// anything else, so that a file of another format or version is reported as such rather
/// than by its first unknown key.
fn check_header(text: &str) -> Result<(), FileError> {
    let top: Map<String, Value> = serde_json::from_str(text).map_err(|e| json_error("", &e))?;
    match top.get("format") {
        Some(Value::String(s)) if s == FORMAT => {}
        Some(other) => {
            return Err(FileError::Format {
                found: other.to_string(),
            });
        }
        None => {
            return Err(FileError::invalid(
                "format",
                "missing (the file has no `format` key)",
            ));
        }
    }
    let supported = SUPPORTED_VERSIONS.map(|v| v.to_string()).join(", ");
    match top.get("version") {
        Some(Value::Number(v)) if v.as_u64().is_some_and(|v| SUPPORTED_VERSIONS.contains(&v)) => {
            Ok(())
        }
        Some(other) => Err(FileError::Version {
            found: other.to_string(),
            supported,
        }),
        None => Err(FileError::invalid(
            "version",
            format!("missing (the file has no `version` key; supported: {supported})"),
        )),
    }
}

/// Row-major `data` of `shape` as a matrix; `path` names it in errors.
fn matrix(path: &str, raw: RawMatrix) -> Result<DMatrix<f64>, FileError> {
    let [rows, cols] = raw.shape;
    let Some(len) = rows.checked_mul(cols) else {
        return Err(FileError::invalid(
            format!("{path}.shape"),
            format!("[{rows}, {cols}] overflows"),
        ));
    };
    if raw.data.len() != len {
        return Err(FileError::invalid(
            format!("{path}.data"),
            format!(
                "has {} entries, expected rows x cols = {rows} x {cols} = {len} from `shape`",
                raw.data.len()
            ),
        ));
    }
    if let Some(i) = raw.data.iter().position(|v| !v.is_finite()) {
        return Err(FileError::invalid(
            format!("{path}.data[{i}]"),
            format!("is {}, entries must be finite", raw.data[i]),
        ));
    }
    Ok(DMatrix::from_row_slice(rows, cols, &raw.data))
}

#[allow(clippy::too_many_arguments)]
fn matrices(
    prefix: &str,
    a: RawMatrix,
    b_u: RawMatrix,
    b_y: RawMatrix,
    c: RawMatrix,
    d: RawMatrix,
    c_r: RawMatrix,
    d_ru: RawMatrix,
    d_ry: RawMatrix,
) -> Result<ControllerMatrices, FileError> {
    let m = |name: &str, raw| matrix(&format!("{prefix}.{name}"), raw);
    Ok(ControllerMatrices {
        a: m("a", a)?,
        b_u: m("b_u", b_u)?,
        b_y: m("b_y", b_y)?,
        c: m("c", c)?,
        d: m("d", d)?,
        c_r: m("c_r", c_r)?,
        d_ru: m("d_ru", d_ru)?,
        d_ry: m("d_ry", d_ry)?,
    })
}

fn signals(raw: Vec<RawSignal>) -> Vec<Signal> {
    raw.into_iter()
        .map(|s| Signal {
            name: s.name,
            unit: s.unit,
        })
        .collect()
}

/// Parses and validates a controller file (format version 1).
///
/// Checks, in order: JSON syntax; `format` and `version` (before any other key, so that a
/// file of another version is reported as such); keys and types of every value (unknown keys
/// are errors); every matrix's `data` length against its `shape` and finiteness; shapes
/// within each form; `dt > 0`; equal dimensions of both forms; signals; CUSUM settings.
pub fn parse(text: &str) -> Result<ControllerFile, FileError> {
    check_header(text)?;
    let mut de = serde_json::Deserializer::from_str(text);
    let raw: RawFile = serde_path_to_error::deserialize(&mut de)
        .map_err(|e| json_error(&e.path().to_string(), e.inner()))?;
    de.end().map_err(|e| json_error("", &e))?;

    let continuous = match raw.continuous {
        Some(c) => {
            let m = matrices(
                "continuous",
                c.a,
                c.b_u,
                c.b_y,
                c.c,
                c.d,
                c.c_r,
                c.d_ru,
                c.d_ry,
            )?;
            Some(Controller::new(m).map_err(|e| FileError::from_core("continuous", e))?)
        }
        None => None,
    };
    let discrete = match raw.discrete {
        Some(d) => {
            let m = matrices(
                "discrete", d.a, d.b_u, d.b_y, d.c, d.d, d.c_r, d.d_ru, d.d_ry,
            )?;
            let method = match d.method {
                RawMethod::Zoh => Discretization::Zoh,
                RawMethod::Rk4 => Discretization::Rk4,
            };
            Some(DiscreteForm::new(m, d.dt, method)?)
        }
        None => None,
    };
    let cusum = raw.cusum.map(|all| {
        all.into_iter()
            .map(|c| CusumSettings {
                mu0: c.mu0,
                sigma: c.sigma,
                k: c.k,
                h: c.h,
                reset: c.reset,
                head_start: c.head_start,
            })
            .collect()
    });
    ControllerFile::new(
        continuous,
        discrete,
        Signals {
            y: signals(raw.signals.y),
            u: signals(raw.signals.u),
            r: signals(raw.signals.r),
        },
        cusum,
        raw.provenance.unwrap_or_default(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The example of `docs/controller-format.md`, with a discrete form added.
    const EXAMPLE: &str = r#"{
      "format": "fdcontrol-controller",
      "version": 1,
      "continuous": {
        "a": {"shape": [1, 1], "data": [-2.0]},
        "b_u": {"shape": [1, 1], "data": [0.0]},
        "b_y": {"shape": [1, 1], "data": [1.0]},
        "c": {"shape": [1, 1], "data": [-0.5]},
        "d": {"shape": [1, 1], "data": [0.0]},
        "c_r": {"shape": [1, 1], "data": [1.0]},
        "d_ru": {"shape": [1, 1], "data": [0.0]},
        "d_ry": {"shape": [1, 1], "data": [0.25]}
      },
      "discrete": {
        "dt": 0.001, "method": "zoh",
        "a": {"shape": [1, 1], "data": [0.9980019986673331]},
        "b_u": {"shape": [1, 1], "data": [0.0]},
        "b_y": {"shape": [1, 1], "data": [0.0009990006663334665]},
        "c": {"shape": [1, 1], "data": [-0.5]},
        "d": {"shape": [1, 1], "data": [0.0]},
        "c_r": {"shape": [1, 1], "data": [1.0]},
        "d_ru": {"shape": [1, 1], "data": [0.0]},
        "d_ry": {"shape": [1, 1], "data": [0.25]}
      },
      "signals": {
        "y": [{"name": "y1", "unit": "m"}],
        "u": [{"name": "u1", "unit": "N"}],
        "r": [{"name": "r1", "unit": "m"}]
      },
      "cusum": [{"mu0": 0.0, "sigma": 0.01, "k": 0.5, "h": 8.0, "reset": true,
                 "head_start": 0.0}],
      "provenance": {"gamma": 0.51, "gamma_verified": 0.507, "certified": true,
                     "plant": "example", "fdcontrol_version": "0.1.0",
                     "created": "2026-12-12T22:00:00Z"}
    }"#;

    fn edited(from: &str, to: &str) -> String {
        assert!(EXAMPLE.contains(from), "{from} not in the example");
        EXAMPLE.replacen(from, to, 1)
    }

    fn err(text: &str) -> FileError {
        match parse(text) {
            Ok(_) => panic!("parsed although it should not:\n{text}"),
            Err(e) => e,
        }
    }

    fn invalid_path(e: &FileError) -> &str {
        match e {
            FileError::Invalid { path, .. } | FileError::Field { path, .. } => path,
            other => panic!("expected a field error, got {other:?}"),
        }
    }

    #[test]
    fn the_example_parses_with_every_part() {
        let f = parse(EXAMPLE).unwrap();
        assert_eq!((f.n(), f.nu(), f.ny(), f.nr()), (1, 1, 1, 1));
        assert_eq!(f.continuous().unwrap().a()[(0, 0)], -2.0);
        let d = f.discrete().unwrap();
        assert_eq!(d.dt(), 0.001);
        assert_eq!(d.method(), Discretization::Zoh);
        assert_eq!(d.controller().a()[(0, 0)], 0.9980019986673331);
        assert_eq!(f.signals().y, vec![Signal::new("y1", "m")]);
        assert_eq!(f.signals().u[0].unit, "N");
        let c = f.cusum().unwrap();
        assert_eq!((c[0].sigma, c[0].h, c[0].reset), (0.01, 8.0, true));
        assert_eq!(f.provenance()["plant"], Value::from("example"));
        assert_eq!(f.cusums().unwrap().len(), 1);
    }

    #[test]
    fn matrices_are_row_major() {
        let text = edited(
            r#""b_y": {"shape": [1, 1], "data": [1.0]},"#,
            r#""b_y": {"shape": [1, 3], "data": [1.0, 2.0, 3.0]},"#,
        )
        .replacen(
            r#""d": {"shape": [1, 1], "data": [0.0]},"#,
            r#""d": {"shape": [1, 3], "data": [4.0, 5.0, 6.0]},"#,
            1,
        )
        .replacen(
            r#""d_ry": {"shape": [1, 1], "data": [0.25]}"#,
            r#""d_ry": {"shape": [1, 3], "data": [7.0, 8.0, 9.0]}"#,
            1,
        );
        let text = text.replacen(r#""discrete": {"#, r#""unused": {"#, 1);
        let start = text.find(r#""unused""#).unwrap();
        let end = start + text[start..].find("},\n      \"signals\"").unwrap() + 3;
        let text = format!("{}{}", &text[..start], &text[end..]).replacen(
            r#""y": [{"name": "y1", "unit": "m"}]"#,
            r#""y": [{"name": "y1", "unit": "m"}, {"name": "y2", "unit": "m"},
                     {"name": "y3", "unit": "m"}]"#,
            1,
        );
        let f = parse(&text).unwrap();
        let c = f.continuous().unwrap();
        assert_eq!(c.b_y().as_slice(), &[1.0, 2.0, 3.0]);
        assert_eq!(c.d()[(0, 2)], 6.0);
        assert!(f.discrete().is_none());

        let two_by_two = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 3.0, 4.0]);
        let raw = raw_matrix(&two_by_two);
        assert_eq!(raw.data, vec![1.0, 2.0, 3.0, 4.0]);
        assert_eq!(matrix("m", raw).unwrap(), two_by_two);
    }

    #[test]
    fn to_json_round_trips_bit_exactly() {
        let awkward = [
            0.1,
            -0.0,
            1e-310,
            f64::MAX,
            f64::MIN_POSITIVE,
            1.0 / 3.0,
            -2.5e-17,
            123456789.12345679,
        ];
        let data: Vec<String> = awkward.iter().map(|v| format!("{v:e}")).collect();
        let text = edited(
            r#""a": {"shape": [1, 1], "data": [-2.0]},"#,
            r#""a": {"shape": [1, 1], "data": [-2.0]}, "#,
        )
        .replacen(
            r#""b_y": {"shape": [1, 1], "data": [1.0]},"#,
            &format!(
                r#""b_y": {{"shape": [1, 8], "data": [{}]}},"#,
                data.join(", ")
            ),
            1,
        );
        // Give every form eight measurements so the file stays consistent.
        let text = text
            .replace(
                r#""d": {"shape": [1, 1], "data": [0.0]},"#,
                r#""d": {"shape": [1, 8], "data": [0, 0, 0, 0, 0, 0, 0, 0]},"#,
            )
            .replace(
                r#""d_ry": {"shape": [1, 1], "data": [0.25]}"#,
                r#""d_ry": {"shape": [1, 8], "data": [0.25, 0, 0, 0, 0, 0, 0, 0]}"#,
            )
            .replacen(
                r#""b_y": {"shape": [1, 1], "data": [0.0009990006663334665]},"#,
                r#""b_y": {"shape": [1, 8], "data": [1, 2, 3, 4, 5, 6, 7, 8]},"#,
                1,
            )
            .replacen(
                r#""y": [{"name": "y1", "unit": "m"}]"#,
                r#""y": [{"name": "y1", "unit": "m"}, {"name": "y2", "unit": ""},
                     {"name": "y3", "unit": ""}, {"name": "y4", "unit": ""},
                     {"name": "y5", "unit": ""}, {"name": "y6", "unit": ""},
                     {"name": "y7", "unit": ""}, {"name": "y8", "unit": "m/s^2"}]"#,
                1,
            );
        let f = parse(&text).unwrap();
        let b_y = f.continuous().unwrap().b_y().clone();
        for (got, want) in b_y.iter().zip(awkward) {
            assert_eq!(got.to_bits(), want.to_bits());
        }
        let again = parse(&f.to_json()).unwrap();
        assert_eq!(again, f);
        for (got, want) in again.continuous().unwrap().b_y().iter().zip(awkward) {
            assert_eq!(got.to_bits(), want.to_bits());
        }
        assert_eq!(again.to_json(), f.to_json());
    }

    #[test]
    fn syntax_errors_give_line_and_column() {
        let text = edited(r#""version": 1,"#, r#""version": 1,,"#);
        match err(&text) {
            FileError::Syntax { line, column, .. } => assert_eq!((line, column), (3, 20)),
            other => panic!("{other:?}"),
        }
        assert!(matches!(err(""), FileError::Syntax { line: 1, .. }));
        assert!(matches!(
            err(&EXAMPLE[..EXAMPLE.len() - 3]),
            FileError::Syntax { .. }
        ));
        assert!(matches!(
            err(&format!("{EXAMPLE} []")),
            FileError::Syntax { .. }
        ));
    }

    #[test]
    fn wrong_format_and_version_are_named_before_anything_else() {
        let e = err(&edited(
            r#""format": "fdcontrol-controller""#,
            r#""format": "other""#,
        ));
        assert_eq!(
            e,
            FileError::Format {
                found: "\"other\"".into()
            }
        );
        // A version-2 file with keys this reader does not know is reported by its version.
        let e = err(&edited(
            r#""version": 1,"#,
            r#""version": 2, "new_key": 0,"#,
        ));
        assert_eq!(
            e,
            FileError::Version {
                found: "2".into(),
                supported: "1".into()
            }
        );
        assert!(e.to_string().contains("unsupported format version 2"));
        assert!(matches!(
            err(&edited(r#""version": 1,"#, r#""version": "1","#)),
            FileError::Version { .. }
        ));
        assert!(matches!(
            err(&edited(r#""version": 1,"#, r#""version": 1.5,"#)),
            FileError::Version { .. }
        ));
        assert_eq!(
            invalid_path(&err(&edited(r#""version": 1,"#, ""))),
            "version"
        );
        assert!(matches!(err("[1, 2]"), FileError::Field { .. }));
    }

    #[test]
    fn unknown_missing_and_mistyped_keys_name_their_path() {
        let e = err(&edited(r#""version": 1,"#, r#""version": 1, "extra": 0,"#));
        assert_eq!(invalid_path(&e), "extra");
        assert!(e.to_string().contains("unknown field `extra`"), "{e}");
        let e = err(&edited(r#""dt": 0.001,"#, r#""dt": 0.001, "dtt": 1,"#));
        assert_eq!(invalid_path(&e), "discrete.dtt");
        let e = err(&edited(
            r#""b_y": {"shape": [1, 1], "data": [1.0]},"#,
            r#""b_y": {"shape": [1, 1], "data": ["1.0"]},"#,
        ));
        assert_eq!(invalid_path(&e), "continuous.b_y.data[0]");
        match &e {
            FileError::Field { line, .. } => assert_eq!(*line, 7),
            other => panic!("{other:?}"),
        }
        let e = err(&edited(r#""method": "zoh""#, r#""method": "euler""#));
        assert_eq!(invalid_path(&e), "discrete.method");
        let e = err(&edited(r#", "reset": true"#, ""));
        assert_eq!(invalid_path(&e), "cusum[0]");
        assert!(e.to_string().contains("missing field `reset`"), "{e}");
        let e = err(&edited(r#""unit": "N""#, r#""unit": 3"#));
        assert_eq!(invalid_path(&e), "signals.u[0].unit");
        let e = err(&edited(
            r#""c": {"shape": [1, 1], "data": [-0.5]},"#,
            r#""c": {"shape": [1, 1], "data": [1e400]},"#,
        ));
        assert!(
            matches!(&e, FileError::Syntax { line: 8, message, .. } if message.contains("out of range")),
            "{e:?}"
        );
        let e = err(&edited(
            r#""format": "fdcontrol-controller","#,
            r#""format": "fdcontrol-controller", "format": "x","#,
        ));
        assert!(
            e.to_string().contains("duplicate field") || matches!(e, FileError::Format { .. }),
            "{e}"
        );
    }

    #[test]
    fn duplicate_provenance_keys_are_errors_at_every_depth() {
        for (from, to) in [
            (r#""gamma": 0.51,"#, r#""gamma": 0.51, "gamma": 0.6,"#),
            (
                r#""gamma": 0.51,"#,
                r#""gamma": 0.51, "nested": {"a": [1, {"b": 1, "b": 2}]},"#,
            ),
        ] {
            let e = err(&edited(from, to));
            assert!(e.to_string().contains("duplicate key"), "{e}");
        }
        let nested = edited(
            r#""gamma": 0.51,"#,
            r#""gamma": 0.51, "n": {"a": [1, {"b": null}]},"#,
        );
        let f = parse(&nested).unwrap();
        assert_eq!(f.provenance()["n"]["a"][1]["b"], Value::Null);
    }

    #[test]
    fn inconsistent_content_is_named() {
        let e = err(&edited(
            r#""c_r": {"shape": [1, 1], "data": [1.0]},"#,
            r#""c_r": {"shape": [1, 1], "data": [1.0, 2.0]},"#,
        ));
        assert_eq!(invalid_path(&e), "continuous.c_r.data");
        assert!(e.to_string().contains("has 2 entries, expected"), "{e}");
        let e = err(&edited(
            r#""c_r": {"shape": [1, 1], "data": [1.0]},"#,
            r#""c_r": {"shape": [1, 2], "data": [1.0, 2.0]},"#,
        ));
        assert_eq!(invalid_path(&e), "continuous.c_r");
        let e = err(&edited(r#""dt": 0.001,"#, r#""dt": -0.001,"#));
        assert_eq!(invalid_path(&e), "discrete.dt");
        let e = err(&edited(
            r#""a": {"shape": [1, 1], "data": [-2.0]},"#,
            r#""a": {"shape": [4294967296, 4294967296], "data": [-2.0]},"#,
        ));
        assert_eq!(invalid_path(&e), "continuous.a.shape");
        let e = err(&edited(
            r#""y": [{"name": "y1", "unit": "m"}]"#,
            r#""y": []"#,
        ));
        assert_eq!(invalid_path(&e), "signals.y");
        let e = err(&edited(r#""name": "r1""#, r#""name": "y1""#));
        assert_eq!(invalid_path(&e), "signals.r[0].name");
        assert!(e.to_string().contains("used twice"), "{e}");
        let e = err(&edited(r#""name": "u1""#, r#""name": "u,1""#));
        assert_eq!(invalid_path(&e), "signals.u[0].name");
        let e = err(&edited(r#""name": "u1""#, r#""name": " u1""#));
        assert_eq!(invalid_path(&e), "signals.u[0].name");
        let e = err(&edited(r#""sigma": 0.01"#, r#""sigma": 0.0"#));
        assert_eq!(invalid_path(&e), "cusum[0].sigma");
        let e = err(&edited(r#""head_start": 0.0"#, r#""head_start": 8.0"#));
        assert_eq!(invalid_path(&e), "cusum[0].head_start");
        let e = err(&edited(
            r#""cusum": [{"mu0""#,
            r#""cusum": [{"mu0": 0.0, "sigma": 1.0, "k": 0.5, "h": 8.0, "reset": false,
                         "head_start": 0.0}, {"mu0""#,
        ));
        assert_eq!(invalid_path(&e), "cusum");
    }

    #[test]
    fn forms_must_agree_and_one_must_exist() {
        let e = err(&edited(
            r#""a": {"shape": [1, 1], "data": [0.9980019986673331]},
        "b_u": {"shape": [1, 1], "data": [0.0]},
        "b_y": {"shape": [1, 1], "data": [0.0009990006663334665]},
        "c": {"shape": [1, 1], "data": [-0.5]},"#,
            r#""a": {"shape": [2, 2], "data": [0.5, 0, 0, 0.5]},
        "b_u": {"shape": [2, 1], "data": [0.0, 0.0]},
        "b_y": {"shape": [2, 1], "data": [1, 1]},
        "c": {"shape": [1, 2], "data": [-0.5, 0]},"#,
        )
        .replacen(
            r#""c_r": {"shape": [1, 1], "data": [1.0]},
        "d_ru": {"shape": [1, 1], "data": [0.0]},
        "d_ry": {"shape": [1, 1], "data": [0.25]}
      },
      "signals""#,
            r#""c_r": {"shape": [1, 2], "data": [1.0, 0]},
        "d_ru": {"shape": [1, 1], "data": [0.0]},
        "d_ry": {"shape": [1, 1], "data": [0.25]}
      },
      "signals""#,
            1,
        ));
        assert_eq!(invalid_path(&e), "discrete");
        assert!(e.to_string().contains("differ"), "{e}");
        let start = EXAMPLE.find(r#""continuous""#).unwrap();
        let end = EXAMPLE.find(r#""signals""#).unwrap();
        let neither = format!("{}{}", &EXAMPLE[..start], &EXAMPLE[end..]);
        assert_eq!(invalid_path(&err(&neither)), ".");
    }

    #[test]
    fn runtime_prefers_a_matching_discrete_form() {
        let f = parse(EXAMPLE).unwrap();
        let (rt, source) = f
            .runtime(0.001 * (1.0 + 1e-12), Discretization::Zoh)
            .unwrap();
        assert_eq!(
            source,
            RuntimeSource::FileDiscrete {
                method: Discretization::Zoh
            }
        );
        assert_eq!(rt.a()[(0, 0)], 0.9980019986673331);
        let (rt, source) = f.runtime(0.002, Discretization::Rk4).unwrap();
        assert_eq!(
            source,
            RuntimeSource::Discretized {
                method: Discretization::Rk4
            }
        );
        // One RK4 step of x' = -2 x: 1 - 2h + (2h)^2/2 - (2h)^3/6 + (2h)^4/24.
        let z: f64 = -0.004;
        let want = 1.0 + z + z * z / 2.0 + z.powi(3) / 6.0 + z.powi(4) / 24.0;
        assert!((rt.a()[(0, 0)] - want).abs() < 1e-15);
        assert_eq!(rt.dt(), 0.002);

        let start = EXAMPLE.find(r#""continuous""#).unwrap();
        let end = EXAMPLE.find(r#""discrete""#).unwrap();
        let only_discrete = parse(&format!("{}{}", &EXAMPLE[..start], &EXAMPLE[end..])).unwrap();
        assert!(only_discrete.continuous().is_none());
        assert!(only_discrete.runtime(0.001, Discretization::Zoh).is_ok());
        let e = only_discrete
            .runtime(0.002, Discretization::Zoh)
            .unwrap_err();
        assert_eq!(
            e,
            FileError::SampleTime {
                file_dt: 0.001,
                requested_dt: 0.002
            }
        );
        assert!(e.to_string().contains("0.001") && e.to_string().contains("0.002"));
    }

    #[test]
    fn cusums_carry_each_channels_reset() {
        let f = parse(&edited(r#""reset": true"#, r#""reset": false"#)).unwrap();
        let c = f.cusums().unwrap();
        assert_eq!(c[0].after_alarm(), AfterAlarm::Continue);
        assert_eq!(c[0].channels()[0].sigma, 0.01);
        let start = EXAMPLE.find(r#""cusum""#).unwrap();
        let end = EXAMPLE.find(r#""provenance""#).unwrap();
        let null = format!("{}\"cusum\": null, {}", &EXAMPLE[..start], &EXAMPLE[end..]);
        let none = parse(&null).unwrap();
        assert!(none.cusum().is_none());
        assert!(none.cusums().unwrap().is_empty());
        let absent = parse(&format!("{}{}", &EXAMPLE[..start], &EXAMPLE[end..])).unwrap();
        assert_eq!(absent, none);
    }

    proptest! {
        #[test]
        fn parse_never_panics_on_arbitrary_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
            let _ = parse(&String::from_utf8_lossy(&bytes));
        }

        #[test]
        fn parse_never_panics_on_a_mutated_file(
            edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8),
            cut in any::<prop::sample::Index>(),
        ) {
            let mut bytes = EXAMPLE.as_bytes().to_vec();
            for (at, byte) in edits {
                let i = at.index(bytes.len());
                bytes[i] = byte;
            }
            let _ = parse(&String::from_utf8_lossy(&bytes));
            let keep = cut.index(EXAMPLE.len());
            let _ = parse(&String::from_utf8_lossy(&EXAMPLE.as_bytes()[..keep]));
        }

        #[test]
        fn parse_never_panics_on_json_shaped_text(
            pieces in proptest::collection::vec(prop::sample::select(vec![
                "{", "}", "[", "]", ",", ":", "\"format\"", "\"fdcontrol-controller\"",
                "\"version\"", "1", "\"continuous\"", "\"discrete\"", "\"a\"", "\"shape\"",
                "\"data\"", "[1, 1]", "[0, 0]", "[18446744073709551615, 2]", "-1e308", "1e999",
                "\"signals\"", "\"y\"", "\"cusum\"", "null", "true", "\"dt\"", "0",
            ]), 0..64),
        ) {
            let _ = parse(&pieces.concat());
        }
    }
}
