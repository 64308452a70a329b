//! The ICP discriminator of edge-ICP and PPO-ICP: the contact pixels as a point cloud, fitted by
//! iterative closest point to each object's contact locus (the curve the finger's centre traces
//! round it, the polygon grown by the finger's radius) from 36 initial orientations. An object
//! matches when its fit leaves a small residual on nearly every point; the answer is confident
//! when exactly one object matches.

use super::world::{FINGER_RADIUS_M, Grid, Placed, Shape, cell_centre};
use crate::tactile::discriminator::{Discriminator, Judgement};
use anyhow::Result;
use std::collections::HashMap;

/// Cell of the nearest-point tables (metres).
const FIELD_CELL: f64 = 0.001;
/// Half-width of the tables: object radius 10 cm + finger + jitter + a margin.
const FIELD_HALF: f64 = 0.14;
/// Pairs farther apart than this are outliers (a false contact) and do not pull the fit.
const REJECT_M: f64 = 0.01;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IcpConfig {
    /// Initial orientations, evenly spread.
    pub orientations: usize,
    pub iterations: usize,
    /// RMS residual (metres) under which an object matches.
    pub match_rms: f64,
    /// Above zero: while more than one object matches, the threshold is lowered from `match_rms`
    /// in steps of this many metres (TANDEM3D's rule); zero: the threshold is fixed.
    pub match_step: f64,
    /// Fraction of points that must lie within [`REJECT_M`] for a match.
    pub min_inliers: f64,
    /// No answer is confident on fewer contact points.
    pub min_points: usize,
}

impl Default for IcpConfig {
    fn default() -> Self {
        IcpConfig {
            orientations: 36,
            iterations: 20,
            match_rms: 0.0025,
            match_step: 0.0,
            min_inliers: 0.9,
            min_points: 12,
        }
    }
}

impl IcpConfig {
    /// The judgement on `contacts` points from each object's best fit (RMS residual, inlier
    /// share): probabilities from the residuals, confident when exactly one object matches. Both
    /// tasks' ICP judge so; no fits (no points) is the uniform answer.
    pub fn judgement(&self, fits: &[(f64, f64)], contacts: usize) -> Judgement {
        let n = fits.len();
        if n == 0 || contacts == 0 {
            let n = n.max(1);
            return Judgement { probabilities: vec![1.0 / n as f32; n], best: 0, confident: false };
        }
        let tau = self.match_rms;
        let weights: Vec<f64> =
            fits.iter().map(|(rms, inl)| inl.powi(4) * (-0.5 * (rms / tau).powi(2)).exp()).collect();
        let total: f64 = weights.iter().sum();
        let probabilities: Vec<f32> =
            if total > 0.0 { weights.iter().map(|w| (w / total) as f32).collect() } else { vec![1.0 / n as f32; n] };
        let matching = self.matching(fits);
        let best = (0..n).max_by(|a, b| probabilities[*a].total_cmp(&probabilities[*b])).unwrap_or(0);
        let confident = contacts >= self.min_points && matching.len() == 1;
        Judgement { probabilities, best: if confident { matching[0] } else { best }, confident }
    }

    /// The objects whose fit (RMS residual, inlier share) matches: within the threshold on
    /// enough inliers, the threshold lowered step by step while more than one does.
    fn matching(&self, fits: &[(f64, f64)]) -> Vec<usize> {
        let within = |tau: f64| -> Vec<usize> {
            (0..fits.len()).filter(|k| fits[*k].1 >= self.min_inliers && fits[*k].0 <= tau).collect()
        };
        let mut tau = self.match_rms;
        let mut matching = within(tau);
        while self.match_step > 0.0 && matching.len() > 1 && tau > self.match_step {
            tau -= self.match_step;
            matching = within(tau);
        }
        matching
    }
}

/// One object's contact locus with a table of its nearest point from anywhere near it.
struct Model {
    points: Vec<[f64; 2]>,
    nearest: Vec<u32>,
}

const SIDE: usize = (2.0 * FIELD_HALF / FIELD_CELL) as usize;

