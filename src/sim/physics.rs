//! Scene → physics: a generated row as a Rapier world, settled once and cloned for every trial
//! (the model and the reasons for its constants: docs/design.md#physics-model).
//!
//! * **Stems** are fixed bodies whose collider is a compound of capsules along the stem axis
//!   (`stem_shape`).
//! * **Leaves** are chains of three dynamic segments ([`super::leaf`]): stem → petiole → inner
//!   blade → outer blade, joined by spherical impulse joints whose force-based motors act as
//!   angular springs toward the rest pose (constants documented in [`super::leaf`]).
//! * **Peduncles** hang on their stem by the same joint with a stiff spring, and each **fruit**
//!   rides rigidly on its peduncle's body (two colliders, one body). A separate fruit body on
//!   a 3 g peduncle (mass ratio ≈ 50) made the iterative solver stretch the joints by up to
//!   3 cm; a real fruit–peduncle junction is far stiffer than the peduncle–stem one anyway.
//! * Every dynamic segment's collider is the convex hull of its sub-mesh (flat segments get
//!   ±0.5 mm of thickness); mass properties are set explicitly (never through `density`).
//! * The robot's end-effector group is one kinematic body, parked far above the row in the
//!   settled world.
//!
//! **Collision groups** (who touches whom):
//!
//! | group  | members            | collides with                 |
//! |--------|--------------------|-------------------------------|
//! | STEM   | stems (fixed)      | LEAF, FRUIT                   |
//! | LEAF   | leaf segments      | STEM, LEAF, FRUIT, FINGER     |
//! | FRUIT  | peduncles, fruits  | STEM, LEAF, FRUIT, FINGER     |
//! | FINGER | robot (kinematic)  | LEAF, FRUIT                   |
//!
//! Jointed bodies never collide with each other, and pairs whose colliders already overlap in
//! the labelled pose (convex hulls are fatter than the surfaces, and petioles start inside their
//! stem) are excluded by a contact-pair filter: their meshes do not intersect, so a contact there
//! would only be a hull artefact.
//!
//! **Rest pose and gravity.** The generated geometry is what the labels saw, i.e. the loaded
//! shape. Each joint's spring rest pose is pre-rotated against the static gravity torque it
//! carries (`θ = τ_g / K`), then refined by settling and correcting the residual rotation; so the
//! settled scene reproduces the labelled one ([`SettleReport`] measures how well).

use super::leaf::{self, OrganChain, Spring};
use super::local::LocalPhysics;
use super::robot::Robot;
use crate::plant::{OrganClass, Scene};
use anyhow::{Result, bail};
use parry3d::bounding_volume::{Aabb, BoundingVolume};
use parry3d::math::{Pose, Rotation, Vec3};
use rapier3d::prelude::*;
use std::collections::HashSet;

/// Simulation time step, seconds (1/240 s).
pub const DT: f32 = 1.0 / 240.0;
/// Solver iterations per step. Rapier's default 4 leaves a 3-segment leaf chain ≈ 40 % softer
/// than its springs (static sag 0.14 rad instead of 0.10 measured on one leaf); 8 gives 0.115,
/// 16 gives 0.104 at twice the cost. The residual is absorbed by the rest-pose refinement.
pub const SOLVER_ITERATIONS: usize = 8;
/// Gravity, m/s².
pub const GRAVITY: f32 = 9.81;
/// Coulomb friction of every collider (a rubber fingertip or another leaf on a leaf cuticle).
pub const FRICTION: f32 = 0.6;
/// Where the robot waits in the settled world.
pub const PARK: Vec3 = Vec3::new(0.0, 0.0, 50.0);

/// Collision group of stems.
pub const G_STEM: Group = Group::GROUP_1;
/// Collision group of leaf segments.
pub const G_LEAF: Group = Group::GROUP_2;
/// Collision group of peduncles and fruits.
pub const G_FRUIT: Group = Group::GROUP_3;
/// Collision group of the robot.
pub const G_FINGER: Group = Group::GROUP_4;

