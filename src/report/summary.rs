//! A session's `reports/`: `summary.md` and the SVG figures, rebuilt from what the session folder
//! holds (metrics JSON written after each evaluation, the models, the recordings). The engine
//! calls it after every evaluation and at the end; `orthotact sessions report PATH` calls it again.

use super::records::{IterationMetrics, TrainingReview};
use super::svg::{self, Figure, ScatterGroup, Series};
use crate::intent::input::Rows;
use crate::intent::tsne::Tsne;
use crate::model_spec::InputSpec;
use crate::session::{Recording, SessionStore, fsutil};
use crate::vocab::Intent;
use anyhow::{Context, Result};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The t-SNE figure's samples per intent by default. Exact t-SNE is O(n²) per iteration: two
/// panels of 3 × 1000 points took 38 s in a release build, two of 3 × 400 about 6 s
/// (docs/benchmarks.md, "Session report").
pub const TSNE_PER_INTENT: usize = 400;

#[derive(Debug, Clone)]
pub struct ReportOptions {
    /// Samples per intent in each t-SNE figure (0 = no t-SNE figure).
    pub tsne_per_intent: usize,
    pub seed: u64,
}

impl Default for ReportOptions {
    fn default() -> Self {
        ReportOptions { tsne_per_intent: TSNE_PER_INTENT, seed: 0 }
    }
}

/// The thesis's reciprocal-learning accuracies, iteration 1 → 2 (METHODS.md).
pub fn paper_reciprocal(subject: &str) -> Option<(f64, f64)> {
    match subject {
        "S1" => Some((0.61, 0.88)),
        "S2" => Some((0.69, 0.71)),
        "S3" => Some((0.70, 0.68)),
        "S4" => Some((0.86, 0.94)),
        "S5" => Some((0.82, 0.80)),
        _ => None,
    }
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{}: unexpected content", path.display()))
}

/// `reports/<prefix><n>.json`, sorted by n.
pub(crate) fn numbered<T: serde::de::DeserializeOwned>(reports: &Path, prefix: &str) -> Result<Vec<(u32, T)>> {
    let mut out = Vec::new();
    let Ok(rd) = std::fs::read_dir(reports) else { return Ok(out) };
    for e in rd.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if let Some(n) = name.strip_prefix(prefix).and_then(|r| r.strip_suffix(".json")).and_then(|n| n.parse().ok()) {
            out.push((n, read_json(&e.path())?));
        }
    }
    out.sort_by_key(|(n, _)| *n);
    Ok(out)
}

fn write(path: &Path, text: &str) -> Result<()> {
    fsutil::write_atomic(path, text.as_bytes()).with_context(|| format!("writing {}", path.display()))
}

/// A figure: the SVG, and its PNG copy beside it; both go to `files`. The SVG is the figure of
/// record: a PNG that cannot be made is logged, and the report goes on.
fn figure(path: PathBuf, svg: &str, files: &mut Vec<PathBuf>) -> Result<()> {
    write(&path, svg)?;
    match super::png::write_beside(&path, svg) {
        Ok(png) => files.push(png),
        Err(e) => tracing::warn!("no PNG beside {}: {e:#}", path.display()),
    }
    files.push(path);
    Ok(())
}

fn pct(v: Option<f64>) -> String {
    v.map(|v| format!("{:.1} %", v * 100.0)).unwrap_or_else(|| "—".into())
}

/// `## title` and a line per `(session seconds, text)`; nothing when there are none.
fn timed_section(md: &mut String, title: &str, items: &[(Option<f64>, String)]) -> Result<()> {
    if items.is_empty() {
        return Ok(());
    }
    writeln!(md, "## {title}\n")?;
    for (t, text) in items {
        let at = t.map(|t| crate::clock::hms(crate::clock::secs(t))).unwrap_or_else(|| "—".into());
        writeln!(md, "- {at} {}", text.replace('\n', " "))?;
    }
    writeln!(md)?;
    Ok(())
}

/// Whether a session trained anything, so that a report has more than its recordings to show.
pub fn has_results(dir: &Path, meta: &crate::session::SessionMeta) -> bool {
    meta.recordings.iter().any(|r| r.iteration > 0)
        || crate::session::SessionLayout::of(dir).training_review(0).exists()
}

/// The report a finished session gets: written when it trained anything, nothing otherwise
/// (the console and headless mode both end a session with it).
pub fn write_final_report(
    dir: &Path,
    meta: &crate::session::SessionMeta,
    opts: &ReportOptions,
) -> Result<Vec<PathBuf>> {
    if !has_results(dir, meta) {
        return Ok(Vec::new());
    }
    write_session_report_with(dir, opts)
}

