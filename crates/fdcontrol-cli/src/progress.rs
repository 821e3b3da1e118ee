//! A progress bar on stderr, drawn at most every [`REDRAW`] while replaying a file.

use std::io::Write;
use std::time::{Duration, Instant};

/// Least time between two redraws.
pub const REDRAW: Duration = Duration::from_millis(200);
/// Rows between two looks at the clock.
const ROWS_PER_LOOK: u64 = 1 << 14;
/// Width of the bar, characters.
const WIDTH: usize = 30;

/// Progress of a replay of `total` input bytes; does nothing when disabled.
pub struct Progress {
    total: u64,
    enabled: bool,
    start: Instant,
    last_draw: Instant,
    drawn: bool,
}

impl Progress {
    /// A bar over `total` bytes, shown only when `enabled`.
    pub fn new(total: u64, enabled: bool) -> Self {
        let now = Instant::now();
        Progress {
            total: total.max(1),
            enabled,
            start: now,
            last_draw: now,
            drawn: false,
        }
    }

    /// Notes that `rows` rows and `bytes` bytes have been read; redraws when due.
    #[inline]
    pub fn tick(&mut self, rows: u64, bytes: u64) {
        if !self.enabled || !rows.is_multiple_of(ROWS_PER_LOOK) {
            return;
        }
        let now = Instant::now();
        if now.duration_since(self.last_draw) >= REDRAW {
            self.last_draw = now;
            self.draw(rows, bytes, now);
        }
    }

    fn draw(&mut self, rows: u64, bytes: u64, now: Instant) {
        let fraction = (bytes as f64 / self.total as f64).clamp(0.0, 1.0);
        let filled = (fraction * WIDTH as f64) as usize;
        let seconds = now.duration_since(self.start).as_secs_f64().max(1e-9);
        let line = format!(
            "\r[{}{}] {:5.1}%  {:.0}/{:.0} MB  {} rows  {:.2} M rows/s ",
            "#".repeat(filled),
            " ".repeat(WIDTH - filled),
            100.0 * fraction,
            bytes as f64 / 1e6,
            self.total as f64 / 1e6,
            rows,
            rows as f64 / seconds / 1e6
        );
        // A failing terminal write only loses the bar.
        let _ = std::io::stderr().write_all(line.as_bytes());
        self.drawn = true;
    }

    /// Erases the bar.
    pub fn finish(&mut self) {
        if self.drawn {
            let _ = std::io::stderr().write_all(b"\r\x1b[2K");
            self.drawn = false;
        }
    }
}
