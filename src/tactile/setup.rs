//! A trial run from what the experimenter chose (method, noise, episodes, seed, discriminator,
//! policy, objects) or from a stopped run's folder: checked, opened into its writer, the episodes
//! it has and its task's work, and run to its end as a background job. The command line and the
//! console start runs only here, so they cannot drift apart; what differs between the tasks each
//! task's own `setup` says ([`TrialTask`]).

use super::monitor::{Course, Monitor};
use super::runs::{self, DiscriminatorInfo, RunMeta, RunStatus, RunWriter};
use super::tandem::cnn::Collection;
use super::tandem::icp::IcpConfig;
use super::tandem3d::pointnet::Collection3;
use super::task::Task;
use super::trials::{EpisodeRecord, Method, Row};
use crate::jobs::Progress;
use anyhow::{Result, bail};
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
    r.task.trial().first_use(r, data_dir)
}

/// Trains the default discriminator once, with progress, on `budget`; later runs reuse it.
/// Returns its held-out accuracy.
pub fn train_first_use(
    first: &FirstUse,
    objects: Option<&Path>,
    budget: FirstUseBudget,
    progress: &Progress,
) -> Result<f64> {
    match first {
        FirstUse::Cnn(file) => super::tandem::setup::train_first_cnn(file, objects, budget.cnn, progress),
        FirstUse::PointNet(file) => super::tandem3d::setup::train_first_pointnet(file, budget.pointnet, progress),
    }
}

/// Checks a request against what is stored, without opening anything: the names and ranges,
/// the policy's variant, the discriminator's objects. The console checks before it starts a job.
pub fn check(r: &RunRequest) -> Result<Method> {
    r.task.trial().check(r)
}

/// What every task checks of a request: a noise probability, an episode, no bed outside GEOTACT.
pub fn check_common(r: &RunRequest) -> Result<()> {
    if r.bed.is_some() && r.task != Task::Geotact {
        bail!("--bed: GEOTACT's granular bed; --task {} has none", r.task);
    }
    if !(0.0..=1.0).contains(&r.noise) {
        bail!("--noise {}: a probability, 0 to 1", r.noise);
    }
    if r.episodes == 0 {
        bail!("--episodes 0: a run needs at least one episode");
    }
    Ok(())
}

/// A learnt explorer's checkpoint (of co-training `format`) checked against the method (its
/// variant) and the objects it is to explore; a heuristic method is refused a checkpoint.
pub fn check_policy(
    r: &RunRequest,
    method: &Method,
    format: &str,
    objects: impl FnOnce() -> Result<Vec<String>>,
) -> Result<()> {
    match (method.explorer, &r.policy) {
        ("ppo", Some(p)) => {
            let want = super::cotrain::Variant::by_name(method.name)?;
            let (variant, trained_on) = super::cotrain::checkpoint_variant(p, format)?;
            if variant != want {
                bail!("--policy {}: a {:?} checkpoint, not {}", p.display(), variant, method.name);
            }
            let names = objects()?;
            if trained_on != names {
                bail!("--policy {}: trained on objects {trained_on:?}, not these {names:?}", p.display());
            }
        }
        ("ppo", None) => bail!(
            "{}: give the co-training checkpoint (--policy DIR; `orthotact trials train-tandem{}` makes one)",
            method.name,
            if r.task == Task::Tandem { String::new() } else { format!(" --task {}", r.task) }
        ),
        (_, Some(_)) => bail!("--policy: {} does not use a learnt explorer", method.name),
        _ => {}
    }
    Ok(())
}

/// A run opened for writing: new, or resumed with the episodes it has.
pub struct OpenRun {
    pub writer: RunWriter,
    pub done: Vec<EpisodeRecord>,
    pub work: Box<dyn Work>,
    /// libtorch threads while it runs ([`INFERENCE_THREADS`] unless set).
    pub threads: i32,
}

/// A run's episodes to play, as its task opened them: its batch and what judges it.
pub trait Work {
    /// The episodes one at a time, in the trials monitor.
    fn into_course(self: Box<Self>) -> Box<dyn Course>;
    /// Every episode of `todo`, side by side as the task opened them; `finished` stores each as
    /// it ends and says whether to go on.
    fn run(
        self: Box<Self>,
        todo: &[usize],
        progress: &Progress,
        finished: &mut dyn FnMut(EpisodeRecord) -> Result<bool>,
    ) -> Result<()>;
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
        Start::New(r) => {
            let method = check(&r)?;
            (RunWriter::create(data_dir, r.task.trial().describe(&r, method, data_dir)?)?, Vec::new())
        }
    };
    let work = writer.meta.task.trial().open(&writer.meta, &writer.dir, data_dir, parallel)?;
    Ok(OpenRun { writer, done, work, threads: INFERENCE_THREADS })
}

/// A new run's description, before it has a folder: what each task adds (its discriminator, its
/// objects, its world) goes in beside what every run stores.
pub fn new_meta(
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
        world: None,
        bed: None,
        source: None,
        software: crate::session::Software::current(),
        started_at: String::new(),
        ended_at: None,
        status: RunStatus::Running,
    }
}

