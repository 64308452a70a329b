//! The command line's shape: global options and the list of commands (each command's own
//! arguments live beside its handler).

use super::{chatemg, console, corpus, evaluate, experiment, headless, import, profiles, protocols};
use super::{recordings, sessions, subjects, trials};
use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "orthotact",
    version,
    about = "Operator console for EMG-driven orthosis sessions and tactile robot trials"
)]
pub struct Cli {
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
    #[command(subcommand)]
    pub command: Option<Cmd>,
}

#[derive(Subcommand, Debug)]
pub enum Cmd {
    /// Open the console (the default)
    Console(console::ConsoleArgs),
    /// Run a protocol without a terminal, on the virtual clock, and print a report
    Headless(headless::HeadlessArgs),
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
    /// Turn the lab's recordings into a session of the store
    Import(import::ImportArgs),
    /// Train a classifier on stored recordings and test it on others, by their own labels
    Evaluate(Box<evaluate::EvaluateArgs>),
    /// Rerun a thesis comparison on the simulated cohort and print it beside the paper's table
    #[command(subcommand)]
    Experiment(experiment::ExperimentCmd),
    /// The offline corpus of the neural models: the store's recordings as tasks
    #[command(subcommand)]
    Corpus(corpus::CorpusCmd),
    /// ChatEMG: one model per intent continues a subject's EMG from a short prompt
    #[command(subcommand)]
    Chatemg(chatemg::ChatemgCmd),
    /// Tactile identification trials (TANDEM): train the discriminator, run methods, tabulate
    #[command(subcommand)]
    Trials(trials::TrialsCmd),
}
