//! `evaluate --model reactemg`: the per-timestep sequence model ([`crate::intent::reactemg`]) in
//! the folds. Unless `--adapt scratch`, the model is first pretrained on every recording of the
//! store that does not belong to a test subject of the fold (the lab's healthy members, other
//! patients), kept under `<store>/.models/reactemg/` keyed by its corpus and settings so that
//! it is trained once; it is then adapted on the fold's training part as `--adapt` says and
//! scored on the test parts with a decision at 5 Hz, each reading the 3 s before it.

use super::{
    Cache, Fold, FoldScores, Part, Scoring, TestPart, missing_classes, part_name, reference_patterns, test_recording,
};
use crate::intent::metrics::{DECISION_HZ, decision_step};
use crate::intent::model::argmax;
use crate::intent::reactemg::{Adapt, ReactEmg, Series, TrainConfig};
use crate::learn::pretrain::Pretraining;
use crate::session::catalogue::Stored;
use anyhow::{Context, Result};
use std::collections::BTreeSet;
use std::path::PathBuf;
use std::time::Instant;

/// What `--model reactemg` runs with.
#[derive(Debug, Clone)]
pub struct ReactOptions {
    /// The corpus's pretraining (its network's shape is the model's).
    pub pretraining: Pretraining,
    pub adapt: Adapt,
    pub adaptation: TrainConfig,
    /// Raw recordings' samples themselves (rectified, at their own ~200 Hz) instead of the
    /// driver's 100 Hz envelope; with `Adapt::Scratch` only (the corpus is envelopes).
    pub raw: bool,
    /// `--pretrain-sim`: pretrain on the simulated cohort's sessions instead of the store's
    /// other subjects.
    pub sim_corpus: Option<Vec<crate::learn::corpus::RecordingRef>>,
}

impl ReactOptions {
    /// The defaults, sized for the 2-core budget (docs/real-data.md); pretrained models are
    /// kept in `models` (`<store>/.models/reactemg`).
    pub fn new(models: PathBuf, adapt: Adapt) -> ReactOptions {
        ReactOptions {
            pretraining: Pretraining::new(models),
            adapt,
            adaptation: TrainConfig { epochs: 30, lr: 1e-3, batch: 32, stride_s: 0.1, seed: 2 },
            raw: false,
            sim_corpus: None,
        }
    }

    pub fn describe(&self) -> serde_json::Value {
        let p = &self.pretraining;
        serde_json::json!({
            "kind": "reactemg", "config": p.config, "adapt": self.adapt.name(),
            "pretrain": self.adapt.pretrains().then_some(p.train), "adaptation": self.adaptation,
            "input": if self.raw { "raw rectified" } else { "envelope" },
            "corpus": if self.sim_corpus.is_some() { "simulated cohort" } else { "the store's other subjects" },
        })
    }
}

/// A part as the model reads it: the cache keeps raw recordings raw only for `--raw`, and
/// those are rectified at their own rate here.
fn series(cache: &mut Cache, i: usize, part: Part) -> Result<Series> {
    let rec = cache.part(i, part)?.rectified();
    Ok(Series::new(rec.samples.iter().map(|s| (s.emg, s.gt)), rec.rate_hz))
}

/// The pretrained model for a corpus of the catalogue, read through the fold's cache.
fn pretrained(
    cache: &mut Cache,
    cat: &[Stored],
    corpus: &[usize],
    opts: &ReactOptions,
    timings: &mut Vec<String>,
) -> Result<ReactEmg> {
    let names = corpus.iter().map(|&i| format!("{}/{}", cat[i].session, cat[i].file)).collect();
    let (model, line) =
        opts.pretraining.pretrained(names, &mut |k| series(cache, corpus[k], Part::All), &mut |_| true)?;
    timings.push(line);
    Ok(model)
}

