//! What the runner shows: its view for the screens, with the time left in the stage and the
//! session.

use super::*;

impl Runner {
    pub fn view(&self, now: Nanos) -> RunnerView {
        let stage = self.stage_def();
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
            Phase::Live { cue, cue_started, until } => {
                let len = self.live().map(|l| secs(l.cue_seconds)).unwrap_or(0);
                let elapsed =
                    if matches!(self.phase, Phase::Paused { .. }) { 0 } else { now.saturating_sub(*cue_started) };
                let left = until.saturating_sub(*cue_started).min(len).saturating_sub(elapsed);
                let intent = (!cues.is_empty()).then(|| cues[*cue % cues.len()]);
                (*cue, intent, crate::clock::as_secs(left), crate::clock::as_secs(len))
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
        let live_left = match shown_phase {
            Phase::Live { until, .. } => {
                let at = if let Phase::Paused { since, .. } = &self.phase { *since } else { now };
                Some(crate::clock::as_secs(until.saturating_sub(at)))
            }
            _ => None,
        };
        let (planned_left, next_break) = self.schedule(now, remaining, live_left);
        RunnerView {
            stage_index: self.stage,
            stage_count: self.flat.len(),
            stage_kind: stage.map(|s| s.kind()),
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
            recordings_total: self.protocol.recording_count() + self.extra_recordings,
            break_message: match stage {
                Some(Stage::Break(b)) => b.message.clone(),
                Some(Stage::Practice(l) | Stage::FunctionalTask(l)) => l.instructions.clone(),
                _ => None,
            },
            iteration: self.iteration(),
            iterations: self
                .protocol
                .stages
                .iter()
                .map(|s| if let Stage::Iterate(i) = s { i.iterations } else { 0 })
                .max()
                .unwrap_or(0),
            live_remaining_s: live_left,
            planned_left_s: planned_left,
            next_break_in_s: next_break,
        }
    }

    /// Planned seconds still ahead, and until the next break stage: nothing once the session
    /// has finished (or was aborted), all of it before it starts.
    fn schedule(&self, now: Nanos, remaining: f64, live_left: Option<f64>) -> (f64, Option<f64>) {
        if matches!(self.phase, Phase::Finished { .. }) {
            return (0.0, None);
        }
        let current = self.current_stage_left(now, remaining, live_left);
        let seconds = |stages: &[FlatStage]| stages.iter().map(|f| f.stage.planned_seconds()).sum::<f64>();
        let later = self.flat.get(self.stage + 1..).unwrap_or_default();
        let next_break =
            later.iter().position(|f| matches!(f.stage, Stage::Break(_))).map(|i| current + seconds(&later[..i]));
        (current + seconds(later), next_break)
    }

    /// Planned seconds left of the current stage: its recordings not yet done, the break's or
    /// the live stage's remaining time.
    fn current_stage_left(&self, now: Nanos, remaining: f64, live_left: Option<f64>) -> f64 {
        if matches!(self.phase, Phase::NotStarted) {
            return self.stage_def().map_or(0.0, Stage::planned_seconds);
        }
        match self.stage_def() {
            Some(Stage::Collect(c)) => {
                let total = self.plan.len().max(1) as f64;
                let left = self.plan.len().saturating_sub(self.current) as f64;
                // The recording under way counts with what is left of it.
                let done_of_current = match self.phase {
                    Phase::Recording { .. } => {
                        crate::clock::as_secs(now.saturating_sub(self.recording_started)).min(c.recording_seconds())
                    }
                    _ => 0.0,
                };
                let stage = Stage::Collect(c.clone()).planned_seconds();
                (stage * left / total - done_of_current).max(0.0)
            }
            Some(Stage::Break(b)) => match self.phase {
                Phase::Break { .. } | Phase::Paused { .. } => remaining,
                _ => b.seconds,
            },
            Some(s @ (Stage::Practice(_) | Stage::FunctionalTask(_))) => {
                live_left.unwrap_or_else(|| s.planned_seconds())
            }
            _ => 0.0,
        }
    }
}