/// Writes `reports/summary.md` and the figures; returns the files written.
pub fn write_session_report(dir: &Path) -> Result<Vec<PathBuf>> {
    write_session_report_with(dir, &ReportOptions::default())
}

pub fn write_session_report_with(dir: &Path, opts: &ReportOptions) -> Result<Vec<PathBuf>> {
    write_session_report_watched(dir, opts, &crate::jobs::Progress::unwatched())
}

/// [`write_session_report_with`], telling `progress` how far the t-SNE (the slow part) is.
pub fn write_session_report_watched(
    dir: &Path,
    opts: &ReportOptions,
    progress: &crate::jobs::Progress,
) -> Result<Vec<PathBuf>> {
    let info = SessionStore::load(dir)?;
    let meta = &info.meta;
    let reports = crate::session::SessionLayout::of(dir).reports();
    if !reports.exists() {
        fsutil::create_private_dir(&reports)?;
    }
    let evaluations: Vec<(u32, IterationMetrics)> = numbered(&reports, "iteration-")?;
    let trainings: Vec<(u32, TrainingReview)> = numbered(&reports, "training-iteration-")?;
    let mut files = Vec::new();
    let mut md = String::new();
    header_section(&mut md, &info)?;
    // The operator's notes (fatigue, electrode moved, …), as typed during the session, then every
    // fault, alarm, stop and set-aside attempt, with its time and why: one read of the log.
    let overview = super::overview::Overview::read(dir)?;
    timed_section(&mut md, "Notes", &overview.notes)?;
    timed_section(&mut md, "Faults and alarms", &overview.faults)?;
    training_section(&mut md, &trainings)?;
    if !evaluations.is_empty() {
        evaluation_section(&mut md, &meta.start.subject, &evaluations)?;
        evaluation_figures(&mut md, &reports, &meta.start.subject, &evaluations, &mut files)?;
    } else {
        writeln!(md, "## Figures\n")?;
    }
    progress.stop_if_cancelled().context("the report was stopped; `r` writes it again")?;
    if opts.tsne_per_intent > 0 {
        tsne_section(&mut md, dir, meta, opts, progress, &mut files)?;
    }
    emg_section(&mut md, dir, meta, &mut files)?;
    let path = reports.join("summary.md");
    write(&path, &md)?;
    files.push(path);
    Ok(files)
}

/// The session's facts, and what the report leaves out.
fn header_section(md: &mut String, info: &crate::session::SessionInfo) -> Result<()> {
    let meta = &info.meta;
    writeln!(md, "# Session {}\n", meta.id)?;
    writeln!(md, "| | |\n|---|---|")?;
    writeln!(md, "| subject | {} |", meta.start.subject)?;
    writeln!(md, "| protocol | {} |", meta.start.protocol_name)?;
    writeln!(md, "| devices | {} |", meta.start.devices_name)?;
    writeln!(md, "| status | {} |", info.status_name())?;
    writeln!(md, "| visit (day) | {} |", meta.start.day)?;
    writeln!(md, "| seed | {} |", meta.start.seed)?;
    let done = meta.recordings.iter().filter(|r| r.holds_data() && !r.synthetic).count();
    writeln!(md, "| recordings completed | {done} |")?;
    writeln!(md, "| software | {} {} |\n", meta.software.name, meta.software.version)?;
    let left_out: Vec<String> = meta.recordings.iter().filter_map(|r| r.left_out()).collect();
    if !left_out.is_empty() {
        writeln!(md, "Left out of this report:\n")?;
        for line in &left_out {
            writeln!(md, "- {line}")?;
        }
        writeln!(md)?;
    }
    Ok(())
}

fn training_section(md: &mut String, trainings: &[(u32, TrainingReview)]) -> Result<()> {
    if !trainings.is_empty() {
        writeln!(md, "## Training\n")?;
        writeln!(md, "| iteration | model | train samples | train accuracy | test accuracy |")?;
        writeln!(md, "|---|---|---|---|---|")?;
        for (n, t) in trainings {
            writeln!(
                md,
                "| {n} | {} | {} | {} | {} |",
                t.model,
                t.train_samples,
                pct(Some(t.train_accuracy)),
                pct(t.test_accuracy)
            )?;
        }
        writeln!(md)?;
    }
    Ok(())
}

