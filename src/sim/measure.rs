//! Measurement: the labels' orthographic z-buffer re-run on the simulated (posed) geometry.
//!
//! The organ meshes are posed by their bodies, re-sampled and voxelised exactly as the dataset
//! does ([`sample_organ`] with the dataset's per-organ seed, then [`VoxelScene`]), and the fruit
//! is rendered along the *labelled* direction d_k (a fixed camera: the fruit may move, the
//! camera does not) with [`zbuffer_view_along`]. To keep this cheap:
//! * organs whose bodies did not move since settling reuse their settled samples;
//! * only organs whose bounding sphere can reach the fruit's view column in front of it are
//!   voxelised (the others cannot cover a silhouette pixel, so dropping them is exact).
//!
//! The robot is rendered as one more organ (class stem, id = organ count): it counts for its own
//! occlusion share but never for U, which counts leaves only.

use super::physics::{SimScene, World};
use super::robot::Robot;
use crate::cloud::sample::sample_organ;
use crate::cloud::{CloudConfig, PointCloud};
use crate::occlusion::{DirectionView, LabelParams, VoxelScene, zbuffer_view_along};
use crate::plant::{Organ, OrganClass, OrganMesh, Scene};
use crate::util::derive_seed;
use anyhow::Result;
use parry3d::math::{Pose, Vec3};

/// Seed of organ `id`'s surface samples (the same stream as the dataset's `sample_scene`).
pub fn organ_seed(scene_seed: u64, id: u32) -> u64 {
    derive_seed(scene_seed ^ 0xC10D, id as u64)
}

/// Re-renders fruit views of one simulated scene.
pub struct Renderer {
    /// The scene plus the robot as organ `robot_id` (class stem, no mesh: only used for lookups).
    pub scene: Scene,
    /// Organ id of the robot in renders.
    pub robot_id: u32,
    /// Sampling settings (the dataset's).
    pub cloud: CloudConfig,
    /// Label settings (voxel size = the dataset's).
    pub params: LabelParams,
    /// Per organ: its settled voxel points.
    pub settled_points: Vec<Vec<Vec3>>,
    /// Per organ: settled bounding sphere (centre, radius).
    pub settled_bounds: Vec<(Vec3, f32)>,
    /// The robot's surface in its tip-link frame.
    pub robot_mesh: OrganMesh,
}

/// How much of a fruit's settled silhouette one posed leaf covers, and where.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LeafCover {
    /// Covered share of the silhouette.
    pub share: f64,
    /// Centroid of the covered pixels in view-plane coordinates (u, v), metres; `None` when the
    /// leaf covers nothing.
    pub centroid: Option<(f32, f32)>,
}

/// One rendered fruit view and its counts.
#[derive(Clone, Debug)]
pub struct Render {
    /// Per-pixel occluders.
    pub view: DirectionView,
    /// Silhouette pixels.
    pub silhouette: u32,
    /// Pixels with at least one leaf occluder.
    pub union_px: u32,
    /// Pixels the robot occludes.
    pub robot_px: u32,
}

impl Render {
    /// U: leaf-occluded share of the silhouette.
    pub fn union(&self) -> f64 {
        frac(self.union_px, self.silhouette)
    }

    /// Share of the silhouette the robot covers.
    pub fn robot_share(&self) -> f64 {
        frac(self.robot_px, self.silhouette)
    }

    /// Pixels (index into `view.pixels`) where `organ` occludes.
    pub fn pixels_of(&self, organ: u32) -> Vec<usize> {
        self.view
            .pixels
            .iter()
            .enumerate()
            .filter(|(_, p)| p.as_ref().is_some_and(|o| o.contains(&organ)))
            .map(|(i, _)| i)
            .collect()
    }
}

fn frac(n: u32, d: u32) -> f64 {
    if d == 0 { 0.0 } else { n as f64 / d as f64 }
}

