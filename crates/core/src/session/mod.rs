//! The session store: `<data_root>/<subject>/<YYYY-MM-DD>_<n>/` with `session.json`,
//! `events.jsonl`, `recordings/`, `models/`, `reports/`. Never overwritten; files 0600, folders 0700.

pub mod catalogue;
pub mod conditions;
pub mod event;
pub mod export;
pub mod fsutil;
pub mod import;
pub mod layout;
pub mod meta;
mod recording;
mod recover;
mod store;
mod writer;

pub use event::{DecisionMotor, EventLog, LoggedEvent, SessionEvent};
pub use layout::SessionLayout;
pub use meta::{
    EntryOutcome, NewSession, RecordingEntry, RecoveryInfo, SessionClock, SessionMeta, SessionStatus, Software,
};
pub use recording::{
    ExtraValues, MAX_CLASSES, MINIMAL_HEADER, RecordedSample, Recording, RecordingStats, label_runs, minimal_csv,
    summarize_bad_rows,
};
pub use recover::{RecoveryReport, recover};
pub use store::{SessionInfo, SessionStore, default_data_dir, rfc3339};
pub use store::{create_numbered_dir, is_locked_by};
pub use writer::{CSV_COLUMNS, CSV_HEADER, SampleRow, SessionWriter, SyncPolicy, lab_timestamp, parse_lab_timestamp};

#[cfg(test)]
mod tests;
