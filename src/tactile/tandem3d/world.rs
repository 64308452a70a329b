//! TANDEM3D's world (METHODS.md): one object upright on a table, at an unknown position within
//! 30 × 30 cm, an unknown yaw and a table height varied ±2 cm; a floating tactile finger that
//! moves ±1 cm along x, y, z (world axes) or turns ±15° about its own roll, pitch and yaw axes
//! (about its tip). A move is swept against the object (conservative advancement on exact
//! distances, `gap.rs`, for moves and turns alike) and stops at the first touch, which reads the
//! contact's position and the surface's normal. As the thesis's code places it, the object always
//! covers the area's centre at the height the approach runs at. The thesis's sensor noise: a
//! reading without a touch is a false contact with probability p, placed anywhere on the finger's
//! surface (a touch is never missed), and every contact's position is blurred, from a stream of
//! its own per episode, so every method meets the same noise.
//!
//! As the thesis's code bounds it, the finger's tip stays within the area (30 × 30 cm) and up to
//! 30 cm above the table. Ours, where the thesis is silent: the finger is a capsule of 1 cm radius
//! and 8 cm length with its sensing tip at the pose; it stays above the table, pointing no lower
//! than the horizon; a touch is a gap under 0.5 mm, and a stopped move rests that much further
//! back.

use super::gap;
use super::objects::Object3;
use anyhow::{Result, bail};
use parry3d::math::{Pose, Rot3, Vec3};
use parry3d::shape::Segment;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Half the side of the area an object's centre is placed in.
pub const AREA_HALF_M: f32 = 0.15;
/// The table height varies by up to this much either way.
pub const TABLE_JITTER_M: f32 = 0.02;
/// The finger's tip stays within this of the area's centre along x and y: the area itself, as
/// the thesis's workspace is.
pub const REACH_HALF_M: f32 = AREA_HALF_M;
/// …and at most this high above the nominal table (the thesis's 30 cm).
pub const REACH_TOP_M: f32 = 0.30;
pub const FINGER_RADIUS_M: f32 = 0.01;
pub const FINGER_LENGTH_M: f32 = 0.08;
pub const STEP_M: f32 = 0.01;
pub const TURN_RAD: f32 = 15.0 * std::f32::consts::PI / 180.0;
/// Closer than this is a touch (the sensor's threshold, ours).
pub const TOUCH_M: f32 = 0.0005;
/// Gaps past this are not computed exactly (a lower bound serves the advancement).
const NEAR_M: f32 = 0.03;
/// Steps of conservative advancement one move may take past the fewest a graze needs (a
/// head-on move takes two or three).
const SPARE_ADVANCES: usize = 4;

/// The twelve actions: a move along a world axis or a turn about one of the finger's own axes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Action3 {
    Move { axis: usize, positive: bool },
    Turn { axis: usize, positive: bool },
}

impl Action3 {
    pub const COUNT: usize = 12;

    /// Actions 0–5 move (+x, −x, +y, −y, +z, −z), 6–11 turn (+roll, −roll, +pitch, …).
    pub fn from_index(k: usize) -> Action3 {
        let (axis, positive) = ((k % 6) / 2, k.is_multiple_of(2));
        if k < 6 { Action3::Move { axis, positive } } else { Action3::Turn { axis, positive } }
    }

    pub fn index(self) -> usize {
        match self {
            Action3::Move { axis, positive } => axis * 2 + usize::from(!positive),
            Action3::Turn { axis, positive } => 6 + axis * 2 + usize::from(!positive),
        }
    }

    pub fn all() -> impl Iterator<Item = Action3> {
        (0..Self::COUNT).map(Action3::from_index)
    }

    fn unit(axis: usize, positive: bool) -> Vec3 {
        let mut v = Vec3::ZERO;
        v[axis] = if positive { 1.0 } else { -1.0 };
        v
    }
}

/// A contact as the sensor reads it (world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    pub point: Vec3,
    /// Outward from the touched surface.
    pub normal: Vec3,
}

