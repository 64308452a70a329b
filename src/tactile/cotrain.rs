//! Co-training (METHODS.md, TANDEM and TANDEM3D): a PPO explorer and a learnt discriminator
//! learn together. The explorer is rewarded once, when the discriminator first becomes confident
//! (right or wrong), and the episode ends there; every step that adds evidence (a revealed pixel,
//! a contact) puts the partial grid or cloud in the discriminator's buffer, and the discriminator
//! is retrained on it every `discriminator_every` environment steps. PPO-ICP rewards the explorer
//! by a fixed ICP's confidence instead, and all-in-one's policy names the object itself. One loop
//! for both tasks: a [`CoTask`] brings the world, the networks and their files. Runs as a job with
//! progress, writes checkpoints, and resumes from the last.

use super::discriminator::Discriminator;
use super::ppo::{self, PolicyNet, PpoConfig, Rollout};
use super::trials::{episode_object, episode_seed};
use crate::tactile::fit::{TrainConfig, TrainReport};
use anyhow::{Context, Result, bail};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::borrow::Borrow;
use std::collections::VecDeque;
use std::fmt::Debug;
use std::path::{Path, PathBuf};
use tch::{Device, Tensor};

/// What the explorer is trained with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Variant {
    /// PPO explorer and learnt discriminator trained together.
    #[default]
    Tandem,
    /// PPO explorer rewarded by the ICP discriminator's confidence (ICP does not learn).
    PpoIcp,
    /// One PPO agent with the moves and one action per object: naming the right object pays 1.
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

/// A policy configuration's action head, which all-in-one widens by one action per object.
pub trait Heads {
    /// The moves of the task (TANDEM's 4, TANDEM3D's 12).
    const MOVES: i64;
    fn set_actions(&mut self, actions: i64);
    /// Refuses sizes no network can have (a checkpoint is outside bytes).
    fn check(&self) -> Result<()>;
}

/// A discriminator configuration's number of objects.
pub trait Classes {
    fn classes(&self) -> i64;
    /// Refuses sizes no network can have.
    fn check(&self) -> Result<()>;
}

