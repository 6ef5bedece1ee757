//! numpy-compatible descriptive statistics, bit for bit (numpy 2.x, float64).
//!
//! - [`sum`] is numpy's pairwise summation (`np.add.reduce` on a contiguous float64 array: blocks of 8
//!   partial sums, halving above 128 elements), so [`mean`] and [`std`] round exactly as `np.mean` and
//!   `np.std` do. They depend on the order of the values, as numpy's do.
//! - [`quantile`] is `np.quantile(x, q)` with the default `method="linear"`: virtual index `(n − 1)·q`,
//!   interpolated with numpy's `_lerp` (`a + (b − a)·t`, or `b − (b − a)·(1 − t)` when `t ≥ 0.5`).
//! - [`median`] is `np.median` (mean of the two middle values for even `n`), which can differ from
//!   `np.quantile(x, 0.5)` in the last bit.
//! - [`std`] uses **ddof = 0** (numpy's default, the population standard deviation); [`std_ddof`] takes any.
//!
//! Empty input: `sum` is 0, `mean`/`std` are NaN (numpy warns and returns NaN); `quantile`/`median` return
//! [`MetricsError::Empty`]. A NaN among the values makes `quantile`/`median` NaN, as in numpy.

use serde::{Deserialize, Serialize};

use crate::error::{MetricsError, Result};

/// numpy's pairwise summation of float64 (`np.sum`).
pub fn sum(xs: &[f64]) -> f64 {
    // The reduction starts from the identity 0.0 and adds the pairwise sum of the whole array.
    0.0 + pairwise_sum(xs)
}

fn pairwise_sum(a: &[f64]) -> f64 {
    const BLOCK: usize = 128;
    let n = a.len();
    if n < 8 {
        let mut res = 0.0;
        for &x in a {
            res += x;
        }
        res
    } else if n <= BLOCK {
        let mut r = [0.0f64; 8];
        r.copy_from_slice(&a[..8]);
        let whole = n - n % 8;
        let mut i = 8;
        while i < whole {
            for (j, rj) in r.iter_mut().enumerate() {
                *rj += a[i + j];
            }
            i += 8;
        }
        let mut res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for &x in &a[whole..] {
            res += x;
        }
        res
    } else {
        let mut n2 = n / 2;
        n2 -= n2 % 8;
        pairwise_sum(&a[..n2]) + pairwise_sum(&a[n2..])
    }
}

/// `np.mean`: pairwise sum divided by `n`; NaN when empty.
pub fn mean(xs: &[f64]) -> f64 {
    sum(xs) / xs.len() as f64
}

/// `np.var(x, ddof=ddof)`: `sum((x − mean)²) / (n − ddof)`; NaN when `n ≤ ddof`.
pub fn var_ddof(xs: &[f64], ddof: usize) -> f64 {
    let m = mean(xs);
    let dev2: Vec<f64> = xs
        .iter()
        .map(|&x| {
            let d = x - m;
            d * d
        })
        .collect();
    let den = xs.len().saturating_sub(ddof);
    sum(&dev2) / den as f64
}

/// `np.std(x, ddof=ddof)`.
pub fn std_ddof(xs: &[f64], ddof: usize) -> f64 {
    var_ddof(xs, ddof).sqrt()
}

/// `np.std(x)`: population standard deviation, **ddof = 0**.
pub fn std(xs: &[f64]) -> f64 {
    std_ddof(xs, 0)
}

/// `np.quantile(x, q)` (method `"linear"`).
pub fn quantile(xs: &[f64], q: f64) -> Result<f64> {
    let sorted = sorted_copy(xs, "quantile")?;
    quantile_sorted(&sorted, q)
}

/// `np.median(x)`.
pub fn median(xs: &[f64]) -> Result<f64> {
    let sorted = sorted_copy(xs, "median")?;
    Ok(median_sorted(&sorted))
}

fn sorted_copy(xs: &[f64], what: &str) -> Result<Vec<f64>> {
    if xs.is_empty() {
        return Err(MetricsError::Empty(what.into()));
    }
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    Ok(v)
}

