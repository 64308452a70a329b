//! TANDEM's co-training (METHODS.md) on the 2D grid: the PPO explorer sees the grid's three
//! planes through a CNN, the CNN discriminator judges the partial grids; the loop itself is
//! `cotrain`'s, shared with TANDEM3D.

use super::cnn::{self, Cnn, CnnConfig, CnnFile, Collection, GridSet};
use super::explorers::Explorer;
use super::world::{Action, Episode, GRID, Grid, Shape};
use crate::tactile::cotrain::{self, CheckpointOf, Classes, CoTask, Variant};
use crate::tactile::discriminator::Discriminator;
use crate::tactile::fit::{TrainConfig, TrainReport};
use crate::tactile::ppo::{ActorCritic, PolicyConfig, PpoConfig};
use anyhow::Result;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::Path;
use std::rc::Rc;
use tch::{Device, Tensor};

/// TANDEM's co-training configuration.
pub type CoTrainConfig = cotrain::CoTrainConfig<PolicyConfig, CnnConfig>;

impl Classes for CnnConfig {
    fn classes(&self) -> i64 {
        self.classes
    }

    fn check(&self) -> Result<()> {
        use crate::tactile::cotrain::in_range;
        for (what, w) in [("conv1", self.conv1), ("conv2", self.conv2), ("hidden", self.hidden)] {
            in_range(what, w, 1..=4096)?;
        }
        in_range("classes", self.classes, 1..=1024)
    }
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
            max_actions: super::world::MAX_ACTIONS,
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
            other => anyhow::bail!("unknown co-training configuration `{other}` (small or paper)"),
        }
    }
}

/// TANDEM on a set of polygons.
pub struct Tandem<'a> {
    pub shapes: &'a [Shape],
}

impl CoTask for Tandem<'_> {
    type Env = Episode;
    type Judged = Grid;
    type Sample = Grid;
    type Policy = ActorCritic;
    type PolicyConfig = PolicyConfig;
    type Learnt = Cnn;
    type LearntConfig = CnnConfig;
    const FORMAT: &'static str = "orthotact-tandem-checkpoint";

    fn objects(&self) -> Vec<String> {
        self.shapes.iter().map(|s| s.name.clone()).collect()
    }

    fn policy(&self, config: &PolicyConfig, seed: i64, device: Device) -> ActorCritic {
        ActorCritic::new(*config, seed, device)
    }

    fn learnt(&self, config: &CnnConfig, seed: i64, init: Option<&Path>, device: Device) -> Result<Cnn> {
        Ok(match init {
            Some(f) => cnn::load(f, device)?.0,
            None => Cnn::new(*config, seed, device),
        })
    }

    fn icp(&self) -> Box<dyn Discriminator<Grid>> {
        Box::new(super::icp::Icp::new(self.shapes, super::icp::IcpConfig::default()))
    }

    fn env(&self, object: usize, seed: u64, noise: f64) -> Result<Episode> {
        Episode::new(self.shapes, object, seed, noise)
    }

    fn observe(&self, _: &PolicyConfig, envs: &[&Episode], device: Device) -> Tensor {
        observe(envs, device)
    }

    fn step(env: &mut Episode, action: usize) -> Result<bool> {
        Ok(env.step(Action::ALL[action])?.revealed)
    }

    fn count_action(env: &mut Episode) {
        env.actions += 1;
    }

    fn actions(env: &Episode) -> usize {
        env.actions
    }

    fn object(env: &Episode) -> usize {
        env.object
    }

    fn judged(env: &Episode) -> &Grid {
        env.grid()
    }

    fn sample(env: &Episode) -> Grid {
        env.grid().clone()
    }

    fn prefill(&self, episodes: usize, noise: f64, seed: u64) -> Result<Vec<(Grid, i64, u64)>> {
        let spec = Collection { episodes, noise, seed, ..Collection::small() };
        let set = GridSet::collect(self.shapes, &spec, |_| true)?;
        Ok(set.grids.into_iter().zip(set.labels).zip(set.episodes).map(|((g, l), e)| (g, l, e as u64)).collect())
    }

    fn retrain(
        &self,
        learnt: &mut Cnn,
        samples: Vec<(Grid, i64, usize)>,
        training: &TrainConfig,
        progress: impl FnMut(f64, String) -> bool,
    ) -> Result<TrainReport> {
        let mut set = GridSet::default();
        for (g, label, episode) in samples {
            set.grids.push(g);
            set.labels.push(label);
            set.episodes.push(episode);
        }
        cnn::train(learnt, &set, training, progress)
    }

    fn save_learnt(&self, learnt: &Cnn, dir: &Path, state: &CheckpointOf<Self>) -> Result<()> {
        let file = CnnFile {
            format: String::new(),
            version: 1,
            config: learnt.config,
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
            report: TrainReport { epochs: vec![], best_epoch: 0, train_grids: 0, validation_grids: 0 },
            software: state.software.clone(),
            weights: String::new(),
        };
        cnn::save(learnt, &file, dir, "discriminator")?;
        Ok(())
    }

    fn load_learnt(&self, dir: &Path, device: Device) -> Result<Cnn> {
        Ok(cnn::load(&dir.join("discriminator.json"), device)?.0)
    }
}

