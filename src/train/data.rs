//! The data pipeline: scenes read once (in parallel), then per step a batch of scenes sampled
//! with on-the-fly augmentation and indexed (FPS, ball queries) on a producer thread, so that the
//! Rust-side work overlaps the previous step's libtorch work.

use crate::dataset::manifest::read_manifest;
use crate::dataset::scene_file::{read_labels, read_push_labels};
use crate::dataset::{Manifest, ObservedScene, check_observations, load_scene, scene_dir_name};
use crate::model::config::{ModelConfig, NUM_CLASSES, RankTarget};
use crate::model::input::{Augment, SceneSource, sample_points, source_from_view};
use crate::model::net::PreparedBatch;
use crate::occlusion::{LabelVariant, SceneLabels};
use crate::util::derive_seed;
use anyhow::{Context, Result, bail};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::path::Path;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, sync_channel};

/// Reads the scenes `indices` of a dataset with their z-buffer labels, in parallel.
pub fn load_sources(dir: &Path, manifest: &Manifest, indices: &[u32]) -> Result<Vec<Arc<SceneSource>>> {
    load_observed_sources(dir, manifest, indices, None)
}

/// As [`load_sources`], the network reading observation `observation` of every scene (`None`:
/// the complete cloud); targets stay those of the complete geometry, mapped through the
/// observation's instance → organ map ([`source_from_view`]).
pub fn load_observed_sources(
    dir: &Path,
    manifest: &Manifest,
    indices: &[u32],
    observation: Option<&str>,
) -> Result<Vec<Arc<SceneSource>>> {
    load_target_sources(dir, manifest, indices, observation, RankTarget::Mass)
}

/// The labels the network trains on with the push rank target: the z-buffer labels the push
/// labels were made from (union, potentials: the union and potential heads keep them), each
/// candidate's `mass` replaced by its push relevance max(gain, 0) — 0 off the push queries and
/// where the leaf was not pushed or its push failed — which is what the rank loss reads
/// ([`crate::model::losses`]).
pub fn push_target_labels(push: &SceneLabels) -> SceneLabels {
    let mut l = push.without_push();
    for (f, pf) in l.fruits.iter_mut().zip(&push.fruits) {
        for (c, pc) in f.candidates.iter_mut().zip(&pf.candidates) {
            c.mass = std::array::from_fn(|k| pc.push_relevance(k) as f32);
        }
    }
    l
}

/// As [`load_observed_sources`], with the rank head's relevance `target`: the occlusion mass, or
/// the push gains of `labels_push.json` ([`push_target_labels`]; they must have been made from
/// the scene's current z-buffer labels).
pub fn load_target_sources(
    dir: &Path,
    manifest: &Manifest,
    indices: &[u32],
    observation: Option<&str>,
    target: RankTarget,
) -> Result<Vec<Arc<SceneSource>>> {
    if !manifest.labels {
        // Labels may have been added later with `sgdor label DIR --variant zbuf`.
        let first =
            indices.first().map(|&i| dir.join("scenes").join(scene_dir_name(i)).join(LabelVariant::Zbuf.file_name()));
        if first.is_none_or(|p| !p.is_file()) {
            bail!(
                "{}: the dataset has no occlusion labels (generated with --no-labels); run `sgdor label {} --variant zbuf` first",
                dir.display(),
                dir.display()
            );
        }
    }
    if let Some(name) = observation {
        check_observations(dir, indices, name)?;
    }
    indices
        .par_iter()
        .map(|&i| {
            let sd = dir.join("scenes").join(scene_dir_name(i));
            let loaded = load_scene(&sd)?;
            let labels = match target {
                RankTarget::Mass => read_labels(&sd, &loaded.file, LabelVariant::Zbuf)?,
                RankTarget::Push => {
                    let path = sd.join(LabelVariant::Push.file_name());
                    if !path.is_file() {
                        bail!(
                            "{}: missing; rank_target = \"push\" trains on push labels: run `sgdor label {} --variant push` first",
                            path.display(),
                            dir.display()
                        );
                    }
                    push_target_labels(&read_push_labels(&sd, &loaded.file)?)
                }
            };
            let seen = ObservedScene::load(&sd, &loaded.cloud, observation)?;
            Ok(Arc::new(
                source_from_view(i, &loaded, &seen, Some(&labels)).with_context(|| format!("{}", sd.display()))?,
            ))
        })
        .collect()
}

