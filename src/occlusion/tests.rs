//! Tests of the labellers on hand-built scenes with known answers and on generated scenes.

use super::K;
use super::labels::{LabelParams, SceneLabels};
use super::zbuffer::label_zbuffer;
use crate::cloud::{CloudConfig, PointCloud, sample_scene};
use crate::plant::mesh::{OrganMesh, grid_surface, tube};
use crate::plant::{FruitShape, Organ, OrganClass, OrganParams, PlacementStats, PlantConfig, Scene, generate_scene};
use parry3d::math::Vec3;

pub(crate) const S: f32 = 0.004;
/// Direction index of local +y; with the stem on world +x of the fruit, local = world axes.
pub(crate) const K_PLUS_Y: usize = 2;
pub(crate) const K_MINUS_Y: usize = 3;

fn params_for(class: OrganClass) -> OrganParams {
    match class {
        OrganClass::Stem => OrganParams::Stem {
            height: 1.0,
            base_radius: 0.005,
            tip_radius: 0.005,
            curvature: 0.0,
            node_heights: vec![],
        },
        OrganClass::Leaf => OrganParams::Leaf {
            shape: crate::plant::BladeShape::Ovate,
            blade_length: 0.1,
            blade_width: 0.05,
            petiole_length: 0.0,
            petiole_radius: 0.0,
            azimuth_deg: 0.0,
            elevation_deg: 0.0,
            midrib_curvature_deg: 0.0,
            droop_deg: 0.0,
            twist_deg: 0.0,
            cupping: 0.0,
        },
        OrganClass::Peduncle => OrganParams::Peduncle { length: 0.0, radius: 0.0, azimuth_deg: 0.0 },
        OrganClass::Fruit => OrganParams::Fruit {
            shape: FruitShape::Blocky,
            height: 0.08,
            width: 0.08,
            lobes: 4,
            lobe_depth: 0.0,
            tilt_deg: 0.0,
        },
    }
}

/// A scene of hand-built organs: organ 0 is a vertical stem at world (0.3, 0, z), so every fruit
/// at x < 0.3, y = 0 gets the world axes as its frame.
pub(crate) fn synthetic_scene(rest: Vec<(OrganClass, OrganMesh)>) -> Scene {
    let axis: Vec<Vec3> = (0..=10).map(|i| Vec3::new(0.3, 0.0, i as f32 * 0.1)).collect();
    let stem_mesh = tube(&axis, &vec![0.005; axis.len()], 8, 0, true);
    let mut organs = vec![Organ {
        id: 0,
        class: OrganClass::Stem,
        plant: 0,
        parent: None,
        socket: axis[0],
        skeleton: axis,
        params: params_for(OrganClass::Stem),
        mesh: stem_mesh,
    }];
    for (class, mesh) in rest {
        let id = organs.len() as u32;
        organs.push(Organ {
            id,
            class,
            plant: 0,
            parent: Some(0),
            socket: mesh.vertices[0],
            skeleton: vec![mesh.centroid()],
            params: params_for(class),
            mesh,
        });
    }
    Scene { seed: 11, organs, stats: PlacementStats::default() }
}

/// A dense cloud: 60 samples per voxel face area leaves no voxel a surface crosses empty.
pub(crate) fn dense_cloud(scene: &Scene) -> PointCloud {
    sample_scene(scene, &CloudConfig { voxel_size: S as f64, samples_per_voxel_area: 60.0 })
}

/// Axis-aligned box surface `[lo, hi]`, six grid faces.
pub(crate) fn box_mesh(lo: Vec3, hi: Vec3) -> OrganMesh {
    let mut m = OrganMesh::default();
    let n = 9;
    let t = |i: usize| i as f32 / (n - 1) as f32;
    let lerp = |a: f32, b: f32, x: f32| a + (b - a) * x;
    for (axis, side) in [(0usize, lo.x), (0, hi.x), (1, lo.y), (1, hi.y), (2, lo.z), (2, hi.z)] {
        m.append(&grid_surface(
            n,
            n,
            |i, j| match axis {
                0 => Vec3::new(side, lerp(lo.y, hi.y, t(i)), lerp(lo.z, hi.z, t(j))),
                1 => Vec3::new(lerp(lo.x, hi.x, t(i)), side, lerp(lo.z, hi.z, t(j))),
                _ => Vec3::new(lerp(lo.x, hi.x, t(i)), lerp(lo.y, hi.y, t(j)), side),
            },
            |_| 0,
        ));
    }
    m
}

