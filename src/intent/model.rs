//! The one interface every intent classifier sits behind, and the model files in a session's
//! `models/` folder (JSON: kind, configuration, input, provenance, state).

use super::input::{InputSpec, Rows};
use super::lda::{Lda, Shrinkage};
use super::semiemg::{SemiEmg, SemiEmgConfig};
use crate::session::fsutil;
use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Three intents: relax, open, close.
pub const CLASSES: usize = 3;

pub trait IntentModel: Send {
    fn kind(&self) -> &'static str;
    fn input(&self) -> InputSpec;
    /// Trains from scratch on labelled rows.
    fn fit(&mut self, rows: &Rows) -> Result<()>;
    /// Probabilities of relax, open, close for one row.
    fn predict_proba(&self, x: &[f64]) -> Vec<f64>;
    /// Live use: predicts and, for models that adapt to unlabelled data (SemiEMG), learns from
    /// the row. Plain models only predict.
    fn observe(&mut self, x: &[f64]) -> Vec<f64> {
        self.predict_proba(x)
    }
    /// One line for the operator ("LDA, 8 features, 9,750 samples").
    fn describe(&self) -> String;
    fn config(&self) -> ModelConfig;
    fn state(&self) -> serde_json::Value;
    /// Weights per intent × feature, for linear models (separability reports).
    fn weights(&self) -> Option<Vec<Vec<f64>>> {
        None
    }

    /// An independent copy (a background job trains or evaluates its own).
    fn boxed_clone(&self) -> Box<dyn IntentModel>;

    fn predict(&self, x: &[f64]) -> usize {
        argmax(&self.predict_proba(x))
    }
}

pub fn argmax(p: &[f64]) -> usize {
    (0..p.len()).max_by(|a, b| p[*a].total_cmp(&p[*b])).unwrap_or(0)
}

/// How to build a model: the choice the operator (or a protocol's train stage) makes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ModelConfig {
    Lda {
        #[serde(default)]
        shrinkage: Shrinkage,
        #[serde(default)]
        input: InputSpec,
    },
    Semiemg(SemiEmgConfig),
}

impl Default for ModelConfig {
    fn default() -> Self {
        ModelConfig::Lda { shrinkage: Shrinkage::None, input: InputSpec::Emg }
    }
}

impl ModelConfig {
    pub fn input(&self) -> InputSpec {
        match self {
            ModelConfig::Lda { input, .. } => *input,
            ModelConfig::Semiemg(c) => c.input,
        }
    }

    /// An untrained model.
    pub fn build(&self) -> Box<dyn IntentModel> {
        match self {
            ModelConfig::Lda { shrinkage, input } => Box::new(LdaModel::new(*shrinkage, *input)),
            ModelConfig::Semiemg(c) => Box::new(SemiEmg::new(c.clone())),
        }
    }

    /// Builds and trains.
    pub fn fit(&self, rows: &Rows) -> Result<Box<dyn IntentModel>> {
        let mut m = self.build();
        m.fit(rows)?;
        Ok(m)
    }
}

/// LDA on single time steps (reciprocal learning's classifier).
#[derive(Debug, Clone)]
pub struct LdaModel {
    shrinkage: Shrinkage,
    input: InputSpec,
    lda: Option<Lda>,
}

impl LdaModel {
    pub fn new(shrinkage: Shrinkage, input: InputSpec) -> Self {
        LdaModel { shrinkage, input, lda: None }
    }

    pub fn lda(&self) -> Option<&Lda> {
        self.lda.as_ref()
    }
}

impl IntentModel for LdaModel {
    fn kind(&self) -> &'static str {
        "lda"
    }

    fn input(&self) -> InputSpec {
        self.input
    }

    fn fit(&mut self, rows: &Rows) -> Result<()> {
        self.lda = Some(Lda::fit(&rows.x, &rows.y, CLASSES, self.shrinkage)?);
        Ok(())
    }

    fn predict_proba(&self, x: &[f64]) -> Vec<f64> {
        match &self.lda {
            Some(l) => l.predict_proba(x),
            None => vec![1.0 / CLASSES as f64; CLASSES],
        }
    }

    fn describe(&self) -> String {
        match &self.lda {
            Some(l) => format!(
                "LDA on {} features, {} samples{}",
                l.features,
                group(l.counts.iter().sum()),
                match self.shrinkage {
                    Shrinkage::None => String::new(),
                    Shrinkage::Fixed(a) => format!(", shrinkage {a}"),
                    Shrinkage::Auto => ", Ledoit–Wolf shrinkage".into(),
                }
            ),
            None => "LDA (untrained)".into(),
        }
    }

    fn config(&self) -> ModelConfig {
        ModelConfig::Lda { shrinkage: self.shrinkage, input: self.input }
    }

    fn state(&self) -> serde_json::Value {
        serde_json::to_value(&self.lda).expect("LDA serialises")
    }

    fn weights(&self) -> Option<Vec<Vec<f64>>> {
        self.lda.as_ref().map(|l| (0..l.classes).map(|k| l.weights(k).to_vec()).collect())
    }

    fn boxed_clone(&self) -> Box<dyn IntentModel> {
        Box::new(self.clone())
    }
}

