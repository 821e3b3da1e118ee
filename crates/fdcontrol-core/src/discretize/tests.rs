use super::*;
use crate::rk4::Rk4;

fn zoh(a: &DMatrix<f64>, b: &DMatrix<f64>, dt: f64) -> Result<(DMatrix<f64>, DMatrix<f64>)> {
    discretize(a, b, dt, Discretization::Zoh)
}

fn rk4(a: &DMatrix<f64>, b: &DMatrix<f64>, dt: f64) -> Result<(DMatrix<f64>, DMatrix<f64>)> {
    discretize(a, b, dt, Discretization::Rk4)
}

#[test]
fn scalar_closed_form() {
    // x' = a x + b u: Ad = e^(a dt), Bd = (e^(a dt) - 1) b / a.
    for &(a, b, dt) in &[(-2.0, 3.0, 0.1), (0.5, -1.0, 0.01), (-1e3, 2.0, 1e-3)] {
        let (ad, bd) = zoh(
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
    let (ad, bd) = zoh(&a, &b, dt).unwrap();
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
        let (ad, bd) = zoh(&a, &b, dt).unwrap();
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
            -0.5, 1.2, 0.0, 0.3, -1.1, -0.2, 0.4, 0.0, 0.2, 0.0, -2.0, 1.5, 0.0, -0.6, -1.0, -0.1,
        ],
    );
    let b = DMatrix::from_row_slice(4, 2, &[1.0, 0.0, 0.0, 1.0, 0.5, -0.5, 2.0, 0.1]);
    for dt in [0.01, 0.3, 1.0] {
        let (ad, bd) = zoh(&a, &b, dt).unwrap();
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
        let (za, zb) = zoh(&a, &b, dt).unwrap();
        let (ra, rb) = rk4(&a, &b, dt).unwrap();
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
        assert!(matches!(zoh(&a, &b, dt), Err(CoreError::Parameter { .. })));
    }
    assert!(matches!(
        zoh(&a, &DMatrix::zeros(3, 1), 0.1),
        Err(CoreError::Shape { ref name, .. }) if name == "B"
    ));
}

#[test]
fn stage_integrator_equals_one_step_matrices() {
    let a = DMatrix::from_row_slice(3, 3, &[-1.0, 2.0, 0.5, -0.3, -4.0, 1.0, 0.0, 0.7, -0.2]);
    let b = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.5, -1.0, 0.0, 2.0]);
    let w = [0.7, -1.3];
    let dt = 0.05;
    let (ad, bd) = rk4(&a, &b, dt).unwrap();
    let mut x = vec![0.3, -0.2, 1.1];
    let mut rk = Rk4::new(3);
    for _ in 0..50 {
        let want: Vec<f64> = (0..3)
            .map(|i| {
                (0..3).map(|j| ad[(i, j)] * x[j]).sum::<f64>()
                    + (0..2).map(|j| bd[(i, j)] * w[j]).sum::<f64>()
            })
            .collect();
        rk.step(&mut x, dt, |s, ds| {
            for i in 0..3 {
                ds[i] = (0..3).map(|j| a[(i, j)] * s[j]).sum::<f64>()
                    + (0..2).map(|j| b[(i, j)] * w[j]).sum::<f64>();
            }
        })
        .unwrap();
        let scale = want.iter().map(|v| v.abs()).fold(0.0, f64::max);
        for i in 0..3 {
            assert!((x[i] - want[i]).abs() <= 1e-13 * scale, "{x:?} vs {want:?}");
        }
    }
}

#[test]
fn rk4_bad_arguments_are_errors() {
    let a = DMatrix::zeros(2, 2);
    assert!(rk4(&a, &DMatrix::zeros(2, 1), 0.0).is_err());
    assert!(rk4(&a, &DMatrix::zeros(3, 1), 0.1).is_err());
    let big = DMatrix::from_element(1, 1, 1e300);
    assert!(matches!(
        rk4(&big, &DMatrix::zeros(1, 1), 1e10),
        Err(CoreError::Parameter { .. })
    ));
}

#[test]
fn method_names_round_trip() {
    for (method, name) in [(Discretization::Zoh, "zoh"), (Discretization::Rk4, "rk4")] {
        assert_eq!(method.name(), name);
        assert_eq!(Discretization::from_name(name), Some(method));
    }
    assert_eq!(METHODS, ["zoh", "rk4"]);
    assert_eq!(Discretization::from_name("euler"), None);
}

/// The ZOH by the full Van Loan exponential of `[[A, B], [0, 0]] dt` of order `n + m`, the
/// textbook form, whatever `m`.
fn zoh_full_augmented(a: &DMatrix<f64>, b: &DMatrix<f64>, dt: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let (n, m) = (a.nrows(), b.ncols());
    let mut aug = DMatrix::<f64>::zeros(n + m, n + m);
    aug.view_mut((0, 0), (n, n)).copy_from(&(a * dt));
    aug.view_mut((0, n), (n, m)).copy_from(&(b * dt));
    let e = crate::linalg::expm("aug", &aug).unwrap();
    (
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, m)).into_owned(),
    )
}

