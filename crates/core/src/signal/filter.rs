//! Causal filters with state, for online use: every output depends only on the samples already
//! seen, so the live pipeline, a replay and an offline batch all give the same values sample for
//! sample. Nothing here looks ahead (no zero-phase `filtfilt`).

use std::collections::VecDeque;
use std::f64::consts::{FRAC_1_SQRT_2, PI};

/// Cut-off of [`ChannelFilter::emg_default`]'s high-pass: removes electrode offset and motion
/// artefacts below the EMG band.
pub const EMG_HIGH_PASS_HZ: f64 = 20.0;
/// Mains frequency removed by [`ChannelFilter::emg_default`].
pub const MAINS_HZ: f64 = 50.0;
/// Quality factor of the default mains notch (a band of about 1.7 Hz at 50 Hz).
pub const MAINS_NOTCH_Q: f64 = 30.0;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FilterError {
    #[error(
        "the {what} at {freq_hz} Hz needs a sample rate above {} Hz (Nyquist), but the stream runs at {rate_hz} Hz",
        .freq_hz * 2.0
    )]
    AboveNyquist { what: &'static str, freq_hz: f64, rate_hz: f64 },
    #[error("the {what} must be a positive finite number, got {value}")]
    NotPositive { what: &'static str, value: f64 },
}

fn positive(what: &'static str, value: f64) -> Result<f64, FilterError> {
    if value.is_finite() && value > 0.0 { Ok(value) } else { Err(FilterError::NotPositive { what, value }) }
}

fn below_nyquist(what: &'static str, freq_hz: f64, rate_hz: f64) -> Result<(), FilterError> {
    positive("sample rate", rate_hz)?;
    positive(what, freq_hz)?;
    if freq_hz < rate_hz / 2.0 { Ok(()) } else { Err(FilterError::AboveNyquist { what, freq_hz, rate_hz }) }
}

/// A second-order section in transposed direct form II (the form with the best numerical
/// behaviour in floating point), coefficients normalised so `a0 = 1`, state in f64.
#[derive(Debug, Clone, PartialEq)]
pub struct Biquad {
    b: [f64; 3],
    /// `a1, a2`.
    a: [f64; 2],
    z1: f64,
    z2: f64,
}

impl Biquad {
    fn normalised(b: [f64; 3], a: [f64; 3]) -> Biquad {
        let a0 = a[0];
        Biquad { b: [b[0] / a0, b[1] / a0, b[2] / a0], a: [a[1] / a0, a[2] / a0], z1: 0.0, z2: 0.0 }
    }

    /// Second-order Butterworth high-pass (RBJ audio-EQ cookbook, Q = 1/√2).
    pub fn high_pass(cutoff_hz: f64, rate_hz: f64) -> Result<Biquad, FilterError> {
        below_nyquist("high-pass cut-off", cutoff_hz, rate_hz)?;
        let w0 = 2.0 * PI * cutoff_hz / rate_hz;
        let (sin, cos) = w0.sin_cos();
        let alpha = sin / (2.0 * FRAC_1_SQRT_2);
        let b = [(1.0 + cos) / 2.0, -(1.0 + cos), (1.0 + cos) / 2.0];
        Ok(Biquad::normalised(b, [1.0 + alpha, -2.0 * cos, 1.0 - alpha]))
    }

    /// Notch at `freq_hz` of quality `q` (centre frequency over −3 dB bandwidth; RBJ cookbook).
    pub fn notch(freq_hz: f64, rate_hz: f64, q: f64) -> Result<Biquad, FilterError> {
        below_nyquist("notch", freq_hz, rate_hz)?;
        positive("notch quality factor", q)?;
        let w0 = 2.0 * PI * freq_hz / rate_hz;
        let (sin, cos) = w0.sin_cos();
        let alpha = sin / (2.0 * q);
        Ok(Biquad::normalised([1.0, -2.0 * cos, 1.0], [1.0 + alpha, -2.0 * cos, 1.0 - alpha]))
    }

    pub fn process(&mut self, x: f64) -> f64 {
        let [b0, b1, b2] = self.b;
        let [a1, a2] = self.a;
        let y = b0 * x + self.z1;
        self.z1 = b1 * x - a1 * y + self.z2;
        self.z2 = b2 * x - a2 * y;
        y
    }

    /// Forgets the past: the next sample is filtered as if it were the first.
    pub fn reset(&mut self) {
        self.z1 = 0.0;
        self.z2 = 0.0;
    }

    /// The steady-state gain `|H(e^{jω})|` for a sine at `freq_hz` sampled at `rate_hz`.
    pub fn magnitude_at(&self, freq_hz: f64, rate_hz: f64) -> f64 {
        let w = 2.0 * PI * freq_hz / rate_hz;
        // H = (b0 + b1 z⁻¹ + b2 z⁻²) / (1 + a1 z⁻¹ + a2 z⁻²) with z⁻ᵏ = cos kω − j sin kω.
        let eval = |c: [f64; 3]| {
            let re = c[0] + c[1] * w.cos() + c[2] * (2.0 * w).cos();
            let im = -c[1] * w.sin() - c[2] * (2.0 * w).sin();
            re.hypot(im)
        };
        eval(self.b) / eval([1.0, self.a[0], self.a[1]])
    }
}

/// The same cascade of biquads run independently on every channel of a multi-channel stream.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelFilter {
    channels: usize,
    stages: usize,
    /// `channels × stages`, channel-major.
    sections: Vec<Biquad>,
}

