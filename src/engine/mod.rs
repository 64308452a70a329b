//! The session engine: connects the protocol runner, the devices and the session writer on one
//! clock. It knows nothing of terminals: the console and headless mode drive it with the same
//! actions and read the same snapshots.

pub mod drive;
pub mod iteration;
mod jobs;
mod live;
mod operator;
mod recording;
mod snapshot;
mod stream;

use crate::clock::{Nanos, SharedClock, as_secs, hms};
use crate::config::profile::{DeviceProfile, SubjectProfile};
use crate::device::Rig;
use crate::device::armband::EmgSample;
use crate::device::orthosis::{OrthosisStatus, TendonState};
use crate::intent::model::IntentModel;
use crate::protocol::{Command, Event, OperatorAction, Phase, Protocol, RecordingId, Runner};
use crate::report::records::TrainingReview;
use crate::session::{
    NewSession, SessionClock, SessionEvent, SessionMeta, SessionStatus, SessionStore, SessionWriter, SyncPolicy,
    rfc3339,
};
use crate::vocab::{CHANNELS, Intent, MotorCommand, Verdict};
use anyhow::{Context, Result};
use jobs::RunningJob;
use live::Live;
pub use live::LiveView;
pub use operator::released_in;
use serde::{Deserialize, Serialize};
pub use snapshot::EngineSnapshot;
use std::collections::VecDeque;
use std::path::PathBuf;

/// How long the armband may stay silent at start before an alarm.
const ARMBAND_START_TIMEOUT: Nanos = 10 * crate::clock::NANOS_PER_SEC;

/// Alarms kept for the screen.
const MAX_ALARMS: usize = 50;

/// Seconds of EMG kept for the live display.
const HISTORY_SECONDS: usize = 5;

/// Everything the engine accepts from an operator, a script or a test.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EngineAction {
    Protocol(OperatorAction),
    /// Cuts the motor at once and pauses the protocol.
    EmergencyStop,
    /// Re-enables the motor after an emergency stop (the protocol stays paused until resumed).
    ReleaseEmergencyStop,
    /// Marks this moment in the session's log (and the exports' markers), with an optional label.
    Marker {
        label: Option<String>,
    },
    /// Fault drill with simulated devices: the armband's radio link drops (refused with real ones).
    SimulateArmbandLinkLost,
    /// Fault drill with simulated devices: the orthosis is unplugged for 2 s, then replugged.
    SimulateOrthosisUnplug,
    /// The process was asked to stop (SIGTERM, SIGINT, SIGHUP): the motor is held and the session
    /// ends as an abort ends it, everything saved.
    Terminate {
        signal: String,
    },
}

pub struct EngineConfig {
    pub protocol_name: String,
    pub protocol: Protocol,
    pub subject: SubjectProfile,
    pub devices_name: String,
    pub devices: DeviceProfile,
    pub seed: u64,
    /// The subject's session index (1 = first visit): where the simulated band sits.
    pub day: u32,
    pub operator: String,
    pub data_dir: PathBuf,
    pub clock: SharedClock,
    pub sync: SyncPolicy,
    /// The device check's band calibration, stored with the session.
    pub band: Option<crate::signal::shift::BandCheck>,
}

impl EngineConfig {
    /// A session of `protocol` for `subject` on `devices`, by their names in the loaded library:
    /// the first visit, seed 1, the default sync policy (change any field after).
    pub fn from_library(
        lib: &crate::config::Library,
        protocol: &str,
        subject: &str,
        devices: &str,
        data_dir: impl Into<PathBuf>,
        clock: SharedClock,
    ) -> Result<EngineConfig> {
        let (p, s, d) = (lib.protocol(protocol)?, lib.subject(subject)?, lib.device(devices)?);
        Ok(EngineConfig {
            protocol_name: p.name.clone(),
            protocol: p.value.clone(),
            subject: s.value.clone(),
            devices_name: d.name.clone(),
            devices: d.value.clone(),
            seed: 1,
            day: 1,
            operator: "operator".into(),
            data_dir: data_dir.into(),
            clock,
            sync: SyncPolicy::default(),
            band: None,
        })
    }
}

