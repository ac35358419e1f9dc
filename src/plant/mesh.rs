//! Triangle meshes of organs, and the builders (tubes, parametric surfaces) the generator uses.

use parry3d::math::Vec3;
use parry3d::shape::TriMesh;

/// A triangle mesh in world coordinates, with a small per-face part code.
///
/// Part codes are organ-specific: for leaves 0 = petiole, 1 = inner blade, 2 = outer blade
/// (the physics stage splits a leaf into these three segments); other organs use 0.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OrganMesh {
    /// Vertex positions, metres, world frame.
    pub vertices: Vec<Vec3>,
    /// Triangles as indices into `vertices`.
    pub faces: Vec<[u32; 3]>,
    /// One part code per face.
    pub parts: Vec<u8>,
}

/// Part code of a leaf's petiole faces (a shoot-level structure).
pub const PART_PETIOLE: u8 = 0;
/// Part code of the inner half of a leaf blade.
pub const PART_BLADE_INNER: u8 = 1;
/// Part code of the outer half of a leaf blade.
pub const PART_BLADE_OUTER: u8 = 2;

impl OrganMesh {
    /// Appends another mesh, re-indexing its faces.
    pub fn append(&mut self, other: &OrganMesh) {
        let base = self.vertices.len() as u32;
        self.vertices.extend_from_slice(&other.vertices);
        self.faces.extend(other.faces.iter().map(|f| [f[0] + base, f[1] + base, f[2] + base]));
        self.parts.extend_from_slice(&other.parts);
    }

    /// The three corners of face `f`.
    pub fn triangle(&self, f: usize) -> [Vec3; 3] {
        let [a, b, c] = self.faces[f];
        [self.vertices[a as usize], self.vertices[b as usize], self.vertices[c as usize]]
    }

    /// Area of face `f`.
    pub fn face_area(&self, f: usize) -> f32 {
        let [a, b, c] = self.triangle(f);
        0.5 * (b - a).cross(c - a).length()
    }

    /// Total surface area.
    pub fn area(&self) -> f32 {
        (0..self.faces.len()).map(|f| self.face_area(f)).sum()
    }

    /// Area-weighted surface centroid: the mean of a uniform sample of the surface.
    pub fn centroid(&self) -> Vec3 {
        let mut acc = Vec3::ZERO;
        let mut total = 0.0f32;
        for f in 0..self.faces.len() {
            let [a, b, c] = self.triangle(f);
            let area = 0.5 * (b - a).cross(c - a).length();
            acc += (a + b + c) / 3.0 * area;
            total += area;
        }
        if total > 0.0 { acc / total } else { Vec3::ZERO }
    }

    /// Axis-aligned bounds `(min, max)` of the vertices.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for v in &self.vertices {
            lo = lo.min(*v);
            hi = hi.max(*v);
        }
        (lo, hi)
    }

    /// The mesh as a parry triangle mesh (for collision and ray queries).
    pub fn to_trimesh(&self) -> Option<TriMesh> {
        TriMesh::new(self.vertices.clone(), self.faces.clone()).ok()
    }
}

/// An orthonormal frame `(normal, binormal)` perpendicular to `t`.
pub fn perpendicular_frame(t: Vec3) -> (Vec3, Vec3) {
    let helper = if t.z.abs() < 0.9 { Vec3::Z } else { Vec3::X };
    let n = t.cross(helper).normalize();
    let b = t.cross(n).normalize();
    (n, b)
}

