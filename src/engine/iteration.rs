//! The engine's background work between recordings: training a classifier on the session's
//! recordings and evaluating it on the held-out ones. Both read only finished CSVs, so they can run
//! on a job thread while the armband keeps streaming.

use crate::intent::input::Rows;
use crate::intent::live::filtered_predictions;
use crate::intent::metrics::{Confusion, Metrics, fisher_ratio, weight_variance};
use crate::intent::model::BuildModel as _;
use crate::intent::model::{CLASSES, IntentModel, Provenance};
use crate::jobs::Progress;
use crate::model_spec::ModelConfig;
use crate::protocol::TrainData;
use crate::report::records::{IterationMetrics, REVIEW_BINS, ReviewedRecording, Separability, TrainingReview};
use crate::session::{EntryOutcome, Recording, RecordingEntry, SessionLayout};
use crate::vocab::Intent;
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

pub struct Trained {
    pub model: Box<dyn IntentModel>,
    pub review: TrainingReview,
    pub provenance: Provenance,
}

/// Which finished recordings belong to an iteration's training or held-out set.
pub fn select(entries: &[RecordingEntry], iteration: u32, data: TrainData, training: bool) -> Vec<RecordingEntry> {
    entries
        .iter()
        .filter(|e| e.holds_data())
        .filter(|e| e.training == training)
        .filter(|e| iteration == 0 || data == TrainData::Session || e.iteration == iteration)
        .filter(|e| data != TrainData::Session || e.iteration <= iteration || iteration == 0)
        .cloned()
        .collect()
}

fn rows_of(dir: &Path, entries: &[RecordingEntry], model: &ModelConfig) -> Result<(Rows, f64)> {
    let mut rows = Rows::default();
    let mut rate = 0.0;
    for e in entries {
        let path = dir.join(&e.file);
        let rec = Recording::read(&path)?;
        rate = rec.rate_hz;
        rows.extend(Rows::from_recording(&rec, model.input()).with_context(|| path.display().to_string())?);
    }
    Ok((rows, rate))
}

pub struct TrainRequest {
    pub dir: PathBuf,
    pub entries: Vec<RecordingEntry>,
    pub config: ModelConfig,
    pub data: TrainData,
    pub iteration: u32,
    pub seed: u64,
    /// The store, for models pretrained on other subjects' recordings (ReactEMG).
    pub store: PathBuf,
    pub subject: String,
}

/// The configuration's model fitted on `rows`; ReactEMG pretrained on the store's other
/// subjects first (unless `adapt = "scratch"`), and from scratch when there are none.
fn fit(req: &TrainRequest, rows: &Rows, progress: &Progress) -> Result<Box<dyn IntentModel>> {
    let ModelConfig::Reactemg { epochs, seed, adapt } = req.config else { return req.config.fit(rows) };
    let mut model = crate::intent::reactemg::ReactModel::new(epochs, seed, adapt);
    if adapt.pretrains() {
        match crate::learn::pretrain::for_subject(&req.store, &req.subject, progress)? {
            (Some(net), line) => {
                progress.note(line.clone());
                model = model.adapting(net, line);
            }
            (None, why) => progress.note(format!("{why}: ReactEMG trains from scratch on the session")),
        }
        progress.stop_if_cancelled()?;
    }
    progress.report(0.3, format!("fitting {} samples", crate::intent::model::group(rows.len() as u64)));
    model.fit(rows)?;
    Ok(Box::new(model))
}

