//! The open-loop runtime against an independent recursion in plain nalgebra (eq. (4) with
//! the applied control given), and equal to the closed runtime when given the closed
//! runtime's own control; errors leave the state.
#![allow(clippy::unwrap_used)]

mod common;

use common::{Rng, rel_diff};
use fdcontrol_core::{ControllerMatrices, CoreError, DiscreteController, OpenLoopController};
use nalgebra::{DMatrix, DVector};

/// A random discrete controller with a stable `Ad` (one-norm 0.9) and an unstable
/// compensator `Ad + Bud c` (large `c`), of dimensions `(n, nu, ny, nr)`.
fn discrete(rng: &mut Rng, (n, nu, ny, nr): (usize, usize, usize, usize)) -> DiscreteController {
    DiscreteController::new(
        ControllerMatrices {
            a: rng.contraction(n, 0.9),
            b_u: rng.matrix(n, nu),
            b_y: rng.matrix(n, ny),
            c: rng.matrix(nu, n) * 4.0,
            d: rng.matrix(nu, ny),
            c_r: rng.matrix(nr, n),
            d_ru: rng.matrix(nr, nu),
            d_ry: rng.matrix(nr, ny),
        },
        0.01,
    )
    .unwrap()
}

/// The recursion of the module documentation, one sample at a time in nalgebra.
fn reference(k: &DiscreteController, y: &[f64], u_in: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let (n, nu, ny) = (k.n(), k.nu(), k.ny());
    let mut x = DVector::<f64>::zeros(n);
    let (mut u, mut r) = (Vec::new(), Vec::new());
    for (yk, uk) in y.chunks(ny).zip(u_in.chunks(nu)) {
        let (yv, uv) = (
            DVector::from_column_slice(yk),
            DVector::from_column_slice(uk),
        );
        u.extend((k.c() * &x + k.d() * &yv).iter());
        r.extend((k.c_r() * &x + k.d_ry() * &yv + k.d_ru() * &uv).iter());
        x = k.a() * &x + k.b_y() * &yv + k.b_u() * &uv;
    }
    (u, r)
}

#[test]
fn open_loop_equals_the_reference_recursion_and_stays_bounded() {
    let mut rng = Rng::new(7);
    for dims in [(1, 1, 1, 1), (6, 2, 4, 2), (17, 3, 5, 2), (20, 2, 4, 0)] {
        let closed = discrete(&mut rng, dims);
        let (_, nu, ny, nr) = dims;
        let samples = 2000;
        let y: Vec<f64> = (0..samples * ny).map(|_| rng.gaussian()).collect();
        let u_in: Vec<f64> = (0..samples * nu).map(|_| rng.gaussian()).collect();
        let mut k = OpenLoopController::new(&closed).unwrap();
        let (mut u, mut r) = (vec![0.0; samples * nu], vec![0.0; samples * nr]);
        assert_eq!(k.run(&y, &u_in, &mut u, &mut r).unwrap(), samples);
        let (u_ref, r_ref) = reference(&closed, &y, &u_in);
        assert!(rel_diff(&u, &u_ref) < 1e-12, "{dims:?}");
        if nr > 0 {
            assert!(rel_diff(&r, &r_ref) < 1e-12, "{dims:?}");
        }
        assert!(u.iter().chain(&r).all(|v| v.is_finite() && v.abs() < 1e6));
    }
}

#[test]
fn given_its_own_control_it_is_the_closed_runtime() {
    let mut rng = Rng::new(8);
    let dims = (6, 2, 3, 2);
    let (_, nu, ny, nr) = dims;
    let mut closed = discrete(&mut rng, dims);
    let mut open = OpenLoopController::new(&closed).unwrap();
    let (mut uc, mut rc, mut uo, mut ro) =
        (vec![0.0; nu], vec![0.0; nr], vec![0.0; nu], vec![0.0; nr]);
    for _ in 0..50 {
        let y: Vec<f64> = (0..ny).map(|_| rng.gaussian() * 0.1).collect();
        closed.step(&y, &mut uc, &mut rc).unwrap();
        open.step(&y, &uc, &mut uo, &mut ro).unwrap();
        assert!(rel_diff(&uo, &uc) < 1e-9 && rel_diff(&ro, &rc) < 1e-9);
        assert!(rel_diff(open.state(), closed.state()) < 1e-9);
    }
}

