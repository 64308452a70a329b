//! `orthotact trials …`: tactile identification trials from the command line.

use crate::tactile::cotrain;
use crate::tactile::fit::TrainConfig;
use crate::tactile::runs::{self, RunMeta, RunStatus};
use crate::tactile::setup::{self, RunRequest, Start};
use crate::tactile::tandem::cnn::{self, CnnConfig, Collection};
use crate::tactile::tandem::world::Shape;
use crate::tactile::task::Task;
use crate::tactile::trials;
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
    /// Train the discriminator (TANDEM's CNN, TANDEM3D's PointNet++) on partial grids or contact
    /// clouds from heuristic explorers' episodes
    TrainDiscriminator(TrainDiscriminatorArgs),
    /// Co-train TANDEM's (or TANDEM3D's) explorer and discriminator (resumes the checkpoint in
    /// --out if there is one)
    TrainTandem(TrainTandemArgs),
    /// Run a batch of trials of one method; every episode is stored as it ends
    Run(RunArgs),
    /// GEOTACT's force filter: drag the open gripper through the empty bed and take the largest
    /// force (the threshold), push an object, and time the bed (one row per bed)
    CalibrateGeotact {
        /// Beds to calibrate: cpu, paper, tabletop
        #[arg(long, value_delimiter = ',', default_value = "cpu")]
        bed: Vec<String>,
        /// Instead, beds of these grain sizes (mm) filling the paper's volume (the trade table)
        #[arg(long, value_delimiter = ',')]
        grain_mm: Vec<f32>,
        /// With --grain-mm: physics steps to try (ms) [default: the beds' 16.7]
        #[arg(long, value_delimiter = ',')]
        dt_ms: Vec<f32>,
        /// The seed of the settled bed
        #[arg(long, default_value_t = 10)]
        seed: u64,
        #[arg(long)]
        json: bool,
    },
    /// Train GEOTACT's policy: on the tabletop, in the granular bed, or both in turn (the
    /// curriculum); resumes the checkpoint in --out
    TrainGeotact(TrainGeotactArgs),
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
    /// Import a real robot's TANDEM trial logs (a folder of trial folders, each with obs.npy and
    /// stat.json, as the thesis's code writes them) as a stored run
    Import {
        /// The folder holding one folder per trial
        dir: PathBuf,
        /// The method the robot ran
        #[arg(long, default_value = "tandem")]
        method: String,
        /// The objects the trials' 0_gt indexes [default: the paper's ten polygons]
        #[arg(long)]
        objects: Option<PathBuf>,
        /// Import the readable trials and name the others, instead of refusing them all
        #[arg(long)]
        skip_bad: bool,
    },
    /// Rerun a CNN on every stored grid of a run and compare its verdicts with the recorded ones
    Judge {
        run: PathBuf,
        /// CNN model file [default: <data-dir>/trials/models/cnn-small.json]
        #[arg(long)]
        discriminator: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
}