impl Model {
    fn new(shape: &Shape) -> Model {
        let points = locus(shape, FINGER_RADIUS_M, 0.001);
        // Bucket the points, then give every table cell the nearest point within reach.
        let bucket = 0.005;
        let nb = (2.0 * FIELD_HALF / bucket) as usize + 1;
        let index = |x: f64| (((x + FIELD_HALF) / bucket) as isize).clamp(0, nb as isize - 1) as usize;
        let mut buckets: Vec<Vec<u32>> = vec![Vec::new(); nb * nb];
        for (k, p) in points.iter().enumerate() {
            buckets[index(p[0]) + index(p[1]) * nb].push(k as u32);
        }
        let reach = (REJECT_M * 1.5 / bucket).ceil() as isize;
        let mut nearest = vec![u32::MAX; SIDE * SIDE];
        for cj in 0..SIDE {
            for ci in 0..SIDE {
                let q = [-FIELD_HALF + (ci as f64 + 0.5) * FIELD_CELL, -FIELD_HALF + (cj as f64 + 0.5) * FIELD_CELL];
                let (bi, bj) = (index(q[0]) as isize, index(q[1]) as isize);
                let mut best = (f64::INFINITY, u32::MAX);
                for dj in -reach..=reach {
                    for di in -reach..=reach {
                        let (x, y) = (bi + di, bj + dj);
                        if x < 0 || y < 0 || x >= nb as isize || y >= nb as isize {
                            continue;
                        }
                        for k in &buckets[x as usize + y as usize * nb] {
                            let p = points[*k as usize];
                            let d = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2);
                            if d < best.0 {
                                best = (d, *k);
                            }
                        }
                    }
                }
                nearest[ci + cj * SIDE] = best.1;
            }
        }
        Model { points, nearest }
    }

    fn nearest(&self, q: [f64; 2]) -> Option<[f64; 2]> {
        let ci = ((q[0] + FIELD_HALF) / FIELD_CELL).floor();
        let cj = ((q[1] + FIELD_HALF) / FIELD_CELL).floor();
        if ci < 0.0 || cj < 0.0 || ci >= SIDE as f64 || cj >= SIDE as f64 {
            return None;
        }
        let k = self.nearest[ci as usize + cj as usize * SIDE];
        (k != u32::MAX).then(|| self.points[k as usize])
    }
}

/// Points every `step` metres along the curve at distance `radius` from the shape, in its frame:
/// each outline edge pushed out along its normals and an arc round each vertex, keeping only the
/// points that really are `radius` away (a concave notch narrower than the finger drops out).
pub fn locus(shape: &Shape, radius: f64, step: f64) -> Vec<[f64; 2]> {
    let placed = Placed::new(shape, 0.0, [0.0, 0.0]);
    let mut candidates = Vec::new();
    for [a, b] in shape.outline() {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len = dx.hypot(dy);
        let n = [-dy / len * radius, dx / len * radius];
        let steps = (len / step).ceil().max(1.0) as usize;
        for k in 0..=steps {
            let t = k as f64 / steps as f64;
            let p = [a[0] + t * dx, a[1] + t * dy];
            candidates.push([p[0] + n[0], p[1] + n[1]]);
            candidates.push([p[0] - n[0], p[1] - n[1]]);
        }
        let arc = (std::f64::consts::TAU * radius / step).ceil() as usize;
        for k in 0..arc {
            let th = k as f64 / arc as f64 * std::f64::consts::TAU;
            candidates.push([a[0] + radius * th.cos(), a[1] + radius * th.sin()]);
        }
    }
    candidates.into_iter().filter(|p| (placed.distance(*p) - radius).abs() < 1e-4).collect()
}

/// The fit of one object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fit {
    pub rms: f64,
    pub inliers: f64,
    /// World → model: rotation angle and translation.
    pub angle: f64,
    pub offset: [f64; 2],
}

pub struct Icp {
    pub config: IcpConfig,
    models: Vec<Model>,
    cache: HashMap<Vec<(u8, u8)>, Judgement>,
}

impl Icp {
    pub fn new(shapes: &[Shape], config: IcpConfig) -> Icp {
        Icp { config, models: shapes.iter().map(Model::new).collect(), cache: HashMap::new() }
    }

    /// The best fit of each object to these points (workspace metres).
    pub fn fits(&self, points: &[[f64; 2]]) -> Vec<Fit> {
        self.models.iter().map(|m| self.fit(m, points)).collect()
    }