/// The explorer's view of `episodes`: the grid's planes with the finger, `[n, 3, GRID, GRID]`.
fn observe(episodes: &[&Episode], device: Device) -> Tensor {
    let mut obs = Vec::with_capacity(episodes.len() * 3 * GRID * GRID);
    for e in episodes {
        obs.extend(e.encode(true));
    }
    Tensor::from_slice(&obs).view([episodes.len() as i64, 3, GRID as i64, GRID as i64]).to_device(device)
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

    /// The policy's action distribution for this grid (the moves first, then any declarations).
    fn probabilities(&self, e: &Episode) -> Result<Vec<f32>> {
        cotrain::probabilities(&*self.policy, &observe(&[e], self.policy.vs.device()))
    }
}

impl Explorer<Episode> for PpoExplorer {
    fn name(&self) -> &'static str {
        "ppo"
    }

    /// A move, drawn from the four move actions alone.
    fn act(&mut self, e: &Episode) -> Action {
        let probs = self.probabilities(e).unwrap_or_else(|_| vec![0.25; 4]);
        Action::ALL[cotrain::sample(&mut self.rng, &probs[..4.min(probs.len())]).min(3)]
    }

    fn decide(
        &mut self,
        e: &Episode,
        _: &mut dyn crate::tactile::discriminator::Discriminator,
    ) -> Result<crate::tactile::trials::Decision> {
        let probs = self.probabilities(e)?;
        self.decide_given(e, probs)
    }

    fn policy_input(&self, e: &Episode) -> Option<cotrain::PolicyInput> {
        let obs = observe(&[e], self.policy.vs.device());
        Some(cotrain::PolicyInput { policy: self.policy.clone(), obs })
    }

    fn decide_given(&mut self, _: &Episode, probs: Vec<f32>) -> Result<crate::tactile::trials::Decision> {
        use crate::tactile::trials::Decision;
        let k = cotrain::sample(&mut self.rng, &probs);
        Ok(if k < 4 { Decision::Move(Action::ALL[k]) } else { Decision::Declare(k - 4) })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tactile::cotrain::{co_train, load_checkpoint};
    use crate::tactile::ppo::PolicyNet;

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
    fn co_training_reports_progress_checkpoints_and_resumes_where_it_stopped() {
        let shapes = vec![Shape::rectangle("bar", 0.14, 0.03), Shape::rectangle("square", 0.06, 0.06)];
        let dir = tempfile::tempdir().unwrap();
        // Stop after the first report: a checkpoint is written on the way out.
        let first = co_train(
            &Tandem { shapes: &shapes },
            &tiny(),
            dir.path(),
            None,
            Device::Cpu,
            &crate::jobs::Progress::until(|_, _| false),
        )
        .unwrap();
        assert_eq!(first.steps, 32);
        assert!(dir.path().join("checkpoint.json").exists() && dir.path().join("policy.safetensors").exists());
        let (_, _, saved) = load_checkpoint(&Tandem { shapes: &shapes }, dir.path(), Device::Cpu).unwrap();
        assert_eq!(saved.steps, 32);
        // Resumed, it goes on from step 32 to the budget, retraining the discriminator on the way.
        let seen = std::sync::Arc::new(std::sync::Mutex::new(Vec::<(f64, String)>::new()));
        let log = seen.clone();
        let progress = crate::jobs::Progress::to(move |f, line| log.lock().unwrap().push((f, line)));
        let done = co_train(&Tandem { shapes: &shapes }, &tiny(), dir.path(), None, Device::Cpu, &progress).unwrap();
        let seen = seen.lock().unwrap();
        let retrained = seen.iter().any(|(_, l)| l.contains("retraining"));
        let rollout = seen.iter().find(|(_, l)| l.contains(" steps")).expect("a rollout's line");
        assert!(rollout.1.starts_with("64 / "), "the resumed run's first rollout ends at step 64: {}", rollout.1);
        assert!(done.curve.len() >= first.curve.len() && done.curve[..first.curve.len()] == first.curve[..]);
        // Another experiment in the same folder is refused, and so is a damaged checkpoint.
        let other = CoTrainConfig { seed: 9, ..tiny() };
        let err = co_train(
            &Tandem { shapes: &shapes },
            &other,
            dir.path(),
            None,
            Device::Cpu,
            &crate::jobs::Progress::unwatched(),
        )
        .unwrap_err();
        assert!(err.to_string().contains("choose another --out"), "{err}");
        assert_eq!(done.steps, 128);
        assert!(done.episodes_started > first.episodes_started);
        assert!(retrained, "the discriminator is retrained every 64 steps");
        assert!(done.curve.iter().all(|p| p.length <= 48.0 && (0.0..=1.0).contains(&p.success)));
        assert_eq!(crate::session::fsutil::mode(&dir.path().join("checkpoint.json")).unwrap(), 0o600);
        // The checkpoint's policy explores in trials, reproducibly for a seed.
        let (policy, disc, _) = load_checkpoint(&Tandem { shapes: &shapes }, dir.path(), Device::Cpu).unwrap();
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
            co_train(
                &Tandem { shapes: &shapes },
                &tiny(),
                dir.path(),
                None,
                Device::Cpu,
                &crate::jobs::Progress::unwatched()
            )
            .is_err(),
            "never a silent fresh start"
        );
    }

    #[test]
    fn all_in_one_names_objects_and_ppo_icp_learns_from_icp_alone() {
        let shapes = vec![Shape::rectangle("bar", 0.14, 0.03), Shape::rectangle("square", 0.06, 0.06)];
        for variant in [Variant::AllInOne, Variant::PpoIcp] {
            let dir = tempfile::tempdir().unwrap();
            let cfg = tiny().with_variant(variant);
            let state = co_train(
                &Tandem { shapes: &shapes },
                &cfg,
                dir.path(),
                None,
                Device::Cpu,
                &crate::jobs::Progress::unwatched(),
            )
            .unwrap();
            assert_eq!(state.steps, 128);
            assert!(!dir.path().join("discriminator.json").exists(), "{variant:?} learns no discriminator");
            let (policy, disc, back) = load_checkpoint(&Tandem { shapes: &shapes }, dir.path(), Device::Cpu).unwrap();
            assert!(disc.is_none());
            assert_eq!(back.config.variant, variant);
            assert_eq!(policy.config.actions, if variant == Variant::AllInOne { 6 } else { 4 });
            // It learnt from its reward alone (ICP's for PPO-ICP): every update has a finite loss,
            // and the saved policy acts otherwise than the one it started from.
            assert!(!state.curve.is_empty() && state.curve.iter().all(|p| p.policy_loss.is_finite()), "{variant:?}");
            let start = crate::tactile::ppo::ActorCritic::new(policy.config, cfg.seed as i64, Device::Cpu);
            let obs = Tensor::zeros([1, 3, GRID as i64, GRID as i64], (tch::Kind::Float, Device::Cpu));
            let moved = tch::no_grad(|| (policy.forward(&obs).0 - start.forward(&obs).0).abs().max().double_value(&[]));
            assert!(moved > 1e-4, "{variant:?}: the policy's logits moved {moved:e} from its start");
        }
        // An untrained all-in-one agent declares often: its episodes end before the limit.
        let dir = tempfile::tempdir().unwrap();
        let state = co_train(
            &Tandem { shapes: &shapes },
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
