//! TANDEM3D's heuristic explorers (the thesis's random-walk and not-go-back), on the 1 cm voxels
//! the finger's tip has been in. Randomness comes from each explorer's own seeded generator.

use super::episode::{Episode3, voxel_of};
use super::world::Action3;
use anyhow::{Result, bail};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub trait Explorer3 {
    fn name(&self) -> &'static str;
    fn act(&mut self, episode: &Episode3) -> Action3;
}

/// The explorers that need nothing but the episode, by name.
pub const HEURISTICS: [&str; 2] = ["random-walk", "not-go-back"];

pub fn heuristic(name: &str, seed: u64) -> Result<Box<dyn Explorer3>> {
    Ok(match name {
        "random-walk" => Box::new(RandomWalk3::new(seed)),
        "not-go-back" => Box::new(NotGoBack3::new(seed)),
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

impl Explorer3 for RandomWalk3 {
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

impl Explorer3 for NotGoBack3 {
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
}
