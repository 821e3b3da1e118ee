//! `fdcontrol-replay`: replays CSV sensor streams through a saved fdcontrol controller.
#![forbid(unsafe_code)]

use std::process::ExitCode;

use clap::Parser;
use fdcontrol_cli::{Args, one_line, one_line_error};

fn main() -> ExitCode {
    let args = match Args::try_parse() {
        Ok(args) => args,
        Err(e) if !e.use_stderr() => {
            // --help and --version: printed as clap prints them, exit status 0.
            let _ = e.print();
            return ExitCode::from(u8::try_from(e.exit_code()).unwrap_or(0));
        }
        Err(e) => {
            eprintln!("error: {}", one_line(&one_line_error(&e)));
            return ExitCode::from(2);
        }
    };
    match fdcontrol_cli::run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(failure) => {
            eprintln!("error: {}", one_line(&failure.to_string()));
            ExitCode::from(failure.exit_code())
        }
    }
}
