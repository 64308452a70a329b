//! Pure ratatui render functions of plain view-model structs.
//!
//! This crate never imports the engine: `orthotact::app` builds these views from engine state and
//! each screen is drawn by a free function `draw(frame, area, &view)`. The same view always draws
//! the same buffer, so screens are tested with insta snapshots of a `TestBackend`.

pub mod big_text;
pub mod collect;
pub mod device_check;
pub mod help_bar;
pub mod home;
pub mod keys;
mod layout;
pub mod practice;
pub mod session_detail;
mod session_header;
pub mod theme;
pub mod training;
pub mod trials;
pub mod trials_home;

/// One key the operator can press now, shown in the help bar ("p pause").
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KeyHint {
    pub key: String,
    pub label: String,
    /// Shown whatever the width (the emergency stop, the way out, the keys overlay): a bar too
    /// long for its line drops other hints first.
    pub keep: bool,
}

impl KeyHint {
    pub fn new(key: impl Into<String>, label: impl Into<String>) -> Self {
        Self { key: key.into(), label: label.into(), keep: false }
    }

    /// The same hint, kept on a narrow bar.
    pub fn kept(self) -> Self {
        Self { keep: true, ..self }
    }
}

/// Intent as the screens colour it (the lab's convention: open green, close red, relax neutral).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IntentKind {
    Relax,
    Open,
    Close,
}

/// Home screen: choose subject, protocol and device profile; recent sessions; crash-recovery offer.
#[derive(Debug, Clone, Default)]
pub struct HomeView {
    pub subjects: Vec<String>,
    pub protocols: Vec<ListItem>,
    pub devices: Vec<ListItem>,
    pub recent_sessions: Vec<SessionItem>,
    /// The text the sessions are filtered by (`/` on the home screen), with whether it is being
    /// typed.
    pub session_filter: Option<(String, bool)>,
    /// Selected row in each of the lists above, in the same order.
    pub selected_subject: usize,
    pub selected_protocol: usize,
    pub selected_device: usize,
    pub selected_session: usize,
    pub focus: HomeFocus,
    pub data_dir: String,
    /// Set when interrupted sessions were found at start-up: the question shown in a popup.
    pub recovery_prompt: Option<String>,
    /// A one-line message (result of the last action, or an error).
    pub message: Option<String>,
    /// The focused list's selection in full: what its row has no room for.
    pub detail: Option<Detail>,
    /// A form over the screen (enrolling a subject), when one is open.
    pub form: Option<FormView>,
    /// Who runs the sessions.
    pub operator: String,
    pub help: Vec<KeyHint>,
}

/// A small form of text fields: one focused, typed into; an error stays until the next try.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct FormView {
    pub title: String,
    pub fields: Vec<FormField>,
    pub focused: usize,
    pub error: Option<String>,
}

#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct FormField {
    pub label: String,
    pub value: String,
    /// What the field takes, shown dimmed beside it ("0–66, optional").
    pub hint: String,
}

/// One stored session, opened from the home screen's recent sessions.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SessionDetailView {
    /// e.g. `S1/2026-12-13_2 · completed`
    pub title: String,
    /// Subject, protocol, devices, times: one fact per line.
    pub facts: Vec<String>,
    pub recordings: Vec<RecordingRow>,
    pub selected: usize,
    /// Evaluated iterations, one line each.
    pub metrics: Vec<String>,
    /// Notes and faults, with their session times, oldest first.
    pub notes: Vec<String>,
    pub faults: Vec<String>,
    /// The selected recording's channels, each downsampled to the panel's width, 0–1000.
    pub traces: Vec<Vec<u64>>,
    /// The export format chooser, when open: the formats and the highlighted one.
    pub chooser: Option<(Vec<String>, usize)>,
    /// The session's events in place of the recordings, when asked for.
    pub events: Option<EventsView>,
    pub message: Option<String>,
    pub help: Vec<KeyHint>,
}

/// A session's timeline: one line per event (`00:03:12 stage 2: …`), the frequent ones counted.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct EventsView {
    pub lines: Vec<String>,
    /// `412 cues · 2,300 decisions`
    pub counted: String,
    /// The first line shown.
    pub offset: usize,
}

