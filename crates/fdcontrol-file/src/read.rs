//! Reading: the text through the raw layer (`crate::raw`), then validation into the model,
//! with every error naming its JSON path (and line and column while reading the text).

use fdcontrol_core::ControllerMatrices;
use nalgebra::DMatrix;
use serde_json::{Map, Value};

use crate::model::{ControllerFile, CusumSettings, DiscreteForm, continuous_form};
use crate::raw::{
    RawContinuous, RawCusum, RawDiscrete, RawFile, RawMatrix, RawSchedule, RawSignal,
};
use crate::signals::{Signal, Signals};
use crate::{FORMAT, FileError, MAX_FILE_BYTES, SCHEDULE_VERSION, SUPPORTED_VERSIONS, Schedule};

/// Parses and validates the bytes of a controller file (format version 1 or 2): at most
/// [`MAX_FILE_BYTES`] of them ([`FileError::TooLarge`]), UTF-8 ([`FileError::NotUtf8`]),
/// then [`parse`]. Readers that read a file or a stream read at most `MAX_FILE_BYTES + 1`
/// bytes and hand them here, so that every reader gives the same verdict.
pub fn parse_bytes(bytes: &[u8]) -> Result<ControllerFile, FileError> {
    if bytes.len() > MAX_FILE_BYTES {
        return Err(FileError::TooLarge {
            limit: MAX_FILE_BYTES,
        });
    }
    let text = std::str::from_utf8(bytes).map_err(|e| FileError::NotUtf8 {
        offset: e.valid_up_to(),
    })?;
    parse(text)
}

/// Parses and validates a controller file (format version 1, or 2 with a `schedule`).
///
/// Checks, in order: JSON syntax; `format` and `version` (before any other key, so that a
/// file of another version is reported as such); keys and types of every value (unknown keys
/// and keys repeated in `provenance` are errors); every matrix's `data` length against its
/// `shape` and finiteness; shapes within each form; `dt > 0`; equal dimensions of both forms;
/// a schedule only in a version-2 file and only as the file's one form; signals; CUSUM
/// settings.
pub fn parse(text: &str) -> Result<ControllerFile, FileError> {
    let version = check_header(text)?;
    let raw = raw_file(text)?;
    let continuous = raw.continuous.map(continuous).transpose()?;
    let discrete = raw.discrete.map(discrete).transpose()?;
    let cusum = raw
        .cusum
        .map(|all| all.into_iter().map(cusum_settings).collect());
    let signals = Signals {
        y: signals(raw.signals.y),
        u: signals(raw.signals.u),
        r: signals(raw.signals.r),
    };
    let provenance = raw.provenance.unwrap_or_default();
    let Some(raw_schedule) = raw.schedule else {
        return ControllerFile::new(continuous, discrete, signals, cusum, provenance);
    };
    check_scheduled(Some(version), continuous.is_some(), discrete.is_some())?;
    ControllerFile::scheduled(schedule(raw_schedule)?, signals, cusum, provenance)
}

/// The checks of a file with a `schedule`: its `version` (when given) is at least
/// [`SCHEDULE_VERSION`], and it has no `continuous` or `discrete` form besides the schedule.
pub fn check_scheduled(
    version: Option<u64>,
    continuous: bool,
    discrete: bool,
) -> Result<(), FileError> {
    if let Some(version) = version.filter(|&v| v < SCHEDULE_VERSION) {
        return Err(FileError::invalid(
            "schedule",
            format!(
                "a scheduled controller needs format version {SCHEDULE_VERSION}; the file says \
                 version {version}"
            ),
        ));
    }
    for (key, present) in [("continuous", continuous), ("discrete", discrete)] {
        if present {
            return Err(FileError::invalid(
                key,
                format!(
                    "a scheduled controller has its forms in `schedule.discrete` only: remove \
                     `{key}`"
                ),
            ));
        }
    }
    Ok(())
}

