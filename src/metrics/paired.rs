//! Paired comparison of two rankers over their common queries.
//!
//! Rankers in the push benchmark differ on only a small share of queries, so per-ranker intervals
//! overlap even when one ranker is consistently better; the paired difference Δ = a − b per query
//! is what separates them. Queries of one scene share plants and leaves, so they are not
//! independent: the interval resamples whole scenes (a cluster bootstrap).
//!
//! The pieces, from the data to a printed line:
//! - [`pair_by_query`]: intersect two keyed lists into [`PairedSample`]s (reports the unmatched).
//! - [`compare_paired`]: one metric, two rankers → [`PairedComparison`] (mean Δ, cluster-bootstrap
//!   CI, Wilcoxon p, win/tie/loss, queries for 80 % power, design effect).
//! - [`pair_rows`]: every unordered pair of rankers × several metrics → [`PairRow`]s, one line of
//!   `pairs.csv` each.
//! - [`separated_pairs`]: the rows whose CI excludes 0 and whose p < 0.05, as text lines.
//!
//! Everything is pure and deterministic: same input and options ⇒ same bits, whatever the number
//! of threads.

use std::collections::BTreeMap;
use std::fmt;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, Normal};

use super::bootstrap::quantile_sorted;
use super::wilcoxon::{WilcoxonTest, wilcoxon_signed_rank};

/// Confidence of the bootstrap interval.
pub const CONFIDENCE: f64 = 0.95;

/// Two-sided significance level of the separation rule and of the power calculation.
pub const ALPHA: f64 = 0.05;

/// Target power of [`PairedComparison::n_for_80_power`].
pub const POWER: f64 = 0.80;

/// Default |Δ| at or below which a query counts as a tie.
pub const DEFAULT_TIE_TOLERANCE: f64 = 1e-9;

/// Default number of bootstrap resamples.
pub const DEFAULT_RESAMPLES: usize = 2000;

/// Default bootstrap seed.
pub const DEFAULT_SEED: u64 = 0x9A12_ED5E_ED15;

/// One query scored by both rankers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairedSample {
    /// Scene the query belongs to (the bootstrap's resampling unit).
    pub scene: u32,
    /// Ranker a's value on the query.
    pub a: f64,
    /// Ranker b's value on the query.
    pub b: f64,
}

impl PairedSample {
    /// Δ = a − b.
    pub fn delta(&self) -> f64 {
        self.a - self.b
    }
}

/// One ranker's value on one query, keyed by (scene, query id).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Keyed<Q> {
    /// Scene of the query.
    pub scene: u32,
    /// Query id within the scene (e.g. (fruit, direction)).
    pub query: Q,
    /// The metric's value.
    pub value: f64,
}

/// The common queries of two keyed lists.
#[derive(Clone, Debug, PartialEq)]
pub struct Pairing {
    /// Queries present in both lists, ascending by (scene, query).
    pub samples: Vec<PairedSample>,
    /// Queries only list a holds.
    pub only_a: usize,
    /// Queries only list b holds.
    pub only_b: usize,
}

impl Pairing {
    /// Queries present in one list only.
    pub fn unmatched(&self) -> usize {
        self.only_a + self.only_b
    }
}

/// A (scene, query) key that appears twice in one list, so the pairing would be ambiguous.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DuplicateQuery {
    /// The list holding it: `a` / `b` for [`pair_by_query`], the ranker's name for [`pair_rows`].
    pub list: String,
    /// Scene of the duplicated key.
    pub scene: u32,
    /// The query id, as `{:?}` prints it.
    pub query: String,
}

impl fmt::Display for DuplicateQuery {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "query {} of scene {} appears twice in {}", self.query, self.scene, self.list)
    }
}

impl std::error::Error for DuplicateQuery {}

/// Indices of `items` sorted by key, or the first key that appears twice.
fn sorted_unique<T, Q: Ord + fmt::Debug>(
    items: &[T],
    key: impl Fn(&T) -> (u32, Q),
    list: &str,
) -> Result<Vec<usize>, DuplicateQuery> {
    let mut order: Vec<usize> = (0..items.len()).collect();
    order.sort_by(|&i, &j| key(&items[i]).cmp(&key(&items[j])));
    for w in order.windows(2) {
        let (first, second) = (key(&items[w[0]]), key(&items[w[1]]));
        if first == second {
            return Err(DuplicateQuery { list: list.to_string(), scene: first.0, query: format!("{:?}", first.1) });
        }
    }
    Ok(order)
}

