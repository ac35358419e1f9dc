//! The pushing robot, read from a URDF file with `urdf-rs`.
//!
//! Only the **end-effector group** enters the physics world: the named tip link and every link
//! joined to it by `fixed` joints. Links upstream of the first actuated joint (a gantry's beams
//! and carriages) are taken to be outside the canopy and are not simulated.
//!
//! The tip link's **+z axis is the finger's pointing axis**. Its first `<collision>` element
//! must be a sphere, capsule, cylinder or box (URDF capsules and cylinders lie along the
//! element's z). The **tool centre point** (TCP) the push controller steers is derived from that
//! collider alone: the centre of its rounded end, i.e. `contact_radius` behind its distal
//! extreme along +z, where `contact_radius` is its lateral half-width. Nothing about the tip's
//! size or offset is a constant in code.
//!
//! How the tip link is posed ([`Mount`]):
//! * every joint from the URDF root to the group is `fixed` or `floating`: a **kinematic
//!   mount** — the group is posed freely in 6 DoF, with its +z along the push's approach
//!   direction (−d_k);
//! * otherwise exactly three `prismatic` joints (plus `fixed` ones) with independent axes: a
//!   **gantry** — orientation fixed to the URDF's zero pose with the robot root at the world
//!   origin, the three joint values solved for each TCP target and checked against the limits.

use anyhow::{Context, Result, bail};
use parry3d::math::{Pose, Rotation, Vec3};
use parry3d::shape::{Shape, SharedShape};
use std::collections::HashMap;
use std::path::Path;

/// How the end-effector group is driven.
#[derive(Clone, Debug)]
pub enum Mount {
    /// Free 6-DoF kinematic mount: the finger points along the approach direction.
    Free,
    /// Three-axis gantry: fixed tip orientation, TCP reachable within the joint limits.
    Gantry(Gantry),
}

/// A prismatic three-axis gantry, linearised at its zero pose (prismatic joints do not rotate).
#[derive(Clone, Debug)]
pub struct Gantry {
    /// Tip-link pose at zero joint values, world frame (root at the origin).
    pub zero_tip: Pose,
    /// Joint names, world axes (unit) and limits `[lower, upper]`, metres.
    pub axes: Vec<(String, Vec3, [f32; 2])>,
}

impl Gantry {
    /// Joint values that put the tip link's origin at `tip_origin`, or the name of the first
    /// joint whose limits that violates.
    pub fn solve(&self, tip_origin: Vec3) -> std::result::Result<[f32; 3], String> {
        let delta = tip_origin - self.zero_tip.translation;
        let m = parry3d::math::Matrix::from_cols(self.axes[0].1, self.axes[1].1, self.axes[2].1);
        let q = m.inverse() * delta;
        let q = [q.x, q.y, q.z];
        for (i, (name, _, [lo, hi])) in self.axes.iter().enumerate() {
            if !(q[i] >= lo - 1e-6 && q[i] <= hi + 1e-6) {
                return Err(format!("joint {name} would need {:.3} m (limits {lo:.3}..{hi:.3})", q[i]));
            }
        }
        Ok(q)
    }
}

/// Shape kind of a URDF collision element (for reports).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TipKind {
    /// `<sphere>`.
    Sphere,
    /// `<capsule>`.
    Capsule,
    /// `<cylinder>`.
    Cylinder,
    /// `<box>`.
    Box,
}

/// A robot loaded from URDF: the end-effector group's colliders in the tip-link frame, the TCP
/// and how the tip link is driven.
#[derive(Clone)]
pub struct Robot {
    /// `<robot name>`.
    pub name: String,
    /// Name of the tip link.
    pub tip_link: String,
    /// Kind of the tip collider.
    pub tip_kind: TipKind,
    /// Colliders of the end-effector group, each with its pose in the tip-link frame; the tip
    /// collider first.
    pub shapes: Vec<(SharedShape, Pose)>,
    /// Tool centre point in the tip-link frame.
    pub tcp: Vec3,
    /// Lateral half-width of the tip collider (its radius for round tips), metres.
    pub contact_radius: f32,
    /// How the tip link is posed.
    pub mount: Mount,
}

