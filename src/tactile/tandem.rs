//! TANDEM co-training (METHODS.md): a PPO explorer and the CNN discriminator learn together. The
//! explorer is rewarded once, when the discriminator first becomes confident (right or wrong), and
//! the episode ends there; every step that reveals a pixel adds the partial grid to the
//! discriminator's buffer, and the discriminator is retrained on it every `discriminator_every`
//! environment steps. Runs as a job with progress, writes checkpoints, and resumes from the last.

use super::cnn::{self, Cnn, CnnConfig, CnnFile, Collection, GridSet, TrainConfig};
use super::discriminator::Discriminator;
use super::explorers::Explorer;
use super::ppo::{self, ActorCritic, PolicyConfig, PpoConfig, Rollout};
use super::tandem2d::{Action, Episode, GRID, Grid, Shape};
use super::trials::{episode_object, episode_seed};
use anyhow::{Context, Result, bail};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use tch::{Device, Tensor};

/// What the explorer is trained with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Variant {
    /// PPO explorer and CNN discriminator trained together.
    #[default]
    Tandem,
    /// PPO explorer rewarded by the ICP discriminator's confidence (ICP does not learn).
    PpoIcp,
    /// One PPO agent with 4 moves and one action per object: naming the right object pays 1.
    AllInOne,
}

