//! TANDEM3D's heuristic explorers (the thesis's random-walk, not-go-back and info-gain, on the
//! 1 cm voxels the finger's tip has been in; a contour follower in layers), each with its own
//! seeded generator.

use super::episode::{Episode3, voxel_of};
use super::world::{Action3, Contact, FINGER_RADIUS_M};
use crate::tactile::discriminator::Discriminator;
pub use crate::tactile::explorer::Explorer;
use crate::tactile::trials::Decision;
use anyhow::{Result, bail};
use parry3d::math::Vec3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The explorers that need nothing but the episode (and the discriminator), by name.
pub const HEURISTICS: [&str; 4] = ["random-walk", "not-go-back", "info-gain", "edge-follower"];

/// What a 3D method does, in a sentence, for the console's settings.
pub fn about(name: &str) -> &'static str {
    match name {
        "edge-icp" => {
            "edge-icp: the edge-follower, with ICP fitting the contacts to each object's surface \
             (yaw and position, 1000 points per object)."
        }
        "ppo-icp" => "ppo-icp: a PointNet++ PPO explorer rewarded by ICP's confidence; ICP judges.",
        "all-in-one" => "all-in-one: one PPO agent with 22 actions, the twelve moves and one per object it names.",
        "tandem" => "tandem: TANDEM3D, the co-trained PointNet++ explorer and discriminator of one checkpoint.",
        "random-walk" => "random-walk: uniformly random actions of the twelve; PointNet++ judges the contacts.",
        "not-go-back" => "not-go-back: random moves into 1 cm voxels the tip has not been in; judged by PointNet++.",
        "info-gain" => {
            "info-gain: the move into a new voxel whose reading (free or a touch, ½ each) is expected \
             to leave PointNet++ least unsure."
        }
        "edge-follower" => {
            "edge-follower: ours (the thesis describes its 3D one; METHODS.md does not): round the \
             object in 1 cm layers, along the surface's tangent; judged by PointNet++."
        }
        _ => "",
    }
}

pub fn heuristic(name: &str, seed: u64) -> Result<Box<dyn Explorer<Episode3>>> {
    Ok(match name {
        "random-walk" => Box::new(RandomWalk3::new(seed)),
        "not-go-back" => Box::new(NotGoBack3::new(seed)),
        "edge-follower" => Box::new(EdgeFollower3::new(seed)),
        "info-gain" => Box::new(InfoGain3::new(seed)),
        other => bail!("unknown TANDEM3D explorer `{other}` (one of {})", HEURISTICS.join(", ")),
    })
}

/// Uniformly random actions of the twelve.
pub struct RandomWalk3 {
    rng: ChaCha8Rng,
}

impl RandomWalk3 {
    pub fn new(seed: u64) -> Self {
        RandomWalk3 { rng: ChaCha8Rng::seed_from_u64(seed) }
    }
}

impl Explorer<Episode3> for RandomWalk3 {
    fn name(&self) -> &'static str {
        "random-walk"
    }

    fn act(&mut self, _: &Episode3) -> Action3 {
        Action3::from_index(self.rng.random_range(0..Action3::COUNT))
    }
}

/// A random move into a voxel the tip has not been in while there is one; a random action
/// (a turn among them) otherwise.
pub struct NotGoBack3 {
    rng: ChaCha8Rng,
}

impl NotGoBack3 {
    pub fn new(seed: u64) -> Self {
        NotGoBack3 { rng: ChaCha8Rng::seed_from_u64(seed) }
    }
}

impl Explorer<Episode3> for NotGoBack3 {
    fn name(&self) -> &'static str {
        "not-go-back"
    }

    fn act(&mut self, e: &Episode3) -> Action3 {
        let fresh: Vec<Action3> = Action3::all()
            .filter(|a| matches!(a, Action3::Move { .. }))
            .filter(|a| e.target_of(*a).is_some_and(|t| !e.visited(voxel_of(t))))
            .collect();
        if fresh.is_empty() {
            Action3::from_index(self.rng.random_range(0..Action3::COUNT))
        } else {
            fresh[self.rng.random_range(0..fresh.len())]
        }
    }
}

