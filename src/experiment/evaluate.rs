//! `orthotact evaluate`: train a classifier on some stored recordings and test it on others, by
//! the recordings' own labels (`gt`), never by a protocol's cue timing.
//!
//! Recordings are selected from the store by subject, session, day, condition, name and round
//! ([`Selector`]); the thesis's scenarios are presets that cut the selection into folds
//! ([`Scenario`]). Each fold is scored twice: per window (every row the model sees, as offline
//! papers score) and as the live pipeline runs (median filter, decisions at 5 Hz). Raw recordings
//! are turned into the envelope the live driver's `scaled-100hz` mode makes, so a model trained
//! here meets the input it would meet live.

use crate::intent::input::Rows;
use crate::intent::live::filtered_predictions;
use crate::intent::metrics::{Confusion, DECISION_HZ, decision_samples};
use crate::intent::model::{CLASSES, IntentModel};
use crate::model_spec::ModelConfig;
use crate::protocol::Condition;
use crate::session::Recording;
use crate::session::catalogue::Stored;
use crate::session::conditions::wildcard;
use crate::signal::SignalKind;
use anyhow::{Context, Result, bail};
use serde::Serialize;
use std::collections::BTreeMap;

/// Which rows of a recording a fold uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Part {
    #[default]
    All,
    /// The first relax → open → relax → close round.
    FirstRound,
    /// Everything after it.
    Rest,
}

impl Part {
    fn name(self) -> &'static str {
        match self {
            Part::All => "all",
            Part::FirstRound => "first round",
            Part::Rest => "after the first round",
        }
    }
}

/// A selection of stored recordings: `subject=p4,condition=resting/motor-off,round=first`.
/// Keys: `subject`, `session` (id or its date part), `day`, `condition`, `recording` (a pattern
/// on the name, `*` and `?`), `round` (`all`, `first`, `rest`). Every key given must match.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Selector {
    pub subject: Option<String>,
    pub session: Option<String>,
    pub day: Option<u32>,
    pub condition: Option<Condition>,
    pub recording: Option<String>,
    pub round: Part,
}

impl std::str::FromStr for Selector {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let mut sel = Selector::default();
        for pair in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (k, v) = pair.split_once('=').ok_or_else(|| format!("`{pair}`: write key=value"))?;
            let v = v.trim();
            match k.trim() {
                "subject" => sel.subject = Some(v.to_owned()),
                "session" => sel.session = Some(v.to_owned()),
                "day" => sel.day = Some(v.parse().map_err(|_| format!("day `{v}`: a number"))?),
                "condition" => sel.condition = Some(Condition::new(v)?),
                "recording" => sel.recording = Some(v.to_owned()),
                "round" => {
                    sel.round = match v {
                        "all" => Part::All,
                        "first" => Part::FirstRound,
                        "rest" => Part::Rest,
                        _ => return Err(format!("round `{v}`: all, first or rest")),
                    }
                }
                other => {
                    let keys = ["subject", "session", "day", "condition", "recording", "round"];
                    let hint = crate::text::closest(other, keys).map(|k| format!(" (did you mean `{k}`?)"));
                    return Err(format!("unknown key `{other}`{}", hint.unwrap_or_default()));
                }
            }
        }
        Ok(sel)
    }
}

impl Selector {
    pub fn matches(&self, r: &Stored) -> bool {
        let session_ok = self.session.as_ref().is_none_or(|s| {
            r.session == *s
                || r.session.split_once('/').is_some_and(|(_, date)| date == s || date.starts_with(s.as_str()))
        });
        self.subject.as_ref().is_none_or(|s| r.subject == *s)
            && session_ok
            && self.day.is_none_or(|d| r.day == d)
            && self.condition.is_none_or(|c| r.condition == c)
            && self.recording.as_ref().is_none_or(|p| wildcard(p, &r.name()) || wildcard(p, &r.file))
    }

    pub fn select(&self, cat: &[Stored]) -> Vec<(usize, Part)> {
        (0..cat.len()).filter(|&i| self.matches(&cat[i])).map(|i| (i, self.round)).collect()
    }
}

/// The thesis's evaluation scenarios.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Scenario {
    /// Per recording: the first relax–open–relax–close round trains, the rest of it tests.
    #[value(name = "self")]
    #[serde(rename = "self")]
    Within,
    /// Per subject and condition: that condition's recordings train, the other conditions test.
    Condition,
    /// Per subject: the first session (day 1) trains, the next one (day 2) tests.
    Session,
    /// Leave one subject out: every other subject trains, that subject tests.
    Subject,
}

