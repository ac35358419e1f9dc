//! The on-disk dataset: `manifest.json` plus one folder per scene with `scene.json`,
//! `cloud.ply` and `meshes.ply` (formats in docs/design.md#file-formats).
//!
//! Scene `n` of a dataset depends only on the resolved config, the dataset seed and `n`, so an
//! interrupted run resumed with `--resume` produces the same bytes as one clean run.

pub mod canopy;
pub mod config;
pub mod generate;
pub mod label;
pub mod manifest;
pub mod observation;
pub mod preset;
pub mod scene_file;
pub mod summary;

pub use config::{GeneratorConfig, load_config_file};
pub use generate::{GenerateOptions, GenerateReport, generate_dataset};
pub use manifest::{Manifest, Split, SplitChoice};
pub use observation::{Observation, load_observation};
pub use preset::Preset;
pub use scene_file::{LoadedScene, SceneFile, load_scene, scene_dir_name};
