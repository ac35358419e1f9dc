//! Multi-file outputs committed together: every file is written to a temp sibling first, and only
//! when all of them are written are they renamed into place.
//!
//! A failure while staging (a bad input found late, an unwritable path) leaves the destination as
//! it was: the temp files, and any folder staging created, are removed when the
//! [`StagedFiles`] is dropped without [`StagedFiles::commit`].

use super::temp_path;
use anyhow::{Context, Result, bail};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Files written but not yet in place.
#[derive(Debug, Default)]
pub struct StagedFiles {
    /// (temp file, destination), in staging order.
    files: Vec<(PathBuf, PathBuf)>,
    /// Folders staging created, outermost first.
    created: Vec<PathBuf>,
}

impl StagedFiles {
    /// Nothing staged yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Writes `bytes` to a temp sibling of `path` (creating missing parent folders); an error
    /// when `path` is already staged (two outputs named alike would overwrite each other).
    pub fn stage(&mut self, path: &Path, bytes: &[u8]) -> Result<()> {
        let key = resolved(path);
        if self.files.iter().any(|(_, d)| resolved(d) == key) {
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
