//! GEOTACT's episodes in the trials monitor: one retrieval at a time, shown from the top (the
//! grains as density, the fingers, the object once the episode is over) with each finger's
//! force against the filter's threshold and the action just taken; a finished episode replays
//! from its seed and stored moves.

use super::episode::{Action, Episode, MAX_STEPS};
use super::trials::{Course as Run, TrialG, replay};
use crate::tactile::monitor::{Course, Shown};
use crate::tactile::scene::{BinScene, Scene};
use crate::tactile::trials::EpisodeRecord;
use anyhow::{Result, bail};

/// Density cells across the bin (2.5 cm each).
const SIDE: usize = 16;
/// Force bars kept per finger.
const FORCE_STEPS: usize = 40;

pub struct BinCourse {
    run: Run,
    live: Option<TrialG>,
    replay: Option<(Episode, usize)>,
}

impl BinCourse {
    pub fn new(run: Run) -> BinCourse {
        BinCourse { run, live: None, replay: None }
    }
}

/// What the action says, in words.
pub fn describe(a: Option<Action>) -> String {
    match a {
        None => "none yet".into(),
        Some(Action::Grasp) => "grasp and lift".into(),
        Some(Action::Move { dx, dy, dtheta }) => {
            let mut parts = Vec::new();
            match dy {
                1 => parts.push("forward"),
                -1 => parts.push("back"),
                _ => {}
            }
            match dx {
                1 => parts.push("towards finger 0"),
                -1 => parts.push("towards finger 1"),
                _ => {}
            }
            let turn = match dtheta {
                1 => Some("turn +15°"),
                -1 => Some("turn −15°"),
                _ => None,
            };
            parts.extend(turn);
            if parts.is_empty() { "stay".into() } else { parts.join(" · ") }
        }
    }
}

/// The grains seen from the top: each cell's count, scaled so the fullest is 1.
fn density(grains: impl Iterator<Item = [f32; 3]>, half: f32) -> Vec<f32> {
    let mut density = vec![0.0f32; SIDE * SIDE];
    for p in grains {
        let f = |v: f32| (((v + half) / (2.0 * half)) * SIDE as f32).floor().clamp(0.0, SIDE as f32 - 1.0) as usize;
        density[f(p[1]) * SIDE + f(p[0])] += 1.0;
    }
    let top = density.iter().copied().fold(0.0, f32::max);
    if top > 0.0 {
        density.iter_mut().for_each(|d| *d /= top);
    }
    density
}

/// The episode from the top.
pub fn bin_scene(e: &Episode) -> Scene {
    let half = e.world.config.bin_half;
    let density = density(e.world.grain_positions().into_iter(), half);
    let g = e.world.gripper;
    let forces = [0, 1].map(|k| {
        let all: Vec<f32> = e.readings.iter().map(|r| r.touches[k].magnitude()).collect();
        all[all.len().saturating_sub(FORCE_STEPS)..].to_vec()
    });
    Scene::Bin(BinScene {
        density,
        side: SIDE,
        half,
        fingers: [g.finger(0), g.finger(1)],
        object: e.finished().then(|| e.world.object_pose().map(|(p, _)| [p[0], p[1]])).flatten(),
        forces,
        threshold: e.threshold,
        action: describe(e.last_action),
        lifted: e.lifted,
    })
}

impl Course for BinCourse {
    fn names(&self) -> Vec<String> {
        self.run.objects.iter().map(|o| o.name.clone()).collect()
    }

    fn noise(&self) -> String {
        format!("±1 cm, ±0.2 N · {} bed", self.run.bed.name)
    }

    fn max_actions(&self) -> usize {
        MAX_STEPS
    }

    fn begin(&mut self, index: usize) -> Result<()> {
        self.live = Some(self.run.begin_trial(index)?);
        Ok(())
    }

    fn live(&self) -> bool {
        self.live.is_some()
    }

    fn advance(&mut self) -> Result<Option<EpisodeRecord>> {
        crate::tactile::trials::step_live(&self.run, &mut self.live, &mut ())
    }

    fn replay(&mut self, r: &EpisodeRecord) -> Result<()> {
        // The episode as it began: the stored moves are played one at a time.
        let start = EpisodeRecord { moves: String::new(), ..r.clone() };
        self.replay = Some((replay(&self.run, &start)?, 0));
        Ok(())
    }

    fn replay_step(&mut self, record: &EpisodeRecord) -> Result<bool> {
        let Some((e, at)) = self.replay.as_mut() else { return Ok(false) };
        let Some(ch) = record.moves.chars().nth(*at) else { return Ok(false) };
        let Some(a) = Action::from_symbol(ch) else {
            bail!("episode {}: `{ch}` is not a GEOTACT action", record.index);
        };
        *at += 1;
        e.step(a);
        Ok(true)
    }

    fn leave_replay(&mut self) -> bool {
        self.replay.take().is_some()
    }

