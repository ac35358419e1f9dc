//! `sgdor predict`: the inferred scene graph of a scene folder or of any instance-segmented PLY
//! (x, y, z, integer `instance`; `class` optional and not read by the network): nodes with class,
//! offset and extent, attachment edges with probabilities, and per fruit and direction the
//! ranked candidate occluders and the union estimate. Everything comes from the network:
//! fruits and leaves from its node classes, candidates within the radius, frames from
//! predicted classes and geometry.

use super::checkpoint::Model;
use super::infer::infer;
use super::input::{SceneSource, source_from_cloud};
use super::net::{QueryMode, f32s};
use crate::cloud::ply::read_cloud;
use crate::dataset::load_observation;
use crate::dataset::observation::check_observation;
use crate::error::{Setting, SettingError};
use crate::occlusion::K;
use crate::occlusion::frame::DIRECTION_NAMES;
use crate::plant::OrganClass;
use crate::util::write_atomic;
use anyhow::{Result, bail};
use serde::Serialize;
use std::path::Path;
use std::sync::Arc;
use tch::Kind;

/// One node of the predicted graph.
#[derive(Clone, Debug, Serialize)]
pub struct NodeOut {
    /// Instance id.
    pub instance: u32,
    /// Predicted class.
    pub class: String,
    /// Class probabilities (stem, leaf, peduncle, fruit).
    pub class_probs: [f32; 4],
    /// Observed mean of its points, metres.
    pub observed_centroid: [f32; 3],
    /// Predicted centroid offset, metres.
    pub offset: [f32; 3],
    /// Observed centroid + offset.
    pub centroid: [f32; 3],
    /// Predicted extent, metres.
    pub extent: [f32; 3],
    /// Points of the instance.
    pub points: usize,
}

/// One candidate edge with its predicted existence and relation type.
#[derive(Clone, Debug, Serialize)]
pub struct EdgeOut {
    /// Source instance.
    pub src: u32,
    /// Destination instance.
    pub dst: u32,
    /// Existence probability.
    pub probability: f32,
    /// Most likely relation type.
    pub relation: String,
}

/// One direction of one fruit.
#[derive(Clone, Debug, Serialize)]
pub struct DirectionOut {
    /// Index 0–17.
    pub k: usize,
    /// Short name of d_k (docs/design.md#fruit-local-frame-and-the-18-directions).
    pub name: &'static str,
    /// World direction d_k (fruit toward viewer).
    pub direction: [f32; 3],
    /// Predicted union occlusion.
    pub union: f32,
    /// Candidate leaves (instance ids), highest rank score first.
    pub ranked: Vec<u32>,
    /// Their rank scores, same order.
    pub scores: Vec<f32>,
    /// Their potentials σ(ŝ), same order.
    pub potentials: Vec<f32>,
}

/// One fruit's occlusion predictions.
#[derive(Clone, Debug, Serialize)]
pub struct FruitOut {
    /// Fruit instance.
    pub fruit: u32,
    /// Predicted frame.
    pub frame: crate::occlusion::FruitFrame,
    /// Candidate leaves (instance ids).
    pub candidates: Vec<u32>,
    /// All 18 directions.
    pub directions: Vec<DirectionOut>,
}

/// The file `sgdor predict` writes.
#[derive(Clone, Debug, Serialize)]
pub struct SceneGraphOut {
    /// Format tag.
    pub format: &'static str,
    /// Input path.
    pub input: String,
    /// The observation of the scene folder read, if one was (instances are its instances).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub observation: Option<String>,
    /// Model config preset and variant.
    pub model: String,
    /// Nodes, ascending instance.
    pub nodes: Vec<NodeOut>,
    /// Candidate edges with existence probability ≥ 0.5.
    pub attachments: Vec<EdgeOut>,
    /// Every candidate edge's probability (src, dst, p), for other thresholds.
    pub candidate_edges: Vec<(u32, u32, f32)>,
    /// Per predicted fruit.
    pub fruits: Vec<FruitOut>,
}

const RELATIONS: [&str; 3] = ["stem_leaf", "stem_peduncle", "peduncle_fruit"];

/// Reads INPUT: a generated scene folder (its `cloud.ply`, or with `observation` the cloud of
/// that observation, `observed/NAME/cloud.ply`) or a PLY file.
pub fn read_input(input: &Path, observation: Option<&str>) -> Result<SceneSource> {
    let cloud = match observation {
        Some(name) => {
            if !input.is_dir() {
                return Err(SettingError::new(
                    Setting::Observation,
                    format!("`{name}`: {} is not a scene folder (an observation belongs to one)", input.display()),
                )
                .into());
            }
            check_observation(input, name)?;
            let obs = load_observation(input, name)?;
            if obs.cloud.is_empty() {
                bail!("{}: the observed cloud has no points", obs.dir.display());
            }
            obs.cloud
        }
        None => {
            let ply = if input.is_dir() { input.join("cloud.ply") } else { input.to_path_buf() };
            if !ply.is_file() {
                bail!("{}: no such scene folder or PLY file", input.display());
            }
            let loaded = read_cloud(&ply)?;
            if loaded.cloud.is_empty() {
                bail!("{}: the cloud has no points", ply.display());
            }
            loaded.cloud
        }
    };
    let instances: std::collections::BTreeSet<u32> = cloud.instance.iter().copied().collect();
    if instances.len() > crate::limits::MAX_INSTANCES {
        bail!(
            "{}: {} instances, beyond the {} a scene graph may have",
            input.display(),
            instances.len(),
            crate::limits::MAX_INSTANCES
        );
    }
    // The network reads only coordinates; a class column is not needed.
    source_from_cloud(0, &cloud, false)
}

