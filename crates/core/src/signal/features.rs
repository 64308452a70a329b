//! EMG window features: the time-domain set of LibEMG (`libemg/feature_extractor.py`), plus its
//! TD-PSD and FFT-moment features, computed on one channel of one window.
//!
//! Definitions follow LibEMG's Python source formula by formula (its defaults included), and the
//! tests check them against the MATLAB reference values LibEMG itself is verified against. Where
//! LibEMG's Python and that reference disagree the item says which is kept: the reference's AR
//! estimator and cepstral recursion ([`Feature::Ar4`], [`Feature::Cc4`]), LibEMG's variance
//! ([`Feature::Var`]) and frequency axis ([`Feature::Mnf`]).
//!
//! Notation in the comments: `x` is the window of `N` samples, `d = diff(x)` (`N − 1` values),
//! `d2 = diff(d)`.

use std::f64::consts::PI;

use crate::vocab::CHANNELS;

/// Slope sign change counts a sample when `(xᵢ − xᵢ₋₁)(xᵢ − xᵢ₊₁) ≥` this (LibEMG's default:
/// any local extremum or flat step, no noise margin).
pub const SSC_THRESHOLD: f64 = 0.0;
/// Willison amplitude counts a step when `|dᵢ| >` this (LibEMG's default, in signal units: with
/// integer Myo data it counts every nonzero step).
pub const WAMP_THRESHOLD: f64 = 2e-3;
/// The order of the autoregressive model behind [`Feature::Ar4`] and [`Feature::Cc4`].
pub const AR_ORDER: usize = 4;
/// [`Feature::Mavslp`] splits the window into this many segments (LibEMG's default).
pub const MAVSLP_SEGMENTS: usize = 2;
/// The exponent of the temporal moment [`Feature::Tm`] (LibEMG's default).
pub const TM_ORDER: i32 = 3;
/// The exponent of the spectral moment [`Feature::Sm`] (LibEMG's default).
pub const SM_ORDER: i32 = 2;
/// The sampling rate the frequency features assume (LibEMG's default `fs`). Only the scale of
/// MNF, MDF and SM depends on it; give the real rate through [`Params`] for values in hertz.
pub const SAMPLING_RATE_HZ: f64 = 1000.0;

/// The tunable parameters of the features; [`Params::default`] is LibEMG's defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// See [`SSC_THRESHOLD`].
    pub ssc_threshold: f64,
    /// See [`WAMP_THRESHOLD`].
    pub wamp_threshold: f64,
    /// See [`SAMPLING_RATE_HZ`].
    pub sampling_rate_hz: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params { ssc_threshold: SSC_THRESHOLD, wamp_threshold: WAMP_THRESHOLD, sampling_rate_hz: SAMPLING_RATE_HZ }
    }
}