/// What one action brought.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reading3 {
    /// The move went its whole way and felt nothing.
    Free,
    /// The move stopped at a touch (or the sensor says so).
    Contact(Contact),
    /// The move would leave the reach or point the finger below the horizon: not made.
    Wall,
}

/// The placed object and the table, fixed for an episode.
pub struct Scene {
    pub object: usize,
    pub pose: Pose,
    /// The table's height (the object rests on it).
    pub table_z: f32,
    /// The height the approach runs at: the object covers the area's centre there.
    pub approach_z: f32,
}

/// Points of the object's cross-section tried before its largest part's centre is taken.
const PLACEMENT_TRIES: usize = 1000;

impl Scene {
    /// Object `object` of `objects` placed for episode `seed`: at any yaw, on a table height
    /// ±2 cm, anywhere in the area such that it covers the area's centre at the approach height,
    /// as the thesis's code places it (`sample_polygon_position` draws positions again until the
    /// object is over the centre the approach passes through): so the approach always finds it.
    /// Drawing a point of the object's cross-section and putting it on the centre is the same
    /// uniform draw without the rejections.
    pub fn place(objects: &[Object3], object: usize, seed: u64) -> Scene {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let yaw = rng.random_range(0.0..std::f32::consts::TAU);
        let table_z = rng.random_range(-TABLE_JITTER_M..=TABLE_JITTER_M);
        let rotation = Rot3::from_rotation_z(yaw);
        let Some(o) = objects.get(object) else {
            // World3::new refuses it; the scene only has to exist.
            return Scene {
                object,
                pose: Pose::from_translation(Vec3::new(0.0, 0.0, table_z)),
                table_z,
                approach_z: table_z,
            };
        };
        // Low on the object (a third of its height, at most 3 cm), where every shape is solid,
        // and high enough that the finger clears the table.
        let lift = (o.height() / 3.0).clamp(FINGER_RADIUS_M + 0.003, 0.03);
        let aabb = o.aabb();
        let covered = (0..PLACEMENT_TRIES)
            .map(|_| {
                Vec3::new(
                    rng.random_range(aabb.mins.x..=aabb.maxs.x),
                    rng.random_range(aabb.mins.y..=aabb.maxs.y),
                    lift,
                )
            })
            .find(|local| o.contains(*local) && (rotation * local.with_z(0.0)).abs().max_element() <= AREA_HALF_M);
        // Never met by the shipped objects (a test places each 200 times): the centre of the
        // largest part's vertices is inside that part.
        let local = covered.unwrap_or_else(|| o.largest_part_centre());
        let approach_z = table_z + local.z;
        let pose = Pose::from_parts(Vec3::new(0.0, 0.0, table_z) - rotation * local.with_z(0.0), rotation);
        Scene { object, pose, table_z, approach_z }
    }
}

/// The sensor's noise: false contacts and localisation blur.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Noise3 {
    /// Probability that a reading without a touch reads a contact.
    pub false_contact: f64,
    /// Standard deviation of a contact's position error, per axis (metres).
    pub blur_m: f32,
}

impl Noise3 {
    /// The real sensor's (METHODS.md): 0.1 % and 2 mm.
    pub const REAL: Noise3 = Noise3 { false_contact: 0.001, blur_m: 0.002 };
    /// The low setting: 0.025 % and 0.5 mm.
    pub const LOW: Noise3 = Noise3 { false_contact: 0.00025, blur_m: 0.0005 };
    pub const NONE: Noise3 = Noise3 { false_contact: 0.0, blur_m: 0.0 };

    /// The noise a run at false-contact probability `rate` meets: the thesis pairs 0.1 % with
    /// 2 mm of localisation noise and 0.025 % with 0.5 mm; nearer the higher, the real sensor's.
    pub fn of_rate(rate: f64) -> Noise3 {
        match rate {
            f if f <= 0.0 => Noise3::NONE,
            f if f >= 0.0006 => Noise3 { false_contact: f, blur_m: Noise3::REAL.blur_m },
            f => Noise3 { false_contact: f, blur_m: Noise3::LOW.blur_m },
        }
    }

