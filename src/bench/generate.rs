//! `sgdor bench generate`: scene generation with files written.

use crate::dataset::{GenerateOptions, GeneratorConfig, generate_dataset};
use anyhow::Result;
use std::time::Instant;

/// Result of [`bench_generate`].
#[derive(Clone, Debug)]
pub struct GenerateBench {
    /// Scenes generated and written.
    pub scenes: u32,
    /// Wall time, seconds.
    pub seconds: f64,
    /// Points written.
    pub points: u64,
    /// Triangles written.
    pub triangles: u64,
    /// Rayon worker threads.
    pub threads: usize,
}

impl GenerateBench {
    /// One-line summary with the throughputs.
    pub fn summary(&self) -> String {
        format!(
            "generate: {} scenes in {:.2} s on {} threads: {:.2} scenes/s, {:.0} points/s, {:.0} triangles/s; 800 scenes would take {:.0} s",
            self.scenes,
            self.seconds,
            self.threads,
            self.scenes as f64 / self.seconds,
            self.points as f64 / self.seconds,
            self.triangles as f64 / self.seconds,
            800.0 * self.seconds / self.scenes as f64
        )
    }
}

/// Generates `scenes` scenes of `config` (e.g. a preset's) into a temporary folder (files and
/// all, `canopy.csv` included), timing the whole run.
pub fn bench_generate(scenes: u32, seed: u64, labels: bool, config: GeneratorConfig) -> Result<GenerateBench> {
    let dir = tempfile::tempdir()?;
    let opts = GenerateOptions { labels, config, ..GenerateOptions::new(dir.path().join("ds"), scenes, seed) };
    let t = Instant::now();
    let r = generate_dataset(&opts)?;
    let seconds = t.elapsed().as_secs_f64();
    Ok(GenerateBench {
        scenes,
        seconds,
        points: r.points,
        triangles: r.triangles,
        threads: rayon::current_num_threads(),
    })
}
