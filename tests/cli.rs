//! Integration tests of the command line: protocols, profiles, headless sessions and the session
//! store, run through the real `orthotact` binary.
//!
//! Every test runs in its own sandbox: a temporary data dir, config dir and HOME, with the
//! environment variables that could point at the user's real folders removed.

use assert_cmd::Command;
use predicates::prelude::*;
use serde::Deserialize;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::time::Duration;
use tempfile::TempDir;

const CSV_HEADER: &str = "gt,time_elapsed,current_time,current_task,motor_position,emg0,emg1,emg2,emg3,emg4,emg5,emg6,emg7,seq,emg_timer_stamp";

// ---------------------------------------------------------------------------------------------
// Sandbox and helpers
// ---------------------------------------------------------------------------------------------

struct Sandbox {
    root: TempDir,
    data: PathBuf,
    config: PathBuf,
    home: PathBuf,
}

impl Sandbox {
    fn new() -> Sandbox {
        let root = tempfile::tempdir().expect("temp dir");
        // The data dir is left for the program to create (so its mode is the program's choice).
        let data = root.path().join("data");
        let config = root.path().join("config");
        let home = root.path().join("home");
        std::fs::create_dir_all(&config).unwrap();
        std::fs::create_dir_all(&home).unwrap();
        Sandbox { root, data, config, home }
    }

    fn cmd(&self) -> Command {
        let mut c = Command::cargo_bin("orthotact").expect("orthotact binary");
        c.arg("--data-dir")
            .arg(&self.data)
            .arg("--config-dir")
            .arg(&self.config)
            .env("HOME", &self.home)
            .env_remove("ORTHOTACT_DATA")
            .env_remove("ORTHOTACT_CONFIG")
            .env_remove("ORTHOTACT_LOG")
            .env_remove("XDG_CONFIG_HOME")
            .env_remove("XDG_DATA_HOME")
            // Ends a hung command. The slowest here (`chatemg evaluate`, a debug build) takes
            // about 10 s alone and over a minute beside other work on 2 cores.
            .timeout(Duration::from_secs(300));
        c
    }

    /// Writes a file under the sandbox root and returns its path.
    fn write(&self, rel: &str, text: &str) -> PathBuf {
        let path = self.root.path().join(rel);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, text).unwrap();
        path
    }

    /// Runs `headless --report json` and parses the report.
    fn headless(&self, protocol: &str, seed: u64, script: Option<&Path>) -> Report {
        let mut c = self.cmd();
        c.args(["headless", "--protocol", protocol, "--subject", "S1", "--seed"])
            .arg(seed.to_string())
            .args(["--report", "json"]);
        if let Some(s) = script {
            c.arg("--script").arg(s);
        }
        // 0 completed, 3 aborted (the session is saved either way).
        let out = c.output().unwrap();
        assert!(matches!(out.status.code(), Some(0 | 3)), "{}", String::from_utf8_lossy(&out.stderr));
        let text = String::from_utf8(out.stdout).expect("utf-8 report");
        serde_json::from_str(&text).unwrap_or_else(|e| panic!("report is not JSON ({e}):\n{text}"))
    }
}

#[derive(Debug, Deserialize)]
struct Report {
    session: PathBuf,
    session_id: String,
    status: String,
    recordings: Vec<RecordingReport>,
    other_attempts: Vec<RecordingReport>,
    events: u64,
}

#[derive(Debug, Deserialize)]
struct RecordingReport {
    file: String,
    condition: String,
    k: u32,
    outcome: String,
    samples: u64,
    samples_per_label: LabelCounts,
}

#[derive(Debug, Deserialize)]
struct LabelCounts {
    relax: u64,
    open: u64,
    close: u64,
}

fn fixture(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(rel)
}

fn stdout_of(c: &mut Command) -> String {
    let out = c.assert().success().get_output().stdout.clone();
    String::from_utf8(out).unwrap()
}

/// Header and rows of a recording CSV.
fn read_csv(path: &Path) -> (String, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default().to_owned();
    let rows = lines.map(|l| l.split(',').map(str::to_owned).collect()).collect();
    (header, rows)
}

fn read_events(session: &Path) -> Vec<serde_json::Value> {
    let path = session.join("events.jsonl");
    std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
        .lines()
        .enumerate()
        .map(|(i, l)| serde_json::from_str(l).unwrap_or_else(|e| panic!("events.jsonl line {}: {e}: {l}", i + 1)))
        .collect()
}

fn ev_str<'a>(e: &'a serde_json::Value, key: &str) -> &'a str {
    e.get(key).and_then(|v| v.as_str()).unwrap_or("")
}

fn ev_t(e: &serde_json::Value) -> f64 {
    e.get("t").and_then(|v| v.as_f64()).unwrap_or_else(|| panic!("event without a numeric `t`: {e}"))
}

