//! Dense linear-algebra helpers: argument validation and the matrix exponential.

use nalgebra::DMatrix;

use crate::error::{CoreError, Result};

/// Checks that `m` is `rows x cols`; `expected` describes the shape for the error message.
pub fn check_shape(
    name: &str,
    m: &DMatrix<f64>,
    rows: usize,
    cols: usize,
    expected: &str,
) -> Result<()> {
    if m.nrows() == rows && m.ncols() == cols {
        Ok(())
    } else {
        Err(CoreError::shape(name, m.nrows(), m.ncols(), expected))
    }
}

/// Checks that every entry of `m` is finite; reports the first offending entry in row-major order.
pub fn check_finite(name: &str, m: &DMatrix<f64>) -> Result<()> {
    for row in 0..m.nrows() {
        for col in 0..m.ncols() {
            let value = m[(row, col)];
            if !value.is_finite() {
                return Err(CoreError::NonFinite {
                    name: name.to_owned(),
                    row,
                    col,
                    value,
                });
            }
        }
    }
    Ok(())
}

/// Largest number of entries of any work matrix or buffer the runtime allocates
/// (2^28 doubles, 2 GiB): dimensions beyond it are an error, never an abort.
pub const MAX_WORK_ENTRIES: usize = 1 << 28;

/// Checks that a `rows x cols` work matrix fits in [`MAX_WORK_ENTRIES`], and so does each of
/// its dimensions alone; `what` names it.
///
/// Empty matrices can carry any dimension (`0 x 2^60` holds no data), but buffers and loops
/// derived from the dimensions would not be small, so they are checked before use.
pub fn check_work_size(what: &str, rows: usize, cols: usize) -> Result<()> {
    let fits = rows <= MAX_WORK_ENTRIES && cols <= MAX_WORK_ENTRIES;
    match rows.checked_mul(cols) {
        Some(entries) if fits && entries <= MAX_WORK_ENTRIES => Ok(()),
        _ => Err(CoreError::parameter(
            what,
            rows as f64 * cols as f64,
            format!("a {rows}x{cols} work matrix exceeds the budget of {MAX_WORK_ENTRIES} entries"),
        )),
    }
}

/// Largest order `k` of a matrix whose exponential is computed. Scaling and squaring with
/// the degree-13 Padé approximant costs about `20 k^3` flops and ten `k x k` work matrices:
/// seconds and tens of MB at `k = 1024` (`benchmarks/bench_zoh.py` prints the time). A
/// larger order is refused before anything is allocated.
pub const MAX_EXPM_ORDER: usize = 1024;

/// Checks that the exponential of the `order x order` matrix `what` is within
/// [`MAX_EXPM_ORDER`].
pub fn check_expm_order(what: &str, order: usize) -> Result<()> {
    if order <= MAX_EXPM_ORDER {
        Ok(())
    } else {
        Err(CoreError::parameter(
            what,
            order as f64,
            format!(
                "the matrix exponential of order {order} exceeds the budget of order \
                 {MAX_EXPM_ORDER} (its cost grows as the cube of the order)"
            ),
        ))
    }
}

