//! TANDEM's CNN discriminator (METHODS.md): conv(32,3) → conv(64,3) → max-pool 2 → dropout .25 →
//! fc 128 → dropout .5 → fc N, softmax, on the grid's free and contact planes. `small` is the same
//! network narrower, for tests and for CPU tables; the configuration is saved with the weights.

pub use super::grids::{Collection, GridSet};
use super::world::{GRID, Grid, Shape};
use crate::tactile::discriminator::{Discriminator, Judgement};
use crate::tactile::fit::{TrainConfig, TrainReport};
use anyhow::{Context, Result, bail};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use tch::nn;
use tch::{Device, Kind, Tensor};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct CnnConfig {
    pub conv1: i64,
    pub conv2: i64,
    pub hidden: i64,
    pub classes: i64,
}

impl CnnConfig {
    pub fn paper(classes: i64) -> Self {
        CnnConfig { conv1: 32, conv2: 64, hidden: 128, classes }
    }

    /// Every width in range, so libtorch never meets a shape it would abort on (read from a
    /// model file's JSON, which anyone can edit).
    pub fn check(&self) -> Result<()> {
        use crate::tactile::cotrain::in_range;
        in_range("conv1", self.conv1, 1..=1024)?;
        in_range("conv2", self.conv2, 1..=1024)?;
        in_range("hidden", self.hidden, 1..=65_536)?;
        in_range("classes", self.classes, 1..=10_000)
    }

    /// About 15 times fewer multiply-adds than the paper's: the CPU configuration.
    pub fn small(classes: i64) -> Self {
        CnnConfig { conv1: 8, conv2: 16, hidden: 64, classes }
    }

    pub fn by_name(name: &str, classes: i64) -> Result<Self> {
        match name {
            "paper" => Ok(Self::paper(classes)),
            "small" => Ok(Self::small(classes)),
            other => bail!("unknown discriminator configuration `{other}` (small or paper)"),
        }
    }
}

pub struct Cnn {
    pub vs: nn::VarStore,
    pub config: CnnConfig,
    conv1: nn::Conv2D,
    conv2: nn::Conv2D,
    fc1: nn::Linear,
    fc2: nn::Linear,
}

/// Side of the feature map after two valid 3×3 convolutions and a 2×2 pool.
const POOLED: i64 = (GRID as i64 - 4) / 2;

impl Cnn {
    pub fn new(config: CnnConfig, seed: i64, device: Device) -> Cnn {
        // libtorch's one generator, held for the draws of this network's weights: another
        // thread's seeded work (a test, a job) must not interleave with them.
        let _seeded = crate::intent::seeded_torch(seed);
        let vs = nn::VarStore::new(device);
        let root = vs.root();
        let conv1 = nn::conv2d(&root / "conv1", 2, config.conv1, 3, Default::default());
        let conv2 = nn::conv2d(&root / "conv2", config.conv1, config.conv2, 3, Default::default());
        let fc1 = nn::linear(&root / "fc1", config.conv2 * POOLED * POOLED, config.hidden, Default::default());
        let fc2 = nn::linear(&root / "fc2", config.hidden, config.classes, Default::default());
        Cnn { vs, config, conv1, conv2, fc1, fc2 }
    }

    fn logits(&self, x: &Tensor, train: bool) -> Tensor {
        let h = x.apply(&self.conv1).relu().apply(&self.conv2).relu().max_pool2d_default(2).dropout(0.25, train);
        h.flatten(1, -1).apply(&self.fc1).relu().dropout(0.5, train).apply(&self.fc2)
    }

    fn batch(&self, grids: &[&Grid]) -> Tensor {
        self.batch_turned(grids, &[])
    }

    /// Grid `k` turned by `turns[k]` quarter turns (none where `turns` is short).
    fn batch_turned(&self, grids: &[&Grid], turns: &[u8]) -> Tensor {
        let mut flat = Vec::with_capacity(grids.len() * 2 * GRID * GRID);
        for (k, g) in grids.iter().enumerate() {
            match turns.get(k) {
                Some(t) if *t % 4 != 0 => flat.extend(g.rotated(*t).planes()),
                _ => flat.extend(g.planes()),
            }
        }
        Tensor::from_slice(&flat).view([grids.len() as i64, 2, GRID as i64, GRID as i64]).to_device(self.vs.device())
    }

