// Home-made rather than the csv crate: memory is bounded per record and every message names
// the exact line (and field) of the input.
//! CSV records from a byte stream, line by line in bounded memory, with exact line numbers.
//!
//! Fields are separated by `,`; a record ends at `\n` (a preceding `\r` is dropped) or at
//! the end of the input ([`Records::unterminated`] tells which). A field
//! whose first non-blank byte is `"` is quoted: it runs to the next `"` that is not doubled
//! (`""` stands for one `"`), may contain commas and line breaks, and may be followed only by
//! blanks before the next comma. Lines that are empty or blank are skipped. A UTF-8 byte order
//! mark at the very start of the stream is dropped. A record longer than [`MAX_RECORD`] bytes
//! (not counting the `\n` or `\r\n` that ends it) is an error, so memory stays bounded
//! whatever the input.
//!
//! Time is linear in the input: a record with quotes is scanned once as its lines arrive
//! (the quote state is kept from line to line), then split once when it is complete.

use std::io::{self, BufRead, Read};

/// Longest accepted record, bytes, without the line break that ends it.
pub const MAX_RECORD: usize = 1 << 20;

/// The UTF-8 byte order mark.
const BOM: &[u8] = b"\xEF\xBB\xBF";

/// Why a record is malformed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum Malformed {
    /// Field `field` (0-based) has text after its closing quote.
    AfterQuote {
        /// The field, 0-based.
        field: usize,
    },
    /// The input ends inside a quoted field.
    OpenQuote,
}

/// What [`Records::next_record`] found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum Next {
    /// A record starting on `line` (1-based).
    Record {
        /// First line of the record, 1-based.
        line: u64,
    },
    /// A malformed record starting on `line`; it has no fields.
    Malformed {
        /// First line of the record, 1-based.
        line: u64,
        /// What is wrong.
        why: Malformed,
    },
    /// The end of the input.
    End,
}

/// A failure to read a record.
#[derive(Debug)]
pub(crate) enum ReadError {
    /// The underlying reader failed.
    Io(io::Error),
    /// The record starting on `line` is longer than [`MAX_RECORD`].
    TooLong {
        /// First line of the record, 1-based.
        line: u64,
    },
}

/// Splits a byte stream into records of fields, reusing its buffers.
pub(crate) struct Records<R: BufRead> {
    inner: R,
    /// Lines consumed so far.
    lines: u64,
    /// Bytes consumed so far.
    bytes: u64,
    /// The raw record (one or more lines).
    raw: Vec<u8>,
    /// Unescaped fields of a record that has quotes.
    unquoted: Vec<u8>,
    /// Field ranges into `raw` (no quotes in the record) or `unquoted`.
    fields: Vec<(usize, usize)>,
    quoted: bool,
    /// The last record ended at the end of the input, without a line break.
    unterminated: bool,
}

impl<R: BufRead> Records<R> {
    /// Records of `inner`.
    pub(crate) fn new(inner: R) -> Self {
        Records {
            inner,
            lines: 0,
            bytes: 0,
            raw: Vec::with_capacity(256),
            unquoted: Vec::new(),
            fields: Vec::with_capacity(16),
            quoted: false,
            unterminated: false,
        }
    }

    /// Bytes of the input consumed so far.
    pub(crate) fn bytes(&self) -> u64 {
        self.bytes
    }

    /// Appends one line (with its `\n`, if any) to `raw`; returns the bytes read (0 at the end).
    /// At most [`MAX_RECORD`] bytes of record and 2 of line break are kept: more is an error.
    fn read_line(&mut self, first_line: u64) -> Result<usize, ReadError> {
        let room = (MAX_RECORD + 2).saturating_sub(self.raw.len()) as u64;
        let n = Read::take(&mut self.inner, room)
            .read_until(b'\n', &mut self.raw)
            .map_err(ReadError::Io)?;
        if trim_newline(&self.raw) > MAX_RECORD {
            return Err(ReadError::TooLong { line: first_line });
        }
        if n > 0 {
            self.lines += 1;
            self.bytes += n as u64;
        }
        Ok(n)
    }

    /// Whether the last record read ended at the end of the input without a line break (a
    /// last line without a terminator: the input may have been cut off inside it).
    pub(crate) fn unterminated(&self) -> bool {
        self.unterminated
    }

