//! A scheduled controller run open loop: the recorded actuator command drives the observer
//! (as [`crate::OpenLoopController`] does for one controller), and the matrices follow the
//! measured parameter `θ[k]` (as [`ScheduledController`] does closed loop).
//!
//! Per sample, with `F_j = [[a b_y b_u], [c d 0], [c_r d_ry d_ru]]` the open-loop step
//! matrix of breakpoint `j`'s controller:
//!
//! ```text
//! [x̂[k+1]; u[k]; r[k]] = F(θ[k]) [x̂[k]; y[k]; u_in[k]]
//! ```
//!
//! `F` is linear in the eight matrices, so interpolating it entry by entry between the two
//! breakpoints around `θ` (`F_s + t (F_{s+1} - F_s)`, `θ` clamped to `[θ_0, θ_m]`) is the
//! open-loop step of the interpolated controller `K(θ)`, one stage instead of the closed
//! loop's two. At a breakpoint (and wherever `θ` is clamped) the step is
//! [`crate::OpenLoopController`]'s of that breakpoint's controller, bit for bit. Only the
//! observer `a(θ)` is iterated, not a compensator `a + b_u c`; an `a(θ)` stable for every
//! frozen `θ` keeps the state bounded when `θ` moves slowly enough, which the frozen checks
//! (the replay's warnings at the breakpoints) do not prove.

use crate::error::Result;
use crate::matvec::Packed;
use crate::open_loop::step_matrix;
use crate::scheduled::{At, Clamp, ClampCounts, ScheduledController, difference, locate};
use crate::series::{check_len, check_sample, check_series, row, row_mut, sample_count};

/// A [`ScheduledController`]'s schedule stepped open loop (module documentation).
#[derive(Debug, Clone)]
pub struct ScheduledOpenLoopController {
    breakpoints: Vec<f64>,
    /// `F_j` of each breakpoint.
    steps: Vec<Packed>,
    /// `F_{s+1} - F_s` of each segment.
    differences: Vec<Packed>,
    /// `F(θ)` for `current` when it is `Some(At::Between)`.
    interpolated: Packed,
    current: Option<At>,
    /// `(n, nu, ny, nr)`.
    dims: (usize, usize, usize, usize),
    dt: f64,
    /// `[x̂[k]; y[k]; u_in[k]]`: the state lives in the first `n` entries.
    z: Vec<f64>,
    /// `[x̂[k+1]; u[k]; r[k]]`.
    out: Vec<f64>,
}

impl ScheduledOpenLoopController {
    /// The open-loop runtime of `k`'s schedule, starting from `k`'s current state.
    ///
    /// Errors: a step matrix over the work budget, or a difference of two neighbouring
    /// step matrices that overflows (named `controllers[j]`).
    pub fn new(k: &ScheduledController) -> Result<Self> {
        let full: Vec<_> = k
            .controllers()
            .iter()
            .map(step_matrix)
            .collect::<Result<_>>()?;
        let mut differences = Vec::with_capacity(full.len().saturating_sub(1));
        for (j, pair) in full.windows(2).enumerate() {
            differences.push(difference(
                &format!("controllers[{}]", j + 1),
                &pair[0],
                &pair[1],
            )?);
        }
        let steps: Vec<Packed> = full.iter().map(Packed::from_dmatrix).collect();
        let (rows, cols) = full[0].shape();
        let (n, nu, ny, nr) = (k.n(), k.nu(), k.ny(), k.nr());
        let mut z = vec![0.0; cols];
        z[..n].copy_from_slice(k.state());
        Ok(ScheduledOpenLoopController {
            breakpoints: k.breakpoints().to_vec(),
            interpolated: steps[0].clone(),
            steps,
            differences,
            current: None,
            dims: (n, nu, ny, nr),
            dt: k.dt(),
            z,
            out: vec![0.0; rows],
        })
    }

