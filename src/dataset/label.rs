//! `sgdor label DIR --variant NAME`: labels every scene of a dataset with one geometric variant
//! (the push labels are simulated, `sim::push_labels`) and writes
//! `labels_NAME.json` next to each scene's files (reruns overwrite with equal bytes). The dataset
//! folder is locked for the run, and the files are staged and committed together only once
//! every scene is labelled, so a failing scene leaves no label file behind.

use super::load_scene;
use super::manifest::read_manifest;
use super::scene_file::scene_dir_name;
use crate::occlusion::{LabelParams, LabelVariant, label_scene};
use crate::util::lock::FolderLock;
use crate::util::staged::StagedFiles;
use anyhow::{Context, Result};
use indicatif::ProgressBar;
use rayon::prelude::*;
use std::path::Path;

/// Labels every scene of the dataset at `dir`; returns the number of scenes labelled.
pub fn label_dataset(dir: &Path, variant: LabelVariant, progress: bool) -> Result<u32> {
    if variant == LabelVariant::Push {
        anyhow::bail!(
            "push labels are simulated: use `sim::push_labels::label_push_dataset` (sgdor label DIR --variant push)"
        );
    }
    let m = read_manifest(dir)?;
    let _lock = FolderLock::acquire(dir)?;
    let params = LabelParams::new(m.config.cloud.voxel_size as f32);
    let bar = if progress { ProgressBar::new(m.scenes as u64) } else { ProgressBar::hidden() };
    let staged: Vec<StagedFiles> = (0..m.scenes)
        .into_par_iter()
        .map(|i| {
            let sdir = dir.join("scenes").join(scene_dir_name(i));
            let loaded = load_scene(&sdir)?;
            let labels = label_scene(&loaded.scene, &loaded.cloud, variant, &params)
                .with_context(|| format!("{}: labelling", sdir.display()))?;
            let mut s = StagedFiles::new();
            s.stage(&sdir.join(variant.file_name()), &serde_json::to_vec(&labels)?)?;
            bar.inc(1);
            Ok(s)
        })
        .collect::<Result<_>>()?;
    bar.finish_and_clear();
    let mut all = StagedFiles::new();
    for s in staged {
        all.absorb(s)?;
    }
    all.commit()?;
    Ok(m.scenes)
}
