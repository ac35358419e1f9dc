//! Geometry of single organs: stems, leaves, peduncles and fruits, built from sampled parameters.
//!
//! Each builder is a pure function of its parameters, so the scene generator only decides *what*
//! to place and *where*; the shapes themselves can be tested in isolation.

use super::mesh::{
    OrganMesh, PART_BLADE_INNER, PART_BLADE_OUTER, PART_PETIOLE, grid_surface, perpendicular_frame, tube,
};
use super::organ::{BladeShape, FruitShape};
use parry3d::math::Vec3;

/// Vertical spacing of stem rings, metres.
const STEM_RING_SPACING: f32 = 0.02;
/// Vertices per stem ring.
const STEM_SIDES: usize = 8;

/// A built stem: axis, radii along it, and mesh.
pub struct StemGeometry {
    /// Axis polyline, bottom to top.
    pub axis: Vec<Vec3>,
    /// Radius at each axis point.
    pub radii: Vec<f32>,
    /// Tube mesh (capped).
    pub mesh: OrganMesh,
}

/// A tapered stem of tip height `height` rising from `base`, bowed sideways by at most
/// `curvature · height` in the direction `bow_azimuth` with `bow_waves` half-waves, and leaning
/// by the horizontal offset `lean` per metre of height (zero: upright).
#[allow(clippy::too_many_arguments)]
pub fn stem(
    base: Vec3,
    height: f32,
    base_radius: f32,
    tip_radius: f32,
    curvature: f32,
    bow_azimuth: f32,
    bow_waves: f32,
    lean: Vec3,
) -> StemGeometry {
    let n = (height / STEM_RING_SPACING).ceil().max(2.0) as usize;
    let bow = Vec3::new(bow_azimuth.cos(), bow_azimuth.sin(), 0.0);
    let mut axis = Vec::with_capacity(n + 1);
    let mut radii = Vec::with_capacity(n + 1);
    for i in 0..=n {
        let t = i as f32 / n as f32;
        // A sine bow that starts straight out of the ground: |offset| ≤ curvature · height.
        let offset = curvature * height * (std::f32::consts::PI * bow_waves * t).sin() * t.sqrt();
        let mut p = base + bow * offset + Vec3::Z * (height * t);
        // Only a leaning stem adds the offset, so an upright one keeps its exact coordinates.
        if lean != Vec3::ZERO {
            p += lean * (height * t);
        }
        axis.push(p);
        radii.push(base_radius + (tip_radius - base_radius) * t);
    }
    let mesh = tube(&axis, &radii, STEM_SIDES, 0, true);
    StemGeometry { axis, radii, mesh }
}

/// Point and radius of a stem axis at height `z` (linear interpolation; clamped at the ends).
pub fn stem_point_at_height(axis: &[Vec3], radii: &[f32], z: f32) -> (Vec3, f32) {
    let last = axis.len() - 1;
    if z <= axis[0].z {
        return (axis[0], radii[0]);
    }
    for i in 0..last {
        let (a, b) = (axis[i], axis[i + 1]);
        if z <= b.z {
            let t = ((z - a.z) / (b.z - a.z).max(1e-9)).clamp(0.0, 1.0);
            return (a.lerp(b, t), radii[i] + (radii[i + 1] - radii[i]) * t);
        }
    }
    (axis[last], radii[last])
}

/// Parameters of one leaf, angles in radians.
#[derive(Clone, Copy, Debug)]
pub struct LeafShapeParams {
    /// Blade outline.
    pub shape: BladeShape,
    /// Blade length along the midrib.
    pub blade_length: f32,
    /// Largest blade width.
    pub blade_width: f32,
    /// Petiole length.
    pub petiole_length: f32,
    /// Petiole radius.
    pub petiole_radius: f32,
    /// Azimuth about the stem.
    pub azimuth: f32,
    /// Petiole elevation above horizontal.
    pub elevation: f32,
    /// Midrib bend base → tip.
    pub midrib_curvature: f32,
    /// Extra downward rotation at the blade base.
    pub droop: f32,
    /// Twist about the midrib base → tip.
    pub twist: f32,
    /// Margin curl, fraction of half-width.
    pub cupping: f32,
}

