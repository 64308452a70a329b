//! GEOTACT's learnt policy: separate actor and critic MLPs (the thesis's 5 layers of 256 with
//! arctan activations) over the observation history, trained by PPO (`tactile::ppo`) with the
//! thesis's reward, in stages: on the tabletop, in the granular bed, or one after the other (the
//! curriculum). A checkpoint folder holds the policy, its stages and its learning curve; training
//! resumes from it.

use super::bed::{self, BedConfig};
use super::episode::{ACTIONS, Action, Episode, Noise, OBS_LEN, Spec};
use crate::jobs::Progress;
use crate::tactile::cotrain::{CurvePoint, in_range, sample};
use crate::tactile::ppo::{self, PolicyNet, PpoConfig, Rollout};
use crate::tactile::tandem3d::Object3;
use anyhow::{Context, Result, bail};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;
use tch::nn::{self, Module};
use tch::{Device, Tensor};

pub const FORMAT: &str = "orthotact-geotact-policy-1";

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct NetConfig {
    pub layers: i64,
    pub hidden: i64,
}

impl NetConfig {
    /// The thesis's: 5 layers of 256.
    pub fn paper() -> NetConfig {
        NetConfig { layers: 5, hidden: 256 }
    }

    pub fn check(&self) -> Result<()> {
        in_range("layers", self.layers, 1..=16)?;
        in_range("hidden", self.hidden, 1..=4096)
    }
}

/// Actor and critic, each its own MLP with arctan activations.
pub struct GeoNet {
    vs: nn::VarStore,
    actor: nn::Sequential,
    critic: nn::Sequential,
}

fn mlp(p: nn::Path, config: NetConfig, out: i64, last_std: f64) -> nn::Sequential {
    let mut s = nn::seq();
    let mut width = OBS_LEN as i64;
    for l in 0..config.layers {
        s = s.add(nn::linear(&p / format!("l{l}"), width, config.hidden, Default::default())).add_fn(|x| x.atan());
        width = config.hidden;
    }
    // A small last layer keeps the first policy near uniform, as PPO implementations do.
    let last = nn::LinearConfig { ws_init: nn::Init::Randn { mean: 0.0, stdev: last_std }, ..Default::default() };
    s.add(nn::linear(&p / "out", width, out, last))
}

impl GeoNet {
    pub fn new(config: NetConfig, seed: i64, device: Device) -> GeoNet {
        // libtorch's one generator, held for the draws of this network's weights: another
        // thread's seeded work (a test, a job) must not interleave with them.
        let _seeded = crate::intent::seeded_torch(seed);
        let vs = nn::VarStore::new(device);
        let actor = mlp(&vs.root() / "actor", config, ACTIONS as i64, 0.01);
        let critic = mlp(&vs.root() / "critic", config, 1, 1.0);
        GeoNet { vs, actor, critic }
    }
}

impl PolicyNet for GeoNet {
    fn forward(&self, obs: &Tensor) -> (Tensor, Tensor) {
        (self.actor.forward(obs), self.critic.forward(obs).squeeze_dim(-1))
    }

    fn var_store(&self) -> &nn::VarStore {
        &self.vs
    }

    fn var_store_mut(&mut self) -> &mut nn::VarStore {
        &mut self.vs
    }
}

/// One training stage: its bed (`tabletop`, `cpu`, `paper`) and how many policy steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stage {
    pub bed: String,
    pub steps: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    pub net: NetConfig,
    pub ppo: PpoConfig,
    /// Episodes run side by side.
    pub envs: usize,
    /// Policy steps per environment per rollout.
    pub rollout: usize,
    pub stages: Vec<Stage>,
    pub seed: u64,
}

impl TrainConfig {
    /// The curriculum: the tabletop, then the granular bed `bed`.
    pub fn curriculum(bed: &str, tabletop_steps: u64, granular_steps: u64) -> TrainConfig {
        TrainConfig {
            net: NetConfig::paper(),
            ppo: PpoConfig { entropy: 0.01, lr: 3e-4, ..PpoConfig::default() },
            envs: 8,
            rollout: 32,
            stages: vec![
                Stage { bed: "tabletop".into(), steps: tabletop_steps },
                Stage { bed: bed.into(), steps: granular_steps },
            ],
            seed: 1,
        }
    }

