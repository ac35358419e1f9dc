//! Scenario files: what a sweep runs.

use crate::cloud::CloudConfig;
use crate::dataset::config::toml_error_line;
use crate::error::{Setting, SettingError};
use crate::plant::PlantConfig;
use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use std::path::Path;

fn one() -> u32 {
    1
}
fn four() -> u32 {
    4
}
fn zbuf() -> Vec<String> {
    vec!["zbuf".to_string()]
}
fn all() -> String {
    "all".to_string()
}

/// How rankers are evaluated in each cell.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalSettings {
    /// Scenes of each cell's dataset to evaluate: `all`, `val` or `train`.
    #[serde(default = "all")]
    pub split: String,
}

impl Default for EvalSettings {
    fn default() -> Self {
        Self { split: all() }
    }
}

/// The push benchmark of each cell (`[push]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PushSettings {
    /// Run the push benchmark in every cell.
    pub enabled: bool,
    /// Push primitive: `hold` (push and hold until clear) or `sweep` (v1); sweepable as
    /// `"push.primitive"`. Unset: hold where the physics model runs it, else the sweep.
    pub primitive: Option<crate::sim::push::Primitive>,
    /// Hold primitive: longest travel, metres; sweepable as `"push.max_push"`.
    pub max_push: f64,
    /// Hold primitive: contact-force limit, newtons.
    pub max_force: f64,
    /// Sweep primitive: sweep length past the target point, metres.
    pub distance: f64,
    /// Sweep speed, m/s.
    pub speed: f64,
    /// Hold time before measuring, seconds.
    pub hold: f64,
    /// Queries need a labelled union of at least this.
    pub min_union: f64,
    /// At most this many queries per scene (evenly spaced over the eligible ones); 0 = all.
    pub queries_per_scene: usize,
    /// Name of the robot's tip link.
    pub tip_link: String,
    /// Physics engine: `rapier` or `mujoco` (a build with `--features mujoco`); sweepable as
    /// `"push.backend"`.
    pub backend: crate::sim::Backend,
    /// Leaf model: `chain` or `soft` (Rapier only); sweepable as `"push.leaf_model"`.
    pub leaf_model: crate::sim::LeafModel,
}

impl Default for PushSettings {
    fn default() -> Self {
        let p = crate::sim::PushParams::default();
        Self {
            enabled: true,
            primitive: None,
            max_push: p.max_push as f64,
            max_force: p.max_force as f64,
            distance: p.push_distance as f64,
            speed: p.speed as f64,
            hold: p.hold as f64,
            min_union: 0.3,
            queries_per_scene: 10,
            tip_link: crate::sim::robot::DEFAULT_TIP_LINK.to_string(),
            backend: crate::sim::Backend::default(),
            leaf_model: crate::sim::LeafModel::default(),
        }
    }
}

impl PushSettings {
    /// The push options for a dataset folder.
    pub fn options(
        &self,
        dir: std::path::PathBuf,
        rankers: Vec<String>,
        variant: crate::occlusion::LabelVariant,
        robot: Option<std::path::PathBuf>,
    ) -> crate::sim::PushOptions {
        let mut o = crate::sim::PushOptions::new(dir, rankers);
        o.variant = variant;
        o.min_union = self.min_union as f32;
        o.queries_per_scene = (self.queries_per_scene > 0).then_some(self.queries_per_scene);
        o.robot = robot;
        o.tip_link = self.tip_link.clone();
        o.push.max_push = self.max_push as f32;
        o.push.max_force = self.max_force as f32;
        o.push.push_distance = self.distance as f32;
        o.push.speed = self.speed as f32;
        o.push.hold = self.hold as f32;
        // `Scenario::validate` refuses a pair that is no physics model before any cell runs.
        o.model = crate::sim::PhysicsModel::new(self.backend, self.leaf_model).unwrap_or_default();
        o.push.primitive = self.primitive.unwrap_or(o.model.default_primitive());
        o.progress = false;
        o
    }
}

