//! Simulation of the plant, eqs. (1)-(3): alone (`PlantSimulator`) or in closed loop with
//! the controller of eq. (4) (`ClosedLoop`). Inputs are held over each sample.

use fdcontrol_core::{
    ClosedLoop, LoopSeries, Plant, PlantMatrices, PlantSeries, PlantSimulator, Result as CoreResult,
};
use numpy::{PyArray1, PyArray2, PyReadonlyArray2, PyReadwriteArray2};
use pyo3::prelude::*;

use crate::controller::{PyDiscreteController, PyObserverController};
use crate::convert::{
    contiguous, float_arg, matrix_arg, method_arg, new_series, series_arg, slice_mut, vector_arg,
    vector_to_numpy, writable,
};
use crate::errors::{Failure, to_pyerr};
use crate::shared::Shared;

/// `(x, z, y)` of an open-loop run.
type PlantRun<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
);
/// `(x, xhat, z, y, u, r)` of a closed-loop run.
type LoopRun<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
);

/// The continuous LTI plant of eqs. (1)-(3), validated at construction.
#[pyclass(module = "fdcontrol._core", name = "Plant", frozen)]
pub struct PyPlant {
    inner: Plant,
}

#[pymethods]
impl PyPlant {
    /// The eleven matrices of eqs. (1)-(3), each a 2-D float64 array (zero-sized where a
    /// signal is absent).
    #[new]
    #[pyo3(signature = (*, a, b, bd, bf, c, d, dd, df, cz, dz, dzd))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        a: &Bound<'_, PyAny>,
        b: &Bound<'_, PyAny>,
        bd: &Bound<'_, PyAny>,
        bf: &Bound<'_, PyAny>,
        c: &Bound<'_, PyAny>,
        d: &Bound<'_, PyAny>,
        dd: &Bound<'_, PyAny>,
        df: &Bound<'_, PyAny>,
        cz: &Bound<'_, PyAny>,
        dz: &Bound<'_, PyAny>,
        dzd: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let m = PlantMatrices {
            a: matrix_arg("a", a)?,
            b: matrix_arg("b", b)?,
            bd: matrix_arg("bd", bd)?,
            bf: matrix_arg("bf", bf)?,
            c: matrix_arg("c", c)?,
            d: matrix_arg("d", d)?,
            dd: matrix_arg("dd", dd)?,
            df: matrix_arg("df", df)?,
            cz: matrix_arg("cz", cz)?,
            dz: matrix_arg("dz", dz)?,
            dzd: matrix_arg("dzd", dzd)?,
        };
        let inner = Plant::new(m).map_err(|e| to_pyerr(py, e))?;
        Ok(PyPlant { inner })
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
    fn nd(&self) -> usize {
        self.inner.nd()
    }
    #[getter]
    fn nf(&self) -> usize {
        self.inner.nf()
    }
    #[getter]
    fn ny(&self) -> usize {
        self.inner.ny()
    }
    #[getter]
    fn nz(&self) -> usize {
        self.inner.nz()
    }

    fn __repr__(&self) -> String {
        let p = &self.inner;
        format!(
            "Plant(n={}, nu={}, nd={}, nf={}, ny={}, nz={})",
            p.n(),
            p.nu(),
            p.nd(),
            p.nf(),
            p.ny(),
            p.nz()
        )
    }
}

/// Reads the input series `name` of `width` channels and exactly `rows` samples.
fn input_series<'py>(
    name: &str,
    obj: &Bound<'py, PyAny>,
    rows: usize,
    width: (usize, &str),
) -> PyResult<PyReadonlyArray2<'py, f64>> {
    series_arg(name, obj, Some((rows, "as `d`")), Some(width))
}

/// Open-loop simulation of the plant with `d`, `u`, `f` held over each sample of `dt`
/// seconds; the state starts at zero.
///
/// One object may be used from several Python threads: each call holds a lock on the
/// simulator for its whole duration, so calls run one after another (a `run` is never
/// interleaved with another call's samples) and a waiting call releases the GIL.
#[pyclass(module = "fdcontrol._core", name = "PlantSimulator", frozen)]
pub struct PyPlantSimulator {
    inner: Shared<PlantSimulator>,
}

