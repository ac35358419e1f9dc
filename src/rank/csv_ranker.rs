//! `csv:PATH`: rankings produced outside sgdor (e.g. a PyTorch model).
//!
//! Two layouts are accepted, told apart by the header:
//! * long: `scene,fruit,direction,leaf,score[,union]`, one row per scored leaf;
//! * per-query: `scene,fruit,direction,leaves,scores[,union]` with `;`-separated leaf ids and
//!   scores — the layout `sgdor eval --per-query` writes, so its output feeds straight back in.
//!
//! `scene` is the scene index (`12` or `00012`), `fruit` and `leaf` organ ids, `direction` 0–17.
//! A query's `union` is the one its rows give (a blank `union` gives none; two rows giving
//! different values are an error). Candidate leaves a query does not score rank last; scored
//! leaves that are not candidates of that fruit are ignored. Rows naming a scene outside the
//! evaluated scenes, or a fruit or leaf that does not exist, a leaf scored twice for one query,
//! are errors that name the line and column.

use super::{Ranker, Ranking, SceneInput, SceneRanking, rank_each_query};
use crate::occlusion::{FruitLabels, K};
use crate::plant::OrganClass;
use anyhow::{Context, Result, bail};
use serde::Deserialize;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

struct Entry {
    line: u64,
    leaves: Vec<(u32, f64, u64)>,
    union: Option<f64>,
}

/// Rankings loaded from a CSV file.
pub struct CsvRanker {
    name: String,
    path: PathBuf,
    queries: HashMap<(u32, u32, usize), Entry>,
}

/// A row of the long layout: one scored leaf.
#[derive(Deserialize)]
struct LeafRow {
    scene: u32,
    fruit: u32,
    direction: usize,
    leaf: u32,
    score: f64,
    #[serde(default)]
    union: Option<f64>,
}

/// A row of the per-query layout (the columns of [`super::eval::PerQueryRow`] the ranker uses;
/// other columns are ignored): a query's leaves and scores, `;`-separated.
#[derive(Deserialize)]
struct QueryRow {
    scene: u32,
    fruit: u32,
    direction: usize,
    leaves: String,
    scores: String,
    #[serde(default)]
    union: Option<f64>,
}

/// A cell the csv crate could not read as its column's type, as `FILE:LINE: column `NAME`: ...`.
fn cell_error(
    shown: &str,
    line: u64,
    header: &csv::StringRecord,
    rec: &csv::StringRecord,
    e: csv::Error,
) -> anyhow::Error {
    let csv::ErrorKind::Deserialize { err, .. } = e.kind() else { return anyhow::anyhow!("{shown}:{line}: {e}") };
    let Some(i) = err.field().map(|i| i as usize) else { return anyhow::anyhow!("{shown}:{line}: {}", err.kind()) };
    let (name, v) = (header.get(i).unwrap_or("?"), rec.get(i).unwrap_or(""));
    match err.kind() {
        csv::DeserializeErrorKind::ParseInt(_) => {
            anyhow::anyhow!("{shown}:{line}: column `{name}`: `{v}` is not a non-negative integer")
        }
        csv::DeserializeErrorKind::ParseFloat(_) => {
            anyhow::anyhow!("{shown}:{line}: column `{name}`: `{v}` is not a number")
        }
        k => anyhow::anyhow!("{shown}:{line}: column `{name}`: `{v}`: {k}"),
    }
}

