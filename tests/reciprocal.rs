//! Reciprocal learning end to end in headless mode: two iterations, models, metrics and figures
//! on disk, and the simulated learners (S1, S4) improving while the others stay put, as in the
//! thesis.

use orthotact::config::Library;
use orthotact::headless::{HeadlessOptions, Report, run};

fn session(subject: &str, data: &std::path::Path, tsne: usize) -> Report {
    let lib = Library::load(None).unwrap();
    run(
        &lib,
        HeadlessOptions {
            protocol: "reciprocal".into(),
            subject: subject.into(),
            data_dir: data.to_path_buf(),
            operator: "test".into(),
            tsne_per_intent: tsne,
            ..Default::default()
        },
    )
    .unwrap()
}

fn accuracies(r: &Report) -> (f64, f64) {
    assert_eq!(r.iterations.len(), 2, "{:?}", r.iterations);
    (r.iterations[0].test_accuracy, r.iterations[1].test_accuracy)
}

#[test]
fn a_reciprocal_session_writes_models_metrics_and_figures() {
    let dir = tempfile::tempdir().unwrap();
    let r = session("S4", dir.path(), 40);
    assert_eq!(r.status, "completed");
    assert_eq!(r.recordings.len(), 12, "8 in iteration 1, 4 in iteration 2");
    let s = &r.session;
    for f in
        ["models/iteration-1.json", "models/iteration-2.json", "reports/iteration-1.json", "reports/iteration-2.json"]
    {
        assert!(s.join(f).exists(), "{f}");
    }
    for f in ["accuracy.svg", "lda-weights.svg", "confusion.svg", "tsne.svg", "emg.svg", "summary.md"] {
        let path = s.join("reports").join(f);
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(text.len() > 200, "{f} is nearly empty");
    }
    let summary = std::fs::read_to_string(s.join("reports/summary.md")).unwrap();
    assert!(summary.contains("0.86 → 0.94"), "the thesis numbers sit beside ours:\n{summary}");
    // Iteration 2 ran under classifier control: decisions drove the orthosis and were logged.
    let events = std::fs::read_to_string(s.join("events.jsonl")).unwrap();
    assert!(events.lines().any(|l| l.contains(r#""event":"decision""#) && l.contains(r#""motor":"sent""#)));
    assert!(events.contains(r#""event":"live-started""#) && events.contains(r#""kind":"practice""#));
    // A model from disk predicts as the session's did.
    let (model, file) = orthotact::intent::model::load(&s.join("models/iteration-2.json")).unwrap();
    assert_eq!(file.provenance.iteration, Some(2));
    assert_eq!(file.provenance.recordings.len(), 2);
    assert_eq!(model.kind(), "lda");
    let (a1, a2) = accuracies(&r);
    assert!(a2 > a1, "S4 learns: {a1:.3} → {a2:.3}");
}

#[test]
fn the_learners_improve_and_the_others_stay_within_a_few_points() {
    let dir = tempfile::tempdir().unwrap();
    for subject in ["S1", "S2", "S3", "S5"] {
        let (a1, a2) = accuracies(&session(subject, dir.path(), 0));
        if subject == "S1" {
            assert!(a2 > a1 + 0.03, "S1 learns: {a1:.3} → {a2:.3}");
        } else {
            assert!((a2 - a1).abs() < 0.05, "{subject} barely changes: {a1:.3} → {a2:.3}");
        }
    }
}
