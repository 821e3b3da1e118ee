//! The sampled controller run open loop: the control that drives the observer is given (the
//! recorded actuator command), not the controller's own.
//!
//! Per sample `k`, with the state `x̂[k]`, the measurement `y[k]` and the applied control
//! `u_in[k]`:
//!
//! ```text
//! u[k]   = c x̂[k] + d y[k]                          (the controller's own, for comparison)
//! r[k]   = c_r x̂[k] + d_ry y[k] + d_ru u_in[k]
//! x̂[k+1] = Ad x̂[k] + Byd y[k] + Bud u_in[k]
//! ```
//!
//! Eq. (4) with the loop through `u` opened: only `Ad` is iterated, so the state stays
//! bounded when the observer is stable even if the compensator `Ad + Bud c` is not (a
//! replay of recorded `y` closed through the controller's own `u` then diverges). When
//! `u_in[k]` equals the controller's own `u[k]` at every sample, the recursion is that of
//! [`DiscreteController`] (up to rounding: the closed step sums a fused matrix).
//!
//! The three lines are one product with `[[Ad, Byd, Bud], [c, d, 0], [c_r, d_ry, d_ru]]`
//! acting on `[x̂; y; u_in]`, packed for the step kernel once at construction; stepping
//! allocates nothing.

use nalgebra::DMatrix;

use crate::controller::DiscreteController;
use crate::error::Result;
use crate::linalg::check_work_size;
use crate::matvec::Packed;
use crate::series::{check_len, check_sample, check_series, row, row_mut, sample_count};

/// The open-loop step matrix `[[Ad, Byd, Bud], [c, d, 0], [c_r, d_ry, d_ru]]` of `k`, of
/// shape `(n + nu + nr) x (n + ny + nu)`, acting on `[x̂; y; u_in]` (module documentation).
/// It is linear in `k`'s matrices, so a schedule interpolates it entry by entry.
pub(crate) fn step_matrix(k: &DiscreteController) -> Result<DMatrix<f64>> {
    let (n, nu, ny, nr) = (k.n(), k.nu(), k.ny(), k.nr());
    let (rows, cols) = (n + nu + nr, n + ny + nu);
    check_work_size("the open-loop step matrix", rows, cols)?;
    let mut f = DMatrix::<f64>::zeros(rows, cols);
    f.view_mut((0, 0), (n, n)).copy_from(k.a());
    f.view_mut((0, n), (n, ny)).copy_from(k.b_y());
    f.view_mut((0, n + ny), (n, nu)).copy_from(k.b_u());
    f.view_mut((n, 0), (nu, n)).copy_from(k.c());
    f.view_mut((n, n), (nu, ny)).copy_from(k.d());
    f.view_mut((n + nu, 0), (nr, n)).copy_from(k.c_r());
    f.view_mut((n + nu, n), (nr, ny)).copy_from(k.d_ry());
    f.view_mut((n + nu, n + ny), (nr, nu)).copy_from(k.d_ru());
    Ok(f)
}

/// A [`DiscreteController`]'s matrices stepped open loop (see the module documentation);
/// the state starts at zero.
#[derive(Debug, Clone)]
pub struct OpenLoopController {
    /// `(n, nu, ny, nr)`.
    dims: (usize, usize, usize, usize),
    dt: f64,
    step: Packed,
    /// `[x̂[k]; y[k]; u_in[k]]`: the state lives in the first `n` entries.
    z: Vec<f64>,
    /// `[x̂[k+1]; u[k]; r[k]]`.
    out: Vec<f64>,
}

impl OpenLoopController {
    /// The open-loop runtime of `k`'s matrices at `k`'s sample time (state zero, whatever
    /// `k`'s state is).
    pub fn new(k: &DiscreteController) -> Result<Self> {
        let f = step_matrix(k)?;
        let (rows, cols) = f.shape();
        Ok(OpenLoopController {
            dims: (k.n(), k.nu(), k.ny(), k.nr()),
            dt: k.dt(),
            step: Packed::from_dmatrix(&f),
            z: vec![0.0; cols],
            out: vec![0.0; rows],
        })
    }

