//! The discriminators' one training loop (TANDEM's CNN, TANDEM3D's PointNet++): whole episodes
//! held out for validation, Adam on minibatches in a seeded order, the weights of the epoch with
//! the lowest validation loss kept, early stopping, progress with cancel. Each network gives
//! only its minibatch loss and its evaluation.

use anyhow::{Result, bail};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tch::Tensor;
use tch::nn::{self, OptimizerConfig};

/// How a discriminator trains: epochs at most, minibatch, Adam's rate, the share of episodes
/// held out, the patience of early stopping and the seed of the order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    pub epochs: usize,
    pub batch: usize,
    pub lr: f64,
    /// Fraction of the collection episodes held out.
    pub validation: f64,
    /// Epochs without a better validation loss before stopping.
    pub patience: usize,
    pub seed: i64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig { epochs: 8, batch: 64, lr: 1e-3, validation: 0.1, patience: 2, seed: 1 }
    }
}

/// One epoch's losses and held-out accuracy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochReport {
    pub train_loss: f64,
    pub validation_loss: f64,
    pub validation_accuracy: f64,
}

/// What a training did: every epoch, the one kept and the examples on each side.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainReport {
    pub epochs: Vec<EpochReport>,
    /// The epoch whose weights were kept (lowest validation loss), from 0.
    pub best_epoch: usize,
    pub train_grids: usize,
    pub validation_grids: usize,
}

/// A trained discriminator on disk, TANDEM's CNN or TANDEM3D's PointNet++ (`C` its network's
/// configuration, `K` the collection it trained on): `<name>.json` with `<name>.safetensors`
/// beside it, both 0600.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ModelFile<C, K> {
    pub format: String,
    pub version: u32,
    pub config: C,
    /// The objects' names, in class order.
    pub objects: Vec<String>,
    pub collection: K,
    pub training: TrainConfig,
    pub report: TrainReport,
    pub software: String,
    pub weights: String,
}

impl<C: Serialize, K: Serialize> ModelFile<C, K> {
    /// Writes the weights of `vs` as `<dir>/<name>.safetensors` and this header, under `format`
    /// and naming them, as `<dir>/<name>.json`; returns the header's path.
    pub fn save(
        &mut self,
        format: &str,
        vs: &nn::VarStore,
        dir: &std::path::Path,
        name: &str,
    ) -> Result<std::path::PathBuf> {
        use anyhow::Context;
        crate::session::fsutil::create_private_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        self.format = format.into();
        self.weights = crate::intent::store::save_weights(vs, dir, name)?;
        crate::intent::store::save_header(self, dir, name)
    }
}

/// The mean cross-entropy and accuracy over the examples `idx`, `batch` at a time: `logits`
/// gives a chunk's (without gradients), `labels` every example's class. The CNN and PointNet++
/// are evaluated by this one loop.
pub fn evaluate(
    idx: &[usize],
    batch: usize,
    labels: &[i64],
    device: tch::Device,
    logits: impl Fn(&[usize]) -> Tensor,
) -> Result<(f64, f64)> {
    let (mut loss, mut correct) = (0.0, 0usize);
    for chunk in idx.chunks(batch.max(1)) {
        let truth = Tensor::from_slice(&chunk.iter().map(|i| labels[*i]).collect::<Vec<_>>()).to_device(device);
        let logits = tch::no_grad(|| logits(chunk));
        loss += logits.cross_entropy_for_logits(&truth).double_value(&[]) * chunk.len() as f64;
        correct += logits.argmax(-1, false).eq_tensor(&truth).sum(tch::Kind::Int64).int64_value(&[]) as usize;
    }
    Ok((loss / idx.len() as f64, correct as f64 / idx.len() as f64))
}

/// Copies every variable of `src` into the same-named one of `dst` (both of one network's shape).
fn copy_weights(dst: &nn::VarStore, src: &nn::VarStore) -> Result<()> {
    let from = src.variables();
    tch::no_grad(|| -> Result<()> {
        for (name, mut var) in dst.variables() {
            let Some(value) = from.get(&name) else { bail!("no variable `{name}` to copy") };
            var.copy_(value);
        }
        Ok(())
    })
}

/// Trains the variables of `vs` on the samples `0..episodes.len()` (sample `i` from collection
/// episode `episodes[i]`). `best` is a twin store of the same variables, made by the caller
/// before any seeding (so its construction never moves torch's generator past the seed); `vs`
/// ends with the best epoch's weights (the weights before training when cancelled).
/// `loss(samples, rng)` is a minibatch's training loss (augmented as the network likes, with
/// `rng`); `evaluate(samples)` is (mean loss, accuracy) without gradients.
pub fn fit(
    vs: &nn::VarStore,
    best: &nn::VarStore,
    episodes: &[usize],
    cfg: &TrainConfig,
    mut loss: impl FnMut(&[usize], &mut ChaCha8Rng) -> Tensor,
    mut evaluate: impl FnMut(&[usize]) -> Result<(f64, f64)>,
    mut progress: impl FnMut(f64, String) -> bool,
) -> Result<TrainReport> {
    let count = episodes.iter().max().map_or(0, |m| m + 1);
    let held = ((count as f64 * cfg.validation).ceil() as usize).clamp(1, count.max(2) - 1);
    let (val, tr): (Vec<usize>, Vec<usize>) = (0..episodes.len()).partition(|i| episodes[*i] >= count - held);
    if tr.is_empty() || val.is_empty() {
        bail!("{} samples from {count} episodes are too few to train and validate on", episodes.len());
    }
    copy_weights(best, vs)?;
    tch::manual_seed(cfg.seed);
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed as u64);
    let mut opt = nn::Adam::default().build(vs, cfg.lr)?;
    let mut report =
        TrainReport { epochs: Vec::new(), best_epoch: 0, train_grids: tr.len(), validation_grids: val.len() };
    let mut best_loss = f64::INFINITY;
    let steps_per_epoch = tr.len().div_ceil(cfg.batch);
    let mut order = tr.clone();
    for epoch in 0..cfg.epochs {
        order.shuffle(&mut rng);
        let mut total = 0.0;
        for (s, chunk) in order.chunks(cfg.batch).enumerate() {
            let batch_loss = loss(chunk, &mut rng);
            opt.backward_step(&batch_loss);
            total += batch_loss.double_value(&[]) * chunk.len() as f64;
            let done = (epoch * steps_per_epoch + s + 1) as f64 / (cfg.epochs * steps_per_epoch) as f64;
            if s % 10 == 0
                && !progress(done, format!("epoch {}/{} · batch {}/{steps_per_epoch}", epoch + 1, cfg.epochs, s + 1))
            {
                copy_weights(vs, best)?;
                bail!("training cancelled (the weights are those before it, or of its best epoch)");
            }
        }
        let (validation_loss, validation_accuracy) = evaluate(&val)?;
        report.epochs.push(EpochReport { train_loss: total / tr.len() as f64, validation_loss, validation_accuracy });
        progress(
            (epoch + 1) as f64 / cfg.epochs as f64,
            format!(
                "epoch {}/{}: validation loss {validation_loss:.3}, accuracy {:.1} %",
                epoch + 1,
                cfg.epochs,
                validation_accuracy * 100.0
            ),
        );
        if validation_loss < best_loss {
            best_loss = validation_loss;
            report.best_epoch = epoch;
            copy_weights(best, vs)?;
        } else if epoch - report.best_epoch >= cfg.patience {
            break;
        }
    }
    copy_weights(vs, best)?;
    Ok(report)
}
