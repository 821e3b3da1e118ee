//! `fdcontrol-replay`: replays CSV sensor streams through a saved fdcontrol controller.
//!
//! One job per module, all private; the public items are the entry [`main_with`] (shared by
//! the binary and the Python extension), the column replay [`replay_columns`] and its types
//! (the Python extension's `replay_columns`), the standard streams as given
//! ([`StdStreams`]), the stopping [`Signal`]s, [`survive_closed_pipes`], and the budgets [`MAX_RECORD`],
//! [`PRIMING_MAX`] and [`MAX_POLE_ORDER`]. The modules, each depending only on those listed
//! before it:
//!
//! - `settings`: what a replay is asked to do (the policy types; no clap),
//! - `numbers`: the parse and the text of numbers (the hot paths), `text`: names and
//!   numbers in messages; `interrupt`: SIGINT and SIGTERM, and `watch`:
//!   reads and writes a signal stops while they wait; `streams`:
//!   closed standard descriptors; `records`: CSV records; `output`: the replay CSV;
//!   `progress`: the progress bar; `summary`: the summary on stderr,
//! - `cells` (what can be wrong with a row), `error` (typed failures and exit statuses),
//!   `input` (sensor columns and rows),
//!   `sampling` (sample-time rules), `checks` (warnings about the controller),
//! - `source` (what rows are read from: the CSV or columns), `files` (opening the files;
//!   output safety), `priming` (the sample time and the runtime), `row_loop` (the rows),
//!   `replay` (the whole replay and how it ends),
//! - `args` (the command line, into `settings`), `entry` (the whole command), `columns` (the
//!   same replay of in-memory columns, [`replay_columns`], with the command line's options).
#![forbid(unsafe_code)]
#![deny(missing_docs, unreachable_pub)]
// Messages go through `text::to_stderr` (best effort); output through the checked writers.
#![deny(clippy::print_stderr, clippy::print_stdout)]

mod args;
mod cells;
mod checks;
mod columns;
mod entry;
mod error;
mod files;
mod input;
mod interrupt;
mod numbers;
mod output;
mod priming;
mod progress;
mod records;
mod replay;
mod row_loop;
mod sampling;
mod settings;
mod source;
mod streams;
mod summary;
mod text;
mod watch;

pub use checks::MAX_POLE_ORDER;
pub use columns::{
    BLOCK_ALARMS, BLOCK_ROWS, Batch, Batches, Block, ChannelReport, ColumnFailure, Outputs, Raised,
    Report, replay_columns,
};
pub use entry::main_with;
pub use interrupt::{Signal, survive_closed_pipes};
pub use records::MAX_RECORD;
pub use settings::PRIMING_MAX;
pub use streams::StdStreams;
