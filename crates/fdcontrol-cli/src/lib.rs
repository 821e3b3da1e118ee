//! `fdcontrol-replay`: replays CSV sensor streams through a saved fdcontrol controller.
//!
//! One job per module (all private, their public items listed below): `args` (command
//! line), `records` (CSV records), `input` (sensor columns and cells), `sampling`
//! (sample-time rules), `checks` (warnings about the controller), `replay` (the loop),
//! `output` (replay CSV), `summary` (stderr summary), `progress` (progress bar), `error`
//! (failures and exit statuses), `text` (names and numbers in messages), `interrupt`
//! (SIGINT and SIGTERM), `streams` (closed standard descriptors), `entry` (the whole
//! command: [`main_with`], shared by the binary and the Python extension).
#![forbid(unsafe_code)]
#![deny(missing_docs)]

mod args;
mod checks;
mod entry;
mod error;
mod input;
mod interrupt;
mod output;
mod progress;
mod records;
mod replay;
mod sampling;
mod streams;
mod summary;
mod text;

pub use args::{Args, BadRow, Irregular, Method, one_line_error};
pub use entry::main_with;
pub use error::Failure;
pub use input::{Row, SensorReader};
pub use interrupt::{Interrupt, Signal, survive_closed_pipes};
pub use records::{MAX_RECORD, Next, Records};
pub use replay::{PRIMING_MAX, Session, run};
pub use streams::StdStreams;
pub use text::one_line;
