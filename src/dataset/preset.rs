//! Generator presets: named starting configurations that a config or scenario file overrides
//! key by key (`sgdor generate --preset NAME`, `preset = "NAME"` in a scenario).
//!
//! * `default`: the generator's defaults (1–2 evenly spaced rows of single, upright stems).
//! * `greenhouse`: a double row of V-trained multi-stem plants with side-shoot leaves
//!   ([`crate::plant::PlantConfig::greenhouse`], every range with its source).

use super::config::{GeneratorConfig, toml_error_line};
use anyhow::{Result, bail};
use std::fmt;
use std::str::FromStr;

/// A named generator configuration.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Preset {
    /// The generator defaults.
    #[default]
    Default,
    /// Dense greenhouse double rows.
    Greenhouse,
}

impl Preset {
    /// Every preset.
    pub const ALL: [Preset; 2] = [Preset::Default, Preset::Greenhouse];

    /// Its name on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Default => "default",
            Preset::Greenhouse => "greenhouse",
        }
    }

    /// Its configuration.
    pub fn config(self) -> GeneratorConfig {
        match self {
            Preset::Default => GeneratorConfig::default(),
            Preset::Greenhouse => {
                GeneratorConfig { plant: crate::plant::PlantConfig::greenhouse(), ..GeneratorConfig::default() }
            }
        }
    }
}

impl fmt::Display for Preset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Preset {
    type Err = anyhow::Error;

    fn from_str(s: &str) -> Result<Self> {
        match Self::ALL.iter().find(|p| p.name() == s) {
            Some(p) => Ok(*p),
            None => {
                let names: Vec<&str> = Self::ALL.iter().map(|p| p.name()).collect();
                bail!("unknown preset `{s}`; valid presets: {}", names.join(", "))
            }
        }
    }
}

/// Overwrites `base` with every key of `over`, descending into tables present in both.
pub fn merge_tables(base: &mut toml::Table, over: &toml::Table) {
    for (k, v) in over {
        match (base.get_mut(k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge_tables(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

/// `base` with the keys of `over` (a table of the same shape, e.g. a `[plant]` section) laid
/// over it.
pub fn overlay<T>(base: &T, over: &toml::Table) -> Result<T>
where
    T: serde::Serialize + serde::de::DeserializeOwned,
{
    let mut table =
        toml::Table::try_from(base).map_err(|e| anyhow::anyhow!("internal: cannot serialise preset: {e}"))?;
    merge_tables(&mut table, over);
    table.try_into().map_err(|e: toml::de::Error| anyhow::anyhow!("{}", e.message().replace('\n', " ")))
}

/// Parses a generator config file laid over `preset`, and validates it; `name` appears in errors.
/// Key names and types are checked against the file alone first, so errors point at its lines.
pub fn parse_config_over(text: &str, name: &str, preset: Preset) -> Result<GeneratorConfig> {
    if preset == Preset::Default {
        return super::config::parse_config(text, name);
    }
    toml::from_str::<GeneratorConfig>(text).map_err(|e| anyhow::anyhow!(toml_error_line(name, text, &e)))?;
    let over: toml::Table = toml::from_str(text).map_err(|e| anyhow::anyhow!(toml_error_line(name, text, &e)))?;
    let cfg = overlay(&preset.config(), &over).map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
    if let Err(e) = cfg.validate() {
        bail!("{name}: {e}");
    }
    Ok(cfg)
}

/// The configuration of `preset` with the optional config file laid over it.
pub fn resolve_config(preset: Preset, file: Option<&std::path::Path>) -> Result<GeneratorConfig> {
    match file {
        None => Ok(preset.config()),
        Some(path) => {
            let text =
                std::fs::read_to_string(path).map_err(|e| anyhow::anyhow!("{}: cannot read: {e}", path.display()))?;
            parse_config_over(&text, &path.display().to_string(), preset)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_ones_list_the_valid() {
        for p in Preset::ALL {
            assert_eq!(p.name().parse::<Preset>().unwrap(), p);
            p.config().validate().unwrap();
        }
        let e = "glasshouse".parse::<Preset>().unwrap_err().to_string();
        assert!(e.contains("`glasshouse`") && e.contains("default, greenhouse"), "{e}");
    }

    #[test]
    fn a_file_overrides_the_preset_key_by_key() {
        let text = "[plant.row]\nrows = 4\n[plant.stem.training]\nstems_per_plant = 3\n";
        let c = parse_config_over(text, "c.toml", Preset::Greenhouse).unwrap();
        let g = Preset::Greenhouse.config();
        assert_eq!(c.plant.row.rows, crate::plant::CountSpan(4, 4));
        assert_eq!(c.plant.row.path_width, g.plant.row.path_width);
        let t = c.plant.stem.training.as_ref().unwrap();
        assert_eq!(t.stems_per_plant, crate::plant::CountSpan(3, 3));
        assert_eq!(t.lean_deg, g.plant.stem.training.as_ref().unwrap().lean_deg);
        assert_eq!(c.plant.leaf, g.plant.leaf);
        // Over the default preset the same file switches training on with its defaults.
        let d = parse_config_over(text, "c.toml", Preset::Default).unwrap();
        assert_eq!(d.plant.row.path_width, None);
        assert_eq!(d.plant.stem.training.unwrap().lean_deg, crate::plant::config::TrainingConfig::default().lean_deg);
    }

    #[test]
    fn bad_keys_over_a_preset_name_file_line_and_key() {
        for (text, needle) in [
            ("[plant.stem.training]\nstems_per_plant = \"two\"\n", "stems_per_plant"),
            ("[plant.row]\npath_width = [0.9, 0.5]\n", "plant.row.path_width"),
            ("[plant.leaf.side_shoot]\nleafs = 1\n", "leafs"),
        ] {
            let e = parse_config_over(text, "g.toml", Preset::Greenhouse).unwrap_err().to_string();
            assert!(e.contains("g.toml") && e.contains(needle) && !e.contains('\n'), "{text:?} -> {e}");
        }
    }
}
