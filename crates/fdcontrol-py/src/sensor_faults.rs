//! Closed-loop runs with sensor faults (`fdcontrol_core::SensorFaults`): what faulty sensors
//! report is computed inside the loop, sample by sample.

use fdcontrol_core::{SensorFault, SensorFaultKind, SensorFaults};
use numpy::PyArray2;
use pyo3::prelude::*;

use crate::convert::{contiguous, new_series, series_arg, slice_mut, writable};
use crate::errors::{Failure, py_error};
use crate::simulate::{PyClosedLoop, loop_arrays, loop_guards, loop_series, run_or_restore};

/// One fault as Python gives it: `(kind, sensor, onset, end, value, period, width, seed)`,
/// samples for `onset`, `end` (`None`: to the end), `period`, `width`; `value` is the size,
/// rate (unit/s), gain or standard deviation of `kind`.
type FaultSpec = (String, usize, usize, Option<usize>, f64, usize, usize, u64);

/// `(x, xhat, z, y, u, r, reading)` of a run with sensor faults.
type FaultyRun<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
);

/// The core fault of one spec; an unknown kind is a `ParameterError` naming `faults[i].kind`.
fn fault(py: Python<'_>, i: usize, spec: &FaultSpec) -> PyResult<SensorFault> {
    let (kind, sensor, onset, end, value, period, width, seed) = spec.clone();
    let kind = match kind.as_str() {
        "bias" => SensorFaultKind::Bias { size: value },
        "drift" => SensorFaultKind::Drift { rate: value },
        "stuck" => SensorFaultKind::StuckAt,
        "gain" => SensorFaultKind::Gain { gain: value },
        "intermittent" => SensorFaultKind::Intermittent {
            size: value,
            period,
            width,
        },
        "noise" => SensorFaultKind::NoiseBurst { std: value, seed },
        other => {
            let message = format!(
                "`faults[{i}].kind` = {other:?} is invalid: expected bias, drift, stuck, gain, \
                 intermittent or noise"
            );
            return Err(py_error(py, "ParameterError", message));
        }
    };
    Ok(SensorFault {
        sensor,
        kind,
        onset,
        end,
    })
}

/// Runs `lp` for `N` samples of `d` `(N, nd)` and `f` `(N, nf)` with the sensor faults
/// `faults` (counted from sample 0 of this run); returns `(x, xhat, z, y, u, r, reading)`,
/// `y` what the sensors reported and `reading` their true values. The GIL is released while
/// it runs; on error both states are unchanged.
#[pyfunction]
pub fn run_with_sensor_faults<'py>(
    py: Python<'py>,
    lp: &Bound<'py, PyClosedLoop>,
    d: &Bound<'py, PyAny>,
    f: &Bound<'py, PyAny>,
    faults: Vec<FaultSpec>,
) -> PyResult<FaultyRun<'py>> {
    let lp = lp.get();
    let [n, nz, ny, nu, nd, nf, nc, nr] = lp.sizes(py);
    let dt = lp.inner.with(py, |lp| lp.dt());
    let core_faults = faults
        .iter()
        .enumerate()
        .map(|(i, s)| fault(py, i, s))
        .collect::<PyResult<Vec<_>>>()?;
    let mut sensors =
        SensorFaults::new(core_faults, ny, dt).map_err(|e| crate::errors::to_pyerr(py, e))?;
    let d = series_arg("d", d, None, Some((nd, "nd")))?;
    let rows = d.as_array().nrows();
    let f = series_arg("f", f, Some((rows, "as `d`")), Some((nf, "nf")))?;
    let (d, f) = (d.as_array(), f.as_array());
    let arrays = loop_arrays(py, rows, [n, nc, nz, ny, nu, nr])?;
    let reading = new_series(py, rows, ny)?;
    let mut guards = loop_guards(&arrays)?;
    let mut reading_guard = writable("reading", &reading)?;
    let mut series = loop_series(&mut guards)?;
    let reading_rows = slice_mut("reading", &mut reading_guard)?;
    py.detach(|| -> Result<_, Failure> {
        let (d, f) = (contiguous("d", &d)?, contiguous("f", &f)?);
        run_or_restore(&mut lp.inner.lock(), |lp| {
            lp.run_with_sensor_faults(rows, &d, &f, &mut sensors, &mut series, reading_rows)
        })
    })
    .map_err(|e| e.into_pyerr(py))?;
    drop((guards, reading_guard));
    let [x, xhat, z, y, u, r] = arrays;
    Ok((x, xhat, z, y, u, r, reading))
}
