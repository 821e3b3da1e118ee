//! The replay: opens the files, chooses the runtime at the data's sample time, and steps it
//! row by row through the sensor CSV, writing one output row per replayed row.

use std::fs::File;
use std::io::{self, IsTerminal, Read, Write};

use fdcontrol_core::file::RuntimeSource;
use fdcontrol_core::{ControllerFile, Cusum, DiscreteController, Discretization};

use crate::args::{Args, BadRow, Method};
use crate::checks;
use crate::error::Failure;
use crate::input::{Row, SensorReader};
use crate::output::RowWriter;
use crate::progress::Progress;
use crate::sampling::Clock;
use crate::summary::Summary;

/// Name of standard input and output in messages.
const STDIN: &str = "<stdin>";
const STDOUT: &str = "<stdout>";

/// Runs `fdcontrol-replay` with `args`: the replay, or the controller dump.
pub fn run(args: &Args) -> Result<(), Failure> {
    let file = load_controller(&args.controller)?;
    if let Some(dest) = &args.dump_controller {
        return dump_controller(&file, dest);
    }
    let input = args.input.as_deref().unwrap_or("-");
    let (reader, size, input_name) = open_input(input)?;
    let y_names: Vec<&str> = file.signals().y.iter().map(|s| s.name.as_str()).collect();
    let mut sensors = SensorReader::new(
        reader,
        &input_name,
        args.time_column.as_deref(),
        &y_names,
        &args.map,
    )?;
    let monitored = file.cusum().is_some() && file.nr() > 0;
    let columns = output_columns(&file, monitored, &args.controller)?;
    let (out, output_name) = open_output(&args.output)?;
    let show_progress = !args.quiet
        && size.is_some()
        && io::stderr().is_terminal()
        && !(args.output == "-" && io::stdout().is_terminal());
    let mut progress = Progress::new(size.unwrap_or(0), show_progress);
    let mut writer = RowWriter::new(out);

    let result = replay(
        args,
        &file,
        &mut sensors,
        &mut writer,
        &columns,
        &mut progress,
    );
    progress.finish();
    let flushed = writer
        .flush()
        .map_err(|e| Failure::io(&format!("writing {output_name}"), &e));
    let summary = match result {
        Ok(summary) => summary,
        Err((failure, rows)) => {
            return Err(failure.with_suffix(&format!(" [rows written before it: {rows}]")));
        }
    };
    flushed?;
    if !args.quiet {
        eprint!("{}", summary.render(&input_name, monitored));
    }
    Ok(())
}

/// Reads and parses the controller file at `path`.
fn load_controller(path: &str) -> Result<ControllerFile, Failure> {
    let bytes = std::fs::read(path)
        .map_err(|e| Failure::io(&format!("cannot read controller file {path}"), &e))?;
    let text = String::from_utf8(bytes).map_err(|e| {
        Failure::bad(format!(
            "{path}: not UTF-8 text (invalid byte at offset {})",
            e.utf8_error().valid_up_to()
        ))
    })?;
    fdcontrol_core::file::parse(&text).map_err(|e| Failure::bad(format!("{path}: {e}")))
}

/// Writes the controller file as normalised JSON to `dest` (`-`: stdout).
fn dump_controller(file: &ControllerFile, dest: &str) -> Result<(), Failure> {
    let (mut out, name) = open_output(dest)?;
    let mut text = file.to_json();
    text.push('\n');
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .map_err(|e| Failure::io(&format!("writing {name}"), &e))
}

/// An opened input, its size in bytes when it is a regular file, and its name for messages.
type Input = (Box<dyn Read>, Option<u64>, String);

/// Opens the input (`-`: stdin).
fn open_input(path: &str) -> Result<Input, Failure> {
    if path == "-" {
        return Ok((Box::new(io::stdin().lock()), None, STDIN.to_owned()));
    }
    let f = File::open(path).map_err(|e| Failure::io(&format!("cannot open {path}"), &e))?;
    let size = f.metadata().ok().filter(|m| m.is_file()).map(|m| m.len());
    Ok((Box::new(f), size, path.to_owned()))
}

/// Creates the output (`-`: stdout); returns it with its name for messages.
fn open_output(path: &str) -> Result<(Box<dyn Write>, String), Failure> {
    if path == "-" {
        return Ok((Box::new(io::stdout().lock()), STDOUT.to_owned()));
    }
    let f = File::create(path).map_err(|e| Failure::io(&format!("cannot create {path}"), &e))?;
    Ok((Box::new(f), path.to_owned()))
}

