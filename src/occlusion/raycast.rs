//! Ray-cast label variants (`ortho_j0`, `ortho_j1`, `persp_j0`, `persp_j1`): the label definitions
//! of docs/design.md#label-definitions with rays against the organ triangle meshes instead of
//! voxels (docs/design.md#ray-cast-variants).
//!
//! * Orthographic: one ray per pixel centre of the z-buffer's pixel grid ([`view_basis`], pixel
//!   size s, anchored at the world origin), travelling along −d from beyond every organ.
//!   The grid spans the pixel centres inside the fruit mesh's projected bounding box.
//! * Perspective: a pinhole at `c + 0.4 m · d` looking at the fruit centroid c. Pixels are square
//!   on the tangent image plane at unit distance with pitch `s / 0.4`, i.e. one pixel spans s at
//!   the fruit centre's distance, so the fruit covers about as many pixels as in the
//!   orthographic views. The grid is centred on the optical axis (pixel corners on the axis,
//!   axes (u, v) of [`view_basis`]`(d)`) and the field of view is the fruit's projected bounding
//!   box plus one pixel on every side: it covers the whole fruit, and pixels beyond it could not
//!   be silhouette pixels anyway. Occluders must lie between the camera and the fruit.
//! * `_j1`: d is tilted by 5° ([`jittered_direction`]) before either camera is built.
//!
//! A pixel is a silhouette pixel when its ray hits the fruit mesh; its occluders are the organs
//! whose first hit along the ray comes strictly before the fruit's first hit, ordered by that
//! first hit, so each organ counts once per pixel. Every organ's mesh is cast separately with
//! the fruit's hit as the limit (parry's per-mesh BVH); a bounding-sphere test per organ and
//! view culls most of them first. Triangles are two-sided.

use super::frame::K;
use super::labels::{
    DirectionTally, FruitSetup, LabelParams, LabelSetup, LabelVariant, PixelHit, SceneLabels, fruit_labels,
};
use super::raster::{Cull, Grid, Peeler, Proj, RasterMesh};
use super::view::{jittered_direction, view_basis};
use crate::plant::Scene;
use anyhow::{Result, bail};
use parry3d::math::Vec3;
use parry3d::query::{Ray, RayCast};
use parry3d::shape::TriMesh;
use rayon::prelude::*;

/// Distance of the perspective camera from the fruit centroid, metres.
pub const CAMERA_DISTANCE: f32 = 0.4;

/// One organ's mesh with its bounding sphere.
struct MeshOrgan {
    mesh: Option<TriMesh>,
    centre: Vec3,
    radius: f32,
    /// Mesh vertices (for projected bounds of fruits).
    vertices: Vec<Vec3>,
    /// The same triangles for the rasteriser.
    raster: RasterMesh,
}

/// A scene's organ meshes prepared for ray casting (one parry [`TriMesh`] with its BVH per
/// organ), built once for all fruit-directions.
pub struct MeshScene {
    organs: Vec<MeshOrgan>,
}

impl MeshScene {
    /// Builds the per-organ meshes. Fails on a mesh parry rejects (bad indices); an organ
    /// without faces is kept and never hit.
    pub fn new(scene: &Scene) -> Result<Self> {
        let organs: Result<Vec<MeshOrgan>> = scene
            .organs
            .par_iter()
            .map(|o| {
                let m = &o.mesh;
                let nv = m.vertices.len() as u32;
                if m.faces.iter().any(|f| f.iter().any(|i| *i >= nv)) {
                    bail!("organ {}: a face indexes past its {nv} vertices", o.id);
                }
                if m.vertices.iter().any(|v| !v.is_finite()) {
                    bail!("organ {}: non-finite vertex", o.id);
                }
                let (lo, hi) = m.bounds();
                let centre = if m.vertices.is_empty() { Vec3::ZERO } else { (lo + hi) * 0.5 };
                let radius = m.vertices.iter().map(|v| (*v - centre).length()).fold(0.0f32, f32::max);
                let mesh = if m.faces.is_empty() {
                    None
                } else {
                    match TriMesh::new(m.vertices.clone(), m.faces.clone()) {
                        Ok(t) => Some(t),
                        Err(e) => bail!("organ {}: invalid mesh: {e}", o.id),
                    }
                };
                let raster = RasterMesh::new(&m.vertices, &m.faces);
                Ok(MeshOrgan { mesh, centre, radius, vertices: m.vertices.clone(), raster })
            })
            .collect();
        Ok(Self { organs: organs? })
    }

    /// Number of organs.
    pub fn len(&self) -> usize {
        self.organs.len()
    }

    /// Whether the scene has no organs.
    pub fn is_empty(&self) -> bool {
        self.organs.is_empty()
    }

