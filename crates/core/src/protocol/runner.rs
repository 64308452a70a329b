//! The protocol runner: a pure state machine. `step(event, now)` returns the commands the engine
//! must carry out (start a recording, show a cue, move the motor, …). It never reads a clock,
//! touches a device or a file, so every transition is testable on its own.

use super::schema::{
    CollectStage, Condition, Control, FlatStage, LiveStage, PromptPolicy, Protocol, Stage, StageKind, TrainData,
};
use crate::clock::{Nanos, secs};
use crate::model_spec::ModelConfig;
use crate::vocab::{Intent, MotorCommand};
use serde::{Deserialize, Serialize};

/// An operator action the runner accepts in its current phase (the kinds of [`OperatorAction`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AvailableAction {
    Continue,
    Pause,
    Resume,
    /// Redo a recording; at a training review, retrain.
    Redo,
    /// At a training review: record the iteration again.
    Back,
    /// At a training review: record one of the iteration's recordings again, in its place.
    RecordOneAgain,
    Skip,
    Abort,
    Note,
}

/// What an operator can do to the protocol (from a key, a headless script or a test).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OperatorAction {
    /// Answers a prompt ("ready for the next condition") or ends a break early.
    Continue,
    Pause,
    Resume,
    /// Discards the current recording (kept on disk as an attempt) and starts it again.
    Redo,
    /// Skips the current recording or break.
    Skip,
    Note(String),
    /// Stops the session; everything recorded so far is saved.
    Abort,
    /// At a training review: collect the iteration's recordings again.
    Back,
    /// At a training review: record the iteration's recording `k` of `condition` again; the
    /// new take replaces it in training (the old file stays in the session, marked replaced).
    RecordOneAgain {
        condition: Condition,
        k: u32,
    },
}

#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// Time has moved to `now`.
    Tick,
    Operator(OperatorAction),
    /// A background job the runner asked for (training, evaluation) has ended.
    JobDone {
        ok: bool,
    },
}

/// One planned recording: `k` is 1-based within its condition.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct RecordingId {
    pub stage: usize,
    pub condition: Condition,
    pub k: u32,
    /// 1-based iteration of reciprocal learning; 0 outside an `iterate` stage.
    #[serde(default)]
    pub iteration: u32,
}

impl RecordingId {
    /// `arm-on-table_motor-off_1`, or `it2_arm-on-table_motor-on_1` inside iteration 2.
    pub fn file_stem(&self) -> String {
        match self.iteration {
            0 => format!("{}_{}", self.condition.slug(), self.k),
            n => format!("it{n}_{}_{}", self.condition.slug(), self.k),
        }
    }

    /// Reads a file stem back: `(iteration, condition, k)`; the condition is `None` for a stem
    /// orthotact did not write.
    pub fn parse_stem(stem: &str) -> (u32, Option<Condition>, u32) {
        let (iteration, rest) = match stem.strip_prefix("it").and_then(|r| r.split_once('_')) {
            Some((n, rest)) if n.parse::<u32>().is_ok() => (n.parse().unwrap_or(0), rest),
            _ => (0, stem),
        };
        let (slug, k) = rest.rsplit_once('_').unwrap_or((rest, "0"));
        (iteration, Condition::from_slug(slug), k.parse().unwrap_or(0))
    }
}

