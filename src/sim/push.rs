//! The push primitive: for fruit i, direction k and leaf j, move the robot's tool centre point
//! (TCP) by kinematic position control along a straight-line path, and watch for blow-ups.
//!
//! **Plan** (all in the settled scene, in the view plane of d_k):
//! 1. *Target point* P: the centroid of the silhouette pixels leaf j covers (the part of the leaf
//!    that covers the most of the fruit), snapped to the leaf's nearest voxel point.
//! 2. *Sweep direction* s: in the view plane, away from the fruit's centre, along the direction
//!    the leaf can actually swing: perpendicular to the line from its stem socket to P (a leaf
//!    is inextensible, so a sweep along its own length only slides under it — measured gain 0.12
//!    instead of 0.68 on the single-leaf test); the side is the one facing away from the fruit's
//!    centre. Straight away from the centre when the socket is within 1 cm of P in view.
//! 3. *Edge start* E: walking from P against s, the last point still on leaf j's footprint (its
//!    projected voxels); the finger starts `contact_radius + clearance` beyond E, beside the leaf
//!    on the fruit-centre side. A rigid-segment leaf can only be moved sideways by its edge:
//!    pressing its face pushes it back onto the fruit.
//! 4. *Depth*: for a finger pointing along −d_k (kinematic mount), the TCP goes to just behind
//!    the part of leaf j in front of the fruit (1.5 r behind the deepest such leaf point, but at
//!    least r + 2 mm in front of the fruit's nearest point; r = the robot's contact radius), so the finger's side spans the leaf; for a
//!    finger at another angle (gantry), to P's depth.
//!
//! **Motion**: start `standoff` in front (along +d_k) of the edge start, approach along −d_k
//! at `approach_speed`; then the sweep primitive moves along s to `push_distance` beyond P at
//! `speed` ([`sweep_on`]), the hold primitive on an arc about the leaf's socket re-aimed at the
//! part of the leaf that still covers the fruit until it clears, coming in again behind the leaf
//! when it slips off the finger ([`hold_on`]); both hold for
//! `hold` seconds. A trial stops early on a blow-up: a non-finite body state, a body faster than
//! [`MAX_LINEAR_SPEED`] / [`MAX_ANGULAR_SPEED`], or Rapier quarantining a body.

use super::engine::PushTask;
use super::hold::{HoldController, HoldStep};
use super::measure::{Render, Renderer};
use super::model::TrialRun;
use super::physics::{DT, SimScene, World};
use super::robot::{Mount, Robot};
use crate::error::{Setting, SettingError};
use crate::occlusion::zbuffer::DirectionView;
use parry3d::math::{Pose, Rotation, Vec3};
use rapier3d::prelude::*;

/// Blow-up bound on any body's linear speed, m/s (the finger moves at ≤ 0.25 m/s).
pub const MAX_LINEAR_SPEED: f32 = 10.0;
/// Blow-up bound on any body's angular speed, rad/s.
pub const MAX_ANGULAR_SPEED: f32 = 300.0;

/// Control rate of the push-and-hold stop check, Hz (every 4th physics step at 240 Hz): the rate
/// of a camera a real robot could check the view with.
pub const CONTROL_HZ: f32 = 60.0;
/// A pushed leaf covering at most this share of the fruit's silhouette no longer covers it (one
/// pixel in a hundred: splatting leaves stray edge pixels that no push removes).
pub const CLEAR_SHARE: f64 = 0.01;
/// Default leaf-safety force limit, newtons: see [`PushParams::max_force`].
pub const DEFAULT_MAX_FORCE: f32 = 2.0;

pub use super::hold::{
    ARC_MAX_ANGLE, ARC_MIN_RADIUS, RADIAL_SHARE, REAIM_MAX, REAIM_MIN_TRAVEL, SLIP_MIN_DEG, SLIP_SPRING_BACK, SLIP_TIME,
};

/// How the finger pushes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Primitive {
    /// Push and hold until clear: after the approach the finger moves along the sweep direction
    /// while the pushed leaf still covers the fruit in the view (checked at [`CONTROL_HZ`] on the
    /// posed geometry), and stops when it no longer does, when the travel reaches
    /// [`PushParams::max_push`], or when the robot's contact force exceeds
    /// [`PushParams::max_force`]; then it holds and the view is measured while holding.
    #[default]
    Hold,
    /// The v1 straight sweep: `push_distance` beyond the target point, then the hold.
    Sweep,
}

