//! The granular bed: how many grains of what size in which bin, the physics settings that run it,
//! and the settled bed of a seed, poured once and cached (settling is the expensive part).

use super::world::World;
use anyhow::{Context, Result, bail};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Half the bin's inner width: every bed's bin is 40 × 40 cm (the gripper turning about a finger
/// near the centre needs 15 cm on every side).
pub const BIN_HALF: f32 = 0.2;

/// A bed's grains and the physics settings it runs at.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BedConfig {
    /// `paper`, `cpu`, … (what `--bed` names).
    pub name: String,
    pub grains: usize,
    pub grain_radius: f32,
    /// Half the bin's inner width ([`BIN_HALF`] for the built-in beds).
    pub bin_half: f32,
    /// The physics step (s).
    pub dt: f32,
    pub solver_iterations: usize,
    /// The contacts' natural frequency (Hz): stiffer contacts need shorter steps.
    pub contact_hz: f32,
    /// Glass beads: 2500 kg/m³.
    pub grain_density: f32,
    pub friction: f32,
    pub object_friction: f32,
    /// Linear and angular damping of the grains (rapier's units, 1/s): stands in for the
    /// rolling resistance rapier lacks, so a bed comes to rest.
    pub grain_damping: f32,
    /// Seconds of settling after the pour.
    pub settle_s: f32,
}

impl BedConfig {
    /// The thesis's bed: 4000 spheres of 14 mm in a 40 × 40 cm bin (about 6 cm deep), at
    /// rapier's default 60 Hz step.
    pub fn paper() -> BedConfig {
        BedConfig {
            name: "paper".into(),
            grains: 4000,
            grain_radius: 0.007,
            bin_half: BIN_HALF,
            dt: 1.0 / 60.0,
            solver_iterations: 4,
            contact_hz: 30.0,
            grain_density: 2500.0,
            friction: 0.5,
            object_friction: 0.8,
            grain_damping: 0.5,
            settle_s: 1.5,
        }
    }

    /// The bed this machine runs faster than real time on one core (docs/results.md's table): the
    /// same bin and depth in grains of 20 mm.
    pub fn cpu() -> BedConfig {
        let r = 0.01;
        BedConfig { name: "cpu".into(), grains: scaled_count(4000, 0.007, r), grain_radius: r, ..BedConfig::paper() }
    }

    /// No grains: the curriculum's cheap first stage.
    pub fn tabletop() -> BedConfig {
        BedConfig { name: "tabletop".into(), grains: 0, settle_s: 0.0, ..BedConfig::paper() }
    }

    pub fn by_name(name: &str) -> Result<BedConfig> {
        match name {
            "paper" => Ok(BedConfig::paper()),
            "cpu" => Ok(BedConfig::cpu()),
            "tabletop" => Ok(BedConfig::tabletop()),
            other => bail!("unknown bed `{other}` (paper, cpu or tabletop)"),
        }
    }

    pub fn length_unit(&self) -> f32 {
        // Rapier scales its tolerances by this: the grain, or the finger on the tabletop.
        if self.grains == 0 { 0.02 } else { 2.0 * self.grain_radius }
    }

    pub fn wall_height(&self) -> f32 {
        0.25
    }

    /// The bed's depth once settled, about (a random close packing fills 62 % of its volume).
    pub fn depth(&self) -> f32 {
        let v = self.grains as f32 * 4.0 / 3.0 * std::f32::consts::PI * self.grain_radius.powi(3);
        v / 0.62 / (2.0 * self.bin_half).powi(2)
    }

