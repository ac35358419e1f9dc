//! Paired statistics (`metrics::paired`, `metrics::wilcoxon`): the Wilcoxon p against scipy, the
//! cluster bootstrap against an exhaustive numpy enumeration and against its defining properties,
//! win/tie/loss, the power formula, and the `pairs.csv` rows.
//!
//! Provenance of every expected value below: this Python script, run with scipy 1.17.1 and
//! numpy 2.4.6 (Python 3.11, a throwaway venv; the project's CI has no Python), printed them.
//!
//! ```python
//! import itertools, numpy as np, scipy
//! from scipy.stats import wilcoxon
//! print(scipy.__version__, np.__version__)  # 1.17.1 2.4.6
//! def w(a, b):
//!     r = wilcoxon(a, b)  # defaults: zero_method="wilcox", correction=False, method="auto"
//!     z = wilcoxon(a, b, method="asymptotic").zstatistic  # -|z|, shown only for this method
//!     print(repr(float(r.statistic)), repr(float(r.pvalue)), repr(float(z)))
//! w([0.61, 0.42, 0.88, 0.35, 0.97, 0.55, 0.73, 0.29, 0.66, 0.81],
//!   [0.48, 0.45, 0.52, 0.41, 0.62, 0.30, 0.69, 0.37, 0.25, 0.57])                      # small_exact
//! w([0.5, 0.25, 0.75, 0.5, 1.0, 0.0, 0.625, 0.375, 0.875, 0.5, 0.25, 0.75],
//!   [0.25, 0.25, 0.5, 0.75, 0.5, 0.0, 0.375, 0.5, 0.5, 0.25, 0.125, 0.25])            # small_ties_zeros
//! w([0.5, 0.25, 0.75, 0.5, 1.0, 0.0, 0.625, 0.375, 0.875, 0.5, 0.25, 0.75,
//!    0.125, 0.5, 0.75, 0.25, 0.0, 1.0, 0.5, 0.375, 0.625, 0.875, 0.25, 0.5],
//!   [0.25, 0.25, 0.5, 0.75, 0.5, 0.0, 0.375, 0.5, 0.5, 0.25, 0.125, 0.25,
//!    0.125, 0.25, 0.5, 0.5, 0.25, 0.5, 0.5, 0.125, 0.25, 0.5, 0.0, 0.375])             # ties_zeros_24
//! fa = lambda n, s: [((k * k * 7919 + 13) % 10007) / 10007 + s for k in range(n)]
//! fb = lambda n: [((k * 4099 + 71) % 10009) / 10009 for k in range(n)]
//! w(fa(50, 0.125), fb(50))                                                            # exact_50
//! w(fa(51, 0.0), fb(51))                                                              # normal_51
//! ga = lambda s: [((k * 37) % 21) / 20 + s for k in range(200)]
//! gb = [((k * 53 + 7) % 19) / 20 for k in range(200)]
//! w(ga(0.0), gb)                                                                      # n200
//! w(ga(0.25), gb)                                                                     # n200_shift
//! scenes = [[0.10, 0.30], [-0.20], [0.05, 0.15, 0.40], [0.00, -0.10], [0.50, 0.20, 0.10, 0.30]]
//! S = [sum(s) for s in scenes]; N = [len(s) for s in scenes]
//! m = np.array([sum(S[i] for i in t) / sum(N[i] for i in t) for t in itertools.product(range(5), repeat=5)])
//! print(repr(np.percentile(m, [2, 3, 97, 98])), repr(m.mean()), repr(m.std()))       # enumeration
//! ```
//!
//! Output:
//! ```text
//! 1.17.1 2.4.6
//! 8.0 0.048828125 -1.9876240466067396
//! 6.5 0.037109375 -2.1717682979790807
//! 29.0 0.0037744620449555737 -2.8964205490734827
//! 368.0 0.008587735636506721 -2.601558602772104
//! 651.0 0.9104415563099536 -0.11248160241432363
//! 7973.0 0.11820100497817612 -1.5623693425901595
//! 2907.5 5.979444105852012e-17 -8.365630238008293
//! array([-0.025, -0.0125, 0.24, 0.24285714]) 0.13880241086811365 0.06882404333209054
//! ```
//! (With `method="asymptotic"` scipy gives 0.04685328478814715, 0.029873144019229032 and
//! 0.009280120832210179 for small_exact, small_ties_zeros and exact_50: the tests below tell the
//! exact and permutation rules from the normal approximation.)

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sgdor::metrics::{
    Keyed, PairRow, PairedOptions, PairedSample, QueryValues, RankerQueries, WilcoxonMethod, bootstrap_mean_ci95,
    cluster_bootstrap_means, compare_paired, n_for_power, pair_by_query, pair_rows, separated_pairs,
    wilcoxon_signed_rank,
};

