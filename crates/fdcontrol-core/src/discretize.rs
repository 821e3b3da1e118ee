//! Discretisation of `x' = A x + B w` with `w` held over each sample: the exact zero-order
//! hold or one classical RK4 step, behind the one entry [`discretize`].

use nalgebra::DMatrix;

use crate::error::{CoreError, Result};
use crate::linalg::{check_expm_order, check_finite, check_shape, check_work_size, expm};

/// The names of the discretisation methods, in the order of [`Discretization`]'s variants
/// (as the controller file and the Python API spell them).
pub const METHODS: [&str; 2] = ["zoh", "rk4"];

/// The sample-time rule of fdcontrol: the sample time `dt` (seconds) is fast enough for a
/// mode of `w` rad/s when `w * dt <= SAMPLES_RULE`, about 125 samples per period.
pub const SAMPLES_RULE: f64 = 0.05;

/// How `x' = A x + B w` with `w` held over each sample becomes `x+ = Ad x + Bd w`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Discretization {
    /// Exact zero-order hold: `Ad = e^(A dt)`, `Bd = ∫_0^dt e^(A s) ds B`.
    Zoh,
    /// One classical RK4 step of length `dt`.
    Rk4,
}

impl Discretization {
    /// The method's name, one of [`METHODS`].
    pub fn name(self) -> &'static str {
        match self {
            Discretization::Zoh => METHODS[0],
            Discretization::Rk4 => METHODS[1],
        }
    }

    /// The method named `name` (one of [`METHODS`]), `None` for any other name.
    pub fn from_name(name: &str) -> Option<Self> {
        [Discretization::Zoh, Discretization::Rk4]
            .into_iter()
            .find(|m| m.name() == name)
    }
}

/// `(Ad, Bd)` of `x' = A x + B w` with `w` held over a sample of `dt` seconds, by `method`.
///
/// `A` must be square (`n x n`), `B` have as many rows (`n x m`), both finite, and `dt`
/// finite and positive. ZOH reads `(Ad, Bd)` off the exponential of `[[A, B], [0, 0]] dt`
/// (Van Loan 1978) when `m <= n`; for more inputs than states it reads
/// `(Ad, Γ) = (e^(A dt), ∫_0^dt e^(A s) ds)` off the `2n x 2n` exponential of
/// `[[A, I], [0, 0]] dt` and forms `Bd = Γ B`, so the cost is `O(n^3 + n^2 m)`, never
/// `O((n + m)^3)`. The exponential's order (at most `2n`) is checked against
/// [`crate::MAX_EXPM_ORDER`] and `B`, `Bd` against [`crate::MAX_WORK_ENTRIES`] before anything is
/// allocated. RK4 is `P = I + hA/2 + (hA)^2/6 + (hA)^3/24`, `Ad = I + hA P`, `Bd = h P B`
/// (`h = dt`), exactly what [`crate::Rk4::step`] computes for that ODE, up to rounding.
pub fn discretize(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    dt: f64,
    method: Discretization,
) -> Result<(DMatrix<f64>, DMatrix<f64>)> {
    check_held_input_ode(a, b, dt, method)?;
    match method {
        Discretization::Zoh => zoh_matrices(a, b, dt),
        Discretization::Rk4 => rk4_matrices(a, b, dt),
    }
}

/// Checks that a sample time is finite and positive.
pub fn check_dt(dt: f64) -> Result<()> {
    if dt.is_finite() && dt > 0.0 {
        Ok(())
    } else {
        Err(CoreError::parameter(
            "dt",
            dt,
            "the sample time must be finite and > 0 seconds",
        ))
    }
}

/// Checks the data of `x' = A x + B w` with `w` held over a step of `dt` seconds: `A` square
/// and `B` with as many rows, both finite, `dt` finite and positive, and the work of `method`
/// within the budgets ([`crate::MAX_EXPM_ORDER`], [`crate::MAX_WORK_ENTRIES`]).
fn check_held_input_ode(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    dt: f64,
    method: Discretization,
) -> Result<()> {
    let n = a.nrows();
    check_shape("A", a, n, n, "square (n x n)")?;
    check_shape("B", b, n, b.ncols(), &format!("{n}x(m) (n rows, as A)"))?;
    check_discretization_work(n, b.ncols(), method)?;
    check_finite("A", a)?;
    check_finite("B", b)?;
    check_dt(dt)
}

