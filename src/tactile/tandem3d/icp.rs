//! TANDEM3D's ICP discriminator (edge-ICP and PPO-ICP, METHODS.md): the contact cloud fitted to
//! each object's surface, sampled as 1000 points with their normals, by iterative closest point
//! from 36 evenly spread initial yaws, as the thesis. The objects stand upright, so a fit is a yaw
//! and a translation (four unknowns), solved point-to-plane. The thesis's rule decides: an object
//! matches when its fit's residual is under a threshold that starts at 5e-3 (5 mm) and is lowered
//! in steps of 5e-5 while more than one object matches; the answer is confident when exactly one
//! is left.
//!
//! Ours, where the thesis is silent: the residual is the RMS point-to-plane distance over every
//! contact, one without a surface sample within 1.5 cm (a false contact, or a fit far off) counting
//! as 1.5 cm, so one number says both how close and how much of the cloud fits; 15 iterations from
//! each yaw, started from the contacts' centroid put on the model's (x, y) and the nominal table
//! height; no confident answer on fewer than 12 contacts. A fit uses 64 contacts at most, spread
//! over the cloud; an episode's cloud, judged after every contact, is tracked: each object's fit
//! goes on from its last, and every 8 contacts the full search runs again (with the last fit among
//! its starts), so a judgement costs the same at any length.

use super::objects::Object3;
use super::world::Contact;
use crate::tactile::discriminator::{Discriminator, Judgement};
use crate::tactile::tandem::icp::IcpConfig;
use anyhow::Result;
use parry3d::math::Vec3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;

/// Surface points per object (the thesis's "1000-point ICP").
pub const MODEL_POINTS: usize = 1000;
/// Pairs farther apart than this are outliers (a false contact) and do not pull the fit.
const REJECT_M: f64 = 0.015;
/// The nearest-sample field's cell.
const FIELD_CELL_M: f64 = 0.004;

/// TANDEM3D's ICP settings: the thesis's 36 initial yaws and its threshold, 5 mm lowered by
/// 0.05 mm while several objects match; ours: 15 iterations, at least 12 contacts, and the inlier
/// share left to the residual (see above).
pub fn config() -> IcpConfig {
    IcpConfig { orientations: 36, iterations: 15, match_rms: 5e-3, match_step: 5e-5, min_inliers: 0.0, min_points: 12 }
}

/// Contacts a fit uses at most, spread over the cloud: the cost of a judgement stays bounded
/// however long the episode (ours).
pub const FIT_POINTS: usize = 64;

/// One object's surface sample with its nearest-sample field (object frame).
struct Model {
    points: Vec<[f64; 3]>,
    normals: Vec<[f64; 3]>,
    field: Field,
    centroid: [f64; 3],
}

/// The nearest sample from anywhere within [`REJECT_M`] of the surface: a dense grid of
/// [`FIELD_CELL_M`] cells over the samples and that margin, each holding the sample nearest its
/// centre (`u16::MAX`: none within reach). Built sample by sample over the 11³ cells within reach
/// of each, so it costs samples × 1331, not cells × samples.
struct Field {
    origin: [f64; 3],
    dims: [usize; 3],
    nearest: Vec<u16>,
}

impl Field {
    fn new(points: &[[f64; 3]]) -> Field {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in points {
            for a in 0..3 {
                (lo[a], hi[a]) = (lo[a].min(p[a]), hi[a].max(p[a]));
            }
        }
        if points.is_empty() {
            (lo, hi) = ([0.0; 3], [0.0; 3]);
        }
        let origin = lo.map(|l| l - REJECT_M);
        let dims = [0, 1, 2].map(|a| ((hi[a] + REJECT_M - origin[a]) / FIELD_CELL_M).ceil() as usize + 1);
        let cells = dims[0] * dims[1] * dims[2];
        let mut f = Field { origin, dims, nearest: vec![u16::MAX; cells] };
        let mut best = vec![f64::INFINITY; cells];
        let reach = (REJECT_M / FIELD_CELL_M).ceil() as i64 + 1;
        for (k, p) in points.iter().enumerate() {
            let c = f.coords(*p);
            for dz in -reach..=reach {
                for dy in -reach..=reach {
                    for dx in -reach..=reach {
                        let Some(cell) = f.index([c[0] + dx, c[1] + dy, c[2] + dz]) else { continue };
                        let centre = f.centre(cell);
                        let d = (0..3).map(|a| (centre[a] - p[a]).powi(2)).sum::<f64>();
                        if d < best[cell] {
                            best[cell] = d;
                            f.nearest[cell] = k as u16;
                        }
                    }
                }
            }
        }
        f
    }

