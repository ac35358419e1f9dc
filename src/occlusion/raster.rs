//! Triangle rasteriser with depth peeling: the default engine of the ray-cast label variants.
//!
//! For a pixel grid whose pixel-centre rays are given (the ray caster's orthographic grid or
//! pinhole camera, [`super::raycast`]), it returns for every pixel the hits along its ray: the
//! fruit's first hit and, for each other organ, its nearest hit in front of that — every organ,
//! not only the nearest surface (depth peeling, one organ at a time).
//!
//! How it equals the ray caster (parry) exactly:
//! * Coverage is found triangle by triangle: the triangle is projected (orthographic, or
//!   pinhole with a perspective divide and a near-plane clip) and its pixel-unit bounding box,
//!   grown by a rounding margin, gives the candidate pixel centres.
//! * The inside/depth decision at a candidate pixel centre is parry's own ray–triangle test,
//!   [`Tri::toi`], a copy of `parry3d::query::details::local_ray_intersection_with_triangle`
//!   (same operations in the same order on the same `Ray`), so each (pixel, triangle) answer —
//!   hit or miss, and the depth bit for bit — is parry's. That settles pixel centres exactly on
//!   an edge: they are closed (`v ≥ 0`, `v + w ≤ d`), as in parry, so a centre on an edge two
//!   triangles of one organ share hits that organ (counted once), and a centre on an organ's
//!   outline hits it — or misses it where parry's rounding misses it.
//! * The margin bounds parry's rounding (a few ulps of the coordinates, magnified by how
//!   edge-on the triangle is seen, see [`Grid::coverage`]), so no pixel parry hits is left out.
//! * Per pixel a triangle replaces the organ's depth when its time of impact is strictly
//!   smaller (parry's best-first BVH keeps the same minimum), and organs keep only hits strictly
//!   before the fruit's first hit, as the ray caster does.
//!
//! * What the triangle test alone cannot reproduce is parry's BVH pruning: a slab test on a box
//!   the ray only grazes can come out empty by rounding — or NaN (0 · ∞) for a ray with an
//!   exactly zero direction component in the plane of a box face, as axis-aligned views of
//!   axis-aligned leaves produce — and parry then misses a triangle its own test would hit.
//!   Every box on a triangle's path holds the triangle's own box, so a hit farther than
//!   rounding from that box's faces is safe ([`Tri::near_box_face`]); the few hits within it
//!   are handed to parry itself ([`Peeler::deferred`] counts them). With that the answers are parry's, pixel for pixel.

use super::labels::PixelHit;
use parry3d::math::Vec3;
use parry3d::query::{Ray, RayCast};
use parry3d::shape::TriMesh;

/// Triangles per culling chunk (consecutive faces, which the generators lay out as strips).
const CHUNK: usize = 32;
/// Near plane of the pinhole rasteriser, metres of camera depth. Triangles crossing it are
/// clipped; the part between the eye and this plane is checked against the view cone.
pub const NEAR: f32 = 1e-3;
/// Smallest rounding margin, pixels.
const BASE_MARGIN: f32 = 1e-3;
const EPS: f32 = f32::EPSILON;

/// A triangle prepared for rasterising: vertices, parry's edge vectors and normal (the same
/// values parry computes per cast), and bounds for the rounding margin.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Tri {
    a: Vec3,
    b: Vec3,
    c: Vec3,
    ab: Vec3,
    ac: Vec3,
    n: Vec3,
    /// Longest of |ab|, |ac|, |bc|.
    l: f32,
    /// Largest vertex norm.
    r: f32,
}

impl Tri {
    pub fn new(a: Vec3, b: Vec3, c: Vec3) -> Self {
        let ab = b - a;
        let ac = c - a;
        let n = ab.cross(ac);
        let l = ab.length().max(ac.length()).max((c - b).length());
        let r = a.length().max(b.length()).max(c.length());
        Self { a, b, c, ab, ac, n, l, r }
    }

    /// Time of impact of `ray` on the two-sided triangle: parry 0.31's
    /// `local_ray_intersection_with_triangle`, operation for operation, without the normal and
    /// barycentric outputs (which do not feed the decision or the time of impact).
    #[inline]
    pub fn toi(&self, ray: &Ray) -> Option<f32> {
        let (a, ab, ac, n) = (self.a, self.ab, self.ac, self.n);
        let d = n.dot(ray.dir);
        if d == 0.0 {
            return None;
        }
        let ap = ray.origin - a;
        let t = ap.dot(n);
        if (t < 0.0 && d < 0.0) || (t > 0.0 && d > 0.0) {
            return None;
        }
        let d = d.abs();
        let e = -ray.dir.cross(ap);
        if t < 0.0 {
            let v = -ac.dot(e);
            if v < 0.0 || v > d {
                return None;
            }
            let w = ab.dot(e);
            if w < 0.0 || v + w > d {
                return None;
            }
            let invd = 1.0 / d;
            Some(-t * invd)
        } else {
            let v = ac.dot(e);
            if v < 0.0 || v > d {
                return None;
            }
            let w = -ab.dot(e);
            if w < 0.0 || v + w > d {
                return None;
            }
            let invd = 1.0 / d;
            Some(t * invd)
        }
    }
}

/// Consecutive triangles with their bounding sphere.
#[derive(Clone, Copy, Debug)]
struct Chunk {
    start: u32,
    end: u32,
    centre: Vec3,
    radius: f32,
}

