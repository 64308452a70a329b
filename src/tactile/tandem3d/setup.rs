//! How a TANDEM3D run opens ([`TrialTask`]): its methods and checkpoint checked, the ten YCB
//! objects in the world it ran in, its PointNet++ (trained once on first use), edge-ICP or the
//! agent's own answer as its judge, its explorers.

use super::cotrain::{PpoExplorer3, Tandem3};
use super::course::CloudCourse;
use super::icp::{self as icp3, Icp3};
use super::pointnet::{self, Collection3, PointNet, PointNetConfig, PointNetFile};
use super::trials::{Batch3, ExplorerFactory3, Judge3};
use super::{Noise3, Object3};
use crate::jobs::Progress;
use crate::tactile::cotrain::CoTask;
use crate::tactile::discriminator::Undecided;
use crate::tactile::fit::TrainConfig;
use crate::tactile::monitor::{Course, Monitor};
use crate::tactile::runs::{DiscriminatorInfo, RunMeta};
use crate::tactile::setup::{
    FirstUse, RunRequest, Work, check_common, check_policy, default_pointnet, icp_description, new_meta, same_objects,
};
use crate::tactile::task::TrialTask;
use crate::tactile::trials::{self, DiscriminatorKind, EpisodeRecord, Method};
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

/// TANDEM3D, for the trials machinery.
pub struct Tandem3d;

impl TrialTask for Tandem3d {
    fn about(&self) -> &'static str {
        "tandem3d: identify one of ten YCB objects by touch, a 6-DOF finger moving 1 cm or turning 15° at a \
         time (TANDEM3D); judged by PointNet++ on the contacts."
    }

    fn about_method(&self, method: &str) -> &'static str {
        super::explorers::about(method)
    }

    fn about_noise(&self) -> &'static str {
        "How often a reading without a touch is a false contact; 0.1 % comes with 2 mm of localisation noise, \
         0.025 % with 0.5 mm, the thesis's two settings."
    }

    fn methods(&self) -> Vec<Method> {
        super::trials::METHODS.to_vec()
    }

    fn noises(&self) -> &'static [f64] {
        &[0.00025, 0.001, 0.0]
    }

    fn paper(&self, method: &str, _label: &str, noise: f64) -> Option<(f64, f64)> {
        super::trials::paper(method, noise)
    }

    fn discriminator_format(&self) -> Option<&'static str> {
        Some(pointnet::FORMAT)
    }

    fn check(&self, r: &RunRequest) -> Result<Method> {
        check_common(r)?;
        let Some(method) = super::trials::METHODS.iter().find(|m| m.name == r.method) else {
            let names: Vec<&str> = super::trials::METHODS.iter().map(|m| m.name).collect();
            bail!("--task tandem3d: unknown method `{}` (one of {})", r.method, names.join(", "));
        };
        if r.objects.is_some() {
            bail!("--task tandem3d runs on the ten built-in YCB objects: no --objects");
        }
        check_policy(r, method, <Tandem3 as CoTask>::FORMAT, || {
            Ok(Object3::paper_set().into_iter().map(|o| o.name).collect())
        })?;
        Ok(*method)
    }

    fn first_use(&self, r: &RunRequest, data_dir: &Path) -> Result<Option<FirstUse>> {
        let file = default_pointnet(data_dir);
        let pointnet = self.check(r)?.discriminator == DiscriminatorKind::PointNet;
        let uses_default = pointnet && r.discriminator.is_none() && r.policy.is_none();
        Ok((uses_default && !file.exists()).then_some(FirstUse::PointNet(file)))
    }

    fn describe(&self, r: &RunRequest, method: Method, data_dir: &Path) -> Result<RunMeta> {
        let objects = Object3::paper_set();
        let info = match method.discriminator {
            DiscriminatorKind::Icp => DiscriminatorInfo {
                kind: DiscriminatorKind::Icp,
                file: None,
                description: icp_description(&icp3::config(), Some(icp3::MODEL_POINTS)),
            },
            DiscriminatorKind::None => DiscriminatorInfo {
                kind: DiscriminatorKind::None,
                file: None,
                description: "none: the agent names the object".into(),
            },
            _ => {
                let own = r.policy.as_ref().map(|p| p.join("discriminator.json"));
                let file = r.discriminator.clone().or(own).unwrap_or_else(|| default_pointnet(data_dir));
                let (_, header) = load_pointnet(&file, &objects)?;
                DiscriminatorInfo {
                    kind: DiscriminatorKind::PointNet,
                    file: Some(file.display().to_string()),
                    description: pointnet_description(&header),
                }
            }
        };
        let names = objects.iter().map(|o| o.name.clone()).collect();
        let mut meta = new_meta(r, method, info, "built-in".into(), names);
        meta.world = Some(super::WORLD_VERSION);
        Ok(meta)
    }

    fn open(&self, meta: &RunMeta, dir: &Path, _: &Path, parallel: usize) -> Result<Box<dyn Work>> {
        let objects = run_objects3(meta, dir)?;
        let (judge, explorer) = tools3(meta, &objects, dir, None, false)?;
        let batch = Batch3 { objects, explorer, noise: Noise3::of_rate(meta.noise), seed: meta.seed, parallel };
        Ok(Box::new(Judged3 { batch, judge }))
    }

    fn replay(
        &self,
        meta: RunMeta,
        episodes: Vec<EpisodeRecord>,
        dir: &Path,
        _: &Path,
        discriminator: Option<&Path>,
    ) -> Result<Monitor> {
        let objects = run_objects3(&meta, dir)?;
        let (judge, explorer) = tools3(&meta, &objects, dir, discriminator, true)?;
        let batch = Batch3 { objects, explorer, noise: Noise3::of_rate(meta.noise), seed: meta.seed, parallel: 1 };
        Monitor::replaying(&meta.method, Box::new(CloudCourse::new(batch, judge)), episodes)
    }
}

