//! Proximal policy optimisation for the explorers (TANDEM's and TANDEM3D's, METHODS.md):
//! generalised advantage estimation and the clipped surrogate loss with value and entropy terms,
//! for any [`PolicyNet`]; the grid explorer's actor-critic shares a CNN trunk (its observations
//! are `channels × side × side` images), TANDEM3D's a PointNet++ one (`tandem3d::policy`).

use anyhow::Result;
use serde::{Deserialize, Serialize};
use tch::nn::{self, OptimizerConfig};
use tch::{Device, Kind, Tensor};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct PolicyConfig {
    pub channels: i64,
    pub side: i64,
    pub conv1: i64,
    pub conv2: i64,
    pub hidden: i64,
    pub actions: i64,
}

impl super::cotrain::Heads for PolicyConfig {
    const MOVES: i64 = 4;

    fn set_actions(&mut self, actions: i64) {
        self.actions = actions;
    }

    fn check(&self) -> Result<()> {
        use super::cotrain::in_range;
        in_range("channels", self.channels, 1..=64)?;
        // Two 3 × 3 convolutions and a 2 × 2 pool need a side of 6 at least.
        in_range("side", self.side, 6..=1024)?;
        for (what, w) in [("conv1", self.conv1), ("conv2", self.conv2), ("hidden", self.hidden)] {
            in_range(what, w, 1..=4096)?;
        }
        in_range("actions", self.actions, 1..=1024)
    }
}

impl PolicyConfig {
    /// The discriminator's trunk on the explorer's three planes (free, contact, finger).
    pub fn paper(actions: i64) -> Self {
        PolicyConfig {
            channels: 3,
            side: crate::tactile::tandem::world::GRID as i64,
            conv1: 32,
            conv2: 64,
            hidden: 128,
            actions,
        }
    }

    pub fn small(actions: i64) -> Self {
        PolicyConfig {
            channels: 3,
            side: crate::tactile::tandem::world::GRID as i64,
            conv1: 8,
            conv2: 16,
            hidden: 64,
            actions,
        }
    }
}

pub struct ActorCritic {
    pub vs: nn::VarStore,
    pub config: PolicyConfig,
    conv1: nn::Conv2D,
    conv2: nn::Conv2D,
    fc: nn::Linear,
    actor: nn::Linear,
    critic: nn::Linear,
}

impl ActorCritic {
    pub fn new(config: PolicyConfig, seed: i64, device: Device) -> Self {
        // libtorch's one generator, held for the draws of this network's weights: another
        // thread's seeded work (a test, a job) must not interleave with them.
        let _seeded = crate::intent::seeded_torch(seed);
        let vs = nn::VarStore::new(device);
        let root = vs.root();
        let pooled = (config.side - 4) / 2;
        let conv1 = nn::conv2d(&root / "conv1", config.channels, config.conv1, 3, Default::default());
        let conv2 = nn::conv2d(&root / "conv2", config.conv1, config.conv2, 3, Default::default());
        let fc = nn::linear(&root / "fc", config.conv2 * pooled * pooled, config.hidden, Default::default());
        // Small initial actor weights keep the first policy near uniform, as PPO implementations do.
        let small = nn::LinearConfig { ws_init: nn::Init::Randn { mean: 0.0, stdev: 0.01 }, ..Default::default() };
        let actor = nn::linear(&root / "actor", config.hidden, config.actions, small);
        let critic = nn::linear(&root / "critic", config.hidden, 1, Default::default());
        ActorCritic { vs, config, conv1, conv2, fc, actor, critic }
    }
}

impl PolicyNet for ActorCritic {
    fn forward(&self, obs: &Tensor) -> (Tensor, Tensor) {
        let h = obs.apply(&self.conv1).relu().apply(&self.conv2).relu().max_pool2d_default(2);
        let h = h.flatten(1, -1).apply(&self.fc).relu();
        (h.apply(&self.actor), h.apply(&self.critic).squeeze_dim(-1))
    }

    fn var_store(&self) -> &nn::VarStore {
        &self.vs
    }

    fn var_store_mut(&mut self) -> &mut nn::VarStore {
        &mut self.vs
    }
}

/// A policy PPO can train: a batch of observations (one row per environment along the first
/// dimension) to action logits and state values.
pub trait PolicyNet {
    /// Action logits `[n, actions]` and state values `[n]`.
    fn forward(&self, obs: &Tensor) -> (Tensor, Tensor);