/// `(n, nz, ny, nd, nu, nf)` of a plant.
fn plant_sizes(p: &Plant) -> [usize; 6] {
    [p.n(), p.nz(), p.ny(), p.nd(), p.nu(), p.nf()]
}

#[pymethods]
impl PyPlantSimulator {
    /// Simulator of `plant` at `dt` seconds: `method` "zoh" (exact) or "rk4" (one classical
    /// Runge-Kutta step per sample).
    #[new]
    fn new(
        py: Python<'_>,
        plant: &Bound<'_, PyPlant>,
        dt: &Bound<'_, PyAny>,
        method: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let dt = float_arg("dt", dt)?;
        let method = method_arg(method)?;
        let plant = plant.get().inner.clone();
        let inner = py
            .detach(|| PlantSimulator::new(plant, dt, method))
            .map_err(|e| to_pyerr(py, e))?;
        Ok(PyPlantSimulator {
            inner: Shared::new(inner),
        })
    }

    /// `N` samples: `d` `(N, nd)`, `u` `(N, nu)`, `f` `(N, nf)` in (any memory order), the
    /// series `(x, z, y)` of shapes `(N, n)`, `(N, nz)`, `(N, ny)` out, row `k` at `t_k`.
    /// The GIL is released while it runs; on error the state is unchanged.
    fn run<'py>(
        &self,
        py: Python<'py>,
        d: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
        f: &Bound<'py, PyAny>,
    ) -> PyResult<PlantRun<'py>> {
        let [n, nz, ny, nd, nu, nf] = self.inner.with(py, |sim| plant_sizes(sim.plant()));
        let d = series_arg("d", d, None, Some((nd, "nd")))?;
        let rows = d.as_array().nrows();
        let u = input_series("u", u, rows, (nu, "nu"))?;
        let f = input_series("f", f, rows, (nf, "nf"))?;
        let (d, u, f) = (d.as_array(), u.as_array(), f.as_array());
        let (x, z, y) = (
            new_series(py, rows, n)?,
            new_series(py, rows, nz)?,
            new_series(py, rows, ny)?,
        );
        let (mut x_rw, mut z_rw, mut y_rw) =
            (writable("x", &x)?, writable("z", &z)?, writable("y", &y)?);
        let mut out = PlantSeries {
            x: slice_mut("x", &mut x_rw)?,
            z: slice_mut("z", &mut z_rw)?,
            y: slice_mut("y", &mut y_rw)?,
        };
        py.detach(|| -> Result<_, Failure> {
            let (d, u, f) = (
                contiguous("d", &d)?,
                contiguous("u", &u)?,
                contiguous("f", &f)?,
            );
            let mut sim = self.inner.lock();
            let before = sim.state().to_vec();
            if let Err(err) = sim.run(rows, &d, &u, &f, &mut out) {
                sim.set_state(&before)?;
                return Err(err.into());
            }
            Ok(())
        })
        .map_err(|e| e.into_pyerr(py))?;
        drop((x_rw, z_rw, y_rw));
        Ok((x, z, y))
    }

    /// Current state `x[k]`, shape `(n,)` (a copy).
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let state = self.inner.with(py, |sim| sim.state().to_vec());
        vector_to_numpy(py, &state)
    }

    /// Sets the state to `x0`, shape `(n,)`, finite.
    fn set_state(&self, py: Python<'_>, x0: &Bound<'_, PyAny>) -> PyResult<()> {
        let n = self.inner.with(py, |sim| sim.plant().n());
        let x0 = vector_arg("x0", x0, Some((n, "n")))?;
        self.inner
            .with(py, |sim| sim.set_state(&x0))
            .map_err(|e| to_pyerr(py, e))
    }

    /// Sets the state to zero.
    fn reset(&self, py: Python<'_>) {
        self.inner.with(py, |sim| sim.reset());
    }

    /// Sample time in seconds.
    #[getter]
    fn dt(&self, py: Python<'_>) -> f64 {
        self.inner.with(py, |sim| sim.dt())
    }
}

/// Plant and controller in closed loop, sampled every `dt` seconds, `d` and `f` held over
/// each sample; the algebraic loop between `y` and `u` is solved exactly.
///
/// One object may be used from several Python threads (also through
/// `run_with_sensor_faults`): each call holds a lock on the loop for its whole duration, so
/// calls run one after another, each one whole, and a waiting call releases the GIL.
#[pyclass(module = "fdcontrol._core", name = "ClosedLoop", frozen)]
pub struct PyClosedLoop {
    pub(crate) inner: Shared<ClosedLoop>,
}

