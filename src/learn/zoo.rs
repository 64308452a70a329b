//! Classifiers on whole windows (256 × 8 in ChatEMG's comparison): LDA and a random forest on the
//! flattened window (smartcore) and the transformer classifier (one 4-head attention block and a
//! 3-layer MLP, on tch). All learn from and score [`WindowSet`]s; the forest and the transformer
//! also sit behind [`IntentModel`] on window rows ([`InputSpec::Window`]) for the live pipeline
//! (LDA there is the plain LDA model with a window input).

use super::corpus::WindowSet;
use crate::intent::input::Rows;
use crate::intent::lda::Lda;
use crate::intent::model::{CLASSES, IntentModel, argmax, group};
use crate::model_spec::{InputSpec, ModelConfig, Shrinkage};
use anyhow::{Result, anyhow, bail};
use smartcore::ensemble::random_forest_classifier::{RandomForestClassifier, RandomForestClassifierParameters};
use smartcore::linalg::basic::matrix::DenseMatrix;
use std::sync::Arc;
use tch::nn::{self, Module, OptimizerConfig};
use tch::{Device, Kind, Tensor};

pub trait WindowClassifier {
    fn name(&self) -> &'static str;
    fn fit(&mut self, set: &WindowSet) -> Result<()>;
    /// Probabilities of relax, open, close for each window of `x` (`[n, T, C]`).
    fn proba(&self, x: &Tensor) -> Result<Vec<[f64; CLASSES]>>;

    /// The predicted intent of each window.
    fn predict(&self, x: &Tensor) -> Result<Vec<i64>> {
        Ok(self.proba(x)?.iter().map(|p| argmax(p) as i64).collect())
    }

    fn accuracy(&self, set: &WindowSet) -> Result<f64> {
        let pred = self.predict(&set.x)?;
        let truth: Vec<i64> = Vec::try_from(&set.y)?;
        Ok(pred.iter().zip(&truth).filter(|(a, b)| a == b).count() as f64 / truth.len().max(1) as f64)
    }
}

fn flattened(x: &Tensor) -> Result<Vec<Vec<f64>>> {
    let n = x.size()[0];
    let flat = x.reshape([n, -1]).to_kind(Kind::Double).to_device(Device::Cpu);
    let width = flat.size()[1] as usize;
    let values: Vec<f64> = Vec::try_from(flat.reshape([-1]))?;
    Ok(values.chunks(width).map(|c| c.to_vec()).collect())
}

/// Rows of a window input as `[n, T, C]` windows (the inverse of [`flattened`]).
fn windows_of(rows: &[Vec<f64>], input: InputSpec, device: Device) -> Tensor {
    let (steps, channels) = input.shape();
    let flat: Vec<f32> = rows.iter().flatten().map(|v| *v as f32).collect();
    Tensor::from_slice(&flat).view([rows.len() as i64, steps as i64, channels as i64]).to_device(device)
}

fn check_rows(rows: &Rows, input: InputSpec) -> Result<()> {
    input.check().map_err(|e| anyhow!(e))?;
    if rows.is_empty() {
        bail!("no training rows");
    }
    if let Some(bad) = rows.x.iter().find(|r| r.len() != input.width()) {
        bail!("a row has {} values where the {input:?} input has {}", bad.len(), input.width());
    }
    Ok(())
}

fn window_set(rows: &Rows, input: InputSpec) -> Result<WindowSet> {
    check_rows(rows, input)?;
    let y: Vec<i64> = rows.y.iter().map(|v| *v as i64).collect();
    Ok(WindowSet { x: windows_of(&rows.x, input, Device::Cpu), y: Tensor::from_slice(&y) })
}

/// LDA on flattened windows. A window has far more values than a support set has windows, so the
/// covariance is shrunk (Ledoit–Wolf by default). Behind [`IntentModel`] the same model is the
/// plain LDA model with a window input.
pub struct FlatLda {
    pub shrinkage: Shrinkage,
    model: Option<Lda>,
}

impl FlatLda {
    pub fn new(shrinkage: Shrinkage) -> Self {
        FlatLda { shrinkage, model: None }
    }
}

