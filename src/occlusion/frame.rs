//! Fruit-local frame and the K = 18 viewing directions (docs/design.md#fruit-local-frame-and-the-18-directions).
//!
//! The frame only depends on the fruit centroid and its parent stem's axis, so the labeller
//! (ground-truth geometry) and the model stage (predicted geometry) compute it the same way.

use crate::plant::{OrganClass, Scene};
use anyhow::{Context, Result, bail};
use parry3d::math::Vec3;
use serde::{Deserialize, Serialize};

/// Number of canonical viewing directions.
pub const K: usize = 18;

/// The 18 directions in fruit-local coordinates, unnormalised, in the order of docs/design.md#fruit-local-frame-and-the-18-directions.
const DIRECTIONS_RAW: [[f32; 3]; K] = [
    [1.0, 0.0, 0.0],
    [-1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, -1.0, 0.0],
    [0.0, 0.0, 1.0],
    [0.0, 0.0, -1.0],
    [1.0, 1.0, 0.0],
    [1.0, -1.0, 0.0],
    [-1.0, 1.0, 0.0],
    [-1.0, -1.0, 0.0],
    [1.0, 0.0, 1.0],
    [1.0, 0.0, -1.0],
    [-1.0, 0.0, 1.0],
    [-1.0, 0.0, -1.0],
    [0.0, 1.0, 1.0],
    [0.0, 1.0, -1.0],
    [0.0, -1.0, 1.0],
    [0.0, -1.0, -1.0],
];

/// Short names of the directions, index-aligned with [`direction_local`].
pub const DIRECTION_NAMES: [&str; K] = [
    "+x", "-x", "+y", "-y", "+z", "-z", "+x+y", "+x-y", "-x+y", "-x-y", "+x+z", "+x-z", "-x+z", "-x-z", "+y+z", "+y-z",
    "-y+z", "-y-z",
];

/// Minimum length of the xy-projection toward the stem for it to define x (1 mm).
pub const MIN_STEM_OFFSET: f32 = 0.001;

/// Direction `k` (0..18) in fruit-local coordinates, unit length. Panics if `k >= 18`
/// (a programming error: `k` never comes from user files).
pub fn direction_local(k: usize) -> Vec3 {
    Vec3::from_array(DIRECTIONS_RAW[k]).normalize()
}

/// A fruit-local frame: orthonormal, right-handed, `z` = world up.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FruitFrame {
    /// Origin: the fruit centroid, world coordinates.
    pub origin: [f32; 3],
    /// Local x: horizontal, toward the stem axis.
    pub x: [f32; 3],
    /// Local y = z × x.
    pub y: [f32; 3],
    /// Local z = world up.
    pub z: [f32; 3],
}

impl FruitFrame {
    /// A local vector expressed in world coordinates.
    pub fn to_world(&self, local: Vec3) -> Vec3 {
        Vec3::from_array(self.x) * local.x + Vec3::from_array(self.y) * local.y + Vec3::from_array(self.z) * local.z
    }

    /// Direction `k` in world coordinates (unit; points from the fruit toward the viewer).
    pub fn direction(&self, k: usize) -> Vec3 {
        self.to_world(direction_local(k))
    }

    /// All 18 world directions.
    pub fn directions(&self) -> [Vec3; K] {
        std::array::from_fn(|k| self.direction(k))
    }
}

/// Direction `k` of `frame` in world coordinates (same as [`FruitFrame::direction`]).
pub fn direction_world(frame: &FruitFrame, k: usize) -> Vec3 {
    frame.direction(k)
}

/// Point of a polyline axis at height `z`: linear interpolation between the two vertices that
/// bracket `z` (first bracketing segment from the start), clamped to the end points outside the
/// axis' height range. `None` for an empty axis.
pub fn axis_point_at_height(axis: &[Vec3], z: f32) -> Option<Vec3> {
    let first = *axis.first()?;
    let last = *axis.last()?;
    // Stems are generated bottom → top, but an axis read from a file may run either way.
    let (lo, hi) = if first.z <= last.z { (first, last) } else { (last, first) };
    if z <= lo.z {
        return Some(lo);
    }
    if z >= hi.z {
        return Some(hi);
    }
    for w in axis.windows(2) {
        let (a, b) = (w[0], w[1]);
        let (zmin, zmax) = (a.z.min(b.z), a.z.max(b.z));
        if z >= zmin && z <= zmax {
            let dz = b.z - a.z;
            let t = if dz.abs() > 1e-12 { ((z - a.z) / dz).clamp(0.0, 1.0) } else { 0.0 };
            return Some(a.lerp(b, t));
        }
    }
    // A non-monotone axis whose segments never bracket z (cannot happen for a connected
    // polyline spanning [lo.z, hi.z], but stay total): nearest vertex in height.
    axis.iter().copied().min_by(|a, b| (a.z - z).abs().total_cmp(&(b.z - z).abs()))
}

