//! TANDEM3D's episodes in the trials monitor: one trial at a time, PointNet++ judging the contact
//! cloud after each new contact, shown as the cloud and the finger in the area's frame; a
//! finished episode replays from its seed and stored moves.

use super::episode::Episode3;
use super::trials::{Batch3, Judge3, Trial3};
use super::world::{Action3, FINGER_LENGTH_M, REACH_HALF_M, Reading3};
use super::{MAX_ACTIONS, Object3};
use crate::tactile::discriminator::Judgement;
use crate::tactile::monitor::{Course, Shown};
use crate::tactile::scene::{CloudScene, Scene};
use crate::tactile::trials::EpisodeRecord;
use anyhow::{Result, bail};
use parry3d::math::Vec3;

/// The height the views show above the table (the tallest object is 25 cm).
const VIEW_HEIGHT_M: f32 = 0.3;

pub struct CloudCourse {
    batch: Batch3,
    net: Box<Judge3>,
    live: Option<Trial3>,
    replay: Option<CloudReplay>,
}

struct CloudReplay {
    episode: Episode3,
    at: usize,
    judgement: Option<Judgement>,
}

impl CloudCourse {
    pub fn new(batch: Batch3, net: Box<Judge3>) -> CloudCourse {
        CloudCourse { batch, net, live: None, replay: None }
    }

    fn judge(&mut self, e: &Episode3) -> Result<Option<Judgement>> {
        Ok(self.net.judge(&[e.contacts()])?.pop())
    }
}

/// The episode's cloud and finger, z measured from its table.
fn cloud_scene(e: &Episode3) -> Scene {
    let table = e.world().scene.table_z;
    let lift = |p: Vec3| [p.x, p.y, p.z - table];
    let finger = e.finger();
    Scene::Cloud(CloudScene {
        contacts: e.contacts().iter().map(|c| lift(c.point)).collect(),
        tip: lift(finger.translation),
        top: lift(finger.transform_point(Vec3::new(0.0, 0.0, FINGER_LENGTH_M))),
        half: REACH_HALF_M,
        height: VIEW_HEIGHT_M,
        explored: e.explored(),
    })
}

impl Course for CloudCourse {
    fn names(&self) -> Vec<String> {
        self.batch.objects.iter().map(|o: &Object3| o.name.clone()).collect()
    }

    fn noise(&self) -> String {
        crate::tactile::trials::noise_text(self.batch.noise.false_contact)
    }

    fn max_actions(&self) -> usize {
        MAX_ACTIONS
    }

    fn begin(&mut self, index: usize) -> Result<()> {
        self.live = Some(super::trials::begin(&self.batch, index)?);
        Ok(())
    }

    fn live(&self) -> bool {
        self.live.is_some()
    }

    fn advance(&mut self) -> Result<Option<EpisodeRecord>> {
        crate::tactile::trials::step_live(&self.batch, &mut self.live, &mut *self.net)
    }

    fn replay(&mut self, r: &EpisodeRecord) -> Result<()> {
        let episode = Episode3::new(&self.batch.objects, r.object, r.seed, self.batch.noise)?;
        let judgement = self.judge(&episode)?;
        self.replay = Some(CloudReplay { episode, at: 0, judgement });
        Ok(())
    }

    fn replay_step(&mut self, record: &EpisodeRecord) -> Result<bool> {
        let Some(r) = self.replay.as_mut() else { return Ok(false) };
        // A declaration (all-in-one) is the record's answer, not a move to replay.
        let Some(ch) = record.moves.chars().nth(r.at).filter(|c| *c != crate::tactile::trials::DECLARED) else {
            return Ok(false);
        };
        let Some(a) = Action3::from_symbol(ch) else {
            bail!("episode {}: `{ch}` is not a TANDEM3D action", record.index);
        };
        r.at += 1;
        if let Reading3::Contact(_) = r.episode.step(a) {
            r.judgement = self.net.judge(&[r.episode.contacts()])?.pop();
        }
        Ok(true)
    }

    fn leave_replay(&mut self) -> bool {
        self.replay.take().is_some()
    }

    fn replaying(&self) -> bool {
        self.replay.is_some()
    }

    fn idle(&self) -> Scene {
        let nothing = [0.0, 0.0, -1.0];
        Scene::Cloud(CloudScene {
            contacts: Vec::new(),
            tip: nothing,
            top: nothing,
            half: REACH_HALF_M,
            height: VIEW_HEIGHT_M,
            explored: 0,
        })
    }

    fn shown(&self) -> Option<Shown<'_>> {
        let (e, judgement) = match (&self.replay, &self.live) {
            (Some(r), _) => (&r.episode, r.judgement.as_ref()),
            (None, Some(t)) => (&t.episode, t.judgement.as_ref()),
            (None, None) => return None,
        };
        Some(Shown { scene: cloud_scene(e), actions: e.actions, truth: e.object, judgement })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tactile::monitor::{Monitor, MonitorAction};
    use crate::tactile::tandem3d::Noise3;
    use crate::tactile::tandem3d::pointnet::{PointNet, PointNetConfig};
    use crate::tactile::trials::run;

    fn course() -> CloudCourse {
        let batch = Batch3 {
            objects: Object3::paper_set(),
            explorer: crate::tactile::tandem3d::trials::heuristic_factory("not-go-back"),
            noise: Noise3::REAL,
            seed: 10,
            parallel: 1,
        };
        CloudCourse::new(batch, Box::new(PointNet::new(PointNetConfig::small(10), 1, tch::Device::Cpu)))
    }

    #[test]
    fn the_3d_monitor_runs_the_batchs_episodes_and_replays_one_to_its_stored_end() {
        let mut m = Monitor::of("not-go-back", Box::new(course()), vec![0], None);
        m.apply(MonitorAction::TogglePause).unwrap();
        m.apply(MonitorAction::Step).unwrap();
        let v = m.snapshot();
        let Scene::Cloud(cloud) = &v.scene else { panic!("a cloud") };
        // Placed and approached: the approach's touch is in the cloud, the finger beside it.
        assert_eq!(cloud.contacts.len(), 1, "{cloud:?}");
        assert!(cloud.tip[2] > 0.0 && cloud.top[2] > cloud.tip[2], "upright, above the table");
        assert_eq!((v.noise.as_str(), v.probabilities.len(), v.max_actions), ("0.1 %", 10, MAX_ACTIONS));
        m.apply(MonitorAction::TogglePause).unwrap();
        for _ in 0..6 {
            m.apply(MonitorAction::Faster).unwrap();
        }
        while !m.done() {
            m.tick().unwrap();
        }
        // The same episode as the batch runner's.
        let mut c = course();
        let mut batch = Vec::new();
        run(&c.batch, &mut *c.net, &[0], |r| {
            batch.push(r);
            Ok(true)
        })
        .unwrap();
        assert_eq!(m.finished[0].moves, batch[0].moves);
        assert_eq!(m.finished[0].contacts, batch[0].contacts);
        // Its replay ends with the stored episode's cloud.
        m.apply(MonitorAction::Replay).unwrap();
        assert!(m.snapshot().title.starts_with("replay of episode 0"));
        m.apply(MonitorAction::TogglePause).unwrap();
        for _ in 0..m.finished[0].actions + 1 {
            m.apply(MonitorAction::Step).unwrap();
        }
        let v = m.snapshot();
        let Scene::Cloud(cloud) = &v.scene else { panic!("a cloud") };
        assert_eq!((cloud.contacts.len(), v.actions), (m.finished[0].contacts, m.finished[0].actions));
        assert!(v.message.unwrap().contains("done"));
    }
}
