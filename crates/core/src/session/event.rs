//! The session log's vocabulary: every line of `events.jsonl` is one [`LoggedEvent`], written
//! and read by this one type, so a renamed or new event is a compile error in every reader.
//!
//! Lines are `{"t": session seconds, "unix_ns": …, "event": "<kind>", …fields}`. Fields that
//! older versions did not write are optional here, so every session ever recorded still reads.

use crate::protocol::{Condition, Control, OperatorAction, RecordingOutcome};
use crate::signal::SignalKind;
use crate::vocab::{Hazard, Intent, MotorCommand, Verdict};
use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// One line of `events.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoggedEvent {
    /// Session seconds (absent on a recovery note, written after the session's clock stopped).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unix_ns: Option<i64>,
    #[serde(flatten)]
    pub event: SessionEvent,
}

/// Everything a session logs, by kind.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "kebab-case")]
pub enum SessionEvent {
    SessionStarted {
        protocol: String,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        seed: Option<u64>,
        /// Files of an import.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        files: Option<usize>,
    },
    ArmbandStreaming {
        armband: String,
        after_s: f64,
    },
    ArmbandResumed {
        gap_s: f64,
    },
    OrthosisReport {
        report: String,
    },
    Alarm {
        hazard: Hazard,
    },
    AlarmCleared {
        hazard: Hazard,
    },
    /// A replay started its file again: what follows was played before.
    ReplayLooped {
        pass: u32,
    },
    EmergencyStop {
        /// Whether the stop reached the orthosis.
        ok: bool,
    },
    EmergencyStopReleased {},
    Drill {
        fault: String,
    },
    DrillRefused {
        fault: String,
    },
    Terminated {
        signal: String,
    },
    Operator {
        action: OperatorAction,
    },
    Fault {
        what: String,
        /// What became of the motor: "held", a guard's verdict, or why the hold failed.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        motor: Option<String>,
    },
    StageStarted {
        /// 1-based.
        stage: usize,
        kind: String,
        title: String,
    },
    StageFinished {
        stage: usize,
    },
    Prompt {
        question: String,
    },
    RecordingStarted {
        recording: String,
        condition: Condition,
        k: u32,
        attempt: u32,
        training: bool,
        motor_commanded: bool,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        iteration: Option<u32>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        control: Option<Control>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        feedback: Option<bool>,
    },
    /// Where an imported recording came from.
    RecordingImported {
        recording: String,
        /// The file's name (it may carry the lab's initials: anonymized exports drop it).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        source: Option<String>,
        /// The lab's condition code in the file name (`p7_131.csv` → `131`).
        #[serde(default)]
        code: Option<String>,
        #[serde(default)]
        rows: usize,
        #[serde(default)]
        bad_rows: usize,
        #[serde(default)]
        rate_hz: f64,
        #[serde(default)]
        signal: SignalKind,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        utc_offset: Option<String>,
        #[serde(default)]
        extra_columns: Vec<String>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        sha256: Option<String>,
    },
    Cue {
        recording: String,
        /// 1-based within the recording.
        index: u32,
        /// `None` for a data set's further class.
        intent: Option<Intent>,
        label: u8,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        round: Option<u32>,
        seconds: f64,
    },
    RecordingEnded {
        recording: String,
        attempt: u32,
        outcome: RecordingOutcome,
        file: String,
        samples: u64,
    },
    /// A recording taken again at a training review: `replaced` (files kept in the session)
    /// give way to `by` in training and scoring.
    RecordingReplaced {
        recording: String,
        replaced: Vec<String>,
        by: String,
    },
    TrainingStarted {
        iteration: u32,
    },
    TrainingFailed {
        error: String,
    },
    ModelTrained {
        iteration: u32,
        file: String,
        model: String,
        train_accuracy: f64,
        /// `None` when nothing was held out.
        test_accuracy: Option<f64>,
    },
    Evaluated {
        iteration: u32,
        accuracy: f64,
        motor_command_accuracy: f64,
        open_weight_variance: Option<f64>,
    },
    EvaluationFailed {
        error: String,
    },
    GenerationStarted {
        iteration: u32,
        per_intent: u32,
    },
    GenerationCancelled {},
    GenerationFailed {
        error: String,
    },
    SyntheticGenerated {
        files: Vec<String>,
        samples: u64,
    },
    LiveStarted {
        kind: String,
        seconds: f64,
        feedback: bool,
        motor: bool,
        instructions: Option<String>,
    },
    LiveRefused {
        reason: String,
    },
    LiveCue {
        index: u32,
        intent: Intent,
    },
    /// One decision of the live classifier (5 Hz).
    Decision {
        intent: Intent,
        /// Probabilities of relax, open, close, rounded to 3 decimals.
        p: [f64; 3],
        motor: DecisionMotor,
        latency_us: f64,
    },
    LiveSummary {
        decisions: u64,
        latency_p50_us: f64,
        latency_p99_us: f64,
        latency_max_us: f64,
        /// A model whose forwards ran on a thread of their own (the decision latency above then
        /// leaves them out): each forward's time, p99 and max.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        forward_p99_us: Option<f64>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        forward_max_us: Option<f64>,
    },
    LiveEnded {},
    Motor {
        command: MotorCommand,
    },
    MotorSuppressed {
        command: MotorCommand,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        verdict: Option<Verdict>,
        /// The first versions' free-text reason.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        reason: Option<String>,
    },
    /// The session's end sent the tendon to its rest position, or says why it could not.
    OrthosisToRest {
        /// `sent`, `no-change` (at rest already), `blocked` or `failed`.
        motor: DecisionMotor,
        /// The hazard that kept it back, or the device's error.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        why: Option<String>,
    },
    BreakStarted {
        seconds: f64,
        message: Option<String>,
    },
    Paused {},
    Resumed {},
    Note {
        text: String,
    },
    /// The operator marked this moment (the marker key, LabRecorder's markers), with a label
    /// when a script gave one.
    Marker {
        #[serde(default, skip_serializing_if = "Option::is_none")]
        label: Option<String>,
    },
    SessionFinished {
        aborted: bool,
    },
    /// Live samples dropped over the session (NaN or infinite values).
    SamplesDropped {
        reason: String,
        samples: u64,
    },
    /// `sessions recover` ran.
    Recovered {
        samples_kept: u64,
        bytes_dropped: u64,
    },
    /// An event of a later version: kept out of every reader.
    #[serde(other)]
    Unknown,
}

