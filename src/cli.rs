//! Command line: `orthotact [console]`, `headless`, `protocols`, `profiles`, `sessions`.

use crate::config::{Definition, Library, Origin, default_user_dir, parse_file};
use crate::headless::{HeadlessOptions, ReportFormat, Script, Speed};
use crate::protocol::{Protocol, Stage};
use crate::session::{SessionStore, default_data_dir, recover};
use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

mod evaluate;
mod trials;

#[derive(Parser, Debug)]
#[command(
    name = "orthotact",
    version,
    about = "Operator console for EMG-driven orthosis sessions and tactile robot trials"
)]
pub struct Cli {
    /// Session store root [default: $ORTHOTACT_DATA or ~/.local/share/orthotact/sessions]
    #[arg(long, global = true, value_name = "DIR")]
    pub data_dir: Option<PathBuf>,
    /// Folder whose protocols/ and profiles/ override the built-in ones by name
    /// [default: $ORTHOTACT_CONFIG or ~/.config/orthotact]
    #[arg(long, global = true, value_name = "DIR")]
    pub config_dir: Option<PathBuf>,
    /// Log file [default: <data-dir>/orthotact.log]; logs never go to the screen
    #[arg(long, global = true, value_name = "FILE")]
    pub log_file: Option<PathBuf>,
    #[command(subcommand)]
    pub command: Option<Cmd>,
}

#[derive(Subcommand, Debug)]
pub enum Cmd {
    /// Open the console (the default)
    Console(ConsoleArgs),
    /// Run a protocol without a terminal, on the virtual clock, and print a report
    Headless(HeadlessArgs),
    /// List, show and validate protocols
    #[command(subcommand)]
    Protocols(ProtocolsCmd),
    /// List and show subject, device and robot profiles
    #[command(subcommand)]
    Profiles(ProfilesCmd),
    /// List, show and recover sessions
    #[command(subcommand)]
    Sessions(SessionsCmd),
    /// Inspect recording files (orthotact's or the lab's CSVs)
    #[command(subcommand)]
    Recordings(RecordingsCmd),
    /// Turn the lab's recordings into a session of the store
    Import(ImportArgs),
    /// Train a classifier on stored recordings and test it on others, by their own labels
    Evaluate(evaluate::EvaluateArgs),
    /// Rerun a thesis comparison on the simulated cohort and print it beside the paper's table
    #[command(subcommand)]
    Experiment(ExperimentCmd),
    /// The offline corpus of the neural models: the store's recordings as tasks
    #[command(subcommand)]
    Corpus(CorpusCmd),
    /// ChatEMG: one model per intent continues a subject's EMG from a short prompt
    #[command(subcommand)]
    Chatemg(ChatemgCmd),
    /// Tactile identification trials (TANDEM): train the discriminator, run methods, tabulate
    #[command(subcommand)]
    Trials(trials::TrialsCmd),
}

#[derive(Subcommand, Debug)]
pub enum ChatemgCmd {
    /// Train the model of one intent on the store's recordings (a subject's, or all)
    Train {
        #[arg(long)]
        intent: crate::intent::Intent,
        #[arg(long)]
        subject: Option<String>,
        /// small (CPU) or paper
        #[arg(long, default_value = "small")]
        config: String,
        #[arg(long, default_value_t = 600)]
        iterations: usize,
        #[arg(long, default_value_t = 1)]
        seed: i64,
        /// Folder for <intent>.json and <intent>.safetensors
        #[arg(long)]
        out: PathBuf,
    },
    /// Continue real prompts and score the continuations against what really came next (NRMSE)
    Evaluate {
        #[arg(long)]
        model: PathBuf,
        #[arg(long)]
        subject: Option<String>,
        /// Prompt frames (1.5 s at 100 Hz)
        #[arg(long, default_value_t = 150)]
        prompt: usize,
        #[arg(long, default_value_t = 1)]
        seed: i64,
    },
    /// Write synthetic sequences, prompted from a recording's segments of the model's intent
    Generate {
        #[arg(long)]
        model: PathBuf,
        /// Recording whose segments give the prompts
        #[arg(long)]
        prompts_from: PathBuf,
        #[arg(long, default_value_t = 16)]
        count: usize,
        #[arg(long, default_value_t = 150)]
        prompt: usize,
        #[arg(long, default_value_t = 1)]
        seed: i64,
        /// CSV to write (gt, time_elapsed, emg0..emg7: readable as a recording)
        #[arg(long)]
        out: PathBuf,
    },
}

#[derive(Subcommand, Debug)]
pub enum CorpusCmd {
    /// Subjects, visits and conditions with their recordings
    List,
    /// Support and query windows per intent
    Stats {
        /// Samples per window
        #[arg(long, default_value_t = 200)]
        window: usize,
        /// Samples between window starts
        #[arg(long, default_value_t = 10)]
        stride: usize,
        #[arg(long)]
        subject: Option<String>,
    },
}

/// What the neural experiments share: the cohort and its corpus seed, the model sizes, the device.
#[derive(clap::Args, Debug)]
pub struct NeuralRun {
    /// sim (S1–S5 simulated), sim:S1,S4, store (the store's real recordings) or store:p4,p7
    #[arg(long, default_value = "sim")]
    cohort: String,
    /// small (CPU) or paper
    #[arg(long, default_value = "small")]
    config: String,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// auto (a GPU when present), cpu or cuda
    #[arg(long, default_value = "auto")]
    device: String,
    #[arg(long)]
    json: bool,
}

/// `--config small|paper`: whether the paper's sizes were asked for.
fn paper_config(config: &str) -> Result<bool> {
    match config {
        "small" => Ok(false),
        "paper" => Ok(true),
        other => anyhow::bail!("--config {other}: use small or paper"),
    }
}

