//! Area-weighted surface sampling and per-instance voxel-grid reduction.

use crate::plant::mesh::PART_PETIOLE;
use crate::plant::{Organ, OrganClass, Scene};
use crate::util::derive_seed;
use parry3d::math::Vec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Point-cloud extraction settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CloudConfig {
    /// Voxel edge length, metres (4 mm by default, as in the paper).
    pub voxel_size: f64,
    /// Surface samples drawn per voxel-face area (s²) before voxel reduction. With 8, a voxel
    /// the surface crosses over a full face is missed with probability e⁻⁸ ≈ 3·10⁻⁴.
    pub samples_per_voxel_area: f64,
}

impl Default for CloudConfig {
    fn default() -> Self {
        Self { voxel_size: 0.004, samples_per_voxel_area: 8.0 }
    }
}

impl CloudConfig {
    /// Checks the fields; the error names the bad one.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.voxel_size.is_finite() && self.voxel_size >= 0.0005 && self.voxel_size <= 0.05) {
            return Err(format!("field `cloud.voxel_size`: {} is outside the allowed [0.0005, 0.05]", self.voxel_size));
        }
        if !(self.samples_per_voxel_area.is_finite()
            && self.samples_per_voxel_area >= 1.0
            && self.samples_per_voxel_area <= 100.0)
        {
            return Err(format!(
                "field `cloud.samples_per_voxel_area`: {} is outside the allowed [1, 100]",
                self.samples_per_voxel_area
            ));
        }
        Ok(())
    }
}

/// A labelled point cloud: parallel arrays, points grouped by instance in ascending id order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PointCloud {
    /// Point positions, metres.
    pub points: Vec<[f32; 3]>,
    /// Instance (organ) id per point.
    pub instance: Vec<u32>,
    /// Class id per point (0 stem, 1 leaf, 2 peduncle, 3 fruit).
    pub class: Vec<u8>,
    /// 1 for shoot-level points (leaf petioles), else 0.
    pub shoot: Vec<u8>,
}

impl PointCloud {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the cloud has no points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Index range of each instance's points, as `(instance, start..end)` in cloud order.
    pub fn instance_ranges(&self) -> Vec<(u32, std::ops::Range<usize>)> {
        let mut out = Vec::new();
        let mut start = 0;
        for i in 1..=self.instance.len() {
            if i == self.instance.len() || self.instance[i] != self.instance[start] {
                out.push((self.instance[start], start..i));
                start = i;
            }
        }
        out
    }

    /// Points of one instance.
    pub fn points_of(&self, instance: u32) -> Vec<Vec3> {
        self.instance
            .iter()
            .zip(&self.points)
            .filter(|(i, _)| **i == instance)
            .map(|(_, p)| Vec3::from_array(*p))
            .collect()
    }
}

/// Integer voxel index of a point on the world-aligned grid of edge `s`.
pub fn voxel_key(p: Vec3, s: f32) -> [i32; 3] {
    [floor_i32(p.x / s), floor_i32(p.y / s), floor_i32(p.z / s)]
}

/// A voxel key packed into one integer in the same order (components within ±2²⁰).
#[inline]
fn pack_key(k: [i32; 3]) -> u64 {
    const HALF: i64 = 1 << 20;
    (((k[0] as i64 + HALF) as u64) << 42) | (((k[1] as i64 + HALF) as u64) << 21) | (k[2] as i64 + HALF) as u64
}

/// `x.floor() as i32` without the libm call (it dominated the cloud sampler's profile): the
/// truncation, one lower where that rounded up. The same for every input, NaN (0) and values
/// beyond the i32 range (saturated) included.
#[inline]
fn floor_i32(x: f32) -> i32 {
    let t = x as i32;
    if (t as f32) > x { t.saturating_sub(1) } else { t }
}

/// `cdf.partition_point(|&c| c <= r)` (the face an area sample falls on), started from a bucket
/// table: buckets split `[0, total)` evenly and each knows the answers at its edges, so the
/// search runs over a face or two. An `r` that rounding puts in a neighbouring bucket is caught
/// by checking the answer's brackets and searched in full, so the result is always the same.
struct FaceSearch<'a> {
    cdf: &'a [f64],
    /// Buckets per unit of `r`.
    scale: f64,
    /// Per bucket edge `i`: the answer for `r = i / scale`.
    edges: Vec<usize>,
}