/// Blade segments along the midrib and vertices across it.
const BLADE_ROWS: usize = 13;
const BLADE_COLS: usize = 7;

/// Relative half-width of a blade outline at midrib fraction `u` (unnormalised).
fn outline(shape: BladeShape, u: f32) -> f32 {
    let (a, b) = match shape {
        BladeShape::Ovate => (0.45, 0.9),
        BladeShape::Lanceolate => (0.35, 1.4),
    };
    u.powf(a) * (1.0 - u).powf(b)
}

/// A leaf attached at `socket` (on the stem surface): petiole tube plus a curved blade surface.
/// Returns the mesh (petiole faces part 0, blade halves parts 1 and 2) and the skeleton
/// `[socket, blade base, midrib points…]`.
pub fn leaf(socket: Vec3, p: &LeafShapeParams) -> (OrganMesh, Vec<Vec3>) {
    let out = Vec3::new(p.azimuth.cos(), p.azimuth.sin(), 0.0);
    let lateral0 = Vec3::Z.cross(out).normalize();
    let dir = |pitch: f32| out * pitch.cos() + Vec3::Z * pitch.sin();
    let petiole_dir = dir(p.elevation);
    let blade_base = socket + petiole_dir * p.petiole_length;
    let petiole_path = [socket, socket.lerp(blade_base, 0.5), blade_base];
    let mut mesh = tube(&petiole_path, &[p.petiole_radius; 3], 5, PART_PETIOLE, false);

    // Midrib by integrating a pitch that bends down linearly along the blade.
    let mut midrib = Vec::with_capacity(BLADE_ROWS);
    let mut tangents = Vec::with_capacity(BLADE_ROWS);
    let mut m = blade_base;
    let du = 1.0 / (BLADE_ROWS - 1) as f32;
    for i in 0..BLADE_ROWS {
        let u = i as f32 * du;
        let pitch = p.elevation - p.droop - p.midrib_curvature * u;
        let t = dir(pitch);
        midrib.push(m);
        tangents.push(t);
        // Midpoint rule so the polyline's length is exactly the blade length.
        let t_mid = dir(p.elevation - p.droop - p.midrib_curvature * (u + 0.5 * du));
        m += t_mid * (p.blade_length * du);
    }
    let max_outline = (0..BLADE_ROWS).map(|i| outline(p.shape, i as f32 * du)).fold(0.0f32, f32::max);
    let blade = grid_surface(
        BLADE_ROWS,
        BLADE_COLS,
        |i, j| {
            let u = i as f32 * du;
            let v = -1.0 + 2.0 * j as f32 / (BLADE_COLS - 1) as f32;
            let t = tangents[i];
            let tw = p.twist * u;
            let l = lateral0 * tw.cos() + t.cross(lateral0) * tw.sin();
            let mut n = t.cross(l);
            if n.z < 0.0 {
                n = -n;
            }
            // Keep a 1 mm sliver at base and tip so no triangle is degenerate.
            let hw = (0.5 * p.blade_width * outline(p.shape, u) / max_outline).max(0.001);
            midrib[i] + l * (v * hw) + n * (p.cupping * hw * v * v)
        },
        |i| if (i as f32 + 0.5) * du < 0.5 { PART_BLADE_INNER } else { PART_BLADE_OUTER },
    );
    mesh.append(&blade);
    let mut skeleton = vec![socket];
    skeleton.extend(midrib);
    (mesh, skeleton)
}

