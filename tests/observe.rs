//! Observations: depth and noise on a plane, a hidden leaf, back-projection onto the meshes,
//! determinism across thread counts, resume, bad input, and the cameras.json round trip.

use nalgebra::Vector3;
use parry3d::math::Vec3;
use parry3d::query::PointQuery;
use parry3d::shape::Triangle;
use sgdor::cloud::{CloudConfig, sample_scene};
use sgdor::dataset::{GenerateOptions, generate_dataset, load_observation};
use sgdor::observe::camera::{CameraPreset, CameraSet, Intrinsics, View, ViewSource, look_at};
use sgdor::observe::fuse::back_project;
use sgdor::observe::noise::{FlyingPixels, NoiseConfig, measure, stereo_sigma};
use sgdor::observe::render::{NO_ORGAN, RenderScene, pixel_ray, render};
use sgdor::observe::run::{OBSERVATION_FORMAT, ObserveOptions, ObserveSettings, observe_dataset, observe_scene};
use sgdor::observe::segment::Segmentation;
use sgdor::observe::views::{AisleParams, ViewSet, aisle_views};
use sgdor::plant::mesh::{OrganMesh, grid_surface};
use sgdor::plant::{BladeShape, Organ, OrganClass, OrganParams, PlacementStats, PlantConfig, Scene, generate_scene};
use std::path::{Path, PathBuf};
use std::process::Command;

fn leaf_params() -> OrganParams {
    OrganParams::Leaf {
        shape: BladeShape::Ovate,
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
    }
}

/// A flat leaf in the plane y = `y`, spanning x in [x0, x1], z in [z0, z1] (a 9 × 9 grid).
fn wall(y: f32, x0: f32, x1: f32, z0: f32, z1: f32) -> OrganMesh {
    grid_surface(9, 9, |i, j| Vec3::new(x0 + (x1 - x0) * i as f32 / 8.0, y, z0 + (z1 - z0) * j as f32 / 8.0), |_| 1)
}

/// A scene of flat leaves (organ ids in order).
fn leaves(meshes: Vec<OrganMesh>) -> Scene {
    let organs = meshes
        .into_iter()
        .enumerate()
        .map(|(i, mesh)| Organ {
            id: i as u32,
            class: OrganClass::Leaf,
            plant: 0,
            parent: None,
            socket: mesh.vertices[0],
            skeleton: vec![mesh.centroid()],
            params: leaf_params(),
            mesh,
        })
        .collect();
    Scene { seed: 5, organs, stats: PlacementStats::default() }
}

/// A d405 view at `eye` looking at `target`.
fn view(eye: [f64; 3], target: [f64; 3]) -> View {
    let pose = look_at(Vector3::from(eye), Vector3::from(target), Vector3::z()).unwrap();
    let p = CameraPreset::D405;
    View { preset: Some(p), sensor: p.sensor(), pose, source: ViewSource::File { entry: 0 } }
}

fn settings(segmentation: Segmentation, noise: NoiseConfig) -> ObserveSettings {
    ObserveSettings {
        format: OBSERVATION_FORMAT.to_string(),
        camera: CameraPreset::D405,
        views: ViewSet { aisle: Some(AisleParams::default()), ..ViewSet::default() },
        noise,
        segmentation,
        voxel_size: 0.004,
        images: false,
    }
}

