//! The data-loss and integrity faults of the second hostile pass (reliability issue II, items
//! 1–6), each reproduced on the library as the binary would meet it: a recording killed before
//! its first flush, an import stopped or raced, recovery of a live or half-recovered session,
//! a session.json cut short, and column names that break a CSV.

use orthotact::config::Library;
use orthotact::protocol::{Condition, RecordingId, RecordingOutcome};
use orthotact::session::export::{ExportFormat, ExportOptions, export_session};
use orthotact::session::import::{ImportOptions, import_myhand};
use orthotact::session::meta::{EntryOutcome, NewSession, RecordingInfo, SessionClock, SessionMeta, SessionStatus};
use orthotact::session::{
    EventLog, Recording, SampleRow, SessionEvent, SessionStore, SessionWriter, SyncPolicy, recover,
};
use std::path::{Path, PathBuf};

mod common;

const SEC: u64 = 1_000_000_000;

fn meta(lib: &Library) -> SessionMeta {
    SessionMeta::new(NewSession {
        subject: "S1".into(),
        operator: "op".into(),
        protocol_name: "abbreviated".into(),
        protocol: lib.protocol("abbreviated").unwrap().value.clone(),
        devices_name: "sim".into(),
        devices: lib.device("sim").unwrap().value.clone(),
        seed: 1,
        day: 1,
        clock: SessionClock::Virtual,
        started_at: "2026-12-13T10:00:00Z".into(),
    })
}

fn id(k: u32) -> RecordingId {
    RecordingId { stage: 0, condition: Condition::ARM_ON_TABLE_MOTOR_OFF, k, iteration: 0 }
}

fn row(label: u8, t: u64) -> SampleRow {
    SampleRow {
        label,
        task: "relax",
        t,
        unix_nanos: 1_781_000_000_000_000_000 + t as i128,
        motor_position: 0.0,
        emg: [100.0; 8],
        ipsilateral: None,
        stamp_ns: None,
    }
}

/// Starts recording `k` (attempt, training) at `t` as the engine does: the writer, then the event.
fn start(w: &mut SessionWriter, k: u32, attempt: u32, training: bool, t: u64) {
    w.begin_recording(id(k), attempt, training, t, false).unwrap();
    w.log(
        t,
        0,
        SessionEvent::RecordingStarted {
            recording: id(k).file_stem(),
            condition: Condition::ARM_ON_TABLE_MOTOR_OFF,
            k,
            attempt,
            training,
            motor_commanded: false,
            iteration: None,
            control: None,
            feedback: None,
        },
    )
    .unwrap();
}

/// Writes 300 rows (three cues of 1 s at 100 Hz) from `t` and ends the recording completed.
fn complete(w: &mut SessionWriter, k: u32, attempt: u32, t: u64) -> u64 {
    for i in 0..300u64 {
        w.write_sample(&row((i / 100) as u8, t + i * SEC / 100)).unwrap();
    }
    let end = t + 3 * SEC;
    let entry = w.end_recording(RecordingOutcome::Completed, end).unwrap().unwrap();
    w.log(
        end,
        0,
        SessionEvent::RecordingEnded {
            recording: id(k).file_stem(),
            attempt,
            outcome: RecordingOutcome::Completed,
            file: entry.file,
            samples: entry.samples,
        },
    )
    .unwrap();
    w.sync().unwrap();
    end
}

fn export(dir: &Path, out: &Path) -> anyhow::Result<orthotact::session::export::ExportReport> {
    export_session(
        dir,
        &ExportOptions { format: ExportFormat::Myhand, out: out.into(), anonymize: false, force: false },
    )
}

