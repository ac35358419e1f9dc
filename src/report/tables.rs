//! `sgdor report`: the paper's tables from a sweep's `eval.csv`, as CSV and Markdown.
//!
//! * Table II (baselines and ablations): one row per `train.variant` value of a sweep that
//!   trained models (`[train] enabled = true`), model `model:cell`, first label variant.
//! * Table III (stress test): the same layout for a sweep trained with `train.jitter = 0.004`.
//! * Table IV (ground-truth modality): one row per label variant of the evaluated model.
//! * `push`: the paired comparison of the rankers on the push benchmark, from the sweep's pooled
//!   `pairs.csv` (every pair, gain@1, gain@3 and success, per group of cells).
//!
//! Rows of Tables II–IV average over the sweep's seed replicates. [`partial_paper_table`] makes
//! Tables II–IV from the cells finished so far, for a sweep that is still running or stopped.

use crate::error::UnknownName;
use crate::metrics::paired::{Keyed, PairRow, PairedOptions, compare_paired, pair_by_query};
use crate::occlusion::LabelVariant;
use crate::rank::eval::EvalRow;
use crate::sweep::rows::EvalQueryRow;
use crate::sweep::run::finished_cells;
use crate::util::csv_rows::{Columns, Rows, read_rows};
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
    /// The push benchmark's paired comparison of every pair of rankers.
    Push,
}

impl PaperTable {
    /// Names of the tables (their numbers; the roman numerals parse too).
    pub const NAMES: [&str; 4] = ["2", "3", "4", "push"];
}

