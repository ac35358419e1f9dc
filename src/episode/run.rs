//! One closed-loop episode: observe, rank, push and hold the top leaf not yet pushed, clip it,
//! measure; until the fruit is revealed or the pushes run out.

use super::state::{Observer, State, current_labels, initial_state, observe};
use super::{EpisodeStop, GREEDY_SIM};
use crate::dataset::LoadedScene;
use crate::graph::nodes::{ground_truth_class, nodes_from_cloud};
use crate::metrics::{RankedCandidate, predicted_order};
use crate::occlusion::SceneLabels;
use crate::rank::{Ranker, SceneInput};
use crate::sim::engine::PushTask;
use crate::sim::measure::Renderer;
use crate::sim::observed_plan::ObservedPlanner;
use crate::sim::physics::SimScene;
use crate::sim::push::{PushParams, PushPlan, StopReason, clip_leaf, plan_push, push_on};
use crate::sim::robot::Robot;
use crate::sim::trials::SUCCESS_UNION;
use anyhow::{Context, Result, bail};
use parry3d::math::Vec3;

/// Who picks the leaf at each step.
#[derive(Clone, Copy)]
pub enum Picker<'a> {
    /// A ranker, called afresh on the current state's observation.
    Ranker(&'a dyn Ranker),
    /// The upper bound: every remaining candidate pushed from the current state, the one that
    /// leaves the least union kept ([`GREEDY_SIM`]).
    GreedySim,
}

impl Picker<'_> {
    /// Name in the outputs.
    pub fn name(&self) -> &str {
        match self {
            Picker::Ranker(r) => r.name(),
            Picker::GreedySim => GREEDY_SIM,
        }
    }
}

/// One scene ready for episodes: the settled simulation, its renderer, the scene as read (the
/// rankers read its records) and its labels.
pub struct EpisodeScene<'a> {
    /// Scene index.
    pub index: u32,
    /// The scene as read from disk (or built by a test).
    pub loaded: &'a LoadedScene,
    /// Labels of the variant that defines the queries.
    pub labels: &'a SceneLabels,
    /// The settled simulation.
    pub sim: &'a SimScene,
    /// Its renderer (the labels' z-buffer on posed geometry).
    pub renderer: &'a Renderer,
    /// The robot.
    pub robot: &'a Robot,
    /// What the rankers see.
    pub observer: &'a Observer,
}

/// One query of an episode: a fruit seen along direction k.
#[derive(Clone, Copy, Debug)]
pub struct EpisodeQuery {
    /// Fruit organ id.
    pub fruit: u32,
    /// Direction index.
    pub k: usize,
}

/// One push of an episode.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    /// 1-based.
    pub step: usize,
    /// The leaf pushed.
    pub leaf: u32,
    /// U before the push.
    pub u_before: f64,
    /// U after it (measured while the finger holds), = `u_before` when the push failed.
    pub u_after: f64,
    /// Peak contact force of the finger on the pushed leaf, newtons.
    pub peak_force_n: f64,
    /// Why the finger stopped (`None` when it did not push).
    pub push_stop: Option<StopReason>,
    /// Why the push did nothing (no plan: the leaf covers nothing of the fruit in view; a
    /// blow-up; unreachable), `None` for a clean push.
    pub failure: Option<String>,
}

/// A finished episode.
#[derive(Clone, Debug)]
pub struct Episode {
    /// Picker name.
    pub ranker: String,
    /// Scene index.
    pub scene: u32,
    /// Fruit id.
    pub fruit: u32,
    /// Direction index.
    pub direction: usize,
    /// The view direction d_k (toward the viewer).
    pub d: Vec3,
    /// U of the settled state.
    pub u_start: f64,
    /// The pushes, in order.
    pub steps: Vec<Step>,
    /// Why it ended.
    pub stop: EpisodeStop,
    /// Per state (the settled one, then after each push): the organs' posed geometry, kept only
    /// when asked for (pictures).
    pub states: Vec<super::picture::StateGeometry>,
}

impl Episode {
    /// U after the last push (the settled U without pushes).
    pub fn u_final(&self) -> f64 {
        self.steps.last().map(|s| s.u_after).unwrap_or(self.u_start)
    }

    /// Whether the fruit was revealed.
    pub fn revealed(&self) -> bool {
        self.stop == EpisodeStop::Revealed
    }

