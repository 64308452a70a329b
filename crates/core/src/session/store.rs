use super::fsutil::{create_private_dir, create_private_dir_all, create_private_file};
use super::meta::{SessionMeta, SessionStatus};
use super::writer::{SessionWriter, SyncPolicy};
use anyhow::{Context, Result, bail};
use std::fs::{File, OpenOptions};
use std::path::{Path, PathBuf};

pub struct SessionStore {
    root: PathBuf,
}

/// A session found on disk, with whether its writer is still alive.
#[derive(Debug, Clone)]
pub struct SessionInfo {
    pub dir: PathBuf,
    pub meta: SessionMeta,
    /// Marked `running` but no process holds its lock: the writer died.
    pub crashed: bool,
    /// Why `session.json` could not be read as written; `meta` then holds what could be read of
    /// it, the rest taken from the folder (see [`SessionMeta::from_damaged`]).
    pub damaged: Option<String>,
}

impl SessionInfo {
    pub fn status_name(&self) -> &'static str {
        match (self.crashed, self.damaged.is_some()) {
            (true, _) => "interrupted (not recovered)",
            (false, true) => "damaged session.json",
            (false, false) => self.meta.status.name(),
        }
    }
}

impl SessionStore {
    pub fn open(root: impl Into<PathBuf>) -> Result<Self> {
        let root = root.into();
        create_private_dir_all(&root).with_context(|| format!("creating data folder {}", root.display()))?;
        Ok(SessionStore { root })
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Creates `<root>/<subject>/<date>_<n>` with the next free `n` and opens its writer.
    pub fn create(&self, mut meta: SessionMeta, date: &str, policy: SyncPolicy) -> Result<SessionWriter> {
        if !crate::vocab::is_valid_pseudonym(&meta.start.subject) {
            bail!("subject `{}` is not a pseudonym (letters, digits, - or _)", meta.start.subject);
        }
        let subject_dir = self.root.join(&meta.start.subject);
        if !subject_dir.exists() {
            create_private_dir_all(&subject_dir).with_context(|| format!("creating {}", subject_dir.display()))?;
        }
        let (dir, name) = create_numbered_dir(&subject_dir, date)?;
        let lock_path = dir.join("session.lock");
        let lock = create_private_file(&lock_path).with_context(|| format!("creating {}", lock_path.display()))?;
        lock.try_lock().map_err(|e| anyhow::anyhow!("locking {}: {e:?}", dir.display()))?;
        meta.id = format!("{}/{name}", meta.start.subject);
        meta.status = SessionStatus::Running;
        SessionWriter::create(dir, meta, lock, policy)
    }

    /// Opens a session to be written where nothing reads it (`<root>/.staging/`), for work that
    /// must appear whole or not at all (an import). [`SessionStore::publish`] moves it into the
    /// store; dropping the [`Staged`] unpublished removes it. Folders a killed process left
    /// there are removed first: nobody holds their lock.
    pub fn create_staged(
        &self,
        mut meta: SessionMeta,
        date: &str,
        policy: SyncPolicy,
    ) -> Result<(Staged, SessionWriter)> {
        if !crate::vocab::is_valid_pseudonym(&meta.start.subject) {
            bail!("subject `{}` is not a pseudonym (letters, digits, - or _)", meta.start.subject);
        }
        let staging = self.root.join(STAGING);
        create_private_dir_all(&staging).with_context(|| format!("creating {}", staging.display()))?;
        self.clean_staging();
        let name = format!(
            "{}_{date}_{}_{}",
            meta.start.subject,
            std::process::id(),
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0)
        );
        // The folder's own lock is taken before the folder exists, so no cleaner ever sees it unlocked.
        let lock_path = staging.join(format!("{name}.lock"));
        let guard = create_private_file(&lock_path).with_context(|| format!("creating {}", lock_path.display()))?;
        guard.try_lock().map_err(|e| anyhow::anyhow!("locking {}: {e:?}", lock_path.display()))?;
        let dir = staging.join(&name);
        let staged = Staged { dir: dir.clone(), lock_path, _lock: guard, published: false };
        create_private_dir(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let session_lock = create_private_file(&dir.join("session.lock"))
            .with_context(|| format!("creating {}", dir.join("session.lock").display()))?;
        session_lock.try_lock().map_err(|e| anyhow::anyhow!("locking {}: {e:?}", dir.display()))?;
        meta.id = format!("{}/{date}_staged", meta.start.subject);
        meta.status = SessionStatus::Running;
        let writer = SessionWriter::create(dir, meta, session_lock, policy)?;
        Ok((staged, writer))
    }

    /// Moves a staged session, its writer closed, into `<root>/<subject>/<date>_<n>` with the
    /// next free `n`. `check` runs first, under the store's lock, so that a check and the move
    /// are one step for every process that publishes (two imports of one file: one is refused).
    pub fn publish(
        &self,
        mut staged: Staged,
        date: &str,
        check: impl FnOnce() -> Result<()>,
    ) -> Result<(PathBuf, String)> {
        let lock_path = self.root.join(STORE_LOCK);
        let store_lock = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&lock_path)
            .with_context(|| format!("opening {}", lock_path.display()))?;
        store_lock.lock().with_context(|| format!("locking {}", lock_path.display()))?;
        check()?;
        let meta_path = super::SessionLayout::of(&staged.dir).meta();
        let mut meta: SessionMeta = serde_json::from_slice(
            &std::fs::read(&meta_path).with_context(|| format!("reading {}", meta_path.display()))?,
        )
        .with_context(|| format!("reading {}", meta_path.display()))?;
        let subject_dir = self.root.join(&meta.start.subject);
        create_private_dir_all(&subject_dir).with_context(|| format!("creating {}", subject_dir.display()))?;
        let mut n = next_index(&subject_dir, date)?;
        loop {
            let name = format!("{date}_{n}");
            let target = subject_dir.join(&name);
            meta.id = format!("{}/{name}", meta.start.subject);
            super::fsutil::write_atomic(&meta_path, &serde_json::to_vec_pretty(&meta)?)
                .with_context(|| format!("writing {}", meta_path.display()))?;
            match super::fsutil::rename_dir_no_replace(&staged.dir, &target) {
                Ok(()) => {
                    staged.published = true;
                    super::fsutil::sync_dir(&subject_dir)?;
                    super::fsutil::sync_dir(&self.root.join(STAGING))?;
                    return Ok((target, meta.id));
                }
                // A live session took the number since the scan: the next one.
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    n = n.checked_add(1).with_context(|| format!("{}: no folder number left", subject_dir.display()))?
                }
                Err(e) => {
                    return Err(e).with_context(|| format!("moving {} to {}", staged.dir.display(), target.display()));
                }
            }
        }
    }

    /// Removes what killed imports left in `.staging`: every folder whose lock nobody holds.
    fn clean_staging(&self) {
        let staging = self.root.join(STAGING);
        let Ok(entries) = std::fs::read_dir(&staging) else { return };
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if !e.path().is_dir() || is_locked_by(&staging, &format!("{name}.lock")) {
                continue;
            }
            tracing::info!("removing {}: an import that did not finish", e.path().display());
            let _ = std::fs::remove_dir_all(e.path());
            let _ = std::fs::remove_file(staging.join(format!("{name}.lock")));
        }
    }

    /// Every session, newest first.
    pub fn list(&self) -> Result<Vec<SessionInfo>> {
        let mut out = Vec::new();
        let Ok(subjects) = std::fs::read_dir(&self.root) else {
            return Ok(out);
        };
        for subject in subjects.flatten() {
            // `.staging` (imports being written) and the store's own files are never sessions.
            if subject.file_name().to_string_lossy().starts_with('.') {
                continue;
            }
            let Ok(sessions) = std::fs::read_dir(subject.path()) else {
                continue;
            };
            // A session whose session.json is damaged is listed as such, never hidden.
            for s in sessions.flatten() {
                if s.path().join("session.json").exists()
                    && let Ok(info) = SessionStore::load(&s.path())
                {
                    out.push(info);
                }
            }
        }
        out.sort_by(|a, b| b.meta.start.started_at.cmp(&a.meta.start.started_at).then(b.meta.id.cmp(&a.meta.id)));
        Ok(out)
    }

    /// The band reference for `subject`'s next device check: the calibration patterns of their
    /// newest session that stored one, with that session's id.
    pub fn band_reference(&self, subject: &str) -> Option<(crate::signal::shift::Patterns, String)> {
        let dir = self.root.join(subject);
        let mut sessions: Vec<SessionInfo> = std::fs::read_dir(&dir)
            .ok()?
            .flatten()
            .filter(|s| s.path().join("session.json").exists())
            .filter_map(|s| SessionStore::load(&s.path()).ok())
            .collect();
        sessions.sort_by(|a, b| b.meta.start.started_at.cmp(&a.meta.start.started_at).then(b.meta.id.cmp(&a.meta.id)));
        sessions.into_iter().find_map(|s| s.meta.band.map(|b| (b.patterns, s.meta.id)))
    }

    /// Sessions whose writer died and that were not recovered yet.
    pub fn crashed(&self) -> Result<Vec<SessionInfo>> {
        Ok(self.list()?.into_iter().filter(|s| s.crashed).collect())
    }

    /// Reads a session. A `session.json` that does not read as written (damaged by hand, by a
    /// disk, or by an older bug) still gives a [`SessionInfo`], marked `damaged`, so the session
    /// can be listed, shown, exported and recovered.
    pub fn load(dir: &Path) -> Result<SessionInfo> {
        let path = super::SessionLayout::of(dir).meta();
        let bytes = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
        let (meta, damaged) = match serde_json::from_slice::<SessionMeta>(&bytes) {
            Ok(meta) => (meta, None),
            Err(e) => {
                let why = format!("{}: {e}", path.display());
                tracing::warn!("{why}");
                (SessionMeta::from_damaged(&bytes, dir), Some(why))
            }
        };
        let crashed = meta.status == SessionStatus::Running && !is_locked(dir);
        Ok(SessionInfo { dir: dir.to_path_buf(), meta, crashed, damaged })
    }
}

