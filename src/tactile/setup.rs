//! A trial run from what the experimenter chose (method, noise, episodes, seed, discriminator,
//! policy, objects) or from a stopped run's folder: checked, opened into its writer, the episodes
//! it has, the batch and the discriminator, and run to its end as a background job. The command
//! line and the console start runs only here, so they cannot drift apart.

use super::cnn::{self, Cnn, CnnConfig, CnnFile, Collection, TrainConfig};
use super::discriminator::{Discriminator, Undecided};
use super::icp::{Icp, IcpConfig};
use super::monitor::Monitor;
use super::runs::{self, DiscriminatorInfo, RunMeta, RunStatus, RunWriter};
use super::tandem2d::Shape;
use super::trials::{self, Batch, DiscriminatorKind, EpisodeRecord, ExplorerFactory, Method, Row};
use crate::jobs::Progress;
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

/// libtorch threads while a run judges its grids, by default. On the 2-core machine two threads
/// judge a run about 1.3 times as fast when nothing else runs, but 2.3 times as slowly as one
/// when anything else does (the console's screen, a build, a second run): idle libgomp threads
/// spin between the network's small parallel regions (docs/benchmarks.md).
pub const INFERENCE_THREADS: i32 = 1;

/// The tasks a run can be of.
pub const TASKS: [&str; 1] = ["tandem"];

/// A new run as the experimenter asks for it.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRequest {
    pub task: String,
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
}

