//! `sgdor compare-backends`: the same trials under several physics models (Rapier chains,
//! Rapier soft leaves, MuJoCo chains), and how far their results agree.
//!
//! The scenes are loaded, settled and planned once ([`prepare`]); every model then pushes
//! exactly the same plans and is measured by the same re-render, so per-trial differences are
//! differences in the physics alone. Outputs, in the output folder:
//!
//! * `<model>/trials.csv`, `<model>/queries.csv`, `<model>/summary.csv`: each model's run, in
//!   `sgdor push`'s schema (model labels: `rapier-chain`, `rapier-soft`, `mujoco-chain`);
//! * `pairs.csv`: one row per trial and pair of models: both gains and leaf angles and their
//!   differences (b − a), and whether either failed;
//! * `compare.csv`: one row per pair: trials both ran cleanly, mean gains, mean |Δgain|,
//!   Pearson and Spearman correlation of the per-trial gains, the same for the leaf angle, and
//!   Kendall's τ between the two models' orders of the rankers by mean gain@1, and the same τ
//!   over only the ranker pairs at least [`RESOLVED_GAIN_GAP`] apart under both (near-ties
//!   cannot disagree);
//! * `rankers.csv`: one row per ranker: mean gain@1 with its 95 % interval and its place
//!   (1 = best) under each model.

use super::model::PhysicsModel;
use super::trials::{
    PushOptions, PushOutput, TrialRow, prepare, queries_csv, run_model, spearman, summary_csv, trials_csv,
};
use crate::error::{Setting, SettingError};
use crate::util::csv_fields;
use crate::util::csv_rows::{header as header_of, to_csv};
use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::Path;

/// One model's run.
#[derive(Clone, Debug)]
pub struct ModelRun {
    /// The physics model.
    pub model: PhysicsModel,
    /// Its outputs.
    pub output: PushOutput,
}

/// One trial under two models (one row of `pairs.csv`).
#[derive(Clone, Debug, PartialEq)]
pub struct PairRow {
    /// First model's label.
    pub a: String,
    /// Second model's label.
    pub b: String,
    /// Scene index.
    pub scene: u32,
    /// Fruit id.
    pub fruit: u32,
    /// Direction.
    pub direction: usize,
    /// Pushed leaf.
    pub leaf: u32,
    /// Gain under a.
    pub gain_a: f64,
    /// Gain under b.
    pub gain_b: f64,
    /// Largest leaf rotation under a, degrees.
    pub angle_a: f64,
    /// Largest leaf rotation under b, degrees.
    pub angle_b: f64,
    /// Whether the trial failed under a.
    pub failed_a: bool,
    /// Whether the trial failed under b.
    pub failed_b: bool,
}

/// Agreement of two models (one row of `compare.csv`).
#[derive(Clone, Debug, PartialEq)]
pub struct PairSummary {
    /// First model's label.
    pub a: String,
    /// Second model's label.
    pub b: String,
    /// Trials that ran cleanly under both.
    pub trials: usize,
    /// Trials that failed under a / under b.
    pub failures: [usize; 2],
    /// Mean gain under a and b over the clean trials.
    pub mean_gain: [f64; 2],
    /// Mean |gain_b − gain_a|.
    pub mean_abs_gain_diff: f64,
    /// Pearson correlation of the per-trial gains.
    pub gain_pearson: Option<f64>,
    /// Spearman correlation of the per-trial gains.
    pub gain_spearman: Option<f64>,
    /// Mean |angle_b − angle_a|, degrees.
    pub mean_abs_angle_diff: f64,
    /// Pearson correlation of the per-trial leaf angles.
    pub angle_pearson: Option<f64>,
    /// Kendall's τ between the orders of the rankers by mean gain@1 (sim-oracle excluded).
    pub ranker_order_tau: Option<f64>,
    /// Whether the two orders are identical.
    pub same_ranker_order: bool,
    /// Kendall's τ over the ranker pairs whose mean gain@1 differ by at least
    /// [`RESOLVED_GAIN_GAP`] under both models (rankers that nearly tie, e.g. two oracles picking
    /// the same leaf almost always, cannot disagree here); `None` if no pair is resolved.
    pub resolved_order_tau: Option<f64>,
    /// Ranker pairs resolved under both models.
    pub resolved_pairs: usize,
}

