//! `orthotact trials …`: tactile identification trials from the command line.

use crate::tactile::cnn::{self, Cnn, CnnConfig, CnnFile, Collection, TrainConfig};
use crate::tactile::discriminator::Discriminator;
use crate::tactile::icp::{Icp, IcpConfig};
use crate::tactile::runs::{self, DiscriminatorInfo, RunMeta, RunStatus, RunWriter};
use crate::tactile::tandem2d::Shape;
use crate::tactile::trials::{self, DiscriminatorKind, EpisodeRecord, Method, Row};
use anyhow::{Context, Result, bail};
use clap::Subcommand;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Subcommand, Debug)]
pub enum TrialsCmd {
    /// The objects: the paper's ten built in, a folder of OBJ files, or a new random set
    Objects {
        /// Folder of `<n>.obj` files [default: the paper's polygons]
        #[arg(long)]
        objects: Option<PathBuf>,
        /// Write this many random polygons (≤ 8 sides, radius ≤ 10 cm) to --out instead
        #[arg(long)]
        generate: Option<usize>,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Train the CNN discriminator on partial grids from heuristic explorers' episodes
    TrainDiscriminator {
        /// small (CPU) or paper
        #[arg(long, default_value = "small")]
        config: String,
        #[arg(long, default_value_t = 2000)]
        episodes: usize,
        /// Grids kept per collection episode, spread over it
        #[arg(long, default_value_t = 30)]
        per_episode: usize,
        #[arg(long, default_value_t = 800)]
        max_actions: usize,
        #[arg(long, default_value_t = 0.005)]
        noise: f64,
        #[arg(long, value_delimiter = ',', default_value = "edge-follower,not-go-back,random-walk")]
        explorers: Vec<String>,
        #[arg(long, default_value_t = 8)]
        epochs: usize,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long)]
        objects: Option<PathBuf>,
        /// Model file to write [default: <data-dir>/trials/models/cnn-<config>.json]
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Co-train TANDEM's explorer and discriminator (resumes the checkpoint in --out if there is one)
    TrainTandem {
        /// small (CPU) or paper
        #[arg(long, default_value = "small")]
        config: String,
        /// tandem (PPO + CNN together), ppo-icp (PPO rewarded by ICP) or all-in-one (14 actions)
        #[arg(long, default_value = "tandem")]
        variant: String,
        /// Environment steps in all [default: the configuration's]
        #[arg(long)]
        steps: Option<u64>,
        #[arg(long, default_value_t = 0.005)]
        noise: f64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Start the discriminator from this CNN file instead of untrained
        #[arg(long)]
        discriminator: Option<PathBuf>,
        /// Heuristic episodes whose grids start the discriminator's buffer [default: the configuration's]
        #[arg(long)]
        prefill: Option<usize>,
        #[arg(long)]
        objects: Option<PathBuf>,
        /// Checkpoint folder [default: <data-dir>/trials/tandem/<variant>-<config>-seed<seed>]
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Run a batch of trials of one method; every episode is stored as it ends
    Run(RunArgs),
    /// The same in the terminal: the grid, the discriminator's bars and the finished episodes
    /// live, with pause, single steps, speed and replay
    Watch(RunArgs),
    /// The paper-style table over stored runs (all of them, or those given)
    Table {
        runs: Vec<PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// Stored runs, oldest first
    List,
}

#[derive(clap::Args, Debug)]
pub struct RunArgs {
    #[arg(long, default_value = "tandem")]
    task: String,
    /// random-walk, not-go-back, info-gain, edge-follower, edge-icp, tandem, ppo-icp or all-in-one
    #[arg(long, required_unless_present = "resume")]
    method: Option<String>,
    /// Probability that a contact reading flips
    #[arg(long, default_value_t = 0.005)]
    noise: f64,
    #[arg(long, default_value_t = 1000)]
    episodes: usize,
    #[arg(long, default_value_t = 10)]
    seed: u64,
    /// CNN model file [default: <data-dir>/trials/models/cnn-small.json; for tandem, the
    /// checkpoint's own]
    #[arg(long)]
    discriminator: Option<PathBuf>,
    /// Co-training checkpoint folder (methods tandem, ppo-icp and all-in-one)
    #[arg(long)]
    policy: Option<PathBuf>,
    #[arg(long)]
    objects: Option<PathBuf>,
    /// Episodes run side by side (the CNN judges their grids in one batch)
    #[arg(long, default_value_t = 32)]
    parallel: usize,
    /// Continue a stopped run (its folder) instead of starting one
    #[arg(long, conflicts_with = "method")]
    resume: Option<PathBuf>,
}

/// A run opened for writing: new, or resumed with the episodes it has.
struct Opened {
    writer: RunWriter,
    done: Vec<EpisodeRecord>,
    shapes: Vec<Shape>,
}

fn open_run(args: RunArgs, data_dir: &Path) -> Result<Opened> {
    let RunArgs { task, method, noise, episodes, seed, discriminator, policy, objects, resume, .. } = args;
    if task != "tandem" {
        bail!("--task {task}: only `tandem` (2D identification) runs here so far");
    }
    if !(0.0..=1.0).contains(&noise) {
        bail!("--noise {noise}: a probability, 0 to 1");
    }
    if let Some(dir) = resume {
        let (writer, done) = RunWriter::resume(&dir)?;
        let shapes = Shape::load_set((writer.meta.objects != "built-in").then(|| Path::new(&writer.meta.objects)))?;
        let names: Vec<String> = shapes.iter().map(|s| s.name.clone()).collect();
        if names != writer.meta.object_names {
            bail!(
                "{}: the run was on objects {:?}, but {} now holds {:?}",
                dir.display(),
                writer.meta.object_names,
                writer.meta.objects,
                names
            );
        }
        return Ok(Opened { writer, done, shapes });
    }
    let method = Method::by_name(method.as_deref().unwrap_or_default())?;
    let shapes = Shape::load_set(objects.as_deref())?;
    let policy = match (method.explorer, &policy) {
        ("ppo", Some(p)) => {
            let want = crate::tactile::tandem::Variant::by_name(method.name)?;
            let (_, _, state) = crate::tactile::tandem::load_checkpoint(p, tch::Device::Cpu)?;
            if state.config.variant != want {
                bail!("--policy {}: a {:?} checkpoint, not {}", p.display(), state.config.variant, method.name);
            }
            Some(p.display().to_string())
        }
        ("ppo", None) => bail!("--method {}: give the co-training checkpoint with --policy DIR", method.name),
        (_, Some(_)) => bail!("--policy: {} does not use a learnt explorer", method.name),
        _ => None,
    };
    let discriminator = discriminator.or_else(|| policy.as_ref().map(|p| Path::new(p).join("discriminator.json")));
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
            let file = match discriminator {
                Some(f) => f,
                None => {
                    let file = models_dir(data_dir).join("cnn-small.json");
                    if !file.exists() {
                        first_use_discriminator(&shapes, &file, Collection::first_use())?;
                    }
                    file
                }
            };
            let (_, header) = load_cnn(&file, &shapes)?;
            DiscriminatorInfo {
                kind: DiscriminatorKind::Cnn,
                file: Some(file.display().to_string()),
                description: cnn_description(&header),
            }
        }
    };
    let meta = RunMeta {
        format: runs::FORMAT,
        id: String::new(),
        task,
        method: method.name.into(),
        explorer: method.explorer.into(),
        policy,
        discriminator: info,
        objects: objects.as_ref().map_or("built-in".into(), |p| p.display().to_string()),
        object_names: shapes.iter().map(|s| s.name.clone()).collect(),
        noise,
        episodes,
        seed,
        software: crate::session::Software::current(),
        started_at: String::new(),
        ended_at: None,
        status: RunStatus::Running,
    };
    Ok(Opened { writer: RunWriter::create(data_dir, meta)?, done: Vec::new(), shapes })
}

