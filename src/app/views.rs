//! Engine state → the plain view models that `orthotact-screens` draws.

use super::{Action, App, EngineThread, Mode};
use crate::clock::hms;
use crate::engine::{EngineAction, EngineSnapshot};
use crate::protocol::{AvailableAction, OperatorAction, Phase, StageKind};
use crate::vocab::Intent;
use orthotact_screens::{
    CollectPhase, CollectProgress, CollectView, CueDisplay, Detail, HomeView, IntentKind, KeyHint, ListItem,
    OrthosisView, SessionItem,
};

/// The key of `action` on this screen; the stop, the ways out and the keys overlay are kept on
/// a narrow help bar.
fn hint(app: &App, mode: Mode, action: Action, label: &str) -> Option<KeyHint> {
    let keep =
        matches!(action, Action::Quit | Action::Back | Action::ShowKeys | Action::Engine(EngineAction::EmergencyStop));
    app.keymap.hint(mode, &action, label).map(|h| if keep { h.kept() } else { h })
}

pub fn home(app: &App) -> HomeView {
    let lib = &app.opts.library;
    let h = &app.home;
    let mode = app.mode();
    let help = match mode {
        Mode::Recovery => {
            vec![hint(app, mode, Action::Recover, "recover now"), hint(app, mode, Action::Dismiss, "later")]
        }
        // The form takes keys as text: its keys are fixed, not the keymap's.
        _ if h.form.is_some() || h.operator_form.is_some() => {
            vec![
                Some(KeyHint::new("Enter", "enrol")),
                Some(KeyHint::new("Tab", "next field")),
                Some(KeyHint::new("Esc", "cancel")),
            ]
        }
        _ => vec![
            hint(
                app,
                mode,
                Action::StartSession,
                if h.focus == orthotact_screens::HomeFocus::Sessions { "open session" } else { "start session" },
            ),
            hint(app, mode, Action::NextPanel, "next panel"),
            // The arrows go first when the bar is narrow: what they do is plain.
            hint(app, mode, Action::EnrolSubject, "enrol subject"),
            hint(app, mode, Action::EditSubject, "edit subject"),
            hint(app, mode, Action::OpenTrials, "trials"),
            hint(app, mode, Action::ChangeOperator, "operator"),
            hint(app, mode, Action::Up, "up"),
            hint(app, mode, Action::Down, "down"),
            hint(app, mode, Action::Refresh, "refresh"),
            hint(app, mode, Action::ShowKeys, "keys"),
            hint(app, mode, Action::Quit, "quit"),
        ],
    };
    HomeView {
        subjects: lib
            .subjects
            .iter()
            .map(|s| match s.value.clinical.fm_ue {
                Some(fm) => format!("{} · FM-UE {fm}", s.name),
                None => format!("{} · healthy", s.name),
            })
            .collect(),
        protocols: lib.protocols.iter().map(|p| ListItem { name: p.name.clone(), description: p.value.description.clone() }).collect(),
        devices: lib.devices.iter().map(|d| ListItem { name: d.name.clone(), description: d.value.description.clone() }).collect(),
        recent_sessions: h
            .shown_sessions()
            .into_iter()
            .take(50)
            .map(|s| SessionItem {
                id: s.meta.id.clone(),
                protocol: s.meta.start.protocol_name.clone(),
                status: if s.crashed { "interrupted".into() } else { s.meta.status.name().into() },
                started: s.meta.start.started_at.replace('T', " ").chars().take(19).collect(),
                recordings: s.meta.recordings.iter().filter(|r| r.holds_data()).count(),
            })
            .collect(),
        session_filter: h.filter.clone(),
        selected_subject: h.subject,
        selected_protocol: h.protocol,
        selected_device: h.device,
        selected_session: h.session,
        focus: h.focus,
        data_dir: app.opts.data_dir.display().to_string(),
        recovery_prompt: h.show_recovery.then(|| {
            let ids: Vec<&str> = h.crashed.iter().map(|s| s.meta.id.as_str()).collect();
            format!(
                "{} session(s) were interrupted (the program stopped mid-recording): {}.\n\nRecover now? Every sample up to the last flush is kept and the session is marked interrupted.",
                ids.len(),
                ids.join(", ")
            )
        }),
        message: h.message.clone(),
        detail: detail(app),
        form: h.operator_form.as_ref().map(|f| f.view()).or_else(|| h.form.as_ref().map(|f| f.view())),
        operator: h.operator.clone().unwrap_or_else(|| "not yet asked".into()),
        help: help.into_iter().flatten().collect(),
    }
}