#[derive(clap::Args, Debug)]
pub struct TrainDiscriminatorArgs {
    /// tandem (CNN on grids) or tandem3d (PointNet++ on contact clouds)
    #[arg(long, value_enum, default_value = "tandem")]
    task: Task,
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
    /// Contact-noise probability [default: 0.005 flips for tandem; 0.001 false contacts (with 2 mm) for tandem3d]
    #[arg(long)]
    noise: Option<f64>,
    /// [default: edge-follower,not-go-back,random-walk; tandem3d: not-go-back,random-walk]
    #[arg(long, value_delimiter = ',')]
    explorers: Vec<String>,
    #[arg(long, default_value_t = 8)]
    epochs: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(long)]
    objects: Option<PathBuf>,
    /// Model file to write [default: <data-dir>/trials/models/cnn-<config>.json, or
    /// pointnet-<config>.json]
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(clap::Args, Debug)]
pub struct TrainTandemArgs {
    /// tandem (2D polygons, CNNs) or tandem3d (YCB objects, PointNet++ explorer and discriminator)
    #[arg(long, value_enum, default_value = "tandem")]
    task: Task,
    /// small (CPU) or paper
    #[arg(long, default_value = "small")]
    config: String,
    /// tandem (PPO + discriminator together), ppo-icp (PPO rewarded by ICP) or all-in-one (the
    /// moves and one action per object)
    #[arg(long, default_value = "tandem")]
    variant: String,
    /// Environment steps in all [default: the configuration's]
    #[arg(long)]
    steps: Option<u64>,
    /// Flip (false-contact) probability [default: 0.005 for tandem, 0.001 (with 2 mm) for tandem3d]
    #[arg(long)]
    noise: Option<f64>,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Start the discriminator from this model file (CNN, or PointNet++ for tandem3d) instead of untrained
    #[arg(long)]
    discriminator: Option<PathBuf>,
    /// Heuristic episodes whose samples start the discriminator's buffer [default: the configuration's]
    #[arg(long)]
    prefill: Option<usize>,
    /// (tandem) Folder of object files [default: the paper's polygons]
    #[arg(long)]
    objects: Option<PathBuf>,
    /// Checkpoint folder [default: <data-dir>/trials/tandem/<variant>-<config>-seed<seed>, or
    /// trials/tandem3d-training/…]
    #[arg(long)]
    out: Option<PathBuf>,
}

impl TrainTandemArgs {
    /// The command line's choices over a configuration of either task.
    fn apply<P: cotrain::Heads, D: cotrain::Classes>(
        &self,
        cfg: cotrain::CoTrainConfig<P, D>,
        variant: cotrain::Variant,
        noise: f64,
    ) -> cotrain::CoTrainConfig<P, D> {
        let mut cfg = cfg.with_variant(variant);
        (cfg.noise, cfg.seed) = (noise, self.seed);
        cfg.total_steps = self.steps.unwrap_or(cfg.total_steps);
        cfg.prefill = self.prefill.unwrap_or(cfg.prefill);
        cfg
    }
}

/// `trials train-tandem`: co-training as a background job reporting by message; Ctrl-C (or
/// SIGTERM, SIGHUP) ends it at the next rollout, after a checkpoint, and a second one at once.
fn train_tandem_cmd(a: TrainTandemArgs, data_dir: &Path) -> Result<ExitCode> {
    use crate::tactile::cotrain::CurvePoint;
    use crate::tactile::tandem::cotrain as tandem;
    use crate::tactile::tandem3d::{Object3, cotrain::CoTrainConfig3, cotrain::Tandem3};
    type Trained = (u64, f64, Vec<CurvePoint>);
    type Work = Box<dyn FnOnce(&crate::jobs::Progress) -> Result<Trained> + Send>;
    let kind = cotrain::Variant::by_name(&a.variant)?;
    let name = format!("{}-{}-seed{}", a.variant, a.config, a.seed);
    let dir = a.out.clone().unwrap_or_else(|| cotrain::default_dir(data_dir, a.task, &name));
    let device = crate::learn::default_device();
    let (job_dir, init) = (dir.clone(), a.discriminator.clone());
    let noise = match a.noise {
        Some(n) if !(0.0..=1.0).contains(&n) => bail!("--noise {n}: a probability, 0 to 1"),
        Some(n) => n,
        None => a.task.default_noise(),
    };
    let (shape, work): (String, Work) = match a.task {
        Task::Tandem => {
            let shapes = Shape::load_set(a.objects.as_deref())?;
            let cfg = a.apply(tandem::CoTrainConfig::by_name(&a.config, shapes.len() as i64)?, kind, noise);
            let shape = cfg.describe();
            (
                shape,
                Box::new(move |p| {
                    let task = tandem::Tandem { shapes: &shapes };
                    let s = cotrain::co_train(&task, &cfg, &job_dir, init.as_deref(), device, p)?;
                    Ok((s.steps, s.seconds, s.curve))
                }),
            )
        }
        Task::Tandem3d => {
            if a.objects.is_some() {
                bail!("--task tandem3d trains on the ten built-in YCB objects: no --objects");
            }
            let objects = Object3::paper_set();
            let cfg = a.apply(CoTrainConfig3::by_name(&a.config, objects.len() as i64)?, kind, noise);
            let shape = cfg.describe();
            (
                shape,
                Box::new(move |p| {
                    let task = Tandem3 { objects: &objects };
                    let s = cotrain::co_train(&task, &cfg, &job_dir, init.as_deref(), device, p)?;
                    Ok((s.steps, s.seconds, s.curve))
                }),
            )
        }
        Task::Geotact => bail!("--task geotact: GEOTACT's policy trains with `trials train-geotact`"),
    };
    if dir.join("checkpoint.json").exists() {
        eprintln!("resuming the checkpoint in {}", dir.display());
    }
    eprintln!("co-training {} on {device:?}: {shape}", a.task);
    let interrupt = crate::signals::Interrupt::install()?;
    let mut job = crate::jobs::Job::start("co-training", work);
    let (steps, seconds, curve) = super::follow_job(&mut job, Some(&interrupt))?;
    let curve = cotrain::write_curve(&dir, &curve)?;
    println!(
        "{steps} steps in {seconds:.0} s; checkpoint and learning curve ({}) in {}",
        curve.display(),
        dir.display()
    );
    Ok(interrupt.received().map_or(ExitCode::SUCCESS, |sig| ExitCode::from(crate::signals::exit_code(sig))))
}

