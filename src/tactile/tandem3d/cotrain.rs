//! TANDEM3D's co-training (METHODS.md): the same loop as TANDEM's (`tactile::cotrain`), with
//! the PointNet++ explorer (`policy`) on the twelve actions and the PointNet++ discriminator on
//! the contact cloud; PPO-ICP's judge is `icp`'s. The thesis's heuristics go back to the centre
//! after a long time without a contact; the learnt explorer is not helped so.

use super::MAX_ACTIONS;
use super::episode::Episode3;
use super::explorers::Explorer;
use super::icp::{self, Icp3};
use super::objects::Object3;
use super::pointnet::{self, CloudSet, Collection3, PointNet, PointNetConfig, PointNetFile};
use super::policy::{self, ExplorerConfig, ExplorerNet};
use super::world::{Action3, Contact, Noise3, Reading3};
use crate::tactile::cotrain::{self, CheckpointOf, CoTask, Variant};
use crate::tactile::discriminator::Discriminator;
use crate::tactile::fit::{TrainConfig, TrainReport};
use crate::tactile::ppo::{PolicyNet, PpoConfig};
use crate::tactile::trials::Decision;
use anyhow::Result;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::Path;
use std::rc::Rc;
use tch::{Device, Tensor};

/// TANDEM3D's co-training configuration.
pub type CoTrainConfig3 = cotrain::CoTrainConfig<ExplorerConfig, PointNetConfig>;

impl CoTrainConfig3 {
    /// The thesis's loop at TANDEM's public settings (16 envs × 128 steps, a buffer of 1e6
    /// clouds), the paper's PointNet++ for both networks.
    pub fn paper(objects: i64) -> Self {
        CoTrainConfig3 {
            variant: Variant::Tandem,
            policy: ExplorerConfig::paper(),
            discriminator: PointNetConfig::paper(objects),
            ppo: PpoConfig::default(),
            envs: 16,
            steps: 128,
            total_steps: 10_000_000,
            noise: Noise3::REAL.false_contact,
            buffer: 1_000_000,
            discriminator_every: 200_000,
            discriminator_samples: 200_000,
            discriminator_epochs: 2,
            checkpoint_every: 100_000,
            max_actions: MAX_ACTIONS,
            seed: 1,
            threads: 2,
            prefill: 0,
        }
    }

    /// What this CPU runs in an hour or two: the small networks, short horizons (the thesis's
    /// TANDEM3D needs about 45 actions) and a buffer started from heuristic episodes.
    pub fn small(objects: i64) -> Self {
        CoTrainConfig3 {
            policy: ExplorerConfig::small(),
            discriminator: PointNetConfig::small(objects),
            envs: 8,
            steps: 32,
            total_steps: 40_000,
            buffer: 50_000,
            discriminator_every: 10_000,
            discriminator_samples: 6000,
            discriminator_epochs: 2,
            checkpoint_every: 2048,
            prefill: 200,
            max_actions: 300,
            ..CoTrainConfig3::paper(objects)
        }
    }

    pub fn by_name(name: &str, objects: i64) -> Result<Self> {
        match name {
            "paper" => Ok(Self::paper(objects)),
            "small" => Ok(Self::small(objects)),
            other => anyhow::bail!("unknown co-training configuration `{other}` (small or paper)"),
        }
    }
}

/// TANDEM3D on a set of YCB objects.
pub struct Tandem3<'a> {
    pub objects: &'a [Object3],
}

