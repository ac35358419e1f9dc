//! `sgdor bench train`: SG-DOR training ms/step (data pipeline included) and inference
//! ms/scene on a dataset's first scenes.
//!
//! On a shared machine wall time depends on the load, so the training figure also comes as CPU
//! time per step: of the stepping thread alone (with one torch thread: the network's forward,
//! losses, backward, optimiser update and graph building; Linux `/proc/thread-self/schedstat`,
//! nanoseconds on a CPU) and of the whole process (the step plus the producer thread preparing
//! the next batches; `/proc/self/stat`, 10 ms ticks). Both are absent elsewhere.
//! `torch_threads` sets torch's thread count; the preparation runs on rayon's global pool
//! (`sgdor --threads`).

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

/// What to measure.
#[derive(Clone, Debug)]
pub struct TrainBenchOptions {
    /// Timed training steps (after one warm-up step).
    pub steps: usize,
    /// Torch intra- and inter-op threads (`None`: torch's default).
    pub torch_threads: Option<usize>,
}

/// Training and inference throughput.
#[derive(Clone, Debug)]
pub struct BenchReport {
    /// Training ms per step including the data pipeline (sampling, augmentation, FPS, ball
    /// queries, graph building), full objective.
    pub train_ms: f64,
    /// CPU ms per training step of the stepping thread alone.
    pub step_thread_cpu_ms: Option<f64>,
    /// Process CPU ms per training step (every thread: the step and the producer thread).
    pub train_cpu_ms: Option<f64>,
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
    /// Torch intra-op threads in use.
    pub torch_threads: i32,
    /// 1-minute load average at the start.
    pub load: Option<f64>,
}

impl std::fmt::Display for BenchReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let ms = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{v:.1}"));
        write!(
            f,
            "train: {:.1} ms/step (batch {}, {} steps, data pipeline included; preparation alone {:.1} ms/batch)\ntrain CPU: {} ms/step (stepping thread), {} ms/step (process)\ninference: {:.1} ms/scene ({:.0} organs/scene)\nparameters: {}\ntorch threads: {}",
            self.train_ms,
            self.batch,
            self.steps,
            self.prepare_ms,
            ms(self.step_thread_cpu_ms),
            ms(self.train_cpu_ms),
            self.infer_ms,
            self.organs,
            self.parameters,
            self.torch_threads
        )?;
        if let Some(l) = self.load {
            write!(f, "\nload average: {l:.1} at the start")?;
        }
        Ok(())
    }
}

/// CPU seconds of the calling thread so far (Linux; `None` elsewhere).
pub fn thread_cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    Some(s.split_whitespace().next()?.parse::<f64>().ok()? * 1e-9)
}

/// User + system CPU seconds of the whole process so far (Linux; `None` elsewhere).
fn process_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the command name (which may hold spaces and parentheses) start at field 3;
    // utime and stime are fields 14 and 15, in ticks of 1/100 s.
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    Some((f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?) / 100.0)
}

fn load_average() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg").ok()?.split_whitespace().next()?.parse().ok()
}

/// Times `opts.steps` training steps (after one warm-up) and inference on the dataset's scenes.
pub fn bench_train(dataset: &Path, cfg: &ModelConfig, opts: &TrainBenchOptions) -> Result<BenchReport> {
    if let Some(n) = opts.torch_threads {
        tch::set_num_threads(n as i32);
        tch::set_num_interop_threads(n as i32);
    }
    let steps = opts.steps;
    let load = load_average();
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
    let (c0, tc0) = (process_cpu_seconds(), thread_cpu_seconds());
    let t = Instant::now();
    let mut done = 0;
    for b in it {
        train_step(&model, &mut opt, &b, Stage::Full, cfg.train.lr, &weights)?;
        done += 1;
    }
    let train_ms = t.elapsed().as_secs_f64() * 1000.0 / done.max(1) as f64;
    let per_step = |a: Option<f64>, b: Option<f64>| Some((b? - a?) * 1000.0 / done.max(1) as f64);
    let step_thread_cpu_ms = per_step(tc0, thread_cpu_seconds());
    let train_cpu_ms = per_step(c0, process_cpu_seconds());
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
        step_thread_cpu_ms,
        train_cpu_ms,
        prepare_ms,
        infer_ms,
        organs,
        parameters: model.parameters(),
        steps: done,
        batch: cfg.train.batch,
        torch_threads: tch::get_num_threads(),
        load,
    })
}