/// What the runner is waiting for the engine to compute.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum JobKind {
    Train,
    Evaluate,
    Generate,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RecordingOutcome {
    Completed,
    /// Stopped by redo or pause; the recording will be taken again.
    Discarded,
    Skipped,
    Aborted,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    StageStarted {
        index: usize,
        kind: StageKind,
        title: String,
    },
    StageFinished {
        index: usize,
    },
    /// Wait for the operator (`Continue`).
    Prompt {
        question: String,
    },
    StartRecording {
        id: RecordingId,
        attempt: u32,
        training: bool,
        motor_commanded: bool,
        control: Control,
        feedback: bool,
    },
    /// Train a classifier; answer with `Event::JobDone`.
    Train {
        iteration: u32,
        model: ModelConfig,
        data: TrainData,
    },
    /// Evaluate the current classifier on the iteration's held-out recordings; answer with
    /// `Event::JobDone`.
    Evaluate {
        iteration: u32,
    },
    /// Generate synthetic data with ChatEMG; answer with `Event::JobDone`.
    Generate {
        iteration: u32,
        models: String,
        per_intent: u32,
        prompt: u32,
    },
    /// Stop the running job (the operator skipped it).
    CancelJob,
    /// The classifier takes over (practice, functional task).
    LiveStarted {
        kind: StageKind,
        seconds: f64,
        feedback: bool,
        motor: bool,
        instructions: Option<String>,
    },
    /// A cue the OT gives during a live stage (nothing is recorded).
    LiveCue {
        intent: Intent,
        index: usize,
    },
    LiveEnded,
    Cue {
        id: RecordingId,
        index: usize,
        intent: Intent,
        round: u32,
        seconds: f64,
    },
    Motor(MotorCommand),
    EndRecording {
        id: RecordingId,
        attempt: u32,
        outcome: RecordingOutcome,
    },
    BreakStarted {
        seconds: f64,
        message: Option<String>,
    },
    Paused,
    Resumed,
    Note(String),
    /// The next completed recording of `id` replaces the earlier one (set aside, kept).
    Replacing {
        id: RecordingId,
    },
    Finished {
        aborted: bool,
    },
}

/// From resuming to the first cue of the recording a pause interrupted.
pub const GET_READY: Nanos = 3 * crate::clock::NANOS_PER_SEC;

/// Where the runner is.
#[derive(Debug, Clone, PartialEq)]
pub enum Phase {
    NotStarted,
    Prompt {
        question: String,
    },
    Recording {
        cue: usize,
        cue_started: Nanos,
    },
    /// Waiting for a training or evaluation job.
    Job {
        kind: JobKind,
    },
    /// The operator looks at the trained classifier: continue, retrain (redo) or go back.
    Review {
        ok: bool,
    },
    /// Practice or functional task until `until`.
    Live {
        until: Nanos,
        cue: usize,
        cue_started: Nanos,
    },
    Rest {
        until: Nanos,
    },
    /// After a pause (or a released emergency stop) the interrupted recording starts again at
    /// `until`, from its first cue: the subject has [`GET_READY`] to settle first.
    GetReady {
        until: Nanos,
    },
    Break {
        until: Nanos,
    },
    Paused {
        was: Box<Phase>,
        since: Nanos,
    },
    Finished {
        aborted: bool,
    },
}

#[derive(Debug, Clone)]
struct PlannedRecording {
    id: RecordingId,
    training: bool,
    /// Prompt the operator before starting this one.
    prompt: Option<String>,
}

/// A snapshot of the runner for screens and reports.
#[derive(Debug, Clone, PartialEq)]
pub struct RunnerView {
    pub stage_index: usize,
    pub stage_count: usize,
    /// None once the protocol is done.
    pub stage_kind: Option<StageKind>,
    pub stage_title: String,
    pub phase: Phase,
    pub recording: Option<RecordingId>,
    pub attempt: u32,
    pub condition_index: usize,
    pub condition_count: usize,
    pub recordings_per_condition: u32,
    pub cue_index: usize,
    pub cue_count: usize,
    pub cue: Option<Intent>,
    pub next_cue: Option<Intent>,
    pub round: u32,
    pub rounds: u32,
    /// Seconds left in the current cue, rest or break.
    pub remaining_s: f64,
    /// Seconds the current cue, rest or break lasts.
    pub span_s: f64,
    pub recordings_done: usize,
    pub recordings_total: usize,
    pub break_message: Option<String>,
    /// 1-based reciprocal-learning iteration (0 outside one) and how many are planned.
    pub iteration: u32,
    pub iterations: u32,
    /// Seconds left in a practice or functional-task stage.
    pub live_remaining_s: Option<f64>,
    /// Planned seconds still ahead, the current stage's rest included (prompts and training
    /// not counted, as in [`Protocol::planned_seconds`]).
    pub planned_left_s: f64,
    /// Planned seconds until the next break stage starts; `None` when no break is left.
    pub next_break_in_s: Option<f64>,
}

