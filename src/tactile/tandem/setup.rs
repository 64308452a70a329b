//! How a TANDEM run opens ([`TrialTask`]): its methods and checkpoint checked, its polygons (the
//! paper's, or a folder of `.obj` files) as they were when it started, its CNN (trained once on
//! first use), ICP or the agent's own answer as its judge, its explorers.

use super::cnn::{self, Cnn, CnnConfig, CnnFile, Collection};
use super::cotrain::Tandem;
use super::course::GridCourse;
use super::icp::{Icp, IcpConfig};
use super::trials::{Batch, ExplorerFactory};
use super::world::Shape;
use crate::jobs::Progress;
use crate::tactile::cotrain::CoTask;
use crate::tactile::discriminator::{Discriminator, Undecided};
use crate::tactile::fit::TrainConfig;
use crate::tactile::monitor::{Course, Monitor};
use crate::tactile::runs::{self, DiscriminatorInfo, RunMeta};
use crate::tactile::setup::{
    FirstUse, RunRequest, Work, check_common, check_policy, default_discriminator, icp_description, new_meta,
};
use crate::tactile::task::TrialTask;
use crate::tactile::trials::{self, DiscriminatorKind, EpisodeRecord, Method};
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

/// TANDEM, for the trials machinery.
pub struct Tandem2d;

impl TrialTask for Tandem2d {
    fn about(&self) -> &'static str {
        "tandem: identify one of the paper's ten polygons by touch, a finger moving on a 60 × 60 grid \
         (TANDEM, 2D)."
    }

    fn about_method(&self, method: &str) -> &'static str {
        super::trials::about(method)
    }

    fn about_noise(&self) -> &'static str {
        "How often a contact reading flips. The paper measured at 0.1 % and 0.5 %."
    }

    fn methods(&self) -> Vec<Method> {
        super::trials::METHODS.to_vec()
    }

    fn noises(&self) -> &'static [f64] {
        &[0.001, 0.005, 0.0]
    }

    fn paper(&self, method: &str, _label: &str, noise: f64) -> Option<(f64, f64)> {
        super::trials::paper(method, noise)
    }

    fn discriminator_format(&self) -> Option<&'static str> {
        Some(cnn::FORMAT)
    }

    fn check(&self, r: &RunRequest) -> Result<Method> {
        check_common(r)?;
        let method = super::trials::method(&r.method)?;
        check_policy(r, &method, <Tandem as CoTask>::FORMAT, || {
            Ok(Shape::load_set(r.objects.as_deref())?.into_iter().map(|s| s.name).collect())
        })?;
        Ok(method)
    }

    fn first_use(&self, r: &RunRequest, data_dir: &Path) -> Result<Option<FirstUse>> {
        let method = super::trials::method(&r.method)?;
        let file = default_discriminator(data_dir);
        let uses_default =
            method.discriminator == DiscriminatorKind::Cnn && r.discriminator.is_none() && r.policy.is_none();
        Ok((uses_default && !file.exists()).then_some(FirstUse::Cnn(file)))
    }

    fn describe(&self, r: &RunRequest, method: Method, data_dir: &Path) -> Result<RunMeta> {
        let shapes = Shape::load_set(r.objects.as_deref())?;
        let discriminator = r.discriminator.clone().or_else(|| r.policy.as_ref().map(|p| p.join("discriminator.json")));
        let info = match method.discriminator {
            DiscriminatorKind::Icp => DiscriminatorInfo {
                kind: DiscriminatorKind::Icp,
                file: None,
                description: icp_description(&IcpConfig::default(), None),
            },
            DiscriminatorKind::None => DiscriminatorInfo {
                kind: DiscriminatorKind::None,
                file: None,
                description: "none: the agent names the object".into(),
            },
            DiscriminatorKind::Cnn => {
                let file = discriminator.unwrap_or_else(|| default_discriminator(data_dir));
                let (_, header) = load_cnn(&file, &shapes)?;
                DiscriminatorInfo {
                    kind: DiscriminatorKind::Cnn,
                    file: Some(file.display().to_string()),
                    description: cnn_description(&header),
                }
            }
            DiscriminatorKind::PointNet => bail!("{}: PointNet++ judges TANDEM3D runs only", method.name),
            DiscriminatorKind::Recorded => bail!("{}: a method of the robot's logs, not one to run", method.name),
            DiscriminatorKind::Lift => bail!("{}: a GEOTACT method (--task geotact)", method.name),
        };
        let objects = r.objects.as_ref().map_or("built-in".into(), |p| p.display().to_string());
        Ok(new_meta(r, method, info, objects, shapes.iter().map(|s| s.name.clone()).collect()))
    }

    fn open(&self, meta: &RunMeta, dir: &Path, _: &Path, parallel: usize) -> Result<Box<dyn Work>> {
        let shapes = run_shapes(meta, dir)?;
        let (discriminator, explorer) = tools(meta, &shapes)?;
        let batch = Batch { shapes, explorer, noise: meta.noise, seed: meta.seed, parallel };
        Ok(Box::new(Judged { batch, discriminator }))
    }

    fn replay(
        &self,
        meta: RunMeta,
        episodes: Vec<EpisodeRecord>,
        dir: &Path,
        data_dir: &Path,
        discriminator: Option<&Path>,
    ) -> Result<Monitor> {
        let shapes = run_shapes(&meta, dir)?;
        let named = meta.discriminator.file.as_deref().map(PathBuf::from);
        let own = named.clone().filter(|f| f.exists());
        let fallback = Some(default_discriminator(data_dir)).filter(|f| f.exists());
        let chosen = discriminator.map(Path::to_path_buf).or(own.clone()).or(fallback);
        // Said on the monitor: which network's bars these are when it is not the run's own.
        let mut note = None;
        let disc: Box<dyn Discriminator> = match chosen {
            Some(file) if meta.discriminator.kind != DiscriminatorKind::Icp || discriminator.is_some() => {
                if discriminator.is_none() && own.is_none() {
                    note = Some(match &named {
                        Some(n) => format!("{} is missing: the bars are {}'s", n.display(), file.display()),
                        None => format!("the bars are {}'s", file.display()),
                    });
                }
                Box::new(load_cnn(&file, &shapes)?.0)
            }
            _ if meta.discriminator.kind == DiscriminatorKind::Icp => Box::new(Icp::new(&shapes, IcpConfig::default())),
            _ => {
                note = Some("no CNN to judge the grids: the bars stay empty (--discriminator FILE)".into());
                Box::new(Undecided { objects: shapes.len() })
            }
        };
        let batch = Batch {
            shapes,
            explorer: super::trials::heuristic_factory("random-walk"),
            noise: meta.noise,
            seed: meta.seed,
            parallel: 1,
        };
        let course = GridCourse::new(batch, disc).labelled(meta.noise_label());
        let mut monitor = Monitor::replaying(&meta.method, Box::new(course), episodes)?;
        if let Some(note) = note {
            monitor.say(note);
        }
        Ok(monitor)
    }
}

