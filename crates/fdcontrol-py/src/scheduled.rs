//! The discrete controller scheduled on a measured parameter θ: `ScheduledController`
//! (breakpoints and one `DiscreteController` per breakpoint, interpolated entry by entry at
//! each sample's θ, clamped to the breakpoints).

use fdcontrol_core::{Clamp, ClampCounts, ScheduledController, ScheduledOpenLoopController};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

use crate::controller::PyDiscreteController;
use crate::convert::{
    contiguous, new_series, series_arg, slice_mut, vector_arg, vector_to_numpy, writable,
};
use crate::errors::{Failure, to_pyerr};
use crate::shared::Shared;

/// `(u, r, below, above)` of a run: the series and the clamped samples.
type RunResult<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    usize,
    usize,
);
/// `(u, r, clamp)` of one sample, `clamp` -1 (below), 0 or 1 (above).
type StepResult<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>, i8);

fn clamp_code(c: Clamp) -> i8 {
    match c {
        Clamp::Below => -1,
        Clamp::Inside => 0,
        Clamp::Above => 1,
    }
}

/// A discrete controller scheduled on a measured parameter: at each sample's `theta` every
/// matrix of eq. (4) is interpolated linearly between the two breakpoints around it (`theta`
/// clamped to the breakpoints), then stepped. Calls from several threads run one after
/// another, each whole.
#[pyclass(module = "fdcontrol._core", name = "ScheduledController", frozen)]
pub struct PyScheduledController {
    inner: Shared<ScheduledController>,
}

impl PyScheduledController {
    fn with<R: Send>(
        &self,
        py: Python<'_>,
        work: impl FnOnce(&mut ScheduledController) -> R + Send,
    ) -> R {
        self.inner.with(py, work)
    }
}

#[pymethods]
impl PyScheduledController {
    /// `breakpoints` (1-D float64, strictly increasing) and one `DiscreteController` per
    /// breakpoint (same sizes and `dt`; their states are not used). The state starts at zero.
    #[new]
    fn new(
        py: Python<'_>,
        breakpoints: &Bound<'_, PyAny>,
        controllers: Vec<Bound<'_, PyDiscreteController>>,
    ) -> PyResult<Self> {
        let breakpoints = vector_arg("breakpoints", breakpoints, None)?;
        let controllers = controllers.iter().map(|k| k.get().snapshot(py)).collect();
        let inner =
            ScheduledController::new(breakpoints, controllers).map_err(|e| to_pyerr(py, e))?;
        Ok(PyScheduledController {
            inner: Shared::new(inner),
        })
    }

