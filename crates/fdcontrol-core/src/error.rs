//! The one error type of the runtime: every fallible call returns `Result<_, CoreError>`.

use thiserror::Error;

/// What went wrong, with the name of the offending argument and where in it.
///
/// Matrix positions are zero-based `[row, column]`, as numpy prints them.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum CoreError {
    /// A matrix or vector has the wrong shape.
    #[error("`{name}` has shape {rows}x{cols}, expected {expected}")]
    Shape {
        /// Name of the argument, e.g. `"b_y"`.
        name: String,
        /// Rows found.
        rows: usize,
        /// Columns found.
        cols: usize,
        /// The expected shape, spelled out, e.g. `"10x4 (n x ny)"`.
        expected: String,
    },
    /// A slice (a vector or a row-major time series) has the wrong length.
    #[error("`{name}` has length {len}, expected {expected}")]
    Length {
        /// Name of the slice, e.g. `"y"`.
        name: String,
        /// Length found.
        len: usize,
        /// The expected length, spelled out, e.g. `"40 (N*ny with N = 10, ny = 4)"`.
        expected: String,
    },
    /// A matrix or sample holds NaN or an infinity.
    #[error("`{name}` has a non-finite entry {value} at [{row}, {col}]")]
    NonFinite {
        /// Name of the argument.
        name: String,
        /// Row of the first non-finite entry (sample index for time series).
        row: usize,
        /// Column of the first non-finite entry (channel for time series).
        col: usize,
        /// The offending value.
        value: f64,
    },
    /// A scalar parameter is outside its domain (for example `dt <= 0`).
    #[error("`{name}` = {} is invalid: {reason}", Compact(*value))]
    Parameter {
        /// Name of the parameter.
        name: String,
        /// The value given.
        value: f64,
        /// What the value must satisfy.
        reason: String,
    },
    /// A linear system that must be solved is singular to working precision.
    #[error("{what} is singular to working precision")]
    Singular {
        /// The matrix that could not be inverted, e.g. `"I - D*d"`.
        what: String,
    },
}

impl CoreError {
    /// The name of the offending argument, when the error names one (`Singular` names a
    /// matrix expression instead).
    pub fn argument(&self) -> Option<&str> {
        match self {
            CoreError::Shape { name, .. }
            | CoreError::NonFinite { name, .. }
            | CoreError::Parameter { name, .. }
            | CoreError::Length { name, .. } => Some(name),
            CoreError::Singular { .. } => None,
        }
    }

    /// Shape error for `name`, with the expected shape described in words.
    pub fn shape(name: &str, rows: usize, cols: usize, expected: impl Into<String>) -> Self {
        CoreError::Shape {
            name: name.to_owned(),
            rows,
            cols,
            expected: expected.into(),
        }
    }

    /// Length error for the slice `name`, with the expected length described in words.
    pub fn length(name: &str, len: usize, expected: impl Into<String>) -> Self {
        CoreError::Length {
            name: name.to_owned(),
            len,
            expected: expected.into(),
        }
    }

    /// Parameter error for `name`.
    pub fn parameter(name: &str, value: f64, reason: impl Into<String>) -> Self {
        CoreError::Parameter {
            name: name.to_owned(),
            value,
            reason: reason.into(),
        }
    }
}

/// A number for a message: plain in `[1e-4, 1e6)`, scientific outside (Rust's `{}` would print
/// `1e300` with 300 digits). Round-trips like `{}` and `{:e}` do.
#[derive(Debug, Clone, Copy)]
pub struct Compact(pub f64);

impl std::fmt::Display for Compact {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let v = self.0;
        if v == 0.0 || !v.is_finite() || (1e-4..1e6).contains(&v.abs()) {
            write!(f, "{v}")
        } else {
            write!(f, "{v:e}")
        }
    }
}

/// Result alias of the runtime.
pub type Result<T> = std::result::Result<T, CoreError>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compact_numbers_in_messages() {
        for (v, want) in [
            (0.5, "0.5"),
            (0.0, "0"),
            (-3.25, "-3.25"),
            (1e300, "1e300"),
            (-2.5e-9, "-2.5e-9"),
            (f64::INFINITY, "inf"),
        ] {
            assert_eq!(Compact(v).to_string(), want);
        }
        let e = CoreError::parameter("dt", 1e300, "too large");
        assert_eq!(e.to_string(), "`dt` = 1e300 is invalid: too large");
    }
}