/// 12345 → "12,345".
pub fn group(n: u64) -> String {
    let s = n.to_string();
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i) % 3 == 0 {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// Where a model came from.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// Recordings (paths relative to the session) it was trained on.
    pub recordings: Vec<String>,
    pub samples: u64,
    pub iteration: Option<u32>,
    pub seed: Option<u64>,
    pub software: String,
    /// Accuracy on the training rows and on the held-out rows, when measured.
    pub train_accuracy: Option<f64>,
    pub test_accuracy: Option<f64>,
}

/// A model on disk.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ModelFile {
    pub format: String,
    pub version: u32,
    pub config: ModelConfig,
    pub description: String,
    pub provenance: Provenance,
    pub state: serde_json::Value,
}

const FORMAT: &str = "orthotact-intent-model";

pub fn save(model: &dyn IntentModel, provenance: Provenance, path: &Path) -> Result<()> {
    let file = ModelFile {
        format: FORMAT.into(),
        version: 1,
        config: model.config(),
        description: model.describe(),
        provenance,
        state: model.state(),
    };
    let bytes = serde_json::to_vec_pretty(&file)?;
    fsutil::write_atomic(path, &bytes).with_context(|| format!("writing {}", path.display()))
}

pub fn load(path: &Path) -> Result<(Box<dyn IntentModel>, ModelFile)> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let file: ModelFile =
        serde_json::from_str(&text).with_context(|| format!("{}: not a model file", path.display()))?;
    if file.format != FORMAT {
        bail!("{}: format `{}` is not {FORMAT}", path.display(), file.format);
    }
    let model: Box<dyn IntentModel> = match &file.config {
        ModelConfig::Lda { shrinkage, input } => {
            let lda: Option<Lda> = serde_json::from_value(file.state.clone())
                .with_context(|| format!("{}: field `state` is not an LDA", path.display()))?;
            Box::new(LdaModel { shrinkage: *shrinkage, input: *input, lda })
        }
        ModelConfig::Semiemg(_) => Box::new(
            SemiEmg::from_state(file.state.clone())
                .with_context(|| format!("{}: field `state` is not a SemiEMG ensemble", path.display()))?,
        ),
    };
    Ok((model, file))
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn blobs(n: usize, width: usize, seed: u64) -> Rows {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut rows = Rows::default();
        for i in 0..n {
            let k = i % CLASSES;
            let x: Vec<f64> =
                (0..width).map(|j| if j % CLASSES == k { 1.0 } else { 0.0 } + rng.random_range(-0.6..0.6)).collect();
            rows.x.push(x);
            rows.y.push(k);
        }
        rows
    }

    #[test]
    fn lda_model_round_trips_through_its_file() {
        let dir = tempfile::tempdir().unwrap();
        let rows = blobs(300, 8, 1);
        let model = ModelConfig::default().fit(&rows).unwrap();
        let path = dir.path().join("lda.json");
        save(model.as_ref(), Provenance { samples: 300, ..Default::default() }, &path).unwrap();
        let (back, file) = load(&path).unwrap();
        assert_eq!(file.provenance.samples, 300);
        for x in rows.x.iter().take(20) {
            assert_eq!(model.predict_proba(x), back.predict_proba(x));
        }
        assert!(back.describe().contains("300 samples"), "{}", back.describe());
        assert_eq!(crate::session::fsutil::mode(&path).unwrap() & 0o777, 0o600);
    }

    #[test]
    fn a_broken_model_file_names_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.json");
        std::fs::write(&path, r#"{"format":"something-else","version":1,"config":{"kind":"lda"},"description":"","provenance":{"recordings":[],"samples":0,"software":""},"state":null}"#).unwrap();
        let err = load(&path).err().unwrap().to_string();
        assert!(err.contains("m.json") && err.contains("something-else"), "{err}");
    }

    #[test]
    fn group_separates_thousands() {
        assert_eq!([group(5), group(1234), group(1234567)], ["5", "1,234", "1,234,567"]);
    }
}