    pub fn check(&self) -> Result<()> {
        if !(0.0..=1.0).contains(&self.false_contact) {
            bail!("noise {}: a false-contact probability is within 0–1", self.false_contact);
        }
        if !(self.blur_m.is_finite() && (0.0..=0.05).contains(&self.blur_m)) {
            bail!("localisation noise {} m: within 0–5 cm", self.blur_m);
        }
        Ok(())
    }
}

/// The simulated world of one episode: the scene, the finger and the noise stream.
pub struct World3 {
    pub scene: Scene,
    surface: std::sync::Arc<parry3d::shape::TriMesh>,
    /// The finger's axis: the capsule is this segment grown by [`FINGER_RADIUS_M`].
    finger_axis: Segment,
    /// The finger's tip pose: its position is the sensing tip's centre, its z axis runs up the
    /// finger's body.
    pub finger: Pose,
    /// The object's bounding sphere (world): a move that cannot reach it needs no exact query.
    bound: (Vec3, f32),
    noise: Noise3,
    noise_rng: ChaCha8Rng,
}

impl World3 {
    pub fn new(objects: &[Object3], scene: Scene, finger: Pose, noise: Noise3, seed: u64) -> Result<World3> {
        noise.check()?;
        let Some(object) = objects.get(scene.object) else {
            bail!("object {} of {}", scene.object, objects.len());
        };
        let surface = object.surface.clone();
        let sphere = surface.local_bounding_sphere();
        let bound = (scene.pose.transform_point(sphere.center()), sphere.radius());
        Ok(World3 {
            bound,
            scene,
            surface,
            finger_axis: Segment::new(Vec3::ZERO, Vec3::new(0.0, 0.0, FINGER_LENGTH_M)),
            finger,
            noise,
            // The noise has its own stream, so placement draws never shift it.
            noise_rng: ChaCha8Rng::seed_from_u64(seed ^ 0x6e6f_6973_6533_6400),
        })
    }

    /// Whether `pose` keeps the finger within reach and pointing no lower than the horizon.
    pub fn reachable(&self, pose: &Pose) -> bool {
        let tip = pose.translation;
        let up = pose.rotation * Vec3::Z;
        tip.x.abs() <= REACH_HALF_M
            && tip.y.abs() <= REACH_HALF_M
            && tip.z >= self.scene.table_z + FINGER_RADIUS_M + 0.002
            && tip.z <= REACH_TOP_M
            && up.z >= -1e-4
    }

    /// Makes `action` and reads the sensor.
    pub fn step(&mut self, action: Action3) -> Reading3 {
        match action {
            Action3::Move { axis, positive } => self.translate(Action3::unit(axis, positive) * STEP_M),
            Action3::Turn { axis, positive } => {
                // About the finger's own axis, through its tip.
                let axis = self.finger.rotation * Action3::unit(axis, positive);
                self.turn(axis * TURN_RAD)
            }
        }
    }

    /// Moves the finger by `delta` (world), stopping at a touch. The approach uses it too.
    pub fn translate(&mut self, delta: Vec3) -> Reading3 {
        let start = self.finger;
        let target = Pose::from_parts(start.translation + delta, start.rotation);
        if !self.reachable(&target) {
            return Reading3::Wall;
        }
        let at = |t: f32| Pose::from_parts(start.translation + delta * t, start.rotation);
        if self.out_of_reach(delta.length()) {
            self.finger = target;
            return self.sense(None);
        }
        // Not parry's linear cast: it misses some touches of a tilted capsule on a compound
        // (a test below found one); advancement on exact distances never does.
        self.sweep(at, delta.length())
    }

    /// Whether no point of the finger, moving at most `sweep`, can come within a touch of the
    /// object's bounding sphere.
    fn out_of_reach(&self, sweep: f32) -> bool {
        let centre = self.finger.transform_point(Vec3::new(0.0, 0.0, FINGER_LENGTH_M / 2.0));
        let finger_radius = FINGER_LENGTH_M / 2.0 + FINGER_RADIUS_M;
        (centre - self.bound.0).length() - finger_radius - self.bound.1 > sweep + TOUCH_M
    }

