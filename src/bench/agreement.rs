//! `sgdor bench agreement`: how closely the voxel z-buffer labels agree with orthographic rays
//! through the same pixel grid on generated scenes (default plant and cloud config, seeds
//! 1..=scenes): mean |ΔU|, signed bias, silhouette ratio and dominant-occluder agreement.

use crate::cloud::{CloudConfig, sample_scene};
use crate::occlusion::agreement::Agreement;
use crate::occlusion::zbuffer::{SplatAt, VoxelScene, label_zbuffer_voxels};
use crate::occlusion::{LabelParams, LabelVariant, label_raycast};
use crate::plant::{PlantConfig, generate_scene};
use anyhow::{Context, Result};
use std::fmt;

/// What to compare.
#[derive(Clone, Copy, Debug)]
pub struct AgreementOptions {
    /// Generated scenes (seeds 1..=scenes).
    pub scenes: u64,
    /// Where the z-buffer splats each voxel.
    pub splat: SplatAt,
}

/// The figures, with the z-buffer as the reference.
#[derive(Clone, Debug)]
pub struct AgreementReport {
    /// Scenes compared.
    pub scenes: u64,
    /// Where the z-buffer splatted.
    pub splat: SplatAt,
    /// Pooled sums.
    pub agreement: Agreement,
}

impl fmt::Display for AgreementReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let a = &self.agreement;
        write!(
            f,
            "z-buffer (splats at the {}) against ortho_j0 rays, {} scenes, {} fruit-directions: mean |ΔU| {:.4}, signed bias {:+.4}, silhouette ratio {:.4}; dominant occluder agrees in {:.4} of {} queries ({:.4} where either has one)",
            match self.splat {
                SplatAt::StoredPoint => "stored points",
                SplatAt::VoxelCentre => "voxel centres",
            },
            self.scenes,
            a.pairs,
            a.mean_abs_union_diff(),
            a.mean_union_diff(),
            a.silhouette_ratio(),
            a.dominant_agreement(),
            a.queries,
            a.dominant_agreement_either()
        )
    }
}

/// Labels each scene both ways and pools the agreement.
pub fn bench_agreement(opts: &AgreementOptions) -> Result<AgreementReport> {
    let (plant, cloud_cfg) = (PlantConfig::default(), CloudConfig::default());
    let s = cloud_cfg.voxel_size as f32;
    let params = LabelParams::new(s);
    let mut agreement = Agreement::default();
    for seed in 1..=opts.scenes {
        let scene = generate_scene(&plant, seed);
        let cloud = sample_scene(&scene, &cloud_cfg);
        let voxels = VoxelScene::with_splat(&scene, &cloud, s, opts.splat)?;
        let z = label_zbuffer_voxels(&scene, &voxels, &params)?;
        let o = label_raycast(&scene, LabelVariant::OrthoJ0, &params)?;
        agreement.add(&z, &o).with_context(|| format!("scene {seed}"))?;
    }
    Ok(AgreementReport { scenes: opts.scenes, splat: opts.splat, agreement })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_scene_agrees_mostly() {
        let r = bench_agreement(&AgreementOptions { scenes: 1, splat: SplatAt::StoredPoint }).unwrap();
        let a = &r.agreement;
        assert!(a.pairs > 0 && a.pairs.is_multiple_of(crate::occlusion::K), "{a:?}");
        assert!(a.mean_abs_union_diff() < 0.1 && a.dominant_agreement() > 0.5, "{r}");
        assert!(a.dominant_agree <= a.queries && a.either_agree <= a.either);
    }
}