/// The stored-session screen's keys: the chooser's while it is open.
pub fn stored_help(app: &App, b: &super::browse::Browse) -> Vec<KeyHint> {
    let mode = Mode::Stored;
    let keys = if b.choosing() {
        // Enter does what the chosen row is: a format exports, the checkbox toggles.
        let enter = if b.on_anonymize_row() { "toggle anonymized" } else { "export" };
        vec![hint(app, mode, Action::Confirm, enter), hint(app, mode, Action::Back, "cancel")]
    } else {
        // While a job runs, only what works then.
        let idle = !b.busy();
        vec![
            if b.busy() { hint(app, mode, Action::Cancel, "stop") } else { None },
            idle.then(|| hint(app, mode, Action::Export, "export")).flatten(),
            idle.then(|| hint(app, mode, Action::Report, "report again")).flatten(),
            if b.recoverable() { hint(app, mode, Action::Recover, "recover") } else { None },
            hint(app, mode, Action::ShowPath, "report folder"),
            hint(app, mode, Action::ShowEvents, if b.showing_events() { "recordings" } else { "events" }),
            idle.then(|| hint(app, mode, Action::Back, "back")).flatten(),
        ]
    };
    keys.into_iter().flatten().collect()
}

pub fn trials_help(app: &App, t: &super::trials_home::TrialsHome) -> Vec<KeyHint> {
    use orthotact_screens::trials_home::TrialsFocus;
    let mode = Mode::TrialsHome;
    let on_settings = t.focus == TrialsFocus::Settings;
    // A stopped run resumes; any other stored run is replayed, episode by episode.
    let resumes = !on_settings && t.chosen_run_resumes();
    let keys = [
        if t.busy() { hint(app, mode, Action::Cancel, "stop the run") } else { None },
        hint(
            app,
            mode,
            Action::RunTrials,
            if on_settings {
                "run"
            } else if resumes {
                "resume"
            } else {
                "replay"
            },
        ),
        if on_settings || resumes {
            hint(app, mode, Action::WatchTrials, if on_settings { "watch live" } else { "resume live" })
        } else {
            None
        },
        if on_settings { hint(app, mode, Action::NextValue, "change") } else { None },
        hint(app, mode, Action::Down, "down"),
        hint(app, mode, Action::NextPanel, if on_settings { "stored runs" } else { "settings" }),
        hint(app, mode, Action::Back, "back"),
    ];
    keys.into_iter().flatten().collect()
}