    /// Turns the finger about its tip by `rotation` (an axis scaled by the angle, world frame).
    fn turn(&mut self, rotation: Vec3) -> Reading3 {
        let start = self.finger;
        let target = Pose::from_parts(start.translation, Rot3::from_scaled_axis(rotation) * start.rotation);
        if !self.reachable(&target) {
            return Reading3::Wall;
        }
        let at = |t: f32| Pose::from_parts(start.translation, Rot3::from_scaled_axis(rotation * t) * start.rotation);
        // No point of the finger is farther than its length and radius from the tip it turns about.
        let sweep = rotation.length() * (FINGER_LENGTH_M + FINGER_RADIUS_M);
        if self.out_of_reach(sweep) {
            self.finger = target;
            return self.sense(None);
        }
        self.sweep(at, sweep)
    }

    /// Conservative advancement along the motion `at` (t from 0 to 1), in which no point of the
    /// finger travels farther than `sweep`: each step goes as far as the distance to the object
    /// allows, so the finger never passes into or through it. A touch is a distance under
    /// [`TOUCH_M`]; the finger then rests [`TOUCH_M`] further back along the motion.
    fn sweep(&mut self, at: impl Fn(f32) -> Pose, sweep: f32) -> Reading3 {
        let mut t = 0.0f32;
        // Resting against the surface and moving off it: the first small step is free.
        let probe = TOUCH_M / sweep;
        if t == 0.0
            && self.distance_at(&at(0.0)) <= TOUCH_M
            && self.distance_at(&at(probe)) > self.distance_at(&at(0.0))
        {
            t = probe;
        }
        // Each step covers at least half a touch of the sweep: the move always gets to its end.
        let most = (sweep / (TOUCH_M * 0.5)).ceil() as usize + SPARE_ADVANCES;
        for _ in 0..most {
            let pose = at(t);
            let d = self.distance_at(&pose);
            if d <= TOUCH_M {
                let contact = self.contact_at(&pose);
                self.finger = at((t - TOUCH_M / sweep).max(0.0));
                return self.sense(contact);
            }
            let step = (d - TOUCH_M * 0.5) / sweep;
            if t + step >= 1.0 {
                self.finger = at(1.0);
                return self.sense(None);
            }
            t += step;
        }
        // A long graze along a surface: the finger stops where it got to, beside it.
        self.finger = at(t);
        self.sense(None)
    }

    /// The gap between the finger and the object (negative inside, down to minus the radius), or
    /// a lower bound of it where nothing is within [`NEAR_M`]: the capsule is its axis grown by
    /// the radius, the axis's distance exact (`gap.rs`).
    fn distance_at(&self, pose: &Pose) -> f32 {
        self.nearest(pose, NEAR_M).map_or(NEAR_M, |n| n.gap) - FINGER_RADIUS_M
    }

    /// The closest pair between the finger's axis and the object within `within` (object frame).
    fn nearest(&self, pose: &Pose, within: f32) -> Option<gap::Nearest> {
        let to_object = self.scene.pose.inverse() * *pose;
        let (a, b) = (to_object * self.finger_axis.a, to_object * self.finger_axis.b);
        gap::nearest(&self.surface, a, b, within)
    }

    /// The touch's point on the object and the surface's outward normal there (world).
    fn contact_at(&self, pose: &Pose) -> Option<Contact> {
        let n = self.nearest(pose, FINGER_RADIUS_M + TOUCH_M * 2.0)?;
        Some(Contact { point: self.scene.pose * n.on_surface, normal: self.scene.pose.rotation * n.normal })
    }

