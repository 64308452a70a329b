//! The protocol runner: a pure state machine. `step(event, now)` returns the commands the engine
//! must carry out (start a recording, show a cue, move the motor, …). It never reads a clock,
//! touches a device or a file, so every transition is testable on its own.

use super::schema::{CollectStage, Condition, PromptPolicy, Protocol, Stage};
use crate::clock::{Nanos, secs};
use crate::device::orthosis::MotorCommand;
use crate::intent::Intent;
use serde::{Deserialize, Serialize};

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
}

#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// Time has moved to `now`.
    Tick,
    Operator(OperatorAction),
}

/// One planned recording: `k` is 1-based within its condition.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct RecordingId {
    pub stage: usize,
    pub condition: Condition,
    pub k: u32,
}

impl RecordingId {
    /// `arm-on-table_motor-off_1`
    pub fn file_stem(&self) -> String {
        format!("{}_{}", self.condition.slug(), self.k)
    }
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
        kind: &'static str,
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
    },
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
    Finished {
        aborted: bool,
    },
}

/// Where the runner is.
#[derive(Debug, Clone, PartialEq)]
pub enum Phase {
    NotStarted,
    Prompt { question: String },
    Recording { cue: usize, cue_started: Nanos },
    Rest { until: Nanos },
    Break { until: Nanos },
    Paused { was: Box<Phase>, since: Nanos },
    Finished { aborted: bool },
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
    pub stage_kind: &'static str,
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
}

pub struct Runner {
    protocol: Protocol,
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
}

impl Runner {
    pub fn new(protocol: Protocol) -> Self {
        Runner {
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
        }
        out
    }

    fn collect(&self) -> Option<&CollectStage> {
        match self.protocol.stages.get(self.stage) {
            Some(Stage::Collect(c)) => Some(c),
            _ => None,
        }
    }

    fn cue_len(&self) -> Nanos {
        self.collect().map(|c| secs(c.cue_seconds)).unwrap_or(0)
    }

    fn enter_stage(&mut self, index: usize, now: Nanos, out: &mut Vec<Command>) {
        self.stage = index;
        let Some(stage) = self.protocol.stages.get(index).cloned() else {
            self.phase = Phase::Finished { aborted: false };
            out.push(Command::Finished { aborted: false });
            return;
        };
        out.push(Command::StageStarted { index, kind: stage.kind(), title: stage.title() });
        match stage {
            Stage::Collect(c) => {
                self.cues = c.cues();
                self.plan = plan_recordings(index, &c);
                self.current = 0;
                self.begin_recording_or_prompt(now, out);
            }
            Stage::Break(b) => {
                self.plan.clear();
                out.push(Command::BreakStarted { seconds: b.seconds, message: b.message.clone() });
                self.phase = Phase::Break { until: now + secs(b.seconds) };
            }
        }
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
        out.push(Command::StartRecording {
            id: planned.id,
            attempt: self.attempt,
            training: planned.training,
            motor_commanded: planned.id.condition.motor_on(),
        });
        self.phase = Phase::Recording { cue: 0, cue_started: now };
        self.emit_cue(0, now, out);
    }

