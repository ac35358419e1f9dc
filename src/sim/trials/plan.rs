//! Planning: a scene loaded and settled, its eligible queries, their candidates, the rankers'
//! scores and the push plans.

use super::*;
use crate::dataset::scene_file::read_labels;
use crate::dataset::{load_scene, scene_dir_name};
use crate::graph::nodes::{ground_truth_class, nodes_from_cloud};
use crate::occlusion::K;
use crate::plant::OrganClass;
use crate::rank::{Ranker, SceneInput};
use crate::sim::engine::Engine;
use crate::sim::measure::{Render, Renderer};
use crate::sim::model::PhysicsModel;
use crate::sim::physics::SimScene;
use crate::sim::push::{PushPlan, plan_push};
use crate::sim::robot::Robot;
use anyhow::{Context, Result, bail};
use parry3d::math::Vec3;

/// A candidate of a query with its labels.
#[derive(Clone, Debug)]
pub(super) struct Candidate {
    pub(super) leaf: u32,
    pub(super) potential: f64,
    pub(super) exclusive: f64,
    pub(super) mass: f64,
}

/// A query prepared in the settled scene.
pub(super) struct Query {
    pub(super) fruit: u32,
    pub(super) k: usize,
    pub(super) d: Vec3,
    pub(super) u_label: f64,
    pub(super) before: Render,
    pub(super) candidates: Vec<Candidate>,
    /// Per ranker: scores aligned with `candidates`.
    pub(super) scores: Vec<Vec<f64>>,
    /// Pushes: (candidate index, plan).
    pub(super) plans: Vec<(usize, PushPlan)>,
}

pub(super) struct SceneWork {
    pub(super) index: u32,
    pub(super) sim: SimScene,
    pub(super) renderer: Renderer,
    pub(super) queries: Vec<Query>,
    /// The engines of the physics models the run prepared, one per model.
    pub(super) engines: Vec<Box<dyn Engine>>,
}

impl SceneWork {
    /// The engine of `model`, if the run prepared it.
    pub(super) fn engine(&self, model: PhysicsModel) -> Result<&dyn Engine> {
        self.engines
            .iter()
            .find(|e| e.model() == model)
            .map(|e| e.as_ref())
            .with_context(|| format!("scene {}: physics model {} was not prepared", self.index, model.label()))
    }
}
/// Loads a scene, settles it and prepares its queries.
pub(super) fn prepare_scene(
    opts: &PushOptions,
    index: u32,
    rankers: &[Box<dyn Ranker>],
    robot: &Robot,
    cloud_cfg: &crate::cloud::CloudConfig,
) -> Result<SceneWork> {
    let dir = opts.dir.join("scenes").join(scene_dir_name(index));
    let loaded = load_scene(&dir)?;
    let mut labels = read_labels(&dir, &loaded.file, opts.variant)?;
    if let Some(name) = &opts.queries_of {
        let other = crate::dataset::ObservedScene::load(&dir, &loaded.cloud, Some(name))?;
        labels = crate::rank::eval::seen_queries(&labels, &other).0;
    }
    let ctx = || format!("scene {index}");
    let sim = SimScene::build(&loaded.scene, robot, &opts.physics).with_context(ctx)?;
    let renderer = Renderer::new(&sim, robot, cloud_cfg);
    let seen = crate::dataset::ObservedScene::load(&dir, &loaded.cloud, opts.observation.as_deref())?;
    // On an observation a fruit it does not show is no query (as in `sgdor eval`).
    let labels = if opts.observation.is_some() { crate::rank::eval::seen_queries(&labels, &seen).0 } else { labels };
    let nodes = nodes_from_cloud(&seen.cloud, &ground_truth_class);
    if nodes.is_empty() {
        // Nothing seen (an observation of views that miss the scene): no query to push.
        return Ok(SceneWork { index, sim, renderer, queries: Vec::new(), engines: Vec::new() });
    }
    let planner = match opts.observation {
        Some(_) => Some(crate::sim::observed_plan::ObservedPlanner::new(&renderer, &seen)?),
        None => None,
    };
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
        let mut ranker_scores = Vec::with_capacity(rankers.len());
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
            let mut scores = rk.scores.clone();
            if opts.observation.is_some() && r.sees_only_the_cloud() {
                // What the cameras did not see cannot be ranked: it ranks last (NaN), as in eval.
                for (s, c) in scores.iter_mut().zip(&candidates) {
                    if !input.observed(c.leaf) {
                        *s = f64::NAN;
                    }
                }
            }
            let any_seen = opts.observation.is_none() || candidates.iter().any(|c| input.observed(c.leaf));
            if any_seen && !scores.iter().any(|s| s.is_finite()) {
                bail!(
                    "ranker {}: names no leaves for scene {index} fruit {} direction {k} ({} candidates, none scored)",
                    r.name(),
                    f.fruit,
                    candidates.len()
                );
            }
            ranker_scores.push(scores);
        }
        let before = renderer.render(&sim, &sim.world, f.fruit, d, None).with_context(ctx)?;
        let plans = match &planner {
            None => candidates
                .iter()
                .enumerate()
                .filter_map(|(ci, c)| {
                    plan_push(&renderer, &before, f.fruit, d, c.leaf, robot, &opts.push).map(|p| (ci, p))
                })
                .collect(),
            Some(planner) => {
                let view = planner.view(&renderer, f.fruit, d).with_context(ctx)?;
                candidates
                    .iter()
                    .enumerate()
                    .filter_map(|(ci, c)| {
                        view.as_ref()
                            .and_then(|v| planner.plan(&renderer, v, f.fruit, d, c.leaf, robot, &opts.push))
                            .map(|p| (ci, p))
                    })
                    .collect()
            }
        };
        let scores = ranker_scores;
        queries.push(Query { fruit: f.fruit, k, d, u_label: f.union[k] as f64, before, candidates, scores, plans });
    }
    Ok(SceneWork { index, sim, renderer, queries, engines: Vec::new() })
}
