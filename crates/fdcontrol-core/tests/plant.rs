//! The plant of eqs. (1)-(3) in open loop.
// Helpers outside #[test] functions unwrap too (clippy.toml only exempts test functions).
#![allow(clippy::unwrap_used)]

mod common;

use common::{Rng, add, mat_vec, rel_diff};
use fdcontrol_core::{Discretization, Plant, PlantMatrices, PlantSeries, PlantSimulator};
use nalgebra::DMatrix;

/// Random plant with n states, nd = 2, nu = 2, nf = 1, nz = 2, ny = 3 and a stable `A`.
fn random_plant(rng: &mut Rng, n: usize) -> Plant {
    let (nd, nu, nf, nz, ny) = (2, 2, 1, 2, 3);
    Plant::new(PlantMatrices {
        a: rng.matrix(n, n) - DMatrix::identity(n, n) * 3.0,
        b: rng.matrix(n, nu),
        bd: rng.matrix(n, nd),
        bf: rng.matrix(n, nf),
        c: rng.matrix(ny, n),
        d: rng.matrix(ny, nu),
        dd: rng.matrix(ny, nd),
        df: rng.matrix(ny, nf),
        cz: rng.matrix(nz, n),
        dz: rng.matrix(nz, nu),
        dzd: rng.matrix(nz, nd),
    })
    .unwrap()
}

struct Out {
    x: Vec<f64>,
    z: Vec<f64>,
    y: Vec<f64>,
}

fn run(sim: &mut PlantSimulator, n_samples: usize, d: &[f64], u: &[f64], f: &[f64]) -> Out {
    let p = sim.plant().clone();
    let mut out = Out {
        x: vec![0.0; n_samples * p.n()],
        z: vec![0.0; n_samples * p.nz()],
        y: vec![0.0; n_samples * p.ny()],
    };
    let mut series = PlantSeries {
        x: &mut out.x,
        z: &mut out.z,
        y: &mut out.y,
    };
    sim.run(n_samples, d, u, f, &mut series).unwrap();
    out
}

#[test]
fn double_integrator_with_held_input_is_exact() {
    // x1' = x2, x2' = u; z = x1; y = x1. With u = 1 held: x(t) = [t^2/2, t].
    let plant = Plant::new(PlantMatrices {
        a: DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]),
        b: DMatrix::from_row_slice(2, 1, &[0.0, 1.0]),
        bd: DMatrix::zeros(2, 0),
        bf: DMatrix::zeros(2, 0),
        c: DMatrix::from_row_slice(1, 2, &[1.0, 0.0]),
        d: DMatrix::zeros(1, 1),
        dd: DMatrix::zeros(1, 0),
        df: DMatrix::zeros(1, 0),
        cz: DMatrix::from_row_slice(1, 2, &[1.0, 0.0]),
        dz: DMatrix::zeros(1, 1),
        dzd: DMatrix::zeros(1, 0),
    })
    .unwrap();
    let dt = 0.1;
    for method in [Discretization::Zoh, Discretization::Rk4] {
        let mut sim = PlantSimulator::new(plant.clone(), dt, method).unwrap();
        let out = run(&mut sim, 50, &[], &[1.0; 50], &[]);
        for k in 0..50 {
            let t = k as f64 * dt;
            assert!((out.x[2 * k] - t * t / 2.0).abs() < 1e-12, "{method:?}");
            assert!((out.x[2 * k + 1] - t).abs() < 1e-12, "{method:?}");
            assert_eq!(out.y[k], out.x[2 * k]);
            assert_eq!(out.z[k], out.x[2 * k]);
        }
        let t_end = 50.0 * dt;
        assert!((sim.state()[0] - t_end * t_end / 2.0).abs() < 1e-11);
    }
}

#[test]
fn outputs_satisfy_eqs_2_and_3() {
    let mut rng = Rng::new(11);
    let plant = random_plant(&mut rng, 5);
    let mut sim = PlantSimulator::new(plant.clone(), 0.02, Discretization::Zoh).unwrap();
    sim.set_state(&rng.vector(5)).unwrap();
    let n_samples = 100;
    let d: Vec<f64> = (0..2 * n_samples).map(|_| rng.gaussian()).collect();
    let u: Vec<f64> = (0..2 * n_samples).map(|_| rng.gaussian()).collect();
    let f: Vec<f64> = (0..n_samples).map(|_| rng.gaussian()).collect();
    let out = run(&mut sim, n_samples, &d, &u, &f);
    let m = plant.matrices();
    for k in 0..n_samples {
        let x = &out.x[5 * k..5 * k + 5];
        let (dk, uk, fk) = (&d[2 * k..2 * k + 2], &u[2 * k..2 * k + 2], &f[k..k + 1]);
        let y = add(&[
            &mat_vec(&m.c, x),
            &mat_vec(&m.dd, dk),
            &mat_vec(&m.d, uk),
            &mat_vec(&m.df, fk),
        ]);
        let z = add(&[
            &mat_vec(&m.cz, x),
            &mat_vec(&m.dzd, dk),
            &mat_vec(&m.dz, uk),
        ]);
        assert!(rel_diff(&out.y[3 * k..3 * k + 3], &y) < 1e-13);
        assert!(rel_diff(&out.z[2 * k..2 * k + 2], &z) < 1e-13);
    }
}

#[test]
fn zoh_and_rk4_agree_at_small_steps_and_converge_at_fourth_order() {
    let mut rng = Rng::new(12);
    let plant = random_plant(&mut rng, 4);
    let t_end = 1.0;
    let final_state = |method, steps: usize| {
        let dt = t_end / steps as f64;
        let mut sim = PlantSimulator::new(plant.clone(), dt, method).unwrap();
        sim.set_state(&[1.0, -1.0, 0.5, 0.0]).unwrap();
        // Constant inputs, so the ZOH solution is exact at every step count.
        let (mut z, mut y) = (vec![0.0; 2], vec![0.0; 3]);
        for _ in 0..steps {
            sim.step(&[0.3, -0.2], &[1.0, 0.5], &[0.1], &mut z, &mut y)
                .unwrap();
        }
        sim.state().to_vec()
    };
    let exact = final_state(Discretization::Zoh, 10);
    assert!(rel_diff(&final_state(Discretization::Zoh, 1000), &exact) < 1e-12);
    let err = |steps| rel_diff(&final_state(Discretization::Rk4, steps), &exact);
    let (e1, e2) = (err(40), err(80));
    assert!((13.0..19.0).contains(&(e1 / e2)), "{e1} / {e2}");
    assert!(err(200) < 1e-9);
}

#[test]
fn passive_plant_decays_from_its_initial_state() {
    let mut rng = Rng::new(13);
    let plant = random_plant(&mut rng, 3);
    let mut sim = PlantSimulator::new(plant, 0.05, Discretization::Zoh).unwrap();
    sim.set_state(&[1.0, 1.0, 1.0]).unwrap();
    let n_samples = 400;
    let out = run(
        &mut sim,
        n_samples,
        &vec![0.0; 2 * n_samples],
        &vec![0.0; 2 * n_samples],
        &vec![0.0; n_samples],
    );
    assert_eq!(&out.x[..3], &[1.0, 1.0, 1.0]);
    assert!(sim.state().iter().all(|v| v.abs() < 1e-6));
    sim.reset();
    assert_eq!(sim.state(), &[0.0; 3]);
}