/// Closed-loop episodes in every cell (`[episode]`, [`crate::episode`]): the scenario's
/// rankers (and `greedy-sim`) observe, push and hold, observe again; push settings from
/// `[push]`. Off without the section; every key sweepable as `"episode.KEY"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EpisodeSettings {
    /// Run episodes in every cell (on when the section is there).
    pub enabled: bool,
    /// Pushes per episode at most.
    pub max_pushes: usize,
    /// At most this many queries per scene (evenly spaced over the eligible ones); 0 = all.
    pub queries_per_scene: usize,
    /// Queries need a labelled union of at least this.
    pub min_union: f64,
    /// Write the per-episode picture strips (`episode/pictures/`).
    pub pictures: bool,
}

impl Default for EpisodeSettings {
    fn default() -> Self {
        Self {
            enabled: true,
            max_pushes: crate::episode::DEFAULT_MAX_PUSHES,
            queries_per_scene: 4,
            min_union: 0.3,
            pictures: false,
        }
    }
}

impl EpisodeSettings {
    /// No `[episode]` section: no episodes.
    pub fn off() -> Self {
        Self { enabled: false, ..Self::default() }
    }

    /// Whether episodes are off (then the section is left out of a cell's identity, so
    /// scenarios without it keep theirs).
    pub fn is_off(&self) -> bool {
        !self.enabled
    }

    /// The episode options for a cell's dataset: its rankers, what they see, the `[push]`
    /// settings.
    pub fn options(
        &self,
        dir: std::path::PathBuf,
        rankers: Vec<String>,
        variant: crate::occlusion::LabelVariant,
        observation: Option<String>,
        push: &PushSettings,
    ) -> crate::episode::EpisodeOptions {
        let mut o = crate::episode::EpisodeOptions::new(dir, rankers);
        o.variant = variant;
        o.observation = observation;
        o.max_pushes = self.max_pushes;
        o.queries_per_scene = (self.queries_per_scene > 0).then_some(self.queries_per_scene);
        o.min_union = self.min_union as f32;
        o.push.max_push = push.max_push as f32;
        o.push.max_force = push.max_force as f32;
        o.push.speed = push.speed as f32;
        o.push.hold = push.hold as f32;
        o.keep_states = self.pictures;
        o
    }
}

/// Training a model in every cell (`[train]`): the cell's dataset trains SG-DOR, and the model is
/// evaluated, pushed (`[push]`) and picks in episodes (`[episode]`) as the ranker `model:cell`
/// beside the scenario's rankers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainSettings {
    /// Train a model in every cell.
    pub enabled: bool,
    /// `cpu` or `paper`.
    pub preset: String,
    /// Table II key: M0, B0, B1, A0–A8.
    pub variant: String,
    /// Epochs (absent: the preset's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub epochs: Option<usize>,
    /// Training jitter σ, metres (absent: the preset's, 2 mm).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub jitter: Option<f64>,
    /// Initial learning rate of the cosine schedule (absent: the preset's, 1e-3), e.g. a lower
    /// rate for a fine-tune with `init`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lr: Option<f64>,
    /// What the rank head learns: `mass` (absent, the paper's) or `push` (the push labels'
    /// gains; the cell's dataset needs `labels_push.json`, see `sgdor label --variant push`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rank_target: Option<String>,
    /// Whether the union head also reads the far-field cover of leaves outside the candidate
    /// set (absent: off, the paper's model; `sgdor train --far-field`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub far_field: Option<bool>,
    /// Model folder every cell's training starts from (fine-tuning; absent: a fresh
    /// initialisation), relative to where `sgdor sweep` runs. Its network must be the one
    /// `preset` and `variant` build; every head trains from the first epoch
    /// ([`crate::model::ModelConfig::fine_tune`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub init: Option<String>,
}

impl Default for TrainSettings {
    fn default() -> Self {
        Self {
            enabled: false,
            preset: "cpu".into(),
            variant: "M0".into(),
            epochs: None,
            jitter: None,
            lr: None,
            rank_target: None,
            far_field: None,
            init: None,
        }
    }
}