/// Δ = a − b, as scipy's `wilcoxon(a, b)` forms it.
fn deltas(a: &[f64], b: &[f64]) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x - y).collect()
}

fn close(got: f64, want: f64, rel: f64) -> bool {
    (got - want).abs() <= rel * want.abs()
}

/// Relative tolerance on p: 1e-12 for the exact and permutation nulls (counting; they agree with
/// scipy to the last bits), 1e-9 for the normal approximation, where z agrees with scipy's to the
/// last bit but statrs 0.19.1's erfc is off by up to ~1e-10 relative (its per-interval constants
/// are truncated to 10 digits; fixed upstream in statrs PR #412, not yet released).
fn p_tolerance(method: WilcoxonMethod) -> f64 {
    match method {
        WilcoxonMethod::Normal => 1e-9,
        WilcoxonMethod::Exact | WilcoxonMethod::Permutation => 1e-12,
    }
}

/// Checks statistic, p and the rule used; also that swapping a and b changes nothing (the test is
/// two-sided).
/// `z_asymptotic` is scipy's −|z| of the normal approximation; it is checked (relative 1e-13)
/// where the normal approximation is the rule.
fn check_wilcoxon(a: &[f64], b: &[f64], statistic: f64, p: f64, z_asymptotic: f64, method: WilcoxonMethod) {
    let t = wilcoxon_signed_rank(&deltas(a, b)).unwrap();
    assert_eq!(t.statistic, statistic, "{t:?}");
    assert_eq!(t.method, method);
    match t.z {
        Some(z) => assert!(close(-z.abs(), z_asymptotic, 1e-13), "z {z} want {z_asymptotic}"),
        None => assert_ne!(method, WilcoxonMethod::Normal),
    }
    let tol = p_tolerance(method);
    assert!(close(t.p_value, p, tol), "p {} want {p} ({t:?})", t.p_value);
    let swapped = wilcoxon_signed_rank(&deltas(b, a)).unwrap();
    assert!(close(swapped.p_value, p, tol), "swapped p {}", swapped.p_value);
    assert_eq!(swapped.statistic, statistic);
}

fn fa(n: u64, shift: f64) -> Vec<f64> {
    (0..n).map(|k| ((k * k * 7919 + 13) % 10007) as f64 / 10007.0 + shift).collect()
}

fn fb(n: u64) -> Vec<f64> {
    (0..n).map(|k| ((k * 4099 + 71) % 10009) as f64 / 10009.0).collect()
}

fn ga(shift: f64) -> Vec<f64> {
    (0..200u64).map(|k| ((k * 37) % 21) as f64 / 20.0 + shift).collect()
}

fn gb() -> Vec<f64> {
    (0..200u64).map(|k| ((k * 53 + 7) % 19) as f64 / 20.0).collect()
}

#[test]
fn wilcoxon_small_exact_matches_scipy() {
    let a = [0.61, 0.42, 0.88, 0.35, 0.97, 0.55, 0.73, 0.29, 0.66, 0.81];
    let b = [0.48, 0.45, 0.52, 0.41, 0.62, 0.30, 0.69, 0.37, 0.25, 0.57];
    check_wilcoxon(&a, &b, 8.0, 0.048828125, -1.9876240466067396, WilcoxonMethod::Exact);
}

