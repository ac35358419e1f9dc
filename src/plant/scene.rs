//! A generated scene (one greenhouse strip) and the seeded generator that builds it.

use super::builders::{self, FruitShapeParams, LeafShapeParams};
use super::config::{PlantConfig, Span};
use super::layout::{Layout, sample, sample_count, sample_layout};
use super::organ::{BladeShape, FruitShape, Organ, OrganClass, OrganParams};
use super::placement::{Admission, Candidate, Placement};
use parry3d::math::Vec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Kind of an attachment edge.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AttachmentKind {
    /// A leaf on its stem.
    StemLeaf,
    /// A peduncle on its stem.
    StemPeduncle,
    /// A fruit on its peduncle.
    PeduncleFruit,
}

impl AttachmentKind {
    /// Relation-type id used by the network's edge-class head (0, 1, 2).
    pub fn id(self) -> u8 {
        self as u8
    }
}

/// A ground-truth attachment edge, parent → child.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Attachment {
    /// Parent organ id.
    pub parent: u32,
    /// Child organ id.
    pub child: u32,
    /// Relation type.
    pub kind: AttachmentKind,
}

/// Per-class placement counts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ClassCounts {
    /// Stems.
    pub stem: u32,
    /// Leaves.
    pub leaf: u32,
    /// Peduncles.
    pub peduncle: u32,
    /// Fruits.
    pub fruit: u32,
}

impl ClassCounts {
    fn bump(&mut self, class: OrganClass) {
        match class {
            OrganClass::Stem => self.stem += 1,
            OrganClass::Leaf => self.leaf += 1,
            OrganClass::Peduncle => self.peduncle += 1,
            OrganClass::Fruit => self.fruit += 1,
        }
    }
}

/// What the placement did: accepted organs, rejected attempts, dropped organs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PlacementStats {
    /// Organs in the scene, per class.
    pub accepted: ClassCounts,
    /// Placement attempts rejected by the collision check, per class.
    pub rejected_attempts: ClassCounts,
    /// Organs given up after `max_attempts` rejections, per class.
    pub dropped: ClassCounts,
}

/// One generated strip of pepper plants.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// The seed this scene was generated from.
    pub seed: u64,
    /// All organs; `organs[i].id == i`.
    pub organs: Vec<Organ>,
    /// Placement statistics.
    pub stats: PlacementStats,
}

impl Scene {
    /// Ground-truth attachment edges, derived from the organs' parents, in child-id order.
    pub fn attachments(&self) -> Vec<Attachment> {
        self.organs
            .iter()
            .filter_map(|o| {
                let parent = o.parent?;
                let kind = match o.class {
                    OrganClass::Leaf => AttachmentKind::StemLeaf,
                    OrganClass::Peduncle => AttachmentKind::StemPeduncle,
                    OrganClass::Fruit => AttachmentKind::PeduncleFruit,
                    OrganClass::Stem => return None,
                };
                Some(Attachment { parent, child: o.id, kind })
            })
            .collect()
    }

    /// Organs of one class.
    pub fn organs_of(&self, class: OrganClass) -> impl Iterator<Item = &Organ> {
        self.organs.iter().filter(move |o| o.class == class)
    }

    /// The stem an organ belongs to (itself for a stem; via the peduncle for a fruit).
    pub fn stem_of(&self, id: u32) -> Option<&Organ> {
        let mut o = self.organs.get(id as usize)?;
        while o.class != OrganClass::Stem {
            o = self.organs.get(o.parent? as usize)?;
        }
        Some(o)
    }
}

/// A stem as placed, with what later organs need to attach to it.
struct PlacedStem {
    id: u32,
    plant: u32,
    axis: Vec<Vec3>,
    radii: Vec<f32>,
    node_heights: Vec<f64>,
    height: f64,
}

struct Builder<'a> {
    cfg: &'a PlantConfig,
    rng: ChaCha8Rng,
    organs: Vec<Organ>,
    placement: Placement,
    stats: PlacementStats,
}

