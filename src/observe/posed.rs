//! Observing a scene whose organs have moved (a closed-loop episode's current state): the
//! organ meshes re-posed, an extra occluder (the robot's finger) rendered with them but masked
//! out of the observed cloud, as a robot that knows its own body drops its points.

use super::camera::View;
use super::run::{ObserveSettings, SceneObservation, observe_scene};
use crate::cloud::PointCloud;
use crate::plant::{Organ, OrganMesh, Scene};
use anyhow::{Result, bail};
use parry3d::math::Vec3;

/// `scene` with the organs of `posed` (per organ its current mesh vertices, `None` = as in
/// `scene`) moved there, and `occluder` (a mesh in world coordinates) appended as one more organ
/// (id = organ count, class stem) when given.
pub fn posed_scene(scene: &Scene, posed: &[Option<Vec<Vec3>>], occluder: Option<OrganMesh>) -> Result<Scene> {
    if posed.len() != scene.organs.len() {
        bail!("posed geometry has {} organs, the scene {}", posed.len(), scene.organs.len());
    }
    let mut out = scene.clone();
    for (o, p) in out.organs.iter_mut().zip(posed) {
        if let Some(vs) = p {
            if vs.len() != o.mesh.vertices.len() {
                bail!("organ {}: {} posed vertices for a mesh of {}", o.id, vs.len(), o.mesh.vertices.len());
            }
            o.mesh.vertices.clone_from(vs);
        }
    }
    if let Some(mesh) = occluder {
        let id = out.organs.len() as u32;
        out.organs.push(Organ::foreign(id, mesh));
    }
    Ok(out)
}

/// Observes `scene` posed as `posed` from `views` with `settings` ([`observe_scene`]), the
/// `occluder` (the finger, world coordinates) hiding what is behind it but contributing no
/// point: instances mapped to it are dropped from the cloud and the mapping, and so is its
/// coverage record. `cloud` is the complete cloud of the posed scene (coverage figures only).
/// Deterministic, as [`observe_scene`].
pub fn observe_posed(
    scene: &Scene,
    posed: &[Option<Vec<Vec3>>],
    occluder: Option<OrganMesh>,
    cloud: &PointCloud,
    views: Vec<View>,
    settings: &ObserveSettings,
) -> Result<SceneObservation> {
    let n = scene.organs.len() as u32;
    let scene = posed_scene(scene, posed, occluder)?;
    let settings = ObserveSettings { images: false, ..settings.clone() };
    let mut obs = observe_scene(&scene, cloud, views, &settings)?;
    let masked: Vec<u32> = obs.mapping.instances.iter().filter(|r| r.organ >= n).map(|r| r.instance).collect();
    if !masked.is_empty() {
        let keep: Vec<bool> = obs.cloud.instance.iter().map(|i| !masked.contains(i)).collect();
        let mut c = PointCloud::default();
        for (i, k) in keep.iter().enumerate() {
            if *k {
                c.points.push(obs.cloud.points[i]);
                c.instance.push(obs.cloud.instance[i]);
                c.class.push(obs.cloud.class[i]);
                c.shoot.push(obs.cloud.shoot[i]);
            }
        }
        obs.summary.points = c.len() as u64;
        obs.cloud = c;
        obs.mapping.instances.retain(|r| r.organ < n);
        obs.summary.instances = obs.mapping.instances.len() as u32;
    }
    obs.mapping.organs.retain(|c| c.organ < n);
    Ok(obs)
}
