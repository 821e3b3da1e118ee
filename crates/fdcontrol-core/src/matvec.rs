//! Packed dense matrix and the matrix-vector kernels of the allocation-free step loops.
//!
//! `nalgebra` stays the type of the public API; hot loops copy their matrices into
//! [`Packed`] once at construction and then only read slices.

use nalgebra::DMatrix;

/// Rows per panel.
const P: usize = 4;

/// A dense `rows x cols` matrix packed in panels of four rows: panel `b` holds rows
/// `4b .. 4b + 4` column by column (`a[4b][j], a[4b+1][j], a[4b+2][j], a[4b+3][j]` for
/// `j = 0, 1, ...`), the last panel padded with zero rows.
///
/// A product then walks `x` once per panel with four independent accumulators that the
/// compiler keeps in vector registers. Every row is still summed in column order, so the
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
        // Panels in groups of `G`: the `4 G` row sums of a group advance together, column by
        // column, so `4 G` independent additions are in flight instead of 4 (the latency of an
        // addition, not its throughput, bounded the one-panel loop).
        let panel_len = P * self.cols;
        let mut groups = self.data.chunks_exact(G * panel_len);
        // The last group or panel may be padded: `out` is cut to the rows there are.
        let mut outs = out.chunks_mut(G * P);
        // `groups` first: `zip` takes from it first, so no chunk of `out` is lost at its end.
        for (group, o) in (&mut groups).zip(&mut outs) {
            let sums = group_product::<G>(group, x);
            for (oi, v) in o.iter_mut().zip(sums.iter().flatten()) {
                store(oi, *v);
            }
        }
        let rest = outs.flat_map(|o| o.iter_mut());
        let panels = groups.remainder().chunks_exact(panel_len);
        let sums = panels.flat_map(|panel| {
            let [sums] = group_product::<1>(panel, x);
            sums
        });
        for (oi, v) in rest.zip(sums) {
            store(oi, v);
        }
    }
}

/// Panels per group of the product.
const G: usize = 4;

/// The row sums of `N` consecutive panels (`group`, `N * 4 * x.len()` entries) times `x`,
/// each row summed in column order (`acc += a[i][j] * x[j]`, `j = 0, 1, ...`).
#[inline(always)]
fn group_product<const N: usize>(group: &[f64], x: &[f64]) -> [[f64; P]; N] {
    let panel_len = P * x.len();
    let mut acc = [[0.0; P]; N];
    for (j, &xj) in x.iter().enumerate() {
        for (b, a) in acc.iter_mut().enumerate() {
            let col = &group[b * panel_len + j * P..b * panel_len + j * P + P];
            a[0] += col[0] * xj;
            a[1] += col[1] * xj;
            a[2] += col[2] * xj;
            a[3] += col[3] * xj;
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
            assert_eq!(p.data.len(), rows.div_ceil(4) * 4 * cols);
            assert_eq!((p.rows, p.cols), (rows, cols));
            let mut out = vec![1.0; rows];
            p.mul_to(&x, &mut out);
            assert_eq!(out, want);
            p.mul_add_to(&x, &mut out);
            for i in 0..rows {
                assert_eq!(out[i], want[i] + want[i]);
            }
        }
    }
}
