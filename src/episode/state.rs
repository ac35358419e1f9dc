//! The current state of an episode and what the robot sees of it: the world after the pushes so
//! far (pushed leaves clipped), the organs' posed geometry, the finger's pose, the measured view
//! along d_k; its observation (the complete posed cloud, or an observation's views re-rendered
//! on the posed meshes) and the labels of the query recomputed on the posed geometry.

use crate::cloud::PointCloud;
use crate::cloud::sample::sample_organ;
use crate::dataset::{LoadedScene, Observation, ObservedScene};
use crate::observe::camera::{CameraSet, View};
use crate::observe::posed::observe_posed;
use crate::observe::run::ObserveSettings;
use crate::occlusion::{FruitLabels, SceneLabels};
use crate::plant::{OrganClass, OrganMesh};
use crate::sim::measure::{Render, organ_seed};
use crate::sim::physics::{SimScene, World};
use anyhow::{Context, Result};
use parry3d::math::{Pose, Vec3};

/// What the rankers see at each step.
// One per scene: the size of the `Views` variant does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
pub enum Observer {
    /// The complete cloud of the posed scene: organs that moved re-sampled on their posed meshes
    /// (the dataset's sampler and per-organ seed), the others as in `cloud.ply`. The finger is
    /// not in it (it hides nothing from a complete cloud).
    Complete,
    /// An observation's views and settings re-rendered on the posed meshes, the finger
    /// occluding but masked out of the cloud ([`crate::observe::posed::observe_posed`]).
    Views {
        /// The observation's name.
        name: String,
        /// Its views (from its `cameras.json`).
        views: Vec<View>,
        /// Its settings.
        settings: ObserveSettings,
    },
}

impl Observer {
    /// Label of the observer in the outputs: the observation's name, or `complete`.
    pub fn name(&self) -> &str {
        match self {
            Observer::Complete => crate::observe::run::COMPLETE_CLOUD,
            Observer::Views { name, .. } => name,
        }
    }
}

/// The state an episode is in before its next push.
#[derive(Clone)]
pub struct State {
    /// The world (the trial world after the pushes so far, pushed leaves clipped).
    pub world: World,
    /// Per organ: its posed mesh vertices where it moved from the settled world, else `None`.
    pub posed: Vec<Option<Vec<Vec3>>>,
    /// The finger's tip-link pose where the last push left it (`None` before the first push).
    pub robot_pose: Option<Pose>,
    /// The fruit's view along d_k in this state, measured with the labels' renderer.
    pub view: Render,
}

impl State {
    /// U of this state.
    pub fn union(&self) -> f64 {
        self.view.union()
    }
}

/// The complete cloud of the scene posed as `posed`: organs in `cloud`'s order, a moved organ's
/// points re-sampled on its posed mesh with the dataset's sampler and seed, the others copied.
pub fn posed_cloud(
    sim: &SimScene,
    loaded: &LoadedScene,
    posed: &[Option<Vec<Vec3>>],
    cfg: &crate::cloud::CloudConfig,
) -> PointCloud {
    let cloud = &loaded.cloud;
    let mut out = PointCloud::default();
    let mut done = vec![false; posed.len()];
    let push_organ = |out: &mut PointCloud, id: u32| {
        let Some(Some(vs)) = posed.get(id as usize) else { return false };
        let o = &sim.scene.organs[id as usize];
        let org = crate::plant::Organ {
            mesh: OrganMesh { vertices: vs.clone(), faces: o.mesh.faces.clone(), parts: o.mesh.parts.clone() },
            ..o.clone()
        };
        for (p, shoot) in sample_organ(&org, cfg, organ_seed(sim.scene.seed, id)) {
            out.points.push(p.to_array());
            out.instance.push(id);
            out.class.push(o.class.id());
            out.shoot.push(shoot as u8);
        }
        true
    };
    for (id, range) in cloud.instance_ranges() {
        if let Some(d) = done.get_mut(id as usize) {
            if *d {
                continue;
            }
            *d = true;
        }
        if push_organ(&mut out, id) {
            continue;
        }
        for i in range {
            out.points.push(cloud.points[i]);
            out.instance.push(cloud.instance[i]);
            out.class.push(cloud.class[i]);
            out.shoot.push(cloud.shoot[i]);
        }
    }
    // Moved organs without points in cloud.ply (none in a generated scene) get theirs last.
    for (id, d) in done.iter().enumerate() {
        if !d {
            push_organ(&mut out, id as u32);
        }
    }
    out
}

/// What the robot sees of a state: the complete posed cloud and, with an observation, the
/// observation re-rendered on the posed meshes.
pub struct Sight {
    /// The complete cloud of the posed scene.
    pub complete: PointCloud,
    /// The re-rendered observation (`None`: the rankers see `complete`).
    pub observed: Option<ObservedScene<'static>>,
}

