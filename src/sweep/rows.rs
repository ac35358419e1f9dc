//! The rows of a sweep's CSV files.
//!
//! Per cell (`cells/NNNN/`): `eval.csv` and `eval_queries.csv` are records without a header
//! row (the final files supply it); `trials.csv` and `queries.csv` are the push benchmark's
//! files as `sgdor push` writes them. The final `cells.csv`, `eval.csv`, `trials.csv` and
//! `queries.csv` lead every row with the cell's [`cell_columns`] (its index, one column per axis
//! holding the axis value, its replicate), then a typed row; `summary.csv` leads with the ranker
//! and the axis values.

use super::cells::{Cell, value_text};
use crate::occlusion::LabelVariant;
use crate::util::csv_fields;
use serde::{Deserialize, Serialize};

/// Names of the leading columns of a cell's rows: `cell`, the axis paths, `replicate`.
pub fn cell_columns(axes: &[String]) -> Vec<String> {
    let mut v = vec!["cell".to_string()];
    v.extend(axes.iter().cloned());
    v.push("replicate".into());
    v
}

/// A cell's values of [`cell_columns`].
pub fn cell_values(c: &Cell) -> Vec<String> {
    let mut v = vec![c.index.to_string()];
    v.extend(c.axes.iter().map(|(_, x)| value_text(x)));
    v.push(c.replicate.to_string());
    v
}

/// One row of `cells.csv` (after the cell columns).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CellRow {
    /// The cell's dataset seed.
    pub seed: u64,
    /// Scenes of its dataset.
    pub scenes: u32,
}

/// One ranking query of one ranker in a cell (a record of the cell's `eval_queries.csv`; only
/// queries with a ranking, Σ mass > 0).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EvalQueryRow {
    /// Cell index.
    pub cell: usize,
    /// Ranker name.
    pub ranker: String,
    /// Ground truth scored against.
    #[serde(with = "csv_fields::display")]
    pub variant: LabelVariant,
    /// Scene index.
    pub scene: u32,
    /// Fruit id.
    pub fruit: u32,
    /// Direction 0–17.
    pub direction: usize,
    /// NDCG@3.
    #[serde(with = "csv_fields::shortest")]
    pub ndcg3: f64,
    /// Whether the top pick is the dominant occluder.
    #[serde(with = "csv_fields::bit")]
    pub r1: bool,
    /// Whether the dominant occluder is among the top 3.
    #[serde(with = "csv_fields::bit")]
    pub r3: bool,
}

/// One row of the final `summary.csv` (after the columns `ranker` and the axis paths): per
/// ranker and combination of axis values, pooled over the seed replicates, means with 95 %
/// bootstrap intervals (empty where there is nothing to pool).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SweepSummaryRow {
    /// Cells pooled.
    pub cells: usize,
    /// Push queries pooled.
    pub push_queries: usize,
    /// Mean gain@1.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub gain1: Option<f64>,
    /// Interval low end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub gain1_lo: Option<f64>,
    /// High end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub gain1_hi: Option<f64>,
    /// Mean gain@2.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub gain2: Option<f64>,
    /// Low end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub gain2_lo: Option<f64>,
    /// High end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub gain2_hi: Option<f64>,
    /// Mean gain@3.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub gain3: Option<f64>,
    /// Low end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub gain3_lo: Option<f64>,
    /// High end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub gain3_hi: Option<f64>,
    /// Mean efficiency (queries where it is defined).
    #[serde(with = "csv_fields::opt_fixed6")]
    pub efficiency: Option<f64>,
    /// Low end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub efficiency_lo: Option<f64>,
    /// High end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub efficiency_hi: Option<f64>,
    /// Success rate.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub success: Option<f64>,
    /// Low end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub success_lo: Option<f64>,
    /// High end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub success_hi: Option<f64>,
    /// Ranking queries pooled.
    pub rank_queries: usize,
    /// Mean NDCG@3.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub ndcg3: Option<f64>,
    /// Low end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub ndcg3_lo: Option<f64>,
    /// High end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub ndcg3_hi: Option<f64>,
    /// R@1.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub r1: Option<f64>,
    /// Low end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub r1_lo: Option<f64>,
    /// High end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub r1_hi: Option<f64>,
    /// R@3.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub r3: Option<f64>,
    /// Low end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub r3_lo: Option<f64>,
    /// High end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub r3_hi: Option<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::util::csv_rows::assert_round_trip;

    #[test]
    fn sweep_rows_round_trip() {
        assert_round_trip(&[CellRow { seed: u64::MAX, scenes: 3 }]);
        let q = EvalQueryRow {
            cell: 3,
            ranker: "model:cell".into(),
            variant: LabelVariant::OrthoJ0,
            scene: 1,
            fruit: 8,
            direction: 12,
            ndcg3: 0.6309297535714575,
            r1: false,
            r3: true,
        };
        assert_round_trip(&[q]);
        let s =
            SweepSummaryRow { cells: 2, push_queries: 60, gain1: Some(0.125), r3_hi: Some(1.0), ..Default::default() };
        assert_round_trip(&[s, SweepSummaryRow::default()]);
    }
}
