//! `sessions export` (myhand, libemg, xdf, jsonl, --anonymize) and `import --format myhand`,
//! through the real binary. Sessions are short headless runs on the virtual clock; the lab's real
//! files are read from `../shared/data/myhand/` (tests that need them skip when it is absent).

mod common;

use assert_cmd::Command;
use common::lab::{NEWER_HEADERS, local_stamp, newer_layout_file};
use orthotact::session::{CSV_HEADER, lab_timestamp};
use serde_json::Value;
use std::collections::BTreeMap;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::time::Duration;
use tempfile::TempDir;

const LAB_HEADER: &str = ",gt,time_elapsed,current_time,current_task,pressure_derivative,imu_roll,imu_roll_derivative,shoulder_tension,motor_position,emg0,emg1,emg2,emg3,emg4,emg5,emg6,emg7,pressure0,pressure1,filtered_pressure0,filtered_pressure1";

/// Two recordings (motor on, motor off) of one round of 1 s cues: 10 s of data.
const PROTOCOL: &str = r#"
description = "export test: a motor-on and a motor-off recording, one round of 1 s cues"
[[stages]]
type = "collect"
conditions = ["arm-on-table/motor-on", "arm-on-table/motor-off"]
rounds = 1
cue_seconds = 1.0
motor_delay_seconds = 0.3
prompt = "never"
rest_seconds = 1.0
"#;

/// A redo (so a discarded attempt exists) and a note that must never be exported anonymized.
const SCRIPT: &str = r#"
[[step]]
recording = 1
cue = 2
action = "redo"
[[step]]
at = 3.0
action = "note"
note = "NoteTextZebra"
[[step]]
at = 4.0
action = "marker"
note = "MarkerTextQuokka"
"#;

const SUBJECT: &str = "Qz7Subject";
const OPERATOR: &str = "Op-Wexler-9";

struct Sandbox {
    root: TempDir,
    data: PathBuf,
    config: PathBuf,
}

impl Sandbox {
    fn new() -> Sandbox {
        let root = tempfile::tempdir().unwrap();
        let data = root.path().join("data");
        let config = root.path().join("config");
        std::fs::create_dir_all(config.join("protocols")).unwrap();
        std::fs::create_dir_all(config.join("profiles/subjects")).unwrap();
        std::fs::write(config.join("protocols/export-test.toml"), PROTOCOL).unwrap();
        // A subject whose id cannot occur by chance in exported bytes.
        let s1 = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("profiles/subjects/S1.toml"))
            .unwrap()
            .replace("id = \"S1\"", &format!("id = \"{SUBJECT}\""));
        std::fs::write(config.join(format!("profiles/subjects/{SUBJECT}.toml")), s1).unwrap();
        Sandbox { root, data, config }
    }

    fn path(&self, rel: &str) -> PathBuf {
        self.root.path().join(rel)
    }

    fn cmd(&self) -> Command {
        let mut c = Command::cargo_bin("orthotact").unwrap();
        c.arg("--data-dir")
            .arg(&self.data)
            .arg("--config-dir")
            .arg(&self.config)
            .env("HOME", self.root.path())
            .env_remove("ORTHOTACT_DATA")
            .env_remove("ORTHOTACT_CONFIG")
            .env_remove("XDG_DATA_HOME")
            .timeout(Duration::from_secs(60));
        c
    }

    /// Runs the test protocol headless and returns the session folder.
    fn session(&self) -> PathBuf {
        let script = self.path("script.toml");
        std::fs::write(&script, SCRIPT).unwrap();
        let out = self
            .cmd()
            .args(["headless", "--protocol", "export-test", "--subject", SUBJECT, "--operator", OPERATOR])
            .arg("--script")
            .arg(&script)
            .args(["--report", "json"])
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let report: Value = serde_json::from_slice(&out.stdout).unwrap();
        PathBuf::from(report["session"].as_str().unwrap())
    }

    /// `sessions export` into `rel`; returns stdout.
    fn export(&self, session: &Path, format: &str, rel: &str, extra: &[&str]) -> String {
        let out = self
            .cmd()
            .args(["sessions", "export"])
            .arg(session)
            .args(["--format", format, "--out"])
            .arg(self.path(rel))
            .args(extra)
            .output()
            .unwrap();
        assert!(out.status.success(), "export {format}: {}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8(out.stdout).unwrap()
    }

    fn import(&self, files: &[&Path], subject: &str) -> std::process::Output {
        let mut c = self.cmd();
        // The machine's zone would make the stored times depend on where the tests run.
        c.args(["import", "--format", "myhand", "--tz", "UTC", "--subject", subject]);
        for f in files {
            c.arg(f);
        }
        c.output().unwrap()
    }
}

fn session_json(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("session.json")).unwrap()).unwrap()
}

fn events(dir: &Path) -> Vec<Value> {
    std::fs::read_to_string(dir.join("events.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// `(file, samples, started_s, ended_s)` of the completed recordings, in session order.
fn completed(dir: &Path) -> Vec<(String, usize, f64, f64)> {
    session_json(dir)["recordings"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["outcome"] == "completed")
        .map(|r| {
            let f = |k: &str| r[k].as_f64().unwrap();
            (
                r["file"].as_str().unwrap().to_owned(),
                r["samples"].as_u64().unwrap() as usize,
                f("started_s"),
                f("ended_s"),
            )
        })
        .collect()
}

/// Rows of a CSV after its header, split on commas.
fn rows(path: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines().skip(1).map(|l| l.split(',').map(str::to_owned).collect()).collect()
}

fn header(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap().lines().next().unwrap_or_default().to_owned()
}

/// The columns named `names`, row by row.
fn columns(path: &Path, names: &[&str]) -> Vec<Vec<String>> {
    let h = header(path);
    let idx: Vec<usize> = names.iter().map(|n| h.split(',').position(|c| c == *n).expect(n)).collect();
    rows(path).into_iter().map(|r| idx.iter().map(|i| r[*i].clone()).collect()).collect()
}

const EMG: [&str; 8] = ["emg0", "emg1", "emg2", "emg3", "emg4", "emg5", "emg6", "emg7"];

fn files_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

fn mode(path: &Path) -> u32 {
    std::fs::metadata(path).unwrap().permissions().mode() & 0o777
}

fn shared(rel: &str) -> Option<PathBuf> {
    orthotact::files::shared_data(&format!("myhand/{rel}"))
}

// ---------------------------------------------------------------------------------------------
// A minimal XDF reader: enough to check the chunk structure and count samples.
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Default)]
struct Xdf {
    tags: Vec<u16>,
    /// Stream id → (header XML, samples read, footer XML).
    streams: BTreeMap<u32, (String, usize, String)>,
    markers: Vec<(f64, String)>,
    emg_times: Vec<f64>,
}

fn varlen(b: &[u8], at: &mut usize) -> u64 {
    let n = b[*at] as usize;
    let v = &b[*at + 1..*at + 1 + n];
    *at += 1 + n;
    match n {
        1 => v[0] as u64,
        4 => u32::from_le_bytes(v.try_into().unwrap()) as u64,
        8 => u64::from_le_bytes(v.try_into().unwrap()),
        _ => panic!("bad length width {n}"),
    }
}

fn xml_field<'a>(xml: &'a str, tag: &str) -> &'a str {
    let open = format!("<{tag}>");
    let start = xml.find(&open).unwrap_or_else(|| panic!("no <{tag}> in {xml}")) + open.len();
    &xml[start..start + xml[start..].find(&format!("</{tag}>")).unwrap()]
}

