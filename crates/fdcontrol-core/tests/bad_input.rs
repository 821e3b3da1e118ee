//! Bad input of every kind is a typed error, never a panic.
// Helpers outside #[test] functions unwrap and panic too (clippy.toml only exempts test
// functions).
#![allow(clippy::unwrap_used, clippy::panic)]

mod common;

use common::Rng;
use fdcontrol_core::{
    AfterAlarm, ClosedLoop, Controller, ControllerMatrices, CoreError, Cusum, CusumChannel,
    DiscreteController, Discretization, Plant, PlantMatrices, PlantSeries, PlantSimulator,
};
use nalgebra::DMatrix;
use proptest::prelude::*;

fn controller_matrices(rng: &mut Rng) -> ControllerMatrices {
    let (n, nu, ny, nr) = (3, 2, 4, 2);
    ControllerMatrices {
        a: rng.matrix(n, n) * 0.3,
        b_u: rng.matrix(n, nu),
        b_y: rng.matrix(n, ny),
        c: rng.matrix(nu, n),
        d: rng.matrix(nu, ny) * 0.1,
        c_r: rng.matrix(nr, n),
        d_ru: rng.matrix(nr, nu),
        d_ry: rng.matrix(nr, ny),
    }
}

fn plant_matrices(rng: &mut Rng) -> PlantMatrices {
    let (n, nd, nu, nf, nz, ny) = (3, 2, 2, 1, 2, 4);
    PlantMatrices {
        a: rng.matrix(n, n) - DMatrix::identity(n, n) * 2.0,
        b: rng.matrix(n, nu),
        bd: rng.matrix(n, nd),
        bf: rng.matrix(n, nf),
        c: rng.matrix(ny, n),
        d: rng.matrix(ny, nu) * 0.1,
        dd: rng.matrix(ny, nd),
        df: rng.matrix(ny, nf),
        cz: rng.matrix(nz, n),
        dz: rng.matrix(nz, nu),
        dzd: rng.matrix(nz, nd),
    }
}

fn controller_field<'a>(m: &'a mut ControllerMatrices, name: &str) -> &'a mut DMatrix<f64> {
    match name {
        "a" => &mut m.a,
        "b_u" => &mut m.b_u,
        "b_y" => &mut m.b_y,
        "c" => &mut m.c,
        "d" => &mut m.d,
        "c_r" => &mut m.c_r,
        "d_ru" => &mut m.d_ru,
        _ => &mut m.d_ry,
    }
}

fn plant_field<'a>(m: &'a mut PlantMatrices, name: &str) -> &'a mut DMatrix<f64> {
    match name {
        "a" => &mut m.a,
        "b" => &mut m.b,
        "bd" => &mut m.bd,
        "bf" => &mut m.bf,
        "c" => &mut m.c,
        "d" => &mut m.d,
        "dd" => &mut m.dd,
        "df" => &mut m.df,
        "cz" => &mut m.cz,
        "dz" => &mut m.dz,
        _ => &mut m.dzd,
    }
}

fn assert_shape_error(err: CoreError, name: &str) {
    match &err {
        CoreError::Shape { name: n, .. } => assert_eq!(n, name, "{err}"),
        other => panic!("expected a shape error for {name}, got {other}"),
    }
}

fn assert_non_finite(err: CoreError, name: &str, row: usize, col: usize) {
    match &err {
        CoreError::NonFinite {
            name: n,
            row: r,
            col: c,
            ..
        } => assert_eq!((n.as_str(), *r, *c), (name, row, col), "{err}"),
        other => panic!("expected a non-finite error for {name}, got {other}"),
    }
}

