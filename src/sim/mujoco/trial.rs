//! One push trial in MuJoCo: a fresh `MjData` from the settled state, the finger (mocap or
//! velocity-driven body, [`super::FingerDrive`]) moved along the plan with exactly the leg times and step count of Rapier's `push::drive`,
//! and a blow-up check after every step.

use super::{BAD_WARNINGS, Data, MjScene, body_pose, rot_at};
use crate::sim::model::TrialRun;
use crate::sim::physics::SimScene;
use crate::sim::push::{FingerPath, MAX_ANGULAR_SPEED, MAX_LINEAR_SPEED, PushParams, PushPlan};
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
}

impl MjScene {
    /// Pushes `leaf` along `plan` from the settled state; never returns a reset or diverged
    /// state as a result (`failure` is set instead, and `posed` is then the last trusted state).
    pub fn execute(&self, sim: &SimScene, robot: &Robot, plan: &PushPlan, params: &PushParams, leaf: u32) -> TrialRun {
        let rot = plan.rotation;
        let end_pose = robot.tip_pose(plan.waypoints[2], rot);
        let n_organs = sim.scene.organs.len();
        let unmoved = || TrialRun { posed: vec![None; n_organs], robot_pose: end_pose, ..Default::default() };
        if let Mount::Gantry(g) = &robot.mount {
            for w in plan.waypoints {
                if let Err(e) = g.solve(robot.tip_pose(w, rot).translation) {
                    return TrialRun { failure: Some(format!("unreachable: {e}")), ..unmoved() };
                }
            }
        }
        if sim.scene.organs.len() != self.organ_bodies.len() {
            return TrialRun {
                failure: Some(format!(
                    "mujoco: scene has {} organs, the compiled model {}",
                    n_organs,
                    self.organ_bodies.len()
                )),
                ..unmoved()
            };
        }
        let mut data = match self.model.try_make_data() {
            Ok(d) => d,
            Err(e) => return TrialRun { failure: Some(format!("mujoco: allocating MjData: {e}")), ..unmoved() },
        };
        data.qpos_mut().copy_from_slice(&self.settled_qpos);
        data.qvel_mut().copy_from_slice(&self.settled_qvel);
        let start = robot.tip_pose(plan.waypoints[0], rot);
        self.set_finger(&mut data, start, start);
        data.kinematics();

        // The same trajectory and step count as Rapier's push::drive.
        let path = FingerPath::of_plan(plan, params);
        let dt = self.opts.timestep as f32;
        let steps = path.steps(dt);

        let leaf_bodies: Vec<usize> = self.organ_bodies.get(leaf as usize).cloned().unwrap_or_default();
        let leaf_joints: Vec<usize> = sim.organ_joints.get(leaf as usize).cloned().unwrap_or_default();
        let geom_body: Vec<usize> = self.model.geom_bodyid().iter().map(|&b| b as usize).collect();
        let mut guard = Guard::new(&data, self.opts.timestep);
        let (mut max_impulse, mut max_joint, mut touched) = (0.0f32, 0.0f32, false);
        let mut failure = None;
        let mut done = 0;
        let mut last_good: Option<Vec<f64>> = None;
        let mut prev_pose = start;
        for step in 1..=steps {
            let tcp = path.tcp_at(step as f32 * dt);
            // Mocap: teleport to this step's pose, as Rapier's kinematic target. Driven: start the
            // step at the previous pose with the velocity that reaches this one.
            let target = robot.tip_pose(tcp, rot);
            match self.finger_mocap {
                Some(_) => self.set_finger(&mut data, target, target),
                None => self.set_finger(&mut data, prev_pose, target),
            }
            prev_pose = target;
            data.step();
            done = step;
            if let Some(reason) = guard.check(&data) {
                failure = Some(format!("{reason} at step {step}"));
                break;
            }
            last_good = Some(data.qpos().to_vec());
            // Finger contacts of this step: the contact list and forces of the step just taken.
            let mut pairs: Vec<((i32, i32), Vec3)> = Vec::new();
            for (i, c) in data.contact().iter().enumerate() {
                let (b1, b2) = (geom_body[c.geom1 as usize], geom_body[c.geom2 as usize]);
                let other = if b1 == self.finger_body {
                    b2
                } else if b2 == self.finger_body {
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
                // Summed per geom pair, like Rapier's per-collider-pair total impulse.
                match pairs.iter_mut().find(|(g, _)| *g == (c.geom1, c.geom2)) {
                    Some((_, sum)) => *sum += world,
                    None => pairs.push(((c.geom1, c.geom2), world)),
                }
            }
            for (_, f) in &pairs {
                let imp = f.length() * dt;
                if imp.is_finite() {
                    max_impulse = max_impulse.max(imp);
                }
            }
            for &j in &leaf_joints {
                let d = self.settled_joint[j].inverse() * rot_at(data.qpos(), self.joint_qpos[j]);
                max_joint = max_joint.max(d.normalize().angle_between(Rotation::IDENTITY).to_degrees());
            }
        }
        // Body poses of the final (or last trusted) qpos: after mj_step, xpos/xquat still hold
        // the poses the step started from, so recompute the kinematics.
        match (&failure, last_good) {
            (None, _) => {}
            (Some(_), Some(q)) => data.qpos_mut().copy_from_slice(&q),
            (Some(_), None) => data.qpos_mut().copy_from_slice(&self.settled_qpos),
        }
        data.kinematics();
        let poses: Vec<Pose> = (0..self.settled_pose.len()).map(|b| body_pose(&data, b)).collect();
        let tol = self.opts.moved_tolerance;
        let posed = (0..n_organs)
            .map(|o| {
                if self.organ_bodies[o].iter().all(|&b| poses[b] == self.settled_pose[b]) {
                    return None;
                }
                let vs = self.posed_vertices(sim, &poses, o);
                let moved = vs.iter().zip(&self.settled_vertices[o]).any(|(a, b)| (*a - *b).length() > tol);
                moved.then_some(vs)
            })
            .collect();
        let robot_pose = body_pose(&data, self.finger_body);
        TrialRun {
            posed,
            robot_pose,
            failure,
            max_impulse,
            max_joint_deg: max_joint,
            touched,
            steps: done,
            peak_stress: None,
            // The sweep primitive (the only one MuJoCo runs): the whole path, no stop check.
            stop: crate::sim::push::StopReason::SweepEnd,
            travel: (plan.waypoints[2] - plan.waypoints[1]).length(),
            final_joint_deg: None,
            peak_force: max_impulse / self.opts.timestep as f32,
            peak_force_other: 0.0,
        }
    }
}
