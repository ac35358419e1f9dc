//! The last stage: what a person looks at. Pictures of scenes now; tables and plots later.

pub mod picture;
pub mod plots;
pub mod tables;
