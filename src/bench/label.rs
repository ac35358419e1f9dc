//! `sgdor bench label`: throughput of the labellers.
//!
//! Two measurements, both on **one thread** (a private one-thread rayon pool) so the numbers
//! compare with per-core budgets:
//! * z-buffer: generated scenes (default plant config), labelled after generation and cloud
//!   sampling, reported as ms per scene, fruit-directions per second and the ratio to the
//!   generation time of the same scenes (budget: labelling adds at most 50 %).
//! * ray caster: the reference case, 1 M orthographic rays against 100 leaf blades of 1,024
//!   triangles each, (a) nearest hit in one parry BVH over all 102,400 triangles and (b) the
//!   labeller's query, a first hit per blade whose bounding sphere the ray meets (per-blade BVHs),
//!   and (c) the same per-blade first hits from the rasteriser ([`crate::occlusion::raster`]), counting a
//!   "ray" as one pixel-centre answer (every pixel of the grid gets its depth-peeled hit list).
//! * ray-cast labels: `ortho_j0` and `persp_j0` on the same generated scenes with each engine
//!   (rasteriser, parry), as fruit-directions per second (mesh preparation timed apart).

use crate::cloud::{CloudConfig, sample_scene};
use crate::occlusion::K;
use crate::occlusion::labels::{LabelParams, LabelVariant};
use crate::occlusion::raster::{Cull, Grid, Peeler, Proj, RasterMesh};
use crate::occlusion::raycast::{Engine, MeshScene, label_raycast_meshes_with};
use crate::occlusion::zbuffer::{VoxelScene, label_zbuffer_voxels};
use crate::plant::mesh::grid_surface;
use crate::plant::{OrganClass, PlantConfig, generate_scene};
use anyhow::{Context, Result};
use parry3d::math::Vec3;
use parry3d::query::{Ray, RayCast};
use parry3d::shape::TriMesh;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::fmt;
use std::time::Instant;

/// What to measure.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Generated scenes for the z-buffer (seeds 1..=scenes).
    pub scenes: usize,
    /// Rays for the ray caster (cast as a square grid, rounded down to a square).
    pub rays: usize,
    /// Leaf blades in the ray scene.
    pub blades: usize,
}

impl Default for BenchOptions {
    fn default() -> Self {
        Self { scenes: 10, rays: 1_000_000, blades: 100 }
    }
}

/// Measured throughput.
#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    /// Scenes labelled.
    pub scenes: usize,
    /// Mean fruits per scene.
    pub fruits_per_scene: f64,
    /// Mean voxels per scene.
    pub voxels_per_scene: f64,
    /// Generation + cloud sampling, ms per scene (one thread).
    pub generate_ms_per_scene: f64,
    /// Of which scene generation alone (meshes, placement), ms per scene.
    pub generate_only_ms_per_scene: f64,
    /// Z-buffer labelling incl. voxel preparation, ms per scene (one thread).
    pub zbuf_ms_per_scene: f64,
    /// Of which voxel preparation ([`VoxelScene::new`]), ms per scene.
    pub zbuf_prepare_ms_per_scene: f64,
    /// Labelling time over generation time.
    pub zbuf_over_generate: f64,
    /// Fruit-directions labelled per second (one thread).
    pub zbuf_fruit_directions_per_s: f64,
    /// Rays cast.
    pub rays: usize,
    /// Triangles in the ray scene.
    pub triangles: usize,
    /// Rays that hit a blade.
    pub ray_hits: usize,
    /// Nearest-hit rays per second, one BVH over all triangles (one thread).
    pub rays_per_s_merged_bvh: f64,
    /// Rays per second with a first hit per blade (the labeller's query; one thread).
    pub rays_per_s_per_blade: f64,
    /// Pixel-centre answers per second of the rasteriser, first hit per blade (one thread).
    pub rays_per_s_raster: f64,
    /// Of the rasteriser's blade hits, the fraction handed to parry (near a BVH box face).
    pub raster_deferred_fraction: f64,
    /// Mesh preparation for the ray-cast labels ([`MeshScene::new`]), ms per scene.
    pub mesh_prepare_ms_per_scene: f64,
    /// Fruit-directions per second (one thread): `ortho_j0` rasteriser, `ortho_j0` parry,
    /// `persp_j0` rasteriser, `persp_j0` parry.
    pub ortho_j0_raster_fd_per_s: f64,
    pub ortho_j0_parry_fd_per_s: f64,
    pub persp_j0_raster_fd_per_s: f64,
    pub persp_j0_parry_fd_per_s: f64,
}

