//! Protocol files (`protocols/*.toml`): a list of typed stages.
//!
//! Stages are an internally tagged enum (`type = "collect"`). An `iterate` stage repeats a block
//! (reciprocal learning: collect → train → evaluate → practice); the runner flattens it.

use crate::model_spec::ModelConfig;
use crate::vocab::Intent;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Protocol {
    pub description: String,
    /// Schema version of the file; bumped when a field changes meaning.
    #[serde(default = "one")]
    pub version: u32,
    /// The conditions the stages may name (default: the thesis's four). A name outside it is
    /// refused, so a typo is caught instead of becoming a condition of its own.
    #[serde(default = "thesis_conditions", skip_serializing_if = "is_thesis")]
    pub conditions: Vec<Condition>,
    /// What the probability bars show the subject: the classifier's probabilities, or a sham
    /// for control experiments (reciprocal learning's frozen-bars row).
    #[serde(default, skip_serializing_if = "Bars::is_classifier")]
    pub bars: Bars,
    pub stages: Vec<Stage>,
}

/// What the feedback bars (screen and LED) show while the classifier runs live. The motor always
/// follows the classifier's real decisions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Bars {
    /// The classifier's probabilities.
    #[default]
    Classifier,
    /// The probabilities of the first sample of each live run, held: bars that answer nothing.
    Frozen,
    /// The probabilities of a random earlier sample of the same live run (the last 30 s): bars
    /// that move as usual but not with what the subject does.
    Shuffled,
}

impl Bars {
    pub fn is_classifier(&self) -> bool {
        *self == Bars::Classifier
    }
}

fn thesis_conditions() -> Vec<Condition> {
    Condition::THESIS.to_vec()
}

fn is_thesis(c: &[Condition]) -> bool {
    c == Condition::THESIS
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
    /// Planned seconds of this stage, without prompts or training (as [`Protocol::planned_seconds`]).
    pub fn planned_seconds(&self) -> f64 {
        stage_seconds(self)
    }

    pub fn kind(&self) -> StageKind {
        match self {
            Stage::Collect(_) => StageKind::Collect,
            Stage::Break(_) => StageKind::Break,
            Stage::Train(_) => StageKind::Train,
            Stage::Evaluate(_) => StageKind::Evaluate,
            Stage::Practice(_) => StageKind::Practice,
            Stage::FunctionalTask(_) => StageKind::FunctionalTask,
            Stage::Generate(_) => StageKind::Generate,
            Stage::Iterate(_) => StageKind::Iterate,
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

/// Which kind a stage is, by its TOML `type` (the runner's commands, the live classifier and the
/// screens name it so, and the compiler checks every match).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StageKind {
    Collect,
    Break,
    Train,
    Evaluate,
    Practice,
    FunctionalTask,
    Generate,
    Iterate,
}

impl StageKind {
    /// As the protocol files and the session log write it.
    pub fn name(self) -> &'static str {
        match self {
            StageKind::Collect => "collect",
            StageKind::Break => "break",
            StageKind::Train => "train",
            StageKind::Evaluate => "evaluate",
            StageKind::Practice => "practice",
            StageKind::FunctionalTask => "functional-task",
            StageKind::Generate => "generate",
            StageKind::Iterate => "iterate",
        }
    }
}

impl std::fmt::Display for StageKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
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

/// The condition a recording is taken in: a name from a vocabulary, not a closed list.
///
/// Two shapes: `<posture>/<motor-off|motor-on>` (the thesis's `arm-on-table/motor-off`, the lab's
/// `hanging/motor-on`), and a free-form task condition without a motor state (`open-only`,
/// `arm-movement-1`), recorded with the motor off. Names are lowercase letters, digits and `-`
/// (so a file stem `<posture>_<motor>_<k>` reads back unambiguously). Interned, so a condition
/// stays `Copy`; at most [`Condition::MAX_NAMES`] distinct names exist in one process.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Condition(&'static str);

impl Serialize for Condition {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.0)
    }
}

