//! GEOTACT's world on rapier3d: a square bin, a bed of spherical grains, one object resting on the
//! bin's floor, and a parallel gripper whose two round fingers (vertical capsules) move in the
//! plane. The fingers are kinematic: they go where the gripper sends them and read, from rapier's
//! contact impulses, the net force the grains and the object put on them.

use super::bed::BedConfig;
use crate::tactile::tandem3d::Object3;
use rapier3d::prelude::*;

/// Finger centres' distance when the gripper is open (the thesis's gripper: 143 mm).
pub const OPEN_SPAN: f32 = 0.143;
/// The fingers' radius (round tactile fingertips).
pub const FINGER_RADIUS: f32 = 0.01;
/// Height of the lowest point of a finger above the bin's floor.
pub const FINGER_CLEARANCE: f32 = 0.005;
/// The fingers' straight length (they reach from near the floor to above the bed).
pub const FINGER_LENGTH: f32 = 0.12;
/// One action's translation and rotation.
pub const STEP_M: f32 = 0.01;
pub const STEP_RAD: f32 = 15.0 * std::f32::consts::PI / 180.0;
/// How long one action's motion takes (10 cm/s, 150°/s).
pub const MOVE_S: f32 = 0.1;
/// The object's parts' density (kg/m³): household objects, hollow or light, of 50–300 g.
pub const OBJECT_DENSITY: f32 = 300.0;
/// A grasp lifts the fingers by this much; success is the object lifted by half of it.
pub const LIFT_M: f32 = 0.10;

/// The gripper's planar pose and opening. `theta` is the direction of the line from finger 1 to
/// finger 0 (the closing axis).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gripper {
    pub x: f32,
    pub y: f32,
    pub theta: f32,
    /// Distance between the finger centres.
    pub span: f32,
    /// Height of the fingers above their working height (a lift raises it).
    pub lift: f32,
}

impl Gripper {
    pub fn open(x: f32, y: f32, theta: f32) -> Gripper {
        Gripper { x, y, theta, span: OPEN_SPAN, lift: 0.0 }
    }

    /// The closing axis (unit, from finger 1 to finger 0).
    pub fn axis(&self) -> [f32; 2] {
        [self.theta.cos(), self.theta.sin()]
    }

    /// Finger `k`'s centre in the plane.
    pub fn finger(&self, k: usize) -> [f32; 2] {
        let [ux, uy] = self.axis();
        let s = if k == 0 { 0.5 } else { -0.5 } * self.span;
        [self.x + s * ux, self.y + s * uy]
    }

    /// The pose after a move in the gripper's own frame (`dx` along the closing axis, `dy` across
    /// it, in steps of [`STEP_M`]; `dtheta` in steps of [`STEP_RAD`]).
    pub fn moved(&self, dx: i8, dy: i8, dtheta: i8) -> Gripper {
        let [ux, uy] = self.axis();
        let (dx, dy) = (dx as f32 * STEP_M, dy as f32 * STEP_M);
        Gripper {
            x: self.x + dx * ux - dy * uy,
            y: self.y + dx * uy + dy * ux,
            theta: wrap(self.theta + dtheta as f32 * STEP_RAD),
            ..*self
        }
    }

    /// A world-frame vector in the gripper's frame (x along the closing axis).
    pub fn to_local(&self, v: [f32; 2]) -> [f32; 2] {
        let [ux, uy] = self.axis();
        [v[0] * ux + v[1] * uy, -v[0] * uy + v[1] * ux]
    }

    /// The inverse of [`Gripper::to_local`].
    pub fn to_world(&self, v: [f32; 2]) -> [f32; 2] {
        let [ux, uy] = self.axis();
        [v[0] * ux - v[1] * uy, v[0] * uy + v[1] * ux]
    }
}

/// An angle in (−π, π].
pub fn wrap(a: f32) -> f32 {
    let t = std::f32::consts::TAU;
    let mut a = a % t;
    if a <= -std::f32::consts::PI {
        a += t;
    } else if a > std::f32::consts::PI {
        a -= t;
    }
    a
}

