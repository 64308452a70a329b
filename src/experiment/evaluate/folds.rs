//! The thesis's scenarios as folds over the store's recordings, and folds from explicit
//! selections.

use super::{Part, Selector};
use crate::protocol::Condition;
use crate::session::catalogue::Stored;
use anyhow::{Result, bail};
use serde::Serialize;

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
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Fold {
    pub name: String,
    pub train: Vec<(usize, Part)>,
    pub test: Vec<(usize, Part)>,
    /// Why the scenario cannot score this fold (a subject with one session), said and passed over.
    pub unscored: Option<String>,
}

impl Fold {
    fn unscored(name: &str, why: String) -> Fold {
        Fold { name: name.to_owned(), unscored: Some(why), ..Fold::default() }
    }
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
                    unscored: None,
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
                    folds.push(Fold::unscored(
                        s,
                        format!(
                            "{s}: the condition scenario needs two conditions; their recordings are all `{}` \
                             (import with --condition or a condition map to tell them apart)",
                            conditions[0]
                        ),
                    ));
                    continue;
                }
                for c in conditions {
                    let (train, test): (Vec<usize>, Vec<usize>) = mine.iter().partition(|&&i| cat[i].condition == c);
                    folds.push(Fold {
                        name: format!("{s}: {c} → the others"),
                        train: train.into_iter().map(|i| (i, Part::All)).collect(),
                        test: test.into_iter().map(|i| (i, Part::All)).collect(),
                        unscored: None,
                    });
                }
            }
        }
        Scenario::Session => {
            for s in &subjects {
                let mine = of(s);
                // The visits in order: the day each session records, then when it started (the
                // catalogue's order); one day's sessions train, the next day's test.
                let mut sessions: Vec<(u32, &str, &str)> =
                    mine.iter().map(|&i| (cat[i].day, cat[i].started_at.as_str(), cat[i].session.as_str())).collect();
                sessions.sort();
                sessions.dedup();
                if sessions.len() < 2 {
                    let why = format!("{s}: the session scenario needs two sessions; it has one ({})", sessions[0].2);
                    folds.push(Fold::unscored(s, why));
                    continue;
                }
                let mut days: Vec<u32> = sessions.iter().map(|x| x.0).collect();
                days.dedup();
                // Two visits on record: every session of the first day against the second's.
                // One day only (imports say day 1): the first session against the next.
                let (train, test): (Vec<&str>, Vec<&str>) = if days.len() >= 2 {
                    let on = |d: u32| sessions.iter().filter(|x| x.0 == d).map(|x| x.2).collect();
                    (on(days[0]), on(days[1]))
                } else {
                    (vec![sessions[0].2], vec![sessions[1].2])
                };
                let pick = |of: &[&str]| -> Vec<(usize, Part)> {
                    mine.iter()
                        .copied()
                        .filter(|&i| of.contains(&cat[i].session.as_str()))
                        .map(|i| (i, Part::All))
                        .collect()
                };
                folds.push(Fold {
                    name: format!("{s}: {} → {}", train.join(" + "), test.join(" + ")),
                    train: pick(&train),
                    test: pick(&test),
                    unscored: None,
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
                    unscored: None,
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
    Ok(Fold { name: "custom".into(), train: tr, test: te, unscored: None })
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
