//! The continuous LTI plant of eqs. (1)-(3) and its open-loop simulation.
//!
//! ```text
//! x' = A x + Bd d + B u + Bf f        (1)
//! z  = Cz x + Dzd d + Dz u            (2)
//! y  = C x + Dd d + D u + Df f        (3)
//! ```
//!
//! Signals: `d` disturbance (`nd`), `u` control (`nu`), `f` faults (`nf`), `z` regulated
//! output (`nz`), `y` measurement (`ny`); `n` states. Time in seconds.

use nalgebra::DMatrix;

use crate::discretize::{Discretization, check_dt, discretize};
use crate::error::Result;
use crate::linalg::{check_finite, check_shape, check_work_size};
use crate::matvec::Packed;
use crate::rk4::Rk4;
use crate::series::{check_len, check_sample, check_series, row, row_mut};

/// The eleven matrices of eqs. (1)-(3), snake-case names of the paper's symbols.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantMatrices {
    /// `A`, `n x n`.
    pub a: DMatrix<f64>,
    /// `B` (control input), `n x nu`.
    pub b: DMatrix<f64>,
    /// `Bd` (disturbance input), `n x nd`.
    pub bd: DMatrix<f64>,
    /// `Bf` (fault input), `n x nf`.
    pub bf: DMatrix<f64>,
    /// `C` (measurement), `ny x n`.
    pub c: DMatrix<f64>,
    /// `D` (measurement feedthrough of `u`), `ny x nu`.
    pub d: DMatrix<f64>,
    /// `Dd` (measurement feedthrough of `d`), `ny x nd`.
    pub dd: DMatrix<f64>,
    /// `Df` (measurement feedthrough of `f`), `ny x nf`.
    pub df: DMatrix<f64>,
    /// `Cz` (regulated output), `nz x n`.
    pub cz: DMatrix<f64>,
    /// `Dz` (regulated feedthrough of `u`), `nz x nu`.
    pub dz: DMatrix<f64>,
    /// `Dzd` (regulated feedthrough of `d`), `nz x nd`.
    pub dzd: DMatrix<f64>,
}

/// A validated plant, eqs. (1)-(3).
///
/// Dimensions are read off `A` (`n`), `B` (`nu`), `Bd` (`nd`), `Bf` (`nf`), `C` (`ny`) and
/// `Cz` (`nz`); every other matrix is checked against them. Any dimension but `n` may be 0.
#[derive(Debug, Clone, PartialEq)]
pub struct Plant {
    m: PlantMatrices,
}

impl Plant {
    /// Validates shapes and finiteness; errors name the matrix and its expected shape.
    pub fn new(m: PlantMatrices) -> Result<Self> {
        let n = m.a.nrows();
        let (nu, nd, nf) = (m.b.ncols(), m.bd.ncols(), m.bf.ncols());
        let (ny, nz) = (m.c.nrows(), m.cz.nrows());
        let shapes = [
            ("a", &m.a, n, n, "n x n, square"),
            ("b", &m.b, n, nu, "n x nu"),
            ("bd", &m.bd, n, nd, "n x nd"),
            ("bf", &m.bf, n, nf, "n x nf"),
            ("c", &m.c, ny, n, "ny x n"),
            ("d", &m.d, ny, nu, "ny x nu"),
            ("dd", &m.dd, ny, nd, "ny x nd"),
            ("df", &m.df, ny, nf, "ny x nf"),
            ("cz", &m.cz, nz, n, "nz x n"),
            ("dz", &m.dz, nz, nu, "nz x nu"),
            ("dzd", &m.dzd, nz, nd, "nz x nd"),
        ];
        for (name, mat, rows, cols, meaning) in shapes {
            check_shape(name, mat, rows, cols, &format!("{rows}x{cols} ({meaning})"))?;
        }
        for (name, mat, ..) in shapes {
            check_finite(name, mat)?;
        }
        let signals = [nu, nd, nf, ny, nz]
            .iter()
            .fold(n, |acc, &k| acc.saturating_add(k));
        check_work_size("the plant's signal buffers", 1, signals)?;
        Ok(Plant { m })
    }

    /// All eleven matrices.
    pub fn matrices(&self) -> &PlantMatrices {
        &self.m
    }
    /// Number of states `n`.
    pub fn n(&self) -> usize {
        self.m.a.nrows()
    }
    /// Number of disturbances `nd`.
    pub fn nd(&self) -> usize {
        self.m.bd.ncols()
    }
    /// Number of controls `nu`.
    pub fn nu(&self) -> usize {
        self.m.b.ncols()
    }
    /// Number of faults `nf`.
    pub fn nf(&self) -> usize {
        self.m.bf.ncols()
    }
    /// Number of regulated outputs `nz`.
    pub fn nz(&self) -> usize {
        self.m.cz.nrows()
    }
    /// Number of measurements `ny`.
    pub fn ny(&self) -> usize {
        self.m.c.nrows()
    }
}

