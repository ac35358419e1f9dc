//! How much of the labelled union the candidate leaves can explain as the candidate radius grows
//! (docs/design.md#far-field-union-input).
//!
//! ```sh
//! cargo run --release --example candidate_radius -- DATASET FIRST LAST
//! ```
//!
//! Relabels scenes FIRST..LAST (exclusive) of DATASET with the z-buffer labeller at radii 0.2,
//! 0.3, 0.4, 0.6 m and 1 km (every leaf), and prints per radius the candidates per fruit and, over
//! fruit-directions with a silhouette, the mean of b = max(0, U − min(1, Σ_candidates potential))
//! (a lower bound on the part of the union U that no candidate covers), its mean over U > 0.5 and
//! the share of those with b ≥ 0.3. The labels on disk are not touched.

use anyhow::{Context, Result, bail};
use sgdor::dataset::load_scene;
use sgdor::occlusion::zbuffer::label_zbuffer;
use sgdor::occlusion::{K, LabelParams};
use std::path::Path;

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [dir, first, last] = args.as_slice() else {
        bail!("usage: candidate_radius DATASET FIRST LAST");
    };
    let first: u32 = first.parse().with_context(|| format!("FIRST `{first}` is not a scene index"))?;
    let last: u32 = last.parse().with_context(|| format!("LAST `{last}` is not a scene index"))?;
    let scenes = (first..last)
        .map(|s| load_scene(&Path::new(dir).join("scenes").join(sgdor::dataset::scene_dir_name(s))))
        .collect::<Result<Vec<_>>>()?;
    println!("| radius (m) | candidates per fruit | pairs | mean b | U > 0.5 pairs | their mean b | share b ≥ 0.3 |");
    println!("|---|---|---|---|---|---|---|");
    for radius in [0.2f32, 0.3, 0.4, 0.6, 1e3] {
        let (mut fruits, mut candidates, mut pairs, mut b_sum) = (0usize, 0usize, 0usize, 0.0f64);
        let (mut high, mut high_b, mut high_big) = (0usize, 0.0f64, 0usize);
        for l in &scenes {
            let params = LabelParams { candidate_radius: radius, ..LabelParams::new(l.file.voxel_size as f32) };
            let labels = label_zbuffer(&l.scene, &l.cloud, &params).with_context(|| l.dir.display().to_string())?;
            for f in &labels.fruits {
                fruits += 1;
                candidates += f.candidates.len();
                for k in (0..K).filter(|&k| f.silhouette_px[k] > 0) {
                    let u = f.union[k] as f64;
                    let covered: f64 = f.candidates.iter().map(|c| c.potential[k] as f64).sum();
                    let b = (u - covered.min(1.0)).max(0.0);
                    pairs += 1;
                    b_sum += b;
                    if u > 0.5 {
                        high += 1;
                        high_b += b;
                        high_big += (b >= 0.3) as usize;
                    }
                }
            }
        }
        let name = if radius < 1e3 { format!("{radius}") } else { "every leaf (1 km)".into() };
        println!(
            "| {name} | {:.1} | {pairs} | {:.3} | {high} | {:.3} | {:.3} |",
            candidates as f64 / fruits.max(1) as f64,
            b_sum / pairs.max(1) as f64,
            high_b / high.max(1) as f64,
            high_big as f64 / high.max(1) as f64
        );
    }
    Ok(())
}
