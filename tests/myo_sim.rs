//! The real Myo driver end to end: BGAPI bytes through a kernel pseudo-terminal to a simulated
//! dongle fed by the simulated subject (`--devices myo-sim`).

use assert_cmd::Command;
use orthotact::session::Recording;
use std::path::{Path, PathBuf};

fn headless(data: &Path, devices: &str, script: Option<&Path>) -> serde_json::Value {
    let mut cmd = Command::cargo_bin("orthotact").unwrap();
    cmd.args(["--data-dir", data.to_str().unwrap(), "--config-dir", data.join("no-config").to_str().unwrap()]).args([
        "headless",
        "--protocol",
        "abbreviated",
        "--subject",
        "S4",
        "--seed",
        "3",
        "--devices",
        devices,
        "--report",
        "json",
    ]);
    if let Some(s) = script {
        cmd.args(["--script", s.to_str().unwrap()]);
    }
    let out = cmd.output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

fn first_recording(report: &serde_json::Value) -> PathBuf {
    PathBuf::from(report["session"].as_str().unwrap()).join(report["recordings"][0]["file"].as_str().unwrap())
}

#[test]
fn myo_sim_writes_recordings_equivalent_to_sim() {
    let data = tempfile::tempdir().unwrap();
    let sim = headless(data.path(), "sim", None);
    let myo = headless(data.path(), "myo-sim", None);
    for report in [&sim, &myo] {
        assert_eq!(report["status"], "completed");
        assert_eq!(report["recordings"].as_array().unwrap().len(), 2);
        for r in report["recordings"].as_array().unwrap() {
            let n = &r["samples_per_label"];
            let close = |v: &serde_json::Value, want: i64| (v.as_i64().unwrap() - want).abs() <= 2;
            assert!(close(&n["relax"], 3500) && close(&n["open"], 1500) && close(&n["close"], 1500), "{r}");
        }
    }
    let events = std::fs::read_to_string(PathBuf::from(myo["session"].as_str().unwrap()).join("events.jsonl")).unwrap();
    assert!(events.contains("\"armband\":\"Myo 66:55:44:33:22:11 on simulated BLED112\""), "the Myo path was used");
    let (a, b) = (
        Recording::read(&first_recording(&sim)).unwrap().stats(),
        Recording::read(&first_recording(&myo)).unwrap().stats(),
    );
    let near = |x: f64, y: f64, tol: f64| (x - y).abs() <= tol * x.abs().max(y.abs());
    assert!(near(a.rest_level, b.rest_level, 0.15), "rest {a:?} vs {b:?}");
    assert!(
        near(a.open_contrast, b.open_contrast, 0.25) && near(a.close_contrast, b.close_contrast, 0.25),
        "{a:?} vs {b:?}"
    );
    assert!(b.lag1_autocorrelation > 0.9);
}

#[test]
fn a_lost_armband_link_raises_the_alarm_holds_the_motor_and_the_recording_resumes() {
    let data = tempfile::tempdir().unwrap();
    let script = data.path().join("drill.toml");
    std::fs::write(&script, "[[step]]\nrecording = 1\ncue = 3\naction = \"simulate-armband-link-lost\"\n").unwrap();
    let report = headless(data.path(), "myo-sim", Some(&script));
    assert_eq!(report["status"], "completed");
    let faults = report["faults"].as_array().unwrap();
    assert!(faults.iter().any(|f| f.as_str().unwrap().contains("link lost")), "{faults:?}");
    let session = PathBuf::from(report["session"].as_str().unwrap());
    let events: Vec<serde_json::Value> = std::fs::read_to_string(session.join("events.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let find = |name: &str| events.iter().find(|e| e["event"] == name).unwrap_or_else(|| panic!("no {name} event"));
    let (drill, fault, resumed) = (find("drill"), find("fault"), find("armband-resumed"));
    assert!(fault["t"].as_f64() >= drill["t"].as_f64());
    assert_eq!(fault["motor"], "held", "the lost link held the motor: {fault}");
    assert!(resumed["gap_s"].as_f64().unwrap() > 0.0, "{resumed}");
    // The recording is still one recording, with the gap in its timestamps.
    let csv = std::fs::read_to_string(first_recording(&report)).unwrap();
    let stamps: Vec<u64> = csv.lines().skip(1).map(|l| l.split(',').nth(14).unwrap().parse().unwrap()).collect();
    let largest_gap = stamps.windows(2).map(|w| w[1] - w[0]).max().unwrap();
    assert!(largest_gap > 100_000_000, "a gap of more than 100 ms: {largest_gap} ns");
    assert_eq!(report["recordings"][0]["outcome"], "completed");
}

#[test]
fn the_driver_starts_up_in_order_and_streams_200_hz_through_a_kernel_pty() {
    use orthotact::config::profile::EmgMode;
    use orthotact::device::armband::Armband;
    use orthotact::device::armband::bgapi::Command as Bg;
    use orthotact::device::armband::dongle::SimDongle;
    use orthotact::device::armband::myo::{MyoArmband, MyoState};
    use orthotact::device::pty;
    let (port, mut pump) = pty::pair(SimDongle::new(Box::new(|t| [(t / 5_000_000 % 100) as i8; 8]))).unwrap();
    let mut band = MyoArmband::new(port, "pty", EmgMode::Raw200hz, None);
    band.start(0).unwrap();
    let ms = 1_000_000u64;
    let mut samples = Vec::new();
    let mut t = 0;
    while t < 2000 * ms {
        pump.pump(t).unwrap();
        let mut out = Vec::new();
        band.poll(t, &mut out).unwrap();
        if t >= 1000 * ms {
            samples.extend(out); // the second second, well after the start-up
        }
        t += 10 * ms;
    }
    assert_eq!(band.state(), MyoState::Streaming);
    let order: Vec<&str> = pump
        .device
        .log
        .iter()
        .map(|c| match c {
            Bg::GapEndProcedure => "end",
            Bg::ConnectionDisconnect { .. } => "disconnect",
            Bg::GapDiscover { .. } => "discover",
            Bg::GapConnectDirect { .. } => "connect",
            Bg::AttReadByHandle { .. } => "read",
            Bg::AttWrite { .. } => "write",
        })
        .collect();
    assert_eq!(
        order,
        [
            "end",
            "disconnect",
            "disconnect",
            "disconnect",
            "discover",
            "end",
            "connect",
            "read",
            "read",
            "write",
            "write",
            "write",
            "write",
            "write",
            "write"
        ]
    );
    assert_eq!(pump.device.overlapping_writes, 0);
    assert!((198..=202).contains(&samples.len()), "{} samples in one second", samples.len());
}

#[test]
fn both_real_drivers_run_a_motor_on_session_through_ptys() {
    let data = tempfile::tempdir().unwrap();
    let out = Command::cargo_bin("orthotact")
        .unwrap()
        .args(["--data-dir", data.path().to_str().unwrap(), "--config-dir", data.path().join("none").to_str().unwrap()])
        .args([
            "headless",
            "--protocol",
            "four-conditions",
            "--subject",
            "S4",
            "--devices",
            "myo-sim",
            "--report",
            "json",
        ])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["status"], "completed");
    assert_eq!(report["recordings"].as_array().unwrap().len(), 8);
    assert_eq!(report["motor_commands"], 24, "three opens and three closes in each of four motor-on recordings");
    assert!(report["faults"].as_array().unwrap().is_empty(), "{}", report["faults"]);
    let session = PathBuf::from(report["session"].as_str().unwrap());
    let events = std::fs::read_to_string(session.join("events.jsonl")).unwrap();
    assert!(!events.contains("\"event\":\"alarm\""), "no watchdog tripped over the serial link");
    // The positions in the recording come back from the simulated controller over the pty.
    let csv = std::fs::read_to_string(session.join("recordings/arm-on-table_motor-on_1.csv")).unwrap();
    let peak = csv.lines().skip(1).map(|l| l.split(',').nth(4).unwrap().parse::<f64>().unwrap()).fold(0.0, f64::max);
    assert!(peak > 0.99, "the hand opened fully: {peak}");
}
