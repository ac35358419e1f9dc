//! The voxel z-buffer labeller (variant `zbuf`, the training labels).
//!
//! For fruit i and direction k the scene's voxels are projected orthographically along −d_k
//! onto the pixel grid of [`view_basis`]`(d_k)`: pixel (a, b) is the square
//! `[a·s, (a+1)·s) × [b·s, (b+1)·s)` in view-plane coordinates `(p·u, p·v)`, anchored at the world
//! origin, so a pixel is the same square for every fruit seen along the same direction.
//!
//! Choices the paper leaves open (recorded in docs/design.md#the-voxel-z-buffer):
//! * Each voxel is splatted once, at its **stored cloud point** ([`SplatAt::StoredPoint`], the
//!   default): the point is the mean of the surface samples in that voxel, so it lies on the
//!   surface, and a voxel's disc then widens the surface's projection by at most s·√3/2. Splatting
//!   at voxel centres ([`SplatAt::VoxelCentre`], kept as an option) widens it by up to twice that,
//!   and measured against orthographic rays it raised the mean |ΔU| from 0.047 to 0.056 on seeds
//!   1–3. Points of one organ that share a voxel are merged to their mean.
//! * A disc covers the pixels whose **centre** lies in it (closed disc).
//! * Depth is `p · d` (larger = nearer the viewer). An organ occludes a pixel when one of its
//!   splats covering it is nearer than the fruit's nearest splat there by more than
//!   [`DEPTH_TOLERANCE`]·s: strictly nearer, the tolerance only absorbing float noise, so a tie
//!   (e.g. identical positions in the voxel-centre mode) never counts. The fruit never occludes
//!   itself: its own nearest splat defines the pixel's depth.
//! * Every leaf of the scene counts for union, exclusivity and the mass layers; only candidate
//!   leaves get per-leaf rows. Other organs (stems, peduncles, fruits) count for `union_all`
//!   only and take no mass layer.
//! * Leaf petioles (shoot points) are part of their leaf and occlude like the blade.

use super::frame::K;
use super::labels::{
    DirectionTally, FruitSetup, LabelParams, LabelSetup, LabelVariant, PixelHit, SceneLabels, fruit_labels, sort_hits,
};
use super::view::view_basis;
use crate::cloud::PointCloud;
use crate::cloud::sample::voxel_key;
use crate::plant::Scene;
use anyhow::{Result, bail};
use parry3d::math::Vec3;
use rayon::prelude::*;
use std::ops::Range;

/// Splat disc radius in pixels (= voxel edges): half the voxel's space diagonal.
pub const SPLAT_RADIUS: f32 = 0.866_025_4;
/// Depth margin, in voxel edges, by which an occluder must be nearer than the fruit.
pub const DEPTH_TOLERANCE: f32 = 1e-4;
/// Edge of the culling cells, in voxels.
const CELL_BITS: i32 = 3;

/// A voxel key as one integer ordered as `(cell, key)` is (cell = key >> [`CELL_BITS`] per
/// component): the cells' components in 18 bits each, then the key's low bits within the cell
/// (which order keys of one cell as the keys do); `None` for a component outside ±2²⁰.
fn pack_cell_key(k: [i32; 3]) -> Option<u64> {
    const _: () = assert!(CELL_BITS == 3, "the packing below lays out 3 low bits per component");
    const HALF: i32 = 1 << 20;
    if !k.iter().all(|&c| (-HALF..HALF).contains(&c)) {
        return None;
    }
    let cell = |c: i32| ((c >> CELL_BITS) + (HALF >> CELL_BITS)) as u64;
    let low = |c: i32| (c & ((1 << CELL_BITS) - 1)) as u64;
    Some((cell(k[0]) << 45) | (cell(k[1]) << 27) | (cell(k[2]) << 9) | (low(k[0]) << 6) | (low(k[1]) << 3) | low(k[2]))
}