fn read_xdf(path: &Path) -> Xdf {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[..4], b"XDF:", "magic");
    let mut x = Xdf::default();
    let mut at = 4;
    while at < b.len() {
        let len = varlen(&b, &mut at) as usize;
        let tag = u16::from_le_bytes([b[at], b[at + 1]]);
        let content = &b[at + 2..at + len];
        at += len;
        x.tags.push(tag);
        let id = || u32::from_le_bytes(content[..4].try_into().unwrap());
        match tag {
            2 => {
                x.streams.insert(id(), (String::from_utf8(content[4..].to_vec()).unwrap(), 0, String::new()));
            }
            3 => {
                let (hdr, count, _) = x.streams.get_mut(&id()).expect("samples of a declared stream");
                let channels: usize = xml_field(hdr, "channel_count").parse().unwrap();
                let string = xml_field(hdr, "channel_format") == "string";
                let mut p = 4;
                let n = varlen(content, &mut p) as usize;
                for _ in 0..n {
                    assert_eq!(content[p], 8, "every sample carries its timestamp");
                    let t = f64::from_le_bytes(content[p + 1..p + 9].try_into().unwrap());
                    p += 9;
                    if string {
                        let l = varlen(content, &mut p) as usize;
                        x.markers.push((t, String::from_utf8(content[p..p + l].to_vec()).unwrap()));
                        p += l;
                    } else {
                        x.emg_times.push(t);
                        p += 4 * channels;
                    }
                }
                assert_eq!(p, content.len(), "a Samples chunk holds exactly its samples");
                *count += n;
            }
            6 => x.streams.get_mut(&id()).unwrap().2 = String::from_utf8(content[4..].to_vec()).unwrap(),
            _ => {}
        }
    }
    assert_eq!(at, b.len(), "the last chunk ends the file");
    x
}

// ---------------------------------------------------------------------------------------------
// export
// ---------------------------------------------------------------------------------------------

#[test]
fn every_format_exports_the_completed_recordings_in_session_order() {
    let sb = Sandbox::new();
    let session = sb.session();
    let done = completed(&session);
    let names: Vec<&str> = done.iter().map(|d| d.0.as_str()).collect();
    assert_eq!(names, ["recordings/arm-on-table_motor-on_1.csv", "recordings/arm-on-table_motor-off_1.csv"]);
    let total: usize = done.iter().map(|d| d.1).sum();
    let labels: Vec<Vec<String>> = done.iter().map(|d| columns(&session.join(&d.0), &["gt"]).concat()).collect();

    // myhand: the lab's header, one file per completed recording, the same rows.
    let out = sb.export(&session, "myhand", "myhand", &[]);
    let dir = sb.path("myhand");
    assert_eq!(files_in(&dir), ["arm-on-table_motor-off_1.csv", "arm-on-table_motor-on_1.csv"]);
    assert_eq!(out.lines().count(), 2, "one line per file:\n{out}");
    if let Some(dm12) = shared("2022/2022_09_19/dm_12.csv") {
        assert_eq!(header(&dm12), LAB_HEADER, "the lab's 2022 multimodal layout");
    }
    for (file, samples, _, _) in &done {
        let ours = dir.join(Path::new(file).file_name().unwrap());
        assert_eq!(header(&ours), LAB_HEADER);
        let r = rows(&ours);
        assert_eq!(r.len(), *samples);
        assert!(r.iter().enumerate().all(|(i, row)| row[0] == i.to_string() && row.len() == 22), "index column");
        let mut cols = vec!["gt", "time_elapsed", "current_time"];
        cols.extend(EMG);
        assert_eq!(columns(&ours, &cols), columns(&session.join(file), &cols), "{file}");
        assert_eq!(mode(&ours), 0o600);
    }
    assert_eq!(mode(&dir), 0o700);

    // libemg: a file per contiguous cue segment; reps count each class's segments from 0.
    let out = sb.export(&session, "libemg", "libemg", &[]);
    let dir = sb.path("libemg");
    let mut expected = Vec::new();
    let mut reps = [0usize; 3];
    for l in &labels {
        let mut i = 0;
        while i < l.len() {
            let j = (i..l.len()).find(|j| l[*j] != l[i]).unwrap_or(l.len());
            let class: usize = l[i].parse().unwrap();
            expected.push((format!("C_{class}_R_{}_emg.csv", reps[class]), j - i));
            reps[class] += 1;
            i = j;
        }
    }
    assert_eq!(reps, [6, 2, 2], "relax/open/relax/close/relax in each of two recordings");
    let mut want: Vec<String> = expected.iter().map(|e| e.0.clone()).collect();
    want.push("collection_details.json".into());
    want.sort();
    assert_eq!(files_in(&dir), want);
    assert_eq!(out.lines().count(), want.len(), "one line per file:\n{out}");
    let mut sum = 0;
    for (name, len) in &expected {
        let text = std::fs::read_to_string(dir.join(name)).unwrap();
        assert_eq!(text.lines().count(), *len, "{name}");
        assert!(text.lines().all(|l| l.split(',').count() == 8 && l.split(',').all(|v| v.parse::<f64>().is_ok())));
        sum += len;
    }
    assert_eq!(sum, total, "the segments hold every labelled sample");
    let details: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("collection_details.json")).unwrap()).unwrap();
    assert_eq!(details["num_channels"], 8);
    assert_eq!(details["sampling_rate"], 100.0);
    assert_eq!(details["class_map"]["1"], "open");
    assert_eq!(details["reps_per_class"]["0"], 6);
    assert_eq!(details["files"].as_array().unwrap().len(), expected.len());
    assert_eq!(details["files"][0]["recording"], "recordings/arm-on-table_motor-on_1.csv");
    assert_eq!(details["files"][0]["condition"], "arm-on-table/motor-on");
    assert_eq!(details["regex_filters"][1]["values"], serde_json::json!(["0", "1", "2", "3", "4", "5"]));

    // xdf: header, two streams, samples, footers; markers are the cues and motor commands
    // inside the completed recordings (not those of the discarded attempt), the operator's marks
    // and the attempt set aside.
    let out = sb.export(&session, "xdf", "xdf", &[]);
    let files = files_in(&sb.path("xdf"));
    assert_eq!(files.len(), 1);
    assert_eq!(out.lines().count(), 1);
    let x = read_xdf(&sb.path("xdf").join(&files[0]));
    assert_eq!(x.tags[..3], [1, 2, 2], "FileHeader, then both StreamHeaders");
    assert_eq!(x.tags.iter().filter(|t| **t == 6).count(), 2, "a footer per stream");
    assert_eq!(x.streams.len(), 2);
    let (emg, markers) = (&x.streams[&1], &x.streams[&2]);
    assert_eq!(xml_field(&emg.0, "type"), "EMG");
    assert_eq!(xml_field(&emg.0, "channel_format"), "float32");
    assert_eq!(xml_field(&emg.0, "nominal_srate"), "100");
    assert!((0..8).all(|i| emg.0.contains(&format!("<label>emg{i}</label>"))));
    assert_eq!(xml_field(&markers.0, "type"), "Markers");
    assert_eq!(xml_field(&markers.0, "nominal_srate"), "0");
    assert_eq!(emg.1, total);
    assert_eq!(xml_field(&emg.2, "sample_count"), total.to_string());
    assert_eq!(xml_field(&markers.2, "sample_count"), markers.1.to_string());
    assert!(x.emg_times.windows(2).all(|w| w[1] > w[0]), "timestamps increase");
    assert!((x.emg_times[0] - done[0].2).abs() < 0.011, "session seconds: {} vs {}", x.emg_times[0], done[0].2);
    // The discarded attempt logged a cue at the very instant the redo started the next one.
    let cues: Vec<&str> = x.markers.iter().map(|m| m.1.as_str()).filter(|m| m.starts_with("cue:")).collect();
    let round = ["cue:relax:0", "cue:open:1", "cue:relax:0", "cue:close:2", "cue:relax:0"];
    assert_eq!(cues, [round, round].concat(), "the cues of the two completed recordings only");
    let (retaken, end) = (done[0].2, done[0].3);
    let motors = events(&session)
        .iter()
        .filter(|e| e["event"] == "motor" && (retaken..=end).contains(&e["t"].as_f64().unwrap()))
        .count();
    assert!(motors >= 1, "the motor-on recording commands the orthosis");
    // The operator's marker (the script's at 4 s, inside the retaken recording), with its label.
    let marked: Vec<&str> = x.markers.iter().map(|m| m.1.as_str()).filter(|m| m.starts_with("marker")).collect();
    assert_eq!(marked, ["marker:MarkerTextQuokka"]);
    // The attempt the redo set aside is marked where it ended, though its signal is not exported.
    let set_aside: Vec<&str> = x.markers.iter().map(|m| m.1.as_str()).filter(|m| m.starts_with("discarded:")).collect();
    assert_eq!(set_aside, ["discarded:arm-on-table_motor-on_1#1"], "{:?}", x.markers);
    assert_eq!(markers.1, cues.len() + motors + marked.len() + set_aside.len());
    assert!(x.markers.windows(2).all(|w| w[1].0 >= w[0].0), "markers in time order");

    // jsonl: the metadata, then a line per sample.
    let out = sb.export(&session, "jsonl", "jsonl", &[]);
    assert_eq!(out.lines().count(), 1);
    let files = files_in(&sb.path("jsonl"));
    let text = std::fs::read_to_string(sb.path("jsonl").join(&files[0])).unwrap();
    let lines: Vec<Value> = text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 1 + total);
    assert_eq!(lines[0]["session"]["subject"], SUBJECT);
    assert_eq!(lines[1]["recording"], "arm-on-table_motor-on_1");
    assert_eq!(lines[1]["emg"].as_array().unwrap().len(), 8);
    assert_eq!(lines[total]["recording"], "arm-on-table_motor-off_1");
    let label_sum: u64 = lines[1..].iter().map(|l| l["label"].as_u64().unwrap()).sum();
    let expected_sum: u64 = labels.concat().iter().map(|l| l.parse::<u64>().unwrap()).sum();
    assert_eq!(label_sum, expected_sum);
}