impl Primitive {
    /// Every primitive.
    pub const ALL: [Primitive; 2] = [Primitive::Hold, Primitive::Sweep];

    /// Name as written on the command line and in scenarios.
    pub fn name(self) -> &'static str {
        match self {
            Primitive::Hold => "hold",
            Primitive::Sweep => "sweep",
        }
    }
}

impl std::fmt::Display for Primitive {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Primitive {
    type Err = crate::error::UnknownName;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| crate::error::UnknownName::new("primitive", s, &Self::ALL.map(Self::name)))
    }
}

/// Why a push stopped moving the finger.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopReason {
    /// The sweep primitive's path ended.
    #[default]
    SweepEnd,
    /// Hold: the pushed leaf no longer covers the fruit in view.
    Clear,
    /// Hold: the travel reached `max_push`.
    MaxPush,
    /// Hold: the robot's contact force exceeded `max_force`.
    MaxForce,
}

impl StopReason {
    /// Name as written in `trials.csv`.
    pub fn name(self) -> &'static str {
        match self {
            StopReason::SweepEnd => "sweep-end",
            StopReason::Clear => "clear",
            StopReason::MaxPush => "max-push",
            StopReason::MaxForce => "max-force",
        }
    }
}

/// Push settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PushParams {
    /// How the finger pushes.
    pub primitive: Primitive,
    /// Hold primitive: the longest travel along the sweep direction from the start beside the
    /// leaf edge, metres (default 0.15).
    pub max_push: f32,
    /// Hold primitive: the finger stops when its contact force (largest contact impulse of a step
    /// over the step) exceeds this, newtons. A leaf-safety limit; the default 2 N is a chosen
    /// value, not a measured leaf strength: it lies above the forces the hold primitive needs to
    /// swing a leaf of the default canopy aside (its pushes that clear stay below it) and below
    /// the several newtons a stem or a fruit pushes back with (docs/design.md#push-and-hold).
    pub max_force: f32,
    /// Sweep length beyond the target point, metres (default 6 cm).
    pub push_distance: f32,
    /// Sweep speed, m/s.
    pub speed: f32,
    /// Approach speed along −d_k, m/s.
    pub approach_speed: f32,
    /// Start distance in front of the edge start along +d_k, metres.
    pub standoff: f32,
    /// Hold time before measuring, seconds.
    pub hold: f32,
    /// Gap between the finger and the leaf edge at the start, metres.
    pub clearance: f32,
}

impl Default for PushParams {
    fn default() -> Self {
        Self {
            primitive: Primitive::Hold,
            max_push: 0.15,
            max_force: DEFAULT_MAX_FORCE,
            push_distance: 0.06,
            speed: 0.15,
            approach_speed: 0.25,
            standoff: 0.05,
            hold: 0.25,
            clearance: 0.004,
        }
    }
}

impl PushParams {
    /// Checks every field against its sane range ([`PushParams::RANGES`]): beyond them a trial
    /// simulates minutes of physics (a speed of 1e-9 m/s, a hold of 1e9 s) or pushes through
    /// the whole canopy.
    pub fn validate(&self) -> Result<(), SettingError> {
        let values = [
            self.push_distance,
            self.speed,
            self.approach_speed,
            self.standoff,
            self.hold,
            self.clearance,
            self.max_push,
            self.max_force,
        ];
        for ((setting, lo, hi, open_low), v) in Self::RANGES.into_iter().zip(values) {
            let inside = v.is_finite() && v <= hi && if open_low { v > lo } else { v >= lo };
            if !inside {
                let low = if open_low { "(" } else { "[" };
                return Err(SettingError::new(setting, format!("{v} is outside {low}{lo}, {hi}]")));
            }
        }
        Ok(())
    }

    /// Each field's range, in field order: setting, lower bound, upper bound, whether the lower
    /// bound is excluded (docs/design.md#sane-ranges).
    pub const RANGES: [(Setting, f32, f32, bool); 8] = [
        (Setting::PushDistance, 0.0, 0.3, true),
        (Setting::Speed, 0.01, 2.0, false),
        (Setting::ApproachSpeed, 0.01, 2.0, false),
        (Setting::Standoff, 0.0, 0.5, false),
        (Setting::Hold, 0.0, 10.0, false),
        (Setting::Clearance, 0.0, 0.05, false),
        (Setting::MaxPush, 0.0, 0.5, true),
        (Setting::MaxForce, 0.0, 100.0, true),
    ];
}

