//! Direction-conditioned occlusion module (paper §IV-F, Fig. 3).
//!
//! Per fruit i with candidate leaves O_i (padded to L per batch):
//! tokens x_j = [h_j ‖ g_ij] → leaf-set self-attention encoder (once per fruit) → h^ctx_j;
//! q_ik = MLP_q([h_i ‖ e_k]); k_ijk, v_ijk = MLP_k/v([h^ctx_j ‖ g_ij ‖ r_ijk]);
//! ŝ_ijk = ⟨q_ik, k_ijk⟩ / √D_A (the potential logit); α = softmax_j(ŝ / T);
//! c_ik = Σ_j α v_ijk; û_ik = σ(FFN_u([q_ik ‖ c_ik])); rank logits
//! r̂_ijk = FFN_r([q_ik ‖ c_ik ‖ v_ijk ‖ ŝ_ijk]). With `far_field` on, the union head reads
//! [q_ik ‖ c_ik ‖ φ_ik] ([`super::far_field`]).

use super::attention::EncoderLayer;
use super::config::{LeafEncoder, OcclusionConfig};
use super::far_field::FAR_FIELD_DIM;
use super::formulation::Formulation;
use super::mlp::Mlp;
use crate::graph::PAIR_GEOMETRY_DIM;
use crate::occlusion::K;
use tch::nn::{self, Module};
use tch::{Kind, Tensor};

/// Width of r_ijk.
pub const CUE_DIM: usize = 2;
/// Logit used for padded leaves (finite, so that an empty leaf set gives no NaN).
const MASKED: f64 = -1e9;

/// The occlusion queries of a batch.
#[derive(Debug)]
pub struct OcclusionInput {
    /// Fruit node index per query fruit `[F]`.
    pub fruit: Tensor,
    /// Candidate leaf node indices `[F, L]` (padding: 0).
    pub leaf: Tensor,
    /// Real candidates `[F, L]` (bool).
    pub mask: Tensor,
    /// Pair geometry g_ij `[F, L, 11]`.
    pub pair: Tensor,
    /// Direction cues r_ijk `[F, K, L, 2]`.
    pub cues: Tensor,
    /// Far-field cover φ_ik `[F, K, 2]` (present when the config's `far_field` is on).
    pub far: Option<Tensor>,
}

/// Outputs per (fruit, direction, leaf).
#[derive(Debug)]
pub struct OcclusionOutputs {
    /// Union logits `[F, K]` (û = σ).
    pub union_logits: Tensor,
    /// Potential logits ŝ `[F, K, L]`.
    pub potential_logits: Tensor,
    /// Rank logits r̂ `[F, K, L]` (padded leaves: a large negative value).
    pub rank_logits: Tensor,
    /// Attention weights α `[F, K, L]`.
    pub attention: Tensor,
}

/// The module.
#[derive(Debug)]
pub struct OcclusionModule {
    cfg: OcclusionConfig,
    token: nn::Linear,
    layers: Vec<EncoderLayer>,
    dir_embed: nn::Embedding,
    q: Mlp,
    k: Mlp,
    v: Mlp,
    union: Mlp,
    rank: Mlp,
}

impl OcclusionModule {
    /// A module for node features of width `node_dim`.
    pub fn new(p: nn::Path, node_dim: usize, cfg: &OcclusionConfig, hidden: usize, dropout: f64) -> Self {
        let g = if cfg.pair_geometry { PAIR_GEOMETRY_DIM } else { 0 };
        let r = if cfg.direction_cues { CUE_DIM } else { 0 };
        let per_dir = cfg.leaf_encoder == LeafEncoder::SelfAttentionPerDirection;
        let token_in = node_dim + g + if per_dir { r + cfg.dir_embed } else { 0 };
        let attend = cfg.leaf_encoder != LeafEncoder::Independent;
        let w = cfg.width;
        let a = cfg.attn_dim;
        Self {
            cfg: cfg.clone(),
            token: nn::linear(&p / "token", token_in as i64, w as i64, Default::default()),
            layers: (0..cfg.layers)
                .map(|l| EncoderLayer::new(&p / format!("sa{l}"), w, cfg.heads, cfg.ffn, dropout, attend))
                .collect(),
            dir_embed: nn::embedding(&p / "dir_embed", K as i64, cfg.dir_embed as i64, Default::default()),
            q: Mlp::new(&p / "mlp_q", node_dim + cfg.dir_embed, &[hidden], a, dropout),
            k: Mlp::new(&p / "mlp_k", w + g + r, &[hidden], a, dropout),
            v: Mlp::new(&p / "mlp_v", w + g + r, &[hidden], a, dropout),
            union: Mlp::new(
                &p / "ffn_union",
                2 * a + if cfg.far_field { FAR_FIELD_DIM } else { 0 },
                &[hidden],
                1,
                dropout,
            ),
            rank: Mlp::new(&p / "ffn_rank", 3 * a + 1, &[hidden], 1, dropout),
        }
    }

