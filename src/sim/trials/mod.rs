//! Trials: for each query (i, k) whose labelled union is at least `min_union`, push every
//! candidate leaf that covers part of the fruit in the settled view (the simulated oracle's
//! sweep), each from the settled state; every ranker's top-1..3 picks are then read off these
//! trials (a pick that covers nothing in view is not pushed and gains 0).
//!
//! Per query and ranker: gain@k = U before − U after the ranker's first k picks pushed in order
//! on one world, each pushed leaf clipped where its push left it ([`cumulative`]; every physics
//! model), best@k = the best single-push
//! gain among the first k picks (each pushed from the settled state; the v1 gain@k), efficiency =
//! gain@1 / best gain over all candidates (only where the best gain is ≥ 0.01), regret = best − gain@1,
//! success = U after the top-1 push < 0.25. Label–gain agreement: Spearman's ρ between each label
//! (exclusive, mass, potential) and the simulated gains over the pushed candidates of a query
//! (defined for ≥ 3 candidates with non-constant values), averaged over queries, and pooled
//! over all pushes.

mod cumulative;
mod execute;
mod labels;
mod measure;
mod output;
mod plan;
mod rows;
mod stats;

use cumulative::*;
use execute::*;
pub(crate) use labels::{SceneTrials, scene_single_pushes};
use measure::*;
pub use output::{pairs_csv, queries_csv, summary_csv, summary_table, trials_csv, write_outputs};
use plan::*;
pub use rows::{LabelCorrelations, PushOutput, QueryRecord, QueryRow, SummaryRecord, SummaryRow, TrialRow};
use stats::*;
pub use stats::{PAIR_METRICS, PRIMITIVE_MIN_EXCLUSIVE, PrimitiveFigures, primitive_figures, push_pairs, spearman};

use crate::dataset::SplitChoice;
use crate::dataset::manifest::read_manifest;
use crate::error::{Setting, SettingError};
use crate::occlusion::LabelVariant;
use crate::rank::{NamedModel, load_rankers};
use crate::sim::engine::EngineOptions;
use crate::sim::model::PhysicsModel;
use crate::sim::physics::PhysicsOptions;
use crate::sim::push::{Primitive, PushParams};
use crate::sim::robot::{DEFAULT_TIP_LINK, Robot};
use anyhow::{Context, Result, bail};
use indicatif::ProgressBar;
use rayon::prelude::*;
use std::collections::HashMap;
use std::path::PathBuf;

/// Name of the simulated oracle (picks by simulated gain) in the outputs.
pub const SIM_ORACLE: &str = "sim-oracle";
/// Union below which a query counts as a success after the top-1 push.
pub const SUCCESS_UNION: f64 = 0.25;
/// Best gain below which efficiency is undefined.
pub const MIN_BEST_GAIN: f64 = 0.01;
/// Bootstrap resamples for the 95 % intervals.
pub const BOOTSTRAP_RESAMPLES: usize = 2000;
/// Bootstrap seed.
pub const BOOTSTRAP_SEED: u64 = 0x005E_ED0F_9054;

/// Settings of a push benchmark run.
#[derive(Clone, Debug)]
pub struct PushOptions {
    /// Dataset folder.
    pub dir: PathBuf,
    /// Ranker names (as for `sgdor eval`).
    pub rankers: Vec<String>,
    /// Trained models ranked after `rankers` under names of their own (a training sweep's
    /// `model:cell`).
    pub models: Vec<NamedModel>,
    /// Scenes to use.
    pub split: SplitChoice,
    /// At most this many scenes of the split (first ones), all if `None`.
    pub scenes: Option<usize>,
    /// Labels that define the queries and the oracles.
    pub variant: LabelVariant,
    /// At most this many queries per scene (evenly spaced over its eligible ones).
    pub queries_per_scene: Option<usize>,
    /// Queries need a labelled union of at least this.
    pub min_union: f32,
    /// URDF robot (default: the bundled finger).
    pub robot: Option<PathBuf>,
    /// Tip link name.
    pub tip_link: String,
    /// Push primitive settings.
    pub push: PushParams,
    /// Physics model settings.
    pub physics: PhysicsOptions,
    /// Engine and leaf model of the trials.
    pub model: PhysicsModel,
    /// Engine settings (soft leaves: softness, calibration, which leaves near the fruit are
    /// soft; MuJoCo: time step, finger drive, settling).
    pub engines: EngineOptions,
    /// The observation the rankers see and the pushes are planned on
    /// (`scenes/NNNNN/observed/NAME/`); `None`: the complete clouds.
    pub observation: Option<String>,
    /// Push only the queries of the fruits this observation shows (`--queries-of`), whatever
    /// the rankers see: the complete clouds and an observation compared on the same queries.
    pub queries_of: Option<String>,
    /// Show progress bars.
    pub progress: bool,
}