/// A flat rectangle in the plane y = `y`, spanning `x0..x1`, `z0..z1`.
pub(crate) fn leaf_xz(y: f32, x0: f32, x1: f32, z0: f32, z1: f32) -> OrganMesh {
    grid_surface(5, 5, |i, j| Vec3::new(x0 + (x1 - x0) * i as f32 / 4.0, y, z0 + (z1 - z0) * j as f32 / 4.0), |_| 1)
}

/// A UV sphere.
pub(crate) fn sphere_mesh(c: Vec3, r: f32) -> OrganMesh {
    let (rows, cols) = (49usize, 97usize);
    grid_surface(
        rows,
        cols,
        |i, j| {
            let th = std::f32::consts::PI * i as f32 / (rows - 1) as f32;
            let ph = std::f32::consts::TAU * j as f32 / (cols - 1) as f32;
            c + Vec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()) * r
        },
        |_| 0,
    )
}

/// The paper's Fig. 2 in voxel units: a box fruit whose +y silhouette is 20 × 20 pixels, leaf L1
/// (nearer the fruit) over columns 0..8 and L2 over columns 4..10, both over every row: potentials
/// 0.4 and 0.3, overlap 0.2, union 0.5, exclusives 0.2 and 0.1. No surface lies on a voxel face,
/// and every edge sits where its splats (at voxel centres or at stored points) reach only the
/// intended pixel centres: the box's side faces at ±9.55 s project 0.05 px from a pixel centre,
/// the leaf edges' stored points (edge-voxel means) 0.05 px. Returns (scene, fruit, L1, L2).
pub(crate) fn fig2_scene() -> (Scene, u32, u32, u32) {
    let zc = 125.0 * S; // z = 0.5, a voxel boundary, so rows 115..135 are whole voxels
    let h = 9.55 * S;
    let fruit = box_mesh(Vec3::new(-h, -h, zc - h), Vec3::new(h, h, zc + h));
    let l1 = leaf_xz(15.5 * S, -9.9 * S, -2.1 * S, zc - 12.1 * S, zc + 12.1 * S);
    let l2 = leaf_xz(25.5 * S, -5.9 * S, -0.1 * S, zc - 12.1 * S, zc + 12.1 * S);
    let scene = synthetic_scene(vec![(OrganClass::Fruit, fruit), (OrganClass::Leaf, l1), (OrganClass::Leaf, l2)]);
    (scene, 1, 2, 3)
}

pub(crate) fn leaf_row(labels: &SceneLabels, fruit: u32, leaf: u32) -> Option<&super::LeafLabels> {
    labels.fruit(fruit)?.candidates.iter().find(|l| l.leaf == leaf)
}

#[test]
fn fig2_two_overlapping_leaves_zbuf() {
    let (scene, f, l1, l2) = fig2_scene();
    let cloud = dense_cloud(&scene);
    let labels = label_zbuffer(&scene, &cloud, &LabelParams::new(S)).unwrap();
    let fl = labels.fruit(f).unwrap();
    let k = K_PLUS_Y;
    assert_eq!(fl.silhouette_px[k], 400);
    let (a, b) = (leaf_row(&labels, f, l1).unwrap(), leaf_row(&labels, f, l2).unwrap());
    assert!((a.potential[k] - 0.4).abs() <= 0.02, "{}", a.potential[k]);
    assert!((b.potential[k] - 0.3).abs() <= 0.02, "{}", b.potential[k]);
    assert!((fl.union[k] - 0.5).abs() <= 0.02, "{}", fl.union[k]);
    assert!((a.exclusive[k] - 0.2).abs() <= 0.02 && (b.exclusive[k] - 0.1).abs() <= 0.02);
    assert_eq!((a.mass[k], b.mass[k]), (a.potential[k], b.potential[k]));
    assert_eq!(fl.dominant[k], Some(l1));
    // Seen from behind (−y) the leaves are behind the fruit: nothing occludes.
    assert_eq!(fl.union[K_MINUS_Y], 0.0);
    assert_eq!((a.potential[K_MINUS_Y], b.potential[K_MINUS_Y]), (0.0, 0.0));
    assert_eq!(fl.dominant[K_MINUS_Y], None);
}

