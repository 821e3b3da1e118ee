//! The replay: opens the files, chooses the runtime at the data's sample time, and steps it
//! row by row through the sensor CSV, writing one output row per replayed row.
//!
//! The output is created (and an existing file truncated) only once the header, the sample
//! time and the controller are known: an error before that leaves no output. An output that
//! is the input file or the controller file (also through a hard link, or stdout redirected
//! to it) is refused before anything is written.
//!
//! The replay looks at the [`Interrupt`] before each row: on SIGINT or SIGTERM it stops,
//! flushes the rows it replayed and reports how many. A write that fails because the
//! output's reader went away (`EPIPE`) ends it quietly ([`Failure::ClosedPipe`]).

use std::fs::{File, Metadata};
use std::io::{self, IsTerminal, Read, Write};

use fdcontrol_core::{CoreError, Cusum, DiscreteController, Discretization};
use fdcontrol_file::{ControllerFile, MAX_FILE_BYTES, RuntimeSource};

use crate::args::{Args, BadRow, Method};
use crate::checks;
use crate::error::Failure;
use crate::input::{Row, SensorReader};
use crate::interrupt::{Interrupt, Signal};
use crate::output::RowWriter;
use crate::progress::Progress;
use crate::sampling::Clock;
use crate::streams::StdStreams;
use crate::summary::Summary;
use crate::text::{self, num};

/// Name of standard input and output in messages.
const STDIN: &str = "<stdin>";
const STDOUT: &str = "<stdout>";

/// Most data rows read to find the two readable times that give the sample time (under
/// `--on-bad-row skip` or `hold`, without `--dt`); they are held in memory until replayed.
pub const PRIMING_MAX: usize = 256;

/// What a replay runs in: the flag that stops it, and the standard streams as the process
/// was given them.
#[derive(Debug, Default)]
pub struct Session {
    /// Set by SIGINT or SIGTERM.
    pub interrupt: Interrupt,
    /// Which standard streams were closed at start.
    pub streams: StdStreams,
}

/// Runs `fdcontrol-replay` with `args` in `session`: the replay, or the controller dump.
pub fn run(args: &Args, session: &Session) -> Result<(), Failure> {
    let input = args.input.as_deref().unwrap_or("-");
    check_streams(args, input, session.streams)?;
    let controller_name = name_of(&args.controller);
    let file = load_controller(&args.controller)?;
    if let Some(dest) = &args.dump_controller {
        return dump_controller(&file, dest);
    }
    let (reader, metadata, input_name) = open_input(input)?;
    refuse_overwrite(args, input, metadata.as_ref())?;
    let size = metadata.as_ref().filter(|m| m.is_file()).map(Metadata::len);
    let y_names: Vec<&str> = file.signals().y.iter().map(|s| s.name.as_str()).collect();
    let mut sensors = SensorReader::new(
        reader,
        &input_name,
        args.time_column.as_deref(),
        &y_names,
        &args.map,
    )?;
    let monitored = file.cusum().is_some() && file.nr() > 0;
    let columns = output_columns(&file, monitored, &controller_name)?;
    let r_names: Vec<String> = file.signals().r.iter().map(|s| s.name.clone()).collect();
    let mut summary = Summary::new(r_names);
    sensors.strict_eof(args.strict_eof);
    let start = prime(args, &file, &controller_name, &mut sensors, &mut summary)
        .map_err(|f| f.with_suffix(" [no output written]"))?;
    if let Some(signal) = session.interrupt.signal() {
        return Err(Failure::Interrupted {
            signal,
            message: format!(
                "interrupted by {} before the first row was replayed [no output written]",
                signal.name()
            ),
        });
    }

    let (out, output_name) = open_output(&args.output)?;
    let mut progress = Progress::new(size.unwrap_or(0), show_progress(args, size));
    let mut writer = RowWriter::new(out);
    let output = Output {
        writer: &mut writer,
        columns: &columns,
        interrupt: &session.interrupt,
    };
    let result = replay(
        args,
        &file,
        start,
        summary,
        &mut sensors,
        output,
        &mut progress,
    );
    progress.finish();
    let flushed = writer.flush();
    let names = Names {
        input: &input_name,
        output: &output_name,
    };
    conclude(args, names, monitored, result, flushed)
}

