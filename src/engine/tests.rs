//! The engine's own tests: the emergency stop while background work runs, and the session
//! these tests (and `live`'s) run.

use super::*;
use crate::clock::{Clock, NANOS_PER_SEC, VirtualClock};
use crate::config::{Definition, Library};
use std::sync::{Arc, Condvar, Mutex};

/// Holds jobs at their start until the test lets them through, one permit each.
#[derive(Clone, Default)]
pub(super) struct Gate(Arc<(Mutex<usize>, Condvar)>);

impl Gate {
    pub(super) fn pass(&self) {
        let (permits, cv) = &*self.0;
        let mut n = cv.wait_while(permits.lock().unwrap(), |n| *n == 0).unwrap();
        *n -= 1;
    }

    pub(super) fn allow(&self, n: usize) {
        *self.0.0.lock().unwrap() += n;
        self.0.1.notify_all();
    }
}

pub(super) const TICK: Nanos = NANOS_PER_SEC / 100;

const PROTOCOL: &str = r#"
description = "two short recordings, training, evaluation (writes the report), practice"
[[stages]]
type = "collect"
conditions = ["arm-on-table/motor-off"]
recordings_per_condition = 2
training_recordings = [1]
rounds = 1
cue_seconds = 1.0
motor_delay_seconds = 0.3
prompt = "never"
rest_seconds = 0
[[stages]]
type = "train"
review = false
[[stages]]
type = "evaluate"
[[stages]]
type = "practice"
seconds = 5
"#;

pub(super) fn engine(data: &std::path::Path) -> (Engine, Arc<VirtualClock>, Gate) {
    engine_with(data, PROTOCOL)
}

fn engine_with(data: &std::path::Path, protocol: &str) -> (Engine, Arc<VirtualClock>, Gate) {
    let lib = Library::load(None).unwrap();
    let clock = Arc::new(VirtualClock::starting_at(1_797_000_000_000_000_000));
    let mut cfg = EngineConfig::from_library(&lib, "abbreviated", "S1", "sim", data, clock.clone()).unwrap();
    cfg.protocol = Protocol::parse("estop.toml", protocol).unwrap();
    let mut e = Engine::start(cfg).unwrap();
    let gate = Gate::default();
    e.job_gate = Some(gate.clone());
    (e, clock, gate)
}

/// Ticks until a job is pending (it is then held at the gate).
fn until_job(e: &mut Engine, clock: &VirtualClock) {
    for _ in 0..100_000 {
        if e.job_pending() {
            return;
        }
        clock.advance(TICK);
        e.tick().unwrap();
    }
    panic!("no job started: {:?}", e.phase());
}

/// Presses the emergency stop and checks that it reached the orthosis within one engine tick,
/// while the job is still running.
fn stop_reaches_the_orthosis(e: &mut Engine, clock: &VirtualClock) {
    assert!(e.snapshot().orthosis.motor_enabled, "the motor is enabled before the stop");
    let pressed = clock.now();
    e.handle(EngineAction::EmergencyStop).unwrap();
    clock.advance(TICK);
    e.tick().unwrap();
    let snap = e.snapshot();
    assert!(snap.emergency_stop);
    assert_eq!(snap.orthosis.tendon, TendonState::Stopped);
    assert!(!snap.orthosis.motor_enabled, "the motor is cut");
    assert!(snap.orthosis.last_report <= pressed + TICK, "within one tick of the key");
    assert!(e.job_pending(), "the job is still running");
}

