//! The whole command: the command line in, messages on stderr, the exit status out. Shared
//! by the `fdcontrol-replay` binary and `fdcontrol replay` (the Python extension), so both
//! behave alike byte for byte.

use std::ffi::OsString;
use std::io::Write;

use clap::Parser;

use crate::args::{Args, one_line_error};
use crate::error::Failure;
use crate::interrupt::Interrupt;
use crate::replay::{Session, run};
use crate::settings::Settings;
use crate::streams::StdStreams;
use crate::text::{one_line, to_stderr};

/// Runs `fdcontrol-replay` with the command line `argv` (the program name first), the
/// standard streams as `streams` describes them, and SIGINT and SIGTERM stopping the replay
/// while it runs. Returns the exit status: 0 success (also `--help`, `--version` and a closed
/// pipe), 1 I/O failure, 2 bad input or arguments, 130 or 143 on SIGINT or SIGTERM.
pub fn main_with<I, T>(argv: I, streams: StdStreams) -> u8
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let args = match Args::try_parse_from(argv) {
        Ok(args) => args,
        Err(e) if !e.use_stderr() => {
            // --help and --version: printed as clap prints them, exit status 0.
            let _ = e.print();
            let _ = std::io::stdout().flush();
            return u8::try_from(e.exit_code()).unwrap_or(0);
        }
        Err(e) => {
            to_stderr(&format!("error: {}\n", one_line(&one_line_error(&e))));
            return 2;
        }
    };
    let session = Session {
        interrupt: Interrupt::register(),
        streams,
    };
    match run(&Settings::from(args), &session) {
        Ok(()) | Err(Failure::ClosedPipe) => 0,
        Err(failure) => {
            to_stderr(&format!("error: {}\n", one_line(&failure.to_string())));
            failure.exit_code()
        }
    }
}
