//! Advisory locks on output folders: one writer per folder at a time.
//!
//! A writer holds an exclusive `flock` on `DIR/.sgdor.lock` (std's [`File::try_lock`]) for as long
//! as it writes there; the file holds the writer's pid so a second writer can be told who is in the
//! way. The lock dies with its process (even under `kill -9`), so a stale file left by a killed run
//! never blocks the next one; a clean release removes the file, so a finished folder holds only its
//! outputs.

use anyhow::{Context, Result, bail};
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

/// Name of the lock file inside a locked folder.
pub const LOCK_FILE: &str = ".sgdor.lock";

/// An exclusive lock on an output folder, released (and its file removed) on drop.
#[derive(Debug)]
pub struct FolderLock {
    path: PathBuf,
    dir: PathBuf,
    created: bool,
    _file: File,
}

impl FolderLock {
    /// Locks `dir` (created if missing) or fails with one line naming the folder and the pid
    /// of the process that holds it.
    pub fn acquire(dir: &Path) -> Result<Self> {
        if dir.exists() && !dir.is_dir() {
            bail!("{}: exists and is not a folder", dir.display());
        }
        let created = !dir.exists();
        std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
        let path = dir.join(LOCK_FILE);
        // The holder before us removes the file on release: if it did so between our open and our
        // lock, we hold a lock on a file nobody else will see; open the new one and try again.
        for _ in 0..16 {
            let mut file = OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .with_context(|| format!("{}: cannot create the lock file", path.display()))?;
            match file.try_lock() {
                Ok(()) => {}
                Err(TryLockError::WouldBlock) => {
                    let mut text = String::new();
                    let _ = file.read_to_string(&mut text);
                    let pid = text.trim();
                    let holder =
                        if pid.is_empty() { "another sgdor process".to_string() } else { format!("pid {pid}") };
                    bail!(
                        "{}: another sgdor run is writing here ({holder}); wait for it to finish or use another folder",
                        dir.display()
                    );
                }
                Err(TryLockError::Error(e)) => {
                    return Err(e).with_context(|| format!("{}: cannot lock", path.display()));
                }
            }
            if !same_file(&file, &path) {
                continue;
            }
            file.set_len(0)
                .and_then(|()| writeln!(file, "{}", std::process::id()))
                .and_then(|()| file.flush())
                .with_context(|| format!("{}: cannot write", path.display()))?;
            return Ok(Self { path, dir: dir.to_path_buf(), created, _file: file });
        }
        bail!("{}: cannot lock (the lock file keeps changing)", path.display())
    }

    /// The locked folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        // Removed while still locked, so no other process can lock this file afterwards.
        let _ = std::fs::remove_file(&self.path);
        if self.created {
            // A run that refused before writing leaves no empty folder behind (fails when not empty).
            let _ = std::fs::remove_dir(&self.dir);
        }
    }
}

#[cfg(unix)]
fn same_file(file: &File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (file.metadata(), std::fs::metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
fn same_file(_file: &File, path: &Path) -> bool {
    path.is_file()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_is_refused_naming_folder_and_pid_and_release_removes_the_file() {
        let t = tempfile::tempdir().unwrap();
        let dir = t.path().join("out");
        let a = FolderLock::acquire(&dir).unwrap();
        assert!(dir.join(LOCK_FILE).is_file());
        let e = FolderLock::acquire(&dir).unwrap_err().to_string();
        assert!(e.contains(&dir.display().to_string()) && e.contains(&format!("pid {}", std::process::id())), "{e}");
        std::fs::write(dir.join("x"), b"1").unwrap();
        drop(a);
        assert!(!dir.join(LOCK_FILE).exists());
        let _b = FolderLock::acquire(&dir).unwrap();
    }

    #[test]
    fn a_refused_run_leaves_no_folder_it_created() {
        let t = tempfile::tempdir().unwrap();
        let dir = t.path().join("new");
        drop(FolderLock::acquire(&dir).unwrap());
        assert!(!dir.exists());
        let file = t.path().join("f");
        std::fs::write(&file, b"").unwrap();
        assert!(FolderLock::acquire(&file).unwrap_err().to_string().contains("not a folder"));
    }

    #[test]
    fn a_stale_lock_file_from_a_killed_run_does_not_block() {
        let t = tempfile::tempdir().unwrap();
        std::fs::write(t.path().join(LOCK_FILE), b"999999\n").unwrap();
        let l = FolderLock::acquire(t.path()).unwrap();
        assert_eq!(std::fs::read_to_string(t.path().join(LOCK_FILE)).unwrap(), format!("{}\n", std::process::id()));
        drop(l);
        assert!(!t.path().join(LOCK_FILE).exists());
    }
}
