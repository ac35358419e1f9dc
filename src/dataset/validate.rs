//! Checks of what a dataset's files say, applied when they are read back (a `manifest.json`
//! edited by hand is held to the same ranges as a fresh run's settings).

use super::manifest::Manifest;

/// Refuses a split list that is not strictly ascending or names a scene beyond `scenes`.
fn check_split_list(list: &[u32], field: &str, scenes: u32) -> Result<(), String> {
    for (i, &s) in list.iter().enumerate() {
        if s >= scenes {
            return Err(format!("field `{field}[{i}]`: scene {s} does not exist (the dataset has {scenes})"));
        }
        if i > 0 && list[i - 1] >= s {
            return Err(format!("field `{field}[{i}]`: scene {s} repeats or is out of ascending order"));
        }
    }
    Ok(())
}

impl Manifest {
    /// Checks the manifest as a dataset's settings are checked before a run: the scene count
    /// in [1, [`crate::limits::MAX_SCENES`]], the validation fraction in [0, 1], the generator
    /// config in its ranges ([`super::GeneratorConfig::validate`]), and a split that partitions
    /// the scenes (every scene in exactly one of `train` and `val`, each ascending). The error
    /// names the field.
    pub fn validate(&self) -> Result<(), String> {
        if !(1..=crate::limits::MAX_SCENES).contains(&self.scenes) {
            return Err(format!("field `scenes`: {} is outside [1, {}]", self.scenes, crate::limits::MAX_SCENES));
        }
        if !(self.val_fraction.is_finite() && (0.0..=1.0).contains(&self.val_fraction)) {
            return Err(format!("field `val_fraction`: {} is outside [0, 1]", self.val_fraction));
        }
        self.config.validate().map_err(|e| e.replacen("field `", "field `config.", 1))?;
        check_split_list(&self.split.train, "split.train", self.scenes)?;
        check_split_list(&self.split.val, "split.val", self.scenes)?;
        if let Some(s) = self.split.val.iter().find(|s| self.split.train.binary_search(s).is_ok()) {
            return Err(format!("field `split`: scene {s} is in both `train` and `val`"));
        }
        let listed = self.split.train.len() + self.split.val.len();
        if listed != self.scenes as usize {
            return Err(format!("field `split`: lists {listed} scenes, but the dataset has {}", self.scenes));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::{GeneratorConfig, Split};

    fn manifest() -> Manifest {
        Manifest {
            format: crate::dataset::manifest::MANIFEST_FORMAT.into(),
            generator: String::new(),
            seed: 5,
            scenes: 10,
            val_fraction: 0.2,
            labels: true,
            config: GeneratorConfig::default(),
            split: Split::new(10, 0.2, 5),
            scene_files: Vec::new(),
        }
    }

    #[test]
    fn a_fresh_manifest_passes_and_edits_name_their_field() {
        manifest().validate().unwrap();
        type Edit = fn(&mut Manifest);
        let cases: [(Edit, &str); 7] = [
            (|m| m.config.cloud.voxel_size = 1e-9, "config.cloud.voxel_size"),
            (|m| m.scenes = 0, "scenes"),
            (|m| m.val_fraction = f64::NAN, "val_fraction"),
            (|m| m.split.val.push(m.split.val[0]), "split.val"),
            (|m| m.split.train.push(99), "split.train"),
            (|m| m.split.val.insert(0, m.split.train[0]), "both"),
            (|m| m.scenes = 11, "lists 10 scenes"),
        ];
        for (edit, needle) in cases {
            let mut m = manifest();
            edit(&mut m);
            let e = m.validate().unwrap_err();
            assert!(e.contains(needle), "{needle}: {e}");
        }
    }
}
