//! Residual evaluation: a two-sided Page CUSUM per residual channel.
//!
//! For channel `i` with the standardised residual `s_t = (r_t - mu0) / sigma`:
//!
//! ```text
//! g+_t = max(0, g+_{t-1} + s_t - k)
//! g-_t = max(0, g-_{t-1} - s_t - k)
//! ```
//!
//! Both statistics start at the channel's head start (0, or typically `h/2` for a
//! fast initial response). A statistic *exceeds* the threshold when `g > h`.
//!
//! * [`AfterAlarm::Reset`]: an alarm fires at every sample where a statistic exceeds `h`;
//!   that statistic (only that direction) then restarts from the head start, i.e. the next
//!   sample's recursion uses the head start as `g_{t-1}`. The value reported for the alarm
//!   sample itself is the exceeding one, so series and [`Cusum::g_pos`] show the crossing.
//! * [`AfterAlarm::Continue`]: the statistics are never reset; an alarm fires once per
//!   upward crossing, at a sample `t` with `g_t > h` and `g_{t-1} <= h` (the head start
//!   counts as `g_{-1}`). Another alarm of that direction needs the statistic to return to
//!   `<= h` first.
//!
//! The onset estimate of an alarm is the last sample at which that statistic was zero
//! (Page's change-point estimate: the change is estimated to begin right after it).

use crate::error::{CoreError, Result};
use crate::series::{check_len, check_sample, check_series, row, row_mut, sample_count};

/// Settings of one residual channel, in units of the residual (`mu0`, `sigma`) or of the
/// standardised residual (`k`, `h`, `head_start`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CusumChannel {
    /// Drift (reference value) `k >= 0`, subtracted every sample.
    pub k: f64,
    /// Threshold `h > 0`.
    pub h: f64,
    /// Fault-free mean of the residual.
    pub mu0: f64,
    /// Fault-free standard deviation of the residual, `> 0`.
    pub sigma: f64,
    /// Start value of both statistics, at the start and after each reset;
    /// `0 <= head_start < h` (0: no head start; `h/2`: the usual fast initial response).
    pub head_start: f64,
}

impl CusumChannel {
    /// Channel with drift `k` and threshold `h` on an already standardised residual
    /// (`mu0 = 0`, `sigma = 1`) and no head start.
    pub fn new(k: f64, h: f64) -> Self {
        CusumChannel {
            k,
            h,
            mu0: 0.0,
            sigma: 1.0,
            head_start: 0.0,
        }
    }

    /// The same channel with `mu0` and `sigma` from a calibration.
    pub fn with_calibration(self, cal: Calibration) -> Self {
        CusumChannel {
            mu0: cal.mu0,
            sigma: cal.sigma,
            ..self
        }
    }

    /// The same channel with the head start `start` (typically `h / 2`).
    pub fn with_head_start(self, start: f64) -> Self {
        CusumChannel {
            head_start: start,
            ..self
        }
    }

    /// Checks every parameter; errors name it with the channel, e.g. `k[1]`.
    fn validate(&self, ch: usize) -> Result<()> {
        let bad = |name: &str, value: f64, reason: &str| {
            Err(CoreError::parameter(
                &format!("{name}[{ch}]"),
                value,
                reason,
            ))
        };
        if !(self.k.is_finite() && self.k >= 0.0) {
            return bad("k", self.k, "the drift must be finite and >= 0");
        }
        if !(self.h.is_finite() && self.h > 0.0) {
            return bad("h", self.h, "the threshold must be finite and > 0");
        }
        if !self.mu0.is_finite() {
            return bad("mu0", self.mu0, "the mean must be finite");
        }
        if !(self.sigma.is_finite() && self.sigma > 0.0) {
            return bad(
                "sigma",
                self.sigma,
                "the standard deviation must be finite and > 0",
            );
        }
        if !(self.head_start.is_finite() && self.head_start >= 0.0 && self.head_start < self.h) {
            return bad(
                "head_start",
                self.head_start,
                "the head start must satisfy 0 <= head_start < h",
            );
        }
        Ok(())
    }
}

/// Fault-free mean and standard deviation of one residual channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibration {
    /// Sample mean.
    pub mu0: f64,
    /// Sample standard deviation (divisor `N - 1`).
    pub sigma: f64,
}

