//! Evaluation metrics for intent classifiers, on per-timestep labels (`0 relax, 1 open, 2 close`).
//!
//! Conventions: predictions come first, true labels second, and both must be equally long (a
//! mismatch is a bug and panics). An accuracy over no samples is 0; where "no samples" is an
//! ordinary outcome (a class never shown, a recording without transitions) the result is an
//! `Option` instead, never NaN.

use serde::{Deserialize, Serialize};

use crate::vocab::Intent;

/// The live pipeline sends a motor decision at 5 Hz.
pub const DECISION_HZ: f64 = 5.0;
/// Transitions are scored within ±0.5 s of each change of the cue. This window is ours, not the
/// thesis's (which reports no transition metric): 0.5 s is about the subjects' reaction delay.
pub const TRANSITION_HALF_WINDOW_S: f64 = 0.5;
/// Relax is the "no movement" class of AER.
pub const NULL_CLASS: u8 = Intent::Relax as u8;

fn check_lengths(pred: &[u8], truth: &[u8]) {
    assert_eq!(pred.len(), truth.len(), "predictions and true labels must be equally long");
}

fn fraction(hits: usize, total: usize) -> f64 {
    if total == 0 { 0.0 } else { hits as f64 / total as f64 }
}

/// Per-timestep accuracy: the fraction of samples predicted correctly.
pub fn accuracy(pred: &[u8], truth: &[u8]) -> f64 {
    check_lengths(pred, truth);
    fraction(pred.iter().zip(truth).filter(|(p, t)| p == t).count(), pred.len())
}

/// Confusion counts, `counts[truth][pred]`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Confusion {
    pub classes: usize,
    pub counts: Vec<Vec<u64>>,
}

impl Confusion {
    /// # Panics
    ///
    /// If the lengths differ or a label is not below `classes`.
    pub fn new(pred: &[u8], truth: &[u8], classes: usize) -> Confusion {
        check_lengths(pred, truth);
        let mut counts = vec![vec![0u64; classes]; classes];
        for (&p, &t) in pred.iter().zip(truth) {
            assert!((p as usize) < classes && (t as usize) < classes, "label {} is outside 0..{classes}", p.max(t));
            counts[t as usize][p as usize] += 1;
        }
        Confusion { classes, counts }
    }

    pub fn total(&self) -> u64 {
        self.counts.iter().flatten().sum()
    }

    pub fn accuracy(&self) -> f64 {
        let hits: u64 = (0..self.classes).map(|k| self.counts[k][k]).sum();
        fraction(hits as usize, self.total() as usize)
    }

    /// Recall of each class (correct over shown); `None` for a class with no true samples.
    pub fn per_class_accuracy(&self) -> Vec<Option<f64>> {
        self.counts
            .iter()
            .enumerate()
            .map(|(k, row)| {
                let shown: u64 = row.iter().sum();
                (shown > 0).then(|| row[k] as f64 / shown as f64)
            })
            .collect()
    }
}

/// Intent accuracy at the decisions: the intents the live pipeline would send at `decision_hz`
/// against the cue, at every ⌊rate/decision_hz⌋-th sample, the first at index step − 1 (the first
/// full decision period). A decision rate at or above the sample rate scores every sample.
pub fn decision_accuracy(pred: &[u8], truth: &[u8], rate_hz: f64, decision_hz: f64) -> f64 {
    check_lengths(pred, truth);
    let decisions = decision_samples(pred.len(), rate_hz, decision_hz);
    let total = decisions.len();
    fraction(decisions.filter(|&i| pred[i] == truth[i]).count(), total)
}

/// Motor-command accuracy, as the thesis scores the orthosis: the pose the decisions leave the
/// orthosis in against the pose the cues ask for, at each decision. An open or close decision
/// moves the orthosis to that pose; relax leaves it as it is, so a relax cue after open still
/// wants the hand open. Before the first open or close, both are at the starting pose.
pub fn motor_command_accuracy(pred: &[u8], truth: &[u8], rate_hz: f64, decision_hz: f64) -> f64 {
    check_lengths(pred, truth);
    let (mut pose, mut wanted) = (None, None);
    let (mut hits, mut total) = (0, 0);
    for i in decision_samples(pred.len(), rate_hz, decision_hz) {
        if pred[i] != NULL_CLASS {
            pose = Some(pred[i]);
        }
        if truth[i] != NULL_CLASS {
            wanted = Some(truth[i]);
        }
        total += 1;
        hits += usize::from(pose == wanted);
    }
    fraction(hits, total)
}