    /// The sensor's reading of what happened: a touch as it is, or, where nothing was touched, a
    /// false contact now and then somewhere on the finger's surface.
    fn sense(&mut self, truth: Option<Contact>) -> Reading3 {
        let reading = match truth {
            Some(c) => Some(c),
            None if self.noise.false_contact > 0.0 && self.noise_rng.random_bool(self.noise.false_contact) => {
                Some(self.false_contact())
            }
            None => None,
        };
        match reading {
            None => Reading3::Free,
            Some(mut c) => {
                if self.noise.blur_m > 0.0 {
                    let rng = &mut self.noise_rng;
                    let [a, b] = crate::stats::normal_pair(rng);
                    let d = Vec3::new(a as f32, b as f32, crate::stats::standard_normal(rng) as f32);
                    c.point += d * self.noise.blur_m;
                }
                Reading3::Contact(c)
            }
        }
    }

    /// A contact at a point drawn uniformly over the finger's sensing surface, the capsule's side
    /// and its tip's half sphere (the other end is the mount), its normal into the finger as a
    /// touch's would be (ours: the thesis says only "anywhere on the finger's surface").
    fn false_contact(&mut self) -> Contact {
        let (r, l) = (FINGER_RADIUS_M, FINGER_LENGTH_M);
        let side = l / (l + r);
        let rng = &mut self.noise_rng;
        let outward = if rng.random_bool(side as f64) {
            let theta = rng.random_range(0.0..std::f32::consts::TAU);
            let (s, c) = theta.sin_cos();
            (Vec3::new(r * c, r * s, rng.random_range(0.0..l)), Vec3::new(c, s, 0.0))
        } else {
            let [a, b] = crate::stats::normal_pair(rng);
            let d = Vec3::new(a as f32, b as f32, -(crate::stats::standard_normal(rng) as f32).abs());
            let n = if d.length() > 1e-6 { d.normalize() } else { Vec3::NEG_Z };
            (n * r, n)
        };
        let (at, n) = outward;
        Contact { point: self.finger.transform_point(at), normal: -(self.finger.rotation * n) }
    }