/// Contour following in layers. Ours: the thesis describes its 3D edge-follower, but METHODS.md
/// (the summary this project works from) does not, so this is our reading, not the thesis's. The finger stays upright and goes round the object at the tip's height, counter-clockwise
/// seen from above: after a contact, the horizontal move most along the surface's tangent there;
/// after a move that felt nothing, the move most into the surface (against the last normal),
/// then, should that find nothing either, the moves most towards the last contact. When the
/// normals have turned a full circle, one layer up (1 cm), down from the object's top or the
/// reach's; a wall at the reach's side reverses the way round.
pub struct EdgeFollower3 {
    rng: ChaCha8Rng,
    /// Contacts seen at the last call: more now means the last action touched.
    seen: usize,
    /// The last contact's point and horizontal normal.
    last: Option<(Vec3, Vec3)>,
    /// The normal's angle about z at the last contact, and how far it has turned since the lap began.
    angle: f32,
    turned: f32,
    /// Layers go up (+1) or down (−1).
    climb: f32,
    /// Counter-clockwise (+1) or clockwise (−1) round the object.
    way: f32,
    /// Moves in a row that felt nothing.
    free: usize,
    /// The tip before the last action, and that action: unmoved without a contact is a wall.
    before: Option<(Vec3, Action3)>,
}

impl EdgeFollower3 {
    pub fn new(seed: u64) -> Self {
        EdgeFollower3 {
            rng: ChaCha8Rng::seed_from_u64(seed),
            seen: 0,
            last: None,
            angle: 0.0,
            turned: 0.0,
            climb: 1.0,
            way: 1.0,
            free: 0,
            before: None,
        }
    }

    /// The horizontal move most along `direction`.
    fn along(direction: Vec3) -> Action3 {
        let axis = if direction.x.abs() >= direction.y.abs() { 0 } else { 1 };
        Action3::Move { axis, positive: direction[axis] >= 0.0 }
    }

    /// The horizontal move most along `direction`, other than `except`.
    fn best(direction: Vec3, except: Option<Action3>) -> Action3 {
        let moves = [(0, true, Vec3::X), (0, false, -Vec3::X), (1, true, Vec3::Y), (1, false, -Vec3::Y)];
        let (axis, positive, _) = moves
            .into_iter()
            .filter(|(axis, positive, _)| Some(Action3::Move { axis: *axis, positive: *positive }) != except)
            .max_by(|a, b| a.2.dot(direction).total_cmp(&b.2.dot(direction)))
            .expect("three moves are left");
        Action3::Move { axis, positive }
    }

    /// The horizontal move most along the tangent `way` round the surface of normal `n` that does
    /// not push into it (an axis move along a slanted tangent would).
    fn round(n: Vec3, way: f32) -> Action3 {
        let tangent = Vec3::new(-n.y, n.x, 0.0) * way;
        let moves = [(0, true, Vec3::X), (0, false, -Vec3::X), (1, true, Vec3::Y), (1, false, -Vec3::Y)];
        let (axis, positive, _) = moves
            .into_iter()
            .filter(|(_, _, d)| d.dot(n) > -0.1)
            .max_by(|a, b| a.2.dot(tangent).total_cmp(&b.2.dot(tangent)))
            .unwrap_or((0, n.x >= 0.0, Vec3::X));
        Action3::Move { axis, positive }
    }

