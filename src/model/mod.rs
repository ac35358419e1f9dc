//! Stage 5: the SG-DOR network (paper §IV), on libtorch through `tch` (feature `learn`).
//!
//! * [`config`]: the full configuration, presets `paper` and `cpu`, Table II variants.
//! * [`pointnet`]: PointNet++ MSG encoder; FPS and ball queries in Rust (rayon).
//! * [`local_head`]: the local semantic head driving the type-aware candidate graph.
//! * [`gine`]: the residual GINE backbone.
//! * [`heads`]: node semantics, offsets, extents, edge existence and relation type.
//! * [`attention`]: multi-head self-attention and the encoder layer.
//! * [`occlusion`]: the direction-conditioned leaf-set attention module; [`far_field`]: the
//!   union head's optional input on leaves outside the candidate set.
//! * [`losses`]: the training objectives.
//! * [`input`]: point sampling, augmentation and targets from a scene.
//! * [`net`]: the network end to end; [`formulation`]: the reference and the factored (fast)
//!   formulation of the same function.
//! * [`checkpoint`]: safetensors weights + config JSON.
//! * [`infer`]: one forward pass of a checkpoint; [`predict`]: `sgdor predict`'s scene graph
//!   (the `model:PATH` ranker is `rank::model_ranker`).

pub mod attention;
pub mod checkpoint;
pub mod config;
pub mod far_field;
pub mod formulation;
pub mod gine;
pub mod heads;
pub mod infer;
pub mod input;
pub mod local_head;
pub mod losses;
pub mod mlp;
pub mod net;
pub mod occlusion;
pub mod pointnet;
pub mod predict;

pub use checkpoint::Model;
pub use config::{ModelConfig, VARIANTS};
pub use formulation::Formulation;
pub use net::{Output, PreparedBatch, QueryMode, SgDor};
