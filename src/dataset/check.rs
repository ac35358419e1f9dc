//! Dataset integrity: per-scene completion markers with file sizes and SHA-256 digests, the
//! cheap check every reader runs (presence and sizes, [`check_sizes`]) and the full one of
//! `sgdor check DIR` ([`check_dataset`]: schema, cross-file consistency, digests).
//!
//! `generate` writes a scene's three files, then its marker `scenes/NNNNN/done.json` (a
//! [`SceneRecord`]); when every scene is done it rewrites `manifest.json` with every record in
//! `scene_files`. Formats in docs/design.md#dataset-integrity.

use super::canopy::{CANOPY_CSV, read_canopy_csv};
use super::manifest::{MANIFEST_FORMAT, MANIFEST_FORMAT_V1, Manifest, read_manifest_unchecked};
use super::scene_file::{load_scene, read_labels, scene_dir_name};
use crate::occlusion::LabelVariant;
use crate::util::is_temp_name;
use crate::util::lock::LOCK_FILE;
use anyhow::{Context, Result, bail};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::Path;

/// Name of a scene's completion marker.
pub const SCENE_MARKER: &str = "done.json";

/// The files `generate` writes per scene, in writing order (the marker comes after them).
pub const SCENE_FILES: [&str; 3] = ["cloud.ply", "meshes.ply", "scene.json"];

/// One file's size and digest.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileRecord {
    /// File name inside the scene folder.
    pub name: String,
    /// Size in bytes.
    pub bytes: u64,
    /// SHA-256 of the contents, lower-case hex.
    pub sha256: String,
}

impl FileRecord {
    /// The record of `bytes` stored as `name`.
    pub fn of(name: &str, bytes: &[u8]) -> Self {
        Self { name: name.to_string(), bytes: bytes.len() as u64, sha256: sha256_hex(bytes) }
    }
}

/// A finished scene: its index and the record of each of its files ([`SCENE_FILES`]).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneRecord {
    /// Scene index.
    pub scene: u32,
    /// One record per file of [`SCENE_FILES`], in that order.
    pub files: Vec<FileRecord>,
}

/// SHA-256 of `bytes`, lower-case hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

/// Reads a scene folder's marker; `None` when it has none.
pub fn read_marker(scene_dir: &Path) -> Result<Option<SceneRecord>> {
    let path = scene_dir.join(SCENE_MARKER);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(e).with_context(|| format!("{}: cannot read", path.display())),
    };
    serde_json::from_str(&text).map(Some).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

/// Checks one scene folder against its record: every file present with its recorded size, and
/// with `digests` also its recorded SHA-256. The error names the file.
pub fn verify_scene(scene_dir: &Path, record: &SceneRecord, digests: bool) -> Result<()> {
    if record.files.iter().map(|f| f.name.as_str()).ne(SCENE_FILES) {
        bail!("{}: field `files`: expected {SCENE_FILES:?}", scene_dir.join(SCENE_MARKER).display());
    }
    for f in &record.files {
        let path = scene_dir.join(&f.name);
        let len = std::fs::metadata(&path)
            .with_context(|| {
                format!("{}: missing (the dataset is damaged; `sgdor generate --resume` remakes it)", path.display())
            })?
            .len();
        if len != f.bytes {
            bail!(
                "{}: {len} bytes, recorded {} (truncated or changed since it was written; `sgdor generate --resume` remakes it)",
                path.display(),
                f.bytes
            );
        }
        if digests {
            let bytes = std::fs::read(&path).with_context(|| format!("{}: cannot read", path.display()))?;
            if sha256_hex(&bytes) != f.sha256 {
                bail!(
                    "{}: SHA-256 differs from the recorded one (changed since it was written; `sgdor generate --resume` remakes it)",
                    path.display()
                );
            }
        }
    }
    Ok(())
}

/// The cheap check every reader of a dataset runs: a dataset of the current format must be
/// complete (its manifest lists every scene's files) and every listed file present with its
/// recorded size. A dataset of the older format (`sgdor-dataset/1`, no records) passes.
pub fn check_sizes(dir: &Path, m: &Manifest) -> Result<()> {
    if m.format == MANIFEST_FORMAT_V1 {
        return Ok(());
    }
    let path = dir.join("manifest.json");
    if m.scene_files.len() != m.scenes as usize {
        bail!(
            "{}: the dataset is incomplete ({} of {} scenes recorded; generate was interrupted?): finish it with `sgdor generate --resume` and the same settings",
            path.display(),
            m.scene_files.len(),
            m.scenes
        );
    }
    for (i, r) in m.scene_files.iter().enumerate() {
        if r.scene as usize != i {
            bail!("{}: field `scene_files[{i}].scene`: expected {i}, found {}", path.display(), r.scene);
        }
        verify_scene(&dir.join("scenes").join(scene_dir_name(r.scene)), r, false)?;
    }
    Ok(())
}

