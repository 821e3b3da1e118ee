//! `fdcontrol-replay`: replays CSV sensor streams through a saved fdcontrol controller.
#![forbid(unsafe_code)]

use std::process::ExitCode;

use clap::Parser;
use fdcontrol_cli::args::Args;

fn main() -> ExitCode {
    let args = Args::parse();
    match fdcontrol_cli::replay::run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(failure) => {
            eprintln!("error: {failure}");
            ExitCode::from(failure.exit_code())
        }
    }
}
