//! The replay as a whole: the controller file, the input, the priming, the output, the row
//! loop, and how it ends (the summary, or the failure to report).
//!
//! The output is created (and an existing file truncated) only once the header, the sample
//! time and the controller are known: an error before that leaves no output
//! ([`crate::priming`], [`crate::files`]). A write that fails because the output's reader
//! went away (`EPIPE`) ends it quietly ([`Failure::ClosedPipe`]).

use std::fs::Metadata;
use std::io::{self, IsTerminal};

use fdcontrol_file::ControllerFile;

use crate::error::{Failure, Interruption, Written};
use crate::files::{
    check_streams, dump_controller, load_controller, name_of, open_input, open_output,
    refuse_overwrite,
};
use crate::input::{Extra, SensorReader};
use crate::interrupt::{Interrupt, Signal};
use crate::output::RowWriter;
use crate::priming::prime;
use crate::progress::Progress;
use crate::row_loop::{Output, Stop, replay};
use crate::settings::Settings;
use crate::streams::StdStreams;
use crate::summary::Summary;
use crate::text::to_stderr;

/// What a replay runs in: the flag that stops it, and the standard streams as the process
/// was given them.
#[derive(Debug, Default)]
pub(crate) struct Session {
    /// Set by SIGINT or SIGTERM.
    pub(crate) interrupt: Interrupt,
    /// Which standard streams were closed at start.
    pub(crate) streams: StdStreams,
}

/// Runs `fdcontrol-replay` as `settings` ask in `session`: the replay, or the controller
/// dump.
pub(crate) fn run(settings: &Settings, session: &Session) -> Result<(), Failure> {
    check_streams(settings, session.streams)?;
    let interrupt = &session.interrupt;
    let watch = interrupt.watch();
    let controller_name = name_of(&settings.controller);
    let file = load_controller(&settings.controller, &watch).map_err(|f| early(f, interrupt))?;
    if let Some(dest) = &settings.dump_controller {
        return dump_controller(&file, dest, &watch).map_err(|f| early(f, interrupt));
    }
    let (reader, metadata, input_name) = open_input(&settings.input, &watch)?;
    refuse_overwrite(settings, metadata.as_ref())?;
    let size = metadata.as_ref().filter(|m| m.is_file()).map(Metadata::len);
    let y_names: Vec<&str> = file.signals().y.iter().map(|s| s.name.as_str()).collect();
    let (names, what) = extra_columns(settings, &file).map_err(|f| early(f, interrupt))?;
    let extra: Vec<Extra<'_>> = names
        .iter()
        .zip(&what)
        .map(|(name, what)| Extra {
            name: name.as_str(),
            what: what.as_str(),
        })
        .collect();
    let mut sensors = SensorReader::new(
        reader,
        &input_name,
        settings.time_column.as_deref(),
        &y_names,
        &extra,
        &settings.map,
    )
    .map_err(|f| early(f, interrupt))?;
    let monitored = file.cusum().is_some() && file.nr() > 0;
    let columns = output_columns(&file, monitored, &controller_name)?;
    let r_names: Vec<String> = file.signals().r.iter().map(|s| s.name.clone()).collect();
    let mut summary = Summary::new(r_names);
    sensors.strict_eof(settings.strict_eof);
    let start = prime(
        settings,
        &file,
        &controller_name,
        &mut sensors,
        &mut summary,
        &mut |w| to_stderr(&format!("warning: {w}\n")),
    )
    .map_err(|f| early(f, interrupt).written(Written::Nothing))?;
    if let Some(signal) = interrupt.signal() {
        return Err(before_output(signal));
    }

    let (out, output_name) = open_output(&settings.output, &watch)?;
    let mut progress = Progress::new(size.unwrap_or(0), show_progress(settings, size));
    let mut writer = RowWriter::new(out);
    let output = Output {
        writer: &mut writer,
        columns: &columns,
        interrupt,
    };
    let result = replay(
        settings,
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
    let result = match (interrupt.signal(), result) {
        // A signal stops the replay whatever else ended it (the end of the input, a read or a
        // write it gave up, a reader that went away), except bad input found before it.
        (Some(signal), Ok(Summary { rows, .. }))
        | (Some(signal), Err(Stop::Write(_, rows) | Stop::Signal(_, rows)))
        | (Some(signal), Err(Stop::Input(Failure::Io(..), rows))) => {
            Err(Stop::Signal(signal, rows))
        }
        (_, result) => result,
    };
    conclude(settings, names, monitored, result, flushed)
}

/// The columns read besides the time and the measurements, and what each is for: a
/// scheduled controller's parameter, then under `--open-loop` the recorded controls (in the
/// order of the file's `u`).
pub(crate) fn extra_columns(
    settings: &Settings,
    file: &ControllerFile,
) -> Result<(Vec<String>, Vec<String>), Failure> {
    let mut columns: Vec<(String, String)> = Vec::new();
    if let Some(s) = file.schedule() {
        columns.push((
            s.signal().to_owned(),
            format!("the scheduling parameter {}", s.parameter()),
        ));
    }
    if settings.open_loop {
        if file.nu() == 0 {
            return Err(Failure::arguments(
                "--open-loop: the controller has no controls (nu = 0), so there is no \
                 recorded u to read",
            ));
        }
        columns.extend(file.signals().u.iter().map(|s| {
            (
                s.name.clone(),
                format!("the recorded control {} (--open-loop)", s.name),
            )
        }));
    }
    Ok(columns.into_iter().unzip())
}

/// The failure to report for `failure`, met before the output was created: the
/// interruption when a signal came (a read it gave up), else `failure` itself.
fn early(failure: Failure, interrupt: &Interrupt) -> Failure {
    match (interrupt.signal(), &failure) {
        (Some(signal), Failure::Io(..)) => before_output(signal),
        _ => failure,
    }
}

/// The interruption by `signal` before the output was created.
fn before_output(signal: Signal) -> Failure {
    Failure::Interrupted(Interruption {
        signal,
        rows: None,
        output: String::new(),
        write_error: None,
    })
}

/// Whether to draw progress: not quiet, a sized input file, on a terminal not the output.
fn show_progress(settings: &Settings, size: Option<u64>) -> bool {
    !settings.quiet
        && size.is_some()
        && io::stderr().is_terminal()
        && !(settings.output == "-" && io::stdout().is_terminal())
}

/// The input's and the output's names for messages.
struct Names<'a> {
    input: &'a str,
    output: &'a str,
}

