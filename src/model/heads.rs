//! Prediction heads on h (paper §IV-F): node semantics, centroid offset Δc, extent, and per
//! candidate edge (u, v) existence and relation type from z_uv = [h_u ‖ h_v ‖ w_uv].
//!
//! Every head is a one-hidden-layer MLP (the factored edge heads rely on it).

use super::config::{EDGE_PRIOR_DIM, NUM_CLASSES, NUM_RELATIONS};
use super::formulation::Formulation;
use super::mlp::Mlp;
use tch::{Tensor, nn};

/// Outputs of the node and edge heads.
#[derive(Debug)]
pub struct HeadOutputs {
    /// Node class logits `[N, C]`.
    pub node_logits: Tensor,
    /// Centroid offsets `[N, 3]`, in the regression unit.
    pub offset: Tensor,
    /// Extents `[N, 3]`, in the regression unit.
    pub extent: Tensor,
    /// Edge existence logits `[E]`.
    pub exist_logits: Tensor,
    /// Relation-type logits `[E, R]`.
    pub rel_logits: Tensor,
}

/// The node and edge heads.
#[derive(Debug)]
pub struct Heads {
    node: Mlp,
    offset: Mlp,
    extent: Mlp,
    exist: Mlp,
    rel: Mlp,
}

impl Heads {
    /// Heads on node features of width `node_dim`.
    pub fn new(p: nn::Path, node_dim: usize, hidden: usize, dropout: f64) -> Self {
        let edge_in = 2 * node_dim + EDGE_PRIOR_DIM;
        Self {
            node: Mlp::new(&p / "node", node_dim, &[hidden], NUM_CLASSES, dropout),
            offset: Mlp::new(&p / "offset", node_dim, &[hidden], 3, dropout),
            extent: Mlp::new(&p / "extent", node_dim, &[hidden], 3, dropout),
            exist: Mlp::new(&p / "exist", edge_in, &[hidden], 1, dropout),
            rel: Mlp::new(&p / "rel", edge_in, &[hidden], NUM_RELATIONS, dropout),
        }
    }

    /// `h` `[N, node_dim]`; `src`, `dst` `[E]`; `prior` `[E, 7]`. The edge heads' first layers
    /// are factored: `W [h_u ‖ h_v ‖ w_uv] = (h W_uᵀ)[u] + (h W_vᵀ)[v] + W_w w_uv`, the node
    /// products computed once for both heads (N rows instead of E).
    pub fn forward(&self, h: &Tensor, src: &Tensor, dst: &Tensor, prior: &Tensor, train: bool) -> HeadOutputs {
        self.forward_with(h, src, dst, prior, train, Formulation::Factored)
    }

    /// [`Heads::forward`] in the given formulation (both compute the same function).
    pub fn forward_with(
        &self,
        h: &Tensor,
        src: &Tensor,
        dst: &Tensor,
        prior: &Tensor,
        train: bool,
        formulation: Formulation,
    ) -> HeadOutputs {
        let node_logits = self.node.forward(h, train);
        let offset = self.offset.forward(h, train);
        let extent = self.extent.forward(h, train);
        let (exist_logits, rel_logits) = match formulation {
            Formulation::Direct => {
                let z = Tensor::cat(&[h.index_select(0, src), h.index_select(0, dst), prior.shallow_clone()], 1);
                (self.exist.forward(&z, train).squeeze_dim(1), self.rel.forward(&z, train))
            }
            Formulation::Factored => {
                let nd = h.size()[1];
                let (ex, rl) = (&self.exist, &self.rel);
                let hidden = ex.weight(0).size()[0];
                let w_u = Tensor::cat(&[ex.first_weight(0, nd), rl.first_weight(0, nd)], 0);
                let w_v = Tensor::cat(&[ex.first_weight(nd, nd), rl.first_weight(nd, nd)], 0);
                let w_w = Tensor::cat(
                    &[ex.first_weight(2 * nd, EDGE_PRIOR_DIM as i64), rl.first_weight(2 * nd, EDGE_PRIOR_DIM as i64)],
                    0,
                );
                let bias = Tensor::cat(&[ex.bias(0), rl.bias(0)], 0);
                let pre = h.matmul(&w_u.tr()).index_select(0, src)
                    + h.matmul(&w_v.tr()).index_select(0, dst)
                    + prior.matmul(&w_w.tr())
                    + bias; // [E, 2·hidden]
                let exist = ex.tail(&pre.narrow(1, 0, hidden), train);
                let rel = rl.tail(&pre.narrow(1, hidden, hidden), train);
                (exist.squeeze_dim(1), rel)
            }
        };
        HeadOutputs { node_logits, offset, extent, exist_logits, rel_logits }
    }
}