/// One organ's triangles in culling chunks.
#[derive(Clone, Debug, Default)]
pub(crate) struct RasterMesh {
    tris: Vec<Tri>,
    chunks: Vec<Chunk>,
}

impl RasterMesh {
    /// Triangles in face order (vertex order as given, as parry's `TriMesh` keeps it). Indices
    /// must be valid (checked by the caller).
    pub fn new(vertices: &[Vec3], faces: &[[u32; 3]]) -> Self {
        let tris: Vec<Tri> = faces
            .iter()
            .map(|f| Tri::new(vertices[f[0] as usize], vertices[f[1] as usize], vertices[f[2] as usize]))
            .collect();
        let chunks = (0..tris.len())
            .step_by(CHUNK)
            .map(|start| {
                let end = (start + CHUNK).min(tris.len());
                let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
                for t in &tris[start..end] {
                    lo = lo.min(t.a).min(t.b).min(t.c);
                    hi = hi.max(t.a).max(t.b).max(t.c);
                }
                let centre = (lo + hi) * 0.5;
                let radius = tris[start..end]
                    .iter()
                    .map(|t| (t.a - centre).length().max((t.b - centre).length()).max((t.c - centre).length()))
                    .fold(0.0f32, f32::max);
                // Grown by rounding so that the sphere holds every vertex.
                Chunk { start: start as u32, end: end as u32, centre, radius: radius * (1.0 + 1e-5) + 1e-7 }
            })
            .collect();
        Self { tris, chunks }
    }
}

impl Tri {
    /// Whether the hit at `t` along `ray` lies within rounding of a face of this triangle's
    /// bounding box. Only there can parry's BVH (AABB slab tests) prune the triangle: every box
    /// on the triangle's path holds its box, so a hit farther than the rounding bound δ from the
    /// triangle's box faces is inside all of them by δ, and the rounded slab interval can
    /// neither come out empty nor start after the hit. Along an axis where the ray's direction
    /// is exactly zero no rounding enters, but parry's slab test computes 0 · ∞ = NaN when the
    /// ray runs in a face's plane and drops the box: there the test is exact equality.
    #[inline]
    fn near_box_face(&self, ray: &Ray, t: f32) -> bool {
        let p = ray.origin + ray.dir * t;
        let lo = self.a.min(self.b).min(self.c);
        let hi = self.a.max(self.b).max(self.c);
        (0..3).any(|i| {
            let delta = if ray.dir[i] == 0.0 {
                0.0
            } else {
                8.0 * EPS * (ray.origin[i].abs() + p[i].abs() + t * ray.dir[i].abs() + t * EPS)
            };
            (p[i] - lo[i]).abs() <= delta || (p[i] - hi[i]).abs() <= delta
        })
    }
}

/// How world points map to pixel units of a grid, consistently (up to rounding) with its rays.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Proj {
    /// Pixel coordinates `((p·u − off_u) / s, (p·v − off_v) / s)`; pixel `a`'s centre at `a + ½`.
    Ortho { u: Vec3, v: Vec3, off_u: f32, off_v: f32, inv_s: f32 },
    /// Camera coordinates `(x, y, z) = (r·u, r·v, −r·d)` with `r = p − eye`; pixel coordinates
    /// `(x, y) / (z · pitch)`, pixel `a`'s centre at `a + ½`.
    Persp { eye: Vec3, u: Vec3, v: Vec3, d: Vec3, pitch: f32 },
    /// General pinhole (OpenCV convention, for `observe`): camera coordinates
    /// `(x, y, z) = (r·rx, r·ry, r·rz)` with `r = p − eye` (`rz` the optical axis); image
    /// coordinates `(fx x / z + cx, fy y / z + cy)`, pixel `a`'s centre at image coordinate `a`.
    Pinhole { eye: Vec3, rx: Vec3, ry: Vec3, rz: Vec3, fx: f32, fy: f32, cx: f32, cy: f32 },
}

/// A pixel grid: `w × h` pixels from `(a0, b0)`, with one ray per pixel centre (row-major).
pub(crate) struct Grid {
    a0: i32,
    b0: i32,
    w: usize,
    h: usize,
    rays: Vec<Ray>,
    proj: Proj,
    /// Largest ray-origin norm (rounding bound).
    r_origin: f32,
    /// Largest |tangent| of pixel-centre rays in u and v (pinhole), for the near-plane test.
    tan_u: f32,
    tan_v: f32,
}

/// Inclusive pixel index ranges.
type Rect = (i32, i32, i32, i32);

/// Whether a rounding margin (pixels) bounds the candidates; past it a triangle takes the grid.
fn bounded(m: f32) -> bool {
    m.is_finite() && m < 1e6
}

/// Candidate pixels of one triangle: its rect, and for a pinhole view of a triangle wholly in
/// front of the near plane, the projected triangle that narrows each row of the rect.
pub(crate) struct Cover {
    rect: Rect,
    tri: Option<Projected>,
}

/// A triangle projected into a pinhole grid, for [`Cover::row`].
#[derive(Clone, Copy)]
struct Projected {
    /// Vertices, pixel units as [`Grid::rect`] counts them.
    p: [(f32, f32); 3],
    /// The rounding margin of the triangle's rect, pixels.
    m: f32,
    /// Slack for the span arithmetic's own rounding, pixels.
    slack: f32,
}

