//! `orthotact experiment`: the thesis comparisons, on the simulated cohort or the store's.

use crate::config::Library;
use crate::jobs::Progress;
use anyhow::Result;
use clap::Subcommand;
use std::path::Path;
use std::process::ExitCode;

/// What the neural experiments share: the cohort and its corpus seed, the model sizes (the
/// device is the global `--device`).
#[derive(clap::Args, Debug)]
pub struct NeuralRun {
    /// sim (S1–S5 simulated), sim:S1,S4, store (the store's real recordings) or store:p4,p7
    #[arg(long, default_value = "sim")]
    cohort: String,
    /// small (CPU) or paper
    #[arg(long, default_value = "small")]
    config: String,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(long)]
    json: bool,
}

/// `--config small|paper`: whether the paper's sizes were asked for.
pub(super) fn paper_config(config: &str) -> Result<bool> {
    match config {
        "small" => Ok(false),
        "paper" => Ok(true),
        other => anyhow::bail!("--config {other}: use small or paper"),
    }
}

#[derive(Subcommand, Debug)]
pub enum ExperimentCmd {
    /// SE-full, SE-partial, SM-partial and DSSM-partial: motor-command accuracy, Wilcoxon p-values
    Semiemg {
        /// sim (S1–S5 simulated), sim:S1,S4, store (the store's real sessions) or store:p4,p7
        #[arg(long, default_value = "sim")]
        cohort: String,
        /// Seeds to repeat the cohort with (comma separated)
        #[arg(long, value_delimiter = ',', default_value = "1,2,3")]
        seeds: Vec<u64>,
        #[arg(long)]
        json: bool,
    },
    /// MetaEMG against the 3-epoch and converged baselines: session or subject adaptation
    Metaemg {
        #[arg(long, value_enum, default_value = "session")]
        scenario: crate::experiment::metaemg::Scenario,
        /// Use only this fraction of each support set (ablation, 0.25–1.0)
        #[arg(long, default_value_t = 1.0)]
        support_fraction: f64,
        /// Meta-training epochs (default: 40 small, 50 paper)
        #[arg(long)]
        epochs: Option<usize>,
        /// Subject adaptation: train on only this many of the other subjects (ablation, 1–4)
        #[arg(long)]
        pretraining_subjects: Option<usize>,
        /// Start meta-training from random weights or from the pooled pretraining
        #[arg(long, value_enum, default_value = "random")]
        meta_init: crate::experiment::metaemg::MetaInit,
        #[command(flatten)]
        run: NeuralRun,
    },
    /// Self / Fine-tune / ChatEMG for LDA, RF and the transformer: condition, session or subject adaptation
    Chatemg {
        #[arg(long, value_enum, default_value = "session")]
        scenario: crate::experiment::chatemg::Scenario,
        /// Synthetic windows per intent (default: 32 small, 1000 paper)
        #[arg(long)]
        synthetic: Option<usize>,
        /// ChatEMG training iterations per intent (default: 400 small, 30000 paper)
        #[arg(long)]
        iterations: Option<usize>,
        #[command(flatten)]
        run: NeuralRun,
    },
    /// Two reciprocal-learning iterations per subject: accuracy and open-weight variance
    Reciprocal {
        /// sim (S1–S5 simulated), sim:S1,S4, store (the store's real sessions) or store:p4,p7
        #[arg(long, default_value = "sim")]
        cohort: String,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long)]
        json: bool,
    },
}

/// The cohort and its corpus for the neural experiments: the simulated four-condition corpus,
/// made once per seed and reused (the same seed gives the same sessions), or the store's own
/// recordings of the cohort's subjects.
fn neural_corpus(
    lib: &Library,
    data_dir: &Path,
    cohort: &str,
    seed: u64,
    device: tch::Device,
    progress: &Progress,
) -> Result<(crate::experiment::Cohort, Vec<crate::learn::corpus::RecordingRef>)> {
    use crate::experiment::Cohort;
    let cohort = crate::experiment::cohort(cohort, data_dir)?;
    let refs = match &cohort {
        Cohort::Sim(subjects) => {
            let corpus = crate::experiment::corpus_dir(&data_dir.join("experiments"), seed);
            progress.note(format!("training on {device:?}; corpus in {}", corpus.display()));
            progress.report(0.0, "the simulated cohort's visits (made once per seed)");
            crate::experiment::metaemg::sim_corpus(
                lib,
                crate::experiment::metaemg::SIM_VISITS,
                subjects,
                seed,
                &corpus,
            )?
        }
        Cohort::Store(subjects) => {
            let refs = crate::experiment::store_corpus(data_dir, subjects)?;
            progress.note(format!(
                "training on {device:?}; the store's {} recording(s) of {} in {}",
                refs.len(),
                subjects.join(", "),
                data_dir.display()
            ));
            refs
        }
    };
    Ok((cohort, refs))
}