    /// Advances one sample at the parameter `theta`: reads `y[k]` (length `ny`) and the
    /// applied control `u_in[k]` (length `nu`), writes the controller's own `u[k]` (length
    /// `nu`) and `r[k]` (length `nr`), moves the state to `x̂[k+1]`, and says whether `theta`
    /// was clamped.
    ///
    /// A non-finite `theta`, `y` or `u_in` ([`crate::CoreError::NonFinite`] naming it, row
    /// 0) or a wrong slice length is an error that leaves the state untouched.
    pub fn step(
        &mut self,
        theta: f64,
        y: &[f64],
        u_in: &[f64],
        u_out: &mut [f64],
        r_out: &mut [f64],
    ) -> Result<Clamp> {
        let (_, nu, ny, nr) = self.dims;
        check_len("y", y.len(), ny, "ny")?;
        check_len("u_in", u_in.len(), nu, "nu")?;
        check_len("u", u_out.len(), nu, "nu")?;
        check_len("r", r_out.len(), nr, "nr")?;
        check_sample("theta", 0, &[theta])?;
        check_sample("y", 0, y)?;
        check_sample("u_in", 0, u_in)?;
        Ok(self.advance(theta, y, u_in, u_out, r_out))
    }

    /// Advances `N = y.len() / ny` samples: `theta` has `N` entries, `y` is `N x ny`, `u_in`
    /// and `u_out` are `N x nu`, `r_out` is `N x nr`, all row-major and sample-major. Returns
    /// how many samples had their `θ` clamped.
    ///
    /// Lengths are checked before anything runs. A non-finite sample of `theta`, `y` or
    /// `u_in` stops the run with a [`crate::CoreError::NonFinite`] whose row is that sample's
    /// index; samples before it are written and the state is the one before the bad sample.
    pub fn run(
        &mut self,
        theta: &[f64],
        y: &[f64],
        u_in: &[f64],
        u_out: &mut [f64],
        r_out: &mut [f64],
    ) -> Result<ClampCounts> {
        let (_, nu, ny, nr) = self.dims;
        let n_samples = sample_count("y", y.len(), ny, "ny")?;
        check_series("theta", theta.len(), n_samples, 1, "1")?;
        check_series("u_in", u_in.len(), n_samples, nu, "nu")?;
        check_series("u", u_out.len(), n_samples, nu, "nu")?;
        check_series("r", r_out.len(), n_samples, nr, "nr")?;
        let mut counts = ClampCounts::default();
        for (k, &th) in theta.iter().enumerate() {
            let (yk, uk) = (row(y, k, ny), row(u_in, k, nu));
            check_sample("theta", k, &[th])?;
            check_sample("y", k, yk)?;
            check_sample("u_in", k, uk)?;
            let clamp = self.advance(th, yk, uk, row_mut(u_out, k, nu), row_mut(r_out, k, nr));
            counts.add(clamp);
        }
        Ok(counts)
    }

    /// One step at `theta`; lengths and finiteness are checked by the caller.
    fn advance(
        &mut self,
        theta: f64,
        y: &[f64],
        u_in: &[f64],
        u_out: &mut [f64],
        r_out: &mut [f64],
    ) -> Clamp {
        let (n, nu, ny, _) = self.dims;
        let (at, clamp) = locate(&self.breakpoints, theta);
        self.z[n..n + ny].copy_from_slice(y);
        self.z[n + ny..].copy_from_slice(u_in);
        let step = match at {
            At::Breakpoint(j) => &self.steps[j],
            At::Between(s, t) => {
                if self.current != Some(at) {
                    self.interpolated
                        .set_interpolated(&self.steps[s], &self.differences[s], t);
                }
                &self.interpolated
            }
        };
        step.mul_to(&self.z, &mut self.out);
        self.current = Some(at);
        let (next, rest) = self.out.split_at(n);
        let (u, r) = rest.split_at(nu);
        self.z[..n].copy_from_slice(next);
        u_out.copy_from_slice(u);
        r_out.copy_from_slice(r);
        clamp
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

    /// The breakpoints `θ_0 < … < θ_m`.
    pub fn breakpoints(&self) -> &[f64] {
        &self.breakpoints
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
