//! A progress bar on stderr while replaying a file (`indicatif`): it fills the terminal's
//! width whatever it is, and is redrawn at most [`REDRAW_HZ`] times a second.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Most redraws per second.
pub(crate) const REDRAW_HZ: u8 = 5;
/// Rows between two updates of the bar.
const ROWS_PER_LOOK: u64 = 1 << 14;
/// The bar's line: the bar takes the width the rest leaves.
const TEMPLATE: &str =
    "[{wide_bar}] {percent:>3}%  {binary_bytes}/{binary_total_bytes}  {msg}  {elapsed}";

/// Progress of a replay of `total` input bytes; does nothing when disabled.
pub(crate) struct Progress {
    bar: Option<ProgressBar>,
}

impl Progress {
    /// A bar over `total` bytes, shown only when `enabled`.
    pub(crate) fn new(total: u64, enabled: bool) -> Self {
        let bar = enabled.then(|| {
            let target = ProgressDrawTarget::stderr_with_hz(REDRAW_HZ);
            let bar = ProgressBar::with_draw_target(Some(total.max(1)), target);
            if let Ok(style) = ProgressStyle::with_template(TEMPLATE) {
                bar.set_style(style.progress_chars("#> "));
            }
            bar
        });
        Progress { bar }
    }

    /// Notes that `rows` rows and `bytes` bytes have been read.
    #[inline]
    pub(crate) fn tick(&mut self, rows: u64, bytes: u64) {
        if let Some(bar) = &self.bar
            && rows.is_multiple_of(ROWS_PER_LOOK)
        {
            bar.set_message(format!("{rows} rows"));
            bar.set_position(bytes);
        }
    }

    /// Erases the bar.
    pub(crate) fn finish(&mut self) {
        if let Some(bar) = self.bar.take() {
            bar.finish_and_clear();
        }
    }
}
