//! The session engine: connects the protocol runner, the devices and the session writer on one
//! clock. It knows nothing of terminals: the console and headless mode drive it with the same
//! actions and read the same snapshots.

pub mod iteration;
mod jobs;
mod live;
mod recording;

use crate::clock::{Nanos, SharedClock, as_secs, hms};
use crate::config::profile::{DeviceProfile, SubjectProfile};
use crate::device::Rig;
use crate::device::armband::EmgSample;
use crate::device::orthosis::{OrthosisStatus, TendonState};
use crate::intent::model::IntentModel;
use crate::protocol::{AvailableAction, Command, Event, OperatorAction, Phase, Protocol, Runner, RunnerView};
use crate::report::records::TrainingReview;
use crate::session::{
    DecisionMotor, NewSession, SessionEvent, SessionMeta, SessionStatus, SessionStore, SessionWriter, SyncPolicy,
    rfc3339,
};
use crate::vocab::{CHANNELS, Intent, MotorCommand, Verdict};
use anyhow::{Context, Result};
use jobs::RunningJob;
use live::Live;
pub use live::LiveView;
use serde::{Deserialize, Serialize};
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
        })
    }
}

/// What screens and reports see of the engine at one instant.
#[derive(Debug, Clone)]
pub struct EngineSnapshot {
    pub session_id: String,
    pub session_dir: PathBuf,
    pub subject: String,
    pub protocol: String,
    pub now: Nanos,
    pub runner: RunnerView,
    pub orthosis: OrthosisStatus,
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
    review_error: Option<String>,
    accuracies: Vec<(u32, f64)>,
    /// The live stage a pause interrupted: kind, feedback, motor, cue.
    paused_live: Option<(&'static str, bool, bool, Option<Intent>)>,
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
        let meta = SessionMeta::new(NewSession {
            subject: cfg.subject.id.clone(),
            operator: cfg.operator.clone(),
            protocol_name: cfg.protocol_name.clone(),
            protocol: cfg.protocol.clone(),
            devices_name: cfg.devices_name.clone(),
            devices: cfg.devices.clone(),
            seed: cfg.seed,
            day: cfg.day,
            virtual_clock: cfg.clock.is_virtual(),
            started_at: started_at.clone(),
        });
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
        // A sample that is not all numbers is never written nor classified: counted, reported
        // once per episode, and the watchdogs see the gap it leaves.
        let before = samples.len();
        samples.retain(EmgSample::is_finite);
        let dropped = (before - samples.len()) as u64;
        if dropped > 0 && !self.in_bad_samples {
            self.fault(now, format!("armband: samples with NaN or infinite values dropped (from {})", hms(now)))?;
        }
        self.in_bad_samples = dropped > 0;
        self.bad_samples += dropped;
        if let Err(e) = polled {
            // Once per episode: a driver that fails every poll must not flood the log.
            if self.lost_since.is_none() {
                self.lost_since = Some(now);
                self.fault(now, format!("armband: {e}"))?;
            }
        }
        if let (Some(lost), Some(first)) = (self.lost_since, samples.first()) {
            // The recording goes on; the gap is in the log and in emg_timer_stamp.
            self.lost_since = None;
            let gap = as_secs(first.t.saturating_sub(lost));
            self.alarm(first.t, format!("{} armband streaming again after {gap:.1} s", hms(first.t)));
            self.log(first.t, SessionEvent::ArmbandResumed { gap_s: gap })?;
        }
        if let Some(since) = self.waiting_since {
            match samples.first() {
                Some(first) => {
                    let t = first.t.max(since);
                    self.waiting_since = None;
                    self.message = None;
                    let armband = self.rig.armband.info().name.to_string();
                    self.log(t, SessionEvent::ArmbandStreaming { armband, after_s: as_secs(t - since) })?;
                    let cmds = self.runner.start(t);
                    self.apply(cmds, t)?;
                }
                None if now.saturating_sub(since) > ARMBAND_START_TIMEOUT && !self.silent_alarm => {
                    self.silent_alarm = true;
                    let what = format!(
                        "no data from the {} after {:.0} s: check it is on and in range",
                        self.rig.armband.info().name,
                        as_secs(ARMBAND_START_TIMEOUT)
                    );
                    self.fault(now, what)?;
                }
                None => self.message = Some("waiting for the armband…".into()),
            }
        }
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

    pub fn handle(&mut self, action: EngineAction) -> Result<()> {
        let now = self.clock.now();
        match action {
            EngineAction::EmergencyStop => {
                // The motor first, then the bookkeeping: nothing may delay the stop.
                let stopped = self.rig.orthosis.emergency_stop(now);
                self.alarm(now, format!("EMERGENCY STOP at {}", hms(now)));
                if let Err(e) = &stopped {
                    // The guard stays latched and keeps resending; the OT must know it did not land.
                    self.alarm(now, format!("the stop did not reach the orthosis ({e}): use its hardware stop"));
                }
                self.log(now, SessionEvent::EmergencyStop { ok: stopped.is_ok() })?;
                self.last_motor = Some((MotorCommand::Stop, now));
                if matches!(
                    self.runner.phase(),
                    Phase::Recording { .. } | Phase::Rest { .. } | Phase::Break { .. } | Phase::Live { .. }
                ) {
                    let cmds = self.runner.step(Event::Operator(OperatorAction::Pause), now);
                    self.apply(cmds, now)?;
                }
            }
            EngineAction::ReleaseEmergencyStop => match self.rig.orthosis.release(now) {
                Ok(true) => {
                    self.message = Some("motor enabled again; resume when ready".into());
                    self.log(now, SessionEvent::EmergencyStopReleased {})?;
                }
                Ok(false) => {}
                Err(e) => self.message = Some(format!("cannot enable the motor: {e}")),
            },
            EngineAction::SimulateArmbandLinkLost | EngineAction::SimulateOrthosisUnplug => {
                let (fault, done) = match action {
                    EngineAction::SimulateArmbandLinkLost => {
                        ("armband-link-lost", self.rig.simulate_armband_link_lost(now))
                    }
                    _ => ("orthosis-unplugged", self.rig.simulate_orthosis_unplug(now)),
                };
                if done {
                    self.log(now, SessionEvent::Drill { fault: fault.into() })?;
                } else {
                    // Never a silent no-op: the refusal is an alarm, in the log and the report.
                    let what = format!("drill {fault} refused: fault drills need simulated devices");
                    self.alarm(now, format!("{} {what}", hms(now)));
                    self.message = Some(what);
                    self.log(now, SessionEvent::DrillRefused { fault: fault.into() })?;
                }
            }
            EngineAction::Terminate { signal } => {
                // The motor first: nothing may move while the session closes.
                self.hold_tendon(now);
                self.alarm(now, format!("{} {signal}: the session ends, everything saved", hms(now)));
                self.log(now, SessionEvent::Terminated { signal })?;
                let cmds = self.runner.step(Event::Operator(OperatorAction::Abort), now);
                self.apply(cmds, now)?;
            }
            EngineAction::Protocol(OperatorAction::Resume | OperatorAction::Continue)
                if self.rig.orthosis.emergency_stopped() =>
            {
                self.message = Some("the emergency stop is engaged: release it (e) before going on".into());
            }
            EngineAction::Protocol(OperatorAction::Continue)
                if matches!(self.runner.phase(), Phase::Review { ok: false }) =>
            {
                self.message = Some("training failed: retrain (r) or go back and record again (b)".into());
            }
            EngineAction::Protocol(OperatorAction::Continue) if self.waiting_since.is_some() => {
                self.message =
                    Some("the armband is not streaming yet: the session starts with its first sample".into());
            }
            EngineAction::Protocol(op) => {
                self.log(now, SessionEvent::Operator { action: op.clone() })?;
                let cmds = self.runner.step(Event::Operator(op), now);
                self.apply(cmds, now)?;
            }
        }
        if let Ok(status) = self.rig.orthosis.poll(now) {
            self.orthosis = status;
        }
        Ok(())
    }

    /// The orthosis's status as it reports it now (the cached one is from the last sample's poll).
    fn refresh_orthosis(&mut self, t: Nanos) {
        if let Ok(status) = self.rig.orthosis.poll(t) {
            self.orthosis = status;
        }
    }

    /// Holds the tendon unless the safety guard knows it still (its rule: the last motion sent
    /// counts as moving, whatever the last status report said).
    fn hold_tendon(&mut self, t: Nanos) {
        let _ = self.rig.orthosis.hold(t);
        self.refresh_orthosis(t);
    }

    /// Newest first, at most [`MAX_ALARMS`] kept for the screen (all are in events.jsonl).
    fn alarm(&mut self, _t: Nanos, text: String) {
        self.alarms.insert(0, text);
        self.alarms.truncate(MAX_ALARMS);
    }

    fn fault(&mut self, t: Nanos, what: String) -> Result<()> {
        tracing::warn!(%what, "fault");
        // Missing data must never leave the motor moving (the watchdog would hold it too, later).
        let held = self.rig.orthosis.command(MotorCommand::Hold, t);
        self.alarm(t, what.clone());
        let motor = match held {
            Ok(Verdict::Sent { .. }) => "held".to_owned(),
            Ok(verdict) => DecisionMotor::from(&verdict).name().to_owned(),
            Err(e) => format!("hold failed: {e}"),
        };
        self.log(t, SessionEvent::Fault { what, motor: Some(motor) })
    }

    fn apply(&mut self, cmds: Vec<Command>, t: Nanos) -> Result<()> {
        for cmd in cmds {
            match cmd {
                Command::StageStarted { index, kind, title } => {
                    self.log(t, SessionEvent::StageStarted { stage: index + 1, kind: kind.into(), title })?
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
                        SessionEvent::LiveStarted { kind: kind.into(), seconds, feedback, motor, instructions },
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
                    self.rig.subject(|s| s.on_cue(intent, t));
                    if self.rig.haptic_cues {
                        let _ = self.rig.armband.haptic_cue();
                    }
                    self.log(
                        t,
                        SessionEvent::Cue {
                            recording: id.file_stem(),
                            index: index as u32 + 1,
                            intent: Some(intent),
                            label: intent.label(),
                            round: Some(round),
                            seconds,
                        },
                    )?;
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
                Command::Note(text) => {
                    self.message = Some("note saved".into());
                    self.notes.push((t, text.clone()));
                    self.log(t, SessionEvent::Note { text })?
                }
                Command::Finished { aborted } => {
                    self.stop_live(t)?;
                    self.paused_live = None;
                    self.log(t, SessionEvent::SessionFinished { aborted })?
                }
            }
        }
        Ok(())
    }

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

    fn close(&mut self) -> Result<SessionMeta> {
        let now = self.clock.now();
        if !self.runner.is_finished() {
            let cmds = self.runner.step(Event::Operator(OperatorAction::Abort), now);
            if let Err(e) = self.apply(cmds, now) {
                tracing::error!("while aborting at finish: {e:#}");
            }
        }
        let _ = self.rig.armband.stop();
        self.hold_tendon(now);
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

    pub fn elapsed_s(&self) -> f64 {
        as_secs(self.clock.now())
    }
}

#[cfg(test)]
mod tests;
