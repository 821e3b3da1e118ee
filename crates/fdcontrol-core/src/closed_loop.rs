//! Closed-loop simulation of the plant, eqs. (1)-(3), with the controller, eq. (4).
//!
//! The measurement and the control form an algebraic loop when both `D` (plant) and `d`
//! (controller) are non-zero: `y = C x + D u + Dd d + Df f` and `u = c x̂ + d y`. It is solved
//! exactly, `y = (I - D d)^{-1} (C x + D c x̂ + Dd d + Df f)`, with `I - D d` factored once at
//! construction.

use nalgebra::{DMatrix, DVector, Dyn, LU};

use crate::controller::{Controller, DiscreteController};
use crate::discretize::check_dt;
use crate::error::{CoreError, Result};
use crate::linalg::{check_finite, norm1};
use crate::matvec::Packed;
use crate::plant::{Plant, PlantKernels, PlantZoh};
use crate::rk4::Rk4;
use crate::sensor_faults::SensorFaults;
use crate::series::{check_len, check_sample, check_series, row, row_mut};

/// Smallest accepted reciprocal condition number of the algebraic-loop matrix `I - D d`
/// (plant `D`, controller `d`): below it the loop is called singular.
pub const ALGEBRAIC_LOOP_RCOND: f64 = 1e-12;

/// Solves the algebraic loop for `y` and `u` given the states and the exogenous inputs.
#[derive(Debug, Clone)]
struct LoopSolver {
    /// Plant `C`.
    c: Packed,
    /// Plant `D` times controller `c`.
    dc: Packed,
    /// Controller `c`.
    ck: Packed,
    /// Controller `d`.
    dk: Packed,
    /// LU factors of `I - D d`.
    lu: LU<f64, Dyn, Dyn>,
    rhs: DVector<f64>,
    /// Plant `D` times controller `d` (`ny x ny`), and whether it is exactly zero.
    dd: DMatrix<f64>,
    dd_packed: Packed,
    dd_zero: bool,
    /// Sensor gains `G` and the LU factors of `I - G D d` of the last faulty sample.
    mapped: Option<(Vec<f64>, LU<f64, Dyn, Dyn>)>,
}

/// What the sensors report: their true reading, or `G y + b` (see `sensor_faults`).
#[derive(Debug, Clone, Copy)]
enum Sensing<'a> {
    Nominal,
    Faulty { gain: &'a [f64], offset: &'a [f64] },
}

impl LoopSolver {
    /// Factors `I - D d`; a singular or badly conditioned (reciprocal one-norm condition below
    /// [`ALGEBRAIC_LOOP_RCOND`])
    /// matrix is a [`CoreError::Singular`] naming `"I - D*d"`.
    fn new(plant: &Plant, c: &DMatrix<f64>, d: &DMatrix<f64>) -> Result<Self> {
        let pm = plant.matrices();
        let ny = plant.ny();
        let dd = &pm.d * d;
        let lu = factor_loop("I - D*d", DMatrix::<f64>::identity(ny, ny) - &dd)?;
        Ok(LoopSolver {
            dd_packed: Packed::from_dmatrix(&dd),
            dd_zero: dd.iter().all(|v| *v == 0.0),
            dd,
            mapped: None,
            c: Packed::from_dmatrix(&pm.c),
            dc: Packed::from_dmatrix(&(&pm.d * c)),
            ck: Packed::from_dmatrix(c),
            dk: Packed::from_dmatrix(d),
            lu,
            rhs: DVector::zeros(ny),
        })
    }

    /// `y = (I - D d)^{-1} (C x + D c x̂ + e_y)` and `u = c x̂ + d y`, where
    /// `e_y = Dd d + Df f`.
    fn solve(&mut self, x: &[f64], xhat: &[f64], e_y: &[f64], y: &mut [f64], u: &mut [f64]) {
        let rhs = self.rhs.as_mut_slice();
        self.c.mul_to(x, rhs);
        self.dc.mul_add_to(xhat, rhs);
        for (ri, ei) in rhs.iter_mut().zip(e_y) {
            *ri += ei;
        }
        // `I - D d` was shown invertible at construction, so the solve succeeds.
        let _invertible = self.lu.solve_mut(&mut self.rhs);
        y.copy_from_slice(self.rhs.as_slice());
        self.ck.mul_to(xhat, u);
        self.dk.mul_add_to(y, u);
    }