impl fmt::Display for BenchReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "z-buffer labels ({} scenes, {:.1} fruits, {:.0} voxels per scene; 1 thread)",
            self.scenes, self.fruits_per_scene, self.voxels_per_scene
        )?;
        writeln!(
            f,
            "  generate+sample  {:8.2} ms/scene  (generation alone {:.2} ms)",
            self.generate_ms_per_scene, self.generate_only_ms_per_scene
        )?;
        writeln!(
            f,
            "  zbuf label       {:8.2} ms/scene  ({:.0} % of generation; voxel prep {:.2} ms)",
            self.zbuf_ms_per_scene,
            100.0 * self.zbuf_over_generate,
            self.zbuf_prepare_ms_per_scene
        )?;
        writeln!(f, "  zbuf throughput  {:8.0} fruit-directions/s", self.zbuf_fruit_directions_per_s)?;
        writeln!(
            f,
            "ray caster ({} orthographic rays, {} triangles, {} hits; 1 thread)",
            self.rays, self.triangles, self.ray_hits
        )?;
        writeln!(f, "  merged BVH, nearest hit   {:8.2} M rays/s", self.rays_per_s_merged_bvh / 1e6)?;
        writeln!(f, "  per-blade first hits      {:8.2} M rays/s", self.rays_per_s_per_blade / 1e6)?;
        writeln!(
            f,
            "  rasteriser, per-blade     {:8.2} M rays/s  ({:.1}x parry per-blade; {:.3} % of hits deferred to parry)",
            self.rays_per_s_raster / 1e6,
            self.rays_per_s_raster / self.rays_per_s_per_blade.max(1e-12),
            100.0 * self.raster_deferred_fraction
        )?;
        writeln!(
            f,
            "ray-cast labels ({} scenes; mesh prep {:.2} ms/scene; 1 thread)",
            self.scenes, self.mesh_prepare_ms_per_scene
        )?;
        writeln!(
            f,
            "  ortho_j0  raster {:8.0}  parry {:8.0} fruit-directions/s  ({:.1}x)",
            self.ortho_j0_raster_fd_per_s,
            self.ortho_j0_parry_fd_per_s,
            self.ortho_j0_raster_fd_per_s / self.ortho_j0_parry_fd_per_s.max(1e-12)
        )?;
        write!(
            f,
            "  persp_j0  raster {:8.0}  parry {:8.0} fruit-directions/s  ({:.1}x)",
            self.persp_j0_raster_fd_per_s,
            self.persp_j0_parry_fd_per_s,
            self.persp_j0_raster_fd_per_s / self.persp_j0_parry_fd_per_s.max(1e-12)
        )
    }
}

/// `n` seeded leaf blades of 16 × 32 quads (1,024 triangles), 10 × 5 cm, gently curved, at
/// random positions and tilts in a 0.5 m cube.
pub fn bench_blades(n: usize, seed: u64) -> Vec<(Vec<Vec3>, Vec<[u32; 3]>)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let c = Vec3::new(rng.random_range(0.0..0.5), rng.random_range(0.0..0.5), rng.random_range(0.0..0.5));
            let yaw: f32 = rng.random_range(0.0..std::f32::consts::TAU);
            let tilt: f32 = rng.random_range(-0.6..0.6);
            let (e1, e2) = (
                Vec3::new(yaw.cos(), yaw.sin(), 0.0),
                Vec3::new(-yaw.sin() * tilt.cos(), yaw.cos() * tilt.cos(), tilt.sin()),
            );
            let m = grid_surface(
                33,
                17,
                |i, j| {
                    let (a, b) = (i as f32 / 32.0 - 0.5, j as f32 / 16.0 - 0.5);
                    c + e1 * (0.1 * a) + e2 * (0.05 * b) + Vec3::Z * (0.02 * a * a)
                },
                |_| 1,
            );
            (m.vertices, m.faces)
        })
        .collect()
}

