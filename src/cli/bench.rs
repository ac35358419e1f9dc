//! `sgdor bench ...`: the throughput benchmarks of [`sgdor::bench`].

use super::physics_model;
use super::push::{check_finger, finger_drive, models_or_all};
use anyhow::Result;
use clap::Subcommand;
use sgdor::bench;
use sgdor::occlusion::SplatAt;
use sgdor::sim::{FingerDrive, PhysicsModel};
use std::path::PathBuf;

/// `sgdor bench WHAT`.
#[derive(Subcommand)]
pub enum BenchCommand {
    /// Push trials: trials/s of the push benchmark on generated scenes under each physics model
    /// (the same trials for each), and each model's gains against the first one's.
    Push {
        /// Generated scenes.
        #[arg(long, default_value_t = 2)]
        scenes: u32,
        /// Queries per scene.
        #[arg(long, default_value_t = 25)]
        queries: usize,
        /// Dataset seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Robot URDF (default: the bundled finger).
        #[arg(long)]
        robot: Option<PathBuf>,
        /// Physics model to time (repeatable; default every model this build has).
        #[arg(long = "model", value_parser = physics_model())]
        models: Vec<PhysicsModel>,
        /// MuJoCo only: how its finger follows the trajectory.
        #[arg(long, default_value = "mocap", value_parser = finger_drive())]
        mujoco_finger: FingerDrive,
        /// Generator preset of the scenes: default or greenhouse.
        #[arg(long, default_value = "default", value_parser = super::dataset::generator_preset())]
        preset: String,
        /// Rapier's trial worlds simulate only what the pushes can reach (local physics, off by
        /// default as in `sgdor push`; docs/design.md#local-physics).
        #[arg(long)]
        local_physics: bool,
        /// With --local-physics: also run Rapier's chains on whole-scene trial worlds (the scenes
        /// prepared again) and print how far their gains lie from the local run's.
        #[arg(long, requires = "local_physics")]
        whole_scene: bool,
        /// Local physics: how far beyond the finger path and the pushed leaf an organ is still
        /// simulated, metres.
        #[arg(long, default_value_t = sgdor::sim::local::DEFAULT_MARGIN)]
        reach_margin: f32,
        /// Local physics: only settled islands of at least this many bodies are cut to the reach.
        #[arg(long, default_value_t = sgdor::sim::local::DEFAULT_MIN_ISLAND)]
        min_island: usize,
    },
    /// SG-DOR: training ms/step (data pipeline included) and inference ms/scene.
    #[cfg(feature = "learn")]
    Train {
        /// Dataset folder.
        dir: PathBuf,
        /// Network and schedule preset.
        #[arg(long, default_value = "cpu", value_parser = super::model::preset())]
        preset: String,
        /// Timed steps.
        #[arg(long, default_value_t = 10)]
        steps: usize,
        /// Torch intra- and inter-op threads (default: torch's). With 1 (and `sgdor --threads 1`
        /// for the preparation) the CPU times compare across loads.
        #[arg(long, value_parser = clap::value_parser!(u16).range(1..))]
        torch_threads: Option<u16>,
        /// The network's formulation: `factored` (what training runs) or `direct` (the
        /// reference, every MLP on its concatenated input, as before the factoring).
        #[arg(long, default_value = "factored", value_parser = ["factored", "direct"])]
        formulation: String,
        /// Print where a step's time goes instead (CPU ms of each module's forward and
        /// backward, the Rust-side parts, both formulations), the least of this many repetitions.
        #[arg(long, value_parser = clap::value_parser!(u16).range(1..))]
        profile: Option<u16>,
        /// Time the network with the far-field union input (`sgdor train --far-field`).
        #[arg(long)]
        far_field: bool,
    },
    /// Scene generation with files written: scenes/s, points/s.
    Generate {
        /// Scenes to generate.
        #[arg(long, default_value_t = 80)]
        scenes: u32,
        /// Dataset seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Skip the z-buffer labels (time generation alone).
        #[arg(long)]
        no_labels: bool,
        /// Generator preset: default or greenhouse.
        #[arg(long, default_value = "default", value_parser = super::dataset::generator_preset())]
        preset: String,
    },
    /// Labelling: z-buffer fruit-directions/s and ray-cast rays/s (one thread).
    Label {
        /// Generated scenes for the z-buffer.
        #[arg(long, default_value_t = 10)]
        scenes: usize,
        /// Orthographic rays against the blade scene.
        #[arg(long, default_value_t = 1_000_000)]
        rays: usize,
        /// Leaf blades of 1,024 triangles in the ray scene.
        #[arg(long, default_value_t = 100)]
        blades: usize,
    },
    /// Observation: camera views/s at 1280×720 (render alone and the whole pipeline; one thread
    /// and every thread) on generated scenes.
    Observe {
        /// Generated scenes (seeds 1..=N).
        #[arg(long, default_value_t = 3)]
        scenes: u64,
        /// Generator preset of the scenes: default or greenhouse.
        #[arg(long, default_value = "default", value_parser = super::dataset::generator_preset())]
        preset: String,
    },
    /// Label agreement: the z-buffer against orthographic rays on generated scenes (mean |ΔU|,
    /// signed bias, silhouette ratio, dominant-occluder agreement).
    Agreement {
        /// Generated scenes (seeds 1..=N).
        #[arg(long, default_value_t = 3)]
        scenes: u64,
        /// Centre the z-buffer's splats on the voxel centres instead of the stored points.
        #[arg(long)]
        voxel_centre: bool,
    },
}

