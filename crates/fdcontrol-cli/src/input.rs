//! The sensor CSV: header resolution and row parsing, streaming with one reused record.
//!
//! The first record is the header. Cells are trimmed of ASCII whitespace; records and quoting
//! are those of [`crate::records`]. A time cell or measurement cell that is empty, non-numeric,
//! NaN, infinite or beyond the range of a double is *bad*: its value becomes NaN in the
//! [`Row`] and the first bad cell of the row is described in [`Row::problem`]. A row with
//! another number of fields than the header, or a malformed record, is bad as a whole.
//!
//! Besides the time and the measurements, a replay may read further columns by name
//! ([`Extra`], e.g. the measured parameter of a scheduled controller): their cells are judged
//! as the measurements' are, and a bad one makes the row bad.
//!
//! Names from the header or the command line appear in messages escaped onto one line and
//! shortened ([`crate::text::name`]).

use std::collections::HashMap;
use std::io::{BufReader, Read};

use crate::cells::{RowProblem, malformed, parse_cell};
use crate::error::{BadInput, Failure, Written};
use crate::records::{Next, ReadError, Records};
use crate::text;

/// Input buffer size, bytes.
pub(crate) const CAPACITY: usize = 1 << 16;

/// Most header names listed in a message.
const HEADER_LIST_MAX: usize = 24;

/// One parsed data row; reused from row to row.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct Row {
    /// Line of the row in the file, 1-based (the header is line 1 when it is the first line).
    pub(crate) line: u64,
    /// Bytes of the input consumed up to the end of this row.
    pub(crate) byte_end: u64,
    /// Time in seconds, NaN when its cell is bad.
    pub(crate) t: f64,
    /// Measurements in the controller's order, NaN where a cell is bad.
    pub(crate) y: Vec<f64>,
    /// The further columns ([`Extra`]) in the order given, NaN where a cell is bad.
    pub(crate) extra: Vec<f64>,
    /// The first bad cell, if any.
    pub(crate) problem: Option<RowProblem>,
    /// The row is the last line of the input and has no line terminator (it reads as a
    /// complete row: an incomplete one is an error of [`SensorReader::read`]).
    pub(crate) unterminated: bool,
}

/// A column read by name besides the time and the measurements: `name` is the column's (or
/// what `--map NAME=COLUMN` renames), `what` says what it is for in messages (`the scheduling
/// parameter load`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Extra<'a> {
    /// The name the column is looked up by.
    pub(crate) name: &'a str,
    /// What the column is for, in messages.
    pub(crate) what: &'a str,
}

/// Reads the sensor CSV row by row in constant memory.
pub(crate) struct SensorReader<R: Read> {
    records: Records<BufReader<R>>,
    /// File name for messages (`<stdin>` for standard input).
    name: String,
    /// The header names, trimmed.
    header: Vec<String>,
    time_col: usize,
    y_cols: Vec<usize>,
    /// Columns of the [`Extra`] values, in their order.
    extra_cols: Vec<usize>,
    /// A last line without a terminator is an error even when it reads as complete.
    strict_eof: bool,
}

/// The header names of a message: `[t, y1, y2]`, shortened when long.
fn header_list(header: &[String]) -> String {
    let mut shown: Vec<String> = header
        .iter()
        .take(HEADER_LIST_MAX)
        .map(|h| text::name(h))
        .collect();
    if header.len() > HEADER_LIST_MAX {
        shown.push(format!("... ({} columns)", header.len()));
    }
    format!("[{}]", shown.join(", "))
}

/// The names of a message, `a, b, c`, shortened when long.
fn name_list(names: &[&str]) -> String {
    let mut shown: Vec<String> = names
        .iter()
        .take(HEADER_LIST_MAX)
        .map(|h| text::name(h))
        .collect();
    if names.len() > HEADER_LIST_MAX {
        shown.push(format!("... ({} in all)", names.len()));
    }
    shown.join(", ")
}

/// The header: its names, its line, and where each name is (its first two columns).
struct Header<'a> {
    file: &'a str,
    names: &'a [String],
    line: u64,
    columns: HashMap<&'a str, (usize, Option<usize>)>,
}

