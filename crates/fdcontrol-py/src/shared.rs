//! A runtime object shared by Python threads: one lock, held for the whole of each call.

use std::sync::{Mutex, MutexGuard, PoisonError};

use pyo3::Python;

/// A value behind a lock, for `frozen` Python classes with state (the discrete controller,
/// the CUSUM): calls from several Python threads run one after another, each one whole, and
/// a call that must wait releases the GIL so that the holder can finish.
pub struct Shared<T>(Mutex<T>);

impl<T: Send> Shared<T> {
    /// Puts `value` behind the lock.
    pub fn new(value: T) -> Self {
        Shared(Mutex::new(value))
    }

    /// Runs `work` on the locked value: at once when no other thread holds it, else after
    /// waiting for it with the GIL released.
    pub fn with<R: Send>(&self, py: Python<'_>, work: impl FnOnce(&mut T) -> R + Send) -> R {
        if let Ok(mut value) = self.0.try_lock() {
            return work(&mut value);
        }
        py.detach(|| work(&mut self.lock()))
    }

    /// The locked value, for a caller that runs without the GIL. A panic in another thread
    /// does not poison it: every call leaves the value consistent or unchanged.
    pub fn lock(&self) -> MutexGuard<'_, T> {
        self.0.lock().unwrap_or_else(PoisonError::into_inner)
    }
}
