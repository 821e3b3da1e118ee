//! The sampled controller scheduled on a measured parameter θ: breakpoints
//! `θ_0 < … < θ_m`, one [`DiscreteController`] `K_j` per breakpoint (same sizes, same sample
//! time, one state realisation), and at a measured `θ[k]` the controller
//! `K(θ) = Σ_j φ_j(θ) K_j` with piecewise-linear hat functions `φ_j`: every entry of the eight
//! matrices interpolated linearly between the two breakpoints around `θ`, `θ` clamped to
//! `[θ_0, θ_m]` (`fdcontrol.tuning.schedule.hat_weights` is the reference).
//!
//! Per sample, with `θ` in segment `s` (`θ_s < θ < θ_{s+1}`) at `t = (θ - θ_s) / (θ_{s+1} -
//! θ_s)`, the recursion of eq. (4) runs in two stages on the interpolated matrices:
//!
//! ```text
//! u[k]            = G1(t) [x̂[k]; y[k]]            G1 = [c d]
//! [x̂[k+1]; r[k]]  = G2(t) [x̂[k]; y[k]; u[k]]      G2 = [[a b_y b_u], [c_r d_ry d_ru]]
//! ```
//!
//! with `G(t) = G_s + t (G_{s+1} - G_s)`: the differences are precomputed per segment, so the
//! interpolation is one multiply-add per matrix entry and the stages are the step kernel of the
//! unscheduled controller (`crate::matvec`). The fused step matrix of [`DiscreteController`]
//! holds products such as `b_u c`, quadratic in `t`, so it is not interpolated; at a
//! breakpoint (and wherever `θ` is clamped) the step is the breakpoint controller's own fused
//! step, bit for bit. A `θ` equal to the previous sample's reuses the interpolated matrices.

use crate::controller::DiscreteController;
use crate::error::{CoreError, Result};
use crate::linalg::check_work_size;
use crate::matvec::Packed;
use crate::series::{check_len, check_sample, check_series, row, row_mut, sample_count};
use nalgebra::DMatrix;

/// Where a sample's `θ` fell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Clamp {
    /// In `[θ_0, θ_m]`.
    Inside,
    /// Below `θ_0`: the controller at `θ_0` ran.
    Below,
    /// Above `θ_m`: the controller at `θ_m` ran.
    Above,
}

/// How many samples of a run had their `θ` clamped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ClampCounts {
    /// Samples with `θ < θ_0`.
    pub below: usize,
    /// Samples with `θ > θ_m`.
    pub above: usize,
}

impl ClampCounts {
    /// Counts `clamp`.
    pub fn add(&mut self, clamp: Clamp) {
        match clamp {
            Clamp::Inside => {}
            Clamp::Below => self.below += 1,
            Clamp::Above => self.above += 1,
        }
    }
}

/// The two stage matrices of one segment at its left breakpoint and their differences to the
/// right one.
#[derive(Debug, Clone)]
struct Segment {
    g1: Packed,
    dg1: Packed,
    g2: Packed,
    dg2: Packed,
}

/// What the step runs at the current `θ`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum At {
    /// Breakpoint `j`'s fused step.
    Breakpoint(usize),
    /// Segment `s` interpolated at `t` in `(0, 1)`.
    Between(usize, f64),
}

/// A discrete controller scheduled on a measured parameter (module documentation).
#[derive(Debug, Clone)]
pub struct ScheduledController {
    breakpoints: Vec<f64>,
    controllers: Vec<DiscreteController>,
    segments: Vec<Segment>,
    /// The interpolated stage matrices, valid for `current` when it is `Some(At::Between)`.
    g1: Packed,
    g2: Packed,
    current: Option<At>,
    /// `[x̂[k]; y[k]; u[k]]`: the state lives in the first `n` entries.
    w: Vec<f64>,
    /// `[x̂[k+1]; u[k]; r[k]]` of the fused step, `[x̂[k+1]; r[k]]` of the second stage.
    out: Vec<f64>,
    n: usize,
    nu: usize,
    ny: usize,
    nr: usize,
}

