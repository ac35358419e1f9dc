//! Multi-file outputs committed together: every file is written to a temp sibling first, and only
//! when all of them are written are they renamed into place.
//!
//! A failure while staging (a bad input found late, an unwritable path) leaves the destination as
//! it was: the temp files, and any folder staging created, are removed when the
//! [`StagedFiles`] is dropped without [`StagedFiles::commit`].

use super::temp_path;
use anyhow::{Context, Result, bail};
use std::collections::HashSet;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Files written but not yet in place.
#[derive(Debug, Default)]
pub struct StagedFiles {
    /// (temp file, destination), in staging order.
    files: Vec<(PathBuf, PathBuf)>,
    /// Folders staging created, outermost first.
    created: Vec<PathBuf>,
    /// Destinations, resolved ([`resolved`]), to refuse one named twice.
    keys: HashSet<PathBuf>,
}

impl StagedFiles {
    /// Nothing staged yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Writes `bytes` to a temp sibling of `path` (creating missing parent folders); an error
    /// when `path` is already staged (two outputs named alike would overwrite each other).
    pub fn stage(&mut self, path: &Path, bytes: &[u8]) -> Result<()> {
        if !self.keys.insert(resolved(path)) {
            bail!("{}: named as two different outputs", path.display());
        }
        let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        let name = path.file_name().with_context(|| format!("{}: not a file path", path.display()))?;
        self.create_dirs(dir)?;
        let tmp = temp_path(dir, &name.to_string_lossy());
        let result = (|| -> std::io::Result<()> {
            let mut f = std::fs::File::create(&tmp)?;
            f.write_all(bytes)?;
            f.sync_data()
        })();
        if let Err(e) = result {
            let _ = std::fs::remove_file(&tmp);
            return Err(e).with_context(|| format!("{}: cannot write", path.display()));
        }
        self.files.push((tmp, path.to_path_buf()));
        Ok(())
    }

    /// [`stage`](Self::stage) for a CSV that may replace an existing file: refused when the file
    /// there does not start with the header line of `bytes` (so it is not this kind of sgdor
    /// output, or one of an older layout), naming it.
    pub fn stage_csv(&mut self, path: &Path, bytes: &[u8]) -> Result<()> {
        ensure_same_header(path, bytes)?;
        self.stage(path, bytes)
    }

    fn create_dirs(&mut self, dir: &Path) -> Result<()> {
        let mut missing: Vec<&Path> =
            dir.ancestors().take_while(|a| !a.as_os_str().is_empty() && !a.exists()).collect();
        missing.reverse();
        for d in missing {
            std::fs::create_dir(d).with_context(|| format!("{}: cannot create", d.display()))?;
            self.created.push(d.to_path_buf());
        }
        Ok(())
    }

    /// Takes over the files `other` staged (so parallel workers can each stage their own and the
    /// results be committed together).
    pub fn absorb(&mut self, mut other: StagedFiles) -> Result<()> {
        for (tmp, dest) in std::mem::take(&mut other.files) {
            let key = other.keys.take(&resolved(&dest)).unwrap_or_else(|| resolved(&dest));
            if !self.keys.insert(key) {
                let _ = std::fs::remove_file(&tmp);
                bail!("{}: named as two different outputs", dest.display());
            }
            self.files.push((tmp, dest));
        }
        self.created.append(&mut other.created);
        Ok(())
    }

    /// Moves every staged file into place, in staging order.
    pub fn commit(mut self) -> Result<()> {
        let files = std::mem::take(&mut self.files);
        self.created.clear();
        for (i, (tmp, dest)) in files.iter().enumerate() {
            if let Err(e) = std::fs::rename(tmp, dest) {
                for (t, _) in &files[i..] {
                    let _ = std::fs::remove_file(t);
                }
                return Err(e).with_context(|| format!("{}: cannot write", dest.display()));
            }
        }
        Ok(())
    }
}

impl Drop for StagedFiles {
    fn drop(&mut self) {
        for (tmp, _) in &self.files {
            let _ = std::fs::remove_file(tmp);
        }
        for d in self.created.iter().rev() {
            let _ = std::fs::remove_dir(d);
        }
    }
}