/// A TANDEM3D run's episodes and their judge.
struct Judged3 {
    batch: Batch3,
    judge: Box<Judge3>,
}

impl Work for Judged3 {
    fn into_course(self: Box<Self>) -> Box<dyn Course> {
        let Judged3 { batch, judge } = *self;
        Box::new(CloudCourse::new(Batch3 { parallel: 1, ..batch }, judge))
    }

    fn run(
        self: Box<Self>,
        todo: &[usize],
        _: &Progress,
        finished: &mut dyn FnMut(EpisodeRecord) -> Result<bool>,
    ) -> Result<()> {
        let Judged3 { batch, mut judge } = *self;
        trials::run(&batch, &mut *judge, todo, finished)
    }
}

/// A stored TANDEM3D run's judge (its own, or `discriminator`'s PointNet++ for a replay) and
/// the factory of its explorers (its checkpoint's policy, or its heuristic). A `replay` plays
/// the stored moves: it needs no explorer, so a moved checkpoint does not stop it.
fn tools3(
    meta: &RunMeta,
    objects: &[Object3],
    dir: &Path,
    discriminator: Option<&Path>,
    replay: bool,
) -> Result<(Box<Judge3>, ExplorerFactory3)> {
    let Some(method) = super::trials::METHODS.iter().find(|m| m.name == meta.method) else {
        bail!("{}: `{}` is not a TANDEM3D method this version runs", dir.display(), meta.method);
    };
    let judge: Box<Judge3> = match (discriminator, meta.discriminator.kind) {
        (Some(file), _) => Box::new(load_pointnet(file, objects)?.0),
        (None, DiscriminatorKind::PointNet) => {
            let file = meta
                .discriminator
                .file
                .as_deref()
                .with_context(|| format!("{}: run.json names no PointNet++ file", dir.display()))?;
            Box::new(load_pointnet(Path::new(file), objects)?.0)
        }
        (None, DiscriminatorKind::Icp) => Box::new(Icp3::new(objects, icp3::config())),
        (None, DiscriminatorKind::None) => Box::new(Undecided { objects: objects.len() }),
        (None, other) => bail!("{}: a TANDEM3D run judged by {other:?}", dir.display()),
    };
    let factory: ExplorerFactory3 = match (&meta.policy, method.explorer) {
        _ if replay => super::trials::heuristic_factory("random-walk"),
        (Some(policy), _) => {
            let task = Tandem3 { objects };
            let device = crate::learn::default_device();
            let net = std::rc::Rc::new(crate::tactile::cotrain::load_checkpoint(&task, Path::new(policy), device)?.0);
            Box::new(move |seed| Ok(Box::new(PpoExplorer3::new(net.clone(), seed)) as _))
        }
        (None, "ppo") => bail!("{}: run.json names no policy for {}", dir.display(), meta.method),
        (None, explorer) => super::trials::heuristic_factory(explorer),
    };
    Ok((judge, factory))
}

