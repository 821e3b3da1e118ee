//! What the priming and the row loop read rows from: the sensor CSV ([`SensorReader`]) or
//! in-memory columns (`crate::columns`). Both give the same [`Row`]s, bad cells included, so
//! the sample-time rules, the bad-row policies and the alarms are one implementation.

use std::io::Read;

use crate::cells::RowProblem;
use crate::error::Failure;
use crate::input::{Row, SensorReader};

/// A stream of data rows.
pub(crate) trait Source {
    /// Reads the next data row into `row`; `false` at the end of the input.
    fn read(&mut self, row: &mut Row) -> Result<bool, Failure>;
    /// The input's name in messages.
    fn name(&self) -> &str;
    /// Number of extra columns of each row ([`Row::extra`]).
    fn extra_count(&self) -> usize;
    /// The failure of the row at `line` with `problem` (`cut_off`: the row is a last line
    /// without a line terminator).
    fn failure(&self, line: u64, problem: &RowProblem, cut_off: bool) -> Failure;
}

impl<R: Read> Source for SensorReader<R> {
    #[inline]
    fn read(&mut self, row: &mut Row) -> Result<bool, Failure> {
        SensorReader::read(self, row)
    }

    fn name(&self) -> &str {
        SensorReader::name(self)
    }

    fn extra_count(&self) -> usize {
        SensorReader::extra_count(self)
    }

    fn failure(&self, line: u64, problem: &RowProblem, cut_off: bool) -> Failure {
        SensorReader::failure(self, line, problem, cut_off)
    }
}
