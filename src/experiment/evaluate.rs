//! `orthotact evaluate`: train a classifier on some stored recordings and test it on others, by
//! the recordings' own labels (`gt`), never by a protocol's cue timing.
//!
//! Recordings are selected from the store by subject, session, day, condition, name and round
//! ([`Selector`]); the thesis's scenarios are presets that cut the selection into folds
//! ([`Scenario`]). Each fold is scored twice: per window (every row the model sees, as offline
//! papers score) and as the live pipeline runs (median filter, decisions at 5 Hz). Raw recordings
//! are turned into the envelope the live driver's `scaled-100hz` mode makes, so a model trained
//! here meets the input it would meet live.

use crate::intent::events::{self, EventScores, FileEvents, TransitionRules};
use crate::intent::input::Rows;
use crate::intent::live::filtered_probabilities;
use crate::intent::metrics::{Confusion, DECISION_HZ, decision_samples};
use crate::intent::model::BuildModel as _;
use crate::intent::model::{CLASSES, IntentModel, argmax};
use crate::model_spec::ModelConfig;
use crate::session::Recording;
use crate::session::catalogue::Stored;
use crate::signal::SignalKind;
use crate::signal::shift::{self, Patterns};
use anyhow::{Context, Result, bail};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::PathBuf;

mod select;
pub use select::{Choice, KEYS, Part, Selector};

mod folds;
pub use folds::{Fold, Scenario, custom_fold, scenario_folds};

/// Accuracy, per-class accuracy and confusion of one set of predictions.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Scores {
    pub samples: usize,
    pub accuracy: f64,
    pub per_class: Vec<Option<f64>>,
    pub confusion: Confusion,
}