impl Variant {
    pub fn by_name(name: &str) -> Result<Variant> {
        match name {
            "tandem" => Ok(Variant::Tandem),
            "ppo-icp" => Ok(Variant::PpoIcp),
            "all-in-one" => Ok(Variant::AllInOne),
            other => bail!("unknown variant `{other}` (tandem, ppo-icp or all-in-one)"),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoTrainConfig {
    #[serde(default)]
    pub variant: Variant,
    pub policy: PolicyConfig,
    pub discriminator: CnnConfig,
    pub ppo: PpoConfig,
    pub envs: usize,
    /// Steps per environment per rollout.
    pub steps: usize,
    pub total_steps: u64,
    pub noise: f64,
    pub buffer: usize,
    pub discriminator_every: u64,
    /// Grids drawn from the buffer for each retraining, and the epochs over them.
    pub discriminator_samples: usize,
    pub discriminator_epochs: usize,
    pub checkpoint_every: u64,
    pub max_actions: usize,
    pub seed: u64,
    /// Worker threads the vectorised environments step on (results do not depend on it).
    #[serde(default = "one")]
    pub threads: usize,
    /// Episodes of heuristic explorers whose grids start the discriminator's buffer (0: it
    /// starts empty, as the paper's). A small budget's first retraining otherwise sees a few
    /// dozen episodes and forgets what a warm-started discriminator knew.
    #[serde(default)]
    pub prefill: usize,
}

fn one() -> usize {
    1
}

impl CoTrainConfig {
    /// The public code's settings: 16 envs × 128 steps, a buffer of 1e6 grids, retrained every 200k steps.
    pub fn paper(objects: i64) -> Self {
        CoTrainConfig {
            variant: Variant::Tandem,
            policy: PolicyConfig::paper(4),
            discriminator: CnnConfig::paper(objects),
            ppo: PpoConfig::default(),
            envs: 16,
            steps: 128,
            total_steps: 10_000_000,
            noise: 0.005,
            buffer: 1_000_000,
            discriminator_every: 200_000,
            discriminator_samples: 200_000,
            discriminator_epochs: 2,
            checkpoint_every: 100_000,
            max_actions: super::tandem2d::MAX_ACTIONS,
            seed: 1,
            threads: 2,
            prefill: 0,
        }
    }

    /// The same loop, narrower networks and shorter horizons: what this CPU runs in hours.
    pub fn small(objects: i64) -> Self {
        CoTrainConfig {
            policy: PolicyConfig::small(4),
            discriminator: CnnConfig::small(objects),
            envs: 8,
            steps: 64,
            total_steps: 300_000,
            buffer: 100_000,
            discriminator_every: 25_000,
            discriminator_samples: 40_000,
            discriminator_epochs: 2,
            checkpoint_every: 10_000,
            prefill: 1000,
            max_actions: 500,
            ..CoTrainConfig::paper(objects)
        }
    }

    pub fn by_name(name: &str, objects: i64) -> Result<Self> {
        match name {
            "paper" => Ok(Self::paper(objects)),
            "small" => Ok(Self::small(objects)),
            other => bail!("unknown co-training configuration `{other}` (small or paper)"),
        }
    }

    /// The configuration for another variant: all-in-one's policy has an action per object.
    pub fn with_variant(mut self, variant: Variant) -> Self {
        self.variant = variant;
        self.policy.actions = if variant == Variant::AllInOne { 4 + self.discriminator.classes } else { 4 };
        self
    }
}

/// One point of the learning curve (over the episodes that ended since the last point).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    pub steps: u64,
    pub episodes: u64,
    pub success: f64,
    pub length: f64,
    /// Held-out accuracy of the discriminator at its last retraining.
    pub discriminator_accuracy: Option<f64>,
    pub policy_loss: f64,
    pub entropy: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Checkpoint {
    pub format: String,
    pub config: CoTrainConfig,
    pub objects: Vec<String>,
    pub steps: u64,
    pub episodes_started: u64,
    pub last_retrain: u64,
    pub curve: Vec<CurvePoint>,
    pub seconds: f64,
    pub software: String,
    pub policy_weights: String,
}

const FORMAT: &str = "orthotact-tandem-checkpoint";

struct Env {
    episode: Episode,
    index: u64,
    confident: bool,
}

/// Steps every environment by its move (`None`: it does not move), the environments split over
/// `threads` worker threads (each keeps its episodes' order, so the result is the same for any
/// count). Returns which steps revealed a pixel.
fn step_all(envs: &mut [Env], actions: &[Option<usize>], threads: usize) -> Result<Vec<bool>> {
    let step = |e: &mut Env, a: Option<usize>| match a {
        Some(a) => e.episode.step(Action::ALL[a]).map(|o| o.revealed),
        None => Ok(false),
    };
    if threads <= 1 || envs.len() < 2 {
        return envs.iter_mut().zip(actions).map(|(e, a)| step(e, *a)).collect();
    }
    let chunk = envs.len().div_ceil(threads);
    std::thread::scope(|scope| {
        let handles: Vec<_> = envs
            .chunks_mut(chunk)
            .zip(actions.chunks(chunk))
            .map(|(es, acts)| {
                scope.spawn(move || es.iter_mut().zip(acts).map(|(e, a)| step(e, *a)).collect::<Result<Vec<bool>>>())
            })
            .collect();
        let mut out = Vec::with_capacity(actions.len());
        for h in handles {
            out.extend(h.join().map_err(|_| anyhow::anyhow!("an environment thread panicked"))??);
        }
        Ok(out)
    })
}

/// Co-trains, or resumes the checkpoint in `dir`, reporting each rollout (the fraction of the
/// step budget done, and a line); a cancelled `progress` stops it after a checkpoint. Returns the
/// final checkpoint.
pub fn co_train(
    shapes: &[Shape],
    config: &CoTrainConfig,
    dir: &Path,
    init_discriminator: Option<&Path>,
    device: Device,
    progress: &crate::jobs::Progress,
) -> Result<Checkpoint> {
    crate::session::fsutil::create_private_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let names: Vec<String> = shapes.iter().map(|s| s.name.clone()).collect();
    // Only a folder without a checkpoint starts afresh: a damaged one is an error, never overwritten.
    let resumed = if dir.join("checkpoint.json").exists() { Some(load_checkpoint(dir, device)?) } else { None };
    let (policy, mut cnn, mut state) = match resumed {
        Some((policy, cnn, state)) => {
            if state.objects != names {
                bail!("{}: the checkpoint was trained on other objects", dir.display());
            }
            (policy, cnn, state)
        }
        None => {
            let policy = ActorCritic::new(config.policy, config.seed as i64, device);
            let cnn = match (config.variant, init_discriminator) {
                (Variant::Tandem, Some(f)) => Some(cnn::load(f, device)?.0),
                (Variant::Tandem, None) => Some(Cnn::new(config.discriminator, config.seed as i64 + 1, device)),
                _ => None,
            };
            let state = Checkpoint {
                format: FORMAT.into(),
                config: config.clone(),
                objects: names,
                steps: 0,
                episodes_started: 0,
                last_retrain: 0,
                curve: Vec::new(),
                seconds: 0.0,
                software: crate::session::Software::current().version,
                policy_weights: "policy.safetensors".into(),
            };
            (policy, cnn, state)
        }
    };
    // A resumed run keeps its own configuration (the networks' shapes are in it), except the
    // budget, which may be extended; what would make it another experiment is refused.
    let saved = &state.config;
    if (saved.variant, saved.seed, saved.noise.to_bits(), saved.policy)
        != (config.variant, config.seed, config.noise.to_bits(), config.policy)
    {
        bail!(
            "{}: the checkpoint is a {:?} run (seed {}, noise {}), not {:?} (seed {}, noise {}): choose another --out",
            dir.display(),
            saved.variant,
            saved.seed,
            saved.noise,
            config.variant,
            config.seed,
            config.noise
        );
    }
    state.config.total_steps = config.total_steps;
    let config = state.config.clone();
    let mut icp =
        (config.variant == Variant::PpoIcp).then(|| super::icp::Icp::new(shapes, super::icp::IcpConfig::default()));
    let started = std::time::Instant::now();
    let seconds0 = state.seconds;
    let mut opt = ppo::optimizer(&policy, config.ppo.lr)?;
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed ^ state.steps);
    let mut buffer: VecDeque<(Grid, i64, u64)> = VecDeque::with_capacity(config.buffer.min(1 << 20));
    // Prefill episodes are numbered first, so held-out validation stays the newest explorer episodes.
    let prefill = if cnn.is_some() { config.prefill as u64 } else { 0 };
    if prefill > 0 {
        let spec =
            Collection { episodes: config.prefill, noise: config.noise, seed: config.seed, ..Collection::small() };
        let set = GridSet::collect(shapes, &spec, |_| true)?;
        for ((g, label), episode) in set.grids.into_iter().zip(set.labels).zip(set.episodes) {
            if buffer.len() < config.buffer {
                buffer.push_back((g, label, episode as u64));
            }
        }
    }
    let new_env = |index: u64| -> Result<Env> {
        let seed = episode_seed(config.seed ^ 0x7472_6169_6e69_6e67, index as usize);
        let object = episode_object(seed, shapes.len());
        Ok(Env { episode: Episode::new(shapes, object, seed, config.noise)?, index, confident: false })
    };
    let mut envs: Vec<Env> = Vec::new();
    for _ in 0..config.envs {
        envs.push(new_env(state.episodes_started)?);
        state.episodes_started += 1;
    }
    let mut ended: Vec<(bool, usize)> = Vec::new();
    let mut last_accuracy = state.curve.last().and_then(|p| p.discriminator_accuracy);
    let mut last_checkpoint = state.steps;
    let plane = (3 * GRID * GRID) as i64;
    while state.steps < config.total_steps {
        let (t_len, n) = (config.steps, config.envs);
        let mut obs_all: Vec<f32> = Vec::with_capacity(t_len * n * plane as usize);
        let (mut actions, mut logps) = (Vec::with_capacity(t_len * n), Vec::with_capacity(t_len * n));
        let (mut rewards, mut values, mut dones) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..t_len {
            let mut obs = Vec::with_capacity(n * plane as usize);
            for e in &envs {
                obs.extend(e.episode.encode(true));
            }
            let obs_t = Tensor::from_slice(&obs).view([n as i64, 3, GRID as i64, GRID as i64]).to_device(device);
            let (a, lp, v) = policy.act(&obs_t, false);
            obs_all.extend(obs);
            let mut r = vec![0.0f32; n];
            let mut d = vec![false; n];
            // All-in-one's actions past the four moves name an object: the episode ends there.
            let moves: Vec<Option<usize>> = a.iter().map(|x| (*x < 4).then_some(*x as usize)).collect();
            for (k, m) in moves.iter().enumerate() {
                if m.is_none() {
                    let e = &mut envs[k];
                    e.episode.actions += 1;
                    let correct = (a[k] - 4) as usize == e.episode.object;
                    r[k] = correct as u8 as f32;
                    d[k] = true;
                    ended.push((correct, e.episode.actions));
                }
            }
            let mut pending = Vec::new();
            let revealed = step_all(&mut envs, &moves, config.threads)?;
            for (k, e) in envs.iter().enumerate() {
                if revealed[k] {
                    if cnn.is_some() {
                        if buffer.len() >= config.buffer {
                            buffer.pop_front();
                        }
                        buffer.push_back((e.episode.grid().clone(), e.episode.object as i64, prefill + e.index));
                    }
                    pending.push(k);
                }
            }
            let grids: Vec<&Grid> = pending.iter().map(|k| envs[*k].episode.grid()).collect();
            let judged = match (&mut cnn, &mut icp) {
                (Some(c), _) => c.judge(&grids)?,
                (None, Some(i)) => i.judge(&grids)?,
                (None, None) => Vec::new(),
            };
            for (k, j) in pending.iter().zip(&judged) {
                if j.confident && !envs[*k].confident {
                    envs[*k].confident = true;
                    r[*k] = 1.0;
                    d[*k] = true;
                    ended.push((j.best == envs[*k].episode.object, envs[*k].episode.actions));
                }
            }
            for (k, e) in envs.iter_mut().enumerate() {
                if !d[k] && e.episode.actions >= config.max_actions {
                    d[k] = true;
                    ended.push((false, e.episode.actions));
                }
                if d[k] {
                    *e = new_env(state.episodes_started)?;
                    state.episodes_started += 1;
                }
            }
            actions.extend(a);
            logps.extend(lp);
            rewards.push(r);
            values.push(v);
            dones.push(d);
        }
        let mut last_obs = Vec::with_capacity(n * plane as usize);
        for e in &envs {
            last_obs.extend(e.episode.encode(true));
        }
        let last_t = Tensor::from_slice(&last_obs).view([n as i64, 3, GRID as i64, GRID as i64]).to_device(device);
        let (_, _, last_values) = policy.act(&last_t, false);
        let (adv, ret) = ppo::gae(&rewards, &values, &dones, &last_values, config.ppo.gamma, config.ppo.lambda);
        let rollout = Rollout {
            obs: Tensor::from_slice(&obs_all).view([(t_len * n) as i64, 3, GRID as i64, GRID as i64]).to_device(device),
            actions,
            logp: logps,
            advantages: adv.concat(),
            returns: ret.concat(),
        };
        // The learning rate anneals linearly to zero over the whole budget.
        let lr = config.ppo.lr * (1.0 - state.steps as f64 / config.total_steps as f64).max(0.0);
        let terms = ppo::update(&policy, &mut opt, &rollout, &config.ppo, lr, &mut rng)?;
        state.steps += (t_len * n) as u64;

        // Validation holds out whole episodes: the buffer needs grids of two at least.
        let (oldest, newest) = (buffer.front().map_or(0, |b| b.2), buffer.back().map_or(0, |b| b.2));
        let enough = buffer.len() >= 32 && newest > oldest;
        if let Some(disc) =
            cnn.as_mut().filter(|_| state.steps - state.last_retrain >= config.discriminator_every && enough)
        {
            let mut set = GridSet::default();
            let take = config.discriminator_samples.min(buffer.len());
            for _ in 0..take {
                let (g, label, episode) = &buffer[rng.random_range(0..buffer.len())];
                set.grids.push(g.clone());
                set.labels.push(*label);
                set.episodes.push(*episode as usize);
            }
            // Episode ids as they come: hold out the newest tenth.
            let first = set.episodes.iter().min().copied().unwrap_or(0);
            set.episodes.iter_mut().for_each(|e| *e -= first);
            let training = TrainConfig {
                epochs: config.discriminator_epochs,
                seed: rng.random_range(0..i64::MAX),
                ..Default::default()
            };
            let done = state.steps as f64 / config.total_steps.max(1) as f64;
            let rep = cnn::train(disc, &set, &training, |f, what| {
                progress
                    .report(done, format!("retraining the discriminator on {take} grids: {:.0} % {what}", f * 100.0));
                !progress.cancelled()
            });
            let cancelled = progress.cancelled();
            match rep {
                Ok(rep) => last_accuracy = Some(rep.epochs[rep.best_epoch].validation_accuracy),
                Err(_) if cancelled => {}
                Err(e) => return Err(e),
            }
            state.last_retrain = state.steps;
        }

        let point = (!ended.is_empty()).then(|| {
            let success = ended.iter().filter(|(ok, _)| *ok).count() as f64 / ended.len() as f64;
            let length = ended.iter().map(|(_, l)| *l as f64).sum::<f64>() / ended.len() as f64;
            CurvePoint {
                steps: state.steps,
                episodes: ended.len() as u64,
                success,
                length,
                discriminator_accuracy: last_accuracy,
                policy_loss: terms.policy,
                entropy: terms.entropy,
            }
        });
        if let Some(p) = &point {
            state.curve.push(p.clone());
            ended.clear();
        }
        state.seconds = seconds0 + started.elapsed().as_secs_f64();
        let line = match &point {
            Some(p) => format!(
                "{} / {} steps · success {:.2} · length {:.0} · discriminator {} · entropy {:.2}",
                state.steps,
                config.total_steps,
                p.success,
                p.length,
                p.discriminator_accuracy.map_or(
                    if cnn.is_some() { "untrained".into() } else { "none".into() },
                    |a| format!("{:.1} %", a * 100.0)
                ),
                p.entropy
            ),
            None => format!("{} / {} steps · no episode ended yet", state.steps, config.total_steps),
        };
        progress.report(state.steps as f64 / config.total_steps.max(1) as f64, line);
        let go_on = !progress.cancelled();
        if state.steps - last_checkpoint >= config.checkpoint_every || !go_on || state.steps >= config.total_steps {
            save_checkpoint(dir, &policy, cnn.as_ref(), &state)?;
            last_checkpoint = state.steps;
        }
        if !go_on {
            break;
        }
    }
    Ok(state)
}

/// `<dir>/curve.csv`: the learning curve, one row per rollout (the discriminator's accuracy
/// empty where it was not retrained yet).
pub fn write_curve(dir: &Path, curve: &[CurvePoint]) -> Result<PathBuf> {
    let path = dir.join("curve.csv");
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(["steps", "episodes", "success", "length", "discriminator_accuracy", "policy_loss", "entropy"])?;
    for p in curve {
        w.write_record([
            p.steps.to_string(),
            p.episodes.to_string(),
            format!("{:.4}", p.success),
            format!("{:.1}", p.length),
            p.discriminator_accuracy.map_or(String::new(), |a| format!("{a:.4}")),
            format!("{:.5}", p.policy_loss),
            format!("{:.4}", p.entropy),
        ])?;
    }
    let bytes = w.into_inner().map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))?;
    crate::session::fsutil::write_atomic(&path, &bytes).with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}

