//! ChatEMG's comparison (METHODS.md) on the simulated cohort: for LDA, a random forest and the
//! transformer classifier on 256 × 8 windows, three ways to train for a new recording:
//! *Self* (its support set, the first round, only), *Fine-tune* (pretrained on the offline corpus,
//! then the support set) and *ChatEMG* (the support set plus synthetic windows that ChatEMG models,
//! trained on the corpus, continue from the support set's own stretches). Each test recording is
//! scored on its query set (the rest).
//!
//! Scenarios as the thesis splits them ([`split`]): *condition* (corpus: every subject's arm on
//! table, motor off; test: arm off table, motor off), *session* (corpus: every subject's first
//! visit; test: the second) and *subject* (corpus: the other subjects, both visits; test: all of
//! the subject's recordings).

use crate::intent::forest::Forest;
use crate::intent::model::{IntentModel, LdaModel};
use crate::intent::transformer::TransformerClassifier;
use crate::jobs::Progress;
use crate::learn::chatemg::{ChatEmg, ChatEmgConfig, TrainConfig, load_model};
use crate::learn::corpus::{self, Preprocess, RecordingRef, WindowSet, WindowSpec, first_round_end};
use crate::learn::onboard;
use crate::learn::tokens::{self, Frame};
use crate::model_spec::{InputSpec, Shrinkage};
use crate::protocol::Condition;
use crate::session::Recording;
use crate::signal::clip_scale;
use crate::stats::{mean, rank_sum_greater, sd};
use crate::vocab::Intent;
use anyhow::{Result, bail};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use tch::{Device, Kind, Tensor};

pub const CLASSIFIERS: [&str; 3] = ["LDA", "RF", "transformer"];
pub const METHODS: [&str; 3] = ["Self", "Fine-tune", "ChatEMG"];

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Scenario {
    Condition,
    Session,
    Subject,
}

/// The thesis's mean accuracies, classifier × method.
pub fn paper(scenario: Scenario) -> [[f64; 3]; 3] {
    match scenario {
        Scenario::Condition => [[0.48, 0.54, 0.68], [0.71, 0.67, 0.73], [0.67, 0.69, 0.72]],
        Scenario::Session => [[0.54, 0.61, 0.67], [0.69, 0.69, 0.71], [0.67, 0.73, 0.73]],
        Scenario::Subject => [[0.51, 0.56, 0.58], [0.66, 0.65, 0.67], [0.64, 0.64, 0.68]],
    }
}

#[derive(Debug, Clone)]
pub struct Options {
    pub scenario: Scenario,
    pub generator: ChatEmgConfig,
    pub training: TrainConfig,
    /// Windows of the support and query sets.
    pub spec: WindowSpec,
    /// Window stride in the pretraining corpus.
    pub corpus_stride: usize,
    /// The transformer's input: windows averaged over this many samples in time (1 = the paper's).
    pub pool: i64,
    /// LDA's and the forest's input, likewise (1, the paper's full windows, in every configuration:
    /// they are cheap enough).
    pub classifier_pool: i64,
    /// Synthetic windows per intent added to the support set (the paper: 1000).
    pub synthetic: usize,
    /// Prompt frames (the paper: 150 of 256).
    pub prompt: usize,
    pub trees: u16,
    pub transformer_width: i64,
    /// Epochs of the transformer trained from scratch (Self, ChatEMG).
    pub epochs: usize,
    pub pretrain_epochs: usize,
    pub finetune_epochs: usize,
    pub device: Device,
}

impl Options {
    /// The CPU configuration: the small ChatEMG, 32 synthetic windows per intent, windows pooled
    /// by 8 in time for the transformer (LDA and the forest read them whole).
    pub fn small(scenario: Scenario) -> Self {
        Options {
            scenario,
            generator: ChatEmgConfig::small(),
            training: TrainConfig {
                iterations: 400,
                batch: 16,
                warmup: 40,
                eval_every: 50,
                patience: 4,
                seed: 1,
                ..TrainConfig::paper()
            },
            spec: WindowSpec { window: tokens::SEQUENCE, stride: 16 },
            corpus_stride: 32,
            pool: 8,
            classifier_pool: 1,
            synthetic: 32,
            prompt: 150,
            trees: 50,
            transformer_width: 32,
            epochs: 30,
            pretrain_epochs: 5,
            finetune_epochs: 10,
            device: Device::Cpu,
        }
    }