#[test]
fn wilcoxon_small_with_ties_and_zeros_matches_scipy_permutation() {
    let a = [0.5, 0.25, 0.75, 0.5, 1.0, 0.0, 0.625, 0.375, 0.875, 0.5, 0.25, 0.75];
    let b = [0.25, 0.25, 0.5, 0.75, 0.5, 0.0, 0.375, 0.5, 0.5, 0.25, 0.125, 0.25];
    check_wilcoxon(&a, &b, 6.5, 0.037109375, -2.1717682979790807, WilcoxonMethod::Permutation);
    assert_eq!(wilcoxon_signed_rank(&deltas(&a, &b)).unwrap().zeros, 2);
}

#[test]
fn wilcoxon_ties_and_zeros_use_the_tie_corrected_normal_approximation() {
    let a = [
        0.5, 0.25, 0.75, 0.5, 1.0, 0.0, 0.625, 0.375, 0.875, 0.5, 0.25, 0.75, 0.125, 0.5, 0.75, 0.25, 0.0, 1.0, 0.5,
        0.375, 0.625, 0.875, 0.25, 0.5,
    ];
    let b = [
        0.25, 0.25, 0.5, 0.75, 0.5, 0.0, 0.375, 0.5, 0.5, 0.25, 0.125, 0.25, 0.125, 0.25, 0.5, 0.5, 0.25, 0.5, 0.5,
        0.125, 0.25, 0.5, 0.0, 0.375,
    ];
    check_wilcoxon(&a, &b, 29.0, 0.0037744620449555737, -2.8964205490734827, WilcoxonMethod::Normal);
    let t = wilcoxon_signed_rank(&deltas(&a, &b)).unwrap();
    assert_eq!((t.nonzero, t.zeros), (20, 4));
}

#[test]
fn wilcoxon_switches_from_exact_to_normal_above_50() {
    check_wilcoxon(&fa(50, 0.125), &fb(50), 368.0, 0.008587735636506721, -2.601558602772104, WilcoxonMethod::Exact);
    check_wilcoxon(&fa(51, 0.0), &fb(51), 651.0, 0.9104415563099536, -0.11248160241432363, WilcoxonMethod::Normal);
}

#[test]
fn wilcoxon_n200_matches_scipy_including_the_far_tail() {
    check_wilcoxon(&ga(0.0), &gb(), 7973.0, 0.11820100497817612, -1.5623693425901595, WilcoxonMethod::Normal);
    check_wilcoxon(&ga(0.25), &gb(), 2907.5, 5.979444105852012e-17, -8.365630238008293, WilcoxonMethod::Normal);
}

#[test]
fn compare_paired_reports_the_same_wilcoxon_p() {
    let (a, b) = (ga(0.0), gb());
    let samples: Vec<PairedSample> =
        (0..200).map(|k| PairedSample { scene: k / 10, a: a[k as usize], b: b[k as usize] }).collect();
    let c = compare_paired(&samples, &PairedOptions::default()).unwrap();
    assert!(close(c.wilcoxon.unwrap().p_value, 0.11820100497817612, 1e-9));
    assert_eq!((c.n, c.scenes), (200, 20));
}

/// The five scenes of the enumeration in the provenance script.
fn five_scenes() -> Vec<PairedSample> {
    let scenes: [&[f64]; 5] = [&[0.10, 0.30], &[-0.20], &[0.05, 0.15, 0.40], &[0.00, -0.10], &[0.50, 0.20, 0.10, 0.30]];
    scenes
        .iter()
        .enumerate()
        .flat_map(|(g, d)| d.iter().map(move |&d| PairedSample { scene: g as u32 * 7 + 3, a: d, b: 0.0 }))
        .collect()
}