    /// Softmax probabilities, one row per grid.
    pub fn probabilities(&self, grids: &[&Grid]) -> Result<Vec<Vec<f32>>> {
        if grids.is_empty() {
            return Ok(Vec::new());
        }
        let p = tch::no_grad(|| self.logits(&self.batch(grids), false).softmax(-1, Kind::Float)).to_device(Device::Cpu);
        let flat: Vec<f32> = Vec::try_from(p.reshape([-1]))?;
        Ok(flat.chunks(self.config.classes as usize).map(|c| c.to_vec()).collect())
    }
}

impl Discriminator for Cnn {
    fn name(&self) -> String {
        "cnn".into()
    }

    fn judge(&mut self, grids: &[&Grid]) -> Result<Vec<Judgement>> {
        Ok(self.probabilities(grids)?.into_iter().map(Judgement::from_probabilities).collect())
    }
}

/// Adam on cross-entropy, each grid turned by a random quarter turn (the object's rotation is
/// uniform, so this is four times the data for free); keeps the weights of the epoch with the
/// lowest validation loss.
/// `progress` gets the fraction done and a line to show; returning false cancels.
pub fn train(
    cnn: &mut Cnn,
    set: &GridSet,
    cfg: &TrainConfig,
    progress: impl FnMut(f64, String) -> bool,
) -> Result<TrainReport> {
    // The best epoch's weights are held in a twin network, made before `fit` seeds torch.
    let best = Cnn::new(cnn.config, 0, cnn.vs.device());
    let cnn: &Cnn = cnn;
    let loss = |chunk: &[usize], rng: &mut ChaCha8Rng| {
        let grids: Vec<&Grid> = chunk.iter().map(|i| &set.grids[*i]).collect();
        let labels =
            Tensor::from_slice(&chunk.iter().map(|i| set.labels[*i]).collect::<Vec<_>>()).to_device(cnn.vs.device());
        let turns: Vec<u8> = (0..chunk.len()).map(|_| rng.random_range(0..4u8)).collect();
        cnn.logits(&cnn.batch_turned(&grids, &turns), true).cross_entropy_for_logits(&labels)
    };
    let evaluate = |idx: &[usize]| evaluate(cnn, set, idx, cfg.batch);
    crate::tactile::fit::fit(&cnn.vs, &best.vs, &set.episodes, cfg, loss, evaluate, progress)
}

fn evaluate(cnn: &Cnn, set: &GridSet, idx: &[usize], batch: usize) -> Result<(f64, f64)> {
    crate::tactile::fit::evaluate(idx, batch, &set.labels, cnn.vs.device(), |chunk| {
        let grids: Vec<&Grid> = chunk.iter().map(|i| &set.grids[*i]).collect();
        cnn.logits(&cnn.batch(&grids), false)
    })
}

/// A trained CNN on disk.
pub type CnnFile = crate::tactile::fit::ModelFile<CnnConfig, Collection>;

pub const FORMAT: &str = "orthotact-tandem-cnn";

pub fn save(cnn: &Cnn, file: &CnnFile, dir: &Path, name: &str) -> Result<PathBuf> {
    file.clone().save(FORMAT, &cnn.vs, dir, name)
}

/// What `trials train-discriminator` asks for.
pub struct DiscriminatorRequest {
    pub shapes: Vec<Shape>,
    pub config: CnnConfig,
    pub collection: Collection,
    pub training: TrainConfig,
    /// `<dir>/<name>.json` (the weights go beside it).
    pub out: PathBuf,
    pub device: Device,
}

/// A discriminator trained and saved with its provenance.
pub struct TrainedDiscriminator {
    pub cnn: Cnn,
    pub file: CnnFile,
    /// The saved `.json`.
    pub path: PathBuf,
}

