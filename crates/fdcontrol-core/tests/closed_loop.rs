//! Plant and controller in closed loop, continuous and sampled-data, with the algebraic loop.
// Helpers outside #[test] functions unwrap too (clippy.toml only exempts test functions).
#![allow(clippy::unwrap_used)]

mod common;

use common::{Rng, add, mat_vec, rel_diff};
use fdcontrol_core::{
    ClosedLoop, Controller, ControllerMatrices, CoreError, Discretization, LoopTrace, Plant,
    PlantMatrices, discretize,
};
use nalgebra::DMatrix;

const NP: usize = 4;
const NC: usize = 3;
const ND: usize = 2;
const NU: usize = 2;
const NF: usize = 1;
const NY: usize = 3;
const NZ: usize = 2;
const NR: usize = 2;

/// Stable plant with a non-zero feedthrough `D`.
fn plant(rng: &mut Rng, feedthrough: f64) -> Plant {
    Plant::new(PlantMatrices {
        a: rng.matrix(NP, NP) - DMatrix::identity(NP, NP) * 3.0,
        b: rng.matrix(NP, NU),
        bd: rng.matrix(NP, ND),
        bf: rng.matrix(NP, NF),
        c: rng.matrix(NY, NP),
        d: rng.matrix(NY, NU) * feedthrough,
        dd: rng.matrix(NY, ND),
        df: rng.matrix(NY, NF),
        cz: rng.matrix(NZ, NP),
        dz: rng.matrix(NZ, NU),
        dzd: rng.matrix(NZ, ND),
    })
    .unwrap()
}

/// Controller with a non-zero `d`; small gains keep the loop well behaved.
fn controller(rng: &mut Rng, feedthrough: f64) -> Controller {
    Controller::new(ControllerMatrices {
        a: rng.matrix(NC, NC) - DMatrix::identity(NC, NC) * 2.0,
        b_u: rng.matrix(NC, NU) * 0.3,
        b_y: rng.matrix(NC, NY) * 0.3,
        c: rng.matrix(NU, NC) * 0.3,
        d: rng.matrix(NU, NY) * feedthrough,
        c_r: rng.matrix(NR, NC),
        d_ru: rng.matrix(NR, NU),
        d_ry: rng.matrix(NR, NY),
    })
    .unwrap()
}

fn inputs(rng: &mut Rng, n_samples: usize) -> (Vec<f64>, Vec<f64>) {
    let d = (0..n_samples * ND).map(|_| rng.gaussian()).collect();
    let f = (0..n_samples * NF).map(|_| rng.range(0.0, 2.0)).collect();
    (d, f)
}

/// Checks eq. (3), `u = c x̂ + d y`, the residual and eq. (2) on every row of a trace.
fn check_loop_equations(
    p: &Plant,
    c: &DMatrix<f64>,
    d: &DMatrix<f64>,
    k: &Controller,
    tr: &LoopTrace,
    dist: &[f64],
    f: &[f64],
) {
    let m = p.matrices();
    for s in 0..tr.n_samples {
        let x = &tr.x[s * NP..(s + 1) * NP];
        let xhat = &tr.xhat[s * NC..(s + 1) * NC];
        let y = &tr.y[s * NY..(s + 1) * NY];
        let u = &tr.u[s * NU..(s + 1) * NU];
        let (ds, fs) = (&dist[s * ND..(s + 1) * ND], &f[s * NF..(s + 1) * NF]);
        let y_eq = add(&[
            &mat_vec(&m.c, x),
            &mat_vec(&m.d, u),
            &mat_vec(&m.dd, ds),
            &mat_vec(&m.df, fs),
        ]);
        let u_eq = add(&[&mat_vec(c, xhat), &mat_vec(d, y)]);
        assert!(
            rel_diff(y, &y_eq) < 1e-12,
            "y at {s}: {}",
            rel_diff(y, &y_eq)
        );
        assert!(
            rel_diff(u, &u_eq) < 1e-12,
            "u at {s}: {}",
            rel_diff(u, &u_eq)
        );
        let r_eq = add(&[
            &mat_vec(k.c_r(), xhat),
            &mat_vec(k.d_ru(), u),
            &mat_vec(k.d_ry(), y),
        ]);
        assert!(rel_diff(&tr.r[s * NR..(s + 1) * NR], &r_eq) < 1e-12);
        let z_eq = add(&[&mat_vec(&m.cz, x), &mat_vec(&m.dzd, ds), &mat_vec(&m.dz, u)]);
        assert!(rel_diff(&tr.z[s * NZ..(s + 1) * NZ], &z_eq) < 1e-12);
    }
}

