//! Two formulations of the same network function (see docs/design.md#training-speed).
//!
//! `Direct` applies every MLP to its concatenated input, as the paper writes it; it is the
//! reference the tests compare with. `Factored` computes what does not depend on the
//! direction, the group member or the edge once and broadcasts it: the first layer of an MLP on
//! `[a ‖ b]` is split by column blocks (`W [a ‖ b] + β = W_a a + W_b b + β`), a block shared by
//! many rows multiplied once (per (fruit, leaf) instead of per (fruit, direction, leaf), per
//! node instead of per edge, per point instead of per group member); the key and value
//! projections are folded into the dot product, the attention pooling and the rank FFN (linear
//! maps commute with sums); max-pooling comes before the last ReLU (monotone). Both give the
//! same outputs and gradients within float rounding, with the same weights (the checkpoint
//! format does not change).

/// Which formulation a forward pass uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Formulation {
    /// Every MLP on its concatenated input (the reference).
    Direct,
    /// Shared blocks computed once and broadcast (what training and inference use).
    Factored,
}
