//! `fdcontrol-replay`: replays CSV sensor streams through a saved fdcontrol controller.
#![forbid(unsafe_code)]

use clap::Parser;

/// Replays CSV sensor streams through a saved fdcontrol controller.
#[derive(Debug, Parser)]
#[command(name = "fdcontrol-replay", version, about)]
struct Args {}

fn main() {
    let _args = Args::parse();
    eprintln!("error: fdcontrol-replay has no controller input yet");
    std::process::exit(2);
}