/// The EMG columns (emg0..emg7) of a recording.
fn emg_columns(path: &Path) -> Vec<Vec<String>> {
    let (header, rows) = read_csv(path);
    let cols: Vec<&str> = header.split(',').collect();
    let first = cols.iter().position(|c| *c == "emg0").expect("emg0 column");
    rows.into_iter().map(|r| r[first..first + 8].to_vec()).collect()
}

/// Every file and folder below `dir`, recursively (not `dir` itself).
fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        out.push(path.clone());
        if path.is_dir() {
            walk(&path, out);
        }
    }
}

fn mode(path: &Path) -> u32 {
    std::fs::metadata(path).unwrap().permissions().mode() & 0o777
}

// ---------------------------------------------------------------------------------------------
// protocols
// ---------------------------------------------------------------------------------------------

#[test]
fn protocols_list_shows_the_builtin_protocols() {
    let sb = Sandbox::new();
    let out = stdout_of(sb.cmd().args(["protocols", "list"]));
    for name in ["four-conditions", "abbreviated", "complete"] {
        assert!(
            out.lines().any(|l| l.split_whitespace().next() == Some(name) && l.contains("built-in")),
            "`{name}` missing from protocols list:\n{out}"
        );
    }
}

#[test]
fn protocols_show_prints_the_toml() {
    let sb = Sandbox::new();
    sb.cmd()
        .args(["protocols", "show", "four-conditions"])
        .assert()
        .success()
        .stdout(predicate::str::contains("[[stages]]"))
        .stdout(predicate::str::contains("type = \"collect\""))
        .stdout(predicate::str::contains("recordings_per_condition = 2"))
        .stdout(predicate::str::contains("training_recordings = [1]"));
}

#[test]
fn protocols_validate_accepts_a_good_file() {
    let sb = Sandbox::new();
    let good = fixture("good.toml");
    sb.cmd()
        .args(["protocols", "validate"])
        .arg(&good)
        .assert()
        .success()
        .stdout(predicate::str::contains(good.display().to_string()))
        .stdout(predicate::str::contains("ok"));
}

/// Runs `protocols validate` on an invalid fixture and checks that it fails with
/// `path:LINE:` and the field's name in the message.
fn assert_invalid(name: &str, line: usize, field: &str) -> String {
    let sb = Sandbox::new();
    let path = fixture(&format!("invalid/{name}"));
    let out = sb.cmd().args(["protocols", "validate"]).arg(&path).assert().failure().get_output().clone();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    let location = format!("{}:{line}:", path.display());
    assert!(stderr.contains(&location), "{name}: expected the location `{location}` in:\n{stderr}");
    assert!(stderr.contains(field), "{name}: expected the field `{field}` to be named in:\n{stderr}");
    assert!(!String::from_utf8_lossy(&out.stdout).contains(": ok"), "{name}: an invalid file was reported ok");
    stderr
}

#[test]
fn validate_rejects_a_typo_in_a_stage_field_with_a_hint() {
    let err = assert_invalid("typo_field.toml", 6, "cue_secnds");
    assert!(err.contains("field `cue_secnds`"), "the typo is not named as the field:\n{err}");
    assert!(err.contains("did you mean `cue_seconds`?"), "no suggestion for the typo:\n{err}");
}

#[test]
fn validate_rejects_an_unknown_stage_type() {
    let err = assert_invalid("unknown_stage_type.toml", 8, "type");
    assert!(err.contains("warmup"), "the bad stage type is not named:\n{err}");
}

#[test]
fn validate_rejects_an_unknown_condition() {
    let err = assert_invalid("unknown_condition.toml", 5, "conditions");
    assert!(err.contains("arm-on-tabel/motor-on"), "the bad condition is not named:\n{err}");
}

#[test]
fn validate_rejects_a_value_of_the_wrong_type() {
    let err = assert_invalid("wrong_type.toml", 6, "rounds");
    assert!(err.contains("three"), "the bad value is not shown:\n{err}");
}

#[test]
fn validate_rejects_a_training_recording_that_does_not_exist() {
    let err = assert_invalid("semantic_training.toml", 12, "training_recordings");
    assert!(err.contains("stage 2"), "the stage is not named:\n{err}");
}

#[test]
fn validate_rejects_a_stage_without_conditions() {
    // The collect stage lacking `conditions` is the second stage, whose header is on line 7.
    assert_invalid("missing_conditions.toml", 7, "conditions");
}

/// Files a red-team pass found accepted: each panicked, hung, exhausted memory or was silently
/// misread. Each is now refused at once, at its line, naming its field.
#[test]
fn validate_refuses_non_finite_and_out_of_range_numbers_at_their_line() {
    for (name, line, field, says) in [
        ("rest_infinite.toml", 7, "rest_seconds", "must be finite"),
        ("rest_huge.toml", 7, "rest_seconds", "outside"),
        ("rounds_huge.toml", 6, "rounds", "outside 1..=100"),
        ("iterations_huge.toml", 5, "iterations", "outside 1..=100"),
        ("break_nan.toml", 5, "seconds", "must be finite"),
        ("break_long.toml", 5, "seconds", "outside"),
        ("longer_than_a_day.toml", 3, "stages", "longer than a day"),
        ("version_99.toml", 2, "version", "reads protocol version 1"),
    ] {
        let err = assert_invalid(name, line, field);
        assert!(err.contains(says), "{name}: expected {says:?} in:\n{err}");
    }
}