#[test]
fn wrong_shape_of_every_controller_matrix_is_named() {
    let mut rng = Rng::new(41);
    let good = controller_matrices(&mut rng);
    // The shape each matrix may not have: one row or column too many where the dimension is
    // fixed by another matrix (a, b_u, b_y, c_r define n, nu, ny, nr).
    let wrong = [
        ("a", (3, 4)),
        ("b_u", (4, 2)),
        ("b_y", (2, 4)),
        ("c", (2, 4)),
        ("d", (3, 4)),
        ("c_r", (2, 2)),
        ("d_ru", (2, 3)),
        ("d_ry", (1, 4)),
    ];
    for (name, (rows, cols)) in wrong {
        let mut m = good.clone();
        *controller_field(&mut m, name) = DMatrix::zeros(rows, cols);
        let err = Controller::new(m.clone()).unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains(&format!("`{name}` has shape {rows}x{cols}, expected ")),
            "{text}"
        );
        assert_shape_error(err, name);
        assert_shape_error(DiscreteController::new(m, 0.1).unwrap_err(), name);
    }
    // No measurement at all.
    let mut m = good.clone();
    m.b_y = DMatrix::zeros(3, 0);
    m.d = DMatrix::zeros(2, 0);
    m.d_ry = DMatrix::zeros(2, 0);
    assert_shape_error(Controller::new(m).unwrap_err(), "b_y");
    // A full message.
    let mut m = good;
    m.d_ry = DMatrix::zeros(2, 3);
    assert_eq!(
        Controller::new(m).unwrap_err().to_string(),
        "`d_ry` has shape 2x3, expected 2x4 (nr x ny)"
    );
}

#[test]
fn wrong_shape_of_every_plant_matrix_is_named() {
    let mut rng = Rng::new(42);
    let good = plant_matrices(&mut rng);
    let wrong = [
        ("a", (3, 2)),
        ("b", (2, 2)),
        ("bd", (4, 2)),
        ("bf", (2, 1)),
        ("c", (4, 2)),
        ("d", (4, 3)),
        ("dd", (3, 2)),
        ("df", (4, 2)),
        ("cz", (2, 4)),
        ("dz", (1, 2)),
        ("dzd", (2, 1)),
    ];
    for (name, (rows, cols)) in wrong {
        let mut m = good.clone();
        *plant_field(&mut m, name) = DMatrix::zeros(rows, cols);
        assert_shape_error(Plant::new(m).unwrap_err(), name);
    }
}

#[test]
fn non_finite_matrix_entries_are_located() {
    let mut rng = Rng::new(43);
    let good = controller_matrices(&mut rng);
    for name in ["a", "b_u", "b_y", "c", "d", "c_r", "d_ru", "d_ry"] {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut m = good.clone();
            let field = controller_field(&mut m, name);
            let (r, c) = (field.nrows() - 1, field.ncols() - 1);
            field[(r, c)] = bad;
            assert_non_finite(Controller::new(m.clone()).unwrap_err(), name, r, c);
            assert_non_finite(DiscreteController::new(m, 0.1).unwrap_err(), name, r, c);
        }
    }
    let good = plant_matrices(&mut rng);
    for name in [
        "a", "b", "bd", "bf", "c", "d", "dd", "df", "cz", "dz", "dzd",
    ] {
        let mut m = good.clone();
        plant_field(&mut m, name)[(0, 0)] = f64::NAN;
        assert_non_finite(Plant::new(m).unwrap_err(), name, 0, 0);
    }
}

