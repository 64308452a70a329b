//! `orthotact evaluate`: a classifier's accuracy on stored recordings (see
//! [`crate::experiment::evaluate`]).

use crate::experiment::evaluate::{self, Scenario, Selector};
use crate::model_spec::{ModelConfig, ModelPreset};
use anyhow::{Result, bail};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(clap::Args, Debug)]
pub struct EvaluateArgs {
    /// The subject(s) whose recordings are used (default: every subject of the store)
    #[arg(long)]
    pub subject: Vec<String>,
    /// A thesis scenario: self (first round → the rest of each recording), condition (one
    /// condition → the others), session (day 1 → day 2), subject (leave one subject out)
    #[arg(long, value_enum, conflicts_with_all = ["train", "test"])]
    pub scenario: Option<Scenario>,
    /// Training recordings: key=value pairs such as subject=p4,condition=resting/motor-off,round=first
    /// (keys: subject, session, day, condition, recording, round). A value may be a list
    /// `a|b|c` (any of them) and may start with `!` (none of them):
    /// `condition=!resting/motor-off`, `recording=*R_0*|*R_1*|*R_2*`
    #[arg(long, requires = "test")]
    pub train: Option<Selector>,
    /// Test recordings, as --train
    #[arg(long, requires = "train")]
    pub test: Option<Selector>,
    /// lda, shrinkage-lda, hudgins-lda (MAV ZC SSC WL of 200-sample windows), semiemg, forest,
    /// transformer, metaemg (meta-trained on the training parts, adapted on each test part's
    /// first round, scored on the rest), with the thesis's settings; or reactemg (a per-timestep
    /// transformer over 3 s windows, pretrained on the store's other subjects, see --adapt)
    #[arg(long, value_enum, default_value = "lda", conflicts_with = "model_config")]
    pub model: ModelPreset,
    /// A TOML model table (`kind = "lda"`, `shrinkage = "auto"`, `[input]` …), as a protocol's
    /// train stage takes
    #[arg(long, value_name = "FILE")]
    pub model_config: Option<PathBuf>,
    /// How reactemg meets the fold's training part after pretraining on the store's other
    /// subjects: full (every weight), lora (rank-16 adapters), head (the intent head), none
    /// (zero-shot) or scratch (no pretraining: the training part alone)
    #[arg(long, value_enum, default_value = "full")]
    pub adapt: crate::intent::reactemg::Adapt,
    /// reactemg reads raw recordings' samples themselves, rectified at their own ~200 Hz,
    /// instead of the live driver's 100 Hz envelope (with --adapt scratch: the pretraining
    /// corpus is envelopes)
    #[arg(long, conflicts_with = "compensate_shift")]
    pub raw: bool,
    /// reactemg pretrains on the simulated cohort (S1–S5, two visits each, made once under
    /// `<store>/experiments/corpus/`) instead of the store's recordings of other subjects
    #[arg(long)]
    pub pretrain_sim: bool,
    /// Add synthetic training data: `chatemg` trains ChatEMG's generators (small configuration)
    /// on the store's recordings of other subjects, once, and adds windows continuing the
    /// training part's stretches (lda, shrinkage-lda, forest, transformer)
    #[arg(long, value_enum)]
    pub augment: Option<AugmentWith>,
    /// Judge transitions with a 1 s buffer and no relax allowed (default: the stroke setting,
    /// a 4 s buffer with relax allowed, since relax leaves the orthosis where it is)
    #[arg(long)]
    pub strict_transitions: bool,
    /// Write one CSV per test part into DIR (`t, gt, prediction, p_relax, p_open, p_close`:
    /// the per-timestep predictions every event figure is computed from)
    #[arg(long, value_name = "DIR")]
    pub predictions: Option<PathBuf>,
    /// Undo an electrode shift: each test part's first round (relax, open, close) estimates how
    /// far the band is turned against the fold's training parts, and the part is turned back
    /// before the model reads it; the estimate is printed per part
    #[arg(long)]
    pub compensate_shift: bool,
    /// metaemg: meta-training epochs per fold [default: the thesis's 50]; fewer for a quick look
    /// (the adaptation at test time stays the thesis's)
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..))]
    pub meta_epochs: Option<u16>,
    /// Print JSON instead of the table
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum AugmentWith {
    Chatemg,
}

/// The folds the arguments choose: `--train`/`--test`, or a scenario's, each narrowed to
/// `--subject`.
fn folds_of(args: &EvaluateArgs, cat: &[crate::session::catalogue::Stored]) -> Result<(String, Vec<evaluate::Fold>)> {
    // `--subject` narrows a selection that names no subject of its own; without it, one
    // selection covers the whole store.
    let per_subject = |sel: &Selector| -> Vec<Selector> {
        if args.subject.is_empty() {
            return vec![sel.clone()];
        }
        args.subject
            .iter()
            .map(|s| Selector {
                subject: sel.subject.clone().or(Some(evaluate::Choice::one(s.clone()))),
                ..sel.clone()
            })
            .collect()
    };
    Ok(match (&args.scenario, &args.train, &args.test) {
        (_, Some(train), Some(test)) => {
            let mut folds = Vec::new();
            for (tr, te) in per_subject(train).iter().zip(&per_subject(test)) {
                folds.push(evaluate::custom_fold(cat, tr, te)?);
            }
            ("custom".to_owned(), folds)
        }
        (scenario, _, _) => {
            let scenario = scenario.unwrap_or(Scenario::Within);
            let mut folds = Vec::new();
            if scenario == Scenario::Subject {
                // Leave-one-out trains on every other subject of the store; `--subject` picks
                // which subjects are left out.
                let all = evaluate::scenario_folds(cat, &Selector::default(), scenario)?;
                let left_out = |f: &evaluate::Fold| f.test.first().map(|(i, _)| cat[*i].subject.as_str());
                folds.extend(
                    all.into_iter()
                        .filter(|f| args.subject.is_empty() || args.subject.iter().any(|s| left_out(f) == Some(s))),
                );
            } else {
                for sel in per_subject(&Selector::default()) {
                    folds.extend(evaluate::scenario_folds(cat, &sel, scenario)?);
                }
            }
            (scenario.name().to_owned(), folds)
        }
    })
}

