//! The observer-controller of eq. (4): `ObserverController` (continuous time) and
//! `DiscreteController` (the sampled runtime, stepped per sample or run over a batch).

use fdcontrol_core::{Controller, ControllerMatrices, DiscreteController, OpenLoopController};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

use crate::convert::{
    contiguous, float_arg, matrix_arg, matrix_to_numpy, method_arg, new_series, series_arg,
    slice_mut, vector_arg, vector_to_numpy, writable,
};
use crate::errors::{Failure, to_pyerr};
use crate::shared::Shared;

/// `(u, r)` as two new 2-D numpy arrays.
type SeriesPair<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>);
/// `(u, r)` of one sample as two new 1-D numpy arrays.
type SamplePair<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// Reads the eight matrices of eq. (4), each a 2-D float64 array named as the argument.
#[allow(clippy::too_many_arguments)]
fn read_matrices(
    a: &Bound<'_, PyAny>,
    b_u: &Bound<'_, PyAny>,
    b_y: &Bound<'_, PyAny>,
    c: &Bound<'_, PyAny>,
    d: &Bound<'_, PyAny>,
    c_r: &Bound<'_, PyAny>,
    d_ru: &Bound<'_, PyAny>,
    d_ry: &Bound<'_, PyAny>,
) -> PyResult<ControllerMatrices> {
    Ok(ControllerMatrices {
        a: matrix_arg("a", a)?,
        b_u: matrix_arg("b_u", b_u)?,
        b_y: matrix_arg("b_y", b_y)?,
        c: matrix_arg("c", c)?,
        d: matrix_arg("d", d)?,
        c_r: matrix_arg("c_r", c_r)?,
        d_ru: matrix_arg("d_ru", d_ru)?,
        d_ry: matrix_arg("d_ry", d_ry)?,
    })
}

/// Continuous-time observer-controller of eq. (4), time in seconds.
#[pyclass(module = "fdcontrol._core", name = "ObserverController", frozen)]
pub struct PyObserverController {
    pub(crate) inner: Controller,
}

#[pymethods]
impl PyObserverController {
    /// Validates the eight matrices of eq. (4) (2-D float64, consistent shapes, finite).
    #[new]
    #[pyo3(signature = (*, a, b_u, b_y, c, d, c_r, d_ru, d_ry))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        a: &Bound<'_, PyAny>,
        b_u: &Bound<'_, PyAny>,
        b_y: &Bound<'_, PyAny>,
        c: &Bound<'_, PyAny>,
        d: &Bound<'_, PyAny>,
        c_r: &Bound<'_, PyAny>,
        d_ru: &Bound<'_, PyAny>,
        d_ry: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let m = read_matrices(a, b_u, b_y, c, d, c_r, d_ru, d_ry)?;
        let inner = Controller::new(m).map_err(|e| to_pyerr(py, e))?;
        Ok(PyObserverController { inner })
    }

    /// The sampled runtime at `dt` seconds, inputs `u[k]`, `y[k]` held over each sample:
    /// `method` "zoh" (exact) or "rk4" (one classical Runge-Kutta step).
    fn discretize(
        &self,
        py: Python<'_>,
        dt: &Bound<'_, PyAny>,
        method: &Bound<'_, PyAny>,
    ) -> PyResult<PyDiscreteController> {
        let dt = float_arg("dt", dt)?;
        let method = method_arg(method)?;
        let inner = py
            .detach(|| self.inner.discretize(dt, method))
            .map_err(|e| to_pyerr(py, e))?;
        Ok(PyDiscreteController::from_runtime(inner))
    }

    #[getter]
    fn a<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix_to_numpy(py, self.inner.a())
    }
    #[getter]
    fn b_u<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix_to_numpy(py, self.inner.b_u())
    }
    #[getter]
    fn b_y<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix_to_numpy(py, self.inner.b_y())
    }
    #[getter]
    fn c<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix_to_numpy(py, self.inner.c())
    }
    #[getter]
    fn d<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix_to_numpy(py, self.inner.d())
    }
    #[getter]
    fn c_r<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix_to_numpy(py, self.inner.c_r())
    }
    #[getter]
    fn d_ru<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix_to_numpy(py, self.inner.d_ru())
    }
    #[getter]
    fn d_ry<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix_to_numpy(py, self.inner.d_ry())
    }
    #[getter]
    fn n(&self) -> usize {
        self.inner.n()
    }
    #[getter]
    fn nu(&self) -> usize {
        self.inner.nu()
    }
    #[getter]
    fn ny(&self) -> usize {
        self.inner.ny()
    }
    #[getter]
    fn nr(&self) -> usize {
        self.inner.nr()
    }

    fn __repr__(&self) -> String {
        let k = &self.inner;
        format!(
            "ObserverController(n={}, nu={}, ny={}, nr={})",
            k.n(),
            k.nu(),
            k.ny(),
            k.nr()
        )
    }
}

