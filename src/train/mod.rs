//! `sgdor train`: curriculum training of SG-DOR with AdamW and a cosine schedule, per-epoch
//! history and checkpoints, bit-identical resume (`sgdor bench train` times it).
//!
//! A model folder holds `config.json`, `model.safetensors` (the latest epoch's weights),
//! `optim.safetensors` (AdamW moments), `state.json` (epochs done) and `history.csv`.

pub mod data;
pub mod history;
pub mod optim;
pub mod targets;

use crate::error::{Setting, SettingError};
use crate::metrics::{RankedCandidate, RankingSummary, edge_exist_f1, occl_dir_f1};
use crate::model::checkpoint::{Model, WEIGHTS_FILE, copy_into, read_config, read_tensors};
use crate::model::config::ModelConfig;
use crate::model::infer::infer;
use crate::model::input::{Augment, SceneSource};
use crate::model::losses::Stage;
use crate::model::net::{PreparedBatch, QueryMode};
use crate::occlusion::K;
use crate::util::csv_rows::{read_csv, to_csv};
use crate::util::{derive_seed, write_atomic};
use anyhow::{Context, Result, bail};
use history::HistoryRow;
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

/// Optimizer-state file.
pub const OPTIM_FILE: &str = "optim.safetensors";
/// Progress file.
pub const STATE_FILE: &str = "state.json";
/// Per-epoch history.
pub const HISTORY_FILE: &str = "history.csv";

/// What `state.json` records.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainState {
    /// Epochs completed.
    pub epochs_done: usize,
    /// Optimizer steps taken.
    pub steps: i64,
    /// Dataset it trains on (as given).
    pub dataset: String,
    /// Class weights in use.
    pub class_weights: [f32; 4],
    /// The observation it trains on (absent: complete clouds).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub observation: Option<String>,
    /// The model folder whose weights the run started from (absent: a fresh initialisation).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init: Option<String>,
}

/// Settings of a run.
#[derive(Clone, Debug)]
pub struct TrainOptions {
    /// Dataset folder.
    pub dataset: PathBuf,
    /// Train (and validate) on this observation of every scene (`None`: the complete clouds);
    /// targets stay those of the complete geometry.
    pub observation: Option<String>,
    /// Model folder.
    pub out: PathBuf,
    /// Configuration (preset + variant + overrides).
    pub cfg: ModelConfig,
    /// Continue the run in `out`.
    pub resume: bool,
    /// Start from this model folder's weights instead of a fresh initialisation (fine-tuning,
    /// e.g. an occlusion-trained checkpoint on push labels). Its network must be the one `cfg`
    /// builds (same preset and variant); the optimiser and the schedule start afresh, and the
    /// curriculum is `cfg`'s (the binary and sweeps pass [`ModelConfig::fine_tune`]'s, none). A
    /// resumed run must name the same folder.
    pub init: Option<PathBuf>,
    /// Show a progress bar.
    pub progress: bool,
    /// Stop after this many epochs in total (the schedule still spans `cfg.train.epochs`), as an
    /// interrupted run would.
    pub stop_after_epochs: Option<usize>,
}

/// The curriculum stage of `epoch`.
pub fn stage_of(cfg: &ModelConfig, epoch: usize) -> Stage {
    if epoch < cfg.train.geom_from {
        Stage::Local
    } else if epoch < cfg.train.full_from {
        Stage::Geometry
    } else {
        Stage::Full
    }
}

/// Seed of torch's RNG (dropout) before step `step`.
pub fn step_seed(seed: u64, step: i64) -> i64 {
    (derive_seed(seed ^ 0x70c4, step as u64) >> 1) as i64
}

/// Per-loss sums over steps.
#[derive(Clone, Debug, Default)]
pub struct LossMeans {
    sums: [f64; 9],
    total: f64,
    n: usize,
}

impl LossMeans {
    fn add(&mut self, v: [f64; 9], total: f64) {
        for (s, x) in self.sums.iter_mut().zip(v) {
            *s += x;
        }
        self.total += total;
        self.n += 1;
    }
    /// Mean total.
    pub fn total(&self) -> f64 {
        self.total / self.n.max(1) as f64
    }
    fn means(&self) -> [f64; 9] {
        self.sums.map(|s| s / self.n.max(1) as f64)
    }
}

