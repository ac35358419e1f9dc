//! Local physics: a trial world in which only what the trial's pushes can touch is simulated
//! (docs/design.md#local-physics).
//!
//! The settled world is asleep, and a push wakes what the finger touches. Rapier then wakes the
//! whole island of the touched body ([`settled_islands`]: bodies linked by joints and touching
//! contacts), and in a dense canopy leaves touch leaves across plants, so one push would step
//! most of the row. When the trial reaches such a large island, [`freeze_out_of_reach`] freezes
//! every body out of reach of the trial at its settled pose (the pose a sleeping body keeps until
//! it is woken): the body is disabled, and its colliders stay where they are on a fixed anchor,
//! so the island the finger wakes ends where the reach ends. Bodies are frozen, not
//! removed: every handle of [`SimScene::parts`] stays valid in the trial world, and a frozen
//! collider still supports what rests on it, as the sleeping body did. A trial that reaches no island of
//! [`LocalPhysics::min_island`] parts or more (the default canopy's islands are smaller) freezes
//! nothing and is the whole-scene trial, bit for bit: freezing costs more than a small island's
//! steps save (measured: `sgdor bench push --whole-scene`).
//!
//! **Reach** of one push: the box around the pushed leaf's settled geometry and every pose of the
//! robot's colliders along the plan's waypoints (start → end of approach → end of sweep, sampled
//! finely enough that consecutive collider boxes overlap), grown by [`LocalPhysics::margin`] on
//! every side. An organ is in reach when the box of its settled colliders meets the reach of any
//! push of the trial; its whole chain (every segment, a fruit with its peduncle) is then
//! simulated. Stems are fixed bodies anyway.
//!
//! The reach is a heuristic, not a bound: a leaf swinging far after the finger lets go can touch
//! an organ outside it. `tests/local_physics.rs` checks it against the whole scene
//! (trial results equal to those of the whole-scene world on test scenes) and `sgdor bench push
//! --whole-scene` reports the difference on any scenes.

use super::physics::{SimScene, World};
use super::push::PushPlan;
use parry3d::bounding_volume::{Aabb, BoundingVolume};
use parry3d::math::Pose;
use rapier3d::prelude::{ColliderHandle, RigidBodyBuilder, RigidBodyHandle, RigidBodyType};
use std::collections::{HashMap, HashSet};

/// Default [`LocalPhysics::margin`], metres.
pub const DEFAULT_MARGIN: f32 = 0.10;
/// Default [`LocalPhysics::min_island`]: above the largest settled island of the default
/// canopy's scenes measured (33 parts), so default scenes run whole-scene trials.
pub const DEFAULT_MIN_ISLAND: usize = 64;

/// Whether trial worlds are local, how far beyond the finger path and the pushed leaf, and
/// which islands are cut.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalPhysics {
    /// Simulate only what is in reach (`false`: the whole settled world, the reference).
    pub enabled: bool,
    /// Growth of each push's reach box on every side, metres.
    pub margin: f32,
    /// Only islands of at least this many parts are cut to the reach; smaller ones wake whole,
    /// as in the whole scene (freezing a body costs more than a small island's few steps save).
    pub min_island: usize,
}

/// Off by default: on greenhouse scenes a cut island's trials are not the whole-scene trials
/// (1 gain in 20 differed by 4.8e-3 on seed 7; 4.5× faster on the idle machine), so the whole
/// scene stays the reference until local physics is shown equal
/// (docs/design.md#local-physics). [`Self::on`] turns it on with the default reach.
impl Default for LocalPhysics {
    fn default() -> Self {
        Self { enabled: false, margin: DEFAULT_MARGIN, min_island: DEFAULT_MIN_ISLAND }
    }
}

impl LocalPhysics {
    /// Local trial worlds with the default reach margin and island size.
    pub fn on() -> Self {
        Self { enabled: true, ..Self::default() }
    }

    /// The whole settled world in every trial (no freezing).
    pub fn whole_scene() -> Self {
        Self { enabled: false, ..Self::default() }
    }
}

/// The reach box of one push (see the module docs).
pub fn push_reach(sim: &SimScene, leaf: u32, plan: &PushPlan, margin: f32) -> Aabb {
    let mut reach = sim.organ_bounds.get(leaf as usize).copied().flatten().unwrap_or_else(Aabb::new_invalid);
    for (a, b) in plan.waypoints.iter().zip(plan.waypoints.iter().skip(1)) {
        // Samples every half collider width along the leg, so the boxes cover the swept volume.
        let steps = ((*b - *a).length() / (0.5 * sim.robot_extent.max(1e-3))).ceil().max(1.0) as usize;
        for i in 0..=steps {
            let tcp = a.lerp(*b, i as f32 / steps as f32);
            let body = Pose::from_parts(tcp - plan.rotation * sim.robot_tcp, plan.rotation);
            for &c in &sim.robot_colliders {
                if let Some(col) = sim.world.colliders.get(c) {
                    let pose = body * col.position_wrt_parent().copied().unwrap_or(Pose::IDENTITY);
                    reach.merge(&col.shape().compute_aabb(&pose));
                }
            }
        }
    }
    reach.loosened(margin)
}

