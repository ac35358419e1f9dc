//! The oracles: rank by the ground-truth labels themselves (upper bounds for every other ranker).

use super::{Ranker, Ranking, SceneInput, SceneRanking};
use crate::occlusion::K;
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
}

impl Ranker for OracleRanker {
    fn name(&self) -> &str {
        &self.name
    }

    fn rank_scene(&self, input: &SceneInput<'_>) -> Result<SceneRanking> {
        Ok(input
            .labels
            .fruits
            .iter()
            .map(|f| {
                std::array::from_fn(|k| Ranking {
                    scores: f
                        .candidates
                        .iter()
                        .map(|c| match self.by {
                            OracleLabel::Mass => c.mass[k] as f64,
                            OracleLabel::Exclusive => c.exclusive[k] as f64,
                        })
                        .collect(),
                    union: Some(f.union[k] as f64),
                })
            })
            .collect::<Vec<[Ranking; K]>>())
    }
}
