//! TANDEM's trials: its methods (an explorer with a discriminator), the paper's results beside
//! them, and an episode in progress with its explorer as the batch runner (`trials::run`) steps
//! it, its grid judged in one batch with the others' by a [`Discriminator`].

use super::explorers;
use super::world::{Episode, Shape};
use crate::tactile::discriminator::Discriminator;
use crate::tactile::explorer::{Explorer, Identification, judge_pending};
use crate::tactile::trials::{Batched, DiscriminatorKind, EpisodeRecord, Method, episode_object, episode_seed};
use anyhow::{Result, bail};

pub const METHODS: [Method; 9] = [
    Method { name: "random-walk", explorer: "random-walk", discriminator: DiscriminatorKind::Cnn },
    Method { name: "not-go-back", explorer: "not-go-back", discriminator: DiscriminatorKind::Cnn },
    Method { name: "info-gain", explorer: "info-gain", discriminator: DiscriminatorKind::Cnn },
    Method { name: "edge-follower", explorer: "edge-follower", discriminator: DiscriminatorKind::Cnn },
    Method { name: "edge-follower-seek", explorer: "edge-follower-seek", discriminator: DiscriminatorKind::Cnn },
    Method { name: "edge-icp", explorer: "edge-follower", discriminator: DiscriminatorKind::Icp },
    // The co-trained pair: explorer and CNN from one co-training checkpoint.
    Method { name: "tandem", explorer: "ppo", discriminator: DiscriminatorKind::Cnn },
    // A PPO explorer rewarded by ICP's confidence, and the 14-action agent that also names the object.
    Method { name: "ppo-icp", explorer: "ppo", discriminator: DiscriminatorKind::Icp },
    Method { name: "all-in-one", explorer: "ppo", discriminator: DiscriminatorKind::None },
];

/// What a TANDEM method does, in a sentence, for the console's settings.
pub fn about(name: &str) -> &'static str {
    match name {
        "random-walk" => "random-walk: uniformly random moves; a CNN judges the grid after each contact.",
        "not-go-back" => "not-go-back: random moves that avoid cells already visited; judged by a CNN.",
        "info-gain" => "info-gain: moves towards the cells whose contact would tell the CNN most.",
        "edge-follower" => {
            "edge-follower: the paper's contour follower (hugs the edge it touched); judged by a CNN \
             trained on noise-free grids."
        }
        "edge-follower-seek" => "edge-follower-seek: ours; the follower that seeks the edge again when noise loses it.",
        "edge-icp" => "edge-icp: the contour follower, with ICP matching the contact points to each object.",
        "tandem" => "tandem: the co-trained PPO explorer and CNN discriminator of one checkpoint.",
        "ppo-icp" => "ppo-icp: a PPO explorer rewarded by ICP's confidence; ICP judges.",
        "all-in-one" => "all-in-one: one PPO agent with 14 actions that also names the object itself.",
        _ => "",
    }
}

/// A method of TANDEM's table by its name.
pub fn method(name: &str) -> Result<Method> {
    match METHODS.iter().find(|m| m.name == name) {
        Some(m) => Ok(*m),
        None => {
            let known: Vec<&str> = METHODS.iter().map(|m| m.name).collect();
            bail!("unknown method `{name}` (one of {})", known.join(", "))
        }
    }
}

/// The paper's results (1000 trials): actions and success at 0.1 % and 0.5 % noise.
pub const PAPER: [(&str, [(f64, f64); 2]); 8] = [
    ("random-walk", [(1427.0, 0.31), (1350.0, 0.27)]),
    ("not-go-back", [(684.0, 0.49), (621.0, 0.43)]),
    ("info-gain", [(435.0, 0.45), (365.0, 0.42)]),
    ("edge-follower", [(60.0, 0.91), (95.0, 0.75)]),
    ("edge-icp", [(136.0, 0.94), (401.0, 0.81)]),
    ("ppo-icp", [(921.0, 0.35), (860.0, 0.31)]),
    ("all-in-one", [(29.0, 0.23), (66.0, 0.22)]),
    ("tandem", [(55.0, 0.96), (65.0, 0.95)]),
];

/// The paper's real-robot TANDEM trials: 67 actions on average, 27 of 30 right.
pub const PAPER_REAL: [(&str, (f64, f64)); 1] = [("tandem", (67.0, 0.9))];

/// The paper's (actions, success) for a TANDEM method at a noise level it reported.
pub fn paper(method: &str, noise: f64) -> Option<(f64, f64)> {
    let col = if (noise - 0.001).abs() < 1e-9 {
        0
    } else if (noise - 0.005).abs() < 1e-9 {
        1
    } else {
        return None;
    };
    PAPER.iter().find(|(m, _)| *m == method).map(|(_, r)| r[col])
}

/// An episode in progress with its explorer.
pub type Trial = crate::tactile::explorer::Trial<Episode>;

/// Makes an episode's explorer from its seed.
pub type ExplorerFactory = Box<dyn Fn(u64) -> Result<Box<dyn Explorer<Episode>>>>;

/// The heuristic explorers' factory.
pub fn heuristic_factory(name: &'static str) -> ExplorerFactory {
    Box::new(move |seed| explorers::heuristic(name, seed))
}

/// What every episode of a batch shares. It owns its objects and explorer factory, so a
/// monitor or a job can keep it as long as the run goes on.
pub struct Batch {
    pub shapes: Vec<Shape>,
    pub explorer: ExplorerFactory,
    pub noise: f64,
    /// The run's seed: episode `i` is fixed by it and `i`.
    pub seed: u64,
    /// Episodes run side by side.
    pub parallel: usize,
}

