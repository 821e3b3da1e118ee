//! [`FileError`]: why a controller file could not be read, built or written.

use fdcontrol_core::CoreError;
use thiserror::Error;

use crate::{DT_MATCH_RTOL, FORMAT};

/// Why a controller file could not be read or built. Every variant names where: a JSON path
/// such as `discrete.b_y.data[3]`, and serde_json's line and column (1-based) when the
/// problem was found while reading the text.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum FileError {
    /// The file is larger than [`crate::MAX_FILE_BYTES`].
    #[error("the file is larger than {limit} bytes, the budget of a controller file")]
    TooLarge {
        /// The budget, bytes.
        limit: usize,
    },
    /// The bytes are not UTF-8.
    #[error("not UTF-8 text (invalid byte at offset {offset})")]
    NotUtf8 {
        /// Offset of the first invalid byte, 0-based.
        offset: usize,
    },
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
    #[error("unsupported format version {found}; this reader supports versions {supported}")]
    Version {
        /// The value found, as JSON.
        found: String,
        /// The supported versions, e.g. `"1 and 2"`.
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
    /// An [`FileError::Invalid`] at the JSON path `path`.
    pub fn invalid(path: impl Into<String>, message: impl Into<String>) -> Self {
        FileError::Invalid {
            path: path.into(),
            message: message.into(),
        }
    }

    /// A [`CoreError`] raised while building the part of the file at `prefix`, with the
    /// argument it names appended to the path (`continuous` + `b_y` -> `continuous.b_y`).
    pub fn from_core(prefix: &str, e: CoreError) -> Self {
        let path = match e.argument() {
            Some(n) if n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') => {
                format!("{prefix}.{n}")
            }
            _ => prefix.to_owned(),
        };
        FileError::invalid(path, e.to_string())
    }

    /// The message of a reader of `source` (a file name, `<stdin>`, ...): `"{source}: {self}"`,
    /// as `fdcontrol-replay` prints it after `error: ` and the Python binding raises it.
    pub fn in_source(&self, source: &str) -> String {
        format!("{source}: {self}")
    }
}
