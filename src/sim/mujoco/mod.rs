//! The MuJoCo 3.17 backend of the push benchmark (cargo feature `mujoco`, through mujoco-rs).
//!
//! The settled Rapier scene ([`SimScene`]) is translated to one MJCF model ([`mjcf`]), compiled
//! once, settled once, and shared read-only by every trial ([`MjScene`] is `Send + Sync`; each
//! trial gets its own `MjData`, [`trial`]). The plan is Rapier's ([`crate::sim::push::plan_push`])
//! and the measurement is the same re-render, so the two backends differ only in the physics.
//!
//! # Mapping
//!
//! * **Bodies.** One MJCF body per Rapier body, its frame at the Rapier body's rest pose
//!   (`parts[..].rest` = segment COM, identity rotation), so a body pose applied to
//!   [`SimScene::local_vertices`] gives the mesh in either engine. Mass, COM and inertia tensor
//!   are Rapier's body mass properties written as an explicit `<inertial fullinertia>` (never a
//!   density); a fruit rides on its peduncle's body, as in Rapier. Stems are static bodies with
//!   Rapier's capsule compound; leaf and peduncle colliders are their convex hulls as inline
//!   `<mesh vertex>` assets (MuJoCo collides the hull of a mesh: the same hull).
//! * **Joints.** Each Rapier spherical joint becomes a `ball` joint at the same anchor, the
//!   child body nested in its parent (a static stem parent means the world). MuJoCo's ball
//!   spring is `τ = −K·log(q_s⁻¹ q)` (the axis-angle vector of the rotation from the spring
//!   reference `q_s = qpos_spring` to the joint quaternion, in the child frame); Rapier's
//!   force-based motor is `τ ≈ K θ` for small θ ([`crate::sim::leaf::rapier_stiffness`] = K).
//!   Both are linear in θ with the same K for the 0.1 rad sags involved (they differ by
//!   `θ − 2 sin(θ/2) < 0.05 %` there), so `stiffness = K` and, per dof, `damping = c`: the same
//!   natural frequencies `√(K/I)` and damping ratios. The spring reference `q_s` starts at
//!   Rapier's refined rest (`F₂⁻¹`, the inverse of the joint's `local_frame2` rotation) and is
//!   then refined the same way Rapier's is (settle under gravity without contacts, fold the
//!   residual `E` back: `q_s ← E⁻¹ q_s`), since Rapier's refinement also absorbs its iterative
//!   solver's ≈ 15 % softness, which MuJoCo's exact solver does not have.
//! * **Armature**, only where needed for stability: springs are integrated explicitly
//!   (`implicitfast` treats damping implicitly, not stiffness), so a mode with `ω·dt` near 2
//!   diverges. The stiffest mode of joint j has `ω_max = √(K/λ_min)` with `λ_min` the smallest
//!   principal moment of its distal inertia about the anchor (the twist of a narrow segment);
//!   where `ω_max·dt > 1` ([`mjcf::MAX_OMEGA_DT`]) the joint gets armature
//!   `a = K dt² − λ_min`, which caps that mode at `ω·dt = 1` (38 Hz at 1/240 s). A bending mode
//!   of inertia `I` then runs at `√(K/(I+a))`, i.e. lower by the factor `√(I/(I+a))`; the
//!   armature is computed from the physical K at [`crate::sim::physics::DT`] and reported per
//!   joint ([`MjScene::armature_stats`]).
//! * **Contacts.** contype/conaffinity bits reproduce Rapier's groups (stems and finger touch
//!   only plant organs; plant organs touch everything, each other included; see
//!   [`mjcf::PLANT`]); jointed parent/child pairs never collide (MuJoCo's parent filter for
//!   nested bodies, an `<exclude>` for bodies on a static stem), and the pairs whose colliders
//!   overlap at rest (Rapier's `sim.filter`) get an `<exclude>` too. MuJoCo excludes per body
//!   pair, Rapier per collider pair: an exclusion between a leaf and a peduncle also excludes
//!   the fruit riding on that peduncle. Friction is [`crate::sim::physics::FRICTION`] (condim 3,
//!   pyramidal cone); the contact time constant is `2·dt`.
//! * **Finger.** A mocap body carrying the robot's tip shapes (sphere, capsule, cylinder,
//!   box), moved along the same trajectory as Rapier's kinematic body, at the same times
//!   ([`FingerDrive::Mocap`], the default). A mocap body is teleported, not velocity-driven:
//!   contacts see a moving geometry with zero body velocity, where Rapier's kinematic body
//!   carries the finger's velocity into friction; on generated scenes this shows as larger
//!   finger contact impulses and joint angles than Rapier's on some trials.
//!   [`FingerDrive::Driven`] instead sets a heavy gravity-compensated free body's pose and
//!   velocity every step (Rapier's kinematic model), which removes those spikes; on 24
//!   generated-scene trials it did not bring the gains closer to Rapier's (mean |Δgain| 0.085
//!   against 0.057 for the mocap finger, both dominated by a few trials where the leaf slips to
//!   the other side of the finger in one engine only).
//! * **Instability.** MuJoCo resets a diverged state and only warns; here autoreset is
//!   disabled and every step is checked (warning counters for bad qpos/qvel/qacc and full
//!   contact/constraint buffers, non-finite state, body speeds beyond
//!   [`crate::sim::push::MAX_LINEAR_SPEED`] / [`crate::sim::push::MAX_ANGULAR_SPEED`]); a trial
//!   that trips a check returns `failure: Some("mujoco: …")`. No global MuJoCo handler is
//!   installed: MuJoCo's default warning printer (stdout, `MUJOCO_LOG.TXT`) stays in place.

