//! Typed errors for bad settings, named in the library's own terms.
//!
//! A library entry point that refuses a setting returns a [`SettingError`]: which [`Setting`]
//! (a field of its options struct, in the library's words) and what is wrong with its value.
//! Each rule has one validator, in the library; the edges rename the setting as their users
//! wrote it: the binary by its flag (`--min-union`), the scenario loader by its key
//! (`push.min_union`). [`one_line`] renders an error chain with such a renaming.
//!
//! A name that is not one of a fixed set (a label variant, a backend, a preset) is an
//! [`UnknownName`]; it does not know which setting it was given for, so whoever parses it adds
//! that (clap names the flag, the scenario loader the key).

use std::fmt;

/// A setting of a library entry point, as its options struct calls it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Setting {
    /// [`crate::dataset::GenerateOptions::scenes`].
    Scenes,
    /// [`crate::dataset::GenerateOptions::val_fraction`].
    ValFraction,
    /// Resuming an interrupted run: [`crate::dataset::GenerateOptions::resume`] (which excludes
    /// `force`), `train::TrainOptions::resume` (feature `learn`).
    Resume,
    /// The model a training run starts from (`train::TrainOptions::init`, feature `learn`).
    Init,
    /// The ranker names of an evaluation or a push benchmark (one bad name or none at all).
    Rankers,
    /// [`crate::sim::PushOptions::min_union`].
    MinUnion,
    /// [`crate::sim::PushOptions::queries_per_scene`].
    QueriesPerScene,
    /// [`crate::sim::PushParams::push_distance`].
    PushDistance,
    /// [`crate::sim::PushParams::primitive`].
    Primitive,
    /// [`crate::sim::PushParams::max_push`].
    MaxPush,
    /// [`crate::sim::PushParams::max_force`].
    MaxForce,
    /// [`crate::sim::PushParams::speed`].
    Speed,
    /// [`crate::sim::PushParams::approach_speed`].
    ApproachSpeed,
    /// [`crate::sim::PushParams::standoff`].
    Standoff,
    /// [`crate::sim::PushParams::hold`].
    Hold,
    /// [`crate::sim::PushParams::clearance`].
    Clearance,
    /// [`crate::sim::PhysicsModel::backend`].
    Backend,
    /// [`crate::sim::PhysicsModel::leaf_model`].
    LeafModel,
    /// The physics models of a backend comparison.
    PhysicsModels,
    /// The sweep's shard `(i, n)`.
    Shard,
    /// The sweep's cells run at once.
    Jobs,
    /// The fruit of an occlusion view.
    Fruit,
    /// The direction index of an occlusion view.
    Direction,
    /// [`crate::observe::ObserveOptions::name`].
    ObservationName,
    /// [`crate::observe::ObserveOptions::views`].
    Views,
    /// [`crate::observe::ObserveOptions::camera`].
    Camera,
    /// [`crate::observe::ObserveOptions::segmentation`].
    Segmentation,
    /// The observation a consumer reads instead of the complete cloud
    /// ([`crate::rank::eval::EvalOptions::observation`], training's, prediction's).
    Observation,
}

impl Setting {
    /// The library's name of the setting (its field name).
    pub fn name(self) -> &'static str {
        match self {
            Setting::Scenes => "scenes",
            Setting::ValFraction => "val_fraction",
            Setting::Resume => "resume",
            Setting::Init => "init",
            Setting::Rankers => "rankers",
            Setting::MinUnion => "min_union",
            Setting::QueriesPerScene => "queries_per_scene",
            Setting::PushDistance => "push_distance",
            Setting::Primitive => "primitive",
            Setting::MaxPush => "max_push",
            Setting::MaxForce => "max_force",
            Setting::Speed => "speed",
            Setting::ApproachSpeed => "approach_speed",
            Setting::Standoff => "standoff",
            Setting::Hold => "hold",
            Setting::Clearance => "clearance",
            Setting::Backend => "backend",
            Setting::LeafModel => "leaf_model",
            Setting::PhysicsModels => "models",
            Setting::Shard => "shard",
            Setting::Jobs => "jobs",
            Setting::Fruit => "fruit",
            Setting::Direction => "direction",
            Setting::ObservationName => "name",
            Setting::Views => "views",
            Setting::Camera => "camera",
            Setting::Segmentation => "segmentation",
            Setting::Observation => "observation",
        }
    }
}

impl fmt::Display for Setting {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A setting with a value the library cannot use. Displays as `setting: problem`.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{setting}: {problem}")]
pub struct SettingError {
    /// Which setting.
    pub setting: Setting,
    /// What is wrong with its value (one line, naming the value).
    pub problem: String,
}

impl SettingError {
    /// A refused `setting`.
    pub fn new(setting: Setting, problem: impl Into<String>) -> Self {
        Self { setting, problem: problem.into() }
    }

    /// The message with the setting called `name` (a flag, a scenario key).
    pub fn named(&self, name: &str) -> String {
        format!("{name}: {}", self.problem)
    }
}

/// A name outside a fixed set: `unknown KIND `NAME`; valid: A, B, C`.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown {kind} `{name}`; valid: {}", valid.join(", "))]
pub struct UnknownName {
    /// What was named (`label variant`, `backend`, …).
    pub kind: &'static str,
    /// The name given.
    pub name: String,
    /// The names accepted.
    pub valid: Vec<&'static str>,
}

impl UnknownName {
    /// `name` is not one of `valid`.
    pub fn new(kind: &'static str, name: &str, valid: &[&'static str]) -> Self {
        Self { kind, name: name.to_string(), valid: valid.to_vec() }
    }
}

/// An error chain on one line: every layer's message joined by ": " (as `{:#}` prints it), each
/// [`SettingError`] with its setting called `name(setting)` where that gives a name, and line
/// breaks replaced by spaces.
pub fn one_line(e: &anyhow::Error, name: impl Fn(Setting) -> Option<String>) -> String {
    let parts: Vec<String> = e
        .chain()
        .map(|layer| match layer.downcast_ref::<SettingError>() {
            Some(s) => match name(s.setting) {
                Some(n) => s.named(&n),
                None => s.to_string(),
            },
            None => layer.to_string(),
        })
        .collect();
    parts.join(": ").replace('\n', " ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use anyhow::Context;

    #[test]
    fn one_line_renames_a_setting_inside_a_chain() {
        let e: anyhow::Error =
            Err::<(), _>(SettingError::new(Setting::MinUnion, "1.5 is outside [0, 1]")).context("cell 3").unwrap_err();
        assert_eq!(e.to_string(), "cell 3");
        assert_eq!(format!("{e:#}"), "cell 3: min_union: 1.5 is outside [0, 1]");
        assert_eq!(one_line(&e, |_| None), format!("{e:#}"));
        let flag = |s: Setting| (s == Setting::MinUnion).then(|| "--min-union".to_string());
        assert_eq!(one_line(&e, flag), "cell 3: --min-union: 1.5 is outside [0, 1]");
        let multi = anyhow::anyhow!("two\nlines");
        assert_eq!(one_line(&multi, |_| None), "two lines");
    }

    #[test]
    fn unknown_names_list_the_valid_ones() {
        let e = UnknownName::new("backend", "bullet", &["rapier", "mujoco"]);
        assert_eq!(e.to_string(), "unknown backend `bullet`; valid: rapier, mujoco");
    }
}