impl Cover {
    /// Candidate columns of row `b` (inclusive), `None` when the row has none: the centres
    /// within the margin of the projected triangle in both axes, i.e. the rect's test applied
    /// to the triangle's slice through the row. Pixels outside it lie outside the rect's own
    /// bound for that slice, so the row span keeps every pixel the rect would have hit.
    fn row(&self, b: i32) -> Option<(i32, i32)> {
        let (a_lo, a_hi) = (self.rect.0, self.rect.1);
        let Some(Projected { p, m, slack }) = self.tri else { return Some((a_lo, a_hi)) };
        let g = m + slack;
        let yc = b as f32 + 0.5;
        let (y0, y1) = (yc - g, yc + g);
        let (mut xl, mut xh) = (f32::INFINITY, f32::NEG_INFINITY);
        for i in 0..3 {
            let (u, v) = (p[i], p[(i + 1) % 3]);
            if u.1 >= y0 && u.1 <= y1 {
                (xl, xh) = (xl.min(u.0), xh.max(u.0));
            }
            for y in [y0, y1] {
                if (u.1 < y) != (v.1 < y) {
                    let t = ((y - u.1) / (v.1 - u.1)).clamp(0.0, 1.0);
                    let x = (u.0 + t * (v.0 - u.0)).clamp(u.0.min(v.0), u.0.max(v.0));
                    (xl, xh) = (xl.min(x), xh.max(x));
                }
            }
        }
        if xl.is_nan() || xh.is_nan() {
            return Some((a_lo, a_hi));
        }
        if xl > xh {
            return None;
        }
        let lo = (xl - 0.5 - g).max(a_lo as f32 - 1.0).ceil() as i32;
        let hi = (xh - 0.5 + g).min(a_hi as f32 + 1.0).floor() as i32;
        let r = (lo.max(a_lo), hi.min(a_hi));
        (r.0 <= r.1).then_some(r)
    }
}

impl Grid {
    /// Pixels `a0..=a1 × b0..=b1` with `ray(a, b)` through each centre. `proj` must agree with
    /// the rays up to rounding.
    pub fn new(a: (i32, i32), b: (i32, i32), proj: Proj, ray: impl Fn(i32, i32) -> Ray) -> Self {
        let w = (a.1 - a.0 + 1).max(0) as usize;
        let h = (b.1 - b.0 + 1).max(0) as usize;
        let mut rays = Vec::with_capacity(w * h);
        let mut r_origin = 0.0f32;
        for bb in b.0..=b.1 {
            for aa in a.0..=a.1 {
                let r = ray(aa, bb);
                r_origin = r_origin.max(r.origin.length());
                rays.push(r);
            }
        }
        let (tan_u, tan_v) = Self::tangents(a, b, proj);
        Self { a0: a.0, b0: b.0, w, h, rays, proj, r_origin, tan_u, tan_v }
    }

    /// A pinhole grid `0..w × 0..h` whose rays (all from `proj`'s eye) its user computes itself:
    /// no ray is stored ([`FirstHit`] builds them per pixel from [`PinholeRays`]).
    pub fn pinhole_without_rays(w: u32, h: u32, proj: Proj) -> Self {
        let (a, b) = ((0, w as i32 - 1), (0, h as i32 - 1));
        let r_origin = match proj {
            Proj::Pinhole { eye, .. } | Proj::Persp { eye, .. } => eye.length(),
            Proj::Ortho { .. } => 0.0,
        };
        let (tan_u, tan_v) = Self::tangents(a, b, proj);
        Self { a0: 0, b0: 0, w: w as usize, h: h as usize, rays: Vec::new(), proj, r_origin, tan_u, tan_v }
    }

    /// Largest |tangent| of the pixel-centre rays in u and v (pinhole), plus one pixel.
    fn tangents(a: (i32, i32), b: (i32, i32), proj: Proj) -> (f32, f32) {
        match proj {
            Proj::Persp { pitch, .. } => {
                let t = |lo: i32, hi: i32| ((lo as f32 + 0.5).abs().max((hi as f32 + 0.5).abs()) + 1.0) * pitch;
                (t(a.0, a.1), t(b.0, b.1))
            }
            Proj::Pinhole { fx, fy, cx, cy, .. } => {
                let t = |lo: i32, hi: i32, c: f32, f: f32| ((lo as f32 - c).abs().max((hi as f32 - c).abs()) + 1.0) / f;
                (t(a.0, a.1, cx, fx), t(b.0, b.1, cy, fy))
            }
            Proj::Ortho { .. } => (0.0, 0.0),
        }
    }

    /// Number of pixels.
    pub fn len(&self) -> usize {
        self.w * self.h
    }

    /// Pixel indices `(a, b)` of row-major index `px`.
    pub fn pixel(&self, px: usize) -> (i32, i32) {
        (self.a0 + (px % self.w) as i32, self.b0 + (px / self.w) as i32)
    }

    fn full(&self) -> Rect {
        (self.a0, self.a0 + self.w as i32 - 1, self.b0, self.b0 + self.h as i32 - 1)
    }

