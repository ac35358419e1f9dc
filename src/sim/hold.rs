//! The push-and-hold controller ([`super::push::Primitive::Hold`]), written against no engine:
//! every physics step an engine asks [`HoldController::next_target`] where the finger's tool
//! point goes, steps its physics, and hands back what it observed ([`HoldStep`]: the finger's
//! largest contact impulse on the pushed leaf and on anything else, whether it touched the leaf,
//! the leaf's largest joint angle) to [`HoldController::observe`], with a function that poses the
//! pushed leaf's mesh for the stop check (called only at the control ticks, [`CONTROL_HZ`]). The
//! controller decides everything else: the path (`HoldPath`, an arc about the leaf's socket
//! re-aimed at the part still covering the fruit), the re-approach after a slip, the stop
//! (clear, `max_push`, `max_force`), the hold, and what is recorded ([`HoldOutcome`]).
//!
//! Rapier's chains ([`super::push::hold_on`]), MuJoCo's chains ([`super::mujoco`]) run it, so
//! the engines differ only in the physics between two ticks.

use super::engine::PushTask;
use super::measure::Renderer;
use super::physics::SimScene;
use super::push::{CLEAR_SHARE, CONTROL_HZ, FingerPath, PushParams, PushPlan, StopReason};
use super::robot::{Mount, Robot};
use parry3d::math::{Rotation, Vec3};

/// What an engine observed over one physics step of a hold push.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HoldStep {
    /// Largest contact impulse of the step between the finger and the pushed leaf (per collider
    /// or geom pair), N·s.
    pub leaf_impulse: f32,
    /// Largest contact impulse of the step between the finger and anything else, N·s.
    pub other_impulse: f32,
    /// Whether the finger touched the pushed leaf during the step.
    pub touched: bool,
    /// The pushed leaf's largest joint rotation from its settled pose after the step, degrees.
    pub joint_deg: f32,
}

/// What a hold push did, as the controller saw it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HoldOutcome {
    /// Why the finger stopped (`max-push` where the run ended before any stop: a blow-up).
    pub stop: StopReason,
    /// Travel along the path's passes, metres.
    pub travel: f32,
    /// Largest contact force of a step on the pushed leaf, newtons.
    pub peak_force: f32,
    /// Largest contact force of a step on anything else, newtons.
    pub peak_force_other: f32,
    /// Largest contact impulse of a step on anything, N·s.
    pub max_impulse: f32,
    /// Largest joint angle of the pushed leaf over the run, degrees.
    pub max_joint_deg: f32,
    /// Whether the finger touched the pushed leaf.
    pub touched: bool,
    /// Steps asked for ([`HoldController::next_target`] calls).
    pub steps: usize,
}

/// The push-and-hold controller of one push (see the module docs and [`super::push::hold_on`]
/// for the behaviour): the approach of the sweep, then passes along `HoldPath` with the stop
/// check every 1/[`CONTROL_HZ`] s, re-approaches after a slip, and the hold.
pub struct HoldController<'a> {
    sim: &'a SimScene,
    renderer: &'a Renderer,
    robot: &'a Robot,
    plan: &'a PushPlan,
    params: &'a PushParams,
    leaf: u32,
    fruit: u32,
    dt: f32,
    path: HoldPath,
    /// A scripted move (the approach, a re-approach): its path, the step it starts after, its
    /// steps; the pass it leads to waits in `next_path`.
    scripted: Option<(FingerPath, usize, usize)>,
    next_path: Option<HoldPath>,
    step: usize,
    control_every: usize,
    slip_steps: usize,
    hold_left: usize,
    reaims: u32,
    pass_max_joint: f32,
    last_leaf_contact: usize,
    /// A re-approach goes no deeper than the plan's floor: `contact_radius` + 2 mm in front of
    /// the fruit's nearest point.
    fruit_floor: f32,
    stop: Option<(StopReason, f32)>,
    max_impulse: f32,
    max_joint: f32,
    touched: bool,
    leaf_impulse: f32,
    other_impulse: f32,
}

