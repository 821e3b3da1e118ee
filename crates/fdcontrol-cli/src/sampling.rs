//! The sample-time rules: the nominal sample time and the check of every time step.
//!
//! The nominal sample time `dt` (seconds) is the step between the first two rows, or given.
//! A row whose time is known is compared with the last row whose time was known, `m` rows
//! before it (`m = 1` unless times in between were unreadable): its step must be positive,
//! else the time does not increase (always an error), and within `tolerance * m * dt` of
//! `m * dt`, else the step is *irregular* (an error, or counted under
//! [`Irregular::Nominal`]). A step too large for a double (`t = 1e308` after `-1e308`) is an
//! error of its own. A row whose time is unknown is placed at the nominal time
//! `t_last + m * dt`, which must be finite.

use crate::error::Failure;
use crate::settings::Irregular;
use crate::text::num;

/// The first irregular step seen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Deviation {
    /// Line of the row that ended the step.
    pub(crate) line: u64,
    /// The step found, seconds.
    pub(crate) step: f64,
    /// The step expected, `m * dt` seconds.
    pub(crate) expected: f64,
}

/// Checks the time column row by row.
#[derive(Debug, Clone)]
pub(crate) struct Clock {
    dt: f64,
    tolerance: f64,
    irregular: Irregular,
    /// Last known time and its line.
    last: Option<(f64, u64)>,
    /// Rows since the last known time.
    since: u64,
    deviations: u64,
    first_deviation: Option<Deviation>,
}

impl Clock {
    /// Clock of nominal sample time `dt` seconds with the relative `tolerance`.
    pub(crate) fn new(dt: f64, tolerance: f64, irregular: Irregular) -> Self {
        Clock {
            dt,
            tolerance,
            irregular,
            last: None,
            since: 0,
            deviations: 0,
            first_deviation: None,
        }
    }

    /// Takes the time `t` of the row at `line` (NaN: unknown) and returns the time to use
    /// for it: `t` itself, or the nominal time when `t` is unknown (NaN before any time is
    /// known). `file` names the input in messages.
    pub(crate) fn observe(&mut self, file: &str, line: u64, t: f64) -> Result<f64, Failure> {
        let m = self.since + 1;
        if t.is_nan() {
            self.since = m;
            let Some((t0, line0)) = self.last else {
                return Ok(f64::NAN);
            };
            let nominal = t0 + m as f64 * self.dt;
            if !nominal.is_finite() {
                return Err(Failure::csv(format!(
                    "{file} line {line}: the nominal time of the row, t = {} s + {m} * {} s \
                     from line {line0}, overflows a double",
                    num(t0),
                    num(self.dt)
                )));
            }
            return Ok(nominal);
        }
        if let Some((t0, line0)) = self.last {
            let step = t - t0;
            if step <= 0.0 {
                return Err(Failure::csv(format!(
                    "{file} line {line}: the time does not increase: t = {} s after t = {} s \
                     at line {line0}",
                    num(t),
                    num(t0)
                )));
            }
            if !step.is_finite() {
                return Err(Failure::csv(format!(
                    "{file} line {line}: the time step overflows a double: t = {} s after \
                     t = {} s at line {line0}",
                    num(t),
                    num(t0)
                )));
            }
            let expected = m as f64 * self.dt;
            if !expected.is_finite() || (step - expected).abs() > self.tolerance * expected {
                self.note_deviation(file, line, step, expected, line0)?;
            }
        }
        self.last = Some((t, line));
        self.since = 0;
        Ok(t)
    }

    fn note_deviation(
        &mut self,
        file: &str,
        line: u64,
        step: f64,
        expected: f64,
        line0: u64,
    ) -> Result<(), Failure> {
        if self.irregular == Irregular::Error {
            return Err(Failure::csv(format!(
                "{file} line {line}: irregular sampling: the time step from line {line0} is \
                 {} s, expected {} s within a relative {} (--time-tolerance); --irregular \
                 nominal replays at the nominal sample time",
                num(step),
                num(expected),
                num(self.tolerance)
            )));
        }
        self.deviations += 1;
        self.first_deviation.get_or_insert(Deviation {
            line,
            step,
            expected,
        });
        Ok(())
    }

    /// Number of irregular steps passed under [`Irregular::Nominal`].
    pub(crate) fn deviations(&self) -> u64 {
        self.deviations
    }

    /// The first of them.
    pub(crate) fn first_deviation(&self) -> Option<Deviation> {
        self.first_deviation
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_are_checked_against_the_nominal_sample_time() {
        let mut c = Clock::new(0.01, 1e-6, Irregular::Error);
        assert_eq!(c.observe("f", 2, 0.0).unwrap(), 0.0);
        assert_eq!(c.observe("f", 3, 0.01).unwrap(), 0.01);
        assert!(c.observe("f", 4, 0.02 + 1e-9).is_ok());
        let e = c.observe("f", 5, 0.035).unwrap_err();
        assert!(
            e.to_string().contains("f line 5: irregular sampling"),
            "{e}"
        );
        let e = c.observe("f", 5, 0.02).unwrap_err();
        assert!(e.to_string().contains("does not increase"), "{e}");
        assert!(e.to_string().contains("at line 4"), "{e}");
    }

    #[test]
    fn unknown_times_are_nominal_and_widen_the_next_step() {
        let mut c = Clock::new(0.5, 1e-6, Irregular::Error);
        assert!(c.observe("f", 2, f64::NAN).unwrap().is_nan());
        c.observe("f", 3, 1.0).unwrap();
        assert_eq!(c.observe("f", 4, f64::NAN).unwrap(), 1.5);
        assert_eq!(c.observe("f", 5, f64::NAN).unwrap(), 2.0);
        assert_eq!(c.observe("f", 6, 2.5).unwrap(), 2.5);
    }

    #[test]
    fn nominal_mode_counts_deviations() {
        let mut c = Clock::new(1.0, 1e-6, Irregular::Nominal);
        for (line, t) in [(2, 0.0), (3, 1.0), (4, 2.5), (5, 3.0), (6, 4.0)] {
            c.observe("f", line, t).unwrap();
        }
        assert_eq!(c.deviations(), 2);
        assert_eq!(
            c.first_deviation(),
            Some(Deviation {
                line: 4,
                step: 1.5,
                expected: 1.0
            })
        );
        assert!(c.observe("f", 7, 4.0).is_err());
    }
}
