//! `sgdor push` and `sgdor compare-backends`: the push benchmark under one physics model, or the
//! same trials under several.

use super::{label_variant, one_of, physics_model};
use anyhow::Result;
use clap::Args;
use sgdor::dataset::SplitChoice;
use sgdor::occlusion::LabelVariant;
use sgdor::report::plots::draw_comparison;
use sgdor::sim::compare::{compare_models, comparison_table, write_comparison};
use sgdor::sim::push::{DEFAULT_MAX_FORCE, Primitive};
use sgdor::sim::robot::DEFAULT_TIP_LINK;
use sgdor::sim::trials::{run_push, summary_table, write_outputs};
use sgdor::sim::{Backend, FingerDrive, LeafModel, PhysicsModel, PushOptions, PushParams};
use std::path::PathBuf;

/// Which trials to run and how to push: the flags `sgdor push` and `sgdor compare-backends`
/// share.
#[derive(Args)]
pub struct TrialArgs {
    /// Dataset folder.
    dir: PathBuf,
    /// Ranker: oracle-mass, oracle-exclusive, random[:SEED], nearest, frontal, silhouette[:N],
    /// csv:PATH, model:PATH (repeatable).
    #[arg(long = "ranker", required = true)]
    rankers: Vec<String>,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// At most N queries per scene (evenly spaced over its eligible ones; default all).
    #[arg(long)]
    queries: Option<usize>,
    /// At most N scenes of the split (the first ones; default all).
    #[arg(long)]
    scenes: Option<usize>,
    /// Scenes to push in.
    #[arg(long, default_value = "all", value_parser = one_of::<SplitChoice>(SplitChoice::ALL.map(|s| s.name())))]
    split: SplitChoice,
    /// Labels defining the queries.
    #[arg(long, default_value = "zbuf", value_parser = label_variant())]
    variant: LabelVariant,
    /// Queries need a labelled union of at least this.
    #[arg(long, default_value_t = 0.3)]
    min_union: f32,
    /// Robot URDF (default: the bundled robots/finger.urdf).
    #[arg(long)]
    robot: Option<PathBuf>,
    /// Name of the robot's tip link.
    #[arg(long, default_value = DEFAULT_TIP_LINK)]
    tip_link: String,
    /// Push primitive: hold (push and hold until the leaf clears the fruit in view, the force
    /// limit or --max-push stops it; the default, for every physics model) or sweep (v1: a
    /// straight sweep of --push-distance).
    #[arg(long, value_parser = one_of::<Primitive>(Primitive::ALL.map(|p| p.name())))]
    primitive: Option<Primitive>,
    /// Hold primitive: longest travel of the finger from its start beside the leaf, metres.
    #[arg(long, default_value_t = 0.15)]
    max_push: f32,
    /// Hold primitive: the finger stops when its contact force exceeds this, newtons (a
    /// leaf-safety limit).
    #[arg(long, default_value_t = DEFAULT_MAX_FORCE)]
    max_force: f32,
    /// Sweep primitive: sweep length past the target point, metres.
    #[arg(long, default_value_t = 0.06)]
    push_distance: f32,
    /// Sweep speed, m/s.
    #[arg(long, default_value_t = 0.15)]
    speed: f32,
    /// Hold time before measuring, seconds.
    #[arg(long, default_value_t = 0.25)]
    hold: f32,
    /// MuJoCo only: how its finger follows the trajectory: mocap (teleported body, MuJoCo's
    /// usual way) or driven (a heavy body given the trajectory's velocity each step, as Rapier's
    /// kinematic finger).
    #[arg(long, default_value = "mocap", value_parser = finger_drive())]
    mujoco_finger: FingerDrive,
    /// Rapier chains: simulate only what a push can reach once it reaches a large settled island
    /// (bodies out of reach frozen; off by default: on greenhouse scenes a few gains differ from
    /// the whole scene's, docs/design.md#local-physics).
    #[arg(long)]
    local_physics: bool,
    /// Observation the rankers see and the pushes are planned on (scenes/NNNNN/observed/NAME/,
    /// made by `sgdor observe`; default: the complete clouds). Fruits it does not show are no
    /// queries; unobserved leaves rank last and are not pushed. The trials run on the ground-truth
    /// scene.
    #[arg(long, value_name = "NAME")]
    observation: Option<String>,
    /// Push only the queries of the fruits observation NAME shows, whatever the rankers see
    /// (e.g. the complete clouds on the queries of `--observation aisle`).
    #[arg(long, value_name = "NAME")]
    queries_of: Option<String>,
}

/// [`one_of`] over MuJoCo's finger drives.
pub(super) fn finger_drive() -> impl clap::builder::TypedValueParser<Value = FingerDrive> {
    one_of(FingerDrive::ALL.map(|d| d.name()))
}

