//! A per-timestep intent model after ReactEMG (Wang et al., 2025): an encoder-only transformer
//! over 3 s windows of the rectified envelope the live driver delivers, trained with masked
//! modelling of EMG and intent together and an intent label at every timestep.
//!
//! - Input: the envelope rows at about 100 Hz (raw 200 Hz recordings through the driver's
//!   transform, so the lab's envelope files and raw ones share one input), clipped and scaled
//!   to [−1, 1] as the other neural models read them, cut into patches of `patch` samples: one
//!   token per patch (75 tokens for 3 s at 100 Hz with patches of 4).
//! - Each token adds its EMG patch, its intent (relax, open, close or *masked*) and its position.
//!   Training masks the intent of every token in 80 % of the windows and of a random half of
//!   the tokens in the others, and hides a quarter of the EMG patches; the loss is the cross-entropy
//!   of every timestep whose intent was hidden plus the squared error of the hidden patches.
//!   Live and in `evaluate`, every intent is masked and the EMG is whole.
//! - A decision reads the window ending at the newest sample: no look-ahead, so the latency the
//!   metrics measure is the latency the orthosis would see. Attention is causal (a token sees
//!   itself and the ones before), so training meets every timestep as a decision does.
//! - Adaptation ([`Adapt`]): every weight, the intent head only, LoRA adapters of rank
//!   `lora_rank` on every linear layer (the pretrained weights frozen), none (zero-shot), or
//!   training from scratch on the fold alone.

use crate::intent::model::CLASSES;
use crate::signal::clip_scale;
use crate::vocab::CHANNELS;
use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use tch::nn::{self, Init};
use tch::{Device, Kind, Tensor};

/// The intent token that says "not given".
const MASKED: i64 = CLASSES as i64;

/// The share of training windows whose every intent is hidden, as live: the others hide a random
/// half, so the model also learns how intents follow each other, but mostly reads the EMG (with
/// half, it learnt to lean on its neighbours' intents and met the all-hidden live input unready).
const WHOLLY_MASKED: f64 = 0.8;

/// Changes with anything that makes a kept pretrained model different (the masking above).
pub const SCHEME: u32 = 3;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReactConfig {
    /// The window a decision reads, in seconds.
    pub window_s: f64,
    /// Samples per token.
    pub patch: i64,
    pub width: i64,
    pub layers: i64,
    pub heads: i64,
    pub lora_rank: i64,
}

impl Default for ReactConfig {
    fn default() -> Self {
        ReactConfig { window_s: 3.0, patch: 4, width: 128, layers: 2, heads: 4, lora_rank: 16 }
    }
}

impl ReactConfig {
    /// Every field in range, so libtorch never meets a shape it would abort on.
    pub fn check(&self) -> Result<()> {
        let ok = self.window_s.is_finite()
            && (0.1..=30.0).contains(&self.window_s)
            && (1..=50).contains(&self.patch)
            && (8..=1024).contains(&self.width)
            && (1..=12).contains(&self.layers)
            && (1..=32).contains(&self.heads)
            && self.width % self.heads == 0
            && (0..=256).contains(&self.lora_rank);
        if !ok {
            bail!(
                "reactemg configuration out of range: window_s 0.1–30, patch 1–50, width 8–1024 divisible by \
                 heads 1–32, layers 1–12, lora_rank 0–256 (got {self:?})"
            );
        }
        Ok(())
    }