impl CoTask for Tandem3<'_> {
    type Env = Episode3;
    type Judged = [Contact];
    type Sample = Vec<Contact>;
    type Policy = ExplorerNet;
    type PolicyConfig = ExplorerConfig;
    type Learnt = PointNet;
    type LearntConfig = PointNetConfig;
    const FORMAT: &'static str = "orthotact-tandem3d-checkpoint";

    fn objects(&self) -> Vec<String> {
        self.objects.iter().map(|o| o.name.clone()).collect()
    }

    fn policy(&self, config: &ExplorerConfig, seed: i64, device: Device) -> ExplorerNet {
        ExplorerNet::new(config, seed, device)
    }

    fn learnt(&self, config: &PointNetConfig, seed: i64, init: Option<&Path>, device: Device) -> Result<PointNet> {
        Ok(match init {
            Some(f) => pointnet::load(f, self.objects)?.0,
            None => PointNet::new(config.clone(), seed, device),
        })
    }

    fn icp(&self) -> Box<dyn Discriminator<[Contact]>> {
        Box::new(Icp3::new(self.objects, icp::config()))
    }

    fn env(&self, object: usize, seed: u64, noise: f64) -> Result<Episode3> {
        Episode3::new(self.objects, object, seed, Noise3::of_rate(noise))
    }

    fn observe(&self, policy: &ExplorerConfig, envs: &[&Episode3], device: Device) -> Tensor {
        observe(envs, policy.net.points, device)
    }

    fn step(env: &mut Episode3, action: usize) -> Result<bool> {
        Ok(matches!(env.step(Action3::from_index(action)), Reading3::Contact(_)))
    }

    fn count_action(env: &mut Episode3) {
        env.actions += 1;
    }

    fn actions(env: &Episode3) -> usize {
        env.actions
    }

    fn object(env: &Episode3) -> usize {
        env.object
    }

    fn judged(env: &Episode3) -> &[Contact] {
        env.contacts()
    }

    fn sample(env: &Episode3) -> Vec<Contact> {
        env.contacts().to_vec()
    }

    fn prefill(&self, episodes: usize, noise: f64, seed: u64) -> Result<Vec<(Vec<Contact>, i64, u64)>> {
        let spec = Collection3 { episodes, noise: Noise3::of_rate(noise).into(), seed, ..Collection3::first_use() };
        let set = CloudSet::collect(self.objects, &spec, |_| true)?;
        Ok(set.clouds.into_iter().zip(set.labels).zip(set.episodes).map(|((c, l), e)| (c, l, e as u64)).collect())
    }

    fn retrain(
        &self,
        learnt: &mut PointNet,
        samples: Vec<(Vec<Contact>, i64, usize)>,
        training: &TrainConfig,
        progress: impl FnMut(f64, String) -> bool,
    ) -> Result<TrainReport> {
        let mut set = CloudSet::default();
        for (c, label, episode) in samples {
            set.clouds.push(c);
            set.labels.push(label);
            set.episodes.push(episode);
        }
        pointnet::train(learnt, &set, &TrainConfig { batch: 32, ..*training }, progress)
    }

    fn save_learnt(&self, learnt: &PointNet, dir: &Path, state: &CheckpointOf<Self>) -> Result<()> {
        let mut file = PointNetFile {
            format: String::new(),
            version: 1,
            config: learnt.config.clone(),
            objects: state.objects.clone(),
            collection: Collection3 {
                explorers: vec!["tandem".into()],
                episodes: state.episodes_started as usize,
                noise: Noise3::of_rate(state.config.noise).into(),
                seed: state.config.seed,
                per_episode: 0,
                max_actions: state.config.max_actions,
            },
            training: TrainConfig::default(),
            report: TrainReport { epochs: vec![], best_epoch: 0, train_grids: 0, validation_grids: 0 },
            software: state.software.clone(),
            weights: String::new(),
        };
        file.save(pointnet::FORMAT, &learnt.vs, dir, "discriminator")?;
        Ok(())
    }

    fn load_learnt(&self, dir: &Path, _: Device) -> Result<PointNet> {
        Ok(pointnet::load(&dir.join("discriminator.json"), self.objects)?.0)
    }
}

/// The explorer's view of `episodes`, `[n, points, 7]`.
fn observe(episodes: &[&Episode3], points: usize, device: Device) -> Tensor {
    let rows: Vec<Vec<f32>> = episodes.iter().map(|e| policy::observation(e.contacts(), &e.finger(), points)).collect();
    policy::batch(&rows, points, device)
}

/// The co-trained explorer in trials: samples its policy from its own seeded generator, so an
/// episode replays exactly; all-in-one's actions past the twelve name an object.
pub struct PpoExplorer3 {
    policy: Rc<ExplorerNet>,
    rng: ChaCha8Rng,
}

impl PpoExplorer3 {
    pub fn new(policy: Rc<ExplorerNet>, seed: u64) -> Self {
        PpoExplorer3 { policy, rng: ChaCha8Rng::seed_from_u64(seed) }
    }

    fn probabilities(&self, e: &Episode3) -> Result<Vec<f32>> {
        let obs = observe(&[e], self.policy.config.net.points, self.policy.var_store().device());
        cotrain::probabilities(&*self.policy, &obs)
    }
}

