//! `sgdor bench ...`: throughput benchmarks that print their figures, one file per benchmark.
//! Speed is measured here and nowhere else (no timed tests). This module may use every stage;
//! no stage uses it.
//!
//! * [`generate`]: scene generation with files written (`sgdor bench generate`);
//! * [`label`]: the labellers on one thread (`sgdor bench label`);
//! * [`agreement`]: the z-buffer against orthographic rays (`sgdor bench agreement`);
//! * [`observe`]: camera views rendered, noised and fused (`sgdor bench observe`);
//! * [`push`]: push trials per physics model (`sgdor bench push`);
//! * [`train`] (feature `learn`): SG-DOR training steps and inference (`sgdor bench train`).

pub mod agreement;
pub mod generate;
pub mod label;
pub mod observe;
pub mod push;
#[cfg(feature = "learn")]
pub mod train;

pub use generate::{GenerateBench, bench_generate};
