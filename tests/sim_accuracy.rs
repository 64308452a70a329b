//! The simulated cohort is realistic where it matters for the thesis: an LDA trained on one
//! simulated recording and tested on another reaches the accuracies the thesis reports (roughly
//! 0.6–0.9, S1–S3 below S4–S5), and a day-1 model does clearly worse on day 2.

use orthotact::config::Library;
use orthotact::headless::HeadlessOptions;
use orthotact::intent::lda::Lda;
use orthotact::model_spec::Shrinkage;
use orthotact::session::Recording;
use orthotact::signal::clip_scale;
use std::path::Path;

/// Runs the abbreviated protocol (two recordings) for `subject` on `day`; returns them.
fn session(lib: &Library, data: &Path, subject: &str, day: u32, seed: u64) -> Vec<Recording> {
    let report = orthotact::headless::run(
        lib,
        HeadlessOptions {
            protocol: "abbreviated".into(),
            subject: subject.into(),
            seed,
            day,
            data_dir: data.to_path_buf(),
            operator: "test".into(),
            tsne_per_intent: 0,
            ..Default::default()
        },
    )
    .unwrap();
    report.recordings.iter().map(|r| Recording::read(&report.session.join(&r.file)).unwrap()).collect()
}

/// Single time steps, thesis preprocessing (clip to 0–1000, scale to [−1, 1]).
fn xy(r: &Recording) -> (Vec<Vec<f64>>, Vec<usize>) {
    r.samples.iter().map(|s| (s.emg.iter().map(|v| clip_scale(*v) as f64).collect(), s.gt as usize)).unzip()
}

#[test]
fn lda_accuracy_on_the_simulated_cohort_follows_the_thesis() {
    let lib = Library::load(None).unwrap();
    let data = tempfile::tempdir().unwrap();
    let mut table = Vec::new();
    for subject in ["S1", "S2", "S3", "S4", "S5"] {
        let day1 = session(&lib, data.path(), subject, 1, 11);
        let (x, y) = xy(&day1[0]);
        let lda = Lda::fit(&x, &y, 3, Shrinkage::None).unwrap();
        let (xt, yt) = xy(&day1[1]);
        // Later visits: the band lands differently each time.
        let later: Vec<f64> = (2..=4)
            .map(|day| {
                let (x2, y2) = xy(&session(&lib, data.path(), subject, day, 10 + day as u64)[0]);
                lda.accuracy(&x2, &y2)
            })
            .collect();
        table.push((subject, lda.accuracy(&xt, &yt), later));
    }
    for (s, same, later) in &table {
        eprintln!("{s}: day 1 held-out {same:.3}   days 2–4 {later:.3?}");
    }
    for (s, same, _) in &table {
        assert!((0.6..=0.9).contains(same), "{s}: {same:.3} outside the thesis's range");
    }
    let mean = |rows: &[(&str, f64, Vec<f64>)]| rows.iter().map(|r| r.1).sum::<f64>() / rows.len() as f64;
    assert!(mean(&table[..3]) < mean(&table[3..]), "S1–S3 below S4–S5");
    let drops: Vec<f64> = table.iter().flat_map(|(_, a, later)| later.iter().map(move |b| a - b)).collect();
    let mean_drop = drops.iter().sum::<f64>() / drops.len() as f64;
    let dropped = drops.iter().filter(|d| **d > 0.0).count();
    assert!(
        mean_drop > 0.05 && dropped * 3 >= drops.len() * 2,
        "day-1 models do clearly worse later: mean drop {mean_drop:.3}, {dropped}/{} lower",
        drops.len()
    );
}
