//! Warnings about the controller at the data's sample time: too slow a sample time for its
//! fastest mode, and an unstable discrete controller (for a schedule, the controller at each
//! breakpoint).
//!
//! Both need the controller's poles, a Schur decomposition of `O(n³)`: it is computed up to
//! the order [`MAX_POLE_ORDER`] (about a second there). Above it, cheap bounds stand in
//! (`max |λ| <= min(‖M‖₁, ‖M‖∞)`): a bound that clears the check clears it, else the
//! warning says that the check was not made and why.

use fdcontrol_core::{DiscreteController, SAMPLES_RULE};
use fdcontrol_file::{ControllerFile, DiscreteOrigin, Schedule};
use nalgebra::{DMatrix, Schur};

use crate::text::{approx, num};

/// Iterations allowed to the Schur decomposition.
const SCHUR_ITERATIONS: usize = 10_000;

/// Largest controller order whose poles are computed for the warnings (a Schur
/// decomposition; `n = 2000` took 48 s).
pub const MAX_POLE_ORDER: usize = 512;

/// Why a check was not made.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Unchecked {
    /// The eigenvalue iteration did not converge.
    NoConvergence,
    /// The order is above [`MAX_POLE_ORDER`] and the norm bound does not clear the check.
    TooLarge {
        /// The controller's order.
        n: usize,
        /// The norm bound on `max |λ|`.
        bound: f64,
    },
}