    fn next(&mut self, e: &Episode3) -> Action3 {
        let tip = e.finger().translation;
        let touched = e.contacts().len() > self.seen;
        self.seen = e.contacts().len();
        if touched {
            self.free = 0;
            let c = e.contacts()[self.seen - 1];
            let flat = Vec3::new(c.normal.x, c.normal.y, 0.0);
            if c.normal.z > 0.7 || flat.length() < 1e-3 {
                // On the object's top: from here the layers go down.
                self.climb = -1.0;
                let n = self.last.map_or(Vec3::X, |(_, n)| n);
                return Self::round(n, self.way);
            }
            let n = flat.normalize();
            let angle = n.y.atan2(n.x);
            if self.last.is_some() {
                let mut d = angle - self.angle;
                d -= std::f32::consts::TAU * (d / std::f32::consts::TAU).round();
                self.turned += d;
            }
            self.angle = angle;
            self.last = Some((c.point, n));
            if self.turned.abs() >= std::f32::consts::TAU {
                self.turned = 0.0;
                return Action3::Move { axis: 2, positive: self.climb > 0.0 };
            }
            return Self::round(n, self.way);
        }
        if let Some((at, Action3::Move { axis, .. })) = self.before
            && (at - tip).length() < 1e-6
        {
            // A wall: the reach's top or bottom turns the layers back, its side the way round.
            if axis == 2 {
                self.climb = -self.climb;
                return Action3::Move { axis: 2, positive: self.climb > 0.0 };
            }
            self.way = -self.way;
        }
        self.free += 1;
        // Into the surface, but not back the way the last move came: that regains the surface
        // further round it.
        let back = match self.before {
            Some((_, Action3::Move { axis, positive })) => Some(Action3::Move { axis, positive: !positive }),
            _ => None,
        };
        match self.last {
            Some((_, n)) if self.free == 1 => Self::best(-n, back),
            Some((point, _)) => Self::along(point - tip),
            None => Action3::from_index(self.rng.random_range(0..6)),
        }
    }
}

impl Explorer<Episode3> for EdgeFollower3 {
    fn name(&self) -> &'static str {
        "edge-follower"
    }

    fn act(&mut self, e: &Episode3) -> Action3 {
        let a = self.next(e);
        self.before = Some((e.finger().translation, a));
        a
    }
}

/// Greedy information gain, as TANDEM's (`tactile::tandem::explorers::InfoGain`): of the moves into a
/// voxel the tip has not been in, the one whose reading is expected to lower the
/// discriminator's entropy the most, the two readings weighted ½ each: nothing felt (the cloud
/// unchanged) or a touch where the finger would arrive (its tip's surface ahead, the normal
/// against the move). Without such a move, not-go-back's random action.
pub struct InfoGain3 {
    rng: ChaCha8Rng,
}

impl InfoGain3 {
    pub fn new(seed: u64) -> Self {
        InfoGain3 { rng: ChaCha8Rng::seed_from_u64(seed) }
    }

    /// The moves into voxels the tip has not been in, with where each would take the tip.
    fn fresh(e: &Episode3) -> Vec<(Action3, Vec3)> {
        Action3::all()
            .filter(|a| matches!(a, Action3::Move { .. }))
            .filter_map(|a| e.target_of(a).map(|t| (a, t)))
            .filter(|(_, t)| !e.visited(voxel_of(*t)))
            .collect()
    }
}