/// Whether to draw progress: not quiet, a sized input file, on a terminal not the output.
fn show_progress(args: &Args, size: Option<u64>) -> bool {
    !args.quiet
        && size.is_some()
        && io::stderr().is_terminal()
        && !(args.output == "-" && io::stdout().is_terminal())
}

/// The input's and the output's names for messages.
struct Names<'a> {
    input: &'a str,
    output: &'a str,
}

/// Ends the replay: the summary when it and the flush succeeded, else the error to report
/// (nothing when the output's reader went away).
fn conclude(
    args: &Args,
    names: Names<'_>,
    monitored: bool,
    result: Result<Summary, Stop>,
    flushed: io::Result<()>,
) -> Result<(), Failure> {
    let broken = |e: &io::Error| e.kind() == io::ErrorKind::BrokenPipe;
    if matches!(&result, Err(Stop::Write(e, _)) if broken(e)) || flushed.as_ref().is_err_and(broken)
    {
        return Err(Failure::ClosedPipe);
    }
    let writing = |e: &io::Error| format!("writing {}: {e}", names.output);
    match (result, flushed) {
        (Ok(summary), Ok(())) => {
            if !args.quiet {
                eprint!("{}", summary.render(names.input, monitored));
            }
            Ok(())
        }
        (Ok(summary), Err(e)) => Err(Failure::Io(format!(
            "{} [rows replayed: {}; the output may hold fewer]",
            writing(&e),
            summary.rows
        ))),
        (Err(Stop::Write(e, rows)), _) => Err(Failure::Io(format!(
            "{} [rows replayed before it: {rows}; the output may hold fewer]",
            writing(&e)
        ))),
        (Err(Stop::Input(failure, rows)), Ok(())) => {
            Err(failure.with_suffix(&format!(" [rows written before it: {rows}]")))
        }
        (Err(Stop::Input(failure, rows)), Err(e)) => Err(Failure::Io(format!(
            "{} [the output may be incomplete; the replay had stopped after {rows} rows on: \
             {failure}]",
            writing(&e)
        ))),
        (Err(Stop::Signal(signal, rows)), Ok(())) => Err(Failure::Interrupted {
            signal,
            message: format!(
                "interrupted by {}: {rows} rows replayed, every one of them written to {}",
                signal.name(),
                names.output
            ),
        }),
        (Err(Stop::Signal(signal, rows)), Err(e)) => Err(Failure::Io(format!(
            "{} [interrupted by {} after {rows} rows; the output may hold fewer]",
            writing(&e),
            signal.name()
        ))),
    }
}

/// Refuses to read or write a standard stream that was closed when the process started
/// (which would read nothing or write into nothing and succeed), and to read the
/// controller and the CSV both from stdin.
fn check_streams(args: &Args, input: &str, streams: StdStreams) -> Result<(), Failure> {
    let (destination, option) = match &args.dump_controller {
        Some(dest) => (dest.as_str(), "--dump-controller"),
        None => (args.output.as_str(), "--output"),
    };
    if destination == "-" && streams.stdout_closed {
        return Err(Failure::Io(format!(
            "writing {STDOUT}: the standard output is closed; give {option} FILE or \
             redirect it"
        )));
    }
    let controller_from_stdin = args.controller == "-";
    let csv_from_stdin = args.dump_controller.is_none() && input == "-";
    if controller_from_stdin && csv_from_stdin {
        return Err(Failure::bad(
            "--controller - and --input - both read the standard input; give one of them a \
             file",
        ));
    }
    if (controller_from_stdin || csv_from_stdin) && streams.stdin_closed {
        return Err(Failure::Io(format!(
            "reading {STDIN}: the standard input is closed"
        )));
    }
    Ok(())
}

