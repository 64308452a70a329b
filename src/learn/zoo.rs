//! Classifiers on whole windows (256 × 8 in ChatEMG's comparison): a random forest on the
//! flattened window (smartcore) and the transformer classifier (one 4-head attention block and a
//! 3-layer MLP, on tch). Both learn from and score [`WindowSet`]s.

use super::corpus::WindowSet;
use anyhow::{Result, anyhow};
use smartcore::ensemble::random_forest_classifier::{RandomForestClassifier, RandomForestClassifierParameters};
use smartcore::linalg::basic::matrix::DenseMatrix;
use tch::nn::{self, Module, OptimizerConfig};
use tch::{Device, Kind, Tensor};

pub trait WindowClassifier {
    fn name(&self) -> &'static str;
    fn fit(&mut self, set: &WindowSet) -> Result<()>;
    /// The predicted intent of each window.
    fn predict(&self, x: &Tensor) -> Result<Vec<i64>>;

    fn accuracy(&self, set: &WindowSet) -> Result<f64> {
        let pred = self.predict(&set.x)?;
        let truth: Vec<i64> = Vec::try_from(&set.y)?;
        Ok(pred.iter().zip(&truth).filter(|(a, b)| a == b).count() as f64 / truth.len().max(1) as f64)
    }
}

fn flattened(x: &Tensor) -> Result<Vec<Vec<f64>>> {
    let n = x.size()[0];
    let flat = x.reshape([n, -1]).to_kind(Kind::Double);
    let width = flat.size()[1] as usize;
    let values: Vec<f64> = Vec::try_from(flat.reshape([-1]))?;
    Ok(values.chunks(width).map(|c| c.to_vec()).collect())
}

/// A random forest on flattened windows.
pub struct Forest {
    pub trees: u16,
    pub seed: u64,
    model: Option<RandomForestClassifier<f64, i64, DenseMatrix<f64>, Vec<i64>>>,
}

impl Forest {
    pub fn new(trees: u16, seed: u64) -> Self {
        Forest { trees, seed, model: None }
    }
}

impl WindowClassifier for Forest {
    fn name(&self) -> &'static str {
        "RF"
    }

    fn fit(&mut self, set: &WindowSet) -> Result<()> {
        let x = DenseMatrix::from_2d_vec(&flattened(&set.x)?).map_err(|e| anyhow!("random forest: {e}"))?;
        let y: Vec<i64> = Vec::try_from(&set.y)?;
        let params = RandomForestClassifierParameters::default().with_n_trees(self.trees).with_seed(self.seed);
        self.model = Some(RandomForestClassifier::fit(&x, &y, params).map_err(|e| anyhow!("random forest: {e}"))?);
        Ok(())
    }

    fn predict(&self, x: &Tensor) -> Result<Vec<i64>> {
        let model = self.model.as_ref().ok_or_else(|| anyhow!("the random forest is not trained"))?;
        let x = DenseMatrix::from_2d_vec(&flattened(x)?).map_err(|e| anyhow!("random forest: {e}"))?;
        model.predict(&x).map_err(|e| anyhow!("random forest: {e}"))
    }
}

/// The transformer classifier: channels → width, learned positions, one 4-head self-attention
/// block, mean over time, then a 3-layer MLP over the intents.
pub struct TransformerClassifier {
    pub vs: nn::VarStore,
    input: nn::Linear,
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
            input: nn::linear(&p / "input", channels, width, Default::default()),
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
            vs,
        }
    }

    fn logits(&self, x: &Tensor) -> Tensor {
        let (b, t, _) = x.size3().expect("[B, T, C]");
        let h = self.input.forward(x) + self.position.forward(&Tensor::arange(t, (Kind::Int64, x.device())));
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
        Ok(())
    }

    fn predict(&self, x: &Tensor) -> Result<Vec<i64>> {
        Ok(Vec::try_from(tch::no_grad(|| self.logits(x).argmax(-1, false)))?)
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
            x = x + (&bump + &mask * &group);
        }
        WindowSet { x, y }
    }

    #[test]
    fn both_classifiers_learn_separable_windows() {
        let train = windows(240, 1);
        let test = windows(90, 2);
        let mut forest = Forest::new(20, 1);
        forest.fit(&train).unwrap();
        assert!(forest.accuracy(&test).unwrap() > 0.9, "forest");
        let mut transformer = TransformerClassifier::new(16, 8, 16, 1, Device::Cpu);
        transformer.epochs = 15;
        transformer.fit(&train).unwrap();
        let acc = transformer.accuracy(&test).unwrap();
        assert!(acc > 0.9, "transformer {acc}");
    }

    #[test]
    fn an_untrained_forest_says_so() {
        let err = Forest::new(5, 0).predict(&windows(3, 0).x).unwrap_err().to_string();
        assert!(err.contains("not trained"), "{err}");
    }
}