/// Packed copies of the plant's matrices for the step loops.
#[derive(Debug, Clone)]
pub(crate) struct PlantKernels {
    pub(crate) a: Packed,
    pub(crate) b: Packed,
    pub(crate) bd: Packed,
    pub(crate) bf: Packed,
    pub(crate) c: Packed,
    pub(crate) d: Packed,
    pub(crate) dd: Packed,
    pub(crate) df: Packed,
    pub(crate) cz: Packed,
    pub(crate) dz: Packed,
    pub(crate) dzd: Packed,
}

impl PlantKernels {
    pub(crate) fn new(p: &Plant) -> Self {
        let m = &p.m;
        PlantKernels {
            a: Packed::from_dmatrix(&m.a),
            b: Packed::from_dmatrix(&m.b),
            bd: Packed::from_dmatrix(&m.bd),
            bf: Packed::from_dmatrix(&m.bf),
            c: Packed::from_dmatrix(&m.c),
            d: Packed::from_dmatrix(&m.d),
            dd: Packed::from_dmatrix(&m.dd),
            df: Packed::from_dmatrix(&m.df),
            cz: Packed::from_dmatrix(&m.cz),
            dz: Packed::from_dmatrix(&m.dz),
            dzd: Packed::from_dmatrix(&m.dzd),
        }
    }

    /// Regulated output `z = Cz x + Dzd d + Dz u`, eq. (2).
    pub(crate) fn regulated(&self, x: &[f64], d: &[f64], u: &[f64], z: &mut [f64]) {
        self.cz.mul_to(x, z);
        self.dzd.mul_add_to(d, z);
        self.dz.mul_add_to(u, z);
    }

    /// Exogenous part of the measurement, `Dd d + Df f`.
    pub(crate) fn exogenous_y(&self, d: &[f64], f: &[f64], out: &mut [f64]) {
        self.dd.mul_to(d, out);
        self.df.mul_add_to(f, out);
    }

    /// Exogenous part of the state derivative, `Bd d + Bf f`.
    pub(crate) fn exogenous_x(&self, d: &[f64], f: &[f64], out: &mut [f64]) {
        self.bd.mul_to(d, out);
        self.bf.mul_add_to(f, out);
    }
}

/// ZOH matrices of the plant with inputs `[d, u, f]` held over each sample, packed.
#[derive(Debug, Clone)]
pub(crate) struct PlantZoh {
    pub(crate) ad: Packed,
    pub(crate) bdd: Packed,
    pub(crate) bud: Packed,
    pub(crate) bfd: Packed,
}

impl PlantZoh {
    /// Exact ZOH of `(A, [Bd B Bf])` at `dt` seconds.
    pub(crate) fn new(p: &Plant, dt: f64) -> Result<Self> {
        let m = &p.m;
        let (n, nd, nu, nf) = (p.n(), p.nd(), p.nu(), p.nf());
        let mut b = DMatrix::<f64>::zeros(n, nd + nu + nf);
        b.view_mut((0, 0), (n, nd)).copy_from(&m.bd);
        b.view_mut((0, nd), (n, nu)).copy_from(&m.b);
        b.view_mut((0, nd + nu), (n, nf)).copy_from(&m.bf);
        let (ad, bdisc) = discretize(&m.a, &b, dt, Discretization::Zoh)?;
        Ok(PlantZoh {
            ad: Packed::from_dmatrix(&ad),
            bdd: Packed::from_dmatrix(&bdisc.columns(0, nd).into_owned()),
            bud: Packed::from_dmatrix(&bdisc.columns(nd, nu).into_owned()),
            bfd: Packed::from_dmatrix(&bdisc.columns(nd + nu, nf).into_owned()),
        })
    }

    /// `next = Ad x + Bdd d + Bud u + Bfd f`.
    pub(crate) fn advance(&self, x: &[f64], d: &[f64], u: &[f64], f: &[f64], next: &mut [f64]) {
        self.ad.mul_to(x, next);
        self.bdd.mul_add_to(d, next);
        self.bud.mul_add_to(u, next);
        self.bfd.mul_add_to(f, next);
    }
}

/// Output series of an open-loop plant run, row-major and sample-major, `N` rows each;
/// row `k` holds the values at `t_k`, before the step.
#[derive(Debug)]
pub struct PlantSeries<'a> {
    /// States, `N x n`.
    pub x: &'a mut [f64],
    /// Regulated outputs, `N x nz`.
    pub z: &'a mut [f64],
    /// Measurements, `N x ny`.
    pub y: &'a mut [f64],
}

/// How the plant's state advances over a sample.
#[derive(Debug, Clone)]
enum Stepper {
    Zoh(PlantZoh),
    Rk4 { rk4: Rk4, w: Vec<f64> },
}

/// Open-loop simulation of the plant with the inputs `d`, `u`, `f` held over each sample of
/// `dt` seconds, advanced by the exact ZOH or by one classical RK4 step per sample.
///
/// Useful for the passive vehicle (`u = 0`). The state starts at zero.
#[derive(Debug, Clone)]
pub struct PlantSimulator {
    plant: Plant,
    kernels: PlantKernels,
    dt: f64,
    stepper: Stepper,
    state: Vec<f64>,
    next: Vec<f64>,
}