/// What one finger feels: the net contact force on it (N, world frame) and where it acts (the
/// force-weighted mean contact point, world frame); no contact is a zero force at the finger's
/// centre.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Touch {
    pub location: [f32; 3],
    pub force: [f32; 3],
}

impl Touch {
    pub fn magnitude(&self) -> f32 {
        let [x, y, z] = self.force;
        (x * x + y * y + z * z).sqrt()
    }
}

/// The physics of one episode.
pub struct World {
    pub config: BedConfig,
    params: IntegrationParameters,
    pipeline: PhysicsPipeline,
    islands: IslandManager,
    broad_phase: BroadPhaseBvh,
    narrow_phase: NarrowPhase,
    pub(super) bodies: RigidBodySet,
    pub(super) colliders: ColliderSet,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    ccd: CCDSolver,
    pub(super) grains: Vec<RigidBodyHandle>,
    object: Option<RigidBodyHandle>,
    fingers: Option<[(RigidBodyHandle, ColliderHandle); 2]>,
    pub gripper: Gripper,
    /// Simulated seconds.
    pub time: f32,
    /// Physics steps taken.
    pub steps: u64,
}

impl World {
    /// An empty bin (no grains) with the bed's physics settings: the tabletop when nothing is
    /// poured into it.
    pub fn bin(config: &BedConfig) -> World {
        let mut params = IntegrationParameters { dt: config.dt, ..Default::default() };
        params.length_unit = config.length_unit();
        params.num_solver_iterations = config.solver_iterations;
        params.contact_softness.natural_frequency = config.contact_hz;
        let mut w = World {
            config: config.clone(),
            params,
            pipeline: PhysicsPipeline::new(),
            islands: IslandManager::new(),
            broad_phase: BroadPhaseBvh::new(),
            narrow_phase: NarrowPhase::new(),
            bodies: RigidBodySet::new(),
            colliders: ColliderSet::new(),
            impulse_joints: ImpulseJointSet::new(),
            multibody_joints: MultibodyJointSet::new(),
            ccd: CCDSolver::new(),
            grains: Vec::new(),
            object: None,
            fingers: None,
            gripper: Gripper::open(0.0, 0.0, 0.0),
            time: 0.0,
            steps: 0,
        };
        let h = config.bin_half;
        let (t, wall) = (0.05, config.wall_height());
        let walls = [
            (Vector::new(0.0, 0.0, -t), Vector::new(h + t, h + t, t)),
            (Vector::new(h + t, 0.0, wall / 2.0), Vector::new(t, h + t, wall / 2.0)),
            (Vector::new(-h - t, 0.0, wall / 2.0), Vector::new(t, h + t, wall / 2.0)),
            (Vector::new(0.0, h + t, wall / 2.0), Vector::new(h + t, t, wall / 2.0)),
            (Vector::new(0.0, -h - t, wall / 2.0), Vector::new(h + t, t, wall / 2.0)),
        ];
        for (centre, half) in walls {
            w.colliders.insert(
                ColliderBuilder::cuboid(half.x, half.y, half.z).translation(centre).friction(config.friction).build(),
            );
        }
        w
    }

    /// The bin with grains at `positions` (a settled bed's, or a lattice to settle), at rest.
    pub fn with_grains(config: &BedConfig, positions: &[[f32; 3]]) -> World {
        let mut w = World::bin(config);
        for p in positions {
            w.add_grain(*p);
        }
        w
    }

    fn add_grain(&mut self, p: [f32; 3]) {
        let c = &self.config;
        let body = RigidBodyBuilder::dynamic()
            .translation(Vector::new(p[0], p[1], p[2]))
            .linear_damping(c.grain_damping)
            .angular_damping(c.grain_damping)
            .build();
        let h = self.bodies.insert(body);
        self.colliders.insert_with_parent(
            ColliderBuilder::ball(c.grain_radius).density(c.grain_density).friction(c.friction).build(),
            h,
            &mut self.bodies,
        );
        self.grains.push(h);
    }

