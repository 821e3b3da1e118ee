//! Continuous-time LTI state space and its discretisation (exact ZOH or one RK4 step).

use nalgebra::DMatrix;

use crate::error::{CoreError, Result};
use crate::linalg::{check_finite, check_shape, check_work_size, expm};
use crate::rk4::rk4_matrices;

/// How `x' = A x + B w` with `w` held over each sample becomes `x+ = Ad x + Bd w`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Discretization {
    /// Exact zero-order hold: `Ad = e^(A dt)`, `Bd = ∫_0^dt e^(A s) ds B` ([`zoh_matrices`]).
    Zoh,
    /// One classical RK4 step of length `dt` ([`rk4_matrices`]).
    Rk4,
}

impl Discretization {
    /// `(Ad, Bd)` of `x' = A x + B w` at sample time `dt` seconds.
    pub fn matrices(
        self,
        a: &DMatrix<f64>,
        b: &DMatrix<f64>,
        dt: f64,
    ) -> Result<(DMatrix<f64>, DMatrix<f64>)> {
        match self {
            Discretization::Zoh => zoh_matrices(a, b, dt),
            Discretization::Rk4 => rk4_matrices(a, b, dt),
        }
    }
}

/// Continuous-time system `x' = A x + B u`, `y = C x + D u` (time in seconds).
///
/// Construction validates shapes and finiteness, so every `StateSpace` is well formed.
#[derive(Debug, Clone, PartialEq)]
pub struct StateSpace {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    c: DMatrix<f64>,
    d: DMatrix<f64>,
}

/// Discrete-time system `x[k+1] = Ad x[k] + Bd u[k]`, `y[k] = C x[k] + D u[k]`,
/// sampled every `dt` seconds.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteStateSpace {
    /// State transition matrix `Ad = e^(A dt)`.
    pub ad: DMatrix<f64>,
    /// Input matrix `Bd = ∫_0^dt e^(A s) ds B`.
    pub bd: DMatrix<f64>,
    /// Output matrix (unchanged by ZOH).
    pub c: DMatrix<f64>,
    /// Feedthrough matrix (unchanged by ZOH).
    pub d: DMatrix<f64>,
    /// Sample time in seconds.
    pub dt: f64,
}

impl StateSpace {
    /// Builds `(A, B, C, D)` after checking `A: n x n`, `B: n x m`, `C: p x n`, `D: p x m`
    /// and that every entry is finite. `n` is taken from `A`, `m` from `B`, `p` from `C`.
    pub fn new(a: DMatrix<f64>, b: DMatrix<f64>, c: DMatrix<f64>, d: DMatrix<f64>) -> Result<Self> {
        let n = a.nrows();
        check_shape("A", &a, n, n, "square (n x n)")?;
        check_shape("B", &b, n, b.ncols(), &format!("{n}x(m) (n rows, as A)"))?;
        let (m, p) = (b.ncols(), c.nrows());
        check_shape("C", &c, p, n, &format!("(p)x{n} (n columns, as A)"))?;
        check_shape("D", &d, p, m, &format!("{p}x{m} (p x m)"))?;
        for (name, mat) in [("A", &a), ("B", &b), ("C", &c), ("D", &d)] {
            check_finite(name, mat)?;
        }
        Ok(StateSpace { a, b, c, d })
    }

    /// State matrix `A`.
    pub fn a(&self) -> &DMatrix<f64> {
        &self.a
    }
    /// Input matrix `B`.
    pub fn b(&self) -> &DMatrix<f64> {
        &self.b
    }
    /// Output matrix `C`.
    pub fn c(&self) -> &DMatrix<f64> {
        &self.c
    }
    /// Feedthrough matrix `D`.
    pub fn d(&self) -> &DMatrix<f64> {
        &self.d
    }
    /// Number of states `n`.
    pub fn nstates(&self) -> usize {
        self.a.nrows()
    }
    /// Number of inputs `m`.
    pub fn ninputs(&self) -> usize {
        self.b.ncols()
    }
    /// Number of outputs `p`.
    pub fn noutputs(&self) -> usize {
        self.c.nrows()
    }

