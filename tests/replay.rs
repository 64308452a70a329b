//! A headless session whose armband replays a real lab recording (a rehearsal without a subject).

use assert_cmd::Command;

#[test]
fn a_headless_session_can_replay_a_real_recording() {
    let real =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/myhand/2023/2023_03_28_p7/p7_131.csv");
    if !real.exists() {
        eprintln!("skipped: {} is absent (the lab's shared data folder)", real.display());
        return;
    }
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
    let ours = std::fs::read_to_string(session.join("recordings/arm-on-table_motor-off_1.csv")).unwrap();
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
