use super::*;
use crate::device::armband::dongle::{SIM_MYO, SimDongle};

const MS: Nanos = 1_000_000;

use crate::device::loopback::{self, Port};

struct Rig {
    dongle: SimDongle,
    /// The dongle's end of the line.
    line: Port,
    band: MyoArmband<Port>,
}

fn rig(mode: EmgMode) -> Rig {
    let (host, line) = loopback::pair();
    // A recognisable ramp: channel c of sample n is (n + c) mod 100.
    let mut n = 0i64;
    let source = Box::new(move |_t| {
        n += 1;
        std::array::from_fn(|c| ((n + c as i64) % 100) as i8)
    });
    Rig { dongle: SimDongle::new(source), line, band: MyoArmband::new(host, "sim-dongle", mode, None) }
}

impl Rig {
    /// Runs dongle and driver every 5 ms over `[from, to)`; returns the samples and errors.
    fn run(&mut self, from: Nanos, to: Nanos) -> (Vec<EmgSample>, Vec<DeviceError>) {
        let (mut samples, mut errors) = (Vec::new(), Vec::new());
        let mut t = from;
        while t < to {
            let incoming = self.line.drain();
            let mut out = self.dongle.receive(&incoming, t);
            out.extend(self.dongle.tick(t));
            let _ = self.line.write_all(&out); // with the dongle pulled out, its bytes are lost
            if let Err(e) = self.band.poll(t, &mut samples) {
                errors.push(e);
            }
            t += 5 * MS;
        }
        (samples, errors)
    }
}

fn kind(c: &Command) -> String {
    match c {
        Command::GapEndProcedure => "end".into(),
        Command::GapDiscover { .. } => "discover".into(),
        Command::GapConnectDirect { addr, .. } => format!("connect {addr}"),
        Command::ConnectionDisconnect { connection } => format!("disconnect {connection}"),
        Command::AttReadByHandle { handle, .. } => format!("read {handle:#04x}"),
        Command::AttWrite { handle, data, .. } => format!("write {handle:#04x} {data:02x?}"),
    }
}

#[test]
fn starts_up_in_the_documented_order_one_write_at_a_time() {
    let mut r = rig(EmgMode::Raw200hz);
    r.band.start(0).unwrap();
    let (_, errors) = r.run(0, 500 * MS);
    assert!(errors.is_empty(), "{errors:?}");
    assert_eq!(r.band.state(), MyoState::Streaming);
    let log: Vec<String> = r.dongle.log.iter().map(kind).collect();
    assert_eq!(
        log,
        [
            "end",
            "disconnect 0",
            "disconnect 1",
            "disconnect 2",
            "discover",
            "end",
            "connect 66:55:44:33:22:11",
            "read 0x17",
            "read 0x11",
            "write 0x2c [01, 00]",
            "write 0x2f [01, 00]",
            "write 0x32 [01, 00]",
            "write 0x35 [01, 00]",
            "write 0x19 [01, 03, 03, 00, 00]",
            "write 0x19 [09, 01, 01]",
        ]
    );
    assert_eq!(r.dongle.overlapping_writes, 0, "each write waited for its completion event");
    assert_eq!(r.band.address(), Some(SIM_MYO), "the other BLE device in range was ignored");
    assert_eq!(r.band.battery(), Some(87));
    let fw = r.band.firmware().unwrap();
    assert_eq!((fw.major, fw.minor, fw.patch, fw.hardware), (1, 5, 1970, 2));
}

#[test]
fn raw_samples_arrive_at_200_hz_with_arrival_timestamps() {
    let mut r = rig(EmgMode::Raw200hz);
    r.band.start(0).unwrap();
    r.run(0, 500 * MS);
    let (samples, errors) = r.run(500 * MS, 1500 * MS);
    assert!(errors.is_empty());
    assert!((198..=202).contains(&samples.len()), "{} samples in one second", samples.len());
    assert!(samples.windows(2).all(|w| w[1].t >= w[0].t), "in arrival order");
    // The ramp of the source survives the trip: consecutive samples differ by one.
    assert!(samples.windows(2).all(|w| (w[1].emg[0] - w[0].emg[0]).rem_euclid(100.0) == 1.0));
    let stats = r.band.stats();
    assert!(stats.lost <= 2, "{stats:?}");
    assert_eq!(stats.parser.bytes_dropped, 0);
}