/// Equal when the breakpoints, the controllers and the state are equal.
impl PartialEq for ScheduledController {
    fn eq(&self, other: &Self) -> bool {
        self.breakpoints == other.breakpoints
            && self.controllers == other.controllers
            && self.state() == other.state()
    }
}

/// `G1 = [c d]` and `G2 = [[a b_y b_u], [c_r d_ry d_ru]]` of `k`.
fn stages(k: &DiscreteController) -> (DMatrix<f64>, DMatrix<f64>) {
    let (n, nu, ny, nr) = (k.n(), k.nu(), k.ny(), k.nr());
    let mut g1 = DMatrix::<f64>::zeros(nu, n + ny);
    g1.view_mut((0, 0), (nu, n)).copy_from(k.c());
    g1.view_mut((0, n), (nu, ny)).copy_from(k.d());
    let mut g2 = DMatrix::<f64>::zeros(n + nr, n + ny + nu);
    for (r0, blocks) in [
        (0, [k.a(), k.b_y(), k.b_u()]),
        (n, [k.c_r(), k.d_ry(), k.d_ru()]),
    ] {
        let mut c0 = 0;
        for b in blocks {
            g2.view_mut((r0, c0), b.shape()).copy_from(b);
            c0 += b.ncols();
        }
    }
    (g1, g2)
}

/// Where `theta` (finite) falls among `b` (strictly increasing, at least one): a breakpoint
/// or a segment, and whether it was clamped.
pub(crate) fn locate(b: &[f64], theta: f64) -> (At, Clamp) {
    let last = b.len() - 1;
    if theta <= b[0] {
        let clamp = if theta < b[0] {
            Clamp::Below
        } else {
            Clamp::Inside
        };
        return (At::Breakpoint(0), clamp);
    }
    if theta >= b[last] {
        let clamp = if theta > b[last] {
            Clamp::Above
        } else {
            Clamp::Inside
        };
        return (At::Breakpoint(last), clamp);
    }
    // b[0] < θ < b[last]: the breakpoints <= θ are b[0..=s] with s < last.
    let s = b.partition_point(|&x| x <= theta) - 1;
    if theta == b[s] {
        return (At::Breakpoint(s), Clamp::Inside);
    }
    let t = (theta - b[s]) / (b[s + 1] - b[s]);
    (At::Between(s, t), Clamp::Inside)
}

/// `right - left`, checked finite (`what` names it).
pub(crate) fn difference(what: &str, left: &DMatrix<f64>, right: &DMatrix<f64>) -> Result<Packed> {
    let d = right - left;
    if let Some(i) = d.iter().position(|v| !v.is_finite()) {
        let (r, c) = (i % d.nrows(), i / d.nrows());
        return Err(CoreError::NonFinite {
            name: what.to_owned(),
            row: r,
            col: c,
            value: d[(r, c)],
        });
    }
    Ok(Packed::from_dmatrix(&d))
}