    fn fit(&self, model: &Model, points: &[[f64; 2]]) -> Fit {
        let mut best = Fit { rms: f64::INFINITY, inliers: 0.0, angle: 0.0, offset: [0.0, 0.0] };
        if points.is_empty() {
            return best;
        }
        for o in 0..self.config.orientations {
            let mut angle = o as f64 / self.config.orientations as f64 * std::f64::consts::TAU;
            let mut offset = [0.0, 0.0];
            let mut score = (f64::INFINITY, 0.0);
            for _ in 0..self.config.iterations {
                let (s, c) = angle.sin_cos();
                let mut pairs = Vec::with_capacity(points.len());
                let (mut sq, mut inliers) = (0.0, 0usize);
                for q in points {
                    let p = [c * q[0] - s * q[1] + offset[0], s * q[0] + c * q[1] + offset[1]];
                    let Some(m) = model.nearest(p) else { continue };
                    let d2 = (m[0] - p[0]).powi(2) + (m[1] - p[1]).powi(2);
                    if d2 <= REJECT_M * REJECT_M {
                        pairs.push((*q, m));
                        sq += d2;
                        inliers += 1;
                    }
                }
                score = if inliers == 0 {
                    (f64::INFINITY, 0.0)
                } else {
                    ((sq / inliers as f64).sqrt(), inliers as f64 / points.len() as f64)
                };
                if pairs.len() < 2 {
                    break;
                }
                let (new_angle, new_offset) = procrustes(&pairs);
                let moved =
                    (new_angle - angle).abs() + (new_offset[0] - offset[0]).abs() + (new_offset[1] - offset[1]).abs();
                (angle, offset) = (new_angle, new_offset);
                if moved < 1e-6 {
                    break;
                }
            }
            // More inliers first, then a smaller residual.
            let better =
                score.1 > best.inliers + 1e-9 || ((score.1 - best.inliers).abs() <= 1e-9 && score.0 < best.rms);
            if better {
                best = Fit { rms: score.0, inliers: score.1, angle, offset };
            }
        }
        best
    }

    /// Judges a point cloud: probabilities from the residuals, confident when exactly one object matches.
    pub fn judge_points(&self, points: &[[f64; 2]]) -> Judgement {
        if points.is_empty() {
            return self.config.judgement(&vec![(f64::INFINITY, 0.0); self.models.len()], 0);
        }
        let fits: Vec<(f64, f64)> = self.fits(points).iter().map(|f| (f.rms, f.inliers)).collect();
        self.config.judgement(&fits, points.len())
    }
}

/// The rotation and translation taking the first points of the pairs onto the second (least squares).
fn procrustes(pairs: &[([f64; 2], [f64; 2])]) -> (f64, [f64; 2]) {
    let n = pairs.len() as f64;
    let (mut qx, mut qy, mut mx, mut my) = (0.0, 0.0, 0.0, 0.0);
    for (q, m) in pairs {
        (qx, qy, mx, my) = (qx + q[0], qy + q[1], mx + m[0], my + m[1]);
    }
    (qx, qy, mx, my) = (qx / n, qy / n, mx / n, my / n);
    let (mut dot, mut cross) = (0.0, 0.0);
    for (q, m) in pairs {
        let (a, b) = ([q[0] - qx, q[1] - qy], [m[0] - mx, m[1] - my]);
        dot += a[0] * b[0] + a[1] * b[1];
        cross += a[0] * b[1] - a[1] * b[0];
    }
    let angle = cross.atan2(dot);
    let (s, c) = angle.sin_cos();
    (angle, [mx - (c * qx - s * qy), my - (s * qx + c * qy)])
}

impl Discriminator for Icp {
    fn name(&self) -> String {
        "icp".into()
    }

