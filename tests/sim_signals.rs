//! The simulated cohort against the lab's recordings, signal by signal (docs/simulator.md, "Where
//! each parameter comes from"). The simulator's parameters come from signals, never from a
//! results table: these checks compare what it writes with what the lab's files hold (levels,
//! contrasts, smoothness, pattern drift, where the open pattern peaks, how far the band lands
//! from one donning to the next), and nothing here reads a classifier's accuracy.

use orthotact::config::Library;
use orthotact::headless::HeadlessOptions;
use orthotact::session::{Recording, RecordingStats};
use orthotact::signal::shift::{Patterns, estimate};
use orthotact::vocab::CHANNELS;
use std::path::Path;

/// The lab members' 2022 files (no impairment) and p7, the thesis's S4 (FM-UE 50).
const HEALTHY: [&str; 12] = [
    "2022/2022_09_19/dm_12.csv",
    "2022/2022_09_19/dm_21.csv",
    "2022/2022_11_17/av_12.csv",
    "2022/2022_11_17/av_21.csv",
    "2022/2022_12_14/jx_00.csv",
    "2022/2022_12_14/jx_01.csv",
    "2022/2022_12_14/jx_30.csv",
    "2022/2022_12_14/jx_60.csv",
    "2022/2022_12_14/ss_00.csv",
    "2022/2022_12_14/ss_01.csv",
    "2022/2022_12_14/ss_30.csv",
    "2022/2022_12_14/ss_60.csv",
];
const P7: &str = "2023/2023_03_28_p7/p7_131.csv";

fn lab(rel: &str) -> Option<Recording> {
    let path = orthotact::files::shared_data(&format!("myhand/{rel}"))?;
    Some(Recording::read(&path).unwrap())
}

/// The first recording of the abbreviated protocol for `subject` on visit `day`.
fn simulated(lib: &Library, data: &Path, subject: &str, day: u32) -> Recording {
    let report = orthotact::headless::run(
        lib,
        HeadlessOptions {
            protocol: "abbreviated".into(),
            subject: subject.into(),
            seed: 1,
            day,
            data_dir: data.to_path_buf(),
            operator: "test".into(),
            tsne_per_intent: 0,
            ..Default::default()
        },
    )
    .unwrap();
    Recording::read(&report.session.join(&report.recordings[0].file)).unwrap()
}

fn patterns(r: &Recording) -> Patterns {
    Patterns::of(r.samples.iter().map(|s| (&s.emg, s.gt)))
}

/// The electrode where the open pattern rises most above rest.
fn open_peak(r: &Recording) -> usize {
    let p = patterns(r);
    let (rest, open) = (p.means[0].unwrap(), p.means[1].unwrap());
    (0..CHANNELS).max_by(|&a, &b| (open[a] - rest[a]).total_cmp(&(open[b] - rest[b]))).unwrap()
}

/// Each statistic the simulator is calibrated on, by name.
fn figures(s: &RecordingStats) -> Vec<(&'static str, f64)> {
    let change = s.pattern_change.unwrap();
    vec![
        ("rest level", s.rest_level),
        ("rest sd", s.rest_sd),
        ("open contrast", s.open_contrast),
        ("close contrast", s.close_contrast),
        ("lag-1 autocorrelation", s.lag1_autocorrelation),
        ("pattern change, halves", change.halves),
        ("pattern change, alternate cues", change.alternate),
    ]
}

