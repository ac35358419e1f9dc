//! The closed-loop tables of a sweep whose cells run episodes (`[episode]`): every cell's
//! `episode/episodes.csv` and `episode/outcomes.csv` joined and pooled per group of cells with
//! the same axis values (seed replicates pooled), as the push tables are
//! (docs/design.md#closed-loop-episodes).

use super::cells::{Cell, value_text};
use super::rows::{cell_columns, cell_values};
use super::run::LineChart;
use crate::episode::output::{OutcomeRow, StepRow, SummaryRow, outcome_pairs, summary_rows};
use crate::metrics::paired::{PairRow, separated_pairs};
use crate::metrics::{Estimate, MeanInterval};
use crate::util::csv_rows::{RowWriter, read_csv};
use crate::util::staged::StagedFiles;
use crate::util::text_table::{Align, TextTable};
use anyhow::{Result, bail};
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};

/// The episodes of one group of cells (same axis values).
#[derive(Debug, Default)]
struct Group {
    /// N of the group's cells.
    max_pushes: usize,
    /// Its cells.
    cells: BTreeSet<usize>,
    /// Every episode with its cluster (cell, scene).
    outcomes: Vec<((usize, u32), OutcomeRow)>,
}

/// The episode files of a sweep's finished cells.
#[derive(Debug, Default)]
pub struct EpisodeTables {
    /// Every push, after its cell's columns.
    steps: Vec<(Vec<String>, StepRow)>,
    /// Axis values → the group's episodes.
    groups: BTreeMap<Vec<String>, Group>,
}

/// Reads the episode files of the cells in `dirs` (one folder per cell, in cell order); `None`
/// when no cell ran episodes. A cell that ran them without `outcomes.csv` is an error naming
/// the file.
pub fn gather_episodes(cells: &[Cell], dirs: &[PathBuf]) -> Result<Option<EpisodeTables>> {
    let mut t = EpisodeTables::default();
    let mut any = false;
    for (c, dir) in cells.iter().zip(dirs) {
        if !c.scenario.episode.enabled {
            continue;
        }
        any = true;
        let e = dir.join("episode");
        let prefix = cell_values(c);
        for s in read_csv::<StepRow>(&e.join("episodes.csv"))? {
            t.steps.push((prefix.clone(), s));
        }
        let values: Vec<String> = c.axes.iter().map(|(_, v)| value_text(v)).collect();
        let g = t.groups.entry(values).or_default();
        let n = c.scenario.episode.max_pushes;
        if !g.cells.is_empty() && g.max_pushes != n {
            bail!("cell {}: max_pushes {n} differs from {} of its group", c.index, g.max_pushes);
        }
        g.max_pushes = n;
        g.cells.insert(c.index);
        for o in read_csv::<OutcomeRow>(&e.join("outcomes.csv"))? {
            g.outcomes.push(((c.index, o.scene), o));
        }
    }
    Ok(any.then_some(t))
}

/// One figure's mean and interval as three CSV fields (empty where missing).
fn fields(m: &Option<MeanInterval>) -> [String; 3] {
    match m {
        Some(m) => [m.mean, m.lo, m.hi].map(|v| format!("{v:.6}")),
        None => Default::default(),
    }
}