/// Estimates `mu0` (mean) and `sigma` (sample standard deviation) of every channel from a
/// fault-free segment `r` of `N x nr` residuals (row-major).
///
/// Errors: `nr == 0` or a length that is not a multiple of `nr`; fewer than 2 samples; a
/// non-finite sample (row = sample); a zero or non-finite `sigma` (or non-finite `mu0`)
/// for some channel, named `sigma[i]` (`mu0[i]`).
pub fn calibrate(r: &[f64], nr: usize) -> Result<Vec<Calibration>> {
    let n_samples = sample_count("r", r.len(), nr, "nr")?;
    if n_samples < 2 {
        return Err(CoreError::length(
            "r",
            r.len(),
            format!("at least 2 samples (>= {} values for nr = {nr})", 2 * nr),
        ));
    }
    for k in 0..n_samples {
        check_sample("r", k, row(r, k, nr))?;
    }
    let count = n_samples as f64;
    let mut out = Vec::with_capacity(nr);
    for ch in 0..nr {
        let channel = || r.iter().skip(ch).step_by(nr);
        let mu0 = channel().sum::<f64>() / count;
        let ss: f64 = channel().map(|v| (v - mu0) * (v - mu0)).sum();
        let sigma = (ss / (count - 1.0)).sqrt();
        if !mu0.is_finite() {
            return Err(CoreError::parameter(
                &format!("mu0[{ch}]"),
                mu0,
                "the calibration mean overflows",
            ));
        }
        if !(sigma.is_finite() && sigma > 0.0) {
            return Err(CoreError::parameter(
                &format!("sigma[{ch}]"),
                sigma,
                "the calibration segment must vary (finite standard deviation > 0)",
            ));
        }
        out.push(Calibration { mu0, sigma });
    }
    Ok(out)
}

/// What happens to a statistic after it raised an alarm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum AfterAlarm {
    /// Restart that statistic from the head start; every exceedance is an alarm.
    Reset,
    /// Keep the statistic running; one alarm per upward crossing of `h`.
    Continue,
}

/// Which statistic raised an alarm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Direction {
    /// `g+`: the residual drifted above `mu0`.
    Up,
    /// `g-`: the residual drifted below `mu0`.
    Down,
}

/// One alarm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Alarm {
    /// Sample index at which the statistic exceeded `h`.
    pub sample: usize,
    /// Residual channel.
    pub channel: usize,
    /// Which statistic.
    pub direction: Direction,
    /// Last sample index at which that statistic was zero (after its update at that sample,
    /// or after a reset at that sample to a zero head start); `None` when it has not been
    /// zero since monitoring started or since its last reset to a non-zero head start.
    pub onset: Option<usize>,
    /// Value of the statistic at the alarm (`> h`).
    pub statistic: f64,
}

/// Bookkeeping of one statistic of one channel beside its value.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Track {
    /// Start from the head start at the next update (an alarm triggered a reset).
    pending_reset: bool,
    /// `g > h` after the last update.
    above: bool,
    /// Last sample at which the statistic was zero.
    last_zero: Option<usize>,
}

/// One update of one statistic `g` with the signed increment `inc` (`s` for `g+`, `-s` for
/// `g-`); returns the onset when an alarm fires.
#[inline(always)]
fn advance(
    g: &mut f64,
    t: &mut Track,
    c: &CusumChannel,
    inc: f64,
    reset: bool,
    sample: usize,
) -> Option<Option<usize>> {
    let prev = if t.pending_reset { c.head_start } else { *g };
    t.pending_reset = false;
    let value = (prev + inc - c.k).max(0.0);
    *g = value;
    // A select rather than a branch: in control, `g` is zero about half the time.
    t.last_zero = if value == 0.0 {
        Some(sample)
    } else {
        t.last_zero
    };
    let exceeded = value > c.h;
    let fire = exceeded && (reset || !t.above);
    t.above = exceeded;
    if !fire {
        return None;
    }
    let onset = t.last_zero;
    if reset {
        t.pending_reset = true;
        t.above = false;
        t.last_zero = (c.head_start == 0.0).then_some(sample);
    }
    Some(onset)
}

/// Appends the alarms of channel `channel` at `sample`: `Up` (onset `up`, statistic `gp`)
/// then `Down`, each if it fired; returns how many it appended.
#[cold]
fn push_alarms(
    alarms: &mut Vec<Alarm>,
    (sample, channel): (usize, usize),
    (up, gp): (Option<Option<usize>>, f64),
    (down, gn): (Option<Option<usize>>, f64),
) -> usize {
    let before = alarms.len();
    for (onset, direction, statistic) in [(up, Direction::Up, gp), (down, Direction::Down, gn)] {
        if let Some(onset) = onset {
            alarms.push(Alarm {
                sample,
                channel,
                direction,
                onset,
                statistic,
            });
        }
    }
    alarms.len() - before
}

