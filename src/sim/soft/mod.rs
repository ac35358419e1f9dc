//! Soft-body leaves: the second leaf model of the Rapier backend ([`crate::sim::LeafModel::Soft`]).
//!
//! The blades (mesh parts 1 and 2) of the leaves near the fruit become rapier3d 0.36 soft bodies
//! ([`SoftBodyBuilder::trimesh`]: one particle per blade vertex, structural edges along the
//! triangle edges, dihedral bending across the interior edges, shape matching), stepped by the
//! same pipeline as the rigid bodies; the finger (a kinematic rigid body) and the rigid organs
//! touch them through the soft body's deformable surface collider. Everything else stays the
//! chain model of [`super::physics`]. In short (the reasons and measurements behind each choice
//! are in docs/design.md#soft-body-leaves):
//! * the blade's base particles are attached to the chain's sprung petiole ([`Junction::Attached`]),
//!   which carries the blade's weight as a constant force at the blade's centre of mass;
//! * in trials the particles are weightless and the rest shape is the chain's settled blade, so
//!   the settled soft scene is the settled chain scene; gravity is on only in the calibration;
//! * softness is a frequency, so each blade's two bending frequencies are scaled until its static
//!   tip sag under gravity matches the chain's own tip deflection of the same blade
//!   ([`LeafCalibration`]; power-law updates, extra substeps where the frequencies saturate);
//! * only leaves some query pushes are calibrated, and a trial makes soft the pushed leaf plus
//!   every calibrated leaf near the fruit ([`SoftOptions::near_radius`]);
//! * contacts present at rest are excluded per particle; [`crate::sim::TrialRun::peak_stress`] is
//!   the peak edge strain over a tear strain; blow-ups add particle checks to the rigid ones.

mod calibrate;
mod options;
mod watch;

pub use calibrate::LeafCalibration;
use calibrate::*;
pub use options::{Junction, RUNAWAY_DISTANCE, SoftOptions, Softness, TEAR_SCALE};
use watch::*;

use crate::plant::OrganClass;
use crate::plant::mesh::PART_PETIOLE;
use crate::sim::engine::PushTask;
use crate::sim::hold::{HoldController, HoldStep};
use crate::sim::leaf::{self, LEAF_AREAL_DENSITY};
use crate::sim::measure::Renderer;
use crate::sim::model::TrialRun;
use crate::sim::physics::{DT, FRICTION, G_FINGER, G_FRUIT, G_LEAF, G_STEM, GRAVITY, SimScene, World};
use crate::sim::push::{MAX_LINEAR_SPEED, Primitive, PushParams, PushPlan, StopReason};
use crate::sim::robot::{Mount, Robot};
use anyhow::{Context, Result, bail};
use parry3d::math::{Rotation, Vec3};
use rapier3d::prelude::*;
use rayon::prelude::*;
use std::collections::{HashMap, HashSet};

/// One calibrated blade.
#[derive(Clone, Debug)]
pub(super) struct SoftLeaf {
    pub(super) organ: u32,
    /// Organ mesh vertex index of each particle.
    pub(super) vertices: Vec<u32>,
    /// Triangles over particle indices.
    pub(super) faces: Vec<[u32; 3]>,
    /// Rest (settled) particle positions.
    pub(super) rest: Vec<Vec3>,
    pub(super) masses: Vec<f32>,
    pub(super) pinned: Vec<u32>,
    pub(super) softness: Softness,
    /// Settled-world colliders touching the blade at rest (contacts with them are dropped).
    pub(super) excluded: Vec<ColliderHandle>,
    pub(super) calibration: LeafCalibration,
}

/// The calibrated soft blades of a scene, ready to replace their chains in trials.
#[derive(Clone, Debug)]
pub struct SoftScene {
    leaves: Vec<SoftLeaf>,
    by_organ: HashMap<u32, usize>,
    opts: SoftOptions,
}

/// A soft trial's world between the pushes of a cumulative run
/// ([`crate::sim::engine::Engine::push_from`]): the world with its soft leaves (organ order) and
/// their soft bodies, and the rest contacts its contact filter drops.
#[derive(Clone)]
pub struct SoftState {
    world: World,
    soft: Vec<u32>,
    handles: Vec<SoftBodyHandle>,
    excluded: HashSet<(ColliderHandle, ColliderHandle)>,
}