impl<'a> Header<'a> {
    fn new(file: &'a str, names: &'a [String], line: u64) -> Self {
        let mut columns = HashMap::with_capacity(names.len());
        for (i, name) in names.iter().enumerate() {
            columns
                .entry(name.as_str())
                .and_modify(|(_, second): &mut (usize, Option<usize>)| {
                    second.get_or_insert(i);
                })
                .or_insert((i, None));
        }
        Header {
            file,
            names,
            line,
            columns,
        }
    }
}

/// Index of the column `name` in the header; an error when it is absent (naming `what` it
/// is for, the header found and `hint()`) or appears more than once.
fn find_column(
    header: &Header<'_>,
    name: &str,
    what: &str,
    hint: &dyn Fn() -> String,
) -> Result<usize, Failure> {
    let (file, line) = (header.file, header.line);
    match header.columns.get(name).copied() {
        Some((i, None)) => Ok(i),
        Some((i, Some(j))) => Err(Failure::csv(format!(
            "{file} line {line}: column `{}` ({what}) appears more than once in the header \
             (columns {} and {})",
            text::name(name),
            i + 1,
            j + 1
        ))),
        None => Err(Failure::csv(format!(
            "{file} line {line}: no column `{}` ({what}) in the header {}{}",
            text::name(name),
            header_list(header.names),
            hint()
        ))),
    }
}

/// Reads the header record: its trimmed names and its line, or why there is none.
fn read_header<R: Read>(
    records: &mut Records<BufReader<R>>,
    name: &str,
    y_names: &[&str],
) -> Result<(Vec<String>, u64), Failure> {
    match records.next_record().map_err(|e| read_failure(name, e))? {
        Next::End => Err(Failure::csv(format!(
            "{name}: the input is empty (expected a header line with a time \
                 column and the measurements {})",
            name_list(y_names)
        ))),
        Next::Malformed { line, why } => Err(Failure::csv(format!(
            "{name} line {line}: malformed header: {}",
            malformed(&why)
        ))),
        Next::Record { line } => Ok((
            (0..records.field_count())
                .map(|i| String::from_utf8_lossy(records.field(i).trim_ascii()).into_owned())
                .collect(),
            line,
        )),
    }
}

/// The time column: `time_column`, or `t`, else `time`.
fn time_column(at: &Header<'_>, time_column: Option<&str>) -> Result<usize, Failure> {
    match time_column {
        Some(t) => find_column(at, t, "time, from --time-column", &String::new),
        None if at.columns.contains_key("t") => find_column(at, "t", "time", &String::new),
        None => find_column(at, "time", "time", &|| {
            "; there is no column `t` either (name the time column with --time-column)".to_owned()
        }),
    }
}

/// Column of measurement `i`: the one `map` gives it, else its own name; never the time's.
fn measurement_column(
    at: &Header<'_>,
    i: usize,
    y_names: &[&str],
    map: &[(String, String)],
    time_col: usize,
) -> Result<usize, Failure> {
    let (y, ny) = (y_names[i], y_names.len());
    let mapped = map.iter().find(|(from, _)| from == y);
    let (column, what) = match mapped {
        Some((_, column)) => (
            column.as_str(),
            format!("measurement {y}, {} of {ny}, from --map", i + 1),
        ),
        None => (y, format!("measurement {} of {ny}", i + 1)),
    };
    let hint = || match mapped {
        Some(_) => String::new(),
        None => format!(
            "; the controller's measurements are {} (rename a column with --map \
             {y}=COLUMN)",
            name_list(y_names)
        ),
    };
    let col = find_column(at, column, &what, &hint)?;
    let subject = format!("the measurement `{y}`");
    not_the_time(at, (col, time_col), (&subject, "the measurement"), y)
}

/// Column of the extra value `extra`: the one `map` gives it, else its own name; never the
/// time's.
fn extra_column(
    at: &Header<'_>,
    extra: &Extra<'_>,
    map: &[(String, String)],
    time_col: usize,
) -> Result<usize, Failure> {
    let name = extra.name;
    let mapped = map.iter().find(|(from, _)| from == name);
    let (column, what) = match mapped {
        Some((_, column)) => (column.as_str(), format!("{}, from --map", extra.what)),
        None => (name, extra.what.to_owned()),
    };
    let hint = || match mapped {
        Some(_) => String::new(),
        None => format!(" (read it from another column with --map {name}=COLUMN)"),
    };
    let col = find_column(at, column, &what, &hint)?;
    not_the_time(at, (col, time_col), (extra.what, "it"), name)
}

