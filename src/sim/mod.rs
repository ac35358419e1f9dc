//! Stage 7: the push benchmark. A generated row becomes a Rapier world with compliant leaves
//! and a URDF robot finger; the finger pushes the leaves a ranker put first for a fruit and
//! direction, and the fruit's view is re-rendered with the labels' z-buffer to measure how much
//! more of it the robot sees.
//!
//! One file per concept:
//! * [`physics`]: scene → physics (bodies, joints, collision groups, settling);
//! * [`model`]: the physics models (engine and leaf model), and what every engine hands back;
//! * [`engine`]: the one interface of the engines ([`Engine`]) and how each is prepared;
//! * [`leaf`]: leaf chains (segments from mesh part codes, masses, spring constants);
//! * [`robot`]: URDF robots (tip collider, TCP, kinematic mount or gantry);
//! * [`push`]: the push primitive (plan, kinematic trajectory, blow-up detection);
//! * [`hold`]: the push-and-hold controller every engine runs (path, stop check, re-approach);
//! * [`mujoco`] (cargo feature `mujoco`): the same scene as MJCF, stepped by MuJoCo 3.17;
//! * [`soft`]: soft-body leaves (blade calibration against the chain's sag, soft trials);
//! * [`measure`]: the z-buffer re-render of posed geometry (U before/after, finger occlusion);
//! * [`trials`]: queries, rankers, trials, per-query metrics and summaries;
//! * [`compare`]: the same trials under several physics models, and their agreement;
//! * [`push_labels`]: push-outcome labels, the single-push trials' gains stored per scene.

pub mod compare;
pub mod engine;
pub mod hold;
pub mod leaf;
pub mod local;
pub mod measure;
pub mod model;
#[cfg(feature = "mujoco")]
pub mod mujoco;
pub mod observed_plan;
pub mod physics;
pub mod push;
pub mod push_labels;
pub mod robot;
pub mod soft;
pub mod trials;

pub use engine::{Engine, EngineOptions, PushTask, RapierChain, build_engine};
pub use model::{Backend, FingerDrive, LeafModel, PhysicsModel, TrialRun};
pub use physics::{PhysicsOptions, SettleReport, SimScene};
pub use push::{Primitive, PushParams, PushPlan, StopReason};
pub use robot::Robot;
pub use trials::{PushOptions, PushOutput, run_push};