    fn replaying(&self) -> bool {
        self.replay.is_some()
    }

    fn idle(&self) -> Scene {
        // The settled bed, before an object is buried in it (an empty bin read as a hang).
        Scene::Bin(BinScene {
            density: density(self.run.grains.iter().copied(), self.run.bed.bin_half),
            side: SIDE,
            half: self.run.bed.bin_half,
            fingers: [[f32::NAN; 2]; 2],
            object: None,
            forces: [Vec::new(), Vec::new()],
            threshold: self.run.threshold,
            action: describe(None),
            lifted: None,
        })
    }

    fn preparing(&self) -> &'static str {
        "burying the object in the bed and letting the grains settle"
    }

    fn shown(&self) -> Option<Shown<'_>> {
        let e = match (&self.replay, &self.live) {
            (Some((e, _)), _) => e,
            (None, Some(t)) => &t.episode,
            (None, None) => return None,
        };
        Some(Shown { scene: bin_scene(e), actions: e.steps, truth: e.spec.object, judgement: None })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tactile::geotact::trials::driver_factory;
    use crate::tactile::geotact::{BedConfig, calibrate};
    use crate::tactile::monitor::{Monitor, MonitorAction};

    fn run() -> Run {
        Run {
            objects: crate::tactile::geotact::objects::set(),
            bed: BedConfig::tabletop(),
            grains: Vec::new(),
            threshold: calibrate::MIN_THRESHOLD_N,
            driver: driver_factory("a2g", None).unwrap(),
            seed: 2,
            parallel: 1,
        }
    }

    #[test]
    fn the_geotact_monitor_runs_an_episode_as_the_batch_does_and_replays_it_to_its_end() {
        let mut m = Monitor::of("a2g", Box::new(BinCourse::new(run())), vec![0], None);
        m.apply(MonitorAction::TogglePause).unwrap();
        m.apply(MonitorAction::Step).unwrap();
        m.apply(MonitorAction::Step).unwrap();
        let v = m.snapshot();
        let Scene::Bin(bin) = &v.scene else { panic!("a bin") };
        assert_eq!(bin.object, None, "hidden while the episode runs");
        assert_eq!((v.actions, bin.action.as_str(), v.max_actions), (2, "forward", MAX_STEPS));
        assert_eq!(bin.forces[0].len(), 2, "a force bar a step");
        m.apply(MonitorAction::TogglePause).unwrap();
        for _ in 0..6 {
            m.apply(MonitorAction::Faster).unwrap();
        }
        while !m.done() {
            m.tick().unwrap();
        }
        let mut batch = Vec::new();
        crate::tactile::trials::run(&run(), &mut (), &[0], |r| {
            batch.push(r);
            Ok(true)
        })
        .unwrap();
        assert_eq!(m.finished, batch, "the monitor's episode is the batch's");
        m.apply(MonitorAction::Replay).unwrap();
        m.apply(MonitorAction::TogglePause).unwrap();
        for _ in 0..m.finished[0].actions + 1 {
            m.apply(MonitorAction::Step).unwrap();
        }
        let v = m.snapshot();
        let Scene::Bin(bin) = &v.scene else { panic!("a bin") };
        assert_eq!(v.actions, m.finished[0].actions);
        assert_eq!(bin.lifted, Some(m.finished[0].correct), "the replay ends as the episode did");
        assert!(bin.object.is_some(), "shown once the episode is over");
        assert_eq!(bin.action, "grasp and lift");
    }

    #[test]
    fn before_its_first_episode_the_monitor_shows_the_settled_bed_and_says_what_it_is_doing() {
        // Burying the object takes seconds of physics on the bed; until then the scene is the
        // bed without it, and the title says the episode is being set up (issue 34: a blank bin).
        let grains = vec![[0.0, 0.0, 0.01], [0.001, 0.001, 0.01], [-0.15, 0.15, 0.01]];
        let m = Monitor::of("a2g", Box::new(BinCourse::new(Run { grains, ..run() })), vec![0, 1], None);
        let v = m.snapshot();
        assert_eq!(v.title, "episode 1 of 2: burying the object in the bed and letting the grains settle");
        let Scene::Bin(bin) = &v.scene else { panic!("a bin") };
        assert_eq!(bin.density.iter().filter(|d| **d > 0.0).count(), 2, "two cells hold grains");
        assert_eq!(bin.density.iter().copied().fold(0.0, f32::max), 1.0, "the fullest cell is 1");
        assert!(bin.fingers[0][0].is_nan() && bin.object.is_none(), "no gripper or object yet");
    }

    #[test]
    fn actions_are_said_in_words() {
        assert_eq!(describe(Some(Action::FORWARD)), "forward");
        assert_eq!(describe(Some(Action::Move { dx: -1, dy: 0, dtheta: 1 })), "towards finger 1 · turn +15°");
        assert_eq!(describe(Some(Action::Move { dx: 0, dy: 0, dtheta: 0 })), "stay");
    }
}