/// One EMG feature. Each gives [`Feature::values_per_channel`] values per channel and window.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Feature {
    /// Mean absolute value: `mean|x|`.
    Mav,
    /// Waveform length: `Σ|d|`.
    Wl,
    /// Zero crossings: steps from strictly positive to strictly negative or back (LibEMG counts
    /// `diff(sign x) = ±2`, so passing through an exact 0 is not a crossing; no threshold).
    Zc,
    /// Slope sign changes: `#{(xᵢ − xᵢ₋₁)(xᵢ − xᵢ₊₁) ≥ SSC_THRESHOLD}`.
    Ssc,
    /// Root mean square: `√mean(x²)`.
    Rms,
    /// Variance, population form: `mean((x − x̄)²)` (numpy's `var`, as LibEMG). The MATLAB
    /// reference omits the mean (`mean(x²)`, i.e. RMS²), which only agrees on zero-mean signals.
    Var,
    /// Integral of absolute value: `Σ|x|`.
    Iav,
    /// Willison amplitude: `#{|dᵢ| > WAMP_THRESHOLD}`.
    Wamp,
    /// Log detector, LibEMG's form: `exp(mean ln(|x| + 1))` (the `+ 1` keeps silent samples finite).
    Ld,
    /// Difference absolute standard deviation value: `√mean(d²)`, mean over the `N − 1` steps.
    Dasdv,
    /// Mean absolute value of the first difference: `mean|d|`.
    Mavfd,
    /// Mean square-root, LibEMG's form: `|mean √x|` with the complex square root, i.e.
    /// `hypot(mean √max(x, 0), mean √max(−x, 0))`.
    Msr,
    /// L-scale, the second L-moment: `2b₁ − b₀` with `b₀ = mean x` and
    /// `b₁ = (1/N) Σᵢ (i/(N−1)) x₍ᵢ₎` over the ascending order statistics, `i = 0..N`.
    Ls,
    /// Maximum fractal length: `log₁₀ Σ|d|`.
    Mfl,
    /// Skewness, biased (scipy's `skew`, MATLAB's `skewness`): `m₃ / m₂^1.5` of central moments.
    Skew,
    /// Kurtosis, biased Pearson form (not excess; `fisher=False`): `m₄ / m₂²`.
    Kurt,
    /// The 4 coefficients `a₁..a₄` of the prediction-error filter `1 + a₁z⁻¹ + … + a₄z⁻⁴` by the
    /// autocorrelation (Yule–Walker) method, as MATLAB's `lpc` in the reference. LibEMG's Python
    /// uses Burg's method (`librosa.lpc`) instead, about 1 % away in the median on the reference
    /// data (its own test exempts AR).
    Ar4,
    /// 4 cepstral coefficients from [`Feature::Ar4`]'s coefficients, by the recursion of the
    /// MATLAB reference (`c₁ = −a₁`, `cₚ = −aₚ − Σₗ₌₁ᵖ⁻¹ aₚ cₚ₋ₗ (1 − l/p)`, 1-based). LibEMG's
    /// Python port shifts `p` to 0-based inside `1 − l/p`, which moves `c₂..c₄` by a few percent
    /// (LibEMG's own test exempts CC); this follows the reference.
    Cc4,
    /// Mean absolute value slope: the differences between the MAVs of consecutive segments
    /// (`MAVSLP_SEGMENTS` segments of `round(N / segments)` samples), `segments − 1` values.
    Mavslp,
    /// Temporal moment of order `TM_ORDER`: `mean|x³|`.
    Tm,
    /// Maximum peak value: `max x` (signed, not `max|x|`).
    Mpk,
    /// Multiplication of peaks (LibEMG's MZP): `√(Σd² / N)`.
    Mzp,
    /// Peak average power: `m₀ / (m₄ / m₂)` with `m₀ = √Σx²`, `m₂ = √Σd²`, `m₄ = √Σd2²`.
    Pap,
    /// TD-PSD (Khushaba et al.) zero-order moment `g = ln m₀`. Every TD-PSD feature is
    /// `−2gh / (g² + h²)` with `h` the same quantity of `ln(x² + ε)`, so it lies in [−1, 1]; the
    /// moments `m₀, m₂, m₄` are those of `x`, `d`, `d2` after LibEMG's `m^0.1 / 0.1` transform.
    M0,
    /// TD-PSD second-order moment, `g = ln|m₀ − m₂|` (combined as for [`Feature::M0`]).
    M2,
    /// TD-PSD fourth-order moment, `g = ln|m₀ − m₄|` (combined as for [`Feature::M0`]).
    M4,
    /// TD-PSD sparseness, `g = ln|√|(m₀ − m₂)(m₀ − m₄)| / m₀|` (combined as for [`Feature::M0`]).
    Sparsi,
    /// TD-PSD irregularity factor, `g = ln|m₂ / √(m₀m₄)|` (combined as for [`Feature::M0`]).
    Irf,
    /// TD-PSD waveform length factor, `g = ln √(Σ|d| / Σ|d2|)` (combined as for [`Feature::M0`]).
    Wlf,
    /// Mean power of the one-sided spectrum `P = |FFT(x, nfft) / N|²`, bins `0..nfft/2`, `nfft`
    /// the next power of two ≥ `N`: `Σ P / (nfft/2)`.
    Mnp,
    /// Mean frequency: `Σ f P / Σ P` over the one-sided spectrum, bin `k` at `k·fs/nfft` (as LibEMG;
    /// the MATLAB reference puts it at `k·(fs/2)/(nfft/2 − 1)`, 0.8 % higher).
    Mnf,
    /// Median frequency: the first bin where the cumulative power passes half the total, in hertz.
    Mdf,
    /// Spectral moment of order `SM_ORDER`: `Σ P f²`.
    Sm,
}

impl Feature {
    /// Every feature, in the order of this enum.
    pub const ALL: [Feature; 33] = {
        use Feature::*;
        [
            Mav, Wl, Zc, Ssc, Rms, Var, Iav, Wamp, Ld, Dasdv, Mavfd, Msr, Ls, Mfl, Skew, Kurt, Ar4, Cc4, Mavslp, Tm,
            Mpk, Mzp, Pap, M0, M2, M4, Sparsi, Irf, Wlf, Mnp, Mnf, Mdf, Sm,
        ]
    };

    /// LibEMG's abbreviation (`"MAV"`, …; `"AR4"` and `"CC4"` name the order).
    pub fn name(self) -> &'static str {
        use Feature::*;
        match self {
            Mav => "MAV",
            Wl => "WL",
            Zc => "ZC",
            Ssc => "SSC",
            Rms => "RMS",
            Var => "VAR",
            Iav => "IAV",
            Wamp => "WAMP",
            Ld => "LD",
            Dasdv => "DASDV",
            Mavfd => "MAVFD",
            Msr => "MSR",
            Ls => "LS",
            Mfl => "MFL",
            Skew => "SKEW",
            Kurt => "KURT",
            Ar4 => "AR4",
            Cc4 => "CC4",
            Mavslp => "MAVSLP",
            Tm => "TM",
            Mpk => "MPK",
            Mzp => "MZP",
            Pap => "PAP",
            M0 => "M0",
            M2 => "M2",
            M4 => "M4",
            Sparsi => "SPARSI",
            Irf => "IRF",
            Wlf => "WLF",
            Mnp => "MNP",
            Mnf => "MNF",
            Mdf => "MDF",
            Sm => "SM",
        }
    }

    /// The feature [`Feature::name`] names, if any (exact, upper case).
    pub fn from_name(name: &str) -> Option<Feature> {
        Feature::ALL.into_iter().find(|f| f.name() == name)
    }

    /// How many values the feature gives per channel and window.
    pub fn values_per_channel(self) -> usize {
        match self {
            Feature::Ar4 | Feature::Cc4 => AR_ORDER,
            Feature::Mavslp => MAVSLP_SEGMENTS - 1,
            _ => 1,
        }
    }
}

