//! The ways a replay ends early, and their exit statuses.

use std::fmt;

use crate::interrupt::Signal;

/// A failed replay: the message (printed after `error: `, one line) and its kind.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Failure {
    /// The content of the CSV or of the controller file, or an argument, is unusable:
    /// exit status 2.
    BadInput(String),
    /// Reading or writing failed (missing file, full disk, closed standard output):
    /// exit status 1.
    Io(String),
    /// SIGINT or SIGTERM stopped the replay between two rows, every replayed row written:
    /// exit status 128 + the signal's number (130, 143).
    Interrupted {
        /// The signal.
        signal: Signal,
        /// What was replayed and written.
        message: String,
    },
    /// The reader of the output went away (`EPIPE`, as in `fdcontrol-replay ... | head`):
    /// not an error, exit status 0 without a message, as `grep` does.
    ClosedPipe,
}

impl Failure {
    /// Bad-input failure with `message`.
    pub fn bad(message: impl Into<String>) -> Self {
        Failure::BadInput(message.into())
    }

    /// I/O failure: `what` (e.g. `"reading data.csv"`) and the system's error.
    pub fn io(what: &str, e: &std::io::Error) -> Self {
        Failure::Io(format!("{what}: {e}"))
    }

    /// A failed write of the output `name`: [`Failure::ClosedPipe`] when its reader went
    /// away (`EPIPE`), else an I/O failure.
    pub fn writing(name: &str, e: &std::io::Error) -> Self {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            Failure::ClosedPipe
        } else {
            Failure::io(&format!("writing {name}"), e)
        }
    }

    /// Exit status: 2 for bad input, 1 for an I/O failure, 128 + the signal's number for an
    /// interruption, 0 for a closed pipe.
    pub fn exit_code(&self) -> u8 {
        match self {
            Failure::BadInput(_) => 2,
            Failure::Io(_) => 1,
            Failure::Interrupted { signal, .. } => signal.exit_code(),
            Failure::ClosedPipe => 0,
        }
    }

    /// The same failure with `suffix` appended to its message.
    pub fn with_suffix(self, suffix: &str) -> Self {
        match self {
            Failure::BadInput(m) => Failure::BadInput(m + suffix),
            Failure::Io(m) => Failure::Io(m + suffix),
            Failure::Interrupted { signal, message } => Failure::Interrupted {
                signal,
                message: message + suffix,
            },
            Failure::ClosedPipe => Failure::ClosedPipe,
        }
    }
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Failure::BadInput(m) | Failure::Io(m) => f.write_str(m),
            Failure::Interrupted { message, .. } => f.write_str(message),
            Failure::ClosedPipe => f.write_str("the output's reader closed the pipe"),
        }
    }
}

impl std::error::Error for Failure {}
