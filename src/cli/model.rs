//! `sgdor train` and `sgdor predict`: the SG-DOR network (feature `learn`).

use anyhow::Result;
use clap::Args;
use clap::builder::{PossibleValue, PossibleValuesParser};
use sgdor::model::ModelConfig;
use sgdor::model::config::{RankTarget, VARIANTS};
use std::path::PathBuf;

/// The presets, for `--preset`.
pub(super) fn preset() -> PossibleValuesParser {
    PossibleValuesParser::new(ModelConfig::PRESETS)
}

/// `sgdor train DIR --out DIR`.
#[derive(Args)]
pub struct TrainArgs {
    /// Dataset folder (with z-buffer labels).
    dir: PathBuf,
    /// Network and schedule preset.
    #[arg(long, default_value = "cpu", value_parser = preset())]
    preset: String,
    /// Table II variant.
    #[arg(long, default_value = "M0", value_parser = PossibleValuesParser::new(VARIANTS.map(|(k, what)| PossibleValue::new(k).help(what))))]
    variant: String,
    /// Model folder.
    #[arg(long)]
    out: PathBuf,
    /// Epochs (default: the preset's).
    #[arg(long)]
    epochs: Option<usize>,
    /// Seed (default 0).
    #[arg(long)]
    seed: Option<u64>,
    /// Training jitter σ in metres, in [0, 0.05] (default: the preset's 0.002; Table III uses
    /// 0.004).
    #[arg(long)]
    jitter: Option<f64>,
    /// Initial learning rate of the cosine schedule, in (0, 1] (default: the preset's 1e-3; a
    /// fine-tune with `--init` may want less).
    #[arg(long)]
    lr: Option<f64>,
    /// What the rank head learns to put first: mass (the occlusion labels, the paper's) or push
    /// (the gains of `sgdor label DIR --variant push`); the union head keeps the occlusion labels.
    #[arg(long, default_value = "mass", value_parser = super::one_of::<RankTarget>(RankTarget::ALL.map(|t| t.name())))]
    rank_target: RankTarget,
    /// The union head also reads the far-field cover: how much of the fruit's projected disc
    /// the points of leaves in front of it cover, all leaves and those outside the candidate set
    /// (which the attention never sees; docs/design.md#far-field-union-input). Not in the
    /// paper's model.
    #[arg(long)]
    far_field: bool,
    /// Continue the run in OUT.
    #[arg(long)]
    resume: bool,
    /// Start from this model folder's weights instead of a fresh initialisation (fine-tuning,
    /// e.g. an occlusion-trained checkpoint with `--rank-target push`); it must have the same
    /// preset and variant. Optimiser and schedule start afresh, and every head trains from the
    /// first epoch (no curriculum).
    #[arg(long, value_name = "MODEL")]
    init: Option<PathBuf>,
    /// Train on this observation of every scene (`sgdor observe DIR --name NAME`) instead of the
    /// complete clouds (`complete`, the default); targets stay those of the complete geometry.
    #[arg(long, value_name = "NAME")]
    observation: Option<String>,
}

impl TrainArgs {
    /// Trains (or resumes) into OUT.
    pub fn run(self) -> Result<()> {
        let mut cfg = ModelConfig::preset(&self.preset)?.with_variant(&self.variant)?;
        if let Some(e) = self.epochs {
            cfg.train.epochs = e;
        }
        if let Some(s) = self.seed {
            cfg.train.seed = s;
        }
        if let Some(j) = self.jitter {
            sgdor::limits::check_jitter(j).map_err(|e| anyhow::anyhow!("--jitter: {e}"))?;
            cfg.train.jitter = j;
        }
        if let Some(lr) = self.lr {
            sgdor::limits::check_lr(lr).map_err(|e| anyhow::anyhow!("--lr: {e}"))?;
            cfg.train.lr = lr;
        }
        cfg.loss.rank_target = self.rank_target;
        cfg.occlusion.far_field = self.far_field;
        if self.init.is_some() {
            cfg = cfg.fine_tune();
        }
        let r = sgdor::train::train(&sgdor::train::TrainOptions {
            dataset: self.dir,
            observation: sgdor::dataset::observation_choice(self.observation),
            out: self.out.clone(),
            cfg,
            resume: self.resume,
            init: self.init,
            progress: true,
            stop_after_epochs: None,
        })?;
        eprintln!("trained {} epochs ({} steps) in {:.0} s into {}", r.epochs, r.steps, r.seconds, self.out.display());
        Ok(())
    }
}

/// `sgdor predict INPUT --model DIR --out JSON`.
#[derive(Args)]
pub struct PredictArgs {
    /// Scene folder or PLY with x, y, z, instance (class optional).
    input: PathBuf,
    /// Model folder.
    #[arg(long)]
    model: PathBuf,
    /// Output JSON.
    #[arg(long)]
    out: PathBuf,
    /// Read this observation of the scene folder INPUT (`observed/NAME/cloud.ply`) instead of
    /// its complete cloud (`complete`, the default).
    #[arg(long, value_name = "NAME")]
    observation: Option<String>,
}

impl PredictArgs {
    /// Writes the predicted scene graph.
    pub fn run(self) -> Result<()> {
        let observation = sgdor::dataset::observation_choice(self.observation);
        let g = sgdor::model::predict::predict_to_file(&self.model, &self.input, observation.as_deref(), &self.out)?;
        eprintln!(
            "wrote {} ({} nodes, {} attachments, {} fruits)",
            self.out.display(),
            g.nodes.len(),
            g.attachments.len(),
            g.fruits.len()
        );
        Ok(())
    }
}
