//! `pushability`: a non-learned control for push-aware rankers. A leaf is worth pushing when it
//! alone hides much of the fruit and swings out of the way easily:
//!
//! score = exclusive share × swing,
//!
//! * exclusive share: the fraction of the fruit's projected disc that this leaf's observed
//!   points cover and no other leaf's do (the silhouette ranker's projection and splats,
//!   [`super::silhouette`]): what removing the leaf alone would reveal;
//! * swing = lever / (lever + size), from the leaf's observed points: lever = distance from the
//!   nearest stem point of the cloud seen (where the leaf hangs from) to the leaf's centroid,
//!   size = the largest side of the points' bounding box (the blade length). Pushing a leaf
//!   rotates it about its attachment; the rotation that moves a blade of size `size` out of the
//!   view is about size / lever, and the springs resist in proportion, so a long lever and a
//!   small blade swing out easily. Without stem points (a cloud that shows none) swing = 1.
//!
//! Nothing in it is fitted: no constant, no weight (docs/design.md#rankers). The union estimate
//! is the silhouette ranker's (covered fraction of the disc).

use super::silhouette::{FruitSlots, ScenePoints, disc_coverage};
use super::{Ranker, Ranking, SceneInput, SceneRanking};
use crate::graph::nodes::instance_indices;
use crate::occlusion::{FruitLabels, K};
use crate::plant::OrganClass;
use anyhow::{Context, Result};
use parry3d::math::Vec3;
use rayon::prelude::*;
use std::collections::HashMap;

/// The pushability ranker.
pub struct PushabilityRanker;

/// Swing-out score of a leaf instance's points (see the module docs) given the stem points.
pub fn swing(leaf: &[Vec3], stem: &[Vec3]) -> f64 {
    if leaf.is_empty() || stem.is_empty() {
        return 1.0;
    }
    let c = leaf.iter().copied().fold(Vec3::ZERO, |a, p| a + p) / leaf.len() as f32;
    let (lo, hi) = leaf
        .iter()
        .fold((Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    let size = (hi - lo).max_element() as f64;
    let lever = stem.iter().map(|s| (*s - c).length()).fold(f32::INFINITY, f32::min) as f64;
    if lever + size <= 0.0 { 1.0 } else { lever / (lever + size) }
}

fn rank_fruit(
    sp: &ScenePoints,
    swings: &HashMap<u32, f64>,
    input: &SceneInput<'_>,
    f: &FruitLabels,
    s: f32,
) -> Result<[Ranking; K]> {
    let slots = FruitSlots::new(input, f);
    let rankings: Vec<Ranking> = disc_coverage(sp, input, f, &slots, s)?
        .into_iter()
        .map(|c| {
            let n = c.disc.max(1) as f64;
            let mut scores = vec![f64::NAN; f.candidates.len()];
            for (slot, &ex) in c.exclusive.iter().enumerate() {
                let w = swings.get(&slots.instance[slot]).copied().unwrap_or(1.0);
                let x = &mut scores[slots.candidate[slot]];
                *x = x.max(ex as f64 / n * w);
            }
            Ranking { scores, union: Some(c.any as f64 / n) }
        })
        .collect();
    rankings.try_into().map_err(|_| anyhow::anyhow!("internal: direction count"))
}

impl Ranker for PushabilityRanker {
    fn name(&self) -> &str {
        "pushability"
    }

    fn rank_scene(&self, input: &SceneInput<'_>) -> Result<SceneRanking> {
        let cloud = &input.seen.cloud;
        let sp = ScenePoints::new(cloud, None);
        let mut stem = Vec::new();
        let mut leaves: Vec<(u32, Vec<Vec3>)> = Vec::new();
        for (inst, idx) in instance_indices(cloud) {
            let pts = || idx.iter().map(|&i| Vec3::from_array(cloud.points[i])).collect::<Vec<_>>();
            match OrganClass::from_id(cloud.class[idx[0]]) {
                Some(OrganClass::Stem) => stem.extend(pts()),
                Some(OrganClass::Leaf) => leaves.push((inst, pts())),
                _ => {}
            }
        }
        let swings: HashMap<u32, f64> = leaves.par_iter().map(|(inst, p)| (*inst, swing(p, &stem))).collect();
        let s = input.labels.voxel_size;
        input
            .labels
            .fruits
            .par_iter()
            .map(|f| rank_fruit(&sp, &swings, input, f, s).with_context(|| input.loaded.dir.display().to_string()))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn swing_grows_with_the_lever_and_falls_with_the_blade() {
        let stem: Vec<Vec3> = (0..=100).map(|i| Vec3::new(0.0, 0.0, i as f32 * 0.01)).collect();
        let blade = |x: f32, len: f32| vec![Vec3::new(x - len / 2.0, 0.0, 0.5), Vec3::new(x + len / 2.0, 0.0, 0.5)];
        // Lever 0.1, size 0.1 → 1/2; lever 0.3 → 3/4; lever 0.1, size 0.3 → 1/4.
        assert!((swing(&blade(0.1, 0.1), &stem) - 0.5).abs() < 1e-6);
        assert!((swing(&blade(0.3, 0.1), &stem) - 0.75).abs() < 1e-6);
        assert!((swing(&blade(0.1, 0.3), &stem) - 0.25).abs() < 1e-6);
        assert_eq!(swing(&blade(0.1, 0.1), &[]), 1.0);
    }
}