fn save_checkpoint(dir: &Path, policy: &ActorCritic, disc: Option<&Cnn>, state: &Checkpoint) -> Result<()> {
    // Weights first, the JSON that vouches for them last: a crash in between leaves the previous
    // JSON with weights a few steps newer, never a JSON without weights.
    crate::intent::store::save_weights(&policy.vs, dir, "policy")?;
    let Some(disc) = disc else {
        crate::intent::store::save_header(state, dir, "checkpoint")?;
        return Ok(());
    };
    let file = CnnFile {
        format: String::new(),
        version: 1,
        config: disc.config,
        objects: state.objects.clone(),
        collection: Collection {
            explorers: vec!["tandem".into()],
            episodes: state.episodes_started as usize,
            noise: state.config.noise,
            seed: state.config.seed,
            per_episode: 0,
            max_actions: state.config.max_actions,
        },
        training: TrainConfig::default(),
        report: cnn::TrainReport { epochs: vec![], best_epoch: 0, train_grids: 0, validation_grids: 0 },
        software: state.software.clone(),
        weights: String::new(),
    };
    cnn::save(disc, &file, dir, "discriminator")?;
    crate::intent::store::save_header(state, dir, "checkpoint")?;
    Ok(())
}

/// The policy, discriminator (TANDEM's; the other variants have none to learn) and state of a
/// checkpoint folder.
pub fn load_checkpoint(dir: &Path, device: Device) -> Result<(ActorCritic, Option<Cnn>, Checkpoint)> {
    let json = dir.join("checkpoint.json");
    let state: Checkpoint = crate::intent::store::load_header(&json, FORMAT, |c: &Checkpoint| &c.format)?;
    let mut policy = ActorCritic::new(state.config.policy, 0, device);
    let weights = crate::intent::store::weights_path(&json, &state.policy_weights);
    policy.vs.load(&weights).with_context(|| format!("reading {}", weights.display()))?;
    let disc = match state.config.variant {
        Variant::Tandem => Some(cnn::load(&dir.join("discriminator.json"), device)?.0),
        _ => None,
    };
    Ok((policy, disc, state))
}

