//! The two ways a replay fails, and their exit statuses.

use std::fmt;

/// A failed replay: the message (printed after `error: `, one line) and its kind.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Failure {
    /// The content of the CSV or of the controller file, or an argument, is unusable:
    /// exit status 2.
    BadInput(String),
    /// Reading or writing failed (missing file, full disk, closed pipe): exit status 1.
    Io(String),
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

    /// Exit status: 2 for bad input, 1 for an I/O failure.
    pub fn exit_code(&self) -> u8 {
        match self {
            Failure::BadInput(_) => 2,
            Failure::Io(_) => 1,
        }
    }

    /// The same failure with `suffix` appended to its message.
    pub fn with_suffix(self, suffix: &str) -> Self {
        match self {
            Failure::BadInput(m) => Failure::BadInput(m + suffix),
            Failure::Io(m) => Failure::Io(m + suffix),
        }
    }
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Failure::BadInput(m) | Failure::Io(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for Failure {}
