//! The command-line handlers of the core's own concepts (protocols, profiles, subjects,
//! sessions, recordings), their global options, and `main_light`: the `orthotact` binary,
//! which runs these without libtorch and hands every other command to `orthotact-full`.

pub mod export;
pub mod profiles;
pub mod protocols;
pub mod recordings;
pub mod sessions;
pub mod subjects;
pub mod sweep;

use crate::config::{Library, Origin, default_user_dir};
use crate::session::default_data_dir;
use anyhow::Result;
use clap::{Args, Parser, Subcommand};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The full binary, found beside `orthotact`.
pub const FULL_BINARY: &str = "orthotact-full";

/// The options every command takes.
#[derive(Args, Debug, Clone, Default)]
pub struct Globals {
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
}

impl Globals {
    pub fn data_dir(&self) -> PathBuf {
        self.data_dir.clone().unwrap_or_else(default_data_dir)
    }

    pub fn config_dir(&self) -> Option<PathBuf> {
        self.config_dir.clone().or_else(default_user_dir)
    }

    /// The protocol and profile library; each warning is named once per command, which goes
    /// on without the file.
    pub fn load(&self) -> Result<Library> {
        let lib = Library::load(self.config_dir().as_deref())?;
        for w in lib.warnings() {
            eprintln!("{w}");
        }
        Ok(lib)
    }
}

/// The commands the light binary runs itself.
#[derive(Subcommand, Debug)]
pub enum CoreCmd {
    /// List, show and validate protocols
    #[command(subcommand)]
    Protocols(protocols::ProtocolsCmd),
    /// List and show subject, device and robot profiles
    #[command(subcommand)]
    Profiles(profiles::ProfilesCmd),
    /// Enrol subjects (pseudonyms and clinical scores) and change their enrolment
    #[command(subcommand)]
    Subjects(subjects::SubjectsCmd),
    /// List, show and recover sessions
    #[command(subcommand)]
    Sessions(sessions::SessionsCmd),
    /// Inspect recording files (orthotact's or the lab's CSVs)
    #[command(subcommand)]
    Recordings(recordings::RecordingsCmd),
    /// Run one command over a grid of its flags, on this machine or as a Slurm job array, and
    /// follow and gather it (`sweep status|collect DIR`)
    Sweep(sweep::SweepArgs),
}

impl CoreCmd {
    /// Whether the full binary must run it: a session's report draws figures and a t-SNE.
    pub fn needs_full(&self) -> bool {
        matches!(self, CoreCmd::Sessions(sessions::SessionsCmd::Report { .. }))
    }

    pub fn run(self, globals: &Globals) -> Result<ExitCode> {
        match self {
            CoreCmd::Protocols(cmd) => protocols::run(cmd, &globals.load()?),
            CoreCmd::Profiles(cmd) => profiles::run(cmd, &globals.load()?),
            CoreCmd::Subjects(cmd) => subjects::run(cmd, &globals.load()?, globals.config_dir().as_deref()),
            CoreCmd::Sessions(cmd) => sessions::run(cmd, &globals.data_dir()),
            CoreCmd::Recordings(cmd) => recordings::run(cmd),
            CoreCmd::Sweep(args) => sweep::run(args, &globals.data_dir()),
        }
    }
}

#[derive(Parser, Debug)]
#[command(name = "orthotact", version)]
struct LightCli {
    #[command(flatten)]
    globals: Globals,
    #[command(subcommand)]
    command: Option<CoreCmd>,
}

/// The `orthotact` binary. The commands that load no model, simulate nothing and draw no
/// screen run here, in a binary that does not link libtorch and starts in milliseconds;
/// every other command, `--help` and a mistyped one included (the full binary knows every
/// command and names the closest), replaces this process with `orthotact-full` beside it,
/// with the same arguments.
pub fn main_light() -> ExitCode {
    match LightCli::try_parse() {
        Ok(LightCli { globals, command: Some(cmd) }) if !cmd.needs_full() => {
            start(false);
            finish(cmd.run(&globals))
        }
        Err(e) if e.kind() == clap::error::ErrorKind::DisplayVersion => e.exit(),
        _ => exec_full(),
    }
}