impl SoftState {
    /// Clips `leaf` where it is (the idealised second effector of docs/design.md#cumulative-pushes):
    /// its petiole becomes fixed and, if it is soft here, every particle of its blade is pinned.
    pub fn clip(&mut self, sim: &SimScene, leaf: u32) {
        crate::sim::push::clip_leaf(sim, &mut self.world, leaf);
        if let Some(i) = self.soft.iter().position(|&o| o == leaf)
            && let Some(sb) = self.world.soft.get_mut(self.handles[i])
        {
            for p in 0..sb.num_particles() {
                sb.set_particle_pinned(p, true);
            }
        }
    }
}

/// Contact filter of a trial: the settled world's, plus the soft blades' rest contacts.
pub(super) struct SoftFilter<'a> {
    pub(super) base: &'a dyn PhysicsHooks,
    pub(super) excluded: HashSet<(ColliderHandle, ColliderHandle)>,
}

pub(super) fn key(a: ColliderHandle, b: ColliderHandle) -> (ColliderHandle, ColliderHandle) {
    if a.into_raw_parts() <= b.into_raw_parts() { (a, b) } else { (b, a) }
}

impl PhysicsHooks for SoftFilter<'_> {
    fn filter_contact_pair(&self, ctx: &PairFilterContext) -> Option<SolverFlags> {
        if self.excluded.contains(&key(ctx.collider1, ctx.collider2)) {
            None
        } else {
            self.base.filter_contact_pair(ctx)
        }
    }
}

pub(super) fn leaf_groups() -> InteractionGroups {
    InteractionGroups::new(G_LEAF, G_STEM | G_LEAF | G_FRUIT | G_FINGER, InteractionTestMode::And)
}

