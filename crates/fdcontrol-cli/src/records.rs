//! CSV records from a byte stream, line by line in bounded memory, with exact line numbers.
//!
//! Fields are separated by `,`; a record ends at `\n` (a preceding `\r` is dropped). A field
//! whose first non-blank byte is `"` is quoted: it runs to the next `"` that is not doubled
//! (`""` stands for one `"`), may contain commas and line breaks, and may be followed only by
//! blanks before the next comma. Lines that are empty or blank are skipped. A record longer
//! than [`MAX_RECORD`] bytes is an error, so memory stays bounded whatever the input.

use std::io::{self, BufRead, Read};

/// Longest accepted record, bytes.
pub const MAX_RECORD: usize = 1 << 20;

/// Why a record is malformed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Malformed {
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
pub enum Next {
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
pub enum ReadError {
    /// The underlying reader failed.
    Io(io::Error),
    /// The record starting on `line` is longer than [`MAX_RECORD`].
    TooLong {
        /// First line of the record, 1-based.
        line: u64,
    },
}

/// Splits a byte stream into records of fields, reusing its buffers.
pub struct Records<R: BufRead> {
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
}

impl<R: BufRead> Records<R> {
    /// Records of `inner`.
    pub fn new(inner: R) -> Self {
        Records {
            inner,
            lines: 0,
            bytes: 0,
            raw: Vec::with_capacity(256),
            unquoted: Vec::new(),
            fields: Vec::with_capacity(16),
            quoted: false,
        }
    }

    /// Bytes of the input consumed so far.
    pub fn bytes(&self) -> u64 {
        self.bytes
    }

    /// Appends one line (with its `\n`, if any) to `raw`; returns the bytes read (0 at the end).
    fn read_line(&mut self, first_line: u64) -> Result<usize, ReadError> {
        let room = (MAX_RECORD + 1).saturating_sub(self.raw.len()) as u64;
        let n = Read::take(&mut self.inner, room)
            .read_until(b'\n', &mut self.raw)
            .map_err(ReadError::Io)?;
        if self.raw.len() > MAX_RECORD {
            return Err(ReadError::TooLong { line: first_line });
        }
        if n > 0 {
            self.lines += 1;
            self.bytes += n as u64;
        }
        Ok(n)
    }

    /// Reads the next non-blank record.
    pub fn next_record(&mut self) -> Result<Next, ReadError> {
        loop {
            self.raw.clear();
            let line = self.lines + 1;
            if self.read_line(line)? == 0 {
                return Ok(Next::End);
            }
            if self.raw.iter().all(u8::is_ascii_whitespace) {
                continue;
            }
            if self.raw.contains(&b'"') {
                return self.split_quoted(line);
            }
            self.quoted = false;
            let end = trim_newline(&self.raw);
            self.fields.clear();
            let mut start = 0;
            for (i, &b) in self.raw[..end].iter().enumerate() {
                if b == b',' {
                    self.fields.push((start, i));
                    start = i + 1;
                }
            }
            self.fields.push((start, end));
            return Ok(Next::Record { line });
        }
    }

    /// Splits a record with quotes, reading further lines while a quote is open.
    fn split_quoted(&mut self, line: u64) -> Result<Next, ReadError> {
        self.quoted = true;
        loop {
            match split_fields(&self.raw, &mut self.unquoted, &mut self.fields) {
                Split::Done => return Ok(Next::Record { line }),
                Split::Bad(why) => {
                    self.fields.clear();
                    return Ok(Next::Malformed { line, why });
                }
                Split::OpenQuote => {
                    if self.read_line(line)? == 0 {
                        return Ok(Next::Malformed {
                            line,
                            why: Malformed::OpenQuote,
                        });
                    }
                }
            }
        }
    }

    /// Number of fields of the last record.
    pub fn len(&self) -> usize {
        self.fields.len()
    }

    /// Whether the last record has no fields (never true after [`Next::Record`]).
    pub fn is_empty(&self) -> bool {
        self.fields.is_empty()
    }

    /// Field `i` of the last record (empty when out of range).
    pub fn field(&self, i: usize) -> &[u8] {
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
            let fields = (0..r.len())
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
}