pub struct Runner {
    protocol: Protocol,
    /// The stages in running order (iterate blocks unrolled).
    flat: Vec<FlatStage>,
    stage: usize,
    /// Recordings of the current collect stage and which one is next/current.
    plan: Vec<PlannedRecording>,
    current: usize,
    attempt: u32,
    phase: Phase,
    pending_motor: Option<(Nanos, MotorCommand)>,
    recordings_done: usize,
    recording_started: Nanos,
    /// Cues of one recording of the current collect stage (looked up for every sample).
    cues: Vec<Intent>,
    /// Recordings added by going back to collect again.
    extra_recordings: usize,
    /// The one recording the next collect stage plans, when the operator records it again.
    only: Option<RecordingId>,
}

impl Runner {
    pub fn new(protocol: Protocol) -> Self {
        Runner {
            flat: protocol.flatten(),
            protocol,
            stage: 0,
            plan: Vec::new(),
            current: 0,
            attempt: 0,
            phase: Phase::NotStarted,
            pending_motor: None,
            recordings_done: 0,
            recording_started: 0,
            cues: Vec::new(),
            extra_recordings: 0,
            only: None,
        }
    }

    pub fn protocol(&self) -> &Protocol {
        &self.protocol
    }

    pub fn phase(&self) -> &Phase {
        &self.phase
    }

    pub fn is_finished(&self) -> bool {
        matches!(self.phase, Phase::Finished { .. })
    }

    /// The recording samples belong to right now, if any.
    pub fn active_recording(&self) -> Option<RecordingId> {
        match self.phase {
            Phase::Recording { .. } => self.plan.get(self.current).map(|p| p.id),
            _ => None,
        }
    }

    /// The cue in force right now (the label of a sample taken now).
    pub fn current_cue(&self) -> Option<Intent> {
        match self.phase {
            Phase::Recording { cue, .. } => self.cues.get(cue).copied(),
            _ => None,
        }
    }

    /// Starts the protocol at `now`.
    pub fn start(&mut self, now: Nanos) -> Vec<Command> {
        let mut out = Vec::new();
        if self.phase == Phase::NotStarted {
            self.enter_stage(0, now, &mut out);
        }
        out
    }

    pub fn step(&mut self, event: Event, now: Nanos) -> Vec<Command> {
        let mut out = Vec::new();
        match event {
            Event::Tick => self.advance(now, &mut out),
            Event::Operator(action) => {
                // Catch up first so an action applies to the cue that is really on screen.
                self.advance(now, &mut out);
                self.operator(action, now, &mut out);
            }
            Event::JobDone { ok } => {
                self.advance(now, &mut out);
                self.job_done(ok, now, &mut out);
            }
        }
        out
    }

    fn job_done(&mut self, ok: bool, now: Nanos, out: &mut Vec<Command>) {
        let Phase::Job { kind } = self.phase else { return };
        let review = matches!(self.stage_def(), Some(Stage::Train(t)) if t.review);
        match kind {
            // A failed training always stops for the operator: nothing can run on no model.
            JobKind::Train if review || !ok => self.phase = Phase::Review { ok },
            _ => self.finish_stage(now, out),
        }
    }

    fn stage_def(&self) -> Option<&Stage> {
        self.flat.get(self.stage).map(|f| &f.stage)
    }

    fn iteration(&self) -> u32 {
        self.flat.get(self.stage).map(|f| f.iteration).unwrap_or(0)
    }

    fn collect(&self) -> Option<&CollectStage> {
        match self.stage_def() {
            Some(Stage::Collect(c)) => Some(c),
            _ => None,
        }
    }

    fn live(&self) -> Option<&LiveStage> {
        match self.stage_def() {
            Some(Stage::Practice(l) | Stage::FunctionalTask(l)) => Some(l),
            _ => None,
        }
    }

    fn cue_len(&self) -> Nanos {
        self.collect().map(|c| secs(c.cue_seconds)).unwrap_or(0)
    }

