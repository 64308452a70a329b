//! Protocol files (`protocols/*.toml`): a list of typed stages.
//!
//! Stages are an internally tagged enum (`type = "collect"`). An `iterate` stage repeats a block
//! (reciprocal learning: collect → train → evaluate → practice); the runner flattens it.

use crate::intent::Intent;
use crate::intent::model::ModelConfig;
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
    Train(TrainStage),
    Evaluate(EvaluateStage),
    Practice(LiveStage),
    FunctionalTask(LiveStage),
    Generate(GenerateStage),
    Iterate(IterateStage),
}

impl Stage {
    pub fn kind(&self) -> &'static str {
        match self {
            Stage::Collect(_) => "collect",
            Stage::Break(_) => "break",
            Stage::Train(_) => "train",
            Stage::Evaluate(_) => "evaluate",
            Stage::Practice(_) => "practice",
            Stage::FunctionalTask(_) => "functional-task",
            Stage::Generate(_) => "generate",
            Stage::Iterate(_) => "iterate",
        }
    }

    pub fn title(&self) -> String {
        let (name, default) = match self {
            Stage::Collect(c) => (&c.name, "data collection"),
            Stage::Break(b) => (&b.name, "break"),
            Stage::Train(t) => (&t.name, "classifier training"),
            Stage::Evaluate(e) => (&e.name, "evaluation"),
            Stage::Practice(p) => (&p.name, "practice with feedback"),
            Stage::FunctionalTask(p) => (&p.name, "functional task"),
            Stage::Generate(g) => (&g.name, "synthetic data"),
            Stage::Iterate(i) => (&i.name, "iterations"),
        };
        name.clone().unwrap_or_else(|| default.into())
    }
}

/// Who moves the orthosis during a recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Control {
    /// The protocol commands it about 1 s after each cue in motor-on conditions (iteration 1).
    #[default]
    Operator,
    /// The live classifier drives it at 5 Hz (reciprocal learning, iterations ≥ 2).
    Classifier,
}

/// Which recordings a train stage learns from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum TrainData {
    /// The training recordings of the current iteration (or of the whole session outside one).
    #[default]
    Iteration,
    /// Every training recording of the session so far.
    Session,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TrainStage {
    pub name: Option<String>,
    #[serde(default)]
    pub model: ModelConfig,
    #[serde(default)]
    pub data: TrainData,
    /// Wait for the operator to look at the accuracies before going on.
    #[serde(default = "yes")]
    pub review: bool,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EvaluateStage {
    pub name: Option<String>,
}

/// A stage under live classifier control: practice with the bars, or the functional task.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LiveStage {
    pub name: Option<String>,
    #[serde(default = "two_minutes")]
    pub seconds: f64,
    /// Cues the OT gives while practising; none for a free task.
    #[serde(default = "practice_round")]
    pub cue_order: Vec<Intent>,
    #[serde(default = "five")]
    pub cue_seconds: f64,
    /// Show the probability bars (and the orthosis LED bars).
    #[serde(default = "yes")]
    pub feedback: bool,
    /// Let the classifier drive the orthosis.
    #[serde(default = "yes")]
    pub motor: bool,
    /// What the OT tells the subject.
    pub instructions: Option<String>,
}

/// ChatEMG: synthetic sequences of every intent, prompted from the recordings just made, added to
/// the training data of the next `train` stage.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GenerateStage {
    pub name: Option<String>,
    /// Folder with `relax.json`, `open.json`, `close.json` (`orthotact chatemg train`); relative
    /// paths are under `<data-dir>/models/`.
    #[serde(default = "chatemg_models")]
    pub models: String,
    #[serde(default = "thousand")]
    pub per_intent: u32,
    /// Prompt frames (1.5 s at 100 Hz).
    #[serde(default = "prompt_frames")]
    pub prompt: u32,
}