/// A planned push.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PushPlan {
    /// Target point P on the leaf, world.
    pub target: Vec3,
    /// TCP waypoints: start, end of approach, end of sweep.
    pub waypoints: [Vec3; 3],
    /// Tip-link rotation during the push.
    pub rotation: Rotation,
    /// Sweep direction (unit, view plane).
    pub sweep: Vec3,
    /// View direction d_k.
    pub d: Vec3,
    /// The hinge the hold primitive's arc turns about, world: the leaf's stem socket as the
    /// planner knows it ([`PlanGeometry::socket`]); `None` when it does not (the hold then
    /// moves straight along `sweep`).
    pub pivot: Option<Vec3>,
}

/// What a push is planned from: the fruit's view along d_k with its occluders, the pushed leaf's
/// and the fruit's points, and where the leaf joins its stem. [`plan_push`] takes them from the
/// complete settled scene; `sgdor push --observation` from an observed cloud (the robot plans
/// on what its cameras saw, docs/design.md#what-consumers-see).
#[derive(Clone, Copy, Debug)]
pub struct PlanGeometry<'a> {
    /// The fruit's pixels along d_k and their occluders (pixel = voxel size).
    pub view: &'a DirectionView,
    /// The pushed leaf's points, world.
    pub leaf_points: &'a [Vec3],
    /// The fruit's points, world.
    pub fruit_points: &'a [Vec3],
    /// The leaf's stem socket (its hinge), world; `None` when unknown (the sweep then points
    /// straight away from the fruit centre and the hold moves straight, not on an arc).
    pub socket: Option<Vec3>,
}

/// What happened during a push.
#[derive(Clone)]
pub struct PushRun {
    /// The world at the end of the hold (or at the blow-up).
    pub world: World,
    /// `Some(reason)` if the trial stopped on a blow-up or an unreachable target.
    pub failure: Option<String>,
    /// Largest contact impulse between the robot and anything in one step, N·s.
    pub max_impulse: f32,
    /// Largest joint rotation of the pushed leaf away from its settled pose, degrees.
    pub max_joint_deg: f32,
    /// Whether the robot touched the pushed leaf.
    pub touched: bool,
    /// Steps simulated.
    pub steps: usize,
    /// Robot tip-link pose at the end.
    pub robot_pose: Pose,
    /// Why the finger stopped.
    pub stop: StopReason,
    /// Travel of the finger along the sweep direction from the start beside the leaf, metres.
    pub travel: f32,
    /// Largest contact force of a step (impulse over the step) of the robot on the pushed leaf
    /// (hold) or on anything (sweep), newtons.
    pub peak_force: f32,
    /// Hold: largest contact force of a step of the robot on organs other than the pushed leaf
    /// (they do not stop the push), newtons; 0 for the sweep.
    pub peak_force_other: f32,
    /// The pushed leaf's largest joint rotation from its settled pose at the end, degrees.
    pub final_joint_deg: f32,
}

impl PushRun {
    /// The backend-independent record of this run: posed vertices of the organs that moved.
    pub fn trial_run(&self, sim: &SimScene) -> TrialRun {
        let posed = sim
            .scene
            .organs
            .iter()
            .map(|o| sim.organ_moved(&self.world, &sim.world, o.id).then(|| sim.posed_vertices(&self.world, o.id)))
            .collect();
        TrialRun {
            posed,
            robot_pose: self.robot_pose,
            failure: self.failure.clone(),
            max_impulse: self.max_impulse,
            max_joint_deg: self.max_joint_deg,
            touched: self.touched,
            steps: self.steps,
            peak_stress: None,
            stop: self.stop,
            travel: self.travel,
            final_joint_deg: Some(self.final_joint_deg),
            peak_force: self.peak_force,
            peak_force_other: self.peak_force_other,
        }
    }
}

/// Plans a push of `leaf` for `fruit` seen along `d`, from the settled render `before`;
/// `None` if the leaf covers no silhouette pixel (there is nothing of it to push out of view).
pub fn plan_push(
    renderer: &Renderer,
    before: &Render,
    fruit: u32,
    d: Vec3,
    leaf: u32,
    robot: &Robot,
    params: &PushParams,
) -> Option<PushPlan> {
    let geometry = PlanGeometry {
        view: &before.view,
        leaf_points: renderer.points_of(leaf),
        fruit_points: renderer.points_of(fruit),
        socket: renderer.scene.organs.get(leaf as usize).map(|o| o.socket),
    };
    plan_push_on(&geometry, renderer.params.voxel_size, d, leaf, robot, params)
}