/// One training step on a prepared batch: forward, losses, backward, AdamW. Returns the
/// individual losses and the total.
pub fn train_step(
    model: &Model,
    opt: &mut optim::AdamW,
    batch: &PreparedBatch,
    stage: Stage,
    lr: f64,
    class_weights: &[f32],
) -> Result<([f64; 9], f64)> {
    let cfg = &model.net.cfg;
    tch::manual_seed(step_seed(cfg.train.seed, opt.step));
    let out = model.net.forward(batch, stage, QueryMode::Labels, true)?;
    let t = targets::build_targets(batch, &out, cfg, class_weights)?;
    let losses = targets::compute_losses(&out, &t, cfg, stage);
    let total = losses.total(&cfg.loss, stage);
    let tv = total.double_value(&[]);
    if !tv.is_finite() {
        bail!("loss became {tv} at step {}", opt.step);
    }
    opt.zero_grad();
    total.backward();
    opt.step(lr, cfg.train.grad_clip);
    Ok((losses.values().map(|l| l.double_value(&[])), tv))
}

/// Validation figures of an epoch.
#[derive(Clone, Debug, Default)]
pub struct ValMetrics {
    /// Mean total loss (full objective, no augmentation, no dropout).
    pub loss: f64,
    /// NDCG@3 / R@1 / R@3 over ranking queries.
    pub ndcg3: f64,
    /// R@1.
    pub r1: f64,
    /// R@3.
    pub r3: f64,
    /// Occl Dir F1.
    pub occl_dir_f1: f64,
    /// Edge Exist F1.
    pub edge_f1: f64,
    /// Local-head accuracy.
    pub local_acc: f64,
}

/// Scores `model` on validation sources (frames predicted, as in `sgdor eval`).
pub fn validation_metrics(model: &Model, scenes: &[Arc<SceneSource>], class_weights: &[f32]) -> Result<ValMetrics> {
    let cfg = &model.net.cfg;
    let mut loss = 0.0;
    let mut ranking = RankingSummary::new();
    let mut unions = Vec::new();
    let mut edges = Vec::new();
    let (mut correct, mut nodes) = (0usize, 0usize);
    for s in scenes {
        let (batch, out) = infer(model, s.clone(), QueryMode::LabelsPredictedFrames)?;
        let t = targets::build_targets(&batch, &out, cfg, class_weights)?;
        loss += tch::no_grad(|| {
            targets::compute_losses(&out, &t, cfg, Stage::Full).total(&cfg.loss, Stage::Full).double_value(&[])
        });
        let pred: Vec<i64> =
            Vec::<i64>::try_from(out.local_logits.argmax(-1, false)).context("cannot read the local classes")?;
        let tc = s.targets.as_ref().map(|t| t.class.clone()).unwrap_or_default();
        correct += pred.iter().zip(&tc).filter(|(a, b)| a == b).count();
        nodes += tc.len();
        let (Some(occl), Some(heads)) = (&out.occl, &out.heads) else { continue };
        let l = out.max_leaves.max(1);
        let rank: Vec<f32> = Vec::<f32>::try_from(occl.rank_logits.contiguous().flatten(0, -1))
            .context("cannot read the rank logits")?;
        let un: Vec<f32> = Vec::<f32>::try_from(occl.union_logits.sigmoid().contiguous().flatten(0, -1))
            .context("cannot read the union predictions")?;
        let st = s.targets.as_ref().context("validation scene without targets")?;
        for (qi, q) in out.queries[0].iter().enumerate() {
            let Some(ti) = q.target else { continue };
            let f = &st.fruits[ti];
            for k in 0..K {
                // Slots back to candidates: a candidate scores its best instance, NaN without one.
                let n = f.candidate.last().map_or(0, |c| c + 1);
                let mut cands: Vec<RankedCandidate> =
                    (0..n).map(|j| RankedCandidate { leaf: j as u32, gain: 0.0, score: f64::NAN }).collect();
                for (slot, &j) in f.candidate.iter().enumerate() {
                    cands[j].gain = f.mass[slot][k] as f64;
                    if f.leaves[slot].is_some() {
                        cands[j].score = cands[j].score.max(rank[(qi * K + k) * l + slot] as f64);
                    }
                }
                ranking.push_query(&cands);
                unions.push((un[qi * K + k] as f64, f.union[k] as f64));
            }
        }
        let ex: Vec<f32> =
            Vec::<f32>::try_from(heads.exist_logits.sigmoid()).context("cannot read the edge probabilities")?;
        for (e, p) in out.graphs[0].edges.iter().zip(ex) {
            edges.push((p as f64, st.attach.contains_key(&(e.src, e.dst))));
        }
    }
    let means = ranking.means();
    Ok(ValMetrics {
        loss: loss / scenes.len().max(1) as f64,
        ndcg3: means.as_ref().map(|m| m.ndcg3).unwrap_or(f64::NAN),
        r1: means.as_ref().map(|m| m.recall1).unwrap_or(f64::NAN),
        r3: means.as_ref().map(|m| m.recall3).unwrap_or(f64::NAN),
        occl_dir_f1: occl_dir_f1(&unions).f1,
        edge_f1: if edges.is_empty() { f64::NAN } else { edge_exist_f1(&edges).f1 },
        local_acc: correct as f64 / nodes.max(1) as f64,
    })
}

