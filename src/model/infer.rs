//! Inference of a trained checkpoint on one scene (no gradients, eval mode, unaugmented sampling).

use super::checkpoint::Model;
use super::input::{Augment, SceneSource, sample_points};
use super::losses::Stage;
use super::net::{Output, PreparedBatch, QueryMode};
use crate::util::derive_seed;
use std::sync::Arc;

/// Seed stream of the (unaugmented) evaluation sampling; scene `n` uses `derive_seed(this, n)`.
pub const EVAL_SAMPLING_SEED: u64 = 0x5eed_e7a1;

/// Runs the network on one scene source without gradients, in eval mode.
pub fn infer(model: &Model, src: Arc<SceneSource>, mode: QueryMode) -> anyhow::Result<(PreparedBatch, Output)> {
    let cfg = &model.net.cfg;
    let pts = sample_points(&src, cfg.encoder.points, Augment::NONE, derive_seed(EVAL_SAMPLING_SEED, src.index as u64));
    let batch = PreparedBatch::new(cfg, vec![src], vec![pts]);
    let out = tch::no_grad(|| model.net.forward(&batch, Stage::Full, mode, false))?;
    Ok((batch, out))
}