/// The samples of a stream of `len` at which the live pipeline decides (see
/// [`decision_accuracy`]).
pub fn decision_samples(len: usize, rate_hz: f64, decision_hz: f64) -> std::iter::StepBy<std::ops::Range<usize>> {
    let step = decision_step(rate_hz, decision_hz);
    (step - 1..len).step_by(step)
}

/// Samples from one decision to the next (at least 1).
pub fn decision_step(rate_hz: f64, decision_hz: f64) -> usize {
    let ratio = (rate_hz / decision_hz).floor();
    if ratio >= 1.0 { ratio as usize } else { 1 }
}

/// Accuracy over the samples within ±`half_window_s` of a change of the true label: for a
/// change at sample `i` (the first sample of the new label) and `h = round(half_window_s · rate)`,
/// samples `i − h .. i + h` (h before, h after), each counted once where windows overlap.
/// `None` when the true label never changes (or the window holds no sample).
pub fn transition_accuracy(pred: &[u8], truth: &[u8], rate_hz: f64, half_window_s: f64) -> Option<f64> {
    check_lengths(pred, truth);
    let h = (half_window_s * rate_hz).round().max(0.0) as usize;
    let n = truth.len();
    let mut near = vec![false; n];
    for i in (1..n).filter(|&i| truth[i] != truth[i - 1]) {
        near[i.saturating_sub(h)..(i + h).min(n)].fill(true);
    }
    let scored = near.iter().filter(|&&b| b).count();
    let hits = near.iter().zip(pred.iter().zip(truth)).filter(|(b, (p, t))| **b && p == t).count();
    (scored > 0).then(|| hits as f64 / scored as f64)
}

/// LibEMG's classification accuracy (`OfflineMetrics.get_CA`); labels here cannot be rejections,
/// so it equals [`accuracy`].
pub fn ca(pred: &[u8], truth: &[u8]) -> f64 {
    accuracy(pred, truth)
}

/// LibEMG's active error (`OfflineMetrics.get_AER`): drop the samples *predicted* as
/// `null_class`, then 1 − CA of the rest. `None` when every prediction is the null class (LibEMG
/// divides by zero there).
pub fn aer(pred: &[u8], truth: &[u8], null_class: u8) -> Option<f64> {
    check_lengths(pred, truth);
    let active: Vec<(u8, u8)> =
        pred.iter().zip(truth).filter(|(p, _)| **p != null_class).map(|(&p, &t)| (p, t)).collect();
    (!active.is_empty()).then(|| 1.0 - fraction(active.iter().filter(|(p, t)| p == t).count(), active.len()))
}

fn changes(x: &[u8]) -> usize {
    x.windows(2).filter(|w| w[0] != w[1]).count()
}

/// LibEMG's instability (`OfflineMetrics.get_INS`): prediction changes beyond the true label's
/// changes, over the number of predictions, floored at 0.
pub fn ins(pred: &[u8], truth: &[u8]) -> f64 {
    check_lengths(pred, truth);
    let excess = changes(pred) as f64 - changes(truth) as f64;
    if pred.is_empty() || excess <= 0.0 { 0.0 } else { excess / pred.len() as f64 }
}

