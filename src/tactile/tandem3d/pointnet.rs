//! TANDEM3D's discriminator (METHODS.md): PointNet++ on the contact cloud. Two set-abstraction
//! modules (farthest-point sampling, ball-query grouping, a shared MLP, max over each group) and
//! a global one, feature 1024 → MLP head → one probability per object. Each point is its
//! position (relative to the cloud's centroid, in decimetres) and the surface normal there.
//! `small` is the same network narrower, for tests and CPU tables; the configuration is saved
//! with the weights. Sampling and grouping are geometry, done on the CPU per cloud; the network
//! sees the grouped points as tensors, so only the MLPs learn.
//!
//! Ours, where the thesis is silent: no batch normalisation (batches of a few clouds at trial
//! time); a cloud is resampled to a fixed size by repeating its points; an empty cloud is one
//! zero point (its judgement is the prior the network learnt for "nothing felt").

use super::episode::Episode3;
use super::explorers;
use super::objects::Object3;
use super::world::{Contact, Noise3, Reading3};
use crate::tactile::fit::{TrainConfig, TrainReport};
use anyhow::{Context, Result, bail};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use tch::nn::{self, Module};
use tch::{Device, Kind, Tensor};

/// Coordinates are fed in decimetres, so a 20 cm object spans about 2.
const SCALE: f32 = 10.0;

