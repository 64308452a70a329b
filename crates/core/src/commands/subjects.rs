//! `orthotact subjects`: enrol a subject, change an enrolment, list who is enrolled.

use super::origin;
use crate::config::Library;
use crate::config::profile::Side;
use crate::subjects::{self, Enrolment};
use anyhow::{Result, bail};
use clap::Subcommand;
use std::path::Path;
use std::process::ExitCode;

#[derive(Subcommand, Debug)]
pub enum SubjectsCmd {
    /// Enrol a subject under a pseudonym (written 0600 into <config-dir>/profiles/subjects/)
    Add(EnrolArgs),
    /// Change the given fields of an enrolled subject, keeping the others
    Edit(EnrolArgs),
    /// Every subject the console can start a session for
    List,
}

#[derive(clap::Args, Debug)]
pub struct EnrolArgs {
    /// The pseudonym (letters, digits, - or _; never a name)
    id: String,
    /// A line the operator reads on the home screen, e.g. "chronic stroke, second cohort"
    #[arg(long)]
    description: Option<String>,
    /// Fugl-Meyer upper-extremity score, 0–66
    #[arg(long)]
    fm_ue: Option<u32>,
    /// Modified Ashworth scale of the finger flexors, 0–4 (1+ as 1.5)
    #[arg(long)]
    mas: Option<f64>,
    /// The hand that wears the orthosis: left or right
    #[arg(long, value_parser = side)]
    affected_side: Option<Side>,
    /// left or right
    #[arg(long, value_parser = side)]
    handedness: Option<Side>,
    /// Whether the subject can extend the fingers actively: true or false
    #[arg(long)]
    active_finger_extension: Option<bool>,
}

fn side(text: &str) -> Result<Side, String> {
    match text {
        "left" => Ok(Side::Left),
        "right" => Ok(Side::Right),
        other => Err(format!("`{other}`: left or right")),
    }
}

impl From<EnrolArgs> for Enrolment {
    fn from(a: EnrolArgs) -> Self {
        Enrolment {
            id: a.id,
            description: a.description,
            fm_ue: a.fm_ue,
            mas: a.mas,
            affected_side: a.affected_side,
            handedness: a.handedness,
            active_finger_extension: a.active_finger_extension,
        }
    }
}

pub fn run(cmd: SubjectsCmd, lib: &Library, config_dir: Option<&Path>) -> Result<ExitCode> {
    let dir = || -> Result<&Path> {
        match config_dir {
            Some(d) => Ok(d),
            None => bail!("no config folder: pass --config-dir DIR or set ORTHOTACT_CONFIG (or HOME)"),
        }
    };
    match cmd {
        SubjectsCmd::Add(args) => {
            let path = subjects::enrol(dir()?, lib, &args.into())?;
            println!("enrolled: {}", path.display());
        }
        SubjectsCmd::Edit(args) => {
            let path = subjects::edit(dir()?, lib, &args.into())?;
            println!("updated: {}", path.display());
        }
        SubjectsCmd::List => {
            println!("{:<14} {:<10} clinical", "subject", "origin");
            for s in &lib.subjects {
                let clinical = subjects::clinical_summary(&s.value.clinical);
                println!("{:<14} {:<10} {clinical}", s.name, origin(&s.origin));
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
