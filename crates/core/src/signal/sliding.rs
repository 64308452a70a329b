//! Window features of a sliding window by running sums: each new sample adds its terms and the
//! sample leaving the window takes its terms away, so a stride-1 pass over a long recording costs
//! O(1) per window and channel instead of O(window). The values are those of
//! [`features::extract_with`](super::features::extract_with) on the same window (the tests check
//! it); features without a running form go through [`window_features`]'s per-window fallback.
//!
//! A window holds `N` samples, `N − 1` steps (pairs) and `N − 2` triples: a sample's own terms
//! (|x|, x², x) leave with it, its step to the next sample leaves with it too, and so does the
//! triple it starts. Float sums are recomputed from the window every `N` samples, so rounding
//! cannot build up over a 90-minute recording; counts are exact.

use std::collections::VecDeque;

use super::features::{Feature, Params, extract_with, extracted_len};
use crate::vocab::CHANNELS;

/// The features [`SlidingFeatures`] keeps running sums for.
pub const STREAMABLE: [Feature; 12] = [
    Feature::Mav,
    Feature::Iav,
    Feature::Rms,
    Feature::Var,
    Feature::Wl,
    Feature::Mfl,
    Feature::Mavfd,
    Feature::Dasdv,
    Feature::Mzp,
    Feature::Zc,
    Feature::Ssc,
    Feature::Wamp,
];

/// True when the feature has a running form.
pub fn streamable(feature: Feature) -> bool {
    STREAMABLE.contains(&feature)
}

/// A set of [`STREAMABLE`] features: the window features a model's input can ask for
/// (`InputSpec::Features`). Copy, so an input spec stays a plain value; its features come in
/// [`STREAMABLE`]'s order whatever order they were given in. Written as LibEMG's names
/// (`["MAV", "ZC", "SSC", "WL"]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct FeatureSet(u16);

impl FeatureSet {
    /// Hudgins's time-domain set (LibEMG's "HTD"): MAV, ZC, SSC, WL.
    pub const HUDGINS: FeatureSet = FeatureSet(1 << 0 | 1 << 4 | 1 << 9 | 1 << 10);

    pub fn new(features: &[Feature]) -> Result<FeatureSet, SlidingError> {
        let mut bits = 0u16;
        for f in features {
            let i = STREAMABLE.iter().position(|s| s == f).ok_or(SlidingError::NotStreamable(f.name()))?;
            bits |= 1 << i;
        }
        if bits == 0 { Err(SlidingError::Empty) } else { Ok(FeatureSet(bits)) }
    }

    /// The features, in [`STREAMABLE`]'s order.
    pub fn features(self) -> Vec<Feature> {
        STREAMABLE.iter().enumerate().filter(|(i, _)| self.0 & (1 << i) != 0).map(|(_, f)| *f).collect()
    }

    pub fn contains(self, feature: Feature) -> bool {
        STREAMABLE.iter().position(|s| *s == feature).is_some_and(|i| self.0 & (1 << i) != 0)
    }

    pub fn names(self) -> Vec<&'static str> {
        self.features().iter().map(|f| f.name()).collect()
    }
}

impl serde::Serialize for FeatureSet {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.names())
    }
}

impl<'de> serde::Deserialize<'de> for FeatureSet {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<FeatureSet, D::Error> {
        use serde::de::Error;
        let names = Vec::<String>::deserialize(d)?;
        let features = names
            .iter()
            .map(|n| {
                Feature::from_name(n).ok_or_else(|| D::Error::custom(format!("{n:?} is not a LibEMG feature name")))
            })
            .collect::<Result<Vec<_>, _>>()?;
        FeatureSet::new(&features).map_err(D::Error::custom)
    }
}

/// The running sums of one channel over the current window.
#[derive(Debug, Clone, Copy, Default)]
struct Sums {
    abs: f64,
    square: f64,
    value: f64,
    step_abs: f64,
    step_square: f64,
    crossings: u32,
    slope_changes: u32,
    willison: u32,
}