#[test]
fn the_scaled_mode_gives_100_hz_on_the_0_1000_scale() {
    let mut r = rig(EmgMode::Scaled100hz);
    r.band.start(0).unwrap();
    r.run(0, 500 * MS);
    let (samples, _) = r.run(500 * MS, 1500 * MS);
    assert!((98..=102).contains(&samples.len()), "{}", samples.len());
    assert!(samples.iter().all(|s| s.emg.iter().all(|v| (0.0..=1000.0).contains(v))));
    assert!(
        r.dongle.log.iter().any(|c| matches!(c, Command::AttWrite { data, .. } if data[..] == [1, 3, 2, 0, 0])),
        "filtered mode"
    );
}

#[test]
fn a_dropped_link_is_reported_once_and_the_driver_reconnects() {
    let mut r = rig(EmgMode::Raw200hz);
    r.band.start(0).unwrap();
    r.run(0, 1000 * MS);
    r.dongle.drop_link();
    let (during, errors) = r.run(1000 * MS, 1100 * MS);
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(matches!(&errors[0], DeviceError::Disconnected { detail, .. } if detail.contains("link lost")));
    assert!(during.is_empty());
    let (after, errors) = r.run(1100 * MS, 2500 * MS);
    assert!(errors.is_empty());
    assert_eq!(r.band.state(), MyoState::Streaming);
    assert!(after.len() > 150, "streaming again: {}", after.len());
    assert_eq!(r.band.stats().reconnects, 1);
}

#[test]
fn garbage_on_the_line_is_counted_and_skipped() {
    let mut r = rig(EmgMode::Raw200hz);
    r.band.start(0).unwrap();
    r.run(0, 500 * MS);
    r.line.write_all(&[0x13, 0x37, 0xde, 0xad, 0xbe, 0xef]).unwrap();
    let (samples, errors) = r.run(500 * MS, 1000 * MS);
    assert!(errors.is_empty());
    assert!(samples.len() > 90);
    assert!(r.band.stats().parser.bytes_dropped >= 6);
}

#[test]
fn a_haptic_cue_vibrates_the_armband() {
    let mut r = rig(EmgMode::Raw200hz);
    r.band.start(0).unwrap();
    r.run(0, 500 * MS);
    r.band.haptic_cue().unwrap();
    r.run(500 * MS, 600 * MS);
    assert!(matches!(r.dongle.log.last(), Some(Command::AttWrite { handle: 0x19, data, .. }) if data[..] == [3, 1, 1]));
}

#[test]
fn a_pulled_out_dongle_is_reopened_and_streaming_resumes() {
    let mut r = rig(EmgMode::Raw200hz);
    let replugged: std::sync::Arc<std::sync::Mutex<Option<Port>>> = Default::default();
    let slot = replugged.clone();
    let (host, line) = loopback::pair();
    r.line = line;
    r.band = MyoArmband::new(host, "sim-dongle", EmgMode::Raw200hz, None).with_reopen(Box::new(move || {
        let (host, dongle_end) = loopback::pair();
        *slot.lock().unwrap() = Some(dongle_end);
        Ok(host)
    }));
    r.band.start(0).unwrap();
    r.run(0, 500 * MS);
    assert_eq!(r.band.state(), MyoState::Streaming);
    r.line.unplug();
    r.dongle.drop_link(); // the dongle lost power with the cable: its link to the armband is gone
    let (_, errors) = r.run(500 * MS, 600 * MS);
    assert!(!errors.is_empty() && errors.iter().all(|e| matches!(e, DeviceError::Disconnected { .. })), "{errors:?}");
    // Plugged back in: the next reopen finds it, the start-up runs again, samples flow.
    let mut t = 600 * MS;
    let mut after = Vec::new();
    while t < 3000 * MS {
        if let Some(line) = replugged.lock().unwrap().take() {
            r.line = line;
        }
        let (samples, _) = r.run(t, t + 5 * MS);
        after.extend(samples);
        t += 5 * MS;
    }
    assert_eq!(r.band.state(), MyoState::Streaming);
    assert!(after.len() > 150, "streaming again: {}", after.len());
    assert!(r.band.stats().reconnects >= 1);
}
