//! The SG-DOR network end to end: PointNet++ MSG → local head → type-aware candidate graph
//! (from the predicted classes) → residual GINE → heads → occlusion module.
//!
//! A forward pass runs in three parts because the candidate graph depends on the local head's
//! predictions: the encoder on every instance of the batch, then the graph built in Rust, then
//! the backbone, the heads and the occlusion module.

use super::config::{ModelConfig, NUM_CLASSES, NodeFeatures};
use super::far_field::{FAR_FIELD_DIM, FarLeaf, far_field_cover, far_leaves};
use super::formulation::Formulation;
use super::gine::{EdgeTensors, ResGine};
use super::heads::{HeadOutputs, Heads};
use super::input::{FruitTarget, SceneSource, stem_axis};
use super::local_head::LocalHead;
use super::losses::Stage;
use super::occlusion::{CUE_DIM, OcclusionInput, OcclusionModule, OcclusionOutputs};
use super::pointnet::{EncoderIndex, PointNetMsg, encoder_index};
use crate::graph::{
    CandidateGraph, EDGE_KNN, EDGE_RADIUS, EDGE_STEM, Node, PAIR_GEOMETRY_DIM, build_candidate_graph, direction_cues,
    pair_geometry,
};
use crate::occlusion::{FruitFrame, K, frame_from_axis};
use crate::plant::OrganClass;
use anyhow::{Context, Result};
use parry3d::math::Vec3;
use rayon::prelude::*;
use std::sync::Arc;
use tch::{Device, Kind, Tensor, nn};

/// Scale of positions in features: 0.1 m → 1.
pub const POS_SCALE: f32 = 10.0;

/// The network.
#[derive(Debug)]
pub struct SgDor {
    /// Its configuration.
    pub cfg: ModelConfig,
    /// The formulation [`SgDor::forward`] uses (default [`Formulation::Factored`]; `Direct` is
    /// the slower reference, for comparisons).
    pub formulation: Formulation,
    pub(crate) encoder: PointNetMsg,
    pub(crate) local: LocalHead,
    pub(crate) gnn: Option<ResGine>,
    pub(crate) heads: Heads,
    pub(crate) occl: OcclusionModule,
}

/// A batch ready for the forward pass (CPU-side work done: sampling, FPS, ball queries).
pub struct PreparedBatch {
    /// Its scenes.
    pub scenes: Vec<Arc<SceneSource>>,
    /// Centred points of every instance `[ΣN · N_p, 3]`.
    pub points: Vec<f32>,
    /// Encoder indices.
    pub index: EncoderIndex,
    /// First node of each scene in the batch (plus the total at the end).
    pub node_offset: Vec<usize>,
}

impl PreparedBatch {
    /// Prepares `scenes` whose points were sampled as `sampled[s][node][N_p]`.
    pub fn new(cfg: &ModelConfig, scenes: Vec<Arc<SceneSource>>, sampled: Vec<Vec<Vec<[f32; 3]>>>) -> Self {
        let mut node_offset = vec![0];
        let mut flat: Vec<Vec<[f32; 3]>> = Vec::new();
        for s in sampled {
            node_offset.push(node_offset.last().copied().unwrap_or(0) + s.len());
            flat.extend(s);
        }
        let index = encoder_index(&cfg.encoder, &flat);
        let points = flat.iter().flat_map(|p| p.iter().flat_map(|q| q.iter().copied())).collect();
        Self { scenes, points, index, node_offset }
    }

    /// Total nodes.
    pub fn nodes(&self) -> usize {
        self.node_offset.last().copied().unwrap_or(0)
    }
}

/// Where the occlusion queries (fruits, candidate leaves, frames) come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum QueryMode {
    /// The labels' fruits, candidates and frames (training).
    Labels,
    /// The labels' fruits and candidates, frames from predicted classes and geometry
    /// (evaluation against labels).
    LabelsPredictedFrames,
    /// Everything predicted: fruits and leaves from the node head, candidates within the
    /// radius, frames from predicted classes and geometry (`sgdor predict`).
    Predicted,
}