/// Scenes loaded for training, shared with the prefetch thread.
pub type SceneSources = Vec<Arc<SceneSource>>;

/// Reads a dataset's manifest and its train and validation scenes.
pub fn load_dataset(dir: &Path) -> Result<(Manifest, SceneSources, SceneSources)> {
    load_observed_dataset(dir, None)
}

/// As [`load_dataset`], on observation `observation` of every scene (`None`: complete clouds).
pub fn load_observed_dataset(dir: &Path, observation: Option<&str>) -> Result<(Manifest, SceneSources, SceneSources)> {
    load_training_dataset(dir, observation, RankTarget::Mass)
}

/// As [`load_observed_dataset`], with the rank head's relevance `target`
/// ([`load_target_sources`]).
pub fn load_training_dataset(
    dir: &Path,
    observation: Option<&str>,
    target: RankTarget,
) -> Result<(Manifest, SceneSources, SceneSources)> {
    let m = read_manifest(dir)?;
    if m.split.train.is_empty() {
        bail!("{}: the training split is empty", dir.display());
    }
    let train = load_target_sources(dir, &m, &m.split.train, observation, target)?;
    let val = load_target_sources(dir, &m, &m.split.val, observation, target)?;
    Ok((m, train, val))
}

/// Inverse-frequency class weights over the nodes of `scenes`, normalised to mean 1.
pub fn class_weights(scenes: &[Arc<SceneSource>]) -> [f32; NUM_CLASSES] {
    let mut n = [0usize; NUM_CLASSES];
    for s in scenes {
        if let Some(t) = &s.targets {
            for &c in &t.class {
                n[c as usize] += 1;
            }
        }
    }
    let total: usize = n.iter().sum();
    let raw: Vec<f32> = n.iter().map(|&c| total as f32 / (NUM_CLASSES as f32 * c.max(1) as f32)).collect();
    let mean = raw.iter().sum::<f32>() / NUM_CLASSES as f32;
    std::array::from_fn(|i| raw[i] / mean)
}

/// Scene order of an epoch (seeded shuffle), cut into batches.
pub fn epoch_batches(n: usize, batch: usize, seed: u64, epoch: usize) -> Vec<Vec<usize>> {
    let mut idx: Vec<usize> = (0..n).collect();
    idx.shuffle(&mut ChaCha8Rng::seed_from_u64(derive_seed(seed, epoch as u64)));
    idx.chunks(batch.max(1)).map(|c| c.to_vec()).collect()
}

/// Sampling seed of scene `scene` in epoch `epoch`.
pub fn sampling_seed(seed: u64, epoch: usize, scene: u32) -> u64 {
    derive_seed(derive_seed(seed ^ 0xa5a5_0000, epoch as u64), scene as u64)
}

/// Prepares one batch: sampling, augmentation, FPS and ball queries.
pub fn prepare(
    cfg: &ModelConfig,
    scenes: &[Arc<SceneSource>],
    members: &[usize],
    epoch: usize,
    aug: Augment,
) -> PreparedBatch {
    let srcs: Vec<Arc<SceneSource>> = members.iter().map(|&i| scenes[i].clone()).collect();
    let sampled = srcs
        .par_iter()
        .map(|s| sample_points(s, cfg.encoder.points, aug, sampling_seed(cfg.train.seed, epoch, s.index)))
        .collect();
    PreparedBatch::new(cfg, srcs, sampled)
}

/// Starts a producer thread preparing `batches` of epoch `epoch` in order, two ahead.
pub fn prefetch(
    cfg: ModelConfig,
    scenes: Vec<Arc<SceneSource>>,
    batches: Vec<Vec<usize>>,
    epoch: usize,
    aug: Augment,
) -> Receiver<PreparedBatch> {
    let (tx, rx) = sync_channel(2);
    std::thread::spawn(move || {
        for b in batches {
            if tx.send(prepare(&cfg, &scenes, &b, epoch, aug)).is_err() {
                break;
            }
        }
    });
    rx
}
