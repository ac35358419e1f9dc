//! `sgdor eval`: ranking and union metrics of rankers on a dataset split, as CSV.

use super::{GraphScores, Ranker, Ranking, SceneInput};
use crate::dataset::manifest::read_manifest;
use crate::dataset::scene_file::{read_labels, read_push_labels};
use crate::dataset::{ObservedScene, SplitChoice, check_observations, load_scene, scene_dir_name};
use crate::error::{Setting, SettingError};
use crate::graph::nodes::{ground_truth_class, nodes_from_cloud};
use crate::metrics::{
    RankedCandidate, RankingSummary, edge_exist_f1, evaluate_query, mae_vec3, mass_at_k, occl_dir_f1, predicted_order,
    union_mae,
};
use crate::occlusion::{FruitLabels, K, LabelVariant, LeafLabels, SceneLabels};
use crate::util::csv_fields;
use crate::util::csv_rows::to_csv;
use crate::util::staged::{StagedFiles, ensure_distinct};
use crate::util::text_table::{Align, TextTable};
use anyhow::{Context, Result, bail};
use indicatif::ProgressBar;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// One evaluated (scene, fruit, direction) query of one ranker.
#[derive(Clone, Debug, PartialEq)]
pub struct QueryResult {
    /// Scene index.
    pub scene: u32,
    /// Fruit id.
    pub fruit: u32,
    /// Direction 0–17.
    pub direction: usize,
    /// Candidate leaves in the ranker's order, with their scores.
    pub ranked: Vec<(u32, f64)>,
    /// Ground-truth relevance per candidate, ascending leaf id: the (graded, eps-gated) mass,
    /// or against the push labels the push gain ([`relevance`]).
    pub candidates: Vec<RankedCandidate>,
    /// Ground-truth union.
    pub union_true: f64,
    /// Predicted union.
    pub union_pred: Option<f64>,
}

/// The relevance of candidate `c` along direction `k` when scoring against `variant`: its
/// (graded, eps-gated) mass, or for the push labels its push gain clamped at 0 (a push that
/// hides more of the fruit, one that was not made because the leaf covers nothing in view, and
/// a failed one all reveal nothing).
pub fn relevance(c: &LeafLabels, k: usize, variant: LabelVariant) -> f64 {
    match variant {
        LabelVariant::Push => c.push_relevance(k),
        _ => c.mass[k] as f64,
    }
}

impl QueryResult {
    fn new(scene: u32, f: &FruitLabels, k: usize, r: &Ranking, variant: LabelVariant) -> Self {
        let candidates: Vec<RankedCandidate> = f
            .candidates
            .iter()
            .zip(&r.scores)
            .map(|(c, &s)| RankedCandidate { leaf: c.leaf, gain: relevance(c, k, variant), score: s })
            .collect();
        let ranked =
            predicted_order(&candidates).into_iter().map(|i| (candidates[i].leaf, candidates[i].score)).collect();
        Self {
            scene,
            fruit: f.fruit,
            direction: k,
            ranked,
            candidates,
            union_true: f.union[k] as f64,
            union_pred: r.union,
        }
    }
}

/// Metrics of one ranker: one row of the eval CSV, its fields the columns. `None` = not
/// applicable (an empty field).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EvalRow {
    /// Ranker name.
    pub ranker: String,
    /// Ground truth scored against.
    #[serde(with = "csv_fields::display")]
    pub variant: LabelVariant,
    /// Split evaluated.
    #[serde(with = "split_name")]
    pub split: SplitChoice,
    /// Scenes evaluated.
    pub scenes: usize,
    /// Ranking queries (Σ relevance > 0).
    pub queries: usize,
    /// All fruit-direction pairs (against the push labels: the push queries).
    pub pairs: usize,
    /// Mean NDCG@3.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub ndcg3: Option<f64>,
    /// Recall@1 of the dominant occluder.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub r1: Option<f64>,
    /// Recall@3.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub r3: Option<f64>,
    /// Mean over fruits of Mass@K with Z = 3.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub mass_at_k3: Option<f64>,
    /// Union MAE for U < 0.25.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub mae_low: Option<f64>,
    /// Union MAE for 0.25 ≤ U ≤ 0.5.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub mae_mid: Option<f64>,
    /// Union MAE for U > 0.5.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub mae_high: Option<f64>,
    /// Pairs in the low bin (0 without a predicted union).
    pub n_low: usize,
    /// Pairs in the mid bin.
    pub n_mid: usize,
    /// Pairs in the high bin.
    pub n_high: usize,
    /// Best F1 of 1[U ≥ 0.5] from the predicted union, pooled.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub occl_dir_f1: Option<f64>,
    /// Threshold reaching it.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub occl_dir_threshold: Option<f64>,
    /// Edge Exist F1 (learned rankers only).
    #[serde(with = "csv_fields::opt_fixed6")]
    pub edge_f1: Option<f64>,
    /// MAE of centroid offsets, metres (learned rankers only).
    #[serde(with = "csv_fields::opt_fixed6")]
    pub mae_dc: Option<f64>,
    /// MAE of extents, metres (learned rankers only).
    #[serde(with = "csv_fields::opt_fixed6")]
    pub mae_de: Option<f64>,
}

