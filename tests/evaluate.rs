//! `orthotact evaluate` through the real binary: scikit-learn's numbers on the lab's 2022
//! recordings, the scenarios' splits, and errors that say what a selection lacks.

mod common;

use assert_cmd::Command;
use common::lab::{NEWER_HEADERS, newer_layout_file};
use serde_json::Value;
use std::path::PathBuf;
use tempfile::TempDir;

struct Store {
    _dir: TempDir,
    data: PathBuf,
}

impl Store {
    fn new() -> Store {
        let dir = TempDir::new().unwrap();
        let data = dir.path().join("data");
        Store { _dir: dir, data }
    }

    fn cmd(&self) -> Command {
        let mut c = Command::cargo_bin("orthotact").unwrap();
        c.arg("--data-dir").arg(&self.data).env("NO_COLOR", "1");
        c
    }

    fn import(&self, subject: &str, files: &[PathBuf]) {
        let out = self
            .cmd()
            .args(["import", "--format", "myhand", "--tz", "UTC", "--subject", subject])
            .args(files)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }

    /// `evaluate ARGS --json`, which must succeed.
    fn evaluate(&self, args: &[&str]) -> Value {
        let out = self.cmd().arg("evaluate").args(args).arg("--json").output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        serde_json::from_slice(&out.stdout).unwrap()
    }

    /// `evaluate ARGS`, which must fail: its stderr.
    fn refused(&self, args: &[&str]) -> String {
        let out = self.cmd().arg("evaluate").args(args).output().unwrap();
        assert!(!out.status.success(), "{args:?} succeeded");
        String::from_utf8_lossy(&out.stderr).into_owned()
    }

    fn file(&self, name: &str, text: String) -> PathBuf {
        let p = self.data.parent().unwrap().join(name);
        std::fs::write(&p, text).unwrap();
        p
    }
}

fn shared_2022() -> Option<PathBuf> {
    orthotact::files::shared_data("myhand/2022")
}

#[test]
fn lda_on_the_2022_recordings_gives_scikit_learns_predictions() {
    let Some(root) = shared_2022() else { return };
    let store = Store::new();
    let mut by_subject: std::collections::BTreeMap<String, Vec<PathBuf>> = Default::default();
    for day in std::fs::read_dir(&root).unwrap() {
        for f in std::fs::read_dir(day.unwrap().path()).unwrap() {
            let f = f.unwrap().path();
            let subject = f.file_name().unwrap().to_string_lossy().split('_').next().unwrap().to_owned();
            by_subject.entry(subject).or_default().push(f);
        }
    }
    for (subject, files) in &by_subject {
        store.import(subject, files);
    }
    let e = store.evaluate(&["--scenario", "self", "--model", "lda"]);
    let fixture: Value = serde_json::from_str(include_str!("fixtures/evaluate_lda_2022.json")).unwrap();
    let want = fixture["files"].as_object().unwrap();
    let folds = e["folds"].as_array().unwrap();
    assert_eq!(folds.len(), want.len(), "one fold per recording");
    for fold in folds {
        let name = fold["name"].as_str().unwrap();
        let file = name.rsplit('/').next().unwrap();
        let w = &want[file];
        assert_eq!(fold["train_rows"], w["train_rows"], "{name}: the first round");
        assert_eq!(fold["window"]["samples"], w["test_rows"], "{name}: the rest");
        assert_eq!(fold["window"]["confusion"]["counts"], w["confusion"], "{name}: the same predictions");
        let (got, want) = (fold["window"]["accuracy"].as_f64().unwrap(), w["accuracy"].as_f64().unwrap());
        assert!((got - want).abs() < 1e-6, "{name}: accuracy {got} against scikit-learn's {want}");
        assert!(fold["live"]["samples"].as_u64().unwrap() * 19 < w["test_rows"].as_u64().unwrap(), "5 Hz of 100 Hz");
    }

    // MetaEMG adapts on each test part's first round: the `_short` file holds no second one and
    // is listed as not scored; the rest are (one member's files, meta-trained for 5 epochs: the
    // folds and what is scored are the point here, not the accuracy).
    let e = store.evaluate(&["--subject", "jx", "--scenario", "self", "--model", "metaemg", "--meta-epochs", "5"]);
    assert_eq!(e["model"]["meta_epochs"], 5, "{}", e["model"]);
    assert_eq!(e["folds"].as_array().unwrap().len(), 4);
    let skipped: Vec<&str> = e["skipped"].as_array().unwrap().iter().map(|s| s.as_str().unwrap()).collect();
    assert_eq!(skipped.len(), 1, "{skipped:?}");
    assert!(skipped.iter().all(|s| s.contains("_02_short.csv: holds no more than one round")), "{skipped:?}");
}