/// Item 1: a SIGKILL in a recording's first second leaves its `.partial` with a header only.
/// Recovery lists it as empty, and export and report skip it with a line, keeping the rest.
#[test]
fn a_recording_killed_before_its_first_flush_is_kept_empty_and_the_session_still_exports() {
    let lib = Library::load(None).unwrap();
    let root = tempfile::tempdir().unwrap();
    let store = SessionStore::open(root.path()).unwrap();
    let mut w = store.create(meta(&lib), "2026-12-13", SyncPolicy::default()).unwrap();
    start(&mut w, 1, 1, true, 0);
    let end = complete(&mut w, 1, 1, 0);
    start(&mut w, 2, 1, true, end + SEC);
    let dir = w.dir().to_path_buf();
    // SIGKILL: nothing after the header reached the disk (the writer is forgotten, not dropped,
    // so no destructor flushes anything).
    std::mem::forget(w);
    let lock = dir.join("session.lock");
    // The kill released the lock: a forgotten File keeps it, so the lock file is replaced.
    std::fs::remove_file(&lock).unwrap();
    std::fs::write(&lock, b"").unwrap();

    let report = recover(&dir).unwrap();
    assert_eq!(report.recordings.len(), 1);
    let info = SessionStore::load(&dir).unwrap();
    let outcomes: Vec<_> = info.meta.recordings.iter().map(|r| (r.file.as_str(), r.outcome, r.samples)).collect();
    assert_eq!(
        outcomes,
        [
            ("recordings/arm-on-table_motor-off_1.csv", EntryOutcome::Completed, 300),
            ("recordings/arm-on-table_motor-off_2.csv", EntryOutcome::Empty, 0)
        ]
    );
    assert!(info.meta.saved_summary().contains("1 empty recording"), "{}", info.meta.saved_summary());

    let out = root.path().join("exports/export");
    let exported = export(&dir, &out).unwrap();
    assert_eq!(exported.files.iter().filter(|f| f.path.extension().is_some_and(|e| e == "csv")).count(), 1);
    assert_eq!(exported.skipped.len(), 1, "{:?}", exported.skipped);
    assert!(exported.skipped[0].contains("arm-on-table_motor-off_2.csv") && exported.skipped[0].contains("empty"));

    let files = orthotact::report::write_session_report_watched(
        &dir,
        &orthotact::report::ReportOptions { tsne_per_intent: 0, seed: 1 },
        &orthotact::jobs::Progress::unwatched(),
    )
    .unwrap();
    let summary = std::fs::read_to_string(files.iter().find(|f| f.ends_with("summary.md")).unwrap()).unwrap();
    assert!(summary.contains("arm-on-table_motor-off_2.csv: empty"), "{summary}");
}

/// A session recovered before `empty` existed lists a header-only file as recovered with 0
/// samples: export skips it the same way instead of refusing the session.
#[test]
fn an_older_recovery_that_listed_an_empty_file_as_recovered_still_exports() {
    let lib = Library::load(None).unwrap();
    let root = tempfile::tempdir().unwrap();
    let store = SessionStore::open(root.path()).unwrap();
    let mut w = store.create(meta(&lib), "2026-12-13", SyncPolicy::default()).unwrap();
    start(&mut w, 1, 1, true, 0);
    complete(&mut w, 1, 1, 0);
    start(&mut w, 2, 1, true, 4 * SEC);
    let dir = w.dir().to_path_buf();
    drop(w);
    recover(&dir).unwrap();
    let path = dir.join("session.json");
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("\"outcome\": \"empty\""), "{text}");
    std::fs::write(&path, text.replace("\"outcome\": \"empty\"", "\"outcome\": \"recovered\"")).unwrap();
    let exported = export(&dir, &root.path().join("exports/export")).unwrap();
    assert_eq!(exported.skipped.len(), 1);
}

/// A file of the lab's newer layout, its content told apart by `start_ns`.
fn lab_file(dir: &Path, name: &str, rows: usize) -> PathBuf {
    let start_ns = 1_757_000_000_000_000_000 + rows as i128 * 1_000_000_000;
    let text = common::lab::newer_layout_file(common::lab::NEWER_HEADERS[0], rows, start_ns, 2);
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn session_dirs(root: &Path) -> Vec<PathBuf> {
    SessionStore::open(root).unwrap().list().unwrap().into_iter().map(|s| s.dir).collect()
}

/// Item 2: an import stopped by a signal part-way leaves nothing in the store, and the same
/// file then imports (it is not refused as a duplicate of the half session).
#[test]
fn an_import_stopped_by_a_signal_leaves_no_half_session_and_the_file_imports_again() {
    let files = tempfile::tempdir().unwrap();
    let root = tempfile::tempdir().unwrap();
    let store = SessionStore::open(root.path()).unwrap();
    let file = lab_file(files.path(), "p1_static_resting.csv", 9000);
    let interrupt = orthotact::signals::Interrupt::default();
    interrupt.raise(orthotact::signals::SIGTERM);
    let opts = ImportOptions { interrupt: Some(interrupt), ..ImportOptions::new("P1") };
    let err = import_myhand(&store, std::slice::from_ref(&file), &opts).unwrap_err();
    let text = format!("{err:#}");
    assert!(text.contains("SIGTERM") && text.contains("nothing was imported"), "{text}");
    assert!(session_dirs(root.path()).is_empty(), "no session is left");
    let staging = root.path().join(".staging");
    assert_eq!(std::fs::read_dir(&staging).unwrap().count(), 0, "the staging folder is emptied");
    import_myhand(&store, &[file], &ImportOptions::new("P1")).expect("the same file imports after the stop");
    assert_eq!(session_dirs(root.path()).len(), 1);
}

/// Copies a folder in this process: a child process forked while another test drops a writer
/// would hold that writer's session.lock for a moment, and the kill drill would see it live.
fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), target).unwrap();
        }
    }
}