fn stage_name(s: Stage) -> &'static str {
    match s {
        Stage::Local => "local",
        Stage::Geometry => "geometry",
        Stage::Full => "full",
    }
}

/// Summary of a finished run.
#[derive(Clone, Debug)]
pub struct TrainReport {
    /// Epochs completed in total.
    pub epochs: usize,
    /// Steps taken in total.
    pub steps: i64,
    /// Wall time of this invocation.
    pub seconds: f64,
    /// Mean train total of the last epoch.
    pub last_total: f64,
    /// Last validation metrics, if there was a validation split.
    pub last_val: Option<ValMetrics>,
}

/// Checks that the model folder `dir` can start a run of `cfg` ([`TrainOptions::init`]): its
/// `config.json` builds the same network (loss and training settings may differ).
pub fn check_init(dir: &std::path::Path, cfg: &ModelConfig) -> Result<()> {
    if !dir.is_dir() {
        return Err(SettingError::new(Setting::Init, format!("{}: no such model folder", dir.display())).into());
    }
    let stored = read_config(dir)?;
    let same_network = ModelConfig { loss: cfg.loss.clone(), train: cfg.train.clone(), ..stored.clone() } == *cfg;
    if !same_network {
        return Err(SettingError::new(
            Setting::Init,
            format!(
                "{}: builds another network (preset {}, variant {}{}) than this run (preset {}, variant {}{}); fine-tune with the same preset, variant and far-field switch",
                dir.display(),
                stored.preset,
                stored.variant,
                if stored.occlusion.far_field { ", far field" } else { "" },
                cfg.preset,
                cfg.variant,
                if cfg.occlusion.far_field { ", far field" } else { "" },
            ),
        )
        .into());
    }
    Ok(())
}

/// The weights of the model folder `dir` a run of `cfg` starts from, with the file they came
/// from ([`check_init`] first).
fn init_weights(
    dir: &std::path::Path,
    cfg: &ModelConfig,
) -> Result<(std::collections::BTreeMap<String, tch::Tensor>, PathBuf)> {
    check_init(dir, cfg)?;
    let path = dir.join(WEIGHTS_FILE);
    Ok((read_tensors(&path)?, path))
}

