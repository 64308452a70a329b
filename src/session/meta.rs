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
    /// The names of the labels 0, 1, 2, … when a data set declares its own (an imported LibEMG
    /// collection's); empty: relax, open, close.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub classes: Vec<String>,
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
    /// What a finished session kept, for the operator: "3 recordings saved in recordings/; 1
    /// aborted attempt kept in recordings/discarded/". An attempt kept aside is never counted as saved.
    pub fn saved_summary(&self) -> String {
        let count = |keep: fn(EntryOutcome) -> bool| self.recordings.iter().filter(|r| keep(r.outcome)).count();
        let saved = count(EntryOutcome::holds_data);
        let aside = count(|o| matches!(o, EntryOutcome::Discarded | EntryOutcome::Aborted));
        let plural = |n: usize, one: &str, many: &str| format!("{n} {}", if n == 1 { one } else { many });
        let mut text = match saved {
            0 => "no recording saved".to_owned(),
            n => format!("{} saved in recordings/", plural(n, "recording", "recordings")),
        };
        if aside > 0 {
            text += &format!(
                "; {} kept in recordings/discarded/",
                plural(aside, "discarded or aborted attempt", "discarded or aborted attempts")
            );
        }
        text
    }

    /// A recording's signal kind: measured on import, or the session armband's mode.
    pub fn signal_of(&self, r: &RecordingEntry) -> crate::signal::SignalKind {
        use crate::config::profile::EmgMode;
        r.info.signal.unwrap_or(match self.devices.armband.mode {
            EmgMode::Raw200hz => crate::signal::SignalKind::Raw,
            EmgMode::Scaled100hz | EmgMode::Rectified50hz => crate::signal::SignalKind::Envelope,
        })
    }

    /// A recording's rate: measured on import, or the session armband's.
    pub fn rate_of(&self, r: &RecordingEntry) -> f64 {
        r.info.rate_hz.unwrap_or(self.devices.armband.mode.rate_hz() as f64)
    }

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
            classes: Vec::new(),
        }
    }

    /// The name of label `k` (see [`class_name`]).
    pub fn class_name(&self, k: usize) -> String {
        class_name(&self.classes, k)
    }
}

