//! Linear discriminant analysis, as scikit-learn's `LinearDiscriminantAnalysis(solver="lsqr")`:
//! class means, the prior-weighted within-class covariance (optionally shrunk), `coef = Σ⁻¹ μ`,
//! `intercept = −½ μᵀ Σ⁻¹ μ + log prior`, probabilities by softmax. Verified against
//! scikit-learn on `tests/fixtures/lda_sklearn.json` (made by `scripts/make_lda_fixture.py`).

use crate::model_spec::Shrinkage;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Lda {
    pub classes: usize,
    pub features: usize,
    pub priors: Vec<f64>,
    /// `classes × features`, row-major.
    pub means: Vec<f64>,
    /// `classes × features`, row-major.
    pub coef: Vec<f64>,
    pub intercept: Vec<f64>,
    pub shrinkage: Shrinkage,
    /// Samples seen per class (for incremental updates).
    pub counts: Vec<u64>,
    /// The pooled within-class covariance before shrinkage, `features × features` (for
    /// incremental updates).
    pub covariance: Vec<f64>,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum LdaError {
    #[error("no samples to train on")]
    Empty,
    #[error("class {0} has no samples: every class needs at least one")]
    MissingClass(usize),
    #[error("sample {row} has {got} features, expected {want}")]
    Ragged { row: usize, got: usize, want: usize },
    #[error("label {0} is outside 0..{1}")]
    Label(usize, usize),
    #[error("incremental updates need no or a fixed shrinkage (Ledoit–Wolf depends on all the data)")]
    NotIncremental,
    #[error("priors {0:?}: need {1} positive values")]
    Priors(Vec<f64>, usize),
}

/// Biased (divide by n) covariance of the rows of `x`.
fn empirical_covariance(x: &DMatrix<f64>) -> DMatrix<f64> {
    let n = x.nrows() as f64;
    let mean = x.row_mean();
    let centred = DMatrix::from_fn(x.nrows(), x.ncols(), |i, j| x[(i, j)] - mean[j]);
    (centred.transpose() * &centred) / n
}

fn shrunk(cov: &DMatrix<f64>, alpha: f64) -> DMatrix<f64> {
    let p = cov.nrows();
    let mu = cov.trace() / p as f64;
    cov * (1.0 - alpha) + DMatrix::identity(p, p) * (alpha * mu)
}

/// scikit-learn's `ledoit_wolf_shrinkage` (not assuming centred data).
fn ledoit_wolf_shrinkage(x: &DMatrix<f64>) -> f64 {
    let (n, p) = (x.nrows() as f64, x.ncols());
    let mean = x.row_mean();
    let xc = DMatrix::from_fn(x.nrows(), p, |i, j| x[(i, j)] - mean[j]);
    let x2 = xc.map(|v| v * v);
    let emp_cov_trace: Vec<f64> = (0..p).map(|j| x2.column(j).sum() / n).collect();
    let mu = emp_cov_trace.iter().sum::<f64>() / p as f64;
    let beta_: f64 = (x2.transpose() * &x2).sum();
    let delta_: f64 = (xc.transpose() * &xc).map(|v| v * v).sum() / (n * n);
    let beta = (beta_ / n - delta_) / (p as f64 * n);
    let delta = (delta_ - 2.0 * mu * emp_cov_trace.iter().sum::<f64>() + p as f64 * mu * mu) / p as f64;
    let beta = beta.min(delta);
    if beta == 0.0 { 0.0 } else { beta / delta }
}

fn class_covariance(x: &DMatrix<f64>, shrinkage: Shrinkage) -> DMatrix<f64> {
    match shrinkage {
        Shrinkage::None => empirical_covariance(x),
        Shrinkage::Fixed(a) => shrunk(&empirical_covariance(x), a),
        Shrinkage::Auto => {
            // Standardise, shrink, scale back (features with zero spread keep scale 1).
            let cov = empirical_covariance(x);
            let scale: Vec<f64> =
                (0..x.ncols()).map(|j| cov[(j, j)].sqrt()).map(|s| if s == 0.0 { 1.0 } else { s }).collect();
            let mean = x.row_mean();
            let z = DMatrix::from_fn(x.nrows(), x.ncols(), |i, j| (x[(i, j)] - mean[j]) / scale[j]);
            let s = shrunk(&empirical_covariance(&z), ledoit_wolf_shrinkage(&z));
            DMatrix::from_fn(x.ncols(), x.ncols(), |i, j| scale[i] * s[(i, j)] * scale[j])
        }
    }
}

impl Lda {
    /// Trains on rows of `x` (each `features` long) with labels in `0..classes`.
    pub fn fit(x: &[Vec<f64>], y: &[usize], classes: usize, shrinkage: Shrinkage) -> Result<Lda, LdaError> {
        let features = x.first().ok_or(LdaError::Empty)?.len();
        if features == 0 {
            return Err(LdaError::Empty); // rows of no features (an input spec that was never checked)
        }
        for (row, r) in x.iter().enumerate() {
            if r.len() != features {
                return Err(LdaError::Ragged { row, got: r.len(), want: features });
            }
        }
        Self::fit_by(x.len(), features, &|i| &x[i], y, classes, shrinkage)
    }

    /// [`Lda::fit`] on one row-major buffer of `x.len() / features` rows: the shape window
    /// features come in ([`crate::signal::sliding::window_features`]), trained without a copy.
    pub fn fit_flat(
        x: &[f64],
        features: usize,
        y: &[usize],
        classes: usize,
        shrinkage: Shrinkage,
    ) -> Result<Lda, LdaError> {
        if features == 0 || x.is_empty() {
            return Err(LdaError::Empty);
        }
        if !x.len().is_multiple_of(features) {
            let row = x.len() / features;
            return Err(LdaError::Ragged { row, got: x.len() % features, want: features });
        }
        Self::fit_by(x.len() / features, features, &|i| &x[i * features..(i + 1) * features], y, classes, shrinkage)
    }

    fn fit_by<'a>(
        n: usize,
        features: usize,
        row: &dyn Fn(usize) -> &'a [f64],
        y: &[usize],
        classes: usize,
        shrinkage: Shrinkage,
    ) -> Result<Lda, LdaError> {
        if n == 0 {
            return Err(LdaError::Empty);
        }
        if y.len() != n {
            return Err(LdaError::Ragged { row: n.min(y.len()), got: y.len(), want: n });
        }
        if let Some(bad) = y.iter().find(|l| **l >= classes) {
            return Err(LdaError::Label(*bad, classes));
        }
        let mut counts = vec![0u64; classes];
        let mut means = vec![0.0; classes * features];
        for (i, &k) in y.iter().enumerate() {
            counts[k] += 1;
            for (m, v) in means[k * features..(k + 1) * features].iter_mut().zip(row(i)) {
                *m += v;
            }
        }
        if let Some(k) = counts.iter().position(|c| *c == 0) {
            return Err(LdaError::MissingClass(k));
        }
        for (k, c) in counts.iter().enumerate() {
            means[k * features..(k + 1) * features].iter_mut().for_each(|m| *m /= *c as f64);
        }
        let priors: Vec<f64> = counts.iter().map(|c| *c as f64 / n as f64).collect();
        // Σ_k p_k Σ_k = 1/n Σ_i (x_i − μ_{y_i})(x_i − μ_{y_i})ᵀ: one pass over rows centred by their
        // class mean, in blocks so the product runs as a matrix multiply.
        const BLOCK: usize = 1024;
        let mut raw = DMatrix::zeros(features, features);
        let mut block = DMatrix::zeros(BLOCK.min(n), features);
        for start in (0..n).step_by(BLOCK) {
            let len = BLOCK.min(n - start);
            if len != block.nrows() {
                block = DMatrix::zeros(len, features);
            }
            for r in 0..len {
                let (i, k) = (start + r, y[start + r]);
                for (j, (v, m)) in row(i).iter().zip(&means[k * features..(k + 1) * features]).enumerate() {
                    block[(r, j)] = v - m;
                }
            }
            raw.gemm_tr(1.0 / n as f64, &block, &block, 1.0);
        }
        let covariance = match shrinkage {
            Shrinkage::None => raw.clone(),
            // Shrinking is linear in Σ, so shrinking the pooled covariance is shrinking each class's.
            Shrinkage::Fixed(a) => shrunk(&raw, a),
            // Ledoit–Wolf's α depends on each class's data: the classes one by one.
            Shrinkage::Auto => {
                let mut pooled = DMatrix::zeros(features, features);
                for (k, prior) in priors.iter().enumerate() {
                    let rows: Vec<usize> = (0..n).filter(|i| y[*i] == k).collect();
                    let xk = DMatrix::from_fn(rows.len(), features, |i, j| row(rows[i])[j]);
                    pooled += class_covariance(&xk, shrinkage) * *prior;
                }
                pooled
            }
        };
        let mut lda = Lda {
            classes,
            features,
            priors,
            means,
            coef: Vec::new(),
            intercept: Vec::new(),
            shrinkage,
            counts,
            covariance: raw.as_slice().to_vec(),
        };
        lda.solve(&covariance);
        Ok(lda)
    }

    /// `coef = Σ⁻¹ μ` and the intercepts, from the means, priors and (shrunk) covariance.
    fn solve(&mut self, covariance: &DMatrix<f64>) {
        let means = DMatrix::from_row_slice(self.classes, self.features, &self.means);
        // Least squares (minimum norm), as scipy's lstsq: a singular covariance still trains.
        let coef =
            covariance.clone().svd(true, true).solve(&means.transpose(), 1e-12).expect("SVD with U and V").transpose();
        self.intercept =
            (0..self.classes).map(|k| -0.5 * means.row(k).dot(&coef.row(k)) + self.priors[k].ln()).collect();
        self.coef = coef.transpose().as_slice().to_vec();
    }

    /// Adds one labelled sample, SemiEMG's incremental LDA (METHODS.md): with `n_k` the class
    /// count and `N` the total, `μ_k ← (n_k μ_k + z)/(n_k + 1)` and
    /// `Σ ← N/(N+1) Σ + 1/(N+1) · n_k/(n_k+1) · (z − μ_k)(z − μ_k)ᵀ` (μ_k before the update);
    /// priors follow the counts. Exactly a refit on all the samples.
    pub fn update(&mut self, z: &[f64], k: usize) -> Result<(), LdaError> {
        if z.len() != self.features {
            return Err(LdaError::Ragged { row: 0, got: z.len(), want: self.features });
        }
        if k >= self.classes {
            return Err(LdaError::Label(k, self.classes));
        }
        if self.shrinkage == Shrinkage::Auto {
            return Err(LdaError::NotIncremental);
        }
        let p = self.features;
        let n_total: f64 = self.counts.iter().sum::<u64>() as f64;
        let n_k = self.counts[k] as f64;
        let mean = &mut self.means[k * p..(k + 1) * p];
        let d: Vec<f64> = z.iter().zip(mean.iter()).map(|(z, m)| z - m).collect();
        for (m, z) in mean.iter_mut().zip(z) {
            *m = (n_k * *m + z) / (n_k + 1.0);
        }
        let w = n_k / (n_k + 1.0) / (n_total + 1.0);
        for i in 0..p {
            for j in 0..p {
                let c = &mut self.covariance[i + j * p];
                *c = n_total / (n_total + 1.0) * *c + w * d[i] * d[j];
            }
        }
        self.counts[k] += 1;
        let total = n_total + 1.0;
        self.priors = self.counts.iter().map(|c| *c as f64 / total).collect();
        let raw = DMatrix::from_column_slice(p, p, &self.covariance);
        let shrunk_cov = match self.shrinkage {
            Shrinkage::Fixed(a) => shrunk(&raw, a),
            _ => raw,
        };
        self.solve(&shrunk_cov);
        Ok(())
    }

    /// Replaces the class priors, keeping means and covariance: only the intercepts move, by the
    /// change of log prior.
    pub fn set_priors(&mut self, priors: &[f64]) -> Result<(), LdaError> {
        if priors.len() != self.classes
            || priors.iter().any(|p| p.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater))
        {
            return Err(LdaError::Priors(priors.to_vec(), self.classes));
        }
        for ((b, old), new) in self.intercept.iter_mut().zip(&self.priors).zip(priors) {
            *b += new.ln() - old.ln();
        }
        self.priors = priors.to_vec();
        Ok(())
    }

    /// Row `k` of the coefficients: the weight of each feature for class `k`.
    pub fn weights(&self, k: usize) -> &[f64] {
        &self.coef[k * self.features..(k + 1) * self.features]
    }

    pub fn decision(&self, x: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.classes];
        self.decision_into(x, &mut out);
        out
    }

    /// The decision function into `out` (`classes` long), without allocating: the live
    /// pipeline's and a long recording's per-row cost.
    pub fn decision_into(&self, x: &[f64], out: &mut [f64]) {
        for (k, d) in out.iter_mut().enumerate() {
            *d = self.weights(k).iter().zip(x).map(|(w, v)| w * v).sum::<f64>() + self.intercept[k];
        }
    }

    pub fn predict_proba(&self, x: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.classes];
        self.predict_proba_into(x, &mut out);
        out
    }

    /// [`Lda::predict_proba`] into `out` (`classes` long): a softmax of the decision function.
    pub fn predict_proba_into(&self, x: &[f64], out: &mut [f64]) {
        self.decision_into(x, out);
        let max = out.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        out.iter_mut().for_each(|v| *v = (*v - max).exp());
        let s: f64 = out.iter().sum();
        out.iter_mut().for_each(|v| *v /= s);
    }

    /// The probabilities of every row of a row-major buffer (`features` per row), row-major:
    /// `classes` per row, as scikit-learn's `predict_proba` on an array.
    pub fn predict_proba_flat(&self, x: &[f64]) -> Vec<f64> {
        let rows = x.len() / self.features.max(1);
        let mut out = vec![0.0; rows * self.classes];
        for (row, p) in x.chunks_exact(self.features).zip(out.chunks_exact_mut(self.classes)) {
            self.predict_proba_into(row, p);
        }
        out
    }

    pub fn predict(&self, x: &[f64]) -> usize {
        let d = self.decision(x);
        (0..self.classes).max_by(|a, b| d[*a].total_cmp(&d[*b])).unwrap_or(0)
    }

    /// Fraction of rows predicted as their label.
    pub fn accuracy(&self, x: &[Vec<f64>], y: &[usize]) -> f64 {
        let right = x.iter().zip(y).filter(|(r, l)| self.predict(r) == **l).count();
        right as f64 / x.len().max(1) as f64
    }
}

#[cfg(test)]
mod tests;