    pub fn grain_positions(&self) -> Vec<[f32; 3]> {
        self.grains.iter().map(|h| v3(self.bodies[*h].translation())).collect()
    }

    /// Removes the grains whose centre is within `clearance` of a point `inside` says is in.
    fn remove_grains(&mut self, inside: impl Fn(Vector) -> bool) {
        let mut kept = Vec::with_capacity(self.grains.len());
        for h in std::mem::take(&mut self.grains) {
            if inside(self.bodies[h].translation()) {
                self.bodies.remove(
                    h,
                    &mut self.islands,
                    &mut self.colliders,
                    &mut self.impulse_joints,
                    &mut self.multibody_joints,
                    true,
                );
            } else {
                kept.push(h);
            }
        }
        self.grains = kept;
    }

    /// Puts `object` on the floor at (x, y) turned by `yaw`, displacing the grains where it goes.
    pub fn place_object(&mut self, object: &Object3, x: f32, y: f32, yaw: f32) {
        let pose = Pose::new(Vector::new(x, y, 0.0), Vector::new(0.0, 0.0, yaw));
        let parts: Vec<(Pose, SharedShape)> = object
            .hulls
            .iter()
            .filter_map(|h| {
                let pts: Vec<Vector> = h.points().to_vec();
                SharedShape::convex_hull(&pts).map(|s| (Pose::IDENTITY, s))
            })
            .collect();
        let shape = SharedShape::compound(parts);
        let r = self.config.grain_radius;
        let inv = pose.inverse();
        let probe = shape.clone();
        self.remove_grains(move |p| {
            let local = inv.transform_point(p);
            probe.distance_to_local_point(local, true) < r * 1.05
        });
        let body = RigidBodyBuilder::dynamic().pose(pose).build();
        let h = self.bodies.insert(body);
        self.colliders.insert_with_parent(
            ColliderBuilder::new(shape).density(OBJECT_DENSITY).friction(self.config.object_friction).build(),
            h,
            &mut self.bodies,
        );
        self.object = Some(h);
    }

    /// The object's position (its centre of mass) and yaw.
    pub fn object_pose(&self) -> Option<([f32; 3], f32)> {
        let b = &self.bodies[self.object?];
        let (_, _, yaw) = b.rotation().to_euler(glamx::EulerRot::XYZ);
        Some((v3(b.center_of_mass()), yaw))
    }

    /// Lowers the fingers into the bed at `gripper` (the grains where they go are displaced).
    pub fn place_gripper(&mut self, gripper: Gripper) {
        self.gripper = gripper;
        let r = self.config.grain_radius + FINGER_RADIUS;
        let fingers = [gripper.finger(0), gripper.finger(1)];
        self.remove_grains(move |p| {
            fingers.iter().any(|f| ((p.x - f[0]).powi(2) + (p.y - f[1]).powi(2)).sqrt() < r * 1.02)
        });
        if self.fingers.is_none() {
            let half = FINGER_LENGTH / 2.0;
            let make = |w: &mut World| {
                let b = w.bodies.insert(RigidBodyBuilder::kinematic_position_based().build());
                let c = w.colliders.insert_with_parent(
                    ColliderBuilder::capsule_z(half, FINGER_RADIUS).friction(w.config.object_friction).build(),
                    b,
                    &mut w.bodies,
                );
                (b, c)
            };
            self.fingers = Some([make(self), make(self)]);
        }
        let poses = self.finger_poses(&gripper);
        let fingers = self.fingers.expect("made above");
        for (k, (b, _)) in fingers.iter().enumerate() {
            self.bodies[*b].set_position(poses[k], true);
        }
    }

    fn finger_poses(&self, g: &Gripper) -> [Pose; 2] {
        let z = FINGER_CLEARANCE + FINGER_RADIUS + FINGER_LENGTH / 2.0 + g.lift;
        [0, 1].map(|k| {
            let [x, y] = g.finger(k);
            Pose::from_translation(Vector::new(x, y, z))
        })
    }

