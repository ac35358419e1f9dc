//! Stage 6: rankers. Given a scene, a fruit and a direction, a ranker scores every candidate
//! leaf (higher = push first) and may estimate the fruit's union occlusion.
//!
//! Rankers are pluggable by name (see [`parse_ranker`]): the oracles read the labels, the
//! geometric baselines read only the observed point cloud, and `csv:PATH` reads rankings made by
//! any outside model, so users can benchmark their own networks without writing Rust.

pub mod baseline;
pub mod csv_ranker;
pub mod eval;
#[cfg(feature = "learn")]
pub mod model_ranker;
pub mod oracle;
pub mod pushability;
pub mod silhouette;

use crate::dataset::{LoadedScene, ObservedScene};
use crate::error::{Setting, SettingError};
use crate::graph::Node;
use crate::occlusion::{FruitLabels, K, SceneLabels};
use anyhow::{Context, Result};

/// What a ranker sees of one scene.
///
/// The queries are the labels' (fruit, direction) pairs whose fruit has an instance in the cloud
/// the rankers see; a query's candidates are the labels' candidate leaves. A ranker reads the
/// cloud of `seen` (the complete `cloud.ply`, or an observation), scores its instances, and
/// reports per candidate leaf the best score among the instances mapped to it
/// ([`SceneInput::candidate_scores`]); a candidate without an instance is unobserved and scores
/// NaN (it ranks last). Only the oracles read the labels' values.
pub struct SceneInput<'a> {
    /// Scene index in its dataset.
    pub index: u32,
    /// The scene as read from disk (meshes, complete cloud, records). Rankers other than the
    /// oracles and `csv:` (which checks the ids it names) must not read it: they see `seen`.
    pub loaded: &'a LoadedScene,
    /// Labels of the variant being evaluated, restricted to the fruits `seen` shows: they fix the
    /// queries and the candidate leaves of every fruit, and only the oracles read their values.
    pub labels: &'a SceneLabels,
    /// The cloud the rankers see and, for scoring, its instances' ground-truth organs.
    pub seen: &'a ObservedScene<'a>,
    /// Instance nodes of `seen.cloud`, ascending instance id.
    pub nodes: &'a [Node],
}

impl SceneInput<'_> {
    /// The node of `instance` in the cloud seen.
    pub fn node(&self, instance: u32) -> Option<&Node> {
        self.nodes.binary_search_by_key(&instance, |n| n.instance).ok().map(|i| &self.nodes[i])
    }

    /// The node standing for queried fruit `fruit` (its largest instance), if it was observed.
    pub fn fruit_node(&self, fruit: u32) -> Option<&Node> {
        self.seen.main_instance(fruit).and_then(|i| self.node(i))
    }

    /// The nodes of the instances mapped to ground-truth organ `organ` (none: unobserved).
    pub fn organ_nodes(&self, organ: u32) -> impl Iterator<Item = &Node> {
        self.seen.instances_of(organ).iter().filter_map(|&i| self.node(i))
    }

    /// Scores of `f`'s candidates from scores of instance nodes: per candidate the best score of
    /// the instances mapped to it (an instance ranking read as a leaf ranking: a leaf ranks where
    /// its first instance does), NaN when it has none.
    pub fn candidate_scores(&self, f: &FruitLabels, mut score: impl FnMut(&Node) -> f64) -> Vec<f64> {
        f.candidates.iter().map(|c| self.organ_nodes(c.leaf).map(&mut score).fold(f64::NAN, f64::max)).collect()
    }

    /// Whether candidate leaf `leaf` has an instance in the cloud seen.
    pub fn observed(&self, leaf: u32) -> bool {
        !self.seen.instances_of(leaf).is_empty()
    }
}

/// One ranker's answer for one (fruit, direction) query.
#[derive(Clone, Debug, PartialEq)]
pub struct Ranking {
    /// One score per candidate leaf, aligned with the labels' candidate list (ascending leaf id).
    /// Higher ranks first; ties break by ascending leaf id; NaN ranks last.
    pub scores: Vec<f64>,
    /// Estimated union occlusion in [0, 1], if the ranker makes one.
    pub union: Option<f64>,
}

/// Rankings of a scene: `[fruit index in labels.fruits][direction k]`.
pub type SceneRanking = Vec<[Ranking; K]>;

