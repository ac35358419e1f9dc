//! Push-outcome labels (`sgdor label DIR --variant push`): for every push query (fruit,
//! direction) with a labelled union of at least `min_union`, the visibility gain of pushing each
//! candidate leaf that covers part of the fruit in the settled view, alone, from the settled
//! state, written per scene as `labels_push.json` (docs/design.md#push-outcome-labels).
//!
//! The gains are the push benchmark's own single-push trials ([`super::trials`]: the same
//! settling, plans, physics and re-render), so a label equals the gain `sgdor push` measures for
//! the same push, bit for bit. Scenes run in parallel (and each scene's pushes too); a scene
//! whose file already holds labels of the same settings (fingerprint) and of its current
//! z-buffer labels is skipped, so an interrupted run resumes; every file is written to a temp
//! file and renamed.

use super::engine::EngineOptions;
use super::model::PhysicsModel;
use super::physics::PhysicsOptions;
use super::push::PushParams;
use super::robot::{DEFAULT_TIP_LINK, Robot};
use super::trials::{PushOptions, SceneTrials, scene_single_pushes};
use crate::dataset::check::sha256_hex;
use crate::dataset::manifest::read_manifest;
use crate::dataset::scene_dir_name;
use crate::dataset::scene_file::{read_labels, read_scene_file};
use crate::error::SettingError;
use crate::occlusion::{K, LabelVariant, PushLabelInfo, SceneLabels};
use crate::util::lock::FolderLock;
use crate::util::write_atomic;
use anyhow::{Context, Result, bail};
use indicatif::ProgressBar;
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// Settings of a push-labelling run: the push benchmark's trial settings.
#[derive(Clone, Debug)]
pub struct PushLabelOptions {
    /// Dataset folder.
    pub dir: PathBuf,
    /// Push queries need a labelled (z-buffer) union of at least this.
    pub min_union: f32,
    /// URDF robot (default: the bundled finger).
    pub robot: Option<PathBuf>,
    /// Tip link name.
    pub tip_link: String,
    /// Push primitive settings.
    pub push: PushParams,
    /// Physics settings.
    pub physics: PhysicsOptions,
    /// Engine and leaf model.
    pub model: PhysicsModel,
    /// Engine settings.
    pub engines: EngineOptions,
    /// At most this many push queries per scene (evenly spaced over its eligible ones, as
    /// `sgdor push --queries`); `None`: every eligible query. The others stay unlabelled (no
    /// push union, no gains), so a push-target training ignores them.
    pub queries_per_scene: Option<usize>,
    /// Show a progress bar.
    pub progress: bool,
}

impl PushLabelOptions {
    /// The push benchmark's defaults for dataset `dir` (rapier-chain, the hold primitive,
    /// `min_union` 0.3).
    pub fn new(dir: PathBuf) -> Self {
        let p = PushOptions::new(dir, Vec::new());
        Self {
            dir: p.dir,
            min_union: p.min_union,
            robot: p.robot,
            tip_link: DEFAULT_TIP_LINK.to_string(),
            push: p.push,
            physics: p.physics,
            model: p.model,
            engines: p.engines,
            queries_per_scene: p.queries_per_scene,
            progress: false,
        }
    }

    /// Checks the settings that do not need the dataset.
    pub fn validate(&self) -> Result<(), SettingError> {
        self.trial_options().validate_trials()?;
        self.model.check_available()?;
        self.model.check_primitive(self.push.primitive)
    }

    /// The benchmark options whose single-push trials these labels are: every scene, the
    /// z-buffer labels' queries (capped as [`Self::queries_per_scene`]), no ranker.
    pub fn trial_options(&self) -> PushOptions {
        let mut o = PushOptions::new(self.dir.clone(), Vec::new());
        o.variant = LabelVariant::Zbuf;
        o.min_union = self.min_union;
        o.robot = self.robot.clone();
        o.tip_link = self.tip_link.clone();
        o.push = self.push;
        o.physics = self.physics;
        o.model = self.model;
        o.engines = self.engines.clone();
        o.queries_per_scene = self.queries_per_scene;
        o
    }

    /// SHA-256 of every setting that changes a gain (the robot file's bytes included): what a
    /// resumed run compares.
    pub fn fingerprint(&self) -> String {
        let robot_bytes = self.robot.as_ref().and_then(|p| std::fs::read(p).ok()).map(|b| sha256_hex(&b));
        let text = format!(
            "push-labels/1|{:?}|{:?}|{:?}|{:?}|{:?}|{:?}|{}|{}",
            self.push, self.physics, self.model, self.engines, self.robot, robot_bytes, self.tip_link, self.min_union
        );
        // Appended only when capped, so the fingerprints of uncapped label files stay as they were.
        let text = match self.queries_per_scene {
            Some(n) => format!("{text}|queries={n}"),
            None => text,
        };
        sha256_hex(text.as_bytes())
    }

    fn info(&self, pushes: u32, failures: u32) -> PushLabelInfo {
        PushLabelInfo {
            physics: self.model.label(),
            primitive: self.push.primitive.name().to_string(),
            min_union: self.min_union,
            fingerprint: self.fingerprint(),
            pushes,
            failures,
            queries_per_scene: self.queries_per_scene.map(|n| n as u32),
        }
    }
}