/// A split as its command-line name (`val`, `train`, `all`) in the eval CSV.
mod split_name {
    use super::SplitChoice;
    use serde::de::Error as _;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(x: &SplitChoice, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(&format!("{x:?}").to_lowercase())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<SplitChoice, D::Error> {
        String::deserialize(d)?.parse().map_err(D::Error::custom)
    }
}

/// Aggregates per-query results (scored against `variant` on `split`) into a metrics row.
pub fn summarize(
    ranker: &str,
    variant: LabelVariant,
    split: SplitChoice,
    scenes: usize,
    results: &[QueryResult],
) -> EvalRow {
    let mut ranking = RankingSummary::new();
    for q in results {
        ranking.push_query(&q.candidates);
    }
    let means = ranking.means();
    // Mass@K per fruit (mean over its directions), then the mean over fruits.
    let mut per_fruit: std::collections::BTreeMap<(u32, u32), Vec<&[RankedCandidate]>> = Default::default();
    for q in results {
        per_fruit.entry((q.scene, q.fruit)).or_default().push(&q.candidates);
    }
    let fruit_values: Vec<f64> = per_fruit.values().filter_map(|dirs| mass_at_k(dirs, 3)).collect();
    // Mass@K is a statement about occlusion mass over all of a fruit's directions; the push
    // labels cover only the push queries, so it is not reported for them.
    let mass_at_k3 = (!fruit_values.is_empty() && variant != LabelVariant::Push)
        .then(|| fruit_values.iter().sum::<f64>() / fruit_values.len() as f64);
    let union_pairs: Vec<(f64, f64)> = results.iter().filter_map(|q| q.union_pred.map(|u| (u, q.union_true))).collect();
    let has_union = !union_pairs.is_empty() && union_pairs.len() == results.len();
    let mae = union_mae(&union_pairs);
    let f1 = occl_dir_f1(&union_pairs);
    let bins = if has_union { [mae.low.count, mae.mid.count, mae.high.count] } else { [0; 3] };
    EvalRow {
        ranker: ranker.to_string(),
        variant,
        split,
        scenes,
        queries: means.as_ref().map(|m| m.n_queries).unwrap_or(0),
        pairs: results.len(),
        ndcg3: means.as_ref().map(|m| m.ndcg3),
        r1: means.as_ref().map(|m| m.recall1),
        r3: means.as_ref().map(|m| m.recall3),
        mass_at_k3,
        mae_low: if has_union { mae.low.mean } else { None },
        mae_mid: if has_union { mae.mid.mean } else { None },
        mae_high: if has_union { mae.high.mean } else { None },
        n_low: bins[0],
        n_mid: bins[1],
        n_high: bins[2],
        occl_dir_f1: has_union.then_some(f1.f1),
        occl_dir_threshold: if has_union { f1.threshold } else { None },
        edge_f1: None,
        mae_dc: None,
        mae_de: None,
    }
}

/// Fills a row's Edge Exist F1 and MAE Δc / Δe from a learned ranker's graph scores.
pub fn add_graph_metrics(row: &mut EvalRow, scores: &[GraphScores]) -> Result<()> {
    let edges: Vec<(f64, bool)> = scores.iter().flat_map(|g| g.edges.iter().copied()).collect();
    if !edges.is_empty() {
        row.edge_f1 = Some(edge_exist_f1(&edges).f1);
    }
    let (po, to): (Vec<[f64; 3]>, Vec<[f64; 3]>) = scores.iter().flat_map(|g| g.offsets.iter().copied()).unzip();
    row.mae_dc = mae_vec3(&po, &to)?;
    let (pe, te): (Vec<[f64; 3]>, Vec<[f64; 3]>) = scores.iter().flat_map(|g| g.extents.iter().copied()).unzip();
    row.mae_de = mae_vec3(&pe, &te)?;
    Ok(())
}

/// Settings of one evaluation.
#[derive(Clone, Debug)]
pub struct EvalOptions {
    /// Dataset folder.
    pub dir: PathBuf,
    /// Ranker names.
    pub rankers: Vec<String>,
    /// Scenes to evaluate.
    pub split: SplitChoice,
    /// Ground truth to score against.
    pub variant: LabelVariant,
    /// The observation the rankers see (`scenes/NNNNN/observed/NAME/`); `None`: the complete
    /// cloud. Labels stay those of the complete geometry.
    pub observation: Option<String>,
    /// Score only the queries of the fruits this observation shows (`--queries-of`), whatever
    /// the rankers see: the complete cloud and an observation compared on the same queries.
    pub queries_of: Option<String>,
    /// Show a progress bar.
    pub progress: bool,
}

/// How much of the labels' queries the cloud seen shows, over the evaluated scenes (the same for
/// every ranker). A labelled fruit without an instance in the cloud is no query: its pairs are
/// excluded (and counted here); a candidate leaf without one ranks last.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Coverage {
    /// Labelled fruits.
    pub fruits: usize,
    /// Of them, with an instance in the cloud seen (the queried fruits).
    pub fruits_seen: usize,
    /// Fruit-direction pairs of the fruits not seen (excluded).
    pub pairs_excluded: usize,
    /// Of them, ranking queries (Σ mass > 0).
    pub queries_excluded: usize,
    /// Candidate leaves of the queried fruits (fruit-leaf pairs).
    pub candidates: usize,
    /// Of them, with at least one instance in the cloud seen.
    pub candidates_seen: usize,
    /// Of them, with several instances (a leaf split by a noisy segmentation).
    pub candidates_split: usize,
}