/// The length of the vector [`extract`] gives for these features.
pub fn extracted_len(features: &[Feature]) -> usize {
    features.iter().map(|f| f.values_per_channel()).sum::<usize>() * CHANNELS
}

/// The feature on one channel's window, with LibEMG's default parameters.
///
/// Gives [`Feature::values_per_channel`] values. Where a feature is undefined on the window (a
/// constant window's skewness, a window shorter than the feature's differences or AR model) the
/// values are NaN or infinite, as in LibEMG.
pub fn compute(feature: Feature, window: &[f64]) -> Vec<f64> {
    compute_with(feature, window, &Params::default())
}

/// [`compute`] with explicit parameters.
pub fn compute_with(feature: Feature, window: &[f64], params: &Params) -> Vec<f64> {
    match feature {
        Feature::Ar4 => ar(window, AR_ORDER),
        Feature::Cc4 => cepstrum_from_ar(&ar(window, AR_ORDER)),
        Feature::Mavslp => mav_slopes(window, MAVSLP_SEGMENTS),
        single => vec![single_value(single, window, params)],
    }
}

/// The features with one value per channel.
fn single_value(feature: Feature, x: &[f64], params: &Params) -> f64 {
    use Feature::*;
    match feature {
        Mav => mean_by(x, f64::abs),
        Wl => waveform_length(x),
        Zc => count(x.windows(2), |w| w[0] * w[1] < 0.0),
        Ssc => count(x.windows(3), |w| (w[1] - w[0]) * (w[1] - w[2]) >= params.ssc_threshold),
        Rms => mean_by(x, |v| v * v).sqrt(),
        Var => variance(x),
        Iav => x.iter().map(|v| v.abs()).sum(),
        Wamp => count(x.windows(2), |w| (w[1] - w[0]).abs() > params.wamp_threshold),
        Ld => mean_by(x, |v| (v.abs() + 1.0).ln()).exp(),
        Dasdv => mean_by(&diff(x), |v| v * v).sqrt(),
        Mavfd => mean_by(&diff(x), f64::abs),
        Msr => mean_by(x, |v| v.max(0.0).sqrt()).hypot(mean_by(x, |v| (-v).max(0.0).sqrt())),
        Ls => l_scale(x),
        Mfl => waveform_length(x).log10(),
        Skew => central_moment(x, 3) / central_moment(x, 2).powf(1.5),
        Kurt => central_moment(x, 4) / central_moment(x, 2).powi(2),
        Tm => mean_by(x, |v| v.powi(TM_ORDER).abs()),
        Mpk => x.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        Mzp => (sum_of_squares(&diff(x)) / x.len() as f64).sqrt(),
        Pap => peak_average_power(x),
        M0 | M2 | M4 | Sparsi | Irf | Wlf => td_psd(feature, x),
        Mnp | Mnf | Mdf | Sm => spectral(feature, x, params.sampling_rate_hz),
        Ar4 | Cc4 | Mavslp => unreachable!("{} gives several values", feature.name()),
    }
}

/// The feature vector of a multi-channel window, with LibEMG's default parameters.
///
/// Order: feature-major, then channel, then coefficient: for `[Mav, Ar4]` it is MAV of channels
/// 0..8, then a₁..a₄ of channel 0, a₁..a₄ of channel 1, …. Within a feature this is LibEMG's (and
/// its MATLAB reference's) column order. Its length is [`extracted_len`].
pub fn extract(features: &[Feature], window: &[[f32; CHANNELS]]) -> Vec<f64> {
    extract_with(features, window, &Params::default())
}

/// [`extract`] with explicit parameters.
pub fn extract_with(features: &[Feature], window: &[[f32; CHANNELS]], params: &Params) -> Vec<f64> {
    let channels: Vec<Vec<f64>> =
        (0..CHANNELS).map(|ch| window.iter().map(|sample| f64::from(sample[ch])).collect()).collect();
    let mut out = Vec::with_capacity(extracted_len(features));
    for &feature in features {
        for channel in &channels {
            out.extend(compute_with(feature, channel, params));
        }
    }
    out
}

fn diff(x: &[f64]) -> Vec<f64> {
    x.windows(2).map(|w| w[1] - w[0]).collect()
}