    /// The ranges a bed's numbers may take (a configuration read from a file is checked).
    pub fn check(&self) -> Result<()> {
        let finite = |what: &str, v: f32, lo: f32, hi: f32| -> Result<()> {
            if !v.is_finite() || v < lo || v > hi {
                bail!("bed `{}`: {what} = {v} is outside {lo}–{hi}", self.name);
            }
            Ok(())
        };
        if self.grains > 50_000 {
            bail!("bed `{}`: {} grains (at most 50000)", self.name, self.grains);
        }
        finite("grain_radius", self.grain_radius, 0.002, 0.05)?;
        finite("bin_half", self.bin_half, 0.1, 1.0)?;
        finite("dt", self.dt, 1e-4, 0.05)?;
        finite("contact_hz", self.contact_hz, 1.0, 1000.0)?;
        finite("grain_density", self.grain_density, 10.0, 20_000.0)?;
        finite("friction", self.friction, 0.0, 2.0)?;
        finite("object_friction", self.object_friction, 0.0, 2.0)?;
        finite("grain_damping", self.grain_damping, 0.0, 100.0)?;
        finite("settle_s", self.settle_s, 0.0, 60.0)?;
        if !(1..=64).contains(&self.solver_iterations) {
            bail!("bed `{}`: solver_iterations = {} is outside 1–64", self.name, self.solver_iterations);
        }
        if self.depth() > 0.15 {
            bail!(
                "bed `{}`: {} grains fill the bin {:.0} cm deep (at most 15)",
                self.name,
                self.grains,
                self.depth() * 100.0
            );
        }
        Ok(())
    }

    /// A short fingerprint of everything that shapes a settled bed (its cache key).
    pub fn fingerprint(&self) -> String {
        use sha2::Digest;
        let json = serde_json::to_string(self).expect("a bed configuration serialises");
        let d = sha2::Sha256::digest(json.as_bytes());
        d.iter().take(6).map(|b| format!("{b:02x}")).collect()
    }
}

/// As many grains of radius `r` as fill the volume `n` grains of radius `r0` do.
pub fn scaled_count(n: usize, r0: f32, r: f32) -> usize {
    (n as f32 * (r0 / r).powi(3)).round() as usize
}

/// The grains before settling: a jittered lattice from the floor up, fixed by the seed.
pub fn pour(config: &BedConfig, seed: u64) -> Vec<[f32; 3]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6265_6400);
    let r = config.grain_radius;
    let pitch = 2.0 * r * 1.08;
    let per_row = ((2.0 * config.bin_half - 2.0 * r) / pitch).floor().max(1.0) as usize;
    let start = -config.bin_half + r + 0.5 * (2.0 * config.bin_half - 2.0 * r - (per_row - 1) as f32 * pitch);
    let mut out = Vec::with_capacity(config.grains);
    let mut k = 0usize;
    while out.len() < config.grains {
        let layer = k / (per_row * per_row);
        let (i, j) = ((k / per_row) % per_row, k % per_row);
        let jitter = 0.03 * r;
        out.push([
            start + i as f32 * pitch + rng.random_range(-jitter..jitter),
            start + j as f32 * pitch + rng.random_range(-jitter..jitter),
            r * 1.05 + layer as f32 * pitch,
        ]);
        k += 1;
    }
    out
}

/// Pours the bed of `seed` and lets it settle.
pub fn settle(config: &BedConfig, seed: u64) -> Vec<[f32; 3]> {
    let mut w = World::with_grains(config, &pour(config, seed));
    w.settle(config.settle_s);
    w.grain_positions()
}

/// Where the settled bed of `seed` is cached under `dir`.
pub fn cache_path(dir: &Path, config: &BedConfig, seed: u64) -> PathBuf {
    let name: String = config.name.chars().map(|c| if c.is_ascii_alphanumeric() { c } else { '-' }).collect();
    dir.join(format!("{name}-{}-seed{seed}.bed", config.fingerprint()))
}

const MAGIC: &[u8; 8] = b"OTBED01\n";

