//! The statistics every layer reports with: means, sample standard deviations, and the
//! thesis's significance test. Low in the module graph, so models, experiments and trials share it.

mod rank_sum;

pub use rank_sum::{RankSum, normal_cdf, rank_sum_greater, rank_sum_less};

/// Two independent standard normal values (Box–Muller; `1 − u` keeps the logarithm finite).
pub fn normal_pair(rng: &mut rand_chacha::ChaCha8Rng) -> [f64; 2] {
    use rand::RngExt;
    let u: f64 = rng.random();
    let v: f64 = rng.random();
    let r = (-2.0 * (1.0 - u).ln()).sqrt();
    let (sin, cos) = (std::f64::consts::TAU * v).sin_cos();
    [r * cos, r * sin]
}

/// One standard normal value (the first of [`normal_pair`]'s).
pub fn standard_normal(rng: &mut rand_chacha::ChaCha8Rng) -> f64 {
    normal_pair(rng)[0]
}

pub fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// The sample standard deviation (n − 1); 0 for fewer than two values.
pub fn sd(v: &[f64]) -> f64 {
    let m = mean(v);
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len().saturating_sub(1)).max(1) as f64).sqrt()
}

/// Mean and sample standard deviation.
pub fn mean_sd(values: impl IntoIterator<Item = f64>) -> (f64, f64) {
    let v: Vec<f64> = values.into_iter().collect();
    (mean(&v), sd(&v))
}

/// The Wilson score interval of a proportion at 95 % (`successes` of `trials`): the range a
/// table sets beside a rate measured on few trials, never outside 0–1; (0, 1) without trials.
pub fn wilson95(successes: usize, trials: usize) -> (f64, f64) {
    if trials == 0 {
        return (0.0, 1.0);
    }
    let (n, z) = (trials as f64, 1.959_963_984_540_054);
    let p = successes.min(trials) as f64 / n;
    let denominator = 1.0 + z * z / n;
    let centre = (p + z * z / (2.0 * n)) / denominator;
    let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / denominator;
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// The chance of `k` or more successes in `n` trials that each succeed with probability `p`
/// (the binomial's upper tail, exact): how surprising `k` right answers are if the method only
/// guessed. 1 for `k` = 0; 0 for `k` > `n`.
pub fn binomial_at_least(k: usize, n: usize, p: f64) -> f64 {
    if k == 0 {
        return 1.0;
    }
    let p = p.clamp(0.0, 1.0);
    (k..=n)
        .map(|i| {
            // C(n, i) pᶦ (1 − p)ⁿ⁻ᶦ in logarithms, so large n neither overflows nor underflows early.
            let ln_choose: f64 = (0..i).map(|j| ((n - j) as f64).ln() - ((j + 1) as f64).ln()).sum();
            (ln_choose + i as f64 * p.ln() + (n - i) as f64 * (1.0 - p).ln()).exp()
        })
        .sum::<f64>()
        .min(1.0)
}

/// The one-sided exact sign test that the first of each pair tends to be greater: the chance
/// of as many positive differences as seen, or more, if each were a coin toss. Ties are
/// dropped, as the sign test drops them; `None` when every pair ties.
pub fn sign_test_greater(pairs: impl IntoIterator<Item = (f64, f64)>) -> Option<f64> {
    let (mut above, mut untied) = (0, 0);
    for (a, b) in pairs {
        if a != b {
            untied += 1;
            above += usize::from(a > b);
        }
    }
    (untied > 0).then(|| binomial_at_least(above, untied, 0.5))
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_binomial_tail_and_the_sign_test_match_their_exact_values() {
        use super::{binomial_at_least, sign_test_greater};
        // 5 of 5 heads: 1/32; 8 of 10: (45 + 10 + 1)/1024; 5 of 10 at p = 0.1 (scipy's binom.sf(4, 10, 0.1)).
        assert!((binomial_at_least(5, 5, 0.5) - 1.0 / 32.0).abs() < 1e-12);
        assert!((binomial_at_least(8, 10, 0.5) - 56.0 / 1024.0).abs() < 1e-12);
        assert!((binomial_at_least(5, 10, 0.1) - 0.001_634_937_6).abs() < 1e-9);
        assert_eq!(binomial_at_least(0, 7, 0.3), 1.0);
        assert_eq!(binomial_at_least(8, 7, 0.3), 0.0);
        assert!((binomial_at_least(900, 1000, 0.5)).abs() < 1e-100, "no overflow at large n");
        let pairs = [(0.8, 0.7), (0.6, 0.6), (0.9, 0.5), (0.4, 0.3)];
        assert!((sign_test_greater(pairs).unwrap() - 1.0 / 8.0).abs() < 1e-12, "the tie is dropped");
        assert!((sign_test_greater([(0.1, 0.2), (0.3, 0.4)]).unwrap() - 1.0).abs() < 1e-12);
        assert_eq!(sign_test_greater([(0.5, 0.5)]), None);
    }

    #[test]
    fn the_wilson_interval_matches_its_published_values_and_stays_within_0_to_1() {
        // Newcombe (1998), table I: 81 of 263 gives 0.2553–0.3662; 0 of 10, 0–0.2775.
        let (lo, hi) = super::wilson95(81, 263);
        assert!((lo - 0.2553).abs() < 5e-4 && (hi - 0.3662).abs() < 5e-4, "{lo} {hi}");
        let (lo, hi) = super::wilson95(0, 10);
        assert!(lo == 0.0 && (hi - 0.2775).abs() < 5e-4, "{hi}");
        let (lo, hi) = super::wilson95(2, 2);
        assert!(hi == 1.0 && (lo - 0.3424).abs() < 5e-4, "{lo}");
        assert_eq!(super::wilson95(0, 0), (0.0, 1.0));
    }

    use super::*;

    #[test]
    fn mean_and_sample_sd_as_numpy_with_ddof_1() {
        let (m, s) = mean_sd([2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
        assert_eq!(m, 5.0);
        assert!((s - 2.138_089_935_299_395).abs() < 1e-12, "{s}");
        assert_eq!((mean(&[]), sd(&[3.0])), (0.0, 0.0));
    }
}
