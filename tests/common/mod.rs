//! Fixtures shared by the integration tests (`mod common;` in tests/integration.rs, `use crate::common` in each test module).
#![allow(dead_code)]

use parry3d::math::Vec3;
use sgdor::cloud::PointCloud;
use sgdor::cloud::ply::cloud_to_ply_bytes;
use sgdor::cloud::{CloudConfig, sample_scene};
use sgdor::dataset::{GenerateOptions, generate_dataset};
use sgdor::graph::nodes::instance_indices;
use sgdor::observe::NoiseConfig;
use sgdor::observe::camera::{CameraPreset, CameraSet};
use sgdor::observe::run::{
    MAPPING_FORMAT, OBSERVATION_FORMAT, ObservationMapping, ObservationSummary, ObserveSettings, SUMMARY_FORMAT,
    observation_dir,
};
use sgdor::observe::segment::{InstanceRecord, Segmentation};
use sgdor::observe::views::{AisleParams, ViewSet};
use sgdor::occlusion::{LabelParams, label_zbuffer};
use sgdor::plant::builders::{self, FruitShapeParams, LeafShapeParams};
use sgdor::plant::{BladeShape, FruitShape, Organ, OrganClass, OrganParams, PlacementStats, Scene};
use sgdor::sim::measure::{Render, Renderer};
use sgdor::sim::push::{PushParams, PushPlan, plan_push};
use sgdor::sim::{PhysicsOptions, Robot, SimScene, TrialRun};
use std::path::{Path, PathBuf};
use std::process::Command;

/// A stem, one fruit on a peduncle and one leaf hanging over the fruit.
pub fn one_leaf_scene() -> Scene {
    let stem = builders::stem(Vec3::ZERO, 1.0, 0.008, 0.004, 0.0, 0.0, 1.0, Vec3::ZERO);
    let (ped_socket, _) = builders::stem_point_at_height(&stem.axis, &stem.radii, 0.5);
    let out = Vec3::X;
    let ped_socket = ped_socket + out * 0.0064;
    let (ped_mesh, ped_curve, ped_len) = builders::peduncle(ped_socket, out, 0.08, 0.012, 0.012, 0.003);
    let top = *ped_curve.last().unwrap();
    let fp = FruitShapeParams {
        shape: FruitShape::Blocky,
        height: 0.08,
        width: 0.075,
        lobes: 4,
        lobe_depth: 0.05,
        lobe_phase: 0.0,
    };
    let fruit_mesh = builders::fruit(top, -Vec3::Z, &fp);
    let (leaf_socket_axis, r) = builders::stem_point_at_height(&stem.axis, &stem.radii, 0.62);
    let az = 0.15f32;
    let leaf_socket = leaf_socket_axis + Vec3::new(az.cos(), az.sin(), 0.0) * (0.8 * r);
    let lp = LeafShapeParams {
        shape: BladeShape::Ovate,
        blade_length: 0.12,
        blade_width: 0.05,
        petiole_length: 0.06,
        petiole_radius: 0.0015,
        azimuth: az,
        elevation: 0.2,
        midrib_curvature: 0.5,
        droop: 0.5,
        twist: 0.0,
        cupping: 0.05,
    };
    let (leaf_mesh, leaf_skel) = builders::leaf(leaf_socket, &lp);
    let organs = vec![
        Organ {
            id: 0,
            class: OrganClass::Stem,
            plant: 0,
            parent: None,
            socket: Vec3::ZERO,
            skeleton: stem.axis.clone(),
            params: OrganParams::Stem {
                height: 1.0,
                base_radius: 0.008,
                tip_radius: 0.004,
                curvature: 0.0,
                node_heights: vec![0.5, 0.62],
            },
            mesh: stem.mesh,
        },
        Organ {
            id: 1,
            class: OrganClass::Peduncle,
            plant: 0,
            parent: Some(0),
            socket: ped_socket,
            skeleton: ped_curve,
            params: OrganParams::Peduncle { length: ped_len as f64, radius: 0.003, azimuth_deg: 0.0 },
            mesh: ped_mesh,
        },
        Organ {
            id: 2,
            class: OrganClass::Fruit,
            plant: 0,
            parent: Some(1),
            socket: top,
            skeleton: vec![top, top - Vec3::Z * 0.08],
            params: OrganParams::Fruit {
                shape: FruitShape::Blocky,
                height: 0.08,
                width: 0.075,
                lobes: 4,
                lobe_depth: 0.05,
                tilt_deg: 0.0,
            },
            mesh: fruit_mesh,
        },
        Organ {
            id: 3,
            class: OrganClass::Leaf,
            plant: 0,
            parent: Some(0),
            socket: leaf_socket,
            skeleton: leaf_skel,
            params: OrganParams::Leaf {
                shape: BladeShape::Ovate,
                blade_length: 0.12,
                blade_width: 0.05,
                petiole_length: 0.06,
                petiole_radius: 0.0015,
                azimuth_deg: az.to_degrees() as f64,
                elevation_deg: 0.2f64.to_degrees(),
                midrib_curvature_deg: 0.5f64.to_degrees(),
                droop_deg: 0.5f64.to_degrees(),
                twist_deg: 0.0,
                cupping: 0.05,
            },
            mesh: leaf_mesh,
        },
    ];
    Scene { seed: 42, organs, stats: PlacementStats::default() }
}