    pub fn paper(scenario: Scenario) -> Self {
        Options {
            generator: ChatEmgConfig::paper(),
            training: TrainConfig { seed: 1, ..TrainConfig::paper() },
            spec: WindowSpec { window: tokens::SEQUENCE, stride: 1 },
            corpus_stride: 8,
            pool: 1,
            synthetic: 1000,
            trees: 100,
            transformer_width: 64,
            device: crate::learn::default_device(),
            ..Options::small(scenario)
        }
    }
}

/// The *condition* scenario's corpus: the arm supported (on the table, or the lab's `resting`),
/// motor off.
pub fn corpus_condition(c: Condition) -> bool {
    !c.is_task() && !c.arm_raised() && !c.motor_on()
}

/// The *condition* scenario's test: the arm held up (off the table, the lab's `unsupported`),
/// motor off.
pub fn test_condition(c: Condition) -> bool {
    !c.is_task() && c.arm_raised() && !c.motor_on()
}

/// A subject's offline corpus and test recordings under `scenario`, as the thesis splits them:
/// - *condition*: the corpus is every subject's {arm on table, motor off}, both visits; the test
///   recordings are the subject's {arm off table, motor off};
/// - *session*: the corpus is every subject's first visit; the test is the subject's second;
/// - *subject*: the corpus is every recording of the other subjects; the test is all of the
///   subject's recordings.
///
/// The first two corpora are the same for every subject, so their ChatEMG models are trained once
/// ([`models_dir`]).
pub fn split(
    refs: &[RecordingRef],
    subject: &str,
    scenario: Scenario,
) -> Result<(Vec<RecordingRef>, Vec<RecordingRef>)> {
    let pick = |keep: &dyn Fn(&RecordingRef) -> bool| refs.iter().filter(|r| keep(r)).cloned().collect::<Vec<_>>();
    let (corpus, test) = match scenario {
        Scenario::Condition => {
            (pick(&|r| corpus_condition(r.condition)), pick(&|r| r.subject == subject && test_condition(r.condition)))
        }
        Scenario::Session => (pick(&|r| r.day == 1), pick(&|r| r.subject == subject && r.day == 2)),
        Scenario::Subject => (pick(&|r| r.subject != subject), pick(&|r| r.subject == subject)),
    };
    if corpus.is_empty() || test.is_empty() {
        let need = match scenario {
            Scenario::Condition => format!(
                "recordings with the arm on the table and the motor off (any subject) to train on, and with \
                 {subject}'s arm off the table and the motor off to test on"
            ),
            Scenario::Session => format!("a second visit (session) of {subject} and first visits to train on"),
            Scenario::Subject => format!("recordings of {subject} and of at least one other subject"),
        };
        bail!(
            "{subject}: {} corpus and {} test recordings: {:?} adaptation needs {need}",
            corpus.len(),
            test.len(),
            scenario
        );
    }
    Ok((corpus, test))
}

/// The three ChatEMG models of a corpus, trained once and kept in `dir` (retrained when the
/// configuration, training or corpus differ from what is there).
pub fn generators(corpus: &[RecordingRef], opts: &Options, dir: &Path, progress: &Progress) -> Result<Vec<ChatEmg>> {
    let recordings: Vec<String> = corpus.iter().map(|r| r.path.display().to_string()).collect();
    let mut out = Vec::new();
    for (i, intent) in Intent::ALL.into_iter().enumerate() {
        let json = dir.join(format!("{}.json", intent.name()));
        let kept = json.exists().then(|| load_model(&json, opts.device)).transpose().ok().flatten().filter(|(_, f)| {
            f.config == opts.generator && f.training == opts.training && f.provenance.recordings == recordings
        });
        let model = match kept {
            Some((m, _)) => m,
            None => {
                let (path, report) = onboard::train(
                    corpus,
                    intent,
                    opts.generator,
                    &opts.training,
                    dir,
                    opts.device,
                    &progress.part(i as f64 / 3.0, 1.0 / 3.0),
                )?;
                progress.stop_if_cancelled()?;
                progress.note(format!(
                    "  ChatEMG `{intent}`: {} iterations, loss {:.2} → {:.2}{}",
                    report.losses.len(),
                    report.losses.first().copied().unwrap_or(f64::NAN),
                    report.losses.last().copied().unwrap_or(f64::NAN),
                    if report.stopped_early { " (stopped early)" } else { "" }
                ));
                load_model(&path, opts.device)?.0
            }
        };
        out.push(model);
    }
    Ok(out)
}

