//! Residual GINE backbone (paper §IV-E): edge-conditioned message passing over the candidate
//! graph, messages flowing along each directed edge src → dst with edge features [Δc, d].
//!
//! Layer l: m_ji = ReLU(h_j + W_e e_ji), z_i = MLP((1 + ε) h_i + Σ_{j ∈ N(i)} m_ji),
//! h_i ← LN(h_i + dropout(ReLU(z_i))).

use super::config::GNN_EDGE_DIM;
use tch::nn::{self, Module};
use tch::{Kind, Tensor};

/// Edge list of a batch as tensors.
#[derive(Debug)]
pub struct EdgeTensors {
    /// Source node per edge `[E]`.
    pub src: Tensor,
    /// Destination node per edge `[E]`.
    pub dst: Tensor,
    /// Edge features `[E, 4]`: Δc / 0.1 m, d / 0.1 m.
    pub feat: Tensor,
}

#[derive(Debug)]
struct GineLayer {
    edge: nn::Linear,
    eps: Tensor,
    lin1: nn::Linear,
    ln1: nn::LayerNorm,
    lin2: nn::Linear,
    ln_out: nn::LayerNorm,
}

impl GineLayer {
    fn new(p: nn::Path, g: i64) -> Self {
        Self {
            edge: nn::linear(&p / "edge", GNN_EDGE_DIM as i64, g, Default::default()),
            eps: p.zeros("eps", &[1]),
            lin1: nn::linear(&p / "lin1", g, g, Default::default()),
            ln1: nn::layer_norm(&p / "ln1", vec![g], Default::default()),
            lin2: nn::linear(&p / "lin2", g, g, Default::default()),
            ln_out: nn::layer_norm(&p / "ln_out", vec![g], Default::default()),
        }
    }

    fn forward(&self, h: &Tensor, e: &EdgeTensors, dropout: f64, train: bool) -> Tensor {
        let msg = (h.index_select(0, &e.src) + e.feat.apply(&self.edge)).relu();
        let agg = h.zeros_like().index_add(0, &e.dst, &msg);
        let z: Tensor = h * (&self.eps + 1.0) + agg;
        let z = z.apply(&self.lin1).apply(&self.ln1).relu().apply(&self.lin2);
        (h + z.relu().dropout(dropout, train)).apply(&self.ln_out)
    }
}

/// The backbone: input projection of [h^id ‖ z^local] to width G, then residual GINE layers.
#[derive(Debug)]
pub struct ResGine {
    input: nn::Linear,
    layers: Vec<GineLayer>,
    dropout: f64,
}

impl ResGine {
    /// `input_dim` = D + C.
    pub fn new(p: nn::Path, input_dim: usize, hidden: usize, layers: usize, dropout: f64) -> Self {
        let g = hidden as i64;
        Self {
            input: nn::linear(&p / "input", input_dim as i64, g, Default::default()),
            layers: (0..layers).map(|l| GineLayer::new(&p / format!("layer{l}"), g)).collect(),
            dropout,
        }
    }

    /// h^gnn `[N, G]`.
    pub fn forward(&self, x: &Tensor, edges: &EdgeTensors, train: bool) -> Tensor {
        let mut h = self.input.forward(x).relu();
        for l in &self.layers {
            h = l.forward(&h, edges, self.dropout, train);
        }
        h.to_kind(Kind::Float)
    }
}