    /// Factors `I - G D d` for the sensor gains `gain` unless the last factors are for them
    /// (or `D d = 0`); a singular matrix is a [`CoreError::Singular`] naming `"I - G*D*d"`.
    fn set_gain(&mut self, gain: &[f64]) -> Result<()> {
        if self.dd_zero || self.mapped.as_ref().is_some_and(|(g, _)| g == gain) {
            return Ok(());
        }
        let ny = gain.len();
        let m = DMatrix::from_fn(ny, ny, |i, j| {
            f64::from(u8::from(i == j)) - gain[i] * self.dd[(i, j)]
        });
        self.mapped = Some((gain.to_vec(), factor_loop("I - G*D*d", m)?));
        Ok(())
    }

    /// Solves the loop with what the sensors report (`y`), and writes the true reading into
    /// `reading` when one is asked for (a nominal sample reports it: `reading = y`).
    ///
    /// Faulty: `(I - G D d) y = G (C x + D c x̂ + e_y) + b`, after [`LoopSolver::set_gain`]
    /// for `G`; the true reading is `C x + D c x̂ + e_y + D d y`, its first two terms taken
    /// from the right-hand side before `G` scales it.
    #[allow(clippy::too_many_arguments)]
    fn solve_sensing(
        &mut self,
        x: &[f64],
        xhat: &[f64],
        e_y: &[f64],
        sensing: Sensing<'_>,
        y: &mut [f64],
        u: &mut [f64],
        mut reading: Option<&mut [f64]>,
    ) {
        let Sensing::Faulty { gain, offset } = sensing else {
            self.solve(x, xhat, e_y, y, u);
            if let Some(reading) = reading {
                reading.copy_from_slice(y);
            }
            return;
        };
        let rhs = self.rhs.as_mut_slice();
        self.c.mul_to(x, rhs);
        self.dc.mul_add_to(xhat, rhs);
        if let Some(reading) = reading.as_deref_mut() {
            reading.copy_from_slice(rhs);
        }
        for (((ri, ei), gi), bi) in rhs.iter_mut().zip(e_y).zip(gain).zip(offset) {
            *ri += ei;
            *ri = *gi * *ri + bi;
        }
        if let (false, Some((_, lu))) = (self.dd_zero, &self.mapped) {
            // `I - G D d` was shown invertible by `set_gain`, so the solve succeeds.
            let _invertible = lu.solve_mut(&mut self.rhs);
        }
        y.copy_from_slice(self.rhs.as_slice());
        self.ck.mul_to(xhat, u);
        self.dk.mul_add_to(y, u);
        if let Some(reading) = reading {
            self.dd_packed.mul_add_to(y, reading);
            for (ri, ei) in reading.iter_mut().zip(e_y) {
                *ri += ei;
            }
        }
    }
}

/// LU factors of the algebraic-loop matrix `m` named `what`; singular or badly conditioned
/// (reciprocal one-norm condition below [`ALGEBRAIC_LOOP_RCOND`]) is a
/// [`CoreError::Singular`].
fn factor_loop(what: &str, m: DMatrix<f64>) -> Result<LU<f64, Dyn, Dyn>> {
    check_finite(what, &m)?;
    let lu = m.clone().lu();
    let singular = || CoreError::Singular {
        what: what.to_owned(),
    };
    let inv = lu.try_inverse().ok_or_else(singular)?;
    let rcond = 1.0 / (norm1(&m) * norm1(&inv));
    if rcond.is_nan() || rcond < ALGEBRAIC_LOOP_RCOND {
        return Err(singular());
    }
    Ok(lu)
}

/// Packed copies of the continuous controller's matrices.
#[derive(Debug, Clone)]
struct ControllerKernels {
    a: Packed,
    b_u: Packed,
    b_y: Packed,
    c_r: Packed,
    d_ru: Packed,
    d_ry: Packed,
}

impl ControllerKernels {
    fn new(k: &Controller) -> Self {
        ControllerKernels {
            a: Packed::from_dmatrix(k.a()),
            b_u: Packed::from_dmatrix(k.b_u()),
            b_y: Packed::from_dmatrix(k.b_y()),
            c_r: Packed::from_dmatrix(k.c_r()),
            d_ru: Packed::from_dmatrix(k.d_ru()),
            d_ry: Packed::from_dmatrix(k.d_ry()),
        }
    }

