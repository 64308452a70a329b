//! The thesis comparisons as commands: one subject of the SemiEMG experiment end to end, and the
//! table beside the paper's numbers.

mod common;

use orthotact::config::Library;
use orthotact::experiment::semiemg;
use orthotact::jobs::Progress;
use std::sync::{Arc, Mutex};

#[test]
fn one_subject_of_the_semiemg_experiment_scores_every_method() {
    let data = tempfile::tempdir().unwrap();
    let lib = Library::load(None).unwrap();
    let progress = orthotact::jobs::Progress::unwatched();
    let outcome = semiemg::run(&lib, &["S4".to_owned(), "S2".to_owned()], &[1], data.path(), &progress).unwrap();
    assert_eq!(outcome.rows.len(), 2);
    // What the code must earn, in the direction docs/results.md reports (SE-partial 85.4 against
    // SM-partial 76.0 over 45 test sets): the EMG-only LDA above the frozen multimodal ensemble
    // on the held-out test sets, every one of the six (sign test, p = 1/64).
    let pairs: Vec<(f64, f64)> = outcome.rows.iter().flat_map(|r| r.test_sets.iter().map(|t| (t[1], t[2]))).collect();
    let p = orthotact::stats::sign_test_greater(pairs.iter().copied()).unwrap();
    assert!(p < 0.05, "SE-partial above SM-partial: p = {p:.3} over {pairs:?}");
    for row in &outcome.rows {
        assert!(row.decision_accuracy.iter().all(|a| (0.4..=1.0).contains(a)), "{row:?}");
        // DSSM adapts on the three held-out data sets' unlabelled stream; SM stays frozen.
        assert!(row.dssm_updates > 0, "{row:?}");
        assert_ne!(row.accuracy[3], row.accuracy[2], "the updates change DSSM's decisions: {row:?}");
    }
    // The thesis's scoring over each of the three held-out complete data sets, the tests over them;
    // the whole-session figure is the test sets' pooled time points.
    assert_eq!(outcome.test_sets, 6, "3 test sets × 2 sessions");
    for row in &outcome.rows {
        assert_eq!(row.test_sets.len(), 3, "{row:?}");
        let (lo, hi) = row.test_sets.iter().fold((1.0f64, 0.0f64), |(a, b), t| (a.min(t[0]), b.max(t[0])));
        assert!((lo - 1e-9..=hi + 1e-9).contains(&row.accuracy[0]), "pooled between its sets: {row:?}");
        assert_ne!(row.accuracy, row.live, "every time point unfiltered is not the 5 Hz filtered decisions");
    }
    let table = semiemg::render(&outcome);
    assert!(table.contains("DSSM-partial") && table.contains("live‡") && table.contains("over test sets"), "{table}");
    // The reference column is there, and marked as not the paper's.
    assert!(table.contains("SM-full*") && table.contains("* not in the paper"), "{table}");
    // The sessions were scratch: nothing is left in the store.
    let left: Vec<_> = walk(data.path()).into_iter().filter(|p| p.extension().is_some_and(|e| e == "csv")).collect();
    assert!(left.is_empty(), "{left:?}");
}

fn walk(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        if p.is_dir() { out.extend(walk(&p)) } else { out.push(p) }
    }
    out
}

/// The abbreviated sessions of S4 and S5 on two visits, made once for the neural experiments.
fn small_corpus() -> &'static [orthotact::learn::corpus::RecordingRef] {
    use orthotact::experiment::metaemg;
    static CORPUS: std::sync::OnceLock<(tempfile::TempDir, Vec<orthotact::learn::corpus::RecordingRef>)> =
        std::sync::OnceLock::new();
    &CORPUS
        .get_or_init(|| {
            let data = tempfile::tempdir().unwrap();
            let lib = Library::load(None).unwrap();
            let subjects = vec!["S4".to_owned(), "S5".to_owned()];
            let refs = metaemg::sim_corpus(&lib, ["abbreviated"; 2], &subjects, 1, data.path()).unwrap();
            // Made once: a second call reuses the sessions.
            assert_eq!(metaemg::sim_corpus(&lib, ["abbreviated"; 2], &subjects, 1, data.path()).unwrap(), refs);
            (data, refs)
        })
        .1
}

#[test]
fn metaemg_runs_both_scenarios_on_a_small_corpus() {
    use orthotact::experiment::metaemg::{self, Scenario};
    let refs = small_corpus();
    assert_eq!(refs.len(), 8, "two recordings × two visits × two subjects");
    // Session: the second visit's two recordings; subject: all four of S4's.
    for (scenario, tasks) in [(Scenario::Session, 2), (Scenario::Subject, 4)] {
        let opts = common::tiny_metaemg(scenario);
        let seen = Arc::new(Mutex::new(Vec::new()));
        let log = seen.clone();
        let progress = Progress::to(move |f, what| log.lock().unwrap().push((f, what)));
        let row = metaemg::run_subject(refs, "S4", &opts, 1, &progress).unwrap();
        assert_eq!(row.tasks, tasks);
        assert!(row.accuracy.iter().all(|a| (0.0..=1.0).contains(a)), "{row:?}");
        assert!(row.accuracy[3] > 0.4, "pretrained and fine-tuned beats chance: {row:?}");
        // Meta-training says its epochs as it goes, and the fraction only grows.
        let seen = seen.lock().unwrap();
        let epochs = seen.iter().filter(|(_, w)| w.starts_with("meta-training epoch")).count();
        assert_eq!(epochs, opts.maml.epochs, "{seen:?}");
        assert!(seen.windows(2).all(|w| w[0].0 <= w[1].0) && seen.iter().all(|(f, _)| (0.0..=1.0).contains(f)));
    }
    // Cancelled during meta-training, the experiment stops with an error that says so.
    let opts = common::tiny_metaemg(Scenario::Subject);
    let stop = Progress::until(|_, what| !what.starts_with("meta-training epoch 1/"));
    let err = metaemg::run(refs, &["S4".to_owned(), "S5".to_owned()], &opts, 1, &stop).unwrap_err();
    assert!(err.to_string().contains("cancelled"), "{err}");
}

