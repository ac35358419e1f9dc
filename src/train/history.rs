//! `history.csv`: one row per finished epoch; a resumed run reads it back (checking its columns)
//! and appends to it.

use super::ValMetrics;
use crate::model::losses::LOSS_NAMES;
use crate::util::csv_fields;
use serde::{Deserialize, Serialize};

/// One epoch of a training run (one row of `history.csv`). The `train_*` losses follow
/// [`LOSS_NAMES`]; validation columns are empty without a validation split.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct HistoryRow {
    /// Epoch, from 0.
    pub epoch: usize,
    /// Curriculum stage: `local`, `geometry` or `full`.
    pub stage: String,
    /// Learning rate of the epoch.
    #[serde(with = "csv_fields::sci6")]
    pub lr: f64,
    /// Optimizer steps taken by its end.
    pub steps: i64,
    /// Wall time of the epoch, seconds.
    #[serde(with = "csv_fields::fixed1")]
    pub seconds: f64,
    /// Mean total training loss.
    #[serde(with = "csv_fields::fixed6")]
    pub train_total: f64,
    /// Mean local-semantic loss.
    #[serde(with = "csv_fields::fixed6")]
    pub train_local: f64,
    /// Mean node loss.
    #[serde(with = "csv_fields::fixed6")]
    pub train_node: f64,
    /// Mean geometry loss.
    #[serde(with = "csv_fields::fixed6")]
    pub train_geom: f64,
    /// Mean edge-existence loss.
    #[serde(with = "csv_fields::fixed6")]
    pub train_exist: f64,
    /// Mean relation loss.
    #[serde(with = "csv_fields::fixed6")]
    pub train_rel: f64,
    /// Mean union loss.
    #[serde(with = "csv_fields::fixed6")]
    pub train_union: f64,
    /// Mean potential loss.
    #[serde(with = "csv_fields::fixed6")]
    pub train_pot: f64,
    /// Mean ranking loss.
    #[serde(with = "csv_fields::fixed6")]
    pub train_rank: f64,
    /// Mean consistency loss.
    #[serde(with = "csv_fields::fixed6")]
    pub train_cons: f64,
    /// Validation total loss.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub val_total: Option<f64>,
    /// Validation NDCG@3.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub val_ndcg3: Option<f64>,
    /// Validation R@1.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub val_r1: Option<f64>,
    /// Validation R@3.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub val_r3: Option<f64>,
    /// Validation Occl Dir F1.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub val_occl_dir_f1: Option<f64>,
    /// Validation Edge Exist F1.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub val_edge_f1: Option<f64>,
    /// Validation local-head accuracy.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub val_local_acc: Option<f64>,
}

impl HistoryRow {
    /// An epoch's row without its losses yet.
    pub fn new(epoch: usize, stage: &str, lr: f64, steps: i64, seconds: f64) -> Self {
        Self { epoch, stage: stage.to_string(), lr, steps, seconds, ..Self::default() }
    }

    /// With the mean training losses: the total and each term in [`LOSS_NAMES`] order.
    pub fn with_train(self, total: f64, losses: [f64; LOSS_NAMES.len()]) -> Self {
        let [local, node, geom, exist, rel, union, pot, rank, cons] = losses;
        Self {
            train_total: total,
            train_local: local,
            train_node: node,
            train_geom: geom,
            train_exist: exist,
            train_rel: rel,
            train_union: union,
            train_pot: pot,
            train_rank: rank,
            train_cons: cons,
            ..self
        }
    }

    /// With the validation figures, if there was a validation split.
    pub fn with_val(self, val: Option<&ValMetrics>) -> Self {
        Self {
            val_total: val.map(|v| v.loss),
            val_ndcg3: val.map(|v| v.ndcg3),
            val_r1: val.map(|v| v.r1),
            val_r3: val.map(|v| v.r3),
            val_occl_dir_f1: val.map(|v| v.occl_dir_f1),
            val_edge_f1: val.map(|v| v.edge_f1),
            val_local_acc: val.map(|v| v.local_acc),
            ..self
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::util::csv_rows::{header, read_csv, to_csv};

    #[test]
    fn history_columns_follow_the_loss_names_and_round_trip() {
        let h = header::<HistoryRow>().unwrap();
        let train: Vec<String> = h.iter().filter(|c| c.starts_with("train_") && *c != "train_total").cloned().collect();
        assert_eq!(train, LOSS_NAMES.map(|n| format!("train_{n}")).to_vec());
        let val = ValMetrics {
            loss: 14.25,
            ndcg3: 0.5,
            r1: f64::NAN,
            r3: 1.0,
            occl_dir_f1: 0.25,
            edge_f1: 0.0,
            local_acc: 1.0,
        };
        let rows = vec![
            HistoryRow::new(0, "local", 1e-3, 80, 45.4).with_train(0.233119, [0.125; 9]).with_val(Some(&val)),
            HistoryRow::new(1, "full", 9.957224e-4, 160, 49.8).with_train(0.015114, [0.5; 9]).with_val(None),
        ];
        let bytes = to_csv(&rows).unwrap();
        let text = String::from_utf8(bytes.clone()).unwrap();
        assert!(text.contains("\n0,local,1.000000e-3,80,45.4,0.233119,0.125000,"), "{text}");
        assert!(text.contains(",14.250000,0.500000,NaN,1.000000,"), "{text}");
        assert!(text.ends_with(",0.500000,,,,,,,\n"), "{text}");
        let t = tempfile::tempdir().unwrap();
        let p = t.path().join("history.csv");
        std::fs::write(&p, &bytes).unwrap();
        let back: Vec<HistoryRow> = read_csv(&p).unwrap();
        assert_eq!(to_csv(&back).unwrap(), bytes, "rewriting what was read changes nothing");
        assert_eq!(back[1], rows[1]);
    }
}
