//! Running, resuming, sharding and merging sweeps, and the tables and plots they end in.

use super::cells::{Cell, axis_label, expand_cells, value_text};
use super::rows::{CellRow, EvalQueryRow, SweepSummaryRow, cell_columns, cell_values};
use super::scenario::{Scenario, load_scenario, parse_scenario};
use super::shared::SharedDatasets;
use crate::dataset::SplitChoice;
use crate::dataset::label::label_dataset;
use crate::dataset::{GenerateOptions, GeneratorConfig};
use crate::error::{Setting, SettingError};
use crate::metrics::Estimate;
use crate::metrics::bootstrap_mean_ci95;
use crate::metrics::paired::{PairRow, PairedOptions, QueryValues, RankerQueries, pair_rows, separated_pairs};
use crate::occlusion::LabelVariant;
use crate::rank::eval::{EvalOptions, EvalRow, evaluate_rankers};
use crate::sim::trials::{PAIR_METRICS, QueryRecord, TrialRow, pairs_csv, queries_csv, run_push, trials_csv};
use crate::util::csv_rows::{Columns, RowWriter, read_csv, read_rows};
use crate::util::lock::{FolderLock, LOCK_FILE};
use crate::util::staged::StagedFiles;
use crate::util::text_table::{Align, TextTable};
use crate::util::{is_temp_name, remove_stale_temps, write_atomic};
use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// What a finished sweep plots, computed from its cells; the report stage draws it
/// (`report::plots::draw_sweep_plots`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SweepPlots {
    /// Bar charts (one per metric, a bar per ranker).
    pub bars: Vec<BarChart>,
    /// Line charts (one per metric and axis, a series per ranker).
    pub lines: Vec<LineChart>,
    /// Scatter plots.
    pub scatters: Vec<ScatterPlot>,
}

/// A bar chart of estimates with their intervals.
#[derive(Clone, Debug, PartialEq)]
pub struct BarChart {
    /// File name in the sweep folder.
    pub file: String,
    /// Title.
    pub title: String,
    /// Y-axis label.
    pub y_label: String,
    /// The bars, labelled.
    pub bars: Vec<Estimate>,
}

/// A line chart: series of estimates over categorical x ticks.
#[derive(Clone, Debug, PartialEq)]
pub struct LineChart {
    /// File name in the sweep folder.
    pub file: String,
    /// Title.
    pub title: String,
    /// X-axis label.
    pub x_label: String,
    /// Y-axis label.
    pub y_label: String,
    /// X ticks, in order.
    pub ticks: Vec<String>,
    /// (series name, one estimate per tick or none).
    pub series: Vec<(String, Vec<Option<Estimate>>)>,
}

/// A scatter plot of point groups.
#[derive(Clone, Debug, PartialEq)]
pub struct ScatterPlot {
    /// File name in the sweep folder.
    pub file: String,
    /// Title.
    pub title: String,
    /// X-axis label.
    pub x_label: String,
    /// Y-axis label.
    pub y_label: String,
    /// (group name, (x, y) points).
    pub groups: Vec<(String, Vec<(f64, f64)>)>,
}

/// How to run a sweep.
#[derive(Clone, Debug)]
pub struct SweepOptions {
    /// Scenario file.
    pub scenario: PathBuf,
    /// Output folder (default `results/NAME`).
    pub out: Option<PathBuf>,
    /// Cells run at once (default: all cores).
    pub jobs: Option<usize>,
    /// Run only cells with `index % n == i`, as `(i, n)`.
    pub shard: Option<(usize, usize)>,
    /// Progress bar on stderr.
    pub progress: bool,
    /// Run even when the cells of this run exceed the work budget
    /// ([`crate::limits::WORK_BUDGET`], estimated by [`Scenario::work`]).
    pub allow_large: bool,
}

/// What a sweep run did.
#[derive(Clone, Debug)]
pub struct SweepReport {
    /// Output folder.
    pub out: PathBuf,
    /// Cells in the whole sweep.
    pub total: usize,
    /// Cells this run computed.
    pub ran: usize,
    /// Cells of this shard found finished and skipped.
    pub skipped: usize,
    /// Whether every cell is finished (then the final CSVs and plots were written).
    pub complete: bool,
    /// The summary table, when complete.
    pub table: String,
    /// The plots, when complete.
    pub plots: SweepPlots,
}

fn cell_dir(out: &Path, index: usize) -> PathBuf {
    out.join("cells").join(format!("{index:04}"))
}

fn cell_done(out: &Path, index: usize) -> bool {
    cell_dir(out, index).join("cell.json").is_file()
}

impl SweepOptions {
    /// Checks the shard and the job count.
    pub fn validate(&self) -> Result<(), SettingError> {
        if let Some((i, n)) = self.shard
            && (n == 0 || i >= n)
        {
            return Err(SettingError::new(Setting::Shard, format!("need 0 ≤ I < N, got {i}/{n}")));
        }
        if self.jobs == Some(0) {
            return Err(SettingError::new(Setting::Jobs, "must be at least 1"));
        }
        Ok(())
    }
}

/// The resolved scenario as stored in `OUT/scenario.toml`; two runs belong to one sweep exactly
/// when these texts are equal.
fn identity(s: &Scenario) -> Result<String> {
    Ok(toml::to_string(s)?)
}

