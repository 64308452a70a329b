//! ChatEMG on the store's recordings: train one model per intent from a subject's (or everyone's)
//! recordings, continue real prompts, and score the continuations (NRMSE against what really came
//! next). The commands `orthotact chatemg train|generate|evaluate` run these.

use super::chatemg::{ChatEmg, ChatEmgConfig, ChatEmgFile, Sampling, TrainConfig, TrainReport, load_model, save_model};
use super::corpus::RecordingRef;
use super::tokens::{self, Frame, augmentations, intent_sequences};
use crate::session::Recording;
use crate::vocab::{CHANNELS, Intent};
use anyhow::{Result, bail};
use std::path::{Path, PathBuf};
use tch::Device;

/// Sequence length of training and generation (ChatEMG: 256 frames, 2.56 s at 100 Hz).
pub fn sequence_len(config: &ChatEmgConfig) -> usize {
    (config.context as usize).min(tokens::SEQUENCE)
}

fn read(r: &RecordingRef) -> Result<(Vec<[f32; CHANNELS]>, Vec<u8>)> {
    // Tokens are envelope levels: a raw recording (a 2025 session's) is read as the driver's
    // envelope, as the corpus's windows are.
    let rec = Recording::read(&r.path)?.envelope();
    Ok((rec.samples.iter().map(|s| s.emg).collect(), rec.samples.iter().map(|s| s.gt).collect()))
}

/// Every sequence of `intent` in the recordings, with its 16 rotated and flipped views.
pub fn training_sequences(refs: &[RecordingRef], intent: Intent, len: usize, stride: usize) -> Result<Vec<Vec<Frame>>> {
    let mut out = Vec::new();
    for r in refs {
        let (emg, labels) = read(r)?;
        for s in intent_sequences(&emg, &labels, intent.label(), len, stride) {
            out.extend(augmentations(&s));
        }
    }
    Ok(out)
}

/// Trains and saves `<dir>/<intent>.{json,safetensors}`; the last tenth of the sequences (before
/// augmentation order is mixed) is held out for early stopping.
pub fn train(
    refs: &[RecordingRef],
    intent: Intent,
    config: ChatEmgConfig,
    training: &TrainConfig,
    dir: &Path,
    device: Device,
    progress: &crate::jobs::Progress,
) -> Result<(PathBuf, TrainReport)> {
    let len = sequence_len(&config) + 1;
    let seqs = training_sequences(refs, intent, len.min(config.context as usize + 1), 64)?;
    if seqs.len() < 2 {
        bail!("only {} `{intent}` sequences of {len} frames in the corpus: record more first", seqs.len());
    }
    let held = (seqs.len() / 10).max(1);
    let (train_set, validation) = seqs.split_at(seqs.len() - held);
    let mut model = ChatEmg::new(config, training.seed, device);
    let report = model.train(train_set, validation, training, progress)?;
    // A cancelled training is not saved: a later run would take it for a finished one.
    progress.stop_if_cancelled()?;
    let file = ChatEmgFile {
        format: String::new(),
        version: 1,
        config,
        intent,
        training: training.clone(),
        report: Some(report.clone()),
        provenance: crate::intent::model::Provenance {
            recordings: refs.iter().map(|r| r.path.display().to_string()).collect(),
            samples: (train_set.len() * len) as u64,
            seed: Some(training.seed as u64),
            software: crate::session::Software::current().version,
            ..Default::default()
        },
        weights: String::new(),
    };
    crate::session::fsutil::create_private_dir_all(dir)?;
    Ok((save_model(&model, &file, dir, intent.name())?, report))
}

/// NRMSE of continuations: for each `intent` segment long enough, prompt with its first `prompt`
/// frames, complete to the sequence length, and compare the generated part with the real one
/// (mean over channels). Returns one value per segment.
pub fn evaluate(model_json: &Path, refs: &[RecordingRef], prompt: usize, sampling: Sampling) -> Result<Vec<f64>> {
    let (model, file) = load_model(model_json, Device::Cpu)?;
    let len = sequence_len(&model.config);
    if prompt == 0 || prompt >= len {
        bail!("the prompt ({prompt} frames) must be shorter than the sequence ({len})");
    }
    let mut out = Vec::new();
    for r in refs {
        let (emg, labels) = read(r)?;
        for real in intent_sequences(&emg, &labels, file.intent.label(), len, len) {
            let generated = model.generate(&real[..prompt], len, sampling, true)?;
            let real_part = tokens::detokenize(&real[prompt..]);
            let synthetic = tokens::detokenize(&generated[prompt..]);
            let per_channel: Vec<f64> = (0..CHANNELS)
                .filter_map(|c| {
                    let a: Vec<f32> = real_part.iter().map(|f| f[c]).collect();
                    let b: Vec<f32> = synthetic.iter().map(|f| f[c]).collect();
                    tokens::nrmse(&a, &b)
                })
                .collect();
            out.push(crate::stats::mean(&per_channel));
        }
    }
    Ok(out)
}

/// `count` synthetic sequences continuing `prompts` (taken in turn), 16 prompts per batch.
/// `after_batch(done)` runs after each batch; returning false stops (cancellation).
pub fn synthesize(
    model: &ChatEmg,
    prompts: &[Vec<Frame>],
    count: usize,
    seed: i64,
    mut after_batch: impl FnMut(usize) -> bool,
) -> Result<Vec<Vec<Frame>>> {
    if prompts.is_empty() {
        bail!("no prompts to continue");
    }
    let len = sequence_len(&model.config);
    let mut out = Vec::with_capacity(count);
    while out.len() < count {
        let done = out.len();
        let batch: Vec<Vec<Frame>> =
            (0..16.min(count - done)).map(|i| prompts[(done + i) % prompts.len()].clone()).collect();
        let sampling = Sampling { seed: seed + done as i64, ..Default::default() };
        out.extend(model.generate_batch(&batch, len, sampling, true)?);
        if !after_batch(out.len()) {
            bail!("cancelled");
        }
    }
    Ok(out)
}

/// Synthetic sequences as a recording file (`gt,time_elapsed,emg0..emg7`, 100 Hz, every row
/// labelled `intent`), written atomically and 0600. Returns the rows written.
pub fn write_csv(path: &Path, intent: Intent, sequences: &[Vec<Frame>]) -> Result<u64> {
    let frames = sequences.iter().flatten();
    let rows = frames.clone().count() as u64;
    let csv = crate::session::minimal_csv(frames.enumerate().map(|(k, f)| (intent.label(), k as f64 / 100.0, *f)));
    crate::session::fsutil::write_atomic(path, csv.as_bytes())
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))?;
    Ok(rows)
}