#[test]
fn leaf_behind_the_fruit_occludes_nothing_and_far_leaves_are_not_candidates() {
    let zc = 0.5;
    let fruit = sphere_mesh(Vec3::new(0.0, 0.0, zc), 0.03);
    let behind = leaf_xz(-0.0502, -0.05, 0.05, zc - 0.05, zc + 0.05);
    let far = leaf_xz(0.2502, -0.05, 0.05, zc - 0.05, zc + 0.05);
    let scene = synthetic_scene(vec![(OrganClass::Fruit, fruit), (OrganClass::Leaf, behind), (OrganClass::Leaf, far)]);
    let labels = label_zbuffer(&scene, &dense_cloud(&scene), &LabelParams::new(S)).unwrap();
    let fl = labels.fruit(1).unwrap();
    // The far leaf covers the whole disc from +y but is no candidate; it still counts for the union.
    assert_eq!(fl.candidates.iter().map(|l| l.leaf).collect::<Vec<_>>(), vec![2]);
    assert_eq!(fl.union[K_PLUS_Y], 1.0);
    assert_eq!(fl.dominant[K_PLUS_Y], None);
    let b = leaf_row(&labels, 1, 2).unwrap();
    assert_eq!(b.potential[K_PLUS_Y], 0.0);
    // From −y the near leaf covers everything and the far one is behind the fruit.
    assert_eq!(b.potential[K_MINUS_Y], 1.0);
    assert_eq!(b.exclusive[K_MINUS_Y], 1.0);
    assert_eq!(fl.union[K_MINUS_Y], 1.0);
    assert_eq!(fl.dominant[K_MINUS_Y], Some(2));
}

/// Analytic: a flat square over the quadrant x > 0, z > z_c in front of a sphere occludes a
/// quarter of its disc, within one pixel's worth (the leaf's two edges across the disc, one
/// pixel wide, over the disc's pixel area).
#[test]
fn square_leaf_occludes_the_covered_fraction_of_a_sphere() {
    let (zc, r) = (0.5f32, 0.03f32);
    let fruit = sphere_mesh(Vec3::new(0.0, 0.0, zc), r);
    // Edges at x = 0.0002, z = zc + 0.0002: inside voxels, close to the disc's axes.
    let leaf = leaf_xz(0.0502, 0.0002, 0.06, zc + 0.0002, zc + 0.06);
    let scene = synthetic_scene(vec![(OrganClass::Fruit, fruit), (OrganClass::Leaf, leaf)]);
    let labels = label_zbuffer(&scene, &dense_cloud(&scene), &LabelParams::new(S)).unwrap();
    let one_pixel = 2.0 * r * S / (std::f32::consts::PI * r * r);
    let p = leaf_row(&labels, 1, 2).unwrap().potential[K_PLUS_Y];
    assert!((p - 0.25).abs() <= one_pixel, "potential {p}, tolerance {one_pixel}");
    let fl = labels.fruit(1).unwrap();
    assert_eq!(fl.union[K_PLUS_Y], p);
    // Silhouette ≈ disc area in pixels (radius 7.5 px), dilated by under one splat radius.
    let px = fl.silhouette_px[K_PLUS_Y] as f32;
    let disc = std::f32::consts::PI * (r / S) * (r / S);
    assert!(px > disc && px < std::f32::consts::PI * (r / S + 1.0).powi(2), "{px} vs {disc}");
}

pub(crate) fn generated(seed: u64) -> (Scene, PointCloud) {
    let scene = generate_scene(&PlantConfig::default(), seed);
    let cloud = sample_scene(&scene, &CloudConfig::default());
    (scene, cloud)
}

