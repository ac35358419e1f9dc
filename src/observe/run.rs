//! One scene's observation ([`observe_scene`]) and `sgdor observe` over a dataset
//! ([`observe_dataset`]).
//!
//! Files, under `DIR/scenes/NNNNN/observed/NAME/`:
//! * `settings.json`: everything the observation depends on ([`ObserveSettings`]);
//! * `cameras.json`: every view's sensor and pose ([`CameraSet`]);
//! * `cloud.ply`: the observed cloud, the schema of `cloud.ply` (x y z float32, instance uint32,
//!   class uint8, shoot uint8), points grouped by instance in ascending id, in voxel-key order;
//! * `mapping.json`: observed instance → ground-truth organ, and per organ its complete-cloud
//!   points, how many of them a measured pixel saw, and its points in the observed cloud
//!   ([`ObservationMapping`]; for scoring only);
//! * `images/VVVV_depth.png`, `images/VVVV_instance.png` with `--images`;
//! * `done.json`: the completion marker with the scene's totals, written last.
//!
//! Every file is written atomically; a scene whose `done.json` exists and whose `settings.json`
//! equals this run's is complete and skipped, so an interrupted run resumes. An existing
//! complete observation with other settings is an error (before anything is written).

use super::camera::{CameraPreset, CameraSet, View};
use super::fuse::{OrganVoxel, VoxelSum, VoxelSums, view_points};
use super::images::{depth_png, instance_png};
use super::noise::{NoiseConfig, measure};
use super::render::{RenderScene, render};
use super::segment::{InstanceRecord, NoisyRates, Segmentation, segment};
use super::views::ViewSet;
use crate::cloud::PointCloud;
use crate::cloud::ply::cloud_to_ply_bytes;
use crate::cloud::sample::{voxel_key, voxel_point};
use crate::dataset::config::toml_error_line;
use crate::dataset::load_scene;
use crate::dataset::manifest::read_manifest;
use crate::dataset::scene_file::{read_labels, scene_dir_name};
use crate::error::{Setting, SettingError};
use crate::occlusion::{LabelVariant, SceneLabels};
use crate::plant::{OrganClass, Scene};
use crate::util::write_atomic;
use crate::util::{FastMap as HashMap, FastSet as HashSet};
use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use parry3d::math::Vec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Format tag of `settings.json`.
pub const OBSERVATION_FORMAT: &str = "sgdor-observation/1";
/// Format tag of `mapping.json`.
pub const MAPPING_FORMAT: &str = "sgdor-observation-mapping/1";
/// Format tag of `done.json`.
pub const SUMMARY_FORMAT: &str = "sgdor-observation-done/1";

/// Everything an observation depends on, as `settings.json` records it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObserveSettings {
    /// Format tag, [`OBSERVATION_FORMAT`].
    pub format: String,
    /// Default camera of the views.
    pub camera: CameraPreset,
    /// The view set.
    pub views: ViewSet,
    /// Depth measurement.
    pub noise: NoiseConfig,
    /// Instance segmentation.
    pub segmentation: Segmentation,
    /// Voxel size of the observed cloud (the dataset's cloud voxel size), metres.
    pub voxel_size: f64,
    /// Whether the per-view PNGs were written.
    pub images: bool,
}

/// The optional `--config` TOML: `[noise]` and `[segmentation]` (the noisy rates).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObserveConfig {
    /// Depth measurement.
    pub noise: NoiseConfig,
    /// Rates of `--segmentation noisy`.
    pub segmentation: NoisyRates,
}

impl ObserveConfig {
    /// Parses and validates the config text; `name` appears in errors.
    pub fn parse(text: &str, name: &str) -> Result<Self> {
        let c: Self = toml::from_str(text).map_err(|e| anyhow::anyhow!(toml_error_line(name, text, &e)))?;
        c.noise.validate(name)?;
        c.segmentation.validate(name)?;
        Ok(c)
    }
}

/// Per organ: how much of it the observation holds.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OrganCoverage {
    /// Organ id.
    pub organ: u32,
    /// Class id.
    pub class: u8,
    /// Its points in the complete `cloud.ply`.
    pub cloud_points: u32,
    /// How many of those voxels hold the noise-free hit of a measured pixel on this organ.
    pub seen_points: u32,
    /// Its voxels in the observed cloud (after segmentation drops).
    pub observed_points: u32,
}

