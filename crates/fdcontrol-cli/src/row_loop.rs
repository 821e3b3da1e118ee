//! The row loop: each row is checked, repaired under `--on-bad-row skip`/`hold`, stepped
//! through the runtime and the CUSUM, and written as one output row. A row's values are its
//! measurements and its extra columns ([`Row::extra`]); a bad cell in either is handled
//! alike (held under `hold`, the row dropped under `skip`).
//!
//! The [`Interrupt`] is looked at before each row: on SIGINT or SIGTERM the loop stops
//! between two rows, every replayed row in the writer.

use std::io;

use fdcontrol_core::{Alarm, CoreError, Cusum};
use fdcontrol_file::ControllerFile;

use crate::error::Failure;
use crate::input::Row;
use crate::interrupt::{Interrupt, Signal};
use crate::output::Sink;
use crate::priming::{Runtime, Start};
use crate::progress::Progress;
use crate::sampling::Clock;
use crate::settings::{BadRow, Settings};
use crate::source::Source;
use crate::summary::Summary;
use crate::text::{num, to_stderr};

/// The state of one replay.
struct Replayer {
    runtime: Option<Runtime>,
    cusums: Vec<Cusum>,
    /// Names of the residuals, for messages.
    r_names: Vec<String>,
    clock: Clock,
    policy: BadRow,
    /// Last good value of each measurement column, then of each extra column (NaN: none
    /// yet).
    last_good: Vec<f64>,
    u: Vec<f64>,
    r: Vec<f64>,
    /// `g+`, `g-` per residual, interleaved.
    g: Vec<f64>,
    alarms: Vec<Alarm>,
    /// The alarms of the current row: channel, alarm, onset time (for the sink).
    fired: Vec<(usize, Alarm, Option<f64>)>,
    summary: Summary,
    monitored: bool,
}

/// Why the replay stopped early, with the number of rows replayed before it.
#[derive(Debug)]
pub(crate) enum Stop {
    /// Bad input, or reading the input failed; every row before it is in the writer.
    Input(Failure, u64),
    /// Writing the output failed.
    Write(io::Error, u64),
    /// A signal stopped it between two rows; every row before it is in the writer.
    Signal(Signal, u64),
}

/// The output of a replay: where it goes, its header, and the flag that stops it.
pub(crate) struct Output<'a, K: Sink> {
    pub(crate) writer: &'a mut K,
    pub(crate) columns: &'a [String],
    pub(crate) interrupt: &'a Interrupt,
}

/// Writes the header, then replays the pending rows of `start` and every further row.
pub(crate) fn replay<S: Source, K: Sink>(
    settings: &Settings,
    file: &ControllerFile,
    start: Start,
    summary: Summary,
    sensors: &mut S,
    output: Output<'_, K>,
    progress: &mut Progress,
) -> Result<Summary, Stop> {
    let Output {
        writer,
        columns,
        interrupt,
    } = output;
    writer.header(columns).map_err(|e| Stop::Write(e, 0))?;
    let Start { mut pending, run } = start;
    let Some((dt, runtime, cusums)) = run else {
        return Ok(summary);
    };
    let extra = sensors.extra_count();
    let mut state = Replayer::new(settings, file, dt, (runtime, cusums), (summary, extra));
    // The flag is looked at once per row, before the row is replayed (before it is read,
    // for the rows after the pending ones).
    let unless_interrupted = |rows: u64| match interrupt.signal() {
        Some(signal) => Err(Stop::Signal(signal, rows)),
        None => Ok(()),
    };
    let mut step = |state: &mut Replayer, row: &mut Row, sensors: &S| {
        let rows = state.summary.rows;
        state.process(row, sensors, writer).map_err(|f| match f {
            Step::Bad(f) => Stop::Input(f, rows),
            Step::Write(e) => Stop::Write(e, rows),
        })
    };
    if settings.parse_only {
        let mut row = Row::default();
        let mut read = pending.len() as u64;
        while sensors.read(&mut row).map_err(|f| Stop::Input(f, 0))? {
            read += 1;
        }
        state.summary.controller = format!("none (--parse-only: {read} rows read)");
        return Ok(state.summary);
    }
    for row in &mut pending {
        unless_interrupted(state.summary.rows)?;
        step(&mut state, row, sensors)?;
    }
    let mut read = pending.len() as u64;
    let mut row = pending.pop().unwrap_or_default();
    drop(pending);
    loop {
        let rows = state.summary.rows;
        unless_interrupted(rows)?;
        if !sensors.read(&mut row).map_err(|f| Stop::Input(f, rows))? {
            break;
        }
        step(&mut state, &mut row, sensors)?;
        read += 1;
        progress.tick(read, row.byte_end);
    }
    state.summary.irregular = state.clock.deviations();
    state.summary.first_irregular = state
        .clock
        .first_deviation()
        .map(|d| (d.line, d.step, d.expected));
    Ok(state.summary)
}