#[test]
fn raw_recordings_are_evaluated_as_the_drivers_envelope_and_scenarios_split_by_condition() {
    let store = Store::new();
    let names = ["p9_static_resting.csv", "p9_motor_hanging.csv"];
    let files: Vec<PathBuf> = names
        .iter()
        .enumerate()
        .map(|(k, n)| {
            // Files a minute apart: the same content would be refused as one file imported twice.
            let start = 1_680_013_252_470_000_000 + k as i128 * 60_000_000_000;
            store.file(n, newer_layout_file(NEWER_HEADERS[1], 2400, start, 0))
        })
        .collect();
    store.import("p9", &files);
    let e = store.evaluate(&["--subject", "p9", "--scenario", "condition"]);
    let folds = e["folds"].as_array().unwrap();
    assert_eq!(folds.len(), 2, "each condition trains once");
    assert!(folds[0]["name"].as_str().unwrap().contains("→ the others"), "{}", folds[0]["name"]);
    // 2400 raw samples become 1200 envelope rows: one file trains, the other tests.
    assert_eq!((folds[0]["train_rows"].as_u64(), folds[0]["window"]["samples"].as_u64()), (Some(1200), Some(1200)));
    let table = store.cmd().args(["evaluate", "--subject", "p9", "--scenario", "condition"]).output().unwrap();
    let table = String::from_utf8_lossy(&table.stdout);
    assert!(table.contains("hanging/motor-on → the others") && table.contains("mean of 2 fold(s)"), "{table}");

    // Window features rectify, so a feature model reads the raw samples themselves.
    let e = store.evaluate(&["--subject", "p9", "--scenario", "condition", "--model", "hudgins-lda"]);
    let fold = &e["folds"][0];
    assert_eq!((fold["train_rows"].as_u64(), fold["window"]["samples"].as_u64()), (Some(2400), Some(2400)));
    assert_eq!(e["model"]["input"]["features"]["set"], serde_json::json!(["MAV", "WL", "ZC", "SSC"]));
    let counts = fold["window"]["confusion"]["counts"].as_array().unwrap();
    let predicted = |k: usize| counts.iter().map(|row| row[k].as_u64().unwrap()).sum::<u64>();
    assert!(predicted(1) > 0 && predicted(2) > 0, "open and close are predicted, not relax everywhere: {counts:?}");

    // MetaEMG meta-trains on the other condition and adapts on each test recording's first round:
    // only the windows ending after it are scored (one every 10 samples of the 100 Hz envelope).
    let e = store.evaluate(&["--subject", "p9", "--scenario", "condition", "--model", "metaemg", "--meta-epochs", "5"]);
    assert_eq!(e["model"]["kind"], "metaemg");
    assert_eq!(e["folds"].as_array().unwrap().len(), 2);
    let scored = e["folds"][0]["window"]["samples"].as_u64().unwrap();
    let (windows, support) = ((1200 - 200) / 10 + 1, (600 - 200) / 10 + 1);
    assert_eq!(scored, windows - support, "the windows ending after the first round: {}", e["folds"][0]);
    assert_eq!(e["folds"][0]["train_rows"], windows, "the other condition's windows meta-train");
    assert!((0.0..=1.0).contains(&e["window_accuracy"].as_f64().unwrap()));

    // Any streamable set, from a model table; MFL (−∞ on a flat window) is refused by name.
    let good =
        store.file("rms.toml", "kind = \"lda\"\n[input.features]\nsamples = 100\nset = [\"RMS\", \"WAMP\"]\n".into());
    let e = store.evaluate(&["--subject", "p9", "--scenario", "self", "--model-config", good.to_str().unwrap()]);
    assert_eq!(e["model"]["input"]["features"]["set"], serde_json::json!(["RMS", "WAMP"]));
    let bad = store.file("mfl.toml", "kind = \"lda\"\n[input.features]\nsamples = 100\nset = [\"MFL\"]\n".into());
    let err = store.refused(&["--subject", "p9", "--model-config", bad.to_str().unwrap()]);
    assert!(err.contains("mfl.toml") && err.contains("MFL is −∞ on a flat window"), "{err}");
    let err = store.refused(&["--subject", "p9", "--meta-epochs", "5"]);
    assert!(err.contains("--meta-epochs: only --model metaemg"), "{err}");
}

