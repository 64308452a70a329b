//! The thesis's heuristic baselines: A2G aligns the gripper's closing axis with the first pushing
//! contact's force and grasps; A2G-push first keeps pushing until one finger has pushed five
//! steps in a row, as the thesis's, so the object has settled against it, then aligns with that
//! finger's latest push.

use super::episode::{Action, Episode, GRASP};
use super::world::{self, Gripper, OPEN_SPAN, STEP_M, STEP_RAD};

/// How many consecutive pushing steps A2G-push waits for.
pub const PUSHES: usize = 5;
/// A2G-push aligns with its latest push when five in a row have not come after this many steps.
const PATIENCE: usize = 15;
/// The alignment gives up and grasps after this many moves.
const ALIGN_LIMIT: usize = 30;

/// A heuristic's decision for the episode's next step.
pub trait Heuristic {
    fn decide(&mut self, episode: &Episode) -> Action;
}

/// A2G (`pushes` = 1) or A2G-push (`pushes` = [`PUSHES`]).
pub struct AlignToGrasp {
    pushes: usize,
    target: Option<Target>,
    aligning: usize,
}

/// Where the alignment goes: the touching finger stays, the other goes to the object's far side.
#[derive(Debug, Clone, Copy)]
struct Target {
    finger: usize,
    /// The touching finger's centre when the target was set.
    anchor: [f32; 2],
    /// Unit vector from the object towards the touching finger.
    out: [f32; 2],
    centre: [f32; 2],
    theta: f32,
}

impl AlignToGrasp {
    pub fn a2g() -> AlignToGrasp {
        AlignToGrasp { pushes: 1, target: None, aligning: 0 }
    }

    pub fn a2g_push() -> AlignToGrasp {
        AlignToGrasp { pushes: PUSHES, target: None, aligning: 0 }
    }

    fn target(g: &Gripper, finger: usize, force: [f32; 3]) -> Option<Target> {
        let n = force[0].hypot(force[1]);
        if n <= 1e-6 {
            return None;
        }
        let out = [force[0] / n, force[1] / n];
        let anchor = g.finger(finger);
        let h = OPEN_SPAN / 2.0;
        let centre = [anchor[0] - h * out[0], anchor[1] - h * out[1]];
        // The closing axis points from finger 1 to finger 0.
        let axis = if finger == 0 { out } else { [-out[0], -out[1]] };
        Some(Target { finger, anchor, out, centre, theta: axis[1].atan2(axis[0]) })
    }

    /// The cost of a pose against the target: distance in steps, plus a penalty for driving the
    /// touching finger into the object.
    fn cost(t: &Target, g: &Gripper) -> f32 {
        let d = (g.x - t.centre[0]).hypot(g.y - t.centre[1]) / STEP_M;
        let a = world::wrap(g.theta - t.theta).abs() / STEP_RAD;
        let f = g.finger(t.finger);
        let into = -((f[0] - t.anchor[0]) * t.out[0] + (f[1] - t.anchor[1]) * t.out[1]);
        d + a + 20.0 * into.max(0.0) / STEP_M
    }
}

impl Heuristic for AlignToGrasp {
    fn decide(&mut self, e: &Episode) -> Action {
        if self.target.is_none() {
            if e.first_contact.is_none() && !e.searching() {
                // The search met nothing.
                return Action::Grasp;
            }
            let waited = e.first_contact.is_some_and(|s| e.steps - s >= PATIENCE);
            // The finger that has pushed `pushes` steps in a row, if one has.
            let settled = (0..2).find(|k| e.pushing_streak(*k) >= self.pushes);
            if settled.is_none() && !waited {
                // No contact yet, or A2G-push still pushing: straight on.
                return Action::FORWARD;
            }
            // The latest pushing reading (A2G-push out of patience may have lost the object).
            let Some(r) = e.readings.iter().rev().find(|r| r.any()) else { return Action::Grasp };
            let stronger = if r.pushing[0] && (!r.pushing[1] || r.touches[0].magnitude() >= r.touches[1].magnitude()) {
                0
            } else {
                1
            };
            // A2G-push aligns with the finger that settled; A2G (and a push out of patience) with
            // the stronger of the latest pushes.
            let k = settled.filter(|_| self.pushes > 1).unwrap_or(stronger);
            self.target = Self::target(&e.world.gripper, k, r.touches[k].force);
            if self.target.is_none() {
                return Action::Grasp;
            }
        }
        let t = self.target.expect("set above");
        let g = e.world.gripper;
        let now = Self::cost(&t, &g);
        self.aligning += 1;
        if now < 0.6 || self.aligning > ALIGN_LIMIT {
            return Action::Grasp;
        }
        // The move that lowers the cost most (the first of equals: deterministic).
        let mut best = (now, Action::Grasp);
        for i in 0..GRASP {
            let a = Action::from_index(i);
            let Action::Move { dx, dy, dtheta } = a else { continue };
            let next = g.moved(dx, dy, dtheta);
            if !e.world.inside(&next) {
                continue;
            }
            let c = Self::cost(&t, &next);
            if c < best.0 - 1e-4 {
                best = (c, a);
            }
        }
        best.1
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tactile::geotact::BedConfig;
    use crate::tactile::geotact::episode::{Noise, Reading, spec};
    use crate::tactile::geotact::world::Touch;

    #[test]
    fn a2g_push_waits_for_five_pushes_in_a_row_on_one_finger_and_a2g_for_one() {
        let objects = super::super::objects::set();
        let mut e = Episode::new(&BedConfig::tabletop(), &[], &objects, spec(1, &objects), 1, 0.02, Noise::NONE);
        let push = |finger: usize| {
            let mut r = Reading { touches: [Touch::default(); 2], pushing: [false; 2] };
            r.pushing[finger] = true;
            r.touches[finger].force = [0.0, if finger == 0 { -1.0 } else { 1.0 }, 0.0];
            r
        };
        e.first_contact = Some(0);
        // Six pushes in a row, the fingers taking turns: no finger has five.
        for k in 0..6 {
            e.readings.push(push(k % 2));
        }
        e.steps = e.readings.len();
        assert_eq!((e.pushing_streak(0), e.pushing_streak(1)), (0, 1));
        let mut h = AlignToGrasp::a2g_push();
        assert_eq!(h.decide(&e), Action::FORWARD, "still pushing");
        assert!(h.target.is_none());
        let mut a2g = AlignToGrasp::a2g();
        a2g.decide(&e);
        assert_eq!(a2g.target.map(|t| t.finger), Some(1), "A2G aligns with the first push");
        // Five in a row on finger 0: A2G-push aligns.
        for _ in 0..5 {
            e.readings.push(push(0));
        }
        e.steps = e.readings.len();
        assert_eq!(e.pushing_streak(0), 5);
        h.decide(&e);
        assert_eq!(h.target.map(|t| t.finger), Some(0), "aligned with the finger that pushed five times");
    }
}
