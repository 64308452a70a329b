//! `orthotact sessions`: list, show, report, recover and export the store's sessions.

use crate::session::{SessionStore, recover};
use anyhow::Result;
use clap::Subcommand;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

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
    /// Write reports/summary.md and the figures (SVG, with PNG copies) of a session again
    Report {
        path: PathBuf,
        /// Samples per intent in the t-SNE figure (0: none) [default: 400]
        #[arg(long)]
        tsne_samples: Option<usize>,
    },
    /// Export a session's completed recordings for other tools
    Export(super::export::ExportArgs),
}

/// Every sessions command but the report, which the full binary runs (`CoreCmd::needs_full`).
pub fn run(cmd: SessionsCmd, data_dir: &Path) -> Result<ExitCode> {
    match cmd {
        SessionsCmd::Report { .. } => anyhow::bail!("internal: the session report runs in {}", super::FULL_BINARY),
        SessionsCmd::List => list(data_dir)?,
        SessionsCmd::Show { path } => show(&resolve_session(data_dir, &path))?,
        SessionsCmd::Export(args) => return super::export::run(args, data_dir),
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
                match r.left_out() {
                    Some(_) => println!("  {} — empty: killed before its first flush, kept as a header only", r.file),
                    None => println!("  {} — {} samples", r.file, r.samples),
                }
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// `sessions list`: one line per session, and what needs recovering.
fn list(data_dir: &Path) -> Result<()> {
    let store = SessionStore::open(data_dir)?;
    let list = store.list()?;
    if list.is_empty() {
        println!("no sessions in {}", data_dir.display());
    } else {
        println!("{:<22} {:<16} {:<28} {:<21} {:>5}", "session", "protocol", "status", "started", "recs");
    }
    for s in &list {
        let done = s.meta.recordings.iter().filter(|r| r.holds_data()).count();
        println!(
            "{:<22} {:<16} {:<28} {:<21} {:>5}",
            s.meta.id,
            s.meta.start.protocol_name,
            s.status_name(),
            s.meta.start.started_at,
            done
        );
    }
    let crashed = list.iter().filter(|s| s.crashed).count();
    if crashed > 0 {
        println!("\n{crashed} interrupted session(s): run `orthotact sessions recover PATH` to keep their samples");
    }
    for s in list.iter().filter(|s| s.damaged.is_some()) {
        println!(
            "\n{} has a damaged session.json ({}): `orthotact sessions recover {}` rewrites it from what is readable",
            s.meta.id,
            s.damaged.as_deref().unwrap_or(""),
            s.dir.display()
        );
    }
    Ok(())
}

/// `sessions show`: a session's facts and its recordings.
fn show(dir: &Path) -> Result<()> {
    let s = SessionStore::load(dir)?;
    let m = &s.meta;
    println!("session   {}  ({})", m.id, s.status_name());
    println!("folder    {}", dir.display());
    println!("subject   {}   operator {}   seed {}", m.start.subject, m.start.operator, m.start.seed);
    println!("protocol  {}   devices {}   clock {}", m.start.protocol_name, m.start.devices_name, m.start.clock.name());
    println!("started   {}   ended {}", m.start.started_at, m.ended_at.as_deref().unwrap_or("-"));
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
    Ok(())
}

/// A session may be named by its folder or by its id (`S1/2026-12-13_1`) under the data root.
pub fn resolve_session(data_dir: &Path, path: &Path) -> PathBuf {
    if path.join("session.json").exists() { path.to_path_buf() } else { data_dir.join(path) }
}