#[test]
fn cluster_bootstrap_matches_the_exhaustive_numpy_enumeration() {
    // All 5^5 equally likely scene draws enumerated in numpy give the exact bootstrap distribution
    // of the pooled mean; 20 000 seeded resamples must land their 2.5 % / 97.5 % quantiles within
    // its 2–3 % and 97–98 % quantiles, and their mean within 4 standard errors of its mean.
    let samples = five_scenes();
    let resamples = 20_000;
    let options = PairedOptions::default().with_resamples(resamples);
    let c = compare_paired(&samples, &options).unwrap();
    let ci = c.ci.unwrap();
    // (1e-12 of slack: the atoms are sums in another order than numpy's.)
    assert!((-0.025 - 1e-12..=-0.0125 + 1e-12).contains(&ci.lo), "{ci:?}");
    assert!((0.24 - 1e-12..=0.24285714285714288 + 1e-12).contains(&ci.hi), "{ci:?}");
    let means = cluster_bootstrap_means(&samples, resamples, options.seed).unwrap();
    let boot_mean = means.iter().sum::<f64>() / resamples as f64;
    let se = 0.06882404333209054 / (resamples as f64).sqrt();
    assert!((boot_mean - 0.13880241086811365).abs() < 4.0 * se, "bootstrap mean {boot_mean}");
    // The pooled mean over the 12 queries.
    assert!((c.mean_delta - 0.15).abs() < 1e-15);
}

/// `scenes` scenes of `per_scene` queries: Δ = scene effect (sd `between`) + query noise (sd
/// `within`), a and b around 0.5.
fn clustered(scenes: u32, per_scene: u32, between: f64, within: f64, seed: u64) -> Vec<PairedSample> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    for g in 0..scenes {
        let effect = between * (rng.random::<f64>() - 0.5) * 12f64.sqrt();
        for _ in 0..per_scene {
            let noise = within * (rng.random::<f64>() - 0.5) * 12f64.sqrt();
            let b = 0.5 + 0.1 * rng.random::<f64>();
            out.push(PairedSample { scene: g, a: b + 0.02 + effect + noise, b });
        }
    }
    out
}

#[test]
fn cluster_bootstrap_is_wider_than_query_bootstrap_when_scenes_are_correlated() {
    let options = PairedOptions::default();
    let samples = clustered(20, 20, 0.1, 0.02, 5);
    let c = compare_paired(&samples, &options).unwrap();
    let ci = c.ci.unwrap();
    let d: Vec<f64> = samples.iter().map(PairedSample::delta).collect();
    let iid = bootstrap_mean_ci95(&d, options.resamples, options.seed).unwrap();
    // ICC ≈ 0.1² / (0.1² + 0.02²) ≈ 0.96 with 20 queries a scene: design effect ≈ 1 + 19·0.96 ≈ 19,
    // so the clustered interval is about √19 ≈ 4.4 times as wide.
    let ratio = (ci.hi - ci.lo) / (iid.hi - iid.lo);
    assert!(ratio > 3.0, "width ratio {ratio}");
    let deff = c.design_effect.unwrap();
    assert!(deff > 10.0 && deff < 30.0, "design effect {deff}");

    // One query per scene: the two bootstraps agree and the design effect is ≈ 1.
    let independent = clustered(400, 1, 0.1, 0.02, 6);
    let c = compare_paired(&independent, &options).unwrap();
    let ci = c.ci.unwrap();
    let d: Vec<f64> = independent.iter().map(PairedSample::delta).collect();
    let iid = bootstrap_mean_ci95(&d, options.resamples, options.seed).unwrap();
    let ratio = (ci.hi - ci.lo) / (iid.hi - iid.lo);
    assert!((0.85..1.15).contains(&ratio), "width ratio {ratio}");
    let deff = c.design_effect.unwrap();
    assert!((0.85..1.15).contains(&deff), "design effect {deff}");
}

#[test]
fn ci_contains_the_mean_and_the_bootstrap_mean_is_the_mean() {
    for seed in 0..10 {
        let samples = clustered(30, 8, 0.05, 0.1, 100 + seed);
        let options = PairedOptions::default().with_resamples(4000);
        let c = compare_paired(&samples, &options).unwrap();
        let ci = c.ci.unwrap();
        assert!(ci.lo < c.mean_delta && c.mean_delta < ci.hi, "{c:?}");
        // Equal scene sizes: the resampled mean is unbiased for the mean Δ.
        let means = cluster_bootstrap_means(&samples, options.resamples, options.seed).unwrap();
        let r = means.len() as f64;
        let m = means.iter().sum::<f64>() / r;
        let sd = (means.iter().map(|x| (x - m).powi(2)).sum::<f64>() / r).sqrt();
        assert!((m - c.mean_delta).abs() < 4.0 * sd / r.sqrt(), "bootstrap mean {m} vs {}", c.mean_delta);
    }
}