/// Graph-level predictions of a learned ranker on one scene, for Edge Exist F1 and MAE Δc / Δe.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GraphScores {
    /// Per directed candidate edge: (existence probability, whether its ends are attached).
    pub edges: Vec<(f64, bool)>,
    /// Per node: (predicted, true) centroid offset, metres.
    pub offsets: Vec<([f64; 3], [f64; 3])>,
    /// Per node: (predicted, true) extent, metres.
    pub extents: Vec<([f64; 3], [f64; 3])>,
}

/// A leaf ranker.
pub trait Ranker: Send + Sync {
    /// The name it was selected by (as given on the command line).
    fn name(&self) -> &str;
    /// Ranks every candidate of one fruit (an entry of `input.labels.fruits`) along direction `k`.
    ///
    /// A ranker implements this, [`Ranker::rank_scene`], or both. The default answers from
    /// `rank_scene` (for rankers that share work across a whole scene, such as one forward pass),
    /// so a ranker that implements neither recurses forever.
    fn rank_query(&self, input: &SceneInput<'_>, fruit: &FruitLabels, k: usize) -> Result<Ranking> {
        let i = input
            .labels
            .fruits
            .iter()
            .position(|f| f.fruit == fruit.fruit)
            .with_context(|| format!("scene {}: fruit {} is not in the labels", input.index, fruit.fruit))?;
        Ok(self.rank_scene(input)?.swap_remove(i)[k].clone())
    }
    /// Ranks every candidate of every fruit of a scene along every direction; the default asks
    /// [`Ranker::rank_query`] once per (fruit, direction), see [`rank_each_query`].
    fn rank_scene(&self, input: &SceneInput<'_>) -> Result<SceneRanking> {
        rank_each_query(self, input)
    }
    /// As [`Ranker::rank_scene`], with graph-level predictions when the ranker makes them
    /// (learned rankers); the default makes none.
    fn rank_scene_graph(&self, input: &SceneInput<'_>) -> Result<(SceneRanking, Option<GraphScores>)> {
        Ok((self.rank_scene(input)?, None))
    }
    /// Whether the ranker is held to what the cloud shows: then the evaluation ranks every
    /// unobserved candidate last (NaN) whatever the ranker scored it. Only the full oracles,
    /// upper bounds on the labels themselves, are not.
    fn sees_only_the_cloud(&self) -> bool {
        true
    }
    /// Checks the ranker against the run before any work (e.g. a CSV naming scenes the run
    /// does not evaluate). `scenes` are the indices of the scenes evaluated, ascending.
    fn check(&self, _scenes: &[u32]) -> Result<()> {
        Ok(())
    }
}

/// Ranks a scene one query at a time: [`Ranker::rank_query`] for every fruit of the labels (in
/// their order) and every direction 0..K, stopping at the first error.
pub fn rank_each_query<R: Ranker + ?Sized>(ranker: &R, input: &SceneInput<'_>) -> Result<SceneRanking> {
    let mut out = Vec::with_capacity(input.labels.fruits.len());
    for f in &input.labels.fruits {
        let mut per_k = Vec::with_capacity(K);
        for k in 0..K {
            per_k.push(ranker.rank_query(input, f, k)?);
        }
        out.push(per_k.try_into().map_err(|_| anyhow::anyhow!("internal: direction count"))?);
    }
    Ok(out)
}

/// Names of the built-in rankers (besides `csv:PATH`).
pub const RANKER_NAMES: [&str; 9] = [
    "oracle-mass",
    "oracle-exclusive",
    "oracle-mass-observed",
    "oracle-exclusive-observed",
    "random",
    "nearest",
    "frontal",
    "silhouette",
    "pushability",
];