/// Contents of `mapping.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObservationMapping {
    /// Format tag, [`MAPPING_FORMAT`].
    pub format: String,
    /// `gt` or `noisy`.
    pub segmentation: String,
    /// Observed instances, ascending id.
    pub instances: Vec<InstanceRecord>,
    /// Every organ of the scene, ascending id.
    pub organs: Vec<OrganCoverage>,
}

/// Contents of `done.json`: one scene's totals.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObservationSummary {
    /// Format tag, [`SUMMARY_FORMAT`].
    pub format: String,
    /// Views rendered.
    pub views: u32,
    /// Pixels with a measured depth, over all views.
    pub measured_pixels: u64,
    /// Points of the observed cloud.
    pub points: u64,
    /// Observed instances.
    pub instances: u32,
    /// Complete-cloud points per class (stem, leaf, peduncle, fruit).
    pub class_cloud_points: [u64; 4],
    /// Of those, the points a measured pixel saw, per class.
    pub class_seen_points: [u64; 4],
}

impl ObservationSummary {
    fn add(&mut self, o: &ObservationSummary) {
        self.views += o.views;
        self.measured_pixels += o.measured_pixels;
        self.points += o.points;
        self.instances += o.instances;
        for c in 0..4 {
            self.class_cloud_points[c] += o.class_cloud_points[c];
            self.class_seen_points[c] += o.class_seen_points[c];
        }
    }

    /// Observed fraction of class `c`'s complete-cloud points (NaN without points).
    pub fn seen_fraction(&self, c: usize) -> f64 {
        self.class_seen_points[c] as f64 / self.class_cloud_points[c] as f64
    }
}

/// What one view gives: its points and, when asked, its (depth, instance) PNGs.
type ViewOutput = (super::fuse::ViewPoints, Option<(Vec<u8>, Vec<u8>)>);

/// One scene's observation.
#[derive(Clone, Debug)]
pub struct SceneObservation {
    /// The views.
    pub views: Vec<View>,
    /// The observed cloud.
    pub cloud: PointCloud,
    /// Instance mapping and coverage.
    pub mapping: ObservationMapping,
    /// Totals.
    pub summary: ObservationSummary,
    /// Per view (depth PNG, instance PNG) when the settings ask for images.
    pub images: Vec<(Vec<u8>, Vec<u8>)>,
}

