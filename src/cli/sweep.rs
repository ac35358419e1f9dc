//! `sgdor sweep`, `merge` and `report`: scenario sweeps and the tables made from them.

use super::one_of;
use anyhow::{Context, Result};
use clap::Args;
use clap::builder::PossibleValue;
use sgdor::report::plots::draw_sweep_plots;
use sgdor::report::tables::{PaperTable, paper_table, partial_paper_table, write_table};
use sgdor::sweep::{SweepOptions, merge_sweeps, run_sweep};
use std::path::PathBuf;

/// `sgdor sweep SCENARIO [--jobs N] [--shard I/N] [--out DIR]`.
#[derive(Args)]
pub struct SweepArgs {
    /// Scenario file (scenarios/*.toml).
    scenario: PathBuf,
    /// Cells run at once (default: all cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Run only every N-th cell, starting at I (for cluster array jobs); join with `merge`.
    #[arg(long, value_name = "I/N", value_parser = shard)]
    shard: Option<(usize, usize)>,
    /// Output folder (default results/NAME).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Run even when the estimated work exceeds the budget (docs/design.md#sane-ranges).
    #[arg(long)]
    allow_large: bool,
}

/// Parses `I/N` (the range is the library's to check).
fn shard(s: &str) -> Result<(usize, usize)> {
    let (i, n) = s.split_once('/').with_context(|| format!("`{s}` is not I/N"))?;
    let number = |x: &str| x.trim().parse::<usize>().with_context(|| format!("`{x}` is not a number"));
    Ok((number(i)?, number(n)?))
}

impl SweepArgs {
    /// Runs the sweep; when every cell is finished, draws the plots and prints the table.
    pub fn run(self) -> Result<()> {
        let t = std::time::Instant::now();
        let r = run_sweep(&SweepOptions {
            scenario: self.scenario,
            out: self.out,
            jobs: self.jobs,
            shard: self.shard,
            progress: true,
            allow_large: self.allow_large,
        })?;
        eprintln!(
            "sweep: {} cells run, {} already finished, {} in total, {:.1} s",
            r.ran,
            r.skipped,
            r.total,
            t.elapsed().as_secs_f64()
        );
        if r.complete {
            draw_sweep_plots(&r.out, &r.plots)?;
            print!("{}", r.table);
            eprintln!("wrote {}/{{cells,eval,summary}}.csv and plots", r.out.display());
        } else {
            eprintln!("not every cell is finished yet (other shards?); join the shard folders with `sgdor merge`");
        }
        Ok(())
    }
}

/// `sgdor merge DIR... --out DIR`.
#[derive(Args)]
pub struct MergeArgs {
    /// Sweep output folders (one per shard).
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Folder to write the merged sweep to.
    #[arg(long)]
    out: PathBuf,
}

impl MergeArgs {
    /// Merges, draws the plots and prints the table.
    pub fn run(self) -> Result<()> {
        let r = merge_sweeps(&self.dirs, &self.out)?;
        draw_sweep_plots(&r.out, &r.plots)?;
        print!("{}", r.table);
        eprintln!("merged {} cells into {}", r.total, r.out.display());
        Ok(())
    }
}

/// `sgdor report SWEEP --table N --out CSV`.
#[derive(Args)]
pub struct ReportArgs {
    /// Sweep output folder.
    sweep: PathBuf,
    /// 2 (baselines and ablations), 3 (jitter stress test), 4 (ground-truth variants) or push (the
    /// push benchmark's paired comparison of every pair of rankers, from the sweep's pairs.csv).
    #[arg(long, value_parser = one_of::<PaperTable>(PaperTable::NAMES.map(|n| {
        let roman: &[&'static str] = match n { "2" => &["ii", "II"], "3" => &["iii", "III"], "4" => &["iv", "IV"], _ => &[] };
        PossibleValue::new(n).aliases(roman)
    })))]
    table: PaperTable,
    /// Ranker whose rows make the table.
    #[arg(long, default_value = sgdor::sweep::CELL_RANKER)]
    ranker: String,
    /// Output CSV (a Markdown copy is written beside it as .md).
    #[arg(long)]
    out: PathBuf,
    /// Tabulate the cells finished so far, of a sweep still running or stopped (Tables II–IV; the
    /// caption names the cells not finished yet).
    #[arg(long)]
    partial: bool,
}

impl ReportArgs {
    /// Makes the table, writes CSV and Markdown, prints the Markdown.
    pub fn run(self) -> Result<()> {
        let t = if self.partial {
            partial_paper_table(&self.sweep, self.table, &self.ranker)?
        } else {
            paper_table(&self.sweep, self.table, &self.ranker)?
        };
        write_table(&t, &self.out)?;
        print!("{}", t.markdown());
        Ok(())
    }
}
