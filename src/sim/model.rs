//! Which physics engine and which leaf model run a trial, and what every backend hands back.
//!
//! All backends push the *same* plan ([`super::push::plan_push`], computed once in the settled
//! Rapier scene, which reproduces the labelled geometry within a fraction of a millimetre) and
//! are measured by the *same* z-buffer re-render ([`super::measure::Renderer::render_posed`]), so
//! a difference in gain is a difference in the physics, not in the plan or the measurement.
//!
//! * [`Backend::Rapier`] + [`LeafModel::Chain`]: the default (rigid 3-segment leaf chains on
//!   spring-loaded spherical joints, [`super::physics`]).
//! * [`Backend::Rapier`] + [`LeafModel::Soft`]: the blades of the leaves near the fruit become
//!   Rapier soft bodies ([`super::soft`]).
//! * [`Backend::Mujoco`] + [`LeafModel::Chain`]: the same chains translated to MJCF and stepped
//!   by MuJoCo 3.17 ([`super::mujoco`], cargo feature `mujoco`).

use crate::error::{Setting, SettingError, UnknownName};
use parry3d::math::{Pose, Vec3};
use std::fmt;
use std::str::FromStr;

/// The physics engine of a trial.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// rapier3d 0.36.
    #[default]
    Rapier,
    /// MuJoCo 3.17 through mujoco-rs (cargo feature `mujoco`).
    Mujoco,
}

impl Backend {
    /// Every backend, available in this build or not.
    pub const ALL: [Backend; 2] = [Backend::Rapier, Backend::Mujoco];

    /// Name as written on the command line and in scenarios.
    pub fn name(self) -> &'static str {
        match self {
            Backend::Rapier => "rapier",
            Backend::Mujoco => "mujoco",
        }
    }

    /// Whether this build can run the backend.
    pub fn available(self) -> bool {
        match self {
            Backend::Rapier => true,
            Backend::Mujoco => cfg!(feature = "mujoco"),
        }
    }
}

impl fmt::Display for Backend {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Backend {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        Self::ALL
            .into_iter()
            .find(|b| b.name() == s)
            .ok_or_else(|| UnknownName::new("backend", s, &Self::ALL.map(Self::name)))
    }
}

/// How a leaf deforms.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LeafModel {
    /// Petiole, inner and outer blade as rigid segments on angular springs.
    #[default]
    Chain,
    /// The blade as a Rapier soft body (shape matching + bending), attached to the chain's sprung
    /// petiole by default ([`super::soft::Junction`]).
    Soft,
}

impl LeafModel {
    /// Every leaf model.
    pub const ALL: [LeafModel; 2] = [LeafModel::Chain, LeafModel::Soft];

    /// Name as written on the command line and in scenarios.
    pub fn name(self) -> &'static str {
        match self {
            LeafModel::Chain => "chain",
            LeafModel::Soft => "soft",
        }
    }
}

impl fmt::Display for LeafModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for LeafModel {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        Self::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| UnknownName::new("leaf model", s, &Self::ALL.map(Self::name)))
    }
}

/// How MuJoCo's finger follows the planned trajectory (the MuJoCo backend's setting; Rapier's
/// finger is a kinematic body).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum FingerDrive {
    /// A mocap body, teleported to each step's pose (no body velocity in contacts).
    #[default]
    Mocap,
    /// A heavy, gravity-compensated free body: each step its pose is set to the trajectory's and
    /// its velocity to the one that reaches the next pose, like Rapier's kinematic body, so
    /// contact friction sees the finger's motion.
    Driven,
}

impl FingerDrive {
    /// Every finger drive.
    pub const ALL: [FingerDrive; 2] = [FingerDrive::Mocap, FingerDrive::Driven];

    /// Name as written on the command line.
    pub fn name(self) -> &'static str {
        match self {
            FingerDrive::Mocap => "mocap",
            FingerDrive::Driven => "driven",
        }
    }
}

impl FromStr for FingerDrive {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        Self::ALL
            .into_iter()
            .find(|d| d.name() == s)
            .ok_or_else(|| UnknownName::new("finger drive", s, &Self::ALL.map(Self::name)))
    }
}