/// What a live decision did to the orthosis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DecisionMotor {
    Sent,
    NoChange,
    RateLimited,
    Blocked,
    /// The stage shows the bars only: the motor is not the classifier's.
    Display,
    /// The command did not reach the orthosis (a fault says why).
    Failed,
}

impl From<&Verdict> for DecisionMotor {
    fn from(v: &Verdict) -> DecisionMotor {
        match v {
            Verdict::Sent { .. } => DecisionMotor::Sent,
            Verdict::NoChange => DecisionMotor::NoChange,
            Verdict::RateLimited => DecisionMotor::RateLimited,
            Verdict::Blocked { .. } => DecisionMotor::Blocked,
        }
    }
}

impl DecisionMotor {
    pub fn name(self) -> &'static str {
        match self {
            DecisionMotor::Sent => "sent",
            DecisionMotor::NoChange => "no-change",
            DecisionMotor::RateLimited => "rate-limited",
            DecisionMotor::Blocked => "blocked",
            DecisionMotor::Display => "display",
            DecisionMotor::Failed => "failed",
        }
    }
}

impl SessionEvent {
    /// The protocol's own events, which an anonymized export keeps: notes, prompts, operator
    /// actions (a note is one) and device details go.
    pub fn is_protocol(&self) -> bool {
        use SessionEvent::*;
        match self {
            SessionStarted { .. }
            | StageStarted { .. }
            | RecordingStarted { .. }
            | RecordingImported { .. }
            | Marker { .. }
            | Cue { .. }
            | Motor { .. }
            | OrthosisToRest { .. }
            | RecordingEnded { .. }
            | RecordingReplaced { .. }
            | StageFinished { .. }
            | SessionFinished { .. } => true,
            ArmbandStreaming { .. }
            | ArmbandResumed { .. }
            | OrthosisReport { .. }
            | Alarm { .. }
            | AlarmCleared { .. }
            | ReplayLooped { .. }
            | EmergencyStop { .. }
            | EmergencyStopReleased {}
            | Drill { .. }
            | DrillRefused { .. }
            | Terminated { .. }
            | Operator { .. }
            | Fault { .. }
            | Prompt { .. }
            | TrainingStarted { .. }
            | TrainingFailed { .. }
            | ModelTrained { .. }
            | Evaluated { .. }
            | EvaluationFailed { .. }
            | GenerationStarted { .. }
            | GenerationCancelled {}
            | GenerationFailed { .. }
            | SyntheticGenerated { .. }
            | LiveStarted { .. }
            | LiveRefused { .. }
            | LiveCue { .. }
            | Decision { .. }
            | LiveSummary { .. }
            | LiveEnded {}
            | MotorSuppressed { .. }
            | BreakStarted { .. }
            | Paused {}
            | Resumed {}
            | Note { .. }
            | SamplesDropped { .. }
            | Recovered { .. }
            | Unknown => false,
        }
    }

    /// The same event with nothing that could tell where its data came from: an imported
    /// file's name, hash and time zone (only the lab's condition code stays).
    pub fn anonymized(self) -> SessionEvent {
        match self {
            SessionEvent::RecordingImported {
                recording, code, rows, bad_rows, rate_hz, signal, extra_columns, ..
            } => SessionEvent::RecordingImported {
                recording,
                source: None,
                code,
                rows,
                bad_rows,
                rate_hz,
                signal,
                utc_offset: None,
                extra_columns,
                sha256: None,
            },
            // A label is the operator's words, like a note: the moment stays.
            SessionEvent::Marker { .. } => SessionEvent::Marker { label: None },
            other => other,
        }
    }
}