    /// Pixel rect of the centres in `[lo, hi]` (pixel units) grown by `m`, clipped to the grid.
    fn rect(&self, lo: (f32, f32), hi: (f32, f32), m: f32) -> Option<Rect> {
        if !bounded(m) {
            return Some(self.full());
        }
        let (fa0, fa1) = (self.a0 as f32 - 1.0, (self.a0 + self.w as i32) as f32 + 1.0);
        let (fb0, fb1) = (self.b0 as f32 - 1.0, (self.b0 + self.h as i32) as f32 + 1.0);
        let a_lo = (lo.0 - 0.5 - m).max(fa0).ceil() as i32;
        let a_hi = (hi.0 - 0.5 + m).min(fa1).floor() as i32;
        let b_lo = (lo.1 - 0.5 - m).max(fb0).ceil() as i32;
        let b_hi = (hi.1 - 0.5 + m).min(fb1).floor() as i32;
        let (ga1, gb1) = (self.a0 + self.w as i32 - 1, self.b0 + self.h as i32 - 1);
        let r = (a_lo.max(self.a0), a_hi.min(ga1), b_lo.max(self.b0), b_hi.min(gb1));
        (r.0 <= r.1 && r.2 <= r.3).then_some(r)
    }

    /// Candidate pixels of `t`: every pixel whose centre ray parry's test could find hitting it.
    ///
    /// Margin: parry's `v`, `w`, `v + w` carry rounding of at most ~8 ε (|origin| + |vertex|) L
    /// (L the longest edge), against the projected double area `d = |n · dir|`; that is a
    /// barycentric slack β = 16 ε (|o| + |p|) L / d_min, which grows the accepted region by at
    /// most 3 β L. Seen nearly edge-on, d_min → 0 and the margin takes the whole grid.
    fn coverage(&self, t: &Tri) -> Option<Rect> {
        self.cover(t).map(|c| c.rect)
    }

    /// [`Self::coverage`] with the projected triangle for row spans where there is one.
    fn cover(&self, t: &Tri) -> Option<Cover> {
        let rr = self.r_origin + t.r;
        match self.proj {
            Proj::Ortho { u, v, off_u, off_v, inv_s } => {
                let x = |p: Vec3| (p.dot(u) - off_u) * inv_s;
                let y = |p: Vec3| (p.dot(v) - off_v) * inv_s;
                let (xa, xb, xc, ya, yb, yc) = (x(t.a), x(t.b), x(t.c), y(t.a), y(t.b), y(t.c));
                let d = u.cross(v);
                let dmin = t.n.dot(d).abs() - 8.0 * EPS * t.l * t.l;
                let beta = 16.0 * EPS * rr * t.l / dmin;
                let m =
                    if dmin > 0.0 { BASE_MARGIN + (8.0 * EPS * rr + 3.0 * beta * t.l) * inv_s } else { f32::INFINITY };
                let rect =
                    self.rect((xa.min(xb).min(xc), ya.min(yb).min(yc)), (xa.max(xb).max(xc), ya.max(yb).max(yc)), m);
                rect.map(|rect| Cover { rect, tri: None })
            }
            Proj::Persp { eye, u, v, d, pitch } => {
                let cam = |p: Vec3| {
                    let r = p - eye;
                    Vec3::new(r.dot(u), r.dot(v), -r.dot(d))
                };
                let q = [cam(t.a), cam(t.b), cam(t.c)];
                let project = |p: Vec3| {
                    let s = 1.0 / (p.z * pitch);
                    (p.x * s, p.y * s)
                };
                self.pinhole_rect(t, eye, &q, rr, pitch, project).map(|(rect, _)| Cover { rect, tri: None })
            }
            Proj::Pinhole { eye, rx, ry, rz, fx, fy, cx, cy } => {
                let cam = |p: Vec3| {
                    let r = p - eye;
                    Vec3::new(r.dot(rx), r.dot(ry), r.dot(rz))
                };
                let q = [cam(t.a), cam(t.b), cam(t.c)];
                // Pixel units with pixel `a`'s centre at `a + ½`, as [`Self::rect`] counts them.
                let (ox, oy) = (cx + 0.5, cy + 0.5);
                let project = |p: Vec3| {
                    let s = 1.0 / p.z;
                    (fx * (p.x * s) + ox, fy * (p.y * s) + oy)
                };
                self.pinhole_rect(t, eye, &q, rr, 1.0 / fx.max(fy), project).map(|(rect, tri)| Cover { rect, tri })
            }
        }
    }