impl ChannelFilter {
    /// Copies the cascade `stages` (applied in order) onto each of `channels` channels, with
    /// cleared state.
    pub fn new(channels: usize, stages: Vec<Biquad>) -> ChannelFilter {
        let mut sections = Vec::with_capacity(channels * stages.len());
        for _ in 0..channels {
            sections.extend(stages.iter().cloned());
        }
        let mut filter = ChannelFilter { channels, stages: stages.len(), sections };
        filter.reset();
        filter
    }

    /// The usual raw-EMG clean-up: a 20 Hz high-pass, then a 50 Hz mains notch (Q 30).
    ///
    /// Fails for streams sampled at 100 Hz or less (the notch would lie at or above Nyquist), such
    /// as the armband's 50 Hz envelope stream, which must not be filtered this way.
    pub fn emg_default(channels: usize, rate_hz: f64) -> Result<ChannelFilter, FilterError> {
        let high_pass = Biquad::high_pass(EMG_HIGH_PASS_HZ, rate_hz)?;
        let notch = Biquad::notch(MAINS_HZ, rate_hz, MAINS_NOTCH_Q).map_err(|e| match e {
            FilterError::AboveNyquist { freq_hz, rate_hz, .. } => {
                FilterError::AboveNyquist { what: "default EMG filter's mains notch", freq_hz, rate_hz }
            }
            other => other,
        })?;
        Ok(ChannelFilter::new(channels, vec![high_pass, notch]))
    }

    pub fn channels(&self) -> usize {
        self.channels
    }

    /// Filters one multi-channel sample in place.
    ///
    /// # Panics
    ///
    /// If the sample does not hold exactly one value per channel.
    pub fn process(&mut self, sample: &mut [f32]) {
        assert_eq!(sample.len(), self.channels, "a sample must hold one value per filtered channel");
        if self.stages == 0 {
            return;
        }
        for (value, cascade) in sample.iter_mut().zip(self.sections.chunks_exact_mut(self.stages)) {
            let mut x = *value as f64;
            for section in cascade {
                x = section.process(x);
            }
            *value = x as f32;
        }
    }

    /// Filters consecutive interleaved samples (`[s0c0, s0c1, …, s1c0, …]`) in place, as repeated
    /// [`process`](Self::process) calls would.
    ///
    /// # Panics
    ///
    /// If the length is not a whole number of samples.
    pub fn process_interleaved(&mut self, samples: &mut [f32]) {
        if self.channels == 0 {
            assert!(samples.is_empty(), "a filter of no channels takes no values");
            return;
        }
        assert!(samples.len().is_multiple_of(self.channels), "interleaved data must hold whole samples");
        for sample in samples.chunks_exact_mut(self.channels) {
            self.process(sample);
        }
    }