#[derive(Subcommand, Debug)]
pub enum ExperimentCmd {
    /// SE-full, SE-partial, SM-partial and DSSM-partial: motor-command accuracy, Wilcoxon p-values
    Semiemg {
        /// sim (S1–S5 simulated), sim:S1,S4, store (the store's real sessions) or store:p4,p7
        #[arg(long, default_value = "sim")]
        cohort: String,
        /// Seeds to repeat the cohort with (comma separated)
        #[arg(long, value_delimiter = ',', default_value = "1,2,3")]
        seeds: Vec<u64>,
        #[arg(long)]
        json: bool,
    },
    /// MetaEMG against the 3-epoch and converged baselines: session or subject adaptation
    Metaemg {
        #[arg(long, value_enum, default_value = "session")]
        scenario: crate::experiment::metaemg::Scenario,
        /// Use only this fraction of each support set (ablation, 0.25–1.0)
        #[arg(long, default_value_t = 1.0)]
        support_fraction: f64,
        /// Meta-training epochs (default: 40 small, 50 paper)
        #[arg(long)]
        epochs: Option<usize>,
        /// Subject adaptation: train on only this many of the other subjects (ablation, 1–4)
        #[arg(long)]
        pretraining_subjects: Option<usize>,
        /// Start meta-training from random weights or from the pooled pretraining
        #[arg(long, value_enum, default_value = "random")]
        meta_init: crate::experiment::metaemg::MetaInit,
        #[command(flatten)]
        run: NeuralRun,
    },
    /// Self / Fine-tune / ChatEMG for LDA, RF and the transformer: condition, session or subject adaptation
    Chatemg {
        #[arg(long, value_enum, default_value = "session")]
        scenario: crate::experiment::chatemg::Scenario,
        /// Synthetic windows per intent (default: 32 small, 1000 paper)
        #[arg(long)]
        synthetic: Option<usize>,
        /// ChatEMG training iterations per intent (default: 400 small, 30000 paper)
        #[arg(long)]
        iterations: Option<usize>,
        #[command(flatten)]
        run: NeuralRun,
    },
    /// Two reciprocal-learning iterations per subject: accuracy and open-weight variance
    Reciprocal {
        /// sim (S1–S5 simulated), sim:S1,S4, store (the store's real sessions) or store:p4,p7
        #[arg(long, default_value = "sim")]
        cohort: String,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand, Debug)]
pub enum RecordingsCmd {
    /// Rest level, contrast, open/close similarity, smoothness and pattern drift of each file
    Stats {
        #[arg(required = true)]
        files: Vec<PathBuf>,
        #[arg(long)]
        json: bool,
    },
}

#[derive(clap::Args, Debug)]
pub struct ConsoleArgs {
    /// Preselect a subject
    #[arg(long)]
    pub subject: Option<String>,
    /// Preselect a protocol
    #[arg(long)]
    pub protocol: Option<String>,
    /// Preselect a device profile
    #[arg(long)]
    pub devices: Option<String>,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The subject's session index (1 = first visit); places the simulated armband
    #[arg(long, default_value_t = 1)]
    pub day: u32,
    /// Clock speed of the session: realtime, or a factor such as 10x for rehearsals
    #[arg(long, default_value = "realtime")]
    pub speed: String,
}

#[derive(clap::Args, Debug)]
pub struct HeadlessArgs {
    #[arg(long)]
    pub protocol: String,
    #[arg(long)]
    pub subject: String,
    #[arg(long, default_value = "sim")]
    pub devices: String,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The subject's session index (1 = first visit); places the simulated armband
    #[arg(long, default_value_t = 1)]
    pub day: u32,
    /// Operator actions at given points (TOML; see `headless::script`)
    #[arg(long, value_name = "FILE")]
    pub script: Option<PathBuf>,
    /// max (virtual clock), realtime, or a factor such as 10x (wall clock)
    #[arg(long, default_value = "max")]
    pub speed: String,
    #[arg(long, value_enum, default_value = "text")]
    pub report: ReportFormat,
    /// Operator pseudonym written to session.json
    #[arg(long, default_value = "operator")]
    pub operator: String,
    /// Print progress (recordings, syncs) to stderr
    #[arg(long)]
    pub progress: bool,
    /// Samples per intent in the report's t-SNE figure (0: no t-SNE)
    #[arg(long, default_value_t = crate::report::TSNE_PER_INTENT)]
    pub tsne_samples: usize,
}

#[derive(Subcommand, Debug)]
pub enum ProtocolsCmd {
    List,
    Show {
        name: String,
    },
    /// Check a protocol file; errors name the file, line, column and field
    Validate {
        file: PathBuf,
    },
}

#[derive(Subcommand, Debug)]
pub enum ProfilesCmd {
    List,
    /// Show a profile by name (subjects, devices and robots are searched in that order)
    Show {
        name: String,
    },
}

#[derive(Subcommand, Debug)]
pub enum SessionsCmd {
    List,
    Show {
        path: PathBuf,
    },
    /// Recover a session whose process died: keeps every sample up to the last flush
    Recover {
        path: PathBuf,
    },
    /// Write reports/summary.md and the SVG figures of a session again
    Report {
        path: PathBuf,
        /// Samples per intent in the t-SNE figure (0: none)
        #[arg(long, default_value_t = crate::report::TSNE_PER_INTENT)]
        tsne_samples: usize,
    },
    /// Export a session's completed recordings for other tools
    Export(ExportArgs),
}

#[derive(clap::Args, Debug)]
pub struct ExportArgs {
    /// Session folder, or its id under the data dir (`S1/2026-12-13_1`)
    pub path: PathBuf,
    #[arg(long, value_enum)]
    pub format: crate::session::export::ExportFormat,
    /// Output folder (created 0700; must be empty unless --force)
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Pseudonymize the subject; drop the operator, wall-clock times and notes
    #[arg(long)]
    pub anonymize: bool,
    /// Write into a folder that already holds files
    #[arg(long)]
    pub force: bool,
}