#[test]
fn validate_points_inside_iterate_blocks_and_inline_tables() {
    let err = assert_invalid("nested_typo.toml", 16, "cue_secnds");
    assert!(err.contains("stage 2 (iterate), first 2 (collect)"), "{err}");
    assert!(err.contains("did you mean `cue_seconds`?"), "{err}");
    let err = assert_invalid("nested_range.toml", 12, "rounds");
    assert!(err.contains("stage 1 (iterate), first 2 (collect)"), "{err}");
    let err = assert_invalid("inline_model.toml", 9, "trees");
    assert!(err.contains("outside 1..=1000") && err.contains("stage 2 (train)"), "{err}");
}

#[test]
fn a_hostile_protocol_is_refused_quickly_and_in_bounded_memory() {
    // rounds = 4294967295 used to hang and iterations = 4e9 to take 3.4 GB: validation now
    // checks the numbers before anything is unrolled. The limit here is a generous bound on
    // what the old code needed, not a timing assertion: a hang would end the test by timeout.
    for name in ["rounds_huge.toml", "iterations_huge.toml", "longer_than_a_day.toml"] {
        let sb = Sandbox::new();
        sb.cmd()
            .args(["protocols", "validate"])
            .arg(fixture(&format!("invalid/{name}")))
            .timeout(std::time::Duration::from_secs(30))
            .assert()
            .failure()
            .code(2);
    }
}

#[test]
fn a_user_protocol_overrides_the_builtin_one_by_name() {
    let sb = Sandbox::new();
    let path = sb.config.join("protocols/abbreviated.toml");
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(
        &path,
        "description = \"lab override of abbreviated\"\n\n[[stages]]\ntype = \"collect\"\nconditions = [\"arm-on-table/motor-off\"]\nrounds = 1\n",
    )
    .unwrap();
    let out = stdout_of(sb.cmd().args(["protocols", "list"]));
    let line = out
        .lines()
        .find(|l| l.split_whitespace().next() == Some("abbreviated"))
        .unwrap_or_else(|| panic!("abbreviated missing:\n{out}"));
    assert!(line.contains(&path.display().to_string()), "origin is not the override's path: {line}");
    assert!(line.contains("lab override of abbreviated"), "{line}");
    assert_eq!(
        out.lines().filter(|l| l.split_whitespace().next() == Some("abbreviated")).count(),
        1,
        "the override must replace the built-in, not sit beside it:\n{out}"
    );
    // The others are still the built-in ones.
    assert!(out.lines().any(|l| l.starts_with("four-conditions") && l.contains("built-in")), "{out}");
    sb.cmd()
        .args(["protocols", "show", "abbreviated"])
        .assert()
        .success()
        .stdout(predicate::str::contains("lab override of abbreviated"));
}

// ---------------------------------------------------------------------------------------------
// profiles
// ---------------------------------------------------------------------------------------------

#[test]
fn profiles_list_shows_subjects_devices_and_robots() {
    let sb = Sandbox::new();
    let out = stdout_of(sb.cmd().args(["profiles", "list"]));
    for (kind, name) in [
        ("subject", "S1"),
        ("subject", "S2"),
        ("subject", "S3"),
        ("subject", "S4"),
        ("subject", "S5"),
        ("subject", "H1"),
        ("devices", "sim"),
        ("robot", "tandem2d-sim"),
    ] {
        assert!(
            out.lines().any(|l| {
                let mut w = l.split_whitespace();
                w.next() == Some(kind) && w.next() == Some(name)
            }),
            "{kind} {name} missing from profiles list:\n{out}"
        );
    }
}

#[test]
fn an_enrolled_subject_is_listed_edited_and_can_have_a_session() {
    let sb = Sandbox::new();
    sb.cmd()
        .args(["subjects", "add", "P07", "--fm-ue", "31", "--affected-side", "left"])
        .assert()
        .success()
        .stdout(predicate::str::contains("enrolled"));
    let file = sb.config.join("profiles/subjects/P07.toml");
    assert_eq!(mode(&file), 0o600);
    let listed = stdout_of(sb.cmd().args(["subjects", "list"]));
    assert!(listed.lines().any(|l| l.starts_with("P07") && l.contains("FM-UE 31/66")), "{listed}");
    sb.cmd().args(["subjects", "edit", "P07", "--mas", "2"]).assert().success();
    assert!(stdout_of(sb.cmd().args(["subjects", "list"])).contains("MAS 2"));
    // No simulation knobs were given: the simulated armband derives them, and a session runs.
    sb.cmd().args(["headless", "--protocol", "abbreviated", "--subject", "P07", "--report", "json"]).assert().success();
    // Names are refused, and so is a second enrolment under a known pseudonym.
    sb.cmd()
        .args(["subjects", "add", "Jane Doe"])
        .assert()
        .failure()
        .stderr(predicate::str::contains("not a pseudonym"));
    sb.cmd().args(["subjects", "add", "P07"]).assert().failure().stderr(predicate::str::contains("subjects edit P07"));
}

