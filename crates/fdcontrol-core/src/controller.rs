//! The observer-based controller with fault residual, eq. (4) of the paper, in continuous
//! time ([`Controller`]) and as the sampled runtime ([`DiscreteController`]).
//!
//! Continuous form, eq. (4):
//!
//! ```text
//! x̂' = a x̂ + b_u u + b_y y
//! u  = c x̂ + d y
//! r  = c_r x̂ + d_ru u + d_ry y
//! ```
//!
//! with `n` states, `nu` controls, `ny >= 1` measurements and `nr` residuals.

use nalgebra::DMatrix;

use crate::discretize::{Discretization, check_dt, discretize};
use crate::error::{CoreError, Result};
use crate::linalg::{check_finite, check_shape, check_work_size};
use crate::matvec::Packed;
use crate::series::{check_len, check_sample, check_series, row, row_mut, sample_count};

/// The read accessors shared by [`Controller`] and [`DiscreteController`] (both hold their
/// matrices in `m` and their dimensions in `dims`); the three strings document the matrices
/// that differ between the continuous and the discrete form.
macro_rules! accessors {
    ($all:literal, $a:literal, $b_u:literal, $b_y:literal) => {
        #[doc = $all]
        pub fn matrices(&self) -> &ControllerMatrices {
            &self.m
        }
        #[doc = $a]
        pub fn a(&self) -> &DMatrix<f64> {
            &self.m.a
        }
        #[doc = $b_u]
        pub fn b_u(&self) -> &DMatrix<f64> {
            &self.m.b_u
        }
        #[doc = $b_y]
        pub fn b_y(&self) -> &DMatrix<f64> {
            &self.m.b_y
        }
        /// Control output matrix `c` (`nu x n`).
        pub fn c(&self) -> &DMatrix<f64> {
            &self.m.c
        }
        /// Control feedthrough `d` (`nu x ny`).
        pub fn d(&self) -> &DMatrix<f64> {
            &self.m.d
        }
        /// Residual output matrix `c_r` (`nr x n`).
        pub fn c_r(&self) -> &DMatrix<f64> {
            &self.m.c_r
        }
        /// Residual feedthrough from the controls `d_ru` (`nr x nu`).
        pub fn d_ru(&self) -> &DMatrix<f64> {
            &self.m.d_ru
        }
        /// Residual feedthrough from the measurements `d_ry` (`nr x ny`).
        pub fn d_ry(&self) -> &DMatrix<f64> {
            &self.m.d_ry
        }
        /// Number of controller states `n`.
        pub fn n(&self) -> usize {
            self.dims.n
        }
        /// Number of controls `nu`.
        pub fn nu(&self) -> usize {
            self.dims.nu
        }
        /// Number of measurements `ny`.
        pub fn ny(&self) -> usize {
            self.dims.ny
        }
        /// Number of residuals `nr`.
        pub fn nr(&self) -> usize {
            self.dims.nr
        }
    };
}

/// The names of the eight matrices of eq. (4), in the order of the paper and of the file.
pub const CONTROLLER_MATRIX_NAMES: [&str; 8] = ["a", "b_u", "b_y", "c", "d", "c_r", "d_ru", "d_ry"];

/// The eight matrices of eq. (4), named as in the code base ([`CONTROLLER_MATRIX_NAMES`]).
///
/// For a [`DiscreteController`] built directly from discrete matrices, `a`, `b_u` and `b_y`
/// hold the discrete `Ad`, `Bud`, `Byd` of `x̂[k+1] = Ad x̂[k] + Bud u[k] + Byd y[k]`; the
/// output matrices are the same in both time domains.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerMatrices {
    /// State matrix, `n x n`.
    pub a: DMatrix<f64>,
    /// Control input matrix, `n x nu`.
    pub b_u: DMatrix<f64>,
    /// Measurement input matrix, `n x ny`.
    pub b_y: DMatrix<f64>,
    /// Control output matrix, `nu x n`.
    pub c: DMatrix<f64>,
    /// Control feedthrough from the measurements, `nu x ny`.
    pub d: DMatrix<f64>,
    /// Residual output matrix, `nr x n`.
    pub c_r: DMatrix<f64>,
    /// Residual feedthrough from the controls, `nr x nu`.
    pub d_ru: DMatrix<f64>,
    /// Residual feedthrough from the measurements, `nr x ny`.
    pub d_ry: DMatrix<f64>,
}

