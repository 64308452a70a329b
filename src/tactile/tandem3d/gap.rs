//! The gap between the finger's axis and an object's surface, in closed form: parry 0.26's GJK
//! (f32) stops early on some segment–triangle and capsule–polyhedron pairs (a 25.5 mm gap read
//! as 28.9 mm, another as 24 mm for 16 mm, depending on the argument order), which let a swept
//! finger pass into the object. Here a segment that crosses a triangle touches it; otherwise
//! the closest pair has an end of the segment or an edge of the triangle in it (Ericson,
//! *Real-Time Collision Detection*, 5.1.9): the ends' projections are parry's (closed form), the
//! edges' pairs ours, in f64 with a parallel test scaled to the segments (parry's absolute one
//! takes any edge under about 4 mm across the 8 cm finger for parallel and measures from its tip).

use parry3d::bounding_volume::Aabb;
use parry3d::math::Vec3;
use parry3d::query::{PointQuery, Ray, RayCast};
use parry3d::shape::{TriMesh, Triangle};

/// The closest pair between a segment and a surface (the surface's frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nearest {
    /// Their distance (0 where the segment crosses the surface).
    pub gap: f32,
    pub on_surface: Vec3,
    pub on_segment: Vec3,
    /// From the surface towards the segment (the triangle's normal, turned to the segment's
    /// side, where they touch).
    pub normal: Vec3,
}

/// The closest pair between the segment `a`–`b` and `mesh`, if it is within `within`; `None`
/// says the gap is more than that (only triangles whose boxes come that close are looked at).
///
/// Branch and bound: each triangle's bounding sphere gives a lower bound of its gap, and the exact
/// pair is computed in the bounds' order until a bound passes the best gap found. Of equal gaps
/// the first in the BVH's order wins, as a plain minimum over every triangle would choose.
pub fn nearest(mesh: &TriMesh, a: Vec3, b: Vec3, within: f32) -> Option<Nearest> {
    let reach = Aabb::new(a.min(b) - Vec3::splat(within), a.max(b) + Vec3::splat(within));
    let mut candidates: Vec<(f32, usize, u32)> = mesh
        .bvh()
        .intersect_aabb(&reach)
        .enumerate()
        .map(|(order, k)| {
            let t = mesh.triangle(k);
            let centre = (t.a + t.b + t.c) / 3.0;
            let radius = (t.a - centre).length().max((t.b - centre).length()).max((t.c - centre).length());
            // A little under the true bound, so rounding never prunes the nearest.
            let bound = point_segment_distance(centre, a, b) - radius - 1e-5;
            (bound, order, k)
        })
        .filter(|(bound, _, _)| *bound <= within)
        .collect();
    candidates.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut best: Option<(Nearest, usize)> = None;
    for (bound, order, k) in candidates {
        if best.is_some_and(|(n, _)| bound > n.gap) {
            break;
        }
        let n = segment_triangle(a, b, &mesh.triangle(k));
        let better = best.is_none_or(|(m, o)| n.gap < m.gap || (n.gap == m.gap && order < o));
        if n.gap <= within && better {
            best = Some((n, order));
        }
    }
    best.map(|(n, _)| n)
}

/// The distance from `p` to the segment `a`–`b`.
fn point_segment_distance(p: Vec3, a: Vec3, b: Vec3) -> f32 {
    let ab = b - a;
    let t = if ab.length_squared() > 0.0 { ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0) } else { 0.0 };
    (a + ab * t - p).length()
}

