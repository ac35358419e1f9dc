//! From a segmented point cloud (and, for training, its ground truth) to what the network
//! reads: per-instance point sets of N_p centred points, observed nodes, and targets.
//!
//! Shoot points (petioles) are left out of the point sets, as the paper removes shoot-level
//! clusters; an instance made only of shoot points keeps them.

use crate::cloud::PointCloud;
use crate::dataset::{LoadedScene, ObservedScene};
use crate::graph::Node;
use crate::graph::nodes::instance_indices;
use crate::occlusion::{FruitFrame, K, SceneLabels};
use crate::plant::OrganClass;
use crate::util::derive_seed;
use anyhow::{Result, bail};
use parry3d::math::Vec3;
use rand::seq::index::sample;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::collections::HashMap;

/// One fruit's occlusion supervision over query slots: per candidate leaf of the labels (in
/// their ascending id order) one slot per instance mapped to it, or one empty slot when it has
/// none. On the complete cloud that is one slot per candidate.
#[derive(Clone, Debug)]
pub struct FruitTarget {
    /// Fruit node index (the fruit's largest instance).
    pub node: usize,
    /// Fruit id (ground-truth organ).
    pub fruit: u32,
    /// The labels' fruit-local frame.
    pub frame: FruitFrame,
    /// Per slot its node index; `None` where the candidate has no instance in the cloud.
    pub leaves: Vec<Option<usize>>,
    /// Per slot the index of its candidate in the labels' list.
    pub candidate: Vec<usize>,
    /// Union o_ik.
    pub union: [f32; K],
    /// Potentials per slot (its candidate's: every piece of a split leaf carries the leaf's).
    pub potential: Vec<[f32; K]>,
    /// Masses per slot (its candidate's).
    pub mass: Vec<[f32; K]>,
}

/// Ground truth of a scene, aligned with its nodes.
#[derive(Clone, Debug)]
pub struct SceneTargets {
    /// Class id per node.
    pub class: Vec<i64>,
    /// True centroid − observed mean, metres, per node.
    pub offset: Vec<[f32; 3]>,
    /// True (complete-mesh) extent, metres, per node.
    pub extent: Vec<[f32; 3]>,
    /// Attachments as node-index pairs (both orders) → relation type.
    pub attach: HashMap<(usize, usize), i64>,
    /// Occlusion supervision per labelled fruit.
    pub fruits: Vec<FruitTarget>,
}

/// A scene as the network sees it before sampling.
#[derive(Clone, Debug)]
pub struct SceneSource {
    /// Scene index (seeds the deterministic sampling).
    pub index: u32,
    /// Observed nodes, ascending instance id; `class` is the cloud's class if it has one, else
    /// leaf (a placeholder the model replaces by its prediction).
    pub nodes: Vec<Node>,
    /// Points per node (shoot points dropped when others exist).
    pub points: Vec<Vec<[f32; 3]>>,
    /// Whether the cloud carried classes.
    pub has_classes: bool,
    /// Ground truth, if known.
    pub targets: Option<SceneTargets>,
}

/// Builds the nodes and point sets of a cloud. `has_classes = false` ignores the class column.
pub fn source_from_cloud(index: u32, cloud: &PointCloud, has_classes: bool) -> Result<SceneSource> {
    let mut nodes = Vec::new();
    let mut points = Vec::new();
    for (instance, all) in instance_indices(cloud) {
        let blade: Vec<usize> =
            all.iter().copied().filter(|&i| cloud.shoot.get(i).copied().unwrap_or(0) == 0).collect();
        let idx = if blade.is_empty() { all } else { blade };
        let class = if has_classes {
            match OrganClass::from_id(cloud.class[idx[0]]) {
                Some(c) => c,
                None => bail!("instance {instance}: class id {} is not 0–3", cloud.class[idx[0]]),
            }
        } else {
            OrganClass::Leaf
        };
        let pts: Vec<[f32; 3]> = idx.iter().map(|&i| cloud.points[i]).collect();
        let mut sum = Vec3::ZERO;
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for p in &pts {
            let p = Vec3::from_array(*p);
            sum += p;
            lo = lo.min(p);
            hi = hi.max(p);
        }
        nodes.push(Node { instance, class, centroid: sum / pts.len() as f32, extent: hi - lo, points: pts.len() });
        points.push(pts);
    }
    if nodes.is_empty() {
        bail!("the cloud has no points");
    }
    Ok(SceneSource { index, nodes, points, has_classes, targets: None })
}

/// Builds a training/evaluation source from a generated scene's complete cloud and its labels
/// (`None`: no occlusion targets, e.g. for inference).
pub fn source_from_scene(index: u32, loaded: &LoadedScene, labels: Option<&SceneLabels>) -> Result<SceneSource> {
    source_from_view(index, loaded, &ObservedScene::complete(&loaded.cloud), labels)
}