/// Observing each cell's dataset (`[observe]`, as `sgdor observe` does): the cell's rankers, and
/// the model it trains, then see this observation instead of the complete clouds (labels stay
/// those of the complete geometry). Every key is sweepable, e.g. `"observe.segmentation" =
/// ["gt", "noisy"]`. The push benchmark still runs on the complete scenes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObserveSection {
    /// Observation name (the folder `scenes/NNNNN/observed/NAME/` of the cell's dataset).
    pub name: String,
    /// View set: `aisle`, `aisle-both`, `query` or a view-file path.
    pub views: String,
    /// Camera preset: `d405` or `d435`.
    pub camera: String,
    /// Instance segmentation: `gt` or `noisy`.
    pub segmentation: String,
    /// Depth measurement (`[observe.noise]`, the `[noise]` table of `sgdor observe --config`).
    pub noise: crate::observe::NoiseConfig,
    /// Rates of the noisy segmentation (`[observe.rates]`, the `[segmentation]` table there).
    pub rates: crate::observe::NoisyRates,
}

impl Default for ObserveSection {
    fn default() -> Self {
        Self {
            name: "cell".into(),
            views: "aisle".into(),
            camera: "d405".into(),
            segmentation: "gt".into(),
            noise: Default::default(),
            rates: Default::default(),
        }
    }
}

impl ObserveSection {
    /// The `sgdor observe` options for a dataset folder, and the noise and rates they run with.
    pub fn options(
        &self,
        dir: std::path::PathBuf,
    ) -> (crate::observe::ObserveOptions, crate::observe::run::ObserveConfig) {
        let opts = crate::observe::ObserveOptions {
            dir,
            views: self.views.clone(),
            camera: self.camera.clone(),
            segmentation: self.segmentation.clone(),
            name: self.name.clone(),
            config: None,
            images: false,
            split: crate::dataset::SplitChoice::All,
            progress: false,
        };
        (opts, crate::observe::run::ObserveConfig { noise: self.noise.clone(), segmentation: self.rates.clone() })
    }

    /// Checks every key without a dataset (the observe stage's own rules), naming it.
    pub fn validate(&self) -> Result<()> {
        crate::observe::run::check_name(&self.name)
            .map_err(|e| anyhow::anyhow!("field `observe.name`: {}", problem(&e)))?;
        self.camera
            .parse::<crate::observe::CameraPreset>()
            .map_err(|e| anyhow::anyhow!("field `observe.camera`: {}", problem(&e)))?;
        crate::observe::Segmentation::parse(&self.segmentation, self.rates.clone())
            .map_err(|e| anyhow::anyhow!("field `observe.segmentation`: {}", problem(&e)))?;
        crate::observe::ViewSet::from_arg(&self.views)
            .map_err(|e| anyhow::anyhow!("field `observe.views`: {}", problem(&e)))?;
        // Their messages read `WHAT: field `noise.X``: renamed to the scenario's keys.
        self.noise
            .validate("@")
            .map_err(|e| anyhow::anyhow!("{}", e.to_string().replace("@: field `", "field `observe.")))?;
        self.rates.validate("@").map_err(|e| {
            anyhow::anyhow!("{}", e.to_string().replace("@: field `segmentation.", "field `observe.rates."))
        })?;
        Ok(())
    }
}

/// The problem of an error, without the name of the setting it was given for (the caller names
/// the key).
fn problem(e: &anyhow::Error) -> String {
    e.downcast_ref::<SettingError>().map(|s| s.problem.clone()).unwrap_or_else(|| format!("{e:#}"))
}

/// Settings a scenario may leave out (then the default applies) that a `[sweep]` axis may still
/// set, as dotted paths.
pub const OPTIONAL_SETTINGS: [&str; 8] = [
    "train.epochs",
    "train.jitter",
    "train.lr",
    "train.rank_target",
    "train.far_field",
    "train.init",
    "robot",
    "observation",
];