/// The text through the raw layer: keys and types, with the JSON path of an error.
fn raw_file(text: &str) -> Result<RawFile, FileError> {
    let mut de = serde_json::Deserializer::from_str(text);
    let raw: RawFile = serde_path_to_error::deserialize(&mut de)
        .map_err(|e| json_error(&e.path().to_string(), e.inner()))?;
    de.end().map_err(|e| json_error("", &e))?;
    Ok(raw)
}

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
/// than by its first unknown key. Returns the version.
fn check_header(text: &str) -> Result<u64, FileError> {
    let top: Map<String, Value> = serde_json::from_str(text).map_err(|e| json_error("", &e))?;
    check_format(top.get("format"))?;
    check_version(top.get("version"))
}

/// Checks the value of the top-level `format` key (`None`: the key is missing).
pub fn check_format(found: Option<&Value>) -> Result<(), FileError> {
    match found {
        Some(Value::String(s)) if s == FORMAT => Ok(()),
        Some(other) => Err(FileError::Format {
            found: other.to_string(),
        }),
        None => Err(FileError::invalid(
            "format",
            "missing (the file has no `format` key)",
        )),
    }
}

/// Checks the value of the top-level `version` key (`None`: the key is missing); returns
/// the version.
pub fn check_version(found: Option<&Value>) -> Result<u64, FileError> {
    let supported = SUPPORTED_VERSIONS.map(|v| v.to_string()).join(" and ");
    match found {
        Some(Value::Number(v)) if v.as_u64().is_some_and(|v| SUPPORTED_VERSIONS.contains(&v)) => {
            Ok(v.as_u64().unwrap_or_default())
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
pub(crate) fn matrix(path: &str, raw: RawMatrix) -> Result<DMatrix<f64>, FileError> {
    let [rows, cols] = raw.shape;
    matrix_from_rows(path, rows, cols, &raw.data)
}

/// The matrix of `rows x cols` row-major entries `data`, checked as a file's matrix at
/// `path`: `data` of length `rows * cols` (which must not overflow) with finite entries.
/// Nothing is allocated before the checks pass.
pub fn matrix_from_rows(
    path: &str,
    rows: usize,
    cols: usize,
    data: &[f64],
) -> Result<DMatrix<f64>, FileError> {
    let Some(len) = rows.checked_mul(cols) else {
        return Err(FileError::invalid(
            format!("{path}.shape"),
            format!("[{rows}, {cols}] overflows"),
        ));
    };
    if data.len() != len {
        return Err(FileError::invalid(
            format!("{path}.data"),
            format!(
                "has {} entries, expected rows x cols = {rows} x {cols} = {len} from `shape`",
                data.len()
            ),
        ));
    }
    if let Some(i) = data.iter().position(|v| !v.is_finite()) {
        return Err(FileError::invalid(
            format!("{path}.data[{i}]"),
            format!("is {}, entries must be finite", data[i]),
        ));
    }
    Ok(DMatrix::from_row_slice(rows, cols, data))
}

/// The eight raw matrices of a form at `prefix`, each checked by [`matrix`].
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

fn continuous(c: RawContinuous) -> Result<fdcontrol_core::Controller, FileError> {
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
    continuous_form(m)
}

fn discrete(d: RawDiscrete) -> Result<DiscreteForm, FileError> {
    let m = matrices(
        "discrete", d.a, d.b_u, d.b_y, d.c, d.d, d.c_r, d.d_ru, d.d_ry,
    )?;
    DiscreteForm::new(m, d.dt, d.method.0)
}

fn schedule(s: RawSchedule) -> Result<Schedule, FileError> {
    let mut forms = Vec::with_capacity(s.discrete.len());
    for (j, c) in s.discrete.into_iter().enumerate() {
        let prefix = format!("schedule.discrete[{j}]");
        forms.push(matrices(
            &prefix, c.a, c.b_u, c.b_y, c.c, c.d, c.c_r, c.d_ru, c.d_ry,
        )?);
    }
    Schedule::new(
        (s.parameter, s.signal, s.unit),
        s.breakpoints,
        forms,
        s.dt,
        s.method.0,
    )
}

fn cusum_settings(c: RawCusum) -> CusumSettings {
    CusumSettings {
        mu0: c.mu0,
        sigma: c.sigma,
        k: c.k,
        h: c.h,
        reset: c.reset,
        head_start: c.head_start,
    }
}

fn signals(raw: Vec<RawSignal>) -> Vec<Signal> {
    raw.into_iter()
        .map(|s| Signal {
            name: s.name,
            unit: s.unit,
        })
        .collect()
}