    fn var_store(&self) -> &nn::VarStore;
    fn var_store_mut(&mut self) -> &mut nn::VarStore;

    /// One action per observation, sampled with `sampler` (the training's own stream, so a
    /// seeded training does not depend on what else draws from libtorch's one global
    /// generator) or the most likely without one; returns actions, their log-probabilities and
    /// values.
    fn act(&self, obs: &Tensor, sampler: Option<&mut rand_chacha::ChaCha8Rng>) -> (Vec<i64>, Vec<f32>, Vec<f32>) {
        tch::no_grad(|| {
            let (logits, values) = self.forward(obs);
            let actions = match sampler {
                None => logits.argmax(-1, false),
                Some(rng) => {
                    let (n, k) = (logits.size()[0], logits.size()[1] as usize);
                    let p = logits.softmax(-1, Kind::Float).to_device(Device::Cpu);
                    let p = Vec::<f32>::try_from(p.reshape([-1])).unwrap_or_default();
                    let drawn: Vec<i64> =
                        p.chunks(k.max(1)).map(|row| super::cotrain::sample(rng, row) as i64).collect();
                    Tensor::from_slice(&drawn[..(n as usize).min(drawn.len())]).to_device(logits.device())
                }
            };
            let logp = logits.log_softmax(-1, Kind::Float).gather(1, &actions.unsqueeze(-1), false).squeeze_dim(-1);
            let to_vec_f =
                |t: Tensor| Vec::<f32>::try_from(t.to_device(Device::Cpu).to_kind(Kind::Float)).unwrap_or_default();
            let a = Vec::<i64>::try_from(actions.to_device(Device::Cpu)).unwrap_or_default();
            (a, to_vec_f(logp), to_vec_f(values))
        })
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PpoConfig {
    pub gamma: f64,
    pub lambda: f64,
    pub clip: f64,
    pub entropy: f64,
    pub value: f64,
    pub epochs: usize,
    pub minibatches: usize,
    pub lr: f64,
    pub max_grad_norm: f64,
}

impl Default for PpoConfig {
    /// TANDEM's public code: γ 0.99, λ 0.95, clip 0.1, entropy 0.05, 4 epochs of 4 minibatches, lr 1e-3.
    fn default() -> Self {
        PpoConfig {
            gamma: 0.99,
            lambda: 0.95,
            clip: 0.1,
            entropy: 0.05,
            value: 0.5,
            epochs: 4,
            minibatches: 4,
            lr: 1e-3,
            max_grad_norm: 0.5,
        }
    }
}

/// Generalised advantage estimation over a rollout laid out `[step][env]`. `dones[t][e]` is true
/// when the episode ended at step `t` (the next observation is a fresh episode's), so nothing
/// flows back across it. Returns (advantages, returns), same layout.
pub fn gae(
    rewards: &[Vec<f32>],
    values: &[Vec<f32>],
    dones: &[Vec<bool>],
    last_values: &[f32],
    gamma: f64,
    lambda: f64,
) -> (Vec<Vec<f32>>, Vec<Vec<f32>>) {
    let (t_len, envs) = (rewards.len(), last_values.len());
    let mut adv = vec![vec![0.0f32; envs]; t_len];
    let mut ret = vec![vec![0.0f32; envs]; t_len];
    for e in 0..envs {
        let mut running = 0.0f64;
        for t in (0..t_len).rev() {
            let next_value = if t + 1 < t_len { values[t + 1][e] } else { last_values[e] } as f64;
            let live = if dones[t][e] { 0.0 } else { 1.0 };
            let delta = rewards[t][e] as f64 + gamma * next_value * live - values[t][e] as f64;
            running = delta + gamma * lambda * live * running;
            adv[t][e] = running as f32;
            ret[t][e] = (running + values[t][e] as f64) as f32;
        }
    }
    (adv, ret)
}

/// The three terms of PPO's loss, for logging.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LossTerms {
    pub policy: f64,
    pub value: f64,
    pub entropy: f64,
}

/// Clipped surrogate + value − entropy (to minimise).
pub fn ppo_loss(
    logits: &Tensor,
    values: &Tensor,
    actions: &Tensor,
    old_logp: &Tensor,
    advantages: &Tensor,
    returns: &Tensor,
    cfg: &PpoConfig,
) -> (Tensor, LossTerms) {
    let logp_all = logits.log_softmax(-1, Kind::Float);
    let logp = logp_all.gather(1, &actions.unsqueeze(-1), false).squeeze_dim(-1);
    let ratio = (&logp - old_logp).exp();
    let clipped = ratio.clamp(1.0 - cfg.clip, 1.0 + cfg.clip);
    let policy = -(&ratio * advantages).min_other(&(clipped * advantages)).mean(Kind::Float);
    let value = (values - returns).square().mean(Kind::Float);
    let entropy = -(logp_all.exp() * &logp_all).sum_dim_intlist(-1, false, Kind::Float).mean(Kind::Float);
    let terms = LossTerms {
        policy: policy.double_value(&[]),
        value: value.double_value(&[]),
        entropy: entropy.double_value(&[]),
    };
    (&policy + cfg.value * &value - cfg.entropy * &entropy, terms)
}

/// One rollout, flattened `[step × env]` in step-major order.
pub struct Rollout {
    pub obs: Tensor,
    pub actions: Vec<i64>,
    pub logp: Vec<f32>,
    pub advantages: Vec<f32>,
    pub returns: Vec<f32>,
}

/// Epochs of minibatch updates on one rollout; advantages are normalised per minibatch.
pub fn update(
    model: &impl PolicyNet,
    opt: &mut nn::Optimizer,
    rollout: &Rollout,
    cfg: &PpoConfig,
    lr: f64,
    rng: &mut impl rand::Rng,
) -> Result<LossTerms> {
    use rand::seq::SliceRandom;
    opt.set_lr(lr);
    let n = rollout.actions.len();
    let device = model.var_store().device();
    let actions = Tensor::from_slice(&rollout.actions).to_device(device);
    let old_logp = Tensor::from_slice(&rollout.logp).to_device(device);
    let adv = Tensor::from_slice(&rollout.advantages).to_device(device);
    let ret = Tensor::from_slice(&rollout.returns).to_device(device);
    let mut order: Vec<i64> = (0..n as i64).collect();
    let size = n.div_ceil(cfg.minibatches.max(1));
    let mut last = LossTerms::default();
    for _ in 0..cfg.epochs {
        order.shuffle(rng);
        for chunk in order.chunks(size) {
            let idx = Tensor::from_slice(chunk).to_device(device);
            let a = adv.index_select(0, &idx);
            let a = if chunk.len() > 1 { (&a - a.mean(Kind::Float)) / (a.std(true) + 1e-8) } else { a };
            let (logits, values) = model.forward(&rollout.obs.index_select(0, &idx));
            let (loss, terms) = ppo_loss(
                &logits,
                &values,
                &actions.index_select(0, &idx),
                &old_logp.index_select(0, &idx),
                &a,
                &ret.index_select(0, &idx),
                cfg,
            );
            opt.zero_grad();
            loss.backward();
            opt.clip_grad_norm(cfg.max_grad_norm);
            opt.step();
            last = terms;
        }
    }
    Ok(last)
}

pub fn optimizer(model: &impl PolicyNet, lr: f64) -> Result<nn::Optimizer> {
    Ok(nn::Adam { eps: 1e-5, ..Default::default() }.build(model.var_store(), lr)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn gae_matches_a_hand_computation_and_stops_at_episode_ends() {
        // One env, three steps, γ = 0.5, λ = 1: advantages are discounted returns minus values.
        let rewards = vec![vec![1.0], vec![0.0], vec![2.0]];
        let values = vec![vec![0.5], vec![0.25], vec![1.0]];
        let (adv, ret) = gae(&rewards, &values, &[vec![false], vec![false], vec![false]], &[4.0], 0.5, 1.0);
        // Returns: 2 + 0.5·4 = 4; 0 + 0.5·4 = 2; 1 + 0.5·2 = 2.
        assert_eq!(ret, vec![vec![2.0], vec![2.0], vec![4.0]]);
        assert_eq!(adv, vec![vec![1.5], vec![1.75], vec![3.0]]);
        // An episode ending at step 1: step 1 sees no value beyond, step 0 none of step 2.
        let (_, ret) = gae(&rewards, &values, &[vec![false], vec![true], vec![false]], &[4.0], 0.5, 1.0);
        assert_eq!(ret[1][0], 0.0);
        assert_eq!(ret[0][0], 1.0);
        assert_eq!(ret[2][0], 4.0);
    }

    #[test]
    fn the_clipped_loss_ignores_ratios_beyond_the_clip_in_the_advantages_direction() {
        let cfg = PpoConfig { entropy: 0.0, value: 0.0, clip: 0.2, ..Default::default() };
        // Two actions, the new policy doubles the probability of action 0 (0.25 → 0.5).
        let logits = Tensor::from_slice(&[0.0f32, 0.0]).view([1, 2]).set_requires_grad(true);
        let old = Tensor::from_slice(&[0.25f32.ln()]);
        let values = Tensor::from_slice(&[0.0f32]);
        let returns = Tensor::from_slice(&[0.0f32]);
        let act = Tensor::from_slice(&[0i64]);
        // Positive advantage: ratio 2 is clipped to 1.2, so the loss is −1.2 and has no gradient.
        let (loss, _) = ppo_loss(&logits, &values, &act, &old, &Tensor::from_slice(&[1.0f32]), &returns, &cfg);
        assert!((loss.double_value(&[]) + 1.2).abs() < 1e-6);
        loss.backward();
        assert_eq!(logits.grad().abs().sum(Kind::Float).double_value(&[]), 0.0);
        // Negative advantage: the unclipped −2·(−1) = 2 is the pessimistic term and keeps its gradient.
        let logits = Tensor::from_slice(&[0.0f32, 0.0]).view([1, 2]).set_requires_grad(true);
        let (loss, terms) = ppo_loss(&logits, &values, &act, &old, &Tensor::from_slice(&[-1.0f32]), &returns, &cfg);
        assert!((loss.double_value(&[]) - 2.0).abs() < 1e-6);
        assert!((terms.entropy - 2f64.ln()).abs() < 1e-6);
        loss.backward();
        assert!(logits.grad().abs().sum(Kind::Float).double_value(&[]) > 0.0);
    }

    /// A bandit seen through a picture: a bright column on the left or the right of a 6 × 6 image;
    /// action 0 pays when it is left, action 1 when right.
    fn toy_obs(sides: &[bool]) -> Tensor {
        let mut flat = vec![0.0f32; sides.len() * 36];
        for (k, right) in sides.iter().enumerate() {
            for r in 0..6 {
                flat[k * 36 + r * 6 + if *right { 5 } else { 0 }] = 1.0;
            }
        }
        Tensor::from_slice(&flat).view([sides.len() as i64, 1, 6, 6])
    }

    #[test]
    fn ppo_learns_a_toy_problem() {
        let config = PolicyConfig { channels: 1, side: 6, conv1: 4, conv2: 4, hidden: 16, actions: 2 };
        let model = ActorCritic::new(config, 3, Device::Cpu);
        let cfg = PpoConfig { entropy: 0.01, ..Default::default() };
        let mut opt = optimizer(&model, 3e-3).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let score = |model: &ActorCritic, rng: &mut rand_chacha::ChaCha8Rng| {
            let sides: Vec<bool> = (0..200).map(|_| rng.random_bool(0.5)).collect();
            let (a, _, _) = model.act(&toy_obs(&sides), None);
            a.iter().zip(&sides).filter(|(a, r)| (**a == 1) == **r).count() as f64 / 200.0
        };
        let before = score(&model, &mut rng);
        for _ in 0..15 {
            // One-step episodes: the return is the reward.
            let sides: Vec<bool> = (0..64).map(|_| rng.random_bool(0.5)).collect();
            let obs = toy_obs(&sides);
            let (actions, logp, values) = model.act(&obs, Some(&mut rng));
            let rewards: Vec<f32> = actions.iter().zip(&sides).map(|(a, r)| ((*a == 1) == *r) as u8 as f32).collect();
            let (adv, ret) = gae(&[rewards], &[values], &[vec![true; 64]], &[0.0; 64], cfg.gamma, cfg.lambda);
            let rollout = Rollout { obs, actions, logp, advantages: adv[0].clone(), returns: ret[0].clone() };
            update(&model, &mut opt, &rollout, &cfg, 3e-3, &mut rng).unwrap();
        }
        let after = score(&model, &mut rng);
        assert!(after > 0.95 && after > before + 0.2, "accuracy {before} → {after}");
    }
}