/// The sampled observer-controller: `u[k] = c x̂[k] + d y[k]`,
/// `r[k] = c_r x̂[k] + d_ru u[k] + d_ry y[k]`, `x̂[k+1] = Ad x̂[k] + Bud u[k] + Byd y[k]`.
///
/// One object may be used from several Python threads: each call holds a lock on the
/// runtime for its whole duration, so calls run one after another (a `run` is never
/// interleaved with another call's samples) and a waiting call releases the GIL.
#[pyclass(module = "fdcontrol._core", name = "DiscreteController", frozen)]
pub struct PyDiscreteController {
    inner: Shared<DiscreteController>,
}

impl PyDiscreteController {
    fn from_runtime(inner: DiscreteController) -> Self {
        PyDiscreteController {
            inner: Shared::new(inner),
        }
    }

    fn with<R: Send>(
        &self,
        py: Python<'_>,
        work: impl FnOnce(&mut DiscreteController) -> R + Send,
    ) -> R {
        self.inner.with(py, work)
    }

    /// A copy of the runtime, state included.
    pub(crate) fn snapshot(&self, py: Python<'_>) -> DiscreteController {
        self.with(py, |k| k.clone())
    }
}

#[pymethods]
impl PyDiscreteController {
    /// Builds the runtime from discrete matrices (`a = Ad`, `b_u = Bud`, `b_y = Byd`) and
    /// the sample time `dt` seconds; the state starts at zero.
    #[new]
    #[pyo3(signature = (*, a, b_u, b_y, c, d, c_r, d_ru, d_ry, dt))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        a: &Bound<'_, PyAny>,
        b_u: &Bound<'_, PyAny>,
        b_y: &Bound<'_, PyAny>,
        c: &Bound<'_, PyAny>,
        d: &Bound<'_, PyAny>,
        c_r: &Bound<'_, PyAny>,
        d_ru: &Bound<'_, PyAny>,
        d_ry: &Bound<'_, PyAny>,
        dt: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let m = read_matrices(a, b_u, b_y, c, d, c_r, d_ru, d_ry)?;
        let dt = float_arg("dt", dt)?;
        let inner = DiscreteController::new(m, dt).map_err(|e| to_pyerr(py, e))?;
        Ok(PyDiscreteController::from_runtime(inner))
    }

    /// One sample: `y` of shape `(ny,)` in, `(u, r)` of shapes `(nu,)`, `(nr,)` out; the
    /// state moves to `x̂[k+1]`. On error the state is unchanged.
    fn step<'py>(&self, py: Python<'py>, y: &Bound<'py, PyAny>) -> PyResult<SamplePair<'py>> {
        let (ny, nu, nr) = self.with(py, |k| (k.ny(), k.nu(), k.nr()));
        let y = vector_arg("y", y, Some((ny, "ny")))?;
        let (mut u, mut r) = (vec![0.0; nu], vec![0.0; nr]);
        self.with(py, |k| k.step(&y, &mut u, &mut r))
            .map_err(|e| to_pyerr(py, e))?;
        Ok((vector_to_numpy(py, &u), vector_to_numpy(py, &r)))
    }

    /// `N` samples: `y` of shape `(N, ny)` (any memory order) in, `(u, r)` of shapes
    /// `(N, nu)`, `(N, nr)` out; the GIL is released while it runs. The state carries over
    /// to the next call; on error (a non-finite sample) it is unchanged.
    fn run<'py>(&self, py: Python<'py>, y: &Bound<'py, PyAny>) -> PyResult<SeriesPair<'py>> {
        let (ny, nu, nr) = self.with(py, |k| (k.ny(), k.nu(), k.nr()));
        let y = series_arg("y", y, None, Some((ny, "ny")))?;
        let view = y.as_array();
        let rows = view.nrows();
        let (u, r) = (new_series(py, rows, nu)?, new_series(py, rows, nr)?);
        let (mut u_rw, mut r_rw) = (writable("u", &u)?, writable("r", &r)?);
        let (u_out, r_out) = (slice_mut("u", &mut u_rw)?, slice_mut("r", &mut r_rw)?);
        py.detach(|| -> Result<_, Failure> {
            let y = contiguous("y", &view)?;
            let mut k = self.inner.lock();
            let before = k.state().to_vec();
            if let Err(err) = k.run(&y, u_out, r_out) {
                k.set_state(&before)?;
                return Err(err.into());
            }
            Ok(())
        })
        .map_err(|e| e.into_pyerr(py))?;
        drop((u_rw, r_rw));
        Ok((u, r))
    }

    /// `N` samples open loop: `y` of shape `(N, ny)` and the applied controls `u_in` of
    /// shape `(N, nu)` in (they drive the observer and the residuals), the controller's own
    /// `u` and `r` of shapes `(N, nu)`, `(N, nr)` out (`fdcontrol_core::OpenLoopController`);
    /// the GIL is released while it runs. It starts from the current state and leaves the
    /// state where the run ends; on error (a non-finite sample) the state is unchanged.
    fn run_open_loop<'py>(
        &self,
        py: Python<'py>,
        y: &Bound<'py, PyAny>,
        u_in: &Bound<'py, PyAny>,
    ) -> PyResult<SeriesPair<'py>> {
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
        let (u, r) = (new_series(py, rows, nu)?, new_series(py, rows, nr)?);
        let (mut u_rw, mut r_rw) = (writable("u", &u)?, writable("r", &r)?);
        let (u_out, r_out) = (slice_mut("u", &mut u_rw)?, slice_mut("r", &mut r_rw)?);
        py.detach(|| -> Result<_, Failure> {
            let y = contiguous("y", &y_view)?;
            let u_in = contiguous("u_in", &u_view)?;
            let mut k = self.inner.lock();
            let mut open = OpenLoopController::new(&k)?;
            open.set_state(k.state())?;
            open.run(&y, &u_in, u_out, r_out)?;
            k.set_state(open.state())?;
            Ok(())
        })
        .map_err(|e| e.into_pyerr(py))?;
        drop((u_rw, r_rw));
        Ok((u, r))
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

    /// Sample time in seconds.
    #[getter]
    fn dt(&self, py: Python<'_>) -> f64 {
        self.with(py, |k| k.dt())
    }
    #[getter]
    fn a<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix_to_numpy(py, &self.with(py, |k| k.a().clone()))
    }
    #[getter]
    fn b_u<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix_to_numpy(py, &self.with(py, |k| k.b_u().clone()))
    }
    #[getter]
    fn b_y<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix_to_numpy(py, &self.with(py, |k| k.b_y().clone()))
    }
    #[getter]
    fn c<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix_to_numpy(py, &self.with(py, |k| k.c().clone()))
    }
    #[getter]
    fn d<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix_to_numpy(py, &self.with(py, |k| k.d().clone()))
    }
    #[getter]
    fn c_r<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix_to_numpy(py, &self.with(py, |k| k.c_r().clone()))
    }
    #[getter]
    fn d_ru<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix_to_numpy(py, &self.with(py, |k| k.d_ru().clone()))
    }
    #[getter]
    fn d_ry<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix_to_numpy(py, &self.with(py, |k| k.d_ry().clone()))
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

    fn __repr__(&self, py: Python<'_>) -> String {
        let k = self.snapshot(py);
        format!(
            "DiscreteController(n={}, nu={}, ny={}, nr={}, dt={})",
            k.n(),
            k.nu(),
            k.ny(),
            k.nr(),
            k.dt()
        )
    }
}