/// `path` with its folder resolved (symlinks, `..`) where it exists, so two spellings of one file
/// compare equal.
pub fn resolved(path: &Path) -> PathBuf {
    if let Ok(p) = path.canonicalize() {
        return p;
    }
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    match (parent.canonicalize(), path.file_name()) {
        (Ok(p), Some(n)) => p.join(n),
        _ => std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf()),
    }
}

/// An error when `path` exists and its first line differs from that of `bytes`, the CSV about to
/// replace it.
pub fn ensure_same_header(path: &Path, bytes: &[u8]) -> Result<()> {
    if !path.exists() {
        return Ok(());
    }
    if path.is_dir() {
        bail!("{}: is a folder, not a file", path.display());
    }
    let first_line = |b: &[u8]| b.split(|&c| c == b'\n').next().map(<[u8]>::to_vec).unwrap_or_default();
    let mut head = vec![0u8; bytes.len().min(64 * 1024)];
    let n = std::fs::File::open(path)
        .and_then(|mut f| std::io::Read::read(&mut f, &mut head))
        .with_context(|| format!("{}: cannot read", path.display()))?;
    if first_line(&head[..n]) != first_line(bytes) {
        bail!(
            "{}: exists and is not this kind of sgdor CSV (its header differs); refusing to overwrite it: delete it or choose another path",
            path.display()
        );
    }
    Ok(())
}

/// An error when two output paths name one file.
pub fn ensure_distinct(a: &Path, b: &Path) -> Result<()> {
    if resolved(a) == resolved(b) {
        bail!("{}: named as two different outputs ({} and {})", b.display(), a.display(), b.display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nothing_lands_until_commit_and_an_abort_leaves_no_trace() {
        let t = tempfile::tempdir().unwrap();
        let a = t.path().join("a.csv");
        let b = t.path().join("sub/deeper/b.csv");
        std::fs::write(&a, b"old").unwrap();
        let mut s = StagedFiles::new();
        s.stage(&a, b"new").unwrap();
        s.stage(&b, b"b").unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), b"old");
        drop(s);
        assert_eq!(std::fs::read(&a).unwrap(), b"old");
        assert!(!t.path().join("sub").exists());
        assert_eq!(std::fs::read_dir(t.path()).unwrap().count(), 1);
        let mut s = StagedFiles::new();
        s.stage(&a, b"new").unwrap();
        s.stage(&b, b"b").unwrap();
        s.commit().unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), b"new");
        assert_eq!(std::fs::read(&b).unwrap(), b"b");
        assert_eq!(std::fs::read_dir(t.path()).unwrap().count(), 2);
    }

    #[test]
    fn a_csv_replaces_only_a_file_with_its_header() {
        let t = tempfile::tempdir().unwrap();
        let p = t.path().join("e.csv");
        let mut s = StagedFiles::new();
        s.stage_csv(&p, b"a,b\n1,2\n").unwrap();
        s.commit().unwrap();
        let mut s = StagedFiles::new();
        s.stage_csv(&p, b"a,b\n3,4\n").unwrap();
        s.commit().unwrap();
        std::fs::write(&p, b"my notes\n").unwrap();
        let e = StagedFiles::new().stage_csv(&p, b"a,b\n3,4\n").unwrap_err().to_string();
        assert!(e.contains("refusing to overwrite"), "{e}");
        assert_eq!(std::fs::read(&p).unwrap(), b"my notes\n");
    }

    #[test]
    fn one_file_named_twice_is_refused() {
        let t = tempfile::tempdir().unwrap();
        let a = t.path().join("e.csv");
        let b = t.path().join("x/../e.csv");
        std::fs::create_dir(t.path().join("x")).unwrap();
        assert!(ensure_distinct(&a, &b).is_err());
        assert!(ensure_distinct(&a, &t.path().join("f.csv")).is_ok());
        let mut s = StagedFiles::new();
        s.stage(&a, b"1").unwrap();
        assert!(s.stage(&b, b"2").unwrap_err().to_string().contains("two different outputs"));
    }
}
