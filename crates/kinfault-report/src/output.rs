//! Output folders written whole or not at all.
//!
//! A run prepares its `--out` folder before it computes anything ([`OutputDir::prepare`]):
//! it refuses a folder with content kinfault did not write (only an empty folder, or one that
//! carries the [`MARKER`] file of an earlier run, may be replaced), takes a lock file beside it
//! so that a second run into the same folder refuses instead of mixing files, removes what
//! killed runs left behind, and creates a fresh temporary folder beside it — which also proves
//! the place writable before 90 s of computation. [`OutputDir::commit`] writes every file into
//! the temporary folder and swaps it into place: `renameat2(RENAME_EXCHANGE)` exchanges the
//! two folders in one step on Linux filesystems that support it, so a reader sees the old
//! folder or the new one, never a mix or nothing; elsewhere the old folder is first renamed
//! aside (a moment without the folder, never a mix). The previous contents are replaced, not
//! merged. Dropping an `OutputDir` that was not committed (an error, a cancelled run) removes
//! the temporary folder and the lock.

use kinfault::error::{Error, Result};
use std::path::{Path, PathBuf};

/// The file every kinfault output folder carries: a folder with it may be replaced by a run.
pub const MARKER: &str = ".kinfault-output";

/// A prepared output folder: the lock is held and the temporary folder exists.
#[derive(Debug)]
pub struct OutputDir {
    target: PathBuf,
    tmp: PathBuf,
    lock: PathBuf,
    committed: bool,
}

fn write_err(path: &Path, source: std::io::Error) -> Error {
    Error::Write { path: path.to_path_buf(), source }
}

fn refuse(dir: &Path, reason: &str) -> Error {
    Error::invalid("output folder", "path", format!("`{}`", dir.display()), reason)
}

/// Whether process `pid` is alive (a lock or a temporary folder of a dead one is stale).
fn alive(pid: u32) -> bool {
    Path::new("/proc").join(pid.to_string()).exists() || !Path::new("/proc/self").exists()
}

impl OutputDir {
    /// Checks `dir`, takes its lock, clears what killed runs left and creates the temporary
    /// folder the run will write into.
    pub fn prepare(dir: &Path) -> Result<OutputDir> {
        if dir.as_os_str().is_empty() {
            return Err(refuse(dir, "give a folder name"));
        }
        let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).filter(|n| n != "." && n != "..");
        let Some(name) = name else { return Err(refuse(dir, "name a folder of its own, not `.` or `..`")) };
        let parent = dir.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        if std::env::var_os("HOME").is_some_and(|h| Path::new(&h) == dir) || dir == Path::new("/") {
            return Err(refuse(dir, "refusing to replace a home or root folder"));
        }
        if dir.exists() {
            if !dir.is_dir() {
                return Err(refuse(dir, "exists and is not a folder"));
            }
            let mut entries = std::fs::read_dir(dir).map_err(|e| Error::Io { path: dir.to_path_buf(), source: e })?;
            let empty = entries.next().is_none();
            if !empty && !dir.join(MARKER).exists() {
                return Err(refuse(dir, "holds files kinfault did not write; choose another folder or empty it"));
            }
        }
        std::fs::create_dir_all(parent).map_err(|e| write_err(parent, e))?;
        let lock = parent.join(format!(".{name}.kinfault-lock"));
        take_lock(&lock, dir)?;
        clear_leftovers(parent, &name);
        let tmp = parent.join(format!(".{name}.kinfault-tmp{}", std::process::id()));
        let out = OutputDir { target: dir.to_path_buf(), tmp: tmp.clone(), lock, committed: false };
        std::fs::create_dir(&tmp).map_err(|e| write_err(&tmp, e))?;
        Ok(out)
    }

    /// The folder the files will end up in.
    pub fn path(&self) -> &Path {
        &self.target
    }

    /// Writes `files` (name, contents) and swaps the new folder into place.
    pub fn commit(mut self, files: impl IntoIterator<Item = (String, String)>) -> Result<Vec<PathBuf>> {
        let mut written = Vec::new();
        for (name, text) in files {
            let path = self.tmp.join(&name);
            std::fs::write(&path, text.as_bytes()).map_err(|e| write_err(&self.target.join(&name), e))?;
            written.push(self.target.join(name));
        }
        let marker = self.tmp.join(MARKER);
        std::fs::write(&marker, "written by kinfault; a later run may replace this folder whole\n").map_err(|e| write_err(&marker, e))?;
        swap(&self.tmp, &self.target)?;
        // After an exchange the old folder is at `tmp`; after a plain rename nothing is.
        let _ = std::fs::remove_dir_all(&self.tmp);
        self.committed = true;
        Ok(written)
    }
}

impl Drop for OutputDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.tmp);
        }
        let _ = std::fs::remove_file(&self.lock);
    }
}