    /// The variant a method of the table names: `geotact` (both stages), `tabletop-only`,
    /// `granular-only`.
    pub fn variant(&self) -> &'static str {
        match self.stages.iter().map(|s| s.bed == "tabletop").collect::<Vec<_>>().as_slice() {
            [true] => "tabletop-only",
            [false] => "granular-only",
            [true, false] => "geotact",
            _ => "custom",
        }
    }

    pub fn check(&self) -> Result<()> {
        self.net.check()?;
        in_range("envs", self.envs, 1..=256)?;
        in_range("rollout", self.rollout, 1..=4096)?;
        let p = &self.ppo;
        for (what, v, hi) in
            [("lr", p.lr, 1.0), ("entropy", p.entropy, 10.0), ("gamma", p.gamma, 1.0), ("lambda", p.lambda, 1.0)]
        {
            if !v.is_finite() || !(0.0..=hi).contains(&v) {
                bail!("ppo.{what} = {v} is outside 0–{hi}");
            }
        }
        if self.stages.is_empty() {
            bail!("a training needs at least one stage");
        }
        for s in &self.stages {
            BedConfig::by_name(&s.bed)?;
        }
        Ok(())
    }
}

/// A checkpoint: what was trained, how far, and the curve.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Checkpoint {
    pub format: String,
    pub config: TrainConfig,
    pub objects: Vec<String>,
    /// Policy steps done, all stages together.
    pub steps: u64,
    pub episodes: u64,
    pub curve: Vec<CurvePoint>,
    /// The stage each curve point was in.
    #[serde(default)]
    pub curve_stage: Vec<String>,
    pub seconds: f64,
    pub policy_weights: String,
    /// The checkpoint this training started from (`--init`): fine-tuning.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init: Option<Init>,
}

/// Where a fine-tuned policy's first weights came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Init {
    pub dir: String,
    pub variant: String,
    pub steps: u64,
}

impl Checkpoint {
    /// A training's header before its first step.
    pub fn fresh(config: TrainConfig, objects: Vec<String>, init: Option<Init>) -> Checkpoint {
        Checkpoint {
            format: FORMAT.into(),
            config,
            objects,
            steps: 0,
            episodes: 0,
            curve: Vec::new(),
            curve_stage: Vec::new(),
            seconds: 0.0,
            policy_weights: String::new(),
            init,
        }
    }

    /// The method of the table this policy is: its own stages after those of its `--init`
    /// (a tabletop-only policy fine-tuned in the bed is GEOTACT's curriculum).
    pub fn variant(&self) -> &'static str {
        match (self.init.as_ref().map(|i| i.variant.as_str()), self.config.variant()) {
            (None, own) => own,
            (Some("tabletop-only"), "granular-only") => "geotact",
            _ => "custom",
        }
    }

    /// Policy steps on the tabletop and in the bed, `--init`'s included.
    pub fn steps_by_stage(&self) -> (u64, u64) {
        let mut done = (0, 0);
        let mut left = self.steps;
        for s in &self.config.stages {
            let n = left.min(s.steps);
            left -= n;
            if s.bed == "tabletop" { done.0 += n } else { done.1 += n }
        }
        if let Some(i) = &self.init {
            if i.variant == "tabletop-only" { done.0 += i.steps } else { done.1 += i.steps }
        }
        done
    }
}

/// The stage `steps` falls in, and the steps that end it.
fn stage_at(config: &TrainConfig, steps: u64) -> Option<(usize, u64)> {
    let mut end = 0;
    for (k, s) in config.stages.iter().enumerate() {
        end += s.steps;
        if steps < end {
            return Some((k, end));
        }
    }
    None
}

