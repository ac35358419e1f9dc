//! The network's full configuration: architecture, losses and training schedule, with the
//! presets `paper` and `cpu` and the ablation variants of the paper's Table II as switches.
//!
//! A checkpoint stores this struct as JSON beside its weights; loading refuses a config that
//! does not deserialize into the current struct (unknown or missing fields) or whose
//! `format` differs from [`MODEL_FORMAT`].

use crate::error::UnknownName;
use anyhow::{Result, bail};
use serde::{Deserialize, Serialize};

/// Format tag of checkpoints written by this version; bumped whenever the layout of the weights
/// for a given config changes.
pub const MODEL_FORMAT: &str = "sgdor-model/1";

/// Organ classes C (stem, leaf, peduncle, fruit).
pub const NUM_CLASSES: usize = 4;
/// Relation types of attachments: stem–leaf, stem–peduncle, peduncle–fruit.
pub const NUM_RELATIONS: usize = 3;
/// Edge feature width of the GINE backbone: Δc (3) and d (1).
pub const GNN_EDGE_DIM: usize = 4;
/// Edge prior width w_uv of the edge heads: Δc (3), d (1) and the three proposal flags.
pub const EDGE_PRIOR_DIM: usize = 7;

/// One multi-scale set-abstraction level of PointNet++ (MSG).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SaLevel {
    /// Centroids chosen by farthest point sampling.
    pub npoint: usize,
    /// Ball radii, metres, one per scale.
    pub radii: Vec<f32>,
    /// Neighbours gathered per ball (first in index order, padded with the first hit).
    pub nsample: Vec<usize>,
    /// Shared-MLP widths per scale.
    pub mlps: Vec<Vec<usize>>,
}

/// PointNet++ MSG encoder: set-abstraction levels then a group-all level.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EncoderConfig {
    /// Points per instance N_p.
    pub points: usize,
    /// MSG levels.
    pub levels: Vec<SaLevel>,
    /// Group-all MLP widths; the last is D, the width of h^id.
    pub global_mlp: Vec<usize>,
}

/// Which node features feed the heads and the occlusion module.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NodeFeatures {
    /// h = [h^id ‖ h^gnn] (the paper's model).
    Concat,
    /// h = h^gnn (A2 GNNOnly).
    GnnOnly,
    /// h = h^id (A3 EncOnly; the backbone is not built).
    EncOnly,
}

/// How leaf tokens are contextualised before the keys and values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LeafEncoder {
    /// Self-attention over the fruit's leaf set, once per fruit (the paper's model).
    SelfAttention,
    /// Self-attention over the leaf set separately per direction, tokens carrying e_k and r_ijk
    /// (A1 SAPerDir).
    SelfAttentionPerDirection,
    /// Each token through an MLP of the same depth, independently (B0 w/oSelfAttn).
    Independent,
}

/// The direction-conditioned occlusion module.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OcclusionConfig {
    /// Leaf-set encoder.
    pub leaf_encoder: LeafEncoder,
    /// Encoder layers (2; A0 uses 1).
    pub layers: usize,
    /// Token width.
    pub width: usize,
    /// Attention heads.
    pub heads: usize,
    /// Feed-forward width of the encoder layers.
    pub ffn: usize,
    /// Direction embedding width.
    pub dir_embed: usize,
    /// Projection width D_A of queries, keys and values.
    pub attn_dim: usize,
    /// Attention-pooling temperature T.
    pub temperature: f64,
    /// Pair geometry g_ij in the leaf tokens and in the keys/values (B1 turns it off, with r_ijk).
    pub pair_geometry: bool,
    /// Direction cues r_ijk in the keys/values.
    pub direction_cues: bool,
    /// Candidate radius around the fruit centroid, metres (when candidates come from predictions).
    pub candidate_radius: f32,
    /// The union head also reads the far-field cover φ_ik ([`super::far_field`]; not in the
    /// paper's model). Absent in a config file: off.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub far_field: bool,
}

