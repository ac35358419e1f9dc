//! sgdor: occlusion reasoning harness for sweet-pepper canopies.
pub mod metrics;