#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RecordingRow {
    pub file: String,
    pub condition: String,
    /// `completed`, or why an attempt was set aside.
    pub outcome: String,
    pub seconds: String,
    /// Samples per label, e.g. `2600 / 1300 / 1300`.
    pub samples: String,
}

/// A titled text, wrapped to the pane it is drawn in.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Detail {
    pub title: String,
    pub text: String,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum HomeFocus {
    #[default]
    Subject,
    Protocol,
    Devices,
    Sessions,
}

#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ListItem {
    pub name: String,
    pub description: String,
}

#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SessionItem {
    /// e.g. `S1/2026-12-13_2`
    pub id: String,
    pub protocol: String,
    /// `running`, `completed`, `aborted`, `interrupted`, `recovered`
    pub status: String,
    pub started: String,
    pub recordings: usize,
}

/// Collection screen: what the OT reads aloud and watches during a `collect` stage (also breaks,
/// prompts and the end of the session).
#[derive(Debug, Clone, Default)]
pub struct CollectView {
    pub subject: String,
    pub protocol: String,
    /// e.g. `stage 1/2 · collect · four conditions`
    pub stage: String,
    pub phase: CollectPhase,
    /// The cue to read aloud, e.g. `OPEN`; `None` between recordings.
    pub cue: Option<CueDisplay>,
    /// Seconds left in the current cue (or break).
    pub countdown_s: f64,
    /// Fraction of the current cue elapsed, 0..=1.
    pub cue_fraction: f64,
    /// e.g. `relax` (the next cue), or `arm-off-table/motor-on · recording 1` at the end of a recording.
    pub up_next: Option<String>,
    pub progress: CollectProgress,
    /// Last few seconds of EMG per channel, values on the 0–1000 scale, oldest first.
    pub emg: Vec<Vec<u64>>,
    pub orthosis: OrthosisView,
    /// Session clock, `HH:MM:SS`.
    pub clock: String,
    /// Faults and safety alarms, most recent first; shown in red.
    pub alarms: Vec<String>,
    /// Last operator-visible event ("note saved", "recording 3 redone").
    pub message: Option<String>,
    /// Text being typed for a note; `Some` while the note prompt is open.
    pub note_input: Option<String>,
    /// The notes saved this session, newest first, e.g. `00:12:03 subject reports fatigue`.
    pub notes: Vec<String>,
    pub help: Vec<KeyHint>,
}

#[derive(Debug, Clone, Default, PartialEq)]
pub enum CollectPhase {
    #[default]
    Recording,
    Paused,
    /// The emergency stop is latched: nothing moves until it is released.
    EmergencyStop,
    /// Waiting for the operator to confirm, with the question, e.g. "Place the arm off the table".
    Prompt(String),
    /// A break stage, with what it is for.
    Break(String),
    /// The seconds before a recording starts again (after a resume), with what comes.
    GetReady(String),
    Finished {
        aborted: bool,
        summary: String,
    },
}

#[derive(Debug, Clone, PartialEq)]
pub struct CueDisplay {
    pub label: String,
    pub intent: IntentKind,
}

/// `(index, total)` pairs are 1-based for display.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CollectProgress {
    pub condition_name: String,
    pub condition: (usize, usize),
    pub recording: (usize, usize),
    pub round: (usize, usize),
    pub cue: (usize, usize),
    /// Recordings done over the whole session.
    pub session: (usize, usize),
    /// The planned time left, e.g. `about 48 min`.
    pub left: Option<String>,
    /// When the next break starts, e.g. `in 6 min`.
    pub next_break: Option<String>,
    /// A long session is near its planned end: `left` is shown as a warning.
    pub ending_soon: bool,
    /// The file the recording under way (or about to start) goes to, in the session folder's
    /// `recordings/`: `resting_motor-off_1.csv`.
    pub file: Option<String>,
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct OrthosisView {
    /// e.g. `released`, `opening`, `open`, `releasing`, `holding`, `stopped`
    pub tendon: String,
    /// 0 = released, 1 = fully open.
    pub position: f64,
    pub motor_enabled: bool,
    pub emergency_stop: bool,
    /// Last motor command and when, e.g. `open @ 00:01:06`.
    pub last_command: Option<String>,
}

