//! Reading an observation of a scene (`scenes/NNNNN/observed/NAME/`, written by `sgdor
//! observe`): its cloud, instance mapping, cameras and settings.

use crate::cloud::PointCloud;
use crate::cloud::ply::read_cloud;
use crate::error::{Setting, SettingError};
use crate::observe::camera::{CAMERAS_FORMAT, CameraSet};
use crate::observe::run::{
    MAPPING_FORMAT, OBSERVATION_FORMAT, ObservationMapping, ObserveSettings, check_name, observation_dir,
};
use anyhow::{Context, Result, bail};
use serde::de::DeserializeOwned;
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// An observation as chosen on the command line or in a scenario: `None` (the complete clouds)
/// for no name or [`COMPLETE_CLOUD`](crate::dataset::COMPLETE_CLOUD), else the name.
pub fn observation_choice(name: Option<String>) -> Option<String> {
    name.filter(|n| n != crate::observe::run::COMPLETE_CLOUD)
}

/// One scene's observation as read from disk.
#[derive(Clone, Debug)]
pub struct Observation {
    /// Folder it was read from.
    pub dir: PathBuf,
    /// The observed cloud (instances are observed instances; see `mapping`).
    pub cloud: PointCloud,
    /// Observed instance → ground-truth organ, and per-organ coverage (for scoring only).
    pub mapping: ObservationMapping,
    /// The views.
    pub cameras: CameraSet,
    /// What produced it.
    pub settings: ObserveSettings,
}

fn read_json<T: DeserializeOwned>(path: &Path) -> Result<T> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
    serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

/// Reads observation `name` of the scene folder `scene_dir`; an error when it is missing or
/// incomplete (no `done.json`), or when its files disagree.
pub fn load_observation(scene_dir: &Path, name: &str) -> Result<Observation> {
    let dir = observation_dir(scene_dir, name);
    if !dir.join("done.json").is_file() {
        bail!("{}: no complete observation `{name}` (run `sgdor observe DIR --name {name} ...`)", dir.display());
    }
    let settings: ObserveSettings = read_json(&dir.join("settings.json"))?;
    if settings.format != OBSERVATION_FORMAT {
        bail!(
            "{}: field `format`: expected \"{OBSERVATION_FORMAT}\", found \"{}\"",
            dir.join("settings.json").display(),
            settings.format
        );
    }
    let cameras: CameraSet = read_json(&dir.join("cameras.json"))?;
    if cameras.format != CAMERAS_FORMAT {
        bail!(
            "{}: field `format`: expected \"{CAMERAS_FORMAT}\", found \"{}\"",
            dir.join("cameras.json").display(),
            cameras.format
        );
    }
    let mapping: ObservationMapping = read_json(&dir.join("mapping.json"))?;
    if mapping.format != MAPPING_FORMAT {
        bail!(
            "{}: field `format`: expected \"{MAPPING_FORMAT}\", found \"{}\"",
            dir.join("mapping.json").display(),
            mapping.format
        );
    }
    let cloud_path = dir.join("cloud.ply");
    let cloud = read_cloud(&cloud_path)?.cloud;
    if let Some(i) =
        cloud.instance.iter().position(|i| mapping.instances.binary_search_by_key(i, |r| r.instance).is_err())
    {
        bail!(
            "{}: point {i} names instance {}, which mapping.json does not list",
            cloud_path.display(),
            cloud.instance[i]
        );
    }
    Ok(Observation { dir, cloud, mapping, cameras, settings })
}

/// What the rankers and the network see of one scene: the complete `cloud.ply` (the default) or
/// an observation's cloud, with, for scoring only, each instance's ground-truth organ.
///
/// On the complete cloud an instance is its organ. On an observation an organ may have no
/// instance (unseen, dropped, or merged into another leaf's instance) or several (a noisy split);
/// an instance maps to the organ holding most of its points (`mapping.json`).
#[derive(Clone, Debug)]
pub struct ObservedScene<'a> {
    /// The observation's name; `None` for the complete cloud.
    pub observation: Option<String>,
    /// The cloud consumers read.
    pub cloud: Cow<'a, PointCloud>,
    /// Instance → (ground-truth organ, points).
    organ_of: BTreeMap<u32, (u32, u32)>,
    /// Ground-truth organ → its instances, ascending.
    instances_of: BTreeMap<u32, Vec<u32>>,
}