#[test]
fn myhand_export_puts_sensor_readings_in_the_lab_columns() {
    let sb = Sandbox::new();
    std::fs::create_dir_all(sb.config.join("profiles/devices")).unwrap();
    let profile = "description = \"sim with sensors\"\n[armband]\nkind = \"sim\"\nipsilateral = true\n[orthosis]\nkind = \"sim\"\n";
    std::fs::write(sb.config.join("profiles/devices/sensors.toml"), profile).unwrap();
    let out = sb
        .cmd()
        .args([
            "headless",
            "--protocol",
            "export-test",
            "--subject",
            SUBJECT,
            "--devices",
            "sensors",
            "--report",
            "json",
        ])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let session = PathBuf::from(serde_json::from_slice::<Value>(&out.stdout).unwrap()["session"].as_str().unwrap());
    sb.export(&session, "myhand", "sensors", &[]);
    let ours = sb.path("sensors/arm-on-table_motor-off_1.csv");
    let sensors = ["pressure0", "pressure1", "imu_roll", "shoulder_tension"];
    let numbers = |rows: Vec<Vec<String>>| -> Vec<Vec<f64>> {
        rows.into_iter().map(|r| r.iter().map(|v| v.parse().unwrap()).collect()).collect()
    };
    let theirs = session.join("recordings/arm-on-table_motor-off_1.csv");
    assert_eq!(numbers(columns(&ours, &sensors)), numbers(columns(&theirs, &sensors)));
    let derived = columns(&ours, &["pressure_derivative", "imu_roll_derivative", "filtered_pressure0"]);
    assert!(derived.iter().flatten().all(String::is_empty), "derived columns are left empty, not invented");
}

#[test]
fn export_refuses_a_folder_that_holds_files_unless_forced() {
    let sb = Sandbox::new();
    let session = sb.session();
    let out = sb.path("busy");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let run = |force: bool| {
        let mut c = sb.cmd();
        c.args(["sessions", "export"]).arg(&session).args(["--format", "jsonl", "--out"]).arg(&out);
        if force {
            c.arg("--force");
        }
        c.output().unwrap()
    };
    let refused = run(false);
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("not empty"), "{refused:?}");
    assert_eq!(files_in(&out), ["notes.txt"], "nothing written");
    let forced = run(true);
    assert!(forced.status.success(), "{forced:?}");
    assert_eq!(files_in(&out).len(), 2);
    assert!(String::from_utf8_lossy(&forced.stderr).contains("1 file(s)"), "the stranger is pointed out");
    assert_eq!(std::fs::read_to_string(out.join("notes.txt")).unwrap(), "mine");
}