pub mod mjcf;
pub mod trial;

pub use trial::MjState;

use crate::plant::OrganClass;
use crate::sim::physics::{DT, SettleReport, SimScene};
use crate::sim::robot::Robot;
use anyhow::{Context, Result, bail};
use mujoco_rs::mujoco_c::{mjtDisableBit, mjtWarning};
use mujoco_rs::prelude::*;
use parry3d::math::{Pose, Rotation, Vec3};

/// Settling schedule of the MuJoCo scene (the same stages as [`crate::sim::physics::SettleOptions`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MjSettle {
    /// Gravity-only refinement rounds of the spring references.
    pub rounds: usize,
    /// Simulated seconds per round.
    pub round_time: f64,
    /// Simulated seconds of the final settle, contacts on.
    pub final_time: f64,
}

impl Default for MjSettle {
    fn default() -> Self {
        // Three rounds (Rapier uses two): MuJoCo starts from Rapier's references, which are
        // ≈ 15 % over-corrected for it, and each round removes most of the remaining error.
        Self { rounds: 3, round_time: 0.6, final_time: 1.2 }
    }
}

pub use super::model::FingerDrive;

/// MuJoCo backend settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MjOptions {
    /// Time step, seconds (default [`DT`], the Rapier step).
    pub timestep: f64,
    /// Factor on every joint stiffness (1 = the springs of [`crate::sim::leaf`]; tests use huge
    /// values to force a blow-up). Damping and armature are not scaled.
    pub stiffness_scale: f64,
    /// Settling schedule.
    pub settle: MjSettle,
    /// MuJoCo arena per `MjData` (contacts, constraints, solver), MiB.
    pub memory_mb: u32,
    /// How the finger is moved.
    pub finger: FingerDrive,
    /// An organ whose vertices all stay within this distance of their settled position is
    /// reported unmoved (`posed[i] = None`), metres.
    pub moved_tolerance: f32,
}

impl Default for MjOptions {
    fn default() -> Self {
        Self {
            timestep: DT as f64,
            stiffness_scale: 1.0,
            settle: MjSettle::default(),
            memory_mb: 32,
            finger: FingerDrive::Mocap,
            moved_tolerance: 1e-4,
        }
    }
}

