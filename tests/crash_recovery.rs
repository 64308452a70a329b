//! Kill the real binary with SIGKILL mid-recording, recover the session, and count samples:
//! every sample up to the last reported flush must survive.

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

fn orthotact() -> Command {
    Command::new(env!("CARGO_BIN_EXE_orthotact"))
}

#[test]
fn sigkill_mid_recording_then_recover_keeps_every_flushed_sample() {
    let data = tempfile::tempdir().unwrap();
    let cfg = tempfile::tempdir().unwrap();
    // 10× real time: the wall-clock sync policy (1 s) flushes about every 1000 samples, several
    // times in each 6.5 s (wall) recording, even on a loaded machine.
    let Running { mut child, rx, session, recording, mut last_synced } =
        start_and_wait_for_syncs(data.path(), cfg.path());
    child.kill().unwrap(); // SIGKILL: no destructor, no flush
    child.wait().unwrap();
    // Lines the child printed before it died still count: a flush it reported is a flush it made.
    while let Ok(line) = rx.try_recv() {
        if let Some((n, name)) = line.strip_prefix("synced ").and_then(|l| l.split_once(" rows of "))
            && name == recording
            && let Ok(n) = n.parse::<u64>()
        {
            last_synced = last_synced.max(n);
        }
    }
    let partial = session.join(format!("recordings/{recording}.csv.partial"));
    assert!(partial.exists(), "{} was being written", partial.display());

    let list = orthotact().args(["--data-dir", data.path().to_str().unwrap(), "sessions", "list"]).output().unwrap();
    let list = String::from_utf8(list.stdout).unwrap();
    assert!(list.contains("interrupted (not recovered)"), "{list}");

    let out = orthotact()
        .args(["--data-dir", data.path().to_str().unwrap(), "sessions", "recover", session.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));

    let csv = std::fs::read_to_string(session.join(format!("recordings/{recording}.csv"))).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert!(
        rows.len() as u64 >= last_synced,
        "kept {} rows, but {last_synced} had been flushed before the kill",
        rows.len()
    );
    for (i, row) in rows.iter().enumerate() {
        let seq: usize = row.split(',').nth(13).unwrap().parse().unwrap();
        assert_eq!(seq, i, "seq is contiguous from 0");
    }
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(session.join("session.json")).unwrap()).unwrap();
    assert_eq!(meta["status"], "interrupted");
    assert_eq!(meta["recovery"]["samples_kept"].as_u64().unwrap(), rows.len() as u64);
    // What the recording was is taken from its recording-started event.
    let entry = meta["recordings"].as_array().unwrap().iter().find(|r| r["outcome"] == "recovered").unwrap();
    assert_eq!(
        (entry["outcome"].as_str(), entry["training"].as_bool(), entry["attempt"].as_u64()),
        // The abbreviated protocol trains on recording 1 and holds recording 2 out.
        (Some("recovered"), Some(recording.ends_with("_1")), Some(1))
    );
    assert!(!partial.exists());
}

/// Runs `headless --speed 10x --progress` until it has reported two syncs of one recording.
struct Running {
    child: std::process::Child,
    rx: mpsc::Receiver<String>,
    session: PathBuf,
    recording: String,
    last_synced: u64,
}

fn start_and_wait_for_syncs(data: &std::path::Path, cfg: &std::path::Path) -> Running {
    let mut child = orthotact()
        .args(["--data-dir", data.to_str().unwrap(), "--config-dir", cfg.to_str().unwrap()])
        .args(["headless", "--protocol", "abbreviated", "--subject", "S1", "--speed", "10x", "--progress"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (tx, rx) = mpsc::channel();
    let stderr = child.stderr.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let (mut session, mut current, mut syncs) = (None, None::<(String, u64)>, 0);
    let deadline = std::time::Instant::now() + Duration::from_secs(60);
    while syncs < 2 {
        let line = rx.recv_timeout(deadline.saturating_duration_since(std::time::Instant::now())).expect("syncs");
        if let Some(dir) = line.strip_prefix("session ") {
            session = Some(PathBuf::from(dir));
        }
        if let Some((n, name)) = line.strip_prefix("synced ").and_then(|l| l.split_once(" rows of "))
            && let Ok(n) = n.parse::<u64>()
            && n > 0
        {
            syncs = if current.as_ref().is_some_and(|(c, _)| c == name) { syncs + 1 } else { 1 };
            current = Some((name.to_owned(), n));
        }
    }
    let (recording, last_synced) = current.unwrap();
    Running { child, rx, session: session.unwrap(), recording, last_synced }
}

#[test]
fn sigterm_sigint_and_sighup_close_the_session_as_an_abort_with_every_sample() {
    for (signal, code) in [("TERM", 143), ("INT", 130), ("HUP", 129)] {
        let data = tempfile::tempdir().unwrap();
        let cfg = tempfile::tempdir().unwrap();
        let mut run = start_and_wait_for_syncs(data.path(), cfg.path());
        let pid = run.child.id().to_string();
        assert!(Command::new("kill").args([&format!("-{signal}"), &pid]).status().unwrap().success());
        let status = run.child.wait().unwrap();
        assert_eq!(status.code(), Some(code), "SIG{signal}: 128 + the signal's number");
        while run.rx.try_recv().is_ok() {}
        let meta: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(run.session.join("session.json")).unwrap()).unwrap();
        assert_eq!(meta["status"], "aborted", "SIG{signal}: closed, not left running");
        let files: Vec<String> = std::fs::read_dir(run.session.join("recordings"))
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        assert!(!files.iter().any(|f| f.ends_with(".partial")), "SIG{signal}: {files:?}");
        // The recording that was running is kept, with at least every row flushed before.
        let entry = meta["recordings"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["file"].as_str().unwrap().contains(&run.recording) && r["outcome"] == "aborted")
            .unwrap_or_else(|| panic!("SIG{signal}: {} is not kept as aborted: {meta}", run.recording));
        assert!(entry["samples"].as_u64().unwrap() >= run.last_synced, "SIG{signal}: {entry}");
        let events = std::fs::read_to_string(run.session.join("events.jsonl")).unwrap();
        assert!(events.contains(&format!("\"event\":\"terminated\",\"signal\":\"SIG{signal}\"")), "SIG{signal}");
    }
}