/// What makes an episode's explorer from its seed.
type Factory = Box<dyn Fn(u64) -> Result<Box<dyn crate::tactile::explorers::Explorer>>>;

/// The discriminator a run names, and the factory of its explorers (the run's learnt policy, or
/// its heuristic).
fn tools(meta: &RunMeta, shapes: &[Shape]) -> Result<(Box<dyn Discriminator>, Factory)> {
    let disc: Box<dyn Discriminator> = match meta.discriminator.kind {
        DiscriminatorKind::Icp => Box::new(Icp::new(shapes, IcpConfig::default())),
        DiscriminatorKind::None => Box::new(crate::tactile::discriminator::Undecided { objects: shapes.len() }),
        DiscriminatorKind::Cnn => {
            let file = meta.discriminator.file.as_deref().context("run.json names no CNN file")?;
            Box::new(load_cnn(Path::new(file), shapes)?.0)
        }
    };
    let factory: Factory = match &meta.policy {
        Some(dir) => {
            let policy = std::rc::Rc::new(
                crate::tactile::tandem::load_checkpoint(Path::new(dir), crate::learn::default_device())?.0,
            );
            Box::new(move |seed| Ok(Box::new(crate::tactile::tandem::PpoExplorer::new(policy.clone(), seed)) as _))
        }
        None => Box::new(trials::heuristic_factory(Method::by_name(&meta.method)?.explorer)),
    };
    Ok((disc, factory))
}