#[test]
fn plane_at_known_depth_gives_that_depth_and_the_model_sigma() {
    let z = 0.3;
    let scene = leaves(vec![wall(z as f32, -1.0, 1.0, -1.0, 2.0)]);
    let rs = RenderScene::new(&scene).unwrap();
    let v = view([0.0, 0.0, 0.5], [0.0, 1.0, 0.5]);
    let r = render(&rs, &v);
    let k = v.sensor.intrinsics;
    // The central 100 × 100 pixels: 10,000 samples at depth z (a fronto-parallel plane).
    let centre: Vec<usize> = (310..410).flat_map(|b| (590..690).map(move |a| b * k.width as usize + a)).collect();
    assert_eq!(centre.len(), 10_000);
    assert!(r.organ.iter().all(|o| *o == 0), "the plane fills the image");
    let exact = measure(&r, &rs, &v, &NoiseConfig { gaussian: false, ..NoiseConfig::default() }, 5, 0);
    for &px in &centre {
        assert!((exact[px] as f64 - z).abs() < 1e-6, "noise-free depth {} at pixel {px}", exact[px]);
    }
    let noisy = measure(&r, &rs, &v, &NoiseConfig::default(), 5, 0);
    let d: Vec<f64> = centre.iter().map(|&px| noisy[px] as f64).collect();
    let n = d.len() as f64;
    let mean = d.iter().sum::<f64>() / n;
    let sd = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let model = stereo_sigma(z, k.fx, v.sensor.baseline, 0.08);
    assert!((model - 0.3 * 0.3 * 0.08 / (k.fx * 0.018)).abs() < 1e-15);
    assert!((sd / model - 1.0).abs() < 0.05, "σ {sd:.3e} vs model {model:.3e}");
    assert!((mean - z).abs() < 4.0 * model / n.sqrt(), "mean {mean} vs {z}");
    // Seeded per view: the same seed and view give the same depths, another view others.
    assert_eq!(noisy, measure(&r, &rs, &v, &NoiseConfig::default(), 5, 0));
    assert_ne!(noisy, measure(&r, &rs, &v, &NoiseConfig::default(), 5, 1));
}

#[test]
fn range_and_incidence_limits_drop_pixels() {
    let rs_scene = leaves(vec![wall(0.6, -2.0, 2.0, -2.0, 3.0)]);
    let rs = RenderScene::new(&rs_scene).unwrap();
    // 0.6 m is beyond the D405's 0.5 m range: never measured.
    let v = view([0.0, 0.0, 0.5], [0.0, 1.0, 0.5]);
    let m = measure(&render(&rs, &v), &rs, &v, &NoiseConfig::default(), 1, 0);
    assert!(m.iter().all(|d| *d == 0.0));
    // Seen at 80° from its normal the plane gives no depth; at 60° it does.
    let plane = leaves(vec![wall(0.0, -3.0, 3.0, -3.0, 3.0)]);
    let rs = RenderScene::new(&plane).unwrap();
    let at = |deg: f64| {
        let a = deg.to_radians();
        let eye = [0.0, -0.3 * a.cos(), 0.0];
        let eye = [eye[0] - 0.3 * a.sin(), eye[1], eye[2]];
        let v = view(eye, [0.0, 0.0, 0.0]);
        let r = render(&rs, &v);
        let m = measure(&r, &rs, &v, &NoiseConfig::default(), 1, 0);
        let c = (v.sensor.intrinsics.height as usize / 2) * v.sensor.intrinsics.width as usize
            + v.sensor.intrinsics.width as usize / 2;
        (r.organ[c] == 0, m[c] > 0.0)
    };
    assert_eq!(at(60.0), (true, true));
    assert_eq!(at(80.0), (true, false));
}

