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
}

impl SessionInfo {
    pub fn status_name(&self) -> &'static str {
        if self.crashed { "interrupted (not recovered)" } else { self.meta.status.name() }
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
        if !super::is_valid_pseudonym(&meta.subject) {
            bail!("subject `{}` is not a pseudonym (letters, digits, - or _)", meta.subject);
        }
        let subject_dir = self.root.join(&meta.subject);
        if !subject_dir.exists() {
            create_private_dir_all(&subject_dir)?;
        }
        let mut n = next_index(&subject_dir, date);
        loop {
            let dir = subject_dir.join(format!("{date}_{n}"));
            match create_private_dir(&dir) {
                Ok(()) => {
                    let lock = create_private_file(&dir.join("session.lock"))?;
                    lock.try_lock().map_err(|e| anyhow::anyhow!("locking {}: {e:?}", dir.display()))?;
                    meta.id = format!("{}/{date}_{n}", meta.subject);
                    meta.status = SessionStatus::Running;
                    return SessionWriter::create(dir, meta, lock, policy);
                }
                // Another process took this number between our scan and now: try the next.
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => n += 1,
                Err(e) => return Err(e).with_context(|| format!("creating {}", dir.display())),
            }
        }
    }

    /// Every session, newest first.
    pub fn list(&self) -> Result<Vec<SessionInfo>> {
        let mut out = Vec::new();
        let Ok(subjects) = std::fs::read_dir(&self.root) else {
            return Ok(out);
        };
        for subject in subjects.flatten() {
            let Ok(sessions) = std::fs::read_dir(subject.path()) else {
                continue;
            };
            for s in sessions.flatten() {
                if s.path().join("session.json").exists()
                    && let Ok(info) = SessionStore::load(&s.path())
                {
                    out.push(info);
                }
            }
        }
        out.sort_by(|a, b| b.meta.started_at.cmp(&a.meta.started_at).then(b.meta.id.cmp(&a.meta.id)));
        Ok(out)
    }

    /// Sessions whose writer died and that were not recovered yet.
    pub fn crashed(&self) -> Result<Vec<SessionInfo>> {
        Ok(self.list()?.into_iter().filter(|s| s.crashed).collect())
    }

    pub fn load(dir: &Path) -> Result<SessionInfo> {
        let path = dir.join("session.json");
        let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
        let meta: SessionMeta =
            serde_json::from_str(&text).with_context(|| format!("{} is not a valid session file", path.display()))?;
        let crashed = meta.status == SessionStatus::Running && !is_locked(dir);
        Ok(SessionInfo { dir: dir.to_path_buf(), meta, crashed })
    }
}

/// True while a live writer holds the session's lock.
fn is_locked(dir: &Path) -> bool {
    is_locked_by(dir, "session.lock")
}

/// True while a live process holds the lock file `name` of `dir`.
pub(crate) fn is_locked_by(dir: &Path, name: &str) -> bool {
    let Ok(f) = OpenOptions::new().read(true).open(dir.join(name)) else {
        return false;
    };
    let locked = f.try_lock_shared().is_err();
    let _ = File::unlock(&f);
    locked
}

pub(crate) fn next_index(subject_dir: &Path, date: &str) -> u32 {
    let prefix = format!("{date}_");
    std::fs::read_dir(subject_dir)
        .map(|rd| {
            rd.flatten()
                .filter_map(|e| {
                    e.file_name().to_str().and_then(|n| n.strip_prefix(&prefix)).and_then(|n| n.parse::<u32>().ok())
                })
                .max()
                .unwrap_or(0)
                + 1
        })
        .unwrap_or(1)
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
