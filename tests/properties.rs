//! Properties of a session under any sequence of operator actions, on any valid protocol: the
//! motor never moves on relax, never after an emergency stop until it is released, and no
//! completed recording is ever lost. First the pure protocol runner (many cases), then the whole
//! engine with its devices and its store (fewer: each case is a session).

mod common;

use orthotact::clock::{Clock, NANOS_PER_SEC, Nanos, SharedClock, VirtualClock};
use orthotact::config::{Definition, Library};
use orthotact::engine::{Engine, EngineAction, EngineConfig};
use orthotact::protocol::{Command, Condition, Event, OperatorAction, Phase, Protocol, RecordingOutcome, Runner};
use orthotact::vocab::{Intent, MotorCommand};
use proptest::prelude::*;
use std::collections::HashSet;
use std::sync::Arc;

const TICK: Nanos = NANOS_PER_SEC / 100;

/// `PROPTEST_CASES` when set (a long run), else `default`.
fn cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

/// A valid protocol of one or two collect stages, short enough to run to its end.
fn a_protocol() -> impl Strategy<Value = String> {
    let condition = proptest::sample::select(Condition::THESIS.to_vec());
    let stage = (
        proptest::collection::vec(condition, 1..=3),
        1u32..=2,
        1u32..=2,
        proptest::sample::select(vec![0.5, 1.0]),
        proptest::sample::select(vec!["never", "condition", "recording"]),
        proptest::sample::select(vec![0.0, 0.5]),
    )
        .prop_map(|(conditions, recordings, rounds, cue, prompt, rest)| {
            let mut unique: Vec<Condition> = Vec::new();
            for c in conditions {
                if !unique.contains(&c) {
                    unique.push(c);
                }
            }
            let names: Vec<String> = unique.iter().map(|c| format!("\"{}\"", c.name())).collect();
            format!(
                "[[stages]]\ntype = \"collect\"\nconditions = [{}]\nrecordings_per_condition = {recordings}\nrounds = {rounds}\n\
                 cue_seconds = {cue}\nmotor_delay_seconds = 0.2\nprompt = \"{prompt}\"\nrest_seconds = {rest}\n",
                names.join(", ")
            )
        });
    proptest::collection::vec(stage, 1..=2).prop_map(|stages| format!("description = \"p\"\n{}", stages.concat()))
}

#[derive(Debug, Clone)]
enum Act {
    Op(OperatorAction),
    Stop,
    Release,
}

fn an_action() -> impl Strategy<Value = (u64, Act)> {
    let act = prop_oneof![
        4 => Just(Act::Op(OperatorAction::Continue)),
        2 => Just(Act::Op(OperatorAction::Pause)),
        2 => Just(Act::Op(OperatorAction::Resume)),
        2 => Just(Act::Op(OperatorAction::Redo)),
        2 => Just(Act::Op(OperatorAction::Skip)),
        1 => Just(Act::Op(OperatorAction::Note("n".into()))),
        1 => Just(Act::Op(OperatorAction::Abort)),
        2 => Just(Act::Stop),
        2 => Just(Act::Release),
    ];
    (0u64..3000, act)
}

/// What the runner's commands say is going on, checked as they come.
#[derive(Default)]
struct Watch {
    recording: Option<(orthotact::protocol::RecordingId, u32, bool)>,
    cue: Option<Intent>,
    completed: HashSet<(orthotact::protocol::RecordingId, u32)>,
}