impl Explorer<Episode3> for InfoGain3 {
    fn name(&self) -> &'static str {
        "info-gain"
    }

    /// Without a discriminator: a random fresh move.
    fn act(&mut self, e: &Episode3) -> Action3 {
        let fresh = Self::fresh(e);
        if fresh.is_empty() {
            Action3::from_index(self.rng.random_range(0..Action3::COUNT))
        } else {
            fresh[self.rng.random_range(0..fresh.len())].0
        }
    }

    fn decide(&mut self, e: &Episode3, judge: &mut dyn Discriminator<[Contact]>) -> Result<Decision<Action3>> {
        let fresh = Self::fresh(e);
        if fresh.is_empty() {
            return Ok(Decision::Move(self.act(e)));
        }
        let tip = e.finger().translation;
        let touched: Vec<Vec<Contact>> = fresh
            .iter()
            .map(|(_, t)| {
                let dir = (*t - tip).normalize_or_zero();
                let mut cloud = e.contacts().to_vec();
                cloud.push(Contact { point: *t + dir * FINGER_RADIUS_M, normal: -dir });
                cloud
            })
            .collect();
        // The free reading leaves the cloud as it is, the same entropy for every candidate: the
        // ½-weighted expectation is least where the touch's entropy is.
        let clouds: Vec<&[Contact]> = touched.iter().map(Vec::as_slice).collect();
        let judged = judge.judge(&clouds)?;
        let mut best: Vec<Action3> = Vec::new();
        let mut best_entropy = f64::INFINITY;
        for (k, (a, _)) in fresh.iter().enumerate() {
            let expected = judged[k].entropy();
            if expected < best_entropy - 1e-9 {
                (best_entropy, best) = (expected, vec![*a]);
            } else if (expected - best_entropy).abs() <= 1e-9 {
                best.push(*a);
            }
        }
        Ok(Decision::Move(best[self.rng.random_range(0..best.len())]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tactile::tandem3d::{Noise3, Object3};

    #[test]
    fn not_go_back_covers_more_space_than_a_random_walk() {
        let objects = Object3::paper_set();
        let explored = |name: &str| -> usize {
            (0..4)
                .map(|seed| {
                    let mut e = Episode3::new(&objects, seed as usize, seed, Noise3::NONE).unwrap();
                    let mut explorer = heuristic(name, seed).unwrap();
                    for _ in 0..200 {
                        let a = explorer.act(&e);
                        e.step(a);
                    }
                    e.explored()
                })
                .sum()
        };
        let (random, fresh) = (explored("random-walk"), explored("not-go-back"));
        assert!(4 * fresh > 5 * random, "not-go-back {fresh} voxels, random-walk {random}");
        assert!(heuristic("edge-follower-3d", 1).is_err());
    }

    #[test]
    fn the_edge_follower_goes_round_the_object_in_layers() {
        let objects = Object3::paper_set();
        let can = objects.iter().position(|o| o.name == "TomatoSoupCan").unwrap();
        let contacts = |name: &str| {
            let mut e = Episode3::new(&objects, can, 5, Noise3::NONE).unwrap();
            let mut explorer = heuristic(name, 5).unwrap();
            for _ in 0..300 {
                let a = explorer.act(&e);
                e.step(a);
            }
            let centre = e.world().scene.pose.translation;
            e.contacts().iter().map(|c| c.point - centre).collect::<Vec<_>>()
        };
        let round = contacts("edge-follower");
        assert!(round.len() > 100, "{} contacts in 300 actions", round.len());
        // All the way round: the contacts' directions from the can's axis fill every 45° sector.
        let mut sectors = [false; 8];
        for p in &round {
            let a = p.y.atan2(p.x).rem_euclid(std::f32::consts::TAU);
            sectors[(a / std::f32::consts::FRAC_PI_4) as usize % 8] = true;
        }
        assert!(sectors.iter().all(|s| *s), "{sectors:?}");
        let (lo, hi) = round.iter().fold((f32::MAX, f32::MIN), |(lo, hi), p| (lo.min(p.z), hi.max(p.z)));
        assert!(hi - lo > 0.02, "more than one layer: {lo}..{hi}");
        assert!(round.len() > 3 * contacts("random-walk").len(), "far more contacts than a random walk");
    }

    /// Sure of the first object exactly when the cloud holds a contact above `z`.
    struct HighIsFirst(f32);

    impl Discriminator<[Contact]> for HighIsFirst {
        fn name(&self) -> String {
            "test".into()
        }

        fn judge(&mut self, clouds: &[&[Contact]]) -> Result<Vec<crate::tactile::discriminator::Judgement>> {
            Ok(clouds
                .iter()
                .map(|c| {
                    let high = c.iter().any(|k| k.point.z > self.0);
                    let p = if high { vec![1.0, 0.0] } else { vec![0.5, 0.5] };
                    crate::tactile::discriminator::Judgement::from_probabilities(p)
                })
                .collect())
        }
    }

    #[test]
    fn info_gain_moves_where_a_touch_would_settle_the_question_and_only_into_new_voxels() {
        let objects = Object3::paper_set();
        let mut e = Episode3::new(&objects, 0, 3, Noise3::NONE).unwrap();
        let z = e.finger().translation.z;
        let mut x = InfoGain3::new(1);
        // A touch above the tip would make the discriminator sure: up it goes.
        let mut judge = HighIsFirst(z + 0.015);
        assert_eq!(x.decide(&e, &mut judge).unwrap(), Decision::Move(Action3::Move { axis: 2, positive: true }));
        // Whatever it chooses, it is a move into a voxel the tip has not been in while one is left.
        for _ in 0..40 {
            let had_fresh = !InfoGain3::fresh(&e).is_empty();
            let Decision::Move(a) = x.decide(&e, &mut judge).unwrap() else { panic!("info-gain never declares") };
            if had_fresh {
                assert!(matches!(a, Action3::Move { .. }) && !e.visited(voxel_of(e.target_of(a).unwrap())));
            }
            e.step(a);
        }
    }
}