/// Two-sided CUSUM over `nr` residual channels (see the module documentation).
///
/// Buffers are allocated at construction; [`Cusum::update`] allocates nothing except by
/// pushing to the caller's alarm vector.
#[derive(Debug, Clone)]
pub struct Cusum {
    channels: Vec<CusumChannel>,
    after_alarm: AfterAlarm,
    g_pos: Vec<f64>,
    g_neg: Vec<f64>,
    t_pos: Vec<Track>,
    t_neg: Vec<Track>,
    /// Standardised residual of the current sample.
    s: Vec<f64>,
}

/// Equal when settings and statistics (with their reset and onset bookkeeping) are equal
/// (the scratch buffer is not compared).
impl PartialEq for Cusum {
    fn eq(&self, other: &Self) -> bool {
        self.channels == other.channels
            && self.after_alarm == other.after_alarm
            && self.g_pos == other.g_pos
            && self.g_neg == other.g_neg
            && self.t_pos == other.t_pos
            && self.t_neg == other.t_neg
    }
}

impl Cusum {
    /// CUSUM with one entry of `channels` per residual (at least one).
    pub fn new(channels: Vec<CusumChannel>, after_alarm: AfterAlarm) -> Result<Self> {
        if channels.is_empty() {
            return Err(CoreError::length("channels", 0, "at least 1 (nr >= 1)"));
        }
        for (ch, c) in channels.iter().enumerate() {
            c.validate(ch)?;
        }
        let nr = channels.len();
        let mut cusum = Cusum {
            g_pos: vec![0.0; nr],
            g_neg: vec![0.0; nr],
            t_pos: vec![Track::default(); nr],
            t_neg: vec![Track::default(); nr],
            s: vec![0.0; nr],
            channels,
            after_alarm,
        };
        cusum.reset();
        Ok(cusum)
    }

    /// Processes the residual `r` (length `nr`) of sample `sample`, appends its alarms to
    /// `alarms` (channel order, `Up` before `Down`) and returns how many it appended.
    ///
    /// A non-finite residual, or one whose standardised value overflows, is a
    /// [`CoreError::NonFinite`] with `row = sample` and leaves the statistics untouched.
    pub fn update(&mut self, sample: usize, r: &[f64], alarms: &mut Vec<Alarm>) -> Result<usize> {
        check_len("r", r.len(), self.channels.len(), "nr")?;
        check_sample("r", sample, r)?;
        for ((s, ri), c) in self.s.iter_mut().zip(r).zip(&self.channels) {
            *s = (ri - c.mu0) / c.sigma;
        }
        check_sample("(r - mu0)/sigma", sample, &self.s)?;
        let reset = self.after_alarm == AfterAlarm::Reset;
        let mut fired = 0;
        let state = self
            .g_pos
            .iter_mut()
            .zip(&mut self.g_neg)
            .zip(self.t_pos.iter_mut().zip(&mut self.t_neg));
        for (channel, ((c, &s), ((gp, gn), (tp, tn)))) in
            self.channels.iter().zip(&self.s).zip(state).enumerate()
        {
            let up = advance(gp, tp, c, s, reset, sample);
            let down = advance(gn, tn, c, -s, reset, sample);
            if up.is_some() || down.is_some() {
                fired += push_alarms(alarms, (sample, channel), (up, *gp), (down, *gn));
            }
        }
        Ok(fired)
    }

    /// Processes `N = r.len() / nr` samples numbered `first_sample, first_sample + 1, ...`
    /// from `r` (`N x nr`, row-major), writes `g+` and `g-` after each sample into `g_pos_out`
    /// and `g_neg_out` (`N x nr` each), appends the alarms, and returns `N`.
    ///
    /// Lengths are checked first. On a non-finite sample the run stops with an error whose
    /// row is that sample's number (`first_sample + k`); earlier rows are written.
    pub fn run(
        &mut self,
        first_sample: usize,
        r: &[f64],
        g_pos_out: &mut [f64],
        g_neg_out: &mut [f64],
        alarms: &mut Vec<Alarm>,
    ) -> Result<usize> {
        let nr = self.channels.len();
        let n_samples = sample_count("r", r.len(), nr, "nr")?;
        check_series("g_pos", g_pos_out.len(), n_samples, nr, "nr")?;
        check_series("g_neg", g_neg_out.len(), n_samples, nr, "nr")?;
        if first_sample.checked_add(n_samples).is_none() {
            return Err(CoreError::parameter(
                "first_sample",
                first_sample as f64,
                "the sample numbers overflow",
            ));
        }
        // The channels are independent: each runs over a stretch of good samples on its own
        // (its recursion in registers), and the stretch's alarms are then put in the order
        // of `update` (sample, then channel, `Up` before `Down`). A bad sample ends the
        // stretch; `update` then reports it exactly as a sample-by-sample run would.
        let mut start = 0;
        while start < n_samples {
            let end = (start..n_samples)
                .find(|&k| !self.is_good(row(r, k, nr)))
                .unwrap_or(n_samples);
            let (rows, at) = (start * nr..end * nr, first_sample + start);
            self.run_stretch(
                at,
                &r[rows.clone()],
                (&mut g_pos_out[rows.clone()], &mut g_neg_out[rows]),
                alarms,
            );
            if end == n_samples {
                break;
            }
            self.update(first_sample + end, row(r, end, nr), alarms)?;
            row_mut(g_pos_out, end, nr).copy_from_slice(&self.g_pos);
            row_mut(g_neg_out, end, nr).copy_from_slice(&self.g_neg);
            start = end + 1;
        }
        Ok(n_samples)
    }