impl<'a> HoldController<'a> {
    /// The controller of `task` (pushing its leaf for its fruit along its plan), for an engine
    /// stepping `dt` seconds; the finger starts at `plan.waypoints[0]` (the engine puts it there).
    pub fn new(task: &PushTask<'a>, dt: f32) -> Self {
        let PushTask { sim, renderer, robot, plan, params, leaf, fruit } = *task;
        let approach = FingerPath::new(&[(plan.waypoints[0], 0.0), (plan.waypoints[1], params.approach_speed)], 0.0);
        let approach_steps = approach.steps(dt);
        let path = HoldPath::new(plan, params);
        let fruit_front = renderer.points_of(fruit).iter().map(|p| p.dot(path.d)).fold(f32::NEG_INFINITY, f32::max);
        Self {
            sim,
            renderer,
            robot,
            plan,
            params,
            leaf,
            fruit,
            dt,
            path,
            scripted: Some((approach, 0, approach_steps)),
            next_path: None,
            step: 0,
            control_every: ((1.0 / CONTROL_HZ) / dt).round().max(1.0) as usize,
            slip_steps: (SLIP_TIME / dt).round().max(1.0) as usize,
            hold_left: (params.hold / dt).ceil() as usize,
            reaims: 0,
            pass_max_joint: 0.0,
            last_leaf_contact: 0,
            fruit_floor: fruit_front + robot.contact_radius + 0.002,
            stop: None,
            max_impulse: 0.0,
            max_joint: 0.0,
            touched: false,
            leaf_impulse: 0.0,
            other_impulse: 0.0,
        }
    }

    /// Starts the next physics step: the tool point the finger is to reach at its end.
    pub fn next_target(&mut self) -> Vec3 {
        self.step += 1;
        let step = self.step;
        match &self.scripted {
            Some((p, first, n)) if step - first <= *n => p.tcp_at((step - first) as f32 * self.dt),
            _ => {
                if self.scripted.take().is_some() {
                    if let Some(p) = self.next_path.take() {
                        self.path = p;
                    }
                    self.pass_max_joint = 0.0;
                    self.last_leaf_contact = step;
                }
                if self.stop.is_none() {
                    self.path.advance(self.params.speed * self.dt);
                }
                self.path.pos
            }
        }
    }

    /// Ends the step [`Self::next_target`] began with what the engine observed; `posed` gives the
    /// pushed leaf's mesh vertices as they are now (called only at a control tick of a pass).
    /// Returns whether the push is over (stopped and held).
    pub fn observe(&mut self, obs: HoldStep, posed: impl FnOnce() -> Vec<Vec3>) -> bool {
        let step = self.step;
        let (step_leaf, step_other, joint_now) = (obs.leaf_impulse, obs.other_impulse, obs.joint_deg);
        self.touched |= obs.touched;
        self.max_impulse = self.max_impulse.max(step_leaf).max(step_other);
        self.leaf_impulse = self.leaf_impulse.max(step_leaf);
        self.other_impulse = self.other_impulse.max(step_other);
        self.max_joint = self.max_joint.max(joint_now);
        if self.scripted.is_none() {
            self.pass_max_joint = self.pass_max_joint.max(joint_now);
            if step_leaf > 0.0 {
                self.last_leaf_contact = step;
            }
        }
        if self.stop.is_some() {
            self.hold_left = self.hold_left.saturating_sub(1);
            return self.hold_left == 0;
        }
        if step_leaf / self.dt > self.params.max_force {
            self.stop = Some((StopReason::MaxForce, self.path.travel));
        } else if self.scripted.is_none() && step.is_multiple_of(self.control_every) {
            self.control_tick(joint_now, &posed());
        }
        self.stop.is_some() && self.hold_left == 0
    }

