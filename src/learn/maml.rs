//! MetaEMG: MAML over the fully connected intent classifier (METHODS.md). The network is written
//! functionally — its weights are a list of tensors — so the inner loop's adapted weights stay in
//! the autograd graph and the outer loss differentiates through them: true second-order MAML
//! (`Tensor::run_backward` with `create_graph`), or first-order MAML when asked.

use super::corpus::{Task, WindowSet};
use super::mlp::MlpConfig;
use crate::jobs::Progress;
use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;
use tch::nn::{self, OptimizerConfig};
use tch::{Device, Kind, Tensor};

/// The classifier as weights in a var store: `w1, b1, w2, b2, w3, b3`.
pub struct FunctionalMlp {
    pub config: MlpConfig,
    pub vs: nn::VarStore,
    pub params: Vec<Tensor>,
}

impl FunctionalMlp {
    pub fn new(config: MlpConfig, seed: i64, device: Device) -> Self {
        let _seeded = super::seeded_torch(seed);
        let vs = nn::VarStore::new(device);
        let root = vs.root();
        let dims = [config.channels * config.window, config.hidden[0], config.hidden[1], config.classes];
        let mut params = Vec::new();
        for (i, pair) in dims.windows(2).enumerate() {
            let (fan_in, fan_out) = (pair[0], pair[1]);
            // As torch.nn.Linear: uniform(±1/√fan_in) for weights and biases.
            let bound = 1.0 / (fan_in as f64).sqrt();
            params.push(root.var(
                &format!("w{}", i + 1),
                &[fan_in, fan_out],
                nn::Init::Uniform { lo: -bound, up: bound },
            ));
            params.push(root.var(&format!("b{}", i + 1), &[fan_out], nn::Init::Uniform { lo: -bound, up: bound }));
        }
        FunctionalMlp { config, vs, params }
    }

    /// An independent copy (a fine-tuned model must not change the meta-learned one).
    pub fn duplicate(&self) -> FunctionalMlp {
        let mut copy = FunctionalMlp::new(self.config, 0, self.vs.device());
        copy.vs.copy(&self.vs).expect("same architecture");
        copy
    }

    pub fn save(&self, path: &Path) -> Result<()> {
        self.vs.save(path).with_context(|| format!("writing {}", path.display()))
    }

    pub fn load(config: MlpConfig, path: &Path, device: Device) -> Result<FunctionalMlp> {
        let mut m = FunctionalMlp::new(config, 0, device);
        crate::intent::store::load_weights(&mut m.vs, path)?;
        Ok(m)
    }

    pub fn accuracy(&self, set: &WindowSet) -> f64 {
        tch::no_grad(|| forward(&self.params, &set.x).accuracy_for_logits(&set.y).double_value(&[]))
    }

    pub fn loss(&self, set: &WindowSet) -> f64 {
        tch::no_grad(|| loss(&self.params, set).double_value(&[]))
    }

    /// Supervised training with Adam in minibatches: the fine-tuning of MetaEMG and the baselines.
    pub fn fit(&mut self, set: &WindowSet, epochs: usize, lr: f64, batch: i64, seed: i64) -> Result<Vec<f64>> {
        let mut opt = nn::Adam::default().build(&self.vs, lr)?;
        let n = set.len();
        let mut losses = Vec::with_capacity(epochs);
        let _seeded = super::seeded_torch(seed);
        for _ in 0..epochs {
            let order = Tensor::randperm(n, (Kind::Int64, set.x.device()));
            let mut total = 0.0;
            let mut start = 0;
            while start < n {
                let len = batch.min(n - start);
                let idx = order.narrow(0, start, len);
                let part = WindowSet { x: set.x.index_select(0, &idx), y: set.y.index_select(0, &idx) };
                let l = loss(&self.params, &part);
                opt.backward_step(&l);
                total += l.double_value(&[]) * len as f64;
                start += len;
            }
            losses.push(total / n as f64);
        }
        Ok(losses)
    }
}

