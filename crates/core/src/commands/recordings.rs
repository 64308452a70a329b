//! `orthotact recordings stats`: what is in recording files, without importing them.

use anyhow::Result;
use clap::Subcommand;
use std::path::PathBuf;
use std::process::ExitCode;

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

pub fn run(cmd: RecordingsCmd) -> Result<ExitCode> {
    let RecordingsCmd::Stats { files, json } = cmd;
    stats(&files, json)
}

fn stats(files: &[PathBuf], json: bool) -> Result<ExitCode> {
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