/// Where sessions being imported are written (see [`SessionStore::create_staged`]).
pub const STAGING: &str = ".staging";
/// The store's own lock, held while a staged session is checked and moved in.
const STORE_LOCK: &str = ".store.lock";

/// A session being written under `.staging/`; removed when dropped unpublished (an error, a
/// signal, a panic), and by the next import when a SIGKILL left it.
pub struct Staged {
    dir: PathBuf,
    lock_path: PathBuf,
    _lock: File,
    published: bool,
}

impl Staged {
    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.published {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
        let _ = std::fs::remove_file(&self.lock_path);
    }
}

/// True while a live writer holds the session's lock.
fn is_locked(dir: &Path) -> bool {
    is_locked_by(dir, "session.lock")
}

/// True while a live process holds the lock file `name` of `dir`.
pub fn is_locked_by(dir: &Path, name: &str) -> bool {
    let Ok(f) = OpenOptions::new().read(true).open(dir.join(name)) else {
        return false;
    };
    let locked = f.try_lock_shared().is_err();
    let _ = File::unlock(&f);
    locked
}

/// Creates `<parent>/<date>_<n>` (0700) with the next free `n`; returns it and its name. Folders
/// are never reused: another process taking a number between the scan and now moves us on.
pub fn create_numbered_dir(parent: &Path, date: &str) -> Result<(PathBuf, String)> {
    let mut n = next_index(parent, date)?;
    loop {
        let name = format!("{date}_{n}");
        let dir = parent.join(&name);
        match create_private_dir(&dir) {
            Ok(()) => return Ok((dir, name)),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                n = n.checked_add(1).with_context(|| format!("{}: no folder number left", parent.display()))?
            }
            Err(e) => return Err(e).with_context(|| format!("creating {}", dir.display())),
        }
    }
}

