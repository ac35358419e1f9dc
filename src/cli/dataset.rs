//! `sgdor generate`, `label`, `summary`, `show` and `default-config`: datasets on disk.

use super::{label_variant, one_of};
use anyhow::Result;
use clap::builder::PossibleValuesParser;
use clap::{Args, ValueEnum};
use sgdor::dataset::{self, GenerateOptions, Preset};
use sgdor::occlusion::LabelVariant;
use sgdor::report::picture::{View, render_occlusion_view, render_scene};
use sgdor::sim::push_labels::PushLabelOptions;
use sgdor::sim::{Backend, LeafModel, PhysicsModel, Primitive, PushParams};
use std::path::PathBuf;

/// `--preset NAME`: the generator presets' names, so clap lists them in its usage error.
pub(super) fn generator_preset() -> PossibleValuesParser {
    PossibleValuesParser::new(Preset::ALL.map(Preset::name))
}

/// A `--preset` value clap has already checked against [`generator_preset`].
pub(super) fn parse_preset(name: &str) -> Result<Preset> {
    name.parse()
}

/// `sgdor generate --scenes N --out DIR`.
#[derive(Args)]
pub struct GenerateArgs {
    /// Number of scenes.
    #[arg(long)]
    scenes: u32,
    /// Dataset seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Generator config (TOML; missing keys take the preset's values, unknown keys are errors).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Starting configuration: default or greenhouse (`--config` overrides it key by key).
    #[arg(long, default_value = "default", value_parser = generator_preset())]
    preset: String,
    /// Fraction of scenes in the validation split.
    #[arg(long, default_value_t = 0.2)]
    val_fraction: f64,
    /// Replace the sgdor dataset in OUT (anything else there is refused, never deleted).
    #[arg(long, conflicts_with = "resume")]
    force: bool,
    /// Complete an interrupted run with the same settings (scenes whose files fail their recorded
    /// sizes or SHA-256 are made again).
    #[arg(long)]
    resume: bool,
    /// Skip the voxel z-buffer occlusion labels.
    #[arg(long)]
    no_labels: bool,
    /// Run even when the estimated work exceeds the budget (docs/design.md#sane-ranges).
    #[arg(long)]
    allow_large: bool,
}

impl GenerateArgs {
    /// The library options these flags select (`--config` read and checked).
    fn options(&self) -> Result<GenerateOptions> {
        let config = dataset::preset::resolve_config(parse_preset(&self.preset)?, self.config.as_deref())?;
        Ok(GenerateOptions {
            out: self.out.clone(),
            scenes: self.scenes,
            seed: self.seed,
            config,
            val_fraction: self.val_fraction,
            force: self.force,
            resume: self.resume,
            labels: !self.no_labels,
            progress: true,
        })
    }

    /// Generates (or completes) the dataset.
    pub fn run(self) -> Result<()> {
        let opts = self.options()?;
        opts.validate()?;
        let work = sgdor::limits::dataset_work(opts.scenes, &opts.config.plant, &opts.config.cloud);
        sgdor::limits::check_budget(&format!("generating {} scenes", opts.scenes), work, self.allow_large)
            .map_err(anyhow::Error::msg)?;
        let t = std::time::Instant::now();
        let r = dataset::generate_dataset(&opts)?;
        let repaired =
            if r.repaired > 0 { format!(", {} damaged or unfinished remade", r.repaired) } else { String::new() };
        eprintln!(
            "generated {} scenes ({} already complete{repaired}) into {} in {:.1} s: {} points, {} triangles",
            r.generated,
            r.skipped,
            self.out.display(),
            t.elapsed().as_secs_f64(),
            r.points,
            r.triangles
        );
        Ok(())
    }
}

/// `sgdor show SCENE --out PNG`.
#[derive(Args)]
pub struct ShowArgs {
    /// Scene folder (DIR/scenes/NNNNN).
    scene: PathBuf,
    /// Output PNG.
    #[arg(long)]
    out: PathBuf,
    /// Viewpoint.
    #[arg(long, value_enum, default_value_t = ViewArg::Side)]
    view: ViewArg,
    /// Long side of the image in pixels.
    #[arg(long, default_value_t = 1200)]
    size: u32,
    /// Render the view of this fruit (organ id) along `--dir`, occluders coloured by
    /// ground-truth rank (1st yellow, 2nd purple, 3rd blue, rest grey-green).
    #[arg(long, requires = "dir")]
    fruit: Option<u32>,
    /// Direction index 0–17 for `--fruit`, in the order of
    /// docs/design.md#fruit-local-frame-and-the-18-directions (0 +x, 1 −x, … 17 −y−z).
    #[arg(long, requires = "fruit")]
    dir: Option<usize>,
    /// Label variant whose ranks colour the `--fruit` view.
    #[arg(long, default_value = "zbuf", value_parser = label_variant())]
    variant: LabelVariant,
}