/// Creates the lock file (with this process's id), or refuses while a live run holds it.
fn take_lock(lock: &Path, dir: &Path) -> Result<()> {
    for _ in 0..2 {
        match std::fs::OpenOptions::new().write(true).create_new(true).open(lock) {
            Ok(mut f) => {
                use std::io::Write;
                let _ = writeln!(f, "{}", std::process::id());
                return Ok(());
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                let holder = std::fs::read_to_string(lock).ok().and_then(|t| t.trim().parse::<u32>().ok());
                match holder {
                    Some(pid) if alive(pid) => {
                        return Err(refuse(dir, &format!("another kinfault run (process {pid}) is writing it; wait for it to finish")))
                    }
                    // A killed run's lock (or one being written this instant): take it over.
                    _ => {
                        let _ = std::fs::remove_file(lock);
                    }
                }
            }
            Err(e) => return Err(write_err(lock, e)),
        }
    }
    Err(refuse(dir, "its lock file could not be taken"))
}

/// Removes the temporary folders of killed runs into the same folder.
fn clear_leftovers(parent: &Path, name: &str) {
    let prefix = format!(".{name}.kinfault-tmp");
    let Ok(entries) = std::fs::read_dir(parent) else { return };
    for e in entries.flatten() {
        let file = e.file_name().to_string_lossy().into_owned();
        if let Some(pid) = file.strip_prefix(&prefix).and_then(|p| p.parse::<u32>().ok()) {
            if !alive(pid) || pid == std::process::id() {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
    }
}

/// Puts `new` at `target`, exchanging the two when `target` exists.
fn swap(new: &Path, target: &Path) -> Result<()> {
    if !target.exists() {
        return std::fs::rename(new, target).map_err(|e| write_err(target, e));
    }
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::ffi::OsStrExt;
        let c = |p: &Path| std::ffi::CString::new(p.as_os_str().as_bytes()).map_err(|_| refuse(target, "the path holds a NUL byte"));
        let (a, b) = (c(new)?, c(target)?);
        // SAFETY: both are valid NUL-terminated paths; the call only reads them.
        let r = unsafe { libc::renameat2(libc::AT_FDCWD, a.as_ptr(), libc::AT_FDCWD, b.as_ptr(), libc::RENAME_EXCHANGE) };
        if r == 0 {
            return Ok(());
        }
    }
    // No atomic exchange here: move the old folder aside, then the new one in.
    let aside = new.with_extension("old");
    std::fs::rename(target, &aside).map_err(|e| write_err(target, e))?;
    std::fs::rename(new, target).map_err(|e| write_err(target, e))?;
    std::fs::remove_dir_all(&aside).map_err(|e| write_err(&aside, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("kinfault-out-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn files(names: &[&str]) -> Vec<(String, String)> {
        names.iter().map(|n| (n.to_string(), format!("{n}\n"))).collect()
    }

    #[test]
    fn a_second_run_replaces_the_folder_whole() {
        let root = scratch("replace");
        let out = root.join("paper");
        OutputDir::prepare(&out).unwrap().commit(files(&["results.json", "tolerance.csv"])).unwrap();
        assert!(out.join("tolerance.csv").exists() && out.join(MARKER).exists());
        OutputDir::prepare(&out).unwrap().commit(files(&["results.json"])).unwrap();
        assert!(!out.join("tolerance.csv").exists(), "a stale file must not survive");
        // Nothing is left beside the folder.
        let left: Vec<_> = std::fs::read_dir(&root).unwrap().flatten().map(|e| e.file_name()).collect();
        assert_eq!(left, vec![std::ffi::OsString::from("paper")]);
        std::fs::remove_dir_all(&root).ok();
    }

    #[test]
    fn foreign_folders_busy_folders_and_odd_names_are_refused() {
        let root = scratch("refuse");
        let theirs = root.join("theirs");
        std::fs::create_dir(&theirs).unwrap();
        std::fs::write(theirs.join("thesis.tex"), "mine").unwrap();
        let e = OutputDir::prepare(&theirs).unwrap_err().to_string();
        assert!(e.contains("did not write") && e.contains("theirs"), "{e}");
        assert!(theirs.join("thesis.tex").exists());
        for bad in ["", ".", ".."] {
            assert!(OutputDir::prepare(Path::new(bad)).is_err(), "`{bad}` must be refused");
        }
        let out = root.join("busy");
        let first = OutputDir::prepare(&out).unwrap();
        let e = OutputDir::prepare(&out).unwrap_err().to_string();
        assert!(e.contains("another kinfault run"), "{e}");
        drop(first);
        // Dropped without commit: no folder, no temporary folder, no lock.
        assert_eq!(std::fs::read_dir(&root).unwrap().flatten().count(), 1, "only `theirs` is left");
        std::fs::remove_dir_all(&root).ok();
    }

    #[test]
    fn leftovers_of_killed_runs_are_removed() {
        let root = scratch("leftover");
        // A process id that is not running (pid_max is far below u32::MAX).
        let dead = root.join(".paper.kinfault-tmp4000000000");
        std::fs::create_dir(&dead).unwrap();
        std::fs::write(root.join(".paper.kinfault-lock"), "4000000000\n").unwrap();
        OutputDir::prepare(&root.join("paper")).unwrap().commit(files(&["a.csv"])).unwrap();
        assert!(!dead.exists());
        assert!(!root.join(".paper.kinfault-lock").exists());
        std::fs::remove_dir_all(&root).ok();
    }
}
