//! Graph nodes: one per instance of a segmented point cloud.

use crate::cloud::PointCloud;
use crate::plant::OrganClass;
use parry3d::math::Vec3;
use std::collections::BTreeMap;

/// One organ instance as seen in its points.
#[derive(Clone, Debug, PartialEq)]
pub struct Node {
    /// Instance id in the cloud.
    pub instance: u32,
    /// Class used for type-aware edges (ground truth or a model's prediction).
    pub class: OrganClass,
    /// Mean of the instance's points (shoot points excluded when others exist), metres.
    pub centroid: Vec3,
    /// Axis-aligned extent of those points, metres.
    pub extent: Vec3,
    /// Number of points used.
    pub points: usize,
}

/// Point indices of each instance, in ascending instance order, whatever the cloud's point order
/// (a robot's cloud may interleave instances).
pub fn instance_indices(cloud: &PointCloud) -> BTreeMap<u32, Vec<usize>> {
    let mut map: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
    for (i, &inst) in cloud.instance.iter().enumerate() {
        map.entry(inst).or_default().push(i);
    }
    map
}

/// Builds one node per instance, in ascending instance order. `class_of(instance, cloud_class)`
/// picks the class to use (the cloud's class for ground truth, or a prediction); `None` skips it.
///
/// Shoot points (petioles) are left out of centroids and extents, as the paper drops shoot-level
/// clusters: a leaf node describes its blade. An instance made only of shoot points keeps them.
pub fn nodes_from_cloud(cloud: &PointCloud, class_of: &dyn Fn(u32, u8) -> Option<OrganClass>) -> Vec<Node> {
    let mut out = Vec::new();
    for (instance, all) in instance_indices(cloud) {
        let blade: Vec<usize> = all.iter().copied().filter(|&i| cloud.shoot[i] == 0).collect();
        let idx = if blade.is_empty() { all } else { blade };
        let Some(class) = class_of(instance, cloud.class[idx[0]]) else { continue };
        let mut sum = Vec3::ZERO;
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for &i in &idx {
            let p = Vec3::from_array(cloud.points[i]);
            sum += p;
            lo = lo.min(p);
            hi = hi.max(p);
        }
        out.push(Node { instance, class, centroid: sum / idx.len() as f32, extent: hi - lo, points: idx.len() });
    }
    out
}

/// Ground-truth classes: the class stored with the points.
pub fn ground_truth_class(_instance: u32, cloud_class: u8) -> Option<OrganClass> {
    OrganClass::from_id(cloud_class)
}