/// Loss weights and supervised-set parameters (paper §IV-G).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LossConfig {
    /// Local (auxiliary) semantic head CE.
    pub local: f64,
    /// Relational semantic head CE.
    pub node: f64,
    /// Geometry Smooth L1 (offsets + extents).
    pub geom: f64,
    /// Smooth L1 transition, in the regression unit.
    pub geom_beta: f64,
    /// Regression unit, metres: heads output offsets and extents in this unit.
    pub geom_unit: f64,
    /// Edge existence weighted BCE.
    pub exist: f64,
    /// β, weight of positive edges.
    pub exist_pos_weight: f64,
    /// Relation-type CE on true edges.
    pub rel: f64,
    /// λ_union.
    pub union: f64,
    /// λ_pot.
    pub pot: f64,
    /// λ_rank.
    pub rank: f64,
    /// λ_cons.
    pub cons: f64,
    /// ε_pot gate.
    pub eps_pot: f64,
    /// τ_union of S_rank and S_cons.
    pub tau_union: f64,
    /// γ of the graded relevance m^γ.
    pub gamma: f64,
    /// Inverse-frequency class weights for both semantic CEs (computed from the training split).
    pub class_weights: bool,
    /// What the rank head learns to put first: the occlusion mass (the paper's) or the push
    /// gain of the push labels (`labels_push.json`; docs/design.md#training-on-push-labels).
    /// Absent in a config file: `mass`.
    #[serde(default, skip_serializing_if = "RankTarget::is_mass")]
    pub rank_target: RankTarget,
}

/// The relevance the rank loss ranks by.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RankTarget {
    /// The graded z-buffer mass m^γ on S_rank = {o ≥ τ, Σ m > 0} (paper §IV-G).
    #[default]
    Mass,
    /// The push gain max(gain, 0)^γ on the push queries with Σ gain⁺ > 0.
    Push,
}

impl RankTarget {
    /// Both, mass first.
    pub const ALL: [RankTarget; 2] = [RankTarget::Mass, RankTarget::Push];

    /// Name in config files, scenarios and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            RankTarget::Mass => "mass",
            RankTarget::Push => "push",
        }
    }

    /// Whether it is the paper's (the default, left out of written configs).
    pub fn is_mass(&self) -> bool {
        *self == RankTarget::Mass
    }
}

impl std::str::FromStr for RankTarget {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        Self::ALL
            .into_iter()
            .find(|t| t.name() == s)
            .ok_or_else(|| UnknownName::new("rank target", s, &Self::ALL.map(Self::name)))
    }
}

/// Training schedule and augmentation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// Epochs (the cosine schedule's T_max).
    pub epochs: usize,
    /// Scenes per step.
    pub batch: usize,
    /// Initial learning rate.
    pub lr: f64,
    /// AdamW weight decay.
    pub weight_decay: f64,
    /// AdamW β1, β2, ε.
    pub betas: [f64; 2],
    /// AdamW ε.
    pub adam_eps: f64,
    /// First epoch with the geometry heads.
    pub geom_from: usize,
    /// First epoch with the structure (node, edge) and occlusion heads.
    pub full_from: usize,
    /// Gaussian jitter σ, metres.
    pub jitter: f64,
    /// Fraction of the sampled points dropped and replaced by copies of kept ones.
    pub dropout_points: f64,
    /// Seed of weights, sampling, augmentation and dropout.
    pub seed: u64,
    /// Gradient-norm clip (0 = off).
    pub grad_clip: f64,
    /// Validation scenes scored per epoch for history.csv (0 = all).
    pub val_scenes: usize,
}

/// Everything that defines a trained model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// [`MODEL_FORMAT`].
    pub format: String,
    /// Preset it started from.
    pub preset: String,
    /// Variant key (M0 = full model).
    pub variant: String,
    /// Encoder.
    pub encoder: EncoderConfig,
    /// Local semantic head hidden width.
    pub local_hidden: usize,
    /// Candidate graph (E_kNN ∪ E_rad ∪ E_stem).
    pub graph: crate::graph::GraphConfig,
    /// Residual GINE layers.
    pub gnn_layers: usize,
    /// Residual GINE width G.
    pub gnn_hidden: usize,
    /// Dropout of the backbone and heads.
    pub dropout: f64,
    /// Node features downstream of the backbone.
    pub node_features: NodeFeatures,
    /// Hidden width of the prediction heads.
    pub head_hidden: usize,
    /// Occlusion module.
    pub occlusion: OcclusionConfig,
    /// Losses.
    pub loss: LossConfig,
    /// Training.
    pub train: TrainConfig,
}

/// Variant keys of the paper's Table II.
pub const VARIANTS: [(&str, &str); 12] = [
    ("M0", "SG-DOR (full model)"),
    ("B0", "w/oSelfAttn: leaf tokens through independent MLPs"),
    ("B1", "w/oPairGeom: no g_ij (nor r_ijk) in tokens, keys or values"),
    ("A0", "SAOneLayer: one self-attention layer"),
    ("A1", "SAPerDir: self-attention per direction"),
    ("A2", "GNNOnly: h = h^gnn"),
    ("A3", "EncOnly: h = h^id"),
    ("A4", "w/oRankLoss"),
    ("A5", "w/oPotLoss"),
    ("A6", "w/oConstLoss"),
    ("A7", "w/oUnionLoss"),
    ("A8", "UnionLossOnly (occlusion supervised by the union loss alone)"),
];