/// Refuses a finger drive other than the default in a build without MuJoCo (where it would be
/// silently ignored).
pub(super) fn check_finger(finger: FingerDrive) -> Result<()> {
    if !cfg!(feature = "mujoco") && finger != FingerDrive::default() {
        anyhow::bail!(
            "--mujoco-finger {}: this build has no MuJoCo backend (rebuild with `--features mujoco`)",
            finger.name()
        );
    }
    Ok(())
}

impl TrialArgs {
    /// The library options these flags select (physics model: the default; primitive: the
    /// one named, else `default_primitive`).
    fn options(&self, default_primitive: Primitive) -> Result<PushOptions> {
        let mut o = PushOptions::new(self.dir.clone(), self.rankers.clone());
        o.split = self.split;
        o.variant = self.variant;
        o.scenes = self.scenes;
        o.queries_per_scene = self.queries;
        o.min_union = self.min_union;
        o.robot = self.robot.clone();
        o.tip_link = self.tip_link.clone();
        o.push = PushParams {
            primitive: self.primitive.unwrap_or(default_primitive),
            max_push: self.max_push,
            max_force: self.max_force,
            push_distance: self.push_distance,
            speed: self.speed,
            hold: self.hold,
            ..PushParams::default()
        };
        if self.local_physics {
            o.physics.local = sgdor::sim::local::LocalPhysics::on();
        }
        check_finger(self.mujoco_finger)?;
        #[cfg(feature = "mujoco")]
        {
            o.engines.mujoco.finger = self.mujoco_finger;
        }
        o.observation = sgdor::dataset::observation_choice(self.observation.clone());
        o.queries_of = sgdor::dataset::observation_choice(self.queries_of.clone());
        o.progress = true;
        Ok(o)
    }
}

/// `sgdor push DIR --ranker NAME ... --out DIR`.
#[derive(Args)]
pub struct PushArgs {
    /// Trials and push settings.
    #[command(flatten)]
    trial: TrialArgs,
    /// Physics engine (mujoco needs a build with `--features mujoco`).
    #[arg(long, default_value = "rapier", value_parser = one_of::<Backend>(Backend::ALL.map(|b| b.name())))]
    backend: Backend,
    /// Leaf model: chain (rigid segments on angular springs) or soft (Rapier soft-body blades).
    #[arg(long, default_value = "chain", value_parser = one_of::<LeafModel>(LeafModel::ALL.map(|m| m.name())))]
    leaf_model: LeafModel,
}

impl PushArgs {
    /// Runs the trials, writes the CSVs and prints the summary table.
    pub fn run(self) -> Result<()> {
        let model = PhysicsModel::new(self.backend, self.leaf_model)?;
        let mut opts = self.trial.options(model.default_primitive())?;
        opts.model = model;
        opts.model.check_primitive(opts.push.primitive)?;
        let _lock = sgdor::util::lock::FolderLock::acquire(&self.trial.out)?;
        let out = run_push(&opts)?;
        write_outputs(&self.trial.out, &out)?;
        print!("{}", summary_table(&out));
        eprintln!(
            "{} pushes with {} in {:.1} s ({:.1} trials/s; settling {:.1} s; cumulative top-3 pushes {:.1} s); wrote {}",
            out.trials.len(),
            opts.model.label(),
            out.trial_seconds,
            out.trials.len() as f64 / out.trial_seconds.max(1e-9),
            out.setup_seconds,
            out.cumulative_seconds,
            self.trial.out.display()
        );
        Ok(())
    }
}

/// The physics models named by `--model` (each one this build runs), or every one it has.
pub(super) fn models_or_all(models: &[PhysicsModel]) -> Result<Vec<PhysicsModel>> {
    if models.is_empty() {
        return Ok(PhysicsModel::available());
    }
    for m in models {
        m.check_available().map_err(|e| anyhow::anyhow!("--model {}: {}", m.label(), e.problem))?;
    }
    Ok(models.to_vec())
}

/// `sgdor compare-backends DIR --ranker NAME ... --out DIR [--model LABEL ...]`.
#[derive(Args)]
pub struct CompareArgs {
    /// Trials and push settings.
    #[command(flatten)]
    trial: TrialArgs,
    /// Physics model to run (repeatable; default every model this build has).
    #[arg(long = "model", value_parser = physics_model())]
    models: Vec<PhysicsModel>,
}

impl CompareArgs {
    /// Runs the comparison, writes its CSVs and plots, prints its table.
    pub fn run(self) -> Result<()> {
        // Every engine runs push and hold (one controller, `sim::hold`): the default everywhere.
        let opts = self.trial.options(Primitive::Hold)?;
        let models = models_or_all(&self.models)?;
        let _lock = sgdor::util::lock::FolderLock::acquire(&self.trial.out)?;
        let c = compare_models(&opts, &models)?;
        write_comparison(&self.trial.out, &c)?;
        print!("{}", comparison_table(&c));
        eprintln!("setup {:.1} s; wrote {}", c.setup_seconds, self.trial.out.display());
        draw_comparison(&self.trial.out, &c)
    }
}