    /// Advances one sample: reads `y[k]` (length `ny`) and the applied control `u_in[k]`
    /// (length `nu`), writes the controller's own `u[k]` (length `nu`) and `r[k]` (length
    /// `nr`), and moves the state to `x̂[k+1]`.
    ///
    /// A non-finite `y` or `u_in` is a [`crate::CoreError::NonFinite`] naming it (row 0,
    /// column = channel) and leaves the state untouched, as does a wrong slice length.
    pub fn step(
        &mut self,
        y: &[f64],
        u_in: &[f64],
        u_out: &mut [f64],
        r_out: &mut [f64],
    ) -> Result<()> {
        let (_, nu, ny, nr) = self.dims;
        check_len("y", y.len(), ny, "ny")?;
        check_len("u_in", u_in.len(), nu, "nu")?;
        check_len("u", u_out.len(), nu, "nu")?;
        check_len("r", r_out.len(), nr, "nr")?;
        check_sample("y", 0, y)?;
        check_sample("u_in", 0, u_in)?;
        self.advance(y, u_in, u_out, r_out);
        Ok(())
    }

    /// Advances `N = y.len() / ny` samples: `y` is `N x ny`, `u_in` and `u_out` are
    /// `N x nu`, `r_out` is `N x nr`, all row-major and sample-major. Returns `N`.
    ///
    /// Lengths are checked before anything runs. A non-finite sample of `y` or `u_in` stops
    /// the run with a [`crate::CoreError::NonFinite`] whose row is that sample's index;
    /// samples before it are written and the state is the one before the bad sample.
    pub fn run(
        &mut self,
        y: &[f64],
        u_in: &[f64],
        u_out: &mut [f64],
        r_out: &mut [f64],
    ) -> Result<usize> {
        let (_, nu, ny, nr) = self.dims;
        let n_samples = sample_count("y", y.len(), ny, "ny")?;
        check_series("u_in", u_in.len(), n_samples, nu, "nu")?;
        check_series("u", u_out.len(), n_samples, nu, "nu")?;
        check_series("r", r_out.len(), n_samples, nr, "nr")?;
        for k in 0..n_samples {
            let (yk, uk) = (row(y, k, ny), row(u_in, k, nu));
            check_sample("y", k, yk)?;
            check_sample("u_in", k, uk)?;
            self.advance(yk, uk, row_mut(u_out, k, nu), row_mut(r_out, k, nr));
        }
        Ok(n_samples)
    }

    /// One step; lengths and finiteness are checked by the caller.
    fn advance(&mut self, y: &[f64], u_in: &[f64], u_out: &mut [f64], r_out: &mut [f64]) {
        let (n, nu, ny, _) = self.dims;
        self.z[n..n + ny].copy_from_slice(y);
        self.z[n + ny..].copy_from_slice(u_in);
        self.step.mul_to(&self.z, &mut self.out);
        let (next, rest) = self.out.split_at(n);
        let (u, r) = rest.split_at(nu);
        self.z[..n].copy_from_slice(next);
        u_out.copy_from_slice(u);
        r_out.copy_from_slice(r);
    }

    /// Current state `x̂[k]` (length `n`).
    pub fn state(&self) -> &[f64] {
        &self.z[..self.dims.0]
    }

    /// Sets the state to `x0` (length `n`, finite).
    pub fn set_state(&mut self, x0: &[f64]) -> Result<()> {
        let n = self.dims.0;
        check_len("x0", x0.len(), n, "n")?;
        check_sample("x0", 0, x0)?;
        self.z[..n].copy_from_slice(x0);
        Ok(())
    }

    /// Sets the state to zero.
    pub fn reset(&mut self) {
        let n = self.dims.0;
        self.z[..n].fill(0.0);
    }

    /// Sample time in seconds.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// `(n, nu, ny, nr)`: states, controls, measurements, residuals.
    pub fn dims(&self) -> (usize, usize, usize, usize) {
        self.dims
    }
}