/// The focused list's selection in full, for the detail pane.
fn detail(app: &App) -> Option<Detail> {
    use orthotact_screens::HomeFocus as F;
    let (lib, h) = (&app.opts.library, &app.home);
    Some(match h.focus {
        F::Subject => {
            let s = lib.subjects.get(h.subject)?;
            let facts = crate::subjects::clinical_summary(&s.value.clinical);
            Detail { title: s.name.clone(), text: format!("{}\n{facts}", s.value.description) }
        }
        F::Protocol => {
            let p = lib.protocols.get(h.protocol)?;
            let minutes = p.value.planned_seconds() / 60.0;
            Detail {
                title: p.name.clone(),
                text: format!(
                    "{}\nabout {minutes:.0} min planned (without prompts and training), {} recordings",
                    p.value.description,
                    p.value.recording_count()
                ),
            }
        }
        F::Devices => {
            let d = lib.devices.get(h.device)?;
            Detail {
                title: d.name.clone(),
                text: format!(
                    "{}\n{}",
                    d.value.description,
                    format!(
                        "armband: {:?}, {:?} · orthosis: {:?}",
                        d.value.armband.kind, d.value.armband.mode, d.value.orthosis.kind
                    )
                    .to_lowercase()
                ),
            }
        }
        F::Sessions => {
            let s = *h.shown_sessions().get(h.session)?;
            let state = if s.crashed { "interrupted" } else { s.meta.status.name() };
            Detail {
                title: s.meta.id.clone(),
                text: format!(
                    "{} · {} · {state} · started {}\n{}",
                    s.meta.start.subject,
                    s.meta.start.protocol_name,
                    s.meta.start.started_at.replace('T', " ").chars().take(16).collect::<String>(),
                    s.meta.saved_summary()
                ),
            }
        }
    })
}

fn intent_kind(i: Intent) -> IntentKind {
    match i {
        Intent::Relax => IntentKind::Relax,
        Intent::Open => IntentKind::Open,
        Intent::Close => IntentKind::Close,
    }
}

/// A question the session screen asks before an action that sets data aside or ends the
/// session; `y` does it, `n` goes on. The cue stays on screen: the recording goes on meanwhile.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ask {
    Abort,
    /// Pausing a recording sets its attempt aside.
    Pause,
    Redo,
    Skip,
}

impl Ask {
    /// The question for `op` in `phase`, when it loses or skips a recording (redo at a training
    /// review retrains, a skip during a break ends the break: nothing to ask).
    pub fn before(op: &OperatorAction, phase: Option<&Phase>) -> Option<Ask> {
        match (op, phase?) {
            (OperatorAction::Redo, Phase::Recording { .. }) => Some(Ask::Redo),
            (OperatorAction::Skip, Phase::Recording { .. } | Phase::Prompt { .. } | Phase::GetReady { .. }) => {
                Some(Ask::Skip)
            }
            (OperatorAction::Skip, Phase::Paused { was, .. }) if matches!(**was, Phase::Recording { .. }) => {
                Some(Ask::Skip)
            }
            _ => None,
        }
    }

    /// What `y` sends.
    pub fn action(self) -> OperatorAction {
        match self {
            Ask::Abort => OperatorAction::Abort,
            Ask::Pause => OperatorAction::Pause,
            Ask::Redo => OperatorAction::Redo,
            Ask::Skip => OperatorAction::Skip,
        }
    }

    /// The question, and what answering yes does (after the keys, so a narrow line keeps them).
    fn question(self) -> (&'static str, &'static str) {
        match self {
            Ask::Abort => ("ABORT THE SESSION?", "the recording goes on while you decide; everything so far is saved"),
            Ask::Pause => (
                "PAUSE?",
                "this attempt is set aside (kept on disk) and the recording starts again from its first cue, 3 s \
                 after resume",
            ),
            Ask::Redo => ("REDO THIS RECORDING?", "this attempt is set aside (kept on disk)"),
            Ask::Skip => ("SKIP THIS RECORDING?", "it is left out of the session"),
        }
    }

    fn verb(self) -> &'static str {
        match self {
            Ask::Abort => "abort session",
            Ask::Pause => "pause",
            Ask::Redo => "redo",
            Ask::Skip => "skip",
        }
    }
}