    fn enter_stage(&mut self, index: usize, now: Nanos, out: &mut Vec<Command>) {
        self.stage = index;
        let iteration = self.iteration();
        let Some(stage) = self.stage_def().cloned() else {
            self.phase = Phase::Finished { aborted: false };
            out.push(Command::Finished { aborted: false });
            return;
        };
        out.push(Command::StageStarted { index, kind: stage.kind(), title: stage.title() });
        match stage {
            Stage::Collect(c) => {
                self.cues = c.cues();
                self.plan = plan_recordings(index, iteration, &c);
                if let Some(id) = self.only.take() {
                    self.plan.retain(|p| p.id == id);
                    // A recording taken again is always asked for: the arm and motor need setting up.
                    for p in &mut self.plan {
                        p.prompt.get_or_insert_with(|| {
                            format!("Recording {} again: set up the arm and motor, then start", id.file_stem())
                        });
                    }
                }
                self.current = 0;
                self.begin_recording_or_prompt(now, out);
            }
            Stage::Break(b) => {
                self.plan.clear();
                out.push(Command::BreakStarted { seconds: b.seconds, message: b.message.clone() });
                self.phase = Phase::Break { until: now.saturating_add(secs(b.seconds)) };
            }
            Stage::Train(t) => {
                self.plan.clear();
                out.push(Command::Train { iteration, model: t.model.clone(), data: t.data });
                self.phase = Phase::Job { kind: JobKind::Train };
            }
            Stage::Evaluate(_) => {
                self.plan.clear();
                out.push(Command::Evaluate { iteration });
                self.phase = Phase::Job { kind: JobKind::Evaluate };
            }
            Stage::Generate(g) => {
                self.plan.clear();
                out.push(Command::Generate {
                    iteration,
                    models: g.models.clone(),
                    per_intent: g.per_intent,
                    prompt: g.prompt,
                });
                self.phase = Phase::Job { kind: JobKind::Generate };
            }
            Stage::Practice(ref l) | Stage::FunctionalTask(ref l) => {
                self.plan.clear();
                self.cues = l.cue_order.clone();
                out.push(Command::LiveStarted {
                    kind: stage.kind(),
                    seconds: l.seconds,
                    feedback: l.feedback,
                    motor: l.motor,
                    instructions: l.instructions.clone(),
                });
                self.phase = Phase::Live { until: now.saturating_add(secs(l.seconds)), cue: 0, cue_started: now };
                if let Some(intent) = self.cues.first() {
                    out.push(Command::LiveCue { intent: *intent, index: 0 });
                }
            }
            Stage::Iterate(_) => unreachable!("the runner's stages are flattened"),
        }
    }

    fn end_live(&mut self, now: Nanos, out: &mut Vec<Command>) {
        out.push(Command::LiveEnded);
        self.finish_stage(now, out);
    }

    /// Back to the latest collect stage of this iteration, to record it again.
    fn go_back(&mut self, now: Nanos, out: &mut Vec<Command>) {
        let iteration = self.iteration();
        let target = (0..self.stage)
            .rev()
            .find(|i| self.flat[*i].iteration == iteration && matches!(self.flat[*i].stage, Stage::Collect(_)));
        if let Some(i) = target {
            if let Stage::Collect(c) = &self.flat[i].stage {
                self.extra_recordings += c.recording_count();
            }
            out.push(Command::StageFinished { index: self.stage });
            self.enter_stage(i, now, out);
        }
    }

    /// Back to this iteration's latest collect stage that planned recording `k` of
    /// `condition`, for that recording alone; the stages after it (training) run again.
    /// Nothing happens for a recording this iteration did not plan.
    fn record_one_again(&mut self, condition: Condition, k: u32, now: Nanos, out: &mut Vec<Command>) {
        let iteration = self.iteration();
        let planned = (0..self.stage).rev().find_map(|i| match &self.flat[i] {
            FlatStage { stage: Stage::Collect(c), iteration: it, .. } if *it == iteration => {
                plan_recordings(i, iteration, c).into_iter().find(|p| (p.id.condition, p.id.k) == (condition, k))
            }
            _ => None,
        });
        let Some(PlannedRecording { id, .. }) = planned else { return };
        self.extra_recordings += 1;
        self.only = Some(id);
        out.push(Command::Replacing { id });
        out.push(Command::StageFinished { index: self.stage });
        self.enter_stage(id.stage, now, out);
    }

    fn finish_stage(&mut self, now: Nanos, out: &mut Vec<Command>) {
        out.push(Command::StageFinished { index: self.stage });
        self.enter_stage(self.stage + 1, now, out);
    }

    /// Moves to the recording at `self.current`, through its prompt when it has one.
    fn begin_recording_or_prompt(&mut self, now: Nanos, out: &mut Vec<Command>) {
        let Some(planned) = self.plan.get(self.current) else {
            self.finish_stage(now, out);
            return;
        };
        self.attempt = 0;
        match &planned.prompt {
            Some(q) => {
                out.push(Command::Prompt { question: q.clone() });
                self.phase = Phase::Prompt { question: q.clone() };
            }
            None => self.start_recording(now, out),
        }
    }