/// Trains (or resumes) a model; writes the model folder after every epoch.
pub fn train(opts: &TrainOptions) -> Result<TrainReport> {
    let t0 = Instant::now();
    let out = &opts.out;
    let state_path = out.join(STATE_FILE);
    let mut cfg = opts.cfg.clone();
    cfg.validate()?;
    let mut state: Option<TrainState> = None;
    if opts.resume {
        if !state_path.is_file() {
            bail!("{}: nothing to resume (no {STATE_FILE})", out.display());
        }
        let stored = read_config(out)?;
        if stored != cfg {
            return Err(SettingError::new(
                Setting::Resume,
                format!(
                    "{}: resuming with a different configuration than config.json (preset {}, variant {}, {} epochs); use the same settings",
                    out.display(),
                    stored.preset,
                    stored.variant,
                    stored.train.epochs
                ),
            )
            .into());
        }
        cfg = stored;
        let text =
            std::fs::read_to_string(&state_path).with_context(|| format!("{}: cannot read", state_path.display()))?;
        let st: TrainState =
            serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", state_path.display()))?;
        if st.observation != opts.observation {
            let name = |o: &Option<String>| {
                o.as_ref().map_or("the complete clouds".to_string(), |n| format!("observation `{n}`"))
            };
            return Err(SettingError::new(
                Setting::Resume,
                format!(
                    "{}: the run trained on {}, not {}; resume with the same observation",
                    out.display(),
                    name(&st.observation),
                    name(&opts.observation)
                ),
            )
            .into());
        }
        let given = opts.init.as_ref().map(|p| p.display().to_string());
        if st.init != given {
            let name =
                |o: &Option<String>| o.as_ref().map_or("a fresh initialisation".to_string(), |n| format!("`{n}`"));
            return Err(SettingError::new(
                Setting::Init,
                format!(
                    "{}: the run started from {}, not {}; resume with the same init",
                    out.display(),
                    name(&st.init),
                    name(&given)
                ),
            )
            .into());
        }
        state = Some(st);
    } else if state_path.exists() {
        return Err(SettingError::new(
            Setting::Resume,
            format!("{}: already holds a training run; resume it, or train into another folder", out.display()),
        )
        .into());
    }
    // Read before the dataset loads, so a wrong folder fails at once.
    let start_from = match (&opts.init, &state) {
        (Some(dir), None) => Some(init_weights(dir, &cfg)?),
        _ => None,
    };
    let (_manifest, train_set, val_all) =
        data::load_training_dataset(&opts.dataset, opts.observation.as_deref(), cfg.loss.rank_target)?;
    let val_set: Vec<Arc<SceneSource>> =
        if cfg.train.val_scenes == 0 { val_all } else { val_all.into_iter().take(cfg.train.val_scenes).collect() };
    let class_weights = match &state {
        Some(s) => s.class_weights,
        None if cfg.loss.class_weights => data::class_weights(&train_set),
        None => [1.0; 4],
    };
    let model = Model::new(&cfg, cfg.train.seed)?;
    if let Some((tensors, path)) = &start_from {
        copy_into(&model.vs, tensors, path)?;
    }
    let mut opt = optim::AdamW::new(&model.vs, cfg.train.betas, cfg.train.adam_eps, cfg.train.weight_decay);
    let mut history: Vec<HistoryRow> = Vec::new();
    let start_epoch = match &state {
        Some(s) => {
            let wp = out.join(WEIGHTS_FILE);
            copy_into(&model.vs, &read_tensors(&wp)?, &wp)?;
            opt.load(&out.join(OPTIM_FILE))?;
            history = read_csv(&out.join(HISTORY_FILE))?;
            s.epochs_done
        }
        None => {
            std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create", out.display()))?;
            0
        }
    };
    let aug = Augment { jitter: cfg.train.jitter, dropout: cfg.train.dropout_points };
    let mut last_total = f64::NAN;
    let mut last_val = None;
    let end = opts.stop_after_epochs.map_or(cfg.train.epochs, |s| s.min(cfg.train.epochs));
    for epoch in start_epoch..end {
        let te = Instant::now();
        let stage = stage_of(&cfg, epoch);
        let lr = optim::cosine_lr(cfg.train.lr, epoch, cfg.train.epochs);
        let batches = data::epoch_batches(train_set.len(), cfg.train.batch, cfg.train.seed, epoch);
        let bar = if opts.progress { ProgressBar::new(batches.len() as u64) } else { ProgressBar::hidden() };
        bar.set_style(
            ProgressStyle::with_template("{prefix} {bar:25} {pos}/{len} {elapsed} {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        bar.set_prefix(format!("epoch {}/{} {}", epoch + 1, cfg.train.epochs, stage_name(stage)));
        let rx = data::prefetch(cfg.clone(), train_set.clone(), batches, epoch, aug);
        let mut means = LossMeans::default();
        for batch in rx {
            let (v, total) = train_step(&model, &mut opt, &batch, stage, lr, &class_weights)?;
            means.add(v, total);
            let m = means.means();
            bar.set_message(format!(
                "loss {:.3} (local {:.3} geom {:.3} exist {:.3} union {:.3} pot {:.3} rank {:.3} cons {:.3})",
                means.total(),
                m[0],
                m[2],
                m[3],
                m[5],
                m[6],
                m[7],
                m[8]
            ));
            bar.inc(1);
        }
        bar.finish_and_clear();
        let val = if val_set.is_empty() { None } else { Some(validation_metrics(&model, &val_set, &class_weights)?) };
        let m = means.means();
        history.push(
            HistoryRow::new(epoch, stage_name(stage), lr, opt.step, te.elapsed().as_secs_f64())
                .with_train(means.total(), m)
                .with_val(val.as_ref()),
        );
        model.save(out)?;
        opt.save(&out.join(OPTIM_FILE))?;
        write_atomic(&out.join(HISTORY_FILE), &to_csv(&history)?)?;
        let st = TrainState {
            epochs_done: epoch + 1,
            steps: opt.step,
            dataset: opts.dataset.display().to_string(),
            class_weights,
            observation: opts.observation.clone(),
            init: opts.init.as_ref().map(|p| p.display().to_string()),
        };
        write_atomic(&state_path, format!("{}\n", serde_json::to_string_pretty(&st)?).as_bytes())?;
        if opts.progress {
            let v = val
                .as_ref()
                .map(|v| {
                    format!(
                        " | val loss {:.3} NDCG@3 {:.3} R@1 {:.3} DirF1 {:.3} EdgeF1 {:.3} acc {:.3}",
                        v.loss, v.ndcg3, v.r1, v.occl_dir_f1, v.edge_f1, v.local_acc
                    )
                })
                .unwrap_or_default();
            eprintln!(
                "epoch {}/{} {} lr {lr:.2e}: loss {:.4} in {:.0} s{v}",
                epoch + 1,
                cfg.train.epochs,
                stage_name(stage),
                means.total(),
                te.elapsed().as_secs_f64()
            );
        }
        last_total = means.total();
        last_val = val;
    }
    Ok(TrainReport {
        epochs: cfg.train.epochs,
        steps: opt.step,
        seconds: t0.elapsed().as_secs_f64(),
        last_total,
        last_val,
    })
}