/// The name of the input file `path` in messages (`-`: `<stdin>`).
fn name_of(path: &str) -> String {
    if path == "-" {
        STDIN.to_owned()
    } else {
        text::escape(path)
    }
}

/// Reads and parses the controller file at `path` (`-`: stdin), reading at most one byte
/// more than [`MAX_FILE_BYTES`].
fn load_controller(path: &str) -> Result<ControllerFile, Failure> {
    let name = name_of(path);
    let limit = u64::try_from(MAX_FILE_BYTES)
        .unwrap_or(u64::MAX)
        .saturating_add(1);
    let mut bytes = Vec::new();
    let read = if path == "-" {
        io::stdin().lock().take(limit).read_to_end(&mut bytes)
    } else {
        File::open(path).and_then(|f| f.take(limit).read_to_end(&mut bytes))
    };
    read.map_err(|e| Failure::io(&format!("cannot read controller file {name}"), &e))?;
    fdcontrol_file::parse_bytes(&bytes).map_err(|e| Failure::bad(e.in_source(&name)))
}

/// Writes the controller file as normalised JSON to `dest` (`-`: stdout).
fn dump_controller(file: &ControllerFile, dest: &str) -> Result<(), Failure> {
    let (mut out, name) = open_output(dest)?;
    let text = file.to_text();
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .map_err(|e| Failure::writing(&name, &e))
}

/// An opened input, its metadata when it is a file, and its name for messages.
type Input = (Box<dyn Read>, Option<Metadata>, String);

/// Opens the input (`-`: stdin).
fn open_input(path: &str) -> Result<Input, Failure> {
    if path == "-" {
        let metadata = std_metadata(StdStream::In);
        return Ok((Box::new(io::stdin().lock()), metadata, STDIN.to_owned()));
    }
    let name = text::escape(path);
    let f = File::open(path).map_err(|e| Failure::io(&format!("cannot open {name}"), &e))?;
    let metadata = f.metadata().ok();
    Ok((Box::new(f), metadata, name))
}

/// Refuses an output (a file, or stdout redirected to one) that is the input (`input`, its
/// `metadata`) or the controller file: creating the output would truncate it. The same file
/// is the same canonical path or, on Unix, the same device and inode (a hard link, or a
/// redirection).
fn refuse_overwrite(args: &Args, input: &str, metadata: Option<&Metadata>) -> Result<(), Failure> {
    let output = args.output.as_str();
    let out_metadata = if output == "-" {
        std_metadata(StdStream::Out)
    } else {
        std::fs::metadata(output).ok()
    };
    let Some(out_metadata) = out_metadata.filter(Metadata::is_file) else {
        return Ok(()); // Not a file, or none yet.
    };
    let controller = (args.controller != "-")
        .then(|| std::fs::metadata(&args.controller).ok())
        .flatten();
    for (what, path, metadata) in [
        ("input", input, metadata),
        ("controller", args.controller.as_str(), controller.as_ref()),
    ] {
        let Some(metadata) = metadata.filter(|m| m.is_file()) else {
            continue;
        };
        let same_path = output != "-"
            && path != "-"
            && match (std::fs::canonicalize(output), std::fs::canonicalize(path)) {
                (Ok(a), Ok(b)) => a == b,
                _ => false,
            };
        if same_path || same_inode(metadata, &out_metadata) {
            let output = match output {
                "-" => "the standard output".to_owned(),
                _ => format!("--output {}", text::escape(output)),
            };
            let path = match path {
                "-" => "(the standard input)".to_owned(),
                _ => text::escape(path),
            };
            return Err(Failure::bad(format!(
                "{output} is the {what} file {path}: writing the replay would truncate it; \
                 choose another output"
            )));
        }
    }
    Ok(())
}

/// Standard input or output.
#[derive(Debug, Clone, Copy)]
enum StdStream {
    In,
    Out,
}