    fn coords(&self, p: [f64; 3]) -> [i64; 3] {
        [0, 1, 2].map(|a| ((p[a] - self.origin[a]) / FIELD_CELL_M).floor() as i64)
    }

    fn index(&self, c: [i64; 3]) -> Option<usize> {
        let inside = (0..3).all(|a| c[a] >= 0 && (c[a] as usize) < self.dims[a]);
        inside.then(|| c[0] as usize + self.dims[0] * (c[1] as usize + self.dims[1] * c[2] as usize))
    }

    fn centre(&self, cell: usize) -> [f64; 3] {
        let c = [cell % self.dims[0], (cell / self.dims[0]) % self.dims[1], cell / (self.dims[0] * self.dims[1])];
        [0, 1, 2].map(|a| self.origin[a] + (c[a] as f64 + 0.5) * FIELD_CELL_M)
    }

    fn sample(&self, q: [f64; 3]) -> Option<usize> {
        let k = *self.nearest.get(self.index(self.coords(q))?)?;
        (k != u16::MAX).then_some(k as usize)
    }
}

impl Model {
    /// [`MODEL_POINTS`] points spread over the outer surface by area (faces between the convex
    /// parts lie inside the object and are skipped), from a fixed stream.
    fn new(object: &Object3) -> Model {
        let mesh = &object.surface;
        let triangles: Vec<[Vec3; 3]> = mesh
            .indices()
            .iter()
            .map(|t| [mesh.vertices()[t[0] as usize], mesh.vertices()[t[1] as usize], mesh.vertices()[t[2] as usize]])
            .collect();
        let area = |t: &[Vec3; 3]| (t[1] - t[0]).cross(t[2] - t[0]).length() * 0.5;
        let mut cumulative = Vec::with_capacity(triangles.len());
        let mut total = 0.0f64;
        for t in &triangles {
            total += area(t) as f64;
            cumulative.push(total);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(0x1c9_3d00);
        let (mut points, mut normals) = (Vec::new(), Vec::new());
        let mut tries = 0;
        while points.len() < MODEL_POINTS && tries < MODEL_POINTS * 20 && total > 0.0 {
            tries += 1;
            let u = rng.random_range(0.0..total);
            let k = cumulative.partition_point(|c| *c < u).min(triangles.len() - 1);
            let t = &triangles[k];
            let (mut a, mut b) = (rng.random_range(0.0..1.0f32), rng.random_range(0.0..1.0f32));
            if a + b > 1.0 {
                (a, b) = (1.0 - a, 1.0 - b);
            }
            let p = t[0] + (t[1] - t[0]) * a + (t[2] - t[0]) * b;
            let n = (t[1] - t[0]).cross(t[2] - t[0]).normalize_or_zero();
            // Outward and outside every part: a point of the outer surface.
            let n = if object.contains(p + n * 0.002) { -n } else { n };
            if object.contains(p + n * 0.002) || n == Vec3::ZERO {
                continue;
            }
            points.push([p.x as f64, p.y as f64, p.z as f64]);
            normals.push([n.x as f64, n.y as f64, n.z as f64]);
        }
        let field = Field::new(&points);
        let n = points.len().max(1) as f64;
        let centroid = points.iter().fold([0.0; 3], |c, p| [c[0] + p[0] / n, c[1] + p[1] / n, c[2] + p[2] / n]);
        Model { points, normals, field, centroid }
    }

    /// The sample nearest `q` (to within a cell), when it is within [`REJECT_M`].
    fn nearest(&self, q: [f64; 3]) -> Option<usize> {
        let k = self.field.sample(q)?;
        let p = self.points[k];
        let d = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
        (d <= REJECT_M * REJECT_M).then_some(k)
    }
}

/// One object's best fit: world → object, a yaw and a translation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fit3 {
    pub rms: f64,
    pub inliers: f64,
    pub yaw: f64,
    pub offset: [f64; 3],
}