/// A scenario as written in its TOML file, with defaults filled in.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name; outputs go to `results/NAME/` unless `--out` says otherwise.
    pub name: String,
    /// Free text shown in reports.
    #[serde(default)]
    pub description: String,
    /// Base seed.
    pub seed: u64,
    /// Seed replicates per combination of axis values.
    #[serde(default = "one")]
    pub seeds: u32,
    /// Scenes generated per cell.
    #[serde(default = "four")]
    pub scenes: u32,
    /// Validation fraction of each cell's dataset.
    #[serde(default)]
    pub val_fraction: f64,
    /// Label variants to evaluate against (the first is the push benchmark's ground truth).
    #[serde(default = "zbuf")]
    pub variants: Vec<String>,
    /// Rankers (any `--ranker` name, `model:PATH` and `csv:PATH` included). May be empty when
    /// the scenario trains: each cell then ranks with its own model (`model:cell`) alone.
    pub rankers: Vec<String>,
    /// Generator preset (`default` or `greenhouse`) that `[plant]` and `[cloud]` override key by
    /// key. Resolved when the file is read ([`apply_preset`]) and not written back, so cells
    /// carry the resolved settings and `preset` cannot be a sweep axis.
    #[serde(default, skip_serializing)]
    pub preset: Option<String>,
    /// Plant-generator settings (overrides of the preset's).
    #[serde(default)]
    pub plant: PlantConfig,
    /// Point-cloud settings.
    #[serde(default)]
    pub cloud: CloudConfig,
    /// Evaluation settings.
    #[serde(default)]
    pub eval: EvalSettings,
    /// Push-benchmark settings.
    #[serde(default)]
    pub push: PushSettings,
    /// Per-cell training of SG-DOR.
    #[serde(default)]
    pub train: TrainSettings,
    /// Per-cell closed-loop episodes (off without the section).
    #[serde(default = "EpisodeSettings::off", skip_serializing_if = "EpisodeSettings::is_off")]
    pub episode: EpisodeSettings,
    /// Per-cell observation (absent: rankers and training see the complete clouds).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub observe: Option<ObserveSection>,
    /// What each cell's rankers and model see: `complete` (the complete clouds) or the name of an
    /// observation the cell makes with its `[observe]` settings (their defaults without the
    /// section). Absent: the `[observe]` section's observation when there is one, else the
    /// complete clouds. Sweepable: `observation = ["complete", "aisle"]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub observation: Option<String>,
    /// Robot URDF for the pushes (default: the bundled robots/finger.urdf).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robot: Option<String>,
    /// Sweep axes: dotted setting path → values. Empty: a single cell per seed.
    #[serde(default)]
    pub sweep: toml::Table,
}

/// Lays the file's `[plant]` and `[cloud]` keys (`text`) over the scenario's `preset`, if any.
pub fn apply_preset(s: &mut Scenario, text: &str, name: &str) -> Result<()> {
    let Some(preset) = &s.preset else { return Ok(()) };
    let preset: crate::dataset::Preset = preset.parse().map_err(|e| anyhow::anyhow!("{name}: field `preset`: {e}"))?;
    let file: toml::Table = toml::from_str(text).map_err(|e| anyhow::anyhow!(toml_error_line(name, text, &e)))?;
    let section = |key: &str| match file.get(key) {
        Some(toml::Value::Table(t)) => t.clone(),
        _ => toml::Table::new(),
    };
    let base = preset.config();
    use crate::dataset::preset::overlay;
    s.plant = overlay(&base.plant, &section("plant")).map_err(|e| anyhow::anyhow!("{name}: [plant]: {e}"))?;
    s.cloud = overlay(&base.cloud, &section("cloud")).map_err(|e| anyhow::anyhow!("{name}: [cloud]: {e}"))?;
    Ok(())
}

