//! Small shared helpers: fast hash maps ([`FastMap`]), atomic file writes, seed derivation, CSV files as typed rows
//! ([`csv_rows`], [`csv_fields`]), terminal tables ([`text_table`]), folder locks ([`lock`]) and
//! multi-file outputs committed together ([`staged`]).
//!
//! Every file the harness writes goes through [`write_atomic`] (or [`staged::StagedFiles`]), so an
//! interrupted run never leaves a truncated file where a finished one is expected; the temp files a
//! killed run leaves (`.NAME.PID.tmp`) are recognised by [`is_temp_name`] and removed by the next
//! run that locks the folder ([`remove_stale_temps`]).

pub mod csv_fields;
pub mod csv_rows;
pub mod lock;
pub mod staged;
pub mod text_table;

use anyhow::{Context, Result};
use std::io::Write;
use std::path::Path;

/// A hash map with foldhash's fixed-seed hasher: several times faster than the standard
/// library's SipHash on small keys (voxel indices), and the same hashes on every run. Nothing
/// may depend on its iteration order.
pub type FastMap<K, V> = std::collections::HashMap<K, V, foldhash::fast::FixedState>;

/// The set of [`FastMap`].
pub type FastSet<K> = std::collections::HashSet<K, foldhash::fast::FixedState>;

/// Writes `bytes` to `path` by writing a sibling temp file and renaming it into place.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().with_context(|| format!("{}: not a file path", path.display()))?;
    let tmp = temp_path(dir, &name.to_string_lossy());
    let result = (|| -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_data()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(e).with_context(|| format!("{}: cannot write", path.display()));
    }
    Ok(())
}

/// The sibling temp file `dir/.NAME.PID.tmp` a write of `dir/NAME` goes through.
pub(crate) fn temp_path(dir: &Path, name: &str) -> std::path::PathBuf {
    dir.join(format!(".{name}.{}.tmp", std::process::id()))
}

/// Whether a file name is one of the harness's temp files (`.NAME.PID.tmp`).
pub fn is_temp_name(name: &str) -> bool {
    let Some(stem) = name.strip_prefix('.').and_then(|n| n.strip_suffix(".tmp")) else { return false };
    stem.rsplit_once('.')
        .is_some_and(|(n, pid)| !n.is_empty() && !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit()))
}

/// Removes the temp files (see [`is_temp_name`]) directly inside `dir`, left there by a run that
/// was killed mid-write; returns how many. Call it only while holding the folder's
/// [`lock::FolderLock`], so no live writer's temp file is taken. A missing folder holds none.
pub fn remove_stale_temps(dir: &Path) -> Result<usize> {
    let Ok(entries) = std::fs::read_dir(dir) else { return Ok(0) };
    let mut n = 0;
    for e in entries {
        let e = e.with_context(|| format!("{}: cannot read", dir.display()))?;
        if e.file_name().to_str().is_some_and(is_temp_name) && e.file_type().is_ok_and(|t| t.is_file()) {
            std::fs::remove_file(e.path()).with_context(|| format!("{}: cannot remove", e.path().display()))?;
            n += 1;
        }
    }
    Ok(n)
}

/// Derives an independent 64-bit seed from a base seed and a stream index (SplitMix64 finaliser).
///
/// Scene `n` of a dataset and organ `m` of a scene each get their own stream, so any one of them can be
/// regenerated alone and the result does not depend on how work was split across threads.
pub fn derive_seed(base: u64, index: u64) -> u64 {
    let mut z = base ^ index.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_replaces_and_leaves_no_temp() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.txt");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names.len(), 1, "temp file left behind: {names:?}");
    }

    #[test]
    fn temp_names_are_recognised_and_stale_ones_removed() {
        assert!(is_temp_name(".cloud.ply.1234.tmp"));
        for n in ["cloud.ply", ".cloud.ply.tmp", ".cloud.ply.12a.tmp", "..7.tmp", "a.1.tmp"] {
            assert!(!is_temp_name(n), "{n}");
        }
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join(".a.csv.99.tmp"), b"x").unwrap();
        std::fs::write(dir.path().join("a.csv"), b"x").unwrap();
        assert_eq!(remove_stale_temps(dir.path()).unwrap(), 1);
        assert!(dir.path().join("a.csv").is_file());
        assert_eq!(remove_stale_temps(&dir.path().join("none")).unwrap(), 0);
    }

    #[test]
    fn derived_seeds_differ_per_stream() {
        let a = derive_seed(7, 0);
        let b = derive_seed(7, 1);
        let c = derive_seed(8, 0);
        assert!(a != b && a != c && b != c);
        assert_eq!(a, derive_seed(7, 0));
    }
}
