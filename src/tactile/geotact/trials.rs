//! GEOTACT trials: the methods of the thesis's table over episodes fixed by the run's seed and
//! their index (object, buried pose, gripper start, and the run's settled bed), stored in the
//! same records as TANDEM's so `trials table` reads every task. Success is the object lifted;
//! nothing judges, so the runner's judge is `()`.

use super::bed::BedConfig;
use super::episode::{self, Action, Episode, Noise};
use super::heuristics::{AlignToGrasp, Heuristic};
use super::policy::{GeoNet, PolicyDriver};
use crate::tactile::discriminator::NO_ANSWER;
use crate::tactile::tandem3d::Object3;
use crate::tactile::trials::{Batched, EpisodeRecord, Method, episode_seed};
use anyhow::{Result, bail};

/// The five methods: two heuristics, the curriculum policy and its two single-stage baselines.
pub const METHODS: [&str; 5] = ["a2g", "a2g-push", "geotact", "tabletop-only", "granular-only"];

/// The paper's mean success over its 7 objects: in the granular bed, and on the tabletop (where
/// GEOTACT-tabletop is the tabletop-trained policy).
pub const PAPER_GRANULAR: [(&str, f64); 5] =
    [("a2g", 0.39), ("a2g-push", 0.44), ("tabletop-only", 0.27), ("granular-only", 0.60), ("geotact", 0.67)];
pub const PAPER_TABLETOP: [(&str, f64); 2] = [("a2g", 0.65), ("tabletop-only", 0.91)];

/// The paper's success for `method` in the bed `bed`.
pub fn paper(method: &str, bed: &str) -> Option<f64> {
    let table: &[(&str, f64)] = if bed == "tabletop" { &PAPER_TABLETOP } else { &PAPER_GRANULAR };
    table.iter().find(|(m, _)| *m == method).map(|(_, s)| *s)
}

/// A method of the table, for the trials machinery (its explorer names what drives it).
pub fn method(name: &str) -> Result<Method> {
    let Some(&name) = METHODS.iter().find(|m| **m == name) else {
        bail!("--task geotact: unknown method `{name}` (one of {})", METHODS.join(", "))
    };
    let explorer = if name.starts_with("a2g") { name } else { "ppo" };
    Ok(Method { name, explorer, discriminator: crate::tactile::trials::DiscriminatorKind::Lift })
}

/// What a method does, in a sentence, for the console's settings.
pub fn about(name: &str) -> &'static str {
    match name {
        "a2g" => "a2g: at the first pushing contact, turn the gripper's closing axis to the push's force and grasp.",
        "a2g-push" => "a2g-push: push on until five steps in a row push, then align with the latest push and grasp.",
        "geotact" => "geotact: the curriculum's policy, trained on the tabletop and then in the bed.",
        "tabletop-only" => "tabletop-only: the policy trained on the tabletop alone (GEOTACT-tabletop).",
        "granular-only" => "granular-only: the policy trained in the granular bed alone.",
        _ => "",
    }
}

/// Makes an episode's driver from its seed.
pub type DriverFactory = Box<dyn Fn(u64) -> Result<Box<dyn Heuristic>>>;

/// The factory of `method`'s drivers; the learnt ones need their checkpoint's network.
pub fn driver_factory(method: &str, net: Option<std::rc::Rc<GeoNet>>) -> Result<DriverFactory> {
    Ok(match (method, net) {
        ("a2g", _) => Box::new(|_| Ok(Box::new(AlignToGrasp::a2g()) as _)),
        ("a2g-push", _) => Box::new(|_| Ok(Box::new(AlignToGrasp::a2g_push()) as _)),
        (_, Some(net)) => Box::new(move |seed| Ok(Box::new(PolicyDriver::new(net.clone(), seed)) as _)),
        (m, None) => bail!("{m}: a learnt method needs its checkpoint (--policy DIR)"),
    })
}

/// What every episode of a run shares.
pub struct Course {
    pub objects: Vec<Object3>,
    pub bed: BedConfig,
    /// The run's settled bed (empty on the tabletop).
    pub grains: Vec<[f32; 3]>,
    /// The force filter's threshold, calibrated in this bed.
    pub threshold: f32,
    pub driver: DriverFactory,
    pub seed: u64,
    pub parallel: usize,
}

/// An episode in progress with its driver.
pub struct TrialG {
    pub index: usize,
    pub seed: u64,
    pub episode: Episode,
    driver: Box<dyn Heuristic>,
    pub moves: String,
}

impl Course {
    pub fn begin_trial(&self, index: usize) -> Result<TrialG> {
        let seed = episode_seed(self.seed, index);
        let spec = episode::spec(seed, &self.objects);
        let episode = Episode::new(&self.bed, &self.grains, &self.objects, spec, seed, self.threshold, Noise::TRAINING);
        let driver = (self.driver)(seed ^ 0x6472_6976_6572)?;
        Ok(TrialG { index, seed, episode, driver, moves: String::new() })
    }
}

