//! The real serial driver against the simulated controller through a kernel pseudo-terminal.

use orthotact::clock::{SharedClock, WallClock};
use orthotact::device::orthosis::firmware::{FIRMWARE, Firmware, serve};
use orthotact::device::orthosis::serial::SerialOrthosis;
use orthotact::device::orthosis::{MotorCommand, Orthosis, OrthosisStatus, TendonState};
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
