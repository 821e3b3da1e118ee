//! The scheduled controller against an independent computation: the matrices interpolated
//! with the hat weights `(1 - s) K_j + s K_{j+1}` and eq. (4) stepped entry by entry; at and
//! beyond the breakpoints, bit for bit the breakpoint's own controller.
#![allow(clippy::unwrap_used)]

mod common;

use common::{Rng, rel_diff};
use fdcontrol_core::{
    Clamp, ClampCounts, ControllerMatrices, CoreError, DiscreteController, OpenLoopController,
    ScheduledController, ScheduledOpenLoopController,
};
use nalgebra::DMatrix;
use proptest::prelude::*;

const DT: f64 = 0.001;

/// A random stable discrete controller of `(n, nu, ny, nr)`.
fn random(rng: &mut Rng, (n, nu, ny, nr): (usize, usize, usize, usize)) -> ControllerMatrices {
    ControllerMatrices {
        a: rng.contraction(n, 0.5),
        b_u: rng.matrix(n, nu) * 0.1,
        b_y: rng.matrix(n, ny) * 0.3,
        c: rng.matrix(nu, n) * 0.2,
        d: rng.matrix(nu, ny) * 0.2,
        c_r: rng.matrix(nr, n),
        d_ru: rng.matrix(nr, nu),
        d_ry: rng.matrix(nr, ny),
    }
}

fn schedule(rng: &mut Rng, breakpoints: &[f64], dims: (usize, usize, usize, usize)) -> Sched {
    let forms: Vec<ControllerMatrices> = breakpoints.iter().map(|_| random(rng, dims)).collect();
    let controllers = forms
        .iter()
        .map(|m| DiscreteController::new(m.clone(), DT).unwrap())
        .collect();
    let k = ScheduledController::new(breakpoints.to_vec(), controllers).unwrap();
    Sched {
        breakpoints: breakpoints.to_vec(),
        forms,
        k,
    }
}

struct Sched {
    breakpoints: Vec<f64>,
    forms: Vec<ControllerMatrices>,
    k: ScheduledController,
}

/// The hat weights of `theta`: `(j, s)` with `K(θ) = (1 - s) K_j + s K_{j+1}` (`s = 0` at and
/// beyond the ends), as `fdcontrol.tuning.schedule.hat_weights` computes them.
fn hat(b: &[f64], theta: f64) -> (usize, f64) {
    let m = b.len();
    if m == 1 {
        return (0, 0.0);
    }
    let t = theta.clamp(b[0], b[m - 1]);
    let j = b
        .iter()
        .filter(|&&x| x <= t)
        .count()
        .saturating_sub(1)
        .min(m - 2);
    (j, (t - b[j]) / (b[j + 1] - b[j]))
}

/// The eight matrices at `theta`, interpolated independently of the runtime.
fn at(s: &Sched, theta: f64) -> ControllerMatrices {
    let (j, w) = hat(&s.breakpoints, theta);
    let k0 = &s.forms[j];
    let k1 = s.forms.get(j + 1).unwrap_or(k0);
    let mix = |a: &DMatrix<f64>, b: &DMatrix<f64>| a * (1.0 - w) + b * w;
    ControllerMatrices {
        a: mix(&k0.a, &k1.a),
        b_u: mix(&k0.b_u, &k1.b_u),
        b_y: mix(&k0.b_y, &k1.b_y),
        c: mix(&k0.c, &k1.c),
        d: mix(&k0.d, &k1.d),
        c_r: mix(&k0.c_r, &k1.c_r),
        d_ru: mix(&k0.d_ru, &k1.d_ru),
        d_ry: mix(&k0.d_ry, &k1.d_ry),
    }
}

/// Eq. (4) one sample: `(u, r, x_next)` with matrices `m` from state `x` and measurement `y`.
fn reference_step(m: &ControllerMatrices, x: &[f64], y: &[f64]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let x = DMatrix::from_column_slice(x.len(), 1, x);
    let y = DMatrix::from_column_slice(y.len(), 1, y);
    let u = &m.c * &x + &m.d * &y;
    let r = &m.c_r * &x + &m.d_ru * &u + &m.d_ry * &y;
    let next = &m.a * &x + &m.b_u * &u + &m.b_y * &y;
    (
        u.as_slice().to_vec(),
        r.as_slice().to_vec(),
        next.as_slice().to_vec(),
    )
}

