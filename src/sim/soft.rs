//! Soft-body leaves: the second leaf model of the Rapier backend ([`super::LeafModel::Soft`]).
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

use super::backend::TrialRun;
use super::leaf::{self, LEAF_AREAL_DENSITY};
use super::physics::{DT, FRICTION, G_FINGER, G_FRUIT, G_LEAF, G_STEM, GRAVITY, SimScene, World};
use super::push::{MAX_LINEAR_SPEED, PushParams, PushPlan};
use super::robot::{Mount, Robot};
use crate::plant::OrganClass;
use crate::plant::mesh::PART_PETIOLE;
use anyhow::{Context, Result, bail};
use parry3d::math::{Rotation, Vec3};
use rapier3d::prelude::*;
use rayon::prelude::*;
use std::collections::{HashMap, HashSet};

/// A particle farther than this from its rest position is a runaway (a blow-up), metres.
pub const RUNAWAY_DISTANCE: f32 = 0.5;
/// The material's tear strain is the requested one times this, so that nothing tears while Rapier
/// still computes edge stress (docs/design.md#soft-body-leaves).
pub const TEAR_SCALE: f32 = 1000.0;

/// Natural frequencies (Hz) of the soft constraint families, and their damping ratio.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Softness {
    /// Structural edges (stretching).
    pub edge_hz: f32,
    /// Dihedral bending.
    pub bend_hz: f32,
    /// Shape matching (the whole blade pulled toward its best-fit rigid rest shape).
    pub shape_hz: f32,
    /// Damping ratio of every family.
    pub damping_ratio: f32,
}

impl Default for Softness {
    /// 600 / 1000 / 200 Hz (edge / bend / shape matching; the bending pair is scaled per blade
    /// by the calibration, the edges stay: docs/design.md#soft-body-leaves).
    fn default() -> Self {
        Self { edge_hz: 600.0, bend_hz: 1000.0, shape_hz: 200.0, damping_ratio: 1.0 }
    }
}

impl Softness {
    /// The bending frequencies (dihedral and shape matching) times `s`; the edges keep theirs
    /// (a blade bends, it hardly stretches: scaled edges let the finger stretch the blade's rim
    /// by > 100 % at the soft end of the calibrated range).
    pub fn scaled(&self, s: f32) -> Self {
        Self {
            edge_hz: self.edge_hz,
            bend_hz: self.bend_hz * s,
            shape_hz: self.shape_hz * s,
            damping_ratio: self.damping_ratio,
        }
    }

    fn material(&self, tear_strain: f32) -> SoftBodyMaterial {
        let z = self.damping_ratio;
        SoftBodyMaterial {
            edge_softness: SpringCoefficients::new(self.edge_hz, z),
            bend_softness: SpringCoefficients::new(self.bend_hz, z),
            shape_matching_softness: SpringCoefficients::new(self.shape_hz, z),
            tear_strain: Some(tear_strain * TEAR_SCALE),
            ..SoftBodyMaterial::default()
        }
    }
}

/// How a soft blade hangs on its petiole.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Junction {
    /// The petiole keeps its spring to the stem (the chain's joint 0) and the blade's base
    /// particles are attached to it by two-way point constraints (`attach_particle`).
    #[default]
    Attached,
    /// The petiole is fixed at its settled pose and the blade's base particles are pinned.
    Pinned,
}

/// Settings of the soft-leaf model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SoftOptions {
    /// Reference softness, scaled per blade by the calibration.
    pub reference: Softness,
    /// Static tip sag each blade is calibrated to, metres; `None`: the chain model's own tip
    /// deflection of the same blade (docs/design.md#soft-body-leaves).
    pub target_sag: Option<f32>,
    /// Relative calibration tolerance on the sag (default 5 %).
    pub calibration_tolerance: f32,
    /// Most calibration rounds (sag measurements) per blade.
    pub calibration_rounds: usize,
    /// Longest simulated time of one calibration round, seconds (it stops earlier once static).
    pub calibration_time: f32,
    /// A calibration round is static once no particle moves faster than this, m/s.
    pub static_speed: f32,
    /// Extra soft substeps requested by the particles (on top of the world's solver iterations).
    pub extra_substeps: usize,
    /// Most extra substeps the calibration may add to a blade whose bending saturates (a fine
    /// mesh needs frequencies above the substep rate to sag as little as the chain).
    pub max_extra_substeps: usize,
    /// Leaves with a blade vertex this close to the fruit's centre are soft in a trial, metres.
    pub near_radius: f32,
    /// Tear strain of the blade edges: [`crate::sim::TrialRun::peak_stress`] is relative to it.
    pub tear_strain: f32,
    /// Contact skin of the blade surface (its half thickness for contacts), metres.
    pub thickness: f32,
    /// Blade vertices within this fraction of the blade length from the blade base are pinned
    /// (or attached).
    pub pin_fraction: f32,
    /// Petiole–blade junction.
    pub junction: Junction,
}