/// The held-out evaluation's table, and the thesis's figure for the subject beside it.
fn evaluation_section(md: &mut String, subject: &str, evaluations: &[(u32, IterationMetrics)]) -> Result<()> {
    writeln!(md, "## Evaluation on the held-out recordings\n")?;
    writeln!(md, "Predictions pass the live median filter of 20; motor commands are the 5 Hz decisions.\n")?;
    writeln!(
        md,
        "| iteration | per-timestep | motor-command | transition (±0.5 s) | transitions met (4 s buffer) | CA | AER | INS | relax / open / close | open-weight variance | Fisher ratio |"
    )?;
    writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|")?;
    for (n, e) in evaluations {
        let m = &e.metrics;
        let per_class: Vec<String> = m
            .confusion
            .per_class_accuracy()
            .iter()
            .map(|v| v.map(|v| format!("{:.2}", v)).unwrap_or("—".into()))
            .collect();
        // The event metrics of `evaluate`: changes of intent met, of those in the recordings.
        let met = match &m.events {
            Some(ev) if ev.transitions > 0 => {
                format!("{} ({}/{})", pct(ev.transition_accuracy), ev.correct_transitions, ev.transitions)
            }
            _ => "—".into(),
        };
        writeln!(
            md,
            "| {n} | {} | {} | {} | {met} | {} | {} | {:.3} | {} | {} | {:.3} |",
            pct(Some(m.accuracy)),
            pct(Some(m.motor_command_accuracy)),
            pct(m.transition_accuracy),
            pct(Some(m.ca)),
            pct(m.aer),
            m.ins,
            per_class.join(" / "),
            e.separability.open_weight_variance.map(|v| format!("{v:.4}")).unwrap_or("—".into()),
            e.separability.fisher_ratio,
        )?;
    }
    writeln!(md)?;
    if let Some((p1, p2)) = paper_reciprocal(subject) {
        writeln!(
            md,
            "Thesis, stroke subject {}: iteration 1 → 2 accuracy {:.2} → {:.2}. This session: {}.\n",
            subject,
            p1,
            p2,
            evaluations
                .iter()
                .map(|(n, e)| format!("iteration {n} {:.2}", e.metrics.accuracy))
                .collect::<Vec<_>>()
                .join(", ")
        )?;
    }
    Ok(())
}

/// Accuracy per iteration, the LDA's weights and the confusion matrices, as figures.
fn evaluation_figures(
    md: &mut String,
    reports: &Path,
    subject: &str,
    evaluations: &[(u32, IterationMetrics)],
    files: &mut Vec<PathBuf>,
) -> Result<()> {
    // Accuracy per iteration.
    let series = vec![
        Series::new("per-timestep", evaluations.iter().map(|(n, e)| (*n as f64, e.metrics.accuracy)).collect()),
        Series::new(
            "motor-command",
            evaluations.iter().map(|(n, e)| (*n as f64, e.metrics.motor_command_accuracy)).collect(),
        ),
    ];
    figure(
        reports.join("accuracy.svg"),
        &svg::line_chart(
            &Figure::new(format!("{subject}: test accuracy per iteration")),
            "iteration",
            "accuracy",
            &series,
            Some((0.0, 1.0)),
        ),
        files,
    )?;
    // LDA weights per electrode and intent.
    let names: Vec<String> = Intent::ALL.iter().map(|i| i.name().to_owned()).collect();
    let heat: Vec<String> = evaluations
        .iter()
        .filter_map(|(n, e)| {
            let w = e.separability.weights.as_ref()?;
            let cols = InputSpec::Emg.names();
            let values: Vec<Vec<f64>> = w.iter().map(|r| r.iter().take(cols.len()).copied().collect()).collect();
            Some(svg::heat_map(&Figure::new(format!("iteration {n}")).with_size(480, 260), &names, &cols, &values))
        })
        .collect();
    let lda = !heat.is_empty();
    if lda {
        let svg = svg::panels("LDA weights per electrode and intent", &heat, heat.len().min(3));
        figure(reports.join("lda-weights.svg"), &svg, files)?;
    }
    let confusions: Vec<String> = evaluations
        .iter()
        .map(|(n, e)| {
            svg::confusion_matrix(
                &Figure::new(format!("iteration {n}")).with_size(360, 300),
                &names,
                &e.metrics.confusion.counts,
            )
        })
        .collect();
    let svg = svg::panels("Confusion on the held-out recordings", &confusions, confusions.len().min(3));
    figure(reports.join("confusion.svg"), &svg, files)?;
    writeln!(md, "## Figures\n")?;
    writeln!(md, "- [accuracy per iteration](accuracy.svg) ([PNG](accuracy.png))")?;
    // Only an LDA has per-electrode weights to show.
    if lda {
        writeln!(md, "- [LDA weights per electrode and intent](lda-weights.svg) ([PNG](lda-weights.png))")?;
    }
    writeln!(md, "- [confusion matrices](confusion.svg) ([PNG](confusion.png))")?;
    Ok(())
}

