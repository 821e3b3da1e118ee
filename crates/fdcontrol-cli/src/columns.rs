//! The replay of in-memory columns (the record batches of a Parquet file, say) through the
//! priming and the row loop of the CSV replay: the same sample-time rules, bad-row policies,
//! runtime, CUSUM and summary, so that data replayed here gives, row for row and bit for
//! bit, what `fdcontrol-replay` gives on the same data written as CSV.
//!
//! The columns are the time (`t`, seconds), the controller's measurements in its order, then
//! the extra columns the CSV replay reads: a scheduled controller's parameter, then under
//! `--open-loop` the recorded controls in the order of the file's `u`
//! ([`crate::replay::extra_columns`]). A missing value (null) is an empty cell, a NaN or an
//! infinity a non-finite one. Rows are numbered in messages as the lines of that CSV: the
//! header is line 1, data row `k` (0-based) is line `k + 2`, and the columns are `t` (1), the
//! measurements (2, 3, ...) and the extra columns after them.
//! The input is pulled a batch at a time ([`Batches`]) and the output handed over in blocks
//! of at most [`BLOCK_ROWS`] rows and [`BLOCK_ALARMS`] alarms ([`Outputs`]): memory is bounded
//! by the batch size whatever the number of rows.

use std::ffi::OsString;
use std::io;

use clap::Parser;
use fdcontrol_core::{Alarm, Direction};

use crate::args::{Args, one_line_error};
use crate::cells::{CellProblem, RowProblem};
use crate::error::{Failure, Written};
use crate::files::load_controller;
use crate::input::{Row, row_failure};
use crate::interrupt::Interrupt;
use crate::output::Sink;
use crate::priming::prime;
use crate::progress::Progress;
use crate::replay::output_columns;
use crate::row_loop::{Output, Stop, replay};
use crate::settings::Settings;
use crate::source::Source;
use crate::summary::{FirstAlarm, Summary};
use crate::text::one_line;

/// Most rows handed to [`Outputs::rows`] at once.
pub const BLOCK_ROWS: usize = 1 << 16;
/// Most alarms handed to [`Outputs::alarms`] at once.
pub const BLOCK_ALARMS: usize = 1 << 14;

/// Rows of the input: the time and each measurement, all of one length.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Batch {
    /// Times, seconds.
    pub t: Vec<f64>,
    /// Per row, whether the time is missing (null); empty when none is.
    pub t_missing: Vec<bool>,
    /// The measurements in the controller's order, then the extra columns (the scheduling
    /// parameter, the recorded controls: module documentation), one column each.
    pub y: Vec<Vec<f64>>,
    /// Per column of `y`, per row, whether the value is missing; an empty column (or none at
    /// all) when none is.
    pub y_missing: Vec<Vec<bool>>,
}

/// Where the input comes from.
pub trait Batches {
    /// The next batch of rows, `None` at the end of the input.
    fn next_batch(&mut self) -> io::Result<Option<Batch>>;
}

/// Replayed rows, one vector per output column.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Block {
    /// Names of the numeric output columns: [`Report::columns`] without `alarm`.
    pub names: Vec<String>,
    /// Their values, one vector per column.
    pub values: Vec<Vec<f64>>,
    /// The `alarm` column (empty when the controller file has no CUSUM).
    pub alarm: Vec<bool>,
}

/// One alarm raised by a CUSUM statistic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Raised {
    /// Residual channel, 0-based.
    pub channel: usize,
    /// Sample (0-based count of replayed rows).
    pub sample: u64,
    /// Line of the row in the CSV of the same data.
    pub line: u64,
    /// Time of the row, seconds.
    pub t: f64,
    /// `true` for `g+`, `false` for `g-`.
    pub up: bool,
    /// The statistic's value at the alarm.
    pub statistic: f64,
    /// Page's onset estimate (the last sample at which the statistic was zero), if any.
    pub onset_sample: Option<u64>,
    /// Its time, seconds, when known.
    pub onset_t: Option<f64>,
}

