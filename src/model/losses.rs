//! Training objectives (paper §IV-G): weighted CE on both semantic heads, Smooth L1 on the
//! geometry, weighted BCE on edge existence (β > 1), CE on the relation type of true edges, and
//! the four occlusion losses with their supervised sets S_pot, S_rank, S_cons.

use super::config::{LossConfig, RankTarget};
use tch::{Kind, Reduction, Tensor};

/// Supervision of a batch (same node / edge / query order as the forward pass).
#[derive(Debug)]
pub struct Targets {
    /// Ground-truth class per node `[N]` (i64).
    pub class: Tensor,
    /// Class weights `[C]`.
    pub class_weights: Tensor,
    /// Centroid offsets (true centroid − observed mean) in the regression unit `[N, 3]`.
    pub offset: Tensor,
    /// True extents in the regression unit `[N, 3]`.
    pub extent: Tensor,
    /// Edge exists (1) or not (0) `[E]` (f32).
    pub exist: Tensor,
    /// Relation type per edge, −100 on negatives `[E]` (i64).
    pub rel: Tensor,
    /// Union targets o_ik `[F, K]`.
    pub union: Tensor,
    /// Potentials p_ijk `[F, K, L]`.
    pub potential: Tensor,
    /// Masses (graded relevance before γ) `[F, K, L]`; with the push rank target, the push
    /// relevance max(gain, 0) instead (`train::data`).
    pub mass: Tensor,
}

/// The individual losses of a step (scalar tensors; zero when their set is empty).
#[derive(Debug)]
pub struct Losses {
    /// Local semantic CE.
    pub local: Tensor,
    /// Relational semantic CE.
    pub node: Tensor,
    /// Geometry Smooth L1.
    pub geom: Tensor,
    /// Edge existence BCE.
    pub exist: Tensor,
    /// Relation type CE.
    pub rel: Tensor,
    /// Union BCE.
    pub union: Tensor,
    /// Potential BCE on S_pot.
    pub pot: Tensor,
    /// Listwise rank CE on S_rank.
    pub rank: Tensor,
    /// Noisy-OR consistency MSE on S_cons.
    pub cons: Tensor,
}

/// Names of the losses in [`Losses::values`] order.
pub const LOSS_NAMES: [&str; 9] = ["local", "node", "geom", "exist", "rel", "union", "pot", "rank", "cons"];

/// Curriculum stage of a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Stage {
    /// Local semantic head only.
    Local,
    /// + geometry.
    Geometry,
    /// Everything.
    Full,
}

fn masked_mean(x: &Tensor, mask: &Tensor) -> Tensor {
    let m = mask.to_kind(Kind::Float);
    (x * &m).sum(Kind::Float) / m.sum(Kind::Float).clamp_min(1.0)
}

/// Semantic CE with class weights (weighted mean).
pub fn class_loss(logits: &Tensor, target: &Tensor, weights: &Tensor) -> Tensor {
    if target.numel() == 0 {
        return logits.sum(Kind::Float) * 0.0;
    }
    logits.cross_entropy_loss::<&Tensor>(target, Some(weights), Reduction::Mean, -100, 0.0)
}

/// Geometry: Σ over axes of Smooth L1 on offsets plus extents, mean over nodes.
pub fn geom_loss(offset: &Tensor, extent: &Tensor, t: &Targets, beta: f64) -> Tensor {
    let n = offset.size()[0].max(1) as f64;
    let a = offset.smooth_l1_loss(&t.offset, Reduction::Sum, beta);
    let b = extent.smooth_l1_loss(&t.extent, Reduction::Sum, beta);
    (a + b) / n
}

