//! Warnings about the controller at the data's sample time: too slow a sample time for its
//! fastest mode, and an unstable discrete controller.

use fdcontrol_core::{DiscreteController, SAMPLES_RULE};
use fdcontrol_file::{ControllerFile, DiscreteOrigin};
use nalgebra::{DMatrix, Schur};

use crate::text::{approx, num};

/// Iterations allowed to the Schur decomposition.
const SCHUR_ITERATIONS: usize = 10_000;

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
/// `Ad + Bud c`. `None` when no eigenvalues could be computed.
pub(crate) fn fastest_mode(file: &ControllerFile) -> Option<(f64, &'static str)> {
    if let Some(c) = file.continuous() {
        let poles = eigenvalues(&(c.a() + c.b_u() * c.c()))?;
        let w = poles
            .iter()
            .map(|&(re, im)| re.hypot(im))
            .fold(0.0, f64::max);
        return Some((w, "continuous form"));
    }
    let d = file.discrete()?.controller();
    let z = eigenvalues(&(d.a() + d.b_u() * d.c()))?;
    let w = z
        .iter()
        .map(|&(re, im)| re.hypot(im).ln().hypot(im.atan2(re)))
        .fold(0.0, f64::max);
    Some((w / d.dt(), "discrete form, |ln z|/dt"))
}

/// Spectral radius of the running controller, `max |z|` of `Ad + Bud c`.
pub(crate) fn spectral_radius(runtime: &DiscreteController) -> Option<f64> {
    let z = eigenvalues(&(runtime.a() + runtime.b_u() * runtime.c()))?;
    Some(z.iter().map(|&(re, im)| re.hypot(im)).fold(0.0, f64::max))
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
/// `runtime` at `dt` seconds.
pub(crate) fn warnings(
    file: &ControllerFile,
    runtime: &DiscreteController,
    dt: f64,
) -> Vec<String> {
    let mut out = Vec::new();
    let rule = if designed_in_discrete_time(file) {
        None
    } else {
        Some(fastest_mode(file))
    };
    match rule {
        None => {}
        Some(Some((w, from))) if w * dt > SAMPLES_RULE => out.push(format!(
            "the sample time {} s is too slow for the controller's fastest mode {} rad/s \
             ({from}): w_fast*dt = {} > {SAMPLES_RULE} (fdcontrol's sample-time rule, about \
             125 samples per period of the fastest mode)",
            num(dt),
            approx(w, 4),
            approx(w * dt, 3)
        )),
        Some(Some(_)) => {}
        Some(None) => out.push(
            "the controller's poles could not be computed, so the sample time is not checked"
                .to_owned(),
        ),
    }
    match spectral_radius(runtime) {
        Some(rho) if rho > 1.0 => out.push(format!(
            "the discrete controller is unstable (spectral radius {} > 1 at dt = {} s): a \
             replay of recorded data through it diverges",
            approx(rho, 6),
            num(dt)
        )),
        Some(_) => {}
        None => out.push(
            "the discrete controller's poles could not be computed, so its stability is not \
             checked"
                .to_owned(),
        ),
    }
    out
}
