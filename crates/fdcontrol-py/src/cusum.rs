//! Residual evaluation: the two-sided Page CUSUM per residual channel, and its calibration.
//!
//! Alarms cross the boundary as tuples `(sample, channel, direction, onset, statistic)` with
//! `direction` "up" (`g+`) or "down" (`g-`) and `onset` an int or `None`.

use fdcontrol_core::{AfterAlarm, Alarm, Cusum, CusumChannel, Direction, calibrate};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

use crate::convert::{
    bool_arg, contiguous, new_series, series_arg, slice_mut, vector_arg, vector_to_numpy, writable,
};
use crate::errors::{Failure, py_error, to_pyerr};
use crate::shared::Shared;

/// One alarm as seen from Python: `(sample, channel, direction, onset, statistic)`.
type AlarmTuple = (usize, usize, &'static str, Option<usize>, f64);
/// `(g_pos, g_neg, alarms, first)` of a batch run, `first` the number of its first sample.
type CusumRun<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Vec<AlarmTuple>,
    usize,
);
/// `(mu0, sigma)` per channel.
type CalibrationPair<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

fn alarm_tuple(a: &Alarm) -> AlarmTuple {
    let direction = match a.direction {
        Direction::Up => "up",
        Direction::Down => "down",
    };
    (a.sample, a.channel, direction, a.onset, a.statistic)
}

/// The CUSUM and the number of the next sample (samples seen since construction or the
/// last reset).
#[derive(Clone)]
struct Monitor {
    cusum: Cusum,
    samples: usize,
}

/// Two-sided CUSUM over `nr` residual channels; counts the samples it has seen, so sample
/// numbers continue from one call to the next. One object may be used from several Python
/// threads: each call holds its lock for the whole call, so calls run one after another.
#[pyclass(module = "fdcontrol._core", name = "Cusum", frozen)]
pub struct PyCusum {
    inner: Shared<Monitor>,
}

impl PyCusum {
    /// One setting of every channel, e.g. all `k`.
    fn setting<'py>(
        &self,
        py: Python<'py>,
        pick: fn(&CusumChannel) -> f64,
    ) -> Bound<'py, PyArray1<f64>> {
        let values: Vec<f64> = self
            .inner
            .with(py, |m| m.cusum.channels().iter().map(pick).collect());
        vector_to_numpy(py, &values)
    }

    fn nr_of(&self, py: Python<'_>) -> usize {
        self.inner.with(py, |m| m.cusum.nr())
    }
}

#[pymethods]
impl PyCusum {
    /// Per-channel settings as 1-D float64 arrays of one common length `nr >= 1` (fixed by
    /// `k`): drift `k >= 0` and threshold `h > 0` in units of `sigma`, fault-free mean `mu0`
    /// and standard deviation `sigma > 0` in units of the residual, `0 <= head_start < h`.
    /// `reset`: restart a statistic after its alarm (True) or alarm once per crossing.
    #[new]
    fn new(
        py: Python<'_>,
        k: &Bound<'_, PyAny>,
        h: &Bound<'_, PyAny>,
        mu0: &Bound<'_, PyAny>,
        sigma: &Bound<'_, PyAny>,
        head_start: &Bound<'_, PyAny>,
        reset: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let k = vector_arg("k", k, None)?;
        let nr = k.len();
        let size = Some((nr, "nr, the length of `k`"));
        let h = vector_arg("h", h, size)?;
        let mu0 = vector_arg("mu0", mu0, size)?;
        let sigma = vector_arg("sigma", sigma, size)?;
        let head_start = vector_arg("head_start", head_start, size)?;
        let after_alarm = if bool_arg("reset", reset)? {
            AfterAlarm::Reset
        } else {
            AfterAlarm::Continue
        };
        let channels = (0..nr)
            .map(|i| CusumChannel {
                k: k[i],
                h: h[i],
                mu0: mu0[i],
                sigma: sigma[i],
                head_start: head_start[i],
            })
            .collect();
        let cusum = Cusum::new(channels, after_alarm).map_err(|e| to_pyerr(py, e))?;
        Ok(PyCusum {
            inner: Shared::new(Monitor { cusum, samples: 0 }),
        })
    }

    /// Processes one residual sample `r`, shape `(nr,)`; returns its alarms (channel order,
    /// "up" before "down"). On error nothing changes.
    fn update(&self, py: Python<'_>, r: &Bound<'_, PyAny>) -> PyResult<Vec<AlarmTuple>> {
        let r = vector_arg("r", r, Some((self.nr_of(py), "nr")))?;
        let outcome = self.inner.with(py, |m| {
            let next = m.samples.checked_add(1).ok_or(None)?;
            let mut alarms = Vec::new();
            m.cusum.update(m.samples, &r, &mut alarms).map_err(Some)?;
            m.samples = next;
            Ok(alarms)
        });
        match outcome {
            Ok(alarms) => Ok(alarms.iter().map(alarm_tuple).collect()),
            Err(Some(err)) => Err(to_pyerr(py, err)),
            Err(None) => Err(py_error(
                py,
                "ParameterError",
                "the sample count overflows".to_owned(),
            )),
        }
    }