/// Checks the invariants of raw (ungated) labels of any variant. `all_candidates`: every leaf
/// of the scene is a candidate, so the union (which counts every leaf) is bounded by Σ potential;
/// with the 0.2 m radius a non-candidate leaf can add union no potential row sees.
pub(crate) fn check_invariants(labels: &SceneLabels, all_candidates: bool) {
    let tol = 2e-6; // rounding of stored fractions to 1e-6
    for f in &labels.fruits {
        for k in 0..K {
            let u = f.union[k];
            assert!((0.0..=1.0).contains(&u) && (0.0..=1.0).contains(&f.union_all[k]), "fruit {} k {k}", f.fruit);
            assert!(u <= f.union_all[k] + tol, "fruit {} k {k}: union {u} > union_all", f.fruit);
            let (mut sum_x, mut sum_p, mut max_p) = (0.0f32, 0.0f32, 0.0f32);
            for l in &f.candidates {
                for x in [l.potential[k], l.exclusive[k], l.mass[k]] {
                    assert!((0.0..=1.0).contains(&x));
                }
                assert!(l.mass[k] <= l.potential[k] + tol);
                // An exclusive pixel has the leaf as its only (so first) leaf layer.
                assert!(l.exclusive[k] <= l.mass[k] + tol);
                sum_x += l.exclusive[k];
                sum_p += l.potential[k];
                max_p = max_p.max(l.potential[k]);
            }
            let slack = tol * (f.candidates.len() as f32 + 1.0);
            assert!(u + tol >= max_p, "fruit {} k {k}: union {u} < max potential {max_p}", f.fruit);
            assert!(sum_x <= u + slack, "fruit {} k {k}: Σ exclusive {sum_x} > union {u}", f.fruit);
            if all_candidates {
                assert!(u <= sum_p + slack, "fruit {} k {k}: union {u} > Σ potential {sum_p}", f.fruit);
            }
        }
    }
}

/// Raw parameters with every leaf of the scene a candidate.
pub(crate) fn all_leaves_raw() -> LabelParams {
    LabelParams { candidate_radius: 1e3, ..LabelParams::raw(S) }
}

#[test]
fn zbuf_invariants_on_generated_scenes() {
    for seed in [1u64, 2, 3] {
        let (scene, cloud) = generated(seed);
        let raw = label_zbuffer(&scene, &cloud, &LabelParams::raw(S)).unwrap();
        assert!(!raw.fruits.is_empty());
        check_invariants(&raw, false);
        check_invariants(&label_zbuffer(&scene, &cloud, &all_leaves_raw()).unwrap(), true);
        // Some occlusion exists, and the gated labels keep exclusive raw and zero small values.
        assert!(raw.fruits.iter().any(|f| f.union.iter().any(|u| *u > 0.3)));
        let gated = label_zbuffer(&scene, &cloud, &LabelParams::new(S)).unwrap();
        for (g, r) in gated.fruits.iter().zip(&raw.fruits) {
            assert_eq!(g.union, r.union);
            for (gl, rl) in g.candidates.iter().zip(&r.candidates) {
                assert_eq!(gl.exclusive, rl.exclusive);
                for k in 0..K {
                    let expect = if rl.potential[k] < 0.02 { 0.0 } else { rl.potential[k] };
                    assert_eq!(gl.potential[k], expect);
                }
            }
        }
    }
}

#[test]
fn zbuf_is_deterministic_and_serialises() {
    let (scene, cloud) = generated(4);
    let a = label_zbuffer(&scene, &cloud, &LabelParams::new(S)).unwrap();
    let b = label_zbuffer(&scene, &cloud, &LabelParams::new(S)).unwrap();
    assert_eq!(a, b);
    let json = serde_json::to_string(&a).unwrap();
    let back: SceneLabels = serde_json::from_str(&json).unwrap();
    assert_eq!(back, a);
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let (scene, mut cloud) = generated(1);
    assert!(label_zbuffer(&scene, &cloud, &LabelParams::new(0.0)).is_err());
    cloud.instance[0] = 100_000;
    assert!(label_zbuffer(&scene, &cloud, &LabelParams::new(S)).is_err());
    cloud.instance.pop();
    assert!(label_zbuffer(&scene, &cloud, &LabelParams::new(S)).is_err());
}

use super::labels::LabelVariant;
use super::raycast::label_raycast;

#[test]
fn fig2_two_overlapping_leaves_ortho_exact() {
    let (scene, f, l1, l2) = fig2_scene();
    let labels = label_raycast(&scene, LabelVariant::OrthoJ0, &LabelParams::new(S)).unwrap();
    let fl = labels.fruit(f).unwrap();
    let k = K_PLUS_Y;
    assert_eq!(fl.silhouette_px[k], 400);
    let (a, b) = (leaf_row(&labels, f, l1).unwrap(), leaf_row(&labels, f, l2).unwrap());
    assert_eq!((a.potential[k], b.potential[k], fl.union[k]), (0.4, 0.3, 0.5));
    assert_eq!((a.exclusive[k], b.exclusive[k]), (0.2, 0.1));
    assert_eq!(fl.dominant[k], Some(l1));
    assert_eq!(fl.union[K_MINUS_Y], 0.0);
    // The perspective camera sees the nearer L2 larger, but the union still lies near 0.5.
    let p = label_raycast(&scene, LabelVariant::PerspJ0, &LabelParams::new(S)).unwrap();
    let pf = p.fruit(f).unwrap();
    assert!((pf.union[k] - 0.5).abs() < 0.1, "{}", pf.union[k]);
    assert_eq!(pf.union[K_MINUS_Y], 0.0);
}