    /// Pushes it took to reveal the fruit, `None` if it was not revealed.
    pub fn pushes_to_reveal(&self) -> Option<usize> {
        self.revealed().then_some(self.steps.len())
    }

    /// The largest peak force over its pushes, newtons.
    pub fn peak_force(&self) -> f64 {
        self.steps.iter().map(|s| s.peak_force_n).fold(0.0, f64::max)
    }
}

/// The outcome of one push from `state`: the state after it (`None` when it failed or had no
/// plan) and its step record; `planner`: plan on the current observation, else on the settled
/// complete geometry.
#[allow(clippy::too_many_arguments)]
fn push_leaf(
    s: &EpisodeScene,
    q: EpisodeQuery,
    d: Vec3,
    params: &PushParams,
    state: &State,
    leaf: u32,
    step: usize,
    planner: Option<&ObservedPlanner>,
) -> Result<(Option<State>, Step)> {
    let u = state.union();
    let mut rec = Step { step, leaf, u_before: u, u_after: u, peak_force_n: 0.0, push_stop: None, failure: None };
    // On an observation the contact is planned from the current observation's points (as
    // `sgdor push --observation` does); otherwise on the settled complete geometry of the leaf,
    // from the pixels it covers in the current view (docs/design.md#closed-loop-episodes).
    let plan = match planner {
        Some(p) => {
            p.view(s.renderer, q.fruit, d)?.and_then(|v| p.plan(s.renderer, &v, q.fruit, d, leaf, s.robot, params))
        }
        None => plan_push(s.renderer, &state.view, q.fruit, d, leaf, s.robot, params),
    };
    let Some(plan): Option<PushPlan> = plan else {
        rec.failure = Some("no plan: the leaf covers nothing of the fruit in view".into());
        return Ok((None, rec));
    };
    let run = push_on(
        &PushTask { sim: s.sim, renderer: s.renderer, robot: s.robot, plan: &plan, params, leaf, fruit: q.fruit },
        state.world.clone(),
    );
    rec.peak_force_n = run.peak_force as f64;
    rec.push_stop = Some(run.stop);
    if let Some(f) = &run.failure {
        rec.failure = Some(f.clone());
        return Ok((None, rec));
    }
    let trial = run.trial_run(s.sim);
    let view = s.renderer.render_posed(s.sim, &trial.posed, q.fruit, d, Some(trial.robot_pose))?;
    rec.u_after = view.union();
    let mut world = run.world;
    clip_leaf(s.sim, &mut world, leaf);
    Ok((Some(State { world, posed: trial.posed, robot_pose: Some(trial.robot_pose), view }), rec))
}

/// The ranker's pick in `state`: its top-ranked candidate not yet pushed among those the
/// current observation shows (`None`: none left). The ranker runs afresh on the state's
/// observation, with the query's labels recomputed on the state (the oracles' values).
fn ranker_pick(
    s: &EpisodeScene,
    q: EpisodeQuery,
    ranker: &dyn Ranker,
    state: &State,
    pushed: &[u32],
) -> Result<Option<(u32, Option<ObservedPlanner>)>> {
    let fruit =
        s.labels.fruit(q.fruit).with_context(|| format!("scene {}: fruit {} is not labelled", s.index, q.fruit))?;
    let cfg = &s.renderer.cloud;
    let sight = observe(s.observer, s.sim, s.loaded, cfg, &s.renderer.robot_mesh, state)?;
    let seen = sight.seen();
    if seen.main_instance(q.fruit).is_none() {
        return Ok(None);
    }
    let labels = current_labels(s.labels, fruit, q.k, s.sim, &state.view);
    let nodes = nodes_from_cloud(&seen.cloud, &ground_truth_class);
    let input = SceneInput { index: s.index, loaded: s.loaded, labels: &labels, seen: &seen, nodes: &nodes };
    let f = &labels.fruits[0];
    let ranking = ranker.rank_query(&input, f, q.k).with_context(|| format!("ranker {}", ranker.name()))?;
    if ranking.scores.len() != f.candidates.len() {
        bail!(
            "ranker {}: scene {} fruit {}: {} scores for {} candidates",
            ranker.name(),
            s.index,
            q.fruit,
            ranking.scores.len(),
            f.candidates.len()
        );
    }
    let cands: Vec<RankedCandidate> = f
        .candidates
        .iter()
        .zip(&ranking.scores)
        .map(|(c, &score)| {
            // A robot cannot push what it does not see: unobserved candidates rank last (NaN),
            // as in `sgdor eval`, for every ranker held to the cloud.
            let score = if ranker.sees_only_the_cloud() && !input.observed(c.leaf) { f64::NAN } else { score };
            RankedCandidate { leaf: c.leaf, gain: 0.0, score }
        })
        .collect();
    let Some(leaf) = predicted_order(&cands)
        .into_iter()
        .map(|i| &cands[i])
        .find(|c| !c.score.is_nan() && !pushed.contains(&c.leaf))
        .map(|c| c.leaf)
    else {
        return Ok(None);
    };
    let planner = match &sight.observed {
        Some(_) => Some(ObservedPlanner::new(s.renderer, &seen)?),
        None => None,
    };
    Ok(Some((leaf, planner)))
}