fn mean_by(x: &[f64], f: impl Fn(f64) -> f64) -> f64 {
    x.iter().map(|&v| f(v)).sum::<f64>() / x.len() as f64
}

fn count<'a>(items: impl Iterator<Item = &'a [f64]>, pred: impl Fn(&[f64]) -> bool) -> f64 {
    items.filter(|w| pred(w)).count() as f64
}

fn sum_of_squares(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum()
}

fn waveform_length(x: &[f64]) -> f64 {
    x.windows(2).map(|w| (w[1] - w[0]).abs()).sum()
}

fn central_moment(x: &[f64], order: i32) -> f64 {
    let m = mean_by(x, |v| v);
    mean_by(x, |v| (v - m).powi(order))
}

fn variance(x: &[f64]) -> f64 {
    central_moment(x, 2)
}

/// `2b₁ − b₀`: the unbiased probability-weighted-moment estimate of the second L-moment
/// (Hosking 1990), which LibEMG's `__lmom(x, 2)` computes.
fn l_scale(x: &[f64]) -> f64 {
    let mut sorted = x.to_vec();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len() as f64;
    let b0 = sorted.iter().sum::<f64>() / n;
    let b1 = sorted.iter().enumerate().map(|(i, v)| i as f64 / (n - 1.0) * v).sum::<f64>() / n;
    2.0 * b1 - b0
}

fn peak_average_power(x: &[f64]) -> f64 {
    let d = diff(x);
    let (m0, m2, m4) = (sum_of_squares(x).sqrt(), sum_of_squares(&d).sqrt(), sum_of_squares(&diff(&d)).sqrt());
    m0 / (m4 / m2)
}

/// MAV of each of `segments` consecutive segments of `round(N / segments)` samples (Python's
/// rounding and slicing: ties to even, the last segment clipped at the window's end), and the
/// `segments − 1` differences between neighbours.
fn mav_slopes(x: &[f64], segments: usize) -> Vec<f64> {
    let m = (x.len() as f64 / segments as f64).round_ties_even() as usize;
    let segment = |i: usize| &x[(i * m).min(x.len())..((i + 1) * m).min(x.len())];
    let mavs: Vec<f64> = (0..segments).map(|i| mean_by(segment(i), f64::abs)).collect();
    mavs.windows(2).map(|w| w[1] - w[0]).collect()
}

/// The prediction-error filter `1 + a₁z⁻¹ + … + aₚz⁻ᵖ` of the window by the autocorrelation
/// (Yule–Walker) method, as MATLAB's `lpc`: the biased autocorrelation of the raw window (no mean
/// removal, no taper) solved by [`levinson`]. Returns `a₁..aₚ`; NaN when the window has fewer than
/// `order + 1` samples or is all zeros.
fn ar(x: &[f64], order: usize) -> Vec<f64> {
    if x.len() < order + 1 {
        return vec![f64::NAN; order];
    }
    let r: Vec<f64> = (0..=order).map(|lag| x[lag..].iter().zip(x).map(|(a, b)| a * b).sum()).collect();
    levinson(&r)
}

/// The Levinson–Durbin recursion: the prediction-error filter `a₁..aₚ` whose normal equations
/// have the autocorrelation `r₀..rₚ` (the normalisation of `r` does not matter).
fn levinson(r: &[f64]) -> Vec<f64> {
    let order = r.len() - 1;
    let mut a = vec![0.0; order + 1];
    a[0] = 1.0;
    let mut error = r[0];
    for i in 1..=order {
        // Reflection coefficient of order i, then the order-update aⱼ += k·aᵢ₋ⱼ.
        let k = -(0..i).map(|j| a[j] * r[i - j]).sum::<f64>() / error;
        let prev = a.clone();
        for j in 1..=i {
            a[j] = prev[j] + k * prev[i - j];
        }
        error *= 1.0 - k * k;
    }
    a.split_off(1)
}

/// The MATLAB reference's LPC-to-cepstrum recursion (1-based `p`):
/// `c₁ = −a₁`, `cₚ = −aₚ − Σₗ₌₁ᵖ⁻¹ aₚ cₚ₋ₗ (1 − l/p)`.
fn cepstrum_from_ar(a: &[f64]) -> Vec<f64> {
    let mut c = vec![0.0; a.len()];
    for p in 0..a.len() {
        // `p` is 0-based here, `p + 1` the reference's index.
        let weight = |l: usize| 1.0 - l as f64 / (p + 1) as f64;
        let history: f64 = (1..=p).map(|l| a[p] * c[p - l] * weight(l)).sum();
        c[p] = -a[p] - history;
    }
    c
}

/// The three spectral moments of TD-PSD as LibEMG computes them, each passed through the
/// `m^0.1 / 0.1` power transform: `m₀ = √Σx² / (N − 1)`, `m₂ = √(Σd² / (N − 1))`,
/// `m₄ = √(Σd2² / (N − 1))`.
struct PsdMoments {
    m0: f64,
    m2: f64,
    m4: f64,
}