fn paper_encoder() -> EncoderConfig {
    // The paper fixes N_p = 128 and "PointNet++ with multi-scale grouping"; the levels follow
    // PointNet++'s MSG classifier scaled to 128 points and to organ sizes (metres).
    EncoderConfig {
        points: 128,
        levels: vec![
            SaLevel {
                npoint: 64,
                radii: vec![0.02, 0.04, 0.08],
                nsample: vec![16, 32, 64],
                mlps: vec![vec![32, 32, 64], vec![64, 64, 128], vec![64, 96, 128]],
            },
            SaLevel {
                npoint: 16,
                radii: vec![0.04, 0.08, 0.16],
                nsample: vec![16, 32, 32],
                mlps: vec![vec![64, 64, 128], vec![128, 128, 256], vec![128, 128, 256]],
            },
        ],
        global_mlp: vec![256, 512, 256],
    }
}

impl ModelConfig {
    /// The configuration of a fine-tune from a trained model (`train --init`): the curriculum's
    /// stages are for a fresh network, so every head trains from the first epoch.
    pub fn fine_tune(mut self) -> Self {
        self.train.geom_from = 0;
        self.train.full_from = 0;
        self
    }

    /// The paper's configuration (§V-A). Where the paper is silent (encoder widths, head
    /// widths, λ's, β, γ), values are ours and listed in docs/design.md#where-the-paper-is-silent.
    pub fn paper() -> Self {
        Self {
            format: MODEL_FORMAT.to_string(),
            preset: "paper".into(),
            variant: "M0".into(),
            encoder: paper_encoder(),
            local_hidden: 128,
            graph: crate::graph::GraphConfig::default(),
            gnn_layers: 4,
            gnn_hidden: 128,
            dropout: 0.1,
            node_features: NodeFeatures::Concat,
            head_hidden: 128,
            occlusion: OcclusionConfig {
                leaf_encoder: LeafEncoder::SelfAttention,
                layers: 2,
                width: 128,
                heads: 4,
                ffn: 256,
                dir_embed: 16,
                attn_dim: 128,
                temperature: 1.0,
                pair_geometry: true,
                direction_cues: true,
                candidate_radius: crate::occlusion::labels::CANDIDATE_RADIUS,
                far_field: false,
            },
            loss: LossConfig {
                local: 1.0,
                node: 1.0,
                geom: 0.2,
                geom_beta: 1.0,
                geom_unit: 0.01,
                exist: 1.0,
                exist_pos_weight: 4.0,
                rel: 1.0,
                union: 1.0,
                pot: 1.0,
                rank: 1.0,
                cons: 1.0,
                eps_pot: crate::occlusion::labels::EPS_POT as f64,
                tau_union: 0.5,
                gamma: 1.0,
                class_weights: true,
                rank_target: RankTarget::Mass,
            },
            train: TrainConfig {
                epochs: 100,
                batch: 8,
                lr: 1e-3,
                weight_decay: 1e-4,
                betas: [0.9, 0.999],
                adam_eps: 1e-8,
                geom_from: 6,
                full_from: 11,
                jitter: 0.002,
                dropout_points: 0.2,
                seed: 0,
                grad_clip: 0.0,
                val_scenes: 0,
            },
        }
    }

    /// The CPU preset: the paper's model with a smaller PointNet++ (fewer centroids and
    /// neighbours, narrower MLPs: the encoder dominates the cost of a step on two cores), 24
    /// epochs instead of 100 with the curriculum's stage boundaries scaled alike (geometry from
    /// epoch 2, everything from epoch 4), and 16 validation scenes scored per epoch. Every other
    /// setting is the paper's.
    pub fn cpu() -> Self {
        let mut c = Self::paper();
        c.preset = "cpu".into();
        c.encoder = EncoderConfig {
            points: 128,
            levels: vec![
                SaLevel {
                    npoint: 16,
                    radii: vec![0.02, 0.05],
                    nsample: vec![8, 16],
                    mlps: vec![vec![16, 32], vec![16, 32]],
                },
                SaLevel { npoint: 4, radii: vec![0.05, 0.15], nsample: vec![8, 8], mlps: vec![vec![64], vec![64]] },
            ],
            global_mlp: vec![128, 128],
        };
        c.train.epochs = 24;
        c.train.geom_from = 2;
        c.train.full_from = 4;
        c.train.val_scenes = 16;
        c
    }