/// One occlusion query fruit.
#[derive(Clone, Debug)]
pub struct Query {
    /// Fruit node (scene-local index).
    pub fruit: usize,
    /// Its frame.
    pub frame: FruitFrame,
    /// Candidate leaves (scene-local node index; `None` = candidate without points).
    pub leaves: Vec<Option<usize>>,
    /// Index into the scene's `targets.fruits`, in label modes.
    pub target: Option<usize>,
}

/// Everything a forward pass returns.
pub struct Output {
    /// Local logits `[N, C]`.
    pub local_logits: Tensor,
    /// Candidate graph per scene (classes: the local head's predictions).
    pub graphs: Vec<CandidateGraph>,
    /// First edge of each scene (plus the total).
    pub edge_offset: Vec<usize>,
    /// Node and edge heads (from the geometry stage on).
    pub heads: Option<HeadOutputs>,
    /// Queries per scene (full stage).
    pub queries: Vec<Vec<Query>>,
    /// Occlusion outputs over all queries of the batch, in scene then query order.
    pub occl: Option<OcclusionOutputs>,
    /// The padded candidate count L.
    pub max_leaves: usize,
}

pub(crate) fn argmax_classes(logits: &Tensor) -> Result<Vec<OrganClass>> {
    let v: Vec<i64> = Vec::<i64>::try_from(logits.argmax(-1, false).to_device(Device::Cpu))
        .context("cannot read the predicted classes")?;
    Ok(v.into_iter().map(|c| OrganClass::from_id(c as u8).unwrap_or(OrganClass::Leaf)).collect())
}

/// A tensor's values, flattened in row-major order, as `f32` on the CPU.
pub(crate) fn f32s(t: &Tensor) -> Result<Vec<f32>> {
    Vec::<f32>::try_from(t.to_device(Device::Cpu).to_kind(Kind::Float).contiguous().flatten(0, -1))
        .context("cannot read a tensor's values")
}

/// Pair geometry scaled for the network: distances and extent differences in 0.1 m, ratios
/// clamped to [0, 10].
pub fn scaled_pair_geometry(frame: &FruitFrame, fruit: &Node, leaf: &Node) -> [f32; PAIR_GEOMETRY_DIM] {
    let axes = [Vec3::from_array(frame.x), Vec3::from_array(frame.y), Vec3::from_array(frame.z)];
    let mut g = pair_geometry(axes, fruit.centroid, fruit.extent, leaf.centroid, leaf.extent);
    for v in g.iter_mut().take(7).skip(3) {
        *v *= POS_SCALE;
    }
    for v in g.iter_mut().skip(7) {
        *v = v.clamp(0.0, 10.0);
    }
    g
}

/// The frame of fruit node `fruit` from predicted classes and geometry: origin at the observed
/// mean plus the predicted offset, x toward the axis (from its points) of the stem nearest in
/// the xy-plane among nodes predicted as stems.
pub fn predicted_frame(src: &SceneSource, classes: &[OrganClass], offsets_m: &[[f32; 3]], fruit: usize) -> FruitFrame {
    let c = src.nodes[fruit].centroid + Vec3::from_array(offsets_m[fruit]);
    let xy = |v: Vec3| Vec3::new(v.x, v.y, 0.0);
    let stem = (0..src.nodes.len()).filter(|&j| classes[j] == OrganClass::Stem).min_by(|&a, &b| {
        (xy(src.nodes[a].centroid) - xy(c))
            .length()
            .total_cmp(&(xy(src.nodes[b].centroid) - xy(c)).length())
            .then(a.cmp(&b))
    });
    let axis = stem.map(|s| stem_axis(&src.points[s])).unwrap_or_default();
    frame_from_axis(c, &axis)
}

