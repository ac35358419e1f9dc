//! `sgdor report`: the paper's tables from a sweep's `eval.csv`, as CSV and Markdown.
//!
//! * Table II (baselines and ablations): one row per `train.variant` value of a sweep that
//!   trained models (`[train] enabled = true`), model `model:cell`, first label variant.
//! * Table III (stress test): the same layout for a sweep trained with `train.jitter = 0.004`.
//! * Table IV (ground-truth modality): one row per label variant of the evaluated model.
//!
//! Rows average over the sweep's seed replicates.

use crate::error::UnknownName;
use crate::occlusion::LabelVariant;
use crate::rank::eval::EvalRow;
use crate::util::csv_rows::{Columns, read_rows};
use crate::util::write_atomic;
use anyhow::{Result, bail};
use std::collections::BTreeMap;
use std::path::Path;

/// Which table to make.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PaperTable {
    /// Table II: baselines and ablations B0–A8.
    Ii,
    /// Table III: jitter stress test.
    Iii,
    /// Table IV: z-buffer-trained model against the ray-cast variants.
    Iv,
}

impl PaperTable {
    /// Names of the tables (their numbers; the roman numerals parse too).
    pub const NAMES: [&str; 3] = ["2", "3", "4"];
}

impl std::str::FromStr for PaperTable {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        Ok(match s {
            "2" | "ii" | "II" => Self::Ii,
            "3" | "iii" | "III" => Self::Iii,
            "4" | "iv" | "IV" => Self::Iv,
            _ => return Err(UnknownName::new("table", s, &Self::NAMES)),
        })
    }
}

/// Paper order of the Table II keys.
const KEY_ORDER: [&str; 12] = ["B0", "B1", "M0", "A0", "A1", "A2", "A3", "A4", "A5", "A6", "A7", "A8"];
/// Paper order of the ground-truth variants.
const VARIANT_ORDER: [&str; 5] = ["zbuf", "ortho_j0", "ortho_j1", "persp_j0", "persp_j1"];

/// A finished table.
pub struct Table {
    /// Column names.
    pub header: Vec<String>,
    /// Rows of formatted cells.
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// GitHub-flavoured Markdown.
    pub fn markdown(&self) -> String {
        let mut s = format!(
            "| {} |\n|{}|\n",
            self.header.join(" | "),
            self.header.iter().map(|_| "---").collect::<Vec<_>>().join("|")
        );
        for r in &self.rows {
            s += &format!("| {} |\n", r.join(" | "));
        }
        s
    }
}

/// A metric of an eval row.
type Metric = fn(&EvalRow) -> Option<f64>;

/// Builds a table from a sweep folder's `eval.csv`.
pub fn paper_table(sweep: &Path, which: PaperTable, ranker: &str) -> Result<Table> {
    let path = sweep.join("eval.csv");
    if !path.is_file() {
        bail!("{}: cannot read (run the sweep first)", path.display());
    }
    // The sweep's eval.csv: the cell columns (cell, axis paths, replicate), then the eval row.
    let file = read_rows::<EvalRow>(&path, Columns::HeaderAnyPrefix)?;
    let c_key = file.prefix.iter().position(|h| h == "train.variant");
    let metrics: &[(Metric, &str)] = match which {
        PaperTable::Ii => &[
            (|r| r.ndcg3, "NDCG@3"),
            (|r| r.r1, "R@1"),
            (|r| r.r3, "R@3"),
            (|r| r.mae_high, "MAE(U_high)"),
            (|r| r.mae_low, "MAE(U_low)"),
            (|r| r.mae_mid, "MAE(U_mid)"),
            (|r| r.occl_dir_f1, "Occl Dir F1"),
            (|r| r.edge_f1, "Edge Exist F1"),
            (|r| r.mae_dc, "MAE(Δc)"),
            (|r| r.mae_de, "MAE(Δe)"),
        ],
        PaperTable::Iii => &[
            (|r| r.ndcg3, "NDCG@3"),
            (|r| r.occl_dir_f1, "Occl Dir F1"),
            (|r| r.edge_f1, "Edge Exist F1"),
            (|r| r.mae_dc, "MAE(Δc)"),
            (|r| r.mae_de, "MAE(Δe)"),
        ],
        PaperTable::Iv => {
            &[(|r| r.occl_dir_f1, "Occl Dir F1"), (|r| r.ndcg3, "NDCG@3"), (|r| r.mae_high, "MAE(U_high)")]
        }
    };
    // (row key) → per metric (sum, count)
    let mut acc: BTreeMap<String, Vec<(f64, usize)>> = BTreeMap::new();
    let mut first_variant: Option<LabelVariant> = None;
    for (lead, rec) in &file.rows {
        if rec.ranker != ranker {
            continue;
        }
        let fv = *first_variant.get_or_insert(rec.variant);
        let key = match which {
            PaperTable::Iv => rec.variant.to_string(),
            _ => {
                if rec.variant != fv {
                    continue;
                }
                c_key.and_then(|c| lead.get(c)).map_or("M0", |s| s.as_str()).to_string()
            }
        };
        let e = acc.entry(key).or_insert_with(|| vec![(0.0, 0); metrics.len()]);
        for (slot, (metric, _)) in e.iter_mut().zip(metrics) {
            if let Some(x) = metric(rec) {
                slot.0 += x;
                slot.1 += 1;
            }
        }
    }
    if acc.is_empty() {
        bail!(
            "{}: no rows of ranker `{ranker}` (a sweep with `[train] enabled = true` evaluates its models as `model:cell`)",
            path.display()
        );
    }
    let order: &[&str] = if which == PaperTable::Iv { &VARIANT_ORDER } else { &KEY_ORDER };
    let mut keys: Vec<&String> = acc.keys().collect();
    keys.sort_by_key(|k| (order.iter().position(|o| o == &k.as_str()).unwrap_or(usize::MAX), (*k).clone()));
    let mut out_header = vec![if which == PaperTable::Iv { "GT variant".to_string() } else { "Key".to_string() }];
    out_header.extend(metrics.iter().map(|(_, n)| n.to_string()));
    let rows = keys
        .into_iter()
        .map(|k| {
            let mut r = vec![k.clone()];
            r.extend(acc[k].iter().map(|(s, n)| if *n > 0 { format!("{:.3}", s / *n as f64) } else { "–".into() }));
            r
        })
        .collect();
    Ok(Table { header: out_header, rows })
}