/// Features per point: position and normal (and, for the explorer, the finger's flag).
pub const FEATURES: i64 = 6;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SetAbstraction {
    /// Centroids kept (farthest-point sampling).
    pub centroids: usize,
    /// Ball-query radius (metres).
    pub radius: f32,
    /// Points per group.
    pub group: usize,
    pub mlp: Vec<i64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointNetConfig {
    /// Points a cloud is resampled to.
    pub points: usize,
    pub sa1: SetAbstraction,
    pub sa2: SetAbstraction,
    /// The global module's MLP; its last width is the feature.
    pub global: Vec<i64>,
    pub head: Vec<i64>,
    pub classes: i64,
    /// The explorer's input: one more point, the finger's tip with its axis, and a seventh
    /// feature flagging it; positions relative to the workspace's centre, not the cloud's.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub finger: bool,
}

impl PointNetConfig {
    /// PointNet++'s classification network (SSG) with the thesis's 1024 feature.
    pub fn paper(classes: i64) -> Self {
        PointNetConfig {
            points: 512,
            sa1: SetAbstraction { centroids: 128, radius: 0.02, group: 32, mlp: vec![64, 64, 128] },
            sa2: SetAbstraction { centroids: 32, radius: 0.05, group: 32, mlp: vec![128, 128, 256] },
            global: vec![256, 512, 1024],
            head: vec![512, 256],
            classes,
            finger: false,
        }
    }

    /// The CPU configuration: a quarter of the widths, a quarter of the points.
    pub fn small(classes: i64) -> Self {
        PointNetConfig {
            points: 128,
            sa1: SetAbstraction { centroids: 32, radius: 0.02, group: 16, mlp: vec![16, 16, 32] },
            sa2: SetAbstraction { centroids: 8, radius: 0.05, group: 16, mlp: vec![32, 32, 64] },
            global: vec![64, 128, 256],
            head: vec![128],
            classes,
            finger: false,
        }
    }

    pub fn by_name(name: &str, classes: i64) -> Result<Self> {
        match name {
            "paper" => Ok(Self::paper(classes)),
            "small" => Ok(Self::small(classes)),
            other => bail!("unknown discriminator configuration `{other}` (small or paper)"),
        }
    }

    /// Features per point.
    pub fn features(&self) -> i64 {
        FEATURES + i64::from(self.finger)
    }
}

impl PointNetConfig {
    /// Refuses sizes no network can have (a model file or checkpoint is outside bytes).
    pub fn check(&self) -> Result<()> {
        use crate::tactile::cotrain::in_range;
        in_range("points", self.points, 1..=1 << 16)?;
        for (name, sa) in [("sa1", &self.sa1), ("sa2", &self.sa2)] {
            in_range(&format!("{name}.centroids"), sa.centroids, 1..=1 << 16)?;
            in_range(&format!("{name}.group"), sa.group, 1..=1024)?;
            in_range(&format!("{name}.radius"), sa.radius, 1e-4..=10.0)?;
        }
        for (name, widths) in [("sa1.mlp", &self.sa1.mlp), ("sa2.mlp", &self.sa2.mlp), ("global", &self.global)] {
            if widths.is_empty() {
                bail!("{name}: no layer");
            }
        }
        for (name, widths) in
            [("sa1.mlp", &self.sa1.mlp), ("sa2.mlp", &self.sa2.mlp), ("global", &self.global), ("head", &self.head)]
        {
            for w in widths {
                in_range(name, *w, 1..=8192)?;
            }
        }
        in_range("classes", self.classes, 1..=1024)
    }
}

impl crate::tactile::cotrain::Classes for PointNetConfig {
    fn classes(&self) -> i64 {
        self.classes
    }

    fn check(&self) -> Result<()> {
        PointNetConfig::check(self)
    }
}

/// A stack of linear layers with ReLU, applied to the last dimension.
fn mlp(path: nn::Path, input: i64, widths: &[i64]) -> nn::Sequential {
    let mut seq = nn::seq();
    let mut last = input;
    for (k, w) in widths.iter().enumerate() {
        seq = seq.add(nn::linear(&path / format!("l{k}"), last, *w, Default::default())).add_fn(|x| x.relu());
        last = *w;
    }
    seq
}

pub struct PointNet {
    pub vs: nn::VarStore,
    pub config: PointNetConfig,
    sa1: nn::Sequential,
    sa2: nn::Sequential,
    global: nn::Sequential,
    head: nn::Sequential,
    out: nn::Linear,
}

impl PointNet {
    pub fn new(config: PointNetConfig, seed: i64, device: Device) -> PointNet {
        // libtorch's one generator, held for the draws of this network's weights: another
        // thread's seeded work (a test, a job) must not interleave with them.
        let _seeded = crate::intent::seeded_torch(seed);
        let vs = nn::VarStore::new(device);
        let root = vs.root();
        let sa1 = mlp(&root / "sa1", 3 + config.features(), &config.sa1.mlp);
        let c1 = *config.sa1.mlp.last().unwrap_or(&config.features());
        let sa2 = mlp(&root / "sa2", 3 + c1, &config.sa2.mlp);
        let c2 = *config.sa2.mlp.last().unwrap_or(&c1);
        let global = mlp(&root / "global", 3 + c2, &config.global);
        let feature = *config.global.last().unwrap_or(&c2);
        let head = mlp(&root / "head", feature, &config.head);
        let last = *config.head.last().unwrap_or(&feature);
        // The explorer's actor starts near uniform, as PPO implementations (and TANDEM's) do.
        let small = nn::LinearConfig { ws_init: nn::Init::Randn { mean: 0.0, stdev: 0.01 }, ..Default::default() };
        let out =
            nn::linear(&root / "out", last, config.classes, if config.finger { small } else { Default::default() });
        PointNet { vs, config, sa1, sa2, global, head, out }
    }

    pub fn logits(&self, clouds: &[&[Contact]], train: bool) -> Tensor {
        // Points: every cloud resampled to `points`, centred on its centroid.
        let points: Vec<[f32; 6]> = clouds.iter().flat_map(|c| resample(c, self.config.points)).collect();
        let flat: Vec<f32> = points.into_iter().flatten().collect();
        let n = self.config.points as i64;
        let points = Tensor::from_slice(&flat).view([clouds.len() as i64, n, FEATURES]);
        self.features(&points, train).apply(&self.out)
    }

    /// The head's output for a batch of resampled clouds `[b, points, features]`, each point's
    /// position its first three features.
    pub fn features(&self, points: &Tensor, train: bool) -> Tensor {
        let device = self.vs.device();
        let (b, n) = (points.size()[0], points.size()[1]);
        let cpu: Vec<f32> =
            Vec::try_from(points.narrow(2, 0, 3).to_device(Device::Cpu).contiguous().reshape([-1])).unwrap_or_default();
        let xyz: Vec<Vec<[f32; 3]>> =
            cpu.chunks(3 * n as usize).map(|c| c.chunks(3).map(|q| [q[0], q[1], q[2]]).collect()).collect();
        let features = points.to_device(device);
        let (xyz1, f1) = abstraction(&xyz, &features, &self.config.sa1, &self.sa1, device);
        let (xyz2, f2) = abstraction(&xyz1, &f1, &self.config.sa2, &self.sa2, device);
        // The global module: every remaining point, its position beside its feature.
        let pos: Vec<f32> = xyz2.iter().flatten().flatten().copied().collect();
        let pos = Tensor::from_slice(&pos).view([b, xyz2[0].len() as i64, 3]).to_device(device);
        let g = self.global.forward(&Tensor::cat(&[pos, f2], -1)).amax([1], false);
        self.head.forward(&g).dropout(0.4, train)
    }

    /// The last layer, on [`PointNet::features`]' output.
    pub fn out(&self, features: &Tensor) -> Tensor {
        features.apply(&self.out)
    }

    /// Softmax probabilities, one row per cloud.
    pub fn probabilities(&self, clouds: &[&[Contact]]) -> Result<Vec<Vec<f32>>> {
        if clouds.is_empty() {
            return Ok(Vec::new());
        }
        let p = tch::no_grad(|| self.logits(clouds, false).softmax(-1, Kind::Float)).to_device(Device::Cpu);
        let flat: Vec<f32> = Vec::try_from(p.reshape([-1]))?;
        Ok(flat.chunks(self.config.classes as usize).map(|c| c.to_vec()).collect())
    }
}

impl crate::tactile::discriminator::Discriminator<[Contact]> for PointNet {
    fn name(&self) -> String {
        "pointnet".into()
    }

    fn judge(&mut self, clouds: &[&[Contact]]) -> Result<Vec<crate::tactile::discriminator::Judgement>> {
        let p = self.probabilities(clouds)?;
        Ok(p.into_iter().map(crate::tactile::discriminator::Judgement::from_probabilities).collect())
    }
}

/// A cloud as `points` rows of position (centred, decimetres) and normal; points are repeated in
/// order to fill it, and an empty cloud is zeros.
pub fn resample(cloud: &[Contact], points: usize) -> Vec<[f32; 6]> {
    if cloud.is_empty() {
        return vec![[0.0; 6]; points];
    }
    let centroid = cloud.iter().map(|c| c.point).sum::<parry3d::math::Vec3>() / cloud.len() as f32;
    // Spread over the cloud rather than its first points, when it has more than `points`.
    (0..points)
        .map(|k| {
            let c = &cloud[if cloud.len() > points { k * cloud.len() / points } else { k % cloud.len() }];
            let p = (c.point - centroid) * SCALE;
            [p.x, p.y, p.z, c.normal.x, c.normal.y, c.normal.z]
        })
        .collect()
}

/// Farthest-point sampling: `k` indices of `xyz`, the first point first, then each the farthest
/// from those chosen (deterministic).
pub fn farthest_points(xyz: &[[f32; 3]], k: usize) -> Vec<usize> {
    let mut chosen = Vec::with_capacity(k);
    if xyz.is_empty() {
        return chosen;
    }
    let mut nearest = vec![f32::INFINITY; xyz.len()];
    let mut next = 0usize;
    for _ in 0..k {
        chosen.push(next);
        let p = xyz[next];
        let mut far = (0, -1.0f32);
        for (i, q) in xyz.iter().enumerate() {
            let d = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
            nearest[i] = nearest[i].min(d);
            if nearest[i] > far.1 {
                far = (i, nearest[i]);
            }
        }
        next = far.0;
    }
    chosen
}

/// The first `group` points within `radius` of `centre` (in order), the nearest point repeated to
/// fill the group (the centre itself is a point of the cloud, so there is always one).
pub fn ball_query(xyz: &[[f32; 3]], centre: [f32; 3], radius: f32, group: usize) -> Vec<usize> {
    let r2 = radius * radius;
    let mut found: Vec<usize> = xyz
        .iter()
        .enumerate()
        .filter(|(_, q)| (centre[0] - q[0]).powi(2) + (centre[1] - q[1]).powi(2) + (centre[2] - q[2]).powi(2) <= r2)
        .map(|(i, _)| i)
        .take(group)
        .collect();
    if found.is_empty() {
        let nearest = xyz
            .iter()
            .enumerate()
            .map(|(i, q)| (i, (centre[0] - q[0]).powi(2) + (centre[1] - q[1]).powi(2) + (centre[2] - q[2]).powi(2)))
            .fold((0, f32::INFINITY), |a, b| if b.1 < a.1 { b } else { a })
            .0;
        found.push(nearest);
    }
    let first = found[0];
    found.resize(group, first);
    found
}

/// One set-abstraction module over a batch: centroids by farthest-point sampling, groups by
/// ball query, each group's points (relative to their centroid) with their features through the
/// shared MLP, max over the group. Positions are in the network's units (decimetres).
fn abstraction(
    xyz: &[Vec<[f32; 3]>],
    features: &Tensor,
    sa: &SetAbstraction,
    mlp: &nn::Sequential,
    device: Device,
) -> (Vec<Vec<[f32; 3]>>, Tensor) {
    let (b, n) = (xyz.len(), xyz[0].len());
    let (m, g) = (sa.centroids.min(n), sa.group);
    let radius = sa.radius * SCALE;
    let mut index = Vec::with_capacity(b * m * g);
    let mut local = Vec::with_capacity(b * m * g * 3);
    let mut centres = Vec::with_capacity(b);
    for (k, cloud) in xyz.iter().enumerate() {
        let chosen: Vec<[f32; 3]> = farthest_points(cloud, m).into_iter().map(|i| cloud[i]).collect();
        for c in &chosen {
            for i in ball_query(cloud, *c, radius, g) {
                index.push((k * n + i) as i64);
                local.extend([cloud[i][0] - c[0], cloud[i][1] - c[1], cloud[i][2] - c[2]]);
            }
        }
        centres.push(chosen);
    }
    let c = features.size()[2];
    let index = Tensor::from_slice(&index).to_device(device);
    let grouped = features.reshape([(b * n) as i64, c]).index_select(0, &index).view([b as i64, m as i64, g as i64, c]);
    let local = Tensor::from_slice(&local).view([b as i64, m as i64, g as i64, 3]).to_device(device);
    let out = mlp.forward(&Tensor::cat(&[local, grouped], -1)).amax([2], false);
    (centres, out)
}

/// Partial contact clouds with the object they came from: the discriminator's training data.
#[derive(Default)]
pub struct CloudSet {
    pub clouds: Vec<Vec<Contact>>,
    pub labels: Vec<i64>,
    /// The collection episode of each cloud, so validation holds out whole episodes.
    pub episodes: Vec<usize>,
}

/// How training clouds are gathered: episodes of heuristic explorers, a cloud kept whenever a
/// contact is read, thinned to `per_episode` spread over the episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Collection3 {
    pub explorers: Vec<String>,
    pub episodes: usize,
    pub noise: Noise3Spec,
    pub seed: u64,
    pub per_episode: usize,
    pub max_actions: usize,
}

