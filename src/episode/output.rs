//! Outputs of an episode run: `episodes.csv` (one row per push), `summary.csv` (per ranker:
//! success@1..N, pushes-to-reveal, final union, peak force, with 95 % intervals that resample
//! whole scenes), `pairs.csv` (paired statistics between rankers) and the terminal table.

use super::{Episode, EpisodeStop};
use crate::metrics::paired::{
    PairRow, PairedOptions, PairedSample, QueryValues, RankerQueries, cluster_bootstrap_means, pair_rows,
};
use crate::metrics::{Estimate, MeanInterval};
use crate::util::csv_fields;
use crate::util::csv_rows::to_csv;
use crate::util::text_table::{Align, TextTable};
use anyhow::Result;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Resamples of the scene bootstrap.
pub const BOOTSTRAP_RESAMPLES: usize = 2000;
/// Seed of the scene bootstrap (one for every ranker and figure: common random numbers).
pub const BOOTSTRAP_SEED: u64 = 0x0E91_50DE_5EED;
/// The metrics of `pairs.csv`: success (revealed within N pushes, 1 or 0) and pushes-to-reveal
/// (failures counted as N + 1; lower is better).
pub const PAIR_METRICS: [&str; 2] = ["success", "pushes-to-reveal"];

/// One row of `episodes.csv`: one push of one episode.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StepRow {
    /// Ranker (or `greedy-sim`).
    pub ranker: String,
    /// What the rankers saw (`complete` or the observation's name).
    pub observation: String,
    /// Scene index.
    pub scene: u32,
    /// Fruit id.
    pub fruit: u32,
    /// Direction index.
    pub direction: usize,
    /// Push number, 1-based.
    pub step: usize,
    /// Pushed leaf.
    pub leaf: u32,
    /// U before the push.
    #[serde(with = "csv_fields::fixed6")]
    pub u_before: f64,
    /// U after it (finger holding).
    #[serde(with = "csv_fields::fixed6")]
    pub u_after: f64,
    /// u_before − u_after.
    #[serde(with = "csv_fields::fixed6")]
    pub gain: f64,
    /// Peak contact force of the finger on the pushed leaf, newtons.
    #[serde(with = "csv_fields::fixed6")]
    pub peak_force_n: f64,
    /// Why the finger stopped (`clear`, `max-push`, `max-force`; empty when it did not push).
    pub push_stop: String,
    /// On the episode's last row: why it ended (`revealed`, `max-pushes`, `no-candidate`).
    pub stop: String,
    /// Why the push did nothing, empty for a clean push.
    pub failure: String,
}

/// One row of `outcomes.csv`: one episode, also one that ended without a push (which has no
/// row in `episodes.csv`). The summary and the pairs are computed from these, in a run and when
/// a sweep pools its cells.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct OutcomeRow {
    /// Ranker (or `greedy-sim`).
    pub ranker: String,
    /// What the rankers saw (`complete` or the observation's name).
    pub observation: String,
    /// Scene index.
    pub scene: u32,
    /// Fruit id.
    pub fruit: u32,
    /// Direction index.
    pub direction: usize,
    /// U of the settled state.
    #[serde(with = "csv_fields::fixed6")]
    pub u_start: f64,
    /// Pushes made.
    pub pushes: usize,
    /// Why it ended (`revealed`, `max-pushes`, `no-candidate`).
    pub stop: String,
    /// U at the end.
    #[serde(with = "csv_fields::fixed6")]
    pub u_final: f64,
    /// The largest peak force over its pushes, newtons.
    #[serde(with = "csv_fields::fixed6")]
    pub peak_force_n: f64,
}

impl OutcomeRow {
    /// The outcome of `e`, seen through `observation`.
    pub fn of(e: &Episode, observation: &str) -> Self {
        Self {
            ranker: e.ranker.clone(),
            observation: observation.to_string(),
            scene: e.scene,
            fruit: e.fruit,
            direction: e.direction,
            u_start: e.u_start,
            pushes: e.steps.len(),
            stop: e.stop.name().to_string(),
            u_final: e.u_final(),
            peak_force_n: e.peak_force(),
        }
    }

    /// Whether the fruit was revealed.
    pub fn revealed(&self) -> bool {
        self.stop == EpisodeStop::Revealed.name()
    }

