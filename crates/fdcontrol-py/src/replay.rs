//! `fdcontrol replay`: the replay of `fdcontrol-replay` (the `fdcontrol-cli` library) run
//! inside Python, with the same options, messages, output and exit statuses.

use fdcontrol_cli::StdStreams;
use pyo3::prelude::*;

/// Runs `fdcontrol-replay` with the command line `argv` (the program name first) and
/// returns its exit status. Standard input, output and error are the process's descriptors
/// 0, 1 and 2 (flush Python's buffers first). The GIL is released while the replay runs;
/// SIGINT and SIGTERM stop it between two rows (status 130, 143), every replayed row
/// flushed. `closed` says which of the three streams Python found closed at start-up
/// (`sys.__stdin__ is None`, ...), which the descriptors alone may no longer show.
#[pyfunction]
#[pyo3(signature = (argv, closed = (false, false, false)))]
pub fn replay_main(py: Python<'_>, argv: Vec<String>, closed: (bool, bool, bool)) -> u8 {
    let hint = StdStreams {
        stdin_closed: closed.0,
        stdout_closed: closed.1,
        stderr_closed: closed.2,
    };
    let code = py.detach(|| fdcontrol_cli::main_with(argv, StdStreams::probe().or(hint)));
    if code == fdcontrol_cli::Signal::Int.exit_code() {
        // Python's own SIGINT handler ran too (after the replay's) and left a
        // KeyboardInterrupt pending; the status already reports the interruption.
        let _ = py.check_signals();
    }
    code
}
