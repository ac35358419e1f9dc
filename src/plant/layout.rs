//! Where a scene's plants stand: rows, plant bases, and the ground each row is credited with.
//!
//! The layout is the first thing a scene's generator draws from its random stream, so
//! [`scene_layout`] can replay it from the config and the scene seed alone (the canopy
//! statistics of a dataset on disk need it; `scene.json` does not store it).
//!
//! Staggered rows (`stagger`) start their first plant a fraction of the spacing further along.
//!
//! Footprint (docs/design.md, "Canopy statistics"): row `r` is credited with the rectangle
//! `[x_first − s_r/2, x_last + s_r/2] × [y_r − g_below/2, y_r + g_above/2]`, where `x_first`,
//! `x_last` are its first and last nominal plant positions (before jitter), `s_r` its plant
//! spacing (the mean gap; a one-plant row takes the middle of `stem_spacing`), and `g_below`,
//! `g_above` the gaps to the neighbouring rows. Beyond the outer rows the gap is the path width
//! of a double-row layout, or else the middle of `row_spacing`. The rectangles of neighbouring
//! rows share an edge, so the footprint area is Σ row length × row pitch, with row length =
//! stem span + one spacing and row pitch = (g_below + g_above) / 2.

use super::config::{CountSpan, PlantConfig, RowConfig, Span};
use parry3d::math::Vec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The ground one row is credited with: an axis-aligned rectangle, metres, scene coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RowFootprint {
    /// `[min, max]` along the row (world x).
    pub x: [f64; 2],
    /// `[min, max]` across the row (world y).
    pub y: [f64; 2],
}

impl RowFootprint {
    /// Area, m².
    pub fn area(&self) -> f64 {
        (self.x[1] - self.x[0]) * (self.y[1] - self.y[0])
    }
}

/// A plant's base on the ground and the row it stands in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantBase {
    /// Base position (z = 0), jittered and centred.
    pub position: Vec3,
    /// Row index.
    pub row: u32,
}

/// Rows and plant positions of one scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Layout {
    /// Plant bases, row by row, in the order the generator places them.
    pub plants: Vec<PlantBase>,
    /// One footprint rectangle per row.
    pub rows: Vec<RowFootprint>,
}

impl Layout {
    /// Total footprint area, m² (Σ row length × row pitch).
    pub fn footprint_area(&self) -> f64 {
        self.rows.iter().map(RowFootprint::area).sum()
    }
}

pub(super) fn sample(rng: &mut ChaCha8Rng, s: Span) -> f64 {
    if s.1 > s.0 { rng.random_range(s.0..=s.1) } else { s.0 }
}

pub(super) fn sample_count(rng: &mut ChaCha8Rng, s: CountSpan) -> u32 {
    rng.random_range(s.0..=s.1)
}

fn middle(s: Span) -> f64 {
    0.5 * (s.0 + s.1)
}

/// The layout of the scene with seed `seed`: the same draws [`super::generate_scene`] starts with.
pub fn scene_layout(cfg: &PlantConfig, seed: u64) -> Layout {
    sample_layout(&cfg.row, &mut ChaCha8Rng::seed_from_u64(seed))
}