pub struct Icp3 {
    pub config: IcpConfig,
    models: Vec<Model>,
    /// The episodes under way, by their first contact.
    tracks: HashMap<[u32; 3], Track>,
    tick: u64,
}

/// An episode's last fits.
struct Track {
    contacts: usize,
    /// The cloud's [`digest`] then, to know its continuation.
    digest: u64,
    /// The contact count at the last full search.
    searched: usize,
    fits: Vec<Fit3>,
    /// When it was last judged (a count of judgements).
    used: u64,
}

/// Episodes tracked at most.
const MAX_TRACKS: usize = 4096;

/// A cloud's contacts, bit for bit, in one number.
fn digest(cloud: &[Contact]) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    for c in cloud {
        [c.point.x, c.point.y, c.point.z].map(f32::to_bits).hash(&mut h);
    }
    h.finish()
}

/// Contacts between full searches of a growing cloud (ours).
pub const SEARCH_EVERY: usize = 8;

fn transform(yaw: f64, offset: [f64; 3], p: [f64; 3]) -> [f64; 3] {
    let (s, c) = yaw.sin_cos();
    [c * p[0] - s * p[1] + offset[0], s * p[0] + c * p[1] + offset[1], p[2] + offset[2]]
}

/// At most [`FIT_POINTS`] of `points`, spread over them in order.
fn spread(points: &[[f64; 3]]) -> Vec<[f64; 3]> {
    if points.len() > FIT_POINTS {
        (0..FIT_POINTS).map(|k| points[k * points.len() / FIT_POINTS]).collect()
    } else {
        points.to_vec()
    }
}

/// Solves the 4 × 4 system `a x = b` (Gaussian elimination with partial pivoting); `None` when
/// it is singular (contacts that do not fix the pose).
fn solve4(mut a: [[f64; 4]; 4], mut b: [f64; 4]) -> Option<[f64; 4]> {
    for col in 0..4 {
        let pivot = (col..4).max_by(|i, j| a[*i][col].abs().total_cmp(&a[*j][col].abs()))?;
        if a[pivot][col].abs() < 1e-12 {
            return None;
        }
        a.swap(col, pivot);
        b.swap(col, pivot);
        let pivot_row = a[col];
        for row in col + 1..4 {
            let f = a[row][col] / pivot_row[col];
            for (x, p) in a[row].iter_mut().zip(pivot_row).skip(col) {
                *x -= f * p;
            }
            b[row] -= f * b[col];
        }
    }
    let mut x = [0.0; 4];
    for row in (0..4).rev() {
        let s: f64 = (row + 1..4).map(|k| a[row][k] * x[k]).sum();
        x[row] = (b[row] - s) / a[row][row];
    }
    Some(x)
}

impl Icp3 {
    pub fn new(objects: &[Object3], config: IcpConfig) -> Icp3 {
        Icp3 { config, models: objects.iter().map(Model::new).collect(), tracks: HashMap::new(), tick: 0 }
    }

    /// The best fit of each object to these contact points (world metres), on at most
    /// [`FIT_POINTS`] of them spread over the cloud, from every initial yaw.
    pub fn fits(&self, points: &[[f64; 3]]) -> Vec<Fit3> {
        let spread = spread(points);
        self.models.iter().map(|m| self.search(m, &spread, None)).collect()
    }

    /// The full search: every initial yaw (and `previous`, when there is one), the best fit kept.
    fn search(&self, model: &Model, points: &[[f64; 3]], previous: Option<&Fit3>) -> Fit3 {
        let mut best = Fit3 { rms: f64::INFINITY, inliers: 0.0, yaw: 0.0, offset: [0.0; 3] };
        if points.is_empty() || model.points.is_empty() {
            return best;
        }
        let n = points.len() as f64;
        let centroid = points.iter().fold([0.0; 3], |c, p| [c[0] + p[0] / n, c[1] + p[1] / n, c[2] + p[2] / n]);
        let starts = (0..self.config.orientations).map(|o| {
            let yaw = o as f64 / self.config.orientations as f64 * std::f64::consts::TAU;
            // The contacts' centroid over the model's in x and y, the nominal table in z.
            let turned = transform(yaw, [0.0; 3], centroid);
            (yaw, [model.centroid[0] - turned[0], model.centroid[1] - turned[1], 0.0])
        });
        for (yaw, offset) in previous.map(|f| (f.yaw, f.offset)).into_iter().chain(starts) {
            let fit = self.refine(model, points, yaw, offset, best.inliers);
            // The residual counts the contacts that do not fit, so it alone ranks the fits.
            if fit.rms < best.rms {
                best = fit;
            }
        }
        best
    }