impl std::fmt::Debug for Robot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Robot")
            .field("name", &self.name)
            .field("tip_link", &self.tip_link)
            .field("tip_kind", &self.tip_kind)
            .field("shapes", &self.shapes.len())
            .field("tcp", &self.tcp)
            .field("contact_radius", &self.contact_radius)
            .field("mount", &self.mount)
            .finish()
    }
}

/// The bundled finger (a capsule tip on a short link, kinematic mount).
pub const FINGER_URDF: &str = include_str!("../../robots/finger.urdf");
/// The bundled three-axis gantry carrying the same finger.
pub const GANTRY_URDF: &str = include_str!("../../robots/gantry.urdf");
/// Default tip link name.
pub const DEFAULT_TIP_LINK: &str = "tip";

/// Largest offset of a URDF origin and largest joint limit, metres (a gantry's beams included).
pub const MAX_URDF_OFFSET: f64 = 100.0;
/// Largest size of a collider of the end-effector group, metres.
pub const MAX_COLLIDER_SIZE: f64 = 1.0;
/// Largest lateral half-width of the tip collider (the finger's contact radius), metres.
pub const MAX_CONTACT_RADIUS: f32 = 0.05;

/// Refuses an origin that is not finite or lies beyond [`MAX_URDF_OFFSET`] (as `f32` it would
/// overflow or swallow the canopy's millimetres), or an angle that is not finite.
fn check_origin(p: &urdf_rs::Pose, what: &str) -> Result<()> {
    if let Some(v) = p.xyz.0.iter().find(|v| !(v.is_finite() && v.abs() <= MAX_URDF_OFFSET)) {
        bail!("{what}: origin xyz {v} is not a finite offset within ±{MAX_URDF_OFFSET} m");
    }
    if let Some(v) = p.rpy.0.iter().find(|v| !v.is_finite()) {
        bail!("{what}: origin rpy {v} is not a finite angle");
    }
    Ok(())
}

fn pose_of(p: &urdf_rs::Pose) -> Pose {
    let [x, y, z] = p.xyz.0.map(|v| v as f32);
    let [roll, pitch, yaw] = p.rpy.0.map(|v| v as f32);
    // URDF rpy: fixed-axis roll about x, then pitch about y, then yaw about z.
    let rot = Rotation::from_euler(parry3d::glamx::EulerRot::ZYX, yaw, pitch, roll);
    Pose::from_parts(Vec3::new(x, y, z), rot)
}

fn positive(v: f64, what: &str, link: &str) -> Result<f32> {
    if v.is_finite() && v > 0.0 && v <= MAX_COLLIDER_SIZE {
        Ok(v as f32)
    } else {
        bail!("link `{link}`: {what} {v} is outside (0, {MAX_COLLIDER_SIZE}] m")
    }
}

/// The collider of one URDF collision element, in its link's frame.
fn collision_shape(c: &urdf_rs::Collision, link: &str) -> Result<(SharedShape, Pose, TipKind)> {
    check_origin(&c.origin, &format!("link `{link}`: collision"))?;
    let origin = pose_of(&c.origin);
    // parry's cylinders and capsules lie along y; URDF's along z.
    let y_to_z = Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2);
    Ok(match &c.geometry {
        urdf_rs::Geometry::Sphere { radius } => {
            (SharedShape::ball(positive(*radius, "sphere radius", link)?), origin, TipKind::Sphere)
        }
        urdf_rs::Geometry::Capsule { radius, length } => {
            let r = positive(*radius, "capsule radius", link)?;
            let l = positive(*length, "capsule length", link)?;
            (SharedShape::capsule_z(0.5 * l, r), origin, TipKind::Capsule)
        }
        urdf_rs::Geometry::Cylinder { radius, length } => {
            let r = positive(*radius, "cylinder radius", link)?;
            let l = positive(*length, "cylinder length", link)?;
            (SharedShape::cylinder(0.5 * l, r), origin * Pose::from_rotation(y_to_z), TipKind::Cylinder)
        }
        urdf_rs::Geometry::Box { size } => {
            let [x, y, z] = size.0;
            let (x, y, z) =
                (positive(x, "box size", link)?, positive(y, "box size", link)?, positive(z, "box size", link)?);
            (SharedShape::cuboid(0.5 * x, 0.5 * y, 0.5 * z), origin, TipKind::Box)
        }
        urdf_rs::Geometry::Mesh { filename, .. } => {
            bail!(
                "link `{link}`: mesh collision geometry ({filename}) is not supported; use sphere, capsule, cylinder or box"
            )
        }
    })
}