#[test]
fn constant_delta_gives_a_degenerate_interval() {
    let samples: Vec<PairedSample> = (0..30)
        .map(|k| PairedSample { scene: k % 4, a: 0.75 + 0.0625 * (k % 3) as f64, b: 0.5 + 0.0625 * (k % 3) as f64 })
        .collect();
    let c = compare_paired(&samples, &PairedOptions::default()).unwrap();
    let ci = c.ci.unwrap();
    assert_eq!((c.mean_delta, ci.lo, ci.hi), (0.25, 0.25, 0.25));
    assert_eq!(c.sd_delta, Some(0.0));
    assert_eq!(c.design_effect, None);
    assert_eq!(c.n_for_80_power, Some(1));
    assert_eq!((c.wins, c.ties, c.losses), (30, 0, 0));
}

#[test]
fn one_scene_or_no_resamples_give_no_interval() {
    let samples: Vec<PairedSample> = (0..10).map(|k| PairedSample { scene: 2, a: k as f64, b: 0.0 }).collect();
    assert_eq!(compare_paired(&samples, &PairedOptions::default()).unwrap().ci, None);
    let two = [PairedSample { scene: 0, a: 1.0, b: 0.0 }, PairedSample { scene: 1, a: 2.0, b: 0.0 }];
    assert!(compare_paired(&two, &PairedOptions::default()).unwrap().ci.is_some());
    assert_eq!(compare_paired(&two, &PairedOptions::default().with_resamples(0)).unwrap().ci, None);
    assert_eq!(compare_paired(&[], &PairedOptions::default()), None);
    assert_eq!(compare_paired(&[PairedSample { scene: 0, a: f64::NAN, b: 0.0 }], &PairedOptions::default()), None);
}

#[test]
fn bootstrap_is_deterministic_and_ignores_scene_order() {
    let samples = clustered(25, 6, 0.05, 0.1, 9);
    let options = PairedOptions::default();
    let c = compare_paired(&samples, &options).unwrap();
    let again = compare_paired(&samples, &options).unwrap();
    let bits = |x: &sgdor::metrics::PairedComparison| {
        let ci = x.ci.unwrap();
        (x.mean_delta.to_bits(), ci.lo.to_bits(), ci.hi.to_bits(), x.design_effect.unwrap().to_bits())
    };
    assert_eq!(bits(&c), bits(&again));
    // Whole scenes in reverse order (queries of a scene kept in order): same bits.
    let mut reversed: Vec<PairedSample> = Vec::new();
    for g in (0..25).rev() {
        reversed.extend(samples.iter().filter(|s| s.scene == g));
    }
    assert_eq!(bits(&compare_paired(&reversed, &options).unwrap()), bits(&c));
    // Another seed: another interval.
    let other = compare_paired(&samples, &options.with_seed(options.seed + 1)).unwrap();
    assert_ne!(other.ci, c.ci);
}

#[test]
fn win_tie_loss_by_hand() {
    // Δ: 0.1 win, −0.2 loss, 0 tie, 5e-10 tie, −5e-10 tie, 2e-9 win, 0.3 win, −1e-9 tie (≤ tol).
    let d = [0.1, -0.2, 0.0, 5e-10, -5e-10, 2e-9, 0.3, -1e-9];
    let samples: Vec<PairedSample> =
        d.iter().enumerate().map(|(k, &d)| PairedSample { scene: k as u32, a: d, b: 0.0 }).collect();
    let c = compare_paired(&samples, &PairedOptions::default()).unwrap();
    assert_eq!((c.wins, c.ties, c.losses), (3, 4, 1));
    let exact = compare_paired(&samples, &PairedOptions::default().with_tie_tolerance(0.0)).unwrap();
    assert_eq!((exact.wins, exact.ties, exact.losses), (4, 1, 3));
    // The Wilcoxon test drops only the exact zero, whatever the tolerance.
    assert_eq!(c.wilcoxon.unwrap().nonzero, 7);
}