impl ScheduledController {
    /// The schedule of `controllers[j]` at `breakpoints[j]` (at least one; finite and strictly
    /// increasing, in the parameter's unit). The controllers must have the same dimensions
    /// and sample time; the differences of their matrices between neighbouring breakpoints
    /// must be finite. The state starts at zero (the controllers' own states are ignored).
    ///
    /// Errors name `breakpoints[j]` or `controllers[j]`.
    pub fn new(breakpoints: Vec<f64>, controllers: Vec<DiscreteController>) -> Result<Self> {
        if breakpoints.len() != controllers.len() {
            return Err(CoreError::length(
                "controllers",
                controllers.len(),
                format!("{} (one per breakpoint)", breakpoints.len()),
            ));
        }
        let Some(first) = controllers.first() else {
            return Err(CoreError::length(
                "breakpoints",
                0,
                "at least 1 (one per controller)",
            ));
        };
        for (j, &b) in breakpoints.iter().enumerate() {
            let name = format!("breakpoints[{j}]");
            if !b.is_finite() {
                return Err(CoreError::parameter(&name, b, "breakpoints must be finite"));
            }
            if j > 0 && b <= breakpoints[j - 1] {
                return Err(CoreError::parameter(
                    &name,
                    b,
                    format!(
                        "breakpoints must increase strictly, and breakpoints[{}] = {}",
                        j - 1,
                        crate::Compact(breakpoints[j - 1])
                    ),
                ));
            }
        }
        let (n, nu, ny, nr, dt) = (first.n(), first.nu(), first.ny(), first.nr(), first.dt());
        for (j, k) in controllers.iter().enumerate().skip(1) {
            let dims = (k.n(), k.nu(), k.ny(), k.nr());
            if dims != (n, nu, ny, nr) {
                return Err(CoreError::shape(
                    &format!("controllers[{j}]"),
                    k.n(),
                    k.ny(),
                    format!(
                        "(n, nu, ny, nr) = {:?} of controllers[0], found {dims:?}",
                        (n, nu, ny, nr)
                    ),
                ));
            }
            if k.dt() != dt {
                return Err(CoreError::parameter(
                    &format!("controllers[{j}].dt"),
                    k.dt(),
                    format!("every controller of a schedule has the dt of controllers[0], {dt}"),
                ));
            }
        }
        let entries = (nu * (n + ny) + (n + nr) * (n + ny + nu)).saturating_mul(2);
        check_work_size(
            "the schedule's interpolation tables",
            entries,
            controllers.len(),
        )?;
        let stage: Vec<_> = controllers.iter().map(stages).collect();
        let mut segments = Vec::with_capacity(controllers.len() - 1);
        for (j, pair) in stage.windows(2).enumerate() {
            let [(g1, g2), (h1, h2)] = pair else {
                continue;
            };
            let what = format!("controllers[{}]", j + 1);
            segments.push(Segment {
                g1: Packed::from_dmatrix(g1),
                dg1: difference(&what, g1, h1)?,
                g2: Packed::from_dmatrix(g2),
                dg2: difference(&what, g2, h2)?,
            });
        }
        let (g1, g2) = (
            Packed::from_dmatrix(&stage[0].0),
            Packed::from_dmatrix(&stage[0].1),
        );
        Ok(ScheduledController {
            breakpoints,
            controllers,
            segments,
            g1,
            g2,
            current: None,
            w: vec![0.0; n + ny + nu],
            out: vec![0.0; n + nu + nr],
            n,
            nu,
            ny,
            nr,
        })
    }

    /// Advances one sample at the parameter `theta`: reads `y[k]` (length `ny`), writes `u[k]`
    /// (length `nu`) and `r[k]` (length `nr`), moves the state to `x̂[k+1]`, and says whether
    /// `theta` was clamped.
    ///
    /// A non-finite `theta` (`CoreError::NonFinite` named `theta`) or `y`, or a wrong slice
    /// length, is an error that leaves the state untouched.
    pub fn step(
        &mut self,
        theta: f64,
        y: &[f64],
        u_out: &mut [f64],
        r_out: &mut [f64],
    ) -> Result<Clamp> {
        check_len("y", y.len(), self.ny, "ny")?;
        check_len("u", u_out.len(), self.nu, "nu")?;
        check_len("r", r_out.len(), self.nr, "nr")?;
        check_sample("theta", 0, &[theta])?;
        check_sample("y", 0, y)?;
        Ok(self.advance(theta, y, u_out, r_out))
    }

