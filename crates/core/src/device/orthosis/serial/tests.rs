use super::*;
use crate::device::orthosis::firmware::{FIRMWARE, Firmware};
use crate::device::orthosis::safety::{AlarmChange, SafetyConfig, SafetyGuard};
use crate::vocab::Hazard;

const MS: Nanos = 1_000_000;

use crate::device::loopback::{self, Port};
use std::sync::{Arc, Mutex};

struct Bench {
    firmware: Firmware,
    /// The device's end of the line.
    line: Port,
    /// The device stops reading and writing (cable cut on its side, firmware hung).
    device_silent: bool,
}

impl Bench {
    fn new() -> (Bench, Port) {
        let (host, line) = loopback::pair();
        (Bench { firmware: Firmware::new(1.0), line, device_silent: false }, host)
    }

    /// Runs the device side up to `now`.
    fn device(&mut self, now: Nanos) {
        if self.device_silent {
            return;
        }
        let incoming = self.line.drain();
        let mut out = self.firmware.receive(&incoming, now);
        out.extend(self.firmware.tick(now));
        let _ = self.line.write_all(&out); // with the cable out, the device's bytes are lost
    }

    /// Bytes towards the host that the firmware did not send (noise, damaged lines).
    fn inject(&mut self, bytes: &[u8]) {
        self.line.write_all(bytes).unwrap();
    }
}

/// Steps device and host every 10 ms over `[from, to)`.
fn run(bench: &mut Bench, host: &mut dyn Orthosis, from: Nanos, to: Nanos) -> OrthosisStatus {
    let mut last = None;
    let mut t = from;
    while t < to {
        bench.device(t);
        last = Some(host.poll(t).unwrap());
        t += 10 * MS;
    }
    last.unwrap()
}

#[test]
fn hello_then_open_moves_the_simulated_tendon_through_the_wire() {
    let (mut bench, port) = Bench::new();
    let mut host = SerialOrthosis::connect(port, "pipe", 0).unwrap();
    run(&mut bench, &mut host, 0, 100 * MS);
    assert_eq!(host.firmware(), Some(FIRMWARE));
    host.command(MotorCommand::Open, 100 * MS).unwrap();
    let s = run(&mut bench, &mut host, 100 * MS, 600 * MS);
    assert_eq!(s.tendon, TendonState::Opening);
    assert!((s.motor_position - 0.45).abs() < 0.06, "half-way after 0.5 s of a 1 s travel: {}", s.motor_position);
    let s = run(&mut bench, &mut host, 600 * MS, 1300 * MS);
    assert_eq!((s.tendon, s.motor_position), (TendonState::Open, 1.0));
    assert!(s.last_report >= 1240 * MS, "status lines keep arriving");
    host.set_feedback(0.8, 0.1, 1300 * MS).unwrap();
    run(&mut bench, &mut host, 1300 * MS, 1400 * MS);
    assert_eq!(bench.firmware.leds, (80, 10));
    assert_eq!((host.bad_lines(), bench.firmware.bad_lines()), (0, 0));
}

#[test]
fn the_host_heartbeat_keeps_the_device_watchdog_quiet() {
    let (mut bench, port) = Bench::new();
    let mut host = SerialOrthosis::connect(port, "pipe", 0).unwrap();
    run(&mut bench, &mut host, 0, 100 * MS);
    host.command(MotorCommand::Open, 100 * MS).unwrap();
    run(&mut bench, &mut host, 100 * MS, 5000 * MS); // no command for 5 s, only heartbeats
    assert!(host.take_reports().is_empty());
    assert_eq!(bench.firmware.tendon(5000 * MS), TendonState::Open);
}

#[test]
fn the_device_holds_the_motor_when_the_host_goes_quiet() {
    let (mut bench, port) = Bench::new();
    let mut host = SerialOrthosis::connect(port, "pipe", 0).unwrap();
    run(&mut bench, &mut host, 0, 100 * MS);
    host.command(MotorCommand::Open, 100 * MS).unwrap();
    bench.device(110 * MS);
    // The host stops talking (hung); the device keeps running on its own.
    let mut t = 120 * MS;
    while t < 700 * MS {
        bench.device(t);
        t += 10 * MS;
    }
    assert_eq!(bench.firmware.tendon(700 * MS), TendonState::Holding);
    host.poll(700 * MS).unwrap();
    assert!(host.take_reports().iter().any(|r| r.contains("device fault 1")), "the host hears why");
}

#[test]
fn damaged_lines_are_counted_and_skipped() {
    let (mut bench, port) = Bench::new();
    let mut host = SerialOrthosis::connect(port, "pipe", 0).unwrap();
    run(&mut bench, &mut host, 0, 100 * MS);
    bench.inject(b"ST open 1000 1 0*00\n"); // bad checksum: must not be believed
    bench.inject(b"\x00\xff\x13noise\n");
    bench.inject(frame("ST flying 5 1 0").as_bytes()); // well framed, meaningless
    let s = run(&mut bench, &mut host, 100 * MS, 200 * MS);
    assert_eq!(host.bad_lines(), 3);
    assert_eq!((s.tendon, s.motor_position), (TendonState::Released, 0.0), "status only from valid lines");
}