pub fn run(args: EvaluateArgs, data_dir: &Path) -> Result<ExitCode> {
    // MetaEMG is not a per-row classifier: it adapts per test recording (its own fold scorer).
    let metaemg = args.model_config.is_none() && args.model == ModelPreset::Metaemg;
    if metaemg && args.compensate_shift {
        bail!("--compensate-shift: not with metaemg yet (it adapts on each test part's first round itself)");
    }
    if args.meta_epochs.is_some() && !metaemg {
        bail!("--meta-epochs: only --model metaemg meta-trains");
    }
    let reactemg = args.model_config.is_none() && args.model == ModelPreset::Reactemg;
    if args.augment.is_some() && (metaemg || reactemg) {
        bail!("--augment chatemg: for lda, shrinkage-lda, forest and transformer (the window and step models)");
    }
    if args.pretrain_sim && !reactemg {
        bail!("--pretrain-sim: only reactemg pretrains");
    }
    if args.raw && !reactemg {
        bail!("--raw: only reactemg reads raw samples (the window-feature models read raw files raw already)");
    }
    let config: ModelConfig = match &args.model_config {
        Some(file) => crate::config::parse_file(file)?,
        None if metaemg || reactemg => ModelConfig::default(),
        None => args.model.config().unwrap_or_default(),
    };
    let (cat, looped) = crate::session::catalogue::catalogue_and_left_out(data_dir)?;
    if !looped.is_empty() {
        eprintln!(
            "left out {} recording(s) of looped replays (their data repeats what was played before): {}",
            looped.len(),
            looped.join(", ")
        );
    }
    for s in &args.subject {
        if !cat.iter().any(|r| r.subject == *s) {
            let mut known: Vec<&str> = cat.iter().map(|r| r.subject.as_str()).collect();
            known.dedup();
            bail!("no completed recording of `{s}` in {} (subjects: {})", data_dir.display(), known.join(", "));
        }
    }
    let (name, folds) = folds_of(&args, &cat)?;
    let bar = std::io::stderr().is_terminal();
    let mut progress = |done: usize, total: usize, what: &str| {
        if done < total {
            let line = format!("[{:>3}/{total}] {what}", done + 1);
            if bar { eprint!("\r\x1b[2K{line}") } else { eprintln!("{line}") }
        } else if bar {
            eprint!("\r\x1b[2K");
        }
    };
    let scoring = evaluate::Scoring {
        rules: if args.strict_transitions {
            crate::intent::events::TransitionRules::STRICT
        } else {
            crate::intent::events::TransitionRules::STROKE
        },
        predictions: args.predictions.clone(),
        compensate_shift: args.compensate_shift,
    };
    let e = if reactemg {
        let mut opts = evaluate::ReactOptions::new(crate::learn::pretrain::models_dir(data_dir), args.adapt);
        opts.raw = args.raw;
        if args.pretrain_sim {
            if !args.adapt.pretrains() {
                bail!("--pretrain-sim: --adapt scratch pretrains on nothing");
            }
            let lib = crate::config::Library::load(None)?;
            let subjects: Vec<String> = crate::experiment::SIM_COHORT.iter().map(|s| s.to_string()).collect();
            let dir = crate::experiment::corpus_dir(&data_dir.join("experiments"), 1);
            eprintln!("the simulated cohort's sessions (made once) in {}", dir.display());
            let sim = crate::experiment::metaemg::sim_corpus(
                &lib,
                crate::experiment::metaemg::SIM_VISITS,
                &subjects,
                1,
                &dir,
            )?;
            opts.sim_corpus = Some(sim);
        }
        evaluate::evaluate_reactemg(&cat, &name, &folds, &opts, &scoring, &mut progress)?
    } else if metaemg {
        let mut opts = crate::experiment::metaemg::Options::small(crate::experiment::metaemg::Scenario::Session);
        opts.device = crate::learn::default_device();
        if let Some(epochs) = args.meta_epochs {
            opts.maml.epochs = epochs.into();
        }
        evaluate::evaluate_metaemg(&cat, &name, &folds, &opts, 1, &scoring, &mut progress)?
    } else {
        let augment = args.augment.map(|_| evaluate::Augmentation::new(data_dir.join(".models/chatemg-evaluate")));
        evaluate::evaluate(&cat, &name, &folds, &config, augment.as_ref(), &scoring, &mut progress)?
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&e)?);
    } else {
        print!("{}", evaluate::table(&e));
    }
    Ok(ExitCode::SUCCESS)
}