impl PsdMoments {
    fn of(x: &[f64]) -> Self {
        let scale = (x.len() - 1) as f64;
        let d = diff(x);
        let shrink = |m: f64| m.powf(0.1) / 0.1;
        PsdMoments {
            m0: shrink(sum_of_squares(x).sqrt() / scale),
            m2: shrink((sum_of_squares(&d) / scale).sqrt()),
            m4: shrink((sum_of_squares(&diff(&d)) / scale).sqrt()),
        }
    }
}

/// TD-PSD features (Khushaba et al. 2017, LibEMG's form): the log-feature `g` of the window and
/// of its nonlinear map `ln(x² + ε)` are combined as the cosine-similarity-like
/// `−2 g(x) g(ln(x² + ε)) / (g(x)² + g(ln(x² + ε))²)`, which lies in [−1, 1].
fn td_psd(feature: Feature, x: &[f64]) -> f64 {
    let raw = td_psd_log_feature(feature, x);
    let mapped: Vec<f64> = x.iter().map(|v| (v * v + f64::EPSILON).ln()).collect();
    let nonlinear = td_psd_log_feature(feature, &mapped);
    -2.0 * raw * nonlinear / (raw * raw + nonlinear * nonlinear)
}

fn td_psd_log_feature(feature: Feature, x: &[f64]) -> f64 {
    let PsdMoments { m0, m2, m4 } = PsdMoments::of(x);
    let value = match feature {
        Feature::M0 => m0,
        Feature::M2 => m0 - m2,
        Feature::M4 => m0 - m4,
        Feature::Sparsi => ((m0 - m2) * (m0 - m4)).abs().sqrt() / m0,
        Feature::Irf => m2 / (m0 * m4).sqrt(),
        Feature::Wlf => (waveform_length(x) / waveform_length(&diff(x))).sqrt(),
        _ => unreachable!("{} is not a TD-PSD feature", feature.name()),
    };
    value.abs().ln()
}

/// LibEMG's one-sided power spectrum: `P = |FFT(x, nfft) / N|²` for bins `0..nfft/2`, where `nfft`
/// is the next power of two at or above `N` (zero-padded), bin `k` at `k·fs/nfft` (the MATLAB
/// reference spreads the bins over `linspace(0, fs/2, nfft/2)` instead, 0.8 % higher).
fn half_power_spectrum(x: &[f64]) -> Vec<f64> {
    let nfft = x.len().next_power_of_two();
    let n = x.len() as f64;
    let mut re: Vec<f64> = x.iter().copied().chain(std::iter::repeat(0.0)).take(nfft).collect();
    let mut im = vec![0.0; nfft];
    fft(&mut re, &mut im);
    (0..nfft / 2).map(|k| (re[k] * re[k] + im[k] * im[k]) / (n * n)).collect()
}

/// In-place iterative radix-2 FFT (`e^{−2πi kt/n}`), `n` a power of two. Twiddles are computed
/// from `(k·t) mod n` directly rather than by repeated multiplication, so the phase stays exact.
fn fft(re: &mut [f64], im: &mut [f64]) {
    let n = re.len();
    debug_assert!(n.is_power_of_two() && im.len() == n);
    let bits = n.trailing_zeros();
    for i in 0..n {
        let j = if bits == 0 { 0 } else { i.reverse_bits() >> (usize::BITS - bits) };
        if j > i {
            re.swap(i, j);
            im.swap(i, j);
        }
    }
    let mut len = 2;
    while len <= n {
        let half = len / 2;
        for k in 0..half {
            let angle = -2.0 * PI * (k * (n / len)) as f64 / n as f64;
            let (w_im, w_re) = angle.sin_cos();
            for start in (0..n).step_by(len) {
                let (a, b) = (start + k, start + k + half);
                let t_re = re[b] * w_re - im[b] * w_im;
                let t_im = re[b] * w_im + im[b] * w_re;
                re[b] = re[a] - t_re;
                im[b] = im[a] - t_im;
                re[a] += t_re;
                im[a] += t_im;
            }
        }
        len *= 2;
    }
}