impl Default for SoftOptions {
    fn default() -> Self {
        Self {
            reference: Softness::default(),
            target_sag: None,
            calibration_tolerance: 0.05,
            calibration_rounds: 8,
            calibration_time: 3.0,
            static_speed: 2e-4,
            extra_substeps: 0,
            max_extra_substeps: 8,
            near_radius: 0.15,
            tear_strain: 0.05,
            thickness: 0.001,
            pin_fraction: 0.1,
            junction: Junction::Attached,
        }
    }
}

impl SoftOptions {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        let r = &self.reference;
        for (name, v) in
            [("edge frequency", r.edge_hz), ("bend frequency", r.bend_hz), ("shape-matching frequency", r.shape_hz)]
        {
            if !(v.is_finite() && v > 0.0) {
                bail!("soft leaves: {name} {v} Hz must be positive");
            }
        }
        if !(r.damping_ratio.is_finite() && r.damping_ratio >= 0.0) {
            bail!("soft leaves: damping ratio {} must be non-negative", r.damping_ratio);
        }
        if let Some(t) = self.target_sag
            && !(t.is_finite() && t > 0.0)
        {
            bail!("soft leaves: target sag {t} m must be positive");
        }
        for (name, v) in [
            ("calibration tolerance", self.calibration_tolerance),
            ("calibration time", self.calibration_time),
            ("static speed", self.static_speed),
            ("near radius", self.near_radius),
            ("tear strain", self.tear_strain),
            ("thickness", self.thickness),
        ] {
            if !(v.is_finite() && v > 0.0) {
                bail!("soft leaves: {name} {v} must be positive");
            }
        }
        if !(self.pin_fraction.is_finite() && (0.0..0.5).contains(&self.pin_fraction)) {
            bail!("soft leaves: pin fraction {} must lie in [0, 0.5)", self.pin_fraction);
        }
        if self.calibration_rounds == 0 {
            bail!("soft leaves: at least one calibration round");
        }
        Ok(())
    }
}

/// How one blade was calibrated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LeafCalibration {
    /// Leaf organ id.
    pub organ: u32,
    /// Particles (blade vertices).
    pub particles: usize,
    /// Particles held at the base (attached or pinned, per [`SoftOptions::junction`]).
    pub pinned: usize,
    /// Target tip sag, metres.
    pub target_sag: f32,
    /// Tip sag at the reference softness, metres.
    pub reference_sag: f32,
    /// Tip sag at the calibrated softness, metres.
    pub sag: f32,
    /// Calibrated frequency scale (1 = the reference softness).
    pub scale: f32,
    /// Extra soft substeps the blade needs (see [`SoftOptions::max_extra_substeps`]).
    pub extra_substeps: usize,
    /// Rounds run.
    pub rounds: usize,
    /// Soft-body steps simulated by the calibration.
    pub steps: usize,
    /// Wall time of the calibration, seconds (for leaf-steps/s).
    pub seconds: f64,
}

impl LeafCalibration {
    /// Relative sag error `sag / target − 1`.
    pub fn error(&self) -> f32 {
        self.sag / self.target_sag - 1.0
    }
}

/// One calibrated blade.
#[derive(Clone, Debug)]
struct SoftLeaf {
    organ: u32,
    /// Organ mesh vertex index of each particle.
    vertices: Vec<u32>,
    /// Triangles over particle indices.
    faces: Vec<[u32; 3]>,
    /// Rest (settled) particle positions.
    rest: Vec<Vec3>,
    masses: Vec<f32>,
    pinned: Vec<u32>,
    softness: Softness,
    /// Settled-world colliders touching the blade at rest (contacts with them are dropped).
    excluded: Vec<ColliderHandle>,
    calibration: LeafCalibration,
}

