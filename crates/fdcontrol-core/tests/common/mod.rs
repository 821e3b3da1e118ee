//! Shared helpers of the integration tests and the benchmark: a seeded generator and
//! random test matrices.
#![allow(dead_code)]

use nalgebra::DMatrix;

/// SplitMix64 (Steele, Lea & Flood 2014): small, seedable, good enough for tests.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform on [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform on [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Standard normal by Box-Muller (one value per call; the partner is discarded).
    pub fn gaussian(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    /// `rows x cols` matrix with entries uniform on [-1, 1).
    pub fn matrix(&mut self, rows: usize, cols: usize) -> DMatrix<f64> {
        DMatrix::from_fn(rows, cols, |_, _| self.range(-1.0, 1.0))
    }

    /// `n x n` matrix scaled to one-norm `rho < 1`, so its spectral radius is below `rho`.
    pub fn contraction(&mut self, n: usize, rho: f64) -> DMatrix<f64> {
        let m = self.matrix(n, n);
        let norm = fdcontrol_core::norm1(&m);
        m * (rho / norm)
    }

    pub fn vector(&mut self, len: usize) -> Vec<f64> {
        (0..len).map(|_| self.range(-1.0, 1.0)).collect()
    }
}

/// `max |a - b| / max(|b|, tiny)` over equal-length slices.
pub fn rel_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().map(|v| v.abs()).fold(0.0, f64::max).max(1e-300);
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
        / scale
}

/// `m * v` for a slice.
pub fn mat_vec(m: &DMatrix<f64>, v: &[f64]) -> Vec<f64> {
    assert_eq!(m.ncols(), v.len());
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)] * v[j]).sum())
        .collect()
}

/// Element-wise sum of slices of equal length.
pub fn add(parts: &[&[f64]]) -> Vec<f64> {
    let mut out = vec![0.0; parts[0].len()];
    for p in parts {
        assert_eq!(p.len(), out.len());
        for (o, v) in out.iter_mut().zip(p.iter()) {
            *o += v;
        }
    }
    out
}