impl Builder<'_> {
    fn next_id(&self) -> u32 {
        self.organs.len() as u32
    }

    /// Tries `attempts` proposals from `propose`; accepts the first collision-free one.
    /// A proposal is a list of organs placed together (a peduncle with its fruit).
    fn place(
        &mut self,
        class: OrganClass,
        propose: &mut dyn FnMut(&mut ChaCha8Rng, u32) -> Vec<Organ>,
    ) -> Option<Vec<u32>> {
        for _ in 0..self.cfg.placement.max_attempts {
            let id = self.next_id();
            let group = propose(&mut self.rng, id);
            // Organ by organ: a group is rejected at its first organ that collides (the same
            // decision as testing them all), so the proxies after it are never built.
            let mut proxies = Vec::with_capacity(group.len());
            let mut degenerate = false;
            for o in &group {
                let c = Candidate { plant: o.plant, class: o.class, id: o.id, parent: o.parent, mesh: &o.mesh };
                match self.placement.admit(&c) {
                    Admission::Free(p) => proxies.push(*p),
                    Admission::Collides => break,
                    Admission::Degenerate => {
                        degenerate = true;
                        break;
                    }
                }
            }
            if degenerate {
                // A mesh without a proxy counts once, for the group's class.
                self.stats.rejected_attempts.bump(class);
                continue;
            }
            if proxies.len() < group.len() {
                for o in &group {
                    self.stats.rejected_attempts.bump(o.class);
                }
                continue;
            }
            let mut ids = Vec::new();
            for (o, proxy) in group.into_iter().zip(proxies) {
                let c = Candidate { plant: o.plant, class: o.class, id: o.id, parent: o.parent, mesh: &o.mesh };
                self.placement.insert(&c, proxy);
                self.stats.accepted.bump(o.class);
                ids.push(o.id);
                self.organs.push(o);
            }
            return Some(ids);
        }
        self.stats.dropped.bump(class);
        if class == OrganClass::Peduncle {
            self.stats.dropped.bump(OrganClass::Fruit);
        }
        None
    }
}

/// Proposes a stem at `base`. `lean`: for a trained stem, the azimuth (degrees) it leans toward;
/// its lean angle is drawn last, so an upright stem draws exactly what it always drew.
fn propose_stem(
    cfg: &PlantConfig,
    rng: &mut ChaCha8Rng,
    id: u32,
    plant: u32,
    base: Vec3,
    lean: Option<f64>,
) -> (Organ, PlacedStem) {
    let s = &cfg.stem;
    let height = sample(rng, s.height);
    let base_radius = sample(rng, s.base_radius);
    let tip_radius = sample(rng, s.tip_radius).min(base_radius);
    let curvature = sample(rng, s.curvature);
    let bow_azimuth = rng.random_range(0.0..std::f32::consts::TAU);
    let bow_waves = rng.random_range(0.5f32..1.5);
    // Horizontal offset of the axis per metre of height.
    let lean = match (lean, &s.training) {
        (Some(azimuth_deg), Some(t)) => {
            let jitter = if t.azimuth_jitter_deg > 0.0 {
                rng.random_range(-t.azimuth_jitter_deg..=t.azimuth_jitter_deg)
            } else {
                0.0
            };
            let az = (azimuth_deg + jitter).to_radians();
            let tilt = sample(rng, t.lean_deg).to_radians().tan();
            Vec3::new((az.cos() * tilt) as f32, (az.sin() * tilt) as f32, 0.0)
        }
        _ => Vec3::ZERO,
    };
    let g = builders::stem(
        base,
        height as f32,
        base_radius as f32,
        tip_radius as f32,
        curvature as f32,
        bow_azimuth,
        bow_waves,
        lean,
    );
    let mut node_heights = Vec::new();
    let mut h = sample(rng, s.first_node_height);
    while h < height - 0.04 {
        node_heights.push(h);
        h += sample(rng, s.internode);
    }
    let organ = Organ {
        id,
        class: OrganClass::Stem,
        plant,
        parent: None,
        socket: base,
        skeleton: g.axis.clone(),
        params: OrganParams::Stem { height, base_radius, tip_radius, curvature, node_heights: node_heights.clone() },
        mesh: g.mesh,
    };
    let placed = PlacedStem { id, plant, axis: g.axis, radii: g.radii, node_heights, height };
    (organ, placed)
}

