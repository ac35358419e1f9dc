//! `sgdor bench train`: SG-DOR training ms/step (data pipeline included) and inference
//! ms/scene on a dataset's first scenes.
//!
//! On a shared machine wall time depends on the load, so the training figure also comes as CPU
//! time per step: of the stepping thread alone (with one torch thread: the network's forward,
//! losses, backward, optimiser update and graph building; `CLOCK_THREAD_CPUTIME_ID`) and of
//! the whole process (the step plus the producer thread preparing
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
    /// The network's formulation (`Direct`: the reference, as before the factoring).
    pub formulation: crate::model::Formulation,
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
    /// The network's formulation.
    pub formulation: crate::model::Formulation,
    /// 1-minute load average at the start.
    pub load: Option<f64>,
}

impl std::fmt::Display for BenchReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let ms = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{v:.1}"));
        write!(
            f,
            "train: {:.1} ms/step (batch {}, {} steps, data pipeline included; preparation alone {:.1} ms/batch)\ntrain CPU: {} ms/step (stepping thread), {} ms/step (process)\ninference: {:.1} ms/scene ({:.0} organs/scene)\nparameters: {}\ntorch threads: {}\nformulation: {:?}",
            self.train_ms,
            self.batch,
            self.steps,
            self.prepare_ms,
            ms(self.step_thread_cpu_ms),
            ms(self.train_cpu_ms),
            self.infer_ms,
            self.organs,
            self.parameters,
            self.torch_threads,
            self.formulation
        )?;
        if let Some(l) = self.load {
            write!(f, "\nload average: {l:.1} at the start")?;
        }
        Ok(())
    }
}

/// CPU seconds of the calling thread so far (`CLOCK_THREAD_CPUTIME_ID`; `None` where the
/// clock is missing).
pub fn thread_cpu_seconds() -> Option<f64> {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid, writable timespec; the call only writes it.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    (rc == 0).then_some(ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9)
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
    let mut model = Model::new(cfg, cfg.train.seed)?;
    model.net.formulation = opts.formulation;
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
        formulation: opts.formulation,
        load,
    })
}

/// Forward and backward time of one part of a training step.
#[derive(Clone, Debug)]
pub struct PartTime {
    /// What was timed.
    pub part: String,
    /// Forward CPU ms (the least of the repetitions).
    pub forward_ms: f64,
    /// Backward CPU ms (the least of the repetitions; 0 for Rust-side work).
    pub backward_ms: f64,
}