/// Settled-world colliders (other than the leaf's own blade segments and the robot) within the
/// contact skin + 1 mm of a blade particle.
pub(super) fn rest_contacts(sim: &SimScene, organ: u32, rest: &[Vec3], skin: f32) -> Vec<ColliderHandle> {
    let own: HashSet<ColliderHandle> =
        sim.organ_parts[organ as usize][1..].iter().flat_map(|&p| sim.parts[p].colliders.iter().copied()).collect();
    let margin = skin + 0.001;
    let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for p in rest {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let (lo, hi) = (lo - Vec3::splat(margin), hi + Vec3::splat(margin));
    let mut out: Vec<ColliderHandle> = sim
        .world
        .colliders
        .iter()
        .filter(|(h, _)| !own.contains(h) && !sim.robot_colliders.contains(h))
        .filter(|(_, c)| {
            let bb = c.compute_aabb();
            let (bmin, bmax) = (bb.mins, bb.maxs);
            bmin.cmple(hi).all() && bmax.cmpge(lo).all()
        })
        .filter(|(_, c)| rest.iter().any(|p| c.shape().distance_to_point(c.position(), *p, true) < margin))
        .map(|(h, _)| h)
        .collect();
    out.sort_by_key(|h| h.into_raw_parts());
    out
}

impl SoftScene {
    /// Calibrates the blades of `leaves` (leaf organ ids) of the settled scene `sim`, in parallel.
    pub fn build(sim: &SimScene, leaves: &[u32], opts: &SoftOptions) -> Result<SoftScene> {
        opts.validate()?;
        let mut ids: Vec<u32> = leaves.to_vec();
        ids.sort_unstable();
        ids.dedup();
        let params = sim.world.params;
        let built: Vec<Result<SoftLeaf>> = ids
            .par_iter()
            .map(|&organ| {
                let blade = blade_of(sim, organ, opts)?;
                let calibration = calibrate(&params, organ, &blade, opts)?;
                let excluded = rest_contacts(sim, organ, &blade.rest, opts.thickness);
                Ok(SoftLeaf {
                    organ,
                    softness: opts.reference.scaled(calibration.scale),
                    vertices: blade.vertices,
                    faces: blade.faces,
                    rest: blade.rest,
                    masses: blade.masses,
                    pinned: blade.pinned,
                    excluded,
                    calibration,
                })
            })
            .collect();
        let leaves = built.into_iter().collect::<Result<Vec<_>>>()?;
        let by_organ = leaves.iter().enumerate().map(|(i, l)| (l.organ, i)).collect();
        Ok(SoftScene { leaves, by_organ, opts: *opts })
    }

    /// Calibrates every leaf of the scene.
    pub fn build_all(sim: &SimScene, opts: &SoftOptions) -> Result<SoftScene> {
        let leaves: Vec<u32> = sim.scene.organs_of(OrganClass::Leaf).map(|o| o.id).collect();
        Self::build(sim, &leaves, opts)
    }

    /// The options it was built with.
    pub fn options(&self) -> &SoftOptions {
        &self.opts
    }

    /// Calibration of every blade, by organ id.
    pub fn calibrations(&self) -> Vec<LeafCalibration> {
        self.leaves.iter().map(|l| l.calibration).collect()
    }

    /// The organs whose colliders `leaf`'s soft blade touches at rest (their contacts with it are
    /// dropped), in organ order; empty if `leaf` was not calibrated.
    pub fn rest_contact_organs(&self, sim: &SimScene, leaf: u32) -> Vec<u32> {
        let Some(&i) = self.by_organ.get(&leaf) else { return Vec::new() };
        let mut organs: Vec<u32> = sim
            .parts
            .iter()
            .filter(|p| p.colliders.iter().any(|c| self.leaves[i].excluded.contains(c)))
            .map(|p| p.organ)
            .collect();
        organs.sort_unstable();
        organs.dedup();
        organs
    }

    /// Calibrated softness of `leaf`, if it was calibrated.
    pub fn softness(&self, leaf: u32) -> Option<Softness> {
        self.by_organ.get(&leaf).map(|&i| self.leaves[i].softness)
    }

    /// The calibrated leaves a trial for `fruit` makes soft: `leaf` (if calibrated) and every
    /// calibrated leaf with a blade vertex within [`SoftOptions::near_radius`] of the fruit's
    /// centre, in organ order.
    pub fn soft_leaves(&self, sim: &SimScene, fruit: u32, leaf: u32) -> Vec<u32> {
        let centre = sim
            .scene
            .organs
            .get(fruit as usize)
            .map(|o| o.mesh.vertices.iter().copied().sum::<Vec3>() / o.mesh.vertices.len().max(1) as f32);
        let r2 = self.opts.near_radius * self.opts.near_radius;
        self.leaves
            .iter()
            .filter(|l| {
                l.organ == leaf || centre.is_some_and(|c| l.rest.iter().any(|p| (*p - c).length_squared() <= r2))
            })
            .map(|l| l.organ)
            .collect()
    }

    /// The settled trial world with the soft leaves of `soft` in place of their blade chains, and
    /// the handles of their soft bodies (same order).
    #[allow(clippy::type_complexity)]
    fn soft_world(
        &self,
        sim: &SimScene,
        soft: &[u32],
    ) -> Result<(World, Vec<SoftBodyHandle>, HashSet<(ColliderHandle, ColliderHandle)>)> {
        let mut w = sim.world.clone();
        let mut handles = Vec::with_capacity(soft.len());
        let mut excluded = HashSet::new();
        let mut colliders_of: Vec<Vec<ColliderHandle>> = Vec::new();
        for &organ in soft {
            let l = &self.leaves[self.by_organ[&organ]];
            let parts = &sim.organ_parts[organ as usize];
            let petiole = sim.parts[parts[0]].body;
            match self.opts.junction {
                // The petiole holds its settled pose.
                Junction::Pinned => {
                    if let Some(b) = w.bodies.get_mut(petiole) {
                        b.set_body_type(RigidBodyType::Fixed, false);
                    }
                }
                // The petiole's spring was pre-rotated against the whole leaf's weight; the
                // weightless soft blade no longer loads it, so a constant force equal to the
                // blade's weight at the blade's centre of mass does (what the chain's joint 1
                // transmitted at rest: the blade's weight and its moment).
                Junction::Attached => {
                    let m: f32 = l.masses.iter().sum();
                    let com = l.rest.iter().zip(&l.masses).map(|(p, mi)| *p * *mi).sum::<Vec3>() / m.max(1e-12);
                    if let Some(b) = w.bodies.get_mut(petiole) {
                        b.add_force_at_point(Vec3::new(0.0, 0.0, -GRAVITY * m), com, false);
                    }
                }
            }
            // The rigid blade segments go (with their colliders and joints).
            for &p in &parts[1..] {
                w.bodies.remove(
                    sim.parts[p].body,
                    &mut w.islands,
                    &mut w.colliders,
                    &mut w.joints,
                    &mut w.multibody,
                    &mut w.soft,
                    true,
                );
            }
            let template = ColliderBuilder::ball(self.opts.thickness)
                .collision_groups(leaf_groups())
                .friction(FRICTION)
                .active_hooks(ActiveHooks::FILTER_CONTACT_PAIRS);
            // The builder only fails on an empty mesh, which `blade_of` refused.
            let b = builder(
                &l.rest,
                &l.faces,
                &l.masses,
                &l.pinned,
                &l.softness,
                l.calibration.extra_substeps,
                &self.opts,
            )?;
            let h = w.soft.insert(b.gravity_scale(0.0).surface_collider(template), &mut w.bodies, &mut w.colliders);
            if self.opts.junction == Junction::Attached
                && let Some(sb) = w.soft.get_mut(h)
            {
                for &i in &l.pinned {
                    sb.attach_particle(i as usize, petiole, &w.bodies);
                }
            }
            let cols: Vec<ColliderHandle> = w.soft[h].meshes().map(|m| m.collider()).collect();
            for &c in &cols {
                for &e in &l.excluded {
                    excluded.insert(key(c, e));
                }
            }
            handles.push(h);
            colliders_of.push(cols);
        }
        // Soft blades resting on each other at rest.
        let margin = 2.0 * self.opts.thickness + 0.001;
        for i in 0..soft.len().min(handles.len()) {
            for j in i + 1..soft.len().min(handles.len()) {
                let (a, b) = (&self.leaves[self.by_organ[&soft[i]]].rest, &self.leaves[self.by_organ[&soft[j]]].rest);
                if a.iter().any(|p| b.iter().any(|q| (*p - *q).length() < margin)) {
                    for &ca in &colliders_of[i] {
                        for &cb in &colliders_of[j] {
                            excluded.insert(key(ca, cb));
                        }
                    }
                }
            }
        }
        Ok((w, handles, excluded))
    }

    /// Executes `plan` pushing `leaf` for `fruit`, with the soft leaves of [`Self::soft_leaves`];
    /// the finger moves exactly as in [`crate::sim::push::execute`].
    pub fn execute(
        &self,
        sim: &SimScene,
        robot: &Robot,
        plan: &PushPlan,
        params: &PushParams,
        leaf: u32,
        fruit: u32,
    ) -> TrialRun {
        self.run(sim, None, robot, plan, params, leaf, fruit, None).0
    }

    /// [`Self::execute`] with `params.primitive`: the sweep, or push and hold until clear run by
    /// the engine-agnostic [`HoldController`] Rapier's and MuJoCo's chains run, its stop check
    /// rendering the pushed leaf as it is posed (the deformed blade's particles on the sprung
    /// petiole); the contact force on the pushed leaf is the finger's largest contact impulse
    /// per collider pair with the leaf's petiole and blade surface over the step, the joint angle
    /// of the slip check the blade's largest normal rotation.
    pub fn execute_primitive(&self, t: &PushTask) -> TrialRun {
        self.run(t.sim, Some(t.renderer), t.robot, t.plan, t.params, t.leaf, t.fruit, None).0
    }

    /// [`Self::execute`], then the finger backs out as in [`crate::sim::push::retract`] and the scene
    /// runs `settle` more seconds. Returns the push's record and the pushed blade's largest
    /// particle distance from its settled position at the end, metres (`None` if the leaf is not
    /// soft or the trial failed).
    #[allow(clippy::too_many_arguments)]
    pub fn execute_and_retract(
        &self,
        sim: &SimScene,
        robot: &Robot,
        plan: &PushPlan,
        params: &PushParams,
        leaf: u32,
        fruit: u32,
        settle: f32,
    ) -> (TrialRun, Option<f32>) {
        self.run(sim, None, robot, plan, params, leaf, fruit, Some(settle))
    }

    #[allow(clippy::too_many_arguments)]
    fn run(
        &self,
        sim: &SimScene,
        renderer: Option<&Renderer>,
        robot: &Robot,
        plan: &PushPlan,
        params: &PushParams,
        leaf: u32,
        fruit: u32,
        retract: Option<f32>,
    ) -> (TrialRun, Option<f32>) {
        // A pushed leaf without a calibration would silently stay a chain: refuse the trial.
        if !self.by_organ.contains_key(&leaf) {
            return (self.failed(sim, robot, plan, format!("soft leaves: leaf {leaf} was not calibrated")), None);
        }
        let state = match self.state(sim, &self.soft_leaves(sim, fruit, leaf)) {
            Ok(s) => s,
            Err(e) => return (self.failed(sim, robot, plan, format!("{e:#}")), None),
        };
        let (run, back, _) = self.run_on(state, sim, renderer, robot, plan, params, leaf, fruit, retract);
        (run, back)
    }

    /// A trial that failed before it started: nothing moved.
    fn failed(&self, sim: &SimScene, robot: &Robot, plan: &PushPlan, failure: String) -> TrialRun {
        TrialRun {
            posed: vec![None; sim.scene.organs.len()],
            robot_pose: robot.tip_pose(plan.waypoints[2], plan.rotation),
            failure: Some(failure),
            ..Default::default()
        }
    }

    /// The settled trial world with the leaves of `soft` (organ order) soft.
    fn state(&self, sim: &SimScene, soft: &[u32]) -> Result<SoftState> {
        let (world, handles, excluded) = self.soft_world(sim, soft)?;
        Ok(SoftState { world, soft: soft.to_vec(), handles, excluded })
    }

    /// The state the cumulative runs of a query for `fruit` start from: the settled world with
    /// soft blades for every calibrated leaf near the fruit and every leaf of `pushed` (the
    /// leaves the query's runs may push), so that one world serves all its pick sequences.
    pub fn cumulative_root(&self, sim: &SimScene, fruit: u32, pushed: &[u32]) -> Result<SoftState> {
        if let Some(l) = pushed.iter().find(|l| !self.by_organ.contains_key(l)) {
            bail!("soft leaves: leaf {l} was not calibrated");
        }
        let mut soft: Vec<u32> = pushed.iter().flat_map(|&l| self.soft_leaves(sim, fruit, l)).collect();
        soft.sort_unstable();
        soft.dedup();
        self.state(sim, &soft)
    }

    /// One push of a cumulative run: [`Self::execute_primitive`] from `state` instead of the
    /// settled scene, then the pushed leaf clipped where the push left it ([`SoftState::clip`]).
    /// The run, and the state after it (`None` where the push failed).
    pub fn push_cumulative(&self, state: &SoftState, t: &PushTask) -> (TrialRun, Option<SoftState>) {
        let PushTask { sim, renderer, robot, plan, params, leaf, fruit } = *t;
        if !state.soft.contains(&leaf) {
            return (
                self.failed(sim, robot, plan, format!("soft leaves: leaf {leaf} is not soft in this state")),
                None,
            );
        }
        let (run, _, mut end) = self.run_on(state.clone(), sim, Some(renderer), robot, plan, params, leaf, fruit, None);
        if run.failure.is_some() {
            return (run, None);
        }
        end.clip(sim, leaf);
        (run, Some(end))
    }

    /// Runs one push on `state`'s world (the settled one, or what earlier cumulative pushes left);
    /// the run, the pushed blade's largest particle distance from rest after `retract` (see
    /// [`Self::execute_and_retract`]) and the state the push left.
    #[allow(clippy::too_many_arguments)]
    fn run_on(
        &self,
        state: SoftState,
        sim: &SimScene,
        renderer: Option<&Renderer>,
        robot: &Robot,
        plan: &PushPlan,
        params: &PushParams,
        leaf: u32,
        fruit: u32,
        retract: Option<f32>,
    ) -> (TrialRun, Option<f32>, SoftState) {
        let rot = plan.rotation;
        if let Mount::Gantry(g) = &robot.mount {
            for w in plan.waypoints {
                if let Err(e) = g.solve(robot.tip_pose(w, rot).translation) {
                    return (self.failed(sim, robot, plan, format!("unreachable: {e}")), None, state);
                }
            }
        }
        let SoftState { mut world, soft, handles, excluded } = state;
        let mut run = TrialRun { robot_pose: robot.tip_pose(plan.waypoints[2], rot), ..Default::default() };
        let filter = SoftFilter { base: &sim.filter, excluded };
        if let Some(b) = world.bodies.get_mut(sim.robot_body) {
            b.set_position(robot.tip_pose(plan.waypoints[0], rot), true);
        }
        let pushed = soft.iter().position(|&o| o == leaf);
        let mut watch = Watch::new(self, sim, &world, &soft, &handles, pushed);
        let mut pipeline = PhysicsPipeline::new();
        let hold = renderer.filter(|_| params.primitive == Primitive::Hold);
        if let Some(renderer) = hold {
            let task = PushTask { sim, renderer, robot, plan, params, leaf, fruit };
            let mut control = HoldController::new(&task, DT);
            let posed = |w: &World| match pushed {
                Some(i) => self.soft_vertices(sim, w, leaf, handles[i]),
                None => sim.posed_vertices(w, leaf),
            };
            run.failure =
                drive_hold(sim, &mut world, &mut pipeline, &filter, robot, rot, &mut control, &mut watch, &posed);
            let o = control.outcome();
            run.stop = o.stop;
            run.travel = o.travel;
            run.peak_force = o.peak_force;
            run.peak_force_other = o.peak_force_other;
            run.final_joint_deg = Some(watch.step.joint_deg);
        } else {
            let path = [
                (plan.waypoints[0], 0.0),
                (plan.waypoints[1], params.approach_speed),
                (plan.waypoints[2], params.speed),
            ];
            run.failure = drive(sim, &mut world, &mut pipeline, &filter, robot, rot, &path, params.hold, &mut watch);
            // The sweep: the whole path, no stop check.
            run.stop = StopReason::SweepEnd;
            run.travel = (plan.waypoints[2] - plan.waypoints[1]).length();
            run.peak_force = watch.max_impulse / crate::sim::physics::DT;
        }
        run.steps = watch.steps;
        run.max_impulse = watch.max_impulse;
        run.touched = watch.touched;
        run.max_joint_deg = watch.max_normal_deg;
        run.peak_stress = pushed.map(|_| watch.peak_stress * TEAR_SCALE);
        run.robot_pose = *world.bodies[sim.robot_body].position();
        run.posed = self.posed(sim, &world, &soft, &handles);
        let mut back_to_rest = None;
        if let (Some(settle), None) = (retract, &run.failure) {
            let from = plan.waypoints[2];
            let back = from + plan.d * params.standoff;
            let away = back + plan.d * 0.5;
            for (_, sb) in world.soft.iter_mut() {
                sb.wake_up();
            }
            for &o in &soft {
                if let Some(b) = world.bodies.get_mut(sim.parts[sim.organ_parts[o as usize][0]].body) {
                    b.wake_up(true);
                }
            }
            let path = [(from, 0.0), (back, params.approach_speed), (away, 1.0)];
            let mut after = Watch::new(self, sim, &world, &soft, &handles, pushed);
            if let Some(f) = drive(sim, &mut world, &mut pipeline, &filter, robot, rot, &path, settle, &mut after) {
                run.failure = Some(format!("retract: {f}"));
            } else if let Some(i) = pushed {
                let l = &self.leaves[self.by_organ[&leaf]];
                let sb = &world.soft[handles[i]];
                back_to_rest =
                    Some(sb.particle_positions().zip(&l.rest).map(|(p, r)| (p - *r).length()).fold(0.0, f32::max));
            }
        }
        (run, back_to_rest, SoftState { world, soft, handles, excluded: filter.excluded })
    }

    /// The mesh vertices of soft leaf `organ` (soft body `handle`) in `world`: petiole vertices
    /// ride on the petiole body (segment 0), the blade is the particles.
    fn soft_vertices(&self, sim: &SimScene, world: &World, organ: u32, handle: SoftBodyHandle) -> Vec<Vec3> {
        let l = &self.leaves[self.by_organ[&organ]];
        let sb = &world.soft[handle];
        let pose = *world.bodies[sim.parts[sim.organ_parts[organ as usize][0]].body].position();
        let mut v = sim.posed_vertices(&sim.world, organ);
        for ((x, local), &seg) in
            v.iter_mut().zip(&sim.local_vertices[organ as usize]).zip(&sim.vertex_part[organ as usize])
        {
            if seg == 0 {
                *x = pose.transform_point(*local);
            }
        }
        for (k, p) in l.vertices.iter().zip(sb.particle_positions()) {
            v[*k as usize] = p;
        }
        v
    }

    /// Per organ, its end-of-trial vertices if it moved.
    fn posed(&self, sim: &SimScene, world: &World, soft: &[u32], handles: &[SoftBodyHandle]) -> Vec<Option<Vec<Vec3>>> {
        let mut posed: Vec<Option<Vec<Vec3>>> = Vec::with_capacity(sim.scene.organs.len());
        for o in &sim.scene.organs {
            if let Some(i) = soft.iter().position(|&s| s == o.id) {
                let l = &self.leaves[self.by_organ[&o.id]];
                let sb = &world.soft[handles[i]];
                let petiole = sim.parts[sim.organ_parts[o.id as usize][0]].body;
                let pose = *world.bodies[petiole].position();
                let moved = pose != *sim.world.bodies[petiole].position()
                    || sb.particle_positions().zip(&l.rest).any(|(p, r)| p != *r);
                posed.push(moved.then(|| self.soft_vertices(sim, world, o.id, handles[i])));
            } else {
                posed.push(sim.organ_moved(world, &sim.world, o.id).then(|| sim.posed_vertices(world, o.id)));
            }
        }
        posed
    }
}
