//! The offline corpus: recordings of the session store cut into tasks for the neural models.
//! A task is one recording; its support set is the windows ending in the first round, its query
//! set the rest (METHODS.md). Windows are `window` samples × 8 channels, clipped to [0, 1000] and
//! scaled to [−1, 1], labelled with the cue of their last sample.

use crate::intent::input::Rows;
use crate::protocol::Condition;
use crate::session::Recording;
use crate::signal::clip_scale;
use crate::signal::window::windows;
use crate::vocab::CHANNELS;
use anyhow::{Result, bail};
use std::path::{Path, PathBuf};
use tch::{Device, Kind, Tensor};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowSpec {
    /// Samples per window (200 = 2 s at 100 Hz).
    pub window: usize,
    /// Samples between window starts (1 = the paper's 10 ms at 100 Hz).
    pub stride: usize,
}

impl WindowSpec {
    pub fn paper() -> Self {
        WindowSpec { window: 200, stride: 1 }
    }
}

/// One finished recording of the store.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingRef {
    pub subject: String,
    /// The subject's visit (session index).
    pub day: u32,
    pub condition: Condition,
    pub path: PathBuf,
}

/// Every completed recording under `data`, ordered by subject, day and file.
pub fn recordings(data: &Path) -> Result<Vec<RecordingRef>> {
    let mut out: Vec<RecordingRef> = crate::session::catalogue::catalogue(data)?
        .into_iter()
        .map(|r| RecordingRef { subject: r.subject, day: r.day, condition: r.condition, path: r.path })
        .collect();
    out.sort_by(|a, b| (&a.subject, a.day, &a.path).cmp(&(&b.subject, b.day, &b.path)));
    Ok(out)
}

/// Windows and labels as tensors: `x` is `[n, window, 8]` (float), `y` is `[n]` (int64).
#[derive(Debug)]
pub struct WindowSet {
    pub x: Tensor,
    pub y: Tensor,
}

impl WindowSet {
    /// The windows flattened time-major, one row each, with their labels: what the row models
    /// (LDA, the forest) train and score on.
    pub fn rows(&self) -> Result<Rows> {
        let n = self.x.size()[0];
        let flat = self.x.reshape([n, -1]).to_kind(Kind::Double).to_device(Device::Cpu);
        let width = (flat.size()[1] as usize).max(1);
        let values: Vec<f64> = Vec::try_from(flat.reshape([-1]))?;
        let y: Vec<i64> = Vec::try_from(self.y.to_device(Device::Cpu))?;
        Ok(Rows {
            x: values.chunks(width).map(<[f64]>::to_vec).collect(),
            y: y.into_iter().map(|v| v as usize).collect(),
        })
    }

    pub fn len(&self) -> i64 {
        self.y.size()[0]
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn to(&self, device: Device) -> WindowSet {
        WindowSet { x: self.x.to_device(device), y: self.y.to_device(device) }
    }

    /// Concatenates sets (pooled pretraining).
    pub fn cat(sets: &[&WindowSet]) -> WindowSet {
        let xs: Vec<&Tensor> = sets.iter().map(|s| &s.x).collect();
        let ys: Vec<&Tensor> = sets.iter().map(|s| &s.y).collect();
        WindowSet { x: Tensor::cat(&xs, 0), y: Tensor::cat(&ys, 0) }
    }

    /// Each window averaged over blocks of `factor` samples in time (`[n, T/factor, C]`; a short
    /// tail is dropped): the CPU configurations' smaller inputs.
    pub fn pooled(&self, factor: i64) -> WindowSet {
        if factor <= 1 {
            return WindowSet { x: self.x.shallow_clone(), y: self.y.shallow_clone() };
        }
        let (n, t, c) = self.x.size3().expect("[n, T, C]");
        let kept = t / factor * factor;
        let x = self.x.narrow(1, 0, kept).reshape([n, kept / factor, factor, c]).mean_dim(2, false, Kind::Float);
        WindowSet { x, y: self.y.shallow_clone() }
    }

    /// The first `fraction` of the windows (support-size ablation).
    pub fn head(&self, fraction: f64) -> WindowSet {
        let n = ((self.len() as f64 * fraction).round() as i64).clamp(1, self.len().max(1));
        WindowSet { x: self.x.narrow(0, 0, n), y: self.y.narrow(0, 0, n) }
    }
}

#[derive(Debug)]
pub struct Task {
    pub recording: RecordingRef,
    pub support: WindowSet,
    pub query: WindowSet,
}

fn window_set(scaled: &[[f32; CHANNELS]], labels: &[u8], ranges: &[std::ops::Range<usize>]) -> WindowSet {
    let window = ranges.first().map(|r| r.len()).unwrap_or(0);
    let mut flat = Vec::with_capacity(ranges.len() * window * CHANNELS);
    let mut y = Vec::with_capacity(ranges.len());
    for r in ranges {
        for s in &scaled[r.clone()] {
            flat.extend_from_slice(s);
        }
        y.push(labels[r.end - 1] as i64);
    }
    WindowSet {
        x: Tensor::from_slice(&flat).reshape([ranges.len() as i64, window as i64, CHANNELS as i64]),
        y: Tensor::from_slice(&y).to_kind(Kind::Int64),
    }
}

/// Windows of scaled samples (`spec`), those ending at or before `split` (the support set) and
/// the rest (the query set).
pub fn window_split(
    scaled: &[[f32; CHANNELS]],
    labels: &[u8],
    spec: WindowSpec,
    split: usize,
) -> (WindowSet, WindowSet) {
    let all: Vec<_> = windows(scaled.len(), spec.window, spec.stride).collect();
    let (support, query): (Vec<_>, Vec<_>) = all.into_iter().partition(|r| r.end <= split);
    (window_set(scaled, labels, &support), window_set(scaled, labels, &query))
}

/// Where the first round ends: after the first relax → open → relax → close, i.e. at the start of
/// the fifth cue segment (the whole recording when it has fewer).
pub fn first_round_end(labels: &[u8]) -> usize {
    let mut segments = 1;
    for i in 1..labels.len() {
        if labels[i] != labels[i - 1] {
            segments += 1;
            if segments == 5 {
                return i;
            }
        }
    }
    labels.len()
}

pub fn task(recording: RecordingRef, spec: WindowSpec) -> Result<Task> {
    task_with(recording, spec, Preprocess::ClipScale)
}

/// How a recording's EMG becomes the classifiers' input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preprocess {
    /// Clip to [0, 1000] and scale to [−1, 1] (MetaEMG).
    ClipScale,
    /// ChatEMG's tokens (median filter of 9, integer levels) then the same scaling, so real and
    /// synthetic windows are preprocessed alike.
    Tokens,
}