    /// Samples in a window at `rate_hz`: a whole number of patches.
    pub fn window_samples(&self, rate_hz: f64) -> i64 {
        (((self.window_s * rate_hz) as i64) / self.patch).max(1) * self.patch
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    pub epochs: usize,
    pub lr: f64,
    pub batch: i64,
    /// Between training windows, seconds.
    pub stride_s: f64,
    pub seed: i64,
}

impl TrainConfig {
    pub fn check(&self) -> Result<()> {
        let ok = self.lr.is_finite()
            && self.lr > 0.0
            && self.lr < 1.0
            && (1..=4096).contains(&self.batch)
            && self.stride_s.is_finite()
            && self.stride_s >= 0.01
            && self.epochs <= 100_000;
        if !ok {
            bail!("reactemg training out of range: lr in (0, 1), batch 1–4096, stride_s ≥ 0.01, epochs ≤ 100000");
        }
        Ok(())
    }
}

pub use crate::model_spec::Adapt;

/// Which weights training under `adapt` moves, by name (`body.…` or `head.…`, adapters
/// `….lora_a|b`).
fn trains(adapt: Adapt, name: &str) -> bool {
    let lora = name.ends_with(".lora_a") || name.ends_with(".lora_b");
    match adapt {
        Adapt::Full | Adapt::Scratch => !lora,
        Adapt::Lora => lora,
        Adapt::Head => name.starts_with("head.") && !lora,
        Adapt::None => false,
    }
}

/// One recording (or part) as the model reads it: scaled envelope rows and their labels.
pub struct Series {
    pub emg: Vec<[f32; CHANNELS]>,
    pub labels: Vec<u8>,
    pub rate_hz: f64,
}

impl Series {
    /// From envelope rows as the store holds them.
    pub fn new(rows: impl IntoIterator<Item = ([f32; CHANNELS], u8)>, rate_hz: f64) -> Series {
        let (emg, labels) = rows.into_iter().map(|(e, l)| (e.map(clip_scale), l)).unzip();
        Series { emg, labels, rate_hz }
    }
}

/// A linear layer with an optional low-rank adapter beside it (zero until trained).
struct Linear {
    w: Tensor,
    b: Tensor,
    lora: Option<(Tensor, Tensor)>,
}

impl Linear {
    fn new(p: &nn::Path, name: &str, input: i64, output: i64, rank: i64) -> Linear {
        let p = p / name;
        let bound = 1.0 / (input as f64).sqrt();
        let w = p.var("weight", &[output, input], Init::Uniform { lo: -bound, up: bound });
        let b = p.var("bias", &[output], Init::Const(0.0));
        let lora = (rank > 0).then(|| {
            let a = p.var("lora_a", &[rank, input], Init::Randn { mean: 0.0, stdev: 0.01 });
            let b = p.var("lora_b", &[output, rank], Init::Const(0.0));
            (a, b)
        });
        Linear { w, b, lora }
    }

    fn forward(&self, x: &Tensor) -> Tensor {
        let y = x.matmul(&self.w.tr()) + &self.b;
        match &self.lora {
            Some((a, b)) => y + x.matmul(&a.tr()).matmul(&b.tr()),
            None => y,
        }
    }
}

struct Norm {
    w: Tensor,
    b: Tensor,
}

impl Norm {
    fn new(p: &nn::Path, name: &str, width: i64) -> Norm {
        let p = p / name;
        Norm { w: p.var("weight", &[width], Init::Const(1.0)), b: p.var("bias", &[width], Init::Const(0.0)) }
    }

    fn forward(&self, x: &Tensor) -> Tensor {
        x.layer_norm([self.w.size()[0]], Some(&self.w), Some(&self.b), 1e-5, false)
    }
}

struct Block {
    ln1: Norm,
    qkv: Linear,
    proj: Linear,
    ln2: Norm,
    ff1: Linear,
    ff2: Linear,
}

pub struct ReactEmg {
    pub vs: nn::VarStore,
    pub config: ReactConfig,
    input: Linear,
    intent: Tensor,
    emg_mask: Tensor,
    position: Tensor,
    blocks: Vec<Block>,
    ln: Norm,
    intent_head: Linear,
    emg_head: Linear,
    /// The envelope's rate the windows were sized for.
    pub rate_hz: f64,
}

impl ReactEmg {
    pub fn new(config: ReactConfig, rate_hz: f64, seed: i64, device: Device) -> Result<ReactEmg> {
        config.check()?;
        if !(rate_hz.is_finite() && (1.0..=10_000.0).contains(&rate_hz)) {
            bail!("reactemg: a rate of {rate_hz} Hz is out of range (1–10,000 Hz)");
        }
        let _seeded = super::seeded_torch(seed);
        let vs = nn::VarStore::new(device);
        let p = vs.root();
        let (w, r, patch) = (config.width, config.lora_rank, config.patch);
        let tokens = config.window_samples(rate_hz) / patch;
        let body = &p / "body";
        let blocks = (0..config.layers)
            .map(|k| {
                let b = &body / format!("block{k}");
                Block {
                    ln1: Norm::new(&b, "ln1", w),
                    qkv: Linear::new(&b, "qkv", w, 3 * w, r),
                    proj: Linear::new(&b, "proj", w, w, r),
                    ln2: Norm::new(&b, "ln2", w),
                    ff1: Linear::new(&b, "ff1", w, 2 * w, r),
                    ff2: Linear::new(&b, "ff2", 2 * w, w, r),
                }
            })
            .collect();
        let head = &p / "head";
        let normal = Init::Randn { mean: 0.0, stdev: 0.02 };
        Ok(ReactEmg {
            input: Linear::new(&body, "input", patch * CHANNELS as i64, w, r),
            intent: body.var("intent", &[CLASSES as i64 + 1, w], normal),
            emg_mask: body.var("emg_mask", &[w], normal),
            position: body.var("position", &[tokens, w], normal),
            blocks,
            ln: Norm::new(&body, "ln", w),
            intent_head: Linear::new(&head, "intent", w, patch * CLASSES as i64, r),
            emg_head: Linear::new(&head, "emg", w, patch * CHANNELS as i64, r),
            vs,
            config,
            rate_hz,
        })
    }