/// The output header: `t`, the `u` names, the `r` names, then (when monitored) `gpos_<r>`
/// and `gneg_<r>` per residual and `alarm`. Names that would repeat are an error.
fn output_columns(
    file: &ControllerFile,
    monitored: bool,
    path: &str,
) -> Result<Vec<String>, Failure> {
    let s = file.signals();
    let mut columns = vec!["t".to_owned()];
    columns.extend(s.u.iter().map(|x| x.name.clone()));
    columns.extend(s.r.iter().map(|x| x.name.clone()));
    if monitored {
        for r in &s.r {
            columns.push(format!("gpos_{}", r.name));
            columns.push(format!("gneg_{}", r.name));
        }
        columns.push("alarm".to_owned());
    }
    let mut seen = std::collections::HashSet::new();
    for c in &columns {
        if !seen.insert(c.as_str()) {
            return Err(Failure::bad(format!(
                "{path}: the output column `{c}` would appear twice (a signal name collides \
                 with `t`, `alarm` or a `gpos_`/`gneg_` column; rename the signal)"
            )));
        }
    }
    Ok(columns)
}

fn method(m: Method) -> Discretization {
    match m {
        Method::Zoh => Discretization::Zoh,
        Method::Rk4 => Discretization::Rk4,
    }
}

fn method_name(m: Discretization) -> &'static str {
    match m {
        Discretization::Zoh => "zoh",
        Discretization::Rk4 => "rk4",
    }
}

/// The nominal sample time: `--dt`, or the step between the first two rows.
fn nominal_dt<R: Read>(
    args: &Args,
    sensors: &SensorReader<R>,
    first: &Row,
    second: Option<&Row>,
) -> Result<f64, Failure> {
    if let Some(dt) = args.dt {
        return Ok(dt);
    }
    let name = sensors.name();
    let unreadable = |row: &Row| {
        let why = match &row.problem {
            Some(p) => sensors.describe(row.line, p),
            None => format!("{name} line {}: unreadable time", row.line),
        };
        Failure::bad(format!(
            "{why}; the sample time is the step between the first two rows, whose times \
             must be readable (or give --dt)"
        ))
    };
    if first.t.is_nan() {
        return Err(unreadable(first));
    }
    let Some(second) = second else {
        return Err(Failure::bad(format!(
            "{name}: only one data row, so the sample time cannot be taken from the file; \
             give --dt"
        )));
    };
    if second.t.is_nan() {
        return Err(unreadable(second));
    }
    let dt = second.t - first.t;
    if dt > 0.0 && dt.is_finite() {
        Ok(dt)
    } else {
        Err(Failure::bad(format!(
            "{name} line {}: the time does not increase: t = {} s after t = {} s at line {}",
            second.line, second.t, first.t, first.line
        )))
    }
}

/// The state of one replay.
struct Replayer {
    runtime: Option<DiscreteController>,
    cusums: Vec<Cusum>,
    clock: Clock,
    policy: BadRow,
    /// Last good value of each measurement column (NaN: none yet).
    last_good: Vec<f64>,
    u: Vec<f64>,
    r: Vec<f64>,
    /// `g+`, `g-` per residual, interleaved.
    g: Vec<f64>,
    alarms: Vec<fdcontrol_core::Alarm>,
    summary: Summary,
    monitored: bool,
}