/// Device check: every stream alive? Does the orthosis respond? (Before a session starts.)
#[derive(Debug, Clone, Default)]
pub struct DeviceCheckView {
    /// e.g. `sim · S1 · four-conditions`
    pub title: String,
    pub armband: String,
    pub expected_rate: u32,
    pub measured_rate: f64,
    /// Mean level per channel over the last second, on the stream's own scale.
    pub levels: Vec<f64>,
    /// Bars are drawn against at least this level (e.g. 1000 for the 0–1000 scale, 128 raw).
    pub full_scale: f64,
    pub battery_percent: Option<u8>,
    pub firmware: Option<String>,
    pub state: Option<String>,
    pub lost_samples: u64,
    pub orthosis_name: String,
    pub orthosis: OrthosisView,
    pub last_test: Option<String>,
    /// Why a session cannot start now; empty when it can.
    pub problems: Vec<String>,
    /// The band's calibration round while it runs, e.g. `band check: OPEN your hand · 2 s`.
    pub calibration: Option<String>,
    /// What the last round found, e.g. `band turned about 1 electrode clockwise`.
    pub band: Option<String>,
    pub help: Vec<KeyHint>,
}

/// Practice screen: what the classifier thinks, live — big open (green) and close (red) bars, a
/// relax indicator and the decision history — while it drives the orthosis (practice, the
/// functional task, and recordings under classifier control).
#[derive(Debug, Clone, Default)]
pub struct PracticeView {
    pub subject: String,
    pub protocol: String,
    /// e.g. `stage 4/8 · practice · iteration 1`
    pub stage: String,
    /// `practice`, `functional task`, or `recording under classifier control`.
    pub title: String,
    pub clock: String,
    /// The cue the OT gives, if any.
    pub cue: Option<CueDisplay>,
    /// Seconds left in the cue, and in the whole stage.
    pub cue_remaining_s: f64,
    pub stage_remaining_s: Option<f64>,
    /// Filtered probabilities: relax, open, close (0..=1).
    pub probs: [f64; 3],
    /// Whether the subject sees the bars (and the orthosis LED bars light up).
    pub feedback: bool,
    /// Whether the decisions move the orthosis.
    pub motor: bool,
    /// Decisions at 5 Hz, oldest first.
    pub history: Vec<IntentKind>,
    /// e.g. `LDA on 8 features, 26,000 samples`
    pub model: String,
    /// e.g. `p50 4 µs · p99 9 µs`
    pub latency: String,
    pub instructions: Option<String>,
    pub orthosis: OrthosisView,
    pub paused: bool,
    pub alarms: Vec<String>,
    pub message: Option<String>,
    pub help: Vec<KeyHint>,
}

/// Training screen: a job's progress, then the trained classifier's results for the operator to
/// accept, retrain or record again.
#[derive(Debug, Clone, Default)]
pub struct TrainingView {
    pub subject: String,
    pub protocol: String,
    pub stage: String,
    pub clock: String,
    /// A running job: what, fraction done, doing now.
    pub job: Option<(String, f64, String)>,
    /// The stop is engaged (shown in the header, as on every session screen).
    pub emergency_stop: bool,
    pub review: Option<ReviewView>,
    /// Why training failed.
    pub error: Option<String>,
    /// Test accuracy of the iterations evaluated so far.
    pub accuracies: Vec<(u32, f64)>,
    pub alarms: Vec<String>,
    pub message: Option<String>,
    pub help: Vec<KeyHint>,
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReviewView {
    pub iteration: u32,
    pub model: String,
    pub train_samples: u64,
    pub test_samples: u64,
    pub train_accuracy: f64,
    pub test_accuracy: Option<f64>,
    /// Class names, in the confusion matrix's order.
    pub labels: Vec<String>,
    /// `[truth][prediction]`
    pub confusion: Vec<Vec<u64>>,
    pub per_class: Vec<Option<f64>>,
    /// The recordings it trained and was tested on, one chosen to look at (and record again).
    pub recordings: Vec<ReviewedRecordingView>,
    pub selected: usize,
}

/// One recording at a training review.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReviewedRecordingView {
    /// Its file's stem.
    pub name: String,
    pub training: bool,
    pub seconds: f64,
    /// The classifier's accuracy on it.
    pub accuracy: f64,
    /// Its mean rectified signal over equal spans, and each span's label (an index into the
    /// review's `labels`).
    pub envelope: Vec<f32>,
    pub labels: Vec<u8>,
}