/// The rounding scales of [`reference_step`]'s `(u, r, x_next)` at `theta`: per entry the sum of
/// the magnitudes of its terms, with each matrix entry the larger magnitude of the two
/// breakpoints' around `theta` (the interpolation rounds on that scale) and `u` entering `r`
/// and `x_next` on its own scale (it is rounded first). A result that cancels to far below
/// its terms is exact only to this scale.
fn rounding_scales(s: &Sched, theta: f64, x: &[f64], y: &[f64]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (j, _) = hat(&s.breakpoints, theta);
    let k0 = &s.forms[j];
    let k1 = s.forms.get(j + 1).unwrap_or(k0);
    let big = |a: &DMatrix<f64>, b: &DMatrix<f64>| a.abs().zip_map(&b.abs(), f64::max);
    let x = DMatrix::from_iterator(x.len(), 1, x.iter().map(|v| v.abs()));
    let y = DMatrix::from_iterator(y.len(), 1, y.iter().map(|v| v.abs()));
    let u = big(&k0.c, &k1.c) * &x + big(&k0.d, &k1.d) * &y;
    let r =
        big(&k0.c_r, &k1.c_r) * &x + big(&k0.d_ru, &k1.d_ru) * &u + big(&k0.d_ry, &k1.d_ry) * &y;
    let next = big(&k0.a, &k1.a) * &x + big(&k0.b_u, &k1.b_u) * &u + big(&k0.b_y, &k1.b_y) * &y;
    (
        u.as_slice().to_vec(),
        r.as_slice().to_vec(),
        next.as_slice().to_vec(),
    )
}

/// The largest difference of `got` and `want`, each entry relative to its rounding scale.
fn scaled_diff(got: &[f64], want: &[f64], scale: &[f64]) -> f64 {
    assert!(got.len() == want.len() && want.len() == scale.len());
    got.iter()
        .zip(want)
        .zip(scale)
        .map(|((g, w), s)| (g - w).abs() / s.max(1e-300))
        .fold(0.0, f64::max)
}

/// Eq. (4) open loop one sample: `(u, r, x_next)` with matrices `m` from state `x`, the
/// measurement `y` and the applied control `u_in` (the controller's own `u` only reported).
fn reference_open_step(
    m: &ControllerMatrices,
    x: &[f64],
    y: &[f64],
    u_in: &[f64],
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let x = DMatrix::from_column_slice(x.len(), 1, x);
    let y = DMatrix::from_column_slice(y.len(), 1, y);
    let u_in = DMatrix::from_column_slice(u_in.len(), 1, u_in);
    let u = &m.c * &x + &m.d * &y;
    let r = &m.c_r * &x + &m.d_ru * &u_in + &m.d_ry * &y;
    let next = &m.a * &x + &m.b_u * &u_in + &m.b_y * &y;
    (
        u.as_slice().to_vec(),
        r.as_slice().to_vec(),
        next.as_slice().to_vec(),
    )
}

#[test]
fn between_breakpoints_it_steps_the_interpolated_matrices() {
    let mut rng = Rng::new(7);
    let dims = (6, 2, 3, 2);
    let mut s = schedule(&mut rng, &[0.0, 0.1, 0.25, 0.4], dims);
    let mut x = vec![0.0; 6];
    let (mut u, mut r) = (vec![0.0; 2], vec![0.0; 2]);
    let mut worst: f64 = 0.0;
    for k in 0..400 {
        // Sweeps the range and beyond, with repeats (the cached interpolation).
        let theta = -0.05 + 0.5 * ((k / 2) as f64 * 0.013).sin().abs();
        let y = rng.vector(3);
        let clamp = s.k.step(theta, &y, &mut u, &mut r).unwrap();
        let want = if theta < 0.0 {
            Clamp::Below
        } else if theta > 0.4 {
            Clamp::Above
        } else {
            Clamp::Inside
        };
        assert_eq!(clamp, want, "theta = {theta}");
        let (u_ref, r_ref, x_ref) = reference_step(&at(&s, theta), &x, &y);
        worst = worst
            .max(rel_diff(&u, &u_ref))
            .max(rel_diff(&r, &r_ref))
            .max(rel_diff(s.k.state(), &x_ref));
        x = s.k.state().to_vec();
    }
    assert!(worst < 1e-13, "worst relative difference {worst:e}");
}