/// Where the output goes.
pub trait Outputs {
    /// Whether to build the replayed rows at all ([`Outputs::rows`] is not called if not).
    fn wants_rows(&self) -> bool;
    /// The next replayed rows.
    fn rows(&mut self, block: &Block) -> io::Result<()>;
    /// The next alarms, in the order they were raised.
    fn alarms(&mut self, alarms: &[Raised]) -> io::Result<()>;
}

/// The alarms of one residual channel.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelReport {
    /// The residual's name.
    pub name: String,
    /// Alarms of `g+`.
    pub up: u64,
    /// Alarms of `g-`.
    pub down: u64,
    /// The first alarm.
    pub first: Option<Raised>,
}

/// What a column replay did: the numbers of `fdcontrol-replay`'s summary.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    /// Output columns: `t`, the `u`, the `r`, then `gpos_<r>`, `gneg_<r>` and `alarm` when
    /// monitored.
    pub columns: Vec<String>,
    /// Rows replayed.
    pub rows: u64,
    /// Rows dropped (`--on-bad-row skip`, or `hold` with nothing to hold).
    pub skipped: u64,
    /// Rows replayed with held values.
    pub held: u64,
    /// Irregular steps passed under `--irregular nominal`.
    pub irregular: u64,
    /// The first of them: line, step and expected step (s).
    pub first_irregular: Option<(u64, f64, f64)>,
    /// Times of the first and last replayed rows (s).
    pub span: Option<(f64, f64)>,
    /// The nominal sample time (s).
    pub dt: Option<f64>,
    /// Which controller ran.
    pub controller: String,
    /// Whether the controller file has CUSUM settings (and residuals).
    pub monitored: bool,
    /// Per residual channel.
    pub channels: Vec<ChannelReport>,
    /// Warnings about the controller at the sample time.
    pub warnings: Vec<String>,
    /// The summary as `fdcontrol-replay` prints it on stderr.
    pub text: String,
}

/// Why a column replay failed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ColumnFailure {
    /// `fdcontrol-replay`'s exit status for it: 2 bad input, 1 I/O.
    pub status: u8,
    /// The message `fdcontrol-replay` prints after `error: `, on one line.
    pub message: String,
}

/// Replays the rows of `input` (named `name` in messages) through the controller file at
/// `controller`, handing the output to `outputs`. `options` are `fdcontrol-replay`'s options
/// that concern the rows: `--dt`, `--method`, `--time-tolerance`, `--irregular`,
/// `--on-bad-row` and `--open-loop`; the others are refused.
pub fn replay_columns(
    controller: &str,
    name: &str,
    options: &[OsString],
    input: &mut dyn Batches,
    outputs: &mut dyn Outputs,
) -> Result<Report, ColumnFailure> {
    let settings = settings(controller, name, options)?;
    run(&settings, name, input, outputs).map_err(|f| ColumnFailure {
        status: f.exit_code(),
        message: one_line(&f.to_string()),
    })
}

/// The settings of `options`, parsed as `fdcontrol-replay` parses them.
fn settings(controller: &str, name: &str, options: &[OsString]) -> Result<Settings, ColumnFailure> {
    let refuse = |message: String| ColumnFailure {
        status: 2,
        message: one_line(&message),
    };
    let mut argv: Vec<OsString> = [
        "fdcontrol-replay",
        "--controller",
        controller,
        "--input",
        name,
    ]
    .iter()
    .map(OsString::from)
    .collect();
    argv.extend(options.iter().cloned());
    let args = Args::try_parse_from(argv).map_err(|e| refuse(one_line_error(&e)))?;
    let settings = Settings::from(args);
    let unused = [
        ("--map", !settings.map.is_empty()),
        ("--time-column", settings.time_column.is_some()),
        ("--output", settings.output != "-"),
        ("--strict-eof", settings.strict_eof),
        ("--passthrough", settings.passthrough),
        ("--parse-only", settings.parse_only),
        ("--dump-controller", settings.dump_controller.is_some()),
    ];
    if let Some((option, _)) = unused.iter().find(|(_, given)| *given) {
        return Err(refuse(format!(
            "{option} is not an option of a column replay (its options: --dt, --method, \
             --time-tolerance, --irregular, --on-bad-row, --open-loop)"
        )));
    }
    if settings.input != name || settings.controller != controller {
        return Err(refuse(
            "--controller and --input are given by the column replay itself".to_owned(),
        ));
    }
    Ok(settings)
}

