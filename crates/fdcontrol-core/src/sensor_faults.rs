//! Sensor fault models applied inside the closed loop: what a faulty sensor reports.
//!
//! While a fault is active, sensor `j` reports `y_m,j = g_j · y_j + b_j` instead of its true
//! reading `y_j` (the plant's `C x + D u + Dd d + Df f`). Each model sets `g_j` and `b_j`
//! at sample `k` (fault active for `onset <= k < end`):
//!
//! - bias: `b_j += size`;
//! - drift (ramp): `b_j += rate · (k − onset) · dt` (`rate` in sensor unit per second);
//! - intermittent: `b_j += size` when `(k − onset) mod period < width` (samples);
//! - noise burst: `b_j += std · w_k`, `w_k` standard normal from a seeded generator
//!   (splitmix64 and Box–Muller, [`NormalStream`]);
//! - gain error: `g_j *= gain`, i.e. the additive fault `f = (gain − 1) · y_j`;
//! - stuck-at: `g_j = 0`, `b_j = y_m,j[onset − 1]` (the sensor freezes at its last reported
//!   value), overriding the other models on that sensor; the additive fault is
//!   `f = y_frozen − y_j`.
//!
//! Several faults on one sensor act in the order given, each on the reading so far (a gain
//! after a bias scales the bias too); a stuck-at fault overrides the others. Signal-
//! dependent faults (gain, stuck-at) make the measurement depend on the loop itself; the
//! closed loop solves `(I − G D d) y_m = G (C x + D c x̂ + e_y) + b` every sample.

use crate::error::{CoreError, Result};

/// What a fault does to its sensor while it is active (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SensorFaultKind {
    /// Constant offset `size` (sensor unit).
    Bias {
        /// Offset (sensor unit), finite.
        size: f64,
    },
    /// Offset growing at `rate` (sensor unit per second) from the onset.
    Drift {
        /// Slope (sensor unit / s), finite.
        rate: f64,
    },
    /// The sensor repeats its last value from before the onset.
    StuckAt,
    /// The reading is multiplied by `gain`.
    Gain {
        /// Gain factor, finite (1: no fault).
        gain: f64,
    },
    /// Offset `size` for `width` samples out of every `period` samples.
    Intermittent {
        /// Offset while on (sensor unit), finite.
        size: f64,
        /// Samples between the starts of two pulses, `>= 1`.
        period: usize,
        /// Samples each pulse lasts, `1 <= width <= period`.
        width: usize,
    },
    /// Additive white Gaussian noise of standard deviation `std`.
    NoiseBurst {
        /// Standard deviation (sensor unit), finite and `>= 0`.
        std: f64,
        /// Seed of the noise sequence.
        seed: u64,
    },
}

/// One fault on one sensor, active for samples `onset <= k < end`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorFault {
    /// Index of the sensor (row of the plant's `C`).
    pub sensor: usize,
    /// The model.
    pub kind: SensorFaultKind,
    /// First faulty sample.
    pub onset: usize,
    /// First sample after the fault (`None`: to the end of the run); `> onset`.
    pub end: Option<usize>,
}

impl SensorFault {
    /// Checks the fault against a loop with `ny` sensors; errors name the parameter with the
    /// fault's index, e.g. `faults[1].sensor`.
    fn validate(&self, index: usize, ny: usize) -> Result<()> {
        let bad = |name: &str, value: f64, reason: &str| {
            Err(CoreError::parameter(
                &format!("faults[{index}].{name}"),
                value,
                reason,
            ))
        };
        if self.sensor >= ny {
            let reason = format!("no such sensor: the loop has ny = {ny} sensors");
            return bad("sensor", self.sensor as f64, &reason);
        }
        if let Some(end) = self.end
            && end <= self.onset
        {
            return bad("end", end as f64, "the fault must end after its onset");
        }
        match self.kind {
            SensorFaultKind::Bias { size } | SensorFaultKind::Intermittent { size, .. }
                if !size.is_finite() =>
            {
                bad("size", size, "the size must be finite")
            }
            SensorFaultKind::Drift { rate } if !rate.is_finite() => {
                bad("rate", rate, "the rate must be finite")
            }
            SensorFaultKind::Gain { gain } if !gain.is_finite() => {
                bad("gain", gain, "the gain must be finite")
            }
            SensorFaultKind::NoiseBurst { std, .. } if !(std.is_finite() && std >= 0.0) => {
                bad("std", std, "the standard deviation must be finite and >= 0")
            }
            SensorFaultKind::Intermittent { period, width, .. } if width == 0 || width > period => {
                bad("width", width as f64, "need 1 <= width <= period (samples)")
            }
            SensorFaultKind::StuckAt if self.onset == 0 => bad(
                "onset",
                0.0,
                "a stuck-at fault freezes the last value before its onset: onset >= 1 sample",
            ),
            _ => Ok(()),
        }
    }

    fn active(&self, k: usize) -> bool {
        k >= self.onset && self.end.is_none_or(|end| k < end)
    }
}

/// Standard normal numbers: splitmix64 (Steele, Lea & Flood 2014) feeding the Box–Muller
/// transform, `w = sqrt(−2 ln u1) cos(2π u2)` with `u1 = (a + 1) / 2^53`, `u2 = b / 2^53`
/// from the top 53 bits of two consecutive outputs `a`, `b`; one normal per pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NormalStream {
    state: u64,
}