impl Coverage {
    fn add(&mut self, o: &Coverage) {
        self.fruits += o.fruits;
        self.fruits_seen += o.fruits_seen;
        self.pairs_excluded += o.pairs_excluded;
        self.queries_excluded += o.queries_excluded;
        self.candidates += o.candidates;
        self.candidates_seen += o.candidates_seen;
        self.candidates_split += o.candidates_split;
    }

    /// One line for the terminal.
    pub fn summary(&self, observation: &str) -> String {
        format!(
            "observation `{observation}`: {} of {} labelled fruits seen ({} fruit-direction pairs, {} ranking queries excluded); {} of {} candidate leaves of the seen fruits observed ({} split)",
            self.fruits_seen,
            self.fruits,
            self.pairs_excluded,
            self.queries_excluded,
            self.candidates_seen,
            self.candidates,
            self.candidates_split
        )
    }
}

/// The labels restricted to the fruits `seen` shows (the queries), and what that leaves out.
pub fn seen_queries(labels: &SceneLabels, seen: &ObservedScene<'_>) -> (SceneLabels, Coverage) {
    let mut c = Coverage { fruits: labels.fruits.len(), ..Default::default() };
    let mut kept = labels.clone();
    kept.fruits.retain(|f| {
        if seen.main_instance(f.fruit).is_some() {
            c.fruits_seen += 1;
            c.candidates += f.candidates.len();
            for l in &f.candidates {
                let n = seen.instances_of(l.leaf).len();
                c.candidates_seen += (n > 0) as usize;
                c.candidates_split += (n > 1) as usize;
            }
            true
        } else {
            c.pairs_excluded += K;
            c.queries_excluded +=
                (0..K).filter(|&k| f.candidates.iter().map(|l| l.mass[k] as f64).sum::<f64>() > 0.0).count();
            false
        }
    });
    (kept, c)
}