#[test]
fn invalid_sample_times_are_parameter_errors() {
    let mut rng = Rng::new(44);
    let k = Controller::new(controller_matrices(&mut rng)).unwrap();
    let p = Plant::new(plant_matrices(&mut rng)).unwrap();
    for dt in [0.0, -0.01, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let is_dt =
            |e: CoreError| matches!(e, CoreError::Parameter { ref name, .. } if name == "dt");
        for method in [Discretization::Zoh, Discretization::Rk4] {
            assert!(is_dt(k.discretize(dt, method).unwrap_err()));
            assert!(is_dt(
                PlantSimulator::new(p.clone(), dt, method).unwrap_err()
            ));
        }
        assert!(is_dt(
            DiscreteController::new(k.matrices().clone(), dt).unwrap_err()
        ));
        assert!(is_dt(
            ClosedLoop::continuous(p.clone(), k.clone(), dt).unwrap_err()
        ));
    }
    // A step so long that the discrete matrices overflow.
    let mut m = k.matrices().clone();
    m.a = DMatrix::identity(3, 3) * 10.0;
    let unstable = Controller::new(m).unwrap();
    // e^(10 dt) overflows at dt = 1e3; the RK4 polynomial (10 dt)^4 / 24 at dt = 1e80.
    assert!(unstable.discretize(1e3, Discretization::Zoh).is_err());
    assert!(unstable.discretize(1e80, Discretization::Rk4).is_err());
}

/// The slice a length error names; panics on any other error.
fn length_of(e: CoreError) -> String {
    match e {
        CoreError::Length { name, .. } => name,
        other => panic!("expected a length error, got {other}"),
    }
}

/// Seed 45: a discrete controller in state `[1, 2, 3]`, a plant and a continuous controller.
fn length_fixture() -> (DiscreteController, Plant, Controller) {
    let mut rng = Rng::new(45);
    let mut k = DiscreteController::new(controller_matrices(&mut rng), 0.1).unwrap();
    k.set_state(&[1.0, 2.0, 3.0]).unwrap();
    let p = Plant::new(plant_matrices(&mut rng)).unwrap();
    let kc = Controller::new(controller_matrices(&mut rng)).unwrap();
    (k, p, kc)
}

#[test]
fn wrong_slice_lengths_of_the_discrete_controller_are_named_and_change_nothing() {
    let (mut k, _, _) = length_fixture();
    let (mut u, mut r) = ([0.0; 2], [0.0; 2]);
    assert_eq!(
        length_of(k.step(&[0.0; 3], &mut u, &mut r).unwrap_err()),
        "y"
    );
    assert_eq!(
        length_of(k.step(&[0.0; 4], &mut [0.0; 3], &mut r).unwrap_err()),
        "u"
    );
    assert_eq!(
        length_of(k.step(&[0.0; 4], &mut u, &mut [0.0; 1]).unwrap_err()),
        "r"
    );
    assert_eq!(
        k.step(&[0.0; 5], &mut u, &mut r).unwrap_err().to_string(),
        "`y` has length 5, expected 4 (ny)"
    );
    let y = vec![0.0; 40];
    assert_eq!(
        length_of(k.run(&y[..39], &mut [0.0; 20], &mut [0.0; 20]).unwrap_err()),
        "y"
    );
    assert_eq!(
        k.run(&y, &mut [0.0; 18], &mut [0.0; 20])
            .unwrap_err()
            .to_string(),
        "`u` has length 18, expected 20 (N*nu with N = 10, nu = 2)"
    );
    assert_eq!(
        length_of(k.run(&y, &mut [0.0; 20], &mut [0.0; 22]).unwrap_err()),
        "r"
    );
    assert_eq!(k.state(), &[1.0, 2.0, 3.0]);
}

#[test]
fn wrong_slice_lengths_of_a_plant_step_are_named() {
    let (_, p, _) = length_fixture();
    let mut sim = PlantSimulator::new(p, 0.1, Discretization::Rk4).unwrap();
    let (mut z, mut yp) = ([0.0; 2], [0.0; 4]);
    let d2 = [0.0; 2];
    assert_eq!(
        length_of(
            sim.step(&[0.0; 1], &d2, &[0.0], &mut z, &mut yp)
                .unwrap_err()
        ),
        "d"
    );
    assert_eq!(
        length_of(
            sim.step(&d2, &[0.0; 3], &[0.0], &mut z, &mut yp)
                .unwrap_err()
        ),
        "u"
    );
    assert_eq!(
        length_of(sim.step(&d2, &d2, &[], &mut z, &mut yp).unwrap_err()),
        "f"
    );
    assert_eq!(
        length_of(
            sim.step(&d2, &d2, &[0.0], &mut [0.0; 3], &mut yp)
                .unwrap_err()
        ),
        "z"
    );
    assert_eq!(
        length_of(
            sim.step(&d2, &d2, &[0.0], &mut z, &mut [0.0; 1])
                .unwrap_err()
        ),
        "y"
    );
}