pub struct Engine {
    clock: SharedClock,
    runner: Runner,
    rig: Rig,
    writer: Option<SessionWriter>,
    protocol_name: String,
    subject: String,
    orthosis: OrthosisStatus,
    last_motor: Option<(MotorCommand, Nanos)>,
    history: VecDeque<[f32; CHANNELS]>,
    history_len: usize,
    alarms: Vec<String>,
    message: Option<String>,
    notes: Vec<(Nanos, String)>,
    samples: Vec<EmgSample>,
    events: u64,
    motor_commands: u64,
    synced_rows: u64,
    /// When the engine started waiting for the armband's first sample; `None` once it arrived.
    waiting_since: Option<Nanos>,
    silent_alarm: bool,
    /// When the armband stream was lost, until it resumes.
    lost_since: Option<Nanos>,
    session_dir: PathBuf,
    session_id: String,
    /// The store's root (models named by relative path live under its `models/`).
    data_dir: PathBuf,
    seed: u64,
    /// What the feedback bars show (the protocol's; a sham in control experiments).
    bars: crate::protocol::Bars,
    model: Option<Box<dyn IntentModel>>,
    live: Option<Live>,
    job: Option<RunningJob>,
    review: Option<TrainingReview>,
    /// The recording being taken again at a review: its next completed take replaces it.
    replacing: Option<RecordingId>,
    /// The iterations a classifier was trained for so far (a second one is a retraining).
    trained_iterations: Vec<u32>,
    review_error: Option<String>,
    accuracies: Vec<(u32, f64)>,
    /// The live stage a pause interrupted: kind, feedback, motor, cue.
    paused_live: Option<(crate::protocol::StageKind, bool, bool, Option<Intent>)>,
    /// Samples dropped for NaN or infinite values, and whether the last poll brought some (a
    /// run of them is reported once).
    bad_samples: u64,
    in_bad_samples: bool,
    /// A replay's latest truth: the label its file gives the sample just played, which the
    /// recording stores and the cue shows in place of the protocol's timing.
    replay_truth: Option<Intent>,
    /// The highest replay pass seen (a pass past 0 is a loop: its data was played before).
    replay_pass: u32,
    /// Tests hold jobs here to press keys while one is certainly still running.
    #[cfg(test)]
    job_gate: Option<tests::Gate>,
}

impl Engine {
    /// Creates the session folder and starts the devices and the protocol.
    pub fn start(cfg: EngineConfig) -> Result<Engine> {
        // Devices first: a port that fails to open must not leave an empty "crashed" session.
        let mut rig =
            Rig::from_profile(&cfg.devices, &cfg.subject, cfg.day, cfg.seed).context("setting up the devices")?;
        let now = cfg.clock.now();
        rig.armband.start(now).context("starting the armband")?;
        let orthosis = rig.orthosis.poll(now).context("reading the orthosis")?;
        let store = SessionStore::open(&cfg.data_dir)?;
        let unix = cfg.clock.unix_nanos();
        let started_at = rfc3339(unix);
        let mut meta = SessionMeta::new(NewSession {
            subject: cfg.subject.id.clone(),
            operator: cfg.operator.clone(),
            protocol_name: cfg.protocol_name.clone(),
            protocol: cfg.protocol.clone(),
            devices_name: cfg.devices_name.clone(),
            devices: cfg.devices.clone(),
            seed: cfg.seed,
            day: cfg.day,
            clock: SessionClock::of(cfg.clock.is_virtual()),
            started_at: started_at.clone(),
        });
        meta.band = cfg.band.clone();
        meta.speed = crate::clock::rehearsal_speed(cfg.clock.as_ref());
        let writer = store.create(meta, &started_at[..10.min(started_at.len())], cfg.sync)?;
        let rate = rig.armband.info().rate_hz as usize;
        let mut engine = Engine {
            clock: cfg.clock,
            bars: cfg.protocol.bars,
            runner: Runner::new(cfg.protocol),
            rig,
            protocol_name: cfg.protocol_name,
            subject: cfg.subject.id,
            orthosis,
            last_motor: None,
            history: VecDeque::new(),
            history_len: rate * HISTORY_SECONDS,
            alarms: Vec::new(),
            message: None,
            notes: Vec::new(),
            samples: Vec::new(),
            events: 0,
            motor_commands: 0,
            synced_rows: 0,
            waiting_since: Some(now),
            silent_alarm: false,
            lost_since: None,
            session_dir: writer.dir().to_path_buf(),
            session_id: writer.meta().id.clone(),
            writer: Some(writer),
            seed: cfg.seed,
            data_dir: cfg.data_dir.clone(),
            model: None,
            live: None,
            job: None,
            review: None,
            replacing: None,
            trained_iterations: Vec::new(),
            review_error: None,
            accuracies: Vec::new(),
            paused_live: None,
            bad_samples: 0,
            in_bad_samples: false,
            replay_truth: None,
            replay_pass: 0,
            #[cfg(test)]
            job_gate: None,
        };
        tracing::info!(session = %engine.session_id, "session started");
        engine.log(
            now,
            SessionEvent::SessionStarted { protocol: engine.protocol_name.clone(), seed: Some(cfg.seed), files: None },
        )?;
        for notice in std::mem::take(&mut engine.rig.notices) {
            engine.fault(now, notice)?;
        }
        // The protocol starts with the armband's first sample: no cue is given to a silent stream.
        Ok(engine)
    }

