//! SemiEMG on the simulated cohort (METHODS.md): one `semiemg-evaluation` session per subject and
//! seed with the ipsilateral sensors: a complete data set (the thesis's three conditions) to train
//! on, then three held-out complete data sets, the test, in recording order. SE-full trains an
//! EMG-only LDA on the complete data set; the three partial methods train on what the abbreviated
//! protocol collects (arm off table, motor on, one recording): SE-partial an EMG-only LDA,
//! SM-partial the multimodal ensemble frozen, DSSM-partial the same ensemble adapting on the
//! unlabelled test stream. Metric: the thesis's motor-command accuracy (the orthosis pose the
//! predictions leave against the pose the cues ask for), scored as the thesis scores it, at every
//! time point of the model's own predictions, no median filter; beside it the live pipeline's
//! (the 5 Hz decisions after the median filter) and those decisions' intent accuracy. The
//! thesis's Wilcoxon tests run over test sets (each held-out complete data set of each session).
//! A fifth column, SM-full, is not the paper's: for reference, the frozen ensemble trained on
//! every labelled recording, the unseen conditions included.

use crate::config::Library;
use crate::intent::input::Rows;
use crate::intent::live::raw_and_filtered_predictions;
use crate::intent::metrics::{DECISION_HZ, decision_accuracy, decision_samples, motor_command_accuracy};
use crate::intent::model::BuildModel as _;
use crate::intent::model::IntentModel;
use crate::jobs::Progress;
use crate::model_spec::{InputSpec, ModelConfig, SemiEmgConfig};
use crate::protocol::Condition;
use crate::session::{EntryOutcome, Recording, SessionStore};
use crate::stats::rank_sum_greater;
use crate::stats::{mean, sd};
use anyhow::{Context, Result, bail};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

pub const METHODS: [&str; 4] = ["SE-full", "SE-partial", "SM-partial", "DSSM-partial"];
/// Paper, 5 stroke subjects, mean motor-command accuracy (%).
pub const PAPER: [f64; 4] = [73.0, 71.5, 73.2, 79.3];

#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub subject: String,
    pub seed: u64,
    /// Motor-command accuracy per method, in [`METHODS`] order, as the thesis scores it: every
    /// time point of the unfiltered predictions, over every test set.
    pub accuracy: [f64; 4],
    /// The same per held-out complete data set (test set), in recording order.
    pub test_sets: Vec<[f64; 4]>,
    /// Motor-command accuracy as the live pipeline scores it (5 Hz decisions, median filter).
    pub live: [f64; 4],
    /// The decisions' intent accuracy per method.
    pub decision_accuracy: [f64; 4],
    /// Ensemble updates DSSM made on the test stream.
    pub dssm_updates: u64,
    /// Reference: the frozen multimodal ensemble trained on the complete protocol.
    pub sm_full: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Outcome {
    pub rows: Vec<Row>,
    pub mean: [f64; 4],
    pub sd: [f64; 4],
    pub sm_full_mean: f64,
    /// Mean intent accuracy of the decisions per method.
    pub decision_mean: [f64; 4],
    /// Mean live motor-command accuracy per method.
    pub live_mean: [f64; 4],
    /// One-sided rank-sum p-values, DSSM-partial greater than each other method, over the test
    /// sets (the thesis's thesis scoring).
    pub p_dssm_greater: [(String, Option<f64>); 3],
    /// The test sets the p-values are over.
    pub test_sets: usize,
}

/// The recordings of `files`, read once: every method and input reads them from here.
fn read(dir: &Path, files: &[String]) -> Result<Vec<(String, Recording)>> {
    files.iter().map(|f| Ok((f.clone(), Recording::read(&dir.join(f))?))).collect()
}

fn rows(recordings: &[(String, Recording)], spec: InputSpec) -> Result<Vec<(Rows, f64)>> {
    recordings
        .iter()
        .map(|(f, rec)| Ok((Rows::from_recording(rec, spec).with_context(|| f.clone())?, rec.rate_hz)))
        .collect()
}

fn merged(parts: &[(Rows, f64)]) -> Rows {
    let mut all = Rows::default();
    for (r, _) in parts {
        all.extend(r.clone());
    }
    all
}

/// One method's scores over the test recordings.
#[derive(Debug, Clone, Copy, Default)]
struct Scores {
    /// The thesis's: every time point of the unfiltered predictions.
    thesis: f64,
    /// The live pipeline's: the 5 Hz decisions after the median filter, and their intent.
    live: f64,
    intent: f64,
}

