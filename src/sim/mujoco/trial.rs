//! One push trial in MuJoCo: a fresh `MjData` from the settled state, the finger (mocap or
//! velocity-driven body, [`super::FingerDrive`]) moved along the plan with exactly the leg times
//! and step count of Rapier's `push::drive` ([`MjScene::execute`], the sweep) or by the targets
//! of the push-and-hold controller Rapier runs too ([`MjScene::execute_hold`]), and a blow-up
//! check after every step.

use super::{BAD_WARNINGS, Data, MjScene, body_pose, rot_at};
use crate::sim::engine::PushTask;
use crate::sim::hold::{HoldController, HoldStep};
use crate::sim::model::TrialRun;
use crate::sim::physics::SimScene;
use crate::sim::push::{FingerPath, MAX_ANGULAR_SPEED, MAX_LINEAR_SPEED, Primitive, PushParams, PushPlan, StopReason};
use crate::sim::robot::{Mount, Robot};
use parry3d::math::{Pose, Rotation, Vec3};

/// Per-step blow-up check: MuJoCo's warning counters, a finite state, and body speeds (from the
/// change of every body pose over one step, so it sees what the integrator actually did).
pub(crate) struct Guard {
    dt: f64,
    prev: Vec<([f64; 3], [f64; 4])>,
}

impl Guard {
    /// Starts from `data`'s current body poses (run `kinematics` first).
    pub(crate) fn new(data: &Data, dt: f64) -> Self {
        Self { dt, prev: data.xpos().iter().zip(data.xquat()).map(|(p, q)| (*p, *q)).collect() }
    }

    /// `Some(reason)` if the step just taken cannot be trusted.
    pub(crate) fn check(&mut self, data: &Data) -> Option<String> {
        let d = data.ffi();
        for (w, name) in BAD_WARNINGS {
            let stat = &d.warning[w as usize];
            if stat.number > 0 {
                return Some(format!("mujoco: {name} (warning {w:?}, dof/size {})", stat.lastinfo));
            }
        }
        if !(data.qpos().iter().all(|v| v.is_finite()) && data.qvel().iter().all(|v| v.is_finite())) {
            return Some("mujoco: non-finite state".to_string());
        }
        let mut reason = None;
        for (b, ((p, q), prev)) in data.xpos().iter().zip(data.xquat()).zip(self.prev.iter_mut()).enumerate() {
            if reason.is_none() {
                let dp = ((p[0] - prev.0[0]).powi(2) + (p[1] - prev.0[1]).powi(2) + (p[2] - prev.0[2]).powi(2)).sqrt();
                let dot = (q[0] * prev.1[0] + q[1] * prev.1[1] + q[2] * prev.1[2] + q[3] * prev.1[3]).abs().min(1.0);
                let angle = 2.0 * dot.acos();
                let (v, w) = (dp / self.dt, angle / self.dt);
                if !(v.is_finite() && w.is_finite()) {
                    reason = Some(format!("mujoco: non-finite pose of body {b}"));
                } else if v > MAX_LINEAR_SPEED as f64 {
                    reason = Some(format!("mujoco: linear speed {v:.1} m/s (body {b})"));
                } else if w > MAX_ANGULAR_SPEED as f64 {
                    reason = Some(format!("mujoco: angular speed {w:.0} rad/s (body {b})"));
                }
            }
            *prev = (*p, *q);
        }
        reason
    }
}