    /// Reads the next non-blank record.
    pub(crate) fn next_record(&mut self) -> Result<Next, ReadError> {
        let next = self.next_record_inner()?;
        // A line is only ever cut short by the end of the input (a longer one is an error).
        self.unterminated = next != Next::End && self.raw.last() != Some(&b'\n');
        Ok(next)
    }

    fn next_record_inner(&mut self) -> Result<Next, ReadError> {
        loop {
            self.raw.clear();
            let line = self.lines + 1;
            if self.read_line(line)? == 0 {
                return Ok(Next::End);
            }
            if line == 1 && self.raw.starts_with(BOM) {
                self.raw.drain(..BOM.len());
            }
            if self.raw.iter().all(u8::is_ascii_whitespace) {
                continue;
            }
            let end = trim_newline(&self.raw);
            if !split_plain(&self.raw[..end], &mut self.fields) {
                return self.split_quoted(line);
            }
            self.quoted = false;
            return Ok(Next::Record { line });
        }
    }

    /// Splits a record with quotes, reading further lines while a quote is open. Each line
    /// is scanned once, from where the previous one ended; the record is split once, when
    /// it is complete.
    fn split_quoted(&mut self, line: u64) -> Result<Next, ReadError> {
        self.quoted = true;
        let mut scan = Scan::default();
        let mut from = 0;
        loop {
            let end = trim_newline(&self.raw);
            match scan.advance(&self.raw[from..end]) {
                Some(why) => {
                    self.fields.clear();
                    return Ok(Next::Malformed { line, why });
                }
                None if scan.is_open() => {
                    // The line break belongs to the quoted field: scanned as text.
                    from = self.raw.len();
                    if self.read_line(line)? == 0 {
                        self.fields.clear();
                        return Ok(Next::Malformed {
                            line,
                            why: Malformed::OpenQuote,
                        });
                    }
                }
                None => break,
            }
        }
        match split_fields(&self.raw, &mut self.unquoted, &mut self.fields) {
            Split::Done => Ok(Next::Record { line }),
            Split::Bad(why) => {
                self.fields.clear();
                Ok(Next::Malformed { line, why })
            }
            // The scan found every quote closed, and the split reads the same rules.
            Split::OpenQuote => {
                self.fields.clear();
                Ok(Next::Malformed {
                    line,
                    why: Malformed::OpenQuote,
                })
            }
        }
    }

    /// Number of fields of the last record (at least 1 after [`Next::Record`]).
    pub(crate) fn field_count(&self) -> usize {
        self.fields.len()
    }

    /// Field `i` of the last record (empty when out of range).
    pub(crate) fn field(&self, i: usize) -> &[u8] {
        let buf = if self.quoted {
            &self.unquoted
        } else {
            &self.raw
        };
        self.fields
            .get(i)
            .and_then(|&(a, b)| buf.get(a..b))
            .unwrap_or_default()
    }
}

/// `0x0101...01` times `b`: the byte `b` in each of the eight lanes of a `u64`.
const fn lanes(b: u8) -> u64 {
    u64::from_ne_bytes([b; 8])
}

/// The lanes of `v` that hold the byte `b`: the high bit of each such byte set, every other
/// bit clear (exact per lane: no carry crosses a lane).
#[inline]
fn lanes_equal(v: u64, b: u8) -> u64 {
    let x = v ^ lanes(b);
    let low7 = lanes(0x7F);
    !(((x & low7).wrapping_add(low7)) | x | low7)
}

/// Splits `line` (a record without its line break) at its commas into `fields`, eight bytes
/// at a time; `false` (and `fields` in no particular state) when it has a quote.
#[inline]
fn split_plain(line: &[u8], fields: &mut Vec<(usize, usize)>) -> bool {
    fields.clear();
    let mut start = 0;
    let (chunks, tail) = line.as_chunks::<8>();
    for (k, chunk) in chunks.iter().enumerate() {
        let v = u64::from_le_bytes(*chunk);
        if lanes_equal(v, b'"') != 0 {
            return false;
        }
        let mut commas = lanes_equal(v, b',');
        while commas != 0 {
            let at = 8 * k + (commas.trailing_zeros() / 8) as usize;
            fields.push((start, at));
            start = at + 1;
            commas &= commas - 1;
        }
    }
    let base = 8 * chunks.len();
    for (i, &b) in tail.iter().enumerate() {
        match b {
            b'"' => return false,
            b',' => {
                fields.push((start, base + i));
                start = base + i + 1;
            }
            _ => {}
        }
    }
    fields.push((start, line.len()));
    true
}

