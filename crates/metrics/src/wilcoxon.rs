//! Wilcoxon signed-rank test on paired scores, as `scipy.stats.wilcoxon(x, y)` with its defaults.
//!
//! Defaults reproduced (scipy 1.17.1, `scipy/stats/_wilcoxon.py`): `zero_method="wilcox"` (zero differences
//! are dropped from the ranking), `correction=False`, `alternative="two-sided"`, `method="auto"`. With
//! `d = x − y` and `n = len(d)` *including* zeros, `"auto"` picks:
//! - `n > 50`: normal approximation (`Asymptotic`), with the tie correction of the variance;
//! - `n ≤ 50`, no ties among `|d|` and no zeros: the exact null distribution (`Exact`);
//! - `n ≤ 13` with ties or zeros: a permutation test over all `2^n` sign flips, which scipy enumerates
//!   exactly since `2^13 < 9999` resamples (`Permutation`);
//! - otherwise (14 ≤ n ≤ 50 with ties or zeros): the normal approximation.
//!
//! The statistic is `min(R+, R−)`. The exact and permutation p-values are counts over `2^n`, computed here in
//! integers: scipy's floating sums of those dyadic fractions are exact too, so both agree bit for bit. The
//! asymptotic p-value is `2·ndtr(−|z|)` with scipy's own `ndtr` (see [`crate::normal_cdf`]).
//!
//! Degenerate cases follow scipy: no pairs gives NaN; all differences zero gives p = 1 for `n ≤ 13`
//! (permutation) and NaN otherwise (`z = 0/0`).

use serde::{Deserialize, Serialize};

use crate::error::{MetricsError, Result};
use crate::special::normal_cdf;
use crate::stats::check_finite;

/// How the p-value was obtained (scipy's `method="auto"` choice).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WilcoxonMethod {
    /// Exact null distribution of `R+` (no ties, no zeros, n ≤ 50).
    Exact,
    /// Exhaustive sign-flip permutation test (ties or zeros, n ≤ 13).
    Permutation,
    /// Normal approximation with tie correction, no continuity correction.
    Asymptotic,
}

/// Result of [`wilcoxon`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Wilcoxon {
    /// `min(R+, R−)`, scipy's `statistic` for the two-sided test.
    pub statistic: f64,
    /// Two-sided p-value; NaN when undefined (no pairs, or all differences zero with n > 13).
    pub p_value: f64,
    /// Number of pairs, zeros included (scipy's `len(d)`).
    pub n: usize,
    /// Number of non-zero differences, those that were ranked.
    pub n_nonzero: usize,
    /// Which null distribution gave `p_value` (reported as `Asymptotic` when there are no pairs).
    pub method: WilcoxonMethod,
    /// `−|z|` of the normal approximation (scipy's `zstatistic`), for the asymptotic method only.
    pub z: Option<f64>,
}

/// Two-sided Wilcoxon signed-rank test of paired scores `x[i]` vs `y[i]`.
pub fn wilcoxon(x: &[f64], y: &[f64]) -> Result<Wilcoxon> {
    if x.len() != y.len() {
        return Err(MetricsError::LengthMismatch {
            what: "wilcoxon pairs".into(),
            left: x.len(),
            right: y.len(),
        });
    }
    let d: Vec<f64> = x.iter().zip(y).map(|(a, b)| a - b).collect();
    wilcoxon_differences(&d)
}

