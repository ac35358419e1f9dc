//! The oracles: rank by the ground-truth labels themselves (upper bounds for every other ranker).
//!
//! `oracle-mass` and `oracle-exclusive` rank every candidate, seen or not: the bound of the
//! metric itself. `oracle-mass-observed` and `oracle-exclusive-observed` rank only the candidates
//! the cloud shows (the others rank last): the bound of any ranker that sees the same cloud. On
//! the complete cloud the two agree wherever every candidate has points.

use super::{Ranker, Ranking, SceneInput};
use crate::occlusion::{FruitLabels, LeafLabels};
use anyhow::Result;

/// Which label an oracle ranks by.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OracleLabel {
    /// Graded z-buffer mass (the ranking metrics' relevance: NDCG@3 = R@1 = R@3 = 1).
    Mass,
    /// Exclusive occlusion (the union drop if the leaf alone were removed).
    Exclusive,
}

/// Ranks by a label; estimates the union as the labelled union.
pub struct OracleRanker {
    /// Selected name.
    pub name: String,
    /// Label used.
    pub by: OracleLabel,
    /// Held to the cloud seen (`-observed`): unobserved candidates rank last.
    pub observed_only: bool,
}

impl Ranker for OracleRanker {
    fn name(&self) -> &str {
        &self.name
    }

    fn sees_only_the_cloud(&self) -> bool {
        self.observed_only
    }

    fn rank_query(&self, _input: &SceneInput<'_>, f: &FruitLabels, k: usize) -> Result<Ranking> {
        let label = |c: &LeafLabels| match self.by {
            OracleLabel::Mass => c.mass[k] as f64,
            OracleLabel::Exclusive => c.exclusive[k] as f64,
        };
        Ok(Ranking { scores: f.candidates.iter().map(label).collect(), union: Some(f.union[k] as f64) })
    }
}