#[test]
fn wrong_slice_lengths_of_a_plant_run_are_named() {
    let (_, p, _) = length_fixture();
    let mut sim = PlantSimulator::new(p, 0.1, Discretization::Rk4).unwrap();
    let n = 5;
    let mut bufs = (vec![0.0; n * 3], vec![0.0; n * 2], vec![0.0; n * 4]);
    let mut out = PlantSeries {
        x: &mut bufs.0,
        z: &mut bufs.1,
        y: &mut bufs.2,
    };
    assert_eq!(
        length_of(
            sim.run(n, &[0.0; 9], &[0.0; 10], &[0.0; 5], &mut out)
                .unwrap_err()
        ),
        "d"
    );
    assert_eq!(
        length_of(
            sim.run(n + 1, &[0.0; 12], &[0.0; 12], &[0.0; 6], &mut out)
                .unwrap_err()
        ),
        "x"
    );
}

#[test]
fn wrong_slice_lengths_of_a_closed_loop_run_are_named_and_change_nothing() {
    let (_, p, kc) = length_fixture();
    let n = 5;
    let mut cl = ClosedLoop::continuous(p, kc, 0.01).unwrap();
    let mut tr = cl.trace(n).unwrap();
    assert_eq!(
        length_of(
            cl.run(n, &[0.0; 11], &[0.0; 5], &mut tr.series())
                .unwrap_err()
        ),
        "d"
    );
    assert_eq!(
        length_of(
            cl.run(n, &[0.0; 10], &[0.0; 4], &mut tr.series())
                .unwrap_err()
        ),
        "f"
    );
    for name in ["x", "xhat", "z", "y", "u", "r"] {
        let mut short = tr.clone();
        let field = match name {
            "x" => &mut short.x,
            "xhat" => &mut short.xhat,
            "z" => &mut short.z,
            "y" => &mut short.y,
            "u" => &mut short.u,
            _ => &mut short.r,
        };
        field.pop();
        let err = cl
            .run(n, &[0.0; 10], &[0.0; 5], &mut short.series())
            .unwrap_err();
        assert_eq!(length_of(err), name);
    }
    assert!(cl.plant_state().iter().all(|&v| v == 0.0));
}

#[test]
fn non_finite_samples_stop_runs_at_the_bad_sample() {
    let mut rng = Rng::new(46);
    let n = 10;
    controller_stops_at_the_bad_sample(&mut rng, n);
    plant_and_loop_stop_at_the_bad_sample(&mut rng, n);
}

/// A non-finite measurement stops a step (state unchanged) and a run of `n` samples at it.
fn controller_stops_at_the_bad_sample(rng: &mut Rng, n: usize) {
    let mut k = DiscreteController::new(controller_matrices(rng), 0.1).unwrap();
    let x0 = [0.5, -0.5, 0.25];
    k.set_state(&x0).unwrap();
    let (mut u, mut r) = ([0.0; 2], [0.0; 2]);
    assert_non_finite(
        k.step(&[0.0, f64::NAN, 0.0, 0.0], &mut u, &mut r)
            .unwrap_err(),
        "y",
        0,
        1,
    );
    assert_eq!(k.state(), &x0);

    // Batch: sample 6, channel 3 is infinite.
    let mut y: Vec<f64> = (0..n * 4).map(|_| rng.gaussian()).collect();
    y[6 * 4 + 3] = f64::INFINITY;
    let mut reference = k.clone();
    let (mut u, mut r) = (vec![f64::NAN; n * 2], vec![f64::NAN; n * 2]);
    assert_non_finite(k.run(&y, &mut u, &mut r).unwrap_err(), "y", 6, 3);
    let (mut u_ref, mut r_ref) = (vec![0.0; 6 * 2], vec![0.0; 6 * 2]);
    reference.run(&y[..6 * 4], &mut u_ref, &mut r_ref).unwrap();
    assert_eq!(&u[..12], &u_ref[..]);
    assert_eq!(&r[..12], &r_ref[..]);
    assert!(u[12..].iter().all(|v| v.is_nan()));
    assert_eq!(k.state(), reference.state());
}

