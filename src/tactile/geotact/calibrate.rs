//! The force filter's calibration and the bed's behaviour, measured as the thesis measured it:
//! drag the open gripper through the bed with no object and take the largest force a finger read
//! (the threshold a pushing contact must pass), then push an object and read what a finger feels
//! when it meets one. The same runs time the bed against the clock.

use super::bed::{self, BedConfig};
use super::world::{Gripper, World};
use crate::tactile::tandem3d::Object3;
use anyhow::{Context, Result};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

/// Actions of each drag leg.
const DRAG_ACTIONS: usize = 12;

/// What the calibration measured in one bed.
#[derive(Debug, Clone, Serialize)]
pub struct Calibration {
    pub bed: String,
    pub grains: usize,
    pub grain_mm: f32,
    pub dt_ms: f32,
    /// The largest force a finger read while dragged through the empty bed (N): the threshold.
    pub drag_max_n: f32,
    pub drag_mean_n: f32,
    /// The filter's threshold this gives (N).
    pub threshold_n: f32,
    /// The median force on the pushing finger while it pushed the object (N).
    pub push_n: f32,
    /// How far the push moved the object (m).
    pub object_moved_m: f32,
    /// Simulated seconds per wall-clock second while dragging (1 is real time).
    pub real_time: f64,
    /// Wall-clock seconds settling the bed took (0 when it came from the cache).
    pub settle_s: f64,
}

/// The least threshold: on the tabletop nothing drags, and a light object slid across the
/// table pushes back with a few hundredths of a newton.
pub const MIN_THRESHOLD_N: f32 = 0.02;

/// The filter's threshold from a drag's largest force: the next whole newton above it, as the
/// thesis's rule (a drag of 2.3 N gives 3 N, one of 3.0 N gives 4 N).
pub fn threshold_of(drag_max_n: f32) -> f32 {
    if drag_max_n <= 0.0 { MIN_THRESHOLD_N } else { drag_max_n.floor() + 1.0 }
}

/// The drag through the empty bed `grains`: across the closing axis, then along it. Returns
/// every reading's magnitude and the simulated seconds per wall-clock second.
pub fn drag(config: &BedConfig, grains: &[[f32; 3]]) -> (Vec<f32>, f64) {
    let mut w = World::with_grains(config, grains);
    w.place_gripper(Gripper::open(-0.09, -0.08, 0.0));
    w.settle(0.1);
    let (t, sim0) = (Instant::now(), w.time);
    let mut forces = Vec::new();
    for (dx, dy) in [(0, 1), (1, 0)] {
        for _ in 0..DRAG_ACTIONS {
            let to = w.gripper.moved(dx, dy, 0);
            forces.extend(w.drive(to, super::world::MOVE_S).iter().map(|t| t.magnitude()));
        }
    }
    (forces, (w.time - sim0) as f64 / t.elapsed().as_secs_f64().max(1e-9))
}

/// The largest force a drag through the bed `grains` reads.
pub fn drag_max(config: &BedConfig, grains: &[[f32; 3]]) -> f32 {
    drag(config, grains).0.into_iter().fold(0.0, f32::max)
}

/// The force filter's threshold in the bed `grains` ([`threshold_of`] its drag's largest force).
pub fn drag_threshold(config: &BedConfig, grains: &[[f32; 3]]) -> f32 {
    threshold_of(drag_max(config, grains))
}

/// [`drag_threshold`] of the settled bed of `seed` (`grains`). The drag's largest force is kept
/// beside the bed's cache file (`.drag`, the measurement rather than the threshold, so a change of
/// the rule needs no new drag), so a run opened, resumed or replayed does not drag again. A cached
/// value that is not a force (not a number, negative, over 1000 N) is measured again and replaced.
pub fn cached_threshold(config: &BedConfig, seed: u64, grains: &[[f32; 3]], cache: Option<&Path>) -> Result<f32> {
    let Some(dir) = cache.filter(|_| !grains.is_empty()) else { return Ok(drag_threshold(config, grains)) };
    let path = bed::cache_path(dir, config, seed).with_extension("drag");
    if let Ok(text) = std::fs::read_to_string(&path) {
        match text.trim().parse::<f32>() {
            Ok(f) if f.is_finite() && (0.0..=1000.0).contains(&f) => return Ok(threshold_of(f)),
            _ => tracing::warn!("{}: `{}` is not a force in newtons; dragging again", path.display(), text.trim()),
        }
    }
    let f = drag_max(config, grains);
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    crate::session::fsutil::write_atomic(&path, format!("{f}\n").as_bytes())
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(threshold_of(f))
}

