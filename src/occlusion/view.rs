//! View geometry shared by all label variants: the view-plane basis of a direction and the
//! seeded 5° viewpoint jitter of the `_j1` variants.

use crate::util::derive_seed;
use parry3d::math::Vec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Tilt of the `_j1` variants, degrees.
pub const JITTER_DEG: f32 = 5.0;

/// View-plane basis `(u, v)` of a unit direction `d` (toward the viewer): `(u, v, d)` is
/// right-handed and orthonormal. Deterministic in `d` alone, so every variant and the z-buffer
/// share one pixel grid: `u = normalize(h × d)` with helper `h` = world z unless `d` is within
/// ~26° of vertical (|d.z| ≥ 0.9), then world x; `v = d × u`.
pub fn view_basis(d: Vec3) -> (Vec3, Vec3) {
    let h = if d.z.abs() < 0.9 { Vec3::Z } else { Vec3::X };
    let u = h.cross(d).normalize();
    let v = d.cross(u);
    (u, v)
}

/// Calls `out` for every pixel (in units of the pixel edge, pixel `(x, y)` centred at
/// `(x + 0.5, y + 0.5)`) whose centre lies within `r` of the projected point `(a, b)`: the splat
/// of one point on a view plane, as the `silhouette` ranker and the network's far-field cover
/// draw them.
pub fn splat(a: f32, b: f32, r: f32, out: &mut impl FnMut(i32, i32)) {
    let (x0, x1) = ((a - r - 0.5).floor() as i32, (a + r - 0.5).ceil() as i32);
    let (y0, y1) = ((b - r - 0.5).floor() as i32, (b + r - 0.5).ceil() as i32);
    for x in x0..=x1 {
        for y in y0..=y1 {
            let (dx, dy) = (x as f32 + 0.5 - a, y as f32 + 0.5 - b);
            if dx * dx + dy * dy <= r * r {
                out(x, y);
            }
        }
    }
}

/// Radius, in pixels, of the disc fitted to a fruit's points projected by `project` (pixel
/// coordinates relative to the disc's centre): the 95th percentile of their distances from the
/// centre, at least half a pixel. `None` for no points.
pub fn fitted_disc_radius(points: impl Iterator<Item = Vec3>, project: impl Fn(Vec3) -> (f32, f32)) -> Option<f32> {
    let mut radii: Vec<f32> = points
        .map(|p| {
            let (a, b) = project(p);
            (a * a + b * b).sqrt()
        })
        .collect();
    if radii.is_empty() {
        return None;
    }
    radii.sort_by(f32::total_cmp);
    Some(radii[((radii.len() as f32 * 0.95) as usize).min(radii.len() - 1)].max(0.5))
}

/// `d` tilted by [`JITTER_DEG`] about a random axis perpendicular to it. The axis angle in the
/// (u, v) plane is drawn from a stream seeded by (scene seed, fruit id, direction k), so every
/// fruit-direction gets its own, reproducible tilt.
pub fn jittered_direction(d: Vec3, scene_seed: u64, fruit: u32, k: usize) -> Vec3 {
    let seed = derive_seed(derive_seed(scene_seed ^ 0x0CC1_05E5, fruit as u64), k as u64);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let phi: f32 = rng.random_range(0.0..std::f32::consts::TAU);
    let (u, v) = view_basis(d);
    let axis = u * phi.cos() + v * phi.sin();
    let t = JITTER_DEG.to_radians();
    // Rodrigues with axis ⟂ d: d cos t + (axis × d) sin t.
    (d * t.cos() + axis.cross(d) * t.sin()).normalize()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn basis_is_orthonormal_and_jitter_is_five_degrees() {
        for d in [Vec3::X, Vec3::Z, -Vec3::Z, Vec3::new(1.0, -2.0, 0.5).normalize()] {
            let (u, v) = view_basis(d);
            assert!((u.length() - 1.0).abs() < 1e-6 && (v.length() - 1.0).abs() < 1e-6);
            assert!(u.dot(d).abs() < 1e-6 && v.dot(d).abs() < 1e-6 && u.dot(v).abs() < 1e-6);
            assert!((u.cross(v) - d).length() < 1e-5);
            let j = jittered_direction(d, 7, 3, 2);
            let ang = j.dot(d).clamp(-1.0, 1.0).acos().to_degrees();
            assert!((ang - JITTER_DEG).abs() < 1e-2, "{ang}");
            assert_eq!(j, jittered_direction(d, 7, 3, 2));
            assert_ne!(j, jittered_direction(d, 7, 3, 3));
        }
    }
}