#[test]
fn many_inputs_use_the_state_sized_exponential_and_agree_with_the_full_one() {
    // m = 40 inputs on n = 3 states: Bd = Γ B from the 6x6 exponential.
    let a = DMatrix::from_row_slice(3, 3, &[-1.0, 2.0, 0.5, -0.3, -4.0, 1.0, 0.0, 0.7, -0.2]);
    let b = DMatrix::from_fn(3, 40, |i, j| ((i * 13 + j * 7) % 11) as f64 * 0.3 - 1.5);
    let (ad, bd) = zoh(&a, &b, 0.05).unwrap();
    let (fa, fb) = zoh_full_augmented(&a, &b, 0.05);
    assert!((&ad - &fa).norm() <= 1e-14 * fa.norm());
    assert!((&bd - &fb).norm() <= 1e-14 * fb.norm());
    let (sa, sb) = zoh_series(&a, &b, 0.05);
    assert!((&ad - &sa).norm() <= 1e-14 * sa.norm());
    assert!((&bd - &sb).norm() <= 1e-14 * sb.norm());
}

#[test]
fn thousands_of_inputs_on_few_states_are_cheap() {
    // ny = 16000 measurements of a 4-state controller (issue 19): the full exponential
    // would be 16004 x 16004 (2 GB each); the state-sized one is 8 x 8.
    let a = DMatrix::from_row_slice(
        4,
        4,
        &[
            -0.5, 1.2, 0.0, 0.3, -1.1, -0.2, 0.4, 0.0, 0.2, 0.0, -2.0, 1.5, 0.0, -0.6, -1.0, -0.1,
        ],
    );
    let b = DMatrix::from_fn(4, 16_000, |i, j| ((i + 3 * j) % 17) as f64 / 17.0 - 0.5);
    let (ad, bd) = zoh(&a, &b, 0.01).unwrap();
    // Column j of Bd is the ZOH of the single input j: checked on a few by the series.
    let (sa, _) = zoh_series(&a, &b.columns(0, 1).into_owned(), 0.01);
    assert!((&ad - &sa).norm() <= 1e-14 * sa.norm());
    for j in [0, 1, 7_919, 15_999] {
        let (_, sb) = zoh_series(&a, &b.columns(j, 1).into_owned(), 0.01);
        let got = bd.columns(j, 1).into_owned();
        assert!((&got - &sb).norm() <= 1e-14 * sb.norm(), "column {j}");
    }
}

#[test]
fn an_exponential_over_the_budget_is_refused_before_allocation() {
    let n = crate::MAX_EXPM_ORDER / 2 + 1;
    // Zero-sized B keeps the test small; the ZOH of n states with m = n + 1 inputs needs
    // order 2n > MAX_EXPM_ORDER. A is not allocated big either: n x n with n ~ 513.
    let a = DMatrix::<f64>::zeros(n, n);
    let b = DMatrix::<f64>::zeros(n, n + 1);
    match zoh(&a, &b, 0.1) {
        Err(CoreError::Parameter { name, reason, .. }) => {
            assert_eq!(name, "[[A, I], [0, 0]]*dt");
            assert!(reason.contains("budget of order 1024"), "{reason}");
        }
        other => panic!("{other:?}"),
    }
    // RK4 has no exponential: the same system discretises.
    assert!(rk4(&a, &b, 0.1).is_ok());
}

mod properties {
    use super::*;
    use proptest::prelude::*;

    fn system() -> impl Strategy<Value = (DMatrix<f64>, DMatrix<f64>, f64)> {
        (1usize..6, 0usize..14, -3.0f64..0.5).prop_flat_map(|(n, m, log_dt)| {
            (
                proptest::collection::vec(-3.0f64..3.0, n * n),
                proptest::collection::vec(-5.0f64..5.0, n * m),
            )
                .prop_map(move |(a, b)| {
                    (
                        DMatrix::from_row_slice(n, n, &a),
                        DMatrix::from_row_slice(n, m, &b),
                        10f64.powf(log_dt),
                    )
                })
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        /// Whichever exponential the ZOH uses, it equals the full Van Loan form of order
        /// `n + m` to rounding.
        #[test]
        fn zoh_equals_the_full_augmented_exponential((a, b, dt) in system()) {
            let (ad, bd) = zoh(&a, &b, dt).unwrap();
            let (fa, fb) = zoh_full_augmented(&a, &b, dt);
            let scale = fa.norm().max(1.0);
            prop_assert!((&ad - &fa).norm() <= 1e-12 * scale);
            prop_assert!((&bd - &fb).norm() <= 1e-12 * fb.norm().max(dt));
        }
    }
}