/// Merge-join of two key-sorted index lists: the matched index pairs and the unmatched counts.
fn join_sorted<Q: Ord>(
    a: &[usize],
    b: &[usize],
    key_a: impl Fn(usize) -> (u32, Q),
    key_b: impl Fn(usize) -> (u32, Q),
) -> (Vec<(usize, usize)>, usize, usize) {
    let (mut i, mut j) = (0, 0);
    let mut matched = Vec::with_capacity(a.len().min(b.len()));
    let (mut only_a, mut only_b) = (0, 0);
    while i < a.len() && j < b.len() {
        match key_a(a[i]).cmp(&key_b(b[j])) {
            std::cmp::Ordering::Less => {
                only_a += 1;
                i += 1;
            }
            std::cmp::Ordering::Greater => {
                only_b += 1;
                j += 1;
            }
            std::cmp::Ordering::Equal => {
                matched.push((a[i], b[j]));
                i += 1;
                j += 1;
            }
        }
    }
    (matched, only_a + (a.len() - i), only_b + (b.len() - j))
}

/// Pair two rankers' values on their common (scene, query) keys; the samples come out ascending
/// by key, whatever the input order. Fails if a key appears twice in one list.
pub fn pair_by_query<Q: Ord + Copy + fmt::Debug>(a: &[Keyed<Q>], b: &[Keyed<Q>]) -> Result<Pairing, DuplicateQuery> {
    let key = |k: &Keyed<Q>| (k.scene, k.query);
    let order_a = sorted_unique(a, key, "a")?;
    let order_b = sorted_unique(b, key, "b")?;
    let (matched, only_a, only_b) = join_sorted(&order_a, &order_b, |i| key(&a[i]), |j| key(&b[j]));
    let samples =
        matched.iter().map(|&(i, j)| PairedSample { scene: a[i].scene, a: a[i].value, b: b[j].value }).collect();
    Ok(Pairing { samples, only_a, only_b })
}

/// Settings of a paired comparison.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairedOptions {
    /// Bootstrap resamples (0: no interval and no design effect).
    pub resamples: usize,
    /// Seed of the bootstrap's ChaCha8 generator.
    pub seed: u64,
    /// A query is a tie when |Δ| ≤ this (a negative or NaN tolerance makes no ties).
    pub tie_tolerance: f64,
}

impl Default for PairedOptions {
    fn default() -> Self {
        Self { resamples: DEFAULT_RESAMPLES, seed: DEFAULT_SEED, tie_tolerance: DEFAULT_TIE_TOLERANCE }
    }
}

impl PairedOptions {
    /// Set the number of bootstrap resamples.
    pub fn with_resamples(mut self, resamples: usize) -> Self {
        self.resamples = resamples;
        self
    }

    /// Set the bootstrap seed.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Set the tie tolerance of the win/tie/loss counts.
    pub fn with_tie_tolerance(mut self, tie_tolerance: f64) -> Self {
        self.tie_tolerance = tie_tolerance;
        self
    }
}

/// A closed interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Interval {
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

impl Interval {
    /// Whether 0 lies outside the interval.
    pub fn excludes_zero(&self) -> bool {
        self.lo > 0.0 || self.hi < 0.0
    }
}