impl WindowClassifier for FlatLda {
    fn name(&self) -> &'static str {
        "LDA"
    }

    fn fit(&mut self, set: &WindowSet) -> Result<()> {
        let y: Vec<usize> = Vec::<i64>::try_from(&set.y)?.into_iter().map(|v| v as usize).collect();
        self.model = Some(Lda::fit(&flattened(&set.x)?, &y, CLASSES, self.shrinkage)?);
        Ok(())
    }

    fn proba(&self, x: &Tensor) -> Result<Vec<[f64; CLASSES]>> {
        let model = self.model.as_ref().ok_or_else(|| anyhow!("the LDA is not trained"))?;
        Ok(flattened(x)?.iter().map(|row| as_array(&model.predict_proba(row))).collect())
    }
}

fn as_array(p: &[f64]) -> [f64; CLASSES] {
    std::array::from_fn(|k| p.get(k).copied().unwrap_or(0.0))
}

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

impl WindowClassifier for Forest {
    fn name(&self) -> &'static str {
        "RF"
    }

    fn fit(&mut self, set: &WindowSet) -> Result<()> {
        self.fit_rows(&flattened(&set.x)?, &Vec::<i64>::try_from(&set.y)?)
    }

    fn proba(&self, x: &Tensor) -> Result<Vec<[f64; CLASSES]>> {
        self.proba_rows(&flattened(x)?)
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
        check_rows(rows, self.input)?;
        self.fit_rows(&rows.x, &y)
    }

    fn predict_proba(&self, x: &[f64]) -> Vec<f64> {
        match self.proba_rows(std::slice::from_ref(&x.to_vec())) {
            Ok(p) => p[0].to_vec(),
            Err(_) => vec![1.0 / CLASSES as f64; CLASSES],
        }
    }

    fn describe(&self) -> String {
        if self.members.is_empty() {
            return "random forest (untrained)".into();
        }
        format!(
            "random forest, {} trees on {}, {} samples",
            self.trees,
            describe_input(self.input),
            group(self.samples)
        )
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

/// "32 × 8 windows (256 samples pooled by 8)".
fn describe_input(input: InputSpec) -> String {
    match input {
        InputSpec::Window { samples, pool } => {
            let (t, c) = input.shape();
            format!("{t} × {c} windows ({samples} samples pooled by {pool})")
        }
        other => format!("{} {other:?} features", other.width()),
    }
}

/// The transformer classifier: channels → width, learned positions, one 4-head self-attention
/// block, mean over time, then a 3-layer MLP over the intents.
pub struct TransformerClassifier {
    pub vs: nn::VarStore,
    input_layer: nn::Linear,
    position: nn::Embedding,
    ln1: nn::LayerNorm,
    qkv: nn::Linear,
    out: nn::Linear,
    ln2: nn::LayerNorm,
    mlp: nn::Sequential,
    heads: i64,
    pub epochs: usize,
    pub lr: f64,
    pub batch: i64,
    /// Behind [`IntentModel`]: the rows it reads, its seed and how many it was trained on.
    pub input: InputSpec,
    pub seed: u64,
    samples: u64,
}

impl TransformerClassifier {
    pub fn new(window: i64, channels: i64, width: i64, seed: i64, device: Device) -> Self {
        tch::manual_seed(seed);
        let vs = nn::VarStore::new(device);
        let p = vs.root();
        let mlp = nn::seq()
            .add(nn::linear(&p / "mlp1", width, 2 * width, Default::default()))
            .add_fn(|x| x.gelu("none"))
            .add(nn::linear(&p / "mlp2", 2 * width, width, Default::default()))
            .add_fn(|x| x.gelu("none"))
            .add(nn::linear(&p / "mlp3", width, 3, Default::default()));
        TransformerClassifier {
            input_layer: nn::linear(&p / "input", channels, width, Default::default()),
            position: nn::embedding(&p / "pos", window, width, Default::default()),
            ln1: nn::layer_norm(&p / "ln1", vec![width], Default::default()),
            qkv: nn::linear(&p / "qkv", width, 3 * width, Default::default()),
            out: nn::linear(&p / "out", width, width, Default::default()),
            ln2: nn::layer_norm(&p / "ln2", vec![width], Default::default()),
            mlp,
            heads: 4,
            epochs: 20,
            lr: 1e-3,
            batch: 32,
            input: InputSpec::Window { samples: window as u16, pool: 1 },
            seed: seed as u64,
            samples: 0,
            vs,
        }
    }

    /// The live pipeline's transformer, on the CPU, for rows of `input`.
    pub fn for_input(input: InputSpec, width: i64, epochs: usize, seed: u64) -> Self {
        let (steps, channels) = input.shape();
        let mut t = TransformerClassifier::new(steps as i64, channels as i64, width, seed as i64, Device::Cpu);
        t.epochs = epochs;
        t.input = input;
        t
    }

    fn width(&self) -> i64 {
        self.input_layer.ws.size()[0]
    }

    /// An independent copy with the same weights and training settings (a pretrained model
    /// fine-tuned once per task).
    pub fn duplicate(&self) -> Result<Self> {
        let (window, channels) = (self.position.ws.size()[0], self.input_layer.ws.size()[1]);
        let mut copy = TransformerClassifier::new(window, channels, self.width(), 0, self.vs.device());
        copy.vs.copy(&self.vs)?;
        copy.epochs = self.epochs;
        copy.lr = self.lr;
        copy.batch = self.batch;
        copy.input = self.input;
        copy.seed = self.seed;
        copy.samples = self.samples;
        Ok(copy)
    }

    /// The weights as `name → (shape, values)`: a model file's state.
    fn weights_state(&self) -> Result<serde_json::Value> {
        let mut out = std::collections::BTreeMap::new();
        for (name, t) in self.vs.variables() {
            let values: Vec<f32> = Vec::try_from(t.to_device(Device::Cpu).to_kind(Kind::Float).reshape([-1]))?;
            out.insert(name, (t.size(), values));
        }
        Ok(serde_json::json!({ "samples": self.samples, "weights": out }))
    }

    pub fn from_state(
        input: InputSpec,
        width: i64,
        epochs: usize,
        seed: u64,
        state: serde_json::Value,
    ) -> Result<Self> {
        #[derive(serde::Deserialize)]
        struct State {
            samples: u64,
            weights: std::collections::BTreeMap<String, (Vec<i64>, Vec<f32>)>,
        }
        let s: State = serde_json::from_value(state)?;
        let mut t = TransformerClassifier::for_input(input, width, epochs, seed);
        let mut vars = t.vs.variables();
        if vars.len() != s.weights.len() {
            bail!("{} weight tensors where the configuration has {}", s.weights.len(), vars.len());
        }
        tch::no_grad(|| -> Result<()> {
            for (name, (shape, values)) in &s.weights {
                let var = vars.get_mut(name).ok_or_else(|| anyhow!("no weight `{name}` in this configuration"))?;
                if &var.size() != shape {
                    bail!("weight `{name}` is {shape:?}, the configuration needs {:?}", var.size());
                }
                var.copy_(&Tensor::from_slice(values).view(shape.as_slice()));
            }
            Ok(())
        })?;
        t.samples = s.samples;
        Ok(t)
    }

    fn logits(&self, x: &Tensor) -> Tensor {
        let (b, t, _) = x.size3().expect("[B, T, C]");
        let h = self.input_layer.forward(x) + self.position.forward(&Tensor::arange(t, (Kind::Int64, x.device())));
        let w = h.size()[2];
        let dh = w / self.heads;
        let qkv = self.qkv.forward(&self.ln1.forward(&h));
        let split = |i: i64| qkv.narrow(2, i * w, w).view([b, t, self.heads, dh]).transpose(1, 2);
        let att = (split(0).matmul(&split(1).transpose(-2, -1)) / (dh as f64).sqrt()).softmax(-1, Kind::Float);
        let y = att.matmul(&split(2)).transpose(1, 2).contiguous().view([b, t, w]);
        let h = &h + self.out.forward(&y);
        self.mlp.forward(&self.ln2.forward(&h).mean_dim(1, false, Kind::Float))
    }
}

impl WindowClassifier for TransformerClassifier {
    fn name(&self) -> &'static str {
        "transformer"
    }

    fn fit(&mut self, set: &WindowSet) -> Result<()> {
        let mut opt = nn::Adam::default().build(&self.vs, self.lr)?;
        let n = set.len();
        for _ in 0..self.epochs {
            let order = Tensor::randperm(n, (Kind::Int64, set.x.device()));
            let mut start = 0;
            while start < n {
                let len = self.batch.min(n - start);
                let idx = order.narrow(0, start, len);
                let loss =
                    self.logits(&set.x.index_select(0, &idx)).cross_entropy_for_logits(&set.y.index_select(0, &idx));
                opt.backward_step(&loss);
                start += len;
            }
        }
        self.samples = n as u64;
        Ok(())
    }

    fn proba(&self, x: &Tensor) -> Result<Vec<[f64; CLASSES]>> {
        let p = tch::no_grad(|| self.logits(x).softmax(-1, Kind::Double)).to_device(Device::Cpu);
        let flat: Vec<f64> = Vec::try_from(p.reshape([-1]))?;
        Ok(flat.chunks(CLASSES).map(as_array).collect())
    }
}