/// Synthetic windows of every intent continuing the support set's (first round's) stretches.
fn synthetic_windows(generators: &[ChatEmg], recording: &RecordingRef, opts: &Options, seed: i64) -> Result<WindowSet> {
    // Prompts are envelope levels, as the generators' tokens: a raw recording as the driver's envelope.
    let rec = Recording::read(&recording.path)?.envelope();
    let labels: Vec<u8> = rec.samples.iter().map(|s| s.gt).collect();
    let support = first_round_end(&labels);
    let emg: Vec<_> = rec.samples[..support].iter().map(|s| s.emg).collect();
    synthetic_from(generators, &emg, &labels[..support], opts, seed)
        .map_err(|e| anyhow::anyhow!("{}: {e:#} in the first round", recording.path.display()))
}

/// Synthetic windows of every intent, `opts.synthetic` each, continuing random `opts.prompt`-frame
/// stretches of that intent in `emg` (envelope rows, labelled `labels`); clip-scaled as the
/// classifiers read windows.
pub fn synthetic_from(
    generators: &[ChatEmg],
    emg: &[[f32; crate::vocab::CHANNELS]],
    labels: &[u8],
    opts: &Options,
    seed: i64,
) -> Result<WindowSet> {
    let (mut flat, mut y) = (Vec::new(), Vec::new());
    for (intent, model) in Intent::ALL.into_iter().zip(generators) {
        let prompts: Vec<Vec<Frame>> = tokens::random_prompts(
            emg,
            labels,
            intent.label(),
            opts.prompt,
            opts.synthetic,
            (seed + intent.label() as i64) as u64,
        );
        if prompts.is_empty() {
            bail!("no `{intent}` stretch of {} frames", opts.prompt);
        }
        let seqs = onboard::synthesize(model, &prompts, opts.synthetic, seed + intent.label() as i64, |_| true)?;
        for s in &seqs {
            flat.extend(tokens::detokenize(s).iter().flat_map(|f| f.map(clip_scale)));
            y.push(intent.label() as i64);
        }
    }
    let n = y.len() as i64;
    let window = onboard::sequence_len(&generators[0].config) as i64;
    Ok(WindowSet {
        x: Tensor::from_slice(&flat).view([n, window, crate::vocab::CHANNELS as i64]),
        y: Tensor::from_slice(&y).to_kind(Kind::Int64),
    }
    .to(opts.device))
}

/// Accuracy per classifier × method on one test recording.
pub type Scores = [[f64; 3]; 3];

#[derive(Debug, Clone, Serialize)]
pub struct TaskScores {
    pub recording: String,
    pub accuracy: Scores,
}

#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub subject: String,
    pub tasks: Vec<TaskScores>,
    /// Mean over the tasks.
    pub accuracy: Scores,
}