    pub fn clock(&self) -> &SharedClock {
        &self.clock
    }

    /// `<subject>/<date>_<n>`
    pub fn session_id(&self) -> &str {
        &self.session_id
    }

    pub fn session_dir(&self) -> &std::path::Path {
        &self.session_dir
    }

    pub fn is_finished(&self) -> bool {
        self.runner.is_finished()
    }

    pub fn phase(&self) -> &Phase {
        self.runner.phase()
    }

    pub fn events_logged(&self) -> u64 {
        self.events
    }

    pub fn motor_commands(&self) -> u64 {
        self.motor_commands
    }

    pub fn alarms(&self) -> &[String] {
        &self.alarms
    }

    /// Rows of the open recording on disk after the last sync.
    pub fn synced_rows(&self) -> u64 {
        self.synced_rows
    }

    fn writer(&mut self) -> &mut SessionWriter {
        self.writer.as_mut().expect("the writer lives until finish()")
    }

    fn log(&mut self, t: Nanos, event: SessionEvent) -> Result<()> {
        let unix = self.clock.unix_nanos() - self.clock.now() as i128 + t as i128;
        self.events += 1;
        self.writer().log(t, unix, event)
    }

    /// Brings everything up to the clock's `now`: samples are labelled and written in time order,
    /// with the runner stepped to each sample's time so cue boundaries fall between the right rows.
    pub fn tick(&mut self) -> Result<()> {
        let now = self.clock.now();
        self.poll_job(now)?;
        let mut samples = std::mem::take(&mut self.samples);
        samples.clear();
        if let Err(e) = self.rig.pump(now) {
            self.fault(now, e.to_string())?;
        }
        let polled = self.rig.armband.poll(now, &mut samples);
        self.check_stream(now, polled, &mut samples)?;
        // The watchdogs first, with this tick's samples counted: a motor command of this tick
        // then meets a guard that already knows whether the stream went stale.
        if let Some(last) = samples.last() {
            self.rig.orthosis.armband_alive(last.t);
        }
        let (status, alarms) = self.rig.orthosis.tick(now);
        if let Some(status) = status {
            self.orthosis = status;
        }
        for report in self.rig.orthosis.take_reports() {
            self.alarm(now, format!("{} orthosis: {report}", hms(now)));
            self.log(now, SessionEvent::OrthosisReport { report })?;
        }
        for change in alarms {
            let text = change.hazard.describe();
            self.alarm(now, format!("{} {}{}", hms(now), text, if change.raised { "" } else { " — cleared" }));
            let hazard = change.hazard;
            self.log(
                now,
                if change.raised { SessionEvent::Alarm { hazard } } else { SessionEvent::AlarmCleared { hazard } },
            )?;
        }
        for s in &samples {
            let cmds = self.runner.step(Event::Tick, s.t);
            self.apply(cmds, s.t)?;
            if let Ok(status) = self.rig.orthosis.poll(s.t) {
                self.orthosis = status; // an error shows as the guard's device-error alarm
            }
            let status = self.orthosis;
            self.rig.subject(|subject| subject.on_tendon(&status, s.t));
            if self.live.is_some() {
                self.live_sample(s)?;
            }
            if let Some(r) = s.replayed {
                self.replay_truth = r.truth;
                if r.pass > self.replay_pass {
                    self.replay_pass = r.pass;
                    self.log(s.t, SessionEvent::ReplayLooped { pass: r.pass })?;
                }
            }
            self.record_sample(s, now)?;
            if self.history.len() == self.history_len {
                self.history.pop_front();
            }
            self.history.push_back(s.emg);
        }
        self.samples = samples;
        let cmds = self.runner.step(Event::Tick, now);
        self.apply(cmds, now)?;
        if let Some(rows) = self.writer().sync_if_due()? {
            self.synced_rows = rows;
        }
        Ok(())
    }