/// `np.quantile` of ascending-sorted, non-empty values (NaNs sorted last, as `f64::total_cmp` puts them).
pub fn quantile_sorted(sorted: &[f64], q: f64) -> Result<f64> {
    if !(0.0..=1.0).contains(&q) {
        return Err(MetricsError::InvalidQuantile(q));
    }
    let n = sorted.len();
    let Some(&last) = sorted.last() else {
        return Err(MetricsError::Empty("quantile".into()));
    };
    if last.is_nan() || sorted[0].is_nan() {
        return Ok(f64::NAN);
    }
    let virtual_index = (n - 1) as f64 * q;
    if virtual_index >= (n - 1) as f64 {
        return Ok(last);
    }
    let prev = virtual_index.floor();
    let gamma = virtual_index - prev;
    let i = prev as usize;
    Ok(lerp(sorted[i], sorted[i + 1], gamma))
}

/// numpy's `_lerp`.
fn lerp(a: f64, b: f64, t: f64) -> f64 {
    let diff = b - a;
    if t >= 0.5 {
        b - diff * (1.0 - t)
    } else {
        a + diff * t
    }
}

/// `np.median` of ascending-sorted values; NaN when empty or when a NaN is present.
pub fn median_sorted(sorted: &[f64]) -> f64 {
    let n = sorted.len();
    if n == 0 || sorted[0].is_nan() || sorted[n - 1].is_nan() {
        return f64::NAN;
    }
    if n % 2 == 1 {
        sorted[n / 2]
    } else {
        // np.mean of the two middle values: (0 + a + b) / 2.
        (sorted[n / 2 - 1] + sorted[n / 2]) / 2.0
    }
}

/// The aggregate of one set of per-frame scores (SPEC §6): what a table cell and the JSON `S` hold.
///
/// Field order is the JSON key order of `kinseg eval`: `n, mean, std, median, q1, q3, iqr`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Number of values.
    pub n: usize,
    /// `np.mean`.
    pub mean: f64,
    /// `np.std` with ddof = 0.
    pub std: f64,
    /// `np.median`.
    pub median: f64,
    /// `np.quantile(x, 0.25)`.
    pub q1: f64,
    /// `np.quantile(x, 0.75)`.
    pub q3: f64,
    /// `q3 − q1`.
    pub iqr: f64,
}

impl Summary {
    /// Summarises finite values; errors on an empty set or a NaN/infinite value.
    pub fn of(xs: &[f64]) -> Result<Self> {
        if xs.is_empty() {
            return Err(MetricsError::Empty("summary".into()));
        }
        check_finite(xs, "summary")?;
        let mut sorted = xs.to_vec();
        sorted.sort_by(f64::total_cmp);
        let q1 = quantile_sorted(&sorted, 0.25)?;
        let q3 = quantile_sorted(&sorted, 0.75)?;
        Ok(Self {
            n: xs.len(),
            mean: mean(xs),
            std: std(xs),
            median: median_sorted(&sorted),
            q1,
            q3,
            iqr: q3 - q1,
        })
    }
}

pub(crate) fn check_finite(xs: &[f64], what: &str) -> Result<()> {
    match xs.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(MetricsError::NonFinite {
            what: what.into(),
            index,
            value: xs[index],
        }),
        None => Ok(()),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may panic
mod tests {
    use super::*;

    #[test]
    fn small_cases_by_hand() {
        let x = [3.0, 1.0, 4.0, 1.0, 5.0];
        assert_eq!(sum(&x), 14.0);
        assert_eq!(mean(&x), 2.8);
        assert_eq!(median(&x).unwrap(), 3.0);
        // sorted 1 1 3 4 5: q1 at index 1 -> 1, q3 at index 3 -> 4
        assert_eq!(quantile(&x, 0.25).unwrap(), 1.0);
        assert_eq!(quantile(&x, 0.75).unwrap(), 4.0);
        assert_eq!(quantile(&x, 0.1).unwrap(), 1.0);
        assert_eq!(quantile(&[1.0, 2.0], 0.5).unwrap(), 1.5);
        assert_eq!(median(&[1.0, 2.0, 3.0, 10.0]).unwrap(), 2.5);
        assert_eq!(std(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]), 2.0);
        assert!(mean(&[]).is_nan());
        assert!(median(&[]).is_err());
        assert!(quantile(&x, 1.5).is_err());
        assert!(quantile(&[1.0, f64::NAN], 0.5).unwrap().is_nan());
        let s = Summary::of(&[0.5]).unwrap();
        assert_eq!(
            (s.n, s.mean, s.std, s.median, s.iqr),
            (1, 0.5, 0.0, 0.5, 0.0)
        );
        assert!(Summary::of(&[0.5, f64::INFINITY]).is_err());
    }
}