/// One subject: the generators on its corpus, then every test recording.
pub fn run_subject(
    refs: &[RecordingRef],
    subject: &str,
    opts: &Options,
    seed: i64,
    models: &Path,
    progress: &Progress,
) -> Result<Row> {
    let generated = onboard::sequence_len(&opts.generator);
    if generated != opts.spec.window {
        bail!("ChatEMG generates {generated}-frame windows but the classifiers read {}", opts.spec.window);
    }
    let (corpus_refs, test) = split(refs, subject, opts.scenario)?;
    // Training the generators (when they are not kept) takes most of a subject's time.
    const GENERATORS: f64 = 0.6;
    let generators = generators(&corpus_refs, opts, models, &progress.part(0.0, GENERATORS))?;
    let corpus_spec = WindowSpec { stride: opts.corpus_stride, ..opts.spec };
    let parts = corpus_refs
        .iter()
        .map(|r| corpus::all_windows(r, corpus_spec, Preprocess::Tokens))
        .collect::<Result<Vec<_>>>()?;
    // The transformer's windows (pooled by `pool`) and the classifiers' (by `classifier_pool`).
    let pooled = |sets: &[&WindowSet], pool: i64| {
        let pooled: Vec<WindowSet> = sets.iter().map(|w| w.pooled(pool).to(opts.device)).collect();
        WindowSet::cat(&pooled.iter().collect::<Vec<_>>())
    };
    let parts: Vec<&WindowSet> = parts.iter().collect();
    let pooled_corpus = pooled(&parts, opts.pool);
    let classifier_corpus = pooled(&parts, opts.classifier_pool);
    let window = (opts.spec.window as i64) / opts.pool;
    let transformer = |seed: i64, epochs: usize| {
        let mut t = TransformerClassifier::new(window, 8, opts.transformer_width, seed, opts.device);
        t.epochs = epochs;
        t
    };
    let mut pretrained = transformer(seed, opts.pretrain_epochs);
    pretrained.fit_windows(&pooled_corpus.x, &pooled_corpus.y)?;
    // LDA and the forest read the same windows as rows.
    let input = InputSpec::Window { samples: opts.spec.window as u16, pool: opts.classifier_pool as u16 };
    let mut tasks = Vec::new();
    for (i, r) in test.iter().enumerate() {
        let name = r.path.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
        progress.stop_if_cancelled()?;
        let done = GENERATORS + (1.0 - GENERATORS) * i as f64 / test.len() as f64;
        progress.report(done, format!("{subject}: test recording {}/{} ({name})", i + 1, test.len()));
        // A recording too short to be a task (a one-round file, say) is left out, said: the
        // others are still scored.
        let prepared = corpus::task_with(r.clone(), opts.spec, Preprocess::Tokens)
            .and_then(|t| Ok((t, synthetic_windows(&generators, r, opts, seed + 1000 * i as i64)?)));
        let (t, synthetic) = match prepared {
            Ok(p) => p,
            Err(e) => {
                progress.note(format!("  {subject} {name}: left out: {e:#}"));
                continue;
            }
        };
        let (full_support, full_query) =
            (pooled(&[&t.support], opts.classifier_pool), pooled(&[&t.query], opts.classifier_pool));
        let full_with_corpus = WindowSet::cat(&[&classifier_corpus, &full_support]);
        let full_with_synthetic = WindowSet::cat(&[&full_support, &pooled(&[&synthetic], opts.classifier_pool)]);
        let sets = [&full_support, &full_with_corpus, &full_with_synthetic];
        let mut accuracy = [[0.0; 3]; 3];
        let query_rows = full_query.rows()?;
        for (m, set) in sets.iter().enumerate() {
            let rows = set.rows()?;
            let mut lda = LdaModel::new(Shrinkage::Auto, input);
            lda.fit(&rows)?;
            accuracy[0][m] = lda.accuracy(&query_rows)?;
            let mut forest = Forest::for_input(opts.trees, seed as u64, input);
            forest.fit(&rows)?;
            accuracy[1][m] = forest.accuracy(&query_rows)?;
        }
        let (support, query) = (pooled(&[&t.support], opts.pool), pooled(&[&t.query], opts.pool));
        let with_synthetic = WindowSet::cat(&[&support, &pooled(&[&synthetic], opts.pool)]);
        // The transformer's Fine-tune is a true fine-tune: the pretrained copy, trained on the
        // support set only.
        let mut own = transformer(seed, opts.epochs);
        own.fit_windows(&support.x, &support.y)?;
        let mut tuned = pretrained.duplicate()?;
        tuned.epochs = opts.finetune_epochs;
        tuned.fit_windows(&support.x, &support.y)?;
        let mut augmented = transformer(seed, opts.epochs);
        augmented.fit_windows(&with_synthetic.x, &with_synthetic.y)?;
        accuracy[2] = [
            own.accuracy_windows(&query.x, &query.y)?,
            tuned.accuracy_windows(&query.x, &query.y)?,
            augmented.accuracy_windows(&query.x, &query.y)?,
        ];
        progress.note(format!(
            "  {subject} {name}: LDA {:.2}/{:.2}/{:.2}  RF {:.2}/{:.2}/{:.2}  transformer {:.2}/{:.2}/{:.2}",
            accuracy[0][0],
            accuracy[0][1],
            accuracy[0][2],
            accuracy[1][0],
            accuracy[1][1],
            accuracy[1][2],
            accuracy[2][0],
            accuracy[2][1],
            accuracy[2][2]
        ));
        tasks.push(TaskScores { recording: name, accuracy });
    }
    if tasks.is_empty() {
        bail!("{subject}: none of the {} test recording(s) could be scored (each is said above)", test.len());
    }
    let accuracy = std::array::from_fn(|c| std::array::from_fn(|m| mean(&column(&tasks, c, m))));
    Ok(Row { subject: subject.into(), tasks, accuracy })
}