    /// Samples per window.
    pub fn window(&self) -> i64 {
        self.position.size()[0] * self.config.patch
    }

    /// `emg` `[B, T, C]`, `intents` `[B, N]` (token ids, [`MASKED`] where hidden), `hidden`
    /// `[B, N]` (1.0 where the EMG patch is hidden) → intent logits `[B, T, 3]` and the EMG
    /// patches' reconstruction `[B, N, P·C]`.
    fn forward(&self, emg: &Tensor, intents: &Tensor, hidden: &Tensor) -> (Tensor, Tensor) {
        let (b, t, _) = emg.size3().expect("[B, T, C]");
        let mut h = self.embed(emg, intents, hidden);
        for block in &self.blocks {
            h = self.block(block, &h, false);
        }
        let h = self.ln.forward(&h);
        (self.intent_head.forward(&h).view([b, t, CLASSES as i64]), self.emg_head.forward(&h))
    }

    /// The tokens `[B, N, W]`: each EMG patch (the mask where hidden), its intent, its position.
    fn embed(&self, emg: &Tensor, intents: &Tensor, hidden: &Tensor) -> Tensor {
        let (b, t, c) = emg.size3().expect("[B, T, C]");
        let (p, w) = (self.config.patch, self.config.width);
        let n = t / p;
        let patches = emg.view([b, n, p * c]);
        let keep = (hidden.ones_like() - hidden).unsqueeze(-1);
        self.input.forward(&(&patches * &keep))
            + hidden.unsqueeze(-1) * &self.emg_mask
            + self.intent.index_select(0, &intents.view([-1])).view([b, n, w])
            + &self.position
    }

    /// One block over the tokens `h` `[B, N, W]`; with `newest_only`, the newest token's output
    /// alone `[B, 1, W]` (a live decision reads nothing else from the last block).
    fn block(&self, block: &Block, h: &Tensor, newest_only: bool) -> Tensor {
        let (b, n, w) = h.size3().expect("[B, N, W]");
        let heads = self.config.heads;
        let dh = w / heads;
        let (from, len) = if newest_only { (n - 1, 1) } else { (0, n) };
        let qkv = block.qkv.forward(&block.ln1.forward(h));
        let split = |i: i64, from: i64, len: i64| {
            qkv.narrow(2, i * w, w).narrow(1, from, len).view([b, len, heads, dh]).transpose(1, 2)
        };
        let scores = split(0, from, len).matmul(&split(1, 0, n).transpose(-2, -1)) / (dh as f64).sqrt();
        // Causal: a token attends to itself and the tokens before it. A live decision reads the
        // newest token, which has nothing after it; trained causally, every timestep of every
        // window is supervised as that decision meets it (with full attention the model learnt
        // to lean on what comes next, which a decision never has). The newest sees every token.
        let scores = if newest_only {
            scores
        } else {
            scores.masked_fill(&Tensor::ones([n, n], (Kind::Bool, h.device())).triu(1), f64::NEG_INFINITY)
        };
        let y = scores.softmax(-1, Kind::Float).matmul(&split(2, 0, n)).transpose(1, 2).contiguous().view([b, len, w]);
        let h = h.narrow(1, from, len) + block.proj.forward(&y);
        &h + block.ff2.forward(&block.ff1.forward(&block.ln2.forward(&h)).gelu("none"))
    }