/// What `sgdor check` found.
#[derive(Clone, Debug, Default)]
pub struct CheckReport {
    /// Scenes verified.
    pub scenes: u32,
    /// Files whose digest was verified.
    pub files_hashed: u64,
    /// Bytes hashed.
    pub bytes_hashed: u64,
    /// Label files (`labels_NAME.json`) read and checked.
    pub label_files: u64,
    /// One line per problem, naming the file.
    pub problems: Vec<String>,
}

impl CheckReport {
    /// The report as printed: one line per problem, then a summary line.
    pub fn render(&self, dir: &Path) -> String {
        let mut s = String::new();
        for p in &self.problems {
            s += &format!("problem: {p}\n");
        }
        s += &format!(
            "{}: {} scenes, {} files hashed ({:.1} MB), {} label files read: {}\n",
            dir.display(),
            self.scenes,
            self.files_hashed,
            self.bytes_hashed as f64 / 1e6,
            self.label_files,
            if self.problems.is_empty() { "ok".to_string() } else { format!("{} problems", self.problems.len()) }
        );
        s
    }
}

/// Verifies a whole dataset: the manifest (schema, format tag, split), every scene's marker
/// against the manifest's record, every file's size and SHA-256, every scene read back (schema
/// and cross-file consistency of `scene.json`, `cloud.ply`, `meshes.ply`), every label file
/// present, `canopy.csv`, and no stray or temp files. Problems are collected, not fatal; an
/// unreadable manifest is an error.
pub fn check_dataset(dir: &Path) -> Result<CheckReport> {
    let m = read_manifest_unchecked(dir)?;
    let mut report = CheckReport { scenes: m.scenes, ..Default::default() };
    let manifest_path = dir.join("manifest.json");
    if m.format == MANIFEST_FORMAT_V1 {
        report.problems.push(format!(
            "{}: format {MANIFEST_FORMAT_V1} records no file digests (only the files' contents are checked); regenerate to get {MANIFEST_FORMAT}",
            manifest_path.display()
        ));
    } else if m.scene_files.len() != m.scenes as usize {
        report.problems.push(format!(
            "{}: {} of {} scenes recorded (incomplete: `sgdor generate --resume`)",
            manifest_path.display(),
            m.scene_files.len(),
            m.scenes
        ));
    }
    let mut split: Vec<u32> = m.split.train.iter().chain(&m.split.val).copied().collect();
    split.sort_unstable();
    if split != (0..m.scenes).collect::<Vec<_>>() {
        report.problems.push(format!(
            "{}: field `split`: train and val together are not every scene 0..{} exactly once",
            manifest_path.display(),
            m.scenes
        ));
    }
    let per_scene: Vec<(Vec<String>, u64, u64, u64)> =
        (0..m.scenes).into_par_iter().map(|i| check_scene(dir, &m, i)).collect();
    for (p, files, bytes, labels) in per_scene {
        report.problems.extend(p.into_iter().map(|l| l.split_whitespace().collect::<Vec<_>>().join(" ")));
        report.files_hashed += files;
        report.bytes_hashed += bytes;
        report.label_files += labels;
    }
    match read_canopy_csv(&dir.join(CANOPY_CSV)) {
        Ok(rows) if rows.len() == m.scenes as usize + 1 => {}
        Ok(rows) => report.problems.push(format!(
            "{}: {} rows, expected {} (one per scene and the mean)",
            dir.join(CANOPY_CSV).display(),
            rows.len(),
            m.scenes + 1
        )),
        Err(e) => report.problems.push(format!("{e:#}")),
    }
    report
        .problems
        .extend(stray_entries(dir, &|n| matches!(n, "manifest.json" | "scenes" | CANOPY_CSV) || n == LOCK_FILE));
    let scenes = dir.join("scenes");
    report.problems.extend(stray_entries(&scenes, &|n| {
        n.len() == 5 && n.bytes().all(|b| b.is_ascii_digit()) && n.parse::<u32>().is_ok_and(|i| i < m.scenes)
    }));
    Ok(report)
}

/// Entries of `dir` that `expected` does not name, and temp files, as problems.
fn stray_entries(dir: &Path, expected: &dyn Fn(&str) -> bool) -> Vec<String> {
    let Ok(rd) = std::fs::read_dir(dir) else { return Vec::new() };
    let mut out: Vec<String> = rd
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let p = e.path().display().to_string();
            if is_temp_name(&name) {
                Some(format!("{p}: temp file of an interrupted run (the next generate --resume removes it)"))
            } else if !expected(&name) {
                Some(format!("{p}: not part of an sgdor dataset"))
            } else {
                None
            }
        })
        .collect();
    out.sort();
    out
}