    /// Names of the presets.
    pub const PRESETS: [&str; 2] = ["paper", "cpu"];

    /// A preset by name (one of [`ModelConfig::PRESETS`]).
    pub fn preset(name: &str) -> Result<Self, UnknownName> {
        match name {
            "paper" => Ok(Self::paper()),
            "cpu" => Ok(Self::cpu()),
            _ => Err(UnknownName::new("preset", name, &Self::PRESETS)),
        }
    }

    /// Applies a Table II variant (a switch on this config, not a different code path); `key`
    /// is one of [`VARIANTS`].
    pub fn with_variant(mut self, key: &str) -> Result<Self, UnknownName> {
        match key {
            "M0" => {}
            "B0" => self.occlusion.leaf_encoder = LeafEncoder::Independent,
            "B1" => {
                self.occlusion.pair_geometry = false;
                self.occlusion.direction_cues = false;
            }
            "A0" => self.occlusion.layers = 1,
            "A1" => self.occlusion.leaf_encoder = LeafEncoder::SelfAttentionPerDirection,
            "A2" => self.node_features = NodeFeatures::GnnOnly,
            "A3" => self.node_features = NodeFeatures::EncOnly,
            "A4" => self.loss.rank = 0.0,
            "A5" => self.loss.pot = 0.0,
            "A6" => self.loss.cons = 0.0,
            "A7" => self.loss.union = 0.0,
            "A8" => {
                self.loss.rank = 0.0;
                self.loss.pot = 0.0;
                self.loss.cons = 0.0;
            }
            _ => return Err(UnknownName::new("variant", key, &VARIANTS.map(|v| v.0))),
        }
        self.variant = key.to_string();
        Ok(self)
    }

    /// Width D of h^id.
    pub fn id_dim(&self) -> usize {
        *self.encoder.global_mlp.last().unwrap_or(&0)
    }

    /// Width of the node features h used downstream.
    pub fn node_dim(&self) -> usize {
        match self.node_features {
            NodeFeatures::Concat => self.id_dim() + self.gnn_hidden,
            NodeFeatures::GnnOnly => self.gnn_hidden,
            NodeFeatures::EncOnly => self.id_dim(),
        }
    }

    /// Whether the backbone exists.
    pub fn has_gnn(&self) -> bool {
        self.node_features != NodeFeatures::EncOnly && self.gnn_layers > 0
    }

    /// Checks consistency; the error names the bad field.
    pub fn validate(&self) -> Result<()> {
        if self.format != MODEL_FORMAT {
            bail!("field `format`: expected \"{MODEL_FORMAT}\", found \"{}\"", self.format);
        }
        let e = &self.encoder;
        if e.points == 0 || e.levels.is_empty() || e.global_mlp.is_empty() {
            bail!("field `encoder`: needs points > 0, at least one level and a global MLP");
        }
        let mut prev = e.points;
        for (i, l) in e.levels.iter().enumerate() {
            if l.npoint == 0 || l.npoint > prev {
                bail!("field `encoder.levels[{i}].npoint`: {} must lie in 1..={prev}", l.npoint);
            }
            if l.radii.is_empty() || l.radii.len() != l.nsample.len() || l.radii.len() != l.mlps.len() {
                bail!("field `encoder.levels[{i}]`: radii, nsample and mlps need one entry per scale");
            }
            if l.mlps.iter().any(|m| m.is_empty() || m.contains(&0))
                || l.nsample.contains(&0)
                || l.radii.iter().any(|r| !(r.is_finite() && *r > 0.0))
            {
                bail!("field `encoder.levels[{i}]`: widths, nsample and radii must be positive");
            }
            prev = l.npoint;
        }
        let o = &self.occlusion;
        if o.heads == 0 || !o.width.is_multiple_of(o.heads) {
            bail!("field `occlusion.width`: {} must be a multiple of occlusion.heads {}", o.width, o.heads);
        }
        if o.layers == 0 || o.attn_dim == 0 || o.dir_embed == 0 || (o.temperature.is_nan() || o.temperature <= 0.0) {
            bail!("field `occlusion`: layers, attn_dim, dir_embed and temperature must be positive");
        }
        if self.gnn_hidden == 0 || self.head_hidden == 0 || self.local_hidden == 0 {
            bail!("field `gnn_hidden`/`head_hidden`/`local_hidden`: must be positive");
        }
        if !(0.0..1.0).contains(&self.dropout) || !(0.0..1.0).contains(&self.train.dropout_points) {
            bail!("field `dropout`/`train.dropout_points`: must lie in [0, 1)");
        }
        if self.train.batch == 0 || self.train.epochs == 0 {
            bail!("field `train.batch`/`train.epochs`: must be positive");
        }
        self.graph.validate().map_err(|e| anyhow::anyhow!(e))?;
        self.check_sizes()
    }

