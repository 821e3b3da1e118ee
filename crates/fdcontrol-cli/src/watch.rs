//! Reads and writes that a signal can stop while they wait: an idle live stream on a pipe,
//! or a full output pipe, must not keep SIGINT or SIGTERM waiting.
//!
//! The handlers of [`crate::interrupt`] restart an interrupted `read` or `write` (they are
//! installed with `SA_RESTART`), so a call blocked on a pipe would sleep through a signal.
//! [`Watched`] therefore waits with `poll(2)` before each call, which a signal always
//! interrupts (it is never restarted), in slices of [`POLL_SLICE_MS`], and looks at the flag
//! each time:
//!
//! - a read gives up as soon as a signal was received and no input is ready;
//! - a write goes on after a signal while the output takes data (so the rows replayed are
//!   flushed), and gives up when the output has taken nothing for [`WRITE_GRACE_MS`] after it.
//!
//! Giving up is an I/O error ([`stopped`]); the replay, seeing the flag set, reports the
//! interruption it is. A descriptor that cannot be polled is read and written as
//! it is.

use std::io::{self, Read, Write};
use std::os::fd::{AsFd, OwnedFd};
use std::time::{Duration, Instant};

use rustix::event::{PollFd, PollFlags, Timespec, poll};

use crate::interrupt::{Signal, Watch};

/// Longest single wait, milliseconds: a signal that arrives just before a wait starts is
/// seen after at most this long.
pub(crate) const POLL_SLICE_MS: u64 = 100;

/// How long a write may make no progress after a signal before it is given up, milliseconds.
pub(crate) const WRITE_GRACE_MS: u64 = 1000;

/// A reader or writer whose waits a signal ends.
pub(crate) struct Watched<T> {
    inner: T,
    /// The descriptor to poll (a duplicate of the one `inner` uses); `None`: not polled.
    fd: Option<OwnedFd>,
    watch: Watch,
}

impl<T> Watched<T> {
    /// `inner`, polled on `fd` (the descriptor it reads or writes), stopped by `watch`.
    pub(crate) fn new(inner: T, fd: Option<OwnedFd>, watch: Watch) -> Self {
        Watched { inner, fd, watch }
    }
}

/// The error of a read or write given up because of `signal`.
pub(crate) fn stopped(signal: Signal) -> io::Error {
    io::Error::other(Stopped(signal))
}

/// A wait given up because of the signal.
#[derive(Debug)]
struct Stopped(Signal);

impl std::fmt::Display for Stopped {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "stopped by {} while waiting", self.0.name())
    }
}

impl std::error::Error for Stopped {}

/// Polls `fd` for `flags` for at most `ms` milliseconds: whether it is ready (or in a state
/// that the next call reports, such as a hang-up or an error). `Err` only when `fd` cannot be
/// polled at all; an interrupted poll is not ready.
fn ready(fd: &OwnedFd, flags: PollFlags, ms: u64) -> Result<bool, rustix::io::Errno> {
    let timeout = Timespec {
        tv_sec: 0,
        tv_nsec: i64::try_from(ms.min(999) * 1_000_000).unwrap_or(0),
    };
    let mut fds = [PollFd::new(fd, flags)];
    match poll(&mut fds, Some(&timeout)) {
        Ok(n) => Ok(n > 0),
        Err(rustix::io::Errno::INTR) => Ok(false),
        Err(e) => Err(e),
    }
}

impl<R: Read> Read for Watched<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        if let Some(fd) = &self.fd {
            loop {
                match ready(fd, PollFlags::IN, POLL_SLICE_MS) {
                    Ok(true) | Err(_) => break,
                    Ok(false) => {
                        if let Some(signal) = self.watch.signal() {
                            return Err(stopped(signal));
                        }
                    }
                }
            }
        }
        self.inner.read(buf)
    }
}

impl<W: Write> Write for Watched<W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        if let Some(fd) = &self.fd {
            let mut since_signal: Option<Instant> = None;
            loop {
                match ready(fd, PollFlags::OUT, POLL_SLICE_MS) {
                    Ok(true) | Err(_) => break,
                    Ok(false) => {
                        if let Some(signal) = self.watch.signal() {
                            let start = *since_signal.get_or_insert_with(Instant::now);
                            if start.elapsed() >= Duration::from_millis(WRITE_GRACE_MS) {
                                return Err(stopped(signal));
                            }
                        }
                    }
                }
            }
        }
        self.inner.write(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

/// A duplicate of the descriptor of `f`, to poll; `None` when it cannot be made.
pub(crate) fn poll_fd(f: &impl AsFd) -> Option<OwnedFd> {
    f.as_fd().try_clone_to_owned().ok()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::interrupt::Interrupt;

    /// Whether `e` is a read or write given up because of a signal.
    fn is_stopped(e: &io::Error) -> bool {
        e.get_ref().is_some_and(|inner| inner.is::<Stopped>())
    }

    #[test]
    fn a_stopped_wait_is_an_error_of_its_own_kind() {
        let e = stopped(Signal::Term);
        assert!(is_stopped(&e));
        assert!(e.to_string().contains("SIGTERM"), "{e}");
        assert!(!is_stopped(&io::Error::from(io::ErrorKind::Interrupted)));
    }

    #[test]
    fn a_read_of_an_idle_pipe_ends_on_the_flag() {
        let (reader, writer) = std::io::pipe().unwrap();
        let interrupt = Interrupt::default();
        let fd = poll_fd(&reader);
        let mut watched = Watched::new(reader, fd, interrupt.watch());
        let flag = interrupt.watch();
        let start = Instant::now();
        let setter = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(150));
            flag.set(Signal::Int);
        });
        let mut buf = [0u8; 16];
        let e = watched.read(&mut buf).unwrap_err();
        setter.join().unwrap();
        assert!(is_stopped(&e), "{e}");
        assert!(start.elapsed() < Duration::from_secs(5));
        drop(writer);
    }

    #[test]
    fn data_that_is_there_is_read_whatever_the_flag() {
        let (reader, mut writer) = std::io::pipe().unwrap();
        writer.write_all(b"abc").unwrap();
        let interrupt = Interrupt::default();
        interrupt.watch().set(Signal::Term);
        let fd = poll_fd(&reader);
        let mut watched = Watched::new(reader, fd, interrupt.watch());
        let mut buf = [0u8; 16];
        assert_eq!(watched.read(&mut buf).unwrap(), 3);
    }
}