/// The noise a collection ran at, as stored.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Noise3Spec {
    pub flip: f64,
    pub blur_m: f32,
}

impl From<Noise3Spec> for Noise3 {
    fn from(n: Noise3Spec) -> Noise3 {
        Noise3 { false_contact: n.flip, blur_m: n.blur_m }
    }
}

impl From<Noise3> for Noise3Spec {
    fn from(n: Noise3) -> Noise3Spec {
        Noise3Spec { flip: n.false_contact, blur_m: n.blur_m }
    }
}

impl Collection3 {
    /// What a run trains for itself when no discriminator exists yet: both heuristics at the
    /// real sensor's noise.
    pub fn first_use() -> Self {
        Collection3 {
            explorers: vec!["not-go-back".into(), "random-walk".into()],
            episodes: 400,
            noise: Noise3::REAL.into(),
            seed: 1,
            per_episode: 12,
            max_actions: 1000,
        }
    }
}

impl CloudSet {
    /// `progress(episodes done)` returns false to stop early (the set then holds those episodes).
    pub fn collect(
        objects: &[Object3],
        spec: &Collection3,
        mut progress: impl FnMut(usize) -> bool,
    ) -> Result<CloudSet> {
        if spec.explorers.is_empty() {
            bail!("collecting training clouds needs at least one explorer");
        }
        // Info-gain asks the discriminator being trained: it cannot collect that network's data.
        if let Some(e) = spec.explorers.iter().find(|e| *e == "info-gain") {
            bail!(
                "`{e}` needs a trained discriminator to explore: collect with random-walk, not-go-back or edge-follower"
            );
        }
        let mut set = CloudSet::default();
        for k in 0..spec.episodes {
            // Seeds of their own (trials' are `episode_seed(run seed, i)`), so training never sees a
            // test episode; the explorer's stream is apart from the scene's, as in trials.
            let seed = spec.seed.wrapping_mul(1_000_003).wrapping_add(0x7472_6169_6e33_6400 + k as u64);
            let object = crate::tactile::trials::episode_object(seed, objects.len());
            let name = &spec.explorers[k % spec.explorers.len()];
            let mut explorer = explorers::heuristic(name, seed ^ 0x6578_706c_6f72_6572)?;
            let mut episode = Episode3::new(objects, object, seed, spec.noise.into())?;
            let mut seen = vec![episode.contacts().len()];
            while episode.actions < spec.max_actions {
                let a = episode.return_move().unwrap_or_else(|| explorer.act(&episode));
                if let Reading3::Contact(_) = episode.step(a) {
                    seen.push(episode.contacts().len());
                }
            }
            let keep = spec.per_episode.min(seen.len());
            for q in 0..keep {
                let idx = if keep == 1 { seen.len() - 1 } else { q * (seen.len() - 1) / (keep - 1) };
                set.clouds.push(episode.contacts()[..seen[idx]].to_vec());
                set.labels.push(object as i64);
                set.episodes.push(k);
            }
            if !progress(k + 1) {
                break;
            }
        }
        Ok(set)
    }
}

