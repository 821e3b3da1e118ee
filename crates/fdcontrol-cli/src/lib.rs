//! `fdcontrol-replay`: replays CSV sensor streams through a saved fdcontrol controller.
//!
//! One job per module: [`args`] (command line), [`records`] (CSV records), [`input`] (sensor columns and cells), [`sampling`]
//! (sample-time rules), [`checks`] (warnings about the controller), [`replay`] (the loop),
//! [`output`] (replay CSV), [`summary`] (stderr summary), [`progress`] (progress bar),
//! [`error`] (failures and exit statuses), [`text`] (names and numbers in messages).
#![forbid(unsafe_code)]

pub mod args;
pub mod checks;
pub mod error;
pub mod input;
pub mod output;
pub mod progress;
pub mod records;
pub mod replay;
pub mod sampling;
pub mod summary;
pub mod text;