impl NormalStream {
    /// The stream of `seed`.
    pub fn new(seed: u64) -> Self {
        NormalStream { state: seed }
    }

    fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// The next standard normal number.
    pub fn next_normal(&mut self) -> f64 {
        const SCALE: f64 = 1.0 / (1u64 << 53) as f64;
        let u1 = ((self.next_u64() >> 11) + 1) as f64 * SCALE;
        let u2 = (self.next_u64() >> 11) as f64 * SCALE;
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// The faults of a run and their state: the frozen values and the noise streams.
///
/// [`SensorFaults::prepare`] gives the gain `G` and offset `b` of every sensor at a sample;
/// [`SensorFaults::record`] stores what the sensors reported, for stuck-at faults.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorFaults {
    faults: Vec<SensorFault>,
    dt: f64,
    streams: Vec<NormalStream>,
    frozen: Vec<f64>,
    last_reported: Vec<f64>,
    gain: Vec<f64>,
    offset: Vec<f64>,
    sample: usize,
}

impl SensorFaults {
    /// Faults for a loop with `ny` sensors sampled every `dt` seconds, starting at sample 0.
    pub fn new(faults: Vec<SensorFault>, ny: usize, dt: f64) -> Result<Self> {
        crate::discretize::check_dt(dt)?;
        for (i, fault) in faults.iter().enumerate() {
            fault.validate(i, ny)?;
        }
        let streams = faults
            .iter()
            .map(|f| match f.kind {
                SensorFaultKind::NoiseBurst { seed, .. } => NormalStream::new(seed),
                _ => NormalStream::new(0),
            })
            .collect();
        Ok(SensorFaults {
            frozen: vec![0.0; faults.len()],
            streams,
            faults,
            dt,
            last_reported: vec![0.0; ny],
            gain: vec![1.0; ny],
            offset: vec![0.0; ny],
            sample: 0,
        })
    }

    /// Refuses a run that would end at `end` (exclusive) samples before some fault's onset.
    pub fn check_horizon(&self, end: usize) -> Result<()> {
        for (i, f) in self.faults.iter().enumerate() {
            if f.onset >= end {
                return Err(CoreError::parameter(
                    &format!("faults[{i}].onset"),
                    f.onset as f64,
                    format!("the onset (sample) is past the run's end ({end} samples)"),
                ));
            }
        }
        Ok(())
    }

    /// Sets the gain and offset of every sensor for the next sample and returns `true` when
    /// any sensor is faulty at it.
    pub fn prepare(&mut self) -> bool {
        let k = self.sample;
        self.gain.fill(1.0);
        self.offset.fill(0.0);
        let mut any = false;
        for (i, f) in self.faults.iter().enumerate() {
            if k == f.onset {
                self.frozen[i] = self.last_reported[f.sensor];
            }
            if !f.active(k) {
                continue;
            }
            any = true;
            let j = f.sensor;
            let since = (k - f.onset) as f64;
            match f.kind {
                SensorFaultKind::Bias { size } => self.offset[j] += size,
                SensorFaultKind::Drift { rate } => self.offset[j] += rate * since * self.dt,
                SensorFaultKind::Intermittent {
                    size,
                    period,
                    width,
                } if (k - f.onset) % period < width => self.offset[j] += size,
                SensorFaultKind::Intermittent { .. } => {}
                SensorFaultKind::NoiseBurst { std, .. } => {
                    self.offset[j] += std * self.streams[i].next_normal();
                }
                SensorFaultKind::Gain { gain } => {
                    self.gain[j] *= gain;
                    self.offset[j] *= gain;
                }
                SensorFaultKind::StuckAt => {}
            }
        }
        for (i, f) in self.faults.iter().enumerate() {
            if f.kind == SensorFaultKind::StuckAt && f.active(k) {
                self.gain[f.sensor] = 0.0;
                self.offset[f.sensor] = self.frozen[i];
            }
        }
        any
    }

    /// Stores what the sensors reported at the prepared sample and moves to the next one.
    pub fn record(&mut self, reported: &[f64]) {
        self.last_reported.copy_from_slice(reported);
        self.sample += 1;
    }

    /// Gain `G` of every sensor at the prepared sample.
    pub fn gain(&self) -> &[f64] {
        &self.gain
    }

    /// Offset `b` of every sensor at the prepared sample (sensor unit).
    pub fn offset(&self) -> &[f64] {
        &self.offset
    }

    /// Number of the next sample.
    pub fn sample(&self) -> usize {
        self.sample
    }

    /// The faults.
    pub fn faults(&self) -> &[SensorFault] {
        &self.faults
    }

    /// Back to sample 0: noise streams restarted, nothing frozen or reported.
    pub fn reset(&mut self) {
        for (stream, f) in self.streams.iter_mut().zip(&self.faults) {
            if let SensorFaultKind::NoiseBurst { seed, .. } = f.kind {
                *stream = NormalStream::new(seed);
            }
        }
        self.frozen.fill(0.0);
        self.last_reported.fill(0.0);
        self.sample = 0;
    }
}

#[cfg(test)]
mod tests;