    /// Advances `N = y.len() / ny` samples: `theta` has `N` entries, `y` is `N x ny`, `u_out`
    /// is `N x nu` and `r_out` is `N x nr`, all row-major and sample-major. Returns how many
    /// samples had their `θ` clamped.
    ///
    /// Lengths are checked before anything runs. A non-finite sample (of `theta` or `y`)
    /// stops the run with a [`CoreError::NonFinite`] whose row is that sample's index; samples
    /// before it are written and the state is the one before the bad sample.
    pub fn run(
        &mut self,
        theta: &[f64],
        y: &[f64],
        u_out: &mut [f64],
        r_out: &mut [f64],
    ) -> Result<ClampCounts> {
        let (nu, ny, nr) = (self.nu, self.ny, self.nr);
        let n_samples = sample_count("y", y.len(), ny, "ny")?;
        check_series("theta", theta.len(), n_samples, 1, "1")?;
        check_series("u", u_out.len(), n_samples, nu, "nu")?;
        check_series("r", r_out.len(), n_samples, nr, "nr")?;
        let mut counts = ClampCounts::default();
        for (k, &th) in theta.iter().enumerate() {
            let yk = row(y, k, ny);
            check_sample("theta", k, &[th])?;
            check_sample("y", k, yk)?;
            let clamp = self.advance(th, yk, row_mut(u_out, k, nu), row_mut(r_out, k, nr));
            counts.add(clamp);
        }
        Ok(counts)
    }

    /// One step at `theta`; lengths and finiteness are checked by the caller.
    fn advance(&mut self, theta: f64, y: &[f64], u_out: &mut [f64], r_out: &mut [f64]) -> Clamp {
        let (n, nu, ny) = (self.n, self.nu, self.ny);
        let (at, clamp) = locate(&self.breakpoints, theta);
        self.w[n..n + ny].copy_from_slice(y);
        match at {
            At::Breakpoint(j) => {
                let fused = self.controllers[j].fused();
                fused.mul_to(&self.w[..n + ny], &mut self.out);
                let (next, rest) = self.out.split_at(n);
                let (u, r) = rest.split_at(nu);
                self.w[..n].copy_from_slice(next);
                u_out.copy_from_slice(u);
                r_out.copy_from_slice(r);
            }
            At::Between(s, t) => {
                if self.current != Some(at) {
                    let seg = &self.segments[s];
                    self.g1.set_interpolated(&seg.g1, &seg.dg1, t);
                    self.g2.set_interpolated(&seg.g2, &seg.dg2, t);
                }
                let (xy, u) = self.w.split_at_mut(n + ny);
                self.g1.mul_to(xy, u);
                let out = &mut self.out[..n + self.nr];
                self.g2.mul_to(&self.w, out);
                let (next, r) = out.split_at(n);
                self.w[..n].copy_from_slice(next);
                u_out.copy_from_slice(&self.w[n + ny..]);
                r_out.copy_from_slice(r);
            }
        }
        self.current = Some(at);
        clamp
    }

    /// Current state `x̂[k]` (length `n`).
    pub fn state(&self) -> &[f64] {
        &self.w[..self.n]
    }

    /// Sets the state to `x0` (length `n`, finite).
    pub fn set_state(&mut self, x0: &[f64]) -> Result<()> {
        check_len("x0", x0.len(), self.n, "n")?;
        check_sample("x0", 0, x0)?;
        self.w[..self.n].copy_from_slice(x0);
        Ok(())
    }

    /// Sets the state to zero.
    pub fn reset(&mut self) {
        self.w[..self.n].fill(0.0);
    }

    /// The breakpoints `θ_0 < … < θ_m`.
    pub fn breakpoints(&self) -> &[f64] {
        &self.breakpoints
    }

    /// The controller at each breakpoint (their states are not used).
    pub fn controllers(&self) -> &[DiscreteController] {
        &self.controllers
    }

    /// Sample time in seconds.
    pub fn dt(&self) -> f64 {
        self.controllers[0].dt()
    }
    /// Number of controller states `n`.
    pub fn n(&self) -> usize {
        self.n
    }
    /// Number of controls `nu`.
    pub fn nu(&self) -> usize {
        self.nu
    }
    /// Number of measurements `ny`.
    pub fn ny(&self) -> usize {
        self.ny
    }
    /// Number of residuals `nr`.
    pub fn nr(&self) -> usize {
        self.nr
    }
}
