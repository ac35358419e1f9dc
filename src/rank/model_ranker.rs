//! The `model:PATH` ranker: a trained checkpoint scoring every candidate leaf of every fruit
//! along every direction (rank logits r̂), with its union estimate û, and reporting graph-level
//! predictions (edge existence, offsets, extents) for Edge Exist F1 and MAE Δc / Δe.
//!
//! The network runs on the cloud seen (complete or observed: its predicted classes, offsets and
//! frames); fruits and candidates come from the labels (they define the queries), each candidate
//! scored by its best instance. Offsets and extents are scored against the complete geometry of
//! each instance's organ.

use super::{GraphScores, Ranker, Ranking, SceneInput, SceneRanking};
use crate::model::checkpoint::Model;
use crate::model::infer::infer;
use crate::model::input::source_from_view;
use crate::model::net::{Output, PreparedBatch, QueryMode, f32s};
use crate::occlusion::{K, SceneLabels};
use anyhow::{Result, bail};
use std::path::Path;
use std::sync::{Arc, Mutex};

/// A loaded checkpoint behind a lock (libtorch already uses every core per forward).
pub struct ModelRanker {
    name: String,
    model: Mutex<Model>,
}

impl ModelRanker {
    /// Loads `model:PATH`.
    pub fn load(name: &str, path: &Path) -> Result<Self> {
        let model = Model::load(path)?;
        Ok(Self { name: name.to_string(), model: Mutex::new(model) })
    }
}

/// Rankings (labels' fruit order) and graph scores of one scene from a forward pass.
pub fn scene_results(
    model: &Model,
    labels: &SceneLabels,
    batch: &PreparedBatch,
    out: &Output,
) -> Result<(SceneRanking, GraphScores)> {
    let src = &batch.scenes[0];
    let Some(t) = &src.targets else { bail!("internal: scene without targets") };
    let (Some(heads), Some(occl)) = (&out.heads, &out.occl) else { bail!("internal: forward stopped early") };
    let l = out.max_leaves.max(1);
    let rank = f32s(&occl.rank_logits)?;
    let union = f32s(&occl.union_logits.sigmoid())?;
    let mut rankings = Vec::with_capacity(labels.fruits.len());
    for f in &labels.fruits {
        let qi = out.queries[0].iter().position(|q| q.target.map(|ti| t.fruits[ti].fruit) == Some(f.fruit));
        let per_k: [Ranking; K] = std::array::from_fn(|k| match qi {
            Some(qi) => {
                // A candidate scores its best slot (instance); one without an instance is NaN.
                let q = &out.queries[0][qi];
                let ft = q.target.map(|ti| &t.fruits[ti]);
                let mut scores = vec![f64::NAN; f.candidates.len()];
                for (slot, leaf) in q.leaves.iter().enumerate() {
                    let j = ft.and_then(|ft| ft.candidate.get(slot).copied()).unwrap_or(slot);
                    if leaf.is_some()
                        && let Some(s) = scores.get_mut(j)
                    {
                        *s = s.max(rank[(qi * K + k) * l + slot] as f64);
                    }
                }
                Ranking { scores, union: Some(union[qi * K + k] as f64) }
            }
            // A labelled fruit with no points: nothing to rank from.
            None => Ranking { scores: vec![f64::NAN; f.candidates.len()], union: Some(0.0) },
        });
        rankings.push(per_k);
    }
    let unit = model.net.cfg.loss.geom_unit;
    let exist = f32s(&heads.exist_logits.sigmoid())?;
    let mut g = GraphScores::default();
    for (e, p) in out.graphs[0].edges.iter().zip(&exist) {
        g.edges.push((*p as f64, t.attach.contains_key(&(e.src, e.dst))));
    }
    let off = f32s(&heads.offset)?;
    let ext = f32s(&heads.extent)?;
    for i in 0..src.nodes.len() {
        let p = |v: &[f32]| [v[3 * i] as f64 * unit, v[3 * i + 1] as f64 * unit, v[3 * i + 2] as f64 * unit];
        g.offsets.push((p(&off), t.offset[i].map(|x| x as f64)));
        g.extents.push((p(&ext), t.extent[i].map(|x| x as f64)));
    }
    Ok((rankings, g))
}

impl Ranker for ModelRanker {
    fn name(&self) -> &str {
        &self.name
    }

    fn rank_scene(&self, input: &SceneInput<'_>) -> Result<SceneRanking> {
        Ok(self.rank_scene_graph(input)?.0)
    }

    fn rank_scene_graph(&self, input: &SceneInput<'_>) -> Result<(SceneRanking, Option<GraphScores>)> {
        let src = Arc::new(source_from_view(input.index, input.loaded, input.seen, Some(input.labels))?);
        let model = self.model.lock().map_err(|_| anyhow::anyhow!("model lock poisoned"))?;
        let (batch, out) = infer(&model, src, QueryMode::LabelsPredictedFrames)?;
        let (r, g) = scene_results(&model, input.labels, &batch, &out)?;
        Ok((r, Some(g)))
    }
}