    /// Processes `N` samples `r` of shape `(N, nr)` (any memory order); returns `g+` and `g-`
    /// after each sample (shapes `(N, nr)`), the alarms and the number of the first sample
    /// (read under the same lock as the run). The GIL is released while it runs; on error
    /// (a non-finite sample) nothing changes.
    fn run<'py>(&self, py: Python<'py>, r: &Bound<'py, PyAny>) -> PyResult<CusumRun<'py>> {
        let nr = self.nr_of(py);
        let r = series_arg("r", r, None, Some((nr, "nr")))?;
        let view = r.as_array();
        let rows = view.nrows();
        let (g_pos, g_neg) = (new_series(py, rows, nr)?, new_series(py, rows, nr)?);
        let (mut pos_rw, mut neg_rw) = (writable("g_pos", &g_pos)?, writable("g_neg", &g_neg)?);
        let (pos_out, neg_out) = (
            slice_mut("g_pos", &mut pos_rw)?,
            slice_mut("g_neg", &mut neg_rw)?,
        );
        let (alarms, first) = py
            .detach(|| -> Result<_, Failure> {
                let r = contiguous("r", &view)?;
                let mut alarms = Vec::new();
                let mut m = self.inner.lock();
                let first = m.samples;
                let before = m.cusum.clone();
                if let Err(err) = m.cusum.run(first, &r, pos_out, neg_out, &mut alarms) {
                    m.cusum = before;
                    return Err(err.into());
                }
                m.samples = first + rows;
                Ok((alarms, first))
            })
            .map_err(|e| e.into_pyerr(py))?;
        drop((pos_rw, neg_rw));
        let alarms = alarms.iter().map(alarm_tuple).collect();
        Ok((g_pos, g_neg, alarms, first))
    }

    /// Restarts monitoring: statistics back to the head start, no onset history, sample
    /// numbers from 0 again.
    fn reset(&self, py: Python<'_>) {
        self.inner.with(py, |m| {
            m.cusum.reset();
            m.samples = 0;
        });
    }

    /// Current `g+` of every channel, shape `(nr,)`.
    #[getter]
    fn g_pos<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let values = self.inner.with(py, |m| m.cusum.g_pos().to_vec());
        vector_to_numpy(py, &values)
    }
    /// Current `g-` of every channel, shape `(nr,)`.
    #[getter]
    fn g_neg<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let values = self.inner.with(py, |m| m.cusum.g_neg().to_vec());
        vector_to_numpy(py, &values)
    }
    /// Samples seen since construction or the last reset (the number of the next one).
    #[getter]
    fn samples(&self, py: Python<'_>) -> usize {
        self.inner.with(py, |m| m.samples)
    }
    /// Number of residual channels.
    #[getter]
    fn nr(&self, py: Python<'_>) -> usize {
        self.nr_of(py)
    }
    /// Drift of every channel.
    #[getter]
    fn k<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.setting(py, |c| c.k)
    }
    /// Threshold of every channel.
    #[getter]
    fn h<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.setting(py, |c| c.h)
    }
    /// Fault-free mean of every channel.
    #[getter]
    fn mu0<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.setting(py, |c| c.mu0)
    }
    /// Fault-free standard deviation of every channel.
    #[getter]
    fn sigma<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.setting(py, |c| c.sigma)
    }
    /// Head start of every channel.
    #[getter]
    fn head_start<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.setting(py, |c| c.head_start)
    }
    /// True when a statistic restarts after its alarm.
    #[getter]
    fn reset_after_alarm(&self, py: Python<'_>) -> bool {
        self.inner
            .with(py, |m| m.cusum.after_alarm() == AfterAlarm::Reset)
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        let m = self.inner.with(py, |m| m.clone());
        format!(
            "Cusum(nr={}, reset={}, samples={})",
            m.cusum.nr(),
            m.cusum.after_alarm() == AfterAlarm::Reset,
            m.samples
        )
    }
}

/// Fault-free mean and sample standard deviation (divisor `N - 1`) of every channel of `r`,
/// shape `(N, nr)` with `N >= 2`; returns `(mu0, sigma)`, shapes `(nr,)`.
#[pyfunction(name = "calibrate")]
pub fn py_calibrate<'py>(py: Python<'py>, r: &Bound<'py, PyAny>) -> PyResult<CalibrationPair<'py>> {
    let r = series_arg("r", r, None, None)?;
    let view = r.as_array();
    let nr = view.ncols();
    let cal = py
        .detach(|| -> Result<_, Failure> {
            let r = contiguous("r", &view)?;
            Ok(calibrate(&r, nr)?)
        })
        .map_err(|e| e.into_pyerr(py))?;
    let mu0: Vec<f64> = cal.iter().map(|c| c.mu0).collect();
    let sigma: Vec<f64> = cal.iter().map(|c| c.sigma).collect();
    Ok((vector_to_numpy(py, &mu0), vector_to_numpy(py, &sigma)))
}