#[test]
fn algebraic_loop_is_solved_exactly_in_both_modes() {
    let mut rng = Rng::new(21);
    let p = plant(&mut rng, 0.8);
    let k = controller(&mut rng, 0.8);
    assert!(p.matrices().d.norm() > 0.1 && k.d().norm() > 0.1);
    let n_samples = 200;
    let (d, f) = inputs(&mut rng, n_samples);

    let mut cl = ClosedLoop::continuous(p.clone(), k.clone(), 0.01).unwrap();
    cl.set_plant_state(&rng.vector(NP)).unwrap();
    cl.set_controller_state(&rng.vector(NC)).unwrap();
    let tr = cl.simulate(n_samples, &d, &f).unwrap();
    check_loop_equations(&p, k.c(), k.d(), &k, &tr, &d, &f);

    let disc = k.discretize(0.01, Discretization::Zoh).unwrap();
    let mut sl = ClosedLoop::sampled(p.clone(), disc).unwrap();
    sl.set_plant_state(&rng.vector(NP)).unwrap();
    sl.set_controller_state(&rng.vector(NC)).unwrap();
    let tr = sl.simulate(n_samples, &d, &f).unwrap();
    check_loop_equations(&p, k.c(), k.d(), &k, &tr, &d, &f);
}

/// `(A_cl, B_cl)` of the continuous loop with state `[x; x̂]` and input `[d; f]`.
fn closed_loop_matrices(p: &Plant, k: &Controller) -> (DMatrix<f64>, DMatrix<f64>) {
    let m = p.matrices();
    let minv = (DMatrix::identity(NY, NY) - &m.d * k.d())
        .try_inverse()
        .unwrap();
    // y = Yx [x; x̂] + Yw [d; f]; u = Ux [x; x̂] + Uw [d; f].
    let mut cx = DMatrix::zeros(NY, NP + NC);
    cx.columns_mut(0, NP).copy_from(&m.c);
    cx.columns_mut(NP, NC).copy_from(&(&m.d * k.c()));
    let mut cw = DMatrix::zeros(NY, ND + NF);
    cw.columns_mut(0, ND).copy_from(&m.dd);
    cw.columns_mut(ND, NF).copy_from(&m.df);
    let yx = &minv * cx;
    let yw = &minv * cw;
    let mut ux = k.d() * &yx;
    let mut ux_xhat = ux.columns_mut(NP, NC);
    ux_xhat += k.c();
    let uw = k.d() * &yw;
    let mut a = DMatrix::zeros(NP + NC, NP + NC);
    a.view_mut((0, 0), (NP, NP)).copy_from(&m.a);
    a.view_mut((NP, NP), (NC, NC)).copy_from(k.a());
    let mut bu = DMatrix::zeros(NP + NC, NU);
    bu.rows_mut(0, NP).copy_from(&m.b);
    bu.rows_mut(NP, NC).copy_from(k.b_u());
    let mut by = DMatrix::zeros(NP + NC, NY);
    by.rows_mut(NP, NC).copy_from(k.b_y());
    let mut bw = DMatrix::zeros(NP + NC, ND + NF);
    bw.view_mut((0, 0), (NP, ND)).copy_from(&m.bd);
    bw.view_mut((0, ND), (NP, NF)).copy_from(&m.bf);
    let a_cl = a + &bu * ux + &by * yx;
    let b_cl = bw + &bu * uw + &by * yw;
    (a_cl, b_cl)
}

