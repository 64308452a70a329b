//! `orthotact console` (the default): the operator's terminal console.

use crate::config::Library;
use crate::headless::Speed;
use anyhow::Result;
use std::path::PathBuf;
use std::process::ExitCode;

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
    /// Who runs the sessions (initials or a staff pseudonym) [default: the one remembered in
    /// the config folder, else asked before the first session]
    #[arg(long, value_parser = operator_name)]
    pub operator: Option<String>,
    /// Clock speed of the session: realtime, or a factor such as 10x for rehearsals
    #[arg(long, default_value = "realtime")]
    pub speed: String,
}

pub(super) fn run(
    args: ConsoleArgs,
    library: Library,
    data_dir: PathBuf,
    config_dir: Option<PathBuf>,
) -> Result<ExitCode> {
    let speed: Speed = args.speed.parse().map_err(anyhow::Error::msg)?;
    if speed == Speed::Max {
        anyhow::bail!("the console runs on the wall clock: use --speed realtime or a factor such as 10x");
    }
    let stopped = crate::app::run(crate::app::ConsoleOptions {
        library,
        data_dir,
        config_dir,
        subject: args.subject,
        protocol: args.protocol,
        devices: args.devices,
        seed: args.seed,
        day: args.day,
        speed,
        operator: args.operator,
    })?;
    Ok(stopped.map_or(ExitCode::SUCCESS, |sig| ExitCode::from(crate::signals::exit_code(sig))))
}

fn operator_name(s: &str) -> Result<String, String> {
    if crate::vocab::is_valid_pseudonym(s) {
        Ok(s.to_owned())
    } else {
        Err("initials or a staff pseudonym: letters, digits, - or _, at most 32; never a name".into())
    }
}