/// `col`, unless it is `time_col`: then the error that `subject` (read by `name`, `noun`
/// in the advice) and the time would share it.
fn not_the_time(
    at: &Header<'_>,
    (col, time_col): (usize, usize),
    (subject, noun): (&str, &str),
    name: &str,
) -> Result<usize, Failure> {
    if col != time_col {
        return Ok(col);
    }
    Err(Failure::csv(format!(
        "{} line {}: {subject} and the time would both be read from column `{}` ({}); read \
         {noun} from another column with --map {}=COLUMN, or the time with --time-column",
        at.file,
        at.line,
        text::name(&at.names[col]),
        col + 1,
        text::name(name)
    )))
}

impl<R: Read> SensorReader<R> {
    /// Reads the header from `input` (named `name` in messages) and resolves the time column
    /// (`time_column`, or `t`, else `time`), the measurement columns (`y_names` in the
    /// controller's order) and the `extra` columns (in their order), each read from the
    /// column `map` gives it or else from the column of its own name.
    pub(crate) fn new(
        input: R,
        name: &str,
        time_column: Option<&str>,
        y_names: &[&str],
        extra: &[Extra<'_>],
        map: &[(String, String)],
    ) -> Result<Self, Failure> {
        let mut records = Records::new(BufReader::with_capacity(CAPACITY, input));
        let (header, header_line) = read_header(&mut records, name, y_names)?;
        check_map(map, y_names, extra)?;
        let at = Header::new(name, &header, header_line);
        let time_col = self::time_column(&at, time_column)?;
        let y_cols = (0..y_names.len())
            .map(|i| measurement_column(&at, i, y_names, map, time_col))
            .collect::<Result<Vec<_>, _>>()?;
        let extra_cols = extra
            .iter()
            .map(|e| extra_column(&at, e, map, time_col))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(SensorReader {
            records,
            name: name.to_owned(),
            header,
            time_col,
            y_cols,
            extra_cols,
            strict_eof: false,
        })
    }

    /// Makes a last line without a line terminator an error even when it reads as a
    /// complete row (`--strict-eof`).
    pub(crate) fn strict_eof(&mut self, strict: bool) {
        self.strict_eof = strict;
    }

    /// Number of extra columns read ([`Row::extra`]).
    pub(crate) fn extra_count(&self) -> usize {
        self.extra_cols.len()
    }

    /// File name used in messages.
    pub(crate) fn name(&self) -> &str {
        &self.name
    }

    /// Reads the next data row into `row` (its `y` and `extra` are resized to the number of
    /// measurements and extra columns).
    /// Returns `false` at the end of the input. Errors are read failures, records longer
    /// than [`crate::records::MAX_RECORD`], and a last line without a line terminator that
    /// has a problem in any field, read or not (the input looks cut off), or any such line
    /// under [`Self::strict_eof`]; other bad cells and malformed records are not errors but
    /// [`Row::problem`].
    pub(crate) fn read(&mut self, row: &mut Row) -> Result<bool, Failure> {
        let more = self.read_row(row)?;
        row.unterminated = more && self.records.unterminated();
        if !row.unterminated {
            return Ok(more);
        }
        if row.problem.is_none() {
            row.problem = self.unread_problem();
        }
        match &row.problem {
            Some(p) => Err(self.failure(row.line, p, true)),
            None if self.strict_eof => Err(Failure::csv(format!(
                "{} line {}: the last line has no line terminator (--strict-eof)",
                self.name, row.line
            ))),
            None => Ok(true),
        }
    }

    /// The first bad field among those the replay does not read (a complete last line has
    /// every field present and a finite number: a cut shows as an empty or partial field).
    fn unread_problem(&self) -> Option<RowProblem> {
        (0..self.records.field_count())
            .filter(|&c| {
                c != self.time_col && !self.y_cols.contains(&c) && !self.extra_cols.contains(&c)
            })
            .find_map(|column| {
                let problem = parse_cell(self.records.field(column)).err()?;
                Some(RowProblem::Cell { column, problem })
            })
    }

    /// The failure of the row at `line` with `problem` (`cut_off`: the row is a last line
    /// without a terminator).
    pub(crate) fn failure(&self, line: u64, problem: &RowProblem, cut_off: bool) -> Failure {
        row_failure(&self.name, &self.header, line, problem, cut_off)
    }

    fn read_row(&mut self, row: &mut Row) -> Result<bool, Failure> {
        let next = self
            .records
            .next_record()
            .map_err(|e| read_failure(&self.name, e))?;
        row.problem = None;
        row.y.resize(self.y_cols.len(), f64::NAN);
        row.extra.resize(self.extra_cols.len(), f64::NAN);
        row.byte_end = self.records.bytes();
        let whole_row = match next {
            Next::End => return Ok(false),
            Next::Malformed { line, why } => {
                row.line = line;
                RowProblem::Malformed(why)
            }
            Next::Record { line } if self.records.field_count() != self.header.len() => {
                row.line = line;
                RowProblem::FieldCount {
                    found: self.records.field_count(),
                    expected: self.header.len(),
                }
            }
            Next::Record { line } => {
                row.line = line;
                let records = &self.records;
                let cell = |column: usize, problem: &mut Option<RowProblem>| match parse_cell(
                    records.field(column),
                ) {
                    Ok(v) => v,
                    Err(p) => {
                        if problem.is_none() {
                            *problem = Some(RowProblem::Cell { column, problem: p });
                        }
                        f64::NAN
                    }
                };
                row.t = cell(self.time_col, &mut row.problem);
                for (y, &column) in row.y.iter_mut().zip(&self.y_cols) {
                    *y = cell(column, &mut row.problem);
                }
                for (v, &column) in row.extra.iter_mut().zip(&self.extra_cols) {
                    *v = cell(column, &mut row.problem);
                }
                return Ok(true);
            }
        };
        row.t = f64::NAN;
        row.y.fill(f64::NAN);
        row.extra.fill(f64::NAN);
        row.problem = Some(whole_row);
        Ok(true)
    }
}

/// The failure of the row at `line` of the input `name` (columns `header`) with `problem`
/// (`cut_off`: the row is a last line without a terminator). The place is `data.csv line 7,
/// column `y2` (3)`, or `data.csv line 7` for a problem of the whole row.
pub(crate) fn row_failure(
    name: &str,
    header: &[String],
    line: u64,
    problem: &RowProblem,
    cut_off: bool,
) -> Failure {
    let place = match problem {
        RowProblem::Cell { column, .. } => format!(
            "{name} line {line}, column `{}` ({})",
            header.get(*column).map_or(String::new(), |h| text::name(h)),
            column + 1
        ),
        RowProblem::FieldCount { .. } | RowProblem::Malformed(_) => format!("{name} line {line}"),
    };
    let row = BadInput::Row {
        place,
        problem: problem.clone(),
        cut_off,
    };
    Failure::BadInput(row, Written::Unsaid)
}

/// Checks the `--map` pairs: each for a measurement of the controller or an extra column,
/// at most once.
fn check_map(
    map: &[(String, String)],
    y_names: &[&str],
    extra: &[Extra<'_>],
) -> Result<(), Failure> {
    for (i, (y, column)) in map.iter().enumerate() {
        if !y_names.contains(&y.as_str()) && !extra.iter().any(|e| e.name == y) {
            let others: String = extra
                .iter()
                .map(|e| format!("; {} is read from `{}`", e.what, text::name(e.name)))
                .collect();
            return Err(Failure::arguments(format!(
                "--map {}={}: `{}` is not a measurement of the controller (its measurements \
                 are {}){others}",
                text::name(y),
                text::name(column),
                text::name(y),
                name_list(y_names)
            )));
        }
        if let Some((_, first)) = map[..i].iter().find(|(other, _)| other == y) {
            let subject = if y_names.contains(&y.as_str()) {
                "the measurement "
            } else {
                ""
            };
            return Err(Failure::arguments(format!(
                "--map is given twice for {subject}`{}` ({}={} and {}={}); give it once",
                text::name(y),
                text::name(y),
                text::name(first),
                text::name(y),
                text::name(column)
            )));
        }
    }
    Ok(())
}

/// A read failure naming the file (and the line of a record that is too long).
fn read_failure(name: &str, e: ReadError) -> Failure {
    match e {
        ReadError::Io(e) => Failure::io(format!("reading {name}"), e),
        ReadError::TooLong { line } => Failure::csv(format!(
            "{name} line {line}: the record is longer than {} bytes",
            crate::records::MAX_RECORD
        )),
    }
}

#[cfg(test)]
mod props;

#[cfg(test)]
mod tests {
    use super::*;

    fn reader<'a>(text: &'a str, y: &[&str]) -> Result<SensorReader<&'a [u8]>, Failure> {
        SensorReader::new(text.as_bytes(), "in.csv", None, y, &[], &[])
    }