/// The policy's observation tensor of episodes, one row each.
pub fn observations(episodes: &[&Episode]) -> Tensor {
    let flat: Vec<f32> = episodes.iter().flat_map(|e| e.observation()).collect();
    Tensor::from_slice(&flat).view([episodes.len() as i64, OBS_LEN as i64])
}

/// Where a training episode of a seed starts ([`super::episode::spec`] for every real training).
pub type Specs<'s> = &'s dyn Fn(u64, &[Object3]) -> Spec;

/// Training environments: episodes of a stage's bed, each fixed by a stream of training seeds.
struct Envs<'a> {
    objects: &'a [Object3],
    specs: Specs<'a>,
    bed: BedConfig,
    grains: Vec<[f32; 3]>,
    threshold: f32,
    episodes: Vec<Episode>,
    next_seed: u64,
}

impl<'a> Envs<'a> {
    fn start(&mut self, k: usize) {
        let seed = self.next_seed;
        self.next_seed += 1;
        let spec: Spec = (self.specs)(seed, self.objects);
        let mut e = Episode::new(&self.bed, &self.grains, self.objects, spec, seed, self.threshold, Noise::TRAINING);
        // The search runs before the policy takes over.
        while e.searching() && !e.finished() {
            e.step(Action::FORWARD);
        }
        if k < self.episodes.len() {
            self.episodes[k] = e;
        } else {
            self.episodes.push(e);
        }
    }
}

/// Trains (or resumes) the policy in `dir`; `init` starts a new training from another
/// checkpoint's weights (fine-tuning); episodes start as `specs` says ([`super::episode::spec`]
/// for every real training). Reports progress and writes the checkpoint and `curve.csv` after
/// every rollout.
pub fn train(
    objects: &[Object3],
    config: &TrainConfig,
    dir: &Path,
    init: Option<&Path>,
    cache: Option<&Path>,
    progress: &Progress,
    specs: Specs,
) -> Result<Checkpoint> {
    config.check()?;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let names: Vec<String> = objects.iter().map(|o| o.name.clone()).collect();
    let device = Device::Cpu;
    let (net, mut state) = open_training(objects, config, dir, init, progress, names, device)?;
    let total: u64 = config.stages.iter().map(|s| s.steps).sum();
    let mut opt = ppo::optimizer(&net, config.ppo.lr)?;
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed ^ state.steps);
    let started = std::time::Instant::now();
    let seconds_before = state.seconds;
    let mut envs: Option<(usize, Envs)> = None;
    while let Some((stage, stage_end)) = stage_at(config, state.steps) {
        if progress.cancelled() {
            break;
        }
        if envs.as_ref().is_none_or(|(s, _)| *s != stage) {
            let bed = BedConfig::by_name(&config.stages[stage].bed)?;
            progress.note(format!("stage {}: {} bed", stage + 1, bed.name));
            let grains = bed::settled(&bed, config.seed, cache)?;
            let threshold = super::calibrate::cached_threshold(&bed, config.seed, &grains, cache)?;
            let mut e = Envs {
                objects,
                specs,
                bed,
                grains,
                threshold,
                episodes: Vec::new(),
                // Each stage and resumption its own episodes.
                next_seed: (config.seed << 40) ^ ((stage as u64) << 32) ^ state.steps,
            };
            for k in 0..config.envs {
                e.start(k);
            }
            envs = Some((stage, e));
        }
        let (_, env) = envs.as_mut().expect("made above");
        let (rollout, Ended { ended, lifted, lengths }) = collect(&net, env, config, &mut rng);
        let terms = ppo::update(&net, &mut opt, &rollout, &config.ppo, config.ppo.lr, &mut rng)?;
        state.steps = (state.steps + (config.rollout * config.envs) as u64).min(stage_end);
        state.episodes += ended;
        state.seconds = seconds_before + started.elapsed().as_secs_f64();
        state.curve.push(CurvePoint {
            steps: state.steps,
            episodes: state.episodes,
            success: if ended > 0 { lifted as f64 / ended as f64 } else { f64::NAN },
            length: if ended > 0 { lengths / ended as f64 } else { f64::NAN },
            discriminator_accuracy: None,
            policy_loss: terms.policy,
            entropy: terms.entropy,
        });
        state.curve_stage.push(config.stages[stage].bed.clone());
        save(&net, dir, &mut state)?;
        let recent: Vec<&CurvePoint> = state.curve.iter().rev().take(10).filter(|p| p.success.is_finite()).collect();
        let success = recent.iter().map(|p| p.success).sum::<f64>() / recent.len().max(1) as f64;
        progress.report(
            state.steps as f64 / total.max(1) as f64,
            format!(
                "{}/{total} steps ({} bed) · {} episodes · lift rate {success:.2} (last 10 rollouts) · entropy {:.2}",
                state.steps, config.stages[stage].bed, state.episodes, terms.entropy
            ),
        );
    }
    Ok(state)
}

