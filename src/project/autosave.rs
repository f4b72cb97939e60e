//! Autosave and recovery: where a project's autosave file goes, the writer that keeps it up to
//! date while the document has unsaved changes, and the check at start-up for unsaved work
//! left by a crash.

use super::format::absolute;
use super::{Project, ProjectError};
use crate::atomic;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime};

/// The folder for files of unsaved projects: `$POSA_STATE_DIR` if set, else
/// `$XDG_STATE_HOME/posa`, else `~/.local/state/posa`, else `posa` in the temporary folder.
pub fn state_dir() -> PathBuf {
    let set = |name: &str| std::env::var_os(name).filter(|v| !v.is_empty()).map(PathBuf::from);
    if let Some(dir) = set("POSA_STATE_DIR") {
        return dir;
    }
    // The XDG base-directory specification ignores relative paths.
    if let Some(dir) = set("XDG_STATE_HOME").filter(|d| d.is_absolute()) {
        return dir.join("posa");
    }
    match set("HOME") {
        Some(home) => home.join(".local").join("state").join("posa"),
        None => std::env::temp_dir().join("posa"),
    }
}

/// Where a project's autosave goes: beside the project file as `NAME.autosave.json` (`NAME` the
/// file name without its last extension), or for a project never saved, in [`state_dir`] as
/// `autosave-HASH.json`, `HASH` a stable hash of the scene's absolute path.
pub fn autosave_path(project_path: Option<&Path>, scene: &Path) -> PathBuf {
    match project_path {
        Some(p) => {
            let stem = p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            p.with_file_name(format!("{stem}.autosave.json"))
        }
        None => {
            // FNV-1a: the same scene maps to the same file in every build and run.
            let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
            for &byte in absolute(scene).as_os_str().as_encoded_bytes() {
                hash = (hash ^ u64::from(byte)).wrapping_mul(0x0100_0000_01b3);
            }
            state_dir().join(format!("autosave-{hash:016x}.json"))
        }
    }
}

/// Writes a project's autosave every `interval` while it has unsaved changes.
#[derive(Debug, Clone)]
pub struct Autosave {
    /// The least time between two autosaves, and from the first unsaved change to the first.
    pub interval: Duration,
    path: PathBuf,
    /// Since when the clock runs: the first dirty check after a clean one, or the last write.
    since: Option<Instant>,
    /// What the file holds now, if this writer wrote it.
    written: Option<Vec<u8>>,
    /// Whether the last look found the file holding the document already.
    current: bool,
}

impl Autosave {
    /// An autosave writing to `path` (usually [`autosave_path`]'s).
    pub fn new(path: PathBuf, interval: Duration) -> Autosave {
        Autosave { interval, path, since: None, written: None, current: false }
    }

    /// The file it writes.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes to another file from now on (the project was saved under a new name); the old
    /// file is left alone.
    pub fn set_path(&mut self, path: PathBuf) {
        self.path = path;
        self.written = None;
        self.current = false;
    }

    /// Writes the project (atomically, with absolute paths, creating the folder) if it is
    /// `dirty` (differs from its saved file), `interval` has passed since the document became
    /// dirty or since the last autosave, and it differs from what the file already holds.
    /// Returns whether it wrote. Call it often (every frame is fine): it costs nothing until
    /// the interval has passed.
    pub fn maybe_save(
        &mut self,
        project: &Project,
        now: Instant,
        dirty: bool,
    ) -> Result<bool, ProjectError> {
        if !dirty {
            self.current = false;
            self.since = None;
            return Ok(false);
        }
        let since = *self.since.get_or_insert(now);
        if now.saturating_duration_since(since) < self.interval {
            return Ok(false);
        }
        let bytes = project.to_json(&self.path, false)?;
        if self.written.as_ref() == Some(&bytes) {
            // nothing is due until the document changes, which comes with a frame of its own
            self.current = true;
            return Ok(false);
        }
        self.current = false;
        if let Some(dir) = self.path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| ProjectError::Io {
                path: dir.to_path_buf(),
                action: "create the folder",
                source,
            })?;
        }
        atomic::write_atomic(&self.path, &bytes)?;
        self.since = Some(now);
        self.written = Some(bytes);
        Ok(true)
    }

    /// How long from `now` until [`Autosave::maybe_save`] looks again at a `dirty` document
    /// (zero when it is due); `None` while the document is clean or the file already holds it
    /// (nothing is due until it changes). An
    /// editor that draws only on input wakes itself after this long, so that an idle window
    /// still autosaves.
    pub fn due_in(&self, now: Instant, dirty: bool) -> Option<Duration> {
        if !dirty || self.current {
            return None;
        }
        let since = self.since.unwrap_or(now);
        Some(self.interval.saturating_sub(now.saturating_duration_since(since)))
    }

    /// Removes the autosave file (after a clean save, or when the user declined the recovery);
    /// a file that is not there is fine.
    pub fn discard(&mut self) -> Result<(), ProjectError> {
        self.written = None;
        self.current = false;
        remove_if_there(&self.path)
    }
}

fn remove_if_there(path: &Path) -> Result<(), ProjectError> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            Err(ProjectError::Io { path: path.to_path_buf(), action: "remove", source: e })
        }
        _ => Ok(()),
    }
}

/// An autosave found at start-up that holds unsaved work.
#[derive(Debug, Clone)]
pub struct Recovery {
    /// The autosave file.
    pub path: PathBuf,
    /// The document it holds.
    pub project: Project,
    /// When it was written.
    pub modified: SystemTime,
}

impl Recovery {
    /// Removes the autosave file (the user declined the recovery).
    pub fn discard(&self) -> Result<(), ProjectError> {
        remove_if_there(&self.path)
    }
}

/// The autosave of a project (see [`autosave_path`]) if it holds unsaved work: it exists, it is
/// newer than the project file (or there is no project file) and it reads as a valid project.
pub fn recovery(project_path: Option<&Path>, scene: &Path) -> Option<Recovery> {
    let path = autosave_path(project_path, scene);
    let modified = std::fs::metadata(&path).and_then(|m| m.modified()).ok()?;
    if let Some(saved) = project_path.and_then(|p| std::fs::metadata(p).ok()) {
        match saved.modified() {
            Ok(t) if modified > t => {}
            _ => return None,
        }
    }
    let project = Project::load(&path).ok()?;
    Some(Recovery { path, project, modified })
}