/// Ends the replay: the summary when it and the flush succeeded, else the error to report
/// (nothing when the output's reader went away).
fn conclude(
    settings: &Settings,
    names: Names<'_>,
    monitored: bool,
    result: Result<Summary, Stop>,
    flushed: io::Result<()>,
) -> Result<(), Failure> {
    let broken = |e: &io::Error| e.kind() == io::ErrorKind::BrokenPipe;
    let signalled = matches!(result, Err(Stop::Signal(..)));
    if !signalled
        && (matches!(&result, Err(Stop::Write(e, _)) if broken(e))
            || flushed.as_ref().is_err_and(broken))
    {
        return Err(Failure::ClosedPipe);
    }
    let writing = |e| Failure::writing(names.output, e);
    match (result, flushed) {
        (Ok(summary), Ok(())) => {
            if !settings.quiet {
                to_stderr(&summary.render(names.input, monitored));
            }
            Ok(())
        }
        (Ok(summary), Err(e)) => Err(writing(e).written(Written::MayHoldFewer {
            rows: summary.rows,
            before: false,
        })),
        (Err(Stop::Write(e, rows)), _) => {
            Err(writing(e).written(Written::MayHoldFewer { rows, before: true }))
        }
        (Err(Stop::Input(failure, rows)), Ok(())) => Err(failure.written(Written::Rows(rows))),
        (Err(Stop::Input(failure, rows)), Err(e)) => Err(writing(e).written(Written::Stopped {
            rows,
            on: Box::new(failure),
        })),
        (Err(Stop::Signal(signal, rows)), flushed) => Err(Failure::Interrupted(Interruption {
            signal,
            rows: Some(rows),
            output: names.output.to_owned(),
            write_error: flushed.err(),
        })),
    }
}

/// The output header: `t`, the `u` names, the `r` names, then (when monitored) `gpos_<r>`
/// and `gneg_<r>` per residual and `alarm`. Names that would repeat are an error.
pub(crate) fn output_columns(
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
            return Err(Failure::output(format!(
                "{path}: the output column `{c}` would appear twice (a signal name collides \
                 with `t`, `alarm` or a `gpos_`/`gneg_` column; rename the signal)"
            )));
        }
    }
    Ok(columns)
}