/// Adam on cross-entropy, each cloud turned by a random yaw (the object's yaw is uniform, so
/// this is more data for free); keeps the weights of the epoch with the lowest validation loss.
/// `progress` gets the fraction done and a line to show; returning false cancels.
pub fn train(
    net: &mut PointNet,
    set: &CloudSet,
    cfg: &TrainConfig,
    progress: impl FnMut(f64, String) -> bool,
) -> Result<TrainReport> {
    // The best epoch's weights are held in a twin network, made before `fit` seeds torch.
    let best = PointNet::new(net.config.clone(), 0, net.vs.device());
    let net: &PointNet = net;
    let loss = |chunk: &[usize], rng: &mut ChaCha8Rng| {
        let turned: Vec<Vec<Contact>> = chunk
            .iter()
            .map(|i| {
                let yaw = parry3d::math::Rot3::from_rotation_z(rng.random_range(0.0..std::f32::consts::TAU));
                set.clouds[*i].iter().map(|c| Contact { point: yaw * c.point, normal: yaw * c.normal }).collect()
            })
            .collect();
        let clouds: Vec<&[Contact]> = turned.iter().map(Vec::as_slice).collect();
        let labels =
            Tensor::from_slice(&chunk.iter().map(|i| set.labels[*i]).collect::<Vec<_>>()).to_device(net.vs.device());
        net.logits(&clouds, true).cross_entropy_for_logits(&labels)
    };
    let evaluate = |idx: &[usize]| evaluate(net, set, idx, cfg.batch);
    crate::tactile::fit::fit(&net.vs, &best.vs, &set.episodes, cfg, loss, evaluate, progress)
}