/// Collects the training grids (the first 30 % of the progress; kept in `<out stem>.grids.jsonl`
/// as they come, so a stopped training goes on from them), trains the CNN on them and saves it
/// with the collection, the training settings and the learning curve; the grids' file goes once
/// the network is saved. Stops early when the progress is cancelled, saving no network.
pub fn train_discriminator(req: DiscriminatorRequest, p: &crate::jobs::Progress) -> Result<TrainedDiscriminator> {
    let DiscriminatorRequest { shapes, config, collection, training, out, device } = req;
    let dir = out.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new(".")).to_path_buf();
    let stem = out.file_stem().context("the discriminator's file needs a name")?.to_string_lossy().into_owned();
    let episodes = collection.episodes;
    // The grids are kept as they are collected: a stopped training loses none of them.
    let cache = dir.join(format!("{stem}.grids.jsonl"));
    let (set, kept) = GridSet::collect_cached(&shapes, &collection, &cache, |k| {
        p.report(0.3 * k as f64 / episodes.max(1) as f64, format!("collecting grids: episode {k}/{episodes}"));
        !p.cancelled()
    })?;
    if kept > 0 {
        p.note(format!("{kept} of {episodes} episodes' grids read back from {}", cache.display()));
    }
    let done = set.episodes.last().map_or(0, |k| k + 1);
    if p.cancelled() {
        bail!(
            "stopped while collecting grids: the {done} of {episodes} episodes collected are kept in {}, and the next \
             try goes on from there",
            cache.display()
        );
    }
    // Grids come in seconds and the network trains for minutes: the time left is judged from
    // the training's own pace.
    p.phase_at(0.3);
    let mut cnn = Cnn::new(config, training.seed, device);
    let report = match train(&mut cnn, &set, &training, |f, what| {
        p.report(0.3 + 0.7 * f, what);
        !p.cancelled()
    }) {
        Err(_) if p.cancelled() => bail!(
            "stopped during training: no network saved; the {} grids are kept in {}, and the next try trains on them at once",
            set.grids.len(),
            cache.display()
        ),
        result => result?,
    };
    let file = CnnFile {
        format: String::new(),
        version: 1,
        config,
        objects: shapes.iter().map(|s| s.name.clone()).collect(),
        collection,
        training,
        report,
        software: crate::session::Software::current().version,
        weights: String::new(),
    };
    let path = save(&cnn, &file, &dir, &stem)?;
    // The network holds what the grids were for.
    if let Err(e) = std::fs::remove_file(&cache) {
        tracing::warn!("{}: not removed: {e}", cache.display());
    }
    Ok(TrainedDiscriminator { cnn, file, path })
}