/// t-SNE of the training data of the first and the last iteration.
fn tsne_section(
    md: &mut String,
    dir: &Path,
    meta: &crate::session::SessionMeta,
    opts: &ReportOptions,
    progress: &crate::jobs::Progress,
    files: &mut Vec<PathBuf>,
) -> Result<()> {
    let mut its: Vec<u32> = meta.recordings.iter().filter(|r| r.training).map(|r| r.iteration).collect();
    its.sort_unstable();
    its.dedup();
    let picks: Vec<u32> = match (its.first(), its.last()) {
        (Some(a), Some(b)) if a != b => vec![*a, *b],
        (Some(a), _) => vec![*a],
        _ => vec![],
    };
    let mut panels = Vec::new();
    for (panel, it) in picks.iter().enumerate() {
        let rows = training_rows(dir, meta, *it)?;
        // The slow part: a stop is heard between its iterations.
        let mut told = |done: usize, total: usize| {
            let fraction = (panel as f64 + done as f64 / total.max(1) as f64) / picks.len() as f64;
            progress.report(fraction, format!("t-SNE, panel {} of {}", panel + 1, picks.len()));
            !progress.cancelled()
        };
        if let Some(fig) = tsne_figure(&rows, *it, opts, &mut told)? {
            panels.push(fig);
        }
    }
    if !panels.is_empty() {
        let title = if panels.len() == 2 { "t-SNE of the EMG, before and after" } else { "t-SNE of the EMG" };
        figure(
            crate::session::SessionLayout::of(dir).reports().join("tsne.svg"),
            &svg::panels(title, &panels, 2),
            files,
        )?;
        writeln!(md, "- [t-SNE before/after](tsne.svg) ([PNG](tsne.png))")?;
    }
    Ok(())
}

/// EMG with cue shading: the last completed recording.
fn emg_section(
    md: &mut String,
    dir: &Path,
    meta: &crate::session::SessionMeta,
    files: &mut Vec<PathBuf>,
) -> Result<()> {
    if let Some(entry) = meta.recordings.iter().rev().find(|r| r.holds_data() && !r.synthetic) {
        let rec = Recording::read(&dir.join(&entry.file))?;
        let channels: Vec<Vec<f32>> =
            (0..crate::vocab::CHANNELS).map(|c| rec.samples.iter().map(|s| s.emg[c]).collect()).collect();
        let labels: Vec<u8> = rec.samples.iter().map(|s| s.gt).collect();
        let names: Vec<String> = InputSpec::Emg.names();
        figure(
            crate::session::SessionLayout::of(dir).reports().join("emg.svg"),
            &svg::signal_traces(
                &Figure::new(format!("EMG of {}", entry.file)).with_size(900, 520),
                rec.rate_hz,
                &channels,
                &labels,
                &names,
            ),
            files,
        )?;
        writeln!(md, "- [EMG with cue shading ({})](emg.svg) ([PNG](emg.png))", entry.file)?;
    }
    Ok(())
}

fn training_rows(dir: &Path, meta: &crate::session::SessionMeta, iteration: u32) -> Result<Rows> {
    let mut rows = Rows::default();
    for e in meta.recordings.iter().filter(|r| r.training && !r.synthetic && r.iteration == iteration && r.holds_data())
    {
        let rec = Recording::read(&dir.join(&e.file))?;
        rows.extend(Rows::from_recording(&rec, InputSpec::Emg)?);
    }
    Ok(rows)
}

fn tsne_figure(
    rows: &Rows,
    iteration: u32,
    opts: &ReportOptions,
    progress: &mut dyn FnMut(usize, usize) -> bool,
) -> Result<Option<String>> {
    let mut x = Vec::new();
    let mut groups: Vec<Vec<usize>> = vec![Vec::new(); 3];
    for intent in Intent::ALL {
        let idx: Vec<usize> = (0..rows.len()).filter(|i| rows.y[*i] == intent.label() as usize).collect();
        // Evenly spaced, so the figure covers the whole recording rather than its start.
        let step = (idx.len() / opts.tsne_per_intent.max(1)).max(1);
        for i in idx.into_iter().step_by(step).take(opts.tsne_per_intent) {
            groups[intent.label() as usize].push(x.len());
            x.push(rows.x[i].clone());
        }
    }
    if x.len() < 10 {
        return Ok(None);
    }
    let perplexity = 30f64.min((x.len() as f64 - 1.0) / 3.0 - 1.0).max(2.0);
    let tsne = Tsne { perplexity, seed: opts.seed, ..Tsne::default() };
    let y = tsne.embed_with(&x, progress).map_err(|e| anyhow::anyhow!("t-SNE: {e}"))?;
    let groups: Vec<ScatterGroup> = Intent::ALL
        .iter()
        .map(|intent| ScatterGroup::new(intent.name(), groups[intent.label() as usize].iter().map(|i| y[*i]).collect()))
        .collect();
    let title = if iteration == 0 { "session".to_owned() } else { format!("iteration {iteration}") };
    Ok(Some(svg::scatter(&Figure::new(title).with_size(480, 400), &groups)))
}
