//! One interface to the engines that run a push: [`Engine`], implemented by Rapier's leaf chains
//! ([`RapierChain`]), Rapier's soft blades ([`super::soft::SoftScene`]) and MuJoCo's chains
//! ([`super::mujoco::MjScene`]). [`build_engine`] prepares the one a [`PhysicsModel`] names for a
//! settled scene; the trials then only call [`Engine::push`] and [`Engine::settle_report`].

use super::measure::Renderer;
use super::model::{PhysicsModel, TrialRun};
use super::physics::World;
use super::physics::{SettleReport, SimScene};
#[cfg(feature = "mujoco")]
use super::push::Primitive;
use super::push::{PushParams, PushPlan, clip_leaf, execute_primitive, push_on};
use super::robot::Robot;
use anyhow::{Context, Result};
use std::any::Any;
use std::sync::Arc;

/// A physics engine prepared for one settled scene.
pub trait Engine: Send + Sync {
    /// The physics model this engine runs.
    fn model(&self) -> PhysicsModel;

    /// How well this engine's settled scene reproduces the labelled geometry.
    fn settle_report(&self, sim: &SimScene) -> SettleReport;

    /// Runs `task` from the settled state and reports what it left.
    fn push(&self, task: &PushTask) -> TrialRun;

    /// The state the cumulative runs of a query for `fruit` start from (`pushes`: every push the
    /// query plans, leaf and plan).
    fn cumulative_root(&self, sim: &SimScene, fruit: u32, pushes: &[(u32, &PushPlan)]) -> Result<CumulativeState>;

    /// One push of a cumulative run: runs `task` from `state` (one this engine made) and clips
    /// the pushed leaf where the push left it (an idealised second effector,
    /// docs/design.md#cumulative-pushes); the run, and the state after it, `None` where the push
    /// failed.
    fn push_from(&self, state: &CumulativeState, task: &PushTask) -> (TrialRun, Option<CumulativeState>);
}

/// The run of a cumulative push handed a state another engine made.
fn foreign_state(engine: &str) -> (TrialRun, Option<CumulativeState>) {
    (TrialRun { failure: Some(format!("not a {engine} state")), ..Default::default() }, None)
}

/// An engine's state between the pushes of a cumulative run (what the earlier pushes left, their
/// leaves clipped), opaque to the trials: each engine reads back its own (a Rapier `World`, a
/// MuJoCo [`super::mujoco::MjState`]).
pub type CumulativeState = Arc<dyn Any + Send + Sync>;

/// One push to run: the settled scene, its renderer (for the hold primitive's stop check), the
/// robot, the plan and its settings, the pushed leaf and the fruit it is pushed for.
#[derive(Clone, Copy)]
pub struct PushTask<'a> {
    /// The settled scene.
    pub sim: &'a SimScene,
    /// Its renderer.
    pub renderer: &'a Renderer,
    /// The robot.
    pub robot: &'a Robot,
    /// The plan.
    pub plan: &'a PushPlan,
    /// Push settings (primitive included).
    pub params: &'a PushParams,
    /// The pushed leaf.
    pub leaf: u32,
    /// The fruit.
    pub fruit: u32,
}

/// Rapier with rigid leaf chains: the settled world of [`SimScene`] itself, cloned per push.
#[derive(Clone, Copy, Debug, Default)]
pub struct RapierChain;

impl Engine for RapierChain {
    fn model(&self) -> PhysicsModel {
        PhysicsModel::RapierChain
    }

    fn settle_report(&self, sim: &SimScene) -> SettleReport {
        sim.settle
    }

    fn push(&self, t: &PushTask) -> TrialRun {
        execute_primitive(t).trial_run(t.sim)
    }

    fn cumulative_root(&self, sim: &SimScene, _fruit: u32, pushes: &[(u32, &PushPlan)]) -> Result<CumulativeState> {
        Ok(Arc::new(sim.trial_world(pushes)))
    }