/// Builds a source from the cloud `seen` shows of a generated scene (complete or observed), with
/// targets from the complete geometry mapped through `seen`'s instance → organ map: a node's
/// class, offset (true centroid − observed mean) and extent are its organ's; attachments join
/// every instance of the parent organ with every instance of the child; a labelled fruit is a
/// query when it has an instance (its largest), with one slot per instance of each candidate.
pub fn source_from_view(
    index: u32,
    loaded: &LoadedScene,
    seen: &ObservedScene<'_>,
    labels: Option<&SceneLabels>,
) -> Result<SceneSource> {
    let mut src = source_from_cloud(index, &seen.cloud, true)?;
    let organs = &loaded.file.organs;
    let node_of: HashMap<u32, usize> = src.nodes.iter().enumerate().map(|(i, n)| (n.instance, i)).collect();
    let mut class = Vec::with_capacity(src.nodes.len());
    let mut offset = Vec::with_capacity(src.nodes.len());
    let mut extent = Vec::with_capacity(src.nodes.len());
    for n in &src.nodes {
        let organ = seen.organ_of(n.instance);
        let Some(o) = organ.and_then(|o| organs.get(o as usize)) else {
            bail!("instance {} has no organ record in scene.json", n.instance)
        };
        class.push(o.class_id as i64);
        let c = Vec3::from_array(o.centroid) - n.centroid;
        offset.push(c.to_array());
        extent.push(o.extent);
    }
    let mut attach = HashMap::new();
    for a in &loaded.file.attachments {
        for (pi, ci) in seen.attachment_pairs(a.parent, a.child) {
            if let (Some(&p), Some(&c)) = (node_of.get(&pi), node_of.get(&ci)) {
                attach.insert((p, c), a.kind.id() as i64);
                attach.insert((c, p), a.kind.id() as i64);
            }
        }
    }
    let mut fruits = Vec::new();
    if let Some(labels) = labels {
        for f in &labels.fruits {
            let Some(&node) = seen.main_instance(f.fruit).and_then(|i| node_of.get(&i)) else { continue };
            let mut t = FruitTarget {
                node,
                fruit: f.fruit,
                frame: f.frame,
                leaves: Vec::new(),
                candidate: Vec::new(),
                union: f.union,
                potential: Vec::new(),
                mass: Vec::new(),
            };
            for (j, c) in f.candidates.iter().enumerate() {
                let nodes: Vec<usize> =
                    seen.instances_of(c.leaf).iter().filter_map(|i| node_of.get(i).copied()).collect();
                let slots: Vec<Option<usize>> =
                    if nodes.is_empty() { vec![None] } else { nodes.into_iter().map(Some).collect() };
                for slot in slots {
                    t.leaves.push(slot);
                    t.candidate.push(j);
                    t.potential.push(c.potential);
                    t.mass.push(c.mass);
                }
            }
            fruits.push(t);
        }
    }
    src.targets = Some(SceneTargets { class, offset, extent, attach, fruits });
    Ok(src)
}

/// Augmentation of the sampled points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Augment {
    /// Gaussian jitter σ, metres.
    pub jitter: f64,
    /// Fraction of sampled points replaced by copies of the others.
    pub dropout: f64,
}

impl Augment {
    /// No augmentation.
    pub const NONE: Augment = Augment { jitter: 0.0, dropout: 0.0 };
}

/// Samples `n` points per node (without replacement when the node has enough, else all of
/// them plus random repeats), applies `aug`, and centres each set on its mean. Seeded by
/// `(seed, node)`, so scenes can be prepared in any order or thread.
pub fn sample_points(src: &SceneSource, n: usize, aug: Augment, seed: u64) -> Vec<Vec<[f32; 3]>> {
    src.points
        .iter()
        .enumerate()
        .map(|(i, pts)| {
            let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(seed, i as u64));
            let mut out: Vec<[f32; 3]> = if pts.len() >= n {
                sample(&mut rng, pts.len(), n).into_iter().map(|j| pts[j]).collect()
            } else {
                let mut v = pts.clone();
                while v.len() < n {
                    v.push(pts[rng.random_range(0..pts.len())]);
                }
                v
            };
            if aug.dropout > 0.0 {
                let drop = ((n as f64) * aug.dropout).round() as usize;
                if drop > 0 && drop < n {
                    let chosen = sample(&mut rng, n, drop).into_vec();
                    let mut dropped = vec![false; n];
                    for &j in &chosen {
                        dropped[j] = true;
                    }
                    let kept: Vec<usize> = (0..n).filter(|&j| !dropped[j]).collect();
                    for &j in &chosen {
                        out[j] = out[kept[rng.random_range(0..kept.len())]];
                    }
                }
            }
            // A non-finite σ (rejected by the config check anyway) means no jitter, not a panic.
            if let Some(normal) = (aug.jitter > 0.0).then(|| Normal::new(0.0f32, aug.jitter as f32).ok()).flatten() {
                for p in &mut out {
                    for c in p.iter_mut() {
                        *c += normal.sample(&mut rng);
                    }
                }
            }
            let mean = out.iter().fold([0.0f32; 3], |a, p| [a[0] + p[0], a[1] + p[1], a[2] + p[2]]);
            let m = [mean[0] / n as f32, mean[1] / n as f32, mean[2] / n as f32];
            for p in &mut out {
                for c in 0..3 {
                    p[c] -= m[c];
                }
            }
            out
        })
        .collect()
}

/// A stem's axis polyline from its points: means of 2 cm height bins, bottom to top.
pub fn stem_axis(points: &[[f32; 3]]) -> Vec<Vec3> {
    const BIN: f32 = 0.02;
    let mut bins: std::collections::BTreeMap<i32, (Vec3, u32)> = Default::default();
    for p in points {
        let e = bins.entry((p[2] / BIN).floor() as i32).or_insert((Vec3::ZERO, 0));
        e.0 += Vec3::from_array(*p);
        e.1 += 1;
    }
    bins.values().map(|(s, n)| *s / *n as f32).collect()
}