/// Generates a labelled dataset of `scenes` default scenes into `dir/ds`.
pub fn dataset(dir: &Path, scenes: u32, seed: u64) -> PathBuf {
    let out = dir.join("ds");
    generate_dataset(&GenerateOptions::new(out.clone(), scenes, seed)).unwrap();
    out
}

/// Runs the `sgdor` binary.
pub fn sgdor(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_sgdor")).args(args).output().expect("run sgdor")
}

/// A run's standard error as text.
pub fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// All files under `dir` as (relative path, bytes), sorted.
pub fn tree(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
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

/// Fruit and leaf ids of [`one_leaf_scene`].
pub const ONE_LEAF_FRUIT: u32 = 2;
/// The leaf of [`one_leaf_scene`].
pub const ONE_LEAF: u32 = 3;

/// The single-leaf push: the settled Rapier scene, its renderer, the settled render along the
/// direction in which the leaf hides most of the fruit, and the plan every backend pushes.
pub struct OneLeafCase {
    pub sim: SimScene,
    pub robot: Robot,
    pub renderer: Renderer,
    pub before: Render,
    pub plan: PushPlan,
    pub d: Vec3,
    pub params: PushParams,
}

/// Builds the single-leaf push case of a scene shaped like [`one_leaf_scene`] (fruit 2, leaf 3).
pub fn one_leaf_case(scene: &Scene) -> OneLeafCase {
    let cfg = CloudConfig::default();
    let cloud = sample_scene(scene, &cfg);
    let labels = label_zbuffer(scene, &cloud, &LabelParams::new(0.004)).unwrap();
    let f = &labels.fruits[0];
    let leaf = &f.candidates[0];
    assert_eq!(leaf.leaf, ONE_LEAF);
    let k = (0..18).max_by(|&a, &b| leaf.exclusive[a].total_cmp(&leaf.exclusive[b])).unwrap();
    let robot = Robot::finger().unwrap();
    let sim = SimScene::build(scene, &robot, &PhysicsOptions::default()).unwrap();
    let renderer = Renderer::new(&sim, &robot, &cfg);
    let d = f.frame.direction(k);
    let before = renderer.render(&sim, &sim.world, ONE_LEAF_FRUIT, d, None).unwrap();
    let params = PushParams { primitive: sgdor::sim::Primitive::Sweep, ..PushParams::default() };
    let plan =
        plan_push(&renderer, &before, ONE_LEAF_FRUIT, d, ONE_LEAF, &robot, &params).expect("the leaf is in view");
    OneLeafCase { sim, robot, renderer, before, plan, d, params }
}

impl OneLeafCase {
    /// Gain of a finished push: settled U minus U re-rendered with the run's posed organs.
    pub fn gain(&self, run: &TrialRun) -> f64 {
        let after =
            self.renderer.render_posed(&self.sim, &run.posed, ONE_LEAF_FRUIT, self.d, Some(run.robot_pose)).unwrap();
        self.before.union() - after.union()
    }
}

/// Writes observation `name` of a scene folder by hand: `cloud` as the observed cloud, each
/// instance mapped to `organ_of(instance)`.
pub fn write_observation(scene_dir: &Path, name: &str, cloud: &PointCloud, organ_of: &dyn Fn(u32) -> u32) {
    let dir = observation_dir(scene_dir, name);
    std::fs::create_dir_all(&dir).unwrap();
    let settings = ObserveSettings {
        format: OBSERVATION_FORMAT.to_string(),
        camera: CameraPreset::D405,
        views: ViewSet { aisle: Some(AisleParams::default()), ..ViewSet::default() },
        noise: NoiseConfig::default(),
        segmentation: Segmentation::Gt,
        voxel_size: 0.004,
        images: false,
    };
    let instances = instance_indices(cloud)
        .into_iter()
        .map(|(i, idx)| InstanceRecord {
            instance: i,
            organ: organ_of(i),
            class: cloud.class[idx[0]],
            points: idx.len() as u32,
            organs: vec![[organ_of(i), idx.len() as u32]],
        })
        .collect();
    let mapping = ObservationMapping {
        format: MAPPING_FORMAT.to_string(),
        segmentation: "gt".into(),
        instances,
        organs: Vec::new(),
    };
    std::fs::write(dir.join("settings.json"), serde_json::to_vec(&settings).unwrap()).unwrap();
    std::fs::write(dir.join("cameras.json"), serde_json::to_vec(&CameraSet::new(&[])).unwrap()).unwrap();
    std::fs::write(dir.join("mapping.json"), serde_json::to_vec(&mapping).unwrap()).unwrap();
    std::fs::write(dir.join("cloud.ply"), cloud_to_ply_bytes(cloud).unwrap()).unwrap();
    let done = ObservationSummary { format: SUMMARY_FORMAT.to_string(), ..Default::default() };
    std::fs::write(dir.join("done.json"), serde_json::to_vec(&done).unwrap()).unwrap();
}

/// The cloud without the points of `organ`.
pub fn without(cloud: &PointCloud, organ: u32) -> PointCloud {
    let mut out = PointCloud::default();
    for i in 0..cloud.len() {
        if cloud.instance[i] != organ {
            out.points.push(cloud.points[i]);
            out.instance.push(cloud.instance[i]);
            out.class.push(cloud.class[i]);
            out.shoot.push(cloud.shoot[i]);
        }
    }
    out
}

/// A settled dataset scene with its first query (union ≥ 0.3) that has two candidate leaves to
/// push: the cumulative-push fixtures of every engine.
pub struct TwoLeafQuery {
    /// Scene index in the dataset.
    pub index: u32,
    pub sim: SimScene,
    pub renderer: Renderer,
    pub fruit: u32,
    /// The two leaves with their settled plans, in candidate order.
    pub plans: [(u32, PushPlan); 2],
}

/// [`TwoLeafQuery`] of every scene of `ds` that has one (default physics, `params`' planner).
pub fn two_leaf_queries(ds: &Path, robot: &Robot, params: &PushParams) -> Vec<TwoLeafQuery> {
    let cloud = sgdor::dataset::manifest::read_manifest(ds).unwrap().config.cloud;
    let scenes = std::fs::read_dir(ds.join("scenes")).unwrap().count() as u32;
    (0..scenes)
        .filter_map(|index| {
            let dir = ds.join("scenes").join(sgdor::dataset::scene_dir_name(index));
            let loaded = sgdor::dataset::load_scene(&dir).unwrap();
            let labels =
                sgdor::dataset::scene_file::read_labels(&dir, &loaded.file, sgdor::occlusion::LabelVariant::Zbuf)
                    .unwrap();
            let sim = SimScene::build(&loaded.scene, robot, &PhysicsOptions::default()).unwrap();
            let renderer = Renderer::new(&sim, robot, &cloud);
            let (fruit, plans) =
                labels.fruits.iter().flat_map(|f| (0..sgdor::occlusion::K).map(move |k| (f, k))).find_map(
                    |(f, k)| {
                        let d = f.frame.direction(k);
                        let before = renderer.render(&sim, &sim.world, f.fruit, d, None).ok()?;
                        let plans: Vec<(u32, PushPlan)> = f
                            .candidates
                            .iter()
                            .filter_map(|c| {
                                plan_push(&renderer, &before, f.fruit, d, c.leaf, robot, params).map(|p| (c.leaf, p))
                            })
                            .take(2)
                            .collect();
                        (f.union[k] >= 0.3 && plans.len() == 2).then(|| (f.fruit, [plans[0], plans[1]]))
                    },
                )?;
            Some(TwoLeafQuery { index, sim, renderer, fruit, plans })
        })
        .collect()
}