/// The built-in YCB objects, checked against those a run started with, in the world it ran in.
fn run_objects3(meta: &RunMeta, dir: &Path) -> Result<Vec<Object3>> {
    if meta.world != Some(super::WORLD_VERSION) {
        bail!(
            "{}: made in TANDEM3D world {} and this version's is {}: its episodes would not be the same \
             (the table still reads it; start a new run to resume or replay)",
            dir.display(),
            meta.world.unwrap_or(1),
            super::WORLD_VERSION
        );
    }
    let objects = Object3::paper_set();
    same_objects(meta, dir, objects.iter().map(|o| o.name.clone()).collect())?;
    Ok(objects)
}

/// `trials train-discriminator --task tandem3d`: PointNet++ (`config`) on the clouds of
/// `collection`, `epochs` at most (the best held-out epoch kept), written to `out`.
pub fn train_pointnet(
    config: &str,
    collection: Collection3,
    epochs: usize,
    seed: i64,
    out: &Path,
    progress: &Progress,
) -> Result<(PathBuf, PointNetFile)> {
    let objects = Object3::paper_set();
    let config = PointNetConfig::by_name(config, objects.len() as i64)?;
    let training = TrainConfig { epochs, seed, batch: 32, patience: 3, ..Default::default() };
    let (_, header, path) = pointnet::train_discriminator(&objects, config, collection, training, out, progress)?;
    Ok((path, header))
}

pub fn train_first_pointnet(file: &Path, collection: Collection3, progress: &Progress) -> Result<f64> {
    let objects = Object3::paper_set();
    // The better budget's figures are docs/results.md's `pointnet-long` (241 s, held-out 63.8 %
    // against the first use's 40.4 %).
    progress.note(format!(
        "no TANDEM3D discriminator yet: training a quick PointNet++ once ({} episodes of {}, about 25 s in a \
         release build), saved as {}; a better one takes about 4 min: `orthotact trials train-discriminator \
         --task tandem3d --episodes 2000 --per-episode 20 --max-actions 2000 --epochs 20 --out {}`",
        collection.episodes,
        collection.explorers.join(", "),
        file.display(),
        file.display()
    ));
    let training = TrainConfig { epochs: 8, batch: 32, patience: 3, ..Default::default() };
    let config = PointNetConfig::small(objects.len() as i64);
    let (_, header, _) = pointnet::train_discriminator(&objects, config, collection, training, file, progress)?;
    let accuracy = header.report.epochs[header.report.best_epoch].validation_accuracy;
    progress.note(format!("trained: held-out accuracy {:.1} % over all partial clouds", accuracy * 100.0));
    Ok(accuracy)
}

/// A PointNet++ discriminator file, checked against the objects it is to judge.
pub fn load_pointnet(file: &Path, objects: &[Object3]) -> Result<(PointNet, PointNetFile)> {
    if !file.exists() {
        bail!(
            "no TANDEM3D discriminator at {}: a first run trains the default one, or pass --discriminator FILE",
            file.display()
        );
    }
    pointnet::load(file, objects)
}

fn pointnet_description(f: &PointNetFile) -> String {
    let arch =
        format!("pointnet++ ({} points, feature {})", f.config.points, f.config.global.last().copied().unwrap_or(0));
    let noise =
        format!("{:.3} % / {:.1} mm noise", f.collection.noise.flip * 100.0, f.collection.noise.blur_m * 1000.0);
    match f.report.epochs.get(f.report.best_epoch) {
        Some(best) => format!(
            "{arch}, {} clouds from {} episodes of {} at {noise}, held-out accuracy {:.1} %",
            f.report.train_grids + f.report.validation_grids,
            f.collection.episodes,
            f.collection.explorers.join("/"),
            best.validation_accuracy * 100.0
        ),
        // A co-training checkpoint's discriminator: trained beside the explorer.
        None => format!("{arch}, co-trained over {} episodes at {noise}", f.collection.episodes),
    }
}