/// Metadata of what standard input or output is (Unix only).
#[cfg(unix)]
fn std_metadata(stream: StdStream) -> Option<Metadata> {
    use std::os::fd::AsFd;
    let fd = match stream {
        StdStream::In => io::stdin().as_fd().try_clone_to_owned(),
        StdStream::Out => io::stdout().as_fd().try_clone_to_owned(),
    };
    File::from(fd.ok()?).metadata().ok()
}

#[cfg(not(unix))]
fn std_metadata(_: StdStream) -> Option<Metadata> {
    None
}

#[cfg(unix)]
fn same_inode(a: &Metadata, b: &Metadata) -> bool {
    use std::os::unix::fs::MetadataExt;
    a.dev() == b.dev() && a.ino() == b.ino()
}

#[cfg(not(unix))]
fn same_inode(_: &Metadata, _: &Metadata) -> bool {
    false
}

/// Creates the output (`-`: stdout); returns it with its name for messages.
fn open_output(path: &str) -> Result<(Box<dyn Write>, String), Failure> {
    if path == "-" {
        return Ok((stdout_file()?, STDOUT.to_owned()));
    }
    let name = text::escape(path);
    let f = File::create(path).map_err(|e| Failure::io(&format!("cannot create {name}"), &e))?;
    Ok((Box::new(f), name))
}

/// Standard output as a file of its own (a duplicate of descriptor 1): its write errors
/// reach the replay, where `std::io::Stdout` would swallow a closed descriptor's.
#[cfg(unix)]
fn stdout_file() -> Result<Box<dyn Write>, Failure> {
    use std::os::fd::AsFd;
    let fd = io::stdout()
        .as_fd()
        .try_clone_to_owned()
        .map_err(|e| Failure::io(&format!("writing {STDOUT}"), &e))?;
    Ok(Box::new(File::from(fd)))
}

