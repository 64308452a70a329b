//! The live pipeline: sample → input row → model → median filter of 20 on the probabilities →
//! a decision at 5 Hz. What happens to a decision (the safety layer, the orthosis, the bars) is the
//! engine's business; this stays a pure function of the samples fed in.

use super::input::{InputBuilder, Rows};
use super::model::{CLASSES, IntentModel, argmax};
use crate::clock::{NANOS_PER_SEC, Nanos, as_secs};
use crate::signal::filter::MedianFilter;
use crate::vocab::{CHANNELS, Intent, Ipsilateral};
use std::collections::VecDeque;
use std::time::Instant;

/// The thesis's online median filter on the predicted probabilities.
pub const MEDIAN_WINDOW: usize = 20;

/// Decisions kept for the screen's history strip.
const HISTORY: usize = 60;

/// Latencies kept for the percentiles.
const LATENCIES: usize = 2000;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    pub t: Nanos,
    pub intent: Intent,
    /// Filtered probabilities of relax, open, close at the decision.
    pub probs: [f64; CLASSES],
    /// Wall time from the deciding sample entering the pipeline to the decision.
    pub latency_us: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiveStep {
    /// Filtered probabilities after this sample.
    pub probs: [f64; CLASSES],
    pub decision: Option<Decision>,
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LatencySummary {
    pub count: usize,
    pub p50_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
}

impl LatencySummary {
    /// The percentiles of `us` (empty: all zero).
    pub fn of(mut us: Vec<f64>) -> LatencySummary {
        if us.is_empty() {
            return LatencySummary::default();
        }
        us.sort_by(f64::total_cmp);
        let q = |f: f64| us[((us.len() - 1) as f64 * f).round() as usize];
        LatencySummary { count: us.len(), p50_us: q(0.5), p99_us: q(0.99), max_us: us[us.len() - 1] }
    }
}

pub struct LivePipeline {
    model: Box<dyn IntentModel>,
    input: InputBuilder,
    median: Vec<MedianFilter>,
    period: Nanos,
    next_decision: Option<Nanos>,
    latest: [f64; CLASSES],
    history: VecDeque<Decision>,
    latencies: VecDeque<f64>,
    decisions: u64,
}

impl LivePipeline {
    pub fn new(model: Box<dyn IntentModel>, decision_hz: f64) -> Self {
        let input = InputBuilder::new(model.input());
        LivePipeline {
            model,
            input,
            median: (0..CLASSES).map(|_| MedianFilter::new(MEDIAN_WINDOW)).collect(),
            period: (NANOS_PER_SEC as f64 / decision_hz) as Nanos,
            next_decision: None,
            latest: [1.0 / CLASSES as f64; CLASSES],
            history: VecDeque::new(),
            latencies: VecDeque::new(),
            decisions: 0,
        }
    }

    pub fn model(&self) -> &dyn IntentModel {
        self.model.as_ref()
    }

    pub fn into_model(self) -> Box<dyn IntentModel> {
        self.model
    }

    /// Feeds one sample; a decision comes out every 1/decision_hz.
    pub fn push(
        &mut self,
        t: Nanos,
        emg: &[f32; CHANNELS],
        ipsilateral: Option<&Ipsilateral>,
    ) -> Result<LiveStep, super::input::InputError> {
        let started = Instant::now();
        let row = self.input.row(as_secs(t), emg, ipsilateral)?;
        let raw = self.model.observe(&row);
        for (k, p) in raw.iter().enumerate().take(CLASSES) {
            self.latest[k] = self.median[k].push(*p);
        }
        let due = *self.next_decision.get_or_insert(t + self.period);
        let decision = (t >= due).then(|| {
            self.next_decision = Some(due + self.period * ((t - due) / self.period + 1));
            let d = Decision {
                t,
                intent: Intent::from_label(argmax(&self.latest) as u8).unwrap_or(Intent::Relax),
                probs: self.latest,
                latency_us: started.elapsed().as_secs_f64() * 1e6,
            };
            self.record(d);
            d
        });
        Ok(LiveStep { probs: self.latest, decision })
    }

    fn record(&mut self, d: Decision) {
        self.decisions += 1;
        if self.history.len() == HISTORY {
            self.history.pop_front();
        }
        self.history.push_back(d);
        if self.latencies.len() == LATENCIES {
            self.latencies.pop_front();
        }
        self.latencies.push_back(d.latency_us);
    }

    pub fn probs(&self) -> [f64; CLASSES] {
        self.latest
    }

    /// Recent decisions, oldest first.
    pub fn history(&self) -> impl Iterator<Item = &Decision> {
        self.history.iter()
    }

    pub fn decisions(&self) -> u64 {
        self.decisions
    }

    pub fn latency(&self) -> LatencySummary {
        LatencySummary::of(self.latencies.iter().copied().collect())
    }

    /// Clears the filters and the decision clock (between recordings or stages).
    pub fn reset(&mut self) {
        self.input = InputBuilder::new(self.model.input());
        self.median = (0..CLASSES).map(|_| MedianFilter::new(MEDIAN_WINDOW)).collect();
        self.next_decision = None;
        self.latest = [1.0 / CLASSES as f64; CLASSES];
    }
}

/// Offline: runs prepared rows through the model and the median filter as the live pipeline
/// would, returning the filtered prediction of every row (for evaluation on held-out recordings).
pub fn filtered_predictions(model: &mut dyn IntentModel, rows: &Rows) -> Vec<u8> {
    filtered_probabilities(model, rows).iter().map(|p| argmax(p) as u8).collect()
}

/// From one pass (an adapting model sees each row once): the model's own prediction of every
/// row, unfiltered (the thesis's per-time-point scoring), and the median-filtered one the live
/// pipeline decides from.
pub fn raw_and_filtered_predictions(model: &mut dyn IntentModel, rows: &Rows) -> (Vec<u8>, Vec<u8>) {
    through_filter(model, rows, |raw, filtered| (argmax(&raw) as u8, argmax(&filtered) as u8)).into_iter().unzip()
}

/// The median-filtered probabilities of every row, as the live pipeline's decisions read them.
pub fn filtered_probabilities(model: &mut dyn IntentModel, rows: &Rows) -> Vec<Vec<f64>> {
    through_filter(model, rows, |_, filtered| filtered)
}

/// Every row through the model and the median filter, as the live pipeline runs them: `each`
/// gets the model's probabilities and the filtered ones.
fn through_filter<T>(
    model: &mut dyn IntentModel,
    rows: &Rows,
    mut each: impl FnMut(Vec<f64>, Vec<f64>) -> T,
) -> Vec<T> {
    // One filter per class the model gives a probability for (a data set may have more than 3).
    let mut median: Vec<MedianFilter> = Vec::new();
    rows.x
        .iter()
        .map(|x| {
            let raw = model.observe(x);
            if median.len() < raw.len() {
                median.resize_with(raw.len(), || MedianFilter::new(MEDIAN_WINDOW));
            }
            let filtered = raw.iter().zip(median.iter_mut()).map(|(p, m)| m.push(*p)).collect();
            each(raw, filtered)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::intent::model::BuildModel as _;
    use crate::model_spec::ModelConfig;

    /// A model trained so channel 0 high = open, channel 1 high = close.
    fn model() -> Box<dyn IntentModel> {
        let mut rows = Rows::default();
        for i in 0..300 {
            let k = i % 3;
            let jitter = |j: usize| (i as f64 * 0.37 + j as f64 * 1.3).sin() * 0.2;
            let mut x: Vec<f64> = (0..CHANNELS).map(|j| -0.8 + jitter(j)).collect();
            if k == 1 {
                x[0] = 0.6 + jitter(0);
            }
            if k == 2 {
                x[1] = 0.6 + jitter(1);
            }
            rows.x.push(x);
            rows.y.push(k);
        }
        ModelConfig::default().fit(&rows).unwrap()
    }

    fn sample(intent: Intent) -> [f32; CHANNELS] {
        let mut emg = [100.0; CHANNELS];
        match intent {
            Intent::Open => emg[0] = 800.0,
            Intent::Close => emg[1] = 800.0,
            Intent::Relax => {}
        }
        emg
    }

    #[test]
    fn decides_at_five_hertz() {
        let mut p = LivePipeline::new(model(), 5.0);
        let period = NANOS_PER_SEC / 100;
        let decisions: Vec<Decision> =
            (0..300).filter_map(|i| p.push(i * period, &sample(Intent::Open), None).unwrap().decision).collect();
        assert_eq!(decisions.len(), 14, "3 s at 100 Hz, the first decision 0.2 s in");
        assert!(decisions.windows(2).all(|w| w[1].t - w[0].t == NANOS_PER_SEC / 5));
        assert!(decisions.iter().all(|d| d.intent == Intent::Open));
        assert_eq!(p.latency().count, 14);
        assert!(p.latency().p99_us >= p.latency().p50_us);
    }

    #[test]
    fn the_median_filter_ignores_a_short_burst() {
        let mut p = LivePipeline::new(model(), 5.0);
        let period = NANOS_PER_SEC / 100;
        let mut out = Vec::new();
        for i in 0..200u64 {
            // 5 samples of "close" inside relax: shorter than half the window of 20.
            let intent = if (100..105).contains(&i) { Intent::Close } else { Intent::Relax };
            out.push(p.push(i * period, &sample(intent), None).unwrap());
        }
        assert!(out.iter().filter_map(|s| s.decision).all(|d| d.intent == Intent::Relax));
        assert!(out.iter().all(|s| s.probs[2] < 0.5));
    }

    #[test]
    fn a_held_intent_shows_after_half_the_window() {
        let mut p = LivePipeline::new(model(), 5.0);
        let period = NANOS_PER_SEC / 100;
        let steps: Vec<LiveStep> = (0..60u64)
            .map(|i| p.push(i * period, &sample(if i >= 20 { Intent::Open } else { Intent::Relax }), None).unwrap())
            .collect();
        assert!(steps[28].probs[1] < 0.5, "fewer than half the window is open");
        assert!(steps[31].probs[1] > 0.5, "more than half is");
    }

    #[test]
    fn offline_predictions_match_the_live_pipeline() {
        let m = model();
        let intents: Vec<Intent> = (0..400).map(|i| Intent::ALL[(i / 50) % 3]).collect();
        let mut live = LivePipeline::new(m, 5.0);
        let live_pred: Vec<u8> = intents
            .iter()
            .enumerate()
            .map(|(i, it)| {
                let s = live.push(i as u64 * 10_000_000, &sample(*it), None).unwrap();
                argmax(&s.probs) as u8
            })
            .collect();
        let mut rows = Rows::default();
        let mut b = InputBuilder::new(crate::model_spec::InputSpec::Emg);
        for (i, it) in intents.iter().enumerate() {
            rows.x.push(b.row(i as f64 * 0.01, &sample(*it), None).unwrap());
            rows.y.push(it.label() as usize);
        }
        let mut m2 = model();
        assert_eq!(filtered_predictions(m2.as_mut(), &rows), live_pred);
    }

    #[test]
    fn a_window_model_drives_the_live_pipeline() {
        use crate::model_spec::InputSpec;
        // Trained on window rows of a cued stream, as the train stage would from a recording.
        let input = InputSpec::Window { samples: 20, pool: 5 };
        let mut b = InputBuilder::new(input);
        let mut rows = Rows::default();
        for i in 0..900usize {
            let intent = Intent::ALL[(i / 60) % 3];
            let mut emg = sample(intent);
            emg[2] = 100.0 + ((i * 37) % 200) as f32;
            rows.x.push(b.row(i as f64 * 0.01, &emg, None).unwrap());
            rows.y.push(intent.label() as usize);
        }
        let forest = crate::model_spec::ModelConfig::Forest { trees: 10, seed: 1, input }.fit(&rows).unwrap();
        let mut p = LivePipeline::new(forest, 5.0);
        let period = NANOS_PER_SEC / 100;
        let steps: Vec<LiveStep> = (0..300u64)
            .map(|i| p.push(i * period, &sample(if i >= 150 { Intent::Open } else { Intent::Relax }), None).unwrap())
            .collect();
        let decided = |range: std::ops::Range<usize>| -> Vec<Intent> {
            steps[range].iter().filter_map(|s| s.decision).map(|d| d.intent).collect()
        };
        assert!(decided(0..150).iter().all(|d| *d == Intent::Relax), "{:?}", decided(0..150));
        let late = decided(220..300);
        assert!(!late.is_empty() && late.iter().all(|d| *d == Intent::Open), "{late:?}");
    }
}
