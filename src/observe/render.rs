//! Rendering a view: per pixel the first organ surface along the pixel-centre ray.
//!
//! The renderer is the labels' triangle rasteriser ([`crate::occlusion::raster`]) with its
//! general pinhole projection: every (pixel, triangle) answer is parry's ray–triangle test on
//! the pixel-centre ray, and a pixel keeps the nearest hit over all organs (ties: the lower
//! organ id, then the lower face). Rays are scaled to unit depth along the optical axis, so a hit's time of impact
//! is its depth z. Triangles are two-sided. Surfaces beyond the sensor's far range are not
//! rendered (they could give no valid depth and hide nothing nearer).

use super::camera::View;
use crate::occlusion::raster::{Cull, FirstHit, Grid, PinholeRays, Proj, RasterMesh};
use crate::plant::mesh::PART_PETIOLE;
use crate::plant::{OrganClass, Scene};
use anyhow::{Result, bail};
use parry3d::math::Vec3;
use parry3d::query::Ray;

/// Pixel value of "no organ" in [`Rendered::organ`].
pub const NO_ORGAN: u32 = u32::MAX;

/// One organ prepared for rendering.
struct RenderOrgan {
    raster: RasterMesh,
    centre: Vec3,
    radius: f32,
    /// Unit face normals (zero for degenerate faces).
    normals: Vec<Vec3>,
    /// Whether each face belongs to a leaf's petiole (shoot-level points).
    petiole: Vec<bool>,
    class: OrganClass,
}

/// A scene's organ meshes prepared for rendering, built once for all its views.
pub struct RenderScene {
    organs: Vec<RenderOrgan>,
}

impl RenderScene {
    /// Prepares every organ; fails on a face index past its mesh or a non-finite vertex.
    pub fn new(scene: &Scene) -> Result<Self> {
        let mut organs = Vec::with_capacity(scene.organs.len());
        for (i, o) in scene.organs.iter().enumerate() {
            let m = &o.mesh;
            if o.id as usize != i {
                bail!("organ at index {i} has id {}; organ ids must equal their index", o.id);
            }
            let nv = m.vertices.len() as u32;
            if m.faces.iter().any(|f| f.iter().any(|v| *v >= nv)) {
                bail!("organ {}: a face indexes past its {nv} vertices", o.id);
            }
            if m.vertices.iter().any(|v| !v.is_finite()) {
                bail!("organ {}: non-finite vertex", o.id);
            }
            let (lo, hi) = m.bounds();
            let centre = if m.vertices.is_empty() { Vec3::ZERO } else { (lo + hi) * 0.5 };
            let radius = m.vertices.iter().map(|v| (*v - centre).length()).fold(0.0f32, f32::max) * (1.0 + 1e-5) + 1e-6;
            let normals = (0..m.faces.len())
                .map(|f| {
                    let [a, b, c] = m.triangle(f);
                    (b - a).cross(c - a).normalize_or_zero()
                })
                .collect();
            let petiole = (0..m.faces.len())
                .map(|f| o.class == OrganClass::Leaf && m.parts.get(f) == Some(&PART_PETIOLE))
                .collect();
            organs.push(RenderOrgan {
                raster: RasterMesh::new(&m.vertices, &m.faces),
                centre,
                radius,
                normals,
                petiole,
                class: o.class,
            });
        }
        Ok(Self { organs })
    }

    /// Number of organs.
    pub fn len(&self) -> usize {
        self.organs.len()
    }

    /// Whether the scene has no organs.
    pub fn is_empty(&self) -> bool {
        self.organs.is_empty()
    }

    /// Unit normal of face `face` of organ `organ`.
    pub fn normal(&self, organ: u32, face: u32) -> Vec3 {
        self.organs[organ as usize].normals[face as usize]
    }

    /// Whether face `face` of organ `organ` is petiole (shoot-level).
    pub fn is_petiole(&self, organ: u32, face: u32) -> bool {
        self.organs[organ as usize].petiole[face as usize]
    }

    /// Class of organ `organ`.
    pub fn class(&self, organ: u32) -> OrganClass {
        self.organs[organ as usize].class
    }
}