/// The next free folder number of `date` in `subject_dir`. A folder numbered at the top of the
/// range (made by hand) leaves no number after it: an error, never a wrap to 0.
fn next_index(subject_dir: &Path, date: &str) -> Result<u32> {
    let prefix = format!("{date}_");
    let highest = std::fs::read_dir(subject_dir)
        .map(|rd| {
            rd.flatten()
                .filter_map(|e| {
                    e.file_name().to_str().and_then(|n| n.strip_prefix(&prefix)).and_then(|n| n.parse::<u32>().ok())
                })
                .max()
                .unwrap_or(0)
        })
        .unwrap_or(0);
    highest.checked_add(1).with_context(|| {
        format!("{}: a folder {date}_{highest} leaves no session number after it", subject_dir.display())
    })
}

/// `$ORTHOTACT_DATA`, else `$XDG_DATA_HOME/orthotact/sessions`, else `~/.local/share/orthotact/sessions`.
pub fn default_data_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("ORTHOTACT_DATA") {
        return PathBuf::from(d);
    }
    let base = std::env::var_os("XDG_DATA_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".local/share")))
        .unwrap_or_else(|| PathBuf::from("."));
    base.join("orthotact/sessions")
}

/// RFC 3339 UTC of a unix time in nanoseconds.
pub fn rfc3339(unix_nanos: i128) -> String {
    time::OffsetDateTime::from_unix_timestamp_nanos(unix_nanos)
        .ok()
        .and_then(|t| t.format(&time::format_description::well_known::Rfc3339).ok())
        .unwrap_or_default()
}
