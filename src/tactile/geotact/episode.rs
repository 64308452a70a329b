//! One GEOTACT episode: an object buried at a pose fixed by the episode's seed, the gripper
//! started with that object somewhere ahead of one finger, a straight search until the first
//! pushing contact, then at most [`MAX_STEPS`] actions in all; a grasp ends it. The observation
//! is the thesis's: the last [`HISTORY`] steps of each finger's contact location and force (zeros
//! without a pushing contact) and the previous actions.

use super::bed::BedConfig;
use super::world::{self, Gripper, Touch, World};
use crate::tactile::tandem3d::Object3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;

pub const MAX_STEPS: usize = 100;
pub const HISTORY: usize = 10;
/// Per step: two fingers × (location 3 + force 3), and the previous action (4).
pub const STEP_FEATURES: usize = 16;
pub const OBS_LEN: usize = HISTORY * STEP_FEATURES;
/// 27 planar moves and the grasp.
pub const ACTIONS: usize = 28;
pub const GRASP: usize = 27;
/// The search gives up (the policy or heuristic takes over without a contact) after this many.
pub const SEARCH_LIMIT: usize = 20;
/// The reward's success bonus and its shaping scale (METHODS.md).
pub const SUCCESS_REWARD: f32 = 800.0;
pub const SHAPING: f32 = 20.0;

/// One action: a planar move in the gripper's frame, or the grasp.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    Move { dx: i8, dy: i8, dtheta: i8 },
    Grasp,
}

impl Action {
    pub fn from_index(i: usize) -> Action {
        if i >= GRASP {
            return Action::Grasp;
        }
        let d = |v: usize| v as i8 - 1;
        Action::Move { dx: d(i / 9), dy: d((i / 3) % 3), dtheta: d(i % 3) }
    }

    pub fn index(self) -> usize {
        match self {
            Action::Grasp => GRASP,
            Action::Move { dx, dy, dtheta } => {
                ((dx + 1) as usize) * 9 + ((dy + 1) as usize) * 3 + (dtheta + 1) as usize
            }
        }
    }

    /// The search's move: straight ahead (across the closing axis).
    pub const FORWARD: Action = Action::Move { dx: 0, dy: 1, dtheta: 0 };

    /// One letter per action in a stored episode: `a`…`z`, `A` for the moves, `G` the grasp.
    pub fn symbol(self) -> char {
        match self.index() {
            GRASP => 'G',
            26 => 'A',
            i => (b'a' + i as u8) as char,
        }
    }

    pub fn from_symbol(c: char) -> Option<Action> {
        match c {
            'G' => Some(Action::Grasp),
            'A' => Some(Action::from_index(26)),
            'a'..='z' => Some(Action::from_index(c as usize - 'a' as usize)),
            _ => None,
        }
    }

    /// The action as the observation gives it: dx, dy, dθ in {−1, 0, 1} and G in {0, 1}.
    fn features(self) -> [f32; 4] {
        match self {
            Action::Grasp => [0.0, 0.0, 0.0, 1.0],
            Action::Move { dx, dy, dtheta } => [dx as f32, dy as f32, dtheta as f32, 0.0],
        }
    }
}

/// Where an episode's object lies and where its gripper starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spec {
    pub object: usize,
    pub x: f32,
    pub y: f32,
    pub yaw: f32,
    pub start: Gripper,
    /// Whether the episode begins with the straight search (every trial's does; a start with
    /// the object already between the fingers has nothing to search for).
    pub search: bool,
}