impl PushOptions {
    /// Defaults for `dir` and `rankers`.
    pub fn new(dir: PathBuf, rankers: Vec<String>) -> Self {
        Self {
            dir,
            rankers,
            models: Vec::new(),
            split: SplitChoice::All,
            scenes: None,
            variant: LabelVariant::Zbuf,
            queries_per_scene: None,
            min_union: 0.3,
            robot: None,
            tip_link: DEFAULT_TIP_LINK.to_string(),
            push: PushParams::default(),
            physics: PhysicsOptions::default(),
            model: PhysicsModel::default(),
            engines: EngineOptions::default(),
            observation: None,
            queries_of: None,
            progress: false,
        }
    }

    /// Checks the settings that do not need the dataset (the physics model is checked where it
    /// is chosen: [`PhysicsModel::new`]).
    pub fn validate(&self) -> Result<(), SettingError> {
        if self.rankers.is_empty() && self.models.is_empty() {
            return Err(SettingError::new(Setting::Rankers, "name at least one ranker"));
        }
        self.validate_trials()
    }

    /// Checks the settings that shape the trials themselves (query threshold and cap, push
    /// parameters), whatever ranks them: what the push labels share with the benchmark.
    pub fn validate_trials(&self) -> Result<(), SettingError> {
        if !(self.min_union.is_finite() && (0.0..=1.0).contains(&self.min_union)) {
            return Err(SettingError::new(Setting::MinUnion, format!("{} is outside [0, 1]", self.min_union)));
        }
        if self.queries_per_scene == Some(0) {
            return Err(SettingError::new(Setting::QueriesPerScene, "must be at least 1"));
        }
        self.push.validate()
    }
}

/// Scenes loaded, settled and planned once, ready to be pushed by one or more physics models
/// (every model then runs exactly the same trials).
pub struct Prepared {
    works: Vec<SceneWork>,
    robot: Robot,
    names: Vec<String>,
    jobs: Vec<(usize, usize, usize)>,
    /// Physics models the scenes were prepared for.
    pub models: Vec<PhysicsModel>,
    /// Seconds spent loading, settling and planning (and preparing the backends).
    pub setup_seconds: f64,
}

impl Prepared {
    /// Trials every model runs.
    pub fn trial_count(&self) -> usize {
        self.jobs.len()
    }

    /// Every planned single push, in trial order: (scene, fruit, direction, leaf, plan).
    pub fn plans(&self) -> impl Iterator<Item = (u32, u32, usize, u32, &crate::sim::push::PushPlan)> + '_ {
        self.jobs.iter().map(|&(wi, qi, pi)| {
            let (w, q) = (&self.works[wi], &self.works[wi].queries[qi]);
            let (ci, plan) = &q.plans[pi];
            (w.index, q.fruit, q.k, q.candidates[*ci].leaf, plan)
        })
    }
}

/// Runs the benchmark with `opts.model`. Nothing is written.
pub fn run_push(opts: &PushOptions) -> Result<PushOutput> {
    let prepared = prepare(opts, &[opts.model])?;
    run_model(opts, &prepared, opts.model)
}