/// The scenario key of a library setting, where the scenario has one.
fn key(setting: Setting) -> Option<&'static str> {
    Some(match setting {
        Setting::Scenes => "scenes",
        Setting::ValFraction => "val_fraction",
        Setting::Rankers => "rankers",
        Setting::MinUnion => "push.min_union",
        Setting::QueriesPerScene => "push.queries_per_scene",
        Setting::PushDistance => "push.distance",
        Setting::Primitive => "push.primitive",
        Setting::MaxPush => "push.max_push",
        Setting::MaxForce => "push.max_force",
        Setting::Speed => "push.speed",
        Setting::Hold => "push.hold",
        Setting::Backend => "push.backend",
        Setting::LeafModel => "push.leaf_model",
        Setting::Observation => "observation",
        Setting::Init => "train.init",
        Setting::Resume
        | Setting::ApproachSpeed
        | Setting::Standoff
        | Setting::Clearance
        | Setting::PhysicsModels
        | Setting::Shard
        | Setting::Jobs
        | Setting::Fruit
        | Setting::Direction
        | Setting::ObservationName
        | Setting::Views
        | Setting::Camera
        | Setting::Segmentation => return None,
    })
}

/// A library's refusal of a setting, named by its scenario key.
fn keyed(e: SettingError) -> anyhow::Error {
    match key(e.setting) {
        Some(k) => anyhow::anyhow!(e.named(&format!("field `{k}`"))),
        None => e.into(),
    }
}

/// [`keyed`] for any error: a refused setting is named by its scenario key, others pass as they are.
pub(crate) fn keyed_any(e: anyhow::Error) -> anyhow::Error {
    match e.downcast::<SettingError>() {
        Ok(se) => keyed(se),
        Err(e) => e,
    }
}

/// Parses a scenario; `name` (usually the path) appears in errors.
pub fn parse_scenario(text: &str, name: &str) -> Result<Scenario> {
    let mut s: Scenario = toml::from_str(text).map_err(|e| anyhow::anyhow!(toml_error_line(name, text, &e)))?;
    apply_preset(&mut s, text, name)?;
    s.validate().map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
    Ok(s)
}

/// Reads and checks a scenario file, including its sweep axes.
pub fn load_scenario(path: &Path) -> Result<Scenario> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let name = path.display().to_string();
    let s = parse_scenario(&text, &name)?;
    // Expanding checks every axis path and value now, before any work starts; so does building
    // each ranker once (a csv: file is parsed, a model: checkpoint loaded).
    let cells = super::cells::expand_cells(&s).map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
    if let Some(r) = &s.robot {
        crate::sim::Robot::load(Path::new(r), &s.push.tip_link)
            .map_err(|e| anyhow::anyhow!("{name}: field `robot`: {e}"))?;
    }
    let mut seen = std::collections::BTreeSet::new();
    for c in &cells {
        for r in &c.scenario.rankers {
            if seen.insert(r.clone()) {
                crate::rank::parse_ranker(r).map_err(|e| anyhow::anyhow!("{name}: {:#}", keyed(e)))?;
            }
        }
    }
    Ok(s)
}

impl TrainSettings {
    /// The network configuration these settings select.
    #[cfg(feature = "learn")]
    pub fn model_config(&self) -> Result<crate::model::ModelConfig> {
        let mut cfg = crate::model::ModelConfig::preset(&self.preset)
            .map_err(|e| anyhow::anyhow!("field `train.preset`: {e}"))?
            .with_variant(&self.variant)
            .map_err(|e| anyhow::anyhow!("field `train.variant`: {e}"))?;
        if let Some(epochs) = self.epochs {
            cfg.train.epochs = epochs;
        }
        if let Some(jitter) = self.jitter {
            cfg.train.jitter = jitter;
        }
        if let Some(lr) = self.lr {
            cfg.train.lr = lr;
        }
        if let Some(t) = &self.rank_target {
            cfg.loss.rank_target = t.parse().map_err(|e| anyhow::anyhow!("field `train.rank_target`: {e}"))?;
        }
        if let Some(f) = self.far_field {
            cfg.occlusion.far_field = f;
        }
        if self.init.is_some() {
            cfg = cfg.fine_tune();
        }
        cfg.validate()?;
        Ok(cfg)
    }