#[test]
fn export_never_writes_inside_a_session_or_a_store_forced_or_not() {
    let sb = Sandbox::new();
    let session = sb.session();
    let snapshot = |dir: &Path| -> BTreeMap<String, Vec<u8>> {
        files_in(dir)
            .into_iter()
            .filter(|n| dir.join(n).is_file())
            .map(|n| (n.clone(), std::fs::read(dir.join(&n)).unwrap()))
            .collect()
    };
    let recordings = session.join("recordings");
    let before = snapshot(&recordings);
    assert!(!before.is_empty());
    let subject_dir = session.parent().unwrap().to_path_buf();
    let targets = [
        recordings.clone(),
        session.clone(),
        session.join("reports/new-folder"),
        recordings.join("../recordings"),
        subject_dir.clone(),
        sb.data.clone(),
        // Folders that do not exist yet, inside the store: they would pass for a session or a subject.
        subject_dir.join("new-folder"),
        sb.data.join("new-folder"),
        sb.data.join("exports/../P-new"),
    ];
    for out_dir in &targets {
        for format in ["myhand", "jsonl"] {
            let out = sb
                .cmd()
                .args(["sessions", "export"])
                .arg(&session)
                .args(["--format", format, "--force", "--anonymize", "--out"])
                .arg(out_dir)
                .output()
                .unwrap();
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert!(!out.status.success(), "export into {} was allowed", out_dir.display());
            assert!(stderr.contains("session"), "{stderr}");
        }
    }
    assert_eq!(snapshot(&recordings), before, "the session's own recordings are untouched");
    assert!(!session.join("reports/new-folder").exists(), "no folder is created inside a session");
    assert!(!subject_dir.join("new-folder").exists() && !sb.data.join("new-folder").exists());
    // The store's own exports folder takes them.
    let into = sb.data.join("exports/anon-1");
    let out = sb
        .cmd()
        .args(["sessions", "export"])
        .arg(&session)
        .args(["--format", "jsonl", "--out"])
        .arg(&into)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // A symbolic link into a session is seen through.
    let link = sb.path("link");
    std::os::unix::fs::symlink(&recordings, &link).unwrap();
    let out = sb
        .cmd()
        .args(["sessions", "export"])
        .arg(&session)
        .args(["--format", "myhand", "--force", "--out"])
        .arg(&link)
        .output()
        .unwrap();
    assert!(!out.status.success(), "an export through a link into the session was allowed");
    assert_eq!(snapshot(&recordings), before);
}

#[test]
fn a_session_without_completed_recordings_exports_nothing() {
    let sb = Sandbox::new();
    let script = sb.path("abort.toml");
    std::fs::write(&script, "[[step]]\nat = 0.5\naction = \"abort\"\n").unwrap();
    let out = sb
        .cmd()
        .args(["headless", "--protocol", "export-test", "--subject", SUBJECT, "--report", "json", "--script"])
        .arg(&script)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(3), "aborted: {}", String::from_utf8_lossy(&out.stderr));
    let session = PathBuf::from(serde_json::from_slice::<Value>(&out.stdout).unwrap()["session"].as_str().unwrap());
    let out = sb
        .cmd()
        .args(["sessions", "export"])
        .arg(&session)
        .args(["--format", "xdf", "--out"])
        .arg(sb.path("x"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no completed recordings"), "{out:?}");
    assert!(!sb.path("x").exists(), "no folder is created for nothing");
}

#[test]
fn anonymized_exports_keep_no_identifying_bytes() {
    let sb = Sandbox::new();
    let session = sb.session();
    let meta = session_json(&session);
    let started = meta["started_at"].as_str().unwrap().to_owned();
    let date = &started[..10];
    let unix_s = (events(&session)[0]["unix_ns"].as_i64().unwrap() / 1_000_000_000).to_string();
    let needles = [
        SUBJECT.to_owned(),
        OPERATOR.to_owned(),
        "NoteTextZebra".to_owned(),
        "MarkerTextQuokka".to_owned(),
        started.clone(),
        date.to_owned(),
        date.replace('-', ""),
        unix_s[..8].to_owned(),
    ];
    // Without --anonymize they are there: the check below can fail.
    sb.export(&session, "jsonl", "plain-jsonl", &[]);
    sb.export(&session, "myhand", "plain-myhand", &[]);
    let plain = [files_in(&sb.path("plain-jsonl")), files_in(&sb.path("plain-myhand"))];
    let plain = std::fs::read_to_string(sb.path("plain-jsonl").join(&plain[0][0])).unwrap()
        + &std::fs::read_to_string(sb.path("plain-myhand").join(&plain[1][0])).unwrap();
    for needle in &needles[..7] {
        if !["NoteTextZebra", "MarkerTextQuokka"].contains(&needle.as_str()) {
            assert!(plain.contains(needle.as_str()), "a plain export carries {needle:?}");
        }
    }
    let mut bytes = Vec::new();
    for format in ["myhand", "libemg", "xdf", "jsonl"] {
        sb.export(&session, format, &format!("anon-{format}"), &["--anonymize"]);
        let dir = sb.path(&format!("anon-{format}"));
        for name in files_in(&dir) {
            assert!(!name.contains(SUBJECT) && !name.contains(date), "file name {name}");
            bytes.push((format!("{format}/{name}"), std::fs::read(dir.join(&name)).unwrap()));
        }
    }
    for (name, b) in &bytes {
        for needle in &needles {
            assert!(!b.windows(needle.len()).any(|w| w == needle.as_bytes()), "{name} contains {needle:?}");
        }
    }
    // The pseudonym is the same in every format and in a second export.
    let jsonl = &bytes.iter().find(|b| b.0.starts_with("jsonl/")).unwrap().1;
    let first: Value = serde_json::from_slice(jsonl.split(|c| *c == b'\n').next().unwrap()).unwrap();
    let pseudonym = first["session"]["subject"].as_str().unwrap().to_owned();
    assert!(pseudonym.starts_with("anon-") && pseudonym.len() == 13, "{pseudonym}");
    assert!(first["session"].get("operator").is_none() && first["session"].get("started_at").is_none());
    let xdf = &bytes.iter().find(|b| b.0.starts_with("xdf/")).unwrap().1;
    assert!(xdf.windows(pseudonym.len()).any(|w| w == pseudonym.as_bytes()));
    sb.export(&session, "jsonl", "again", &["--anonymize"]);
    let again = std::fs::read(sb.path("again").join(files_in(&sb.path("again"))[0].clone())).unwrap();
    assert_eq!(&again, jsonl, "anonymizing is deterministic");
    // The pseudonyms are keyed by the store's own secret, kept private in its root.
    let key = sb.data.join(".pseudonym-key");
    assert_eq!((std::fs::read(&key).unwrap().len(), mode(&key)), (32, 0o600));
    let out = sb.cmd().args(["sessions", "list"]).output().unwrap();
    assert!(out.status.success() && String::from_utf8_lossy(&out.stdout).contains(SUBJECT), "{out:?}");
}

// ---------------------------------------------------------------------------------------------
// import
// ---------------------------------------------------------------------------------------------

/// A file in the lab's 2022–2023 layout: `(gt, emg)` rows at `rate_hz` from `start_ns` (unix).
fn lab_file(rows: &[(u8, [i32; 8])], rate_hz: f64, start_ns: i128) -> String {
    let mut text = String::from(",gt,time_elapsed,current_time,current_task,emg0,emg1,emg2,emg3,emg4,emg5,emg6,emg7\n");
    for (i, (gt, emg)) in rows.iter().enumerate() {
        let t = 2.0 + i as f64 / rate_hz;
        let ts = lab_timestamp(start_ns + (i as f64 / rate_hz * 1e9) as i128);
        let emg: Vec<String> = emg.iter().map(i32::to_string).collect();
        text += &format!("{i},{gt},{t:.9},{ts},None,{}\n", emg.join(","));
    }
    text
}

fn relax_open_close(n: usize, scale: i32) -> Vec<(u8, [i32; 8])> {
    (0..n).map(|i| (((i * 3) / n) as u8, std::array::from_fn(|ch| ((i + ch) as i32 % 50 - 25) * scale))).collect()
}

const T_2023: i128 = 1_680_013_252_470_000_000; // 2023-03-28 14:20:52.470 UTC

fn only_session(sb: &Sandbox, subject: &str) -> PathBuf {
    let dirs = files_in(&sb.data.join(subject));
    assert_eq!(dirs.len(), 1, "{dirs:?}");
    sb.data.join(subject).join(&dirs[0])
}

#[test]
fn importing_a_real_lab_recording_keeps_its_code_and_its_samples() {
    let Some(real) = shared("2023/2023_03_28_p7/p7_131.csv") else { return };
    let sb = Sandbox::new();
    let out = sb.import(&[&real], "S4");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("code 131") && stdout.contains("0 bad row(s)"), "{stdout}");
    let session = only_session(&sb, "S4");
    assert!(session.ends_with("2023-03-28_1"), "dated by the file's own clock: {}", session.display());
    let meta = session_json(&session);
    assert_eq!(meta["status"], "completed");
    assert_eq!(meta["devices"]["armband"]["mode"], "scaled100hz");
    let rec = &meta["recordings"][0];
    let source_rows = rows(&real).len();
    assert_eq!(rec["samples"].as_u64().unwrap() as usize, source_rows);
    let csv = session.join(rec["file"].as_str().unwrap());
    assert_eq!(header(&csv), CSV_HEADER, "orthotact's own columns");
    let mut cols = vec!["gt", "current_time"];
    cols.extend(EMG);
    assert_eq!(columns(&csv, &cols), columns(&real, &cols), "labels, lab times and EMG unchanged");
    let imported = events(&session).into_iter().find(|e| e["event"] == "recording-imported").unwrap();
    assert_eq!((imported["code"].as_str(), imported["source"].as_str()), (Some("131"), Some("p7_131.csv")));
    assert_eq!(mode(&csv), 0o600);

    // Exported back to the lab's layout, it takes the lab's name and the same data.
    sb.export(&session, "myhand", "back", &[]);
    assert_eq!(files_in(&sb.path("back")), ["S4_131.csv"]);
    let back = sb.path("back/S4_131.csv");
    let mut cols = vec!["gt", "current_time"];
    cols.extend(EMG);
    assert_eq!(columns(&back, &cols), columns(&real, &cols));
}