/// The co-trained explorer in trials: samples its policy's action distribution from its own
/// seeded generator, so an episode replays exactly.
pub struct PpoExplorer {
    policy: Rc<ActorCritic>,
    rng: ChaCha8Rng,
}

impl PpoExplorer {
    pub fn new(policy: Rc<ActorCritic>, seed: u64) -> Self {
        PpoExplorer { policy, rng: ChaCha8Rng::seed_from_u64(seed) }
    }
}

impl PpoExplorer {
    /// The policy's action distribution for this grid (the moves first, then any declarations).
    fn probabilities(&self, e: &Episode) -> Result<Vec<f32>> {
        let device = self.policy.vs.device();
        let obs = Tensor::from_slice(&e.encode(true)).view([1, 3, GRID as i64, GRID as i64]).to_device(device);
        let p = tch::no_grad(|| self.policy.forward(&obs).0.softmax(-1, tch::Kind::Float));
        Ok(Vec::try_from(p.to_device(Device::Cpu).reshape([-1]))?)
    }

    /// An index drawn from (unnormalised) probabilities.
    fn sample(&mut self, probs: &[f32]) -> usize {
        let total: f32 = probs.iter().sum();
        let u = self.rng.random_range(0.0..1.0f32) * total;
        let mut acc = 0.0;
        for (k, p) in probs.iter().enumerate() {
            acc += p;
            if u < acc {
                return k;
            }
        }
        probs.len().saturating_sub(1)
    }
}