impl<'a> ObservedScene<'a> {
    /// The complete cloud: every instance is its own organ.
    pub fn complete(cloud: &'a PointCloud) -> Self {
        let mut counts: BTreeMap<u32, u32> = BTreeMap::new();
        for &i in &cloud.instance {
            *counts.entry(i).or_default() += 1;
        }
        let organ_of = counts.iter().map(|(&i, &n)| (i, (i, n))).collect();
        let instances_of = counts.keys().map(|&i| (i, vec![i])).collect();
        Self { observation: None, cloud: Cow::Borrowed(cloud), organ_of, instances_of }
    }

    /// An observation read from disk, named `name`.
    pub fn from_observation(name: &str, obs: Observation) -> Self {
        let mut organ_of = BTreeMap::new();
        let mut instances_of: BTreeMap<u32, Vec<u32>> = BTreeMap::new();
        for r in &obs.mapping.instances {
            organ_of.insert(r.instance, (r.organ, r.points));
            instances_of.entry(r.organ).or_default().push(r.instance);
        }
        for v in instances_of.values_mut() {
            v.sort_unstable();
        }
        Self { observation: Some(name.to_string()), cloud: Cow::Owned(obs.cloud), organ_of, instances_of }
    }

    /// The complete cloud of `complete` when `observation` is `None`, else that observation of the
    /// scene folder `scene_dir` (an error naming the scene folder and the observation when it is
    /// missing or incomplete).
    pub fn load(scene_dir: &Path, complete: &'a PointCloud, observation: Option<&str>) -> Result<Self> {
        match observation {
            None => Ok(Self::complete(complete)),
            Some(name) => Ok(Self::from_observation(name, load_observation(scene_dir, name)?)),
        }
    }

    /// The ground-truth organ of `instance` (for scoring only).
    pub fn organ_of(&self, instance: u32) -> Option<u32> {
        self.organ_of.get(&instance).map(|x| x.0)
    }

    /// The instances mapped to ground-truth `organ`, ascending (empty: the organ is unobserved).
    pub fn instances_of(&self, organ: u32) -> &[u32] {
        self.instances_of.get(&organ).map(Vec::as_slice).unwrap_or(&[])
    }

    /// The instance that stands for a ground-truth organ when one must be chosen (a queried
    /// fruit): the largest of its instances, ties to the lower id; `None` when unobserved.
    pub fn main_instance(&self, organ: u32) -> Option<u32> {
        let points = |i: &u32| self.organ_of.get(i).map(|x| x.1).unwrap_or(0);
        self.instances_of(organ).iter().copied().max_by(|a, b| points(a).cmp(&points(b)).then(b.cmp(a)))
    }

    /// Ground-truth attachments `(parent, child)` (organ ids) as the pairs of instances they join:
    /// every instance of the parent with every instance of the child.
    pub fn attachment_pairs(&self, parent: u32, child: u32) -> impl Iterator<Item = (u32, u32)> + '_ {
        let children = self.instances_of(child);
        self.instances_of(parent).iter().flat_map(move |&p| children.iter().map(move |&c| (p, c)))
    }
}

/// Checks that the scene folder `scene_dir` has a complete observation `name` (a valid name and
/// its `done.json`): a [`SettingError`] of [`Setting::Observation`] naming the folder and the
/// observation otherwise.
pub fn check_observation(scene_dir: &Path, name: &str) -> Result<(), SettingError> {
    check_name(name).map_err(|e| {
        let problem = e.downcast_ref::<SettingError>().map(|s| s.problem.clone()).unwrap_or_else(|| format!("{e:#}"));
        SettingError::new(Setting::Observation, problem)
    })?;
    if !observation_dir(scene_dir, name).join("done.json").is_file() {
        return Err(SettingError::new(
            Setting::Observation,
            format!(
                "{}: no complete observation `{name}` (run `sgdor observe DATASET --name {name} ...` first)",
                scene_dir.display()
            ),
        ));
    }
    Ok(())
}

/// [`check_observation`] for the scenes `scenes` of a dataset, before any work: the error names
/// the first scene folder without it.
pub fn check_observations(dataset: &Path, scenes: &[u32], name: &str) -> Result<(), SettingError> {
    scenes
        .iter()
        .try_for_each(|&i| check_observation(&dataset.join("scenes").join(crate::dataset::scene_dir_name(i)), name))
}
