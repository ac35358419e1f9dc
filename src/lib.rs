//! sgdor: occlusion reasoning harness for sweet-pepper canopies.
//!
//! The crate follows the data flow of docs/design.md#purpose-and-data-flow, one module per stage:
//! `plant -> cloud -> occlusion -> observe -> graph -> model/train -> rank -> sim -> episode -> sweep -> report`.
//! [`dataset`] reads and writes the on-disk form of the first stages.

pub mod bench;
pub mod cloud;
pub mod dataset;
pub mod episode;
pub mod error;
pub mod graph;
pub mod limits;
pub mod metrics;
#[cfg(feature = "learn")]
pub mod model;
pub mod observe;
pub mod occlusion;
pub mod plant;
pub mod rank;
pub mod report;
pub mod sim;
pub mod sweep;
#[cfg(feature = "learn")]
pub mod train;
pub mod util;
