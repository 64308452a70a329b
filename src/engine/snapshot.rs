//! What screens and reports see of the engine at one instant: a copy, so drawing never holds
//! the engine.

use super::{Engine, LiveView, RunningJob};
use crate::clock::Nanos;
use crate::device::orthosis::OrthosisStatus;
use crate::protocol::{AvailableAction, RunnerView};
use crate::report::records::TrainingReview;
use crate::vocab::{CHANNELS, MotorCommand};
use std::path::PathBuf;

/// What screens and reports see of the engine at one instant.
#[derive(Debug, Clone)]
pub struct EngineSnapshot {
    pub session_id: String,
    pub session_dir: PathBuf,
    pub subject: String,
    pub protocol: String,
    pub now: Nanos,
    /// A rehearsal's clock speed (`None` in real time).
    pub rehearsal: Option<f64>,
    pub runner: RunnerView,
    pub orthosis: OrthosisStatus,
    /// Once the session is over: what became of the hand (`orthosis at rest (released)`).
    pub orthosis_at_end: Option<String>,
    pub emergency_stop: bool,
    pub last_motor: Option<(MotorCommand, Nanos)>,
    /// Recent EMG per channel, oldest first.
    pub emg: Vec<Vec<f32>>,
    pub alarms: Vec<String>,
    pub message: Option<String>,
    /// The operator's notes so far, oldest first.
    pub notes: Vec<(Nanos, String)>,
    pub actions: Vec<AvailableAction>,
    pub synced_rows: u64,
    pub live: Option<LiveView>,
    /// The last training's results, while the operator reviews them.
    pub review: Option<TrainingReview>,
    /// Why the last training failed.
    pub review_error: Option<String>,
    /// A running job: name, fraction done, what it is doing.
    pub job: Option<(String, f64, String)>,
    /// The classifier in use.
    pub model: Option<String>,
    /// Per-timestep test accuracy of each evaluated iteration.
    pub accuracies: Vec<(u32, f64)>,
}

impl Engine {
    /// Where the protocol is, without the EMG history (cheap enough to call every tick).
    pub fn runner_view(&self) -> RunnerView {
        self.runner.view(self.clock.now())
    }

    pub fn snapshot(&self) -> EngineSnapshot {
        let now = self.clock.now();
        let mut emg: Vec<Vec<f32>> = (0..CHANNELS).map(|_| Vec::with_capacity(self.history.len())).collect();
        for s in &self.history {
            for (ch, v) in s.iter().enumerate() {
                emg[ch].push(*v);
            }
        }
        EngineSnapshot {
            session_id: self.session_id.clone(),
            session_dir: self.session_dir.clone(),
            subject: self.subject.clone(),
            protocol: self.protocol_name.clone(),
            now,
            rehearsal: crate::clock::rehearsal_speed(self.clock.as_ref()),
            runner: {
                let mut view = self.runner.view(now);
                // A replay is labelled by its file: the cue shown is the file's, not the timer's.
                if view.cue.is_some()
                    && let Some(truth) = self.replay_truth
                {
                    view.cue = Some(truth);
                }
                view
            },
            orthosis: self.orthosis,
            orthosis_at_end: self.runner.is_finished().then(|| self.rig.orthosis.end_state()),
            emergency_stop: self.rig.orthosis.emergency_stopped(),
            last_motor: self.last_motor,
            emg,
            alarms: self.alarms.clone(),
            message: self.message.clone(),
            notes: self.notes.clone(),
            actions: self.runner.available_actions(),
            synced_rows: self.synced_rows,
            live: self.live.as_ref().map(|l| LiveView {
                kind: l.kind,
                probs: l.pipeline.probs(),
                history: l.pipeline.history().map(|d| d.intent).collect(),
                latency: l.pipeline.latency(),
                decisions: l.pipeline.decisions(),
                feedback: l.feedback,
                motor: l.motor,
                cue: l.cue,
            }),
            review: self.review.clone(),
            review_error: self.review_error.clone(),
            job: self.job.as_ref().map(|j| match j {
                RunningJob::Train(j) => (j.name.clone(), j.progress().0, j.progress().1.to_owned()),
                RunningJob::Evaluate(j) => (j.name.clone(), j.progress().0, j.progress().1.to_owned()),
                RunningJob::Generate(j) => (j.name.clone(), j.progress().0, j.progress().1.to_owned()),
            }),
            model: self
                .model
                .as_ref()
                .map(|m| m.describe())
                .or_else(|| self.live.as_ref().map(|l| l.pipeline.model().describe())),
            accuracies: self.accuracies.clone(),
        }
    }
}
