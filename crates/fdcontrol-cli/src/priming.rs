//! Priming the replay: the rows that give the sample time are read before the output is
//! opened, then the runtime is built at that sample time and its warnings are printed.
//!
//! The sample time is the step between the first two rows whose times are readable, divided
//! by the number of rows from one to the other (or `--dt`). Under `--on-bad-row error` a bad
//! row among them is the error; under skip and hold at most [`PRIMING_MAX`] rows are read
//! and held in memory.

use fdcontrol_core::{
    Cusum, DiscreteController, OpenLoopController, ScheduledController, ScheduledOpenLoopController,
};
use fdcontrol_file::{ControllerFile, RuntimeSource, Schedule};

use crate::checks;
use crate::error::Failure;
use crate::input::Row;
use crate::settings::{BadRow, PRIMING_MAX, Settings};
use crate::source::Source;
use crate::summary::{ParameterLog, Summary};
use crate::text::{self, num};

/// The controller a replay steps: the file's discrete runtime, or its schedule (stepped at
/// the parameter read from the row's one extra column).
#[derive(Debug)]
pub(crate) enum Runtime {
    /// An unscheduled controller.
    Plain(DiscreteController),
    /// A controller scheduled on a measured parameter.
    Scheduled(ScheduledController),
    /// An unscheduled controller run open loop: the recorded controls, the row's extra
    /// columns, drive its observer.
    OpenLoop(OpenLoopController),
    /// A scheduled controller run open loop: the row's first extra column is the parameter,
    /// the others the recorded controls.
    ScheduledOpenLoop(ScheduledOpenLoopController),
}

/// What is known before the output is opened: the rows read so far, in order, and (when
/// there is a data row) the sample time and the runtime.
pub(crate) struct Start {
    /// Rows read, not yet replayed.
    pub(crate) pending: Vec<Row>,
    /// Sample time, runtime and CUSUMs; `None` when the input has no data rows.
    pub(crate) run: Option<(f64, Option<Runtime>, Vec<Cusum>)>,
}

/// Reads the rows that give the sample time (one row with `--dt`), then builds the runtime
/// at that sample time and gives its warnings to `warn`.
pub(crate) fn prime<S: Source>(
    settings: &Settings,
    file: &ControllerFile,
    controller_name: &str,
    sensors: &mut S,
    summary: &mut Summary,
    warn: &mut dyn FnMut(String),
) -> Result<Start, Failure> {
    let mut pending = Vec::new();
    let dt = match settings.dt {
        Some(dt) => {
            let mut row = Row::default();
            if sensors.read(&mut row)? {
                pending.push(row);
            }
            (!pending.is_empty()).then_some(dt)
        }
        None => sample_time(settings.on_bad_row, sensors, &mut pending)?,
    };
    let Some(dt) = dt else {
        summary.controller = "none (no data rows)".to_owned();
        return Ok(Start { pending, run: None });
    };
    summary.dt = Some(dt);
    if settings.passthrough {
        summary.controller = "none (--passthrough: parse and format only)".to_owned();
        return Ok(Start {
            pending,
            run: Some((dt, None, Vec::new())),
        });
    }
    let cusums = file
        .cusums()
        .map_err(|e| Failure::controller(controller_name, e))?;
    if let Some(schedule) = file.schedule() {
        let runtime = schedule
            .runtime(dt)
            .map_err(|e| Failure::controller(controller_name, e))?;
        summary.controller = describe_schedule(schedule);
        let b = runtime.breakpoints();
        summary.parameter = Some(ParameterLog::new(
            &text::name(schedule.parameter()),
            &text::name(schedule.unit()),
            &text::name(schedule.signal()),
            (b[0], b[b.len() - 1]),
        ));
        for w in checks::schedule_warnings(schedule, settings.open_loop) {
            warn(w);
        }
        let runtime = if settings.open_loop {
            summary.controller.push_str(&open_loop_note(file));
            Runtime::ScheduledOpenLoop(
                ScheduledOpenLoopController::new(&runtime)
                    .map_err(|e| Failure::numeric(format!("{controller_name}: {e}")))?,
            )
        } else {
            Runtime::Scheduled(runtime)
        };
        return Ok(Start {
            pending,
            run: Some((dt, Some(runtime), cusums)),
        });
    }
    let (runtime, source) = file
        .runtime(dt, settings.method.into())
        .map_err(|e| Failure::controller(controller_name, e))?;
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
    for w in checks::warnings(file, &runtime, dt, settings.open_loop) {
        warn(w);
    }
    let runtime = if settings.open_loop {
        summary.controller.push_str(&open_loop_note(file));
        Runtime::OpenLoop(
            OpenLoopController::new(&runtime)
                .map_err(|e| Failure::numeric(format!("{controller_name}: {e}")))?,
        )
    } else {
        Runtime::Plain(runtime)
    };
    Ok(Start {
        pending,
        run: Some((dt, Some(runtime), cusums)),
    })
}