/// The replay of `settings` on `input`, as `crate::replay::run` does it on a CSV.
fn run(
    settings: &Settings,
    name: &str,
    input: &mut dyn Batches,
    outputs: &mut dyn Outputs,
) -> Result<Report, Failure> {
    let interrupt = Interrupt::default();
    let controller_name = crate::files::name_of(&settings.controller);
    let file = load_controller(&settings.controller, &interrupt.watch())?;
    let y_names: Vec<String> = file.signals().y.iter().map(|s| s.name.clone()).collect();
    let (extra_names, _) = crate::replay::extra_columns(settings, &file)?;
    let mut source = ColumnSource::new(name, &y_names, &extra_names, input);
    let monitored = file.cusum().is_some() && file.nr() > 0;
    let columns = output_columns(&file, monitored, &controller_name)?;
    let r_names: Vec<String> = file.signals().r.iter().map(|s| s.name.clone()).collect();
    let mut summary = Summary::new(r_names);
    let mut warnings = Vec::new();
    let start = prime(
        settings,
        &file,
        &controller_name,
        &mut source,
        &mut summary,
        &mut |w| warnings.push(w),
    )
    .map_err(|f| f.written(Written::Nothing))?;
    let numeric = &columns[..columns.len() - usize::from(monitored)];
    let mut sink = ColumnSink::new(outputs, numeric, monitored);
    let output = Output {
        writer: &mut sink,
        columns: &columns,
        interrupt: &interrupt,
    };
    let mut progress = Progress::new(0, false);
    let result = replay(
        settings,
        &file,
        start,
        summary,
        &mut source,
        output,
        &mut progress,
    );
    let flushed = sink.flush();
    let writing = |e| Failure::writing(&format!("the outputs of {name}"), e);
    let summary = match (result, flushed) {
        (Ok(summary), Ok(())) => summary,
        (Ok(summary), Err(e)) => {
            return Err(writing(e).written(Written::MayHoldFewer {
                rows: summary.rows,
                before: false,
            }));
        }
        (Err(Stop::Write(e, rows)), _) => {
            return Err(writing(e).written(Written::MayHoldFewer { rows, before: true }));
        }
        (Err(Stop::Input(failure, rows)), Ok(())) => {
            return Err(failure.written(Written::Rows(rows)));
        }
        (Err(Stop::Input(failure, rows)), Err(e)) => {
            return Err(writing(e).written(Written::Stopped {
                rows,
                on: Box::new(failure),
            }));
        }
        // The flag is never set: the column replay registers no signal handler.
        (Err(Stop::Signal(signal, rows)), _) => {
            return Err(Failure::Interrupted(crate::error::Interruption {
                signal,
                rows: Some(rows),
                output: name.to_owned(),
                write_error: None,
            }));
        }
    };
    Ok(report(&summary, name, columns, monitored, warnings))
}

/// The report of a finished replay.
fn report(
    summary: &Summary,
    name: &str,
    columns: Vec<String>,
    monitored: bool,
    warnings: Vec<String>,
) -> Report {
    let channels = summary
        .channels()
        .enumerate()
        .map(|(channel, (n, up, down, first))| ChannelReport {
            name: n.to_owned(),
            up,
            down,
            first: first.map(|f| first_raised(channel, &f)),
        })
        .collect();
    Report {
        columns,
        rows: summary.rows,
        skipped: summary.skipped,
        held: summary.held,
        irregular: summary.irregular,
        first_irregular: summary.first_irregular,
        span: summary.span,
        dt: summary.dt,
        controller: summary.controller.clone(),
        monitored,
        channels,
        warnings,
        text: summary.render(name, monitored),
    }
}

