//! SemiEMG: a disagreement-based semi-supervised ensemble of LDA learners (METHODS.md).
//!
//! η learners (η drawn from 5..=10), each on a random subset of the multimodal features. Live, a
//! learner's entropy `E = −Φᵀ log₃ Φ` sorts it: confident below 0.2, unconfident above 0.8. When
//! every confident learner agrees, each unconfident one buffers the sample with the agreed label;
//! once the buffers pooled hold 200 samples, every learner takes its buffer as incremental LDA
//! updates and the buffers empty. The output is the mean of the learners below 0.6 (all of them
//! when none is).

use super::input::Rows;
use super::lda::Lda;
use super::model::{CLASSES, IntentModel};
use crate::model_spec::{InputSpec, ModelConfig, SemiEmgConfig, Shrinkage};
use anyhow::{Result, bail};
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Learner {
    /// Positions of its features in the input row.
    pub features: Vec<usize>,
    pub lda: Option<Lda>,
    #[serde(skip)]
    buffer: Vec<(Vec<f64>, usize)>,
}

impl Learner {
    fn project(&self, x: &[f64]) -> Vec<f64> {
        self.features.iter().map(|i| x[*i]).collect()
    }

    fn proba(&self, x: &[f64]) -> Vec<f64> {
        match &self.lda {
            Some(l) => l.predict_proba(&self.project(x)),
            None => vec![1.0 / CLASSES as f64; CLASSES],
        }
    }
}