/// The network and state of a training: the checkpoint's in `dir` when there is one (its
/// configuration must be this one), else new ones, from `init`'s weights when given.
fn open_training(
    objects: &[Object3],
    config: &TrainConfig,
    dir: &Path,
    init: Option<&Path>,
    progress: &Progress,
    names: Vec<String>,
    device: Device,
) -> Result<(GeoNet, Checkpoint)> {
    let mut net = GeoNet::new(config.net, config.seed as i64, device);
    let json = dir.join("checkpoint.json");
    let state = if json.exists() {
        let (loaded, state) = load(dir, objects)?;
        if state.config != *config {
            bail!("{}: trained with another configuration; give another --out or the same settings", dir.display());
        }
        net = loaded;
        progress.note(format!("resuming at {} steps", state.steps));
        state
    } else {
        let mut from_init = None;
        if let Some(init) = init {
            let (loaded, from) = load(init, objects)?;
            if from.config.net != config.net {
                bail!("--init {}: a {:?} network, not {:?}", init.display(), from.config.net, config.net);
            }
            net = loaded;
            from_init =
                Some(Init { dir: init.display().to_string(), variant: from.variant().into(), steps: from.steps });
        }
        Checkpoint::fresh(config.clone(), names, from_init)
    };
    Ok((net, state))
}

/// Episodes ended in a rollout: how many, how many lifted the object, their summed lengths.
struct Ended {
    ended: u64,
    lifted: u64,
    lengths: f64,
}

/// One rollout of every environment, with its advantages and returns.
fn collect(net: &GeoNet, env: &mut Envs, config: &TrainConfig, rng: &mut ChaCha8Rng) -> (Rollout, Ended) {
    let (mut obs, mut acts, mut logps, mut rewards, mut values, mut dones) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut ended, mut lifted, mut lengths) = (0u64, 0u64, 0.0f64);
    for _ in 0..config.rollout {
        let o = observations(&env.episodes.iter().collect::<Vec<_>>());
        let (a, lp, v) = net.act(&o, Some(rng));
        let mut r = Vec::with_capacity(config.envs);
        let mut d = Vec::with_capacity(config.envs);
        for (k, action) in a.iter().enumerate() {
            let reward = env.episodes[k].step(Action::from_index(*action as usize));
            let done = env.episodes[k].finished();
            if done {
                ended += 1;
                lifted += (env.episodes[k].lifted == Some(true)) as u64;
                lengths += env.episodes[k].steps as f64;
                env.start(k);
            }
            // Rewards of order one for the value function.
            r.push(reward / 100.0);
            d.push(done);
        }
        obs.push(o);
        acts.extend(a);
        logps.extend(lp);
        values.push(v);
        rewards.push(r);
        dones.push(d);
    }
    let last = observations(&env.episodes.iter().collect::<Vec<_>>());
    let (_, _, last_v) = net.act(&last, None);
    let (adv, ret) = ppo::gae(&rewards, &values, &dones, &last_v, config.ppo.gamma, config.ppo.lambda);
    let rollout = Rollout {
        obs: Tensor::cat(&obs, 0),
        actions: acts,
        logp: logps,
        advantages: adv.concat(),
        returns: ret.concat(),
    };
    (rollout, Ended { ended, lifted, lengths })
}