impl<'a> FaceSearch<'a> {
    fn new(cdf: &'a [f64], total: f64) -> Self {
        let buckets = cdf.len().max(1);
        let scale = buckets as f64 / total;
        let edges = (0..=buckets).map(|i| cdf.partition_point(|&c| c <= i as f64 / scale)).collect();
        Self { cdf, scale, edges }
    }

    #[inline]
    fn find(&self, r: f64) -> usize {
        let b = ((r * self.scale) as usize).min(self.edges.len() - 2);
        let (lo, hi) = (self.edges[b], self.edges[b + 1]);
        let below = lo == 0 || self.cdf[lo - 1] <= r;
        let above = hi >= self.cdf.len() || self.cdf[hi] > r;
        if below && above {
            lo + self.cdf[lo..hi].partition_point(|&c| c <= r)
        } else {
            self.cdf.partition_point(|&c| c <= r)
        }
    }
}

/// The reduced point of voxel `key` (edge `s`) from the mean of its samples: the mean, clamped
/// into the voxel (round-off can push the mean of points on a voxel face just outside), or the
/// voxel centre where clamping cannot bring it in.
pub fn voxel_point(key: [i32; 3], mean: Vec3, s: f32) -> Vec3 {
    let lo = Vec3::new(key[0] as f32, key[1] as f32, key[2] as f32) * s;
    let mean = mean.clamp(lo, lo + Vec3::splat(s * 0.999_99));
    if voxel_key(mean, s) != key { lo + Vec3::splat(0.5 * s) } else { mean }
}

thread_local! {
    /// Per worker thread: the face-area CDF, the samples `(point, petiole flag)` and their
    /// `(packed voxel key, sample index)` pairs of the organ being sampled, kept between organs
    /// so that each organ does not allocate (and page in) its own.
    static SAMPLER_BUFFERS: std::cell::RefCell<SamplerBuffers> = std::cell::RefCell::default();
}

#[derive(Default)]
struct SamplerBuffers {
    cdf: Vec<f64>,
    points: Vec<(Vec3, bool)>,
    keyed: Vec<(u64, u32)>,
}

/// Samples one organ and reduces it to one point per voxel (the mean of its samples, which lies
/// inside the voxel). Returns `(point, shoot)` pairs in voxel-key order.
pub fn sample_organ(organ: &Organ, cfg: &CloudConfig, seed: u64) -> Vec<(Vec3, bool)> {
    SAMPLER_BUFFERS.with(|b| sample_organ_with(organ, cfg, seed, &mut b.borrow_mut()))
}

