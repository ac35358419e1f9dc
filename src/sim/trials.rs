//! Trials: for each query (i, k) whose labelled union is at least `min_union`, push every
//! candidate leaf that covers part of the fruit in the settled view (the simulated oracle's
//! sweep), each from the settled state; every ranker's top-1..3 picks are then read off these
//! trials (a pick that covers nothing in view is not pushed and gains 0).
//!
//! Per query and ranker: gain@k = the best single-push gain among the ranker's first k picks
//! (the robot tries them one at a time, the scene reset in between), efficiency = gain@1 / best
//! gain over all candidates (only where the best gain is ≥ 0.01), regret = best − gain@1,
//! success = U after the top-1 push < 0.25. Label–gain agreement: Spearman's ρ between each label
//! (exclusive, mass, potential) and the simulated gains over the pushed candidates of a query
//! (defined for ≥ 3 candidates with non-constant values), averaged over queries, and pooled
//! over all pushes.

use super::backend::{Backend, LeafModel, PhysicsModel, TrialRun};
use super::measure::{Render, Renderer};
use super::physics::{PhysicsOptions, SettleReport, SimScene};
use super::push::{PushParams, PushPlan, execute, plan_push};
use super::robot::{DEFAULT_TIP_LINK, Robot};
use crate::dataset::manifest::read_manifest;
use crate::dataset::scene_file::read_labels;
use crate::dataset::{SplitChoice, load_scene, scene_dir_name};
use crate::error::{Setting, SettingError};
use crate::graph::nodes::{ground_truth_class, nodes_from_cloud};
use crate::metrics::{MeanInterval, RankedCandidate, bootstrap_mean_ci95, predicted_order};
use crate::occlusion::{K, LabelVariant};
use crate::plant::OrganClass;
use crate::rank::{Ranker, SceneInput, parse_ranker};
use crate::util::csv_fields;
use crate::util::csv_rows::to_csv;
use crate::util::text_table::{Align, TextTable};
use anyhow::{Context, Result, bail};
use indicatif::ProgressBar;
use parry3d::math::Vec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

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
    /// Soft-leaf settings (softness, calibration, which leaves near the fruit are soft).
    pub soft: super::soft::SoftOptions,
    /// MuJoCo settings (time step, finger drive, settling).
    #[cfg(feature = "mujoco")]
    pub mujoco: super::mujoco::MjOptions,
    /// Show progress bars.
    pub progress: bool,
}

impl PushOptions {
    /// Defaults for `dir` and `rankers`.
    pub fn new(dir: PathBuf, rankers: Vec<String>) -> Self {
        Self {
            dir,
            rankers,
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
            soft: super::soft::SoftOptions::default(),
            #[cfg(feature = "mujoco")]
            mujoco: super::mujoco::MjOptions::default(),
            progress: false,
        }
    }

    /// Checks the settings that do not need the dataset (the physics model is checked where it
    /// is chosen: [`PhysicsModel::check`]).
    pub fn validate(&self) -> Result<(), SettingError> {
        if self.rankers.is_empty() {
            return Err(SettingError::new(Setting::Rankers, "name at least one ranker"));
        }
        if !(self.min_union.is_finite() && (0.0..=1.0).contains(&self.min_union)) {
            return Err(SettingError::new(Setting::MinUnion, format!("{} is outside [0, 1]", self.min_union)));
        }
        if self.queries_per_scene == Some(0) {
            return Err(SettingError::new(Setting::QueriesPerScene, "must be at least 1"));
        }
        self.push.validate()
    }
}

/// One push (one row of `trials.csv`, its fields the columns).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TrialRow {
    /// Scene index.
    pub scene: u32,
    /// Fruit id.
    pub fruit: u32,
    /// Direction 0–17.
    pub direction: usize,
    /// Pushed leaf.
    pub leaf: u32,
    /// Labelled union.
    #[serde(with = "csv_fields::fixed6")]
    pub u_label: f64,
    /// Union in the settled scene's re-render.
    #[serde(with = "csv_fields::fixed6")]
    pub u_before: f64,
    /// Union while the finger holds.
    #[serde(with = "csv_fields::fixed6")]
    pub u_after: f64,
    /// u_before − u_after.
    #[serde(with = "csv_fields::fixed6")]
    pub gain: f64,
    /// Share of the silhouette the robot itself covers while holding.
    #[serde(with = "csv_fields::fixed6")]
    pub finger_occlusion: f64,
    /// Share of the silhouette newly covered by other leaves.
    #[serde(with = "csv_fields::fixed6")]
    pub others_into_view: f64,
    /// Fruit displacement from its settled position, mm.
    #[serde(with = "csv_fields::fixed3")]
    pub fruit_displacement_mm: f64,
    /// Pushed leaf's largest joint rotation, degrees.
    #[serde(with = "csv_fields::fixed3")]
    pub max_joint_deg: f64,
    /// Largest robot contact impulse in one step, N·s.
    #[serde(with = "csv_fields::sci6")]
    pub max_impulse: f64,
    /// Whether the robot touched the pushed leaf.
    #[serde(with = "csv_fields::bit")]
    pub touched: bool,
    /// Labelled potential, exclusive and mass of the leaf.
    #[serde(with = "csv_fields::fixed6")]
    pub potential: f64,
    /// Exclusive label.
    #[serde(with = "csv_fields::fixed6")]
    pub exclusive: f64,
    /// Mass label.
    #[serde(with = "csv_fields::fixed6")]
    pub mass: f64,
    /// Steps simulated.
    pub steps: usize,
    /// Soft leaves: peak edge stress of the pushed blade over its tear threshold (else empty).
    #[serde(with = "csv_fields::opt_fixed6")]
    pub peak_stress: Option<f64>,
    /// Blow-up, engine reset or unreachable target (the trial then counts as gain 0).
    pub failure: Option<String>,
}