/// Length of `raw` without its trailing `\n` or `\r\n`.
fn trim_newline(raw: &[u8]) -> usize {
    let mut end = raw.len();
    if end > 0 && raw[end - 1] == b'\n' {
        end -= 1;
    }
    if end > 0 && raw[end - 1] == b'\r' {
        end -= 1;
    }
    end
}

/// Where the scan of a record with quotes is, between two bytes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
enum State {
    /// At the start of a field, before its first non-blank byte.
    #[default]
    FieldStart,
    /// In a field that is not quoted.
    Unquoted,
    /// Inside quotes.
    Quoted,
    /// Just after a `"` inside quotes: a closing quote, or the first of `""`.
    QuoteSeen,
    /// After the closing quote: only blanks may follow before the comma.
    Closed,
}

/// The incremental scan of a record with quotes: the rules of [`split_fields`], kept
/// between calls so that each line of a record is scanned once.
#[derive(Debug, Clone, Copy, Default)]
struct Scan {
    state: State,
    /// The field being scanned, 0-based.
    field: usize,
}

impl Scan {
    /// Scans `bytes`, the next part of the record; the first malformation, if any.
    fn advance(&mut self, bytes: &[u8]) -> Option<Malformed> {
        for &b in bytes {
            self.state = match (self.state, b) {
                (State::Quoted, b'"') => State::QuoteSeen,
                (State::Quoted, _) => State::Quoted,
                (State::QuoteSeen, b'"') => State::Quoted,
                (State::FieldStart, b' ' | b'\t') => State::FieldStart,
                (State::FieldStart, b'"') => State::Quoted,
                (_, b',') => {
                    self.field += 1;
                    State::FieldStart
                }
                (State::FieldStart | State::Unquoted, _) => State::Unquoted,
                (State::QuoteSeen | State::Closed, b) if b.is_ascii_whitespace() => State::Closed,
                (State::QuoteSeen | State::Closed, _) => {
                    return Some(Malformed::AfterQuote { field: self.field });
                }
            };
        }
        None
    }

    /// Whether a quote is open: the record goes on on the next line.
    fn is_open(&self) -> bool {
        self.state == State::Quoted
    }
}

enum Split {
    Done,
    OpenQuote,
    Bad(Malformed),
}