fn todo(meta: &RunMeta, done: &[EpisodeRecord]) -> Vec<usize> {
    let finished: std::collections::HashSet<usize> = done.iter().map(|r| r.index).collect();
    (0..meta.episodes).filter(|i| !finished.contains(i)).collect()
}

pub fn run(cmd: TrialsCmd, data_dir: &Path, config_dir: Option<&Path>) -> Result<ExitCode> {
    match cmd {
        TrialsCmd::Objects { objects, generate, seed, out } => objects_cmd(objects.as_deref(), generate, seed, out),
        TrialsCmd::TrainDiscriminator {
            config,
            episodes,
            per_episode,
            max_actions,
            noise,
            explorers,
            epochs,
            seed,
            objects,
            out,
        } => {
            let shapes = Shape::load_set(objects.as_deref())?;
            let config = CnnConfig::by_name(&config, shapes.len() as i64)?;
            let name = if config == CnnConfig::paper(shapes.len() as i64) { "paper" } else { "small" };
            let out = out.unwrap_or_else(|| models_dir(data_dir).join(format!("cnn-{name}.json")));
            let device = crate::learn::default_device();
            let request = cnn::DiscriminatorRequest {
                shapes,
                config,
                collection: Collection { explorers, episodes, noise, seed, per_episode, max_actions },
                training: TrainConfig { epochs, seed: seed as i64, ..Default::default() },
                out,
                device,
            };
            let started = std::time::Instant::now();
            // Ctrl-C stops the training and saves nothing.
            let interrupt = crate::signals::Interrupt::install()?;
            let mut job = crate::jobs::Job::start("training the discriminator", move |p: &crate::jobs::Progress| {
                cnn::train_discriminator(request, p).map(|t| (t.path, t.file))
            });
            let (path, file) = super::follow_job(&mut job, Some(&interrupt))?;
            let report = &file.report;
            let best = &report.epochs[report.best_epoch];
            println!(
                "wrote {} ({name}, {:?}): {} grids from {episodes} episodes, held-out accuracy {:.1} % at epoch {} of {}, {:.0} s in all",
                path.display(),
                device,
                report.train_grids + report.validation_grids,
                best.validation_accuracy * 100.0,
                report.best_epoch + 1,
                report.epochs.len(),
                started.elapsed().as_secs_f64()
            );
            Ok(ExitCode::SUCCESS)
        }
        TrialsCmd::TrainTandem { config, variant, steps, noise, seed, discriminator, prefill, objects, out } => {
            use crate::tactile::tandem;
            let shapes = Shape::load_set(objects.as_deref())?;
            let kind = tandem::Variant::by_name(&variant)?;
            let mut cfg = tandem::CoTrainConfig::by_name(&config, shapes.len() as i64)?.with_variant(kind);
            cfg.noise = noise;
            cfg.seed = seed;
            if let Some(s) = steps {
                cfg.total_steps = s;
            }
            if let Some(p) = prefill {
                cfg.prefill = p;
            }
            let dir = out.unwrap_or_else(|| tandem::default_dir(data_dir, &format!("{variant}-{config}-seed{seed}")));
            if dir.join("checkpoint.json").exists() {
                eprintln!("resuming the checkpoint in {}", dir.display());
            }
            let device = crate::learn::default_device();
            eprintln!(
                "co-training on {device:?}: {} envs × {} steps per rollout, {} steps in all",
                cfg.envs, cfg.steps, cfg.total_steps
            );
            // Ctrl-C (or SIGTERM, SIGHUP) ends the run at the next rollout, after a checkpoint;
            // a second one ends the process at once.
            let interrupt = crate::signals::Interrupt::install()?;
            // A background job reporting by message, as the console runs it.
            let (job_dir, job_cfg, init) = (dir.clone(), cfg.clone(), discriminator.clone());
            let mut job = crate::jobs::Job::start("co-training", move |p: &crate::jobs::Progress| {
                tandem::co_train(&shapes, &job_cfg, &job_dir, init.as_deref(), device, p)
            });
            let state = super::follow_job(&mut job, Some(&interrupt))?;
            let curve = tandem::write_curve(&dir, &state.curve)?;
            println!(
                "{} steps in {:.0} s; checkpoint and learning curve ({}) in {}",
                state.steps,
                state.seconds,
                curve.display(),
                dir.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        TrialsCmd::Run(args) => {
            let parallel = args.parallel;
            let Opened { mut writer, done, shapes } = open_run(args, data_dir)?;
            let meta = writer.meta.clone();
            let (mut disc, factory) = tools(&meta, &shapes)?;
            let batch =
                trials::Batch { shapes: &shapes, explorer: &*factory, noise: meta.noise, seed: meta.seed, parallel };
            let todo = todo(&meta, &done);
            eprintln!(
                "run {} in {}: {} at {:.1} % noise, {} episodes to go of {} (seed {})",
                meta.id,
                writer.dir.display(),
                meta.method,
                meta.noise * 100.0,
                todo.len(),
                meta.episodes,
                meta.seed
            );
            let started = std::time::Instant::now();
            let mut all = done;
            let mut shown = super::Shown::default();
            trials::run(&batch, disc.as_mut(), &todo, |r| {
                writer.append(&r)?;
                all.push(r);
                let row = Row::new(&meta.method, "", meta.noise, &all);
                let n = all.len();
                let rate = (n - (meta.episodes - todo.len())) as f64 / started.elapsed().as_secs_f64().max(1e-9);
                shown.line(
                    &format!(
                        "{n}/{} episodes · success {:.2} · actions {:.0} ± {:.0} · {rate:.1} episodes/s",
                        meta.episodes, row.success, row.actions.0, row.actions.1
                    ),
                    n == meta.episodes,
                );
                Ok(true)
            })?;
            let dir = writer.finish(RunStatus::Completed)?;
            let row = Row::new(&meta.method, &discriminator_label(&meta), meta.noise, &all);
            print!("{}", trials::table(&[row]));
            println!("stored in {}", dir.display());
            Ok(ExitCode::SUCCESS)
        }
        TrialsCmd::Watch(args) => {
            let keymap = crate::app::Keymap::for_config_dir(config_dir)?;
            let Opened { writer, done, shapes } = open_run(args, data_dir)?;
            let meta = writer.meta.clone();
            let (disc, factory) = tools(&meta, &shapes)?;
            // One episode at a time: the monitor shows it.
            let batch =
                trials::Batch { shapes: &shapes, explorer: &*factory, noise: meta.noise, seed: meta.seed, parallel: 1 };
            let todo = todo(&meta, &done);
            let monitor = crate::tactile::monitor::Monitor::new(&meta.method, batch, disc, todo, Some(writer));
            let interrupt = crate::signals::Interrupt::install()?;
            let monitor = crate::app::trials::watch(monitor, &keymap, &interrupt)?;
            let finished = monitor.finished.len();
            let complete = monitor.done();
            if let Some(w) = monitor.writer() {
                let dir = w.finish(if complete { RunStatus::Completed } else { RunStatus::Stopped })?;
                println!(
                    "{finished} episodes stored in {}{}",
                    dir.display(),
                    if complete { String::new() } else { format!("; resume with --resume {}", dir.display()) }
                );
            }
            Ok(interrupt.received().map_or(ExitCode::SUCCESS, |sig| ExitCode::from(crate::signals::exit_code(sig))))
        }
        TrialsCmd::Table { runs: dirs, json } => {
            let dirs: Vec<PathBuf> =
                if dirs.is_empty() { listed(data_dir)?.into_iter().map(|(d, _, _)| d).collect() } else { dirs };
            if dirs.is_empty() {
                bail!("no trial runs in {}: start one with `orthotact trials run`", runs::runs_dir(data_dir).display());
            }
            let rows = table_rows(&dirs)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&rows)?);
            } else {
                print!("{}", trials::table(&rows));
            }
            Ok(ExitCode::SUCCESS)
        }
        TrialsCmd::List => {
            let list = listed(data_dir)?;
            if list.is_empty() {
                println!("no trial runs in {}", runs::runs_dir(data_dir).display());
            }
            for (dir, meta, n) in list {
                println!(
                    "{:<14} {:<10} {:<14} {:<24} noise {:>4.1} %  {:>5}/{:<5} episodes  {}",
                    meta.id,
                    format!("{:?}", meta.status).to_lowercase(),
                    meta.method,
                    discriminator_label(&meta),
                    meta.noise * 100.0,
                    n,
                    meta.episodes,
                    dir.display()
                );
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// The stored runs; the unreadable ones are named on stderr.
fn listed(data_dir: &Path) -> Result<Vec<(PathBuf, RunMeta, usize)>> {
    let listing = runs::list(data_dir)?;
    for (dir, why) in &listing.unreadable {
        eprintln!("{}: skipped: {why}", dir.display());
    }
    Ok(listing.runs)
}

/// A run that needs the default CNN before anyone trained one (a fresh install) trains it first,
/// once, with progress, on a modest budget (`Collection::first_use`); later runs reuse it.
fn first_use_discriminator(shapes: &[Shape], file: &Path, collection: Collection) -> Result<()> {
    eprintln!(
        "no discriminator yet: training the default CNN once ({} episodes of {}), saved as {}; \
         `orthotact trials train-discriminator` trains a better one",
        collection.episodes,
        collection.explorers.join(", "),
        file.display()
    );
    let request = cnn::DiscriminatorRequest {
        shapes: shapes.to_vec(),
        config: CnnConfig::by_name("small", shapes.len() as i64)?,
        collection,
        training: TrainConfig { epochs: 6, ..Default::default() },
        out: file.to_path_buf(),
        device: crate::learn::default_device(),
    };
    let interrupt = crate::signals::Interrupt::install()?;
    let mut job = crate::jobs::Job::start("training the first discriminator", move |p: &crate::jobs::Progress| {
        cnn::train_discriminator(request, p).map(|t| t.file.report)
    });
    let report = super::follow_job(&mut job, Some(&interrupt))?;
    eprintln!(
        "trained: held-out accuracy {:.1} % over all partial grids",
        report.epochs[report.best_epoch].validation_accuracy * 100.0
    );
    Ok(())
}

fn models_dir(data_dir: &Path) -> PathBuf {
    runs::runs_dir(data_dir).join("models")
}

fn load_cnn(file: &Path, shapes: &[Shape]) -> Result<(Cnn, CnnFile)> {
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

/// `icp`, `none`, or the CNN model's file name (with its folder, for a checkpoint's).
fn discriminator_label(meta: &RunMeta) -> String {
    match (&meta.discriminator.kind, &meta.discriminator.file) {
        (DiscriminatorKind::Cnn, Some(f)) => {
            let path = Path::new(f);
            let stem = path.file_stem().map_or(f.clone(), |s| s.to_string_lossy().into_owned());
            // A co-training checkpoint's `discriminator.json` is known by its folder.
            match path.parent().and_then(|p| p.file_name()) {
                Some(dir) if stem == "discriminator" => format!("{}/{stem}", dir.to_string_lossy()),
                _ => stem,
            }
        }
        (DiscriminatorKind::None, _) => "none".into(),
        _ => "icp".into(),
    }
}

/// Rows per (method, discriminator, noise), episodes of several runs pooled; an episode present
/// twice (the same seed and index) counts once.
fn table_rows(dirs: &[PathBuf]) -> Result<Vec<Row>> {
    type Key = (String, String, u64);
    let mut groups: Vec<(Key, Vec<EpisodeRecord>)> = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for dir in dirs {
        let (meta, episodes, bad) = runs::load(dir)?;
        if bad > 0 {
            eprintln!("{}: {bad} unreadable line(s) skipped", dir.display());
        }
        let key = (meta.method.clone(), discriminator_label(&meta), (meta.noise * 1e6).round() as u64);
        let pos = match groups.iter().position(|(k, _)| *k == key) {
            Some(p) => p,
            None => {
                groups.push((key, Vec::new()));
                groups.len() - 1
            }
        };
        for e in episodes {
            if seen.insert((groups[pos].0.clone(), e.seed, e.index)) {
                groups[pos].1.push(e);
            }
        }
    }
    let order = |m: &str| trials::PAPER.iter().position(|(p, _)| *p == m).unwrap_or(usize::MAX);
    groups.sort_by(|a, b| (order(&a.0.0), &a.0.0, a.0.2, &a.0.1).cmp(&(order(&b.0.0), &b.0.0, b.0.2, &b.0.1)));
    Ok(groups.iter().map(|((m, d, n), eps)| Row::new(m, d, *n as f64 / 1e6, eps)).collect())
}

fn objects_cmd(objects: Option<&Path>, generate: Option<usize>, seed: u64, out: Option<PathBuf>) -> Result<ExitCode> {
    use rand::SeedableRng;
    if let Some(count) = generate {
        let out = out.context("--generate writes OBJ files: give --out DIR")?;
        crate::session::fsutil::create_private_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        for k in 0..count {
            let s = Shape::random(&k.to_string(), 8, 0.1, &mut rng);
            let path = out.join(format!("{k}.obj"));
            let mut file = crate::session::fsutil::create_private_file(&path).map_err(|e| match e.kind() {
                std::io::ErrorKind::AlreadyExists => {
                    anyhow::anyhow!("{} exists: choose an empty folder", path.display())
                }
                _ => anyhow::anyhow!("writing {}: {e}", path.display()),
            })?;
            std::io::Write::write_all(&mut file, s.to_obj(0.05).as_bytes())
                .with_context(|| format!("writing {}", path.display()))?;
        }
        println!("wrote {count} polygons (seed {seed}) to {}", out.display());
        return Ok(ExitCode::SUCCESS);
    }
    let shapes = Shape::load_set(objects)?;
    println!("{:<6} {:>5} {:>10} {:>10}", "object", "sides", "area cm²", "radius cm");
    for s in &shapes {
        let radius = s.triangles.iter().flatten().map(|v| v[0].hypot(v[1])).fold(0.0, f64::max);
        println!("{:<6} {:>5} {:>10.1} {:>10.1}", s.name, s.outline().len(), s.area() * 1e4, radius * 100.0);
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fresh_store_trains_its_default_discriminator_once_and_runs_with_it() {
        let dir = tempfile::tempdir().unwrap();
        let shapes: Vec<Shape> = Shape::load_set(None).unwrap().into_iter().take(3).collect();
        let file = models_dir(dir.path()).join("cnn-small.json");
        let tiny = Collection { episodes: 6, per_episode: 4, max_actions: 60, ..Collection::first_use() };
        first_use_discriminator(&shapes, &file, tiny).unwrap();
        let (_, header) = load_cnn(&file, &shapes).unwrap();
        assert_eq!(header.objects.len(), 3);
        assert_eq!(Collection::first_use().explorers, Collection::small().explorers, "the three heuristic explorers");
    }
}