#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// tandem (2D polygons), tandem3d (YCB objects, 6-DOF finger) or geotact (retrieval from a
    /// granular bed)
    #[arg(long, value_enum, default_value = "tandem")]
    task: Task,
    /// tandem and tandem3d: random-walk, not-go-back, info-gain, edge-follower, edge-icp, tandem,
    /// ppo-icp or all-in-one (tandem only: edge-follower-seek); geotact: a2g, a2g-push, geotact,
    /// tabletop-only or granular-only
    #[arg(long, required_unless_present_any = ["resume", "replay"])]
    method: Option<String>,
    /// Contact noise [default: 0.005 for tandem, 0.001 for tandem3d]: tandem flips a reading with
    /// this probability; tandem3d reads a false contact (0.001 comes with 2 mm of localisation
    /// noise, 0.00025 with 0.5 mm, as in the thesis)
    #[arg(long)]
    noise: Option<f64>,
    /// geotact: the bed, cpu (20 mm grains, faster than real time), paper (the thesis's 4000 ×
    /// 14 mm) or tabletop (no grains) [default: cpu]
    #[arg(long)]
    bed: Option<String>,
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
    /// trials watch: replay the episodes of a stored run (its folder), an imported real one's
    /// from its recorded grids, judged by --discriminator or the run's own CNN
    #[arg(long, conflicts_with_all = ["method", "resume"])]
    replay: Option<PathBuf>,
    /// libtorch threads judging the grids: one is faster whenever anything else runs; two gain
    /// about 30 % on an idle 2-core machine
    #[arg(long, default_value_t = setup::INFERENCE_THREADS, value_parser = clap::value_parser!(i32).range(1..=256))]
    threads: i32,
}

impl RunArgs {
    fn start(self) -> Start {
        match self.resume {
            Some(dir) => Start::Resume(dir),
            None => Start::New(RunRequest {
                bed: self.bed,
                noise: self.noise.unwrap_or_else(|| self.task.default_noise()),
                task: self.task,
                method: self.method.unwrap_or_default(),
                episodes: self.episodes,
                seed: self.seed,
                discriminator: self.discriminator,
                policy: self.policy,
                objects: self.objects,
            }),
        }
    }
}