/// Where each voxel's splat disc is centred.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SplatAt {
    /// At the stored cloud point (the mean of the surface samples in the voxel, so on the
    /// surface): coverage is the surface's projection dilated by at most one splat radius.
    #[default]
    StoredPoint,
    /// At the voxel centre `(floor(p/s) + ½)·s`: dilates a further ≤ s·√3/2.
    VoxelCentre,
}

/// A spatially compact group of one organ's voxels, culled as a whole.
#[derive(Clone, Debug)]
struct Chunk {
    organ: u32,
    centre: Vec3,
    /// Largest distance from `centre` to a voxel centre of the chunk.
    radius: f32,
    range: Range<u32>,
}

/// A scene's voxels, prepared once for all fruit-directions: voxel centres grouped by organ and
/// by 8³-voxel cells, each cell with a bounding sphere for culling against a fruit's view.
#[derive(Clone, Debug)]
pub struct VoxelScene {
    voxel_size: f32,
    centres: Vec<Vec3>,
    chunks: Vec<Chunk>,
    /// Per organ id, its voxels' index range in `centres`.
    organ_voxels: Vec<Range<u32>>,
}

impl VoxelScene {
    /// Voxelises `cloud` (any number of points per voxel and instance; duplicates collapse) for
    /// the organs of `scene`. Fails if the cloud's arrays disagree in length or name an instance
    /// the scene lacks.
    pub fn new(scene: &Scene, cloud: &PointCloud, voxel_size: f32) -> Result<Self> {
        Self::with_splat(scene, cloud, voxel_size, SplatAt::default())
    }

    /// As [`VoxelScene::new`], splatting at `at`.
    pub fn with_splat(scene: &Scene, cloud: &PointCloud, voxel_size: f32, at: SplatAt) -> Result<Self> {
        if !(voxel_size.is_finite() && voxel_size > 0.0) {
            bail!("voxel size {voxel_size} must be positive");
        }
        if cloud.instance.len() != cloud.points.len() {
            bail!("point cloud has {} points but {} instance ids", cloud.points.len(), cloud.instance.len());
        }
        let n = scene.organs.len();
        let mut keys: Vec<Vec<([i32; 3], Vec3)>> = vec![Vec::new(); n];
        for (p, &inst) in cloud.points.iter().zip(&cloud.instance) {
            let Some(list) = keys.get_mut(inst as usize) else {
                bail!("point cloud names instance {inst}, but the scene has {n} organs");
            };
            if !p.iter().all(|c| c.is_finite()) {
                bail!("point cloud has a non-finite point {p:?} (instance {inst})");
            }
            let q = Vec3::from_array(*p);
            list.push((voxel_key(q, voxel_size), q));
        }
        let mut centres = Vec::new();
        let mut chunks = Vec::new();
        let mut organ_voxels = Vec::with_capacity(n);
        let cell = |k: &[i32; 3]| [k[0] >> CELL_BITS, k[1] >> CELL_BITS, k[2] >> CELL_BITS];
        let mut order: Vec<(u64, u32)> = Vec::new();
        for (organ, mut ks) in keys.into_iter().enumerate() {
            // Stable sort by (cell, voxel): duplicates of a voxel (not made by `sample_scene`)
            // merge in cloud order. Where every key packs ([`pack_cell_key`]), the (packed key,
            // cloud index) pairs are sorted instead, a total order that gives the stable sort's
            // permutation, with cheaper comparisons.
            order.clear();
            let packed = ks.iter().enumerate().map(|(i, (k, _))| pack_cell_key(*k).map(|p| (p, i as u32)));
            if let Some(pairs) = packed.collect::<Option<Vec<_>>>() {
                order = pairs;
                order.sort_unstable();
                ks = order.iter().map(|&(_, i)| ks[i as usize]).collect();
            } else {
                ks.sort_by_key(|(k, _)| (cell(k), *k));
            }
            let start = centres.len() as u32;
            let mut i = 0;
            while i < ks.len() {
                let c = cell(&ks[i].0);
                let first = centres.len();
                let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
                while i < ks.len() && cell(&ks[i].0) == c {
                    // One splat per voxel: the mean of the organ's points in it, or its centre.
                    let k = ks[i].0;
                    let mut j = i;
                    let mut sum = Vec3::ZERO;
                    while j < ks.len() && ks[j].0 == k {
                        sum += ks[j].1;
                        j += 1;
                    }
                    let p = match at {
                        SplatAt::VoxelCentre => {
                            (Vec3::new(k[0] as f32, k[1] as f32, k[2] as f32) + Vec3::splat(0.5)) * voxel_size
                        }
                        SplatAt::StoredPoint => sum / (j - i) as f32,
                    };
                    lo = lo.min(p);
                    hi = hi.max(p);
                    centres.push(p);
                    i = j;
                }
                let centre = (lo + hi) * 0.5;
                let radius = centres[first..].iter().map(|p| (*p - centre).length()).fold(0.0f32, f32::max);
                chunks.push(Chunk { organ: organ as u32, centre, radius, range: first as u32..centres.len() as u32 });
            }
            organ_voxels.push(start..centres.len() as u32);
        }
        Ok(Self { voxel_size, centres, chunks, organ_voxels })
    }