/// Where a training step's CPU time goes, on the calling thread: each module's forward and
/// backward on the bench's first batch (inputs detached from the modules before it, dropout on,
/// a surrogate loss Σ ½ y), the graph building, the targets and losses, the optimiser update
/// and the whole step, the network's parts in both formulations. The least of `reps` runs.
/// The batch preparation runs on rayon's pool (overlapping the previous step in training) and
/// is not here.
pub fn profile_step(
    dataset: &Path,
    cfg: &ModelConfig,
    reps: usize,
    torch_threads: Option<usize>,
) -> Result<Vec<PartTime>> {
    use crate::model::Formulation;
    use crate::model::net::{argmax_classes, candidate_edges, label_queries, occlusion_input};
    use tch::Tensor;
    if let Some(n) = torch_threads {
        tch::set_num_threads(n as i32);
        tch::set_num_interop_threads(n as i32);
    }
    let m = crate::dataset::manifest::read_manifest(dataset)?;
    let take: Vec<u32> = (0..m.scenes).take(cfg.train.batch).collect();
    let scenes = data::load_sources(dataset, &m, &take)?;
    let weights = data::class_weights(&scenes);
    let mut model = Model::new(cfg, cfg.train.seed)?;
    let aug = Augment { jitter: cfg.train.jitter, dropout: cfg.train.dropout_points };
    let members: Vec<usize> = (0..scenes.len()).collect();
    let batch = data::prepare(cfg, &scenes, &members, 0, aug);
    let reps = reps.max(1);
    let cpu = || thread_cpu_seconds().unwrap_or(f64::NAN) * 1000.0;
    // Least forward and backward ms of `reps` runs of `fwd` (returning the loss to backpropagate,
    // or None for Rust-side work).
    let least = |fwd: &mut dyn FnMut() -> Option<Tensor>| {
        let mut best = (f64::INFINITY, f64::INFINITY);
        for _ in 0..reps {
            let t = cpu();
            let y = fwd();
            let f = cpu() - t;
            let t = cpu();
            if let Some(y) = y {
                y.backward();
            }
            best = (best.0.min(f), best.1.min(cpu() - t));
        }
        best
    };
    let surrogate =
        |ys: &[&Tensor]| ys.iter().map(|y| y.sum(Kind::Float) * 0.5).fold(Tensor::from(0.0f32), |a, b| a + b);
    let mut out = Vec::new();
    let mut push = |part: String, (f, b): (f64, f64)| out.push(PartTime { part, forward_ms: f, backward_ms: b });
    let net = &model.net;
    let n = batch.nodes() as i64;
    let pts = Tensor::from_slice(&batch.points).view([n * cfg.encoder.points as i64, 3]);
    for form in [Formulation::Direct, Formulation::Factored] {
        let t = least(&mut || Some(surrogate(&[&net.encoder.forward_with(&pts, &batch.index, form)])));
        push(format!("PointNet++ encoder ({form:?}, {n} instances)"), t);
    }
    let h_id = tch::no_grad(|| net.encoder.forward(&pts, &batch.index)).set_requires_grad(true);
    push("local head".into(), least(&mut || Some(surrogate(&[&net.local.forward(&h_id, true)]))));
    let local = tch::no_grad(|| net.local.forward(&h_id, false));
    let classes = argmax_classes(&local)?;
    let t = least(&mut || {
        let _ = candidate_edges(&batch, &classes, &cfg.graph);
        None
    });
    push("candidate graph (Rust)".into(), t);
    let (_, _, edges, prior) = candidate_edges(&batch, &classes, &cfg.graph);
    let x = Tensor::cat(&[&h_id, &local], 1).detach().set_requires_grad(true);
    let h_gnn = match &net.gnn {
        Some(gnn) => {
            push("GINE backbone".into(), least(&mut || Some(surrogate(&[&gnn.forward(&x, &edges, true)]))));
            tch::no_grad(|| gnn.forward(&x, &edges, false))
        }
        None => h_id.detach(),
    };
    let h = Tensor::cat(&[&h_id.detach(), &h_gnn], 1).narrow(1, 0, cfg.node_dim() as i64).set_requires_grad(true);
    for form in [Formulation::Direct, Formulation::Factored] {
        let t = least(&mut || {
            let o = net.heads.forward_with(&h, &edges.src, &edges.dst, &prior, true, form);
            Some(surrogate(&[&o.node_logits, &o.offset, &o.extent, &o.exist_logits, &o.rel_logits]))
        });
        push(format!("node and edge heads ({form:?}, {} edges)", edges.src.size()[0]), t);
    }
    let queries = label_queries(&batch);
    let far = cfg.occlusion.far_field.then_some(&classes[..]);
    if far.is_some() {
        let t = least(&mut || {
            let _ = occlusion_input(&batch, &queries, far);
            None
        });
        push("occlusion input with the far-field cover (Rust)".into(), t);
    }
    let (inp, l) = occlusion_input(&batch, &queries, far);
    let f = inp.fruit.size()[0];
    let real = inp.mask.to_kind(Kind::Float).sum(Kind::Float).double_value(&[]) / (f * l as i64).max(1) as f64;
    for form in [Formulation::Direct, Formulation::Factored] {
        let t = least(&mut || {
            let o = net.occl.forward_with(&h, &inp, true, form);
            Some(surrogate(&[&o.union_logits, &o.potential_logits, &o.rank_logits]))
        });
        push(format!("occlusion module ({form:?}, {f} fruits × {l} slots, {:.0} % real)", 100.0 * real), t);
    }
    let full = net.forward(&batch, Stage::Full, QueryMode::Labels, true)?;
    let mut failed = None;
    let t = least(&mut || match crate::train::targets::build_targets(&batch, &full, cfg, &weights) {
        Ok(tg) => {
            let _ = crate::train::targets::compute_losses(&full, &tg, cfg, Stage::Full);
            None
        }
        Err(e) => {
            failed = Some(e);
            None
        }
    });
    if let Some(e) = failed {
        return Err(e);
    }
    push("targets and losses".into(), t);
    let mut opt = optim::AdamW::new(&model.vs, cfg.train.betas, cfg.train.adam_eps, cfg.train.weight_decay);
    let t = least(&mut || {
        opt.step(cfg.train.lr, 0.0);
        None
    });
    push("AdamW update".into(), t);
    for form in [Formulation::Direct, Formulation::Factored] {
        model.net.formulation = form;
        let mut opt = optim::AdamW::new(&model.vs, cfg.train.betas, cfg.train.adam_eps, cfg.train.weight_decay);
        let mut failed = None;
        let t = least(&mut || {
            if let Err(e) = train_step(&model, &mut opt, &batch, Stage::Full, cfg.train.lr, &weights) {
                failed = Some(e);
            }
            None
        });
        if let Some(e) = failed {
            return Err(e);
        }
        push(format!("whole training step ({form:?})"), t);
    }
    Ok(out)
}

/// The profile as a table.
pub fn profile_table(parts: &[PartTime]) -> String {
    use crate::util::text_table::{Align, TextTable};
    let mut t = TextTable::new(&[
        ("part", Align::Left),
        ("forward ms", Align::Right),
        ("backward ms", Align::Right),
        ("total ms", Align::Right),
    ]);
    for p in parts {
        t.row(vec![
            p.part.clone(),
            format!("{:.1}", p.forward_ms),
            format!("{:.1}", p.backward_ms),
            format!("{:.1}", p.forward_ms + p.backward_ms),
        ]);
    }
    t.render()
}