/// Class separability `tr(S_B) / tr(S_W)`: between-class scatter (class means about the grand
/// mean, weighted by class counts) over within-class scatter (samples about their class mean).
/// Infinite when classes are separate points; 0 when there is nothing to separate.
///
/// # Panics
///
/// If `x` and `y` differ in length, rows differ in length, or a label is not below `classes`.
pub fn fisher_ratio(x: &[Vec<f64>], y: &[u8], classes: usize) -> f64 {
    assert_eq!(x.len(), y.len(), "one label per sample");
    let Some(first) = x.first() else { return 0.0 };
    let dims = first.len();
    let mut sums = vec![0.0; classes * dims];
    let mut counts = vec![0usize; classes];
    for (row, &label) in x.iter().zip(y) {
        let k = label as usize;
        assert!(k < classes, "label {k} is outside 0..{classes}");
        assert_eq!(row.len(), dims, "every sample must have {dims} features");
        counts[k] += 1;
        sums[k * dims..(k + 1) * dims].iter_mut().zip(row).for_each(|(s, v)| *s += v);
    }
    let n = x.len() as f64;
    let grand: Vec<f64> = (0..dims).map(|d| (0..classes).map(|k| sums[k * dims + d]).sum::<f64>() / n).collect();
    let means: Vec<f64> = (0..classes * dims)
        .map(|i| if counts[i / dims] > 0 { sums[i] / counts[i / dims] as f64 } else { 0.0 })
        .collect();
    let between: f64 = (0..classes)
        .map(|k| counts[k] as f64 * (0..dims).map(|d| (means[k * dims + d] - grand[d]).powi(2)).sum::<f64>())
        .sum();
    let within: f64 = x
        .iter()
        .zip(y)
        .map(|(row, &label)| {
            let mean = &means[label as usize * dims..(label as usize + 1) * dims];
            row.iter().zip(mean).map(|(v, m)| (v - m).powi(2)).sum::<f64>()
        })
        .sum();
    if within > 0.0 {
        between / within
    } else if between > 0.0 {
        f64::INFINITY
    } else {
        0.0
    }
}

/// Population variance of classifier weights (the thesis tracks it for the open intent's LDA
/// weights); 0 for no weights.
pub fn weight_variance(weights: &[f64]) -> f64 {
    if weights.is_empty() {
        return 0.0;
    }
    let n = weights.len() as f64;
    let mean = weights.iter().sum::<f64>() / n;
    weights.iter().map(|w| (w - mean).powi(2)).sum::<f64>() / n
}

/// The metrics a recording's predictions are reported with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    pub samples: usize,
    /// Per-timestep accuracy.
    pub accuracy: f64,
    /// The thesis's motor-command accuracy: the orthosis pose the decisions at [`DECISION_HZ`]
    /// leave, against the cues' ([`motor_command_accuracy`]). (Reports written before 2026-12-21
    /// hold the decisions' intent accuracy under this name.)
    pub motor_command_accuracy: f64,
    /// Intent accuracy of the decisions at [`DECISION_HZ`] ([`decision_accuracy`]).
    #[serde(default)]
    pub decision_accuracy: f64,
    /// Accuracy within [`TRANSITION_HALF_WINDOW_S`] of each cue change (the samples near a
    /// change; see `events` for what the orthosis does there).
    pub transition_accuracy: Option<f64>,
    /// The event metrics of `evaluate` ([`super::events`], the stroke setting: 4 s buffer, relax
    /// allowed): raw accuracy and the share of changes of intent met correctly. Absent in reports
    /// written before 2026-12-25.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub events: Option<super::events::EventScores>,
    pub confusion: Confusion,
    pub ca: f64,
    /// Active error with relax as the null class.
    pub aer: Option<f64>,
    pub ins: f64,
}

