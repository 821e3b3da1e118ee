//! `fdcontrol-replay`: replays CSV sensor streams through a saved fdcontrol controller.
//!
//! The binary starts without the Rust runtime's set-up (`no_main`): that set-up opens
//! `/dev/null` on a closed standard descriptor, which would make `fdcontrol-replay ... >&-`
//! write into nothing and succeed. Here the library looks at the descriptors as the caller
//! left them ([`fdcontrol_cli::StdStreams::probe`]) and refuses a closed output; it also
//! makes a closed pipe an `EPIPE` error rather than a SIGPIPE death, which the runtime's
//! set-up did. The arguments are read as usual (`std::env::args_os`, which glibc provides
//! without that set-up).
#![no_main]
#![deny(unsafe_code)]

use std::ffi::c_int;

/// The C entry point. `argc` and `argv` are not read (`std::env::args_os` has them).
// SAFETY: `main` is the one symbol of that name in the program (`no_main` leaves it to
// us); it takes the C arguments and reads none of them.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
extern "C" fn main(_argc: c_int, _argv: *const *const std::ffi::c_char) -> c_int {
    let streams = fdcontrol_cli::StdStreams::probe();
    fdcontrol_cli::survive_closed_pipes();
    c_int::from(fdcontrol_cli::main_with(std::env::args_os(), streams))
}