/// Writes `episodes.csv`, `episode_summary.csv` and `episode_pairs.csv` into `out` (staged) and
/// returns the lines the sweep prints and the success curves to plot, one chart per group.
/// `order`: the scenario's rankers (then a training sweep's `model:cell`), `greedy-sim` last.
pub fn write_episode_finals(
    axes: &[String],
    order: &[String],
    t: EpisodeTables,
    out: &Path,
    staged: &mut StagedFiles,
) -> Result<(String, Vec<LineChart>)> {
    let mut steps = RowWriter::<StepRow>::new(&cell_columns(axes))?;
    for (lead, row) in &t.steps {
        steps.write(lead, row)?;
    }
    staged.stage(&out.join("episodes.csv"), &steps.finish()?)?;

    let n_max = t.groups.values().map(|g| g.max_pushes).max().unwrap_or(0);
    let mut summary = csv::Writer::from_writer(Vec::new());
    let mut header: Vec<String> = vec!["ranker".into()];
    header.extend(axes.iter().cloned());
    header.extend(["cells".into(), "episodes".into(), "max_pushes".into()]);
    let figures: Vec<String> = (1..=n_max)
        .map(|j| format!("success@{j}"))
        .chain(["pushes_to_reveal".into(), "final_union".into(), "peak_force_n".into()])
        .collect();
    for f in &figures {
        header.extend([f.clone(), format!("{f}_ci_lo"), format!("{f}_ci_hi")]);
    }
    summary.write_record(&header)?;
    let mut pairs = RowWriter::<PairRow>::new(axes)?;
    let mut text = String::new();
    let mut charts = Vec::new();
    for (gi, (values, g)) in t.groups.iter().enumerate() {
        // Clusters renumbered per group: a (cell, scene) is one scene of the pooled sample.
        let ids: HashMap<(usize, u32), u32> = g
            .outcomes
            .iter()
            .map(|(c, _)| *c)
            .collect::<BTreeSet<_>>()
            .into_iter()
            .enumerate()
            .map(|(i, c)| (c, i as u32))
            .collect();
        let names: Vec<String> =
            order.iter().filter(|r| g.outcomes.iter().any(|(_, o)| &o.ranker == *r)).cloned().collect();
        let clustered: Vec<(u32, &OutcomeRow)> = g.outcomes.iter().map(|(c, o)| (ids[c], o)).collect();
        let rows: Vec<SummaryRow> = summary_rows(&names, &clustered, g.max_pushes);
        let keyed: Vec<(u32, (usize, u32, usize), &OutcomeRow)> =
            g.outcomes.iter().map(|(c, o)| (ids[c], (c.0, o.fruit, o.direction), o)).collect();
        let pair_rows = outcome_pairs(&names, &keyed, g.max_pushes)?;
        for p in &pair_rows {
            pairs.write(values, p)?;
        }
        let label = if axes.is_empty() {
            "all cells".to_string()
        } else {
            axes.iter().zip(values).map(|(a, v)| format!("{a}={v}")).collect::<Vec<_>>().join(" ")
        };
        let mut table = TextTable::new(&[
            ("ranker", Align::Left),
            ("episodes", Align::Right),
            ("success@1", Align::Right),
            ("success@N", Align::Right),
            ("pushes", Align::Right),
            ("final U", Align::Right),
        ]);
        let ci = |m: &Option<MeanInterval>| {
            m.map(|m| format!("{:.3} [{:.3}, {:.3}]", m.mean, m.lo, m.hi)).unwrap_or_else(|| "-".into())
        };
        for r in &rows {
            let mut rec = vec![r.ranker.clone()];
            rec.extend(values.iter().cloned());
            rec.extend([g.cells.len().to_string(), r.episodes.to_string(), g.max_pushes.to_string()]);
            for j in 0..n_max {
                rec.extend(fields(r.success.get(j).unwrap_or(&None)));
            }
            for m in [&r.pushes_to_reveal, &r.final_union, &r.peak_force] {
                rec.extend(fields(m));
            }
            summary.write_record(&rec)?;
            table.row(vec![
                r.ranker.clone(),
                r.episodes.to_string(),
                ci(r.success.first().unwrap_or(&None)),
                ci(r.success.last().unwrap_or(&None)),
                ci(&r.pushes_to_reveal),
                ci(&r.final_union),
            ]);
        }
        let separated = separated_pairs(&pair_rows);
        text += &format!(
            "episodes (episode_summary.csv), {label}: N = {} pushes, {} cells\n{}episode pairs (episode_pairs.csv; lower pushes-to-reveal is better): separates {} of {} rows\n",
            g.max_pushes,
            g.cells.len(),
            table.render(),
            separated.len(),
            pair_rows.len()
        );
        for l in separated {
            text += &format!("  {l}\n");
        }
        let ticks: Vec<String> = (0..=g.max_pushes).map(|j| j.to_string()).collect();
        let series = rows
            .iter()
            .map(|r| {
                let mut v = vec![Some(Estimate { label: "0".into(), mean: 0.0, lo: 0.0, hi: 0.0 })];
                v.extend(
                    r.success
                        .iter()
                        .zip(&ticks[1..])
                        .map(|(m, t)| m.map(|m| Estimate { label: t.clone(), mean: m.mean, lo: m.lo, hi: m.hi })),
                );
                (r.ranker.clone(), v)
            })
            .collect();
        charts.push(LineChart {
            file: if t.groups.len() == 1 { "episode_success.png".into() } else { format!("episode_success_{gi}.png") },
            title: format!("Episodes revealed within j pushes, {label}"),
            x_label: "pushes j".into(),
            y_label: "success@j".into(),
            ticks,
            series,
        });
    }
    staged.stage(&out.join("episode_summary.csv"), &summary.into_inner().map_err(|e| anyhow::anyhow!("{e}"))?)?;
    staged.stage(&out.join("episode_pairs.csv"), &pairs.finish()?)?;
    Ok((text, charts))
}