#[derive(clap::Args, Debug)]
pub struct ImportArgs {
    #[arg(long, value_enum)]
    pub format: ImportFormat,
    /// The lab's CSV files (100 Hz or 200 Hz layouts); for libemg, the collection's folders
    /// (or its files and collection_details.json)
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Pseudonym of the subject the session belongs to
    #[arg(long)]
    pub subject: String,
    /// One condition for every file (`hanging/motor-on`, `open-only`); without it each file's
    /// comes from its name (`p9_motor_hanging.csv`), and `arm-on-table/motor-off` when its name
    /// says none (the older files' numeric codes are kept as `code`)
    #[arg(long)]
    pub condition: Option<crate::protocol::Condition>,
    /// A TOML file of file-name patterns and conditions, in place of the built-in one
    #[arg(long, value_name = "FILE")]
    pub conditions: Option<PathBuf>,
    /// The time zone of the files' `current_time` (local wall time): UTC, local, or an offset
    /// such as +02:00
    #[arg(long, default_value = "local", allow_hyphen_values = true)]
    pub tz: String,
    /// The rate the files were recorded at, Hz (default: 200 for raw EMG, 100 for envelopes;
    /// libemg: collection_details.json's sampling_rate); the measured rate is used, and a
    /// difference is reported
    #[arg(long, value_name = "HZ")]
    pub rate: Option<f64>,
    /// Import files whose content the store already holds
    #[arg(long)]
    pub allow_duplicate: bool,
    /// Names of the labels 0, 1, 2, … when the data set has its own (comma separated, e.g.
    /// rest,open,close,pinch,point); default relax,open,close, or a LibEMG collection's names
    #[arg(long, value_delimiter = ',', value_name = "NAMES")]
    pub classes: Vec<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ImportFormat {
    /// The lab's MyHand CSVs
    Myhand,
    /// LibEMG's offline layout: R_<rep>_C_<class>_EMG.csv (or C_<class>_R_<rep>_emg.csv) and
    /// collection_details.json; one recording per rep, any number of classes
    Libemg,
}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}

#[allow(unsafe_code)]
fn run(cli: Cli) -> Result<ExitCode> {
    let data_dir = cli.data_dir.clone().unwrap_or_else(default_data_dir);
    let config_dir = cli.config_dir.clone().or_else(default_user_dir);
    let load = || Library::load(config_dir.as_deref()).map_err(anyhow::Error::from);
    let command = cli.command.unwrap_or_else(default_command);
    if !matches!(command, Cmd::Console(_)) {
        // Listing commands end quietly when their reader does (`… | head`) instead of panicking
        // on a broken pipe. The console keeps Rust's default: nothing there writes to a pipe.
        // SAFETY: restoring a signal's default disposition at start-up, before any thread exists.
        unsafe {
            libc::signal(libc::SIGPIPE, libc::SIG_DFL);
        }
    }
    match command {
        Cmd::Console(args) => {
            init_logging(cli.log_file.as_deref(), &data_dir)?;
            let lib = load()?;
            let speed: Speed = args.speed.parse().map_err(anyhow::Error::msg)?;
            if speed == Speed::Max {
                anyhow::bail!("the console runs on the wall clock: use --speed realtime or a factor such as 10x");
            }
            let stopped = crate::app::run(crate::app::ConsoleOptions {
                library: lib,
                data_dir,
                config_dir,
                subject: args.subject,
                protocol: args.protocol,
                devices: args.devices,
                seed: args.seed,
                day: args.day,
                speed,
            })?;
            Ok(stopped.map_or(ExitCode::SUCCESS, |sig| ExitCode::from(crate::signals::exit_code(sig))))
        }
        Cmd::Headless(args) => {
            init_logging(cli.log_file.as_deref(), &data_dir)?;
            let lib = load()?;
            let script = args.script.as_deref().map(parse_file::<Script>).transpose()?;
            let speed = args.speed.parse().map_err(anyhow::Error::msg)?;
            let interrupt = crate::signals::Interrupt::install().context("installing the signal handlers")?;
            let report = crate::headless::run(
                &lib,
                HeadlessOptions {
                    protocol: args.protocol,
                    subject: args.subject,
                    devices: args.devices,
                    seed: args.seed,
                    day: args.day,
                    script,
                    data_dir,
                    speed,
                    operator: args.operator,
                    progress: args.progress,
                    tsne_per_intent: args.tsne_samples,
                    interrupt: Some(interrupt.clone()),
                },
            )?;
            print!("{}", report.render(args.report));
            for step in &report.unfired_steps {
                eprintln!("warning: script step never fired: {step}");
            }
            Ok(headless_exit(&report, interrupt.received()))
        }
        Cmd::Protocols(cmd) => protocols(cmd, &load()?),
        Cmd::Profiles(cmd) => profiles(cmd, &load()?),
        Cmd::Sessions(cmd) => sessions(cmd, &data_dir),
        Cmd::Import(args) => import_recordings(args, &data_dir),
        Cmd::Evaluate(args) => evaluate::run(args, &data_dir),
        Cmd::Experiment(cmd) => experiment(cmd, &load()?, &data_dir),
        Cmd::Corpus(cmd) => corpus(cmd, &data_dir),
        Cmd::Chatemg(cmd) => chatemg(cmd, &data_dir),
        Cmd::Trials(cmd) => trials::run(cmd, &data_dir, config_dir.as_deref()),
        Cmd::Recordings(RecordingsCmd::Stats { files, json }) => recording_stats(&files, json),
    }
}

/// Exit status of `headless`: 0 completed, 3 aborted (by the script or the operator), 128 + n
/// stopped by signal n (the session is saved either way).
fn headless_exit(report: &crate::headless::Report, signal: Option<i32>) -> ExitCode {
    match (signal, report.status.as_str()) {
        (Some(sig), _) => ExitCode::from(crate::signals::exit_code(sig)),
        (None, "completed") => ExitCode::SUCCESS,
        _ => ExitCode::from(EXIT_ABORTED),
    }
}

/// A session that ended aborted.
pub const EXIT_ABORTED: u8 = 3;

/// Waits for a background job, printing each new progress line on stderr; cancels it once
/// `stop` is set (Ctrl-C).
fn follow_job<T: Send + 'static>(job: &mut crate::jobs::Job<T>, stop: Option<&crate::signals::Interrupt>) -> Result<T> {
    let mut shown = String::new();
    loop {
        if stop.is_some_and(|s| s.received().is_some()) {
            job.cancel();
        }
        if let Some(result) = job.poll() {
            return result;
        }
        let (fraction, what) = job.progress();
        if what != shown {
            eprintln!("{:>3.0} %  {what}", fraction * 100.0);
            shown = what.to_owned();
        }
        std::thread::sleep(std::time::Duration::from_millis(200));
    }
}