fn propose_leaf(
    cfg: &PlantConfig,
    rng: &mut ChaCha8Rng,
    id: u32,
    stem: &PlacedStem,
    node_z: f64,
    azimuth: f64,
    stub: Option<Span>,
) -> Organ {
    let l = &cfg.leaf;
    let shape = if rng.random_bool(l.lanceolate_probability) { BladeShape::Lanceolate } else { BladeShape::Ovate };
    let blade_length = sample(rng, l.blade_length);
    let ratio = match shape {
        BladeShape::Ovate => sample(rng, l.ovate_width_ratio),
        BladeShape::Lanceolate => sample(rng, l.lanceolate_width_ratio),
    };
    let jitter =
        if l.azimuth_jitter_deg > 0.0 { rng.random_range(-l.azimuth_jitter_deg..=l.azimuth_jitter_deg) } else { 0.0 };
    let azimuth_deg = (azimuth + jitter).rem_euclid(360.0);
    let petiole_length = sample(rng, l.petiole_length);
    let petiole_radius = sample(rng, l.petiole_radius);
    let elevation_deg = sample(rng, l.elevation_deg);
    let midrib_curvature_deg = sample(rng, l.midrib_curvature_deg);
    let droop_deg = sample(rng, l.droop_deg);
    let twist_deg = sample(rng, l.twist_deg);
    let cupping = sample(rng, l.cupping);
    // A side-shoot leaf's petiole carries the pruned shoot's stub (drawn last: see propose_stem).
    let petiole_length = petiole_length + stub.map_or(0.0, |s| sample(rng, s));
    let (axis_point, radius) = builders::stem_point_at_height(&stem.axis, &stem.radii, node_z as f32);
    let az = (azimuth_deg as f32).to_radians();
    let out = Vec3::new(az.cos(), az.sin(), 0.0);
    // Attach just inside the stem surface so the petiole visibly grows out of it.
    let socket = axis_point + out * (0.8 * radius);
    let p = LeafShapeParams {
        shape,
        blade_length: blade_length as f32,
        blade_width: (blade_length * ratio) as f32,
        petiole_length: petiole_length as f32,
        petiole_radius: petiole_radius as f32,
        azimuth: az,
        elevation: (elevation_deg as f32).to_radians(),
        midrib_curvature: (midrib_curvature_deg as f32).to_radians(),
        droop: (droop_deg as f32).to_radians(),
        twist: (twist_deg as f32).to_radians(),
        cupping: cupping as f32,
    };
    let (mesh, skeleton) = builders::leaf(socket, &p);
    Organ {
        id,
        class: OrganClass::Leaf,
        plant: stem.plant,
        parent: Some(stem.id),
        socket,
        skeleton,
        params: OrganParams::Leaf {
            shape,
            blade_length,
            blade_width: blade_length * ratio,
            petiole_length,
            petiole_radius,
            azimuth_deg,
            elevation_deg,
            midrib_curvature_deg,
            droop_deg,
            twist_deg,
            cupping,
        },
        mesh,
    }
}

fn propose_fruit(
    cfg: &PlantConfig,
    rng: &mut ChaCha8Rng,
    id: u32,
    stem: &PlacedStem,
    node_z: f64,
    azimuth: f64,
) -> Vec<Organ> {
    let f = &cfg.fruit;
    let shape = if rng.random_bool(f.elongated_probability) { FruitShape::Elongated } else { FruitShape::Blocky };
    let (height, width) = match shape {
        FruitShape::Blocky => (sample(rng, f.height), sample(rng, f.width)),
        FruitShape::Elongated => (sample(rng, f.elongated_height), sample(rng, f.elongated_width)),
    };
    let lobes = sample_count(rng, f.lobes);
    let lobe_depth = sample(rng, f.lobe_depth);
    let lobe_phase = rng.random_range(0.0..std::f32::consts::TAU);
    let tilt_deg = sample(rng, f.tilt_deg);
    let tilt_azimuth = rng.random_range(0.0..std::f32::consts::TAU);
    let nominal_length = sample(rng, f.peduncle_length);
    let radius = sample(rng, f.peduncle_radius);
    let jitter = rng.random_range(-30.0..=30.0);
    let azimuth_deg = (azimuth + jitter).rem_euclid(360.0);
    let az = (azimuth_deg as f32).to_radians();
    let out = Vec3::new(az.cos(), az.sin(), 0.0);
    let (axis_point, stem_radius) = builders::stem_point_at_height(&stem.axis, &stem.radii, node_z as f32);
    let socket = axis_point + out * (0.8 * stem_radius);
    // The peduncle reaches out far enough that the hanging fruit clears its stem.
    let reach = (0.8 * nominal_length as f32).max(0.2 * stem_radius + 0.55 * width as f32 + 0.004);
    let (ped_mesh, ped_curve, length) = builders::peduncle(
        socket,
        out,
        reach,
        0.25 * nominal_length as f32,
        0.25 * nominal_length as f32,
        radius as f32,
    );
    let top = *ped_curve.last().unwrap_or(&socket);
    let t = (tilt_deg as f32).to_radians();
    let axis = (-Vec3::Z * t.cos() + Vec3::new(tilt_azimuth.cos(), tilt_azimuth.sin(), 0.0) * t.sin()).normalize();
    let fp = FruitShapeParams {
        shape,
        height: height as f32,
        width: width as f32,
        lobes,
        lobe_depth: lobe_depth as f32,
        lobe_phase,
    };
    let fruit_mesh = builders::fruit(top, axis, &fp);
    let peduncle = Organ {
        id,
        class: OrganClass::Peduncle,
        plant: stem.plant,
        parent: Some(stem.id),
        socket,
        skeleton: ped_curve,
        params: OrganParams::Peduncle { length: length as f64, radius, azimuth_deg },
        mesh: ped_mesh,
    };
    let fruit = Organ {
        id: id + 1,
        class: OrganClass::Fruit,
        plant: stem.plant,
        parent: Some(id),
        socket: top,
        skeleton: vec![top, top + axis * height as f32],
        params: OrganParams::Fruit { shape, height, width, lobes, lobe_depth, tilt_deg },
        mesh: fruit_mesh,
    };
    vec![peduncle, fruit]
}