    /// Residual `r = c_r x̂ + d_ru u + d_ry y`, eq. (4).
    fn residual(&self, xhat: &[f64], u: &[f64], y: &[f64], r: &mut [f64]) {
        self.c_r.mul_to(xhat, r);
        self.d_ru.mul_add_to(u, r);
        self.d_ry.mul_add_to(y, r);
    }
}

/// The two ways of closing the loop.
#[derive(Debug, Clone)]
enum Mode {
    /// Plant and continuous controller as one continuous system with state `[x; x̂]`,
    /// integrated by classical RK4.
    Continuous {
        controller: Controller,
        kernels: ControllerKernels,
        rk4: Rk4,
        /// `[x; x̂]`.
        state: Vec<f64>,
        /// `Bd d + Bf f` for the current sample.
        e_x: Vec<f64>,
        /// Measurement and control at a stage.
        y: Vec<f64>,
        u: Vec<f64>,
    },
    /// Plant discretised by exact ZOH, discrete controller.
    Sampled {
        controller: DiscreteController,
        zoh: PlantZoh,
        state: Vec<f64>,
        next: Vec<f64>,
        u: Vec<f64>,
    },
}

/// Output series of a closed-loop run, row-major and sample-major, `N` rows each; row `k`
/// holds the values at `t_k`, before the step.
#[derive(Debug)]
pub struct LoopSeries<'a> {
    /// Plant states, `N x n`.
    pub x: &'a mut [f64],
    /// Controller states, `N x nc`.
    pub xhat: &'a mut [f64],
    /// Regulated outputs, `N x nz`.
    pub z: &'a mut [f64],
    /// Measurements, `N x ny`.
    pub y: &'a mut [f64],
    /// Controls, `N x nu`.
    pub u: &'a mut [f64],
    /// Residuals, `N x nr`.
    pub r: &'a mut [f64],
}

/// Owned storage for the series of a closed-loop run (see [`LoopSeries`]).
#[derive(Debug, Clone, PartialEq)]
pub struct LoopTrace {
    /// Number of samples `N`.
    pub n_samples: usize,
    /// Plant states, `N x n`.
    pub x: Vec<f64>,
    /// Controller states, `N x nc`.
    pub xhat: Vec<f64>,
    /// Regulated outputs, `N x nz`.
    pub z: Vec<f64>,
    /// Measurements, `N x ny`.
    pub y: Vec<f64>,
    /// Controls, `N x nu`.
    pub u: Vec<f64>,
    /// Residuals, `N x nr`.
    pub r: Vec<f64>,
}

impl LoopTrace {
    /// Mutable views for [`ClosedLoop::run`].
    pub fn series(&mut self) -> LoopSeries<'_> {
        LoopSeries {
            x: &mut self.x,
            xhat: &mut self.xhat,
            z: &mut self.z,
            y: &mut self.y,
            u: &mut self.u,
            r: &mut self.r,
        }
    }
}

/// Plant and controller in closed loop, sampled every `dt` seconds.
///
/// The exogenous inputs `d[k]` and `f[k]` are held over `[t_k, t_k + dt)`. The plant state
/// starts at zero; the controller state starts at zero in the continuous mode and keeps the
/// discrete controller's current state (zero for a new one) in the sampled-data mode. Work
/// buffers are allocated at construction; a run allocates nothing.
#[derive(Debug, Clone)]
pub struct ClosedLoop {
    plant: Plant,
    kernels: PlantKernels,
    solver: LoopSolver,
    dt: f64,
    /// `Dd d + Df f` for the current sample.
    e_y: Vec<f64>,
    mode: Mode,
}

impl ClosedLoop {
    /// Continuous loop: plant and continuous controller integrated together by classical
    /// RK4 with step `dt` seconds; the algebraic loop is solved at every stage.
    pub fn continuous(plant: Plant, controller: Controller, dt: f64) -> Result<Self> {
        check_dt(dt)?;
        check_compatible(&plant, controller.n(), controller.nu(), controller.ny())?;
        let solver = LoopSolver::new(&plant, controller.c(), controller.d())?;
        let dim = plant.n() + controller.n();
        let mode = Mode::Continuous {
            kernels: ControllerKernels::new(&controller),
            rk4: Rk4::new(dim),
            state: vec![0.0; dim],
            e_x: vec![0.0; plant.n()],
            y: vec![0.0; plant.ny()],
            u: vec![0.0; plant.nu()],
            controller,
        };
        Ok(Self::assemble(plant, solver, dt, mode))
    }

