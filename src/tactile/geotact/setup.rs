//! How a GEOTACT run opens ([`TrialTask`]): its methods and bed checked, its bed settled (or
//! from the cache) with the force filter calibrated in it, its drivers; nothing judges, a grasp
//! that lifts the object succeeds.

use super::course::BinCourse;
use super::trials::Course;
use crate::jobs::Progress;
use crate::tactile::monitor::{self, Monitor};
use crate::tactile::runs::{self, DiscriminatorInfo, RunMeta};
use crate::tactile::setup::{FirstUse, RunRequest, Work, new_meta, same_objects};
use crate::tactile::task::TrialTask;
use crate::tactile::trials::{self, DiscriminatorKind, EpisodeRecord, Method};
use anyhow::{Result, bail};
use std::path::{Path, PathBuf};

/// GEOTACT, for the trials machinery.
pub struct Geotact;

impl TrialTask for Geotact {
    fn about(&self) -> &'static str {
        "geotact: retrieve one of the thesis's seven objects (cube, long cuboid, ball, pentagram, L-shape and two YCB cans) buried in a bin of glass grains, a parallel gripper with \
         two tactile fingers moving 1 cm or turning 15° at a time, then grasping (GEOTACT); success is the \
         object lifted."
    }

    fn about_method(&self, method: &str) -> &'static str {
        super::trials::about(method)
    }

    fn about_noise(&self) -> &'static str {
        "GEOTACT's trials read the fingers with the training's noise (±1 cm, ±0.2 N), as the thesis evaluates both its tables."
    }

    fn methods(&self) -> Vec<Method> {
        super::trials::METHODS.iter().filter_map(|m| super::trials::method(m).ok()).collect()
    }

    // GEOTACT's trials always read the fingers with the training's noise: no setting.
    fn noises(&self) -> &'static [f64] {
        &[0.0]
    }

    fn noise_text(&self, _: f64) -> String {
        "±1 cm, ±0.2 N".into()
    }

    fn paper(&self, method: &str, label: &str, _noise: f64) -> Option<(f64, f64)> {
        let bed = label.strip_prefix("bed ").unwrap_or(label);
        super::trials::paper(method, bed).map(|s| (f64::NAN, s))
    }

    fn discriminator_format(&self) -> Option<&'static str> {
        None
    }

    fn check(&self, r: &RunRequest) -> Result<Method> {
        let method = super::trials::method(&r.method)?;
        if r.noise != 0.0 {
            bail!("--noise: GEOTACT's trials always read the fingers with the training's noise (±1 cm, ±0.2 N)");
        }
        if r.episodes == 0 {
            bail!("--episodes 0: a run needs at least one episode");
        }
        if r.objects.is_some() || r.discriminator.is_some() {
            bail!(
                "--task geotact runs on its seven built-in objects, and nothing judges: no --objects, no --discriminator"
            );
        }
        super::BedConfig::by_name(r.bed.as_deref().unwrap_or(super::DEFAULT_BED))?;
        match (method.explorer, &r.policy) {
            ("ppo", Some(p)) => {
                let head: super::policy::Checkpoint = crate::intent::store::load_header(
                    &p.join("checkpoint.json"),
                    super::policy::FORMAT,
                    |c: &super::policy::Checkpoint| &c.format,
                )?;
                if head.variant() != method.name {
                    bail!("--policy {}: a {} checkpoint, not {}", p.display(), head.variant(), method.name);
                }
            }
            ("ppo", None) => bail!(
                "{}: give the policy's checkpoint (--policy DIR; `orthotact trials train-geotact --variant {}` makes one)",
                method.name,
                method.name
            ),
            (_, Some(_)) => bail!("--policy: {} does not use a learnt policy", method.name),
            _ => {}
        }
        Ok(method)
    }

    fn first_use(&self, _: &RunRequest, _: &Path) -> Result<Option<FirstUse>> {
        Ok(None)
    }

    fn describe(&self, r: &RunRequest, method: Method, _: &Path) -> Result<RunMeta> {
        let bed = r.bed.clone().unwrap_or_else(|| super::DEFAULT_BED.into());
        let info = DiscriminatorInfo {
            kind: DiscriminatorKind::Lift,
            file: None,
            description: format!("none: an episode succeeds when its grasp lifts the object ({bed} bed)"),
        };
        let names = crate::tactile::geotact::objects::set().into_iter().map(|o| o.name).collect();
        let mut meta = new_meta(r, method, info, "built-in".into(), names);
        meta.bed = Some(bed);
        meta.world = Some(super::WORLD_VERSION);
        Ok(meta)
    }

    fn open(&self, meta: &RunMeta, dir: &Path, data_dir: &Path, parallel: usize) -> Result<Box<dyn Work>> {
        Ok(Box::new(geotact_course(meta, dir, data_dir, parallel)?))
    }

    fn replay(
        &self,
        meta: RunMeta,
        episodes: Vec<EpisodeRecord>,
        dir: &Path,
        data_dir: &Path,
        discriminator: Option<&Path>,
    ) -> Result<Monitor> {
        if discriminator.is_some() {
            bail!("--discriminator: nothing judges a GEOTACT run");
        }
        // Replays play the stored moves: the run's policy is not needed.
        let meta = RunMeta { policy: None, method: "a2g".into(), ..meta };
        let course = geotact_course(&meta, dir, data_dir, 1)?;
        Monitor::replaying(&meta.method, Box::new(BinCourse::new(course)), episodes)
    }
}