impl MjOptions {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        if !(self.timestep.is_finite() && self.timestep > 0.0 && self.timestep <= 0.1) {
            bail!("mujoco timestep {} must be in (0, 0.1] s", self.timestep);
        }
        if !(self.stiffness_scale.is_finite() && self.stiffness_scale > 0.0) {
            bail!("mujoco stiffness scale {} must be positive", self.stiffness_scale);
        }
        for (name, v) in [("round time", self.settle.round_time), ("final time", self.settle.final_time)] {
            if !(v.is_finite() && v >= 0.0) {
                bail!("mujoco settle {name} {v} must be non-negative");
            }
        }
        if self.memory_mb == 0 {
            bail!("mujoco memory must be at least 1 MiB");
        }
        if !(self.moved_tolerance.is_finite() && self.moved_tolerance >= 0.0) {
            bail!("mujoco moved tolerance {} must be non-negative", self.moved_tolerance);
        }
        Ok(())
    }
}

/// Armature statistics of a compiled scene.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ArmatureStats {
    /// Joints in the scene.
    pub joints: usize,
    /// Joints that got armature.
    pub with_armature: usize,
    /// Largest bending-frequency factor lost to armature, `1 − √(I/(I+a))` with I the
    /// mean-axis distal inertia (the one the damping uses).
    pub max_frequency_drop: f64,
}

/// A scene compiled for MuJoCo and settled: the template every trial starts from.
pub struct MjScene {
    model: MjModel,
    mjcf: mjcf::Mjcf,
    opts: MjOptions,
    /// Per `mjcf.bodies` entry: MuJoCo body id.
    body_ids: Vec<usize>,
    /// Per organ: MuJoCo body ids of its parts, in `organ_parts` order.
    organ_bodies: Vec<Vec<usize>>,
    /// Per Rapier joint: qpos address of its ball quaternion.
    joint_qpos: Vec<usize>,
    /// Per Rapier joint: qvel address of its three ball dofs.
    joint_dof: Vec<usize>,
    finger_body: usize,
    /// Mocap index ([`FingerDrive::Mocap`]) or qpos/qvel addresses of its free joint.
    finger_mocap: Option<usize>,
    finger_free: Option<(usize, usize)>,
    settled_qpos: Vec<f64>,
    settled_qvel: Vec<f64>,
    /// Per MuJoCo body id: settled pose.
    settled_pose: Vec<Pose>,
    /// Per organ: settled mesh vertices.
    settled_vertices: Vec<Vec<Vec3>>,
    /// Per Rapier joint: settled relative rotation parent⁻¹·child.
    settled_joint: Vec<Rotation>,
    settle: SettleReport,
    armature: ArmatureStats,
}

/// The per-trial state (borrows the shared model).
pub(crate) type Data<'a> = MjData<&'a MjModel>;

// Trials share one MjScene across rayon threads (each with its own MjData).
const _: fn() = || {
    fn shared<T: Send + Sync>() {}
    shared::<MjScene>();
};

/// Quaternion at `q[a..a+4]` (MuJoCo's w, x, y, z) as a rotation.
pub(crate) fn rot_at(q: &[f64], a: usize) -> Rotation {
    Rotation::from_xyzw(q[a + 1] as f32, q[a + 2] as f32, q[a + 3] as f32, q[a] as f32).normalize()
}

/// Pose of MuJoCo body `b` in `data` (after a step: the state the step ended in).
pub(crate) fn body_pose(data: &Data, b: usize) -> Pose {
    let p = data.xpos()[b];
    let q = data.xquat()[b];
    Pose::from_parts(
        Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32),
        Rotation::from_xyzw(q[1] as f32, q[2] as f32, q[3] as f32, q[0] as f32).normalize(),
    )
}

/// The warnings that mean the state can no longer be trusted.
pub(crate) const BAD_WARNINGS: [(mjtWarning, &str); 5] = [
    (mjtWarning::mjWARN_BADQPOS, "bad qpos"),
    (mjtWarning::mjWARN_BADQVEL, "bad qvel"),
    (mjtWarning::mjWARN_BADQACC, "bad qacc"),
    (mjtWarning::mjWARN_CONTACTFULL, "contact buffer full"),
    (mjtWarning::mjWARN_CNSTRFULL, "constraint buffer full"),
];

