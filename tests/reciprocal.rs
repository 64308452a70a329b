//! Reciprocal learning end to end in headless mode: two iterations, models, metrics and figures
//! on disk, and the frozen-bars control over the simulated cohort: the same sessions, in which
//! the simulated subject sees nothing of the classifier and so learns less.

use orthotact::config::Library;
use orthotact::headless::{HeadlessOptions, Report, run};

fn session(subject: &str, data: &std::path::Path, tsne: usize) -> Report {
    session_with(&Library::load(None).unwrap(), "reciprocal", subject, data, tsne)
}

fn session_with(lib: &Library, protocol: &str, subject: &str, data: &std::path::Path, tsne: usize) -> Report {
    run(
        lib,
        HeadlessOptions {
            protocol: protocol.into(),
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
        // Every figure has its PNG copy beside it, for viewers without SVG.
        if let Some(stem) = f.strip_suffix(".svg") {
            let png = std::fs::read(s.join("reports").join(format!("{stem}.png"))).unwrap();
            assert!(png.starts_with(b"\x89PNG") && png.len() > 2000, "{stem}.png");
        }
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
    assert!((0.4..=1.0).contains(&a1) && (0.4..=1.0).contains(&a2), "{a1:.3} → {a2:.3}");
}

#[test]
fn live_bars_teach_more_than_frozen_bars_over_the_cohort() {
    // What the code must earn, in the direction docs/results.md reports (live minus frozen at
    // iteration 2 is +1.2 to +3.8 points for every subject): the experiment's own control, the
    // same subject and seed with the bars frozen, for the five simulated subjects. Iteration 1
    // has no feedback, so it is the same session to the sample; after it, only what the bars
    // show differs, and five of five above is a sign test's p = 1/32.
    let lib = Library::load(None).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let subjects: Vec<String> = (1..=5).map(|k| format!("S{k}")).collect();
    let progress = orthotact::jobs::Progress::unwatched();
    let rows = orthotact::experiment::reciprocal::run(&lib, &subjects, 1, dir.path(), &progress).unwrap();
    let mut pairs = Vec::new();
    for row in &rows {
        let frozen = row.frozen_bars.as_deref().unwrap();
        assert_eq!(row.accuracy[0], frozen[0], "{}: iteration 1 is the same session", row.subject);
        pairs.push((row.accuracy[1], frozen[1]));
    }
    let p = orthotact::stats::sign_test_greater(pairs.iter().copied()).unwrap();
    assert!(p < 0.05, "live above frozen bars at iteration 2: p = {p:.3} over {pairs:?}");
    let frozen_meta = walk_for(dir.path(), "session.json")
        .into_iter()
        .filter(|m| std::fs::read_to_string(m).unwrap().contains(r#""bars": "frozen""#))
        .count();
    assert_eq!(frozen_meta, 5, "each control session records its sham bars");
}

fn walk_for(dir: &std::path::Path, name: &str) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(walk_for(&p, name));
        } else if p.file_name().is_some_and(|f| f == name) {
            out.push(p);
        }
    }
    out
}