    fn start_recording(&mut self, now: Nanos, out: &mut Vec<Command>) {
        let planned = self.plan[self.current].clone();
        self.attempt += 1;
        self.recording_started = now;
        let (control, feedback) = self.collect().map(|c| (c.control, c.feedback)).unwrap_or_default();
        out.push(Command::StartRecording {
            id: planned.id,
            attempt: self.attempt,
            training: planned.training,
            motor_commanded: planned.id.condition.motor_on() && control == Control::Operator,
            control,
            feedback,
        });
        self.phase = Phase::Recording { cue: 0, cue_started: now };
        self.emit_cue(0, now, out);
    }

    fn emit_cue(&mut self, index: usize, now: Nanos, out: &mut Vec<Command>) {
        let c = self.collect().expect("cues only exist in collect stages");
        let (per_round, rounds, cue_seconds, motor_delay) =
            (c.cue_order.len(), c.rounds, c.cue_seconds, c.motor_delay_seconds);
        let operator_moves = c.control == Control::Operator;
        let id = self.plan[self.current].id;
        let intent = self.cues[index];
        out.push(Command::Cue {
            id,
            index,
            intent,
            round: ((index / per_round) as u32 + 1).min(rounds),
            seconds: cue_seconds,
        });
        // Relax never moves the orthosis; open/close are commanded after the subject's delay.
        self.pending_motor = match (id.condition.motor_on() && operator_moves, intent) {
            (true, Intent::Open) => Some((now.saturating_add(secs(motor_delay)), MotorCommand::Open)),
            (true, Intent::Close) => Some((now.saturating_add(secs(motor_delay)), MotorCommand::Close)),
            _ => None,
        };
    }

    fn end_recording(&mut self, outcome: RecordingOutcome, out: &mut Vec<Command>) {
        let id = self.plan[self.current].id;
        self.pending_motor = None;
        out.push(Command::EndRecording { id, attempt: self.attempt, outcome });
        if matches!(outcome, RecordingOutcome::Completed | RecordingOutcome::Skipped) {
            self.recordings_done += 1;
        }
    }

    /// Moves time forward to `now`, emitting every boundary crossed on the way, in order.
    fn advance(&mut self, now: Nanos, out: &mut Vec<Command>) {
        loop {
            match self.phase.clone() {
                Phase::Recording { cue, cue_started } => {
                    if let Some((due, cmd)) = self.pending_motor
                        && due <= now
                        && due < cue_started.saturating_add(self.cue_len())
                    {
                        self.pending_motor = None;
                        out.push(Command::Motor(cmd));
                    }
                    let end = cue_started.saturating_add(self.cue_len());
                    if now < end {
                        return;
                    }
                    if cue + 1 < self.cues.len() {
                        self.phase = Phase::Recording { cue: cue + 1, cue_started: end };
                        self.emit_cue(cue + 1, end, out);
                    } else {
                        self.end_recording(RecordingOutcome::Completed, out);
                        self.next_recording(end, out);
                    }
                }
                Phase::Rest { until } => {
                    if now < until {
                        return;
                    }
                    self.begin_recording_or_prompt(until, out);
                }
                Phase::GetReady { until } => {
                    if now < until {
                        return;
                    }
                    self.start_recording(until, out);
                }
                Phase::Break { until } => {
                    if now < until {
                        return;
                    }
                    self.finish_stage(until, out);
                }
                Phase::Live { until, cue, cue_started } => {
                    let cue_len = self.live().map(|l| secs(l.cue_seconds)).unwrap_or(Nanos::MAX);
                    let next = cue_started.saturating_add(cue_len);
                    if !self.cues.is_empty() && next < until && next <= now {
                        let index = cue + 1;
                        self.phase = Phase::Live { until, cue: index, cue_started: next };
                        out.push(Command::LiveCue { intent: self.cues[index % self.cues.len()], index });
                        continue;
                    }
                    if now < until {
                        return;
                    }
                    self.end_live(until, out);
                }
                Phase::NotStarted
                | Phase::Prompt { .. }
                | Phase::Paused { .. }
                | Phase::Finished { .. }
                | Phase::Job { .. }
                | Phase::Review { .. } => return,
            }
        }
    }