#[test]
fn continuous_loop_converges_to_the_exact_solution_at_fourth_order() {
    let mut rng = Rng::new(22);
    let p = plant(&mut rng, 0.5);
    let k = controller(&mut rng, 0.5);
    let (a_cl, b_cl) = closed_loop_matrices(&p, &k);
    let x0: Vec<f64> = rng.vector(NP + NC);
    // Constant exogenous inputs, so the exact solution does not depend on the step.
    let w = [0.7, -0.4, 1.5];
    let t_end = 0.5;
    let (ad, bd) = discretize(&a_cl, &b_cl, t_end, Discretization::Zoh).unwrap();
    let exact = add(&[&mat_vec(&ad, &x0), &mat_vec(&bd, &w)]);
    let error = |steps: usize| {
        let mut cl = ClosedLoop::continuous(p.clone(), k.clone(), t_end / steps as f64).unwrap();
        cl.set_plant_state(&x0[..NP]).unwrap();
        cl.set_controller_state(&x0[NP..]).unwrap();
        let d = w[..ND].repeat(steps);
        let f = w[ND..].repeat(steps);
        let tr = cl.simulate(steps, &d, &f).unwrap();
        assert_eq!(&tr.x[..NP], &x0[..NP]);
        let end = [cl.plant_state(), cl.controller_state()].concat();
        rel_diff(&end, &exact)
    };
    let (e1, e2) = (error(25), error(50));
    assert!((14.0..18.5).contains(&(e1 / e2)), "{e1} / {e2}");
    assert!(error(1000) < 1e-12);
}

#[test]
fn sampled_loop_matches_a_hand_written_recursion() {
    let mut rng = Rng::new(23);
    let p = plant(&mut rng, 0.6);
    let k = controller(&mut rng, 0.6);
    let dt = 0.02;
    let disc = k.discretize(dt, Discretization::Rk4).unwrap();
    let m = p.matrices().clone();
    let mut bp = DMatrix::zeros(NP, ND + NU + NF);
    bp.columns_mut(0, ND).copy_from(&m.bd);
    bp.columns_mut(ND, NU).copy_from(&m.b);
    bp.columns_mut(ND + NU, NF).copy_from(&m.bf);
    let (ap, bpd) = discretize(&m.a, &bp, dt, Discretization::Zoh).unwrap();
    let minv = (DMatrix::identity(NY, NY) - &m.d * disc.d())
        .try_inverse()
        .unwrap();

    let n_samples = 150;
    let (d, f) = inputs(&mut rng, n_samples);
    let mut sl = ClosedLoop::sampled(p, disc.clone()).unwrap();
    let (mut x, mut xhat) = (rng.vector(NP), rng.vector(NC));
    sl.set_plant_state(&x).unwrap();
    sl.set_controller_state(&xhat).unwrap();
    let tr = sl.simulate(n_samples, &d, &f).unwrap();
    for s in 0..n_samples {
        let (ds, fs) = (&d[s * ND..(s + 1) * ND], &f[s * NF..(s + 1) * NF]);
        let rhs = add(&[
            &mat_vec(&m.c, &x),
            &mat_vec(&(&m.d * disc.c()), &xhat),
            &mat_vec(&m.dd, ds),
            &mat_vec(&m.df, fs),
        ]);
        let y = mat_vec(&minv, &rhs);
        let u = add(&[&mat_vec(disc.c(), &xhat), &mat_vec(disc.d(), &y)]);
        assert!(rel_diff(&tr.x[s * NP..(s + 1) * NP], &x) < 1e-11);
        assert!(rel_diff(&tr.xhat[s * NC..(s + 1) * NC], &xhat) < 1e-11);
        assert!(rel_diff(&tr.y[s * NY..(s + 1) * NY], &y) < 1e-11);
        assert!(rel_diff(&tr.u[s * NU..(s + 1) * NU], &u) < 1e-11);
        let w = [ds, &u[..], fs].concat();
        x = add(&[&mat_vec(&ap, &x), &mat_vec(&bpd, &w)]);
        xhat = add(&[
            &mat_vec(disc.a(), &xhat),
            &mat_vec(disc.b_u(), &u),
            &mat_vec(disc.b_y(), &y),
        ]);
    }
}