    /// Whether both fingers of `g` stay inside the bin.
    pub fn inside(&self, g: &Gripper) -> bool {
        let lim = self.config.bin_half - FINGER_RADIUS - 0.002;
        (0..2).all(|k| g.finger(k).iter().all(|c| c.abs() <= lim))
    }

    /// One physics step.
    pub fn step(&mut self) {
        self.pipeline.step(
            Vector::new(0.0, 0.0, -9.81),
            &self.params,
            &mut self.islands,
            &mut self.broad_phase,
            &mut self.narrow_phase,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibody_joints,
            &mut self.ccd,
            &(),
            &(),
        );
        self.time += self.params.dt;
        self.steps += 1;
    }

    /// Runs the physics for `seconds` with the fingers where they are.
    pub fn settle(&mut self, seconds: f32) {
        for _ in 0..(seconds / self.params.dt).round() as usize {
            self.step();
        }
    }

    /// Drives the fingers to `to` in `seconds` (linearly), returning what each finger felt: the
    /// mean over the motion's second half (a reading is settled, not one step's spike).
    pub fn drive(&mut self, to: Gripper, seconds: f32) -> [Touch; 2] {
        let from = self.gripper;
        let n = ((seconds / self.params.dt).round() as usize).max(1);
        let fingers = self.fingers.expect("the gripper is placed before it moves");
        let dtheta = wrap(to.theta - from.theta);
        let mut force = [[0f32; 3]; 2];
        let mut at = [[0f32; 3]; 2];
        let mut weight = [0f32; 2];
        let mut counted = 0.0;
        for i in 1..=n {
            let s = i as f32 / n as f32;
            let g = Gripper {
                x: from.x + s * (to.x - from.x),
                y: from.y + s * (to.y - from.y),
                theta: from.theta + s * dtheta,
                span: from.span + s * (to.span - from.span),
                lift: from.lift + s * (to.lift - from.lift),
            };
            let poses = self.finger_poses(&g);
            for (k, (b, _)) in fingers.iter().enumerate() {
                self.bodies[*b].set_next_kinematic_position(poses[k]);
            }
            self.step();
            if 2 * i > n {
                for (k, t) in self.touches().iter().enumerate() {
                    // Locations weighted by force, so contact-free steps do not pull them.
                    let m = t.magnitude();
                    for j in 0..3 {
                        force[k][j] += t.force[j];
                        at[k][j] += t.location[j] * m;
                    }
                    weight[k] += m;
                }
                counted += 1.0;
            }
        }
        self.gripper = Gripper { theta: wrap(to.theta), ..to };
        let centre = self.finger_poses(&self.gripper).map(|p| v3(p.translation));
        [0, 1].map(|k| Touch {
            force: force[k].map(|f| f / counted),
            location: if weight[k] > 0.0 { at[k].map(|v| v / weight[k]) } else { centre[k] },
        })
    }

    /// Each finger's net contact force and where it acts, this physics step.
    pub fn touches(&self) -> [Touch; 2] {
        let Some(fingers) = self.fingers else { return [Touch::default(); 2] };
        let inv_dt = 1.0 / self.params.dt;
        fingers.map(|(_, c)| {
            let mut force = Vector::ZERO;
            let mut at = Vector::ZERO;
            let mut weight = 0.0;
            for pair in self.narrow_phase.contact_pairs_with(c) {
                let first = pair.collider1 == c;
                let pose = self.colliders[c].position();
                for m in &pair.manifolds {
                    // The impulse along the normal acts on the first collider's body as
                    // −normal · impulse (the normal points from the first to the second).
                    let sign = if first { -1.0 } else { 1.0 };
                    for p in &m.points {
                        let j = p.data.impulse;
                        if j <= 0.0 {
                            continue;
                        }
                        force += m.data.normal * (sign * j * inv_dt);
                        let local = if first { p.local_p1 } else { p.local_p2 };
                        at += pose.transform_point(local) * j;
                        weight += j;
                    }
                }
            }
            let location = if weight > 0.0 { at / weight } else { pose_centre(&self.colliders[c]) };
            Touch { location: v3(location), force: v3(force) }
        })
    }

