//! New-subject onboarding: one round per condition, ChatEMG synthetic data, a classifier on
//! real and synthetic data, then practice — headless, with small untrained ChatEMG models
//! (generation is what is tested here, not its quality).

mod common;

use orthotact::config::{Definition, Library};
use orthotact::headless::{HeadlessOptions, run};
use orthotact::learn::chatemg::{ChatEmg, ChatEmgConfig, ChatEmgFile, TrainConfig, save_model};

fn library(models: &std::path::Path, per_intent: u32) -> Library {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/protocols/onboarding.toml"))
        .unwrap()
        .replace("models = \"chatemg\"", &format!("models = {:?}", models.display().to_string()))
        .replace("per_intent = 1000", &format!("per_intent = {per_intent}"))
        .replace("prompt = 150", "prompt = 40")
        .replace("seconds = 120", "seconds = 10");
    let mut lib = Library::load(None).unwrap();
    common::with_protocol(&mut lib, "onboarding-test", &text);
    lib
}

fn options(data: &std::path::Path) -> HeadlessOptions {
    HeadlessOptions {
        protocol: "onboarding-test".into(),
        subject: "H1".into(),
        data_dir: data.to_path_buf(),
        operator: "test".into(),
        tsne_per_intent: 0,
        ..Default::default()
    }
}

fn models(dir: &std::path::Path) {
    let config = ChatEmgConfig { context: 64, width: 16, heads: 2, blocks: 1, ..ChatEmgConfig::small() };
    for intent in orthotact::vocab::Intent::ALL {
        let m = ChatEmg::new(config, intent.label() as i64, tch::Device::Cpu);
        let file = ChatEmgFile {
            format: String::new(),
            version: 1,
            config,
            intent,
            training: TrainConfig::paper(),
            report: None,
            provenance: Default::default(),
            weights: String::new(),
        };
        save_model(&m, &file, dir, intent.name()).unwrap();
    }
}

#[test]
fn onboarding_trains_on_real_and_synthetic_data_and_practises() {
    let tmp = tempfile::tempdir().unwrap();
    let models_dir = tmp.path().join("chatemg");
    std::fs::create_dir_all(&models_dir).unwrap();
    models(&models_dir);
    let report = run(&library(&models_dir, 5), options(&tmp.path().join("data"))).unwrap();
    assert_eq!(report.status, "completed");
    let s = &report.session;
    for intent in ["relax", "open", "close"] {
        let csv = std::fs::read_to_string(s.join(format!("recordings/synthetic_it0_{intent}.csv"))).unwrap();
        assert_eq!(csv.lines().count(), 1 + 5 * 64, "{intent}: 5 sequences of 64 frames");
    }
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(s.join("session.json")).unwrap()).unwrap();
    let synthetic = meta["recordings"].as_array().unwrap().iter().filter(|r| r["synthetic"] == true).count();
    assert_eq!(synthetic, 3);
    // The classifier learned from the four real recordings and the three synthetic files.
    let (_, file) = orthotact::intent::model::load(&s.join("models/iteration-0.json")).unwrap();
    assert_eq!(file.provenance.recordings.len(), 7, "{:?}", file.provenance.recordings);
    let events = std::fs::read_to_string(s.join("events.jsonl")).unwrap();
    assert!(events.contains(r#""event":"synthetic-generated""#) && events.contains(r#""kind":"practice""#));
    // Exports and reports carry only what was recorded.
    use orthotact::session::export::{ExportFormat, ExportOptions, export_session};
    let out = tmp.path().join("export");
    export_session(s, &ExportOptions { format: ExportFormat::Jsonl, out: out.clone(), anonymize: false, force: false })
        .unwrap();
    let exported: String = std::fs::read_dir(&out)
        .unwrap()
        .flatten()
        .map(|e| std::fs::read_to_string(e.path()).unwrap_or_default())
        .collect();
    // The first line is the session's metadata (which lists the synthetic files, flagged); no
    // sample line comes from them.
    let samples: Vec<&str> = exported.lines().skip(1).collect();
    assert!(!samples.is_empty());
    assert!(!samples.iter().any(|l| l.contains("synthetic")), "synthetic files are not exported as recordings");
    let summary = std::fs::read_to_string(s.join("reports/summary.md")).unwrap();
    assert!(summary.contains("| recordings completed | 4 |"), "{summary}");
}

#[test]
fn without_chatemg_models_onboarding_goes_on_with_the_real_recordings() {
    let tmp = tempfile::tempdir().unwrap();
    let report = run(&library(&tmp.path().join("missing"), 5), options(&tmp.path().join("data"))).unwrap();
    assert_eq!(report.status, "completed");
    assert!(
        report.faults.iter().any(|f| f.contains("no synthetic data") && f.contains("chatemg train")),
        "{:?}",
        report.faults
    );
    let (_, file) = orthotact::intent::model::load(&report.session.join("models/iteration-0.json")).unwrap();
    assert_eq!(file.provenance.recordings.len(), 4);
}

#[test]
fn onboarding_can_train_a_window_classifier_that_drives_practice() {
    let tmp = tempfile::tempdir().unwrap();
    let models_dir = tmp.path().join("chatemg");
    std::fs::create_dir_all(&models_dir).unwrap();
    models(&models_dir);
    let mut lib = library(&models_dir, 3);
    let text = lib.protocols.last().unwrap().text.replace(
        "model = { kind = \"lda\" }",
        "model = { kind = \"forest\", trees = 10, input = { window = { samples = 64, pool = 8 } } }",
    );
    let entry = lib.protocols.last_mut().unwrap();
    entry.value = orthotact::protocol::Protocol::parse("onboarding.toml", &text).unwrap();
    entry.text = text;
    let report = run(&lib, options(&tmp.path().join("data"))).unwrap();
    assert_eq!(report.status, "completed", "{:?}", report.faults);
    let (model, file) = orthotact::intent::model::load(&report.session.join("models/iteration-0.json")).unwrap();
    assert_eq!(model.kind(), "forest");
    assert_eq!(file.provenance.recordings.len(), 7, "real and synthetic recordings");
    assert!(file.description.contains("8 × 8 windows"), "{}", file.description);
    let events = std::fs::read_to_string(report.session.join("events.jsonl")).unwrap();
    assert!(events.contains(r#""kind":"practice""#));
}