impl Sums {
    /// The sums of the terms after `earlier`'s (`self` − `earlier`): sample terms from
    /// `sample`, step terms from `pair`, slope changes from `triple` (each kind of term starts
    /// a window at another sample: a window's first step ends at its second sample).
    fn since(&self, sample: &Sums, pair: &Sums, triple: &Sums) -> Sums {
        Sums {
            abs: self.abs - sample.abs,
            square: self.square - sample.square,
            value: self.value - sample.value,
            step_abs: self.step_abs - pair.step_abs,
            step_square: self.step_square - pair.step_square,
            // Counts wrap: a snapshot shifted to a later origin is below it, and differences
            // of counts below 2³² come out right modulo 2³².
            crossings: self.crossings.wrapping_sub(pair.crossings),
            slope_changes: self.slope_changes.wrapping_sub(triple.slope_changes),
            willison: self.willison.wrapping_sub(pair.willison),
        }
    }
}

/// A sliding window of `length` samples of [`CHANNELS`] channels and the running sums of its
/// [`STREAMABLE`] features.
#[derive(Debug, Clone)]
pub struct SlidingFeatures {
    features: Vec<Feature>,
    length: usize,
    params: Params,
    window: VecDeque<[f64; CHANNELS]>,
    sums: [Sums; CHANNELS],
    /// Samples since the float sums were last recomputed from the window.
    since_exact: usize,
}

/// Why a set of features cannot run as a sliding window.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SlidingError {
    #[error("{0} has no running form; streamable features: {list}", list = streamable_names())]
    NotStreamable(&'static str),
    #[error("a sliding window needs at least 3 samples (slope sign changes look at 3), got {0}")]
    TooShort(usize),
    #[error("no features given")]
    Empty,
}

fn streamable_names() -> String {
    STREAMABLE.iter().map(|f| f.name()).collect::<Vec<_>>().join(", ")
}

impl SlidingFeatures {
    pub fn new(features: &[Feature], length: usize, params: Params) -> Result<SlidingFeatures, SlidingError> {
        if let Some(f) = features.iter().find(|f| !streamable(**f)) {
            return Err(SlidingError::NotStreamable(f.name()));
        }
        if features.is_empty() {
            return Err(SlidingError::Empty);
        }
        if length < 3 {
            return Err(SlidingError::TooShort(length));
        }
        Ok(SlidingFeatures {
            features: features.to_vec(),
            length,
            params,
            window: VecDeque::with_capacity(length + 1),
            sums: [Sums::default(); CHANNELS],
            since_exact: 0,
        })
    }

    /// Values per window: [`extracted_len`] of the features.
    pub fn width(&self) -> usize {
        extracted_len(&self.features)
    }

    /// True once the window holds `length` samples.
    pub fn full(&self) -> bool {
        self.window.len() == self.length
    }

    /// Adds a sample; the oldest leaves once the window is full.
    pub fn push(&mut self, sample: &[f32; CHANNELS]) {
        let x = sample.map(f64::from);
        if self.window.len() == self.length {
            let w = &self.window;
            for (c, s) in self.sums.iter_mut().enumerate() {
                let a = w[0][c];
                sample_terms(s, a, -1.0);
                pair_terms(s, a, w[1][c], -1, &self.params);
                triple_terms(s, a, w[1][c], w[2][c], -1, &self.params);
            }
            self.window.pop_front();
        }
        let n = self.window.len();
        for (c, s) in self.sums.iter_mut().enumerate() {
            sample_terms(s, x[c], 1.0);
            if n >= 1 {
                pair_terms(s, self.window[n - 1][c], x[c], 1, &self.params);
            }
            if n >= 2 {
                triple_terms(s, self.window[n - 2][c], self.window[n - 1][c], x[c], 1, &self.params);
            }
        }
        self.window.push_back(x);
        self.since_exact += 1;
        if self.since_exact >= self.length {
            self.recompute();
        }
    }

    /// The float sums afresh from the window (counts are exact and stay).
    fn recompute(&mut self) {
        self.since_exact = 0;
        for (c, s) in self.sums.iter_mut().enumerate() {
            let (crossings, slope_changes, willison) = (s.crossings, s.slope_changes, s.willison);
            *s = Sums::default();
            let mut previous: Option<f64> = None;
            for sample in &self.window {
                let v = sample[c];
                sample_terms(s, v, 1.0);
                if let Some(p) = previous {
                    let d = v - p;
                    s.step_abs += d.abs();
                    s.step_square += d * d;
                }
                previous = Some(v);
            }
            (s.crossings, s.slope_changes, s.willison) = (crossings, slope_changes, willison);
        }
    }

    /// The feature vector of the current window (of what it holds before it fills), in
    /// [`extract`](super::features::extract)'s order: feature-major, then channel.
    pub fn values_into(&self, out: &mut Vec<f64>) {
        values_of(&self.features, &self.sums, self.window.len(), out);
    }

