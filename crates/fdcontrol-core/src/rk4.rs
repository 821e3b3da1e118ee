//! Classical fourth-order Runge-Kutta, stage by stage (its one-step matrices for a linear
//! system with held inputs are [`crate::discretize`]'s RK4).

use crate::error::{CoreError, Result};
use crate::series::check_len;

/// Stage-by-stage classical RK4 for an autonomous ODE `x' = f(x)`.
///
/// "Autonomous" because every caller holds its inputs constant over a step (zero-order
/// hold), so the right-hand side does not depend on time within the step. The four stage
/// buffers are allocated once by [`Rk4::new`]; [`Rk4::step`] allocates nothing.
#[derive(Debug, Clone)]
pub struct Rk4 {
    k1: Vec<f64>,
    k2: Vec<f64>,
    k3: Vec<f64>,
    k4: Vec<f64>,
    stage: Vec<f64>,
}

impl Rk4 {
    /// Integrator for states of length `dim`.
    pub fn new(dim: usize) -> Self {
        Rk4 {
            k1: vec![0.0; dim],
            k2: vec![0.0; dim],
            k3: vec![0.0; dim],
            k4: vec![0.0; dim],
            stage: vec![0.0; dim],
        }
    }

    /// State length the integrator was built for.
    pub fn dim(&self) -> usize {
        self.stage.len()
    }

    /// Advances `x` by one step of `h` seconds:
    /// `x += h/6 (k1 + 2 k2 + 2 k3 + k4)` with `k1 = f(x)`, `k2 = f(x + h/2 k1)`,
    /// `k3 = f(x + h/2 k2)`, `k4 = f(x + h k3)`.
    ///
    /// `f(x, dx)` writes the derivative of `x` into `dx` (both of length [`Rk4::dim`]).
    pub fn step<F>(&mut self, x: &mut [f64], h: f64, mut f: F) -> Result<()>
    where
        F: FnMut(&[f64], &mut [f64]),
    {
        check_len("x", x.len(), self.dim(), "the integrator's state dimension")?;
        if !h.is_finite() {
            return Err(CoreError::parameter("h", h, "the step must be finite"));
        }
        f(x, &mut self.k1);
        axpy_to(&mut self.stage, x, 0.5 * h, &self.k1);
        f(&self.stage, &mut self.k2);
        axpy_to(&mut self.stage, x, 0.5 * h, &self.k2);
        f(&self.stage, &mut self.k3);
        axpy_to(&mut self.stage, x, h, &self.k3);
        f(&self.stage, &mut self.k4);
        let w = h / 6.0;
        for (i, xi) in x.iter_mut().enumerate() {
            *xi += w * (self.k1[i] + 2.0 * (self.k2[i] + self.k3[i]) + self.k4[i]);
        }
        Ok(())
    }
}

/// `out = x + a * k`.
fn axpy_to(out: &mut [f64], x: &[f64], a: f64, k: &[f64]) {
    for ((o, xi), ki) in out.iter_mut().zip(x).zip(k) {
        *o = xi + a * ki;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    /// Damped oscillator x'' + 2 zeta w x' + w^2 x = 0 as a first-order system.
    fn oscillator() -> DMatrix<f64> {
        let (w, zeta) = (3.0, 0.1);
        DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -w * w, -2.0 * zeta * w])
    }

    fn rk4_solve(a: &DMatrix<f64>, x0: &[f64], t_end: f64, steps: usize) -> Vec<f64> {
        let mut rk = Rk4::new(x0.len());
        let mut x = x0.to_vec();
        let h = t_end / steps as f64;
        for _ in 0..steps {
            rk.step(&mut x, h, |s, ds| {
                for i in 0..s.len() {
                    ds[i] = (0..s.len()).map(|j| a[(i, j)] * s[j]).sum();
                }
            })
            .unwrap();
        }
        x
    }

    #[test]
    fn fourth_order_convergence_on_a_stable_oscillator() {
        let a = oscillator();
        let x0 = [1.0, 0.0];
        let t_end = 2.0;
        let exact = crate::linalg::expm("a", &(&a * t_end)).unwrap()
            * nalgebra::DVector::from_column_slice(&x0);
        let err = |steps| {
            let x = rk4_solve(&a, &x0, t_end, steps);
            ((x[0] - exact[0]).powi(2) + (x[1] - exact[1]).powi(2)).sqrt()
        };
        let errors: Vec<f64> = [20, 40, 80, 160].iter().map(|&s| err(s)).collect();
        for pair in errors.windows(2) {
            let ratio = pair[0] / pair[1];
            assert!(
                (14.0..18.5).contains(&ratio),
                "ratio {ratio}, errors {errors:?}"
            );
        }
    }

    #[test]
    fn bad_arguments_are_errors() {
        let mut rk = Rk4::new(2);
        let mut x = vec![0.0; 3];
        assert!(matches!(
            rk.step(&mut x, 0.1, |_, _| {}),
            Err(CoreError::Length { .. })
        ));
        let mut x = vec![0.0; 2];
        assert!(matches!(
            rk.step(&mut x, f64::NAN, |_, _| {}),
            Err(CoreError::Parameter { .. })
        ));
    }
}