/// Occlusion losses: (union, pot, rank, cons).
pub fn occlusion_losses(
    union_logits: &Tensor,
    pot_logits: &Tensor,
    rank_logits: &Tensor,
    mask: &Tensor,
    t: &Targets,
    cfg: &LossConfig,
) -> [Tensor; 4] {
    let (f, k, l) = pot_logits.size3().unwrap_or((0, 0, 0));
    let zero = || union_logits.sum(Kind::Float) * 0.0;
    if f == 0 || l == 0 {
        return [
            if f == 0 {
                zero()
            } else {
                union_logits.binary_cross_entropy_with_logits::<Tensor>(&t.union, None, None, Reduction::Mean)
            },
            zero(),
            zero(),
            zero(),
        ];
    }
    let mask = mask.unsqueeze(1).expand([f, k, l], false).to_kind(Kind::Float);
    // L_union over all (i, k).
    let l_union = union_logits.binary_cross_entropy_with_logits::<Tensor>(&t.union, None, None, Reduction::Mean);
    // ε-gated potentials; S_pot = real candidates of directions with any leaf occlusion (o > 0).
    let gate = t.potential.ge(cfg.eps_pot).to_kind(Kind::Float) * &mask;
    let p_gated = &t.potential * &gate;
    let informative = t.union.gt(0.0).to_kind(Kind::Float).unsqueeze(2);
    let s_pot = &mask * &informative;
    let bce = pot_logits.binary_cross_entropy_with_logits::<Tensor>(&p_gated, None, None, Reduction::None);
    let l_pot = masked_mean(&bce, &s_pot);
    // Listwise rank CE on S_rank = {o ≥ τ, Σ m > 0}; m gated like p, raised to γ. With the push
    // target `t.mass` holds the push relevance max(gain, 0) (0 off the push queries), which is
    // neither gated by the potential (a leaf's push may reveal more than its share suggests) nor
    // restricted by τ: its set is the push queries themselves (union ≥ the labels' min_union).
    let heavy = t.union.ge(cfg.tau_union);
    let (m, s_rank) = match cfg.rank_target {
        RankTarget::Mass => {
            let m = (&t.mass * t.potential.ge(cfg.eps_pot).to_kind(Kind::Float) * &mask)
                .clamp_min(0.0)
                .pow_tensor_scalar(cfg.gamma);
            let msum = m.sum_dim_intlist([2].as_slice(), false, Kind::Float);
            let s = heavy.logical_and(&msum.gt(0.0));
            (m, s)
        }
        RankTarget::Push => {
            let m = (&t.mass * &mask).clamp_min(0.0).pow_tensor_scalar(cfg.gamma);
            let s = m.sum_dim_intlist([2].as_slice(), false, Kind::Float).gt(0.0);
            (m, s)
        }
    };
    let msum = m.sum_dim_intlist([2].as_slice(), false, Kind::Float);
    let target = &m / (msum.unsqueeze(2) + 1e-9);
    let logp = rank_logits.log_softmax(2, Kind::Float);
    let ce = -(target * logp * &mask).sum_dim_intlist([2].as_slice(), false, Kind::Float);
    let l_rank = masked_mean(&ce, &s_rank);
    // Noisy-OR consistency on S_cons = {o ≥ τ, some gated occluder}:
    // û_cons = 1 − Π_j (1 − σ(ŝ) 𝟙[p ≥ ε]); log(1 − σ(ŝ)) = −softplus(ŝ).
    let log_keep = (-pot_logits.softplus() * &gate).sum_dim_intlist([2].as_slice(), false, Kind::Float);
    let u_cons: Tensor = -log_keep.exp() + 1.0;
    let any_gate = gate.sum_dim_intlist([2].as_slice(), false, Kind::Float).gt(0.0);
    let s_cons = heavy.logical_and(&any_gate);
    let l_cons = masked_mean(&(u_cons - &t.union).square(), &s_cons);
    [l_union, l_pot, l_rank, l_cons]
}

impl Losses {
    /// Values in [`LOSS_NAMES`] order.
    pub fn values(&self) -> [&Tensor; 9] {
        [&self.local, &self.node, &self.geom, &self.exist, &self.rel, &self.union, &self.pot, &self.rank, &self.cons]
    }

    /// λ-weighted total of the losses active at `stage`.
    pub fn total(&self, cfg: &LossConfig, stage: Stage) -> Tensor {
        let mut t = &self.local * cfg.local;
        if stage >= Stage::Geometry {
            t += &self.geom * cfg.geom;
        }
        if stage >= Stage::Full {
            t = t + &self.node * cfg.node + &self.exist * cfg.exist + &self.rel * cfg.rel;
            t = t + &self.union * cfg.union + &self.pot * cfg.pot + &self.rank * cfg.rank + &self.cons * cfg.cons;
        }
        t
    }
}
