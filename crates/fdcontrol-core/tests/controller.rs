//! The observer-controller of eq. (4): discretisation, stepping, batch runs, state access.
// Helpers outside #[test] functions unwrap too (clippy.toml only exempts test functions).
#![allow(clippy::unwrap_used)]

mod common;

use common::{Rng, add, mat_vec, rel_diff};
use fdcontrol_core::{
    Controller, ControllerMatrices, DiscreteController, Discretization, Rk4, discretize,
};
use nalgebra::DMatrix;

/// A controller of the paper's size: n = 10, ny = 4, nu = 2, nr = 2, stable `a`.
fn paper_sized(rng: &mut Rng) -> ControllerMatrices {
    let (n, nu, ny, nr) = (10, 2, 4, 2);
    ControllerMatrices {
        a: rng.matrix(n, n) - DMatrix::identity(n, n) * 4.0,
        b_u: rng.matrix(n, nu),
        b_y: rng.matrix(n, ny),
        c: rng.matrix(nu, n),
        d: rng.matrix(nu, ny) * 0.5,
        c_r: rng.matrix(nr, n),
        d_ru: rng.matrix(nr, nu),
        d_ry: rng.matrix(nr, ny),
    }
}

/// `(u, r, x̂+)` of one sample by the direct formula of the held-input discrete controller.
fn direct_step(k: &DiscreteController, x: &[f64], y: &[f64]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let u = add(&[&mat_vec(k.c(), x), &mat_vec(k.d(), y)]);
    let r = add(&[
        &mat_vec(k.c_r(), x),
        &mat_vec(k.d_ru(), &u),
        &mat_vec(k.d_ry(), y),
    ]);
    let next = add(&[
        &mat_vec(k.a(), x),
        &mat_vec(k.b_u(), &u),
        &mat_vec(k.b_y(), y),
    ]);
    (u, r, next)
}

#[test]
fn dimensions_and_getters() {
    let mut rng = Rng::new(1);
    let m = paper_sized(&mut rng);
    let cont = Controller::new(m.clone()).unwrap();
    assert_eq!((cont.n(), cont.nu(), cont.ny(), cont.nr()), (10, 2, 4, 2));
    assert_eq!(cont.matrices(), &m);
    assert_eq!(cont.d_ry(), &m.d_ry);
    let disc = DiscreteController::new(m.clone(), 0.01).unwrap();
    assert_eq!((disc.n(), disc.nu(), disc.ny(), disc.nr()), (10, 2, 4, 2));
    assert_eq!(disc.dt(), 0.01);
    let getters = [
        (disc.a(), &m.a),
        (disc.b_u(), &m.b_u),
        (disc.b_y(), &m.b_y),
        (disc.c(), &m.c),
        (disc.d(), &m.d),
        (disc.c_r(), &m.c_r),
        (disc.d_ru(), &m.d_ru),
        (disc.d_ry(), &m.d_ry),
    ];
    for (got, want) in getters {
        assert_eq!(got, want);
    }
    assert_eq!(disc.matrices(), &m);
}

#[test]
fn zoh_discretisation_holds_u_and_y() {
    let mut rng = Rng::new(2);
    let cont = Controller::new(paper_sized(&mut rng)).unwrap();
    let dt = 0.02;
    let disc = cont.discretize(dt, Discretization::Zoh).unwrap();
    let mut b = DMatrix::zeros(10, 6);
    b.columns_mut(0, 2).copy_from(cont.b_u());
    b.columns_mut(2, 4).copy_from(cont.b_y());
    let (ad, bd) = discretize(cont.a(), &b, dt, Discretization::Zoh).unwrap();
    assert_eq!(disc.a(), &ad);
    assert_eq!(disc.b_u(), &bd.columns(0, 2).into_owned());
    assert_eq!(disc.b_y(), &bd.columns(2, 4).into_owned());
    assert_eq!(disc.c(), cont.c());
    assert_eq!(disc.d(), cont.d());
    assert_eq!(disc.c_r(), cont.c_r());
    assert_eq!(disc.d_ru(), cont.d_ru());
    assert_eq!(disc.d_ry(), cont.d_ry());
}

#[test]
fn scalar_zoh_closed_form() {
    // x' = -2 x + 3 u + y, u = 0.5 x + 0.1 y: Ad = e^(-2 dt), Bd = (1 - e^(-2 dt))/2 [3 1].
    let m = ControllerMatrices {
        a: DMatrix::from_element(1, 1, -2.0),
        b_u: DMatrix::from_element(1, 1, 3.0),
        b_y: DMatrix::from_element(1, 1, 1.0),
        c: DMatrix::from_element(1, 1, 0.5),
        d: DMatrix::from_element(1, 1, 0.1),
        c_r: DMatrix::from_element(1, 1, 1.0),
        d_ru: DMatrix::from_element(1, 1, 0.0),
        d_ry: DMatrix::from_element(1, 1, -1.0),
    };
    let dt = 0.1;
    let disc = Controller::new(m)
        .unwrap()
        .discretize(dt, Discretization::Zoh)
        .unwrap();
    let e = f64::exp(-2.0 * dt);
    let g = (1.0 - e) / 2.0;
    assert!((disc.a()[(0, 0)] - e).abs() < 1e-15);
    assert!((disc.b_u()[(0, 0)] - 3.0 * g).abs() < 1e-15);
    assert!((disc.b_y()[(0, 0)] - g).abs() < 1e-15);
}