#[test]
fn step_and_run_agree_bit_for_bit_and_errors_leave_the_state() {
    let mut rng = Rng::new(9);
    let dims = (5, 2, 3, 1);
    let (n, nu, ny, nr) = dims;
    let closed = discrete(&mut rng, dims);
    let samples = 40;
    let y: Vec<f64> = (0..samples * ny).map(|_| rng.gaussian()).collect();
    let mut u_in: Vec<f64> = (0..samples * nu).map(|_| rng.gaussian()).collect();
    let mut a = OpenLoopController::new(&closed).unwrap();
    let mut b = a.clone();
    let (mut u, mut r) = (vec![0.0; samples * nu], vec![0.0; samples * nr]);
    a.run(&y, &u_in, &mut u, &mut r).unwrap();
    let (mut uk, mut rk) = (vec![0.0; nu], vec![0.0; nr]);
    for j in 0..samples {
        b.step(
            &y[j * ny..(j + 1) * ny],
            &u_in[j * nu..(j + 1) * nu],
            &mut uk,
            &mut rk,
        )
        .unwrap();
        assert_eq!(
            (&uk[..], &rk[..]),
            (&u[j * nu..(j + 1) * nu], &r[j * nr..(j + 1) * nr])
        );
    }
    assert_eq!(a.state(), b.state());
    let before = a.state().to_vec();
    let bad = a.step(&y[..ny], &[0.0, f64::NAN], &mut uk, &mut rk);
    assert!(
        matches!(&bad, Err(CoreError::NonFinite { name, col: 1, .. }) if name == "u_in"),
        "{bad:?}"
    );
    assert!(a.step(&y[..ny], &[0.0], &mut uk, &mut rk).is_err());
    assert_eq!(a.state(), &before[..]);
    u_in[7 * nu] = f64::INFINITY;
    let mut c = OpenLoopController::new(&closed).unwrap();
    let got = c.run(&y, &u_in, &mut u, &mut r);
    assert!(
        matches!(&got, Err(CoreError::NonFinite { name, row: 7, col: 0, .. }) if name == "u_in"),
        "{got:?}"
    );
    assert!(c.run(&y, &u_in[..nu], &mut u, &mut r).is_err());
    c.reset();
    assert_eq!(c.state(), &vec![0.0; n][..]);
    c.set_state(&vec![1.0; n]).unwrap();
    assert_eq!((c.dt(), c.dims()), (0.01, dims));
}

#[test]
fn a_stable_observer_stays_bounded_where_the_compensator_diverges() {
    // Ad = 0.5 with Bud c = 2: the compensator's pole is 2.5, the observer's 0.5.
    let one = |v: f64| DMatrix::from_element(1, 1, v);
    let closed = DiscreteController::new(
        ControllerMatrices {
            a: one(0.5),
            b_u: one(1.0),
            b_y: one(1.0),
            c: one(2.0),
            d: one(0.0),
            c_r: one(1.0),
            d_ru: one(0.0),
            d_ry: one(0.0),
        },
        0.001,
    )
    .unwrap();
    let samples = 3000;
    let y: Vec<f64> = (0..samples).map(|k| (k as f64 * 0.01).sin()).collect();
    let u_in: Vec<f64> = (0..samples).map(|k| (k as f64 * 0.003).cos()).collect();
    let (mut u, mut r) = (vec![0.0; samples], vec![0.0; samples]);
    OpenLoopController::new(&closed)
        .unwrap()
        .run(&y, &u_in, &mut u, &mut r)
        .unwrap();
    assert!(u.iter().chain(&r).all(|v| v.abs() < 10.0));
    let (mut uc, mut rc) = (vec![0.0; samples], vec![0.0; samples]);
    closed.clone().run(&y, &mut uc, &mut rc).unwrap();
    assert!(uc.iter().any(|v| !v.is_finite() || v.abs() > 1e100));
}