#[test]
fn power_formula_on_known_cases() {
    // (z₀.₉₇₅ + z₀.₈₀)² = (1.959963984540054 + 0.8416212335729143)² = 7.848879734349...
    // sd/|mean| = 4: 125.582... → 126; sd/|mean| = 5: 196.22... → 197.
    assert_eq!(n_for_power(0.25, 1.0), Some(126));
    assert_eq!(n_for_power(-0.25, 1.0), Some(126));
    assert_eq!(n_for_power(0.1, 0.5), Some(197));
    assert_eq!(n_for_power(0.0, 1.0), None);
    // On a sample: Δ alternating 1.25, −0.75 (mean 0.25, sd √(n/(n−1)) for n = 40).
    let samples: Vec<PairedSample> =
        (0..40).map(|k| PairedSample { scene: k / 4, a: if k % 2 == 0 { 1.25 } else { -0.75 }, b: 0.0 }).collect();
    let c = compare_paired(&samples, &PairedOptions::default()).unwrap();
    let sd = c.sd_delta.unwrap();
    assert!((sd - (40.0f64 / 39.0).sqrt()).abs() < 1e-12);
    // 7.848879734 · 16 · 40/39 = 128.8 → 129.
    assert_eq!(c.n_for_80_power, Some(129));
}

fn ranker(name: &str, queries: &[(u32, u32, f64, f64)]) -> RankerQueries<u32, 2> {
    RankerQueries {
        ranker: name.to_string(),
        queries: queries.iter().map(|&(scene, query, x, y)| QueryValues { scene, query, values: [x, y] }).collect(),
    }
}

/// Three rankers over 12 scenes × 10 queries: "good" is ahead of "base" by 0.2 on every query of
/// metric m0 (metric m1 is identical), "noisy" is base ± noise and lacks scene 11.
fn three_rankers() -> Vec<RankerQueries<u32, 2>> {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut base = Vec::new();
    let mut good = Vec::new();
    let mut noisy = Vec::new();
    for scene in 0..12 {
        for query in 0..10 {
            let v = rng.random::<f64>();
            base.push((scene, query, v, v));
            good.push((scene, query, v + 0.2, v));
            if scene != 11 {
                noisy.push((scene, query, v + 0.05 * (rng.random::<f64>() - 0.5), v));
            }
        }
    }
    good.reverse();
    vec![ranker("base", &base), ranker("good", &good), ranker("noisy", &noisy)]
}