/// The built-in objects of a task, checked against those a stored run started with.
pub fn same_objects(meta: &RunMeta, dir: &Path, names: Vec<String>) -> Result<()> {
    if names != meta.object_names {
        bail!("{}: the run was on objects {:?}, but this version's are {:?}", dir.display(), meta.object_names, names);
    }
    Ok(())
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
        Ok(Monitor::of(&method, work.into_course(), todo, Some(writer))
            .with_threads(crate::learn::TorchThreads::set(threads)))
    }

    /// Runs every episode left, storing each as it ends, with progress over the episodes left; a
    /// cancel ends it at the next episode's end, as a stopped run: the episodes under way beside
    /// it are dropped and run again, the same, on resume.
    pub fn run(self, progress: &Progress) -> Result<Finished> {
        let todo = self.todo();
        let OpenRun { mut writer, done, work, threads } = self;
        let _threads = crate::learn::TorchThreads::set(threads);
        let meta = writer.meta.clone();
        // GEOTACT's one setting is its training's noise.
        let noise = if meta.noise > 0.0 || !meta.task.identifies() {
            format!("at {} noise", meta.task.noise_text(meta.noise))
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
        // The run's share, stored episodes included (6 of 10 resumed is 60 %); the job judges
        // the time left from the episodes it runs itself.
        let whole = meta.episodes.max(1) as f64;
        if before > 0 {
            progress.resumed_at(before as f64 / whole);
        }
        let mut all = done;
        let mut finished = |r: EpisodeRecord| -> Result<bool> {
            writer.append(&r)?;
            all.push(r);
            let row = Row::new(meta.task, &meta.method, "", meta.noise, &all);
            let rate = (all.len() - before) as f64 / started.elapsed().as_secs_f64().max(1e-9);
            progress.report(
                all.len() as f64 / whole,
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
        work.run(&todo, progress, &mut finished)?;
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
    let format = serde_json::from_str::<Header>(&text).ok()?.format;
    Task::ALL.into_iter().find(|t| t.trial().discriminator_format() == Some(format.as_str()))
}

/// A stored run in the monitor, to replay its episodes (an imported real run's from its stored
/// grids). `discriminator` judges the grids as they replay [default: the run's own, else the
/// default one when there is one, else nothing judges].
pub fn open_replay(dir: &Path, data_dir: &Path, discriminator: Option<&Path>) -> Result<Monitor> {
    let (meta, episodes, _) = runs::load(dir)?;
    if episodes.is_empty() {
        bail!("{}: no stored episode to replay", dir.display());
    }
    meta.task.trial().replay(meta.clone(), episodes, dir, data_dir, discriminator)
}

/// What ICP a run judges by; TANDEM3D's fits `surface` points per object.
pub fn icp_description(c: &IcpConfig, surface: Option<usize>) -> String {
    let points = surface.map_or(String::new(), |n| format!("{n} surface points per object, "));
    let lowered = if c.match_step > 0.0 {
        format!(" lowered by {:.2} mm while several match", c.match_step * 1000.0)
    } else {
        String::new()
    };
    let inliers = if c.min_inliers > 0.0 { format!(" on ≥ {:.0} % of", c.min_inliers * 100.0) } else { " on".into() };
    format!(
        "icp: {points}{} orientations, {} iterations, match at rms ≤ {:.1} mm{lowered}{inliers} ≥ {} points",
        c.orientations,
        c.iterations,
        c.match_rms * 1000.0,
        c.min_points
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tactile::tandem::world::Shape;
    use crate::tactile::{geotact, trials};

    /// A progress that keeps the notes it is given, to read back.
    fn noting() -> (std::sync::Arc<std::sync::Mutex<Vec<String>>>, Progress) {
        let notes = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let sink = notes.clone();
        (notes, Progress::unwatched().with_notes(move |n| sink.lock().unwrap().push(n)))
    }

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
        let (notes, progress) = noting();
        assert_eq!(file.network(), "CNN");
        train_first_use(&file, Some(&objects), tiny, &progress).unwrap();
        assert!(notes.lock().unwrap().iter().any(|n| n.contains("held-out accuracy")), "{notes:?}");
        assert!(notes.lock().unwrap().iter().any(|n| n.contains("a better one takes")), "{notes:?}");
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
        let (notes, progress) = noting();
        train_first_use(&first, None, tiny, &progress).unwrap();
        // Said: the quick network's budget, and the command that trains the better one.
        assert!(
            notes.lock().unwrap().iter().any(|n| n.contains("a better one takes") && n.contains("--task tandem3d")),
            "{notes:?}"
        );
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
        assert!(table.contains("not-go-back (tandem3d)") && table.contains("| 294 | 0.52 |"), "{table}");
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
        // The progress is the run's: 2 of 4 stored, then 3 and 4 of 4.
        let shown = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let log = shown.clone();
        let done = resumed.run(&Progress::to(move |f, _| log.lock().unwrap().push(f))).unwrap();
        assert_eq!(*shown.lock().unwrap(), [0.5, 0.75, 1.0]);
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