    pub fn values(&self) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.width());
        self.values_into(&mut out);
        out
    }
}

/// The features of a window of `n` samples whose sums are `sums`, in
/// [`extract`](super::features::extract)'s order: feature-major, then channel.
fn values_of(features: &[Feature], sums: &[Sums; CHANNELS], n: usize, out: &mut Vec<f64>) {
    let n = n as f64;
    // A window of one sample has no step: its step features are 0, not 0/0.
    let steps = (n - 1.0).max(1.0);
    for &feature in features {
        for s in sums {
            // Sums of non-negative terms that subtraction can leave a hair below 0 once the
            // window goes flat between recomputations (a square root of that is NaN).
            let (abs, square) = (s.abs.max(0.0), s.square.max(0.0));
            let (step_abs, step_square) = (s.step_abs.max(0.0), s.step_square.max(0.0));
            out.push(match feature {
                Feature::Mav => abs / n,
                Feature::Iav => abs,
                Feature::Rms => (square / n).sqrt(),
                // LibEMG's population variance; never below 0 by rounding.
                Feature::Var => (square / n - (s.value / n).powi(2)).max(0.0),
                Feature::Wl => step_abs,
                Feature::Mfl => step_abs.log10(),
                Feature::Mavfd => step_abs / steps,
                Feature::Dasdv => (step_square / steps).sqrt(),
                Feature::Mzp => (step_square / n).sqrt(),
                Feature::Zc => f64::from(s.crossings),
                Feature::Ssc => f64::from(s.slope_changes),
                Feature::Wamp => f64::from(s.willison),
                other => unreachable!("{} has no running form", other.name()),
            });
        }
    }
}

fn sample_terms(s: &mut Sums, x: f64, sign: f64) {
    s.abs += sign * x.abs();
    s.square += sign * x * x;
    s.value += sign * x;
}

/// Counts `yes` with `sign`, without a branch: a zero crossing or a slope change of noisy EMG
/// is a coin toss, which a branch predictor loses half the time.
fn add(count: &mut u32, yes: bool, sign: i32) {
    *count = count.wrapping_add_signed(sign * i32::from(yes));
}

/// The terms of the step from `a` to `b`.
fn pair_terms(s: &mut Sums, a: f64, b: f64, sign: i32, params: &Params) {
    let d = b - a;
    s.step_abs += f64::from(sign) * d.abs();
    s.step_square += f64::from(sign) * d * d;
    add(&mut s.crossings, a * b < 0.0, sign);
    add(&mut s.willison, d.abs() > params.wamp_threshold, sign);
}

/// The terms of the triple `a, b, c` (a slope sign change at `b`).
fn triple_terms(s: &mut Sums, a: f64, b: f64, c: f64, sign: i32, params: &Params) {
    add(&mut s.slope_changes, (b - a) * (b - c) >= params.ssc_threshold, sign);
}

/// The features of every full window of `length` samples, a window starting every `increment`
/// samples (the windows of [`super::window::windows`]), row-major: one row of
/// [`extracted_len`] values per window. Streamable sets slide; any other set is computed window
/// by window.
pub fn window_features(
    x: &[[f32; CHANNELS]],
    features: &[Feature],
    length: usize,
    increment: usize,
    params: &Params,
) -> Vec<f64> {
    let count = super::window::windows(x.len(), length, increment).len();
    let width = extracted_len(features);
    let mut out = Vec::with_capacity(count * width);
    // Strides of 3 or more: cumulative sums, read at each window's ends; strides of 1 and 2
    // slide; features without a running form go window by window.
    match SlidingFeatures::new(features, length, *params) {
        Ok(_) if increment >= 3 => cumulative(x, features, length, increment, params, &mut out),
        Ok(mut sliding) if increment < length => {
            for (i, sample) in x.iter().enumerate() {
                sliding.push(sample);
                if i + 1 >= length && (i + 1 - length).is_multiple_of(increment) {
                    sliding.values_into(&mut out);
                }
            }
        }
        _ => {
            for w in super::window::windowed(x, length, increment) {
                out.extend(extract_with(features, w, params));
            }
        }
    }
    out
}