    fn apply(&mut self, cmds: Vec<Command>, t: Nanos) -> Result<()> {
        for cmd in cmds {
            match cmd {
                Command::StageStarted { index, kind, title } => {
                    // A take asked for at the review and skipped replaces nothing later on.
                    if kind != crate::protocol::StageKind::Collect {
                        self.replacing = None;
                    }
                    self.log(t, SessionEvent::StageStarted { stage: index + 1, kind: kind.name().into(), title })?
                }
                Command::StageFinished { index } => self.log(t, SessionEvent::StageFinished { stage: index + 1 })?,
                Command::Prompt { question } => {
                    self.log(t, SessionEvent::Prompt { question })?;
                }
                Command::StartRecording { id, attempt, training, motor_commanded, control, feedback } => {
                    self.start_recording(id, attempt, training, motor_commanded, control, feedback, t)?
                }
                Command::Train { iteration, model, data } => self.start_training(iteration, model, data, t)?,
                Command::Evaluate { iteration } => {
                    if !self.start_evaluation(iteration, t) {
                        let cmds = self.runner.step(Event::JobDone { ok: false }, t);
                        return self.apply(cmds, t);
                    }
                }
                Command::Generate { iteration, models, per_intent, prompt } => {
                    self.start_generation(iteration, models, per_intent, prompt, t)?
                }
                Command::CancelJob => {
                    if let Some(RunningJob::Generate(job)) = self.job.take() {
                        job.cancel();
                        self.log(t, SessionEvent::GenerationCancelled {})?;
                    }
                }
                Command::LiveStarted { kind, seconds, feedback, motor, instructions } => {
                    self.log(
                        t,
                        SessionEvent::LiveStarted { kind: kind.name().into(), seconds, feedback, motor, instructions },
                    )?;
                    self.start_live(kind, feedback, motor, t)?;
                }
                Command::LiveCue { intent, index } => {
                    self.rig.subject(|s| s.on_cue(intent, t));
                    if let Some(live) = &mut self.live {
                        live.cue = Some(intent);
                    }
                    self.log(t, SessionEvent::LiveCue { index: index as u32 + 1, intent })?;
                }
                Command::LiveEnded => {
                    self.stop_live(t)?;
                    self.log(t, SessionEvent::LiveEnded {})?;
                }
                Command::Cue { id, index, intent, round, seconds } => {
                    let cue = SessionEvent::Cue {
                        recording: id.file_stem(),
                        index: index as u32 + 1,
                        intent: Some(intent),
                        label: intent.label(),
                        round: Some(round),
                        seconds,
                    };
                    self.cue(intent, cue, t)?
                }
                Command::Motor(cmd) => match self.rig.orthosis.command(cmd, t) {
                    Err(e) => self.fault(t, format!("orthosis: {e}"))?,
                    Ok(Verdict::Sent { command }) => {
                        self.last_motor = Some((command, t));
                        self.motor_commands += 1;
                        self.log(t, SessionEvent::Motor { command })?;
                    }
                    Ok(verdict) => self
                        .log(t, SessionEvent::MotorSuppressed { command: cmd, verdict: Some(verdict), reason: None })?,
                },
                Command::EndRecording { id, attempt, outcome } => self.end_recording(id, attempt, outcome, t)?,
                Command::BreakStarted { seconds, message } => {
                    self.log(t, SessionEvent::BreakStarted { seconds, message })?
                }
                Command::Paused => {
                    // A paused session never leaves the classifier driving the hand.
                    if let Some(live) = &self.live {
                        self.paused_live = Some((live.kind, live.feedback, live.motor, live.cue));
                    }
                    self.stop_live(t)?;
                    self.log(t, SessionEvent::Paused {})?
                }
                Command::Resumed => {
                    self.log(t, SessionEvent::Resumed {})?;
                    if let Some((kind, feedback, motor, cue)) = self.paused_live.take()
                        && matches!(self.runner.phase(), Phase::Live { .. })
                    {
                        self.start_live(kind, feedback, motor, t)?;
                        if let Some(live) = &mut self.live {
                            live.cue = cue;
                        }
                    }
                }
                Command::Replacing { id } => {
                    self.replacing = Some(id);
                    self.message = Some(format!("{} again: the new take replaces it in training", id.file_stem()));
                }
                Command::Note(text) => {
                    self.message = Some("note saved".into());
                    self.notes.push((t, text.clone()));
                    self.log(t, SessionEvent::Note { text })?
                }
                Command::Finished { aborted } => {
                    self.stop_live(t)?;
                    self.paused_live = None;
                    // At the end, on abort and on quit alike: the hand is not left held open.
                    self.rest_tendon(t)?;
                    self.log(t, SessionEvent::SessionFinished { aborted })?
                }
            }
        }
        Ok(())
    }