    /// Iterations of point-to-plane ICP from one pose; abandoned early when it lags far behind
    /// `leading` (the best inlier share so far).
    fn refine(&self, model: &Model, points: &[[f64; 3]], mut yaw: f64, mut offset: [f64; 3], leading: f64) -> Fit3 {
        let n = points.len() as f64;
        let mut score = (f64::INFINITY, 0.0);
        for iteration in 0..self.config.iterations {
            // An orientation far behind the best one so far after a few rounds will not catch up.
            if iteration == 4 && score.1 < leading - 0.3 {
                break;
            }
            let (mut ata, mut atb) = ([[0.0f64; 4]; 4], [0.0f64; 4]);
            let (mut sq, mut inliers) = (0.0, 0usize);
            for q in points {
                let p = transform(yaw, offset, *q);
                let Some(k) = model.nearest(p) else { continue };
                let (m, nm) = (model.points[k], model.normals[k]);
                let r = (p[0] - m[0]) * nm[0] + (p[1] - m[1]) * nm[1] + (p[2] - m[2]) * nm[2];
                sq += r * r;
                inliers += 1;
                // d r / d(yaw, tx, ty, tz) about the model's z axis through the origin.
                let j = [-p[1] * nm[0] + p[0] * nm[1], nm[0], nm[1], nm[2]];
                for a in 0..4 {
                    atb[a] -= j[a] * r;
                    for b in 0..4 {
                        ata[a][b] += j[a] * j[b];
                    }
                }
            }
            // A contact without a sample within reach counts at the reach.
            let outliers = points.len() - inliers;
            score = if inliers == 0 {
                (f64::INFINITY, 0.0)
            } else {
                (((sq + outliers as f64 * REJECT_M * REJECT_M) / n).sqrt(), inliers as f64 / n)
            };
            // A little damping keeps directions the contacts do not fix where they are.
            for (a, row) in ata.iter_mut().enumerate() {
                row[a] += 1e-6;
            }
            let Some(x) = (inliers >= 4).then(|| solve4(ata, atb)).flatten() else { break };
            // The increment is about the model's origin: compose it with the current pose.
            let (s, c) = x[0].sin_cos();
            let o = offset;
            offset = [c * o[0] - s * o[1] + x[1], s * o[0] + c * o[1] + x[2], o[2] + x[3]];
            yaw += x[0];
            if x.iter().map(|v| v.abs()).sum::<f64>() < 1e-7 {
                break;
            }
        }
        Fit3 { rms: score.0, inliers: score.1, yaw, offset }
    }

    /// Probabilities from the residuals, confident when exactly one object matches.
    pub fn judge_points(&self, points: &[[f64; 3]]) -> Judgement {
        if points.is_empty() {
            return self.judgement(&[], 0);
        }
        self.judgement(&self.fits(points), points.len())
    }