/// One query for one ranker (a row of `queries.csv` as a [`QueryRecord`]).
#[derive(Clone, Debug, PartialEq)]
pub struct QueryRow {
    /// Scene index.
    pub scene: u32,
    /// Fruit id.
    pub fruit: u32,
    /// Direction.
    pub direction: usize,
    /// Ranker name.
    pub ranker: String,
    /// Labelled union.
    pub u_label: f64,
    /// Settled union.
    pub u_before: f64,
    /// Candidate leaves.
    pub candidates: usize,
    /// Candidates pushed (covering part of the fruit in view).
    pub pushed: usize,
    /// Top-3 picks.
    pub picks: Vec<u32>,
    /// gain@1..3.
    pub gain: [f64; 3],
    /// Best single-push gain over all candidates.
    pub best_gain: f64,
    /// gain@1 / best gain (None if best < [`MIN_BEST_GAIN`]).
    pub efficiency: Option<f64>,
    /// best − gain@1.
    pub regret: f64,
    /// U after the top-1 push.
    pub u_after_top1: f64,
    /// u_after_top1 < 0.25.
    pub success: bool,
    /// Spearman ρ between the ranker's scores and the simulated gains (pushed candidates).
    pub rho_score: Option<f64>,
    /// Spearman ρ of exclusive, mass, potential labels vs simulated gains.
    pub rho_labels: [Option<f64>; 3],
}

/// Summary of one ranker (a row of `summary.csv` as a [`SummaryRecord`]).
#[derive(Clone, Debug, PartialEq)]
pub struct SummaryRow {
    /// Ranker name.
    pub ranker: String,
    /// Queries.
    pub queries: usize,
    /// Mean gain@1..3 with 95 % bootstrap intervals.
    pub gain: [Option<MeanInterval>; 3],
    /// Mean efficiency with its interval, over queries where it is defined.
    pub efficiency: Option<MeanInterval>,
    /// Queries with a defined efficiency.
    pub efficiency_queries: usize,
    /// Mean regret.
    pub regret: Option<f64>,
    /// Success rate with its interval.
    pub success: Option<MeanInterval>,
    /// Mean per-query Spearman ρ of the ranker's scores vs gains.
    pub rho_score: Option<f64>,
}

/// Label–gain agreement over the run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LabelCorrelations {
    /// Mean per-query Spearman ρ (exclusive, mass, potential).
    pub per_query: [Option<f64>; 3],
    /// Queries where ρ was defined (exclusive, mass, potential).
    pub queries: [usize; 3],
    /// Spearman ρ pooled over all pushes.
    pub pooled: [Option<f64>; 3],
}

/// Everything a run produced.
#[derive(Clone, Debug)]
pub struct PushOutput {
    /// One row per push, in (scene, fruit, direction, leaf) order.
    pub trials: Vec<TrialRow>,
    /// One row per query and ranker (rankers in the order given, then the sim-oracle).
    pub queries: Vec<QueryRow>,
    /// One row per ranker, then the sim-oracle.
    pub summary: Vec<SummaryRow>,
    /// Label–gain correlations.
    pub correlations: LabelCorrelations,
    /// Settle report per scene.
    pub settle: Vec<(u32, SettleReport)>,
    /// Seconds spent loading and settling scenes.
    pub setup_seconds: f64,
    /// Seconds spent in trials (physics + re-render).
    pub trial_seconds: f64,
    /// Trials that blew up or were unreachable.
    pub failures: usize,
}