impl Robot {
    /// Reads a URDF file; `tip_link` names the finger's tip link.
    pub fn load(path: &Path, tip_link: &str) -> Result<Self> {
        let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
        Self::from_urdf_str(&text, tip_link).with_context(|| format!("{}", path.display()))
    }

    /// Parses URDF text; `tip_link` names the finger's tip link. Errors are one line (names
    /// quoted from the file may hold line breaks: found by the fuzz run of tests/fuzz.rs).
    pub fn from_urdf_str(text: &str, tip_link: &str) -> Result<Self> {
        Self::parse_urdf(text, tip_link).map_err(|e| anyhow::anyhow!(format!("{e:#}").replace(['\n', '\r'], " ")))
    }

    fn parse_urdf(text: &str, tip_link: &str) -> Result<Self> {
        let urdf = urdf_rs::read_from_string(text)
            .map_err(|e| anyhow::anyhow!("not a valid URDF: {}", e.to_string().replace('\n', " ")))?;
        let links: HashMap<&str, &urdf_rs::Link> = urdf.links.iter().map(|l| (l.name.as_str(), l)).collect();
        let Some(tip) = links.get(tip_link) else {
            let names: Vec<&str> = urdf.links.iter().map(|l| l.name.as_str()).collect();
            bail!("robot `{}` has no link named `{tip_link}` (links: {})", urdf.name, names.join(", "));
        };
        let parent_joint: HashMap<&str, &urdf_rs::Joint> =
            urdf.joints.iter().map(|j| (j.child.link.as_str(), j)).collect();
        for j in &urdf.joints {
            check_origin(&j.origin, &format!("joint `{}`", j.name))?;
            for l in [&j.parent.link, &j.child.link] {
                if !links.contains_key(l.as_str()) {
                    bail!("joint `{}` names link `{l}`, which the robot does not have", j.name);
                }
            }
        }
        let tip_collision =
            tip.collision.first().with_context(|| format!("tip link `{tip_link}` has no <collision> geometry"))?;
        let (tip_shape, tip_pose, tip_kind) =
            collision_shape(tip_collision, tip_link).with_context(|| "unsupported tip geometry".to_string())?;

        // The end-effector group: links reachable from the tip through fixed joints, with their
        // poses in the tip frame.
        let mut group: Vec<(&str, Pose)> = vec![(tip_link, Pose::IDENTITY)];
        let mut i = 0;
        while i < group.len() {
            let (name, pose) = group[i];
            for j in urdf.joints.iter().filter(|j| j.joint_type == urdf_rs::JointType::Fixed) {
                let o = pose_of(&j.origin);
                let (other, other_pose) = if j.parent.link == name {
                    (j.child.link.as_str(), pose * o)
                } else if j.child.link == name {
                    (j.parent.link.as_str(), pose * o.inverse())
                } else {
                    continue;
                };
                if !group.iter().any(|(n, _)| *n == other) {
                    group.push((other, other_pose));
                }
            }
            i += 1;
            if group.len() > 1000 {
                bail!("robot `{}`: the fixed-joint group of `{tip_link}` is not a tree", urdf.name);
            }
        }
        let mut shapes = vec![(tip_shape.clone(), tip_pose)];
        for (name, pose) in &group {
            let link = links[name];
            for (n, c) in link.collision.iter().enumerate() {
                if *name == tip_link && n == 0 {
                    continue;
                }
                let (s, p, _) = collision_shape(c, name)?;
                shapes.push((s, *pose * p));
            }
        }

        // TCP and contact radius from the tip collider's bounds in the tip frame.
        let aabb = tip_shape.compute_aabb(&tip_pose);
        let half = aabb.half_extents();
        let contact_radius = half.x.min(half.y);
        if !(contact_radius.is_finite() && contact_radius <= MAX_CONTACT_RADIUS) {
            bail!(
                "tip link `{tip_link}`: contact radius {contact_radius} m (the tip collider's lateral half-width) is beyond the allowed {MAX_CONTACT_RADIUS} m"
            );
        }
        let c = aabb.center();
        let tcp = Vec3::new(c.x, c.y, aabb.maxs.z - contact_radius);

        // Mount: walk from the group's top link to the root.
        let top = group
            .iter()
            .map(|(n, _)| *n)
            .find(|n| {
                parent_joint.get(n).is_none_or(|j| {
                    j.joint_type != urdf_rs::JointType::Fixed || !group.iter().any(|(g, _)| *g == j.parent.link)
                })
            })
            .unwrap_or(tip_link);
        let top_pose_in_tip = group.iter().find(|(n, _)| *n == top).map(|(_, p)| *p).unwrap_or(Pose::IDENTITY);
        let mut chain: Vec<&urdf_rs::Joint> = Vec::new();
        let mut cur = top;
        while let Some(j) = parent_joint.get(cur) {
            chain.push(j);
            cur = j.parent.link.as_str();
            if chain.len() > urdf.joints.len() {
                bail!("robot `{}`: the joints form a loop", urdf.name);
            }
        }
        chain.reverse(); // root → top
        let mut prismatic = Vec::new();
        for j in &chain {
            match j.joint_type {
                urdf_rs::JointType::Fixed | urdf_rs::JointType::Floating => {}
                urdf_rs::JointType::Prismatic => prismatic.push(*j),
                ref t => bail!(
                    "joint `{}`: type {t:?} is not supported between the root and the tip (the push controller drives kinematic mounts and prismatic gantries)",
                    j.name
                ),
            }
        }
        let floating = chain.iter().any(|j| j.joint_type == urdf_rs::JointType::Floating);
        let mount = if prismatic.is_empty() {
            Mount::Free
        } else {
            if floating {
                bail!("robot `{}`: a floating joint and prismatic joints in one chain are not supported", urdf.name);
            }
            if prismatic.len() != 3 {
                bail!(
                    "robot `{}`: a gantry needs exactly 3 prismatic joints between the root and `{tip_link}`, found {}",
                    urdf.name,
                    prismatic.len()
                );
            }
            let mut pose = Pose::IDENTITY;
            let mut axes = Vec::new();
            for j in &chain {
                pose *= pose_of(&j.origin);
                if j.joint_type == urdf_rs::JointType::Prismatic {
                    let a = Vec3::from_array(j.axis.xyz.0.map(|v| v as f32));
                    if a.length().is_nan() || a.length() <= 1e-6 {
                        bail!("joint `{}`: zero axis", j.name);
                    }
                    let (lo, hi) = (j.limit.lower as f32, j.limit.upper as f32);
                    let within = |v: f64| v.is_finite() && v.abs() <= MAX_URDF_OFFSET;
                    if !within(j.limit.lower) || !within(j.limit.upper) {
                        bail!("joint `{}`: limits {lo}..{hi} are not finite within ±{MAX_URDF_OFFSET} m", j.name);
                    }
                    if lo.is_nan() || hi.is_nan() || lo > hi {
                        bail!("joint `{}`: limits {lo}..{hi} are empty", j.name);
                    }
                    axes.push((j.name.clone(), (pose.rotation * a).normalize(), [lo, hi]));
                }
            }
            let zero_tip = pose * top_pose_in_tip.inverse();
            let m = parry3d::math::Matrix::from_cols(axes[0].1, axes[1].1, axes[2].1);
            if m.determinant().abs() < 1e-3 {
                bail!("robot `{}`: the gantry's three prismatic axes are not independent", urdf.name);
            }
            Mount::Gantry(Gantry { zero_tip, axes })
        };
        Ok(Self {
            name: urdf.name.clone(),
            tip_link: tip_link.to_string(),
            tip_kind,
            shapes,
            tcp,
            contact_radius,
            mount,
        })
    }