/// Draws the rows and plant bases from `rng` and centres the strip on the origin.
///
/// Without `path_width` and `plant_density` the draws are, row by row: the gap to the previous
/// row, the plant count, then per plant the gap to the previous plant and the (x, y) jitter.
/// With either, the path width and density come first, then every row gap (the spacing along
/// the rows needs the strip's width), then per row the plant count and the jitters.
pub(super) fn sample_layout(r: &RowConfig, rng: &mut ChaCha8Rng) -> Layout {
    let presampled = r.path_width.is_some() || r.plant_density.is_some();
    let path = r.path_width.map(|p| sample(rng, p));
    let density = r.plant_density.map(|d| sample(rng, d));
    let rows = sample_count(rng, r.rows);
    // Gap after row i: inside a pair of a double row, or the path between pairs.
    let gap = |rng: &mut ChaCha8Rng, i: u32| match path {
        Some(p) if i % 2 == 1 => p,
        _ => sample(rng, r.row_spacing),
    };
    let mut gaps: Vec<f64> = Vec::new();
    if presampled {
        for i in 0..rows.saturating_sub(1) {
            gaps.push(gap(rng, i));
        }
    }
    let outer = path.unwrap_or_else(|| middle(r.row_spacing));
    let fixed_spacing = density.map(|d| rows as f64 / (d * (gaps.iter().sum::<f64>() + outer)));

    let mut plants = Vec::new();
    // Per row: y, nominal first and last x, spacing.
    let mut nominal: Vec<(f64, f64, f64, f64)> = Vec::new();
    let mut y = 0.0;
    for row in 0..rows {
        if row > 0 {
            let g = if presampled {
                gaps[row as usize - 1]
            } else {
                let g = gap(rng, row - 1);
                gaps.push(g);
                g
            };
            y += g;
        }
        let n = sample_count(rng, r.stems_per_row);
        // A staggered row starts a fraction of the (fixed, or mean) plant spacing further on.
        let x0 = match r.stagger {
            Some(f) if row % 2 == 1 => f * fixed_spacing.unwrap_or_else(|| middle(r.stem_spacing)),
            _ => 0.0,
        };
        let mut x = x0;
        for i in 0..n {
            if i > 0 {
                x += match fixed_spacing {
                    Some(s) => s,
                    None => sample(rng, r.stem_spacing),
                };
            }
            let j = r.position_jitter;
            let (jx, jy) = if j > 0.0 { (rng.random_range(-j..=j), rng.random_range(-j..=j)) } else { (0.0, 0.0) };
            plants.push(PlantBase { position: Vec3::new((x + jx) as f32, (y + jy) as f32, 0.0), row });
        }
        let spacing = match (fixed_spacing, n) {
            (Some(s), _) => s,
            (None, 0 | 1) => middle(r.stem_spacing),
            (None, n) => (x - x0) / (n - 1) as f64,
        };
        nominal.push((y, x0, x, spacing));
    }
    // Centre the strip on the origin (by the jittered bases' bounding box).
    let mut c = Vec3::ZERO;
    if !plants.is_empty() {
        let (lo, hi) =
            plants.iter().fold((Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)), |(lo, hi), p| {
                (lo.min(p.position), hi.max(p.position))
            });
        c = (lo + hi) * 0.5;
        for p in &mut plants {
            p.position -= Vec3::new(c.x, c.y, 0.0);
        }
    }
    let (cx, cy) = (c.x as f64, c.y as f64);
    let last = nominal.len().saturating_sub(1);
    let rows = nominal
        .iter()
        .enumerate()
        .map(|(i, &(y, x0, x1, s))| {
            let below = if i == 0 { outer } else { gaps[i - 1] };
            let above = if i == last { outer } else { gaps[i] };
            RowFootprint { x: [x0 - 0.5 * s - cx, x1 + 0.5 * s - cx], y: [y - 0.5 * below - cy, y + 0.5 * above - cy] }
        })
        .collect();
    Layout { plants, rows }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn double_rows_at_a_fixed_density_credit_the_right_area() {
        let mut cfg = PlantConfig::default();
        cfg.row.rows = CountSpan(4, 4);
        cfg.row.stems_per_row = CountSpan(5, 5);
        cfg.row.row_spacing = Span(0.5, 0.5);
        cfg.row.path_width = Some(Span(1.0, 1.0));
        cfg.row.plant_density = Some(Span(2.0, 2.0));
        cfg.row.position_jitter = 0.0;
        let l = scene_layout(&cfg, 3);
        // Gaps 0.5, 1.0, 0.5 plus one outer path: strip width 3 m; spacing 4 / (2 · 3) m.
        let s = 4.0 / 6.0;
        assert_eq!(l.rows.len(), 4);
        let ys: Vec<[f64; 2]> = l.rows.iter().map(|r| r.y).collect();
        let want = [[-1.5, -0.75], [-0.75, 0.0], [0.0, 0.75], [0.75, 1.5]];
        for (got, want) in ys.iter().zip(want) {
            assert!((got[0] - want[0]).abs() < 1e-6 && (got[1] - want[1]).abs() < 1e-6, "{got:?} vs {want:?}");
        }
        for r in &l.rows {
            assert!((r.x[1] - r.x[0] - 5.0 * s).abs() < 1e-6, "{:?}", r.x);
        }
        // Density holds exactly: 20 plants on the footprint.
        assert!((l.plants.len() as f64 / l.footprint_area() - 2.0).abs() < 1e-6);
        assert_eq!(l.plants.iter().filter(|p| p.row == 3).count(), 5);
    }

    #[test]
    fn evenly_spaced_rows_credit_half_the_mean_spacing_beyond_the_outer_rows() {
        let mut cfg = PlantConfig::default();
        cfg.row.rows = CountSpan(1, 1);
        cfg.row.stems_per_row = CountSpan(1, 1);
        let l = scene_layout(&cfg, 0);
        let r = l.rows[0];
        // One plant: spacing = middle of stem_spacing; pitch = middle of row_spacing.
        assert!((r.x[1] - r.x[0] - 0.325).abs() < 1e-6 && (r.y[1] - r.y[0] - 0.525).abs() < 1e-6, "{r:?}");
    }
}