#[test]
fn the_emergency_stop_reaches_the_orthosis_while_training_and_a_report_run() {
    let data = tempfile::tempdir().unwrap();
    let (mut e, clock, gate) = engine(data.path());
    clock.advance(TICK);
    e.tick().unwrap();
    until_job(&mut e, &clock);
    assert_eq!(e.phase(), &Phase::Job { kind: crate::protocol::JobKind::Train });
    stop_reaches_the_orthosis(&mut e, &clock);
    e.handle(EngineAction::ReleaseEmergencyStop).unwrap();

    // The training ends; the evaluation job (which writes the report) starts and is held.
    gate.allow(1);
    e.wait_for_job();
    clock.advance(TICK);
    e.tick().unwrap();
    assert_eq!(e.phase(), &Phase::Job { kind: crate::protocol::JobKind::Evaluate });
    assert!(e.session_dir().join("models/iteration-0.json").exists(), "the training job saved the model");
    stop_reaches_the_orthosis(&mut e, &clock);
    assert!(!e.session_dir().join("reports/summary.md").exists(), "the report is not written yet");
    gate.allow(1);
    e.wait_for_job();
    assert!(e.session_dir().join("reports/summary.md").exists(), "the evaluation job wrote the report");
    assert!(e.session_dir().join("reports/iteration-0.json").exists());
    // The evaluation passes in a moment: the screen after it says what it found.
    clock.advance(TICK);
    e.tick().unwrap();
    let said = e.snapshot().message.unwrap_or_default();
    assert!(said.contains("evaluated iteration 0: motor-command") && said.contains("held-out"), "{said}");
    let dir = e.session_dir().to_path_buf();
    e.finish().unwrap();
    // Every line the engine wrote reads back as a known event.
    let events = crate::session::EventLog::read(&dir).unwrap().strict(&dir).unwrap();
    assert!(events.iter().all(|e| e.event != SessionEvent::Unknown && e.t.is_some() && e.unix_ns.is_some()));
    assert_eq!(events.iter().filter(|e| matches!(e.event, SessionEvent::EmergencyStop { ok: true })).count(), 2);
}

/// A simulated armband whose samples turn NaN for a while.
struct Corrupting {
    inner: Box<dyn crate::device::armband::Armband>,
    from: Nanos,
    to: Nanos,
}

impl crate::device::armband::Armband for Corrupting {
    fn info(&self) -> crate::device::armband::ArmbandInfo {
        self.inner.info()
    }
    fn start(&mut self, now: Nanos) -> Result<(), crate::device::DeviceError> {
        self.inner.start(now)
    }
    fn poll(&mut self, now: Nanos, out: &mut Vec<EmgSample>) -> Result<(), crate::device::DeviceError> {
        let first = out.len();
        self.inner.poll(now, out)?;
        for s in &mut out[first..] {
            if (self.from..self.to).contains(&s.t) {
                s.emg[3] = f32::NAN;
            }
        }
        Ok(())
    }
    fn stop(&mut self) -> Result<(), crate::device::DeviceError> {
        self.inner.stop()
    }
}

#[test]
fn samples_that_are_not_numbers_are_dropped_counted_and_reported_once() {
    let data = tempfile::tempdir().unwrap();
    let (mut e, clock, gate) = engine(data.path());
    gate.allow(10);
    let inner = std::mem::replace(
        &mut e.rig.armband,
        Box::new(crate::device::armband::replay::ReplayArmband::new(
            crate::session::Recording::parse(&crate::session::minimal_csv([(0, 0.0, [1; 8])])).unwrap(),
            "unused",
            false,
        )),
    );
    e.rig.armband = Box::new(Corrupting { inner, from: NANOS_PER_SEC, to: 2 * NANOS_PER_SEC });
    e.rig.armband.start(0).unwrap();
    while clock.now() < 6 * NANOS_PER_SEC {
        clock.advance(TICK);
        e.tick().unwrap();
    }
    let faults: Vec<&String> = e.alarms().iter().filter(|a| a.contains("NaN or infinite")).collect();
    assert_eq!(faults.len(), 1, "one fault for the run of bad samples: {:?}", e.alarms());
    let dir = e.session_dir().to_path_buf();
    e.finish().unwrap();
    let events = crate::session::EventLog::read(&dir).unwrap().strict(&dir).unwrap();
    let dropped: Vec<&SessionEvent> =
        events.iter().map(|e| &e.event).filter(|e| matches!(e, SessionEvent::SamplesDropped { .. })).collect();
    assert_eq!(dropped, [&SessionEvent::SamplesDropped { reason: "not finite".into(), samples: 100 }]);
    let rec = crate::session::Recording::read(&dir.join("recordings/arm-on-table_motor-off_1.csv")).unwrap();
    assert_eq!(rec.bad_row_count, 0, "nothing but numbers was written");
    assert!(rec.samples.iter().all(|s| s.emg.iter().all(|v| v.is_finite())));
}

