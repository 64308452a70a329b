//! Event metrics: what the orthosis does at the changes of intent, not only how many samples
//! are right. The definitions are ReactEMG's (Wang et al., 2025) in the form its
//! healthy-to-stroke follow-up scores: per-timestep predictions, raw accuracy, and the
//! transition accuracy with a buffer around each change of the true label.
//!
//! - Per-timestep predictions: each decision holds until the next ([`hold_decisions`]).
//! - Raw accuracy: the share of samples whose prediction equals `gt`, per file.
//! - A transition sits at each change of `gt` from A to B. Its buffer runs from B/2 samples
//!   before to B/2 after the change, clipped so that buffers never overlap and never pass the
//!   next change; its hold period runs from the buffer's end to the next buffer's start (or the
//!   file's end).
//! - A transition is correct when its buffer's predictions are only A and B (and relax, where
//!   relax is allowed), hold at least one A directly followed by B, and its hold period is only B
//!   (or only B and relax with at least one B, where relax is allowed). An empty hold period
//!   passes. "Directly" is literal, as in the lab's own scoring code: A, relax, B is no step.
//! - Latency: from the change to the nearest such A→B step (its first B), in milliseconds.
//!
//! `scripts/event_metrics.py` is an independent reference of the same definitions; the tests
//! compare against the fixture it writes.

use serde::Serialize;

/// The label of relax (see [`crate::vocab::Intent`]).
const RELAX: u8 = 0;

/// How transitions are judged.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TransitionRules {
    /// The buffer's whole length, in seconds (half before the change, half after).
    pub buffer_s: f64,
    /// Whether relax may appear in the buffer and the hold period (the stroke setting).
    pub relax_allowed: bool,
}

impl TransitionRules {
    /// The stroke setting and the default: a 4 s buffer, relax allowed.
    pub const STROKE: TransitionRules = TransitionRules { buffer_s: 4.0, relax_allowed: true };
    /// `--strict-transitions`: a 1 s buffer, relax not allowed.
    pub const STRICT: TransitionRules = TransitionRules { buffer_s: 1.0, relax_allowed: false };
}

impl Default for TransitionRules {
    fn default() -> Self {
        TransitionRules::STROKE
    }
}

/// One change of the true label and how the predictions met it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Transition {
    /// The first sample of the new label.
    pub at: usize,
    pub from: u8,
    pub to: u8,
    pub correct: bool,
    /// Samples from the change to the nearest A→B step (correct transitions only).
    pub latency_samples: Option<usize>,
}

/// The event metrics of one test file.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FileEvents {
    pub samples: usize,
    pub rate_hz: f64,
    pub raw_accuracy: f64,
    pub transitions: Vec<Transition>,
}

/// Event metrics over several files: raw accuracy averaged over files, transitions pooled.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize, Default)]
pub struct EventScores {
    pub raw_accuracy: f64,
    /// Correct transitions over all transitions; `None` when the files hold none.
    pub transition_accuracy: Option<f64>,
    /// The median latency over correct transitions.
    pub transition_latency_ms: Option<f64>,
    pub transitions: usize,
    pub correct_transitions: usize,
}

/// Per-timestep predictions of a file of `len` samples from decisions `(sample, label)` in
/// order: each holds from its sample until the next. Samples before the first decision are
/// relax (nothing has told the orthosis to move yet).
pub fn hold_decisions(len: usize, decisions: &[(usize, u8)]) -> Vec<u8> {
    let mut out = vec![RELAX; len];
    for (n, &(at, label)) in decisions.iter().enumerate() {
        let until = decisions.get(n + 1).map_or(len, |d| d.0).min(len);
        if at < until {
            out[at..until].fill(label);
        }
    }
    out
}

/// The event metrics of one file's per-timestep predictions against its labels.
///
/// # Panics
/// When `pred` and `truth` differ in length (a programming error).
pub fn file_events(pred: &[u8], truth: &[u8], rate_hz: f64, rules: TransitionRules) -> FileEvents {
    assert_eq!(pred.len(), truth.len(), "one prediction per sample");
    let n = truth.len();
    let right = pred.iter().zip(truth).filter(|(p, t)| p == t).count();
    FileEvents {
        samples: n,
        rate_hz,
        raw_accuracy: if n == 0 { 0.0 } else { right as f64 / n as f64 },
        transitions: transitions(pred, truth, rate_hz, rules),
    }
}