/// Item 2: what a SIGKILL left in `.staging` is never listed or read as a session, and the
/// next import removes it.
#[test]
fn a_staged_import_left_by_a_kill_is_never_listed_and_is_cleaned_by_the_next_import() {
    let files = tempfile::tempdir().unwrap();
    let root = tempfile::tempdir().unwrap();
    let store = SessionStore::open(root.path()).unwrap();
    let file = lab_file(files.path(), "p1_static_resting.csv", 600);
    import_myhand(&store, std::slice::from_ref(&file), &ImportOptions::new("P1")).unwrap();
    // What a kill mid-import leaves: a whole-looking session folder under .staging, its lock free.
    let stale = root.path().join(".staging/P1_2026-09-13_99_1");
    std::fs::create_dir_all(stale.parent().unwrap()).unwrap();
    let published = session_dirs(root.path()).remove(0);
    copy_dir(&published, &stale);
    assert_eq!(session_dirs(root.path()).len(), 1, "the staged copy is not a session of the store");
    let other = lab_file(files.path(), "p1_static_hanging.csv", 700);
    import_myhand(&store, &[other], &ImportOptions::new("P1")).unwrap();
    assert!(!stale.exists(), "the stale staged folder is removed");
    // And it never counted as a duplicate: the first file is known once, by its real session.
    let err = import_myhand(&store, &[file], &ImportOptions::new("P1")).unwrap_err();
    assert!(format!("{err:#}").contains(&format!("in P1/{}", published.file_name().unwrap().to_string_lossy())));
}