/// Paired comparison of rankers a and b on one metric over their common queries.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairedComparison {
    /// Common queries.
    pub n: usize,
    /// Distinct scenes among them (the bootstrap's clusters).
    pub scenes: usize,
    /// Mean Δ = mean(a − b), summed scene by scene in ascending scene order.
    pub mean_delta: f64,
    /// Sample standard deviation of Δ (n − 1 denominator); `None` when n < 2.
    pub sd_delta: Option<f64>,
    /// 95 % percentile interval of the mean Δ from the cluster bootstrap (see
    /// [`cluster_bootstrap_means`]): the 2.5 % and 97.5 % linear-interpolation quantiles (numpy's
    /// default `percentile`) of the resampled means. `None` with fewer than 2 scenes (resampling
    /// one scene has no spread to show) or 0 resamples.
    pub ci: Option<Interval>,
    /// Two-sided Wilcoxon signed-rank test of the Δ (see [`super::wilcoxon`]); it treats queries
    /// as independent. `None` when every Δ is exactly 0.
    pub wilcoxon: Option<WilcoxonTest>,
    /// Queries with Δ > tie tolerance (a ahead; higher values are better).
    pub wins: usize,
    /// Queries with |Δ| ≤ tie tolerance.
    pub ties: usize,
    /// Queries with Δ < −tie tolerance (b ahead).
    pub losses: usize,
    /// Queries for 80 % power of a two-sided test at α = 0.05 if the true effect were the
    /// observed one: ⌈((z₀.₉₇₅ + z₀.₈₀) · sd_Δ / |mean Δ|)²⌉, at least 1 (z from the standard
    /// normal quantile: 1.95996 + 0.84162). It ignores the scene clustering: multiply by
    /// [`Self::design_effect`] for the clustered estimate. `None` when mean Δ = 0 or n < 2.
    pub n_for_80_power: Option<u64>,
    /// Variance of the cluster-bootstrap means over the independent-query variance sd_Δ² / n:
    /// how much the scene clustering inflates the variance of the mean (1 for independent
    /// queries; 1 + (m − 1)·ICC for m queries a scene). Slightly below the truth with few scenes
    /// (the bootstrap variance carries a factor (G − 1)/G for G scenes). `None` without an
    /// interval or when sd_Δ = 0.
    pub design_effect: Option<f64>,
}

/// Scene sums of Δ, ascending by scene: (Σ Δ, query count) per scene. Δ are summed in input
/// order within a scene.
fn scene_sums(samples: &[PairedSample]) -> Vec<(f64, usize)> {
    let mut by_scene: BTreeMap<u32, (f64, usize)> = BTreeMap::new();
    for s in samples {
        let e = by_scene.entry(s.scene).or_insert((0.0, 0));
        e.0 += s.delta();
        e.1 += 1;
    }
    by_scene.into_values().collect()
}

/// Resampled means of the cluster bootstrap, in draw order; `None` when `samples` is empty or
/// holds a non-finite value.
///
/// Exactly: the G distinct scenes, ascending by id, each carry S_g = Σ Δ over their queries (in
/// input order) and their query count n_g. A ChaCha8 generator seeded with `seed`
/// (`seed_from_u64`) draws, for each of the `resamples` resamples in turn, G scene indices
/// uniformly with replacement (`random_range(0..G)`); the resample's mean is
/// Σ S_drawn / Σ n_drawn, the mean Δ over all queries of the drawn scenes (a scene drawn twice
/// counts twice). The draws are sequential in one generator, so the result does not depend on
/// threads, nor on the order of whole scenes in the input.
pub fn cluster_bootstrap_means(samples: &[PairedSample], resamples: usize, seed: u64) -> Option<Vec<f64>> {
    if samples.is_empty() || !samples.iter().all(|s| s.a.is_finite() && s.b.is_finite()) {
        return None;
    }
    let sums = scene_sums(samples);
    let g = sums.len();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let means = (0..resamples)
        .map(|_| {
            let (mut total, mut count) = (0.0, 0usize);
            for _ in 0..g {
                let (s, n) = sums[rng.random_range(0..g)];
                total += s;
                count += n;
            }
            total / count as f64
        })
        .collect();
    Some(means)
}

/// z quantile of the standard normal.
fn z_quantile(p: f64) -> f64 {
    Normal::standard().inverse_cdf(p)
}

/// Queries for [`POWER`] power at two-sided level [`ALPHA`] for an effect `mean` with per-query
/// standard deviation `sd`: ⌈((z_{1−α/2} + z_{power}) · sd / |mean|)²⌉, at least 1; `None` when
/// mean = 0 or an input is not finite.
pub fn n_for_power(mean: f64, sd: f64) -> Option<u64> {
    if mean == 0.0 || !mean.is_finite() || !sd.is_finite() {
        return None;
    }
    let z = z_quantile(1.0 - ALPHA / 2.0) + z_quantile(POWER);
    let n = (z * sd / mean.abs()).powi(2).ceil();
    Some((n as u64).max(1))
}