    pub fn reset(&mut self) {
        self.sections.iter_mut().for_each(Biquad::reset);
    }
}

/// Streaming median of the last `width` values (of all values so far during start-up). The
/// median of an even count is the mean of the two middle values.
#[derive(Debug, Clone, PartialEq)]
pub struct MedianFilter {
    width: usize,
    /// The window in arrival order.
    recent: VecDeque<f64>,
    /// The same values, sorted.
    sorted: Vec<f64>,
}

impl MedianFilter {
    /// # Panics
    ///
    /// If `width` is zero.
    pub fn new(width: usize) -> MedianFilter {
        assert!(width > 0, "a median filter needs a width of at least one value");
        MedianFilter { width, recent: VecDeque::with_capacity(width), sorted: Vec::with_capacity(width) }
    }

    pub fn width(&self) -> usize {
        self.width
    }

    /// Adds `x` and returns the median of the window that now ends with it.
    pub fn push(&mut self, x: f64) -> f64 {
        if self.recent.len() == self.width {
            let oldest = self.recent.pop_front().expect("a full window is not empty");
            // `total_cmp` finds the very value inserted earlier, NaN included.
            let at = self.sorted.binary_search_by(|v| v.total_cmp(&oldest)).expect("the window holds its oldest value");
            self.sorted.remove(at);
        }
        self.recent.push_back(x);
        let at = self.sorted.partition_point(|v| v.total_cmp(&x).is_lt());
        self.sorted.insert(at, x);
        let n = self.sorted.len();
        if n % 2 == 1 { self.sorted[n / 2] } else { (self.sorted[n / 2 - 1] + self.sorted[n / 2]) / 2.0 }
    }

    pub fn reset(&mut self) {
        self.recent.clear();
        self.sorted.clear();
    }
}

/// A [`MedianFilter`] per component of a vector, such as the live pipeline's median filter of 20
/// over the class probabilities.
#[derive(Debug, Clone, PartialEq)]
pub struct MedianFilterN {
    filters: Vec<MedianFilter>,
}

impl MedianFilterN {
    /// # Panics
    ///
    /// If `width` is zero.
    pub fn new(components: usize, width: usize) -> MedianFilterN {
        MedianFilterN { filters: vec![MedianFilter::new(width); components] }
    }

    pub fn components(&self) -> usize {
        self.filters.len()
    }

    /// Filters each component independently. The result need not sum to one even when `p` does.
    ///
    /// # Panics
    ///
    /// If `p` does not have one value per component.
    pub fn push(&mut self, p: &[f64]) -> Vec<f64> {
        assert_eq!(p.len(), self.filters.len(), "the vector must have one value per filtered component");
        self.filters.iter_mut().zip(p).map(|(f, &x)| f.push(x)).collect()
    }

    pub fn reset(&mut self) {
        self.filters.iter_mut().for_each(MedianFilter::reset);
    }
}