#[test]
fn profiles_show_prints_a_subject() {
    let sb = Sandbox::new();
    sb.cmd()
        .args(["profiles", "show", "S1"])
        .assert()
        .success()
        .stdout(predicate::str::contains("# S1"))
        .stdout(predicate::str::contains("id = \"S1\""));
}

#[test]
fn an_unknown_profile_fails_with_a_suggestion() {
    let sb = Sandbox::new();
    sb.cmd()
        .args(["profiles", "show", "S11"])
        .assert()
        .failure()
        .stderr(predicate::str::contains("S11"))
        .stderr(predicate::str::contains("did you mean `S1`?"));
}

#[test]
fn metaemg_refuses_an_ablation_that_does_not_fit_the_scenario() {
    let sb = Sandbox::new();
    sb.cmd()
        .args(["experiment", "metaemg", "--scenario", "session", "--pretraining-subjects", "2"])
        .assert()
        .failure()
        .stderr(predicate::str::contains("ablation of subject adaptation"));
    sb.cmd()
        .args(["experiment", "metaemg", "--support-fraction", "1.5"])
        .assert()
        .failure()
        .stderr(predicate::str::contains("must be in (0, 1]"));
}

// ---------------------------------------------------------------------------------------------
// headless
// ---------------------------------------------------------------------------------------------

/// The label of each cue of a four-conditions recording: relax, open, relax, close × 3, relax.
fn expected_cue_labels() -> Vec<u8> {
    let mut v: Vec<u8> = (0..3).flat_map(|_| [0, 1, 0, 2]).collect();
    v.push(0);
    v
}

#[test]
fn headless_four_conditions_writes_the_lab_format() {
    let sb = Sandbox::new();
    let report = sb.headless("four-conditions", 1, None);
    assert_eq!(report.status, "completed");
    assert_eq!(report.recordings.len(), 8, "{report:#?}");
    assert!(report.other_attempts.is_empty(), "{report:#?}");
    for r in &report.recordings {
        assert_eq!(r.outcome, "completed", "{r:?}");
        assert_eq!(r.samples, 6500, "{r:?}");
        assert_eq!(
            (r.samples_per_label.relax, r.samples_per_label.open, r.samples_per_label.close),
            (3500, 1500, 1500),
            "{r:?}"
        );
    }

    let labels = expected_cue_labels();
    for r in &report.recordings {
        let path = report.session.join(&r.file);
        let (header, rows) = read_csv(&path);
        assert_eq!(header, CSV_HEADER, "{}", path.display());
        assert_eq!(rows.len(), 6500, "{}", path.display());
        for (i, row) in rows.iter().enumerate() {
            assert_eq!(row.len(), 15, "{} row {i}: {row:?}", path.display());
            assert_eq!(
                row[13].parse::<u64>().ok(),
                Some(i as u64),
                "{}: seq is not contiguous at row {i}",
                path.display()
            );
        }
        // Runs of equal `gt`: one per cue period.
        let mut runs: Vec<(u8, usize)> = Vec::new();
        for row in &rows {
            let gt: u8 = row[0].parse().expect("gt is a label");
            match runs.last_mut() {
                Some((g, n)) if *g == gt => *n += 1,
                _ => runs.push((gt, 1)),
            }
        }
        let order: Vec<u8> = runs.iter().map(|(g, _)| *g).collect();
        assert_eq!(order, labels, "{}: cue order", path.display());
        for (i, (_, n)) in runs.iter().enumerate() {
            assert!(n.abs_diff(500) <= 1, "{}: cue {} has {n} rows, expected 500 ± 1", path.display(), i + 1);
        }
    }
    assert!(
        !report.session.join("recordings").read_dir().unwrap().any(|e| e
            .unwrap()
            .file_name()
            .to_string_lossy()
            .ends_with(".partial")),
        "a completed session left .partial files"
    );

    // events.jsonl: motor commands follow open/close cues by the motor delay, only when the
    // condition has the motor on.
    let events = read_events(&report.session);
    let mut segments = 0;
    let mut i = 0;
    while i < events.len() {
        if ev_str(&events[i], "event") != "recording-started" {
            i += 1;
            continue;
        }
        let stem = ev_str(&events[i], "recording").to_owned();
        let end = (i + 1..events.len())
            .find(|&j| ev_str(&events[j], "event") == "recording-ended" && ev_str(&events[j], "recording") == stem)
            .unwrap_or_else(|| panic!("recording {stem} never ended"));
        let segment = &events[i..=end];
        i = end + 1;
        segments += 1;
        let motors: Vec<&serde_json::Value> = segment.iter().filter(|e| ev_str(e, "event") == "motor").collect();
        if stem.contains("motor-on") {
            let mut commanded = 0;
            for (k, e) in segment.iter().enumerate() {
                if ev_str(e, "event") == "cue" {
                    let intent = ev_str(e, "intent");
                    // The motor event this cue caused, if any: before the next cue.
                    let next = segment[k + 1..]
                        .iter()
                        .take_while(|n| ev_str(n, "event") != "cue")
                        .find(|n| ev_str(n, "event") == "motor");
                    match intent {
                        "open" | "close" => {
                            let m = next
                                .unwrap_or_else(|| panic!("{stem}: {intent} cue at {} got no motor event", ev_t(e)));
                            assert_eq!(ev_str(m, "command"), intent, "{stem}: {m}");
                            let dt = ev_t(m) - ev_t(e);
                            assert!(
                                (dt - 1.0).abs() < 0.02,
                                "{stem}: motor {dt} s after the {intent} cue at {}",
                                ev_t(e)
                            );
                            commanded += 1;
                        }
                        "relax" => assert!(
                            next.is_none(),
                            "{stem}: relax cue at {} moved the motor: {}",
                            ev_t(e),
                            next.unwrap()
                        ),
                        other => panic!("{stem}: unknown intent `{other}` in {e}"),
                    }
                }
            }
            assert_eq!(commanded, 6, "{stem}: open/close cues");
            assert_eq!(motors.len(), commanded, "{stem}: every motor event must come from an open/close cue");
        } else {
            assert!(motors.is_empty(), "{stem}: motor-off recording has motor events: {motors:?}");
        }
    }
    assert_eq!(segments, 8, "recording-started/ended pairs in events.jsonl");
}