/// A peduncle from `socket` reaching `reach` outward along `out` and dropping `drop` to the fruit
/// top. Returns mesh, skeleton (sampled curve) and arc length.
pub fn peduncle(socket: Vec3, out: Vec3, reach: f32, drop: f32, rise: f32, radius: f32) -> (OrganMesh, Vec<Vec3>, f32) {
    let p1 = socket + out * (0.55 * reach) + Vec3::Z * rise;
    let p2 = socket + out * reach - Vec3::Z * drop;
    let n = 8;
    let curve: Vec<Vec3> = (0..=n)
        .map(|i| {
            let t = i as f32 / n as f32;
            socket * ((1.0 - t) * (1.0 - t)) + p1 * (2.0 * t * (1.0 - t)) + p2 * (t * t)
        })
        .collect();
    let length = curve.windows(2).map(|w| (w[1] - w[0]).length()).sum();
    let mesh = tube(&curve, &vec![radius; curve.len()], 6, 0, true);
    (mesh, curve, length)
}

/// Parameters of one fruit.
#[derive(Clone, Copy, Debug)]
pub struct FruitShapeParams {
    /// Blocky or elongated.
    pub shape: FruitShape,
    /// Height along the axis.
    pub height: f32,
    /// Largest diameter.
    pub width: f32,
    /// Lobe count.
    pub lobes: u32,
    /// Relative lobe depth.
    pub lobe_depth: f32,
    /// Phase of the lobes about the axis, radians.
    pub lobe_phase: f32,
}

const FRUIT_RINGS: usize = 16;
const FRUIT_SIDES: usize = 24;

