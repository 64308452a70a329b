use super::*;
use crate::config::Library;
use crate::protocol::{Condition, RecordingId, RecordingOutcome};
use crate::vocab::is_valid_pseudonym;
use std::io::Write;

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
        virtual_clock: true,
        started_at: "2026-12-13T10:00:00Z".into(),
    })
}

fn row(label: u8, t: u64) -> SampleRow {
    SampleRow {
        label,
        task: "relax",
        t,
        unix_nanos: 0,
        motor_position: 0.0,
        emg: [1.0; 8],
        ipsilateral: None,
        stamp_ns: None,
    }
}

const ID: RecordingId = RecordingId { stage: 0, condition: Condition::ARM_ON_TABLE_MOTOR_OFF, k: 1, iteration: 0 };

#[test]
fn sessions_are_numbered_per_day_and_never_overwritten() {
    let lib = Library::load(None).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let store = SessionStore::open(dir.path()).unwrap();
    let a = store.create(meta(&lib), "2026-12-13", SyncPolicy::default()).unwrap();
    let b = store.create(meta(&lib), "2026-12-13", SyncPolicy::default()).unwrap();
    let c = store.create(meta(&lib), "2026-12-14", SyncPolicy::default()).unwrap();
    assert_eq!(a.meta().id, "S1/2026-12-13_1");
    assert_eq!(b.meta().id, "S1/2026-12-13_2");
    assert_eq!(c.meta().id, "S1/2026-12-14_1");
    assert_eq!(fsutil::mode(a.dir()).unwrap(), 0o700);
    assert_eq!(fsutil::mode(&a.dir().join("session.json")).unwrap(), 0o600);
    assert_eq!(fsutil::mode(&a.dir().join("events.jsonl")).unwrap(), 0o600);
    assert_eq!(fsutil::mode(&dir.path().join("S1")).unwrap(), 0o700);
}

#[test]
fn names_that_are_not_pseudonyms_are_refused() {
    assert!(is_valid_pseudonym("S1") && is_valid_pseudonym("sub-07_b"));
    for bad in ["", "../S1", "Jane Doe", "a/b", &"x".repeat(33)] {
        assert!(!is_valid_pseudonym(bad), "{bad:?}");
    }
    let lib = Library::load(None).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut m = meta(&lib);
    m.subject = "../../etc".into();
    assert!(SessionStore::open(dir.path()).unwrap().create(m, "2026-12-13", SyncPolicy::default()).is_err());
}

#[test]
fn a_completed_recording_is_renamed_and_listed_with_its_label_counts() {
    let lib = Library::load(None).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let store = SessionStore::open(dir.path()).unwrap();
    let mut w = store.create(meta(&lib), "2026-12-13", SyncPolicy::default()).unwrap();
    w.begin_recording(ID, 1, true, 0, false).unwrap();
    for i in 0..10u64 {
        w.write_sample(&row((i % 3) as u8, i * 10_000_000)).unwrap();
    }
    let e = w.end_recording(RecordingOutcome::Completed, 100_000_000).unwrap().unwrap();
    assert_eq!(
        (e.file.as_str(), e.samples, e.samples_per_label.as_slice()),
        ("recordings/arm-on-table_motor-off_1.csv", 10, &[4, 3, 3][..])
    );
    let csv = std::fs::read_to_string(w.dir().join(&e.file)).unwrap();
    assert_eq!(csv.lines().next(), Some(CSV_HEADER));
    assert_eq!(csv.lines().count(), 11);
    assert_eq!(fsutil::mode(&w.dir().join(&e.file)).unwrap(), 0o600);
    // A second attempt of the same recording that is discarded lands beside, not on top.
    w.begin_recording(ID, 2, true, 0, false).unwrap();
    let d = w.end_recording(RecordingOutcome::Discarded, 0).unwrap().unwrap();
    assert_eq!(d.file, "recordings/discarded/arm-on-table_motor-off_1_attempt2.csv");
    let dirpath = w.dir().to_path_buf();
    let m = w.close(SessionStatus::Completed, 0, "2026-12-13T10:05:00Z".into()).unwrap();
    assert_eq!(m.recordings.len(), 2);
    assert_eq!(
        m.saved_summary(),
        "1 recording saved in recordings/; 1 discarded or aborted attempt kept in recordings/discarded/"
    );
    let only_aside = SessionMeta { recordings: m.recordings[1..].to_vec(), ..m.clone() };
    assert!(only_aside.saved_summary().starts_with("no recording saved;"), "{}", only_aside.saved_summary());
    let info = SessionStore::load(&dirpath).unwrap();
    assert_eq!((info.meta.status, info.crashed), (SessionStatus::Completed, false));
}