#[test]
fn fused_step_equals_direct_formula_sample_by_sample() {
    let mut rng = Rng::new(3);
    let cont = Controller::new(paper_sized(&mut rng)).unwrap();
    for method in [Discretization::Zoh, Discretization::Rk4] {
        let mut k = cont.discretize(0.01, method).unwrap();
        k.set_state(&rng.vector(10)).unwrap();
        let (mut u, mut r) = (vec![0.0; 2], vec![0.0; 2]);
        for _ in 0..500 {
            let y: Vec<f64> = (0..4).map(|_| rng.gaussian()).collect();
            let x = k.state().to_vec();
            let (want_u, want_r, want_next) = direct_step(&k, &x, &y);
            k.step(&y, &mut u, &mut r).unwrap();
            assert!(rel_diff(&u, &want_u) < 1e-12, "{method:?}: u");
            assert!(rel_diff(&r, &want_r) < 1e-12, "{method:?}: r");
            assert!(rel_diff(k.state(), &want_next) < 1e-12, "{method:?}: x");
        }
    }
}

#[test]
fn rk4_discretisation_equals_the_stage_integrator() {
    let mut rng = Rng::new(4);
    let cont = Controller::new(paper_sized(&mut rng)).unwrap();
    let dt = 0.05;
    let mut k = cont.discretize(dt, Discretization::Rk4).unwrap();
    let mut rk4 = Rk4::new(10);
    let mut x = rng.vector(10);
    k.set_state(&x).unwrap();
    let (mut u, mut r) = (vec![0.0; 2], vec![0.0; 2]);
    for _ in 0..200 {
        let y: Vec<f64> = (0..4).map(|_| rng.gaussian()).collect();
        k.step(&y, &mut u, &mut r).unwrap();
        // The same held-input ODE, integrated stage by stage.
        let held = add(&[&mat_vec(cont.b_u(), &u), &mat_vec(cont.b_y(), &y)]);
        rk4.step(&mut x, dt, |s, ds| {
            let a_s = mat_vec(cont.a(), s);
            for i in 0..s.len() {
                ds[i] = a_s[i] + held[i];
            }
        })
        .unwrap();
        assert!(rel_diff(k.state(), &x) < 1e-12);
    }
}

#[test]
fn batch_run_equals_repeated_steps() {
    let mut rng = Rng::new(5);
    let cont = Controller::new(paper_sized(&mut rng)).unwrap();
    let mut a = cont.discretize(0.01, Discretization::Zoh).unwrap();
    let mut b = a.clone();
    let n_samples = 300;
    let y: Vec<f64> = (0..n_samples * 4).map(|_| rng.gaussian()).collect();
    let (mut u, mut r) = (vec![0.0; n_samples * 2], vec![0.0; n_samples * 2]);
    assert_eq!(a.run(&y, &mut u, &mut r).unwrap(), n_samples);
    let (mut uk, mut rk) = (vec![0.0; 2], vec![0.0; 2]);
    for k in 0..n_samples {
        b.step(&y[k * 4..(k + 1) * 4], &mut uk, &mut rk).unwrap();
        assert_eq!(&u[k * 2..(k + 1) * 2], &uk[..]);
        assert_eq!(&r[k * 2..(k + 1) * 2], &rk[..]);
    }
    assert_eq!(a.state(), b.state());
    // An empty batch is fine and changes nothing.
    assert_eq!(a.run(&[], &mut [], &mut []).unwrap(), 0);
    assert_eq!(a.state(), b.state());
}

#[test]
fn state_access() {
    let mut rng = Rng::new(6);
    let mut k = DiscreteController::new(paper_sized(&mut rng), 0.01).unwrap();
    assert_eq!(k.state(), &[0.0; 10]);
    let x0 = rng.vector(10);
    k.set_state(&x0).unwrap();
    assert_eq!(k.state(), &x0[..]);
    // From x̂ = x0 and y = 0: u = c x0.
    let (mut u, mut r) = (vec![0.0; 2], vec![0.0; 2]);
    k.step(&[0.0; 4], &mut u, &mut r).unwrap();
    assert!(rel_diff(&u, &mat_vec(k.c(), &x0)) < 1e-14);
    k.reset();
    assert_eq!(k.state(), &[0.0; 10]);
    assert!(k.set_state(&[0.0; 9]).is_err());
    assert!(k.set_state(&[f64::NAN; 10]).is_err());
    assert_eq!(k.state(), &[0.0; 10]);
}

#[test]
fn static_gain_controller_without_states_or_residuals() {
    let m = ControllerMatrices {
        a: DMatrix::zeros(0, 0),
        b_u: DMatrix::zeros(0, 1),
        b_y: DMatrix::zeros(0, 2),
        c: DMatrix::zeros(1, 0),
        d: DMatrix::from_row_slice(1, 2, &[2.0, -1.0]),
        c_r: DMatrix::zeros(0, 0),
        d_ru: DMatrix::zeros(0, 1),
        d_ry: DMatrix::zeros(0, 2),
    };
    for method in [Discretization::Zoh, Discretization::Rk4] {
        let mut k = Controller::new(m.clone())
            .unwrap()
            .discretize(0.1, method)
            .unwrap();
        let mut u = [0.0];
        k.step(&[3.0, 1.0], &mut u, &mut []).unwrap();
        assert_eq!(u, [5.0]);
    }
}