    /// The stop check and re-aim of a control tick, on the posed leaf `posed`.
    fn control_tick(&mut self, joint_now: f32, posed: &[Vec3]) {
        let (sim, robot, params, plan, step) = (self.sim, self.robot, self.params, self.plan, self.step);
        let rot = plan.rotation;
        let reachable = |p: Vec3| match &robot.mount {
            Mount::Gantry(g) => g.solve(robot.tip_pose(p, rot).translation).is_ok(),
            _ => true,
        };
        let cover = self.renderer.leaf_cover_view(sim, self.leaf, posed, self.fruit, plan.d);
        let share = cover.as_ref().map(|c| c.share).unwrap_or(1.0);
        let centroid = cover.as_ref().ok().and_then(|c| c.centroid);
        let path = &self.path;
        // Slipped: the pass had turned the leaf, the finger has lost it, and it springs back.
        let slipped = self.pass_max_joint >= SLIP_MIN_DEG
            && step - self.last_leaf_contact >= self.slip_steps
            && joint_now < SLIP_SPRING_BACK * self.pass_max_joint;
        let reaim = if slipped && self.reaims < REAIM_MAX && path.max_travel - path.travel >= REAIM_MIN_TRAVEL {
            let gap = robot.contact_radius + params.clearance;
            let (voxel, deeper) = (self.renderer.params.voxel_size, robot.contact_radius);
            centroid
                .and_then(|c| path.reaim_start(sim, self.leaf, posed, c, gap, voxel, deeper, self.fruit_floor))
                .filter(|(start, _)| reachable(*start) && reachable(*start + path.d * params.standoff))
        } else {
            None
        };
        if share <= CLEAR_SHARE {
            self.stop = Some((StopReason::Clear, path.travel));
        } else if let Some((start, dir)) = reaim {
            // Back out along +d_k, across in front of the leaf, and in again behind it.
            self.reaims += 1;
            let (up, over) = (path.pos + path.d * params.standoff, start + path.d * params.standoff);
            let s = params.approach_speed;
            let moves = FingerPath::new(&[(path.pos, 0.0), (up, s), (over, s), (start, s)], 0.0);
            let n = moves.steps(self.dt);
            self.next_path =
                Some(HoldPath::from_start(plan.pivot, start, path.d, dir, path.travel, path.max_travel, plan.d));
            self.scripted = Some((moves, step, n));
        } else if path.ended() {
            self.stop = Some((StopReason::MaxPush, path.travel));
        } else if let Some(c) = centroid {
            self.path.aim(c);
        }
    }

    /// Whether the finger has stopped (it is holding).
    pub fn stopped(&self) -> bool {
        self.stop.is_some()
    }

    /// What the push did so far (at its end: what it did).
    pub fn outcome(&self) -> HoldOutcome {
        HoldOutcome {
            stop: self.stop.map(|s| s.0).unwrap_or(StopReason::MaxPush),
            travel: self.stop.map(|s| s.1).unwrap_or(self.path.travel),
            peak_force: self.leaf_impulse / self.dt,
            peak_force_other: self.other_impulse / self.dt,
            max_impulse: self.max_impulse,
            max_joint_deg: self.max_joint,
            touched: self.touched,
            steps: self.step,
        }
    }
}

/// Arcs shorter than this radius (view plane, finger start to the leaf's stem socket) are not
/// followed: the finger then moves straight along the plan's sweep direction, metres.
pub const ARC_MIN_RADIUS: f32 = 0.01;
/// The longest arc the finger follows about the leaf's socket, radians: a quarter turn. A leaf
/// swung further than that has left any fruit it covered away from its socket, or it has
/// slipped: with a half turn, on the 54 pushes with exclusive ≥ 0.1 of 8 default scenes (seed
/// 4242, 10 queries each), 4 more cleared but the 16 that still reached the end had slipped off
/// and sprung back (gain / exclusive 0.12, against 0.40 for the 20 that reached the quarter turn),
/// so gain / exclusive fell from 0.79 to 0.76 and Spearman(gain, exclusive) from 0.75 to 0.66.
pub const ARC_MAX_ANGLE: f32 = std::f32::consts::FRAC_PI_2;

/// Re-approaches a hold push may make after the pushed leaf slipped off the finger
/// (`HoldPath::reaim_start`).
pub const REAIM_MAX: u32 = 2;
/// A leaf has slipped off the finger when the finger has not touched it for this long while
/// it still covers the fruit and has sprung back below [`SLIP_SPRING_BACK`] of the largest joint
/// angle of the pass, seconds.
pub const SLIP_TIME: f32 = 1.0 / 30.0;
/// See [`SLIP_TIME`]: share of the pass's largest joint angle the leaf has sprung back below.
pub const SLIP_SPRING_BACK: f32 = 0.6;
/// Joint angle a pass must have turned the leaf before a loss of contact counts as a slip,
/// degrees (below it the finger has not yet reached the leaf).
pub const SLIP_MIN_DEG: f32 = 5.0;
/// A re-approach needs at least this much travel left of `max_push`, metres.
pub const REAIM_MIN_TRAVEL: f32 = 0.02;

/// Whether `q` lies in the triangle `t` (view-plane coordinates; either winding).
pub(crate) fn in_triangle(q: (f32, f32), t: &[(f32, f32); 3]) -> bool {
    let cross = |a: (f32, f32), b: (f32, f32)| (b.0 - a.0) * (q.1 - a.1) - (b.1 - a.1) * (q.0 - a.0);
    let (c0, c1, c2) = (cross(t[0], t[1]), cross(t[1], t[2]), cross(t[2], t[0]));
    (c0 >= 0.0 && c1 >= 0.0 && c2 >= 0.0) || (c0 <= 0.0 && c1 <= 0.0 && c2 <= 0.0)
}