/// Dimensions `(n, nu, ny, nr)` of a validated controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Dims {
    n: usize,
    nu: usize,
    ny: usize,
    nr: usize,
}

impl ControllerMatrices {
    /// Checks every shape against `n` (rows of `a`), `nu` (columns of `b_u`), `ny` (columns of
    /// `b_y`, at least one) and `nr` (rows of `c_r`), then finiteness of every entry.
    fn validate(&self) -> Result<Dims> {
        let n = self.a.nrows();
        let nu = self.b_u.ncols();
        let ny = self.b_y.ncols();
        let nr = self.c_r.nrows();
        check_shape("a", &self.a, n, n, &format!("{n}x{n} (n x n, square)"))?;
        check_shape("b_u", &self.b_u, n, nu, &format!("{n}x{nu} (n x nu)"))?;
        if ny == 0 {
            return Err(CoreError::shape(
                "b_y",
                self.b_y.nrows(),
                0,
                format!("{n}x(ny) with ny >= 1 (a controller needs a measurement)"),
            ));
        }
        check_shape("b_y", &self.b_y, n, ny, &format!("{n}x{ny} (n x ny)"))?;
        check_shape("c", &self.c, nu, n, &format!("{nu}x{n} (nu x n)"))?;
        check_shape("d", &self.d, nu, ny, &format!("{nu}x{ny} (nu x ny)"))?;
        check_shape("c_r", &self.c_r, nr, n, &format!("{nr}x{n} (nr x n)"))?;
        check_shape("d_ru", &self.d_ru, nr, nu, &format!("{nr}x{nu} (nr x nu)"))?;
        check_shape("d_ry", &self.d_ry, nr, ny, &format!("{nr}x{ny} (nr x ny)"))?;
        for (name, m) in self.named() {
            check_finite(name, m)?;
        }
        check_work_size(
            "the controller's fused step matrix",
            n.saturating_add(nu).saturating_add(nr),
            n.saturating_add(ny),
        )?;
        Ok(Dims { n, nu, ny, nr })
    }

    /// The matrices with their names ([`CONTROLLER_MATRIX_NAMES`]), in the order of eq. (4).
    pub fn named(&self) -> [(&'static str, &DMatrix<f64>); 8] {
        let [a, b_u, b_y, c, d, c_r, d_ru, d_ry] = CONTROLLER_MATRIX_NAMES;
        [
            (a, &self.a),
            (b_u, &self.b_u),
            (b_y, &self.b_y),
            (c, &self.c),
            (d, &self.d),
            (c_r, &self.c_r),
            (d_ru, &self.d_ru),
            (d_ry, &self.d_ry),
        ]
    }
}

/// Continuous-time controller of eq. (4) (time in seconds), validated at construction.
#[derive(Debug, Clone, PartialEq)]
pub struct Controller {
    m: ControllerMatrices,
    dims: Dims,
}

impl Controller {
    /// Validates the matrices of eq. (4); errors name the offending matrix and its expected
    /// shape, or the first non-finite entry.
    pub fn new(m: ControllerMatrices) -> Result<Self> {
        let dims = m.validate()?;
        Ok(Controller { m, dims })
    }

