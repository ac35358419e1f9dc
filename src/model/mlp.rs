//! A plain MLP (Linear → ReLU → dropout …→ Linear) used by the heads and projections.
//!
//! Besides applying it to a concatenated input, the factored forward passes (see
//! [`crate::model::occlusion`] and [`crate::model::heads`]) read its first layer by column
//! blocks: for `x = [a ‖ b]`, `W x + b₀ = W_a a + W_b b + b₀`, so a part shared by many rows is
//! multiplied once and broadcast. The blocks are views of the weight, so gradients reach it.

use tch::Tensor;
use tch::nn;

/// An MLP whose hidden layers use ReLU and dropout; the last layer is linear.
#[derive(Debug)]
pub struct Mlp {
    layers: Vec<nn::Linear>,
    dropout: f64,
}

impl Mlp {
    /// Widths `input → hidden… → output`.
    pub fn new(p: nn::Path, input: usize, hidden: &[usize], output: usize, dropout: f64) -> Self {
        let mut layers = Vec::new();
        let mut c = input as i64;
        for (i, &h) in hidden.iter().chain(std::iter::once(&output)).enumerate() {
            layers.push(nn::linear(&p / format!("lin{i}"), c, h as i64, Default::default()));
            c = h as i64;
        }
        Self { layers, dropout }
    }

    /// Applies the MLP over the last dimension.
    pub fn forward(&self, x: &Tensor, train: bool) -> Tensor {
        let mut x = x.shallow_clone();
        let n = self.layers.len();
        for (i, l) in self.layers.iter().enumerate() {
            x = x.apply(l);
            if i + 1 < n {
                x = x.relu().dropout(self.dropout, train);
            }
        }
        x
    }

    /// Columns `start..start + len` of the first layer's weight, `[out, len]` (a view).
    pub fn first_weight(&self, start: i64, len: i64) -> Tensor {
        self.layers[0].ws.narrow(1, start, len)
    }

    /// `x W_blockᵀ` for the first layer's columns `start..start + x.size(-1)` (no bias).
    pub fn first_part(&self, x: &Tensor, start: i64) -> Tensor {
        let len = x.size().last().copied().unwrap_or(0);
        x.matmul(&self.first_weight(start, len).tr())
    }

    /// Bias of layer `i` (zeros when the layer has none).
    pub fn bias(&self, i: usize) -> Tensor {
        let l = &self.layers[i];
        match &l.bs {
            Some(b) => b.shallow_clone(),
            None => Tensor::zeros([l.ws.size()[0]], (l.ws.kind(), l.ws.device())),
        }
    }

    /// Weight of layer `i`, `[out, in]`.
    pub fn weight(&self, i: usize) -> &Tensor {
        &self.layers[i].ws
    }

    /// The hidden activation after a layer: ReLU then dropout.
    pub fn activate(&self, x: &Tensor, train: bool) -> Tensor {
        x.relu().dropout(self.dropout, train)
    }

    /// The rest of a one-hidden-layer MLP from its first layer's pre-activation `pre` (computed
    /// by the caller from [`Mlp::first_part`] blocks): activation, then the output layer.
    pub fn tail(&self, pre: &Tensor, train: bool) -> Tensor {
        debug_assert_eq!(self.layers.len(), 2, "tail() is for one-hidden-layer MLPs");
        self.activate(pre, train).apply(&self.layers[1])
    }
}