    /// Nearest hit of organ `organ` along `ray` within `max_t` (for benchmarks and tools).
    pub fn cast(&self, organ: u32, ray: &Ray, max_t: f32) -> Option<f32> {
        self.organs.get(organ as usize)?.mesh.as_ref()?.cast_local_ray(ray, max_t, false)
    }
}

/// A view of one fruit: which rays to cast.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Camera {
    /// Parallel rays along −d; pixel centres at ((a+½)s, (b+½)s) in (u, v); origins at depth `far`.
    Ortho { d: Vec3, u: Vec3, v: Vec3, s: f32, far: f32 },
    /// Pinhole at `eye` looking along −d; tangent-plane pixel pitch `pitch`.
    Persp { eye: Vec3, d: Vec3, u: Vec3, v: Vec3, pitch: f32 },
}

impl Camera {
    #[inline]
    pub(crate) fn ray(&self, a: i32, b: i32) -> Ray {
        let (fa, fb) = (a as f32 + 0.5, b as f32 + 0.5);
        match *self {
            Camera::Ortho { d, u, v, s, far } => Ray::new(u * (fa * s) + v * (fb * s) + d * far, -d),
            Camera::Persp { eye, d, u, v, pitch } => {
                Ray::new(eye, (-d + u * (fa * pitch) + v * (fb * pitch)).normalize())
            }
        }
    }

    /// The rasteriser's projection of this camera.
    fn proj(&self) -> Proj {
        match *self {
            Camera::Ortho { u, v, s, .. } => Proj::Ortho { u, v, off_u: 0.0, off_v: 0.0, inv_s: 1.0 / s },
            Camera::Persp { eye, d, u, v, pitch } => Proj::Persp { eye, u, v, d, pitch },
        }
    }
}

/// Which engine answers the pixel-centre rays of the ray-cast variants. Both give the same
/// labels (tests compare them pixel by pixel); parry is the reference.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Engine {
    /// Triangle rasteriser with depth peeling ([`super::raster`]); the default.
    #[default]
    Raster,
    /// One parry BVH ray cast per pixel and organ.
    Parry,
}

/// Pixel index range whose centres (index + ½) lie in `[lo, hi]` (pixel units).
fn centre_range(lo: f32, hi: f32) -> (i32, i32) {
    ((lo - 0.5).ceil() as i32, (hi - 0.5).floor() as i32)
}

/// One fruit-direction's view: camera, pixel rect, the organs that may occlude, and the
/// rasteriser's chunk culling (the same bounds, widened well past rounding).
struct View {
    camera: Camera,
    a: (i32, i32),
    b: (i32, i32),
    /// Culled organs (not the fruit) whose bounding sphere can reach a ray in front of the fruit.
    near: Vec<u32>,
    cull: Cull,
}

/// The view of `fruit` (frame origin `c`) along `d`; `None` when the fruit has no mesh.
fn view(ms: &MeshScene, fruit: u32, c: Vec3, d: Vec3, perspective: bool, s: f32) -> Result<Option<View>> {
    let fo = &ms.organs[fruit as usize];
    if fo.mesh.is_none() {
        return Ok(None);
    }
    let (u, v) = view_basis(d);
    let mut near: Vec<u32> = Vec::new();
    if !perspective {
        let inv = 1.0 / s;
        let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        for w in &fo.vertices {
            let p = Vec3::new(w.dot(u) * inv, w.dot(v) * inv, w.dot(d));
            lo = lo.min(p);
            hi = hi.max(p);
        }
        let (ar, br) = (centre_range(lo.x, hi.x), centre_range(lo.y, hi.y));
        let (u0, u1) = ((ar.0 as f32 + 0.5) * s, (ar.1 as f32 + 0.5) * s);
        let (v0, v1) = ((br.0 as f32 + 0.5) * s, (br.1 as f32 + 0.5) * s);
        let mut far = hi.z;
        for (i, o) in ms.organs.iter().enumerate() {
            if i as u32 == fruit || o.mesh.is_none() {
                continue;
            }
            let (cu, cv, cd) = (o.centre.dot(u), o.centre.dot(v), o.centre.dot(d));
            if cd + o.radius <= lo.z
                || cu + o.radius < u0
                || cu - o.radius > u1
                || cv + o.radius < v0
                || cv - o.radius > v1
            {
                continue;
            }
            far = far.max(cd + o.radius);
            near.push(i as u32);
        }
        let cull = Cull::Ortho { u, v, d, u0: u0 - s, u1: u1 + s, v0: v0 - s, v1: v1 + s, min_depth: lo.z - s };
        Ok(Some(View { camera: Camera::Ortho { d, u, v, s, far: far + s }, a: ar, b: br, near, cull }))
    } else {
        let eye = c + d * CAMERA_DISTANCE;
        let pitch = s / CAMERA_DISTANCE;
        let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        for w in &fo.vertices {
            let rel = *w - eye;
            let z = -rel.dot(d);
            if z <= 1e-4 {
                bail!("fruit {} reaches within 0.1 mm of its perspective camera", fruit);
            }
            let p = Vec3::new(rel.dot(u) / (z * pitch), rel.dot(v) / (z * pitch), z);
            lo = lo.min(p);
            hi = hi.max(p);
        }
        let (ar, br) = (centre_range(lo.x - 1.0, hi.x + 1.0), centre_range(lo.y - 1.0, hi.y + 1.0));
        // Half-angle of the cone around the optical axis that holds every pixel ray.
        let corner = |a: i32| (a as f32 + 0.5).abs() * pitch;
        let tx = corner(ar.0).max(corner(ar.1));
        let ty = corner(br.0).max(corner(br.1));
        let half = (tx * tx + ty * ty).sqrt().atan();
        for (i, o) in ms.organs.iter().enumerate() {
            if i as u32 == fruit || o.mesh.is_none() {
                continue;
            }
            let rel = o.centre - eye;
            let dist = rel.length();
            let z = -rel.dot(d);
            if z + o.radius <= 0.0 || z - o.radius >= hi.z {
                continue;
            }
            if dist > o.radius {
                let ang = (z / dist).clamp(-1.0, 1.0).acos();
                if ang > half + (o.radius / dist).asin() {
                    continue;
                }
            }
            near.push(i as u32);
        }
        let cull = Cull::Persp { eye, d, half: half + 1e-3, max_z: hi.z + s };
        Ok(Some(View { camera: Camera::Persp { eye, d, u, v, pitch }, a: ar, b: br, near, cull }))
    }
}