/// A TANDEM run's episodes and their discriminator.
struct Judged {
    batch: Batch,
    discriminator: Box<dyn Discriminator>,
}

impl Work for Judged {
    fn into_course(self: Box<Self>) -> Box<dyn Course> {
        let Judged { batch, discriminator } = *self;
        Box::new(GridCourse::new(Batch { parallel: 1, ..batch }, discriminator))
    }

    fn run(
        self: Box<Self>,
        todo: &[usize],
        _: &Progress,
        finished: &mut dyn FnMut(EpisodeRecord) -> Result<bool>,
    ) -> Result<()> {
        let Judged { batch, mut discriminator } = *self;
        trials::run(&batch, discriminator.as_mut(), todo, finished)
    }
}

/// Trains TANDEM's default CNN once, on `collection` of `objects` (the paper's polygons unless
/// given), with progress; returns its held-out accuracy.
/// The quick first-use CNN's epochs, and the better one's ([`Collection::better`]).
const FIRST_USE_EPOCHS: usize = 4;
const BETTER_EPOCHS: usize = 6;

pub fn train_first_cnn(
    file: &Path,
    objects: Option<&Path>,
    collection: Collection,
    progress: &Progress,
) -> Result<f64> {
    let shapes = Shape::load_set(objects)?;
    let better = Collection::better();
    progress.note(format!(
        "no discriminator yet: training a quick CNN once ({} episodes of {}, {FIRST_USE_EPOCHS} epochs, about 35 s \
         in a release build), saved as {}; a better one takes about 2 min: `orthotact trials train-discriminator \
         --episodes {} --per-episode {} --max-actions {} --epochs {BETTER_EPOCHS} --out {}`",
        collection.episodes,
        collection.explorers.join(", "),
        file.display(),
        better.episodes,
        better.per_episode,
        better.max_actions,
        file.display()
    ));
    let request = cnn::DiscriminatorRequest {
        config: CnnConfig::by_name("small", shapes.len() as i64)?,
        shapes,
        collection,
        training: TrainConfig { epochs: FIRST_USE_EPOCHS, ..Default::default() },
        out: file.to_path_buf(),
        device: crate::learn::default_device(),
    };
    let report = cnn::train_discriminator(request, progress)?.file.report;
    let accuracy = report.epochs[report.best_epoch].validation_accuracy;
    progress.note(format!("trained: held-out accuracy {:.1} % over all partial grids", accuracy * 100.0));
    Ok(accuracy)
}