#[test]
fn metaemg_meta_trains_from_random_weights_or_from_the_pooled_pretraining() {
    use orthotact::experiment::metaemg::{self, MetaInit, Options, Scenario};
    let mut opts = Options::small(Scenario::Subject);
    opts.model.window = 50;
    opts.model.hidden = [16, 8];
    opts.spec.window = 50;
    opts.spec.stride = 25;
    opts.pretrain_epochs = 3;
    opts.converged_epochs = 3;
    // No meta-epochs: MetaEMG's weights are its starting point, and it adapts them exactly as a
    // baseline adapts its own (the same Adam steps), so it scores as that baseline does.
    opts.maml.epochs = 0;
    let (no_pretraining, pretraining, meta) = (0, 2, 4);
    for (init, same_as) in [(MetaInit::Random, no_pretraining), (MetaInit::Pretrained, pretraining)] {
        opts.meta_init = init;
        let row = metaemg::run_subject(small_corpus(), "S5", &opts, 1, &Progress::unwatched()).unwrap();
        assert_eq!(row.accuracy[meta], row.accuracy[same_as], "{init:?}: {row:?}");
    }
}

#[test]
fn the_chatemg_comparison_scores_every_classifier_and_method() {
    use orthotact::experiment::chatemg::{self, Options, Scenario};
    let data = tempfile::tempdir().unwrap();
    let refs = small_corpus();
    let subjects = vec!["S4".to_owned()];
    let mut opts = Options::small(Scenario::Session);
    opts.generator.context = 64;
    opts.generator.width = 16;
    opts.generator.blocks = 1;
    opts.training.iterations = 10;
    opts.training.warmup = 2;
    opts.spec.window = 64;
    opts.spec.stride = 32;
    opts.corpus_stride = 64;
    opts.synthetic = 4;
    opts.prompt = 40;
    opts.trees = 5;
    // Full windows (the default) cost the forest minutes here; the test checks the machinery.
    opts.classifier_pool = 8;
    opts.epochs = 3;
    opts.pretrain_epochs = 2;
    opts.finetune_epochs = 2;
    let models = data.path().join("models");
    let notes = |into: &Arc<Mutex<Vec<String>>>| {
        let into = into.clone();
        Progress::unwatched().with_notes(move |l| into.lock().unwrap().push(l))
    };
    let lines = Arc::new(Mutex::new(Vec::new()));
    let outcome = chatemg::run(refs, &subjects, &opts, 1, &models, &notes(&lines)).unwrap();
    let lines = lines.lock().unwrap();
    let row = &outcome.rows[0];
    assert_eq!(row.tasks.len(), 2, "the second visit's two recordings");
    assert!(row.accuracy.iter().flatten().all(|a| (0.0..=1.0).contains(a)), "{row:?}");
    assert!(row.accuracy[0][1] > 0.4, "LDA on the corpus beats chance: {row:?}");
    assert!(outcome.p_over_self.iter().all(|p| p.is_some_and(|p| (0.0..=1.0).contains(&p))));
    let table = chatemg::render(&outcome);
    assert!(table.contains("0.54 / 0.61 / 0.67") && table.contains("ChatEMG > Self: p = "), "{table}");
    assert_eq!(lines.iter().filter(|l| l.contains("ChatEMG `")).count(), 3, "three generators trained: {lines:?}");
    // A second run reuses the generators it trained; another training budget retrains them.
    let (corpus, _) = chatemg::split(refs, "S4", Scenario::Session).unwrap();
    let dir = chatemg::models_dir(&models, Scenario::Session, "S4");
    let again = Arc::new(Mutex::new(Vec::new()));
    chatemg::generators(&corpus, &opts, &dir, &notes(&again)).unwrap();
    assert!(again.lock().unwrap().is_empty(), "{again:?}");
    opts.training.iterations = 3;
    chatemg::generators(&corpus, &opts, &dir, &notes(&again)).unwrap();
    assert_eq!(again.lock().unwrap().len(), 3, "{again:?}");
    // The classifiers and the generator must agree on the window.
    opts.spec.window = 32;
    let err = chatemg::run_subject(refs, "S4", &opts, 1, &models, &Progress::unwatched()).unwrap_err().to_string();
    assert!(err.contains("64-frame") && err.contains("32"), "{err}");
}
