//! The engine on the virtual clock: emergency stop, relax never moves the motor, motor commands
//! follow cues only in motor-on conditions.

mod common;
use common::with_protocol;

use orthotact::clock::{NANOS_PER_SEC, SharedClock, VirtualClock, secs};
use orthotact::config::Library;
use orthotact::device::orthosis::TendonState;
use orthotact::engine::{Engine, EngineAction, EngineConfig};
use orthotact::protocol::{OperatorAction, Phase};
use orthotact::vocab::MotorCommand;
use std::sync::Arc;

const TICK: u64 = NANOS_PER_SEC / 100;

fn engine(protocol: &str, data: &std::path::Path) -> (Engine, Arc<VirtualClock>) {
    let lib = Library::load(None).unwrap();
    let clock = Arc::new(VirtualClock::starting_at(1_797_000_000_000_000_000));
    let shared: SharedClock = clock.clone();
    let e = Engine::start(EngineConfig::from_library(&lib, protocol, "S1", "sim", data, shared).unwrap()).unwrap();
    let mut e = e;
    // The protocol starts with the armband's first sample.
    clock.advance(TICK);
    e.tick().unwrap();
    (e, clock)
}

fn run_until(e: &mut Engine, clock: &VirtualClock, t: u64) {
    while clock.now_ns() < t {
        clock.advance(TICK);
        e.tick().unwrap();
    }
}