    /// Intent probabilities of every sample of each window `[B, T, C]` (every intent masked).
    pub fn probabilities(&self, emg: &Tensor) -> Tensor {
        let (b, t, _) = emg.size3().expect("[B, T, C]");
        let n = t / self.config.patch;
        let device = emg.device();
        let intents = Tensor::full([b, n], MASKED, (Kind::Int64, device));
        let hidden = Tensor::zeros([b, n], (Kind::Float, device));
        tch::no_grad(|| self.forward(emg, &intents, &hidden).0.softmax(-1, Kind::Float))
    }

    /// Trains the weights `adapt` moves on windows of `series`; `progress(fraction)` after each
    /// epoch, and a `false` from it stops. Returns the mean loss of the last epoch.
    pub fn train(
        &mut self,
        series: &[Series],
        adapt: Adapt,
        cfg: &TrainConfig,
        progress: &mut dyn FnMut(f64) -> bool,
    ) -> Result<f64> {
        cfg.check()?;
        let (emg, labels) = self.windows(series, cfg.stride_s);
        let n = labels.size()[0];
        if n == 0 || adapt == Adapt::None || cfg.epochs == 0 {
            return Ok(f64::NAN);
        }
        let mut named: Vec<(String, Tensor)> = self.vs.variables().into_iter().collect();
        named.sort_by(|a, b| a.0.cmp(&b.0));
        // Frozen weights take no gradient: the head alone trains in a fraction of the time.
        for (name, t) in &mut named {
            let _ = t.set_requires_grad(trains(adapt, name));
        }
        let params = named.iter().filter(|(name, _)| trains(adapt, name)).map(|(_, t)| t.shallow_clone()).collect();
        let result = self.train_params(&emg, &labels, params, cfg, progress);
        for (_, t) in &mut named {
            let _ = t.set_requires_grad(true);
        }
        result
    }

    fn train_params(
        &mut self,
        emg: &Tensor,
        labels: &Tensor,
        params: Vec<Tensor>,
        cfg: &TrainConfig,
        progress: &mut dyn FnMut(f64) -> bool,
    ) -> Result<f64> {
        let n = labels.size()[0];
        let mut adam = Adam::new(params, cfg.lr);
        let _seeded = super::seeded_torch(cfg.seed);
        let device = self.vs.device();
        let (patch, tokens) = (self.config.patch, self.position.size()[0]);
        let mut last = f64::NAN;
        for epoch in 0..cfg.epochs {
            let order = Tensor::randperm(n, (Kind::Int64, device));
            let (mut sum, mut batches) = (0.0, 0);
            let mut start = 0;
            while start < n {
                let len = cfg.batch.min(n - start);
                let idx = order.narrow(0, start, len);
                let (x, y) = (emg.index_select(0, &idx), labels.index_select(0, &idx));
                // The label each token carries: its last sample's.
                let token_labels = y.view([len, tokens, patch]).select(2, patch - 1);
                let whole = Tensor::rand([len, 1], (Kind::Float, device)).lt(WHOLLY_MASKED);
                let some = Tensor::rand([len, tokens], (Kind::Float, device)).lt(0.5);
                let intent_hidden = whole.logical_or(&some);
                let intents = token_labels.where_self(&intent_hidden.logical_not(), &Tensor::from(MASKED).to(device));
                let hidden = Tensor::rand([len, tokens], (Kind::Float, device)).lt(0.25).to_kind(Kind::Float);
                let (logits, recon) = self.forward(&x, &intents, &hidden);
                let step_hidden = intent_hidden.unsqueeze(-1).expand([len, tokens, patch], false).reshape([-1]);
                let ce = logits.reshape([-1, CLASSES as i64]).cross_entropy_loss::<Tensor>(
                    &y.reshape([-1]),
                    None,
                    tch::Reduction::None,
                    -100,
                    0.0,
                );
                let weight = step_hidden.to_kind(Kind::Float);
                let intent_loss = (&ce * &weight).sum(Kind::Float) / weight.sum(Kind::Float).clamp_min(1.0);
                let target = x.view([len, tokens, patch * CHANNELS as i64]);
                let sq: Tensor = (recon - target).square().mean_dim(-1, false, Kind::Float);
                let emg_loss = (&sq * &hidden).sum(Kind::Float) / hidden.sum(Kind::Float).clamp_min(1.0);
                let loss: Tensor = intent_loss + emg_loss * 0.5;
                adam.zero_grad();
                loss.backward();
                adam.step();
                sum += loss.double_value(&[]);
                batches += 1;
                start += len;
            }
            last = sum / batches.max(1) as f64;
            if !last.is_finite() {
                bail!("reactemg training diverged (loss {last}) at epoch {}", epoch + 1);
            }
            if !progress((epoch + 1) as f64 / cfg.epochs as f64) {
                bail!("stopped during training");
            }
        }
        Ok(last)
    }