    /// Voxel edge = pixel size, metres.
    pub fn voxel_size(&self) -> f32 {
        self.voxel_size
    }

    /// Number of voxels (over all organs).
    pub fn len(&self) -> usize {
        self.centres.len()
    }

    /// Whether there are no voxels.
    pub fn is_empty(&self) -> bool {
        self.centres.is_empty()
    }

    /// Voxel centres of one organ.
    pub fn voxels_of(&self, organ: u32) -> &[Vec3] {
        match self.organ_voxels.get(organ as usize) {
            Some(r) => &self.centres[r.start as usize..r.end as usize],
            None => &[],
        }
    }
}

/// The occluders of every silhouette pixel of one fruit-direction (for inspection and display).
#[derive(Clone, Debug, PartialEq)]
pub struct DirectionView {
    /// Direction toward the viewer.
    pub d: [f32; 3],
    /// Pixel index of the grid's first column/row in the view plane (`(a0, b0)`).
    pub origin_px: [i32; 2],
    /// Grid width and height in pixels.
    pub width: usize,
    /// Grid height in pixels.
    pub height: usize,
    /// Row-major, `width · height` entries: `None` outside the silhouette, else the occluding
    /// organ ids nearest-first (each once).
    pub pixels: Vec<Option<Vec<u32>>>,
}

/// Reused buffers of one worker.
#[derive(Default)]
struct Scratch {
    proj: Vec<(f32, f32, f32)>,
    depth: Vec<f32>,
    stamp: Vec<u32>,
    best: Vec<f32>,
    touched: Vec<u32>,
    entries: Vec<(u32, PixelHit)>,
    offsets: Vec<u32>,
    sorted: Vec<PixelHit>,
}

/// `floor(x)` as an integer without a libm call (x is a pixel coordinate, far inside i32).
#[inline(always)]
fn ifloor(x: f32) -> i32 {
    let i = x as i32;
    if (i as f32) > x { i - 1 } else { i }
}

/// Calls `f(pixel_a, pixel_b)` for every pixel whose centre lies in the splat disc about the
/// projected voxel centre `(pu, pv)` (pixel units). With radius √3/2 < 1 only the two pixel
/// centres on either side of `pu` (and of `pv`) can lie in it, so 2 × 2 candidates suffice.
#[inline(always)]
fn splat(pu: f32, pv: f32, mut f: impl FnMut(i32, i32)) {
    let r2 = SPLAT_RADIUS * SPLAT_RADIUS;
    let a0 = ifloor(pu - 0.5);
    let b0 = ifloor(pv - 0.5);
    for a in a0..=a0 + 1 {
        let du = a as f32 + 0.5 - pu;
        for b in b0..=b0 + 1 {
            let dv = b as f32 + 0.5 - pv;
            if du * du + dv * dv <= r2 {
                f(a, b);
            }
        }
    }
}