impl BenchCommand {
    /// Runs the benchmark and prints its figures.
    pub fn run(self) -> Result<()> {
        match self {
            BenchCommand::Push {
                scenes,
                queries,
                seed,
                robot,
                models,
                mujoco_finger,
                preset,
                local_physics,
                whole_scene,
                reach_margin,
                min_island,
            } => {
                check_finger(mujoco_finger)?;
                if !(reach_margin.is_finite() && reach_margin >= 0.0) {
                    anyhow::bail!("--reach-margin must be a finite number of metres ≥ 0, got {reach_margin}");
                }
                let opts = bench::push::PushBenchOptions {
                    robot,
                    models: models_or_all(&models)?,
                    finger: mujoco_finger,
                    preset: super::dataset::parse_preset(&preset)?,
                    local: sgdor::sim::local::LocalPhysics { enabled: local_physics, margin: reach_margin, min_island },
                    whole_scene,
                    ..bench::push::PushBenchOptions::new(scenes, queries, seed)
                };
                for b in bench::push::bench_push(&opts)? {
                    println!("{b}");
                }
            }
            #[cfg(feature = "learn")]
            BenchCommand::Train { dir, preset, steps, torch_threads, formulation, profile, far_field } => {
                let mut cfg = sgdor::model::ModelConfig::preset(&preset)?;
                cfg.occlusion.far_field = far_field;
                if let Some(reps) = profile {
                    let parts = bench::train::profile_step(&dir, &cfg, reps.into(), torch_threads.map(usize::from))?;
                    print!("{}", bench::train::profile_table(&parts));
                    return Ok(());
                }
                let formulation = match formulation.as_str() {
                    "direct" => sgdor::model::Formulation::Direct,
                    _ => sgdor::model::Formulation::Factored,
                };
                let opts = bench::train::TrainBenchOptions {
                    steps,
                    torch_threads: torch_threads.map(usize::from),
                    formulation,
                };
                println!("{}", bench::train::bench_train(&dir, &cfg, &opts)?);
            }
            BenchCommand::Generate { scenes, seed, no_labels, preset } => {
                let config = super::dataset::parse_preset(&preset)?.config();
                println!("{}", bench::bench_generate(scenes, seed, !no_labels, config)?.summary());
            }
            BenchCommand::Label { scenes, rays, blades } => {
                println!("{}", bench::label::run(&bench::label::BenchOptions { scenes, rays, blades })?);
            }
            BenchCommand::Observe { scenes, preset } => {
                let preset = super::dataset::parse_preset(&preset)?;
                println!("{}", bench::observe::run(&bench::observe::BenchOptions { scenes, preset })?);
            }
            BenchCommand::Agreement { scenes, voxel_centre } => {
                let splat = if voxel_centre { SplatAt::VoxelCentre } else { SplatAt::StoredPoint };
                println!(
                    "{}",
                    bench::agreement::bench_agreement(&bench::agreement::AgreementOptions { scenes, splat })?
                );
            }
        }
        Ok(())
    }
}