fn column(tasks: &[TaskScores], classifier: usize, method: usize) -> Vec<f64> {
    tasks.iter().map(|t| t.accuracy[classifier][method]).collect()
}

#[derive(Debug, Clone, Serialize)]
pub struct Outcome {
    pub scenario: Scenario,
    pub rows: Vec<Row>,
    /// Mean and sd over subjects, classifier × method.
    pub mean: Scores,
    pub sd: Scores,
    /// One-sided Wilcoxon rank-sum over the test recordings, per classifier: ChatEMG above Self,
    /// and ChatEMG above Fine-tune.
    pub p_over_self: [Option<f64>; 3],
    pub p_over_finetune: [Option<f64>; 3],
}

/// Where a scenario keeps its ChatEMG models: one set for the cohort where the corpus is the
/// same for every subject (condition, session), one per left-out subject otherwise.
pub fn models_dir(root: &Path, scenario: Scenario, subject: &str) -> PathBuf {
    match scenario {
        Scenario::Condition => root.join("condition").join("cohort"),
        Scenario::Session => root.join("session").join("cohort"),
        Scenario::Subject => root.join("subject").join(subject),
    }
}

pub fn run(
    refs: &[RecordingRef],
    subjects: &[String],
    opts: &Options,
    seed: i64,
    models: &Path,
    progress: &Progress,
) -> Result<Outcome> {
    let mut rows = Vec::new();
    let share = 1.0 / subjects.len().max(1) as f64;
    for (i, s) in subjects.iter().enumerate() {
        let part = progress.part(i as f64 * share, share);
        part.report(0.0, format!("{s}: {:?} adaptation", opts.scenario));
        rows.push(run_subject(refs, s, opts, seed, &models_dir(models, opts.scenario, s), &part)?);
    }
    let per_subject = |c: usize, m: usize| rows.iter().map(|r| r.accuracy[c][m]).collect::<Vec<f64>>();
    let tasks: Vec<TaskScores> = rows.iter().flat_map(|r| r.tasks.clone()).collect();
    let p = |other: usize| {
        std::array::from_fn(|c| rank_sum_greater(&column(&tasks, c, 2), &column(&tasks, c, other)).map(|r| r.p))
    };
    Ok(Outcome {
        scenario: opts.scenario,
        mean: std::array::from_fn(|c| std::array::from_fn(|m| mean(&per_subject(c, m)))),
        sd: std::array::from_fn(|c| std::array::from_fn(|m| sd(&per_subject(c, m)))),
        p_over_self: p(0),
        p_over_finetune: p(1),
        rows,
    })
}