impl Scenario {
    pub fn name(self) -> &'static str {
        match self {
            Scenario::Within => "self",
            Scenario::Condition => "condition",
            Scenario::Session => "session",
            Scenario::Subject => "subject",
        }
    }
}

/// One train/test split.
#[derive(Debug, Clone, PartialEq)]
pub struct Fold {
    pub name: String,
    pub train: Vec<(usize, Part)>,
    pub test: Vec<(usize, Part)>,
}

/// The folds of a scenario over the recordings `within` selects.
pub fn scenario_folds(cat: &[Stored], within: &Selector, scenario: Scenario) -> Result<Vec<Fold>> {
    let chosen: Vec<usize> = within.select(cat).into_iter().map(|(i, _)| i).collect();
    if chosen.is_empty() {
        bail!("no stored recording matches the selection{}", describe_store(cat));
    }
    let mut subjects: Vec<&str> = chosen.iter().map(|&i| cat[i].subject.as_str()).collect();
    subjects.dedup();
    let of = |s: &str| chosen.iter().copied().filter(|&i| cat[i].subject == s).collect::<Vec<_>>();
    let mut folds = Vec::new();
    match scenario {
        Scenario::Within => {
            for &i in &chosen {
                folds.push(Fold {
                    name: cat[i].name(),
                    train: vec![(i, Part::FirstRound)],
                    test: vec![(i, Part::Rest)],
                });
            }
        }
        Scenario::Condition => {
            for s in &subjects {
                let mine = of(s);
                let mut conditions: Vec<Condition> = mine.iter().map(|&i| cat[i].condition).collect();
                conditions.sort();
                conditions.dedup();
                if conditions.len() < 2 {
                    bail!(
                        "the condition scenario needs two conditions of {s}; their recordings are all `{}` \
                         (import with --condition or a condition map to tell them apart)",
                        conditions[0]
                    );
                }
                for c in conditions {
                    let (train, test): (Vec<usize>, Vec<usize>) = mine.iter().partition(|&&i| cat[i].condition == c);
                    folds.push(Fold {
                        name: format!("{s}: {c} → the others"),
                        train: train.into_iter().map(|i| (i, Part::All)).collect(),
                        test: test.into_iter().map(|i| (i, Part::All)).collect(),
                    });
                }
            }
        }
        Scenario::Session => {
            for s in &subjects {
                let mine = of(s);
                let mut sessions: Vec<&str> = mine.iter().map(|&i| cat[i].session.as_str()).collect();
                sessions.dedup();
                if sessions.len() < 2 {
                    bail!("the session scenario needs two sessions of {s}; it has one ({})", sessions[0]);
                }
                let pick = |sess: &str| -> Vec<(usize, Part)> {
                    mine.iter().copied().filter(|&i| cat[i].session == sess).map(|i| (i, Part::All)).collect()
                };
                folds.push(Fold {
                    name: format!("{s}: {} → {}", sessions[0], sessions[1]),
                    train: pick(sessions[0]),
                    test: pick(sessions[1]),
                });
            }
        }
        Scenario::Subject => {
            if subjects.len() < 2 {
                bail!("leave-one-subject-out needs two subjects; the selection holds only {}", subjects[0]);
            }
            for s in &subjects {
                let (test, train): (Vec<usize>, Vec<usize>) = chosen.iter().partition(|&&i| cat[i].subject == *s);
                folds.push(Fold {
                    name: format!("{s} left out"),
                    train: train.into_iter().map(|i| (i, Part::All)).collect(),
                    test: test.into_iter().map(|i| (i, Part::All)).collect(),
                });
            }
        }
    }
    Ok(folds)
}

/// A fold from explicit selections.
pub fn custom_fold(cat: &[Stored], train: &Selector, test: &Selector) -> Result<Fold> {
    let (tr, te) = (train.select(cat), test.select(cat));
    if tr.is_empty() {
        bail!("--train matches no stored recording{}", describe_store(cat));
    }
    if te.is_empty() {
        bail!("--test matches no stored recording{}", describe_store(cat));
    }
    // The same rows on both sides would score the training data.
    for (i, p) in &tr {
        if te.iter().any(|(j, q)| i == j && (p == q || *p == Part::All || *q == Part::All)) {
            bail!("{} is in both --train and --test: choose round=first and round=rest to split it", cat[*i].name());
        }
    }
    Ok(Fold { name: "custom".into(), train: tr, test: te })
}