impl MjScene {
    /// Translates `sim` (with `robot`'s tip parked) to MJCF, compiles and settles it.
    pub fn build(sim: &SimScene, robot: &Robot, opts: &MjOptions) -> Result<Self> {
        opts.validate()?;
        let mjcf = mjcf::build(sim, robot, opts).context("mujoco: translating the scene to MJCF")?;
        let mut model = MjModel::from_xml_string(&mjcf.xml)
            .map_err(|e| anyhow::anyhow!("{e}"))
            .context("mujoco: compiling the scene's MJCF")?;
        let body_id = |name: &str| {
            model
                .name_to_id(MjtObjBase::mjOBJ_BODY, name)
                .with_context(|| format!("mujoco: body {name} missing from the compiled model"))
        };
        let body_ids = mjcf.bodies.iter().map(|b| body_id(&b.name)).collect::<Result<Vec<_>>>()?;
        let finger_body = body_id(&mjcf.finger)?;
        let (finger_mocap, finger_free) = match opts.finger {
            FingerDrive::Mocap => (
                Some(
                    usize::try_from(model.body_mocapid()[finger_body])
                        .context("mujoco: the finger is not a mocap body")?,
                ),
                None,
            ),
            FingerDrive::Driven => {
                let j = model
                    .name_to_id(MjtObjBase::mjOBJ_JOINT, &mjcf.finger)
                    .context("mujoco: the finger has no free joint")?;
                (None, Some((model.jnt_qposadr()[j] as usize, model.jnt_dofadr()[j] as usize)))
            }
        };
        let (joint_qpos, joint_dof): (Vec<usize>, Vec<usize>) = mjcf
            .joints
            .iter()
            .map(|j| {
                let id = model
                    .name_to_id(MjtObjBase::mjOBJ_JOINT, &j.name)
                    .with_context(|| format!("mujoco: joint {} missing", j.name))?;
                Ok((model.jnt_qposadr()[id] as usize, model.jnt_dofadr()[id] as usize))
            })
            .collect::<Result<Vec<_>>>()?
            .into_iter()
            .unzip();
        let organ_bodies =
            sim.organ_parts.iter().map(|ps| ps.iter().map(|&p| body_ids[mjcf.part_body[p]]).collect()).collect();
        // Spring references: Rapier's refined rest, to be refined for MuJoCo below.
        for (j, &a) in mjcf.joints.iter().zip(&joint_qpos) {
            let r = j.rest;
            model.qpos_spring_mut()[a..a + 4].copy_from_slice(&[r.w as f64, r.x as f64, r.y as f64, r.z as f64]);
        }
        let armature = armature_stats(sim, &mjcf);
        let mut scene = Self {
            model,
            mjcf,
            opts: *opts,
            body_ids,
            organ_bodies,
            joint_qpos,
            joint_dof,
            finger_body,
            finger_mocap,
            finger_free,
            settled_qpos: Vec::new(),
            settled_qvel: Vec::new(),
            settled_pose: Vec::new(),
            settled_vertices: Vec::new(),
            settled_joint: Vec::new(),
            settle: SettleReport::default(),
            armature,
        };
        scene.settle(sim).context("mujoco: settling the scene")?;
        Ok(scene)
    }

    /// Runs `seconds` from the model's rest state; the data at the end, or the reason it blew up.
    fn run_from_rest(&self, seconds: f64) -> Result<(MjData<&MjModel>, usize)> {
        let mut data = self.model.try_make_data().map_err(|e| anyhow::anyhow!("{e}")).context("allocating MjData")?;
        let steps = (seconds / self.opts.timestep).round() as usize;
        data.kinematics();
        let mut guard = trial::Guard::new(&data, self.opts.timestep);
        for step in 1..=steps {
            data.step();
            if let Some(reason) = guard.check(&data) {
                bail!("{reason} at step {step} of {steps}");
            }
        }
        Ok((data, steps))
    }

