//! `manifest.json`: what a dataset is and how to regenerate it.

use super::check::{SceneRecord, check_sizes};
use super::config::GeneratorConfig;
use crate::error::UnknownName;
use crate::util::derive_seed;
use anyhow::{Context, Result, bail};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Format tag of manifests written by this version: [`MANIFEST_FORMAT_V1`] plus per-scene file
/// records (`scene_files`, docs/design.md#dataset-integrity).
pub const MANIFEST_FORMAT: &str = "sgdor-dataset/2";

/// Format tag of manifests without file records (still read; checked by contents only).
pub const MANIFEST_FORMAT_V1: &str = "sgdor-dataset/1";

/// The train/validation split, by scene index.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Split {
    /// Training scene indices, ascending.
    pub train: Vec<u32>,
    /// Validation scene indices, ascending.
    pub val: Vec<u32>,
}

impl Split {
    /// A seeded random split with `round(n · val_fraction)` validation scenes.
    pub fn new(n: u32, val_fraction: f64, seed: u64) -> Self {
        let mut idx: Vec<u32> = (0..n).collect();
        idx.shuffle(&mut ChaCha8Rng::seed_from_u64(derive_seed(seed, u64::MAX)));
        let n_val = ((n as f64) * val_fraction).round() as usize;
        let mut val = idx[..n_val.min(idx.len())].to_vec();
        let mut train = idx[n_val.min(idx.len())..].to_vec();
        val.sort_unstable();
        train.sort_unstable();
        Self { train, val }
    }
}

/// Which scenes of a dataset a command uses.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SplitChoice {
    /// The validation split.
    Val,
    /// The training split.
    Train,
    /// Every scene (the push benchmark's and the scenarios' default).
    #[default]
    All,
}

impl SplitChoice {
    /// Every choice, in the order the help lists them.
    pub const ALL: [SplitChoice; 3] = [Self::Val, Self::Train, Self::All];

    /// Name as written on the command line and in scenarios.
    pub fn name(self) -> &'static str {
        match self {
            Self::Val => "val",
            Self::Train => "train",
            Self::All => "all",
        }
    }
}

impl std::fmt::Display for SplitChoice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for SplitChoice {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        Self::ALL
            .into_iter()
            .find(|c| c.name() == s)
            .ok_or_else(|| UnknownName::new("split", s, &Self::ALL.map(|c| c.name())))
    }
}

/// Contents of `manifest.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Format tag, [`MANIFEST_FORMAT`].
    pub format: String,
    /// Crate name and version that wrote the dataset.
    pub generator: String,
    /// Dataset seed; scene `n` uses `derive_seed(seed, n)`.
    pub seed: u64,
    /// Number of scenes.
    pub scenes: u32,
    /// Fraction of scenes in the validation split.
    pub val_fraction: f64,
    /// Whether scenes carry z-buffer occlusion labels.
    pub labels: bool,
    /// The full resolved configuration.
    pub config: GeneratorConfig,
    /// Train/validation split by scene index.
    pub split: Split,
    /// Every scene's file records, in index order, once every scene is written (empty while
    /// generation is under way, and in [`MANIFEST_FORMAT_V1`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub scene_files: Vec<SceneRecord>,
}

impl Manifest {
    /// The seed of scene `index`.
    pub fn scene_seed(&self, index: u32) -> u64 {
        derive_seed(self.seed, index as u64)
    }

    /// Whether `other` describes the same dataset (same settings and split; format, generator
    /// and file records aside): what `--resume` requires.
    pub fn same_settings(&self, other: &Manifest) -> bool {
        self.seed == other.seed
            && self.scenes == other.scenes
            && self.val_fraction == other.val_fraction
            && self.labels == other.labels
            && self.config == other.config
            && self.split == other.split
    }

    /// Scene indices of a split, ascending.
    pub fn split_scenes(&self, split: SplitChoice) -> Vec<u32> {
        match split {
            SplitChoice::Val => self.split.val.clone(),
            SplitChoice::Train => self.split.train.clone(),
            SplitChoice::All => (0..self.scenes).collect(),
        }
    }
}

/// Reads `DIR/manifest.json` and runs the cheap integrity check on the dataset
/// ([`check_sizes`]: complete, every recorded file present with its size).
pub fn read_manifest(dir: &Path) -> Result<Manifest> {
    let m = read_manifest_unchecked(dir)?;
    check_sizes(dir, &m)?;
    Ok(m)
}

/// Reads `DIR/manifest.json` (schema and format tag) without looking at the scenes.
pub fn read_manifest_unchecked(dir: &Path) -> Result<Manifest> {
    let path = dir.join("manifest.json");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("{}: cannot read (not a dataset folder?)", path.display()))?;
    let m: Manifest = serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    if m.format != MANIFEST_FORMAT && m.format != MANIFEST_FORMAT_V1 {
        bail!(
            "{}: field `format`: expected \"{MANIFEST_FORMAT}\" or \"{MANIFEST_FORMAT_V1}\", found \"{}\"",
            path.display(),
            m.format
        );
    }
    m.validate().map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok(m)
}