/// Compare rankers a and b on one metric over `samples` (their common queries); `None` when
/// `samples` is empty or holds a non-finite value. The rules are on [`PairedComparison`]'s
/// fields, the resampling on [`cluster_bootstrap_means`].
pub fn compare_paired(samples: &[PairedSample], options: &PairedOptions) -> Option<PairedComparison> {
    if samples.is_empty() || !samples.iter().all(|s| s.a.is_finite() && s.b.is_finite()) {
        return None;
    }
    let n = samples.len();
    let sums = scene_sums(samples);
    let scenes = sums.len();
    let mean_delta = sums.iter().map(|(s, _)| s).sum::<f64>() / n as f64;
    // Scene by scene (stable within a scene), so that the order of whole scenes in the input
    // changes no bit of the result.
    let mut by_scene: Vec<&PairedSample> = samples.iter().collect();
    by_scene.sort_by_key(|s| s.scene);
    let deltas: Vec<f64> = by_scene.iter().map(|s| s.delta()).collect();
    let sd_delta =
        (n >= 2).then(|| (deltas.iter().map(|d| (d - mean_delta).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt());

    let boot = (scenes >= 2 && options.resamples > 0)
        .then(|| cluster_bootstrap_means(samples, options.resamples, options.seed))
        .flatten();
    let (ci, design_effect) = match boot {
        Some(mut means) => {
            let r = means.len() as f64;
            let boot_mean = means.iter().sum::<f64>() / r;
            let boot_var = means.iter().map(|m| (m - boot_mean).powi(2)).sum::<f64>() / r;
            means.sort_by(f64::total_cmp);
            let tail = (1.0 - CONFIDENCE) / 2.0;
            let ci = Interval { lo: quantile_sorted(&means, tail), hi: quantile_sorted(&means, 1.0 - tail) };
            let deff = sd_delta.filter(|&sd| sd > 0.0).map(|sd| boot_var / (sd * sd / n as f64));
            (Some(ci), deff)
        }
        None => (None, None),
    };

    let tol = options.tie_tolerance;
    let wins = deltas.iter().filter(|&&d| d > tol).count();
    let losses = deltas.iter().filter(|&&d| d < -tol).count();
    Some(PairedComparison {
        n,
        scenes,
        mean_delta,
        sd_delta,
        ci,
        wilcoxon: wilcoxon_signed_rank(&deltas),
        wins,
        ties: n - wins - losses,
        losses,
        n_for_80_power: sd_delta.and_then(|sd| n_for_power(mean_delta, sd)),
        design_effect,
    })
}

/// Whether a comparison separates its two rankers: the 95 % CI excludes 0 and the Wilcoxon p is
/// below [`ALPHA`].
pub fn separates(ci: Option<Interval>, wilcoxon_p: Option<f64>) -> bool {
    ci.is_some_and(|c| c.excludes_zero()) && wilcoxon_p.is_some_and(|p| p < ALPHA)
}

/// One query of one ranker with the values of M metrics (in the order of the metric names given
/// to [`pair_rows`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QueryValues<Q, const M: usize> {
    /// Scene of the query.
    pub scene: u32,
    /// Query id within the scene.
    pub query: Q,
    /// The metrics' values on this query.
    pub values: [f64; M],
}

/// One ranker's per-query values.
#[derive(Clone, Debug, PartialEq)]
pub struct RankerQueries<Q, const M: usize> {
    /// Ranker name.
    pub ranker: String,
    /// Its queries, in any order, each (scene, query) at most once.
    pub queries: Vec<QueryValues<Q, M>>,
}

/// One line of `pairs.csv`: rankers a and b compared on one metric (Δ = a − b).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PairRow {
    /// Ranker a.
    pub ranker_a: String,
    /// Ranker b.
    pub ranker_b: String,
    /// Metric name (e.g. `gain@1`).
    pub metric: String,
    /// Common queries.
    pub n: usize,
    /// Queries that only one of the two rankers has (left out of the comparison).
    pub unmatched: usize,
    /// Scenes among the common queries.
    pub scenes: usize,
    /// Mean Δ; empty without common queries.
    pub mean_delta: Option<f64>,
    /// Cluster-bootstrap 95 % CI low end; empty with fewer than 2 scenes.
    pub ci_lo: Option<f64>,
    /// Cluster-bootstrap 95 % CI high end.
    pub ci_hi: Option<f64>,
    /// Two-sided Wilcoxon signed-rank p; empty when every Δ is 0.
    pub wilcoxon_p: Option<f64>,
    /// Queries with Δ > tie tolerance.
    pub wins: usize,
    /// Queries with |Δ| ≤ tie tolerance.
    pub ties: usize,
    /// Queries with Δ < −tie tolerance.
    pub losses: usize,
    /// Queries for 80 % power at the observed effect, independent queries assumed.
    pub n_for_80_power: Option<u64>,
    /// Variance inflation of the mean by the scene clustering (see [`PairedComparison`]).
    pub design_effect: Option<f64>,
}