#[test]
fn stop_latches_on_the_device_until_enabled() {
    let (mut bench, port) = Bench::new();
    let mut host = SerialOrthosis::connect(port, "pipe", 0).unwrap();
    run(&mut bench, &mut host, 0, 100 * MS);
    host.command(MotorCommand::Open, 100 * MS).unwrap();
    run(&mut bench, &mut host, 100 * MS, 200 * MS);
    host.command(MotorCommand::Stop, 200 * MS).unwrap();
    host.command(MotorCommand::Open, 210 * MS).unwrap();
    let s = run(&mut bench, &mut host, 200 * MS, 600 * MS);
    assert_eq!((s.tendon, s.motor_enabled), (TendonState::Stopped, false));
    assert!(host.take_reports().iter().any(|r| r.ends_with("refused: stopped")));
    host.set_motor_enabled(true, 600 * MS).unwrap();
    host.command(MotorCommand::Open, 610 * MS).unwrap();
    assert_eq!(run(&mut bench, &mut host, 600 * MS, 1700 * MS).tendon, TendonState::Open);
}

#[test]
fn a_silent_device_trips_the_host_safety_layer() {
    let (mut bench, port) = Bench::new();
    let host = SerialOrthosis::connect(port, "pipe", 0).unwrap();
    let mut guard = SafetyGuard::new(Box::new(host), SafetyConfig::default());
    let mut changes = Vec::new();
    let mut t = 0;
    while t < 1000 * MS {
        if t == 100 * MS {
            guard.command(MotorCommand::Open, t).unwrap();
        }
        if t == 300 * MS {
            bench.device_silent = true; // no more status lines
        }
        bench.device(t);
        guard.armband_alive(t); // the armband streams: only the orthosis is on trial
        changes.extend(guard.tick(t).1);
        t += 10 * MS;
    }
    assert_eq!(changes, vec![AlarmChange { hazard: Hazard::HeartbeatLost, raised: true }]);
    assert_eq!(guard.last_command().map(|c| c.0), Some(MotorCommand::Hold));
}

#[test]
fn an_unplugged_port_is_a_disconnection_and_an_alarm() {
    let (mut bench, port) = Bench::new();
    let host = SerialOrthosis::connect(port, "pipe", 0).unwrap();
    let mut guard = SafetyGuard::new(Box::new(host), SafetyConfig::default());
    bench.device(0);
    guard.tick(0);
    bench.line.unplug();
    let (_, changes) = guard.tick(10 * MS);
    assert!(changes.contains(&AlarmChange { hazard: Hazard::DeviceError, raised: true }), "{changes:?}");
    assert!(
        guard
            .command(MotorCommand::Open, 20 * MS)
            .is_ok_and(|v| v != crate::vocab::Verdict::Sent { command: MotorCommand::Open })
    );
}

#[test]
fn after_an_unplug_the_link_comes_back_and_motion_waits_for_a_new_command() {
    let (mut bench, port) = Bench::new();
    // Replugging gives a new line; the device end goes to the bench.
    let replugged: Arc<Mutex<Option<Port>>> = Arc::default();
    let slot = replugged.clone();
    let reopen: Reopen<Port> = Box::new(move || {
        let (host, device) = loopback::pair();
        *slot.lock().unwrap() = Some(device);
        Ok(host)
    });
    let host = SerialOrthosis::connect(port, "pipe", 0).unwrap().with_reopen(reopen);
    let mut guard = SafetyGuard::new(Box::new(host), SafetyConfig::default());
    let mut changes = Vec::new();
    let mut t = 0;
    while t < 4000 * MS {
        if t == 100 * MS {
            guard.command(MotorCommand::Open, t).unwrap();
        }
        if t == 500 * MS {
            bench.line.unplug();
        }
        if let Some(device) = replugged.lock().unwrap().take() {
            bench.line = device;
        }
        bench.device(t);
        guard.armband_alive(t); // the armband streams: only the orthosis is on trial
        changes.extend(guard.tick(t).1);
        t += 10 * MS;
    }
    assert_eq!(changes.first(), Some(&AlarmChange { hazard: Hazard::DeviceError, raised: true }), "{changes:?}");
    assert!(
        changes.contains(&AlarmChange { hazard: Hazard::DeviceError, raised: false }),
        "cleared once reconnected: {changes:?}"
    );
    assert!(guard.take_reports().iter().any(|r| r.contains("reconnected")));
    assert!(guard.hazards().is_empty(), "{:?}", guard.hazards());
    // The device held the motor while the host was gone; nothing moved it again by itself.
    assert_ne!(guard.status().unwrap().tendon, TendonState::Opening);
    assert_eq!(
        guard.command(MotorCommand::Open, t).unwrap(),
        crate::vocab::Verdict::Sent { command: MotorCommand::Open }
    );
}

#[test]
fn nothing_moves_before_the_device_confirmed_its_protocol_but_hold_and_stop_always_go_out() {
    let (mut bench, port) = Bench::new();
    let mut host = SerialOrthosis::connect(port, "pipe", 0).unwrap();
    let err = host.command(MotorCommand::Open, 0).unwrap_err();
    assert!(err.to_string().contains("no HELLO from the controller yet"), "{err}");
    host.command(MotorCommand::Hold, 0).unwrap();
    host.command(MotorCommand::Stop, 0).unwrap();
    run(&mut bench, &mut host, 0, 100 * MS);
    assert_eq!(host.firmware(), Some(FIRMWARE));
    host.set_motor_enabled(true, 100 * MS).unwrap();
    host.command(MotorCommand::Open, 110 * MS).unwrap();
}
