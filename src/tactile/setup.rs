//! A trial run from what the experimenter chose (method, noise, episodes, seed, discriminator,
//! policy, objects) or from a stopped run's folder: checked, opened into its writer, the episodes
//! it has, the batch and the discriminator, and run to its end as a background job. The command
//! line and the console start runs only here, so they cannot drift apart.

use super::cnn::{self, Cnn, CnnConfig, CnnFile, Collection, TrainConfig};
use super::cotrain::CoTask;
use super::discriminator::{Discriminator, Undecided};
use super::geotact;
use super::icp::{Icp, IcpConfig};
use super::monitor::{Course, GridCourse, Monitor};
use super::runs::{self, DiscriminatorInfo, RunMeta, RunStatus, RunWriter};
use super::tandem2d::Shape;
use super::tandem3d::cotrain::{PpoExplorer3, Tandem3};
use super::tandem3d::course::CloudCourse;
use super::tandem3d::icp::{self as icp3, Icp3};
use super::tandem3d::pointnet::{self, Collection3, PointNet, PointNetConfig, PointNetFile};
use super::tandem3d::trials::{Batch3, ExplorerFactory3, Judge3};
use super::tandem3d::{Noise3, Object3};
use super::task::Task;
use super::trials::{self, Batch, DiscriminatorKind, EpisodeRecord, ExplorerFactory, Method, Row};
use crate::jobs::Progress;
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

/// libtorch threads while a run judges its grids, by default. On the 2-core machine two threads
/// judge a run about 1.3 times as fast when nothing else runs, but 2.3 times as slowly as one
/// when anything else does (the console's screen, a build, a second run): idle libgomp threads
/// spin between the network's small parallel regions (docs/benchmarks.md).
pub const INFERENCE_THREADS: i32 = 1;

/// Whether a run can be watched live, checked before anything is trained or written.
pub fn check_watch(start: &Start) -> Result<()> {
    // Every task has a monitor; a stored run must still be readable.
    if let Start::Resume(dir) = start {
        runs::load(dir)?;
    }
    Ok(())
}

/// A new run as the experimenter asks for it.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRequest {
    pub task: Task,
    pub method: String,
    /// Probability that a contact reading flips.
    pub noise: f64,
    pub episodes: usize,
    pub seed: u64,
    /// CNN model file [default: `<data>/trials/models/cnn-small.json`; for a learnt explorer,
    /// its checkpoint's own].
    pub discriminator: Option<PathBuf>,
    /// Co-training checkpoint folder (methods tandem, ppo-icp and all-in-one).
    pub policy: Option<PathBuf>,
    /// Folder of `<n>.obj` files [default: the paper's polygons].
    pub objects: Option<PathBuf>,
    /// GEOTACT's bed: `cpu` (default), `paper` or `tabletop`.
    pub bed: Option<String>,
}

impl Default for RunRequest {
    fn default() -> Self {
        RunRequest {
            task: Task::Tandem,
            method: "edge-follower".into(),
            noise: 0.005,
            episodes: 1000,
            seed: 10,
            discriminator: None,
            policy: None,
            objects: None,
            bed: None,
        }
    }
}

/// What a run starts from.
#[derive(Debug, Clone, PartialEq)]
pub enum Start {
    New(RunRequest),
    /// A stopped run's folder.
    Resume(PathBuf),
}

/// Where trained discriminators live by default.
pub fn models_dir(data_dir: &Path) -> PathBuf {
    runs::runs_dir(data_dir).join("models")
}

/// The CNN a fresh install trains on first use.
pub fn default_discriminator(data_dir: &Path) -> PathBuf {
    models_dir(data_dir).join("cnn-small.json")
}

/// TANDEM3D's PointNet++ a fresh install trains on first use.
pub fn default_pointnet(data_dir: &Path) -> PathBuf {
    models_dir(data_dir).join("pointnet-small.json")
}

/// A default discriminator a run needs and nobody has trained yet (a fresh install).
#[derive(Debug, Clone, PartialEq)]
pub enum FirstUse {
    Cnn(PathBuf),
    PointNet(PathBuf),
}

impl FirstUse {
    pub fn file(&self) -> &Path {
        match self {
            FirstUse::Cnn(f) | FirstUse::PointNet(f) => f,
        }
    }

    /// The network's name, for the operator.
    pub fn network(&self) -> &'static str {
        match self {
            FirstUse::Cnn(_) => "CNN",
            FirstUse::PointNet(_) => "PointNet++",
        }
    }
}

/// What a first use trains on: modest budgets, minutes in a release build (tests shrink them).
#[derive(Debug, Clone, PartialEq)]
pub struct FirstUseBudget {
    pub cnn: Collection,
    pub pointnet: Collection3,
}