    /// The discrete runtime at sample time `dt` seconds.
    ///
    /// Over each sample `[t_k, t_k + dt)` the state equation sees its inputs `u[k]` and
    /// `y[k]` held (`u[k]` is what the DAC holds), so
    /// `x̂[k+1] = Ad x̂[k] + Bud u[k] + Byd y[k]` where `(Ad, [Bud Byd])` is the
    /// [`Discretization`] of `(a, [b_u b_y])`: the exact ZOH, or one RK4 step of the same
    /// held-input ODE. The output equations are unchanged.
    pub fn discretize(&self, dt: f64, method: Discretization) -> Result<DiscreteController> {
        check_dt(dt)?;
        let Dims { n, nu, ny, .. } = self.dims;
        let mut b = DMatrix::<f64>::zeros(n, nu + ny);
        b.view_mut((0, 0), (n, nu)).copy_from(&self.m.b_u);
        b.view_mut((0, nu), (n, ny)).copy_from(&self.m.b_y);
        let (ad, bd) = discretize(&self.m.a, &b, dt, method)?;
        DiscreteController::new(
            ControllerMatrices {
                a: ad,
                b_u: bd.columns(0, nu).into_owned(),
                b_y: bd.columns(nu, ny).into_owned(),
                ..self.m.clone()
            },
            dt,
        )
    }

    accessors!(
        "All eight matrices.",
        "State matrix `a` (`n x n`).",
        "Control input matrix `b_u` (`n x nu`).",
        "Measurement input matrix `b_y` (`n x ny`)."
    );
}

/// The sampled controller: eq. (4) with held inputs, advanced one sample of `dt` seconds per
/// call.
///
/// Per sample `k`, with the state `x̂[k]` and the measurement `y[k]`:
///
/// ```text
/// u[k]   = c x̂[k] + d y[k]
/// r[k]   = c_r x̂[k] + d_ru u[k] + d_ry y[k]
/// x̂[k+1] = Ad x̂[k] + Bud u[k] + Byd y[k]
/// ```
///
/// The three lines are evaluated as one product with the fused matrix
/// `[[Ad + Bud c, Byd + Bud d], [c, d], [c_r + d_ru c, d_ry + d_ru d]]` acting on `[x̂; y]`,
/// packed for the step kernel. Work buffers are allocated at construction; stepping
/// allocates nothing.
#[derive(Debug, Clone)]
pub struct DiscreteController {
    m: ControllerMatrices,
    dims: Dims,
    dt: f64,
    fused: Packed,
    /// `[x̂[k]; y[k]]`: the state lives in the first `n` entries.
    z: Vec<f64>,
    /// `[x̂[k+1]; u[k]; r[k]]`.
    out: Vec<f64>,
}

/// Equal when the matrices, the sample time and the state are equal (scratch buffers are
/// not compared).
impl PartialEq for DiscreteController {
    fn eq(&self, other: &Self) -> bool {
        self.m == other.m && self.dt == other.dt && self.state() == other.state()
    }
}

impl DiscreteController {
    /// Builds the runtime directly from discrete matrices (`m.a = Ad`, `m.b_u = Bud`,
    /// `m.b_y = Byd`) and the sample time `dt` seconds; the state starts at zero.
    pub fn new(m: ControllerMatrices, dt: f64) -> Result<Self> {
        let dims = m.validate()?;
        check_dt(dt)?;
        let Dims { n, nu, ny, nr } = dims;
        let mut f = DMatrix::<f64>::zeros(n + nu + nr, n + ny);
        f.view_mut((0, 0), (n, n))
            .copy_from(&(&m.a + &m.b_u * &m.c));
        f.view_mut((0, n), (n, ny))
            .copy_from(&(&m.b_y + &m.b_u * &m.d));
        f.view_mut((n, 0), (nu, n)).copy_from(&m.c);
        f.view_mut((n, n), (nu, ny)).copy_from(&m.d);
        f.view_mut((n + nu, 0), (nr, n))
            .copy_from(&(&m.c_r + &m.d_ru * &m.c));
        f.view_mut((n + nu, n), (nr, ny))
            .copy_from(&(&m.d_ry + &m.d_ru * &m.d));
        check_finite("the fused step matrix", &f)?;
        Ok(DiscreteController {
            m,
            dims,
            dt,
            fused: Packed::from_dmatrix(&f),
            z: vec![0.0; n + ny],
            out: vec![0.0; n + nu + nr],
        })
    }