/// Normalised entropy `−Σ φ log_k φ` (0 = certain, 1 = uniform).
pub fn entropy(p: &[f64]) -> f64 {
    let k = (p.len() as f64).ln();
    -p.iter().filter(|v| **v > 0.0).map(|v| v * v.ln()).sum::<f64>() / k
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SemiEmg {
    pub config: SemiEmgConfig,
    pub learners: Vec<Learner>,
    /// Updates applied since training (live adaptation).
    pub updates: u64,
    /// Samples handed to unconfident learners since training.
    pub pseudo_labelled: u64,
}

impl SemiEmg {
    pub fn new(config: SemiEmgConfig) -> Self {
        SemiEmg { config, learners: Vec::new(), updates: 0, pseudo_labelled: 0 }
    }

    pub fn from_state(state: serde_json::Value) -> Result<SemiEmg> {
        Ok(serde_json::from_value(state)?)
    }

    fn pooled(&self) -> usize {
        self.learners.iter().map(|l| l.buffer.len()).sum()
    }

    /// One semi-supervised step on an unlabelled row: buffers the agreed label for the
    /// unconfident learners, updates every learner when the pool is full.
    fn learn(&mut self, x: &[f64], probs: &[Vec<f64>], entropies: &[f64]) {
        let confident: Vec<usize> =
            (0..probs.len()).filter(|i| entropies[*i] < self.config.confident_entropy).collect();
        let Some(first) = confident.first() else { return };
        let label = super::model::argmax(&probs[*first]);
        if confident.iter().any(|i| super::model::argmax(&probs[*i]) != label) {
            return;
        }
        for (i, learner) in self.learners.iter_mut().enumerate() {
            if entropies[i] > self.config.unconfident_entropy {
                learner.buffer.push((learner.project(x), label));
                self.pseudo_labelled += 1;
            }
        }
        if self.pooled() >= self.config.update_every {
            for learner in &mut self.learners {
                if let Some(lda) = &mut learner.lda {
                    // The priors stay the labelled data's: pseudo-labels come mostly from the
                    // easiest intent, and priors following their counts tipped whole ensembles
                    // onto it (docs/results.md).
                    let priors = lda.priors.clone();
                    for (z, k) in learner.buffer.drain(..) {
                        // Shapes come from the learner's own projection: an update cannot fail.
                        let _ = lda.update(&z, k);
                    }
                    let _ = lda.set_priors(&priors);
                }
                learner.buffer.clear();
            }
            self.updates += 1;
        }
    }

    fn combine(&self, probs: &[Vec<f64>], entropies: &[f64]) -> Vec<f64> {
        let chosen: Vec<usize> = (0..probs.len()).filter(|i| entropies[*i] < self.config.output_entropy).collect();
        let chosen: Vec<usize> = if chosen.is_empty() { (0..probs.len()).collect() } else { chosen };
        let mut out = vec![0.0; CLASSES];
        for i in &chosen {
            for (o, p) in out.iter_mut().zip(&probs[*i]) {
                *o += p / chosen.len() as f64;
            }
        }
        out
    }

    fn votes(&self, x: &[f64]) -> (Vec<Vec<f64>>, Vec<f64>) {
        let probs: Vec<Vec<f64>> = self.learners.iter().map(|l| l.proba(x)).collect();
        let entropies = probs.iter().map(|p| entropy(p)).collect();
        (probs, entropies)
    }
}

impl IntentModel for SemiEmg {
    fn kind(&self) -> &'static str {
        "semiemg"
    }

    fn input(&self) -> InputSpec {
        self.config.input
    }

    fn fit(&mut self, rows: &Rows) -> Result<()> {
        let width = self.config.input.width();
        if let Some(r) = rows.x.iter().find(|r| r.len() != width) {
            bail!("rows have {} features, the ensemble's input needs {width}", r.len());
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(self.config.seed);
        let eta = self.config.learners.unwrap_or_else(|| rng.random_range(5..=10));
        if eta < 1 {
            bail!("an ensemble needs at least one learner");
        }
        self.learners.clear();
        for _ in 0..eta {
            let mut all: Vec<usize> = (0..width).collect();
            all.shuffle(&mut rng);
            let (lo, hi) =
                self.config.features_per_learner.unwrap_or((width.div_ceil(2), width.saturating_sub(1).max(1)));
            let (lo, hi) = (lo.clamp(1, width), hi.clamp(1, width));
            let size = rng.random_range(lo.min(hi)..=hi);
            let mut features: Vec<usize> = all.into_iter().take(size.max(1)).collect();
            features.sort_unstable();
            let x: Vec<Vec<f64>> = rows.x.iter().map(|r| features.iter().map(|i| r[*i]).collect()).collect();
            let lda = Lda::fit(&x, &rows.y, CLASSES, Shrinkage::Fixed(self.config.shrinkage))?;
            self.learners.push(Learner { features, lda: Some(lda), buffer: Vec::new() });
        }
        self.updates = 0;
        self.pseudo_labelled = 0;
        Ok(())
    }

    fn predict_proba(&self, x: &[f64]) -> Vec<f64> {
        let (probs, entropies) = self.votes(x);
        self.combine(&probs, &entropies)
    }

    fn observe(&mut self, x: &[f64]) -> Vec<f64> {
        let (probs, entropies) = self.votes(x);
        let out = self.combine(&probs, &entropies);
        if self.config.adapt {
            self.learn(x, &probs, &entropies);
        }
        out
    }

    fn describe(&self) -> String {
        format!(
            "SemiEMG ensemble of {} LDA learners on {} features{}",
            self.learners.len(),
            self.config.input.width(),
            if self.config.adapt { format!(", adapting ({} updates)", self.updates) } else { ", frozen".into() }
        )
    }

    fn config(&self) -> ModelConfig {
        ModelConfig::Semiemg(self.config.clone())
    }

    fn state(&self) -> serde_json::Value {
        serde_json::to_value(self).expect("the ensemble serialises")
    }

    fn boxed_clone(&self) -> Box<dyn IntentModel> {
        Box::new(self.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(n: usize, width: usize, shift: f64, seed: u64) -> Rows {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut r = Rows::default();
        for i in 0..n {
            let k = i % CLASSES;
            r.x.push(
                (0..width)
                    .map(|j| if j % CLASSES == k { 1.0 } else { 0.0 } + shift + rng.random_range(-0.7..0.7))
                    .collect(),
            );
            r.y.push(k);
        }
        r
    }

    fn config() -> SemiEmgConfig {
        SemiEmgConfig { input: InputSpec::Multimodal, seed: 3, ..Default::default() }
    }

    #[test]
    fn entropy_is_normalised_to_three_classes() {
        assert!((entropy(&[1.0 / 3.0; 3]) - 1.0).abs() < 1e-12);
        assert_eq!(entropy(&[1.0, 0.0, 0.0]), 0.0);
        assert!(entropy(&[0.9, 0.05, 0.05]) < 0.5);
    }

    #[test]
    fn the_ensemble_has_five_to_ten_learners_on_random_subsets() {
        let r = rows(600, 13, 0.0, 1);
        for seed in 0..8 {
            let mut m = SemiEmg::new(SemiEmgConfig { seed, ..config() });
            m.fit(&r).unwrap();
            assert!((5..=10).contains(&m.learners.len()));
            assert!(m.learners.iter().all(|l| (7..=12).contains(&l.features.len())));
            assert!(m.learners.windows(2).any(|w| w[0].features != w[1].features));
        }
    }

    #[test]
    fn output_averages_only_the_confident_enough_learners() {
        let mut m = SemiEmg::new(config());
        m.fit(&rows(300, 13, 0.0, 2)).unwrap();
        let probs = vec![vec![0.98, 0.01, 0.01], vec![1.0 / 3.0; 3], vec![0.9, 0.05, 0.05]];
        let e: Vec<f64> = probs.iter().map(|p| entropy(p)).collect();
        let out = m.combine(&probs, &e);
        assert!((out[0] - 0.94).abs() < 1e-12, "{out:?}");
        // None below 0.6: all learners.
        let flat = vec![vec![0.4, 0.3, 0.3], vec![0.3, 0.4, 0.3]];
        let e: Vec<f64> = flat.iter().map(|p| entropy(p)).collect();
        assert!((m.combine(&flat, &e)[0] - 0.35).abs() < 1e-12);
    }

    #[test]
    fn unconfident_learners_learn_the_agreed_label_and_update_every_200_pooled() {
        let mut m = SemiEmg::new(SemiEmgConfig { learners: Some(3), ..config() });
        m.fit(&rows(300, 13, 0.0, 4)).unwrap();
        let x = vec![0.0; 13];
        // Learner 0 and 1 confident on "open", learner 2 unconfident.
        let probs = vec![vec![0.01, 0.98, 0.01], vec![0.02, 0.97, 0.01], vec![0.34, 0.33, 0.33]];
        let e: Vec<f64> = probs.iter().map(|p| entropy(p)).collect();
        let before = m.learners[2].lda.as_ref().unwrap().counts.clone();
        let priors = m.learners[2].lda.as_ref().unwrap().priors.clone();
        for _ in 0..199 {
            m.learn(&x, &probs, &e);
        }
        assert_eq!(m.learners[2].buffer.len(), 199);
        assert!(m.learners[2].buffer.iter().all(|(_, k)| *k == 1));
        assert_eq!(m.updates, 0);
        m.learn(&x, &probs, &e);
        assert_eq!(m.updates, 1);
        assert!(m.learners.iter().all(|l| l.buffer.is_empty()));
        let after = &m.learners[2].lda.as_ref().unwrap().counts;
        assert_eq!(after[1], before[1] + 200);
        // 200 "open" labels moved the means and covariance but not the labelled data's priors.
        assert_eq!(m.learners[2].lda.as_ref().unwrap().priors, priors);
        assert_eq!(m.learners[0].lda.as_ref().unwrap().counts.iter().sum::<u64>(), 300, "confident ones got none");
        // Disagreeing confident learners hand out nothing.
        let split = vec![vec![0.98, 0.01, 0.01], vec![0.01, 0.98, 0.01], vec![0.34, 0.33, 0.33]];
        let e: Vec<f64> = split.iter().map(|p| entropy(p)).collect();
        m.learn(&x, &split, &e);
        assert!(m.learners[2].buffer.is_empty());
    }

    /// Only features 0..3 carry the intent (one each): learners without one of them are unsure.
    fn sparse(n: usize, shift: f64, seed: u64) -> Rows {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut r = Rows::default();
        for i in 0..n {
            let k = i % CLASSES;
            r.x.push(
                (0..13)
                    .map(|j| {
                        let signal = if j == k { 1.5 + shift } else { 0.0 };
                        signal + rng.random_range(-0.5..0.5)
                    })
                    .collect(),
            );
            r.y.push(k);
        }
        r
    }

    #[test]
    fn adapting_on_a_drifting_stream_updates_the_learners_and_keeps_accuracy() {
        let train = sparse(600, 0.0, 5);
        let drifted = sparse(6000, -0.6, 6);
        let score = |adapt| {
            let mut m = SemiEmg::new(SemiEmgConfig { adapt, learners: Some(7), ..config() });
            m.fit(&train).unwrap();
            let right = drifted
                .x
                .iter()
                .zip(&drifted.y)
                .filter(|(x, y)| crate::intent::model::argmax(&m.observe(x)) == **y)
                .count();
            (right as f64 / drifted.len() as f64, m.updates)
        };
        let (frozen, frozen_updates) = score(false);
        let (adaptive, updates) = score(true);
        assert_eq!(frozen_updates, 0);
        assert!(updates > 0);
        // Whether adaptation wins is the experiment's question (`experiment semiemg`); here it
        // must learn and must not wreck a working ensemble.
        assert!(adaptive > 0.8 && adaptive > frozen - 0.02, "adaptive {adaptive} vs frozen {frozen}");
    }

    #[test]
    fn the_ensemble_round_trips_through_a_model_file() {
        let dir = tempfile::tempdir().unwrap();
        let mut m = SemiEmg::new(config());
        let r = rows(300, 13, 0.0, 7);
        m.fit(&r).unwrap();
        let path = dir.path().join("se.json");
        crate::intent::model::save(&m, Default::default(), &path).unwrap();
        let (back, _) = crate::intent::model::load(&path).unwrap();
        assert_eq!(back.kind(), "semiemg");
        assert_eq!(back.predict_proba(&r.x[0]), m.predict_proba(&r.x[0]));
    }
}