fn groups(member: Group) -> InteractionGroups {
    let filter = match member {
        m if m == G_STEM => G_LEAF | G_FRUIT,
        m if m == G_FINGER => G_LEAF | G_FRUIT,
        _ => G_STEM | G_LEAF | G_FRUIT | G_FINGER,
    };
    InteractionGroups::new(member, filter, InteractionTestMode::And)
}

/// Contact-pair filter: drops the pairs that overlap in the labelled pose.
#[derive(Clone, Debug, Default)]
pub struct PairFilter {
    excluded: HashSet<(ColliderHandle, ColliderHandle)>,
}

impl PairFilter {
    fn key(a: ColliderHandle, b: ColliderHandle) -> (ColliderHandle, ColliderHandle) {
        if a.into_raw_parts() <= b.into_raw_parts() { (a, b) } else { (b, a) }
    }

    /// Number of excluded pairs.
    pub fn len(&self) -> usize {
        self.excluded.len()
    }

    /// Whether no pair is excluded.
    pub fn is_empty(&self) -> bool {
        self.excluded.is_empty()
    }

    /// The excluded collider pairs, in handle order (what other backends must exclude too).
    pub fn pairs(&self) -> Vec<(ColliderHandle, ColliderHandle)> {
        let mut v: Vec<_> = self.excluded.iter().copied().collect();
        v.sort_by_key(|(a, b)| (a.into_raw_parts(), b.into_raw_parts()));
        v
    }
}

impl PhysicsHooks for PairFilter {
    fn filter_contact_pair(&self, ctx: &PairFilterContext) -> Option<SolverFlags> {
        if self.excluded.contains(&Self::key(ctx.collider1, ctx.collider2)) {
            None
        } else {
            Some(SolverFlags::COMPUTE_RIGID_IMPULSES)
        }
    }
}

/// A contact filter that drops every pair (the gravity-only refinement rounds).
struct NoContacts;

impl PhysicsHooks for NoContacts {
    fn filter_contact_pair(&self, _: &PairFilterContext) -> Option<SolverFlags> {
        None
    }
}

/// The cloneable state of a Rapier world.
#[derive(Clone)]
pub struct World {
    /// Bodies.
    pub bodies: RigidBodySet,
    /// Colliders.
    pub colliders: ColliderSet,
    /// Impulse joints.
    pub joints: ImpulseJointSet,
    /// Multibody joints (unused, required by the pipeline).
    pub multibody: MultibodyJointSet,
    /// Islands.
    pub islands: IslandManager,
    /// Broad phase.
    pub broad: BroadPhaseBvh,
    /// Narrow phase.
    pub narrow: NarrowPhase,
    /// CCD solver.
    pub ccd: CCDSolver,
    /// Soft bodies: the soft-leaf model's blades ([`super::soft`]); empty for leaf chains.
    pub soft: SoftBodySet,
    /// Integration parameters (dt = [`DT`]).
    pub params: IntegrationParameters,
}

impl World {
    /// An empty world with dt = [`DT`].
    pub fn empty() -> Self {
        let params = IntegrationParameters {
            dt: DT,
            num_solver_iterations: SOLVER_ITERATIONS,
            ..IntegrationParameters::default()
        };
        Self {
            bodies: RigidBodySet::new(),
            colliders: ColliderSet::new(),
            joints: ImpulseJointSet::new(),
            multibody: MultibodyJointSet::new(),
            islands: IslandManager::new(),
            broad: BroadPhaseBvh::default(),
            narrow: NarrowPhase::new(),
            ccd: CCDSolver::new(),
            soft: SoftBodySet::new(),
            params,
        }
    }

    /// Advances one step.
    pub fn step(&mut self, pipeline: &mut PhysicsPipeline, hooks: &dyn PhysicsHooks) {
        pipeline.step(
            Vec3::new(0.0, 0.0, -GRAVITY),
            &self.params,
            &mut self.islands,
            &mut self.broad,
            &mut self.narrow,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.joints,
            &mut self.multibody,
            &mut self.soft,
            &mut self.ccd,
            hooks,
            &(),
        );
    }
}