impl IntentModel for TransformerClassifier {
    fn kind(&self) -> &'static str {
        "transformer"
    }

    fn input(&self) -> InputSpec {
        self.input
    }

    fn fit(&mut self, rows: &Rows) -> Result<()> {
        let set = window_set(rows, self.input)?.to(self.vs.device());
        tch::manual_seed(self.seed as i64);
        WindowClassifier::fit(self, &set)
    }

    fn predict_proba(&self, x: &[f64]) -> Vec<f64> {
        let window = windows_of(std::slice::from_ref(&x.to_vec()), self.input, self.vs.device());
        match self.proba(&window) {
            Ok(p) => p[0].to_vec(),
            Err(_) => vec![1.0 / CLASSES as f64; CLASSES],
        }
    }

    fn describe(&self) -> String {
        if self.samples == 0 {
            return "transformer (untrained)".into();
        }
        format!(
            "transformer, width {} on {}, {} samples",
            self.width(),
            describe_input(self.input),
            group(self.samples)
        )
    }

    fn config(&self) -> ModelConfig {
        ModelConfig::Transformer { width: self.width(), epochs: self.epochs, seed: self.seed, input: self.input }
    }

    fn state(&self) -> serde_json::Value {
        self.weights_state().expect("weights read back from libtorch")
    }

    fn boxed_clone(&self) -> Box<dyn IntentModel> {
        Box::new(self.duplicate().expect("copying a variable store of the same shape"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Windows whose intent shows as a raised channel group.
    fn windows(n: i64, seed: i64) -> WindowSet {
        tch::manual_seed(seed);
        let y = Tensor::arange(n, (Kind::Int64, Device::Cpu)).remainder(3);
        let mut x = Tensor::randn([n, 16, 8], (Kind::Float, Device::Cpu)) * 0.3;
        let bump = Tensor::zeros([n, 16, 8], (Kind::Float, Device::Cpu));
        for k in 0..3 {
            let mask = y.eq(k).to_kind(Kind::Float).view([n, 1, 1]);
            let group = Tensor::zeros([1, 1, 8], (Kind::Float, Device::Cpu));
            let _ = group.narrow(2, k * 2, 2).fill_(1.0);
            x += &bump + &mask * &group;
        }
        WindowSet { x, y }
    }

    #[test]
    fn the_three_classifiers_learn_separable_windows() {
        let train = windows(240, 1);
        let test = windows(90, 2);
        let mut transformer = TransformerClassifier::new(16, 8, 16, 1, Device::Cpu);
        transformer.epochs = 15;
        let classifiers: [Box<dyn WindowClassifier>; 3] =
            [Box::new(FlatLda::new(Shrinkage::Auto)), Box::new(Forest::new(20, 1)), Box::new(transformer)];
        for mut c in classifiers {
            c.fit(&train).unwrap();
            let acc = c.accuracy(&test).unwrap();
            assert!(acc > 0.9, "{} {acc}", c.name());
            for p in c.proba(&test.x.narrow(0, 0, 5)).unwrap() {
                assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-6, "{} {p:?}", c.name());
            }
        }
    }

    #[test]
    fn the_forests_vote_shares_are_graded_probabilities() {
        let mut forest = Forest::new(20, 1);
        WindowClassifier::fit(&mut forest, &windows(240, 1)).unwrap();
        // Pure noise: the members disagree, so some window gets a share strictly between 0 and 1.
        let noise = Tensor::randn([40, 16, 8], (Kind::Float, Device::Cpu));
        let p = forest.proba(&noise).unwrap();
        assert!(p.iter().flatten().any(|v| *v > 0.0 && *v < 1.0), "{p:?}");
        assert!(p.iter().flatten().all(|v| (v * 10.0 - (v * 10.0).round()).abs() < 1e-9), "tenths of 10 members");
    }

    #[test]
    fn untrained_classifiers_say_so() {
        let x = windows(3, 0).x;
        let err = WindowClassifier::predict(&Forest::new(5, 0), &x).unwrap_err().to_string();
        assert!(err.contains("not trained"), "{err}");
        let err = FlatLda::new(Shrinkage::Auto).predict(&x).unwrap_err().to_string();
        assert!(err.contains("not trained"), "{err}");
    }
}