impl<'de> Deserialize<'de> for Condition {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        Condition::new(&name).map_err(serde::de::Error::custom)
    }
}

impl Condition {
    pub const ARM_ON_TABLE_MOTOR_OFF: Condition = Condition("arm-on-table/motor-off");
    pub const ARM_ON_TABLE_MOTOR_ON: Condition = Condition("arm-on-table/motor-on");
    pub const ARM_OFF_TABLE_MOTOR_OFF: Condition = Condition("arm-off-table/motor-off");
    pub const ARM_OFF_TABLE_MOTOR_ON: Condition = Condition("arm-off-table/motor-on");
    /// The thesis's four conditions, the default vocabulary.
    pub const THESIS: [Condition; 4] = [
        Condition::ARM_ON_TABLE_MOTOR_OFF,
        Condition::ARM_ON_TABLE_MOTOR_ON,
        Condition::ARM_OFF_TABLE_MOTOR_OFF,
        Condition::ARM_OFF_TABLE_MOTOR_ON,
    ];
    /// Longest name.
    pub const MAX_LEN: usize = 48;
    /// Distinct names one process interns (a protocol library uses a few dozen).
    pub const MAX_NAMES: usize = 4096;
    /// Postures in which the arm is held up against gravity (the simulator raises the arm's
    /// EMG in them): the thesis's `arm-off-table` and the lab's `unsupported`.
    const RAISED_POSTURES: [&'static str; 2] = ["arm-off-table", "unsupported"];

    /// Checks and interns a name.
    pub fn new(name: &str) -> Result<Condition, String> {
        if name.is_empty() || name.len() > Self::MAX_LEN {
            return Err(format!("condition `{name}`: use 1 to {} characters", Self::MAX_LEN));
        }
        let word = |w: &str| {
            !w.is_empty()
                && !w.starts_with('-')
                && !w.ends_with('-')
                && w.bytes().all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-')
        };
        match name.split_once('/') {
            Some((posture, motor)) => {
                if !word(posture) || !(motor == "motor-off" || motor == "motor-on") {
                    return Err(format!(
                        "condition `{name}`: write `<posture>/motor-off` or `<posture>/motor-on` (posture in \
                         lowercase letters, digits and -)"
                    ));
                }
            }
            None if !word(name) => {
                return Err(format!(
                    "condition `{name}`: use lowercase letters, digits and - (or `<posture>/motor-on|motor-off`)"
                ));
            }
            None => {}
        }
        if let Some(c) = Condition::THESIS.into_iter().find(|c| c.0 == name) {
            return Ok(c);
        }
        static NAMES: std::sync::Mutex<std::collections::BTreeSet<&'static str>> =
            std::sync::Mutex::new(std::collections::BTreeSet::new());
        let mut names = NAMES.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(n) = names.get(name) {
            return Ok(Condition(n));
        }
        if names.len() >= Self::MAX_NAMES {
            return Err(format!("condition `{name}`: more than {} distinct condition names", Self::MAX_NAMES));
        }
        // Leaked on purpose: the set is capped, and a `&'static str` keeps conditions `Copy`.
        let interned: &'static str = Box::leak(name.to_owned().into_boxed_str());
        names.insert(interned);
        Ok(Condition(interned))
    }

    pub fn name(self) -> &'static str {
        self.0
    }

    /// The posture part (`arm-on-table`), or the task condition's whole name.
    pub fn posture(self) -> &'static str {
        self.0.split_once('/').map_or(self.0, |(p, _)| p)
    }

    /// A task condition (`open-only`) rather than posture × motor.
    pub fn is_task(self) -> bool {
        !self.0.contains('/')
    }

    /// File-name form: `arm-on-table_motor-off`.
    pub fn slug(self) -> String {
        self.name().replace('/', "_")
    }

    pub fn from_slug(slug: &str) -> Option<Condition> {
        Condition::new(&slug.replacen('_', "/", 1)).ok()
    }

    pub fn motor_on(self) -> bool {
        self.0.ends_with("/motor-on")
    }

    pub fn arm_raised(self) -> bool {
        Self::RAISED_POSTURES.contains(&self.posture())
    }
}