/// Smallest difference in mean gain@1 for a pair of rankers to count as ordered (not a tie) in
/// [`PairSummary::resolved_order_tau`].
pub const RESOLVED_GAIN_GAP: f64 = 0.01;

/// Everything a comparison produced.
#[derive(Clone, Debug)]
pub struct Comparison {
    /// Each model's run, in the order asked.
    pub runs: Vec<ModelRun>,
    /// Per trial and pair.
    pub pairs: Vec<PairRow>,
    /// Per pair.
    pub summary: Vec<PairSummary>,
    /// Seconds loading, settling, planning and preparing the models.
    pub setup_seconds: f64,
}

/// Pearson's r; `None` for fewer than 3 pairs or a constant side.
pub fn pearson(x: &[f64], y: &[f64]) -> Option<f64> {
    if x.len() != y.len() || x.len() < 3 {
        return None;
    }
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
        syy += (b - my) * (b - my);
    }
    (sxx > 0.0 && syy > 0.0).then(|| sxy / (sxx * syy).sqrt())
}

/// Kendall's τ-a between two orderings of the same items (each a list of item names, best
/// first); `None` for fewer than 2 common items.
pub fn kendall_tau(a: &[String], b: &[String]) -> Option<f64> {
    let pos_b: HashMap<&String, usize> = b.iter().enumerate().map(|(i, x)| (x, i)).collect();
    let common: Vec<usize> = a.iter().filter_map(|x| pos_b.get(x).copied()).collect();
    let n = common.len();
    if n < 2 {
        return None;
    }
    let mut s = 0i64;
    for i in 0..n {
        for j in i + 1..n {
            s += if common[i] < common[j] { 1 } else { -1 };
        }
    }
    Some(s as f64 / (n * (n - 1) / 2) as f64)
}

/// Mean gain@1 per ranker (sim-oracle excluded).
fn ranker_gains(out: &PushOutput) -> HashMap<String, f64> {
    out.summary
        .iter()
        .filter(|r| r.ranker != super::trials::SIM_ORACLE)
        .map(|r| (r.ranker.clone(), r.gain[0].map(|m| m.mean).unwrap_or(0.0)))
        .collect()
}

/// Kendall's τ between two models' ranker gains over the pairs separated by at least `gap`
/// under both, with the number of such pairs.
pub fn resolved_tau(a: &HashMap<String, f64>, b: &HashMap<String, f64>, gap: f64) -> (Option<f64>, usize) {
    let mut names: Vec<&String> = a.keys().filter(|k| b.contains_key(*k)).collect();
    names.sort();
    let (mut s, mut n) = (0i64, 0usize);
    for i in 0..names.len() {
        for j in i + 1..names.len() {
            let da = a[names[i]] - a[names[j]];
            let db = b[names[i]] - b[names[j]];
            if da.abs() >= gap && db.abs() >= gap {
                n += 1;
                s += if (da > 0.0) == (db > 0.0) { 1 } else { -1 };
            }
        }
    }
    ((n > 0).then(|| s as f64 / n as f64), n)
}

/// Rankers (sim-oracle excluded) ordered by mean gain@1, best first; ties by name.
pub fn ranker_order(out: &PushOutput) -> Vec<String> {
    let mut v: Vec<(String, f64)> = out
        .summary
        .iter()
        .filter(|r| r.ranker != super::trials::SIM_ORACLE)
        .map(|r| (r.ranker.clone(), r.gain[0].map(|m| m.mean).unwrap_or(0.0)))
        .collect();
    v.sort_by(|x, y| y.1.total_cmp(&x.1).then_with(|| x.0.cmp(&y.0)));
    v.into_iter().map(|x| x.0).collect()
}

fn key(t: &TrialRow) -> (u32, u32, usize, u32) {
    (t.scene, t.fruit, t.direction, t.leaf)
}

/// Pairs the trials of two runs (same plans, so the same trial keys in the same order).
pub fn pair_rows(a: &ModelRun, b: &ModelRun) -> Result<Vec<PairRow>> {
    let ib: HashMap<_, &TrialRow> = b.output.trials.iter().map(|t| (key(t), t)).collect();
    let mut rows = Vec::with_capacity(a.output.trials.len());
    for ta in &a.output.trials {
        let tb = ib.get(&key(ta)).with_context(|| {
            format!("trial {:?} ran under {} but not under {}", key(ta), a.model.label(), b.model.label())
        })?;
        rows.push(PairRow {
            a: a.model.label(),
            b: b.model.label(),
            scene: ta.scene,
            fruit: ta.fruit,
            direction: ta.direction,
            leaf: ta.leaf,
            gain_a: ta.gain,
            gain_b: tb.gain,
            angle_a: ta.max_joint_deg,
            angle_b: tb.max_joint_deg,
            failed_a: ta.failure.is_some(),
            failed_b: tb.failure.is_some(),
        });
    }
    Ok(rows)
}

