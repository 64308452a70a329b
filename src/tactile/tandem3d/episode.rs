//! One TANDEM3D episode: the finger brought from a corner of its reach through the area's centre
//! until its first touch (as TANDEM's approach: not counted as actions), then the explorer's
//! actions, each adding what the sensor read to the contact cloud the discriminator sees.

use super::objects::Object3;
use super::world::{Action3, Contact, FINGER_RADIUS_M, Noise3, REACH_HALF_M, Reading3, STEP_M, Scene, World3};
use anyhow::Result;
use parry3d::math::{Pose, Vec3};
use std::collections::HashSet;

/// An episode ends unjudged after this many actions (TANDEM's limit).
pub const MAX_ACTIONS: usize = 2000;

/// The approach starts at the area's corner, this far from its centre along x and y.
const APPROACH_FROM_M: f32 = REACH_HALF_M;

/// After this many actions without a contact the finger goes back to the area's centre (counted
/// as actions), as the thesis's heuristic baselines do.
pub const RETURN_AFTER: usize = 1000;

pub struct Episode3 {
    /// The truth: the index of the placed object.
    pub object: usize,
    objects: usize,
    world: World3,
    contacts: Vec<Contact>,
    /// The 1 cm voxels the tip has been in.
    visited: HashSet<[i32; 3]>,
    pub actions: usize,
    /// Contacts the approach read (kept in the cloud, as the 2D grid keeps its cells).
    pub approach_contacts: usize,
    /// The action count at the last contact (0 before the first action).
    last_contact: usize,
}

impl Episode3 {
    /// Episode `seed` with object `object` of `objects`: the scene, the finger's start and the
    /// noise all follow from the seed.
    pub fn new(objects: &[Object3], object: usize, seed: u64, noise: Noise3) -> Result<Episode3> {
        let scene = Scene::place(objects, object, seed);
        let (corner, world) = start_corner(objects, scene, noise, seed)?;
        let mut e = Episode3 {
            object,
            objects: objects.len(),
            world,
            contacts: Vec::new(),
            visited: HashSet::new(),
            actions: 0,
            approach_contacts: 0,
            last_contact: 0,
        };
        e.visit();
        e.approach(corner);
        e.approach_contacts = e.contacts.len();
        Ok(e)
    }

    /// From the corner through the area's centre to the opposite corner, x and y moves in turn
    /// (the thesis's `generate_heuristic_moves`), until a touch.
    fn approach(&mut self, [sx, sy]: [f32; 2]) {
        let steps = (4.0 * APPROACH_FROM_M / STEP_M).ceil() as usize;
        for k in 0..steps {
            let delta = if k % 2 == 0 { Vec3::X * -sx * STEP_M } else { Vec3::Y * -sy * STEP_M };
            let reading = self.world.translate(delta);
            self.take(reading);
            if matches!(reading, Reading3::Contact(_) | Reading3::Wall) {
                return;
            }
        }
    }

    fn take(&mut self, reading: Reading3) {
        if let Reading3::Contact(c) = reading {
            self.contacts.push(c);
            self.last_contact = self.actions;
        }
        self.visit();
    }

    fn visit(&mut self) {
        self.visited.insert(voxel_of(self.world.finger.translation));
    }

    /// One explorer action (counted).
    pub fn step(&mut self, action: Action3) -> Reading3 {
        self.actions += 1;
        let aimed = self.target_of(action);
        let reading = self.world.step(action);
        self.take(reading);
        // A move stopped by the object: the voxel it aimed at is known now (the surface is in
        // it), so not-go-back does not push into it again, as a contact cell is known in 2D.
        if let (Reading3::Contact(_), Action3::Move { .. }, Some(t)) = (reading, action, aimed) {
            self.visited.insert(voxel_of(t));
        }
        reading
    }