    /// Candidate pixels of triangle `t` seen by a pinhole at `eye`: `q` its vertices in camera
    /// coordinates (z along the view), `rr` the rounding bound of [`Self::coverage`], `pitch`
    /// the tangent-plane extent of a pixel (the smallest, for unequal focal lengths), `project` camera
    /// coordinates (z ≥ [`NEAR`]) to pixel units. With the rect, where the whole triangle is in
    /// front of the near plane with a finite margin: its projected vertices, the margin and the
    /// slack for [`Cover::row`].
    fn pinhole_rect(
        &self,
        t: &Tri,
        eye: Vec3,
        q: &[Vec3; 3],
        rr: f32,
        pitch: f32,
        project: impl Fn(Vec3) -> (f32, f32),
    ) -> Option<(Rect, Option<Projected>)> {
        let (zmin, zmax) = (q[0].z.min(q[1].z).min(q[2].z), q[0].z.max(q[1].z).max(q[2].z));
        // Rays run forward (z grows along them): a triangle wholly behind the eye is never hit.
        if zmax < -1e-6 {
            return None;
        }
        let dist = q[0].length().max(q[1].length()).max(q[2].length());
        let dmin = t.n.dot(t.a - eye).abs() / dist - 8.0 * EPS * t.l * t.l;
        let beta = 16.0 * EPS * rr * t.l / dmin;
        let zn = zmin.max(NEAR);
        let m = if dmin > 0.0 {
            BASE_MARGIN + (16.0 * EPS + (8.0 * EPS * rr + 3.0 * beta * t.l) / zn) / pitch
        } else {
            f32::INFINITY
        };
        let mut lo = (f32::INFINITY, f32::INFINITY);
        let mut hi = (f32::NEG_INFINITY, f32::NEG_INFINITY);
        let mut add = |(x, y): (f32, f32)| {
            lo = (lo.0.min(x), lo.1.min(y));
            hi = (hi.0.max(x), hi.1.max(y));
        };
        if zmin >= NEAR {
            let p = q.map(&project);
            p.iter().for_each(|v| add(*v));
            if bounded(m) {
                let size = p.iter().fold(0.0f32, |s, v| s.max(v.0.abs()).max(v.1.abs()));
                // The span arithmetic's own rounding: a few ulp of the largest coordinate,
                // bounded far above by this slack.
                let slack = 1e-2 + 1e-5 * size;
                return self.rect(lo, hi, m).map(|r| (r, Some(Projected { p, m, slack })));
            }
        } else {
            // Near-plane clip: the part in front of NEAR projects normally.
            let (front, nf) = clip(q, NEAR, true);
            front[..nf].iter().for_each(|p| add(project(*p)));
            // The sliver at z < NEAR is visible only inside the view cone there,
            // |x| ≤ tan_u z ≤ tan_u NEAR: if it reaches that box, test every pixel.
            let (back, nb) = clip(q, NEAR, false);
            let (mut xl, mut xh, mut yl, mut yh) = (f32::INFINITY, f32::NEG_INFINITY, f32::INFINITY, f32::NEG_INFINITY);
            for p in &back[..nb] {
                (xl, xh, yl, yh) = (xl.min(p.x), xh.max(p.x), yl.min(p.y), yh.max(p.y));
            }
            let (bx, by) = (self.tan_u * NEAR + 1e-6, self.tan_v * NEAR + 1e-6);
            if nb > 0 && xl <= bx && xh >= -bx && yl <= by && yh >= -by {
                return Some((self.full(), None));
            }
            if nf == 0 {
                return None;
            }
        }
        self.rect(lo, hi, m).map(|r| (r, None))
    }
}

impl Grid {
    /// Sets `hit[px]` (row-major, one flag per pixel) for every pixel whose centre ray hits one
    /// of `mesh`'s triangles, at any depth; pixels already set are not tested again. For
    /// coverage questions (which pixels does a set of organs cover), where no depth is needed.
    pub(crate) fn mark_hits(&self, mesh: &RasterMesh, hit: &mut [bool]) {
        for t in &mesh.tris {
            let Some((a_lo, a_hi, b_lo, b_hi)) = self.coverage(t) else { continue };
            for b in b_lo..=b_hi {
                let row = (b - self.b0) as usize * self.w;
                for a in a_lo..=a_hi {
                    let px = row + (a - self.a0) as usize;
                    if !hit[px] && t.toi(&self.rays[px]).is_some() {
                        hit[px] = true;
                    }
                }
            }
        }
    }
}

/// Sutherland–Hodgman clip of triangle `q` to `z ≥ zn` (`keep_front`) or `z ≤ zn`.
fn clip(q: &[Vec3; 3], zn: f32, keep_front: bool) -> ([Vec3; 4], usize) {
    let inside = |p: Vec3| if keep_front { p.z >= zn } else { p.z <= zn };
    let mut out = [Vec3::ZERO; 4];
    let mut n = 0;
    for i in 0..3 {
        let (p, r) = (q[i], q[(i + 1) % 3]);
        if inside(p) {
            out[n] = p;
            n += 1;
        }
        if inside(p) != inside(r) {
            let s = (zn - p.z) / (r.z - p.z);
            let mut x = p + (r - p) * s;
            x.z = zn;
            out[n] = x;
            n += 1;
        }
    }
    (out, n)
}

/// Conservative chunk culling for one view (margins far above rounding).
#[derive(Clone, Copy, Debug)]
pub(crate) enum Cull {
    /// Keep every chunk.
    None,
    /// Orthographic: keep chunks whose sphere meets the slab of pixel centres `[u0, u1] ×
    /// [v0, v1]` and reaches beyond depth `min_depth` along `d`.
    Ortho { u: Vec3, v: Vec3, d: Vec3, u0: f32, u1: f32, v0: f32, v1: f32, min_depth: f32 },
    /// Pinhole: keep chunks whose sphere meets the cone of half-angle `half` around −d from
    /// `eye` between camera depths 0 and `max_z`.
    Persp { eye: Vec3, d: Vec3, half: f32, max_z: f32 },
}