/// The frame of a fruit with centroid `centroid` whose parent stem has axis polyline
/// `stem_axis` (empty if unknown: x falls back to world x).
pub fn frame_from_axis(centroid: Vec3, stem_axis: &[Vec3]) -> FruitFrame {
    let z = Vec3::Z;
    let x = match axis_point_at_height(stem_axis, centroid.z) {
        Some(p) => {
            let off = p - centroid;
            let proj = Vec3::new(off.x, off.y, 0.0);
            if proj.length() >= MIN_STEM_OFFSET { proj.normalize() } else { Vec3::X }
        }
        None => Vec3::X,
    };
    let y = z.cross(x);
    FruitFrame { origin: centroid.to_array(), x: x.to_array(), y: y.to_array(), z: z.to_array() }
}

/// The frame of fruit organ `fruit` of `scene` (centroid of its mesh, axis of its stem).
pub fn fruit_frame(scene: &Scene, fruit: u32) -> Result<FruitFrame> {
    let organ = scene.organs.get(fruit as usize).with_context(|| format!("organ {fruit}: no such organ"))?;
    if organ.class != OrganClass::Fruit {
        bail!("organ {fruit} is a {}, not a fruit", organ.class.name());
    }
    let stem = scene.stem_of(fruit).with_context(|| format!("fruit {fruit}: no parent stem"))?;
    Ok(frame_from_axis(organ.centroid(), &stem.skeleton))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_points_x_toward_the_stem_and_is_orthonormal() {
        let axis = [Vec3::new(0.3, 0.1, 0.0), Vec3::new(0.3, 0.1, 0.4), Vec3::new(0.5, 0.1, 0.8)];
        // At z = 0.6 the axis is halfway along its second segment: (0.4, 0.1, 0.6).
        let f = frame_from_axis(Vec3::new(0.4, -0.2, 0.6), &axis);
        let x = Vec3::from_array(f.x);
        assert!((x - Vec3::Y).length() < 1e-6, "{x:?}");
        let (y, z) = (Vec3::from_array(f.y), Vec3::from_array(f.z));
        assert!((y - Vec3::new(-1.0, 0.0, 0.0)).length() < 1e-6);
        assert!((x.cross(y) - z).length() < 1e-6);
        // Above the axis the end point is used.
        let f = frame_from_axis(Vec3::new(0.5, 0.0, 2.0), &axis);
        assert!((Vec3::from_array(f.x) - Vec3::Y).length() < 1e-6);
        // Fruit on the axis, or no axis: world x.
        assert_eq!(frame_from_axis(Vec3::new(0.3, 0.1, 0.2), &axis).x, [1.0, 0.0, 0.0]);
        assert_eq!(frame_from_axis(Vec3::ZERO, &[]).x, [1.0, 0.0, 0.0]);
    }

    #[test]
    fn directions_are_unit_distinct_and_in_design_order() {
        for k in 0..K {
            assert!((direction_local(k).length() - 1.0).abs() < 1e-6);
            for j in 0..k {
                assert!(direction_local(k).dot(direction_local(j)) < 0.99);
            }
        }
        assert_eq!(direction_local(3), Vec3::new(0.0, -1.0, 0.0));
        let d13 = direction_local(13);
        assert!((d13 - Vec3::new(-1.0, 0.0, -1.0) / 2f32.sqrt()).length() < 1e-6);
        let f = frame_from_axis(Vec3::ZERO, &[Vec3::new(0.0, 1.0, -1.0), Vec3::new(0.0, 1.0, 1.0)]);
        assert!((direction_world(&f, 0) - Vec3::Y).length() < 1e-6);
        assert!((direction_world(&f, 2) + Vec3::X).length() < 1e-6);
    }

    #[test]
    fn generated_fruits_have_frames_and_non_fruits_are_refused() {
        let scene = crate::plant::generate_scene(&crate::plant::PlantConfig::default(), 5);
        let fruits: Vec<u32> = scene.organs_of(OrganClass::Fruit).map(|o| o.id).collect();
        assert!(!fruits.is_empty());
        for id in fruits {
            let f = fruit_frame(&scene, id).unwrap();
            assert_eq!(f.z, [0.0, 0.0, 1.0]);
        }
        assert!(fruit_frame(&scene, 0).is_err());
        assert!(fruit_frame(&scene, 1_000_000).is_err());
    }
}