fn describe_store(cat: &[Stored]) -> String {
    if cat.is_empty() {
        return " (the store holds no completed recording: `orthotact import` brings a lab's files in)".into();
    }
    let mut subjects: Vec<&str> = cat.iter().map(|r| r.subject.as_str()).collect();
    subjects.sort();
    subjects.dedup();
    format!(" (the store's subjects: {})", subjects.join(", "))
}

/// Accuracy, per-class accuracy and confusion of one set of predictions.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Scores {
    pub samples: usize,
    pub accuracy: f64,
    pub per_class: Vec<Option<f64>>,
    pub confusion: Confusion,
}

impl Scores {
    fn new(pred: &[u8], truth: &[u8]) -> Scores {
        // The intents, or every class the data holds.
        let classes = pred.iter().chain(truth).map(|l| *l as usize + 1).max().unwrap_or(0).max(CLASSES);
        let confusion = Confusion::new(pred, truth, classes);
        Scores {
            samples: pred.len(),
            accuracy: confusion.accuracy(),
            per_class: confusion.per_class_accuracy(),
            confusion,
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct FoldResult {
    pub name: String,
    pub train: Vec<String>,
    pub test: Vec<String>,
    pub train_rows: usize,
    /// Every test row, scored as an offline paper would.
    pub window: Scores,
    /// The live pipeline: median filter, a decision at 5 Hz.
    pub live: Scores,
}

#[derive(Debug, Clone, Serialize)]
pub struct Evaluation {
    pub scenario: String,
    /// The model's configuration (a `ModelConfig`, or MetaEMG's settings), as JSON.
    pub model: serde_json::Value,
    /// The name of each label, in order (relax, open, close unless the data set names its own).
    pub classes: Vec<String>,
    pub folds: Vec<FoldResult>,
    /// Means over folds.
    pub window_accuracy: f64,
    pub live_accuracy: f64,
    /// Every fold's predictions together.
    pub window: Scores,
    pub live: Scores,
    /// Test parts a method could not score, and why (MetaEMG needs a round to adapt on).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub skipped: Vec<String>,
}

/// A recording's rows for a model, read once and shared by the folds.
pub(crate) struct Cache<'a> {
    cat: &'a [Stored],
    recordings: BTreeMap<usize, Recording>,
    /// Raw recordings stay raw for window-feature inputs (their features rectify); every
    /// other input sees them as the driver's envelope.
    keep_raw: bool,
}

impl Cache<'_> {
    pub(crate) fn part(&mut self, i: usize, part: Part) -> Result<Recording> {
        if !self.recordings.contains_key(&i) {
            let r = &self.cat[i];
            let mut rec = Recording::read(&r.path)?;
            // Raw when the entry says so (the session's armband mode) or the values do.
            if r.signal == SignalKind::Raw {
                rec.signal = SignalKind::Raw;
            }
            let rec = if rec.signal == SignalKind::Raw && !self.keep_raw { rec.envelope() } else { rec };
            self.recordings.insert(i, rec);
        }
        let rec = &self.recordings[&i];
        let labels: Vec<u8> = rec.samples.iter().map(|s| s.gt).collect();
        let end = crate::learn::corpus::first_round_end(&labels);
        let range = match part {
            Part::All => 0..labels.len(),
            Part::FirstRound => 0..end,
            Part::Rest => end..labels.len(),
        };
        if range.is_empty() {
            bail!(
                "{} has no rows {}: it holds fewer than one relax–open–relax–close round",
                self.cat[i].name(),
                part.name()
            );
        }
        Ok(rec.with_samples(rec.samples[range].to_vec()))
    }
}

mod meta;

/// MetaEMG in the folds (`--model metaemg`): see the `meta` module.
pub fn evaluate_metaemg(
    cat: &[Stored],
    scenario: &str,
    folds: &[Fold],
    opts: &crate::experiment::metaemg::Options,
    seed: i64,
    progress: &mut dyn FnMut(usize, usize, &str),
) -> Result<Evaluation> {
    let model = serde_json::json!({
        "kind": "metaemg", "window": opts.spec.window, "stride": opts.spec.stride, "hidden": opts.model.hidden,
        "meta_epochs": opts.maml.epochs, "adaptation_steps": opts.maml.finetune_epochs, "seed": seed,
    });
    run_folds(cat, scenario, folds, model, false, progress, |cache, fold| {
        meta::score_fold(cache, cat, fold, opts, seed)
    })
}

/// (predicted, truth) labels, row by row.
type Predictions = (Vec<u8>, Vec<u8>);

/// One fold's predictions: every scored row (window), the live pipeline's decisions (live), and
/// how many rows trained.
#[derive(Default)]
pub(crate) struct FoldScores {
    pub train_rows: usize,
    /// Test parts left unscored, and why.
    pub skipped: Vec<String>,
    /// Every scored row.
    pub window: Predictions,
    /// Each 5 Hz decision.
    pub live: Predictions,
}

/// Trains and tests `config` on every fold; `progress(done, total, what)` is told before each.
pub fn evaluate(
    cat: &[Stored],
    scenario: &str,
    folds: &[Fold],
    config: &ModelConfig,
    progress: &mut dyn FnMut(usize, usize, &str),
) -> Result<Evaluation> {
    let spec = config.input();
    let keep_raw = matches!(spec, crate::model_spec::InputSpec::Features { .. });
    let rows_of = |cache: &mut Cache, i: usize, part: Part| -> Result<(Rows, f64)> {
        let rec = cache.part(i, part)?;
        let rows = Rows::from_recording(&rec, spec).map_err(|e| needs(config, &cat[i], e))?;
        Ok((rows, rec.rate_hz))
    };
    let score = |cache: &mut Cache, fold: &Fold| -> Result<FoldScores> {
        let mut train = Rows::default();
        for &(i, part) in &fold.train {
            train.extend(rows_of(cache, i, part)?.0);
        }
        if !matches!(config, ModelConfig::Lda { .. })
            && let Some(k) = train.y.iter().copied().find(|l| *l >= CLASSES)
        {
            bail!(
                "{}: label {k} is past relax/open/close; only the LDA models (lda, shrinkage-lda, hudgins-lda) \
                 train on a data set's further classes",
                fold.name
            );
        }
        let model = config.fit(&train).with_context(|| format!("training on {}", fold.name))?;
        let mut out = FoldScores { train_rows: train.len(), ..Default::default() };
        for &(i, part) in &fold.test {
            let (rows, rate) = rows_of(cache, i, part)?;
            let truth = rows.labels_u8();
            out.window.0.extend(rows.x.iter().map(|x| model.predict(x) as u8));
            out.window.1.extend(&truth);
            // A fresh copy per test recording: an adapting model (SemiEMG) starts each one as trained.
            let mut m: Box<dyn IntentModel> = model.boxed_clone();
            let filtered = filtered_predictions(m.as_mut(), &rows);
            for k in decision_samples(truth.len(), rate, DECISION_HZ) {
                out.live.0.push(filtered[k]);
                out.live.1.push(truth[k]);
            }
        }
        Ok(out)
    };
    run_folds(cat, scenario, folds, serde_json::to_value(config)?, keep_raw, progress, score)
}

/// Every fold through `score`, gathered into one evaluation (`model` is what the table and
/// JSON say was evaluated).
pub(crate) fn run_folds(
    cat: &[Stored],
    scenario: &str,
    folds: &[Fold],
    model: serde_json::Value,
    keep_raw: bool,
    progress: &mut dyn FnMut(usize, usize, &str),
    mut score: impl FnMut(&mut Cache, &Fold) -> Result<FoldScores>,
) -> Result<Evaluation> {
    let mut cache = Cache { cat, recordings: BTreeMap::new(), keep_raw };
    let mut results = Vec::new();
    let mut skipped = Vec::new();
    let (mut all_window, mut all_live): (Predictions, Predictions) = Default::default();
    for (n, fold) in folds.iter().enumerate() {
        progress(n, folds.len(), &fold.name);
        let FoldScores { train_rows, window, live, skipped: unscored } = score(&mut cache, fold)?;
        skipped.extend(unscored);
        if window.0.is_empty() {
            continue; // nothing of the fold could be scored: said in `skipped`
        }
        let names = |v: &[(usize, Part)]| -> Vec<String> {
            v.iter()
                .map(|(i, p)| match p {
                    Part::All => cat[*i].name(),
                    _ => format!("{} ({})", cat[*i].name(), p.name()),
                })
                .collect()
        };
        results.push(FoldResult {
            name: fold.name.clone(),
            train: names(&fold.train),
            test: names(&fold.test),
            train_rows,
            window: Scores::new(&window.0, &window.1),
            live: Scores::new(&live.0, &live.1),
        });
        all_window.0.extend(window.0);
        all_window.1.extend(window.1);
        all_live.0.extend(live.0);
        all_live.1.extend(live.1);
    }
    progress(folds.len(), folds.len(), "done");
    if results.is_empty() {
        bail!("no fold could be scored: {}", skipped.join("; "));
    }
    let mean = |f: &dyn Fn(&FoldResult) -> f64| results.iter().map(f).sum::<f64>() / results.len().max(1) as f64;
    let window = Scores::new(&all_window.0, &all_window.1);
    let declared = folds.first().and_then(|f| f.test.first()).map(|(i, _)| cat[*i].classes.clone()).unwrap_or_default();
    let classes = (0..window.confusion.classes).map(|k| crate::session::meta::class_name(&declared, k)).collect();
    Ok(Evaluation {
        scenario: scenario.to_owned(),
        model,
        classes,
        window_accuracy: mean(&|r| r.window.accuracy),
        live_accuracy: mean(&|r| r.live.accuracy),
        window,
        live: Scores::new(&all_live.0, &all_live.1),
        folds: results,
        skipped,
    })
}

/// What a model needs that a recording lacks, in the operator's words.
fn needs(config: &ModelConfig, r: &Stored, e: crate::intent::input::InputError) -> anyhow::Error {
    let kind = match config {
        ModelConfig::Semiemg(_) => "SemiEMG",
        _ => "this model",
    };
    anyhow::anyhow!(
        "{kind} needs the ipsilateral sensor columns; {}'s recording {} has none ({e})",
        r.subject,
        r.name()
    )
}

/// The models `--model` names, with the settings the thesis uses.
pub fn named_model(name: &str) -> Result<ModelConfig> {
    let json = match name {
        "lda" => serde_json::json!({"kind": "lda"}),
        "shrinkage-lda" => serde_json::json!({"kind": "lda", "shrinkage": "auto"}),
        // LibEMG's classic pipeline: Hudgins's features of 2 s windows at 100 Hz (1 s raw).
        "hudgins-lda" => serde_json::json!({
            "kind": "lda", "input": {"features": {"samples": 200, "set": ["MAV", "ZC", "SSC", "WL"]}}
        }),
        "semiemg" => serde_json::json!({"kind": "semiemg"}),
        "forest" => serde_json::json!({"kind": "forest"}),
        "transformer" => serde_json::json!({"kind": "transformer"}),
        other => {
            bail!(
                "--model `{other}`: lda, shrinkage-lda, hudgins-lda, semiemg, forest, transformer or \
                 metaemg (or --model-config FILE)"
            )
        }
    };
    Ok(serde_json::from_value(json)?)
}

/// The table `evaluate` prints.
pub fn table(e: &Evaluation) -> String {
    use std::fmt::Write as _;
    let pct = |v: Option<f64>| v.map_or("   -".to_owned(), |v| format!("{:4.1}", v * 100.0));
    let mut out = String::new();
    let _ = writeln!(out, "scenario {} · model {}", e.scenario, model_name(&e.model));
    let clip = |s: &str, n: usize| -> String {
        if s.chars().count() > n { s.chars().take(n - 1).chain(['…']).collect() } else { s.to_owned() }
    };
    // One column per class, named by the data set (relax, open, close by default).
    let per_class = |s: &Scores| -> String {
        (0..e.classes.len()).map(|k| format!(" {:>6}", pct(s.per_class.get(k).copied().flatten()))).collect()
    };
    let header: String = e.classes.iter().map(|c| format!(" {:>6}", clip(c, 6))).collect();
    let _ = writeln!(out, "{:<52} {:>9} {:>9} {:>8} {:>7}{header}", "fold", "train", "test", "window%", "live%");
    for f in &e.folds {
        let _ = writeln!(
            out,
            "{:<52} {:>9} {:>9} {:>8} {:>7}{}",
            clip(&f.name, 52),
            f.train_rows,
            f.window.samples,
            pct(Some(f.window.accuracy)),
            pct(Some(f.live.accuracy)),
            per_class(&f.window),
        );
    }
    let _ = writeln!(
        out,
        "{:<52} {:>9} {:>9} {:>8} {:>7}{}",
        format!("mean of {} fold(s)", e.folds.len()),
        "",
        e.window.samples,
        pct(Some(e.window_accuracy)),
        pct(Some(e.live_accuracy)),
        per_class(&e.window),
    );
    let _ = writeln!(
        out,
        "window%: every test row; live%: median-filtered decisions at {DECISION_HZ} Hz; per class: window"
    );
    for s in &e.skipped {
        let _ = writeln!(out, "not scored: {s}");
    }
    out
}

fn model_name(c: &serde_json::Value) -> String {
    c["kind"].as_str().map(str::to_owned).unwrap_or_default()
}