/// A body of the scene: one segment of one organ.
#[derive(Clone, Debug)]
pub struct Part {
    /// Organ id.
    pub organ: u32,
    /// Segment index within the organ's chain.
    pub segment: u8,
    /// Rapier body.
    pub body: RigidBodyHandle,
    /// Its colliders.
    pub colliders: Vec<ColliderHandle>,
    /// Body pose at the generated (labelled) geometry.
    pub rest: Pose,
}

/// A joint of the scene.
#[derive(Clone, Debug)]
pub struct JointInfo {
    /// Parent part index (into [`SimScene::parts`]).
    pub parent: usize,
    /// Child part index.
    pub child: usize,
    /// Rapier joint.
    pub handle: ImpulseJointHandle,
    /// Its spring.
    pub spring: Spring,
}

/// How well the settled scene matches the labelled geometry.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SettleReport {
    /// Mean vertex displacement over every organ vertex, metres.
    pub mean_displacement: f64,
    /// Mean over leaf vertices only, metres.
    pub leaf_mean_displacement: f64,
    /// Largest vertex displacement, metres.
    pub max_displacement: f64,
    /// Vertices compared.
    pub vertices: usize,
    /// Physics steps spent settling (all refinement rounds).
    pub steps: usize,
    /// Bodies still awake after settling.
    pub awake: usize,
}

impl SettleReport {
    /// Compares `posed` (per organ, its settled vertices) with the labelled geometry of `scene`.
    pub fn measure(scene: &Scene, posed: &[Vec<Vec3>], steps: usize, awake: usize) -> Self {
        let (mut sum, mut leaf_sum, mut max, mut count, mut leaf_count) = (0.0f64, 0.0f64, 0.0f64, 0usize, 0usize);
        for (o, posed) in scene.organs.iter().zip(posed) {
            for (a, b) in o.mesh.vertices.iter().zip(posed) {
                let d = (*a - *b).length() as f64;
                sum += d;
                max = max.max(d);
                count += 1;
                if o.class == OrganClass::Leaf {
                    leaf_sum += d;
                    leaf_count += 1;
                }
            }
        }
        Self {
            mean_displacement: if count > 0 { sum / count as f64 } else { 0.0 },
            leaf_mean_displacement: if leaf_count > 0 { leaf_sum / leaf_count as f64 } else { 0.0 },
            max_displacement: max,
            vertices: count,
            steps,
            awake,
        }
    }
}

/// Settling schedule.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SettleOptions {
    /// Refinement rounds after the analytic gravity pre-rotation.
    pub rounds: usize,
    /// Simulated seconds per refinement round.
    pub round_time: f32,
    /// Simulated seconds of the final settle.
    pub final_time: f32,
}

impl Default for SettleOptions {
    fn default() -> Self {
        Self { rounds: 2, round_time: 0.6, final_time: 0.8 }
    }
}

/// A scene loaded into physics and settled: the template every trial clones.
#[derive(Clone)]
pub struct SimScene {
    /// The generated scene (labelled geometry).
    pub scene: Scene,
    /// The settled world (robot parked).
    pub world: World,
    /// Every body of the scene.
    pub parts: Vec<Part>,
    /// Per organ: its part indices, base first (empty for an organ without faces).
    pub organ_parts: Vec<Vec<usize>>,
    /// Per organ, per vertex: its position in its body's frame.
    pub local_vertices: Vec<Vec<Vec3>>,
    /// Per organ, per vertex: index into `organ_parts[organ]`.
    pub vertex_part: Vec<Vec<u8>>,
    /// Every joint.
    pub joints: Vec<JointInfo>,
    /// Per organ: indices into `joints` of the joints of its chain (joint `s` ends at segment `s`).
    pub organ_joints: Vec<Vec<usize>>,
    /// The robot's kinematic body and colliders.
    pub robot_body: RigidBodyHandle,
    /// The robot's colliders.
    pub robot_colliders: Vec<ColliderHandle>,
    /// Contact filter for overlapping rest pairs.
    pub filter: PairFilter,
    /// Settling quality.
    pub settle: SettleReport,
    /// Relative rotation (parent⁻¹ · child) of every joint in the settled world.
    pub settled_relative: Vec<Rotation>,
    /// Per organ: the box of its colliders in the settled world (`None` without a body).
    pub organ_bounds: Vec<Option<Aabb>>,
    /// The robot's tool centre point in its body frame ([`Robot::tcp`]).
    pub robot_tcp: Vec3,
    /// Largest half-extent of a robot collider's box, metres.
    pub robot_extent: f32,
    /// What a trial world simulates ([`Self::trial_world`]).
    pub local: LocalPhysics,
    /// Per part: its settled island ([`super::local::settled_islands`]).
    pub body_island: Vec<usize>,
}