/// Why a row could not be replayed.
enum Step {
    Bad(Failure),
    Write(io::Error),
}

impl From<Failure> for Step {
    fn from(f: Failure) -> Self {
        Step::Bad(f)
    }
}

impl Replayer {
    /// The state at the first row: `runtime` and `cusums` (none under `--passthrough`) at
    /// the sample time `dt` seconds, rows with `extra` extra columns.
    fn new(
        settings: &Settings,
        file: &ControllerFile,
        dt: f64,
        (runtime, cusums): (Option<Runtime>, Vec<Cusum>),
        (summary, extra): (Summary, usize),
    ) -> Self {
        let nr = file.nr();
        Replayer {
            runtime,
            cusums,
            r_names: file.signals().r.iter().map(|s| s.name.clone()).collect(),
            clock: Clock::new(dt, settings.time_tolerance, settings.irregular),
            policy: settings.on_bad_row,
            last_good: vec![f64::NAN; file.ny() + extra],
            u: vec![0.0; file.nu()],
            r: vec![0.0; nr],
            g: vec![0.0; 2 * nr],
            alarms: Vec::with_capacity(2 * nr),
            fired: Vec::with_capacity(2 * nr),
            summary,
            monitored: file.cusum().is_some() && nr > 0,
        }
    }

    /// Checks, repairs (under skip/hold) and replays one row, writing its output row.
    fn process<S: Source, K: Sink>(
        &mut self,
        row: &mut Row,
        sensors: &S,
        writer: &mut K,
    ) -> Result<(), Step> {
        if let (BadRow::Error, Some(p)) = (self.policy, &row.problem) {
            return Err(sensors.failure(row.line, p, false).into());
        }
        if row.unterminated {
            to_stderr(&format!(
                "warning: {} line {}: the last line has no line terminator; it reads as a \
                 complete row and is replayed (--strict-eof refuses it)\n",
                sensors.name(),
                row.line
            ));
        }
        let t = self.clock.observe(sensors.name(), row.line, row.t)?;
        if row.problem.is_some() && !self.repair(row, t) {
            self.summary.skipped += 1;
            return Ok(());
        }
        if self.policy == BadRow::Hold {
            let (y, extra) = self.last_good.split_at_mut(row.y.len());
            y.copy_from_slice(&row.y);
            extra.copy_from_slice(&row.extra);
        }
        self.summary.span = Some((self.summary.span.map_or(t, |(t0, _)| t0), t));
        let alarm = if let Some(runtime) = self.runtime.as_mut() {
            runtime_step(
                runtime,
                row,
                (&mut self.u, &mut self.r),
                sensors,
                &mut self.summary,
            )?;
            let sample = usize::try_from(self.summary.rows).unwrap_or(usize::MAX);
            self.control(sample, t, sensors.name(), row.line)?
        } else {
            copy_cycled(&row.y, &mut self.u);
            copy_cycled(&row.y, &mut self.r);
            copy_cycled(&row.y, &mut self.g);
            false
        };
        for (channel, fired, onset) in self.fired.drain(..) {
            writer.alarm(channel, &fired, t, row.line, onset);
        }
        let monitored = self.monitored.then_some((self.g.as_slice(), alarm));
        writer
            .row(t, &self.u, &self.r, monitored)
            .map_err(Step::Write)?;
        self.summary.rows += 1;
        Ok(())
    }

    /// Under skip/hold: makes the bad row replayable and returns `true`, or returns `false`
    /// when it is dropped. Under hold, the row's good cells become the values to hold even
    /// when the row itself is dropped.
    fn repair(&mut self, row: &mut Row, t: f64) -> bool {
        if self.policy != BadRow::Hold {
            return false;
        }
        let mut complete = !t.is_nan();
        row.t = t;
        let values = row.y.iter_mut().chain(row.extra.iter_mut());
        for (y, held) in values.zip(self.last_good.iter_mut()) {
            if y.is_nan() {
                *y = *held;
                complete &= !held.is_nan();
            } else {
                *held = *y;
            }
        }
        if complete {
            self.summary.held += 1;
        }
        complete
    }