pub fn train(req: TrainRequest, progress: &Progress) -> Result<Trained> {
    let train_set = select(&req.entries, req.iteration, req.data, true);
    let test_set = select(&req.entries, req.iteration, TrainData::Iteration, false);
    if train_set.is_empty() {
        bail!("no finished training recordings in iteration {}: record them first (back)", req.iteration);
    }
    progress.report(0.05, format!("reading {} training recordings", train_set.len()));
    let (train_rows, _) = rows_of(&req.dir, &train_set, &req.config)?;
    for intent in Intent::ALL {
        if !train_rows.y.contains(&(intent.label() as usize)) {
            bail!("the training recordings hold no `{intent}` samples");
        }
    }
    progress.report(0.3, format!("fitting {} samples", crate::intent::model::group(train_rows.len() as u64)));
    let model = fit(&req, &train_rows, progress)?;
    progress.report(0.6, "scoring the training recordings");
    let train_pred = filtered_predictions(model.boxed_clone().as_mut(), &train_rows);
    let train_accuracy = crate::intent::metrics::accuracy(&train_pred, &train_rows.labels_u8());
    progress.report(0.75, format!("scoring {} held-out recordings", test_set.len()));
    let (test_rows, _) = rows_of(&req.dir, &test_set, &req.config)?;
    let (confusion, test_accuracy) = if test_rows.is_empty() {
        (Confusion::new(&train_pred, &train_rows.labels_u8(), CLASSES), None)
    } else {
        let pred = filtered_predictions(model.boxed_clone().as_mut(), &test_rows);
        let c = Confusion::new(&pred, &test_rows.labels_u8(), CLASSES);
        let acc = c.accuracy();
        (c, Some(acc))
    };
    let review = TrainingReview {
        iteration: req.iteration,
        model: model.describe(),
        train_samples: train_rows.len() as u64,
        test_samples: test_rows.len() as u64,
        train_accuracy,
        test_accuracy,
        per_class: confusion.per_class_accuracy(),
        confusion,
        recordings: train_set
            .iter()
            .chain(&test_set)
            .map(|e| reviewed(&req.dir, e, model.as_ref(), &req.config))
            .collect::<Result<_>>()?,
    };
    let provenance = Provenance {
        recordings: train_set.iter().map(|e| e.file.clone()).collect(),
        samples: train_rows.len() as u64,
        iteration: Some(req.iteration),
        seed: Some(req.seed),
        software: crate::session::Software::current().version,
        train_accuracy: Some(train_accuracy),
        test_accuracy,
    };
    progress.report(1.0, "trained");
    Ok(Trained { model, review, provenance })
}

/// One recording as the review shows it: the classifier's accuracy on it, its signal and labels
/// in [`REVIEW_BINS`] spans.
fn reviewed(
    dir: &Path,
    e: &RecordingEntry,
    model: &dyn IntentModel,
    config: &ModelConfig,
) -> Result<ReviewedRecording> {
    let path = dir.join(&e.file);
    let rec = Recording::read(&path)?;
    let rows = Rows::from_recording(&rec, config.input()).with_context(|| path.display().to_string())?;
    let pred = filtered_predictions(model.boxed_clone().as_mut(), &rows);
    let n = rec.samples.len();
    let (mut envelope, mut labels) = (Vec::with_capacity(REVIEW_BINS), Vec::with_capacity(REVIEW_BINS));
    for b in 0..REVIEW_BINS.min(n) {
        let span = &rec.samples[b * n / REVIEW_BINS.min(n)..(b + 1) * n / REVIEW_BINS.min(n)];
        let level = span.iter().map(|s| s.emg.iter().map(|v| v.abs()).sum::<f32>() / s.emg.len() as f32).sum::<f32>();
        envelope.push(level / span.len().max(1) as f32);
        let mut counts = [0usize; 256];
        span.iter().for_each(|s| counts[usize::from(s.gt)] += 1);
        labels.push((0..=255u8).max_by_key(|&l| (counts[usize::from(l)], std::cmp::Reverse(l))).unwrap_or(0));
    }
    Ok(ReviewedRecording {
        file: e.file.clone(),
        condition: e.condition,
        k: e.k,
        training: e.training,
        seconds: (e.ended_s - e.started_s).max(0.0),
        samples_per_label: e.samples_per_label.clone(),
        accuracy: crate::intent::metrics::accuracy(&pred, &rows.labels_u8()),
        envelope,
        labels,
    })
}