    /// The bundled finger.
    pub fn finger() -> Result<Self> {
        Self::from_urdf_str(FINGER_URDF, DEFAULT_TIP_LINK).context("robots/finger.urdf")
    }

    /// The tip link's world rotation for an approach along `approach` (unit, toward the fruit).
    pub fn tip_rotation(&self, approach: Vec3) -> Rotation {
        match &self.mount {
            Mount::Free => Rotation::from_rotation_arc(Vec3::Z, approach.normalize()),
            Mount::Gantry(g) => g.zero_tip.rotation,
        }
    }

    /// The tip link's world pose that puts the TCP at `tcp_world` with rotation `rot`.
    pub fn tip_pose(&self, tcp_world: Vec3, rot: Rotation) -> Pose {
        Pose::from_parts(tcp_world - rot * self.tcp, rot)
    }

    /// The finger's surface as a triangle mesh in the tip-link frame (for rendering its own
    /// occlusion).
    pub fn mesh(&self) -> crate::plant::OrganMesh {
        let mut out = crate::plant::OrganMesh::default();
        for (shape, pose) in &self.shapes {
            let (vs, fs) = shape_trimesh(shape.as_ref());
            let base = out.vertices.len() as u32;
            out.vertices.extend(vs.into_iter().map(|v| pose.transform_point(v)));
            out.faces.extend(fs.into_iter().map(|f| [f[0] + base, f[1] + base, f[2] + base]));
        }
        out.parts = vec![0; out.faces.len()];
        out
    }
}