impl CsvRanker {
    /// Reads and parses the file; every malformed cell is an error naming its line and column.
    pub fn load(name: &str, path: &Path) -> Result<Self> {
        let shown = path.display().to_string();
        let mut rdr = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .flexible(true)
            .from_path(path)
            .with_context(|| format!("{shown}: cannot read"))?;
        let header = rdr.headers().with_context(|| format!("{shown}:1: cannot read the header"))?.clone();
        let has = |n: &str| header.iter().any(|h| h == n);
        let long = has("leaf") || has("score");
        let needed: &[&str] = if long { &["leaf", "score"] } else { &["leaves", "scores"] };
        for need in ["scene", "fruit", "direction"].iter().chain(needed) {
            if !has(need) {
                bail!("{shown}:1: missing column `{need}` (expected scene,fruit,direction,leaf,score[,union])");
            }
        }
        let mut queries: HashMap<(u32, u32, usize), Entry> = HashMap::new();
        // A per-query file of several rankers (`eval --per-query` with two `--ranker`s) would
        // otherwise mix their scores into one ranking.
        let ranker_column = header.iter().position(|h| h == "ranker");
        let mut first_ranker: Option<(String, u64)> = None;
        for rec in rdr.records() {
            let rec = rec.map_err(|e| anyhow::anyhow!("{shown}: {e}"))?;
            let line = rec.position().map(|p| p.line()).unwrap_or(0);
            if let Some(r) = ranker_column.and_then(|i| rec.get(i)) {
                match &first_ranker {
                    None => first_ranker = Some((r.to_string(), line)),
                    Some((first, at)) if first != r => bail!(
                        "{shown}:{line}: column `ranker`: `{r}` differs from `{first}` on line {at}; a csv: file holds one ranker's rows"
                    ),
                    _ => {}
                }
            }
            let bad = |e| cell_error(&shown, line, &header, &rec, e);
            let not_nan = |x: f64, n: &str| -> Result<f64> {
                if x.is_nan() {
                    bail!("{shown}:{line}: column `{n}`: `NaN` is not a number");
                }
                Ok(x)
            };
            // Both layouts share the query's key and union; the leaves differ.
            let (scene, fruit, k, union, leaves) = if long {
                let r: LeafRow = rec.deserialize(Some(&header)).map_err(bad)?;
                let score = not_nan(r.score, "score")?;
                (r.scene, r.fruit, r.direction, r.union, vec![(r.leaf, score)])
            } else {
                let r: QueryRow = rec.deserialize(Some(&header)).map_err(bad)?;
                let ls: Vec<&str> = r.leaves.split(';').filter(|x| !x.is_empty()).collect();
                let ss: Vec<&str> = r.scores.split(';').filter(|x| !x.is_empty()).collect();
                if ls.len() != ss.len() {
                    bail!("{shown}:{line}: column `scores`: {} scores for {} leaves", ss.len(), ls.len());
                }
                let mut leaves = Vec::with_capacity(ls.len());
                for (l, s) in ls.iter().zip(&ss) {
                    let leaf = l
                        .parse::<u32>()
                        .map_err(|_| anyhow::anyhow!("{shown}:{line}: column `leaves`: `{l}` is not a leaf id"))?;
                    let score = s.parse::<f64>().ok().filter(|x| !x.is_nan());
                    let score =
                        score.with_context(|| format!("{shown}:{line}: column `scores`: `{s}` is not a number"))?;
                    leaves.push((leaf, score));
                }
                (r.scene, r.fruit, r.direction, r.union, leaves)
            };
            if k >= K {
                bail!("{shown}:{line}: column `direction`: {k} is not a direction 0–{}", K - 1);
            }
            if let Some(u) = union {
                let u = not_nan(u, "union")?;
                if !(0.0..=1.0).contains(&u) {
                    bail!("{shown}:{line}: column `union`: {u} is outside [0, 1]");
                }
            }
            let entry = queries.entry((scene, fruit, k)).or_insert(Entry { line, leaves: Vec::new(), union: None });
            match (entry.union, union) {
                (Some(a), Some(b)) if a != b => bail!(
                    "{shown}:{line}: column `union`: {b} conflicts with {a} given for scene {scene} fruit {fruit} direction {k} on line {}",
                    entry.line
                ),
                (None, Some(b)) => entry.union = Some(b),
                _ => {}
            }
            for (l, s) in leaves {
                if let Some((_, _, first)) = entry.leaves.iter().find(|(x, _, _)| *x == l) {
                    bail!(
                        "{shown}:{line}: column `leaf`: leaf {l} of scene {scene} fruit {fruit} direction {k} is already scored on line {first} (one ranker per file)"
                    );
                }
                entry.leaves.push((l, s, line));
            }
        }
        Ok(Self { name: name.to_string(), path: path.to_path_buf(), queries })
    }
}

impl Ranker for CsvRanker {
    fn name(&self) -> &str {
        &self.name
    }

    fn check(&self, scenes: &[u32]) -> Result<()> {
        let outside = self.queries.iter().filter(|((s, _, _), _)| scenes.binary_search(s).is_err());
        if let Some(((scene, _, _), e)) = outside.min_by_key(|(_, e)| e.line) {
            bail!(
                "{}:{}: column `scene`: scene {scene} is not among the {} scenes evaluated (check the dataset and --split)",
                self.path.display(),
                e.line,
                scenes.len()
            );
        }
        Ok(())
    }

    /// Checks every row of the scene before ranking (so the error names the first bad line even
    /// when it is no labelled query), then ranks query by query.
    fn rank_scene(&self, input: &SceneInput<'_>) -> Result<SceneRanking> {
        let organs = &input.loaded.scene.organs;
        let class_of = |id: u32| organs.get(id as usize).map(|o| o.class);
        let mut mine: Vec<(&(u32, u32, usize), &Entry)> =
            self.queries.iter().filter(|((s, _, _), _)| *s == input.index).collect();
        mine.sort_by_key(|(_, e)| e.line);
        for ((_, fruit, _), e) in &mine {
            if class_of(*fruit) != Some(OrganClass::Fruit) {
                bail!("{}:{}: column `fruit`: scene {} has no fruit {fruit}", self.path.display(), e.line, input.index);
            }
            for (leaf, _, line) in &e.leaves {
                if class_of(*leaf) != Some(OrganClass::Leaf) {
                    bail!("{}:{line}: column `leaf`: scene {} has no leaf {leaf}", self.path.display(), input.index);
                }
            }
        }
        rank_each_query(self, input)
    }

    fn rank_query(&self, input: &SceneInput<'_>, f: &FruitLabels, k: usize) -> Result<Ranking> {
        let entry = self.queries.get(&(input.index, f.fruit, k));
        let scored: HashMap<u32, f64> =
            entry.map(|e| e.leaves.iter().map(|(l, s, _)| (*l, *s)).collect()).unwrap_or_default();
        Ok(Ranking {
            scores: f.candidates.iter().map(|c| scored.get(&c.leaf).copied().unwrap_or(f64::NEG_INFINITY)).collect(),
            union: entry.and_then(|e| e.union),
        })
    }
}
