//! The discriminators' one training loop (TANDEM's CNN, TANDEM3D's PointNet++): whole episodes
//! held out for validation, Adam on minibatches in a seeded order, the weights of the epoch with
//! the lowest validation loss kept, early stopping, progress with cancel. Each network gives
//! only its minibatch loss and its evaluation.

use super::cnn::{EpochReport, TrainConfig, TrainReport};
use anyhow::{Result, bail};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use tch::Tensor;
use tch::nn::{self, OptimizerConfig};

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