    /// Without the `learn` feature no model can be trained.
    #[cfg(not(feature = "learn"))]
    pub fn model_config(&self) -> Result<()> {
        bail!("field `train.enabled`: this build has no `learn` feature (libtorch); rebuild with default features")
    }
}

impl Scenario {
    /// What a cell ranks with beside [`Self::rankers`] in its push benchmark and episodes: its
    /// trained model (checkpoint folder `model_dir`) as [`super::CELL_RANKER`] when the scenario
    /// trains, else nothing.
    pub fn cell_models(&self, model_dir: std::path::PathBuf) -> Vec<crate::rank::NamedModel> {
        if self.train.enabled {
            vec![crate::rank::NamedModel { name: super::CELL_RANKER.to_string(), dir: model_dir }]
        } else {
            Vec::new()
        }
    }

    /// Estimated work of one cell, in default-scene equivalents: generating its dataset
    /// ([`crate::limits::dataset_work`]) plus its push trials ([`crate::limits::push_trials`])
    /// plus its episodes' pushes ([`crate::limits::episode_pushes`]).
    pub fn work(&self) -> f64 {
        let generate = crate::limits::dataset_work(self.scenes, &self.plant, &self.cloud);
        // A training cell pushes with its own model beside the scenario's rankers.
        let rankers = self.rankers.len() + usize::from(self.train.enabled);
        let p = &self.push;
        let pushes = if p.enabled {
            let per_scene = (p.queries_per_scene > 0).then_some(p.queries_per_scene);
            crate::limits::push_trials(self.scenes, rankers, per_scene)
        } else {
            0.0
        };
        let e = &self.episode;
        let episodes = if e.enabled {
            crate::limits::episode_pushes(self.scenes, rankers, e.queries_per_scene, e.max_pushes)
        } else {
            0.0
        };
        generate + pushes + episodes
    }

    /// The observation a cell makes and its rankers and model see (`observation` and
    /// `[observe]`); `None`: they see the complete clouds.
    pub fn observation_section(&self) -> Option<ObserveSection> {
        match self.observation.as_deref() {
            Some(crate::dataset::COMPLETE_CLOUD) => None,
            Some(name) => Some(ObserveSection { name: name.to_string(), ..self.observe.clone().unwrap_or_default() }),
            None => self.observe.clone(),
        }
    }