/// Item 4: two imports of one file at once: exactly one lands, the other is refused.
#[test]
fn concurrent_imports_of_one_file_land_once() {
    let files = tempfile::tempdir().unwrap();
    let file = lab_file(files.path(), "p1_static_resting.csv", 3000);
    for _ in 0..4 {
        let root = tempfile::tempdir().unwrap();
        let barrier = std::sync::Barrier::new(2);
        let results: Vec<anyhow::Result<_>> = std::thread::scope(|s| {
            let handles: Vec<_> = (0..2)
                .map(|_| {
                    s.spawn(|| {
                        let store = SessionStore::open(root.path()).unwrap();
                        barrier.wait();
                        import_myhand(&store, std::slice::from_ref(&file), &ImportOptions::new("P1"))
                    })
                })
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        let landed = results.iter().filter(|r| r.is_ok()).count();
        assert_eq!(
            landed,
            1,
            "{:?}",
            results.iter().map(|r| r.as_ref().err().map(|e| format!("{e:#}"))).collect::<Vec<_>>()
        );
        let refused = results.iter().find_map(|r| r.as_ref().err()).unwrap();
        assert!(format!("{refused:#}").contains("was imported before"), "{refused:#}");
        assert_eq!(session_dirs(root.path()).len(), 1);
    }
}

/// Item 3: a live session whose session.json is damaged yet says completed is never recovered.
#[test]
fn recover_refuses_a_live_session_whatever_its_session_json_says() {
    let lib = Library::load(None).unwrap();
    let root = tempfile::tempdir().unwrap();
    let store = SessionStore::open(root.path()).unwrap();
    let mut w = store.create(meta(&lib), "2026-12-13", SyncPolicy::default()).unwrap();
    start(&mut w, 1, 1, true, 0);
    for i in 0..50u64 {
        w.write_sample(&row(0, i * SEC / 100)).unwrap();
    }
    w.sync().unwrap();
    let dir = w.dir().to_path_buf();
    let path = dir.join("session.json");
    let text = std::fs::read_to_string(&path).unwrap();
    let damaged =
        text.replace("\"status\": \"running\"", "\"status\": \"completed\"").replace("\"seed\": 1", "\"seed\": -1");
    std::fs::write(&path, &damaged).unwrap();
    let info = SessionStore::load(&dir).unwrap();
    assert!(info.damaged.is_some() && info.meta.status == SessionStatus::Completed, "{:?}", info.damaged);
    let err = recover(&dir).unwrap_err();
    assert!(format!("{err:#}").contains("live process"), "{err:#}");
    assert!(dir.join("recordings/arm-on-table_motor-off_1.csv.partial").exists(), "the live file is untouched");
    assert_eq!(std::fs::read_to_string(&path).unwrap(), damaged);
    assert!(!dir.join("session.json.damaged").exists());
    drop(w);
}

/// Item 5: a recovery that renamed the file and then failed (the disk full as it wrote
/// session.json) is finished by the next one from the log: the start, attempt and training
/// flag the log gives, not 0.
#[test]
fn recover_after_a_failed_recover_takes_the_recordings_facts_from_the_log() {
    let lib = Library::load(None).unwrap();
    let root = tempfile::tempdir().unwrap();
    let store = SessionStore::open(root.path()).unwrap();
    let mut w = store.create(meta(&lib), "2026-12-13", SyncPolicy::default()).unwrap();
    start(&mut w, 1, 2, true, 30 * SEC);
    for i in 0..120u64 {
        w.write_sample(&row(0, 30 * SEC + i * SEC / 100)).unwrap();
    }
    w.sync().unwrap();
    let dir = w.dir().to_path_buf();
    drop(w);
    let recordings = dir.join("recordings");
    // What the failed recovery did before it failed.
    std::fs::rename(
        recordings.join("arm-on-table_motor-off_1.csv.partial"),
        recordings.join("arm-on-table_motor-off_1.csv"),
    )
    .unwrap();
    recover(&dir).unwrap();
    let info = SessionStore::load(&dir).unwrap();
    let r = &info.meta.recordings[0];
    assert_eq!((r.outcome, r.attempt, r.training, r.samples), (EntryOutcome::Recovered, 2, true, 120));
    assert!((r.started_s - 30.0).abs() < 1e-9, "{}", r.started_s);
    assert_eq!(info.meta.status, SessionStatus::Interrupted);
}

/// Item 5: a completed session whose session.json was cut short is rebuilt from its intact
/// log: each recording as it ended (completed, training), the session completed.
#[test]
fn a_completed_session_with_a_truncated_session_json_is_rebuilt_from_its_log() {
    let lib = Library::load(None).unwrap();
    let root = tempfile::tempdir().unwrap();
    let store = SessionStore::open(root.path()).unwrap();
    let mut w = store.create(meta(&lib), "2026-12-13", SyncPolicy::default()).unwrap();
    start(&mut w, 1, 1, true, 0);
    let end = complete(&mut w, 1, 1, 0);
    start(&mut w, 2, 1, false, end + SEC);
    let end = complete(&mut w, 2, 1, end + SEC);
    w.log(end, 1_781_000_100_000_000_000, SessionEvent::SessionFinished { aborted: false }).unwrap();
    let dir = w.dir().to_path_buf();
    w.close(SessionStatus::Completed, end, "2026-12-13T10:05:00Z".into()).unwrap();
    let path = dir.join("session.json");
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() / 3]).unwrap();
    recover(&dir).unwrap();
    let info = SessionStore::load(&dir).unwrap();
    assert_eq!(info.meta.status, SessionStatus::Completed, "the log says the session finished");
    let got: Vec<_> = info.meta.recordings.iter().map(|r| (r.k, r.outcome, r.training, r.attempt)).collect();
    assert_eq!(got, [(1, EntryOutcome::Completed, true, 1), (2, EntryOutcome::Completed, false, 1)]);
    assert!((info.meta.recordings[1].started_s - 4.0).abs() < 1e-9);
    assert!((info.meta.recordings[1].ended_s - 7.0).abs() < 1e-9);
    let log = EventLog::read(&dir).unwrap();
    assert!(log.events.iter().any(|e| matches!(e.event, SessionEvent::Recovered { .. })));
}