pub fn collect(app: &App, engine: &EngineThread, note: Option<&str>, ask: Option<Ask>) -> CollectView {
    let Some(snap) = engine.snapshot() else {
        return CollectView { message: Some("starting devices…".into()), ..Default::default() };
    };
    let mode = app.mode();
    let mut view = collect_view(&snap);
    if let Some(outcome) = engine.outcome() {
        let (aborted, summary) = match outcome {
            Ok(meta) => (
                meta.status == crate::session::SessionStatus::Aborted,
                format!("{} — {}, in {}", meta.id, meta.saved_summary(), snap.session_dir.display()),
            ),
            Err(e) => (true, format!("stopped by an error: {e}")),
        };
        let summary = match &snap.orthosis_at_end {
            Some(hand) => format!("{summary}\n{hand}"),
            None => summary,
        };
        view.phase = CollectPhase::Finished { aborted, summary };
        view.cue = None;
    }
    view.note_input = note.map(str::to_owned);
    if let Some(ask) = ask {
        // The cue stays on screen: the recording goes on while the OT decides. One instruction,
        // in the question, with the keys the keymap binds (the help bar keeps only the
        // emergency stop), so the two cannot disagree.
        let key = |a: Action| app.keymap.answer_key(Mode::Confirm, &a).unwrap_or_else(|| "?".into());
        let (question, what) = ask.question();
        view.message = Some(format!(
            "{question} {} {} · {} go on · {what}",
            key(Action::Confirm),
            ask.verb(),
            key(Action::Dismiss)
        ));
    }
    let op = |o| Action::Engine(EngineAction::Protocol(o));
    let estop = hint(app, mode, Action::Engine(EngineAction::EmergencyStop), "E-STOP");
    let mut help = vec![estop.clone()];
    if mode == Mode::Collect {
        if snap.emergency_stop {
            help.push(hint(app, mode, Action::Engine(EngineAction::ReleaseEmergencyStop), "release E-STOP"));
        }
        // While the stop is latched, going on is refused: not offered.
        let refused = |a: &&AvailableAction| {
            snap.emergency_stop && matches!(a, AvailableAction::Resume | AvailableAction::Continue)
        };
        // One recording again needs one to choose: not offered after a failed training.
        let nothing_to_choose = snap.review.as_ref().is_none_or(|r| r.recordings.is_empty());
        let refused =
            |a: &&AvailableAction| refused(a) || (nothing_to_choose && matches!(a, AvailableAction::RecordOneAgain));
        for a in snap.actions.iter().filter(|a| !refused(a)) {
            help.push(match a {
                AvailableAction::Continue => hint(app, mode, op(OperatorAction::Continue), "continue"),
                AvailableAction::Pause => hint(app, mode, Action::TogglePause, "pause"),
                AvailableAction::Resume => hint(app, mode, Action::TogglePause, "resume"),
                AvailableAction::Redo if matches!(snap.runner.phase, Phase::Review { .. }) => {
                    hint(app, mode, op(OperatorAction::Redo), "retrain")
                }
                AvailableAction::Redo => hint(app, mode, op(OperatorAction::Redo), "redo"),
                AvailableAction::Back => hint(app, mode, op(OperatorAction::Back), "record again"),
                AvailableAction::RecordOneAgain => hint(app, mode, Action::RecordOneAgain, "record one again"),
                AvailableAction::Skip => hint(app, mode, op(OperatorAction::Skip), "skip"),
                AvailableAction::Note => hint(app, mode, Action::OpenNote, "note"),
                AvailableAction::Abort => hint(app, mode, Action::AskAbort, "abort"),
            });
        }
        // The marker key, wherever the subject is doing something worth marking (last: the
        // narrowest screens cut the bar from its end).
        if matches!(snap.runner.phase, Phase::Recording { .. } | Phase::Live { .. }) {
            help.push(hint(app, mode, Action::Engine(EngineAction::Marker { label: None }), "marker"));
        }
    } else if let (Mode::Confirm, Some(_)) = (mode, ask) {
        help = vec![estop];
    } else if mode == Mode::Finished {
        help = vec![hint(app, mode, Action::Back, "back to home"), estop];
    }
    if note.is_some() {
        help = vec![
            Some(KeyHint::new("F1", "E-STOP")),
            Some(KeyHint::new("enter", "save note")),
            Some(KeyHint::new("esc", "cancel")),
        ];
    }
    view.help = help.into_iter().flatten().collect();
    view
}

