//! Heuristic explorers of the TANDEM baselines. Each picks the next action from what the grid
//! shows; randomness comes from the explorer's own seeded generator.

use super::world::{Action, Cell, Episode, GRID};
use crate::tactile::discriminator::Discriminator;
pub use crate::tactile::explorer::Explorer;
use crate::tactile::trials::Decision;
use anyhow::{Result, bail};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::{HashSet, VecDeque};

/// The explorers that need nothing but the grid, by name.
pub const HEURISTICS: [&str; 5] = ["random-walk", "not-go-back", "edge-follower", "edge-follower-seek", "info-gain"];

pub fn heuristic(name: &str, seed: u64) -> Result<Box<dyn Explorer<Episode>>> {
    Ok(match name {
        "random-walk" => Box::new(RandomWalk::new(seed)),
        "not-go-back" => Box::new(NotGoBack::new(seed)),
        "edge-follower" => Box::new(EdgeFollower::new(seed)),
        "edge-follower-seek" => Box::new(EdgeFollower::seeking(seed)),
        "info-gain" => Box::new(InfoGain::new(seed)),
        other => bail!("unknown explorer `{other}` (one of {})", HEURISTICS.join(", ")),
    })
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

impl Explorer<Episode> for RandomWalk {
    fn name(&self) -> &'static str {
        "random-walk"
    }

    fn act(&mut self, _: &Episode) -> Action {
        Action::ALL[self.rng.random_range(0..4)]
    }
}