fn save(net: &GeoNet, dir: &Path, state: &mut Checkpoint) -> Result<()> {
    // Weights first, the JSON that vouches for them last.
    state.policy_weights = crate::intent::store::save_weights(net.var_store(), dir, "policy")?;
    crate::tactile::cotrain::write_curve(dir, &state.curve)?;
    crate::intent::store::save_header(state, dir, "checkpoint")?;
    Ok(())
}

/// A checkpoint folder's policy and state, checked against `objects`.
pub fn load(dir: &Path, objects: &[Object3]) -> Result<(GeoNet, Checkpoint)> {
    let json = dir.join("checkpoint.json");
    let state: Checkpoint = crate::intent::store::load_header(&json, FORMAT, |c: &Checkpoint| &c.format)?;
    state.config.check().with_context(|| format!("{}: config", json.display()))?;
    let names: Vec<String> = objects.iter().map(|o| o.name.clone()).collect();
    if state.objects != names {
        bail!("{}: trained on objects {:?}, not these {names:?}", dir.display(), state.objects);
    }
    let mut net = GeoNet::new(state.config.net, 0, Device::Cpu);
    let weights = crate::intent::store::weights_path(&json, &state.policy_weights);
    crate::intent::store::load_weights(net.var_store_mut(), &weights)?;
    Ok((net, state))
}

/// A learnt policy driving an episode after the search: it samples its distribution from its
/// own seeded stream, so an episode replays exactly.
pub struct PolicyDriver {
    net: std::rc::Rc<GeoNet>,
    rng: ChaCha8Rng,
}

impl PolicyDriver {
    pub fn new(net: std::rc::Rc<GeoNet>, seed: u64) -> PolicyDriver {
        PolicyDriver { net, rng: ChaCha8Rng::seed_from_u64(seed) }
    }
}

impl super::heuristics::Heuristic for PolicyDriver {
    fn decide(&mut self, e: &Episode) -> Action {
        if e.searching() {
            return Action::FORWARD;
        }
        let p = crate::tactile::cotrain::probabilities(&*self.net, &observations(&[e])).unwrap_or_default();
        if p.is_empty() {
            return Action::Grasp;
        }
        Action::from_index(sample(&mut self.rng, &p))
    }
}

/// A uniformly random policy after the search (the floor a trained one must beat).
pub struct RandomDriver(pub ChaCha8Rng);