pub(crate) fn score_fold(
    cache: &mut Cache,
    cat: &[Stored],
    fold: &Fold,
    opts: &ReactOptions,
    scoring: &Scoring,
    timings: &mut Vec<String>,
) -> Result<FoldScores> {
    let mut train = Vec::new();
    if opts.adapt != Adapt::None {
        for &(i, part) in &fold.train {
            if let Some(why) = cache.lacks_rows(i, part)? {
                return Ok(FoldScores::unscored(format!("{}: {why}", fold.name)));
            }
            train.push(series(cache, i, part)?);
        }
        let labels: Vec<usize> = train.iter().flat_map(|s| s.labels.iter().map(|l| *l as usize)).collect();
        if let Some(why) = missing_classes(cat, fold, &labels) {
            return Ok(FoldScores::unscored(why));
        }
    }
    let test_subjects: BTreeSet<&str> = fold.test.iter().map(|&(i, _)| cat[i].subject.as_str()).collect();
    let mut model = if let (true, Some(sim)) = (opts.adapt.pretrains(), &opts.sim_corpus) {
        let names = sim.iter().map(|r| r.path.display().to_string()).collect();
        let load = &mut |k: usize| {
            let rec = crate::session::Recording::read(&sim[k].path)?;
            Ok(Series::new(rec.samples.iter().map(|s| (s.emg, s.gt)), rec.rate_hz))
        };
        let (model, line) = opts.pretraining.pretrained(names, load, &mut |_| true)?;
        timings.push(line.replace("of other subjects", "of the simulated cohort"));
        model
    } else if opts.adapt.pretrains() {
        let corpus: Vec<usize> = (0..cat.len()).filter(|&i| !test_subjects.contains(cat[i].subject.as_str())).collect();
        if corpus.is_empty() {
            let subjects: Vec<&str> = test_subjects.into_iter().collect();
            return Ok(FoldScores::unscored(format!(
                "{}: no recording of another subject than {} to pretrain on (--adapt scratch trains on the fold alone)",
                fold.name,
                subjects.join(", ")
            )));
        }
        pretrained(cache, cat, &corpus, opts, timings)?
    } else {
        let rate = train.first().map_or(100.0, |s| s.rate_hz);
        ReactEmg::new(opts.pretraining.config, rate, opts.adaptation.seed, opts.pretraining.device)?
    };
    let started = Instant::now();
    let mode = if opts.adapt.pretrains() { opts.adapt } else { Adapt::Scratch };
    let loss = model
        .train(&train, mode, &opts.adaptation, &mut |_| true)
        .with_context(|| format!("adapting on {}", fold.name))?;
    let adapt_s = started.elapsed().as_secs_f64();
    let started = Instant::now();
    let mut out = FoldScores { train_rows: train.iter().map(|s| s.labels.len()).sum(), ..Default::default() };
    let reference = reference_patterns(cache, fold, scoring)?;
    for &(i, part) in &fold.test {
        if let Some(why) = cache.lacks_rows(i, part)? {
            out.skipped.push(why);
            continue;
        }
        let rec = test_recording(cache, cat, i, part, reference.as_ref(), &mut out.notes)?.rectified();
        let s = Series::new(rec.samples.iter().map(|x| (x.emg, x.gt)), rec.rate_hz);
        let every = decision_step(s.rate_hz, DECISION_HZ);
        let probs = model.predict_series(&s, every)?;
        out.window.0.extend(probs.iter().map(|p| argmax(p) as u8));
        out.window.1.extend(&s.labels);
        out.parts.push(TestPart { name: part_name(cat, i, part), rate_hz: s.rate_hz, truth: s.labels, probs });
    }
    let adapted = if loss.is_finite() {
        format!("adapted ({}) in {adapt_s:.1} s (last epoch's loss {loss:.3})", mode.name())
    } else {
        "not adapted (zero-shot)".to_owned()
    };
    timings.push(format!("{}: {adapted}, scored in {:.1} s", fold.name, started.elapsed().as_secs_f64()));
    Ok(out)
}