    fn encode(&self, x: &Tensor, mask: &Tensor, train: bool) -> Tensor {
        let mut t = self.token.forward(x);
        for l in &self.layers {
            t = l.forward(&t, mask, train);
        }
        t
    }

    /// Runs the module on node features `h` `[N, node_dim]`.
    pub fn forward(&self, h: &Tensor, inp: &OcclusionInput, train: bool) -> OcclusionOutputs {
        self.forward_with(h, inp, train, Formulation::Factored)
    }

    /// [`OcclusionModule::forward`] in the given formulation (both compute the same function;
    /// with dropout on, `Factored` draws its per-leaf masks on the real pairs only).
    pub fn forward_with(
        &self,
        h: &Tensor,
        inp: &OcclusionInput,
        train: bool,
        formulation: Formulation,
    ) -> OcclusionOutputs {
        let (f, l) = inp.leaf.size2().unwrap_or((0, 0));
        let k = K as i64;
        let dev = h.device();
        let nd = h.size()[1];
        let h_leaf = h.index_select(0, &inp.leaf.reshape([f * l])).view([f, l, nd]);
        let h_fruit = h.index_select(0, &inp.fruit);
        let e = self.dir_embed.forward(&Tensor::arange(k, (Kind::Int64, dev))); // [K, E]
        let de = e.size()[1];
        let per_dir = self.cfg.leaf_encoder == LeafEncoder::SelfAttentionPerDirection;
        // Contextualised leaf tokens: [F, L, W], or [F, K, L, W] per direction (A1).
        let ctx = if per_dir {
            let mut parts = vec![h_leaf.unsqueeze(1).expand([f, k, l, nd], false)];
            if self.cfg.pair_geometry {
                parts.push(inp.pair.unsqueeze(1).expand([f, k, l, PAIR_GEOMETRY_DIM as i64], false));
            }
            if self.cfg.direction_cues {
                parts.push(inp.cues.shallow_clone());
            }
            parts.push(e.view([1, k, 1, de]).expand([f, k, l, de], false));
            let x = Tensor::cat(&parts, 3);
            let c = x.size()[3];
            let x = x.reshape([f * k, l, c]);
            let mask = inp.mask.unsqueeze(1).expand([f, k, l], false).reshape([f * k, l]);
            self.encode(&x, &mask, train).view([f, k, l, self.cfg.width as i64])
        } else {
            let x = if self.cfg.pair_geometry { Tensor::cat(&[h_leaf, inp.pair.shallow_clone()], 2) } else { h_leaf };
            self.encode(&x, &inp.mask, train)
        };
        let q = match formulation {
            Formulation::Direct => {
                let q_in = Tensor::cat(
                    &[h_fruit.unsqueeze(1).expand([f, k, nd], false), e.unsqueeze(0).expand([f, k, de], false)],
                    2,
                );
                self.q.forward(&q_in, train)
            }
            Formulation::Factored => {
                // MLP_q's first layer on [h_i ‖ e_k]: the fruit block per fruit, the embedding
                // block per direction, summed by broadcasting.
                let pre = (self.q.first_part(&h_fruit, 0) + self.q.bias(0)).unsqueeze(1)
                    + self.q.first_part(&e, nd).unsqueeze(0);
                self.q.tail(&pre, train)
            }
        }; // [F, K, A]
        match formulation {
            Formulation::Direct => self.direct(&ctx, &q, inp, train),
            Formulation::Factored => self.factored(&ctx, &q, inp, train),
        }
    }