/// Predicts the scene graph of `input` (with `observation`: of that observation of the scene
/// folder `input`).
pub fn predict(model: &Model, input: &Path, observation: Option<&str>) -> Result<SceneGraphOut> {
    let src = Arc::new(read_input(input, observation)?);
    let (batch, out) = infer(model, src.clone(), QueryMode::Predicted)?;
    let (Some(heads), Some(occl)) = (&out.heads, &out.occl) else { bail!("internal: forward stopped early") };
    let unit = model.net.cfg.loss.geom_unit as f32;
    let probs = f32s(&heads.node_logits.softmax(-1, Kind::Float))?;
    let off = f32s(&heads.offset)?;
    let ext = f32s(&heads.extent)?;
    let nodes: Vec<NodeOut> = src
        .nodes
        .iter()
        .enumerate()
        .map(|(i, n)| {
            let p: [f32; 4] = std::array::from_fn(|c| probs[4 * i + c]);
            let best = (0..4).max_by(|&a, &b| p[a].total_cmp(&p[b]).then(b.cmp(&a))).unwrap_or(1);
            let o = [off[3 * i] * unit, off[3 * i + 1] * unit, off[3 * i + 2] * unit];
            let c = n.centroid.to_array();
            NodeOut {
                instance: n.instance,
                class: OrganClass::from_id(best as u8).map(|c| c.name()).unwrap_or("leaf").to_string(),
                class_probs: p,
                observed_centroid: c,
                offset: o,
                centroid: [c[0] + o[0], c[1] + o[1], c[2] + o[2]],
                extent: [ext[3 * i] * unit, ext[3 * i + 1] * unit, ext[3 * i + 2] * unit],
                points: n.points,
            }
        })
        .collect();
    let ex = f32s(&heads.exist_logits.sigmoid())?;
    let rel = f32s(&heads.rel_logits)?;
    let mut attachments = Vec::new();
    let mut candidate_edges = Vec::new();
    for (ei, e) in out.graphs[0].edges.iter().enumerate() {
        let (s, d) = (src.nodes[e.src].instance, src.nodes[e.dst].instance);
        candidate_edges.push((s, d, ex[ei]));
        if ex[ei] >= 0.5 {
            let r = (0..3).max_by(|&a, &b| rel[3 * ei + a].total_cmp(&rel[3 * ei + b])).unwrap_or(0);
            attachments.push(EdgeOut { src: s, dst: d, probability: ex[ei], relation: RELATIONS[r].to_string() });
        }
    }
    let l = out.max_leaves.max(1);
    let rank = f32s(&occl.rank_logits)?;
    let pot = f32s(&occl.potential_logits.sigmoid())?;
    let un = f32s(&occl.union_logits.sigmoid())?;
    let mut fruits = Vec::new();
    for (qi, q) in out.queries[0].iter().enumerate() {
        let cands: Vec<(usize, u32)> =
            q.leaves.iter().enumerate().filter_map(|(j, x)| x.map(|n| (j, src.nodes[n].instance))).collect();
        let directions = (0..K)
            .map(|k| {
                let mut order: Vec<(usize, u32)> = cands.clone();
                order.sort_by(|a, b| {
                    rank[(qi * K + k) * l + b.0].total_cmp(&rank[(qi * K + k) * l + a.0]).then(a.1.cmp(&b.1))
                });
                DirectionOut {
                    k,
                    name: DIRECTION_NAMES[k],
                    direction: q.frame.direction(k).to_array(),
                    union: un[qi * K + k],
                    ranked: order.iter().map(|x| x.1).collect(),
                    scores: order.iter().map(|x| rank[(qi * K + k) * l + x.0]).collect(),
                    potentials: order.iter().map(|x| pot[(qi * K + k) * l + x.0]).collect(),
                }
            })
            .collect();
        fruits.push(FruitOut {
            fruit: src.nodes[q.fruit].instance,
            frame: q.frame,
            candidates: cands.iter().map(|c| c.1).collect(),
            directions,
        });
    }
    let _ = batch;
    Ok(SceneGraphOut {
        format: "sgdor-graph/1",
        input: input.display().to_string(),
        observation: observation.map(str::to_string),
        model: format!("{} {}", model.net.cfg.preset, model.net.cfg.variant),
        nodes,
        attachments,
        candidate_edges,
        fruits,
    })
}

/// Runs [`predict`] and writes the JSON atomically.
pub fn predict_to_file(model_dir: &Path, input: &Path, observation: Option<&str>, out: &Path) -> Result<SceneGraphOut> {
    let model = Model::load(model_dir)?;
    let g = predict(&model, input, observation)?;
    write_atomic(out, format!("{}\n", serde_json::to_string_pretty(&g)?).as_bytes())?;
    Ok(g)
}