/// One method over the test recordings, in session order, as the live pipeline feeds it: the
/// model sees every sample once (an adapting model carries what it learned from one recording to
/// the next); its unfiltered predictions are scored at every time point, its filtered ones at the
/// 5 Hz decisions. `sets[k]` lists the recordings of test set `k`; the result is per set.
fn score(model: &mut dyn IntentModel, test: &[(Rows, f64)], sets: &[Vec<usize>]) -> Vec<Scores> {
    let mut per_recording = Vec::with_capacity(test.len());
    for (rows, rate) in test {
        let (raw, filtered) = raw_and_filtered_predictions(model, rows);
        let truth = rows.labels_u8();
        let n = decision_samples(filtered.len(), *rate, DECISION_HZ).len() as f64;
        per_recording.push((
            motor_command_accuracy(&raw, &truth, *rate, *rate) * raw.len() as f64,
            raw.len() as f64,
            motor_command_accuracy(&filtered, &truth, *rate, DECISION_HZ) * n,
            decision_accuracy(&filtered, &truth, *rate, DECISION_HZ) * n,
            n,
        ));
    }
    let ratio = |a: f64, b: f64| if b > 0.0 { a / b } else { 0.0 };
    sets.iter()
        .map(|set| {
            let sum = |f: fn(&(f64, f64, f64, f64, f64)) -> f64| set.iter().map(|&i| f(&per_recording[i])).sum::<f64>();
            Scores {
                thesis: ratio(sum(|r| r.0), sum(|r| r.1)),
                live: ratio(sum(|r| r.2), sum(|r| r.4)),
                intent: ratio(sum(|r| r.3), sum(|r| r.4)),
            }
        })
        .collect()
}

/// The held-out recordings (in session order) grouped into test sets: a complete data set holds
/// one recording of each condition, so a set ends where a condition comes again.
fn test_sets(meta: &crate::session::SessionMeta, test: &[String]) -> Vec<Vec<usize>> {
    let condition = |f: &String| meta.recordings.iter().find(|r| &r.file == f).map(|r| r.condition);
    let mut sets: Vec<Vec<usize>> = Vec::new();
    for (i, f) in test.iter().enumerate() {
        let c = condition(f);
        match sets.last_mut() {
            Some(set) if !set.iter().any(|&j| condition(&test[j]) == c) => set.push(i),
            _ => sets.push(vec![i]),
        }
    }
    sets
}

/// The abbreviated protocol's condition: what the partial methods train on.
pub const ABBREVIATED: Condition = Condition::ARM_OFF_TABLE_MOTOR_ON;
/// The protocol of the simulated sessions.
pub const PROTOCOL: &str = "semiemg-evaluation";

pub fn run_one(lib: &Library, subject: &str, seed: u64, data: &Path) -> Result<Row> {
    let report = super::session(lib, PROTOCOL, subject, "sim-multimodal", seed, data)?;
    let row = score_session(subject, seed, &report.session);
    // The sessions were only a means: nothing of them is kept.
    let _ = std::fs::remove_dir_all(&report.session);
    row
}

/// The recordings of a session the four methods use: training (all, and the abbreviated
/// protocol's arm-off-table/motor-on recording 1) and held-out.
struct Split {
    full: Vec<String>,
    partial: Vec<String>,
    test: Vec<String>,
}

fn split(meta: &crate::session::SessionMeta) -> Split {
    let done: Vec<_> =
        meta.recordings.iter().filter(|r| r.outcome == EntryOutcome::Completed && !r.synthetic && !r.looped).collect();
    Split {
        full: done.iter().filter(|r| r.training).map(|r| r.file.clone()).collect(),
        partial: done
            .iter()
            .filter(|r| r.training && r.condition == ABBREVIATED && r.k == 1)
            .map(|r| r.file.clone())
            .collect(),
        test: done.iter().filter(|r| !r.training).map(|r| r.file.clone()).collect(),
    }
}

