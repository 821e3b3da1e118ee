//! Cost per sample of the runtime at the paper's size (n = 10 controller states, ny = 4
//! measurements, nu = 2 controls, nr = 2 residuals, CUSUM on both residuals), against a
//! hand-written fixed-size-array version of the same arithmetic.
//!
//! `cargo bench -p fdcontrol-core` prints a table; nothing is asserted about timings.
// The reference is written with plain index loops on purpose.
#![allow(clippy::needless_range_loop)]

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;
use std::time::Instant;

use common::Rng;
use fdcontrol_core::{
    AfterAlarm, Alarm, Calibration, ControllerMatrices, CoreError, Cusum, CusumChannel,
    DiscreteController, calibrate,
};

const N: usize = 10;
const NY: usize = 4;
const NU: usize = 2;
const NR: usize = 2;
const ROWS: usize = N + NU + NR;
const COLS: usize = N + NY;
const SAMPLES: usize = 1_000_000;
const REPEATS: usize = 5;
const K: f64 = 0.5;
const H: f64 = 5.0;

/// Random discrete controller whose closed state map `Ad + Bud c` has one-norm <= 0.7, so its
/// spectral radius is below 1.
fn controller(rng: &mut Rng) -> Result<DiscreteController, CoreError> {
    DiscreteController::new(
        ControllerMatrices {
            a: rng.contraction(N, 0.5),
            b_u: rng.matrix(N, NU) * 0.1,
            b_y: rng.matrix(N, NY) * 0.1,
            c: rng.matrix(NU, N) * 0.1,
            d: rng.matrix(NU, NY) * 0.1,
            c_r: rng.matrix(NR, N),
            d_ru: rng.matrix(NR, NU),
            d_ry: rng.matrix(NR, NY),
        },
        0.001,
    )
}

/// The same arithmetic on fixed-size arrays: fused `[x̂; u; r] = F [x̂; y]`, then the
/// two-sided CUSUM with reset on both residuals.
struct Reference {
    f: [[f64; COLS]; ROWS],
    x: [f64; N],
    mu0: [f64; NR],
    inv_sigma: [f64; NR],
    g_pos: [f64; NR],
    g_neg: [f64; NR],
}

impl Reference {
    fn new(k: &DiscreteController, cal: &[(f64, f64)]) -> Self {
        let m = k.matrices();
        let top_x = &m.a + &m.b_u * &m.c;
        let top_y = &m.b_y + &m.b_u * &m.d;
        let bot_x = &m.c_r + &m.d_ru * &m.c;
        let bot_y = &m.d_ry + &m.d_ru * &m.d;
        let mut f = [[0.0; COLS]; ROWS];
        for i in 0..N {
            for j in 0..N {
                f[i][j] = top_x[(i, j)];
            }
            for j in 0..NY {
                f[i][N + j] = top_y[(i, j)];
            }
        }
        for i in 0..NU {
            for j in 0..N {
                f[N + i][j] = m.c[(i, j)];
            }
            for j in 0..NY {
                f[N + i][N + j] = m.d[(i, j)];
            }
        }
        for i in 0..NR {
            for j in 0..N {
                f[N + NU + i][j] = bot_x[(i, j)];
            }
            for j in 0..NY {
                f[N + NU + i][N + j] = bot_y[(i, j)];
            }
        }
        let mut mu0 = [0.0; NR];
        let mut inv_sigma = [0.0; NR];
        for i in 0..NR {
            mu0[i] = cal[i].0;
            inv_sigma[i] = 1.0 / cal[i].1;
        }
        Reference {
            f,
            x: [0.0; N],
            mu0,
            inv_sigma,
            g_pos: [0.0; NR],
            g_neg: [0.0; NR],
        }
    }

    /// One sample; returns the number of alarms.
    #[inline(never)]
    fn step(&mut self, y: &[f64; NY], u: &mut [f64; NU], r: &mut [f64; NR]) -> usize {
        let mut z = [0.0; COLS];
        z[..N].copy_from_slice(&self.x);
        z[N..].copy_from_slice(y);
        let mut out = [0.0; ROWS];
        for i in 0..ROWS {
            let mut acc = 0.0;
            for j in 0..COLS {
                acc += self.f[i][j] * z[j];
            }
            out[i] = acc;
        }
        self.x.copy_from_slice(&out[..N]);
        u.copy_from_slice(&out[N..N + NU]);
        r.copy_from_slice(&out[N + NU..]);
        let mut alarms = 0;
        for i in 0..NR {
            let s = (r[i] - self.mu0[i]) * self.inv_sigma[i];
            self.g_pos[i] = (self.g_pos[i] + s - K).max(0.0);
            self.g_neg[i] = (self.g_neg[i] - s - K).max(0.0);
            if self.g_pos[i] > H {
                self.g_pos[i] = 0.0;
                alarms += 1;
            }
            if self.g_neg[i] > H {
                self.g_neg[i] = 0.0;
                alarms += 1;
            }
        }
        alarms
    }
}

/// Smallest of `REPEATS` timings of `f`, in nanoseconds per sample.
fn time_per_sample(mut f: impl FnMut() -> Result<(), CoreError>) -> Result<f64, CoreError> {
    let mut best = f64::INFINITY;
    for _ in 0..REPEATS {
        let start = Instant::now();
        f()?;
        let ns = start.elapsed().as_nanos() as f64 / SAMPLES as f64;
        best = best.min(ns);
    }
    Ok(best)
}

/// One variant's result: nanoseconds per sample, the final controller state and the alarms.
struct Timing {
    ns: f64,
    state: Vec<f64>,
    alarms: usize,
}

