//! Seeded percentile-bootstrap confidence interval of a mean.
//!
//! The push benchmark reports means over a modest number of episodes; the
//! interval tells whether two policies actually differ. A fixed seed makes
//! the interval reproducible run to run.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// A sample mean with a bootstrap confidence interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeanInterval {
    /// Mean of the original sample.
    pub mean: f64,
    /// Lower percentile bound.
    pub lo: f64,
    /// Upper percentile bound.
    pub hi: f64,
}

/// Linear-interpolation quantile of an ascending-sorted, non-empty slice
/// (the common "type 7" definition), q in [0, 1].
pub(crate) fn quantile_sorted(sorted: &[f64], q: f64) -> f64 {
    let pos = q * (sorted.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    let frac = pos - lo as f64;
    sorted[lo] + (sorted[hi] - sorted[lo]) * frac
}

/// A labelled mean with its interval: a bar of a chart, or a point on an axis.
#[derive(Clone, Debug, PartialEq)]
pub struct Estimate {
    /// Label (bar name, or x tick).
    pub label: String,
    /// Mean.
    pub mean: f64,
    /// Interval low end.
    pub lo: f64,
    /// Interval high end.
    pub hi: f64,
}

/// Percentile-bootstrap interval of the mean at the given `confidence`
/// (e.g. 0.95), from `n_resamples` resamples with replacement drawn from a
/// ChaCha8 RNG seeded with `seed`.
///
/// Bounds are the (1−c)/2 and (1+c)/2 quantiles (linear interpolation) of the
/// resampled means. Returns `None` when `values` is empty, `n_resamples` is 0,
/// `confidence` is outside (0, 1), or any value is non-finite (a NaN would
/// make every resampled mean NaN).
pub fn bootstrap_mean_interval(values: &[f64], n_resamples: usize, confidence: f64, seed: u64) -> Option<MeanInterval> {
    if values.is_empty()
        || n_resamples == 0
        || !(confidence > 0.0 && confidence < 1.0)
        || !values.iter().all(|v| v.is_finite())
    {
        return None;
    }
    let n = values.len();
    let mean = values.iter().sum::<f64>() / n as f64;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut means: Vec<f64> = (0..n_resamples)
        .map(|_| {
            let s: f64 = (0..n).map(|_| values[rng.random_range(0..n)]).sum();
            s / n as f64
        })
        .collect();
    means.sort_by(f64::total_cmp);
    let alpha = (1.0 - confidence) / 2.0;
    Some(MeanInterval { mean, lo: quantile_sorted(&means, alpha), hi: quantile_sorted(&means, 1.0 - alpha) })
}

/// 95 % percentile-bootstrap interval of the mean; see [`bootstrap_mean_interval`].
pub fn bootstrap_mean_ci95(values: &[f64], n_resamples: usize, seed: u64) -> Option<MeanInterval> {
    bootstrap_mean_interval(values, n_resamples, 0.95, seed)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(seed: u64, n: usize) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n).map(|_| rng.random::<f64>()).collect()
    }

    #[test]
    fn interval_contains_mean_and_is_deterministic() {
        for seed in 0..20 {
            let v = sample(seed, 50);
            let a = bootstrap_mean_ci95(&v, 2000, 123).unwrap();
            assert!(a.lo < a.mean && a.mean < a.hi, "{a:?}");
            // Standard error of a U(0,1) mean over 50 draws is ≈ 0.041, so
            // the 95 % width should be near 4·0.041 ≈ 0.16.
            let w = a.hi - a.lo;
            assert!(w > 0.08 && w < 0.25, "width {w}");
            assert_eq!(bootstrap_mean_ci95(&v, 2000, 123), Some(a));
            // A different seed gives a different (but similar) interval.
            assert_ne!(bootstrap_mean_ci95(&v, 2000, 124), Some(a));
        }
    }

    #[test]
    fn degenerate_inputs() {
        let c = bootstrap_mean_ci95(&[2.5; 7], 100, 1).unwrap();
        assert_eq!((c.mean, c.lo, c.hi), (2.5, 2.5, 2.5));
        assert_eq!(bootstrap_mean_ci95(&[], 100, 1), None);
        assert_eq!(bootstrap_mean_ci95(&[1.0], 0, 1), None);
        assert_eq!(bootstrap_mean_ci95(&[1.0, f64::NAN], 10, 1), None);
        assert_eq!(bootstrap_mean_interval(&[1.0], 10, 1.0, 1), None);
    }

    #[test]
    fn quantile_interpolates() {
        let s = [0.0, 1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile_sorted(&s, 0.0), 0.0);
        assert_eq!(quantile_sorted(&s, 1.0), 4.0);
        assert_eq!(quantile_sorted(&s, 0.625), 2.5);
    }
}
