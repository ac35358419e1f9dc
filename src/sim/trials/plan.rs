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
use crate::sim::push::{PlanGeometry, PushPlan, plan_push, plan_push_on};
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
        Some(_) => Some(ObservedPlanner::new(&renderer, &seen)?),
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
            Some(planner) => planner.plans(&renderer, &candidates, f.fruit, d, robot, &opts.push).with_context(ctx)?,
        };
        let scores = ranker_scores;
        queries.push(Query { fruit: f.fruit, k, d, u_label: f.union[k] as f64, before, candidates, scores, plans });
    }
    Ok(SceneWork { index, sim, renderer, queries, engines: Vec::new() })
}

/// Farthest an observed leaf point may lie from the observed stem for the nearest one to be
/// taken as the leaf's socket, metres (a petiole base touches its stem; farther, the junction
/// was not seen).
pub const OBSERVED_SOCKET_REACH: f32 = 0.03;

/// Push planning on an observation (`--observation`): the robot plans the contact from what its
/// cameras saw. The fruit's view along d_k is the labels' z-buffer of the observed cloud (each
/// observed instance standing for the organ it maps to, the leaf the robot picked), the leaf's
/// and the fruit's points are the observed ones, and the leaf's socket is where its observed
/// points come nearest the observed stem (none within [`OBSERVED_SOCKET_REACH`]: unknown). A leaf
/// without observed points cannot be planned and is not pushed. The trials themselves run on
/// the ground-truth scene (docs/design.md#what-consumers-see).
struct ObservedPlanner {
    /// The observed cloud voxelised per organ.
    voxels: crate::occlusion::zbuffer::VoxelScene,
    /// Per organ: its observed points.
    points: Vec<Vec<Vec3>>,
    /// Observed stem points.
    stem: Vec<Vec3>,
}

impl ObservedPlanner {
    fn new(renderer: &Renderer, seen: &crate::dataset::ObservedScene<'_>) -> Result<Self> {
        let n = renderer.scene.organs.len();
        let mut cloud = crate::cloud::PointCloud::default();
        let mut points = vec![Vec::new(); n];
        let mut stem = Vec::new();
        let c = &seen.cloud;
        for (i, p) in c.points.iter().enumerate() {
            let q = Vec3::from_array(*p);
            if c.class.get(i) == Some(&OrganClass::Stem.id()) {
                stem.push(q);
            }
            let Some(organ) = seen.organ_of(c.instance[i]) else { continue };
            let Some(list) = points.get_mut(organ as usize) else {
                bail!("observation maps instance {} to organ {organ}, which the scene lacks", c.instance[i]);
            };
            list.push(q);
            cloud.points.push(*p);
            cloud.instance.push(organ);
            cloud.class.push(c.class[i]);
            cloud.shoot.push(0);
        }
        let voxels = crate::occlusion::zbuffer::VoxelScene::new(&renderer.scene, &cloud, renderer.params.voxel_size)?;
        Ok(Self { voxels, points, stem })
    }

    /// The observed socket of `leaf`, if seen.
    fn socket(&self, leaf: u32) -> Option<Vec3> {
        let pts = self.points.get(leaf as usize)?;
        let mut best: Option<(f32, Vec3)> = None;
        for p in pts {
            for s in &self.stem {
                let d2 = p.distance_squared(*s);
                if best.is_none_or(|b| d2 < b.0) {
                    best = Some((d2, *p));
                }
            }
        }
        best.filter(|b| b.0 <= OBSERVED_SOCKET_REACH * OBSERVED_SOCKET_REACH).map(|b| b.1)
    }

    /// Plans of the query's candidates (index into `candidates`, plan).
    fn plans(
        &self,
        renderer: &Renderer,
        candidates: &[Candidate],
        fruit: u32,
        d: Vec3,
        robot: &Robot,
        params: &crate::sim::push::PushParams,
    ) -> Result<Vec<(usize, PushPlan)>> {
        let fruit_points = self.points.get(fruit as usize).map(Vec::as_slice).unwrap_or(&[]);
        if fruit_points.is_empty() {
            return Ok(Vec::new());
        }
        let view =
            crate::occlusion::zbuffer::zbuffer_view_along(&renderer.scene, &self.voxels, &renderer.params, fruit, d)?;
        let s = renderer.params.voxel_size;
        Ok(candidates
            .iter()
            .enumerate()
            .filter_map(|(ci, c)| {
                let leaf_points = self.points.get(c.leaf as usize).map(Vec::as_slice).unwrap_or(&[]);
                let geometry = PlanGeometry { view: &view, leaf_points, fruit_points, socket: self.socket(c.leaf) };
                plan_push_on(&geometry, s, d, c.leaf, robot, params).map(|p| (ci, p))
            })
            .collect())
    }
}
