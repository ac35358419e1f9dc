//! `sgdor observe`: every scene of a dataset seen through RGB-D cameras.

use super::one_of;
use clap::Args;
use clap::builder::PossibleValuesParser;
use sgdor::dataset::SplitChoice;
use sgdor::observe::{CameraPreset, ObserveOptions, Segmentation, observe_dataset};
use std::path::PathBuf;

/// `sgdor observe DIR --name NAME [--views …] [--camera …] [--segmentation …]`.
#[derive(Args)]
pub struct ObserveArgs {
    /// Dataset folder.
    dir: PathBuf,
    /// View set: aisle (one aisle side), aisle-both, query (one camera per push query), or a
    /// view-file TOML.
    #[arg(long, default_value = "aisle")]
    views: String,
    /// Camera preset.
    #[arg(long, default_value = "d405", value_parser = PossibleValuesParser::new(CameraPreset::ALL.map(|c| c.name())))]
    camera: String,
    /// Instance segmentation.
    #[arg(long, default_value = "gt", value_parser = PossibleValuesParser::new(Segmentation::NAMES))]
    segmentation: String,
    /// Observation name (the folder under each scene's observed/).
    #[arg(long)]
    name: String,
    /// Noise and segmentation-rate TOML (`[noise]`, `[segmentation]`).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Also write 16-bit depth (mm) and instance (organ id + 1) PNGs per view.
    #[arg(long)]
    images: bool,
    /// Scenes to observe (an evaluation on the validation split needs only those).
    #[arg(long, default_value = "all", value_parser = one_of::<SplitChoice>(SplitChoice::ALL.map(|s| s.name())))]
    split: SplitChoice,
}

impl ObserveArgs {
    /// Observes every scene (resumable) and prints what was done.
    pub fn run(self) -> anyhow::Result<()> {
        let opts = ObserveOptions {
            dir: self.dir,
            views: self.views,
            camera: self.camera,
            segmentation: self.segmentation,
            name: self.name,
            config: self.config,
            images: self.images,
            split: self.split,
            progress: true,
        };
        println!("{}", observe_dataset(&opts)?.summary());
        Ok(())
    }
}
