//! Outputs: the CSV files of a run and its summary table.

use super::*;
use crate::metrics::MeanInterval;
use crate::util::csv_rows::to_csv;
use crate::util::text_table::{Align, TextTable};
use anyhow::Result;
use std::path::Path;

/// `trials.csv`.
pub fn trials_csv(rows: &[TrialRow]) -> Result<Vec<u8>> {
    to_csv(rows)
}

/// `queries.csv`.
pub fn queries_csv(rows: &[QueryRow]) -> Result<Vec<u8>> {
    to_csv(&rows.iter().map(QueryRecord::from).collect::<Vec<_>>())
}

/// `summary.csv`: one row per ranker; the label–gain correlations (the same for every row) close
/// each row.
pub fn summary_csv(rows: &[SummaryRow], c: &LabelCorrelations) -> Result<Vec<u8>> {
    to_csv(&rows.iter().map(|r| SummaryRecord::new(r, c)).collect::<Vec<_>>())
}

/// `pairs.csv`: one row per pair of rankers and metric ([`crate::metrics::paired::PairRow`]).
pub fn pairs_csv(rows: &[crate::metrics::paired::PairRow]) -> Result<Vec<u8>> {
    to_csv(rows)
}

/// The summary as a terminal table.
pub fn summary_table(out: &PushOutput) -> String {
    let ci = |m: Option<MeanInterval>| {
        m.map(|m| format!("{:.3} [{:.3},{:.3}]", m.mean, m.lo, m.hi)).unwrap_or_else(|| "-".into())
    };
    let f = |x: Option<f64>| x.map(|v| format!("{v:.3}")).unwrap_or_else(|| "-".into());
    let mut t = TextTable::new(&[
        ("ranker", Align::Left),
        ("queries", Align::Right),
        ("gain@1", Align::Right),
        ("gain@2", Align::Right),
        ("gain@3", Align::Right),
        ("best@3", Align::Right),
        ("efficiency", Align::Right),
        ("success", Align::Right),
        ("rho", Align::Right),
    ]);
    for r in &out.summary {
        t.row(vec![
            r.ranker.clone(),
            r.queries.to_string(),
            ci(r.gain[0]),
            ci(r.gain[1]),
            ci(r.gain[2]),
            f(r.best[2]),
            ci(r.efficiency),
            ci(r.success),
            f(r.rho_score),
        ]);
    }
    let mut s = t.render();
    let c = &out.correlations;
    s += &format!(
        "label–gain Spearman rho, mean per query (queries): exclusive {} ({}), mass {} ({}), potential {} ({}); pooled over {} pushes: {}, {}, {}\n",
        f(c.per_query[0]),
        c.queries[0],
        f(c.per_query[1]),
        c.queries[1],
        f(c.per_query[2]),
        c.queries[2],
        out.trials.len() - out.failures,
        f(c.pooled[0]),
        f(c.pooled[1]),
        f(c.pooled[2])
    );
    let pf = primitive_figures(&out.trials);
    let stops: Vec<String> = pf.by_stop.iter().map(|(r, n, g)| format!("{} {n} ({g:.3})", r.name())).collect();
    s += &format!(
        "pushes with exclusive >= {PRIMITIVE_MIN_EXCLUSIVE}: {}, gain / exclusive {}, Spearman(gain, exclusive) {}; by stop (gain / exclusive): {}\n",
        pf.pushes,
        f(pf.gain_over_exclusive),
        f(pf.spearman),
        if stops.is_empty() { "-".to_string() } else { stops.join(", ") }
    );
    let separated = crate::metrics::paired::separated_pairs(&out.pairs);
    if separated.is_empty() {
        s += "paired (pairs.csv): this run separates no pair of rankers (95 % scene-bootstrap CI excluding 0 and Wilcoxon p < 0.05)\n";
    } else {
        s += &format!(
            "paired (pairs.csv): this run separates {} of {} (pair, metric) rows (95 % scene-bootstrap CI excluding 0 and Wilcoxon p < 0.05):\n",
            separated.len(),
            out.pairs.len()
        );
        for l in separated {
            s += &format!("  {l}\n");
        }
    }
    let disp: Vec<f64> = out.settle.iter().map(|(_, r)| r.mean_displacement).collect();
    s += &format!(
        "{} pushes ({} blow-ups/unreachable); settle: mean vertex displacement {:.3} mm (worst scene {:.3} mm)\n",
        out.trials.len(),
        out.failures,
        mean(&disp).unwrap_or(0.0) * 1000.0,
        disp.iter().copied().fold(0.0, f64::max) * 1000.0
    );
    s
}

/// Writes `trials.csv`, `queries.csv`, `summary.csv` and `pairs.csv` into `out` (created if
/// missing), committed together; an existing file is replaced only when it is the same kind of
/// sgdor CSV.
pub fn write_outputs(out_dir: &Path, out: &PushOutput) -> Result<()> {
    let mut staged = crate::util::staged::StagedFiles::new();
    staged.stage_csv(&out_dir.join("trials.csv"), &trials_csv(&out.trials)?)?;
    staged.stage_csv(&out_dir.join("queries.csv"), &queries_csv(&out.queries)?)?;
    staged.stage_csv(&out_dir.join("summary.csv"), &summary_csv(&out.summary, &out.correlations)?)?;
    staged.stage_csv(&out_dir.join("pairs.csv"), &pairs_csv(&out.pairs)?)?;
    staged.commit()
}