/// Observes `scene` (its complete `cloud` gives the coverage figures) from `views`.
/// Deterministic: the same bytes whatever the thread count.
pub fn observe_scene(
    scene: &Scene,
    cloud: &PointCloud,
    views: Vec<View>,
    settings: &ObserveSettings,
) -> Result<SceneObservation> {
    let rs = RenderScene::new(scene)?;
    let s = settings.voxel_size as f32;
    let mut sums = VoxelSums::default();
    let mut seen: HashSet<OrganVoxel> = HashSet::default();
    let mut summary =
        ObservationSummary { format: SUMMARY_FORMAT.to_string(), views: views.len() as u32, ..Default::default() };
    let mut images = Vec::new();
    // Views run in parallel a chunk at a time and merge in view order: memory stays bounded
    // and the sums do not depend on the thread count or the chunk size.
    let chunk = 2 * rayon::current_num_threads().max(2);
    for (c, part) in views.chunks(chunk).enumerate() {
        let per_view: Vec<Result<ViewOutput>> = part
            .par_iter()
            .enumerate()
            .map(|(j, v)| {
                let i = c * chunk + j;
                let r = render(&rs, v);
                let m = measure(&r, &rs, v, &settings.noise, scene.seed, i as u64);
                let vp = view_points(v, &r, &m, &rs, s);
                let img =
                    if settings.images { Some((depth_png(r.width, r.height, &m)?, instance_png(&r)?)) } else { None };
                Ok((vp, img))
            })
            .collect();
        for r in per_view {
            let (vp, img) = r?;
            sums.merge(&vp.sums);
            seen.extend(vp.seen);
            summary.measured_pixels += vp.measured;
            images.extend(img);
        }
    }
    let entries = sums.sorted();
    let keys: Vec<OrganVoxel> = entries.iter().map(|e| e.0).collect();
    let classes: Vec<OrganClass> = scene.organs.iter().map(|o| o.class).collect();
    let seg = segment(&keys, &classes, &settings.segmentation, scene.seed);

    // Points per (instance, voxel), merging organs a noisy segmentation joined.
    let mut tagged: Vec<(u32, [i32; 3], VoxelSum)> =
        entries.iter().zip(&seg.instance_of).filter_map(|(e, i)| i.map(|i| (i, e.0.1, e.1))).collect();
    tagged.sort_by_key(|t| (t.0, t.1));
    let class_of: HashMap<u32, u8> = seg.instances.iter().map(|r| (r.instance, r.class)).collect();
    let mut out = PointCloud::default();
    let mut i = 0;
    while i < tagged.len() {
        let (inst, key, mut sum) = tagged[i];
        let mut j = i + 1;
        while j < tagged.len() && tagged[j].0 == inst && tagged[j].1 == key {
            sum.merge(&tagged[j].2);
            j += 1;
        }
        out.points.push(voxel_point(key, sum.mean(), s).to_array());
        out.instance.push(inst);
        out.class.push(class_of.get(&inst).copied().unwrap_or(0));
        out.shoot.push((sum.petiole * 2 > sum.count) as u8);
        i = j;
    }

    // Coverage of the complete cloud per organ.
    let mut organs: Vec<OrganCoverage> = scene
        .organs
        .iter()
        .map(|o| OrganCoverage {
            organ: o.id,
            class: o.class.id(),
            cloud_points: 0,
            seen_points: 0,
            observed_points: 0,
        })
        .collect();
    for (p, &inst) in cloud.points.iter().zip(&cloud.instance) {
        if let Some(c) = organs.get_mut(inst as usize) {
            c.cloud_points += 1;
            c.seen_points += seen.contains(&(inst, voxel_key(Vec3::from_array(*p), s))) as u32;
        }
    }
    for (k, i) in keys.iter().zip(&seg.instance_of) {
        if i.is_some()
            && let Some(c) = organs.get_mut(k.0 as usize)
        {
            c.observed_points += 1;
        }
    }
    for c in &organs {
        let k = (c.class as usize).min(3);
        summary.class_cloud_points[k] += c.cloud_points as u64;
        summary.class_seen_points[k] += c.seen_points as u64;
    }
    summary.points = out.len() as u64;
    summary.instances = seg.instances.len() as u32;
    let mapping = ObservationMapping {
        format: MAPPING_FORMAT.to_string(),
        segmentation: settings.segmentation.name().to_string(),
        instances: seg.instances,
        organs,
    };
    Ok(SceneObservation { views, cloud: out, mapping, summary, images })
}

/// Options of `sgdor observe`, as given on the command line.
#[derive(Clone, Debug)]
pub struct ObserveOptions {
    /// Dataset folder.
    pub dir: PathBuf,
    /// `aisle`, `aisle-both`, `query` or a view-file path.
    pub views: String,
    /// Camera preset name.
    pub camera: String,
    /// `gt` or `noisy`.
    pub segmentation: String,
    /// Observation name (folder under `observed/`).
    pub name: String,
    /// Noise and segmentation-rate TOML.
    pub config: Option<PathBuf>,
    /// Write the per-view PNGs.
    pub images: bool,
    /// Which scenes to observe (the manifest's split; `All` by default).
    pub split: crate::dataset::SplitChoice,
    /// Draw a progress bar.
    pub progress: bool,
}

/// What a run did.
#[derive(Clone, Debug)]
pub struct ObserveReport {
    /// Observation name.
    pub name: String,
    /// Scenes observed now.
    pub observed: u32,
    /// Scenes already complete.
    pub skipped: u32,
    /// Views rendered now.
    pub views: u64,
    /// Wall time, seconds.
    pub seconds: f64,
    /// Totals over every scene of the dataset (skipped ones from their `done.json`).
    pub totals: ObservationSummary,
}