/// A session's log as read back: the events in order, and the lines that could not be read
/// (1-based), which a crash or an editor may leave.
#[derive(Debug, Default)]
pub struct EventLog {
    pub events: Vec<LoggedEvent>,
    pub unreadable: Vec<usize>,
    /// Why the first unreadable line could not be read.
    pub first_error: Option<String>,
}

impl EventLog {
    /// `<dir>/events.jsonl`; a session without one has an empty log.
    pub fn read(dir: &Path) -> Result<EventLog> {
        let path = super::SessionLayout::of(dir).events();
        match std::fs::read(&path) {
            Ok(bytes) => Ok(EventLog::parse(&bytes)),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(EventLog::default()),
            Err(e) => Err(e).with_context(|| format!("reading {}", path.display())),
        }
    }

    pub fn parse(bytes: &[u8]) -> EventLog {
        let mut log = EventLog::default();
        for (i, line) in bytes.split(|b| *b == b'\n').enumerate() {
            if line.iter().all(u8::is_ascii_whitespace) {
                continue;
            }
            match serde_json::from_slice::<LoggedEvent>(line) {
                Ok(e) => log.events.push(e),
                Err(e) => {
                    log.first_error.get_or_insert_with(|| e.to_string());
                    log.unreadable.push(i + 1);
                }
            }
        }
        log
    }

    /// An error naming the first unreadable line, for readers that must not guess.
    pub fn strict(self, dir: &Path) -> Result<Vec<LoggedEvent>> {
        match self.unreadable.first() {
            None => Ok(self.events),
            Some(line) => anyhow::bail!(
                "{}:{line}: not a session event: {} ({} unreadable line(s))",
                super::SessionLayout::of(dir).events().display(),
                self.first_error.as_deref().unwrap_or("unreadable"),
                self.unreadable.len()
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_event_reads_back_as_written() {
        let e = LoggedEvent {
            t: Some(1.5),
            unix_ns: Some(1_700_000_000_000_000_000),
            event: SessionEvent::Cue {
                recording: "arm-on-table_motor-off_1".into(),
                index: 2,
                intent: Some(Intent::Open),
                label: 1,
                round: Some(1),
                seconds: 5.0,
            },
        };
        let line = serde_json::to_string(&e).unwrap();
        assert!(line.starts_with(r#"{"t":1.5,"unix_ns":1700000000000000000,"event":"cue","#), "{line}");
        assert_eq!(serde_json::from_str::<LoggedEvent>(&line).unwrap(), e);
        let paused =
            serde_json::to_string(&LoggedEvent { t: Some(2.0), unix_ns: None, event: SessionEvent::Paused {} });
        assert_eq!(paused.unwrap(), r#"{"t":2.0,"event":"paused"}"#);
    }

    /// One line of every kind, as this version and the first ones wrote them (the fixture
    /// holds lines of real sessions, an import, and the rarer kinds as the engine writes them).
    #[test]
    fn every_stored_kind_reads_and_writes_back_the_same_fields() {
        let text = include_str!("../../../../tests/fixtures/events-2026-12.jsonl");
        let log = EventLog::parse(text.as_bytes());
        assert!(log.unreadable.is_empty(), "unreadable lines {:?}", log.unreadable);
        assert_eq!(log.events.len(), text.lines().count());
        let mut kinds = std::collections::BTreeSet::new();
        for (e, line) in log.events.iter().zip(text.lines()) {
            assert_ne!(e.event, SessionEvent::Unknown, "{line}");
            let stored: serde_json::Value = serde_json::from_str(line).unwrap();
            let written = serde_json::to_value(e).unwrap();
            assert_eq!(written, stored, "written back differently");
            kinds.insert(stored["event"].as_str().unwrap().to_owned());
        }
        assert_eq!(kinds.len(), 45, "every kind but `unknown` is in the fixture: {kinds:?}");
    }

    #[test]
    fn a_later_versions_event_is_unknown_and_a_broken_line_is_counted() {
        let log = EventLog::parse(
            b"{\"t\":1.0,\"event\":\"paused\"}\n{\"t\":2.0,\"event\":\"teleported\",\"to\":\"mars\"}\n{\"t\":3.0,\"ev\n",
        );
        assert_eq!(log.events.len(), 2);
        assert_eq!(log.events[1].event, SessionEvent::Unknown);
        assert_eq!(log.unreadable, vec![3]);
        let err = log.strict(Path::new("S")).unwrap_err().to_string();
        assert!(err.contains("events.jsonl:3"), "{err}");
    }

    #[test]
    fn anonymized_imports_keep_only_the_code() {
        let e = SessionEvent::RecordingImported {
            recording: "r".into(),
            source: Some("jx_00.csv".into()),
            code: Some("00".into()),
            rows: 3,
            bad_rows: 0,
            rate_hz: 100.0,
            signal: SignalKind::Envelope,
            utc_offset: Some("-05:00".into()),
            extra_columns: vec![],
            sha256: Some("ab".into()),
        };
        let line = serde_json::to_string(&e.anonymized()).unwrap();
        assert!(line.contains("\"code\":\"00\"") && !line.contains("jx") && !line.contains("sha256"), "{line}");
    }
}
