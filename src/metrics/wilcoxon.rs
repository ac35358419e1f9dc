//! Wilcoxon signed-rank test of paired differences, two-sided, following the defaults of
//! `scipy.stats.wilcoxon` (scipy 1.17: `zero_method="wilcox"`, `correction=False`,
//! `method="auto"`).
//!
//! Rules, in the order scipy applies them (N = number of differences *including* zeros,
//! m = number of non-zero differences):
//! 1. Zero differences (exactly `0.0`) are dropped before ranking (Wilcoxon's zero method).
//! 2. The non-zero |d| are ranked 1..m, tied |d| (exactly equal) getting the average of their
//!    ranks; R⁺ is the sum of the ranks of the positive differences, R⁻ of the negative ones.
//! 3. The null distribution of R⁺ is chosen as scipy's `method="auto"` does:
//!    - N > 50: normal approximation;
//!    - else, no zeros and no ties: exact distribution of R⁺ (all 2^m sign patterns of the ranks
//!      1..m, equally likely), p = min(1, 2·min(P(R⁺ ≥ r), P(R⁺ ≤ r)));
//!    - else N ≤ 13: exact sign-flip permutation distribution of R⁺ over the observed (average)
//!      ranks, p = min(1, 2·min(#{R⁺* ≤ r}, #{R⁺* ≥ r}) / 2^m) (scipy runs `permutation_test`,
//!      which is exhaustive for 2^13 < 9999 resamples, with the same comparison tolerance);
//!    - else: normal approximation.
//! 4. Normal approximation: z = (R⁺ − m(m+1)/4) / σ with
//!    σ² = (m(m+1)(2m+1) − Σ(t³ − t)/2) / 24 over the tie groups of sizes t (tie correction), no
//!    continuity correction, p = 2·Φ(−|z|).
//!
//! Precision: R⁺, R⁻ and z agree with scipy to the last bit on the same input; the exact and
//! permutation p to ~1e-15. The normal p goes through statrs 0.19.1's `erfc`, which is off by up
//! to ~1e-10 relative (10-digit interval constants; statrs PR #412 fixes it upstream), so normal
//! p agree with scipy to ~1e-10 relative — far below anything a decision at α = 0.05 can feel.
//!
//! One divergence from scipy: when every difference is zero, scipy returns p = 1 (N ≤ 13) or
//! NaN (N > 13); here there is no test ([`wilcoxon_signed_rank`] returns `None`).

use statrs::distribution::{ContinuousCDF, Normal};

/// Largest sample (N, zeros included) for which scipy's `method="auto"` may use an exact null
/// distribution.
pub const EXACT_MAX_N: usize = 50;

/// Largest sample (N, zeros included) for which scipy's `method="auto"` runs an exhaustive
/// permutation test when there are zeros or ties.
pub const PERMUTATION_MAX_N: usize = 13;

/// Which null distribution gave the p-value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WilcoxonMethod {
    /// Exact distribution of R⁺ for ranks 1..m (no zeros, no ties, N ≤ 50).
    Exact,
    /// Exhaustive sign-flip permutation of the observed average ranks (zeros or ties, N ≤ 13).
    Permutation,
    /// Normal approximation with tie correction, no continuity correction.
    Normal,
}

/// Result of a two-sided Wilcoxon signed-rank test.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WilcoxonTest {
    /// Differences that entered the ranks (non-zero), m.
    pub nonzero: usize,
    /// Differences dropped because they were exactly zero.
    pub zeros: usize,
    /// Sum of the ranks of the positive differences.
    pub r_plus: f64,
    /// Sum of the ranks of the negative differences.
    pub r_minus: f64,
    /// min(R⁺, R⁻): the statistic scipy reports for a two-sided test.
    pub statistic: f64,
    /// Standardised R⁺ (before taking |z|), for the normal approximation only.
    pub z: Option<f64>,
    /// Two-sided p-value.
    pub p_value: f64,
    /// Null distribution used.
    pub method: WilcoxonMethod,
}