fn evaluate(net: &PointNet, set: &CloudSet, idx: &[usize], batch: usize) -> Result<(f64, f64)> {
    crate::tactile::fit::evaluate(idx, batch, &set.labels, net.vs.device(), |chunk| {
        let clouds: Vec<&[Contact]> = chunk.iter().map(|i| set.clouds[*i].as_slice()).collect();
        net.logits(&clouds, false)
    })
}

/// A trained PointNet++ on disk.
pub type PointNetFile = crate::tactile::fit::ModelFile<PointNetConfig, Collection3>;

pub const FORMAT: &str = "orthotact-tandem3d-pointnet";

/// Collects the training clouds (the first 30 % of the progress), trains PointNet++ on them and
/// saves it at `out` (`<dir>/<name>.json`, the weights beside it) with the collection, the
/// training settings and the learning curve. Stops early when the progress is cancelled,
/// saving nothing.
pub fn train_discriminator(
    objects: &[Object3],
    config: PointNetConfig,
    collection: Collection3,
    training: TrainConfig,
    out: &Path,
    p: &crate::jobs::Progress,
) -> Result<(PointNet, PointNetFile, PathBuf)> {
    let dir = out.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new(".")).to_path_buf();
    let stem = out.file_stem().context("the discriminator's file needs a name")?.to_string_lossy().into_owned();
    let episodes = collection.episodes;
    let set = CloudSet::collect(objects, &collection, |k| {
        p.report(0.3 * k as f64 / episodes.max(1) as f64, format!("collecting contact clouds: episode {k}/{episodes}"));
        !p.cancelled()
    })?;
    if p.cancelled() {
        bail!("stopped while collecting clouds: nothing saved");
    }
    let mut net = PointNet::new(config.clone(), training.seed, crate::learn::default_device());
    let report = match train(&mut net, &set, &training, |f, what| {
        p.report(0.3 + 0.7 * f, what);
        !p.cancelled()
    }) {
        Err(_) if p.cancelled() => bail!("stopped during training: nothing saved"),
        result => result?,
    };
    let mut file = PointNetFile {
        format: FORMAT.into(),
        version: 1,
        config,
        objects: objects.iter().map(|o| o.name.clone()).collect(),
        collection,
        training,
        report,
        software: crate::session::Software::current().version,
        weights: String::new(),
    };
    let path = file.save(FORMAT, &net.vs, &dir, &stem)?;
    Ok((net, file, path))
}