impl Explorer<Episode3> for PpoExplorer3 {
    fn name(&self) -> &'static str {
        "ppo"
    }

    /// A move, drawn from the twelve alone.
    fn act(&mut self, e: &Episode3) -> Action3 {
        let probs = self.probabilities(e).unwrap_or_else(|_| vec![1.0; Action3::COUNT]);
        let k = cotrain::sample(&mut self.rng, &probs[..Action3::COUNT.min(probs.len())]);
        Action3::from_index(k.min(Action3::COUNT - 1))
    }

    fn decide(&mut self, e: &Episode3, _: &mut dyn Discriminator<[Contact]>) -> Result<Decision<Action3>> {
        let probs = self.probabilities(e)?;
        self.decide_given(e, probs)
    }

    fn policy_input(&self, e: &Episode3) -> Option<cotrain::PolicyInput> {
        let obs = observe(&[e], self.policy.config.net.points, self.policy.var_store().device());
        Some(cotrain::PolicyInput { policy: self.policy.clone(), obs })
    }

    fn decide_given(&mut self, _: &Episode3, probs: Vec<f32>) -> Result<Decision<Action3>> {
        let k = cotrain::sample(&mut self.rng, &probs);
        Ok(if k < Action3::COUNT {
            Decision::Move(Action3::from_index(k))
        } else {
            Decision::Declare(k - Action3::COUNT)
        })
    }

    fn returns(&self) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tactile::cotrain::{co_train, load_checkpoint};
    use crate::tactile::tandem3d::trials::{Batch3, heuristic_factory};
    use crate::tactile::trials::run;

    fn two() -> Vec<Object3> {
        Object3::paper_set().into_iter().filter(|o| o.name == "ChipsCan" || o.name == "CrackerBox").collect()
    }

    fn tiny() -> CoTrainConfig3 {
        CoTrainConfig3 {
            envs: 2,
            steps: 8,
            total_steps: 48,
            buffer: 500,
            discriminator_every: 16,
            discriminator_samples: 64,
            discriminator_epochs: 1,
            checkpoint_every: 16,
            max_actions: 20,
            prefill: 4,
            threads: 2,
            ..CoTrainConfig3::small(2)
        }
    }

    #[test]
    fn tandem3d_co_trains_checkpoints_resumes_and_its_explorer_replays_in_trials() {
        let objects = two();
        let task = Tandem3 { objects: &objects };
        let dir = tempfile::tempdir().unwrap();
        let first =
            co_train(&task, &tiny(), dir.path(), None, Device::Cpu, &crate::jobs::Progress::until(|_, _| false))
                .unwrap();
        assert_eq!(first.steps, 16);
        let seen = std::sync::Arc::new(std::sync::Mutex::new(Vec::<String>::new()));
        let log = seen.clone();
        let progress = crate::jobs::Progress::to(move |_, line| log.lock().unwrap().push(line));
        let done = co_train(&task, &tiny(), dir.path(), None, Device::Cpu, &progress).unwrap();
        assert_eq!(done.steps, 48);
        assert!(seen.lock().unwrap().iter().any(|l| l.contains("retraining the discriminator")), "{seen:?}");
        assert!(done.curve.iter().all(|p| p.length <= 20.0 && p.policy_loss.is_finite()), "{:?}", done.curve);
        assert!(dir.path().join("discriminator.json").exists());
        // The checkpoint's explorer and discriminator run trials, the same twice.
        let (policy, disc, back) = load_checkpoint(&task, dir.path(), Device::Cpu).unwrap();
        assert_eq!((back.format.as_str(), back.config.policy.net.classes), (Tandem3::FORMAT, 12));
        let (policy, mut disc) = (Rc::new(policy), disc.expect("TANDEM3D's checkpoint carries its PointNet++"));
        let records = |policy: &Rc<ExplorerNet>, disc: &mut PointNet, parallel: usize| {
            let p = policy.clone();
            let batch = Batch3 {
                objects: two(),
                explorer: Box::new(move |seed| Ok(Box::new(PpoExplorer3::new(p.clone(), seed)) as _)),
                noise: Noise3::REAL,
                seed: 3,
                parallel,
            };
            let mut out = Vec::new();
            run(&batch, disc, &[0, 1], |r| {
                out.push(r);
                Ok(true)
            })
            .unwrap();
            out.sort_by_key(|r| r.index);
            out.into_iter().map(|r| (r.moves, r.contacts)).collect::<Vec<_>>()
        };
        // Side by side, the two trials' policies run in one forward: the same episodes as alone.
        assert_eq!(records(&policy, &mut disc, 2), records(&policy, &mut disc, 1));
        // The heuristics' factory is still the trials' way to a heuristic.
        assert!(heuristic_factory("info-gain")(1).is_ok());
    }

    #[test]
    fn all_in_one_names_objects_and_ppo_icp_learns_from_icp_in_3d() {
        let objects = two();
        let task = Tandem3 { objects: &objects };
        for variant in [Variant::AllInOne, Variant::PpoIcp] {
            let dir = tempfile::tempdir().unwrap();
            let cfg = tiny().with_variant(variant);
            let state =
                co_train(&task, &cfg, dir.path(), None, Device::Cpu, &crate::jobs::Progress::unwatched()).unwrap();
            assert_eq!(state.steps, 48);
            assert!(!dir.path().join("discriminator.json").exists(), "{variant:?} learns no discriminator");
            let (policy, disc, back) = load_checkpoint(&task, dir.path(), Device::Cpu).unwrap();
            assert!(disc.is_none());
            assert_eq!(back.config.variant, variant);
            assert_eq!(policy.config.net.classes, if variant == Variant::AllInOne { 14 } else { 12 });
            // It learnt from its reward alone: the saved policy acts otherwise than its start.
            let start = ExplorerNet::new(&policy.config, cfg.seed as i64, Device::Cpu);
            let e = Episode3::new(&objects, 0, 1, Noise3::NONE).unwrap();
            let obs = observe(&[&e], policy.config.net.points, Device::Cpu);
            let moved = tch::no_grad(|| (policy.forward(&obs).0 - start.forward(&obs).0).abs().max().double_value(&[]));
            assert!(moved > 1e-5, "{variant:?}: the policy's logits moved {moved:e} from its start");
        }
    }
}