impl Metrics {
    /// Every metric for predictions at `rate_hz`. The confusion matrix covers the three intents,
    /// widened to fit any larger label.
    ///
    /// # Panics
    ///
    /// If the lengths differ.
    pub fn compute(pred: &[u8], truth: &[u8], rate_hz: f64) -> Metrics {
        check_lengths(pred, truth);
        let largest = pred.iter().chain(truth).max().map_or(0, |&l| l as usize + 1);
        Metrics {
            samples: pred.len(),
            accuracy: accuracy(pred, truth),
            motor_command_accuracy: motor_command_accuracy(pred, truth, rate_hz, DECISION_HZ),
            decision_accuracy: decision_accuracy(pred, truth, rate_hz, DECISION_HZ),
            transition_accuracy: transition_accuracy(pred, truth, rate_hz, TRANSITION_HALF_WINDOW_S),
            events: Some(super::events::pool([&super::events::file_events(
                pred,
                truth,
                rate_hz,
                super::events::TransitionRules::STROKE,
            )])),
            confusion: Confusion::new(pred, truth, largest.max(Intent::ALL.len())),
            ca: ca(pred, truth),
            aer: aer(pred, truth, NULL_CLASS),
            ins: ins(pred, truth),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    /// The independent Python reference (`scripts/make_motor_command_fixture.py`, written from
    /// the definitions) agrees on every case: cued streams at the lab's rates with late, noisy and
    /// random predictions, every sample a decision, a rate below the decisions', and the empty
    /// stream.
    #[test]
    fn decision_and_motor_command_accuracy_match_the_python_reference() {
        let fixture: serde_json::Value =
            serde_json::from_str(include_str!("../../tests/fixtures/motor_command.json")).unwrap();
        let cases = fixture["cases"].as_array().unwrap();
        assert!(cases.len() >= 15);
        let digits = |v: &serde_json::Value| -> Vec<u8> { v.as_str().unwrap().bytes().map(|b| b - b'0').collect() };
        for case in cases {
            let (pred, truth) = (digits(&case["pred"]), digits(&case["truth"]));
            let (rate, hz) = (case["rate"].as_f64().unwrap(), case["decision_hz"].as_f64().unwrap());
            let name = case["name"].as_str().unwrap();
            let want = case["decision_accuracy"].as_f64().unwrap();
            assert!(close(decision_accuracy(&pred, &truth, rate, hz), want), "{name}: decision accuracy");
            let want = case["motor_command_accuracy"].as_f64().unwrap();
            assert!(close(motor_command_accuracy(&pred, &truth, rate, hz), want), "{name}: motor-command accuracy");
        }
    }

    #[test]
    fn accuracy_counts_matching_timesteps() {
        assert!(close(accuracy(&[0, 1, 2, 2], &[0, 1, 1, 2]), 0.75));
        assert_eq!(accuracy(&[], &[]), 0.0);
    }

    #[test]
    #[should_panic(expected = "equally long")]
    fn mismatched_lengths_are_a_bug() {
        accuracy(&[0, 1], &[0]);
    }

    #[test]
    fn confusion_rows_are_truth_and_columns_predictions() {
        let pred = [0, 0, 1, 2, 1, 1];
        let truth = [0, 1, 1, 1, 1, 0];
        let c = Confusion::new(&pred, &truth, 3);
        assert_eq!(c.counts, vec![vec![1, 1, 0], vec![1, 2, 1], vec![0, 0, 0]]);
        assert_eq!(c.total(), 6);
        assert!(close(c.accuracy(), 0.5));
        assert_eq!(c.per_class_accuracy(), vec![Some(0.5), Some(0.5), None], "close was never shown");
        let json = serde_json::to_string(&c).unwrap();
        assert_eq!(serde_json::from_str::<Confusion>(&json).unwrap(), c);
    }

    #[test]
    fn decisions_are_every_step_th_sample() {
        // 50 Hz at 5 Hz: step 10, decisions at indices 9, 19, 29 (not 39: only 35 samples).
        let truth = vec![1u8; 35];
        let mut pred = vec![0u8; 35];
        pred[9] = 1;
        pred[29] = 1;
        assert!(close(decision_accuracy(&pred, &truth, 50.0, 5.0), 2.0 / 3.0));
        // Step ⌊12/5⌋ = 2: indices 1, 3.
        assert!(close(decision_accuracy(&[0, 1, 0, 0, 1], &[1, 1, 1, 0, 0], 12.0, 5.0), 1.0));
        assert!(close(decision_accuracy(&[0, 1], &[0, 0], 5.0, 10.0), 0.5), "every sample");
        assert_eq!(decision_accuracy(&[1; 5], &[1; 5], 50.0, 5.0), 0.0, "no decision yet");
        assert_eq!(motor_command_accuracy(&[1; 5], &[1; 5], 50.0, 5.0), 0.0, "no decision yet");
    }

    #[test]
    fn motor_command_accuracy_scores_the_pose_relax_leaves_alone() {
        // Cues relax, open, open, relax, relax, close, close, relax; one decision per sample.
        let truth = [0, 1, 1, 0, 0, 2, 2, 0];
        // Relax decided during the open cue leaves the hand open: no motor error. Close decided
        // one step late is one.
        let pred = [0, 1, 0, 0, 0, 0, 2, 0];
        assert!(close(decision_accuracy(&pred, &truth, 5.0, 5.0), 6.0 / 8.0));
        assert!(close(motor_command_accuracy(&pred, &truth, 5.0, 5.0), 7.0 / 8.0));
        // An opposing decision at a relax cue moves the hand: wrong until open comes back.
        let truth = [1, 0, 0, 0, 1];
        let pred = [1, 2, 0, 0, 1];
        assert!(close(motor_command_accuracy(&pred, &truth, 5.0, 5.0), 2.0 / 5.0));
        assert!(close(decision_accuracy(&pred, &truth, 5.0, 5.0), 4.0 / 5.0));
        // Moving before any cue asks for a pose is wrong; relaxing then is right.
        assert!(close(motor_command_accuracy(&[1, 0], &[0, 0], 5.0, 5.0), 0.0));
        assert!(close(motor_command_accuracy(&[0, 0], &[0, 0], 5.0, 5.0), 1.0));
    }

    /// A session's report carries `evaluate`'s event metrics beside the older ones.
    #[test]
    fn the_reported_metrics_carry_the_event_metrics() {
        // 10 Hz: relax 5 s, open 5 s, relax 5 s; the prediction follows 0.5 s late.
        let truth: Vec<u8> = (0..150).map(|i| if (50..100).contains(&i) { 1 } else { 0 }).collect();
        let pred: Vec<u8> = (0..150).map(|i| if (55..105).contains(&i) { 1 } else { 0 }).collect();
        let m = Metrics::compute(&pred, &truth, 10.0);
        let ev = m.events.expect("events");
        assert_eq!((ev.transitions, ev.correct_transitions), (2, 2));
        assert!((ev.transition_latency_ms.unwrap() - 500.0).abs() < 1e-9, "{ev:?}");
        // Reports written before the field read back without it.
        let mut old = serde_json::to_value(&m).unwrap();
        old.as_object_mut().unwrap().remove("events");
        assert_eq!(serde_json::from_value::<Metrics>(old).unwrap().events, None);
    }

    #[test]
    fn transition_accuracy_scores_samples_near_cue_changes() {
        // 4 Hz, ±0.5 s → h = 2. Changes at 5 and 10: windows 3..7 and 8..12 (clipped to 12).
        let truth = [0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 2, 2];
        let pred = [0, 0, 0, 1, 0, 0, 1, 1, 1, 0, 0, 2];
        // Scored indices 3,4,5,6, 8,9,10,11 → correct: 4, 6, 8, 11.
        assert_eq!(transition_accuracy(&pred, &truth, 4.0, 0.5), Some(0.5));
        assert_eq!(transition_accuracy(&pred, &[1; 12], 4.0, 0.5), None, "no transitions");
        assert_eq!(transition_accuracy(&pred, &truth, 4.0, 0.0), None, "empty window");
        // Overlapping windows count a sample once: changes at 2 and 3, h = 2 → 0..5.
        assert_eq!(transition_accuracy(&[0, 0, 0, 0, 2, 2], &[0, 0, 1, 2, 2, 2], 4.0, 0.5), Some(0.6));
    }

    /// LibEMG's own example (`demos/offline_metrics.py`), with its labels as printed there.
    const LIBEMG_TRUE: [u8; 24] = [0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 1, 2, 2, 2, 2, 2, 2, 3, 3, 3, 3, 3, 3];
    const LIBEMG_PRED: [u8; 24] = [1, 0, 0, 0, 0, 2, 1, 1, 1, 1, 1, 1, 1, 2, 3, 3, 3, 3, 1, 1, 2, 3, 3, 3];

    #[test]
    fn libemg_offline_metrics_on_its_demo() {
        // 14 of 24 correct.
        assert!(close(ca(&LIBEMG_PRED, &LIBEMG_TRUE), 14.0 / 24.0));
        // Null 2: predictions 2 at indices 5, 13, 20 dropped; of 21 left, 13 correct.
        assert!(close(aer(&LIBEMG_PRED, &LIBEMG_TRUE, 2).unwrap(), 1.0 - 13.0 / 21.0));
        // Prediction changes 8, true changes 3 → 5/24.
        assert!(close(ins(&LIBEMG_PRED, &LIBEMG_TRUE), 5.0 / 24.0));
    }

    #[test]
    fn aer_and_ins_edge_cases() {
        assert_eq!(aer(&[0, 0], &[1, 2], 0), None, "every prediction is the null class");
        assert_eq!(aer(&[0, 1, 2], &[0, 1, 1], 0), Some(0.5));
        assert_eq!(ins(&[0, 0, 1, 1], &[0, 1, 1, 2]), 0.0, "fewer prediction changes than cue changes");
        assert_eq!(ins(&[], &[]), 0.0);
    }

    #[test]
    fn fisher_ratio_is_between_over_within_scatter() {
        // Class 0 at 0 and 2 (mean 1), class 1 at 5, 6, 7 (mean 6), 1-D; grand mean 4.
        let x = [0.0, 2.0, 5.0, 6.0, 7.0].map(|v| vec![v]).to_vec();
        let y = [0, 0, 1, 1, 1];
        // S_B = 2·(1−4)² + 3·(6−4)² = 30; S_W = 1+1 + 1+0+1 = 4.
        assert!(close(fisher_ratio(&x, &y, 2), 7.5));
        // 2-D, traces add over dimensions; an absent class 2 is ignored.
        let x = vec![vec![0.0, 0.0], vec![0.0, 2.0], vec![4.0, 0.0], vec![4.0, 2.0]];
        // Means (0,1), (4,1), grand (2,1): S_B = 2·4 + 2·4 = 16; S_W = 4·1 = 4.
        assert!(close(fisher_ratio(&x, &[0, 0, 1, 1], 3), 4.0));
        assert_eq!(fisher_ratio(&[vec![1.0], vec![3.0]], &[0, 1], 2), f64::INFINITY);
        assert_eq!(fisher_ratio(&[vec![1.0], vec![1.0]], &[0, 1], 2), 0.0);
    }

    #[test]
    fn weight_variance_is_the_population_variance() {
        // Mean 5, squared deviations 9,1,1,1,0,0,4,16 → 32/8.
        assert!(close(weight_variance(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]), 4.0));
        assert_eq!(weight_variance(&[]), 0.0);
    }

    #[test]
    fn metrics_bundle_every_measure_at_the_live_settings() {
        // 10 Hz: decisions every 2nd sample from index 1; transitions ±5 samples.
        let truth = [0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1];
        let pred = [0, 0, 0, 1, 0, 1, 1, 1, 0, 1, 1, 1, 1, 1, 1, 1, 1, 1, 2, 1];
        let m = Metrics::compute(&pred, &truth, 10.0);
        assert_eq!(m.samples, 20);
        assert!(close(m.accuracy, 17.0 / 20.0));
        // Decision indices 1,3,…,19: wrong at 3 only (open before the cue, so the pose too).
        assert!(close(m.decision_accuracy, 0.9));
        assert!(close(m.motor_command_accuracy, 0.9));
        // Change at 5, window 0..10: wrong at 3 and 8.
        assert_eq!(m.transition_accuracy, Some(0.8));
        assert_eq!(m.confusion.counts, vec![vec![4, 1, 0], vec![1, 13, 1], vec![0, 0, 0]]);
        assert!(close(m.ca, m.accuracy));
        // Predicted active: 15 samples, 13 correct.
        assert!(close(m.aer.unwrap(), 2.0 / 15.0));
        // Prediction changes 7, true changes 1.
        assert!(close(m.ins, 6.0 / 20.0));
        let json = serde_json::to_value(&m).unwrap();
        assert_eq!(json["transition_accuracy"], 0.8);
    }
}