#[test]
fn importing_the_2022_multimodal_layout_reads_its_unused_sensor_suite_as_none() {
    let Some(real) = shared("2022/2022_09_19/dm_12.csv") else { return };
    let sb = Sandbox::new();
    // The first 400 rows are plenty and keep the test fast.
    let text: String = std::fs::read_to_string(&real).unwrap().lines().take(401).map(|l| format!("{l}\n")).collect();
    let file = sb.path("dm_12.csv");
    std::fs::write(&file, text).unwrap();
    let out = sb.import(&[&file], "dm");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let session = only_session(&sb, "dm");
    let rec = &session_json(&session)["recordings"][0];
    assert_eq!(rec["samples"], 400);
    let csv = session.join(rec["file"].as_str().unwrap());
    // dm_12's suite reads zero in every row (it was not worn): no sensor suite, not sensors that
    // read zero; the columns orthotact has no field for are kept by name.
    assert!(
        header(&csv)
            .ends_with("emg_timer_stamp,pressure_derivative,imu_roll_derivative,filtered_pressure0,filtered_pressure1"),
        "{}",
        header(&csv)
    );
    assert_eq!(columns(&csv, &EMG), columns(&file, &EMG));
    let imported = events(&session).into_iter().find(|e| e["event"] == "recording-imported").unwrap();
    assert_eq!(imported["code"], "12");
}

#[test]
fn importing_the_200hz_int8_layout_keeps_signed_values_and_the_rate() {
    let sb = Sandbox::new();
    let file = sb.path("p9_211.csv");
    std::fs::write(&file, lab_file(&relax_open_close(600, 4), 200.0, T_2023)).unwrap();
    let out = sb.import(&[&file], "P9");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("raw at 200.0 Hz"), "{out:?}");
    let session = only_session(&sb, "P9");
    let meta = session_json(&session);
    assert_eq!(meta["devices"]["armband"]["mode"], "raw200hz");
    let csv = session.join(meta["recordings"][0]["file"].as_str().unwrap());
    let emg = columns(&csv, &EMG);
    assert_eq!(emg, columns(&file, &EMG));
    assert!(emg.iter().flatten().any(|v| v.starts_with('-')), "negative int8 values survive");
    let t = columns(&csv, &["time_elapsed"]);
    assert_eq!((t[1][0].as_str(), t[2][0].as_str()), ("0.005000000", "0.010000000"));
    assert_eq!(meta["recordings"][0]["samples_per_label"], serde_json::json!([200, 200, 200]));
}

#[test]
fn import_skips_broken_rows_and_reports_them_by_file_and_line() {
    let sb = Sandbox::new();
    let good = lab_file(&relax_open_close(30, 1), 100.0, T_2023);
    let mut lines: Vec<String> = good.lines().map(str::to_owned).collect();
    lines[3] = lines[3].replacen(",0,", ",x,", 1); // line 4: a label that is not a number
    lines[6] = lines[6].rsplit_once(',').unwrap().0.to_owned(); // line 7: emg7 missing
    let file = sb.path("p7_131.csv");
    std::fs::write(&file, lines.join("\n") + "\n").unwrap();
    let out = sb.import(&[&file], "S4");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stderr = String::from_utf8_lossy(&out.stderr);
    let summary = format!("{}: 2 bad row(s) skipped (line 4: `gt` is not a number", file.display());
    assert!(stderr.contains(&summary) && stderr.contains("; line 7: missing `emg7`)"), "{stderr}");
    assert_eq!(stderr.lines().filter(|l| l.contains("skipped")).count(), 1, "one summary line: {stderr}");
    assert!(String::from_utf8_lossy(&out.stdout).contains("2 bad row(s)"));
    assert_eq!(session_json(&only_session(&sb, "S4"))["recordings"][0]["samples"], 28, "the rest imported");
}

#[test]
fn import_places_files_at_their_real_times_in_chronological_order() {
    let sb = Sandbox::new();
    let later = sb.path("p7_132.csv");
    let earlier = sb.path("p7_131.csv");
    std::fs::write(&later, lab_file(&relax_open_close(100, 1), 100.0, T_2023 + 60_000_000_000)).unwrap();
    std::fs::write(&earlier, lab_file(&relax_open_close(100, 1), 100.0, T_2023)).unwrap();
    let out = sb.import(&[&later, &earlier], "S4");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let session = only_session(&sb, "S4");
    let recs = session_json(&session)["recordings"].as_array().unwrap().clone();
    assert_eq!(recs.len(), 2);
    assert_eq!(recs[0]["started_s"], 0.0);
    assert_eq!(recs[1]["started_s"], 60.0, "a minute after the first, as recorded");
    let codes: Vec<Value> = events(&session)
        .into_iter()
        .filter(|e| e["event"] == "recording-imported")
        .map(|e| e["code"].clone())
        .collect();
    assert_eq!(codes, ["131", "132"]);
}

