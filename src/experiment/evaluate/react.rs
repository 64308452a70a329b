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
use crate::intent::reactemg::{self, Adapt, ReactConfig, ReactEmg, ReactFile, Series, TrainConfig};
use crate::session::catalogue::Stored;
use anyhow::{Context, Result};
use std::collections::BTreeSet;
use std::path::PathBuf;
use std::time::Instant;

/// What `--model reactemg` runs with.
#[derive(Debug, Clone)]
pub struct ReactOptions {
    pub config: ReactConfig,
    pub pretrain: TrainConfig,
    pub adapt: Adapt,
    pub adaptation: TrainConfig,
    /// Where pretrained models are kept (`<store>/.models/reactemg`).
    pub models: PathBuf,
    pub device: tch::Device,
}

impl ReactOptions {
    /// The defaults, sized for the 2-core budget (docs/real-data.md).
    pub fn new(models: PathBuf, adapt: Adapt) -> ReactOptions {
        ReactOptions {
            config: ReactConfig::default(),
            pretrain: TrainConfig { epochs: 10, lr: 2e-3, batch: 32, stride_s: 0.5, seed: 1 },
            adapt,
            adaptation: TrainConfig { epochs: 30, lr: 1e-3, batch: 32, stride_s: 0.1, seed: 2 },
            models,
            device: crate::learn::default_device(),
        }
    }

    pub fn describe(&self) -> serde_json::Value {
        serde_json::json!({
            "kind": "reactemg", "config": self.config, "adapt": self.adapt.name(),
            "pretrain": self.adapt.pretrains().then_some(self.pretrain), "adaptation": self.adaptation,
        })
    }
}

fn series(cache: &mut Cache, i: usize, part: Part) -> Result<Series> {
    let rec = cache.part(i, part)?;
    Ok(Series::new(rec.samples.iter().map(|s| (s.emg, s.gt)), rec.rate_hz))
}

/// The pretrained model for a corpus: from the store's model folder, or trained and kept there.
/// A damaged or foreign file there is trained again and replaced, never trusted.
fn pretrained(
    cache: &mut Cache,
    cat: &[Stored],
    corpus: &[usize],
    opts: &ReactOptions,
    timings: &mut Vec<String>,
) -> Result<ReactEmg> {
    use sha2::Digest;
    let mut names: Vec<String> = corpus.iter().map(|&i| format!("{}/{}", cat[i].session, cat[i].file)).collect();
    names.sort();
    let key_text = serde_json::to_string(&(&names, opts.config, opts.pretrain, reactemg::SCHEME))?;
    let key: String = sha2::Sha256::digest(key_text.as_bytes()).iter().take(8).map(|b| format!("{b:02x}")).collect();
    let name = format!("pretrained-{key}");
    let json = opts.models.join(format!("{name}.json"));
    if json.exists() {
        match reactemg::load(&json, &opts.config, opts.device) {
            Ok((model, header)) => {
                timings.push(format!("pretrained model {} (kept, trained in {:.0} s)", json.display(), header.seconds));
                return Ok(model);
            }
            Err(e) => tracing::warn!(error = %format!("{e:#}"), "a kept reactemg model is unusable: training it again"),
        }
    }
    let started = Instant::now();
    let mut data = Vec::new();
    for &i in corpus {
        data.push(series(cache, i, Part::All)?);
    }
    let rate = data.first().map_or(100.0, |s| s.rate_hz);
    let mut model = ReactEmg::new(opts.config, rate, opts.pretrain.seed, opts.device)?;
    let loss = model.train(&data, Adapt::Scratch, &opts.pretrain, &mut |_| true).context("pretraining reactemg")?;
    let seconds = started.elapsed().as_secs_f64();
    let header = ReactFile {
        format: String::new(),
        config: opts.config,
        rate_hz: rate,
        training: opts.pretrain,
        corpus: key,
        recordings: names,
        seconds,
        weights: String::new(),
    };
    reactemg::save(&model, &header, &opts.models, &name)?;
    timings.push(format!(
        "pretrained on {} recording(s) in {seconds:.0} s (last epoch's loss {loss:.3}), kept as {}",
        corpus.len(),
        json.display()
    ));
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
    let mut model = if opts.adapt.pretrains() {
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
        ReactEmg::new(opts.config, rate, opts.adaptation.seed, opts.device)?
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
        let rec = test_recording(cache, cat, i, part, reference.as_ref(), &mut out.notes)?;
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
