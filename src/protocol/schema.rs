//! Protocol files (`protocols/*.toml`): a list of typed stages.
//!
//! Stages are an internally tagged enum (`type = "collect"`), so later stage kinds (`train`,
//! `evaluate`, `practice`, `generate`, `functional-task`, `iterate`) are added as new variants
//! without touching the existing ones.

use crate::intent::Intent;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Protocol {
    pub description: String,
    /// Schema version of the file; bumped when a field changes meaning.
    #[serde(default = "one")]
    pub version: u32,
    pub stages: Vec<Stage>,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(tag = "type", rename_all = "kebab-case")]
pub enum Stage {
    Collect(CollectStage),
    Break(BreakStage),
}

impl Stage {
    pub fn kind(&self) -> &'static str {
        match self {
            Stage::Collect(_) => "collect",
            Stage::Break(_) => "break",
        }
    }

    pub fn title(&self) -> String {
        match self {
            Stage::Collect(c) => c.name.clone().unwrap_or_else(|| "data collection".into()),
            Stage::Break(b) => b.name.clone().unwrap_or_else(|| "break".into()),
        }
    }
}

/// Arm position × motor state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Condition {
    #[serde(rename = "arm-on-table/motor-off")]
    ArmOnTableMotorOff,
    #[serde(rename = "arm-on-table/motor-on")]
    ArmOnTableMotorOn,
    #[serde(rename = "arm-off-table/motor-off")]
    ArmOffTableMotorOff,
    #[serde(rename = "arm-off-table/motor-on")]
    ArmOffTableMotorOn,
}

impl Condition {
    pub const ALL: [Condition; 4] = [
        Condition::ArmOnTableMotorOff,
        Condition::ArmOnTableMotorOn,
        Condition::ArmOffTableMotorOff,
        Condition::ArmOffTableMotorOn,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Condition::ArmOnTableMotorOff => "arm-on-table/motor-off",
            Condition::ArmOnTableMotorOn => "arm-on-table/motor-on",
            Condition::ArmOffTableMotorOff => "arm-off-table/motor-off",
            Condition::ArmOffTableMotorOn => "arm-off-table/motor-on",
        }
    }

    /// File-name form: `arm-on-table_motor-off`.
    pub fn slug(self) -> String {
        self.name().replace('/', "_")
    }

    pub fn from_slug(slug: &str) -> Option<Condition> {
        Condition::ALL.into_iter().find(|c| c.slug() == slug)
    }

    pub fn motor_on(self) -> bool {
        matches!(self, Condition::ArmOnTableMotorOn | Condition::ArmOffTableMotorOn)
    }

    pub fn arm_raised(self) -> bool {
        matches!(self, Condition::ArmOffTableMotorOff | Condition::ArmOffTableMotorOn)
    }
}

impl std::fmt::Display for Condition {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// When the runner waits for the operator to press Enter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum PromptPolicy {
    /// Before the first recording of each condition (the OT changes arm position or motor state).
    #[default]
    Condition,
    /// Before every recording.
    Recording,
    Never,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CollectStage {
    pub name: Option<String>,
    pub conditions: Vec<Condition>,
    #[serde(default = "one")]
    pub recordings_per_condition: u32,
    /// Rounds per recording; one round is the cue order once (relax → open → relax → close).
    #[serde(default = "three")]
    pub rounds: u32,
    #[serde(default = "five")]
    pub cue_seconds: f64,
    #[serde(default = "standard_round")]
    pub cue_order: Vec<Intent>,
    /// Ends each recording with one more relax cue, as the lab's protocol does.
    #[serde(default = "yes")]
    pub final_relax: bool,
    /// In motor-on conditions the orthosis is commanded this long after an open/close cue.
    #[serde(default = "one_f")]
    pub motor_delay_seconds: f64,
    /// 1-based recordings (within each condition) used for training; the rest are held out.
    /// Empty means all are training recordings.
    #[serde(default)]
    pub training_recordings: Vec<u32>,
    #[serde(default)]
    pub prompt: PromptPolicy,
    /// Rest between two recordings of the same condition (no prompt).
    #[serde(default = "five")]
    pub rest_seconds: f64,
}

impl CollectStage {
    pub fn is_training(&self, k: u32) -> bool {
        self.training_recordings.is_empty() || self.training_recordings.contains(&k)
    }

