//! Pure-Rust cost per sample of `DiscreteController::run` at the paper's size (n = 10
//! controller states, ny = 4 measurements, nu = 2 controls, nr = 2 residuals), the number the
//! Python binding `fdcontrol._core.DiscreteController.run` is compared with by
//! `benchmarks/bench_runtime.py`.
//!
//! Two variants: outputs written into buffers allocated once (the core's own batch loop), and
//! outputs allocated and zeroed per call (what the binding does before handing them to numpy).
//! `cargo bench -p fdcontrol-py --bench controller_run` prints a table and one machine-readable
//! line `ns_per_sample reused=<x> fresh=<y>`; nothing is asserted about timings.

use std::hint::black_box;
use std::time::Instant;

use fdcontrol_core::{ControllerMatrices, CoreError, DiscreteController};
use nalgebra::DMatrix;

const N: usize = 10;
const NY: usize = 4;
const NU: usize = 2;
const NR: usize = 2;
const SAMPLES: usize = 1_000_000;
const REPEATS: usize = 7;

/// SplitMix64 mapped to [-1, 1): deterministic matrices and inputs.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 * (2.0 / (1u64 << 53) as f64) - 1.0
    }

    fn matrix(&mut self, rows: usize, cols: usize, scale: f64) -> DMatrix<f64> {
        DMatrix::from_fn(rows, cols, |_, _| scale * self.next())
    }
}

/// Random controller whose closed state map `Ad + Bud c` has one-norm below 1 (stable).
fn controller(rng: &mut Rng) -> Result<DiscreteController, CoreError> {
    let a = rng.matrix(N, N, 1.0);
    let norm = (0..N)
        .map(|j| a.column(j).iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    DiscreteController::new(
        ControllerMatrices {
            a: a * (0.5 / norm),
            b_u: rng.matrix(N, NU, 0.1),
            b_y: rng.matrix(N, NY, 0.1),
            c: rng.matrix(NU, N, 0.1),
            d: rng.matrix(NU, NY, 0.1),
            c_r: rng.matrix(NR, N, 1.0),
            d_ru: rng.matrix(NR, NU, 1.0),
            d_ry: rng.matrix(NR, NY, 1.0),
        },
        0.001,
    )
}

/// Smallest of `REPEATS` timings of `f`, in nanoseconds per sample.
fn time_per_sample(mut f: impl FnMut() -> Result<(), CoreError>) -> Result<f64, CoreError> {
    let mut best = f64::INFINITY;
    for _ in 0..REPEATS {
        let start = Instant::now();
        f()?;
        best = best.min(start.elapsed().as_nanos() as f64 / SAMPLES as f64);
    }
    Ok(best)
}

fn main() -> Result<(), CoreError> {
    let mut rng = Rng(0x5EED);
    let template = controller(&mut rng)?;
    let y: Vec<f64> = (0..SAMPLES * NY).map(|_| rng.next()).collect();

    let (mut u, mut r) = (vec![0.0; SAMPLES * NU], vec![0.0; SAMPLES * NR]);
    let reused = time_per_sample(|| {
        let mut k = template.clone();
        k.run(black_box(&y), &mut u, &mut r)?;
        black_box((&u, &r));
        Ok(())
    })?;
    let fresh = time_per_sample(|| {
        let mut k = template.clone();
        let (mut u, mut r) = (vec![0.0; SAMPLES * NU], vec![0.0; SAMPLES * NR]);
        k.run(black_box(&y), &mut u, &mut r)?;
        black_box((u, r));
        Ok(())
    })?;

    println!(
        "DiscreteController::run, n = {N}, ny = {NY}, nu = {NU}, nr = {NR}, \
         {SAMPLES} samples, best of {REPEATS}"
    );
    println!();
    println!("| variant                                  | ns/sample |");
    println!("|------------------------------------------|----------:|");
    println!("| run into buffers allocated once          | {reused:>9.1} |");
    println!("| run into buffers allocated per call      | {fresh:>9.1} |");
    println!();
    println!("ns_per_sample reused={reused:.2} fresh={fresh:.2}");
    Ok(())
}