fn recording_stats(files: &[PathBuf], json: bool) -> Result<ExitCode> {
    if !json {
        println!(
            "{:<28} {:>6} {:>5} {:>6} {:>6} {:>6} {:>6} {:>6} {:>5} {:>6} {:>6}",
            "file", "rows", "Hz", "rest", "restsd", "open×", "close×", "o~c", "ac1", "halves", "alt"
        );
    }
    for f in files {
        let rec = crate::session::Recording::read(f)?;
        let s = rec.stats();
        let name = f.file_name().unwrap_or_default().to_string_lossy();
        if json {
            println!("{}", serde_json::json!({"file": f, "stats": s, "bad_rows": rec.bad_row_count}));
        } else {
            println!(
                "{:<28} {:>6} {:>5.0} {:>6.1} {:>6.1} {:>6.2} {:>6.2} {:>6.2} {:>5.2} {:>6} {:>6}",
                name,
                s.rows,
                s.rate_hz,
                s.rest_level,
                s.rest_sd,
                s.open_contrast,
                s.close_contrast,
                s.open_close_similarity,
                s.lag1_autocorrelation,
                s.pattern_change.map_or("—".into(), |c| format!("{:.3}", c.halves)),
                s.pattern_change.map_or("—".into(), |c| format!("{:.3}", c.alternate))
            );
        }
        if let Some(summary) = rec.bad_rows_summary() {
            eprintln!("{}: {summary}", f.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// `orthotact` alone opens the console, with exactly the defaults `orthotact console` has.
fn default_command() -> Cmd {
    Cli::parse_from(["orthotact", "console"]).command.expect("the console subcommand parses")
}

fn init_logging(file: Option<&Path>, data_dir: &Path) -> Result<()> {
    let path = file.map(Path::to_path_buf).unwrap_or_else(|| data_dir.join("orthotact.log"));
    if let Some(parent) = path.parent() {
        crate::session::fsutil::create_private_dir_all(parent)
            .with_context(|| format!("creating {}", parent.display()))?;
    }
    let f = crate::session::fsutil::append_private_file(&path)
        .with_context(|| format!("opening log file {}", path.display()))?;
    let filter = tracing_subscriber::EnvFilter::try_from_env("ORTHOTACT_LOG").unwrap_or_else(|_| "info".into());
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(false)
        .with_writer(std::sync::Mutex::new(f))
        .try_init();
    Ok(())
}

fn origin(o: &Origin) -> String {
    match o {
        Origin::Builtin(_) => "built-in".into(),
        Origin::User(p) => p.display().to_string(),
    }
}

fn protocols(cmd: ProtocolsCmd, lib: &Library) -> Result<ExitCode> {
    match cmd {
        ProtocolsCmd::List => {
            println!("{:<18} {:>7} {:>6}  {:<10} description", "name", "minutes", "recs", "origin");
            for p in &lib.protocols {
                println!(
                    "{:<18} {:>7.1} {:>6}  {:<10} {}",
                    p.name,
                    p.value.planned_seconds() / 60.0,
                    p.value.recording_count(),
                    origin(&p.origin),
                    p.value.description
                );
            }
        }
        ProtocolsCmd::Show { name } => {
            let p = lib.protocol(&name)?;
            println!("# {} ({}) — {}", p.name, p.origin, p.value.description);
            println!(
                "# {} stages, {} recordings, about {:.0} min without prompts",
                p.value.stages.len(),
                p.value.recording_count(),
                p.value.planned_seconds() / 60.0
            );
            for (i, s) in p.value.stages.iter().enumerate() {
                match s {
                    Stage::Collect(c) => println!(
                        "#  {}. collect `{}`: {} conditions × {} recordings × {} rounds, {} cues of {} s",
                        i + 1,
                        s.title(),
                        c.conditions.len(),
                        c.recordings_per_condition,
                        c.rounds,
                        c.cues().len(),
                        c.cue_seconds
                    ),
                    Stage::Break(b) => {
                        println!("#  {}. break `{}`: {} s", i + 1, s.title(), b.seconds)
                    }
                    Stage::Iterate(it) => println!(
                        "#  {}. iterate `{}` × {}: first {}, then {}",
                        i + 1,
                        s.title(),
                        it.iterations,
                        it.first.iter().map(|s| s.kind()).collect::<Vec<_>>().join(" → "),
                        if it.then.is_empty() {
                            "the same".into()
                        } else {
                            it.then.iter().map(|s| s.kind()).collect::<Vec<_>>().join(" → ")
                        }
                    ),
                    other => println!("#  {}. {} `{}`", i + 1, other.kind(), other.title()),
                }
            }
            println!();
            print!("{}", p.text);
        }
        ProtocolsCmd::Validate { file } => {
            let text = std::fs::read_to_string(&file).with_context(|| format!("{}: cannot read", file.display()))?;
            match Protocol::parse(&file.display().to_string(), &text) {
                Ok(p) => println!(
                    "{}: ok — {} stages, {} recordings, about {:.0} min",
                    file.display(),
                    p.stages.len(),
                    p.recording_count(),
                    p.planned_seconds() / 60.0
                ),
                Err(e) => {
                    eprintln!("error: {e}");
                    return Ok(ExitCode::from(2));
                }
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn profiles(cmd: ProfilesCmd, lib: &Library) -> Result<ExitCode> {
    match cmd {
        ProfilesCmd::List => {
            println!("{:<9} {:<14} {:<10} description", "kind", "name", "origin");
            for s in &lib.subjects {
                println!("{:<9} {:<14} {:<10} {}", "subject", s.name, origin(&s.origin), s.value.description);
            }
            for d in &lib.devices {
                println!("{:<9} {:<14} {:<10} {}", "devices", d.name, origin(&d.origin), d.value.description);
            }
            for r in &lib.robots {
                println!("{:<9} {:<14} {:<10} {}", "robot", r.name, origin(&r.origin), r.value.description);
            }
        }
        ProfilesCmd::Show { name } => {
            let found = lib
                .subjects
                .iter()
                .find(|e| e.name == name)
                .map(|e| (&e.origin, &e.text))
                .or_else(|| lib.devices.iter().find(|e| e.name == name).map(|e| (&e.origin, &e.text)))
                .or_else(|| lib.robots.iter().find(|e| e.name == name).map(|e| (&e.origin, &e.text)));
            match found {
                Some((o, text)) => {
                    println!("# {name} ({o})");
                    print!("{text}");
                }
                None => {
                    let all: Vec<&str> = lib
                        .subjects
                        .iter()
                        .map(|e| e.name.as_str())
                        .chain(lib.devices.iter().map(|e| e.name.as_str()))
                        .chain(lib.robots.iter().map(|e| e.name.as_str()))
                        .collect();
                    let hint = crate::config::closest(&name, all.iter().copied())
                        .map(|s| format!(" (did you mean `{s}`?)"))
                        .unwrap_or_default();
                    anyhow::bail!("no profile named `{name}`{hint}; available: {}", all.join(", "));
                }
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn sessions(cmd: SessionsCmd, data_dir: &Path) -> Result<ExitCode> {
    match cmd {
        SessionsCmd::List => {
            let store = SessionStore::open(data_dir)?;
            let list = store.list()?;
            if list.is_empty() {
                println!("no sessions in {}", data_dir.display());
            } else {
                println!("{:<22} {:<16} {:<28} {:<21} {:>5}", "session", "protocol", "status", "started", "recs");
            }
            for s in &list {
                let done = s.meta.recordings.iter().filter(|r| r.outcome.holds_data()).count();
                println!(
                    "{:<22} {:<16} {:<28} {:<21} {:>5}",
                    s.meta.id,
                    s.meta.protocol_name,
                    s.status_name(),
                    s.meta.started_at,
                    done
                );
            }
            let crashed = list.iter().filter(|s| s.crashed).count();
            if crashed > 0 {
                println!(
                    "\n{crashed} interrupted session(s): run `orthotact sessions recover PATH` to keep their samples"
                );
            }
            for s in list.iter().filter(|s| s.damaged.is_some()) {
                println!(
                    "\n{} has a damaged session.json ({}): `orthotact sessions recover {}` rewrites it from what is readable",
                    s.meta.id,
                    s.damaged.as_deref().unwrap_or(""),
                    s.dir.display()
                );
            }
        }
        SessionsCmd::Show { path } => {
            let dir = resolve_session(data_dir, &path);
            let s = SessionStore::load(&dir)?;
            let m = &s.meta;
            println!("session   {}  ({})", m.id, s.status_name());
            println!("folder    {}", dir.display());
            println!("subject   {}   operator {}   seed {}", m.subject, m.operator, m.seed);
            println!("protocol  {}   devices {}   clock {}", m.protocol_name, m.devices_name, m.clock);
            println!("started   {}   ended {}", m.started_at, m.ended_at.as_deref().unwrap_or("-"));
            println!("software  {} {}", m.software.name, m.software.version);
            // One column per class: relax, open, close, or the data set's own.
            let classes = m.recordings.iter().map(|r| r.samples_per_label.len()).max().unwrap_or(3).max(3);
            let names: String = (0..classes).map(|k| format!(" {:>7}", m.class_name(k))).collect();
            println!(
                "\n{:<40} {:<24} {:<10} {:>8} {:>7} {:<8}{names}  source",
                "recording", "condition", "outcome", "samples", "Hz", "signal"
            );
            for r in &m.recordings {
                let outcome = serde_json::to_value(r.outcome)?.as_str().unwrap_or("").to_owned();
                let counts: String = (0..classes).map(|k| format!(" {:>7}", r.samples_of(k))).collect();
                let source = match &r.info.source {
                    Some(src) => {
                        let code = src.code.as_deref().map(|c| format!(" (code {c})")).unwrap_or_default();
                        format!("{}{code}", src.name)
                    }
                    None if r.synthetic => "generated".into(),
                    None => "recorded".into(),
                };
                let extra = if r.info.extra_columns.is_empty() {
                    String::new()
                } else {
                    format!("; also {}", r.info.extra_columns.join(" "))
                };
                let looped = if r.looped { "; looped replay (never scored)" } else { "" };
                println!(
                    "{:<40} {:<24} {:<10} {:>8} {:>7.1} {:<8}{counts}  {source}{extra}{looped}",
                    r.file,
                    r.condition.name(),
                    outcome,
                    r.samples,
                    m.rate_of(r),
                    m.signal_of(r).name(),
                );
            }
            if let Some(rec) = &m.recovery {
                println!(
                    "\nrecovered {} — kept {} samples, dropped {} bytes of half-written rows",
                    rec.recovered_at, rec.samples_kept, rec.bytes_dropped
                );
            }
            if s.crashed {
                println!("\nthis session was interrupted: run `orthotact sessions recover {}`", dir.display());
            }
            if let Some(why) = &s.damaged {
                println!(
                    "\nsession.json is damaged ({why}); what is shown is what could be read of it.\n\
                     `orthotact sessions recover {}` rewrites it and keeps the original as session.json.damaged",
                    dir.display()
                );
            }
        }
        SessionsCmd::Export(args) => return export_session(args, data_dir),
        SessionsCmd::Report { path, tsne_samples } => {
            let dir = resolve_session(data_dir, &path);
            let seed = SessionStore::load(&dir)?.meta.seed;
            let opts = crate::report::ReportOptions { tsne_per_intent: tsne_samples, seed };
            let progress = crate::jobs::Progress::to(|fraction, what| {
                eprint!("\r{what}: {:>3.0} %   ", fraction * 100.0);
            });
            let files = crate::report::write_session_report_watched(&dir, &opts, &progress)?;
            if tsne_samples > 0 {
                eprintln!();
            }
            for f in files {
                println!("wrote {}", f.display());
            }
        }
        SessionsCmd::Recover { path } => {
            let dir = resolve_session(data_dir, &path);
            let report = recover(&dir)?;
            println!(
                "recovered {}: {} recording(s), {} samples kept, {} bytes of half-written rows dropped",
                dir.display(),
                report.recordings.len(),
                report.samples_kept,
                report.bytes_dropped
            );
            for r in &report.recordings {
                println!("  {} — {} samples", r.file, r.samples);
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn chatemg(cmd: ChatemgCmd, data_dir: &Path) -> Result<ExitCode> {
    use crate::learn::{chatemg, corpus, onboard, tokens};
    let refs_of = |subject: &Option<String>| -> Result<Vec<corpus::RecordingRef>> {
        let refs: Vec<_> = corpus::recordings(data_dir)?
            .into_iter()
            .filter(|r| subject.as_ref().is_none_or(|s| &r.subject == s))
            .collect();
        if refs.is_empty() {
            anyhow::bail!(
                "no completed recordings{} in {}",
                subject.as_ref().map(|s| format!(" of {s}")).unwrap_or_default(),
                data_dir.display()
            );
        }
        Ok(refs)
    };
    match cmd {
        ChatemgCmd::Train { intent, subject, config, iterations, seed, out } => {
            let config =
                if paper_config(&config)? { chatemg::ChatEmgConfig::paper() } else { chatemg::ChatEmgConfig::small() };
            let refs = refs_of(&subject)?;
            let training = chatemg::TrainConfig { iterations, seed, eval_every: 50, ..chatemg::TrainConfig::paper() };
            let device = crate::learn::default_device();
            eprintln!("training the `{intent}` model on {} recordings ({device:?})", refs.len());
            // Progress by message, as a console job would show it.
            let mut job = crate::jobs::Job::start("chatemg", move |p: &crate::jobs::Progress| {
                onboard::train(&refs, intent, config, &training, &out, device, Some(p)).map(|(path, report)| {
                    eprintln!(
                        "loss {:.3} → {:.3}{}",
                        report.losses.first().copied().unwrap_or(f64::NAN),
                        report.losses.last().copied().unwrap_or(f64::NAN),
                        if report.stopped_early { " (stopped early on the validation loss)" } else { "" }
                    );
                    println!("wrote {}", path.display());
                })
            });
            follow_job(&mut job, None)?;
        }
        ChatemgCmd::Evaluate { model, subject, prompt, seed } => {
            let refs = refs_of(&subject)?;
            let scores = onboard::evaluate(&model, &refs, prompt, chatemg::Sampling { seed, ..Default::default() })?;
            if scores.is_empty() {
                anyhow::bail!("no segment of the model's intent is long enough to prompt and compare");
            }
            println!(
                "NRMSE of {} continuations after a {prompt}-frame prompt: mean {:.1} %, sd {:.1} % (thesis: 3–6 %)",
                scores.len(),
                crate::experiment::mean(&scores) * 100.0,
                crate::experiment::sd(&scores) * 100.0
            );
        }
        ChatemgCmd::Generate { model, prompts_from, count, prompt, seed, out } => {
            let (m, file) = chatemg::load_model(&model, crate::learn::default_device())?;
            let rec = crate::session::Recording::read(&prompts_from)?;
            let emg: Vec<_> = rec.samples.iter().map(|s| s.emg).collect();
            let labels: Vec<u8> = rec.samples.iter().map(|s| s.gt).collect();
            let len = onboard::sequence_len(&m.config);
            let prompts: Vec<Vec<tokens::Frame>> =
                tokens::intent_sequences(&emg, &labels, file.intent.label(), prompt, prompt);
            if prompts.is_empty() {
                anyhow::bail!(
                    "{}: no `{}` segment of {prompt} frames to prompt with",
                    prompts_from.display(),
                    file.intent
                );
            }
            let sequences = onboard::synthesize(&m, &prompts, count, seed, |done| {
                eprintln!("{done}/{count} sequences");
                true
            })?;
            onboard::write_csv(&out, file.intent, &sequences)?;
            println!("wrote {count} synthetic `{}` sequences of {len} frames to {}", file.intent, out.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn corpus(cmd: CorpusCmd, data_dir: &Path) -> Result<ExitCode> {
    use crate::learn::corpus;
    let refs = corpus::recordings(data_dir)?;
    if refs.is_empty() {
        println!("no completed recordings in {}", data_dir.display());
        return Ok(ExitCode::SUCCESS);
    }
    match cmd {
        CorpusCmd::List => {
            println!("{:<10} {:>5} {:<26} {:>10}", "subject", "visit", "condition", "recordings");
            let mut groups: Vec<(String, u32, String, usize)> = Vec::new();
            for r in &refs {
                let key = (r.subject.clone(), r.day, r.condition.name().to_owned());
                match groups.last_mut() {
                    Some(g) if (g.0.as_str(), g.1, g.2.as_str()) == (key.0.as_str(), key.1, key.2.as_str()) => g.3 += 1,
                    _ => groups.push((key.0, key.1, key.2, 1)),
                }
            }
            for (s, d, c, n) in groups {
                println!("{s:<10} {d:>5} {c:<26} {n:>10}");
            }
            println!("{} recordings of {} subjects", refs.len(), {
                let mut s: Vec<&str> = refs.iter().map(|r| r.subject.as_str()).collect();
                s.dedup();
                s.len()
            });
        }
        CorpusCmd::Stats { window, stride, subject } => {
            if window == 0 || stride == 0 {
                anyhow::bail!("--window and --stride must be at least 1");
            }
            let spec = corpus::WindowSpec { window, stride };
            println!(
                "{:<58} {:>7} {:>6} {:>6} {:>6}   {:>7} {:>6} {:>6} {:>6}",
                "recording", "support", "relax", "open", "close", "query", "relax", "open", "close"
            );
            for r in refs.iter().filter(|r| subject.as_ref().is_none_or(|s| &r.subject == s)) {
                let name = r.path.strip_prefix(data_dir).unwrap_or(&r.path).display().to_string();
                match corpus::task(r.clone(), spec) {
                    Ok(t) => {
                        let counts = |y: &tch::Tensor| -> [i64; 3] {
                            let v: Vec<i64> = Vec::try_from(y).unwrap_or_default();
                            [0, 1, 2].map(|k| v.iter().filter(|l| **l == k).count() as i64)
                        };
                        let (s, q) = (counts(&t.support.y), counts(&t.query.y));
                        println!(
                            "{name:<58} {:>7} {:>6} {:>6} {:>6}   {:>7} {:>6} {:>6} {:>6}",
                            t.support.len(),
                            s[0],
                            s[1],
                            s[2],
                            t.query.len(),
                            q[0],
                            q[1],
                            q[2]
                        );
                    }
                    Err(e) => println!("{name:<58} skipped: {e:#}"),
                }
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// `--device auto|cpu|cuda` of the training commands.
fn device_named(name: &str) -> Result<tch::Device> {
    Ok(match name {
        "auto" => crate::learn::default_device(),
        "cpu" => tch::Device::Cpu,
        "cuda" if crate::learn::default_device().is_cuda() => tch::Device::Cuda(0),
        "cuda" => anyhow::bail!("--device cuda: no GPU is visible to libtorch here"),
        other => anyhow::bail!("--device {other}: use auto, cpu or cuda"),
    })
}

/// The cohort and its corpus for the neural experiments: the simulated four-condition corpus,
/// made once per seed and reused (the same seed gives the same sessions), or the store's own
/// recordings of the cohort's subjects.
fn neural_corpus(
    lib: &Library,
    data_dir: &Path,
    run: &NeuralRun,
    device: tch::Device,
) -> Result<(crate::experiment::Cohort, Vec<crate::learn::corpus::RecordingRef>)> {
    use crate::experiment::Cohort;
    let cohort = crate::experiment::cohort(&run.cohort, data_dir)?;
    let refs = match &cohort {
        Cohort::Sim(subjects) => {
            let corpus = crate::experiment::corpus_dir(&data_dir.join("experiments"), run.seed);
            eprintln!("training on {device:?}; corpus in {}", corpus.display());
            crate::experiment::metaemg::sim_corpus(lib, "four-conditions", subjects, run.seed, &corpus)?
        }
        Cohort::Store(subjects) => {
            let refs = crate::experiment::store_corpus(data_dir, subjects)?;
            eprintln!(
                "training on {device:?}; the store's {} recording(s) of {} in {}",
                refs.len(),
                subjects.join(", "),
                data_dir.display()
            );
            refs
        }
    };
    Ok((cohort, refs))
}

fn experiment(cmd: ExperimentCmd, lib: &Library, data_dir: &Path) -> Result<ExitCode> {
    let progress = |what: &str| {
        eprintln!("{what}");
    };
    // Experiment sessions go into their own folder of the store, apart from patients' sessions.
    let data = data_dir.join("experiments");
    match cmd {
        ExperimentCmd::Semiemg { cohort, seeds, json } => {
            use crate::experiment::Cohort;
            let outcome = match crate::experiment::cohort(&cohort, data_dir)? {
                Cohort::Sim(subjects) => {
                    crate::experiment::semiemg::run(lib, &subjects, &seeds, &data.join("semiemg"), progress)?
                }
                // The recordings are what they are: one seed (the first) for the ensembles.
                Cohort::Store(subjects) => {
                    crate::experiment::semiemg::run_store(data_dir, &subjects, seeds[0], progress)?
                }
            };
            if json {
                println!("{}", serde_json::to_string_pretty(&outcome)?);
            } else {
                print!("{}", crate::experiment::semiemg::render(&outcome));
            }
        }
        ExperimentCmd::Metaemg { scenario, support_fraction, epochs, pretraining_subjects, meta_init, run } => {
            use crate::experiment::metaemg;
            let paper = paper_config(&run.config)?;
            if !(0.0 < support_fraction && support_fraction <= 1.0) {
                anyhow::bail!("--support-fraction {support_fraction}: must be in (0, 1]");
            }
            let mut opts = if paper { metaemg::Options::paper(scenario) } else { metaemg::Options::small(scenario) };
            opts.support_fraction = support_fraction;
            opts.maml.epochs = epochs.unwrap_or(opts.maml.epochs);
            opts.meta_init = meta_init;
            if pretraining_subjects.is_some() && scenario != metaemg::Scenario::Subject {
                anyhow::bail!("--pretraining-subjects is an ablation of subject adaptation: add --scenario subject");
            }
            opts.pretraining_subjects = pretraining_subjects;
            opts.device = device_named(&run.device)?;
            let (cohort, refs) = neural_corpus(lib, data_dir, &run, opts.device)?;
            let outcome = metaemg::run(&refs, cohort.subjects(), &opts, run.seed as i64, progress)?;
            if run.json {
                println!("{}", serde_json::to_string_pretty(&outcome)?);
            } else {
                print!("{}", metaemg::render(&outcome));
            }
        }
        ExperimentCmd::Chatemg { scenario, synthetic, iterations, run } => {
            use crate::experiment::chatemg;
            let paper = paper_config(&run.config)?;
            let mut opts = if paper { chatemg::Options::paper(scenario) } else { chatemg::Options::small(scenario) };
            opts.synthetic = synthetic.unwrap_or(opts.synthetic);
            opts.training.iterations = iterations.unwrap_or(opts.training.iterations);
            opts.device = device_named(&run.device)?;
            let (cohort, refs) = neural_corpus(lib, data_dir, &run, opts.device)?;
            // ChatEMG models are kept per cohort, scenario and subject: a rerun reuses what matches.
            let models = data.join("chatemg").join(format!("models-{}-seed{}-{}", cohort.kind(), run.seed, run.config));
            let mut report = |what: &str| progress(what);
            let outcome = chatemg::run(&refs, cohort.subjects(), &opts, run.seed as i64, &models, &mut report)?;
            if run.json {
                println!("{}", serde_json::to_string_pretty(&outcome)?);
            } else {
                print!("{}", chatemg::render(&outcome));
            }
        }
        ExperimentCmd::Reciprocal { cohort, seed, json } => {
            use crate::experiment::Cohort;
            let rows = match crate::experiment::cohort(&cohort, data_dir)? {
                Cohort::Sim(subjects) => {
                    crate::experiment::reciprocal::run(lib, &subjects, seed, &data.join("reciprocal"), progress)?
                }
                Cohort::Store(subjects) => crate::experiment::reciprocal::run_store(data_dir, &subjects, progress)?,
            };
            if json {
                println!("{}", serde_json::to_string_pretty(&rows)?);
            } else {
                print!("{}", crate::experiment::reciprocal::render(&rows));
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// `sessions export`: one line per file written.
fn export_session(args: ExportArgs, data_dir: &Path) -> Result<ExitCode> {
    use crate::session::export::{ExportOptions, export_session};
    let dir = resolve_session(data_dir, &args.path);
    let opts = ExportOptions { format: args.format, out: args.out, anonymize: args.anonymize, force: args.force };
    let report = export_session(&dir, &opts)?;
    for f in &report.files {
        println!("{}", f.summary);
    }
    if !report.foreign.is_empty() {
        eprintln!(
            "warning: {} file(s) in {} were there before this export and are not part of it",
            report.foreign.len(),
            opts.out.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// `import`: a summary per file; skipped rows go to stderr as `file:line: why`.
fn import_recordings(args: ImportArgs, data_dir: &Path) -> Result<ExitCode> {
    use crate::session::import::{ImportOptions, import_libemg, import_myhand};
    let utc_offset = crate::session::import::parse_utc_offset(&args.tz)?;
    if let Some(rate) = args.rate
        && !(1.0..=10_000.0).contains(&rate)
    {
        anyhow::bail!("--rate {rate}: give the recording rate in Hz, 1 to 10000");
    }
    let conditions = match &args.conditions {
        Some(file) => crate::config::parse_file(file)?,
        None => crate::session::conditions::ConditionMap::builtin(),
    };
    let store = SessionStore::open(data_dir)?;
    let opts = ImportOptions {
        condition: args.condition,
        conditions,
        utc_offset,
        declared_rate_hz: args.rate,
        allow_duplicate: args.allow_duplicate,
        classes: class_names(&args.classes)?,
        ..ImportOptions::new(&args.subject)
    };
    let report = match args.format {
        ImportFormat::Myhand => import_myhand(&store, &args.files, &opts)?,
        ImportFormat::Libemg => import_libemg(&store, &args.files, &opts)?,
    };
    let meta = SessionStore::load(&report.session_dir)?.meta;
    let when = match args.format {
        ImportFormat::Myhand => format!(
            "current_time read as local time at UTC{} ({})",
            crate::session::import::offset_name(utc_offset),
            if args.tz == "local" { "this machine's zone: --tz to change" } else { "--tz" }
        ),
        ImportFormat::Libemg => "LibEMG's files hold no times: samples evenly spaced at the rate".to_owned(),
    };
    println!(
        "imported {} recording(s) into {} ({}); {when}",
        report.recordings.len(),
        report.session_id,
        report.session_dir.display(),
    );
    for r in &report.recordings {
        let counts: Vec<String> = (0..r.entry.samples_per_label.len())
            .map(|k| format!("{} {}", meta.class_name(k), r.entry.samples_of(k)))
            .collect();
        let signal = r.entry.info.signal.unwrap_or_default();
        let extra = if r.entry.info.extra_columns.is_empty() {
            String::new()
        } else {
            format!(", kept {}", r.entry.info.extra_columns.join(" "))
        };
        println!(
            "  {} -> {}: {} ({}), {} samples, {signal} at {:.1} Hz ({}), code {}{extra}, {} bad row(s) skipped",
            r.source.display(),
            r.entry.file,
            r.entry.condition,
            r.condition_from,
            r.entry.samples,
            r.entry.info.rate_hz.unwrap_or_default(),
            counts.join(", "),
            r.entry.info.source.as_ref().and_then(|s| s.code.as_deref()).unwrap_or("-"),
            r.bad_row_count
        );
        if let Some(w) = &r.rate_warning {
            eprintln!("{}: {w}", r.source.display());
        }
        // A summary, never a line per row: a damaged file may have millions.
        if let Some(summary) = crate::session::summarize_bad_rows(r.bad_row_count, &r.bad_rows) {
            eprintln!("{}: {summary}", r.source.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// `--classes`: names a table can show (1–32 characters, no control characters), at most
/// [`crate::session::MAX_CLASSES`]; relax,open,close is the default and stored as none.
fn class_names(given: &[String]) -> Result<Vec<String>> {
    let names: Vec<String> = given.iter().map(|n| n.trim().to_owned()).collect();
    if names.len() > crate::session::MAX_CLASSES {
        anyhow::bail!("--classes: {} names; at most {}", names.len(), crate::session::MAX_CLASSES);
    }
    if let Some(bad) = names.iter().find(|n| n.is_empty() || n.chars().count() > 32 || n.chars().any(char::is_control))
    {
        anyhow::bail!("--classes: {bad:?} is not a class name (1 to 32 characters)");
    }
    let intents: Vec<String> = crate::intent::Intent::ALL.iter().map(|i| i.name().to_owned()).collect();
    Ok(if names == intents { Vec::new() } else { names })
}

/// A session may be named by its folder or by its id (`S1/2026-12-13_1`) under the data root.
fn resolve_session(data_dir: &Path, path: &Path) -> PathBuf {
    if path.join("session.json").exists() { path.to_path_buf() } else { data_dir.join(path) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orthotact_alone_opens_the_console_with_its_defaults() {
        // `make run` starts the binary without arguments.
        let Cmd::Console(args) = default_command() else { panic!("not the console") };
        assert_eq!((args.speed.as_str(), args.seed, args.day), ("realtime", 1, 1));
        assert_eq!(args.speed.parse::<Speed>(), Ok(Speed::Wall(1.0)));
    }
}