#[test]
fn headless_report_counts_the_events_it_wrote() {
    let sb = Sandbox::new();
    let report = sb.headless("abbreviated", 1, None);
    let lines = read_events(&report.session).len() as u64;
    assert_eq!(report.events, lines, "report.events must equal the number of lines in events.jsonl");
}

#[test]
fn the_same_seed_gives_the_same_emg_and_another_seed_does_not() {
    let (a, b, c) = (Sandbox::new(), Sandbox::new(), Sandbox::new());
    let ra = a.headless("four-conditions", 7, None);
    let rb = b.headless("four-conditions", 7, None);
    let rc = c.headless("four-conditions", 8, None);
    let first = |r: &Report| emg_columns(&r.session.join(&r.recordings[0].file));
    let (ea, eb, ec) = (first(&ra), first(&rb), first(&rc));
    assert_eq!(ea.len(), 6500);
    assert!(ea == eb, "seed 7 twice gave different EMG");
    assert!(ea != ec, "seeds 7 and 8 gave the same EMG");
}

const REDO_SCRIPT: &str = r#"
[[step]]
recording = 2
cue = 5
action = "redo"

[[step]]
at = 400.0
action = "note"
note = "subject reports fatigue"

[[step]]
at = 410.0
action = "marker"
note = "reaches for the cup"
"#;

#[test]
fn a_script_redoes_a_recording_and_saves_a_note() {
    let sb = Sandbox::new();
    let script = sb.write("redo.toml", REDO_SCRIPT);
    let report = sb.headless("four-conditions", 1, Some(&script));
    assert_eq!(report.status, "completed");
    assert_eq!(report.recordings.len(), 8, "{report:#?}");
    assert!(report.recordings.iter().all(|r| r.outcome == "completed"));
    assert_eq!(report.other_attempts.len(), 1, "{report:#?}");
    let d = &report.other_attempts[0];
    assert_eq!(d.outcome, "discarded");
    // The 2nd recording of the session is arm-on-table/motor-off, k = 2.
    assert_eq!((d.condition.as_str(), d.k), ("arm-on-table/motor-off", 2));
    assert!(
        d.file.starts_with("recordings/discarded/"),
        "discarded attempt not under recordings/discarded/: {}",
        d.file
    );
    assert!(report.session.join(&d.file).is_file(), "{} missing", d.file);
    // Four full cues were recorded before the redo at the 5th.
    assert_eq!(d.samples, 2000, "{d:?}");
    let (_, rows) = read_csv(&report.session.join(&d.file));
    assert_eq!(rows.len() as u64, d.samples);

    let events = read_events(&report.session);
    let note = events.iter().find(|e| ev_str(e, "event") == "note").expect("a note event in events.jsonl");
    assert_eq!(ev_str(note, "text"), "subject reports fatigue");
    assert!(ev_t(note) >= 400.0, "{note}");
    // The report carries the notes, with their session times.
    sb.cmd().args(["sessions", "report", "--tsne-samples", "0"]).arg(&report.session).assert().success();
    let summary = std::fs::read_to_string(report.session.join("reports/summary.md")).unwrap();
    let notes = summary.split("## Notes").nth(1).unwrap_or_else(|| panic!("no notes section:\n{summary}"));
    assert!(notes.lines().any(|l| l.starts_with("- 00:") && l.ends_with("subject reports fatigue")), "{summary}");
    // The marker key's event: its moment and label in the log and beside the notes.
    let marker = events.iter().find(|e| ev_str(e, "event") == "marker").expect("a marker event");
    assert_eq!(ev_str(marker, "label"), "reaches for the cup");
    assert!(ev_t(marker) >= 410.0 && ev_t(marker) < 411.0, "{marker}");
    assert!(
        notes.lines().any(|l| l.starts_with("- 00:06:5") && l.ends_with("marker: reaches for the cup")),
        "{summary}"
    );
}