    /// An episode's cloud, which grows by a contact between judgements: each object refined from
    /// its last fit, and searched afresh from every yaw every [`SEARCH_EVERY`] contacts. A cloud
    /// that does not continue the one tracked under its first contact is searched afresh.
    fn track(&mut self, cloud: &[Contact]) -> Judgement {
        let Some(first) = cloud.first() else { return self.judgement(&[], 0) };
        let key = [first.point.x.to_bits(), first.point.y.to_bits(), first.point.z.to_bits()];
        let points: Vec<[f64; 3]> =
            cloud.iter().map(|k| [k.point.x as f64, k.point.y as f64, k.point.z as f64]).collect();
        let spread = spread(&points);
        self.tick += 1;
        let previous =
            self.tracks.get(&key).filter(|t| t.contacts < cloud.len() && t.digest == digest(&cloud[..t.contacts]));
        let warm = previous.filter(|t| cloud.len() < t.searched + SEARCH_EVERY);
        let fits: Vec<Fit3> = match (warm, previous) {
            (Some(t), _) => {
                self.models.iter().zip(&t.fits).map(|(m, f)| self.refine(m, &spread, f.yaw, f.offset, 0.0)).collect()
            }
            (None, last) => {
                let last = last.map(|t| t.fits.clone());
                let fits =
                    self.models.iter().enumerate().map(|(k, m)| self.search(m, &spread, last.as_ref().map(|l| &l[k])));
                fits.collect()
            }
        };
        let searched = warm.map_or(cloud.len(), |t| t.searched);
        let judgement = self.judgement(&fits, cloud.len());
        // Bounded: the least recently judged episode goes (long finished: a run has at most a few
        // dozen under way).
        if self.tracks.len() >= MAX_TRACKS && !self.tracks.contains_key(&key) {
            let oldest = self.tracks.iter().min_by_key(|(_, t)| t.used).map(|(k, _)| *k);
            oldest.map(|k| self.tracks.remove(&k));
        }
        let track = Track { contacts: cloud.len(), digest: digest(cloud), searched, fits, used: self.tick };
        self.tracks.insert(key, track);
        judgement
    }

    /// Probabilities from the residuals, confident when exactly one object matches.
    fn judgement(&self, fits: &[Fit3], contacts: usize) -> Judgement {
        let mut scores: Vec<(f64, f64)> = fits.iter().map(|f| (f.rms, f.inliers)).collect();
        scores.resize(self.models.len(), (f64::INFINITY, 0.0));
        self.config.judgement(&scores, contacts)
    }
}

impl Discriminator<[Contact]> for Icp3 {
    fn name(&self) -> String {
        "icp".into()
    }