/// Physics model settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhysicsOptions {
    /// Largest static sag of a leaf joint, radians.
    pub leaf_sag_rad: f32,
    /// Leaf damping ratio.
    pub leaf_damping_ratio: f32,
    /// Largest static sag of a peduncle or fruit joint, radians.
    pub fruit_sag_rad: f32,
    /// Fruit/peduncle damping ratio.
    pub fruit_damping_ratio: f32,
    /// Settling schedule.
    pub settle: SettleOptions,
    /// What a trial world simulates: only what the trial's pushes can reach (the default), or
    /// the whole settled world ([`super::local`]).
    pub local: LocalPhysics,
}

impl Default for PhysicsOptions {
    fn default() -> Self {
        Self {
            leaf_sag_rad: leaf::LEAF_SAG_RAD,
            leaf_damping_ratio: leaf::LEAF_DAMPING_RATIO,
            fruit_sag_rad: leaf::FRUIT_SAG_RAD,
            fruit_damping_ratio: leaf::FRUIT_DAMPING_RATIO,
            settle: SettleOptions::default(),
            local: LocalPhysics::default(),
        }
    }
}

fn motor_joint(anchor: Vec3, parent: &Pose, child: &Pose, rest_offset: Rotation, spring: Spring) -> SphericalJoint {
    let k = leaf::rapier_stiffness(spring.stiffness);
    let mut j = SphericalJointBuilder::new()
        .local_frame1(Pose::from_parts(parent.inverse_transform_point(anchor), parent.rotation.inverse()))
        .local_frame2(Pose::from_parts(child.inverse_transform_point(anchor), child.rotation.inverse() * rest_offset))
        .contacts_enabled(false)
        .build();
    for axis in [JointAxis::AngX, JointAxis::AngY, JointAxis::AngZ] {
        j.set_motor_model(axis, MotorModel::ForceBased);
        j.set_motor_position(axis, 0.0, k, spring.damping);
    }
    j
}