    fn push_from(&self, state: &CumulativeState, t: &PushTask) -> (TrialRun, Option<CumulativeState>) {
        let Some(world) = state.downcast_ref::<World>() else { return foreign_state("Rapier") };
        let run = push_on(t, world.clone());
        let trial = run.trial_run(t.sim);
        if run.failure.is_some() {
            return (trial, None);
        }
        let mut world = run.world;
        clip_leaf(t.sim, &mut world, t.leaf);
        (trial, Some(Arc::new(world)))
    }
}

impl Engine for super::soft::SoftScene {
    fn model(&self) -> PhysicsModel {
        PhysicsModel::RapierSoft
    }

    fn settle_report(&self, sim: &SimScene) -> SettleReport {
        sim.settle
    }

    fn push(&self, t: &PushTask) -> TrialRun {
        self.execute_primitive(t)
    }

    fn cumulative_root(&self, sim: &SimScene, fruit: u32, pushes: &[(u32, &PushPlan)]) -> Result<CumulativeState> {
        let leaves: Vec<u32> = pushes.iter().map(|(l, _)| *l).collect();
        Ok(Arc::new(self.cumulative_root(sim, fruit, &leaves)?))
    }

    fn push_from(&self, state: &CumulativeState, t: &PushTask) -> (TrialRun, Option<CumulativeState>) {
        let Some(state) = state.downcast_ref::<super::soft::SoftState>() else { return foreign_state("soft-leaf") };
        let (run, end) = self.push_cumulative(state, t);
        (run, end.map(|s| Arc::new(s) as CumulativeState))
    }
}

#[cfg(feature = "mujoco")]
impl Engine for super::mujoco::MjScene {
    fn model(&self) -> PhysicsModel {
        PhysicsModel::MujocoChain
    }

    fn settle_report(&self, _sim: &SimScene) -> SettleReport {
        *self.settle_report()
    }

    fn push(&self, t: &PushTask) -> TrialRun {
        match t.params.primitive {
            Primitive::Sweep => self.execute(t.sim, t.robot, t.plan, t.params, t.leaf),
            Primitive::Hold => self.execute_hold(t),
        }
    }

    fn cumulative_root(&self, _sim: &SimScene, _fruit: u32, _pushes: &[(u32, &PushPlan)]) -> Result<CumulativeState> {
        Ok(Arc::new(self.settled_state()))
    }

    fn push_from(&self, state: &CumulativeState, t: &PushTask) -> (TrialRun, Option<CumulativeState>) {
        let Some(state) = state.downcast_ref::<super::mujoco::MjState>() else { return foreign_state("MuJoCo") };
        let (run, end, _) = self.push_cumulative(state, t);
        let end = end.map(|mut s| {
            self.clip(t.sim, &mut s, t.leaf);
            Arc::new(s) as CumulativeState
        });
        (run, end)
    }
}

/// Settings of the engines beyond the settled Rapier scene.
#[derive(Clone, Debug, Default)]
pub struct EngineOptions {
    /// Soft-leaf settings.
    pub soft: super::soft::SoftOptions,
    /// MuJoCo settings.
    #[cfg(feature = "mujoco")]
    pub mujoco: super::mujoco::MjOptions,
}

/// Prepares `model`'s engine for the settled scene `sim`; `pushed` are the leaves some trial
/// pushes (calibrating a soft blade costs about a second, so only those become soft; neighbours
/// that are never pushed stay chains, see [`super::soft`]).
pub fn build_engine(
    model: PhysicsModel,
    sim: &SimScene,
    robot: &Robot,
    pushed: &[u32],
    opts: &EngineOptions,
) -> Result<Box<dyn Engine>> {
    let _ = (robot, opts);
    Ok(match model {
        PhysicsModel::RapierChain => Box::new(RapierChain),
        PhysicsModel::RapierSoft => {
            Box::new(super::soft::SoftScene::build(sim, pushed, &opts.soft).context("soft leaves")?)
        }
        #[cfg(feature = "mujoco")]
        PhysicsModel::MujocoChain => {
            Box::new(super::mujoco::MjScene::build(sim, robot, &opts.mujoco).context("MuJoCo model")?)
        }
        #[cfg(not(feature = "mujoco"))]
        PhysicsModel::MujocoChain => {
            model.check_available()?;
            anyhow::bail!("this build has no MuJoCo backend")
        }
    })
}