fn chatemg_models() -> String {
    "chatemg".into()
}
fn thousand() -> u32 {
    1000
}
fn prompt_frames() -> u32 {
    150
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct IterateStage {
    pub name: Option<String>,
    pub iterations: u32,
    /// The stages of iteration 1.
    pub first: Vec<Stage>,
    /// The stages of iterations ≥ 2 (the first block again when empty).
    #[serde(default)]
    pub then: Vec<Stage>,
}

impl IterateStage {
    pub fn block(&self, iteration: u32) -> &[Stage] {
        if iteration <= 1 || self.then.is_empty() { &self.first } else { &self.then }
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
    #[serde(default)]
    pub control: Control,
    /// Show the live probability bars while recording (classifier control only).
    #[serde(default)]
    pub feedback: bool,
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
fn two_minutes() -> f64 {
    120.0
}
fn practice_round() -> Vec<Intent> {
    vec![Intent::Open, Intent::Relax, Intent::Close, Intent::Relax]
}
fn standard_round() -> Vec<Intent> {
    vec![Intent::Relax, Intent::Open, Intent::Relax, Intent::Close]
}

/// One stage of the flattened protocol: iterate blocks unrolled.
#[derive(Debug, Clone, PartialEq)]
pub struct FlatStage {
    pub stage: Stage,
    /// 1-based iteration inside an `iterate` stage; 0 outside one.
    pub iteration: u32,
    /// Index of the top-level stage it comes from (error messages point there).
    pub top: usize,
}

type Invalid = (Option<usize>, &'static str, String);

fn check_collect(i: usize, c: &CollectStage, trained: bool) -> Result<(), Invalid> {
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
            format!("{} must be ≥ 0 and shorter than cue_seconds ({})", c.motor_delay_seconds, c.cue_seconds),
        ));
    }
    if let Some(k) = c.training_recordings.iter().find(|k| **k == 0 || **k > c.recordings_per_condition) {
        return Err((
            Some(i),
            "training_recordings",
            format!("recording {k} does not exist: valid values are 1..={}", c.recordings_per_condition),
        ));
    }
    if c.rest_seconds < 0.0 {
        return Err((Some(i), "rest_seconds", "must be ≥ 0".into()));
    }
    if c.control == Control::Classifier && !trained {
        return Err((Some(i), "control", "classifier control needs a train stage before this one".into()));
    }
    if c.feedback && c.control != Control::Classifier {
        return Err((Some(i), "feedback", "feedback shows the classifier: set control = \"classifier\"".into()));
    }
    Ok(())
}

fn check_live(i: usize, l: &LiveStage, trained: bool) -> Result<(), Invalid> {
    if !(l.seconds > 0.0 && l.seconds <= 3600.0) {
        return Err((Some(i), "seconds", format!("{} is outside 0 < s ≤ 3600", l.seconds)));
    }
    if !l.cue_order.is_empty() && !(l.cue_seconds > 0.0 && l.cue_seconds <= 60.0) {
        return Err((Some(i), "cue_seconds", format!("{} is outside 0 < s ≤ 60", l.cue_seconds)));
    }
    if !trained {
        return Err((Some(i), "type", "a live stage needs a train stage before it".into()));
    }
    Ok(())
}

impl Protocol {
    /// The stages in the order they run, iterate blocks unrolled.
    pub fn flatten(&self) -> Vec<FlatStage> {
        let mut out = Vec::new();
        for (top, stage) in self.stages.iter().enumerate() {
            match stage {
                Stage::Iterate(it) => {
                    for n in 1..=it.iterations {
                        for s in it.block(n) {
                            out.push(FlatStage { stage: s.clone(), iteration: n, top });
                        }
                    }
                }
                s => out.push(FlatStage { stage: s.clone(), iteration: 0, top }),
            }
        }
        out
    }

    /// Checks what serde cannot: returns `(stage index, field, message)` for the first problem.
    pub fn validate(&self) -> Result<(), Invalid> {
        if self.stages.is_empty() {
            return Err((None, "stages", "a protocol needs at least one stage".into()));
        }
        for (i, stage) in self.stages.iter().enumerate() {
            if let Stage::Iterate(it) = stage {
                if it.iterations == 0 {
                    return Err((Some(i), "iterations", "must be at least 1".into()));
                }
                if it.first.is_empty() {
                    return Err((Some(i), "first", "list the stages of the first iteration".into()));
                }
                if it.first.iter().chain(&it.then).any(|s| matches!(s, Stage::Iterate(_))) {
                    return Err((Some(i), "first", "iterate stages cannot be nested".into()));
                }
            }
        }
        let mut trained = false;
        for f in self.flatten() {
            let i = f.top;
            match &f.stage {
                Stage::Collect(c) => check_collect(i, c, trained)?,
                Stage::Break(b) => {
                    if !(b.seconds >= 0.0) {
                        return Err((Some(i), "seconds", "must be ≥ 0".into()));
                    }
                }
                Stage::Train(_) => trained = true,
                Stage::Evaluate(_) if !trained => {
                    return Err((Some(i), "type", "an evaluate stage needs a train stage before it".into()));
                }
                Stage::Evaluate(_) => {}
                Stage::Practice(l) | Stage::FunctionalTask(l) => check_live(i, l, trained)?,
                Stage::Generate(g) => {
                    if !(1..=100_000).contains(&g.per_intent) {
                        return Err((Some(i), "per_intent", format!("{} is outside 1..=100000", g.per_intent)));
                    }
                    if !(1..=255).contains(&g.prompt) {
                        return Err((Some(i), "prompt", format!("{} frames: use 1..=255", g.prompt)));
                    }
                }
                Stage::Iterate(_) => unreachable!("flattened"),
            }
        }
        Ok(())
    }

    /// Total planned duration in seconds, without prompts or training (for "about N minutes").
    pub fn planned_seconds(&self) -> f64 {
        self.flatten()
            .iter()
            .map(|f| match &f.stage {
                Stage::Collect(c) => {
                    let n = c.recording_count() as f64;
                    n * c.recording_seconds()
                        + (c.conditions.len() as f64) * (c.recordings_per_condition as f64 - 1.0) * c.rest_seconds
                }
                Stage::Break(b) => b.seconds,
                Stage::Practice(l) | Stage::FunctionalTask(l) => l.seconds,
                _ => 0.0,
            })
            .sum()
    }

    pub fn recording_count(&self) -> usize {
        self.flatten().iter().map(|f| if let Stage::Collect(c) = &f.stage { c.recording_count() } else { 0 }).sum()
    }
}
