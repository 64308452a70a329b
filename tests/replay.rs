//! A headless session whose armband replays a real lab recording (a rehearsal without a subject).

use assert_cmd::Command;

#[test]
fn a_headless_session_can_replay_a_real_recording() {
    let Some(real) = orthotact::files::shared_data("myhand/2023/2023_03_28_p7/p7_131.csv") else { return };
    let data = tempfile::tempdir().unwrap();
    let cfg = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(cfg.path().join("profiles/devices")).unwrap();
    let profile = format!(
        "description = \"rehearsal on p7_131\"\n[armband]\nkind = \"replay\"\nfile = {:?}\nloop = true\n[orthosis]\nkind = \"sim\"\n",
        real.display().to_string()
    );
    std::fs::write(cfg.path().join("profiles/devices/rehearse.toml"), profile).unwrap();
    let out = Command::cargo_bin("orthotact")
        .unwrap()
        .args(["--data-dir", data.path().to_str().unwrap(), "--config-dir", cfg.path().to_str().unwrap()])
        .args(["headless", "--protocol", "abbreviated", "--subject", "S4", "--devices", "rehearse", "--report", "json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["recordings"].as_array().unwrap().len(), 2);
    // The recorded EMG is the real file's, row after row: ours is a run of consecutive rows of
    // theirs (the recording starts when the prompt is answered, a tick after the first sample).
    let session = std::path::PathBuf::from(report["session"].as_str().unwrap());
    let ours = std::fs::read_to_string(session.join("recordings/arm-off-table_motor-on_1.csv")).unwrap();
    let theirs = std::fs::read_to_string(&real).unwrap();
    let emg = |line: &str, skip: usize| line.split(',').skip(skip).take(8).map(str::to_owned).collect::<Vec<_>>();
    let ours: Vec<Vec<String>> = ours.lines().skip(1).take(100).map(|l| emg(l, 5)).collect();
    let theirs: Vec<Vec<String>> = theirs.lines().skip(1).map(|l| emg(l, 5)).collect();
    let start = theirs.iter().position(|row| *row == ours[0]).expect("our first row is one of theirs");
    assert!(start < 5, "the replay starts at the beginning of the file, not row {start}");
    assert_eq!(ours[..], theirs[start..start + ours.len()]);
}

#[test]
fn a_multimodal_session_writes_reads_and_recovers_the_sensor_columns() {
    let data = tempfile::tempdir().unwrap();
    let out = Command::cargo_bin("orthotact")
        .unwrap()
        .args(["--data-dir", data.path().to_str().unwrap(), "--config-dir", data.path().join("none").to_str().unwrap()])
        .args([
            "headless",
            "--protocol",
            "abbreviated",
            "--subject",
            "S2",
            "--devices",
            "sim-multimodal",
            "--report",
            "json",
        ])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let file = std::path::PathBuf::from(report["session"].as_str().unwrap())
        .join(report["recordings"][0]["file"].as_str().unwrap());
    let text = std::fs::read_to_string(&file).unwrap();
    assert!(text.lines().next().unwrap().ends_with("emg_timer_stamp,pressure0,pressure1,imu_roll,shoulder_tension"));
    let rec = orthotact::session::Recording::read(&file).unwrap();
    assert!(rec.bad_rows.is_empty());
    assert_eq!(rec.samples.len(), 6500);
    let mean_pressure = |label: u8| {
        let v: Vec<f32> =
            rec.samples.iter().filter(|s| s.gt == label).map(|s| s.ipsilateral.unwrap().pressure[0]).collect();
        v.iter().sum::<f32>() / v.len() as f32
    };
    assert!(mean_pressure(2) > mean_pressure(0) + 100.0, "fingertip pressure rises on close");
}

#[test]
fn a_replayed_file_that_goes_back_in_time_or_ends_is_a_reported_fault_never_empty_recordings() {
    let data = tempfile::tempdir().unwrap();
    let cfg = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(cfg.path().join("profiles/devices")).unwrap();
    // 20 s of rows, then the clock of the file goes back 15 s for 200 rows, then on.
    let file = cfg.path().join("backwards.csv");
    let mut text = String::from("gt,time_elapsed,emg0,emg1,emg2,emg3,emg4,emg5,emg6,emg7\n");
    for i in 0..2000 {
        text += &format!("{},{:.2},40,41,42,43,44,45,46,47\n", (i / 500) % 3, i as f64 / 100.0);
    }
    for i in 0..200 {
        text += &format!("0,{:.2},40,41,42,43,44,45,46,47\n", 5.0 + i as f64 / 100.0);
    }
    std::fs::write(&file, text).unwrap();
    let profile = format!(
        "description = \"a replay that goes back\"\n[armband]\nkind = \"replay\"\nfile = {:?}\n[orthosis]\nkind = \"sim\"\n",
        file.display().to_string()
    );
    std::fs::write(cfg.path().join("profiles/devices/backwards.toml"), profile).unwrap();
    let out = Command::cargo_bin("orthotact")
        .unwrap()
        .args(["--data-dir", data.path().to_str().unwrap(), "--config-dir", cfg.path().to_str().unwrap()])
        .args([
            "headless",
            "--protocol",
            "abbreviated",
            "--subject",
            "S4",
            "--devices",
            "backwards",
            "--report",
            "json",
        ])
        .output()
        .unwrap();
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let faults: Vec<&str> = report["faults"].as_array().unwrap().iter().map(|f| f.as_str().unwrap()).collect();
    assert!(faults.iter().any(|f| f.contains("200 bad row(s) skipped") && f.contains("goes back")), "{faults:?}");
    assert!(faults.iter().any(|f| f.contains("reached its end")), "{faults:?}");
    assert!(faults.iter().any(|f| f.contains("no sample arrived: kept as discarded")), "{faults:?}");
    // No recording is "completed" without samples.
    for r in report["recordings"].as_array().unwrap() {
        assert!(r["samples"].as_u64().unwrap() > 0, "{r}");
    }
    assert!(
        report["other_attempts"].as_array().unwrap().iter().any(|r| r["outcome"] == "discarded" && r["samples"] == 0)
    );
}

/// A file with a class that is no intent (a LibEMG data set's fourth) is refused before any
/// session starts: its rows would otherwise be recorded under the protocol's cues.
#[test]
fn a_replay_of_a_class_that_is_no_intent_is_refused_naming_the_file() {
    let data = tempfile::tempdir().unwrap();
    let cfg = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(cfg.path().join("profiles/devices")).unwrap();
    let file = cfg.path().join("pinch.csv");
    let mut text = String::from("gt,time_elapsed,emg0,emg1,emg2,emg3,emg4,emg5,emg6,emg7\n");
    for i in 0..400 {
        text += &format!("{},{:.2},40,41,42,43,44,45,46,47\n", (i / 100) % 4, i as f64 / 100.0);
    }
    std::fs::write(&file, text).unwrap();
    let profile = format!(
        "description = \"a four-class file\"\n[armband]\nkind = \"replay\"\nfile = {:?}\n[orthosis]\nkind = \"sim\"\n",
        file.display().to_string()
    );
    std::fs::write(cfg.path().join("profiles/devices/pinch.toml"), profile).unwrap();
    let out = Command::cargo_bin("orthotact")
        .unwrap()
        .args(["--data-dir", data.path().to_str().unwrap(), "--config-dir", cfg.path().to_str().unwrap()])
        .args(["headless", "--protocol", "abbreviated", "--subject", "S4", "--devices", "pinch"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("pinch.csv") && err.contains("label 3"), "{err}");
    assert!(!data.path().join("S4").exists(), "no session was started");
}

/// A replay is labelled by its file, not by the protocol's cue timing; a recording made of a
/// second pass of a looped file is marked and left out of `evaluate`. The subject profile has
/// no clinical fields (a rehearsal on a lab's file has none to give).
#[test]
fn a_replay_is_labelled_by_its_file_and_its_loops_are_never_evaluated() {
    let data = tempfile::tempdir().unwrap();
    let cfg = tempfile::tempdir().unwrap();
    // 80 s at 100 Hz, labels in 2.3 s blocks (the protocol cues every 5 s); channel 1 counts rows.
    let mut file = String::from("gt,time_elapsed,emg0,emg1,emg2,emg3,emg4,emg5,emg6,emg7\n");
    for i in 0..8000 {
        let gt = [0, 1, 0, 2][(i / 230) % 4];
        let v = 100 + 250 * gt + i % 9;
        file += &format!("{gt},{:.2},{i},{v},{v},{v},{v},{v},{v},{v}\n", i as f64 * 0.01);
    }
    let source = cfg.path().join("lab.csv");
    std::fs::write(&source, &file).unwrap();
    for folder in ["profiles/devices", "profiles/subjects"] {
        std::fs::create_dir_all(cfg.path().join(folder)).unwrap();
    }
    let profile = format!(
        "description = \"rehearsal\"\n[armband]\nkind = \"replay\"\nfile = {:?}\nloop = true\n[orthosis]\nkind = \"sim\"\n",
        source.display().to_string()
    );
    std::fs::write(cfg.path().join("profiles/devices/rehearse.toml"), profile).unwrap();
    std::fs::write(cfg.path().join("profiles/subjects/P9.toml"), "id = \"P9\"\ndescription = \"a lab recording\"\n")
        .unwrap();
    let orthotact = || {
        let mut c = Command::cargo_bin("orthotact").unwrap();
        c.args(["--data-dir", data.path().to_str().unwrap(), "--config-dir", cfg.path().to_str().unwrap()]);
        c
    };
    let out = orthotact()
        .args(["headless", "--protocol", "abbreviated", "--subject", "P9", "--devices", "rehearse", "--report", "json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let session = std::path::PathBuf::from(report["session"].as_str().unwrap());

    let truth: Vec<u8> = file.lines().skip(1).map(|l| l[..1].parse().unwrap()).collect();
    let first = orthotact::session::Recording::read(&session.join("recordings/arm-off-table_motor-on_1.csv")).unwrap();
    assert!(first.samples.len() > 6000);
    for s in &first.samples {
        let row = s.emg[0] as usize;
        assert_eq!(s.gt, truth[row], "row {row} of the file keeps its own label");
    }
    let labels: Vec<u8> = first.samples.iter().map(|s| s.gt).collect();
    let changes = labels.windows(2).filter(|w| w[0] != w[1]).count();
    assert!(changes > 20, "2.3 s blocks, not the protocol's 5 s cues: {changes} changes");

    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(session.join("session.json")).unwrap()).unwrap();
    let looped: Vec<bool> = meta["recordings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r.get("looped").and_then(|v| v.as_bool()).unwrap_or(false))
        .collect();
    assert_eq!(looped, [false, true], "the second recording starts after the file's 80 s: a loop");
    let events = std::fs::read_to_string(session.join("events.jsonl")).unwrap();
    assert!(events.contains("\"event\":\"replay-looped\",\"pass\":1"), "the loop is logged");

    let out = orthotact().args(["evaluate", "--subject", "P9", "--scenario", "self", "--json"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("left out 1 recording(s) of looped replays") && stderr.contains("_2.csv"), "{stderr}");
    let e: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let folds: Vec<&str> = e["folds"].as_array().unwrap().iter().map(|f| f["name"].as_str().unwrap()).collect();
    assert_eq!(folds.len(), 1, "only the first recording is scored: {folds:?}");
    assert!(folds[0].ends_with("motor-on_1"), "{folds:?}");
}
