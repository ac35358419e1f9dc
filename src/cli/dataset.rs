//! `sgdor generate`, `label`, `summary`, `show` and `default-config`: datasets on disk.

use super::label_variant;
use anyhow::Result;
use clap::builder::PossibleValuesParser;
use clap::{Args, ValueEnum};
use sgdor::dataset::{self, GenerateOptions, Preset};
use sgdor::occlusion::LabelVariant;
use sgdor::report::picture::{View, render_occlusion_view, render_scene};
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
    /// Replace an existing dataset in a non-empty OUT.
    #[arg(long, conflicts_with = "resume")]
    force: bool,
    /// Complete an interrupted run with the same settings (only missing scenes are made).
    #[arg(long)]
    resume: bool,
    /// Skip the voxel z-buffer occlusion labels.
    #[arg(long)]
    no_labels: bool,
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
        let t = std::time::Instant::now();
        let r = dataset::generate_dataset(&opts)?;
        eprintln!(
            "generated {} scenes ({} already complete) into {} in {:.1} s: {} points, {} triangles",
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
    /// Label variant to compute.
    #[arg(long, value_parser = label_variant())]
    variant: LabelVariant,
}

impl LabelArgs {
    /// Labels every scene.
    pub fn run(self) -> Result<()> {
        let t = std::time::Instant::now();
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