/// Plant and closed loop over `n` samples: the series name, sample and channel are reported.
fn plant_and_loop_stop_at_the_bad_sample(rng: &mut Rng, n: usize) {
    let p = Plant::new(plant_matrices(rng)).unwrap();
    let mut sim = PlantSimulator::new(p.clone(), 0.1, Discretization::Zoh).unwrap();
    let mut uu = vec![0.0; n * 2];
    uu[2 * 2 + 1] = f64::NAN;
    let mut bufs = (vec![0.0; n * 3], vec![0.0; n * 2], vec![0.0; n * 4]);
    let mut out = PlantSeries {
        x: &mut bufs.0,
        z: &mut bufs.1,
        y: &mut bufs.2,
    };
    let err = sim
        .run(n, &vec![0.0; n * 2], &uu, &vec![0.0; n], &mut out)
        .unwrap_err();
    assert_non_finite(err, "u", 2, 1);

    let disc = Controller::new(controller_matrices(rng))
        .unwrap()
        .discretize(0.1, Discretization::Zoh)
        .unwrap();
    let mut cl = ClosedLoop::sampled(p, disc).unwrap();
    let mut f = vec![1.0; n];
    f[8] = f64::NEG_INFINITY;
    let mut tr = cl.trace(n).unwrap();
    let err = cl
        .run(n, &vec![0.0; n * 2], &f, &mut tr.series())
        .unwrap_err();
    assert_non_finite(err, "f", 8, 0);
    // Rows 0..8 were written: the fault drove the plant away from zero.
    assert!(tr.x[3..8 * 3].iter().any(|&v| v != 0.0));
    assert!(tr.x[8 * 3..].iter().all(|&v| v == 0.0));
}

/// Random values and shapes, wild with a per-case probability so that some cases are tame
/// enough to reach the simulations.
struct Wild {
    rng: Rng,
    /// Probability of a non-finite, huge or subnormal value.
    p_value: f64,
    /// Probability of a wrong dimension.
    p_shape: f64,
}

impl Wild {
    fn matrix(&mut self, rows: usize, cols: usize) -> DMatrix<f64> {
        let rows = if self.rng.uniform() < self.p_shape {
            rows + 1
        } else {
            rows
        };
        let cols = if self.rng.uniform() < self.p_shape {
            cols.saturating_sub(1)
        } else {
            cols
        };
        DMatrix::from_fn(rows, cols, |_, _| self.value())
    }

    fn value(&mut self) -> f64 {
        if self.rng.uniform() >= self.p_value {
            return self.rng.range(-2.0, 2.0);
        }
        match self.rng.next_u64() % 6 {
            0 => f64::NAN,
            1 => f64::INFINITY,
            2 => f64::NEG_INFINITY,
            3 => 1e300,
            4 => -1e200,
            _ => 1e-310,
        }
    }

    fn dt(&mut self) -> f64 {
        match self.rng.next_u64() % 10 {
            0 => 0.0,
            1 => -0.1,
            2 => f64::NAN,
            3 => 1e6,
            _ => self.rng.range(1e-4, 0.5),
        }
    }

    /// `samples` rows of `width`, sometimes one value too many.
    fn series(&mut self, samples: usize, width: usize) -> Vec<f64> {
        let len = samples * width + usize::from(self.rng.uniform() < self.p_shape);
        (0..len).map(|_| self.value()).collect()
    }