#[test]
fn at_and_beyond_a_breakpoint_it_is_that_controller_bit_for_bit() {
    let mut rng = Rng::new(11);
    let b = [1.0, 2.0, 4.0];
    let dims = (5, 1, 2, 1);
    for (theta, j) in [
        (1.0, 0),
        (0.5, 0),
        (-1e300, 0),
        (2.0, 1),
        (4.0, 2),
        (9.0, 2),
    ] {
        let mut s = schedule(&mut Rng::new(11), &b, dims);
        let mut plain = DiscreteController::new(s.forms[j].clone(), DT).unwrap();
        let samples = 50;
        let y: Vec<f64> = (0..samples * 2).map(|_| rng.range(-1.0, 1.0)).collect();
        let thetas = vec![theta; samples];
        let (mut u, mut r) = (vec![0.0; samples], vec![0.0; samples]);
        let counts = s.k.run(&thetas, &y, &mut u, &mut r).unwrap();
        let (mut u0, mut r0) = (vec![0.0; samples], vec![0.0; samples]);
        plain.run(&y, &mut u0, &mut r0).unwrap();
        assert_eq!((u, r), (u0, r0), "theta = {theta}");
        assert_eq!(s.k.state(), plain.state());
        let clamped = if theta < 1.0 {
            ClampCounts {
                below: samples,
                above: 0,
            }
        } else if theta > 4.0 {
            ClampCounts {
                below: 0,
                above: samples,
            }
        } else {
            ClampCounts::default()
        };
        assert_eq!(counts, clamped, "theta = {theta}");
    }
}

#[test]
fn one_breakpoint_is_a_fixed_controller_that_counts_every_other_theta_as_clamped() {
    let mut s = schedule(&mut Rng::new(3), &[0.5], (3, 1, 1, 1));
    let mut plain = DiscreteController::new(s.forms[0].clone(), DT).unwrap();
    let thetas = [0.5, -2.0, 7.0, 0.5];
    let y = [0.1, -0.3, 0.7, 0.2];
    let (mut u, mut r) = ([0.0; 4], [0.0; 4]);
    let counts = s.k.run(&thetas, &y, &mut u, &mut r).unwrap();
    assert_eq!(counts, ClampCounts { below: 1, above: 1 });
    let (mut u0, mut r0) = ([0.0; 4], [0.0; 4]);
    plain.run(&y, &mut u0, &mut r0).unwrap();
    assert_eq!((u, r), (u0, r0));
}

#[test]
fn a_batch_run_equals_repeated_steps() {
    let mut rng = Rng::new(5);
    let b = [0.0, 0.3, 1.0];
    let mut a = schedule(&mut Rng::new(5), &b, (4, 2, 2, 1));
    let mut s = schedule(&mut Rng::new(5), &b, (4, 2, 2, 1));
    let samples = 200;
    let thetas: Vec<f64> = (0..samples).map(|_| rng.range(-0.2, 1.2)).collect();
    let y: Vec<f64> = (0..samples * 2).map(|_| rng.range(-1.0, 1.0)).collect();
    let (mut u, mut r) = (vec![0.0; samples * 2], vec![0.0; samples]);
    let counts = a.k.run(&thetas, &y, &mut u, &mut r).unwrap();
    let mut stepped = ClampCounts::default();
    for k in 0..samples {
        let (mut uk, mut rk) = ([0.0; 2], [0.0; 1]);
        let c =
            s.k.step(thetas[k], &y[2 * k..2 * k + 2], &mut uk, &mut rk)
                .unwrap();
        stepped.add(c);
        assert_eq!(&u[2 * k..2 * k + 2], &uk);
        assert_eq!(r[k], rk[0]);
    }
    assert_eq!(counts, stepped);
    assert!(counts.below > 0 && counts.above > 0);
    assert_eq!(a.k, s.k);
}

