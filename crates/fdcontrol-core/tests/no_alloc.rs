//! The step loops allocate nothing: a counting global allocator watches them.
//!
//! The one `unsafe` of this file is the `GlobalAlloc` impl required to count allocations;
//! the runtime itself forbids unsafe code.
// Helpers outside #[test] functions unwrap too (clippy.toml only exempts test functions).
#![allow(clippy::unwrap_used)]

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use common::Rng;
use fdcontrol_core::{
    AfterAlarm, ClosedLoop, Controller, ControllerMatrices, Cusum, CusumChannel,
    DiscreteController, Discretization, OpenLoopController, Plant, PlantMatrices, PlantSeries,
    PlantSimulator, Rk4, ScheduledController, ScheduledOpenLoopController,
};
use nalgebra::DMatrix;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

/// The system allocator, counting allocations per thread.
struct Counting;

// SAFETY: forwards every call unchanged to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Number of allocations `f` makes on this thread.
fn allocations(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.with(Cell::get);
    f();
    ALLOCATIONS.with(Cell::get) - before
}

/// Dimensions `(n, nu, ny, nr)` of the controller.
const DIMS: (usize, usize, usize, usize) = (10, 2, 4, 2);
/// Samples of every run.
const SAMPLES: usize = 1000;

#[test]
fn step_loops_allocate_nothing() {
    // The counter sees an allocation when there is one.
    assert_eq!(allocations(|| drop(std::hint::black_box(vec![0u8; 16]))), 1);
    let mut rng = Rng::new(51);
    let cont = controller(&mut rng);
    let mut disc = cont.discretize(0.01, Discretization::Zoh).unwrap();
    let u = controller_and_cusum_allocate_nothing(&mut rng, &mut disc);
    scheduled_steps_allocate_nothing(&mut rng, &disc);
    open_loop_steps_allocate_nothing(&mut rng, &disc);
    loops_and_simulators_allocate_nothing(&mut rng, cont, disc, &u);
}

/// Steps and runs a schedule of `disc` and two variants of it, closed and open loop, over a
/// parameter sweeping the breakpoints and beyond.
fn scheduled_steps_allocate_nothing(rng: &mut Rng, disc: &DiscreteController) {
    let (_, nu, ny, nr) = DIMS;
    let samples = SAMPLES;
    let variant = |scale: f64| {
        let m = disc.matrices();
        DiscreteController::new(
            ControllerMatrices {
                a: &m.a * scale,
                b_y: &m.b_y * scale,
                ..m.clone()
            },
            disc.dt(),
        )
        .unwrap()
    };
    let controllers = vec![disc.clone(), variant(0.9), variant(0.8)];
    let mut k = ScheduledController::new(vec![0.0, 0.5, 1.0], controllers).unwrap();
    let y: Vec<f64> = (0..samples * ny).map(|_| rng.gaussian()).collect();
    let theta: Vec<f64> = (0..samples).map(|_| rng.range(-0.2, 1.2)).collect();
    let (mut u, mut r) = (vec![0.0; samples * nu], vec![0.0; samples * nr]);
    let (mut uk, mut rk) = (vec![0.0; nu], vec![0.0; nr]);
    let count = allocations(|| {
        for j in 0..samples {
            k.step(theta[j], &y[j * ny..(j + 1) * ny], &mut uk, &mut rk)
                .unwrap();
        }
        k.run(&theta, &y, &mut u, &mut r).unwrap();
    });
    assert_eq!(count, 0);
    let mut open = ScheduledOpenLoopController::new(&k).unwrap();
    let u_in: Vec<f64> = (0..samples * nu).map(|_| rng.gaussian()).collect();
    let count = allocations(|| {
        for j in 0..samples {
            open.step(
                theta[j],
                &y[j * ny..(j + 1) * ny],
                &u_in[j * nu..(j + 1) * nu],
                &mut uk,
                &mut rk,
            )
            .unwrap();
        }
        open.run(&theta, &y, &u_in, &mut u, &mut r).unwrap();
    });
    assert_eq!(count, 0);
}

/// Steps and runs `disc` open loop on random measurements and controls.
fn open_loop_steps_allocate_nothing(rng: &mut Rng, disc: &DiscreteController) {
    let (_, nu, ny, nr) = DIMS;
    let samples = SAMPLES;
    let mut k = OpenLoopController::new(disc).unwrap();
    let y: Vec<f64> = (0..samples * ny).map(|_| rng.gaussian()).collect();
    let u_in: Vec<f64> = (0..samples * nu).map(|_| rng.gaussian()).collect();
    let (mut u, mut r) = (vec![0.0; samples * nu], vec![0.0; samples * nr]);
    let (mut uk, mut rk) = (vec![0.0; nu], vec![0.0; nr]);
    let count = allocations(|| {
        for j in 0..samples {
            k.step(
                &y[j * ny..(j + 1) * ny],
                &u_in[j * nu..(j + 1) * nu],
                &mut uk,
                &mut rk,
            )
            .unwrap();
        }
        k.run(&y, &u_in, &mut u, &mut r).unwrap();
    });
    assert_eq!(count, 0);
}