impl Scores {
    fn new(pred: &[u8], truth: &[u8]) -> Scores {
        // The intents, or every class the data holds.
        let classes = pred.iter().chain(truth).map(|l| *l as usize + 1).max().unwrap_or(0).max(CLASSES);
        let confusion = Confusion::new(pred, truth, classes);
        Scores {
            samples: pred.len(),
            accuracy: confusion.accuracy(),
            per_class: confusion.per_class_accuracy(),
            confusion,
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct FoldResult {
    pub name: String,
    pub train: Vec<String>,
    pub test: Vec<String>,
    pub train_rows: usize,
    /// Every test row, scored as an offline paper would.
    pub window: Scores,
    /// The live pipeline: median filter, a decision at 5 Hz.
    pub live: Scores,
    /// Event metrics of the per-timestep predictions (each live decision held until the next).
    #[serde(flatten)]
    pub events: EventScores,
    /// The same, per test part.
    pub files: Vec<FileResult>,
}

/// One test part's event metrics.
#[derive(Debug, Clone, Serialize)]
pub struct FileResult {
    pub name: String,
    pub samples: usize,
    #[serde(flatten)]
    pub events: EventScores,
}

/// How `evaluate` scores beyond the model: the transition rules, and where the per-timestep
/// predictions go.
#[derive(Debug, Clone, Default)]
pub struct Scoring {
    pub rules: TransitionRules,
    /// `--predictions DIR`: one CSV per test part (`t, gt, prediction, p_relax, p_open, p_close`).
    pub predictions: Option<PathBuf>,
    /// `--compensate-shift`: each test part is turned back by the band rotation its first round
    /// shows against the fold's training parts ([`crate::signal::shift`]).
    pub compensate_shift: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct Evaluation {
    pub scenario: String,
    /// The model's configuration (a `ModelConfig`, or MetaEMG's settings), as JSON.
    pub model: serde_json::Value,
    /// The name of each label, in order (relax, open, close unless the data set names its own).
    pub classes: Vec<String>,
    pub folds: Vec<FoldResult>,
    /// Means over folds.
    pub window_accuracy: f64,
    pub live_accuracy: f64,
    /// Every fold's predictions together.
    pub window: Scores,
    pub live: Scores,
    /// Event metrics over every fold's test parts: raw accuracy averaged over them,
    /// transitions pooled.
    #[serde(flatten)]
    pub events: EventScores,
    pub transition_rules: TransitionRules,
    /// What took how long (pretraining, adaptation), for models that say.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
    /// Folds and test parts that could not be scored, and why (a training part without a
    /// class; MetaEMG needs a round to adapt on).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub skipped: Vec<String>,
}

/// A recording's rows for a model, read once and shared by the folds.
pub(crate) struct Cache<'a> {
    cat: &'a [Stored],
    recordings: BTreeMap<usize, Recording>,
    /// Raw recordings stay raw for window-feature inputs (their features rectify); every
    /// other input sees them as the driver's envelope.
    keep_raw: bool,
}

impl Cache<'_> {
    fn load(&mut self, i: usize) -> Result<&Recording> {
        if !self.recordings.contains_key(&i) {
            let r = &self.cat[i];
            let mut rec = Recording::read(&r.path)?;
            // Raw when the entry says so (the session's armband mode) or the values do.
            if r.signal == SignalKind::Raw {
                rec.signal = SignalKind::Raw;
            }
            let rec = if rec.signal == SignalKind::Raw && !self.keep_raw { rec.envelope() } else { rec };
            self.recordings.insert(i, rec);
        }
        Ok(&self.recordings[&i])
    }

    fn range(&mut self, i: usize, part: Part) -> Result<std::ops::Range<usize>> {
        let rec = self.load(i)?;
        let labels: Vec<u8> = rec.samples.iter().map(|s| s.gt).collect();
        let end = crate::learn::corpus::first_round_end(&labels);
        Ok(match part {
            Part::All => 0..labels.len(),
            Part::FirstRound => 0..end,
            Part::Rest => end..labels.len(),
        })
    }

    /// Why a part holds no rows (a recording of fewer than one round has nothing after it).
    pub(crate) fn lacks_rows(&mut self, i: usize, part: Part) -> Result<Option<String>> {
        Ok(self.range(i, part)?.is_empty().then(|| {
            format!(
                "{} has no rows {}: it holds fewer than one relax–open–relax–close round",
                self.cat[i].name(),
                part.name()
            )
        }))
    }

    pub(crate) fn part(&mut self, i: usize, part: Part) -> Result<Recording> {
        let range = self.range(i, part)?;
        if range.is_empty() {
            bail!("{}", self.lacks_rows(i, part)?.unwrap_or_default());
        }
        let rec = &self.recordings[&i];
        Ok(rec.with_samples(rec.samples[range].to_vec()))
    }
}

/// The fold's reference patterns for `--compensate-shift`: its training parts' (`None` when
/// not compensating).
pub(crate) fn reference_patterns(cache: &mut Cache, fold: &Fold, scoring: &Scoring) -> Result<Option<Patterns>> {
    if !scoring.compensate_shift {
        return Ok(None);
    }
    let mut rows = Vec::new();
    for &(i, part) in &fold.train {
        rows.extend(cache.part(i, part)?.samples.into_iter().map(|s| (s.emg, s.gt)));
    }
    Ok(Some(Patterns::of(rows.iter().map(|(e, l)| (e, *l)))))
}

/// A test part as the model meets it: with a reference, turned back by the rotation its first
/// round shows (only that round's labels are read, for one number); the estimate goes to `notes`.
pub(crate) fn test_recording(
    cache: &mut Cache,
    cat: &[Stored],
    i: usize,
    part: Part,
    reference: Option<&Patterns>,
    notes: &mut Vec<String>,
) -> Result<Recording> {
    let rec = cache.part(i, part)?;
    let Some(reference) = reference else { return Ok(rec) };
    let labels: Vec<u8> = rec.samples.iter().map(|s| s.gt).collect();
    let round = crate::learn::corpus::first_round_end(&labels);
    let calibration = Patterns::of(rec.samples[..round].iter().map(|s| (&s.emg, s.gt)));
    let Some(turn) = shift::estimate(reference, &calibration) else {
        notes.push(format!(
            "{}: no relax–open–close round to estimate the band's turn: left as it is",
            part_name(cat, i, part)
        ));
        return Ok(rec);
    };
    notes.push(format!(
        "{}: {} ({:+.1}, pattern correlation {:.2}), undone",
        part_name(cat, i, part),
        turn.describe(),
        turn.electrodes,
        turn.score
    ));
    let samples = rec
        .samples
        .iter()
        .map(|s| crate::session::RecordedSample { emg: shift::rotate(&s.emg, -turn.electrodes), ..s.clone() })
        .collect();
    Ok(rec.with_samples(samples))
}

/// A part's name in tables and messages.
pub(crate) fn part_name(cat: &[Stored], i: usize, part: Part) -> String {
    match part {
        Part::All => cat[i].name(),
        _ => format!("{} ({})", cat[i].name(), part.name()),
    }
}

/// Why a fold's training part cannot train a model for every class it should know (the
/// intents, or every class the training data names), or None.
pub(crate) fn missing_classes(cat: &[Stored], fold: &Fold, labels: &[usize]) -> Option<String> {
    let mut seen = vec![0usize; labels.iter().max().map_or(0, |m| m + 1).max(CLASSES)];
    for &l in labels {
        seen[l] += 1;
    }
    let declared = fold.train.first().map(|(i, _)| cat[*i].classes.clone()).unwrap_or_default();
    let missing: Vec<String> = (0..seen.len())
        .filter(|&k| seen[k] == 0)
        .map(|k| format!("`{}`", crate::session::meta::class_name(&declared, k)))
        .collect();
    if missing.is_empty() {
        return None;
    }
    let parts: Vec<String> = fold.train.iter().map(|&(i, p)| part_name(cat, i, p)).collect();
    Some(format!("{}: its training part ({}) holds no {} sample", fold.name, parts.join(", "), missing.join(" or ")))
}

mod augment;
mod meta;
mod react;
pub use augment::Augmentation;
pub use react::ReactOptions;

/// ReactEMG in the folds (`--model reactemg`): see the `react` module.
pub fn evaluate_reactemg(
    cat: &[Stored],
    scenario: &str,
    folds: &[Fold],
    opts: &ReactOptions,
    scoring: &Scoring,
    progress: &mut dyn FnMut(usize, usize, &str),
) -> Result<Evaluation> {
    let mut timings = Vec::new();
    if opts.raw && opts.adapt.pretrains() {
        bail!("reactemg reads raw samples with --adapt scratch only: the pretraining corpus is 100 Hz envelopes");
    }
    let mut e = run_folds(cat, scenario, folds, opts.describe(), opts.raw, scoring, progress, |cache, fold| {
        react::score_fold(cache, cat, fold, opts, scoring, &mut timings)
    })?;
    e.notes.extend(timings);
    Ok(e)
}

/// MetaEMG in the folds (`--model metaemg`): see the `meta` module.
pub fn evaluate_metaemg(
    cat: &[Stored],
    scenario: &str,
    folds: &[Fold],
    opts: &crate::experiment::metaemg::Options,
    seed: i64,
    scoring: &Scoring,
    progress: &mut dyn FnMut(usize, usize, &str),
) -> Result<Evaluation> {
    let model = serde_json::json!({
        "kind": "metaemg", "window": opts.spec.window, "stride": opts.spec.stride, "hidden": opts.model.hidden,
        "meta_epochs": opts.maml.epochs, "adaptation_steps": opts.maml.finetune_epochs, "seed": seed,
    });
    run_folds(cat, scenario, folds, model, false, scoring, progress, |cache, fold| {
        meta::score_fold(cache, cat, fold, opts, seed)
    })
}

/// (predicted, truth) labels, row by row.
type Predictions = (Vec<u8>, Vec<u8>);

/// One scored test part as the live pipeline meets it: the median-filtered probabilities of
/// every row, from which the 5 Hz decisions and the per-timestep predictions follow.
pub(crate) struct TestPart {
    pub name: String,
    pub rate_hz: f64,
    pub truth: Vec<u8>,
    pub probs: Vec<Vec<f64>>,
}

impl TestPart {
    /// The live decisions `(row, label)`, at [`DECISION_HZ`].
    fn decisions(&self) -> Vec<(usize, u8)> {
        decision_samples(self.truth.len(), self.rate_hz, DECISION_HZ)
            .map(|k| (k, argmax(&self.probs[k]) as u8))
            .collect()
    }
}

/// One fold's predictions: every scored row (window), each test part as the live pipeline
/// meets it, and how many rows trained.
#[derive(Default)]
pub(crate) struct FoldScores {
    pub train_rows: usize,
    /// Test parts (or the whole fold) left unscored, and why.
    pub skipped: Vec<String>,
    /// Every scored row.
    pub window: Predictions,
    pub parts: Vec<TestPart>,
    /// What the fold's scoring found worth saying (an estimated band rotation).
    pub notes: Vec<String>,
}

impl FoldScores {
    fn unscored(why: String) -> FoldScores {
        FoldScores { skipped: vec![why], ..FoldScores::default() }
    }
}

/// Trains and tests `config` on every fold; `progress(done, total, what)` is told before each.
pub fn evaluate(
    cat: &[Stored],
    scenario: &str,
    folds: &[Fold],
    config: &ModelConfig,
    augment: Option<&Augmentation>,
    scoring: &Scoring,
    progress: &mut dyn FnMut(usize, usize, &str),
) -> Result<Evaluation> {
    let spec = config.input();
    if let Some(a) = augment {
        a.check(spec)?;
    }
    let mut notes = Vec::new();
    let keep_raw = matches!(spec, crate::model_spec::InputSpec::Features { .. });
    let rows_of = |cache: &mut Cache, i: usize, part: Part| -> Result<(Rows, f64)> {
        let rec = cache.part(i, part)?;
        let rows = Rows::from_recording(&rec, spec).map_err(|e| needs(config, &cat[i], e))?;
        Ok((rows, rec.rate_hz))
    };
    let score = |cache: &mut Cache, fold: &Fold| -> Result<FoldScores> {
        let mut train = Rows::default();
        for &(i, part) in &fold.train {
            if let Some(why) = cache.lacks_rows(i, part)? {
                return Ok(FoldScores::unscored(format!("{}: {why}", fold.name)));
            }
            train.extend(rows_of(cache, i, part)?.0);
        }
        if !matches!(config, ModelConfig::Lda { .. })
            && let Some(k) = train.y.iter().copied().find(|l| *l >= CLASSES)
        {
            bail!(
                "{}: label {k} is past relax/open/close; only the LDA models (lda, shrinkage-lda, hudgins-lda) \
                 train on a data set's further classes",
                fold.name
            );
        }
        // The lab's sessions hold single-intent recordings: a fold whose training part lacks a
        // class is said and passed over, the other folds go on.
        if let Some(why) = missing_classes(cat, fold, &train.y) {
            return Ok(FoldScores::unscored(why));
        }
        let real_rows = train.len();
        if let Some(a) = augment {
            match a.generators(cat, fold, &mut notes)? {
                Ok(generators) => {
                    let synthetic = a.rows(&generators, cache, fold, spec, 1)?;
                    notes.push(format!(
                        "{}: {} synthetic rows beside {} recorded",
                        fold.name,
                        crate::intent::model::group(synthetic.len() as u64),
                        crate::intent::model::group(real_rows as u64)
                    ));
                    train.extend(synthetic);
                }
                Err(why) => return Ok(FoldScores::unscored(why)),
            }
        }
        let model = config.fit(&train).with_context(|| format!("training on {}", fold.name))?;
        let mut out = FoldScores { train_rows: real_rows, ..Default::default() };
        let reference = reference_patterns(cache, fold, scoring)?;
        for &(i, part) in &fold.test {
            if let Some(why) = cache.lacks_rows(i, part)? {
                out.skipped.push(why);
                continue;
            }
            let rec = test_recording(cache, cat, i, part, reference.as_ref(), &mut out.notes)?;
            let rows = Rows::from_recording(&rec, spec).map_err(|e| needs(config, &cat[i], e))?;
            let rate = rec.rate_hz;
            let truth = rows.labels_u8();
            out.window.0.extend(rows.x.iter().map(|x| model.predict(x) as u8));
            out.window.1.extend(&truth);
            // A fresh copy per test recording: an adapting model (SemiEMG) starts each one as trained.
            let mut m: Box<dyn IntentModel> = model.boxed_clone();
            let probs = filtered_probabilities(m.as_mut(), &rows);
            out.parts.push(TestPart { name: part_name(cat, i, part), rate_hz: rate, truth, probs });
        }
        Ok(out)
    };
    let mut described = serde_json::to_value(config)?;
    if let Some(a) = augment {
        described["augment"] = a.describe();
    }
    let mut e = run_folds(cat, scenario, folds, described, keep_raw, scoring, progress, score)?;
    e.notes.extend(notes);
    Ok(e)
}

/// Every fold through `score`, gathered into one evaluation (`model` is what the table and
/// JSON say was evaluated).
#[allow(clippy::too_many_arguments)]
pub(crate) fn run_folds(
    cat: &[Stored],
    scenario: &str,
    folds: &[Fold],
    model: serde_json::Value,
    keep_raw: bool,
    scoring: &Scoring,
    progress: &mut dyn FnMut(usize, usize, &str),
    mut score: impl FnMut(&mut Cache, &Fold) -> Result<FoldScores>,
) -> Result<Evaluation> {
    let mut cache = Cache { cat, recordings: BTreeMap::new(), keep_raw };
    let mut results = Vec::new();
    let mut skipped = Vec::new();
    let mut notes = Vec::new();
    let (mut all_window, mut all_live): (Predictions, Predictions) = Default::default();
    let mut all_files: Vec<FileEvents> = Vec::new();
    for (n, fold) in folds.iter().enumerate() {
        progress(n, folds.len(), &fold.name);
        if let Some(why) = &fold.unscored {
            skipped.push(why.clone());
            continue;
        }
        let FoldScores { train_rows, window, parts, skipped: unscored, notes: said } = score(&mut cache, fold)?;
        skipped.extend(unscored);
        notes.extend(said);
        if window.0.is_empty() {
            continue; // nothing of the fold could be scored: said in `skipped`
        }
        let mut live: Predictions = Default::default();
        let (mut fold_files, mut files) = (Vec::new(), Vec::new());
        for part in &parts {
            let decisions = part.decisions();
            for &(k, label) in &decisions {
                live.0.push(label);
                live.1.push(part.truth[k]);
            }
            let pred = events::hold_decisions(part.truth.len(), &decisions);
            if let Some(dir) = &scoring.predictions {
                write_predictions(dir, n, part, &decisions, &pred)?;
            }
            let file = events::file_events(&pred, &part.truth, part.rate_hz, scoring.rules);
            files.push(FileResult { name: part.name.clone(), samples: file.samples, events: events::pool([&file]) });
            fold_files.push(file);
        }
        let names = |v: &[(usize, Part)]| -> Vec<String> { v.iter().map(|&(i, p)| part_name(cat, i, p)).collect() };
        results.push(FoldResult {
            name: fold.name.clone(),
            train: names(&fold.train),
            test: names(&fold.test),
            train_rows,
            window: Scores::new(&window.0, &window.1),
            live: Scores::new(&live.0, &live.1),
            events: events::pool(&fold_files),
            files,
        });
        all_files.extend(fold_files);
        all_window.0.extend(window.0);
        all_window.1.extend(window.1);
        all_live.0.extend(live.0);
        all_live.1.extend(live.1);
    }
    progress(folds.len(), folds.len(), "done");
    if results.is_empty() {
        bail!("no fold could be scored: {}", skipped.join("; "));
    }
    let mean = |f: &dyn Fn(&FoldResult) -> f64| results.iter().map(f).sum::<f64>() / results.len().max(1) as f64;
    let window = Scores::new(&all_window.0, &all_window.1);
    let declared = folds.first().and_then(|f| f.test.first()).map(|(i, _)| cat[*i].classes.clone()).unwrap_or_default();
    let classes = (0..window.confusion.classes).map(|k| crate::session::meta::class_name(&declared, k)).collect();
    Ok(Evaluation {
        scenario: scenario.to_owned(),
        model,
        classes,
        window_accuracy: mean(&|r| r.window.accuracy),
        live_accuracy: mean(&|r| r.live.accuracy),
        window,
        live: Scores::new(&all_live.0, &all_live.1),
        events: events::pool(&all_files),
        transition_rules: scoring.rules,
        folds: results,
        notes,
        skipped,
    })
}

/// `--predictions DIR`: one test part's per-timestep predictions, so a reviewer can recompute
/// every figure. Rows before the first decision predict relax with no probabilities.
fn write_predictions(
    dir: &std::path::Path,
    fold: usize,
    part: &TestPart,
    decisions: &[(usize, u8)],
    pred: &[u8],
) -> Result<()> {
    let safe: String =
        part.name.chars().map(|c| if c.is_ascii_alphanumeric() || "-_.".contains(c) { c } else { '_' }).collect();
    let path = dir.join(format!("{:03}_{safe}.csv", fold + 1));
    let write = || -> Result<()> {
        // Made with the first part scored, so a refused evaluation writes nothing.
        crate::session::fsutil::create_private_dir_all(dir)?;
        let file = crate::session::fsutil::create_private_file(&path)?;
        let mut w = csv::Writer::from_writer(std::io::BufWriter::new(file));
        let classes = part.probs.first().map_or(CLASSES, Vec::len).max(CLASSES);
        let mut header = vec!["t".to_owned(), "gt".into(), "prediction".into()];
        header.extend((0..classes).map(|k| match k {
            0 => "p_relax".to_owned(),
            1 => "p_open".into(),
            2 => "p_close".into(),
            k => format!("p_{k}"),
        }));
        w.write_record(&header)?;
        let mut held: Option<usize> = None;
        let mut next = decisions.iter().peekable();
        for (k, (truth, predicted)) in part.truth.iter().zip(pred).enumerate() {
            if next.peek().is_some_and(|d| d.0 == k) {
                held = next.next().map(|d| d.0);
            }
            let mut row = vec![format!("{:.4}", k as f64 / part.rate_hz), truth.to_string(), predicted.to_string()];
            row.extend((0..classes).map(|c| {
                held.map_or(String::new(), |d| format!("{:.6}", part.probs[d].get(c).copied().unwrap_or(0.0)))
            }));
            w.write_record(&row)?;
        }
        w.flush()?;
        Ok(())
    };
    write().with_context(|| format!("writing predictions to {}", path.display()))
}

/// What a model needs that a recording lacks, in the operator's words.
fn needs(config: &ModelConfig, r: &Stored, e: crate::intent::input::InputError) -> anyhow::Error {
    let kind = match config {
        ModelConfig::Semiemg(_) => "SemiEMG",
        _ => "this model",
    };
    anyhow::anyhow!(
        "{kind} needs the ipsilateral sensor columns; {}'s recording {} has none ({e})",
        r.subject,
        r.name()
    )
}

/// The table `evaluate` prints.
pub fn table(e: &Evaluation) -> String {
    use std::fmt::Write as _;
    let pct = |v: Option<f64>| v.map_or("   -".to_owned(), |v| format!("{:4.1}", v * 100.0));
    let mut out = String::new();
    let _ = writeln!(out, "scenario {} · model {}", e.scenario, model_name(&e.model));
    let clip = |s: &str, n: usize| -> String {
        if s.chars().count() > n { s.chars().take(n - 1).chain(['…']).collect() } else { s.to_owned() }
    };
    // One column per class, named by the data set (relax, open, close by default).
    let per_class = |s: &Scores| -> String {
        (0..e.classes.len()).map(|k| format!(" {:>6}", pct(s.per_class.get(k).copied().flatten()))).collect()
    };
    let header: String = e.classes.iter().map(|c| format!(" {:>6}", clip(c, 6))).collect();
    let event = |ev: &EventScores| -> String {
        let ms = ev.transition_latency_ms.map_or("     -".to_owned(), |v| format!("{v:6.0}"));
        format!(" {:>6} {:>6} {:>5} {ms}", pct(Some(ev.raw_accuracy)), pct(ev.transition_accuracy), ev.transitions)
    };
    let _ = writeln!(
        out,
        "{:<44} {:>8} {:>8} {:>7} {:>6} {:>6} {:>6} {:>5} {:>6}{header}",
        "fold", "train", "test", "window%", "live%", "raw%", "trans%", "n", "lat ms"
    );
    for f in &e.folds {
        let _ = writeln!(
            out,
            "{:<44} {:>8} {:>8} {:>7} {:>6}{}{}",
            clip(&f.name, 44),
            f.train_rows,
            f.window.samples,
            pct(Some(f.window.accuracy)),
            pct(Some(f.live.accuracy)),
            event(&f.events),
            per_class(&f.window),
        );
    }
    let _ = writeln!(
        out,
        "{:<44} {:>8} {:>8} {:>7} {:>6}{}{}",
        format!("mean of {} fold(s); pooled events", e.folds.len()),
        "",
        e.window.samples,
        pct(Some(e.window_accuracy)),
        pct(Some(e.live_accuracy)),
        event(&e.events),
        per_class(&e.window),
    );
    let rules = e.transition_rules;
    let _ = writeln!(
        out,
        "window%: every test row; live%: median-filtered decisions at {DECISION_HZ} Hz; per class: window\n\
         raw%: per-timestep predictions (each decision held until the next), per test part, averaged; \
         trans%: correct transitions of n, {} s buffer, relax {}; lat ms: median latency of the correct ones",
        rules.buffer_s,
        if rules.relax_allowed { "allowed" } else { "not allowed" }
    );
    for s in &e.notes {
        let _ = writeln!(out, "{s}");
    }
    for s in &e.skipped {
        let _ = writeln!(out, "not scored: {s}");
    }
    out
}

fn model_name(c: &serde_json::Value) -> String {
    let kind = c["kind"].as_str().unwrap_or_default();
    let thesis = crate::learn::maml::MamlConfig::paper().epochs as u64;
    match c["meta_epochs"].as_u64() {
        // A shorter meta-training (`--meta-epochs`) is said above every figure it made.
        Some(n) if n != thesis => format!("{kind} (meta-trained {n} epochs, the thesis {thesis})"),
        _ => kind.to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::Condition;

    fn stored(session: &str, file: &str) -> Stored {
        Stored {
            subject: "p01".into(),
            session: session.into(),
            day: 1,
            started_at: "2026-12-24T10:00:00Z".into(),
            condition: Condition::ARM_ON_TABLE_MOTOR_OFF,
            file: format!("recordings/{file}.csv"),
            source: None,
            path: PathBuf::from("/nonexistent"),
            signal: SignalKind::Envelope,
            rate_hz: 10.0,
            classes: Vec::new(),
        }
    }

    /// Probabilities that put all weight on `labels`' classes, row by row.
    fn sure(labels: &[u8]) -> Vec<Vec<f64>> {
        labels.iter().map(|&l| (0..CLASSES).map(|k| f64::from(k == l as usize)).collect()).collect()
    }

    #[test]
    fn folds_are_scored_per_window_and_at_the_live_decisions_and_averaged_by_fold() {
        let cat = vec![stored("p01/a", "one"), stored("p01/a", "two"), stored("p01/b", "three")];
        let folds = vec![
            Fold { name: "fold 1".into(), train: vec![(0, Part::All)], test: vec![(1, Part::Rest)], unscored: None },
            Fold { name: "fold 2".into(), unscored: Some("fold 2: one session only".into()), ..Fold::default() },
            Fold { name: "fold 3".into(), train: vec![(1, Part::All)], test: vec![(2, Part::All)], unscored: None },
        ];
        // Fold 1: 10 rows at 10 Hz, all right per window; its live decisions (every 2nd row at
        // 5 Hz, from row 1) read probabilities that are wrong on rows 5 and 7.
        // Fold 3: 4 rows, half right per window, its two decisions right.
        let truth1: Vec<u8> = vec![0, 0, 1, 1, 1, 0, 0, 2, 2, 2];
        let mut shown1 = truth1.clone();
        (shown1[5], shown1[7]) = (1, 0);
        let truth3: Vec<u8> = vec![0, 2, 2, 0];
        let mut calls = Vec::new();
        let mut scored = Vec::new();
        let e = run_folds(
            &cat,
            "custom",
            &folds,
            serde_json::json!({"kind": "lda"}),
            false,
            &Scoring::default(),
            &mut |n, total, what| calls.push((n, total, what.to_owned())),
            |_, fold| {
                scored.push(fold.name.clone());
                let (truth, window, probs) = if fold.name == "fold 1" {
                    (truth1.clone(), truth1.clone(), sure(&shown1))
                } else {
                    (truth3.clone(), vec![0, 0, 2, 2], sure(&truth3))
                };
                let name = part_name(&cat, fold.test[0].0, fold.test[0].1);
                Ok(FoldScores {
                    train_rows: 7,
                    window: (window, truth.clone()),
                    parts: vec![TestPart { name, rate_hz: 10.0, truth, probs }],
                    ..FoldScores::default()
                })
            },
        )
        .unwrap();
        assert_eq!(scored, ["fold 1", "fold 3"], "the unscored fold is not trained");
        assert_eq!(e.skipped, ["fold 2: one session only"]);
        assert_eq!(calls.iter().map(|c| c.0).collect::<Vec<_>>(), [0, 1, 2, 3]);
        assert_eq!(calls.last().unwrap(), &(3, 3, "done".to_owned()));
        let [f1, f3] = &e.folds[..] else { panic!("{:?}", e.folds) };
        assert_eq!((f1.window.accuracy, f3.window.accuracy), (1.0, 0.5));
        // Fold 1 decides at rows 1, 3, 5, 7, 9: two of five wrong.
        assert_eq!(f1.live.samples, 5);
        assert!((f1.live.accuracy - 0.6).abs() < 1e-12, "{:?}", f1.live);
        assert_eq!((f3.live.samples, f3.live.accuracy), (2, 1.0));
        // The headline is the mean over folds; the pooled scores are over every row.
        assert!((e.window_accuracy - 0.75).abs() < 1e-12);
        assert!((e.live_accuracy - 0.8).abs() < 1e-12);
        assert_eq!(e.window.samples, 14);
        assert!((e.window.accuracy - 12.0 / 14.0).abs() < 1e-12);
        assert_eq!(e.live.samples, 7);
        // Parts are named by session and file, the first round's rest said so.
        assert_eq!(f1.test, ["p01/a/two (after the first round)"]);
        assert_eq!(f1.files[0].name, f1.test[0]);
        assert_eq!(e.classes, ["relax", "open", "close"]);
    }

    #[test]
    fn no_scored_fold_is_an_error_that_gives_every_reason() {
        let cat = vec![stored("p01/a", "one")];
        let folds = vec![
            Fold { name: "fold 1".into(), unscored: Some("fold 1: one session only".into()), ..Fold::default() },
            Fold { name: "fold 2".into(), train: vec![(0, Part::All)], test: vec![(0, Part::All)], unscored: None },
        ];
        let err = run_folds(
            &cat,
            "session",
            &folds,
            serde_json::json!({}),
            false,
            &Scoring::default(),
            &mut |_, _, _| {},
            |_, _| Ok(FoldScores::unscored("fold 2: no close sample".into())),
        )
        .unwrap_err()
        .to_string();
        assert_eq!(err, "no fold could be scored: fold 1: one session only; fold 2: no close sample");
    }

    #[test]
    fn a_training_part_without_a_class_names_it_and_the_parts() {
        let mut cat = vec![stored("p01/a", "open_1"), stored("p01/a", "close_1")];
        let fold =
            Fold { name: "fold 1".into(), train: vec![(0, Part::All), (1, Part::FirstRound)], ..Fold::default() };
        assert_eq!(missing_classes(&cat, &fold, &[0, 1, 2, 2]), None);
        let why = missing_classes(&cat, &fold, &[0, 0, 1]).unwrap();
        assert!(why.starts_with("fold 1: its training part (p01/a/open_1, p01/a/close_1 (first round))"), "{why}");
        assert!(why.ends_with("holds no `close` sample"), "{why}");
        // A data set's own class names are used; a further class in the data makes every class
        // below it needed.
        cat[0].classes = vec!["rest".into(), "grip".into(), "pinch".into(), "point".into()];
        let why = missing_classes(&cat, &fold, &[0, 1, 3]).unwrap();
        assert!(why.ends_with("holds no `pinch` sample"), "{why}");
    }

    #[test]
    fn scores_cover_the_intents_and_any_further_class_the_data_holds() {
        let s = Scores::new(&[0, 1, 1, 2], &[0, 1, 2, 2]);
        assert_eq!((s.samples, s.accuracy), (4, 0.75));
        assert_eq!(s.per_class, vec![Some(1.0), Some(1.0), Some(0.5)]);
        let s = Scores::new(&[4, 0], &[4, 1]);
        assert_eq!(s.confusion.classes, 5, "label 4 is a fifth class");
        assert_eq!(s.per_class, vec![None, Some(0.0), None, None, Some(1.0)]);
    }

    #[test]
    fn the_table_names_the_model_and_a_meta_training_shorter_than_the_thesiss() {
        assert_eq!(model_name(&serde_json::json!({"kind": "lda"})), "lda");
        assert_eq!(model_name(&serde_json::json!({"kind": "metaemg", "meta_epochs": 50})), "metaemg");
        let short = model_name(&serde_json::json!({"kind": "metaemg", "meta_epochs": 5}));
        assert_eq!(short, "metaemg (meta-trained 5 epochs, the thesis 50)");
    }
}