/// The part of the collection view that depends only on an engine snapshot.
/// A long session (planned past this many seconds) is warned of its end this many seconds ahead.
const LONG_SESSION_S: f64 = 30.0 * 60.0;
const ENDING_SOON_S: f64 = 5.0 * 60.0;

/// Whole minutes for the progress panel (`< 1 min` below one).
fn minutes(s: f64) -> String {
    if s < 60.0 { "< 1 min".into() } else { format!("{:.0} min", s / 60.0) }
}

pub fn collect_view(snap: &EngineSnapshot) -> CollectView {
    let r = &snap.runner;
    let phase = match &r.phase {
        Phase::Paused { .. } if snap.emergency_stop => CollectPhase::EmergencyStop,
        Phase::Paused { .. } => CollectPhase::Paused,
        Phase::Prompt { question } => CollectPhase::Prompt(question.clone()),
        Phase::Break { .. } => CollectPhase::Break(r.break_message.clone().unwrap_or_else(|| r.stage_title.clone())),
        Phase::Rest { .. } => CollectPhase::Break("rest before the next recording".into()),
        Phase::GetReady { until } => {
            let left = (until.saturating_sub(snap.now) as f64 / crate::clock::NANOS_PER_SEC as f64).ceil().max(1.0);
            CollectPhase::GetReady(format!("the recording starts again from its first cue in {left:.0} s"))
        }
        Phase::Finished { aborted } => CollectPhase::Finished { aborted: *aborted, summary: "saving…".into() },
        Phase::Job { .. } => {
            CollectPhase::Break(snap.job.as_ref().map(|j| format!("{}: {}", j.0, j.2)).unwrap_or_default())
        }
        Phase::Review { .. } => CollectPhase::Break("training finished: review".into()),
        Phase::Recording { .. } | Phase::NotStarted | Phase::Live { .. } => CollectPhase::Recording,
    };
    let condition = r.recording.map(|id| id.condition.name().to_owned()).unwrap_or_default();
    CollectView {
        subject: snap.subject.clone(),
        protocol: snap.protocol.clone(),
        stage: format!(
            "stage {}/{} · {} · {}{}",
            (r.stage_index + 1).min(r.stage_count),
            r.stage_count,
            r.stage_kind.map_or("done", crate::protocol::StageKind::name),
            r.stage_title,
            if r.iteration > 0 { format!(" · iteration {}/{}", r.iteration, r.iterations) } else { String::new() }
        ),
        phase,
        cue: r.cue.map(|i| CueDisplay { label: i.name().to_uppercase(), intent: intent_kind(i) }),
        countdown_s: r.remaining_s,
        cue_fraction: if r.span_s > 0.0 { (1.0 - r.remaining_s / r.span_s).clamp(0.0, 1.0) } else { 0.0 },
        up_next: match (r.next_cue, r.cue) {
            (Some(next), _) => Some(next.name().to_owned()),
            (None, Some(_)) => Some("end of recording".into()),
            _ => r.recording.map(|id| format!("{} · recording {}", id.condition, id.k)),
        },
        progress: CollectProgress {
            condition_name: condition,
            condition: (r.condition_index + 1, r.condition_count),
            recording: (r.recording.map(|id| id.k as usize).unwrap_or(0), r.recordings_per_condition as usize),
            round: (r.round as usize, r.rounds as usize),
            cue: (if r.cue.is_some() { r.cue_index + 1 } else { 0 }, r.cue_count),
            session: (r.recordings_done, r.recordings_total),
            left: (r.planned_left_s > 0.0).then(|| format!("about {}", minutes(r.planned_left_s))),
            next_break: r.next_break_in_s.map(|s| format!("in {}", minutes(s))),
            // A session planned past half an hour gets a warning in its last five minutes.
            ending_soon: r.planned_left_s <= ENDING_SOON_S
                && crate::clock::as_secs(snap.now) + r.planned_left_s > LONG_SESSION_S,
            // Where the recording goes, shown before it starts as while it runs.
            file: r.recording.map(|id| format!("{}.csv", id.file_stem())),
        },
        notes: snap.notes.iter().rev().map(|(t, text)| format!("{} {text}", hms(*t))).collect(),
        emg: snap.emg.iter().map(|ch| ch.iter().map(|v| v.max(0.0) as u64).collect()).collect(),
        orthosis: OrthosisView {
            tendon: snap.orthosis.tendon.name().into(),
            position: snap.orthosis.motor_position as f64,
            motor_enabled: snap.orthosis.motor_enabled,
            emergency_stop: snap.emergency_stop,
            last_command: snap.last_motor.map(|(c, t)| {
                format!(
                    "{} @ {}",
                    serde_json::to_value(c).ok().and_then(|v| v.as_str().map(str::to_owned)).unwrap_or_default(),
                    hms(t)
                )
            }),
        },
        // A rehearsal says so on every session screen, beside its clock.
        clock: match snap.rehearsal {
            Some(speed) => format!("REHEARSAL · {speed}× · {}", hms(snap.now)),
            None => hms(snap.now),
        },
        alarms: snap.alarms.clone(),
        message: snap.message.clone(),
        note_input: None,
        help: Vec::new(),
    }
}