    /// Whether [`Cusum::update`] accepts the sample `r` (length `nr`): every residual and
    /// its standardised value finite.
    #[inline]
    fn is_good(&self, r: &[f64]) -> bool {
        r.iter()
            .zip(&self.channels)
            .all(|(&ri, c)| ri.is_finite() && ((ri - c.mu0) / c.sigma).is_finite())
    }

    /// [`Cusum::update`] of the samples `r` (`N x nr`, every one good: [`Cusum::is_good`])
    /// numbered from `first`, channel by channel, writing `g+` and `g-` after each into `g`
    /// (`N x nr` each) and appending the alarms in `update`'s order.
    fn run_stretch(
        &mut self,
        first: usize,
        r: &[f64],
        (g_pos_out, g_neg_out): (&mut [f64], &mut [f64]),
        alarms: &mut Vec<Alarm>,
    ) {
        let nr = self.channels.len();
        if r.is_empty() {
            return;
        }
        let reset = self.after_alarm == AfterAlarm::Reset;
        let appended = alarms.len();
        for (channel, c) in self.channels.iter().enumerate() {
            let (mut gp, mut gn) = (self.g_pos[channel], self.g_neg[channel]);
            let (mut tp, mut tn) = (self.t_pos[channel], self.t_neg[channel]);
            for k in 0..r.len() / nr {
                let (i, sample) = (k * nr + channel, first + k);
                let s = (r[i] - c.mu0) / c.sigma;
                let up = advance(&mut gp, &mut tp, c, s, reset, sample);
                let down = advance(&mut gn, &mut tn, c, -s, reset, sample);
                (g_pos_out[i], g_neg_out[i]) = (gp, gn);
                if up.is_some() || down.is_some() {
                    push_alarms(alarms, (sample, channel), (up, gp), (down, gn));
                }
            }
            (self.g_pos[channel], self.g_neg[channel]) = (gp, gn);
            (self.t_pos[channel], self.t_neg[channel]) = (tp, tn);
            let last = &r[r.len() - nr..];
            self.s[channel] = (last[channel] - c.mu0) / c.sigma;
        }
        // One alarm per sample, channel and direction: the key orders them all (and an
        // unstable sort allocates nothing).
        alarms[appended..]
            .sort_unstable_by_key(|a| (a.sample, a.channel, a.direction == Direction::Down));
    }

    /// Restarts monitoring: both statistics back to the head start, no pending reset, no
    /// onset history.
    pub fn reset(&mut self) {
        for (((gp, gn), c), (tp, tn)) in self
            .g_pos
            .iter_mut()
            .zip(&mut self.g_neg)
            .zip(&self.channels)
            .zip(self.t_pos.iter_mut().zip(&mut self.t_neg))
        {
            (*gp, *gn) = (c.head_start, c.head_start);
            (*tp, *tn) = (Track::default(), Track::default());
        }
    }

    /// Current `g+` of every channel (the value computed at the last sample, before any
    /// reset that sample triggered).
    pub fn g_pos(&self) -> &[f64] {
        &self.g_pos
    }

    /// Current `g-` of every channel (as [`Cusum::g_pos`]).
    pub fn g_neg(&self) -> &[f64] {
        &self.g_neg
    }

    /// Settings of every channel.
    pub fn channels(&self) -> &[CusumChannel] {
        &self.channels
    }

    /// Behaviour after an alarm.
    pub fn after_alarm(&self) -> AfterAlarm {
        self.after_alarm
    }

    /// Number of residual channels `nr`.
    pub fn nr(&self) -> usize {
        self.channels.len()
    }
}
