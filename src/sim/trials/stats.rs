//! Per-query metrics of a ranker (gain@k, efficiency, regret, success, Spearman agreement) and
//! their summaries with bootstrap intervals.

use super::*;
use crate::metrics::paired::{PairRow, PairedOptions, QueryValues, RankerQueries, pair_rows};
use crate::metrics::{RankedCandidate, bootstrap_mean_ci95, predicted_order};
use crate::sim::push::StopReason;
use std::collections::HashMap;

/// Spearman's ρ with average ranks for ties; `None` for fewer than 3 pairs or a constant side.
pub fn spearman(x: &[f64], y: &[f64]) -> Option<f64> {
    if x.len() != y.len() || x.len() < 3 || x.iter().chain(y).any(|v| !v.is_finite()) {
        return None;
    }
    let rank = |v: &[f64]| -> Vec<f64> {
        let mut idx: Vec<usize> = (0..v.len()).collect();
        idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
        let mut r = vec![0.0; v.len()];
        let mut i = 0;
        while i < idx.len() {
            let mut j = i;
            while j + 1 < idx.len() && v[idx[j + 1]] == v[idx[i]] {
                j += 1;
            }
            let avg = (i + j) as f64 / 2.0 + 1.0;
            for &k in &idx[i..=j] {
                r[k] = avg;
            }
            i = j + 1;
        }
        r
    };
    let (rx, ry) = (rank(x), rank(y));
    let n = rx.len() as f64;
    let (mx, my) = (rx.iter().sum::<f64>() / n, ry.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in rx.iter().zip(&ry) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
        syy += (b - my) * (b - my);
    }
    if sxx <= 0.0 || syy <= 0.0 {
        return None;
    }
    Some(sxy / (sxx * syy).sqrt())
}

pub(super) fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// A ranker's candidate order for query `q` (`scores` None = the sim-oracle: by single-push gain,
/// `gains` as in [`query_rows`]).
pub(super) fn ranker_order(q: &Query, scores: Option<&[f64]>, gains: &HashMap<usize, (f64, f64)>) -> Vec<usize> {
    let gain_of = |ci: usize| gains.get(&ci).map(|g| g.0).unwrap_or(0.0);
    let rc: Vec<RankedCandidate> = match scores {
        Some(s) => q
            .candidates
            .iter()
            .zip(s)
            .map(|(c, &sc)| RankedCandidate { leaf: c.leaf, gain: c.mass, score: sc })
            .collect(),
        None => q
            .candidates
            .iter()
            .enumerate()
            .map(|(ci, c)| RankedCandidate { leaf: c.leaf, gain: 0.0, score: gain_of(ci) })
            .collect(),
    };
    predicted_order(&rc)
}