/// Episode `index` of the batch with its explorer.
pub fn begin(batch: &Batch, index: usize) -> Result<Trial> {
    let seed = episode_seed(batch.seed, index);
    let episode = Episode::new(&batch.shapes, episode_object(seed, batch.shapes.len()), seed, batch.noise)?;
    let explorer = (batch.explorer)(seed ^ 0x6578_706c_6f72_6572)?;
    Ok(Trial::start(index, seed, episode, explorer))
}

impl Identification for Episode {
    type Action = super::world::Action;
    type Seen = super::world::Grid;

    fn symbol(action: Self::Action) -> char {
        action.symbol()
    }

    fn take(&mut self, action: Self::Action) -> Result<bool> {
        Ok(self.step(action)?.revealed)
    }

    fn finished(&self) -> bool {
        Episode::finished(self)
    }

    fn object(&self) -> usize {
        self.object
    }

    fn objects(&self) -> usize {
        Episode::objects(self)
    }

    fn declared(&mut self) {
        self.actions += 1;
    }

    fn seen(&self) -> &Self::Seen {
        self.grid()
    }

    fn record(&self, judged: EpisodeRecord) -> EpisodeRecord {
        EpisodeRecord {
            actions: self.actions,
            explored: self.explored(),
            contacts: self.grid().contacts().len(),
            grid: self.grid().to_text(),
            ..judged
        }
    }
}

impl Batched for Batch {
    type Trial = Trial;
    type Judge = dyn Discriminator;

    fn parallel(&self) -> usize {
        self.parallel
    }

    fn begin(&self, index: usize) -> Result<Trial> {
        begin(self, index)
    }

    fn judge(&self, trials: &mut [Trial], judge: &mut (dyn Discriminator + 'static)) -> Result<()> {
        judge_pending(trials, judge)
    }

    fn done(trial: &Trial) -> bool {
        trial.done()
    }

    fn record(trial: &Trial) -> EpisodeRecord {
        trial.record()
    }

    fn advance(trial: &mut Trial, judge: &mut (dyn Discriminator + 'static)) -> Result<()> {
        trial.advance(judge)
    }

    fn advance_all(&self, trials: &mut [Trial], judge: &mut (dyn Discriminator + 'static)) -> Result<()> {
        crate::tactile::explorer::advance_all(trials, judge)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tactile::tandem::icp::{Icp, IcpConfig};
    use crate::tactile::task::Task;
    use crate::tactile::trials::{Row, run};

    fn shapes() -> Vec<Shape> {
        vec![
            Shape::rectangle("bar", 0.14, 0.03),
            Shape::rectangle("square", 0.06, 0.06),
            Shape::rectangle("slab", 0.10, 0.06),
        ]
    }

    #[test]
    fn edge_icp_identifies_rectangles_and_results_do_not_depend_on_batching() {
        let shapes = shapes();
        let method = method("edge-icp").unwrap();
        let indices: Vec<usize> = (0..12).collect();
        let collect = |parallel: usize| {
            let mut icp = Icp::new(&shapes, IcpConfig::default());
            let mut out = Vec::new();
            let batch = Batch {
                shapes: shapes.clone(),
                explorer: heuristic_factory(method.explorer),
                noise: 0.0,
                seed: 10,
                parallel,
            };
            run(&batch, &mut icp, &indices, |r| {
                out.push(r);
                Ok(true)
            })
            .unwrap();
            out.sort_by_key(|r| r.index);
            out
        };
        let one = collect(1);
        assert_eq!(one, collect(5), "batching changes nothing");
        assert_eq!(one.len(), 12);
        let row = Row::new(Task::Tandem, "edge-icp", "icp", 0.0, &one);
        assert!(row.success >= 0.9, "{row:?}");
        assert!(row.actions.0 < 400.0, "{row:?}");
        for r in &one {
            // Every action is stored; the approach is neither (the episode makes it).
            assert_eq!(r.moves.len(), r.actions);
            assert_eq!(r.grid.len(), 3600);
            assert!(r.confident || r.actions == crate::tactile::tandem::world::MAX_ACTIONS);
        }
        // Episodes are fixed by (seed, index): another run seed gives other episodes.
        let objects: Vec<usize> = (0..12).map(|i| episode_object(episode_seed(10, i), 3)).collect();
        assert_eq!(objects, one.iter().map(|r| r.object).collect::<Vec<_>>());
        let other: Vec<usize> = (0..12).map(|i| episode_object(episode_seed(11, i), 3)).collect();
        assert_ne!(objects, other);
    }

    #[test]
    fn a_stored_episode_replays_to_the_same_grid() {
        let shapes = shapes();
        let mut icp = Icp::new(&shapes, IcpConfig::default());
        let mut records = Vec::new();
        let batch = Batch {
            shapes: shapes.clone(),
            explorer: heuristic_factory("not-go-back"),
            noise: 0.005,
            seed: 3,
            parallel: 1,
        };
        run(&batch, &mut icp, &[4], |r| {
            records.push(r);
            Ok(true)
        })
        .unwrap();
        let r = &records[0];
        let mut e = Episode::new(&shapes, r.object, r.seed, 0.005).unwrap();
        for ch in r.moves.chars() {
            e.step(crate::tactile::tandem::world::Action::from_symbol(ch).unwrap()).unwrap();
        }
        assert_eq!(e.grid().to_text(), r.grid);
    }
}