#[test]
fn selections_and_scenarios_say_what_they_lack() {
    let store = Store::new();
    let f = store.file("p9_open_only.csv", newer_layout_file(NEWER_HEADERS[0], 1200, 1_680_013_252_470_000_000, 0));
    store.import("p9", &[f]);
    let err = store.refused(&["--scenario", "condition"]);
    assert!(err.contains("no fold could be scored: p9: the condition scenario needs two conditions"), "{err}");
    assert!(err.contains("open-only"), "{err}");
    let err = store.refused(&["--scenario", "session"]);
    assert!(err.contains("p9: the session scenario needs two sessions"), "{err}");
    let err = store.refused(&["--scenario", "subject"]);
    assert!(err.contains("needs two subjects"), "{err}");
    let err = store.refused(&["--subject", "p4"]);
    assert!(err.contains("no completed recording of `p4`") && err.contains("p9"), "{err}");
    let err = store.refused(&["--model", "semiemg"]);
    assert!(err.contains("SemiEMG needs the ipsilateral sensor columns") && err.contains("p9"), "{err}");
    let err = store.refused(&["--train", "subject=p9", "--test", "subject=p9,round=rest"]);
    assert!(err.contains("in both --train and --test"), "the training rows are never scored: {err}");
    let err = store.refused(&["--train", "subjet=p9", "--test", "subject=p9"]);
    assert!(err.contains("did you mean `subject`"), "{err}");

    // MetaEMG's tasks need windows on both sides of their split: 3 s of envelope hold none.
    let err = store.refused(&["--scenario", "self", "--model", "metaemg"]);
    assert!(err.contains("too short for a support and a query set of 200-sample windows (MetaEMG's tasks)"), "{err}");

    // The same split as `self`, spelled out.
    let custom = store.evaluate(&["--train", "subject=p9,round=first", "--test", "subject=p9,round=rest"]);
    let preset = store.evaluate(&["--scenario", "self"]);
    assert_eq!(custom["folds"][0]["window"], preset["folds"][0]["window"]);
    assert_eq!(custom["scenario"], "custom");
}