    /// Refuses sizes no CPU or GPU could hold (a `config.json` edited to a width of 10⁹ would
    /// abort on allocation) and loss weights or rates that are not finite.
    fn check_sizes(&self) -> Result<()> {
        let e = &self.encoder;
        let o = &self.occlusion;
        let widths = e.levels.iter().flat_map(|l| l.mlps.iter().flatten()).chain(&e.global_mlp).chain([
            &o.width,
            &o.ffn,
            &o.attn_dim,
            &o.dir_embed,
            &self.gnn_hidden,
            &self.head_hidden,
            &self.local_hidden,
        ]);
        if let Some(w) = widths.copied().find(|&w| w > MAX_WIDTH) {
            bail!("field `encoder`/`occlusion`/`*_hidden`: layer width {w} is beyond the allowed {MAX_WIDTH}");
        }
        let samples = e.levels.iter().flat_map(|l| &l.nsample);
        if e.points > MAX_POINTS || samples.copied().any(|n| n > MAX_POINTS) {
            bail!("field `encoder.points`/`nsample`: counts beyond {MAX_POINTS} points are not allowed");
        }
        if o.layers > MAX_LAYERS || o.heads > MAX_LAYERS || self.gnn_layers > MAX_LAYERS {
            bail!("field `occlusion.layers`/`occlusion.heads`/`gnn_layers`: at most {MAX_LAYERS}");
        }
        if self.train.batch > 4096 || self.train.epochs > 100_000 {
            bail!("field `train.batch`/`train.epochs`: at most 4096 / 100000");
        }
        let t = &self.train;
        if [t.lr, t.weight_decay, t.adam_eps, t.jitter, t.grad_clip, o.temperature].iter().any(|v| !v.is_finite()) {
            bail!("field `train`/`occlusion.temperature`: rates, jitter and temperature must be finite");
        }
        for (name, v) in
            [("lr", t.lr), ("weight_decay", t.weight_decay), ("jitter", t.jitter), ("grad_clip", t.grad_clip)]
        {
            if v < 0.0 {
                bail!("field `train.{name}`: {v} must not be negative");
            }
        }
        Ok(())
    }
}

/// Widest layer a config may ask for (the paper's widest is 1024).
const MAX_WIDTH: usize = 8192;
/// Most points per instance or neighbourhood a config may ask for.
const MAX_POINTS: usize = 65_536;
/// Most layers or attention heads of one kind.
const MAX_LAYERS: usize = 64;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_and_variants_validate() {
        for p in ["paper", "cpu"] {
            for (v, _) in VARIANTS {
                let c = ModelConfig::preset(p).unwrap().with_variant(v).unwrap();
                c.validate().unwrap();
                let json = serde_json::to_string(&c).unwrap();
                assert_eq!(serde_json::from_str::<ModelConfig>(&json).unwrap(), c);
            }
        }
        assert!(ModelConfig::cpu().with_variant("A9").unwrap_err().to_string().contains("B0"));
        assert!(ModelConfig::preset("gpu").is_err());
    }

    /// The far-field switch is written only when on, so the config of every checkpoint trained
    /// before it (and every cell fingerprint made from one) reads back and serialises unchanged.
    #[test]
    fn the_far_field_switch_is_absent_when_off() {
        let off = ModelConfig::cpu();
        let json = serde_json::to_string(&off).unwrap();
        assert!(!json.contains("far_field"), "{json}");
        let mut on = off.clone();
        on.occlusion.far_field = true;
        let json = serde_json::to_string(&on).unwrap();
        assert!(json.contains("\"far_field\":true"), "{json}");
        assert_eq!(serde_json::from_str::<ModelConfig>(&json).unwrap(), on);
        let shipped =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/models/sgdor-cpu/config.json")).unwrap();
        let cfg: ModelConfig = serde_json::from_str(&shipped).unwrap();
        assert!(!cfg.occlusion.far_field);
    }
}
