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
}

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