/// The neighbour cell an action leads to, if it is inside the workspace.
pub fn neighbour((i, j): (usize, usize), a: Action) -> Option<(usize, usize)> {
    let (di, dj) = a.delta();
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

impl Explorer<Episode> for NotGoBack {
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

/// Follows the object's outline with it on the right (the right-hand rule on the grid): turn
/// right when the cell there is not a known contact, else straight, else left, else back. A blocked
/// move reveals a contact and the next call picks again. This is the paper's follower
/// (`edge-follower`): round a false contact it goes on lapping it. Ours (`edge-follower-seek`,
/// [`EdgeFollower::seeking`]) notices a lap that reveals nothing (round a false contact, or round
/// the whole object) and heads for the workspace centre, where the object lies, until it touches
/// something new.
pub struct EdgeFollower {
    /// Whether a lap that reveals nothing sends it to the centre (ours) or not (the paper's).
    seek_after_lap: bool,
    rng: ChaCha8Rng,
    heading: Option<Action>,
    /// Where the finger was before the last action, and the action.
    last: Option<((usize, usize), Action)>,
    explored: usize,
    /// States (cell, heading) passed since the last reveal: a repeat is a lap.
    seen: HashSet<((usize, usize), Action)>,
    seeking: bool,
}

impl EdgeFollower {
    /// The paper's follower: it follows whatever it touches.
    pub fn new(seed: u64) -> Self {
        EdgeFollower { seek_after_lap: false, ..EdgeFollower::seeking(seed) }
    }

    /// Ours: after a lap that revealed nothing, to the centre until something new is touched.
    pub fn seeking(seed: u64) -> Self {
        EdgeFollower {
            seek_after_lap: true,
            rng: ChaCha8Rng::seed_from_u64(seed),
            heading: None,
            last: None,
            explored: 0,
            seen: HashSet::new(),
            seeking: false,
        }
    }

    fn is_contact(e: &Episode, cell: Option<(usize, usize)>) -> bool {
        cell.is_some_and(|(i, j)| e.cell(i, j) == Cell::Contact)
    }

    fn follow(&mut self, e: &Episode, h: Action) -> Action {
        let f = e.finger();
        for d in [h.clockwise(), h, h.counter_clockwise(), h.reverse()] {
            if neighbour(f, d).is_some_and(|(i, j)| e.cell(i, j) != Cell::Contact) {
                return d;
            }
        }
        Action::ALL[self.rng.random_range(0..4)]
    }

    /// Towards the centre by the longer axis, around known contacts.
    fn seek(&mut self, e: &Episode) -> Action {
        let (i, j) = e.finger();
        let c = (GRID / 2) as i64;
        let (di, dj) = (c - i as i64, c - j as i64);
        let along_i = if di >= 0 { Action::Right } else { Action::Left };
        let along_j = if dj >= 0 { Action::Up } else { Action::Down };
        let order = if di.abs() >= dj.abs() { [along_i, along_j] } else { [along_j, along_i] };
        let open = |a: &Action| neighbour((i, j), *a).is_some_and(|(x, y)| e.cell(x, y) != Cell::Contact);
        if let Some(a) = order.iter().find(|a| (di, dj) != (0, 0) && open(a)) {
            return *a;
        }
        let open: Vec<Action> = Action::ALL.into_iter().filter(|a| open(a)).collect();
        if open.is_empty() {
            Action::ALL[self.rng.random_range(0..4)]
        } else {
            open[self.rng.random_range(0..open.len())]
        }
    }
}

impl Explorer<Episode> for EdgeFollower {
    fn name(&self) -> &'static str {
        if self.seek_after_lap { "edge-follower-seek" } else { "edge-follower" }
    }

    fn act(&mut self, e: &Episode) -> Action {
        let f = e.finger();
        let revealed = e.explored() != self.explored;
        self.explored = e.explored();
        if let Some((from, a)) = self.last {
            if f != from {
                self.heading = Some(a);
            } else if self.seeking && revealed && Self::is_contact(e, neighbour(from, a)) {
                // The seek touched something new: follow it with the contact on the right.
                self.seeking = false;
                self.heading = Some(a.counter_clockwise());
            }
        }
        if revealed {
            self.seen.clear();
        }
        if self.heading.is_none() && !self.seeking {
            // The approach ends beside its first contact.
            match Action::ALL.into_iter().find(|a| Self::is_contact(e, neighbour(f, *a))) {
                Some(a) => self.heading = Some(a.counter_clockwise()),
                None => self.seeking = true,
            }
        }
        let a = match self.heading {
            Some(h) if !self.seeking => {
                if self.seen.insert((f, h)) || !self.seek_after_lap {
                    self.follow(e, h)
                } else {
                    self.seeking = true;
                    self.seen.clear();
                    self.seek(e)
                }
            }
            _ => self.seek(e),
        };
        self.last = Some((f, a));
        a
    }
}

/// Greedy information gain: the move whose reading is expected to lower the discriminator's
/// entropy the most, the two readings (free, contact) weighted ½ each as in the thesis. Where no
/// neighbour is unexplored it walks the shortest free path to the nearest unexplored cell.
pub struct InfoGain {
    rng: ChaCha8Rng,
}

impl InfoGain {
    pub fn new(seed: u64) -> Self {
        InfoGain { rng: ChaCha8Rng::seed_from_u64(seed) }
    }
}

/// The first move of a shortest path over free cells to the nearest unexplored cell.
pub fn toward_unexplored(e: &Episode) -> Option<Action> {
    let start = e.finger();
    let mut first: Vec<Option<Action>> = vec![None; GRID * GRID];
    let mut seen = vec![false; GRID * GRID];
    seen[start.0 + start.1 * GRID] = true;
    let mut queue = VecDeque::from([start]);
    while let Some(c) = queue.pop_front() {
        for a in Action::ALL {
            let Some(n) = neighbour(c, a) else { continue };
            let k = n.0 + n.1 * GRID;
            if seen[k] {
                continue;
            }
            seen[k] = true;
            let via = if c == start { Some(a) } else { first[c.0 + c.1 * GRID] };
            match e.cell(n.0, n.1) {
                Cell::Unexplored => return via,
                Cell::Free => {
                    first[k] = via;
                    queue.push_back(n);
                }
                Cell::Contact => {}
            }
        }
    }
    None
}

impl Explorer<Episode> for InfoGain {
    fn name(&self) -> &'static str {
        "info-gain"
    }

    /// Without a discriminator: the way to the nearest unexplored cell.
    fn act(&mut self, e: &Episode) -> Action {
        toward_unexplored(e).unwrap_or_else(|| Action::ALL[self.rng.random_range(0..4)])
    }

    fn decide(&mut self, e: &Episode, discriminator: &mut dyn Discriminator) -> Result<Decision> {
        self.act_with(e, discriminator).map(Decision::Move)
    }
}

