//! Recording: a recording opens with the runner's command, every sample of a cue is written
//! with its label (a replay's own, or the cue's), and it closes as completed, discarded or
//! aborted, the tendon held if it moves.

use super::Engine;
use crate::clock::Nanos;
use crate::device::armband::EmgSample;
use crate::protocol::{Control, RecordingId, RecordingOutcome};
use crate::session::{SampleRow, SessionEvent};
use anyhow::Result;

impl Engine {
    #[allow(clippy::too_many_arguments)] // the runner's StartRecording, field by field
    pub(super) fn start_recording(
        &mut self,
        id: RecordingId,
        attempt: u32,
        training: bool,
        motor_commanded: bool,
        control: Control,
        feedback: bool,
        t: Nanos,
    ) -> Result<()> {
        let sensors = self.rig.armband.info().ipsilateral;
        self.writer().begin_recording(id, attempt, training, t, sensors)?;
        self.rig.subject(|s| s.on_condition(id.condition));
        self.synced_rows = 0;
        self.log(
            t,
            SessionEvent::RecordingStarted {
                recording: id.file_stem(),
                condition: id.condition,
                k: id.k,
                attempt,
                training,
                motor_commanded,
                iteration: Some(id.iteration),
                control: Some(control),
                feedback: Some(feedback),
            },
        )?;
        if control == Control::Classifier {
            self.start_live(crate::protocol::StageKind::Collect, feedback, id.condition.motor_on(), t)?;
        }
        Ok(())
    }

    pub(super) fn end_recording(
        &mut self,
        id: RecordingId,
        attempt: u32,
        mut outcome: RecordingOutcome,
        t: Nanos,
    ) -> Result<()> {
        self.stop_live(t)?;
        // A recording that got no sample is no recording: kept as discarded, said.
        if outcome == RecordingOutcome::Completed && self.writer().open_rows() == Some(0) {
            outcome = RecordingOutcome::Discarded;
            self.fault(t, format!("{}: no sample arrived: kept as discarded, record it again", id.file_stem()))?;
        }
        let entry = self.writer().end_recording(outcome, t)?;
        let (file, samples) = entry.map(|e| (e.file, e.samples)).unwrap_or_default();
        self.message = Some(format!("{} {}", id.file_stem(), serde_json::to_value(outcome)?.as_str().unwrap_or("")));
        self.log(
            t,
            SessionEvent::RecordingEnded { recording: id.file_stem(), attempt, outcome, file: file.clone(), samples },
        )?;
        // A take asked for at the review replaces the earlier one once it is complete (a
        // discarded or aborted take leaves the earlier one in use).
        if outcome == RecordingOutcome::Completed && self.replacing == Some(id) {
            self.replacing = None;
            let replaced = self.writer().mark_replaced(id, &file)?;
            self.message = Some(format!("{} recorded again: {file} replaces {}", id.file_stem(), replaced.join(", ")));
            self.log(t, SessionEvent::RecordingReplaced { recording: id.file_stem(), replaced, by: file })?;
        }
        // The tendon is left where it is between recordings; a moving one is held.
        self.hold_tendon(t);
        Ok(())
    }

    /// Writes `s` to the open recording while a cue runs (`now`: the tick's clock, for its unix time).
    pub(super) fn record_sample(&mut self, s: &EmgSample, now: Nanos) -> Result<()> {
        if let Some(cue) = self.runner.current_cue()
            && self.writer().is_recording()
        {
            // A replay's own label is the truth; the protocol's cue is what a live subject hears.
            let truth = s.replayed.and_then(|r| r.truth).unwrap_or(cue);
            if s.replayed.is_some_and(|r| r.pass > 0) {
                self.writer().mark_looped();
            }
            let unix = self.clock.unix_nanos() - now as i128 + s.t as i128;
            let row = SampleRow {
                label: truth.label(),
                task: truth.name(),
                t: s.t,
                unix_nanos: unix,
                motor_position: self.orthosis.motor_position,
                emg: s.emg,
                ipsilateral: s.ipsilateral,
                stamp_ns: None,
            };
            self.writer().write_sample(&row)?;
        }
        Ok(())
    }
}