    /// Sampled-data loop: the plant discretised by exact ZOH at the controller's `dt` with
    /// `[d, u, f]` held, and the discrete controller. At each sample the algebraic loop
    /// `y[k] = C x[k] + D u[k] + Dd d[k] + Df f[k]`, `u[k] = c x̂[k] + d y[k]` is solved.
    pub fn sampled(plant: Plant, controller: DiscreteController) -> Result<Self> {
        check_compatible(&plant, controller.n(), controller.nu(), controller.ny())?;
        let solver = LoopSolver::new(&plant, controller.c(), controller.d())?;
        let dt = controller.dt();
        let mode = Mode::Sampled {
            zoh: PlantZoh::new(&plant, dt)?,
            state: vec![0.0; plant.n()],
            next: vec![0.0; plant.n()],
            u: vec![0.0; plant.nu()],
            controller,
        };
        Ok(Self::assemble(plant, solver, dt, mode))
    }

    fn assemble(plant: Plant, solver: LoopSolver, dt: f64, mode: Mode) -> Self {
        ClosedLoop {
            kernels: PlantKernels::new(&plant),
            e_y: vec![0.0; plant.ny()],
            plant,
            solver,
            dt,
            mode,
        }
    }

    /// Runs `n_samples` samples with the disturbance `d` (`N x nd`) and faults `f`
    /// (`N x nf`), row-major, and writes the series of `out`.
    ///
    /// Lengths are checked first. A non-finite input sample stops the run with a
    /// [`CoreError::NonFinite`] naming `"d"` or `"f"`, the sample (row) and the channel;
    /// earlier rows are written and the states are those at the bad sample.
    pub fn run(
        &mut self,
        n_samples: usize,
        d: &[f64],
        f: &[f64],
        out: &mut LoopSeries<'_>,
    ) -> Result<()> {
        self.check_run(n_samples, d, f, out)?;
        for k in 0..n_samples {
            self.sample_row(k, d, f, out, Sensing::Nominal, None)?;
        }
        Ok(())
    }

    /// Runs as [`ClosedLoop::run`] with the sensor faults `faults` acting on what the sensors
    /// report (module `sensor_faults`): `out.y` holds the reported measurements, the ones the
    /// controller sees, and `reading` (`N x ny`) the true sensor readings, so that the
    /// additive sensor fault is `y - reading`.
    ///
    /// `faults` continues from its current sample. A fault whose onset lies past the run's
    /// end, a fault set for another number of sensors, or a singular `I - G D d` is an error
    /// before that sample is run. Factoring `I - G D d` when the gains change allocates.
    pub fn run_with_sensor_faults(
        &mut self,
        n_samples: usize,
        d: &[f64],
        f: &[f64],
        faults: &mut SensorFaults,
        out: &mut LoopSeries<'_>,
        reading: &mut [f64],
    ) -> Result<()> {
        let ny = self.plant.ny();
        self.check_run(n_samples, d, f, out)?;
        check_series("reading", reading.len(), n_samples, ny, "ny")?;
        check_len("faults gain", faults.gain().len(), ny, "ny")?;
        faults.check_horizon(faults.sample().saturating_add(n_samples))?;
        for k in 0..n_samples {
            let sensing = if faults.prepare() {
                self.solver.set_gain(faults.gain())?;
                Sensing::Faulty {
                    gain: faults.gain(),
                    offset: faults.offset(),
                }
            } else {
                Sensing::Nominal
            };
            self.sample_row(k, d, f, out, sensing, Some(row_mut(reading, k, ny)))?;
            faults.record(row(out.y, k, ny));
        }
        Ok(())
    }

    /// Checks the lengths of a run's inputs and outputs.
    fn check_run(
        &self,
        n_samples: usize,
        d: &[f64],
        f: &[f64],
        out: &LoopSeries<'_>,
    ) -> Result<()> {
        let dims = self.dims();
        check_series("d", d.len(), n_samples, self.plant.nd(), "nd")?;
        check_series("f", f.len(), n_samples, self.plant.nf(), "nf")?;
        check_series("x", out.x.len(), n_samples, dims.n, "n")?;
        check_series("xhat", out.xhat.len(), n_samples, dims.nc, "nc")?;
        check_series("z", out.z.len(), n_samples, dims.nz, "nz")?;
        check_series("y", out.y.len(), n_samples, dims.ny, "ny")?;
        check_series("u", out.u.len(), n_samples, dims.nu, "nu")?;
        check_series("r", out.r.len(), n_samples, dims.nr, "nr")
    }