/// The agreement of two runs from their paired trials.
pub fn pair_summary(a: &ModelRun, b: &ModelRun, rows: &[PairRow]) -> PairSummary {
    let clean: Vec<&PairRow> = rows.iter().filter(|r| !r.failed_a && !r.failed_b).collect();
    let ga: Vec<f64> = clean.iter().map(|r| r.gain_a).collect();
    let gb: Vec<f64> = clean.iter().map(|r| r.gain_b).collect();
    let aa: Vec<f64> = clean.iter().map(|r| r.angle_a).collect();
    let ab: Vec<f64> = clean.iter().map(|r| r.angle_b).collect();
    let mean = |v: &[f64]| if v.is_empty() { 0.0 } else { v.iter().sum::<f64>() / v.len() as f64 };
    let (oa, ob) = (ranker_order(&a.output), ranker_order(&b.output));
    let (resolved_order_tau, resolved_pairs) =
        resolved_tau(&ranker_gains(&a.output), &ranker_gains(&b.output), RESOLVED_GAIN_GAP);
    PairSummary {
        a: a.model.label(),
        b: b.model.label(),
        trials: clean.len(),
        failures: [rows.iter().filter(|r| r.failed_a).count(), rows.iter().filter(|r| r.failed_b).count()],
        mean_gain: [mean(&ga), mean(&gb)],
        mean_abs_gain_diff: mean(&clean.iter().map(|r| (r.gain_b - r.gain_a).abs()).collect::<Vec<_>>()),
        gain_pearson: pearson(&ga, &gb),
        gain_spearman: spearman(&ga, &gb),
        mean_abs_angle_diff: mean(&clean.iter().map(|r| (r.angle_b - r.angle_a).abs()).collect::<Vec<_>>()),
        angle_pearson: pearson(&aa, &ab),
        ranker_order_tau: kendall_tau(&oa, &ob),
        same_ranker_order: oa == ob,
        resolved_order_tau,
        resolved_pairs,
    }
}

/// Runs the same trials under each of `models`. Nothing is written.
pub fn compare_models(opts: &PushOptions, models: &[PhysicsModel]) -> Result<Comparison> {
    let mut uniq: Vec<PhysicsModel> = Vec::new();
    for m in models {
        if uniq.contains(m) {
            return Err(SettingError::new(Setting::PhysicsModels, format!("{} is named twice", m.label())).into());
        }
        uniq.push(*m);
    }
    if uniq.len() < 2 {
        return Err(SettingError::new(Setting::PhysicsModels, "name at least two physics models to compare").into());
    }
    let prepared = prepare(opts, &uniq)?;
    let mut runs = Vec::new();
    for &m in &uniq {
        runs.push(ModelRun {
            model: m,
            output: run_model(opts, &prepared, m).with_context(|| format!("model {}", m.label()))?,
        });
    }
    let mut pairs = Vec::new();
    let mut summary = Vec::new();
    for i in 0..runs.len() {
        for j in i + 1..runs.len() {
            let rows = pair_rows(&runs[i], &runs[j])?;
            summary.push(pair_summary(&runs[i], &runs[j], &rows));
            pairs.extend(rows);
        }
    }
    Ok(Comparison { runs, pairs, summary, setup_seconds: prepared.setup_seconds })
}