#[cfg(not(unix))]
fn stdout_file() -> Result<Box<dyn Write>, Failure> {
    Ok(Box::new(io::stdout()))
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

/// What is known before the output is opened: the rows read so far, in order, and (when
/// there is a data row) the sample time and the runtime.
struct Start {
    /// Rows read, not yet replayed.
    pending: Vec<Row>,
    /// Sample time, runtime and CUSUMs; `None` when the input has no data rows.
    run: Option<(f64, Option<DiscreteController>, Vec<Cusum>)>,
}

/// Reads the rows that give the sample time (one row with `--dt`), then builds the runtime
/// at that sample time and prints its warnings.
fn prime<R: Read>(
    args: &Args,
    file: &ControllerFile,
    controller_name: &str,
    sensors: &mut SensorReader<R>,
    summary: &mut Summary,
) -> Result<Start, Failure> {
    let mut pending = Vec::new();
    let dt = match args.dt {
        Some(dt) => {
            let mut row = Row::default();
            if sensors.read(&mut row)? {
                pending.push(row);
            }
            (!pending.is_empty()).then_some(dt)
        }
        None => sample_time(args.on_bad_row, sensors, &mut pending)?,
    };
    let Some(dt) = dt else {
        summary.controller = "none (no data rows)".to_owned();
        return Ok(Start { pending, run: None });
    };
    summary.dt = Some(dt);
    if args.passthrough {
        summary.controller = "none (--passthrough: parse and format only)".to_owned();
        return Ok(Start {
            pending,
            run: Some((dt, None, Vec::new())),
        });
    }
    let (runtime, source) = file
        .runtime(dt, method(args.method))
        .map_err(|e| Failure::bad(format!("{controller_name}: {e}")))?;
    summary.controller = match source {
        RuntimeSource::FileDiscrete { method } => format!(
            "the file's discrete form ({}, dt = {} s)",
            method.name(),
            num(runtime.dt())
        ),
        RuntimeSource::Discretized { method } => format!(
            "the file's continuous form, discretised here ({}) at dt = {} s",
            method.name(),
            num(dt)
        ),
    };
    for w in checks::warnings(file, &runtime, dt) {
        eprintln!("warning: {w}");
    }
    let cusums = file
        .cusums()
        .map_err(|e| Failure::bad(format!("{controller_name}: {e}")))?;
    Ok(Start {
        pending,
        run: Some((dt, Some(runtime), cusums)),
    })
}

/// The sample time from the file: the step between the first two rows whose times are
/// readable, divided by the number of rows from one to the other (1 when they are
/// consecutive). Reads the rows up to the second of them into `pending`; `None` when the
/// input has no data rows.
///
/// Under `--on-bad-row error`, a bad row among them is the error. Under skip and hold, at
/// most [`PRIMING_MAX`] rows are read.
fn sample_time<R: Read>(
    policy: BadRow,
    sensors: &mut SensorReader<R>,
    pending: &mut Vec<Row>,
) -> Result<Option<f64>, Failure> {
    let name = sensors.name().to_owned();
    let readable = read_two_times(policy, sensors, pending)?;
    let Some((a, b)) = first_two(&name, &readable, pending)? else {
        return Ok(None);
    };
    step_per_row(&name, &pending[a], &pending[b], b - a).map(Some)
}

/// Reads rows into `pending` until two have readable times; returns their indices there.
fn read_two_times<R: Read>(
    policy: BadRow,
    sensors: &mut SensorReader<R>,
    pending: &mut Vec<Row>,
) -> Result<Vec<usize>, Failure> {
    let mut readable: Vec<usize> = Vec::with_capacity(2);
    while readable.len() < 2 {
        if pending.len() == PRIMING_MAX {
            return Err(Failure::bad(format!(
                "{} lines {}-{}: fewer than two of the first {PRIMING_MAX} data rows have \
                 a readable time, so the sample time cannot be taken from the file; give --dt",
                sensors.name(),
                pending.first().map_or(0, |r| r.line),
                pending.last().map_or(0, |r| r.line),
            )));
        }
        let mut row = Row::default();
        if !sensors.read(&mut row)? {
            break;
        }
        if let (BadRow::Error, Some(p)) = (policy, &row.problem) {
            return Err(Failure::bad(sensors.describe(row.line, p)));
        }
        if !row.t.is_nan() {
            readable.push(pending.len());
        }
        pending.push(row);
    }
    Ok(readable)
}

/// The two readable rows' indices; `None` without data rows, an error with one readable.
fn first_two(
    name: &str,
    readable: &[usize],
    pending: &[Row],
) -> Result<Option<(usize, usize)>, Failure> {
    match (readable.first(), readable.get(1)) {
        (Some(&a), Some(&b)) => Ok(Some((a, b))),
        _ if pending.is_empty() => Ok(None),
        _ if pending.len() == 1 => Err(Failure::bad(format!(
            "{name}: only one data row, so the sample time cannot be taken from the file; \
             give --dt"
        ))),
        _ => Err(Failure::bad(format!(
            "{name}: {} of the {} data rows {} a readable time, so the sample time cannot \
             be taken from the file; give --dt",
            readable.len(),
            pending.len(),
            if readable.len() == 1 { "has" } else { "have" }
        ))),
    }
}

/// The time step from `first` to `second` over the `rows` rows between them, checked.
fn step_per_row(name: &str, first: &Row, second: &Row, rows: usize) -> Result<f64, Failure> {
    let step = second.t - first.t;
    let at = format!(
        "t = {} s after t = {} s at line {}",
        num(second.t),
        num(first.t),
        first.line
    );
    if step <= 0.0 {
        return Err(Failure::bad(format!(
            "{name} line {}: the time does not increase: {at}",
            second.line
        )));
    }
    if !step.is_finite() {
        return Err(Failure::bad(format!(
            "{name} line {}: the time step overflows a double: {at}",
            second.line
        )));
    }
    let dt = step / rows as f64;
    if dt > 0.0 {
        Ok(dt)
    } else {
        Err(Failure::bad(format!(
            "{name} line {}: the sample time {} s / {} rows is too small for a double; give \
             --dt",
            second.line,
            num(step),
            rows
        )))
    }
}

/// The state of one replay.
struct Replayer {
    runtime: Option<DiscreteController>,
    cusums: Vec<Cusum>,
    /// Names of the residuals, for messages.
    r_names: Vec<String>,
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

/// Why the replay stopped early, with the number of rows replayed before it.
#[derive(Debug)]
enum Stop {
    /// Bad input, or reading the input failed; every row before it is in the writer.
    Input(Failure, u64),
    /// Writing the output failed.
    Write(io::Error, u64),
    /// A signal stopped it between two rows; every row before it is in the writer.
    Signal(Signal, u64),
}

/// The output of a replay: where it goes, its header, and the flag that stops it.
struct Output<'a, W: Write> {
    writer: &'a mut RowWriter<W>,
    columns: &'a [String],
    interrupt: &'a Interrupt,
}

/// Writes the header, then replays the pending rows of `start` and every further row.
fn replay<R: Read, W: Write>(
    args: &Args,
    file: &ControllerFile,
    start: Start,
    summary: Summary,
    sensors: &mut SensorReader<R>,
    output: Output<'_, W>,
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
    let mut state = Replayer::new(args, file, dt, (runtime, cusums), summary);
    // The flag is looked at once per row, before the row is replayed (before it is read,
    // for the rows after the pending ones).
    let unless_interrupted = |rows: u64| match interrupt.signal() {
        Some(signal) => Err(Stop::Signal(signal, rows)),
        None => Ok(()),
    };
    let mut step = |state: &mut Replayer, row: &mut Row, sensors: &SensorReader<R>| {
        let rows = state.summary.rows;
        state.process(row, sensors, writer).map_err(|f| match f {
            Step::Bad(f) => Stop::Input(f, rows),
            Step::Write(e) => Stop::Write(e, rows),
        })
    };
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
    /// the sample time `dt` seconds.
    fn new(
        args: &Args,
        file: &ControllerFile,
        dt: f64,
        (runtime, cusums): (Option<DiscreteController>, Vec<Cusum>),
        summary: Summary,
    ) -> Self {
        let nr = file.nr();
        Replayer {
            runtime,
            cusums,
            r_names: file.signals().r.iter().map(|s| s.name.clone()).collect(),
            clock: Clock::new(dt, args.time_tolerance, args.irregular),
            policy: args.on_bad_row,
            last_good: vec![f64::NAN; file.ny()],
            u: vec![0.0; file.nu()],
            r: vec![0.0; nr],
            g: vec![0.0; 2 * nr],
            alarms: Vec::with_capacity(2 * nr),
            summary,
            monitored: file.cusum().is_some() && nr > 0,
        }
    }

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
        if row.unterminated {
            eprintln!(
                "warning: {} line {}: the last line has no line terminator; it reads as a \
                 complete row and is replayed (--strict-eof refuses it)",
                sensors.name(),
                row.line
            );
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
            let r = &self.r[ch..=ch];
            let name = self.r_names.get(ch).map_or("", String::as_str);
            cusum
                .update(sample, r, &mut self.alarms)
                .map_err(|e| cusum_failure(&e, cusum, name, r[0], file, line))?;
            for alarm in self.alarms.drain(..) {
                self.summary.alarm(ch, &alarm, t, line);
                any = true;
            }
            let (gp, gn) = (cusum.g_pos()[0], cusum.g_neg()[0]);
            for (g, value) in [("g+", gp), ("g-", gn)] {
                if !value.is_finite() {
                    return Err(Failure::bad(format!(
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
        (CoreError::NonFinite { .. }, Some(c)) => Failure::bad(format!(
            "{file} line {line}: the standardised residual (r - mu0)/sigma of `{name}` \
             overflows a double: r = {}, mu0 = {}, sigma = {}",
            num(r),
            num(c.mu0),
            num(c.sigma)
        )),
        _ => Failure::bad(format!(
            "{file} line {line}: the CUSUM of residual `{name}`: {e}"
        )),
    }
}

/// Steps `runtime` with the row's measurements into `u` and `r`. A non-finite output (the
/// controller diverged) is an error naming the row.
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