/// Every change of `truth`, judged.
pub fn transitions(pred: &[u8], truth: &[u8], rate_hz: f64, rules: TransitionRules) -> Vec<Transition> {
    let n = truth.len();
    let changes = changes(truth);
    let buffers = buffers(&changes, n, rate_hz, rules);
    changes
        .iter()
        .enumerate()
        .map(|(k, &c)| {
            let (from, to) = (truth[c - 1], truth[c]);
            let (start, end) = buffers[k];
            let hold_end = buffers.get(k + 1).map_or(n, |b| b.0);
            let relax_ok = rules.relax_allowed;
            let buffer = &pred[start..end];
            let allowed = |p: u8| p == from || p == to || (relax_ok && p == RELAX);
            // Each B directly after an A: the step's position is its B.
            let nearest = (1..buffer.len())
                .filter(|&i| buffer[i - 1] == from && buffer[i] == to)
                .map(|i| (start + i).abs_diff(c))
                .min();
            let hold = &pred[end..hold_end];
            let hold_ok = if relax_ok {
                hold.is_empty() || (hold.iter().all(|&p| p == to || p == RELAX) && hold.contains(&to))
            } else {
                hold.iter().all(|&p| p == to)
            };
            let correct = buffer.iter().all(|&p| allowed(p)) && nearest.is_some() && hold_ok;
            Transition { at: c, from, to, correct, latency_samples: if correct { nearest } else { None } }
        })
        .collect()
}

/// The first sample of each new label.
pub fn changes(truth: &[u8]) -> Vec<usize> {
    (1..truth.len()).filter(|&i| truth[i] != truth[i - 1]).collect()
}

/// Each change's buffer `[start, end)`: B/2 samples either side, in order, never overlapping
/// (a buffer starts where the one before ended), never past the next change.
pub fn buffers(changes: &[usize], len: usize, rate_hz: f64, rules: TransitionRules) -> Vec<(usize, usize)> {
    let half = ((rules.buffer_s * rate_hz) / 2.0).round().max(0.0) as usize;
    let mut out = Vec::with_capacity(changes.len());
    let mut previous_end = 0;
    for (k, &c) in changes.iter().enumerate() {
        let next = changes.get(k + 1).copied().unwrap_or(len);
        let start = c.saturating_sub(half).max(previous_end);
        let end = (c + half.max(1)).min(next).max(start);
        out.push((start, end));
        previous_end = end;
    }
    out
}