/// Spearman's ρ with average ranks for ties; `None` for fewer than 3 pairs or a constant side.
pub fn spearman(x: &[f64], y: &[f64]) -> Option<f64> {
    if x.len() != y.len() || x.len() < 3 || x.iter().chain(y).any(|v| !v.is_finite()) {
        return None;
    }
    let rank = |v: &[f64]| -> Vec<f64> {
        let mut idx: Vec<usize> = (0..v.len()).collect();
        idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
        let mut r = vec![0.0; v.len()];
        let mut i = 0;
        while i < idx.len() {
            let mut j = i;
            while j + 1 < idx.len() && v[idx[j + 1]] == v[idx[i]] {
                j += 1;
            }
            let avg = (i + j) as f64 / 2.0 + 1.0;
            for &k in &idx[i..=j] {
                r[k] = avg;
            }
            i = j + 1;
        }
        r
    };
    let (rx, ry) = (rank(x), rank(y));
    let n = rx.len() as f64;
    let (mx, my) = (rx.iter().sum::<f64>() / n, ry.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in rx.iter().zip(&ry) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
        syy += (b - my) * (b - my);
    }
    if sxx <= 0.0 || syy <= 0.0 {
        return None;
    }
    Some(sxy / (sxx * syy).sqrt())
}

/// A candidate of a query with its labels.
#[derive(Clone, Debug)]
struct Candidate {
    leaf: u32,
    potential: f64,
    exclusive: f64,
    mass: f64,
}

/// A query prepared in the settled scene.
struct Query {
    fruit: u32,
    k: usize,
    d: Vec3,
    u_label: f64,
    before: Render,
    candidates: Vec<Candidate>,
    /// Per ranker: scores aligned with `candidates`.
    scores: Vec<Vec<f64>>,
    /// Pushes: (candidate index, plan).
    plans: Vec<(usize, PushPlan)>,
}

struct SceneWork {
    index: u32,
    sim: SimScene,
    renderer: Renderer,
    queries: Vec<Query>,
    /// Calibrated soft blades (only when the soft leaf model runs).
    soft: Option<super::soft::SoftScene>,
    /// The scene in MuJoCo, settled (only when a MuJoCo model runs).
    #[cfg(feature = "mujoco")]
    mujoco: Option<super::mujoco::MjScene>,
}

impl SceneWork {
    /// How well `model`'s settled scene reproduces the labelled geometry.
    fn settle_report(&self, model: PhysicsModel) -> SettleReport {
        match (model.backend, model.leaf_model) {
            #[cfg(feature = "mujoco")]
            (Backend::Mujoco, _) => self.mujoco.as_ref().map(|m| *m.settle_report()).unwrap_or(self.sim.settle),
            _ => self.sim.settle,
        }
    }
}