    /// Zero-order-hold discretisation at sample time `dt` seconds (inputs held over each step).
    pub fn zoh(&self, dt: f64) -> Result<DiscreteStateSpace> {
        let (ad, bd) = zoh_matrices(&self.a, &self.b, dt)?;
        Ok(DiscreteStateSpace {
            ad,
            bd,
            c: self.c.clone(),
            d: self.d.clone(),
            dt,
        })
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
/// and `B` with as many rows, both finite, `dt` finite and positive.
pub(crate) fn check_held_input_ode(a: &DMatrix<f64>, b: &DMatrix<f64>, dt: f64) -> Result<()> {
    let n = a.nrows();
    check_shape("A", a, n, n, "square (n x n)")?;
    check_shape("B", b, n, b.ncols(), &format!("{n}x(m) (n rows, as A)"))?;
    check_finite("A", a)?;
    check_finite("B", b)?;
    let size = n.saturating_add(b.ncols());
    check_work_size("[[A, B], [0, 0]]", size, size)?;
    check_dt(dt)
}

/// ZOH matrices `(Ad, Bd)` of `x' = A x + B u` at sample time `dt` seconds, read off the
/// exponential of the augmented matrix `[[A, B], [0, 0]] dt`:
/// `e^(M dt) = [[Ad, Bd], [0, I]]` (Van Loan 1978).
pub fn zoh_matrices(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    dt: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>)> {
    check_held_input_ode(a, b, dt)?;
    let (n, m) = (a.nrows(), b.ncols());
    let mut aug = DMatrix::<f64>::zeros(n + m, n + m);
    aug.view_mut((0, 0), (n, n)).copy_from(&(a * dt));
    aug.view_mut((0, n), (n, m)).copy_from(&(b * dt));
    let e = expm("[[A, B], [0, 0]]*dt", &aug)?;
    Ok((
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, m)).into_owned(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scalar_closed_form() {
        // x' = a x + b u: Ad = e^(a dt), Bd = (e^(a dt) - 1) b / a.
        for &(a, b, dt) in &[(-2.0, 3.0, 0.1), (0.5, -1.0, 0.01), (-1e3, 2.0, 1e-3)] {
            let (ad, bd) = zoh_matrices(
                &DMatrix::from_element(1, 1, a),
                &DMatrix::from_element(1, 1, b),
                dt,
            )
            .unwrap();
            let e: f64 = (a * dt).exp();
            assert!((ad[(0, 0)] - e).abs() <= 1e-14 * e.abs());
            let want_b = (e - 1.0) * b / a;
            assert!((bd[(0, 0)] - want_b).abs() <= 1e-13 * want_b.abs());
        }
    }

    #[test]
    fn diagonal_closed_form() {
        let diag = [-1.0, -10.0, 0.3];
        let a = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&diag));
        let b = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 2.0, -1.0, 0.0, 4.0]);
        let dt = 0.05;
        let (ad, bd) = zoh_matrices(&a, &b, dt).unwrap();
        for i in 0..3 {
            let e: f64 = (diag[i] * dt).exp();
            assert!((ad[(i, i)] - e).abs() < 1e-15);
            for j in 0..2 {
                let want = (e - 1.0) / diag[i] * b[(i, j)];
                assert!((bd[(i, j)] - want).abs() < 1e-15);
            }
        }
        assert!((ad.sum() - ad.diagonal().sum()).abs() < 1e-15);
    }

    #[test]
    fn double_integrator_closed_form() {
        // x1' = x2, x2' = u: Ad = [[1, dt], [0, 1]], Bd = [dt^2/2, dt].
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        for dt in [1e-3, 0.1, 2.5, 40.0] {
            let (ad, bd) = zoh_matrices(&a, &b, dt).unwrap();
            let want_a = DMatrix::from_row_slice(2, 2, &[1.0, dt, 0.0, 1.0]);
            let want_b = DMatrix::from_row_slice(2, 1, &[dt * dt / 2.0, dt]);
            assert!((&ad - &want_a).norm() <= 1e-15 * want_a.norm());
            assert!((&bd - &want_b).norm() <= 1e-15 * want_b.norm());
        }
    }

    /// `Ad = sum_k (A dt)^k / k!` and `Bd = sum_k A^k dt^(k+1) / (k+1)! B`, summed far past
    /// convergence for `||A dt|| ~ 1`.
    fn zoh_series(a: &DMatrix<f64>, b: &DMatrix<f64>, dt: f64) -> (DMatrix<f64>, DMatrix<f64>) {
        let n = a.nrows();
        let mut term = DMatrix::<f64>::identity(n, n);
        let mut ad = term.clone();
        let mut integral = DMatrix::<f64>::identity(n, n) * dt;
        let mut iterm = integral.clone();
        for k in 1..60 {
            term = &term * a * (dt / k as f64);
            ad += &term;
            iterm = &iterm * a * (dt / (k + 1) as f64);
            integral += &iterm;
        }
        (ad, integral * b)
    }

    #[test]
    fn matches_a_high_accuracy_series() {
        let a = DMatrix::from_row_slice(
            4,
            4,
            &[
                -0.5, 1.2, 0.0, 0.3, -1.1, -0.2, 0.4, 0.0, 0.2, 0.0, -2.0, 1.5, 0.0, -0.6, -1.0,
                -0.1,
            ],
        );
        let b = DMatrix::from_row_slice(4, 2, &[1.0, 0.0, 0.0, 1.0, 0.5, -0.5, 2.0, 0.1]);
        for dt in [0.01, 0.3, 1.0] {
            let (ad, bd) = zoh_matrices(&a, &b, dt).unwrap();
            let (sa, sb) = zoh_series(&a, &b, dt);
            assert!((&ad - &sa).norm() <= 1e-14 * sa.norm(), "dt = {dt}");
            assert!((&bd - &sb).norm() <= 1e-14 * sb.norm(), "dt = {dt}");
        }
    }

    #[test]
    fn rk4_matrices_approach_zoh_at_fourth_order() {
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -9.0, -0.6]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let local_err = |dt: f64| {
            let (za, zb) = Discretization::Zoh.matrices(&a, &b, dt).unwrap();
            let (ra, rb) = Discretization::Rk4.matrices(&a, &b, dt).unwrap();
            (&za - &ra).norm() + (&zb - &rb).norm()
        };
        // Local error of RK4 is O(dt^5): halving dt divides it by about 32.
        let ratio = local_err(0.02) / local_err(0.01);
        assert!((28.0..36.0).contains(&ratio), "ratio {ratio}");
    }

    #[test]
    fn zero_dt_and_bad_shapes_are_errors() {
        let a = DMatrix::zeros(2, 2);
        let b = DMatrix::zeros(2, 1);
        for dt in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                zoh_matrices(&a, &b, dt),
                Err(CoreError::Parameter { .. })
            ));
        }
        assert!(matches!(
            zoh_matrices(&a, &DMatrix::zeros(3, 1), 0.1),
            Err(CoreError::Shape { ref name, .. }) if name == "B"
        ));
        assert!(matches!(
            StateSpace::new(a.clone(), b.clone(), DMatrix::zeros(1, 2), DMatrix::zeros(2, 1)),
            Err(CoreError::Shape { ref name, .. }) if name == "D"
        ));
    }

    #[test]
    fn state_space_zoh_keeps_output_equation() {
        let ss = StateSpace::new(
            DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -4.0, -0.4]),
            DMatrix::from_row_slice(2, 1, &[0.0, 1.0]),
            DMatrix::from_row_slice(1, 2, &[1.0, 0.0]),
            DMatrix::zeros(1, 1),
        )
        .unwrap();
        let dss = ss.zoh(0.01).unwrap();
        assert_eq!(&dss.c, ss.c());
        assert_eq!(dss.dt, 0.01);
        assert_eq!((ss.nstates(), ss.ninputs(), ss.noutputs()), (2, 1, 1));
    }
}