#[test]
fn flying_pixels_mix_depths_at_depth_edges_only() {
    // The left half of the image sees a plane at 0.2 m, the right half one at 0.4 m.
    let scene = leaves(vec![wall(0.2, -1.0, 0.0, -1.0, 2.0), wall(0.4, -2.0, 2.0, -2.0, 3.0)]);
    let rs = RenderScene::new(&scene).unwrap();
    let v = view([0.0, 0.0, 0.5], [0.0, 1.0, 0.5]);
    let r = render(&rs, &v);
    let off = NoiseConfig { gaussian: false, ..NoiseConfig::default() };
    let on = NoiseConfig { flying_pixels: Some(FlyingPixels { probability: 1.0, edge_jump: 0.02 }), ..off.clone() };
    let (a, b) = (measure(&r, &rs, &v, &off, 3, 0), measure(&r, &rs, &v, &on, 3, 0));
    let w = v.sensor.intrinsics.width as usize;
    let mut mixed = 0;
    for px in 0..a.len() {
        // The two depths, to rounding (a ray's depth component is 1 within a few ulps).
        assert!((a[px] - 0.2).abs() < 1e-6 || (a[px] - 0.4).abs() < 1e-6, "pixel {px}: {}", a[px]);
        if a[px] != b[px] {
            let edge = [px.wrapping_sub(1), px + 1, px.wrapping_sub(w), px + w]
                .iter()
                .any(|&q| q < a.len() && r.organ[q] != r.organ[px]);
            assert!(edge && b[px] > 0.2 - 1e-6 && b[px] < 0.4 + 1e-6, "pixel {px}: {} → {}", a[px], b[px]);
            mixed += 1;
        }
    }
    // Both pixel columns beside the edge, 720 rows each.
    assert_eq!(mixed, 2 * 720);
}

#[test]
fn a_leaf_hidden_from_every_view_is_absent() {
    // Cameras at y = −0.2: the front leaf at depth 0.35 m, the small one behind it at 0.45 m
    // (inside the D405's range), covered from every camera.
    let front = wall(0.15, -0.6, 0.6, -0.1, 1.1);
    let hidden = wall(0.25, -0.05, 0.05, 0.45, 0.55);
    let views: Vec<View> =
        [-0.2, 0.0, 0.2].iter().flat_map(|&x| [0.3, 0.5, 0.7].map(move |z| view([x, -0.2, z], [x, 1.0, z]))).collect();
    let s = settings(Segmentation::Gt, NoiseConfig::default());
    let scene = leaves(vec![front.clone(), hidden.clone()]);
    let cloud = sample_scene(&scene, &CloudConfig::default());
    let obs = observe_scene(&scene, &cloud, views.clone(), &s).unwrap();
    assert!(obs.cloud.instance.contains(&0), "the front leaf is observed");
    assert!(!obs.cloud.instance.contains(&1), "the hidden leaf has no observed point");
    assert!(obs.mapping.instances.iter().all(|r| r.organ != 1));
    assert_eq!(obs.mapping.organs[1].seen_points, 0);
    assert!(obs.mapping.organs[0].seen_points > 0);
    // Control: without the front leaf the small one is seen.
    let alone = leaves(vec![wall(-5.0, 0.0, 0.01, 0.0, 0.01), hidden]);
    let cloud = sample_scene(&alone, &CloudConfig::default());
    let obs = observe_scene(&alone, &cloud, views, &s).unwrap();
    assert!(obs.cloud.instance.contains(&1));
    assert!(obs.mapping.organs[1].seen_points > 0);
}

#[test]
fn back_projected_noise_free_depths_land_on_the_hit_triangle() {
    let scene = generate_scene(&PlantConfig::default(), 3);
    let rs = RenderScene::new(&scene).unwrap();
    let views = aisle_views(&AisleParams::default(), &scene, CameraPreset::D405);
    let exact = NoiseConfig { gaussian: false, ..NoiseConfig::default() };
    let mut checked = 0usize;
    let mut worst = 0.0f64;
    for (i, v) in views.iter().enumerate().step_by(5) {
        let r = render(&rs, v);
        let m = measure(&r, &rs, v, &exact, scene.seed, i as u64);
        back_project(v, &m, |px, p| {
            if px % 3 != 0 {
                return;
            }
            let organ = r.organ[px];
            assert_ne!(organ, NO_ORGAN);
            let [a, b, c] = scene.organs[organ as usize].mesh.triangle(r.face[px] as usize);
            let q = Vec3::new(p.x as f32, p.y as f32, p.z as f32);
            let d = Triangle::new(a, b, c).distance_to_local_point(q, true) as f64;
            worst = worst.max(d);
            checked += 1;
        });
    }
    assert!(checked > 10_000, "{checked} points checked");
    assert!(worst <= 1e-5, "a back-projected point lies {worst:.2e} m from its triangle");
}

