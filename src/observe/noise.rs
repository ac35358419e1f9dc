//! Depth measurement: which pixels carry a depth, and the stereo noise on it.
//!
//! A rendered pixel gets a depth when its first hit lies within the sensor's range
//! (`min_range ≤ z ≤ max_range`, on the noise-free depth) and the incidence angle — between the
//! pixel ray and the hit triangle's normal (two-sided) — is at most `max_incidence_deg`
//! (75° by default). Its measured depth is z + σ_z·N(0, 1) with Intel's RMS-error formula for
//! D4xx stereo cameras, σ_z = z²·σ_d / (f_x·B), subpixel disparity error σ_d = 0.08 px, focal
//! length f_x in pixels and baseline B; the error lies along the pixel ray (it is a depth error).
//! A measured depth ≤ 0 is dropped.
//!
//! Flying pixels (off by default): a measured pixel with a 4-neighbour whose first hit lies
//! more than `edge_jump` away in depth (a depth edge) is, with probability `probability`, given
//! a depth mixed between the two surfaces, z + u·(z_q − z) with u uniform on [0, 1) and q the
//! neighbour with the largest jump, before the noise is added; it keeps its own instance. This
//! is the mixed-pixel artefact of stereo and time-of-flight sensors at silhouettes.
//!
//! Seeds: the noise stream of view v of a scene with seed S is
//! `ChaCha8(derive_seed(S ^ NOISE_SALT, v))`, one standard normal per measured pixel in row-major
//! order; flying pixels draw from their own stream (`FLYING_SALT`), so switching them on does
//! not change the noise of the other pixels.

use super::camera::View;
use super::render::{NO_ORGAN, RenderScene, Rendered, pinhole_rays};
use crate::util::derive_seed;
use anyhow::{Result, bail};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// Salt of the per-view noise streams.
pub const NOISE_SALT: u64 = 0x0B5E_2D0A_15E0_0001;
/// Salt of the per-view flying-pixel streams.
pub const FLYING_SALT: u64 = 0x0B5E_F1E5_0000_0002;

/// Mixed depths at depth edges.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlyingPixels {
    /// Probability that an edge pixel gets a mixed depth.
    pub probability: f64,
    /// Depth difference to a 4-neighbour that makes a pixel an edge pixel, metres.
    pub edge_jump: f64,
}

impl Default for FlyingPixels {
    fn default() -> Self {
        Self { probability: 0.5, edge_jump: 0.02 }
    }
}

/// The depth-measurement model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseConfig {
    /// Add the stereo depth noise (false: noise-free depths; the validity rules still apply).
    pub gaussian: bool,
    /// Subpixel disparity error σ_d, pixels.
    pub subpixel_sigma: f64,
    /// Largest incidence angle with a depth, degrees.
    pub max_incidence_deg: f64,
    /// Flying pixels at depth edges (absent: off).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flying_pixels: Option<FlyingPixels>,
}

impl Default for NoiseConfig {
    fn default() -> Self {
        Self { gaussian: true, subpixel_sigma: 0.08, max_incidence_deg: 75.0, flying_pixels: None }
    }
}

impl NoiseConfig {
    /// Checks the fields; errors name them (`what` prefixes).
    pub fn validate(&self, what: &str) -> Result<()> {
        if !(self.subpixel_sigma.is_finite() && (0.0..=10.0).contains(&self.subpixel_sigma)) {
            bail!("{what}: field `noise.subpixel_sigma`: {} is outside [0, 10] px", self.subpixel_sigma);
        }
        if !(self.max_incidence_deg.is_finite() && self.max_incidence_deg > 0.0 && self.max_incidence_deg <= 90.0) {
            bail!("{what}: field `noise.max_incidence_deg`: {} is outside (0, 90]", self.max_incidence_deg);
        }
        if let Some(f) = &self.flying_pixels {
            if !(f.probability.is_finite() && (0.0..=1.0).contains(&f.probability)) {
                bail!("{what}: field `noise.flying_pixels.probability`: {} is outside [0, 1]", f.probability);
            }
            if !(f.edge_jump.is_finite() && f.edge_jump > 0.0) {
                bail!("{what}: field `noise.flying_pixels.edge_jump`: {} must be positive", f.edge_jump);
            }
        }
        Ok(())
    }
}

/// Standard deviation of the measured depth at depth `z` (metres): z²·σ_d / (f·B).
pub fn stereo_sigma(z: f64, focal_px: f64, baseline: f64, subpixel_sigma: f64) -> f64 {
    z * z * subpixel_sigma / (focal_px * baseline)
}

/// Measured depth per pixel of a rendered view (row-major; 0 = no depth). `scene_seed` and
/// `view_index` seed the noise.
pub fn measure(
    rendered: &Rendered,
    rs: &RenderScene,
    view: &View,
    cfg: &NoiseConfig,
    scene_seed: u64,
    view_index: u64,
) -> Vec<f32> {
    let (w, h) = (rendered.width as usize, rendered.height as usize);
    let s = &view.sensor;
    let k = &s.intrinsics;
    let rays = pinhole_rays(view);
    let cos_min = cfg.max_incidence_deg.to_radians().cos() as f32;
    let mut noise = ChaCha8Rng::seed_from_u64(derive_seed(scene_seed ^ NOISE_SALT, view_index));
    let mut flying = ChaCha8Rng::seed_from_u64(derive_seed(scene_seed ^ FLYING_SALT, view_index));
    let mut out = vec![0.0f32; w * h];
    let depth = &rendered.depth;
    for b in 0..h {
        for a in 0..w {
            let px = b * w + a;
            let organ = rendered.organ[px];
            if organ == NO_ORGAN {
                continue;
            }
            let z = depth[px] as f64;
            if z < s.min_range || z > s.max_range {
                continue;
            }
            let dir = rays.ray(a, b).dir;
            let n = rs.normal(organ, rendered.face[px]);
            if n.dot(dir).abs() < cos_min * dir.length() {
                continue;
            }
            let mut zm = z;
            if let Some(fp) = &cfg.flying_pixels {
                // The 4-neighbour with the largest depth jump beyond the edge threshold.
                let mut jump: Option<f64> = None;
                let nbs = [
                    (a > 0).then(|| px - 1),
                    (a + 1 < w).then(|| px + 1),
                    (b > 0).then(|| px - w),
                    (b + 1 < h).then(|| px + w),
                ];
                for q in nbs.into_iter().flatten() {
                    if rendered.organ[q] == NO_ORGAN {
                        continue;
                    }
                    let d = depth[q] as f64 - z;
                    if d.abs() > fp.edge_jump && jump.is_none_or(|j| d.abs() > j.abs()) {
                        jump = Some(d);
                    }
                }
                if let Some(d) = jump
                    && flying.random::<f64>() < fp.probability
                {
                    zm = z + flying.random::<f64>() * d;
                }
            }
            if cfg.gaussian {
                let e: f64 = noise.sample(StandardNormal);
                zm += stereo_sigma(zm, k.fx, s.baseline, cfg.subpixel_sigma) * e;
            }
            if zm > 0.0 {
                out[px] = zm as f32;
            }
        }
    }
    out
}