/// Calls `f(a, b, hits)` for every silhouette pixel of the view, row-major, with the organs
/// in front of the fruit (each once, unordered), answered by `engine`.
fn view_pixels(
    ms: &MeshScene,
    fruit: u32,
    view: &View,
    engine: Engine,
    mut f: impl FnMut(i32, i32, &mut Vec<PixelHit>),
) {
    let fo = &ms.organs[fruit as usize];
    let Some(fmesh) = fo.mesh.as_ref() else { return };
    match engine {
        Engine::Parry => {
            let mut hits: Vec<PixelHit> = Vec::new();
            for b in view.b.0..=view.b.1 {
                for a in view.a.0..=view.a.1 {
                    let ray = view.camera.ray(a, b);
                    let Some(tf) = fmesh.cast_local_ray(&ray, f32::MAX, false) else { continue };
                    hits.clear();
                    for &i in &view.near {
                        let o = &ms.organs[i as usize];
                        let w = o.centre - ray.origin;
                        let tp = w.dot(ray.dir);
                        if tp + o.radius < 0.0
                            || tp - o.radius > tf
                            || w.length_squared() - tp * tp > o.radius * o.radius
                        {
                            continue;
                        }
                        if let Some(mesh) = o.mesh.as_ref()
                            && let Some(t) = mesh.cast_local_ray(&ray, tf, false)
                            && t < tf
                        {
                            hits.push(PixelHit { dist: t, organ: i });
                        }
                    }
                    f(a, b, &mut hits);
                }
            }
        }
        Engine::Raster => {
            let cam = view.camera;
            let grid = Grid::new(view.a, view.b, cam.proj(), |a, b| cam.ray(a, b));
            let mut peel = Peeler::new(grid);
            peel.fruit_pass(&fo.raster, Some(fmesh));
            for &i in &view.near {
                let o = &ms.organs[i as usize];
                peel.organ_pass(i, &o.raster, &view.cull, Some((o.centre, o.radius)), o.mesh.as_ref());
            }
            peel.for_each_pixel(|(a, b), hits| f(a, b, hits));
        }
    }
}

/// Labels one fruit-direction.
fn label_direction(
    ms: &MeshScene,
    setup: &LabelSetup,
    fruit: &FruitSetup,
    d: Vec3,
    perspective: bool,
    s: f32,
    engine: Engine,
) -> Result<DirectionTally> {
    let mut tally = DirectionTally::new(fruit.candidates.len());
    let c = Vec3::from_array(fruit.frame.origin);
    let Some(view) = view(ms, fruit.id, c, d, perspective, s)? else { return Ok(tally) };
    view_pixels(ms, fruit.id, &view, engine, |_, _, hits| tally.add_pixel(hits, &setup.classes, &fruit.candidate_of));
    Ok(tally)
}