    /// The thesis's rule for the heuristics: after [`RETURN_AFTER`] actions without a contact,
    /// the move that brings the tip nearest the area's centre at the approach's height (the
    /// object covers it there), until a contact; `None` while contacts come.
    pub fn return_move(&self) -> Option<Action3> {
        if self.actions - self.last_contact < RETURN_AFTER {
            return None;
        }
        let goal = Vec3::new(0.0, 0.0, self.world.scene.approach_z);
        let off = goal - self.world.finger.translation;
        let axis = (0..3).max_by(|a, b| off[*a].abs().total_cmp(&off[*b].abs())).expect("three axes");
        // Already there (a grazing miss): down, onto the object's top or the table.
        if off[axis].abs() < STEP_M / 2.0 {
            return Some(Action3::Move { axis: 2, positive: false });
        }
        Some(Action3::Move { axis, positive: off[axis] > 0.0 })
    }

    pub fn finished(&self) -> bool {
        self.actions >= MAX_ACTIONS
    }

    /// Every contact read so far, the approach's first.
    pub fn contacts(&self) -> &[Contact] {
        &self.contacts
    }

    pub fn finger(&self) -> Pose {
        self.world.finger
    }

    pub fn world(&self) -> &World3 {
        &self.world
    }

    /// How many objects the episode's object is one of.
    pub fn objects(&self) -> usize {
        self.objects
    }

    pub fn visited(&self, voxel: [i32; 3]) -> bool {
        self.visited.contains(&voxel)
    }

    /// Voxels the tip has been in.
    pub fn explored(&self) -> usize {
        self.visited.len()
    }

    /// Where `action` would take the tip, if it is a move within reach (turns keep it put).
    pub fn target_of(&self, action: Action3) -> Option<Vec3> {
        let Action3::Move { axis, positive } = action else { return Some(self.world.finger.translation) };
        let mut t = self.world.finger.translation;
        t[axis] += if positive { STEP_M } else { -STEP_M };
        self.world.reachable(&Pose::from_parts(t, self.world.finger.rotation)).then_some(t)
    }
}

/// The corners the approach may start from, in the order tried: the thesis's (−x, −y) first.
const CORNERS: [[f32; 2]; 4] = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]];

/// The thesis starts the finger at the area's (−x, −y) corner at the approach's height. Ours,
/// for an object long enough to reach it (the hammer, placed over the centre, can come within
/// a millimetre): the next corner counter-clockwise whose start is at least a step clear.
fn start_corner(objects: &[Object3], scene: Scene, noise: Noise3, seed: u64) -> Result<([f32; 2], World3)> {
    let z = scene.approach_z;
    let at = |c: [f32; 2]| Pose::from_translation(Vec3::new(c[0] * APPROACH_FROM_M, c[1] * APPROACH_FROM_M, z));
    let mut world = World3::new(objects, scene, at(CORNERS[0]), noise, seed)?;
    for corner in CORNERS {
        world.finger = at(corner);
        if world.clearance() > STEP_M {
            return Ok((corner, world));
        }
    }
    anyhow::bail!("episode {seed}: the object reaches every corner of the area")
}

/// The 1 cm voxel holding `p`.
pub fn voxel_of(p: Vec3) -> [i32; 3] {
    let v = p / STEP_M;
    [v.x.floor() as i32, v.y.floor() as i32, v.z.floor() as i32]
}