impl std::str::FromStr for PaperTable {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        Ok(match s {
            "2" | "ii" | "II" => Self::Ii,
            "3" | "iii" | "III" => Self::Iii,
            "4" | "iv" | "IV" => Self::Iv,
            "push" => Self::Push,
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
    /// What the table is and where its numbers come from (below the Markdown table, not in the
    /// CSV).
    pub caption: String,
}

impl Table {
    /// GitHub-flavoured Markdown, the caption below the table.
    pub fn markdown(&self) -> String {
        let mut s = format!(
            "| {} |\n|{}|\n",
            self.header.join(" | "),
            self.header.iter().map(|_| "---").collect::<Vec<_>>().join("|")
        );
        for r in &self.rows {
            s += &format!("| {} |\n", r.join(" | "));
        }
        if !self.caption.is_empty() {
            s += &format!("\n{}\n", self.caption);
        }
        s
    }
}

/// A metric of an eval row.
type Metric = fn(&EvalRow) -> Option<f64>;

/// The per-query metrics the Δ columns compare: NDCG@3 and R@1.
const DELTA_METRICS: [&str; 2] = ["NDCG@3", "R@1"];

/// Per-query values of one table row: ((cluster, (fruit, direction)), [NDCG@3, R@1]), where a
/// cluster is one scene of one seed replicate (Tables II, III) or of one cell (Table IV).
type RowQueries = Vec<((u32, (u32, usize)), [f64; 2])>;

/// The table's reference row (the Δ columns compare every row against it): M0 in Tables II and
/// III, the z-buffer ground truth in Table IV.
fn reference_key(which: PaperTable) -> &'static str {
    if which == PaperTable::Iv { "zbuf" } else { "M0" }
}

/// Reads the cells' `eval_queries.csv` and groups the ranker's queries by table row; `None` when
/// a cell's file is absent (a sweep folder copied without its per-query files).
fn row_queries(
    sweep: &Path,
    which: PaperTable,
    ranker: &str,
    cells: &BTreeMap<usize, (String, String)>,
    first_variant: LabelVariant,
) -> Result<Option<BTreeMap<String, RowQueries>>> {
    let mut clusters: BTreeMap<(String, u32), u32> = BTreeMap::new();
    let mut out: BTreeMap<String, RowQueries> = BTreeMap::new();
    for (&cell, (key, replicate)) in cells {
        // The sweep's cell folder layout (sweep::run): cells/NNNN/.
        let path = sweep.join("cells").join(format!("{cell:04}")).join("eval_queries.csv");
        if !path.is_file() {
            return Ok(None);
        }
        for (_, q) in read_rows::<EvalQueryRow>(&path, Columns::Headerless(&[]))?.rows {
            if q.ranker != ranker || q.cell != cell {
                continue;
            }
            let row = match which {
                PaperTable::Iv => q.variant.to_string(),
                _ if q.variant != first_variant => continue,
                _ => key.clone(),
            };
            // Table IV pairs ground truths within a cell (one model); Tables II and III pair the
            // cells of one replicate (one dataset, one model each).
            let unit = if which == PaperTable::Iv { format!("cell {cell}") } else { replicate.clone() };
            let n = clusters.len() as u32;
            let cluster = *clusters.entry((unit, q.scene)).or_insert(n);
            out.entry(row)
                .or_default()
                .push(((cluster, (q.fruit, q.direction)), [q.ndcg3, if q.r1 { 1.0 } else { 0.0 }]));
        }
    }
    Ok(Some(out))
}

/// `Δ [lo, hi]` of `row − reference` on metric `m`, paired per query, with a 95 % cluster-bootstrap
/// interval over scenes ([`compare_paired`]).
fn delta_cell(row: &RowQueries, reference: &RowQueries, m: usize) -> Result<String> {
    let keyed = |qs: &RowQueries| -> Vec<Keyed<(u32, usize)>> {
        qs.iter().map(|&((scene, query), v)| Keyed { scene, query, value: v[m] }).collect()
    };
    let pairing = pair_by_query(&keyed(row), &keyed(reference)).map_err(|e| anyhow::anyhow!("eval_queries: {e}"))?;
    Ok(match compare_paired(&pairing.samples, &PairedOptions::default()) {
        Some(c) => match c.ci {
            Some(ci) => format!("{:+.3} [{:+.3}, {:+.3}]", c.mean_delta, ci.lo, ci.hi),
            None => format!("{:+.3}", c.mean_delta),
        },
        None => "–".into(),
    })
}

/// The sweep's name and description, from its `scenario.toml` (empty where absent).
fn sweep_identity(sweep: &Path) -> (String, String) {
    let text = std::fs::read_to_string(sweep.join("scenario.toml")).unwrap_or_default();
    let t: toml::Table = toml::from_str(&text).unwrap_or_default();
    let field = |k: &str| t.get(k).and_then(|v| v.as_str()).unwrap_or("").to_string();
    (field("name"), field("description"))
}

/// Builds a table from a sweep folder: Tables II–IV from its `eval.csv` (and, for the Δ
/// columns, its cells' `eval_queries.csv`), `push` from its `pairs.csv` (`ranker` unused).
pub fn paper_table(sweep: &Path, which: PaperTable, ranker: &str) -> Result<Table> {
    match which {
        PaperTable::Push => pairs_table(sweep),
        PaperTable::Ii | PaperTable::Iii | PaperTable::Iv => {
            let path = sweep.join("eval.csv");
            if !path.is_file() {
                bail!(
                    "{}: cannot read (run the sweep to the end first, or pass --partial to tabulate the cells finished so far)",
                    path.display()
                );
            }
            // The sweep's eval.csv: the cell columns (cell, axis paths, replicate), then the eval row.
            let file = read_rows::<EvalRow>(&path, Columns::HeaderAnyPrefix)?;
            eval_table(sweep, &file, &path.display().to_string(), which, ranker)
        }
    }
}

/// Tables II–IV from the cells of a sweep finished so far (while it runs, or after it stopped):
/// the rows those cells make, the caption naming the cells not finished yet. On a finished sweep
/// it is [`paper_table`]'s table.
pub fn partial_paper_table(sweep: &Path, which: PaperTable, ranker: &str) -> Result<Table> {
    if which == PaperTable::Push {
        bail!(
            "--partial makes Tables II–IV; the push table needs the finished sweep's pairs.csv (run the sweep to the end, or merge its shards)"
        );
    }
    let finished = finished_cells(sweep)?;
    let done = finished.total - finished.unfinished.len();
    if done == 0 {
        bail!("{}: no cell of this sweep has finished yet", sweep.join("cells").display());
    }
    let source = format!("the finished cells' eval.csv under {}", sweep.join("cells").display());
    let mut t = eval_table(sweep, &finished.eval, &source, which, ranker)?;
    if !finished.unfinished.is_empty() {
        let replicated = finished.unfinished.iter().any(|(_, r)| *r > 0);
        let missing: Vec<String> = finished
            .unfinished
            .iter()
            .map(|(axes, r)| if replicated { format!("{axes} (replicate {r})") } else { axes.clone() })
            .collect();
        t.caption +=
            &format!(" **Partial:** {done} of {} cells finished; not yet: {}.", finished.total, missing.join(", "));
    }
    Ok(t)
}

/// The push benchmark's paired table: one row per (group of cells, pair of rankers, metric) of
/// the sweep's `pairs.csv`, Δ = a − b with its 95 % scene-cluster bootstrap interval, the
/// Wilcoxon signed-rank p, wins / ties / losses and the queries an 80 %-power test would need.
pub fn pairs_table(sweep: &Path) -> Result<Table> {
    let path = sweep.join("pairs.csv");
    if !path.is_file() {
        bail!("{}: cannot read (a sweep writes it once every cell has run the push benchmark)", path.display());
    }
    let file = read_rows::<PairRow>(&path, Columns::HeaderAnyPrefix)?;
    let mut header = file.prefix.clone();
    header.extend(
        [
            "a",
            "b",
            "metric",
            "queries (scenes)",
            "Δ a − b [95 % CI]",
            "Wilcoxon p",
            "W/T/L",
            "n for 80 % power",
            "separated",
        ]
        .map(String::from),
    );
    let f4 = |x: Option<f64>| x.map(|v| format!("{v:+.4}")).unwrap_or_else(|| "-".into());
    let rows = file
        .rows
        .iter()
        .map(|(lead, r)| {
            let mut cells = lead.clone();
            cells.extend([
                r.ranker_a.clone(),
                r.ranker_b.clone(),
                r.metric.clone(),
                format!("{} ({})", r.n, r.scenes),
                match r.ci() {
                    Some(ci) => format!("{} [{:+.4}, {:+.4}]", f4(r.mean_delta), ci.lo, ci.hi),
                    None => f4(r.mean_delta),
                },
                r.wilcoxon_p.map(|p| format!("{p:.2e}")).unwrap_or_else(|| "-".into()),
                format!("{}/{}/{}", r.wins, r.ties, r.losses),
                r.n_for_80_power.map(|n| n.to_string()).unwrap_or_else(|| "-".into()),
                if r.separates() { "yes".into() } else { "no".into() },
            ]);
            cells
        })
        .collect();
    let (name, _) = sweep_identity(sweep);
    let caption = format!(
        "**Paired push comparison** from sweep `{name}` ({}): per group of cells with the same axis values (seed replicates \
         pooled), every pair of rankers over their common queries; the interval resamples whole scenes \
         (a scene of one cell), \"separated\" = the interval excludes 0 and Wilcoxon p < 0.05.",
        path.display()
    );
    Ok(Table { header, rows, caption })
}

/// Tables II–IV from a sweep's eval rows (`source` names where they were read, for errors), each
/// after its cell columns; the Δ columns read the cells' `eval_queries.csv` under `sweep`.
fn eval_table(sweep: &Path, file: &Rows<EvalRow>, source: &str, which: PaperTable, ranker: &str) -> Result<Table> {
    let c_key = file.prefix.iter().position(|h| h == "train.variant");
    let c_cell = file.prefix.iter().position(|h| h == "cell");
    let c_replicate = file.prefix.iter().position(|h| h == "replicate");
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
        PaperTable::Push => bail!("internal: the push table is made from pairs.csv"),
    };
    // (row key) → per metric (sum, count)
    let mut acc: BTreeMap<String, Vec<(f64, usize)>> = BTreeMap::new();
    // cell → (row key, replicate), for the per-query files.
    let mut cells: BTreeMap<usize, (String, String)> = BTreeMap::new();
    let mut first_variant: Option<LabelVariant> = None;
    let (mut scenes, mut queries, mut split) = (0, 0, String::new());
    for (lead, rec) in &file.rows {
        if rec.ranker != ranker {
            continue;
        }
        let fv = *first_variant.get_or_insert(rec.variant);
        let cell_key = c_key.and_then(|c| lead.get(c)).map_or("M0", |s| s.as_str()).to_string();
        let key = match which {
            PaperTable::Iv => rec.variant.to_string(),
            _ => {
                if rec.variant != fv {
                    continue;
                }
                cell_key.clone()
            }
        };
        if let Some(cell) = c_cell.and_then(|c| lead.get(c)).and_then(|s| s.parse::<usize>().ok()) {
            let replicate = c_replicate.and_then(|c| lead.get(c)).cloned().unwrap_or_default();
            cells.insert(cell, (cell_key, replicate));
        }
        if key == reference_key(which) || scenes == 0 {
            (scenes, queries, split) = (rec.scenes, rec.queries, rec.split.name().to_string());
        }
        let e = acc.entry(key).or_insert_with(|| vec![(0.0, 0); metrics.len()]);
        for (slot, (metric, _)) in e.iter_mut().zip(metrics) {
            if let Some(x) = metric(rec) {
                slot.0 += x;
                slot.1 += 1;
            }
        }
    }
    let Some(first_variant) = first_variant else {
        bail!(
            "{source}: no rows of ranker `{ranker}` (a sweep with `[train] enabled = true` evaluates its models as `model:cell`)"
        );
    };
    let order: &[&str] = if which == PaperTable::Iv { &VARIANT_ORDER } else { &KEY_ORDER };
    let mut keys: Vec<&String> = acc.keys().collect();
    keys.sort_by_key(|k| (order.iter().position(|o| o == &k.as_str()).unwrap_or(usize::MAX), (*k).clone()));
    let reference = reference_key(which);
    let per_query = row_queries(sweep, which, ranker, &cells, first_variant)?
        .filter(|q| q.contains_key(reference) && acc.contains_key(reference));
    let mut out_header = vec![if which == PaperTable::Iv { "GT variant".to_string() } else { "Key".to_string() }];
    out_header.extend(metrics.iter().map(|(_, n)| n.to_string()));
    if per_query.is_some() {
        out_header.extend(DELTA_METRICS.iter().map(|m| format!("Δ{m} vs {reference} [95% CI]")));
    }
    let mut rows = Vec::with_capacity(keys.len());
    for k in keys {
        let mut r = vec![k.clone()];
        r.extend(acc[k].iter().map(|(s, n)| if *n > 0 { format!("{:.3}", s / *n as f64) } else { "–".into() }));
        if let Some(q) = &per_query {
            for m in 0..DELTA_METRICS.len() {
                r.push(match q.get(k) {
                    _ if k == reference => "ref".into(),
                    Some(row) => delta_cell(row, &q[reference], m)?,
                    None => "–".into(),
                });
            }
        }
        rows.push(r);
    }
    let (name, description) = sweep_identity(sweep);
    let replicates: std::collections::BTreeSet<&String> = cells.values().map(|(_, r)| r).collect();
    let table_name = match which {
        PaperTable::Ii => "Table II",
        PaperTable::Iii => "Table III",
        PaperTable::Iv => "Table IV",
        PaperTable::Push => bail!("internal: the push table is made from pairs.csv"),
    };
    let mut caption = format!(
        "**{table_name}** from sweep `{name}`, ranker `{ranker}`, {split} split: {scenes} scenes, {queries} ranking queries in the `{reference}` row; mean over {} seed replicate(s). {description}",
        replicates.len().max(1)
    );
    caption += &match &per_query {
        Some(_) => format!(
            " Δ columns: row − `{reference}` per query (paired on scene, fruit and direction), 95 % cluster-bootstrap interval over scenes ({} resamples).",
            crate::metrics::paired::DEFAULT_RESAMPLES
        ),
        None => " (No Δ columns: the cells' eval_queries.csv are absent.)".to_string(),
    };
    Ok(Table { header: out_header, rows, caption: caption.trim_end().to_string() })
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
        assert!(tab.caption.contains("eval_queries.csv are absent"), "{}", tab.caption);
    }

    /// Writes a cell's headerless `eval_queries.csv`.
    fn queries(dir: &Path, cell: usize, rows: &[&str]) {
        let d = dir.join("cells").join(format!("{cell:04}"));
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join("eval_queries.csv"), rows.iter().map(|r| format!("{cell},{r}\n")).collect::<String>())
            .unwrap();
    }

    #[test]
    fn delta_columns_pair_queries_against_the_reference_row() {
        let t = tempfile::tempdir().unwrap();
        let header = "cell,train.variant,replicate,ranker,variant,split,scenes,queries,pairs,ndcg3,r1,r3,mass_at_k3,mae_low,mae_mid,mae_high,n_low,n_mid,n_high,occl_dir_f1,occl_dir_threshold,edge_f1,mae_dc,mae_de";
        let tail = "val,2,3,36,0.8,0.5,0.9,0.5,0.1,0.2,0.3,1,1,1,0.7,0.5,0.8,0.01,0.02";
        let rows = [
            format!("0,M0,0,model:cell,zbuf,{tail}"),
            format!("0,M0,0,model:cell,persp_j1,{tail}"),
            format!("1,A6,0,model:cell,zbuf,{tail}"),
        ];
        std::fs::write(t.path().join("eval.csv"), format!("{header}\n{}\n", rows.join("\n"))).unwrap();
        std::fs::write(t.path().join("scenario.toml"), "name = \"t3\"\ndescription = \"Reduced budget.\"\n").unwrap();
        // M0: three queries on two scenes; A6 loses 0.5 NDCG@3 on scene 0's two queries and the top
        // pick of one, and lacks scene 1's query (unmatched, left out of the pairing).
        queries(
            t.path(),
            0,
            &[
                "model:cell,zbuf,0,1,0,1,1,1",
                "model:cell,zbuf,0,1,1,1,1,1",
                "model:cell,zbuf,1,2,0,0.5,0,1",
                "model:cell,persp_j1,0,1,0,0.25,0,1",
                "model:cell,persp_j1,1,2,0,0.75,1,1",
                "silhouette,zbuf,0,1,0,0,0,0",
            ],
        );
        queries(t.path(), 1, &["model:cell,zbuf,0,1,0,0.5,0,1", "model:cell,zbuf,0,1,1,0.5,1,1"]);
        let iii = paper_table(t.path(), PaperTable::Iii, "model:cell").unwrap();
        assert_eq!(iii.header.last().unwrap(), "ΔR@1 vs M0 [95% CI]");
        assert_eq!(iii.rows[0][0], "M0");
        assert_eq!(iii.rows[0][6..], ["ref", "ref"]);
        // One scene pairs, so the interval is degenerate and left out.
        assert_eq!(iii.rows[1][6..], ["-0.500", "-0.500"]);
        assert!(iii.caption.contains("`t3`") && iii.caption.contains("Reduced budget."), "{}", iii.caption);
        let iv = paper_table(t.path(), PaperTable::Iv, "model:cell").unwrap();
        assert_eq!(iv.rows.iter().map(|r| r[0].as_str()).collect::<Vec<_>>(), vec!["zbuf", "persp_j1"]);
        // persp_j1 − zbuf on the two common queries: NDCG@3 (−0.75 + 0.25) / 2, R@1 (−1 + 1) / 2;
        // two scenes, so a bootstrap interval within the per-scene extremes. Cell 1's z-buffer
        // queries have no persp_j1 partner and stay unpaired.
        let d = &iv.rows[1][4];
        assert!(d.starts_with("-0.250 [-0.750, +0.250]"), "{d}");
        assert!(iv.rows[1][5].starts_with("+0.000 ["), "{}", iv.rows[1][5]);
        assert!(iv.markdown().contains("cluster-bootstrap interval over scenes"));
    }
}