/// Problems of one scene, files hashed, bytes hashed, label files read.
fn check_scene(dir: &Path, m: &Manifest, i: u32) -> (Vec<String>, u64, u64, u64) {
    let sdir = dir.join("scenes").join(scene_dir_name(i));
    let mut problems = Vec::new();
    let (mut files, mut bytes, mut labels) = (0, 0, 0);
    if !sdir.is_dir() {
        return (vec![format!("{}: missing", sdir.display())], 0, 0, 0);
    }
    if m.format != MANIFEST_FORMAT_V1 {
        match read_marker(&sdir) {
            Ok(None) => {
                problems.push(format!("{}: missing (the scene never finished)", sdir.join(SCENE_MARKER).display()))
            }
            Ok(Some(r)) => {
                if r.scene != i {
                    problems.push(format!(
                        "{}: field `scene`: expected {i}, found {}",
                        sdir.join(SCENE_MARKER).display(),
                        r.scene
                    ));
                }
                if let Some(rec) = m.scene_files.get(i as usize)
                    && *rec != r
                {
                    problems.push(format!(
                        "{}: differs from the record in manifest.json `scene_files[{i}]`",
                        sdir.join(SCENE_MARKER).display()
                    ));
                }
                match verify_scene(&sdir, &r, true) {
                    Ok(()) => {
                        files += r.files.len() as u64;
                        bytes += r.files.iter().map(|f| f.bytes).sum::<u64>();
                    }
                    Err(e) => problems.push(format!("{e:#}")),
                }
            }
            Err(e) => problems.push(format!("{e:#}")),
        }
    }
    match load_scene(&sdir) {
        Ok(loaded) => {
            if loaded.file.index != i {
                problems.push(format!(
                    "{}: field `index`: expected {i}, found {}",
                    sdir.join("scene.json").display(),
                    loaded.file.index
                ));
            }
            if loaded.file.seed != m.scene_seed(i) {
                problems.push(format!(
                    "{}: field `seed`: expected {} (from the manifest), found {}",
                    sdir.join("scene.json").display(),
                    m.scene_seed(i),
                    loaded.file.seed
                ));
            }
            if m.labels && loaded.file.labels.is_none() {
                problems.push(format!(
                    "{}: field `labels`: missing (the manifest says labelled)",
                    sdir.join("scene.json").display()
                ));
            }
            for v in LabelVariant::ALL {
                let path = sdir.join(v.file_name());
                if path.is_file() {
                    labels += 1;
                    if let Err(e) = read_labels(&sdir, &loaded.file, v) {
                        problems.push(format!("{e:#}"));
                    }
                }
            }
        }
        Err(e) => problems.push(format!("{e:#}")),
    }
    for e in std::fs::read_dir(&sdir).into_iter().flatten().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if is_temp_name(&name) {
            problems.push(format!("{}: temp file of an interrupted run", e.path().display()));
        }
    }
    (problems, files, bytes, labels)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn digests_are_sha256() {
        assert_eq!(sha256_hex(b"abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    }

    #[test]
    fn a_scene_is_verified_by_size_then_digest() {
        let t = tempfile::tempdir().unwrap();
        let files: Vec<FileRecord> = SCENE_FILES
            .iter()
            .map(|n| {
                std::fs::write(t.path().join(n), n.as_bytes()).unwrap();
                FileRecord::of(n, n.as_bytes())
            })
            .collect();
        let r = SceneRecord { scene: 0, files };
        verify_scene(t.path(), &r, true).unwrap();
        std::fs::write(t.path().join("cloud.ply"), b"CLOUD.PLY").unwrap();
        verify_scene(t.path(), &r, false).unwrap();
        let e = verify_scene(t.path(), &r, true).unwrap_err().to_string();
        assert!(e.contains("cloud.ply: SHA-256"), "{e}");
        std::fs::write(t.path().join("meshes.ply"), b"m").unwrap();
        let e = verify_scene(t.path(), &r, false).unwrap_err().to_string();
        assert!(e.contains("meshes.ply: 1 bytes, recorded 10"), "{e}");
        std::fs::remove_file(t.path().join("scene.json")).unwrap();
        std::fs::write(t.path().join("meshes.ply"), b"meshes.ply").unwrap();
        let e = verify_scene(t.path(), &r, false).unwrap_err().to_string();
        assert!(e.contains("scene.json: missing"), "{e}");
    }
}