impl InfoGain {
    /// The move whose reading is expected to leave the discriminator least unsure.
    pub fn act_with(&mut self, e: &Episode, discriminator: &mut dyn Discriminator) -> Result<Action> {
        let f = e.finger();
        let fresh: Vec<(Action, (usize, usize))> = Action::ALL
            .into_iter()
            .filter_map(|a| neighbour(f, a).map(|c| (a, c)))
            .filter(|(_, (i, j))| e.cell(*i, *j) == Cell::Unexplored)
            .collect();
        if fresh.is_empty() {
            return Ok(self.act(e));
        }
        // Two hypothetical grids per candidate: the reading is free, or contact.
        let mut grids = Vec::with_capacity(2 * fresh.len());
        for (_, (i, j)) in &fresh {
            for cell in [Cell::Free, Cell::Contact] {
                let mut g = e.grid().clone();
                g.set(*i, *j, cell);
                grids.push(g);
            }
        }
        let judged = discriminator.judge(&grids.iter().collect::<Vec<_>>())?;
        let mut best: Vec<Action> = Vec::new();
        let mut best_entropy = f64::INFINITY;
        for (k, (a, _)) in fresh.iter().enumerate() {
            let expected = 0.5 * judged[2 * k].entropy() + 0.5 * judged[2 * k + 1].entropy();
            if expected < best_entropy - 1e-9 {
                (best_entropy, best) = (expected, vec![*a]);
            } else if (expected - best_entropy).abs() <= 1e-9 {
                best.push(*a);
            }
        }
        Ok(best[self.rng.random_range(0..best.len())])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tactile::tandem::world::{Shape, StepOutcome};

    /// A 6 cm square.
    fn square() -> Shape {
        Shape::rectangle("square", 0.06, 0.06)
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
                let out: StepOutcome = e.step(x.act(&e)).unwrap();
                if had_fresh {
                    assert!(out.revealed, "seed {seed}: a fresh neighbour existed but the move revealed nothing");
                }
            }
        }
    }

    #[test]
    fn not_go_back_explores_more_than_a_random_walk() {
        let shapes = vec![square()];
        let explored = |mut x: Box<dyn Explorer<Episode>>| {
            let mut total = 0;
            for seed in 0..5 {
                let mut e = Episode::new(&shapes, 0, seed, 0.0).unwrap();
                for _ in 0..400 {
                    let a = x.act(&e);
                    e.step(a).unwrap();
                }
                total += e.explored();
            }
            total
        };
        let (walk, ngb) = (explored(Box::new(RandomWalk::new(1))), explored(Box::new(NotGoBack::new(1))));
        assert!(ngb > 2 * walk, "not-go-back {ngb} vs random walk {walk}");
    }

    #[test]
    fn the_edge_follower_traces_the_outline_and_stays_on_it() {
        let shape = square();
        for seed in 0..4 {
            let mut e = Episode::new(std::slice::from_ref(&shape), 0, seed, 0.0).unwrap();
            let mut x = EdgeFollower::new(seed);
            for _ in 0..400 {
                let a = x.act(&e);
                e.step(a).unwrap();
                let (i, j) = e.finger();
                let near = (-1i64..=1).any(|di| {
                    (-1i64..=1).any(|dj| {
                        let (x, y) = (i as i64 + di, j as i64 + dj);
                        (0..GRID as i64).contains(&x)
                            && (0..GRID as i64).contains(&y)
                            && e.cell(x as usize, y as usize) == Cell::Contact
                    })
                });
                assert!(near, "seed {seed}: the finger left the outline at {:?}", e.finger());
            }
            // One lap of a 6 cm square dilated by the finger: about 4·(6 + 3.75) cm / 5 mm ≈ 80 cells.
            let contacts = e.grid().contacts().len();
            assert!((50..=130).contains(&contacts), "seed {seed}: {contacts} contacts");
        }
    }

    fn walk(x: &mut dyn Explorer<Episode>, e: &mut Episode, steps: usize) {
        for _ in 0..steps {
            let a = x.act(e);
            e.step(a).unwrap();
        }
    }

    /// Contacts within 8 cm of the workspace centre.
    fn near_centre(e: &Episode) -> usize {
        let centre = |(i, j): &(usize, usize)| crate::tactile::tandem::world::cell_centre(*i, *j);
        e.grid().contacts().iter().filter(|c| centre(c)[0].hypot(centre(c)[1]) < 0.08).count()
    }

    #[test]
    fn after_a_lap_round_a_stray_contact_the_seeking_follower_finds_the_object() {
        // A 6 cm square at the centre and a small triangle 11 cm out: the approach sometimes
        // touches the triangle first, a lap round it reveals nothing more, and the follower must
        // go on to the square.
        let mut shape = square();
        shape.triangles.push([[0.11, 0.0], [0.12, 0.0], [0.11, 0.01]]);
        let mut blob_first = 0;
        for seed in 0..12 {
            let mut e = Episode::new(std::slice::from_ref(&shape), 0, seed, 0.0).unwrap();
            let (i, j) = e.finger();
            let centre = crate::tactile::tandem::world::cell_centre(i, j);
            if centre[0].hypot(centre[1]) > 0.09 {
                blob_first += 1;
            }
            let mut x = EdgeFollower::seeking(seed);
            walk(&mut x, &mut e, 900);
            // Contacts within 8 cm of the centre are on the square's outline (50–80 cells; a diagonal side probes one per row).
            let square_contacts = near_centre(&e);
            if square_contacts < 40 {
                let mut pic = String::new();
                for j in (0..GRID).rev() {
                    for i in 0..GRID {
                        pic.push(if (i, j) == e.finger() { '@' } else { e.cell(i, j).symbol() });
                    }
                    pic.push('\n');
                }
                eprintln!("{pic}");
            }
            assert!(square_contacts >= 40, "seed {seed}: only {square_contacts} contacts on the square");
            if centre[0].hypot(centre[1]) > 0.09 {
                // The paper's follower goes on lapping the triangle: the square stays untouched.
                let mut e = Episode::new(std::slice::from_ref(&shape), 0, seed, 0.0).unwrap();
                walk(&mut EdgeFollower::new(seed), &mut e, 900);
                assert_eq!(near_centre(&e), 0, "seed {seed}: the paper's follower left the triangle");
            }
        }
        assert!(blob_first > 0, "no seed touched the stray triangle first: the test covers nothing");
    }

    struct MoreContactIsSurer;

    impl Discriminator for MoreContactIsSurer {
        fn name(&self) -> String {
            "fake".into()
        }

        fn judge(
            &mut self,
            grids: &[&crate::tactile::tandem::world::Grid],
        ) -> Result<Vec<crate::tactile::discriminator::Judgement>> {
            Ok(grids
                .iter()
                .map(|g| {
                    let p = (0.5 + 0.05 * g.contacts().len() as f32).min(0.99);
                    crate::tactile::discriminator::Judgement::from_probabilities(vec![p, 1.0 - p])
                })
                .collect())
        }
    }

    #[test]
    fn info_gain_reveals_while_it_can_and_otherwise_heads_for_the_nearest_unexplored_cell() {
        let shapes = vec![square()];
        let mut d = MoreContactIsSurer;
        for seed in 0..3 {
            let mut e = Episode::new(&shapes, 0, seed, 0.0).unwrap();
            let mut x = InfoGain::new(seed);
            let mut revealed = 0;
            for _ in 0..300 {
                let had_fresh = Action::ALL
                    .iter()
                    .any(|a| neighbour(e.finger(), *a).is_some_and(|(i, j)| e.cell(i, j) == Cell::Unexplored));
                let a = x.act_with(&e, &mut d).unwrap();
                let out = e.step(a).unwrap();
                if had_fresh {
                    assert!(out.revealed, "seed {seed}: a fresh neighbour existed");
                }
                revealed += out.revealed as usize;
            }
            assert!(revealed > 250, "seed {seed}: the path to unexplored cells wastes moves ({revealed} of 300)");
        }
        // Boxed in by explored cells, the way out leads to an unexplored cell by the shortest path.
        let far = Shape { name: "far".into(), triangles: vec![[[0.5, 0.5], [0.501, 0.5], [0.5, 0.501]]] };
        let mut e = Episode::new(&[far], 0, 1, 0.0).unwrap();
        let a = toward_unexplored(&e).unwrap();
        assert!(neighbour(e.finger(), a).is_some_and(|(i, j)| e.cell(i, j) == Cell::Unexplored));
        for a in [Action::Up, Action::Down, Action::Down, Action::Up, Action::Left, Action::Right, Action::Right] {
            e.step(a).unwrap();
        }
        e.step(Action::Left).unwrap();
        // Every 4-neighbour has been seen: one step over free ground, then one that reveals.
        let a = toward_unexplored(&e).unwrap();
        assert!(neighbour(e.finger(), a).is_some_and(|(i, j)| e.cell(i, j) == Cell::Free));
        assert!(e.step(a).unwrap().moved);
        let b = toward_unexplored(&e).unwrap();
        assert!(e.step(b).unwrap().revealed, "two steps reach the nearest unexplored cell");
    }

    #[test]
    fn explorers_are_reproducible_for_a_seed() {
        let shapes = vec![square()];
        assert!(heuristic("teleport", 1).is_err());
        let run = |seed| {
            let mut e = Episode::new(&shapes, 0, 3, 0.0).unwrap();
            let mut x = heuristic("not-go-back", seed).unwrap();
            (0..50)
                .map(|_| {
                    let a = x.act(&e);
                    e.step(a).unwrap();
                    a
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(run(9), run(9));
        assert_ne!(run(9), run(10));
    }
}
