//! Exact t-SNE (van der Maaten & Hinton 2008) for the separability figures before and after
//! reciprocal learning. O(n²) time and memory, which suits the thesis's few thousand samples.
//!
//! The schedule follows scikit-learn's `TSNE(method="exact", init="random")`: squared Euclidean
//! distances, a per-point binary search for the Gaussian precision matching the perplexity,
//! early exaggeration with momentum 0.5 and then momentum 0.8, the gradient `4 Σ (p − q) w (yᵢ − yⱼ)`,
//! and the delta-bar-delta gains of van der Maaten's reference implementation (+0.2 when the
//! gradient's sign flips against the step, ×0.8 otherwise, at least 0.01).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Tsne {
    /// The effective number of neighbours each point attends to.
    pub perplexity: f64,
    /// Gradient steps in all, the exaggeration phase included.
    pub iterations: usize,
    pub early_exaggeration: f64,
    /// Steps at the start during which P is multiplied by `early_exaggeration`.
    pub exaggeration_iterations: usize,
    /// `None`: scikit-learn's "auto", `max(n / early_exaggeration / 4, 50)`.
    pub learning_rate: Option<f64>,
    pub seed: u64,
}

impl Default for Tsne {
    fn default() -> Tsne {
        Tsne {
            perplexity: 30.0,
            iterations: 750,
            early_exaggeration: 12.0,
            exaggeration_iterations: 250,
            learning_rate: None,
            seed: 0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TsneError {
    #[error("t-SNE needs at least 4 points, got {0}")]
    TooFewPoints(usize),
    #[error("perplexity {perplexity} needs at least {needed} points (more than perplexity + 1), got {n}")]
    PerplexityTooLarge { perplexity: f64, n: usize, needed: usize },
    #[error("the {what} must be a positive finite number, got {value}")]
    NotPositive { what: &'static str, value: f64 },
    #[error("point {row} has {got} features, expected {want}")]
    Ragged { row: usize, got: usize, want: usize },
    #[error("point {row} has a non-finite feature")]
    NonFinite { row: usize },
    #[error("stopped at iteration {0}")]
    Stopped(usize),
}

/// Precision search stops when the entropy is within this many nats of `ln(perplexity)`.
const ENTROPY_TOLERANCE: f64 = 1e-5;
const SEARCH_STEPS: usize = 100;
/// Floor on P and Q entries, as both reference implementations, so no ratio divides by zero.
const FLOOR: f64 = 1e-12;
const MIN_GAIN: f64 = 0.01;
const INIT_STD: f64 = 1e-4;
/// [`Tsne::embed_with`] reports progress this often.
pub const PROGRESS_EVERY: usize = 25;

impl Tsne {
    /// Embeds the rows of `x` in 2-D. Deterministic for a given `seed`.
    pub fn embed(&self, x: &[Vec<f64>]) -> Result<Vec<[f64; 2]>, TsneError> {
        self.embed_with(x, &mut |_, _| true)
    }

    /// [`Tsne::embed`], telling `progress(done, iterations)` every [`PROGRESS_EVERY`] iterations;
    /// it returns false to stop the embedding there.
    pub fn embed_with(
        &self,
        x: &[Vec<f64>],
        progress: &mut dyn FnMut(usize, usize) -> bool,
    ) -> Result<Vec<[f64; 2]>, TsneError> {
        let n = x.len();
        self.validate(x)?;
        let p = joint_probabilities(x, self.perplexity);
        let learning_rate = self.learning_rate.unwrap_or((n as f64 / self.early_exaggeration / 4.0).max(50.0));

        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let mut y: Vec<f64> = (0..n).flat_map(|_| crate::stats::normal_pair(&mut rng)).map(|v| v * INIT_STD).collect();
        let mut update = vec![0.0f64; 2 * n];
        let mut gains = vec![1.0f64; 2 * n];
        let mut grad = vec![0.0; 2 * n];
        // Student-t kernel `1/(1 + |yᵢ − yⱼ|²)` over the pairs i < j, in the order of `p`.
        let mut kernel = vec![0.0; p.len()];

        for it in 0..self.iterations {
            if it % PROGRESS_EVERY == 0 && !progress(it, self.iterations) {
                return Err(TsneError::Stopped(it));
            }
            let exploring = it < self.exaggeration_iterations;
            let exaggeration = if exploring { self.early_exaggeration } else { 1.0 };
            let momentum = if exploring { 0.5 } else { 0.8 };

            let mut kernel_sum = 0.0;
            let mut k = 0;
            for i in 0..n {
                for j in i + 1..n {
                    let (dx, dy) = (y[2 * i] - y[2 * j], y[2 * i + 1] - y[2 * j + 1]);
                    let w = 1.0 / (1.0 + dx * dx + dy * dy);
                    kernel[k] = w;
                    kernel_sum += w;
                    k += 1;
                }
            }
            // Q over ordered pairs: each unordered pair counts twice.
            let q_norm = 1.0 / (2.0 * kernel_sum);

            grad.fill(0.0);
            let mut k = 0;
            for i in 0..n {
                for j in i + 1..n {
                    let w = kernel[k];
                    let q = (w * q_norm).max(FLOOR);
                    let f = 4.0 * (exaggeration * p[k] - q) * w;
                    let (dx, dy) = (y[2 * i] - y[2 * j], y[2 * i + 1] - y[2 * j + 1]);
                    grad[2 * i] += f * dx;
                    grad[2 * i + 1] += f * dy;
                    grad[2 * j] -= f * dx;
                    grad[2 * j + 1] -= f * dy;
                    k += 1;
                }
            }

            for ((g, u), gain) in grad.iter().zip(update.iter_mut()).zip(gains.iter_mut()) {
                *gain = (if (*g > 0.0) != (*u > 0.0) { *gain + 0.2 } else { *gain * 0.8 }).max(MIN_GAIN);
                *u = momentum * *u - learning_rate * *gain * g;
            }
            y.iter_mut().zip(&update).for_each(|(v, u)| *v += u);
            let (mx, my) = (0..n).fold((0.0, 0.0), |(sx, sy), i| (sx + y[2 * i], sy + y[2 * i + 1]));
            let (mx, my) = (mx / n as f64, my / n as f64);
            for point in y.chunks_exact_mut(2) {
                point[0] -= mx;
                point[1] -= my;
            }
        }
        let _ = progress(self.iterations, self.iterations);
        Ok(y.chunks_exact(2).map(|c| [c[0], c[1]]).collect())
    }

    fn validate(&self, x: &[Vec<f64>]) -> Result<(), TsneError> {
        let n = x.len();
        if n < 4 {
            return Err(TsneError::TooFewPoints(n));
        }
        let positive = |what, value: f64| {
            if value.is_finite() && value > 0.0 { Ok(()) } else { Err(TsneError::NotPositive { what, value }) }
        };
        positive("perplexity", self.perplexity)?;
        positive("early exaggeration", self.early_exaggeration)?;
        if let Some(rate) = self.learning_rate {
            positive("learning rate", rate)?;
        }
        // The entropy of n − 1 neighbours is at most ln(n − 1): perplexity < n − 1.
        if self.perplexity >= (n - 1) as f64 {
            let needed = self.perplexity.floor() as usize + 2;
            return Err(TsneError::PerplexityTooLarge { perplexity: self.perplexity, n, needed });
        }
        let want = x[0].len();
        for (row, point) in x.iter().enumerate() {
            if point.len() != want {
                return Err(TsneError::Ragged { row, got: point.len(), want });
            }
            if point.iter().any(|v| !v.is_finite()) {
                return Err(TsneError::NonFinite { row });
            }
        }
        Ok(())
    }
}

/// Symmetric joint probabilities `p_ij = (p_j|i + p_i|j) / 2n` over the pairs i < j (row-major
/// upper triangle), floored at [`FLOOR`].
fn joint_probabilities(x: &[Vec<f64>], perplexity: f64) -> Vec<f64> {
    let n = x.len();
    let mut dist = vec![0.0; n * n];
    for i in 0..n {
        for j in i + 1..n {
            let d: f64 = x[i].iter().zip(&x[j]).map(|(a, b)| (a - b) * (a - b)).sum();
            dist[i * n + j] = d;
            dist[j * n + i] = d;
        }
    }
    // Conditional probabilities p_j|i, row i, in place of the distances.
    let target = perplexity.ln();
    let mut row = vec![0.0; n];
    for i in 0..n {
        row.copy_from_slice(&dist[i * n..(i + 1) * n]);
        conditional_row(&mut row, i, target);
        dist[i * n..(i + 1) * n].copy_from_slice(&row);
    }
    let scale = 1.0 / (2.0 * n as f64);
    let mut p = Vec::with_capacity(n * (n - 1) / 2);
    for i in 0..n {
        for j in i + 1..n {
            p.push(((dist[i * n + j] + dist[j * n + i]) * scale).max(FLOOR));
        }
    }
    p
}

/// Turns row `i` of squared distances into `p_j|i ∝ exp(−β d_ij)`, with β found by bisection so
/// the row's entropy is `target` nats.
fn conditional_row(row: &mut [f64], i: usize, target: f64) {
    // Shifting by the nearest distance leaves P and the entropy unchanged but keeps the largest
    // term at exp(0), so the sum cannot underflow for far-apart data.
    let nearest = row.iter().enumerate().filter(|&(j, _)| j != i).map(|(_, &d)| d).fold(f64::INFINITY, f64::min);
    let shifted: Vec<f64> = row.iter().map(|d| d - nearest).collect();
    let (mut beta, mut lo, mut hi) = (1.0, f64::NEG_INFINITY, f64::INFINITY);
    for _ in 0..SEARCH_STEPS {
        let entropy = fill_row(row, &shifted, i, beta);
        let diff = entropy - target;
        if diff.abs() <= ENTROPY_TOLERANCE {
            return;
        }
        if diff > 0.0 {
            lo = beta;
            beta = if hi.is_finite() { (beta + hi) / 2.0 } else { beta * 2.0 };
        } else {
            hi = beta;
            beta = if lo.is_finite() { (beta + lo) / 2.0 } else { beta / 2.0 };
        }
    }
    fill_row(row, &shifted, i, beta);
}

/// Writes the normalised `exp(−β d)` row (0 on the diagonal) and returns its entropy in nats.
fn fill_row(row: &mut [f64], shifted: &[f64], i: usize, beta: f64) -> f64 {
    let mut sum = 0.0;
    let mut weighted = 0.0;
    for (j, (p, &d)) in row.iter_mut().zip(shifted).enumerate() {
        *p = if j == i { 0.0 } else { (-beta * d).exp() };
        sum += *p;
        weighted += d * *p;
    }
    row.iter_mut().for_each(|p| *p /= sum);
    sum.ln() + beta * weighted / sum
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stop_from_the_progress_callback_ends_the_embedding_there() {
        let x = blobs(10, 3);
        let tsne = Tsne { perplexity: 5.0, ..Tsne::default() };
        let mut calls = 0;
        let stopped = tsne.embed_with(&x, &mut |done, _| {
            calls += 1;
            done < PROGRESS_EVERY
        });
        assert!(matches!(stopped, Err(TsneError::Stopped(it)) if it == PROGRESS_EVERY), "{stopped:?}");
        assert_eq!(calls, 2);
    }

    /// Two Gaussian blobs in 10-D, 8 units apart in every coordinate.
    fn blobs(per_blob: usize, seed: u64) -> Vec<Vec<f64>> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..2 * per_blob)
            .map(|i| {
                let centre = if i < per_blob { 0.0 } else { 8.0 };
                (0..5).flat_map(|_| crate::stats::normal_pair(&mut rng)).map(|v| centre + v).collect()
            })
            .collect()
    }

    fn nearest(points: &[[f64; 2]], i: usize) -> usize {
        let d = |j: usize| (points[i][0] - points[j][0]).powi(2) + (points[i][1] - points[j][1]).powi(2);
        (0..points.len()).filter(|&j| j != i).min_by(|&a, &b| d(a).total_cmp(&d(b))).unwrap()
    }

    #[test]
    fn separated_blobs_stay_separated() {
        let x = blobs(40, 1);
        let y = Tsne { seed: 7, ..Tsne::default() }.embed(&x).unwrap();
        assert_eq!(y.len(), 80);
        for i in 0..80 {
            assert_eq!(nearest(&y, i) < 40, i < 40, "point {i}'s nearest neighbour is in the other blob");
        }
        let spread = y.iter().map(|p| p[0].abs().max(p[1].abs())).fold(0.0, f64::max);
        assert!(spread > 1.0, "the embedding grew from its 1e-4 start: {spread}");
    }

    #[test]
    fn the_seed_fixes_the_embedding() {
        let x = blobs(10, 2);
        let tsne = Tsne { perplexity: 5.0, iterations: 300, exaggeration_iterations: 100, seed: 3, ..Tsne::default() };
        let a = tsne.embed(&x).unwrap();
        assert_eq!(a, tsne.embed(&x).unwrap());
        assert_ne!(a, Tsne { seed: 4, ..tsne }.embed(&x).unwrap());
    }

    #[test]
    fn conditional_rows_match_the_perplexity() {
        let x = blobs(10, 3);
        let n = x.len();
        let mut row: Vec<f64> = (0..n).map(|j| x[0].iter().zip(&x[j]).map(|(a, b)| (a - b) * (a - b)).sum()).collect();
        conditional_row(&mut row, 0, 5f64.ln());
        let entropy: f64 = -row.iter().filter(|&&p| p > 0.0).map(|p| p * p.ln()).sum::<f64>();
        assert!((entropy.exp() - 5.0).abs() < 1e-3, "perplexity {}", entropy.exp());
        assert_eq!(row[0], 0.0);
        assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        let p = joint_probabilities(&x, 5.0);
        assert_eq!(p.len(), n * (n - 1) / 2);
        assert!((2.0 * p.iter().sum::<f64>() - 1.0).abs() < 1e-9, "P sums to one over ordered pairs");
    }

    #[test]
    fn bad_inputs_are_refused_with_the_reason() {
        let x = blobs(5, 4);
        assert_eq!(Tsne::default().embed(&x[..3]), Err(TsneError::TooFewPoints(3)));
        let err = Tsne::default().embed(&x).unwrap_err();
        assert_eq!(err, TsneError::PerplexityTooLarge { perplexity: 30.0, n: 10, needed: 32 });
        assert_eq!(err.to_string(), "perplexity 30 needs at least 32 points (more than perplexity + 1), got 10");
        let small = Tsne { perplexity: 2.0, iterations: 10, ..Tsne::default() };
        assert!(small.embed(&x[..4]).is_ok(), "perplexity 2 fits 4 points");
        assert!(matches!(
            Tsne { perplexity: 3.0, ..small.clone() }.embed(&x[..4]),
            Err(TsneError::PerplexityTooLarge { .. })
        ));
        let mut ragged = x.clone();
        ragged[2].pop();
        assert_eq!(small.embed(&ragged), Err(TsneError::Ragged { row: 2, got: 9, want: 10 }));
        let mut nan = x.clone();
        nan[1][0] = f64::NAN;
        assert_eq!(small.embed(&nan), Err(TsneError::NonFinite { row: 1 }));
        assert!(matches!(Tsne { perplexity: -1.0, ..small }.embed(&x), Err(TsneError::NotPositive { .. })));
    }
}
