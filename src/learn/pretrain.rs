//! ReactEMG's pretraining on other people's recordings ([`crate::intent::reactemg`]): the corpus
//! of the store's recordings that do not belong to a subject (the lab's healthy members, other
//! patients) or the simulated cohort, trained once and kept under `<store>/.models/reactemg/`
//! keyed by its corpus and settings. `evaluate --model reactemg` and a session's train stage
//! share the one kept model.

use crate::intent::reactemg::{self, Adapt, ReactConfig, ReactEmg, ReactFile, Series, TrainConfig};
use crate::jobs::Progress;
use crate::session::Recording;
use crate::session::catalogue::Stored;
use crate::signal::SignalKind;
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The model folder of a store.
pub fn models_dir(store: &Path) -> PathBuf {
    store.join(".models/reactemg")
}

/// How a corpus is pretrained on.
#[derive(Debug, Clone)]
pub struct Pretraining {
    pub config: ReactConfig,
    pub train: TrainConfig,
    /// Where pretrained models are kept.
    pub models: PathBuf,
    pub device: tch::Device,
}

impl Pretraining {
    /// The defaults, sized for the 2-core budget (docs/real-data.md).
    pub fn new(models: PathBuf) -> Pretraining {
        Pretraining {
            config: ReactConfig::default(),
            train: TrainConfig { epochs: 10, lr: 2e-3, batch: 32, stride_s: 0.5, seed: 1 },
            models,
            device: crate::learn::default_device(),
        }
    }

    /// The pretrained model for a corpus (recordings named `session/file`, loaded by `load`):
    /// from the model folder, or trained and kept there. A damaged or foreign file there is
    /// trained again and replaced, never trusted. Returns the model and a line saying where it
    /// came from and how long it took.
    pub fn pretrained(
        &self,
        names: Vec<String>,
        load: &mut dyn FnMut(usize) -> Result<Series>,
        progress: &mut dyn FnMut(f64) -> bool,
    ) -> Result<(ReactEmg, String)> {
        use sha2::Digest;
        let mut sorted = names.clone();
        sorted.sort();
        let key_text = serde_json::to_string(&(&sorted, self.config, self.train, reactemg::SCHEME))?;
        let key: String =
            sha2::Sha256::digest(key_text.as_bytes()).iter().take(8).map(|b| format!("{b:02x}")).collect();
        let name = format!("pretrained-{key}");
        let json = self.models.join(format!("{name}.json"));
        if json.exists() {
            match reactemg::load(&json, &self.config, self.device) {
                Ok((model, header)) => {
                    let line = format!(
                        "pretrained on {} recording(s) of other subjects (kept as {}, trained in {:.0} s)",
                        header.recordings.len(),
                        json.display(),
                        header.seconds
                    );
                    return Ok((model, line));
                }
                Err(e) => {
                    tracing::warn!(error = %format!("{e:#}"), "a kept reactemg model is unusable: training it again")
                }
            }
        }
        let started = Instant::now();
        let mut data = Vec::with_capacity(names.len());
        for (i, name) in names.iter().enumerate() {
            data.push(load(i).with_context(|| format!("reading {name} to pretrain on"))?);
        }
        let rate = data.first().map_or(100.0, |s| s.rate_hz);
        let mut model = ReactEmg::new(self.config, rate, self.train.seed, self.device)?;
        let loss = model.train(&data, Adapt::Scratch, &self.train, progress).context("pretraining reactemg")?;
        let seconds = started.elapsed().as_secs_f64();
        let header = ReactFile {
            format: String::new(),
            config: self.config,
            rate_hz: rate,
            training: self.train,
            corpus: key,
            recordings: sorted,
            seconds,
            weights: String::new(),
        };
        reactemg::save(&model, &header, &self.models, &name)?;
        let line = format!(
            "pretrained on {} recording(s) of other subjects in {seconds:.0} s (last epoch's loss {loss:.3}), kept as {}",
            names.len(),
            json.display()
        );
        Ok((model, line))
    }
}

/// A stored recording as ReactEMG reads it: raw recordings through the live driver's envelope.
pub fn series_of(r: &Stored) -> Result<Series> {
    let mut rec = Recording::read(&r.path)?;
    // Raw when the entry says so (the session's armband mode) or the values do.
    if r.signal == SignalKind::Raw {
        rec.signal = SignalKind::Raw;
    }
    let rec = rec.envelope();
    Ok(Series::new(rec.samples.iter().map(|s| (s.emg, s.gt)), rec.rate_hz))
}

/// For a session's train stage: the model pretrained on every completed recording of the store
/// that is not `subject`'s, or `None` (and why) when there is none.
pub fn for_subject(store: &Path, subject: &str, progress: &Progress) -> Result<(Option<ReactEmg>, String)> {
    let cat = crate::session::catalogue::catalogue(store)?;
    let corpus: Vec<&Stored> = cat.iter().filter(|r| r.subject != subject).collect();
    if corpus.is_empty() {
        return Ok((None, "no other subject's recordings in the store to pretrain on".into()));
    }
    progress.report(0.05, format!("pretraining on {} recording(s) of other subjects", corpus.len()));
    let names = corpus.iter().map(|r| format!("{}/{}", r.session, r.file)).collect();
    let p = Pretraining::new(models_dir(store));
    let (net, line) = p.pretrained(names, &mut |i| series_of(corpus[i]), &mut |f| {
        progress.report(0.05 + 0.2 * f, format!("pretraining on {} recording(s) of other subjects", corpus.len()));
        !progress.cancelled()
    })?;
    Ok((Some(net), line))
}