    /// Pushes to reveal with failures counted as `max_pushes` + 1.
    pub fn pushes_value(&self, max_pushes: usize) -> f64 {
        if self.revealed() { self.pushes as f64 } else { (max_pushes + 1) as f64 }
    }
}

/// Per picker in `names`, the figures of `summary.csv` over `outcomes`, each with the cluster
/// (a scene; in a sweep a (cell, scene)) its interval resamples.
pub fn summary_rows(names: &[String], outcomes: &[(u32, &OutcomeRow)], max_pushes: usize) -> Vec<SummaryRow> {
    names
        .iter()
        .map(|n| {
            let eps: Vec<(u32, &OutcomeRow)> = outcomes.iter().filter(|(_, o)| &o.ranker == n).copied().collect();
            let of =
                |f: &dyn Fn(&OutcomeRow) -> f64| -> Vec<(u32, f64)> { eps.iter().map(|(c, o)| (*c, f(o))).collect() };
            SummaryRow {
                ranker: n.clone(),
                episodes: eps.len(),
                success: (1..=max_pushes)
                    .map(|j| scene_interval(&of(&|o| (o.revealed() && o.pushes <= j) as u8 as f64)))
                    .collect(),
                pushes_to_reveal: scene_interval(&of(&|o| o.pushes_value(max_pushes))),
                final_union: scene_interval(&of(&|o| o.u_final)),
                peak_force: scene_interval(&of(&|o| o.peak_force_n)),
            }
        })
        .collect()
}

/// Paired statistics ([`PAIR_METRICS`]) between the pickers in `names` over `outcomes`, each
/// with its cluster and its query key within the cluster's pairing.
pub fn outcome_pairs<Q>(names: &[String], outcomes: &[(u32, Q, &OutcomeRow)], max_pushes: usize) -> Result<Vec<PairRow>>
where
    Q: Ord + Copy + std::fmt::Debug + Sync,
{
    let rankers: Vec<RankerQueries<Q, 2>> = names
        .iter()
        .map(|n| RankerQueries {
            ranker: n.clone(),
            queries: outcomes
                .iter()
                .filter(|(_, _, o)| &o.ranker == n)
                .map(|(c, q, o)| QueryValues {
                    scene: *c,
                    query: *q,
                    values: [o.revealed() as u8 as f64, o.pushes_value(max_pushes)],
                })
                .collect(),
        })
        .collect();
    Ok(pair_rows(&rankers, PAIR_METRICS, &PairedOptions::default())?)
}

/// Per ranker: the episode figures.
#[derive(Clone, Debug, PartialEq)]
pub struct SummaryRow {
    /// Ranker.
    pub ranker: String,
    /// Episodes.
    pub episodes: usize,
    /// success@j for j = 1..N: share of episodes revealed within j pushes.
    pub success: Vec<Option<MeanInterval>>,
    /// Mean pushes to reveal, failures counted as N + 1.
    pub pushes_to_reveal: Option<MeanInterval>,
    /// Mean U at the end.
    pub final_union: Option<MeanInterval>,
    /// Mean of the episodes' largest peak force, newtons.
    pub peak_force: Option<MeanInterval>,
}

/// What a run produced.
#[derive(Clone, Debug)]
pub struct EpisodeOutput {
    /// Pickers in order (`greedy-sim` last).
    pub names: Vec<String>,
    /// What the rankers saw.
    pub observation: String,
    /// N.
    pub max_pushes: usize,
    /// Every episode, sorted by (ranker order, scene, fruit, direction).
    pub episodes: Vec<Episode>,
    /// Queries left out because the settled view already shows U < 0.25 (no push needed).
    pub revealed_at_start: usize,
    /// Per picker.
    pub summary: Vec<SummaryRow>,
    /// Paired statistics.
    pub pairs: Vec<PairRow>,
    /// Seconds the episodes took.
    pub seconds: f64,
}

