//! The session store: `<data_root>/<subject>/<YYYY-MM-DD>_<n>/` with `session.json`,
//! `events.jsonl`, `recordings/`, `models/`, `reports/`. Never overwritten; files 0600, folders 0700.

pub mod conditions;
pub mod event;
pub mod export;
pub mod fsutil;
pub mod import;
pub mod meta;
mod recording;
mod recover;
mod store;
mod writer;

pub use event::{DecisionMotor, EventLog, LoggedEvent, SessionEvent};
pub use meta::{EntryOutcome, NewSession, RecordingEntry, RecoveryInfo, SessionMeta, SessionStatus, Software};
pub use recording::{MAX_CLASSES, RecordedSample, Recording, RecordingStats, label_runs, summarize_bad_rows};
pub use recover::{RecoveryReport, recover};
pub use store::{SessionInfo, SessionStore, default_data_dir, rfc3339};
pub(crate) use store::{create_numbered_dir, is_locked_by};
pub use writer::{CSV_COLUMNS, CSV_HEADER, SampleRow, SessionWriter, SyncPolicy, lab_timestamp};

/// Subjects are pseudonyms: letters, digits, `-` and `_`, at most 32 characters. This also keeps
/// subject ids safe to use as folder names.
pub fn is_valid_pseudonym(id: &str) -> bool {
    // `trials` is the store's folder of robot trial runs.
    id != "trials"
        && !id.is_empty()
        && id.len() <= 32
        && id.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
}

#[cfg(test)]
mod tests;
