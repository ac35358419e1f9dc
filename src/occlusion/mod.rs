//! Stage 3: direction-conditioned occlusion labels of every fruit by every leaf.
//!
//! * [`frame`]: the fruit-local frame and the K = 18 directions.
//! * [`zbuffer`]: the voxel z-buffer labeller (`zbuf`, the training labels).
//! * [`labels`]: the label data shared by all variants, and [`LabelVariant`].
//! * [`raycast`]: the ray-cast variants against the organ meshes.
//! * [`raster`]: the triangle rasteriser with depth peeling that answers their rays by default.
//! * [`agreement`]: how two label sets of the same scenes agree.
//! * [`cover`]: ground cover seen from above (canopy statistics), with the same rasteriser.
//! * [`view`]: view-plane basis and the seeded 5° jitter.

pub mod agreement;
pub mod cover;
pub mod frame;
pub mod labels;
pub mod raster;
pub mod raycast;
pub mod view;
pub mod zbuffer;

#[cfg(test)]
mod tests;

pub use frame::{FruitFrame, K, direction_local, direction_world, frame_from_axis, fruit_frame};
pub use labels::{FruitLabels, LabelParams, LabelVariant, LeafLabels, PushLabelInfo, SceneLabels};
pub use raycast::{
    Engine, MeshScene, label_raycast, label_raycast_meshes, label_raycast_meshes_with, label_raycast_with,
};
pub use zbuffer::{
    DirectionView, SplatAt, VoxelScene, label_zbuffer, label_zbuffer_voxels, zbuffer_view, zbuffer_view_along,
};

use crate::cloud::PointCloud;
use crate::plant::Scene;

/// Labels of `scene` from `variant`: the z-buffer reads `cloud`, the ray casts the meshes.
pub fn label_scene(
    scene: &Scene,
    cloud: &PointCloud,
    variant: LabelVariant,
    params: &LabelParams,
) -> anyhow::Result<SceneLabels> {
    match variant {
        LabelVariant::Zbuf => label_zbuffer(scene, cloud, params),
        LabelVariant::Push => anyhow::bail!(
            "`push` labels are simulated by the push benchmark's trials (sgdor label DIR --variant push), not computed from the geometry"
        ),
        v => label_raycast(scene, v, params),
    }
}
