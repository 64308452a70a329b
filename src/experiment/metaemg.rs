//! MetaEMG (METHODS.md) on the simulated cohort (S1–S5, two visits: the thesis's 8 recordings on
//! day 1 and 8 on day 2) or on the store's sessions. As in the thesis, *session adaptation* is one
//! experiment: meta-train on every subject's first visit, test on every second-visit recording;
//! *subject adaptation* leaves one subject out, trains on all the others' recordings and tests on
//! all of the subject's. Every test recording is a task: adapt on its first round, score the
//! rest. Baselines: no pretraining, and conventional pretraining on the pooled tasks. Every
//! method adapts the same way at test time — MAML's inner loop, full-batch Adam steps — for 3
//! epochs or to convergence (50), so only the starting point differs between them.

use crate::config::Library;
use crate::jobs::Progress;
use crate::learn::corpus::{self, RecordingRef, Task, WindowSet, WindowSpec};
use crate::learn::maml::{FunctionalMlp, MamlConfig, adapt, forward, meta_train};
use crate::learn::mlp::MlpConfig;
use crate::stats::{mean, sd};
use anyhow::{Result, bail};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;
use tch::Device;

pub const METHODS: [&str; 5] =
    ["no-pretraining 3 ep", "no-pretraining conv.", "pretraining 3 ep", "pretraining conv.", "MetaEMG"];
const M: usize = METHODS.len();
pub const PAPER_SESSION: [f64; M] = [52.1, 69.9, 70.6, 72.2, 74.4];
pub const PAPER_SUBJECT: [f64; M] = [54.1, 67.9, 68.7, 70.6, 71.5];

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Scenario {
    Session,
    Subject,
}

/// Where meta-training starts. From the pooled pretraining, MAML refines a starting point that
/// already classifies the training subjects (as Meta-Baseline does, Chen et al. 2021) instead of
/// finding one from random weights in a CPU budget.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum MetaInit {
    Random,
    Pretrained,
}

#[derive(Debug, Clone)]
pub struct Options {
    pub scenario: Scenario,
    pub model: MlpConfig,
    pub maml: MamlConfig,
    pub spec: WindowSpec,
    /// Adaptation epochs that count as "converged" (the thesis: 50).
    pub converged_epochs: usize,
    /// Epochs of conventional pretraining on the pooled tasks.
    pub pretrain_epochs: usize,
    /// Fraction of each support set used (the support-size ablation).
    pub support_fraction: f64,
    /// Subject adaptation with only this many of the other subjects to (meta-)train on (the
    /// pretraining-subjects ablation); all of them when `None`.
    pub pretraining_subjects: Option<usize>,
    pub meta_init: MetaInit,
    pub device: Device,
}

impl Options {
    /// The CPU configuration: the paper's 2 s windows every 100 ms, a narrower network.
    pub fn small(scenario: Scenario) -> Self {
        Options {
            scenario,
            model: MlpConfig::paper(),
            maml: MamlConfig::small(),
            spec: WindowSpec { window: 200, stride: 10 },
            converged_epochs: 50,
            pretrain_epochs: 10,
            support_fraction: 1.0,
            pretraining_subjects: None,
            meta_init: MetaInit::Random,
            device: Device::Cpu,
        }
    }

