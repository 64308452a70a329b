//! TANDEM3D trials: episodes fixed by the run's seed and their index (the same objects, poses and
//! noise for every method), explored by a heuristic or a learnt policy, judged by PointNet++ (or
//! ICP) after every new contact, ended when it is sure (0.98), when the explorer names the object
//! (all-in-one) or at the action limit; run side by side by `trials::run` and stored as TANDEM's
//! are, in the same records, so `trials table` reads both tasks.

use super::episode::Episode3;
use super::explorers;
use super::objects::Object3;
use super::world::{Action3, Contact, Noise3, Reading3};
use crate::tactile::discriminator::Discriminator;
use crate::tactile::explorer::{Explorer, Identification, judge_pending};
use crate::tactile::trials::{Batched, DiscriminatorKind, EpisodeRecord, Method, episode_object, episode_seed};
use anyhow::Result;

/// TANDEM3D's methods, as the thesis's table lists them (random-walk first, as in TANDEM's):
/// PointNet++ judges the heuristics' clouds and the co-trained explorer's; the edge-follower's
/// contacts go to ICP for edge-ICP; the PPO methods come from a `train-tandem --task tandem3d`
/// checkpoint.
pub const METHODS: [Method; 8] = [
    Method { name: "random-walk", explorer: "random-walk", discriminator: DiscriminatorKind::PointNet },
    Method { name: "not-go-back", explorer: "not-go-back", discriminator: DiscriminatorKind::PointNet },
    Method { name: "info-gain", explorer: "info-gain", discriminator: DiscriminatorKind::PointNet },
    Method { name: "edge-follower", explorer: "edge-follower", discriminator: DiscriminatorKind::PointNet },
    Method { name: "edge-icp", explorer: "edge-follower", discriminator: DiscriminatorKind::Icp },
    Method { name: "ppo-icp", explorer: "ppo", discriminator: DiscriminatorKind::Icp },
    Method { name: "all-in-one", explorer: "ppo", discriminator: DiscriminatorKind::None },
    Method { name: "tandem", explorer: "ppo", discriminator: DiscriminatorKind::PointNet },
];

/// TANDEM3D's paper results: (actions, success) at 0.025 % / 0.5 mm and at 0.1 % / 2 mm noise.
/// The thesis's table gives actions too; METHODS.md, the summary this project works from, leaves
/// them out, and only those quoted in issue 36 are here (not-go-back, edge-follower, and TANDEM3D's
/// "about 45"): the others are NaN, a blank paper column, not a claim that the thesis has none.
pub const PAPER: [(&str, [(f64, f64); 2]); 7] = [
    ("not-go-back", [(361.0, 0.68), (294.0, 0.52)]),
    ("info-gain", [(f64::NAN, 0.29), (f64::NAN, 0.23)]),
    ("edge-follower", [(58.0, 0.89), (59.0, 0.83)]),
    ("edge-icp", [(f64::NAN, 0.26), (f64::NAN, 0.26)]),
    ("ppo-icp", [(f64::NAN, 0.13), (f64::NAN, 0.14)]),
    ("all-in-one", [(f64::NAN, 0.13), (f64::NAN, 0.12)]),
    ("tandem", [(45.0, 0.98), (45.0, 0.93)]),
];

/// The paper's (actions, success) for a TANDEM3D method at a noise level it reported.
pub fn paper(method: &str, noise: f64) -> Option<(f64, f64)> {
    let col = if (noise - 0.00025).abs() < 1e-9 {
        0
    } else if (noise - 0.001).abs() < 1e-9 {
        1
    } else {
        return None;
    };
    PAPER.iter().find(|(m, _)| *m == method).map(|(_, r)| r[col])
}

/// What judges a TANDEM3D trial: PointNet++, ICP, or nothing (all-in-one names the object).
pub type Judge3 = dyn Discriminator<[Contact]>;

/// Makes an episode's explorer from its seed.
pub type ExplorerFactory3 = Box<dyn Fn(u64) -> Result<Box<dyn Explorer<Episode3>>>>;

/// The factory of a heuristic explorer.
pub fn heuristic_factory(name: &'static str) -> ExplorerFactory3 {
    Box::new(move |seed| explorers::heuristic(name, seed))
}

impl Action3 {
    /// One letter per action in a stored episode: `X`/`x` for ±x … `W`/`w` for ±yaw.
    pub fn symbol(self) -> char {
        b"XxYyZzRrPpWw"[self.index()] as char
    }

    pub fn from_symbol(ch: char) -> Option<Action3> {
        b"XxYyZzRrPpWw".iter().position(|c| *c as char == ch).map(Action3::from_index)
    }
}