/// Every line of a session's `events.jsonl`.
fn events_of(session: &std::path::Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(session.join("events.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// `protocol` run headless for `subject` with `script`, into `data`, without the slow report.
fn headless(
    lib: &Library,
    protocol: &str,
    subject: &str,
    seed: u64,
    script: Option<orthotact::headless::Script>,
    data: &std::path::Path,
) -> orthotact::headless::Report {
    orthotact::headless::run(
        lib,
        orthotact::headless::HeadlessOptions {
            protocol: protocol.into(),
            subject: subject.into(),
            seed,
            script,
            data_dir: data.to_path_buf(),
            operator: "op".into(),
            tsne_per_intent: 0,
            ..Default::default()
        },
    )
    .unwrap()
}

trait Now {
    fn now_ns(&self) -> u64;
}
impl Now for VirtualClock {
    fn now_ns(&self) -> u64 {
        orthotact::clock::Clock::now(self)
    }
}

/// Skips the two motor-off recordings and starts `arm-on-table/motor-on` recording 1.
fn skip_to_motor_on(e: &mut Engine) {
    e.handle(EngineAction::Protocol(OperatorAction::Continue)).unwrap();
    for _ in 0..5 {
        if let Phase::Prompt { question } = e.phase()
            && question.contains("arm-on-table/motor-on")
        {
            e.handle(EngineAction::Protocol(OperatorAction::Continue)).unwrap();
            assert!(e.snapshot().runner.recording.is_some_and(|r| r.condition.motor_on()));
            return;
        }
        e.handle(EngineAction::Protocol(OperatorAction::Skip)).unwrap();
    }
    panic!("never reached the motor-on condition: {:?}", e.phase());
}

#[test]
fn emergency_stop_cuts_the_motor_at_once_and_nothing_moves_it_afterwards() {
    let data = tempfile::tempdir().unwrap();
    let (mut e, clock) = engine("four-conditions", data.path());
    skip_to_motor_on(&mut e);
    let t0 = clock.now_ns();
    run_until(&mut e, &clock, t0 + secs(6.5)); // open cue at +5 s, motor commanded at +6 s
    assert_eq!(e.snapshot().last_motor.map(|m| m.0), Some(MotorCommand::Open));
    assert_eq!(e.tendon(), TendonState::Opening);

    e.handle(EngineAction::EmergencyStop).unwrap();
    // Within the same control tick: the motor is cut, the protocol paused, an alarm raised.
    let snap = e.snapshot();
    assert_eq!(snap.orthosis.tendon, TendonState::Stopped);
    assert!(!snap.orthosis.motor_enabled && snap.emergency_stop);
    assert!(matches!(snap.runner.phase, Phase::Paused { .. }));
    assert!(snap.alarms[0].contains("EMERGENCY STOP"));
    let position = snap.orthosis.motor_position;

    // While the stop is engaged the protocol cannot go on: resume is refused, nothing moves.
    e.handle(EngineAction::Protocol(OperatorAction::Resume)).unwrap();
    run_until(&mut e, &clock, clock.now_ns() + secs(30.0));
    let snap = e.snapshot();
    assert!(matches!(snap.runner.phase, Phase::Paused { .. }), "still paused");
    assert!(snap.message.as_deref().is_some_and(|m| m.contains("release it")), "{:?}", snap.message);
    assert_eq!(snap.orthosis.tendon, TendonState::Stopped);
    assert_eq!(snap.orthosis.motor_position, position, "the tendon did not move");
    // Released, the recording is taken again from its first cue and the motor obeys the cues;
    // the stop's alarm stays as history, saying it was released.
    e.handle(EngineAction::ReleaseEmergencyStop).unwrap();
    let alarm = e.snapshot().alarms[0].clone();
    assert!(alarm.starts_with("emergency stop at ") && alarm.contains(", released at "), "{alarm}");
    e.handle(EngineAction::Protocol(OperatorAction::Resume)).unwrap();
    let t1 = clock.now_ns();
    // 3 s to get ready, then the open cue at +5 s of the recording and the motor at +6 s.
    run_until(&mut e, &clock, t1 + secs(2.5));
    assert!(matches!(e.snapshot().runner.phase, Phase::GetReady { .. }), "getting ready first");
    assert_eq!(e.snapshot().last_motor.map(|m| m.0), Some(MotorCommand::Stop), "nothing moves meanwhile");
    run_until(&mut e, &clock, t1 + secs(3.0 + 7.0));
    let snap = e.snapshot();
    assert!(snap.orthosis.motor_enabled);
    assert!(matches!(snap.runner.phase, Phase::Recording { .. }));
    assert_eq!(snap.last_motor.map(|m| m.0), Some(MotorCommand::Open));
    let dir = e.session_dir().to_path_buf();
    e.finish().unwrap();
    let events = std::fs::read_to_string(dir.join("events.jsonl")).unwrap();
    assert!(events.contains("\"event\":\"emergency-stop\""));
    assert!(events.contains("\"outcome\":\"discarded\""), "the interrupted attempt is kept as discarded");
}

#[test]
fn relax_cues_never_move_the_orthosis() {
    let data = tempfile::tempdir().unwrap();
    let (mut e, clock) = engine("four-conditions", data.path());
    skip_to_motor_on(&mut e);
    let t0 = clock.now_ns();
    // First relax cue (0–5 s): the tendon rests released.
    run_until(&mut e, &clock, t0 + secs(4.9));
    assert_eq!((e.tendon(), e.snapshot().orthosis.motor_position), (TendonState::Released, 0.0));
    // Open (5–10 s) moves it; the relax that follows (10–15 s) leaves it where it is.
    run_until(&mut e, &clock, t0 + secs(10.0));
    let opened = e.snapshot().orthosis.motor_position;
    assert!(opened > 0.9, "opened to {opened}");
    run_until(&mut e, &clock, t0 + secs(14.9));
    let snap = e.snapshot();
    assert_eq!(snap.last_motor.map(|m| m.0), Some(MotorCommand::Open), "no command during relax");
    assert_eq!(snap.orthosis.motor_position, opened.max(snap.orthosis.motor_position));
    assert!(matches!(snap.orthosis.tendon, TendonState::Open | TendonState::Opening));
    e.finish().unwrap();
}

#[test]
fn a_ninety_minute_protocol_runs_in_virtual_time() {
    use orthotact::config::Definition;
    // 4 conditions × 20 recordings × 65 s + rests ≈ 93 minutes of session time.
    let text = r#"
description = "long"
[[stages]]
type = "collect"
conditions = ["arm-on-table/motor-off", "arm-on-table/motor-on", "arm-off-table/motor-off", "arm-off-table/motor-on"]
recordings_per_condition = 20
"#;
    let protocol = orthotact::protocol::Protocol::parse("long.toml", text).unwrap();
    assert!(protocol.planned_seconds() >= 90.0 * 60.0);
    let mut lib = Library::load(None).unwrap();
    with_protocol(&mut lib, "long", text);
    let data = tempfile::tempdir().unwrap();
    let report = headless(&lib, "long", "S4", 2, None, data.path());
    let session_s = report.session_seconds;
    assert_eq!(report.recordings.len(), 80);
    assert!(report.recordings.iter().all(|r| r.samples == 6500
        && (r.samples_per_label.relax, r.samples_per_label.open, r.samples_per_label.close) == (3500, 1500, 1500)));
    assert!(session_s >= 90.0 * 60.0, "{session_s} s of session time");
}

/// Under classifier control the stop still wins: after an emergency stop in practice no decision
/// reaches the motor, and relax decisions never move it.
#[test]
fn the_emergency_stop_ends_classifier_control_and_relax_never_moves_the_motor() {
    let script: orthotact::headless::Script = toml::from_str(
        r#"
[[step]]
stage = 4
at = 100.0
action = "emergency-stop"
"#,
    )
    .unwrap();
    let data = tempfile::tempdir().unwrap();
    let report = headless(&Library::load(None).unwrap(), "quick-practice", "S4", 3, Some(script), data.path());
    let events = events_of(&report.session);
    let stop = events.iter().position(|e| e["event"] == "emergency-stop").expect("the stop is logged");
    let decisions: Vec<&serde_json::Value> = events.iter().filter(|e| e["event"] == "decision").collect();
    assert!(decisions.iter().any(|d| d["motor"] == "sent"), "the classifier drove the orthosis before the stop");
    assert!(decisions.iter().filter(|d| d["intent"] == "relax").all(|d| d["motor"] == "no-change"));
    assert!(
        !events[stop..].iter().any(|e| e["event"] == "decision" || e["event"] == "motor"),
        "nothing moves the motor after the stop"
    );
    assert!(events[stop..].iter().any(|e| e["event"] == "live-summary"), "the live classifier is stopped");
}

const DRILLS: &str = r#"
description = "two motor-on recordings of 2 s cues"
[[stages]]
type = "collect"
conditions = ["arm-on-table/motor-on"]
recordings_per_condition = 2
rounds = 2
cue_seconds = 2.0
motor_delay_seconds = 0.5
prompt = "never"
rest_seconds = 1.0
"#;

/// Runs the drills protocol headless on `devices` with `script` (TOML); the report.
fn drills(lib: &mut Library, devices: &str, script: &str, data: &std::path::Path) -> orthotact::headless::Report {
    with_protocol(lib, "drills", DRILLS);
    orthotact::headless::run(
        lib,
        orthotact::headless::HeadlessOptions {
            protocol: "drills".into(),
            subject: "S1".into(),
            devices: devices.into(),
            script: Some(toml::from_str(script).unwrap()),
            data_dir: data.to_path_buf(),
            tsne_per_intent: 0,
            ..Default::default()
        },
    )
    .unwrap()
}

/// The fault drills used to be a silent no-op without the simulated dongle: with the simulated
/// armband and orthosis each now drops its link, raises its alarm and holds the motor.
#[test]
fn the_fault_drills_work_on_the_simulated_devices() {
    let script = "[[step]]\nrecording = 1\ncue = 3\naction = \"simulate-armband-link-lost\"\n\
                  [[step]]\nrecording = 2\ncue = 2\naction = \"simulate-orthosis-unplug\"\n";
    let data = tempfile::tempdir().unwrap();
    let report = drills(&mut Library::load(None).unwrap(), "sim", script, data.path());
    assert!(report.unfired_steps.is_empty(), "{:?}", report.unfired_steps);
    assert_eq!(report.status, "completed");
    assert_eq!(report.recordings.len(), 2);
    let has = |text: &str| report.faults.iter().any(|f| f.contains(text));
    assert!(has("armband stream silent: motor held"), "{:?}", report.faults);
    assert!(has("orthosis error: motor held"), "{:?}", report.faults);
    let events = std::fs::read_to_string(report.session.join("events.jsonl")).unwrap();
    assert_eq!(events.matches("\"event\":\"drill\"").count(), 2, "both drills ran");
    // The first recording lost 3 s of samples, in one gap of its timestamps.
    let csv = std::fs::read_to_string(report.session.join(&report.recordings[0].file)).unwrap();
    let stamps: Vec<u64> = csv.lines().skip(1).map(|l| l.split(',').nth(14).unwrap().parse().unwrap()).collect();
    let gap = stamps.windows(2).map(|w| w[1] - w[0]).max().unwrap();
    assert!((2_900_000_000..3_100_000_000).contains(&gap), "a 3 s gap: {gap} ns");
}

#[test]
fn a_drill_on_devices_that_cannot_do_it_is_a_reported_fault_not_a_silent_no_op() {
    let config = tempfile::tempdir().unwrap();
    let devices = config.path().join("profiles/devices");
    std::fs::create_dir_all(&devices).unwrap();
    let recording = config.path().join("rest.csv");
    let mut text = String::from("gt,time_elapsed,emg0,emg1,emg2,emg3,emg4,emg5,emg6,emg7\n");
    for i in 0..3000 {
        text += &format!("{},{:.2},40,41,42,43,44,45,46,47\n", (i / 500) % 3, i as f64 / 100.0);
    }
    std::fs::write(&recording, text).unwrap();
    std::fs::write(
        devices.join("replayed.toml"),
        format!(
            "description = \"a replay\"\n[armband]\nkind = \"replay\"\nfile = {:?}\n[orthosis]\nkind = \"sim\"\n",
            recording
        ),
    )
    .unwrap();
    let mut lib = Library::load(Some(config.path())).unwrap();
    let data = tempfile::tempdir().unwrap();
    let script = "[[step]]\nat = 1.0\naction = \"simulate-armband-link-lost\"\n";
    let report = drills(&mut lib, "replayed", script, data.path());
    assert!(
        report
            .faults
            .iter()
            .any(|f| f.contains("drill armband-link-lost refused: fault drills need simulated devices")),
        "{:?}",
        report.faults
    );
    let events = std::fs::read_to_string(report.session.join("events.jsonl")).unwrap();
    assert!(events.contains("\"event\":\"drill-refused\""));
}

/// Every protocol, aborted once the hand is open (or when it would wait for training, or after
/// 15 min): the session's last motor command releases the tendon, and the hand ends at rest.
#[test]
fn every_protocol_leaves_the_hand_at_rest_when_aborted() {
    let lib = Library::load(None).unwrap();
    let mut opened_any = 0;
    for entry in &lib.protocols {
        let data = tempfile::tempdir().unwrap();
        let (mut e, clock) = engine(&entry.name, data.path());
        while clock.now_ns() < secs(900.0) && e.orthosis().motor_position < 0.3 {
            match e.phase() {
                Phase::Prompt { .. } => e.handle(EngineAction::Protocol(OperatorAction::Continue)).unwrap(),
                Phase::Job { .. } | Phase::Review { .. } | Phase::Finished { .. } => break,
                _ => {}
            }
            clock.advance(TICK);
            e.tick().unwrap();
        }
        let opened = e.orthosis().motor_position >= 0.3;
        opened_any += usize::from(opened);
        e.handle(EngineAction::Protocol(OperatorAction::Abort)).unwrap();
        let dir = e.session_dir().to_path_buf();
        let (meta, mut rig) = e.finish_keeping_devices();
        meta.unwrap();
        let end = orthotact::engine::drive::settle(&mut rig, clock.as_ref());
        assert_eq!(end, "orthosis at rest (released)", "{}", entry.name);
        assert_eq!(rig.orthosis.status().unwrap().motor_position, 0.0, "{}", entry.name);
        if opened {
            assert_eq!(rig.orthosis.last_command().map(|c| c.0), Some(MotorCommand::Close), "{}", entry.name);
        }
        let events = events_of(&dir);
        let rest = events.iter().position(|e| e["event"] == "orthosis-to-rest").expect("the rest is logged");
        let want = if opened { "sent" } else { "no-change" };
        assert!(events[rest]["motor"] == want || events[rest]["motor"] == "sent", "{}: {}", entry.name, events[rest]);
        assert!(
            !events[rest..].iter().any(|e| e["event"] == "motor" || e["event"] == "decision"),
            "{}: nothing moves the motor after the rest",
            entry.name
        );
        assert_eq!(events.last().unwrap()["event"], "session-finished", "{}", entry.name);
    }
    assert!(opened_any >= 4, "most protocols open the hand before their first training: {opened_any}");
}

/// The protocols that need no training, run to their end: the hand ends at rest there too, and
/// the report says so.
#[test]
fn protocols_run_to_their_end_leave_the_hand_at_rest() {
    let lib = Library::load(None).unwrap();
    for name in ["four-conditions", "abbreviated"] {
        let data = tempfile::tempdir().unwrap();
        let report = headless(&lib, name, "S4", 2, None, data.path());
        assert_eq!(report.status, "completed");
        assert_eq!(report.orthosis_at_end, "orthosis at rest (released)", "{name}");
        let log = std::fs::read_to_string(report.session.join("events.jsonl")).unwrap();
        let last_motor = log.lines().rev().find(|l| l.contains("\"event\":\"motor\"")).unwrap();
        let rest = log.lines().position(|l| l.contains("orthosis-to-rest")).unwrap();
        let last_motor_at = log.lines().position(|l| l == last_motor).unwrap();
        assert!(last_motor_at < rest, "{name}: the rest comes after every cue's command");
        assert!(log.lines().nth(rest).unwrap().contains("\"motor\":\"sent\""), "{name}: the hand was open at the end");
    }
}

/// A session that ends with the stop latched leaves the hand where the stop caught it, and says so.
#[test]
fn a_session_ended_under_the_emergency_stop_does_not_move_the_hand() {
    let data = tempfile::tempdir().unwrap();
    let (mut e, clock) = engine("four-conditions", data.path());
    skip_to_motor_on(&mut e);
    run_until(&mut e, &clock, clock.now_ns() + secs(7.0));
    e.handle(EngineAction::EmergencyStop).unwrap();
    let position = e.orthosis().motor_position;
    assert!(position > 0.0);
    e.handle(EngineAction::Protocol(OperatorAction::Abort)).unwrap();
    let dir = e.session_dir().to_path_buf();
    let (meta, mut rig) = e.finish_keeping_devices();
    meta.unwrap();
    let end = orthotact::engine::drive::settle(&mut rig, clock.as_ref());
    assert!(end.contains("not moved") && end.contains("emergency stop is latched"), "{end}");
    assert_eq!(rig.orthosis.status().unwrap().motor_position, position);
    assert_eq!(rig.orthosis.last_command().map(|c| c.0), Some(MotorCommand::Stop));
    let events = std::fs::read_to_string(dir.join("events.jsonl")).unwrap();
    let rest = events.lines().find(|l| l.contains("orthosis-to-rest")).unwrap();
    assert!(rest.contains("\"motor\":\"blocked\"") && rest.contains("emergency-stop"), "{rest}");
}

/// The device check's band round is stored with the session, and is the subject's reference at
/// their next check.
#[test]
fn the_band_check_is_stored_with_the_session_and_becomes_the_next_reference() {
    use orthotact::signal::shift::{BandCheck, Patterns};
    let data = tempfile::tempdir().unwrap();
    let lib = Library::load(None).unwrap();
    let store = orthotact::session::SessionStore::open(data.path()).unwrap();
    assert!(store.band_reference("S1").is_none(), "no session yet");
    let patterns = Patterns { means: [Some([10.0; 8]), Some([50.0, 60.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0]), None] };
    let band = BandCheck::of(patterns.clone(), None);
    let clock: SharedClock = Arc::new(VirtualClock::starting_at(1_797_000_000_000_000_000));
    let mut cfg = EngineConfig::from_library(&lib, "four-conditions", "S1", "sim", data.path(), clock).unwrap();
    cfg.band = Some(band.clone());
    let e = Engine::start(cfg).unwrap();
    let dir = e.session_dir().to_path_buf();
    let id = e.snapshot().session_id.clone();
    e.finish().unwrap();
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("session.json")).unwrap()).unwrap();
    assert!(meta["band"]["said"].as_str().unwrap().contains("this round is the reference"), "{}", meta["band"]);
    assert_eq!(store.band_reference("S1"), Some((patterns, id)));
}

/// The per-timestep sequence model in a session: trained by the train stage, it drives the live
/// bars and decisions, each decision's latency logged, and the stop still wins.
#[test]
fn a_session_trains_reactemg_and_practises_with_it() {
    let text = r#"
description = "reactemg in a session"
[[stages]]
type = "collect"
conditions = ["arm-on-table/motor-off"]
recordings_per_condition = 1
rounds = 2
cue_seconds = 2.0
prompt = "never"
[[stages]]
type = "train"
model = { kind = "reactemg", epochs = 1 }
[[stages]]
type = "practice"
seconds = 20
motor = true
"#;
    let mut lib = Library::load(None).unwrap();
    with_protocol(&mut lib, "react", text);
    let script: orthotact::headless::Script =
        toml::from_str("[[step]]\nstage = 3\nat = 30.0\naction = \"emergency-stop\"\n").unwrap();
    let data = tempfile::tempdir().unwrap();
    let report = headless(&lib, "react", "S4", 1, Some(script), data.path());
    let events = events_of(&report.session);
    let trained = events.iter().find(|e| e["event"] == "model-trained").expect("trained");
    assert!(trained["model"].as_str().unwrap().starts_with("ReactEMG"), "{trained}");
    let decisions: Vec<&serde_json::Value> = events.iter().filter(|e| e["event"] == "decision").collect();
    assert!(decisions.len() >= 10, "{} decisions", decisions.len());
    assert!(decisions.iter().all(|d| d["latency_us"].as_f64().is_some_and(|l| l > 0.0)), "latency per decision");
    let stop = events.iter().position(|e| e["event"] == "emergency-stop").expect("stopped");
    assert!(!events[stop..].iter().any(|e| e["event"] == "motor"), "nothing moves after the stop");
    // Alone in the store, S4 had nobody to pretrain on.
    assert!(trained["model"].as_str().unwrap().contains("trained from scratch on the session"), "{trained}");
    // The model file reads back as the same model.
    let file = report.session.join(trained["file"].as_str().unwrap());
    let (model, _) = orthotact::intent::model::load(&file).unwrap();
    assert_eq!(model.kind(), "reactemg");

    // The next subject's train stage pretrains on S4's recording, keeps the pretrained model
    // in the store, and adapts it with LoRA (the default) on its own.
    let report = headless(&lib, "react", "S5", 1, None, data.path());
    let events = events_of(&report.session);
    let trained = events.iter().find(|e| e["event"] == "model-trained").expect("trained");
    let said = trained["model"].as_str().unwrap();
    assert!(
        said.contains("pretrained on 1 recording(s) of other subjects") && said.contains("adapted (lora)"),
        "{said}"
    );
    let kept = std::fs::read_dir(data.path().join(".models/reactemg")).unwrap().count();
    assert_eq!(kept, 2, "the pretrained model's header and weights");
    let (model, _) = orthotact::intent::model::load(&report.session.join(trained["file"].as_str().unwrap())).unwrap();
    assert!(model.describe().contains("adapted (lora)"), "{}", model.describe());
}

/// A rehearsal at 10× is marked as one: its speed in `session.json` and on every session screen.
#[test]
fn a_rehearsal_says_so_in_its_session_and_on_screen() {
    let data = tempfile::tempdir().unwrap();
    let lib = Library::load(None).unwrap();
    let clock: SharedClock = Arc::new(orthotact::clock::WallClock::with_speed(10.0));
    let e =
        Engine::start(EngineConfig::from_library(&lib, "four-conditions", "S1", "sim", data.path(), clock).unwrap())
            .unwrap();
    assert_eq!(e.snapshot().rehearsal, Some(10.0));
    let dir = e.session_dir().to_path_buf();
    e.finish().unwrap();
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("session.json")).unwrap()).unwrap();
    assert_eq!((meta["clock"].as_str(), meta["speed"].as_f64()), (Some("wall"), Some(10.0)));

    // In real time, nothing of the kind.
    let (e, _) = engine("four-conditions", data.path());
    assert_eq!(e.snapshot().rehearsal, None);
}
