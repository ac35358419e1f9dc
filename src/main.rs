//! Command-line entry point: parses arguments and calls the library.

use anyhow::Result;
use clap::{Parser, Subcommand, ValueEnum};
use sgdor::dataset::{self, GenerateOptions, GeneratorConfig};
use sgdor::report::picture::{render_scene, View};
use std::path::PathBuf;

/// Occlusion reasoning harness for sweet-pepper canopies.
#[derive(Parser)]
#[command(name = "sgdor", version, about, long_about = None)]
struct Cli {
    /// Worker threads (default: all cores).
    #[arg(long, global = true)]
    threads: Option<usize>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Generate a dataset of pepper-row scenes (meshes, clouds, ground truth).
    Generate {
        /// Number of scenes.
        #[arg(long)]
        scenes: u32,
        /// Dataset seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Generator config (TOML; missing keys take defaults, unknown keys are errors).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Fraction of scenes in the validation split.
        #[arg(long, default_value_t = 0.2)]
        val_fraction: f64,
        /// Replace an existing dataset in a non-empty OUT.
        #[arg(long)]
        force: bool,
        /// Complete an interrupted run with the same settings (only missing scenes are made).
        #[arg(long)]
        resume: bool,
    },
    /// Render a picture of a generated scene.
    Show {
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
    },
    /// Throughput benchmarks.
    Bench {
        #[command(subcommand)]
        what: BenchCommand,
    },
    /// Summarise a dataset: organs per class, points, placement rejections.
    Summary {
        /// Dataset folder.
        dir: PathBuf,
    },
    /// Print the default generator config as TOML.
    DefaultConfig,
}

#[derive(Subcommand)]
enum BenchCommand {
    /// Scene generation with files written: scenes/s, points/s.
    Generate {
        /// Scenes to generate.
        #[arg(long, default_value_t = 80)]
        scenes: u32,
        /// Dataset seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum ViewArg {
    /// Looking along +y, z up.
    Side,
    /// Looking down.
    Top,
}

fn run(cli: Cli) -> Result<()> {
    if let Some(n) = cli.threads {
        if n == 0 {
            anyhow::bail!("--threads: must be at least 1");
        }
        rayon::ThreadPoolBuilder::new().num_threads(n).build_global()?;
    }
    match cli.command {
        Command::Generate { scenes, seed, out, config, val_fraction, force, resume } => {
            let config = match config {
                Some(path) => dataset::load_config_file(&path)?,
                None => GeneratorConfig::default(),
            };
            let t = std::time::Instant::now();
            let opts = GenerateOptions { out: out.clone(), scenes, seed, config, val_fraction, force, resume, progress: true };
            let r = dataset::generate_dataset(&opts)?;
            eprintln!(
                "generated {} scenes ({} already complete) into {} in {:.1} s: {} points, {} triangles",
                r.generated,
                r.skipped,
                out.display(),
                t.elapsed().as_secs_f64(),
                r.points,
                r.triangles
            );
        }
        Command::Show { scene, out, view, size } => {
            let loaded = dataset::load_scene(&scene)?;
            let v = match view {
                ViewArg::Side => View::side(),
                ViewArg::Top => View::top(),
            };
            render_scene(&loaded.scene, v, size).save_png(&out)?;
            eprintln!("wrote {}", out.display());
        }
        Command::Bench { what: BenchCommand::Generate { scenes, seed } } => {
            let b = sgdor::bench::bench_generate(scenes, seed)?;
            println!("{}", b.summary());
        }
        Command::Summary { dir } => {
            print!("{}", dataset::summary::summarize(&dir)?.table());
        }
        Command::DefaultConfig => {
            print!("{}", toml::to_string(&GeneratorConfig::default())?);
        }
    }
    Ok(())
}

fn main() {
    let cli = Cli::parse();
    if let Err(e) = run(cli) {
        // One line: the context chain joined by ": ".
        eprintln!("error: {}", format!("{e:#}").replace('\n', " "));
        std::process::exit(2);
    }
}