/// Plans a push of `leaf` seen along `d` from `geometry` (pixel size `s`, metres); `None` if the
/// leaf covers no pixel of the fruit in `geometry.view` or either has no points.
pub fn plan_push_on(
    geometry: &PlanGeometry<'_>,
    s: f32,
    d: Vec3,
    leaf: u32,
    robot: &Robot,
    params: &PushParams,
) -> Option<PushPlan> {
    let (u, v) = crate::occlusion::view::view_basis(d);
    let view = geometry.view;
    let covered: Vec<usize> = view
        .pixels
        .iter()
        .enumerate()
        .filter(|(_, p)| p.as_ref().is_some_and(|o| o.contains(&leaf)))
        .map(|(i, _)| i)
        .collect();
    if covered.is_empty() {
        return None;
    }
    let w = view.width.max(1);
    let px_uv = |i: usize| -> (f32, f32) {
        let (a, b) = ((i % w) as i32 + view.origin_px[0], (i / w) as i32 + view.origin_px[1]);
        ((a as f32 + 0.5) * s, (b as f32 + 0.5) * s)
    };
    let (mut cu, mut cv) = (0.0f32, 0.0f32);
    for &i in &covered {
        let (a, b) = px_uv(i);
        cu += a;
        cv += b;
    }
    let (cu, cv) = (cu / covered.len() as f32, cv / covered.len() as f32);
    let (leaf_pts, fruit_pts) = (geometry.leaf_points, geometry.fruit_points);
    if leaf_pts.is_empty() || fruit_pts.is_empty() {
        return None;
    }
    let uv = |p: Vec3| (p.dot(u), p.dot(v));
    let target = *leaf_pts.iter().min_by(|a, b| {
        let (da, db) = (uv(**a), uv(**b));
        let ea = (da.0 - cu).powi(2) + (da.1 - cv).powi(2);
        let eb = (db.0 - cu).powi(2) + (db.1 - cv).powi(2);
        ea.total_cmp(&eb)
    })?;
    let fc = fruit_pts.iter().copied().sum::<Vec3>() / fruit_pts.len() as f32;
    let (fu, fv) = uv(fc);
    let dir = sweep_direction(geometry.socket.map(uv), (cu, cv), (fu, fv));
    // The leaf's footprint, at pixel resolution with the splat radius.
    let mut foot = std::collections::HashSet::new();
    for p in leaf_pts {
        let (a, b) = uv(*p);
        let (pa, pb) = (a / s, b / s);
        for da in -1..=1 {
            for db in -1..=1 {
                let (qa, qb) = ((pa - 0.5).floor() as i32 + da, (pb - 0.5).floor() as i32 + db);
                let (du, dv) = (qa as f32 + 0.5 - pa, qb as f32 + 0.5 - pb);
                if du * du + dv * dv <= crate::occlusion::zbuffer::SPLAT_RADIUS.powi(2) {
                    foot.insert((qa, qb));
                }
            }
        }
    }
    let on = |a: f32, b: f32| foot.contains(&((a / s).floor() as i32, (b / s).floor() as i32));
    let step = 0.5 * s;
    let mut last = 0.0f32;
    let mut t = 0.0f32;
    while t < 0.5 {
        t += step;
        if on(cu - dir.0 * t, cv - dir.1 * t) {
            last = t;
        } else if t - last > 2.0 * s {
            break;
        }
    }
    let back = last + robot.contact_radius + params.clearance;
    let (su, sv) = (cu - dir.0 * back, cv - dir.1 * back);
    let (eu, ev) = match params.primitive {
        Primitive::Sweep => (cu + dir.0 * params.push_distance, cv + dir.1 * params.push_distance),
        // The hold primitive's farthest point: `max_push` of travel from the start.
        Primitive::Hold => (su + dir.0 * params.max_push, sv + dir.1 * params.max_push),
    };
    let rotation = robot.tip_rotation(-d);
    let pointing = rotation * Vec3::Z;
    let depth = if pointing.dot(-d) > 0.9 {
        // Deepest leaf point in front of the fruit silhouette, from the covered pixels' points.
        let fruit_front = fruit_pts.iter().map(|p| p.dot(d)).fold(f32::NEG_INFINITY, f32::max);
        let in_front: Vec<f32> = leaf_pts
            .iter()
            .filter(|p| {
                let (a, b) = uv(**p);
                let (ia, ib) = ((a / s).floor() as i32 - view.origin_px[0], (b / s).floor() as i32 - view.origin_px[1]);
                ia >= 0
                    && ib >= 0
                    && (ia as usize) < view.width
                    && (ib as usize) < view.height
                    && view.pixels[ib as usize * w + ia as usize].is_some()
            })
            .map(|p| p.dot(d))
            .collect();
        let deepest = in_front.iter().copied().fold(f32::INFINITY, f32::min);
        let deepest = if deepest.is_finite() { deepest } else { target.dot(d) };
        (deepest - 1.5 * robot.contact_radius).max(fruit_front + robot.contact_radius + 0.002)
    } else {
        target.dot(d)
    };
    let at = |a: f32, b: f32| u * a + v * b + d * depth;
    let approach_end = at(su, sv);
    Some(PushPlan {
        target,
        waypoints: [approach_end + d * params.standoff, approach_end, at(eu, ev)],
        rotation,
        sweep: (u * dir.0 + v * dir.1).normalize(),
        d,
        pivot: geometry.socket,
    })
}