impl Preprocess {
    pub fn apply(self, emg: &[[f32; CHANNELS]]) -> Vec<[f32; CHANNELS]> {
        match self {
            Preprocess::ClipScale => emg.iter().map(|s| s.map(clip_scale)).collect(),
            Preprocess::Tokens => {
                super::tokens::detokenize(&super::tokens::tokenize(emg)).iter().map(|s| s.map(clip_scale)).collect()
            }
        }
    }
}

fn read_scaled(recording: &RecordingRef, prep: Preprocess) -> Result<(Vec<[f32; CHANNELS]>, Vec<u8>)> {
    let rec = Recording::read(&recording.path)?;
    // The networks read the lab's 0–1000 envelope: a raw recording becomes the driver's one.
    let rec = if rec.signal == crate::signal::SignalKind::Raw { rec.envelope() } else { rec };
    let emg: Vec<[f32; CHANNELS]> = rec.samples.iter().map(|s| s.emg).collect();
    Ok((prep.apply(&emg), rec.samples.iter().map(|s| s.gt).collect()))
}

pub fn task_with(recording: RecordingRef, spec: WindowSpec, prep: Preprocess) -> Result<Task> {
    let (scaled, labels) = read_scaled(&recording, prep)?;
    let split = first_round_end(&labels);
    let all: Vec<_> = windows(scaled.len(), spec.window, spec.stride).collect();
    let (support, query): (Vec<_>, Vec<_>) = all.into_iter().partition(|r| r.end <= split);
    if support.is_empty() || query.is_empty() {
        bail!(
            "{}: too short for a support and a query set of {}-sample windows",
            recording.path.display(),
            spec.window
        );
    }
    Ok(Task { support: window_set(&scaled, &labels, &support), query: window_set(&scaled, &labels, &query), recording })
}

/// Every window of a recording (pretraining corpora).
pub fn all_windows(recording: &RecordingRef, spec: WindowSpec, prep: Preprocess) -> Result<WindowSet> {
    let (scaled, labels) = read_scaled(recording, prep)?;
    let all: Vec<_> = windows(scaled.len(), spec.window, spec.stride).collect();
    if all.is_empty() {
        bail!("{}: shorter than one {}-sample window", recording.path.display(), spec.window);
    }
    Ok(window_set(&scaled, &labels, &all))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_round_ends_at_the_fifth_cue() {
        let labels = [0, 0, 1, 1, 0, 0, 2, 2, 0, 0, 1];
        assert_eq!(first_round_end(&labels), 8);
        assert_eq!(first_round_end(&[0, 1, 0]), 3);
    }

    #[test]
    fn a_recording_becomes_support_and_query_windows() {
        let dir = tempfile::tempdir().unwrap();
        // Cues of 10 samples: relax open relax close relax open.
        let csv =
            crate::session::minimal_csv((0..60).map(|i| ([0u8, 1, 0, 2, 0, 1][i / 10], i as f64 * 0.01, [i * 10; 8])));
        let path = dir.path().join("r.csv");
        std::fs::write(&path, csv).unwrap();
        let r = RecordingRef { subject: "S1".into(), day: 1, condition: Condition::ARM_ON_TABLE_MOTOR_OFF, path };
        let t = task(r, WindowSpec { window: 5, stride: 5 }).unwrap();
        assert_eq!(t.support.x.size(), [8, 5, 8], "windows ending by sample 40");
        assert_eq!(t.query.len(), 4);
        assert_eq!(Vec::<i64>::try_from(&t.support.y).unwrap(), [0, 0, 1, 1, 0, 0, 2, 2]);
        // Scaled: sample 0 is 0 → −1, sample 4 is 40 → −0.92.
        let first: Vec<f32> = Vec::try_from(t.support.x.get(0).select(1, 0)).unwrap();
        assert!((first[0] + 1.0).abs() < 1e-6 && (first[4] + 0.92).abs() < 1e-6, "{first:?}");
    }
}