#[derive(Clone, Copy, ValueEnum)]
enum ViewArg {
    /// Looking along +y, z up.
    Side,
    /// Looking down.
    Top,
}

impl ShowArgs {
    /// Renders and writes the PNG.
    pub fn run(self) -> Result<()> {
        let loaded = dataset::load_scene(&self.scene)?;
        let img = match (self.fruit, self.dir) {
            (Some(fruit), Some(k)) => {
                let labels = dataset::scene_file::read_labels(&self.scene, &loaded.file, self.variant)?;
                render_occlusion_view(&loaded.scene, &labels, fruit, k, 0.15, self.size.min(1200))?
            }
            _ => {
                let v = match self.view {
                    ViewArg::Side => View::side(),
                    ViewArg::Top => View::top(),
                };
                render_scene(&loaded.scene, v, self.size)
            }
        };
        img.save_png(&self.out)?;
        eprintln!("wrote {}", self.out.display());
        Ok(())
    }
}

/// `sgdor label DIR --variant NAME`.
#[derive(Args)]
pub struct LabelArgs {
    /// Dataset folder.
    dir: PathBuf,
    /// Label variant to compute (`push`: simulated push-outcome labels, see the flags below).
    #[arg(long, value_parser = label_variant())]
    variant: LabelVariant,
    /// Push-label settings (`--variant push` only).
    #[command(flatten)]
    push: PushLabelFlags,
}

/// The flags of `sgdor label --variant push`: the push benchmark's trial settings (the same
/// flags and defaults as `sgdor push`). Absent flags take `sgdor push`'s defaults; naming one
/// with another variant is an error.
#[derive(Args)]
struct PushLabelFlags {
    /// Push queries need a labelled union of at least this (default 0.3).
    #[arg(long)]
    min_union: Option<f32>,
    /// Push primitive: hold or sweep (default: hold).
    #[arg(long, value_parser = one_of::<Primitive>(Primitive::ALL.map(|p| p.name())))]
    primitive: Option<Primitive>,
    /// Physics engine (default rapier).
    #[arg(long, value_parser = one_of::<Backend>(Backend::ALL.map(|b| b.name())))]
    backend: Option<Backend>,
    /// Leaf model: chain or soft (default chain).
    #[arg(long, value_parser = one_of::<LeafModel>(LeafModel::ALL.map(|m| m.name())))]
    leaf_model: Option<LeafModel>,
    /// Hold primitive: longest finger travel, metres (default 0.15).
    #[arg(long)]
    max_push: Option<f32>,
    /// Hold primitive: contact-force limit, newtons.
    #[arg(long)]
    max_force: Option<f32>,
    /// Sweep primitive: sweep length past the target point, metres (default 0.06).
    #[arg(long)]
    push_distance: Option<f32>,
    /// Sweep speed, m/s (default 0.15).
    #[arg(long)]
    speed: Option<f32>,
    /// Hold time before measuring, seconds (default 0.25).
    #[arg(long)]
    hold: Option<f32>,
    /// Robot URDF (default: the bundled robots/finger.urdf).
    #[arg(long)]
    robot: Option<PathBuf>,
    /// Name of the robot's tip link.
    #[arg(long)]
    tip_link: Option<String>,
    /// Rapier chains: simulate only what a push can reach (as `sgdor push --local-physics`).
    #[arg(long)]
    local_physics: bool,
    /// At most N push queries per scene, evenly spaced over its eligible ones (as `sgdor push
    /// --queries`; default all). The others stay unlabelled, and a push-target training skips them.
    #[arg(long)]
    queries: Option<usize>,
}