    fn index(&mut self, below: usize) -> usize {
        (self.rng.next_u64() % below as u64) as usize
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 300,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    /// Random shapes, entries, sample times and samples (finite or not): every call returns
    /// `Ok` or `Err`, none panics.
    #[test]
    fn random_input_never_panics(
        seed in any::<u64>(),
        dims in (0usize..4, 0usize..3, 0usize..4, 0usize..3),
        p_value in prop::sample::select(vec![0.0, 0.01, 0.1]),
        p_shape in prop::sample::select(vec![0.0, 0.02, 0.1]),
    ) {
        let mut w = Wild { rng: Rng::new(seed), p_value, p_shape };
        let (n, nu, ny, nr) = dims;
        let km = w.controller(dims);
        let (nd, nf, nz) = (w.index(3), w.index(2), 1);
        let pm = w.plant(nu, ny, nd, nf, nz);
        let samples = w.index(6);
        let dt = w.dt();
        let method = if w.rng.uniform() < 0.5 { Discretization::Zoh } else { Discretization::Rk4 };

        if let Ok(k) = Controller::new(km.clone()) {
            w.discrete_controller(&k, dt, method, samples, (n, nu, ny, nr));
            if let Ok(p) = Plant::new(pm.clone()) {
                w.plant_and_loops(&k, p, Run { dt, method, samples }, (n, nu, ny, nd, nf, nz));
            }
        }
        let _ = DiscreteController::new(km, dt);
        w.cusum(nr, samples);
        let r = w.series(samples, nr.max(1));
        let _ = fdcontrol_core::calibrate(&r, nr);
    }
}

/// Sample time, discretisation and number of samples of a wild run.
#[derive(Clone, Copy)]
struct Run {
    dt: f64,
    method: Discretization,
    samples: usize,
}

impl Wild {
    /// Wild observer-controller matrices of dimensions `(n, nu, ny, nr)`.
    fn controller(&mut self, (n, nu, ny, nr): (usize, usize, usize, usize)) -> ControllerMatrices {
        ControllerMatrices {
            a: self.matrix(n, n),
            b_u: self.matrix(n, nu),
            b_y: self.matrix(n, ny),
            c: self.matrix(nu, n),
            d: self.matrix(nu, ny),
            c_r: self.matrix(nr, n),
            d_ru: self.matrix(nr, nu),
            d_ry: self.matrix(nr, ny),
        }
    }

    /// Wild plant matrices with two states.
    fn plant(&mut self, nu: usize, ny: usize, nd: usize, nf: usize, nz: usize) -> PlantMatrices {
        PlantMatrices {
            a: self.matrix(2, 2),
            b: self.matrix(2, nu),
            bd: self.matrix(2, nd),
            bf: self.matrix(2, nf),
            c: self.matrix(ny, 2),
            d: self.matrix(ny, nu),
            dd: self.matrix(ny, nd),
            df: self.matrix(ny, nf),
            cz: self.matrix(nz, 2),
            dz: self.matrix(nz, nu),
            dzd: self.matrix(nz, nd),
        }
    }

    /// Discretises `k` and runs, steps and sets it on wild samples.
    fn discrete_controller(
        &mut self,
        k: &Controller,
        dt: f64,
        method: Discretization,
        samples: usize,
        (n, nu, ny, nr): (usize, usize, usize, usize),
    ) {
        if let Ok(mut disc) = k.discretize(dt, method) {
            let y = self.series(samples, ny);
            let (mut u, mut r) = (vec![0.0; samples * nu], vec![0.0; samples * nr]);
            let _ = disc.run(&y, &mut u, &mut r);
            let (ul, rl) = (nu.min(u.len()), nr.min(r.len()));
            let _ = disc.step(&y[..ny.min(y.len())], &mut u[..ul], &mut r[..rl]);
            let _ = disc.set_state(&self.series(1, n));
        }
    }