/// Labels one fruit-direction; fills `view` when given. ("centres" below are the splat
/// positions, whichever [`SplatAt`] chose them.)
fn label_direction(
    vs: &VoxelScene,
    setup: &LabelSetup,
    fruit: &FruitSetup,
    d: Vec3,
    sc: &mut Scratch,
    view: Option<&mut DirectionView>,
) -> DirectionTally {
    let mut tally = DirectionTally::new(fruit.candidates.len());
    let s = vs.voxel_size;
    let inv = 1.0 / s;
    let (u, v) = view_basis(d);
    let fvox = vs.voxels_of(fruit.id);
    if fvox.is_empty() {
        return tally;
    }
    // Fruit voxels in pixel units and their pixel bounds.
    sc.proj.clear();
    let (mut a_lo, mut a_hi, mut b_lo, mut b_hi) = (i32::MAX, i32::MIN, i32::MAX, i32::MIN);
    let mut min_depth = f32::INFINITY;
    for p in fvox {
        let (pu, pv, dep) = (p.dot(u) * inv, p.dot(v) * inv, p.dot(d));
        sc.proj.push((pu, pv, dep));
        // Bounds of the 2 × 2 splat candidates (a few never-covered border pixels are harmless).
        a_lo = a_lo.min(ifloor(pu - 0.5));
        a_hi = a_hi.max(ifloor(pu - 0.5) + 1);
        b_lo = b_lo.min(ifloor(pv - 0.5));
        b_hi = b_hi.max(ifloor(pv - 0.5) + 1);
        min_depth = min_depth.min(dep);
    }
    let w = (a_hi - a_lo + 1) as usize;
    let h = (b_hi - b_lo + 1) as usize;
    let npx = w * h;
    sc.depth.clear();
    sc.depth.resize(npx, f32::NEG_INFINITY);
    for &(pu, pv, dep) in &sc.proj {
        splat(pu, pv, |a, b| {
            let i = (b - b_lo) as usize * w + (a - a_lo) as usize;
            if dep > sc.depth[i] {
                sc.depth[i] = dep;
            }
        });
    }
    let tol = DEPTH_TOLERANCE * s;
    let depth_gate = min_depth + tol;
    sc.stamp.clear();
    sc.stamp.resize(npx, u32::MAX);
    sc.best.resize(npx, 0.0);
    sc.touched.clear();
    sc.entries.clear();
    // Pixel-centre bounds of the grid, in pixel units, for chunk culling.
    let (ga0, ga1, gb0, gb1) = (a_lo as f32 + 0.5, a_hi as f32 + 0.5, b_lo as f32 + 0.5, b_hi as f32 + 0.5);
    let mut current = u32::MAX;
    let flush = |sc: &mut Scratch, organ: u32| {
        for &p in &sc.touched {
            sc.entries.push((p, PixelHit { dist: -sc.best[p as usize], organ }));
        }
        sc.touched.clear();
    };
    for ch in &vs.chunks {
        if ch.organ == fruit.id {
            continue;
        }
        // Cull: the chunk must reach in front of the fruit's farthest silhouette depth and its
        // splats must reach the grid.
        if ch.centre.dot(d) + ch.radius <= depth_gate {
            continue;
        }
        let reach = ch.radius * inv + SPLAT_RADIUS;
        let (cu, cv) = (ch.centre.dot(u) * inv, ch.centre.dot(v) * inv);
        if cu + reach < ga0 || cu - reach > ga1 || cv + reach < gb0 || cv - reach > gb1 {
            continue;
        }
        if ch.organ != current {
            flush(sc, current);
            current = ch.organ;
        }
        for p in &vs.centres[ch.range.start as usize..ch.range.end as usize] {
            let dep = p.dot(d);
            if dep <= depth_gate {
                continue;
            }
            let (pu, pv) = (p.dot(u) * inv, p.dot(v) * inv);
            if pu + SPLAT_RADIUS < ga0 || pu - SPLAT_RADIUS > ga1 || pv + SPLAT_RADIUS < gb0 || pv - SPLAT_RADIUS > gb1
            {
                continue;
            }
            splat(pu, pv, |a, b| {
                if a < a_lo || a > a_hi || b < b_lo || b > b_hi {
                    return;
                }
                let i = (b - b_lo) as usize * w + (a - a_lo) as usize;
                if dep <= sc.depth[i] + tol {
                    return; // outside the silhouette (−∞) or not in front of the fruit
                }
                if sc.stamp[i] != current {
                    sc.stamp[i] = current;
                    sc.best[i] = dep;
                    sc.touched.push(i as u32);
                } else if dep > sc.best[i] {
                    sc.best[i] = dep;
                }
            });
        }
    }
    flush(sc, current);
    // Counting sort of the (pixel, organ) entries by pixel.
    sc.offsets.clear();
    sc.offsets.resize(npx + 1, 0);
    for (p, _) in &sc.entries {
        sc.offsets[*p as usize + 1] += 1;
    }
    for i in 0..npx {
        sc.offsets[i + 1] += sc.offsets[i];
    }
    sc.sorted.clear();
    sc.sorted.resize(sc.entries.len(), PixelHit { dist: 0.0, organ: 0 });
    {
        let mut fill = sc.offsets.clone();
        for (p, hit) in &sc.entries {
            let slot = &mut fill[*p as usize];
            sc.sorted[*slot as usize] = *hit;
            *slot += 1;
        }
    }
    let mut pixels = view.as_ref().map(|_| vec![None; npx]);
    for i in 0..npx {
        if sc.depth[i] == f32::NEG_INFINITY {
            continue;
        }
        let hits = &mut sc.sorted[sc.offsets[i] as usize..sc.offsets[i + 1] as usize];
        if let Some(px) = pixels.as_mut() {
            sort_hits(hits);
            px[i] = Some(hits.iter().map(|h| h.organ).collect());
        }
        tally.add_pixel(hits, &setup.classes, &fruit.candidate_of);
    }
    if let (Some(view), Some(pixels)) = (view, pixels) {
        *view = DirectionView { d: d.to_array(), origin_px: [a_lo, b_lo], width: w, height: h, pixels };
    }
    tally
}