/// Per-query rows of one ranker (`scores` None = the sim-oracle). `cumulative`: the query's
/// cumulative pushes where the physics model runs them (the sim-oracle then takes the greedy
/// picks); without them gain@2 and gain@3 are `None`.
pub(super) fn query_rows(
    name: &str,
    work: &SceneWork,
    q: &Query,
    scores: Option<&[f64]>,
    gains: &HashMap<usize, (f64, f64)>,
    cumulative: Option<&QueryCumulative>,
) -> QueryRow {
    // gains: candidate index → (gain, u_after) for pushed candidates that did not fail.
    let gain_of = |ci: usize| gains.get(&ci).map(|g| g.0).unwrap_or(0.0);
    let order = ranker_order(q, scores, gains);
    let picks: Vec<usize> = match (scores, cumulative) {
        (None, Some(c)) if !c.greedy.is_empty() => c.greedy.clone(),
        _ => order.iter().copied().take(3).collect(),
    };
    let mut best_k = [0.0f64; 3];
    let mut best_so_far = f64::NEG_INFINITY;
    for (slot, gk) in best_k.iter_mut().enumerate() {
        if let Some(&ci) = picks.get(slot) {
            best_so_far = best_so_far.max(gain_of(ci));
        }
        *gk = if best_so_far.is_finite() { best_so_far } else { 0.0 };
    }
    let u_before = q.before.union();
    let g = match cumulative {
        Some(c) => c.gains(&picks, u_before),
        None => [Some(best_k[0]), None, None],
    };
    let best = q.candidates.iter().enumerate().map(|(ci, _)| gain_of(ci)).fold(0.0f64, f64::max);
    let u_after_top1 = picks.first().and_then(|ci| gains.get(ci)).map(|g| g.1).unwrap_or(u_before);
    let pushed: Vec<usize> = {
        let mut v: Vec<usize> = gains.keys().copied().collect();
        v.sort_unstable();
        v
    };
    let gvec: Vec<f64> = pushed.iter().map(|&ci| gain_of(ci)).collect();
    let rho_score = scores.and_then(|s| spearman(&pushed.iter().map(|&ci| s[ci]).collect::<Vec<_>>(), &gvec));
    let label = |f: &dyn Fn(&Candidate) -> f64| {
        spearman(&pushed.iter().map(|&ci| f(&q.candidates[ci])).collect::<Vec<_>>(), &gvec)
    };
    QueryRow {
        scene: work.index,
        fruit: q.fruit,
        direction: q.k,
        ranker: name.to_string(),
        u_label: q.u_label,
        u_before,
        candidates: q.candidates.len(),
        pushed: pushed.len(),
        picks: picks.iter().map(|&ci| q.candidates[ci].leaf).collect(),
        gain: g,
        best: best_k,
        best_gain: best,
        efficiency: (best >= MIN_BEST_GAIN).then(|| best_k[0] / best),
        regret: best - best_k[0],
        u_after_top1,
        success: u_after_top1 < SUCCESS_UNION,
        rho_score,
        rho_labels: [label(&|c| c.exclusive), label(&|c| c.mass), label(&|c| c.potential)],
    }
}

pub(super) fn summarize(name: &str, rows: &[&QueryRow]) -> SummaryRow {
    let ci = |v: &[f64]| bootstrap_mean_ci95(v, BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED);
    let gain = std::array::from_fn(|k| ci(&rows.iter().filter_map(|r| r.gain[k]).collect::<Vec<_>>()));
    let best = std::array::from_fn(|k| mean(&rows.iter().map(|r| r.best[k]).collect::<Vec<_>>()));
    let eff: Vec<f64> = rows.iter().filter_map(|r| r.efficiency).collect();
    let rho: Vec<f64> = rows.iter().filter_map(|r| r.rho_score).collect();
    SummaryRow {
        ranker: name.to_string(),
        queries: rows.len(),
        gain,
        best,
        efficiency: ci(&eff),
        efficiency_queries: eff.len(),
        regret: mean(&rows.iter().map(|r| r.regret).collect::<Vec<_>>()),
        success: ci(&rows.iter().map(|r| if r.success { 1.0 } else { 0.0 }).collect::<Vec<_>>()),
        rho_score: mean(&rho),
    }
}

/// Pushes whose leaf hides at least this exclusive share count for [`primitive_figures`].
pub const PRIMITIVE_MIN_EXCLUSIVE: f64 = 0.1;

/// How much of what its leaf alone hides a push reveals: over the clean pushes whose exclusive
/// share is at least [`PRIMITIVE_MIN_EXCLUSIVE`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PrimitiveFigures {
    /// Pushes counted.
    pub pushes: usize,
    /// Σ gain / Σ exclusive (`None` without pushes).
    pub gain_over_exclusive: Option<f64>,
    /// Spearman ρ between gain and exclusive.
    pub spearman: Option<f64>,
    /// Per stop reason that occurs: (reason, pushes, Σ gain / Σ exclusive).
    pub by_stop: Vec<(StopReason, usize, f64)>,
}