    /// û's logits `[F, K]` from [q ‖ c] `[F, K, 2A]` and φ where the input has it
    /// ([`super::net::occlusion_input`] builds it exactly when the config's `far_field` is on).
    fn union_logits(&self, qc: &Tensor, inp: &OcclusionInput, train: bool) -> Tensor {
        match &inp.far {
            Some(far) => self.union.forward(&Tensor::cat(&[qc, far], 2), train),
            None => self.union.forward(qc, train),
        }
        .squeeze_dim(2)
    }

    /// Attention pooling weights α `[F, K, L]` from the scores ŝ `[F, K, L]`.
    fn pool(&self, s: &Tensor, mask: &Tensor) -> Tensor {
        let (f, k, l) = s.size3().unwrap_or((0, 0, 0));
        let mask = mask.unsqueeze(1).expand([f, k, l], false);
        (s.masked_fill(&mask.logical_not(), MASKED) / self.cfg.temperature).softmax(2, Kind::Float)
            * mask.to_kind(Kind::Float)
    }

    /// Keys, values, pooling and heads on the concatenated inputs of every (fruit, direction,
    /// padded slot): `ctx` `[F, L, W]` (or `[F, K, L, W]`), `q` `[F, K, A]`.
    fn direct(&self, ctx: &Tensor, q: &Tensor, inp: &OcclusionInput, train: bool) -> OcclusionOutputs {
        let (f, l) = inp.leaf.size2().unwrap_or((0, 0));
        let k = K as i64;
        let per_dir = ctx.dim() == 4;
        let ctx = if per_dir { ctx.shallow_clone() } else { ctx.unsqueeze(1).expand([f, k, l, ctx.size()[2]], false) };
        let mut kv_parts = vec![ctx];
        if self.cfg.pair_geometry {
            kv_parts.push(inp.pair.unsqueeze(1).expand([f, k, l, PAIR_GEOMETRY_DIM as i64], false));
        }
        if self.cfg.direction_cues {
            kv_parts.push(inp.cues.shallow_clone());
        }
        let kv_in = Tensor::cat(&kv_parts, 3);
        let keys = self.k.forward(&kv_in, train); // [F, K, L, A]
        let vals = self.v.forward(&kv_in, train);
        let a = q.size()[2];
        let s = (q.unsqueeze(2) * &keys).sum_dim_intlist([3].as_slice(), false, Kind::Float) / (a as f64).sqrt(); // [F, K, L]
        let alpha = self.pool(&s, &inp.mask);
        let c = (alpha.unsqueeze(3) * &vals).sum_dim_intlist([2].as_slice(), false, Kind::Float); // [F, K, A]
        let qc = Tensor::cat(&[q.shallow_clone(), c], 2);
        let union_logits = self.union_logits(&qc, inp, train);
        let rank_in = Tensor::cat(&[qc.unsqueeze(2).expand([f, k, l, 2 * a], false), vals, s.unsqueeze(3)], 3);
        let mask = inp.mask.unsqueeze(1).expand([f, k, l], false);
        let rank_logits = self.rank.forward(&rank_in, train).squeeze_dim(3).masked_fill(&mask.logical_not(), MASKED);
        OcclusionOutputs { union_logits, potential_logits: s, rank_logits, attention: alpha }
    }