/// What the summary adds to the controller's description under `--open-loop`.
fn open_loop_note(file: &ControllerFile) -> String {
    format!(
        ", open loop (the observer driven by the recorded {})",
        controls(file)
    )
}

/// The file's controls as the summary names them: `u1, u2`.
fn controls(file: &ControllerFile) -> String {
    let names: Vec<String> = file
        .signals()
        .u
        .iter()
        .map(|s| text::name(&s.name))
        .collect();
    names.join(", ")
}

/// The summary's name of a scheduled runtime: `the file's schedule on load (column
/// load_measured, 3 breakpoints 0 .. 0.4, discrete-design, dt = 0.001 s)`.
fn describe_schedule(schedule: &Schedule) -> String {
    let b = schedule.controller().breakpoints();
    let unit = match schedule.unit() {
        "" => String::new(),
        unit => format!(" {unit}"),
    };
    let range = match b {
        [only] => format!("1 breakpoint {}{unit}", num(*only)),
        [first, .., last] => format!(
            "{} breakpoints {} .. {}{unit}",
            b.len(),
            num(*first),
            num(*last)
        ),
        [] => "no breakpoints".to_owned(),
    };
    format!(
        "the file's schedule on {} (column {}, {range}, {}, dt = {} s)",
        text::name(schedule.parameter()),
        text::name(schedule.signal()),
        schedule.method().name(),
        num(schedule.dt())
    )
}

/// The sample time from the file: the step between the first two rows whose times are
/// readable, divided by the number of rows from one to the other (1 when they are
/// consecutive). Reads the rows up to the second of them into `pending`; `None` when the
/// input has no data rows.
///
/// Under `--on-bad-row error`, a bad row among them is the error. Under skip and hold, at
/// most [`PRIMING_MAX`] rows are read.
fn sample_time<S: Source>(
    policy: BadRow,
    sensors: &mut S,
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
fn read_two_times<S: Source>(
    policy: BadRow,
    sensors: &mut S,
    pending: &mut Vec<Row>,
) -> Result<Vec<usize>, Failure> {
    let mut readable: Vec<usize> = Vec::with_capacity(2);
    while readable.len() < 2 {
        if pending.len() == PRIMING_MAX {
            return Err(Failure::csv(format!(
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
            return Err(sensors.failure(row.line, p, false));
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
        _ if pending.len() == 1 => Err(Failure::csv(format!(
            "{name}: only one data row, so the sample time cannot be taken from the file; \
             give --dt"
        ))),
        _ => Err(Failure::csv(format!(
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
        return Err(Failure::csv(format!(
            "{name} line {}: the time does not increase: {at}",
            second.line
        )));
    }
    if !step.is_finite() {
        return Err(Failure::csv(format!(
            "{name} line {}: the time step overflows a double: {at}",
            second.line
        )));
    }
    let dt = step / rows as f64;
    if dt > 0.0 {
        Ok(dt)
    } else {
        Err(Failure::csv(format!(
            "{name} line {}: the sample time {} s / {} rows is too small for a double; give \
             --dt",
            second.line,
            num(step),
            rows
        )))
    }
}
