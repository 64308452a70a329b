//! Headless scripts: operator actions at given points of a session.
//!
//! ```toml
//! auto_continue = true         # answer every prompt with "continue" (default)
//! [[step]]
//! recording = 2                # when the 2nd recording of the session …
//! cue = 5                      # … reaches its 5th cue
//! action = "redo"
//! [[step]]
//! at = 400.0                   # session seconds
//! action = "note"
//! note = "subject reports fatigue"
//! [[step]]
//! at = 420.0
//! action = "marker"            # marks the moment; `note` labels it (optional)
//! ```

use crate::clock::{Nanos, as_secs};
use crate::config::{ConfigError, Definition, Doc};
use crate::engine::EngineAction;
use crate::protocol::{OperatorAction, Phase, RunnerView};
use serde::Deserialize;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Script {
    #[serde(default = "yes")]
    pub auto_continue: bool,
    #[serde(default, rename = "step")]
    pub steps: Vec<ScriptStep>,
}

impl Default for Script {
    fn default() -> Self {
        Script { auto_continue: true, steps: Vec::new() }
    }
}

fn yes() -> bool {
    true
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScriptStep {
    /// Session time in seconds at or after which the step fires.
    pub at: Option<f64>,
    /// 1-based stage index that must be running.
    pub stage: Option<usize>,
    /// 1-based ordinal of the recording (in the whole session) that must be running.
    pub recording: Option<usize>,
    /// 1-based cue index within that recording that must have been reached.
    pub cue: Option<usize>,
    pub action: ScriptAction,
    /// Text of a `note` action.
    pub note: Option<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ScriptAction {
    Continue,
    Pause,
    Resume,
    Redo,
    Skip,
    Note,
    /// Marks the moment; `note` labels it.
    Marker,
    Abort,
    EmergencyStop,
    ReleaseEmergencyStop,
    /// Fault drill (simulated devices only): the armband's link drops.
    SimulateArmbandLinkLost,
    /// Fault drill (simulated devices only): the orthosis is unplugged for 2 s, then replugged.
    SimulateOrthosisUnplug,
}

impl ScriptStep {
    pub fn triggered(&self, r: &RunnerView, now: Nanos, started_recordings: usize) -> bool {
        let recording_now = matches!(r.phase, Phase::Recording { .. });
        self.at.is_none_or(|at| as_secs(now) >= at)
            && self.stage.is_none_or(|s| r.stage_index + 1 == s)
            && self.recording.is_none_or(|n| recording_now && started_recordings.max(r.recordings_done + 1) == n)
            && self.cue.is_none_or(|c| recording_now && r.cue_index + 1 >= c)
    }

    /// Whether the step can still fire while the session waits for an answer (a prompt, a
    /// review, a pause): the runner stands still then, so only a time trigger can come true.
    pub fn can_fire_while_waiting(&self, r: &RunnerView) -> bool {
        self.recording.is_none() && self.cue.is_none() && self.stage.is_none_or(|s| r.stage_index + 1 == s)
    }

    /// "step 3 (redo at recording 9, cue 2)", for warnings.
    pub fn describe(&self) -> String {
        let mut when = Vec::new();
        if let Some(at) = self.at {
            when.push(format!("at {at} s"));
        }
        if let Some(s) = self.stage {
            when.push(format!("stage {s}"));
        }
        if let Some(r) = self.recording {
            when.push(format!("recording {r}"));
        }
        if let Some(c) = self.cue {
            when.push(format!("cue {c}"));
        }
        let action =
            serde_json::to_value(self.action).ok().and_then(|v| v.as_str().map(str::to_owned)).unwrap_or_default();
        if when.is_empty() { action } else { format!("{action} at {}", when.join(", ")) }
    }

    pub fn actions(&self) -> Vec<EngineAction> {
        use OperatorAction as O;
        let op = |o| vec![EngineAction::Protocol(o)];
        match self.action {
            ScriptAction::Continue => op(O::Continue),
            ScriptAction::Pause => op(O::Pause),
            ScriptAction::Resume => op(O::Resume),
            ScriptAction::Redo => op(O::Redo),
            ScriptAction::Skip => op(O::Skip),
            ScriptAction::Note => op(O::Note(self.note.clone().unwrap_or_default())),
            ScriptAction::Marker => vec![EngineAction::Marker { label: self.note.clone() }],
            ScriptAction::Abort => op(O::Abort),
            ScriptAction::EmergencyStop => vec![EngineAction::EmergencyStop],
            ScriptAction::ReleaseEmergencyStop => vec![EngineAction::ReleaseEmergencyStop],
            ScriptAction::SimulateArmbandLinkLost => vec![EngineAction::SimulateArmbandLinkLost],
            ScriptAction::SimulateOrthosisUnplug => vec![EngineAction::SimulateOrthosisUnplug],
        }
    }
}

impl Definition for Script {
    const FIELDS: &'static [&'static str] =
        &["auto_continue", "step", "at", "stage", "recording", "cue", "action", "note"];
    fn check(&self, doc: &Doc) -> Result<(), ConfigError> {
        for (i, step) in self.steps.iter().enumerate() {
            let here = |field: &'static str, message: String| {
                let mut e = doc.error(&crate::toml_path!("step", i, field), format!("step {}: {message}", i + 1));
                e.field = Some(field.to_owned());
                e
            };
            if step.action == ScriptAction::Note && step.note.is_none() {
                let mut e = here("action", "a note action needs `note = \"…\"`".into());
                e.field = Some("note".into());
                return Err(e);
            }
            if let Some(at) = step.at
                && !(0.0..=crate::protocol::limits::PLANNED_SECONDS).contains(&at)
            {
                return Err(here("at", format!("{at} s is outside 0–{} s", crate::protocol::limits::PLANNED_SECONDS)));
            }
            for (field, v) in [("stage", step.stage), ("recording", step.recording), ("cue", step.cue)] {
                if v == Some(0) {
                    return Err(here(field, "counts from 1".into()));
                }
            }
        }
        Ok(())
    }
}