    /// Training windows `[n, T, C]` and labels `[n, T]`, every `stride_s` through each series.
    fn windows(&self, series: &[Series], stride_s: f64) -> (Tensor, Tensor) {
        let t = self.window() as usize;
        let (mut x, mut y): (Vec<f32>, Vec<i64>) = (Vec::new(), Vec::new());
        for s in series {
            let stride = ((stride_s * s.rate_hz) as usize).max(1);
            let mut start = 0;
            while start + t <= s.emg.len() {
                x.extend(s.emg[start..start + t].iter().flatten());
                y.extend(s.labels[start..start + t].iter().map(|l| i64::from(*l)));
                start += stride;
            }
        }
        let n = (y.len() / t.max(1)) as i64;
        let device = self.vs.device();
        (
            Tensor::from_slice(&x).view([n, t as i64, CHANNELS as i64]).to_device(device),
            Tensor::from_slice(&y).view([n, t as i64]).to_device(device),
        )
    }

    /// One live decision: the intent probabilities of the newest of `recent` scaled rows (the
    /// window's length of them at most; fewer are padded with the oldest).
    pub fn decide(&self, recent: &[[f32; CHANNELS]]) -> Result<[f64; CLASSES]> {
        let t = self.window() as usize;
        let Some(first) = recent.first() else { bail!("reactemg: a decision needs at least one sample") };
        let skip = recent.len().saturating_sub(t);
        let mut x = Vec::with_capacity(t * CHANNELS);
        for _ in recent.len() - skip..t {
            x.extend_from_slice(first);
        }
        for row in &recent[skip..] {
            x.extend_from_slice(row);
        }
        x.truncate(t * CHANNELS);
        let device = self.vs.device();
        let emg = Tensor::from_slice(&x).view([1, t as i64, CHANNELS as i64]).to_device(device);
        let n = t as i64 / self.config.patch;
        let intents = Tensor::full([1, n], MASKED, (Kind::Int64, device));
        let hidden = Tensor::zeros([1, n], (Kind::Float, device));
        // Every block but the last over every token; the last only for the newest, whose last
        // sample is the decision's (the same numbers as the whole forward, a fraction of its cost).
        let p = tch::no_grad(|| {
            let mut h = self.embed(&emg, &intents, &hidden);
            let last = self.blocks.len().saturating_sub(1);
            for (k, block) in self.blocks.iter().enumerate() {
                h = self.block(block, &h, k == last);
            }
            let h = self.ln.forward(&h.narrow(1, h.size()[1] - 1, 1));
            let newest = self.intent_head.forward(&h).view([self.config.patch, CLASSES as i64]);
            newest.select(0, self.config.patch - 1).softmax(-1, Kind::Float)
        });
        let v = Vec::<f64>::try_from(p.to_device(Device::Cpu).to_kind(Kind::Double))?;
        Ok(std::array::from_fn(|k| v[k]))
    }

    /// The probabilities of every sample of `series` as decisions every `every` samples would
    /// give them: the window ending at each decision sample (the first ones padded with the
    /// first sample) gives that sample's probabilities and those of the samples since the
    /// previous decision. No look-ahead past the decision.
    pub fn predict_series(&self, series: &Series, every: usize) -> Result<Vec<Vec<f64>>> {
        let len = series.emg.len();
        let t = self.window() as usize;
        let every = every.max(1);
        let mut ends: Vec<usize> = (every - 1..len).step_by(every).collect();
        if ends.last() != Some(&(len.saturating_sub(1))) && len > 0 {
            ends.push(len - 1);
        }
        let mut out = vec![Vec::new(); len];
        let device = self.vs.device();
        for chunk in ends.chunks(64) {
            let mut x = Vec::with_capacity(chunk.len() * t * CHANNELS);
            for &end in chunk {
                for k in 0..t {
                    let at = (end + 1 + k).saturating_sub(t);
                    x.extend_from_slice(&series.emg[at.min(len - 1)]);
                }
            }
            let b = chunk.len() as i64;
            let emg = Tensor::from_slice(&x).view([b, t as i64, CHANNELS as i64]).to_device(device);
            let p = self.probabilities(&emg).to_device(Device::Cpu).to_kind(Kind::Double);
            let flat = Vec::<f64>::try_from(p.reshape([-1]))?;
            for (w, &end) in chunk.iter().enumerate() {
                let from = end + 1 - every.min(end + 1);
                for (row, slot) in out.iter_mut().enumerate().take(end + 1).skip(from) {
                    if slot.is_empty() {
                        let k = t - 1 - (end - row);
                        let at = (w * t + k) * CLASSES;
                        *slot = flat[at..at + CLASSES].to_vec();
                    }
                }
            }
        }
        Ok(out)
    }
}

/// Adam over chosen tensors (the rest of the model stays as it is).
struct Adam {
    params: Vec<Tensor>,
    m: Vec<Tensor>,
    v: Vec<Tensor>,
    step: i32,
    lr: f64,
}

impl Adam {
    fn new(params: Vec<Tensor>, lr: f64) -> Adam {
        let zeros = |p: &Tensor| p.zeros_like();
        Adam { m: params.iter().map(zeros).collect(), v: params.iter().map(zeros).collect(), params, step: 0, lr }
    }