/// One physics model of the benchmark: an engine with a leaf model. Only the combinations that
/// exist are variants (MuJoCo runs leaf chains only), so an impossible pair cannot be built;
/// [`PhysicsModel::new`] refuses it where the engine and leaf model are chosen separately.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum PhysicsModel {
    /// Rapier with rigid leaf chains (the default).
    #[default]
    RapierChain,
    /// Rapier with soft-body blades on the chains' sprung petioles.
    RapierSoft,
    /// MuJoCo with the same leaf chains (cargo feature `mujoco`).
    MujocoChain,
}

impl PhysicsModel {
    /// Every physics model, whether this build has it or not.
    pub const ALL: [PhysicsModel; 3] = [PhysicsModel::RapierChain, PhysicsModel::RapierSoft, PhysicsModel::MujocoChain];

    /// The labels of the models there are (whether this build has them or not); a bare backend
    /// name also parses, as its chain model.
    pub const LABELS: [&str; 3] = ["rapier-chain", "rapier-soft", "mujoco-chain"];

    /// The model of `backend` with `leaf_model`, if that pair exists and this build runs it.
    pub fn new(backend: Backend, leaf_model: LeafModel) -> Result<Self, SettingError> {
        let m = match (backend, leaf_model) {
            (Backend::Rapier, LeafModel::Chain) => PhysicsModel::RapierChain,
            (Backend::Rapier, LeafModel::Soft) => PhysicsModel::RapierSoft,
            (Backend::Mujoco, LeafModel::Chain) => PhysicsModel::MujocoChain,
            (Backend::Mujoco, LeafModel::Soft) => {
                return Err(SettingError::new(
                    Setting::LeafModel,
                    "soft: soft-body leaves are a Rapier model (MuJoCo runs leaf chains)",
                ));
            }
        };
        m.check_available()?;
        Ok(m)
    }

    /// The engine.
    pub fn backend(self) -> Backend {
        match self {
            PhysicsModel::RapierChain | PhysicsModel::RapierSoft => Backend::Rapier,
            PhysicsModel::MujocoChain => Backend::Mujoco,
        }
    }

    /// The leaf model.
    pub fn leaf_model(self) -> LeafModel {
        match self {
            PhysicsModel::RapierChain | PhysicsModel::MujocoChain => LeafModel::Chain,
            PhysicsModel::RapierSoft => LeafModel::Soft,
        }
    }

    /// Refuses a model whose engine this build lacks.
    pub fn check_available(self) -> Result<(), SettingError> {
        if !self.backend().available() {
            return Err(SettingError::new(
                Setting::Backend,
                format!("{}: this build has no MuJoCo backend (rebuild with `--features mujoco`)", self.backend()),
            ));
        }
        Ok(())
    }

    /// Short label, e.g. `rapier-chain`, used for folder and column names.
    pub fn label(&self) -> String {
        format!("{}-{}", self.backend(), self.leaf_model())
    }

    /// Whether this model runs `primitive`: every model runs both (the push-and-hold controller,
    /// [`super::hold::HoldController`], is one for all engines).
    pub fn runs(self, primitive: super::push::Primitive) -> bool {
        let _ = (self, primitive);
        true
    }

    /// The primitive a run of this model uses unless told: push and hold (every model runs it).
    pub fn default_primitive(self) -> super::push::Primitive {
        if self.runs(super::push::Primitive::Hold) {
            super::push::Primitive::Hold
        } else {
            super::push::Primitive::Sweep
        }
    }

    /// Refuses a model that does not run `primitive`.
    pub fn check_primitive(self, primitive: super::push::Primitive) -> Result<(), SettingError> {
        if self.runs(primitive) {
            return Ok(());
        }
        Err(SettingError::new(Setting::Primitive, format!("{primitive}: {} does not run this primitive", self.label())))
    }

    /// Every physics model this build can run.
    pub fn available() -> Vec<PhysicsModel> {
        Self::ALL.into_iter().filter(|m| m.backend().available()).collect()
    }
}

