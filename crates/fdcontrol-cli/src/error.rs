//! The ways a replay ends early, typed, with their exit statuses and their one-line messages.
//!
//! A [`Failure`] keeps what went wrong as values: the kind (bad input, I/O, a signal, a
//! closed pipe), the system's [`io::Error`] or the controller file's [`FileError`] as its
//! source, the row problem of a bad row, and what had been written ([`Written`]) when it
//! happened. The message printed after `error: ` is its [`Display`](fmt::Display).

use std::fmt;
use std::io;

use fdcontrol_file::FileError;

use crate::cells::RowProblem;
use crate::interrupt::Signal;

/// A failed replay.
#[derive(Debug)]
pub(crate) enum Failure {
    /// The content of the CSV or of the controller file, or an argument, is unusable:
    /// exit status 2.
    BadInput(BadInput, Written),
    /// Reading or writing failed (a missing file, a full disk, a closed standard output):
    /// exit status 1.
    Io(IoFailure, Written),
    /// SIGINT or SIGTERM stopped the replay: exit status 128 + the signal's number (130, 143).
    Interrupted(Interruption),
    /// The reader of the output went away (`EPIPE`, as in `fdcontrol-replay ... | head`):
    /// not an error, exit status 0 without a message, as `grep` does.
    ClosedPipe,
}

/// What is unusable in the input.
#[derive(Debug)]
pub(crate) enum BadInput {
    /// The command line asks for something impossible (both files on stdin, a `--map` of
    /// no measurement).
    Arguments(String),
    /// The controller file `name`: not a valid controller file, or unusable at the data's
    /// sample time.
    Controller {
        /// The file's name in messages.
        name: String,
        /// What is wrong.
        error: FileError,
    },
    /// A data row of the sensor CSV has a bad cell or field count, or is malformed, where
    /// that stops the replay.
    Row {
        /// Where: file and line, and the column of a bad cell (`in.csv line 7, column `y2`
        /// (3)`).
        place: String,
        /// The problem.
        problem: RowProblem,
        /// The row is the last line and has no line terminator (the input looks cut off).
        cut_off: bool,
    },
    /// The sensor CSV otherwise (its header, its sample time, a time step, a record too
    /// long, a last line without a terminator under `--strict-eof`); the message names
    /// file and line.
    Csv(String),
    /// The replay went out of the range of a double at a row (a diverging controller, an
    /// overflowing CUSUM statistic); the message names file and line.
    Numeric(String),
    /// The output would overwrite an input file or repeat a column.
    Output(String),
}

/// A failed read or write.
#[derive(Debug)]
pub(crate) struct IoFailure {
    /// What was being done, naming the file: `reading in.csv`, `cannot create out.csv`.
    pub(crate) action: String,
    /// Why it failed.
    pub(crate) cause: IoCause,
}

/// Why a read or write failed.
#[derive(Debug)]
pub(crate) enum IoCause {
    /// The system's error.
    System(io::Error),
    /// A standard stream was closed when the process started (no system error: the
    /// descriptor was filled with `/dev/null`); the text says which and what to do.
    Closed(&'static str),
}

/// What had been written to the output when the replay failed.
#[derive(Debug)]
pub(crate) enum Written {
    /// Not said: the failure came before the output mattered (arguments, the controller
    /// file, the dump).
    Unsaid,
    /// Nothing: the output was not created.
    Nothing,
    /// These many rows, each whole and flushed.
    Rows(u64),
    /// A write failed after `rows` replayed rows (`before: true`: before the write of the
    /// next one); the output may hold fewer.
    MayHoldFewer {
        /// Rows replayed.
        rows: u64,
        /// The failing write was that of a further row, not the final flush.
        before: bool,
    },
    /// The replay had stopped on `on` after `rows` rows, and then the final write failed.
    Stopped {
        /// Rows replayed.
        rows: u64,
        /// Why the replay had stopped.
        on: Box<Failure>,
    },
}

/// A replay stopped by a signal.
#[derive(Debug)]
pub(crate) struct Interruption {
    /// The signal.
    pub(crate) signal: Signal,
    /// Rows replayed; `None` when the signal came before the output was created.
    pub(crate) rows: Option<u64>,
    /// The output's name in messages.
    pub(crate) output: String,
    /// The final write of the rows replayed failed (or was given up: the output did not
    /// take them after the signal).
    pub(crate) write_error: Option<io::Error>,
}

impl Failure {
    /// The command line is impossible.
    pub(crate) fn arguments(message: impl Into<String>) -> Self {
        Failure::BadInput(BadInput::Arguments(message.into()), Written::Unsaid)
    }

    /// The sensor CSV is unusable (`message` names file and line).
    pub(crate) fn csv(message: impl Into<String>) -> Self {
        Failure::BadInput(BadInput::Csv(message.into()), Written::Unsaid)
    }

    /// A value overflowed at a row (`message` names file and line).
    pub(crate) fn numeric(message: impl Into<String>) -> Self {
        Failure::BadInput(BadInput::Numeric(message.into()), Written::Unsaid)
    }

    /// The output would be unsafe.
    pub(crate) fn output(message: impl Into<String>) -> Self {
        Failure::BadInput(BadInput::Output(message.into()), Written::Unsaid)
    }

    /// The controller file `name` is unusable.
    pub(crate) fn controller(name: &str, error: FileError) -> Self {
        let name = name.to_owned();
        Failure::BadInput(BadInput::Controller { name, error }, Written::Unsaid)
    }

    /// I/O failure: `action` (e.g. `"reading data.csv"`) and the system's error.
    pub(crate) fn io(action: impl Into<String>, e: io::Error) -> Self {
        let action = action.into();
        let cause = IoCause::System(e);
        Failure::Io(IoFailure { action, cause }, Written::Unsaid)
    }

