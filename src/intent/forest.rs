//! A random forest (smartcore) on window rows or any rows: ChatEMG's comparison, and a live
//! classifier behind [`IntentModel`]. It is grown as up to ten smaller forests, so that its vote
//! shares are probabilities for the live bars.

use super::input::Rows;
use super::model::{CLASSES, IntentModel, group};
use crate::model_spec::{InputSpec, ModelConfig};
use anyhow::{Result, anyhow, bail};
use smartcore::ensemble::random_forest_classifier::{RandomForestClassifier, RandomForestClassifierParameters};
use smartcore::linalg::basic::matrix::DenseMatrix;
use std::sync::Arc;

type Rf = RandomForestClassifier<f64, i64, DenseMatrix<f64>, Vec<i64>>;

/// Forests a random forest is grown as: the probability of an intent is the share of them
/// voting for it (smartcore's forest gives only its majority class).
const MEMBERS: u16 = 10;

/// A random forest on flattened windows (or any rows), grown as up to ten smaller forests so its
/// vote shares are probabilities for the live bars.
#[derive(Clone)]
pub struct Forest {
    pub trees: u16,
    pub seed: u64,
    pub input: InputSpec,
    members: Arc<Vec<Rf>>,
    samples: u64,
}

impl Forest {
    pub fn new(trees: u16, seed: u64) -> Self {
        Forest::for_input(trees, seed, InputSpec::Window { samples: 256, pool: 8 })
    }

    pub fn for_input(trees: u16, seed: u64, input: InputSpec) -> Self {
        Forest { trees, seed, input, members: Arc::new(Vec::new()), samples: 0 }
    }

    fn fit_rows(&mut self, x: &[Vec<f64>], y: &[i64]) -> Result<()> {
        let matrix = DenseMatrix::from_2d_vec(&x.to_vec()).map_err(|e| anyhow!("random forest: {e}"))?;
        let members = self.trees.clamp(1, MEMBERS);
        let per = (self.trees / members).max(1);
        let grown = (0..members as u64)
            .map(|i| {
                let params = RandomForestClassifierParameters::default().with_n_trees(per).with_seed(self.seed + i);
                Rf::fit(&matrix, &y.to_vec(), params).map_err(|e| anyhow!("random forest: {e}"))
            })
            .collect::<Result<Vec<_>>>()?;
        self.members = Arc::new(grown);
        self.samples = y.len() as u64;
        Ok(())
    }

    fn proba_rows(&self, x: &[Vec<f64>]) -> Result<Vec<[f64; CLASSES]>> {
        if self.members.is_empty() {
            bail!("the random forest is not trained");
        }
        let matrix = DenseMatrix::from_2d_vec(&x.to_vec()).map_err(|e| anyhow!("random forest: {e}"))?;
        let mut out = vec![[0.0; CLASSES]; x.len()];
        let share = 1.0 / self.members.len() as f64;
        for member in self.members.iter() {
            let votes = member.predict(&matrix).map_err(|e| anyhow!("random forest: {e}"))?;
            for (p, v) in out.iter_mut().zip(votes) {
                p[(v as usize).min(CLASSES - 1)] += share;
            }
        }
        Ok(out)
    }
}

impl IntentModel for Forest {
    fn kind(&self) -> &'static str {
        "forest"
    }

    fn input(&self) -> InputSpec {
        self.input
    }

    fn fit(&mut self, rows: &Rows) -> Result<()> {
        let y: Vec<i64> = rows.y.iter().map(|v| *v as i64).collect();
        rows.check(self.input)?;
        self.fit_rows(&rows.x, &y)
    }

    fn predict_proba(&self, x: &[f64]) -> Vec<f64> {
        match self.proba_rows(std::slice::from_ref(&x.to_vec())) {
            Ok(p) => p[0].to_vec(),
            Err(_) => vec![1.0 / CLASSES as f64; CLASSES],
        }
    }

    fn predict_proba_rows(&self, rows: &[Vec<f64>]) -> Result<Vec<Vec<f64>>> {
        Ok(self.proba_rows(rows)?.iter().map(|p| p.to_vec()).collect())
    }

    fn describe(&self) -> String {
        if self.members.is_empty() {
            return "random forest (untrained)".into();
        }
        format!("random forest, {} trees on {}, {} samples", self.trees, self.input.describe(), group(self.samples))
    }

    fn config(&self) -> ModelConfig {
        ModelConfig::Forest { trees: self.trees, seed: self.seed, input: self.input }
    }

    fn state(&self) -> serde_json::Value {
        serde_json::json!({ "samples": self.samples, "members": serde_json::to_value(&*self.members).expect("forests serialise") })
    }

    fn boxed_clone(&self) -> Box<dyn IntentModel> {
        Box::new(self.clone())
    }
}

impl Forest {
    /// The model of a saved file's state.
    pub fn from_state(trees: u16, seed: u64, input: InputSpec, state: serde_json::Value) -> Result<Self> {
        #[derive(serde::Deserialize)]
        struct State {
            samples: u64,
            members: Vec<Rf>,
        }
        let s: State = serde_json::from_value(state)?;
        Ok(Forest { trees, seed, input, members: Arc::new(s.members), samples: s.samples })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::intent::model::tests::blobs;

    #[test]
    fn the_forests_vote_shares_are_graded_probabilities() {
        let mut forest = Forest::for_input(20, 1, InputSpec::Window { samples: 16, pool: 1 });
        forest.fit(&blobs(240, 128, 1)).unwrap();
        // Pure noise: the members disagree, so some window gets a share strictly between 0 and 1.
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let noise: Vec<Vec<f64>> = (0..40).map(|_| (0..128).map(|_| rng.random_range(-1.0..1.0)).collect()).collect();
        let p = forest.predict_proba_rows(&noise).unwrap();
        assert!(p.iter().flatten().any(|v| *v > 0.0 && *v < 1.0), "{p:?}");
        assert!(p.iter().flatten().all(|v| (v * 10.0 - (v * 10.0).round()).abs() < 1e-9), "tenths of 10 members");
    }

    #[test]
    fn an_untrained_forest_says_so() {
        let rows = blobs(3, 128, 0);
        let err = Forest::new(5, 0).predict_proba_rows(&rows.x).unwrap_err().to_string();
        assert!(err.contains("not trained"), "{err}");
    }
}