    /// Checks row `k` of the inputs and runs it into row `k` of `out` (and the true sensor
    /// reading into `reading`, when given).
    fn sample_row(
        &mut self,
        k: usize,
        d: &[f64],
        f: &[f64],
        out: &mut LoopSeries<'_>,
        sensing: Sensing<'_>,
        reading: Option<&mut [f64]>,
    ) -> Result<()> {
        let (nd, nf) = (self.plant.nd(), self.plant.nf());
        let dims = self.dims();
        let (dk, fk) = (row(d, k, nd), row(f, k, nf));
        check_sample("d", k, dk)?;
        check_sample("f", k, fk)?;
        let rows = SampleRows {
            x: row_mut(out.x, k, dims.n),
            xhat: row_mut(out.xhat, k, dims.nc),
            z: row_mut(out.z, k, dims.nz),
            y: row_mut(out.y, k, dims.ny),
            u: row_mut(out.u, k, dims.nu),
            r: row_mut(out.r, k, dims.nr),
            reading,
        };
        self.sample(dk, fk, rows, sensing)
    }

    /// Allocates a trace for `n_samples` samples and runs into it (see [`ClosedLoop::run`]).
    pub fn simulate(&mut self, n_samples: usize, d: &[f64], f: &[f64]) -> Result<LoopTrace> {
        let mut trace = self.trace(n_samples)?;
        self.run(n_samples, d, f, &mut trace.series())?;
        Ok(trace)
    }

    /// Zeroed storage for a run of `n_samples` samples.
    pub fn trace(&self, n_samples: usize) -> Result<LoopTrace> {
        let dims = self.dims();
        let alloc = |width: usize| -> Result<Vec<f64>> {
            let too_many = || {
                CoreError::parameter(
                    "n_samples",
                    n_samples as f64,
                    "the trace cannot be allocated",
                )
            };
            let len = n_samples.checked_mul(width).ok_or_else(too_many)?;
            let mut v = Vec::new();
            v.try_reserve_exact(len).map_err(|_| too_many())?;
            v.resize(len, 0.0);
            Ok(v)
        };
        Ok(LoopTrace {
            n_samples,
            x: alloc(dims.n)?,
            xhat: alloc(dims.nc)?,
            z: alloc(dims.nz)?,
            y: alloc(dims.ny)?,
            u: alloc(dims.nu)?,
            r: alloc(dims.nr)?,
        })
    }

    /// Writes the values at `t_k` and advances one sample; inputs are checked by the caller.
    fn sample(
        &mut self,
        d: &[f64],
        f: &[f64],
        out: SampleRows<'_>,
        sensing: Sensing<'_>,
    ) -> Result<()> {
        let np = self.plant.n();
        let pk = &self.kernels;
        let solver = &mut self.solver;
        let e_y = &mut self.e_y;
        pk.exogenous_y(d, f, e_y);
        match &mut self.mode {
            Mode::Continuous {
                kernels,
                rk4,
                state,
                e_x,
                y,
                u,
                ..
            } => {
                pk.exogenous_x(d, f, e_x);
                let (x, xhat) = state.split_at(np);
                solver.solve_sensing(x, xhat, e_y, sensing, out.y, out.u, out.reading);
                kernels.residual(xhat, out.u, out.y, out.r);
                pk.regulated(x, d, out.u, out.z);
                out.x.copy_from_slice(x);
                out.xhat.copy_from_slice(xhat);
                rk4.step(state, self.dt, |s, ds| {
                    let (x, xhat) = s.split_at(np);
                    let (dx, dxhat) = ds.split_at_mut(np);
                    solver.solve_sensing(x, xhat, e_y, sensing, y, u, None);
                    pk.a.mul_to(x, dx);
                    pk.b.mul_add_to(u, dx);
                    for (di, ei) in dx.iter_mut().zip(e_x.iter()) {
                        *di += ei;
                    }
                    kernels.a.mul_to(xhat, dxhat);
                    kernels.b_u.mul_add_to(u, dxhat);
                    kernels.b_y.mul_add_to(y, dxhat);
                })?;
            }
            Mode::Sampled {
                controller,
                zoh,
                state,
                next,
                u,
            } => {
                let xhat = controller.state();
                solver.solve_sensing(state, xhat, e_y, sensing, out.y, u, out.reading);
                out.x.copy_from_slice(state);
                out.xhat.copy_from_slice(controller.state());
                controller.advance(out.y, out.u, out.r);
                pk.regulated(state, d, out.u, out.z);
                zoh.advance(state, d, out.u, f, next);
                state.copy_from_slice(next);
            }
        }
        Ok(())
    }