/// One-norm (largest absolute column sum) of `m`.
pub fn norm1(m: &DMatrix<f64>) -> f64 {
    m.column_iter()
        .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// Padé coefficients `b_0..b_m` of Higham (2005), Table 2.1 / eq. (2.2).
const PADE3: [f64; 4] = [120.0, 60.0, 12.0, 1.0];
const PADE5: [f64; 6] = [30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0];
const PADE7: [f64; 8] = [
    17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0, 1.0,
];
const PADE9: [f64; 10] = [
    17643225600.0,
    8821612800.0,
    2075673600.0,
    302702400.0,
    30270240.0,
    2162160.0,
    110880.0,
    3960.0,
    90.0,
    1.0,
];
const PADE13: [f64; 14] = [
    64764752532480000.0,
    32382376266240000.0,
    7771770303897600.0,
    1187353796428800.0,
    129060195264000.0,
    10559470521600.0,
    670442572800.0,
    33522128640.0,
    1323241920.0,
    40840800.0,
    960960.0,
    16380.0,
    182.0,
    1.0,
];
/// Largest one-norm for which Padé degree 3, 5, 7, 9, 13 is accurate to unit roundoff
/// (Higham 2005, Table 2.3).
const THETA: [f64; 5] = [
    1.495585217958292e-2,
    2.53939833006323e-1,
    9.504178996162932e-1,
    2.097847961257068e0,
    5.371920351148152e0,
];

/// Matrix exponential `e^A` by scaling and squaring with Padé approximants
/// (N. J. Higham, "The scaling and squaring method for the matrix exponential revisited",
/// SIAM J. Matrix Anal. Appl. 26(4), 2005, Algorithm 2.3).
///
/// `name` names the argument in errors. Fails on a non-square or non-finite `a`, or when the
/// Padé denominator is singular (which cannot happen for finite input in exact arithmetic).
pub fn expm(name: &str, a: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let n = a.nrows();
    let norm = expm_norm(name, a)?;
    if n == 0 {
        return Ok(DMatrix::zeros(0, 0));
    }
    let ident = DMatrix::<f64>::identity(n, n);
    let a2 = a * a;
    for (coeffs, theta) in [
        (&PADE3[..], THETA[0]),
        (&PADE5[..], THETA[1]),
        (&PADE7[..], THETA[2]),
        (&PADE9[..], THETA[3]),
    ] {
        if norm <= theta {
            let (u, v) = pade_low(a, &a2, &ident, coeffs);
            return pade_solve(name, &u, &v);
        }
    }
    // Degree 13 with scaling: A <- A / 2^s so that ||A / 2^s||_1 <= theta_13.
    let s = (norm / THETA[4]).log2().ceil().max(0.0);
    // `norm` is finite, so `s` is finite and below ~1030: the cast is exact.
    let squarings = s as i32;
    let (u, v) = pade13(a, &a2, &ident, 2f64.powi(-squarings));
    let mut e = pade_solve(name, &u, &v)?;
    for _ in 0..squarings {
        e = &e * &e;
    }
    check_finite(name, &e).map_err(|_| {
        CoreError::parameter(
            name,
            norm,
            "its exponential overflows double precision (one-norm shown)",
        )
    })?;
    Ok(e)
}

/// The one-norm of the argument `a` of [`expm`], checked square, finite and not overflowing.
fn expm_norm(name: &str, a: &DMatrix<f64>) -> Result<f64> {
    if a.ncols() != a.nrows() {
        return Err(CoreError::shape(name, a.nrows(), a.ncols(), "square"));
    }
    check_finite(name, a)?;
    if a.nrows() == 0 {
        return Ok(0.0);
    }
    let norm = norm1(a);
    if !norm.is_finite() {
        // Finite entries whose column sum overflows: so would the exponential.
        return Err(CoreError::parameter(
            name,
            norm,
            "its one-norm overflows double precision, and so would its exponential",
        ));
    }
    Ok(norm)
}

/// Odd part `U` and even part `V` of the degree-13 Padé approximant of `a * scale`.
fn pade13(
    a: &DMatrix<f64>,
    a2: &DMatrix<f64>,
    ident: &DMatrix<f64>,
    scale: f64,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let a1 = a * scale;
    let a2 = a2 * (scale * scale);
    let a4 = &a2 * &a2;
    let a6 = &a4 * &a2;
    let b = &PADE13;
    let u_inner = &a6 * (&a6 * b[13] + &a4 * b[11] + &a2 * b[9])
        + &a6 * b[7]
        + &a4 * b[5]
        + &a2 * b[3]
        + ident * b[1];
    let u = &a1 * u_inner;
    let v = &a6 * (&a6 * b[12] + &a4 * b[10] + &a2 * b[8])
        + &a6 * b[6]
        + &a4 * b[4]
        + &a2 * b[2]
        + ident * b[0];
    (u, v)
}

/// Odd part `U` and even part `V` of a Padé approximant of degree <= 9.
fn pade_low(
    a: &DMatrix<f64>,
    a2: &DMatrix<f64>,
    ident: &DMatrix<f64>,
    b: &[f64],
) -> (DMatrix<f64>, DMatrix<f64>) {
    let mut power = ident.clone();
    let mut u_inner = ident * b[1];
    let mut v = ident * b[0];
    for k in 1..b.len() / 2 {
        power = &power * a2;
        u_inner += &power * b[2 * k + 1];
        v += &power * b[2 * k];
    }
    (a * u_inner, v)
}

/// Solves `(V - U) X = V + U` for the Padé approximant `X`.
fn pade_solve(name: &str, u: &DMatrix<f64>, v: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let p = v + u;
    let q = v - u;
    q.lu().solve(&p).ok_or_else(|| CoreError::Singular {
        what: format!("the Pade denominator of expm({name})"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Taylor series of e^A summed to convergence with scaling and squaring in
    /// compensated form: an independent, slow reference.
    fn expm_series(a: &DMatrix<f64>) -> DMatrix<f64> {
        let n = a.nrows();
        let s = (norm1(a).max(1.0)).log2().ceil() as i32 + 4;
        let scaled = a * 2f64.powi(-s);
        let mut term = DMatrix::<f64>::identity(n, n);
        let mut sum = term.clone();
        for k in 1..40 {
            term = &term * &scaled / k as f64;
            sum += &term;
        }
        for _ in 0..s {
            sum = &sum * &sum;
        }
        sum
    }

    fn rel_err(x: &DMatrix<f64>, y: &DMatrix<f64>) -> f64 {
        (x - y).norm() / y.norm()
    }

    #[test]
    fn scalar_matches_exp_at_every_pade_degree() {
        for &x in &[0.0, 1e-3, -0.2, 0.9, -2.0, 5.0, -40.0, 300.0] {
            let e = expm("a", &DMatrix::from_element(1, 1, x)).unwrap();
            let want = f64::exp(x);
            assert!(
                ((e[(0, 0)] - want) / want).abs() < 1e-13,
                "x = {x}: {} vs {want}",
                e[(0, 0)]
            );
        }
    }

    #[test]
    fn rotation_generator_gives_cos_sin() {
        let w = 7.3;
        let a = DMatrix::from_row_slice(2, 2, &[0.0, w, -w, 0.0]);
        let e = expm("a", &a).unwrap();
        let want = DMatrix::from_row_slice(2, 2, &[w.cos(), w.sin(), -w.sin(), w.cos()]);
        assert!(rel_err(&e, &want) < 1e-13);
    }

    #[test]
    fn nilpotent_is_exact_polynomial() {
        let a = DMatrix::from_row_slice(3, 3, &[0.0, 2.0, 3.0, 0.0, 0.0, 5.0, 0.0, 0.0, 0.0]);
        let e = expm("a", &a).unwrap();
        // e^A = I + A + A^2/2 for A^3 = 0.
        let want = DMatrix::identity(3, 3) + &a + &a * &a / 2.0;
        assert!(rel_err(&e, &want) < 1e-15);
    }

    #[test]
    fn matches_series_on_assorted_matrices() {
        let cases = [
            DMatrix::from_row_slice(3, 3, &[-1.0, 2.0, 0.5, 0.3, -4.0, 1.0, 0.0, 0.7, -0.2]),
            DMatrix::from_row_slice(2, 2, &[-30.0, 100.0, -5.0, -2.0]),
            DMatrix::from_fn(6, 6, |i, j| ((i * 7 + j * 3) % 5) as f64 * 0.4 - 1.0),
        ];
        for a in &cases {
            let e = expm("a", a).unwrap();
            assert!(rel_err(&e, &expm_series(a)) < 1e-12);
        }
    }

    #[test]
    fn rejects_bad_input() {
        assert!(matches!(
            expm("m", &DMatrix::zeros(2, 3)),
            Err(CoreError::Shape { .. })
        ));
        let mut a = DMatrix::zeros(2, 2);
        a[(1, 0)] = f64::NAN;
        assert!(matches!(
            expm("m", &a),
            Err(CoreError::NonFinite { row: 1, col: 0, .. })
        ));
        let big = DMatrix::from_element(1, 1, 1e6);
        assert!(matches!(expm("m", &big), Err(CoreError::Parameter { .. })));
        // Finite entries, overflowing column sum: an error, not 2^31 squarings.
        let sum_overflows = DMatrix::from_row_slice(2, 2, &[1e308, 0.0, 1e308, 0.0]);
        assert!(matches!(
            expm("m", &sum_overflows),
            Err(CoreError::Parameter { .. })
        ));
    }
}