fn sample_organ_with(organ: &Organ, cfg: &CloudConfig, seed: u64, buf: &mut SamplerBuffers) -> Vec<(Vec3, bool)> {
    let mesh = &organ.mesh;
    let s = cfg.voxel_size as f32;
    let SamplerBuffers { cdf, points, keyed } = buf;
    cdf.clear();
    let mut total = 0.0f64;
    for f in 0..mesh.faces.len() {
        total += mesh.face_area(f) as f64;
        cdf.push(total);
    }
    if total <= 0.0 {
        return Vec::new();
    }
    let n = ((total / (s as f64 * s as f64)) * cfg.samples_per_voxel_area).ceil() as usize;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let faces = FaceSearch::new(cdf, total);
    let leaf = organ.class == OrganClass::Leaf;
    const HALF: i64 = 1 << 20;
    let mut fits = n < u32::MAX as usize;
    points.clear();
    points.reserve(n);
    keyed.clear();
    keyed.reserve(n);
    for i in 0..n {
        let r = rng.random_range(0.0..total);
        let f = faces.find(r).min(mesh.faces.len() - 1);
        let [a, b, c] = mesh.triangle(f);
        let (mut u, mut v): (f32, f32) = (rng.random(), rng.random());
        if u + v > 1.0 {
            u = 1.0 - u;
            v = 1.0 - v;
        }
        let p = a + (b - a) * u + (c - a) * v;
        let k = voxel_key(p, s);
        fits &= k.iter().all(|&k| (-HALF..HALF).contains(&(k as i64)));
        points.push((p, leaf && mesh.parts[f] == PART_PETIOLE));
        keyed.push((pack_key(k), i as u32));
    }
    // Sorted by voxel key. When every key component fits 21 bits (any scene within ±4 km at
    // 4 mm) the keys are packed into one integer, order-preserving, and 16-byte (key, index)
    // pairs are sorted instead of the 28-byte samples: the sort sees the same comparisons on
    // a sequence of the same length, so it makes the same permutation (tested below), and the
    // cloud keeps its bytes.
    let mut out = Vec::new();
    if !fits {
        let mut direct: Vec<([i32; 3], Vec3, bool)> = points.iter().map(|x| (voxel_key(x.0, s), x.0, x.1)).collect();
        direct.sort_unstable_by_key(|x| x.0);
        reduce_sorted(direct.len(), |i| (direct[i].0, direct[i].1, direct[i].2), s, &mut out);
        return out;
    }
    keyed.sort_unstable_by_key(|x| x.0);
    reduce_sorted(
        keyed.len(),
        |i| {
            let (key, at) = keyed[i];
            let (p, shoot) = points[at as usize];
            (key, p, shoot)
        },
        s,
        &mut out,
    );
    out
}

/// Reduces `n` samples sorted by voxel key (`sample(i)`: the i-th one's key, point and petiole
/// flag) to one point per voxel (the mean of its samples, summed in their sorted order) and its
/// petiole flag (a strict majority of its samples), appended to `out`.
fn reduce_sorted<K: PartialEq + Copy>(
    n: usize,
    sample: impl Fn(usize) -> (K, Vec3, bool),
    s: f32,
    out: &mut Vec<(Vec3, bool)>,
) {
    let mut i = 0;
    while i < n {
        let (key, first, _) = sample(i);
        let mut sum = Vec3::ZERO;
        let mut shoots = 0usize;
        let mut j = i;
        while j < n {
            let (k, p, shoot) = sample(j);
            if k != key {
                break;
            }
            sum += p;
            shoots += shoot as usize;
            j += 1;
        }
        let count = j - i;
        out.push((voxel_point(voxel_key(first, s), sum / count as f32, s), shoots * 2 > count));
        i = j;
    }
}