    fn zero_grad(&mut self) {
        for p in &mut self.params {
            p.zero_grad();
        }
    }

    fn step(&mut self) {
        let (b1, b2, eps): (f64, f64, f64) = (0.9, 0.999, 1e-8);
        self.step += 1;
        let (c1, c2) = (1.0 - b1.powi(self.step), 1.0 - b2.powi(self.step));
        tch::no_grad(|| {
            for ((p, m), v) in self.params.iter_mut().zip(&mut self.m).zip(&mut self.v) {
                let g = p.grad();
                if !g.defined() {
                    continue;
                }
                *m = &*m * b1 + &g * (1.0 - b1);
                *v = &*v * b2 + g.square() * (1.0 - b2);
                let update = (&*m / c1) / ((&*v / c2).sqrt() + eps) * self.lr;
                let _ = p.f_sub_(&update);
            }
        });
    }
}

/// A model on disk: `<name>.json` (this header) beside `<name>.safetensors`, both 0600.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ReactFile {
    pub format: String,
    pub config: ReactConfig,
    pub rate_hz: f64,
    pub training: TrainConfig,
    /// What it was trained on (the corpus key and its recordings).
    pub corpus: String,
    pub recordings: Vec<String>,
    pub seconds: f64,
    pub weights: String,
}

pub const FORMAT: &str = "orthotact-reactemg";

pub fn save(model: &ReactEmg, header: &ReactFile, dir: &Path, name: &str) -> Result<PathBuf> {
    crate::session::fsutil::create_private_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut header = header.clone();
    header.format = FORMAT.into();
    header.weights = crate::intent::store::save_weights(&model.vs, dir, name)?;
    crate::intent::store::save_header(&header, dir, name)
}

/// Loads a model saved by [`save`]; a header or weights of another shape are refused, naming
/// the file.
pub fn load(json: &Path, want: &ReactConfig, device: Device) -> Result<(ReactEmg, ReactFile)> {
    let header: ReactFile = crate::intent::store::load_header(json, FORMAT, |h: &ReactFile| &h.format)?;
    if header.config != *want {
        bail!("{}: a model of another shape ({:?}; this evaluation needs {:?})", json.display(), header.config, want);
    }
    let mut model = ReactEmg::new(header.config, header.rate_hz, header.training.seed, device)
        .with_context(|| format!("{}", json.display()))?;
    let weights = crate::intent::store::weights_path(json, &header.weights);
    crate::intent::store::load_weights(&mut model.vs, &weights)?;
    Ok((model, header))
}

mod session;
pub use session::{LIVE_EVERY, ReactModel};

#[cfg(test)]
mod tests {
    use super::*;

    pub(super) fn tiny() -> ReactConfig {
        ReactConfig { window_s: 0.4, patch: 2, width: 16, layers: 1, heads: 2, lora_rank: 2 }
    }

    /// Channel 0 high = open, channel 1 high = close, at 50 Hz.
    pub(super) fn series(n: usize) -> Series {
        let rows = (0..n).map(|i| {
            let label = [0u8, 1, 0, 2][(i / 25) % 4];
            let mut e = [50.0f32; CHANNELS];
            if label == 1 {
                e[0] = 800.0;
            }
            if label == 2 {
                e[1] = 800.0;
            }
            (e, label)
        });
        Series::new(rows, 50.0)
    }

