//! How two label sets of the same scenes agree (the z-buffer against orthographic rays through
//! the same pixel grid, in the tests and `sgdor bench agreement`): union per fruit-direction,
//! dominant occluder per ranking query, silhouette size.

use super::K;
use super::labels::SceneLabels;
use anyhow::{Result, ensure};

/// Sums over the fruit-directions of the scenes added; `a` is the reference whose dominant
/// occluders define the ranking queries (every (i, k) with Σ_j m_ijk > 0).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Agreement {
    /// Fruit-directions compared.
    pub pairs: usize,
    /// Σ |U_a − U_b|.
    pub abs_union_diff: f64,
    /// Σ (U_a − U_b).
    pub union_diff: f64,
    /// Σ silhouette pixels of `a` and of `b`.
    pub silhouette_px: [u64; 2],
    /// Ranking queries of `a` (a dominant occluder exists).
    pub queries: usize,
    /// Of them, with the same dominant occluder in `b`.
    pub dominant_agree: usize,
    /// Fruit-directions where either set has a dominant occluder.
    pub either: usize,
    /// Of them, with the same dominant occluder (or none) in both.
    pub either_agree: usize,
}

impl Agreement {
    /// Adds one scene's two label sets (same fruits in the same order).
    pub fn add(&mut self, a: &SceneLabels, b: &SceneLabels) -> Result<()> {
        ensure!(a.fruits.len() == b.fruits.len(), "{} fruits against {}", a.fruits.len(), b.fruits.len());
        for (fa, fb) in a.fruits.iter().zip(&b.fruits) {
            ensure!(fa.fruit == fb.fruit, "fruit {} against fruit {}", fa.fruit, fb.fruit);
            for k in 0..K {
                let d = (fa.union[k] - fb.union[k]) as f64;
                self.abs_union_diff += d.abs();
                self.union_diff += d;
                self.pairs += 1;
                self.silhouette_px[0] += fa.silhouette_px[k] as u64;
                self.silhouette_px[1] += fb.silhouette_px[k] as u64;
                let same = fa.dominant[k] == fb.dominant[k];
                if fa.dominant[k].is_some() {
                    self.queries += 1;
                    self.dominant_agree += same as usize;
                }
                if fa.dominant[k].is_some() || fb.dominant[k].is_some() {
                    self.either += 1;
                    self.either_agree += same as usize;
                }
            }
        }
        Ok(())
    }

    /// Mean |U_a − U_b| over fruit-directions.
    pub fn mean_abs_union_diff(&self) -> f64 {
        self.abs_union_diff / self.pairs as f64
    }

    /// Mean U_a − U_b (the signed bias).
    pub fn mean_union_diff(&self) -> f64 {
        self.union_diff / self.pairs as f64
    }

    /// Share of `a`'s ranking queries with the same dominant occluder in `b`.
    pub fn dominant_agreement(&self) -> f64 {
        self.dominant_agree as f64 / self.queries.max(1) as f64
    }

    /// The same over the fruit-directions where either set has a dominant occluder.
    pub fn dominant_agreement_either(&self) -> f64 {
        self.either_agree as f64 / self.either.max(1) as f64
    }

    /// Silhouette pixels of `a` over those of `b`.
    pub fn silhouette_ratio(&self) -> f64 {
        self.silhouette_px[0] as f64 / self.silhouette_px[1] as f64
    }
}
