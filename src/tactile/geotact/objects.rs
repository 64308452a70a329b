//! GEOTACT's seven simulated objects, the thesis's set: a cube, a long cuboid, a ball, a pentagram
//! and an L-shape (built here as convex parts, the pentagram and the L-shape as extrusions of their
//! outlines), and the YCB tomato soup can and potted meat can (the V-HACD decompositions TANDEM3D
//! uses).
//!
//! Ours, where the thesis is silent: the primitives' sizes. Each is closable by the open gripper
//! (123 mm between the fingers' surfaces) across at least one direction, and about as tall as the
//! bed is deep (5 to 7 cm; the paper bed settles about 6 cm deep), so it lies buried: a 6 cm cube;
//! a 15 × 5 × 5 cm cuboid, longer than the open gripper, which closes on it only across; a 7 cm
//! ball; a five-pointed star 11 cm from tip to opposite tips' line, 5 cm thick; an L of two 3.5 cm
//! arms over a 10 × 8 cm footprint, 5 cm thick.

use crate::tactile::tandem3d::Object3;
use crate::tactile::tandem3d::objects::{built_in, ycb};
use parry3d::math::Vec3;

/// The two YCB objects of the thesis's set.
const CANS: [(&str, &str, &str); 2] = ycb!["YcbTomatoSoupCan", "YcbPottedMeatCan"];

/// The seven objects, the primitives first.
pub fn set() -> Vec<Object3> {
    let primitives = [
        ("Cube", vec![cuboid([0.06, 0.06, 0.06])]),
        ("LongCuboid", vec![cuboid([0.15, 0.05, 0.05])]),
        ("Ball", vec![ball(0.035)]),
        ("Pentagram", pentagram(0.055, 0.05)),
        ("LShape", l_shape([0.10, 0.08], 0.035, 0.05)),
    ];
    let mut objects: Vec<Object3> = primitives
        .into_iter()
        .map(|(name, parts)| {
            let parts: Vec<(usize, Vec<Vec3>)> = parts.into_iter().enumerate().collect();
            Object3::from_parts(name, &parts, "geotact::objects").expect("the built-in primitives are solid")
        })
        .collect();
    objects.extend(built_in(&CANS));
    objects
}

/// A prism: `outline` (convex, in the plane) from z = 0 up to `height`.
fn prism(outline: &[[f32; 2]], height: f32) -> Vec<Vec3> {
    outline.iter().flat_map(|p| [Vec3::new(p[0], p[1], 0.0), Vec3::new(p[0], p[1], height)]).collect()
}

fn cuboid(size: [f32; 3]) -> Vec<Vec3> {
    let [x, y] = [size[0] / 2.0, size[1] / 2.0];
    prism(&[[-x, -y], [x, -y], [x, y], [-x, y]], size[2])
}

/// The ball's hull: rings of points on the sphere every 10° of latitude from 5° off each pole, 36
/// to a ring (its faces lie within 0.4 mm of the sphere at 3.5 cm; it rests on a flat 3 mm cap).
fn ball(radius: f32) -> Vec<Vec3> {
    let mut points = Vec::with_capacity(18 * 36);
    for lat in 0..18 {
        let polar = (5.0 + lat as f32 * 10.0).to_radians();
        for lon in 0..36 {
            let azimuth = (lon as f32 * 10.0).to_radians();
            let (s, c) = polar.sin_cos();
            points.push(Vec3::new(s * azimuth.cos(), s * azimuth.sin(), -c) * radius);
        }
    }
    points
}

/// A regular five-pointed star of tip radius `outer`, extruded: the inner pentagon and a triangle
/// on each of its sides, six convex prisms.
fn pentagram(outer: f32, height: f32) -> Vec<Vec<Vec3>> {
    // The inner pentagon's corners, where two edges of the star cross.
    let inner = outer * (72f32.to_radians().cos() / 36f32.to_radians().cos());
    let at = |radius: f32, k: f32| {
        let a = std::f32::consts::FRAC_PI_2 + k * 72f32.to_radians();
        [radius * a.cos(), radius * a.sin()]
    };
    let corners: Vec<[f32; 2]> = (0..5).map(|k| at(inner, k as f32 + 0.5)).collect();
    let mut parts = vec![prism(&corners, height)];
    for k in 0..5 {
        let tip = at(outer, (k + 1) as f32);
        parts.push(prism(&[corners[k], tip, corners[(k + 1) % 5]], height));
    }
    parts
}

/// An L over a `footprint` (x × y) with arms `arm` wide: one arm along x, the other along y.
fn l_shape(footprint: [f32; 2], arm: f32, height: f32) -> Vec<Vec<Vec3>> {
    let [w, d] = footprint;
    vec![
        prism(&[[0.0, 0.0], [w, 0.0], [w, arm], [0.0, arm]], height),
        prism(&[[0.0, arm], [arm, arm], [arm, d], [0.0, d]], height),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_thesis_s_seven_objects_stand_on_the_table_and_the_gripper_can_close_on_each() {
        let objects = set();
        let names: Vec<&str> = objects.iter().map(|o| o.name.as_str()).collect();
        assert_eq!(names, ["Cube", "LongCuboid", "Ball", "Pentagram", "LShape", "TomatoSoupCan", "PottedMeatCan"]);
        let gap = super::super::world::OPEN_SPAN - 2.0 * super::super::world::FINGER_RADIUS;
        for o in &objects {
            let aabb = o.aabb();
            assert!(aabb.mins.z.abs() < 1e-6, "{}: on the table, {aabb:?}", o.name);
            assert!(o.size.x.min(o.size.y) < gap, "{}: {:?} is wider than the open gripper", o.name, o.size);
            // Solid where it should be: its footprint's centre, just above the table.
            assert_eq!(o.contains(Vec3::new(0.0, 0.0, 0.01)), o.name != "LShape", "{}", o.name);
        }
        let by = |n: &str| objects.iter().find(|o| o.name == n).unwrap();
        let cube = by("Cube");
        assert!((cube.size - Vec3::splat(0.06)).abs().max_element() < 1e-6);
        let ball = by("Ball");
        assert!((ball.size.x - 0.07).abs() < 5e-4 && ball.contains(Vec3::new(0.0, 0.0, 0.069)));
        assert!(!ball.contains(Vec3::new(0.03, 0.0, 0.005)), "round, not a box");
        // The star: solid at a tip, empty between two tips at the same radius.
        let star = by("Pentagram");
        // Its footprint is centred, so its own centre lies below: the lowest tips reach 0.809 of the radius.
        let centre = Vec3::new(0.0, -(1.0 - 36f32.to_radians().cos()) / 2.0 * 0.055, 0.0);
        let tip = centre + Vec3::new(0.0, 0.05, 0.02);
        let between = centre + Vec3::new(0.05 * 36f32.to_radians().sin(), 0.05 * 36f32.to_radians().cos(), 0.02);
        assert!(star.contains(tip) && !star.contains(between));
        // The L: solid in both arms, empty in the corner they leave.
        let l = by("LShape");
        assert!(l.contains(Vec3::new(-0.04, -0.03, 0.02)) && l.contains(Vec3::new(0.04, -0.03, 0.02)));
        assert!(l.contains(Vec3::new(-0.04, 0.03, 0.02)) && !l.contains(Vec3::new(0.03, 0.03, 0.02)));
    }
}