/// How fast the finger may move toward or away from the socket to follow the covering part of
/// the leaf, as a share of its speed along the arc.
pub const RADIAL_SHARE: f32 = 1.0;

/// The finger's path of the hold primitive in the view plane of d_k, re-aimed as it goes.
///
/// * **Arc about the socket.** The finger moves perpendicular to the line from the pushed leaf's
///   stem socket (its hinge, projected on the view plane) to the finger, turning the way the
///   plan's sweep direction points: an arc about the socket. A leaf is a blade hinged at its
///   socket: a finger moving on a straight line while the leaf swings about the socket slides
///   outward along the blade until the blade slips off its side and springs back (84 of 196
///   pushes of the straight version on seed 4242 stopped on `max-push` at gain/exclusive 0.15);
///   on the arc the contact stays at the same distance from the hinge.
/// * **Radius follows the covering part.** At every control tick ([`CONTROL_HZ`]) the stop check
///   renders the posed leaf against the fruit; the centroid of the pixels it still covers
///   ([`Renderer::leaf_cover_view`]) sets the arc's target radius (its distance from the socket
///   in view), and the finger moves toward that radius at up to [`RADIAL_SHARE`] × `speed`
///   while it goes on along the arc: it keeps pushing the part of the leaf that still hides the
///   fruit (a tip that lags behind, a blade that bends at its inner joint).
/// * Depth along d_k stays the plan's. The path ends after `max_push` of travel or a quarter
///   turn ([`ARC_MAX_ANGLE`]) about the socket; with the socket within [`ARC_MIN_RADIUS`] of the
///   start in view it is the plan's straight sweep, not re-aimed.
/// * **Re-approach after a slip** ([`HoldController`], [`HoldPath::reaim_start`]): when the leaf has
///   slipped off the finger and springs back while it still covers the fruit, the finger backs
///   out, comes in again beside the posed leaf's edge behind its still-covering part,
///   `contact_radius` deeper, and a new pass (a fresh quarter turn) goes on with the travel
///   left.
#[derive(Clone, Copy, Debug)]
struct HoldPath {
    /// Current tool point.
    pos: Vec3,
    /// View direction (unit).
    d: Vec3,
    /// View-plane basis.
    uv: (Vec3, Vec3),
    /// `Some((socket, axis))`: the leaf's socket and the signed rotation axis (±d_k).
    arc: Option<(Vec3, Vec3)>,
    /// Straight direction (no arc).
    sweep: Vec3,
    /// Arc radius the finger steers toward, metres.
    radius_target: f32,
    /// Angle turned about the socket, radians.
    angle: f32,
    /// Path length so far, metres.
    travel: f32,
    /// `max_push`.
    max_travel: f32,
}

impl HoldPath {
    fn new(plan: &PushPlan, params: &PushParams) -> Self {
        Self::from_start(plan.pivot, plan.waypoints[1], plan.d, plan.sweep, 0.0, params.max_push, plan.d)
    }

    /// A path from `start` turning the way `sweep` points about `socket` (the plan's pivot;
    /// `None`: straight), with `travel` already used of `max_travel` (a re-approach goes on with
    /// the travel its earlier passes used).
    fn from_start(
        socket: Option<Vec3>,
        start: Vec3,
        d: Vec3,
        sweep: Vec3,
        travel: f32,
        max_travel: f32,
        view: Vec3,
    ) -> Self {
        let d = d.normalize();
        let socket = socket.unwrap_or(start);
        let rel = start - socket;
        let r0 = rel - d * rel.dot(d);
        let rho = r0.length();
        let arc = (rho >= ARC_MIN_RADIUS).then(|| {
            let axis = if d.cross(r0).dot(sweep) >= 0.0 { d } else { -d };
            (socket, axis)
        });
        Self {
            pos: start,
            d,
            // The view basis of the plan's own d_k (not re-normalised): the same basis as the
            // stop check's renders.
            uv: crate::occlusion::view::view_basis(view),
            arc,
            sweep,
            radius_target: rho,
            angle: 0.0,
            travel,
            max_travel,
        }
    }