/// Loads, settles and plans every scene of the run, and prepares each of `models` (a MuJoCo
/// model per scene, calibrated soft blades).
pub fn prepare(opts: &PushOptions, models: &[PhysicsModel]) -> Result<Prepared> {
    opts.validate()?;
    if models.is_empty() {
        bail!("no physics model to run");
    }
    for m in models {
        m.check_available()?;
        m.check_primitive(opts.push.primitive)?;
    }
    let manifest = read_manifest(&opts.dir)?;
    let rankers = load_rankers(&opts.rankers, &opts.models)?;
    for r in &rankers {
        r.check(&manifest.split_scenes(opts.split))?;
    }
    let robot = match &opts.robot {
        Some(p) => Robot::load(p, &opts.tip_link)?,
        None => Robot::finger()?,
    };
    let mut scenes = manifest.split_scenes(opts.split);
    if let Some(n) = opts.scenes {
        scenes.truncate(n);
    }
    if scenes.is_empty() {
        bail!("{}: no scenes to push in (split {:?})", opts.dir.display(), opts.split);
    }
    for name in opts.observation.iter().chain(&opts.queries_of) {
        crate::dataset::check_observations(&opts.dir, &scenes, name)?;
    }
    let cloud_cfg = manifest.config.cloud.clone();
    let t0 = std::time::Instant::now();
    let bar = if opts.progress {
        ProgressBar::new(scenes.len() as u64).with_message("settling")
    } else {
        ProgressBar::hidden()
    };
    let works: Vec<SceneWork> = scenes
        .par_iter()
        .map(|&index| {
            let w = prepare_scene(opts, index, &rankers, &robot, &cloud_cfg).and_then(|mut w| {
                prepare_models(opts, &mut w, &robot, models).with_context(|| format!("scene {index}"))?;
                Ok(w)
            });
            bar.inc(1);
            w
        })
        .collect::<Result<_>>()?;
    bar.finish_and_clear();
    let setup_seconds = t0.elapsed().as_secs_f64();
    let jobs: Vec<(usize, usize, usize)> = works
        .iter()
        .enumerate()
        .flat_map(|(wi, w)| {
            w.queries.iter().enumerate().flat_map(move |(qi, q)| (0..q.plans.len()).map(move |pi| (wi, qi, pi)))
        })
        .collect();
    let names: Vec<String> =
        rankers.iter().map(|r| r.name().to_string()).chain(std::iter::once(SIM_ORACLE.to_string())).collect();
    Ok(Prepared { works, robot, names, jobs, models: models.to_vec(), setup_seconds })
}