    /// The object's contacts with finger `k` carry force (a grasp holds it).
    pub fn finger_holds_object(&self, k: usize) -> bool {
        let (Some(fingers), Some(o)) = (self.fingers, self.object) else { return false };
        let c = fingers[k].1;
        self.narrow_phase.contact_pairs_with(c).any(|pair| {
            let other = if pair.collider1 == c { pair.collider2 } else { pair.collider1 };
            self.colliders[other].parent() == Some(o)
                && pair.manifolds.iter().any(|m| m.points.iter().any(|p| p.data.impulse > 0.0))
        })
    }

    /// Closes the gripper until both fingers hold the object (a finger that meets it stays while
    /// the other closes: the fingers' position control stalls on a rigid body, not on grains that
    /// flow aside), squeezes 2 mm more, then lifts; true when the object rose with the fingers.
    pub fn grasp(&mut self) -> bool {
        let Some((start, _)) = self.object_pose() else { return false };
        let min_span = 2.0 * FINGER_RADIUS + 0.004;
        let close = |w: &mut World, holds: [bool; 2]| {
            let g = w.gripper;
            let d = (g.span - min_span).min(0.002);
            let [ux, uy] = g.axis();
            let shift = if holds[0] {
                0.5
            } else if holds[1] {
                -0.5
            } else {
                0.0
            } * d;
            let to = Gripper { span: g.span - d, x: g.x + shift * ux, y: g.y + shift * uy, ..g };
            // 10 cm/s.
            w.drive(to, 0.02);
        };
        while self.gripper.span > min_span + 1e-4 {
            let holds = [self.finger_holds_object(0), self.finger_holds_object(1)];
            if holds[0] && holds[1] {
                break;
            }
            close(self, holds);
        }
        close(self, [false, false]);
        let lifted = Gripper { lift: LIFT_M, ..self.gripper };
        self.drive(lifted, 1.0);
        self.settle(0.2);
        let Some((end, _)) = self.object_pose() else { return false };
        end[2] - start[2] > LIFT_M / 2.0
    }
}

fn pose_centre(c: &Collider) -> Vector {
    c.position().translation
}