    /// Runs `p` with `k` in both closed loops, and alone, on wild samples.
    fn plant_and_loops(
        &mut self,
        k: &Controller,
        p: Plant,
        Run {
            dt,
            method,
            samples,
        }: Run,
        (n, nu, ny, nd, nf, nz): (usize, usize, usize, usize, usize, usize),
    ) {
        let d = self.series(samples, nd);
        let f = self.series(samples, nf);
        if let Ok(mut cl) = ClosedLoop::continuous(p.clone(), k.clone(), dt) {
            let _ = cl.set_plant_state(&self.series(1, 2));
            if let Ok(mut tr) = cl.trace(samples) {
                let _ = cl.run(samples, &d, &f, &mut tr.series());
            }
        }
        if let Ok(disc) = k.discretize(dt, Discretization::Zoh)
            && let Ok(mut cl) = ClosedLoop::sampled(p.clone(), disc)
        {
            let _ = cl.set_controller_state(&self.series(1, n));
            let _ = cl.simulate(samples, &d, &f);
        }
        if let Ok(mut sim) = PlantSimulator::new(p, dt, method) {
            let u = self.series(samples, nu);
            let mut bufs = (
                vec![0.0; samples * 2],
                vec![0.0; samples * nz],
                vec![0.0; samples * ny],
            );
            let mut out = PlantSeries {
                x: &mut bufs.0,
                z: &mut bufs.1,
                y: &mut bufs.2,
            };
            let _ = sim.run(samples, &d, &u, &f, &mut out);
        }
    }

    /// A wild CUSUM on `nr` residuals, run and updated on wild residuals.
    fn cusum(&mut self, nr: usize, samples: usize) {
        let channels: Vec<CusumChannel> = (0..nr)
            .map(|_| CusumChannel {
                k: self.value().abs(),
                h: self.value().abs() + 0.1,
                mu0: self.value(),
                sigma: self.value().abs(),
                head_start: self.value().abs() * 0.01,
            })
            .collect();
        let after = if self.rng.uniform() < 0.5 {
            AfterAlarm::Reset
        } else {
            AfterAlarm::Continue
        };
        if let Ok(mut c) = Cusum::new(channels, after) {
            let r = self.series(samples, nr);
            let mut alarms = Vec::new();
            let (mut gp, mut gn) = (vec![0.0; samples * nr], vec![0.0; samples * nr]);
            let first = self.rng.next_u64() as usize;
            let _ = c.run(first, &r, &mut gp, &mut gn, &mut alarms);
            let _ = c.update(0, &r[..nr.min(r.len())], &mut alarms);
        }
    }
}

#[test]
fn huge_dimensions_of_empty_matrices_are_errors_not_aborts() {
    use fdcontrol_core::{ControllerMatrices, DiscreteController};
    use nalgebra::DMatrix;
    // n = nu = nr = 0 and ny = 2^60: every matrix is empty, the work buffers would not be.
    let ny = 1usize << 60;
    let m = ControllerMatrices {
        a: DMatrix::zeros(0, 0),
        b_u: DMatrix::zeros(0, 0),
        b_y: DMatrix::zeros(0, ny),
        c: DMatrix::zeros(0, 0),
        d: DMatrix::zeros(0, ny),
        c_r: DMatrix::zeros(0, 0),
        d_ru: DMatrix::zeros(0, 0),
        d_ry: DMatrix::zeros(0, ny),
    };
    assert!(matches!(
        DiscreteController::new(m, 0.01),
        Err(fdcontrol_core::CoreError::Parameter { .. })
    ));
    let zoh = fdcontrol_core::discretize(
        &DMatrix::zeros(0, 0),
        &DMatrix::zeros(0, 1 << 40),
        0.1,
        Discretization::Zoh,
    );
    assert!(matches!(
        zoh,
        Err(fdcontrol_core::CoreError::Parameter { .. })
    ));
}