/// What a push-labelling run did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PushLabelReport {
    /// Scenes of the dataset.
    pub scenes: usize,
    /// Of them, already labelled with the same settings (skipped).
    pub skipped: usize,
    /// Pushes simulated in this run.
    pub pushes: usize,
    /// Of them, failed (gain `null`).
    pub failures: usize,
    /// Push queries of the scenes labelled in this run.
    pub queries: usize,
    /// Wall time of the run, seconds.
    pub seconds: f64,
}

impl PushLabelReport {
    /// Pushes per second of wall time (settling and loading included).
    pub fn pushes_per_second(&self) -> f64 {
        self.pushes as f64 / self.seconds.max(1e-9)
    }
}

/// The push labels of one scene from its z-buffer labels and its trials.
fn assemble(zbuf: &SceneLabels, t: &SceneTrials, opts: &PushLabelOptions) -> Result<SceneLabels> {
    let failures = t.trials.iter().filter(|r| r.failure.is_some()).count() as u32;
    let mut l = zbuf.clone();
    l.variant = LabelVariant::Push;
    l.push = Some(opts.info(t.trials.len() as u32, failures));
    for f in &mut l.fruits {
        f.push_union = Some([None; K]);
        for c in &mut f.candidates {
            c.gain = Some([None; K]);
        }
    }
    for &(fruit, k, u) in &t.queries {
        let f = l.fruits.iter_mut().find(|f| f.fruit == fruit).context("internal: query of an unlabelled fruit")?;
        if let Some(pu) = &mut f.push_union {
            pu[k] = Some(u);
        }
    }
    for r in t.trials.iter().filter(|r| r.failure.is_none()) {
        let f = l.fruits.iter_mut().find(|f| f.fruit == r.fruit).context("internal: trial of an unlabelled fruit")?;
        let c = f.candidates.iter_mut().find(|c| c.leaf == r.leaf).context("internal: trial of a non-candidate")?;
        if let Some(g) = &mut c.gain {
            g[r.direction] = Some(r.gain);
        }
    }
    Ok(l)
}

/// Simulates the push labels of scene `index` (nothing is written). `robot` and `cloud_cfg` are
/// the run's robot and the dataset's cloud settings.
pub fn scene_push_labels(
    opts: &PushLabelOptions,
    index: u32,
    robot: &Robot,
    cloud_cfg: &crate::cloud::CloudConfig,
) -> Result<SceneLabels> {
    let sdir = opts.dir.join("scenes").join(scene_dir_name(index));
    let file = read_scene_file(&sdir)?;
    let zbuf = read_labels(&sdir, &file, LabelVariant::Zbuf)?;
    let trials = scene_single_pushes(&opts.trial_options(), index, robot, cloud_cfg)?;
    assemble(&zbuf, &trials, opts)
}

/// Whether `sdir` already holds push labels of these settings made from its current z-buffer
/// labels (a damaged or stale file is simply made again).
fn up_to_date(sdir: &Path, fingerprint: &str) -> bool {
    let Ok(file) = read_scene_file(sdir) else { return false };
    let (Ok(push), Ok(zbuf)) =
        (read_labels(sdir, &file, LabelVariant::Push), read_labels(sdir, &file, LabelVariant::Zbuf))
    else {
        return false;
    };
    push.push.as_ref().is_some_and(|p| p.fingerprint == fingerprint) && push.without_push() == zbuf
}

/// Labels every scene of the dataset at `opts.dir` (the dataset folder locked for the run);
/// scenes already labelled with the same settings are skipped.
pub fn label_push_dataset(opts: &PushLabelOptions) -> Result<PushLabelReport> {
    opts.validate()?;
    let t0 = std::time::Instant::now();
    let m = read_manifest(&opts.dir)?;
    let _lock = FolderLock::acquire(&opts.dir)?;
    let robot = match &opts.robot {
        Some(p) => Robot::load(p, &opts.tip_link)?,
        None => Robot::finger()?,
    };
    let fingerprint = opts.fingerprint();
    let bar = if opts.progress { ProgressBar::new(m.scenes as u64) } else { ProgressBar::hidden() };
    // Per scene: None when skipped, else (pushes, failures, queries).
    let done: Vec<Option<(usize, usize, usize)>> = (0..m.scenes)
        .into_par_iter()
        .map(|i| {
            let sdir = opts.dir.join("scenes").join(scene_dir_name(i));
            if up_to_date(&sdir, &fingerprint) {
                bar.inc(1);
                return Ok(None);
            }
            let labels = scene_push_labels(opts, i, &robot, &m.config.cloud)
                .with_context(|| format!("{}: push labels", sdir.display()))?;
            let info = labels.push.as_ref().context("internal: push labels without their record")?;
            let queries = labels.fruits.iter().map(|f| (0..K).filter(|&k| f.is_push_query(k)).count()).sum();
            let counts = (info.pushes as usize, info.failures as usize, queries);
            write_atomic(&sdir.join(LabelVariant::Push.file_name()), &serde_json::to_vec(&labels)?)?;
            bar.inc(1);
            Ok(Some(counts))
        })
        .collect::<Result<_>>()?;
    bar.finish_and_clear();
    let mut r = PushLabelReport { scenes: m.scenes as usize, ..Default::default() };
    for d in done {
        match d {
            None => r.skipped += 1,
            Some((p, f, q)) => {
                r.pushes += p;
                r.failures += f;
                r.queries += q;
            }
        }
    }
    if r.scenes == 0 {
        bail!("{}: the dataset has no scenes", opts.dir.display());
    }
    r.seconds = t0.elapsed().as_secs_f64();
    Ok(r)
}