    #[test]
    fn header_resolution_names_what_is_missing() {
        let r = reader("time, b ,a\n", &["a", "b"]).unwrap();
        assert_eq!((r.time_col, r.y_cols.clone()), (0, vec![2, 1]));
        let Err(e) = reader("t,a\n", &["a", "b"]) else {
            panic!()
        };
        assert_eq!(e.exit_code(), 2);
        let text = e.to_string();
        assert!(
            text.contains("no column `b`") && text.contains("[t, a]"),
            "{text}"
        );
        let Err(e) = reader("x,a\n", &["a"]) else {
            panic!()
        };
        assert!(e.to_string().contains("--time-column"), "{e}");
        let Err(e) = reader("t,a,a\n", &["a"]) else {
            panic!()
        };
        assert!(e.to_string().contains("more than once"), "{e}");
        let Err(e) = reader("", &["a"]) else { panic!() };
        assert!(e.to_string().contains("empty"), "{e}");
        let mapped = SensorReader::new(
            "t,acc\n".as_bytes(),
            "in.csv",
            None,
            &["y1"],
            &[],
            &[("y1".into(), "acc".into())],
        )
        .unwrap();
        assert_eq!(mapped.y_cols, vec![1]);
        let Err(e) = SensorReader::new(
            "t,acc\n".as_bytes(),
            "in.csv",
            None,
            &["y1"],
            &[],
            &[("y9".into(), "acc".into())],
        ) else {
            panic!()
        };
        assert!(e.to_string().contains("`y9` is not a measurement"), "{e}");
    }