impl Cull {
    /// Whether a sphere (centre `c`, radius `r`) may reach a pixel ray of the view.
    #[inline]
    pub(crate) fn keep(&self, c: Vec3, r: f32) -> bool {
        match *self {
            Cull::None => true,
            Cull::Ortho { u, v, d, u0, u1, v0, v1, min_depth } => {
                let (cu, cv, cd) = (c.dot(u), c.dot(v), c.dot(d));
                !(cd + r < min_depth || cu + r < u0 || cu - r > u1 || cv + r < v0 || cv - r > v1)
            }
            Cull::Persp { eye, d, half, max_z } => {
                let rel = c - eye;
                let z = -rel.dot(d);
                if z + r < 0.0 || z - r > max_z {
                    return false;
                }
                let dist = rel.length();
                if dist <= r {
                    return true;
                }
                let ang = (z / dist).clamp(-1.0, 1.0).acos();
                ang <= half + (r / dist).asin()
            }
        }
    }
}

/// The depth peeler of one grid: a per-pixel limit (the fruit's first hit), per-organ nearest
/// hits in front of it, and the collected `(pixel, hit)` list.
pub(crate) struct Peeler {
    pub grid: Grid,
    /// Per pixel: hits must be strictly nearer than this (`f32::MAX` before the fruit pass;
    /// −∞ where the fruit is not hit, so nothing is kept there).
    limit: Vec<f32>,
    best: Vec<f32>,
    /// The triangle (index in the current mesh) that gave `best`.
    best_tri: Vec<u32>,
    touched: Vec<u32>,
    hits: Vec<(u32, PixelHit)>,
    scratch: Vec<PixelHit>,
    /// Pixel answers handed to the reference (near a BVH box face), and all pixel answers.
    pub deferred: usize,
    pub answers: usize,
}

impl Peeler {
    pub fn new(grid: Grid) -> Self {
        let n = grid.len();
        Self {
            grid,
            limit: vec![f32::MAX; n],
            best: vec![f32::MAX; n],
            best_tri: vec![0; n],
            touched: Vec::new(),
            hits: Vec::new(),
            scratch: Vec::new(),
            deferred: 0,
            answers: 0,
        }
    }

    /// Rasterises `mesh`'s kept chunks into `best` (initially `limit`): per pixel the smallest
    /// time of impact strictly below the current one; records updated pixels in `touched`.
    fn raster(&mut self, mesh: &RasterMesh, cull: &Cull) {
        let w = self.grid.w;
        for ch in &mesh.chunks {
            if !cull.keep(ch.centre, ch.radius) {
                continue;
            }
            for (ti, t) in mesh.tris[ch.start as usize..ch.end as usize].iter().enumerate() {
                let ti = ch.start + ti as u32;
                let Some((a_lo, a_hi, b_lo, b_hi)) = self.grid.coverage(t) else { continue };
                for b in b_lo..=b_hi {
                    let row = (b - self.grid.b0) as usize * w;
                    for a in a_lo..=a_hi {
                        let px = row + (a - self.grid.a0) as usize;
                        let cur = self.best[px];
                        // −∞: not a silhouette pixel; nothing can be nearer.
                        if cur == f32::NEG_INFINITY {
                            continue;
                        }
                        if let Some(toi) = t.toi(&self.grid.rays[px])
                            && toi < cur
                        {
                            if cur == self.limit[px] {
                                self.touched.push(px as u32);
                            }
                            self.best[px] = toi;
                            self.best_tri[px] = ti;
                        }
                    }
                }
            }
        }
    }

    /// The fruit's first hit per pixel becomes the limit; pixels it misses get −∞.
    /// `reference`: the fruit's parry mesh, which answers the pixels whose hit lies within
    /// rounding of a BVH box face ([`Tri::near_box_face`]); `None`: the raster answer.
    pub fn fruit_pass(&mut self, mesh: &RasterMesh, reference: Option<&TriMesh>) {
        self.raster(mesh, &Cull::None);
        if let Some(tm) = reference {
            for &px in &self.touched {
                let (px, ray) = (px as usize, &self.grid.rays[px as usize]);
                if mesh.tris[self.best_tri[px] as usize].near_box_face(ray, self.best[px]) {
                    self.best[px] = tm.cast_local_ray(ray, f32::MAX, false).unwrap_or(f32::MAX);
                    self.deferred += 1;
                }
            }
        }
        self.answers += self.touched.len();
        for (l, b) in self.limit.iter_mut().zip(self.best.iter_mut()) {
            *l = if *b < f32::MAX { *b } else { f32::NEG_INFINITY };
            *b = *l;
        }
        self.touched.clear();
    }

    /// Organ `organ`'s nearest hit strictly before the limit, per pixel, added to the hit list.
    /// `sphere`: the ray caster's per-ray bounding-sphere test (centre, radius), applied to the
    /// pixels hit so that the answers are the ray caster's to the bit.
    /// `reference`: as for [`Self::fruit_pass`], the organ's parry mesh.
    pub fn organ_pass(
        &mut self,
        organ: u32,
        mesh: &RasterMesh,
        cull: &Cull,
        sphere: Option<(Vec3, f32)>,
        reference: Option<&TriMesh>,
    ) {
        self.raster(mesh, cull);
        self.answers += self.touched.len();
        for &px in &self.touched {
            let px = px as usize;
            let mut dist = self.best[px];
            let limit = self.limit[px];
            self.best[px] = limit;
            let ray = &self.grid.rays[px];
            if let Some((c, r)) = sphere {
                let w = c - ray.origin;
                let tp = w.dot(ray.dir);
                if tp + r < 0.0 || tp - r > limit || w.length_squared() - tp * tp > r * r {
                    continue;
                }
            }
            if let Some(tm) = reference
                && mesh.tris[self.best_tri[px] as usize].near_box_face(ray, dist)
            {
                self.deferred += 1;
                match tm.cast_local_ray(ray, limit, false) {
                    Some(t) if t < limit => dist = t,
                    _ => continue,
                }
            }
            self.hits.push((px as u32, PixelHit { dist, organ }));
        }
        self.touched.clear();
    }