impl PlantSimulator {
    /// Simulator at sample time `dt` seconds.
    pub fn new(plant: Plant, dt: f64, method: Discretization) -> Result<Self> {
        check_dt(dt)?;
        let n = plant.n();
        let stepper = match method {
            Discretization::Zoh => Stepper::Zoh(PlantZoh::new(&plant, dt)?),
            Discretization::Rk4 => Stepper::Rk4 {
                rk4: Rk4::new(n),
                w: vec![0.0; n],
            },
        };
        Ok(PlantSimulator {
            kernels: PlantKernels::new(&plant),
            plant,
            dt,
            stepper,
            state: vec![0.0; n],
            next: vec![0.0; n],
        })
    }

    /// Writes `z[k]` and `y[k]` from eqs. (2)-(3) for the inputs `d[k]`, `u[k]`, `f[k]`, then
    /// advances the state to `x[k+1]`. Inputs must be finite (row 0 in errors).
    pub fn step(
        &mut self,
        d: &[f64],
        u: &[f64],
        f: &[f64],
        z_out: &mut [f64],
        y_out: &mut [f64],
    ) -> Result<()> {
        let p = &self.plant;
        check_len("d", d.len(), p.nd(), "nd")?;
        check_len("u", u.len(), p.nu(), "nu")?;
        check_len("f", f.len(), p.nf(), "nf")?;
        check_len("z", z_out.len(), p.nz(), "nz")?;
        check_len("y", y_out.len(), p.ny(), "ny")?;
        for (name, s) in [("d", d), ("u", u), ("f", f)] {
            check_sample(name, 0, s)?;
        }
        self.advance(d, u, f, z_out, y_out)
    }

    /// Runs `n_samples` samples: `d` is `N x nd`, `u` is `N x nu`, `f` is `N x nf`
    /// (row-major; sample `k` is held over `[t_k, t_k + dt)`); writes the `N`-row series
    /// of `out`. On a non-finite input sample the run stops with an error naming the series
    /// and the sample (row); earlier rows are written.
    pub fn run(
        &mut self,
        n_samples: usize,
        d: &[f64],
        u: &[f64],
        f: &[f64],
        out: &mut PlantSeries<'_>,
    ) -> Result<()> {
        let p = &self.plant;
        let (n, nd, nu, nf, nz, ny) = (p.n(), p.nd(), p.nu(), p.nf(), p.nz(), p.ny());
        check_series("d", d.len(), n_samples, nd, "nd")?;
        check_series("u", u.len(), n_samples, nu, "nu")?;
        check_series("f", f.len(), n_samples, nf, "nf")?;
        check_series("x", out.x.len(), n_samples, n, "n")?;
        check_series("z", out.z.len(), n_samples, nz, "nz")?;
        check_series("y", out.y.len(), n_samples, ny, "ny")?;
        for k in 0..n_samples {
            let (dk, uk, fk) = (row(d, k, nd), row(u, k, nu), row(f, k, nf));
            for (name, s) in [("d", dk), ("u", uk), ("f", fk)] {
                check_sample(name, k, s)?;
            }
            row_mut(out.x, k, n).copy_from_slice(&self.state);
            self.advance(dk, uk, fk, row_mut(out.z, k, nz), row_mut(out.y, k, ny))?;
        }
        Ok(())
    }

    /// Outputs at `t_k`, then one step; arguments are checked by the caller.
    fn advance(
        &mut self,
        d: &[f64],
        u: &[f64],
        f: &[f64],
        z_out: &mut [f64],
        y_out: &mut [f64],
    ) -> Result<()> {
        let k = &self.kernels;
        let x = &mut self.state;
        k.regulated(x, d, u, z_out);
        k.exogenous_y(d, f, y_out);
        k.c.mul_add_to(x, y_out);
        k.d.mul_add_to(u, y_out);
        match &mut self.stepper {
            Stepper::Zoh(zoh) => {
                zoh.advance(x, d, u, f, &mut self.next);
                x.copy_from_slice(&self.next);
            }
            Stepper::Rk4 { rk4, w } => {
                k.exogenous_x(d, f, w);
                k.b.mul_add_to(u, w);
                rk4.step(x, self.dt, |s, ds| {
                    k.a.mul_to(s, ds);
                    for (di, wi) in ds.iter_mut().zip(w.iter()) {
                        *di += wi;
                    }
                })?;
            }
        }
        Ok(())
    }

    /// Current state `x[k]` (length `n`).
    pub fn state(&self) -> &[f64] {
        &self.state
    }

    /// Sets the state to `x0` (length `n`, finite).
    pub fn set_state(&mut self, x0: &[f64]) -> Result<()> {
        check_len("x0", x0.len(), self.plant.n(), "n")?;
        check_sample("x0", 0, x0)?;
        self.state.copy_from_slice(x0);
        Ok(())
    }

    /// Sets the state to zero.
    pub fn reset(&mut self) {
        self.state.fill(0.0);
    }

    /// The plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// Sample time in seconds.
    pub fn dt(&self) -> f64 {
        self.dt
    }
}
