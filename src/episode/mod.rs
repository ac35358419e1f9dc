//! Stage 7b: closed-loop episodes (docs/design.md#closed-loop-episodes). For each query (fruit i,
//! direction k) the robot observes the current state, asks a ranker for its order afresh, pushes
//! and holds the top leaf it has not pushed yet, clips it where the push left it, and measures
//! the fruit's view along d_k; it stops once U < 0.25 (revealed) or after N pushes.
//!
//! * [`state`]: the current state, what the robot sees of it (the complete posed cloud or an
//!   observation re-rendered on the posed meshes) and the query's labels recomputed on it;
//! * [`run`]: one episode ([`run_episode`]) for a ranker or the `greedy-sim` bound;
//! * [`output`]: `episodes.csv`, `summary.csv`, `pairs.csv`, the success curve;
//! * [`picture`]: per episode a strip of the view along d_k before and after each push.
//!
//! Built on the push benchmark's pieces ([`crate::sim`]): the trial world, push and hold, the
//! clip and the z-buffer renderer. Rapier chains only: the other physics models rebuild their
//! state per push and have no clip.

pub mod output;
pub mod picture;
pub mod run;
pub mod state;

pub use output::{EpisodeOutput, StepRow, SummaryRow, write_outputs};
pub use run::{Episode, EpisodeQuery, EpisodeScene, Picker, Step, run_episode};
pub use state::{Observer, State};

use crate::dataset::manifest::read_manifest;
use crate::dataset::scene_file::read_labels;
use crate::dataset::{SplitChoice, check_observations, load_observation, load_scene, scene_dir_name};
use crate::error::{Setting, SettingError};
use crate::occlusion::{K, LabelVariant};
use crate::rank::{NamedModel, load_rankers};
use crate::sim::measure::Renderer;
use crate::sim::model::PhysicsModel;
use crate::sim::physics::{PhysicsOptions, SimScene};
use crate::sim::push::PushParams;
use crate::sim::robot::Robot;
use anyhow::{Context, Result, bail};
use indicatif::ProgressBar;
use rayon::prelude::*;
use std::path::PathBuf;

/// Name of the greedy simulated upper bound in the outputs.
pub const GREEDY_SIM: &str = "greedy-sim";
/// Default pushes per episode.
pub const DEFAULT_MAX_PUSHES: usize = 3;
/// Most pushes an episode may be given.
pub const MAX_MAX_PUSHES: usize = 10;

/// Why an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EpisodeStop {
    /// U fell below 0.25.
    Revealed,
    /// N pushes made, the fruit still hidden.
    MaxPushes,
    /// No candidate left to push: every seen candidate pushed, none seen, or the fruit itself
    /// not seen (for `greedy-sim`: no remaining candidate could be pushed).
    NoCandidate,
}

impl EpisodeStop {
    /// Name in `episodes.csv`.
    pub fn name(self) -> &'static str {
        match self {
            EpisodeStop::Revealed => "revealed",
            EpisodeStop::MaxPushes => "max-pushes",
            EpisodeStop::NoCandidate => "no-candidate",
        }
    }
}

/// Settings of an episode run.
#[derive(Clone, Debug)]
pub struct EpisodeOptions {
    /// Dataset folder.
    pub dir: PathBuf,
    /// Ranker names (as for `sgdor eval`); `greedy-sim` runs after them whatever is named.
    pub rankers: Vec<String>,
    /// Trained models that pick after `rankers` (before `greedy-sim`) under names of their own
    /// (a training sweep's `model:cell`).
    pub models: Vec<NamedModel>,
    /// The observation whose views and settings the robot re-renders at each step; `None`:
    /// the complete posed cloud.
    pub observation: Option<String>,
    /// Pushes per episode at most.
    pub max_pushes: usize,
    /// Scenes to use.
    pub split: SplitChoice,
    /// At most this many scenes of the split (first ones).
    pub scenes: Option<usize>,
    /// At most this many queries per scene (evenly spaced over its eligible ones).
    pub queries_per_scene: Option<usize>,
    /// Queries need a labelled union of at least this.
    pub min_union: f32,
    /// Labels that define the queries.
    pub variant: LabelVariant,
    /// Push settings.
    pub push: PushParams,
    /// Physics settings.
    pub physics: PhysicsOptions,
    /// Physics model (Rapier chains only).
    pub model: PhysicsModel,
    /// Keep every state's posed geometry (for pictures).
    pub keep_states: bool,
    /// Show progress bars.
    pub progress: bool,
}

impl EpisodeOptions {
    /// Defaults for `dir` and `rankers`.
    pub fn new(dir: PathBuf, rankers: Vec<String>) -> Self {
        Self {
            dir,
            rankers,
            models: Vec::new(),
            observation: None,
            max_pushes: DEFAULT_MAX_PUSHES,
            split: SplitChoice::All,
            scenes: None,
            queries_per_scene: None,
            min_union: 0.3,
            variant: LabelVariant::Zbuf,
            push: PushParams::default(),
            physics: PhysicsOptions::default(),
            model: PhysicsModel::RapierChain,
            keep_states: false,
            progress: false,
        }
    }