fn shape_trimesh(shape: &dyn Shape) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    if let Some(b) = shape.as_ball() {
        b.to_trimesh(12, 12)
    } else if let Some(c) = shape.as_capsule() {
        c.to_trimesh(12, 8)
    } else if let Some(c) = shape.as_cylinder() {
        c.to_trimesh(16)
    } else if let Some(c) = shape.as_cuboid() {
        c.to_trimesh()
    } else {
        (Vec::new(), Vec::new())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bundled_robots_load() {
        let f = Robot::finger().unwrap();
        assert_eq!(f.tip_kind, TipKind::Capsule);
        assert!(matches!(f.mount, Mount::Free));
        assert!(f.contact_radius > 0.003 && f.contact_radius < 0.02, "{}", f.contact_radius);
        assert!(f.shapes.len() >= 2);
        let g = Robot::from_urdf_str(GANTRY_URDF, DEFAULT_TIP_LINK).unwrap();
        let Mount::Gantry(gantry) = &g.mount else { panic!("gantry expected") };
        assert_eq!(gantry.axes.len(), 3);
        assert_eq!(g.contact_radius, f.contact_radius);
        assert!(gantry.solve(gantry.zero_tip.translation).is_ok());
        assert!(gantry.solve(Vec3::new(100.0, 0.0, 0.0)).is_err());
        // The TCP of a capsule tip: the distal sphere centre.
        let m = f.mesh();
        assert!(!m.faces.is_empty());
    }

    #[test]
    fn bad_robots_are_one_line_errors() {
        let e = Robot::from_urdf_str(FINGER_URDF, "nail").unwrap_err();
        assert!(format!("{e:#}").contains("no link named `nail`"), "{e:#}");
        let mesh_tip =
            FINGER_URDF.replace(r#"<capsule radius="0.008" length="0.02"/>"#, r#"<mesh filename="tip.stl"/>"#);
        assert_ne!(mesh_tip, FINGER_URDF);
        let e = format!("{:#}", Robot::from_urdf_str(&mesh_tip, "tip").unwrap_err());
        assert!(e.contains("unsupported tip geometry") && !e.contains('\n'), "{e}");
        let e = format!("{:#}", Robot::from_urdf_str("<robot name='x'><link name='tip'/></robot>", "tip").unwrap_err());
        assert!(e.contains("no <collision>"), "{e}");
        assert!(Robot::from_urdf_str("not xml", "tip").is_err());
    }
}