impl SimScene {
    /// Loads `scene` into physics with `robot` parked, and settles it.
    pub fn build(scene: &Scene, robot: &Robot, opts: &PhysicsOptions) -> Result<Self> {
        if scene.organs.is_empty() {
            bail!("scene has no organs");
        }
        for o in &scene.organs {
            if o.mesh.faces.is_empty() && matches!(o.class, OrganClass::Fruit | OrganClass::Leaf) {
                bail!(
                    "organ {} ({}) has no mesh faces: the push benchmark needs organ meshes (meshes.ply)",
                    o.id,
                    o.class.name()
                );
            }
        }
        let mut w = World::empty();
        let n = scene.organs.len();
        let mut parts: Vec<Part> = Vec::new();
        let mut organ_parts = vec![Vec::new(); n];
        let mut local_vertices = vec![Vec::new(); n];
        let mut vertex_part = vec![Vec::new(); n];
        let mut chains: Vec<Option<OrganChain>> = vec![None; n];
        // Organs riding on another organ's body (fruits on their peduncle), no joint of their own.
        let mut hosted: Vec<Option<OrganChain>> = vec![None; n];
        for o in &scene.organs {
            let i = o.id as usize;
            if o.class == OrganClass::Stem {
                if o.mesh.faces.is_empty() {
                    continue;
                }
                let body = w.bodies.insert(RigidBodyBuilder::fixed().build());
                let col = ColliderBuilder::new(stem_shape(o)?)
                    .collision_groups(groups(G_STEM))
                    .friction(FRICTION)
                    .active_hooks(ActiveHooks::FILTER_CONTACT_PAIRS)
                    .build();
                let ch = w.colliders.insert_with_parent(col, body, &mut w.bodies);
                organ_parts[i].push(parts.len());
                parts.push(Part { organ: o.id, segment: 0, body, colliders: vec![ch], rest: Pose::IDENTITY });
                local_vertices[i] = o.mesh.vertices.clone();
                vertex_part[i] = vec![0; o.mesh.vertices.len()];
                continue;
            }
            let Some(chain) = leaf::organ_chain(o) else { continue };
            let group = if o.class == OrganClass::Leaf { G_LEAF } else { G_FRUIT };
            // A fruit rides on its peduncle's body (see the module docs).
            let host = match (o.class, o.parent) {
                (OrganClass::Fruit, Some(p))
                    if scene.organs.get(p as usize).is_some_and(|q| q.class == OrganClass::Peduncle) =>
                {
                    organ_parts.get(p as usize).and_then(|v| v.first()).copied()
                }
                _ => None,
            };
            let mut frames = Vec::with_capacity(chain.segments.len());
            for (s, seg) in chain.segments.iter().enumerate() {
                let (body, rest) = match host {
                    Some(hp) => (parts[hp].body, parts[hp].rest),
                    None => {
                        let rest = Pose::from_translation(seg.com);
                        (w.bodies.insert(RigidBodyBuilder::dynamic().pose(rest).build()), rest)
                    }
                };
                let local: Vec<Vec3> = seg.hull_points.iter().map(|p| *p - seg.com).collect();
                let col = ColliderBuilder::convex_hull(&local)
                    .ok_or_else(|| anyhow::anyhow!("organ {} segment {s}: degenerate convex hull", o.id))?
                    .position(Pose::from_translation(seg.com - rest.translation))
                    .collision_groups(groups(group))
                    .friction(FRICTION)
                    .active_hooks(ActiveHooks::FILTER_CONTACT_PAIRS)
                    .mass_properties(seg.mass_properties())
                    .build();
                let ch = w.colliders.insert_with_parent(col, body, &mut w.bodies);
                organ_parts[i].push(parts.len());
                parts.push(Part { organ: o.id, segment: s as u8, body, colliders: vec![ch], rest });
                frames.push(rest.translation);
            }
            local_vertices[i] =
                o.mesh.vertices.iter().zip(&chain.vertex_segment).map(|(v, &s)| *v - frames[s as usize]).collect();
            vertex_part[i] = chain.vertex_segment.clone();
            if host.is_none() {
                chains[i] = Some(chain);
            } else {
                hosted[i] = Some(chain);
            }
        }

        // Joints, with the analytic gravity pre-rotation of each rest pose.
        let mut joints = Vec::new();
        let mut organ_joints = vec![Vec::new(); n];
        let g = Vec3::new(0.0, 0.0, -GRAVITY);
        for o in &scene.organs {
            let i = o.id as usize;
            let Some(chain) = &chains[i] else { continue };
            let Some(parent_organ) = o.parent else { continue };
            // Parent part: the parent organ's last segment (a fruit hangs on its peduncle's
            // only segment; leaves and peduncles on their stem).
            let Some(&parent_part) = organ_parts.get(parent_organ as usize).and_then(|p| p.last()) else {
                bail!("organ {}: parent organ {parent_organ} has no body", o.id);
            };
            let (sag, zeta) = if o.class == OrganClass::Leaf {
                (opts.leaf_sag_rad, opts.leaf_damping_ratio)
            } else {
                (opts.fruit_sag_rad, opts.fruit_damping_ratio)
            };
            // Everything hanging below this organ (a peduncle also carries its fruit).
            let mut extra: Vec<(Vec3, f32, f32)> = Vec::new();
            if o.class == OrganClass::Peduncle {
                for f in scene.organs.iter().filter(|f| f.parent == Some(o.id)) {
                    if let Some(c) = &hosted[f.id as usize] {
                        extra.extend(c.segments.iter().map(|s| (s.com, s.mass, s.inertia_about(s.com))));
                    }
                }
            }
            let springs = leaf::chain_springs(chain, sag, zeta, &extra);
            for s in 0..chain.segments.len() {
                let a = chain.anchors[s];
                let mut tau = Vec3::ZERO;
                for seg in &chain.segments[s..] {
                    tau += (seg.com - a).cross(g * seg.mass);
                }
                for (c, m, _) in &extra {
                    tau += (*c - a).cross(g * *m);
                }
                let theta = tau / springs[s].stiffness;
                let offset = Rotation::from_scaled_axis(theta);
                let parent = if s == 0 { parent_part } else { organ_parts[i][s - 1] };
                let child = organ_parts[i][s];
                let j = motor_joint(a, &parts[parent].rest, &parts[child].rest, offset, springs[s]);
                let handle = w.joints.insert(parts[parent].body, parts[child].body, j, true);
                organ_joints[i].push(joints.len());
                joints.push(JointInfo { parent, child, handle, spring: springs[s] });
            }
        }

        // The robot, parked.
        let park = Pose::from_translation(PARK);
        let robot_body = w.bodies.insert(RigidBodyBuilder::kinematic_position_based().pose(park).build());
        let mut robot_colliders = Vec::new();
        for (shape, pose) in &robot.shapes {
            let col = ColliderBuilder::new(shape.clone())
                .position(*pose)
                .collision_groups(groups(G_FINGER))
                .friction(FRICTION)
                .active_hooks(ActiveHooks::FILTER_CONTACT_PAIRS)
                .build();
            robot_colliders.push(w.colliders.insert_with_parent(col, robot_body, &mut w.bodies));
        }

        let filter = rest_overlaps(&w);
        let robot_extent = robot_colliders
            .iter()
            .filter_map(|&c| w.colliders.get(c))
            .map(|c| {
                let b = c.shape().compute_local_aabb();
                (b.maxs - b.mins).max_element() * 0.5
            })
            .fold(0.0f32, f32::max);
        let mut sim = Self {
            scene: scene.clone(),
            world: w,
            parts,
            organ_parts,
            local_vertices,
            vertex_part,
            joints,
            organ_joints,
            robot_body,
            robot_colliders,
            filter,
            settle: SettleReport::default(),
            settled_relative: Vec::new(),
            organ_bounds: Vec::new(),
            robot_tcp: robot.tcp,
            robot_extent,
            local: opts.local,
            body_island: Vec::new(),
        };
        sim.settle(&opts.settle);
        Ok(sim)
    }