/// [`window_features`] for strides of 3 or more: one pass keeps each channel's sums of every
/// term from the recording's start, each term counted at its last sample (a step at the sample
/// it reaches, a slope change at the sample after it); a window `[a, b)` is then the sums at `b`
/// less those at `a` (samples), `a + 1` (steps) and `a + 2` (slope changes). O(1) per sample
/// and per window, whatever the stride. The sums are kept from the oldest open window's start
/// (every stored sum is shifted there once it is known), so their rounding is that of a window's
/// worth of terms, as the sliding sums', not of the whole recording's.
fn cumulative(
    x: &[[f32; CHANNELS]],
    features: &[Feature],
    length: usize,
    increment: usize,
    params: &Params,
    out: &mut Vec<f64>,
) {
    let count = super::window::windows(x.len(), length, increment).len();
    // The sums at the start of the window under way (three kinds, at a, a + 1, a + 2) and the
    // running ones; windows are `increment >= 3` apart, so one start is pending at a time, and
    // up to `length / increment + 1` windows are open.
    let mut running = [Sums::default(); CHANNELS];
    let mut starts: VecDeque<([Sums; CHANNELS], [Sums; CHANNELS], [Sums; CHANNELS])> = VecDeque::new();
    let (mut next_start, mut done) = (0usize, 0usize);
    // The window whose start the sums are kept from.
    let mut based = usize::MAX;
    let mut previous: [[f64; CHANNELS]; 2] = [[0.0; CHANNELS]; 2];
    for (i, sample) in x.iter().enumerate() {
        // Sums over the terms of indices < i: the window ending here, and the start snapshots.
        if done < count && i == done * increment + length {
            let (a, a1, a2) = &starts[0];
            let window: [Sums; CHANNELS] = std::array::from_fn(|c| running[c].since(&a[c], &a1[c], &a2[c]));
            values_of(features, &window, length, out);
            starts.pop_front();
            done += 1;
        }
        if next_start < count {
            let a = next_start * increment;
            if i == a {
                starts.push_back((running, running, running));
            } else if i == a + 1 {
                starts.back_mut().expect("pushed at a").1 = running;
            } else if i == a + 2 {
                starts.back_mut().expect("pushed at a").2 = running;
                next_start += 1;
            }
        }
        let v = sample.map(f64::from);
        for (c, s) in running.iter_mut().enumerate() {
            sample_terms(s, v[c], 1.0);
            if i >= 1 {
                pair_terms(s, previous[1][c], v[c], 1, params);
            }
            if i >= 2 {
                triple_terms(s, previous[0][c], previous[1][c], v[c], 1, params);
            }
        }
        previous = [previous[1], v];
        // The oldest open window's start is complete: everything is kept from there on.
        if done < next_start && based != done {
            let (b0, b1, b2) = starts[0];
            let shift = |s: &mut [Sums; CHANNELS]| {
                for c in 0..CHANNELS {
                    s[c] = s[c].since(&b0[c], &b1[c], &b2[c]);
                }
            };
            shift(&mut running);
            for (x0, x1, x2) in starts.iter_mut() {
                shift(x0);
                shift(x1);
                shift(x2);
            }
            based = done;
        }
    }
    if done < count {
        // The last window ends with the recording.
        let (a, a1, a2) = &starts[0];
        let window: [Sums; CHANNELS] = std::array::from_fn(|c| running[c].since(&a[c], &a1[c], &a2[c]));
        values_of(features, &window, length, out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Signed, integer-valued samples like the Myo's raw stream, with runs of equal values and
    /// exact zeros (the edge cases of ZC and SSC).
    fn raw(n: usize, seed: u64) -> Vec<[f32; CHANNELS]> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                std::array::from_fn(|c| {
                    if rng.random::<f64>() < 0.1 { 0.0 } else { (rng.random_range(-128..128) / (c as i32 + 1)) as f32 }
                })
            })
            .collect()
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0) || (a.is_nan() && b.is_nan()) || a == b
    }

    #[test]
    fn a_window_of_float_samples_that_goes_flat_is_never_nan() {
        // Non-integer values (envelopes, LibEMG floats) leave rounding in the running sums; a
        // run of zeros then takes them to about 0 from either side.
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut x = Vec::new();
        for length in [130, 250, 310] {
            x.extend((0..length).map(|_| std::array::from_fn(|_| rng.random_range(-1.0f32..1.0) * 731.3)));
            x.extend(std::iter::repeat_n([0.0f32; CHANNELS], 450));
        }
        let features: Vec<Feature> = STREAMABLE.iter().copied().filter(|f| *f != Feature::Mfl).collect();
        let mut sliding = SlidingFeatures::new(&features, 200, Params::default()).unwrap();
        for s in &x {
            sliding.push(s);
            let v = sliding.values();
            assert!(v.iter().all(|v| v.is_finite() && *v >= 0.0), "{v:?}");
        }
    }

    #[test]
    fn every_window_matches_the_per_window_definition() {
        let x = raw(700, 1);
        for length in [3, 4, 50, 200] {
            let mut sliding = SlidingFeatures::new(&STREAMABLE, length, Params::default()).unwrap();
            for (i, s) in x.iter().enumerate() {
                sliding.push(s);
                let start = (i + 1).saturating_sub(length);
                let want = extract_with(&STREAMABLE, &x[start..=i], &Params::default());
                let got = sliding.values();
                if i + 1 < 3 {
                    continue; // no triple yet, and MFL of one sample is log10(0)
                }
                for (k, (g, w)) in got.iter().zip(&want).enumerate() {
                    let name = STREAMABLE[k / CHANNELS].name();
                    assert!(close(*g, *w), "length {length}, sample {i}, {name} channel {}: {g} vs {w}", k % CHANNELS);
                }
            }
        }
    }

    #[test]
    fn stride_one_features_match_window_by_window_on_a_long_stream() {
        // Ten thousand samples: many recomputations of the float sums and removals of every kind.
        let x = raw(10_000, 2);
        let hudgins = [Feature::Mav, Feature::Zc, Feature::Ssc, Feature::Wl];
        let got = window_features(&x, &hudgins, 200, 1, &Params::default());
        let want: Vec<f64> = super::super::window::windowed(&x, 200, 1)
            .flat_map(|w| extract_with(&hudgins, w, &Params::default()))
            .collect();
        assert_eq!(got.len(), (10_000 - 200 + 1) * 32);
        assert!(got.iter().zip(&want).all(|(g, w)| close(*g, *w)));
        let counts = (8..24).map(|k| got[k]).collect::<Vec<_>>();
        assert!(counts.iter().all(|c| c.fract() == 0.0 && *c > 0.0), "ZC and SSC count: {counts:?}");
    }

    #[test]
    fn a_larger_increment_gives_the_windows_of_the_window_module() {
        let x = raw(1000, 3);
        for (length, increment) in [(200, 25), (200, 200), (10, 3)] {
            let got = window_features(&x, &[Feature::Rms, Feature::Wamp], length, increment, &Params::default());
            let want: Vec<f64> = super::super::window::windowed(&x, length, increment)
                .flat_map(|w| extract_with(&[Feature::Rms, Feature::Wamp], w, &Params::default()))
                .collect();
            assert_eq!(got.len(), want.len(), "{length}/{increment}");
            assert!(got.iter().zip(&want).all(|(g, w)| close(*g, *w)), "{length}/{increment}");
        }
    }

    #[test]
    fn strided_windows_match_window_by_window_on_a_long_float_stream_that_goes_flat() {
        // Float samples (rounding in every sum), long enough for the sums to grow far past a
        // window's, then a flat stretch: a flat window's features are 0 there, as by definition.
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut x: Vec<[f32; CHANNELS]> = (0..30_000)
            .map(|_| std::array::from_fn(|c| rng.random_range(-1.0f32..1.0) * 900.0 / (c + 1) as f32))
            .collect();
        x.extend(std::iter::repeat_n([0.0f32; CHANNELS], 600));
        let features: Vec<Feature> = STREAMABLE.iter().copied().filter(|f| *f != Feature::Mfl).collect();
        for (length, increment) in [(200, 25), (200, 3), (50, 7), (10, 10), (30, 45)] {
            let got = window_features(&x, &features, length, increment, &Params::default());
            let want: Vec<f64> = super::super::window::windowed(&x, length, increment)
                .flat_map(|w| extract_with(&features, w, &Params::default()))
                .collect();
            assert_eq!(got.len(), want.len(), "{length}/{increment}");
            for (k, (g, w)) in got.iter().zip(&want).enumerate() {
                let name = features[(k % (features.len() * CHANNELS)) / CHANNELS].name();
                assert!(close(*g, *w), "{length}/{increment} value {k} ({name}): {g} vs {w}");
            }
            // SSC counts a flat triple ((b − a)(b − c) = 0 ≥ its threshold), as LibEMG does.
            let width = features.len() * CHANNELS;
            let flat = &got[got.len() - width..];
            let ssc = features.iter().position(|f| *f == Feature::Ssc).unwrap();
            for (k, v) in flat.iter().enumerate() {
                let want = if k / CHANNELS == ssc { (length - 2) as f64 } else { 0.0 };
                assert_eq!(*v, want, "{length}/{increment}: the flat window's {}", features[k / CHANNELS].name());
            }
        }
    }

    #[test]
    fn strided_windows_match_on_the_labs_recordings() {
        // The 2025 stroke session (raw signed samples) and a 2022 envelope file, as stored.
        for rel in ["myhand/2025/2025_09_04_p15/p15_motor_hanging.csv", "myhand/2022/2022_09_19/dm_12.csv"] {
            let Some(path) = crate::files::shared_data(rel) else { continue };
            let rec = crate::session::Recording::read(&path).unwrap();
            let x: Vec<[f32; CHANNELS]> = rec.samples.iter().map(|s| s.emg).collect();
            let features = [Feature::Mav, Feature::Zc, Feature::Ssc, Feature::Wl, Feature::Rms];
            let got = window_features(&x, &features, 200, 25, &Params::default());
            let want: Vec<f64> = super::super::window::windowed(&x, 200, 25)
                .flat_map(|w| extract_with(&features, w, &Params::default()))
                .collect();
            assert!(!got.is_empty() && got.len() == want.len(), "{rel}");
            assert!(got.iter().zip(&want).all(|(g, w)| close(*g, *w)), "{rel}");
        }
    }

    #[test]
    fn features_without_a_running_form_fall_back_to_each_window() {
        let x = raw(400, 4);
        assert_eq!(
            SlidingFeatures::new(&[Feature::Ar4], 200, Params::default()).unwrap_err(),
            SlidingError::NotStreamable("AR4")
        );
        let got = window_features(&x, &[Feature::Mav, Feature::Skew], 200, 1, &Params::default());
        let want: Vec<f64> = super::super::window::windowed(&x, 200, 1)
            .flat_map(|w| extract_with(&[Feature::Mav, Feature::Skew], w, &Params::default()))
            .collect();
        assert_eq!(got, want);
        assert!(SlidingFeatures::new(&[Feature::Mav], 2, Params::default()).is_err());
        assert!(SlidingFeatures::new(&[], 20, Params::default()).is_err());
    }

    #[test]
    fn rounding_does_not_build_up_over_a_long_constant_offset_stream() {
        // A large offset is the worst case for running float sums (VAR subtracts squares).
        let x: Vec<[f32; CHANNELS]> = (0..50_000).map(|i| [900.0 + (i % 7) as f32; CHANNELS]).collect();
        let mut sliding = SlidingFeatures::new(&[Feature::Var, Feature::Mav], 100, Params::default()).unwrap();
        x.iter().for_each(|s| sliding.push(s));
        let want = extract_with(&[Feature::Var, Feature::Mav], &x[x.len() - 100..], &Params::default());
        let got = sliding.values();
        assert!(got.iter().zip(&want).all(|(g, w)| (g - w).abs() < 1e-6), "{got:?} vs {want:?}");
    }

    #[test]
    fn feature_sets_read_and_write_libemg_names() {
        assert_eq!(FeatureSet::HUDGINS.names(), ["MAV", "WL", "ZC", "SSC"]);
        let set: FeatureSet = serde_json::from_str(r#"["SSC", "MAV", "WL", "ZC"]"#).unwrap();
        assert_eq!(set, FeatureSet::HUDGINS, "the order given does not matter");
        assert_eq!(serde_json::to_string(&set).unwrap(), r#"["MAV","WL","ZC","SSC"]"#);
        assert!(set.contains(Feature::Zc) && !set.contains(Feature::Rms));
        let unknown = serde_json::from_str::<FeatureSet>(r#"["MAV", "XYZ"]"#).unwrap_err().to_string();
        assert!(unknown.contains("\"XYZ\" is not a LibEMG feature name"), "{unknown}");
        let slow = serde_json::from_str::<FeatureSet>(r#"["AR4"]"#).unwrap_err().to_string();
        assert!(slow.contains("AR4 has no running form"), "{slow}");
        assert!(serde_json::from_str::<FeatureSet>("[]").is_err());
    }
}