/// Runs every prepared trial with `model` and summarises them. Nothing is written.
pub fn run_model(opts: &PushOptions, prepared: &Prepared, model: PhysicsModel) -> Result<PushOutput> {
    if !prepared.models.contains(&model) {
        bail!("physics model {} was not prepared", model.label());
    }
    let (works, robot, names, jobs) = (&prepared.works, &prepared.robot, &prepared.names, &prepared.jobs);
    let t1 = std::time::Instant::now();
    let bar = if opts.progress {
        ProgressBar::new(jobs.len() as u64).with_message(model.label())
    } else {
        ProgressBar::hidden()
    };
    let trials: Vec<TrialRow> = jobs
        .par_iter()
        .map(|&(wi, qi, pi)| {
            let w = &works[wi];
            let q = &w.queries[qi];
            let (ci, plan) = &q.plans[pi];
            let r = run_trial(w, q, *ci, plan, robot, &opts.push, model).with_context(|| {
                format!("scene {} fruit {} direction {} leaf {}", w.index, q.fruit, q.k, q.candidates[*ci].leaf)
            });
            bar.inc(1);
            r
        })
        .collect::<Result<_>>()?;
    bar.finish_and_clear();
    let trial_seconds = t1.elapsed().as_secs_f64();
    let setup_seconds = prepared.setup_seconds;

    // Per query: candidate index → (gain, u_after) of the pushes that did not fail.
    let mut per_query: Vec<Vec<HashMap<usize, (f64, f64)>>> =
        works.iter().map(|w| vec![HashMap::new(); w.queries.len()]).collect();
    for (&(wi, qi, pi), t) in jobs.iter().zip(&trials) {
        if t.failure.is_none() {
            let ci = works[wi].queries[qi].plans[pi].0;
            per_query[wi][qi].insert(ci, (t.gain, t.u_after));
        }
    }
    // Cumulative top-k pushes (see `cumulative`).
    let t2 = std::time::Instant::now();
    let cumulative: Vec<Vec<Option<QueryCumulative>>> = {
        let query_jobs: Vec<(usize, usize)> =
            works.iter().enumerate().flat_map(|(wi, w)| (0..w.queries.len()).map(move |qi| (wi, qi))).collect();
        let bar = if opts.progress {
            ProgressBar::new(query_jobs.len() as u64).with_message("cumulative")
        } else {
            ProgressBar::hidden()
        };
        let done: Vec<QueryCumulative> = query_jobs
            .par_iter()
            .map(|&(wi, qi)| {
                let (w, q) = (&works[wi], &works[wi].queries[qi]);
                let gains = &per_query[wi][qi];
                let sequences: Vec<Vec<usize>> =
                    q.scores.iter().map(|s| ranker_order(q, Some(s), gains).into_iter().take(3).collect()).collect();
                let greedy_first = ranker_order(q, None, gains).first().copied();
                let c = w
                    .engine(model)
                    .and_then(|e| cumulative_query(w, e, q, robot, &opts.push, &sequences, greedy_first))
                    .with_context(|| {
                        format!("scene {} fruit {} direction {}: cumulative pushes", w.index, q.fruit, q.k)
                    });
                bar.inc(1);
                c
            })
            .collect::<Result<_>>()?;
        bar.finish_and_clear();
        let mut it = done.into_iter();
        works.iter().map(|w| w.queries.iter().map(|_| it.next()).collect()).collect()
    };
    let cumulative_seconds = t2.elapsed().as_secs_f64();
    let mut queries = Vec::new();
    for (ri, name) in names.iter().enumerate() {
        for (wi, w) in works.iter().enumerate() {
            for (qi, q) in w.queries.iter().enumerate() {
                let scores = q.scores.get(ri).map(|s| s.as_slice());
                queries.push(query_rows(name, w, q, scores, &per_query[wi][qi], cumulative[wi][qi].as_ref()));
            }
        }
    }
    let summary = names
        .iter()
        .map(|n| {
            let rows: Vec<&QueryRow> = queries.iter().filter(|q| &q.ranker == n).collect();
            summarize(n, &rows)
        })
        .collect();
    // Label correlations: one value per query (from the sim-oracle rows, which cover every query).
    let oracle_rows: Vec<&QueryRow> = queries.iter().filter(|q| q.ranker == SIM_ORACLE).collect();
    let mut correlations = LabelCorrelations::default();
    for l in 0..3 {
        let v: Vec<f64> = oracle_rows.iter().filter_map(|r| r.rho_labels[l]).collect();
        correlations.per_query[l] = mean(&v);
        correlations.queries[l] = v.len();
    }
    let ok: Vec<&TrialRow> = trials.iter().filter(|t| t.failure.is_none()).collect();
    let gains: Vec<f64> = ok.iter().map(|t| t.gain).collect();
    correlations.pooled = [
        spearman(&ok.iter().map(|t| t.exclusive).collect::<Vec<_>>(), &gains),
        spearman(&ok.iter().map(|t| t.mass).collect::<Vec<_>>(), &gains),
        spearman(&ok.iter().map(|t| t.potential).collect::<Vec<_>>(), &gains),
    ];
    let failures = trials.len() - ok.len();
    let settle = works
        .iter()
        .map(|w| (w.index, w.engine(model).map(|e| e.settle_report(&w.sim)).unwrap_or(w.sim.settle)))
        .collect();
    let pairs = push_pairs(names, &queries)?;
    Ok(PushOutput {
        trials,
        queries,
        summary,
        pairs,
        correlations,
        settle,
        setup_seconds,
        trial_seconds,
        cumulative_seconds,
        failures,
    })
}