/// Z-buffer labels of every fruit of `scene` from its voxelised `cloud`. Fruits × directions
/// run in parallel; the result does not depend on the thread count.
pub fn label_zbuffer(scene: &Scene, cloud: &PointCloud, params: &LabelParams) -> Result<SceneLabels> {
    params.validate()?;
    let vs = VoxelScene::new(scene, cloud, params.voxel_size)?;
    label_zbuffer_voxels(scene, &vs, params)
}

/// As [`label_zbuffer`], from an already built [`VoxelScene`] (its voxel size wins).
pub fn label_zbuffer_voxels(scene: &Scene, vs: &VoxelScene, params: &LabelParams) -> Result<SceneLabels> {
    let params = LabelParams { voxel_size: vs.voxel_size, ..*params };
    let setup = LabelSetup::new(scene, &params)?;
    if vs.organ_voxels.len() != scene.organs.len() {
        bail!("voxel scene has {} organs, scene has {}", vs.organ_voxels.len(), scene.organs.len());
    }
    let tallies: Vec<DirectionTally> = (0..setup.fruits.len() * K)
        .into_par_iter()
        .map_init(Scratch::default, |sc, idx| {
            let f = &setup.fruits[idx / K];
            label_direction(vs, &setup, f, f.frame.direction(idx % K), sc, None)
        })
        .collect();
    let fruits = setup.fruits.iter().zip(tallies.chunks(K)).map(|(f, t)| fruit_labels(f, t, params.eps_pot)).collect();
    Ok(SceneLabels {
        variant: LabelVariant::Zbuf,
        voxel_size: params.voxel_size,
        eps_pot: params.eps_pot,
        fruits,
        push: None,
    })
}

