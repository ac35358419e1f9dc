//! Scenario files: what a sweep runs.

use crate::cloud::CloudConfig;
use crate::dataset::config::toml_error_line;
use crate::plant::PlantConfig;
use anyhow::{bail, Context, Result};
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
    /// Rankers (any `--ranker` name, `model:PATH` and `csv:PATH` included).
    pub rankers: Vec<String>,
    /// Plant-generator settings (overrides of the defaults).
    #[serde(default)]
    pub plant: PlantConfig,
    /// Point-cloud settings.
    #[serde(default)]
    pub cloud: CloudConfig,
    /// Evaluation settings.
    #[serde(default)]
    pub eval: EvalSettings,
    /// Sweep axes: dotted setting path → values. Empty: a single cell per seed.
    #[serde(default)]
    pub sweep: toml::Table,
}

/// Parses a scenario; `name` (usually the path) appears in errors.
pub fn parse_scenario(text: &str, name: &str) -> Result<Scenario> {
    let s: Scenario = toml::from_str(text).map_err(|e| anyhow::anyhow!(toml_error_line(name, text, &e)))?;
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
    let mut seen = std::collections::BTreeSet::new();
    for c in &cells {
        for r in &c.scenario.rankers {
            if seen.insert(r.clone()) {
                crate::rank::parse_ranker(r).map_err(|e| anyhow::anyhow!("{name}: field `rankers`: {e}"))?;
            }
        }
    }
    Ok(s)
}

impl Scenario {
    /// Checks the fields that serde cannot.
    pub fn validate(&self) -> Result<()> {
        if self.name.is_empty() || !self.name.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_') {
            bail!("field `name`: `{}` must be non-empty letters, digits, '-' or '_'", self.name);
        }
        if self.seeds == 0 {
            bail!("field `seeds`: must be at least 1");
        }
        if self.scenes == 0 {
            bail!("field `scenes`: must be at least 1");
        }
        if !(self.val_fraction.is_finite() && (0.0..=1.0).contains(&self.val_fraction)) {
            bail!("field `val_fraction`: {} is outside [0, 1]", self.val_fraction);
        }
        if self.rankers.is_empty() {
            bail!("field `rankers`: name at least one ranker");
        }
        if self.variants.is_empty() {
            bail!("field `variants`: name at least one label variant");
        }
        for v in &self.variants {
            v.parse::<crate::occlusion::LabelVariant>().map_err(|e| anyhow::anyhow!("field `variants`: {e}"))?;
        }
        self.eval.split.parse::<crate::rank::eval::SplitChoice>().map_err(|e| anyhow::anyhow!("field `eval.split`: {e}"))?;
        self.plant.validate().map_err(|e| anyhow::anyhow!("{e}"))?;
        self.cloud.validate().map_err(|e| anyhow::anyhow!("{e}"))?;
        Ok(())
    }
}