    /// A recording's cue: the simulated subject follows it, the band buzzes where it can, the
    /// log keeps it.
    fn cue(&mut self, intent: Intent, cue: SessionEvent, t: Nanos) -> Result<()> {
        self.rig.subject(|s| s.on_cue(intent, t));
        if self.rig.haptic_cues {
            let _ = self.rig.armband.haptic_cue();
        }
        self.log(t, cue)
    }

    /// Ends the session, saving everything. Safe to call before the protocol finished (the
    /// session is then recorded as aborted).
    pub fn finish(self) -> Result<SessionMeta> {
        self.finish_keeping_devices().0
    }

    /// As [`finish`](Self::finish), handing back the devices so the console can keep serving the
    /// emergency stop on its finished screen. The session is closed even when a device failed.
    pub fn finish_keeping_devices(mut self) -> (Result<SessionMeta>, Rig) {
        let result = self.close();
        (result, self.rig)
    }

    /// After a failed write: the motor held and the armband stopped, but nothing more written.
    /// The session stays as the crash left it (`running` on disk, its open recording a
    /// `.partial`), which recovery keeps up to the last complete row; closing it here would
    /// write on through the fault.
    pub fn abandon(mut self) -> Rig {
        let now = self.clock.now();
        // Nothing more is written, but the hand still goes to rest.
        if let Err(e) = self.rig.orthosis.rest(now) {
            tracing::error!("while sending the orthosis to rest: {e}");
        }
        let _ = self.rig.armband.stop();
        tracing::error!(session = %self.session_id, "session left for recovery after an error");
        drop(self.writer.take());
        self.rig
    }

    fn close(&mut self) -> Result<SessionMeta> {
        let now = self.clock.now();
        if !self.runner.is_finished() {
            let cmds = self.runner.step(Event::Operator(OperatorAction::Abort), now);
            if let Err(e) = self.apply(cmds, now) {
                tracing::error!("while aborting at finish: {e:#}");
            }
        }
        let _ = self.rig.armband.stop();
        if self.bad_samples > 0 {
            let total = self.bad_samples;
            let _ = self.log(now, SessionEvent::SamplesDropped { reason: "not finite".into(), samples: total });
        }
        let aborted = matches!(self.runner.phase(), Phase::Finished { aborted: true });
        let status = if aborted { SessionStatus::Aborted } else { SessionStatus::Completed };
        let ended = rfc3339(self.clock.unix_nanos());
        let writer = self.writer.take().expect("finish runs once");
        tracing::info!(session = %self.session_id, status = status.name(), "session finished");
        writer.close(status, now, ended)
    }

    pub fn tendon(&self) -> TendonState {
        self.orthosis.tendon
    }

    pub fn emergency_stopped(&self) -> bool {
        self.rig.orthosis.emergency_stopped()
    }

    /// The orthosis's status as last read.
    pub fn orthosis(&self) -> OrthosisStatus {
        self.orthosis
    }

    pub fn elapsed_s(&self) -> f64 {
        as_secs(self.clock.now())
    }
}

#[cfg(test)]
mod tests;