impl PyClosedLoop {
    fn from_runtime(inner: ClosedLoop) -> Self {
        PyClosedLoop {
            inner: Shared::new(inner),
        }
    }

    /// `(n, nz, ny, nu, nd, nf, nc, nr)` of the loop.
    pub(crate) fn sizes(&self, py: Python<'_>) -> [usize; 8] {
        self.inner.with(py, |lp| {
            let [n, nz, ny, nd, nu, nf] = plant_sizes(lp.plant());
            [n, nz, ny, nu, nd, nf, lp.nc(), loop_nr(lp)]
        })
    }
}

#[pymethods]
impl PyClosedLoop {
    /// Plant and continuous controller as one continuous system with state `[x; x̂]`,
    /// integrated by classical RK4 with step `dt` seconds. Both states start at zero.
    #[staticmethod]
    fn continuous(
        py: Python<'_>,
        plant: &Bound<'_, PyPlant>,
        controller: &Bound<'_, PyObserverController>,
        dt: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let dt = float_arg("dt", dt)?;
        let plant = plant.get().inner.clone();
        let controller = controller.get().inner.clone();
        let inner = py
            .detach(|| ClosedLoop::continuous(plant, controller, dt))
            .map_err(|e| to_pyerr(py, e))?;
        Ok(PyClosedLoop::from_runtime(inner))
    }

    /// Sampled-data loop: the plant discretised by exact ZOH at the controller's `dt`, and
    /// a copy of the discrete controller (its current state is the initial `x̂`; the plant
    /// state starts at zero).
    #[staticmethod]
    fn sampled(
        py: Python<'_>,
        plant: &Bound<'_, PyPlant>,
        controller: &Bound<'_, PyDiscreteController>,
    ) -> PyResult<Self> {
        let plant = plant.get().inner.clone();
        let controller = controller.get().snapshot(py);
        let inner = py
            .detach(|| ClosedLoop::sampled(plant, controller))
            .map_err(|e| to_pyerr(py, e))?;
        Ok(PyClosedLoop::from_runtime(inner))
    }

    /// `N` samples: `d` `(N, nd)` and `f` `(N, nf)` in (any memory order), the series
    /// `(x, xhat, z, y, u, r)` out, row `k` at `t_k`. The GIL is released while it runs; on
    /// error both states are unchanged.
    fn run<'py>(
        &self,
        py: Python<'py>,
        d: &Bound<'py, PyAny>,
        f: &Bound<'py, PyAny>,
    ) -> PyResult<LoopRun<'py>> {
        let [n, nz, ny, nu, nd, nf, nc, nr] = self.sizes(py);
        let d = series_arg("d", d, None, Some((nd, "nd")))?;
        let rows = d.as_array().nrows();
        let f = input_series("f", f, rows, (nf, "nf"))?;
        let (d, f) = (d.as_array(), f.as_array());
        let arrays = loop_arrays(py, rows, [n, nc, nz, ny, nu, nr])?;
        let mut guards = loop_guards(&arrays)?;
        let mut series = loop_series(&mut guards)?;
        py.detach(|| -> Result<_, Failure> {
            let (d, f) = (contiguous("d", &d)?, contiguous("f", &f)?);
            run_or_restore(&mut self.inner.lock(), |lp| {
                lp.run(rows, &d, &f, &mut series)
            })
        })
        .map_err(|e| e.into_pyerr(py))?;
        drop(guards);
        let [x, xhat, z, y, u, r] = arrays;
        Ok((x, xhat, z, y, u, r))
    }

    /// Plant state `x`, shape `(n,)` (a copy).
    #[getter]
    fn plant_state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let state = self.inner.with(py, |lp| lp.plant_state().to_vec());
        vector_to_numpy(py, &state)
    }

    /// Controller state `x̂`, shape `(nc,)` (a copy).
    #[getter]
    fn controller_state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let state = self.inner.with(py, |lp| lp.controller_state().to_vec());
        vector_to_numpy(py, &state)
    }

    /// Sets the plant state to `x0`, shape `(n,)`, finite.
    fn set_plant_state(&self, py: Python<'_>, x0: &Bound<'_, PyAny>) -> PyResult<()> {
        let n = self.inner.with(py, |lp| lp.plant().n());
        let x0 = vector_arg("x0", x0, Some((n, "n")))?;
        self.inner
            .with(py, |lp| lp.set_plant_state(&x0))
            .map_err(|e| to_pyerr(py, e))
    }

    /// Sets the controller state to `xhat0`, shape `(nc,)`, finite.
    fn set_controller_state(&self, py: Python<'_>, xhat0: &Bound<'_, PyAny>) -> PyResult<()> {
        let nc = self.inner.with(py, |lp| lp.nc());
        let xhat0 = vector_arg("xhat0", xhat0, Some((nc, "nc")))?;
        self.inner
            .with(py, |lp| lp.set_controller_state(&xhat0))
            .map_err(|e| to_pyerr(py, e))
    }

    /// Sets both states to zero.
    fn reset(&self, py: Python<'_>) {
        self.inner.with(py, |lp| lp.reset());
    }

    /// Sample time in seconds (the RK4 step of the continuous loop).
    #[getter]
    fn dt(&self, py: Python<'_>) -> f64 {
        self.inner.with(py, |lp| lp.dt())
    }

    /// Number of controller states `nc`.
    #[getter]
    fn nc(&self, py: Python<'_>) -> usize {
        self.inner.with(py, |lp| lp.nc())
    }
}

