//! `orthotact profiles`: list and show subject, device and robot profiles.

use super::origin;
use crate::config::Library;
use anyhow::Result;
use clap::Subcommand;
use std::process::ExitCode;

#[derive(Subcommand, Debug)]
pub enum ProfilesCmd {
    List,
    /// Show a profile by name (subjects, devices and robots are searched in that order)
    Show {
        name: String,
    },
}

pub fn run(cmd: ProfilesCmd, lib: &Library) -> Result<ExitCode> {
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
                    let hint = crate::text::closest(&name, all.iter().copied())
                        .map(|s| format!(" (did you mean `{s}`?)"))
                        .unwrap_or_default();
                    anyhow::bail!("no profile named `{name}`{hint}; available: {}", all.join(", "));
                }
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
