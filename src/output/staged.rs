//! An output directory as a unit: a run writes into a fresh directory beside the target and
//! publishes it by renaming, so a reader sees the old set of files or the new set, never a
//! mix. A lock file beside the target refuses a second writer; what a killed run leaves
//! (its lock, its unpublished directory, a directory moved aside) is recognised by name and
//! removed by the next run into the same place.
//!
//! Names beside the target `DIR`: `.DIR.servodyn-lock` (the writer's process id),
//! `.DIR.servodyn-new-PID` (the unpublished results), `.DIR.servodyn-old-PID` (the previous
//! results while the new ones are put in place).

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Why an output directory cannot be used or published.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct OutputError(pub String);

/// A staged output directory: write into [`Staged::dir`], then [`Staged::publish`]. Dropped
/// unpublished, it removes its files and its lock.
#[derive(Debug)]
pub struct Staged {
    target: PathBuf,
    staging: PathBuf,
    lock: PathBuf,
    published: bool,
}

/// The place beside `target` for a name with this `tag` (and process id).
fn beside(target: &Path, tag: &str) -> PathBuf {
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    target.with_file_name(format!(".{name}.servodyn-{tag}"))
}

/// Whether process `pid` is a live servodyn (a lock held by anything else is stale).
fn live_writer(pid: u32) -> bool {
    fs::read(format!("/proc/{pid}/cmdline"))
        .is_ok_and(|c| String::from_utf8_lossy(&c).contains("servodyn"))
}

/// Creates `lock` holding this process's id, atomically: the id is written to a file of its
/// own (`LOCK-PID`) first and hard-linked into place, so that no reader ever sees a lock
/// without its id (an empty lock read as stale would let a second writer in). Where the file
/// system has no hard links, the lock is created and written in two steps.
fn create_lock(lock: &Path) -> std::io::Result<()> {
    let pid = std::process::id();
    let own = PathBuf::from(format!("{}-{pid}", lock.display()));
    let linked = (|| {
        let mut f = fs::File::create(&own)?;
        writeln!(f, "{pid}")?;
        f.sync_all()?;
        fs::hard_link(&own, lock)
    })();
    let _ = fs::remove_file(&own);
    match linked {
        Err(e) if e.kind() != std::io::ErrorKind::AlreadyExists => {
            let mut f = fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(lock)?;
            writeln!(f, "{pid}")
        }
        other => other,
    }
}

/// Takes the lock file, replacing a stale one once.
fn take_lock(lock: &Path, target: &Path) -> Result<(), OutputError> {
    for _ in 0..2 {
        match create_lock(lock) {
            Ok(()) => return Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                let holder = fs::read_to_string(lock).unwrap_or_default();
                match holder.trim().parse::<u32>() {
                    Ok(pid) if live_writer(pid) => {
                        return Err(OutputError(format!(
                            "{}: another servodyn (process {pid}) is writing there; wait for it or choose another --out",
                            target.display()
                        )));
                    }
                    _ => {
                        let _ = fs::remove_file(lock);
                    }
                }
            }
            Err(e) => {
                return Err(OutputError(format!(
                    "{}: cannot write there ({e}); choose another --out",
                    target.display()
                )));
            }
        }
    }
    Err(OutputError(format!(
        "{}: cannot take the lock {}",
        target.display(),
        lock.display()
    )))
}

/// Removes what killed runs into `target` left beside it (the caller holds the lock).
fn remove_leftovers(target: &Path) {
    let prefix = beside(target, "");
    let (Some(parent), Some(prefix)) = (
        prefix.parent(),
        prefix.file_name().map(|p| p.to_string_lossy().into_owned()),
    ) else {
        return;
    };
    let Ok(entries) = fs::read_dir(if parent.as_os_str().is_empty() {
        Path::new(".")
    } else {
        parent
    }) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with(&format!("{prefix}new-")) || name.starts_with(&format!("{prefix}old-"))
        {
            let _ = fs::remove_dir_all(e.path());
        }
    }
}

impl Staged {
    /// Prepares `target`: its parent is created, the lock taken, leftovers of killed runs
    /// removed, an occupied target refused unless `force`, and the staging directory created
    /// (so that a place that cannot be written fails before any computation).
    pub fn begin(target: &Path, force: bool) -> Result<Staged, OutputError> {
        let fail = |m: String| OutputError(format!("{}: {m}", target.display()));
        if let Some(parent) = target.parent().filter(|p| !p.as_os_str().is_empty()) {
            fs::create_dir_all(parent)
                .map_err(|e| fail(format!("cannot create its parent directory ({e})")))?;
        }
        if target.exists() && !target.is_dir() {
            return Err(fail(
                "is a file, not a directory: choose another --out".into(),
            ));
        }
        let occupied = fs::read_dir(target).is_ok_and(|mut e| e.next().is_some());
        if occupied && !force {
            return Err(fail(
                "already exists and is not empty: choose another --out, or give --force to replace it".into(),
            ));
        }
        let lock = beside(target, "lock");
        take_lock(&lock, target)?;
        let staged = Staged {
            target: target.to_path_buf(),
            staging: beside(target, &format!("new-{}", std::process::id())),
            lock,
            published: false,
        };
        remove_leftovers(target);
        fs::create_dir(&staged.staging)
            .map_err(|e| fail(format!("cannot write there ({e}); choose another --out")))?;
        Ok(staged)
    }

    /// Where the results go until they are published.
    pub fn dir(&self) -> &Path {
        &self.staging
    }

    /// Puts the staged results in place of the target: an existing target is moved aside
    /// first and removed only after the new one is in place.
    pub fn publish(mut self) -> Result<(), OutputError> {
        let fail = |m: String| OutputError(format!("{}: {m}", self.target.display()));
        let old = beside(&self.target, &format!("old-{}", std::process::id()));
        let had_old = self.target.exists();
        if had_old {
            fs::rename(&self.target, &old)
                .map_err(|e| fail(format!("cannot move the previous results aside ({e})")))?;
        }
        if let Err(e) = fs::rename(&self.staging, &self.target) {
            if had_old {
                let _ = fs::rename(&old, &self.target);
            }
            return Err(fail(format!("cannot put the results in place ({e})")));
        }
        self.published = true;
        if had_old {
            let _ = fs::remove_dir_all(&old);
        }
        if let Some(parent) = self.target.parent().filter(|p| !p.as_os_str().is_empty()) {
            // The renames reach the disk with the directory.
            let _ = fs::File::open(parent).and_then(|d| d.sync_all());
        }
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.published {
            let _ = fs::remove_dir_all(&self.staging);
        }
        let _ = fs::remove_file(&self.lock);
    }
}
