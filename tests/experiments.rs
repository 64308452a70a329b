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
