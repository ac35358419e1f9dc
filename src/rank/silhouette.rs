//! `silhouette`: a strong non-learned baseline. Each leaf's observed points in front of the
//! fruit are projected onto the view plane and scored by the fraction of the fruit's projected
//! disc they cover; the union estimate is the covered fraction of the disc by all leaves.
//!
//! It reads the cloud seen (complete or observed): leaf instances' points, and the queried
//! fruit's largest instance. It differs from the labels in what a robot cannot know: the fruit is a disc fitted to its
//! projected points (radius = 95th percentile of their distances from the projected centroid),
//! and "in front" means nearer the viewer than the fruit's centroid, not than its surface.

use super::{Ranker, Ranking, SceneInput, SceneRanking};
use crate::graph::nodes::instance_indices;
use crate::occlusion::view::{fitted_disc_radius, splat, view_basis};
use crate::occlusion::zbuffer::SPLAT_RADIUS;
use crate::occlusion::{FruitLabels, K};
use crate::plant::OrganClass;
use anyhow::{Context, Result};
use parry3d::math::Vec3;
use rayon::prelude::*;
use std::collections::{HashMap, HashSet};

/// The silhouette-overlap ranker.
pub struct SilhouetteRanker {
    /// Selected name.
    pub name: String,
    /// Points per instance it may use (`silhouette:N`, evenly strided through the instance's
    /// points), or all of them; with fewer points each splat grows so that it covers the same
    /// area per point as the full cloud. `silhouette:128` sees what the network sees (N_p = 128).
    pub points_per_instance: Option<usize>,
}

/// A scene's points as the silhouette rankers read them.
pub(super) struct ScenePoints {
    /// Points of every leaf instance, with the instance id and its splat radius in pixels.
    pub(super) leaves: Vec<(u32, Vec3, f32)>,
    /// Points per fruit instance.
    pub(super) fruits: HashMap<u32, Vec<Vec3>>,
}

impl ScenePoints {
    /// The leaf and fruit points of the cloud seen, `points_per_instance` as
    /// [`SilhouetteRanker::points_per_instance`].
    pub(super) fn new(cloud: &crate::cloud::PointCloud, points_per_instance: Option<usize>) -> Self {
        let mut sp = ScenePoints { leaves: Vec::new(), fruits: HashMap::new() };
        for (inst, all) in instance_indices(cloud) {
            let idx: Vec<usize> = match points_per_instance {
                Some(n) if n < all.len() => (0..n).map(|j| all[j * all.len() / n]).collect(),
                _ => all.clone(),
            };
            let splat_r = SPLAT_RADIUS * (all.len() as f32 / idx.len() as f32).sqrt();
            match OrganClass::from_id(cloud.class[idx[0]]) {
                Some(OrganClass::Leaf) => {
                    sp.leaves.extend(idx.iter().map(|&i| (inst, Vec3::from_array(cloud.points[i]), splat_r)))
                }
                Some(OrganClass::Fruit) => {
                    sp.fruits.insert(inst, idx.iter().map(|&i| Vec3::from_array(cloud.points[i])).collect());
                }
                _ => {}
            }
        }
        sp
    }
}

/// What the leaves cover of one fruit's projected disc along one direction.
pub(super) struct DiscCoverage {
    /// Pixels of the disc.
    pub(super) disc: usize,
    /// Disc pixels covered by any leaf instance in front.
    pub(super) any: usize,
    /// Per slot (an instance of a candidate, see [`FruitSlots`]): disc pixels it covers.
    pub(super) covered: Vec<usize>,
    /// Per slot: disc pixels it covers and no other leaf instance in front does.
    pub(super) exclusive: Vec<usize>,
}

/// One coverage slot per instance of a candidate of a fruit; a candidate scores its best slot.
pub(super) struct FruitSlots {
    /// Per slot the index of its candidate.
    pub(super) candidate: Vec<usize>,
    /// Per slot its instance id.
    pub(super) instance: Vec<u32>,
    index: HashMap<u32, usize>,
}

