//! `sgdor bench train`: SG-DOR training ms/step (data pipeline included) and inference
//! ms/scene on a dataset's first scenes.

use crate::model::checkpoint::Model;
use crate::model::config::ModelConfig;
use crate::model::infer::infer;
use crate::model::input::Augment;
use crate::model::losses::Stage;
use crate::model::net::QueryMode;
use crate::train::{data, optim, train_step};
use anyhow::{Context, Result};
use std::path::Path;
use std::time::Instant;
use tch::Kind;

/// Training and inference throughput.
#[derive(Clone, Debug)]
pub struct BenchReport {
    /// Training ms per step including the data pipeline (sampling, augmentation, FPS, ball
    /// queries, graph building), full objective.
    pub train_ms: f64,
    /// Of which the Rust-side preparation alone (ms per batch, not overlapped).
    pub prepare_ms: f64,
    /// Inference ms per scene.
    pub infer_ms: f64,
    /// Mean organs per scene of the measured scenes.
    pub organs: f64,
    /// Parameters.
    pub parameters: usize,
    /// Steps measured.
    pub steps: usize,
    /// Batch size.
    pub batch: usize,
}

impl std::fmt::Display for BenchReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "train: {:.1} ms/step (batch {}, {} steps, data pipeline included; preparation alone {:.1} ms/batch)\ninference: {:.1} ms/scene ({:.0} organs/scene)\nparameters: {}\ntorch threads: {}",
            self.train_ms,
            self.batch,
            self.steps,
            self.prepare_ms,
            self.infer_ms,
            self.organs,
            self.parameters,
            tch::get_num_threads()
        )
    }
}

/// Times `steps` training steps (after one warm-up) and inference on the dataset's scenes.
pub fn bench_train(dataset: &Path, cfg: &ModelConfig, steps: usize) -> Result<BenchReport> {
    let m = crate::dataset::manifest::read_manifest(dataset)?;
    let all: Vec<u32> = (0..m.scenes).collect();
    let take: Vec<u32> = all.iter().copied().take(cfg.train.batch.max(4) * 2).collect();
    let scenes = data::load_sources(dataset, &m, &take)?;
    let weights = data::class_weights(&scenes);
    let model = Model::new(cfg, cfg.train.seed)?;
    let mut opt = optim::AdamW::new(&model.vs, cfg.train.betas, cfg.train.adam_eps, cfg.train.weight_decay);
    let aug = Augment { jitter: cfg.train.jitter, dropout: cfg.train.dropout_points };
    let n = scenes.len();
    let batches: Vec<Vec<usize>> =
        (0..=steps).map(|s| (0..cfg.train.batch).map(|j| (s * cfg.train.batch + j) % n).collect()).collect();
    // Preparation alone.
    let tp = Instant::now();
    for b in batches.iter().take(3) {
        let _ = data::prepare(cfg, &scenes, b, 0, aug);
    }
    let prepare_ms = tp.elapsed().as_secs_f64() * 1000.0 / 3.0;
    let rx = data::prefetch(cfg.clone(), scenes.clone(), batches, 0, aug);
    let mut it = rx.into_iter();
    let first = it.next().context("no batch")?;
    train_step(&model, &mut opt, &first, Stage::Full, cfg.train.lr, &weights)?;
    let t = Instant::now();
    let mut done = 0;
    for b in it {
        train_step(&model, &mut opt, &b, Stage::Full, cfg.train.lr, &weights)?;
        done += 1;
    }
    let train_ms = t.elapsed().as_secs_f64() * 1000.0 / done.max(1) as f64;
    infer(&model, scenes[0].clone(), QueryMode::Predicted)?;
    let ti = Instant::now();
    for s in &scenes {
        let (_b, out) = infer(&model, s.clone(), QueryMode::Predicted)?;
        let _ = out.occl.map(|o| o.union_logits.sum(Kind::Float).double_value(&[]));
    }
    let infer_ms = ti.elapsed().as_secs_f64() * 1000.0 / n as f64;
    let organs = scenes.iter().map(|s| s.nodes.len()).sum::<usize>() as f64 / n as f64;
    Ok(BenchReport {
        train_ms,
        prepare_ms,
        infer_ms,
        organs,
        parameters: model.parameters(),
        steps: done,
        batch: cfg.train.batch,
    })
}