/// A neural model on disk: `<name>.safetensors` with the weights and `<name>.json` beside it with
/// the architecture, the training configuration and where it came from.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct NeuralModelFile {
    pub format: String,
    pub version: u32,
    pub architecture: String,
    pub config: MlpConfig,
    pub maml: Option<MamlConfig>,
    pub provenance: crate::intent::model::Provenance,
    /// The weights' file, relative to the JSON file's folder.
    pub weights: String,
}

const NEURAL_FORMAT: &str = "orthotact-neural-model";

/// Saves `model` as `dir/<name>.safetensors` + `dir/<name>.json`, both 0600; returns the JSON path.
pub fn save_model(
    model: &FunctionalMlp,
    maml: Option<&MamlConfig>,
    provenance: crate::intent::model::Provenance,
    dir: &Path,
    name: &str,
) -> Result<std::path::PathBuf> {
    let weights = crate::intent::store::save_weights(&model.vs, dir, name)?;
    let file = NeuralModelFile {
        format: NEURAL_FORMAT.into(),
        version: 1,
        architecture: "metaemg-mlp".into(),
        config: model.config,
        maml: maml.cloned(),
        provenance,
        weights,
    };
    crate::intent::store::save_header(&file, dir, name)
}

/// Loads what [`save_model`] wrote, from its JSON file.
pub fn load_model(json: &Path, device: Device) -> Result<(FunctionalMlp, NeuralModelFile)> {
    let file: NeuralModelFile =
        crate::intent::store::load_header(json, NEURAL_FORMAT, |f: &NeuralModelFile| &f.format)?;
    let weights = crate::intent::store::weights_path(json, &file.weights);
    Ok((FunctionalMlp::load(file.config, &weights, device)?, file))
}

/// Logits for windows `[n, window, channels]` under the given weights.
pub fn forward(params: &[Tensor], x: &Tensor) -> Tensor {
    let mut h = x.flatten(1, -1);
    for (i, pair) in params.chunks(2).enumerate() {
        h = h.matmul(&pair[0]) + &pair[1];
        if i + 1 < params.len() / 2 {
            h = h.relu();
        }
    }
    h
}

/// Cross-entropy in the weights' own precision (tch's `cross_entropy_for_logits` computes in
/// float32, which a finite-difference check in float64 would see).
pub fn loss(params: &[Tensor], set: &WindowSet) -> Tensor {
    let logits = forward(params, &set.x);
    let kind = logits.kind();
    logits.log_softmax(-1, kind).nll_loss(&set.y)
}

/// Adam's moment decay rates and its ε (torch's defaults, as the thesis's optimiser).
pub const ADAM_BETAS: (f64, f64) = (0.9, 0.999);
pub const ADAM_EPS: f64 = 1e-8;

/// The inner loop, and every method's adaptation at test time: `steps` full-batch Adam steps on
/// the support set from `params` (the thesis uses Adam in both loops). With `second_order` the
/// steps stay differentiable: the outer gradient sees the Hessian terms and Adam's moments. ε
/// sits inside the square root (√(v̂ + ε²) for √v̂ + ε): the same step where a gradient is not
/// tiny, and a finite derivative where it is exactly 0 (a dead unit's weights).
pub fn adapt(params: &[Tensor], support: &WindowSet, steps: usize, lr: f64, second_order: bool) -> Vec<Tensor> {
    let (b1, b2) = ADAM_BETAS;
    let mut fast: Vec<Tensor> = params.iter().map(|p| p.shallow_clone()).collect();
    let mut m: Vec<Tensor> = params.iter().map(|p| p.zeros_like().detach()).collect();
    let mut v: Vec<Tensor> = m.iter().map(|t| t.zeros_like()).collect();
    for t in 1..=steps {
        let l = loss(&fast, support);
        let grads = Tensor::run_backward(&[&l], &fast, true, second_order);
        let (c1, c2) = (1.0 - b1.powi(t as i32), 1.0 - b2.powi(t as i32));
        for (i, g) in grads.into_iter().enumerate() {
            let g = if second_order { g } else { g.detach() };
            m[i] = &m[i] * b1 + &g * (1.0 - b1);
            v[i] = &v[i] * b2 + &g * &g * (1.0 - b2);
            let step = (&m[i] / c1) / (&v[i] / c2 + ADAM_EPS * ADAM_EPS).sqrt();
            fast[i] = &fast[i] - step * lr;
        }
    }
    fast
}

