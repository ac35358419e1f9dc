//! Expansion of a scenario's axes into cells.

use super::scenario::{OPTIONAL_SETTINGS, Scenario};
use crate::util::derive_seed;
use anyhow::{Result, bail};
use serde::Serialize;

/// Top-level settings an axis may not vary (they define the sweep itself).
const FIXED: [&str; 5] = ["name", "description", "seed", "seeds", "sweep"];

/// One cell of a sweep: a combination of axis values and a seed replicate.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Cell {
    /// Position in the sweep (0-based, the order of [`expand_cells`]).
    pub index: usize,
    /// Axis path → value, in axis order.
    pub axes: Vec<(String, toml::Value)>,
    /// Seed replicate 0..seeds.
    pub replicate: u32,
    /// Dataset seed of the cell: `derive_seed(scenario.seed, replicate)`. Cells that differ only
    /// in axis values share plants, so comparisons along an axis are paired.
    pub seed: u64,
    /// The scenario with this cell's values applied.
    pub scenario: Scenario,
}

/// Sets `path` (dotted) in `root` to `value`; the path must already exist, or be one of the
/// [`OPTIONAL_SETTINGS`] a scenario may leave out.
fn set_path(root: &mut toml::Value, path: &str, value: toml::Value) -> Result<()> {
    let mut node = root;
    let parts: Vec<&str> = path.split('.').collect();
    for (i, part) in parts.iter().enumerate() {
        let table = match node {
            toml::Value::Table(t) => t,
            _ => bail!("[sweep] `{path}`: `{}` is not a section", parts[..i].join(".")),
        };
        if i + 1 == parts.len() && OPTIONAL_SETTINGS.contains(&path) {
            table.insert(part.to_string(), value);
            return Ok(());
        }
        if !table.contains_key(*part) {
            let known: Vec<&str> = table.keys().map(|k| k.as_str()).collect();
            bail!("[sweep] `{path}`: no setting `{}` (known here: {})", parts[..=i].join("."), known.join(", "));
        }
        node = table.get_mut(*part).ok_or_else(|| anyhow::anyhow!("[sweep] `{path}`: internal lookup"))?;
    }
    *node = value;
    Ok(())
}

/// An axis value as it appears in tables and CSV columns (strings without quotes).
pub fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// A cell's axis values as `path=value` pairs joined by `;` (its label in tables).
pub fn axis_label(axes: &[(String, toml::Value)]) -> String {
    if axes.is_empty() {
        return "-".into();
    }
    axes.iter().map(|(k, v)| format!("{k}={}", value_text(v))).collect::<Vec<_>>().join(";")
}

/// Expands the axes (in the file's key order, sorted by name) × seed replicates into cells,
/// first axis slowest, replicates fastest. Every axis path and value is checked here.
pub fn expand_cells(s: &Scenario) -> Result<Vec<Cell>> {
    let mut axes: Vec<(String, Vec<toml::Value>)> = Vec::new();
    for (path, values) in &s.sweep {
        if FIXED.contains(&path.split('.').next().unwrap_or("")) {
            bail!("[sweep] `{path}`: `{}` cannot be swept", path.split('.').next().unwrap_or(""));
        }
        let toml::Value::Array(values) = values else {
            bail!("[sweep] `{path}`: expected a list of values, e.g. `\"{path}\" = [a, b]`");
        };
        if values.is_empty() {
            bail!("[sweep] `{path}`: the list of values is empty");
        }
        axes.push((path.clone(), values.clone()));
    }
    let mut base = toml::Value::try_from(s).map_err(|e| anyhow::anyhow!("internal: cannot serialise scenario: {e}"))?;
    if let toml::Value::Table(t) = &mut base {
        t.insert("sweep".into(), toml::Value::Table(toml::Table::new()));
    }
    let combos = axes.iter().try_fold(s.seeds as usize, |n, a| n.checked_mul(a.1.len()));
    match combos {
        Some(n) if n <= crate::limits::MAX_CELLS => {}
        _ => {
            let sizes: Vec<String> = axes.iter().map(|a| a.1.len().to_string()).collect();
            bail!(
                "[sweep]: {} seeds × axes of {} values make more than the {} cells a sweep may have",
                s.seeds,
                sizes.join(" × "),
                crate::limits::MAX_CELLS
            );
        }
    }
    let combos: usize = axes.iter().map(|a| a.1.len()).product();
    let mut cells = Vec::with_capacity(combos * s.seeds as usize);
    for combo in 0..combos {
        let mut rest = combo;
        let mut chosen = vec![toml::Value::Boolean(false); axes.len()];
        for (i, (_, values)) in axes.iter().enumerate().rev() {
            chosen[i] = values[rest % values.len()].clone();
            rest /= values.len();
        }
        let mut v = base.clone();
        for ((path, _), value) in axes.iter().zip(&chosen) {
            set_path(&mut v, path, value.clone())?;
        }
        let scenario: Scenario = v.try_into().map_err(|e: toml::de::Error| {
            let label = axes.iter().zip(&chosen).map(|((p, _), x)| format!("{p} = {x}")).collect::<Vec<_>>().join(", ");
            anyhow::anyhow!("[sweep] value of the wrong type in ({label}): {}", e.message().replace('\n', " "))
        })?;
        scenario.validate().map_err(|e| anyhow::anyhow!("[sweep] {e}"))?;
        for replicate in 0..s.seeds {
            cells.push(Cell {
                index: cells.len(),
                axes: axes.iter().zip(&chosen).map(|((p, _), x)| (p.clone(), x.clone())).collect(),
                replicate,
                seed: derive_seed(s.seed, replicate as u64),
                scenario: scenario.clone(),
            });
        }
    }
    Ok(cells)
}