#[test]
fn the_simulated_signals_lie_where_the_lab_recordings_do() {
    let healthy: Vec<(&str, Recording)> = HEALTHY.iter().filter_map(|f| Some((*f, lab(f)?))).collect();
    let Some(p7) = lab(P7) else { return };
    let lib = Library::load(None).unwrap();
    let data = tempfile::tempdir().unwrap();
    let h1 = simulated(&lib, data.path(), "H1", 1);
    let s4 = simulated(&lib, data.path(), "S4", 1);
    eprintln!("H1 {:?}\nS4 {:?}\np7 {:?}", figures(&h1.stats()), figures(&s4.stats()), figures(&p7.stats()));

    // A subject without impairment: every statistic within the lab members' range, widened by
    // a quarter (twelve files of four people).
    let real: Vec<Vec<(&str, f64)>> = healthy.iter().map(|(_, r)| figures(&r.stats())).collect();
    for (k, (name, sim)) in figures(&h1.stats()).into_iter().enumerate() {
        let values: Vec<f64> = real.iter().map(|f| f[k].1).collect();
        let (lo, hi) = values.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v)));
        let (lo, hi) = if name.starts_with("lag-1") { (lo - 0.01, 1.0) } else { (lo / 1.25, hi * 1.25) };
        assert!((lo..=hi).contains(&sim), "H1's {name} {sim:.3} outside the lab members' {lo:.3}–{hi:.3}");
    }
    // S4 is p7: its levels and contrasts within a third of p7's, its smoothness within 0.02.
    for ((name, sim), (_, real)) in figures(&s4.stats()).into_iter().zip(figures(&p7.stats())) {
        let ok = match name {
            "lag-1 autocorrelation" => (sim - real).abs() <= 0.02,
            "rest level" | "rest sd" | "open contrast" | "close contrast" => (sim / real - 1.0).abs() <= 1.0 / 3.0,
            _ => sim <= real * 1.25, // the drift: no more than the lab's (docs/simulator.md says it is less)
        };
        assert!(ok, "S4's {name} {sim:.3} against p7's {real:.3}");
    }
    // The band is donned alike on everyone: the open pattern peaks on electrodes 1–3 in the lab's
    // files that show one clearly, and in the simulated subjects these files stand for (the
    // strongly coactivating S1–S3 open with their flexors, where no recording says otherwise).
    for (name, r) in healthy.iter().filter(|(n, _)| ["dm_12", "jx_00", "ss_00"].iter().any(|k| n.contains(k))) {
        assert!((1..=3).contains(&open_peak(r)), "{name}: open peaks at electrode {}", open_peak(r));
    }
    assert!((1..=3).contains(&open_peak(&p7)), "p7: open peaks at electrode {}", open_peak(&p7));
    for (subject, r) in [("H1", &h1), ("S4", &s4)] {
        assert!((1..=3).contains(&open_peak(r)), "{subject}: open peaks at electrode {}", open_peak(r));
    }
}

/// From one donning to the next the band lands within about an electrode, as jx's three
/// recordings of one day (jx_00, jx_30, jx_60: the band taken off and put on between) show.
#[test]
fn the_band_lands_between_visits_as_far_as_the_lab_puts_it_back() {
    let Some(jx) = ["jx_00", "jx_30", "jx_60"]
        .iter()
        .map(|n| lab(&format!("2022/2022_12_14/{n}.csv")))
        .collect::<Option<Vec<_>>>()
    else {
        return;
    };
    let real: Vec<f64> =
        jx[1..].iter().map(|r| estimate(&patterns(&jx[0]), &patterns(r)).unwrap().electrodes).collect();
    let lib = Library::load(None).unwrap();
    let data = tempfile::tempdir().unwrap();
    let mut sim = Vec::new();
    for subject in ["H1", "S4"] {
        let day1 = patterns(&simulated(&lib, data.path(), subject, 1));
        for day in 2..=4 {
            sim.push(estimate(&day1, &patterns(&simulated(&lib, data.path(), subject, day))).unwrap().electrodes);
        }
    }
    eprintln!("jx: turns {real:?}; simulated H1, S4 days 2–4: {sim:?}");
    let most = real.iter().fold(0.0f64, |m, t| m.max(t.abs())).max(1.0);
    assert!(sim.iter().all(|t| t.abs() <= 2.0 * most), "simulated turns {sim:?} against the lab's {real:?}");
    assert!(sim.iter().any(|t| t.abs() >= 0.25), "the band never moved between visits: {sim:?}");
}