pub fn evaluate(
    dir: &Path,
    entries: &[RecordingEntry],
    model: &dyn IntentModel,
    iteration: u32,
    progress: &Progress,
) -> Result<IterationMetrics> {
    let config = model.config();
    let (test_set, looped): (Vec<RecordingEntry>, Vec<RecordingEntry>) =
        select(entries, iteration, TrainData::Iteration, false).into_iter().partition(|e| !e.looped);
    let train_set = select(entries, iteration, TrainData::Iteration, true);
    if test_set.is_empty() && !looped.is_empty() {
        let names: Vec<&str> = looped.iter().map(|e| e.file.as_str()).collect();
        bail!(
            "every held-out recording of iteration {iteration} repeats data a looped replay played before \
             ({}): scoring it would test on training data; replay a longer file, or without loop",
            names.join(", ")
        );
    }
    if test_set.is_empty() {
        bail!("no finished held-out recordings in iteration {iteration} to evaluate on");
    }
    let mut all_pred = Vec::new();
    let mut all_truth = Vec::new();
    let mut per_recording = Vec::new();
    let mut rate = 0.0;
    for (i, e) in test_set.iter().enumerate() {
        progress.report(i as f64 / (test_set.len() + 1) as f64, format!("evaluating {}", e.file));
        let (rows, r) = rows_of(dir, std::slice::from_ref(e), &config)?;
        rate = r;
        // Each recording starts with fresh filters, as live.
        let pred = filtered_predictions(model.boxed_clone().as_mut(), &rows);
        let truth = rows.labels_u8();
        per_recording.push((e.file.clone(), crate::intent::metrics::accuracy(&pred, &truth)));
        all_pred.extend(pred);
        all_truth.extend(truth);
    }
    progress.report(0.9, "separability");
    let (train_rows, _) = rows_of(dir, &train_set, &config)?;
    let weights = model.weights();
    let separability = Separability {
        open_weight_variance: weights.as_ref().map(|w| weight_variance(&w[Intent::Open.label() as usize])),
        weights,
        fisher_ratio: if train_rows.is_empty() {
            0.0
        } else {
            fisher_ratio(&train_rows.x, &train_rows.labels_u8(), CLASSES)
        },
    };
    Ok(IterationMetrics {
        iteration,
        model: model.describe(),
        test_recordings: test_set.iter().map(|e| e.file.clone()).collect(),
        looped_left_out: looped.iter().map(|e| e.file.clone()).collect(),
        rate_hz: rate,
        metrics: Metrics::compute(&all_pred, &all_truth, rate),
        per_recording,
        separability,
    })
}

/// ChatEMG synthetic data for an iteration: each intent's model continues prompts cut from the
/// iteration's training recordings; the sequences go to `recordings/synthetic_it<N>_<intent>.csv`
/// and become training data.
pub struct GenerateRequest {
    pub dir: PathBuf,
    pub entries: Vec<RecordingEntry>,
    pub iteration: u32,
    pub models: PathBuf,
    pub per_intent: u32,
    pub prompt: u32,
    pub seed: u64,
}

pub fn generate(req: GenerateRequest, progress: &Progress) -> Result<Vec<RecordingEntry>> {
    use crate::learn::{chatemg, onboard, tokens};
    let sources = select(&req.entries, req.iteration, TrainData::Iteration, true);
    let sources: Vec<&RecordingEntry> = sources.iter().filter(|e| !e.synthetic).collect();
    if sources.is_empty() {
        bail!("no training recordings in iteration {} to prompt ChatEMG with", req.iteration);
    }
    let mut recs = Vec::new();
    for e in &sources {
        recs.push(Recording::read(&req.dir.join(&e.file))?);
    }
    let mut out = Vec::new();
    for (n, intent) in Intent::ALL.into_iter().enumerate() {
        let path = req.models.join(format!("{}.json", intent.name()));
        let (model, _) = chatemg::load_model(&path, crate::learn::default_device()).with_context(|| {
            format!("the `{intent}` model (train it with `orthotact chatemg train --intent {intent}`)")
        })?;
        let len = onboard::sequence_len(&model.config);
        let prompt = (req.prompt as usize).min(len - 1);
        let total = req.per_intent as usize;
        // One random prompt per synthetic sequence, spread over the training recordings.
        let per_recording = total.div_ceil(recs.len());
        let prompts: Vec<Vec<tokens::Frame>> = recs
            .iter()
            .enumerate()
            .flat_map(|(i, r)| {
                let emg: Vec<_> = r.samples.iter().map(|s| s.emg).collect();
                let labels: Vec<u8> = r.samples.iter().map(|s| s.gt).collect();
                let seed = req.seed.wrapping_add(1000 * n as u64 + i as u64);
                tokens::random_prompts(&emg, &labels, intent.label(), prompt, per_recording, seed)
            })
            .collect();
        if prompts.is_empty() {
            bail!("no `{intent}` stretch of {prompt} frames in the training recordings to prompt with");
        }
        let file = SessionLayout::synthetic(req.iteration, intent);
        let sequences = onboard::synthesize(&model, &prompts, total, req.seed as i64, |written| {
            progress.report(
                (n as f64 + written as f64 / total as f64) / 3.0,
                format!("{intent}: {written}/{total} synthetic sequences"),
            );
            !progress.cancelled()
        })?;
        // Written whole or not at all: a crash never leaves half a synthetic file to adopt.
        let rows = onboard::write_csv(&req.dir.join(&file), intent, &sequences)?;
        let mut per_label = vec![0; 3];
        per_label[intent.label() as usize] = rows;
        out.push(RecordingEntry {
            file,
            condition: sources[0].condition,
            k: 0,
            iteration: req.iteration,
            synthetic: true,
            looped: false,
            attempt: 1,
            training: true,
            outcome: EntryOutcome::Completed,
            samples: rows,
            samples_per_label: per_label,
            started_s: 0.0,
            ended_s: rows as f64 / 100.0,
            info: Default::default(),
            replaced_by: None,
        });
    }
    Ok(out)
}