pub fn render(o: &Outcome) -> String {
    let mut s = String::new();
    let paper = paper(o.scenario);
    let _ = writeln!(s, "ChatEMG, {:?} adaptation — query accuracy\n", o.scenario);
    let _ = write!(s, "{:<8}", "subject");
    for c in CLASSIFIERS {
        let _ = write!(s, " {:>26}", format!("{c} Self/Fine-tune/ChatEMG"));
    }
    let _ = writeln!(s);
    let triple = |v: [f64; 3]| format!("{:.2} / {:.2} / {:.2}", v[0], v[1], v[2]);
    for r in &o.rows {
        let _ = write!(s, "{:<8}", r.subject);
        for v in r.accuracy {
            let _ = write!(s, " {:>26}", triple(v));
        }
        let _ = writeln!(s);
    }
    let _ = write!(s, "{:<8}", "mean");
    for v in o.mean {
        let _ = write!(s, " {:>26}", triple(v));
    }
    let _ = writeln!(s);
    let _ = write!(s, "{:<8}", "sd");
    for v in o.sd {
        let _ = write!(s, " {:>26}", triple(v));
    }
    let _ = writeln!(s);
    let _ = write!(s, "{:<8}", "paper");
    for v in paper {
        let _ = write!(s, " {:>26}", triple(v));
    }
    let _ = writeln!(s, "\n");
    let tasks = o.rows.iter().map(|r| r.tasks.len()).sum::<usize>();
    let fmt = |p: Option<f64>| p.map(|p| format!("p = {p:.3}")).unwrap_or_else(|| "p = —".into());
    for (c, name) in CLASSIFIERS.iter().enumerate() {
        let _ = writeln!(
            s,
            "{name:<12} ChatEMG > Self: {}   ChatEMG > Fine-tune: {}   (one-sided Wilcoxon rank-sum, {tasks} recordings)",
            fmt(o.p_over_self[c]),
            fmt(o.p_over_finetune[c])
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn r(subject: &str, day: u32, condition: Condition, n: usize) -> RecordingRef {
        RecordingRef { subject: subject.into(), day, condition, path: format!("{subject}/{day}/{n}.csv").into() }
    }

    fn cohort() -> Vec<RecordingRef> {
        let mut refs = Vec::new();
        for s in ["S1", "S2"] {
            for day in [1, 2] {
                for (n, c) in Condition::THESIS.into_iter().enumerate() {
                    refs.push(r(s, day, c, n));
                }
            }
        }
        refs
    }

    #[test]
    fn each_scenario_splits_as_the_thesis_does() {
        let refs = cohort();
        let (corpus, test) = split(&refs, "S1", Scenario::Condition).unwrap();
        assert_eq!((corpus.len(), test.len()), (4, 2), "both subjects' both visits train; S1's two visits test");
        assert!(corpus.iter().all(|r| r.condition == Condition::ARM_ON_TABLE_MOTOR_OFF));
        assert!(test.iter().all(|t| t.condition == Condition::ARM_OFF_TABLE_MOTOR_OFF && t.subject == "S1"));
        let (corpus, test) = split(&refs, "S1", Scenario::Session).unwrap();
        assert!(corpus.iter().all(|r| r.day == 1) && test.iter().all(|r| r.day == 2 && r.subject == "S1"));
        assert_eq!((corpus.len(), test.len()), (8, 4), "every subject's first visit trains");
        let (corpus, test) = split(&refs, "S2", Scenario::Subject).unwrap();
        assert!(corpus.iter().all(|r| r.subject == "S1"));
        assert_eq!((corpus.len(), test.len()), (8, 8), "both visits on each side");
        for scenario in [Scenario::Session, Scenario::Subject] {
            let (corpus, test) = split(&refs, "S1", scenario).unwrap();
            assert!(corpus.iter().all(|c| !test.contains(c)), "{scenario:?}");
        }
        assert_eq!(
            models_dir(Path::new("m"), Scenario::Session, "S1"),
            models_dir(Path::new("m"), Scenario::Session, "S2")
        );
        assert_ne!(
            models_dir(Path::new("m"), Scenario::Subject, "S1"),
            models_dir(Path::new("m"), Scenario::Subject, "S2")
        );
    }

    #[test]
    fn a_scenario_without_its_recordings_says_what_is_missing() {
        let refs: Vec<_> = cohort().into_iter().filter(|r| r.day == 1).collect();
        let err = split(&refs, "S1", Scenario::Session).unwrap_err().to_string();
        assert!(err.contains("0 test recordings") && err.contains("second visit"), "{err}");
        let one = vec![r("S1", 1, Condition::ARM_ON_TABLE_MOTOR_OFF, 0)];
        let err = split(&one, "S1", Scenario::Condition).unwrap_err().to_string();
        assert!(err.contains("1 corpus and 0 test") && err.contains("S1's arm off the table"), "{err}");
        // The lab's posture names count as theirs.
        let lab = vec![
            r("p1", 1, Condition::new("resting/motor-off").unwrap(), 0),
            r("p1", 1, Condition::new("unsupported/motor-off").unwrap(), 1),
            r("p1", 1, Condition::new("unsupported/motor-on").unwrap(), 2),
        ];
        let (corpus, test) = split(&lab, "p1", Scenario::Condition).unwrap();
        assert_eq!((corpus[0].path.clone(), test.len()), (lab[0].path.clone(), 1));
        let err = split(&one, "S1", Scenario::Subject).unwrap_err().to_string();
        assert!(err.contains("other subject"), "{err}");
    }
}