    fn error_of(text: &str, y: &[&str], map: &[(&str, &str)]) -> String {
        let map: Vec<(String, String)> = map
            .iter()
            .map(|(a, b)| ((*a).to_owned(), (*b).to_owned()))
            .collect();
        match SensorReader::new(text.as_bytes(), "in.csv", None, y, &[], &map) {
            Ok(_) => panic!("{text:?} is accepted"),
            Err(e) => {
                assert_eq!(e.exit_code(), 2);
                e.to_string()
            }
        }
    }

    #[test]
    fn header_errors_name_the_header_line() {
        let e = error_of("\n \n\r\nt,a\n", &["a", "b"], &[]);
        assert!(e.starts_with("in.csv line 4: no column `b`"), "{e}");
        let e = error_of("\n\nt,a,a\n", &["a"], &[]);
        assert!(e.starts_with("in.csv line 3: column `a`"), "{e}");
        let e = error_of("\n\"t\nx\",a\n", &["a"], &[]);
        assert!(e.starts_with("in.csv line 2: no column `time`"), "{e}");
    }

    #[test]
    fn header_names_in_messages_are_escaped_onto_one_line() {
        let e = error_of("\"t\nx\",\"a\r\nb\",\"c\\d\u{1b}\"\n", &["y"], &[]);
        assert!(!e.contains(['\n', '\r', '\u{1b}']), "{e:?}");
        assert!(e.contains(r"[t\nx, a\r\nb, c\\d\u{1b}]"), "{e}");
        let e = error_of("t,y\n", &["y"], &[("y", "a\nb")]);
        assert!(e.contains(r"no column `a\nb`"), "{e}");
        let mut r = reader("t,\"y\ny\",a\n0,1,x\n", &["a"]).unwrap();
        let mut row = Row::default();
        assert!(r.read(&mut row).unwrap());
        assert_eq!(
            r.failure(row.line, &row.problem.clone().unwrap(), false)
                .to_string(),
            "in.csv line 3, column `a` (3): non-numeric value \"x\""
        );
        let mut r = reader("t,\"y\ny\",a\n0,x,1\n", &["y\ny"]).unwrap();
        assert!(r.read(&mut row).unwrap());
        let text = r
            .failure(row.line, &row.problem.clone().unwrap(), false)
            .to_string();
        assert_eq!(
            text,
            r#"in.csv line 3, column `y\ny` (2): non-numeric value "x""#
        );
    }