#[test]
fn importing_the_same_file_twice_is_refused_unless_asked_for() {
    let sb = Sandbox::new();
    let file = sb.path("p7_131.csv");
    std::fs::write(&file, lab_file(&relax_open_close(60, 1), 100.0, T_2023)).unwrap();
    let copy = sb.path("copy_of_p7.csv");
    std::fs::copy(&file, &copy).unwrap();
    let out = sb.import(&[&file, &copy], "S4");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("are the same file"), "{out:?}");
    assert!(!sb.data.join("S4").exists());
    assert!(sb.import(&[&file], "S4").status.success());
    let again = sb.import(&[&copy], "S4");
    assert!(!again.status.success());
    let stderr = String::from_utf8_lossy(&again.stderr);
    assert!(stderr.contains("was imported before, as p7_131.csv in S4/2023-03-28_1"), "{stderr}");
    assert!(stderr.contains("--allow-duplicate"), "{stderr}");
    assert_eq!(files_in(&sb.data.join("S4")).len(), 1, "nothing written");
    let mut c = sb.cmd();
    c.args(["import", "--format", "myhand", "--subject", "S4", "--allow-duplicate"]).arg(&copy);
    assert!(c.output().unwrap().status.success());
    assert_eq!(files_in(&sb.data.join("S4")).len(), 2);
}

#[test]
fn import_of_hostile_files_errs_clearly_and_writes_nothing() {
    let sb = Sandbox::new();
    // A time that jumps by 1e13 s used to panic half way through writing the session.
    let mut lines: Vec<String> = lab_file(&relax_open_close(40, 1), 100.0, T_2023).lines().map(str::to_owned).collect();
    let fields: Vec<String> = lines[20].split(',').map(str::to_owned).collect();
    lines[20] = fields
        .iter()
        .enumerate()
        .map(|(i, f)| if i == 2 { "1e13".to_owned() } else { f.clone() })
        .collect::<Vec<_>>()
        .join(",");
    let jump = sb.path("p7_131.csv");
    std::fs::write(&jump, lines.join("\n") + "\n").unwrap();
    let out = sb.import(&[&jump], "S4");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("line 21: `time_elapsed`"), "{out:?}");
    assert_eq!(session_json(&only_session(&sb, "S4"))["recordings"][0]["samples"], 39);
    // NaN EMG is a bad row, never a sample.
    let nan = sb.path("p7_132.csv");
    std::fs::write(
        &nan,
        lab_file(&relax_open_close(40, 1), 100.0, T_2023 + 1_000_000_000_000).replacen(",None,0,", ",None,NaN,", 3),
    )
    .unwrap();
    let out = sb.import(&[&nan], "S5");
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a finite number"), "{out:?}");
    // /dev/zero and a file that is all one line: refused at once, nothing written.
    let noise = sb.path("noise.csv");
    std::fs::write(&noise, vec![b'0'; 1 << 20]).unwrap();
    for f in [Path::new("/dev/zero"), noise.as_path()] {
        let out = sb.import(&[&jump, f], "S6");
        assert!(!out.status.success());
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains("not a regular file") || stderr.contains("longer than 16 KiB"), "{stderr}");
        assert!(!sb.data.join("S6").exists(), "nothing is written for a file that cannot be imported");
    }
}

#[test]
fn import_refuses_a_file_without_the_required_columns() {
    let sb = Sandbox::new();
    let file = sb.path("p7_131.csv");
    let text = lab_file(&relax_open_close(10, 1), 100.0, T_2023).replace("emg3", "emgX");
    std::fs::write(&file, text).unwrap();
    let out = sb.import(&[&file], "S4");
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains(&file.display().to_string()) && stderr.contains("no `emg3` column"), "{stderr}");
    assert!(!sb.data.join("S4").exists(), "no half session is left behind");
}

#[test]
fn import_refuses_a_subject_that_is_not_a_pseudonym() {
    let sb = Sandbox::new();
    let file = sb.path("p7_131.csv");
    std::fs::write(&file, lab_file(&relax_open_close(10, 1), 100.0, T_2023)).unwrap();
    let out = sb.import(&[&file], "Jane Doe");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a pseudonym"), "{out:?}");
}

// ---------------------------------------------------------------------------------------------
// The lab's newer layout: raw signed Myo EMG at ~200 Hz in packets, columns in any order.
// ---------------------------------------------------------------------------------------------

#[test]
fn importing_the_newer_layout_reads_every_header_variant_at_its_true_rate() {
    let sb = Sandbox::new();
    let names = ["p9_static_resting.csv", "p9_motor_hanging.csv", "p9_open_only.csv", "p9_motor_unsupported.csv"];
    let start = T_2023;
    let files: Vec<PathBuf> = names
        .iter()
        .zip(NEWER_HEADERS)
        .enumerate()
        .map(|(k, (name, header))| {
            let f = sb.path(name);
            std::fs::write(&f, newer_layout_file(header, 1000, start + k as i128 * 60_000_000_000, -4)).unwrap();
            f
        })
        .collect();
    let mut c = sb.cmd();
    c.args(["import", "--format", "myhand", "--tz", "-04:00", "--subject", "p9"]).args(&files);
    let out = c.output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("UTC-04:00"), "the offset is said: {stdout}");
    assert_eq!(stdout.matches("raw at 199.5 Hz").count(), 4, "the rate from the stamps, not the bursts: {stdout}");
    assert!(out.stderr.is_empty(), "no rate warning at 199.5 Hz: {}", String::from_utf8_lossy(&out.stderr));

    let session = only_session(&sb, "p9");
    let meta = session_json(&session);
    let recs = meta["recordings"].as_array().unwrap();
    let by_source = |name: &str| recs.iter().find(|r| r["source"]["name"] == name).expect(name);
    assert_eq!(by_source("p9_static_resting.csv")["condition"], "resting/motor-off");
    assert_eq!(by_source("p9_motor_hanging.csv")["condition"], "hanging/motor-on");
    assert_eq!(by_source("p9_open_only.csv")["condition"], "open-only");
    assert_eq!(by_source("p9_motor_unsupported.csv")["condition"], "unsupported/motor-on");
    assert_eq!(meta["protocol"]["conditions"].as_array().unwrap().len(), 4, "the session's vocabulary");
    for (name, header) in names.iter().zip(NEWER_HEADERS) {
        let r = by_source(name);
        assert_eq!((r["signal"].as_str(), r["samples"].as_u64()), (Some("raw"), Some(1000)), "{name}");
        assert!((r["rate_hz"].as_f64().unwrap() - 199.5).abs() < 0.05, "{name}: {}", r["rate_hz"]);
        assert_eq!(r["source"]["utc_offset"], "-04:00");
        let csv = session.join(r["file"].as_str().unwrap());
        let src = sb.path(name);
        assert_eq!(columns(&csv, &EMG), columns(&src, &EMG), "{name}: signed raw EMG unchanged");
        assert_eq!(columns(&csv, &["emg_timer_stamp"]), columns(&src, &["emg_timer_stamp"]), "{name}: stamps kept");
        if header.contains("futek") {
            assert_eq!(r["extra_columns"], serde_json::json!(["futek"]), "{name}");
            let force = |p: &Path| -> Vec<f64> {
                columns(p, &["futek"]).iter().map(|r| r[0].parse::<f64>().unwrap()).collect()
            };
            assert!(force(&csv) == force(&src), "{name}: the force is kept");
        }
        // Local wall time at −04:00 is stored as UTC: four hours later on the clock face.
        let stored = columns(&csv, &["current_time"])[0][0].clone();
        let local = columns(&src, &["current_time"])[0][0].clone();
        assert_eq!(stored, local_stamp(parse_lab(&local), 4));
    }
    // An anonymized export keeps no source file name (they carry the lab's initials).
    sb.export(&session, "jsonl", "anon", &["--anonymize"]);
    for f in files_in(&sb.path("anon")) {
        let text = std::fs::read_to_string(sb.path("anon").join(&f)).unwrap();
        assert!(!text.contains("p9_") && !text.contains("sha256"), "{f} names the source file");
    }
    let show = sb.cmd().args(["sessions", "show"]).arg(&session).output().unwrap();
    let show = String::from_utf8_lossy(&show.stdout);
    for want in ["hanging/motor-on", "199.5", "raw", "p9_open_only.csv", "also futek"] {
        assert!(show.contains(want), "sessions show lacks {want}:\n{show}");
    }
}