#[test]
fn a_script_abort_keeps_everything_recorded() {
    let sb = Sandbox::new();
    let script = sb.write("abort.toml", "[[step]]\nat = 100.0\naction = \"abort\"\n");
    let report = sb.headless("four-conditions", 1, Some(&script));
    assert_eq!(report.status, "aborted");
    let code = sb
        .cmd()
        .args(["headless", "--protocol", "four-conditions", "--subject", "S1", "--script"])
        .arg(&script)
        .output()
        .unwrap()
        .status
        .code();
    assert_eq!(code, Some(3), "an aborted session exits 3, not 0");
    assert!(report.recordings.len() < 8, "aborted at 100 s but {} recordings completed", report.recordings.len());
    assert!(!report.recordings.is_empty(), "the first recording ends at 65 s");
    assert!(
        report.other_attempts.iter().any(|r| r.outcome == "aborted" && r.samples > 0),
        "the recording running at 100 s is kept as aborted: {report:#?}"
    );
    for r in report.recordings.iter().chain(&report.other_attempts) {
        let path = report.session.join(&r.file);
        assert!(path.is_file(), "{} is not on disk", path.display());
        let (header, rows) = read_csv(&path);
        assert_eq!(header, CSV_HEADER);
        assert_eq!(rows.len() as u64, r.samples, "{}", r.file);
    }
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(report.session.join("session.json")).unwrap()).unwrap();
    assert_eq!(meta["status"], "aborted");
}

#[test]
fn a_script_step_that_never_fires_is_a_warning_in_the_report_and_on_stderr() {
    let sb = Sandbox::new();
    let script = sb.write("never.toml", "[[step]]\nrecording = 99\ncue = 2\naction = \"redo\"\n");
    let out = sb
        .cmd()
        .args(["headless", "--protocol", "abbreviated", "--subject", "S1", "--report", "json", "--script"])
        .arg(&script)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["unfired_steps"], serde_json::json!(["redo at recording 99, cue 2"]));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("warning: script step never fired: redo at recording 99, cue 2"), "{stderr}");
}

#[test]
fn a_file_size_limit_mid_recording_names_the_file_and_leaves_a_recoverable_session() {
    let sb = Sandbox::new();
    // EFBIG instead of SIGXFSZ, with a 64 KiB limit on every file the process writes.
    let cmd = format!(
        "trap '' XFSZ; ulimit -f 64; exec {} --data-dir {} --config-dir {} headless --protocol abbreviated --subject S1",
        env!("CARGO_BIN_EXE_orthotact"),
        sb.data.display(),
        sb.config.display()
    );
    let out = std::process::Command::new("bash").args(["-c", &cmd]).output().unwrap();
    assert_eq!(out.status.code(), Some(1), "{out:?}");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains(".csv.partial") && stderr.contains("File too large"), "{stderr}");
    let list = stdout_of(sb.cmd().args(["sessions", "list"]));
    assert!(list.contains("interrupted (not recovered)"), "{list}");
}

#[test]
fn a_malformed_script_names_file_line_and_field() {
    let sb = Sandbox::new();
    let script = sb.write("bad.toml", "# a typo in a step\n[[step]]\nat = 1.0\nacton = \"abort\"\n");
    let out = sb
        .cmd()
        .args(["headless", "--protocol", "four-conditions", "--subject", "S1"])
        .arg("--script")
        .arg(&script)
        .assert()
        .failure()
        .get_output()
        .clone();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains(&format!("{}:4:", script.display())), "no file:line in:\n{stderr}");
    assert!(stderr.contains("acton"), "field not named:\n{stderr}");
    assert!(stderr.contains("did you mean `action`?"), "{stderr}");
    // A script that does not parse starts no session.
    assert!(!sb.data.join("S1").exists(), "a session was created for a script that does not parse");
}

// ---------------------------------------------------------------------------------------------
// sessions and the store
// ---------------------------------------------------------------------------------------------