/// `experiment … --cohort store`: the store's own recordings, or an error that says what they
/// lack for the experiment asked for.
#[test]
fn experiments_run_on_the_stores_recordings_or_say_what_they_lack() {
    let store = Store::new();
    // Two imports of p9 (two sessions: day 1 and day 2 by their start), one of p8.
    for (k, (subject, name)) in
        [("p9", "p9_static_resting.csv"), ("p9", "p9_motor_hanging.csv"), ("p8", "p8_open_only.csv")]
            .into_iter()
            .enumerate()
    {
        let start = 1_680_013_252_470_000_000 + k as i128 * 86_400_000_000_000;
        let f = store.file(name, newer_layout_file(NEWER_HEADERS[k], 2400, start, 0));
        store.import(subject, &[f]);
    }
    let experiment = |args: &[&str]| store.cmd().arg("experiment").args(args).output().unwrap();
    let refused = |args: &[&str]| {
        let out = experiment(args);
        assert!(!out.status.success(), "{args:?} succeeded");
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let err = refused(&["semiemg", "--cohort", "store:p9"]);
    assert!(err.contains("SemiEMG needs the ipsilateral sensor columns; p9's recordings have none"), "{err}");
    let err = refused(&["reciprocal", "--cohort", "store"]);
    assert!(err.contains("needs a session with two evaluated iterations") && err.contains("p8"), "{err}");
    let err = refused(&["metaemg", "--cohort", "store:p8", "--scenario", "session"]);
    assert!(err.contains("p8: 1 training and 0 test recordings") && err.contains("a second visit"), "{err}");
    let err = refused(&["chatemg", "--cohort", "store:p8", "--scenario", "condition"]);
    assert!(err.contains("p8: 0 corpus and 0 test recordings") && err.contains("arm on the table"), "{err}");
    let err = refused(&["metaemg", "--cohort", "store:p4"]);
    assert!(err.contains("no completed recording of `p4`") && err.contains("p8, p9"), "{err}");
    let err = refused(&["metaemg", "--cohort", "lab"]);
    assert!(err.contains("use sim, sim:S1,S2…, store or store:SUBJECT"), "{err}");

    // The corpus: p9's two sessions are its two visits, its raw samples the driver's envelope.
    use orthotact::experiment::{Cohort, cohort, metaemg, store_corpus};
    let c = cohort("store:p9", &store.data).unwrap();
    assert_eq!(c, Cohort::Store(vec!["p9".into()]));
    let refs = store_corpus(&store.data, c.subjects()).unwrap();
    assert_eq!(
        refs.iter().map(|r| (r.day, r.condition.name())).collect::<Vec<_>>(),
        [(1, "resting/motor-off"), (2, "hanging/motor-on")]
    );
    let opts = common::tiny_metaemg(metaemg::Scenario::Session);
    let row = metaemg::run_subject(&refs, "p9", &opts, 1, &orthotact::jobs::Progress::unwatched()).unwrap();
    assert_eq!(row.tasks, 1, "day 2's one recording is the test");
    assert!(row.accuracy.iter().all(|a| (0.0..=1.0).contains(a)), "{row:?}");
}

/// The lab's sessions hold single-intent files (open-only, close-only): a fold whose training
/// part lacks a class is listed as not scored and the others go on; selections take lists and
/// negations; every fold reports the event metrics, and `--predictions` writes the per-timestep
/// predictions they come from.
#[test]
fn single_intent_files_are_passed_over_and_the_event_metrics_are_recomputable() {
    let store = Store::new();
    let start = 1_680_013_252_470_000_000;
    let full = newer_layout_file(NEWER_HEADERS[0], 2400, start, 0);
    // A close-only recording: the same cues with open replaced by relax.
    let close_only =
        common::lab::rewrite_rows(&newer_layout_file(NEWER_HEADERS[0], 2400, start + 60_000_000_000, 0), |_, cells| {
            if cells[0] == "1" {
                cells[0] = "0".into();
            }
        });
    let files = [
        store.file("p9_static_resting.csv", full),
        store.file("p9_close_only.csv", close_only),
        store.file("p9_static_hanging.csv", newer_layout_file(NEWER_HEADERS[0], 2400, start + 120_000_000_000, 0)),
    ];
    store.import("p9", &files);

    let e = store.evaluate(&["--scenario", "self"]);
    let folds = e["folds"].as_array().unwrap();
    assert_eq!(folds.len(), 2, "the two full recordings are scored");
    let skipped: Vec<&str> = e["skipped"].as_array().unwrap().iter().map(|s| s.as_str().unwrap()).collect();
    assert_eq!(skipped.len(), 1, "{skipped:?}");
    assert!(skipped[0].contains("p9_close_only.csv") && skipped[0].contains("holds no `open` sample"), "{skipped:?}");
    for key in ["raw_accuracy", "transition_accuracy", "transition_latency_ms", "transitions"] {
        assert!(e.get(key).is_some(), "pooled {key}: {e}");
        assert!(folds[0].get(key).is_some(), "per fold {key}");
    }
    assert_eq!(e["transition_rules"], serde_json::json!({"buffer_s": 4.0, "relax_allowed": true}));
    // Every change of `gt` after each file's first round is a transition: two rounds of four
    // segments, the second round's changes (relax→open→relax→close) are the test part's.
    let per_fold: Vec<u64> = folds.iter().map(|f| f["transitions"].as_u64().unwrap()).collect();
    assert_eq!(per_fold, [3, 3], "{per_fold:?}");
    assert_eq!(e["transitions"], 6);

    // The condition scenario runs too: the close-only condition's fold is passed over.
    let e = store.evaluate(&["--scenario", "condition"]);
    assert_eq!(e["folds"].as_array().unwrap().len(), 2);
    assert!(e["skipped"][0].as_str().unwrap().contains("close-only → the others"), "{}", e["skipped"]);

    // Lists and negations; the predictions a reviewer can recompute every figure from.
    let out = store.data.parent().unwrap().join("predictions");
    let e = store.evaluate(&[
        "--train",
        "recording=*static_resting*",
        "--test",
        "condition=!resting/motor-off|close-only",
        "--strict-transitions",
        "--predictions",
        out.to_str().unwrap(),
    ]);
    assert_eq!(e["folds"][0]["test"].as_array().unwrap().len(), 1, "hanging only: {}", e["folds"][0]["test"]);
    assert_eq!(e["transition_rules"], serde_json::json!({"buffer_s": 1.0, "relax_allowed": false}));
    let csvs: Vec<PathBuf> = std::fs::read_dir(&out).unwrap().map(|d| d.unwrap().path()).collect();
    assert_eq!(csvs.len(), 1, "{csvs:?}");
    let mut reader = csv::Reader::from_path(&csvs[0]).unwrap();
    assert_eq!(reader.headers().unwrap(), vec!["t", "gt", "prediction", "p_relax", "p_open", "p_close"]);
    let rows: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
    assert_eq!(rows.len() as u64, e["folds"][0]["window"]["samples"].as_u64().unwrap());
    let right = rows.iter().filter(|r| r[1] == r[2]).count() as f64 / rows.len() as f64;
    assert!((right - e["raw_accuracy"].as_f64().unwrap()).abs() < 1e-12, "raw accuracy from the CSV: {right}");
    let changes = rows.windows(2).filter(|w| w[0][1] != w[1][1]).count() as u64;
    assert_eq!(e["transitions"].as_u64(), Some(changes), "a transition at each change of gt");
    // Held decisions: the prediction changes only with a new decision (new probabilities), and
    // decisions come at 5 Hz (about every 20 rows of the 100 Hz envelope).
    let probs = |r: &csv::StringRecord| (r[3].to_owned(), r[4].to_owned(), r[5].to_owned());
    let decided = rows.windows(2).filter(|w| probs(&w[0]) != probs(&w[1])).count();
    assert!(decided <= rows.len() / 19 + 1, "{decided} decisions in {} rows", rows.len());
    for w in rows.windows(2) {
        assert!(w[0][2] == w[1][2] || probs(&w[0]) != probs(&w[1]), "a prediction changed between decisions");
    }

    // An empty selection writes nothing.
    let nothing = store.data.parent().unwrap().join("nothing");
    let err =
        store.refused(&["--train", "subject=p4", "--test", "subject=p9", "--predictions", nothing.to_str().unwrap()]);
    assert!(err.contains("--train matches no stored recording"), "{err}");
    assert!(!nothing.exists());
    let err = store.refused(&["--train", "subject=p9,round=first", "--test", "day=1|", "--json"]);
    assert!(err.contains("day: an empty value"), "{err}");
}

/// `--model reactemg` on a tiny budget: pretrained once on the other subject and kept, reused
/// on the next run; every adaptation scores the folds with the event metrics; a subject alone in
/// the store is not scored unless trained from scratch.
#[test]
fn reactemg_pretrains_once_adapts_and_scores_per_timestep() {
    use orthotact::experiment::evaluate::{self, ReactOptions, Scenario, Scoring, Selector};
    use orthotact::intent::reactemg::{Adapt, ReactConfig, TrainConfig};
    use orthotact::learn::pretrain::Pretraining;
    let store = Store::new();
    let start = 1_680_013_252_470_000_000;
    let p9 = store.file("p9_static_resting.csv", newer_layout_file(NEWER_HEADERS[0], 2400, start, 0));
    store.import("p9", &[p9]);
    let tiny = |adapt| ReactOptions {
        pretraining: Pretraining {
            config: ReactConfig { window_s: 1.0, patch: 4, width: 16, layers: 1, heads: 2, lora_rank: 2 },
            train: TrainConfig { epochs: 2, lr: 1e-3, batch: 16, stride_s: 0.5, seed: 1 },
            models: store.data.join(".models/reactemg"),
            device: tch::Device::Cpu,
        },
        adapt,
        adaptation: TrainConfig { epochs: 2, lr: 1e-3, batch: 16, stride_s: 0.5, seed: 2 },
        raw: false,
        sim_corpus: None,
    };
    let run = |opts: &ReactOptions| {
        let (cat, _) = orthotact::session::catalogue::catalogue_and_left_out(&store.data).unwrap();
        let folds = evaluate::scenario_folds(&cat, &Selector::default(), Scenario::Within).unwrap();
        evaluate::evaluate_reactemg(&cat, "self", &folds, opts, &Scoring::default(), &mut |_, _, _| {})
    };
    // One subject: nothing to pretrain on.
    let err = run(&tiny(Adapt::Full)).unwrap_err();
    assert!(format!("{err:#}").contains("no recording of another subject than p9 to pretrain on"), "{err:#}");
    let e = run(&tiny(Adapt::Scratch)).unwrap();
    assert_eq!(e.folds.len(), 1);
    assert!(e.events.transitions > 0 && (0.0..=1.0).contains(&e.events.raw_accuracy));
    // `--raw`: the raw samples themselves, twice as many as the envelope's; never pretrained.
    let raw = run(&ReactOptions { raw: true, ..tiny(Adapt::Scratch) }).unwrap();
    let samples = |e: &evaluate::Evaluation| e.folds[0].files[0].samples;
    assert_eq!(samples(&raw), 2 * samples(&e), "raw {} vs envelope {}", samples(&raw), samples(&e));
    let err = run(&ReactOptions { raw: true, ..tiny(Adapt::Lora) }).unwrap_err();
    assert!(format!("{err:#}").contains("--adapt scratch only"), "{err:#}");
    let p8 = store.file("p8_static_resting.csv", newer_layout_file(NEWER_HEADERS[0], 2400, start + 60_000_000_000, 0));
    store.import("p8", &[p8]);
    let e = run(&tiny(Adapt::Full)).unwrap();
    assert_eq!(e.folds.len(), 2);
    assert!(e.notes.iter().any(|n| n.contains("pretrained on 1 recording(s)")), "{:?}", e.notes);
    let kept: Vec<_> = std::fs::read_dir(store.data.join(".models/reactemg")).unwrap().collect();
    assert_eq!(kept.len(), 4, "one pretrained model per left-out subject: json and weights");
    for adapt in [Adapt::Lora, Adapt::Head, Adapt::None] {
        let e = run(&tiny(adapt)).unwrap();
        assert!(e.notes.iter().filter(|n| n.contains(", trained in")).count() == 2, "{adapt:?}: {:?}", e.notes);
        assert_eq!(e.folds.len(), 2, "{adapt:?}");
        assert_eq!(e.folds[0].window.samples, e.folds[0].files[0].samples);
    }
    // `--pretrain-sim`: another corpus than the store's (here a file standing in for the
    // simulated cohort's sessions) is pretrained on, alone in the store or not.
    let (cat, _) = orthotact::session::catalogue::catalogue_and_left_out(&store.data).unwrap();
    let stand_in = orthotact::learn::corpus::RecordingRef {
        subject: "S1".into(),
        day: 1,
        condition: cat[0].condition,
        path: cat[0].path.clone(),
    };
    let e = run(&ReactOptions { sim_corpus: Some(vec![stand_in]), ..tiny(Adapt::Lora) }).unwrap();
    assert!(
        e.notes.iter().any(|n| n.contains("pretrained on 1 recording(s) of the simulated cohort")),
        "{:?}",
        e.notes
    );

    // The kept store is not a subject of the store.
    let (cat, _) = orthotact::session::catalogue::catalogue_and_left_out(&store.data).unwrap();
    assert!(cat.iter().all(|r| !r.subject.starts_with('.')));
}

/// Item 6: a recording made with the band turned by two electrodes scores as the others once
/// `--compensate-shift` estimates the turn from its first round and undoes it.
#[test]
fn a_turned_band_is_estimated_and_undone() {
    let store = Store::new();
    // Open lights channels 1–2, close channels 5–6; the turned file has them 2 further round.
    let file = |name: &str, turn: usize, start: i128| {
        let text = newer_layout_file(NEWER_HEADERS[0], 4800, start, 0);
        let emg: Vec<usize> = (0..8).map(|c| common::lab::column(&text, &format!("emg{c}"))).collect();
        let body = common::lab::rewrite_rows(&text, |i, cells| {
            let active: &[usize] = match cells[0].as_str() {
                "1" => &[1, 2],
                "2" => &[5, 6],
                _ => &[],
            };
            for c in 0..8 {
                let sign = if i % 2 == 0 { 1 } else { -1 };
                let noise = ((i * 7 + c * 13) % 9) as i32;
                let level = if active.contains(&c) { 70 + noise } else { 8 + noise };
                cells[emg[(c + turn) % 8]] = (sign * level).to_string();
            }
        });
        store.file(name, body)
    };
    let start = 1_680_013_252_470_000_000;
    store.import(
        "p9",
        &[file("p9_static_resting.csv", 0, start), file("p9_static_hanging.csv", 2, start + 60_000_000_000)],
    );
    let split = ["--train", "condition=resting/motor-off", "--test", "condition=hanging/motor-off"];
    let plain = store.evaluate(&split);
    let mut args = split.to_vec();
    args.push("--compensate-shift");
    let undone = store.evaluate(&args);
    let note = undone["notes"][0].as_str().unwrap();
    assert!(note.contains("band turned about 2.0 electrodes clockwise") && note.contains("+2.0"), "{note}");
    let (before, after) = (plain["window_accuracy"].as_f64().unwrap(), undone["window_accuracy"].as_f64().unwrap());
    assert!(after > 0.95 && after > before + 0.2, "window accuracy {before:.2} turned, {after:.2} undone");
    let err = store.refused(&["--scenario", "self", "--model", "metaemg", "--compensate-shift"]);
    assert!(err.contains("not with metaemg yet"), "{err}");
}

/// `--augment chatemg`: the generators are trained on the other subject once and kept; their
/// windows join the training rows, weighed as the experiment weighs them; a subject alone in the
/// store is not scored, a feature model is refused.
#[test]
fn chatemg_augmentation_trains_its_generators_once_and_adds_synthetic_rows() {
    use orthotact::experiment::evaluate::{self, Augmentation, Scenario, Scoring, Selector};
    use orthotact::learn::chatemg::ChatEmgConfig;
    use orthotact::model_spec::ModelConfig;
    let store = Store::new();
    let start = 1_680_013_252_470_000_000;
    let p9 = store.file("p9_static_resting.csv", newer_layout_file(NEWER_HEADERS[0], 2400, start, 0));
    store.import("p9", &[p9]);
    let mut aug = Augmentation::new(store.data.join(".models/chatemg-evaluate"));
    aug.chatemg.generator = ChatEmgConfig { context: 64, width: 16, heads: 2, blocks: 1, ..ChatEmgConfig::small() };
    aug.chatemg.training.iterations = 4;
    aug.chatemg.training.eval_every = 2;
    aug.chatemg.synthetic = 2;
    aug.chatemg.prompt = 32;
    let run = |config: &ModelConfig| {
        let (cat, _) = orthotact::session::catalogue::catalogue_and_left_out(&store.data).unwrap();
        let folds = evaluate::scenario_folds(&cat, &Selector::default(), Scenario::Within).unwrap();
        evaluate::evaluate(&cat, "self", &folds, config, Some(&aug), &Scoring::default(), &mut |_, _, _| {})
    };
    let lda = ModelConfig::default();
    let err = format!("{:#}", run(&lda).unwrap_err());
    assert!(err.contains("no recording of another subject than p9 to train ChatEMG on"), "{err}");

    let p8 = store.file("p8_static_resting.csv", newer_layout_file(NEWER_HEADERS[0], 2400, start + 60_000_000_000, 0));
    store.import("p8", &[p8]);
    let e = run(&lda).unwrap();
    assert_eq!(e.folds.len(), 2);
    // 3 intents × 2 windows, each standing for 16 steps.
    let synthetic = e.notes.iter().filter(|n| n.contains("96 synthetic rows beside")).count();
    assert_eq!(synthetic, 2, "{:?}", e.notes);
    assert_eq!(e.model["augment"]["kind"], "chatemg");
    let kept = std::fs::read_dir(store.data.join(".models/chatemg-evaluate")).unwrap().count();
    assert_eq!(kept, 2, "one corpus per left-out subject");
    let err = run(&orthotact::model_spec::ModelPreset::HudginsLda.config().unwrap()).unwrap_err();
    assert!(format!("{err:#}").contains("--augment chatemg: for models on single time steps"), "{err:#}");
}