/// Writes `FILE.csv` and `FILE.md` for a table.
pub fn write_table(t: &Table, csv_path: &Path) -> Result<()> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(&t.header)?;
    for r in &t.rows {
        w.write_record(r)?;
    }
    write_atomic(csv_path, &w.into_inner().map_err(|e| anyhow::anyhow!("{e}"))?)?;
    write_atomic(&csv_path.with_extension("md"), t.markdown().as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_average_replicates_in_paper_order() {
        let t = tempfile::tempdir().unwrap();
        let header = "cell,train.variant,replicate,ranker,variant,split,scenes,queries,pairs,ndcg3,r1,r3,mass_at_k3,mae_low,mae_mid,mae_high,n_low,n_mid,n_high,occl_dir_f1,occl_dir_threshold,edge_f1,mae_dc,mae_de";
        let rows = [
            "0,M0,0,model:cell,zbuf,all,2,10,36,0.8,0.5,0.9,0.5,0.1,0.2,0.3,1,1,1,0.7,0.5,0.8,0.01,0.02",
            "1,M0,1,model:cell,zbuf,all,2,10,36,0.6,0.3,0.7,0.5,0.1,0.2,0.3,1,1,1,0.5,0.5,0.8,0.01,0.02",
            "2,B0,0,model:cell,zbuf,all,2,10,36,0.4,0.2,0.5,0.5,0.1,0.2,0.3,1,1,1,0.3,0.5,0.8,0.01,0.02",
            "2,B0,0,silhouette,zbuf,all,2,10,36,0.99,0.9,0.9,0.5,0.1,0.2,0.3,1,1,1,0.9,0.5,,,",
            "0,M0,0,model:cell,ortho_j0,all,2,10,36,0.1,0.1,0.1,0.5,0.1,0.2,0.3,1,1,1,0.1,0.5,0.8,0.01,0.02",
        ];
        std::fs::write(t.path().join("eval.csv"), format!("{header}\n{}\n", rows.join("\n"))).unwrap();
        let tab = paper_table(t.path(), PaperTable::Ii, "model:cell").unwrap();
        assert_eq!(tab.rows.len(), 2);
        assert_eq!(tab.rows[0][0], "B0");
        assert_eq!(tab.rows[1][0], "M0");
        assert_eq!(tab.rows[1][1], "0.700", "mean NDCG@3 over the two M0 replicates");
        let iv = paper_table(t.path(), PaperTable::Iv, "model:cell").unwrap();
        assert_eq!(iv.rows.iter().map(|r| r[0].as_str()).collect::<Vec<_>>(), vec!["zbuf", "ortho_j0"]);
        assert!(paper_table(t.path(), PaperTable::Ii, "nobody").is_err());
        // A renamed metric column is an error naming it, not a column of blanks.
        std::fs::write(t.path().join("eval.csv"), format!("{}\n{}\n", header.replace("ndcg3", "ndcg_3"), rows[0]))
            .unwrap();
        let e = paper_table(t.path(), PaperTable::Ii, "model:cell").err().unwrap().to_string();
        assert!(e.contains("eval.csv: missing column `ndcg3`"), "{e}");
        write_table(&tab, &t.path().join("t2.csv")).unwrap();
        assert!(std::fs::read_to_string(t.path().join("t2.md")).unwrap().starts_with("| Key | NDCG@3"));
    }
}