/// Number of residuals of the loop's controller (0 without one).
fn loop_nr(lp: &ClosedLoop) -> usize {
    match (lp.continuous_controller(), lp.discrete_controller()) {
        (Some(k), _) => k.nr(),
        (None, Some(k)) => k.nr(),
        (None, None) => 0,
    }
}

/// The series of a closed-loop run, in the order of [`LoopRun`] and [`LoopSeries`].
const LOOP_SERIES: [&str; 6] = ["x", "xhat", "z", "y", "u", "r"];

/// Zeroed `(rows, width)` arrays for the series `x, xhat, z, y, u, r` of a closed-loop run,
/// `widths` `[n, nc, nz, ny, nu, nr]`.
pub(crate) fn loop_arrays(
    py: Python<'_>,
    rows: usize,
    widths: [usize; 6],
) -> PyResult<[Bound<'_, PyArray2<f64>>; 6]> {
    let [x, xhat, z, y, u, r] = widths.map(|w| new_series(py, rows, w));
    Ok([x?, xhat?, z?, y?, u?, r?])
}

/// Exclusive write access to the arrays of [`loop_arrays`].
pub(crate) fn loop_guards<'py>(
    arrays: &[Bound<'py, PyArray2<f64>>; 6],
) -> PyResult<[PyReadwriteArray2<'py, f64>; 6]> {
    let [x, xhat, z, y, u, r] = std::array::from_fn(|i| writable(LOOP_SERIES[i], &arrays[i]));
    Ok([x?, xhat?, z?, y?, u?, r?])
}

/// The [`LoopSeries`] writing into the arrays behind `guards` (see [`loop_guards`]).
pub(crate) fn loop_series<'a>(
    guards: &'a mut [PyReadwriteArray2<'_, f64>; 6],
) -> PyResult<LoopSeries<'a>> {
    let [x, xhat, z, y, u, r] = guards;
    Ok(LoopSeries {
        x: slice_mut("x", x)?,
        xhat: slice_mut("xhat", xhat)?,
        z: slice_mut("z", z)?,
        y: slice_mut("y", y)?,
        u: slice_mut("u", u)?,
        r: slice_mut("r", r)?,
    })
}

/// Runs `run` on `lp`; on error puts both states back as they were.
pub(crate) fn run_or_restore(
    lp: &mut ClosedLoop,
    run: impl FnOnce(&mut ClosedLoop) -> CoreResult<()>,
) -> Result<(), Failure> {
    let plant_before = lp.plant_state().to_vec();
    let controller_before = lp.controller_state().to_vec();
    if let Err(err) = run(lp) {
        lp.set_plant_state(&plant_before)?;
        lp.set_controller_state(&controller_before)?;
        return Err(err.into());
    }
    Ok(())
}