/// The sweep direction in view-plane coordinates: the direction in which the leaf can swing
/// about its stem socket (perpendicular to the socket → P line), on the side away from the
/// fruit's centre; straight away from the centre when the socket is within 1 cm of P in view
/// (looking along the leaf); the view basis u when P sits on the centre.
fn sweep_direction(socket: Option<(f32, f32)>, p: (f32, f32), c: (f32, f32)) -> (f32, f32) {
    let norm = |x: (f32, f32)| (x.0 * x.0 + x.1 * x.1).sqrt();
    let away = (p.0 - c.0, p.1 - c.1);
    let socket = socket.unwrap_or(p);
    let r = (p.0 - socket.0, p.1 - socket.1);
    let dir = if norm(r) >= 0.01 {
        let n = (-r.1 / norm(r), r.0 / norm(r));
        let side = n.0 * away.0 + n.1 * away.1;
        if side < 0.0 { (-n.0, -n.1) } else { n }
    } else {
        away
    };
    let l = norm(dir);
    if l > 1e-6 { (dir.0 / l, dir.1 / l) } else { (1.0, 0.0) }
}

/// The finger's tool-point trajectory: straight legs at constant speed, then a hold. Every
/// backend and leaf model steps the same trajectory, so they all see the same finger motion.
#[derive(Clone, Debug, PartialEq)]
pub struct FingerPath {
    /// `(point, speed)`: the first point is the start (its speed unused), each later one ends a
    /// leg travelled at its speed (m/s).
    pub legs: Vec<(Vec3, f32)>,
    /// End time of each leg (the first entry is 0), seconds.
    pub times: Vec<f32>,
    /// Hold at the last point, seconds.
    pub hold: f32,
}

impl FingerPath {
    /// A path through `legs`, holding `hold` seconds at the end.
    pub fn new(legs: &[(Vec3, f32)], hold: f32) -> Self {
        let mut times = vec![0.0f32];
        for w in legs.windows(2) {
            let t = times.last().copied().unwrap_or(0.0) + (w[1].0 - w[0].0).length() / w[1].1.max(1e-6);
            times.push(t);
        }
        Self { legs: legs.to_vec(), times, hold }
    }

    /// The push of `plan`: start → approach end at the approach speed → sweep end at the sweep
    /// speed, then the hold.
    pub fn of_plan(plan: &PushPlan, params: &PushParams) -> Self {
        Self::new(
            &[(plan.waypoints[0], 0.0), (plan.waypoints[1], params.approach_speed), (plan.waypoints[2], params.speed)],
            params.hold,
        )
    }

    /// Steps of length `dt` that cover the motion and the hold.
    pub fn steps(&self, dt: f32) -> usize {
        ((self.times.last().copied().unwrap_or(0.0) + self.hold) / dt).ceil() as usize
    }

    /// The tool point at time `t`.
    pub fn tcp_at(&self, t: f32) -> Vec3 {
        let path = &self.legs;
        let times = &self.times;
        let leg = times.iter().position(|&e| e >= t).unwrap_or(times.len()).clamp(1, path.len().max(1)) - 1;
        if leg + 1 < path.len() && t <= *times.last().unwrap_or(&0.0) {
            let (a, b) = (path[leg].0, path[leg + 1].0);
            let span = (times[leg + 1] - times[leg]).max(1e-9);
            a.lerp(b, ((t - times[leg]) / span).clamp(0.0, 1.0))
        } else {
            path.last().map(|p| p.0).unwrap_or(Vec3::ZERO)
        }
    }
}