/// Loads a scene, settles it and prepares its queries.
fn prepare_scene(
    opts: &PushOptions,
    index: u32,
    rankers: &[Box<dyn Ranker>],
    robot: &Robot,
    cloud_cfg: &crate::cloud::CloudConfig,
) -> Result<SceneWork> {
    let dir = opts.dir.join("scenes").join(scene_dir_name(index));
    let loaded = load_scene(&dir)?;
    let labels = read_labels(&dir, &loaded.file, opts.variant)?;
    let ctx = || format!("scene {index}");
    let sim = SimScene::build(&loaded.scene, robot, &opts.physics).with_context(ctx)?;
    let renderer = Renderer::new(&sim, robot, cloud_cfg);
    let nodes = nodes_from_cloud(&loaded.cloud, &ground_truth_class);
    let seen = crate::dataset::ObservedScene::complete(&loaded.cloud);
    let input = SceneInput { index, loaded: &loaded, labels: &labels, seen: &seen, nodes: &nodes };
    let rankings: Vec<_> = rankers
        .iter()
        .map(|r| r.rank_scene(&input).with_context(|| format!("ranker {}", r.name())))
        .collect::<Result<_>>()?;
    let mut eligible = Vec::new();
    for (fi, f) in labels.fruits.iter().enumerate() {
        for k in 0..K {
            if f.union[k] >= opts.min_union && !f.candidates.is_empty() {
                eligible.push((fi, k));
            }
        }
    }
    if let Some(cap) = opts.queries_per_scene
        && eligible.len() > cap
    {
        let n = eligible.len();
        eligible = (0..cap).map(|i| eligible[i * n / cap]).collect();
    }
    let mut queries = Vec::with_capacity(eligible.len());
    for (fi, k) in eligible {
        let f = &labels.fruits[fi];
        if loaded.scene.organs.get(f.fruit as usize).map(|o| o.class) != Some(OrganClass::Fruit) {
            bail!("scene {index}: labels name fruit {} that the scene does not have", f.fruit);
        }
        if let Some(c) = f
            .candidates
            .iter()
            .find(|c| loaded.scene.organs.get(c.leaf as usize).map(|o| o.class) != Some(OrganClass::Leaf))
        {
            bail!(
                "scene {index}: labels name candidate leaf {} of fruit {} that the scene does not have",
                c.leaf,
                f.fruit
            );
        }
        let d = f.frame.direction(k);
        let candidates: Vec<Candidate> = f
            .candidates
            .iter()
            .map(|c| Candidate {
                leaf: c.leaf,
                potential: c.potential[k] as f64,
                exclusive: c.exclusive[k] as f64,
                mass: c.mass[k] as f64,
            })
            .collect();
        let mut scores = Vec::with_capacity(rankers.len());
        for (r, ranking) in rankers.iter().zip(&rankings) {
            let rk = ranking
                .get(fi)
                .map(|per_k| &per_k[k])
                .with_context(|| format!("ranker {}: scene {index}: no ranking for fruit {}", r.name(), f.fruit))?;
            if rk.scores.len() != candidates.len() {
                bail!(
                    "ranker {}: scene {index} fruit {}: {} scores for {} candidates",
                    r.name(),
                    f.fruit,
                    rk.scores.len(),
                    candidates.len()
                );
            }
            if !rk.scores.iter().any(|s| s.is_finite()) {
                bail!(
                    "ranker {}: names no leaves for scene {index} fruit {} direction {k} ({} candidates, none scored)",
                    r.name(),
                    f.fruit,
                    candidates.len()
                );
            }
            scores.push(rk.scores.clone());
        }
        let before = renderer.render(&sim, &sim.world, f.fruit, d, None).with_context(ctx)?;
        let plans = candidates
            .iter()
            .enumerate()
            .filter_map(|(ci, c)| plan_push(&renderer, &before, f.fruit, d, c.leaf, robot, &opts.push).map(|p| (ci, p)))
            .collect();
        queries.push(Query { fruit: f.fruit, k, d, u_label: f.union[k] as f64, before, candidates, scores, plans });
    }
    Ok(SceneWork {
        index,
        sim,
        renderer,
        queries,
        soft: None,
        #[cfg(feature = "mujoco")]
        mujoco: None,
    })
}

/// Share of `after`'s silhouette newly covered by leaves other than `leaf`.
fn others_into_view(sim: &SimScene, before: &Render, after: &Render, leaf: u32) -> f64 {
    let is_other_leaf =
        |o: u32| o != leaf && sim.scene.organs.get(o as usize).is_some_and(|x| x.class == OrganClass::Leaf);
    let mut had: HashMap<(i32, i32), bool> = HashMap::new();
    let bw = before.view.width.max(1);
    for (i, p) in before.view.pixels.iter().enumerate() {
        if let Some(list) = p {
            let key = ((i % bw) as i32 + before.view.origin_px[0], (i / bw) as i32 + before.view.origin_px[1]);
            had.insert(key, list.iter().any(|&o| is_other_leaf(o)));
        }
    }
    let aw = after.view.width.max(1);
    let mut n = 0u32;
    for (i, p) in after.view.pixels.iter().enumerate() {
        if let Some(list) = p {
            let key = ((i % aw) as i32 + after.view.origin_px[0], (i / aw) as i32 + after.view.origin_px[1]);
            if list.iter().any(|&o| is_other_leaf(o)) && !had.get(&key).copied().unwrap_or(false) {
                n += 1;
            }
        }
    }
    if after.silhouette == 0 { 0.0 } else { n as f64 / after.silhouette as f64 }
}

/// Runs one push with the run's physics model.
fn push_once(
    work: &SceneWork,
    q: &Query,
    ci: usize,
    plan: &PushPlan,
    robot: &Robot,
    params: &PushParams,
    model: PhysicsModel,
) -> Result<TrialRun> {
    let leaf = q.candidates[ci].leaf;
    match (model.backend, model.leaf_model) {
        (Backend::Rapier, LeafModel::Chain) => Ok(execute(&work.sim, robot, plan, params, leaf).trial_run(&work.sim)),
        (Backend::Rapier, LeafModel::Soft) => {
            let soft =
                work.soft.as_ref().with_context(|| format!("scene {}: no soft leaves were prepared", work.index))?;
            Ok(soft.execute(&work.sim, robot, plan, params, leaf, q.fruit))
        }
        #[cfg(feature = "mujoco")]
        (Backend::Mujoco, LeafModel::Chain) => {
            let mj =
                work.mujoco.as_ref().with_context(|| format!("scene {}: no MuJoCo model was prepared", work.index))?;
            Ok(mj.execute(&work.sim, robot, plan, params, leaf))
        }
        (Backend::Mujoco, _) => {
            model.check()?;
            bail!("physics model {} cannot run", model.label())
        }
    }
}