#[test]
fn sessions_list_and_show_find_a_headless_session() {
    let sb = Sandbox::new();
    sb.cmd().args(["sessions", "list"]).assert().success().stdout(predicate::str::contains("no sessions"));
    let report = sb.headless("abbreviated", 1, None);
    let list = stdout_of(sb.cmd().args(["sessions", "list"]));
    let line = list
        .lines()
        .find(|l| l.starts_with(&report.session_id))
        .unwrap_or_else(|| panic!("{} missing from:\n{list}", report.session_id));
    assert!(line.contains("abbreviated") && line.contains("completed"), "{line}");

    let show = stdout_of(sb.cmd().args(["sessions", "show"]).arg(&report.session));
    assert!(show.contains(&report.session_id), "{show}");
    for r in &report.recordings {
        assert!(
            show.lines().any(|l| l.starts_with(&r.file) && l.contains("completed")),
            "{} missing from sessions show:\n{show}",
            r.file
        );
    }
    // By id under the data dir, too.
    sb.cmd()
        .args(["sessions", "show", &report.session_id])
        .assert()
        .success()
        .stdout(predicate::str::contains(&report.recordings[0].file));
}

#[test]
fn session_files_are_private() {
    let sb = Sandbox::new();
    // A redo so that recordings/discarded/ exists too.
    let script = sb.write("redo.toml", "[[step]]\nrecording = 1\ncue = 3\naction = \"redo\"\n");
    let report = sb.headless("abbreviated", 1, Some(&script));
    assert!(report.session.join("recordings/discarded").is_dir());
    let mut all = vec![sb.data.clone()];
    walk(&sb.data, &mut all);
    assert!(all.len() > 8, "{all:?}");
    for path in &all {
        let m = mode(path);
        if path.is_dir() {
            assert_eq!(m, 0o700, "folder {} has mode {m:o}", path.display());
        } else {
            assert_eq!(m, 0o600, "file {} has mode {m:o}", path.display());
        }
    }
}

#[test]
fn corpus_lists_the_stores_recordings_and_their_support_and_query_windows() {
    let sb = Sandbox::new();
    let empty = stdout_of(sb.cmd().args(["corpus", "list"]));
    assert!(empty.contains("no completed recordings"), "{empty}");
    sb.headless("abbreviated", 1, None);
    let list = stdout_of(sb.cmd().args(["corpus", "list"]));
    assert!(
        list.lines().any(|l| l.starts_with("S1") && l.contains("arm-off-table/motor-on") && l.ends_with(" 2")),
        "{list}"
    );
    assert!(list.contains("2 recordings of 1 subjects"), "{list}");
    let stats = stdout_of(sb.cmd().args(["corpus", "stats", "--window", "200", "--stride", "10"]));
    // 65 s at 100 Hz: the first round (20 s) ends at sample 2000, so windows ending there are the
    // support set: (2000 − 200)/10 + 1 = 181.
    let row = stats.lines().find(|l| l.contains("arm-off-table_motor-on_1.csv")).expect(&stats);
    let numbers: Vec<u64> = row.split_whitespace().skip(1).map(|v| v.parse().unwrap()).collect();
    assert_eq!(numbers[0], 181, "{row}");
    assert_eq!(numbers[1] + numbers[2] + numbers[3], numbers[0]);
    sb.cmd().args(["corpus", "stats", "--stride", "0"]).assert().failure();
}

#[test]
fn chatemg_trains_evaluates_and_generates_from_the_store() {
    let sb = Sandbox::new();
    sb.headless("abbreviated", 1, None);
    let models = sb.root.path().join("models");
    let out =
        stdout_of(sb.cmd().args(["chatemg", "train", "--intent", "open", "--iterations", "3", "--out"]).arg(&models));
    assert!(out.contains("open.json"), "{out}");
    for f in ["open.json", "open.safetensors"] {
        assert_eq!(mode(&models.join(f)) & 0o777, 0o600, "{f}");
    }
    let model: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(models.join("open.json")).unwrap()).unwrap();
    assert_eq!(model["intent"], "open");
    assert_eq!(model["report"]["losses"].as_array().unwrap().len(), 3);
    let eval =
        stdout_of(sb.cmd().args(["chatemg", "evaluate", "--prompt", "200", "--model"]).arg(models.join("open.json")));
    assert!(eval.starts_with("NRMSE of ") && eval.contains("continuations"), "{eval}");
    let prompts = sb.headless("abbreviated", 2, None).session.join("recordings/arm-off-table_motor-on_1.csv");
    let synthetic = sb.root.path().join("synthetic.csv");
    sb.cmd()
        .args(["chatemg", "generate", "--count", "2", "--prompt", "200", "--model"])
        .arg(models.join("open.json"))
        .arg("--prompts-from")
        .arg(&prompts)
        .arg("--out")
        .arg(&synthetic)
        .assert()
        .success();
    let (header, rows) = read_csv(&synthetic);
    assert!(header.starts_with("gt,time_elapsed,emg0"));
    assert_eq!(rows.len(), 2 * 256);
    assert!(rows.iter().all(|r| r[0] == "1"), "every synthetic frame is labelled open");
    sb.cmd().args(["chatemg", "train", "--intent", "open", "--subject", "S9", "--out"]).arg(&models).assert().failure();
}