/// One row of `pairs.csv`: a [`PairRow`] with the differences b − a.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PairRecord {
    /// First model's label.
    pub model_a: String,
    /// Second model's label.
    pub model_b: String,
    /// Scene index.
    pub scene: u32,
    /// Fruit id.
    pub fruit: u32,
    /// Direction.
    pub direction: usize,
    /// Pushed leaf.
    pub leaf: u32,
    /// Gain under a.
    #[serde(with = "csv_fields::fixed6")]
    pub gain_a: f64,
    /// Gain under b.
    #[serde(with = "csv_fields::fixed6")]
    pub gain_b: f64,
    /// gain_b − gain_a.
    #[serde(with = "csv_fields::fixed6")]
    pub gain_diff: f64,
    /// Largest leaf rotation under a, degrees.
    #[serde(with = "csv_fields::fixed3")]
    pub angle_a: f64,
    /// Under b.
    #[serde(with = "csv_fields::fixed3")]
    pub angle_b: f64,
    /// angle_b − angle_a.
    #[serde(with = "csv_fields::fixed3")]
    pub angle_diff: f64,
    /// Whether the trial failed under a.
    #[serde(with = "csv_fields::bit")]
    pub failed_a: bool,
    /// Under b.
    #[serde(with = "csv_fields::bit")]
    pub failed_b: bool,
}

impl From<&PairRow> for PairRecord {
    fn from(r: &PairRow) -> Self {
        Self {
            model_a: r.a.clone(),
            model_b: r.b.clone(),
            scene: r.scene,
            fruit: r.fruit,
            direction: r.direction,
            leaf: r.leaf,
            gain_a: r.gain_a,
            gain_b: r.gain_b,
            gain_diff: r.gain_b - r.gain_a,
            angle_a: r.angle_a,
            angle_b: r.angle_b,
            angle_diff: r.angle_b - r.angle_a,
            failed_a: r.failed_a,
            failed_b: r.failed_b,
        }
    }
}

/// One row of `compare.csv`: a [`PairSummary`] with its pairs of values spread over `_a`/`_b`
/// columns.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CompareRecord {
    /// First model's label.
    pub model_a: String,
    /// Second model's label.
    pub model_b: String,
    /// Trials clean under both.
    pub trials: usize,
    /// Trials that failed under a.
    pub failures_a: usize,
    /// Under b.
    pub failures_b: usize,
    /// Mean gain under a over the clean trials.
    #[serde(with = "csv_fields::fixed6")]
    pub mean_gain_a: f64,
    /// Under b.
    #[serde(with = "csv_fields::fixed6")]
    pub mean_gain_b: f64,
    /// Mean |gain_b − gain_a|.
    #[serde(with = "csv_fields::fixed6")]
    pub mean_abs_gain_diff: f64,
    /// Pearson r of the per-trial gains.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub gain_pearson: Option<f64>,
    /// Spearman ρ of the per-trial gains.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub gain_spearman: Option<f64>,
    /// Mean |angle_b − angle_a|, degrees.
    #[serde(with = "csv_fields::fixed3")]
    pub mean_abs_angle_diff: f64,
    /// Pearson r of the per-trial leaf angles.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub angle_pearson: Option<f64>,
    /// Kendall's τ between the ranker orders.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub ranker_order_tau: Option<f64>,
    /// Whether the orders are identical.
    #[serde(with = "csv_fields::bit")]
    pub same_ranker_order: bool,
    /// τ over the resolved ranker pairs.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub resolved_order_tau: Option<f64>,
    /// Ranker pairs resolved under both.
    pub resolved_pairs: usize,
}

impl From<&PairSummary> for CompareRecord {
    fn from(r: &PairSummary) -> Self {
        Self {
            model_a: r.a.clone(),
            model_b: r.b.clone(),
            trials: r.trials,
            failures_a: r.failures[0],
            failures_b: r.failures[1],
            mean_gain_a: r.mean_gain[0],
            mean_gain_b: r.mean_gain[1],
            mean_abs_gain_diff: r.mean_abs_gain_diff,
            gain_pearson: r.gain_pearson,
            gain_spearman: r.gain_spearman,
            mean_abs_angle_diff: r.mean_abs_angle_diff,
            angle_pearson: r.angle_pearson,
            ranker_order_tau: r.ranker_order_tau,
            same_ranker_order: r.same_ranker_order,
            resolved_order_tau: r.resolved_order_tau,
            resolved_pairs: r.resolved_pairs,
        }
    }
}

/// One model's columns in a row of `rankers.csv` (named `MODEL_gain1`, `MODEL_gain1_lo`, …).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ModelPlace {
    /// Mean gain@1 under the model.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub gain1: Option<f64>,
    /// Its 95 % interval, low end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub gain1_lo: Option<f64>,
    /// High end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub gain1_hi: Option<f64>,
    /// The ranker's place by mean gain@1 (1 = best; none for the sim-oracle).
    pub place: Option<usize>,
}

