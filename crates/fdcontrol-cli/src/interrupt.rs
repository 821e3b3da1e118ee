//! Stopping a replay on SIGINT or SIGTERM: while an [`Interrupt`] is alive, either signal
//! sets its flag (any handler installed before, such as Python's, still runs after). The
//! replay looks at the flag before each row and once more at the end, so it stops between two
//! rows with every row it replayed written and flushed; reads and writes that wait look at it
//! too ([`crate::watch`]), as the handlers restart an interrupted call.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use signal_hook::SigId;
use signal_hook::consts::{SIGINT, SIGPIPE, SIGTERM};

/// A signal that stops the replay.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signal {
    /// SIGINT (Ctrl-C).
    Int,
    /// SIGTERM.
    Term,
}

impl Signal {
    /// The signal's name, `SIGINT` or `SIGTERM`.
    pub fn name(self) -> &'static str {
        match self {
            Signal::Int => "SIGINT",
            Signal::Term => "SIGTERM",
        }
    }

    /// The conventional exit status of a program stopped by the signal: 128 + its number
    /// (130 for SIGINT, 143 for SIGTERM).
    pub fn exit_code(self) -> u8 {
        let number = match self {
            Signal::Int => SIGINT,
            Signal::Term => SIGTERM,
        };
        u8::try_from(128 + number).unwrap_or(u8::MAX)
    }
}

/// The interruption flag, set by SIGINT and SIGTERM while the handlers are registered
/// ([`Interrupt::register`]) and unregistered when dropped.
#[derive(Debug, Default)]
pub(crate) struct Interrupt {
    /// The number of the last signal received, 0 for none.
    flag: Arc<AtomicUsize>,
    ids: Vec<SigId>,
}

impl Interrupt {
    /// A flag set by SIGINT and SIGTERM from now until it is dropped. Should a handler not
    /// be installable, that signal keeps its previous disposition.
    pub(crate) fn register() -> Self {
        let flag = Arc::new(AtomicUsize::new(0));
        let ids = [SIGINT, SIGTERM]
            .into_iter()
            .filter_map(|signal| {
                signal_hook::flag::register_usize(signal, Arc::clone(&flag), signal as usize).ok()
            })
            .collect();
        Interrupt { flag, ids }
    }

    /// The signal received, if any.
    #[inline]
    pub(crate) fn signal(&self) -> Option<Signal> {
        signal_of(&self.flag)
    }

    /// A view of the flag for the reads and writes that wait ([`crate::watch`]).
    pub(crate) fn watch(&self) -> Watch {
        Watch {
            flag: Arc::clone(&self.flag),
        }
    }
}

/// A shared view of an [`Interrupt`]'s flag.
#[derive(Debug, Clone)]
pub(crate) struct Watch {
    flag: Arc<AtomicUsize>,
}

impl Watch {
    /// The signal received, if any.
    #[inline]
    pub(crate) fn signal(&self) -> Option<Signal> {
        signal_of(&self.flag)
    }

    /// Sets the flag as `signal` would (for tests).
    #[cfg(test)]
    pub(crate) fn set(&self, signal: Signal) {
        let number = match signal {
            Signal::Int => INT,
            Signal::Term => TERM,
        };
        self.flag.store(number, Ordering::Relaxed);
    }
}

fn signal_of(flag: &AtomicUsize) -> Option<Signal> {
    match flag.load(Ordering::Relaxed) {
        INT => Some(Signal::Int),
        TERM => Some(Signal::Term),
        _ => None,
    }
}

/// The flag's values for SIGINT and SIGTERM (their numbers, which are small and positive).
const INT: usize = SIGINT as usize;
const TERM: usize = SIGTERM as usize;

impl Drop for Interrupt {
    fn drop(&mut self) {
        for id in self.ids.drain(..) {
            signal_hook::low_level::unregister(id);
        }
    }
}

/// Makes a write to a closed pipe fail with `EPIPE` instead of killing the process with
/// SIGPIPE, as the Rust runtime and Python do at start-up (the binary starts without the
/// Rust runtime's set-up, see `main.rs`). A handler that only sets a flag is installed: it
/// is reset to the default in programs this process executes, unlike an ignored signal.
pub fn survive_closed_pipes() {
    let _ = signal_hook::flag::register(SIGPIPE, Arc::new(AtomicBool::new(false)));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_statuses_are_the_conventional_ones() {
        assert_eq!(Signal::Int.exit_code(), 130);
        assert_eq!(Signal::Term.exit_code(), 143);
        assert_eq!(Interrupt::default().signal(), None);
    }

    #[test]
    fn a_signal_sets_the_flag_while_registered() {
        let interrupt = Interrupt::register();
        assert_eq!(interrupt.signal(), None);
        signal_hook::low_level::raise(SIGTERM).unwrap();
        assert_eq!(interrupt.signal(), Some(Signal::Term));
        signal_hook::low_level::raise(SIGINT).unwrap();
        assert_eq!(interrupt.signal(), Some(Signal::Int));
    }
}