/// Checks that discretising `n` states and `m` held inputs by `method` stays within the
/// budgets: `A` (`n x n`), `B` and `Bd` (`n x m`) within [`crate::MAX_WORK_ENTRIES`] entries,
/// and for ZOH the exponential's order (`n + m` or `2n`, see [`discretize`]) within
/// [`crate::MAX_EXPM_ORDER`]. Callers that copy `A` and `B` from elsewhere check this first.
pub fn check_discretization_work(n: usize, m: usize, method: Discretization) -> Result<()> {
    check_work_size("A", n, n)?;
    check_work_size("B", n, m)?;
    if method == Discretization::Zoh {
        let path = ZohPath::of(n, m);
        check_expm_order(path.name(), path.order(n, m))?;
    }
    Ok(())
}

/// Which exponential gives the ZOH of `n` states and `m` inputs (see [`discretize`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ZohPath {
    /// `[[A, B], [0, 0]]`, order `n + m`: when `m <= n`.
    WithInputs,
    /// `[[A, I], [0, 0]]`, order `2n`, then `Bd = Γ B`: when `m > n`.
    WithIdentity,
}

impl ZohPath {
    /// The path for `n` states and `m` inputs: the smaller exponential.
    fn of(n: usize, m: usize) -> Self {
        if m <= n {
            ZohPath::WithInputs
        } else {
            ZohPath::WithIdentity
        }
    }

    /// The exponential's name in errors.
    fn name(self) -> &'static str {
        match self {
            ZohPath::WithInputs => "[[A, B], [0, 0]]*dt",
            ZohPath::WithIdentity => "[[A, I], [0, 0]]*dt",
        }
    }

    /// The exponential's order.
    fn order(self, n: usize, m: usize) -> usize {
        match self {
            ZohPath::WithInputs => n.saturating_add(m),
            ZohPath::WithIdentity => n.saturating_mul(2),
        }
    }
}

/// ZOH matrices (see [`discretize`]); the data are checked by the caller.
fn zoh_matrices(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    dt: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>)> {
    let n = a.nrows();
    let path = ZohPath::of(n, b.ncols());
    match path {
        ZohPath::WithInputs => van_loan(path.name(), a, b, dt),
        ZohPath::WithIdentity => {
            let (ad, gamma) = van_loan(path.name(), a, &DMatrix::identity(n, n), dt)?;
            Ok((ad, gamma * b))
        }
    }
}

/// `(Ad, Bd)` read off `e^(M dt) = [[Ad, Bd], [0, I]]` with `M = [[A, B], [0, 0]]`, the
/// exponential named `what` in errors.
fn van_loan(
    what: &str,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    dt: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>)> {
    let (n, m) = (a.nrows(), b.ncols());
    let mut aug = DMatrix::<f64>::zeros(n + m, n + m);
    aug.view_mut((0, 0), (n, n)).copy_from(&(a * dt));
    aug.view_mut((0, n), (n, m)).copy_from(&(b * dt));
    let e = expm(what, &aug)?;
    Ok((
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, m)).into_owned(),
    ))
}

/// One RK4 step as matrices (Horner form of `P`); the data are checked by the caller, the
/// result here (an overflow is a parameter error naming `dt`).
fn rk4_matrices(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    dt: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>)> {
    let n = a.nrows();
    let ident = DMatrix::<f64>::identity(n, n);
    let ha = a * dt;
    // Horner: P = I + hA/2 (I + hA/3 (I + hA/4)).
    let p = &ident + &ha * (&ident + &ha * (&ident + &ha / 4.0) / 3.0) / 2.0;
    let ad = &ident + &ha * &p;
    let bd = (&p * b) * dt;
    for (name, m) in [("Ad", &ad), ("Bd", &bd)] {
        check_finite(name, m).map_err(|_| {
            CoreError::parameter(
                "dt",
                dt,
                format!("the RK4 step matrix {name} overflows double precision"),
            )
        })?;
    }
    Ok((ad, bd))
}

#[cfg(test)]
mod tests;