/// The ranker name of a training cell's own model in its rows (eval, per-query files, summary).
pub const CELL_RANKER: &str = "model:cell";

/// Trains (or resumes training) the cell's model and loads it as the ranker [`CELL_RANKER`].
#[cfg(feature = "learn")]
fn train_cell_model(
    s: &Scenario,
    ds: &Path,
    observation: Option<String>,
    out: &Path,
) -> Result<Box<dyn crate::rank::Ranker>> {
    let cfg = s.train.model_config()?;
    let resume = out.join(crate::train::STATE_FILE).is_file();
    crate::train::train(&crate::train::TrainOptions {
        dataset: ds.to_path_buf(),
        observation,
        out: out.to_path_buf(),
        cfg,
        resume,
        init: s.train.init.as_ref().map(PathBuf::from),
        progress: false,
        stop_after_epochs: None,
    })
    .map_err(super::scenario::keyed_any)?;
    Ok(Box::new(crate::rank::model_ranker::ModelRanker::load(CELL_RANKER, out)?))
}

#[cfg(not(feature = "learn"))]
fn train_cell_model(
    _s: &Scenario,
    _ds: &Path,
    _observation: Option<String>,
    _out: &Path,
) -> Result<Box<dyn crate::rank::Ranker>> {
    bail!("this build has no `learn` feature (libtorch); rebuild with default features")
}

/// Removes what an unfinished run of a cell left in its folder, all but the training state in
/// `model/` (which resumes; its temp files go), so the cell is made again from scratch.
fn reset_cell_dir(dir: &Path) -> Result<()> {
    let Ok(rd) = std::fs::read_dir(dir) else { return Ok(()) };
    for e in rd {
        let e = e.with_context(|| format!("{}: cannot read", dir.display()))?;
        let p = e.path();
        let r = if e.file_name() == "model" && p.is_dir() {
            remove_stale_temps(&p).map(|_| ())
        } else if p.is_dir() {
            std::fs::remove_dir_all(&p).with_context(|| format!("{}: cannot remove", p.display()))
        } else {
            std::fs::remove_file(&p).with_context(|| format!("{}: cannot remove", p.display()))
        };
        r?;
    }
    Ok(())
}

/// Checks what cells would otherwise only find when they run (ranker names, label variants,
/// the split), so a bad scenario writes nothing.
fn preflight(s: &Scenario) -> Result<()> {
    for v in &s.variants {
        v.parse::<LabelVariant>()?;
    }
    s.eval.split.parse::<SplitChoice>()?;
    for r in &s.rankers {
        crate::rank::parse_ranker(r)?;
    }
    Ok(())
}

/// Checks a cell's `train.init` model folder before any cell runs (its network must be the one
/// the cell trains).
#[cfg(feature = "learn")]
fn preflight_init(s: &Scenario) -> Result<()> {
    if let (true, Some(init)) = (s.train.enabled, &s.train.init) {
        let cfg = s.train.model_config()?;
        crate::train::check_init(Path::new(init), &cfg).map_err(super::scenario::keyed_any)?;
    }
    Ok(())
}

#[cfg(not(feature = "learn"))]
fn preflight_init(_s: &Scenario) -> Result<()> {
    Ok(())
}

/// Whether `dir` holds nothing but a lock file and temp files (what a kill before the first
/// write leaves).
fn effectively_empty(dir: &Path) -> bool {
    std::fs::read_dir(dir).map_or(true, |rd| {
        rd.flatten().all(|e| e.file_name() == LOCK_FILE || e.file_name().to_str().is_some_and(is_temp_name))
    })
}

/// Locks a sweep output folder, refusing one that holds anything but a sweep (a folder with
/// `scenario.toml`), and removes the temp files a killed run left in it.
fn lock_sweep_folder(out: &Path) -> Result<FolderLock> {
    if out.is_dir() && !effectively_empty(out) && !out.join("scenario.toml").is_file() {
        bail!(
            "{}: not empty and not a sweep folder (no scenario.toml); a sweep writes only into a new or empty folder or one it made",
            out.display()
        );
    }
    let lock = FolderLock::acquire(out)?;
    remove_stale_temps(out)?;
    Ok(lock)
}