/// Drags, then pushes, in the settled bed of `seed`.
pub fn calibrate(config: &BedConfig, seed: u64, object: &Object3, cache: Option<&Path>) -> Result<Calibration> {
    config.check()?;
    let t = Instant::now();
    let grains = bed::settled(config, seed, cache)?;
    let settle_s = t.elapsed().as_secs_f64();
    let (forces, real_time) = drag(config, &grains);
    let drag_max_n = forces.iter().copied().fold(0.0, f32::max);
    let drag_mean_n = forces.iter().sum::<f32>() / forces.len().max(1) as f32;

    // The push: finger 0 meets the object's side and drives on into it.
    let mut w = World::with_grains(config, &grains);
    w.place_object(object, 0.06, 0.0, 0.0);
    let half = object.size.x / 2.0;
    let start_x = 0.06 - half - super::world::FINGER_RADIUS - 0.025 - super::world::OPEN_SPAN / 2.0;
    w.place_gripper(Gripper::open(start_x, 0.0, 0.0));
    w.settle(0.3);
    let (before, _) = w.object_pose().expect("placed");
    let mut pushing = Vec::new();
    for _ in 0..8 {
        let to = w.gripper.moved(1, 0, 0);
        let touch = w.drive(to, super::world::MOVE_S);
        if w.finger_holds_object(0) {
            pushing.push(touch[0].magnitude());
        }
    }
    let (after, _) = w.object_pose().expect("placed");
    pushing.sort_by(f32::total_cmp);
    Ok(Calibration {
        bed: config.name.clone(),
        grains: grains.len(),
        grain_mm: config.grain_radius * 2000.0,
        dt_ms: config.dt * 1000.0,
        drag_max_n,
        drag_mean_n,
        threshold_n: threshold_of(drag_max_n),
        push_n: pushing.get(pushing.len() / 2).copied().unwrap_or(0.0),
        object_moved_m: ((after[0] - before[0]).powi(2) + (after[1] - before[1]).powi(2)).sqrt(),
        real_time,
        settle_s,
    })
}

/// The calibrations as a Markdown table (docs/results.md's).
pub fn table(rows: &[Calibration]) -> String {
    let mut out = String::from(
        "| bed | grains | grain | step | speed (× real time) | drag max | drag mean | threshold | push | object moved | settle |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for c in rows {
        out.push_str(&format!(
            "| {} | {} | {:.0} mm | {:.1} ms | {:.2} | {:.2} N | {:.2} N | {:.2} N | {:.2} N | {:.1} cm | {:.0} s |\n",
            c.bed,
            c.grains,
            c.grain_mm,
            c.dt_ms,
            c.real_time,
            c.drag_max_n,
            c.drag_mean_n,
            c.threshold_n,
            c.push_n,
            c.object_moved_m * 100.0,
            c.settle_s
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_threshold_is_kept_beside_the_bed_and_measured_again_when_its_file_is_not_a_force() {
        let dir = tempfile::tempdir().unwrap();
        let config =
            BedConfig { name: "small".into(), grains: 60, grain_radius: 0.015, settle_s: 0.3, ..BedConfig::paper() };
        let grains = bed::settled(&config, 2, Some(dir.path())).unwrap();
        let measured = drag_threshold(&config, &grains);
        assert_eq!(cached_threshold(&config, 2, &grains, Some(dir.path())).unwrap(), measured);
        let path = bed::cache_path(dir.path(), &config, 2).with_extension("drag");
        std::fs::write(&path, "3.5\n").unwrap();
        assert_eq!(cached_threshold(&config, 2, &grains, Some(dir.path())).unwrap(), 4.0, "read back, not dragged");
        for bad in ["NaN", "inf", "-1", "5e9", "newtons"] {
            std::fs::write(&path, bad).unwrap();
            assert_eq!(cached_threshold(&config, 2, &grains, Some(dir.path())).unwrap(), measured, "{bad}");
        }
        // The next whole newton above the drag's largest force.
        assert_eq!([2.3, 3.0, 0.4].map(threshold_of), [3.0, 4.0, 1.0]);
        assert_eq!(threshold_of(0.0), MIN_THRESHOLD_N);
        // The tabletop has no bed to keep it beside.
        assert_eq!(cached_threshold(&BedConfig::tabletop(), 2, &[], Some(dir.path())).unwrap(), MIN_THRESHOLD_N);
    }
}