fn exec_full() -> ExitCode {
    use std::os::unix::process::CommandExt;
    let here = std::env::current_exe().ok();
    let Some(full) = here.as_deref().and_then(Path::parent).map(|d| d.join(FULL_BINARY)) else {
        eprintln!("error: cannot find this program's own path to start {FULL_BINARY}");
        return ExitCode::from(1);
    };
    if !full.is_file() {
        eprintln!(
            "error: {} is missing (it runs every command that trains, simulates or opens the console): \
             `cargo build --bins` or `make run` builds both binaries",
            full.display()
        );
        return ExitCode::from(1);
    }
    let (h, f) = (here.as_deref().and_then(modified), modified(&full));
    // Built together they are linked seconds apart; `cargo run --bin orthotact` relinks only
    // this one, and the other would run older code without a word.
    if let (Some(h), Some(f)) = (h, f)
        && h.duration_since(f).is_ok_and(|d| d.as_secs() > 120)
    {
        eprintln!(
            "warning: {} is older than this binary and may run older code (`cargo build --bins` builds both)",
            full.display()
        );
    }
    // Its usage lines and errors name the command the user typed, not the binary behind it.
    let arg0 = std::env::args_os().next().unwrap_or_else(|| "orthotact".into());
    let err = std::process::Command::new(&full).arg0(arg0).args(std::env::args_os().skip(1)).exec();
    eprintln!("error: starting {}: {err}", full.display());
    ExitCode::from(1)
}

fn modified(p: &Path) -> Option<std::time::SystemTime> {
    std::fs::metadata(p).and_then(|m| m.modified()).ok()
}

/// Process-wide settings before a command runs, before any thread exists.
#[allow(unsafe_code)]
pub fn start(console: bool) {
    // A file-size limit (`ulimit -f`) must fail the write with EFBIG, which names the file and
    // ends the session as a full disk does, rather than kill the process mid-recording.
    // SAFETY: ignoring a signal at start-up, before any thread exists.
    unsafe {
        libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
    }
    if !console {
        // Listing commands end quietly when their reader does (`… | head`) instead of panicking
        // on a broken pipe. The console keeps Rust's default: nothing there writes to a pipe.
        // SAFETY: restoring a signal's default disposition at start-up, before any thread exists.
        unsafe {
            libc::signal(libc::SIGPIPE, libc::SIG_DFL);
        }
    }
}

/// A command's exit: its code, or its error on stderr and 1.
pub fn finish(result: Result<ExitCode>) -> ExitCode {
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}

/// Waits for a background job, printing each new progress line on stderr; cancels it once
/// `stop` is set (Ctrl-C).
pub fn follow_job<T: Send + 'static>(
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
pub struct Shown {
    last_decile: Option<usize>,
    count: usize,
    /// The line a pipe was last given: the same line again says nothing new.
    printed: String,
}

impl Shown {
    /// A line that stays: on a terminal it goes above the progress line, which is drawn again
    /// with the next progress.
    pub fn note(&mut self, text: &str) {
        if std::io::stderr().is_terminal() {
            eprint!("\r\x1b[2K");
        }
        eprintln!("{text}");
    }

    pub fn line(&mut self, text: &str, last: bool) {
        self.count += 1;
        if std::io::stderr().is_terminal() {
            eprint!("\r\x1b[2K{text}");
            if last {
                eprintln!();
            }
            return;
        }
        if self.for_pipe(text, last) {
            eprintln!("{text}");
        }
    }

    /// Whether a pipe or a log gets `text`: the 1st, 10th and every 100th line, and the last,
    /// but never the line it was given just before.
    fn for_pipe(&mut self, text: &str, last: bool) -> bool {
        let decile = if self.count < 100 { self.count.ilog10() as usize } else { 2 + self.count / 100 };
        if text == self.printed || !(last || self.last_decile != Some(decile)) {
            return false;
        }
        self.last_decile = Some(decile);
        self.printed = text.to_owned();
        true
    }
}

/// Where a definition came from, as the listings print it.
pub fn origin(o: &Origin) -> String {
    match o {
        Origin::Builtin(_) => "built-in".into(),
        Origin::User(p) => p.display().to_string(),
    }
}

#[cfg(test)]
mod shown_tests {
    use super::Shown;

    #[test]
    fn a_pipe_gets_a_few_progress_lines_and_never_the_same_one_twice() {
        let mut shown = Shown::default();
        let mut given = Vec::new();
        for k in 1..=250 {
            // The line changes every 20 calls, as when notes arrive between progress steps.
            let text = format!("{:>3} %  step", k / 20);
            shown.count += 1;
            if shown.for_pipe(&text, k == 250) {
                given.push((k, text));
            }
        }
        let at: Vec<usize> = given.iter().map(|(k, _)| *k).collect();
        // The 10th repeats the 1st, so the next new line (the 20th) stands in for it.
        assert_eq!(at, [1, 20, 100, 200, 250], "{given:?}");
        // The same line again, as the last, is not repeated.
        let mut shown = Shown { count: 1, ..Shown::default() };
        assert!(shown.for_pipe("  0 %  starting", false));
        shown.count = 10;
        assert!(!shown.for_pipe("  0 %  starting", false), "0 % starting once, not again");
        shown.count = 11;
        assert!(!shown.for_pipe("  0 %  starting", true));
    }
}
