//! The thesis comparisons as commands: one subject of the SemiEMG experiment end to end, and the
//! table beside the paper's numbers.

use orthotact::config::Library;
use orthotact::experiment::semiemg;

#[test]
fn one_subject_of_the_semiemg_experiment_scores_every_method() {
    let data = tempfile::tempdir().unwrap();
    let lib = Library::load(None).unwrap();
    let outcome = semiemg::run(&lib, &["S4".to_owned(), "S2".to_owned()], &[1], data.path(), |_| {}).unwrap();
    assert_eq!(outcome.rows.len(), 2);
    for row in &outcome.rows {
        assert!(row.accuracy.iter().all(|a| (0.4..=1.0).contains(a)), "{row:?}");
    }
    // The multimodal ensemble trained on the abbreviated data does better than EMG alone on it.
    let s2 = &outcome.rows[1];
    assert!(s2.accuracy[2] > s2.accuracy[1], "SM-partial above SE-partial for S2: {s2:?}");
    let table = semiemg::render(&outcome);
    assert!(table.contains("DSSM-partial") && table.contains("79.3") && table.contains("p = "), "{table}");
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

#[test]
fn metaemg_runs_both_scenarios_on_a_small_corpus() {
    use orthotact::experiment::metaemg::{self, Options, Scenario};
    let data = tempfile::tempdir().unwrap();
    let lib = Library::load(None).unwrap();
    let subjects = vec!["S4".to_owned(), "S5".to_owned()];
    let refs = metaemg::sim_corpus(&lib, "abbreviated", &subjects, 1, data.path()).unwrap();
    assert_eq!(refs.len(), 8, "two recordings × two visits × two subjects");
    // Made once: a second call reuses the sessions.
    assert_eq!(metaemg::sim_corpus(&lib, "abbreviated", &subjects, 1, data.path()).unwrap(), refs);
    for scenario in [Scenario::Session, Scenario::Subject] {
        let mut opts = Options::small(scenario);
        opts.model.window = 50;
        opts.model.hidden = [16, 8];
        opts.spec.window = 50;
        opts.spec.stride = 25;
        opts.maml.epochs = 3;
        opts.converged_epochs = 5;
        opts.pretrain_epochs = 3;
        let row = metaemg::run_subject(&refs, "S4", &opts, 1).unwrap();
        assert_eq!(row.tasks, 2);
        assert!(row.accuracy.iter().all(|a| (0.0..=1.0).contains(a)), "{row:?}");
        assert!(row.accuracy[3] > 0.4, "pretrained and fine-tuned beats chance: {row:?}");
    }
}