/// Item 6: extra column names that need quoting (a comma, a newline, a quote) are written
/// quoted and read back as themselves, by the reader and by recovery.
#[test]
fn extra_column_names_are_quoted_and_read_back_as_written() {
    let lib = Library::load(None).unwrap();
    let root = tempfile::tempdir().unwrap();
    let store = SessionStore::open(root.path()).unwrap();
    let mut w = store.create(meta(&lib), "2026-12-13", SyncPolicy::default()).unwrap();
    let names = vec!["force, N".to_owned(), "two\nlines".to_owned(), "say \"hi\"".to_owned()];
    let info = RecordingInfo { extra_columns: names.clone(), ..Default::default() };
    w.begin_recording_with(id(1), 1, true, 0, false, info).unwrap();
    for i in 0..40u64 {
        w.write_sample_with(&row(1, i * SEC / 100), &[Some(1.5), None, Some(i as f64)]).unwrap();
    }
    w.sync().unwrap();
    let dir = w.dir().to_path_buf();
    drop(w);
    let partial = dir.join("recordings/arm-on-table_motor-off_1.csv.partial");
    let rec = Recording::read(&partial).unwrap();
    assert_eq!(rec.extra_columns, names);
    assert_eq!(rec.samples.len(), 40);
    let report = recover(&dir).unwrap();
    assert_eq!(report.samples_kept, 40, "recovery reads the quoted header's column count");
    let rec = Recording::read(&dir.join("recordings/arm-on-table_motor-off_1.csv")).unwrap();
    assert_eq!((rec.extra_columns.clone(), rec.samples.len()), (names, 40));
}

/// Item 6: a known column named twice is refused with both places, not read as whichever.
#[test]
fn a_duplicated_known_column_is_refused_naming_it() {
    let text = "gt,gt,time_elapsed,emg0,emg1,emg2,emg3,emg4,emg5,emg6,emg7\n1,5,0.0,1,1,1,1,1,1,1,1\n";
    let err = Recording::parse(text).unwrap_err();
    let msg = format!("{err:#}");
    assert!(msg.contains("line 1") && msg.contains("`gt` appears twice") && msg.contains("columns 1 and 2"), "{msg}");
}

/// Item 1's drill: a kill at every sample of a recording's first two seconds (a kill between two
/// samples finds the same bytes on disk), with a flush every 250 ms. Every time, recovery keeps
/// the flushed rows, lists a header-only file as empty, and the session exports: the completed
/// recording always, the killed one when a flush reached the disk.
#[test]
fn a_kill_at_every_sample_of_a_recordings_first_two_seconds_leaves_the_session_exportable() {
    let lib = Library::load(None).unwrap();
    let root = tempfile::tempdir().unwrap();
    let store = SessionStore::open(root.path()).unwrap();
    for killed_after in 0..=200u64 {
        let mut w = store.create(meta(&lib), "2026-12-13", SyncPolicy::default()).unwrap();
        start(&mut w, 1, 1, true, 0);
        let end = complete(&mut w, 1, 1, 0);
        start(&mut w, 2, 1, true, end + SEC);
        let partial = w.dir().join("recordings/arm-on-table_motor-off_2.csv.partial");
        let mut on_disk = std::fs::metadata(&partial).unwrap().len();
        let mut flushed = 0;
        for i in 0..killed_after {
            w.write_sample(&row((i / 100) as u8, end + SEC + i * SEC / 100)).unwrap();
            if (i + 1) % 25 == 0 {
                w.sync().unwrap();
                on_disk = std::fs::metadata(&partial).unwrap().len();
                flushed = i + 1;
            }
        }
        let dir = w.dir().to_path_buf();
        drop(w);
        // What the kill left: the bytes of the last flush, the rest of a row perhaps.
        let f = std::fs::OpenOptions::new().write(true).open(&partial).unwrap();
        f.set_len(on_disk + if killed_after % 2 == 1 { 7 } else { 0 }).unwrap();
        drop(f);
        let report = recover(&dir).unwrap();
        assert_eq!(report.samples_kept, flushed, "killed after {killed_after}");
        let exported = export(&dir, &root.path().join(format!("exports/export-{killed_after}")))
            .unwrap_or_else(|e| panic!("killed after {killed_after} samples: {e:#}"));
        let csvs = exported.files.iter().filter(|f| f.path.extension().is_some_and(|e| e == "csv")).count();
        assert_eq!((csvs, exported.skipped.len()), if flushed == 0 { (1, 1) } else { (2, 0) }, "{killed_after}");
    }
}