impl SgDor {
    /// Builds the network's variables under `root` (the same names for a given config).
    pub fn new(root: &nn::Path, cfg: &ModelConfig) -> Self {
        let d = cfg.id_dim();
        let nd = cfg.node_dim();
        let gnn = cfg
            .has_gnn()
            .then(|| ResGine::new(root / "gnn", d + NUM_CLASSES, cfg.gnn_hidden, cfg.gnn_layers, cfg.dropout));
        Self {
            cfg: cfg.clone(),
            formulation: Formulation::Factored,
            encoder: PointNetMsg::new(root / "encoder", &cfg.encoder),
            local: LocalHead::new(root / "local_head", d, cfg.local_hidden, cfg.dropout),
            gnn,
            heads: Heads::new(root / "heads", nd, cfg.head_hidden, cfg.dropout),
            occl: OcclusionModule::new(root / "occlusion", nd, &cfg.occlusion, cfg.head_hidden, cfg.dropout),
        }
    }

    /// Forward pass up to `stage`. Fails only if a tensor the pass reads back (predicted
    /// classes, offsets) cannot be converted.
    pub fn forward(&self, batch: &PreparedBatch, stage: Stage, mode: QueryMode, train: bool) -> Result<Output> {
        self.forward_with(batch, stage, mode, train, self.formulation)
    }

    /// [`SgDor::forward`] in the given formulation.
    pub fn forward_with(
        &self,
        batch: &PreparedBatch,
        stage: Stage,
        mode: QueryMode,
        train: bool,
        formulation: Formulation,
    ) -> Result<Output> {
        let n = batch.nodes() as i64;
        let np = self.cfg.encoder.points as i64;
        let pts = Tensor::from_slice(&batch.points).view([n * np, 3]);
        let h_id = self.encoder.forward_with(&pts, &batch.index, formulation);
        let local_logits = self.local.forward(&h_id, train);
        let mut out = Output {
            local_logits,
            graphs: Vec::new(),
            edge_offset: vec![0],
            heads: None,
            queries: Vec::new(),
            occl: None,
            max_leaves: 0,
        };
        if stage == Stage::Local {
            return Ok(out);
        }
        // Type-aware candidate graph from the local head's classes.
        let local_classes = argmax_classes(&out.local_logits)?;
        let (graphs, edge_offset, edges, prior) = candidate_edges(batch, &local_classes, &self.cfg.graph);
        out.graphs = graphs;
        out.edge_offset = edge_offset;
        let h = match (&self.gnn, self.cfg.node_features) {
            (Some(gnn), nf) => {
                let h_gnn = gnn.forward(
                    &Tensor::cat(&[h_id.shallow_clone(), out.local_logits.shallow_clone()], 1),
                    &edges,
                    train,
                );
                if nf == NodeFeatures::GnnOnly { h_gnn } else { Tensor::cat(&[h_id, h_gnn], 1) }
            }
            (None, _) => h_id,
        };
        let heads = self.heads.forward_with(&h, &edges.src, &edges.dst, &prior, train, formulation);
        let need_pred = mode != QueryMode::Labels && stage == Stage::Full;
        let (node_classes, offsets_m) = if need_pred {
            let unit = self.cfg.loss.geom_unit as f32;
            let off = f32s(&heads.offset)?;
            (
                argmax_classes(&heads.node_logits)?,
                off.chunks(3).map(|c| [c[0] * unit, c[1] * unit, c[2] * unit]).collect::<Vec<_>>(),
            )
        } else {
            (Vec::new(), Vec::new())
        };
        out.heads = Some(heads);
        if stage < Stage::Full {
            return Ok(out);
        }
        // Occlusion queries.
        for (s, scene) in batch.scenes.iter().enumerate() {
            let base = batch.node_offset[s];
            let classes = if need_pred { &node_classes[base..batch.node_offset[s + 1]] } else { &[][..] };
            let offs = if need_pred { &offsets_m[base..batch.node_offset[s + 1]] } else { &[][..] };
            let qs: Vec<Query> = match mode {
                QueryMode::Labels => scene_label_queries(scene, |f| f.frame),
                QueryMode::LabelsPredictedFrames => {
                    scene_label_queries(scene, |f| predicted_frame(scene, classes, offs, f.node))
                }
                QueryMode::Predicted => {
                    let r = self.cfg.occlusion.candidate_radius;
                    (0..scene.nodes.len())
                        .filter(|&i| classes[i] == OrganClass::Fruit)
                        .map(|i| {
                            let ci = scene.nodes[i].centroid;
                            let leaves = (0..scene.nodes.len())
                                .filter(|&j| {
                                    classes[j] == OrganClass::Leaf && (scene.nodes[j].centroid - ci).length() <= r
                                })
                                .map(Some)
                                .collect();
                            Query { fruit: i, frame: predicted_frame(scene, classes, offs, i), leaves, target: None }
                        })
                        .collect()
                }
            };
            out.queries.push(qs);
        }
        let far = self.cfg.occlusion.far_field.then_some(&local_classes[..]);
        let (inp, l) = occlusion_input(batch, &out.queries, far);
        out.max_leaves = l;
        out.occl = Some(self.occl.forward_with(&h, &inp, train, formulation));
        Ok(out)
    }
}