impl FruitSlots {
    pub(super) fn new(input: &SceneInput<'_>, f: &FruitLabels) -> Self {
        let mut s = FruitSlots { candidate: Vec::new(), instance: Vec::new(), index: HashMap::new() };
        for (i, c) in f.candidates.iter().enumerate() {
            for &inst in input.seen.instances_of(c.leaf) {
                s.index.insert(inst, s.candidate.len());
                s.candidate.push(i);
                s.instance.push(inst);
            }
        }
        s
    }
}

/// The leaves' coverage of fruit `f`'s disc along every direction (voxel size `s`).
pub(super) fn disc_coverage(
    sp: &ScenePoints,
    input: &SceneInput<'_>,
    f: &FruitLabels,
    slots: &FruitSlots,
    s: f32,
) -> Result<Vec<DiscCoverage>> {
    let pts = input
        .seen
        .main_instance(f.fruit)
        .and_then(|i| sp.fruits.get(&i))
        .with_context(|| format!("fruit {} has no points in the cloud seen", f.fruit))?;
    let centroid = pts.iter().copied().fold(Vec3::ZERO, |a, p| a + p) / pts.len() as f32;
    Ok((0..K)
        .map(|k| {
            let d = f.frame.direction(k);
            let (u, v) = view_basis(d);
            let project = |p: Vec3| ((p - centroid).dot(u) / s, (p - centroid).dot(v) / s);
            let r = fitted_disc_radius(pts.iter().copied(), project).unwrap_or(0.5);
            let mut disc = HashSet::new();
            splat(0.0, 0.0, r, &mut |x, y| {
                disc.insert((x, y));
            });
            let mut per_leaf: Vec<HashSet<(i32, i32)>> = vec![HashSet::new(); slots.candidate.len()];
            // Per covered pixel: the first leaf instance covering it, and whether another does.
            let mut any: HashMap<(i32, i32), (u32, bool)> = HashMap::new();
            let reach = r + 1.0;
            for &(leaf, p, splat_r) in &sp.leaves {
                if (p - centroid).dot(d) <= 0.0 {
                    continue;
                }
                let (a, b) = project(p);
                if a * a + b * b > reach * reach {
                    continue;
                }
                let slot = slots.index.get(&leaf).copied();
                splat(a, b, splat_r, &mut |x, y| {
                    if disc.contains(&(x, y)) {
                        let e = any.entry((x, y)).or_insert((leaf, false));
                        if e.0 != leaf {
                            e.1 = true;
                        }
                        if let Some(i) = slot {
                            per_leaf[i].insert((x, y));
                        }
                    }
                });
            }
            let mut exclusive = vec![0usize; slots.candidate.len()];
            for &(leaf, shared) in any.values() {
                if !shared && let Some(&i) = slots.index.get(&leaf) {
                    exclusive[i] += 1;
                }
            }
            DiscCoverage {
                disc: disc.len(),
                any: any.len(),
                covered: per_leaf.iter().map(|c| c.len()).collect(),
                exclusive,
            }
        })
        .collect())
}

fn rank_fruit(sp: &ScenePoints, input: &SceneInput<'_>, f: &FruitLabels, s: f32) -> Result<[Ranking; K]> {
    let slots = FruitSlots::new(input, f);
    let rankings: Vec<Ranking> = disc_coverage(sp, input, f, &slots, s)?
        .into_iter()
        .map(|c| {
            let n = c.disc.max(1) as f64;
            let mut scores = vec![f64::NAN; f.candidates.len()];
            for (slot, &covered) in c.covered.iter().enumerate() {
                let x = &mut scores[slots.candidate[slot]];
                *x = x.max(covered as f64 / n);
            }
            Ranking { scores, union: Some(c.any as f64 / n) }
        })
        .collect();
    rankings.try_into().map_err(|_| anyhow::anyhow!("internal: direction count"))
}

impl Ranker for SilhouetteRanker {
    fn name(&self) -> &str {
        &self.name
    }

    fn rank_scene(&self, input: &SceneInput<'_>) -> Result<SceneRanking> {
        let sp = ScenePoints::new(&input.seen.cloud, self.points_per_instance);
        let s = input.labels.voxel_size;
        input
            .labels
            .fruits
            .par_iter()
            .map(|f| rank_fruit(&sp, input, f, s).with_context(|| input.loaded.dir.display().to_string()))
            .collect()
    }
}
