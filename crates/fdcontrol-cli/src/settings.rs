//! What a replay is asked to do, apart from how it was asked: the files, the policies for
//! bad rows, irregular time steps and the discretisation, and the priming budget.
//!
//! A leaf: no command-line parsing here (`args` builds [`Settings`] from the command line),
//! so the replay and the sample-time rules never see clap.

use fdcontrol_core::Discretization;

/// Most data rows read to find the two readable times that give the sample time (under
/// `--on-bad-row skip` or `hold`, without `--dt`); they are held in memory until replayed.
pub const PRIMING_MAX: usize = 256;

/// Discretisation method of the continuous controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Method {
    /// Exact zero-order hold.
    Zoh,
    /// One classical Runge-Kutta step of the held-input ODE.
    Rk4,
}

impl From<Method> for Discretization {
    fn from(m: Method) -> Self {
        match m {
            Method::Zoh => Discretization::Zoh,
            Method::Rk4 => Discretization::Rk4,
        }
    }
}

/// Handling of time steps that deviate from the nominal sample time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Irregular {
    /// Stop with an error at the first deviating step.
    Error,
    /// Replay at the nominal sample time and count the deviating steps.
    Nominal,
}

/// Handling of rows with bad cells.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum BadRow {
    /// Stop with an error naming the line and column.
    Error,
    /// Drop the row.
    Skip,
    /// Hold the last good value of each bad cell's column.
    Hold,
}

/// Everything a replay (or a controller dump) is asked to do. `-` as a file name is the
/// standard input or output.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Settings {
    /// Controller file.
    pub(crate) controller: String,
    /// Sensor CSV.
    pub(crate) input: String,
    /// Replay CSV.
    pub(crate) output: String,
    /// `(measurement, column)`: read the measurement from that column.
    pub(crate) map: Vec<(String, String)>,
    /// Name of the time column; `t`, else `time`, when `None`.
    pub(crate) time_column: Option<String>,
    /// Nominal sample time in seconds; the step between the first two rows when `None`.
    pub(crate) dt: Option<f64>,
    /// Discretisation of a continuous controller.
    pub(crate) method: Method,
    /// Largest accepted deviation of a time step from the nominal sample time, relative.
    pub(crate) time_tolerance: f64,
    /// What a deviating time step does.
    pub(crate) irregular: Irregular,
    /// What a bad row does.
    pub(crate) on_bad_row: BadRow,
    /// A last line without a terminator is an error even when it reads as complete.
    pub(crate) strict_eof: bool,
    /// No progress bar and no summary.
    pub(crate) quiet: bool,
    /// The recorded controls (one column per `u`) drive the observer, not its own `u`.
    pub(crate) open_loop: bool,
    /// Parse and format only: no controller, no CUSUM.
    pub(crate) passthrough: bool,
    /// Read and parse every row, replay none (a benchmark of reading alone).
    pub(crate) parse_only: bool,
    /// Write the parsed controller file here and stop (no replay).
    pub(crate) dump_controller: Option<String>,
}
