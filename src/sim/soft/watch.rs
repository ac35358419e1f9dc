//! What a soft trial tracks step by step (the pushed blade's rotation and stress, blow-ups), and
//! the finger's drive along the plan.

use super::*;

/// The pushed blade as the rotation and stress proxies see it.
pub(super) struct PushedBlade {
    pub(super) handle: SoftBodyHandle,
    /// Faces counted in the rotation proxy (slivers left out) and their settled normals.
    pub(super) faces: Vec<[u32; 3]>,
    pub(super) normals: Vec<Vec3>,
    /// Edges shorter than this are left out of the stress proxy.
    pub(super) min_edge: f32,
}

/// What a trial tracks step by step.
pub(super) struct Watch {
    pub(super) robot_colliders: Vec<ColliderHandle>,
    /// Colliders of the pushed leaf (its fixed petiole and its soft surface).
    pub(super) leaf_colliders: HashSet<ColliderHandle>,
    pub(super) handles: Vec<SoftBodyHandle>,
    pub(super) rest: Vec<Vec<Vec3>>,
    pub(super) pushed: Option<PushedBlade>,
    pub(super) max_impulse: f32,
    pub(super) touched: bool,
    pub(super) max_normal_deg: f32,
    pub(super) peak_stress: f32,
    pub(super) steps: usize,
    /// The last step's largest finger contact impulse on the pushed leaf and on anything else,
    /// whether the finger touched the pushed leaf in it, and the blade's largest normal rotation
    /// after it (what the hold controller observes).
    pub(super) step: HoldStep,
}

pub(super) fn normal(p: &[Vec3], t: &[u32; 3]) -> Vec3 {
    let (a, b, c) = (p[t[0] as usize], p[t[1] as usize], p[t[2] as usize]);
    (b - a).cross(c - a).normalize_or_zero()
}

impl Watch {
    pub(super) fn new(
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
            step: HoldStep::default(),
        }
    }

    /// Records one step; `Some(reason)` on a blow-up.
    fn record(&mut self, world: &World, pipeline: &PhysicsPipeline) -> Option<String> {
        self.steps += 1;
        if let Some(reason) = crate::sim::push::blow_up(world, pipeline) {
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
        self.step = HoldStep::default();
        for &rc in &self.robot_colliders {
            for pair in world.narrow.contact_pairs_with(rc) {
                let imp = pair.total_impulse_magnitude();
                let on_leaf =
                    self.leaf_colliders.contains(&pair.collider1) || self.leaf_colliders.contains(&pair.collider2);
                if imp.is_finite() {
                    self.max_impulse = self.max_impulse.max(imp);
                    if on_leaf {
                        self.step.leaf_impulse = self.step.leaf_impulse.max(imp);
                    } else {
                        self.step.other_impulse = self.step.other_impulse.max(imp);
                    }
                }
                if imp > 0.0 && on_leaf {
                    self.touched = true;
                    self.step.touched = true;
                }
            }
        }
        if let Some(PushedBlade { handle, faces, normals, min_edge }) = &self.pushed {
            let sb = &world.soft[*handle];
            let p: Vec<Vec3> = sb.particle_positions().collect();
            for (t, n0) in faces.iter().zip(normals) {
                let n = normal(&p, t);
                if n != Vec3::ZERO && *n0 != Vec3::ZERO {
                    let deg = n.dot(*n0).clamp(-1.0, 1.0).acos().to_degrees();
                    self.max_normal_deg = self.max_normal_deg.max(deg);
                    self.step.joint_deg = self.step.joint_deg.max(deg);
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
pub(super) fn drive(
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
    let path = crate::sim::push::FingerPath::new(path, hold);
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

/// [`drive`] for push and hold: the TCP follows `control`'s targets, and after every step the
/// controller sees what `watch` recorded and, at its control ticks, the pushed leaf posed by
/// `posed` (the deformed blade on the petiole); stops when the controller's push is over.
#[allow(clippy::too_many_arguments)]
pub(super) fn drive_hold(
    sim: &SimScene,
    world: &mut World,
    pipeline: &mut PhysicsPipeline,
    hooks: &dyn PhysicsHooks,
    robot: &Robot,
    rot: Rotation,
    control: &mut HoldController,
    watch: &mut Watch,
    posed: &dyn Fn(&World) -> Vec<Vec3>,
) -> Option<String> {
    loop {
        let tcp = control.next_target();
        if let Some(b) = world.bodies.get_mut(sim.robot_body) {
            b.set_next_kinematic_position(robot.tip_pose(tcp, rot));
        }
        world.step(pipeline, hooks);
        if let Some(reason) = watch.record(world, pipeline) {
            return Some(reason);
        }
        if control.observe(watch.step, || posed(world)) {
            return None;
        }
    }
}
