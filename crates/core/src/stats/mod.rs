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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_sample_sd_as_numpy_with_ddof_1() {
        let (m, s) = mean_sd([2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
        assert_eq!(m, 5.0);
        assert!((s - 2.138_089_935_299_395).abs() < 1e-12, "{s}");
        assert_eq!((mean(&[]), sd(&[3.0])), (0.0, 0.0));
    }
}