    fn reset_to_rest(&mut self) {
        for p in &self.parts {
            if let Some(b) = self.world.bodies.get_mut(p.body)
                && b.is_dynamic()
            {
                b.set_position(p.rest, true);
                b.set_linvel(Vec3::ZERO, true);
                b.set_angvel(Vec3::ZERO, true);
            }
        }
    }

    fn run(&mut self, seconds: f32, contacts: bool) -> usize {
        let steps = (seconds / DT).round() as usize;
        let mut pipeline = PhysicsPipeline::new();
        for _ in 0..steps {
            if contacts {
                self.world.step(&mut pipeline, &self.filter);
            } else {
                self.world.step(&mut pipeline, &NoContacts);
            }
        }
        steps
    }

    /// The world a trial starts from, for the pushes it will run in order (leaf, plan): a clone of
    /// the settled world in which, with [`Self::local`] enabled, every organ body out of reach of
    /// the pushes is fixed at its settled pose ([`super::local`]). The one place a trial world is
    /// made, so what a push can touch is decided here and nowhere else. Every handle of
    /// [`Self::parts`] is valid in it.
    pub fn trial_world(&self, pushes: &[(u32, &super::push::PushPlan)]) -> World {
        let mut world = self.world.clone();
        if self.local.enabled {
            super::local::freeze_out_of_reach(self, &mut world, pushes, &self.local);
        }
        world
    }