/// [`PrimitiveFigures`] of a run's trials (issue 15's target: gain / exclusive ≥ 0.8 and
/// Spearman ≥ 0.8).
pub fn primitive_figures(trials: &[TrialRow]) -> PrimitiveFigures {
    let sel: Vec<&TrialRow> =
        trials.iter().filter(|t| t.failure.is_none() && t.exclusive >= PRIMITIVE_MIN_EXCLUSIVE).collect();
    let ratio = |rows: &[&TrialRow]| {
        let e: f64 = rows.iter().map(|t| t.exclusive).sum();
        (e > 0.0).then(|| rows.iter().map(|t| t.gain).sum::<f64>() / e)
    };
    let by_stop = [StopReason::SweepEnd, StopReason::Clear, StopReason::MaxPush, StopReason::MaxForce]
        .into_iter()
        .filter_map(|r| {
            let rows: Vec<&TrialRow> = sel.iter().copied().filter(|t| t.stop == r).collect();
            ratio(&rows).map(|g| (r, rows.len(), g))
        })
        .collect();
    PrimitiveFigures {
        pushes: sel.len(),
        gain_over_exclusive: ratio(&sel),
        spearman: spearman(
            &sel.iter().map(|t| t.gain).collect::<Vec<_>>(),
            &sel.iter().map(|t| t.exclusive).collect::<Vec<_>>(),
        ),
        by_stop,
    }
}

/// Metrics of `pairs.csv`, in its order: gain@1, gain@3 (cumulative; best@3 where a file
/// written before soft leaves ran cumulative pushes has none) and success (1 or 0) per query.
pub const PAIR_METRICS: [&str; 3] = ["gain@1", "gain@3", "success"];

/// `pairs.csv` rows: every pair of the rankers of `queries` (in `names` order, the sim-oracle
/// last) over their common queries, on [`PAIR_METRICS`] (Δ = a − b; cluster bootstrap over
/// scenes, Wilcoxon signed rank, win / tie / loss, queries for 80 % power:
/// [`crate::metrics::paired`]).
pub fn push_pairs(names: &[String], queries: &[QueryRow]) -> Result<Vec<PairRow>> {
    let rankers: Vec<RankerQueries<(u32, usize), 3>> = names
        .iter()
        .map(|n| RankerQueries {
            ranker: n.clone(),
            queries: queries
                .iter()
                .filter(|q| &q.ranker == n)
                .map(|q| QueryValues {
                    scene: q.scene,
                    query: (q.fruit, q.direction),
                    values: [
                        q.gain[0].unwrap_or(q.best[0]),
                        q.gain[2].unwrap_or(q.best[2]),
                        if q.success { 1.0 } else { 0.0 },
                    ],
                })
                .collect(),
        })
        .collect();
    Ok(pair_rows(&rankers, PAIR_METRICS, &PairedOptions::default())?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn primitive_figures_count_clean_pushes_with_an_exclusive_share() {
        let t = |exclusive: f64, gain: f64, stop: StopReason| TrialRow { exclusive, gain, stop, ..TrialRow::default() };
        let failed = TrialRow { failure: Some("blow-up".into()), ..t(0.5, 0.5, StopReason::Clear) };
        let rows = [
            t(0.5, 0.5, StopReason::Clear),
            t(0.25, 0.125, StopReason::MaxPush),
            t(0.125, 0.0, StopReason::MaxPush),
            t(0.05, 0.05, StopReason::Clear),
            failed,
        ];
        let f = primitive_figures(&rows);
        assert_eq!(f.pushes, 3);
        assert_eq!(f.gain_over_exclusive, Some(0.625 / 0.875));
        assert_eq!(f.spearman, Some(1.0));
        assert_eq!(f.by_stop, vec![(StopReason::Clear, 1, 1.0), (StopReason::MaxPush, 2, 0.125 / 0.375)]);
    }

    #[test]
    fn spearman_handles_ties_and_degenerate_input() {
        assert_eq!(spearman(&[1.0, 2.0, 3.0], &[10.0, 20.0, 30.0]), Some(1.0));
        assert_eq!(spearman(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]), Some(-1.0));
        assert_eq!(spearman(&[1.0, 1.0, 1.0], &[1.0, 2.0, 3.0]), None);
        assert_eq!(spearman(&[1.0, 2.0], &[1.0, 2.0]), None);
        let r = spearman(&[1.0, 2.0, 2.0, 4.0], &[1.0, 3.0, 2.0, 4.0]).unwrap();
        assert!((r - 0.948_683).abs() < 1e-5, "{r}");
    }
}