fn first_raised(channel: usize, f: &FirstAlarm) -> Raised {
    Raised {
        channel,
        sample: f.sample as u64,
        line: f.line,
        t: f.t,
        up: f.direction == Direction::Up,
        statistic: f.statistic,
        onset_sample: f.onset.map(|(s, _)| s as u64),
        onset_t: f.onset.and_then(|(_, t)| t),
    }
}

/// The rows of [`Batches`], as [`Row`]s numbered as the lines of the CSV of the same data.
struct ColumnSource<'a> {
    input: &'a mut dyn Batches,
    name: String,
    /// `t`, the measurements, then the extra columns: the header of the CSV of the same data.
    header: Vec<String>,
    /// Number of measurements (the first columns of a batch's `y`).
    ny: usize,
    batch: Batch,
    /// Next row of `batch`.
    at: usize,
    /// Line of the last row read.
    line: u64,
    /// Batches read.
    batches: u64,
}

impl<'a> ColumnSource<'a> {
    fn new(
        name: &str,
        y_names: &[String],
        extra_names: &[String],
        input: &'a mut dyn Batches,
    ) -> Self {
        let mut header = vec!["t".to_owned()];
        header.extend(y_names.iter().chain(extra_names).cloned());
        ColumnSource {
            input,
            name: name.to_owned(),
            header,
            ny: y_names.len(),
            batch: Batch::default(),
            at: 0,
            line: 1,
            batches: 0,
        }
    }

    /// Takes the next non-empty batch; `false` at the end of the input.
    fn next_batch(&mut self) -> Result<bool, Failure> {
        loop {
            let batch = self
                .input
                .next_batch()
                .map_err(|e| Failure::io(format!("reading {}", self.name), e))?;
            let Some(batch) = batch else {
                return Ok(false);
            };
            self.batches += 1;
            self.check(&batch)?;
            if !batch.t.is_empty() {
                self.batch = batch;
                self.at = 0;
                return Ok(true);
            }
        }
    }

    /// Every column of `batch` has the time's length, and there is one per measurement and
    /// extra column.
    fn check(&self, batch: &Batch) -> Result<(), Failure> {
        let n = batch.t.len();
        let columns = self.header.len() - 1;
        let bad = |what: String| {
            Err(Failure::arguments(format!(
                "{}: batch {} of the column replay: {what}",
                self.name, self.batches
            )))
        };
        if batch.y.len() != columns {
            return bad(format!(
                "{} measurement and extra columns, the replay reads {columns} ({})",
                batch.y.len(),
                self.header[1..].join(", ")
            ));
        }
        if batch.y_missing.len() > columns {
            return bad(format!(
                "{} missing-value masks for {columns} columns",
                batch.y_missing.len()
            ));
        }
        let lengths = std::iter::once(("the missing times", batch.t_missing.len()))
            .chain(batch.y.iter().map(|c| ("a measurement", c.len())))
            .chain(
                batch
                    .y_missing
                    .iter()
                    .map(|c| ("a missing-value mask", c.len())),
            );
        for (what, len) in lengths {
            let optional = what != "a measurement";
            if len != n && !(optional && len == 0) {
                return bad(format!("{what} column has {len} rows, the time {n}"));
            }
        }
        Ok(())
    }
}

/// The value of a column's cell: itself when finite, else NaN and the cell's problem (the
/// first of the row is kept), as the CSV reader does with the same cell written out.
#[inline]
fn cell(column: usize, value: f64, missing: bool, problem: &mut Option<RowProblem>) -> f64 {
    if !missing && value.is_finite() {
        return value;
    }
    if problem.is_none() {
        let problem_here = if missing {
            CellProblem::Empty
        } else {
            CellProblem::NonFinite(value)
        };
        *problem = Some(RowProblem::Cell {
            column,
            problem: problem_here,
        });
    }
    f64::NAN
}