/// Mean of `values` (paired with their scenes) with a 95 % interval resampling whole scenes.
pub fn scene_interval(values: &[(u32, f64)]) -> Option<MeanInterval> {
    let samples: Vec<PairedSample> = values.iter().map(|&(scene, a)| PairedSample { scene, a, b: 0.0 }).collect();
    let mut means = cluster_bootstrap_means(&samples, BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED)?;
    means.sort_by(f64::total_cmp);
    let mean = values.iter().map(|v| v.1).sum::<f64>() / values.len() as f64;
    Some(MeanInterval {
        mean,
        lo: crate::metrics::bootstrap::quantile_sorted(&means, 0.025),
        hi: crate::metrics::bootstrap::quantile_sorted(&means, 0.975),
    })
}

/// Sorts the episodes, drops the ones revealed before any push, and computes the summary and
/// the pairs.
pub fn summarize(
    names: Vec<String>,
    mut episodes: Vec<Episode>,
    max_pushes: usize,
    observation: Option<String>,
    seconds: f64,
) -> Result<EpisodeOutput> {
    let order = |n: &str| names.iter().position(|x| x == n).unwrap_or(usize::MAX);
    episodes.sort_by(|a, b| {
        order(&a.ranker)
            .cmp(&order(&b.ranker))
            .then(a.scene.cmp(&b.scene))
            .then(a.fruit.cmp(&b.fruit))
            .then(a.direction.cmp(&b.direction))
    });
    let before = episodes.len();
    episodes.retain(|e| !(e.steps.is_empty() && e.stop == EpisodeStop::Revealed));
    let revealed_at_start = (before - episodes.len()) / names.len().max(1);
    let observation = observation.unwrap_or_else(|| crate::observe::run::COMPLETE_CLOUD.to_string());
    let outcomes: Vec<OutcomeRow> = episodes.iter().map(|e| OutcomeRow::of(e, &observation)).collect();
    let clustered: Vec<(u32, &OutcomeRow)> = outcomes.iter().map(|o| (o.scene, o)).collect();
    let summary = summary_rows(&names, &clustered, max_pushes);
    let keyed: Vec<(u32, (u32, usize), &OutcomeRow)> =
        outcomes.iter().map(|o| (o.scene, (o.fruit, o.direction), o)).collect();
    let pairs = outcome_pairs(&names, &keyed, max_pushes)?;
    Ok(EpisodeOutput { names, observation, max_pushes, episodes, revealed_at_start, summary, pairs, seconds })
}

/// The rows of `episodes.csv`.
pub fn step_rows(out: &EpisodeOutput) -> Vec<StepRow> {
    let mut rows = Vec::new();
    for e in &out.episodes {
        for (i, s) in e.steps.iter().enumerate() {
            rows.push(StepRow {
                ranker: e.ranker.clone(),
                observation: out.observation.clone(),
                scene: e.scene,
                fruit: e.fruit,
                direction: e.direction,
                step: s.step,
                leaf: s.leaf,
                u_before: s.u_before,
                u_after: s.u_after,
                gain: s.u_before - s.u_after,
                peak_force_n: s.peak_force_n,
                push_stop: s.push_stop.map(|p| p.name().to_string()).unwrap_or_default(),
                stop: if i + 1 == e.steps.len() { e.stop.name().to_string() } else { String::new() },
                failure: s.failure.clone().unwrap_or_default(),
            });
        }
    }
    rows
}

/// `episodes.csv`. An episode that ended with no push (no candidate seen) has no row; its
/// ranker's figures in `summary.csv` still count it.
pub fn episodes_csv(out: &EpisodeOutput) -> Result<Vec<u8>> {
    to_csv(&step_rows(out))
}

fn push_interval(record: &mut Vec<String>, m: &Option<MeanInterval>) {
    match m {
        Some(m) => record.extend([m.mean, m.lo, m.hi].map(|v| format!("{v:.6}"))),
        None => record.extend(std::iter::repeat_n(String::new(), 3)),
    }
}

/// `summary.csv`: one row per picker; every figure as mean, ci_lo, ci_hi.
pub fn summary_csv(out: &EpisodeOutput) -> Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut header = vec!["ranker".to_string(), "observation".into(), "max_pushes".into(), "episodes".into()];
    let figures: Vec<String> = (1..=out.max_pushes)
        .map(|j| format!("success@{j}"))
        .chain(["pushes_to_reveal".into(), "final_union".into(), "peak_force_n".into()])
        .collect();
    for f in &figures {
        header.extend([f.clone(), format!("{f}_ci_lo"), format!("{f}_ci_hi")]);
    }
    w.write_record(&header)?;
    for r in &out.summary {
        let mut rec =
            vec![r.ranker.clone(), out.observation.clone(), out.max_pushes.to_string(), r.episodes.to_string()];
        for s in &r.success {
            push_interval(&mut rec, s);
        }
        push_interval(&mut rec, &r.pushes_to_reveal);
        push_interval(&mut rec, &r.final_union);
        push_interval(&mut rec, &r.peak_force);
        w.write_record(&rec)?;
    }
    w.into_inner().map_err(|e| anyhow::anyhow!("{e}"))
}

