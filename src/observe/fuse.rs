//! Back-projection of measured depths and their fusion into per-organ voxels.
//!
//! A measured pixel (a, b) at depth z lies at `t + z·R·((a − cx)/fx, (b − cy)/fy, 1)` in the
//! world (double precision, rounded to single for the point). Points are gathered per
//! (organ hit, voxel) on the cloud's world-aligned grid, summing positions in double precision
//! in a fixed order (view by view, pixels row-major), so the result does not depend on threads.
//! The reduced point of a voxel is the mean of its points, clamped into the voxel as the
//! complete cloud's reduction does ([`crate::cloud::sample::voxel_point`]).

use super::camera::View;
use super::render::{NO_ORGAN, RenderScene, Rendered};
use crate::cloud::sample::voxel_key;
use crate::util::{FastMap as HashMap, FastSet as HashSet};
use nalgebra::Vector3;
use parry3d::math::Vec3;

/// A voxel key of one organ.
pub type OrganVoxel = (u32, [i32; 3]);

/// The points of one organ in one voxel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VoxelSum {
    /// Sum of the point positions.
    pub sum: [f64; 3],
    /// Number of points.
    pub count: u32,
    /// How many of them hit petiole faces.
    pub petiole: u32,
}

impl VoxelSum {
    fn add(&mut self, p: Vec3, petiole: bool) {
        self.sum[0] += p.x as f64;
        self.sum[1] += p.y as f64;
        self.sum[2] += p.z as f64;
        self.count += 1;
        self.petiole += petiole as u32;
    }

    /// Adds another sum.
    pub fn merge(&mut self, o: &VoxelSum) {
        for i in 0..3 {
            self.sum[i] += o.sum[i];
        }
        self.count += o.count;
        self.petiole += o.petiole;
    }

    /// Mean position, single precision.
    pub fn mean(&self) -> Vec3 {
        let n = self.count as f64;
        Vec3::new((self.sum[0] / n) as f32, (self.sum[1] / n) as f32, (self.sum[2] / n) as f32)
    }
}

/// Per (organ, voxel) sums in first-seen order, with a lookup.
#[derive(Clone, Debug, Default)]
pub struct VoxelSums {
    index: HashMap<OrganVoxel, u32>,
    /// Keys and sums in first-seen order.
    pub entries: Vec<(OrganVoxel, VoxelSum)>,
    last: Option<(OrganVoxel, u32)>,
}

impl VoxelSums {
    fn slot(&mut self, key: OrganVoxel) -> usize {
        // Neighbouring pixels mostly fall in the same voxel: skip the hash lookup then.
        if let Some((k, i)) = self.last
            && k == key
        {
            return i as usize;
        }
        let next = self.entries.len() as u32;
        let i = *self.index.entry(key).or_insert(next);
        if i == next {
            self.entries.push((key, VoxelSum { sum: [0.0; 3], count: 0, petiole: 0 }));
        }
        self.last = Some((key, i));
        i as usize
    }

    /// Adds every entry of `other` in its order.
    pub fn merge(&mut self, other: &VoxelSums) {
        for (k, s) in &other.entries {
            let i = self.slot(*k);
            self.entries[i].1.merge(s);
        }
    }

    /// The entries sorted by (organ, voxel key).
    pub fn sorted(&self) -> Vec<(OrganVoxel, VoxelSum)> {
        let mut v = self.entries.clone();
        v.sort_unstable_by_key(|e| e.0);
        v
    }
}

/// What one view contributes to an observation.
#[derive(Clone, Debug, Default)]
pub struct ViewPoints {
    /// Measured points per (organ, voxel).
    pub sums: VoxelSums,
    /// Voxels of the noise-free hits of measured pixels, per organ (for the observed fraction
    /// of the complete cloud).
    pub seen: HashSet<OrganVoxel>,
    /// Pixels with a measured depth.
    pub measured: u64,
}

/// Calls `f(pixel, world point)` for every pixel of `view` with a depth in `depth` (row-major,
/// 0 = none).
pub fn back_project(view: &View, depth: &[f32], mut f: impl FnMut(usize, Vector3<f64>)) {
    let k = &view.sensor.intrinsics;
    let r = view.pose.rotation.matrix();
    let t = view.eye();
    let w = k.width as usize;
    for (px, &z) in depth.iter().enumerate() {
        if z <= 0.0 {
            continue;
        }
        let ray = k.ray((px % w) as u32, (px / w) as u32);
        f(px, t + r * (ray * z as f64));
    }
}

fn to_f32(p: Vector3<f64>) -> Vec3 {
    Vec3::new(p.x as f32, p.y as f32, p.z as f32)
}

/// Back-projects `measured` (from [`super::noise::measure`]) and gathers its points per
/// (organ hit, voxel of edge `s`); the noise-free hit of every measured pixel marks its voxel
/// as seen.
pub fn view_points(view: &View, rendered: &Rendered, measured: &[f32], rs: &RenderScene, s: f32) -> ViewPoints {
    let mut out = ViewPoints::default();
    let mut last_seen: Option<OrganVoxel> = None;
    let (k, r, t) = (&view.sensor.intrinsics, view.pose.rotation.matrix(), view.eye());
    let w = k.width as usize;
    back_project(view, measured, |px, p| {
        let organ = rendered.organ[px];
        if organ == NO_ORGAN {
            return;
        }
        let p = to_f32(p);
        let slot = out.sums.slot((organ, voxel_key(p, s)));
        out.sums.entries[slot].1.add(p, rs.is_petiole(organ, rendered.face[px]));
        out.measured += 1;
        let ray = k.ray((px % w) as u32, (px / w) as u32);
        let truth = (organ, voxel_key(to_f32(t + r * (ray * rendered.depth[px] as f64)), s));
        if last_seen != Some(truth) {
            out.seen.insert(truth);
            last_seen = Some(truth);
        }
    });
    out
}
