//! What can be wrong with a row of the sensor CSV, and the parse of one cell.
//!
//! A time or measurement cell that is empty, non-numeric, NaN, infinite or beyond the range
//! of a double is *bad* ([`CellProblem`]); a row may also have the wrong number of fields or
//! be malformed CSV ([`RowProblem`]).

use std::fmt;

use crate::numbers;
use crate::records::Malformed;
use crate::text::{self, num};

/// What is wrong with one cell.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum CellProblem {
    /// The cell is empty (or only whitespace).
    Empty,
    /// The cell is not a number; the text, shortened and escaped.
    NonNumeric(String),
    /// The cell is NaN or an infinity (spelled so).
    NonFinite(f64),
    /// The cell is a number beyond the range of a double (e.g. `1e400`); the text, shortened
    /// and escaped.
    Overflow(String),
}

impl fmt::Display for CellProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CellProblem::Empty => f.write_str("empty cell"),
            CellProblem::NonNumeric(text) => write!(f, "non-numeric value \"{text}\""),
            CellProblem::NonFinite(v) => write!(f, "non-finite value {}", num(*v)),
            CellProblem::Overflow(text) => write!(f, "the value \"{text}\" overflows a double"),
        }
    }
}

/// Parses one cell as a finite number, after trimming ASCII whitespace.
pub(crate) fn parse_cell(bytes: &[u8]) -> Result<f64, CellProblem> {
    let bytes = bytes.trim_ascii();
    if let Some(v) = numbers::parse_finite(bytes) {
        return Ok(v);
    }
    if bytes.is_empty() {
        return Err(CellProblem::Empty);
    }
    // Whatever the fast path does not read as a finite number, `str::parse` judges.
    let Some((text, v)) = std::str::from_utf8(bytes)
        .ok()
        .and_then(|s| Some((s, s.parse::<f64>().ok()?)))
    else {
        return Err(CellProblem::NonNumeric(text::name(
            &String::from_utf8_lossy(bytes),
        )));
    };
    if v.is_finite() {
        Ok(v)
    } else if v.is_nan() || spells_infinity(text) {
        Err(CellProblem::NonFinite(v))
    } else {
        Err(CellProblem::Overflow(text::name(text)))
    }
}

/// Whether `text` (a number that parses to an infinity) spells one, as `-inf` or `Infinity`,
/// rather than overflowing, as `1e400`.
fn spells_infinity(text: &str) -> bool {
    let unsigned = text.strip_prefix(['+', '-']).unwrap_or(text);
    unsigned.eq_ignore_ascii_case("inf") || unsigned.eq_ignore_ascii_case("infinity")
}

/// The first bad cell of a row.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum RowProblem {
    /// Cell `column` (0-based index into the header) is bad.
    Cell {
        /// Column index, 0-based.
        column: usize,
        /// What is wrong.
        problem: CellProblem,
    },
    /// The row has `found` fields, the header `expected`.
    FieldCount {
        /// Fields in the row.
        found: usize,
        /// Fields in the header.
        expected: usize,
    },
    /// The record is not valid CSV.
    Malformed(Malformed),
}

impl fmt::Display for RowProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RowProblem::Cell { problem, .. } => problem.fmt(f),
            RowProblem::FieldCount { found, expected } => {
                write!(f, "the row has {found} fields, the header {expected}")
            }
            RowProblem::Malformed(why) => write!(f, "malformed CSV: {}", malformed(why)),
        }
    }
}

pub(crate) fn malformed(why: &Malformed) -> String {
    match why {
        Malformed::AfterQuote { field } => {
            format!("text after the closing quote of field {}", field + 1)
        }
        Malformed::OpenQuote => "the input ends inside a quoted field".to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_parse_trimmed_and_finite_only() {
        assert_eq!(parse_cell(b" 1.5 "), Ok(1.5));
        assert_eq!(parse_cell(b"-2e-3"), Ok(-2e-3));
        assert_eq!(parse_cell(b"\t"), Err(CellProblem::Empty));
        assert_eq!(parse_cell(b""), Err(CellProblem::Empty));
        assert_eq!(
            parse_cell(b"abc"),
            Err(CellProblem::NonNumeric("abc".into()))
        );
        assert!(matches!(parse_cell(b"NaN"), Err(CellProblem::NonFinite(v)) if v.is_nan()));
        assert_eq!(
            parse_cell(b"-inf"),
            Err(CellProblem::NonFinite(f64::NEG_INFINITY))
        );
        assert_eq!(
            parse_cell(b"+Infinity"),
            Err(CellProblem::NonFinite(f64::INFINITY))
        );
        assert_eq!(
            parse_cell(b"1e999"),
            Err(CellProblem::Overflow("1e999".into()))
        );
        assert_eq!(
            parse_cell(b"-1e400").unwrap_err().to_string(),
            "the value \"-1e400\" overflows a double"
        );
        let long = format!("1{}", "0".repeat(400));
        match parse_cell(long.as_bytes()) {
            Err(CellProblem::Overflow(s)) => assert_eq!(s.len(), text::QUOTE_MAX + 3),
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            parse_cell(&[0xff, b'1']),
            Err(CellProblem::NonNumeric(_))
        ));
        let long = "x".repeat(100);
        match parse_cell(long.as_bytes()) {
            Err(CellProblem::NonNumeric(s)) => assert_eq!(s.len(), text::QUOTE_MAX + 3),
            other => panic!("{other:?}"),
        }
    }
}
