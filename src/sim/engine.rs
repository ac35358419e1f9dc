//! One interface to the engines that run a push: [`Engine`], implemented by Rapier's leaf chains
//! ([`RapierChain`]), Rapier's soft blades ([`super::soft::SoftScene`]) and MuJoCo's chains
//! ([`super::mujoco::MjScene`]). [`build_engine`] prepares the one a [`PhysicsModel`] names for a
//! settled scene; the trials then only call [`Engine::push`] and [`Engine::settle_report`].

use super::model::{PhysicsModel, TrialRun};
use super::physics::{SettleReport, SimScene};
use super::push::{PushParams, PushPlan, execute};
use super::robot::Robot;
use anyhow::{Context, Result};

/// A physics engine prepared for one settled scene.
pub trait Engine: Send + Sync {
    /// The physics model this engine runs.
    fn model(&self) -> PhysicsModel;

    /// How well this engine's settled scene reproduces the labelled geometry.
    fn settle_report(&self, sim: &SimScene) -> SettleReport;

    /// Runs `plan` pushing `leaf` for `fruit` from the settled state and reports what it left.
    fn push(&self, sim: &SimScene, robot: &Robot, plan: &PushPlan, params: &PushParams, leaf: u32, fruit: u32)
    -> TrialRun;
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

    fn push(
        &self,
        sim: &SimScene,
        robot: &Robot,
        plan: &PushPlan,
        params: &PushParams,
        leaf: u32,
        _fruit: u32,
    ) -> TrialRun {
        execute(sim, robot, plan, params, leaf).trial_run(sim)
    }
}

impl Engine for super::soft::SoftScene {
    fn model(&self) -> PhysicsModel {
        PhysicsModel::RapierSoft
    }

    fn settle_report(&self, sim: &SimScene) -> SettleReport {
        sim.settle
    }

    fn push(
        &self,
        sim: &SimScene,
        robot: &Robot,
        plan: &PushPlan,
        params: &PushParams,
        leaf: u32,
        fruit: u32,
    ) -> TrialRun {
        self.execute(sim, robot, plan, params, leaf, fruit)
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

    fn push(
        &self,
        sim: &SimScene,
        robot: &Robot,
        plan: &PushPlan,
        params: &PushParams,
        leaf: u32,
        _fruit: u32,
    ) -> TrialRun {
        self.execute(sim, robot, plan, params, leaf)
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