/// The finger's contacts of the step just taken, summed per geom pair like Rapier's
/// per-collider-pair total impulse: `(body the finger touches, world force)` per pair, and
/// whether the finger pressed on any of `leaf_bodies`.
fn finger_contacts(
    data: &Data,
    geom_body: &[usize],
    finger: usize,
    leaf_bodies: &[usize],
) -> (Vec<(usize, Vec3)>, bool) {
    let mut pairs: Vec<((i32, i32), usize, Vec3)> = Vec::new();
    let mut touched = false;
    for (i, c) in data.contact().iter().enumerate() {
        let (b1, b2) = (geom_body[c.geom1 as usize], geom_body[c.geom2 as usize]);
        let other = if b1 == finger {
            b2
        } else if b2 == finger {
            b1
        } else {
            continue;
        };
        let f = data.contact_force(i);
        // Contact frame rows: normal, then the two tangents.
        let fr = &c.frame;
        let world = Vec3::new(
            (f[0] * fr[0] + f[1] * fr[3] + f[2] * fr[6]) as f32,
            (f[0] * fr[1] + f[1] * fr[4] + f[2] * fr[7]) as f32,
            (f[0] * fr[2] + f[1] * fr[5] + f[2] * fr[8]) as f32,
        );
        if f[0] > 0.0 && leaf_bodies.contains(&other) {
            touched = true;
        }
        match pairs.iter_mut().find(|(g, _, _)| *g == (c.geom1, c.geom2)) {
            Some((_, _, sum)) => *sum += world,
            None => pairs.push(((c.geom1, c.geom2), other, world)),
        }
    }
    (pairs.into_iter().map(|(_, b, f)| (b, f)).collect(), touched)
}

/// A leaf a cumulative run clipped: its joints with their held quaternions, and its vertices
/// where it is held.
#[derive(Clone, Debug)]
struct Clip {
    leaf: u32,
    /// Per joint of the leaf: qpos address, qvel address, held quaternion (w, x, y, z).
    joints: Vec<(usize, usize, [f64; 4])>,
    held: Vec<Vec3>,
}

/// The state of a MuJoCo scene between the pushes of a cumulative run: positions and velocities
/// the earlier pushes left, and the leaves clipped where their pushes left them
/// ([`MjScene::clip`]). [`MjScene::settled_state`] is the start.
#[derive(Clone, Debug)]
pub struct MjState {
    qpos: Vec<f64>,
    qvel: Vec<f64>,
    clips: Vec<Clip>,
}

impl MjState {
    /// The clipped leaves, in clip order.
    pub fn clipped(&self) -> Vec<u32> {
        self.clips.iter().map(|c| c.leaf).collect()
    }
}

/// A push in progress ([`MjScene::push_step`]): the prepared data, its blow-up guard, the
/// finger's last pose, the last trusted positions, the clipped leaves it holds and their largest
/// drift within a step.
struct Pushing<'a, 'c> {
    p: Prepared<'a>,
    clips: &'c [Clip],
    guard: Guard,
    prev_pose: Pose,
    last_good: Option<Vec<f64>>,
    drift: f32,
}

/// What a trial prepared: its data at the start pose and the maps of the pushed leaf.
struct Prepared<'a> {
    data: Data<'a>,
    start: Pose,
    leaf_bodies: Vec<usize>,
    leaf_joints: Vec<usize>,
    geom_body: Vec<usize>,
}

impl MjScene {
    /// Puts the finger at `pose`, moving toward `next` over one step.
    fn set_finger(&self, data: &mut Data, pose: Pose, next: Pose) {
        let (t, r) = (pose.translation, pose.rotation);
        let (p, q) = ([t.x as f64, t.y as f64, t.z as f64], [r.w as f64, r.x as f64, r.y as f64, r.z as f64]);
        if let Some(m) = self.finger_mocap {
            data.mocap_pos_mut()[m] = p;
            data.mocap_quat_mut()[m] = q;
        }
        if let Some((qa, va)) = self.finger_free {
            data.qpos_mut()[qa..qa + 3].copy_from_slice(&p);
            data.qpos_mut()[qa + 3..qa + 7].copy_from_slice(&q);
            // Free joint: linear velocity in world axes, angular in the body frame.
            let v = (next.translation - t) / self.opts.timestep as f32;
            let w = (r.inverse() * next.rotation).normalize().to_scaled_axis() / self.opts.timestep as f32;
            data.qvel_mut()[va..va + 6]
                .copy_from_slice(&[v.x as f64, v.y as f64, v.z as f64, w.x as f64, w.y as f64, w.z as f64]);
        }
    }

