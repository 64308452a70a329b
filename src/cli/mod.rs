//! Command line: a thin layer over the library. `args` holds the global options and the list of
//! commands; each command's file holds its arguments and its handler.

mod args;
mod chatemg;
mod console;
mod corpus;
mod evaluate;
mod experiment;
mod export;
mod headless;
mod import;
mod profiles;
mod protocols;
mod recordings;
mod sessions;
mod subjects;
mod trials;

pub use args::{Cli, Cmd};
pub use headless::EXIT_ABORTED;

use crate::config::{Library, Origin, default_user_dir};
use crate::session::default_data_dir;
use anyhow::{Context, Result};
use clap::Parser;
use std::io::IsTerminal;
use std::path::Path;
use std::process::ExitCode;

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
    let load = || {
        let lib = Library::load(config_dir.as_deref())?;
        // Named once per command; the command goes on without the file.
        for w in lib.warnings() {
            eprintln!("{w}");
        }
        anyhow::Ok(lib)
    };
    let command = cli.command.unwrap_or_else(default_command);
    // A file-size limit (`ulimit -f`) must fail the write with EFBIG, which names the file and
    // ends the session as a full disk does, rather than kill the process mid-recording.
    // SAFETY: ignoring a signal at start-up, before any thread exists.
    unsafe {
        libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
    }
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
            if let Some(code) = no_terminal("the console") {
                return Ok(code);
            }
            init_logging(cli.log_file.as_deref(), &data_dir)?;
            console::run(args, load()?, data_dir, config_dir)
        }
        Cmd::Headless(args) => {
            init_logging(cli.log_file.as_deref(), &data_dir)?;
            headless::run(args, &load()?, data_dir)
        }
        Cmd::Protocols(cmd) => protocols::run(cmd, &load()?),
        Cmd::Profiles(cmd) => profiles::run(cmd, &load()?),
        Cmd::Subjects(cmd) => subjects::run(cmd, &load()?, config_dir.as_deref()),
        Cmd::Sessions(cmd) => sessions::run(cmd, &data_dir),
        Cmd::Import(args) => import::run(args, &data_dir),
        Cmd::Evaluate(args) => evaluate::run(*args, &data_dir),
        Cmd::Experiment(cmd) => experiment::run(cmd, &load()?, &data_dir),
        Cmd::Corpus(cmd) => corpus::run(cmd, &data_dir),
        Cmd::Chatemg(cmd) => chatemg::run(cmd, &data_dir),
        Cmd::Trials(cmd) => trials::run(cmd, &data_dir, config_dir.as_deref()),
        Cmd::Recordings(cmd) => recordings::run(cmd),
    }
}

/// Waits for a background job, printing each new progress line on stderr; cancels it once
/// `stop` is set (Ctrl-C).
pub(super) fn follow_job<T: Send + 'static>(
    job: &mut crate::jobs::Job<T>,
    stop: Option<&crate::signals::Interrupt>,
) -> Result<T> {
    let (mut last, mut shown) = (String::new(), Shown::default());
    loop {
        if stop.is_some_and(|s| s.received().is_some()) {
            job.cancel();
        }
        let result = job.poll();
        let notes = job.take_notes();
        for note in &notes {
            shown.note(note);
        }
        if let Some(result) = result {
            if !last.is_empty() {
                shown.line(&last, true);
            }
            return result;
        }
        let (fraction, what) = job.progress();
        let line = format!("{:>3.0} %  {what}", fraction * 100.0);
        if !what.is_empty() && (line != last || !notes.is_empty()) {
            let left = job.left().map(|d| format!("  (about {} left)", crate::jobs::human(d))).unwrap_or_default();
            shown.line(&format!("{line}{left}"), false);
            last = line;
        }
        std::thread::sleep(std::time::Duration::from_millis(200));
    }
}

/// A progress line for stderr: rewritten in place on a terminal; into a pipe or a log, only a
/// few lines (the 1st, 10th, every 100th, and the last).
#[derive(Default)]
pub(super) struct Shown {
    last_decile: Option<usize>,
    count: usize,
}

impl Shown {
    /// A line that stays: on a terminal it goes above the progress line, which is drawn again
    /// with the next progress.
    pub(super) fn note(&mut self, text: &str) {
        if std::io::stderr().is_terminal() {
            eprint!("\r\x1b[2K");
        }
        eprintln!("{text}");
    }

    pub(super) fn line(&mut self, text: &str, last: bool) {
        self.count += 1;
        if std::io::stderr().is_terminal() {
            eprint!("\r\x1b[2K{text}");
            if last {
                eprintln!();
            }
            return;
        }
        let decile = if self.count < 100 { self.count.ilog10() as usize } else { 2 + self.count / 100 };
        if last || self.last_decile != Some(decile) {
            eprintln!("{text}");
            self.last_decile = Some(decile);
        }
    }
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

pub(super) fn origin(o: &Origin) -> String {
    match o {
        Origin::Builtin(_) => "built-in".into(),
        Origin::User(p) => p.display().to_string(),
    }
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