impl FromStr for PhysicsModel {
    type Err = UnknownName;
    /// Parses a [`PhysicsModel::label`] (`rapier-chain`, `rapier-soft`, `mujoco-chain`), or a
    /// bare backend, meaning its chain model. Whether this build runs it is
    /// [`PhysicsModel::check_available`]'s business.
    fn from_str(label: &str) -> Result<Self, UnknownName> {
        let full = if label.contains('-') { label.to_string() } else { format!("{label}-chain") };
        Self::ALL
            .into_iter()
            .find(|m| m.label() == full)
            .ok_or_else(|| UnknownName::new("physics model", label, &Self::LABELS))
    }
}

/// What one push left behind, whatever ran it.
#[derive(Clone, Debug, Default)]
pub struct TrialRun {
    /// Per organ: its mesh vertices at the end of the hold, `None` if the organ did not move
    /// from its settled pose (the renderer then reuses its settled samples).
    pub posed: Vec<Option<Vec<Vec3>>>,
    /// Robot tip-link pose at the end of the hold.
    pub robot_pose: Pose,
    /// `Some(reason)` if the trial blew up, was unreachable, or the engine reset itself.
    pub failure: Option<String>,
    /// Largest contact impulse between the robot and anything in one step, N·s.
    pub max_impulse: f32,
    /// Largest rotation of the pushed leaf away from its settled pose, degrees: the largest
    /// joint angle for chains, the largest rotation of a blade element's normal for soft leaves.
    pub max_joint_deg: f32,
    /// Whether the robot touched the pushed leaf.
    pub touched: bool,
    /// Steps simulated.
    pub steps: usize,
    /// Soft leaves only: peak edge stress of the pushed leaf relative to its tear threshold (a
    /// leaf-damage proxy; ≥ 1 means the blade would tear).
    pub peak_stress: Option<f32>,
    /// Why the finger stopped.
    pub stop: super::push::StopReason,
    /// Travel of the finger along the sweep direction from its start beside the leaf, metres.
    pub travel: f32,
    /// The pushed leaf's largest joint rotation from its settled pose at the end of the hold,
    /// degrees; `None` where the engine does not track it (soft leaves, MuJoCo).
    pub final_joint_deg: Option<f32>,
    /// Largest contact force of a step (impulse over the step) of the robot on the pushed leaf
    /// (hold primitive) or on anything (sweep), newtons.
    pub peak_force: f32,
    /// Hold primitive: largest contact force of a step of the robot on any other organ (a fruit,
    /// a peduncle, another leaf: it does not stop the push), newtons; 0 for the sweep.
    pub peak_force_other: f32,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_back_and_unknown_names_list_the_valid_ones() {
        for b in Backend::ALL {
            assert_eq!(b.name().parse::<Backend>().unwrap(), b);
        }
        for m in LeafModel::ALL {
            assert_eq!(m.name().parse::<LeafModel>().unwrap(), m);
        }
        for d in FingerDrive::ALL {
            assert_eq!(d.name().parse::<FingerDrive>().unwrap(), d);
        }
        for l in PhysicsModel::LABELS {
            assert_eq!(l.parse::<PhysicsModel>().unwrap().label(), l);
        }
        assert_eq!("mujoco".parse::<PhysicsModel>().unwrap().label(), "mujoco-chain");
        let e = "havok-chain".parse::<PhysicsModel>().unwrap_err().to_string();
        assert_eq!(e, "unknown physics model `havok-chain`; valid: rapier-chain, rapier-soft, mujoco-chain");
        assert_eq!(
            "bullet".parse::<Backend>().unwrap_err().to_string(),
            "unknown backend `bullet`; valid: rapier, mujoco"
        );
    }

    #[test]
    fn soft_leaves_in_mujoco_are_refused_as_a_leaf_model() {
        let e = PhysicsModel::new(Backend::Mujoco, LeafModel::Soft).unwrap_err();
        assert_eq!(e.setting, Setting::LeafModel);
        for m in PhysicsModel::available() {
            assert_eq!(PhysicsModel::new(m.backend(), m.leaf_model()).unwrap(), m);
        }
    }
}
