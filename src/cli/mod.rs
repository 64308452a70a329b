//! Command line: a thin layer over the library. `args` holds the global options and the list of
//! commands; each command's file holds its arguments and its handler.

mod args;
mod chatemg;
mod console;
mod corpus;
mod evaluate;
mod experiment;
mod headless;
mod import;
mod trials;

pub use args::{Cli, Cmd};
pub use headless::EXIT_ABORTED;
pub use orthotact_core::commands::FULL_BINARY;

pub(super) use orthotact_core::commands::follow_job;
use orthotact_core::commands::sessions::{SessionsCmd, resolve_session};
use orthotact_core::commands::{CoreCmd, Globals, finish, start};

use crate::session::SessionStore;
use anyhow::{Context, Result};
use clap::Parser;
use std::io::IsTerminal;
use std::path::Path;
use std::process::ExitCode;

/// `orthotact-full`: every command, libtorch linked. The `orthotact` binary runs the core's
/// own commands itself (`orthotact_core::commands::main_light`) and starts this one for the
/// rest.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let command = cli.command.unwrap_or_else(default_command);
    start(matches!(command, Cmd::Console(_)));
    // `auto` decides when a model first needs a device, so commands without one load no CUDA.
    let device = match crate::learn::DeviceChoice::parse(&cli.device) {
        Ok(crate::learn::DeviceChoice::Auto) => Ok(()),
        Ok(choice) => crate::learn::choose_device(choice).map(drop),
        Err(e) => Err(e),
    };
    finish(device.and_then(|()| run(command, &cli.globals)))
}

fn run(command: Cmd, g: &Globals) -> Result<ExitCode> {
    let data_dir = g.data_dir();
    match command {
        Cmd::Console(args) => {
            if let Some(code) = no_terminal("the console") {
                return Ok(code);
            }
            init_logging(g.log_file.as_deref(), &data_dir)?;
            console::run(args, g.load()?, data_dir, g.config_dir())
        }
        Cmd::Headless(args) => {
            init_logging(g.log_file.as_deref(), &data_dir)?;
            headless::run(args, &g.load()?, data_dir)
        }
        Cmd::Core(CoreCmd::Sessions(SessionsCmd::Report { path, tsne_samples })) => {
            session_report(&data_dir, &path, tsne_samples.unwrap_or(crate::report::TSNE_PER_INTENT))
        }
        Cmd::Core(cmd) => cmd.run(g),
        Cmd::Import(args) => import::run(args, &data_dir),
        Cmd::Evaluate(args) => evaluate::run(*args, &data_dir),
        Cmd::Experiment(cmd) => experiment::run(cmd, &g.load()?, &data_dir),
        Cmd::Corpus(cmd) => corpus::run(cmd, &data_dir),
        Cmd::Chatemg(cmd) => chatemg::run(cmd, &data_dir),
        Cmd::Trials(cmd) => trials::run(cmd, &data_dir, g.config_dir().as_deref()),
    }
}

/// `orthotact sessions report`: summary.md and the figures again.
fn session_report(data_dir: &Path, path: &Path, tsne_samples: usize) -> Result<ExitCode> {
    let dir = resolve_session(data_dir, path);
    let meta = SessionStore::load(&dir)?.meta;
    for line in meta.recordings.iter().filter_map(|r| r.left_out()) {
        eprintln!("{line}");
    }
    let opts = crate::report::ReportOptions { tsne_per_intent: tsne_samples, seed: meta.start.seed };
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
    Ok(ExitCode::SUCCESS)
}

/// `orthotact` alone opens the console, with exactly the defaults `orthotact console` has.
/// The console and the trial monitor draw on a terminal. Without one (a pipe, a cron job, CI)
/// they stop at once with exit 2, before anything is written.
pub(super) fn no_terminal(what: &str) -> Option<ExitCode> {
    if std::io::stdin().is_terminal() && std::io::stdout().is_terminal() {
        return None;
    }
    eprintln!(
        "error: {what} needs a terminal, and stdin or stdout is not one (for a scripted session: `orthotact \
         headless`; for trials without a screen: `orthotact trials run`)"
    );
    Some(ExitCode::from(2))
}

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::headless::Speed;

    #[test]
    fn orthotact_alone_opens_the_console_with_its_defaults() {
        // `make run` starts the binary without arguments.
        let Cmd::Console(args) = default_command() else { panic!("not the console") };
        assert_eq!((args.speed.as_str(), args.seed, args.day), ("realtime", 1, 1));
        assert_eq!(args.speed.parse::<Speed>(), Ok(Speed::Wall(1.0)));
    }
}