#[test]
fn a_live_session_is_not_mistaken_for_a_crashed_one() {
    let lib = Library::load(None).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let store = SessionStore::open(dir.path()).unwrap();
    let w = store.create(meta(&lib), "2026-12-13", SyncPolicy::default()).unwrap();
    let info = SessionStore::load(w.dir()).unwrap();
    assert!(!info.crashed, "its writer holds the lock");
    let err = recover(w.dir()).unwrap_err();
    assert!(err.to_string().contains("still being recorded"), "{err}");
}

#[test]
fn recovery_keeps_complete_rows_and_drops_a_half_written_one() {
    let lib = Library::load(None).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let store = SessionStore::open(dir.path()).unwrap();
    let mut w = store.create(meta(&lib), "2026-12-13", SyncPolicy::default()).unwrap();
    w.begin_recording(ID, 1, true, 0, false).unwrap();
    for i in 0..25u64 {
        w.write_sample(&row(1, i)).unwrap();
    }
    w.sync().unwrap();
    let session = w.dir().to_path_buf();
    drop(w); // the process "dies": the lock goes with it, session.json still says running
    let partial = session.join("recordings/arm-on-table_motor-off_1.csv.partial");
    std::fs::OpenOptions::new().append(true).open(&partial).unwrap().write_all(b"1,0.25000,2026121").unwrap();
    std::fs::OpenOptions::new()
        .append(true)
        .open(session.join("events.jsonl"))
        .unwrap()
        .write_all(b"{\"t\":1.0,\"ev")
        .unwrap();

    let crashed = store.crashed().unwrap();
    assert_eq!(crashed.len(), 1);
    assert_eq!(crashed[0].status_name(), "interrupted (not recovered)");
    let report = recover(&session).unwrap();
    assert_eq!(report.samples_kept, 25);
    assert_eq!(report.bytes_dropped, 17 + 12);
    assert!(!partial.exists());
    let csv = std::fs::read_to_string(session.join("recordings/arm-on-table_motor-off_1.csv")).unwrap();
    assert_eq!(csv.lines().count(), 26);
    for line in std::fs::read_to_string(session.join("events.jsonl")).unwrap().lines() {
        serde_json::from_str::<serde_json::Value>(line).expect("every event line is whole JSON");
    }
    let info = SessionStore::load(&session).unwrap();
    assert_eq!(info.meta.status, SessionStatus::Interrupted);
    assert!(!info.crashed);
    let rec = info.meta.recovery.unwrap();
    assert_eq!((rec.samples_kept, rec.recordings.len()), (25, 1));
    assert_eq!(info.meta.recordings[0].outcome, EntryOutcome::Recovered);
    assert!(recover(&session).unwrap_err().to_string().contains("needs no recovery"));
}

#[test]
fn recovery_adopts_a_finished_recording_the_manifest_missed() {
    let lib = Library::load(None).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let store = SessionStore::open(dir.path()).unwrap();
    let w = store.create(meta(&lib), "2026-12-13", SyncPolicy::default()).unwrap();
    let session = w.dir().to_path_buf();
    drop(w);
    // The crash came after the rename, before session.json was rewritten.
    let csv =
        format!("{CSV_HEADER}\n0,0.0,0,relax,0.0,1,1,1,1,1,1,1,1,0,0\n1,0.01,0,open,0.0,1,1,1,1,1,1,1,1,1,10000000\n");
    std::fs::write(session.join("recordings/arm-on-table_motor-on_2.csv"), csv).unwrap();
    let report = recover(&session).unwrap();
    assert_eq!(report.samples_kept, 2);
    let info = SessionStore::load(&session).unwrap();
    let entry = &info.meta.recordings[0];
    assert_eq!(
        (entry.file.as_str(), entry.condition, entry.k),
        ("recordings/arm-on-table_motor-on_2.csv", Condition::ARM_ON_TABLE_MOTOR_ON, 2)
    );
}