/// Organs in reach of any of `pushes` (per organ, in organ order).
pub fn organs_in_reach(sim: &SimScene, pushes: &[(u32, &PushPlan)], margin: f32) -> Vec<bool> {
    let reach: Vec<Aabb> = pushes.iter().map(|(leaf, plan)| push_reach(sim, *leaf, plan, margin)).collect();
    let mut local: Vec<bool> =
        sim.organ_bounds.iter().map(|b| b.as_ref().is_some_and(|b| reach.iter().any(|r| r.intersects(b)))).collect();
    for (leaf, _) in pushes {
        if let Some(l) = local.get_mut(*leaf as usize) {
            *l = true;
        }
    }
    local
}

/// Per part of `sim`: the settled island it belongs to (parts of one body share it), as Rapier
/// wakes them: dynamic bodies linked by a joint or by a touching contact pair in the settled
/// world. A sleeping body wakes with its island, so an island the trial touches is woken whole;
/// islands it does not touch stay asleep, exactly at their settled poses.
pub fn settled_islands(sim: &SimScene) -> Vec<usize> {
    let index: HashMap<RigidBodyHandle, usize> = sim.parts.iter().enumerate().rev().map(|(i, p)| (p.body, i)).collect();
    let mut root: Vec<usize> = (0..sim.parts.len()).collect();
    fn find(root: &mut [usize], mut i: usize) -> usize {
        while root[i] != i {
            root[i] = root[root[i]];
            i = root[i];
        }
        i
    }
    let dynamic = |h: RigidBodyHandle| sim.world.bodies.get(h).is_some_and(|b| b.is_dynamic());
    let mut link = |a: RigidBodyHandle, b: RigidBodyHandle| {
        if let (Some(&i), Some(&j)) = (index.get(&a), index.get(&b))
            && dynamic(a)
            && dynamic(b)
        {
            let (ri, rj) = (find(&mut root, i), find(&mut root, j));
            root[ri.max(rj)] = ri.min(rj);
        }
    };
    for (_, j) in sim.world.joints.iter() {
        link(j.body1(), j.body2());
    }
    for pair in sim.world.narrow.contact_pairs() {
        if !pair.has_any_active_contact() {
            continue;
        }
        let body = |c| sim.world.colliders.get(c).and_then(|c| c.parent());
        if let (Some(a), Some(b)) = (body(pair.collider1), body(pair.collider2)) {
            link(a, b);
        }
    }
    (0..sim.parts.len()).map(|i| find(&mut root, index[&sim.parts[i].body])).collect()
}

/// Freezes, in `world` (a clone of the settled world), every dynamic organ body out of reach
/// of `pushes` (fixed and disabled, its colliders on one fixed anchor at their settled world
/// poses), when a body in reach belongs to a settled island of at least
/// [`LocalPhysics::min_island`] parts: that island would wake whole when the trial touches it,
/// and this cuts it to the reach. Every body out of reach is frozen, not only that island's: a
/// body turned fixed wakes the sleeping bodies it touches, so freezing a cut island's bodies
/// alone wakes the neighbouring islands whole (measured: no faster than the whole scene). When
/// every island in reach is smaller, nothing is frozen and the trial is the whole-scene trial.
/// A body shared by several organs (a fruit riding on its peduncle) is in reach when any of them
/// is. Returns how many bodies were frozen.
pub fn freeze_out_of_reach(
    sim: &SimScene,
    world: &mut World,
    pushes: &[(u32, &PushPlan)],
    opts: &LocalPhysics,
) -> usize {
    let local = organs_in_reach(sim, pushes, opts.margin);
    let mut size: HashMap<usize, usize> = HashMap::new();
    for &i in &sim.body_island {
        *size.entry(i).or_default() += 1;
    }
    let mut in_reach: HashSet<RigidBodyHandle> = HashSet::new();
    let mut cut = false;
    for (organ, parts) in sim.organ_parts.iter().enumerate() {
        if local[organ] {
            for &p in parts {
                in_reach.insert(sim.parts[p].body);
                cut |= sim.world.bodies.get(sim.parts[p].body).is_some_and(|b| b.is_dynamic())
                    && size[&sim.body_island[p]] >= opts.min_island;
            }
        }
    }
    if !cut {
        return 0;
    }
    // The frozen colliders move onto one fixed anchor and their bodies are disabled. A body only
    // turned fixed stays in its sleeping chunk, and Rapier wakes the chunk whole into the awake
    // set: ~1,250 fixed bodies of a greenhouse row were then stepped with the ~150 the push moves,
    // and with every body of the set counted active the narrow phase scanned all ~9,000 pairs each
    // step. A disabled body leaves the islands; its colliders, on the anchor at the same world
    // poses, still carry what rests on them, and pairs between two of them (one body now) drop.
    let anchor = world.bodies.insert(RigidBodyBuilder::fixed().build());
    let mut frozen = 0;
    for part in &sim.parts {
        if in_reach.contains(&part.body) {
            continue;
        }
        let Some(b) = world.bodies.get_mut(part.body) else { continue };
        if !b.is_dynamic() {
            continue;
        }
        b.set_body_type(RigidBodyType::Fixed, false);
        b.set_enabled(false);
        let colliders: Vec<ColliderHandle> = b.colliders().to_vec();
        for c in colliders {
            if let Some(col) = world.colliders.get_mut(c) {
                let pose = *col.position();
                col.set_position_wrt_parent(pose);
            }
            world.colliders.set_parent(c, Some(anchor), &mut world.bodies);
        }
        frozen += 1;
    }
    frozen
}