    fn emit_cue(&mut self, index: usize, now: Nanos, out: &mut Vec<Command>) {
        let c = self.collect().expect("cues only exist in collect stages");
        let (per_round, rounds, cue_seconds, motor_delay) =
            (c.cue_order.len(), c.rounds, c.cue_seconds, c.motor_delay_seconds);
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
        self.pending_motor = match (id.condition.motor_on(), intent) {
            (true, Intent::Open) => Some((now + secs(motor_delay), MotorCommand::Open)),
            (true, Intent::Close) => Some((now + secs(motor_delay), MotorCommand::Close)),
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
                        && due < cue_started + self.cue_len()
                    {
                        self.pending_motor = None;
                        out.push(Command::Motor(cmd));
                    }
                    let end = cue_started + self.cue_len();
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
                Phase::Break { until } => {
                    if now < until {
                        return;
                    }
                    self.finish_stage(until, out);
                }
                Phase::NotStarted | Phase::Prompt { .. } | Phase::Paused { .. } | Phase::Finished { .. } => return,
            }
        }
    }

    /// After a recording ends: rest before the next of the same condition, else prompt or stage end.
    fn next_recording(&mut self, at: Nanos, out: &mut Vec<Command>) {
        self.current += 1;
        let rest = self.collect().map(|c| c.rest_seconds).unwrap_or(0.0);
        match self.plan.get(self.current) {
            Some(next) if next.prompt.is_none() && rest > 0.0 => self.phase = Phase::Rest { until: at + secs(rest) },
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
            (A::Continue | A::Skip, Phase::Rest { .. }) => self.begin_recording_or_prompt(now, out),
            (A::Pause, phase @ (Phase::Recording { .. } | Phase::Break { .. } | Phase::Rest { .. })) => {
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
                    Phase::Recording { .. } => self.start_recording(now, out),
                    Phase::Break { until } => self.phase = Phase::Break { until: until + (now - since) },
                    Phase::Rest { until } => self.phase = Phase::Rest { until: until + (now - since) },
                    other => self.phase = other,
                }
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
                out.push(Command::EndRecording { id, attempt: self.attempt, outcome: RecordingOutcome::Skipped });
                self.next_recording(now, out);
            }
            // Anything else has no meaning in this phase (e.g. redo during a break): ignored.
            _ => {}
        }
    }

    /// The operator actions that mean something right now (for the help bar).
    pub fn available_actions(&self) -> Vec<&'static str> {
        match &self.phase {
            Phase::NotStarted => vec!["continue", "abort", "note"],
            Phase::Prompt { .. } => vec!["continue", "skip", "abort", "note"],
            Phase::Recording { .. } => vec!["pause", "redo", "skip", "abort", "note"],
            Phase::Rest { .. } | Phase::Break { .. } => vec!["continue", "pause", "abort", "note"],
            Phase::Paused { was, .. } => {
                let mut v = vec!["resume", "abort", "note"];
                if matches!(**was, Phase::Recording { .. }) {
                    v.push("skip");
                }
                v
            }
            Phase::Finished { .. } => vec!["note"],
        }
    }

    pub fn view(&self, now: Nanos) -> RunnerView {
        let stage = self.protocol.stages.get(self.stage);
        let collect = self.collect();
        let cues = &self.cues;
        let shown_phase = match &self.phase {
            Phase::Paused { was, .. } => was.as_ref(),
            p => p,
        };
        let (cue_index, cue, remaining, span) = match shown_phase {
            Phase::Recording { cue, cue_started } => {
                let len = self.cue_len();
                let elapsed =
                    if matches!(self.phase, Phase::Paused { .. }) { 0 } else { now.saturating_sub(*cue_started) };
                (*cue, Some(cues[*cue]), crate::clock::as_secs(len.saturating_sub(elapsed)), crate::clock::as_secs(len))
            }
            Phase::Rest { until } | Phase::Break { until } => {
                let left = match &self.phase {
                    Phase::Paused { since, .. } => until.saturating_sub(*since),
                    _ => until.saturating_sub(now),
                };
                let span = match stage {
                    Some(Stage::Break(b)) => b.seconds,
                    _ => collect.map(|c| c.rest_seconds).unwrap_or(0.0),
                };
                (0, None, crate::clock::as_secs(left), span)
            }
            _ => (0, None, 0.0, 0.0),
        };
        let planned = self.plan.get(self.current);
        let conditions = collect.map(|c| c.conditions.clone()).unwrap_or_default();
        let condition_index = planned.and_then(|p| conditions.iter().position(|c| *c == p.id.condition)).unwrap_or(0);
        let per_round = collect.map(|c| c.cue_order.len()).unwrap_or(1).max(1);
        let rounds = collect.map(|c| c.rounds).unwrap_or(0);
        RunnerView {
            stage_index: self.stage,
            stage_count: self.protocol.stages.len(),
            stage_kind: stage.map(|s| s.kind()).unwrap_or("done"),
            stage_title: stage.map(|s| s.title()).unwrap_or_default(),
            phase: self.phase.clone(),
            recording: planned.map(|p| p.id),
            attempt: self.attempt,
            condition_index,
            condition_count: conditions.len(),
            recordings_per_condition: collect.map(|c| c.recordings_per_condition).unwrap_or(0),
            cue_index,
            cue_count: cues.len(),
            cue,
            next_cue: cue.and_then(|_| cues.get(cue_index + 1).copied()),
            round: ((cue_index / per_round) as u32 + 1).min(rounds.max(1)),
            rounds,
            remaining_s: remaining,
            span_s: span,
            recordings_done: self.recordings_done,
            recordings_total: self.protocol.recording_count(),
            break_message: match stage {
                Some(Stage::Break(b)) => b.message.clone(),
                _ => None,
            },
        }
    }
}

fn plan_recordings(stage: usize, c: &CollectStage) -> Vec<PlannedRecording> {
    let mut plan = Vec::new();
    for (ci, condition) in c.conditions.iter().enumerate() {
        for k in 1..=c.recordings_per_condition {
            let question = format!(
                "Condition {}/{}: {} — set up the arm and motor, then start recording {k}/{}",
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
                id: RecordingId { stage, condition: *condition, k },
                training: c.is_training(k),
                prompt,
            });
        }
    }
    plan
}

#[cfg(test)]
mod tests;