/// The four methods and SM-full on one session made with the ipsilateral sensors (the complete
/// protocol's: training recordings, arm-on-table/motor-off recording 1 among them, and held-out
/// ones). `seed` seeds the ensembles.
pub fn score_session(subject: &str, seed: u64, dir: &Path) -> Result<Row> {
    let info = SessionStore::load(dir)?;
    let parts = split(&info.meta);
    let (full, test) = (read(dir, &parts.full)?, read(dir, &parts.test)?);
    // The abbreviated protocol's recording is one of the complete protocol's training ones.
    let partial: Vec<_> = full.iter().filter(|(f, _)| parts.partial.contains(f)).cloned().collect();
    let emg_test = rows(&test, InputSpec::Emg)?;
    let mm_test = rows(&test, InputSpec::Multimodal)?;
    let lda = ModelConfig::Lda { shrinkage: Default::default(), input: InputSpec::Emg };
    let mut se_full = lda.fit(&merged(&rows(&full, InputSpec::Emg)?))?;
    let mut se_partial = lda.fit(&merged(&rows(&partial, InputSpec::Emg)?))?;
    let mm_train = merged(&rows(&partial, InputSpec::Multimodal)?);
    let ensemble = |adapt| ModelConfig::Semiemg(SemiEmgConfig { adapt, seed, ..Default::default() });
    let mut sm = ensemble(false).fit(&mm_train)?;
    let mut dssm = ensemble(true).fit(&mm_train)?;
    let mut sm_full = ensemble(false).fit(&merged(&rows(&full, InputSpec::Multimodal)?))?;
    let sets = test_sets(&info.meta, &parts.test);
    let all = [(0..test.len()).collect::<Vec<_>>()];
    // Per test set and over all of them from one pass: an adapting model runs once, in order.
    let mut methods: Vec<(Vec<Scores>, Scores)> = Vec::new();
    for (model, rows) in [
        (se_full.as_mut(), &emg_test),
        (se_partial.as_mut(), &emg_test),
        (sm.as_mut(), &mm_test),
        (dssm.as_mut(), &mm_test),
    ] {
        let mut both: Vec<Vec<usize>> = sets.clone();
        both.push(all[0].clone());
        let mut scored = score(model, rows, &both);
        let whole = scored.pop().unwrap_or_default();
        methods.push((scored, whole));
    }
    let sm_full = score(sm_full.as_mut(), &mm_test, &all)[0].thesis;
    let dssm_updates = dssm.describe().split('(').nth(1).and_then(|s| s.split(' ').next()?.parse().ok()).unwrap_or(0);
    let of = |f: fn(&Scores) -> f64| std::array::from_fn(|m| f(&methods[m].1));
    Ok(Row {
        subject: subject.into(),
        seed,
        accuracy: of(|s| s.thesis),
        test_sets: (0..sets.len()).map(|k| std::array::from_fn(|m| methods[m].0[k].thesis)).collect(),
        live: of(|s| s.live),
        decision_accuracy: of(|s| s.intent),
        dssm_updates,
        sm_full,
    })
}

/// What keeps a stored session from SemiEMG, in the operator's words; `None` when it can run.
fn session_lacks(dir: &Path, meta: &crate::session::SessionMeta) -> Result<Option<String>> {
    let parts = split(meta);
    let Some(first) = parts.full.first().or(parts.test.first()) else {
        return Ok(Some("no completed recording".into()));
    };
    let rec = Recording::read(&dir.join(first))?;
    if rec.samples.first().is_none_or(|s| s.ipsilateral.is_none()) {
        return Ok(Some("no ipsilateral sensor columns".into()));
    }
    if parts.test.is_empty() {
        return Ok(Some("no held-out recordings (the test data sets)".into()));
    }
    if parts.partial.is_empty() {
        return Ok(Some(format!("no {ABBREVIATED} training recording 1 (the abbreviated protocol's)")));
    }
    Ok(None)
}

/// SemiEMG on the store's sessions of `subjects` (every session that holds what it needs, one
/// row each, `seed` for the ensembles). A subject with none is an error that says what its
/// sessions lack: the ipsilateral sensors first (no imported lab file has them).
pub fn run_store(data: &Path, subjects: &[String], seed: u64, progress: &Progress) -> Result<Outcome> {
    let store = SessionStore::open(data)?;
    let sessions = store.list()?;
    let mut out = Vec::new();
    for (i, s) in subjects.iter().enumerate() {
        progress.stop_if_cancelled()?;
        let done = i as f64 / subjects.len() as f64;
        let mut lacks = Vec::new();
        let mut usable = Vec::new();
        for info in sessions.iter().filter(|i| &i.meta.start.subject == s) {
            match session_lacks(&info.dir, &info.meta)? {
                Some(why) => lacks.push(format!("{}: {why}", info.meta.id)),
                None => usable.push(info.dir.clone()),
            }
        }
        if usable.is_empty() {
            if lacks.iter().all(|l| l.ends_with("no ipsilateral sensor columns")) {
                bail!(
                    "SemiEMG needs the ipsilateral sensor columns; {s}'s recordings have none ({})",
                    lacks.join("; ")
                );
            }
            bail!(
                "SemiEMG needs a session with the ipsilateral sensors, training and held-out recordings; \
                 none of {s}'s has them ({})",
                lacks.join("; ")
            );
        }
        for dir in usable {
            progress.report(done, format!("{s}: {}, 4 methods and SM-full", dir.display()));
            out.push(score_session(s, seed, &dir)?);
        }
    }
    Ok(outcome(out))
}