    /// Relative rotation parent⁻¹ · child of joint `j` in `world`.
    pub fn relative_rotation(&self, world: &World, j: usize) -> Rotation {
        let info = &self.joints[j];
        let rp = world.bodies[self.parts[info.parent].body].position().rotation;
        let rc = world.bodies[self.parts[info.child].body].position().rotation;
        rp.inverse() * rc
    }

    fn settle(&mut self, opts: &SettleOptions) {
        let mut steps = 0;
        for _ in 0..opts.rounds {
            // Gravity alone: a leaf resting on another must not be "corrected" for the contact.
            self.reset_to_rest();
            steps += self.run(opts.round_time, false);
            // Rest bodies have identity rotation, so the residual relative rotation is the error;
            // fold it into the child frame: f2 ← f2 · E.
            let errors: Vec<Rotation> =
                (0..self.joints.len()).map(|j| self.relative_rotation(&self.world, j)).collect();
            for (j, e) in errors.into_iter().enumerate() {
                let h = self.joints[j].handle;
                if let Some(joint) = self.world.joints.get_mut(h, true) {
                    let mut f2 = joint.data.local_frame2;
                    f2.rotation = (f2.rotation * e).normalize();
                    joint.data.set_local_frame2(f2);
                }
            }
        }
        self.reset_to_rest();
        steps += self.run(opts.final_time, true);
        // Put the settled scene to sleep: a trial then only simulates what the robot disturbs
        // (contacts and joints wake bodies). Residual motion after the final settle is below the
        // displacement the report measures.
        for p in &self.parts {
            if let Some(b) = self.world.bodies.get_mut(p.body)
                && b.is_dynamic()
            {
                b.sleep();
            }
        }
        let mut pipeline = PhysicsPipeline::new();
        self.world.step(&mut pipeline, &self.filter);
        steps += 1;
        self.settled_relative = (0..self.joints.len()).map(|j| self.relative_rotation(&self.world, j)).collect();
        self.organ_bounds = self
            .organ_parts
            .iter()
            .map(|parts| {
                let mut boxes = parts
                    .iter()
                    .flat_map(|&p| self.parts[p].colliders.iter())
                    .filter_map(|&c| self.world.colliders.get(c))
                    .map(|c| c.compute_aabb());
                let first = boxes.next()?;
                Some(boxes.fold(first, |a, b| a.merged(&b)))
            })
            .collect();
        self.body_island = super::local::settled_islands(self);
        // Displacement between labelled and settled geometry.
        let posed: Vec<Vec<Vec3>> = self.scene.organs.iter().map(|o| self.posed_vertices(&self.world, o.id)).collect();
        self.settle = SettleReport::measure(&self.scene, &posed, steps, self.world.islands.active_bodies().count());
    }

    /// World positions of organ `organ`'s mesh vertices in `world`.
    pub fn posed_vertices(&self, world: &World, organ: u32) -> Vec<Vec3> {
        let i = organ as usize;
        let parts = &self.organ_parts[i];
        if parts.is_empty() {
            return self.scene.organs[i].mesh.vertices.clone();
        }
        let poses: Vec<Pose> = parts.iter().map(|&p| *world.bodies[self.parts[p].body].position()).collect();
        self.local_vertices[i]
            .iter()
            .zip(&self.vertex_part[i])
            .map(|(v, &s)| poses[s as usize].transform_point(*v))
            .collect()
    }

    /// Whether any body of `organ` differs (bitwise) between `a` and `b`.
    pub fn organ_moved(&self, a: &World, b: &World, organ: u32) -> bool {
        self.organ_parts[organ as usize].iter().any(|&p| {
            let h = self.parts[p].body;
            a.bodies[h].position() != b.bodies[h].position()
        })
    }

    /// Largest joint rotation of `organ`'s chain away from its settled pose in `world`, degrees.
    pub fn max_joint_angle_deg(&self, world: &World, organ: u32) -> f32 {
        self.organ_joints[organ as usize]
            .iter()
            .map(|&j| {
                let d = self.settled_relative[j].inverse() * self.relative_rotation(world, j);
                d.normalize().angle_between(Rotation::IDENTITY).to_degrees()
            })
            .fold(0.0, f32::max)
    }
}