    /// The exact distance from the finger to the object (tests and the monitor).
    pub fn clearance(&self) -> f32 {
        self.nearest(&self.finger, f32::INFINITY).map_or(f32::INFINITY, |n| n.gap) - FINGER_RADIUS_M
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn can_world(x: f32, noise: Noise3) -> World3 {
        let objects = Object3::paper_set();
        let k = objects.iter().position(|o| o.name == "TomatoSoupCan").unwrap();
        let scene =
            Scene { object: k, pose: Pose::from_translation(Vec3::new(x, 0.0, 0.0)), table_z: 0.0, approach_z: 0.04 };
        // The finger upright, its tip 4 cm above the table, 15 cm to the can's left.
        let finger = Pose::from_translation(Vec3::new(x - 0.15, 0.0, 0.04));
        World3::new(&objects, scene, finger, noise, 7).unwrap()
    }

    #[test]
    fn the_twelve_actions_round_trip_through_their_indices() {
        for k in 0..Action3::COUNT {
            assert_eq!(Action3::from_index(k).index(), k);
        }
        assert_eq!(Action3::all().filter(|a| matches!(a, Action3::Turn { .. })).count(), 6);
    }

    #[test]
    fn a_move_stops_at_the_surface_and_reads_its_position_and_normal() {
        let mut w = can_world(0.0, Noise3::NONE);
        let radius = Object3::paper_set().iter().find(|o| o.name == "TomatoSoupCan").unwrap().size.x / 2.0;
        let mut steps = 0;
        let contact = loop {
            steps += 1;
            assert!(steps < 30, "never touched");
            match w.step(Action3::Move { axis: 0, positive: true }) {
                Reading3::Free => {}
                Reading3::Contact(c) => break c,
                Reading3::Wall => panic!("walled"),
            }
        };
        // The can's side faces the finger: the contact is on it, the normal points back at -x.
        assert!((contact.point.x + radius).abs() < 0.006, "{contact:?} radius {radius}");
        assert!(contact.normal.x < -0.9, "{contact:?}");
        // The finger rests beside the surface, never in it.
        let gap = w.clearance();
        assert!(gap > 0.0 && gap < 0.0015, "clearance {gap}");
        // Moving on into the can goes nowhere; moving back is free.
        let before = w.finger.translation;
        assert!(matches!(w.step(Action3::Move { axis: 0, positive: true }), Reading3::Contact(_)));
        assert!((w.finger.translation - before).length() < 0.0015);
        assert_eq!(w.step(Action3::Move { axis: 0, positive: false }), Reading3::Free);
    }

    #[test]
    fn a_turn_is_swept_and_the_finger_never_leaves_its_reach() {
        let mut w = can_world(0.0, Noise3::NONE);
        // Down to the table's limit: further down is a wall, not a move through the table.
        let mut walls = 0;
        for _ in 0..10 {
            if w.step(Action3::Move { axis: 2, positive: false }) == Reading3::Wall {
                walls += 1;
            }
        }
        assert!(walls > 0 && w.finger.translation.z >= FINGER_RADIUS_M);
        // Tilting the finger's body towards the can: it sweeps into it at some turn and stops.
        let mut w = can_world(0.0, Noise3::NONE);
        for _ in 0..11 {
            w.step(Action3::Move { axis: 0, positive: true });
        }
        let mut touched = false;
        for _ in 0..6 {
            // +pitch turns the body (local +z) towards +x.
            if let Reading3::Contact(c) = w.step(Action3::Turn { axis: 1, positive: true }) {
                touched = true;
                assert!(c.point.z > 0.04, "the body touched above the tip: {c:?}");
                break;
            }
        }
        assert!(touched, "the turn swept through the can");
        assert!(w.clearance() > 0.0);
        // Pointing below the horizon is refused.
        let mut w = can_world(0.0, Noise3::NONE);
        let mut refused = false;
        for _ in 0..8 {
            refused |= w.step(Action3::Turn { axis: 0, positive: true }) == Reading3::Wall;
        }
        assert!(refused && (w.finger.rotation * Vec3::Z).z >= -1e-3);
    }

    #[test]
    fn false_contacts_lie_on_the_finger_from_their_own_stream_and_a_touch_is_never_missed() {
        let noise = Noise3 { false_contact: 0.2, blur_m: 0.0 };
        let mut w = can_world(0.3, noise);
        let (mut on_side, mut on_tip) = (0, 0);
        for k in 0..400 {
            let a = Action3::Move { axis: 1, positive: k % 2 == 0 };
            // Far from the can (it sits out of reach): every contact is a false one.
            if let Reading3::Contact(c) = w.step(a) {
                // On the capsule's surface, its normal into the finger.
                let local = w.finger.inverse().transform_point(c.point);
                let axis = Vec3::new(0.0, 0.0, local.z.clamp(0.0, FINGER_LENGTH_M));
                assert!(((local - axis).length() - FINGER_RADIUS_M).abs() < 1e-5, "{local:?}");
                let inward = w.finger.rotation.inverse() * c.normal;
                assert!(inward.dot((local - axis).normalize()) < -0.999, "{inward:?} at {local:?}");
                assert!(local.z < FINGER_LENGTH_M, "never on the mount");
                if local.z > 0.0 { on_side += 1 } else { on_tip += 1 }
            }
        }
        assert!((50..110).contains(&(on_side + on_tip)), "{on_side} + {on_tip} false contacts of 400 at p = 0.2");
        // Spread by area: the side is eight times the tip's half sphere.
        assert!(on_tip > 0 && on_side > 4 * on_tip, "{on_side} on the side, {on_tip} on the tip");
        // At a false-contact rate of 1 every free reading is a contact, and every touch still reads
        // as the noise-free world's: the noise adds contacts, it takes none away.
        let (mut noisy, mut clean) =
            (can_world(0.0, Noise3 { false_contact: 1.0, blur_m: 0.0 }), can_world(0.0, Noise3::NONE));
        let mut touches = 0;
        for _ in 0..30 {
            let a = Action3::Move { axis: 0, positive: true };
            match (noisy.step(a), clean.step(a)) {
                (n, Reading3::Contact(c)) => {
                    touches += 1;
                    assert_eq!(n, Reading3::Contact(c));
                }
                (Reading3::Contact(_), Reading3::Free) => {}
                (n, c) => assert_eq!(n, c),
            }
            assert_eq!(noisy.finger, clean.finger);
        }
        assert!(touches > 0, "the finger reached the can");
        // The same seed, the same noise.
        let mut a = can_world(0.3, noise);
        let mut b = can_world(0.3, noise);
        for _ in 0..50 {
            assert_eq!(
                a.step(Action3::Move { axis: 1, positive: true }),
                b.step(Action3::Move { axis: 1, positive: true })
            );
        }
        assert!(
            World3::new(
                &Object3::paper_set(),
                Scene::place(&Object3::paper_set(), 0, 1),
                Pose::IDENTITY,
                Noise3 { false_contact: 2.0, blur_m: 0.0 },
                1
            )
            .is_err()
        );
    }

    #[test]
    fn scenes_follow_their_seed_within_the_area() {
        let objects = Object3::paper_set();
        let mut off_centre = 0;
        for seed in 0..200 {
            let k = (seed % 10) as usize;
            let s = Scene::place(&objects, k, seed);
            assert!(s.pose.translation.x.abs() <= AREA_HALF_M && s.pose.translation.y.abs() <= AREA_HALF_M);
            assert!(s.table_z.abs() <= TABLE_JITTER_M && s.pose.translation.z == s.table_z);
            assert_eq!(Scene::place(&objects, k, seed).pose, s.pose);
            // Always over the area's centre at the approach height, though placed anywhere.
            let centre = s.pose.inverse_transform_point(Vec3::new(0.0, 0.0, s.approach_z));
            assert!(objects[k].contains(centre), "{} seed {seed}", objects[k].name);
            off_centre += usize::from(s.pose.translation.truncate().length() > 0.02);
        }
        assert!(off_centre > 50, "positions vary: {off_centre} of 200 more than 2 cm off the centre");
        assert_ne!(Scene::place(&objects, 3, 1).pose, Scene::place(&objects, 3, 2).pose);
    }

    #[test]
    fn the_fingers_gap_is_the_least_of_balls_along_its_axis() {
        let objects = Object3::paper_set();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let ball = parry3d::shape::Ball::new(FINGER_RADIUS_M);
        let mut near = 0;
        for k in 0..objects.len() {
            let world =
                World3::new(&objects, Scene::place(&objects, k, k as u64), Pose::IDENTITY, Noise3::NONE, 1).unwrap();
            for _ in 0..60 {
                let centre = world.scene.pose.translation;
                let offset =
                    Vec3::new(rng.random_range(-0.1..0.1), rng.random_range(-0.1..0.1), rng.random_range(0.0..0.15));
                let axis =
                    Vec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(0.0..1.0));
                let pose =
                    Pose::from_parts(centre + offset, Rot3::from_rotation_arc(Vec3::Z, axis.normalize_or(Vec3::Z)));
                // Balls 1 mm apart along the axis (their union is the capsule to within 0.02 mm),
                // each a point's projection on the triangles: another query than the segment's.
                let balls = (0..=80)
                    .map(|j| {
                        let at = pose * Pose::from_translation(Vec3::new(0.0, 0.0, FINGER_LENGTH_M * j as f32 / 80.0));
                        parry3d::query::distance(&at, &ball, &world.scene.pose, &*world.surface).unwrap()
                    })
                    .fold(f32::INFINITY, f32::min);
                let gap = world.nearest(&pose, f32::INFINITY).unwrap().gap - FINGER_RADIUS_M;
                // What the advancement uses: exact near the object, never more than the gap.
                let bound = world.distance_at(&pose);
                assert!(bound <= gap && (gap > NEAR_M - FINGER_RADIUS_M || bound == gap), "{bound} for {gap}");
                if gap > 0.0 && balls < 0.03 {
                    near += 1;
                    assert!((gap - balls).abs() < 1e-4, "{}: gap {gap} against balls {balls}", objects[k].name);
                }
            }
        }
        assert!(near > 100, "{near} poses near an object");
    }
}