/// A tube around a polyline with per-point radii, `sides` vertices per ring, optionally capped.
///
/// Ring frames are carried along the path by parallel transport, so the tube does not twist.
pub fn tube(path: &[Vec3], radii: &[f32], sides: usize, part: u8, caps: bool) -> OrganMesh {
    let mut mesh = OrganMesh::default();
    if path.len() < 2 {
        return mesh;
    }
    let tangent = |i: usize| -> Vec3 {
        let a = path[i.saturating_sub(1)];
        let b = path[(i + 1).min(path.len() - 1)];
        (b - a).normalize_or_zero()
    };
    let (mut n, _) = perpendicular_frame(tangent(0));
    let mut prev_t = tangent(0);
    for (i, &p) in path.iter().enumerate() {
        let t = tangent(i);
        // Parallel transport: remove the component of the old normal along the new tangent.
        let proj = n - t * n.dot(t);
        n = if proj.length_squared() > 1e-12 { proj.normalize() } else { perpendicular_frame(t).0 };
        let b = t.cross(n);
        prev_t = t;
        for s in 0..sides {
            let a = std::f32::consts::TAU * s as f32 / sides as f32;
            mesh.vertices.push(p + (n * a.cos() + b * a.sin()) * radii[i]);
        }
    }
    let _ = prev_t;
    let ring = |r: usize, s: usize| (r * sides + s % sides) as u32;
    for r in 0..path.len() - 1 {
        for s in 0..sides {
            mesh.faces.push([ring(r, s), ring(r + 1, s), ring(r + 1, s + 1)]);
            mesh.faces.push([ring(r, s), ring(r + 1, s + 1), ring(r, s + 1)]);
        }
    }
    if caps {
        for (r, end) in [(0usize, path[0]), (path.len() - 1, path[path.len() - 1])] {
            let c = mesh.vertices.len() as u32;
            mesh.vertices.push(end);
            for s in 0..sides {
                if r == 0 {
                    mesh.faces.push([c, ring(r, s + 1), ring(r, s)]);
                } else {
                    mesh.faces.push([c, ring(r, s), ring(r, s + 1)]);
                }
            }
        }
    }
    mesh.parts = vec![part; mesh.faces.len()];
    mesh
}

/// A quad grid surface `rows × cols` of vertices given by `point(i, j)`, split into triangles;
/// `part(i)` gives the part code of the quads between rows `i` and `i + 1`.
pub fn grid_surface(
    rows: usize,
    cols: usize,
    point: impl Fn(usize, usize) -> Vec3,
    part: impl Fn(usize) -> u8,
) -> OrganMesh {
    let mut mesh = OrganMesh::default();
    for i in 0..rows {
        for j in 0..cols {
            mesh.vertices.push(point(i, j));
        }
    }
    let idx = |i: usize, j: usize| (i * cols + j) as u32;
    for i in 0..rows.saturating_sub(1) {
        for j in 0..cols.saturating_sub(1) {
            mesh.faces.push([idx(i, j), idx(i + 1, j), idx(i + 1, j + 1)]);
            mesh.faces.push([idx(i, j), idx(i + 1, j + 1), idx(i, j + 1)]);
            mesh.parts.push(part(i));
            mesh.parts.push(part(i));
        }
    }
    mesh
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn capped_tube_area_matches_cylinder() {
        let path: Vec<Vec3> = (0..=10).map(|i| Vec3::new(0.0, 0.0, i as f32 * 0.1)).collect();
        let radii = vec![0.05; path.len()];
        let m = tube(&path, &radii, 64, 0, true);
        let r = 0.05f32;
        let expected = std::f32::consts::TAU * r * 1.0 + 2.0 * std::f32::consts::PI * r * r;
        assert!((m.area() - expected).abs() / expected < 0.01, "{} vs {expected}", m.area());
        let c = m.centroid();
        assert!((c - Vec3::new(0.0, 0.0, 0.5)).length() < 1e-3, "{c:?}");
        assert_eq!(m.parts.len(), m.faces.len());
        assert!(m.to_trimesh().is_some());
    }

    #[test]
    fn grid_surface_is_a_unit_square() {
        let m = grid_surface(5, 5, |i, j| Vec3::new(i as f32 / 4.0, j as f32 / 4.0, 0.0), |i| i as u8);
        assert_eq!(m.faces.len(), 32);
        assert!((m.area() - 1.0).abs() < 1e-5);
        let mut a = m.clone();
        a.append(&m);
        assert_eq!(a.faces.len(), 64);
        assert!((a.area() - 2.0).abs() < 1e-5);
    }
}