/// `min(‖m‖₁, ‖m‖∞)`, a bound on the spectral radius of `m`.
fn norm_bound(m: &DMatrix<f64>) -> f64 {
    let one = m
        .column_iter()
        .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let inf = m
        .row_iter()
        .map(|r| r.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    one.min(inf)
}

/// Eigenvalues `(re, im)` of `m`, `None` when the iteration does not converge.
fn eigenvalues(m: &DMatrix<f64>) -> Option<Vec<(f64, f64)>> {
    if m.is_empty() {
        return Some(Vec::new());
    }
    let schur = Schur::try_new(m.clone(), f64::EPSILON, SCHUR_ITERATIONS)?;
    Some(
        schur
            .complex_eigenvalues()
            .iter()
            .map(|z| (z.re, z.im))
            .collect(),
    )
}

/// Fastest mode `w_fast` of the controller in rad/s, with the form it was computed from:
/// `max |λ|` of the continuous `a + b_u c`, or else `max |ln z| / dt` of the file's discrete
/// `Ad + Bud c`. Above [`MAX_POLE_ORDER`], the continuous form's norm bound (an upper bound on
/// `w_fast`); nothing for a discrete form (`|ln z|` has no such bound). `Err` when no
/// eigenvalues could be computed, or the order is too large for them.
pub(crate) fn fastest_mode(file: &ControllerFile) -> Result<(f64, &'static str), Unchecked> {
    if let Some(c) = file.continuous() {
        let m = c.a() + c.b_u() * c.c();
        if m.nrows() > MAX_POLE_ORDER {
            return Ok((norm_bound(&m), "continuous form, norm bound"));
        }
        let poles = eigenvalues(&m).ok_or(Unchecked::NoConvergence)?;
        let w = poles
            .iter()
            .map(|&(re, im)| re.hypot(im))
            .fold(0.0, f64::max);
        return Ok((w, "continuous form"));
    }
    let Some(d) = file.discrete().map(|d| d.controller()) else {
        return Err(Unchecked::NoConvergence);
    };
    discrete_fastest_mode(d)
}

/// Fastest mode `max |ln z| / dt` of the discrete `Ad + Bud c` of `d`, rad/s (see
/// [`fastest_mode`]).
fn discrete_fastest_mode(d: &DiscreteController) -> Result<(f64, &'static str), Unchecked> {
    let m = d.a() + d.b_u() * d.c();
    if m.nrows() > MAX_POLE_ORDER {
        let bound = f64::INFINITY;
        return Err(Unchecked::TooLarge {
            n: m.nrows(),
            bound,
        });
    }
    let z = eigenvalues(&m).ok_or(Unchecked::NoConvergence)?;
    let w = z
        .iter()
        .map(|&(re, im)| re.hypot(im).ln().hypot(im.atan2(re)))
        .fold(0.0, f64::max);
    Ok((w / d.dt(), "discrete form, |ln z|/dt"))
}

/// Spectral radius of the running controller, `max |z|` of `Ad + Bud c`; above
/// [`MAX_POLE_ORDER`] its norm bound when that is below 1 (stable), else `Err`.
pub(crate) fn spectral_radius(runtime: &DiscreteController) -> Result<f64, Unchecked> {
    radius(runtime.a() + runtime.b_u() * runtime.c())
}

/// `max |z|` of the eigenvalues of `m`; above [`MAX_POLE_ORDER`] its norm bound when that
/// is below 1, else `Err`.
fn radius(m: DMatrix<f64>) -> Result<f64, Unchecked> {
    if m.nrows() > MAX_POLE_ORDER {
        let bound = norm_bound(&m);
        return if bound < 1.0 {
            Ok(bound)
        } else {
            Err(Unchecked::TooLarge {
                n: m.nrows(),
                bound,
            })
        };
    }
    let z = eigenvalues(&m).ok_or(Unchecked::NoConvergence)?;
    Ok(z.iter().map(|&(re, im)| re.hypot(im)).fold(0.0, f64::max))
}

/// Why a check was not made, for a warning: `what` is the check.
fn not_checked(what: &str, why: Unchecked) -> String {
    match why {
        Unchecked::NoConvergence => {
            format!("the controller's poles could not be computed, so {what} is not checked")
        }
        Unchecked::TooLarge { n, bound } => {
            let bound = if bound.is_finite() {
                format!(
                    " and the norm bound {} on its poles does not clear it",
                    approx(bound, 4)
                )
            } else {
                String::new()
            };
            format!(
                "the controller has {n} states, more than the {MAX_POLE_ORDER} whose poles are \
                 computed before a replay (fdcontrol_cli::MAX_POLE_ORDER){bound}, so {what} is \
                 not checked"
            )
        }
    }
}

/// Whether the file's controller was designed in discrete time (no continuous form, discrete
/// method `discrete-design`): the sample-time rule, which asks that a discretisation follow
/// the continuous controller, does not apply to it (it runs at its own `dt` only).
fn designed_in_discrete_time(file: &ControllerFile) -> bool {
    file.continuous().is_none()
        && file
            .discrete()
            .is_some_and(|d| d.method() == DiscreteOrigin::DiscreteDesign)
}

/// The warnings (one line each, without the `warning: ` prefix) for replaying `file` with
/// `runtime` at `dt` seconds; `open_loop`: the stability checked is that of the observer
/// `Ad` alone (the recorded controls drive it), not of the compensator `Ad + Bud c`.
pub(crate) fn warnings(
    file: &ControllerFile,
    runtime: &DiscreteController,
    dt: f64,
    open_loop: bool,
) -> Vec<String> {
    let mut out = Vec::new();
    let rule = if designed_in_discrete_time(file) {
        None
    } else {
        Some(fastest_mode(file))
    };
    match rule {
        None => {}
        Some(Ok((w, from))) if w * dt > SAMPLES_RULE && from.ends_with("norm bound") => {
            out.push(not_checked(
                "the sample time",
                Unchecked::TooLarge {
                    n: file.n(),
                    bound: w,
                },
            ));
        }
        Some(Ok((w, from))) if w * dt > SAMPLES_RULE => out.push(format!(
            "the sample time {} s is too slow for the controller's fastest mode {} rad/s \
             ({from}): w_fast*dt = {} > {SAMPLES_RULE} (fdcontrol's sample-time rule, about \
             125 samples per period of the fastest mode)",
            num(dt),
            approx(w, 4),
            approx(w * dt, 3)
        )),
        Some(Ok(_)) => {}
        Some(Err(why)) => out.push(not_checked("the sample time", why)),
    }
    if open_loop {
        match radius(runtime.a().clone()) {
            Ok(rho) if rho > 1.0 => out.push(format!(
                "the observer is unstable (spectral radius of Ad {} > 1 at dt = {} s): an \
                 open-loop replay through it diverges",
                approx(rho, 6),
                num(dt)
            )),
            Ok(_) => {}
            Err(why) => out.push(not_checked("the stability of the observer", why)),
        }
        return out;
    }
    match spectral_radius(runtime) {
        Ok(rho) if rho > 1.0 => out.push(format!(
            "the discrete controller is unstable (spectral radius {} > 1 at dt = {} s): a \
             replay of recorded data through it diverges",
            approx(rho, 6),
            num(dt)
        )),
        Ok(_) => {}
        Err(Unchecked::NoConvergence) => out.push(
            "the discrete controller's poles could not be computed, so its stability is not \
             checked"
                .to_owned(),
        ),
        Err(why) => out.push(not_checked("the stability of the discrete controller", why)),
    }
    out
}

/// The warnings (one line each, without the `warning: ` prefix) for replaying `schedule` at
/// its own sample time: the sample-time rule (unless designed in discrete time) and the
/// stability of the controller frozen at each breakpoint (`open_loop`: of its observer `Ad`
/// alone). Frozen-parameter stability at the breakpoints is what is checked; it does not
/// prove the interpolated or the time-varying controller stable.
pub(crate) fn schedule_warnings(schedule: &Schedule, open_loop: bool) -> Vec<String> {
    let k = schedule.controller();
    let dt = k.dt();
    let unit = match schedule.unit() {
        "" => String::new(),
        unit => format!(" {unit}"),
    };
    let mut out = Vec::new();
    for (theta, d) in k.breakpoints().iter().zip(k.controllers()) {
        let at = format!(
            "at the breakpoint {} = {}{unit}",
            crate::text::name(schedule.parameter()),
            num(*theta)
        );
        if schedule.method() != DiscreteOrigin::DiscreteDesign {
            match discrete_fastest_mode(d) {
                Ok((w, from)) if w * dt > SAMPLES_RULE => out.push(format!(
                    "{at}: the sample time {} s is too slow for the controller's fastest mode \
                     {} rad/s ({from}): w_fast*dt = {} > {SAMPLES_RULE}",
                    num(dt),
                    approx(w, 4),
                    approx(w * dt, 3)
                )),
                Ok(_) => {}
                Err(why) => out.push(format!("{at}: {}", not_checked("the sample time", why))),
            }
        }
        if open_loop {
            match radius(d.a().clone()) {
                Ok(rho) if rho > 1.0 => out.push(format!(
                    "{at}: the observer is unstable (spectral radius of Ad {} > 1 at dt = {} \
                     s): an open-loop replay through it diverges",
                    approx(rho, 6),
                    num(dt)
                )),
                Ok(_) => {}
                Err(why) => out.push(format!(
                    "{at}: {}",
                    not_checked("the stability of the observer", why)
                )),
            }
            continue;
        }
        match spectral_radius(d) {
            Ok(rho) if rho > 1.0 => out.push(format!(
                "{at}: the discrete controller is unstable (spectral radius {} > 1 at dt = {} \
                 s): a replay of recorded data through it diverges",
                approx(rho, 6),
                num(dt)
            )),
            Ok(_) => {}
            Err(why) => out.push(format!(
                "{at}: {}",
                not_checked("the stability of the discrete controller", why)
            )),
        }
    }
    out
}