/// Trains the default discriminator first on a fresh install, with progress, when the run needs
/// it (a newcomer's first run works).
fn ensure_discriminator(start: &Start, data_dir: &Path) -> Result<()> {
    let Some(first) = setup::needs_first_use(start, data_dir)? else { return Ok(()) };
    let objects = match start {
        Start::New(r) => r.objects.clone(),
        Start::Resume(_) => None,
    };
    let interrupt = crate::signals::Interrupt::install()?;
    let mut job = crate::jobs::Job::start("training the first discriminator", move |p: &crate::jobs::Progress| {
        setup::train_first_use(&first, objects.as_deref(), setup::FirstUseBudget::default(), p)
    });
    super::follow_job(&mut job, Some(&interrupt))?;
    Ok(())
}

pub fn run(cmd: TrialsCmd, data_dir: &Path, config_dir: Option<&Path>) -> Result<ExitCode> {
    match cmd {
        TrialsCmd::Objects { objects, generate, seed, out } => objects_cmd(objects.as_deref(), generate, seed, out),
        TrialsCmd::TrainDiscriminator(args) => match args.task {
            Task::Tandem => train_cnn_cmd(args, data_dir),
            Task::Tandem3d => train_pointnet_cmd(args, data_dir),
            Task::Geotact => {
                bail!("--task geotact: nothing discriminates in retrieval (tandem: the CNN, tandem3d: PointNet++)")
            }
        },
        TrialsCmd::TrainTandem(args) => train_tandem_cmd(args, data_dir),
        TrialsCmd::CalibrateGeotact { bed, grain_mm, dt_ms, seed, json } => {
            calibrate_geotact_cmd(&bed, &grain_mm, &dt_ms, seed, json, data_dir)
        }
        TrialsCmd::TrainGeotact(args) => train_geotact_cmd(args, data_dir),
        TrialsCmd::Run(args) => run_cmd(args, data_dir),
        TrialsCmd::Watch(args) => watch_cmd(args, data_dir, config_dir),
        TrialsCmd::Table { runs: dirs, json } => {
            let dirs: Vec<PathBuf> =
                if dirs.is_empty() { listed(data_dir)?.into_iter().map(|(d, _, _)| d).collect() } else { dirs };
            if dirs.is_empty() {
                bail!("no trial runs in {}: start one with `orthotact trials run`", runs::runs_dir(data_dir).display());
            }
            let (rows, warnings) = runs::table(&dirs)?;
            warnings.iter().for_each(|w| eprintln!("{w}"));
            if json {
                println!("{}", serde_json::to_string_pretty(&rows)?);
            } else {
                print!("{}", trials::table(&rows));
            }
            Ok(ExitCode::SUCCESS)
        }
        TrialsCmd::Import { dir, method, objects, skip_bad } => import_cmd(
            crate::tactile::tandem::recorded::ImportRequest { source: dir, method, objects, skip_bad },
            data_dir,
        ),
        TrialsCmd::Judge { run, discriminator, json } => judge_cmd(&run, data_dir, discriminator.as_deref(), json),
        TrialsCmd::List => {
            let list = listed(data_dir)?;
            if list.is_empty() {
                println!("no trial runs in {}", runs::runs_dir(data_dir).display());
            }
            for (dir, meta, n) in list {
                println!(
                    "{:<14} {:<10} {:<9} {:<14} {:<24} noise {:>7}  {:>5}/{:<5} episodes  {}",
                    meta.id,
                    meta.status.name(),
                    meta.task,
                    meta.method,
                    meta.discriminator_label(),
                    meta.noise_label(),
                    n,
                    meta.episodes,
                    dir.display()
                );
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// `trials run`: a run in the background, its table row at the end; Ctrl-C stops it resumable.
fn run_cmd(args: RunArgs, data_dir: &Path) -> Result<ExitCode> {
    if let Some(dir) = &args.replay {
        bail!("--replay is for `trials watch --replay {}`", dir.display());
    }
    let (parallel, threads) = (args.parallel, args.threads);
    let start = args.start();
    // Checked here, so a mistake is said before any job starts.
    if let Start::New(r) = &start {
        setup::check(r)?;
    }
    ensure_discriminator(&start, data_dir)?;
    let interrupt = crate::signals::Interrupt::install()?;
    let data = data_dir.to_path_buf();
    // Ctrl-C ends the run after the episodes under way; it resumes with --resume.
    let mut job = crate::jobs::Job::start("trials", move |p: &crate::jobs::Progress| {
        let run = setup::OpenRun { threads, ..setup::open(start, &data, parallel)? };
        run.run(p)
    });
    let done = super::follow_job(&mut job, Some(&interrupt))?;
    print!("{}", trials::table(std::slice::from_ref(&done.row)));
    match done.status {
        RunStatus::Completed => println!("stored in {}", done.dir.display()),
        _ => println!(
            "{} episodes stored in {}; resume with --resume {}",
            done.row.episodes,
            done.dir.display(),
            done.dir.display()
        ),
    }
    Ok(interrupt.received().map_or(ExitCode::SUCCESS, |sig| ExitCode::from(crate::signals::exit_code(sig))))
}

/// `trials watch`: a run (or a stored run's replay) in the monitor.
fn watch_cmd(args: RunArgs, data_dir: &Path, config_dir: Option<&Path>) -> Result<ExitCode> {
    if let Some(code) = super::no_terminal("trials watch") {
        return Ok(code);
    }
    let keymap = crate::app::Keymap::for_config_dir(config_dir)?;
    if let Some(dir) = &args.replay {
        let _threads = crate::learn::TorchThreads::set(args.threads);
        let (dir, data, discriminator) = (dir.clone(), data_dir.to_path_buf(), args.discriminator.clone());
        let interrupt = crate::signals::Interrupt::install()?;
        let open = move || setup::open_replay(&dir, &data, discriminator.as_deref());
        crate::app::trials::watch(open, &keymap, &interrupt)?;
        return Ok(interrupt
            .received()
            .map_or(ExitCode::SUCCESS, |sig| ExitCode::from(crate::signals::exit_code(sig))));
    }
    let threads = args.threads;
    let start = args.start();
    if let Start::New(r) = &start {
        setup::check(r)?;
    }
    setup::check_watch(&start)?;
    ensure_discriminator(&start, data_dir)?;
    let data = data_dir.to_path_buf();
    let open = move || setup::OpenRun { threads, ..setup::open(start, &data, 1)? }.into_monitor();
    let interrupt = crate::signals::Interrupt::install()?;
    let ended = crate::app::trials::watch(open, &keymap, &interrupt)?;
    let finished = ended.episodes;
    if let Some((dir, status)) = ended.stored {
        println!(
            "{finished} episodes stored in {}{}",
            dir.display(),
            match status {
                RunStatus::Completed => String::new(),
                _ => format!("; resume with --resume {}", dir.display()),
            }
        );
    }
    Ok(interrupt.received().map_or(ExitCode::SUCCESS, |sig| ExitCode::from(crate::signals::exit_code(sig))))
}

/// `calibrate-geotact`: the force filter's threshold and the bed's behaviour, one row per bed.
fn calibrate_geotact_cmd(
    beds: &[String],
    grain_mm: &[f32],
    dt_ms: &[f32],
    seed: u64,
    json: bool,
    data_dir: &Path,
) -> Result<ExitCode> {
    use crate::tactile::geotact::{BedConfig, bed::scaled_count, calibrate};
    let objects = crate::tactile::geotact::objects::set();
    let can = objects.iter().find(|o| o.name == "TomatoSoupCan").unwrap_or(&objects[0]);
    let cache = crate::tactile::geotact::setup::beds_dir(data_dir);
    let configs: Vec<BedConfig> = if grain_mm.is_empty() {
        if !dt_ms.is_empty() {
            bail!("--dt-ms goes with --grain-mm");
        }
        beds.iter().map(|b| BedConfig::by_name(b)).collect::<Result<_>>()?
    } else {
        let paper = BedConfig::paper();
        let steps: Vec<f32> = if dt_ms.is_empty() { vec![paper.dt * 1000.0] } else { dt_ms.to_vec() };
        grain_mm
            .iter()
            .flat_map(|mm| steps.iter().map(move |dt| (*mm, *dt)))
            .map(|(mm, dt)| {
                let r = mm / 2000.0;
                BedConfig {
                    name: format!("{mm} mm, {dt} ms"),
                    grains: scaled_count(paper.grains, paper.grain_radius, r),
                    grain_radius: r,
                    dt: dt / 1000.0,
                    ..paper.clone()
                }
            })
            .collect()
    };
    let mut rows = Vec::new();
    for bed in &configs {
        let name = &bed.name;
        eprintln!("{name}: settling {} grains (cached in {}) and dragging…", bed.grains, cache.display());
        rows.push(calibrate::calibrate(bed, seed, can, Some(&cache))?);
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        print!("{}", calibrate::table(&rows));
    }
    Ok(ExitCode::SUCCESS)
}

#[derive(clap::Args, Debug)]
pub struct TrainGeotactArgs {
    /// geotact (the tabletop, then the bed), tabletop-only or granular-only; granular-only with
    /// --init of a tabletop-only checkpoint is geotact's curriculum in two commands
    #[arg(long, default_value = "geotact")]
    variant: String,
    /// The granular stage's bed: cpu or paper
    #[arg(long, default_value = "cpu")]
    bed: String,
    /// Policy steps on the tabletop (geotact, tabletop-only)
    #[arg(long, default_value_t = 20_000)]
    tabletop_steps: u64,
    /// Policy steps in the bed (geotact, granular-only)
    #[arg(long, default_value_t = 20_000)]
    granular_steps: u64,
    /// Episodes side by side
    #[arg(long, default_value_t = 8)]
    envs: usize,
    /// PPO's learning rate [default: 3e-4]
    #[arg(long)]
    lr: Option<f64>,
    /// PPO's entropy bonus [default: 0.01]
    #[arg(long)]
    entropy: Option<f64>,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Start from this checkpoint's weights (fine-tuning)
    #[arg(long)]
    init: Option<PathBuf>,
    /// Checkpoint folder [default: <data-dir>/trials/geotact-training/<variant>-<bed>-seed<seed>]
    #[arg(long)]
    out: Option<PathBuf>,
}

/// `train-geotact`: the policy's PPO training as a background job with progress; Ctrl-C stops
/// it after the rollout under way, and the same command resumes it.
fn train_geotact_cmd(a: TrainGeotactArgs, data_dir: &Path) -> Result<ExitCode> {
    use crate::tactile::geotact::policy::{self, Stage, TrainConfig};
    let mut config = TrainConfig::curriculum(&a.bed, a.tabletop_steps, a.granular_steps);
    config.envs = a.envs;
    config.seed = a.seed;
    config.ppo.lr = a.lr.unwrap_or(config.ppo.lr);
    config.ppo.entropy = a.entropy.unwrap_or(config.ppo.entropy);
    config.stages = match a.variant.as_str() {
        "geotact" => config.stages,
        "tabletop-only" => vec![Stage { bed: "tabletop".into(), steps: a.tabletop_steps }],
        "granular-only" => vec![Stage { bed: a.bed.clone(), steps: a.granular_steps }],
        other => bail!("--variant {other}: geotact, tabletop-only or granular-only"),
    };
    if a.bed == "tabletop" {
        bail!("--bed tabletop: the granular stage's bed is cpu or paper");
    }
    config.check()?;
    let dir = a.out.clone().unwrap_or_else(|| {
        cotrain::default_dir(data_dir, Task::Geotact, &format!("{}-{}-seed{}", a.variant, a.bed, a.seed))
    });
    let (init, cache) = (a.init.clone(), crate::tactile::geotact::setup::beds_dir(data_dir));
    let stages: Vec<String> = config.stages.iter().map(|s| format!("{} {} steps", s.bed, s.steps)).collect();
    eprintln!("training GEOTACT's policy ({}): {} → {}", a.variant, stages.join(", then "), dir.display());
    let interrupt = crate::signals::Interrupt::install()?;
    let job_dir = dir.clone();
    let mut job = crate::jobs::Job::start("training GEOTACT's policy", move |p: &crate::jobs::Progress| {
        let objects = crate::tactile::geotact::objects::set();
        policy::train(
            &objects,
            &config,
            &job_dir,
            init.as_deref(),
            Some(&cache),
            p,
            &crate::tactile::geotact::episode::spec,
        )
    });
    let state = super::follow_job(&mut job, Some(&interrupt))?;
    println!(
        "{} steps, {} episodes in {:.0} s; checkpoint {} (curve.csv beside it)",
        state.steps,
        state.episodes,
        state.seconds,
        dir.display()
    );
    Ok(interrupt.received().map_or(ExitCode::SUCCESS, |sig| ExitCode::from(crate::signals::exit_code(sig))))
}

/// `train-discriminator --task tandem`: the CNN on explorers' partial grids.
fn train_cnn_cmd(a: TrainDiscriminatorArgs, data_dir: &Path) -> Result<ExitCode> {
    let noise = a.noise.unwrap_or_else(|| Task::Tandem.default_noise());
    let explorers = if a.explorers.is_empty() {
        ["edge-follower", "not-go-back", "random-walk"].map(String::from).to_vec()
    } else {
        a.explorers
    };
    let shapes = Shape::load_set(a.objects.as_deref())?;
    let config = CnnConfig::by_name(&a.config, shapes.len() as i64)?;
    let name = if config == CnnConfig::paper(shapes.len() as i64) { "paper" } else { "small" };
    let out = a.out.unwrap_or_else(|| setup::models_dir(data_dir).join(format!("cnn-{name}.json")));
    let device = crate::learn::default_device();
    let (episodes, per_episode, max_actions, seed) = (a.episodes, a.per_episode, a.max_actions, a.seed);
    let request = cnn::DiscriminatorRequest {
        shapes,
        config,
        collection: Collection { explorers, episodes, noise, seed, per_episode, max_actions },
        training: TrainConfig { epochs: a.epochs, seed: seed as i64, ..Default::default() },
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
    print_trained(&path, &format!("{name}, {device:?}"), "grids", episodes, &file.report, started);
    Ok(ExitCode::SUCCESS)
}

/// `train-discriminator --task tandem3d`: PointNet++ on explorers' partial contact clouds.
fn train_pointnet_cmd(a: TrainDiscriminatorArgs, data_dir: &Path) -> Result<ExitCode> {
    if a.objects.is_some() {
        bail!("--objects: TANDEM3D has its ten built-in YCB objects");
    }
    let explorers = if a.explorers.is_empty() { vec!["not-go-back".into(), "random-walk".into()] } else { a.explorers };
    let collection = crate::tactile::tandem3d::pointnet::Collection3 {
        explorers,
        episodes: a.episodes,
        noise: crate::tactile::tandem3d::Noise3::of_rate(a.noise.unwrap_or_else(|| Task::Tandem3d.default_noise()))
            .into(),
        seed: a.seed,
        per_episode: a.per_episode,
        max_actions: a.max_actions,
    };
    let out = a.out.unwrap_or_else(|| setup::models_dir(data_dir).join(format!("pointnet-{}.json", a.config)));
    let started = std::time::Instant::now();
    let interrupt = crate::signals::Interrupt::install()?;
    let (config, epochs, seed) = (a.config.clone(), a.epochs, a.seed as i64);
    let mut job = crate::jobs::Job::start("training PointNet++", move |p: &crate::jobs::Progress| {
        crate::tactile::tandem3d::setup::train_pointnet(&config, collection, epochs, seed, &out, p)
    });
    let (path, file) = super::follow_job(&mut job, Some(&interrupt))?;
    print_trained(&path, &a.config, "clouds", a.episodes, &file.report, started);
    Ok(ExitCode::SUCCESS)
}

/// The line a training ends with: what it wrote, from what, and how well it did held out.
fn print_trained(
    path: &Path,
    what: &str,
    inputs: &str,
    episodes: usize,
    report: &crate::tactile::fit::TrainReport,
    started: std::time::Instant,
) {
    let best = &report.epochs[report.best_epoch];
    println!(
        "wrote {} ({what}): {} {inputs} from {episodes} episodes, held-out accuracy {:.1} % at epoch {} of {}, {:.0} s in all",
        path.display(),
        report.train_grids + report.validation_grids,
        best.validation_accuracy * 100.0,
        report.best_epoch + 1,
        report.epochs.len(),
        started.elapsed().as_secs_f64()
    );
}

fn import_cmd(req: crate::tactile::tandem::recorded::ImportRequest, data_dir: &Path) -> Result<ExitCode> {
    let interrupt = crate::signals::Interrupt::install()?;
    let data = data_dir.to_path_buf();
    let source = req.source.clone();
    let mut job = crate::jobs::Job::start("importing trial logs", move |p: &crate::jobs::Progress| {
        crate::tactile::tandem::recorded::import(&req, &data, p)
    });
    let imported = super::follow_job(&mut job, Some(&interrupt))?;
    for why in &imported.skipped {
        eprintln!("skipped: {why}");
    }
    for why in &imported.inconsistent {
        eprintln!("kept as recorded: {why}");
    }
    let (rows, _) = runs::table(std::slice::from_ref(&imported.dir))?;
    print!("{}", trials::table(&rows));
    println!("imported {} trials from {} into {}", imported.episodes, source.display(), imported.dir.display());
    Ok(ExitCode::SUCCESS)
}

fn judge_cmd(dir: &Path, data_dir: &Path, discriminator: Option<&Path>, json: bool) -> Result<ExitCode> {
    let interrupt = crate::signals::Interrupt::install()?;
    let (run, data, file) = (dir.to_path_buf(), data_dir.to_path_buf(), discriminator.map(Path::to_path_buf));
    let mut job = crate::jobs::Job::start("judging the stored grids", move |p: &crate::jobs::Progress| {
        crate::tactile::tandem::setup::judge_run(&run, &data, file.as_deref(), p)
    });
    let (meta, name, j) = super::follow_job(&mut job, Some(&interrupt))?;
    if json {
        println!("{}", serde_json::to_string_pretty(&j)?);
        return Ok(ExitCode::SUCCESS);
    }
    let what = meta.source.clone().unwrap_or_else(|| format!("{} at noise {}", meta.method, meta.noise_label()));
    println!("run {} ({what}): {} episodes, {} grids", meta.id, j.episodes, j.grids);
    println!("| judged by | success | sure before the last grid | first sure at grid |");
    println!("|---|---|---|---|");
    println!("| {} (recorded) | {:.2} | — | — |", meta.discriminator_label(), j.recorded_success);
    let sure_at = if j.sure > 0 { format!("{:.0} ± {:.0}", j.sure_at.0, j.sure_at.1) } else { "—".into() };
    println!("| {name}, stopping when sure | {:.2} | {} of {} | {sure_at} |", j.stopping_success, j.sure, j.episodes);
    println!("| {name}, on the last grid | {:.2} | — | — |", j.last_grid_success);
    Ok(ExitCode::SUCCESS)
}

/// The stored runs; the unreadable ones are named on stderr.
fn listed(data_dir: &Path) -> Result<Vec<(PathBuf, RunMeta, usize)>> {
    let listing = runs::list(data_dir)?;
    for (dir, why) in &listing.unreadable {
        eprintln!("{}: skipped: {why}", dir.display());
    }
    Ok(listing.runs)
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