    /// I/O failure on a standard stream closed at start: `action` and what to do.
    pub(crate) fn closed(action: impl Into<String>, why: &'static str) -> Self {
        let action = action.into();
        let cause = IoCause::Closed(why);
        Failure::Io(IoFailure { action, cause }, Written::Unsaid)
    }

    /// A failed write of the output `name`: [`Failure::ClosedPipe`] when its reader went
    /// away (`EPIPE`), else an I/O failure.
    pub(crate) fn writing(name: &str, e: io::Error) -> Self {
        if e.kind() == io::ErrorKind::BrokenPipe {
            Failure::ClosedPipe
        } else {
            Failure::io(format!("writing {name}"), e)
        }
    }

    /// The same failure, saying that `written` was written when it happened (bad input and
    /// I/O failures; the others say it themselves).
    pub(crate) fn written(self, written: Written) -> Self {
        match self {
            Failure::BadInput(what, _) => Failure::BadInput(what, written),
            Failure::Io(what, _) => Failure::Io(what, written),
            other => other,
        }
    }

    /// Exit status: 2 for bad input, 1 for an I/O failure, 128 + the signal's number for an
    /// interruption, 0 for a closed pipe.
    pub(crate) fn exit_code(&self) -> u8 {
        match self {
            Failure::BadInput(..) => 2,
            Failure::Io(..) => 1,
            Failure::Interrupted(i) => i.signal.exit_code(),
            Failure::ClosedPipe => 0,
        }
    }
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Failure::BadInput(what, written) => write!(f, "{what}{written}"),
            Failure::Io(what, written) => write!(f, "{what}{written}"),
            Failure::Interrupted(i) => i.fmt(f),
            Failure::ClosedPipe => f.write_str("the output's reader closed the pipe"),
        }
    }
}

impl fmt::Display for BadInput {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BadInput::Arguments(m) | BadInput::Csv(m) | BadInput::Numeric(m) => f.write_str(m),
            BadInput::Output(m) => f.write_str(m),
            BadInput::Controller { name, error } => write!(f, "{name}: {error}"),
            BadInput::Row {
                place,
                problem,
                cut_off,
            } => {
                write!(f, "{place}: {problem}")?;
                if *cut_off {
                    f.write_str(
                        " (the last line has no line terminator: the input looks cut off)",
                    )?;
                }
                Ok(())
            }
        }
    }
}

impl fmt::Display for IoFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.cause {
            IoCause::System(e) => write!(f, "{}: {e}", self.action),
            IoCause::Closed(why) => write!(f, "{}: {why}", self.action),
        }
    }
}

impl fmt::Display for Written {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Written::Unsaid => Ok(()),
            Written::Nothing => f.write_str(" [no output written]"),
            Written::Rows(rows) => write!(f, " [rows written before it: {rows}]"),
            Written::MayHoldFewer { rows, before } => {
                let before = if *before { " before it" } else { "" };
                write!(
                    f,
                    " [rows replayed{before}: {rows}; the output may hold fewer]"
                )
            }
            Written::Stopped { rows, on } => write!(
                f,
                " [the output may be incomplete; the replay had stopped after {rows} rows on: \
                 {on}]"
            ),
        }
    }
}

impl fmt::Display for Interruption {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let signal = self.signal.name();
        match (self.rows, &self.write_error) {
            (None, _) => write!(
                f,
                "interrupted by {signal} before the first row was replayed [no output written]"
            ),
            (Some(rows), None) => write!(
                f,
                "interrupted by {signal}: {rows} rows replayed, every one of them written to {}",
                self.output
            ),
            (Some(rows), Some(e)) => write!(
                f,
                "interrupted by {signal}: {rows} rows replayed; writing {} failed ({e}), so the \
                 output may hold fewer",
                self.output
            ),
        }
    }
}

impl std::error::Error for Failure {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Failure::BadInput(BadInput::Controller { error, .. }, _) => Some(error),
            Failure::Io(
                IoFailure {
                    cause: IoCause::System(e),
                    ..
                },
                _,
            ) => Some(e),
            Failure::Interrupted(Interruption {
                write_error: Some(e),
                ..
            }) => Some(e),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statuses_and_messages_follow_the_kind() {
        let bad = Failure::csv("in.csv line 3: x").written(Written::Rows(2));
        assert_eq!(bad.exit_code(), 2);
        assert_eq!(
            bad.to_string(),
            "in.csv line 3: x [rows written before it: 2]"
        );
        let e = io::Error::from(io::ErrorKind::StorageFull);
        let io = Failure::writing("out.csv", e).written(Written::MayHoldFewer {
            rows: 5,
            before: true,
        });
        assert_eq!(io.exit_code(), 1);
        assert!(io.to_string().starts_with("writing out.csv: "), "{io}");
        assert!(
            io.to_string()
                .ends_with("[rows replayed before it: 5; the output may hold fewer]")
        );
        assert!(std::error::Error::source(&io).is_some());
        let pipe = Failure::writing("x", io::Error::from(io::ErrorKind::BrokenPipe));
        assert!(matches!(pipe, Failure::ClosedPipe));
        assert_eq!(pipe.exit_code(), 0);
        let stopped = Failure::Interrupted(Interruption {
            signal: Signal::Term,
            rows: Some(7),
            output: "o.csv".to_owned(),
            write_error: None,
        });
        assert_eq!(stopped.exit_code(), 143);
        assert_eq!(
            stopped.to_string(),
            "interrupted by SIGTERM: 7 rows replayed, every one of them written to o.csv"
        );
    }
}
