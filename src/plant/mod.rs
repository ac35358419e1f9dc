//! Stage 1: procedural rows of sweet-pepper plants with organ-level ground truth.
//!
//! [`generate_scene`] builds a strip of 1–2 rows of stems with leaves, peduncles and fruits as
//! triangle meshes in world coordinates (metres, z up). The attachment graph (stem–leaf,
//! stem–peduncle, peduncle–fruit) holds by construction and is the ground truth for attachments.

pub mod builders;
pub mod config;
pub mod layout;
pub mod mesh;
pub mod organ;
pub mod placement;
pub mod scene;

pub use config::{CountSpan, PlantConfig, Span};
pub use layout::{Layout, RowFootprint, scene_layout};
pub use mesh::OrganMesh;
pub use organ::{BladeShape, FruitShape, Organ, OrganClass, OrganParams};
pub use scene::{Attachment, AttachmentKind, PlacementStats, Scene, generate_scene, generate_scene_with_layout};