/// The first hits of one view, row-major (`width × height`).
#[derive(Clone, Debug, PartialEq)]
pub struct Rendered {
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Depth z along the optical axis of the first hit, metres (`f32::INFINITY`: none).
    pub depth: Vec<f32>,
    /// Organ of the first hit ([`NO_ORGAN`]: none).
    pub organ: Vec<u32>,
    /// Face of the first hit in its organ's mesh.
    pub face: Vec<u32>,
}

/// The renderer's pixel-centre rays of `view` (single precision): origin the optical centre,
/// direction `rx (a − cx)/fx + (ry (b − cy)/fy + rz)`, scaled to unit depth.
pub(crate) fn pinhole_rays(view: &View) -> PinholeRays {
    let k = &view.sensor.intrinsics;
    let [rx, ry, rz] = view.axes_f32();
    let e = view.eye();
    let eye = Vec3::new(e.x as f32, e.y as f32, e.z as f32);
    PinholeRays::new(eye, rx, ry, rz, k.fx as f32, k.fy as f32, k.cx as f32, k.cy as f32, k.width, k.height)
}

/// The world ray through pixel centre `(a, b)` of `view`, exactly as the renderer casts it.
pub fn pixel_ray(view: &View, a: u32, b: u32) -> Ray {
    let [rx, ry, rz] = view.axes_f32();
    let k = &view.sensor.intrinsics;
    let e = view.eye();
    let eye = Vec3::new(e.x as f32, e.y as f32, e.z as f32);
    let (fx, fy, cx, cy) = (k.fx as f32, k.fy as f32, k.cx as f32, k.cy as f32);
    Ray::new(eye, rx * ((a as f32 - cx) / fx) + (ry * ((b as f32 - cy) / fy) + rz))
}

/// Renders `view` of `rs`.
pub fn render(rs: &RenderScene, view: &View) -> Rendered {
    let k = &view.sensor.intrinsics;
    let [rx, ry, rz] = view.axes_f32();
    let e = view.eye();
    let eye = Vec3::new(e.x as f32, e.y as f32, e.z as f32);
    let (fx, fy, cx, cy) = (k.fx as f32, k.fy as f32, k.cx as f32, k.cy as f32);
    let (w, h) = (k.width as i32, k.height as i32);
    let proj = Proj::Pinhole { eye, rx, ry, rz, fx, fy, cx, cy };
    let grid = Grid::pinhole_without_rays(k.width, k.height, proj);
    // Hits at or beyond the far range (with a margin far above rounding) are left out.
    let limit = (view.sensor.max_range * (1.0 + 1e-4)) as f32;
    // Half-angle of the cone around the optical axis that holds every pixel ray.
    let tx = ((0.0 - cx).abs().max((w as f32 - 1.0 - cx).abs()) + 1.0) / fx;
    let ty = ((0.0 - cy).abs().max((h as f32 - 1.0 - cy).abs()) + 1.0) / fy;
    let half = (tx * tx + ty * ty).sqrt().atan() + 1e-3;
    let cull = Cull::Persp { eye, d: -rz, half, max_z: limit + 1e-3 };
    let mut zb = FirstHit::new(grid, pinhole_rays(view), rz, limit);
    // Nearest organs first (by the near side of their bounding spheres): the z-buffer then
    // skips more of the ray tests behind what is already drawn. The pixels do not depend on the
    // order (see `FirstHit::pass`).
    let mut order: Vec<(f32, u32)> = rs
        .organs
        .iter()
        .enumerate()
        .filter(|(_, o)| !o.normals.is_empty() && cull.keep(o.centre, o.radius))
        .map(|(i, o)| ((o.centre - eye).dot(rz) - o.radius, i as u32))
        .collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    for (_, i) in order {
        zb.pass(i, &rs.organs[i as usize].raster, &cull);
    }
    let depth = zb.toi.iter().zip(&zb.organ).map(|(t, o)| if *o == NO_ORGAN { f32::INFINITY } else { *t }).collect();
    Rendered { width: k.width, height: k.height, depth, organ: zb.organ, face: zb.tri }
}