/// Checks every rigid body the solver touched for a blow-up (soft bodies' internal frames are
/// left to the soft-leaf checks).
pub fn blow_up(world: &World, pipeline: &PhysicsPipeline) -> Option<String> {
    if !pipeline.quarantine().is_empty() {
        return Some("rapier quarantined a non-finite body".to_string());
    }
    for h in world.islands.active_bodies() {
        let b = &world.bodies[h];
        if b.is_soft_frame() {
            continue;
        }
        let (p, lv, av) = (b.position(), b.linvel(), b.angvel());
        if !(p.translation.is_finite() && p.rotation.is_finite() && lv.is_finite() && av.is_finite()) {
            return Some("non-finite body state".to_string());
        }
        if lv.length() > MAX_LINEAR_SPEED {
            return Some(format!("linear speed {:.1} m/s", lv.length()));
        }
        if av.length() > MAX_ANGULAR_SPEED {
            return Some(format!("angular speed {:.0} rad/s", av.length()));
        }
    }
    None
}

/// Moves the robot's TCP along `path` (`(point, speed)` legs after the first point), then holds
/// for `hold` seconds, tracking contacts with `leaf` and its joint angles.
fn drive(
    sim: &SimScene,
    world: &mut World,
    robot: &Robot,
    rot: Rotation,
    path: &[(Vec3, f32)],
    hold: f32,
    leaf: Option<u32>,
) -> (Option<String>, f32, f32, bool, usize) {
    let leaf_colliders: Vec<ColliderHandle> = leaf
        .map(|l| sim.organ_parts[l as usize].iter().flat_map(|&p| sim.parts[p].colliders.iter().copied()).collect())
        .unwrap_or_default();
    let path = FingerPath::new(path, hold);
    let steps = path.steps(DT);
    let mut pipeline = PhysicsPipeline::new();
    let (mut max_impulse, mut max_joint, mut touched) = (0.0f32, 0.0f32, false);
    for step in 1..=steps {
        let tcp = path.tcp_at(step as f32 * DT);
        if let Some(b) = world.bodies.get_mut(sim.robot_body) {
            b.set_next_kinematic_position(robot.tip_pose(tcp, rot));
        }
        world.step(&mut pipeline, &sim.filter);
        if let Some(reason) = blow_up(world, &pipeline) {
            return (Some(reason), max_impulse, max_joint, touched, step);
        }
        for &rc in &sim.robot_colliders {
            for pair in world.narrow.contact_pairs_with(rc) {
                let imp = pair.total_impulse_magnitude();
                if imp.is_finite() {
                    max_impulse = max_impulse.max(imp);
                }
                if imp > 0.0 && (leaf_colliders.contains(&pair.collider1) || leaf_colliders.contains(&pair.collider2)) {
                    touched = true;
                }
            }
        }
        if let Some(l) = leaf {
            max_joint = max_joint.max(sim.max_joint_angle_deg(world, l));
        }
    }
    (None, max_impulse, max_joint, touched, steps)
}

/// Executes a plan on the trial world of this one push with the v1 sweep (whatever
/// `params.primitive` says; [`execute_primitive`] dispatches on it); see [`sweep_on`].
pub fn execute(sim: &SimScene, robot: &Robot, plan: &PushPlan, params: &PushParams, leaf: u32) -> PushRun {
    sweep_on(sim, robot, sim.trial_world(&[(leaf, plan)]), plan, params, leaf)
}

/// The v1 sweep on `world` (the trial world, or the state a cumulative run left): the finger
/// starts `standoff` in front of the edge start, approaches along −d_k, sweeps to the plan's end
/// and holds.
pub fn sweep_on(
    sim: &SimScene,
    robot: &Robot,
    mut world: World,
    plan: &PushPlan,
    params: &PushParams,
    leaf: u32,
) -> PushRun {
    let rot = plan.rotation;
    if let Some(reason) = unreachable(robot, plan) {
        return failed(world, robot, plan, reason);
    }
    let start = robot.tip_pose(plan.waypoints[0], rot);
    if let Some(b) = world.bodies.get_mut(sim.robot_body) {
        b.set_position(start, true);
    }
    let path =
        [(plan.waypoints[0], 0.0), (plan.waypoints[1], params.approach_speed), (plan.waypoints[2], params.speed)];
    let (failure, max_impulse, max_joint_deg, touched, steps) =
        drive(sim, &mut world, robot, rot, &path, params.hold, Some(leaf));
    let robot_pose = *world.bodies[sim.robot_body].position();
    let final_joint_deg = sim.max_joint_angle_deg(&world, leaf);
    PushRun {
        world,
        failure,
        max_impulse,
        max_joint_deg,
        touched,
        steps,
        robot_pose,
        stop: StopReason::SweepEnd,
        travel: (plan.waypoints[2] - plan.waypoints[1]).length(),
        peak_force: max_impulse / DT,
        peak_force_other: 0.0,
        final_joint_deg,
    }
}