/// Builds a ranker from its name: one of [`RANKER_NAMES`], `random:SEED`, `silhouette:N`
/// (N points per instance), `csv:PATH`, or `model:PATH` (a trained checkpoint folder; needs the
/// `learn` feature). Every failure, a file of `csv:` or `model:` that cannot be read included, is
/// a [`SettingError`] of [`Setting::Rankers`] naming the ranker.
pub fn parse_ranker(name: &str) -> Result<Box<dyn Ranker>, SettingError> {
    let refused = |problem: String| SettingError::new(Setting::Rankers, format!("{name}: {problem}"));
    if let Some(path) = name.strip_prefix("model:") {
        if path.is_empty() {
            return Err(refused("no folder given (write model:PATH)".into()));
        }
        return load_model(name, std::path::Path::new(path));
    }
    if let Some(path) = name.strip_prefix("csv:") {
        if path.is_empty() {
            return Err(refused("no file given (write csv:PATH)".into()));
        }
        return csv_ranker::CsvRanker::load(name, std::path::Path::new(path))
            .map(|r| Box::new(r) as Box<dyn Ranker>)
            .map_err(|e| refused(format!("{e:#}")));
    }
    if let Some(seed) = name.strip_prefix("random:") {
        let seed: u64 = seed.parse().map_err(|_| refused(format!("seed `{seed}` is not a non-negative integer")))?;
        return Ok(Box::new(baseline::RandomRanker { name: name.to_string(), seed }));
    }
    if let Some(n) = name.strip_prefix("silhouette:") {
        let n: usize =
            n.parse().ok().filter(|&n| n > 0).ok_or_else(|| refused(format!("`{n}` is not a positive point count")))?;
        return Ok(Box::new(silhouette::SilhouetteRanker { name: name.to_string(), points_per_instance: Some(n) }));
    }
    Ok(match name {
        "oracle-mass" | "oracle-mass-observed" => Box::new(oracle::OracleRanker {
            name: name.to_string(),
            by: oracle::OracleLabel::Mass,
            observed_only: name.ends_with("-observed"),
        }),
        "oracle-exclusive" | "oracle-exclusive-observed" => Box::new(oracle::OracleRanker {
            name: name.to_string(),
            by: oracle::OracleLabel::Exclusive,
            observed_only: name.ends_with("-observed"),
        }),
        "random" => Box::new(baseline::RandomRanker { name: name.to_string(), seed: 0 }),
        "nearest" => Box::new(baseline::NearestRanker),
        "frontal" => Box::new(baseline::FrontalRanker),
        "silhouette" => Box::new(silhouette::SilhouetteRanker { name: name.to_string(), points_per_instance: None }),
        "pushability" => Box::new(pushability::PushabilityRanker),
        _ => {
            return Err(SettingError::new(
                Setting::Rankers,
                format!(
                    "unknown ranker `{name}`; valid: {}, random:SEED, silhouette:N, csv:PATH, model:PATH",
                    RANKER_NAMES.join(", ")
                ),
            ));
        }
    })
}

/// A trained checkpoint folder ranked under a name of its own rather than as `model:PATH`: a
/// training sweep's model is `model:cell` in its push and episode rows, as in its evaluation rows,
/// wherever the cell's folder lies.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NamedModel {
    /// The ranker's name in every output row.
    pub name: String,
    /// The checkpoint folder (what `model:PATH` names).
    pub dir: std::path::PathBuf,
}

/// Loads the checkpoint in `dir` as the ranker `name` (a [`SettingError`] naming it when the
/// folder cannot be read or this build has no `learn` feature).
fn load_model(name: &str, dir: &std::path::Path) -> Result<Box<dyn Ranker>, SettingError> {
    let refused = |problem: String| SettingError::new(Setting::Rankers, format!("{name}: {problem}"));
    #[cfg(feature = "learn")]
    return model_ranker::ModelRanker::load(name, dir)
        .map(|r| Box::new(r) as Box<dyn Ranker>)
        .map_err(|e| refused(format!("{e:#}")));
    #[cfg(not(feature = "learn"))]
    return Err(refused(format!(
        "`{}` needs the network, but this sgdor was built without the `learn` feature",
        dir.display()
    )));
}

/// The rankers `names` ([`parse_ranker`]) followed by the trained `models`, in that order.
pub fn load_rankers(names: &[String], models: &[NamedModel]) -> Result<Vec<Box<dyn Ranker>>, SettingError> {
    let named = names.iter().map(|n| parse_ranker(n));
    named.chain(models.iter().map(|m| load_model(&m.name, &m.dir))).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranker_names_parse() {
        assert!(parse_ranker("bogus").err().unwrap().to_string().contains("silhouette"));
        assert!(parse_ranker("random:x").is_err());
        assert_eq!(parse_ranker("random:4").unwrap().name(), "random:4");
    }

    #[test]
    fn named_models_follow_the_named_rankers_and_fail_by_their_name() {
        let r = load_rankers(&["random".into(), "nearest".into()], &[]).unwrap();
        assert_eq!(r.iter().map(|r| r.name()).collect::<Vec<_>>(), ["random", "nearest"]);
        let m = NamedModel { name: "model:cell".into(), dir: "/nonexistent/sgdor-model".into() };
        let e = load_rankers(&["random".into()], &[m]).err().unwrap().to_string();
        assert!(e.starts_with("rankers") && e.contains("model:cell: "), "{e}");
    }
}
