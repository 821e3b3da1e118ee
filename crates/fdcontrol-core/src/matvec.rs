//! Row-major dense matrix and the matrix-vector kernels of the allocation-free step loops.
//!
//! `nalgebra` stays the type of the public API; hot loops copy their matrices into
//! [`RowMajor`] once at construction and then only read slices.

use nalgebra::DMatrix;

/// A dense `rows x cols` matrix stored row by row in one `Vec<f64>`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct RowMajor {
    rows: usize,
    cols: usize,
    data: Vec<f64>,
}

impl RowMajor {
    /// Row-major copy of `m`.
    pub(crate) fn from_dmatrix(m: &DMatrix<f64>) -> Self {
        let (rows, cols) = m.shape();
        // `m.transpose()` is column-major storage of the transpose, i.e. `m` row by row.
        let data = m.transpose().as_slice().to_vec();
        RowMajor { rows, cols, data }
    }

    /// `out = self * x`. Callers guarantee `x.len() == cols` and `out.len() == rows`.
    pub(crate) fn mul_to(&self, x: &[f64], out: &mut [f64]) {
        if self.cols == 0 {
            out.fill(0.0);
            return;
        }
        for (o, row) in out.iter_mut().zip(self.data.chunks_exact(self.cols)) {
            *o = dot(row, x);
        }
    }

    /// `out += self * x`. Callers guarantee `x.len() == cols` and `out.len() == rows`.
    pub(crate) fn mul_add_to(&self, x: &[f64], out: &mut [f64]) {
        if self.cols == 0 {
            return;
        }
        for (o, row) in out.iter_mut().zip(self.data.chunks_exact(self.cols)) {
            *o += dot(row, x);
        }
    }
}

/// Dot product with four independent partial sums, so that the compiler can keep the
/// multiply-adds in flight instead of waiting on one accumulator.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let mut a4 = a.chunks_exact(4);
    let mut b4 = b.chunks_exact(4);
    for (p, q) in (&mut a4).zip(&mut b4) {
        acc[0] += p[0] * q[0];
        acc[1] += p[1] * q[1];
        acc[2] += p[2] * q[2];
        acc[3] += p[3] * q[3];
    }
    let tail: f64 = a4
        .remainder()
        .iter()
        .zip(b4.remainder())
        .map(|(p, q)| p * q)
        .sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_nalgebra() {
        for (rows, cols) in [(0, 0), (3, 0), (0, 3), (1, 1), (5, 7), (14, 14), (2, 9)] {
            let m = DMatrix::from_fn(rows, cols, |i, j| (i as f64 + 1.0) * 0.3 - j as f64 * 0.7);
            let x: Vec<f64> = (0..cols).map(|j| (j as f64).sin()).collect();
            let want = &m * nalgebra::DVector::from_column_slice(&x);
            let r = RowMajor::from_dmatrix(&m);
            assert_eq!((r.rows, r.cols, r.data.len()), (rows, cols, rows * cols));
            let mut out = vec![1.0; rows];
            r.mul_to(&x, &mut out);
            for i in 0..rows {
                assert!((out[i] - want[i]).abs() <= 1e-14 * (1.0 + want[i].abs()));
            }
            r.mul_add_to(&x, &mut out);
            for i in 0..rows {
                assert!((out[i] - 2.0 * want[i]).abs() <= 1e-14 * (1.0 + want[i].abs()));
            }
        }
    }
}