#[cfg(test)]
mod tests {
    use super::super::scenario::parse_scenario;
    use super::*;

    const GOLDEN_SEED_0: u64 = 1_635_312_068_028_924_514;
    const GOLDEN_SEED_1: u64 = 13_877_614_986_023_876_344;
    const BASE: &str = "name = \"t\"\nseed = 5\nseeds = 2\nrankers = [\"random\"]\n";

    #[test]
    fn cells_and_seeds_are_a_stable_golden_list() {
        let s = parse_scenario(
            &format!("{BASE}[sweep]\n\"plant.row.stems_per_row\" = [3, 6]\n\"cloud.voxel_size\" = [0.004, 0.005]\n"),
            "t.toml",
        )
        .unwrap();
        let cells = expand_cells(&s).unwrap();
        let got: Vec<(usize, String, u32, u64)> =
            cells.iter().map(|c| (c.index, axis_label(&c.axes), c.replicate, c.seed)).collect();
        let golden: Vec<(usize, String, u32, u64)> = vec![
            (0, "cloud.voxel_size=0.004;plant.row.stems_per_row=3".into(), 0, derive_seed(5, 0)),
            (1, "cloud.voxel_size=0.004;plant.row.stems_per_row=3".into(), 1, derive_seed(5, 1)),
            (2, "cloud.voxel_size=0.004;plant.row.stems_per_row=6".into(), 0, derive_seed(5, 0)),
            (3, "cloud.voxel_size=0.004;plant.row.stems_per_row=6".into(), 1, derive_seed(5, 1)),
            (4, "cloud.voxel_size=0.005;plant.row.stems_per_row=3".into(), 0, derive_seed(5, 0)),
            (5, "cloud.voxel_size=0.005;plant.row.stems_per_row=3".into(), 1, derive_seed(5, 1)),
            (6, "cloud.voxel_size=0.005;plant.row.stems_per_row=6".into(), 0, derive_seed(5, 0)),
            (7, "cloud.voxel_size=0.005;plant.row.stems_per_row=6".into(), 1, derive_seed(5, 1)),
        ];
        assert_eq!(got, golden);
        // The literal seeds, so a change of derive_seed cannot pass silently.
        assert_eq!((cells[0].seed, cells[1].seed), (GOLDEN_SEED_0, GOLDEN_SEED_1));
        assert_eq!(cells[6].scenario.plant.row.stems_per_row, crate::plant::CountSpan(6, 6));
        assert_eq!(cells[6].scenario.cloud.voxel_size, 0.005);
    }

    #[test]
    fn bad_axes_are_refused_naming_the_key() {
        for (axes, needle) in [
            ("\"plant.stems\" = [3, 6]\n", "plant.stems"),
            ("\"plant.row.stems_per_row\" = []\n", "empty"),
            ("\"plant.row.stems_per_row\" = [\"many\"]\n", "plant.row.stems_per_row"),
            ("\"cloud.voxel_size\" = 0.004\n", "list"),
            ("\"seed\" = [1, 2]\n", "seed"),
            ("\"cloud.voxel_size\" = [-1.0]\n", "cloud.voxel_size"),
        ] {
            let s = parse_scenario(&format!("{BASE}[sweep]\n{axes}"), "t.toml").unwrap();
            let e = expand_cells(&s).unwrap_err().to_string();
            assert!(e.contains(needle), "{axes:?} -> {e}");
        }
        let e = parse_scenario(&format!("{BASE}pushh = 1\n"), "t.toml").unwrap_err().to_string();
        assert!(e.contains("pushh") && e.contains("t.toml"), "{e}");
        let e =
            parse_scenario("name = \"t\"\nseed = \"x\"\nrankers = [\"random\"]\n", "t.toml").unwrap_err().to_string();
        assert!(e.contains("seed"), "{e}");
    }
}
