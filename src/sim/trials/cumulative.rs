//! Cumulative top-k pushes: a ranker's first k picks pushed in order on one world, each pushed
//! leaf clipped where its push left it ([`clip_leaf`]: an idealised second effector) while the
//! finger goes on to the next; the view is measured after each push. The sim-oracle is greedy:
//! at step j it tries every remaining candidate from the state its first j − 1 pushes left and
//! keeps the one that leaves the least union (docs/design.md#cumulative-pushes).
//!
//! Every engine hands a state from one push to the next and clips a leaf
//! ([`crate::sim::engine::Engine::push_from`]): Rapier's chains fix the leaf's segments, MuJoCo's
//! lock its joints, soft leaves fix the petiole and pin every blade particle.

use super::*;
use crate::sim::engine::{CumulativeState, Engine, PushTask};
use crate::sim::push::PushParams;
use crate::sim::robot::Robot;
use anyhow::Result;

/// One query's cumulative results.
#[derive(Clone, Debug, Default)]
pub(super) struct QueryCumulative {
    /// U after each pushed prefix of a pick sequence (candidate indices, in push order).
    pub(super) u_after: HashMap<Vec<usize>, f64>,
    /// The sim-oracle's greedy picks (candidate indices, at most 3).
    pub(super) greedy: Vec<usize>,
}

impl QueryCumulative {
    /// gain@1..3 of the pick sequence `picks` from U before `u_before`: a prefix the run did not
    /// push keeps the union of the prefix before it.
    pub(super) fn gains(&self, picks: &[usize], u_before: f64) -> [Option<f64>; 3] {
        let mut u = u_before;
        std::array::from_fn(|k| {
            if k < picks.len()
                && let Some(&after) = self.u_after.get(&picks[..=k])
            {
                u = after;
            }
            Some(u_before - u)
        })
    }
}

/// The state after one push of `ci` from `world`, with the union it leaves; `None` where the
/// candidate has no plan (it covers nothing in view, so it is not pushed) or the push failed
/// (the run then goes on from `world`, as if the push had not happened).
#[allow(clippy::too_many_arguments)]
fn push_from(
    work: &SceneWork,
    engine: &dyn Engine,
    q: &Query,
    robot: &Robot,
    params: &PushParams,
    state: &CumulativeState,
    ci: usize,
) -> Result<Option<(CumulativeState, f64)>> {
    let Some((_, plan)) = q.plans.iter().find(|(c, _)| *c == ci) else { return Ok(None) };
    let leaf = q.candidates[ci].leaf;
    let task = PushTask { sim: &work.sim, renderer: &work.renderer, robot, plan, params, leaf, fruit: q.fruit };
    let (trial, next) = engine.push_from(state, &task);
    let Some(next) = next.filter(|_| trial.failure.is_none()) else { return Ok(None) };
    let after = work.renderer.render_posed(&work.sim, &trial.posed, q.fruit, q.d, Some(trial.robot_pose))?;
    Ok(Some((next, after.union())))
}

/// Runs every pick sequence of `sequences` (candidate indices, at most 3 each) cumulatively, each
/// shared prefix once, and the sim-oracle's greedy sequence starting from `greedy_first` (its
/// best single push). Costs one push per distinct prefix, plus (C − 1) + (C − 2) pushes for the
/// greedy steps 2 and 3 over the C pushed candidates (the greedy first pick is chosen from the
/// single-push trials' gains, but the pushes of length-1 prefixes are run again here: the
/// single-push trials do not keep their worlds).
///
/// Every sequence starts from one state made for all the query's planned pushes
/// ([`Engine::cumulative_root`]; for Rapier the trial world of
/// [`crate::sim::physics::SimScene::trial_world`], in candidate order: the union of what any
/// of the query's cumulative runs may push).
pub(super) fn cumulative_query(
    work: &SceneWork,
    engine: &dyn Engine,
    q: &Query,
    robot: &Robot,
    params: &PushParams,
    sequences: &[Vec<usize>],
    greedy_first: Option<usize>,
) -> Result<QueryCumulative> {
    let pushes: Vec<(u32, &crate::sim::push::PushPlan)> =
        q.plans.iter().map(|(ci, p)| (q.candidates[*ci].leaf, p)).collect();
    let root = engine.cumulative_root(&work.sim, q.fruit, &pushes)?;
    let u0 = q.before.union();
    let mut out = QueryCumulative::default();
    // Worlds after the prefixes of length 1 and 2 (a prefix of length 3 ends a sequence).
    let mut worlds: HashMap<Vec<usize>, CumulativeState> = HashMap::new();
    let step = |prefix: &[usize],
                worlds: &mut HashMap<Vec<usize>, CumulativeState>,
                out: &mut QueryCumulative|
     -> Result<()> {
        if out.u_after.contains_key(prefix) {
            return Ok(());
        }
        let Some((last, head)) = prefix.split_last() else { return Ok(()) };
        let (from, u_from) = if head.is_empty() { (&root, u0) } else { (&worlds[head], out.u_after[head]) };
        let (world, u) = match push_from(work, engine, q, robot, params, from, *last)? {
            Some(next) => next,
            None => (from.clone(), u_from),
        };
        out.u_after.insert(prefix.to_vec(), u);
        if prefix.len() < 3 {
            worlds.insert(prefix.to_vec(), world);
        }
        Ok(())
    };
    for seq in sequences {
        for j in 1..=seq.len().min(3) {
            step(&seq[..j], &mut worlds, &mut out)?;
        }
    }
    if let Some(first) = greedy_first {
        let mut seq = vec![first];
        step(&seq, &mut worlds, &mut out)?;
        while seq.len() < 3 {
            let mut best: Option<(usize, f64)> = None;
            for (ci, _) in &q.plans {
                if seq.contains(ci) {
                    continue;
                }
                let mut next = seq.clone();
                next.push(*ci);
                step(&next, &mut worlds, &mut out)?;
                let u = out.u_after[&next];
                if best.is_none_or(|b| u < b.1) {
                    best = Some((*ci, u));
                }
            }
            match best {
                Some((ci, _)) => seq.push(ci),
                None => break,
            }
        }
        out.greedy = seq;
    }
    Ok(out)
}
