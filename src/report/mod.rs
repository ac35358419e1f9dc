//! The last stage: what a person looks at. [`picture`]: orthographic pictures of scenes and of
//! a fruit's occluders (`sgdor show`); [`plots`]: PNG charts of sweeps and backend comparisons;
//! [`tables`]: the paper's Tables II–IV from a training sweep (`sgdor report`).

pub mod picture;
pub mod plots;
pub mod tables;