impl TrialG {
    pub fn advance(&mut self) {
        let a = self.driver.decide(&self.episode);
        self.moves.push(a.symbol());
        self.episode.step(a);
    }

    pub fn record(&self) -> EpisodeRecord {
        let lifted = self.episode.lifted == Some(true);
        EpisodeRecord {
            index: self.index,
            seed: self.seed,
            object: self.episode.spec.object,
            prediction: if lifted { self.episode.spec.object } else { NO_ANSWER },
            confident: lifted,
            correct: lifted,
            actions: self.episode.steps,
            explored: self.episode.first_contact.unwrap_or(0),
            contacts: self.episode.readings.iter().filter(|r| r.any()).count(),
            moves: self.moves.clone(),
            ..Default::default()
        }
    }
}

/// Replays stored moves in a fresh episode of the same seed.
pub fn replay(course: &Course, record: &EpisodeRecord) -> Result<Episode> {
    let spec = episode::spec(record.seed, &course.objects);
    let mut e = Episode::new(
        &course.bed,
        &course.grains,
        &course.objects,
        spec,
        record.seed,
        course.threshold,
        Noise::TRAINING,
    );
    for (i, c) in record.moves.chars().enumerate() {
        let Some(a) = Action::from_symbol(c) else {
            bail!("episode {}: move {i} is `{c}`, not an action", record.index)
        };
        e.step(a);
    }
    Ok(e)
}

impl Batched for Course {
    type Trial = TrialG;
    type Judge = ();

    fn parallel(&self) -> usize {
        self.parallel
    }

    fn begin(&self, index: usize) -> Result<TrialG> {
        self.begin_trial(index)
    }

    fn judge(&self, _: &mut [TrialG], _: &mut ()) -> Result<()> {
        Ok(())
    }

    fn done(trial: &TrialG) -> bool {
        trial.episode.finished()
    }

    fn record(trial: &TrialG) -> EpisodeRecord {
        trial.record()
    }

    fn advance(trial: &mut TrialG, _: &mut ()) -> Result<()> {
        trial.advance();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tactile::trials::{self, Row};

    fn course(method: &str, parallel: usize) -> Course {
        Course {
            objects: crate::tactile::geotact::objects::set(),
            bed: BedConfig::tabletop(),
            grains: Vec::new(),
            threshold: super::super::calibrate::MIN_THRESHOLD_N,
            driver: driver_factory(method, None).unwrap(),
            seed: 4,
            parallel,
        }
    }

    fn run(c: &Course, n: usize) -> Vec<EpisodeRecord> {
        let mut out = Vec::new();
        let indices: Vec<usize> = (0..n).collect();
        trials::run(c, &mut (), &indices, |r| {
            out.push(r);
            Ok(true)
        })
        .unwrap();
        out.sort_by_key(|r| r.index);
        out
    }

    #[test]
    fn a2g_runs_the_same_side_by_side_replays_and_tables_beside_the_paper() {
        let one = run(&course("a2g", 1), 6);
        assert_eq!(one, run(&course("a2g", 3), 6), "batching changes nothing");
        for r in &one {
            assert_eq!(r.moves.chars().count(), r.actions);
            assert!(r.actions <= episode::MAX_STEPS);
            assert_eq!(r.correct, r.confident);
            let e = replay(&course("a2g", 1), r).unwrap();
            assert_eq!(e.lifted == Some(true), r.correct, "episode {} replays", r.index);
        }
        let row = Row::new(crate::tactile::task::Task::Geotact, "a2g", "bed tabletop", 0.0, &one);
        assert_eq!(row.paper.map(|p| p.1), Some(0.65));
        let md = trials::table(&[row]);
        assert!(md.contains("| a2g | tabletop | 6 |") && md.contains("| 0.65 |"), "{md}");
        let bad = EpisodeRecord { moves: "q?".into(), ..one[0].clone() };
        assert!(replay(&course("a2g", 1), &bad).err().unwrap().to_string().contains("move 1"));
    }

    #[test]
    fn methods_and_their_paper_rows() {
        assert_eq!(paper("geotact", "cpu"), Some(0.67));
        assert_eq!(paper("tabletop-only", "tabletop"), Some(0.91));
        assert_eq!(paper("a2g-push", "tabletop"), None);
        assert!(method("teleport").unwrap_err().to_string().contains("a2g-push"));
        assert_eq!(method("granular-only").unwrap().explorer, "ppo");
        assert!(driver_factory("geotact", None).err().unwrap().to_string().contains("--policy"));
    }
}