    fn settle(&mut self, sim: &SimScene) -> Result<()> {
        let contact = mjtDisableBit::mjDSBL_CONTACT as i32;
        let mut steps = 0;
        for round in 0..self.opts.settle.rounds {
            // Gravity alone, like Rapier's rounds: a leaf resting on another must not be
            // "corrected" for the contact.
            // SAFETY: only an option flag changes; no size or address table.
            unsafe { self.model.ffi_mut().opt.disableflags |= contact };
            let (data, n) = self
                .run_from_rest(self.opts.settle.round_time)
                .with_context(|| format!("refinement round {}", round + 1))?;
            steps += n;
            // Rest bodies have identity relative rotation, so the joint quaternion is the error E:
            // q_s ← E⁻¹ q_s.
            let errors: Vec<Rotation> = self.joint_qpos.iter().map(|&a| rot_at(data.qpos(), a)).collect();
            drop(data);
            for (e, &a) in errors.iter().zip(&self.joint_qpos) {
                let s = rot_at(self.model.qpos_spring(), a);
                let n = (e.inverse() * s).normalize();
                self.model.qpos_spring_mut()[a..a + 4]
                    .copy_from_slice(&[n.w as f64, n.x as f64, n.y as f64, n.z as f64]);
            }
        }
        // SAFETY: as above.
        unsafe { self.model.ffi_mut().opt.disableflags &= !contact };
        let (mut data, n) = self.run_from_rest(self.opts.settle.final_time).context("final settle")?;
        steps += n;
        // After mj_step the body poses are those the step started from: recompute them.
        data.kinematics();
        let qpos = data.qpos().to_vec();
        let qvel = data.qvel().to_vec();
        let nbody = self.model.ffi().nbody as usize;
        let poses: Vec<Pose> = (0..nbody).map(|b| body_pose(&data, b)).collect();
        // Bodies still moving faster than 1 mrad/s in any of their own dofs.
        let awake = self
            .body_ids
            .iter()
            .filter(|&&b| {
                let (adr, num) = (self.model.body_dofadr()[b], self.model.body_dofnum()[b]);
                adr >= 0 && qvel[adr as usize..(adr + num) as usize].iter().map(|v| v * v).sum::<f64>().sqrt() > 1e-3
            })
            .count();
        drop(data);
        self.settled_joint = self.joint_qpos.iter().map(|&a| rot_at(&qpos, a)).collect();
        self.settled_vertices = (0..sim.scene.organs.len()).map(|o| self.posed_vertices(sim, &poses, o)).collect();
        self.settled_qpos = qpos;
        self.settled_qvel = qvel;
        self.settled_pose = poses;
        self.settle = SettleReport::measure(&sim.scene, &self.settled_vertices, steps, awake);
        Ok(())
    }

    /// World positions of organ `o`'s vertices for MuJoCo body poses `poses` (by body id).
    pub(crate) fn posed_vertices(&self, sim: &SimScene, poses: &[Pose], o: usize) -> Vec<Vec3> {
        let bodies = &self.organ_bodies[o];
        if bodies.is_empty() {
            return sim.scene.organs[o].mesh.vertices.clone();
        }
        sim.local_vertices[o]
            .iter()
            .zip(&sim.vertex_part[o])
            .map(|(v, &s)| poses[bodies[s as usize]].transform_point(*v))
            .collect()
    }

    /// The MJCF this scene was compiled from.
    pub fn mjcf(&self) -> &str {
        &self.mjcf.xml
    }

    /// The translation's maps (bodies, joints, exclusions) back to the Rapier scene.
    pub fn layout(&self) -> &mjcf::Mjcf {
        &self.mjcf
    }

    /// The compiled model.
    pub fn model(&self) -> &MjModel {
        &self.model
    }

    /// Settings it was built with.
    pub fn options(&self) -> &MjOptions {
        &self.opts
    }

    /// How well the settled MuJoCo scene matches the labelled geometry.
    pub fn settle_report(&self) -> &SettleReport {
        &self.settle
    }

    /// Which joints got armature and what it costs in frequency.
    pub fn armature_stats(&self) -> ArmatureStats {
        self.armature
    }