#[test]
fn a_non_finite_theta_is_an_error_that_leaves_the_state() {
    let mut s = schedule(&mut Rng::new(9), &[0.0, 1.0], (3, 1, 2, 1));
    let (mut u, mut r) = ([0.0; 1], [0.0; 1]);
    s.k.step(0.5, &[1.0, 2.0], &mut u, &mut r).unwrap();
    let before = s.k.state().to_vec();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let e = s.k.step(bad, &[1.0, 2.0], &mut u, &mut r).unwrap_err();
        assert!(
            matches!(&e, CoreError::NonFinite { name, row: 0, col: 0, .. } if name == "theta"),
            "{e}"
        );
        assert_eq!(s.k.state(), before.as_slice());
    }
    let thetas = [0.1, 0.2, f64::NAN, 0.4];
    let y = [0.0; 8];
    let (mut u, mut r) = ([9.0; 4], [9.0; 4]);
    let e = s.k.run(&thetas, &y, &mut u, &mut r).unwrap_err();
    assert!(matches!(e, CoreError::NonFinite { row: 2, .. }), "{e}");
    assert_eq!(u[3], 9.0, "the samples after the bad one are not written");
    let e = s.k.run(&[0.0; 3], &y, &mut u, &mut r).unwrap_err();
    assert_eq!(
        e.to_string(),
        "`theta` has length 3, expected 4 (N*1 with N = 4, 1 = 1)"
    );
}