/// `pairs.csv`.
pub fn pairs_csv(rows: &[PairRow]) -> Result<Vec<u8>> {
    to_csv(&rows.iter().map(PairRecord::from).collect::<Vec<_>>())
}

/// `compare.csv`.
pub fn compare_csv(rows: &[PairSummary]) -> Result<Vec<u8>> {
    to_csv(&rows.iter().map(CompareRecord::from).collect::<Vec<_>>())
}

/// `rankers.csv`: per ranker, gain@1 (mean, interval) and place under each model: the column
/// `ranker`, then one [`ModelPlace`] per model, its columns prefixed by the model's label.
pub fn rankers_csv(runs: &[ModelRun]) -> Result<Vec<u8>> {
    let mut header = vec!["ranker".to_string()];
    let columns = header_of::<ModelPlace>()?;
    for r in runs {
        let l = r.model.label();
        header.extend(columns.iter().map(|c| format!("{l}_{c}")));
    }
    let mut w = csv::WriterBuilder::new().has_headers(false).from_writer(Vec::new());
    w.write_record(&header)?;
    let orders: Vec<Vec<String>> = runs.iter().map(|r| ranker_order(&r.output)).collect();
    for s in runs.first().map(|f| f.output.summary.as_slice()).unwrap_or_default() {
        let places: Vec<ModelPlace> = runs
            .iter()
            .zip(&orders)
            .map(|(r, order)| {
                let m = r.output.summary.iter().find(|x| x.ranker == s.ranker).and_then(|x| x.gain[0]);
                ModelPlace {
                    gain1: m.map(|m| m.mean),
                    gain1_lo: m.map(|m| m.lo),
                    gain1_hi: m.map(|m| m.hi),
                    place: order.iter().position(|x| *x == s.ranker).map(|p| p + 1),
                }
            })
            .collect();
        w.serialize((&s.ranker, &places))?;
    }
    w.into_inner().map_err(|e| anyhow::anyhow!("{e}"))
}

/// Writes every CSV of a comparison into `out` (created if missing), committed together; an
/// existing file is replaced only when it is the same kind of sgdor CSV.
pub fn write_comparison(out: &Path, c: &Comparison) -> Result<()> {
    let mut staged = crate::util::staged::StagedFiles::new();
    for r in &c.runs {
        let d = out.join(r.model.label());
        staged.stage_csv(&d.join("trials.csv"), &trials_csv(&r.output.trials)?)?;
        staged.stage_csv(&d.join("queries.csv"), &queries_csv(&r.output.queries)?)?;
        staged.stage_csv(&d.join("summary.csv"), &summary_csv(&r.output.summary, &r.output.correlations)?)?;
    }
    staged.stage_csv(&out.join("pairs.csv"), &pairs_csv(&c.pairs)?)?;
    staged.stage_csv(&out.join("rankers.csv"), &rankers_csv(&c.runs)?)?;
    staged.stage_csv(&out.join("compare.csv"), &compare_csv(&c.summary)?)?;
    staged.commit()
}