    /// Calls `f((a, b), hits)` for every pixel the fruit hits (every pixel without a fruit
    /// pass), row-major, with that pixel's organ hits in organ order.
    pub fn for_each_pixel(&mut self, mut f: impl FnMut((i32, i32), &mut Vec<PixelHit>)) {
        // Counting sort of the hits by pixel (stable: organ order within a pixel).
        let n = self.grid.len();
        let mut start = vec![0u32; n + 1];
        for h in &self.hits {
            start[h.0 as usize + 1] += 1;
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let mut sorted = vec![PixelHit { dist: 0.0, organ: 0 }; self.hits.len()];
        let mut next = start.clone();
        for (px, h) in &self.hits {
            sorted[next[*px as usize] as usize] = *h;
            next[*px as usize] += 1;
        }
        for px in 0..n {
            if self.limit[px] == f32::NEG_INFINITY {
                continue;
            }
            self.scratch.clear();
            self.scratch.extend_from_slice(&sorted[start[px] as usize..start[px + 1] as usize]);
            f(self.grid.pixel(px), &mut self.scratch);
        }
    }
}

/// The pixel-centre rays of a pinhole grid, built per pixel (not stored): origin `eye`,
/// direction `cols[a] + rows[b]` with `cols[a] = rx (a − cx) / fx` and
/// `rows[b] = ry (b − cy) / fy + rz`, i.e. scaled to unit depth along the optical axis `rz`.
pub(crate) struct PinholeRays {
    eye: Vec3,
    cols: Vec<Vec3>,
    rows: Vec<Vec3>,
}

impl PinholeRays {
    /// The rays of a `w × h` image (pixel `a`'s centre at image coordinate `a`).
    #[allow(clippy::too_many_arguments)]
    pub fn new(eye: Vec3, rx: Vec3, ry: Vec3, rz: Vec3, fx: f32, fy: f32, cx: f32, cy: f32, w: u32, h: u32) -> Self {
        let cols = (0..w).map(|a| rx * ((a as f32 - cx) / fx)).collect();
        let rows = (0..h).map(|b| ry * ((b as f32 - cy) / fy) + rz).collect();
        Self { eye, cols, rows }
    }

    /// The ray through pixel centre `(a, b)`.
    #[inline]
    pub fn ray(&self, a: usize, b: usize) -> Ray {
        Ray::new(self.eye, self.cols[a] + self.rows[b])
    }
}

/// A z-buffer of first hits for one pinhole grid (the observation renderer): per pixel the
/// nearest time of impact over every organ passed in, the organ and the triangle that gave it.
/// Each (pixel, triangle) answer is parry's own ray–triangle test, as in [`Peeler`].
pub(crate) struct FirstHit {
    pub grid: Grid,
    rays: PinholeRays,
    /// Optical axis (camera z) for the per-triangle depth bound.
    axis: Vec3,
    /// Per pixel: the nearest time of impact so far (`limit` where nothing was hit).
    pub toi: Vec<f32>,
    /// Per pixel: the organ of that hit (`u32::MAX` for none).
    pub organ: Vec<u32>,
    /// Per pixel: the hit triangle's index in its organ's mesh.
    pub tri: Vec<u32>,
}

impl FirstHit {
    /// An empty buffer over `grid` (from [`Grid::pinhole_without_rays`]) with `rays`; hits must
    /// be strictly nearer than `limit`. `axis`: the unit optical axis.
    pub fn new(grid: Grid, rays: PinholeRays, axis: Vec3, limit: f32) -> Self {
        let n = grid.len();
        Self { grid, rays, axis, toi: vec![limit; n], organ: vec![u32::MAX; n], tri: vec![0; n] }
    }

    /// Rasterises `organ`'s kept chunks: a pixel takes a triangle's hit when it is strictly
    /// nearer than the current one, or equally near with a lower (organ, triangle) pair. Each
    /// pixel so ends with the least (time, organ, triangle) over every hit, whatever order the
    /// organs are passed in; a caller passes the nearest first so that more pixels take the
    /// depth skip of [`Self::draw`].
    pub fn pass(&mut self, organ: u32, mesh: &RasterMesh, cull: &Cull) {
        for ch in &mesh.chunks {
            if !cull.keep(ch.centre, ch.radius) {
                continue;
            }
            for (ti, t) in mesh.tris[ch.start as usize..ch.end as usize].iter().enumerate() {
                if let Some(cover) = self.grid.cover(t) {
                    self.draw(organ, ch.start + ti as u32, t, &cover);
                }
            }
        }
    }