/// The practice screen, from the same snapshot (and the help and header the collection view has).
pub fn practice(snap: &EngineSnapshot, base: CollectView) -> orthotact_screens::PracticeView {
    let live = snap.live.as_ref().expect("practice is drawn while the classifier runs");
    let r = &snap.runner;
    let title = match live.kind {
        StageKind::Practice => "practice with feedback".to_owned(),
        StageKind::FunctionalTask => "functional task".to_owned(),
        _ => {
            format!("recording under classifier control · {}", r.recording.map(|id| id.file_stem()).unwrap_or_default())
        }
    };
    orthotact_screens::PracticeView {
        subject: base.subject,
        protocol: base.protocol,
        stage: base.stage,
        title,
        clock: base.clock,
        cue: base.cue,
        cue_remaining_s: r.remaining_s,
        stage_remaining_s: r.live_remaining_s,
        probs: live.probs,
        feedback: live.feedback,
        motor: live.motor,
        history: live.history.iter().map(|i| intent_kind(*i)).collect(),
        model: snap.model.clone().unwrap_or_default(),
        latency: if live.latency.count == 0 {
            "—".into()
        } else {
            format!("p50 {:.0} µs · p99 {:.0} µs", live.latency.p50_us, live.latency.p99_us)
        },
        instructions: r.break_message.clone(),
        orthosis: base.orthosis,
        paused: matches!(r.phase, Phase::Paused { .. }),
        alarms: base.alarms,
        message: base.message,
        help: base.help,
    }
}

/// The training screen: the job's progress, then the review.
/// The training screen; `chosen` is the review's recording the operator has picked.
pub fn training(snap: &EngineSnapshot, base: CollectView, chosen: usize) -> orthotact_screens::TrainingView {
    orthotact_screens::TrainingView {
        subject: base.subject,
        protocol: base.protocol,
        stage: base.stage,
        clock: base.clock,
        job: snap.job.clone(),
        emergency_stop: snap.emergency_stop,
        review: snap.review.as_ref().map(|r| orthotact_screens::ReviewView {
            iteration: r.iteration,
            model: r.model.clone(),
            train_samples: r.train_samples,
            test_samples: r.test_samples,
            train_accuracy: r.train_accuracy,
            test_accuracy: r.test_accuracy,
            labels: Intent::ALL.iter().map(|i| i.name().to_owned()).collect(),
            confusion: r.confusion.counts.clone(),
            per_class: r.per_class.clone(),
            recordings: r
                .recordings
                .iter()
                .map(|x| orthotact_screens::ReviewedRecordingView {
                    name: x.file.rsplit('/').next().unwrap_or(&x.file).trim_end_matches(".csv").to_owned(),
                    training: x.training,
                    seconds: x.seconds,
                    accuracy: x.accuracy,
                    envelope: x.envelope.clone(),
                    labels: x.labels.clone(),
                })
                .collect(),
            selected: chosen.min(r.recordings.len().saturating_sub(1)),
        }),
        error: snap.review_error.clone(),
        accuracies: snap.accuracies.clone(),
        alarms: base.alarms,
        message: base.message,
        help: base.help,
    }
}

