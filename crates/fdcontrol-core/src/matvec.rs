//! Packed dense matrix and the matrix-vector kernels of the allocation-free step loops.
//!
//! `nalgebra` stays the type of the public API; hot loops copy their matrices into
//! [`Packed`] once at construction and then only read slices.

use nalgebra::DMatrix;

/// Rows per panel.
const P: usize = 16;

/// A dense `rows x cols` matrix packed in panels of sixteen rows: panel `b` holds rows
/// `16b .. 16b + 16` column by column (`a[16b][j], ..., a[16b+15][j]` for `j = 0, 1, ...`),
/// the last panel padded with zero rows.
///
/// A product then walks `x` once per panel with sixteen independent accumulators that the
/// compiler keeps in vector registers: sixteen additions in flight, where four left the
/// loop bound by the latency of one. Every row is still summed in column order, so the
/// result equals the plain `sum_j a[i][j] x[j]` bit for bit.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Packed {
    rows: usize,
    cols: usize,
    data: Vec<f64>,
}

impl Packed {
    /// Packed copy of `m`.
    pub(crate) fn from_dmatrix(m: &DMatrix<f64>) -> Self {
        let (rows, cols) = m.shape();
        let panels = rows.div_ceil(P);
        let mut data = Vec::with_capacity(panels * cols * P);
        for b in 0..panels {
            for j in 0..cols {
                for i in b * P..b * P + P {
                    data.push(if i < rows { m[(i, j)] } else { 0.0 });
                }
            }
        }
        Packed { rows, cols, data }
    }

    /// `self = base + t * diff`, entry by entry (one multiply-add each, padding included);
    /// the three are of one shape (callers guarantee it).
    pub(crate) fn set_interpolated(&mut self, base: &Packed, diff: &Packed, t: f64) {
        debug_assert!(self.data.len() == base.data.len() && base.data.len() == diff.data.len());
        for ((o, &b), &d) in self.data.iter_mut().zip(&base.data).zip(&diff.data) {
            *o = b + t * d;
        }
    }

    /// `out = self * x`. Callers guarantee `x.len() == cols` and `out.len() == rows`.
    pub(crate) fn mul_to(&self, x: &[f64], out: &mut [f64]) {
        self.apply(x, out, |o, v| *o = v);
    }

    /// `out += self * x`. Callers guarantee `x.len() == cols` and `out.len() == rows`.
    pub(crate) fn mul_add_to(&self, x: &[f64], out: &mut [f64]) {
        self.apply(x, out, |o, v| *o += v);
    }

    #[inline(always)]
    fn apply(&self, x: &[f64], out: &mut [f64], store: impl Fn(&mut f64, f64)) {
        debug_assert_eq!((x.len(), out.len()), (self.cols, self.rows));
        if self.cols == 0 {
            for o in out.iter_mut() {
                store(o, 0.0);
            }
            return;
        }
        let mut panels = self.data.chunks_exact(P * self.cols);
        let mut outs = out.chunks_exact_mut(P);
        for (o, panel) in (&mut outs).zip(&mut panels) {
            for (oi, v) in o.iter_mut().zip(panel_product(panel, x)) {
                store(oi, v);
            }
        }
        let rest = outs.into_remainder();
        if let Some(panel) = panels.next() {
            for (oi, v) in rest.iter_mut().zip(panel_product(panel, x)) {
                store(oi, v);
            }
        }
    }
}

/// The sixteen row sums of one panel times `x`.
#[inline(always)]
fn panel_product(panel: &[f64], x: &[f64]) -> [f64; P] {
    let mut acc = [0.0; P];
    let (columns, _) = panel.as_chunks::<P>();
    for (&xj, col) in x.iter().zip(columns) {
        for (a, &c) in acc.iter_mut().zip(col) {
            *a += c * xj;
        }
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_plain_row_sum_exactly() {
        for (rows, cols) in [
            (0, 0),
            (3, 0),
            (0, 3),
            (1, 1),
            (5, 7),
            (14, 14),
            (2, 9),
            (8, 3),
            (16, 5),
            (17, 14),
            (33, 9),
        ] {
            let m = DMatrix::from_fn(rows, cols, |i, j| (i as f64 + 1.0) * 0.3 - j as f64 * 0.7);
            let x: Vec<f64> = (0..cols).map(|j| (j as f64).sin()).collect();
            let want: Vec<f64> = (0..rows)
                .map(|i| (0..cols).fold(0.0, |acc, j| acc + m[(i, j)] * x[j]))
                .collect();
            let p = Packed::from_dmatrix(&m);
            assert_eq!(p.data.len(), rows.div_ceil(P) * P * cols);
            assert_eq!((p.rows, p.cols), (rows, cols));
            let mut out = vec![1.0; rows];
            p.mul_to(&x, &mut out);
            assert_eq!(out, want);
            p.mul_add_to(&x, &mut out);
            for i in 0..rows {
                assert_eq!(out[i], want[i] + want[i]);
            }
            let d = m.map(|v| v * 0.25 - 1.0);
            let mut q = p.clone();
            q.set_interpolated(&p, &Packed::from_dmatrix(&d), 0.375);
            assert_eq!(
                q,
                Packed::from_dmatrix(&m.zip_map(&d, |a, b| a + 0.375 * b))
            );
        }
    }
}