/// Issue 35, item 11: a measured rate outside 1–10,000 Hz (stamps that crawl or race) is
/// refused naming the file, nothing is written, and `--rate` imports it at the rate given.
#[test]
fn an_odd_measured_rate_is_refused_unless_the_rate_is_given() {
    let files = tempfile::tempdir().unwrap();
    let root = tempfile::tempdir().unwrap();
    let store = SessionStore::open(root.path()).unwrap();
    let text = common::lab::newer_layout_file(common::lab::NEWER_HEADERS[0], 600, 1_757_000_000_000_000_000, 2);
    let column = common::lab::column(&text, "emg_timer_stamp");
    for (name, ns_per_sample) in [("p1_static_resting.csv", 10_000_000_000i64), ("p1_static_hanging.csv", 1_001)] {
        let odd = common::lab::rewrite_rows(&text, |i, cells| {
            cells[column] = (1_757_000_000_000_000_000i64 + i as i64 * ns_per_sample).to_string();
        });
        let path = files.path().join(name);
        std::fs::write(&path, odd).unwrap();
        let before = session_dirs(root.path()).len();
        let err = import_myhand(&store, std::slice::from_ref(&path), &ImportOptions::new("P1")).unwrap_err();
        let text = format!("{err:#}");
        assert!(text.contains(name) && text.contains("is outside 1–10000 Hz") && text.contains("--rate"), "{text}");
        assert_eq!(session_dirs(root.path()).len(), before, "nothing is written");
        let opts = ImportOptions { declared_rate_hz: Some(200.0), ..ImportOptions::new("P1") };
        let report = import_myhand(&store, &[path], &opts).unwrap();
        assert_eq!(report.recordings[0].entry.info.rate_hz, Some(200.0), "{name}");
    }
}

/// Issue 35, item 7: a FIFO named like a recording and a link to /dev/zero are refused at once
/// (no hang, no memory growth), naming the file; so is a config file that is a FIFO.
#[test]
#[allow(unsafe_code)] // mkfifo: no child process here (see `copy_dir`)
fn fifos_and_devices_are_refused_without_reading_them() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("p1_static_resting.csv");
    let c_path = std::ffi::CString::new(fifo.as_os_str().as_encoded_bytes()).unwrap();
    // SAFETY: a valid NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c_path.as_ptr(), 0o600) }, 0);
    let zero = dir.path().join("obs.npy");
    std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();

    let root = tempfile::tempdir().unwrap();
    let store = SessionStore::open(root.path()).unwrap();
    let err = import_myhand(&store, std::slice::from_ref(&fifo), &ImportOptions::new("P1")).unwrap_err();
    assert!(format!("{err:#}").contains("p1_static_resting.csv: a FIFO, not a regular file"), "{err:#}");
    assert!(session_dirs(root.path()).is_empty());
    let err = orthotact::session::Recording::read(&fifo).unwrap_err();
    assert!(format!("{err:#}").contains("a FIFO"), "{err:#}");
    for path in [&zero, &fifo] {
        let err = orthotact::files::read_regular(path, 1 << 20).unwrap_err();
        assert!(format!("{err:#}").contains("not a regular file"), "{err:#}");
    }
    let protocol = dir.path().join("p.toml");
    let c_path = std::ffi::CString::new(protocol.as_os_str().as_encoded_bytes()).unwrap();
    // SAFETY: as above.
    assert_eq!(unsafe { libc::mkfifo(c_path.as_ptr(), 0o600) }, 0);
    let err = orthotact::config::parse_file::<orthotact::protocol::Protocol>(&protocol).unwrap_err();
    assert!(format!("{err:#}").contains("p.toml: a FIFO"), "{err:#}");
}

/// `read_regular` stops at its bound however long the file is.
#[test]
fn a_bounded_read_refuses_a_file_past_its_bound() {
    let dir = tempfile::tempdir().unwrap();
    let big = dir.path().join("big.csv");
    std::fs::write(&big, vec![b'1'; 4097]).unwrap();
    let err = orthotact::files::read_regular(&big, 4096).unwrap_err();
    assert!(format!("{err:#}").contains("more than the 4096"), "{err:#}");
    assert_eq!(orthotact::files::read_regular(&big, 4097).unwrap().len(), 4097);
}