/// Results of an evaluation: metrics rows and, per ranker, its query results.
pub struct EvalOutput {
    /// One row per ranker, in the order given.
    pub rows: Vec<EvalRow>,
    /// Per ranker (same order), every query result in (scene, fruit, direction) order.
    pub queries: Vec<Vec<QueryResult>>,
    /// What the cloud seen shows of the labels' queries.
    pub coverage: Coverage,
}

/// Runs every ranker on every scene of the split. Nothing is written.
pub fn evaluate(opts: &EvalOptions) -> Result<EvalOutput> {
    let rankers = super::load_rankers(&opts.rankers, &[])?;
    evaluate_rankers(opts, &rankers)
}

/// As [`evaluate`], with rankers already built (`opts.rankers` is ignored); the sweep uses it for
/// models it trained itself.
pub fn evaluate_rankers(opts: &EvalOptions, rankers: &[Box<dyn Ranker>]) -> Result<EvalOutput> {
    if rankers.is_empty() {
        return Err(SettingError::new(Setting::Rankers, "name at least one ranker").into());
    }
    let manifest = read_manifest(&opts.dir)?;
    let scenes = manifest.split_scenes(opts.split);
    for r in rankers {
        r.check(&scenes)?;
    }
    if scenes.is_empty() {
        bail!("{}: the {:?} split is empty", opts.dir.display(), opts.split);
    }
    for name in opts.observation.iter().chain(&opts.queries_of) {
        check_observations(&opts.dir, &scenes, name)?;
    }
    let bar = if opts.progress { ProgressBar::new(scenes.len() as u64) } else { ProgressBar::hidden() };
    type SceneResults = (Vec<(Vec<QueryResult>, Option<GraphScores>)>, Coverage);
    let per_scene: Vec<SceneResults> = scenes
        .par_iter()
        .map(|&index| {
            let dir = opts.dir.join("scenes").join(scene_dir_name(index));
            let loaded = load_scene(&dir)?;
            let mut all_labels = match opts.variant {
                LabelVariant::Push => read_push_labels(&dir, &loaded.file)?,
                v => read_labels(&dir, &loaded.file, v)?,
            };
            if let Some(name) = &opts.queries_of {
                all_labels = seen_queries(&all_labels, &ObservedScene::load(&dir, &loaded.cloud, Some(name))?).0;
            }
            let seen = ObservedScene::load(&dir, &loaded.cloud, opts.observation.as_deref())?;
            let (labels, coverage) = seen_queries(&all_labels, &seen);
            let nodes = nodes_from_cloud(&seen.cloud, &ground_truth_class);
            let mut out = Vec::with_capacity(rankers.len());
            if nodes.is_empty() {
                // Nothing seen (e.g. a query-view observation of a scene without queries).
                out.resize_with(rankers.len(), || (Vec::new(), None));
                bar.inc(1);
                return Ok((out, coverage));
            }
            let input = SceneInput { index, loaded: &loaded, labels: &labels, seen: &seen, nodes: &nodes };
            for r in rankers {
                let (ranking, graph) = r.rank_scene_graph(&input).with_context(|| format!("ranker {}", r.name()))?;
                let mut qs = Vec::new();
                for (f, per_k) in labels.fruits.iter().zip(&ranking) {
                    for (k, rk) in per_k.iter().enumerate().take(K) {
                        // Against the push labels the queries are the push queries.
                        if opts.variant == LabelVariant::Push && !f.is_push_query(k) {
                            continue;
                        }
                        if rk.scores.len() != f.candidates.len() {
                            bail!(
                                "ranker {}: scene {index} fruit {}: {} scores for {} candidates",
                                r.name(),
                                f.fruit,
                                rk.scores.len(),
                                f.candidates.len()
                            );
                        }
                        if r.sees_only_the_cloud() && f.candidates.iter().any(|c| !input.observed(c.leaf)) {
                            let mut held = rk.clone();
                            for (s, c) in held.scores.iter_mut().zip(&f.candidates) {
                                if !input.observed(c.leaf) {
                                    *s = f64::NAN;
                                }
                            }
                            qs.push(QueryResult::new(index, f, k, &held, opts.variant));
                        } else {
                            qs.push(QueryResult::new(index, f, k, rk, opts.variant));
                        }
                    }
                }
                out.push((qs, graph));
            }
            bar.inc(1);
            Ok((out, coverage))
        })
        .collect::<Result<_>>()?;
    bar.finish_and_clear();
    let mut queries: Vec<Vec<QueryResult>> = vec![Vec::new(); rankers.len()];
    let mut graphs: Vec<Vec<GraphScores>> = vec![Vec::new(); rankers.len()];
    let mut coverage = Coverage::default();
    for (scene, c) in per_scene {
        coverage.add(&c);
        for (i, (qs, g)) in scene.into_iter().enumerate() {
            queries[i].extend(qs);
            graphs[i].extend(g);
        }
    }
    let mut rows: Vec<EvalRow> = rankers
        .iter()
        .zip(&queries)
        .map(|(r, qs)| summarize(r.name(), opts.variant, opts.split, scenes.len(), qs))
        .collect();
    for (row, g) in rows.iter_mut().zip(&graphs) {
        if !g.is_empty() {
            add_graph_metrics(row, g)?;
        }
    }
    Ok(EvalOutput { rows, queries, coverage })
}