/// Splits `raw` (a record with quotes) into unescaped fields in `out`.
fn split_fields(raw: &[u8], out: &mut Vec<u8>, fields: &mut Vec<(usize, usize)>) -> Split {
    out.clear();
    fields.clear();
    let raw = &raw[..trim_newline(raw)];
    let mut i = 0;
    loop {
        let start = out.len();
        let mut j = i;
        while j < raw.len() && (raw[j] == b' ' || raw[j] == b'\t') {
            j += 1;
        }
        if j < raw.len() && raw[j] == b'"' {
            j += 1;
            loop {
                match raw.get(j) {
                    None => return Split::OpenQuote,
                    Some(b'"') if raw.get(j + 1) == Some(&b'"') => {
                        out.push(b'"');
                        j += 2;
                    }
                    Some(b'"') => {
                        j += 1;
                        break;
                    }
                    Some(&b) => {
                        out.push(b);
                        j += 1;
                    }
                }
            }
            while j < raw.len() && raw[j] != b',' {
                if !raw[j].is_ascii_whitespace() {
                    return Split::Bad(Malformed::AfterQuote {
                        field: fields.len(),
                    });
                }
                j += 1;
            }
        } else {
            while j < raw.len() && raw[j] != b',' {
                j += 1;
            }
            out.extend_from_slice(&raw[i..j]);
        }
        fields.push((start, out.len()));
        if j >= raw.len() {
            return Split::Done;
        }
        i = j + 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn all(text: &str) -> Vec<(Next, Vec<String>)> {
        let mut r = Records::new(text.as_bytes());
        let mut out = Vec::new();
        loop {
            let next = r.next_record().unwrap();
            if next == Next::End {
                return out;
            }
            let fields = (0..r.field_count())
                .map(|i| String::from_utf8_lossy(r.field(i)).into_owned())
                .collect();
            out.push((next, fields));
        }
    }

    #[test]
    fn lines_are_counted_across_blank_lines_and_quotes() {
        let got = all("a,b\r\n\n  \n1,2\n\"x,\"\"y\"\"\",\"multi\nline\"\n3,\n");
        let lines: Vec<u64> = got
            .iter()
            .map(|(n, _)| match n {
                Next::Record { line } => *line,
                other => panic!("{other:?}"),
            })
            .collect();
        assert_eq!(lines, vec![1, 4, 5, 7]);
        assert_eq!(got[0].1, vec!["a", "b"]);
        assert_eq!(got[2].1, vec!["x,\"y\"", "multi\nline"]);
        assert_eq!(got[3].1, vec!["3", ""]);
    }

    #[test]
    fn malformed_records_are_reported_not_fatal() {
        let got = all("\"a\"x,1\n2,3\n\"open");
        assert_eq!(
            got[0].0,
            Next::Malformed {
                line: 1,
                why: Malformed::AfterQuote { field: 0 }
            }
        );
        assert_eq!(
            got[1],
            (Next::Record { line: 2 }, vec!["2".into(), "3".into()])
        );
        assert_eq!(
            got[2].0,
            Next::Malformed {
                line: 3,
                why: Malformed::OpenQuote
            }
        );
    }

    #[test]
    fn records_are_bounded() {
        let long = "1".repeat(MAX_RECORD + 10);
        let mut r = Records::new(long.as_bytes());
        assert!(matches!(
            r.next_record(),
            Err(ReadError::TooLong { line: 1 })
        ));
        let text = format!("a\n{}\n", "2".repeat(MAX_RECORD - 1));
        let mut r = Records::new(text.as_bytes());
        assert_eq!(r.next_record().unwrap(), Next::Record { line: 1 });
        assert_eq!(r.next_record().unwrap(), Next::Record { line: 2 });
        assert_eq!(r.field(0).len(), MAX_RECORD - 1);
        assert_eq!(r.bytes(), text.len() as u64);
    }

    /// The first record of `text`: its length in field 0, or the error.
    fn first_field_len(text: &[u8]) -> Result<usize, String> {
        let mut r = Records::new(text);
        match r.next_record() {
            Ok(Next::Record { line: 1 }) => Ok(r.field(0).len()),
            Ok(other) => Err(format!("{other:?}")),
            Err(ReadError::TooLong { line }) => Err(format!("too long at line {line}")),
            Err(ReadError::Io(e)) => Err(e.to_string()),
        }
    }

    #[test]
    fn a_record_of_exactly_the_limit_is_accepted_with_any_line_break() {
        let record = "7".repeat(MAX_RECORD);
        for (end, next) in [("\n", "2\n"), ("\r\n", "2\n"), ("", "")] {
            let text = format!("{record}{end}{next}");
            assert_eq!(first_field_len(text.as_bytes()), Ok(MAX_RECORD), "{end:?}");
            let text = format!("{record}8{end}{next}");
            assert_eq!(
                first_field_len(text.as_bytes()),
                Err("too long at line 1".to_owned()),
                "{end:?}"
            );
        }
        // Quoted over lines: the inner line breaks count, the last one does not.
        let (a, b) = (
            "9".repeat(MAX_RECORD / 2 - 2),
            "9".repeat(MAX_RECORD / 2 - 1),
        );
        let text = format!("\"{a}\n{b}\"\r\n");
        assert_eq!(text.len(), MAX_RECORD + 2);
        assert_eq!(first_field_len(text.as_bytes()), Ok(MAX_RECORD - 2));
        let text = format!("\"{a}\n{b}9\"\n");
        assert_eq!(
            first_field_len(text.as_bytes()),
            Err("too long at line 1".to_owned())
        );
    }

    #[test]
    fn a_byte_order_mark_is_dropped_only_at_the_start_of_the_stream() {
        let got = all("\u{feff}\"t\",\"y\"\n\u{feff}1,2\n");
        assert_eq!(
            got[0],
            (Next::Record { line: 1 }, vec!["t".into(), "y".into()])
        );
        assert_eq!(got[1].1, vec!["\u{feff}1", "2"]);
        let got = all("\u{feff}\n\n\"a\"\n");
        assert_eq!(got, vec![(Next::Record { line: 3 }, vec!["a".into()])]);
        let mut r = Records::new("\u{feff}a\n".as_bytes());
        r.next_record().unwrap();
        assert_eq!(r.bytes(), 5, "the mark is counted as input read");
    }

    #[test]
    fn a_quoted_field_of_many_lines_is_read_in_linear_time() {
        // 200 000 lines in one field, 400 kB: quadratic re-splitting would take minutes.
        let lines = 200_000;
        let mut text = String::from("t,\"");
        for i in 0..lines {
            text.push(char::from(b'a' + (i % 26) as u8));
            text.push('\n');
        }
        text.push_str("\",x\n1,2,3\n");
        assert!(text.len() < MAX_RECORD);
        let mut r = Records::new(text.as_bytes());
        assert_eq!(r.next_record().unwrap(), Next::Record { line: 1 });
        assert_eq!(r.field_count(), 3);
        assert_eq!(r.field(1).len(), 2 * lines);
        assert!(r.field(1).starts_with(b"a\nb\nc\n"));
        assert_eq!(r.field(2), b"x");
        assert_eq!(
            r.next_record().unwrap(),
            Next::Record {
                line: lines as u64 + 2
            }
        );
        assert_eq!(r.field(2), b"3");
    }

    /// The reader before the incremental scan: the whole record split again after each
    /// line (quadratic, but the reference for what a record is).
    fn reference(text: &[u8]) -> Vec<(Next, Vec<Vec<u8>>)> {
        let mut out = Vec::new();
        let mut lines = text.split_inclusive(|&b| b == b'\n').peekable();
        let mut line_no = 0u64;
        let mut first = true;
        while let Some(first_line) = lines.next() {
            line_no += 1;
            let line = line_no;
            let mut raw = first_line.to_vec();
            if first && raw.starts_with(BOM) {
                raw.drain(..BOM.len());
            }
            first = false;
            if raw.iter().all(u8::is_ascii_whitespace) {
                continue;
            }
            if !raw.contains(&b'"') {
                let end = trim_newline(&raw);
                let fields = raw[..end]
                    .split(|&b| b == b',')
                    .map(<[u8]>::to_vec)
                    .collect();
                out.push((Next::Record { line }, fields));
                continue;
            }
            let (mut unquoted, mut fields) = (Vec::new(), Vec::new());
            loop {
                match split_fields(&raw, &mut unquoted, &mut fields) {
                    Split::Done => {
                        let cells = fields
                            .iter()
                            .map(|&(a, b)| unquoted[a..b].to_vec())
                            .collect();
                        out.push((Next::Record { line }, cells));
                        break;
                    }
                    Split::Bad(why) => {
                        out.push((Next::Malformed { line, why }, Vec::new()));
                        break;
                    }
                    Split::OpenQuote => match lines.next() {
                        Some(more) => {
                            line_no += 1;
                            raw.extend_from_slice(more);
                        }
                        None => {
                            let why = Malformed::OpenQuote;
                            out.push((Next::Malformed { line, why }, Vec::new()));
                            break;
                        }
                    },
                }
            }
        }
        out
    }

    fn records_of(text: &[u8]) -> Vec<(Next, Vec<Vec<u8>>)> {
        let mut r = Records::new(text);
        let mut out = Vec::new();
        loop {
            let next = r.next_record().unwrap();
            if next == Next::End {
                return out;
            }
            let fields = (0..r.field_count()).map(|i| r.field(i).to_vec()).collect();
            out.push((next, fields));
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(2000))]

        #[test]
        fn the_split_in_lanes_is_the_split_at_every_comma(
            line in proptest::collection::vec(
                proptest::sample::select(b",\",,aa0.-e\x80\xac\xa2\x23\x21\x2b\x2d\xff\x01\x00 ".to_vec()),
                0..70,
            )
        ) {
            let mut fields = Vec::new();
            let plain = split_plain(&line, &mut fields);
            proptest::prop_assert_eq!(plain, !line.contains(&b'"'));
            if plain {
                let mut want = Vec::new();
                let mut start = 0;
                for (i, &b) in line.iter().enumerate() {
                    if b == b',' {
                        want.push((start, i));
                        start = i + 1;
                    }
                }
                want.push((start, line.len()));
                proptest::prop_assert_eq!(fields, want);
            }
        }

        #[test]
        fn the_incremental_scan_reads_what_splitting_again_reads(
            pieces in proptest::collection::vec(
                proptest::sample::select(vec![
                    "\"", "\"\"", ",", "\n", "\r\n", "\r", " ", "\t", "a", "1", "\u{feff}", "\" ",
                    "\"x", "x\"",
                ]),
                0..40,
            )
        ) {
            let text = pieces.concat().into_bytes();
            proptest::prop_assert_eq!(records_of(&text), reference(&text));
        }
    }
}
