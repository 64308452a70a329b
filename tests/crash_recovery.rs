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
    let mut child = orthotact()
        .args(["--data-dir", data.path().to_str().unwrap(), "--config-dir", cfg.path().to_str().unwrap()])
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
    // "synced N rows of RECORDING": the rows of the open recording known to be on disk.
    let synced = |line: &str| -> Option<(String, u64)> {
        let (n, name) = line.strip_prefix("synced ")?.split_once(" rows of ")?;
        let n: u64 = n.parse().ok()?;
        (n > 0 && !name.is_empty()).then(|| (name.to_owned(), n))
    };
    let mut session: Option<PathBuf> = None;
    let mut current: Option<(String, u64)> = None;
    let mut syncs = 0;
    let deadline = std::time::Instant::now() + Duration::from_secs(60);
    while syncs < 2 {
        let line = rx
            .recv_timeout(deadline.saturating_duration_since(std::time::Instant::now()))
            .expect("the child reports its syncs");
        if let Some(dir) = line.strip_prefix("session ") {
            session = Some(PathBuf::from(dir));
        }
        if let Some((name, n)) = synced(&line) {
            syncs = if current.as_ref().is_some_and(|(c, _)| *c == name) { syncs + 1 } else { 1 };
            current = Some((name, n));
        }
    }
    child.kill().unwrap(); // SIGKILL: no destructor, no flush
    child.wait().unwrap();
    let (recording, mut last_synced) = current.unwrap();
    // Lines the child printed before it died still count: a flush it reported is a flush it made.
    while let Ok(line) = rx.try_recv() {
        if let Some((name, n)) = synced(&line)
            && name == recording
        {
            last_synced = last_synced.max(n);
        }
    }
    let session = session.expect("the child names its session folder");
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