/// The settled bed of `seed`: from the cache in `dir` when it holds this configuration's, poured
/// and settled (then cached) otherwise. A damaged cache file is settled again and replaced.
pub fn settled(config: &BedConfig, seed: u64, dir: Option<&Path>) -> Result<Vec<[f32; 3]>> {
    if config.grains == 0 {
        return Ok(Vec::new());
    }
    let Some(dir) = dir else { return Ok(settle(config, seed)) };
    let path = cache_path(dir, config, seed);
    match std::fs::symlink_metadata(&path) {
        // Damaged, the wrong size, not a regular file: not this bed, settled again.
        Ok(_) => {
            match crate::files::read_regular(&path, 16 + 12 * config.grains as u64).and_then(|b| decode(&b, config)) {
                Ok(p) => return Ok(p),
                Err(e) => tracing::warn!("{}: {e:#}; settling the bed again", path.display()),
            }
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
    }
    let positions = settle(config, seed);
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    crate::session::fsutil::write_atomic(&path, &encode(&positions))
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(positions)
}

pub fn encode(positions: &[[f32; 3]]) -> Vec<u8> {
    let mut out = Vec::with_capacity(16 + positions.len() * 12);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&(positions.len() as u64).to_le_bytes());
    for p in positions {
        for v in p {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

/// A cached bed, checked: every grain of the configuration (settling keeps them all), each
/// coordinate finite and inside the bin, and no two grains in one place (a settled bed's spheres
/// touch, they do not sit inside each other).
pub fn decode(bytes: &[u8], config: &BedConfig) -> Result<Vec<[f32; 3]>> {
    if bytes.len() < 16 || &bytes[..8] != MAGIC {
        bail!("not a settled bed (bad header)");
    }
    let n = u64::from_le_bytes(bytes[8..16].try_into().expect("8 bytes"));
    if n != config.grains as u64 || bytes.len() as u64 != 16 + n.saturating_mul(12) {
        bail!("{} bytes holding {n} grains: this bed has {}", bytes.len(), config.grains);
    }
    let n = n as usize;
    let lim = config.bin_half + config.grain_radius;
    let mut out = Vec::with_capacity(n);
    for (i, c) in bytes[16..].chunks_exact(12).enumerate() {
        let p: [f32; 3] = [0, 1, 2].map(|k| f32::from_le_bytes(c[4 * k..4 * k + 4].try_into().expect("4 bytes")));
        let ok = p.iter().all(|v| v.is_finite())
            && p[0].abs() <= lim
            && p[1].abs() <= lim
            && (-config.grain_radius..=config.wall_height()).contains(&p[2]);
        if !ok {
            bail!("grain {i} at {p:?} is outside the bin");
        }
        out.push(p);
    }
    if let Some((i, j)) = overlapping(&out, 0.5 * config.grain_radius) {
        bail!("grains {i} and {j} are at one place ({:?}): not a settled bed", out[i]);
    }
    Ok(out)
}

/// Two grains whose centres are closer than `d`, found through a grid of cells of side `d`.
fn overlapping(grains: &[[f32; 3]], d: f32) -> Option<(usize, usize)> {
    let cell = |p: &[f32; 3]| p.map(|v| (v / d).floor() as i32);
    let mut grid: std::collections::HashMap<[i32; 3], Vec<usize>> = std::collections::HashMap::new();
    for (j, p) in grains.iter().enumerate() {
        let c = cell(p);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let near = grid.get(&[c[0] + dx, c[1] + dy, c[2] + dz]).into_iter().flatten();
                    for &i in near {
                        let q = grains[i];
                        if (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f32>() < d * d {
                            return Some((i, j));
                        }
                    }
                }
            }
        }
        grid.entry(c).or_default().push(j);
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn small() -> BedConfig {
        BedConfig { name: "small".into(), grains: 60, grain_radius: 0.015, settle_s: 0.3, ..BedConfig::paper() }
    }

    #[test]
    fn a_settled_bed_is_cached_read_back_the_same_and_settled_again_when_damaged() {
        let dir = tempfile::tempdir().unwrap();
        let config = small();
        let first = settled(&config, 7, Some(dir.path())).unwrap();
        assert_eq!(first.len(), 60);
        assert_eq!(first, settle(&config, 7), "settling is deterministic");
        // Settled: every grain on or above the floor, none left floating at its pour height.
        assert!(first.iter().all(|p| p[2] > 0.0 && p[2] < 0.1), "{first:?}");
        let path = cache_path(dir.path(), &config, 7);
        assert_eq!(settled(&config, 7, Some(dir.path())).unwrap(), first, "from the cache");
        // Another configuration has its own file.
        let other = BedConfig { friction: 0.3, ..config.clone() };
        assert_ne!(cache_path(dir.path(), &other, 7), path);
        // A torn or poisoned cache is replaced by a fresh settling.
        let mut bytes = std::fs::read(&path).unwrap();
        bytes[16..20].copy_from_slice(&f32::NAN.to_le_bytes());
        std::fs::write(&path, &bytes).unwrap();
        assert_eq!(settled(&config, 7, Some(dir.path())).unwrap(), first);
        std::fs::write(&path, &bytes[..40]).unwrap();
        assert_eq!(settled(&config, 7, Some(dir.path())).unwrap(), first);
        assert_eq!(std::fs::read(&path).unwrap(), encode(&first), "rewritten whole");
    }

    #[test]
    fn a_cached_bed_is_refused_with_the_reason_when_a_grain_is_outside_the_bin() {
        let config = small();
        let mut grains = settle(&config, 3);
        assert_eq!(decode(&encode(&grains), &config).unwrap(), grains);
        grains[2] = [0.5, 0.0, 0.02];
        assert!(decode(&encode(&grains), &config).unwrap_err().to_string().contains("grain 2"));
        grains[2] = [0.0, 0.0, f32::INFINITY];
        assert!(decode(&encode(&grains), &config).is_err());
        assert!(decode(b"OTBED01\n", &config).is_err());
        // No grains, too many, every grain at one point: not this bed.
        assert!(decode(&encode(&[]), &config).unwrap_err().to_string().contains("this bed has 60"));
        assert!(decode(&encode(&vec![[0.0, 0.0, 0.02]; 61]), &config).unwrap_err().to_string().contains("61 grains"));
        let one_point = decode(&encode(&vec![[0.0, 0.0, 0.02]; 60]), &config).unwrap_err().to_string();
        assert!(one_point.contains("grains 0 and 1 are at one place"), "{one_point}");
    }

    #[test]
    fn a_cache_with_no_grains_or_all_at_one_point_is_settled_again() {
        let dir = tempfile::tempdir().unwrap();
        let config = small();
        let path = cache_path(dir.path(), &config, 5);
        std::fs::write(&path, encode(&[])).unwrap();
        let fresh = settle(&config, 5);
        assert_eq!(settled(&config, 5, Some(dir.path())).unwrap(), fresh);
        std::fs::write(&path, encode(&vec![[0.01, 0.0, 0.02]; 60])).unwrap();
        assert_eq!(settled(&config, 5, Some(dir.path())).unwrap(), fresh);
        assert_eq!(std::fs::read(&path).unwrap(), encode(&fresh), "replaced");
    }

    #[test]
    fn a_bed_configuration_out_of_range_is_refused_naming_the_field() {
        assert!(BedConfig::paper().check().is_ok() && BedConfig::cpu().check().is_ok());
        let bad = BedConfig { dt: f32::NAN, ..BedConfig::paper() };
        assert!(bad.check().unwrap_err().to_string().contains("dt"));
        let deep = BedConfig { grains: 40_000, ..BedConfig::paper() };
        assert!(deep.check().unwrap_err().to_string().contains("deep"));
        assert!(BedConfig::by_name("sand").unwrap_err().to_string().contains("paper, cpu or tabletop"));
        // The paper's bed is its 4000 spheres of 14 mm; the CPU bed fills the same volume.
        let (p, c) = (BedConfig::paper(), BedConfig::cpu());
        assert_eq!((p.grains, p.grain_radius * 2.0), (4000, 0.014));
        assert!((p.depth() - c.depth()).abs() < 0.002, "{} vs {}", p.depth(), c.depth());
    }

    proptest! {
        #[test]
        fn decoding_any_bytes_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
            let config = small();
            let mut framed = MAGIC.to_vec();
            framed.extend_from_slice(&bytes);
            if let Ok(p) = decode(&framed, &config) {
                prop_assert!(p.len() <= config.grains);
                prop_assert!(p.iter().flatten().all(|v| v.is_finite()));
            }
            let _ = decode(&bytes, &config);
        }
    }
}
