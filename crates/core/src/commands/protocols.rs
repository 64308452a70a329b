//! `orthotact protocols`: list, show and validate protocols.

use super::origin;
use crate::config::{Definition, Library};
use crate::protocol::{Protocol, Stage};
use anyhow::Result;
use clap::Subcommand;
use std::path::PathBuf;
use std::process::ExitCode;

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

pub fn run(cmd: ProtocolsCmd, lib: &Library) -> Result<ExitCode> {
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
                        it.first.iter().map(|s| s.kind().name()).collect::<Vec<_>>().join(" → "),
                        if it.then.is_empty() {
                            "the same".into()
                        } else {
                            it.then.iter().map(|s| s.kind().name()).collect::<Vec<_>>().join(" → ")
                        }
                    ),
                    other => println!("#  {}. {} `{}`", i + 1, other.kind(), other.title()),
                }
            }
            println!();
            print!("{}", p.text);
        }
        ProtocolsCmd::Validate { file } => {
            let text = crate::files::read_regular_text(&file, crate::config::MAX_CONFIG_BYTES)?;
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