/// The labels' queries of one scene (fruits, candidates), frames from `frame`.
fn scene_label_queries(scene: &SceneSource, frame: impl Fn(&FruitTarget) -> FruitFrame) -> Vec<Query> {
    let Some(t) = scene.targets.as_ref() else { return Vec::new() };
    t.fruits
        .iter()
        .enumerate()
        .map(|(ti, f)| Query { fruit: f.node, frame: frame(f), leaves: f.leaves.clone(), target: Some(ti) })
        .collect()
}

/// The occlusion queries of [`QueryMode::Labels`] per scene of `batch`.
pub fn label_queries(batch: &PreparedBatch) -> Vec<Vec<Query>> {
    batch.scenes.iter().map(|s| scene_label_queries(s, |f| f.frame)).collect()
}

/// The candidate graph of every scene of `batch` built with node classes `classes` (batch
/// order), as tensors: graphs, first edge per scene (plus the total), GINE edges and the edge
/// prior w_uv `[E, 7]`.
pub fn candidate_edges(
    batch: &PreparedBatch,
    classes: &[OrganClass],
    cfg: &crate::graph::GraphConfig,
) -> (Vec<CandidateGraph>, Vec<usize>, EdgeTensors, Tensor) {
    let (mut graphs, mut edge_offset) = (Vec::new(), vec![0]);
    let (mut src, mut dst, mut gfeat, mut prior) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (s, scene) in batch.scenes.iter().enumerate() {
        let base = batch.node_offset[s];
        let nodes: Vec<Node> =
            scene.nodes.iter().enumerate().map(|(i, nd)| Node { class: classes[base + i], ..nd.clone() }).collect();
        let g = build_candidate_graph(nodes, cfg);
        for e in &g.edges {
            src.push((base + e.src) as i64);
            dst.push((base + e.dst) as i64);
            let dc = e.delta * POS_SCALE;
            let d = e.distance * POS_SCALE;
            gfeat.extend([dc.x, dc.y, dc.z, d]);
            let flag = |b: u8| if e.sources & b != 0 { 1.0 } else { 0.0 };
            prior.extend([dc.x, dc.y, dc.z, d, flag(EDGE_KNN), flag(EDGE_RADIUS), flag(EDGE_STEM)]);
        }
        edge_offset.push(src.len());
        graphs.push(g);
    }
    let e = src.len() as i64;
    let edges = EdgeTensors {
        src: Tensor::from_slice(&src),
        dst: Tensor::from_slice(&dst),
        feat: Tensor::from_slice(&gfeat).view([e, 4]),
    };
    let prior = Tensor::from_slice(&prior).view([e, 7]);
    (graphs, edge_offset, edges, prior)
}