impl Work for Course {
    fn into_course(self: Box<Self>) -> Box<dyn monitor::Course> {
        Box::new(BinCourse::new(Course { parallel: 1, ..*self }))
    }

    fn run(
        self: Box<Self>,
        todo: &[usize],
        progress: &Progress,
        finished: &mut dyn FnMut(EpisodeRecord) -> Result<bool>,
    ) -> Result<()> {
        progress.note(format!(
            "{} bed: {} grains, force filter {:.2} N",
            self.bed.name,
            self.grains.len(),
            self.threshold
        ));
        trials::run(&*self, &mut (), todo, finished)
    }
}

/// Where settled GEOTACT beds are cached.
pub fn beds_dir(data_dir: &Path) -> PathBuf {
    runs::runs_dir(data_dir).join("geotact-beds")
}

/// The settled bed of `seed` and the force filter's threshold calibrated in it, both from the
/// cache when they are there (settling the paper bed takes minutes).
pub fn geotact_bed(bed: &super::BedConfig, seed: u64, data_dir: &Path) -> Result<(Vec<[f32; 3]>, f32)> {
    let cache = beds_dir(data_dir);
    let grains = super::bed::settled(bed, seed, Some(&cache))?;
    let threshold = super::calibrate::cached_threshold(bed, seed, &grains, Some(&cache))?;
    Ok((grains, threshold))
}

/// Settles a new GEOTACT run's bed into the cache before the run opens, so the console can do
/// it as a job and then open the watched run at once. Returns the threshold in newtons.
pub fn prepare_bed(r: &RunRequest, data_dir: &Path) -> Result<f64> {
    let bed = super::BedConfig::by_name(r.bed.as_deref().unwrap_or(super::DEFAULT_BED))?;
    Ok(geotact_bed(&bed, r.seed, data_dir)?.1 as f64)
}

/// A stored GEOTACT run's episodes: its bed settled (or from the cache), the filter calibrated
/// in it, and its drivers.
fn geotact_course(meta: &RunMeta, dir: &Path, data_dir: &Path, parallel: usize) -> Result<Course> {
    let objects = crate::tactile::geotact::objects::set();
    same_objects(meta, dir, objects.iter().map(|o| o.name.clone()).collect())?;
    if meta.world != Some(super::WORLD_VERSION) {
        bail!(
            "{}: made in GEOTACT world {:?}, this version's is {}: its episodes would not be the same",
            dir.display(),
            meta.world,
            super::WORLD_VERSION
        );
    }
    let bed = super::BedConfig::by_name(meta.bed.as_deref().unwrap_or(super::DEFAULT_BED))?;
    let (grains, threshold) = geotact_bed(&bed, meta.seed, data_dir)?;
    let net = match &meta.policy {
        Some(p) => Some(std::rc::Rc::new(super::policy::load(Path::new(p), &objects)?.0)),
        None => None,
    };
    let driver = super::trials::driver_factory(&meta.method, net)?;
    Ok(Course { objects, bed, grains, threshold, driver, seed: meta.seed, parallel })
}