    /// The cues of one recording, in order.
    pub fn cues(&self) -> Vec<Intent> {
        let mut cues: Vec<Intent> = (0..self.rounds).flat_map(|_| self.cue_order.iter().copied()).collect();
        if self.final_relax {
            cues.push(Intent::Relax);
        }
        cues
    }

    pub fn recording_seconds(&self) -> f64 {
        self.cues().len() as f64 * self.cue_seconds
    }

    pub fn recording_count(&self) -> usize {
        self.conditions.len() * self.recordings_per_condition as usize
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BreakStage {
    pub name: Option<String>,
    pub seconds: f64,
    /// What the OT tells the subject ("take the orthosis off, drink some water").
    pub message: Option<String>,
}

fn one() -> u32 {
    1
}
fn three() -> u32 {
    3
}
fn five() -> f64 {
    5.0
}
fn one_f() -> f64 {
    1.0
}
fn yes() -> bool {
    true
}
fn standard_round() -> Vec<Intent> {
    vec![Intent::Relax, Intent::Open, Intent::Relax, Intent::Close]
}

impl Protocol {
    /// Checks what serde cannot: returns `(stage index, field, message)` for the first problem.
    pub fn validate(&self) -> Result<(), (Option<usize>, &'static str, String)> {
        if self.stages.is_empty() {
            return Err((None, "stages", "a protocol needs at least one stage".into()));
        }
        for (i, stage) in self.stages.iter().enumerate() {
            match stage {
                Stage::Collect(c) => {
                    if c.conditions.is_empty() {
                        return Err((Some(i), "conditions", "list at least one condition".into()));
                    }
                    if c.recordings_per_condition == 0 {
                        return Err((Some(i), "recordings_per_condition", "must be at least 1".into()));
                    }
                    if c.rounds == 0 {
                        return Err((Some(i), "rounds", "must be at least 1".into()));
                    }
                    if !(c.cue_seconds > 0.0 && c.cue_seconds <= 60.0) {
                        return Err((Some(i), "cue_seconds", format!("{} is outside 0 < s ≤ 60", c.cue_seconds)));
                    }
                    if c.cue_order.is_empty() {
                        return Err((Some(i), "cue_order", "list at least one cue".into()));
                    }
                    if !(0.0..c.cue_seconds).contains(&c.motor_delay_seconds) {
                        return Err((
                            Some(i),
                            "motor_delay_seconds",
                            format!(
                                "{} must be ≥ 0 and shorter than cue_seconds ({})",
                                c.motor_delay_seconds, c.cue_seconds
                            ),
                        ));
                    }
                    if let Some(k) = c.training_recordings.iter().find(|k| **k == 0 || **k > c.recordings_per_condition)
                    {
                        return Err((
                            Some(i),
                            "training_recordings",
                            format!(
                                "recording {k} does not exist: valid values are 1..={}",
                                c.recordings_per_condition
                            ),
                        ));
                    }
                    if c.rest_seconds < 0.0 {
                        return Err((Some(i), "rest_seconds", "must be ≥ 0".into()));
                    }
                }
                Stage::Break(b) => {
                    if !(b.seconds >= 0.0) {
                        return Err((Some(i), "seconds", "must be ≥ 0".into()));
                    }
                }
            }
        }
        Ok(())
    }

    /// Total planned duration in seconds, without prompts (for "about N minutes" displays).
    pub fn planned_seconds(&self) -> f64 {
        self.stages
            .iter()
            .map(|s| match s {
                Stage::Collect(c) => {
                    let n = c.recording_count() as f64;
                    n * c.recording_seconds()
                        + (c.conditions.len() as f64) * (c.recordings_per_condition as f64 - 1.0) * c.rest_seconds
                }
                Stage::Break(b) => b.seconds,
            })
            .sum()
    }

    pub fn recording_count(&self) -> usize {
        self.stages.iter().map(|s| if let Stage::Collect(c) = s { c.recording_count() } else { 0 }).sum()
    }
}
