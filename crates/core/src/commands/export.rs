//! `orthotact sessions export`: a session in another format (CSV, JSON lines, XDF, LibEMG).

use anyhow::Result;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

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

/// `sessions export`: one line per file written.
pub fn run(args: ExportArgs, data_dir: &Path) -> Result<ExitCode> {
    use crate::session::export::{ExportOptions, export_session_watched};
    let dir = super::sessions::resolve_session(data_dir, &args.path);
    let opts = ExportOptions { format: args.format, out: args.out, anonymize: args.anonymize, force: args.force };
    // A long session's export shows its progress; Ctrl-C stops it before the files are written.
    let interrupt = crate::signals::Interrupt::install()?;
    let job_opts = opts.clone();
    let mut job =
        crate::jobs::Job::start("export", move |p: &crate::jobs::Progress| export_session_watched(&dir, &job_opts, p));
    let report = match super::follow_job(&mut job, Some(&interrupt)) {
        Ok(r) => r,
        Err(e) => match interrupt.received() {
            Some(sig) => {
                eprintln!("{e:#}");
                return Ok(ExitCode::from(crate::signals::exit_code(sig)));
            }
            None => return Err(e),
        },
    };
    for f in &report.files {
        println!("{}", f.summary);
    }
    for line in &report.skipped {
        eprintln!("{line}");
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