/// The occlusion input of `queries` (per scene of `batch`) and the padded candidate count L;
/// with `far_classes` (the network's node classes, batch order: the config's `far_field` is on)
/// also the far-field cover of every query, its leaves by the cloud's classes where the cloud
/// has them (as the `silhouette` ranker reads them), else by `far_classes`.
pub fn occlusion_input(
    batch: &PreparedBatch,
    queries: &[Vec<Query>],
    far_classes: Option<&[OrganClass]>,
) -> (OcclusionInput, usize) {
    let f: usize = queries.iter().map(|q| q.len()).sum();
    let l = queries.iter().flatten().map(|q| q.leaves.len()).max().unwrap_or(0).max(1);
    let mut fruit_idx = Vec::with_capacity(f);
    let mut leaf_idx = vec![0i64; f * l];
    let mut mask = vec![false; f * l];
    let mut pair = vec![0f32; f * l * PAIR_GEOMETRY_DIM];
    let mut cues = vec![0f32; f * K * l * CUE_DIM];
    let mut qi = 0;
    for (s, scene) in batch.scenes.iter().enumerate() {
        let base = batch.node_offset[s];
        for q in &queries[s] {
            fruit_idx.push((base + q.fruit) as i64);
            let fnode = &scene.nodes[q.fruit];
            let dirs = q.frame.directions();
            for (j, leaf) in q.leaves.iter().enumerate() {
                let Some(leaf) = *leaf else { continue };
                let lnode = &scene.nodes[leaf];
                leaf_idx[qi * l + j] = (base + leaf) as i64;
                mask[qi * l + j] = true;
                let g = scaled_pair_geometry(&q.frame, fnode, lnode);
                pair[(qi * l + j) * PAIR_GEOMETRY_DIM..][..PAIR_GEOMETRY_DIM].copy_from_slice(&g);
                for (k, d) in dirs.iter().enumerate() {
                    let r = direction_cues(*d, fnode.centroid, lnode.centroid);
                    let at = ((qi * K + k) * l + j) * CUE_DIM;
                    cues[at] = r[0] * POS_SCALE;
                    cues[at + 1] = r[1] * POS_SCALE;
                }
            }
            qi += 1;
        }
    }
    let (fi, li) = (f as i64, l as i64);
    let far = far_classes.map(|classes| {
        let per_query: Vec<(usize, &Query)> =
            queries.iter().enumerate().flat_map(|(s, qs)| qs.iter().map(move |q| (s, q))).collect();
        let leaves: Vec<Vec<FarLeaf>> = batch
            .scenes
            .par_iter()
            .enumerate()
            .map(|(s, scene)| {
                if scene.has_classes {
                    let own: Vec<OrganClass> = scene.nodes.iter().map(|n| n.class).collect();
                    far_leaves(scene, &own)
                } else {
                    far_leaves(scene, &classes[batch.node_offset[s]..batch.node_offset[s + 1]])
                }
            })
            .collect();
        let phi: Vec<f32> = per_query
            .par_iter()
            .flat_map_iter(|&(s, q)| far_field_cover(&batch.scenes[s], &leaves[s], q).into_iter().flatten())
            .collect();
        Tensor::from_slice(&phi).view([fi, K as i64, FAR_FIELD_DIM as i64])
    });
    let inp = OcclusionInput {
        fruit: Tensor::from_slice(&fruit_idx),
        leaf: Tensor::from_slice(&leaf_idx).view([fi, li]),
        mask: Tensor::from_slice(&mask).view([fi, li]),
        pair: Tensor::from_slice(&pair).view([fi, li, PAIR_GEOMETRY_DIM as i64]),
        cues: Tensor::from_slice(&cues).view([fi, K as i64, li, CUE_DIM as i64]),
        far,
    };
    (inp, l)
}