/// The z-buffer's per-pixel occluders of fruit `fruit` along direction `k` (for `sgdor show`).
pub fn zbuffer_view(
    scene: &Scene,
    cloud: &PointCloud,
    params: &LabelParams,
    fruit: u32,
    k: usize,
) -> Result<DirectionView> {
    if k >= K {
        bail!("direction {k} out of range 0..{K}");
    }
    let vs = VoxelScene::new(scene, cloud, params.voxel_size)?;
    let setup = LabelSetup::new(scene, params)?;
    let Some(f) = setup.fruits.iter().find(|f| f.id == fruit) else {
        bail!("organ {fruit} is not a fruit of this scene");
    };
    let mut view = DirectionView { d: [0.0; 3], origin_px: [0, 0], width: 0, height: 0, pixels: Vec::new() };
    label_direction(&vs, &setup, f, f.frame.direction(k), &mut Scratch::default(), Some(&mut view));
    Ok(view)
}

/// The per-pixel occluders of fruit `fruit` seen along an explicit unit direction `d` (toward
/// the viewer) in a prepared [`VoxelScene`]: the push benchmark re-renders a fixed camera after
/// the scene moved, so it cannot take d from the (moved) fruit's frame as [`zbuffer_view`] does.
pub fn zbuffer_view_along(
    scene: &Scene,
    vs: &VoxelScene,
    params: &LabelParams,
    fruit: u32,
    d: Vec3,
) -> Result<DirectionView> {
    if !(d.is_finite() && (d.length() - 1.0).abs() < 1e-3) {
        bail!("view direction {d:?} is not a unit vector");
    }
    let setup = LabelSetup::new(scene, params)?;
    let Some(f) = setup.fruits.iter().find(|f| f.id == fruit) else {
        bail!("organ {fruit} is not a fruit of this scene");
    };
    let mut view = DirectionView { d: [0.0; 3], origin_px: [0, 0], width: 0, height: 0, pixels: Vec::new() };
    label_direction(vs, &setup, f, d, &mut Scratch::default(), Some(&mut view));
    Ok(view)
}

#[cfg(test)]
mod pack_tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The packed keys order as `(cell, key)` does, so sorting (packed key, index) pairs gives
    /// the stable sort's permutation.
    #[test]
    fn packed_cell_keys_order_as_cell_then_key() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let cell = |k: &[i32; 3]| [k[0] >> CELL_BITS, k[1] >> CELL_BITS, k[2] >> CELL_BITS];
        let edge = (1 << 20) - 1;
        let mut keys: Vec<[i32; 3]> = (0..5000)
            .map(|_| [rng.random_range(-40..40), rng.random_range(-40..40), rng.random_range(-40..40)])
            .collect();
        keys.extend([[-edge - 1, edge, 0], [edge, -edge - 1, -1], [0, 0, 0], [-1, -1, -1], [7, 8, -8]]);
        keys.extend(keys.clone()); // duplicates
        let mut stable: Vec<(usize, [i32; 3])> = keys.iter().copied().enumerate().collect();
        stable.sort_by_key(|(_, k)| (cell(k), *k));
        let mut packed: Vec<(u64, u32)> =
            keys.iter().enumerate().map(|(i, k)| (pack_cell_key(*k).unwrap(), i as u32)).collect();
        packed.sort_unstable();
        assert!(packed.iter().map(|x| x.1 as usize).eq(stable.iter().map(|x| x.0)));
        assert_eq!(pack_cell_key([1 << 20, 0, 0]), None);
        assert_eq!(pack_cell_key([0, -(1 << 20) - 1, 0]), None);
    }
}