fn main() -> Result<(), CoreError> {
    let mut rng = Rng::new(0x5EED);
    let template = controller(&mut rng)?;
    let y: Vec<f64> = (0..SAMPLES * NY).map(|_| rng.gaussian()).collect();
    let (cusum, cal) = calibrated_cusum(&template, &y)?;
    let step = time_step(&template, &cusum, &y)?;
    let batch = time_batch(&template, &cusum, &y)?;
    let cal_pairs: Vec<(f64, f64)> = cal.iter().map(|c| (c.mu0, c.sigma)).collect();
    let reference = time_reference(&template, &cal_pairs, &y)?;
    print_table(&step, &batch, &reference);
    Ok(())
}

/// The two-sided CUSUM with reset, calibrated on the first 10^4 fault-free samples of `y`.
fn calibrated_cusum(
    template: &DiscreteController,
    y: &[f64],
) -> Result<(Cusum, Vec<Calibration>), CoreError> {
    let mut calib = template.clone();
    let n_cal = 10_000;
    let (mut u_cal, mut r_cal) = (vec![0.0; n_cal * NU], vec![0.0; n_cal * NR]);
    calib.run(&y[..n_cal * NY], &mut u_cal, &mut r_cal)?;
    let cal = calibrate(&r_cal, NR)?;
    let channels: Vec<CusumChannel> = cal
        .iter()
        .map(|&c| CusumChannel::new(K, H).with_calibration(c))
        .collect();
    Ok((Cusum::new(channels, AfterAlarm::Reset)?, cal))
}

/// (a) streaming: one step + one CUSUM update per call.
fn time_step(template: &DiscreteController, cusum: &Cusum, y: &[f64]) -> Result<Timing, CoreError> {
    let mut alarms: Vec<Alarm> = Vec::with_capacity(SAMPLES);
    let mut last_step = (Vec::new(), 0usize);
    let ns = time_per_sample(|| {
        let (mut k, mut c) = (template.clone(), cusum.clone());
        alarms.clear();
        let (mut u, mut r) = ([0.0; NU], [0.0; NR]);
        let mut acc = 0.0;
        for s in 0..SAMPLES {
            k.step(black_box(&y[s * NY..(s + 1) * NY]), &mut u, &mut r)?;
            c.update(s, &r, &mut alarms)?;
            acc += u[0];
        }
        black_box(acc);
        last_step = (k.state().to_vec(), alarms.len());
        Ok(())
    })?;
    let (state, alarms) = last_step;
    Ok(Timing { ns, state, alarms })
}

/// (b) batch: controller run over all samples, then the CUSUM run over the residuals.
fn time_batch(
    template: &DiscreteController,
    cusum: &Cusum,
    y: &[f64],
) -> Result<Timing, CoreError> {
    let mut alarms: Vec<Alarm> = Vec::with_capacity(SAMPLES);
    let (mut u_all, mut r_all) = (vec![0.0; SAMPLES * NU], vec![0.0; SAMPLES * NR]);
    let (mut g_pos, mut g_neg) = (vec![0.0; SAMPLES * NR], vec![0.0; SAMPLES * NR]);
    let mut batch_alarms = 0;
    let ns = time_per_sample(|| {
        let (mut k, mut c) = (template.clone(), cusum.clone());
        alarms.clear();
        k.run(black_box(y), &mut u_all, &mut r_all)?;
        c.run(0, &r_all, &mut g_pos, &mut g_neg, &mut alarms)?;
        batch_alarms = alarms.len();
        Ok(())
    })?;
    Ok(Timing {
        ns,
        state: Vec::new(),
        alarms: batch_alarms,
    })
}

/// (c) reference: fixed-size arrays and plain loops.
fn time_reference(
    template: &DiscreteController,
    cal_pairs: &[(f64, f64)],
    y: &[f64],
) -> Result<Timing, CoreError> {
    let mut ref_state = [0.0; N];
    let mut ref_alarms = 0;
    let ns = time_per_sample(|| {
        let mut rf = Reference::new(template, cal_pairs);
        let (mut u, mut r) = ([0.0; NU], [0.0; NR]);
        let mut yk = [0.0; NY];
        let (mut acc, mut count) = (0.0, 0);
        for s in 0..SAMPLES {
            yk.copy_from_slice(black_box(&y[s * NY..(s + 1) * NY]));
            count += rf.step(&yk, &mut u, &mut r);
            acc += u[0];
        }
        black_box(acc);
        ref_state = rf.x;
        ref_alarms = count;
        Ok(())
    })?;
    Ok(Timing {
        ns,
        state: ref_state.to_vec(),
        alarms: ref_alarms,
    })
}

/// Prints the table of the three variants, their alarms and the final state difference.
fn print_table(step: &Timing, batch: &Timing, reference: &Timing) {
    let diff = step
        .state
        .iter()
        .zip(&reference.state)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    println!(
        "fdcontrol-core step benchmark: n = {N}, ny = {NY}, nu = {NU}, nr = {NR}, \
         CUSUM k = {K}, h = {H} on both residuals, {SAMPLES} samples, best of {REPEATS}"
    );
    println!();
    println!("| variant                                      | ns/sample | vs reference |");
    println!("|----------------------------------------------|----------:|-------------:|");
    let rows = [
        ("(a) DiscreteController::step + Cusum::update", step.ns),
        ("(b) DiscreteController::run + Cusum::run", batch.ns),
        ("(c) reference: fixed-size arrays, loops", reference.ns),
    ];
    for (name, ns) in rows {
        println!("| {name:<44} | {ns:>9.1} | {:>11.2}x |", ns / reference.ns);
    }
    println!();
    println!(
        "alarms: step {}, batch {}, reference {}; \
         max |x̂_runtime - x̂_reference| at the end = {diff:.1e}",
        step.alarms, batch.alarms, reference.alarms
    );
}