impl Source for ColumnSource<'_> {
    #[inline]
    fn read(&mut self, row: &mut Row) -> Result<bool, Failure> {
        if self.at >= self.batch.t.len() && !self.next_batch()? {
            return Ok(false);
        }
        let (i, b) = (self.at, &self.batch);
        self.at += 1;
        self.line += 1;
        row.line = self.line;
        row.byte_end = 0;
        row.unterminated = false;
        row.problem = None;
        row.y.resize(self.ny, f64::NAN);
        row.extra.resize(b.y.len() - self.ny, f64::NAN);
        let missing = |mask: &[bool]| mask.get(i).copied().unwrap_or(false);
        row.t = cell(0, b.t[i], missing(&b.t_missing), &mut row.problem);
        let values = row.y.iter_mut().chain(row.extra.iter_mut());
        for (j, (v, column)) in values.zip(&b.y).enumerate() {
            let mask = b.y_missing.get(j).map_or(&[][..], Vec::as_slice);
            *v = cell(j + 1, column[i], missing(mask), &mut row.problem);
        }
        Ok(true)
    }

    fn name(&self) -> &str {
        &self.name
    }

    /// The columns of a batch's `y` after the measurements.
    fn extra_count(&self) -> usize {
        self.header.len() - 1 - self.ny
    }

    fn failure(&self, line: u64, problem: &RowProblem, cut_off: bool) -> Failure {
        row_failure(&self.name, &self.header, line, problem, cut_off)
    }
}

/// Collects the replayed rows and the alarms into blocks for [`Outputs`].
struct ColumnSink<'a> {
    outputs: &'a mut dyn Outputs,
    rows: bool,
    block: Block,
    alarms: Vec<Raised>,
}

impl<'a> ColumnSink<'a> {
    fn new(outputs: &'a mut dyn Outputs, numeric: &[String], monitored: bool) -> Self {
        let rows = outputs.wants_rows();
        let capacity = if rows { BLOCK_ROWS } else { 0 };
        ColumnSink {
            outputs,
            rows,
            block: Block {
                names: numeric.to_vec(),
                values: numeric
                    .iter()
                    .map(|_| Vec::with_capacity(capacity))
                    .collect(),
                alarm: Vec::with_capacity(if monitored { capacity } else { 0 }),
            },
            alarms: Vec::new(),
        }
    }

    /// Hands over the rows and alarms collected.
    fn flush(&mut self) -> io::Result<()> {
        self.flush_alarms()?;
        if self.rows && self.block.values.first().is_some_and(|c| !c.is_empty()) {
            self.outputs.rows(&self.block)?;
            self.block.values.iter_mut().for_each(Vec::clear);
            self.block.alarm.clear();
        }
        Ok(())
    }

    fn flush_alarms(&mut self) -> io::Result<()> {
        if !self.alarms.is_empty() {
            self.outputs.alarms(&self.alarms)?;
            self.alarms.clear();
        }
        Ok(())
    }
}

impl Sink for ColumnSink<'_> {
    fn header(&mut self, _names: &[String]) -> io::Result<()> {
        Ok(())
    }

    #[inline]
    fn row(
        &mut self,
        t: f64,
        u: &[f64],
        r: &[f64],
        monitored: Option<(&[f64], bool)>,
    ) -> io::Result<()> {
        if self.alarms.len() >= BLOCK_ALARMS {
            self.flush_alarms()?;
        }
        if !self.rows {
            return Ok(());
        }
        let g = monitored.map_or(&[][..], |(g, _)| g);
        let values = std::iter::once(&t).chain(u).chain(r).chain(g);
        for (column, &v) in self.block.values.iter_mut().zip(values) {
            column.push(v);
        }
        if let Some((_, alarm)) = monitored {
            self.block.alarm.push(alarm);
        }
        if self.block.values[0].len() >= BLOCK_ROWS {
            self.flush()?;
        }
        Ok(())
    }

    fn alarm(&mut self, channel: usize, alarm: &Alarm, t: f64, line: u64, onset: Option<f64>) {
        self.alarms.push(Raised {
            channel,
            sample: alarm.sample as u64,
            line,
            t,
            up: alarm.direction == Direction::Up,
            statistic: alarm.statistic,
            onset_sample: alarm.onset.map(|s| s as u64),
            onset_t: onset,
        });
    }
}