    /// Moves the finger to the tool point `tcp` for the next step: a mocap finger teleports to
    /// this step's pose, as Rapier's kinematic target; a driven one starts the step at the
    /// previous pose `prev` with the velocity that reaches this one. Returns the pose.
    fn drive_finger(&self, data: &mut Data, robot: &Robot, tcp: Vec3, rot: Rotation, prev: Pose) -> Pose {
        let target = robot.tip_pose(tcp, rot);
        match self.finger_mocap {
            Some(_) => self.set_finger(data, target, target),
            None => self.set_finger(data, prev, target),
        }
        target
    }

    /// The pushed leaf's largest joint rotation from its settled pose in `data`, degrees.
    fn leaf_joint_deg(&self, data: &Data, leaf_joints: &[usize]) -> f32 {
        leaf_joints
            .iter()
            .map(|&j| {
                let d = self.settled_joint[j].inverse() * rot_at(data.qpos(), self.joint_qpos[j]);
                d.normalize().angle_between(Rotation::IDENTITY).to_degrees()
            })
            .fold(0.0, f32::max)
    }

    /// A fresh `MjData` at the settled state with the finger at the plan's start, or the
    /// failed run to return (an unreachable plan, a scene that is not this model's).
    fn prepare(
        &self,
        sim: &SimScene,
        robot: &Robot,
        plan: &PushPlan,
        leaf: u32,
        from: Option<&MjState>,
    ) -> Result<Prepared<'_>, Box<TrialRun>> {
        let rot = plan.rotation;
        let end_pose = robot.tip_pose(plan.waypoints[2], rot);
        let n_organs = sim.scene.organs.len();
        let unmoved = || TrialRun { posed: vec![None; n_organs], robot_pose: end_pose, ..Default::default() };
        if let Mount::Gantry(g) = &robot.mount {
            for w in plan.waypoints {
                if let Err(e) = g.solve(robot.tip_pose(w, rot).translation) {
                    return Err(Box::new(TrialRun { failure: Some(format!("unreachable: {e}")), ..unmoved() }));
                }
            }
        }
        if sim.scene.organs.len() != self.organ_bodies.len() {
            return Err(Box::new(TrialRun {
                failure: Some(format!(
                    "mujoco: scene has {} organs, the compiled model {}",
                    n_organs,
                    self.organ_bodies.len()
                )),
                ..unmoved()
            }));
        }
        let mut data = match self.model.try_make_data() {
            Ok(d) => d,
            Err(e) => {
                return Err(Box::new(TrialRun {
                    failure: Some(format!("mujoco: allocating MjData: {e}")),
                    ..unmoved()
                }));
            }
        };
        let (qpos, qvel) = match from {
            Some(s) => (&s.qpos, &s.qvel),
            None => (&self.settled_qpos, &self.settled_qvel),
        };
        data.qpos_mut().copy_from_slice(qpos);
        data.qvel_mut().copy_from_slice(qvel);
        let start = robot.tip_pose(plan.waypoints[0], rot);
        self.set_finger(&mut data, start, start);
        data.kinematics();
        Ok(Prepared {
            data,
            start,
            leaf_bodies: self.organ_bodies.get(leaf as usize).cloned().unwrap_or_default(),
            leaf_joints: sim.organ_joints.get(leaf as usize).cloned().unwrap_or_default(),
            geom_body: self.model.geom_bodyid().iter().map(|&b| b as usize).collect(),
        })
    }

    /// [`Self::prepare`]d data ready to be stepped by [`Self::push_step`].
    fn start_push<'c>(
        &self,
        sim: &SimScene,
        robot: &Robot,
        plan: &PushPlan,
        leaf: u32,
        from: Option<&'c MjState>,
    ) -> Result<Pushing<'_, 'c>, Box<TrialRun>> {
        let p = self.prepare(sim, robot, plan, leaf, from)?;
        let guard = Guard::new(&p.data, self.opts.timestep);
        let clips = from.map(|s| s.clips.as_slice()).unwrap_or_default();
        Ok(Pushing { prev_pose: p.start, p, clips, guard, last_good: None, drift: 0.0 })
    }

    /// One step of a push with the finger moving toward `tcp`: the step's failure if it cannot be
    /// trusted, else (the clipped leaves set back to their held poses) the finger's contacts
    /// ([`finger_contacts`]).
    #[allow(clippy::type_complexity)]
    fn push_step(
        &self,
        sim: &SimScene,
        robot: &Robot,
        run: &mut Pushing,
        tcp: Vec3,
        rot: Rotation,
    ) -> Result<(Vec<(usize, Vec3)>, bool), String> {
        run.prev_pose = self.drive_finger(&mut run.p.data, robot, tcp, rot, run.prev_pose);
        run.p.data.step();
        if let Some(reason) = run.guard.check(&run.p.data) {
            return Err(reason);
        }
        run.drift = run.drift.max(self.hold_clips(sim, &mut run.p.data, run.clips));
        run.last_good = Some(run.p.data.qpos().to_vec());
        Ok(finger_contacts(&run.p.data, &run.p.geom_body, self.finger_body, &run.p.leaf_bodies))
    }

    /// The settled state: where every cumulative run starts.
    pub fn settled_state(&self) -> MjState {
        MjState { qpos: self.settled_qpos.clone(), qvel: self.settled_qvel.clone(), clips: Vec::new() }
    }

    /// The idealised clip of a cumulative run on MuJoCo ([`crate::sim::push::clip_leaf`] on
    /// Rapier): `leaf` is held where `state` has it. MuJoCo's model is shared read-only by every
    /// trial (so no per-trial weld can be added to it): the clip is a joint lock instead, every
    /// step setting the leaf's ball joints back to their held quaternions with zero velocity
    /// after the step, so a leaf stays at its held pose at every observation and drifts only by
    /// what one step moves it (reported by [`Self::push_cumulative`]).
    pub fn clip(&self, sim: &SimScene, state: &mut MjState, leaf: u32) {
        if state.clips.iter().any(|c| c.leaf == leaf) {
            return;
        }
        let joints = sim
            .organ_joints
            .get(leaf as usize)
            .map(|js| {
                js.iter()
                    .map(|&j| {
                        let a = self.joint_qpos[j];
                        (a, self.joint_dof[j], [state.qpos[a], state.qpos[a + 1], state.qpos[a + 2], state.qpos[a + 3]])
                    })
                    .collect()
            })
            .unwrap_or_default();
        let held = match self.model.try_make_data() {
            Ok(mut data) => {
                data.qpos_mut().copy_from_slice(&state.qpos);
                data.kinematics();
                self.posed_vertices(sim, &self.body_poses(&data), leaf as usize)
            }
            Err(_) => Vec::new(),
        };
        state.clips.push(Clip { leaf, joints, held });
    }

    /// Holds the clipped leaves after a step: returns the largest distance a clipped leaf's vertex
    /// moved from its held position in the step (metres), then sets the leaves back.
    fn hold_clips(&self, sim: &SimScene, data: &mut Data, clips: &[Clip]) -> f32 {
        if clips.is_empty() {
            return 0.0;
        }
        // After mj_step the body poses are those the step started from.
        data.kinematics();
        let poses = self.body_poses(data);
        let mut drift = 0.0f32;
        for c in clips {
            let now = self.posed_vertices(sim, &poses, c.leaf as usize);
            drift = now.iter().zip(&c.held).map(|(a, b)| (*a - *b).length()).fold(drift, f32::max);
            for &(a, v, q) in &c.joints {
                data.qpos_mut()[a..a + 4].copy_from_slice(&q);
                data.qvel_mut()[v..v + 3].copy_from_slice(&[0.0; 3]);
            }
        }
        drift
    }

    /// The state `data` ended in, with `from`'s clips.
    fn state_of(&self, data: &Data, from: Option<&MjState>) -> MjState {
        MjState {
            qpos: data.qpos().to_vec(),
            qvel: data.qvel().to_vec(),
            clips: from.map(|s| s.clips.clone()).unwrap_or_default(),
        }
    }

    /// One push of a cumulative run from `state` with `params.primitive`, the clipped leaves held
    /// ([`Self::clip`]): the run, the state it left (`None` on a failure: the run goes on from
    /// `state`) and the largest distance a clipped leaf's vertex moved from its held position
    /// within a step, metres.
    pub fn push_cumulative(&self, state: &MjState, t: &PushTask) -> (TrialRun, Option<MjState>, f32) {
        let (run, end, drift) = match t.params.primitive {
            Primitive::Sweep => self.sweep_run(t.sim, t.robot, t.plan, t.params, t.leaf, Some(state)),
            Primitive::Hold => self.hold_run(t, Some(state)),
        };
        let end = if run.failure.is_none() { end } else { None };
        (run, end, drift)
    }

    /// Every body's pose in `data` (run `kinematics` first), by body id.
    fn body_poses(&self, data: &Data) -> Vec<Pose> {
        (0..self.settled_pose.len()).map(|b| body_pose(data, b)).collect()
    }

    /// The organs' posed vertices and the finger's pose at the end of a trial: of the final
    /// state, or of the last trusted one (`last_good`; the settled one if none) after a failure.
    fn finish(
        &self,
        sim: &SimScene,
        data: &mut Data,
        failure: &Option<String>,
        last_good: Option<Vec<f64>>,
    ) -> (Vec<Option<Vec<Vec3>>>, Pose) {
        // Body poses of the final (or last trusted) qpos: after mj_step, xpos/xquat still hold
        // the poses the step started from, so recompute the kinematics.
        match (failure, last_good) {
            (None, _) => {}
            (Some(_), Some(q)) => data.qpos_mut().copy_from_slice(&q),
            (Some(_), None) => data.qpos_mut().copy_from_slice(&self.settled_qpos),
        }
        data.kinematics();
        let poses = self.body_poses(data);
        let tol = self.opts.moved_tolerance;
        let posed = (0..sim.scene.organs.len())
            .map(|o| {
                if self.organ_bodies[o].iter().all(|&b| poses[b] == self.settled_pose[b]) {
                    return None;
                }
                let vs = self.posed_vertices(sim, &poses, o);
                let moved = vs.iter().zip(&self.settled_vertices[o]).any(|(a, b)| (*a - *b).length() > tol);
                moved.then_some(vs)
            })
            .collect();
        (posed, body_pose(data, self.finger_body))
    }

    /// Pushes `leaf` along `plan` from the settled state with the sweep primitive (whatever
    /// `params.primitive` says; [`Self::execute_hold`] runs push and hold); never returns a reset
    /// or diverged state as a result (`failure` is set instead, and `posed` is then the last
    /// trusted state).
    pub fn execute(&self, sim: &SimScene, robot: &Robot, plan: &PushPlan, params: &PushParams, leaf: u32) -> TrialRun {
        self.sweep_run(sim, robot, plan, params, leaf, None).0
    }

    /// The sweep from `from` (the settled state if `None`): the run, the state it left, the
    /// clipped leaves' largest drift within a step.
    fn sweep_run(
        &self,
        sim: &SimScene,
        robot: &Robot,
        plan: &PushPlan,
        params: &PushParams,
        leaf: u32,
        from: Option<&MjState>,
    ) -> (TrialRun, Option<MjState>, f32) {
        let rot = plan.rotation;
        let mut pushing = match self.start_push(sim, robot, plan, leaf, from) {
            Ok(p) => p,
            Err(run) => return (*run, None, 0.0),
        };
        // The same trajectory and step count as Rapier's push::drive.
        let path = FingerPath::of_plan(plan, params);
        let dt = self.opts.timestep as f32;
        let steps = path.steps(dt);
        let (mut max_impulse, mut max_joint, mut touched) = (0.0f32, 0.0f32, false);
        let mut failure = None;
        let mut done = 0;
        for step in 1..=steps {
            done = step;
            let (pairs, touched_now) =
                match self.push_step(sim, robot, &mut pushing, path.tcp_at(step as f32 * dt), rot) {
                    Ok(c) => c,
                    Err(reason) => {
                        failure = Some(format!("{reason} at step {step}"));
                        break;
                    }
                };
            touched |= touched_now;
            for (_, f) in &pairs {
                let imp = f.length() * dt;
                if imp.is_finite() {
                    max_impulse = max_impulse.max(imp);
                }
            }
            max_joint = max_joint.max(self.leaf_joint_deg(&pushing.p.data, &pushing.p.leaf_joints));
        }
        let Pushing { p: Prepared { mut data, .. }, last_good, drift, .. } = pushing;
        let (posed, robot_pose) = self.finish(sim, &mut data, &failure, last_good);
        let run = TrialRun {
            posed,
            robot_pose,
            failure,
            max_impulse,
            max_joint_deg: max_joint,
            touched,
            steps: done,
            peak_stress: None,
            stop: StopReason::SweepEnd,
            travel: (plan.waypoints[2] - plan.waypoints[1]).length(),
            final_joint_deg: None,
            peak_force: max_impulse / self.opts.timestep as f32,
            peak_force_other: 0.0,
        };
        (run, Some(self.state_of(&data, from)), drift)
    }

    /// Push and hold until clear ([`crate::sim::push::Primitive::Hold`]) of `leaf` for `fruit`
    /// from the settled state: the mocap (or driven) finger follows the targets of the
    /// engine-agnostic [`HoldController`], the one Rapier's chains run; at its control ticks the
    /// posed leaf for the stop check is the leaf's segment bodies' poses (`xpos`/`xquat` after
    /// `mj_kinematics`) applied to its mesh, as for the final measurement; the contact force on
    /// the pushed leaf is MuJoCo's contact force (`mj_contactForce`) summed per geom pair between
    /// the finger and the leaf's segment bodies, over anything else for the other organs'
    /// peak. Failures as [`Self::execute`].
    pub fn execute_hold(&self, t: &PushTask) -> TrialRun {
        self.hold_run(t, None).0
    }

    /// Push and hold from `from` (the settled state if `None`): the run, the state it left, the
    /// clipped leaves' largest drift within a step.
    fn hold_run(&self, t: &PushTask, from: Option<&MjState>) -> (TrialRun, Option<MjState>, f32) {
        let PushTask { sim, robot, plan, leaf, .. } = *t;
        let rot = plan.rotation;
        let mut pushing = match self.start_push(sim, robot, plan, leaf, from) {
            Ok(p) => p,
            Err(run) => return (*run, None, 0.0),
        };
        let dt = self.opts.timestep as f32;
        let mut control = HoldController::new(t, dt);
        let mut failure = None;
        loop {
            let (pairs, touched) = match self.push_step(sim, robot, &mut pushing, control.next_target(), rot) {
                Ok(c) => c,
                Err(reason) => {
                    failure = Some(format!("{reason} at step {}", control.outcome().steps));
                    break;
                }
            };
            let mut obs = HoldStep { touched, ..HoldStep::default() };
            for (body, f) in &pairs {
                let imp = f.length() * dt;
                if !imp.is_finite() {
                    continue;
                }
                if pushing.p.leaf_bodies.contains(body) {
                    obs.leaf_impulse = obs.leaf_impulse.max(imp);
                } else {
                    obs.other_impulse = obs.other_impulse.max(imp);
                }
            }
            obs.joint_deg = self.leaf_joint_deg(&pushing.p.data, &pushing.p.leaf_joints);
            let data = &mut pushing.p.data;
            let over = control.observe(obs, || {
                // After mj_step the body poses are those the step started from.
                data.kinematics();
                self.posed_vertices(sim, &self.body_poses(data), leaf as usize)
            });
            if over {
                break;
            }
        }
        let Pushing { p: Prepared { mut data, leaf_joints, .. }, last_good, drift, .. } = pushing;
        let (posed, robot_pose) = self.finish(sim, &mut data, &failure, last_good);
        let final_joint_deg = self.leaf_joint_deg(&data, &leaf_joints);
        let o = control.outcome();
        let run = TrialRun {
            posed,
            robot_pose,
            failure,
            max_impulse: o.max_impulse,
            max_joint_deg: o.max_joint_deg,
            touched: o.touched,
            steps: o.steps,
            peak_stress: None,
            stop: o.stop,
            travel: o.travel,
            final_joint_deg: Some(final_joint_deg),
            peak_force: o.peak_force,
            peak_force_other: o.peak_force_other,
        };
        (run, Some(self.state_of(&data, from)), drift)
    }
}