    fn judge(&mut self, clouds: &[&[Contact]]) -> Result<Vec<Judgement>> {
        Ok(clouds.iter().map(|c| self.track(c)).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_model_samples_lie_on_the_outer_surface_facing_out() {
        let objects = Object3::paper_set();
        let drill = objects.iter().find(|o| o.name == "PowerDrill").unwrap();
        let m = Model::new(drill);
        assert_eq!(m.points.len(), MODEL_POINTS);
        let mut inward = 0;
        for (p, n) in m.points.iter().zip(&m.normals) {
            let p = Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32);
            let n = Vec3::new(n[0] as f32, n[1] as f32, n[2] as f32);
            assert!(!drill.contains(p + n * 0.002), "{p:?} {n:?}");
            inward += usize::from(drill.contains(p - n * 0.001));
        }
        // Behind the surface is the object, but for parts thinner than the probe.
        assert!(inward > MODEL_POINTS * 95 / 100, "{inward}");
    }

    #[test]
    fn icp_recovers_a_turned_and_moved_object_and_tells_it_from_the_others() {
        let objects = Object3::paper_set();
        let icp = Icp3::new(&objects, config());
        for (object, yaw) in [(0usize, 0.7f64), (4, 2.1), (8, 4.0)] {
            // Contacts all round the object as placed: its own samples, turned and moved.
            let model = &icp.models[object];
            let offset = [0.03, -0.02, 0.01];
            let placed: Vec<[f64; 3]> = model
                .points
                .iter()
                .step_by(25)
                .map(|p| {
                    let (s, c) = yaw.sin_cos();
                    [c * p[0] - s * p[1] + offset[0], s * p[0] + c * p[1] + offset[1], p[2] + offset[2]]
                })
                .collect();
            let fits = icp.fits(&placed);
            assert!(fits[object].rms < 1e-3 && fits[object].inliers > 0.99, "{object}: {:?}", fits[object]);
            let j = icp.judge_points(&placed);
            assert_eq!(j.best, object, "{}: {j:?}", objects[object].name);
            // The thesis's lowering threshold is sure as soon as one fit is a step ahead of the rest.
            assert!(j.confident, "{}: {j:?}", objects[object].name);
        }
        // A handful of contacts on one flat face fits every object with a face that large, within
        // a millimetre of each other: a fixed threshold is sure of none, the thesis's lowering one
        // of the best by a hair (one reason edge-ICP is so often sure and wrong).
        let patch: Vec<[f64; 3]> =
            (0..16).map(|k| [0.01 * (k % 4) as f64, 0.0, 0.05 + 0.01 * (k / 4) as f64]).collect();
        let fits = icp.fits(&patch);
        assert!(fits.iter().filter(|f| f.rms < 0.0025).count() >= 3, "{fits:?}");
        let fixed = Icp3::new(&objects, IcpConfig { match_step: 0.0, ..config() });
        assert!(!fixed.judge_points(&patch).confident);
        assert!(icp.judge_points(&patch).confident);
    }

    #[test]
    fn a_contact_that_fits_nowhere_counts_at_the_reach() {
        let objects = Object3::paper_set();
        let icp = Icp3::new(&objects, config());
        let k = objects.iter().position(|o| o.name == "CrackerBox").unwrap();
        let mut cloud: Vec<[f64; 3]> = icp.models[k].points.iter().step_by(25).copied().collect();
        let clean = icp.fits(&cloud)[k];
        // One false contact 20 cm away from the box.
        cloud.push([0.2, 0.2, 0.05]);
        let noisy = icp.fits(&cloud)[k];
        let n = cloud.len() as f64;
        let expected = ((clean.rms.powi(2) * (n - 1.0) + REJECT_M * REJECT_M) / n).sqrt();
        assert!((noisy.rms - expected).abs() < 2e-4, "{noisy:?} against {expected}");
        assert!((noisy.inliers - (n - 1.0) / n).abs() < 1e-9);
    }

    #[test]
    fn the_four_unknowns_solve_exactly_and_a_singular_system_is_refused() {
        let a = [[4.0, 1.0, 0.0, 0.0], [1.0, 3.0, 0.0, 0.0], [0.0, 0.0, 2.0, 0.0], [0.0, 0.0, 0.0, 1.0]];
        let x = solve4(a, [1.0, 2.0, 4.0, -1.0]).unwrap();
        assert!((x[0] - 1.0 / 11.0).abs() < 1e-12 && (x[1] - 7.0 / 11.0).abs() < 1e-12 && x[2] == 2.0 && x[3] == -1.0);
        assert!(solve4([[0.0; 4]; 4], [1.0; 4]).is_none());
    }

    #[test]
    fn a_tracked_cloud_is_judged_as_a_fresh_search_would_and_a_different_cloud_starts_afresh() {
        let objects = Object3::paper_set();
        let mut icp = Icp3::new(&objects, config());
        let fresh = Icp3::new(&objects, config());
        // The cracker box's samples, turned and moved, fed one contact at a time.
        let object = objects.iter().position(|o| o.name == "CrackerBox").unwrap();
        let (s, c) = 1.3f64.sin_cos();
        let cloud: Vec<Contact> = fresh.models[object]
            .points
            .iter()
            .zip(&fresh.models[object].normals)
            .step_by(20)
            .map(|(p, n)| Contact {
                point: Vec3::new((c * p[0] - s * p[1] + 0.02) as f32, (s * p[0] + c * p[1]) as f32, p[2] as f32),
                normal: Vec3::new((c * n[0] - s * n[1]) as f32, (s * n[0] + c * n[1]) as f32, n[2] as f32),
            })
            .collect();
        let mut last = None;
        for k in 1..=cloud.len() {
            last = icp.judge(&[&cloud[..k]]).unwrap().pop();
        }
        let tracked = last.unwrap();
        let searched = fresh.judge_points(
            &cloud.iter().map(|k| [k.point.x as f64, k.point.y as f64, k.point.z as f64]).collect::<Vec<_>>(),
        );
        assert!(tracked.confident && tracked.best == object, "{tracked:?}");
        assert_eq!((tracked.best, tracked.confident), (searched.best, searched.confident));
        // Another cloud with the same first contact is not taken for its continuation.
        let other: Vec<Contact> = std::iter::once(cloud[0])
            .chain((0..20).map(|k| Contact { point: Vec3::new(0.3, 0.01 * k as f32, 0.1), normal: Vec3::X }))
            .collect();
        let j = icp.judge(&[&other]).unwrap().pop().unwrap();
        let points: Vec<[f64; 3]> =
            other.iter().map(|k| [k.point.x as f64, k.point.y as f64, k.point.z as f64]).collect();
        assert_eq!(j, fresh.judge_points(&points), "judged as a fresh search judges it");
    }
}
