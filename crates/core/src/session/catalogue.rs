//! The store's recordings as one list: every completed, recorded (not generated) one, with what
//! selections and experiments need to know of it, in a stable order.

use super::{EntryOutcome, SessionStore};
use crate::protocol::Condition;
use crate::signal::SignalKind;
use anyhow::Result;
use std::path::{Path, PathBuf};

/// One completed recording of the store.
#[derive(Debug, Clone, PartialEq)]
pub struct Stored {
    pub subject: String,
    /// `<subject>/<date>_<n>`.
    pub session: String,
    /// The subject's visit.
    pub day: u32,
    pub started_at: String,
    pub condition: Condition,
    /// Path in the session folder (`recordings/resting_motor-off_1.csv`).
    pub file: String,
    /// The imported file's name, when it was imported.
    pub source: Option<String>,
    pub path: PathBuf,
    pub signal: SignalKind,
    pub rate_hz: f64,
    /// The session's class names when it declares its own ([`crate::session::SessionMeta::classes`]).
    pub classes: Vec<String>,
}

impl Stored {
    /// How a recording is named in tables: its source file, or its session and file stem.
    pub fn name(&self) -> String {
        let stem = self.file.rsplit('/').next().unwrap_or(&self.file).trim_end_matches(".csv");
        match &self.source {
            Some(s) => format!("{}/{s}", self.session),
            None => format!("{}/{stem}", self.session),
        }
    }
}

/// Every completed, recorded (not generated) recording under `data`, by subject, session, file.
pub fn catalogue(data: &Path) -> Result<Vec<Stored>> {
    Ok(catalogue_and_left_out(data)?.0)
}

/// [`catalogue`], and the recordings it leaves out for holding a looped replay's repeated data
/// (`session/file`): evaluating them would score data the session had already played.
pub fn catalogue_and_left_out(data: &Path) -> Result<(Vec<Stored>, Vec<String>)> {
    let store = SessionStore::open(data)?;
    let mut out = Vec::new();
    let mut left_out = Vec::new();
    for s in store.list()? {
        for r in s.meta.recordings.iter().filter(|r| r.outcome == EntryOutcome::Completed && !r.synthetic) {
            if r.looped {
                left_out.push(format!("{}/{}", s.meta.id, r.file));
                continue;
            }
            out.push(Stored {
                subject: s.meta.start.subject.clone(),
                session: s.meta.id.clone(),
                day: s.meta.start.day,
                started_at: s.meta.start.started_at.clone(),
                condition: r.condition,
                file: r.file.clone(),
                source: r.info.source.as_ref().map(|s| s.name.clone()),
                path: s.dir.join(&r.file),
                signal: s.meta.signal_of(r),
                rate_hz: s.meta.rate_of(r),
                classes: s.meta.classes.clone(),
            });
        }
    }
    out.sort_by(|a, b| {
        (&a.subject, &a.started_at, &a.session, &a.file).cmp(&(&b.subject, &b.started_at, &b.session, &b.file))
    });
    Ok((out, left_out))
}