impl PairRow {
    /// The row of `comparison` (`None`: no common queries).
    pub fn new(
        ranker_a: &str,
        ranker_b: &str,
        metric: &str,
        unmatched: usize,
        comparison: Option<&PairedComparison>,
    ) -> Self {
        let c = comparison;
        Self {
            ranker_a: ranker_a.to_string(),
            ranker_b: ranker_b.to_string(),
            metric: metric.to_string(),
            n: c.map_or(0, |c| c.n),
            unmatched,
            scenes: c.map_or(0, |c| c.scenes),
            mean_delta: c.map(|c| c.mean_delta),
            ci_lo: c.and_then(|c| c.ci).map(|i| i.lo),
            ci_hi: c.and_then(|c| c.ci).map(|i| i.hi),
            wilcoxon_p: c.and_then(|c| c.wilcoxon).map(|w| w.p_value),
            wins: c.map_or(0, |c| c.wins),
            ties: c.map_or(0, |c| c.ties),
            losses: c.map_or(0, |c| c.losses),
            n_for_80_power: c.and_then(|c| c.n_for_80_power),
            design_effect: c.and_then(|c| c.design_effect),
        }
    }

    /// The CI as an interval, when both ends are present.
    pub fn ci(&self) -> Option<Interval> {
        Some(Interval { lo: self.ci_lo?, hi: self.ci_hi? })
    }

    /// Whether this row separates its rankers (see [`separates`]).
    pub fn separates(&self) -> bool {
        separates(self.ci(), self.wilcoxon_p)
    }
}

/// `pairs.csv` rows for every unordered pair of `rankers` and every metric: pairs (i, j), i < j,
/// in the given ranker order with a = rankers[i], b = rankers[j], and within a pair the metrics in
/// the order of `metrics`. Each pair is compared over its own common queries; every comparison
/// uses the same `options` (so the same seed: pairs over the same scenes resample the same scenes,
/// common random numbers). Comparisons run in parallel; the rows do not depend on the thread
/// count. Fails if a ranker holds a (scene, query) twice. A non-finite value makes that row empty
/// but for its counts n, unmatched (wins/ties/losses 0).
pub fn pair_rows<Q, const M: usize>(
    rankers: &[RankerQueries<Q, M>],
    metrics: [&str; M],
    options: &PairedOptions,
) -> Result<Vec<PairRow>, DuplicateQuery>
where
    Q: Ord + Copy + fmt::Debug + Sync,
{
    let key = |q: &QueryValues<Q, M>| (q.scene, q.query);
    let orders: Vec<Vec<usize>> =
        rankers.iter().map(|r| sorted_unique(&r.queries, key, &r.ranker)).collect::<Result<_, _>>()?;
    let pairs: Vec<(usize, usize)> =
        (0..rankers.len()).flat_map(|i| (i + 1..rankers.len()).map(move |j| (i, j))).collect();
    let rows: Vec<Vec<PairRow>> = pairs
        .par_iter()
        .map(|&(i, j)| {
            let (qa, qb) = (&rankers[i].queries, &rankers[j].queries);
            let (matched, only_a, only_b) = join_sorted(&orders[i], &orders[j], |x| key(&qa[x]), |y| key(&qb[y]));
            (0..M)
                .map(|k| {
                    let samples: Vec<PairedSample> = matched
                        .iter()
                        .map(|&(x, y)| PairedSample { scene: qa[x].scene, a: qa[x].values[k], b: qb[y].values[k] })
                        .collect();
                    let comparison = compare_paired(&samples, options);
                    let mut row = PairRow::new(
                        &rankers[i].ranker,
                        &rankers[j].ranker,
                        metrics[k],
                        only_a + only_b,
                        comparison.as_ref(),
                    );
                    row.n = samples.len();
                    row
                })
                .collect()
        })
        .collect();
    Ok(rows.into_iter().flatten().collect())
}