    /// Checks the settings that need no dataset.
    pub fn validate(&self) -> Result<()> {
        if self.rankers.is_empty() && self.models.is_empty() {
            return Err(SettingError::new(Setting::Rankers, "name at least one ranker").into());
        }
        if !(1..=MAX_MAX_PUSHES).contains(&self.max_pushes) {
            bail!("max_pushes (--max-pushes): {} is outside 1–{MAX_MAX_PUSHES}", self.max_pushes);
        }
        if !(self.min_union.is_finite() && (0.0..=1.0).contains(&self.min_union)) {
            return Err(SettingError::new(Setting::MinUnion, format!("{} is outside [0, 1]", self.min_union)).into());
        }
        if self.queries_per_scene == Some(0) {
            return Err(SettingError::new(Setting::QueriesPerScene, "must be at least 1").into());
        }
        if self.scenes == Some(0) {
            return Err(SettingError::new(Setting::Scenes, "must be at least 1").into());
        }
        if self.model != PhysicsModel::RapierChain {
            bail!(
                "physics model {}: episodes run on Rapier chains only (the clip that holds a pushed leaf needs the world a push leaves; the other models rebuild theirs per push)",
                self.model.label()
            );
        }
        self.push.validate()?;
        Ok(())
    }
}

/// The eligible queries of a scene: labelled union ≥ `min_union` with candidates, evenly
/// thinned to `cap` (as the push benchmark).
pub fn eligible_queries(
    labels: &crate::occlusion::SceneLabels,
    min_union: f32,
    cap: Option<usize>,
) -> Vec<EpisodeQuery> {
    let mut eligible = Vec::new();
    for f in &labels.fruits {
        for k in 0..K {
            if f.union[k] >= min_union && !f.candidates.is_empty() {
                eligible.push(EpisodeQuery { fruit: f.fruit, k });
            }
        }
    }
    if let Some(cap) = cap
        && eligible.len() > cap
    {
        let n = eligible.len();
        eligible = (0..cap).map(|i| eligible[i * n / cap]).collect();
    }
    eligible
}

/// Runs every picker (the rankers in order, then `greedy-sim`) on every eligible query of every
/// scene. Nothing is written. Deterministic: the same episodes whatever the thread count.
pub fn run_episodes(opts: &EpisodeOptions) -> Result<EpisodeOutput> {
    opts.validate()?;
    let manifest = read_manifest(&opts.dir)?;
    let rankers = load_rankers(&opts.rankers, &opts.models)?;
    let mut scenes = manifest.split_scenes(opts.split);
    if let Some(n) = opts.scenes {
        scenes.truncate(n);
    }
    if scenes.is_empty() {
        bail!("{}: no scenes to run episodes in (split {:?})", opts.dir.display(), opts.split);
    }
    for r in &rankers {
        r.check(&scenes)?;
    }
    if let Some(name) = &opts.observation {
        check_observations(&opts.dir, &scenes, name)?;
    }
    let robot = Robot::finger()?;
    let cloud_cfg = manifest.config.cloud.clone();
    let mut names: Vec<String> = rankers.iter().map(|r| r.name().to_string()).collect();
    names.push(GREEDY_SIM.to_string());
    let bar = if opts.progress {
        ProgressBar::new(scenes.len() as u64).with_message("episodes")
    } else {
        ProgressBar::hidden()
    };
    let t0 = std::time::Instant::now();
    let per_scene: Vec<Vec<Episode>> = scenes
        .par_iter()
        .map(|&index| {
            let dir = opts.dir.join("scenes").join(scene_dir_name(index));
            let ctx = || format!("scene {index}");
            let loaded = load_scene(&dir)?;
            let labels = read_labels(&dir, &loaded.file, opts.variant)?;
            // On an observation a fruit it does not show is no query (as in `sgdor eval` and
            // `sgdor push --observation`): a robot cannot aim at a fruit it has not seen.
            let (observer, queries) = match &opts.observation {
                None => (Observer::Complete, eligible_queries(&labels, opts.min_union, opts.queries_per_scene)),
                Some(name) => {
                    let o = load_observation(&dir, name)?;
                    let views = o.cameras.to_views();
                    let settings = o.settings.clone();
                    let seen = crate::dataset::ObservedScene::from_observation(name, o);
                    let shown = crate::rank::eval::seen_queries(&labels, &seen).0;
                    let queries = eligible_queries(&shown, opts.min_union, opts.queries_per_scene);
                    (Observer::Views { name: name.clone(), views, settings }, queries)
                }
            };
            let sim = SimScene::build(&loaded.scene, &robot, &opts.physics).with_context(ctx)?;
            let renderer = Renderer::new(&sim, &robot, &cloud_cfg);
            let scene = EpisodeScene {
                index,
                loaded: &loaded,
                labels: &labels,
                sim: &sim,
                renderer: &renderer,
                robot: &robot,
                observer: &observer,
            };
            let jobs: Vec<(usize, usize)> =
                (0..queries.len()).flat_map(|qi| (0..=rankers.len()).map(move |ri| (qi, ri))).collect();
            let eps = jobs
                .par_iter()
                .map(|&(qi, ri)| {
                    let picker = match rankers.get(ri) {
                        Some(r) => Picker::Ranker(r.as_ref()),
                        None => Picker::GreedySim,
                    };
                    let q = queries[qi];
                    run_episode(&scene, q, picker, &opts.push, opts.max_pushes, opts.keep_states).with_context(|| {
                        format!("scene {index} fruit {} direction {}: {}", q.fruit, q.k, picker.name())
                    })
                })
                .collect::<Result<Vec<_>>>();
            bar.inc(1);
            eps
        })
        .collect::<Result<_>>()?;
    bar.finish_and_clear();
    let seconds = t0.elapsed().as_secs_f64();
    let episodes: Vec<Episode> = per_scene.into_iter().flatten().collect();
    output::summarize(names, episodes, opts.max_pushes, opts.observation.clone(), seconds)
}
