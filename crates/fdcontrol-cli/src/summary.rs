//! The end-of-replay summary on stderr: rows, alarms per residual channel with the first
//! alarm's time and onset, and the counts of skipped, held and irregular rows.

use std::fmt::Write as _;

use fdcontrol_core::{Alarm, Clamp, ClampCounts, Direction};

use crate::text::{approx, num};

/// `(sample, time in seconds)` of a past event of one statistic.
type Mark = Option<(usize, f64)>;

/// Alarms of one statistic (one direction of one channel).
#[derive(Debug, Clone, Default)]
struct StatisticLog {
    count: u64,
    /// Last sample at which the statistic was zero, and its time.
    last_zero: Mark,
    /// Last alarm of the statistic, and its time (a reset to a zero head start is a zero).
    last_alarm: Mark,
}

impl StatisticLog {
    /// Time of `sample`, if it is the last zero or the last alarm seen.
    fn time_of(&self, sample: usize) -> Option<f64> {
        [self.last_zero, self.last_alarm]
            .into_iter()
            .flatten()
            .find(|&(s, _)| s == sample)
            .map(|(_, t)| t)
    }
}

/// The first alarm of a channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FirstAlarm {
    /// Time of the row, seconds.
    pub(crate) t: f64,
    /// Line of the row in the input.
    pub(crate) line: u64,
    /// Sample number (0-based count of replayed rows).
    pub(crate) sample: usize,
    /// Which statistic.
    pub(crate) direction: Direction,
    /// Its value.
    pub(crate) statistic: f64,
    /// Page's onset estimate: sample and, when known, time.
    pub(crate) onset: Option<(usize, Option<f64>)>,
}

/// Alarms of one residual channel.
#[derive(Debug, Clone, Default)]
struct ChannelLog {
    up: StatisticLog,
    down: StatisticLog,
    first: Option<FirstAlarm>,
}

/// The measured parameter of a scheduled controller: its range and the clamped rows.
#[derive(Debug, Clone, Default)]
pub(crate) struct ParameterLog {
    /// The parameter's name, unit and column.
    pub(crate) name: String,
    pub(crate) unit: String,
    pub(crate) column: String,
    /// The first and the last breakpoint.
    pub(crate) range: (f64, f64),
    /// Rows with the parameter below and above the breakpoints.
    clamped: ClampCounts,
    /// Smallest and largest value replayed.
    seen: Option<(f64, f64)>,
}

impl ParameterLog {
    /// The log of the parameter `name` (in `unit`, read from `column`) with breakpoints from
    /// `range.0` to `range.1`.
    pub(crate) fn new(name: &str, unit: &str, column: &str, range: (f64, f64)) -> Self {
        ParameterLog {
            name: name.to_owned(),
            unit: unit.to_owned(),
            column: column.to_owned(),
            range,
            ..ParameterLog::default()
        }
    }
}

/// Everything the summary reports.
#[derive(Debug, Clone, Default)]
pub(crate) struct Summary {
    /// Rows replayed (one output row each).
    pub(crate) rows: u64,
    /// Rows dropped under `--on-bad-row skip`, or under `hold` with nothing to hold yet.
    pub(crate) skipped: u64,
    /// Rows replayed with held values.
    pub(crate) held: u64,
    /// Irregular steps passed under `--irregular nominal`, and the first (line, step, expected).
    pub(crate) irregular: u64,
    /// First irregular step: line, step and expected step in seconds.
    pub(crate) first_irregular: Option<(u64, f64, f64)>,
    /// Time of the first and of the last replayed row, seconds.
    pub(crate) span: Option<(f64, f64)>,
    /// Nominal sample time, seconds.
    pub(crate) dt: Option<f64>,
    /// Which controller ran.
    pub(crate) controller: String,
    /// The parameter of a scheduled controller.
    pub(crate) parameter: Option<ParameterLog>,
    channels: Vec<ChannelLog>,
    names: Vec<String>,
}

impl Summary {
    /// Summary for the residual channels `names`.
    pub(crate) fn new(names: Vec<String>) -> Self {
        Summary {
            channels: vec![ChannelLog::default(); names.len()],
            names,
            ..Summary::default()
        }
    }

    /// Records `alarm` of channel `channel`, raised at time `t` on `line`; returns the time
    /// of its onset estimate when known (the last zero of its statistic, in seconds).
    pub(crate) fn alarm(
        &mut self,
        channel: usize,
        alarm: &Alarm,
        t: f64,
        line: u64,
    ) -> Option<f64> {
        let log = self.channels.get_mut(channel)?;
        let stat = match alarm.direction {
            Direction::Up => &mut log.up,
            Direction::Down => &mut log.down,
        };
        stat.count += 1;
        let onset = alarm.onset.map(|s| (s, stat.time_of(s)));
        stat.last_alarm = Some((alarm.sample, t));
        log.first.get_or_insert(FirstAlarm {
            t,
            line,
            sample: alarm.sample,
            direction: alarm.direction,
            statistic: alarm.statistic,
            onset,
        });
        onset.and_then(|(_, t)| t)
    }

    /// Notes the statistics of `channel` after the update of `sample` at time `t` (call
    /// after [`Summary::alarm`] for that sample).
    #[inline]
    pub(crate) fn statistics(
        &mut self,
        channel: usize,
        sample: usize,
        t: f64,
        g_pos: f64,
        g_neg: f64,
    ) {
        if let Some(log) = self.channels.get_mut(channel) {
            if g_pos == 0.0 {
                log.up.last_zero = Some((sample, t));
            }
            if g_neg == 0.0 {
                log.down.last_zero = Some((sample, t));
            }
        }
    }

