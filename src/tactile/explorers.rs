//! Heuristic explorers of the TANDEM baselines. Each picks the next action from what the grid
//! shows; randomness comes from the explorer's own seeded generator.

use super::tandem2d::{Action, Cell, Episode, GRID};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub trait Explorer {
    fn name(&self) -> &'static str;
    fn act(&mut self, episode: &Episode) -> Action;
}

/// Uniformly random moves.
pub struct RandomWalk {
    rng: ChaCha8Rng,
}

impl RandomWalk {
    pub fn new(seed: u64) -> Self {
        RandomWalk { rng: ChaCha8Rng::seed_from_u64(seed) }
    }
}

impl Explorer for RandomWalk {
    fn name(&self) -> &'static str {
        "random-walk"
    }

    fn act(&mut self, _: &Episode) -> Action {
        Action::ALL[self.rng.random_range(0..4)]
    }
}

/// The neighbour cell an action leads to, if it is inside the workspace.
pub fn neighbour((i, j): (usize, usize), a: Action) -> Option<(usize, usize)> {
    let (di, dj) = match a {
        Action::Up => (0, 1),
        Action::Right => (1, 0),
        Action::Down => (0, -1),
        Action::Left => (-1, 0),
    };
    let (ni, nj) = (i as i64 + di, j as i64 + dj);
    ((0..GRID as i64).contains(&ni) && (0..GRID as i64).contains(&nj)).then_some((ni as usize, nj as usize))
}

/// Random moves towards unexplored neighbours while there are any; a random move otherwise.
pub struct NotGoBack {
    rng: ChaCha8Rng,
}

impl NotGoBack {
    pub fn new(seed: u64) -> Self {
        NotGoBack { rng: ChaCha8Rng::seed_from_u64(seed) }
    }
}

impl Explorer for NotGoBack {
    fn name(&self) -> &'static str {
        "not-go-back"
    }

    fn act(&mut self, e: &Episode) -> Action {
        let fresh: Vec<Action> = Action::ALL
            .into_iter()
            .filter(|a| neighbour(e.finger(), *a).is_some_and(|(i, j)| e.cell(i, j) == Cell::Unexplored))
            .collect();
        if fresh.is_empty() {
            Action::ALL[self.rng.random_range(0..4)]
        } else {
            fresh[self.rng.random_range(0..fresh.len())]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::tandem2d::{Shape, StepOutcome};
    use super::*;

    fn square() -> Shape {
        let (a, b, c, d) = ([-0.03, -0.03], [0.03, -0.03], [0.03, 0.03], [-0.03, 0.03]);
        Shape { name: "square".into(), triangles: vec![[a, b, c], [a, c, d]] }
    }

    #[test]
    fn not_go_back_never_revisits_while_a_new_neighbour_exists() {
        let shapes = vec![square()];
        for seed in 0..5 {
            let mut e = Episode::new(&shapes, 0, seed, 0.0).unwrap();
            let mut x = NotGoBack::new(seed);
            for _ in 0..300 {
                let had_fresh = Action::ALL
                    .iter()
                    .any(|a| neighbour(e.finger(), *a).is_some_and(|(i, j)| e.cell(i, j) == Cell::Unexplored));
                let out: StepOutcome = e.step(x.act(&e));
                if had_fresh {
                    assert!(out.revealed, "seed {seed}: a fresh neighbour existed but the move revealed nothing");
                }
            }
        }
    }

    #[test]
    fn not_go_back_explores_more_than_a_random_walk() {
        let shapes = vec![square()];
        let explored = |mut x: Box<dyn Explorer>| {
            let mut total = 0;
            for seed in 0..5 {
                let mut e = Episode::new(&shapes, 0, seed, 0.0).unwrap();
                for _ in 0..400 {
                    let a = x.act(&e);
                    e.step(a);
                }
                total += e.explored();
            }
            total
        };
        let (walk, ngb) = (explored(Box::new(RandomWalk::new(1))), explored(Box::new(NotGoBack::new(1))));
        assert!(ngb > 2 * walk, "not-go-back {ngb} vs random walk {walk}");
    }

    #[test]
    fn explorers_are_reproducible_for_a_seed() {
        let shapes = vec![square()];
        let run = |seed| {
            let mut e = Episode::new(&shapes, 0, 3, 0.0).unwrap();
            let mut x = NotGoBack::new(seed);
            (0..50)
                .map(|_| {
                    let a = x.act(&e);
                    e.step(a);
                    a
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(run(9), run(9));
        assert_ne!(run(9), run(10));
    }
}
