//! The standard streams as the process was given them. A descriptor among 0, 1 and 2 that
//! was closed (`>&-`) is recorded as closed and `/dev/null` is opened on it, so that no
//! file the replay opens later takes its number; the replay then refuses to read or write a
//! closed stream instead of succeeding silently.

/// Which standard streams were closed when the process started.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StdStreams {
    /// Descriptor 0 was closed.
    pub stdin_closed: bool,
    /// Descriptor 1 was closed.
    pub stdout_closed: bool,
    /// Descriptor 2 was closed.
    pub stderr_closed: bool,
}

impl StdStreams {
    /// Looks at descriptors 0, 1 and 2 (call it before opening any file): each closed one
    /// is recorded, and `/dev/null` is opened on it and kept open. Elsewhere than on Unix,
    /// every stream counts as open.
    pub fn probe() -> Self {
        let mut closed = [false; 3];
        for (fd, closed) in closed.iter_mut().enumerate() {
            *closed = !is_open(fd);
            if *closed {
                fill_with_null(fd);
            }
        }
        StdStreams {
            stdin_closed: closed[0],
            stdout_closed: closed[1],
            stderr_closed: closed[2],
        }
    }

    /// The streams closed here or in `other` (what a host such as Python knows).
    pub fn or(self, other: StdStreams) -> Self {
        StdStreams {
            stdin_closed: self.stdin_closed || other.stdin_closed,
            stdout_closed: self.stdout_closed || other.stdout_closed,
            stderr_closed: self.stderr_closed || other.stderr_closed,
        }
    }
}

/// Whether the standard descriptor `fd` (0, 1 or 2) is open: duplicating it succeeds.
#[cfg(unix)]
fn is_open(fd: usize) -> bool {
    use std::os::fd::AsFd;
    let dup = match fd {
        0 => std::io::stdin().as_fd().try_clone_to_owned(),
        1 => std::io::stdout().as_fd().try_clone_to_owned(),
        _ => std::io::stderr().as_fd().try_clone_to_owned(),
    };
    dup.is_ok()
}

#[cfg(not(unix))]
fn is_open(_: usize) -> bool {
    true
}

/// Opens `/dev/null` on the closed descriptor `fd` (the lowest free one, as the lower ones
/// are open) and leaves it open for the life of the process.
#[cfg(unix)]
fn fill_with_null(fd: usize) {
    use std::os::fd::{AsRawFd, IntoRawFd};
    if let Ok(null) = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open("/dev/null")
        && usize::try_from(null.as_raw_fd()) == Ok(fd)
    {
        let _ = null.into_raw_fd();
    }
}

#[cfg(not(unix))]
fn fill_with_null(_: usize) {}
