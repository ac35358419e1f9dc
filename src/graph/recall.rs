//! Recall of true attachments among the candidate edges of a scene (`sgdor summary --graph`
//! reads the scenes and adds them up).

use super::nodes::{ground_truth_class, nodes_from_cloud};
use super::{GraphConfig, build_candidate_graph};
use crate::cloud::PointCloud;

/// Recall of the ground-truth attachments among candidate edges, with and without E_stem.
#[derive(Clone, Debug, Default)]
pub struct GraphRecall {
    /// Attachments counted.
    pub attachments: usize,
    /// Recall of E_kNN ∪ E_rad ∪ E_stem (default settings).
    pub full: f64,
    /// Recall of E_kNN ∪ E_rad alone.
    pub without_stem_edges: f64,
    /// Mean directed candidate edges per scene (default settings).
    pub edges_per_scene: f64,
}

/// What one scene's candidate graph covers.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SceneRecall {
    /// True attachments of the scene.
    pub attachments: usize,
    /// Of them, covered by E_kNN ∪ E_rad ∪ E_stem (a fraction times the count: 1.0 per
    /// attachment found).
    pub found_full: f64,
    /// Covered by E_kNN ∪ E_rad alone.
    pub found_without_stem_edges: f64,
    /// Directed candidate edges (default settings).
    pub edges: usize,
}

/// Builds a scene's candidate graph (ground-truth classes, default settings) from its cloud and
/// measures how many of its true `(parent, child)` attachments it covers.
pub fn scene_recall(cloud: &PointCloud, attachments: &[(u32, u32)]) -> SceneRecall {
    let nodes = nodes_from_cloud(cloud, &ground_truth_class);
    let full = build_candidate_graph(nodes.clone(), &GraphConfig::default());
    let bare = build_candidate_graph(nodes, &GraphConfig { stems_per_organ: 0, ..GraphConfig::default() });
    let n = attachments.len();
    SceneRecall {
        attachments: n,
        found_full: full.attachment_recall(attachments).unwrap_or(1.0) * n as f64,
        found_without_stem_edges: bare.attachment_recall(attachments).unwrap_or(1.0) * n as f64,
        edges: full.edges.len(),
    }
}

impl GraphRecall {
    /// Pools per-scene recalls (over attachments; edges averaged over scenes).
    pub fn pool(scenes: &[SceneRecall]) -> Self {
        let n: usize = scenes.iter().map(|s| s.attachments).sum();
        let nf = n.max(1) as f64;
        GraphRecall {
            attachments: n,
            full: scenes.iter().map(|s| s.found_full).sum::<f64>() / nf,
            without_stem_edges: scenes.iter().map(|s| s.found_without_stem_edges).sum::<f64>() / nf,
            edges_per_scene: scenes.iter().map(|s| s.edges as f64).sum::<f64>() / scenes.len().max(1) as f64,
        }
    }
}