    fn judge(&mut self, grids: &[&Grid]) -> Result<Vec<Judgement>> {
        let mut out = Vec::with_capacity(grids.len());
        for g in grids {
            // Free pixels tell ICP nothing: a grid is judged again only when its contacts change.
            let contacts = g.contacts();
            let key: Vec<(u8, u8)> = contacts.iter().map(|(i, j)| (*i as u8, *j as u8)).collect();
            if let Some(j) = self.cache.get(&key) {
                out.push(j.clone());
                continue;
            }
            let points: Vec<[f64; 2]> = contacts.iter().map(|(i, j)| cell_centre(*i, *j)).collect();
            let j = self.judge_points(&points);
            if self.cache.len() > 50_000 {
                self.cache.clear();
            }
            self.cache.insert(key, j.clone());
            out.push(j);
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lowering_threshold_tells_apart_fits_a_step_apart_and_no_closer() {
        let lowering = crate::tactile::tandem3d::icp::config();
        let fixed = IcpConfig { match_step: 0.0, ..lowering };
        let three = [(0.0040, 1.0), (0.0042, 1.0), (0.0100, 1.0)];
        let j = lowering.judgement(&three, 20);
        assert!(j.confident && j.best == 0, "{j:?}");
        // The same fits under a fixed 5 mm: two match, none is sure.
        assert!(!fixed.judgement(&three, 20).confident);
        // Within one 0.05 mm step of each other: both drop out together.
        assert!(!lowering.judgement(&[(0.00402, 1.0), (0.00403, 1.0), (0.01, 1.0)], 20).confident);
        // Nothing under 5 mm matches, and too few contacts are never sure.
        assert!(!lowering.judgement(&[(0.006, 1.0), (0.009, 1.0)], 20).confident);
        assert!(!lowering.judgement(&three, 11).confident);
    }

    #[test]
    fn the_locus_is_the_shape_grown_by_the_radius() {
        let square = Shape::rectangle("s", 0.04, 0.04);
        let pts = locus(&square, 0.01, 0.001);
        let placed = Placed::new(&square, 0.0, [0.0, 0.0]);
        assert!(pts.iter().all(|p| (placed.distance(*p) - 0.01).abs() < 1e-4));
        // Four sides of 4 cm and four quarter circles of radius 1 cm, every millimetre.
        let perimeter = 4.0 * 0.04 + std::f64::consts::TAU * 0.01;
        assert!((pts.len() as f64 - perimeter / 0.001).abs() < 0.25 * perimeter / 0.001, "{}", pts.len());
        assert_eq!(square.outline().len(), 4, "the diagonal is inside");
    }

    #[test]
    fn icp_recovers_a_rotated_and_shifted_outline_and_tells_the_objects_apart() {
        let shapes = vec![
            Shape::rectangle("bar", 0.14, 0.03),
            Shape::rectangle("square", 0.06, 0.06),
            Shape::rectangle("slab", 0.10, 0.06),
        ];
        let icp = Icp::new(&shapes, IcpConfig::default());
        for (object, angle) in [(0usize, 0.7f64), (1, 2.1), (2, 4.0)] {
            // The outline as contact pixels would give it: locus points of the placed shape, snapped to cells.
            let placed_pts: Vec<[f64; 2]> = locus(&shapes[object], FINGER_RADIUS_M, 0.004)
                .into_iter()
                .map(|p| {
                    let (s, c) = angle.sin_cos();
                    [c * p[0] - s * p[1] + 0.003, s * p[0] + c * p[1] - 0.002]
                })
                .collect();
            let fits = icp.fits(&placed_pts);
            assert!(fits[object].rms < 1e-3 && fits[object].inliers > 0.99, "{object}: {:?}", fits[object]);
            let j = icp.judge_points(&placed_pts);
            assert!(j.confident && j.best == object, "{object}: {j:?}");
        }
        // A straight run of contacts fits every object with a long enough side: no confident answer.
        let line: Vec<[f64; 2]> = (0..14).map(|k| [-0.03 + k as f64 * 0.005, 0.03 + FINGER_RADIUS_M]).collect();
        let j = icp.judge_points(&line);
        assert!(!j.confident, "{j:?}");
    }

    #[test]
    fn a_stray_contact_far_from_the_outline_does_not_pull_the_fit() {
        let shapes = vec![Shape::rectangle("square", 0.06, 0.06)];
        let icp = Icp::new(&shapes, IcpConfig::default());
        let mut pts = locus(&shapes[0], FINGER_RADIUS_M, 0.005);
        let clean = icp.fits(&pts)[0];
        pts.push([0.1, 0.1]);
        let noisy = icp.fits(&pts)[0];
        assert!((noisy.rms - clean.rms).abs() < 2e-4, "{clean:?} {noisy:?}");
        assert!(noisy.inliers < 1.0 && noisy.inliers > 0.95);
    }
}
