//! The transformer classifier: channels → width, learned positions, one 4-head self-attention
//! block, mean over time, then a 3-layer MLP over the intents (tch). ChatEMG's comparison trains
//! it on device tensors ([`TransformerClassifier::fit_windows`]); behind [`IntentModel`] it reads
//! window rows ([`InputSpec::Window`]) for the live pipeline.

use super::input::Rows;
use super::model::{CLASSES, IntentModel, argmax, group};
use crate::model_spec::{InputSpec, ModelConfig};
use anyhow::{Result, anyhow, bail};
use tch::nn::{self, Module, OptimizerConfig};
use tch::{Device, Kind, Tensor};

/// Rows of a window input as `[n, T, C]` windows.
fn windows_of(rows: &[Vec<f64>], input: InputSpec, device: Device) -> Tensor {
    let (steps, channels) = input.shape();
    let flat: Vec<f32> = rows.iter().flatten().map(|v| *v as f32).collect();
    Tensor::from_slice(&flat).view([rows.len() as i64, steps as i64, channels as i64]).to_device(device)
}

fn as_array(p: &[f64]) -> [f64; CLASSES] {
    std::array::from_fn(|k| p.get(k).copied().unwrap_or(0.0))
}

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

    /// The weights as `name → (shape, values)`, as model files held them before they were kept
    /// as safetensors beside the file (tests write such a file to read it back).
    #[cfg(test)]
    pub(crate) fn inline_state(&self) -> Result<serde_json::Value> {
        let mut out = std::collections::BTreeMap::new();
        for (name, t) in self.vs.variables() {
            let values: Vec<f32> = Vec::try_from(t.to_device(Device::Cpu).to_kind(Kind::Float).reshape([-1]))?;
            out.insert(name, (t.size(), values));
        }
        Ok(serde_json::json!({ "samples": self.samples, "weights": out }))
    }

    /// The model of a file whose weights are beside it (`state` holds the samples it was trained on).
    pub fn from_weights(
        input: InputSpec,
        width: i64,
        epochs: usize,
        seed: u64,
        state: serde_json::Value,
        weights: &std::path::Path,
    ) -> Result<Self> {
        #[derive(serde::Deserialize)]
        struct State {
            samples: u64,
        }
        let s: State = serde_json::from_value(state)?;
        let mut t = TransformerClassifier::for_input(input, width, epochs, seed);
        crate::intent::store::load_weights(&mut t.vs, weights)?;
        t.samples = s.samples;
        Ok(t)
    }

    /// The model of an older file, whose `state` holds the weights themselves.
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

impl TransformerClassifier {
    /// Trains on `[n, T, C]` windows and their labels where they are (on the GPU when there is
    /// one). The batches follow tch's global seed.
    pub fn fit_windows(&mut self, x: &Tensor, y: &Tensor) -> Result<()> {
        let mut opt = nn::Adam::default().build(&self.vs, self.lr)?;
        let n = y.size()[0];
        for _ in 0..self.epochs {
            let order = Tensor::randperm(n, (Kind::Int64, x.device()));
            let mut start = 0;
            while start < n {
                let len = self.batch.min(n - start);
                let idx = order.narrow(0, start, len);
                let loss = self.logits(&x.index_select(0, &idx)).cross_entropy_for_logits(&y.index_select(0, &idx));
                opt.backward_step(&loss);
                start += len;
            }
        }
        self.samples = n as u64;
        Ok(())
    }

    /// Probabilities of relax, open, close for each window of `x` (`[n, T, C]`).
    pub fn proba_windows(&self, x: &Tensor) -> Result<Vec<[f64; CLASSES]>> {
        let p = tch::no_grad(|| self.logits(x).softmax(-1, Kind::Double)).to_device(Device::Cpu);
        let flat: Vec<f64> = Vec::try_from(p.reshape([-1]))?;
        Ok(flat.chunks(CLASSES).map(as_array).collect())
    }

    /// The share of windows whose predicted intent is their label.
    pub fn accuracy_windows(&self, x: &Tensor, y: &Tensor) -> Result<f64> {
        let truth: Vec<i64> = Vec::try_from(y.to_device(Device::Cpu))?;
        let right = self.proba_windows(x)?.iter().zip(&truth).filter(|(p, t)| argmax(&p[..]) as i64 == **t).count();
        Ok(right as f64 / truth.len().max(1) as f64)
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
        rows.check(self.input)?;
        let device = self.vs.device();
        let x = windows_of(&rows.x, self.input, device);
        let y: Vec<i64> = rows.y.iter().map(|v| *v as i64).collect();
        let y = Tensor::from_slice(&y).to_device(device);
        tch::manual_seed(self.seed as i64);
        self.fit_windows(&x, &y)
    }

    fn predict_proba(&self, x: &[f64]) -> Vec<f64> {
        let window = windows_of(std::slice::from_ref(&x.to_vec()), self.input, self.vs.device());
        match self.proba_windows(&window) {
            Ok(p) => p[0].to_vec(),
            Err(_) => vec![1.0 / CLASSES as f64; CLASSES],
        }
    }

    fn predict_proba_rows(&self, rows: &[Vec<f64>]) -> Result<Vec<Vec<f64>>> {
        if self.samples == 0 {
            bail!("the transformer is not trained");
        }
        let windows = windows_of(rows, self.input, self.vs.device());
        Ok(self.proba_windows(&windows)?.iter().map(|p| p.to_vec()).collect())
    }

    fn describe(&self) -> String {
        if self.samples == 0 {
            return "transformer (untrained)".into();
        }
        format!("transformer, width {} on {}, {} samples", self.width(), self.input.describe(), group(self.samples))
    }

    fn config(&self) -> ModelConfig {
        ModelConfig::Transformer { width: self.width(), epochs: self.epochs, seed: self.seed, input: self.input }
    }

    fn state(&self) -> serde_json::Value {
        serde_json::json!({ "samples": self.samples })
    }

    fn var_store(&self) -> Option<&nn::VarStore> {
        Some(&self.vs)
    }

    fn boxed_clone(&self) -> Box<dyn IntentModel> {
        Box::new(self.duplicate().expect("copying a variable store of the same shape"))
    }
}