/// A stem's collider: a compound of capsules along its axis, one per two axis segments, with the
/// tapered radius (convex–capsule contacts are ~5× cheaper than convex–trimesh ones).
fn stem_shape(o: &crate::plant::Organ) -> Result<SharedShape> {
    let (r0, r1, height) = match &o.params {
        crate::plant::OrganParams::Stem { base_radius, tip_radius, height, .. } => {
            (*base_radius as f32, *tip_radius as f32, (*height as f32).max(1e-3))
        }
        _ => bail!("organ {}: stem without stem parameters", o.id),
    };
    let axis = &o.skeleton;
    if axis.len() < 2 {
        bail!("stem {}: axis has {} points", o.id, axis.len());
    }
    let z0 = axis[0].z;
    let radius = |p: Vec3| r0 + (r1 - r0) * ((p.z - z0) / height).clamp(0.0, 1.0);
    let mut parts = Vec::new();
    let mut i = 0;
    while i + 1 < axis.len() {
        let j = (i + 2).min(axis.len() - 1);
        let (a, b) = (axis[i], axis[j]);
        let r = radius(a).max(radius(b)).max(1e-4);
        parts.push((Pose::IDENTITY, SharedShape::capsule(a, b, r)));
        i = j;
    }
    Ok(SharedShape::compound(parts))
}

/// Pairs of colliders (from different bodies) that intersect in the rest pose.
fn rest_overlaps(w: &World) -> PairFilter {
    let cols: Vec<(ColliderHandle, &Collider)> = w.colliders.iter().collect();
    let aabbs: Vec<_> = cols.iter().map(|(_, c)| c.compute_aabb()).collect();
    let mut excluded = HashSet::new();
    for i in 0..cols.len() {
        for j in i + 1..cols.len() {
            let (a, b) = (cols[i].1, cols[j].1);
            if a.parent() == b.parent() || !aabbs[i].intersects(&aabbs[j]) {
                continue;
            }
            let overlap = parry3d::query::intersection_test(a.position(), a.shape(), b.position(), b.shape())
                .map(|r| r.intersecting)
                .unwrap_or(true);
            // Also pairs within the contact margin: they would push apart at once.
            let close = overlap
                || parry3d::query::distance(a.position(), a.shape(), b.position(), b.shape())
                    .map(|d| d.distance < 0.001)
                    .unwrap_or(false);
            if close {
                excluded.insert(PairFilter::key(cols[i].0, cols[j].0));
            }
        }
    }
    PairFilter { excluded }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_hanging_segment_sags_by_torque_over_stiffness() {
        // One rigid bar hinged at its end on a fixed body: static sag must be τ/K for the
        // rapier_stiffness() mapping (motor error is sin(θ/2)).
        let mut w = World::empty();
        let base = w.bodies.insert(RigidBodyBuilder::fixed().build());
        let (m, l) = (0.01f32, 0.1f32);
        let com = Vec3::new(l / 2.0, 0.0, 1.0);
        let body = w.bodies.insert(RigidBodyBuilder::dynamic().pose(Pose::from_translation(com)).build());
        let mp = parry3d::mass_properties::MassProperties::new(Vec3::ZERO, m, Vec3::splat(m * l * l / 12.0));
        w.colliders.insert_with_parent(ColliderBuilder::ball(0.01).mass_properties(mp).build(), body, &mut w.bodies);
        let spring = Spring { stiffness: 0.05, damping: 0.002 };
        let anchor = Vec3::new(0.0, 0.0, 1.0);
        let j = motor_joint(anchor, &Pose::IDENTITY, &Pose::from_translation(com), Rotation::IDENTITY, spring);
        w.joints.insert(base, body, j, true);
        let mut pipe = PhysicsPipeline::new();
        for _ in 0..2400 {
            w.step(&mut pipe, &());
        }
        let rot = w.bodies[body].position().rotation;
        let sag = rot.to_scaled_axis().length();
        let expected = m * GRAVITY * l / 2.0 / spring.stiffness; // small-angle τ/K
        assert!((sag - expected).abs() / expected < 0.05, "sag {sag} rad, expected {expected}");
    }
}