    /// Advances one sample: reads `y[k]` (length `ny`), writes `u[k]` (length `nu`) and
    /// `r[k]` (length `nr`), and moves the state to `x̂[k+1]`.
    ///
    /// A non-finite `y` is a [`CoreError::NonFinite`] (row 0, column = channel) and leaves the
    /// state untouched, as does a wrong slice length.
    pub fn step(&mut self, y: &[f64], u_out: &mut [f64], r_out: &mut [f64]) -> Result<()> {
        let Dims { nu, ny, nr, .. } = self.dims;
        check_len("y", y.len(), ny, "ny")?;
        check_len("u", u_out.len(), nu, "nu")?;
        check_len("r", r_out.len(), nr, "nr")?;
        check_sample("y", 0, y)?;
        self.advance(y, u_out, r_out);
        Ok(())
    }

    /// Advances `N = y.len() / ny` samples: `y` is `N x ny`, `u_out` is `N x nu` and `r_out`
    /// is `N x nr`, all row-major and sample-major. Returns `N`.
    ///
    /// Lengths are checked before anything runs. A non-finite sample stops the run with a
    /// [`CoreError::NonFinite`] whose row is that sample's index; samples before it are
    /// written and the state is the one before the bad sample.
    pub fn run(&mut self, y: &[f64], u_out: &mut [f64], r_out: &mut [f64]) -> Result<usize> {
        let Dims { nu, ny, nr, .. } = self.dims;
        let n_samples = sample_count("y", y.len(), ny, "ny")?;
        check_series("u", u_out.len(), n_samples, nu, "nu")?;
        check_series("r", r_out.len(), n_samples, nr, "nr")?;
        for k in 0..n_samples {
            let yk = row(y, k, ny);
            check_sample("y", k, yk)?;
            self.advance(yk, row_mut(u_out, k, nu), row_mut(r_out, k, nr));
        }
        Ok(n_samples)
    }

    /// One fused step; lengths and finiteness are checked by the caller.
    pub(crate) fn advance(&mut self, y: &[f64], u_out: &mut [f64], r_out: &mut [f64]) {
        let Dims { n, nu, .. } = self.dims;
        self.z[n..].copy_from_slice(y);
        self.fused.mul_to(&self.z, &mut self.out);
        let (next, rest) = self.out.split_at(n);
        let (u, r) = rest.split_at(nu);
        self.z[..n].copy_from_slice(next);
        u_out.copy_from_slice(u);
        r_out.copy_from_slice(r);
    }

    /// The packed fused step matrix (the scheduled controller steps with it at a
    /// breakpoint).
    pub(crate) fn fused(&self) -> &Packed {
        &self.fused
    }

    /// Current state `x̂[k]` (length `n`).
    pub fn state(&self) -> &[f64] {
        &self.z[..self.dims.n]
    }

    /// Sets the state to `x0` (length `n`, finite).
    pub fn set_state(&mut self, x0: &[f64]) -> Result<()> {
        check_len("x0", x0.len(), self.dims.n, "n")?;
        check_sample("x0", 0, x0)?;
        self.z[..self.dims.n].copy_from_slice(x0);
        Ok(())
    }

    /// Sets the state to zero.
    pub fn reset(&mut self) {
        let n = self.dims.n;
        self.z[..n].fill(0.0);
    }

    /// Sample time in seconds.
    pub fn dt(&self) -> f64 {
        self.dt
    }
    accessors!(
        "All eight discrete matrices.",
        "Discrete state matrix `Ad` (`n x n`).",
        "Discrete control input matrix `Bud` (`n x nu`).",
        "Discrete measurement input matrix `Byd` (`n x ny`)."
    );
}