pub fn device_check(app: &App, check: &crate::device::check::DeviceCheck) -> orthotact_screens::DeviceCheckView {
    let s = check.snapshot();
    let lib = &app.opts.library;
    let name = |i: usize, names: Vec<&str>| names.get(i).map(|n| (*n).to_owned()).unwrap_or_default();
    let title = format!(
        "{} · {} · {}",
        name(app.home.device, lib.devices.iter().map(|e| e.name.as_str()).collect()),
        name(app.home.subject, lib.subjects.iter().map(|e| e.name.as_str()).collect()),
        name(app.home.protocol, lib.protocols.iter().map(|e| e.name.as_str()).collect()),
    );
    let mode = Mode::Check;
    let mut help = vec![hint(app, mode, Action::Engine(EngineAction::EmergencyStop), "E-STOP")];
    if s.problems.is_empty() {
        help.push(hint(app, mode, Action::StartSession, "start session"));
    }
    // While the stop holds the motor, a test move would only be refused: offer the release.
    let stopped = s.motor_held;
    if !stopped {
        help.extend([hint(app, mode, Action::TestOpen, "test open"), hint(app, mode, Action::TestClose, "test close")]);
    }
    if s.calibration.is_none() {
        help.push(hint(app, mode, Action::CalibrateBand, "band check"));
    }
    if stopped {
        help.push(hint(app, mode, Action::Engine(EngineAction::ReleaseEmergencyStop), "enable motor"));
    }
    help.push(hint(app, mode, Action::Back, "back"));
    let raw = s.armband.mode == crate::config::profile::EmgMode::Raw200hz;
    orthotact_screens::DeviceCheckView {
        title,
        armband: s.armband.name.clone(),
        expected_rate: s.armband.rate_hz,
        measured_rate: s.measured_rate,
        levels: s.levels.iter().map(|v| *v as f64).collect(),
        full_scale: if raw { 128.0 } else { 200.0 },
        battery_percent: s.health.battery_percent,
        firmware: s.health.firmware.clone(),
        state: s.health.state.clone(),
        lost_samples: s.health.lost_samples,
        orthosis_name: s.orthosis_name.clone(),
        orthosis: s
            .orthosis
            .map(|o| OrthosisView {
                tendon: o.tendon.name().into(),
                position: o.motor_position as f64,
                motor_enabled: o.motor_enabled,
                emergency_stop: s.motor_held,
                last_command: None,
            })
            .unwrap_or_default(),
        last_test: s.last_test.clone(),
        problems: s.problems.clone(),
        calibration: s.calibration.map(|(intent, left)| {
            format!("band check: {} · {left:.0} s", crate::device::check::calibration_instruction(intent))
        }),
        band: s.band.clone(),
        help: help.into_iter().flatten().collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rehearsal_is_named_beside_the_clock_on_every_session_screen() {
        let data = tempfile::tempdir().unwrap();
        let lib = crate::config::Library::load(None).unwrap();
        let clock: crate::clock::SharedClock = std::sync::Arc::new(crate::clock::WallClock::with_speed(10.0));
        let cfg = crate::engine::EngineConfig::from_library(&lib, "four-conditions", "S1", "sim", data.path(), clock)
            .unwrap();
        let e = crate::engine::Engine::start(cfg).unwrap();
        let view = collect_view(&e.snapshot());
        assert!(view.clock.starts_with("REHEARSAL · 10× · 00:00:0"), "{}", view.clock);
        e.finish().unwrap();
    }
}
