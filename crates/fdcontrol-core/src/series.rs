//! Row-major, sample-major time series: length checks and per-sample finiteness checks.
//!
//! A series of `N` samples of `width` channels is a slice of length `N * width`; sample `k`
//! occupies `[k * width, (k + 1) * width)`.

use crate::error::{CoreError, Result};

/// Checks that the vector `name` has exactly `len` entries; `meaning` names the dimension.
/// (Inlined into the per-sample loops; the error is built out of line.)
#[inline]
pub(crate) fn check_len(name: &str, found: usize, len: usize, meaning: &str) -> Result<()> {
    if found == len {
        Ok(())
    } else {
        Err(length_error(name, found, len, meaning))
    }
}

#[cold]
#[inline(never)]
fn length_error(name: &str, found: usize, len: usize, meaning: &str) -> CoreError {
    CoreError::length(name, found, format!("{len} ({meaning})"))
}

/// Checks that the series `name` holds `n_samples` samples of `width` channels.
pub(crate) fn check_series(
    name: &str,
    found: usize,
    n_samples: usize,
    width: usize,
    width_name: &str,
) -> Result<()> {
    match n_samples.checked_mul(width) {
        Some(len) if len == found => Ok(()),
        Some(len) => Err(CoreError::length(
            name,
            found,
            format!("{len} (N*{width_name} with N = {n_samples}, {width_name} = {width})"),
        )),
        None => Err(CoreError::length(
            name,
            found,
            format!("N*{width_name} with N = {n_samples}, {width_name} = {width} (overflows)"),
        )),
    }
}

/// Number of samples in the series `name` of `width >= 1` channels; errors when the length is
/// not a multiple of `width`.
pub(crate) fn sample_count(
    name: &str,
    found: usize,
    width: usize,
    width_name: &str,
) -> Result<usize> {
    if width > 0 && found.is_multiple_of(width) {
        Ok(found / width)
    } else {
        Err(CoreError::length(
            name,
            found,
            format!("a multiple of {width_name} = {width}"),
        ))
    }
}

/// Checks that every value of one sample is finite; a failure reports `row` as the sample
/// index and the channel as the column.
#[inline]
pub(crate) fn check_sample(name: &str, row: usize, sample: &[f64]) -> Result<()> {
    if sample.iter().all(|v| v.is_finite()) {
        return Ok(());
    }
    non_finite(name, row, sample)
}

#[cold]
#[inline(never)]
fn non_finite(name: &str, row: usize, sample: &[f64]) -> Result<()> {
    match sample.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(col) => Err(CoreError::NonFinite {
            name: name.to_owned(),
            row,
            col,
            value: sample[col],
        }),
    }
}

/// Sample `k` of a series of `width` channels (empty when `width` is zero).
///
/// Callers have checked the series length, so the range is in bounds.
pub(crate) fn row(series: &[f64], k: usize, width: usize) -> &[f64] {
    &series[k * width..(k + 1) * width]
}

/// Mutable sample `k` of a series of `width` channels.
pub(crate) fn row_mut(series: &mut [f64], k: usize, width: usize) -> &mut [f64] {
    &mut series[k * width..(k + 1) * width]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lengths_and_rows() {
        assert!(check_len("y", 4, 4, "ny").is_ok());
        assert_eq!(
            check_len("y", 3, 4, "ny").unwrap_err().to_string(),
            "`y` has length 3, expected 4 (ny)"
        );
        assert!(check_series("u", 20, 10, 2, "nu").is_ok());
        assert_eq!(
            check_series("u", 19, 10, 2, "nu").unwrap_err().to_string(),
            "`u` has length 19, expected 20 (N*nu with N = 10, nu = 2)"
        );
        assert!(check_series("u", 0, usize::MAX, 2, "nu").is_err());
        assert_eq!(sample_count("y", 12, 4, "ny").unwrap(), 3);
        assert!(sample_count("y", 13, 4, "ny").is_err());
        assert!(sample_count("y", 0, 0, "ny").is_err());
        let s = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        assert_eq!(row(&s, 1, 2), &[3.0, 4.0]);
        assert!(row(&s, 3, 0).is_empty());
        assert!(check_sample("y", 7, &[0.0, 1.0]).is_ok());
        assert!(matches!(
            check_sample("y", 7, &[0.0, f64::NAN]),
            Err(CoreError::NonFinite { row: 7, col: 1, ref name, .. }) if name == "y"
        ));
    }
}