/// What every episode of a run shares.
pub struct Batch3 {
    pub objects: Vec<Object3>,
    pub explorer: ExplorerFactory3,
    pub noise: Noise3,
    /// The run's seed: episode `i` is fixed by it and `i`.
    pub seed: u64,
    /// Episodes run side by side (their clouds are judged in one batch).
    pub parallel: usize,
}

/// An episode in progress with its explorer.
pub type Trial3 = crate::tactile::explorer::Trial<Episode3>;

/// Episode `index` of the run with its explorer.
pub fn begin(batch: &Batch3, index: usize) -> Result<Trial3> {
    let seed = episode_seed(batch.seed, index);
    let object = episode_object(seed, batch.objects.len());
    let episode = Episode3::new(&batch.objects, object, seed, batch.noise)?;
    let explorer = (batch.explorer)(seed ^ 0x6578_706c_6f72_6572)?;
    Ok(Trial3::start(index, seed, episode, explorer))
}

impl Identification for Episode3 {
    type Action = Action3;
    type Seen = [Contact];

    fn symbol(action: Action3) -> char {
        action.symbol()
    }

    fn take(&mut self, action: Action3) -> Result<bool> {
        Ok(matches!(self.step(action), Reading3::Contact(_)))
    }

    fn finished(&self) -> bool {
        Episode3::finished(self)
    }

    fn object(&self) -> usize {
        self.object
    }

    fn objects(&self) -> usize {
        Episode3::objects(self)
    }

    fn declared(&mut self) {
        self.actions += 1;
    }

    /// The thesis's rule for its heuristics: back to the centre after a long time without a
    /// contact (the explorer is not asked meanwhile).
    fn forced(&self) -> Option<Action3> {
        self.return_move()
    }

    fn seen(&self) -> &[Contact] {
        self.contacts()
    }

    fn record(&self, judged: EpisodeRecord) -> EpisodeRecord {
        // A 3D episode has no grid: its contacts follow from the seed and the moves.
        EpisodeRecord { actions: self.actions, explored: self.explored(), contacts: self.contacts().len(), ..judged }
    }
}

impl Batched for Batch3 {
    type Trial = Trial3;
    type Judge = Judge3;

    fn parallel(&self) -> usize {
        self.parallel
    }

    fn begin(&self, index: usize) -> Result<Trial3> {
        begin(self, index)
    }

    fn judge(&self, trials: &mut [Trial3], judge: &mut Judge3) -> Result<()> {
        judge_pending(trials, judge)
    }

    fn done(trial: &Trial3) -> bool {
        trial.done()
    }

    fn record(trial: &Trial3) -> EpisodeRecord {
        trial.record()
    }

    fn advance(trial: &mut Trial3, judge: &mut Judge3) -> Result<()> {
        trial.advance(judge)
    }

    fn advance_all(&self, trials: &mut [Trial3], judge: &mut Judge3) -> Result<()> {
        crate::tactile::explorer::advance_all(trials, judge)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tactile::tandem3d::pointnet::{PointNet, PointNetConfig};
    use crate::tactile::trials::run;

    #[test]
    fn episodes_follow_the_run_seed_and_end_sure_or_at_the_limit() {
        let objects = Object3::paper_set();
        let batch =
            Batch3 { objects, explorer: heuristic_factory("not-go-back"), noise: Noise3::REAL, seed: 10, parallel: 2 };
        let mut net = PointNet::new(PointNetConfig::small(10), 1, tch::Device::Cpu);
        let mut first = Vec::new();
        run(&batch, &mut net, &[0, 1], |r| {
            first.push(r);
            Ok(true)
        })
        .unwrap();
        assert_eq!(first.len(), 2);
        for r in &first {
            assert!(r.confident || r.actions == super::super::MAX_ACTIONS, "{r:?}");
            assert_eq!(r.moves.chars().count(), r.actions);
            assert_eq!(r.probabilities.len(), 10);
        }
        // The same episodes one at a time: the same records (parallel episodes never share a stream).
        let alone = Batch3 { parallel: 1, ..batch };
        let mut again = Vec::new();
        run(&alone, &mut net, &[1, 0], |r| {
            again.push(r);
            Ok(true)
        })
        .unwrap();
        first.sort_by_key(|r| r.index);
        again.sort_by_key(|r| r.index);
        for (a, b) in first.iter().zip(&again) {
            // The same episode; a batch of two and a batch of one differ only in rounding.
            assert_eq!(
                (a.seed, a.object, &a.moves, a.actions, a.contacts),
                (b.seed, b.object, &b.moves, b.actions, b.contacts)
            );
            assert!(a.probabilities.iter().zip(&b.probabilities).all(|(p, q)| (p - q).abs() < 1e-4));
        }
    }
}