    /// Checks the fields that serde cannot; the rules of the stages a cell runs are theirs
    /// ([`crate::dataset::GenerateOptions::validate`], [`crate::sim::PushOptions::validate`],
    /// [`crate::sim::PhysicsModel::check`]), named here by the scenario's keys.
    pub fn validate(&self) -> Result<()> {
        if self.name.is_empty() || !self.name.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_') {
            bail!("field `name`: `{}` must be non-empty letters, digits, '-' or '_'", self.name);
        }
        if !(1..=crate::limits::MAX_SEEDS).contains(&self.seeds) {
            bail!("field `seeds`: {} is outside [1, {}]", self.seeds, crate::limits::MAX_SEEDS);
        }
        if self.variants.is_empty() {
            bail!("field `variants`: name at least one label variant");
        }
        let mut variants = Vec::with_capacity(self.variants.len());
        for v in &self.variants {
            variants.push(
                v.parse::<crate::occlusion::LabelVariant>().map_err(|e| anyhow::anyhow!("field `variants`: {e}"))?,
            );
        }
        self.eval
            .split
            .parse::<crate::dataset::SplitChoice>()
            .map_err(|e| anyhow::anyhow!("field `eval.split`: {e}"))?;
        // The generator's and the push benchmark's own rules, their settings named by key here.
        let mut generate = crate::dataset::GenerateOptions::new(std::path::PathBuf::new(), self.scenes, self.seed);
        generate.val_fraction = self.val_fraction;
        generate.validate().map_err(keyed)?;
        let p = &self.push;
        // A training cell also ranks with its own model, so a training scenario needs no ranker
        // of its own. The folder is only a name here; the cell checks it once it has trained.
        let cell_model = self.cell_models(std::path::PathBuf::new());
        let mut push = p.options(std::path::PathBuf::new(), self.rankers.clone(), variants[0], None);
        push.models = cell_model.clone();
        push.validate().map_err(keyed)?;
        if p.enabled {
            crate::sim::PhysicsModel::new(p.backend, p.leaf_model)
                .and_then(|m| m.check_primitive(p.primitive.unwrap_or(m.default_primitive())))
                .map_err(keyed)?;
        }
        if self.episode.enabled {
            let mut o = self.episode.options(std::path::PathBuf::new(), self.rankers.clone(), variants[0], None, p);
            o.models = cell_model;
            o.validate().map_err(|e| anyhow::anyhow!("field `episode`: {e:#}"))?;
        }
        if self.train.epochs == Some(0) {
            bail!("field `train.epochs`: must be at least 1 (leave it out for the preset's)");
        }
        if let Some(j) = self.train.jitter {
            crate::limits::check_jitter(j)
                .map_err(|e| anyhow::anyhow!("field `train.jitter`: {e} (leave it out for the preset's)"))?;
        }
        if let Some(lr) = self.train.lr {
            crate::limits::check_lr(lr)
                .map_err(|e| anyhow::anyhow!("field `train.lr`: {e} (leave it out for the preset's)"))?;
        }
        if self.train.enabled {
            self.train.model_config()?;
        }
        if let Some(o) = &self.observe {
            o.validate()?;
        }
        if let Some(name) = self.observation.as_deref().filter(|n| *n != crate::dataset::COMPLETE_CLOUD) {
            crate::observe::run::check_name(name)
                .map_err(|e| anyhow::anyhow!("field `observation`: {}", problem(&e)))?;
        }
        self.plant.validate().map_err(|e| anyhow::anyhow!("{e}"))?;
        self.cloud.validate().map_err(|e| anyhow::anyhow!("{e}"))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = "name = \"t\"\nseed = 1\nrankers = [\"random\"]\n";

    /// `train.far_field` is absent from a scenario's identity unless set (so every cell
    /// fingerprint made before it stays the same) and switches the network's union input.
    #[test]
    fn train_far_field_is_off_unless_set() {
        let s = parse_scenario(BASE, "t.toml").unwrap();
        assert_eq!(s.train.far_field, None);
        assert!(!toml::to_string(&s).unwrap().contains("far_field"));
        let s = parse_scenario(&format!("{BASE}[train]\nfar_field = true\n"), "t.toml").unwrap();
        assert_eq!(s.train.far_field, Some(true));
        assert_eq!(parse_scenario(&toml::to_string(&s).unwrap(), "again.toml").unwrap(), s);
        #[cfg(feature = "learn")]
        assert!(s.train.model_config().unwrap().occlusion.far_field);
        let e = parse_scenario(&format!("{BASE}[train]\nfar_field = 1\n"), "t.toml").unwrap_err();
        assert!(format!("{e:#}").contains("far_field"), "{e:#}");
    }