impl ObserveReport {
    /// Summary lines: counts, throughput, the observed fraction per class.
    pub fn summary(&self) -> String {
        let t = &self.totals;
        let mut s = format!(
            "observed {} scenes ({} already complete) as `{}`: {} views in {:.1} s ({:.1} views/s), {} points, {} instances\n",
            self.observed,
            self.skipped,
            self.name,
            self.views,
            self.seconds,
            self.views as f64 / self.seconds.max(1e-9),
            t.points,
            t.instances
        );
        s += "observed fraction of the complete cloud:";
        for c in OrganClass::ALL {
            s += &format!(" {} {:.3}", c.name(), t.seen_fraction(c.id() as usize));
        }
        s
    }
}

/// The name that stands for the complete clouds wherever an observation is chosen
/// (`--observation complete`, a scenario's `observation = "complete"`); no observation may be
/// called so.
pub const COMPLETE_CLOUD: &str = "complete";

/// Checks an observation name: 1–64 of `A–Z a–z 0–9 _ - .`, not starting with `.`, not
/// [`COMPLETE_CLOUD`].
pub fn check_name(name: &str) -> Result<()> {
    if name == COMPLETE_CLOUD {
        return Err(SettingError::new(
            Setting::ObservationName,
            format!("`{name}` stands for the complete clouds; choose another name"),
        )
        .into());
    }
    let ok = !name.is_empty()
        && name.len() <= 64
        && !name.starts_with('.')
        && name.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'));
    if !ok {
        return Err(SettingError::new(
            Setting::ObservationName,
            format!("`{name}` must be 1–64 characters of A–Z a–z 0–9 _ - . (not starting with .)"),
        )
        .into());
    }
    Ok(())
}

/// The folder of observation `name` of a scene folder.
pub fn observation_dir(scene_dir: &Path, name: &str) -> PathBuf {
    scene_dir.join("observed").join(name)
}

/// Resolves and validates every option (nothing is written): the settings and the indices of
/// the scenes of `opts.split`, ascending.
pub fn resolve(opts: &ObserveOptions) -> Result<(ObserveSettings, Vec<u32>)> {
    resolve_with(opts, None)
}

/// As [`resolve`], with the noise and segmentation rates `given` (a sweep's `[observe]` section)
/// instead of those of `opts.config`.
pub fn resolve_with(opts: &ObserveOptions, given: Option<&ObserveConfig>) -> Result<(ObserveSettings, Vec<u32>)> {
    let camera: CameraPreset =
        opts.camera.parse().map_err(|e: anyhow::Error| SettingError::new(Setting::Camera, e.to_string()))?;
    check_name(&opts.name)?;
    let config = match (given, &opts.config) {
        (Some(c), _) => c.clone(),
        (None, Some(p)) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("{}: cannot read", p.display()))?;
            ObserveConfig::parse(&text, &p.display().to_string())?
        }
        (None, None) => ObserveConfig::default(),
    };
    let segmentation = Segmentation::parse(&opts.segmentation, config.segmentation.clone())?;
    let views = ViewSet::from_arg(&opts.views)?.resolved(camera);
    let m = read_manifest(&opts.dir)?;
    let settings = ObserveSettings {
        format: OBSERVATION_FORMAT.to_string(),
        camera,
        views,
        noise: config.noise,
        segmentation,
        voxel_size: m.config.cloud.voxel_size,
        images: opts.images,
    };
    Ok((settings, m.split_scenes(opts.split)))
}

/// Whether the observation in `odir` is complete with `settings_json`; an error when it is
/// complete with other settings.
fn complete(odir: &Path, settings_json: &[u8]) -> Result<bool> {
    if !odir.join("done.json").is_file() {
        return Ok(false);
    }
    let path = odir.join("settings.json");
    let old = std::fs::read(&path).with_context(|| format!("{}: cannot read", path.display()))?;
    if old != settings_json {
        bail!(
            "{}: this observation was made with other settings (choose another --name, or delete {})",
            path.display(),
            odir.display()
        );
    }
    Ok(true)
}

