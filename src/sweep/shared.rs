//! Datasets shared by the cells of a sweep that would generate the same one.
//!
//! Cells that differ only in what they do with their data (training, evaluation, push or
//! observation keys, e.g. the twelve `train.variant` cells of Table II) have the same plants:
//! same replicate seed, scene count, split and generator settings. Such a group generates its
//! dataset once, into `OUT/datasets/NNNN/` (NNNN: the group's first cell), and each cell's
//! `dataset/` is a tree of hard links to it (a copy where the file system refuses links). Links
//! are safe because every writer in sgdor replaces a file by a renamed temp file
//! ([`crate::util::write_atomic`], [`crate::util::staged`]), never in place: what a cell adds or
//! rewrites (another label variant, an observation) is its own. The cache goes once every cell
//! of its group in this run is finished; a killed run completes it on the next.

use super::cells::Cell;
use crate::dataset::{GenerateOptions, generate_dataset};
use crate::util::is_temp_name;
use crate::util::lock::LOCK_FILE;
use anyhow::{Context, Result};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// The groups of cells of one run that share a dataset.
#[derive(Debug, Default)]
pub struct SharedDatasets {
    /// Cell index → the index of its group's first cell (only cells in a group of two or more).
    group: HashMap<usize, usize>,
    /// Group → the cells of this run in it.
    members: HashMap<usize, Vec<usize>>,
    /// One lock per group: its first cell to run generates, the others wait and link.
    locks: HashMap<usize, Mutex<()>>,
}

/// Whether two cells generate the same dataset.
fn same_dataset(a: &Cell, b: &Cell) -> bool {
    let (s, t) = (&a.scenario, &b.scenario);
    a.seed == b.seed
        && s.scenes == t.scenes
        && s.val_fraction == t.val_fraction
        && s.plant == t.plant
        && s.cloud == t.cloud
}

impl SharedDatasets {
    /// Groups the cells of this run (`cells`, one shard's or all) by the dataset they generate.
    pub fn new(cells: &[&Cell]) -> Self {
        let mut shared = Self::default();
        let mut firsts: Vec<&Cell> = Vec::new();
        let mut of: Vec<(usize, usize)> = Vec::with_capacity(cells.len());
        for c in cells {
            let first = match firsts.iter().find(|f| same_dataset(f, c)) {
                Some(f) => f.index,
                None => {
                    firsts.push(c);
                    c.index
                }
            };
            of.push((c.index, first));
        }
        for &(cell, first) in &of {
            shared.members.entry(first).or_default().push(cell);
        }
        shared.members.retain(|_, m| m.len() > 1);
        for &(cell, first) in &of {
            if shared.members.contains_key(&first) {
                shared.group.insert(cell, first);
            }
        }
        shared.locks = shared.members.keys().map(|&g| (g, Mutex::new(()))).collect();
        shared
    }

    /// The group of `cell`, if it shares its dataset.
    pub fn group_of(&self, cell: usize) -> Option<usize> {
        self.group.get(&cell).copied()
    }

    /// Makes `generate.out` the dataset `generate` describes: generated there directly for a
    /// cell of its own, else linked to its group's cache under `out`, generated first if no
    /// cell has yet.
    pub fn make(&self, out: &Path, cell: usize, generate: &GenerateOptions) -> Result<()> {
        let Some(g) = self.group_of(cell) else {
            generate_dataset(generate)?;
            return Ok(());
        };
        // A poisoned lock means another cell of the group panicked mid-generation; the cache's
        // own completion marker still says whether it can be used.
        let _guard = self.locks[&g].lock().unwrap_or_else(|e| e.into_inner());
        let cache = cache_dir(out, g);
        let done = done_marker(out, g);
        if !done.is_file() {
            let mut opts = generate.clone();
            opts.out = cache.clone();
            // A killed run's partial cache is completed (verified scene by scene), not redone.
            opts.resume = cache.join("manifest.json").is_file();
            opts.force = !opts.resume;
            generate_dataset(&opts).with_context(|| format!("{}: shared dataset", cache.display()))?;
            crate::util::write_atomic(&done, b"")?;
        }
        link_tree(&cache, &generate.out)
    }

    /// Removes `cell`'s group cache once every cell of the group in this run is finished
    /// (`finished` says which are).
    pub fn release(&self, out: &Path, cell: usize, finished: impl Fn(usize) -> bool) -> Result<()> {
        let Some(g) = self.group_of(cell) else { return Ok(()) };
        let _guard = self.locks[&g].lock().unwrap_or_else(|e| e.into_inner());
        if !self.members[&g].iter().all(|&c| finished(c)) {
            return Ok(());
        }
        let cache = cache_dir(out, g);
        let done = done_marker(out, g);
        if done.is_file() {
            std::fs::remove_file(&done).with_context(|| format!("{}: cannot remove", done.display()))?;
        }
        if cache.is_dir() {
            std::fs::remove_dir_all(&cache).with_context(|| format!("{}: cannot remove", cache.display()))?;
        }
        let parent = out.join(CACHE_DIR);
        if std::fs::read_dir(&parent).is_ok_and(|mut rd| rd.next().is_none()) {
            std::fs::remove_dir(&parent).with_context(|| format!("{}: cannot remove", parent.display()))?;
        }
        Ok(())
    }
}

/// The folder of a sweep holding its shared datasets.
pub const CACHE_DIR: &str = "datasets";

fn cache_dir(out: &Path, group: usize) -> PathBuf {
    out.join(CACHE_DIR).join(format!("{group:04}"))
}

/// Written once a group's cache is complete.
fn done_marker(out: &Path, group: usize) -> PathBuf {
    out.join(CACHE_DIR).join(format!("{group:04}.complete"))
}

/// Recreates the tree `src` at `dst` with hard links to its files (copies where linking fails,
/// e.g. across file systems), leaving out the lock file and temp files.
fn link_tree(src: &Path, dst: &Path) -> Result<()> {
    std::fs::create_dir_all(dst).with_context(|| format!("{}: cannot create", dst.display()))?;
    let rd = std::fs::read_dir(src).with_context(|| format!("{}: cannot read", src.display()))?;
    for e in rd {
        let e = e.with_context(|| format!("{}: cannot read", src.display()))?;
        let name = e.file_name();
        if name == LOCK_FILE || name.to_str().is_some_and(is_temp_name) {
            continue;
        }
        let (from, to) = (e.path(), dst.join(&name));
        let kind = e.file_type().with_context(|| format!("{}: cannot read", from.display()))?;
        if kind.is_dir() {
            link_tree(&from, &to)?;
        } else if std::fs::hard_link(&from, &to).is_err() {
            std::fs::copy(&from, &to).with_context(|| format!("{} → {}: cannot copy", from.display(), to.display()))?;
        }
    }
    Ok(())
}
