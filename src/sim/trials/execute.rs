//! Execution: the engines a scene's trials need, and one push run and measured.

use super::*;
use crate::sim::engine::{PushTask, build_engine};
use crate::sim::model::{PhysicsModel, TrialRun};
use crate::sim::push::{PushParams, PushPlan};
use crate::sim::robot::Robot;
use anyhow::Result;

/// Runs one push with the run's physics model.
#[allow(clippy::too_many_arguments)]
pub(super) fn push_once(
    work: &SceneWork,
    q: &Query,
    ci: usize,
    plan: &PushPlan,
    robot: &Robot,
    params: &PushParams,
    model: PhysicsModel,
) -> Result<TrialRun> {
    let leaf = q.candidates[ci].leaf;
    let task = PushTask { sim: &work.sim, renderer: &work.renderer, robot, plan, params, leaf, fruit: q.fruit };
    Ok(work.engine(model)?.push(&task))
}

/// Builds the engine of each of `models` for a settled scene (the leaves some query pushes are
/// the ones a soft model makes soft).
pub(super) fn prepare_models(
    opts: &PushOptions,
    work: &mut SceneWork,
    robot: &Robot,
    models: &[PhysicsModel],
) -> Result<()> {
    let mut pushed: Vec<u32> =
        work.queries.iter().flat_map(|q| q.plans.iter().map(|(ci, _)| q.candidates[*ci].leaf)).collect();
    pushed.sort_unstable();
    pushed.dedup();
    for &m in models {
        if work.engines.iter().all(|e| e.model() != m) {
            let engine = build_engine(m, &work.sim, robot, &pushed, &opts.engines)?;
            work.engines.push(engine);
        }
    }
    Ok(())
}

/// Runs one push and measures it.
pub(super) fn run_trial(
    work: &SceneWork,
    q: &Query,
    ci: usize,
    plan: &PushPlan,
    robot: &Robot,
    params: &PushParams,
    model: PhysicsModel,
) -> Result<TrialRow> {
    let run = push_once(work, q, ci, plan, robot, params, model)?;
    measure_trial(work, q, ci, &run, params.primitive)
}