/// A saved discriminator, checked against the objects it is to judge.
pub fn load(json: &Path, objects: &[Object3]) -> Result<(PointNet, PointNetFile)> {
    let file: PointNetFile = crate::intent::store::load_header(json, FORMAT, |f: &PointNetFile| &f.format)?;
    file.config.check().with_context(|| format!("{}: config", json.display()))?;
    let names: Vec<String> = objects.iter().map(|o| o.name.clone()).collect();
    if file.objects != names {
        bail!("{}: trained on objects {:?}, not these {:?}", json.display(), file.objects, names);
    }
    if file.config.classes != objects.len() as i64 {
        bail!("{}: {} classes for {} objects", json.display(), file.config.classes, objects.len());
    }
    let mut net = PointNet::new(file.config.clone(), 0, crate::learn::default_device());
    let weights = crate::intent::store::weights_path(json, &file.weights);
    crate::intent::store::load_weights(&mut net.vs, &weights)?;
    Ok((net, file))
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d::math::Vec3;

    fn contact(x: f32, y: f32, z: f32) -> Contact {
        Contact { point: Vec3::new(x, y, z), normal: Vec3::Z }
    }

    #[test]
    fn configurations_no_network_can_have_are_refused_by_name() {
        assert!(PointNetConfig::small(10).check().is_ok() && PointNetConfig::paper(10).check().is_ok());
        let err = |c: PointNetConfig| c.check().unwrap_err().to_string();
        assert!(err(PointNetConfig { points: 0, ..PointNetConfig::small(10) }).contains("points 0"));
        let mut nan = PointNetConfig::small(10);
        nan.sa2.radius = f32::NAN;
        assert!(err(nan).contains("sa2.radius NaN"));
        assert!(err(PointNetConfig { global: vec![], ..PointNetConfig::small(10) }).contains("global: no layer"));
    }

    #[test]
    fn farthest_point_sampling_spreads_and_ball_queries_stay_within_their_radius() {
        let line: Vec<[f32; 3]> = (0..11).map(|k| [k as f32, 0.0, 0.0]).collect();
        // The first point, then the far end, then the middle.
        assert_eq!(farthest_points(&line, 3), [0, 10, 5]);
        let group = ball_query(&line, [5.0, 0.0, 0.0], 1.5, 6);
        assert_eq!(group.len(), 6);
        assert!(group.iter().all(|i| (line[*i][0] - 5.0).abs() <= 1.5), "{group:?}");
        // Nothing within the radius: the nearest point fills the group.
        assert_eq!(ball_query(&line, [20.0, 0.0, 0.0], 1.0, 3), [10, 10, 10]);
    }

    #[test]
    fn any_cloud_gives_one_probability_row_per_cloud() {
        let net = PointNet::new(PointNetConfig::small(4), 1, Device::Cpu);
        let one = [contact(0.1, 0.0, 0.05)];
        // Irregular points, so no distance sits on a ball query's radius (rounding would decide it).
        let many: Vec<Contact> = (0..300)
            .map(|k| {
                let t = k as f32 * 0.618_034;
                contact(0.05 * t.fract(), 0.03 * (t * 1.7).sin(), 0.04 * (t * 0.3).cos())
            })
            .collect();
        let clouds: Vec<&[Contact]> = vec![&[], &one, &many];
        let p = net.probabilities(&clouds).unwrap();
        assert_eq!(p.len(), 3);
        for row in &p {
            assert_eq!(row.len(), 4);
            assert!((row.iter().sum::<f32>() - 1.0).abs() < 1e-4 && row.iter().all(|x| x.is_finite()));
        }
        // A cloud and the same cloud moved: the same judgement (positions are relative).
        let moved: Vec<Contact> = many.iter().map(|c| contact(c.point.x + 0.1, c.point.y - 0.05, c.point.z)).collect();
        let q = net.probabilities(&[&moved]).unwrap();
        for (a, b) in p[2].iter().zip(&q[0]) {
            assert!((a - b).abs() < 1e-4);
        }
    }

    #[test]
    fn the_small_pointnet_tells_a_can_from_a_box_and_round_trips_bit_for_bit() {
        let all = Object3::paper_set();
        let objects: Vec<Object3> =
            all.into_iter().filter(|o| o.name == "ChipsCan" || o.name == "CrackerBox").collect();
        let collection = Collection3 {
            explorers: vec!["not-go-back".into()],
            episodes: 40,
            noise: Noise3::NONE.into(),
            seed: 2,
            per_episode: 4,
            max_actions: 150,
        };
        let dir = tempfile::tempdir().unwrap();
        let lines = std::sync::Arc::new(std::sync::Mutex::new(Vec::<(f64, String)>::new()));
        let seen = lines.clone();
        let progress = crate::jobs::Progress::to(move |f, what| seen.lock().unwrap().push((f, what)));
        let training = TrainConfig { epochs: 6, batch: 16, validation: 0.25, patience: 6, lr: 3e-3, seed: 1 };
        let (net, file, path) = train_discriminator(
            &objects,
            PointNetConfig::small(2),
            collection.clone(),
            training,
            &dir.path().join("pointnet.json"),
            &progress,
        )
        .unwrap();
        let best = &file.report.epochs[file.report.best_epoch];
        // Half is chance; clouds without a contact (approaches that missed) cannot be told apart.
        assert!(best.validation_accuracy > 0.6, "{:?}", file.report);
        assert!(lines.lock().unwrap().iter().any(|(_, l)| l.contains("collecting contact clouds: episode 40/40")));
        let (again, back) = load(&path, &objects).unwrap();
        assert_eq!(back.objects, ["ChipsCan", "CrackerBox"]);
        let set = CloudSet::collect(&objects, &collection, |_| true).unwrap();
        let clouds: Vec<&[Contact]> = set.clouds.iter().take(8).map(Vec::as_slice).collect();
        assert_eq!(net.probabilities(&clouds).unwrap(), again.probabilities(&clouds).unwrap());
        assert_eq!(crate::session::fsutil::mode(&path).unwrap() & 0o777, 0o600);
        // The wrong objects are refused by name.
        let err = load(&path, &Object3::paper_set()).err().unwrap();
        assert!(err.to_string().contains("trained on objects"), "{err}");
    }
}