/// Metrics of which less is better (an episode's pushes to reveal); higher is better for every
/// other. `wins` counts a − b > 0 whatever the metric's sense.
pub const LOWER_IS_BETTER: [&str; 1] = ["pushes-to-reveal"];

/// Text lines, one per row that separates its rankers (CI excludes 0 and p < 0.05), in row order;
/// empty when no pair is separated. The ranker named ahead is the one with the better mean:
/// higher, or lower for the metrics of [`LOWER_IS_BETTER`].
pub fn separated_pairs(rows: &[PairRow]) -> Vec<String> {
    rows.iter()
        .filter(|r| r.separates())
        .filter_map(|r| {
            let (mean, ci, p) = (r.mean_delta?, r.ci()?, r.wilcoxon_p?);
            let a_better = if LOWER_IS_BETTER.contains(&r.metric.as_str()) { mean < 0.0 } else { mean > 0.0 };
            let ahead = if a_better { &r.ranker_a } else { &r.ranker_b };
            Some(format!(
                "{}: {} − {} = {:+.4} (95 % CI {:+.4} to {:+.4}, Wilcoxon p = {:.2e}; wins/ties/losses {}/{}/{} \
                 over {} queries in {} scenes): {} ahead",
                r.metric, r.ranker_a, r.ranker_b, mean, ci.lo, ci.hi, p, r.wins, r.ties, r.losses, r.n, r.scenes, ahead
            ))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn keyed(scene: u32, query: u32, value: f64) -> Keyed<u32> {
        Keyed { scene, query, value }
    }

    #[test]
    fn pairing_intersects_and_counts_unmatched() {
        let a = [keyed(1, 2, 0.5), keyed(0, 1, 0.1), keyed(0, 0, 0.0), keyed(2, 0, 9.0)];
        let b = [keyed(0, 1, 0.2), keyed(1, 2, 0.25), keyed(3, 0, 1.0), keyed(1, 3, 1.0), keyed(0, 0, 0.0)];
        let p = pair_by_query(&a, &b).unwrap();
        assert_eq!(
            p.samples,
            vec![
                PairedSample { scene: 0, a: 0.0, b: 0.0 },
                PairedSample { scene: 0, a: 0.1, b: 0.2 },
                PairedSample { scene: 1, a: 0.5, b: 0.25 },
            ]
        );
        assert_eq!((p.only_a, p.only_b, p.unmatched()), (1, 2, 3));
    }

    #[test]
    fn pairing_rejects_duplicates() {
        let a = [keyed(0, 1, 0.1), keyed(0, 1, 0.2)];
        let e = pair_by_query(&a, &[]).unwrap_err();
        assert_eq!(e, DuplicateQuery { list: "a".into(), scene: 0, query: "1".into() });
        assert_eq!(e.to_string(), "query 1 of scene 0 appears twice in a");
    }

    #[test]
    fn separation_needs_both_rules() {
        let ci = |lo, hi| Some(Interval { lo, hi });
        assert!(separates(ci(0.01, 0.2), Some(0.01)));
        assert!(separates(ci(-0.2, -0.01), Some(0.049)));
        assert!(!separates(ci(-0.01, 0.2), Some(0.001)));
        assert!(!separates(ci(0.01, 0.2), Some(0.05)));
        assert!(!separates(None, Some(0.001)));
        assert!(!separates(ci(0.01, 0.2), None));
    }
}