#[test]
fn pair_rows_cover_every_pair_in_order_and_round_trip_through_csv() {
    let rankers = three_rankers();
    let rows = pair_rows(&rankers, ["m0", "m1"], &PairedOptions::default()).unwrap();
    let names: Vec<(&str, &str, &str)> =
        rows.iter().map(|r| (r.ranker_a.as_str(), r.ranker_b.as_str(), r.metric.as_str())).collect();
    assert_eq!(
        names,
        [
            ("base", "good", "m0"),
            ("base", "good", "m1"),
            ("base", "noisy", "m0"),
            ("base", "noisy", "m1"),
            ("good", "noisy", "m0"),
            ("good", "noisy", "m1"),
        ]
    );
    let r = &rows[0];
    assert_eq!((r.n, r.unmatched, r.scenes), (120, 0, 12));
    assert!((r.mean_delta.unwrap() + 0.2).abs() < 1e-12);
    assert_eq!((r.wins, r.ties, r.losses), (0, 0, 120));
    assert!(r.separates());
    // Identical metric: all ties, no Wilcoxon test, no power figure.
    let r = &rows[1];
    assert_eq!((r.mean_delta, r.wilcoxon_p, r.n_for_80_power), (Some(0.0), None, None));
    assert_eq!((r.wins, r.ties, r.losses), (0, 120, 0));
    assert!(!r.separates());
    // Scene 11 is only in base and good.
    assert_eq!((rows[2].n, rows[2].unmatched, rows[2].scenes), (110, 10, 11));

    // The same rows as pair_by_query + compare_paired give.
    let keyed = |r: &RankerQueries<u32, 2>| -> Vec<Keyed<u32>> {
        r.queries.iter().map(|q| Keyed { scene: q.scene, query: q.query, value: q.values[0] }).collect()
    };
    let pairing = pair_by_query(&keyed(&rankers[1]), &keyed(&rankers[2])).unwrap();
    let c = compare_paired(&pairing.samples, &PairedOptions::default()).unwrap();
    assert_eq!(rows[4], PairRow::new("good", "noisy", "m0", pairing.unmatched(), Some(&c)));

    let mut w = csv::Writer::from_writer(Vec::new());
    for r in &rows {
        w.serialize(r).unwrap();
    }
    let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
    assert!(text.starts_with(
        "ranker_a,ranker_b,metric,n,unmatched,scenes,mean_delta,ci_lo,ci_hi,wilcoxon_p,wins,ties,losses,\
         n_for_80_power,design_effect\n"
    ));
    let back: Vec<PairRow> = csv::Reader::from_reader(text.as_bytes()).deserialize().collect::<Result<_, _>>().unwrap();
    assert_eq!(back, rows);
}

#[test]
fn pair_rows_do_not_depend_on_the_thread_count() {
    let rankers = three_rankers();
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| pair_rows(&rankers, ["m0", "m1"], &PairedOptions::default()).unwrap())
    };
    let one = run(1);
    let bits = |rows: &[PairRow]| -> Vec<Option<u64>> {
        rows.iter().flat_map(|r| [r.ci_lo, r.ci_hi, r.design_effect].map(|x| x.map(f64::to_bits))).collect()
    };
    let four = run(4);
    assert_eq!(one, four);
    assert_eq!(bits(&one), bits(&four));
}

#[test]
fn pair_rows_name_the_ranker_with_a_duplicate_query() {
    let mut rankers = three_rankers();
    let again = rankers[2].queries[5];
    rankers[2].queries.push(again);
    let e = pair_rows(&rankers, ["m0", "m1"], &PairedOptions::default()).unwrap_err();
    assert_eq!(e.to_string(), "query 5 of scene 0 appears twice in noisy");
}

#[test]
fn separated_pairs_list_only_separated_rows() {
    let rows = pair_rows(&three_rankers(), ["m0", "m1"], &PairedOptions::default()).unwrap();
    let lines = separated_pairs(&rows);
    // base–good and good–noisy differ by ~0.2 on m0; base–noisy by mean-zero noise and m1 never.
    assert_eq!(lines.len(), 2, "{lines:#?}");
    assert!(lines[0].starts_with("m0: base − good = -0.2000 (95 % CI -0.2000 to -0.2000"), "{}", lines[0]);
    assert!(lines[0].ends_with("wins/ties/losses 0/0/120 over 120 queries in 12 scenes): good ahead"), "{}", lines[0]);
    assert!(lines[1].starts_with("m0: good − noisy = +0.2"), "{}", lines[1]);
    assert!(lines[1].ends_with("): good ahead"), "{}", lines[1]);
    // For pushes to reveal less is better: the same deltas put the other ranker ahead.
    let fewer: Vec<_> = rows
        .iter()
        .cloned()
        .map(|mut r| {
            r.metric = r.metric.replace("m0", "pushes-to-reveal");
            r
        })
        .collect();
    let lines = separated_pairs(&fewer);
    assert_eq!(lines.len(), 2, "{lines:#?}");
    assert!(
        lines[0].starts_with("pushes-to-reveal: base − good = -0.2000") && lines[0].ends_with("): base ahead"),
        "{}",
        lines[0]
    );
    assert!(
        lines[1].starts_with("pushes-to-reveal: good − noisy = +0.2") && lines[1].ends_with("): noisy ahead"),
        "{}",
        lines[1]
    );
}