    #[test]
    fn a_byte_order_mark_before_a_quoted_header_is_dropped() {
        for text in [
            "\u{feff}\"t\",\"y1\"\n0,1\n",
            "\u{feff}t,y1\n0,1\n",
            "\u{feff}\n\"t\",y1\n0,1\n",
        ] {
            let mut r = reader(text, &["y1"]).unwrap_or_else(|e| panic!("{text:?}: {e}"));
            let mut row = Row::default();
            assert!(r.read(&mut row).unwrap());
            assert_eq!(
                (row.t, row.y.clone(), row.problem.clone()),
                (0.0, vec![1.0], None)
            );
        }
        // Only at the start of the stream: a BOM in a later cell is text.
        let e = error_of("t,\u{feff}y1\n", &["y1"], &[]);
        assert!(e.contains("no column `y1`"), "{e}");
    }

    #[test]
    fn a_measurement_mapped_twice_or_onto_the_time_column_is_an_error() {
        let e = error_of("t,a,b\n", &["y"], &[("y", "a"), ("y", "b")]);
        assert!(
            e.contains("--map is given twice for the measurement `y` (y=a and y=b)"),
            "{e}"
        );
        let e = error_of("t,a\n", &["t"], &[]);
        assert!(
            e.contains("the measurement `t` and the time would both be read from column `t` (1)"),
            "{e}"
        );
        let e = error_of("time,a\n", &["y"], &[("y", "time")]);
        assert!(e.contains("measurement `y` and the time"), "{e}");
        // Mapped elsewhere, a measurement named `t` is fine.
        let map = [("t".to_owned(), "a".to_owned())];
        let r = SensorReader::new("t,a\n".as_bytes(), "in.csv", None, &["t"], &[], &map).unwrap();
        assert_eq!((r.time_col, r.y_cols.clone()), (0, vec![1]));
    }