/// Builds what each physics model needs beyond the settled Rapier scene.
fn prepare_models(opts: &PushOptions, work: &mut SceneWork, robot: &Robot, models: &[PhysicsModel]) -> Result<()> {
    for m in models {
        match (m.backend, m.leaf_model) {
            // Calibrating a blade costs about a second, so only the leaves some query pushes
            // become soft (neighbours that are never pushed stay chains; see `soft`).
            (Backend::Rapier, LeafModel::Soft) if work.soft.is_none() => {
                let mut leaves: Vec<u32> =
                    work.queries.iter().flat_map(|q| q.plans.iter().map(|(ci, _)| q.candidates[*ci].leaf)).collect();
                leaves.sort_unstable();
                leaves.dedup();
                work.soft = Some(super::soft::SoftScene::build(&work.sim, &leaves, &opts.soft).context("soft leaves")?);
            }
            #[cfg(feature = "mujoco")]
            (Backend::Mujoco, LeafModel::Chain) if work.mujoco.is_none() => {
                work.mujoco =
                    Some(super::mujoco::MjScene::build(&work.sim, robot, &opts.mujoco).context("MuJoCo model")?);
            }
            _ => {}
        }
    }
    let _ = robot;
    Ok(())
}

/// Runs one push and measures it.
fn run_trial(
    work: &SceneWork,
    q: &Query,
    ci: usize,
    plan: &PushPlan,
    robot: &Robot,
    params: &PushParams,
    model: PhysicsModel,
) -> Result<TrialRow> {
    let run = push_once(work, q, ci, plan, robot, params, model)?;
    measure_trial(work, q, ci, &run)
}