/// The unix time a `YYYYMMDDHHMMSSmmm` stamp stands for, read as UTC.
fn parse_lab(s: &str) -> i128 {
    orthotact::session::parse_lab_timestamp(s).unwrap()
}

#[test]
fn a_rate_other_than_the_declared_one_is_reported_and_the_measured_one_used() {
    let sb = Sandbox::new();
    let f = sb.path("p9_close_only.csv");
    std::fs::write(&f, newer_layout_file(NEWER_HEADERS[0], 400, T_2023, 0)).unwrap();
    let out = sb
        .cmd()
        .args(["import", "--format", "myhand", "--tz", "UTC", "--rate", "250", "--subject", "p9"])
        .arg(&f)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("measured 199.5 Hz, declared 250 Hz"), "{stderr}");
    let meta = session_json(&only_session(&sb, "p9"));
    assert_eq!(meta["recordings"][0]["condition"], "close-only");
}

#[test]
fn a_condition_map_file_overrides_the_built_in_one_and_a_bad_one_names_its_line() {
    let sb = Sandbox::new();
    let f = sb.path("p7_131.csv");
    std::fs::write(&f, lab_file(&relax_open_close(300, 4), 100.0, T_2023)).unwrap();
    let map = sb.path("codes.toml");
    std::fs::write(&map, "[[map]]\npattern = \"*_131.csv\"\ncondition = \"arm-off-table/motor-on\"\n").unwrap();
    let out = sb
        .cmd()
        .args(["import", "--format", "myhand", "--tz", "UTC", "--subject", "p7", "--conditions"])
        .arg(&map)
        .arg(&f)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let meta = session_json(&only_session(&sb, "p7"));
    assert_eq!(meta["recordings"][0]["condition"], "arm-off-table/motor-on");
    assert_eq!(meta["recordings"][0]["source"]["code"], "131");

    std::fs::write(&map, "[[map]]\npattern = \"*_131.csv\"\ncondition = \"Arm Off\"\n").unwrap();
    let out = sb
        .cmd()
        .args(["import", "--format", "myhand", "--tz", "UTC", "--subject", "p8", "--conditions"])
        .arg(&map)
        .arg(&f)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && stderr.contains("codes.toml:3"), "{stderr}");
    assert!(!sb.data.join("p8").exists(), "nothing written");
}

/// Five classes × three reps in LibEMG's own spelling (`R_<rep>_C_<class>_EMG.csv`), channel
/// `class` high, and a `collection_details.json` with the names and the rate. Returns each
/// file's text by `(class, rep)`.
fn libemg_collection(dir: &Path) -> BTreeMap<(usize, usize), String> {
    std::fs::create_dir_all(dir).unwrap();
    let mut files = BTreeMap::new();
    for rep in 0..3 {
        for class in 0..5 {
            let text: String = (0..60)
                .map(|i| {
                    let row: Vec<String> = (0..8)
                        .map(|ch| (50 + if ch == class { 400 } else { 0 } + (i * 7 + ch * 3 + rep) % 11).to_string())
                        .collect();
                    row.join(",") + "\n"
                })
                .collect();
            std::fs::write(dir.join(format!("R_{rep}_C_{class}_EMG.csv")), &text).unwrap();
            files.insert((class, rep), text);
        }
    }
    let details = r#"{"num_motions": 5, "num_reps": 3, "classes": ["rest", "open", "close", "pinch", "point"],
                      "class_map": {"0": "rest", "1": "open", "2": "close", "3": "pinch", "4": "point"},
                      "sampling_rate": 100}"#;
    std::fs::write(dir.join("collection_details.json"), details).unwrap();
    files
}