    #[test]
    fn train_epochs_jitter_and_lr_default_to_the_presets() {
        let s = parse_scenario(BASE, "t.toml").unwrap();
        assert_eq!((s.train.epochs, s.train.jitter, s.train.lr), (None, None, None));
        let ident = toml::to_string(&s).unwrap();
        let train = ident.split("[train]").nth(1).unwrap().split("\n[").next().unwrap();
        assert_eq!(train.trim(), "enabled = false\npreset = \"cpu\"\nvariant = \"M0\"", "{ident}");
        let s = parse_scenario(&format!("{BASE}[train]\nepochs = 3\njitter = 0.004\nlr = 2e-4\n"), "t.toml").unwrap();
        assert_eq!((s.train.epochs, s.train.jitter, s.train.lr), (Some(3), Some(0.004), Some(2e-4)));
        #[cfg(feature = "learn")]
        {
            let t = s.train.model_config().unwrap().train;
            assert_eq!((t.epochs, t.jitter, t.lr), (3, 0.004, 2e-4), "the model trains with them");
        }
        assert_eq!(parse_scenario(&toml::to_string(&s).unwrap(), "again.toml").unwrap(), s, "identity text re-parses");
        for (extra, needle) in [
            ("epochs = 0\n", "train.epochs"),
            ("jitter = -1.0\n", "train.jitter"),
            ("jitter = 0.2\n", "train.jitter"),
            ("lr = 0.0\n", "train.lr"),
            ("lr = -1e-3\n", "train.lr"),
            ("lr = nan\n", "train.lr"),
            ("lr = 2.0\n", "train.lr"),
        ] {
            let e = parse_scenario(&format!("{BASE}[train]\n{extra}"), "t.toml").unwrap_err().to_string();
            assert!(e.contains(needle) && e.contains("t.toml"), "{extra}: {e}");
        }
    }

    #[test]
    fn an_axis_may_set_a_setting_the_scenario_leaves_out() {
        let s = parse_scenario(&format!("{BASE}[sweep]\n\"train.epochs\" = [2, 5]\n"), "t.toml").unwrap();
        let cells = crate::sweep::expand_cells(&s).unwrap();
        assert_eq!(cells.iter().map(|c| c.scenario.train.epochs).collect::<Vec<_>>(), vec![Some(2), Some(5)]);
        let s = parse_scenario(&format!("{BASE}[sweep]\n\"train.epochs\" = [0]\n"), "t.toml").unwrap();
        assert!(crate::sweep::expand_cells(&s).unwrap_err().to_string().contains("train.epochs"));
        let s = parse_scenario(&format!("{BASE}[sweep]\n\"train.lr\" = [1e-3, 1e-4]\n"), "t.toml").unwrap();
        let cells = crate::sweep::expand_cells(&s).unwrap();
        assert_eq!(cells.iter().map(|c| c.scenario.train.lr).collect::<Vec<_>>(), vec![Some(1e-3), Some(1e-4)]);
        let s = parse_scenario(&format!("{BASE}[sweep]\n\"train.lr\" = [1e-3, -1.0]\n"), "t.toml").unwrap();
        assert!(crate::sweep::expand_cells(&s).unwrap_err().to_string().contains("train.lr"));
    }

    #[test]
    fn the_episode_section_is_off_without_it_and_sweepable_with_it() {
        let s = parse_scenario(BASE, "t.toml").unwrap();
        assert!(!s.episode.enabled);
        assert!(!toml::to_string(&s).unwrap().contains("[episode]"), "a scenario without it keeps its identity");
        let s = parse_scenario(
            &format!("{BASE}[episode]\nmax_pushes = 2\n[sweep]\n\"episode.max_pushes\" = [1, 3]\n"),
            "t.toml",
        )
        .unwrap();
        assert!(s.episode.enabled);
        let cells = crate::sweep::expand_cells(&s).unwrap();
        assert_eq!(cells.iter().map(|c| c.scenario.episode.max_pushes).collect::<Vec<_>>(), vec![1, 3]);
        let e = parse_scenario(&format!("{BASE}[episode]\nmax_pushes = 0\n"), "t.toml").unwrap_err().to_string();
        assert!(e.contains("episode") && e.contains("max-pushes") && e.contains("t.toml"), "{e}");
    }

    #[test]
    fn every_shipped_scenario_parses_and_expands() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let p = entry.unwrap().path();
            if p.extension().is_some_and(|e| e == "toml") {
                let text = std::fs::read_to_string(&p).unwrap();
                let s = parse_scenario(&text, &p.display().to_string()).unwrap_or_else(|e| panic!("{e}"));
                crate::sweep::expand_cells(&s).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
                n += 1;
            }
        }
        assert!(n >= 6, "{n} scenarios");
    }
}