/// `outcomes.csv`: one row per episode.
pub fn outcomes_csv(out: &EpisodeOutput) -> Result<Vec<u8>> {
    to_csv(&out.episodes.iter().map(|e| OutcomeRow::of(e, &out.observation)).collect::<Vec<_>>())
}

/// `pairs.csv`.
pub fn pairs_csv(out: &EpisodeOutput) -> Result<Vec<u8>> {
    to_csv(&out.pairs)
}

/// Per picker: success@0..N as chart points (success@0 = 0: every episode starts hidden).
pub fn success_curves(out: &EpisodeOutput) -> Vec<(String, Vec<Option<Estimate>>)> {
    out.summary
        .iter()
        .map(|r| {
            let mut v = vec![Some(Estimate { label: "0".into(), mean: 0.0, lo: 0.0, hi: 0.0 })];
            v.extend(
                r.success
                    .iter()
                    .enumerate()
                    .map(|(j, m)| m.map(|m| Estimate { label: (j + 1).to_string(), mean: m.mean, lo: m.lo, hi: m.hi })),
            );
            (r.ranker.clone(), v)
        })
        .collect()
}

/// The summary as a terminal table, then the separated pairs.
pub fn summary_table(out: &EpisodeOutput) -> String {
    let ci = |m: &Option<MeanInterval>| {
        m.map(|m| format!("{:.3} [{:.3},{:.3}]", m.mean, m.lo, m.hi)).unwrap_or_else(|| "-".into())
    };
    let mut cols: Vec<(String, Align)> = vec![("ranker".into(), Align::Left), ("episodes".into(), Align::Right)];
    for j in 1..=out.max_pushes {
        cols.push((format!("success@{j}"), Align::Right));
    }
    cols.extend([
        ("pushes".to_string(), Align::Right),
        ("final U".to_string(), Align::Right),
        ("peak N".to_string(), Align::Right),
    ]);
    let refs: Vec<(&str, Align)> = cols.iter().map(|(n, a)| (n.as_str(), *a)).collect();
    let mut t = TextTable::new(&refs);
    for r in &out.summary {
        let mut row = vec![r.ranker.clone(), r.episodes.to_string()];
        row.extend(r.success.iter().map(ci));
        row.extend([ci(&r.pushes_to_reveal), ci(&r.final_union), ci(&r.peak_force)]);
        t.row(row);
    }
    let mut s = t.render();
    let separated = crate::metrics::paired::separated_pairs(&out.pairs);
    if !separated.is_empty() {
        s +=
            &format!("paired (pairs.csv; for pushes-to-reveal lower is better): {} separated rows:\n", separated.len());
        for l in separated {
            s += &format!("  {l}\n");
        }
    }
    s += &format!(
        "{} episodes seen through `{}`; {} queries left out as revealed before any push\n",
        out.episodes.len(),
        out.observation,
        out.revealed_at_start
    );
    s
}

/// Writes `episodes.csv`, `summary.csv` and `pairs.csv` into `out_dir`, committed together; an
/// existing file is replaced only when it is the same kind of sgdor CSV.
pub fn write_outputs(out_dir: &Path, out: &EpisodeOutput) -> Result<()> {
    let mut staged = crate::util::staged::StagedFiles::new();
    staged.stage_csv(&out_dir.join("episodes.csv"), &episodes_csv(out)?)?;
    staged.stage_csv(&out_dir.join("outcomes.csv"), &outcomes_csv(out)?)?;
    staged.stage_csv(&out_dir.join("summary.csv"), &summary_csv(out)?)?;
    staged.stage_csv(&out_dir.join("pairs.csv"), &pairs_csv(out)?)?;
    staged.commit()
}