/// The closest pair between the segment `a`–`b` and a triangle.
pub fn segment_triangle(a: Vec3, b: Vec3, triangle: &Triangle) -> Nearest {
    let face = triangle.normal().unwrap_or(Vec3::Z);
    let facing = |from: Vec3| if face.dot(from - triangle.a) < 0.0 { -face } else { face };
    // A segment of no length is a ray of no direction: only a point's projection.
    if (b - a).length_squared() > 0.0
        && let Some(t) = triangle.cast_local_ray(&Ray::new(a, b - a), 1.0, true)
    {
        let p = a + (b - a) * t;
        return Nearest { gap: 0.0, on_surface: p, on_segment: p, normal: facing(a) };
    }
    let mut best: Option<Nearest> = None;
    let mut consider = |on_surface: Vec3, on_segment: Vec3| {
        let gap = (on_segment - on_surface).length();
        if best.is_none_or(|n| gap < n.gap) {
            let normal = if gap > 0.0 { (on_segment - on_surface) / gap } else { facing(a) };
            best = Some(Nearest { gap, on_surface, on_segment, normal });
        }
    };
    for end in [a, b] {
        consider(triangle.project_local_point(end, true).point, end);
    }
    for [p, q] in [[triangle.a, triangle.b], [triangle.b, triangle.c], [triangle.c, triangle.a]] {
        let (on_axis, on_edge) = segment_segment(a, b, p, q);
        consider(on_edge, on_axis);
    }
    best.expect("five candidates were considered")
}

