//! The command line's shape: global options and the list of commands (each command's own
//! arguments live beside its handler).

use super::{chatemg, console, corpus, evaluate, experiment, headless, import, trials};
use clap::{Parser, Subcommand};

#[derive(Parser, Debug)]
#[command(
    name = "orthotact",
    version,
    about = "Operator console for EMG-driven orthosis sessions and tactile robot trials"
)]
pub struct Cli {
    #[command(flatten)]
    pub globals: orthotact_core::commands::Globals,
    /// Where models train and run: auto (a GPU when libtorch sees one), cpu, cuda or cuda:N
    #[arg(long, global = true, value_name = "DEVICE", default_value = "auto")]
    pub device: String,
    #[command(subcommand)]
    pub command: Option<Cmd>,
}

#[derive(Subcommand, Debug)]
pub enum Cmd {
    /// Open the console (the default)
    Console(console::ConsoleArgs),
    /// Run a protocol without a terminal, on the virtual clock, and print a report
    Headless(headless::HeadlessArgs),
    /// The commands of the core's own concepts: protocols, profiles, subjects, sessions,
    /// recordings (they run in the light binary too)
    #[command(flatten)]
    Core(orthotact_core::commands::CoreCmd),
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