/// The episode of `seed`: an object of `objects`, its pose in a 3 cm disc about the bin's centre,
/// and the gripper heading at random with the object 2–6 cm ahead of finger 0 or finger 1 (its
/// centre within 60 % of its half-width of that finger's line).
pub fn spec(seed: u64, objects: &[Object3]) -> Spec {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6765_6f74_6163_7400);
    let object = crate::tactile::trials::episode_object(seed, objects.len());
    let o = &objects[object];
    let r = 0.03 * rng.random_range(0.0f32..1.0).sqrt();
    let a = rng.random_range(0.0..std::f32::consts::TAU);
    let (x, y) = (r * a.cos(), r * a.sin());
    let yaw = rng.random_range(-std::f32::consts::PI..std::f32::consts::PI);
    let reach = 0.5 * o.size.x.hypot(o.size.y);
    let half_width = 0.5 * o.size.x.min(o.size.y);
    let lim = super::bed::BIN_HALF - world::FINGER_RADIUS - 0.005;
    // Headings that would start a finger outside the bin are drawn again (the first of 64
    // draws inside; the last one, whatever it is, otherwise).
    let mut start = Gripper::open(0.0, 0.0, 0.0);
    for _ in 0..64 {
        let heading = rng.random_range(-std::f32::consts::PI..std::f32::consts::PI);
        let finger = rng.random_range(0..2usize);
        let lateral = rng.random_range(-0.6..0.6) * half_width;
        let gap = rng.random_range(0.02..0.06);
        // The travel direction is the gripper's +y; the closing axis (finger 1 → 0) is +x.
        let theta = world::wrap(heading - std::f32::consts::FRAC_PI_2);
        let (ux, uy) = (theta.cos(), theta.sin());
        let (fx, fy) = (-uy, ux);
        let back = reach + world::FINGER_RADIUS + gap;
        let side = if finger == 0 { 0.5 } else { -0.5 } * world::OPEN_SPAN;
        // The chosen finger at `back` behind the object, `lateral` off its centre.
        let fxw = x - back * fx + lateral * ux;
        let fyw = y - back * fy + lateral * uy;
        start = Gripper::open(fxw - side * ux, fyw - side * uy, theta);
        if (0..2).all(|k| start.finger(k).iter().all(|c| c.abs() <= lim)) {
            break;
        }
    }
    Spec { object, x, y, yaw, start, search: true }
}

/// Observation noise (training): uniform, per element.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Noise {
    pub location_m: f32,
    pub force_n: f32,
}

impl Noise {
    pub const NONE: Noise = Noise { location_m: 0.0, force_n: 0.0 };
    /// The thesis's training noise: ±1 cm, ±0.2 N.
    pub const TRAINING: Noise = Noise { location_m: 0.01, force_n: 0.2 };
}

/// What the fingers read at one step, filtered: a finger below the threshold reads nothing.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Reading {
    pub touches: [Touch; 2],
    pub pushing: [bool; 2],
}

impl Reading {
    pub fn any(&self) -> bool {
        self.pushing[0] || self.pushing[1]
    }
}

/// An episode under way.
pub struct Episode {
    pub world: World,
    pub spec: Spec,
    /// The force filter's threshold (N).
    pub threshold: f32,
    noise: Noise,
    rng: ChaCha8Rng,
    /// Steps taken, search included.
    pub steps: usize,
    /// Every step's reading, for the monitor.
    pub readings: Vec<Reading>,
    history: VecDeque<[f32; STEP_FEATURES]>,
    pub last_action: Option<Action>,
    /// The step of the first pushing contact.
    pub first_contact: Option<usize>,
    /// Set by the grasp: whether the object came up.
    pub lifted: Option<bool>,
    distance: f32,
}