impl SessionMeta {
    /// What can be read of a `session.json` that does not deserialise as written: each field
    /// on its own, each recording entry on its own; what is unreadable comes from the folder
    /// (`<subject>/<date>_<n>`) or stays a visible placeholder. The session then lists, shows,
    /// exports and recovers instead of disappearing from the store.
    pub fn from_damaged(bytes: &[u8], dir: &std::path::Path) -> SessionMeta {
        use serde::de::DeserializeOwned;
        use serde_json::{Value, json};
        let v: Value = serde_json::from_slice(bytes).unwrap_or(Value::Null);
        fn field<T: DeserializeOwned>(v: &Value, key: &str) -> Option<T> {
            serde_json::from_value(v.get(key)?.clone()).ok()
        }
        let folder = |p: Option<&std::path::Path>| {
            p.and_then(|p| p.file_name()).map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
        };
        let name = folder(Some(dir));
        let subject = field(&v, "subject").unwrap_or_else(|| folder(dir.parent()));
        let unreadable = "(unreadable in session.json)";
        SessionMeta {
            format: field(&v, "format").unwrap_or(FORMAT),
            id: field(&v, "id").unwrap_or_else(|| format!("{subject}/{name}")),
            operator: field(&v, "operator").unwrap_or_else(|| "?".into()),
            protocol_name: field(&v, "protocol_name").unwrap_or_else(|| "?".into()),
            protocol: field(&v, "protocol").unwrap_or_else(|| {
                serde_json::from_value(json!({"description": unreadable, "stages": []})).expect("a placeholder")
            }),
            devices_name: field(&v, "devices_name").unwrap_or_else(|| "?".into()),
            devices: field(&v, "devices").unwrap_or_else(|| {
                serde_json::from_value(json!({"description": unreadable, "armband": {"kind": "sim"},
                                              "orthosis": {"kind": "sim"}}))
                .expect("a placeholder")
            }),
            software: field(&v, "software").unwrap_or(Software { name: "?".into(), version: "?".into() }),
            seed: field(&v, "seed").unwrap_or(0),
            day: field(&v, "day").unwrap_or(1),
            clock: field(&v, "clock").unwrap_or_else(|| "?".into()),
            started_at: field(&v, "started_at").unwrap_or_else(|| name.split('_').next().unwrap_or("").to_owned()),
            ended_at: field(&v, "ended_at"),
            // An unreadable status counts as running: with no live writer the session is then
            // offered for recovery, which rewrites it readable.
            status: field(&v, "status").unwrap_or(SessionStatus::Running),
            recordings: v
                .get("recordings")
                .and_then(Value::as_array)
                .map(|a| a.iter().filter_map(|e| serde_json::from_value(e.clone()).ok()).collect())
                .unwrap_or_default(),
            recovery: field(&v, "recovery"),
            classes: field(&v, "classes").unwrap_or_default(),
            subject,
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

/// The name of label `k` given a session's declared class names: its own, else the intents'
/// (`class k` past both).
pub fn class_name(declared: &[String], k: usize) -> String {
    match declared.get(k) {
        Some(name) => name.clone(),
        None if declared.is_empty() && k < 3 => crate::vocab::Intent::ALL[k].name().to_owned(),
        None => format!("class {k}"),
    }
}

impl RecordingEntry {
    /// Samples labelled `label` (0 for a label the recording never held).
    pub fn samples_of(&self, label: usize) -> u64 {
        self.samples_per_label.get(label).copied().unwrap_or(0)
    }
}

impl EntryOutcome {
    /// A recording whose rows are data: completed, or kept up to the last flush by recovery.
    pub fn holds_data(self) -> bool {
        matches!(self, EntryOutcome::Completed | EntryOutcome::Recovered)
    }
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
    /// Generated by ChatEMG, not recorded.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub synthetic: bool,
    /// Holds a looped replay's second or later pass: data the session already played (perhaps
    /// in training), so no evaluation scores it.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub looped: bool,
    pub attempt: u32,
    pub training: bool,
    pub outcome: EntryOutcome,
    pub samples: u64,
    /// Samples per label: relax, open, close, then a data set's further classes
    /// ([`SessionMeta::classes`]).
    pub samples_per_label: Vec<u64>,
    pub started_s: f64,
    pub ended_s: f64,
    /// What was read about the recording's signal; absent for live recordings (the session's
    /// armband mode says it).
    #[serde(default, flatten)]
    pub info: RecordingInfo,
}

/// Facts about a recording that its session's devices do not give: an imported file's source,
/// its measured rate and signal kind, and the columns kept beside the EMG.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
pub struct RecordingInfo {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<SourceFile>,
    /// Samples per second, measured.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate_hz: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub signal: Option<crate::signal::SignalKind>,
    /// Columns kept by name after the EMG ones (a force sensor's `futek`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub extra_columns: Vec<String>,
}

/// The file an imported recording came from.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct SourceFile {
    /// The file's name (its folder is not kept: paths hold people's names).
    pub name: String,
    /// The lab's condition code in the name (`p7_131.csv` → `131`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub code: Option<String>,
    /// SHA-256 of its bytes: the same file is not imported twice.
    pub sha256: String,
    /// The offset from UTC its local `current_time` was read with (`+02:00`).
    pub utc_offset: String,
    /// Rows skipped as malformed.
    #[serde(default)]
    pub bad_rows: usize,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RecoveryInfo {
    pub recovered_at: String,
    pub recordings: Vec<String>,
    pub samples_kept: u64,
    /// Bytes of a half-written last row that were dropped.
    pub bytes_dropped: u64,
}