/// A training's files in the session: `models/iteration-N.json` (`-2`, `-3` for a retraining)
/// and `reports/training-iteration-N.json`. Written by the training job, never on the engine
/// thread.
pub fn save_trained(dir: &Path, trained: &Trained) -> Result<String> {
    let layout = SessionLayout::of(dir);
    let path = layout.new_model(trained.review.iteration);
    crate::intent::model::save(trained.model.as_ref(), trained.provenance.clone(), &path)?;
    let review_path = layout.training_review(trained.review.iteration);
    crate::session::fsutil::write_atomic(&review_path, &serde_json::to_vec_pretty(&trained.review)?)
        .with_context(|| format!("writing {}", review_path.display()))?;
    Ok(layout.relative(&path))
}

/// An evaluation's files: `reports/iteration-N.json`, then the session report without its
/// t-SNE (the final report has it). A report that cannot be written does not fail the
/// evaluation: its error comes back beside the metrics.
pub fn save_evaluation(dir: &Path, metrics: &IterationMetrics, seed: u64) -> Result<Option<String>> {
    let path = SessionLayout::of(dir).iteration_report(metrics.iteration);
    crate::session::fsutil::write_atomic(&path, &serde_json::to_vec_pretty(metrics)?)
        .with_context(|| format!("writing {}", path.display()))?;
    let opts = crate::report::ReportOptions { tsne_per_intent: 0, seed };
    Ok(crate::report::write_session_report_with(dir, &opts).err().map(|e| format!("{e:#}")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::Condition;

    /// A recording whose channels read 100 + 300 × label: any LDA separates it.
    fn write_recording(dir: &Path, file: &str) {
        let text = crate::session::minimal_csv((0..400).map(|i| {
            let gt = [0u8, 1, 0, 2][(i / 25) % 4];
            (gt, i as f64 * 0.01, [100 + 300 * gt as usize + i % 5; 8])
        }));
        std::fs::create_dir_all(dir.join("recordings")).unwrap();
        std::fs::write(dir.join(file), text).unwrap();
    }

    fn entry(file: &str, training: bool, looped: bool) -> RecordingEntry {
        RecordingEntry {
            file: file.into(),
            condition: Condition::ARM_ON_TABLE_MOTOR_OFF,
            k: 1,
            iteration: 1,
            synthetic: false,
            looped,
            attempt: 1,
            training,
            outcome: EntryOutcome::Completed,
            samples: 400,
            samples_per_label: vec![200, 100, 100],
            started_s: 0.0,
            ended_s: 4.0,
            info: Default::default(),
            replaced_by: None,
        }
    }

    #[test]
    fn a_looped_replays_recordings_are_never_scored() {
        let dir = tempfile::tempdir().unwrap();
        for f in ["recordings/a.csv", "recordings/b.csv", "recordings/c.csv"] {
            write_recording(dir.path(), f);
        }
        let mut entries = vec![entry("recordings/a.csv", true, false), entry("recordings/b.csv", false, true)];
        let (rows, _) = rows_of(dir.path(), &entries[..1], &ModelConfig::default()).unwrap();
        let model = ModelConfig::default().fit(&rows).unwrap();
        let err = evaluate(dir.path(), &entries, model.as_ref(), 1, &Progress::unwatched()).unwrap_err().to_string();
        assert!(err.contains("looped replay") && err.contains("recordings/b.csv"), "{err}");
        entries.push(entry("recordings/c.csv", false, false));
        let m = evaluate(dir.path(), &entries, model.as_ref(), 1, &Progress::unwatched()).unwrap();
        assert_eq!(m.test_recordings, ["recordings/c.csv"]);
        assert_eq!(m.looped_left_out, ["recordings/b.csv"]);
        assert_eq!(m.per_recording.len(), 1, "only the recording that is not a loop was scored");
    }
}
