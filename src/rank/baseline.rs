//! Non-learned geometric baselines that read only the observed point cloud: `random`, `nearest`
//! and `frontal`.

use super::{Ranker, Ranking, SceneInput};
use crate::occlusion::FruitLabels;
use crate::util::derive_seed;
use anyhow::{Context, Result};
use parry3d::math::Vec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Uniform random scores and union, seeded per (seed, scene, fruit, direction).
pub struct RandomRanker {
    /// Selected name.
    pub name: String,
    /// Base seed.
    pub seed: u64,
}

impl Ranker for RandomRanker {
    fn name(&self) -> &str {
        &self.name
    }

    fn rank_query(&self, input: &SceneInput<'_>, f: &FruitLabels, k: usize) -> Result<Ranking> {
        let stream = ((input.index as u64) << 40) ^ ((f.fruit as u64) << 8) ^ k as u64;
        let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(self.seed, stream));
        Ok(Ranking {
            scores: f.candidates.iter().map(|_| rng.random::<f64>()).collect(),
            union: Some(rng.random::<f64>()),
        })
    }
}

/// The observed fruit's node: its centroid and extent.
fn fruit_geometry(input: &SceneInput<'_>, fruit: u32) -> Result<(Vec3, Vec3)> {
    let n = input
        .fruit_node(fruit)
        .with_context(|| format!("{}: fruit {fruit} has no points in the cloud seen", input.loaded.dir.display()))?;
    Ok((n.centroid, n.extent))
}

/// Ranks by closeness of the leaf's observed centroid to the fruit's (no union estimate).
pub struct NearestRanker;

impl Ranker for NearestRanker {
    fn name(&self) -> &str {
        "nearest"
    }

    /// The same scores along every direction.
    fn rank_query(&self, input: &SceneInput<'_>, f: &FruitLabels, _k: usize) -> Result<Ranking> {
        let (cf, _) = fruit_geometry(input, f.fruit)?;
        let scores = input.candidate_scores(f, |n| -((n.centroid - cf).length() as f64));
        Ok(Ranking { scores, union: None })
    }
}

/// Ranks leaves in front of the fruit (positive depth along d_k) by the lateral overlap of their
/// bounding spheres with the fruit's, seen along d_k; leaves behind score 0. The union estimate
/// is the noisy-OR of the overlaps.
pub struct FrontalRanker;

/// Overlap in [0, 1] of two discs of radii `ra`, `rb` whose centres are `lateral` apart,
/// linearised: 1 when concentric, 0 when they stop touching.
fn disc_overlap(lateral: f32, ra: f32, rb: f32) -> f32 {
    (1.0 - lateral / (ra + rb).max(1e-6)).clamp(0.0, 1.0)
}

impl Ranker for FrontalRanker {
    fn name(&self) -> &str {
        "frontal"
    }

    fn rank_query(&self, input: &SceneInput<'_>, f: &FruitLabels, k: usize) -> Result<Ranking> {
        let d = f.frame.direction(k);
        let (cf, ef) = fruit_geometry(input, f.fruit)?;
        let rf = 0.5 * ef.max_element();
        let mut miss = 1.0f64;
        // Every instance of every candidate counts once in the union; a candidate scores its
        // best instance.
        let scores = input.candidate_scores(f, |n| {
            let delta = n.centroid - cf;
            let depth = delta.dot(d);
            let lateral = (delta - d * depth).length();
            let overlap = if depth > 0.0 { disc_overlap(lateral, rf, 0.5 * n.extent.max_element()) } else { 0.0 };
            miss *= 1.0 - overlap as f64;
            overlap as f64
        });
        Ok(Ranking { scores, union: Some(1.0 - miss) })
    }
}