    /// Runs the CUSUM on the residual of the row at `line` of `file` (time `t`); returns
    /// whether any statistic raised an alarm.
    fn control(&mut self, sample: usize, t: f64, file: &str, line: u64) -> Result<bool, Failure> {
        let mut any = false;
        for (ch, cusum) in self.cusums.iter_mut().enumerate() {
            let r = &self.r[ch..=ch];
            let name = self.r_names.get(ch).map_or("", String::as_str);
            cusum
                .update(sample, r, &mut self.alarms)
                .map_err(|e| cusum_failure(&e, cusum, name, r[0], file, line))?;
            for alarm in self.alarms.drain(..) {
                let onset = self.summary.alarm(ch, &alarm, t, line);
                self.fired.push((ch, alarm, onset));
                any = true;
            }
            let (gp, gn) = (cusum.g_pos()[0], cusum.g_neg()[0]);
            for (g, value) in [("g+", gp), ("g-", gn)] {
                if !value.is_finite() {
                    return Err(Failure::numeric(format!(
                        "{file} line {line}: the CUSUM statistic {g} of residual `{name}` \
                         overflows a double (residual {} with mu0 = {}, sigma = {}, k = {})",
                        num(r[0]),
                        num(cusum.channels()[0].mu0),
                        num(cusum.channels()[0].sigma),
                        num(cusum.channels()[0].k)
                    )));
                }
            }
            self.summary.statistics(ch, sample, t, gp, gn);
            self.g[2 * ch] = gp;
            self.g[2 * ch + 1] = gn;
        }
        Ok(any)
    }
}

/// The failure of the CUSUM of the residual `name` on its value `r`: the standardised
/// residual `(r - mu0)/sigma` overflowing a double, or (not expected) another error.
fn cusum_failure(
    e: &CoreError,
    cusum: &Cusum,
    name: &str,
    r: f64,
    file: &str,
    line: u64,
) -> Failure {
    let channel = cusum.channels().first();
    match (e, channel) {
        (CoreError::NonFinite { .. }, Some(c)) => Failure::numeric(format!(
            "{file} line {line}: the standardised residual (r - mu0)/sigma of `{name}` \
             overflows a double: r = {}, mu0 = {}, sigma = {}",
            num(r),
            num(c.mu0),
            num(c.sigma)
        )),
        _ => Failure::numeric(format!(
            "{file} line {line}: the CUSUM of residual `{name}`: {e}"
        )),
    }
}

/// Steps `runtime` with the row's measurements into `u` and `r` (a schedule at the row's
/// parameter, its first extra column, the clamp noted in `summary`; open loop with the
/// recorded controls, its (other) extra columns). A non-finite output (the
/// controller diverged) is an error naming the row.
fn runtime_step<S: Source>(
    runtime: &mut Runtime,
    row: &Row,
    (u, r): (&mut [f64], &mut [f64]),
    sensors: &S,
    summary: &mut Summary,
) -> Result<(), Failure> {
    let stepped = match runtime {
        Runtime::Plain(k) => k.step(&row.y, u, r),
        Runtime::Scheduled(k) => {
            let theta = row.extra.first().copied().unwrap_or(f64::NAN);
            k.step(theta, &row.y, u, r)
                .map(|clamp| summary.parameter(theta, clamp))
        }
        Runtime::OpenLoop(k) => k.step(&row.y, &row.extra, u, r),
        Runtime::ScheduledOpenLoop(k) => {
            let (theta, u_in) = match row.extra.split_first() {
                Some((&theta, u_in)) => (theta, u_in),
                None => (f64::NAN, &[][..]),
            };
            k.step(theta, &row.y, u_in, u, r)
                .map(|clamp| summary.parameter(theta, clamp))
        }
    };
    stepped.map_err(|e| Failure::numeric(format!("{} line {}: {e}", sensors.name(), row.line)))?;
    if u.iter().chain(r.iter()).any(|v| !v.is_finite()) {
        return Err(Failure::numeric(format!(
            "{} line {}: the controller's output is not finite: the replay diverged (is the \
             discrete controller unstable?)",
            sensors.name(),
            row.line
        )));
    }
    Ok(())
}

/// Fills `out` with `y` repeated (the passthrough's stand-in for computed columns).
fn copy_cycled(y: &[f64], out: &mut [f64]) {
    for (o, v) in out.iter_mut().zip(y.iter().cycle()) {
        *o = *v;
    }
}