    fn with_extra<'a>(
        text: &'a str,
        y: &[&str],
        extra: &[Extra<'_>],
        map: &[(&str, &str)],
    ) -> Result<SensorReader<&'a [u8]>, Failure> {
        let map: Vec<(String, String)> = map
            .iter()
            .map(|(a, b)| ((*a).to_owned(), (*b).to_owned()))
            .collect();
        SensorReader::new(text.as_bytes(), "in.csv", None, y, extra, &map)
    }

    const LOAD: Extra<'static> = Extra {
        name: "load",
        what: "the scheduling parameter load",
    };

    #[test]
    fn extra_columns_are_read_by_name_and_judged_as_measurements() {
        let text = "t,load,a,note\n0,0.5,1,x\n0.1,,2,y\n0.2,0.7,3,z\n0.3,nan,4,w\n";
        let mut r = with_extra(text, &["a"], &[LOAD], &[]).unwrap();
        assert_eq!((r.y_cols.clone(), r.extra_cols.clone()), (vec![2], vec![1]));
        assert_eq!(r.extra_count(), 1);
        let mut row = Row::default();
        assert!(r.read(&mut row).unwrap());
        assert_eq!((row.y.clone(), row.extra.clone()), (vec![1.0], vec![0.5]));
        assert_eq!(row.problem, None);
        assert!(r.read(&mut row).unwrap());
        assert_eq!(row.y, vec![2.0]);
        assert!(row.extra[0].is_nan());
        assert_eq!(
            r.failure(row.line, &row.problem.clone().unwrap(), false)
                .to_string(),
            "in.csv line 3, column `load` (2): empty cell"
        );
        assert!(r.read(&mut row).unwrap());
        assert_eq!((row.extra.clone(), row.problem.clone()), (vec![0.7], None));
        assert!(r.read(&mut row).unwrap());
        assert!(row.extra[0].is_nan() && row.problem.is_some());
        // A whole-row problem makes the extra values NaN too.
        let mut r = with_extra("t,load,a\n0,1\n", &["a"], &[LOAD], &[]).unwrap();
        assert!(r.read(&mut row).unwrap());
        assert!(row.extra[0].is_nan());
        assert!(matches!(row.problem, Some(RowProblem::FieldCount { .. })));
    }

    #[test]
    fn a_missing_extra_column_names_what_it_is_for() {
        let Err(e) = with_extra("t,a\n", &["a"], &[LOAD], &[]) else {
            panic!()
        };
        assert_eq!(e.exit_code(), 2);
        assert_eq!(
            e.to_string(),
            "in.csv line 1: no column `load` (the scheduling parameter load) in the header \
             [t, a] (read it from another column with --map load=COLUMN)"
        );
        let Err(e) = with_extra("t,a,load\n", &["a"], &[LOAD], &[("load", "m")]) else {
            panic!()
        };
        assert!(
            e.to_string()
                .contains("no column `m` (the scheduling parameter load, from --map)"),
            "{e}"
        );
        let r = with_extra("t,a,m\n", &["a"], &[LOAD], &[("load", "m")]).unwrap();
        assert_eq!(r.extra_cols, vec![2]);
        let Err(e) = with_extra("t,a,load\n", &["a"], &[LOAD], &[("load", "t")]) else {
            panic!()
        };
        assert!(
            e.to_string().contains(
                "the scheduling parameter load and the time would both be read from column `t`"
            ),
            "{e}"
        );
        let Err(e) = with_extra("t,a,load,load\n", &["a"], &[LOAD], &[]) else {
            panic!()
        };
        assert!(e.to_string().contains("more than once"), "{e}");
        let Err(e) = with_extra("t,a\n", &["a"], &[LOAD], &[("x", "a")]) else {
            panic!()
        };
        assert!(
            e.to_string().contains(
                "`x` is not a measurement of the controller (its measurements are a); the \
                 scheduling parameter load is read from `load`"
            ),
            "{e}"
        );
        let Err(e) = with_extra("t,a\n", &["a"], &[LOAD], &[("load", "a"), ("load", "b")]) else {
            panic!()
        };
        assert!(
            e.to_string()
                .contains("--map is given twice for `load` (load=a and load=b)"),
            "{e}"
        );
    }

    #[test]
    fn an_extra_column_may_be_a_measurement_column_and_is_a_read_column() {
        // The parameter read from a measurement's column: both take its value.
        let mut r = with_extra("t,load\n0,2\n", &["load"], &[LOAD], &[]).unwrap();
        let mut row = Row::default();
        assert!(r.read(&mut row).unwrap());
        assert_eq!((row.y.clone(), row.extra.clone()), (vec![2.0], vec![2.0]));
        // A last line without a terminator: a bad extra cell is a read field's problem, and an
        // unread bad field is found as before.
        let mut r = with_extra("t,a,load,note\n0,1,,x", &["a"], &[LOAD], &[]).unwrap();
        let e = r.read(&mut row).unwrap_err().to_string();
        assert!(e.contains("column `load` (3): empty cell"), "{e}");
        let mut r = with_extra("t,a,load,note\n0,1,2,", &["a"], &[LOAD], &[]).unwrap();
        let e = r.read(&mut row).unwrap_err().to_string();
        assert!(e.contains("column `note` (4): empty cell"), "{e}");
    }

    #[test]
    fn rows_carry_line_values_and_the_first_problem() {
        let mut r = reader("t,a,b\n0,1,2\n\n0.1, x ,\n0.2,3\n\"1\"x,2,3\n", &["b", "a"]).unwrap();
        let mut row = Row::default();
        assert!(r.read(&mut row).unwrap());
        assert_eq!((row.line, row.t, row.y.clone()), (2, 0.0, vec![2.0, 1.0]));
        assert_eq!(row.problem, None);
        assert!(r.read(&mut row).unwrap());
        assert_eq!(row.line, 4);
        assert!(row.y.iter().all(|v| v.is_nan()));
        let problem = row.problem.clone().unwrap();
        assert_eq!(
            r.failure(row.line, &problem, false).to_string(),
            "in.csv line 4, column `b` (3): empty cell"
        );
        assert!(r.read(&mut row).unwrap());
        assert_eq!(
            row.problem,
            Some(RowProblem::FieldCount {
                found: 2,
                expected: 3
            })
        );
        assert!(r.read(&mut row).unwrap());
        let problem = row.problem.clone().unwrap();
        assert_eq!(
            r.failure(row.line, &problem, false).to_string(),
            "in.csv line 6: malformed CSV: text after the closing quote of field 1"
        );
        assert!(!r.read(&mut row).unwrap());
    }
}