pub fn run(lib: &Library, subjects: &[String], seeds: &[u64], data: &Path, progress: &Progress) -> Result<Outcome> {
    let mut out = Vec::new();
    let runs = (seeds.len() * subjects.len()).max(1) as f64;
    for seed in seeds {
        for s in subjects {
            progress.stop_if_cancelled()?;
            progress
                .report(out.len() as f64 / runs, format!("{s} seed {seed}: complete session, 4 methods and SM-full"));
            out.push(run_one(lib, s, *seed, data)?);
        }
    }
    Ok(outcome(out))
}

fn outcome(out: Vec<Row>) -> Outcome {
    let column = |m: usize| out.iter().map(|r| r.accuracy[m]).collect::<Vec<f64>>();
    let mean_ = [0, 1, 2, 3].map(|m| mean(&column(m)));
    let sd_ = [0, 1, 2, 3].map(|m| sd(&column(m)));
    // Over test sets, as the thesis tests: every held-out complete data set of every session.
    let sets = |m: usize| out.iter().flat_map(|r| r.test_sets.iter().map(move |t| t[m])).collect::<Vec<f64>>();
    let p = |m: usize| (METHODS[m].to_owned(), rank_sum_greater(&sets(3), &sets(m)).map(|r| r.p));
    let sm_full_mean = mean(&out.iter().map(|r| r.sm_full).collect::<Vec<f64>>());
    let over =
        |f: fn(&Row, usize) -> f64| [0, 1, 2, 3].map(|m| mean(&out.iter().map(|r| f(r, m)).collect::<Vec<f64>>()));
    Outcome {
        p_dssm_greater: [p(0), p(1), p(2)],
        test_sets: sets(0).len(),
        decision_mean: over(|r, m| r.decision_accuracy[m]),
        live_mean: over(|r, m| r.live[m]),
        rows: out,
        mean: mean_,
        sd: sd_,
        sm_full_mean,
    }
}

pub fn render(o: &Outcome) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "SemiEMG — motor-command accuracy (%), the orthosis pose the predictions leave, at every time point\n\
         (the thesis's scoring: the model's own predictions, no median filter)\n"
    );
    let _ = writeln!(
        s,
        "{:<8} {:>5} {:>9} {:>11} {:>11} {:>13} {:>8} {:>9}",
        "subject", "seed", METHODS[0], METHODS[1], METHODS[2], METHODS[3], "updates", "SM-full*"
    );
    for r in &o.rows {
        let _ = writeln!(
            s,
            "{:<8} {:>5} {:>9.1} {:>11.1} {:>11.1} {:>13.1} {:>8} {:>9.1}",
            r.subject,
            r.seed,
            r.accuracy[0] * 100.0,
            r.accuracy[1] * 100.0,
            r.accuracy[2] * 100.0,
            r.accuracy[3] * 100.0,
            r.dssm_updates,
            r.sm_full * 100.0
        );
    }
    let cell = |m: usize| format!("{:.1} ± {:.1}", o.mean[m] * 100.0, o.sd[m] * 100.0);
    let _ = writeln!(
        s,
        "{:<14} {:>9} {:>11} {:>11} {:>13} {:>8} {:>9.1}",
        "mean ± sd",
        cell(0),
        cell(1),
        cell(2),
        cell(3),
        "",
        o.sm_full_mean * 100.0
    );
    // One line of four figures (percent) under the methods' columns.
    let mut line = |label: &str, v: [f64; 4]| {
        let _ = writeln!(s, "{label:<14} {:>9.1} {:>11.1} {:>11.1} {:>13.1}", v[0], v[1], v[2], v[3]);
    };
    line("paper (5 pts)", PAPER);
    line("live‡", o.live_mean.map(|v| v * 100.0));
    line("intent acc.†", o.decision_mean.map(|v| v * 100.0));
    let _ = writeln!(
        s,
        "\n‡ as the live pipeline scores it: the 5 Hz decisions after the median filter of 20.\n\
         † those decisions' intent against the cue (relax scored as relax), where motor-command accuracy\n  \
         scores the pose they leave the orthosis in (relax keeps it).\n\n* not in the paper: the frozen ensemble trained on every labelled recording of the complete\n  \
         protocol, the unseen conditions included (a reference)."
    );
    let _ = writeln!(
        s,
        "\nOne-sided Wilcoxon rank-sum over test sets, DSSM-partial > method (n = {} each, thesis scoring):",
        o.test_sets
    );
    for (name, p) in &o.p_dssm_greater {
        let _ = writeln!(s, "  vs {name:<11} p = {}", p.map(|p| format!("{p:.4}")).unwrap_or_else(|| "—".into()));
    }
    s
}