/// Samples every organ of a scene in parallel. Each organ draws from its own seeded stream,
/// so the cloud is identical whatever the thread count.
pub fn sample_scene(scene: &Scene, cfg: &CloudConfig) -> PointCloud {
    let per_organ: Vec<Vec<(Vec3, bool)>> =
        scene.organs.par_iter().map(|o| sample_organ(o, cfg, derive_seed(scene.seed ^ 0xC10D, o.id as u64))).collect();
    let total: usize = per_organ.iter().map(Vec::len).sum();
    let mut cloud = PointCloud {
        points: Vec::with_capacity(total),
        instance: Vec::with_capacity(total),
        class: Vec::with_capacity(total),
        shoot: Vec::with_capacity(total),
    };
    for (organ, pts) in scene.organs.iter().zip(per_organ) {
        for (p, shoot) in pts {
            cloud.points.push(p.to_array());
            cloud.instance.push(organ.id);
            cloud.class.push(organ.class.id());
            cloud.shoot.push(shoot as u8);
        }
    }
    cloud
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::{PlantConfig, generate_scene};
    use std::collections::HashSet;

    /// The sampler sorts (packed key, index) pairs; it must give the permutation that sorting
    /// the samples themselves by key gives (the bytes of every cloud depend on it).
    #[test]
    fn index_sort_makes_the_same_permutation_as_the_sample_sort() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for n in [0usize, 1, 5, 31, 32, 33, 100, 1000, 20_000] {
            let samples: Vec<([i32; 3], Vec3, bool)> = (0..n)
                .map(|i| {
                    let k = [rng.random_range(-3..3), rng.random_range(-2..2), rng.random_range(0..4)];
                    (k, Vec3::splat(i as f32), i % 3 == 0)
                })
                .collect();
            let mut direct = samples.clone();
            direct.sort_unstable_by_key(|x| pack_key(x.0));
            let mut keyed: Vec<(u64, u32)> =
                samples.iter().enumerate().map(|(i, x)| (pack_key(x.0), i as u32)).collect();
            keyed.sort_unstable_by_key(|x| x.0);
            let via_index: Vec<_> = keyed.iter().map(|x| samples[x.1 as usize]).collect();
            assert_eq!(via_index, direct, "n {n}");
            // And packing keeps the order of the keys themselves.
            let mut by_key = samples.clone();
            by_key.sort_by_key(|x| x.0);
            let mut by_pack = samples.clone();
            by_pack.sort_by_key(|x| pack_key(x.0));
            assert_eq!(by_key, by_pack);
        }
    }

    #[test]
    fn bucketed_face_search_equals_the_binary_search() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for n in [1usize, 2, 7, 300] {
            let mut cdf = Vec::new();
            let mut total = 0.0;
            for i in 0..n {
                // Zero-area faces too, which make equal neighbours.
                total += if i % 5 == 3 { 0.0 } else { rng.random_range(0.0..1e-3) };
                cdf.push(total);
            }
            let search = FaceSearch::new(&cdf, total);
            let mut rs: Vec<f64> = (0..20_000).map(|_| rng.random_range(0.0..total)).collect();
            rs.extend(cdf.iter().copied().filter(|&c| c < total));
            rs.push(0.0);
            for r in rs {
                assert_eq!(search.find(r), cdf.partition_point(|&c| c <= r), "n {n} r {r}");
            }
        }
    }

    #[test]
    fn fast_floor_equals_floor() {
        let mut xs = vec![0.0f32, -0.0, 0.5, -0.5, 1.0, -1.0, 2.999_999_8, -2.999_999_8, f32::NAN];
        xs.extend([f32::INFINITY, f32::NEG_INFINITY, 3e9, -3e9, 2_147_483_520.0, -2_147_483_648.0, 8_388_609.0]);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        xs.extend((0..100_000).map(|_| rng.random_range(-3000.0f32..3000.0)));
        for x in xs {
            assert_eq!(floor_i32(x), x.floor() as i32, "{x}");
        }
    }

    #[test]
    fn one_point_per_voxel_per_instance() {
        let scene = generate_scene(&PlantConfig::default(), 3);
        let cfg = CloudConfig::default();
        let cloud = sample_scene(&scene, &cfg);
        assert!(cloud.len() > 1000);
        let mut seen = HashSet::new();
        for (p, inst) in cloud.points.iter().zip(&cloud.instance) {
            let key = voxel_key(Vec3::from_array(*p), cfg.voxel_size as f32);
            assert!(seen.insert((*inst, key)), "instance {inst} has two points in voxel {key:?}");
        }
        // Every organ got points, and the instance ranges cover the cloud in id order.
        let ranges = cloud.instance_ranges();
        assert_eq!(ranges.len(), scene.organs.len());
        assert!(ranges.windows(2).all(|w| w[0].0 < w[1].0));
        // Petioles exist and are flagged only on leaves.
        assert!(cloud.shoot.iter().zip(&cloud.class).any(|(s, c)| *s == 1 && *c == 1));
        assert!(cloud.shoot.iter().zip(&cloud.class).all(|(s, c)| *s == 0 || *c == 1));
    }

    #[test]
    fn flat_square_fills_its_voxels() {
        use crate::plant::mesh::grid_surface;
        // A 9.9 cm square from 0.5 mm to 99.5 mm at mid-voxel height lies in exactly 25 × 25 voxels.
        let mut organ = generate_scene(&PlantConfig::default(), 1).organs[0].clone();
        organ.mesh =
            grid_surface(2, 2, |i, j| Vec3::new(0.0005 + i as f32 * 0.099, 0.0005 + j as f32 * 0.099, 0.002), |_| 0);
        let pts = sample_organ(&organ, &CloudConfig::default(), 9);
        assert_eq!(pts.len(), 25 * 25);
    }
}