/// Generates, labels, observes (with `[observe]`) and evaluates one cell; writes its CSVs, then
/// `cell.json` last.
fn run_cell(cell: &Cell, out: &Path, shared: &SharedDatasets) -> Result<()> {
    let s = &cell.scenario;
    let dir = cell_dir(out, cell.index);
    reset_cell_dir(&dir)?;
    std::fs::create_dir_all(&dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    let ds = dir.join("dataset");
    let generate = GenerateOptions {
        out: ds.clone(),
        scenes: s.scenes,
        seed: cell.seed,
        config: GeneratorConfig { plant: s.plant.clone(), cloud: s.cloud.clone() },
        val_fraction: s.val_fraction,
        force: true,
        resume: false,
        labels: true,
        progress: false,
    };
    shared.make(out, cell.index, &generate).with_context(|| format!("cell {}", cell.index))?;
    let observation = match &s.observation_section() {
        Some(o) => {
            let (opts, config) = o.options(ds.clone());
            crate::observe::observe_dataset_with(&opts, Some(&config))
                .with_context(|| format!("cell {}: observing", cell.index))?;
            Some(o.name.clone())
        }
        None => None,
    };
    let variants: Vec<LabelVariant> = s.variants.iter().map(|v| v.parse()).collect::<Result<_, _>>()?;
    let split: SplitChoice = s.eval.split.parse()?;
    let prefix = cell_values(cell);
    let mut rankers = crate::rank::load_rankers(&s.rankers, &[])?;
    if s.train.enabled {
        rankers.push(
            train_cell_model(s, &ds, observation.clone(), &dir.join("model"))
                .with_context(|| format!("cell {}: training", cell.index))?,
        );
    }
    let mut eval_w = RowWriter::<EvalRow>::headerless(prefix.len());
    let mut q_w = RowWriter::<EvalQueryRow>::headerless(0);
    for &v in &variants {
        if v != LabelVariant::Zbuf {
            label_dataset(&ds, v, false).with_context(|| format!("cell {}", cell.index))?;
        }
        let r = evaluate_rankers(
            &EvalOptions {
                dir: ds.clone(),
                rankers: Vec::new(),
                split,
                variant: v,
                observation: observation.clone(),
                queries_of: None,
                progress: false,
            },
            &rankers,
        )
        .with_context(|| format!("cell {}", cell.index))?;
        for (row, queries) in r.rows.iter().zip(&r.queries) {
            eval_w.write(&prefix, row)?;
            for q in queries {
                let Some(m) = crate::metrics::evaluate_query(&q.candidates) else { continue };
                let query = EvalQueryRow {
                    cell: cell.index,
                    ranker: row.ranker.clone(),
                    variant: v,
                    scene: q.scene,
                    fruit: q.fruit,
                    direction: q.direction,
                    ndcg3: m.ndcg3,
                    r1: m.hit1,
                    r3: m.hit3,
                };
                q_w.write(&[], &query)?;
            }
        }
    }
    write_atomic(&dir.join("eval.csv"), &eval_w.finish()?)?;
    write_atomic(&dir.join("eval_queries.csv"), &q_w.finish()?)?;
    // A training cell pushes with its model too (and lets it pick in episodes), under the name
    // its evaluation rows carry.
    let models = s.cell_models(dir.join("model"));
    if s.push.enabled {
        let mut opts = s.push.options(ds.clone(), s.rankers.clone(), variants[0], s.robot.as_ref().map(PathBuf::from));
        opts.models = models.clone();
        // The pushes are planned on what the rankers see.
        opts.observation = observation.clone();
        let p = run_push(&opts).with_context(|| format!("cell {}: push benchmark", cell.index))?;
        write_atomic(&dir.join("trials.csv"), &trials_csv(&p.trials)?)?;
        write_atomic(&dir.join("queries.csv"), &queries_csv(&p.queries)?)?;
        // The cell's paired comparison of its rankers (every pair over their common queries).
        write_atomic(&dir.join("pairs.csv"), &pairs_csv(&p.pairs)?)?;
    }
    if s.episode.enabled {
        // Episodes see what the cell's rankers saw: its observation, else the complete clouds.
        let mut opts = s.episode.options(ds.clone(), s.rankers.clone(), variants[0], observation.clone(), &s.push);
        opts.models = models;
        let e = crate::episode::run_episodes(&opts).with_context(|| format!("cell {}: episodes", cell.index))?;
        let edir = dir.join("episode");
        crate::episode::write_outputs(&edir, &e)?;
        if s.episode.pictures {
            crate::episode::picture::write_strips(&ds, &edir, &e)?;
        }
    }
    let marker = serde_json::json!({ "index": cell.index, "axes": axis_label(&cell.axes), "replicate": cell.replicate, "seed": cell.seed });
    write_atomic(&dir.join("cell.json"), serde_json::to_string_pretty(&marker)?.as_bytes())
}

/// Runs (or resumes) a sweep, then writes the final tables and plots if every cell is done.
pub fn run_sweep(opts: &SweepOptions) -> Result<SweepReport> {
    opts.validate()?;
    let scenario = load_scenario(&opts.scenario)?;
    let cells = expand_cells(&scenario)?;
    let mine = cells.iter().filter(|c| opts.shard.is_none_or(|(i, n)| c.index % n == i));
    let (count, work) = mine.fold((0, 0.0), |(n, w), c| (n + 1, w + c.scenario.work()));
    crate::limits::check_budget(&format!("this sweep ({count} cells)"), work, opts.allow_large)
        .map_err(|e| anyhow::anyhow!("{}: {e}", opts.scenario.display()))?;
    preflight(&scenario)?;
    for c in &cells {
        preflight_init(&c.scenario)?;
    }
    let out = opts.out.clone().unwrap_or_else(|| PathBuf::from("results").join(&scenario.name));
    let lock = lock_sweep_folder(&out)?;
    remove_stale_temps(&out.join("cells"))?;
    let ident = identity(&scenario)?;
    let ident_path = out.join("scenario.toml");
    match std::fs::read_to_string(&ident_path) {
        Ok(old) if old != ident => bail!(
            "{}: this folder holds another sweep (its scenario differs); use another --out or remove it",
            ident_path.display()
        ),
        Ok(_) => {}
        Err(_) => write_atomic(&ident_path, ident.as_bytes())?,
    }
    let mine: Vec<&Cell> = cells.iter().filter(|c| opts.shard.is_none_or(|(i, n)| c.index % n == i)).collect();
    let todo: Vec<&Cell> = mine.iter().copied().filter(|c| !cell_done(&out, c.index)).collect();
    let bar = if opts.progress { ProgressBar::new(todo.len() as u64) } else { ProgressBar::hidden() };
    bar.set_style(
        ProgressStyle::with_template("sweep [{bar:40}] {pos}/{len} cells eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let shared = SharedDatasets::new(&mine);
    let run = |c: &Cell| -> Result<()> {
        run_cell(c, &out, &shared)?;
        shared.release(&out, c.index, |i| cell_done(&out, i))
    };
    let work = || -> Result<()> {
        if scenario.train.enabled {
            // Training blocks on its own prefetch thread, which needs rayon's pool: run such cells
            // one after another from outside the pool (each training uses every core anyway).
            for c in &todo {
                run(c)?;
                bar.inc(1);
            }
            return Ok(());
        }
        todo.par_iter().try_for_each(|c| {
            let r = run(c);
            bar.inc(1);
            r
        })
    };
    match opts.jobs {
        Some(n) if !scenario.train.enabled => rayon::ThreadPoolBuilder::new().num_threads(n).build()?.install(work)?,
        _ => work()?,
    }
    bar.finish_and_clear();
    let complete = cells.iter().all(|c| cell_done(&out, c.index));
    let (table, plots) = if complete {
        let dirs: Vec<PathBuf> = cells.iter().map(|c| cell_dir(&out, c.index)).collect();
        let mut staged = StagedFiles::new();
        let finals = write_finals(&scenario, &cells, gather(&scenario, &cells, &dirs)?, &out, &mut staged)?;
        staged.commit()?;
        finals
    } else {
        Default::default()
    };
    drop(lock);
    Ok(SweepReport {
        out,
        total: cells.len(),
        ran: todo.len(),
        skipped: mine.len() - todo.len(),
        complete,
        table,
        plots,
    })
}

/// The finished cells of a sweep folder, read without writing anything (the sweep may still be
/// running: a cell counts once its `cell.json`, written last, exists).
#[derive(Clone, Debug)]
pub struct FinishedCells {
    /// Cells in the whole sweep.
    pub total: usize,
    /// Each finished cell's `eval.csv` rows after its cell columns (cell, axis paths, replicate),
    /// in cell order; `prefix` names those columns, as in the final `eval.csv`.
    pub eval: crate::util::csv_rows::Rows<EvalRow>,
    /// Axis labels (`train.variant=A1`, replicate) of the cells not finished yet, in cell order.
    pub unfinished: Vec<(String, u32)>,
}

/// Reads the `eval.csv` of every finished cell of the sweep in `out`, by the scenario the folder
/// stores (`scenario.toml`); a cell file of another cell or with a renamed column is an error
/// naming the file.
pub fn finished_cells(out: &Path) -> Result<FinishedCells> {
    let ident = out.join("scenario.toml");
    let text = std::fs::read_to_string(&ident)
        .with_context(|| format!("{}: cannot read (not a sweep folder, or a sweep not started)", ident.display()))?;
    let scenario = parse_scenario(&text, &ident.display().to_string())?;
    let cells = expand_cells(&scenario)?;
    let axes: Vec<String> = cells.first().map(|c| c.axes.iter().map(|(k, _)| k.clone()).collect()).unwrap_or_default();
    let columns = cell_columns(&axes);
    let mut eval = crate::util::csv_rows::Rows { prefix: columns.clone(), rows: Vec::new() };
    let mut unfinished = Vec::new();
    for c in &cells {
        if !cell_done(out, c.index) {
            unfinished.push((axis_label(&c.axes), c.replicate));
            continue;
        }
        eval.rows.extend(read_cell_eval(&cell_dir(out, c.index), c, &columns)?);
    }
    Ok(FinishedCells { total: cells.len(), eval, unfinished })
}

/// Joins the cells of shard outputs into `out` and writes the final tables and plots.
pub fn merge_sweeps(dirs: &[PathBuf], out: &Path) -> Result<SweepReport> {
    let Some(first) = dirs.first() else { bail!("merge: name at least one sweep folder") };
    let text = std::fs::read_to_string(first.join("scenario.toml"))
        .with_context(|| format!("{}: cannot read", first.join("scenario.toml").display()))?;
    for d in &dirs[1..] {
        let p = d.join("scenario.toml");
        let t = std::fs::read_to_string(&p).with_context(|| format!("{}: cannot read", p.display()))?;
        if t != text {
            bail!("{}: a different sweep than {}", p.display(), first.join("scenario.toml").display());
        }
    }
    let scenario = parse_scenario(&text, &first.join("scenario.toml").display().to_string())?;
    let cells = expand_cells(&scenario)?;
    let mut sources = Vec::with_capacity(cells.len());
    let mut missing = Vec::new();
    for c in &cells {
        match dirs.iter().map(|d| cell_dir(d, c.index)).find(|p| p.join("cell.json").is_file()) {
            Some(src) => sources.push(src),
            None => missing.push(c.index),
        }
    }
    if !missing.is_empty() {
        bail!(
            "merge: {} of {} cells are not finished in any folder given (first: cell {})",
            missing.len(),
            cells.len(),
            missing[0]
        );
    }
    // Every cell's files are read (and checked) before anything is written; then every output is
    // staged and committed together, into a new folder or one holding this same sweep.
    let gathered = gather(&scenario, &cells, &sources)?;
    if let Ok(old) = std::fs::read_to_string(out.join("scenario.toml"))
        && old != text
    {
        bail!("{}: holds another sweep (its scenario.toml differs); merge into another --out", out.display());
    }
    let _lock = lock_sweep_folder(out)?;
    let mut staged = StagedFiles::new();
    for (c, src) in cells.iter().zip(&sources) {
        let dst = cell_dir(out, c.index);
        if crate::util::staged::resolved(src) != crate::util::staged::resolved(&dst) {
            for f in CELL_FILES {
                if !src.join(f).is_file() && f != "cell.json" && f.starts_with(['t', 'q', 'p']) {
                    continue;
                }
                let bytes =
                    std::fs::read(src.join(f)).with_context(|| format!("{}: cannot read", src.join(f).display()))?;
                staged.stage(&dst.join(f), &bytes)?;
            }
            for f in EPISODE_FILES {
                let p = src.join("episode").join(f);
                if p.is_file() {
                    let bytes = std::fs::read(&p).with_context(|| format!("{}: cannot read", p.display()))?;
                    staged.stage(&dst.join("episode").join(f), &bytes)?;
                }
            }
        }
    }
    staged.stage(&out.join("scenario.toml"), text.as_bytes())?;
    let (table, plots) = write_finals(&scenario, &cells, gathered, out, &mut staged)?;
    staged.commit()?;
    Ok(SweepReport {
        out: out.to_path_buf(),
        total: cells.len(),
        ran: 0,
        skipped: cells.len(),
        complete: true,
        table,
        plots,
    })
}

/// A finished cell's files; the push benchmark's three (`t…`, `q…`, `p…`) exist only where it ran.
const CELL_FILES: [&str; 6] = ["eval.csv", "eval_queries.csv", "trials.csv", "queries.csv", "pairs.csv", "cell.json"];

/// A finished cell's episode files (`episode/`, where the cell ran `[episode]`).
const EPISODE_FILES: [&str; 4] = ["episodes.csv", "outcomes.csv", "summary.csv", "pairs.csv"];

/// Per-query values of one ranker pooled over a group of cells.
#[derive(Default)]
struct Pool {
    cells: std::collections::BTreeSet<usize>,
    ndcg3: Vec<f64>,
    r1: Vec<f64>,
    r3: Vec<f64>,
    gain: [Vec<f64>; 3],
    efficiency: Vec<f64>,
    success: Vec<f64>,
    /// Push queries for the paired comparison.
    paired: Vec<PairedQuery>,
}

/// One push query of one ranker in a sweep, for the pooled paired comparison.
struct PairedQuery {
    /// (cell, scene): the cluster the bootstrap resamples.
    cluster: (usize, u32),
    /// (fruit, direction) within the scene.
    query: (u32, usize),
    /// The values of [`PAIR_METRICS`]: gain@1, gain@3, success.
    values: [f64; 3],
}

/// Pooled queries per (ranker, axis values).
type PoolMap = BTreeMap<(String, Vec<String>), Pool>;

/// Which pooled values a plot shows.
type PoolValues = fn(&Pool) -> &Vec<f64>;

fn ci(values: &[f64], seed: u64, label: &str) -> Option<Estimate> {
    bootstrap_mean_ci95(values, 1000, seed).map(|m| Estimate {
        label: label.to_string(),
        mean: m.mean,
        lo: m.lo,
        hi: m.hi,
    })
}

/// Mean, low and high end of the interval of `vals`, or three `None`.
fn estimate_parts(vals: &[f64], seed: u64) -> [Option<f64>; 3] {
    match ci(vals, seed, "") {
        Some(e) => [Some(e.mean), Some(e.lo), Some(e.hi)],
        None => [None; 3],
    }
}

fn flag(b: bool) -> f64 {
    if b { 1.0 } else { 0.0 }
}

/// Everything the final outputs are made of, read from the finished cells.
struct Gathered {
    /// Axis paths, in cell-column order.
    axes: Vec<String>,
    /// Rows of `cells.csv`, `eval.csv`, `trials.csv`, `queries.csv`, each after its cell's values.
    cells: Vec<(Vec<String>, CellRow)>,
    eval: Vec<(Vec<String>, EvalRow)>,
    trials: Vec<(Vec<String>, TrialRow)>,
    queries: Vec<(Vec<String>, QueryRecord)>,
    /// Whether any cell ran the push benchmark (then `trials.csv` and `queries.csv` are written).
    pushed: bool,
    /// (label, gain) of every push, per label (exclusive, mass, potential).
    scatter: [Vec<(f64, f64)>; 3],
    /// (ranker, axis values) → pooled queries.
    pools: PoolMap,
    /// The cells' episodes, where they ran any.
    episodes: Option<super::episodes::EpisodeTables>,
}

/// Reads every cell's CSVs from `dirs` (one folder per cell, in cell order); a missing, renamed
/// or unreadable column is an error naming the file, and nothing has been written yet.
fn gather(s: &Scenario, cells: &[Cell], dirs: &[PathBuf]) -> Result<Gathered> {
    let axes: Vec<String> = cells.first().map(|c| c.axes.iter().map(|(k, _)| k.clone()).collect()).unwrap_or_default();
    let columns = cell_columns(&axes);
    let ground_truth: LabelVariant = s.variants.first().map(|v| v.parse()).transpose()?.unwrap_or_default();
    let mut g = Gathered {
        axes,
        cells: Vec::new(),
        eval: Vec::new(),
        trials: Vec::new(),
        queries: Vec::new(),
        pushed: false,
        scatter: Default::default(),
        pools: BTreeMap::new(),
        episodes: super::episodes::gather_episodes(cells, dirs)?,
    };
    for (c, dir) in cells.iter().zip(dirs) {
        let values: Vec<String> = c.axes.iter().map(|(_, v)| value_text(v)).collect();
        let prefix = cell_values(c);
        g.cells.push((prefix.clone(), CellRow { seed: c.seed, scenes: c.scenario.scenes }));
        g.eval.extend(read_cell_eval(dir, c, &columns)?);
        let ranked_path = dir.join("eval_queries.csv");
        for (_, q) in read_rows::<EvalQueryRow>(&ranked_path, Columns::Headerless(&[]))?.rows {
            if q.cell != c.index {
                bail!("{}: rows of cell {} in cell {}", ranked_path.display(), q.cell, c.index);
            }
            if q.variant != ground_truth {
                continue;
            }
            let pool = g.pools.entry((q.ranker, values.clone())).or_default();
            pool.cells.insert(c.index);
            pool.ndcg3.push(q.ndcg3);
            pool.r1.push(flag(q.r1));
            pool.r3.push(flag(q.r3));
        }
        let trials_path = dir.join("trials.csv");
        if trials_path.is_file() {
            g.pushed = true;
            for t in read_csv::<TrialRow>(&trials_path)? {
                for (k, x) in [t.exclusive, t.mass, t.potential].into_iter().enumerate() {
                    g.scatter[k].push((x, t.gain));
                }
                g.trials.push((prefix.clone(), t));
            }
        }
        let queries_path = dir.join("queries.csv");
        if queries_path.is_file() {
            g.pushed = true;
            for q in read_csv::<QueryRecord>(&queries_path)? {
                let pool = g.pools.entry((q.ranker.clone(), values.clone())).or_default();
                pool.cells.insert(c.index);
                // gain@2, gain@3 are empty in cells written before soft leaves ran cumulative pushes.
                for (k, x) in [q.gain1, q.gain2, q.gain3].into_iter().enumerate() {
                    pool.gain[k].extend(x);
                }
                pool.efficiency.extend(q.efficiency);
                pool.success.push(flag(q.success));
                pool.paired.push(PairedQuery {
                    cluster: (c.index, q.scene),
                    query: (q.fruit, q.direction),
                    values: [q.gain1.unwrap_or(q.best1), q.gain3.unwrap_or(q.best3), flag(q.success)],
                });
                g.queries.push((prefix.clone(), q));
            }
        }
    }
    Ok(g)
}

/// Reads the headerless `eval.csv` of cell `c` from its folder `dir`: each row after the cell
/// columns `columns`, which must hold `c`'s own values.
fn read_cell_eval(dir: &Path, c: &Cell, columns: &[String]) -> Result<Vec<(Vec<String>, EvalRow)>> {
    let path = dir.join("eval.csv");
    let prefix = cell_values(c);
    let rows = read_rows::<EvalRow>(&path, Columns::Headerless(columns))?.rows;
    if let Some((lead, _)) = rows.iter().find(|(lead, _)| *lead != prefix) {
        bail!(
            "{}: rows of another cell ({}; cell {} is {})",
            path.display(),
            lead.join(","),
            c.index,
            prefix.join(",")
        );
    }
    Ok(rows)
}

/// Writes `rows` after their cell columns, with a header.
fn write_cell_rows<T: serde::Serialize + Default>(
    staged: &mut StagedFiles,
    path: &Path,
    columns: &[String],
    rows: &[(Vec<String>, T)],
) -> Result<()> {
    let mut w = RowWriter::new(columns)?;
    for (lead, row) in rows {
        w.write(lead, row)?;
    }
    staged.stage(path, &w.finish()?)
}

/// Writes `cells.csv`, `eval.csv`, `trials.csv`, `queries.csv` and `summary.csv` from the gathered
/// cells, in cell order, staged (the caller commits them); returns the summary as a terminal table
/// and what to plot.
fn write_finals(
    s: &Scenario,
    cells: &[Cell],
    g: Gathered,
    out: &Path,
    staged: &mut StagedFiles,
) -> Result<(String, SweepPlots)> {
    let Gathered { axes, cells: cells_rows, eval, trials, queries, pushed, scatter, pools, episodes } = g;
    let columns = cell_columns(&axes);
    write_cell_rows(staged, &out.join("cells.csv"), &columns, &cells_rows)?;
    write_cell_rows(staged, &out.join("eval.csv"), &columns, &eval)?;
    if pushed {
        write_cell_rows(staged, &out.join("trials.csv"), &columns, &trials)?;
        write_cell_rows(staged, &out.join("queries.csv"), &columns, &queries)?;
    }

    // The summary's and pairs' order: the scenario's rankers, the simulated oracle, then a
    // training sweep's own model.
    let mut order: Vec<String> = s.rankers.clone();
    order.push(crate::sim::trials::SIM_ORACLE.to_string());
    if s.train.enabled {
        order.push(CELL_RANKER.to_string());
    }
    let rank_pos = |r: &str| order.iter().position(|x| x == r).unwrap_or(usize::MAX);
    let mut keys: Vec<&(String, Vec<String>)> = pools.keys().collect();
    keys.sort_by_key(|k| (rank_pos(&k.0), k.1.clone()));
    let seed = s.seed;
    let mut summary_columns = vec!["ranker".to_string()];
    summary_columns.extend(axes.iter().cloned());
    let mut summary = RowWriter::<SweepSummaryRow>::new(&summary_columns)?;
    let mut table = TextTable::new(&[
        ("ranker", Align::Left),
        ("axes", Align::Left),
        ("push q", Align::Right),
        ("gain@1 [95% CI]", Align::Right),
        ("effic.", Align::Right),
        ("success", Align::Right),
        ("NDCG@3", Align::Right),
        ("R@1", Align::Right),
    ]);
    for key in keys {
        let p = &pools[key];
        let [gain1, gain1_lo, gain1_hi] = estimate_parts(&p.gain[0], seed);
        let [gain2, gain2_lo, gain2_hi] = estimate_parts(&p.gain[1], seed);
        let [gain3, gain3_lo, gain3_hi] = estimate_parts(&p.gain[2], seed);
        let [efficiency, efficiency_lo, efficiency_hi] = estimate_parts(&p.efficiency, seed);
        let [success, success_lo, success_hi] = estimate_parts(&p.success, seed);
        let [ndcg3, ndcg3_lo, ndcg3_hi] = estimate_parts(&p.ndcg3, seed);
        let [r1, r1_lo, r1_hi] = estimate_parts(&p.r1, seed);
        let [r3, r3_lo, r3_hi] = estimate_parts(&p.r3, seed);
        let row = SweepSummaryRow {
            cells: p.cells.len(),
            push_queries: p.gain[0].len(),
            gain1,
            gain1_lo,
            gain1_hi,
            gain2,
            gain2_lo,
            gain2_hi,
            gain3,
            gain3_lo,
            gain3_hi,
            efficiency,
            efficiency_lo,
            efficiency_hi,
            success,
            success_lo,
            success_hi,
            rank_queries: p.ndcg3.len(),
            ndcg3,
            ndcg3_lo,
            ndcg3_hi,
            r1,
            r1_lo,
            r1_hi,
            r3,
            r3_lo,
            r3_hi,
        };
        let lead: Vec<String> = std::iter::once(key.0.clone()).chain(key.1.iter().cloned()).collect();
        summary.write(&lead, &row)?;
        let f = |v: Option<f64>| v.map(|x| format!("{x:.3}")).unwrap_or_else(|| "-".into());
        let g = match (row.gain1, row.gain1_lo, row.gain1_hi) {
            (Some(m), Some(lo), Some(hi)) => format!("{m:.3} [{lo:.3}, {hi:.3}]"),
            _ => "-".into(),
        };
        let label = if axes.is_empty() {
            "-".to_string()
        } else {
            axes.iter()
                .zip(&key.1)
                .map(|(a, v)| format!("{}={v}", a.rsplit('.').next().unwrap_or("")))
                .collect::<Vec<_>>()
                .join(" ")
        };
        table.row(vec![
            key.0.clone(),
            label,
            p.gain[0].len().to_string(),
            g,
            f(row.efficiency),
            f(row.success),
            f(row.ndcg3),
            f(row.r1),
        ]);
    }
    staged.stage(&out.join("summary.csv"), &summary.finish()?)?;
    let mut table = table.render();
    if pushed {
        let (pairs, text) = pooled_pairs(&axes, &order, &pools)?;
        staged.stage(&out.join("pairs.csv"), &pairs)?;
        table += &text;
    }
    let mut plots = SweepPlots::default();
    if let Some(e) = episodes {
        let mut pickers = s.rankers.clone();
        if s.train.enabled {
            pickers.push(CELL_RANKER.to_string());
        }
        pickers.push(crate::episode::GREEDY_SIM.to_string());
        let (text, charts) = super::episodes::write_episode_finals(&axes, &pickers, e, out, staged)?;
        table += &text;
        plots.lines.extend(charts);
    }

    // Plots: pooled over every cell per ranker, then along each axis; a training sweep's own
    // model follows the scenario's rankers, the simulated oracle comes last.
    let mut plotted = s.rankers.clone();
    if s.train.enabled {
        plotted.push(CELL_RANKER.to_string());
    }
    plotted.push(crate::sim::trials::SIM_ORACLE.to_string());
    let pooled = |r: &str, pick: PoolValues, filter: &dyn Fn(&[String]) -> bool| -> Vec<f64> {
        pools.iter().filter(|(k, _)| k.0 == r && filter(&k.1)).flat_map(|(_, p)| pick(p).iter().copied()).collect()
    };
    let metrics: [(&str, &str, PoolValues); 2] =
        [("gain1", "gain@1", |p: &Pool| &p.gain[0]), ("ndcg3", "NDCG@3", |p: &Pool| &p.ndcg3)];
    for (file, name, pick) in metrics {
        let bars: Vec<Estimate> = plotted.iter().filter_map(|r| ci(&pooled(r, pick, &|_| true), seed, r)).collect();
        if bars.is_empty() {
            continue;
        }
        plots.bars.push(BarChart {
            file: format!("{file}_by_ranker.png"),
            title: format!("Mean {name} per ranker (95 % intervals)"),
            y_label: name.to_string(),
            bars: bars.clone(),
        });
        for (ai, axis) in axes.iter().enumerate() {
            let mut ticks: Vec<String> = Vec::new();
            for c in cells {
                let t = value_text(&c.axes[ai].1);
                if !ticks.contains(&t) {
                    ticks.push(t);
                }
            }
            let series: Vec<(String, Vec<Option<Estimate>>)> = plotted
                .iter()
                .filter(|r| bars.iter().any(|b| &b.label == *r))
                .map(|r| {
                    (
                        r.clone(),
                        ticks.iter().map(|t| ci(&pooled(r, pick, &|v: &[String]| v[ai] == *t), seed, t)).collect(),
                    )
                })
                .collect();
            plots.lines.push(LineChart {
                file: format!("{file}_vs_{}.png", axis.replace(['.', '/'], "_")),
                title: format!("{name} against {axis}"),
                x_label: axis.clone(),
                y_label: name.to_string(),
                ticks,
                series,
            });
        }
    }
    if !scatter[0].is_empty() {
        let groups: Vec<(String, Vec<(f64, f64)>)> =
            ["exclusive", "mass", "potential"].iter().zip(scatter).map(|(n, p)| (n.to_string(), p)).collect();
        plots.scatters.push(ScatterPlot {
            file: "label_vs_gain.png".into(),
            title: "Labelled occlusion against simulated gain (every push)".into(),
            x_label: "label".into(),
            y_label: "simulated gain".into(),
            groups,
        });
    }
    Ok((table, plots))
}

/// The sweep's `pairs.csv` (every pair of rankers over their common push queries, per group of
/// cells with the same axis values — replicates pooled —, metrics [`PAIR_METRICS`]) after the
/// group's axis values, and the lines saying which pairs it separates. A query is (cell, scene,
/// fruit, direction); the bootstrap resamples whole (cell, scene) clusters, since the queries of
/// one scene are not independent and replicate cells hold different scenes.
fn pooled_pairs(axes: &[String], order: &[String], pools: &PoolMap) -> Result<(Vec<u8>, String)> {
    let mut groups: Vec<&Vec<String>> = pools.keys().map(|k| &k.1).collect();
    groups.sort();
    groups.dedup();
    let mut writer = RowWriter::<PairRow>::new(axes)?;
    let mut text = String::new();
    for values in groups {
        let clusters: std::collections::BTreeSet<(usize, u32)> = pools
            .iter()
            .filter(|(k, _)| &k.1 == values)
            .flat_map(|(_, p)| p.paired.iter().map(|q| q.cluster))
            .collect();
        let ids: HashMap<(usize, u32), u32> = clusters.iter().enumerate().map(|(i, c)| (*c, i as u32)).collect();
        let rankers: Vec<RankerQueries<(usize, u32, usize), 3>> = order
            .iter()
            .filter_map(|r| pools.get(&(r.clone(), values.clone())).map(|p| (r, p)))
            .filter(|(_, p)| !p.paired.is_empty())
            .map(|(r, p)| RankerQueries {
                ranker: r.clone(),
                queries: p
                    .paired
                    .iter()
                    .map(|q| QueryValues {
                        scene: ids[&q.cluster],
                        query: (q.cluster.0, q.query.0, q.query.1),
                        values: q.values,
                    })
                    .collect(),
            })
            .collect();
        let rows = pair_rows(&rankers, PAIR_METRICS, &PairedOptions::default())?;
        for r in &rows {
            writer.write(values, r)?;
        }
        let label = if axes.is_empty() {
            "all cells".to_string()
        } else {
            axes.iter().zip(values).map(|(a, v)| format!("{a}={v}")).collect::<Vec<_>>().join(" ")
        };
        let separated = separated_pairs(&rows);
        text += &format!(
            "paired (pairs.csv), {label}: separates {} of {} (pair, metric) rows (95 % scene-bootstrap CI excluding 0 and Wilcoxon p < 0.05)\n",
            separated.len(),
            rows.len()
        );
        for l in separated {
            text += &format!("  {l}\n");
        }
    }
    Ok((writer.finish()?, text))
}