fn sphere(points: &[Vec3]) -> (Vec3, f32) {
    if points.is_empty() {
        return (Vec3::ZERO, -1.0);
    }
    let (lo, hi) = points
        .iter()
        .fold((Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    let c = (lo + hi) * 0.5;
    (c, points.iter().map(|p| (*p - c).length()).fold(0.0, f32::max))
}

fn posed_organ(o: &Organ, vertices: Vec<Vec3>) -> Organ {
    Organ { mesh: OrganMesh { vertices, faces: o.mesh.faces.clone(), parts: o.mesh.parts.clone() }, ..o.clone() }
}

impl Renderer {
    /// Prepares the renderer of a settled scene.
    pub fn new(sim: &SimScene, robot: &Robot, cloud: &CloudConfig) -> Self {
        let n = sim.scene.organs.len() as u32;
        let mut scene = sim.scene.clone();
        scene.organs.push(Organ::foreign(n, OrganMesh::default()));
        let mut settled_points = Vec::with_capacity(n as usize);
        let mut settled_bounds = Vec::with_capacity(n as usize);
        for o in &sim.scene.organs {
            let posed = posed_organ(o, sim.posed_vertices(&sim.world, o.id));
            settled_bounds.push(sphere(&posed.mesh.vertices));
            settled_points.push(
                sample_organ(&posed, cloud, organ_seed(sim.scene.seed, o.id)).into_iter().map(|(p, _)| p).collect(),
            );
        }
        let params = LabelParams::new(cloud.voxel_size as f32);
        Self {
            scene,
            robot_id: n,
            cloud: cloud.clone(),
            params,
            settled_points,
            settled_bounds,
            robot_mesh: robot.mesh(),
        }
    }

    /// Settled voxel points of an organ.
    pub fn points_of(&self, organ: u32) -> &[Vec3] {
        self.settled_points.get(organ as usize).map(|v| v.as_slice()).unwrap_or(&[])
    }

    /// Renders fruit `fruit` along `d` in Rapier `world` (robot at `robot_pose` if given).
    pub fn render(
        &self,
        sim: &SimScene,
        world: &World,
        fruit: u32,
        d: Vec3,
        robot_pose: Option<Pose>,
    ) -> Result<Render> {
        let posed: Vec<Option<Vec<Vec3>>> = sim
            .scene
            .organs
            .iter()
            .map(|o| sim.organ_moved(world, &sim.world, o.id).then(|| sim.posed_vertices(world, o.id)))
            .collect();
        self.render_posed(sim, &posed, fruit, d, robot_pose)
    }

    /// Renders fruit `fruit` along `d` with the organs in `posed` (per organ: its current mesh
    /// vertices, `None` = settled) and the robot at `robot_pose` if given; what every backend's
    /// trial is measured with.
    pub fn render_posed(
        &self,
        sim: &SimScene,
        posed: &[Option<Vec<Vec3>>],
        fruit: u32,
        d: Vec3,
        robot_pose: Option<Pose>,
    ) -> Result<Render> {
        let n = sim.scene.organs.len();
        if posed.len() != n {
            anyhow::bail!("posed geometry has {} organs, the scene {n}", posed.len());
        }
        let (u, v) = crate::occlusion::view::view_basis(d);
        let mut bounds = self.settled_bounds.clone();
        for (i, p) in posed.iter().enumerate() {
            if let Some(vs) = p {
                bounds[i] = sphere(vs);
            }
        }
        let robot_vertices: Option<Vec<Vec3>> =
            robot_pose.map(|p| self.robot_mesh.vertices.iter().map(|v| p.transform_point(*v)).collect());
        let robot_bounds = robot_vertices.as_deref().map(sphere);
        let (fc, fr) = bounds[fruit as usize];
        let (fu, fv, fdep) = (fc.dot(u), fc.dot(v), fc.dot(d));
        let margin = 2.0 * self.params.voxel_size;
        let reaches = |(c, r): (Vec3, f32)| -> bool {
            if r < 0.0 {
                return false;
            }
            let (du, dv) = (c.dot(u) - fu, c.dot(v) - fv);
            (du * du + dv * dv).sqrt() <= fr + r + margin && c.dot(d) + r > fdep - fr - margin
        };
        let mut cloud = PointCloud::default();
        let mut push = |id: u32, class: u8, pts: &mut dyn Iterator<Item = Vec3>| {
            for p in pts {
                cloud.points.push(p.to_array());
                cloud.instance.push(id);
                cloud.class.push(class);
                cloud.shoot.push(0);
            }
        };
        for o in &sim.scene.organs {
            let i = o.id as usize;
            if o.id != fruit && !reaches(bounds[i]) {
                continue;
            }
            match &posed[i] {
                Some(vs) => {
                    let org = posed_organ(o, vs.clone());
                    let pts = sample_organ(&org, &self.cloud, organ_seed(sim.scene.seed, o.id));
                    push(o.id, o.class.id(), &mut pts.into_iter().map(|(p, _)| p));
                }
                None => push(o.id, o.class.id(), &mut self.settled_points[i].iter().copied()),
            }
        }
        if let (Some(vs), Some(b)) = (robot_vertices, robot_bounds)
            && reaches(b)
        {
            let mut org = self.scene.organs[self.robot_id as usize].clone();
            org.mesh =
                OrganMesh { vertices: vs, faces: self.robot_mesh.faces.clone(), parts: self.robot_mesh.parts.clone() };
            let pts = sample_organ(&org, &self.cloud, organ_seed(sim.scene.seed, self.robot_id));
            push(self.robot_id, 0, &mut pts.into_iter().map(|(p, _)| p));
        }
        let vs = VoxelScene::new(&self.scene, &cloud, self.params.voxel_size)?;
        let view = zbuffer_view_along(&self.scene, &vs, &self.params, fruit, d)?;
        let mut r = Render { view, silhouette: 0, union_px: 0, robot_px: 0 };
        for p in r.view.pixels.iter().flatten() {
            r.silhouette += 1;
            if p.iter().any(|&o| (o as usize) < n && sim.scene.organs[o as usize].class == OrganClass::Leaf) {
                r.union_px += 1;
            }
            if p.contains(&self.robot_id) {
                r.robot_px += 1;
            }
        }
        Ok(r)
    }

    /// Share of fruit `fruit`'s settled silhouette along `d` that leaf `leaf`, posed at
    /// `vertices`, covers when it is the only occluder: the labels' z-buffer renderer on that one
    /// leaf, the push-and-hold primitive's stop check ([`super::push::execute_hold`]).
    pub fn leaf_cover(&self, sim: &SimScene, leaf: u32, vertices: &[Vec3], fruit: u32, d: Vec3) -> Result<f64> {
        Ok(self.leaf_cover_view(sim, leaf, vertices, fruit, d)?.share)
    }

    /// [`Self::leaf_cover`] with where the leaf still covers the fruit: the centroid of the
    /// silhouette pixels it covers, in the view-plane coordinates of d_k (`view_basis`), metres.
    pub fn leaf_cover_view(
        &self,
        sim: &SimScene,
        leaf: u32,
        vertices: &[Vec3],
        fruit: u32,
        d: Vec3,
    ) -> Result<LeafCover> {
        let (Some(f), Some(l)) = (sim.scene.organs.get(fruit as usize), sim.scene.organs.get(leaf as usize)) else {
            anyhow::bail!("no organ {fruit} or {leaf} in the scene");
        };
        let mut cloud = PointCloud::default();
        let mut push = |id: u32, class: u8, pts: &mut dyn Iterator<Item = Vec3>| {
            for p in pts {
                cloud.points.push(p.to_array());
                cloud.instance.push(id);
                cloud.class.push(class);
                cloud.shoot.push(0);
            }
        };
        push(fruit, f.class.id(), &mut self.settled_points[fruit as usize].iter().copied());
        let org = posed_organ(l, vertices.to_vec());
        let pts = sample_organ(&org, &self.cloud, organ_seed(sim.scene.seed, leaf));
        push(leaf, l.class.id(), &mut pts.into_iter().map(|(p, _)| p));
        let vs = VoxelScene::new(&self.scene, &cloud, self.params.voxel_size)?;
        let view = zbuffer_view_along(&self.scene, &vs, &self.params, fruit, d)?;
        let (mut silhouette, mut covered) = (0u32, 0u32);
        let (mut cu, mut cv) = (0.0f64, 0.0f64);
        let (w, s) = (view.width.max(1), self.params.voxel_size as f64);
        for (i, p) in view.pixels.iter().enumerate() {
            let Some(p) = p else { continue };
            silhouette += 1;
            if p.contains(&leaf) {
                covered += 1;
                cu += ((i % w) as i32 + view.origin_px[0]) as f64 + 0.5;
                cv += ((i / w) as i32 + view.origin_px[1]) as f64 + 0.5;
            }
        }
        let centroid = (covered > 0).then(|| ((cu / covered as f64 * s) as f32, (cv / covered as f64 * s) as f32));
        Ok(LeafCover { share: frac(covered, silhouette), centroid })
    }
}