#[test]
fn bad_schedules_are_refused_naming_the_breakpoint_or_controller() {
    let mut rng = Rng::new(1);
    let k = |rng: &mut Rng, dims| DiscreteController::new(random(rng, dims), DT).unwrap();
    let dims = (3, 1, 2, 1);
    let two = |rng: &mut Rng| vec![k(rng, dims), k(rng, dims)];
    let message = |b: Vec<f64>, ks| ScheduledController::new(b, ks).unwrap_err().to_string();
    assert_eq!(
        message(vec![0.0, 0.0], two(&mut rng)),
        "`breakpoints[1]` = 0 is invalid: breakpoints must increase strictly, and \
         breakpoints[0] = 0"
    );
    assert!(message(vec![1.0, 0.5], two(&mut rng)).starts_with("`breakpoints[1]` = 0.5"));
    assert!(message(vec![0.0, f64::NAN], two(&mut rng)).contains("must be finite"));
    assert_eq!(
        message(vec![0.0], two(&mut rng)),
        "`controllers` has length 2, expected 1 (one per breakpoint)"
    );
    assert!(message(vec![], vec![]).starts_with("`breakpoints` has length 0"));
    let mixed = vec![k(&mut rng, dims), k(&mut rng, (4, 1, 2, 1))];
    assert!(message(vec![0.0, 1.0], mixed).starts_with("`controllers[1]` has shape"));
    let slow = DiscreteController::new(random(&mut rng, dims), 2.0 * DT).unwrap();
    let e = message(vec![0.0, 1.0], vec![k(&mut rng, dims), slow]);
    assert!(
        e.starts_with("`controllers[1].dt` = 0.002 is invalid"),
        "{e}"
    );
    // Finite matrices whose difference overflows.
    let mut big = random(&mut rng, dims);
    big.d_ry[(0, 1)] = 1.5e308;
    let mut small = big.clone();
    small.d_ry[(0, 1)] = -1.5e308;
    let ks = vec![
        DiscreteController::new(big, DT).unwrap(),
        DiscreteController::new(small, DT).unwrap(),
    ];
    let e = message(vec![0.0, 1.0], ks);
    assert!(
        e.starts_with("`controllers[1]` has a non-finite entry -inf"),
        "{e}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// On random schedules and parameter paths the runtime is the independent computation
    /// to rounding, and its clamp counts are those of the path.
    #[test]
    fn random_schedules_match_the_reference(
        seed in any::<u64>(),
        n in 0usize..7,
        nu in 0usize..3,
        ny in 1usize..4,
        nr in 0usize..3,
        m in 1usize..6,
    ) {
        let mut rng = Rng::new(seed);
        let mut b: Vec<f64> = Vec::with_capacity(m);
        let mut at_b = rng.range(-5.0, 5.0);
        for _ in 0..m {
            b.push(at_b);
            at_b += rng.range(0.01, 2.0);
        }
        let mut s = schedule(&mut rng, &b, (n, nu, ny, nr));
        let (lo, hi) = (b[0], b[m - 1]);
        let mut x = vec![0.0; n];
        let (mut u, mut r) = (vec![0.0; nu], vec![0.0; nr]);
        let mut counts = ClampCounts::default();
        let mut want = ClampCounts::default();
        for k in 0..60 {
            let theta = match k % 5 {
                0 => b[rng.next_u64() as usize % m],
                _ => rng.range(lo - 1.0, hi + 1.0),
            };
            want.below += usize::from(theta < lo);
            want.above += usize::from(theta > hi);
            let y = rng.vector(ny);
            counts.add(s.k.step(theta, &y, &mut u, &mut r).unwrap());
            let (u_ref, r_ref, x_ref) = reference_step(&at(&s, theta), &x, &y);
            // relative to the sizes of the terms: an output that cancels to 1e-5 of its terms
            // is exact to rounding of the terms, not of itself (seed 15648172653909512578)
            let (u_scale, r_scale, x_scale) = rounding_scales(&s, theta, &x, &y);
            prop_assert!(scaled_diff(&u, &u_ref, &u_scale) < 1e-12);
            prop_assert!(scaled_diff(&r, &r_ref, &r_scale) < 1e-12);
            prop_assert!(scaled_diff(s.k.state(), &x_ref, &x_scale) < 1e-12);
            x = s.k.state().to_vec();
        }
        prop_assert_eq!(counts, want);
    }
}

#[test]
fn open_loop_between_breakpoints_steps_the_interpolated_matrices() {
    let mut rng = Rng::new(17);
    let dims = (6, 2, 3, 2);
    let s = schedule(&mut rng, &[0.0, 0.1, 0.25, 0.4], dims);
    let mut open = ScheduledOpenLoopController::new(&s.k).unwrap();
    let mut x = vec![0.0; 6];
    let (mut u, mut r) = (vec![0.0; 2], vec![0.0; 2]);
    let mut worst: f64 = 0.0;
    for k in 0..400 {
        let theta = -0.05 + 0.5 * ((k / 2) as f64 * 0.017).sin().abs();
        let (y, u_in) = (rng.vector(3), rng.vector(2));
        let clamp = open.step(theta, &y, &u_in, &mut u, &mut r).unwrap();
        assert_eq!(clamp == Clamp::Inside, (0.0..=0.4).contains(&theta));
        let (u_ref, r_ref, x_ref) = reference_open_step(&at(&s, theta), &x, &y, &u_in);
        worst = worst
            .max(rel_diff(&u, &u_ref))
            .max(rel_diff(&r, &r_ref))
            .max(rel_diff(open.state(), &x_ref));
        x = open.state().to_vec();
    }
    assert!(worst < 1e-13, "worst relative difference {worst:e}");
}

#[test]
fn open_loop_at_and_beyond_a_breakpoint_is_that_controllers_open_loop_bit_for_bit() {
    let mut rng = Rng::new(19);
    let b = [1.0, 2.0, 4.0];
    for (theta, j) in [(1.0, 0), (0.5, 0), (2.0, 1), (4.0, 2), (1e300, 2)] {
        let s = schedule(&mut Rng::new(19), &b, (5, 2, 2, 1));
        let mut open = ScheduledOpenLoopController::new(&s.k).unwrap();
        let mut plain =
            OpenLoopController::new(&DiscreteController::new(s.forms[j].clone(), DT).unwrap())
                .unwrap();
        let samples = 60;
        let y: Vec<f64> = (0..samples * 2).map(|_| rng.range(-1.0, 1.0)).collect();
        let u_in: Vec<f64> = (0..samples * 2).map(|_| rng.range(-1.0, 1.0)).collect();
        let (mut u, mut r) = (vec![0.0; samples * 2], vec![0.0; samples]);
        let counts = open
            .run(&vec![theta; samples], &y, &u_in, &mut u, &mut r)
            .unwrap();
        let (mut u0, mut r0) = (vec![0.0; samples * 2], vec![0.0; samples]);
        plain.run(&y, &u_in, &mut u0, &mut r0).unwrap();
        assert_eq!((u, r), (u0, r0), "theta = {theta}");
        assert_eq!(open.state(), plain.state());
        assert_eq!(
            counts.below + counts.above > 0,
            !(1.0..=4.0).contains(&theta)
        );
    }
}

#[test]
fn open_loop_given_its_own_control_is_the_closed_schedule() {
    let mut rng = Rng::new(23);
    let b = [0.0, 0.3, 1.0];
    let mut closed = schedule(&mut Rng::new(23), &b, (4, 2, 2, 1));
    let mut open = ScheduledOpenLoopController::new(&closed.k).unwrap();
    let (mut u, mut r) = ([0.0; 2], [0.0; 1]);
    let (mut u_open, mut r_open) = ([0.0; 2], [0.0; 1]);
    let mut worst: f64 = 0.0;
    for _ in 0..300 {
        let (theta, y) = (rng.range(-0.2, 1.2), rng.vector(2));
        closed.k.step(theta, &y, &mut u, &mut r).unwrap();
        open.step(theta, &y, &u, &mut u_open, &mut r_open).unwrap();
        worst = worst
            .max(rel_diff(&u_open, &u))
            .max(rel_diff(&r_open, &r))
            .max(rel_diff(open.state(), closed.k.state()));
    }
    assert!(worst < 1e-12, "worst relative difference {worst:e}");
}

#[test]
fn open_loop_errors_name_the_input_and_leave_the_state() {
    let mut s = schedule(&mut Rng::new(29), &[0.0, 1.0], (3, 1, 2, 1));
    let (mut u, mut r) = ([0.0; 1], [0.0; 1]);
    s.k.step(0.5, &[1.0, 2.0], &mut u, &mut r).unwrap();
    let mut open = ScheduledOpenLoopController::new(&s.k).unwrap();
    assert_eq!(
        open.state(),
        s.k.state(),
        "it starts from the schedule's state"
    );
    open.step(0.25, &[0.5, -1.0], &[0.2], &mut u, &mut r)
        .unwrap();
    let before = open.state().to_vec();
    for (theta, y, u_in, name) in [
        (f64::NAN, [1.0, 2.0], [0.0], "theta"),
        (0.5, [1.0, f64::INFINITY], [0.0], "y"),
        (0.5, [1.0, 2.0], [f64::NAN], "u_in"),
    ] {
        let e = open.step(theta, &y, &u_in, &mut u, &mut r).unwrap_err();
        assert!(
            matches!(&e, CoreError::NonFinite { name: n, row: 0, .. } if n == name),
            "{e}"
        );
        assert_eq!(open.state(), before.as_slice());
    }
    let e = open
        .step(0.5, &[1.0, 2.0], &[0.0, 0.0], &mut u, &mut r)
        .unwrap_err();
    assert!(e.to_string().contains("`u_in`"), "{e}");
    let (mut u4, mut r4) = ([9.0; 4], [9.0; 4]);
    let e = open
        .run(
            &[0.1, 0.2, 0.3, 0.4],
            &[0.0; 8],
            &[0.0, 0.0, f64::NAN, 0.0],
            &mut u4,
            &mut r4,
        )
        .unwrap_err();
    assert!(matches!(e, CoreError::NonFinite { row: 2, .. }), "{e}");
    assert_eq!(u4[3], 9.0, "the samples after the bad one are not written");
}