    /// Where a re-approach comes in again ([`REAIM_MAX`]), with the direction the new pass
    /// turns: walking from the centroid `centroid` (view-plane u, v) of the part of the posed
    /// leaf that still covers the fruit against the arc's tangent there, the last point on the
    /// posed leaf's footprint (its triangles projected on the view plane), then `gap` beyond it:
    /// beside the leaf's edge on the side the push comes from, as the plan's edge start is in
    /// the settled scene. The depth is `deeper` behind the path's (a leaf that slipped past the
    /// finger once at that depth does it again; on the tuning scenes, seed 4242, 8 scenes, 10
    /// queries, going `contact_radius` deeper gave gain / exclusive 0.832 and Spearman 0.828
    /// against 0.822 and 0.808 at the same depth), but not below `floor` (the plan's bound in
    /// front of the fruit). `None` where the covering part is at the socket (no arc to follow).
    #[allow(clippy::too_many_arguments)]
    fn reaim_start(
        &self,
        sim: &SimScene,
        leaf: u32,
        posed: &[Vec3],
        centroid: (f32, f32),
        gap: f32,
        voxel: f32,
        deeper: f32,
        floor: f32,
    ) -> Option<(Vec3, Vec3)> {
        let (u, v) = self.uv;
        let depth = (self.pos.dot(self.d) - deeper).max(floor);
        let c = u * centroid.0 + v * centroid.1 + self.d * depth;
        let dir = match self.arc {
            Some((socket, axis)) => {
                let r = c - socket;
                let r = r - self.d * r.dot(self.d);
                if r.length() < ARC_MIN_RADIUS {
                    return None;
                }
                axis.cross(r).normalize()
            }
            None => self.sweep,
        };
        // The posed leaf's footprint in view: its triangles projected on the view plane.
        let faces = &sim.scene.organs.get(leaf as usize)?.mesh.faces;
        let tris: Vec<[(f32, f32); 3]> = faces
            .iter()
            .filter_map(|f| {
                let p = |i: u32| posed.get(i as usize).map(|q| (q.dot(u), q.dot(v)));
                Some([p(f[0])?, p(f[1])?, p(f[2])?])
            })
            .collect();
        let on = |q: (f32, f32)| tris.iter().any(|t| in_triangle(q, t));
        let (du, dv) = (dir.dot(u), dir.dot(v));
        let (mut last, mut t) = (0.0f32, 0.0f32);
        while t < 0.5 {
            t += 0.5 * voxel;
            if on((centroid.0 - du * t, centroid.1 - dv * t)) {
                last = t;
            } else if t - last > 2.0 * voxel {
                break;
            }
        }
        Some((c - dir * (last + gap), dir))
    }

    /// Whether the path has ended (`max_push` of travel or [`ARC_MAX_ANGLE`] about the socket).
    fn ended(&self) -> bool {
        self.travel >= self.max_travel || self.angle >= ARC_MAX_ANGLE
    }

    /// Moves the tool point `ds` metres on along the path (toward the target radius too).
    fn advance(&mut self, ds: f32) {
        if self.ended() {
            return;
        }
        let ds = ds.min(self.max_travel - self.travel);
        self.travel += ds;
        let Some((socket, axis)) = self.arc else {
            self.pos += self.sweep * ds;
            return;
        };
        let rel = self.pos - socket;
        let depth = rel.dot(self.d);
        let r = rel - self.d * depth;
        let rho = r.length().max(ARC_MIN_RADIUS);
        let turn = (ds / rho).min(ARC_MAX_ANGLE - self.angle);
        self.angle += turn;
        let step = RADIAL_SHARE * ds;
        let new_rho = rho + (self.radius_target - rho).clamp(-step, step);
        let r = (Rotation::from_axis_angle(axis, turn) * r) * (new_rho / rho);
        self.pos = socket + self.d * depth + r;
    }

    /// Re-aims at the covering part of the leaf, centred at `centroid` (view-plane u, v).
    fn aim(&mut self, centroid: (f32, f32)) {
        let Some((socket, _)) = self.arc else { return };
        let (u, v) = self.uv;
        let (du, dv) = (centroid.0 - socket.dot(u), centroid.1 - socket.dot(v));
        self.radius_target = (du * du + dv * dv).sqrt().max(ARC_MIN_RADIUS);
    }
}

#[cfg(test)]
mod tests {
    use super::in_triangle;

    #[test]
    fn in_triangle_takes_either_winding_and_refuses_points_outside() {
        let ccw = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)];
        let cw = [(0.0, 0.0), (0.0, 1.0), (1.0, 0.0)];
        for t in [&ccw, &cw] {
            assert!(in_triangle((0.25, 0.25), t));
            assert!(in_triangle((0.5, 0.0), t), "a point on an edge is inside");
            assert!(!in_triangle((0.6, 0.6), t));
            assert!(!in_triangle((-0.1, 0.5), t));
        }
    }
}