pub fn load(json: &Path, device: Device) -> Result<(Cnn, CnnFile)> {
    let file: CnnFile = crate::intent::store::load_header(json, FORMAT, |f: &CnnFile| &f.format)?;
    file.config.check().with_context(|| format!("{}: config", json.display()))?;
    let mut cnn = Cnn::new(file.config, 0, device);
    let weights = crate::intent::store::weights_path(json, &file.weights);
    crate::intent::store::load_weights(&mut cnn.vs, &weights)?;
    Ok((cnn, file))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 35, item 13: a model file's widths are range-checked before libtorch meets them.
    #[test]
    fn configurations_out_of_range_are_refused_by_field() {
        assert!(CnnConfig::paper(10).check().is_ok() && CnnConfig::small(2).check().is_ok());
        for (bad, field) in [
            (CnnConfig { conv1: 0, ..CnnConfig::small(2) }, "conv1 0"),
            (CnnConfig { conv1: -1, ..CnnConfig::small(2) }, "conv1 -1"),
            (CnnConfig { conv2: 100_000_000, ..CnnConfig::small(2) }, "conv2 100000000"),
            (CnnConfig { hidden: 0, ..CnnConfig::small(2) }, "hidden 0"),
        ] {
            let err = bad.check().unwrap_err().to_string();
            assert!(err.starts_with(field), "{err}");
        }
    }

    fn shapes() -> Vec<Shape> {
        vec![Shape::rectangle("bar", 0.16, 0.02), Shape::rectangle("square", 0.06, 0.06)]
    }

    #[test]
    fn the_small_cnn_learns_a_bar_from_a_square_and_round_trips_bit_for_bit() {
        let shapes = shapes();
        let collection = Collection {
            explorers: vec!["edge-follower".into()],
            episodes: 24,
            noise: 0.0,
            seed: 3,
            per_episode: 12,
            max_actions: 200,
        };
        let dir = tempfile::tempdir().unwrap();
        let lines = std::sync::Arc::new(std::sync::Mutex::new(Vec::<(f64, String)>::new()));
        let seen = lines.clone();
        let progress = crate::jobs::Progress::to(move |f, what| seen.lock().unwrap().push((f, what)));
        let trained = train_discriminator(
            DiscriminatorRequest {
                shapes: shapes.clone(),
                config: CnnConfig::small(2),
                collection: collection.clone(),
                training: TrainConfig { epochs: 4, batch: 32, validation: 0.25, seed: 1, ..Default::default() },
                out: dir.path().join("cnn.json"),
                device: Device::Cpu,
            },
            &progress,
        )
        .unwrap();
        let report = &trained.file.report;
        assert_eq!(report.train_grids + report.validation_grids, 24 * 12);
        let best = &report.epochs[report.best_epoch];
        assert!(best.validation_accuracy > 0.8, "{report:?}");
        let lines = lines.lock().unwrap();
        assert!(lines.iter().any(|(_, l)| l.contains("collecting grids: episode 24/24")));
        assert!(lines.iter().any(|(_, l)| l.contains("validation loss")));
        assert!(lines.windows(2).all(|w| w[0].0 <= w[1].0), "progress only goes forward");

        let (again, back) = load(&trained.path, Device::Cpu).unwrap();
        assert_eq!(back.objects, ["bar", "square"]);
        assert_eq!(back.collection.episodes, 24);
        let set = GridSet::collect(&shapes, &collection, |_| true).unwrap();
        let grids: Vec<&Grid> = set.grids.iter().take(16).collect();
        assert_eq!(trained.cnn.probabilities(&grids).unwrap(), again.probabilities(&grids).unwrap());
        assert_eq!(crate::session::fsutil::mode(&trained.path).unwrap() & 0o777, 0o600);
    }

    #[test]
    fn a_training_stopped_keeps_its_grids_and_the_next_try_trains_on_them_at_once() {
        let shapes = shapes();
        let collection =
            Collection { explorers: vec!["edge-follower".into()], episodes: 8, max_actions: 80, ..Collection::small() };
        let dir = tempfile::tempdir().unwrap();
        let request = || DiscriminatorRequest {
            shapes: shapes.clone(),
            config: CnnConfig::small(2),
            collection: collection.clone(),
            training: TrainConfig { epochs: 1, batch: 32, validation: 0.25, seed: 1, ..Default::default() },
            out: dir.path().join("cnn.json"),
            device: Device::Cpu,
        };
        // Stopped at the training's first report.
        let stop = crate::jobs::Progress::until(|_, what| !what.contains("epoch"));
        let err = train_discriminator(request(), &stop).err().unwrap().to_string();
        let cache = dir.path().join("cnn.grids.jsonl");
        assert!(err.contains("no network saved") && err.contains(&cache.display().to_string()), "{err}");
        assert!(cache.exists() && !dir.path().join("cnn.json").exists());
        // The next try reads every episode back, collects none, and trains.
        let notes = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let into = notes.clone();
        let progress = crate::jobs::Progress::unwatched().with_notes(move |l| into.lock().unwrap().push(l));
        let trained = train_discriminator(request(), &progress).unwrap();
        assert!(notes.lock().unwrap().iter().any(|l| l.starts_with("8 of 8 episodes' grids read back")), "{notes:?}");
        assert!(trained.path.exists() && !cache.exists(), "the grids' file goes once the network is saved");
    }

    #[test]
    fn an_empty_collection_is_refused() {
        let spec = Collection { explorers: vec![], ..Collection::small() };
        assert!(GridSet::collect(&shapes(), &spec, |_| true).is_err());
        let spec = Collection { explorers: vec!["teleport".into()], episodes: 1, ..Collection::small() };
        let err = GridSet::collect(&shapes(), &spec, |_| true).err().unwrap();
        assert!(err.to_string().contains("teleport"), "{err}");
    }
}