    /// After a recording ends: rest before the next of the same condition, else prompt or stage end.
    fn next_recording(&mut self, at: Nanos, out: &mut Vec<Command>) {
        self.current += 1;
        let rest = self.collect().map(|c| c.rest_seconds).unwrap_or(0.0);
        match self.plan.get(self.current) {
            Some(next) if next.prompt.is_none() && rest > 0.0 => {
                self.phase = Phase::Rest { until: at.saturating_add(secs(rest)) }
            }
            _ => self.begin_recording_or_prompt(at, out),
        }
    }

    fn operator(&mut self, action: OperatorAction, now: Nanos, out: &mut Vec<Command>) {
        use OperatorAction as A;
        match (action, self.phase.clone()) {
            (A::Note(text), _) => out.push(Command::Note(text)),
            (_, Phase::Finished { .. }) => {}
            (A::Abort, phase) => {
                // A pause has already closed its recording; only a running one is closed here.
                if matches!(phase, Phase::Recording { .. }) {
                    self.end_recording(RecordingOutcome::Aborted, out);
                }
                self.phase = Phase::Finished { aborted: true };
                out.push(Command::Finished { aborted: true });
            }
            (A::Continue, Phase::Prompt { .. }) | (A::Continue, Phase::NotStarted) => {
                if self.phase == Phase::NotStarted {
                    self.enter_stage(0, now, out);
                } else {
                    self.start_recording(now, out);
                }
            }
            (A::Continue | A::Skip, Phase::Break { .. }) => self.finish_stage(now, out),
            (A::Continue | A::Skip, Phase::Live { .. }) => self.end_live(now, out),
            (A::Continue | A::Skip, Phase::Review { ok: true }) => self.finish_stage(now, out),
            (A::Redo, Phase::Review { .. }) => {
                if let Some(Stage::Train(t)) = self.stage_def().cloned() {
                    out.push(Command::Train { iteration: self.iteration(), model: t.model, data: t.data });
                    self.phase = Phase::Job { kind: JobKind::Train };
                }
            }
            (A::Back, Phase::Review { .. }) => self.go_back(now, out),
            (A::RecordOneAgain { condition, k }, Phase::Review { .. }) => self.record_one_again(condition, k, now, out),
            // Generation can be given up: the session goes on with the real recordings only.
            (A::Skip, Phase::Job { kind: JobKind::Generate }) => {
                out.push(Command::CancelJob);
                self.finish_stage(now, out);
            }
            (A::Continue | A::Skip, Phase::Rest { .. }) => self.begin_recording_or_prompt(now, out),
            (
                A::Pause,
                phase @ (Phase::Recording { .. } | Phase::Break { .. } | Phase::Rest { .. } | Phase::Live { .. }),
            ) => {
                // A recording must be continuous: pausing discards the attempt (kept on disk), and
                // resuming takes the recording again from its first cue.
                if matches!(phase, Phase::Recording { .. }) {
                    self.end_recording(RecordingOutcome::Discarded, out);
                }
                self.phase = Phase::Paused { was: Box::new(phase), since: now };
                out.push(Command::Paused);
            }
            (A::Resume | A::Continue, Phase::Paused { was, since }) => {
                out.push(Command::Resumed);
                match *was {
                    // The recording starts again from its first cue, after the subject settles.
                    Phase::Recording { .. } => self.phase = Phase::GetReady { until: now.saturating_add(GET_READY) },
                    Phase::Break { until } => self.phase = Phase::Break { until: until.saturating_add(now - since) },
                    Phase::Rest { until } => self.phase = Phase::Rest { until: until.saturating_add(now - since) },
                    Phase::Live { until, cue, cue_started } => {
                        let d = now - since;
                        self.phase = Phase::Live {
                            until: until.saturating_add(d),
                            cue,
                            cue_started: cue_started.saturating_add(d),
                        }
                    }
                    other => self.phase = other,
                }
            }
            // Paused while getting ready: no attempt is open; resuming gets ready again.
            (A::Pause, Phase::GetReady { .. }) => {
                self.phase = Phase::Paused { was: Box::new(Phase::Recording { cue: 0, cue_started: now }), since: now };
                out.push(Command::Paused);
            }
            (A::Skip, Phase::GetReady { .. }) => {
                self.recordings_done += 1;
                let id = self.plan[self.current].id;
                out.push(Command::EndRecording { id, attempt: 0, outcome: RecordingOutcome::Skipped });
                self.next_recording(now, out);
            }
            (A::Redo, Phase::Recording { .. }) => {
                self.end_recording(RecordingOutcome::Discarded, out);
                self.start_recording(now, out);
            }
            (A::Skip, Phase::Recording { .. }) => {
                self.end_recording(RecordingOutcome::Skipped, out);
                self.next_recording(now, out);
            }
            (A::Skip, Phase::Prompt { question }) => {
                // Skipping at a prompt skips the recording it announced. Nothing then starts
                // unconfirmed: the next recording of the same condition inherits the prompt, since
                // the set-up it asked for (arm position, motor) may not be done.
                self.recordings_done += 1;
                let id = self.plan[self.current].id;
                out.push(Command::EndRecording { id, attempt: 0, outcome: RecordingOutcome::Skipped });
                if let Some(next) = self.plan.get_mut(self.current + 1)
                    && next.prompt.is_none()
                    && next.id.condition == id.condition
                {
                    next.prompt =
                        Some(question.replace(&format!("recording {}/", id.k), &format!("recording {}/", next.id.k)));
                }
                self.next_recording(now, out);
            }
            (A::Skip, Phase::Paused { was, .. }) if matches!(*was, Phase::Recording { .. }) => {
                out.push(Command::Resumed);
                self.recordings_done += 1;
                let id = self.plan[self.current].id;
                // The pause already closed the attempt (discarded): the planned recording is
                // skipped with no attempt open, as a skip at a prompt is.
                out.push(Command::EndRecording { id, attempt: 0, outcome: RecordingOutcome::Skipped });
                self.next_recording(now, out);
            }
            // Anything else has no meaning in this phase (e.g. redo during a break): ignored.
            _ => {}
        }
    }