fn time<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let t = Instant::now();
    let r = f();
    (r, t.elapsed().as_secs_f64())
}

/// Runs both measurements on one thread and returns (and does not print) the report.
pub fn run(opts: &BenchOptions) -> Result<BenchReport> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().context("cannot build a one-thread pool")?;
    pool.install(|| run_inner(opts))
}

fn run_inner(opts: &BenchOptions) -> Result<BenchReport> {
    let cfg = PlantConfig::default();
    let ccfg = CloudConfig::default();
    let s = ccfg.voxel_size as f32;
    let params = LabelParams::new(s);
    let mut t_gen_only = 0.0;
    let (mut t_mesh, mut t_rc) = (0.0, [0.0f64; 4]);
    let (mut t_gen, mut t_lab, mut t_prep, mut fruits, mut voxels) = (0.0, 0.0, 0.0, 0usize, 0usize);
    for seed in 1..=opts.scenes as u64 {
        let (scene, tg0) = time(|| generate_scene(&cfg, seed));
        let (cloud, ts) = time(|| sample_scene(&scene, &ccfg));
        let tg = tg0 + ts;
        t_gen_only += tg0;
        let (vs, tp) = time(|| VoxelScene::new(&scene, &cloud, s));
        let vs = vs?;
        let (labels, tl) = time(|| label_zbuffer_voxels(&scene, &vs, &params));
        labels?;
        t_gen += tg;
        t_lab += tl + tp;
        t_prep += tp;
        fruits += scene.organs_of(OrganClass::Fruit).count();
        let (ms, tm) = time(|| MeshScene::new(&scene));
        let ms = ms?;
        t_mesh += tm;
        let runs = [
            (LabelVariant::OrthoJ0, Engine::Raster),
            (LabelVariant::OrthoJ0, Engine::Parry),
            (LabelVariant::PerspJ0, Engine::Raster),
            (LabelVariant::PerspJ0, Engine::Parry),
        ];
        let mut out = Vec::new();
        for (j, (v, e)) in runs.into_iter().enumerate() {
            let (l, t) = time(|| label_raycast_meshes_with(&scene, &ms, v, &params, e));
            t_rc[j] += t;
            out.push(l?);
        }
        anyhow::ensure!(out[0] == out[1] && out[2] == out[3], "scene {seed}: rasteriser and parry labels differ");
        voxels += cloud.len();
    }
    let n = opts.scenes.max(1) as f64;

    let blades = bench_blades(opts.blades, 7);
    let mut all_v = Vec::new();
    let mut all_f = Vec::new();
    let mut per = Vec::new();
    for (v, f) in &blades {
        let base = all_v.len() as u32;
        all_v.extend_from_slice(v);
        all_f.extend(f.iter().map(|t| [t[0] + base, t[1] + base, t[2] + base]));
        let (lo, hi) = v
            .iter()
            .fold((Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
        let centre = (lo + hi) * 0.5;
        let radius = v.iter().map(|p| (*p - centre).length()).fold(0.0f32, f32::max);
        per.push((TriMesh::new(v.clone(), f.clone()).context("bench blade mesh")?, centre, radius));
    }
    let triangles = all_f.len();
    let merged = TriMesh::new(all_v, all_f).context("bench merged mesh")?;
    let side = (opts.rays as f64).sqrt().floor().max(1.0) as usize;
    let ray = |i: usize| {
        let (a, b) = (i % side, i / side);
        let p =
            Vec3::new(-0.1 + 0.7 * (a as f32 + 0.5) / side as f32, -0.1 + 0.7 * (b as f32 + 0.5) / side as f32, 1.0);
        Ray::new(p, -Vec3::Z)
    };
    let rays = side * side;
    let (hits, t_merged) =
        time(|| (0..rays).filter(|&i| merged.cast_local_ray(&ray(i), f32::MAX, false).is_some()).count());
    let (hits2, t_per) = time(|| {
        let mut n = 0usize;
        for i in 0..rays {
            let r = ray(i);
            let mut any = false;
            for (m, c, rad) in &per {
                let w = *c - r.origin;
                let tp = w.dot(r.dir);
                if tp + rad < 0.0 || w.length_squared() - tp * tp > rad * rad {
                    continue;
                }
                any |= m.cast_local_ray(&r, f32::MAX, false).is_some();
            }
            n += any as usize;
        }
        n
    });
    anyhow::ensure!(hits == hits2, "merged and per-blade casts disagree: {hits} vs {hits2} hits");
    let raster: Vec<RasterMesh> = blades.iter().map(|(v, f)| RasterMesh::new(v, f)).collect();
    let ((hits3, deferred, answers), t_raster) = time(|| {
        let inv_s = side as f32 / 0.7;
        let proj = Proj::Ortho { u: Vec3::X, v: Vec3::Y, off_u: -0.1, off_v: -0.1, inv_s };
        let grid =
            Grid::new((0, side as i32 - 1), (0, side as i32 - 1), proj, |a, b| ray(a as usize + b as usize * side));
        let mut peel = Peeler::new(grid);
        for (i, (rm, (m, c, rad))) in raster.iter().zip(&per).enumerate() {
            peel.organ_pass(i as u32, rm, &Cull::None, Some((*c, *rad)), Some(m));
        }
        let mut n = 0usize;
        peel.for_each_pixel(|_, h| n += !h.is_empty() as usize);
        (n, peel.deferred, peel.answers)
    });
    anyhow::ensure!(hits == hits3, "rasteriser and parry disagree: {hits3} vs {hits} hits");
    let fd = (fruits * K) as f64;
    Ok(BenchReport {
        scenes: opts.scenes,
        fruits_per_scene: fruits as f64 / n,
        voxels_per_scene: voxels as f64 / n,
        generate_ms_per_scene: 1e3 * t_gen / n,
        generate_only_ms_per_scene: 1e3 * t_gen_only / n,
        zbuf_ms_per_scene: 1e3 * t_lab / n,
        zbuf_prepare_ms_per_scene: 1e3 * t_prep / n,
        zbuf_over_generate: t_lab / t_gen.max(1e-12),
        zbuf_fruit_directions_per_s: (fruits * K) as f64 / t_lab.max(1e-12),
        rays,
        triangles,
        ray_hits: hits,
        rays_per_s_merged_bvh: rays as f64 / t_merged.max(1e-12),
        rays_per_s_per_blade: rays as f64 / t_per.max(1e-12),
        rays_per_s_raster: rays as f64 / t_raster.max(1e-12),
        raster_deferred_fraction: deferred as f64 / answers.max(1) as f64,
        mesh_prepare_ms_per_scene: 1e3 * t_mesh / n,
        ortho_j0_raster_fd_per_s: fd / t_rc[0].max(1e-12),
        ortho_j0_parry_fd_per_s: fd / t_rc[1].max(1e-12),
        persp_j0_raster_fd_per_s: fd / t_rc[2].max(1e-12),
        persp_j0_parry_fd_per_s: fd / t_rc[3].max(1e-12),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bench_runs_small() {
        let r = run(&BenchOptions { scenes: 1, rays: 2500, blades: 10 }).unwrap();
        assert_eq!((r.rays, r.triangles), (2500, 10 * 1024));
        assert!(r.ray_hits > 0 && r.zbuf_fruit_directions_per_s > 0.0);
        assert!(r.rays_per_s_raster > 0.0 && r.ortho_j0_raster_fd_per_s > 0.0 && r.persp_j0_parry_fd_per_s > 0.0);
        assert!(!r.to_string().is_empty());
    }
}