/// The test on differences `d = x − y` directly.
pub fn wilcoxon_differences(d: &[f64]) -> Result<Wilcoxon> {
    check_finite(d, "wilcoxon differences")?;
    let n = d.len();
    if n == 0 {
        return Ok(Wilcoxon {
            statistic: f64::NAN,
            p_value: f64::NAN,
            n: 0,
            n_nonzero: 0,
            method: WilcoxonMethod::Asymptotic,
            z: None,
        });
    }

    // Rank |d| of the non-zero differences (average ranks for ties), in doubled integer units so that
    // half-integer ranks stay exact.
    let mut nonzero: Vec<(f64, bool)> = d
        .iter()
        .filter(|&&v| v != 0.0)
        .map(|&v| (v.abs(), v > 0.0))
        .collect();
    nonzero.sort_by(|a, b| a.0.total_cmp(&b.0));
    let count = nonzero.len();
    let n_zero = n - count;
    let mut doubled_ranks = Vec::with_capacity(count);
    let mut tie_sizes = Vec::new();
    let mut i = 0;
    while i < count {
        let mut j = i + 1;
        while j < count && nonzero[j].0 == nonzero[i].0 {
            j += 1;
        }
        let t = j - i;
        // ranks i+1 ..= j, average (i + 1 + j) / 2, doubled: i + 1 + j
        let doubled = (i + 1 + j) as u64;
        doubled_ranks.extend(std::iter::repeat_n(doubled, t));
        tie_sizes.push(t);
        i = j;
    }
    let has_ties = tie_sizes.iter().any(|&t| t > 1);
    let (mut plus2, mut minus2) = (0u64, 0u64);
    for (&(_, positive), &r2) in nonzero.iter().zip(&doubled_ranks) {
        if positive {
            plus2 += r2;
        } else {
            minus2 += r2;
        }
    }
    let r_plus = plus2 as f64 / 2.0;
    let r_minus = minus2 as f64 / 2.0;
    let statistic = r_plus.min(r_minus);

    let method = if n > 50 {
        WilcoxonMethod::Asymptotic
    } else if !(has_ties || n_zero > 0) {
        WilcoxonMethod::Exact
    } else if n <= 13 {
        WilcoxonMethod::Permutation
    } else {
        WilcoxonMethod::Asymptotic
    };

    let (p_value, z) = match method {
        WilcoxonMethod::Exact | WilcoxonMethod::Permutation => {
            // Number of sign assignments of the non-zero differences giving each doubled R+.
            // Zeros multiply every count by the same 2^n_zero and cancel in the ratio.
            let total2: u64 = doubled_ranks.iter().sum();
            let mut ways = vec![0u64; total2 as usize + 1];
            ways[0] = 1;
            let mut reach = 0usize;
            for &r2 in &doubled_ranks {
                let r2 = r2 as usize;
                for s in (0..=reach).rev() {
                    let w = ways[s];
                    if w != 0 {
                        ways[s + r2] += w;
                    }
                }
                reach += r2;
            }
            let obs = plus2 as usize;
            let at_most: u64 = ways[..=obs].iter().sum();
            let at_least: u64 = ways[obs..].iter().sum();
            let outcomes = (1u64 << count) as f64; // count <= 50
            let p = (2 * at_most.min(at_least)) as f64 / outcomes;
            (p.min(1.0), None)
        }
        WilcoxonMethod::Asymptotic => {
            let c = count as f64;
            let mean = c * (c + 1.0) * 0.25;
            let var24 = c * (c + 1.0) * (2.0 * c + 1.0);
            let tie_correct: f64 = tie_sizes
                .iter()
                .map(|&t| {
                    let t = t as f64;
                    t * t * t - t
                })
                .sum();
            let se = ((var24 - tie_correct / 2.0) / 24.0).sqrt();
            let z = (r_plus - mean) / se;
            let p = 2.0 * normal_cdf(-z.abs());
            (p, Some(-z.abs()))
        }
    };

    Ok(Wilcoxon {
        statistic,
        p_value,
        n,
        n_nonzero: count,
        method,
        z,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may panic
mod tests {
    use super::*;

    #[test]
    fn exact_by_hand() {
        // d = 1, 2, 3 (all positive): R- = 0, P(R+ = 6) = 1/8, two-sided 2/8.
        let w = wilcoxon_differences(&[1.0, 2.0, 3.0]).unwrap();
        assert_eq!(w.method, WilcoxonMethod::Exact);
        assert_eq!(w.statistic, 0.0);
        assert_eq!(w.p_value, 0.25);
    }

    #[test]
    fn degenerate() {
        assert!(wilcoxon_differences(&[]).unwrap().p_value.is_nan());
        assert_eq!(wilcoxon_differences(&[0.0; 5]).unwrap().p_value, 1.0);
        assert!(wilcoxon_differences(&[0.0; 20]).unwrap().p_value.is_nan());
        assert!(wilcoxon(&[1.0], &[1.0, 2.0]).is_err());
        assert!(wilcoxon_differences(&[f64::NAN]).is_err());
    }
}
