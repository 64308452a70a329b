//! What an iteration's training and evaluation recorded: the data the operator reviews and the
//! reports are made of. Plain data, so the engine that produces it and the reports that read it
//! both import it from here.

use crate::intent::metrics::{Confusion, Metrics};
use serde::{Deserialize, Serialize};

/// What the operator sees before going on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingReview {
    pub iteration: u32,
    pub model: String,
    pub train_samples: u64,
    pub test_samples: u64,
    /// Per-timestep accuracy after the live median filter.
    pub train_accuracy: f64,
    pub test_accuracy: Option<f64>,
    /// On the held-out recordings (the training ones when there are none).
    pub confusion: Confusion,
    pub per_class: Vec<Option<f64>>,
    /// Each recording the classifier trained or was tested on, for the operator to look at
    /// one by one (and record one again).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub recordings: Vec<ReviewedRecording>,
}

/// One recording at a training review: how it went for the classifier, and what it holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReviewedRecording {
    /// Path in the session folder.
    pub file: String,
    pub condition: crate::protocol::Condition,
    pub k: u32,
    pub training: bool,
    pub seconds: f64,
    pub samples_per_label: Vec<u64>,
    /// The classifier's per-timestep accuracy on it, after the live median filter.
    pub accuracy: f64,
    /// The mean rectified EMG over the channels in [`REVIEW_BINS`] equal spans of the
    /// recording, and each span's most frequent label: its signal and its cues at a glance.
    pub envelope: Vec<f32>,
    pub labels: Vec<u8>,
}

/// Spans a reviewed recording's signal is summarised in.
pub const REVIEW_BINS: usize = 64;

/// Separability of the intents in an iteration's training data (thesis: the open-intent weight
/// variance rose for every subject).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Separability {
    /// Intent × feature weights of the linear model.
    pub weights: Option<Vec<Vec<f64>>>,
    pub open_weight_variance: Option<f64>,
    pub fisher_ratio: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IterationMetrics {
    pub iteration: u32,
    pub model: String,
    pub test_recordings: Vec<String>,
    /// Held-out recordings of a looped replay, left out: their data was played before.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub looped_left_out: Vec<String>,
    pub rate_hz: f64,
    pub metrics: Metrics,
    /// Per-timestep accuracy of each held-out recording.
    pub per_recording: Vec<(String, f64)>,
    pub separability: Separability,
}