impl Default for Condition {
    fn default() -> Self {
        Condition::ARM_ON_TABLE_MOTOR_OFF
    }
}

impl std::str::FromStr for Condition {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Condition::new(s)
    }
}

impl std::fmt::Debug for Condition {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Condition({})", self.0)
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
    /// Every recording of the stage is held out: a test set (SemiEMG's three complete data sets).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub held_out: bool,
}

impl CollectStage {
    pub fn is_training(&self, k: u32) -> bool {
        !self.held_out && (self.training_recordings.is_empty() || self.training_recordings.contains(&k))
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

/// Where a stage is written: `stages[top]`, or `stages[top].first[i]` / `.then[i]` inside an
/// iterate block.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StageAt {
    pub top: usize,
    pub within: Option<(&'static str, usize)>,
}

/// A problem `validate` found: where, which field, what.
pub type Invalid = (Option<StageAt>, &'static str, String);

/// The schema version this orthotact reads.
pub const VERSION: u32 = 1;

/// Limits of the numbers a protocol may hold (documented in docs/protocols.md). They keep every
/// protocol runnable: no count or duration can overflow the clock, exhaust memory or hang.
pub mod limits {
    /// A session's planned length (recordings, rests, breaks, live stages), seconds: a day.
    pub const PLANNED_SECONDS: f64 = 86_400.0;
    pub const STAGES: usize = 1000;
    /// Stages of the protocol with its iterate blocks unrolled.
    pub const FLAT_STAGES: u64 = 10_000;
    pub const CONDITIONS: usize = 16;
    /// Conditions one protocol may declare.
    pub const VOCABULARY: usize = 64;
    pub const RECORDINGS_PER_CONDITION: u32 = 100;
    pub const ROUNDS: u32 = 100;
    pub const CUES_PER_ROUND: usize = 32;
    pub const CUE_SECONDS: f64 = 60.0;
    pub const REST_SECONDS: f64 = 3600.0;
    pub const BREAK_SECONDS: f64 = 4.0 * 3600.0;
    pub const LIVE_SECONDS: f64 = 3600.0;
    pub const ITERATIONS: u32 = 100;
}

fn within(value: f64, low: f64, high: f64, low_open: bool) -> bool {
    value.is_finite() && (if low_open { value > low } else { value >= low }) && value <= high
}

fn check_collect(c: &CollectStage, trained: bool) -> Result<(), (&'static str, String)> {
    use limits::*;
    if c.conditions.is_empty() {
        return Err(("conditions", "list at least one condition".into()));
    }
    if c.conditions.len() > CONDITIONS {
        return Err(("conditions", format!("{} conditions: at most {CONDITIONS}", c.conditions.len())));
    }
    if !(1..=RECORDINGS_PER_CONDITION).contains(&c.recordings_per_condition) {
        return Err((
            "recordings_per_condition",
            format!("{} is outside 1..={RECORDINGS_PER_CONDITION}", c.recordings_per_condition),
        ));
    }
    if !(1..=ROUNDS).contains(&c.rounds) {
        return Err(("rounds", format!("{} is outside 1..={ROUNDS}", c.rounds)));
    }
    if !within(c.cue_seconds, 0.0, CUE_SECONDS, true) {
        return Err(("cue_seconds", format!("{} is outside 0 < s ≤ {CUE_SECONDS}", c.cue_seconds)));
    }
    if c.cue_order.is_empty() || c.cue_order.len() > CUES_PER_ROUND {
        return Err(("cue_order", format!("list 1 to {CUES_PER_ROUND} cues")));
    }
    if !(0.0..c.cue_seconds).contains(&c.motor_delay_seconds) {
        return Err((
            "motor_delay_seconds",
            format!("{} must be ≥ 0 and shorter than cue_seconds ({})", c.motor_delay_seconds, c.cue_seconds),
        ));
    }
    if let Some(k) = c.training_recordings.iter().find(|k| **k == 0 || **k > c.recordings_per_condition) {
        return Err((
            "training_recordings",
            format!("recording {k} does not exist: valid values are 1..={}", c.recordings_per_condition),
        ));
    }
    if c.held_out && !c.training_recordings.is_empty() {
        return Err(("held_out", "a held-out stage trains on none of its recordings: drop training_recordings".into()));
    }
    if !within(c.rest_seconds, 0.0, REST_SECONDS, false) {
        return Err(("rest_seconds", format!("{} is outside 0 ≤ s ≤ {REST_SECONDS}", c.rest_seconds)));
    }
    if c.control == Control::Classifier && !trained {
        return Err(("control", "classifier control needs a train stage before this one".into()));
    }
    if c.feedback && c.control != Control::Classifier {
        return Err(("feedback", "feedback shows the classifier: set control = \"classifier\"".into()));
    }
    Ok(())
}

fn check_live(l: &LiveStage, trained: bool) -> Result<(), (&'static str, String)> {
    use limits::*;
    if !within(l.seconds, 0.0, LIVE_SECONDS, true) {
        return Err(("seconds", format!("{} is outside 0 < s ≤ {LIVE_SECONDS}", l.seconds)));
    }
    if l.cue_order.len() > CUES_PER_ROUND {
        return Err(("cue_order", format!("list at most {CUES_PER_ROUND} cues")));
    }
    if !l.cue_order.is_empty() && !within(l.cue_seconds, 0.0, CUE_SECONDS, true) {
        return Err(("cue_seconds", format!("{} is outside 0 < s ≤ {CUE_SECONDS}", l.cue_seconds)));
    }
    if !trained {
        return Err(("type", "a live stage needs a train stage before it".into()));
    }
    Ok(())
}

/// One stage's own checks; `trained` says whether a train stage runs before it.
fn check_stage(stage: &Stage, trained: bool, vocabulary: &[Condition]) -> Result<(), (&'static str, String)> {
    if let Stage::Collect(c) = stage
        && let Some(unknown) = c.conditions.iter().find(|c| !vocabulary.contains(c))
    {
        let names: Vec<&str> = vocabulary.iter().map(|c| c.name()).collect();
        let hint = crate::text::closest(unknown.name(), names.iter().copied())
            .map(|n| format!("did you mean `{n}`? "))
            .unwrap_or_default();
        return Err((
            "conditions",
            format!(
                "`{unknown}` is not one of this protocol's conditions ({}): {hint}a new one is declared in the \
                 top-level `conditions` list",
                names.join(", ")
            ),
        ));
    }
    match stage {
        Stage::Collect(c) => check_collect(c, trained),
        Stage::Break(b) if !within(b.seconds, 0.0, limits::BREAK_SECONDS, false) => {
            Err(("seconds", format!("{} is outside 0 ≤ s ≤ {}", b.seconds, limits::BREAK_SECONDS)))
        }
        Stage::Break(_) => Ok(()),
        Stage::Train(t) => t.model.check(),
        Stage::Evaluate(_) if !trained => Err(("type", "an evaluate stage needs a train stage before it".into())),
        Stage::Evaluate(_) => Ok(()),
        Stage::Practice(l) | Stage::FunctionalTask(l) => check_live(l, trained),
        Stage::Generate(g) => {
            if !(1..=100_000).contains(&g.per_intent) {
                return Err(("per_intent", format!("{} is outside 1..=100000", g.per_intent)));
            }
            if !(1..=255).contains(&g.prompt) {
                return Err(("prompt", format!("{} frames: use 1..=255", g.prompt)));
            }
            Ok(())
        }
        Stage::Iterate(_) => Err(("first", "iterate stages cannot be nested".into())),
    }
}

/// Seconds a stage is planned to take (recordings, rests, breaks, live stages; not prompts or
/// training).
fn stage_seconds(stage: &Stage) -> f64 {
    match stage {
        Stage::Collect(c) => {
            let n = c.recording_count() as f64;
            n * c.recording_seconds()
                + (c.conditions.len() as f64) * (c.recordings_per_condition as f64 - 1.0) * c.rest_seconds
        }
        Stage::Break(b) => b.seconds,
        Stage::Practice(l) | Stage::FunctionalTask(l) => l.seconds,
        Stage::Iterate(it) => {
            let first: f64 = it.first.iter().map(stage_seconds).sum();
            let then: f64 = if it.then.is_empty() { first } else { it.then.iter().map(stage_seconds).sum() };
            first + then * (it.iterations.saturating_sub(1)) as f64
        }
        _ => 0.0,
    }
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

    /// Checks what serde cannot: returns `(where, field, message)` for the first problem. Every
    /// count and duration is bounded before anything is unrolled or multiplied, so validating a
    /// hostile file is as quick as validating a good one.
    pub fn validate(&self) -> Result<(), Invalid> {
        let at = |top: usize| Some(StageAt { top, within: None });
        if self.version != VERSION {
            return Err((
                None,
                "version",
                format!("version {}: this orthotact reads protocol version {VERSION}", self.version),
            ));
        }
        if self.stages.is_empty() {
            return Err((None, "stages", "a protocol needs at least one stage".into()));
        }
        if self.conditions.is_empty() || self.conditions.len() > limits::VOCABULARY {
            return Err((None, "conditions", format!("list 1 to {} conditions", limits::VOCABULARY)));
        }
        if self.stages.len() > limits::STAGES {
            return Err((None, "stages", format!("{} stages: at most {}", self.stages.len(), limits::STAGES)));
        }
        let mut trained = false;
        let mut flat: u64 = 0;
        for (top, stage) in self.stages.iter().enumerate() {
            let Stage::Iterate(it) = stage else {
                check_stage(stage, trained, &self.conditions).map_err(|(f, m)| (at(top), f, m))?;
                trained |= matches!(stage, Stage::Train(_));
                flat += 1;
                continue;
            };
            if !(1..=limits::ITERATIONS).contains(&it.iterations) {
                return Err((
                    at(top),
                    "iterations",
                    format!("{} is outside 1..={}", it.iterations, limits::ITERATIONS),
                ));
            }
            if it.first.is_empty() {
                return Err((at(top), "first", "list the stages of the first iteration".into()));
            }
            // Each block once, in the order it first runs: the first iteration, then the others.
            for (block, stages) in [("first", &it.first), ("then", &it.then)] {
                for (i, s) in stages.iter().enumerate() {
                    let here = Some(StageAt { top, within: Some((block, i)) });
                    check_stage(s, trained, &self.conditions).map_err(|(f, m)| (here, f, m))?;
                    trained |= matches!(s, Stage::Train(_));
                }
            }
            let block = it.first.len().max(it.then.len()) as u64;
            flat += block * it.iterations as u64;
        }
        if flat > limits::FLAT_STAGES {
            return Err((
                None,
                "stages",
                format!("{flat} stages once iterations are unrolled: at most {}", limits::FLAT_STAGES),
            ));
        }
        let planned = self.planned_seconds();
        if planned > limits::PLANNED_SECONDS {
            return Err((
                None,
                "stages",
                format!(
                    "the protocol is planned to take {:.1} h: longer than a day ({} h) is refused",
                    planned / 3600.0,
                    limits::PLANNED_SECONDS / 3600.0
                ),
            ));
        }
        Ok(())
    }

    /// Total planned duration in seconds, without prompts or training (for "about N minutes").
    pub fn planned_seconds(&self) -> f64 {
        self.stages.iter().map(stage_seconds).sum()
    }

    pub fn recording_count(&self) -> usize {
        let count = |stages: &[Stage]| -> usize {
            stages.iter().map(|s| if let Stage::Collect(c) = s { c.recording_count() } else { 0 }).sum()
        };
        self.stages
            .iter()
            .map(|s| match s {
                Stage::Iterate(it) => {
                    let then = if it.then.is_empty() { count(&it.first) } else { count(&it.then) };
                    count(&it.first) + then * it.iterations.saturating_sub(1) as usize
                }
                s => count(std::slice::from_ref(s)),
            })
            .sum()
    }
}