#[test]
fn raycast_square_leaf_and_behind_leaf() {
    let (zc, r) = (0.5f32, 0.03f32);
    let fruit = sphere_mesh(Vec3::new(0.0, 0.0, zc), r);
    let leaf = leaf_xz(0.0502, 0.0002, 0.06, zc + 0.0002, zc + 0.06);
    let behind = leaf_xz(-0.0502, -0.05, 0.05, zc - 0.05, zc + 0.05);
    let scene = synthetic_scene(vec![(OrganClass::Fruit, fruit), (OrganClass::Leaf, leaf), (OrganClass::Leaf, behind)]);
    let one_pixel = 2.0 * r * S / (std::f32::consts::PI * r * r);
    for v in [LabelVariant::OrthoJ0, LabelVariant::OrthoJ1, LabelVariant::PerspJ0, LabelVariant::PerspJ1] {
        let labels = label_raycast(&scene, v, &LabelParams::new(S)).unwrap();
        let p = leaf_row(&labels, 1, 2).unwrap().potential[K_PLUS_Y];
        // Jitter moves the leaf's edges across the disc by up to tan 5° · 5 cm ≈ 4 mm.
        let tol = if v.jittered() { 3.0 * one_pixel } else { one_pixel };
        assert!((p - 0.25).abs() <= tol, "{v}: potential {p}");
        assert_eq!(leaf_row(&labels, 1, 3).unwrap().potential[K_PLUS_Y], 0.0, "{v}");
        assert_eq!(leaf_row(&labels, 1, 3).unwrap().potential[K_MINUS_Y], 1.0, "{v}");
    }
}

#[test]
fn raycast_invariants_and_determinism_on_generated_scenes() {
    let (scene, _) = generated(2);
    for v in [LabelVariant::OrthoJ0, LabelVariant::PerspJ1] {
        let raw = label_raycast(&scene, v, &all_leaves_raw()).unwrap();
        check_invariants(&raw, true);
        check_invariants(&label_raycast(&scene, v, &LabelParams::raw(S)).unwrap(), false);
        assert_eq!(raw, label_raycast(&scene, v, &all_leaves_raw()).unwrap());
    }
}

/// Agreement of the z-buffer with orthographic rays through the same pixel grid: union within
/// 0.05 on average, and the same dominant occluder in ≥ 80 % of the ranking queries (docs/design.md#metrics:
/// every (i, k) with Σ_j m_ijk > 0, taken from the z-buffer labels as the reference).
pub(crate) fn agreement(seeds: &[u64]) -> super::agreement::Agreement {
    let mut a = super::agreement::Agreement::default();
    for &seed in seeds {
        let (scene, cloud) = generated(seed);
        let z = label_zbuffer(&scene, &cloud, &LabelParams::new(S)).unwrap();
        let o = label_raycast(&scene, LabelVariant::OrthoJ0, &LabelParams::new(S)).unwrap();
        a.add(&z, &o).unwrap();
    }
    a
}

#[test]
fn zbuf_agrees_with_ortho_rays() {
    // 20 scenes (≈4 s in release): the first 3 alone sit at 0.7997, the threshold's edge, so a
    // smaller sample would decide the test by chance. Disagreement is mostly thin petioles, which
    // the splat discs widen to ≥ 1.7 px, giving a leaf mass ≥ eps that the rays do not see.
    let seeds: Vec<u64> = (1..=20).collect();
    let a = agreement(&seeds);
    let (mae, dom, queries) = (a.mean_abs_union_diff(), a.dominant_agreement(), a.queries);
    assert!(queries > 1000, "{queries}");
    assert!(mae < 0.05, "mean |ΔU| {mae}");
    assert!(dom >= 0.8, "dominant agreement {dom}");
}

// ---- Rasteriser (default engine) against parry (reference) ----