/// Whether the finger's reach holds the area: the approach always starts inside it.
const _: () = assert!(APPROACH_FROM_M <= REACH_HALF_M && FINGER_RADIUS_M < STEP_M * 2.0);

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn an_episode_starts_at_its_first_touch_and_follows_its_seed() {
        let objects = Object3::paper_set();
        let mut touched = 0;
        for seed in 0..40 {
            let object = (seed % 10) as usize;
            let e = Episode3::new(&objects, object, seed, Noise3::NONE).unwrap();
            assert_eq!(e.actions, 0, "the approach is not counted");
            touched += usize::from(!e.contacts().is_empty());
            assert!(e.approach_contacts <= 1, "the approach stops at its first touch");
            let again = Episode3::new(&objects, object, seed, Noise3::NONE).unwrap();
            assert_eq!(e.finger(), again.finger());
            assert_eq!(e.contacts(), again.contacts());
        }
        // Every object covers the centre the approach passes through.
        assert_eq!(touched, 40, "{touched} of 40 approaches touched");
    }

    #[test]
    fn a_move_stopped_by_the_object_marks_the_voxel_it_aimed_at() {
        let objects = Object3::paper_set();
        let mut checked = 0;
        // Episodes whose approach touched: each of the six moves from beside the object.
        for seed in 0..40 {
            let mut e = Episode3::new(&objects, 3, seed, Noise3::NONE).unwrap();
            if e.contacts().is_empty() {
                continue;
            }
            for a in Action3::all().filter(|a| matches!(a, Action3::Move { .. })) {
                let aimed = e.target_of(a);
                if let (Reading3::Contact(_), Some(t)) = (e.step(a), aimed) {
                    assert!(e.visited(voxel_of(t)), "the voxel {a:?} was stopped short of is known");
                    checked += 1;
                }
            }
        }
        assert!(checked > 0, "no move was stopped by the object");
    }

    #[test]
    fn contacts_collect_as_the_finger_explores() {
        let objects = Object3::paper_set();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        // The concave drill and clamp, the box, the can; each explored by 300 random actions.
        for (object, seed) in [(1, 5), (6, 2), (4, 3), (9, 8)] {
            let mut e = Episode3::new(&objects, object, seed, Noise3::NONE).unwrap();
            for _ in 0..300 {
                e.step(Action3::from_index(rng.random_range(0..Action3::COUNT)));
                // Never into the object, whether the bound or the advancement decided the move.
                assert!(e.world().clearance() > 0.0, "the finger entered object {object} at {:?}", e.finger());
            }
            assert_eq!(e.actions, 300);
            assert!(e.explored() > 5, "{} voxels", e.explored());
            for c in e.contacts() {
                // Every noise-free contact lies on the object's surface: within its bounds.
                let local = e.world().scene.pose.inverse_transform_point(c.point);
                let aabb = objects[object].aabb();
                assert!(local.cmpge(aabb.mins - 0.002).all() && local.cmple(aabb.maxs + 0.002).all(), "{local:?}");
                assert!((c.normal.length() - 1.0).abs() < 1e-3);
            }
        }
    }

    #[test]
    fn the_corner_start_is_clear_of_every_placed_object() {
        let objects = Object3::paper_set();
        let mut other = 0;
        for seed in 0..100 {
            for k in 0..objects.len() {
                let (corner, w) = start_corner(&objects, Scene::place(&objects, k, seed), Noise3::NONE, seed).unwrap();
                assert!(w.clearance() > STEP_M, "{} seed {seed}: {}", objects[k].name, w.clearance());
                other += usize::from(corner != CORNERS[0]);
            }
        }
        assert!(other < 10, "the thesis's corner serves nearly always: {other} of 1000 elsewhere");
    }

    #[test]
    fn a_thousand_actions_without_a_contact_bring_the_finger_back_to_the_object() {
        let objects = Object3::paper_set();
        let mut e = Episode3::new(&objects, 4, 3, Noise3::NONE).unwrap();
        assert_eq!(e.contacts().len(), 1);
        // Up and away, then against the top of the reach: no contact for a thousand actions.
        for _ in 0..RETURN_AFTER {
            assert_eq!(e.return_move(), None);
            assert!(!matches!(e.step(Action3::Move { axis: 2, positive: true }), Reading3::Contact(_)));
        }
        let mut back = 0;
        while let Some(a) = e.return_move() {
            e.step(a);
            back += 1;
            assert!(back < 100, "the way back is bounded");
        }
        assert_eq!(e.contacts().len(), 2, "the way back ends at a touch");
        assert_eq!(e.actions, RETURN_AFTER + back, "and counts as actions");
    }
}