/// View direction of fruit `f`'s direction `k` for `variant` (jittered for `_j1`).
fn variant_direction(scene: &Scene, f: &FruitSetup, k: usize, variant: LabelVariant) -> Vec3 {
    let d = f.frame.direction(k);
    if variant.jittered() { jittered_direction(d, scene.seed, f.id, k) } else { d }
}

/// Every silhouette pixel `(a, b)` of every fruit-direction `(fruit, k)` of a ray-cast
/// `variant`, with its occluders sorted nearest first (ties by organ id), from `engine`: the
/// per-pixel answers the labels are counted from (for comparing engines).
#[cfg(test)]
#[allow(clippy::type_complexity)]
pub(crate) fn variant_pixels(
    scene: &Scene,
    ms: &MeshScene,
    variant: LabelVariant,
    params: &LabelParams,
    engine: Engine,
) -> Result<Vec<((u32, usize), Vec<((i32, i32), Vec<PixelHit>)>)>> {
    if variant == LabelVariant::Zbuf {
        bail!("`zbuf` is the voxel labeller, not a ray-cast variant");
    }
    if variant == LabelVariant::Push {
        bail!("`push` labels are simulated (sgdor label DIR --variant push), not ray-cast");
    }
    let setup = LabelSetup::new(scene, params)?;
    let perspective = matches!(variant, LabelVariant::PerspJ0 | LabelVariant::PerspJ1);
    (0..setup.fruits.len() * K)
        .into_par_iter()
        .map(|idx| {
            let (f, k) = (&setup.fruits[idx / K], idx % K);
            let d = variant_direction(scene, f, k, variant);
            let mut out = Vec::new();
            if let Some(view) = view(ms, f.id, Vec3::from_array(f.frame.origin), d, perspective, params.voxel_size)? {
                view_pixels(ms, f.id, &view, engine, |a, b, hits| {
                    hits.sort_unstable_by(|x, y| x.dist.total_cmp(&y.dist).then(x.organ.cmp(&y.organ)));
                    out.push(((a, b), hits.clone()));
                });
            }
            Ok(((f.id, k), out))
        })
        .collect()
}

/// Ray-cast labels of every fruit of `scene` for a ray-cast `variant` (not `zbuf`).
/// `params.voxel_size` is the pixel size. Fruits × directions run in parallel; the result does
/// not depend on the thread count.
/// Answered by the default engine, the rasteriser ([`Engine::Raster`]).
pub fn label_raycast(scene: &Scene, variant: LabelVariant, params: &LabelParams) -> Result<SceneLabels> {
    label_raycast_with(scene, variant, params, Engine::default())
}

/// As [`label_raycast`], with the engine chosen.
pub fn label_raycast_with(
    scene: &Scene,
    variant: LabelVariant,
    params: &LabelParams,
    engine: Engine,
) -> Result<SceneLabels> {
    let ms = MeshScene::new(scene)?;
    label_raycast_meshes_with(scene, &ms, variant, params, engine)
}

/// As [`label_raycast`], with prepared meshes.
pub fn label_raycast_meshes(
    scene: &Scene,
    ms: &MeshScene,
    variant: LabelVariant,
    params: &LabelParams,
) -> Result<SceneLabels> {
    label_raycast_meshes_with(scene, ms, variant, params, Engine::default())
}

/// As [`label_raycast_meshes`], with the engine chosen.
pub fn label_raycast_meshes_with(
    scene: &Scene,
    ms: &MeshScene,
    variant: LabelVariant,
    params: &LabelParams,
    engine: Engine,
) -> Result<SceneLabels> {
    if variant == LabelVariant::Zbuf {
        bail!("`zbuf` is the voxel labeller, not a ray-cast variant");
    }
    if variant == LabelVariant::Push {
        bail!("`push` labels are simulated (sgdor label DIR --variant push), not ray-cast");
    }
    if ms.len() != scene.organs.len() {
        bail!("mesh scene has {} organs, scene has {}", ms.len(), scene.organs.len());
    }
    let setup = LabelSetup::new(scene, params)?;
    let perspective = matches!(variant, LabelVariant::PerspJ0 | LabelVariant::PerspJ1);
    let tallies: Result<Vec<DirectionTally>> = (0..setup.fruits.len() * K)
        .into_par_iter()
        .map(|idx| {
            let (f, k) = (&setup.fruits[idx / K], idx % K);
            let d = variant_direction(scene, f, k, variant);
            label_direction(ms, &setup, f, d, perspective, params.voxel_size, engine)
        })
        .collect();
    let tallies = tallies?;
    let fruits = setup.fruits.iter().zip(tallies.chunks(K)).map(|(f, t)| fruit_labels(f, t, params.eps_pot)).collect();
    Ok(SceneLabels { variant, voxel_size: params.voxel_size, eps_pot: params.eps_pot, fruits, push: None })
}