/// Causal median filter over a whole recording: each output is what [`MedianFilter`] gives when
/// the values arrive one by one, so offline preprocessing matches the live stream.
///
/// # Panics
///
/// If `width` is zero.
pub fn median_filter(x: &[f32], width: usize) -> Vec<f32> {
    let mut filter = MedianFilter::new(width);
    x.iter().map(|&v| filter.push(v as f64) as f32).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const RATE: f64 = 200.0;

    fn sine(freq_hz: f64, seconds: f64) -> Vec<f64> {
        let n = (seconds * RATE) as usize;
        (0..n).map(|i| (2.0 * PI * freq_hz * i as f64 / RATE).sin()).collect()
    }

    fn rms(x: &[f64]) -> f64 {
        (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
    }

    /// Output RMS over input RMS over the last second (a whole number of periods at these
    /// frequencies), after two seconds of settling.
    fn steady_gain(mut filter: Biquad, freq_hz: f64) -> f64 {
        let x = sine(freq_hz, 3.0);
        let y: Vec<f64> = x.iter().map(|&v| filter.process(v)).collect();
        let tail = x.len() - RATE as usize;
        rms(&y[tail..]) / rms(&x[tail..])
    }

    #[test]
    fn high_pass_removes_a_dc_offset() {
        let mut hp = Biquad::high_pass(20.0, RATE).unwrap();
        let y: Vec<f64> = (0..400).map(|_| hp.process(3.0)).collect();
        assert!(y[0] > 1.0, "a step first passes through: {}", y[0]);
        assert!(y[399].abs() < 1e-6, "a constant decays to zero: {}", y[399]);
    }

    #[test]
    fn high_pass_passes_the_emg_band() {
        let hp = Biquad::high_pass(20.0, RATE).unwrap();
        let gain = steady_gain(hp.clone(), 40.0);
        assert!((gain - 1.0).abs() < 0.1, "40 Hz gain {gain}");
        assert!((gain - hp.magnitude_at(40.0, RATE)).abs() < 1e-3, "measured gain matches the response");
        let at_cutoff = hp.magnitude_at(20.0, RATE);
        assert!((at_cutoff - FRAC_1_SQRT_2).abs() < 1e-9, "Butterworth is −3 dB at the cut-off: {at_cutoff}");
    }

    #[test]
    fn notch_removes_mains_and_passes_low_frequencies() {
        let notch = Biquad::notch(50.0, RATE, 30.0).unwrap();
        let mains = steady_gain(notch.clone(), 50.0);
        assert!(20.0 * mains.log10() < -30.0, "50 Hz attenuated by {} dB only", -20.0 * mains.log10());
        let low = steady_gain(notch, 10.0);
        assert!((low - 1.0).abs() < 0.05, "10 Hz gain {low}");
    }

    #[test]
    fn reset_forgets_the_past() {
        let fresh = Biquad::high_pass(20.0, RATE).unwrap();
        let mut hp = fresh.clone();
        for v in sine(7.0, 1.0) {
            hp.process(v * 100.0);
        }
        assert_ne!(hp, fresh);
        hp.reset();
        assert_eq!(hp, fresh);
    }

    #[test]
    fn cut_offs_at_or_above_nyquist_are_refused() {
        assert_eq!(
            Biquad::high_pass(25.0, 50.0),
            Err(FilterError::AboveNyquist { what: "high-pass cut-off", freq_hz: 25.0, rate_hz: 50.0 })
        );
        assert!(matches!(Biquad::notch(50.0, 200.0, 0.0), Err(FilterError::NotPositive { .. })));
        assert!(matches!(Biquad::high_pass(20.0, f64::NAN), Err(FilterError::NotPositive { .. })));
        let err = ChannelFilter::emg_default(8, 50.0).unwrap_err();
        assert_eq!(
            err.to_string(),
            "the default EMG filter's mains notch at 50 Hz needs a sample rate above 100 Hz (Nyquist), \
             but the stream runs at 50 Hz"
        );
        assert!(ChannelFilter::emg_default(8, 200.0).is_ok());
    }

    /// Two channels of test signal: a DC offset plus mains hum on channel 0, a slow sine on
    /// channel 1.
    fn two_channel(n: usize) -> Vec<f32> {
        (0..n)
            .flat_map(|i| {
                let t = i as f64 / RATE;
                [(500.0 + 40.0 * (2.0 * PI * 50.0 * t).sin()) as f32, (100.0 * (2.0 * PI * 35.0 * t).sin()) as f32]
            })
            .collect()
    }

    #[test]
    fn channel_filter_cleans_each_channel_independently() {
        let mut filter = ChannelFilter::emg_default(2, RATE).unwrap();
        let mut x = two_channel(800);
        filter.process_interleaved(&mut x);
        let last_second = &x[2 * 600..];
        let ch0: Vec<f64> = last_second.iter().step_by(2).map(|&v| v as f64).collect();
        let ch1: Vec<f64> = last_second.iter().skip(1).step_by(2).map(|&v| v as f64).collect();
        assert!(rms(&ch0) < 0.5, "offset and hum removed: rms {}", rms(&ch0));
        let expected = 100.0 / 2f64.sqrt() * Biquad::high_pass(20.0, RATE).unwrap().magnitude_at(35.0, RATE);
        assert!((rms(&ch1) / expected - 1.0).abs() < 0.05, "35 Hz passes: rms {} vs {expected}", rms(&ch1));
    }

    #[test]
    fn state_carries_over_between_chunks() {
        let whole = {
            let mut filter = ChannelFilter::emg_default(2, RATE).unwrap();
            let mut x = two_channel(300);
            filter.process_interleaved(&mut x);
            x
        };
        let mut filter = ChannelFilter::emg_default(2, RATE).unwrap();
        let mut x = two_channel(300);
        let (first, second) = x.split_at_mut(2 * 123);
        filter.process_interleaved(first);
        filter.process_interleaved(second);
        assert_eq!(x, whole);

        filter.reset();
        let mut again = two_channel(300);
        filter.process_interleaved(&mut again);
        assert_eq!(again, whole, "reset starts afresh");
    }

    #[test]
    fn future_samples_never_change_past_outputs() {
        let run = |x: &mut Vec<f32>| ChannelFilter::emg_default(2, RATE).unwrap().process_interleaved(x);
        let mut a = two_channel(200);
        let mut b = a.clone();
        for v in &mut b[2 * 150..] {
            *v = -*v * 7.0 + 3.0;
        }
        run(&mut a);
        run(&mut b);
        assert_eq!(a[..2 * 150], b[..2 * 150]);
        assert_ne!(a[2 * 150..], b[2 * 150..]);

        let x: Vec<f32> = (0..50).map(|i| ((i * 37) % 11) as f32).collect();
        let mut y = x.clone();
        y[30..].iter_mut().for_each(|v| *v += 100.0);
        assert_eq!(median_filter(&x, 5)[..30], median_filter(&y, 5)[..30]);
    }

    #[test]
    fn median_of_an_odd_window() {
        let mut m = MedianFilter::new(3);
        let out: Vec<f64> = [5.0, 1.0, 4.0, 2.0, 8.0, 8.0, -1.0].iter().map(|&x| m.push(x)).collect();
        // Windows: [5] [5,1] [5,1,4] [1,4,2] [4,2,8] [2,8,8] [8,8,-1]
        assert_eq!(out, [5.0, 3.0, 4.0, 2.0, 4.0, 8.0, 8.0]);
    }

    #[test]
    fn median_of_an_even_window_is_the_mean_of_the_middle_two() {
        let mut m = MedianFilter::new(4);
        let out: Vec<f64> = [1.0, 9.0, 3.0, 7.0, 5.0, 0.0].iter().map(|&x| m.push(x)).collect();
        // Windows: [1] [1,9] [1,9,3] [1,9,3,7] [9,3,7,5] [3,7,5,0]
        assert_eq!(out, [1.0, 5.0, 3.0, 5.0, 6.0, 4.0]);
        m.reset();
        assert_eq!(m.push(2.0), 2.0, "reset empties the window");
    }

    #[test]
    fn median_filters_probability_vectors_componentwise() {
        let mut m = MedianFilterN::new(3, 3);
        m.push(&[0.8, 0.1, 0.1]);
        m.push(&[0.1, 0.8, 0.1]);
        // A one-sample glitch towards class 2 is voted down by its neighbours.
        assert_eq!(m.push(&[0.7, 0.1, 0.2]), vec![0.7, 0.1, 0.1]);
        assert_eq!(m.push(&[0.1, 0.1, 0.8]), vec![0.1, 0.1, 0.2]);
    }

    #[test]
    fn batch_median_matches_the_stream_and_width_one_is_identity() {
        let x = [3.0f32, -2.0, 7.5, 7.5, 0.0, 1.0, 10.0, -4.0, 2.0];
        assert_eq!(median_filter(&x, 1), x);
        let mut m = MedianFilter::new(9);
        let streamed: Vec<f32> = x.iter().map(|&v| m.push(v as f64) as f32).collect();
        assert_eq!(median_filter(&x, 9), streamed);
        assert_eq!(median_filter(&x, 9)[8], 2.0, "median of all nine");
        assert_eq!(median_filter(&x, 2)[1..4], [0.5, 2.75, 7.5]);
    }
}