/// Measures a finished push: re-renders the fruit's view with the posed organs.
fn measure_trial(work: &SceneWork, q: &Query, ci: usize, run: &TrialRun) -> Result<TrialRow> {
    let sim = &work.sim;
    let c = &q.candidates[ci];
    let u_before = q.before.union();
    let mut row = TrialRow {
        scene: work.index,
        fruit: q.fruit,
        direction: q.k,
        leaf: c.leaf,
        u_label: q.u_label,
        u_before,
        u_after: u_before,
        gain: 0.0,
        finger_occlusion: 0.0,
        others_into_view: 0.0,
        fruit_displacement_mm: 0.0,
        max_joint_deg: run.max_joint_deg as f64,
        max_impulse: run.max_impulse as f64,
        touched: run.touched,
        potential: c.potential,
        exclusive: c.exclusive,
        mass: c.mass,
        steps: run.steps,
        peak_stress: run.peak_stress.map(|x| x as f64),
        failure: run.failure.clone(),
    };
    if run.failure.is_some() {
        return Ok(row);
    }
    let after = work.renderer.render_posed(sim, &run.posed, q.fruit, q.d, Some(run.robot_pose))?;
    row.u_after = after.union();
    row.gain = u_before - row.u_after;
    row.finger_occlusion = after.robot_share();
    row.others_into_view = others_into_view(sim, &q.before, &after, c.leaf);
    let centroid = |v: &[Vec3]| v.iter().copied().sum::<Vec3>() / v.len().max(1) as f32;
    let settled = sim.posed_vertices(&sim.world, q.fruit);
    let now = run.posed.get(q.fruit as usize).and_then(|p| p.as_deref()).unwrap_or(&settled);
    row.fruit_displacement_mm = ((centroid(now) - centroid(&settled)).length() * 1000.0) as f64;
    Ok(row)
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// Per-query rows of one ranker (`scores` None = the sim-oracle).
fn query_rows(
    name: &str,
    work: &SceneWork,
    q: &Query,
    scores: Option<&[f64]>,
    gains: &HashMap<usize, (f64, f64)>,
) -> QueryRow {
    // gains: candidate index → (gain, u_after) for pushed candidates that did not fail.
    let gain_of = |ci: usize| gains.get(&ci).map(|g| g.0).unwrap_or(0.0);
    let order: Vec<usize> = match scores {
        Some(s) => {
            let rc: Vec<RankedCandidate> = q
                .candidates
                .iter()
                .zip(s)
                .map(|(c, &sc)| RankedCandidate { leaf: c.leaf, gain: c.mass, score: sc })
                .collect();
            predicted_order(&rc)
        }
        None => {
            let rc: Vec<RankedCandidate> = q
                .candidates
                .iter()
                .enumerate()
                .map(|(ci, c)| RankedCandidate { leaf: c.leaf, gain: 0.0, score: gain_of(ci) })
                .collect();
            predicted_order(&rc)
        }
    };
    let picks: Vec<usize> = order.iter().copied().take(3).collect();
    let mut g = [0.0f64; 3];
    let mut best_so_far = f64::NEG_INFINITY;
    for (slot, gk) in g.iter_mut().enumerate() {
        if let Some(&ci) = picks.get(slot) {
            best_so_far = best_so_far.max(gain_of(ci));
        }
        *gk = if best_so_far.is_finite() { best_so_far } else { 0.0 };
    }
    let best = q.candidates.iter().enumerate().map(|(ci, _)| gain_of(ci)).fold(0.0f64, f64::max);
    let u_before = q.before.union();
    let u_after_top1 = picks.first().and_then(|ci| gains.get(ci)).map(|g| g.1).unwrap_or(u_before);
    let pushed: Vec<usize> = {
        let mut v: Vec<usize> = gains.keys().copied().collect();
        v.sort_unstable();
        v
    };
    let gvec: Vec<f64> = pushed.iter().map(|&ci| gain_of(ci)).collect();
    let rho_score = scores.and_then(|s| spearman(&pushed.iter().map(|&ci| s[ci]).collect::<Vec<_>>(), &gvec));
    let label = |f: &dyn Fn(&Candidate) -> f64| {
        spearman(&pushed.iter().map(|&ci| f(&q.candidates[ci])).collect::<Vec<_>>(), &gvec)
    };
    QueryRow {
        scene: work.index,
        fruit: q.fruit,
        direction: q.k,
        ranker: name.to_string(),
        u_label: q.u_label,
        u_before,
        candidates: q.candidates.len(),
        pushed: pushed.len(),
        picks: picks.iter().map(|&ci| q.candidates[ci].leaf).collect(),
        gain: g,
        best_gain: best,
        efficiency: (best >= MIN_BEST_GAIN).then(|| g[0] / best),
        regret: best - g[0],
        u_after_top1,
        success: u_after_top1 < SUCCESS_UNION,
        rho_score,
        rho_labels: [label(&|c| c.exclusive), label(&|c| c.mass), label(&|c| c.potential)],
    }
}

fn summarize(name: &str, rows: &[&QueryRow]) -> SummaryRow {
    let ci = |v: &[f64]| bootstrap_mean_ci95(v, BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED);
    let gain = std::array::from_fn(|k| ci(&rows.iter().map(|r| r.gain[k]).collect::<Vec<_>>()));
    let eff: Vec<f64> = rows.iter().filter_map(|r| r.efficiency).collect();
    let rho: Vec<f64> = rows.iter().filter_map(|r| r.rho_score).collect();
    SummaryRow {
        ranker: name.to_string(),
        queries: rows.len(),
        gain,
        efficiency: ci(&eff),
        efficiency_queries: eff.len(),
        regret: mean(&rows.iter().map(|r| r.regret).collect::<Vec<_>>()),
        success: ci(&rows.iter().map(|r| if r.success { 1.0 } else { 0.0 }).collect::<Vec<_>>()),
        rho_score: mean(&rho),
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
        m.check()?;
    }
    let manifest = read_manifest(&opts.dir)?;
    let rankers = opts.rankers.iter().map(|n| parse_ranker(n)).collect::<Result<Vec<Box<dyn Ranker>>, _>>()?;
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
    let mut queries = Vec::new();
    for (ri, name) in names.iter().enumerate() {
        for (wi, w) in works.iter().enumerate() {
            for (qi, q) in w.queries.iter().enumerate() {
                let scores = q.scores.get(ri).map(|s| s.as_slice());
                queries.push(query_rows(name, w, q, scores, &per_query[wi][qi]));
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
    let settle = works.iter().map(|w| (w.index, w.settle_report(model))).collect();
    Ok(PushOutput { trials, queries, summary, correlations, settle, setup_seconds, trial_seconds, failures })
}

/// One row of `queries.csv`: a [`QueryRow`] with its arrays spread over named columns.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct QueryRecord {
    /// Scene index.
    pub scene: u32,
    /// Fruit id.
    pub fruit: u32,
    /// Direction.
    pub direction: usize,
    /// Ranker name.
    pub ranker: String,
    /// Labelled union.
    #[serde(with = "csv_fields::fixed6")]
    pub u_label: f64,
    /// Settled union.
    #[serde(with = "csv_fields::fixed6")]
    pub u_before: f64,
    /// Candidate leaves.
    pub candidates: usize,
    /// Candidates pushed.
    pub pushed: usize,
    /// Top-3 picks, `;`-joined.
    #[serde(with = "csv_fields::ids")]
    pub picks: Vec<u32>,
    /// gain@1.
    #[serde(with = "csv_fields::fixed6")]
    pub gain1: f64,
    /// gain@2.
    #[serde(with = "csv_fields::fixed6")]
    pub gain2: f64,
    /// gain@3.
    #[serde(with = "csv_fields::fixed6")]
    pub gain3: f64,
    /// Best single-push gain.
    #[serde(with = "csv_fields::fixed6")]
    pub best_gain: f64,
    /// gain@1 / best gain.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub efficiency: Option<f64>,
    /// best − gain@1.
    #[serde(with = "csv_fields::fixed6")]
    pub regret: f64,
    /// U after the top-1 push.
    #[serde(with = "csv_fields::fixed6")]
    pub u_after_top1: f64,
    /// u_after_top1 < 0.25.
    #[serde(with = "csv_fields::bit")]
    pub success: bool,
    /// Spearman ρ of the ranker's scores vs gains.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub rho_score: Option<f64>,
    /// Spearman ρ of the exclusive label vs gains.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub rho_exclusive: Option<f64>,
    /// Spearman ρ of the mass label vs gains.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub rho_mass: Option<f64>,
    /// Spearman ρ of the potential label vs gains.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub rho_potential: Option<f64>,
}

impl From<&QueryRow> for QueryRecord {
    fn from(r: &QueryRow) -> Self {
        Self {
            scene: r.scene,
            fruit: r.fruit,
            direction: r.direction,
            ranker: r.ranker.clone(),
            u_label: r.u_label,
            u_before: r.u_before,
            candidates: r.candidates,
            pushed: r.pushed,
            picks: r.picks.clone(),
            gain1: r.gain[0],
            gain2: r.gain[1],
            gain3: r.gain[2],
            best_gain: r.best_gain,
            efficiency: r.efficiency,
            regret: r.regret,
            u_after_top1: r.u_after_top1,
            success: r.success,
            rho_score: r.rho_score,
            rho_exclusive: r.rho_labels[0],
            rho_mass: r.rho_labels[1],
            rho_potential: r.rho_labels[2],
        }
    }
}

impl From<QueryRecord> for QueryRow {
    fn from(r: QueryRecord) -> Self {
        Self {
            scene: r.scene,
            fruit: r.fruit,
            direction: r.direction,
            ranker: r.ranker,
            u_label: r.u_label,
            u_before: r.u_before,
            candidates: r.candidates,
            pushed: r.pushed,
            picks: r.picks,
            gain: [r.gain1, r.gain2, r.gain3],
            best_gain: r.best_gain,
            efficiency: r.efficiency,
            regret: r.regret,
            u_after_top1: r.u_after_top1,
            success: r.success,
            rho_score: r.rho_score,
            rho_labels: [r.rho_exclusive, r.rho_mass, r.rho_potential],
        }
    }
}

/// One row of `summary.csv`: a [`SummaryRow`], its intervals spread over `_lo`/`_hi` columns,
/// closed by the run's label–gain correlations (the same in every row).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SummaryRecord {
    /// Ranker name.
    pub ranker: String,
    /// Queries.
    pub queries: usize,
    /// Mean gain@1.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub gain1: Option<f64>,
    /// Its 95 % interval, low end.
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
    /// Mean efficiency.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub efficiency: Option<f64>,
    /// Low end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub efficiency_lo: Option<f64>,
    /// High end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub efficiency_hi: Option<f64>,
    /// Queries with a defined efficiency.
    pub efficiency_queries: usize,
    /// Mean regret.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub regret: Option<f64>,
    /// Success rate.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub success: Option<f64>,
    /// Low end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub success_lo: Option<f64>,
    /// High end.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub success_hi: Option<f64>,
    /// Mean per-query ρ of the ranker's scores vs gains.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub rho_score: Option<f64>,
    /// Mean per-query ρ of the exclusive label vs gains.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub rho_exclusive: Option<f64>,
    /// Mean per-query ρ of the mass label.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub rho_mass: Option<f64>,
    /// Mean per-query ρ of the potential label.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub rho_potential: Option<f64>,
    /// ρ of the exclusive label pooled over all pushes.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub rho_exclusive_pooled: Option<f64>,
    /// ρ of the mass label, pooled.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub rho_mass_pooled: Option<f64>,
    /// ρ of the potential label, pooled.
    #[serde(with = "csv_fields::opt_fixed6")]
    pub rho_potential_pooled: Option<f64>,
}

impl SummaryRecord {
    /// The row of one ranker's summary in a run with label correlations `c`.
    pub fn new(r: &SummaryRow, c: &LabelCorrelations) -> Self {
        let mean = |m: Option<MeanInterval>| m.map(|m| m.mean);
        let lo = |m: Option<MeanInterval>| m.map(|m| m.lo);
        let hi = |m: Option<MeanInterval>| m.map(|m| m.hi);
        Self {
            ranker: r.ranker.clone(),
            queries: r.queries,
            gain1: mean(r.gain[0]),
            gain1_lo: lo(r.gain[0]),
            gain1_hi: hi(r.gain[0]),
            gain2: mean(r.gain[1]),
            gain2_lo: lo(r.gain[1]),
            gain2_hi: hi(r.gain[1]),
            gain3: mean(r.gain[2]),
            gain3_lo: lo(r.gain[2]),
            gain3_hi: hi(r.gain[2]),
            efficiency: mean(r.efficiency),
            efficiency_lo: lo(r.efficiency),
            efficiency_hi: hi(r.efficiency),
            efficiency_queries: r.efficiency_queries,
            regret: r.regret,
            success: mean(r.success),
            success_lo: lo(r.success),
            success_hi: hi(r.success),
            rho_score: r.rho_score,
            rho_exclusive: c.per_query[0],
            rho_mass: c.per_query[1],
            rho_potential: c.per_query[2],
            rho_exclusive_pooled: c.pooled[0],
            rho_mass_pooled: c.pooled[1],
            rho_potential_pooled: c.pooled[2],
        }
    }
}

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

/// Writes `trials.csv`, `queries.csv` and `summary.csv` into `out` (created if missing),
/// committed together; an existing file is replaced only when it is the same kind of sgdor CSV.
pub fn write_outputs(out_dir: &Path, out: &PushOutput) -> Result<()> {
    let mut staged = crate::util::staged::StagedFiles::new();
    staged.stage_csv(&out_dir.join("trials.csv"), &trials_csv(&out.trials)?)?;
    staged.stage_csv(&out_dir.join("queries.csv"), &queries_csv(&out.queries)?)?;
    staged.stage_csv(&out_dir.join("summary.csv"), &summary_csv(&out.summary, &out.correlations)?)?;
    staged.commit()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::util::csv_rows::assert_round_trip;

    #[test]
    fn push_rows_round_trip() {
        let t = TrialRow {
            scene: 1,
            fruit: 12,
            direction: 17,
            leaf: 30,
            u_label: 0.5,
            u_before: 0.4375,
            u_after: 0.25,
            gain: 0.1875,
            finger_occlusion: 0.015625,
            others_into_view: 0.0,
            fruit_displacement_mm: 1.25,
            max_joint_deg: 12.5,
            max_impulse: 0.0015,
            touched: true,
            potential: 0.375,
            exclusive: 0.125,
            mass: 0.25,
            steps: 240,
            peak_stress: Some(0.5),
            failure: None,
        };
        let failed =
            TrialRow { failure: Some("blow-up, \"reset\"".into()), peak_stress: None, touched: false, ..t.clone() };
        assert_round_trip(&[t, failed]);
        let q = QueryRow {
            scene: 1,
            fruit: 12,
            direction: 3,
            ranker: "silhouette".into(),
            u_label: 0.5,
            u_before: 0.4375,
            candidates: 6,
            pushed: 4,
            picks: vec![30, 31, 7],
            gain: [0.125, 0.25, 0.25],
            best_gain: 0.3125,
            efficiency: Some(0.4),
            regret: 0.1875,
            u_after_top1: 0.3125,
            success: false,
            rho_score: Some(-0.5),
            rho_labels: [Some(1.0), None, Some(0.25)],
        };
        let records = [QueryRecord::from(&q)];
        assert_round_trip(&records);
        assert_eq!(QueryRow::from(records[0].clone()), q);
        let m = |x: f64| Some(MeanInterval { mean: x, lo: x - 0.125, hi: x + 0.125 });
        let summary = SummaryRow {
            ranker: "random".into(),
            queries: 24,
            gain: [m(0.25), m(0.5), None],
            efficiency: m(0.75),
            efficiency_queries: 20,
            regret: Some(0.0625),
            success: None,
            rho_score: None,
        };
        let c = LabelCorrelations { per_query: [Some(0.5), None, Some(0.25)], queries: [3, 0, 3], pooled: [None; 3] };
        assert_round_trip(&[SummaryRecord::new(&summary, &c), SummaryRecord::default()]);
    }

    #[test]
    fn spearman_handles_ties_and_degenerate_input() {
        assert_eq!(spearman(&[1.0, 2.0, 3.0], &[10.0, 20.0, 30.0]), Some(1.0));
        assert_eq!(spearman(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]), Some(-1.0));
        assert_eq!(spearman(&[1.0, 1.0, 1.0], &[1.0, 2.0, 3.0]), None);
        assert_eq!(spearman(&[1.0, 2.0], &[1.0, 2.0]), None);
        let r = spearman(&[1.0, 2.0, 2.0, 4.0], &[1.0, 3.0, 2.0, 4.0]).unwrap();
        assert!((r - 0.948_683).abs() < 1e-5, "{r}");
    }
}