/// Raw accuracy averaged over files, transitions pooled over them.
pub fn pool<'a>(files: impl IntoIterator<Item = &'a FileEvents>) -> EventScores {
    let files: Vec<&FileEvents> = files.into_iter().filter(|f| f.samples > 0).collect();
    if files.is_empty() {
        return EventScores::default();
    }
    let raw_accuracy = files.iter().map(|f| f.raw_accuracy).sum::<f64>() / files.len() as f64;
    let all: Vec<(&Transition, f64)> =
        files.iter().flat_map(|f| f.transitions.iter().map(|t| (t, f.rate_hz))).collect();
    let correct: Vec<f64> =
        all.iter().filter_map(|(t, rate)| t.latency_samples.map(|s| s as f64 * 1000.0 / rate)).collect();
    EventScores {
        raw_accuracy,
        transition_accuracy: (!all.is_empty()).then(|| correct.len() as f64 / all.len() as f64),
        transition_latency_ms: median(correct.clone()),
        transitions: all.len(),
        correct_transitions: correct.len(),
    }
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    Some(if v.len() % 2 == 1 { v[m] } else { (v[m - 1] + v[m]) / 2.0 })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn labels(s: &str) -> Vec<u8> {
        s.bytes().map(|b| b - b'0').collect()
    }

    /// At 10 Hz, STRICT's 1 s buffer is 5 samples either side of a change.
    const HZ: f64 = 10.0;

    #[test]
    fn a_clean_switch_is_correct_with_its_latency() {
        let truth = labels("00000000001111111111");
        let pred = labels("00000000000011111111");
        let t = transitions(&pred, &truth, HZ, TransitionRules::STRICT);
        assert_eq!(t.len(), 1);
        assert!(t[0].correct);
        assert_eq!(t[0].latency_samples, Some(2));
    }

    #[test]
    fn a_switch_outside_the_buffer_is_wrong() {
        let truth = labels("00000000001111111111");
        let pred = labels("00000000000000001111");
        assert!(!transitions(&pred, &truth, HZ, TransitionRules::STRICT)[0].correct);
    }

    #[test]
    fn a_flicker_in_the_hold_period_is_wrong() {
        let truth = labels("0000000000111111111111");
        let pred = labels("0000000000111111110111");
        let strict = transitions(&pred, &truth, HZ, TransitionRules::STRICT);
        assert!(!strict[0].correct, "relax in the hold is not allowed when strict");
        let relaxed = TransitionRules { buffer_s: 1.0, relax_allowed: true };
        assert!(transitions(&pred, &truth, HZ, relaxed)[0].correct, "relax in the hold is allowed");
        let other = labels("0000000000111111112111");
        assert!(!transitions(&other, &truth, HZ, relaxed)[0].correct, "close in an open hold is never allowed");
    }

    #[test]
    fn relax_between_open_and_close_is_no_direct_step() {
        let truth = labels("1111111111222222222222");
        let through_relax = labels("1111111110022222222222");
        let relaxed = TransitionRules { buffer_s: 1.0, relax_allowed: true };
        assert!(!transitions(&through_relax, &truth, HZ, relaxed)[0].correct);
        let direct_then_relax = labels("1111111111120222222222");
        let t = transitions(&direct_then_relax, &truth, HZ, relaxed);
        assert!(t[0].correct, "relax after the step is allowed in the buffer");
        assert_eq!(t[0].latency_samples, Some(1));
        assert!(!transitions(&direct_then_relax, &truth, HZ, TransitionRules::STRICT)[0].correct);
    }

    #[test]
    fn buffers_never_overlap_and_never_pass_the_next_change() {
        // Changes at 5, 8 and 20; half a 1 s buffer at 10 Hz is 5 samples.
        let b = buffers(&[5, 8, 20], 30, HZ, TransitionRules::STRICT);
        assert_eq!(b, vec![(0, 8), (8, 13), (15, 25)]);
        let truth = labels("000001112222222222");
        assert_eq!(changes(&truth), vec![5, 8]);
    }

    #[test]
    fn decisions_hold_until_the_next_and_relax_comes_first() {
        assert_eq!(hold_decisions(7, &[(2, 1), (5, 2)]), labels("0011122"));
        assert_eq!(hold_decisions(3, &[]), labels("000"));
    }

    #[test]
    fn pooling_averages_raw_accuracy_over_files_and_pools_transitions() {
        let a = file_events(&labels("0011"), &labels("0011"), HZ, TransitionRules::STRICT);
        let b = file_events(&labels("00000000"), &labels("00001111"), HZ, TransitionRules::STRICT);
        let p = pool([&a, &b]);
        assert!((p.raw_accuracy - 0.75).abs() < 1e-12, "(1.0 + 0.5) / 2");
        assert_eq!(p.transitions, 2);
        assert_eq!(p.transition_accuracy, Some(0.5));
        assert_eq!(p.transition_latency_ms, Some(0.0));
    }

    /// The independent Python reference (`scripts/make_event_metrics_fixture.py`) agrees on every case.
    #[test]
    fn matches_the_python_reference() {
        let fixture: serde_json::Value =
            serde_json::from_str(include_str!("../../tests/fixtures/event_metrics.json")).unwrap();
        let cases = fixture["cases"].as_array().unwrap();
        assert!(cases.len() >= 100);
        let bytes = |v: &serde_json::Value| -> Vec<u8> {
            v.as_array().unwrap().iter().map(|x| x.as_u64().unwrap() as u8).collect()
        };
        let close = |a: Option<f64>, b: &serde_json::Value| match (a, b.as_f64()) {
            (None, None) => true,
            (Some(a), Some(b)) => (a - b).abs() < 1e-9,
            _ => false,
        };
        for (n, case) in cases.iter().enumerate() {
            let rules = TransitionRules {
                buffer_s: case["buffer_s"].as_f64().unwrap(),
                relax_allowed: case["relax_allowed"].as_bool().unwrap(),
            };
            let files: Vec<FileEvents> = case["files"]
                .as_array()
                .unwrap()
                .iter()
                .map(|f| file_events(&bytes(&f["pred"]), &bytes(&f["truth"]), f["rate_hz"].as_f64().unwrap(), rules))
                .collect();
            let want = &case["expected"];
            for (file, judged) in files.iter().zip(want["per_file"].as_array().unwrap()) {
                let judged = judged.as_array().unwrap();
                assert_eq!(file.transitions.len(), judged.len(), "case {n}");
                for (t, j) in file.transitions.iter().zip(judged) {
                    assert_eq!(t.at as u64, j["at"].as_u64().unwrap(), "case {n}");
                    assert_eq!(t.correct, j["correct"].as_bool().unwrap(), "case {n} at {}", t.at);
                    assert_eq!(t.latency_samples.map(|s| s as u64), j["latency_samples"].as_u64(), "case {n}");
                }
            }
            let got = pool(&files);
            assert!(close(Some(got.raw_accuracy), &want["raw_accuracy"]), "case {n}");
            assert!(close(got.transition_accuracy, &want["transition_accuracy"]), "case {n}");
            assert!(close(got.transition_latency_ms, &want["transition_latency_ms"]), "case {n}");
            assert_eq!(got.transitions as u64, want["transitions"].as_u64().unwrap(), "case {n}");
        }
    }
}