/// Why a gantry cannot reach one of the plan's waypoints, if it cannot.
fn unreachable(robot: &Robot, plan: &PushPlan) -> Option<String> {
    let Mount::Gantry(g) = &robot.mount else { return None };
    plan.waypoints
        .iter()
        .find_map(|&w| g.solve(robot.tip_pose(w, plan.rotation).translation).err())
        .map(|e| format!("unreachable: {e}"))
}

/// A run that failed before the first step.
fn failed(world: World, robot: &Robot, plan: &PushPlan, reason: String) -> PushRun {
    PushRun {
        world,
        failure: Some(reason),
        max_impulse: 0.0,
        max_joint_deg: 0.0,
        touched: false,
        steps: 0,
        robot_pose: robot.tip_pose(plan.waypoints[2], plan.rotation),
        stop: StopReason::SweepEnd,
        travel: 0.0,
        peak_force: 0.0,
        peak_force_other: 0.0,
        final_joint_deg: 0.0,
    }
}

/// Executes `task` with its `params.primitive` on the trial world of this one push
/// ([`SimScene::trial_world`]): [`execute`] for the sweep, [`execute_hold`] for push and hold.
pub fn execute_primitive(task: &PushTask) -> PushRun {
    push_on(task, task.sim.trial_world(&[(task.leaf, task.plan)]))
}

/// Runs `task` with its `params.primitive` on `world` ([`sweep_on`] or [`hold_on`]): one push of
/// a cumulative run, from the state the earlier pushes left.
pub fn push_on(task: &PushTask, world: World) -> PushRun {
    let PushTask { sim, robot, plan, params, leaf, .. } = *task;
    match params.primitive {
        Primitive::Sweep => sweep_on(sim, robot, world, plan, params, leaf),
        Primitive::Hold => hold_on(task, world),
    }
}

/// The idealised clip of a cumulative run: every body of `leaf` becomes fixed where it is, at
/// rest (standing for a second effector that holds the leaf where its push left it while the
/// finger goes on to the next leaf; docs/design.md#cumulative-pushes). A fixed body is moved
/// by nothing: the leaf stays exactly at its held pose, and other leaves rest on it as on a stem.
pub fn clip_leaf(sim: &SimScene, world: &mut World, leaf: u32) {
    for &p in &sim.organ_parts[leaf as usize] {
        if let Some(b) = world.bodies.get_mut(sim.parts[p].body) {
            b.set_linvel(Vec3::ZERO, false);
            b.set_angvel(Vec3::ZERO, false);
            b.set_body_type(RigidBodyType::Fixed, true);
        }
    }
}

/// Push and hold until clear ([`Primitive::Hold`]) on the trial world of this one push
/// ([`SimScene::trial_world`]); see [`hold_on`].
pub fn execute_hold(task: &PushTask) -> PushRun {
    hold_on(task, task.sim.trial_world(&[(task.leaf, task.plan)]))
}

