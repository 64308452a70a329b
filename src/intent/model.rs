//! The one interface every intent classifier sits behind, and the model files in a session's
//! `models/` folder (JSON: kind, configuration, input, provenance, state).

use super::forest::Forest;
use super::input::Rows;
use super::lda::Lda;
use super::semiemg::SemiEmg;
use super::transformer::TransformerClassifier;
use crate::model_spec::{InputSpec, ModelConfig, Shrinkage};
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
    /// Probabilities for many rows at once; an error when the model is not trained. Models that
    /// batch (the forest, the transformer) score them together.
    fn predict_proba_rows(&self, rows: &[Vec<f64>]) -> Result<Vec<Vec<f64>>> {
        Ok(rows.iter().map(|r| self.predict_proba(r)).collect())
    }
    /// The share of `rows` whose predicted intent is their label.
    fn accuracy(&self, rows: &Rows) -> Result<f64> {
        let p = self.predict_proba_rows(&rows.x)?;
        let right = p.iter().zip(&rows.y).filter(|(p, y)| argmax(p) == **y).count();
        Ok(right as f64 / rows.y.len().max(1) as f64)
    }
    /// Live use: predicts and, for models that adapt to unlabelled data (SemiEMG), learns from
    /// the row. Plain models only predict.
    fn observe(&mut self, x: &[f64]) -> Vec<f64> {
        self.predict_proba(x)
    }
    /// One line for the operator ("LDA, 8 features, 9,750 samples").
    /// Asks the model to run its heavy inference on a thread of its own from now on (the live
    /// pipeline under the wall clock: the thread feeding samples carries the emergency stop and
    /// must never wait for a forward). True when it does; a model that is fast inline says no.
    fn off_thread(&mut self) -> bool {
        false
    }

    /// The off-thread forwards' own times, when the model runs them ([`Self::off_thread`]).
    fn forward_latency(&self) -> Option<super::live::LatencySummary> {
        None
    }

    fn describe(&self) -> String;
    fn config(&self) -> ModelConfig;
    fn state(&self) -> serde_json::Value;
    /// Weights per intent × feature, for linear models (separability reports).
    fn weights(&self) -> Option<Vec<Vec<f64>>> {
        None
    }

    /// A neural model's weights: a model file keeps them beside it as safetensors.
    fn var_store(&self) -> Option<&tch::nn::VarStore> {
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

/// The models a configuration builds (the configuration itself is plain data in
/// orthotact-core's `model_spec`, which knows no model; this trait gives it its models).
pub trait BuildModel {
    /// An untrained model.
    fn build(&self) -> Box<dyn IntentModel>;
    /// Builds and trains.
    fn fit(&self, rows: &Rows) -> Result<Box<dyn IntentModel>>;
}

impl BuildModel for ModelConfig {
    fn build(&self) -> Box<dyn IntentModel> {
        match self {
            ModelConfig::Lda { shrinkage, input } => Box::new(LdaModel::new(*shrinkage, *input)),
            ModelConfig::Semiemg(c) => Box::new(SemiEmg::new(c.clone())),
            ModelConfig::Forest { trees, seed, input } => Box::new(Forest::for_input(*trees, *seed, *input)),
            ModelConfig::Transformer { width, epochs, seed, input } => {
                Box::new(TransformerClassifier::for_input(*input, *width, *epochs, *seed))
            }
            ModelConfig::Reactemg { epochs, seed, adapt } => {
                Box::new(super::reactemg::ReactModel::new(*epochs, *seed, *adapt))
            }
        }
    }

    fn fit(&self, rows: &Rows) -> Result<Box<dyn IntentModel>> {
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
        // The intents, or a data set's further classes (an imported LibEMG collection's).
        let classes = rows.y.iter().map(|l| l + 1).max().unwrap_or(0).max(CLASSES);
        self.lda = Some(Lda::fit(&rows.x, &rows.y, classes, self.shrinkage)?);
        Ok(())
    }

    fn predict_proba(&self, x: &[f64]) -> Vec<f64> {
        match &self.lda {
            Some(l) => l.predict_proba(x),
            None => vec![1.0 / CLASSES as f64; CLASSES],
        }
    }

    fn predict_proba_rows(&self, rows: &[Vec<f64>]) -> Result<Vec<Vec<f64>>> {
        let lda = self.lda.as_ref().ok_or_else(|| anyhow::anyhow!("the LDA is not trained"))?;
        Ok(rows.iter().map(|r| lda.predict_proba(r)).collect())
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
        if i > 0 && (s.len() - i).is_multiple_of(3) {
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
    /// A neural model's weights, beside the file (`iteration-1.safetensors`); older files kept
    /// them in `state`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weights: Option<String>,
}

const FORMAT: &str = "orthotact-intent-model";

pub fn save(model: &dyn IntentModel, provenance: Provenance, path: &Path) -> Result<()> {
    // Weights first, the JSON that vouches for them last (as every neural model file).
    let weights = match model.var_store() {
        Some(vs) => {
            let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
            let stem = path.file_stem().context("a model file needs a name")?.to_string_lossy();
            Some(super::store::save_weights(vs, dir, &stem)?)
        }
        None => None,
    };
    let file = ModelFile {
        format: FORMAT.into(),
        version: 1,
        config: model.config(),
        description: model.describe(),
        provenance,
        state: model.state(),
        weights,
    };
    let bytes = serde_json::to_vec_pretty(&file)?;
    fsutil::write_atomic(path, &bytes).with_context(|| format!("writing {}", path.display()))
}

pub fn load(path: &Path) -> Result<(Box<dyn IntentModel>, ModelFile)> {
    // A model file holds its weights as JSON: a forest of many trees runs to megabytes.
    let text = crate::files::read_regular_text(path, 1 << 30)?;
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
        ModelConfig::Forest { trees, seed, input } => Box::new(
            Forest::from_state(*trees, *seed, *input, file.state.clone())
                .with_context(|| format!("{}: field `state` is not a random forest", path.display()))?,
        ),
        ModelConfig::Transformer { width, epochs, seed, input } => Box::new(match &file.weights {
            Some(w) => TransformerClassifier::from_weights(
                *input,
                *width,
                *epochs,
                *seed,
                file.state.clone(),
                &super::store::weights_path(path, w),
            )?,
            None => TransformerClassifier::from_state(*input, *width, *epochs, *seed, file.state.clone())
                .with_context(|| format!("{}: field `state` is not this transformer's weights", path.display()))?,
        }),
        ModelConfig::Reactemg { epochs, seed, adapt } => {
            let weights = file.weights.as_deref().with_context(|| format!("{}: no weights file", path.display()))?;
            Box::new(
                super::reactemg::ReactModel::from_weights(
                    *epochs,
                    *seed,
                    *adapt,
                    &file.state,
                    &super::store::weights_path(path, weights),
                )
                .with_context(|| path.display().to_string())?,
            )
        }
    };
    Ok((model, file))
}

#[cfg(test)]
pub(crate) mod tests {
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

    /// The three window classifiers of ChatEMG's comparison, behind the one interface.
    #[test]
    fn every_window_model_learns_separable_windows() {
        let (train, test) = (blobs(240, 128, 1), blobs(90, 128, 2));
        let input = InputSpec::Window { samples: 16, pool: 1 };
        for config in [
            ModelConfig::Lda { shrinkage: Shrinkage::Auto, input },
            ModelConfig::Forest { trees: 20, seed: 1, input },
            ModelConfig::Transformer { width: 16, epochs: 15, seed: 1, input },
        ] {
            let model = config.fit(&train).unwrap();
            let accuracy = model.accuracy(&test).unwrap();
            assert!(accuracy > 0.9, "{} {accuracy}", model.describe());
            for p in model.predict_proba_rows(&test.x[..5]).unwrap() {
                assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-6, "{} {p:?}", model.kind());
            }
        }
        let err = LdaModel::new(Shrinkage::Auto, input).accuracy(&test).unwrap_err().to_string();
        assert!(err.contains("not trained"), "{err}");
    }

    #[test]
    fn a_transformer_keeps_its_weights_as_safetensors_and_older_files_still_load() {
        let dir = tempfile::tempdir().unwrap();
        let input = InputSpec::Window { samples: 16, pool: 1 };
        let rows = blobs(60, 128, 3);
        let model = ModelConfig::Transformer { width: 8, epochs: 2, seed: 1, input }.fit(&rows).unwrap();
        let path = dir.path().join("iteration-1.json");
        save(model.as_ref(), Provenance { samples: 60, ..Default::default() }, &path).unwrap();
        let weights = dir.path().join("iteration-1.safetensors");
        assert!(weights.exists(), "the weights lie beside the model file");
        assert_eq!(crate::session::fsutil::mode(&weights).unwrap() & 0o777, 0o600);
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.len() < 2_000 && text.contains("\"weights\": \"iteration-1.safetensors\""), "{text}");
        let (back, _) = load(&path).unwrap();
        assert_eq!(back.predict_proba_rows(&rows.x[..8]).unwrap(), model.predict_proba_rows(&rows.x[..8]).unwrap());
        assert_eq!(back.describe(), model.describe());

        // A file of the earlier format: the weights inline in `state`, no file beside it.
        let ModelConfig::Transformer { width, epochs, seed, input } = model.config() else { unreachable!() };
        let mut t = TransformerClassifier::for_input(input, width, epochs, seed);
        t.fit(&rows).unwrap();
        let old = ModelFile {
            format: FORMAT.into(),
            version: 1,
            config: t.config(),
            description: t.describe(),
            provenance: Provenance::default(),
            state: t.inline_state().unwrap(),
            weights: None,
        };
        let old_path = dir.path().join("old.json");
        std::fs::write(&old_path, serde_json::to_vec(&old).unwrap()).unwrap();
        let (back, _) = load(&old_path).unwrap();
        assert_eq!(back.predict_proba_rows(&rows.x[..8]).unwrap(), t.predict_proba_rows(&rows.x[..8]).unwrap());
        // A file whose weights went missing says which.
        std::fs::remove_file(&weights).unwrap();
        let err = format!("{:#}", load(&path).err().unwrap());
        assert!(err.contains("iteration-1.safetensors"), "{err}");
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

    /// Windows of 8 samples pooled by 2 whose intent shows as a raised channel pair.
    fn window_rows(n: usize, seed: u64) -> (Rows, InputSpec) {
        use rand::{RngExt, SeedableRng};
        let input = InputSpec::Window { samples: 8, pool: 2 };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut rows = Rows::default();
        for i in 0..n {
            let k = i % CLASSES;
            let x = (0..input.width())
                .map(|j| if (j % 8) / 2 == k { 0.8 } else { 0.0 } + rng.random_range(-0.4..0.4))
                .collect();
            rows.x.push(x);
            rows.y.push(k);
        }
        (rows, input)
    }

    #[test]
    fn window_models_learn_and_round_trip_through_their_files() {
        let dir = tempfile::tempdir().unwrap();
        let (rows, input) = window_rows(240, 1);
        let (test, _) = window_rows(60, 2);
        let configs = [
            ModelConfig::Lda { shrinkage: Shrinkage::Auto, input },
            ModelConfig::Forest { trees: 20, seed: 1, input },
            ModelConfig::Transformer { width: 16, epochs: 15, seed: 1, input },
        ];
        for config in configs {
            let model = config.fit(&rows).unwrap();
            assert_eq!(model.config(), config);
            let correct = test.x.iter().zip(&test.y).filter(|(x, y)| model.predict(x) == **y).count();
            assert!(correct > 54, "{}: {correct}/60", model.describe());
            let p = model.predict_proba(&test.x[0]);
            assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-6 && p.iter().all(|v| (0.0..=1.0).contains(v)), "{p:?}");
            let path = dir.path().join(format!("{}.json", model.kind()));
            save(model.as_ref(), Provenance::default(), &path).unwrap();
            let (back, _) = load(&path).unwrap();
            let copy = model.boxed_clone();
            for x in &test.x {
                assert_eq!(model.predict_proba(x), back.predict_proba(x), "{} reloads bit for bit", model.kind());
                assert_eq!(model.predict_proba(x), copy.predict_proba(x), "{} copies bit for bit", model.kind());
            }
            assert!(back.describe().contains("240 samples"), "{}", back.describe());
        }
    }

    #[test]
    fn a_window_model_refuses_rows_of_another_input() {
        let rows = blobs(30, 8, 1);
        let config = ModelConfig::Forest { trees: 5, seed: 0, input: InputSpec::Window { samples: 256, pool: 8 } };
        let err = config.fit(&rows).err().unwrap().to_string();
        assert!(err.contains("8 values") && err.contains("256"), "{err}");
    }

    #[test]
    fn window_models_parse_from_a_protocol_with_defaults() {
        let c: ModelConfig = toml::from_str("kind = \"forest\"").unwrap();
        assert_eq!(c, ModelConfig::Forest { trees: 50, seed: 0, input: InputSpec::Window { samples: 256, pool: 8 } });
        let c: ModelConfig =
            toml::from_str("kind = \"transformer\"\nepochs = 3\ninput = { window = { samples = 64, pool = 4 } }")
                .unwrap();
        assert_eq!(
            c,
            ModelConfig::Transformer {
                width: 32,
                epochs: 3,
                seed: 0,
                input: InputSpec::Window { samples: 64, pool: 4 }
            }
        );
    }

    #[test]
    fn group_separates_thousands() {
        assert_eq!([group(5), group(1234), group(1234567)], ["5", "1,234", "1,234,567"]);
    }
}