/// A random stable continuous controller of dimensions [`DIMS`].
fn controller(rng: &mut Rng) -> Controller {
    let (n, nu, ny, nr) = DIMS;
    Controller::new(ControllerMatrices {
        a: rng.matrix(n, n) - DMatrix::identity(n, n) * 3.0,
        b_u: rng.matrix(n, nu),
        b_y: rng.matrix(n, ny),
        c: rng.matrix(nu, n) * 0.2,
        d: rng.matrix(nu, ny) * 0.2,
        c_r: rng.matrix(nr, n),
        d_ru: rng.matrix(nr, nu),
        d_ry: rng.matrix(nr, ny),
    })
    .unwrap()
}

/// Steps and runs `disc` and a CUSUM on random measurements; returns the run's `u`.
fn controller_and_cusum_allocate_nothing(rng: &mut Rng, disc: &mut DiscreteController) -> Vec<f64> {
    let (_, nu, ny, nr) = DIMS;
    let samples = SAMPLES;
    let mut cusum = Cusum::new(vec![CusumChannel::new(0.5, 4.0); nr], AfterAlarm::Reset).unwrap();
    let y: Vec<f64> = (0..samples * ny).map(|_| rng.gaussian() * 3.0).collect();
    let (mut u, mut r) = (vec![0.0; samples * nu], vec![0.0; samples * nr]);
    let (mut gp, mut gn) = (vec![0.0; samples * nr], vec![0.0; samples * nr]);
    let mut alarms = Vec::with_capacity(4 * samples);
    let (mut uk, mut rk) = (vec![0.0; nu], vec![0.0; nr]);

    let count = allocations(|| {
        for k in 0..samples {
            disc.step(&y[k * ny..(k + 1) * ny], &mut uk, &mut rk)
                .unwrap();
            cusum.update(k, &rk, &mut alarms).unwrap();
        }
        disc.run(&y, &mut u, &mut r).unwrap();
        cusum.run(0, &r, &mut gp, &mut gn, &mut alarms).unwrap();
    });
    assert_eq!(count, 0);
    assert!(
        !alarms.is_empty(),
        "the test should exercise the alarm path"
    );
    u
}

/// A random stable plant with four states for the controller of dimensions [`DIMS`].
fn plant(rng: &mut Rng) -> Plant {
    let (_, nu, ny, _) = DIMS;
    Plant::new(PlantMatrices {
        a: rng.matrix(4, 4) - DMatrix::identity(4, 4) * 3.0,
        b: rng.matrix(4, nu),
        bd: rng.matrix(4, 2),
        bf: rng.matrix(4, 1),
        c: rng.matrix(ny, 4),
        d: rng.matrix(ny, nu) * 0.5,
        dd: rng.matrix(ny, 2),
        df: rng.matrix(ny, 1),
        cz: rng.matrix(2, 4),
        dz: rng.matrix(2, nu),
        dzd: rng.matrix(2, 2),
    })
    .unwrap()
}

/// Runs both closed loops, both plant simulators (on the controls `u`) and an RK4 step.
fn loops_and_simulators_allocate_nothing(
    rng: &mut Rng,
    cont: Controller,
    disc: DiscreteController,
    u: &[f64],
) {
    let (_, _, ny, _) = DIMS;
    let samples = SAMPLES;
    let plant = plant(rng);
    let d: Vec<f64> = (0..samples * 2).map(|_| rng.gaussian()).collect();
    let f = vec![1.0; samples];
    let mut continuous = ClosedLoop::continuous(plant.clone(), cont, 0.01).unwrap();
    let mut sampled = ClosedLoop::sampled(plant.clone(), disc).unwrap();
    let mut traces = (
        continuous.trace(samples).unwrap(),
        sampled.trace(samples).unwrap(),
    );
    let mut sims = [
        PlantSimulator::new(plant.clone(), 0.01, Discretization::Zoh).unwrap(),
        PlantSimulator::new(plant, 0.01, Discretization::Rk4).unwrap(),
    ];
    let mut bufs = (
        vec![0.0; samples * 4],
        vec![0.0; samples * 2],
        vec![0.0; samples * ny],
    );
    let mut rk4 = Rk4::new(3);
    let mut x = vec![1.0, 0.0, -1.0];
    let count = allocations(|| {
        continuous
            .run(samples, &d, &f, &mut traces.0.series())
            .unwrap();
        sampled
            .run(samples, &d, &f, &mut traces.1.series())
            .unwrap();
        for sim in &mut sims {
            let mut out = PlantSeries {
                x: &mut bufs.0,
                z: &mut bufs.1,
                y: &mut bufs.2,
            };
            sim.run(samples, &d, u, &f, &mut out).unwrap();
        }
        for _ in 0..samples {
            rk4.step(&mut x, 0.01, |s, ds| {
                ds.iter_mut().zip(s).for_each(|(di, si)| *di = -si);
            })
            .unwrap();
        }
    });
    assert_eq!(count, 0);
}