/// The calibrated soft blades of a scene, ready to replace their chains in trials.
#[derive(Clone, Debug)]
pub struct SoftScene {
    leaves: Vec<SoftLeaf>,
    by_organ: HashMap<u32, usize>,
    opts: SoftOptions,
}

/// Contact filter of a trial: the settled world's, plus the soft blades' rest contacts.
struct SoftFilter<'a> {
    base: &'a dyn PhysicsHooks,
    excluded: HashSet<(ColliderHandle, ColliderHandle)>,
}

fn key(a: ColliderHandle, b: ColliderHandle) -> (ColliderHandle, ColliderHandle) {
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

fn leaf_groups() -> InteractionGroups {
    InteractionGroups::new(G_LEAF, G_STEM | G_LEAF | G_FRUIT | G_FINGER, InteractionTestMode::And)
}

/// The blade of `organ` in the settled world: particle ↔ mesh vertex maps, faces, lumped
/// masses, pins, tip particle and the chain's target sag.
struct Blade {
    vertices: Vec<u32>,
    faces: Vec<[u32; 3]>,
    rest: Vec<Vec3>,
    masses: Vec<f32>,
    pinned: Vec<u32>,
    tip: usize,
    chain_sag: f32,
}

fn blade_of(sim: &SimScene, organ: u32, opts: &SoftOptions) -> Result<Blade> {
    let o = sim.scene.organs.get(organ as usize).with_context(|| format!("soft leaves: no organ {organ}"))?;
    if o.class != OrganClass::Leaf {
        bail!("soft leaves: organ {organ} is not a leaf");
    }
    let chain = leaf::organ_chain(o).with_context(|| format!("soft leaves: leaf {organ} has no chain"))?;
    if chain.segments.len() != 3
        || sim.organ_parts[organ as usize].len() != 3
        || sim.organ_joints[organ as usize].len() != 3
    {
        bail!("soft leaves: leaf {organ} is not a petiole + two blade segments");
    }
    let mesh = &o.mesh;
    let settled = sim.posed_vertices(&sim.world, organ);
    let mut petiole_vertex = vec![false; mesh.vertices.len()];
    let mut particle = vec![u32::MAX; mesh.vertices.len()];
    let (mut vertices, mut faces) = (Vec::new(), Vec::new());
    for (f, face) in mesh.faces.iter().enumerate() {
        let part = mesh.parts.get(f).copied().unwrap_or(PART_PETIOLE);
        if part == PART_PETIOLE {
            for &v in face {
                if let Some(p) = petiole_vertex.get_mut(v as usize) {
                    *p = true;
                }
            }
            continue;
        }
        let mut tri = [0u32; 3];
        for (k, &v) in face.iter().enumerate() {
            let Some(slot) = particle.get_mut(v as usize) else {
                bail!("soft leaves: leaf {organ}: face index {v} out of range")
            };
            if *slot == u32::MAX {
                *slot = vertices.len() as u32;
                vertices.push(v);
            }
            tri[k] = *slot;
        }
        faces.push(tri);
    }
    if faces.len() < 2 {
        bail!("soft leaves: leaf {organ} has {} blade faces", faces.len());
    }
    let rest: Vec<Vec3> = vertices.iter().map(|&v| settled[v as usize]).collect();
    // Lumped masses: a third of each triangle's area per corner, scaled to the chain's blade mass.
    let mut masses = vec![0.0f32; rest.len()];
    for t in &faces {
        let (a, b, c) = (rest[t[0] as usize], rest[t[1] as usize], rest[t[2] as usize]);
        let m = 0.5 * (b - a).cross(c - a).length() * LEAF_AREAL_DENSITY / 3.0;
        for &i in t {
            masses[i as usize] += m;
        }
    }
    let total: f32 = masses.iter().sum();
    let chain_mass = chain.segments[1].mass + chain.segments[2].mass;
    if !(total > 0.0 && chain_mass > 0.0) {
        bail!("soft leaves: leaf {organ}: blade without area");
    }
    // A vertex of a zero-area corner still needs a finite mass.
    let floor = 1e-3 * total / rest.len() as f32;
    for m in &mut masses {
        *m = (*m).max(floor) * chain_mass / total;
    }
    // Pins: near the blade base (the petiole → blade joint, in the settled pose).
    let base_part = &sim.parts[sim.organ_parts[organ as usize][0]];
    let rest_to_settled = *sim.world.bodies[base_part.body].position() * base_part.rest.inverse();
    let anchor = rest_to_settled.transform_point(chain.anchors[1]);
    let mut by_distance: Vec<(f32, u32)> =
        rest.iter().enumerate().map(|(i, p)| ((*p - anchor).length(), i as u32)).collect();
    by_distance.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let tip = by_distance.last().map(|x| x.1 as usize).unwrap_or(0);
    // Distance along the blade (base → tip), not from the anchor: the pinned band spans the
    // blade's width, and it must span at least two vertex rows, or the blade hinges freely about
    // the line of its first row (no dihedral crosses a boundary row).
    let axis = (rest[tip] - anchor).normalize_or_zero();
    let blade_length = (rest[tip] - anchor).length();
    let band = opts.pin_fraction * blade_length;
    let mut pinned: Vec<u32> = by_distance
        .iter()
        .enumerate()
        .filter(|(rank, (_, i))| {
            *rank < 3
                || (rest[*i as usize] - anchor).dot(axis) <= band
                || petiole_vertex[vertices[*i as usize] as usize]
        })
        .map(|(_, (_, i))| *i)
        .collect();
    pinned.sort_unstable();
    if pinned.len() >= rest.len() {
        bail!("soft leaves: leaf {organ}: every blade particle is pinned");
    }
    // The chain's linearised static tip deflection with the petiole held (docs/design.md#soft-body-leaves).
    let g = Vec3::new(0.0, 0.0, -GRAVITY);
    let tip_rest = mesh.vertices[vertices[tip] as usize];
    let mut delta = Vec3::ZERO;
    for s in 1..3 {
        let a = chain.anchors[s];
        let tau: Vec3 = chain.segments[s..].iter().map(|seg| (seg.com - a).cross(g * seg.mass)).sum();
        let k = sim.joints[sim.organ_joints[organ as usize][s]].spring.stiffness;
        delta += (tau / k).cross(tip_rest - a);
    }
    Ok(Blade { vertices, faces, rest, masses, pinned, tip, chain_sag: delta.length() })
}

fn builder(
    rest: &[Vec3],
    faces: &[[u32; 3]],
    masses: &[f32],
    pinned: &[u32],
    softness: &Softness,
    extra: usize,
    opts: &SoftOptions,
) -> Result<SoftBodyBuilder> {
    let b = SoftBodyBuilder::trimesh(rest.to_vec(), faces.to_vec()).context("soft leaves: empty blade mesh")?;
    let pins: Vec<u32> = if opts.junction == Junction::Pinned { pinned.to_vec() } else { Vec::new() };
    Ok(b.masses(masses.to_vec())
        .pinned_particles(pins)
        .material(softness.material(opts.tear_strain))
        .shape_matching(true)
        .particle_radius(opts.thickness)
        .additional_solver_iterations(extra))
}

/// Static tip sag of a blade under gravity at `softness`, pinned, from its rest shape; with the
/// steps simulated.
fn measure_sag(
    params: &IntegrationParameters,
    blade: &Blade,
    softness: &Softness,
    extra: usize,
    opts: &SoftOptions,
) -> Result<(f32, usize)> {
    let mut w = World::empty();
    w.params = *params;
    // Air damping only speeds up settling: it changes no static deflection.
    let b = builder(&blade.rest, &blade.faces, &blade.masses, &blade.pinned, softness, extra, opts)?
        .no_surface_collider()
        .linear_damping(3.0)
        .can_sleep(false);
    let h = w.soft.insert(b, &mut w.bodies, &mut w.colliders);
    if opts.junction == Junction::Attached {
        // The petiole held: the same point constraints as in a trial, to a fixed body.
        let holder = w.bodies.insert(RigidBodyBuilder::fixed().build());
        if let Some(sb) = w.soft.get_mut(h) {
            for &i in &blade.pinned {
                sb.attach_particle(i as usize, holder, &w.bodies);
            }
        }
    }
    let mut pipeline = PhysicsPipeline::new();
    let max_steps = (opts.calibration_time / DT).ceil() as usize;
    let mut steps = 0;
    while steps < max_steps {
        w.step(&mut pipeline, &());
        steps += 1;
        let sb = &w.soft[h];
        if sb.particle_positions().any(|p| !p.is_finite()) {
            bail!("soft leaves: blade blew up in calibration at bend frequency {:.0} Hz", softness.bend_hz);
        }
        // Static: no particle moving, after at least a quarter second.
        if steps as f32 * DT > 0.25 && sb.particle_velocities().all(|v| v.length() < opts.static_speed) {
            break;
        }
    }
    Ok(((w.soft[h].particle_position(blade.tip) - blade.rest[blade.tip]).length(), steps))
}

fn calibrate(params: &IntegrationParameters, organ: u32, blade: &Blade, opts: &SoftOptions) -> Result<LeafCalibration> {
    let t0 = std::time::Instant::now();
    let target = opts.target_sag.unwrap_or(blade.chain_sag);
    if !(target.is_finite() && target > 0.0) {
        bail!("soft leaves: leaf {organ}: target sag {target} m");
    }
    // (scale, extra substeps, sag) per round.
    let mut tried: Vec<(f32, usize, f32)> = Vec::new();
    let mut steps = 0;
    let mut s = 1.0f32;
    let mut extra = opts.extra_substeps;
    for _ in 0..opts.calibration_rounds {
        let (sag, n) = measure_sag(params, blade, &opts.reference.scaled(s), extra, opts)?;
        steps += n;
        tried.push((s, extra, sag));
        if (sag / target - 1.0).abs() <= opts.calibration_tolerance || sag <= 0.0 {
            break;
        }
        // sag ∝ s^−p: p from the last two rounds at the same substeps, else 2.
        let k = tried.len();
        let slope = (k >= 2 && tried[k - 2].1 == extra).then(|| {
            let ((s0, _, g0), (s1, _, g1)) = (tried[k - 2], tried[k - 1]);
            -(g1 / g0).ln() / (s1 / s0).ln()
        });
        // Stiffening that no longer lowers the sag: the bending frequencies saturate at the
        // substep rate. More substeps (not a higher frequency) then.
        if let Some(p) = slope
            && p.is_finite()
            && p < 0.7
            && sag > target
            && s > 1.0
            && extra < opts.max_extra_substeps
        {
            extra = (2 * extra).max(4).min(opts.max_extra_substeps);
            continue;
        }
        let p = slope.filter(|p| p.is_finite()).map(|p| p.clamp(0.5, 4.0)).unwrap_or(2.0);
        s = (s * (sag / target).powf(1.0 / p)).clamp(1e-3, 1e3);
    }
    let best = tried
        .iter()
        .copied()
        .min_by(|a, b| (a.2 / target - 1.0).abs().total_cmp(&(b.2 / target - 1.0).abs()))
        .unwrap_or((1.0, opts.extra_substeps, 0.0));
    Ok(LeafCalibration {
        organ,
        particles: blade.rest.len(),
        pinned: blade.pinned.len(),
        target_sag: target,
        reference_sag: tried.first().map(|t| t.2).unwrap_or(0.0),
        sag: best.2,
        scale: best.0,
        extra_substeps: best.1,
        rounds: tried.len(),
        steps,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// Settled-world colliders (other than the leaf's own blade segments and the robot) within the
/// contact skin + 1 mm of a blade particle.
fn rest_contacts(sim: &SimScene, organ: u32, rest: &[Vec3], skin: f32) -> Vec<ColliderHandle> {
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
    /// the finger moves exactly as in [`super::push::execute`].
    pub fn execute(
        &self,
        sim: &SimScene,
        robot: &Robot,
        plan: &PushPlan,
        params: &PushParams,
        leaf: u32,
        fruit: u32,
    ) -> TrialRun {
        self.run(sim, robot, plan, params, leaf, fruit, None).0
    }

    /// [`Self::execute`], then the finger backs out as in [`super::push::retract`] and the scene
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
        self.run(sim, robot, plan, params, leaf, fruit, Some(settle))
    }

    #[allow(clippy::too_many_arguments)]
    fn run(
        &self,
        sim: &SimScene,
        robot: &Robot,
        plan: &PushPlan,
        params: &PushParams,
        leaf: u32,
        fruit: u32,
        retract: Option<f32>,
    ) -> (TrialRun, Option<f32>) {
        let rot = plan.rotation;
        let end_pose = robot.tip_pose(plan.waypoints[2], rot);
        let mut run = TrialRun {
            posed: Vec::new(),
            robot_pose: end_pose,
            failure: None,
            max_impulse: 0.0,
            max_joint_deg: 0.0,
            touched: false,
            steps: 0,
            peak_stress: None,
        };
        // A pushed leaf without a calibration would silently stay a chain: refuse the trial.
        if !self.by_organ.contains_key(&leaf) {
            run.failure = Some(format!("soft leaves: leaf {leaf} was not calibrated"));
            run.posed = vec![None; sim.scene.organs.len()];
            return (run, None);
        }
        let soft = self.soft_leaves(sim, fruit, leaf);
        let (mut world, handles, excluded) = match self.soft_world(sim, &soft) {
            Ok(x) => x,
            Err(e) => {
                run.failure = Some(format!("{e:#}"));
                run.posed = vec![None; sim.scene.organs.len()];
                return (run, None);
            }
        };
        let filter = SoftFilter { base: &sim.filter, excluded };
        if let Mount::Gantry(g) = &robot.mount {
            for w in plan.waypoints {
                if let Err(e) = g.solve(robot.tip_pose(w, rot).translation) {
                    run.failure = Some(format!("unreachable: {e}"));
                    run.posed = vec![None; sim.scene.organs.len()];
                    return (run, None);
                }
            }
        }
        if let Some(b) = world.bodies.get_mut(sim.robot_body) {
            b.set_position(robot.tip_pose(plan.waypoints[0], rot), true);
        }
        let pushed = soft.iter().position(|&o| o == leaf);
        let mut watch = Watch::new(self, sim, &world, &soft, &handles, pushed);
        let path =
            [(plan.waypoints[0], 0.0), (plan.waypoints[1], params.approach_speed), (plan.waypoints[2], params.speed)];
        let mut pipeline = PhysicsPipeline::new();
        run.failure = drive(sim, &mut world, &mut pipeline, &filter, robot, rot, &path, params.hold, &mut watch);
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
        (run, back_to_rest)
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
                posed.push(moved.then(|| {
                    // Petiole vertices ride on the petiole body (segment 0); the blade is the
                    // particles.
                    let mut v = sim.posed_vertices(&sim.world, o.id);
                    for ((x, local), &seg) in
                        v.iter_mut().zip(&sim.local_vertices[o.id as usize]).zip(&sim.vertex_part[o.id as usize])
                    {
                        if seg == 0 {
                            *x = pose.transform_point(*local);
                        }
                    }
                    for (k, p) in l.vertices.iter().zip(sb.particle_positions()) {
                        v[*k as usize] = p;
                    }
                    v
                }));
            } else {
                posed.push(sim.organ_moved(world, &sim.world, o.id).then(|| sim.posed_vertices(world, o.id)));
            }
        }
        posed
    }
}

/// The pushed blade as the rotation and stress proxies see it.
struct PushedBlade {
    handle: SoftBodyHandle,
    /// Faces counted in the rotation proxy (slivers left out) and their settled normals.
    faces: Vec<[u32; 3]>,
    normals: Vec<Vec3>,
    /// Edges shorter than this are left out of the stress proxy.
    min_edge: f32,
}

/// What a trial tracks step by step.
struct Watch {
    robot_colliders: Vec<ColliderHandle>,
    /// Colliders of the pushed leaf (its fixed petiole and its soft surface).
    leaf_colliders: HashSet<ColliderHandle>,
    handles: Vec<SoftBodyHandle>,
    rest: Vec<Vec<Vec3>>,
    pushed: Option<PushedBlade>,
    max_impulse: f32,
    touched: bool,
    max_normal_deg: f32,
    peak_stress: f32,
    steps: usize,
}

fn normal(p: &[Vec3], t: &[u32; 3]) -> Vec3 {
    let (a, b, c) = (p[t[0] as usize], p[t[1] as usize], p[t[2] as usize]);
    (b - a).cross(c - a).normalize_or_zero()
}

impl Watch {
    fn new(
        scene: &SoftScene,
        sim: &SimScene,
        world: &World,
        soft: &[u32],
        handles: &[SoftBodyHandle],
        pushed: Option<usize>,
    ) -> Self {
        let mut leaf_colliders = HashSet::new();
        let mut pushed_blade = None;
        if let Some(i) = pushed {
            let organ = soft[i];
            let l = &scene.leaves[scene.by_organ[&organ]];
            leaf_colliders.extend(sim.parts[sim.organ_parts[organ as usize][0]].colliders.iter().copied());
            leaf_colliders.extend(world.soft[handles[i]].meshes().map(|m| m.collider()));
            let area = |t: &[u32; 3]| {
                let (a, b, c) = (l.rest[t[0] as usize], l.rest[t[1] as usize], l.rest[t[2] as usize]);
                (b - a).cross(c - a).length()
            };
            let mean = l.faces.iter().map(area).sum::<f32>() / l.faces.len().max(1) as f32;
            let faces: Vec<[u32; 3]> = l.faces.iter().copied().filter(|t| area(t) >= 0.1 * mean).collect();
            let normals = faces.iter().map(|t| normal(&l.rest, t)).collect();
            let sb = &world.soft[handles[i]];
            let lengths: Vec<f32> =
                sb.edges().iter().filter(|e| e.kind == SoftBodyEdgeKind::Structural).map(|e| e.rest_length).collect();
            let mean_edge = lengths.iter().sum::<f32>() / lengths.len().max(1) as f32;
            pushed_blade = Some(PushedBlade { handle: handles[i], faces, normals, min_edge: 0.1 * mean_edge });
        }
        Self {
            robot_colliders: sim.robot_colliders.clone(),
            leaf_colliders,
            handles: handles.to_vec(),
            rest: soft.iter().map(|o| scene.leaves[scene.by_organ[o]].rest.clone()).collect(),
            pushed: pushed_blade,
            max_impulse: 0.0,
            touched: false,
            max_normal_deg: 0.0,
            peak_stress: 0.0,
            steps: 0,
        }
    }

    /// Records one step; `Some(reason)` on a blow-up.
    fn record(&mut self, world: &World, pipeline: &PhysicsPipeline) -> Option<String> {
        self.steps += 1;
        if let Some(reason) = super::push::blow_up(world, pipeline) {
            return Some(reason);
        }
        for (h, rest) in self.handles.iter().zip(&self.rest) {
            let Some(sb) = world.soft.get(*h) else { return Some("a soft leaf vanished".to_string()) };
            for ((p, v), r) in sb.particle_positions().zip(sb.particle_velocities()).zip(rest) {
                if !(p.is_finite() && v.is_finite()) {
                    return Some("non-finite soft particle".to_string());
                }
                if v.length() > MAX_LINEAR_SPEED {
                    return Some(format!("soft particle speed {:.1} m/s", v.length()));
                }
                if (p - *r).length() > RUNAWAY_DISTANCE {
                    return Some(format!("soft particle {:.2} m from rest", (p - *r).length()));
                }
            }
        }
        for &rc in &self.robot_colliders {
            for pair in world.narrow.contact_pairs_with(rc) {
                let imp = pair.total_impulse_magnitude();
                if imp.is_finite() {
                    self.max_impulse = self.max_impulse.max(imp);
                }
                if imp > 0.0
                    && (self.leaf_colliders.contains(&pair.collider1) || self.leaf_colliders.contains(&pair.collider2))
                {
                    self.touched = true;
                }
            }
        }
        if let Some(PushedBlade { handle, faces, normals, min_edge }) = &self.pushed {
            let sb = &world.soft[*handle];
            let p: Vec<Vec3> = sb.particle_positions().collect();
            for (t, n0) in faces.iter().zip(normals) {
                let n = normal(&p, t);
                if n != Vec3::ZERO && *n0 != Vec3::ZERO {
                    self.max_normal_deg = self.max_normal_deg.max(n.dot(*n0).clamp(-1.0, 1.0).acos().to_degrees());
                }
            }
            for e in sb.edges() {
                let s = e.stress();
                if s.is_finite() && e.rest_length >= *min_edge {
                    self.peak_stress = self.peak_stress.max(s);
                }
            }
        }
        None
    }
}

/// [`super::push`]'s `drive`, step for step: the TCP follows `path` (`(point, speed)` legs after
/// the first point) at the same leg times, then holds for `hold` seconds.
#[allow(clippy::too_many_arguments)]
fn drive(
    sim: &SimScene,
    world: &mut World,
    pipeline: &mut PhysicsPipeline,
    hooks: &dyn PhysicsHooks,
    robot: &Robot,
    rot: Rotation,
    path: &[(Vec3, f32)],
    hold: f32,
    watch: &mut Watch,
) -> Option<String> {
    let path = super::push::FingerPath::new(path, hold);
    for step in 1..=path.steps(DT) {
        let tcp = path.tcp_at(step as f32 * DT);
        if let Some(b) = world.bodies.get_mut(sim.robot_body) {
            b.set_next_kinematic_position(robot.tip_pose(tcp, rot));
        }
        world.step(pipeline, hooks);
        if let Some(reason) = watch.record(world, pipeline) {
            return Some(reason);
        }
    }
    None
}