/// The eval CSV: one row per ranker.
pub fn eval_csv(rows: &[EvalRow]) -> Result<Vec<u8>> {
    to_csv(rows)
}

/// One row of the per-query CSV: one (scene, fruit, direction) query of one ranker. Its
/// `leaves`/`scores`/`union` columns (ranked order, full precision) make the file a valid input
/// for the `csv:` ranker.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PerQueryRow {
    /// Scene index.
    pub scene: u32,
    /// Fruit id.
    pub fruit: u32,
    /// Direction 0–17.
    pub direction: usize,
    /// Ranker name.
    pub ranker: String,
    /// Candidate leaves.
    pub candidates: usize,
    /// Candidate leaves in the ranker's order; unranked ones (NaN: unobserved) are left out, so
    /// that read back as a `csv:` ranker they rank last again.
    #[serde(with = "csv_fields::ids")]
    pub leaves: Vec<u32>,
    /// Their scores.
    #[serde(with = "csv_fields::shortest_list")]
    pub scores: Vec<f64>,
    /// Predicted union.
    #[serde(with = "csv_fields::opt_shortest")]
    pub union: Option<f64>,
    /// Ground-truth union.
    #[serde(with = "csv_fields::shortest")]
    pub union_true: f64,
    /// NDCG@3 (ranking queries only).
    #[serde(with = "csv_fields::opt_fixed6")]
    pub ndcg3: Option<f64>,
    /// Whether the top pick is the dominant occluder.
    #[serde(with = "csv_fields::opt_bit")]
    pub r1: Option<bool>,
    /// Whether the dominant occluder is among the top 3.
    #[serde(with = "csv_fields::opt_bit")]
    pub r3: Option<bool>,
    /// The dominant occluder.
    pub dominant: Option<u32>,
}

impl PerQueryRow {
    /// The row of one query of `ranker`.
    pub fn new(ranker: &str, q: &QueryResult) -> Self {
        let m = evaluate_query(&q.candidates);
        Self {
            scene: q.scene,
            fruit: q.fruit,
            direction: q.direction,
            ranker: ranker.to_string(),
            candidates: q.candidates.len(),
            leaves: q.ranked.iter().filter(|(_, s)| !s.is_nan()).map(|(l, _)| *l).collect(),
            scores: q.ranked.iter().filter(|(_, s)| !s.is_nan()).map(|(_, s)| *s).collect(),
            union: q.union_pred,
            union_true: q.union_true,
            ndcg3: m.as_ref().map(|m| m.ndcg3),
            r1: m.as_ref().map(|m| m.hit1),
            r3: m.as_ref().map(|m| m.hit3),
            dominant: crate::metrics::dominant_index(&q.candidates).map(|i| q.candidates[i].leaf),
        }
    }
}

/// The per-query CSV: one row per (scene, fruit, direction, ranker).
pub fn per_query_csv(rankers: &[EvalRow], queries: &[Vec<QueryResult>]) -> Result<Vec<u8>> {
    let rows: Vec<PerQueryRow> =
        rankers.iter().zip(queries).flat_map(|(row, qs)| qs.iter().map(|q| PerQueryRow::new(&row.ranker, q))).collect();
    to_csv(&rows)
}