impl Default for FirstUseBudget {
    fn default() -> Self {
        FirstUseBudget { cnn: Collection::first_use(), pointnet: Collection3::first_use() }
    }
}

/// The default discriminator when `start` needs it and nobody has trained it yet: train it with
/// [`train_first_use`] before [`open`]ing the run.
pub fn needs_first_use(start: &Start, data_dir: &Path) -> Result<Option<FirstUse>> {
    let Start::New(r) = start else { return Ok(None) };
    if r.task == Task::Geotact {
        return Ok(None);
    }
    if r.task == Task::Tandem3d {
        let file = default_pointnet(data_dir);
        let pointnet = check(r)?.discriminator == DiscriminatorKind::PointNet;
        let uses_default = pointnet && r.discriminator.is_none() && r.policy.is_none();
        return Ok((uses_default && !file.exists()).then_some(FirstUse::PointNet(file)));
    }
    let method = Method::by_name(&r.method)?;
    let file = default_discriminator(data_dir);
    let uses_default =
        method.discriminator == DiscriminatorKind::Cnn && r.discriminator.is_none() && r.policy.is_none();
    Ok((uses_default && !file.exists()).then_some(FirstUse::Cnn(file)))
}

/// Trains the default discriminator once, with progress, on `budget`; later runs reuse it.
/// Returns its held-out accuracy.
pub fn train_first_use(
    first: &FirstUse,
    objects: Option<&Path>,
    budget: FirstUseBudget,
    progress: &Progress,
) -> Result<f64> {
    let (file, collection) = match first {
        FirstUse::Cnn(file) => (file, budget.cnn),
        FirstUse::PointNet(file) => return train_first_pointnet(file, budget.pointnet, progress),
    };
    let shapes = Shape::load_set(objects)?;
    progress.note(format!(
        "no discriminator yet: training the default CNN once ({} episodes of {}), saved as {}; \
         `orthotact trials train-discriminator` trains a better one",
        collection.episodes,
        collection.explorers.join(", "),
        file.display()
    ));
    let request = cnn::DiscriminatorRequest {
        config: CnnConfig::by_name("small", shapes.len() as i64)?,
        shapes,
        collection,
        training: TrainConfig { epochs: 6, ..Default::default() },
        out: file.to_path_buf(),
        device: crate::learn::default_device(),
    };
    let report = cnn::train_discriminator(request, progress)?.file.report;
    let accuracy = report.epochs[report.best_epoch].validation_accuracy;
    progress.note(format!("trained: held-out accuracy {:.1} % over all partial grids", accuracy * 100.0));
    Ok(accuracy)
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

fn train_first_pointnet(file: &Path, collection: Collection3, progress: &Progress) -> Result<f64> {
    let objects = Object3::paper_set();
    progress.note(format!(
        "no TANDEM3D discriminator yet: training the default PointNet++ once ({} episodes of {}), saved as {}",
        collection.episodes,
        collection.explorers.join(", "),
        file.display()
    ));
    let training = TrainConfig { epochs: 8, batch: 32, patience: 3, ..Default::default() };
    let config = PointNetConfig::small(objects.len() as i64);
    let (_, header, _) = pointnet::train_discriminator(&objects, config, collection, training, file, progress)?;
    let accuracy = header.report.epochs[header.report.best_epoch].validation_accuracy;
    progress.note(format!("trained: held-out accuracy {:.1} % over all partial clouds", accuracy * 100.0));
    Ok(accuracy)
}

/// Checks a request against what is stored, without opening anything: the names and ranges,
/// the policy's variant, the discriminator's objects. The console checks before it starts a job.
pub fn check(r: &RunRequest) -> Result<Method> {
    if r.task == Task::Geotact {
        return check_geotact(r);
    }
    if r.bed.is_some() {
        bail!("--bed: GEOTACT's granular bed; --task {} has none", r.task);
    }
    if !(0.0..=1.0).contains(&r.noise) {
        bail!("--noise {}: a probability, 0 to 1", r.noise);
    }
    if r.episodes == 0 {
        bail!("--episodes 0: a run needs at least one episode");
    }
    let three = r.task == Task::Tandem3d;
    let method = if three {
        let Some(method) = trials::METHODS_3D.iter().find(|m| m.name == r.method) else {
            let names: Vec<&str> = trials::METHODS_3D.iter().map(|m| m.name).collect();
            bail!("--task tandem3d: unknown method `{}` (one of {})", r.method, names.join(", "));
        };
        if r.objects.is_some() {
            bail!("--task tandem3d runs on the ten built-in YCB objects: no --objects");
        }
        *method
    } else {
        Method::by_name(&r.method)?
    };
    match (method.explorer, &r.policy) {
        ("ppo", Some(p)) => {
            let want = super::cotrain::Variant::by_name(method.name)?;
            let format = if three {
                <super::tandem3d::cotrain::Tandem3 as CoTask>::FORMAT
            } else {
                <super::tandem::Tandem as CoTask>::FORMAT
            };
            let (variant, trained_on) = super::cotrain::checkpoint_variant(p, format)?;
            if variant != want {
                bail!("--policy {}: a {:?} checkpoint, not {}", p.display(), variant, method.name);
            }
            let names: Vec<String> = if three {
                Object3::paper_set().into_iter().map(|o| o.name).collect()
            } else {
                Shape::load_set(r.objects.as_deref())?.into_iter().map(|s| s.name).collect()
            };
            if trained_on != names {
                bail!("--policy {}: trained on objects {trained_on:?}, not these {names:?}", p.display());
            }
        }
        ("ppo", None) => bail!(
            "{}: give the co-training checkpoint (--policy DIR; `orthotact trials train-tandem{}` makes one)",
            method.name,
            if three { " --task tandem3d" } else { "" }
        ),
        (_, Some(_)) => bail!("--policy: {} does not use a learnt explorer", method.name),
        _ => {}
    }
    Ok(method)
}

/// [`check`] for GEOTACT: its methods, bed and checkpoint.
fn check_geotact(r: &RunRequest) -> Result<Method> {
    let method = geotact::trials::method(&r.method)?;
    if r.noise != 0.0 {
        bail!("--noise: GEOTACT's trials read the fingers as they are (its noise is the training's)");
    }
    if r.episodes == 0 {
        bail!("--episodes 0: a run needs at least one episode");
    }
    if r.objects.is_some() || r.discriminator.is_some() {
        bail!(
            "--task geotact runs on its seven built-in YCB objects, and nothing judges: no --objects, no --discriminator"
        );
    }
    geotact::BedConfig::by_name(r.bed.as_deref().unwrap_or(geotact::DEFAULT_BED))?;
    match (method.explorer, &r.policy) {
        ("ppo", Some(p)) => {
            let head: geotact::policy::Checkpoint = crate::intent::store::load_header(
                &p.join("checkpoint.json"),
                geotact::policy::FORMAT,
                |c: &geotact::policy::Checkpoint| &c.format,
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

/// A run opened for writing: new, or resumed with the episodes it has.
pub struct OpenRun {
    pub writer: RunWriter,
    pub done: Vec<EpisodeRecord>,
    pub work: Work,
    /// libtorch threads while it runs ([`INFERENCE_THREADS`] unless set).
    pub threads: i32,
}

/// A run's episodes to play: its task's batch and discriminator.
pub enum Work {
    Tandem { batch: Batch, discriminator: Box<dyn Discriminator> },
    Tandem3d { batch: Batch3, discriminator: Box<Judge3> },
    Geotact { course: geotact::trials::Course },
}

/// How a run ended.
#[derive(Debug, Clone)]
pub struct Finished {
    pub dir: PathBuf,
    pub status: RunStatus,
    /// Every stored episode of the run, resumed ones included.
    pub row: Row,
}

/// Opens a run; `parallel` episodes go side by side (the CNN judges their grids in one batch).
/// A new run whose default CNN is missing is refused: see [`needs_first_use`].
pub fn open(start: Start, data_dir: &Path, parallel: usize) -> Result<OpenRun> {
    let (writer, done) = match start {
        Start::Resume(dir) => RunWriter::resume(&dir)?,
        Start::New(r) => (RunWriter::create(data_dir, describe(&r, data_dir)?)?, Vec::new()),
    };
    let meta = &writer.meta;
    let work = if meta.task == Task::Geotact {
        Work::Geotact { course: geotact_course(meta, &writer.dir, data_dir, parallel)? }
    } else if meta.task == Task::Tandem3d {
        let objects = run_objects3(meta, &writer.dir)?;
        let (discriminator, explorer) = tools3(meta, &objects, &writer.dir, None, false)?;
        let batch = Batch3 { objects, explorer, noise: Noise3::of_flip(meta.noise), seed: meta.seed, parallel };
        Work::Tandem3d { batch, discriminator }
    } else {
        let shapes = run_shapes(meta, &writer.dir)?;
        let (discriminator, explorer) = tools(meta, &shapes)?;
        Work::Tandem { batch: Batch { shapes, explorer, noise: meta.noise, seed: meta.seed, parallel }, discriminator }
    };
    Ok(OpenRun { writer, done, work, threads: INFERENCE_THREADS })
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
    let Some(method) = trials::METHODS_3D.iter().find(|m| m.name == meta.method) else {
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
        _ if replay => super::tandem3d::trials::heuristic_factory("random-walk"),
        (Some(policy), _) => {
            let task = Tandem3 { objects };
            let device = crate::learn::default_device();
            let net = std::rc::Rc::new(super::cotrain::load_checkpoint(&task, Path::new(policy), device)?.0);
            Box::new(move |seed| Ok(Box::new(PpoExplorer3::new(net.clone(), seed)) as _))
        }
        (None, "ppo") => bail!("{}: run.json names no policy for {}", dir.display(), meta.method),
        (None, explorer) => super::tandem3d::trials::heuristic_factory(explorer),
    };
    Ok((judge, factory))
}

/// The built-in YCB objects, checked against those a run started with, in the world it ran in.
fn run_objects3(meta: &RunMeta, dir: &Path) -> Result<Vec<Object3>> {
    if meta.world != Some(super::tandem3d::WORLD_VERSION) {
        bail!(
            "{}: made in TANDEM3D world {} and this version's is {}: its episodes would not be the same \
             (the table still reads it; start a new run to resume or replay)",
            dir.display(),
            meta.world.unwrap_or(1),
            super::tandem3d::WORLD_VERSION
        );
    }
    let objects = Object3::paper_set();
    let names: Vec<String> = objects.iter().map(|o| o.name.clone()).collect();
    if names != meta.object_names {
        bail!("{}: the run was on objects {:?}, but this version's are {:?}", dir.display(), meta.object_names, names);
    }
    Ok(objects)
}

/// Where settled GEOTACT beds are cached.
pub fn beds_dir(data_dir: &Path) -> PathBuf {
    runs::runs_dir(data_dir).join("geotact-beds")
}

/// The settled bed of `seed` and the force filter's threshold calibrated in it, both from the
/// cache when they are there (settling the paper bed takes minutes).
pub fn geotact_bed(bed: &geotact::BedConfig, seed: u64, data_dir: &Path) -> Result<(Vec<[f32; 3]>, f32)> {
    let cache = beds_dir(data_dir);
    let grains = geotact::bed::settled(bed, seed, Some(&cache))?;
    let threshold = geotact::calibrate::cached_threshold(bed, seed, &grains, Some(&cache))?;
    Ok((grains, threshold))
}

/// Settles a new GEOTACT run's bed into the cache before the run opens, so the console can do
/// it as a job and then open the watched run at once. Returns the threshold in newtons.
pub fn prepare_bed(r: &RunRequest, data_dir: &Path) -> Result<f64> {
    let bed = geotact::BedConfig::by_name(r.bed.as_deref().unwrap_or(geotact::DEFAULT_BED))?;
    Ok(geotact_bed(&bed, r.seed, data_dir)?.1 as f64)
}

/// A stored GEOTACT run's episodes: its bed settled (or from the cache), the filter calibrated
/// in it, and its drivers.
fn geotact_course(meta: &RunMeta, dir: &Path, data_dir: &Path, parallel: usize) -> Result<geotact::trials::Course> {
    let objects = Object3::geotact_set();
    let names: Vec<String> = objects.iter().map(|o| o.name.clone()).collect();
    if names != meta.object_names {
        bail!("{}: the run was on objects {:?}, but this version's are {:?}", dir.display(), meta.object_names, names);
    }
    if meta.world != Some(geotact::WORLD_VERSION) {
        bail!(
            "{}: made in GEOTACT world {:?}, this version's is {}: its episodes would not be the same",
            dir.display(),
            meta.world,
            geotact::WORLD_VERSION
        );
    }
    let bed = geotact::BedConfig::by_name(meta.bed.as_deref().unwrap_or(geotact::DEFAULT_BED))?;
    let (grains, threshold) = geotact_bed(&bed, meta.seed, data_dir)?;
    let net = match &meta.policy {
        Some(p) => Some(std::rc::Rc::new(geotact::policy::load(Path::new(p), &objects)?.0)),
        None => None,
    };
    let driver = geotact::trials::driver_factory(&meta.method, net)?;
    Ok(geotact::trials::Course { objects, bed, grains, threshold, driver, seed: meta.seed, parallel })
}

/// The run's description, before it has a folder.
fn describe(r: &RunRequest, data_dir: &Path) -> Result<RunMeta> {
    let method = check(r)?;
    if r.task == Task::Geotact {
        let bed = r.bed.clone().unwrap_or_else(|| geotact::DEFAULT_BED.into());
        let info = DiscriminatorInfo {
            kind: DiscriminatorKind::Lift,
            file: None,
            description: format!("none: an episode succeeds when its grasp lifts the object ({bed} bed)"),
        };
        let names = Object3::geotact_set().into_iter().map(|o| o.name).collect();
        let mut meta = new_meta(r, method, info, "built-in".into(), names);
        meta.bed = Some(bed);
        meta.world = Some(geotact::WORLD_VERSION);
        return Ok(meta);
    }
    if r.task == Task::Tandem3d {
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
        return Ok(new_meta(r, method, info, "built-in".into(), names));
    }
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

fn new_meta(
    r: &RunRequest,
    method: Method,
    discriminator: DiscriminatorInfo,
    objects: String,
    object_names: Vec<String>,
) -> RunMeta {
    RunMeta {
        format: runs::FORMAT,
        id: String::new(),
        task: r.task,
        method: method.name.into(),
        explorer: method.explorer.into(),
        policy: r.policy.as_ref().map(|p| p.display().to_string()),
        discriminator,
        objects,
        object_names,
        noise: r.noise,
        episodes: r.episodes,
        seed: r.seed,
        world: (r.task == Task::Tandem3d).then_some(super::tandem3d::WORLD_VERSION),
        bed: None,
        source: None,
        software: crate::session::Software::current(),
        started_at: String::new(),
        ended_at: None,
        status: RunStatus::Running,
    }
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
            let task = super::tandem::Tandem { shapes };
            let device = crate::learn::default_device();
            let policy = std::rc::Rc::new(super::cotrain::load_checkpoint(&task, Path::new(dir), device)?.0);
            Box::new(move |seed| Ok(Box::new(super::tandem::PpoExplorer::new(policy.clone(), seed)) as _))
        }
        None => trials::heuristic_factory(Method::by_name(&meta.method)?.explorer),
    };
    Ok((disc, factory))
}

impl OpenRun {
    /// The episodes not stored yet, in order.
    pub fn todo(&self) -> Vec<usize> {
        let finished: std::collections::HashSet<usize> = self.done.iter().map(|r| r.index).collect();
        (0..self.writer.meta.episodes).filter(|i| !finished.contains(i)).collect()
    }

    /// The run in the trials monitor, one episode at a time.
    pub fn into_monitor(self) -> Result<Monitor> {
        let todo = self.todo();
        let OpenRun { writer, work, threads, .. } = self;
        let method = writer.meta.method.clone();
        let course: Box<dyn Course> = match work {
            Work::Tandem { batch, discriminator } => {
                Box::new(GridCourse::new(Batch { parallel: 1, ..batch }, discriminator))
            }
            Work::Tandem3d { batch, discriminator } => {
                Box::new(CloudCourse::new(Batch3 { parallel: 1, ..batch }, discriminator))
            }
            Work::Geotact { course } => {
                Box::new(geotact::course::BinCourse::new(geotact::trials::Course { parallel: 1, ..course }))
            }
        };
        Ok(Monitor::of(&method, course, todo, Some(writer)).with_threads(crate::learn::TorchThreads::set(threads)))
    }

    /// Runs every episode left, storing each as it ends, with progress over the episodes left; a
    /// cancel ends it at the next episode's end, as a stopped run: the episodes under way beside
    /// it are dropped and run again, the same, on resume.
    pub fn run(self, progress: &Progress) -> Result<Finished> {
        let todo = self.todo();
        let OpenRun { mut writer, done, work, threads } = self;
        let _threads = crate::learn::TorchThreads::set(threads);
        let meta = writer.meta.clone();
        let noise = if meta.noise > 0.0 {
            format!("at {} noise", trials::noise_text(meta.noise))
        } else {
            "noise-free".to_owned()
        };
        progress.note(format!(
            "run {} in {}: {} ({}) {noise}, {} episodes to go of {} (seed {})",
            meta.id,
            writer.dir.display(),
            meta.method,
            meta.task,
            todo.len(),
            meta.episodes,
            meta.seed
        ));
        let (before, started) = (done.len(), std::time::Instant::now());
        let mut all = done;
        let finished = |r: EpisodeRecord| -> Result<bool> {
            writer.append(&r)?;
            all.push(r);
            let row = Row::new(meta.task, &meta.method, "", meta.noise, &all);
            let rate = (all.len() - before) as f64 / started.elapsed().as_secs_f64().max(1e-9);
            // The share of this job's episodes: a resumed run's estimate of the time left counts
            // only what it ran itself.
            progress.report(
                (all.len() - before) as f64 / todo.len().max(1) as f64,
                format!(
                    "{}/{} episodes · success {:.2} · actions {:.0} ± {:.0} · {rate:.1} episodes/s",
                    all.len(),
                    meta.episodes,
                    row.success,
                    row.actions.0,
                    row.actions.1
                ),
            );
            Ok(!progress.cancelled())
        };
        match work {
            Work::Tandem { batch, mut discriminator } => trials::run(&batch, discriminator.as_mut(), &todo, finished)?,
            Work::Tandem3d { batch, mut discriminator } => trials::run(&batch, &mut *discriminator, &todo, finished)?,
            Work::Geotact { course } => {
                progress.note(format!(
                    "{} bed: {} grains, force filter {:.2} N",
                    course.bed.name,
                    course.grains.len(),
                    course.threshold
                ));
                trials::run(&course, &mut (), &todo, finished)?
            }
        }
        let status = if all.len() >= meta.episodes { RunStatus::Completed } else { RunStatus::Stopped };
        let dir = writer.finish(status)?;
        let row = Row::new(meta.task, &meta.method, &meta.discriminator_label(), meta.noise, &all);
        Ok(Finished { dir, status, row })
    }
}

/// The task a discriminator file judges (`tandem` for a CNN, `tandem3d` for PointNet++), read
/// from its header; `None` for a file that is neither.
pub fn model_task(file: &Path) -> Option<Task> {
    #[derive(serde::Deserialize)]
    struct Header {
        format: String,
    }
    // A model's header is a few kilobytes (its weights are beside it): a large file is none.
    if std::fs::metadata(file).ok()?.len() > 1 << 20 {
        return None;
    }
    let text = std::fs::read_to_string(file).ok()?;
    match serde_json::from_str::<Header>(&text).ok()?.format.as_str() {
        cnn::FORMAT => Some(Task::Tandem),
        pointnet::FORMAT => Some(Task::Tandem3d),
        _ => None,
    }
}

/// A stored run in the monitor, to replay its episodes (an imported real run's from its stored
/// grids). `discriminator` judges the grids as they replay [default: the run's own CNN, else the
/// default CNN when there is one, else nothing judges].
pub fn open_replay(dir: &Path, data_dir: &Path, discriminator: Option<&Path>) -> Result<Monitor> {
    let (meta, episodes, _) = runs::load(dir)?;
    if episodes.is_empty() {
        bail!("{}: no stored episode to replay", dir.display());
    }
    if meta.task == Task::Geotact {
        if discriminator.is_some() {
            bail!("--discriminator: nothing judges a GEOTACT run");
        }
        // Replays play the stored moves: the run's policy is not needed.
        let meta = RunMeta { policy: None, method: "a2g".into(), ..meta };
        let course = geotact_course(&meta, dir, data_dir, 1)?;
        return Monitor::replaying(&meta.method, Box::new(geotact::course::BinCourse::new(course)), episodes);
    }
    if meta.task == Task::Tandem3d {
        let objects = run_objects3(&meta, dir)?;
        let (judge, explorer) = tools3(&meta, &objects, dir, discriminator, true)?;
        let batch = Batch3 { objects, explorer, noise: Noise3::of_flip(meta.noise), seed: meta.seed, parallel: 1 };
        return Monitor::replaying(&meta.method, Box::new(CloudCourse::new(batch, judge)), episodes);
    }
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
        explorer: trials::heuristic_factory("random-walk"),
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

/// `trials judge`: every stored grid of the run in `dir` judged again by a CNN [default: the
/// default one], beside the outcome the run recorded; with the CNN's name.
pub fn judge_run(
    dir: &Path,
    data_dir: &Path,
    discriminator: Option<&Path>,
    progress: &Progress,
) -> Result<(RunMeta, String, super::recorded::Rejudged)> {
    let (meta, episodes, _) = runs::load(dir)?;
    if meta.task != Task::Tandem {
        bail!("{}: a {} run; trials judge reads TANDEM's grids", dir.display(), meta.task);
    }
    let shapes = run_shapes(&meta, dir)?;
    let file = discriminator.map_or_else(|| default_discriminator(data_dir), Path::to_path_buf);
    let (mut cnn, _) = load_cnn(&file, &shapes)?;
    let name = file.file_stem().map_or_else(|| file.display().to_string(), |s| s.to_string_lossy().into_owned());
    let judged = super::recorded::rejudge(dir, &episodes, &mut cnn, progress)?;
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

/// What ICP a run judges by; TANDEM3D's fits `surface` points per object.
fn icp_description(c: &IcpConfig, surface: Option<usize>) -> String {
    let points = surface.map_or(String::new(), |n| format!("{n} surface points per object, "));
    format!(
        "icp: {points}{} orientations, {} iterations, match at rms ≤ {:.1} mm on ≥ {:.0} % of ≥ {} points",
        c.orientations,
        c.iterations,
        c.match_rms * 1000.0,
        c.min_inliers * 100.0,
        c.min_points
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn request(method: &str, episodes: usize) -> RunRequest {
        RunRequest { method: method.into(), episodes, noise: 0.0, ..RunRequest::default() }
    }

    #[test]
    fn a_fresh_store_trains_its_default_discriminator_once_and_a_run_then_uses_it() {
        let dir = tempfile::tempdir().unwrap();
        let objects = dir.path().join("objects");
        std::fs::create_dir(&objects).unwrap();
        for (k, s) in Shape::load_set(None).unwrap().into_iter().take(3).enumerate() {
            std::fs::write(objects.join(format!("{k}.obj")), s.to_obj(0.05)).unwrap();
        }
        let start = Start::New(RunRequest { objects: Some(objects.clone()), ..request("not-go-back", 2) });
        let file = needs_first_use(&start, dir.path()).unwrap().expect("nothing trained yet");
        assert!(open(start.clone(), dir.path(), 2).is_err(), "no run without its discriminator");
        let tiny = FirstUseBudget {
            cnn: Collection { episodes: 6, per_episode: 4, max_actions: 60, ..Collection::first_use() },
            ..FirstUseBudget::default()
        };
        let notes = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let sink = notes.clone();
        let progress = Progress::unwatched().with_notes(move |n| sink.lock().unwrap().push(n));
        assert_eq!(file.network(), "CNN");
        train_first_use(&file, Some(&objects), tiny, &progress).unwrap();
        assert!(notes.lock().unwrap().iter().any(|n| n.contains("held-out accuracy")), "{notes:?}");
        assert_eq!(needs_first_use(&start, dir.path()).unwrap(), None, "trained once");
        let done = open(start, dir.path(), 2).unwrap().run(&Progress::unwatched()).unwrap();
        assert_eq!(
            (done.status, done.row.episodes, done.row.discriminator.as_str()),
            (RunStatus::Completed, 2, "cnn-small")
        );
        assert_eq!(Collection::first_use().explorers, Collection::small().explorers, "the three heuristic explorers");
        // ICP and a learnt explorer's own discriminator need no default CNN.
        let icp = Start::New(request("edge-icp", 1));
        assert_eq!(needs_first_use(&icp, tempfile::tempdir().unwrap().path()).unwrap(), None);
    }

    #[test]
    fn a_geotact_run_stores_its_bed_resumes_watches_and_replays_in_the_bin_view() {
        let dir = tempfile::tempdir().unwrap();
        let start = Start::New(RunRequest {
            task: Task::Geotact,
            bed: Some("tabletop".into()),
            noise: 0.0,
            ..request("a2g-push", 3)
        });
        assert_eq!(needs_first_use(&start, dir.path()).unwrap(), None, "nothing to train first");
        let stopped = open(start, dir.path(), 2).unwrap().run(&Progress::until(|f, _| f < 0.3)).unwrap();
        assert_eq!(stopped.status, RunStatus::Stopped);
        let meta = runs::load(&stopped.dir).unwrap().0;
        assert_eq!((meta.bed.as_deref(), meta.world), (Some("tabletop"), Some(geotact::WORLD_VERSION)));
        let watched = open(Start::Resume(stopped.dir.clone()), dir.path(), 1).unwrap().into_monitor().unwrap();
        assert!(matches!(watched.snapshot().scene, crate::tactile::scene::Scene::Bin(_)));
        drop(watched);
        let done =
            open(Start::Resume(stopped.dir.clone()), dir.path(), 2).unwrap().run(&Progress::unwatched()).unwrap();
        assert_eq!(
            (done.status, done.row.episodes, done.row.discriminator.as_str()),
            (RunStatus::Completed, 3, "bed tabletop")
        );
        let replay = open_replay(&done.dir, dir.path(), None).unwrap();
        let v = replay.snapshot();
        assert!(v.title.starts_with("replay of episode") && matches!(v.scene, crate::tactile::scene::Scene::Bin(_)));
        assert!(open_replay(&done.dir, dir.path(), Some(Path::new("cnn.json"))).is_err(), "nothing judges");
    }

    #[test]
    fn a_tandem3d_run_trains_its_pointnet_once_then_runs_resumes_and_tables_as_3d() {
        let dir = tempfile::tempdir().unwrap();
        let start = Start::New(RunRequest { task: Task::Tandem3d, noise: 0.001, ..request("not-go-back", 3) });
        let first = needs_first_use(&start, dir.path()).unwrap().expect("nothing trained yet");
        assert_eq!((first.network(), first.file()), ("PointNet++", default_pointnet(dir.path()).as_path()));
        assert!(open(start.clone(), dir.path(), 2).is_err(), "no run without its discriminator");
        let tiny = FirstUseBudget {
            pointnet: Collection3 { episodes: 12, per_episode: 3, max_actions: 60, ..Collection3::first_use() },
            ..FirstUseBudget::default()
        };
        train_first_use(&first, None, tiny, &Progress::unwatched()).unwrap();
        assert_eq!(needs_first_use(&start, dir.path()).unwrap(), None, "trained once");
        // Stopped after its first episode, then resumed to the end.
        let stopped = open(start, dir.path(), 2).unwrap().run(&Progress::until(|f, _| f < 0.3)).unwrap();
        assert_eq!(stopped.status, RunStatus::Stopped);
        let resumed = open(Start::Resume(stopped.dir.clone()), dir.path(), 2).unwrap();
        // Watched: the monitor shows the cloud; closing it leaves the run resumable.
        let watched = resumed.into_monitor().unwrap();
        assert!(matches!(watched.snapshot().scene, crate::tactile::scene::Scene::Cloud(_)));
        drop(watched);
        let done =
            open(Start::Resume(stopped.dir.clone()), dir.path(), 2).unwrap().run(&Progress::unwatched()).unwrap();
        assert_eq!((done.status, done.row.episodes, done.row.task), (RunStatus::Completed, 3, Task::Tandem3d));
        assert_eq!(done.row.discriminator, "pointnet-small");
        // The table names the task and shows the 3D paper's not-go-back at 0.1 % / 2 mm.
        let (rows, _) = runs::table(&[done.dir]).unwrap();
        let table = trials::table(&rows);
        assert!(table.contains("not-go-back (tandem3d)") && table.contains("| — | 0.52 |"), "{table}");
        let (meta, episodes, _) = runs::load(&stopped.dir).unwrap();
        assert_eq!((meta.task, episodes.len()), (Task::Tandem3d, 3));
        assert!(episodes.iter().all(|e| e.grid.is_empty() && e.moves.chars().count() == e.actions));
    }

    #[test]
    fn a_cancelled_run_stops_and_resumes_where_it_ended_with_the_same_episodes() {
        let dir = tempfile::tempdir().unwrap();
        let start = Start::New(RunRequest { objects: None, ..request("edge-icp", 4) });
        // Cancelled after the second episode.
        let progress = Progress::until(|f, _| f < 0.5);
        let stopped = open(start.clone(), dir.path(), 1).unwrap().run(&progress).unwrap();
        assert_eq!((stopped.status, stopped.row.episodes), (RunStatus::Stopped, 2));
        let resumed = open(Start::Resume(stopped.dir.clone()), dir.path(), 3).unwrap();
        assert_eq!(resumed.todo(), vec![2, 3]);
        let done = resumed.run(&Progress::unwatched()).unwrap();
        assert_eq!((done.status, done.row.episodes), (RunStatus::Completed, 4));
        // The same episodes as one uninterrupted run.
        let whole = open(start, dir.path(), 4).unwrap().run(&Progress::unwatched()).unwrap();
        let (_, mut a, _) = runs::load(&done.dir).unwrap();
        let (_, mut b, _) = runs::load(&whole.dir).unwrap();
        a.sort_by_key(|r| r.index);
        b.sort_by_key(|r| r.index);
        assert_eq!(a, b);
        assert!(open(Start::Resume(whole.dir), dir.path(), 1).is_err(), "a complete run is not resumed");
    }

    #[test]
    fn a_request_is_refused_with_the_reason_before_anything_is_written() {
        let dir = tempfile::tempdir().unwrap();
        let refused = |r: RunRequest| format!("{:#}", open(Start::New(r), dir.path(), 1).err().expect("refused"));
        let geotact = |method: &str| RunRequest { task: Task::Geotact, ..request(method, 1) };
        assert!(refused(geotact("edge-icp")).contains("a2g-push"), "GEOTACT's methods are named");
        assert!(refused(RunRequest { noise: 0.01, ..geotact("a2g") }).contains("--noise"));
        assert!(refused(geotact("granular-only")).contains("--variant granular-only"));
        let in_3d = |method: &str| RunRequest { task: Task::Tandem3d, ..request(method, 1) };
        assert!(refused(in_3d("edge-follower-seek")).contains("unknown method"));
        assert!(refused(in_3d("tandem")).contains("train-tandem --task tandem3d"));
        assert!(refused(RunRequest { policy: Some(dir.path().into()), ..in_3d("not-go-back") }).contains("learnt"));
        assert!(refused(RunRequest { objects: Some(dir.path().into()), ..in_3d("not-go-back") }).contains("--objects"));
        assert!(refused(RunRequest { noise: f64::NAN, ..request("edge-icp", 1) }).contains("probability"));
        assert!(refused(request("edge-icp", 0)).contains("at least one"));
        assert!(refused(request("tandem", 1)).contains("train-tandem"));
        assert!(refused(request("sideways", 1)).contains("sideways"));
        assert!(refused(RunRequest { policy: Some(dir.path().into()), ..request("edge-icp", 1) }).contains("learnt"));
        assert!(!runs::runs_dir(dir.path()).exists() || runs::list(dir.path()).unwrap().runs.is_empty());
    }
}