impl Watch {
    fn see(&mut self, c: &Command) -> Result<(), String> {
        match c {
            Command::StartRecording { id, attempt, motor_commanded, .. } => {
                if self.recording.is_some() {
                    return Err(format!("{id:?} started while another recording is open"));
                }
                self.recording = Some((*id, *attempt, *motor_commanded));
            }
            Command::Cue { intent, .. } => self.cue = Some(*intent),
            Command::Motor(m) => {
                let Some((id, _, commanded)) = self.recording else { return Err(format!("{m:?} outside a recording")) };
                let want = match m {
                    MotorCommand::Open => Intent::Open,
                    MotorCommand::Close => Intent::Close,
                    other => return Err(format!("the protocol sent {other:?}")),
                };
                if !commanded || !id.condition.motor_on() {
                    return Err(format!("{m:?} in {:?}, whose motor is not commanded", id.condition));
                }
                if self.cue != Some(want) {
                    return Err(format!("{m:?} during a {:?} cue", self.cue));
                }
            }
            Command::EndRecording { id, attempt, outcome } => {
                match self.recording.take() {
                    Some((open, a, _)) if open == *id && a == *attempt => {}
                    // A skip at a prompt ends a recording that never started (attempt 0).
                    None if *attempt == 0 && *outcome == RecordingOutcome::Skipped => {}
                    other => return Err(format!("{id:?} attempt {attempt} ended, but {other:?} was open")),
                }
                self.cue = None;
                if *outcome == RecordingOutcome::Completed && !self.completed.insert((*id, *attempt)) {
                    return Err(format!("{id:?} completed twice"));
                }
            }
            _ => {}
        }
        Ok(())
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases(128)))]

    #[test]
    fn the_runner_moves_the_motor_only_on_open_and_close_cues_whatever_the_operator_does(
        text in a_protocol(),
        actions in proptest::collection::vec(an_action(), 0..12),
    ) {
        let protocol = Protocol::parse("p.toml", &text).unwrap();
        let mut r = Runner::new(protocol);
        let mut w = Watch::default();
        let mut t: Nanos = 0;
        for c in r.start(0) {
            w.see(&c).map_err(TestCaseError::fail)?;
        }
        let step = |r: &mut Runner, w: &mut Watch, e: Event, t: Nanos| -> Result<(), TestCaseError> {
            for c in r.step(e, t) {
                w.see(&c).map_err(TestCaseError::fail)?;
            }
            Ok(())
        };
        for (delay_ms, act) in actions {
            let until = t + delay_ms * 1_000_000;
            while t < until {
                t += TICK;
                step(&mut r, &mut w, Event::Tick, t)?;
            }
            if let Act::Op(op) = act {
                step(&mut r, &mut w, Event::Operator(op), t)?;
            }
        }
        // Then an operator who answers every prompt and resumes every pause, to the end.
        for _ in 0..200_000 {
            if r.is_finished() {
                break;
            }
            t += TICK;
            let e = match r.phase() {
                Phase::Prompt { .. } | Phase::NotStarted => Event::Operator(OperatorAction::Continue),
                Phase::Paused { .. } => Event::Operator(OperatorAction::Resume),
                _ => Event::Tick,
            };
            step(&mut r, &mut w, e, t)?;
        }
        prop_assert!(r.is_finished(), "the protocol ends");
        prop_assert!(w.recording.is_none(), "no recording is left open");
    }
}

fn engine(text: &str, data: &std::path::Path) -> (Engine, Arc<VirtualClock>) {
    let lib = Library::load(None).unwrap();
    let clock = Arc::new(VirtualClock::starting_at(1_797_000_000_000_000_000));
    let shared: SharedClock = clock.clone();
    let mut cfg = EngineConfig::from_library(&lib, "abbreviated", "S1", "sim", data, shared).unwrap();
    cfg.protocol = Protocol::parse("p.toml", text).unwrap();
    let e = Engine::start(cfg).unwrap();
    (e, clock)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases(24)))]

    #[test]
    fn a_session_never_moves_after_a_stop_never_on_relax_and_keeps_every_completed_recording(
        text in a_protocol(),
        actions in proptest::collection::vec(an_action(), 0..10),
    ) {
        let data = tempfile::tempdir().unwrap();
        let (mut e, clock) = engine(&text, data.path());
        let tick = |e: &mut Engine| {
            clock.advance(TICK);
            e.tick().unwrap();
        };
        // While the stop is latched, the tendon may not move at all.
        let mut stopped_at: Option<f32> = None;
        let mut check = |e: &Engine| -> Result<(), TestCaseError> {
            let s = e.snapshot();
            match (s.emergency_stop, stopped_at) {
                (true, None) => stopped_at = Some(s.orthosis.motor_position),
                (true, Some(p)) => prop_assert_eq!(s.orthosis.motor_position, p, "moved during the stop"),
                (false, _) => stopped_at = None,
            }
            Ok(())
        };
        for (delay_ms, act) in actions {
            let until = clock.now() + delay_ms * 1_000_000;
            while clock.now() < until && !e.is_finished() {
                tick(&mut e);
                check(&e)?;
            }
            match act {
                Act::Op(op) => e.handle(EngineAction::Protocol(op)).unwrap(),
                Act::Stop => e.handle(EngineAction::EmergencyStop).unwrap(),
                Act::Release => e.handle(EngineAction::ReleaseEmergencyStop).unwrap(),
            }
            check(&e)?;
        }
        for _ in 0..100_000 {
            if e.is_finished() {
                break;
            }
            match e.phase() {
                Phase::Prompt { .. } | Phase::NotStarted => e.handle(EngineAction::Protocol(OperatorAction::Continue)).unwrap(),
                Phase::Paused { .. } => {
                    e.handle(EngineAction::ReleaseEmergencyStop).unwrap();
                    e.handle(EngineAction::Protocol(OperatorAction::Resume)).unwrap();
                }
                _ => {}
            }
            tick(&mut e);
            check(&e)?;
        }
        let dir = e.session_dir().to_path_buf();
        let meta = e.finish().unwrap();
        let events: Vec<serde_json::Value> = std::fs::read_to_string(dir.join("events.jsonl"))
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        // Motor commands come only inside open and close cues, never between a stop and its release.
        let (mut cue, mut latched) = (None::<String>, false);
        for ev in &events {
            match ev["event"].as_str().unwrap() {
                "cue" => cue = ev["intent"].as_str().map(str::to_owned),
                "recording-ended" => cue = None,
                "emergency-stop" => latched = true,
                "emergency-stop-released" => latched = false,
                "motor" => {
                    prop_assert!(!latched, "a motor command during the stop: {}", ev);
                    prop_assert!(matches!(cue.as_deref(), Some("open" | "close")), "a motor command in a {:?} cue: {}", cue, ev);
                    prop_assert_eq!(Some(ev["command"].as_str().unwrap()), cue.as_deref(), "the command follows its cue");
                }
                _ => {}
            }
        }
        // Every recording that ended completed is in session.json and on disk, row for row.
        let ended: Vec<&serde_json::Value> = events.iter().filter(|v| v["event"] == "recording-ended" && v["outcome"] == "completed").collect();
        let listed: Vec<_> = meta.recordings.iter().filter(|r| r.outcome == orthotact::session::EntryOutcome::Completed).collect();
        prop_assert_eq!(ended.len(), listed.len());
        for r in listed {
            let rows = std::fs::read_to_string(dir.join(&r.file)).unwrap().lines().count() as u64 - 1;
            prop_assert_eq!(rows, r.samples, "{}", r.file);
            prop_assert!(r.samples > 0);
        }
    }
}