/// Runs one episode of `picker` on query `q`: at most `max_pushes` pushes from the settled
/// state, stopping once U < [`SUCCESS_UNION`]; `keep_states` keeps every state's posed
/// geometry (for pictures). Rapier chains only (the clip needs the world a push leaves).
pub fn run_episode(
    s: &EpisodeScene,
    q: EpisodeQuery,
    picker: Picker,
    params: &PushParams,
    max_pushes: usize,
    keep_states: bool,
) -> Result<Episode> {
    let fruit =
        s.labels.fruit(q.fruit).with_context(|| format!("scene {}: fruit {} is not labelled", s.index, q.fruit))?;
    let d = fruit.frame.direction(q.k);
    // One trial world for every push the episode may make: the settled plans of the query's
    // candidates decide what local physics simulates (as for the cumulative pushes).
    let before = s.renderer.render(s.sim, &s.sim.world, q.fruit, d, None)?;
    let plans: Vec<(u32, PushPlan)> = fruit
        .candidates
        .iter()
        .filter_map(|c| plan_push(s.renderer, &before, q.fruit, d, c.leaf, s.robot, params).map(|p| (c.leaf, p)))
        .collect();
    let refs: Vec<(u32, &PushPlan)> = plans.iter().map(|(l, p)| (*l, p)).collect();
    let mut state = initial_state(s.sim.trial_world(&refs), before, s.sim.scene.organs.len());
    let mut ep = Episode {
        ranker: picker.name().to_string(),
        scene: s.index,
        fruit: q.fruit,
        direction: q.k,
        d,
        u_start: state.union(),
        steps: Vec::new(),
        stop: EpisodeStop::MaxPushes,
        states: Vec::new(),
    };
    let keep = |ep: &mut Episode, state: &State| {
        if keep_states {
            ep.states.push(super::picture::StateGeometry {
                posed: state.posed.clone(),
                robot_pose: state.robot_pose,
                union: state.union(),
            });
        }
    };
    keep(&mut ep, &state);
    let mut pushed: Vec<u32> = Vec::new();
    loop {
        if state.union() < SUCCESS_UNION {
            ep.stop = EpisodeStop::Revealed;
            break;
        }
        if ep.steps.len() >= max_pushes {
            ep.stop = EpisodeStop::MaxPushes;
            break;
        }
        let step = ep.steps.len() + 1;
        let outcome = match picker {
            Picker::Ranker(r) => match ranker_pick(s, q, r, &state, &pushed)? {
                Some((leaf, planner)) => Some(push_leaf(s, q, d, params, &state, leaf, step, planner.as_ref())?),
                None => None,
            },
            Picker::GreedySim => {
                // Every remaining candidate from the current state; the least U after wins
                // (ties: the lower leaf id, the candidates' order). Pushes with no plan or a
                // failure are not candidates of the bound.
                let mut best: Option<(Option<State>, Step)> = None;
                for c in &fruit.candidates {
                    if pushed.contains(&c.leaf) {
                        continue;
                    }
                    let (next, rec) = push_leaf(s, q, d, params, &state, c.leaf, step, None)?;
                    if next.is_none() {
                        continue;
                    }
                    if best.as_ref().is_none_or(|b| rec.u_after < b.1.u_after) {
                        best = Some((next, rec));
                    }
                }
                best
            }
        };
        let Some((next, rec)) = outcome else {
            ep.stop = EpisodeStop::NoCandidate;
            break;
        };
        pushed.push(rec.leaf);
        ep.steps.push(rec);
        if let Some(n) = next {
            state = n;
        }
        keep(&mut ep, &state);
    }
    Ok(ep)
}