    /// The operator actions that mean something right now (for the help bar).
    /// What the operator can do now, in the order the console lists them.
    pub fn available_actions(&self) -> Vec<AvailableAction> {
        use AvailableAction::*;
        match &self.phase {
            Phase::NotStarted => vec![Continue, Abort, Note],
            Phase::Prompt { .. } => vec![Continue, Skip, Abort, Note],
            Phase::Recording { .. } => vec![Pause, Redo, Skip, Abort, Note],
            Phase::GetReady { .. } => vec![Pause, Skip, Abort, Note],
            Phase::Rest { .. } | Phase::Break { .. } | Phase::Live { .. } => vec![Continue, Pause, Abort, Note],
            Phase::Job { kind: JobKind::Generate } => vec![Skip, Abort, Note],
            Phase::Job { .. } => vec![Abort, Note],
            Phase::Review { ok: true } => vec![Continue, Redo, Back, RecordOneAgain, Abort, Note],
            Phase::Review { ok: false } => vec![Redo, Back, RecordOneAgain, Abort, Note],
            Phase::Paused { was, .. } => {
                let mut v = vec![Resume, Abort, Note];
                if matches!(**was, Phase::Recording { .. }) {
                    v.push(Skip);
                }
                v
            }
            Phase::Finished { .. } => vec![Note],
        }
    }
}

fn plan_recordings(stage: usize, iteration: u32, c: &CollectStage) -> Vec<PlannedRecording> {
    let mut plan = Vec::new();
    for (ci, condition) in c.conditions.iter().enumerate() {
        for k in 1..=c.recordings_per_condition {
            let question = format!(
                "{}Condition {}/{}: {} — set up the arm and motor, then start recording {k}/{}",
                if iteration > 0 { format!("Iteration {iteration} — ") } else { String::new() },
                ci + 1,
                c.conditions.len(),
                condition,
                c.recordings_per_condition
            );
            let prompt = match c.prompt {
                PromptPolicy::Recording => Some(question),
                PromptPolicy::Condition if k == 1 => Some(question),
                _ => None,
            };
            plan.push(PlannedRecording {
                id: RecordingId { stage, condition: *condition, k, iteration },
                training: c.is_training(k),
                prompt,
            });
        }
    }
    plan
}

mod view;

#[cfg(test)]
mod tests;
