//! The MetaEMG classifier: fully connected `8·window → 512 → 128 → 3` (softmax over intents).
//! `MlpConfig::small()` is the CPU configuration used by tests.

use tch::nn::{self, Module, OptimizerConfig};
use tch::{Device, Kind, Tensor};

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MlpConfig {
    pub channels: i64,
    pub window: i64,
    pub hidden: [i64; 2],
    pub classes: i64,
}

impl MlpConfig {
    /// The paper's configuration: 2 s windows at 100 Hz.
    pub fn paper() -> Self {
        MlpConfig { channels: 8, window: 200, hidden: [512, 128], classes: 3 }
    }

    pub fn small() -> Self {
        MlpConfig { channels: 8, window: 20, hidden: [32, 16], classes: 3 }
    }
}

pub struct IntentMlp {
    pub config: MlpConfig,
    pub vs: nn::VarStore,
    net: nn::Sequential,
}

impl IntentMlp {
    pub fn new(config: MlpConfig, device: Device) -> Self {
        let vs = nn::VarStore::new(device);
        let root = vs.root();
        let input = config.channels * config.window;
        let net = nn::seq()
            .add(nn::linear(&root / "fc1", input, config.hidden[0], Default::default()))
            .add_fn(|x| x.relu())
            .add(nn::linear(&root / "fc2", config.hidden[0], config.hidden[1], Default::default()))
            .add_fn(|x| x.relu())
            .add(nn::linear(&root / "out", config.hidden[1], config.classes, Default::default()));
        IntentMlp { config, vs, net }
    }

    /// Logits for windows shaped `[batch, window, channels]` (already scaled to [-1, 1]).
    pub fn logits(&self, windows: &Tensor) -> Tensor {
        self.net.forward(&windows.flatten(1, -1))
    }

    pub fn accuracy(&self, windows: &Tensor, labels: &Tensor) -> f64 {
        tch::no_grad(|| self.logits(windows).accuracy_for_logits(labels).double_value(&[]))
    }

    /// Plain supervised training with Adam; returns the loss of each epoch.
    pub fn fit(&mut self, windows: &Tensor, labels: &Tensor, epochs: usize, lr: f64) -> Vec<f64> {
        let mut opt = nn::Adam::default().build(&self.vs, lr).expect("Adam over the model's variables");
        (0..epochs)
            .map(|_| {
                let loss = self.logits(windows).cross_entropy_for_logits(labels);
                opt.backward_step(&loss);
                loss.double_value(&[])
            })
            .collect()
    }
}

/// Synthetic windows: each intent raises a different group of channels, plus noise. Used by tests
/// and benchmarks where no recording is at hand.
pub fn synthetic_windows(config: MlpConfig, per_class: i64, seed: i64, device: Device) -> (Tensor, Tensor) {
    tch::manual_seed(seed);
    let n = per_class * config.classes;
    let labels =
        Tensor::arange(config.classes, (Kind::Int64, device)).repeat_interleave_self_int(per_class, None, None);
    let mut pattern = vec![-0.8f32; (config.classes * config.channels) as usize];
    for class in 1..config.classes {
        for ch in 0..config.channels {
            if (ch + class) % 3 == 0 {
                pattern[(class * config.channels + ch) as usize] = 0.6;
            }
        }
    }
    let pattern = Tensor::from_slice(&pattern).view([config.classes, 1, config.channels]).to_device(device);
    let means = pattern.index_select(0, &labels).expand([n, config.window, config.channels], false);
    let noise = Tensor::randn([n, config.window, config.channels], (Kind::Float, device)) * 0.6;
    ((means + noise).clamp(-1.0, 1.0), labels)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn training_the_intent_mlp_raises_its_accuracy() {
        tch::manual_seed(1);
        let cfg = MlpConfig::small();
        let (x, y) = synthetic_windows(cfg, 64, 2, Device::Cpu);
        let (xt, yt) = synthetic_windows(cfg, 32, 3, Device::Cpu);
        let mut model = IntentMlp::new(cfg, Device::Cpu);
        let before = model.accuracy(&xt, &yt);
        let losses = model.fit(&x, &y, 30, 1e-2);
        let after = model.accuracy(&xt, &yt);
        assert!(losses.last() < losses.first(), "loss falls: {losses:?}");
        assert!(after > 0.9 && after > before + 0.3, "held-out accuracy {before:.2} → {after:.2}");
    }

    #[test]
    fn the_paper_configuration_has_the_published_shape() {
        let m = IntentMlp::new(MlpConfig::paper(), Device::Cpu);
        let x = Tensor::zeros([2, 200, 8], (Kind::Float, Device::Cpu));
        assert_eq!(m.logits(&x).size(), vec![2, 3]);
        let params: i64 = m.vs.trainable_variables().iter().map(|t| t.numel() as i64).sum();
        assert_eq!(params, 1600 * 512 + 512 + 512 * 128 + 128 + 128 * 3 + 3);
    }
}