/// The run's objects, as they were when it started.
fn run_shapes(meta: &RunMeta, dir: &Path) -> Result<Vec<Shape>> {
    let shapes = Shape::load_set((meta.objects != "built-in").then(|| Path::new(&meta.objects)))?;
    let names: Vec<String> = shapes.iter().map(|s| s.name.clone()).collect();
    if names != meta.object_names {
        bail!(
            "{}: the run was on objects {:?}, but {} now holds {:?}",
            dir.display(),
            meta.object_names,
            meta.objects,
            names
        );
    }
    Ok(shapes)
}

/// The discriminator a run names, and the factory of its explorers (the run's learnt policy, or
/// its heuristic).
fn tools(meta: &RunMeta, shapes: &[Shape]) -> Result<(Box<dyn Discriminator>, ExplorerFactory)> {
    let disc: Box<dyn Discriminator> = match meta.discriminator.kind {
        DiscriminatorKind::Icp => Box::new(Icp::new(shapes, IcpConfig::default())),
        DiscriminatorKind::None => Box::new(Undecided { objects: shapes.len() }),
        DiscriminatorKind::Cnn => {
            let file = meta.discriminator.file.as_deref().context("run.json names no CNN file")?;
            Box::new(load_cnn(Path::new(file), shapes)?.0)
        }
        DiscriminatorKind::PointNet => bail!("run.json: PointNet++ judges TANDEM3D runs only"),
        DiscriminatorKind::Recorded => {
            bail!("run.json: a run imported from a robot's logs; `trials watch --replay` shows it")
        }
        DiscriminatorKind::Lift => bail!("run.json: a GEOTACT run"),
    };
    let factory: ExplorerFactory = match &meta.policy {
        Some(dir) => {
            let task = crate::tactile::tandem::cotrain::Tandem { shapes };
            let device = crate::learn::default_device();
            let policy = std::rc::Rc::new(crate::tactile::cotrain::load_checkpoint(&task, Path::new(dir), device)?.0);
            Box::new(move |seed| {
                Ok(Box::new(crate::tactile::tandem::cotrain::PpoExplorer::new(policy.clone(), seed)) as _)
            })
        }
        None => super::trials::heuristic_factory(super::trials::method(&meta.method)?.explorer),
    };
    Ok((disc, factory))
}

/// `trials judge`: every stored grid of the run in `dir` judged again by a CNN [default: the
/// default one], beside the outcome the run recorded; with the CNN's name.
pub fn judge_run(
    dir: &Path,
    data_dir: &Path,
    discriminator: Option<&Path>,
    progress: &Progress,
) -> Result<(RunMeta, String, crate::tactile::tandem::recorded::Rejudged)> {
    let (meta, episodes, _) = runs::load(dir)?;
    if meta.task != crate::tactile::task::Task::Tandem {
        bail!("{}: a {} run; trials judge reads TANDEM's grids", dir.display(), meta.task);
    }
    let shapes = run_shapes(&meta, dir)?;
    let file = discriminator.map_or_else(|| default_discriminator(data_dir), Path::to_path_buf);
    let (mut cnn, _) = load_cnn(&file, &shapes)?;
    let name = file.file_stem().map_or_else(|| file.display().to_string(), |s| s.to_string_lossy().into_owned());
    let judged = crate::tactile::tandem::recorded::rejudge(dir, &episodes, &mut cnn, progress)?;
    Ok((meta, name, judged))
}

/// A CNN discriminator file, checked against the objects it is to judge.
pub fn load_cnn(file: &Path, shapes: &[Shape]) -> Result<(Cnn, CnnFile)> {
    if !file.exists() {
        bail!(
            "no discriminator at {}: train one with `orthotact trials train-discriminator`, or pass --discriminator FILE",
            file.display()
        );
    }
    let (model, header) = cnn::load(file, crate::learn::default_device())?;
    let names: Vec<String> = shapes.iter().map(|s| s.name.clone()).collect();
    if header.objects != names {
        bail!(
            "{} was trained on objects {:?}, not these ({:?}): train it on this set",
            file.display(),
            header.objects,
            names
        );
    }
    Ok((model, header))
}

fn cnn_description(f: &CnnFile) -> String {
    let arch = format!("cnn conv {}-{} fc {}", f.config.conv1, f.config.conv2, f.config.hidden);
    match f.report.epochs.get(f.report.best_epoch) {
        Some(best) => format!(
            "{arch}, {} grids from {} episodes of {} at {:.1} % noise, held-out accuracy {:.1} %",
            f.report.train_grids + f.report.validation_grids,
            f.collection.episodes,
            f.collection.explorers.join("/"),
            f.collection.noise * 100.0,
            best.validation_accuracy * 100.0
        ),
        // A co-training checkpoint's discriminator: trained beside the explorer.
        None => format!(
            "{arch}, co-trained over {} episodes at {:.1} % noise",
            f.collection.episodes,
            f.collection.noise * 100.0
        ),
    }
}
