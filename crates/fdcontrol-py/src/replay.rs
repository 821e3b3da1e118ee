//! `fdcontrol replay`: the replay of `fdcontrol-replay` (the `fdcontrol-cli` library) run
//! inside Python, with the same options, messages, output and exit statuses.

use std::ffi::OsString;

use fdcontrol_cli::StdStreams;
use pyo3::prelude::*;

/// Runs `fdcontrol-replay` with the command line `argv` (the program name first) and
/// returns its exit status. Standard input, output and error are the process's descriptors
/// 0, 1 and 2 (flush Python's buffers first). The GIL is released while the replay runs;
/// SIGINT and SIGTERM stop it between two rows (status 130, 143), every replayed row
/// flushed. `closed` says which of the three streams Python found closed at start-up
/// (`sys.__stdin__ is None`, ...), which the descriptors alone may no longer show. The
/// arguments are `str`; a name that is not UTF-8 arrives surrogate-escaped, as `sys.argv`
/// has it, and goes back to its bytes (the replay then refuses it as the binary does).
#[pyfunction]
#[pyo3(signature = (argv, closed = (false, false, false)))]
pub fn replay_main(py: Python<'_>, argv: Vec<OsString>, closed: (bool, bool, bool)) -> u8 {
    let hint = StdStreams {
        stdin_closed: closed.0,
        stdout_closed: closed.1,
        stderr_closed: closed.2,
    };
    let code = py.detach(|| fdcontrol_cli::main_with(argv, StdStreams::probe().or(hint)));
    // A SIGINT during the replay also ran Python's own handler (after the replay's), which
    // left a KeyboardInterrupt pending: the status already reports the interruption (or the
    // failure that came first), so it is consumed here rather than raised as a traceback.
    let _ = py.check_signals();
    code
}