#[test]
fn sampled_loop_approaches_the_continuous_loop_as_dt_shrinks() {
    let mut rng = Rng::new(24);
    let p = plant(&mut rng, 0.3);
    let k = controller(&mut rng, 0.3);
    let x0 = rng.vector(NP);
    let t_end = 1.0;
    let final_gap = |steps: usize| {
        let dt = t_end / steps as f64;
        let zeros = (vec![0.0; steps * ND], vec![0.0; steps * NF]);
        let mut cl = ClosedLoop::continuous(p.clone(), k.clone(), dt).unwrap();
        let disc = k.discretize(dt, Discretization::Zoh).unwrap();
        let mut sl = ClosedLoop::sampled(p.clone(), disc).unwrap();
        for sim in [&mut cl, &mut sl] {
            sim.set_plant_state(&x0).unwrap();
            sim.simulate(steps, &zeros.0, &zeros.1).unwrap();
        }
        rel_diff(sl.plant_state(), cl.plant_state())
    };
    // The sample-and-hold error is first order in dt.
    let (g1, g2) = (final_gap(100), final_gap(200));
    assert!(g1 < 1e-2 && (1.6..2.4).contains(&(g1 / g2)), "{g1} {g2}");
}

#[test]
fn states_default_to_zero_and_reset() {
    let mut rng = Rng::new(25);
    let p = plant(&mut rng, 0.5);
    let k = controller(&mut rng, 0.5);
    let disc = k.discretize(0.01, Discretization::Zoh).unwrap();
    for mut sim in [
        ClosedLoop::continuous(p.clone(), k.clone(), 0.01).unwrap(),
        ClosedLoop::sampled(p.clone(), disc).unwrap(),
    ] {
        assert_eq!(sim.plant_state(), &[0.0; NP]);
        assert_eq!(sim.controller_state(), &[0.0; NC]);
        assert_eq!(sim.nc(), NC);
        assert_eq!(sim.dt(), 0.01);
        // Zero state and zero inputs stay zero.
        let tr = sim.simulate(10, &[0.0; 10 * ND], &[0.0; 10 * NF]).unwrap();
        assert!(tr.x.iter().chain(&tr.u).chain(&tr.r).all(|&v| v == 0.0));
        sim.set_plant_state(&[1.0; NP]).unwrap();
        sim.set_controller_state(&[2.0; NC]).unwrap();
        assert_eq!(sim.plant_state(), &[1.0; NP]);
        assert_eq!(sim.controller_state(), &[2.0; NC]);
        sim.reset();
        assert_eq!(sim.plant_state(), &[0.0; NP]);
        assert_eq!(sim.controller_state(), &[0.0; NC]);
        assert!(sim.set_plant_state(&[0.0; NP + 1]).is_err());
        assert!(sim.set_controller_state(&[f64::INFINITY; NC]).is_err());
    }
}

#[test]
fn singular_or_ill_conditioned_i_minus_dd_is_reported() {
    let mut rng = Rng::new(26);
    let p = plant(&mut rng, 1.0);
    let m = p.matrices();
    // Choose the controller's d so that D d has an eigenvalue 1 (exactly, then nearly).
    let pinv = m.d.clone().pseudo_inverse(1e-14).unwrap();
    for scale in [1.0, 1.0 - 1e-15] {
        let mut km = controller(&mut rng, 0.0).matrices().clone();
        // D d = D pinv(D) * scale: a projector (rank 2 in 3 dimensions) times scale.
        km.d = &pinv * scale;
        let k = Controller::new(km).unwrap();
        let disc = k.discretize(0.01, Discretization::Zoh).unwrap();
        for err in [
            ClosedLoop::continuous(p.clone(), k.clone(), 0.01).unwrap_err(),
            ClosedLoop::sampled(p.clone(), disc).unwrap_err(),
        ] {
            assert_eq!(
                err,
                CoreError::Singular {
                    what: "I - D*d".into()
                }
            );
            assert_eq!(err.to_string(), "I - D*d is singular to working precision");
        }
    }
}

#[test]
fn mismatched_plant_and_controller_are_shape_errors() {
    let mut rng = Rng::new(27);
    let p = plant(&mut rng, 0.5);
    let mut km = controller(&mut rng, 0.5).matrices().clone();
    km.b_y = rng.matrix(NC, NY + 1);
    km.d = rng.matrix(NU, NY + 1);
    km.d_ry = rng.matrix(NR, NY + 1);
    let k = Controller::new(km).unwrap();
    let err = ClosedLoop::continuous(p, k, 0.01).unwrap_err();
    assert!(matches!(err, CoreError::Shape { ref name, .. } if name == "controller b_y"));
}