/// A script step as `headless` reads it: one stop-related action and a trigger of any kind.
fn a_step() -> impl Strategy<Value = String> {
    let action = proptest::sample::select(vec![
        "emergency-stop",
        "release-emergency-stop",
        "pause",
        "resume",
        "continue",
        "skip",
        "redo",
        "emergency-stop",
    ]);
    let trigger = prop_oneof![
        (0u32..200).prop_map(|at| format!("at = {at}.0")),
        (1usize..=3).prop_map(|s| format!("stage = {s}")),
        (1usize..=4, 0u32..100).prop_map(|(r, at)| format!("recording = {r}\nat = {at}.0")),
        (1usize..=4, 1usize..=6).prop_map(|(r, c)| format!("recording = {r}\ncue = {c}")),
    ];
    (action, trigger).prop_map(|(a, t)| format!("[[step]]\n{t}\naction = \"{a}\"\n"))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases(16)))]

    /// Whatever the script does with the stop, pause and resume, a headless run ends (completed,
    /// or aborted when nobody is left to answer) within the protocol's planned time plus the
    /// script's latest time trigger and a margin, and leaves the hand at rest or where a latched
    /// stop caught it.
    #[test]
    fn a_headless_run_always_ends_within_a_bound_of_virtual_time(
        text in a_protocol(),
        builtin in proptest::sample::select(vec!["", "abbreviated"]),
        auto_continue in proptest::bool::weighted(0.7),
        steps in proptest::collection::vec(a_step(), 0..5),
    ) {
        let mut lib = Library::load(None).unwrap();
        common::with_protocol(&mut lib, "p", &text);
        let name = if builtin.is_empty() { "p" } else { builtin };
        let planned = lib.protocol(name).unwrap().value.planned_seconds();
        let script_text = format!("auto_continue = {auto_continue}\n{}", steps.concat());
        let script: orthotact::headless::Script = toml::from_str(&script_text).unwrap();
        let latest_at = script.steps.iter().filter_map(|s| s.at).fold(0.0, f64::max);
        let redos = script.steps.iter().filter(|s| s.action == orthotact::headless::ScriptAction::Redo).count() as f64;
        let data = tempfile::tempdir().unwrap();
        let report = orthotact::headless::run(
            &lib,
            orthotact::headless::HeadlessOptions {
                protocol: name.into(),
                subject: "S1".into(),
                script: Some(script),
                data_dir: data.path().to_path_buf(),
                operator: "op".into(),
                tsne_per_intent: 0,
                ..Default::default()
            },
        )
        .unwrap();
        prop_assert!(matches!(report.status.as_str(), "completed" | "aborted"), "{}", report.status);
        // Each redo may take one recording again: at most the whole protocol's time.
        let bound = (planned + 60.0) * (1.0 + redos) + latest_at;
        prop_assert!(report.session_seconds <= bound, "{:.0} s of session, bound {:.0} s\n{}", report.session_seconds, bound, script_text);
        prop_assert!(
            report.orthosis_at_end == "orthosis at rest (released)" || report.orthosis_at_end.contains("emergency stop is latched"),
            "{}", report.orthosis_at_end
        );
    }
}