    /// Notes the parameter `theta` of a replayed row of a scheduled controller, and its clamp.
    #[inline]
    pub(crate) fn parameter(&mut self, theta: f64, clamp: Clamp) {
        if let Some(log) = self.parameter.as_mut() {
            log.clamped.add(clamp);
            log.seen = Some(
                log.seen
                    .map_or((theta, theta), |(lo, hi)| (lo.min(theta), hi.max(theta))),
            );
        }
    }

    /// Per residual channel: its name, its alarms of `g+` and of `g-`, and its first alarm.
    pub(crate) fn channels(&self) -> impl Iterator<Item = (&str, u64, u64, Option<FirstAlarm>)> {
        self.names
            .iter()
            .zip(&self.channels)
            .map(|(n, c)| (n.as_str(), c.up.count, c.down.count, c.first))
    }

    /// Total alarms of every channel.
    pub(crate) fn alarms(&self) -> u64 {
        self.channels
            .iter()
            .map(|c| c.up.count + c.down.count)
            .sum()
    }

    /// The summary as lines of text for stderr; `input` names the input file.
    pub(crate) fn render(&self, input: &str, monitored: bool) -> String {
        let mut s = String::new();
        self.render_rows(&mut s, input);
        self.render_parameter(&mut s);
        if monitored {
            self.render_alarms(&mut s);
        } else {
            let _ = writeln!(
                s,
                "alarms: none (the controller file has no CUSUM settings)"
            );
        }
        self.render_bad_rows(&mut s);
        s
    }

    /// The first line: rows, input, time span, sample time and controller.
    fn render_rows(&self, s: &mut String, input: &str) {
        let span = match self.span {
            Some((a, b)) => format!(", t = {} .. {} s", num(a), num(b)),
            None => String::new(),
        };
        let dt = self
            .dt
            .map(|dt| format!(", dt = {} s", num(dt)))
            .unwrap_or_default();
        let _ = writeln!(
            s,
            "fdcontrol-replay: {} rows from {input}{span}{dt}; controller: {}",
            self.rows, self.controller
        );
    }

    /// The parameter of a scheduled controller: the range replayed, and the rows clamped to
    /// the first or the last breakpoint.
    fn render_parameter(&self, s: &mut String) {
        let Some(p) = &self.parameter else {
            return;
        };
        let unit = if p.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", p.unit)
        };
        let seen = match p.seen {
            Some((lo, hi)) => format!("{} .. {}{unit}", num(lo), num(hi)),
            None => "no rows".to_owned(),
        };
        let _ = writeln!(
            s,
            "parameter {} (column {}): {seen}; breakpoints {} .. {}{unit}; clamped: {} rows \
             below, {} above",
            p.name,
            p.column,
            num(p.range.0),
            num(p.range.1),
            p.clamped.below,
            p.clamped.above
        );
    }

    /// The alarm count, then one line per channel.
    fn render_alarms(&self, s: &mut String) {
        let _ = writeln!(s, "alarms: {}", self.alarms());
        for (name, log) in self.names.iter().zip(&self.channels) {
            let _ = write!(s, "  {name}: ");
            match &log.first {
                None => {
                    let _ = writeln!(s, "none");
                }
                Some(f) => render_channel(s, log, f),
            }
        }
    }

    /// The last line: skipped, held and irregular rows, and the first irregular step.
    fn render_bad_rows(&self, s: &mut String) {
        let _ = write!(
            s,
            "bad rows: {} skipped, {} held; irregular steps: {}",
            self.skipped, self.held, self.irregular
        );
        if let Some((line, step, expected)) = self.first_irregular {
            let _ = write!(
                s,
                " (first at line {line}: {} s instead of {} s)",
                num(step),
                num(expected)
            );
        }
        s.push('\n');
    }
}

/// One channel's alarm counts and its first alarm `f`: time, line, statistic and onset.
fn render_channel(s: &mut String, log: &ChannelLog, f: &FirstAlarm) {
    let dir = match f.direction {
        Direction::Up => "g+",
        Direction::Down => "g-",
    };
    let onset = match f.onset {
        Some((_, Some(t))) => format!(", onset t = {} s", num(t)),
        Some((sample, None)) => format!(", onset sample {sample}"),
        None => ", no onset (the statistic was never zero)".to_owned(),
    };
    let _ = writeln!(
        s,
        "{} (g+ {}, g- {}), first at t = {} s (line {}, {dir} = {}){onset}",
        log.up.count + log.down.count,
        log.up.count,
        log.down.count,
        num(f.t),
        f.line,
        approx(f.statistic, 4)
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn onsets_are_timed_from_the_last_zero() {
        let mut s = Summary::new(vec!["r1".into(), "r2".into()]);
        s.statistics(0, 0, 0.0, 0.0, 0.0);
        s.statistics(0, 1, 0.1, 0.5, 0.0);
        let alarm = Alarm {
            sample: 2,
            channel: 0,
            direction: Direction::Up,
            onset: Some(0),
            statistic: 9.0,
        };
        s.alarm(0, &alarm, 0.2, 4);
        s.statistics(0, 2, 0.2, 9.0, 0.0);
        let first = s.channels[0].first.unwrap();
        assert_eq!(first.onset, Some((0, Some(0.0))));
        assert_eq!((first.t, first.line), (0.2, 4));
        assert_eq!(s.alarms(), 1);
        let text = s.render("in.csv", true);
        assert!(
            text.contains("r1: 1 (g+ 1, g- 0), first at t = 0.2 s"),
            "{text}"
        );
        assert!(text.contains("onset t = 0 s"), "{text}");
        assert!(text.contains("r2: none"), "{text}");
    }
}
