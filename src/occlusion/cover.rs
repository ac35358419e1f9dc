//! Ground cover seen from above: which pixels of a vertical orthographic view a set of organs
//! covers, with the ray-cast labels' triangle rasteriser ([`super::raster`]: its pixel grid,
//! per-triangle pixel coverage and parry's ray–triangle test, without the depth peeling).
//!
//! The grid is the labels' pixel grid for the view from +z: pixel `(a, b)` is the square
//! `[a·s, (a+1)·s) × [b·s, (b+1)·s)` in world (x, y), anchored at the origin, and a pixel is
//! covered when the vertical ray through its centre hits one of the organs (two-sided triangles,
//! closed edges, as in the ray-cast labels). Triangles seen exactly edge-on (within the
//! rasteriser's rounding bound) are skipped: a vertical ray cannot hit their interior, and the
//! rasteriser would otherwise test them against every pixel.

use super::raster::{Grid, Proj, RasterMesh};
use crate::plant::Scene;
use anyhow::{Result, bail};
use parry3d::math::Vec3;
use parry3d::query::Ray;

/// Pixel counts of a top view over a region.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TopCover {
    /// Pixels whose centre lies in the region.
    pub pixels: u64,
    /// Of those, pixels covered by at least one of the organs.
    pub covered: u64,
}

impl TopCover {
    /// `covered / pixels` (0 for an empty region).
    pub fn fraction(&self) -> f64 {
        if self.pixels == 0 { 0.0 } else { self.covered as f64 / self.pixels as f64 }
    }
}

/// The pixels of a top view: the grid spanning the region's pixel centres, row-major.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct TopView {
    /// Index of the first pixel column (x) and row (y).
    pub origin: (i32, i32),
    /// Columns and rows.
    pub size: (usize, usize),
    /// Per pixel: its centre lies in the region.
    pub inside: Vec<bool>,
    /// Per pixel: a vertical ray through its centre hits one of the organs.
    pub covered: Vec<bool>,
}

impl TopView {
    /// The counts over the region.
    pub fn cover(&self) -> TopCover {
        let pixels = self.inside.iter().filter(|&&i| i).count() as u64;
        let covered = self.inside.iter().zip(&self.covered).filter(|(i, c)| **i && **c).count() as u64;
        TopCover { pixels, covered }
    }
}

/// Top-view cover, at pixel size `s`, of the region `rects` (each `[x0, x1, y0, y1]`, metres; a
/// pixel counts once however many rectangles hold its centre) by the organs `organs` of `scene`.
pub fn top_cover(scene: &Scene, organs: &[u32], rects: &[[f64; 4]], s: f32) -> Result<TopCover> {
    Ok(top_view(scene, organs, rects, s)?.cover())
}

/// The top view behind [`top_cover`], pixel by pixel, on the grid of the region's pixel centres.
pub fn top_view(scene: &Scene, organs: &[u32], rects: &[[f64; 4]], s: f32) -> Result<TopView> {
    if !(s.is_finite() && s > 0.0) {
        bail!("pixel size {s} must be positive");
    }
    if rects.is_empty() {
        return Ok(TopView::default());
    }
    let sd = s as f64;
    // Pixel index range whose centres (index + ½)·s lie in [lo, hi].
    let range = |lo: f64, hi: f64| ((lo / sd - 0.5).ceil() as i32, (hi / sd - 0.5).floor() as i32);
    let (mut a, mut b) = ((i32::MAX, i32::MIN), (i32::MAX, i32::MIN));
    for r in rects {
        let (ra, rb) = (range(r[0], r[1]), range(r[2], r[3]));
        a = (a.0.min(ra.0), a.1.max(ra.1));
        b = (b.0.min(rb.0), b.1.max(rb.1));
    }
    if a.0 > a.1 || b.0 > b.1 {
        return Ok(TopView::default());
    }
    let mut meshes = Vec::with_capacity(organs.len());
    let mut top = 0.0f32;
    for &id in organs {
        let Some(o) = scene.organs.get(id as usize) else { bail!("organ {id}: not in the scene") };
        let m = &o.mesh;
        let nv = m.vertices.len() as u32;
        if m.faces.iter().any(|f| f.iter().any(|i| *i >= nv)) {
            bail!("organ {id}: a face indexes past its {nv} vertices");
        }
        if m.vertices.iter().any(|v| !v.is_finite()) {
            bail!("organ {id}: non-finite vertex");
        }
        top = m.vertices.iter().fold(top, |t, v| t.max(v.z));
        let faces: Vec<[u32; 3]> = m
            .faces
            .iter()
            .copied()
            .filter(|f| {
                let [p, q, r] = f.map(|i| m.vertices[i as usize]);
                let (ab, ac) = (q - p, r - p);
                let l = ab.length().max(ac.length()).max((r - q).length());
                ab.cross(ac).z.abs() > 8.0 * f32::EPSILON * l * l
            })
            .collect();
        meshes.push(RasterMesh::new(&m.vertices, &faces));
    }
    let far = top + s;
    let ray = |a: i32, b: i32| {
        Ray::new(Vec3::new((a as f32 + 0.5) * s, (b as f32 + 0.5) * s, far), Vec3::new(0.0, 0.0, -1.0))
    };
    let proj = Proj::Ortho { u: Vec3::X, v: Vec3::Y, off_u: 0.0, off_v: 0.0, inv_s: 1.0 / s };
    let grid = Grid::new(a, b, proj, ray);
    let mut hit = vec![false; grid.len()];
    for mesh in &meshes {
        grid.mark_hits(mesh, &mut hit);
    }

    let inside = |pa: i32, pb: i32| {
        let (x, y) = ((pa as f64 + 0.5) * sd, (pb as f64 + 0.5) * sd);
        rects.iter().any(|r| x >= r[0] && x <= r[1] && y >= r[2] && y <= r[3])
    };
    let size = ((a.1 - a.0 + 1) as usize, (b.1 - b.0 + 1) as usize);
    let mut view = TopView { origin: (a.0, b.0), size, inside: Vec::with_capacity(hit.len()), covered: hit };
    for pb in b.0..=b.1 {
        for pa in a.0..=a.1 {
            view.inside.push(inside(pa, pb));
        }
    }
    Ok(view)
}