#[test]
fn recovery_counts_the_columns_of_a_recording_with_sensors() {
    let lib = Library::load(None).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let store = SessionStore::open(dir.path()).unwrap();
    let mut w = store.create(meta(&lib), "2026-12-13", SyncPolicy::default()).unwrap();
    w.begin_recording(ID, 1, true, 0, true).unwrap();
    let sensors = crate::vocab::Ipsilateral { pressure: [100.0, 80.0], imu_roll: -3.5, shoulder_tension: 12.0 };
    for i in 0..10u64 {
        w.write_sample(&SampleRow { ipsilateral: Some(sensors), ..row(2, i) }).unwrap();
    }
    w.sync().unwrap();
    let session = w.dir().to_path_buf();
    drop(w);
    let partial = session.join("recordings/arm-on-table_motor-off_1.csv.partial");
    std::fs::OpenOptions::new().append(true).open(&partial).unwrap().write_all(b"2,0.1,0,close,0.0,1,1").unwrap();
    assert_eq!(recover(&session).unwrap().samples_kept, 10, "19-column rows are whole rows");
    let rec = Recording::read(&session.join("recordings/arm-on-table_motor-off_1.csv")).unwrap();
    assert_eq!(rec.samples[9].ipsilateral, Some(sensors));
}

#[test]
fn a_folder_at_the_top_of_the_numbering_is_an_error_not_a_wrap() {
    let lib = Library::load(None).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let store = SessionStore::open(dir.path()).unwrap();
    std::fs::create_dir_all(dir.path().join("S1/2026-12-13_4294967295")).unwrap();
    let err = store.create(meta(&lib), "2026-12-13", SyncPolicy::default()).err().expect("refused");
    assert!(err.to_string().contains("2026-12-13_4294967295"), "{err}");
    // Another day is unaffected.
    assert_eq!(store.create(meta(&lib), "2026-12-14", SyncPolicy::default()).unwrap().meta().id, "S1/2026-12-14_1");
}

/// A completed session with one recording whose session.json is then damaged (`null` where a
/// number belongs, as a NaN in a profile used to write it).
fn damaged_session(store: &SessionStore, lib: &Library) -> std::path::PathBuf {
    let mut w = store.create(meta(lib), "2026-12-13", SyncPolicy::default()).unwrap();
    w.begin_recording(ID, 1, true, 0, false).unwrap();
    for i in 0..10u64 {
        w.write_sample(&row((i % 3) as u8, i * 10_000_000)).unwrap();
    }
    w.end_recording(RecordingOutcome::Completed, 100_000_000).unwrap();
    let dir = w.dir().to_path_buf();
    w.close(SessionStatus::Completed, 100_000_000, "2026-12-13T10:05:00Z".into()).unwrap();
    let path = dir.join("session.json");
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("\"travel_seconds\": 1.5"), "{text}");
    std::fs::write(&path, text.replace("\"travel_seconds\": 1.5", "\"travel_seconds\": null")).unwrap();
    dir
}

#[test]
fn a_damaged_session_json_is_listed_read_and_recovered_never_hidden() {
    let lib = Library::load(None).unwrap();
    let root = tempfile::tempdir().unwrap();
    let store = SessionStore::open(root.path()).unwrap();
    let dir = damaged_session(&store, &lib);
    let list = store.list().unwrap();
    assert_eq!(list.len(), 1, "listed, not hidden");
    let info = &list[0];
    assert!(info.damaged.as_deref().is_some_and(|w| w.contains("session.json")), "{:?}", info.damaged);
    assert_eq!(info.status_name(), "damaged session.json");
    // What is readable is read: the id, the subject, the status, the recording.
    assert_eq!((info.meta.id.as_str(), info.meta.subject.as_str()), ("S1/2026-12-13_1", "S1"));
    assert_eq!(info.meta.status, SessionStatus::Completed);
    assert_eq!(info.meta.recordings.len(), 1);
    assert_eq!(info.meta.protocol_name, "abbreviated");
    // Recovery rewrites it readable and keeps the original.
    let original = std::fs::read(dir.join("session.json")).unwrap();
    let report = recover(&dir).unwrap();
    assert_eq!(report.recordings.len(), 0, "the listed recording needs no adoption");
    assert_eq!(std::fs::read(dir.join("session.json.damaged")).unwrap(), original);
    let info = SessionStore::load(&dir).unwrap();
    assert_eq!((info.damaged.as_deref(), info.meta.status), (None, SessionStatus::Completed));
    assert_eq!(info.meta.recordings.len(), 1);
}

