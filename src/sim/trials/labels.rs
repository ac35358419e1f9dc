//! The single-push trials of one scene on their own, for the push-outcome labels
//! (`sim::push_labels`): the benchmark's own preparation ([`prepare_scene`], [`prepare_models`])
//! and trials ([`run_trial`]), with no ranker, so that a label is the gain the benchmark measures
//! for the same push, bit for bit.

use super::*;
use crate::cloud::CloudConfig;

/// One scene's push queries and single-push trials.
pub(crate) struct SceneTrials {
    /// Per push query: (fruit, direction, union of the settled re-render), in the labels' order.
    pub(crate) queries: Vec<(u32, usize, f64)>,
    /// Every trial: query by query, candidates in ascending leaf id (the benchmark's order).
    pub(crate) trials: Vec<TrialRow>,
}

/// Loads and settles scene `index` as the benchmark does with `opts` (its rankers are not
/// used), and runs every single-push trial of every query with `opts.model`, in parallel.
pub(crate) fn scene_single_pushes(
    opts: &PushOptions,
    index: u32,
    robot: &Robot,
    cloud_cfg: &CloudConfig,
) -> Result<SceneTrials> {
    let mut w = prepare_scene(opts, index, &[], robot, cloud_cfg)?;
    prepare_models(opts, &mut w, robot, &[opts.model]).with_context(|| format!("scene {index}"))?;
    let jobs: Vec<(usize, usize)> =
        w.queries.iter().enumerate().flat_map(|(qi, q)| (0..q.plans.len()).map(move |pi| (qi, pi))).collect();
    let trials = jobs
        .par_iter()
        .map(|&(qi, pi)| {
            let q = &w.queries[qi];
            let (ci, plan) = &q.plans[pi];
            run_trial(&w, q, *ci, plan, robot, &opts.push, opts.model).with_context(|| {
                format!("scene {} fruit {} direction {} leaf {}", w.index, q.fruit, q.k, q.candidates[*ci].leaf)
            })
        })
        .collect::<Result<Vec<TrialRow>>>()?;
    let queries = w.queries.iter().map(|q| (q.fruit, q.k, q.before.union())).collect();
    Ok(SceneTrials { queries, trials })
}