    /// Settled mesh vertices of every organ.
    pub fn settled_vertices(&self) -> &[Vec<Vec3>] {
        &self.settled_vertices
    }

    /// Settled relative rotation (parent⁻¹·child) of Rapier joint `j`.
    pub fn settled_relative(&self, j: usize) -> Rotation {
        self.settled_joint[j]
    }

    /// Spring reference rotation of Rapier joint `j` after refinement.
    pub fn spring_reference(&self, j: usize) -> Rotation {
        rot_at(self.model.qpos_spring(), self.joint_qpos[j])
    }
}

fn armature_stats(sim: &SimScene, mjcf: &mjcf::Mjcf) -> ArmatureStats {
    let mut s = ArmatureStats { joints: mjcf.joints.len(), ..Default::default() };
    for j in &mjcf.joints {
        if j.armature > 0.0 {
            s.with_armature += 1;
            // Mean-axis distal inertia implied by the damping law c = 2ζ√(K I).
            let info = &sim.joints[j.rapier];
            let zeta = if sim
                .scene
                .organs
                .get(sim.parts[info.child].organ as usize)
                .is_some_and(|o| o.class == OrganClass::Leaf)
            {
                crate::sim::leaf::LEAF_DAMPING_RATIO as f64
            } else {
                crate::sim::leaf::FRUIT_DAMPING_RATIO as f64
            };
            let k = info.spring.stiffness as f64;
            let i = (info.spring.damping as f64 / (2.0 * zeta)).powi(2) / k;
            s.max_frequency_drop = s.max_frequency_drop.max(1.0 - (i / (i + j.armature)).sqrt());
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_hanging_segment_sags_by_torque_over_stiffness() {
        // One rigid bar hinged at its end on the world by the ball joint the scene uses, its
        // spring reference at rest: the static sag must be τ/K (small angle), like the Rapier
        // unit test in physics.rs, with the same bar and spring.
        let (m, l, k, c) = (0.01f64, 0.1f64, 0.05f64, 0.002f64);
        let opts = MjOptions::default();
        let i = m * l * l / 12.0;
        let joint = mjcf::ball_joint_xml("hinge", Vec3::new(-(l as f32) / 2.0, 0.0, 0.0), k, c, 0.0);
        let xml = format!(
            "<mujoco>\n{}<worldbody><body pos=\"{} 0 1\"><inertial pos=\"0 0 0\" mass=\"{m}\" diaginertia=\"{i} {i} {i}\"/>{joint}</body></worldbody></mujoco>",
            mjcf::header(&opts),
            l / 2.0
        );
        let model = MjModel::from_xml_string(&xml).expect("hinged bar compiles");
        let mut data = model.make_data();
        for _ in 0..2400 {
            data.step();
        }
        let sag = rot_at(data.qpos(), 0).to_scaled_axis().length() as f64;
        let expected = m * 9.81 * l / 2.0 / k;
        assert!((sag - expected).abs() / expected < 0.05, "sag {sag} rad, expected {expected}");
        assert!(data.ffi().warning.iter().all(|w| w.number == 0));
    }

    #[test]
    fn armature_only_above_the_step_limit() {
        let dt = DT as f64;
        // ω·dt = 0.5: none; ω·dt = 2: enough to bring it to 1.
        assert_eq!(mjcf::armature_for(1.0, (dt / 0.5).powi(2), dt), 0.0);
        let i = (dt / 2.0).powi(2);
        let a = mjcf::armature_for(1.0, i, dt);
        assert!(((1.0 / (i + a)).sqrt() * dt - 1.0).abs() < 1e-9);
    }

    #[test]
    fn options_are_validated() {
        assert!(MjOptions::default().validate().is_ok());
        assert!(MjOptions { timestep: 0.0, ..Default::default() }.validate().is_err());
        assert!(MjOptions { stiffness_scale: f64::NAN, ..Default::default() }.validate().is_err());
        assert!(MjOptions { memory_mb: 0, ..Default::default() }.validate().is_err());
    }
}