/// Runs an experiment on a thread of its own, its progress (and the time left) on stderr, its
/// notes kept; Ctrl-C cancels it after the current step, keeping the sessions and models made.
fn in_background<T: Send + 'static>(
    name: &str,
    work: impl FnOnce(&Progress) -> Result<T> + Send + 'static,
) -> Result<T> {
    let interrupt = crate::signals::Interrupt::install()?;
    let mut job = crate::jobs::Job::start(name, work);
    super::follow_job(&mut job, Some(&interrupt))
}

/// Prints an outcome as JSON or as its table.
fn print<T: serde::Serialize>(outcome: &T, json: bool, table: impl Fn(&T) -> String) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(outcome)?);
    } else {
        print!("{}", table(outcome));
    }
    Ok(())
}

pub(super) fn run(cmd: ExperimentCmd, lib: &Library, data_dir: &Path) -> Result<ExitCode> {
    let (lib, data_dir) = (lib.clone(), data_dir.to_path_buf());
    // Experiment sessions go into their own folder of the store, apart from patients' sessions.
    let data = data_dir.join("experiments");
    match cmd {
        ExperimentCmd::Semiemg { cohort, seeds, json } => {
            use crate::experiment::{Cohort, semiemg};
            let outcome = in_background("semiemg", move |p| match crate::experiment::cohort(&cohort, &data_dir)? {
                Cohort::Sim(subjects) => semiemg::run(&lib, &subjects, &seeds, &data.join("semiemg"), p),
                // The recordings are what they are: one seed (the first) for the ensembles.
                Cohort::Store(subjects) => semiemg::run_store(&data_dir, &subjects, seeds[0], p),
            })?;
            print(&outcome, json, semiemg::render)?;
        }
        ExperimentCmd::Metaemg { scenario, support_fraction, epochs, pretraining_subjects, meta_init, run } => {
            use crate::experiment::metaemg;
            let paper = paper_config(&run.config)?;
            if !(0.0 < support_fraction && support_fraction <= 1.0) {
                anyhow::bail!("--support-fraction {support_fraction}: must be in (0, 1]");
            }
            let mut opts = if paper { metaemg::Options::paper(scenario) } else { metaemg::Options::small(scenario) };
            opts.support_fraction = support_fraction;
            opts.maml.epochs = epochs.unwrap_or(opts.maml.epochs);
            opts.meta_init = meta_init;
            if pretraining_subjects.is_some() && scenario != metaemg::Scenario::Subject {
                anyhow::bail!("--pretraining-subjects is an ablation of subject adaptation: add --scenario subject");
            }
            opts.pretraining_subjects = pretraining_subjects;
            opts.device = crate::learn::default_device();
            let outcome = in_background("metaemg", move |p| {
                let (cohort, refs) = neural_corpus(&lib, &data_dir, &run.cohort, run.seed, opts.device, p)?;
                metaemg::run(&refs, cohort.subjects(), &opts, run.seed as i64, p)
            })?;
            print(&outcome, run.json, metaemg::render)?;
        }
        ExperimentCmd::Chatemg { scenario, synthetic, iterations, run } => {
            use crate::experiment::chatemg;
            let paper = paper_config(&run.config)?;
            let mut opts = if paper { chatemg::Options::paper(scenario) } else { chatemg::Options::small(scenario) };
            opts.synthetic = synthetic.unwrap_or(opts.synthetic);
            opts.training.iterations = iterations.unwrap_or(opts.training.iterations);
            opts.device = crate::learn::default_device();
            let json = run.json;
            let outcome = in_background("chatemg", move |p| {
                let (cohort, refs) = neural_corpus(&lib, &data_dir, &run.cohort, run.seed, opts.device, p)?;
                // ChatEMG models are kept per cohort, scenario and subject: a rerun reuses what matches.
                let models =
                    data.join("chatemg").join(format!("models-{}-seed{}-{}", cohort.kind(), run.seed, run.config));
                chatemg::run(&refs, cohort.subjects(), &opts, run.seed as i64, &models, p)
            })?;
            print(&outcome, json, chatemg::render)?;
        }
        ExperimentCmd::Reciprocal { cohort, seed, json } => {
            use crate::experiment::{Cohort, reciprocal};
            let rows = in_background("reciprocal", move |p| match crate::experiment::cohort(&cohort, &data_dir)? {
                Cohort::Sim(subjects) => reciprocal::run(&lib, &subjects, seed, &data.join("reciprocal"), p),
                Cohort::Store(subjects) => reciprocal::run_store(&data_dir, &subjects, p),
            })?;
            print(&rows, json, |r| reciprocal::render(r))?;
        }
    }
    Ok(ExitCode::SUCCESS)
}
