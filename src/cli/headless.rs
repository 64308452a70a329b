//! `orthotact headless`: a protocol on the virtual clock, without a terminal, and its report.

use crate::config::{Library, parse_file};
use crate::headless::{HeadlessOptions, ReportFormat, Script};
use anyhow::{Context, Result};
use std::path::PathBuf;
use std::process::ExitCode;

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

pub(super) fn run(args: HeadlessArgs, lib: &Library, data_dir: PathBuf) -> Result<ExitCode> {
    let script = args.script.as_deref().map(parse_file::<Script>).transpose()?;
    let speed = args.speed.parse().map_err(anyhow::Error::msg)?;
    let interrupt = crate::signals::Interrupt::install().context("installing the signal handlers")?;
    let report = crate::headless::run(
        lib,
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