/// The closest points of the segments `p1`–`q1` and `p2`–`q2` (Ericson 5.1.9), in f64; two
/// segments count as parallel only when the sine of their angle is below 1e-7.
pub fn segment_segment(p1: Vec3, q1: Vec3, p2: Vec3, q2: Vec3) -> (Vec3, Vec3) {
    let (p1, q1, p2, q2) = (p1.as_dvec3(), q1.as_dvec3(), p2.as_dvec3(), q2.as_dvec3());
    let (d1, d2, r) = (q1 - p1, q2 - p2, p1 - p2);
    let (a, e, f) = (d1.length_squared(), d2.length_squared(), d2.dot(r));
    let (s, t) = if a <= f64::EPSILON && e <= f64::EPSILON {
        (0.0, 0.0)
    } else if a <= f64::EPSILON {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(r);
        if e <= f64::EPSILON {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(d2);
            let denom = a * e - b * b;
            let mut s = if denom > 1e-14 * a * e { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    ((p1 + d1 * s).as_vec3(), (p2 + d2 * t).as_vec3())
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d::shape::Segment;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The distance from the segment to a dense grid of the triangle's points.
    fn sampled(a: Vec3, b: Vec3, t: &Triangle) -> f32 {
        let n = 120;
        let mut best = f32::INFINITY;
        for i in 0..=n {
            for j in 0..=(n - i) {
                let p = t.a + (t.b - t.a) * (i as f32 / n as f32) + (t.c - t.a) * (j as f32 / n as f32);
                best = best.min(Segment::new(a, b).distance_to_local_point(p, true));
            }
        }
        best
    }

    #[test]
    fn the_case_parrys_gjk_reads_wrong() {
        let a = Vec3::new(0.048319507, 0.07249218, 0.023026085);
        let b = Vec3::new(0.09145821, 0.038406312, 0.08113981);
        let t = Triangle::new(
            Vec3::new(0.044298064, 0.037408963, 0.037075434),
            Vec3::new(0.06688413, 0.025408521, 0.012612425),
            Vec3::new(0.029043246, 0.057436887, 0.013162423),
        );
        // 0.0255366 by a dense grid in f64; parry's GJK says 0.0289 one way round.
        let n = segment_triangle(a, b, &t);
        assert!((n.gap - 0.0255366).abs() < 2e-6, "{}", n.gap);
        assert!((n.normal.length() - 1.0).abs() < 1e-5 && (n.on_segment - n.on_surface).dot(n.normal) > 0.0);
    }

    #[test]
    fn random_segments_and_triangles_agree_with_a_dense_grid() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut point =
            || Vec3::new(rng.random_range(-0.05..0.05), rng.random_range(-0.05..0.05), rng.random_range(-0.05..0.05));
        let mut crossing = 0;
        for _ in 0..300 {
            let (a, b) = (point(), point());
            let t = Triangle::new(point(), point(), point());
            let n = segment_triangle(a, b, &t);
            // The grid's spacing bounds how far above the truth it can be.
            let grid = sampled(a, b, &t);
            let spacing = (t.b - t.a).length().max((t.c - t.a).length()) / 120.0;
            assert!(n.gap <= grid + 1e-6 && grid - n.gap <= spacing, "{} against {grid}", n.gap);
            // The pair is on the segment and the triangle.
            assert!(t.distance_to_local_point(n.on_surface, true) < 1e-6);
            assert!(Segment::new(a, b).distance_to_local_point(n.on_segment, true) < 1e-6);
            crossing += usize::from(n.gap == 0.0);
        }
        assert!(crossing > 5, "{crossing} segments crossed their triangle");
    }

    #[test]
    fn a_short_edge_across_the_fingers_middle_is_measured_from_its_middle() {
        // The finger's axis up z for 8 cm; a 4 mm edge crossing it 10 mm away at mid-height, and a
        // 4 mm edge tilted 5° from the axis (parry's parallel test takes both for parallel).
        let (a, b) = (Vec3::ZERO, Vec3::new(0.0, 0.0, 0.08));
        let (on_axis, on_edge) = segment_segment(a, b, Vec3::new(0.01, -0.002, 0.04), Vec3::new(0.01, 0.002, 0.04));
        assert!(((on_axis - on_edge).length() - 0.01).abs() < 1e-6 && (on_axis.z - 0.04).abs() < 1e-6);
        let tilt = 5f32.to_radians();
        let (p, q) =
            (Vec3::new(0.01, 0.0, 0.038), Vec3::new(0.01 + 0.004 * tilt.sin(), 0.0, 0.038 + 0.004 * tilt.cos()));
        let (on_axis, on_edge) = segment_segment(a, b, p, q);
        assert!(((on_axis - on_edge).length() - 0.01).abs() < 1e-6, "{}", (on_axis - on_edge).length());
        let t = Triangle::new(p, q, Vec3::new(0.03, 0.0, 0.04));
        assert!((segment_triangle(a, b, &t).gap - 0.01).abs() < 1e-6);
    }

    #[test]
    fn nothing_within_reach_is_none() {
        let t = Triangle::new(Vec3::ZERO, Vec3::X * 0.1, Vec3::Y * 0.1);
        let mesh = TriMesh::new(vec![t.a, t.b, t.c], vec![[0, 1, 2]]).unwrap();
        let (a, b) = (Vec3::new(0.02, 0.02, 0.05), Vec3::new(0.02, 0.02, 0.1));
        assert_eq!(nearest(&mesh, a, b, 0.04), None);
        let n = nearest(&mesh, a, b, 0.06).unwrap();
        assert!((n.gap - 0.05).abs() < 1e-6 && (n.normal - Vec3::Z).length() < 1e-6);
    }

    #[test]
    fn branch_and_bound_finds_what_every_triangle_would_ties_included() {
        let objects = crate::tactile::tandem3d::Object3::paper_set();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for object in &objects {
            let mesh = &object.surface;
            let aabb = object.aabb();
            for _ in 0..150 {
                let a = Vec3::new(
                    rng.random_range(aabb.mins.x - 0.03..aabb.maxs.x + 0.03),
                    rng.random_range(aabb.mins.y - 0.03..aabb.maxs.y + 0.03),
                    rng.random_range(aabb.mins.z - 0.01..aabb.maxs.z + 0.03),
                );
                let dir =
                    Vec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(0.0..1.0));
                let b = a + dir.normalize_or_zero() * 0.08;
                // The plain minimum over every triangle within reach, first of equals in the BVH's order.
                let reach = Aabb::new(a.min(b) - Vec3::splat(0.03), a.max(b) + Vec3::splat(0.03));
                let every = mesh
                    .bvh()
                    .intersect_aabb(&reach)
                    .map(|k| segment_triangle(a, b, &mesh.triangle(k)))
                    .filter(|n| n.gap <= 0.03)
                    .min_by(|x, y| x.gap.total_cmp(&y.gap));
                assert_eq!(nearest(mesh, a, b, 0.03), every, "{} {a:?} {b:?}", object.name);
            }
        }
    }
}