/// The metrics rows as a terminal table.
pub fn eval_table(rows: &[EvalRow]) -> String {
    let f = |x: Option<f64>| x.map(|v| format!("{v:.3}")).unwrap_or_else(|| "-".into());
    let mut t = TextTable::new(&[
        ("ranker", Align::Left),
        ("queries", Align::Right),
        ("NDCG@3", Align::Right),
        ("R@1", Align::Right),
        ("R@3", Align::Right),
        ("Mass@K", Align::Right),
        ("MAE lo", Align::Right),
        ("MAE mid", Align::Right),
        ("MAE hi", Align::Right),
        ("DirF1", Align::Right),
        ("EdgeF1", Align::Right),
        ("MAEΔc", Align::Right),
        ("MAEΔe", Align::Right),
    ]);
    for r in rows {
        t.row(vec![
            r.ranker.clone(),
            r.queries.to_string(),
            f(r.ndcg3),
            f(r.r1),
            f(r.r3),
            f(r.mass_at_k3),
            f(r.mae_low),
            f(r.mae_mid),
            f(r.mae_high),
            f(r.occl_dir_f1),
            f(r.edge_f1),
            f(r.mae_dc),
            f(r.mae_de),
        ]);
    }
    t.render()
}

/// Runs [`evaluate`] and writes the CSVs (only after every ranker succeeded, both committed
/// together; an existing file is replaced only when it is this kind of sgdor CSV).
pub fn run_eval(opts: &EvalOptions, out: &Path, per_query: Option<&Path>) -> Result<EvalOutput> {
    if let Some(p) = per_query {
        ensure_distinct(out, p)?;
    }
    let result = evaluate(opts)?;
    let mut staged = StagedFiles::new();
    staged.stage_csv(out, &eval_csv(&result.rows)?)?;
    if let Some(p) = per_query {
        staged.stage_csv(p, &per_query_csv(&result.rows, &result.queries)?)?;
    }
    staged.commit()?;
    Ok(result)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::util::csv_rows::{assert_round_trip, header};

    #[test]
    fn eval_and_per_query_rows_round_trip() {
        let full = EvalRow {
            ranker: "model:/abs/path".into(),
            variant: LabelVariant::PerspJ1,
            split: SplitChoice::Val,
            scenes: 3,
            queries: 40,
            pairs: 54,
            ndcg3: Some(0.875),
            r1: Some(0.5),
            r3: Some(1.0),
            mass_at_k3: Some(0.25),
            mae_low: Some(0.0625),
            mae_mid: Some(0.125),
            mae_high: Some(0.1875),
            n_low: 10,
            n_mid: 20,
            n_high: 24,
            occl_dir_f1: Some(0.75),
            occl_dir_threshold: Some(0.5),
            edge_f1: Some(0.9375),
            mae_dc: Some(0.001),
            mae_de: Some(0.006),
        };
        let empty = EvalRow { ranker: "nearest".into(), split: SplitChoice::Train, ..Default::default() };
        assert_round_trip(&[full, empty.clone()]);
        let text = String::from_utf8(eval_csv(&[empty]).unwrap()).unwrap();
        assert_eq!(text.lines().next().unwrap(), header::<EvalRow>().unwrap().join(","));
        assert_eq!(text.lines().nth(1).unwrap(), "nearest,zbuf,train,0,0,0,,,,,,,,0,0,0,,,,,");
        let q = PerQueryRow {
            scene: 2,
            fruit: 17,
            direction: 5,
            ranker: "csv:x.csv".into(),
            candidates: 3,
            leaves: vec![9, 4, 11],
            scores: vec![0.1, -0.30000000000000004, f64::NEG_INFINITY],
            union: Some(0.7),
            union_true: 0.6875,
            ndcg3: Some(0.5),
            r1: Some(false),
            r3: Some(true),
            dominant: Some(4),
        };
        let none = PerQueryRow { union: None, ndcg3: None, r1: None, r3: None, dominant: None, ..q.clone() };
        assert_round_trip(&[q, none]);
    }
}