#[test]
fn a_session_json_that_is_not_json_still_lists_from_its_folder_and_recovers_its_recordings() {
    let lib = Library::load(None).unwrap();
    let root = tempfile::tempdir().unwrap();
    let store = SessionStore::open(root.path()).unwrap();
    let dir = damaged_session(&store, &lib);
    std::fs::write(dir.join("session.json"), b"{\"format\": 1, \"id\": \"S1/2026-12-13_1\", \"subj").unwrap();
    let info = SessionStore::load(&dir).unwrap();
    assert!(info.damaged.is_some());
    assert_eq!((info.meta.subject.as_str(), info.meta.id.as_str()), ("S1", "S1/2026-12-13_1"));
    assert!(info.crashed, "an unreadable status is offered for recovery");
    let report = recover(&dir).unwrap();
    assert_eq!(report.samples_kept, 10, "the recording on disk is adopted");
    let info = SessionStore::load(&dir).unwrap();
    assert_eq!((info.damaged.as_deref(), info.meta.status), (None, SessionStatus::Interrupted));
    assert_eq!(info.meta.recordings[0].outcome, EntryOutcome::Recovered);
}

#[test]
fn recovery_dates_the_end_by_the_last_sample_and_adopts_discarded_attempts_as_discarded() {
    let lib = Library::load(None).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let store = SessionStore::open(dir.path()).unwrap();
    let mut w = store.create(meta(&lib), "2026-12-13", SyncPolicy::default()).unwrap();
    w.begin_recording(ID, 1, true, 0, false).unwrap();
    let unix0 = 1_781_000_000_000_000_000i128; // 2026-06-09
    for i in 0..20u64 {
        let t = i * 10_000_000;
        w.write_sample(&SampleRow { unix_nanos: unix0 + t as i128, ..row(0, t) }).unwrap();
    }
    w.sync().unwrap();
    let session = w.dir().to_path_buf();
    drop(w);
    let attempt = format!("{CSV_HEADER}\n0,0.0,0,relax,0.0,1,1,1,1,1,1,1,1,0,0\n");
    std::fs::create_dir_all(session.join("recordings/discarded")).unwrap();
    std::fs::write(session.join("recordings/discarded/arm-on-table_motor-off_1_attempt1.csv"), attempt).unwrap();
    recover(&session).unwrap();
    let info = SessionStore::load(&session).unwrap();
    assert_eq!(info.meta.ended_at.as_deref(), Some(rfc3339(unix0 + 190_000_000).as_str()), "the last row's time");
    let outcomes: Vec<_> = info.meta.recordings.iter().map(|r| (r.file.as_str(), r.outcome)).collect();
    assert_eq!(
        outcomes,
        [
            ("recordings/arm-on-table_motor-off_1.csv", EntryOutcome::Recovered),
            ("recordings/discarded/arm-on-table_motor-off_1_attempt1.csv", EntryOutcome::Discarded)
        ]
    );
}

#[test]
fn a_store_error_names_the_folder_it_could_not_make() {
    let lib = Library::load(None).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let store = SessionStore::open(dir.path()).unwrap();
    std::fs::write(dir.path().join("S1"), b"a file where the subject's folder goes").unwrap();
    let err = store.create(meta(&lib), "2026-12-13", SyncPolicy::default()).err().expect("refused");
    let text = format!("{err:#}");
    assert!(text.contains(&dir.path().join("S1").display().to_string()), "{text}");
}

#[test]
fn recovered_recordings_are_exported() {
    let lib = Library::load(None).unwrap();
    let root = tempfile::tempdir().unwrap();
    let store = SessionStore::open(root.path()).unwrap();
    let mut w = store.create(meta(&lib), "2026-12-13", SyncPolicy::default()).unwrap();
    w.begin_recording(ID, 1, true, 0, false).unwrap();
    for i in 0..30u64 {
        w.write_sample(&row((i / 10) as u8, i * 10_000_000)).unwrap();
    }
    w.sync().unwrap();
    let session = w.dir().to_path_buf();
    drop(w);
    recover(&session).unwrap();
    let elsewhere = tempfile::tempdir().unwrap();
    let out = elsewhere.path().join("export");
    let opts = export::ExportOptions { format: export::ExportFormat::Myhand, out, anonymize: false, force: false };
    let report = export::export_session(&session, &opts).unwrap();
    assert_eq!(report.files.len(), 1, "the recovered recording is exported");
    let text = std::fs::read_to_string(&report.files[0].path).unwrap();
    assert_eq!(text.lines().count(), 31);
}
