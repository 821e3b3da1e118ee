//! Where the row loop's output goes ([`Sink`]), and the replay CSV ([`RowWriter`]): header
//! and rows, each row built in a reused line buffer and written whole.
//!
//! Numbers are written in the shortest form that reads back to the same double, in `ryu`'s
//! spelling (`1.0`, `-2.5e-7`; [`crate::numbers::push_shortest`]); `NaN`/`inf` cannot occur:
//! values are checked finite before.

use std::io::{self, Write};

use fdcontrol_core::Alarm;

use crate::numbers::push_shortest;

/// The output of the row loop: one row per replayed row, and the alarms as they are raised.
pub(crate) trait Sink {
    /// Writes the header `names` (`t`, the `u`, the `r`, then `gpos_`/`gneg_` per residual and
    /// `alarm` when monitored).
    fn header(&mut self, names: &[String]) -> io::Result<()>;
    /// Writes one row: time `t` (s), controls `u`, residuals `r`, and when monitored the
    /// statistics `g` (`g+`, `g-` per residual, interleaved) and whether any alarm was raised.
    fn row(
        &mut self,
        t: f64,
        u: &[f64],
        r: &[f64],
        monitored: Option<(&[f64], bool)>,
    ) -> io::Result<()>;
    /// Notes the alarm of residual `channel` raised at the row at `line`, time `t` (s), with
    /// the time of its onset estimate when known; called before that row's [`Sink::row`].
    /// The CSV has no place for it (its `alarm` column says it).
    #[inline]
    fn alarm(&mut self, _channel: usize, _alarm: &Alarm, _t: f64, _line: u64, _onset: Option<f64>) {
    }
}

impl<W: Write> Sink for RowWriter<W> {
    fn header(&mut self, names: &[String]) -> io::Result<()> {
        RowWriter::header(self, names)
    }

    #[inline]
    fn row(
        &mut self,
        t: f64,
        u: &[f64],
        r: &[f64],
        monitored: Option<(&[f64], bool)>,
    ) -> io::Result<()> {
        self.begin();
        self.numbers(&[t]);
        self.numbers(u);
        self.numbers(r);
        if let Some((g, alarm)) = monitored {
            self.numbers(g);
            self.flag(alarm);
        }
        self.end()
    }
}

/// Writes the replay CSV to `W` through a buffer of [`CAPACITY`] bytes.
pub(crate) struct RowWriter<W: Write> {
    out: io::BufWriter<W>,
    line: Vec<u8>,
    number: zmij::Buffer,
}

/// Output buffer size, bytes.
pub(crate) const CAPACITY: usize = 1 << 18;

impl<W: Write> RowWriter<W> {
    /// Writer onto `out`.
    pub(crate) fn new(out: W) -> Self {
        RowWriter {
            out: io::BufWriter::with_capacity(CAPACITY, out),
            line: Vec::with_capacity(256),
            number: zmij::Buffer::new(),
        }
    }

    /// Writes the header line of `names` (validated signal names: no commas or quotes).
    pub(crate) fn header<S: AsRef<str>>(&mut self, names: &[S]) -> io::Result<()> {
        self.line.clear();
        for (i, name) in names.iter().enumerate() {
            if i > 0 {
                self.line.push(b',');
            }
            self.line.extend_from_slice(name.as_ref().as_bytes());
        }
        self.line.push(b'\n');
        self.out.write_all(&self.line)
    }

    /// Starts a row.
    #[inline]
    pub(crate) fn begin(&mut self) {
        self.line.clear();
    }

    /// Appends the numbers `values` to the row.
    #[inline]
    pub(crate) fn numbers(&mut self, values: &[f64]) {
        for &v in values {
            if !self.line.is_empty() {
                self.line.push(b',');
            }
            push_shortest(&mut self.line, &mut self.number, v);
        }
    }

    /// Appends the flag `on` as `1` or `0`.
    #[inline]
    pub(crate) fn flag(&mut self, on: bool) {
        if !self.line.is_empty() {
            self.line.push(b',');
        }
        self.line.push(if on { b'1' } else { b'0' });
    }

    /// Ends the row and hands it, whole, to the buffer.
    #[inline]
    pub(crate) fn end(&mut self) -> io::Result<()> {
        self.line.push(b'\n');
        self.out.write_all(&self.line)
    }

    /// Writes out everything buffered.
    pub(crate) fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_are_shortest_round_trip_csv() {
        let mut w = RowWriter::new(Vec::new());
        w.header(&["t", "u1"]).unwrap();
        w.begin();
        w.numbers(&[0.1, -0.0]);
        w.numbers(&[1e-300, 1.0 / 3.0]);
        w.flag(true);
        w.end().unwrap();
        w.flush().unwrap();
        let text = String::from_utf8(w.out.into_inner().unwrap()).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("t,u1"));
        let row: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(row[..2], ["0.1", "-0.0"]);
        assert_eq!(row[2].parse::<f64>().unwrap(), 1e-300);
        assert_eq!(
            row[3].parse::<f64>().unwrap().to_bits(),
            (1.0f64 / 3.0).to_bits()
        );
        assert_eq!(row[4], "1");
    }
}