/// Steps the session on the virtual clock (answering prompts) until it waits at a training
/// review; what the screen would show then.
fn until_review(e: &mut Engine, clock: &VirtualClock) -> EngineSnapshot {
    for _ in 0..100_000 {
        if matches!(e.phase(), Phase::Review { .. }) {
            return e.snapshot();
        }
        if matches!(e.phase(), Phase::Prompt { .. }) {
            e.handle(EngineAction::Protocol(OperatorAction::Continue)).unwrap();
        }
        e.wait_for_job();
        clock.advance(TICK);
        e.tick().unwrap();
    }
    panic!("no review: {:?}", e.phase());
}

/// At a training review, `r` retrains: the message says it was a retraining and when, since the
/// review's figures may well be the same.
#[test]
fn a_retraining_at_the_review_says_so() {
    let data = tempfile::tempdir().unwrap();
    let (mut e, clock, gate) = engine_with(data.path(), &PROTOCOL.replace("review = false", "review = true"));
    gate.allow(2);
    let review = |e: &mut Engine| until_review(e, &clock).message.unwrap_or_default();
    let first = review(&mut e);
    assert!(first.starts_with("classifier trained at 00:"), "{first}");
    e.handle(EngineAction::Protocol(OperatorAction::Redo)).unwrap();
    let again = review(&mut e);
    assert!(again.starts_with("classifier retrained at 00:"), "{again}");
}

/// At a training review, one recording is taken again: the new take replaces the old one in
/// training (its file stays in the session, marked replaced, and the log says so), and the
/// review lists each recording with its signal and labels.
#[test]
fn a_recording_taken_again_at_the_review_replaces_the_old_one() {
    let data = tempfile::tempdir().unwrap();
    let (mut e, clock, gate) = engine_with(data.path(), &PROTOCOL.replace("review = false", "review = true"));
    gate.allow(2);
    let review = |e: &mut Engine| until_review(e, &clock).review.unwrap();
    let first = review(&mut e);
    let files: Vec<&str> = first.recordings.iter().map(|r| r.file.as_str()).collect();
    assert_eq!(files, ["recordings/arm-on-table_motor-off_1.csv", "recordings/arm-on-table_motor-off_2.csv"]);
    let held_out = &first.recordings[1];
    assert!(!held_out.training && (0.0..=1.0).contains(&held_out.accuracy));
    assert_eq!((held_out.envelope.len(), held_out.labels.len()), (64, 64));
    assert!(held_out.labels.contains(&1) && held_out.labels.contains(&2), "its cues: {:?}", held_out.labels);
    assert!(held_out.envelope.iter().all(|v| v.is_finite() && *v >= 0.0));
    let again = OperatorAction::RecordOneAgain { condition: held_out.condition, k: held_out.k };
    e.handle(EngineAction::Protocol(again)).unwrap();
    let second = review(&mut e);
    let meta = e.writer().meta().clone();
    let replaced: Vec<_> = meta.recordings.iter().filter(|r| r.replaced_by.is_some()).collect();
    assert_eq!(replaced.len(), 1, "{:?}", meta.recordings);
    assert_eq!(replaced[0].file, "recordings/arm-on-table_motor-off_2.csv");
    let by = replaced[0].replaced_by.clone().unwrap();
    assert!(e.session_dir().join(&replaced[0].file).exists(), "the replaced take is kept");
    // The review now lists the new take in the old one's place, the training file unchanged.
    let files: Vec<&str> = second.recordings.iter().map(|r| r.file.as_str()).collect();
    assert_eq!(files, ["recordings/arm-on-table_motor-off_1.csv", by.as_str()]);
    e.writer().sync().unwrap();
    let log = std::fs::read_to_string(e.session_dir().join("events.jsonl")).unwrap();
    let said = log.lines().find(|l| l.contains(r#""event":"recording-replaced""#)).unwrap_or_else(|| panic!("{log}"));
    assert!(said.contains(r#""replaced":["recordings/arm-on-table_motor-off_2.csv"]"#), "{said}");
    assert!(meta.saved_summary().contains("1 recording replaced by a new take"), "{}", meta.saved_summary());
}
