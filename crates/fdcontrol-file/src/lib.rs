//! fdcontrol-file: the controller file, format versions 1 and 2 (`docs/controller-format.md`).
//!
//! The file carries one observer-controller of eq. (4) from the design side to a runtime, in
//! its continuous form (time in seconds), a discretised form (with its sample time `dt` in
//! seconds and method), or both; or (version 2) a discrete controller scheduled on a measured
//! parameter, one discrete form per breakpoint ([`Schedule`]); the names and units of `y`, `u` and `r`; CUSUM settings per
//! residual; and free-form provenance. Numbers are parsed correctly rounded and written in
//! the shortest form that reads back to the same double, so a file round-trips bit-exactly.
//!
//! One job per module (all private, their public items listed below): `model` (the validated
//! data types and the checks that span them), `signals` ([`Signals`] and the signal-name
//! rule), `origin` ([`DiscreteOrigin`]: how a discrete form was obtained), `raw` (serde structs of the exact JSON, unknown
//! and repeated keys rejected), `schedule` ([`Schedule`]: the scheduled form and its checks),
//! `read` ([`parse`]: the text into the model), `write`
//! ([`ControllerFile::to_text`]: the model into the text Python's writer writes), `error`
//! ([`FileError`]). No I/O: text in, text out.
#![forbid(unsafe_code)]
#![deny(missing_docs)]

mod error;
mod model;
mod origin;
mod raw;
mod read;
mod schedule;
mod signals;
mod write;

pub use error::FileError;
pub use model::{
    ControllerFile, CusumSettings, DiscreteForm, MAX_PROVENANCE_DEPTH, Provenance, RuntimeSource,
    continuous_form,
};
pub use origin::{DISCRETE_DESIGN, DiscreteOrigin};
pub use read::{
    check_format, check_scheduled, check_version, matrix_from_rows, parse, parse_bytes,
};
pub use schedule::Schedule;
pub use signals::{Signal, Signals, signal_name_problem};

/// Value of the top-level `format` key.
pub const FORMAT: &str = "fdcontrol-controller";
/// The format version of a file without a schedule (and of every file before schedules).
pub const VERSION: u64 = 1;
/// The format version of a file with a `schedule` ([`ControllerFile::version`]: a writer
/// writes the lowest version that holds the file, so files without one stay version 1).
pub const SCHEDULE_VERSION: u64 = 2;
/// The format versions this crate reads.
pub const SUPPORTED_VERSIONS: [u64; 2] = [VERSION, SCHEDULE_VERSION];
/// Largest controller file read, bytes (64 MiB). Paper-sized files are a few kB; a file with
/// 16,000 measurements is under 1 MB.
pub const MAX_FILE_BYTES: usize = 64 << 20;
/// Relative tolerance within which a requested sample time matches the file's discrete `dt`
/// (see [`ControllerFile::runtime`]).
pub const DT_MATCH_RTOL: f64 = 1e-9;

#[cfg(test)]
mod tests;