fn spectral(feature: Feature, x: &[f64], fs: f64) -> f64 {
    let power = half_power_spectrum(x);
    let bins = power.len() as f64;
    // Bin k of the `nfft = 2·bins` point FFT lies at k·fs/nfft.
    let freq = |k: usize| k as f64 * fs / (2.0 * bins);
    let total: f64 = power.iter().sum();
    match feature {
        Feature::Mnp => total / bins,
        Feature::Mnf => power.iter().enumerate().map(|(k, p)| p * freq(k)).sum::<f64>() / total,
        Feature::Sm => power.iter().enumerate().map(|(k, p)| p * freq(k).powi(SM_ORDER)).sum(),
        Feature::Mdf => {
            let mut cumulative = 0.0;
            let median_bin = power.iter().position(|p| {
                cumulative += p;
                cumulative > total / 2.0
            });
            median_bin.map_or(f64::NAN, |k| (fs / 2.0) * k as f64 / bins)
        }
        _ => unreachable!("{} is not a spectral feature", feature.name()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signal::window::windowed;

    fn one(feature: Feature, x: &[f64]) -> f64 {
        let values = compute(feature, x);
        assert_eq!(values.len(), 1, "{}", feature.name());
        values[0]
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9 * b.abs().max(1.0)
    }

    #[test]
    fn counts_zero_crossings_between_strict_signs_only() {
        assert_eq!(one(Feature::Zc, &[1.0, -1.0, 1.0, -1.0]), 3.0);
        assert_eq!(one(Feature::Zc, &[1.0, 0.0, -1.0]), 0.0, "through an exact zero: LibEMG's sign-diff rule");
        assert_eq!(one(Feature::Zc, &[2.0, 3.0, 0.5]), 0.0);
    }

    #[test]
    fn waveform_length_of_a_ramp_is_its_rise() {
        let ramp: Vec<f64> = (0..10).map(f64::from).collect();
        assert_eq!(one(Feature::Wl, &ramp), 9.0);
        assert!(close(one(Feature::Mfl, &ramp), 9f64.log10()));
        assert_eq!(one(Feature::Mavfd, &ramp), 1.0);
        assert_eq!(one(Feature::Dasdv, &ramp), 1.0);
        assert_eq!(one(Feature::Ssc, &ramp), 0.0, "a ramp never turns");
    }

    #[test]
    fn slope_sign_changes_count_every_turn_and_flat_step() {
        assert_eq!(one(Feature::Ssc, &[0.0, 1.0, 0.0, 1.0, 0.0]), 3.0);
        assert_eq!(one(Feature::Ssc, &[0.0, 1.0, 1.0, 2.0]), 2.0, "product 0 ≥ threshold 0");
    }

    #[test]
    fn willison_amplitude_counts_steps_above_the_threshold() {
        assert_eq!(one(Feature::Wamp, &[0.0, 0.001, 0.1, 0.1, -0.1]), 2.0);
        let strict = Params { wamp_threshold: 0.15, ..Params::default() };
        assert_eq!(compute_with(Feature::Wamp, &[0.0, 0.001, 0.1, 0.1, -0.1], &strict), [1.0]);
    }

    #[test]
    fn amplitude_features_of_a_two_sample_window() {
        let x = [3.0, -4.0];
        assert_eq!(one(Feature::Mav, &x), 3.5);
        assert_eq!(one(Feature::Iav, &x), 7.0);
        assert!(close(one(Feature::Rms, &x), 12.5f64.sqrt()));
        assert_eq!(one(Feature::Var, &x), 12.25, "about the mean −0.5, divided by N");
        assert_eq!(one(Feature::Mpk, &x), 3.0);
        assert!(close(one(Feature::Tm, &x), (27.0 + 64.0) / 2.0));
        assert!(close(one(Feature::Ld, &x), (4f64.ln() / 2.0 + 5f64.ln() / 2.0).exp()));
        assert_eq!(one(Feature::Ld, &[0.0; 5]), 1.0, "silence stays finite");
    }

    #[test]
    fn mean_square_root_takes_negative_samples_as_imaginary() {
        // √4 = 2, √−9 = 3i: |mean| = |1 + 1.5i|.
        assert!(close(one(Feature::Msr, &[4.0, -9.0]), (1.0f64 + 2.25).sqrt()));
    }

    #[test]
    fn l_scale_is_half_the_mean_pairwise_difference() {
        // Pairs of 1..4 differ by 1,2,3,1,2,1: mean 10/6, half of it 5/6.
        assert!(close(one(Feature::Ls, &[4.0, 1.0, 3.0, 2.0]), 5.0 / 6.0));
    }

    #[test]
    fn shape_statistics_of_symmetric_windows() {
        assert!(close(one(Feature::Skew, &[-1.0, 0.0, 1.0]), 0.0));
        assert!(close(one(Feature::Kurt, &[-1.0, 1.0]), 1.0), "Pearson kurtosis, not excess");
        assert!(one(Feature::Skew, &[2.0; 4]).is_nan(), "undefined on a constant window");
    }

    #[test]
    fn mav_slope_is_the_rise_between_halves() {
        assert_eq!(compute(Feature::Mavslp, &[1.0, -1.0, 3.0, -5.0]), [3.0]);
        // round(5/2) = 2 (ties to even): segments [1, 1] and [1, 4], the last sample left out.
        assert_eq!(compute(Feature::Mavslp, &[1.0, 1.0, 1.0, 4.0, 4.0]), [1.5]);
    }

    #[test]
    fn levinson_solves_an_ar1_autocorrelation() {
        // rₖ = ρᵏ is the autocorrelation of xₙ = ρxₙ₋₁ + eₙ: filter 1 − ρz⁻¹, nothing beyond.
        let a = levinson(&[1.0, 0.5, 0.25, 0.125, 0.0625]);
        assert!(a.iter().zip([-0.5, 0.0, 0.0, 0.0]).all(|(got, want)| close(*got, want)), "{a:?}");
    }

    #[test]
    fn ar_uses_the_biased_autocorrelation_of_the_raw_window() {
        // [1, 2]: r₀ = 5, r₁ = 2 (no mean removed), so a₁ = −r₁/r₀.
        assert!(close(ar(&[1.0, 2.0], 1)[0], -0.4));
        assert!(compute(Feature::Ar4, &[1.0, 2.0, 3.0]).iter().all(|v| v.is_nan()), "too short for order 4");
    }

    #[test]
    fn cepstrum_follows_the_reference_recursion() {
        // LibEMG's MATLAB reference, window 0, channel 0: AR → CC.
        let a = [0.075645, -0.11391, -0.098309, -0.1285];
        let c = cepstrum_from_ar(&a);
        for (got, want) in c.iter().zip([-0.075645, 0.10961, 0.10301, 0.14304]) {
            assert!((got - want).abs() < 2e-5, "{c:?}");
        }
    }

    #[test]
    fn the_fft_matches_a_direct_dft() {
        let x: Vec<f64> = (0..200).map(|t| ((t * 37 % 101) as f64 - 50.0) * 0.7 + (t as f64 * 0.3).sin()).collect();
        let nfft = 256;
        let direct: Vec<f64> = (0..nfft / 2)
            .map(|k| {
                let (re, im) = x.iter().enumerate().fold((0.0, 0.0), |(re, im), (t, v)| {
                    let angle = -2.0 * PI * ((k * t) % nfft) as f64 / nfft as f64;
                    (re + v * angle.cos(), im + v * angle.sin())
                });
                (re * re + im * im) / (200.0 * 200.0)
            })
            .collect();
        let fast = half_power_spectrum(&x);
        assert_eq!(fast.len(), direct.len());
        for (a, b) in fast.iter().zip(&direct) {
            assert!((a - b).abs() <= 1e-9 * b.abs().max(1e-9), "{a} vs {b}");
        }
    }

    #[test]
    fn spectrum_of_a_bin_centred_tone() {
        // A tone on bin 32 of 256 at fs = 1000: all its one-sided power at 125 Hz.
        let x: Vec<f64> = (0..256).map(|t| (2.0 * PI * 32.0 * t as f64 / 256.0).cos()).collect();
        assert!(close(one(Feature::Mnf, &x), 125.0));
        assert_eq!(one(Feature::Mdf, &x), 125.0);
        assert!(close(one(Feature::Mnp, &x), 0.25 / 128.0), "|½|² in one bin of 128");
        assert!(close(one(Feature::Sm, &x), 0.25 * 125.0 * 125.0));
        let slow = Params { sampling_rate_hz: 100.0, ..Params::default() };
        assert!(close(compute_with(Feature::Mnf, &x, &slow)[0], 12.5), "frequencies scale with fs");
    }

    #[test]
    fn names_round_trip_and_are_unique() {
        for f in Feature::ALL {
            assert_eq!(Feature::from_name(f.name()), Some(f));
        }
        assert_eq!(Feature::from_name("mav"), None);
        assert_eq!(Feature::Ar4.values_per_channel(), 4);
        assert_eq!(Feature::Cc4.values_per_channel(), 4);
        assert_eq!(Feature::Mav.values_per_channel(), 1);
    }

    #[test]
    fn extract_is_feature_major_then_channel_then_coefficient() {
        // Channel c holds (c, −c): MAV = c, IAV = 2c.
        let window: Vec<[f32; CHANNELS]> =
            vec![std::array::from_fn(|c| c as f32), std::array::from_fn(|c| -(c as f32))];
        let v = extract(&[Feature::Mav, Feature::Iav], &window);
        let want: Vec<f64> = (0..CHANNELS).map(|c| c as f64).chain((0..CHANNELS).map(|c| 2.0 * c as f64)).collect();
        assert_eq!(v, want);

        let long: Vec<[f32; CHANNELS]> =
            (0..50).map(|t| std::array::from_fn(|c| ((t * (c + 1)) % 7) as f32 - 3.0)).collect();
        let features = [Feature::Mav, Feature::Ar4, Feature::Zc];
        let v = extract(&features, &long);
        assert_eq!(v.len(), extracted_len(&features));
        assert_eq!(v.len(), (1 + 4 + 1) * CHANNELS);
        let channel3: Vec<f64> = long.iter().map(|s| f64::from(s[3])).collect();
        assert_eq!(&v[CHANNELS + 3 * 4..CHANNELS + 4 * 4], compute(Feature::Ar4, &channel3).as_slice());
    }

    // ---- LibEMG's MATLAB reference values ----

    /// The windows LibEMG's `get_feature_values.m` used.
    const LENGTH: usize = 200;
    const INCREMENT: usize = 25;

    /// The file name LibEMG's MATLAB script wrote the feature under.
    fn matlab_name(feature: Feature) -> &'static str {
        match feature {
            Feature::Ar4 => "AR",
            Feature::Cc4 => "CC",
            f => f.name(),
        }
    }

    fn read_csv(path: &std::path::Path) -> Vec<Vec<f64>> {
        let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        text.lines()
            .filter(|line| !line.trim().is_empty())
            .map(|line| {
                line.split(',')
                    .map(|v| v.trim().parse().unwrap_or_else(|e| panic!("{}: {v:?}: {e}", path.display())))
                    .collect()
            })
            .collect()
    }

    /// `|a − b| / max(|b|, 1e-9)`, an absolute difference under 1e-9 counting as none (both ≈ 0).
    fn relative_difference(ours: f64, reference: f64) -> f64 {
        let d = (ours - reference).abs();
        if d < 1e-9 || (ours.is_nan() && reference.is_nan()) {
            0.0
        } else if d.is_nan() {
            f64::INFINITY
        } else {
            d / reference.abs().max(1e-9)
        }
    }

    fn median(sorted: &[f64]) -> f64 {
        let n = sorted.len();
        if n % 2 == 1 { sorted[n / 2] } else { (sorted[n / 2 - 1] + sorted[n / 2]) / 2.0 }
    }

    /// The MATLAB reference puts spectral bin `k` of `B = nfft/2` at `k·(fs/2)/(B − 1)`
    /// (`linspace(0, fs/2, B)`), LibEMG and this module at `k·(fs/2)/B`: the factor that takes the
    /// reference's frequency features onto this axis, 1 for the rest.
    fn reference_axis_factor(feature: Feature) -> f64 {
        let bins = LENGTH.next_power_of_two() as f64 / 2.0;
        let per_hertz = (bins - 1.0) / bins;
        match feature {
            Feature::Mnf | Feature::Mdf => per_hertz,
            Feature::Sm => per_hertz.powi(SM_ORDER),
            _ => 1.0,
        }
    }

    fn sorted_differences(ours: &[Vec<f64>], reference: &[Vec<f64>], factor: f64) -> Vec<f64> {
        let mut diffs: Vec<f64> = ours
            .iter()
            .zip(reference)
            .flat_map(|(o, r)| o.iter().zip(r).map(move |(&a, &b)| relative_difference(a, b * factor)))
            .collect();
        diffs.sort_by(f64::total_cmp);
        diffs
    }

    #[test]
    fn matches_libemg_matlab_reference_values() {
        let Some(data_path) = crate::files::shared_data("libemg-features/emg_data_myo.csv") else { return };
        let reference_dir = data_path.parent().expect("a folder").to_path_buf();
        let samples: Vec<[f32; CHANNELS]> =
            read_csv(&data_path).iter().map(|row| std::array::from_fn(|c| row[c] as f32)).collect();
        let mut failures = Vec::new();
        println!("{:<8} {:>11} {:>11}  {:<14} note", "feature", "median rel", "max rel", "windows×values");
        // Every feature here has a MATLAB file; LibEMG's other files (SAMPEN, FUZZYEN, the
        // cross-channel RMS/WL phasors) are features this module does not implement.
        for feature in Feature::ALL {
            let reference = read_csv(&reference_dir.join(format!("matlab_{}.csv", matlab_name(feature))));
            let ours: Vec<Vec<f64>> = windowed(&samples, LENGTH, INCREMENT).map(|w| extract(&[feature], w)).collect();
            assert_eq!(ours.len(), reference.len(), "{}: window count", feature.name());
            assert!(
                ours.iter().zip(&reference).all(|(o, r)| o.len() == r.len()),
                "{}: values per window",
                feature.name()
            );
            let factor = reference_axis_factor(feature);
            let diffs = sorted_differences(&ours, &reference, factor);
            let (med, max) = (median(&diffs), diffs[diffs.len() - 1]);
            let note = if factor != 1.0 {
                let raw = sorted_differences(&ours, &reference, 1.0);
                format!("reference ×{factor:.5} onto fs·k/nfft (unconverted: median {:.3e})", median(&raw))
            } else if feature == Feature::Var {
                // The reference's VAR is mean(x²): check that against our RMS².
                let rms_squared: Vec<Vec<f64>> = windowed(&samples, LENGTH, INCREMENT)
                    .map(|w| extract(&[Feature::Rms], w).iter().map(|v| v * v).collect())
                    .collect();
                let raw = sorted_differences(&rms_squared, &reference, 1.0);
                format!("mean(x − x̄)²; the reference is mean(x²): RMS² vs it, max {:.3e}", raw[raw.len() - 1])
            } else {
                String::new()
            };
            let shape = format!("{}×{}", ours.len(), ours[0].len());
            println!("{:<8} {med:>11.3e} {max:>11.3e}  {shape:<14} {note}", feature.name());
            // NaN fails too.
            if med.partial_cmp(&0.01).is_none_or(|o| o == std::cmp::Ordering::Greater) {
                failures.push(feature.name());
            }
        }
        assert!(failures.is_empty(), "median relative difference above 1 %: {failures:?}");
    }
}
