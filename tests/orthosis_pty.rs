//! The real serial driver against the simulated controller through a kernel pseudo-terminal.

use orthotact::clock::{SharedClock, WallClock};
use orthotact::device::orthosis::firmware::{FIRMWARE, Firmware, serve};
use orthotact::device::orthosis::serial::SerialOrthosis;
use orthotact::device::orthosis::{Orthosis, OrthosisStatus, TendonState};
use orthotact::vocab::MotorCommand;
use serialport::SerialPort;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

#[test]
fn driver_and_simulator_talk_over_a_pseudo_terminal() {
    let (mut host_end, mut device_end) = serialport::TTYPort::pair().expect("a pseudo-terminal pair");
    // Short read timeouts pace both loops instead of sleeps.
    host_end.set_timeout(Duration::from_millis(5)).unwrap();
    device_end.set_timeout(Duration::from_millis(5)).unwrap();
    let clock: SharedClock = Arc::new(WallClock::new());
    let stop = Arc::new(AtomicBool::new(false));
    let device = {
        let (clock, stop) = (clock.clone(), stop.clone());
        std::thread::spawn(move || serve(device_end, Firmware::new(0.3), clock, stop))
    };
    let mut host = SerialOrthosis::connect(host_end, "pty", clock.now()).unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    poll_until(&mut host, &clock, deadline, |h, _| h.firmware().is_some());
    assert_eq!(host.firmware(), Some(FIRMWARE));
    host.command(MotorCommand::Open, clock.now()).unwrap();
    let s = poll_until(&mut host, &clock, deadline, |_, s| s.tendon == TendonState::Open);
    assert_eq!(s.motor_position, 1.0);
    host.command(MotorCommand::Stop, clock.now()).unwrap();
    let s = poll_until(&mut host, &clock, deadline, |_, s| s.tendon == TendonState::Stopped);
    assert!(!s.motor_enabled);
    assert_eq!(host.bad_lines(), 0);
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    device.join().unwrap().unwrap();
}

type PtyOrthosis = SerialOrthosis<serialport::TTYPort>;

/// Polls (each poll waits up to the port's read timeout) until `done` holds.
fn poll_until(
    host: &mut PtyOrthosis,
    clock: &SharedClock,
    deadline: Instant,
    done: impl Fn(&PtyOrthosis, &OrthosisStatus) -> bool,
) -> OrthosisStatus {
    loop {
        let s = host.poll(clock.now()).unwrap();
        if done(host, &s) {
            return s;
        }
        assert!(Instant::now() < deadline, "timed out; last status {s:?}");
    }
}

/// The unplug drill through the engine, on the virtual clock: the real serial driver and the
/// simulated controller behind a pseudo-terminal whose cable is pulled for 2 s.
mod unplug {
    use orthotact::clock::{Clock, NANOS_PER_SEC, SharedClock, VirtualClock, secs};
    use orthotact::config::profile::DeviceProfile;
    use orthotact::config::{Definition, Library};
    use orthotact::device::orthosis::TendonState;
    use orthotact::engine::{Engine, EngineAction, EngineConfig};
    use orthotact::protocol::Protocol;
    use std::sync::Arc;

    const TICK: u64 = NANOS_PER_SEC / 100;

    const PROTOCOL: &str = r#"
description = "motor on: relax, open, relax, close, relax of 2 s; the orthosis moves 0.5 s after a cue"
[[stages]]
type = "collect"
conditions = ["arm-on-table/motor-on"]
rounds = 1
cue_seconds = 2.0
motor_delay_seconds = 0.5
prompt = "never"
"#;

    const DEVICES: &str = r#"
description = "simulated armband, real serial driver against the simulated controller"
[armband]
kind = "sim"
[orthosis]
kind = "sim-serial"
"#;

    #[test]
    fn unplug_holds_replug_says_hello_and_nothing_moves_until_a_new_command() {
        let data = tempfile::tempdir().unwrap();
        let lib = Library::load(None).unwrap();
        let clock = Arc::new(VirtualClock::starting_at(1_797_000_000_000_000_000));
        let shared: SharedClock = clock.clone();
        let mut cfg = EngineConfig::from_library(&lib, "abbreviated", "S1", "sim", data.path(), shared).unwrap();
        cfg.protocol = Protocol::parse("unplug.toml", PROTOCOL).unwrap();
        (cfg.devices_name, cfg.devices) = ("sim-serial".into(), DeviceProfile::parse("devices.toml", DEVICES).unwrap());
        let mut e = Engine::start(cfg).unwrap();
        let run_to = |e: &mut Engine, t: f64| {
            while clock.now() < secs(t) {
                clock.advance(TICK);
                e.tick().unwrap();
            }
        };
        // The first sample starts the protocol (at 10 ms): open is cued at 2.01 s, the motor
        // commanded at 2.51 s.
        run_to(&mut e, 2.8);
        assert_eq!(e.tendon(), TendonState::Opening);
        e.handle(EngineAction::SimulateOrthosisUnplug).unwrap();
        run_to(&mut e, 3.5);
        assert!(
            e.alarms().iter().any(|a| a.contains("orthosis error: motor held")),
            "the lost link is an alarm: {:?}",
            e.alarms()
        );
        // Replugged at 4.8 s; the driver tries its reopen once a second.
        run_to(&mut e, 6.3);
        let snap = e.snapshot();
        assert_eq!(snap.orthosis.tendon, TendonState::Holding, "the controller held the motor without its host");
        let held_at = snap.orthosis.motor_position;
        assert!((0.2..0.8).contains(&held_at), "held part way: {held_at}");
        assert!(e.alarms().iter().any(|a| a.contains("orthosis error: motor held — cleared")), "{:?}", e.alarms());
        // The close cue (6.01 s) commands the motor at 6.51 s: the first move since the unplug.
        run_to(&mut e, 6.8);
        assert_eq!(e.tendon(), TendonState::Releasing, "a new command moves it again");
        let dir = e.session_dir().to_path_buf();
        e.finish().unwrap();

        let events: Vec<serde_json::Value> = std::fs::read_to_string(dir.join("events.jsonl"))
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        let at =
            |pred: &dyn Fn(&serde_json::Value) -> bool| events.iter().find(|v| pred(v)).and_then(|v| v["t"].as_f64());
        let drill = at(&|v| v["event"] == "drill" && v["fault"] == "orthosis-unplugged").expect("the drill is logged");
        let report = |text: &'static str| {
            move |v: &serde_json::Value| {
                v["event"] == "orthosis-report" && v["report"].as_str().is_some_and(|r| r.contains(text))
            }
        };
        let reconnected = at(&report("reconnected, HELLO sent")).expect("reconnected with a HELLO");
        let hello = at(&report("HELLO: orthotact-sim-1.0, protocol 1")).expect("the controller answered HELLO");
        assert!(drill < reconnected && reconnected <= hello, "{drill} {reconnected} {hello}");
        assert!(reconnected >= drill + 2.0, "the cable was out for 2 s");
        let motors: Vec<(f64, String)> = events
            .iter()
            .filter(|v| v["event"] == "motor")
            .map(|v| (v["t"].as_f64().unwrap(), v["command"].as_str().unwrap().to_owned()))
            .collect();
        let after: Vec<&(f64, String)> = motors.iter().filter(|(t, _)| *t > drill).collect();
        assert_eq!(after.first().map(|m| m.1.as_str()), Some("close"), "{motors:?}");
        assert!(after[0].0 > hello, "the first move after the drill comes after the HELLO");
    }
}