/// Two-sided Wilcoxon signed-rank test of the differences `deltas` (e.g. a − b per query); the
/// rules are in the module docs.
///
/// Returns `None` when `deltas` is empty, holds a non-finite value, or is all zeros.
pub fn wilcoxon_signed_rank(deltas: &[f64]) -> Option<WilcoxonTest> {
    if deltas.is_empty() || !deltas.iter().all(|d| d.is_finite()) {
        return None;
    }
    let total = deltas.len();
    let mut nonzero: Vec<f64> = deltas.iter().copied().filter(|&d| d != 0.0).collect();
    let zeros = total - nonzero.len();
    let m = nonzero.len();
    if m == 0 {
        return None;
    }
    nonzero.sort_by(|x, y| x.abs().total_cmp(&y.abs()));
    // Average ranks over groups of equal |d|; tie groups for the variance correction.
    let mut ranks = vec![0.0; m];
    let mut tie_sum = 0.0;
    let mut has_ties = false;
    let mut start = 0;
    while start < m {
        let mut end = start + 1;
        while end < m && nonzero[end].abs() == nonzero[start].abs() {
            end += 1;
        }
        let t = (end - start) as f64;
        // Ranks start..end (0-based) are (start+1)..=end; their average is (start+1+end)/2.
        let rank = (start + 1 + end) as f64 / 2.0;
        ranks[start..end].fill(rank);
        if end - start > 1 {
            has_ties = true;
            tie_sum += t * t * t - t;
        }
        start = end;
    }
    let r_plus: f64 = nonzero.iter().zip(&ranks).filter(|(d, _)| **d > 0.0).map(|(_, r)| r).sum();
    let r_minus: f64 = nonzero.iter().zip(&ranks).filter(|(d, _)| **d < 0.0).map(|(_, r)| r).sum();

    let method = if total > EXACT_MAX_N {
        WilcoxonMethod::Normal
    } else if zeros == 0 && !has_ties {
        WilcoxonMethod::Exact
    } else if total <= PERMUTATION_MAX_N {
        WilcoxonMethod::Permutation
    } else {
        WilcoxonMethod::Normal
    };
    let (p_value, z) = match method {
        WilcoxonMethod::Exact => (exact_p(m, r_plus), None),
        WilcoxonMethod::Permutation => (permutation_p(&ranks, r_plus), None),
        WilcoxonMethod::Normal => {
            let n = m as f64;
            let mean = n * (n + 1.0) * 0.25;
            let sd = ((n * (n + 1.0) * (2.0 * n + 1.0) - tie_sum / 2.0) / 24.0).sqrt();
            let z = (r_plus - mean) / sd;
            (2.0 * Normal::standard().cdf(-z.abs()), Some(z))
        }
    };
    Some(WilcoxonTest { nonzero: m, zeros, r_plus, r_minus, statistic: r_plus.min(r_minus), z, p_value, method })
}

/// Two-sided p of an integral R⁺ = `r_plus` under the exact null of ranks 1..m: the number of
/// subsets of {1..m} with each rank sum, by dynamic programming (≤ 2^50 fits a u64).
fn exact_p(m: usize, r_plus: f64) -> f64 {
    let max_sum = m * (m + 1) / 2;
    let mut counts = vec![0u64; max_sum + 1];
    counts[0] = 1;
    for rank in 1..=m {
        let reach = rank * (rank + 1) / 2;
        for s in (rank..=reach).rev() {
            counts[s] += counts[s - rank];
        }
    }
    let total = (1u64 << m) as f64;
    // r_plus is an integer here (no ties); scipy rounds down for the upper tail, up for the lower.
    let upper_from = r_plus.floor() as usize;
    let lower_to = r_plus.ceil() as usize;
    let upper: u64 = counts[upper_from.min(max_sum + 1)..].iter().sum();
    let lower: u64 = counts[..=lower_to.min(max_sum)].iter().sum();
    (2.0 * upper.min(lower) as f64 / total).min(1.0)
}

/// Two-sided p of R⁺ over all 2^m sign flips of the ranks (m ≤ 13), counting null values within
/// scipy's `permutation_test` tolerance (100 ε relative) of the observed one as equal.
fn permutation_p(ranks: &[f64], r_plus: f64) -> f64 {
    let m = ranks.len();
    let gamma = (100.0 * f64::EPSILON * r_plus).abs();
    let (mut at_most, mut at_least) = (0u64, 0u64);
    for mask in 0u32..(1u32 << m) {
        let null: f64 = ranks.iter().enumerate().filter(|(i, _)| mask & (1 << i) != 0).map(|(_, r)| r).sum();
        if null <= r_plus + gamma {
            at_most += 1;
        }
        if null >= r_plus - gamma {
            at_least += 1;
        }
    }
    (2.0 * at_most.min(at_least) as f64 / (1u64 << m) as f64).min(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_null_is_symmetric_and_sums_to_one() {
        // m = 3: rank sums of the 8 subsets of {1,2,3} are 0,1,2,3,3,4,5,6.
        assert_eq!(exact_p(3, 0.0), 0.25);
        assert_eq!(exact_p(3, 6.0), 0.25);
        assert_eq!(exact_p(3, 3.0), 1.0);
        assert_eq!(exact_p(3, 1.0), 0.5);
    }

    #[test]
    fn permutation_matches_exact_without_ties() {
        let ranks: Vec<f64> = (1..=9).map(f64::from).collect();
        for r in 0..=45 {
            assert_eq!(permutation_p(&ranks, f64::from(r)), exact_p(9, f64::from(r)), "R+ = {r}");
        }
    }

    #[test]
    fn degenerate_inputs_have_no_test() {
        assert_eq!(wilcoxon_signed_rank(&[]), None);
        assert_eq!(wilcoxon_signed_rank(&[0.0, 0.0]), None);
        assert_eq!(wilcoxon_signed_rank(&[1.0, f64::NAN]), None);
        assert_eq!(wilcoxon_signed_rank(&[1.0, f64::INFINITY]), None);
    }

    #[test]
    fn ranks_average_ties_and_drop_zeros() {
        // |d| = 1, 2, 2, 3 → ranks 1, 2.5, 2.5, 4; the zero is dropped.
        let t = wilcoxon_signed_rank(&[0.0, -1.0, 2.0, -2.0, 3.0]).unwrap();
        assert_eq!((t.nonzero, t.zeros), (4, 1));
        assert_eq!((t.r_plus, t.r_minus, t.statistic), (6.5, 3.5, 3.5));
        assert_eq!(t.method, WilcoxonMethod::Permutation);
    }
}