#[test]
fn a_libemg_collection_imports_with_its_classes_evaluates_and_exports_back_the_same_files() {
    let sb = Sandbox::new();
    let folder = sb.path("collection");
    let files = libemg_collection(&folder);
    let import = || sb.cmd().args(["import", "--format", "libemg", "--subject", "p5"]).arg(&folder).output().unwrap();
    let out = import();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("imported 3 recording(s)") && stdout.contains("pinch 60, point 60"), "{stdout}");
    let session = sb.data.join("p5").read_dir().unwrap().next().unwrap().unwrap().path();
    let meta: Value = serde_json::from_str(&std::fs::read_to_string(session.join("session.json")).unwrap()).unwrap();
    assert_eq!(meta["classes"], serde_json::json!(["rest", "open", "close", "pinch", "point"]));
    let recordings = meta["recordings"].as_array().unwrap();
    assert_eq!(recordings.len(), 3, "one recording per rep");
    assert_eq!(recordings[0]["samples_per_label"], serde_json::json!([60, 60, 60, 60, 60]));
    assert_eq!(recordings[2]["source"]["name"], "R_2_C_*_EMG.csv");

    // Every class trains and is scored: rep 0 → rep 2.
    let out = sb
        .cmd()
        .args(["evaluate", "--train", "subject=p5,recording=*R_0*", "--test", "subject=p5,recording=*R_2*", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let e: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(e["classes"], meta["classes"]);
    assert_eq!(e["window"]["confusion"]["counts"].as_array().unwrap().len(), 5);
    assert!(e["window"]["accuracy"].as_f64().unwrap() > 0.9, "{}", e["window"]);
    let table = sb
        .cmd()
        .args(["evaluate", "--train", "subject=p5,recording=*R_0*", "--test", "subject=p5,recording=*R_2*"])
        .output()
        .unwrap();
    let table = String::from_utf8_lossy(&table.stdout);
    assert!(table.lines().nth(1).unwrap().ends_with("rest   open  close  pinch  point"), "{table}");
    let out = sb
        .cmd()
        .args(["evaluate", "--model", "forest", "--train", "recording=*R_0*", "--test", "recording=*R_2*"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("label 3 is past relax/open/close"), "{err}");

    // Exported again, the same samples come back under LibEMG's later spelling.
    sb.export(&session, "libemg", "again", &[]);
    for ((class, rep), text) in &files {
        let back = std::fs::read_to_string(sb.path("again").join(format!("C_{class}_R_{rep}_emg.csv"))).unwrap();
        assert_eq!(&back, text, "class {class} rep {rep}");
    }
    let details: Value =
        serde_json::from_str(&std::fs::read_to_string(sb.path("again/collection_details.json")).unwrap()).unwrap();
    assert_eq!(details["classes"], meta["classes"]);
    assert_eq!(details["num_motions"], 5);

    // The same collection twice is noticed; a folder without a rate is refused, naming what to give.
    let err = String::from_utf8_lossy(&import().stderr).into_owned();
    assert!(err.contains("was imported before"), "{err}");
    std::fs::remove_file(folder.join("collection_details.json")).unwrap();
    let err = String::from_utf8_lossy(&import().stderr).into_owned();
    assert!(err.contains("give --rate HZ"), "{err}");
}

/// A MyHand-layout file with five gestures keeps every row; `--classes` names them, and too few
/// names are refused before anything is written.
#[test]
fn a_five_gesture_file_keeps_every_row_and_takes_its_class_names() {
    let sb = Sandbox::new();
    let mut text = String::from("gt,time_elapsed,emg0,emg1,emg2,emg3,emg4,emg5,emg6,emg7\n");
    for i in 0..500 {
        let gt = (i / 50) % 5;
        text += &format!("{gt},{:.2},{},5,5,5,5,5,5,5\n", i as f64 * 0.01, 100 * gt + 7);
    }
    let file = sb.path("p6_gestures.csv");
    std::fs::write(&file, text).unwrap();
    let import = |names: &str| {
        sb.cmd()
            .args(["import", "--format", "myhand", "--tz", "UTC", "--subject", "p6", "--classes", names])
            .arg(&file)
            .output()
            .unwrap()
    };
    let out = import("a,b");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("2 class name(s) given (a, b), but the files hold labels up to 4"),
        "{err}"
    );
    assert!(!sb.data.join("p6").exists() || sb.data.join("p6").read_dir().unwrap().next().is_none(), "nothing written");
    let out = import("rest,open,close,pinch,point");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let session = sb.data.join("p6").read_dir().unwrap().next().unwrap().unwrap().path();
    let meta: Value = serde_json::from_str(&std::fs::read_to_string(session.join("session.json")).unwrap()).unwrap();
    assert_eq!(meta["classes"], serde_json::json!(["rest", "open", "close", "pinch", "point"]));
    assert_eq!(meta["recordings"][0]["samples_per_label"], serde_json::json!([100, 100, 100, 100, 100]));
    let show = sb.cmd().args(["sessions", "show"]).arg(&session).output().unwrap();
    let show = String::from_utf8_lossy(&show.stdout);
    assert!(show.contains("   pinch   point  source") && show.contains("     100     100  p6_gestures.csv"), "{show}");
}

/// An imported file's further columns survive a myhand export, and the zeros it writes for an
/// unused sensor suite re-import as no suite, not as sensors that read zero.
#[test]
fn a_myhand_export_keeps_extra_columns_and_re_imports_without_a_zero_sensor_suite() {
    let sb = Sandbox::new();
    let with_quality = NEWER_HEADERS[1].replace(",futek,", ",futek,emg_quality,");
    let text = newer_layout_file(NEWER_HEADERS[1], 400, 1_757_000_000_000_000_000, 0);
    let text = common::lab::rewrite_rows(&text, |_, cells| cells.insert(5, "0.5".into()));
    let text = text.replacen(NEWER_HEADERS[1], &with_quality, 1);
    let futek = |path: &Path| -> Vec<f64> { columns(path, &["futek"]).iter().map(|r| r[0].parse().unwrap()).collect() };
    let file = sb.path("p15_1.csv");
    std::fs::write(&file, &text).unwrap();
    let out = sb.import(&[&file], "S4");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let session = only_session(&sb, "S4");
    let out = sb.export(&session, "myhand", "out", &[]);
    assert!(out.contains("left out (`emg` in the name): `emg_quality`"), "{out}");
    let exported = sb.path("out").join(files_in(&sb.path("out"))[0].clone());
    assert_eq!(header(&exported), format!("{LAB_HEADER},futek"));
    assert_eq!(futek(&exported), futek(&file), "the values, row for row");

    let out = sb.import(&[&exported], "S5");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let again = only_session(&sb, "S5");
    let meta = session_json(&again);
    let csv = again.join(meta["recordings"][0]["file"].as_str().unwrap());
    let stored = header(&csv);
    let suite = ["pressure0", "pressure1", "imu_roll", "shoulder_tension"];
    assert!(!stored.split(',').any(|c| suite.contains(&c)), "no sensor suite: {stored}");
    assert!(stored.ends_with(",futek"), "{stored}");
    assert_eq!(futek(&csv), futek(&file));
}

/// `--tz local` reads each file at this machine's zone on the file's own date: a summer file
/// and a winter file of Berlin get +02:00 and +01:00, whatever today's offset is.
#[test]
fn tz_local_takes_each_files_offset_at_its_own_date() {
    let sb = Sandbox::new();
    // 2025-07-01 10:00 and 2025-12-01 10:00 UTC.
    let (summer_utc, winter_utc) = (1_751_364_000_000_000_000i128, 1_764_583_200_000_000_000i128);
    let summer = sb.path("p9_open_only.csv");
    let winter = sb.path("p9_close_only.csv");
    std::fs::write(&summer, newer_layout_file(NEWER_HEADERS[0], 400, summer_utc, 2)).unwrap();
    std::fs::write(&winter, newer_layout_file(NEWER_HEADERS[0], 400, winter_utc, 1)).unwrap();
    let out = sb
        .cmd()
        .env("TZ", "Europe/Berlin")
        .args(["import", "--format", "myhand", "--tz", "local", "--subject", "p9"])
        .args([&summer, &winter])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("UTC+01:00 / +02:00") && stdout.contains("each file's date"), "{stdout}");
    let session = only_session(&sb, "p9");
    let meta = session_json(&session);
    for (name, src, offset, utc) in
        [("p9_open_only.csv", &summer, "+02:00", summer_utc), ("p9_close_only.csv", &winter, "+01:00", winter_utc)]
    {
        let r = meta["recordings"].as_array().unwrap().iter().find(|r| r["source"]["name"] == name).unwrap();
        assert_eq!(r["source"]["utc_offset"], offset, "{name}");
        let stored = columns(&session.join(r["file"].as_str().unwrap()), &["current_time"])[0][0].clone();
        assert_eq!(parse_lab(&stored), utc, "{name}: stored as the true UTC time");
        assert_ne!(columns(src, &["current_time"])[0][0], stored);
    }
}