impl PushLabelFlags {
    /// The first flag given, if any (they apply to `--variant push` only).
    fn first_given(&self) -> Option<&'static str> {
        [
            (self.min_union.is_some(), "--min-union"),
            (self.primitive.is_some(), "--primitive"),
            (self.backend.is_some(), "--backend"),
            (self.leaf_model.is_some(), "--leaf-model"),
            (self.max_push.is_some(), "--max-push"),
            (self.max_force.is_some(), "--max-force"),
            (self.push_distance.is_some(), "--push-distance"),
            (self.speed.is_some(), "--speed"),
            (self.hold.is_some(), "--hold"),
            (self.robot.is_some(), "--robot"),
            (self.tip_link.is_some(), "--tip-link"),
            (self.local_physics, "--local-physics"),
            (self.queries.is_some(), "--queries"),
        ]
        .into_iter()
        .find_map(|(given, name)| given.then_some(name))
    }

    /// The library options these flags select for dataset `dir`.
    fn options(&self, dir: PathBuf) -> Result<PushLabelOptions> {
        let mut o = PushLabelOptions::new(dir);
        o.model = PhysicsModel::new(self.backend.unwrap_or_default(), self.leaf_model.unwrap_or_default())?;
        let d = PushParams::default();
        o.push = PushParams {
            primitive: self.primitive.unwrap_or(o.model.default_primitive()),
            max_push: self.max_push.unwrap_or(d.max_push),
            max_force: self.max_force.unwrap_or(d.max_force),
            push_distance: self.push_distance.unwrap_or(d.push_distance),
            speed: self.speed.unwrap_or(d.speed),
            hold: self.hold.unwrap_or(d.hold),
            ..d
        };
        if let Some(u) = self.min_union {
            o.min_union = u;
        }
        o.robot = self.robot.clone();
        if let Some(t) = &self.tip_link {
            o.tip_link = t.clone();
        }
        if self.local_physics {
            o.physics.local = sgdor::sim::local::LocalPhysics::on();
        }
        o.queries_per_scene = self.queries;
        o.progress = true;
        Ok(o)
    }
}

impl LabelArgs {
    /// Labels every scene.
    pub fn run(self) -> Result<()> {
        let t = std::time::Instant::now();
        if self.variant == LabelVariant::Push {
            let opts = self.push.options(self.dir.clone())?;
            let r = sgdor::sim::push_labels::label_push_dataset(&opts)?;
            eprintln!(
                "push labels ({}, {}) of {} scenes ({} already labelled with these settings): {} queries, {} pushes ({} failed) in {:.1} s, {:.2} pushes/s",
                opts.model.label(),
                opts.push.primitive.name(),
                r.scenes,
                r.skipped,
                r.queries,
                r.pushes,
                r.failures,
                r.seconds,
                r.pushes_per_second()
            );
            return Ok(());
        }
        if let Some(flag) = self.push.first_given() {
            anyhow::bail!("{flag}: applies only to --variant push (not {})", self.variant);
        }
        let n = dataset::label::label_dataset(&self.dir, self.variant, true)?;
        eprintln!("labelled {n} scenes with {} in {:.1} s", self.variant, t.elapsed().as_secs_f64());
        Ok(())
    }
}

/// `sgdor summary DIR [--graph]`.
#[derive(Args)]
pub struct SummaryArgs {
    /// Dataset folder.
    dir: PathBuf,
    /// Also build every scene's candidate graph and report the recall of true attachments.
    #[arg(long)]
    graph: bool,
}

impl SummaryArgs {
    /// Prints the summary, the canopy statistics' mean row (from DIR/canopy.csv; computed and
    /// written there when missing) and the graph recall.
    pub fn run(self) -> Result<()> {
        print!("{}", dataset::summary::summarize(&self.dir)?.table());
        if let Some(mean) = dataset::canopy::dataset_canopy_rows(&self.dir)?.last() {
            print!("{}", dataset::canopy::canopy_table(mean));
        }
        if self.graph {
            let r = dataset::summary::graph_recall(&self.dir)?;
            println!(
                "candidate graph: {:.0} directed edges/scene; attachment recall {:.4} (E_kNN ∪ E_rad ∪ E_stem), {:.4} without E_stem, over {} attachments",
                r.edges_per_scene, r.full, r.without_stem_edges, r.attachments
            );
        }
        Ok(())
    }
}

/// `sgdor default-config [--preset NAME]`.
#[derive(Args)]
pub struct DefaultConfigArgs {
    /// default or greenhouse.
    #[arg(long, default_value = "default", value_parser = generator_preset())]
    preset: String,
}

impl DefaultConfigArgs {
    /// Prints the preset's generator config as TOML.
    pub fn run(self) -> Result<()> {
        print!("{}", toml::to_string(&parse_preset(&self.preset)?.config())?);
        Ok(())
    }
}

/// `sgdor check DIR`.
#[derive(Args)]
pub struct CheckArgs {
    /// Dataset folder.
    dir: PathBuf,
}

impl CheckArgs {
    /// Prints the report (a line per problem, then a summary); an error when anything is wrong.
    pub fn run(self) -> Result<()> {
        let r = dataset::check::check_dataset(&self.dir)?;
        print!("{}", r.render(&self.dir));
        if !r.problems.is_empty() {
            anyhow::bail!(
                "{}: {} problems (listed above; first: {})",
                self.dir.display(),
                r.problems.len(),
                r.problems[0]
            );
        }
        Ok(())
    }
}