/// Generates one scene. The result depends only on `cfg` and `seed` (one sequential RNG stream),
/// never on threads or on other scenes.
pub fn generate_scene(cfg: &PlantConfig, seed: u64) -> Scene {
    generate_scene_with_layout(cfg, seed).0
}

/// [`generate_scene`] and the scene's layout (rows, plant bases, footprint).
pub fn generate_scene_with_layout(cfg: &PlantConfig, seed: u64) -> (Scene, Layout) {
    let mut b = Builder {
        cfg,
        rng: ChaCha8Rng::seed_from_u64(seed),
        organs: Vec::new(),
        placement: Placement::default(),
        stats: PlacementStats::default(),
    };
    let layout = sample_layout(&cfg.row, &mut b.rng);

    // Stems first, so every later organ is checked against all of them. The stems of one plant
    // share its `plant` index (they may touch: they grow from one base); plants whose every stem
    // was dropped get none.
    let mut stems = Vec::new();
    let mut plants = 0u32;
    for (p, base) in layout.plants.iter().enumerate() {
        let leans: Vec<Option<f64>> = match &cfg.stem.training {
            None => vec![None],
            Some(t) => {
                let n = sample_count(&mut b.rng, t.stems_per_plant);
                let centre = if p % 2 == 0 { 0.0 } else { 180.0 };
                let (first, step) =
                    if n > 1 { (centre - 0.5 * t.fan_deg, t.fan_deg / (n - 1) as f64) } else { (centre, 0.0) };
                (0..n).map(|k| Some(first + step * k as f64)).collect()
            }
        };
        let base = base.position;
        let mut placed_any = false;
        for lean in leans {
            let plant = plants;
            let mut placed = None;
            let ok = b.place(OrganClass::Stem, &mut |rng, id| {
                let (organ, p) = propose_stem(cfg, rng, id, plant, base, lean);
                placed = Some(p);
                vec![organ]
            });
            if ok.is_some()
                && let Some(p) = placed
            {
                stems.push(p);
                placed_any = true;
            }
        }
        if placed_any {
            plants += 1;
        }
    }

    for stem in &stems {
        let mut azimuth: f64 = b.rng.random_range(0.0..360.0);
        let mut fruits = 0;
        for &z in &stem.node_heights {
            azimuth = (azimuth + sample(&mut b.rng, cfg.stem.divergence_deg)).rem_euclid(360.0);
            let n_leaves = sample_count(&mut b.rng, cfg.leaf.per_node);
            for k in 0..n_leaves {
                let leaf_az = azimuth + 180.0 * k as f64;
                b.place(OrganClass::Leaf, &mut |rng, id| vec![propose_leaf(cfg, rng, id, stem, z, leaf_az, None)]);
            }
            if let Some(side) = &cfg.leaf.side_shoot {
                let n_side = sample_count(&mut b.rng, side.leaves);
                let turn = if b.rng.random_bool(0.5) { 1.0 } else { -1.0 };
                for j in 0..n_side {
                    let sign = if j % 2 == 0 { turn } else { -turn };
                    let leaf_az = azimuth + sign * sample(&mut b.rng, side.azimuth_offset_deg);
                    let stub = Some(side.stub_length);
                    b.place(OrganClass::Leaf, &mut |rng, id| vec![propose_leaf(cfg, rng, id, stem, z, leaf_az, stub)]);
                }
            }
            let frac = z / stem.height;
            if fruits < cfg.fruit.max_per_stem
                && cfg.fruit.zone.contains(frac)
                && b.rng.random_bool(cfg.fruit.probability_per_node)
            {
                let fruit_az = azimuth + 90.0;
                if b.place(OrganClass::Peduncle, &mut |rng, id| propose_fruit(cfg, rng, id, stem, z, fruit_az))
                    .is_some()
                {
                    fruits += 1;
                }
            }
        }
    }
    (Scene { seed, organs: b.organs, stats: b.stats }, layout)
}