    /// The same function on the real (fruit, leaf) pairs only, the direction-independent blocks
    /// once per pair: MLP_k's and MLP_v's first layers on [h^ctx ‖ g ‖ r] split by block (h^ctx
    /// and g once per pair, broadcast over the K directions; r per direction); keys and values
    /// never formed (⟨q, W₂ z + b₂⟩ = ⟨W₂ᵀ q, z⟩ + ⟨q, b₂⟩, Σ α (W₂ z + b₂) = W₂ Σ α z + (Σ α) b₂);
    /// FFN_r's first layer on [q ‖ c ‖ v ‖ ŝ] split likewise, the [q ‖ c] block once per (fruit,
    /// direction) and W_v W₂ folded into one product. Padded slots get ŝ = 0 (the direct form
    /// gives them a meaningless finite score; every consumer masks them) and the same masked
    /// rank logit. Dropout masks are drawn on the real pairs only, so with dropout on the two
    /// formulations draw different (equally distributed) masks.
    fn factored(&self, ctx: &Tensor, q: &Tensor, inp: &OcclusionInput, train: bool) -> OcclusionOutputs {
        let (f, l) = inp.leaf.size2().unwrap_or((0, 0));
        let k = K as i64;
        let a = q.size()[2];
        let w = self.cfg.width as i64;
        let dev = q.device();
        // Real pairs in row-major order: flat slot fruit·L + j, and the fruit.
        let flat = inp.mask.reshape([f * l]).nonzero().squeeze_dim(1); // [P]
        let pf = flat.floor_divide_scalar(l);
        let p = flat.size()[0];
        // [F, L, …] (or [F, K, L, …]) → [P, …] (or [P, K, …]).
        let per_pair = |x: &Tensor| {
            if x.dim() == 4 {
                let c = x.size()[3];
                x.permute([0, 2, 1, 3]).reshape([f * l, k, c]).index_select(0, &flat)
            } else {
                x.reshape([f * l, x.size()[2]]).index_select(0, &flat)
            }
        };
        let ctx_p = per_pair(ctx);
        let pair_p = per_pair(&inp.pair);
        let cues_p = per_pair(&inp.cues); // [P, K, 2]
        let first = |m: &Mlp| {
            let g = if self.cfg.pair_geometry { PAIR_GEOMETRY_DIM as i64 } else { 0 };
            let mut shared = m.first_part(&ctx_p, 0) + m.bias(0);
            if self.cfg.pair_geometry {
                let pg = m.first_part(&pair_p, w);
                shared = if shared.dim() == 3 { shared + pg.unsqueeze(1) } else { shared + pg };
            }
            let shared = if shared.dim() == 3 { shared } else { shared.unsqueeze(1) };
            if self.cfg.direction_cues {
                m.first_part(&cues_p, w + g) + shared
            } else {
                let hd = shared.size()[2];
                shared.expand([p, k, hd], false).contiguous()
            }
        };
        let zk = self.k.activate(&first(&self.k), train); // [P, K, H]
        let zv = self.v.activate(&first(&self.v), train);
        let qk = q.matmul(self.k.weight(1)).index_select(0, &pf); // [P, K, H]
        let qb = q.matmul(&self.k.bias(1)).index_select(0, &pf); // [P, K]
        let s_p = ((zk * qk).sum_dim_intlist([2].as_slice(), false, Kind::Float) + qb) / (a as f64).sqrt(); // [P, K]
        // Scatter per-pair [P, K] values into [F, K, L] (`fill` in the padded slots).
        let dense = |x: &Tensor, fill: f64| {
            Tensor::full([f * l, k], fill, (Kind::Float, dev))
                .index_copy(0, &flat, x)
                .view([f, l, k])
                .permute([0, 2, 1])
                .contiguous()
        };
        let s = dense(&s_p, 0.0);
        let alpha = self.pool(&s, &inp.mask);
        let alpha_p = alpha.permute([0, 2, 1]).reshape([f * l, k]).index_select(0, &flat); // [P, K]
        let hv = zv.size()[2];
        let pooled = Tensor::zeros([f, k, hv], (Kind::Float, dev)).index_add(0, &pf, &(alpha_p.unsqueeze(2) * &zv)); // [F, K, H]
        let c = pooled.matmul(&self.v.weight(1).tr())
            + alpha.sum_dim_intlist([2].as_slice(), true, Kind::Float) * self.v.bias(1); // [F, K, A]
        let qc = Tensor::cat(&[q.shallow_clone(), c], 2);
        let union_logits = self.union_logits(&qc, inp, train);
        let r = &self.rank;
        let w_v = r.first_weight(2 * a, a); // [H, A]
        let fold = w_v.matmul(self.v.weight(1)); // [H, H_v]
        let per_fk = r.first_part(&qc, 0) + r.bias(0) + w_v.matmul(&self.v.bias(1)); // [F, K, H]
        let w_s = r.first_weight(3 * a, 1).squeeze_dim(1); // [H]
        let pre = zv.matmul(&fold.tr()) + per_fk.index_select(0, &pf) + s_p.unsqueeze(2) * w_s;
        let rank_p = r.tail(&pre, train).squeeze_dim(2); // [P, K]
        let rank_logits = dense(&rank_p, MASKED);
        OcclusionOutputs { union_logits, potential_logits: s, rank_logits, attention: alpha }
    }
}