    fn cfg(epochs: usize) -> TrainConfig {
        TrainConfig { epochs, lr: 3e-3, batch: 16, stride_s: 0.1, seed: 3 }
    }

    #[test]
    fn learns_a_separable_intent_at_every_timestep() {
        let mut m = ReactEmg::new(tiny(), 50.0, 1, Device::Cpu).unwrap();
        let s = series(400);
        m.train(std::slice::from_ref(&s), Adapt::Scratch, &cfg(40), &mut |_| true).unwrap();
        let p = m.predict_series(&s, 10).unwrap();
        assert_eq!(p.len(), 400);
        let right = p.iter().zip(&s.labels).filter(|(p, l)| crate::intent::model::argmax(p) == **l as usize).count();
        assert!(right > 300, "{right} of 400");
    }

    #[test]
    fn adaptation_moves_only_what_it_says() {
        let s = series(200);
        for adapt in [Adapt::Head, Adapt::Lora, Adapt::None] {
            let mut m = ReactEmg::new(tiny(), 50.0, 1, Device::Cpu).unwrap();
            let before: std::collections::BTreeMap<String, Tensor> =
                m.vs.variables().into_iter().map(|(k, v)| (k, v.detach().copy())).collect();
            m.train(std::slice::from_ref(&s), adapt, &cfg(2), &mut |_| true).unwrap();
            for (name, now) in m.vs.variables() {
                let moved = now.not_equal_tensor(&before[&name]).any().int64_value(&[]) == 1;
                assert_eq!(moved, trains(adapt, &name), "{adapt:?}: {name}");
            }
        }
    }

    #[test]
    fn saves_loads_and_refuses_another_shape() {
        let dir = tempfile::tempdir().unwrap();
        let m = ReactEmg::new(tiny(), 50.0, 1, Device::Cpu).unwrap();
        let header = ReactFile {
            format: String::new(),
            config: tiny(),
            rate_hz: 50.0,
            training: cfg(1),
            corpus: "k".into(),
            recordings: vec![],
            seconds: 0.0,
            weights: String::new(),
        };
        let json = save(&m, &header, dir.path(), "m").unwrap();
        let (back, _) = load(&json, &tiny(), Device::Cpu).unwrap();
        let s = series(60);
        assert_eq!(m.predict_series(&s, 5).unwrap(), back.predict_series(&s, 5).unwrap());
        let wider = ReactConfig { width: 32, ..tiny() };
        let err = load(&json, &wider, Device::Cpu).err().unwrap();
        assert!(format!("{err:#}").contains("a model of another shape"), "{err:#}");
        // Weights of another shape under a matching header.
        let other = ReactEmg::new(wider, 50.0, 1, Device::Cpu).unwrap();
        crate::intent::store::save_weights(&other.vs, dir.path(), "m").unwrap();
        let err = load(&json, &tiny(), Device::Cpu).err().unwrap();
        assert!(format!("{err:#}").contains("m.safetensors"), "{err:#}");
    }

    #[test]
    fn a_live_decision_is_the_offline_prediction_of_its_sample() {
        // The decision's forward runs its last block for the newest token only: one and two
        // blocks give the whole forward's numbers.
        for layers in [1, 2] {
            let m = ReactEmg::new(ReactConfig { layers, ..tiny() }, 50.0, 1, Device::Cpu).unwrap();
            let s = series(100);
            let offline = m.predict_series(&s, 10).unwrap();
            for end in [9usize, 39, 99] {
                let live = m.decide(&s.emg[..=end]).unwrap();
                for (a, b) in live.iter().zip(&offline[end]) {
                    assert!((a - b).abs() < 1e-5, "{layers} layers, sample {end}: {live:?} against {:?}", offline[end]);
                }
            }
            assert!(m.decide(&[]).is_err());
        }
    }

    #[test]
    fn configurations_out_of_range_are_refused() {
        for bad in [
            ReactConfig { width: 0, ..tiny() },
            ReactConfig { heads: 3, ..tiny() },
            ReactConfig { window_s: f64::NAN, ..tiny() },
            ReactConfig { patch: 0, ..tiny() },
        ] {
            assert!(ReactEmg::new(bad, 50.0, 1, Device::Cpu).is_err(), "{bad:?}");
        }
        assert!(ReactEmg::new(tiny(), f64::INFINITY, 1, Device::Cpu).is_err());
    }
}