impl Explorer for PpoExplorer {
    fn name(&self) -> &'static str {
        "ppo"
    }

    /// A move, drawn from the four move actions alone.
    fn act(&mut self, e: &Episode) -> Action {
        let probs = self.probabilities(e).unwrap_or_else(|_| vec![0.25; 4]);
        Action::ALL[self.sample(&probs[..4.min(probs.len())]).min(3)]
    }

    fn decide(
        &mut self,
        e: &Episode,
        _: &mut dyn super::discriminator::Discriminator,
    ) -> Result<super::explorers::Decision> {
        use super::explorers::Decision;
        let probs = self.probabilities(e)?;
        let k = self.sample(&probs);
        Ok(if k < 4 { Decision::Move(Action::ALL[k]) } else { Decision::Declare(k - 4) })
    }
}

/// Where a co-training run keeps its checkpoint by default.
pub fn default_dir(data_dir: &Path, name: &str) -> PathBuf {
    super::runs::runs_dir(data_dir).join("tandem").join(name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_learning_curve_is_a_csv_with_an_empty_accuracy_before_the_first_retraining() {
        let dir = tempfile::tempdir().unwrap();
        let point = |steps, acc| CurvePoint {
            steps,
            episodes: steps / 10,
            success: 0.25,
            length: 12.345,
            discriminator_accuracy: acc,
            policy_loss: -0.012345678,
            entropy: 1.5,
        };
        let path = write_curve(dir.path(), &[point(64, None), point(128, Some(0.875))]).unwrap();
        let mut r = csv::Reader::from_path(&path).unwrap();
        let header: Vec<String> = r.headers().unwrap().iter().map(str::to_owned).collect();
        assert_eq!(
            header,
            ["steps", "episodes", "success", "length", "discriminator_accuracy", "policy_loss", "entropy"]
        );
        let rows: Vec<Vec<String>> = r.records().map(|rec| rec.unwrap().iter().map(str::to_owned).collect()).collect();
        assert_eq!(rows[0], ["64", "6", "0.2500", "12.3", "", "-0.01235", "1.5000"]);
        assert_eq!(rows[1][4], "0.8750");
        assert_eq!(crate::session::fsutil::mode(&path).unwrap() & 0o777, 0o600);
    }

    fn tiny() -> CoTrainConfig {
        CoTrainConfig {
            envs: 2,
            steps: 16,
            total_steps: 128,
            buffer: 500,
            discriminator_every: 64,
            discriminator_samples: 200,
            discriminator_epochs: 1,
            checkpoint_every: 64,
            max_actions: 48,
            prefill: 4,
            ..CoTrainConfig::small(2)
        }
    }

    #[test]
    fn environments_step_the_same_on_one_thread_or_several() {
        let shapes = vec![Shape::rectangle("bar", 0.14, 0.03), Shape::rectangle("square", 0.06, 0.06)];
        let make = || -> Vec<Env> {
            (0..5u64)
                .map(|i| Env {
                    episode: Episode::new(&shapes, (i % 2) as usize, i, 0.01).unwrap(),
                    index: i,
                    confident: false,
                })
                .collect()
        };
        let (mut one, mut three) = (make(), make());
        for t in 0..60i64 {
            let actions: Vec<Option<usize>> = (0..5).map(|k| Some(((t * 7 + k * 3) % 4) as usize)).collect();
            assert_eq!(step_all(&mut one, &actions, 1).unwrap(), step_all(&mut three, &actions, 3).unwrap());
        }
        for (a, b) in one.iter().zip(&three) {
            assert_eq!(a.episode.grid(), b.episode.grid());
        }
    }

    #[test]
    fn co_training_reports_progress_checkpoints_and_resumes_where_it_stopped() {
        let shapes = vec![Shape::rectangle("bar", 0.14, 0.03), Shape::rectangle("square", 0.06, 0.06)];
        let dir = tempfile::tempdir().unwrap();
        // Stop after the first report: a checkpoint is written on the way out.
        let first =
            co_train(&shapes, &tiny(), dir.path(), None, Device::Cpu, &crate::jobs::Progress::until(|_, _| false))
                .unwrap();
        assert_eq!(first.steps, 32);
        assert!(dir.path().join("checkpoint.json").exists() && dir.path().join("policy.safetensors").exists());
        let (_, _, saved) = load_checkpoint(dir.path(), Device::Cpu).unwrap();
        assert_eq!(saved.steps, 32);
        // Resumed, it goes on from step 32 to the budget, retraining the discriminator on the way.
        let seen = std::sync::Arc::new(std::sync::Mutex::new(Vec::<(f64, String)>::new()));
        let log = seen.clone();
        let progress = crate::jobs::Progress::to(move |f, line| log.lock().unwrap().push((f, line)));
        let done = co_train(&shapes, &tiny(), dir.path(), None, Device::Cpu, &progress).unwrap();
        let seen = seen.lock().unwrap();
        let retrained = seen.iter().any(|(_, l)| l.contains("retraining"));
        let rollout = seen.iter().find(|(_, l)| l.contains(" steps")).expect("a rollout's line");
        assert!(rollout.1.starts_with("64 / "), "the resumed run's first rollout ends at step 64: {}", rollout.1);
        assert!(done.curve.len() >= first.curve.len() && done.curve[..first.curve.len()] == first.curve[..]);
        // Another experiment in the same folder is refused, and so is a damaged checkpoint.
        let other = CoTrainConfig { seed: 9, ..tiny() };
        let err =
            co_train(&shapes, &other, dir.path(), None, Device::Cpu, &crate::jobs::Progress::unwatched()).unwrap_err();
        assert!(err.to_string().contains("choose another --out"), "{err}");
        assert_eq!(done.steps, 128);
        assert!(done.episodes_started > first.episodes_started);
        assert!(retrained, "the discriminator is retrained every 64 steps");
        assert!(done.curve.iter().all(|p| p.length <= 48.0 && (0.0..=1.0).contains(&p.success)));
        assert_eq!(crate::session::fsutil::mode(&dir.path().join("checkpoint.json")).unwrap(), 0o600);
        // The checkpoint's policy explores in trials, reproducibly for a seed.
        let (policy, disc, _) = load_checkpoint(dir.path(), Device::Cpu).unwrap();
        assert!(disc.is_some(), "TANDEM's checkpoint carries its discriminator");
        let policy = Rc::new(policy);
        let walk = |seed| {
            let mut e = Episode::new(&shapes, 0, 1, 0.0).unwrap();
            let mut x = PpoExplorer::new(policy.clone(), seed);
            (0..20)
                .map(|_| {
                    let a = x.act(&e);
                    e.step(a).unwrap();
                    a
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(walk(4), walk(4));
        std::fs::write(dir.path().join("policy.safetensors"), b"torn").unwrap();
        assert!(
            co_train(&shapes, &tiny(), dir.path(), None, Device::Cpu, &crate::jobs::Progress::unwatched()).is_err(),
            "never a silent fresh start"
        );
    }

    #[test]
    fn all_in_one_names_objects_and_ppo_icp_learns_from_icp_alone() {
        let shapes = vec![Shape::rectangle("bar", 0.14, 0.03), Shape::rectangle("square", 0.06, 0.06)];
        for variant in [Variant::AllInOne, Variant::PpoIcp] {
            let dir = tempfile::tempdir().unwrap();
            let cfg = tiny().with_variant(variant);
            let state =
                co_train(&shapes, &cfg, dir.path(), None, Device::Cpu, &crate::jobs::Progress::unwatched()).unwrap();
            assert_eq!(state.steps, 128);
            assert!(!dir.path().join("discriminator.json").exists(), "{variant:?} learns no discriminator");
            let (policy, disc, back) = load_checkpoint(dir.path(), Device::Cpu).unwrap();
            assert!(disc.is_none());
            assert_eq!(back.config.variant, variant);
            assert_eq!(policy.config.actions, if variant == Variant::AllInOne { 6 } else { 4 });
            // It learnt from its reward alone (ICP's for PPO-ICP): every update has a finite loss,
            // and the saved policy acts otherwise than the one it started from.
            assert!(!state.curve.is_empty() && state.curve.iter().all(|p| p.policy_loss.is_finite()), "{variant:?}");
            let start = super::super::ppo::ActorCritic::new(policy.config, cfg.seed as i64, Device::Cpu);
            let obs = Tensor::zeros([1, 3, GRID as i64, GRID as i64], (tch::Kind::Float, Device::Cpu));
            let moved = tch::no_grad(|| (policy.forward(&obs).0 - start.forward(&obs).0).abs().max().double_value(&[]));
            assert!(moved > 1e-4, "{variant:?}: the policy's logits moved {moved:e} from its start");
        }
        // An untrained all-in-one agent declares often: its episodes end before the limit.
        let dir = tempfile::tempdir().unwrap();
        let state = co_train(
            &shapes,
            &tiny().with_variant(Variant::AllInOne),
            dir.path(),
            None,
            Device::Cpu,
            &crate::jobs::Progress::unwatched(),
        )
        .unwrap();
        assert!(state.curve.iter().any(|p| p.length < 48.0), "{:?}", state.curve);
    }
}