    /// Draws one triangle over its candidate pixels. A pixel whose current hit is nearer than
    /// the triangle's nearest vertex depth (less a margin far above rounding) skips the test:
    /// the ray's time of impact is its hit's depth, so the triangle cannot win there.
    fn draw(&mut self, organ: u32, tri: u32, t: &Tri, cover: &Cover) {
        let w = self.grid.w;
        let eye = self.rays.eye;
        let z = |p: Vec3| (p - eye).dot(self.axis);
        let zmin = z(t.a).min(z(t.b)).min(z(t.c));
        let floor = zmin - 1e-5 * zmin.abs() - 1e-6;
        let (_, _, b_lo, b_hi) = cover.rect;
        for b in b_lo..=b_hi {
            let Some((a_lo, a_hi)) = cover.row(b) else { continue };
            let (bb, row) = ((b - self.grid.b0) as usize, (b - self.grid.b0) as usize * w);
            for a in a_lo..=a_hi {
                let aa = (a - self.grid.a0) as usize;
                let px = row + aa;
                let cur = self.toi[px];
                if cur <= floor {
                    continue;
                }
                if let Some(toi) = t.toi(&self.rays.ray(aa, bb))
                    && (toi < cur
                        || (toi == cur && self.organ[px] != u32::MAX && (organ, tri) < (self.organ[px], self.tri[px])))
                {
                    self.toi[px] = toi;
                    self.organ[px] = organ;
                    self.tri[px] = tri;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d::query::details::local_ray_intersection_with_triangle;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The copied test equals parry's on random rays, including rays through vertices and
    /// along edges (centres exactly on edges).
    #[test]
    fn toi_is_parrys_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut hits = 0;
        for i in 0..200_000 {
            let p = |rng: &mut ChaCha8Rng| {
                Vec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0))
            };
            let (a, b, c) = (p(&mut rng), p(&mut rng), p(&mut rng));
            let o = p(&mut rng) * 3.0;
            let target = match i % 4 {
                0 => a,
                1 => a + (b - a) * 0.5,
                _ => a + (b - a) * rng.random_range(0.0..1.0f32) + (c - a) * rng.random_range(0.0..0.5f32),
            };
            let ray = Ray::new(o, if i % 8 == 0 { target - o } else { (target - o).normalize() });
            let want = local_ray_intersection_with_triangle(a, b, c, &ray).map(|r| r.0.time_of_impact);
            let got = Tri::new(a, b, c).toi(&ray);
            assert_eq!(want.map(f32::to_bits), got.map(f32::to_bits), "case {i}");
            hits += got.is_some() as usize;
        }
        assert!(hits > 100_000, "{hits}");
    }

    /// A square of two triangles in the plane y = 0 with corners on pixel centres, seen along
    /// −y: the raster rule is closed (all 9 × 9 centres, the diagonal's once per pixel); with
    /// parry as the reference for hits near box faces, every pixel equals parry's own cast.
    #[test]
    fn closed_edges_alone_and_parry_with_reference() {
        let s = 0.004f32;
        let c = |a: i32| (a as f32 + 0.5) * s;
        let vs = vec![
            Vec3::new(c(0), 0.0, c(0)),
            Vec3::new(c(8), 0.0, c(0)),
            Vec3::new(c(8), 0.0, c(8)),
            Vec3::new(c(0), 0.0, c(8)),
        ];
        let fs = vec![[0, 1, 2], [0, 2, 3]];
        let rm = RasterMesh::new(&vs, &fs);
        let tm = TriMesh::new(vs.clone(), fs.clone()).unwrap();
        let ray = |a: i32, b: i32| Ray::new(Vec3::new(c(a), 1.0, c(b)), -Vec3::Y);
        let proj = Proj::Ortho { u: Vec3::X, v: Vec3::Z, off_u: 0.0, off_v: 0.0, inv_s: 1.0 / s };
        for reference in [None, Some(&tm)] {
            let mut p = Peeler::new(Grid::new((-2, 10), (-2, 10), proj, ray));
            p.organ_pass(0, &rm, &Cull::None, None, reference);
            let mut hit = Vec::new();
            p.for_each_pixel(|(a, b), h| {
                assert!(h.len() <= 1);
                if let Some(h) = h.first() {
                    assert_eq!(h.dist, 1.0);
                    hit.push((a, b));
                }
            });
            let parry: Vec<(i32, i32)> = (-2..=10)
                .flat_map(|b| (-2..=10).map(move |a| (a, b)))
                .filter(|&(a, b)| tm.cast_local_ray(&ray(a, b), f32::MAX, false).is_some())
                .collect();
            match reference {
                None => assert_eq!(hit, (0..=8).flat_map(|b| (0..=8).map(move |a| (a, b))).collect::<Vec<_>>()),
                Some(_) => {
                    assert_eq!(hit, parry);
                    assert!(p.deferred > 0 && parry.len() < 81, "{} {}", p.deferred, parry.len());
                }
            }
        }
    }

    #[test]
    fn clip_keeps_the_right_side() {
        let q = [Vec3::new(0.0, 0.0, -1.0), Vec3::new(1.0, 0.0, 1.0), Vec3::new(0.0, 1.0, 1.0)];
        let (f, nf) = clip(&q, 0.5, true);
        assert_eq!(nf, 4);
        assert!(f[..nf].iter().all(|p| p.z >= 0.5));
        let (b, nb) = clip(&q, 0.5, false);
        assert_eq!(nb, 3);
        assert!(b[..nb].iter().all(|p| p.z <= 0.5));
        assert_eq!(clip(&q, 2.0, true).1, 0);
    }
}