/// The comparison as terminal tables.
pub fn comparison_table(c: &Comparison) -> String {
    let f = |x: Option<f64>| x.map(|v| format!("{v:.3}")).unwrap_or_else(|| "-".into());
    let mut s = format!("{:<20}", "gain@1");
    for r in &c.runs {
        s += &format!(" {:>22}", r.model.label());
    }
    s += "\n";
    if let Some(first) = c.runs.first() {
        for row in &first.output.summary {
            s += &format!("{:<20}", row.ranker);
            for r in &c.runs {
                let m = r.output.summary.iter().find(|x| x.ranker == row.ranker).and_then(|x| x.gain[0]);
                s += &format!(
                    " {:>22}",
                    m.map(|m| format!("{:.3} [{:.3},{:.3}]", m.mean, m.lo, m.hi)).unwrap_or_else(|| "-".into())
                );
            }
            s += "\n";
        }
    }
    for r in &c.runs {
        s += &format!(
            "{}: {} trials in {:.1} s ({:.1} trials/s), {} failed; settled scenes {:.3} mm (mean vertex displacement) from the labelled geometry; ranker order {}\n",
            r.model.label(),
            r.output.trials.len(),
            r.output.trial_seconds,
            r.output.trials.len() as f64 / r.output.trial_seconds.max(1e-9),
            r.output.failures,
            1000.0 * r.output.settle.iter().map(|(_, s)| s.mean_displacement).sum::<f64>()
                / r.output.settle.len().max(1) as f64,
            ranker_order(&r.output).join(" > ")
        );
    }
    for p in &c.summary {
        s += &format!(
            "{} vs {}: {} clean trials, mean gain {:.3} vs {:.3}, mean |Δgain| {:.3}, gain r {} (Spearman {}), mean |Δangle| {:.1}°, angle r {}, ranker-order τ {}{}, τ over the {} ranker pairs {:.2} apart under both: {}\n",
            p.a,
            p.b,
            p.trials,
            p.mean_gain[0],
            p.mean_gain[1],
            p.mean_abs_gain_diff,
            f(p.gain_pearson),
            f(p.gain_spearman),
            p.mean_abs_angle_diff,
            f(p.angle_pearson),
            f(p.ranker_order_tau),
            if p.same_ranker_order { " (same order)" } else { "" },
            p.resolved_pairs,
            RESOLVED_GAIN_GAP,
            f(p.resolved_order_tau)
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::util::csv_rows::assert_round_trip;

    #[test]
    fn comparison_rows_round_trip() {
        let p = PairRow {
            a: "rapier-chain".into(),
            b: "mujoco-chain".into(),
            scene: 0,
            fruit: 5,
            direction: 9,
            leaf: 14,
            gain_a: 0.25,
            gain_b: 0.125,
            angle_a: 10.5,
            angle_b: 12.75,
            failed_a: false,
            failed_b: true,
        };
        let r = PairRecord::from(&p);
        assert_eq!((r.gain_diff, r.angle_diff), (-0.125, 2.25));
        assert_round_trip(&[r]);
        let s = PairSummary {
            a: "rapier-chain".into(),
            b: "rapier-soft".into(),
            trials: 8,
            failures: [0, 1],
            mean_gain: [0.125, 0.0625],
            mean_abs_gain_diff: 0.0625,
            gain_pearson: Some(0.5),
            gain_spearman: None,
            mean_abs_angle_diff: 3.5,
            angle_pearson: Some(-0.25),
            ranker_order_tau: Some(1.0),
            same_ranker_order: true,
            resolved_order_tau: None,
            resolved_pairs: 0,
        };
        assert_round_trip(&[CompareRecord::from(&s)]);
        let place = ModelPlace { gain1: Some(0.25), gain1_lo: Some(0.125), gain1_hi: Some(0.375), place: Some(2) };
        assert_round_trip(&[place, ModelPlace::default()]);
    }

    #[test]
    fn pearson_and_kendall_on_hand_cases() {
        assert_eq!(pearson(&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.0]), Some(1.0));
        assert_eq!(pearson(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]), Some(-1.0));
        assert_eq!(pearson(&[1.0, 1.0, 1.0], &[3.0, 2.0, 1.0]), None);
        let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
        assert_eq!(kendall_tau(&s(&["a", "b", "c"]), &s(&["a", "b", "c"])), Some(1.0));
        assert_eq!(kendall_tau(&s(&["a", "b", "c"]), &s(&["c", "b", "a"])), Some(-1.0));
        // One swapped pair of three: (2 − 1) / 3.
        assert!((kendall_tau(&s(&["a", "b", "c"]), &s(&["b", "a", "c"])).unwrap() - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(kendall_tau(&s(&["a"]), &s(&["a"])), None);
        // Near-ties do not count: a/b swap within the gap, c is far below both.
        let g = |v: &[(&str, f64)]| v.iter().map(|(k, x)| (k.to_string(), *x)).collect::<HashMap<_, _>>();
        let (a, b) = (g(&[("a", 0.120), ("b", 0.119), ("c", 0.02)]), g(&[("a", 0.118), ("b", 0.119), ("c", 0.01)]));
        assert_eq!(resolved_tau(&a, &b, 0.01), (Some(1.0), 2));
        let c = g(&[("a", 0.01), ("b", 0.119), ("c", 0.2)]);
        assert_eq!(resolved_tau(&a, &c, 0.01), (Some(-1.0), 2));
        assert_eq!(resolved_tau(&a, &a, 0.5), (None, 0));
    }
}