/// The meta-objective of a batch of tasks: mean query loss after adapting on each support set.
pub fn meta_loss(params: &[Tensor], tasks: &[&Task], cfg: &MamlConfig) -> Tensor {
    let losses: Vec<Tensor> = tasks
        .iter()
        .map(|t| loss(&adapt(params, &t.support, cfg.inner_steps, cfg.inner_lr, cfg.second_order), &t.query))
        .collect();
    Tensor::stack(&losses, 0).mean(Kind::Float)
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MamlConfig {
    pub epochs: usize,
    /// Tasks per outer Adam step; 0 (the thesis's) accumulates the query-loss gradients of every
    /// training task and steps once per epoch.
    pub tasks_per_step: usize,
    /// Adam steps of the inner loop, at `inner_lr`.
    pub inner_steps: usize,
    pub inner_lr: f64,
    pub outer_lr: f64,
    /// The outer learning rate is multiplied by `decay` every `decay_every` epochs.
    pub decay: f64,
    pub decay_every: usize,
    pub second_order: bool,
    /// Adaptation at test time, for MetaEMG and every baseline alike: this many full-batch Adam
    /// steps on the support set at `inner_lr` ([`adapt`]).
    pub finetune_epochs: usize,
    /// The conventional pretraining's rate (minibatch Adam on the pooled tasks).
    #[serde(alias = "finetune_lr")]
    pub pretrain_lr: f64,
    pub batch: i64,
    pub seed: i64,
}

impl MamlConfig {
    /// The thesis: Adam in both loops, inner lr 1e-4, outer lr 5e-4 ×0.9 every 10 epochs, 50
    /// epochs, one outer step per epoch over every training task's query loss; 3 adaptation
    /// epochs at test time.
    pub fn paper() -> Self {
        MamlConfig {
            epochs: 50,
            tasks_per_step: 0,
            inner_steps: 3,
            inner_lr: 1e-4,
            outer_lr: 5e-4,
            decay: 0.9,
            decay_every: 10,
            second_order: true,
            finetune_epochs: 3,
            pretrain_lr: 5e-4,
            batch: 32,
            seed: 0,
        }
    }

    /// The CPU configuration: the thesis's loops and rates (issue 36: a CPU is no reason to
    /// change them); what differs is in [`crate::experiment::metaemg::Options::small`], the
    /// windows' stride.
    pub fn small() -> Self {
        MamlConfig::paper()
    }
}

/// Meta-trains `model` on `tasks`; returns the mean meta-loss of each epoch.
pub fn meta_train(
    model: &mut FunctionalMlp,
    tasks: &[Task],
    cfg: &MamlConfig,
    progress: &Progress,
) -> Result<Vec<f64>> {
    let mut opt = nn::Adam::default().build(&model.vs, cfg.outer_lr)?;
    let mut rng_order: Vec<usize> = (0..tasks.len()).collect();
    let mut curve = Vec::with_capacity(cfg.epochs);
    let mut lr = cfg.outer_lr;
    for epoch in 0..cfg.epochs {
        if epoch > 0 && cfg.decay_every > 0 && epoch % cfg.decay_every == 0 {
            lr *= cfg.decay;
            opt.set_lr(lr);
        }
        // A fixed, seeded shuffle per epoch keeps runs reproducible.
        let shift = (cfg.seed as usize).wrapping_add(epoch * 7919);
        rng_order.sort_by_key(|i| (i.wrapping_mul(2654435761).wrapping_add(shift)) % 1_000_003);
        let mut total = 0.0;
        let mut batches = 0;
        if cfg.tasks_per_step == 0 {
            // The thesis's outer loop: every task's query loss, its gradient accumulated one task
            // at a time (one graph in memory), then one step.
            opt.zero_grad();
            let n = rng_order.len().max(1) as f64;
            for i in &rng_order {
                let l = meta_loss(&model.params, &[&tasks[*i]], cfg);
                (&l / n).backward();
                total += l.double_value(&[]);
            }
            opt.step();
            batches = rng_order.len();
        } else {
            for chunk in rng_order.chunks(cfg.tasks_per_step) {
                let batch: Vec<&Task> = chunk.iter().map(|i| &tasks[*i]).collect();
                let l = meta_loss(&model.params, &batch, cfg);
                opt.backward_step(&l);
                total += l.double_value(&[]);
                batches += 1;
            }
        }
        curve.push(total / batches.max(1) as f64);
        progress.report(
            (epoch + 1) as f64 / cfg.epochs as f64,
            format!("meta-training epoch {}/{}: meta-loss {:.4}", epoch + 1, cfg.epochs, curve[epoch]),
        );
        if progress.cancelled() {
            break;
        }
    }
    Ok(curve)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny() -> MlpConfig {
        MlpConfig { channels: 2, window: 3, hidden: [4, 3], classes: 3 }
    }

    /// Random windows whose class shows in their mean level.
    fn set(n: i64, seed: i64, shift: f64) -> WindowSet {
        tch::manual_seed(seed);
        let y = Tensor::arange(n, (Kind::Int64, Device::Cpu)).remainder(3);
        let x = Tensor::randn([n, 3, 2], (Kind::Double, Device::Cpu)) * 0.3
            + (y.to_kind(Kind::Double) - 1.0 + shift).view([n, 1, 1]);
        WindowSet { x, y }
    }

    fn double_model() -> FunctionalMlp {
        let mut m = FunctionalMlp::new(tiny(), 3, Device::Cpu);
        m.vs.double();
        m.params = ["w1", "b1", "w2", "b2", "w3", "b3"].iter().map(|n| m.vs.variables()[*n].shallow_clone()).collect();
        m
    }

    #[test]
    fn the_second_order_meta_gradient_matches_finite_differences() {
        let m = double_model();
        let support = set(12, 1, 0.2);
        let query = set(12, 2, 0.2);
        let cfg = MamlConfig { inner_steps: 2, inner_lr: 0.05, second_order: true, ..MamlConfig::small() };
        let objective = |params: &[Tensor]| {
            let fast = adapt(params, &support, cfg.inner_steps, cfg.inner_lr, true);
            loss(&fast, &query)
        };
        let l = objective(&m.params);
        let grads = Tensor::run_backward(&[&l], &m.params, false, false);
        let first_order = {
            let fast = adapt(&m.params, &support, cfg.inner_steps, cfg.inner_lr, false);
            Tensor::run_backward(&[&loss(&fast, &query)], &m.params, false, false)
        };
        let eps = 1e-6;
        let mut max_rel = 0.0f64;
        let mut fo_differs = false;
        for (p, (g, g_fo)) in m.params.iter().zip(grads.iter().zip(&first_order)) {
            let n = p.numel() as i64;
            for i in 0..n.min(6) {
                let base = p.detach().copy();
                let bump = |d: f64| {
                    let shifted: Vec<Tensor> = m
                        .params
                        .iter()
                        .map(|q| {
                            if q.data_ptr() == p.data_ptr() {
                                let t = base.copy().view(-1);
                                let _ = t.get(i).g_add_scalar_(d);
                                t.view_as(&base).set_requires_grad(true)
                            } else {
                                q.detach().copy().set_requires_grad(true)
                            }
                        })
                        .collect();
                    objective(&shifted).double_value(&[])
                };
                let fd = (bump(eps) - bump(-eps)) / (2.0 * eps);
                let auto = g.view(-1).double_value(&[i]);
                let rel = (fd - auto).abs() / fd.abs().max(1e-6);
                max_rel = max_rel.max(rel);
                if (g_fo.view(-1).double_value(&[i]) - fd).abs() > 1e-4 * fd.abs().max(1e-3) {
                    fo_differs = true;
                }
            }
        }
        assert!(max_rel < 1e-5, "autograd vs finite differences: max relative difference {max_rel:e}");
        assert!(fo_differs, "the first-order gradient drops the Hessian terms, so it must differ");
    }

    #[test]
    fn a_meta_step_lowers_the_query_loss() {
        let mut m =
            FunctionalMlp::new(MlpConfig { channels: 2, window: 3, hidden: [16, 8], classes: 3 }, 5, Device::Cpu);
        let tasks: Vec<Task> = (0..6)
            .map(|i| Task {
                recording: super::super::corpus::RecordingRef {
                    subject: format!("S{i}"),
                    day: 1,
                    condition: crate::protocol::Condition::ARM_ON_TABLE_MOTOR_OFF,
                    path: Default::default(),
                },
                support: to_float(set(15, 10 + i, 0.1 * i as f64)),
                query: to_float(set(30, 20 + i, 0.1 * i as f64)),
            })
            .collect();
        let refs: Vec<&Task> = tasks.iter().collect();
        let cfg = MamlConfig {
            epochs: 1,
            tasks_per_step: 6,
            inner_steps: 1,
            inner_lr: 0.1,
            outer_lr: 0.01,
            ..MamlConfig::small()
        };
        let before = meta_loss(&m.params, &refs, &cfg).double_value(&[]);
        // The same starting weights, copied: no second draw from libtorch's shared generator.
        let mut whole = m.duplicate();
        meta_train(&mut m, &tasks, &cfg, &Progress::unwatched()).unwrap();
        let after = meta_loss(&m.params, &refs, &cfg).double_value(&[]);
        assert!(after < before, "meta-loss {before} → {after}");
        // The thesis's outer loop (every task's gradient accumulated, one step per epoch) takes the
        // same step as one batch of all six tasks.
        meta_train(&mut whole, &tasks, &MamlConfig { tasks_per_step: 0, ..cfg }, &Progress::unwatched()).unwrap();
        for (a, b) in m.params.iter().zip(&whole.params) {
            let diff = (a - b).abs().max().double_value(&[]);
            assert!(diff < 1e-6, "accumulated and batched steps differ by {diff}");
        }
    }

    fn to_float(s: WindowSet) -> WindowSet {
        WindowSet { x: s.x.to_kind(Kind::Float), y: s.y }
    }

    #[test]
    fn a_saved_model_keeps_its_config_and_provenance_beside_the_weights() {
        let dir = tempfile::tempdir().unwrap();
        let m = FunctionalMlp::new(tiny(), 4, Device::Cpu);
        let provenance = crate::intent::model::Provenance {
            recordings: vec!["recordings/it1_arm-on-table_motor-off_1.csv".into()],
            samples: 181,
            seed: Some(4),
            ..Default::default()
        };
        let json = save_model(&m, Some(&MamlConfig::small()), provenance.clone(), dir.path(), "metaemg").unwrap();
        for f in ["metaemg.json", "metaemg.safetensors"] {
            assert_eq!(crate::session::fsutil::mode(&dir.path().join(f)).unwrap() & 0o777, 0o600, "{f}");
        }
        let (back, file) = load_model(&json, Device::Cpu).unwrap();
        assert_eq!(file.config, tiny());
        assert_eq!(file.maml, Some(MamlConfig::small()));
        assert_eq!(file.provenance, provenance);
        assert!(m.params.iter().zip(&back.params).all(|(a, b)| a.equal(b)));
    }

    #[test]
    fn a_model_round_trips_through_safetensors_bit_for_bit() {
        let dir = tempfile::tempdir().unwrap();
        let m = FunctionalMlp::new(tiny(), 9, Device::Cpu);
        let path = dir.path().join("m.safetensors");
        m.save(&path).unwrap();
        let back = FunctionalMlp::load(tiny(), &path, Device::Cpu).unwrap();
        for (a, b) in m.params.iter().zip(&back.params) {
            assert!(a.equal(b));
        }
        let x = to_float(set(4, 1, 0.0));
        assert!(forward(&m.params, &x.x).equal(&forward(&back.params, &x.x)));
    }
}
