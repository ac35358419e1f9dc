//! Calibration: each blade's softness scaled until its static tip sag matches the chain's.

use super::*;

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

/// The blade of `organ` in the settled world: particle ↔ mesh vertex maps, faces, lumped
/// masses, pins, tip particle and the chain's target sag.
pub(super) struct Blade {
    pub(super) vertices: Vec<u32>,
    pub(super) faces: Vec<[u32; 3]>,
    pub(super) rest: Vec<Vec3>,
    pub(super) masses: Vec<f32>,
    pub(super) pinned: Vec<u32>,
    pub(super) tip: usize,
    pub(super) chain_sag: f32,
}

pub(super) fn blade_of(sim: &SimScene, organ: u32, opts: &SoftOptions) -> Result<Blade> {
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

pub(super) fn builder(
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
pub(super) fn measure_sag(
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

pub(super) fn calibrate(
    params: &IntegrationParameters,
    organ: u32,
    blade: &Blade,
    opts: &SoftOptions,
) -> Result<LeafCalibration> {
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