/// Reliability II, item 16: the console, `trials watch` and the bare command without a terminal
/// stop with a clear error and exit 2, and write nothing (no log, no run folder).
#[test]
fn the_console_and_the_trial_monitor_without_a_terminal_exit_2_and_write_nothing() {
    let sb = Sandbox::new();
    for args in [&["console"][..], &[], &["trials", "watch", "--method", "random-walk", "--episodes", "1"]] {
        let out = sb.cmd().args(args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains("needs a terminal") && !err.contains("panicked"), "{args:?}: {err}");
        assert!(!sb.data.exists() || std::fs::read_dir(&sb.data).unwrap().next().is_none(), "{args:?} wrote files");
    }
}

/// Reliability II, item 9: a file-size limit (`ulimit -f`) fails the write with EFBIG, named,
/// instead of killing the process with SIGXFSZ; the session is kept and recovers readable.
#[test]
fn a_file_size_limit_ends_headless_with_the_file_named_and_the_session_recoverable() {
    use std::os::unix::process::ExitStatusExt;
    let sb = Sandbox::new();
    let bin = assert_cmd::cargo::cargo_bin("orthotact");
    let out = std::process::Command::new("bash")
        .arg("-c")
        .arg("ulimit -f 48; exec \"$0\" \"$@\"")
        .arg(&bin)
        .arg("--data-dir")
        .arg(&sb.data)
        .arg("--config-dir")
        .arg(&sb.config)
        .env("HOME", &sb.home)
        .args(["headless", "--protocol", "abbreviated", "--subject", "S1"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.signal(), None, "killed by a signal: {err}");
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("File too large") && err.contains(&sb.data.display().to_string()), "{err}");
    let sessions: Vec<PathBuf> = std::fs::read_dir(sb.data.join("S1")).unwrap().flatten().map(|e| e.path()).collect();
    assert_eq!(sessions.len(), 1);
    sb.cmd().args(["sessions", "recover"]).arg(&sessions[0]).assert().success();
    sb.cmd().args(["sessions", "show"]).arg(&sessions[0]).assert().success();
}

// ---------------------------------------------------------------------------------------------
// The two binaries
// ---------------------------------------------------------------------------------------------

#[test]
fn the_light_binary_runs_the_core_commands_without_libtorch_and_hands_the_rest_on() {
    let light = PathBuf::from(env!("CARGO_BIN_EXE_orthotact"));
    let full = PathBuf::from(env!("CARGO_BIN_EXE_orthotact-full"));
    let needed = |bin: &Path| {
        let out = std::process::Command::new("ldd").arg(bin).output().expect("ldd runs");
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    assert!(!needed(&light).contains("libtorch"), "{}", needed(&light));
    assert!(needed(&full).contains("libtorch"), "{}", needed(&full));

    // Alone in a folder, the light binary still lists protocols and shows its version; a
    // command that needs the full binary says it is missing, and nothing runs.
    let s = Sandbox::new();
    let alone = s.root.path().join("bin");
    std::fs::create_dir_all(&alone).unwrap();
    std::fs::copy(&light, alone.join("orthotact")).unwrap();
    let run = |args: &[&str]| {
        let mut c = Command::new(alone.join("orthotact"));
        c.env("HOME", &s.home).env_remove("ORTHOTACT_DATA").env_remove("ORTHOTACT_CONFIG");
        c.arg("--data-dir").arg(&s.data).arg("--config-dir").arg(&s.config).args(args);
        c
    };
    run(&["protocols", "list"]).assert().success().stdout(predicate::str::contains("four-conditions"));
    run(&["sessions", "list"]).assert().success();
    Command::new(alone.join("orthotact"))
        .arg("--version")
        .assert()
        .success()
        .stdout(predicate::str::starts_with("orthotact "));
    run(&["evaluate", "--help"]).assert().code(1).stderr(
        predicate::str::contains("orthotact-full is missing").and(predicate::str::contains("cargo build --bins")),
    );
    run(&["sessions", "report", "S1/none"]).assert().code(1).stderr(predicate::str::contains("orthotact-full"));

    // One version, whichever binary answers.
    let version = |bin: &Path| {
        let out = std::process::Command::new(bin).arg("--version").output().unwrap();
        String::from_utf8(out.stdout).unwrap()
    };
    assert_eq!(version(&light), version(&full));

    // Beside it, the full binary answers under the name the user typed.
    s.cmd().arg("evalute").assert().failure().stderr(
        predicate::str::contains("similar subcommand exists: 'evaluate'")
            .and(predicate::str::contains("Usage: orthotact ")),
    );
}