/// `value`, named `what`, within `range`; NaN and infinities are refused.
pub fn in_range<T: PartialOrd + std::fmt::Display + Copy>(
    what: &str,
    value: T,
    range: std::ops::RangeInclusive<T>,
) -> Result<()> {
    if !range.contains(&value) {
        bail!("{what} {value}: outside {}–{}", range.start(), range.end());
    }
    Ok(())
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoTrainConfig<P, D> {
    #[serde(default)]
    pub variant: Variant,
    pub policy: P,
    pub discriminator: D,
    pub ppo: PpoConfig,
    pub envs: usize,
    /// Steps per environment per rollout.
    pub steps: usize,
    pub total_steps: u64,
    /// The task's noise: TANDEM's flip probability, TANDEM3D's false-contact probability (with
    /// its localisation noise, `setup::noise3`).
    pub noise: f64,
    pub buffer: usize,
    pub discriminator_every: u64,
    /// Samples drawn from the buffer for each retraining, and the epochs over them.
    pub discriminator_samples: usize,
    pub discriminator_epochs: usize,
    pub checkpoint_every: u64,
    pub max_actions: usize,
    pub seed: u64,
    /// Worker threads the vectorised environments step on (results do not depend on it).
    #[serde(default = "one")]
    pub threads: usize,
    /// Episodes of heuristic explorers whose samples start the discriminator's buffer (0: it
    /// starts empty, as the paper's). A small budget's first retraining otherwise sees a few
    /// dozen episodes and forgets what a warm-started discriminator knew.
    #[serde(default)]
    pub prefill: usize,
}

fn one() -> usize {
    1
}

impl<P: Heads, D: Classes> CoTrainConfig<P, D> {
    /// The configuration for another variant: all-in-one's policy has an action per object.
    pub fn with_variant(mut self, variant: Variant) -> Self {
        self.variant = variant;
        let names = if variant == Variant::AllInOne { self.discriminator.classes() } else { 0 };
        self.policy.set_actions(P::MOVES + names);
        self
    }
}

impl<P: Heads, D: Classes> CoTrainConfig<P, D> {
    /// Refuses a configuration the loop cannot run (zero environments, a NaN rate, a network of
    /// no width): what a damaged or hand-edited checkpoint could hold.
    pub fn check(&self) -> Result<()> {
        in_range("envs", self.envs, 1..=4096)?;
        in_range("steps", self.steps, 1..=1 << 20)?;
        in_range("noise", self.noise, 0.0..=1.0)?;
        in_range("buffer", self.buffer, 1..=1 << 26)?;
        in_range("discriminator_every", self.discriminator_every, 1..=u64::MAX)?;
        in_range("discriminator_samples", self.discriminator_samples, 1..=1 << 26)?;
        in_range("discriminator_epochs", self.discriminator_epochs, 1..=1000)?;
        in_range("checkpoint_every", self.checkpoint_every, 1..=u64::MAX)?;
        in_range("max_actions", self.max_actions, 1..=1_000_000)?;
        in_range("threads", self.threads, 1..=256)?;
        let p = &self.ppo;
        in_range("ppo.gamma", p.gamma, 0.0..=1.0)?;
        in_range("ppo.lambda", p.lambda, 0.0..=1.0)?;
        in_range("ppo.clip", p.clip, 1e-6..=10.0)?;
        in_range("ppo.entropy", p.entropy, 0.0..=100.0)?;
        in_range("ppo.value", p.value, 0.0..=100.0)?;
        in_range("ppo.epochs", p.epochs, 1..=1000)?;
        in_range("ppo.minibatches", p.minibatches, 1..=1 << 20)?;
        in_range("ppo.lr", p.lr, 1e-12..=1.0)?;
        in_range("ppo.max_grad_norm", p.max_grad_norm, 1e-9..=1e9)?;
        self.policy.check().context("policy")?;
        self.discriminator.check().context("discriminator")
    }
}

impl<P, D> CoTrainConfig<P, D> {
    /// The loop's shape, in a line.
    pub fn describe(&self) -> String {
        format!("{} envs × {} steps per rollout, {} steps in all", self.envs, self.steps, self.total_steps)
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
pub struct Checkpoint<P, D> {
    pub format: String,
    pub config: CoTrainConfig<P, D>,
    pub objects: Vec<String>,
    pub steps: u64,
    pub episodes_started: u64,
    pub last_retrain: u64,
    pub curve: Vec<CurvePoint>,
    pub seconds: f64,
    pub software: String,
    pub policy_weights: String,
}

/// A task's checkpoint.
pub type CheckpointOf<T> = Checkpoint<<T as CoTask>::PolicyConfig, <T as CoTask>::LearntConfig>;
/// A task's configuration.
pub type ConfigOf<T> = CoTrainConfig<<T as CoTask>::PolicyConfig, <T as CoTask>::LearntConfig>;

/// What a task brings to the loop: its episodes, its policy and discriminator networks, and how
/// the discriminator is made, retrained and stored.
pub trait CoTask: Sync {
    /// One episode in progress.
    type Env: Send;
    /// What the discriminator judges (a grid, a contact cloud)…
    type Judged: ?Sized;
    /// …and keeps of it in its buffer.
    type Sample: Borrow<Self::Judged> + Clone;
    type Policy: PolicyNet;
    type PolicyConfig: Heads + Clone + PartialEq + Debug + Serialize + DeserializeOwned;
    type Learnt: Discriminator<Self::Judged>;
    type LearntConfig: Classes + Clone + PartialEq + Debug + Serialize + DeserializeOwned;
    /// The checkpoint's `format`.
    const FORMAT: &'static str;

    fn objects(&self) -> Vec<String>;
    fn policy(&self, config: &Self::PolicyConfig, seed: i64, device: Device) -> Self::Policy;
    /// A new discriminator, or the one in `init`.
    fn learnt(
        &self,
        config: &Self::LearntConfig,
        seed: i64,
        init: Option<&Path>,
        device: Device,
    ) -> Result<Self::Learnt>;
    /// PPO-ICP's judge.
    fn icp(&self) -> Box<dyn Discriminator<Self::Judged>>;
    fn env(&self, object: usize, seed: u64, noise: f64) -> Result<Self::Env>;
    /// The observations of `envs` by a policy of configuration `policy`, one row each.
    fn observe(&self, policy: &Self::PolicyConfig, envs: &[&Self::Env], device: Device) -> Tensor;
    /// Makes move `action`; whether it added evidence.
    fn step(env: &mut Self::Env, action: usize) -> Result<bool>;
    /// Counts an action that named an object (all-in-one).
    fn count_action(env: &mut Self::Env);
    fn actions(env: &Self::Env) -> usize;
    fn object(env: &Self::Env) -> usize;
    fn judged(env: &Self::Env) -> &Self::Judged;
    fn sample(env: &Self::Env) -> Self::Sample;
    /// Samples of `episodes` heuristic episodes (sample, object, episode number).
    fn prefill(&self, episodes: usize, noise: f64, seed: u64) -> Result<Vec<(Self::Sample, i64, u64)>>;
    /// Retrains on (sample, object, episode) triples, whole episodes held out.
    fn retrain(
        &self,
        learnt: &mut Self::Learnt,
        set: Vec<(Self::Sample, i64, usize)>,
        training: &TrainConfig,
        progress: impl FnMut(f64, String) -> bool,
    ) -> Result<TrainReport>;
    fn save_learnt(&self, learnt: &Self::Learnt, dir: &Path, state: &CheckpointOf<Self>) -> Result<()>;
    fn load_learnt(&self, dir: &Path, device: Device) -> Result<Self::Learnt>;
}

struct Env<E> {
    episode: E,
    index: u64,
    confident: bool,
}

/// Steps every environment by its move (`None`: it does not move), the environments split over
/// `threads` worker threads (each keeps its episodes' order, so the result is the same for any
/// count). Returns which steps added evidence.
fn step_all<T: CoTask>(envs: &mut [Env<T::Env>], actions: &[Option<usize>], threads: usize) -> Result<Vec<bool>> {
    let step = |e: &mut Env<T::Env>, a: Option<usize>| match a {
        Some(a) => T::step(&mut e.episode, a),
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

/// What judges the explorer's episodes while it learns.
enum Judge<T: CoTask> {
    Learnt(T::Learnt),
    Fixed(Box<dyn Discriminator<T::Judged>>),
    None,
}

/// Co-trains, or resumes the checkpoint in `dir`, reporting each rollout (the fraction of the
/// step budget done, and a line); a cancelled `progress` stops it after a checkpoint. Returns the
/// final checkpoint.
pub fn co_train<T: CoTask>(
    task: &T,
    config: &ConfigOf<T>,
    dir: &Path,
    init_discriminator: Option<&Path>,
    device: Device,
    progress: &crate::jobs::Progress,
) -> Result<CheckpointOf<T>> {
    config.check().context("co-training configuration")?;
    crate::session::fsutil::create_private_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let (policy, judge, state) = open_run(task, config, dir, init_discriminator, device)?;
    let mut run = Training::start(task, policy, judge, state, device)?;
    let config = run.state.config.clone();
    let started = std::time::Instant::now();
    let seconds0 = run.state.seconds;
    let mut opt = ppo::optimizer(&run.policy, config.ppo.lr)?;
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed ^ run.state.steps);
    let mut last_checkpoint = run.state.steps;
    while run.state.steps < config.total_steps {
        let rollout = run.collect(&mut rng)?;
        // The learning rate anneals linearly to zero over the whole budget.
        let lr = config.ppo.lr * (1.0 - run.state.steps as f64 / config.total_steps as f64).max(0.0);
        let terms = ppo::update(&run.policy, &mut opt, &rollout, &config.ppo, lr, &mut rng)?;
        run.state.steps += (config.steps * config.envs) as u64;
        run.retrain_if_due(&mut rng, progress)?;
        run.state.seconds = seconds0 + started.elapsed().as_secs_f64();
        let line = run.record(&terms);
        progress.report(run.state.steps as f64 / config.total_steps.max(1) as f64, line);
        let go_on = !progress.cancelled();
        let steps = run.state.steps;
        if steps - last_checkpoint >= config.checkpoint_every || !go_on || steps >= config.total_steps {
            let learnt = match &run.judge {
                Judge::Learnt(l) => Some(l),
                _ => None,
            };
            save_checkpoint(task, dir, &run.policy, learnt, &run.state)?;
            last_checkpoint = steps;
        }
        if !go_on {
            break;
        }
    }
    Ok(run.state)
}

/// The run's networks and state: the checkpoint's in `dir` when there is one, new ones otherwise.
/// A resumed run keeps its own configuration but the step budget.
fn open_run<T: CoTask>(
    task: &T,
    config: &ConfigOf<T>,
    dir: &Path,
    init_discriminator: Option<&Path>,
    device: Device,
) -> Result<(T::Policy, Judge<T>, CheckpointOf<T>)> {
    let names = task.objects();
    // Only a folder without a checkpoint starts afresh: a damaged one is an error, never overwritten.
    let resumed = if dir.join("checkpoint.json").exists() { Some(load_checkpoint(task, dir, device)?) } else { None };
    let (policy, learnt, mut state) = match resumed {
        Some((policy, learnt, state)) => {
            if state.objects != names {
                bail!("{}: the checkpoint was trained on other objects", dir.display());
            }
            (policy, learnt, state)
        }
        None => {
            let policy = task.policy(&config.policy, config.seed as i64, device);
            let learnt = match config.variant {
                Variant::Tandem => {
                    Some(task.learnt(&config.discriminator, config.seed as i64 + 1, init_discriminator, device)?)
                }
                _ => None,
            };
            let state = Checkpoint {
                format: T::FORMAT.into(),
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
            (policy, learnt, state)
        }
    };
    // The budget may be extended; what would make it another experiment is refused.
    let saved = &state.config;
    if (saved.variant, saved.seed, saved.noise.to_bits(), &saved.policy)
        != (config.variant, config.seed, config.noise.to_bits(), &config.policy)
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
    let judge: Judge<T> = match (state.config.variant, learnt) {
        (Variant::Tandem, Some(l)) => Judge::Learnt(l),
        (Variant::Tandem, None) => bail!("{}: a TANDEM checkpoint without its discriminator", dir.display()),
        (Variant::PpoIcp, _) => Judge::Fixed(task.icp()),
        (Variant::AllInOne, _) => Judge::None,
    };
    Ok((policy, judge, state))
}

/// One co-training run between its rollouts: the policy, the judge, the environments under way,
/// the discriminator's sample buffer and the episodes ended since the last curve point.
struct Training<'a, T: CoTask> {
    task: &'a T,
    config: ConfigOf<T>,
    device: Device,
    policy: T::Policy,
    judge: Judge<T>,
    state: CheckpointOf<T>,
    buffer: VecDeque<(T::Sample, i64, u64)>,
    envs: Vec<Env<T::Env>>,
    /// (correct, actions) of each episode ended since the last curve point.
    ended: Vec<(bool, usize)>,
    /// Prefill episodes are numbered first, so held-out validation stays the newest explorer
    /// episodes.
    prefill: u64,
    last_accuracy: Option<f64>,
}

impl<'a, T: CoTask> Training<'a, T> {
    fn start(
        task: &'a T,
        policy: T::Policy,
        judge: Judge<T>,
        state: CheckpointOf<T>,
        device: Device,
    ) -> Result<Training<'a, T>> {
        let config = state.config.clone();
        let learns = matches!(judge, Judge::Learnt(_));
        let mut buffer = VecDeque::with_capacity(config.buffer.min(1 << 20));
        let prefill = if learns { config.prefill as u64 } else { 0 };
        if prefill > 0 {
            for item in task.prefill(config.prefill, config.noise, config.seed)? {
                if buffer.len() < config.buffer {
                    buffer.push_back(item);
                }
            }
        }
        let last_accuracy = state.curve.last().and_then(|p| p.discriminator_accuracy);
        let mut run = Training {
            task,
            config,
            device,
            policy,
            judge,
            state,
            buffer,
            envs: Vec::new(),
            ended: Vec::new(),
            prefill,
            last_accuracy,
        };
        for _ in 0..run.config.envs {
            let env = run.new_env()?;
            run.envs.push(env);
        }
        Ok(run)
    }

    fn learns(&self) -> bool {
        matches!(self.judge, Judge::Learnt(_))
    }

    /// The next episode, numbered in the order started.
    fn new_env(&mut self) -> Result<Env<T::Env>> {
        let index = self.state.episodes_started;
        let seed = episode_seed(self.config.seed ^ 0x7472_6169_6e69_6e67, index as usize);
        let object = episode_object(seed, self.state.objects.len());
        let episode = self.task.env(object, seed, self.config.noise)?;
        self.state.episodes_started += 1;
        Ok(Env { episode, index, confident: false })
    }

    fn observe(&self) -> Tensor {
        let envs: Vec<&T::Env> = self.envs.iter().map(|e| &e.episode).collect();
        self.task.observe(&self.config.policy, &envs, self.device)
    }

    /// One rollout: `steps` moves of every environment, with its advantages and returns.
    fn collect(&mut self, rng: &mut ChaCha8Rng) -> Result<Rollout> {
        let (t_len, n) = (self.config.steps, self.config.envs);
        let mut obs_all: Vec<Tensor> = Vec::with_capacity(t_len);
        let (mut actions, mut logps) = (Vec::with_capacity(t_len * n), Vec::with_capacity(t_len * n));
        let (mut rewards, mut values, mut dones) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..t_len {
            let obs = self.observe();
            let (a, lp, v) = self.policy.act(&obs, Some(rng));
            obs_all.push(obs);
            let (r, d) = self.step(&a)?;
            actions.extend(a);
            logps.extend(lp);
            rewards.push(r);
            values.push(v);
            dones.push(d);
        }
        // Only the values count here: no action is drawn.
        let (_, _, last_values) = self.policy.act(&self.observe(), None);
        let ppo = &self.config.ppo;
        let (adv, ret) = ppo::gae(&rewards, &values, &dones, &last_values, ppo.gamma, ppo.lambda);
        Ok(Rollout {
            obs: Tensor::cat(&obs_all, 0),
            actions,
            logp: logps,
            advantages: adv.concat(),
            returns: ret.concat(),
        })
    }

    /// Every environment's move `a`: the rewards and ends it brings; an ended episode is
    /// replaced by the next.
    fn step(&mut self, a: &[i64]) -> Result<(Vec<f32>, Vec<bool>)> {
        let n = self.envs.len();
        let moves = T::PolicyConfig::MOVES;
        let mut r = vec![0.0f32; n];
        let mut d = vec![false; n];
        // All-in-one's actions past the moves name an object: the episode ends there.
        let chosen: Vec<Option<usize>> = a.iter().map(|x| (*x < moves).then_some(*x as usize)).collect();
        for (k, m) in chosen.iter().enumerate() {
            if m.is_none() {
                let e = &mut self.envs[k];
                T::count_action(&mut e.episode);
                let correct = (a[k] - moves) as usize == T::object(&e.episode);
                r[k] = correct as u8 as f32;
                d[k] = true;
                self.ended.push((correct, T::actions(&e.episode)));
            }
        }
        let mut pending = Vec::new();
        let added = step_all::<T>(&mut self.envs, &chosen, self.config.threads)?;
        let learns = self.learns();
        for (k, e) in self.envs.iter().enumerate() {
            if added[k] {
                if learns {
                    if self.buffer.len() >= self.config.buffer {
                        self.buffer.pop_front();
                    }
                    let sample = (T::sample(&e.episode), T::object(&e.episode) as i64, self.prefill + e.index);
                    self.buffer.push_back(sample);
                }
                pending.push(k);
            }
        }
        let evidence: Vec<&T::Judged> = pending.iter().map(|k| T::judged(&self.envs[*k].episode)).collect();
        let judged = match &mut self.judge {
            Judge::Learnt(l) => l.judge(&evidence)?,
            Judge::Fixed(f) => f.judge(&evidence)?,
            Judge::None => Vec::new(),
        };
        for (k, j) in pending.iter().zip(&judged) {
            if j.confident && !self.envs[*k].confident {
                let e = &mut self.envs[*k];
                e.confident = true;
                r[*k] = 1.0;
                d[*k] = true;
                self.ended.push((j.best == T::object(&e.episode), T::actions(&e.episode)));
            }
        }
        for (k, done) in d.iter_mut().enumerate() {
            let actions = T::actions(&self.envs[k].episode);
            if !*done && actions >= self.config.max_actions {
                *done = true;
                self.ended.push((false, actions));
            }
            if *done {
                self.envs[k] = self.new_env()?;
            }
        }
        Ok((r, d))
    }

    /// Retrains the learnt discriminator on a sample of the buffer when it is due.
    fn retrain_if_due(&mut self, rng: &mut ChaCha8Rng, progress: &crate::jobs::Progress) -> Result<()> {
        let (config, state) = (&self.config, &mut self.state);
        // Validation holds out whole episodes: the buffer needs samples of two at least.
        let buffer = &self.buffer;
        let (oldest, newest) = (buffer.front().map_or(0, |b| b.2), buffer.back().map_or(0, |b| b.2));
        let enough = buffer.len() >= 32 && newest > oldest;
        let Judge::Learnt(disc) = &mut self.judge else { return Ok(()) };
        if state.steps - state.last_retrain < config.discriminator_every || !enough {
            return Ok(());
        }
        let take = config.discriminator_samples.min(buffer.len());
        let mut set = Vec::with_capacity(take);
        for _ in 0..take {
            let (s, label, episode) = &buffer[rng.random_range(0..buffer.len())];
            set.push((s.clone(), *label, *episode as usize));
        }
        // Episode ids as they come: hold out the newest tenth.
        let first = set.iter().map(|s| s.2).min().unwrap_or(0);
        set.iter_mut().for_each(|s| s.2 -= first);
        let training = TrainConfig {
            epochs: config.discriminator_epochs,
            seed: rng.random_range(0..i64::MAX),
            ..Default::default()
        };
        let done = state.steps as f64 / config.total_steps.max(1) as f64;
        let rep = self.task.retrain(disc, set, &training, |f, what| {
            progress.report(done, format!("retraining the discriminator on {take} samples: {:.0} % {what}", f * 100.0));
            !progress.cancelled()
        });
        let cancelled = progress.cancelled();
        match rep {
            Ok(rep) => self.last_accuracy = Some(rep.epochs[rep.best_epoch].validation_accuracy),
            Err(_) if cancelled => {}
            Err(e) => return Err(e),
        }
        state.last_retrain = state.steps;
        Ok(())
    }

    /// The curve's point for the episodes ended since the last one (none if none ended), and
    /// the progress line.
    fn record(&mut self, terms: &ppo::LossTerms) -> String {
        let (steps, total) = (self.state.steps, self.config.total_steps);
        if self.ended.is_empty() {
            return format!("{steps} / {total} steps · no episode ended yet");
        }
        let ended = std::mem::take(&mut self.ended);
        let success = ended.iter().filter(|(ok, _)| *ok).count() as f64 / ended.len() as f64;
        let length = ended.iter().map(|(_, l)| *l as f64).sum::<f64>() / ended.len() as f64;
        let p = CurvePoint {
            steps,
            episodes: ended.len() as u64,
            success,
            length,
            discriminator_accuracy: self.last_accuracy,
            policy_loss: terms.policy,
            entropy: terms.entropy,
        };
        let untrained = if self.learns() { "untrained" } else { "none" };
        let line = format!(
            "{steps} / {total} steps · success {:.2} · length {:.0} · discriminator {} · entropy {:.2}",
            p.success,
            p.length,
            p.discriminator_accuracy.map_or(untrained.into(), |a| format!("{:.1} %", a * 100.0)),
            p.entropy
        );
        self.state.curve.push(p);
        line
    }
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

fn save_checkpoint<T: CoTask>(
    task: &T,
    dir: &Path,
    policy: &T::Policy,
    learnt: Option<&T::Learnt>,
    state: &CheckpointOf<T>,
) -> Result<()> {
    // Weights first, the JSON that vouches for them last: a crash in between leaves the previous
    // JSON with weights a few steps newer, never a JSON without weights.
    crate::intent::store::save_weights(policy.var_store(), dir, "policy")?;
    if let Some(learnt) = learnt {
        task.save_learnt(learnt, dir, state)?;
    }
    crate::intent::store::save_header(state, dir, "checkpoint")?;
    Ok(())
}

/// The policy, discriminator (TANDEM's; the other variants have none to learn) and state of a
/// checkpoint folder.
#[allow(clippy::type_complexity)]
pub fn load_checkpoint<T: CoTask>(
    task: &T,
    dir: &Path,
    device: Device,
) -> Result<(T::Policy, Option<T::Learnt>, CheckpointOf<T>)> {
    let json = dir.join("checkpoint.json");
    let state: CheckpointOf<T> = crate::intent::store::load_header(&json, T::FORMAT, |c: &CheckpointOf<T>| &c.format)?;
    state.config.check().with_context(|| format!("{}: config", json.display()))?;
    if state.objects != task.objects() {
        bail!("{}: trained on objects {:?}, not these {:?}", dir.display(), state.objects, task.objects());
    }
    let mut policy = task.policy(&state.config.policy, 0, device);
    let weights = crate::intent::store::weights_path(&json, &state.policy_weights);
    policy.var_store_mut().load(&weights).with_context(|| format!("reading {}", weights.display()))?;
    let learnt = match state.config.variant {
        Variant::Tandem => Some(task.load_learnt(dir, device)?),
        _ => None,
    };
    Ok((policy, learnt, state))
}

/// A checkpoint's variant and objects, read without its networks (to check a `--policy`).
pub fn checkpoint_variant(dir: &Path, format: &str) -> Result<(Variant, Vec<String>)> {
    #[derive(Deserialize)]
    struct Head {
        format: String,
        config: HeadConfig,
        objects: Vec<String>,
    }
    #[derive(Deserialize)]
    struct HeadConfig {
        #[serde(default)]
        variant: Variant,
    }
    let head: Head = crate::intent::store::load_header(&dir.join("checkpoint.json"), format, |h: &Head| &h.format)?;
    Ok((head.config.variant, head.objects))
}

/// An index drawn from (unnormalised) probabilities with `rng`: how a learnt explorer samples
/// its policy in trials, from its own seeded stream so an episode replays exactly.
pub fn sample(rng: &mut ChaCha8Rng, probs: &[f32]) -> usize {
    let total: f32 = probs.iter().sum();
    let u = rng.random_range(0.0..1.0f32) * total;
    let mut acc = 0.0;
    for (k, p) in probs.iter().enumerate() {
        acc += p;
        if u < acc {
            return k;
        }
    }
    probs.len().saturating_sub(1)
}

/// The action distribution of `policy` for one observation (the moves first, then any
/// declarations).
pub fn probabilities(policy: &impl PolicyNet, obs: &Tensor) -> Result<Vec<f32>> {
    let p = tch::no_grad(|| policy.forward(obs).0.softmax(-1, tch::Kind::Float));
    Ok(Vec::try_from(p.to_device(Device::Cpu).reshape([-1]))?)
}

/// A learnt explorer's policy with its observation of its episode (one row), so the trials of
/// a batch evaluate the policy they share in one forward ([`distributions`]).
pub struct PolicyInput {
    pub policy: std::rc::Rc<dyn PolicyNet>,
    pub obs: Tensor,
}

/// Each input's action distribution, in order: one forward per policy the inputs share.
pub fn distributions(inputs: &[PolicyInput]) -> Result<Vec<Vec<f32>>> {
    let mut out: Vec<Option<Vec<f32>>> = vec![None; inputs.len()];
    let mut left: Vec<usize> = (0..inputs.len()).collect();
    while let Some(&first) = left.first() {
        let policy = &inputs[first].policy;
        let (same, other): (Vec<usize>, Vec<usize>) =
            left.iter().partition(|k| std::rc::Rc::ptr_eq(&inputs[**k].policy, policy));
        let obs: Vec<Tensor> = same.iter().map(|k| inputs[*k].obs.shallow_clone()).collect();
        let p = tch::no_grad(|| policy.forward(&Tensor::cat(&obs, 0)).0.softmax(-1, tch::Kind::Float));
        let actions = p.size()[1] as usize;
        let flat: Vec<f32> = Vec::try_from(p.to_device(Device::Cpu).reshape([-1]))?;
        for (k, row) in same.iter().zip(flat.chunks(actions)) {
            out[*k] = Some(row.to_vec());
        }
        left = other;
    }
    Ok(out.into_iter().map(Option::unwrap_or_default).collect())
}

/// Where a task's training (co-training, or GEOTACT's policy) keeps its checkpoints by default.
pub fn default_dir(data_dir: &Path, task: super::task::Task, name: &str) -> PathBuf {
    use super::task::Task;
    let folder = match task {
        Task::Tandem3d => "tandem3d-training",
        Task::Geotact => "geotact-training",
        Task::Tandem => "tandem",
    };
    super::runs::runs_dir(data_dir).join(folder).join(name)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tactile::tandem::cotrain::Tandem;
    use crate::tactile::tandem::world::{Episode, Shape};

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

    #[test]
    fn sampling_follows_the_probabilities_and_never_leaves_them() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut counts = [0usize; 3];
        for _ in 0..3000 {
            counts[sample(&mut rng, &[0.2, 0.0, 0.6])] += 1;
        }
        assert_eq!(counts[1], 0, "a zero-probability action is never drawn");
        assert!((counts[2] as f64 / 3000.0 - 0.75).abs() < 0.04, "{counts:?}");
    }

    #[test]
    fn environments_step_the_same_on_one_thread_or_several() {
        let shapes = vec![Shape::rectangle("bar", 0.14, 0.03), Shape::rectangle("square", 0.06, 0.06)];
        let make = || -> Vec<Env<Episode>> {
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
            assert_eq!(
                step_all::<Tandem>(&mut one, &actions, 1).unwrap(),
                step_all::<Tandem>(&mut three, &actions, 3).unwrap()
            );
        }
        for (a, b) in one.iter().zip(&three) {
            assert_eq!(a.episode.grid(), b.episode.grid());
        }
    }

    #[test]
    fn a_checkpoint_whose_numbers_no_loop_can_run_is_refused_naming_the_file_and_field() {
        let shapes = vec![Shape::rectangle("bar", 0.14, 0.03), Shape::rectangle("square", 0.06, 0.06)];
        let task = Tandem { shapes: &shapes };
        let config = crate::tactile::tandem::cotrain::CoTrainConfig {
            envs: 2,
            steps: 8,
            total_steps: 16,
            prefill: 0,
            ..crate::tactile::tandem::cotrain::CoTrainConfig::small(2)
        };
        let dir = tempfile::tempdir().unwrap();
        co_train(&task, &config, dir.path(), None, Device::Cpu, &crate::jobs::Progress::unwatched()).unwrap();
        let json = dir.path().join("checkpoint.json");
        let text = std::fs::read_to_string(&json).unwrap();
        for (field, bad) in [("\"envs\": 2", "\"envs\": 0"), ("\"noise\": 0.005", "\"noise\": 1.5")] {
            std::fs::write(&json, text.replace(field, bad)).unwrap();
            let err = format!("{:#}", load_checkpoint(&task, dir.path(), Device::Cpu).err().expect("refused"));
            assert!(err.contains("checkpoint.json"), "{err}");
            assert!(err.contains(if bad.contains("envs") { "envs 0" } else { "noise" }), "{err}");
        }
        // The configuration asked for is checked too, before anything is written.
        let other = tempfile::tempdir().unwrap();
        let zero = crate::tactile::tandem::cotrain::CoTrainConfig { steps: 0, ..config };
        let err = co_train(&task, &zero, other.path(), None, Device::Cpu, &crate::jobs::Progress::unwatched());
        assert!(format!("{:#}", err.err().unwrap()).contains("steps 0"));
        assert!(!other.path().join("checkpoint.json").exists());
    }
}
