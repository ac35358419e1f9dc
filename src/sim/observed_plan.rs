//! Push planning on an observation: the contact planned from what the cameras saw
//! (`sgdor push --observation`, closed-loop episodes on an observation).

use super::measure::Renderer;
use super::push::{PlanGeometry, PushParams, PushPlan, plan_push_on};
use super::robot::Robot;
use crate::cloud::PointCloud;
use crate::dataset::ObservedScene;
use crate::occlusion::zbuffer::{DirectionView, VoxelScene, zbuffer_view_along};
use crate::plant::OrganClass;
use anyhow::{Result, bail};
use parry3d::math::Vec3;

/// Farthest an observed leaf point may lie from the observed stem for the nearest one to be
/// taken as the leaf's socket, metres (a petiole base touches its stem; farther, the junction
/// was not seen).
pub const OBSERVED_SOCKET_REACH: f32 = 0.03;

/// Push planning on an observation (`--observation`): the robot plans the contact from what its
/// cameras saw. The fruit's view along d_k is the labels' z-buffer of the observed cloud (each
/// observed instance standing for the organ it maps to, the leaf the robot picked), the leaf's
/// and the fruit's points are the observed ones, and the leaf's socket is where its observed
/// points come nearest the observed stem (none within [`OBSERVED_SOCKET_REACH`]: unknown). A leaf
/// without observed points cannot be planned and is not pushed. The trials themselves run on
/// the ground-truth scene (docs/design.md#what-consumers-see).
pub struct ObservedPlanner {
    /// The observed cloud voxelised per organ.
    voxels: VoxelScene,
    /// Per organ: its observed points.
    points: Vec<Vec<Vec3>>,
    /// Observed stem points.
    stem: Vec<Vec3>,
}

impl ObservedPlanner {
    /// Prepares the planner of a settled (or posed) scene's observation `seen`; `renderer` gives
    /// the scene's organs and the voxel size.
    pub fn new(renderer: &Renderer, seen: &ObservedScene<'_>) -> Result<Self> {
        let n = renderer.scene.organs.len();
        let mut cloud = PointCloud::default();
        let mut points = vec![Vec::new(); n];
        let mut stem = Vec::new();
        let c = &seen.cloud;
        for (i, p) in c.points.iter().enumerate() {
            let q = Vec3::from_array(*p);
            if c.class.get(i) == Some(&OrganClass::Stem.id()) {
                stem.push(q);
            }
            let Some(organ) = seen.organ_of(c.instance[i]) else { continue };
            let Some(list) = points.get_mut(organ as usize) else {
                bail!("observation maps instance {} to organ {organ}, which the scene lacks", c.instance[i]);
            };
            list.push(q);
            cloud.points.push(*p);
            cloud.instance.push(organ);
            cloud.class.push(c.class[i]);
            cloud.shoot.push(0);
        }
        let voxels = VoxelScene::new(&renderer.scene, &cloud, renderer.params.voxel_size)?;
        Ok(Self { voxels, points, stem })
    }

    /// The observed socket of `leaf`, if seen.
    pub fn socket(&self, leaf: u32) -> Option<Vec3> {
        let pts = self.points.get(leaf as usize)?;
        let mut best: Option<(f32, Vec3)> = None;
        for p in pts {
            for s in &self.stem {
                let d2 = p.distance_squared(*s);
                if best.is_none_or(|b| d2 < b.0) {
                    best = Some((d2, *p));
                }
            }
        }
        best.filter(|b| b.0 <= OBSERVED_SOCKET_REACH * OBSERVED_SOCKET_REACH).map(|b| b.1)
    }

    /// The observed view of `fruit` along `d` (the labels' z-buffer of the observed cloud);
    /// `None` when the fruit has no observed points.
    pub fn view(&self, renderer: &Renderer, fruit: u32, d: Vec3) -> Result<Option<DirectionView>> {
        if self.points.get(fruit as usize).is_none_or(Vec::is_empty) {
            return Ok(None);
        }
        Ok(Some(zbuffer_view_along(&renderer.scene, &self.voxels, &renderer.params, fruit, d)?))
    }

    /// The plan of a push of `leaf` for `fruit` seen along `d` in the observed `view` (from
    /// [`ObservedPlanner::view`]); `None` when the leaf has no observed points or covers nothing
    /// of the observed fruit.
    #[allow(clippy::too_many_arguments)]
    pub fn plan(
        &self,
        renderer: &Renderer,
        view: &DirectionView,
        fruit: u32,
        d: Vec3,
        leaf: u32,
        robot: &Robot,
        params: &PushParams,
    ) -> Option<PushPlan> {
        let points = |o: u32| self.points.get(o as usize).map(Vec::as_slice).unwrap_or(&[]);
        let geometry =
            PlanGeometry { view, leaf_points: points(leaf), fruit_points: points(fruit), socket: self.socket(leaf) };
        plan_push_on(&geometry, renderer.params.voxel_size, d, leaf, robot, params)
    }
}