/// A closed fruit surface hanging from `top` along the unit `axis` (pointing down the fruit).
/// The mesh spans exactly `height` along the axis and its largest radial distance is exactly
/// `width / 2`.
pub fn fruit(top: Vec3, axis: Vec3, p: &FruitShapeParams) -> OrganMesh {
    let (e1, e2) = perpendicular_frame(axis);
    // Vertical profile: a superellipse (blocky: flat shoulders and base) with a taper.
    let (power, taper, lobe_bottom) = match p.shape {
        FruitShape::Blocky => (3.5f32, 0.15f32, 1.0f32),
        FruitShape::Elongated => (2.2, 0.55, 0.4),
    };
    let profile = |t: f32| -> f32 {
        let s = (1.0 - (2.0 * t - 1.0).abs().powf(power)).max(0.0).powf(1.0 / power);
        s * (1.0 - taper * t * t)
    };
    let radial = |t: f32, theta: f32| -> f32 {
        // Lobes deepen toward the blossom end (bottom), as on bell peppers.
        let g = 0.4 + 0.6 * t * lobe_bottom;
        profile(t) * (1.0 + p.lobe_depth * g * (p.lobes as f32 * theta + p.lobe_phase).cos())
    };
    let mut max_r = 0.0f32;
    for i in 1..FRUIT_RINGS {
        let t = i as f32 / FRUIT_RINGS as f32;
        for j in 0..FRUIT_SIDES {
            max_r = max_r.max(radial(t, std::f32::consts::TAU * j as f32 / FRUIT_SIDES as f32));
        }
    }
    let scale = 0.5 * p.width / max_r;
    let mut mesh = OrganMesh::default();
    mesh.vertices.push(top);
    for i in 1..FRUIT_RINGS {
        let t = i as f32 / FRUIT_RINGS as f32;
        for j in 0..FRUIT_SIDES {
            let theta = std::f32::consts::TAU * j as f32 / FRUIT_SIDES as f32;
            let r = radial(t, theta) * scale;
            mesh.vertices.push(top + axis * (t * p.height) + (e1 * theta.cos() + e2 * theta.sin()) * r);
        }
    }
    mesh.vertices.push(top + axis * p.height);
    let bottom = (mesh.vertices.len() - 1) as u32;
    let ring = |i: usize, j: usize| (1 + (i - 1) * FRUIT_SIDES + j % FRUIT_SIDES) as u32;
    for j in 0..FRUIT_SIDES {
        mesh.faces.push([0, ring(1, j + 1), ring(1, j)]);
        mesh.faces.push([bottom, ring(FRUIT_RINGS - 1, j), ring(FRUIT_RINGS - 1, j + 1)]);
    }
    for i in 1..FRUIT_RINGS - 1 {
        for j in 0..FRUIT_SIDES {
            mesh.faces.push([ring(i, j), ring(i, j + 1), ring(i + 1, j + 1)]);
            mesh.faces.push([ring(i, j), ring(i + 1, j + 1), ring(i + 1, j)]);
        }
    }
    mesh.parts = vec![0; mesh.faces.len()];
    mesh
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fruit_has_exact_height_and_width() {
        for shape in [FruitShape::Blocky, FruitShape::Elongated] {
            let axis = Vec3::new(0.2, 0.0, -1.0).normalize();
            let p = FruitShapeParams { shape, height: 0.08, width: 0.07, lobes: 4, lobe_depth: 0.08, lobe_phase: 0.3 };
            let top = Vec3::new(0.1, 0.2, 0.5);
            let m = fruit(top, axis, &p);
            let along: Vec<f32> = m.vertices.iter().map(|v| (*v - top).dot(axis)).collect();
            let lo = along.iter().cloned().fold(f32::INFINITY, f32::min);
            let hi = along.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
            assert!(lo.abs() < 1e-5 && (hi - 0.08).abs() < 1e-5, "{lo} {hi}");
            let max_r = m
                .vertices
                .iter()
                .map(|v| {
                    let d = *v - top;
                    (d - axis * d.dot(axis)).length()
                })
                .fold(0.0, f32::max);
            assert!((2.0 * max_r - 0.07).abs() < 1e-4, "{max_r}");
            // Closed surface: every edge is shared by exactly two faces.
            let mut edges = std::collections::HashMap::new();
            for f in &m.faces {
                for k in 0..3 {
                    let (a, b) = (f[k].min(f[(k + 1) % 3]), f[k].max(f[(k + 1) % 3]));
                    *edges.entry((a, b)).or_insert(0) += 1;
                }
            }
            assert!(edges.values().all(|&c| c == 2));
        }
    }

    #[test]
    fn leaf_midrib_has_the_blade_length() {
        let p = LeafShapeParams {
            shape: BladeShape::Ovate,
            blade_length: 0.12,
            blade_width: 0.06,
            petiole_length: 0.03,
            petiole_radius: 0.0015,
            azimuth: 0.7,
            elevation: 0.5,
            midrib_curvature: 0.6,
            droop: 0.2,
            twist: 0.3,
            cupping: 0.2,
        };
        let (mesh, skel) = leaf(Vec3::new(0.0, 0.0, 0.5), &p);
        let midrib_len: f32 = skel[1..].windows(2).map(|w| (w[1] - w[0]).length()).sum();
        assert!((midrib_len - 0.12).abs() < 1e-4, "{midrib_len}");
        assert!(((skel[1] - skel[0]).length() - 0.03).abs() < 1e-5);
        assert_eq!(mesh.parts.len(), mesh.faces.len());
        assert!(
            mesh.parts.contains(&PART_PETIOLE)
                && mesh.parts.contains(&PART_BLADE_INNER)
                && mesh.parts.contains(&PART_BLADE_OUTER)
        );
        assert!(mesh.to_trimesh().is_some());
    }

    #[test]
    fn stem_reaches_its_height_with_bounded_bow() {
        let g = stem(Vec3::ZERO, 1.0, 0.008, 0.003, 0.05, 0.3, 1.0, Vec3::ZERO);
        assert!((g.axis.last().unwrap().z - 1.0).abs() < 1e-6);
        assert!(g.axis.iter().all(|p| Vec3::new(p.x, p.y, 0.0).length() <= 0.05 + 1e-6));
        let (p, r) = stem_point_at_height(&g.axis, &g.radii, 0.5);
        assert!((p.z - 0.5).abs() < 1e-6 && r > 0.003 && r < 0.008);
    }
}