use super::raycast::{Engine, MeshScene, label_raycast_with, variant_pixels};

const RAY_VARIANTS: [LabelVariant; 4] =
    [LabelVariant::OrthoJ0, LabelVariant::OrthoJ1, LabelVariant::PerspJ0, LabelVariant::PerspJ1];

/// Every silhouette pixel of every fruit-direction: the same pixels, the same occluders in the
/// same order, the same depths to the bit. Returns (pixels, occluder hits) compared.
fn assert_engines_agree(scene: &Scene, v: LabelVariant, params: &LabelParams) -> (usize, usize) {
    let ms = MeshScene::new(scene).unwrap();
    let r = variant_pixels(scene, &ms, v, params, Engine::Raster).unwrap();
    let p = variant_pixels(scene, &ms, v, params, Engine::Parry).unwrap();
    assert_eq!(r.len(), p.len());
    let (mut px, mut hits) = (0, 0);
    for ((rk, rp), (pk, pp)) in r.iter().zip(&p) {
        assert_eq!(rk, pk);
        let rs: Vec<_> = rp.iter().map(|(a, _)| *a).collect();
        let ps: Vec<_> = pp.iter().map(|(a, _)| *a).collect();
        assert_eq!(rs, ps, "{v} fruit-direction {rk:?}: silhouettes differ");
        for ((a, rh), (_, ph)) in rp.iter().zip(pp) {
            let rh: Vec<_> = rh.iter().map(|h| (h.organ, h.dist.to_bits())).collect();
            let ph: Vec<_> = ph.iter().map(|h| (h.organ, h.dist.to_bits())).collect();
            assert_eq!(rh, ph, "{v} fruit-direction {rk:?} pixel {a:?}");
            hits += rh.len();
        }
        px += rp.len();
    }
    (px, hits)
}

#[test]
fn raster_equals_parry_on_generated_scenes_every_variant() {
    for seed in [1u64, 2, 3] {
        let (scene, _) = generated(seed);
        for v in RAY_VARIANTS {
            let (px, hits) = assert_engines_agree(&scene, v, &LabelParams::new(S));
            assert!(px > 10_000 && hits > 1_000, "seed {seed} {v}: {px} pixels, {hits} hits");
            let r = label_raycast_with(&scene, v, &LabelParams::new(S), Engine::Raster).unwrap();
            let p = label_raycast_with(&scene, v, &LabelParams::new(S), Engine::Parry).unwrap();
            assert_eq!(r, p, "seed {seed} {v}");
        }
    }
}

#[test]
fn raster_is_the_default_and_deterministic_across_thread_counts() {
    let (scene, _) = generated(5);
    for v in [LabelVariant::OrthoJ1, LabelVariant::PerspJ0] {
        let a = label_raycast(&scene, v, &LabelParams::new(S)).unwrap();
        assert_eq!(a, label_raycast_with(&scene, v, &LabelParams::new(S), Engine::Raster).unwrap());
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let one = pool.install(|| label_raycast(&scene, v, &LabelParams::new(S)).unwrap());
        assert_eq!(a, one, "{v}");
        assert_eq!(a, label_raycast(&scene, v, &LabelParams::new(S)).unwrap());
    }
}

