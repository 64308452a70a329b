//! `session.json`: what a session was (subject, protocol and device snapshots, software) and
//! what came of it (status, recordings).

use crate::config::profile::DeviceProfile;
use crate::protocol::{Condition, Protocol, RecordingOutcome};
use serde::{Deserialize, Serialize};

pub const FORMAT: u32 = 1;

fn first_day() -> u32 {
    1
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SessionStatus {
    Running,
    Completed,
    Aborted,
    /// The process died mid-session; `recovery` tells what was kept.
    Interrupted,
}

impl SessionStatus {
    pub fn name(self) -> &'static str {
        match self {
            SessionStatus::Running => "running",
            SessionStatus::Completed => "completed",
            SessionStatus::Aborted => "aborted",
            SessionStatus::Interrupted => "interrupted",
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct SessionMeta {
    pub format: u32,
    /// `<subject>/<YYYY-MM-DD>_<n>`
    pub id: String,
    pub subject: String,
    pub operator: String,
    pub protocol_name: String,
    pub protocol: Protocol,
    pub devices_name: String,
    pub devices: DeviceProfile,
    pub software: Software,
    pub seed: u64,
    /// The subject's session index (1 = first visit), which places a simulated armband.
    #[serde(default = "first_day")]
    pub day: u32,
    /// `virtual` or `wall`
    pub clock: String,
    pub started_at: String,
    pub ended_at: Option<String>,
    pub status: SessionStatus,
    pub recordings: Vec<RecordingEntry>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recovery: Option<RecoveryInfo>,
}

/// What a session is started with; everything else in [`SessionMeta`] is filled in as it runs.
pub struct NewSession {
    pub subject: String,
    pub operator: String,
    pub protocol_name: String,
    pub protocol: Protocol,
    pub devices_name: String,
    pub devices: DeviceProfile,
    pub seed: u64,
    pub day: u32,
    pub virtual_clock: bool,
    /// RFC 3339.
    pub started_at: String,
}

impl SessionMeta {
    /// A running session with no recordings yet (the store assigns `id`).
    pub fn new(s: NewSession) -> Self {
        SessionMeta {
            format: FORMAT,
            id: String::new(),
            subject: s.subject,
            operator: s.operator,
            protocol_name: s.protocol_name,
            protocol: s.protocol,
            devices_name: s.devices_name,
            devices: s.devices,
            software: Software::current(),
            seed: s.seed,
            day: s.day,
            clock: if s.virtual_clock { "virtual".into() } else { "wall".into() },
            started_at: s.started_at,
            ended_at: None,
            status: SessionStatus::Running,
            recordings: Vec::new(),
            recovery: None,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Software {
    pub name: String,
    pub version: String,
}

impl Software {
    pub fn current() -> Self {
        Software { name: env!("CARGO_PKG_NAME").into(), version: env!("CARGO_PKG_VERSION").into() }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EntryOutcome {
    Completed,
    Discarded,
    Skipped,
    Aborted,
    /// Found as a `.partial` after a crash and kept up to its last complete row.
    Recovered,
}

impl From<RecordingOutcome> for EntryOutcome {
    fn from(o: RecordingOutcome) -> Self {
        match o {
            RecordingOutcome::Completed => EntryOutcome::Completed,
            RecordingOutcome::Discarded => EntryOutcome::Discarded,
            RecordingOutcome::Skipped => EntryOutcome::Skipped,
            RecordingOutcome::Aborted => EntryOutcome::Aborted,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RecordingEntry {
    /// Path relative to the session folder.
    pub file: String,
    pub condition: Condition,
    pub k: u32,
    /// Reciprocal-learning iteration (0 outside one).
    #[serde(default)]
    pub iteration: u32,
    pub attempt: u32,
    pub training: bool,
    pub outcome: EntryOutcome,
    pub samples: u64,
    /// Samples per label: relax, open, close.
    pub samples_per_label: [u64; 3],
    pub started_s: f64,
    pub ended_s: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RecoveryInfo {
    pub recovered_at: String,
    pub recordings: Vec<String>,
    pub samples_kept: u64,
    /// Bytes of a half-written last row that were dropped.
    pub bytes_dropped: u64,
}