    /// One sample at the parameter `theta`: `y` of shape `(ny,)` in, `(u, r, clamp)` out
    /// (`clamp` -1 below the breakpoints, 0 inside, 1 above). On error the state is unchanged.
    fn step<'py>(
        &self,
        py: Python<'py>,
        theta: &Bound<'py, PyAny>,
        y: &Bound<'py, PyAny>,
    ) -> PyResult<StepResult<'py>> {
        let (ny, nu, nr) = self.with(py, |k| (k.ny(), k.nu(), k.nr()));
        let theta = crate::convert::float_arg("theta", theta)?;
        let y = vector_arg("y", y, Some((ny, "ny")))?;
        let (mut u, mut r) = (vec![0.0; nu], vec![0.0; nr]);
        let clamp = self
            .with(py, |k| k.step(theta, &y, &mut u, &mut r))
            .map_err(|e| to_pyerr(py, e))?;
        Ok((
            vector_to_numpy(py, &u),
            vector_to_numpy(py, &r),
            clamp_code(clamp),
        ))
    }

    /// `N` samples: `y` of shape `(N, ny)` (any memory order) and `theta` of shape `(N,)` in;
    /// `(u, r, below, above)` out, `u` and `r` of shapes `(N, nu)`, `(N, nr)`, `below` and
    /// `above` the samples whose `theta` was clamped. The GIL is released while it runs; on
    /// error (a non-finite sample) the state is unchanged.
    fn run<'py>(
        &self,
        py: Python<'py>,
        y: &Bound<'py, PyAny>,
        theta: &Bound<'py, PyAny>,
    ) -> PyResult<RunResult<'py>> {
        let (ny, nu, nr) = self.with(py, |k| (k.ny(), k.nu(), k.nr()));
        let y = series_arg("y", y, None, Some((ny, "ny")))?;
        let view = y.as_array();
        let rows = view.nrows();
        let theta = vector_arg("theta", theta, Some((rows, "one per sample of y")))?;
        let (u, r) = (new_series(py, rows, nu)?, new_series(py, rows, nr)?);
        let (mut u_rw, mut r_rw) = (writable("u", &u)?, writable("r", &r)?);
        let (u_out, r_out) = (slice_mut("u", &mut u_rw)?, slice_mut("r", &mut r_rw)?);
        let counts = py
            .detach(|| -> Result<ClampCounts, Failure> {
                let y = contiguous("y", &view)?;
                let mut k = self.inner.lock();
                let before = k.state().to_vec();
                match k.run(&theta, &y, u_out, r_out) {
                    Ok(counts) => Ok(counts),
                    Err(err) => {
                        k.set_state(&before)?;
                        Err(err.into())
                    }
                }
            })
            .map_err(|e| e.into_pyerr(py))?;
        drop((u_rw, r_rw));
        Ok((u, r, counts.below, counts.above))
    }

    /// `N` samples open loop: `y` of shape `(N, ny)`, the applied controls `u_in` of shape
    /// `(N, nu)` (they drive the observer and the residuals) and `theta` of shape `(N,)` in;
    /// `(u, r, below, above)` out, `u` the controller's own controls
    /// (`fdcontrol_core::ScheduledOpenLoopController`). The GIL is released while it runs; it
    /// starts from the current state and leaves the state where the run ends; on error (a
    /// non-finite sample) the state is unchanged.
    fn run_open_loop<'py>(
        &self,
        py: Python<'py>,
        y: &Bound<'py, PyAny>,
        u_in: &Bound<'py, PyAny>,
        theta: &Bound<'py, PyAny>,
    ) -> PyResult<RunResult<'py>> {
        let (ny, nu, nr) = self.with(py, |k| (k.ny(), k.nu(), k.nr()));
        let y = series_arg("y", y, None, Some((ny, "ny")))?;
        let (y_view, rows) = (y.as_array(), y.as_array().nrows());
        let u_in = series_arg(
            "u_in",
            u_in,
            Some((rows, "N, the rows of y")),
            Some((nu, "nu")),
        )?;
        let u_view = u_in.as_array();
        let theta = vector_arg("theta", theta, Some((rows, "one per sample of y")))?;
        let (u, r) = (new_series(py, rows, nu)?, new_series(py, rows, nr)?);
        let (mut u_rw, mut r_rw) = (writable("u", &u)?, writable("r", &r)?);
        let (u_out, r_out) = (slice_mut("u", &mut u_rw)?, slice_mut("r", &mut r_rw)?);
        let counts = py
            .detach(|| -> Result<ClampCounts, Failure> {
                let y = contiguous("y", &y_view)?;
                let u_in = contiguous("u_in", &u_view)?;
                let mut k = self.inner.lock();
                let mut open = ScheduledOpenLoopController::new(&k)?;
                let counts = open.run(&theta, &y, &u_in, u_out, r_out)?;
                k.set_state(open.state())?;
                Ok(counts)
            })
            .map_err(|e| e.into_pyerr(py))?;
        drop((u_rw, r_rw));
        Ok((u, r, counts.below, counts.above))
    }

    /// Current state `x̂[k]`, shape `(n,)` (a copy).
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let state = self.with(py, |k| k.state().to_vec());
        vector_to_numpy(py, &state)
    }

    /// Sets the state to `x0`, shape `(n,)`, finite.
    fn set_state(&self, py: Python<'_>, x0: &Bound<'_, PyAny>) -> PyResult<()> {
        let n = self.with(py, |k| k.n());
        let x0 = vector_arg("x0", x0, Some((n, "n")))?;
        self.with(py, |k| k.set_state(&x0))
            .map_err(|e| to_pyerr(py, e))
    }

    /// Sets the state to zero.
    fn reset(&self, py: Python<'_>) {
        self.with(py, |k| k.reset());
    }

    /// The breakpoints, shape `(m + 1,)` (a copy).
    #[getter]
    fn breakpoints<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let b = self.with(py, |k| k.breakpoints().to_vec());
        vector_to_numpy(py, &b)
    }
    /// Sample time in seconds.
    #[getter]
    fn dt(&self, py: Python<'_>) -> f64 {
        self.with(py, |k| k.dt())
    }
    #[getter]
    fn n(&self, py: Python<'_>) -> usize {
        self.with(py, |k| k.n())
    }
    #[getter]
    fn nu(&self, py: Python<'_>) -> usize {
        self.with(py, |k| k.nu())
    }
    #[getter]
    fn ny(&self, py: Python<'_>) -> usize {
        self.with(py, |k| k.ny())
    }
    #[getter]
    fn nr(&self, py: Python<'_>) -> usize {
        self.with(py, |k| k.nr())
    }
}