impl Sight {
    /// What the rankers read.
    pub fn seen(&self) -> ObservedScene<'_> {
        match &self.observed {
            Some(o) => o.clone(),
            None => ObservedScene::complete(&self.complete),
        }
    }
}

/// What the rankers see of `state` through `observer`; `finger` is the robot's surface in its
/// tip-link frame.
pub fn observe(
    observer: &Observer,
    sim: &SimScene,
    loaded: &LoadedScene,
    cfg: &crate::cloud::CloudConfig,
    finger: &OrganMesh,
    state: &State,
) -> Result<Sight> {
    let any_moved = state.posed.iter().any(Option::is_some);
    let complete = if any_moved { posed_cloud(sim, loaded, &state.posed, cfg) } else { loaded.cloud.clone() };
    let observed = match observer {
        Observer::Complete => None,
        Observer::Views { name, views, settings } => {
            let occluder = state.robot_pose.map(|p| OrganMesh {
                vertices: finger.vertices.iter().map(|v| p.transform_point(*v)).collect(),
                faces: finger.faces.clone(),
                parts: finger.parts.clone(),
            });
            let obs = observe_posed(&sim.scene, &state.posed, occluder, &complete, views.clone(), settings)
                .with_context(|| format!("re-observing `{name}`"))?;
            let observation = Observation {
                dir: std::path::PathBuf::new(),
                cloud: obs.cloud,
                mapping: obs.mapping,
                cameras: CameraSet::new(&obs.views),
                settings: settings.clone(),
            };
            Some(ObservedScene::from_observation(name, observation))
        }
    };
    Ok(Sight { complete, observed })
}

/// The labels of the query (fruit `fruit`, direction `k`) recomputed on `view` (the measured
/// view of the current state): union, potential, exclusive and mass along d_k by the label
/// definitions (docs/design.md#label-definitions), the eps gate applied; the other directions
/// and the frame as labelled. Only the query's fruit is kept: the rankers rank that one query.
pub fn current_labels(
    labels: &SceneLabels,
    fruit: &FruitLabels,
    k: usize,
    sim: &SimScene,
    view: &Render,
) -> SceneLabels {
    use crate::occlusion::labels::{DirectionTally, PixelHit};
    let n = sim.scene.organs.len();
    let mut classes: Vec<OrganClass> = sim.scene.organs.iter().map(|o| o.class).collect();
    // The renderer's robot organ (id n) and anything past it: never a leaf.
    classes.resize(n + 1, OrganClass::Stem);
    let mut candidate_of = vec![u32::MAX; n + 1];
    for (c, l) in fruit.candidates.iter().enumerate() {
        if let Some(slot) = candidate_of.get_mut(l.leaf as usize) {
            *slot = c as u32;
        }
    }
    let mut tally = DirectionTally::new(fruit.candidates.len());
    let mut hits = Vec::new();
    for p in view.view.pixels.iter().flatten() {
        hits.clear();
        // The list is nearest-first already: its index is the depth order.
        hits.extend(
            p.iter().filter(|&&o| (o as usize) <= n).enumerate().map(|(i, &o)| PixelHit { dist: i as f32, organ: o }),
        );
        tally.add_pixel(&mut hits, &classes, &candidate_of);
    }
    let frac = |x: u32| {
        if tally.silhouette == 0 { 0.0 } else { ((x as f64 / tally.silhouette as f64) * 1e6).round() as f32 / 1e6 }
    };
    let gate = |x: f32| if x < labels.eps_pot { 0.0 } else { x };
    let mut f = fruit.clone();
    f.silhouette_px[k] = tally.silhouette;
    f.union[k] = frac(tally.union);
    f.union_all[k] = frac(tally.union_all).max(f.union[k]);
    for (c, l) in f.candidates.iter_mut().enumerate() {
        l.potential[k] = gate(frac(tally.potential[c]));
        l.exclusive[k] = frac(tally.exclusive[c]);
        l.mass[k] = gate(frac(tally.mass[c]));
    }
    let best = f
        .candidates
        .iter()
        .filter(|l| l.mass[k] > 0.0)
        .max_by(|a, b| a.mass[k].total_cmp(&b.mass[k]).then(b.leaf.cmp(&a.leaf)))
        .map(|l| l.leaf);
    f.dominant[k] = best;
    SceneLabels {
        variant: labels.variant,
        voxel_size: labels.voxel_size,
        eps_pot: labels.eps_pot,
        fruits: vec![f],
        push: labels.push.clone(),
    }
}

/// The initial state: the trial world, nothing moved, the settled view.
pub fn initial_state(world: World, view: Render, organs: usize) -> State {
    State { world, posed: vec![None; organs], robot_pose: None, view }
}