fn read_summary(odir: &Path) -> Result<ObservationSummary> {
    let path = odir.join("done.json");
    let text = std::fs::read_to_string(&path).with_context(|| format!("{}: cannot read", path.display()))?;
    serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

/// Observes one scene folder and writes its files (marker last).
fn observe_scene_dir(
    sdir: &Path,
    odir: &Path,
    settings: &ObserveSettings,
    settings_json: &[u8],
) -> Result<ObservationSummary> {
    let loaded = load_scene(sdir)?;
    let labels: Option<SceneLabels> =
        if settings.views.needs_labels() { Some(read_labels(sdir, &loaded.file, LabelVariant::Zbuf)?) } else { None };
    let views = settings
        .views
        .views_for(&loaded.scene, labels.as_ref(), settings.camera)
        .with_context(|| format!("{}: views", sdir.display()))?;
    let obs = observe_scene(&loaded.scene, &loaded.cloud, views, settings)
        .with_context(|| format!("{}: observing", sdir.display()))?;
    std::fs::create_dir_all(odir).with_context(|| format!("{}: cannot create", odir.display()))?;
    crate::util::remove_stale_temps(odir)?;
    let images = odir.join("images");
    if images.exists() {
        std::fs::remove_dir_all(&images).with_context(|| format!("{}: cannot remove", images.display()))?;
    }
    write_atomic(&odir.join("settings.json"), settings_json)?;
    write_atomic(&odir.join("cameras.json"), &serde_json::to_vec_pretty(&CameraSet::new(&obs.views))?)?;
    write_atomic(&odir.join("cloud.ply"), &cloud_to_ply_bytes(&obs.cloud)?)?;
    write_atomic(&odir.join("mapping.json"), &serde_json::to_vec(&obs.mapping)?)?;
    if settings.images {
        std::fs::create_dir_all(&images).with_context(|| format!("{}: cannot create", images.display()))?;
        for (v, (d, i)) in obs.images.iter().enumerate() {
            write_atomic(&images.join(format!("{v:04}_depth.png")), d)?;
            write_atomic(&images.join(format!("{v:04}_instance.png")), i)?;
        }
    }
    write_atomic(&odir.join("done.json"), &serde_json::to_vec_pretty(&obs.summary)?)?;
    Ok(obs.summary)
}

/// `sgdor observe`: observes every scene of the dataset in parallel (resumable, deterministic).
pub fn observe_dataset(opts: &ObserveOptions) -> Result<ObserveReport> {
    observe_dataset_with(opts, None)
}

/// As [`observe_dataset`], with the noise and segmentation rates `given` (see [`resolve_with`]).
pub fn observe_dataset_with(opts: &ObserveOptions, given: Option<&ObserveConfig>) -> Result<ObserveReport> {
    let (settings, scenes) = resolve_with(opts, given)?;
    let _lock = crate::util::lock::FolderLock::acquire(&opts.dir)?;
    let settings_json = serde_json::to_vec_pretty(&settings)?;
    let scenes_dir = opts.dir.join("scenes");
    let dirs: Vec<(PathBuf, PathBuf)> = scenes
        .into_iter()
        .map(|i| {
            let s = scenes_dir.join(scene_dir_name(i));
            let o = observation_dir(&s, &opts.name);
            (s, o)
        })
        .collect();
    let mut todo = Vec::new();
    let mut totals = ObservationSummary { format: SUMMARY_FORMAT.to_string(), ..Default::default() };
    let mut skipped = 0;
    for (s, o) in &dirs {
        if complete(o, &settings_json)? {
            totals.add(&read_summary(o)?);
            skipped += 1;
        } else {
            todo.push((s, o));
        }
    }
    let bar = if opts.progress { ProgressBar::new(todo.len() as u64) } else { ProgressBar::hidden() };
    bar.set_style(
        ProgressStyle::with_template("{prefix} [{bar:40}] {pos}/{len} scenes {per_sec} eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_prefix("observe");
    let t = Instant::now();
    let done: Vec<Result<ObservationSummary>> = todo
        .par_iter()
        .map(|(s, o)| {
            let r = observe_scene_dir(s, o, &settings, &settings_json);
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();
    let seconds = t.elapsed().as_secs_f64();
    let mut views = 0;
    for d in done {
        let d = d?;
        views += d.views as u64;
        totals.add(&d);
    }
    Ok(ObserveReport { name: opts.name.clone(), observed: todo.len() as u32, skipped, views, seconds, totals })
}