impl super::heuristics::Heuristic for RandomDriver {
    fn decide(&mut self, e: &Episode) -> Action {
        if e.searching() {
            return Action::FORWARD;
        }
        Action::from_index(self.0.random_range(0..ACTIONS))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tactile::geotact::Gripper;
    use crate::tactile::geotact::episode::{Noise, spec};
    use crate::tactile::geotact::heuristics::Heuristic;

    fn config(steps: u64) -> TrainConfig {
        TrainConfig {
            net: NetConfig { layers: 2, hidden: 64 },
            envs: 8,
            rollout: 32,
            stages: vec![Stage { bed: "tabletop".into(), steps }],
            // A small network learns fast at a larger rate.
            ppo: PpoConfig { lr: 3e-3, ..TrainConfig::curriculum("cpu", 0, 0).ppo },
            ..TrainConfig::curriculum("cpu", 0, 0)
        }
    }

    /// The table's episodes with the object already between the open fingers (no search): the
    /// lift is one grasp away, so seconds of training find it; a random policy moves it away
    /// before it grasps as often as not.
    fn centred(seed: u64, objects: &[Object3]) -> Spec {
        let object = (seed % objects.len() as u64) as usize;
        Spec { object, x: 0.0, y: 0.0, yaw: 0.0, start: Gripper::open(0.0, 0.0, 0.0), search: false }
    }

    /// Four objects the open gripper lifts when centred on them (`world`'s grasp test).
    fn graspable() -> Vec<Object3> {
        let names = ["Cube", "Ball", "TomatoSoupCan", "PottedMeatCan"];
        crate::tactile::geotact::objects::set().into_iter().filter(|o| names.contains(&o.name.as_str())).collect()
    }

    /// The lift rate of `driver`s over centred tabletop episodes of seeds 1000….
    fn lift_rate(objects: &[Object3], driver: &mut dyn FnMut(u64) -> Box<dyn Heuristic>) -> f64 {
        let n = 40;
        let mut lifted = 0;
        for seed in 1000..1000 + n {
            let bed = BedConfig::tabletop();
            let threshold = crate::tactile::geotact::calibrate::MIN_THRESHOLD_N;
            let mut e = Episode::new(&bed, &[], objects, centred(seed, objects), seed, threshold, Noise::NONE);
            let mut d = driver(seed);
            while !e.finished() {
                e.step(d.decide(&e));
            }
            lifted += (e.lifted == Some(true)) as usize;
        }
        lifted as f64 / n as f64
    }

    #[test]
    fn a_policy_trained_for_seconds_on_the_tabletop_beats_a_random_one_and_resumes() {
        let objects = graspable();
        let dir = tempfile::tempdir().unwrap();
        let short = config(1024);
        let quiet = Progress::unwatched();
        let state = train(&objects, &short, dir.path(), None, None, &quiet, &centred).unwrap();
        assert_eq!((state.steps, state.curve.len()), (1024, 4));
        assert!(dir.path().join("curve.csv").exists() && dir.path().join("policy.safetensors").exists());
        // The same command again resumes the checkpoint (here: nothing is left to do); another
        // configuration is refused rather than mixed in.
        let again = train(&objects, &short, dir.path(), None, None, &quiet, &centred).unwrap();
        assert_eq!((again.steps, again.curve.len()), (1024, 4));
        let other = TrainConfig { envs: 4, ..config(1024) };
        assert!(train(&objects, &other, dir.path(), None, None, &quiet, &centred).is_err());
        // Fine-tuning: a new folder started from the checkpoint's weights.
        let dir2 = tempfile::tempdir().unwrap();
        let state = train(&objects, &config(4096), dir2.path(), Some(dir.path()), None, &quiet, &centred).unwrap();
        assert_eq!(state.steps, 4096);
        assert_eq!(state.init.as_ref().map(|i| (i.variant.as_str(), i.steps)), Some(("tabletop-only", 1024)));
        assert_eq!(state.steps_by_stage(), (4096 + 1024, 0));
        let (net, _) = load(dir2.path(), &objects).unwrap();
        let net = std::rc::Rc::new(net);
        let trained = lift_rate(&objects, &mut |seed| Box::new(PolicyDriver::new(net.clone(), seed)));
        let random = lift_rate(&objects, &mut |seed| Box::new(RandomDriver(ChaCha8Rng::seed_from_u64(seed))));
        assert!(trained > random + 0.2, "trained {trained} against random {random}");
    }

    #[test]
    fn a_checkpoint_names_its_variant_and_refuses_other_objects() {
        assert_eq!(TrainConfig::curriculum("cpu", 1, 1).variant(), "geotact");
        assert_eq!(config(1).variant(), "tabletop-only");
        let granular = TrainConfig { stages: vec![Stage { bed: "paper".into(), steps: 1 }], ..config(1) };
        assert_eq!(granular.variant(), "granular-only");
        let bad = TrainConfig { stages: vec![Stage { bed: "sand".into(), steps: 1 }], ..config(1) };
        assert!(bad.check().is_err());
        let nan = TrainConfig { ppo: PpoConfig { lr: f64::NAN, ..PpoConfig::default() }, ..config(1) };
        assert!(nan.check().unwrap_err().to_string().contains("lr"));
        let objects = crate::tactile::geotact::objects::set();
        let dir = tempfile::tempdir().unwrap();
        train(&objects, &config(256), dir.path(), None, None, &Progress::unwatched(), &spec).unwrap();
        let fewer = &objects[..6];
        assert!(load(dir.path(), fewer).err().unwrap().to_string().contains("trained on objects"));
    }
}