/// Replays every row; on failure returns it with the number of rows written.
fn replay<R: Read, W: Write>(
    args: &Args,
    file: &ControllerFile,
    sensors: &mut SensorReader<R>,
    writer: &mut RowWriter<W>,
    columns: &[String],
    progress: &mut Progress,
) -> Result<Summary, (Failure, u64)> {
    let output_failure = |e: io::Error| {
        let name = if args.output == "-" {
            STDOUT
        } else {
            &args.output
        };
        Failure::io(&format!("writing {name}"), &e)
    };
    let mut first = Row::default();
    let mut second = Row::default();
    let have_first = sensors.read(&mut first).map_err(|f| (f, 0))?;
    let have_second = have_first && sensors.read(&mut second).map_err(|f| (f, 0))?;
    let monitored = file.cusum().is_some() && file.nr() > 0;
    let r_names: Vec<String> = file.signals().r.iter().map(|s| s.name.clone()).collect();
    let mut summary = Summary::new(r_names);
    if !have_first {
        writer.header(columns).map_err(|e| (output_failure(e), 0))?;
        summary.controller = "none (no data rows)".to_owned();
        return Ok(summary);
    }
    let dt =
        nominal_dt(args, sensors, &first, have_second.then_some(&second)).map_err(|f| (f, 0))?;
    let (runtime, cusums) = if args.passthrough {
        summary.controller = "none (--passthrough: parse and format only)".to_owned();
        (None, Vec::new())
    } else {
        let (runtime, source) = file
            .runtime(dt, method(args.method))
            .map_err(|e| (Failure::bad(format!("{}: {e}", args.controller)), 0))?;
        summary.controller = match source {
            RuntimeSource::FileDiscrete { method } => format!(
                "the file's discrete form ({}, dt = {} s)",
                method_name(method),
                runtime.dt()
            ),
            RuntimeSource::Discretized { method } => format!(
                "the file's continuous form, discretised here ({}) at dt = {dt} s",
                method_name(method)
            ),
        };
        for w in checks::warnings(file, &runtime, dt) {
            eprintln!("warning: {w}");
        }
        let cusums = file
            .cusums()
            .map_err(|e| (Failure::bad(format!("{}: {e}", args.controller)), 0))?;
        (Some(runtime), cusums)
    };
    summary.dt = Some(dt);
    writer.header(columns).map_err(|e| (output_failure(e), 0))?;
    let mut state = Replayer {
        runtime,
        cusums,
        clock: Clock::new(dt, args.time_tolerance, args.irregular),
        policy: args.on_bad_row,
        last_good: vec![f64::NAN; file.ny()],
        u: vec![0.0; file.nu()],
        r: vec![0.0; file.nr()],
        g: vec![0.0; 2 * file.nr()],
        alarms: Vec::with_capacity(2 * file.nr()),
        summary,
        monitored,
    };
    let mut step = |state: &mut Replayer, row: &mut Row, sensors: &SensorReader<R>| {
        let rows = state.summary.rows;
        state.process(row, sensors, writer).map_err(|f| match f {
            Step::Bad(f) => (f, rows),
            Step::Write(e) => (output_failure(e), rows),
        })
    };
    step(&mut state, &mut first, sensors)?;
    if have_second {
        step(&mut state, &mut second, sensors)?;
        let mut row = second;
        let mut read: u64 = 2;
        loop {
            let rows = state.summary.rows;
            if !sensors.read(&mut row).map_err(|f| (f, rows))? {
                break;
            }
            step(&mut state, &mut row, sensors)?;
            read += 1;
            progress.tick(read, row.byte_end);
        }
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
    /// Checks, repairs (under skip/hold) and replays one row, writing its output row.
    fn process<R: Read, W: Write>(
        &mut self,
        row: &mut Row,
        sensors: &SensorReader<R>,
        writer: &mut RowWriter<W>,
    ) -> Result<(), Step> {
        if let (BadRow::Error, Some(p)) = (self.policy, &row.problem) {
            return Err(Failure::bad(sensors.describe(row.line, p)).into());
        }
        let t = self.clock.observe(sensors.name(), row.line, row.t)?;
        if row.problem.is_some() && !self.repair(row, t) {
            self.summary.skipped += 1;
            return Ok(());
        }
        if self.policy == BadRow::Hold {
            self.last_good.copy_from_slice(&row.y);
        }
        self.summary.span = Some((self.summary.span.map_or(t, |(t0, _)| t0), t));
        let alarm = if let Some(runtime) = self.runtime.as_mut() {
            runtime_step(runtime, row, &mut self.u, &mut self.r, sensors)?;
            let sample = usize::try_from(self.summary.rows).unwrap_or(usize::MAX);
            self.control(sample, t, sensors.name(), row.line)?
        } else {
            copy_cycled(&row.y, &mut self.u);
            copy_cycled(&row.y, &mut self.r);
            copy_cycled(&row.y, &mut self.g);
            false
        };
        writer.begin();
        writer.numbers(&[t]);
        writer.numbers(&self.u);
        writer.numbers(&self.r);
        if self.monitored {
            writer.numbers(&self.g);
            writer.flag(alarm);
        }
        writer.end().map_err(Step::Write)?;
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
        for (y, held) in row.y.iter_mut().zip(self.last_good.iter_mut()) {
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
            cusum
                .update(sample, &self.r[ch..=ch], &mut self.alarms)
                .map_err(|e| {
                    Failure::bad(format!("{file} line {line}: CUSUM of residual {ch}: {e}"))
                })?;
            for alarm in self.alarms.drain(..) {
                self.summary.alarm(ch, &alarm, t, line);
                any = true;
            }
            let (gp, gn) = (cusum.g_pos()[0], cusum.g_neg()[0]);
            self.summary.statistics(ch, sample, t, gp, gn);
            self.g[2 * ch] = gp;
            self.g[2 * ch + 1] = gn;
        }
        Ok(any)
    }
}

/// Steps `runtime` with the row's measurements into `u` and `r`. A non-finite output (the controller diverged) is an error naming the row.
fn runtime_step<R: Read>(
    runtime: &mut DiscreteController,
    row: &Row,
    u: &mut [f64],
    r: &mut [f64],
    sensors: &SensorReader<R>,
) -> Result<(), Failure> {
    runtime
        .step(&row.y, u, r)
        .map_err(|e| Failure::bad(format!("{} line {}: {e}", sensors.name(), row.line)))?;
    if u.iter().chain(r.iter()).any(|v| !v.is_finite()) {
        return Err(Failure::bad(format!(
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