/// A square leaf whose corners and diagonal lie exactly on pixel centres of the +y view
/// (u = −x, v = z; pixel centres at x = −(a+½)s, z = (b+½)s, reproduced with the same f32
/// operations). Both engines agree on every pixel: all 49 interior centres, the 7 interior
/// centres on the shared diagonal counted once per pixel, and of the 32 outline centres only
/// those parry keeps — its BVH slab test drops boxes whose face plane holds a ray with a zero
/// direction component (0 · ∞ = NaN), which the rasteriser reproduces by handing hits near box
/// faces to parry (the rasteriser alone keeps all 81: `raster::tests`).
#[test]
fn pixel_centres_exactly_on_edges_match_parry() {
    let (zc, r) = (0.5f32, 0.03f32);
    let fruit = sphere_mesh(Vec3::new(0.0, 0.0, zc), r);
    let (a0, a1, b0, b1) = (-5i32, 3i32, 120i32, 128i32);
    let x = |a: i32| -((a as f32 + 0.5) * S);
    let z = |b: i32| (b as f32 + 0.5) * S;
    let leaf = OrganMesh {
        vertices: vec![
            Vec3::new(x(a0), 0.05, z(b0)),
            Vec3::new(x(a1), 0.05, z(b0)),
            Vec3::new(x(a1), 0.05, z(b1)),
            Vec3::new(x(a0), 0.05, z(b1)),
        ],
        faces: vec![[0, 1, 2], [0, 2, 3]],
        parts: vec![1, 1],
    };
    let scene = synthetic_scene(vec![(OrganClass::Fruit, fruit), (OrganClass::Leaf, leaf)]);
    let ms = MeshScene::new(&scene).unwrap();
    for v in [LabelVariant::OrthoJ0, LabelVariant::PerspJ0] {
        assert_engines_agree(&scene, v, &LabelParams::new(S));
    }
    let pix = variant_pixels(&scene, &ms, LabelVariant::OrthoJ0, &LabelParams::new(S), Engine::Raster).unwrap();
    let (_, plus_y) = pix.iter().find(|((f, k), _)| *f == 1 && *k == K_PLUS_Y).unwrap();
    let covered: Vec<(i32, i32)> =
        plus_y.iter().filter(|(_, h)| h.iter().any(|h| h.organ == 2)).map(|(p, _)| *p).collect();
    let on_outline = covered.iter().filter(|(a, b)| *a == a0 || *a == a1 || *b == b0 || *b == b1).count();
    let on_diagonal = covered.iter().filter(|(a, b)| a - a0 == b - b0).count();
    let interior = covered.len() - on_outline;
    let diagonal_interior = covered.iter().filter(|(a, b)| a - a0 == b - b0 && *a != a0 && *a != a1).count();
    assert_eq!((interior, diagonal_interior), (49, 7), "{covered:?}");
    assert!(on_outline < 32 && on_diagonal >= 7, "{on_outline} {on_diagonal}");
    assert!(plus_y.iter().all(|(_, h)| h.iter().filter(|h| h.organ == 2).count() <= 1));
}

/// A pinhole view with a leaf triangle that crosses the camera plane (two vertices behind the
/// eye, one in front; it crosses the optical axis 5 cm in front of the camera) and one wholly
/// behind the camera: the near-plane clip keeps exactly parry's pixels.
#[test]
fn pinhole_triangle_partly_behind_the_camera_matches_parry() {
    let zc = 0.5f32;
    let fruit = sphere_mesh(Vec3::new(0.0, 0.0, zc), 0.03);
    // The +y camera sits at (0, 0.4, zc); camera depth = 0.4 − y.
    let tri = |p: [Vec3; 3]| OrganMesh { vertices: p.to_vec(), faces: vec![[0, 1, 2]], parts: vec![1] };
    let crossing =
        tri([Vec3::new(0.0, 0.5, zc - 0.05), Vec3::new(0.1, 0.5, zc - 0.05), Vec3::new(0.0, 0.2, zc + 0.05)]);
    let behind =
        tri([Vec3::new(-0.05, 0.6, zc - 0.05), Vec3::new(0.05, 0.6, zc - 0.05), Vec3::new(0.0, 0.7, zc + 0.05)]);
    let scene =
        synthetic_scene(vec![(OrganClass::Fruit, fruit), (OrganClass::Leaf, crossing), (OrganClass::Leaf, behind)]);
    let params = LabelParams { candidate_radius: 1.0, ..LabelParams::raw(S) };
    for v in RAY_VARIANTS {
        assert_engines_agree(&scene, v, &params);
    }
    let p = label_raycast(&scene, LabelVariant::PerspJ0, &params).unwrap();
    let fl = p.fruit(1).unwrap();
    let (crossing, behind) = (leaf_row(&p, 1, 2).unwrap(), leaf_row(&p, 1, 3).unwrap());
    // The crossing triangle covers the view on one side of its edge x = 0 (through the axis).
    let c = crossing.potential[K_PLUS_Y];
    assert!(c > 0.2 && c < 0.8, "{c}");
    assert_eq!(behind.potential[K_PLUS_Y], 0.0);
    assert_eq!(fl.union[K_PLUS_Y], c);
    // Orthographic rays have no camera plane: both triangles lie in front of the fruit there.
    let o = label_raycast(&scene, LabelVariant::OrthoJ0, &params).unwrap();
    assert!(leaf_row(&o, 1, 3).unwrap().potential[K_PLUS_Y] > 0.0);
}