    pub fn paper(scenario: Scenario) -> Self {
        Options {
            scenario,
            model: MlpConfig::paper(),
            maml: MamlConfig::paper(),
            spec: WindowSpec::paper(),
            converged_epochs: 50,
            pretrain_epochs: 10,
            support_fraction: 1.0,
            pretraining_subjects: None,
            meta_init: MetaInit::Random,
            device: crate::learn::default_device(),
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub subject: String,
    /// Mean query accuracy over the subject's test tasks, per method in [`METHODS`] order.
    pub accuracy: [f64; M],
    pub tasks: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct Outcome {
    pub scenario: Scenario,
    pub rows: Vec<Row>,
    pub mean: [f64; M],
    pub sd: [f64; M],
}

/// The protocols of the simulated subjects' two visits: the thesis's 8 recordings on day 1 (four
/// conditions × two) and 8 on day 2 (`second-visit`: the four again).
pub const SIM_VISITS: [&str; 2] = ["four-conditions", "second-visit"];

/// The simulated corpus: a session per subject and visit, visit `d` under `protocols[d - 1]`,
/// made once in `data` and reused.
pub fn sim_corpus(
    lib: &Library,
    protocols: [&str; 2],
    subjects: &[String],
    seed: u64,
    data: &Path,
) -> Result<Vec<RecordingRef>> {
    let existing = if data.exists() { corpus::recordings(data)? } else { Vec::new() };
    for s in subjects {
        for (day, protocol) in (1..).zip(protocols) {
            if existing.iter().any(|r| &r.subject == s && r.day == day) {
                continue;
            }
            let mut opts = super::options(protocol, s, "sim", seed + day as u64, data);
            opts.day = day;
            crate::headless::run(lib, opts)?;
        }
    }
    corpus::recordings(data)
}

fn tasks(refs: &[RecordingRef], opts: &Options, keep: impl Fn(&RecordingRef) -> bool) -> Result<Vec<Task>> {
    refs.iter().filter(|r| keep(r)).map(|r| corpus::task(r.clone(), opts.spec)).collect::<Result<Vec<_>>>().map(|ts| {
        ts.into_iter()
            .map(|t| Task {
                support: t.support.head(opts.support_fraction).to(opts.device),
                query: t.query.to(opts.device),
                recording: t.recording,
            })
            .collect()
    })
}

/// Query accuracy after adapting `params` on the support set for `steps` epochs, as every
/// method adapts at test time.
fn score(params: &[tch::Tensor], t: &Task, steps: usize, opts: &Options) -> f64 {
    let fast = adapt(params, &t.support, steps, opts.maml.inner_lr, false);
    tch::no_grad(|| forward(&fast, &t.query.x).accuracy_for_logits(&t.query.y).double_value(&[]))
}

/// The three starting points of a training set: fresh weights, the pooled pretraining, and the
/// meta-trained weights.
struct Trained {
    fresh: FunctionalMlp,
    pretrained: FunctionalMlp,
    meta: FunctionalMlp,
}

impl Trained {
    /// Pretrains and meta-trains on `train`; meta-training (nearly all the time) reports to `progress`.
    fn new(train: &[Task], opts: &Options, seed: i64, progress: &Progress) -> Result<Trained> {
        let fresh = FunctionalMlp::new(opts.model, seed, opts.device);
        let mut pretrained = FunctionalMlp::new(opts.model, seed, opts.device);
        let pooled: Vec<&WindowSet> = train.iter().flat_map(|t| [&t.support, &t.query]).collect();
        pretrained.fit(&WindowSet::cat(&pooled), opts.pretrain_epochs, opts.maml.pretrain_lr, opts.maml.batch, seed)?;
        let mut meta = match opts.meta_init {
            MetaInit::Random => FunctionalMlp::new(opts.model, seed, opts.device),
            MetaInit::Pretrained => pretrained.duplicate(),
        };
        progress.report(0.0, format!("meta-training on {} recordings", train.len()));
        meta_train(&mut meta, train, &MamlConfig { seed, ..opts.maml.clone() }, progress)?;
        progress.stop_if_cancelled()?;
        Ok(Trained { fresh, pretrained, meta })
    }

    /// Mean query accuracy of each method over `test`.
    fn row(&self, subject: &str, test: &[Task], opts: &Options) -> Row {
        let (ft, conv) = (opts.maml.finetune_epochs, opts.converged_epochs);
        let mut acc = [0.0; M];
        for t in test {
            let scores = [
                score(&self.fresh.params, t, ft, opts),
                score(&self.fresh.params, t, conv, opts),
                score(&self.pretrained.params, t, ft, opts),
                score(&self.pretrained.params, t, conv, opts),
                score(&self.meta.params, t, ft, opts),
            ];
            for (a, s) in acc.iter_mut().zip(scores) {
                *a += s / test.len() as f64;
            }
        }
        Row { subject: subject.into(), accuracy: acc, tasks: test.len() }
    }
}

/// The subjects a left-out `subject` is (meta-)trained on: all the others, or the `limit` that
/// follow it in the cohort's order (wrapping), so each test subject gets different neighbours.
pub fn pretraining_subjects(refs: &[RecordingRef], subject: &str, limit: Option<usize>) -> Result<Vec<String>> {
    let mut cohort: Vec<String> = refs.iter().map(|r| r.subject.clone()).collect();
    cohort.sort();
    cohort.dedup();
    // Starting after the subject (or at the front when it has no recordings), the whole cohort
    // once round, the subject itself left out.
    let at = cohort.iter().position(|s| s == subject).unwrap_or(0);
    let others: Vec<String> =
        (1..=cohort.len()).map(|i| cohort[(at + i) % cohort.len()].clone()).filter(|s| s != subject).collect();
    match limit {
        None => Ok(others),
        Some(n) if (1..=others.len()).contains(&n) => Ok(others[..n].to_vec()),
        Some(n) => bail!("{n} pretraining subjects: {subject} has {} others in the corpus (1 to {0})", others.len()),
    }
}

/// The (meta-)training recordings for a test `subject`, and its test recordings.
fn split(refs: &[RecordingRef], subject: &str, opts: &Options) -> Result<(Vec<Task>, Vec<Task>)> {
    let (train, test) = match opts.scenario {
        Scenario::Session => (tasks(refs, opts, |r| r.day == 1)?, session_test(refs, subject, opts)?),
        Scenario::Subject => {
            let others = pretraining_subjects(refs, subject, opts.pretraining_subjects)?;
            (tasks(refs, opts, |r| others.contains(&r.subject))?, tasks(refs, opts, |r| r.subject == subject)?)
        }
    };
    check_split(subject, train.len(), test.len(), opts)?;
    Ok((train, test))
}

/// A subject's second-visit recordings: its tests in session adaptation.
fn session_test(refs: &[RecordingRef], subject: &str, opts: &Options) -> Result<Vec<Task>> {
    tasks(refs, opts, |r| r.subject == subject && r.day == 2)
}

/// Refuses a split with nothing to train or test on, saying what the scenario needs.
fn check_split(subject: &str, train: usize, test: usize, opts: &Options) -> Result<()> {
    if train == 0 || test == 0 {
        let need = match opts.scenario {
            Scenario::Session => format!("a second visit (session) of {subject} and first visits to train on"),
            Scenario::Subject => format!("recordings of {subject} and of at least one other subject"),
        };
        bail!("{subject}: {train} training and {test} test recordings: {:?} adaptation needs {need}", opts.scenario);
    }
    Ok(())
}

/// One test subject on its own: (meta-)trains for it, then scores its test recordings.
pub fn run_subject(
    refs: &[RecordingRef],
    subject: &str,
    opts: &Options,
    seed: i64,
    progress: &Progress,
) -> Result<Row> {
    let (train, test) = split(refs, subject, opts)?;
    let trained = Trained::new(&train, opts, seed, &progress.part(0.0, TRAINING_SHARE))?;
    progress.report(TRAINING_SHARE, format!("{subject}: {} test recordings, {M} methods", test.len()));
    Ok(trained.row(subject, &test, opts))
}

/// The share of a training set's time that training takes (the rest is adapting and scoring).
const TRAINING_SHARE: f64 = 0.8;

pub fn run(
    refs: &[RecordingRef],
    subjects: &[String],
    opts: &Options,
    seed: i64,
    progress: &Progress,
) -> Result<Outcome> {
    let mut rows = Vec::new();
    match opts.scenario {
        // One experiment: the same training set (every first visit) for every subject's test.
        Scenario::Session => {
            // The first visits' windows are read once, for every subject's test.
            let train = tasks(refs, opts, |r| r.day == 1)?;
            let mut trained = None;
            for (i, s) in subjects.iter().enumerate() {
                let test = session_test(refs, s, opts)?;
                check_split(s, train.len(), test.len(), opts)?;
                if trained.is_none() {
                    trained = Some(Trained::new(&train, opts, seed, &progress.part(0.0, TRAINING_SHARE))?);
                }
                let done = TRAINING_SHARE + (1.0 - TRAINING_SHARE) * i as f64 / subjects.len() as f64;
                progress.report(done, format!("{s}: {} second-visit recordings, {M} methods", test.len()));
                rows.push(trained.as_ref().expect("trained above").row(s, &test, opts));
                progress.stop_if_cancelled()?;
            }
        }
        Scenario::Subject => {
            let share = 1.0 / subjects.len().max(1) as f64;
            for (i, s) in subjects.iter().enumerate() {
                let part = progress.part(i as f64 * share, share);
                part.report(0.0, format!("{s}: subject adaptation, {M} methods"));
                rows.push(run_subject(refs, s, opts, seed, &part)?);
            }
        }
    }
    let column = |m: usize| rows.iter().map(|r| r.accuracy[m]).collect::<Vec<f64>>();
    Ok(Outcome {
        scenario: opts.scenario,
        mean: std::array::from_fn(|m| mean(&column(m))),
        sd: std::array::from_fn(|m| sd(&column(m))),
        rows,
    })
}

pub fn render(o: &Outcome) -> String {
    let mut s = String::new();
    let paper = match o.scenario {
        Scenario::Session => PAPER_SESSION,
        Scenario::Subject => PAPER_SUBJECT,
    };
    let _ = writeln!(s, "MetaEMG, {:?} adaptation — query accuracy (%)\n", o.scenario);
    let _ = write!(s, "{:<8}", "subject");
    for m in METHODS {
        let _ = write!(s, " {m:>20}");
    }
    let _ = writeln!(s);
    for r in &o.rows {
        let _ = write!(s, "{:<8}", r.subject);
        for a in r.accuracy {
            let _ = write!(s, " {:>20.1}", a * 100.0);
        }
        let _ = writeln!(s);
    }
    let _ = write!(s, "{:<8}", "mean±sd");
    for m in 0..M {
        let _ = write!(s, " {:>20}", format!("{:.1} ± {:.1}", o.mean[m] * 100.0, o.sd[m] * 100.0));
    }
    let _ = writeln!(s);
    let _ = write!(s, "{:<8}", "paper");
    for p in paper {
        let _ = write!(s, " {p:>20.1}");
    }
    let _ = writeln!(s);
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::Condition;

    fn cohort() -> Vec<RecordingRef> {
        ["S1", "S2", "S3", "S4", "S5"]
            .iter()
            .flat_map(|s| {
                [1, 2].map(|day| RecordingRef {
                    subject: (*s).into(),
                    day,
                    condition: Condition::ARM_ON_TABLE_MOTOR_OFF,
                    path: format!("{s}/{day}.csv").into(),
                })
            })
            .collect()
    }

    #[test]
    fn a_left_out_subject_trains_on_the_subjects_that_follow_it() {
        let refs = cohort();
        assert_eq!(pretraining_subjects(&refs, "S2", None).unwrap(), ["S3", "S4", "S5", "S1"]);
        assert_eq!(pretraining_subjects(&refs, "S4", Some(2)).unwrap(), ["S5", "S1"]);
        assert_eq!(pretraining_subjects(&refs, "S5", Some(1)).unwrap(), ["S1"]);
        let err = pretraining_subjects(&refs, "S1", Some(5)).unwrap_err().to_string();
        assert!(err.contains("S1 has 4 others") && err.contains("1 to 4"), "{err}");
        assert!(pretraining_subjects(&refs, "S1", Some(0)).is_err());
    }
}