/// Push and hold until clear ([`Primitive::Hold`]) on `world` (the trial world, or the state a
/// cumulative run left), a thin loop over the engine-agnostic [`HoldController`]: the approach of the sweep, then the finger moves from the start beside
/// the leaf edge at `speed` on an arc about the leaf's stem socket whose radius follows the part
/// of the leaf that still covers the fruit (the [`HoldController`]'s path);
/// every 1/[`CONTROL_HZ`] s it renders the pushed leaf alone, posed, against the fruit's settled
/// silhouette ([`Renderer::leaf_cover`]) and stops once the leaf covers at most [`CLEAR_SHARE`]
/// of it, once the travel reaches `max_push` (or a quarter turn about the socket), or once the
/// robot's contact force **on the pushed leaf** in a step exceeds `max_force` (contacts with other
/// organs — a fruit, a peduncle, another leaf — do not stop the push: the limit protects the
/// leaf being pushed; their peak is recorded as [`PushRun::peak_force_other`]); it then holds
/// still for `hold` seconds.
///
/// At a control tick where the leaf still covers the fruit but has **slipped off** the finger
/// (the pass turned it at least [`SLIP_MIN_DEG`], the finger has not touched it for
/// [`SLIP_TIME`], and it has sprung back below [`SLIP_SPRING_BACK`] of the pass's largest joint
/// angle), the finger re-approaches, at most [`REAIM_MAX`] times and while at least
/// [`REAIM_MIN_TRAVEL`] of `max_push` is left: it backs out along +d_k by `standoff`, moves
/// across in front of the leaf and comes in again along −d_k at `approach_speed` to the start
/// the controller finds on the posed leaf, and a new pass begins there (the
/// force limit holds during these moves; the stop check resumes with the pass). The travel of
/// [`PushRun::travel`] counts the passes, not the moves between them.
pub fn hold_on(task: &PushTask, mut world: World) -> PushRun {
    let PushTask { sim, robot, plan, leaf, .. } = *task;
    let rot = plan.rotation;
    if let Some(reason) = unreachable(robot, plan) {
        return failed(world, robot, plan, reason);
    }
    if let Some(b) = world.bodies.get_mut(sim.robot_body) {
        b.set_position(robot.tip_pose(plan.waypoints[0], rot), true);
    }
    let leaf_colliders: Vec<ColliderHandle> =
        sim.organ_parts[leaf as usize].iter().flat_map(|&p| sim.parts[p].colliders.iter().copied()).collect();
    let mut control = HoldController::new(task, DT);
    let mut pipeline = PhysicsPipeline::new();
    let mut failure = None;
    loop {
        let tcp = control.next_target();
        if let Some(b) = world.bodies.get_mut(sim.robot_body) {
            b.set_next_kinematic_position(robot.tip_pose(tcp, rot));
        }
        world.step(&mut pipeline, &sim.filter);
        if let Some(reason) = blow_up(&world, &pipeline) {
            failure = Some(reason);
            break;
        }
        let mut obs = HoldStep::default();
        for &rc in &sim.robot_colliders {
            for pair in world.narrow.contact_pairs_with(rc) {
                let imp = pair.total_impulse_magnitude();
                if !imp.is_finite() {
                    continue;
                }
                if leaf_colliders.contains(&pair.collider1) || leaf_colliders.contains(&pair.collider2) {
                    obs.leaf_impulse = obs.leaf_impulse.max(imp);
                    obs.touched |= imp > 0.0;
                } else {
                    obs.other_impulse = obs.other_impulse.max(imp);
                }
            }
        }
        obs.joint_deg = sim.max_joint_angle_deg(&world, leaf);
        if control.observe(obs, || sim.posed_vertices(&world, leaf)) {
            break;
        }
    }
    let robot_pose = *world.bodies[sim.robot_body].position();
    let final_joint_deg = sim.max_joint_angle_deg(&world, leaf);
    let o = control.outcome();
    PushRun {
        world,
        failure,
        max_impulse: o.max_impulse,
        max_joint_deg: o.max_joint_deg,
        touched: o.touched,
        steps: o.steps,
        robot_pose,
        stop: o.stop,
        travel: o.travel,
        peak_force: o.peak_force,
        peak_force_other: o.peak_force_other,
        final_joint_deg,
    }
}

/// After a push: the finger backs out along +d_k by the standoff and leaves; the scene runs
/// `settle` more seconds. Returns the pushed leaf's final largest joint angle from its settled
/// pose, degrees, and any blow-up.
pub fn retract(
    sim: &SimScene,
    robot: &Robot,
    run: &mut PushRun,
    plan: &PushPlan,
    params: &PushParams,
    leaf: u32,
    settle: f32,
) -> (f32, Option<String>) {
    let from = plan.waypoints[2];
    let back = from + plan.d * params.standoff;
    let away = back + plan.d * 0.5;
    // Sleeping bodies do not wake when a contact disappears: wake everything the robot moved.
    for h in run.world.islands.active_bodies().collect::<Vec<_>>() {
        if let Some(b) = run.world.bodies.get_mut(h) {
            b.wake_up(true);
        }
    }
    for &p in &sim.organ_parts[leaf as usize] {
        if let Some(b) = run.world.bodies.get_mut(sim.parts[p].body) {
            b.wake_up(true);
        }
    }
    let path = [(from, 0.0), (back, params.approach_speed), (away, 1.0)];
    let (failure, _, _, _, _) = drive(sim, &mut run.world, robot, plan.rotation, &path, settle, None);
    (sim.max_joint_angle_deg(&run.world, leaf), failure)
}

/// Robot pose at the end of a plan (for renders without a run).
pub fn plan_end_pose(robot: &Robot, plan: &PushPlan) -> Pose {
    robot.tip_pose(plan.waypoints[2], plan.rotation)
}