fn v3(v: Vector) -> [f32; 3] {
    [v.x, v.y, v.z]
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use crate::tactile::geotact::bed;

    /// A bed of 30 mm grains: the behaviour of the others at a test's cost.
    pub fn coarse_bed() -> BedConfig {
        let r = 0.015;
        BedConfig {
            name: "test".into(),
            grains: bed::scaled_count(4000, 0.007, r),
            grain_radius: r,
            ..BedConfig::paper()
        }
    }

    pub fn object(name: &str) -> Object3 {
        crate::tactile::geotact::objects::set().into_iter().find(|o| o.name == name).expect("a GEOTACT object")
    }

    #[test]
    fn a_finger_pushing_an_object_on_the_table_reads_it_pushing_back_and_moves_it() {
        let mut w = World::bin(&BedConfig::tabletop());
        let can = object("TomatoSoupCan");
        w.place_object(&can, 0.1, 0.0, 0.0);
        // Finger 0 at x = 0.1 − 0.0715 − … : 2 cm short of the can's side.
        let start = 0.1 - can.size.x / 2.0 - FINGER_RADIUS - 0.02 - OPEN_SPAN / 2.0;
        w.place_gripper(Gripper::open(start, 0.0, 0.0));
        w.settle(0.1);
        let (before, _) = w.object_pose().unwrap();
        let free = w.drive(w.gripper.moved(1, 0, 0), MOVE_S);
        assert_eq!(free[0].magnitude(), 0.0, "nothing touched yet: {free:?}");
        let mut pushing = Vec::new();
        for _ in 0..5 {
            pushing.push(w.drive(w.gripper.moved(1, 0, 0), MOVE_S)[0]);
        }
        let last = pushing.last().unwrap();
        assert!(
            last.force[0] < 0.0 && last.force[0].abs() > last.force[1].abs(),
            "the can pushes back along −x: {last:?}"
        );
        // The location is on the finger's surface facing the can.
        let finger_x = w.gripper.finger(0)[0];
        assert!((last.location[0] - (finger_x + FINGER_RADIUS)).abs() < 0.004, "{last:?} at finger {finger_x}");
        let (after, _) = w.object_pose().unwrap();
        assert!(after[0] - before[0] > 0.02, "the can moved {} m", after[0] - before[0]);
        assert!(w.touches()[1].magnitude() == 0.0, "finger 1 touches nothing");
    }

    #[test]
    fn a_grasp_aligned_with_the_object_lifts_it_on_the_table_and_an_empty_one_does_not() {
        // The long cuboid turned to be closed on across. The meat can's mesh bulges on its flat
        // sides, and closed square on them it slips out (a box of its size and mass does not);
        // across a corner it lifts (docs/results.md, GEOTACT's objects).
        let across = std::f32::consts::FRAC_PI_2;
        let aligned = [("Cube", 0.0), ("LongCuboid", across), ("Ball", 0.0), ("TomatoSoupCan", 0.0)];
        for (name, yaw) in aligned.into_iter().chain([("PottedMeatCan", 0.8)]) {
            let mut w = World::bin(&BedConfig::tabletop());
            w.place_object(&object(name), 0.0, 0.0, yaw);
            let (p, _) = w.object_pose().unwrap();
            w.place_gripper(Gripper::open(p[0], p[1], 0.0));
            w.settle(0.1);
            assert!(w.grasp(), "{name} was not lifted");
            let (q, _) = w.object_pose().unwrap();
            assert!(q[2] - p[2] > 0.8 * LIFT_M, "{name} rose {} m", q[2] - p[2]);
        }
        let mut w = World::bin(&BedConfig::tabletop());
        w.place_object(&object("TomatoSoupCan"), 0.0, 0.0, 0.0);
        w.place_gripper(Gripper::open(0.0, 0.12, 0.0));
        w.settle(0.1);
        assert!(!w.grasp(), "nothing between the fingers");
    }

    #[test]
    fn in_the_calibrated_bed_a_dragged_finger_reads_below_the_threshold_and_a_pushing_one_above() {
        let config = coarse_bed();
        let c = crate::tactile::geotact::calibrate::calibrate(&config, 3, &object("TomatoSoupCan"), None).unwrap();
        assert!(c.drag_max_n > 0.5, "grains drag: {c:?}");
        assert!(c.drag_max_n <= c.threshold_n && c.drag_mean_n < c.threshold_n, "{c:?}");
        assert!(c.push_n > c.threshold_n, "a push reads above the filter: {c:?}");
        assert!(c.object_moved_m > 0.02, "the pushed can moved: {c:?}");
    }

    #[test]
    fn grains_flow_back_into_a_fingers_wake() {
        let config = coarse_bed();
        let grains = bed::settle(&config, 4);
        let mut w = World::with_grains(&config, &grains);
        w.place_gripper(Gripper::open(0.0, -0.12, 0.0));
        w.settle(0.1);
        // Grains whose centre is within a grain of finger 0's line, where it will pass.
        let lane = |w: &World, y0: f32, y1: f32| {
            let x = w.gripper.finger(0)[0];
            w.grain_positions()
                .iter()
                .filter(|p| (p[0] - x).abs() < config.grain_radius && (y0..y1).contains(&p[1]))
                .count()
        };
        let before = lane(&w, -0.05, 0.05);
        assert!(before >= 2, "grains in the lane: {before}");
        for _ in 0..20 {
            let to = w.gripper.moved(0, 1, 0);
            w.drive(to, MOVE_S);
        }
        w.settle(0.2);
        let after = lane(&w, -0.05, 0.05);
        assert!(after * 2 >= before, "the lane refilled: {after} of {before}");
        assert!(w.gripper.finger(0)[1] > 0.07, "the finger went past the lane");
    }
}