/// Why the folder `dir` is not recognisably an sgdor dataset, or `None` when it is: a
/// `manifest.json` with an sgdor format tag and generator (or, for manifests without a tag, the
/// seed, scene count, config and split fields), and under `scenes/` only scene folders.
/// `generate --force` replaces only what passes.
pub fn unrecognised_dataset(dir: &Path) -> Option<String> {
    let path = dir.join("manifest.json");
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Some("there is no manifest.json".to_string());
    };
    let Ok(serde_json::Value::Object(v)) = serde_json::from_str::<serde_json::Value>(&text) else {
        return Some("manifest.json is not a JSON object".to_string());
    };
    let text_field = |k: &str| v.get(k).and_then(|x| x.as_str());
    let from_sgdor = text_field("generator").is_some_and(|g| g.starts_with("sgdor "));
    let tagged = text_field("format").is_some_and(|f| f.starts_with("sgdor-dataset/"));
    let untagged_dataset =
        v.get("format").is_none() && ["seed", "scenes", "config", "split"].iter().all(|k| v.contains_key(*k));
    if !(from_sgdor && (tagged || untagged_dataset)) {
        return Some("manifest.json has no sgdor dataset format tag and generator".to_string());
    }
    if let Ok(rd) = std::fs::read_dir(dir.join("scenes")) {
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let scene_folder = name.len() == 5 && name.bytes().all(|b| b.is_ascii_digit()) && e.path().is_dir();
            if !scene_folder && !crate::util::is_temp_name(&name) {
                return Some(format!("scenes/{name} is not a scene folder"));
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_partitions_and_is_seeded() {
        let s = Split::new(10, 0.2, 5);
        assert_eq!(s.val.len(), 2);
        let mut all: Vec<u32> = s.train.iter().chain(&s.val).copied().collect();
        all.sort_unstable();
        assert_eq!(all, (0..10).collect::<Vec<_>>());
        assert_eq!(s, Split::new(10, 0.2, 5));
        assert_eq!(Split::new(5, 0.0, 1).val.len(), 0);
    }

    #[test]
    fn split_choices_parse_back_and_pick_their_scenes() {
        for c in SplitChoice::ALL {
            assert_eq!(c.name().parse::<SplitChoice>().unwrap(), c);
        }
        assert_eq!(
            "test".parse::<SplitChoice>().unwrap_err().to_string(),
            "unknown split `test`; valid: val, train, all"
        );
        let m = Manifest {
            format: MANIFEST_FORMAT.into(),
            generator: String::new(),
            seed: 5,
            scenes: 10,
            val_fraction: 0.2,
            labels: true,
            config: GeneratorConfig::default(),
            split: Split::new(10, 0.2, 5),
            scene_files: Vec::new(),
        };
        assert_eq!(m.split_scenes(SplitChoice::Val), m.split.val);
        assert_eq!(m.split_scenes(SplitChoice::Train), m.split.train);
        assert_eq!(m.split_scenes(SplitChoice::All), (0..10).collect::<Vec<_>>());
    }

    #[test]
    fn only_sgdor_datasets_are_recognised() {
        let t = tempfile::tempdir().unwrap();
        let d = t.path();
        assert!(unrecognised_dataset(d).unwrap().contains("no manifest.json"));
        for text in [
            "{}",
            "[1]",
            r#"{"format": "other/1", "generator": "sgdor 0.1.0"}"#,
            r#"{"seed": 1, "scenes": 2, "config": {}, "split": {}}"#,
        ] {
            std::fs::write(d.join("manifest.json"), text).unwrap();
            assert!(unrecognised_dataset(d).is_some(), "{text}");
        }
        std::fs::write(
            d.join("manifest.json"),
            r#"{"generator": "sgdor 0.0.9", "seed": 1, "scenes": 2, "config": {}, "split": {}}"#,
        )
        .unwrap();
        assert_eq!(unrecognised_dataset(d), None);
        std::fs::write(d.join("manifest.json"), r#"{"format": "sgdor-dataset/1", "generator": "sgdor 0.1.0"}"#)
            .unwrap();
        std::fs::create_dir_all(d.join("scenes/00000")).unwrap();
        std::fs::write(d.join("scenes/.x.csv.12.tmp"), b"").unwrap();
        assert_eq!(unrecognised_dataset(d), None);
        std::fs::write(d.join("scenes/thesis.pdf"), b"").unwrap();
        assert!(unrecognised_dataset(d).unwrap().contains("scenes/thesis.pdf"));
    }
}