impl Episode {
    /// The episode `spec` in a bed settled as `grains` (none: the tabletop).
    pub fn new(
        config: &BedConfig,
        grains: &[[f32; 3]],
        objects: &[Object3],
        spec: Spec,
        seed: u64,
        threshold: f32,
        noise: Noise,
    ) -> Episode {
        let mut world = World::with_grains(config, grains);
        world.place_object(&objects[spec.object], spec.x, spec.y, spec.yaw);
        world.place_gripper(spec.start);
        // The grains displaced by the object and the fingers flow back.
        world.settle(if grains.is_empty() { 0.05 } else { 0.3 });
        let mut e = Episode {
            world,
            spec,
            threshold,
            noise,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x6e6f_6973_6500),
            steps: 0,
            readings: Vec::new(),
            history: VecDeque::with_capacity(HISTORY),
            last_action: None,
            first_contact: None,
            lifted: None,
            distance: 0.0,
        };
        e.distance = e.distance_to_object();
        e
    }

    pub fn finished(&self) -> bool {
        self.lifted.is_some() || self.steps >= MAX_STEPS
    }

    /// The gripper centre's planar distance to the object's.
    pub fn distance_to_object(&self) -> f32 {
        let (p, _) = self.world.object_pose().expect("an episode has its object");
        (p[0] - self.world.gripper.x).hypot(p[1] - self.world.gripper.y)
    }

    /// Whether the search is still on (no pushing contact yet, within its limit).
    pub fn searching(&self) -> bool {
        self.spec.search && self.first_contact.is_none() && self.steps < SEARCH_LIMIT
    }

    /// Takes `action`; returns the reward (METHODS.md's shaping, and the bonus on a lift). A
    /// move that would take a finger out of the bin leaves the gripper where it is.
    pub fn step(&mut self, action: Action) -> f32 {
        if self.finished() {
            return 0.0;
        }
        self.steps += 1;
        self.last_action = Some(action);
        let reading = match action {
            Action::Grasp => {
                let lifted = self.world.grasp();
                self.lifted = Some(lifted);
                Reading::default()
            }
            Action::Move { dx, dy, dtheta } => {
                let to = self.world.gripper.moved(dx, dy, dtheta);
                let to = if self.world.inside(&to) { to } else { self.world.gripper };
                let touches = self.world.drive(to, world::MOVE_S);
                // The force filter judges the force as it is; what a pushing finger reads then
                // carries the sensor's noise, for the policy and the heuristics alike.
                let pushing = touches.map(|t| t.magnitude() > self.threshold);
                let touches = [0, 1].map(|k| if pushing[k] { self.noisy(touches[k]) } else { touches[k] });
                Reading { touches, pushing }
            }
        };
        if reading.any() && self.first_contact.is_none() {
            self.first_contact = Some(self.steps);
        }
        self.readings.push(reading);
        self.push_history(&reading, action);
        let d = self.distance_to_object();
        let mut reward = SHAPING * (1.0 / (d + 0.1) - 1.0 / (self.distance + 0.1));
        self.distance = d;
        if self.lifted == Some(true) {
            reward += SUCCESS_REWARD;
        }
        reward
    }

    /// A pushing finger's reading with the sensor's noise: uniform, per element of the location
    /// and the force in the gripper's frame (the observation's), as the thesis's training noise.
    fn noisy(&mut self, t: Touch) -> Touch {
        let (ln, fnz) = (self.noise.location_m, self.noise.force_n);
        if ln <= 0.0 && fnz <= 0.0 {
            return t;
        }
        let g = self.world.gripper;
        let mut jitter = |s: f32| if s > 0.0 { self.rng.random_range(-s..s) } else { 0.0 };
        let (lx, ly, lz) = (jitter(ln), jitter(ln), jitter(ln));
        let (fx, fy, fz) = (jitter(fnz), jitter(fnz), jitter(fnz));
        let dl = g.to_world([lx, ly]);
        let df = g.to_world([fx, fy]);
        Touch {
            location: [t.location[0] + dl[0], t.location[1] + dl[1], t.location[2] + lz],
            force: [t.force[0] + df[0], t.force[1] + df[1], t.force[2] + fz],
        }
    }

    fn push_history(&mut self, r: &Reading, action: Action) {
        let g = self.world.gripper;
        let mut f = [0.0f32; STEP_FEATURES];
        for k in 0..2 {
            if !r.pushing[k] {
                continue;
            }
            let t = &r.touches[k];
            let loc = g.to_local([t.location[0] - g.x, t.location[1] - g.y]);
            let force = g.to_local([t.force[0], t.force[1]]);
            // Locations in decimetres and forces in tens of newtons: inputs of order one.
            let vals = [
                loc[0] * 10.0,
                loc[1] * 10.0,
                t.location[2] * 10.0,
                force[0] / 10.0,
                force[1] / 10.0,
                t.force[2] / 10.0,
            ];
            f[6 * k..6 * k + 6].copy_from_slice(&vals);
        }
        f[12..16].copy_from_slice(&action.features());
        if self.history.len() == HISTORY {
            self.history.pop_front();
        }
        self.history.push_back(f);
    }

    /// The policy's input: the history, oldest first, zero-padded at the front.
    pub fn observation(&self) -> Vec<f32> {
        let mut out = vec![0.0f32; OBS_LEN];
        let pad = HISTORY - self.history.len();
        for (i, h) in self.history.iter().enumerate() {
            out[(pad + i) * STEP_FEATURES..(pad + i + 1) * STEP_FEATURES].copy_from_slice(h);
        }
        out
    }

    /// The latest reading with a pushing contact, and how many steps in a row (up to now) had one.
    /// How many of the latest readings in a row finger `finger` pushed in.
    pub fn pushing_streak(&self, finger: usize) -> usize {
        self.readings.iter().rev().take_while(|r| r.pushing[finger]).count()
    }

    pub fn last_reading(&self) -> Option<&Reading> {
        self.readings.last()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tactile::geotact::heuristics::{AlignToGrasp, Heuristic};

    #[test]
    fn every_action_has_one_symbol_and_one_index() {
        for i in 0..ACTIONS {
            let a = Action::from_index(i);
            assert_eq!(a.index(), i);
            assert_eq!(Action::from_symbol(a.symbol()), Some(a), "{i}");
        }
        assert_eq!(Action::FORWARD.index(), 16);
        assert_eq!(Action::from_symbol('G'), Some(Action::Grasp));
        assert_eq!(Action::from_symbol('?'), None);
    }

    #[test]
    fn an_episodes_start_puts_the_object_ahead_of_a_finger_inside_the_bin() {
        let objects = crate::tactile::geotact::objects::set();
        let bin = super::super::bed::BIN_HALF - world::FINGER_RADIUS;
        let mut seen = std::collections::HashSet::new();
        for seed in 0..300 {
            let s = spec(seed, &objects);
            assert_eq!(s, spec(seed, &objects), "fixed by the seed");
            assert!(s.x.hypot(s.y) <= 0.03);
            seen.insert(s.object);
            let g = s.start;
            for k in 0..2 {
                let f = g.finger(k);
                assert!(f[0].abs() < bin && f[1].abs() < bin, "seed {seed}: finger {k} at {f:?}");
            }
            // Ahead (the gripper's +y) of one finger, within 60 % of the half-width of its line.
            let rel = |k: usize| g.to_local([s.x - g.finger(k)[0], s.y - g.finger(k)[1]]);
            let half = 0.5 * objects[s.object].size.x.min(objects[s.object].size.y);
            assert!((0..2).any(|k| rel(k)[1] > 0.0 && rel(k)[0].abs() <= 0.6 * half + 1e-4), "seed {seed}: {s:?}");
        }
        assert_eq!(seen.len(), objects.len(), "every object comes up");
    }

    fn tabletop_episode(seed: u64, objects: &[Object3]) -> Episode {
        Episode::new(&BedConfig::tabletop(), &[], objects, spec(seed, objects), seed, 0.02, Noise::NONE)
    }

    #[test]
    fn an_episode_is_reproducible_from_its_seed_and_observes_only_pushing_contacts() {
        let objects = crate::tactile::geotact::objects::set();
        let play = |seed: u64| {
            let mut e = tabletop_episode(seed, &objects);
            assert!(e.observation().iter().all(|v| *v == 0.0), "nothing seen before the first step");
            let mut h = AlignToGrasp::a2g();
            let mut moves = String::new();
            let mut reward = 0.0;
            while !e.finished() {
                let a = h.decide(&e);
                moves.push(a.symbol());
                reward += e.step(a);
                if e.first_contact == Some(e.steps) {
                    let o = e.observation();
                    let last = &o[OBS_LEN - STEP_FEATURES..];
                    let touching = e.last_reading().unwrap().pushing;
                    for k in 0..2 {
                        let seen = last[6 * k..6 * k + 6].iter().any(|v| *v != 0.0);
                        assert_eq!(seen, touching[k], "finger {k} is observed only while it pushes");
                    }
                    assert_eq!(&last[12..16], &[0.0, 1.0, 0.0, 0.0], "the search's forward move");
                }
            }
            (moves, e.lifted, reward, e.world.object_pose().unwrap())
        };
        let a = play(5);
        assert_eq!(a, play(5), "same seed, same episode");
        assert!(a.0.ends_with('G') && a.1.is_some());
        // A lift is worth the bonus, a failure only the shaping.
        assert_eq!(a.2 > SUCCESS_REWARD * 0.5, a.1 == Some(true), "{a:?}");
        assert_ne!(play(6).3, a.3, "another seed, another episode");
    }

    #[test]
    fn a_move_out_of_the_bin_leaves_the_gripper_where_it_is() {
        let objects = crate::tactile::geotact::objects::set();
        let mut e = tabletop_episode(1, &objects);
        let g = Gripper::open(0.0, 0.0, 0.0);
        e.world.place_gripper(Gripper { x: e.world.config.bin_half - world::OPEN_SPAN / 2.0 - 0.015, ..g });
        let before = e.world.gripper;
        e.step(Action::Move { dx: 1, dy: 0, dtheta: 0 });
        assert_eq!(e.world.gripper, before);
        assert_eq!(e.steps, 1, "it still counts as a step");
        e.step(Action::Move { dx: -1, dy: 0, dtheta: 0 });
        assert!(e.world.gripper.x < before.x);
    }
}
