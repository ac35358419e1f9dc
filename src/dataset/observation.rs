//! Reading an observation of a scene (`scenes/NNNNN/observed/NAME/`, written by `sgdor
//! observe`): its cloud, instance mapping, cameras and settings.

use crate::cloud::PointCloud;
use crate::cloud::ply::read_cloud;
use crate::observe::camera::{CAMERAS_FORMAT, CameraSet};
use crate::observe::run::{MAPPING_FORMAT, OBSERVATION_FORMAT, ObservationMapping, ObserveSettings, observation_dir};
use anyhow::{Context, Result, bail};
use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};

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