impl Default for RunRequest {
    fn default() -> Self {
        RunRequest {
            task: "tandem".into(),
            method: "edge-follower".into(),
            noise: 0.005,
            episodes: 1000,
            seed: 10,
            discriminator: None,
            policy: None,
            objects: None,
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

/// The default CNN's file when `start` needs it and nobody has trained it yet (a fresh install):
/// train it with [`train_first_use`] before [`open`]ing the run.
pub fn needs_first_use(start: &Start, data_dir: &Path) -> Result<Option<PathBuf>> {
    let Start::New(r) = start else { return Ok(None) };
    let method = Method::by_name(&r.method)?;
    let file = default_discriminator(data_dir);
    let uses_default =
        method.discriminator == DiscriminatorKind::Cnn && r.discriminator.is_none() && r.policy.is_none();
    Ok((uses_default && !file.exists()).then_some(file))
}

/// Trains the default CNN once, with progress, on a modest budget (`Collection::first_use`);
/// later runs reuse it. Returns its held-out accuracy.
pub fn train_first_use(
    objects: Option<&Path>,
    file: &Path,
    collection: Collection,
    progress: &Progress,
) -> Result<f64> {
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

/// Checks a request against what is stored, without opening anything: the names and ranges,
/// the policy's variant, the discriminator's objects. The console checks before it starts a job.
pub fn check(r: &RunRequest) -> Result<Method> {
    if !TASKS.contains(&r.task.as_str()) {
        bail!("--task {}: only `tandem` (2D identification) runs here so far", r.task);
    }
    if !(0.0..=1.0).contains(&r.noise) {
        bail!("--noise {}: a probability, 0 to 1", r.noise);
    }
    if r.episodes == 0 {
        bail!("--episodes 0: a run needs at least one episode");
    }
    let method = Method::by_name(&r.method)?;
    match (method.explorer, &r.policy) {
        ("ppo", Some(p)) => {
            let want = super::tandem::Variant::by_name(method.name)?;
            let (_, _, state) = super::tandem::load_checkpoint(p, tch::Device::Cpu)?;
            if state.config.variant != want {
                bail!("--policy {}: a {:?} checkpoint, not {}", p.display(), state.config.variant, method.name);
            }
        }
        ("ppo", None) => bail!(
            "{}: give the co-training checkpoint (--policy DIR; `orthotact trials train-tandem` makes one)",
            method.name
        ),
        (_, Some(_)) => bail!("--policy: {} does not use a learnt explorer", method.name),
        _ => {}
    }
    Ok(method)
}

/// A run opened for writing: new, or resumed with the episodes it has.
pub struct OpenRun {
    pub writer: RunWriter,
    pub done: Vec<EpisodeRecord>,
    pub batch: Batch,
    pub discriminator: Box<dyn Discriminator>,
    /// libtorch threads while it runs ([`INFERENCE_THREADS`] unless set).
    pub threads: i32,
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
    let shapes = run_shapes(&writer.meta, &writer.dir)?;
    let (discriminator, explorer) = tools(&writer.meta, &shapes)?;
    let meta = &writer.meta;
    let batch = Batch { shapes, explorer, noise: meta.noise, seed: meta.seed, parallel };
    Ok(OpenRun { writer, done, batch, discriminator, threads: INFERENCE_THREADS })
}

/// The run's description, before it has a folder.
fn describe(r: &RunRequest, data_dir: &Path) -> Result<RunMeta> {
    let method = check(r)?;
    let shapes = Shape::load_set(r.objects.as_deref())?;
    let discriminator = r.discriminator.clone().or_else(|| r.policy.as_ref().map(|p| p.join("discriminator.json")));
    let info = match method.discriminator {
        DiscriminatorKind::Icp => DiscriminatorInfo {
            kind: DiscriminatorKind::Icp,
            file: None,
            description: icp_description(&IcpConfig::default()),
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
    };
    Ok(RunMeta {
        format: runs::FORMAT,
        id: String::new(),
        task: r.task.clone(),
        method: method.name.into(),
        explorer: method.explorer.into(),
        policy: r.policy.as_ref().map(|p| p.display().to_string()),
        discriminator: info,
        objects: r.objects.as_ref().map_or("built-in".into(), |p| p.display().to_string()),
        object_names: shapes.iter().map(|s| s.name.clone()).collect(),
        noise: r.noise,
        episodes: r.episodes,
        seed: r.seed,
        software: crate::session::Software::current(),
        started_at: String::new(),
        ended_at: None,
        status: RunStatus::Running,
    })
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
    };
    let factory: ExplorerFactory = match &meta.policy {
        Some(dir) => {
            let policy =
                std::rc::Rc::new(super::tandem::load_checkpoint(Path::new(dir), crate::learn::default_device())?.0);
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
    pub fn into_monitor(self) -> Monitor {
        let todo = self.todo();
        let OpenRun { writer, batch, discriminator, threads, .. } = self;
        let batch = Batch { parallel: 1, ..batch };
        Monitor::new(&writer.meta.method.clone(), batch, discriminator, todo, Some(writer))
            .with_threads(crate::learn::TorchThreads::set(threads))
    }

    /// Runs every episode left, storing each as it ends, with progress over the episodes left; a
    /// cancel ends it at the next episode's end, as a stopped run: the episodes under way beside
    /// it are dropped and run again, the same, on resume.
    pub fn run(self, progress: &Progress) -> Result<Finished> {
        let todo = self.todo();
        let OpenRun { mut writer, done, batch, mut discriminator, threads } = self;
        let _threads = crate::learn::TorchThreads::set(threads);
        let meta = writer.meta.clone();
        progress.note(format!(
            "run {} in {}: {} at {:.1} % noise, {} episodes to go of {} (seed {})",
            meta.id,
            writer.dir.display(),
            meta.method,
            meta.noise * 100.0,
            todo.len(),
            meta.episodes,
            meta.seed
        ));
        let (before, started) = (done.len(), std::time::Instant::now());
        let mut all = done;
        trials::run(&batch, discriminator.as_mut(), &todo, |r| {
            writer.append(&r)?;
            all.push(r);
            let row = Row::new(&meta.method, "", meta.noise, &all);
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
        })?;
        let status = if all.len() >= meta.episodes { RunStatus::Completed } else { RunStatus::Stopped };
        let dir = writer.finish(status)?;
        Ok(Finished { dir, status, row: Row::new(&meta.method, &meta.discriminator_label(), meta.noise, &all) })
    }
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

fn icp_description(c: &IcpConfig) -> String {
    format!(
        "icp: {} orientations, {} iterations, match at rms ≤ {:.1} mm on ≥ {:.0} % of ≥ {} points",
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
        let tiny = Collection { episodes: 6, per_episode: 4, max_actions: 60, ..Collection::first_use() };
        let notes = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let sink = notes.clone();
        let progress = Progress::unwatched().with_notes(move |n| sink.lock().unwrap().push(n));
        train_first_use(Some(&objects), &file, tiny, &progress).unwrap();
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
        assert!(refused(RunRequest { task: "geotact".into(), ..request("edge-icp", 1) }).contains("only `tandem`"));
        assert!(refused(RunRequest { noise: f64::NAN, ..request("edge-icp", 1) }).contains("probability"));
        assert!(refused(request("edge-icp", 0)).contains("at least one"));
        assert!(refused(request("tandem", 1)).contains("train-tandem"));
        assert!(refused(request("sideways", 1)).contains("sideways"));
        assert!(refused(RunRequest { policy: Some(dir.path().into()), ..request("edge-icp", 1) }).contains("learnt"));
        assert!(!runs::runs_dir(dir.path()).exists() || runs::list(dir.path()).unwrap().runs.is_empty());
    }
}