fn dataset(dir: &Path, scenes: u32) -> PathBuf {
    let out = dir.join("ds");
    generate_dataset(&GenerateOptions::new(out.clone(), scenes, 7)).unwrap();
    out
}

fn opts(dir: &Path, views: &str, segmentation: &str, images: bool) -> ObserveOptions {
    ObserveOptions {
        dir: dir.to_path_buf(),
        views: views.to_string(),
        camera: "d405".to_string(),
        segmentation: segmentation.to_string(),
        name: "obs".to_string(),
        config: None,
        images,
        split: sgdor::dataset::SplitChoice::All,
        progress: false,
    }
}

/// Every file under `dir`, relative path → bytes, sorted.
fn tree(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((p.strip_prefix(dir).unwrap().to_path_buf(), std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn same_bytes_whatever_the_threads_and_resume_completes() {
    let tmp = tempfile::tempdir().unwrap();
    let mut trees = Vec::new();
    for threads in [1, 2] {
        let d = dataset(&tmp.path().join(format!("t{threads}")), 2);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let r = pool.install(|| observe_dataset(&opts(&d, "aisle", "noisy", true))).unwrap();
        assert_eq!((r.observed, r.skipped), (2, 0));
        assert!(r.totals.points > 1000 && r.totals.views > 10);
        trees.push(tree(&d.join("scenes")));
        if threads == 2 {
            // A rerun skips both scenes; a scene without its marker is redone with the same bytes.
            let again = observe_dataset(&opts(&d, "aisle", "noisy", true)).unwrap();
            assert_eq!((again.observed, again.skipped), (0, 2));
            assert_eq!(again.totals, r.totals);
            std::fs::remove_file(d.join("scenes/00001/observed/obs/done.json")).unwrap();
            std::fs::remove_file(d.join("scenes/00001/observed/obs/cloud.ply")).unwrap();
            let resumed = observe_dataset(&opts(&d, "aisle", "noisy", true)).unwrap();
            assert_eq!((resumed.observed, resumed.skipped), (1, 1));
            assert_eq!(tree(&d.join("scenes")), trees[1]);
            // Other settings under the same name: an error, nothing changed.
            let e = observe_dataset(&opts(&d, "aisle", "gt", true)).unwrap_err().to_string();
            assert!(e.contains("other settings"), "{e}");
            assert_eq!(tree(&d.join("scenes")), trees[1]);
            // The reader.
            let o = load_observation(&d.join("scenes/00000"), "obs").unwrap();
            assert_eq!(o.settings.segmentation.name(), "noisy");
            assert!(!o.cloud.is_empty() && !o.cameras.views.is_empty());
            assert!(o.cloud.instance.windows(2).all(|w| w[0] <= w[1]));
            for r in &o.mapping.instances {
                let n = o.cloud.instance.iter().filter(|i| **i == r.instance).count();
                assert_eq!(n as u32, r.points);
            }
            assert!(load_observation(&d.join("scenes/00000"), "nope").is_err());
        }
    }
    assert_eq!(trees[0].len(), trees[1].len());
    assert!(trees[0].iter().any(|(p, _)| p.ends_with("0000_depth.png")));
    assert!(trees[0] == trees[1], "observations differ between 1 and 2 threads");
}

#[test]
fn query_views_face_their_fruit() {
    let tmp = tempfile::tempdir().unwrap();
    let d = dataset(tmp.path(), 1);
    // Queries with U ≥ 0.6 (fewer views than the default 0.3, for a quicker test).
    let file = tmp.path().join("q.toml");
    std::fs::write(&file, "[query]\nmin_union = 0.6\n").unwrap();
    let r = observe_dataset(&opts(&d, file.to_str().unwrap(), "gt", false)).unwrap();
    let o = load_observation(&d.join("scenes/00000"), "obs").unwrap();
    let file: sgdor::dataset::SceneFile =
        serde_json::from_slice(&std::fs::read(d.join("scenes/00000/scene.json")).unwrap()).unwrap();
    let labels = file.labels.unwrap();
    let queries: usize = labels.fruits.iter().map(|f| f.union.iter().filter(|u| **u as f64 >= 0.6).count()).sum();
    assert!(queries > 0);
    assert_eq!(o.cameras.views.len(), queries);
    assert_eq!(r.views as usize, queries);
    for (c, v) in o.cameras.views.iter().zip(o.cameras.to_views()) {
        let ViewSource::Query { fruit, .. } = c.source else { panic!("not a query view") };
        let f = labels.fruit(fruit).unwrap();
        let centre = nalgebra::Point3::from(Vector3::from(f.frame.origin.map(|x| x as f64)));
        let pc = v.pose.inverse_transform_point(&centre);
        let (u, w) = v.sensor.intrinsics.project(&pc).unwrap();
        assert!((u - v.sensor.intrinsics.cx).abs() < 1e-6 && (w - v.sensor.intrinsics.cy).abs() < 1e-6);
        assert!((pc.z - 0.4).abs() < 1e-6);
    }
}

fn sgdor(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_sgdor")).args(args).output().unwrap()
}

#[test]
fn bad_input_is_one_line_exit_2_and_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let d = dataset(tmp.path(), 1);
    let ds = d.to_str().unwrap();
    let before = tree(&d);
    let nonortho = tmp.path().join("skew.toml");
    std::fs::write(&nonortho, "[[view]]\nposition = [0, -0.5, 0.5]\nrotation = [[1, 0, 0], [0, 0, 1.1], [0, -1, 0]]\n")
        .unwrap();
    let empty = tmp.path().join("empty.toml");
    std::fs::write(&empty, "# no views\n").unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--camera", "d415"], "invalid value 'd415' for '--camera <CAMERA>' [possible values: d405, d435]"),
        (vec!["--views", nonortho.to_str().unwrap()], "field `view[0].rotation`: not a rotation"),
        (vec!["--views", empty.to_str().unwrap()], "empty view set"),
        (vec!["--views", "sideways"], "--views: `sideways` is not"),
        (
            vec!["--segmentation", "perfect"],
            "invalid value 'perfect' for '--segmentation <SEGMENTATION>' [possible values: gt, noisy]",
        ),
        (vec!["--name", "../x"], "--name:"),
    ];
    for (extra, want) in cases {
        let mut args = vec!["observe", ds];
        if !extra.contains(&"--name") {
            args.extend(["--name", "obs"]);
        }
        args.extend(&extra);
        let o = sgdor(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: not one line: {err}");
        assert!(err.starts_with("error: ") && err.contains(want), "{args:?}: {err}");
        assert_eq!(tree(&d), before, "{args:?} wrote something");
    }
}

#[test]
fn cameras_json_round_trips() {
    let scene = generate_scene(&PlantConfig::default(), 4);
    let mut views = aisle_views(&AisleParams::default(), &scene, CameraPreset::D405);
    views.push(view([0.123456789, -0.3, 0.777], [0.31, 0.2, 0.1]));
    let set = CameraSet::new(&views);
    let json = serde_json::to_string_pretty(&set).unwrap();
    let back: CameraSet = serde_json::from_str(&json).unwrap();
    // serde_json's default float parser is exact to within one ulp of f64 (it lacks the
    // `float_roundtrip` feature), so poses come back to 1e-15, everything else exactly.
    assert_eq!(back.views.len(), set.views.len());
    for (b, s) in back.views.iter().zip(&set.views) {
        assert_eq!((b.view, b.preset, b.sensor, &b.source), (s.view, s.preset, s.sensor, &s.source));
        let (pb, ps) = (&b.world_from_camera, &s.world_from_camera);
        for r in 0..3 {
            assert!((pb.translation[r] - ps.translation[r]).abs() <= 1e-15 * ps.translation[r].abs().max(1.0));
            for c in 0..3 {
                assert!((pb.rotation[r][c] - ps.rotation[r][c]).abs() <= 1e-15, "{r},{c}");
            }
        }
    }
    assert_eq!((back.format.as_str(), back.convention.as_str()), ("sgdor-cameras/1", "opencv"));
    let poses = back.to_views();
    for (b, v) in poses.iter().zip(&views) {
        assert!((b.pose.to_homogeneous() - v.pose.to_homogeneous()).abs().max() <= 1e-15);
    }
    // Written again, the file reads back to the same values (a fixed point).
    let again: CameraSet = serde_json::from_str(&serde_json::to_string_pretty(&back).unwrap()).unwrap();
    assert_eq!(CameraSet::new(&again.to_views()), again);
}

/// The renderer (depth-ordered organs, per-row candidate spans) gives every pixel the least
/// (time of impact, organ, face) over every triangle of the scene that parry's own ray–triangle
/// test hits before the far range: brute force over all triangles on a default scene, from
/// aisle poses at a reduced resolution (same field of view) and from a pose inside the canopy,
/// where leaves pass close and edge-on.
#[test]
fn rendered_pixels_are_the_nearest_parry_hit_over_every_triangle() {
    use parry3d::query::details::local_ray_intersection_with_triangle;
    let scene = generate_scene(&PlantConfig::default(), 4);
    let rs = RenderScene::new(&scene).unwrap();
    let p = CameraPreset::D405;
    let mut sensor = p.sensor();
    sensor.intrinsics = Intrinsics::from_fov(64, 40, 87.0, 58.0);
    // The three aisle views (at this resolution) that see the most plant.
    let mut aisle: Vec<(usize, View)> = aisle_views(&AisleParams::default(), &scene, p)
        .into_iter()
        .map(|mut v| {
            v.sensor = sensor;
            (render(&rs, &v).organ.iter().filter(|o| **o != NO_ORGAN).count(), v)
        })
        .collect();
    aisle.sort_by_key(|a| std::cmp::Reverse(a.0));
    let mut views: Vec<View> = aisle.into_iter().take(3).map(|(_, v)| v).collect();
    let fruit = scene.organs.iter().find(|o| o.class == OrganClass::Fruit).expect("a fruit");
    let (lo, hi) = fruit.mesh.bounds();
    let c = (lo + hi) * 0.5;
    let target = Vector3::new(c.x as f64, c.y as f64, c.z as f64);
    views.push(View {
        pose: look_at(target + Vector3::new(0.12, -0.15, 0.05), target, Vector3::z()).unwrap(),
        sensor,
        ..views[0].clone()
    });
    let mut hits = 0;
    for v in &views {
        let r = render(&rs, v);
        let limit = (v.sensor.max_range * (1.0 + 1e-4)) as f32;
        for b in 0..r.height {
            for a in 0..r.width {
                let ray = pixel_ray(v, a, b);
                let mut best: Option<(f32, u32, u32)> = None;
                for o in &scene.organs {
                    for f in 0..o.mesh.faces.len() {
                        let [ta, tb, tc] = o.mesh.triangle(f);
                        let Some(hit) = local_ray_intersection_with_triangle(ta, tb, tc, &ray) else { continue };
                        let cand = (hit.0.time_of_impact, o.id, f as u32);
                        if cand.0 < limit && best.is_none_or(|b| cand < b) {
                            best = Some(cand);
                        }
                    }
                }
                let px = (b * r.width + a) as usize;
                match best {
                    None => assert_eq!(r.organ[px], NO_ORGAN, "pixel ({a}, {b}) hit nothing"),
                    Some((toi, organ, face)) => {
                        hits += 1;
                        assert_eq!(
                            (r.depth[px].to_bits(), r.organ[px], r.face[px]),
                            (toi.to_bits(), organ, face),
                            "pixel ({a}, {b})"
                        );
                    }
                }
            }
        }
    }
    assert!(hits > 1_500, "only {hits} of {} pixels hit: the views miss the plants", 4 * 64 * 40);
}