    /// Plant state `x` (length `n`).
    pub fn plant_state(&self) -> &[f64] {
        match &self.mode {
            Mode::Continuous { state, .. } => &state[..self.plant.n()],
            Mode::Sampled { state, .. } => state,
        }
    }

    /// Controller state `x̂` (length `nc`).
    pub fn controller_state(&self) -> &[f64] {
        match &self.mode {
            Mode::Continuous { state, .. } => &state[self.plant.n()..],
            Mode::Sampled { controller, .. } => controller.state(),
        }
    }

    /// Sets the plant state to `x0` (length `n`, finite).
    pub fn set_plant_state(&mut self, x0: &[f64]) -> Result<()> {
        let np = self.plant.n();
        check_len("x0", x0.len(), np, "n")?;
        check_sample("x0", 0, x0)?;
        match &mut self.mode {
            Mode::Continuous { state, .. } => state[..np].copy_from_slice(x0),
            Mode::Sampled { state, .. } => state.copy_from_slice(x0),
        }
        Ok(())
    }

    /// Sets the controller state to `xhat0` (length `nc`, finite).
    pub fn set_controller_state(&mut self, xhat0: &[f64]) -> Result<()> {
        let np = self.plant.n();
        let nc = self.dims().nc;
        check_len("xhat0", xhat0.len(), nc, "nc")?;
        check_sample("xhat0", 0, xhat0)?;
        match &mut self.mode {
            Mode::Continuous { state, .. } => state[np..].copy_from_slice(xhat0),
            Mode::Sampled { controller, .. } => controller.set_state(xhat0)?,
        }
        Ok(())
    }

    /// Sets both states to zero.
    pub fn reset(&mut self) {
        match &mut self.mode {
            Mode::Continuous { state, .. } => state.fill(0.0),
            Mode::Sampled {
                state, controller, ..
            } => {
                state.fill(0.0);
                controller.reset();
            }
        }
    }

    /// The plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The continuous controller, in the continuous mode.
    pub fn continuous_controller(&self) -> Option<&Controller> {
        match &self.mode {
            Mode::Continuous { controller, .. } => Some(controller),
            Mode::Sampled { .. } => None,
        }
    }

    /// The discrete controller, in the sampled-data mode.
    pub fn discrete_controller(&self) -> Option<&DiscreteController> {
        match &self.mode {
            Mode::Continuous { .. } => None,
            Mode::Sampled { controller, .. } => Some(controller),
        }
    }

    /// Sample time in seconds (the RK4 step in the continuous mode).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Number of controller states `nc`.
    pub fn nc(&self) -> usize {
        self.dims().nc
    }

    /// Widths of the output series.
    fn dims(&self) -> LoopDims {
        let p = &self.plant;
        let (nc, nr) = match &self.mode {
            Mode::Continuous { controller, .. } => (controller.n(), controller.nr()),
            Mode::Sampled { controller, .. } => (controller.n(), controller.nr()),
        };
        LoopDims {
            n: p.n(),
            nc,
            nz: p.nz(),
            ny: p.ny(),
            nu: p.nu(),
            nr,
        }
    }
}

/// Widths of the closed-loop series.
#[derive(Debug, Clone, Copy)]
struct LoopDims {
    n: usize,
    nc: usize,
    nz: usize,
    ny: usize,
    nu: usize,
    nr: usize,
}

/// Row `k` of every output series, and of the true sensor readings when they are kept.
struct SampleRows<'a> {
    x: &'a mut [f64],
    xhat: &'a mut [f64],
    z: &'a mut [f64],
    y: &'a mut [f64],
    u: &'a mut [f64],
    r: &'a mut [f64],
    reading: Option<&'a mut [f64]>,
}

/// The controller's `nu` and `ny` must be the plant's.
fn check_compatible(plant: &Plant, nc: usize, nu: usize, ny: usize) -> Result<()> {
    if nu != plant.nu() {
        return Err(CoreError::shape(
            "controller b_u",
            nc,
            nu,
            format!("{nc}x{} (nu of the plant's b)", plant.nu()),
        ));
    }
    if ny != plant.ny() {
        return Err(CoreError::shape(
            "controller b_y",
            nc,
            ny,
            format!("{nc}x{} (ny of the plant's c)", plant.ny()),
        ));
    }
    Ok(())
}
