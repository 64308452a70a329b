//! Where a sweep's cells stand, from their exit files and (for a Slurm sweep) the queue, and the
//! table `sweep collect` gathers.

use super::{Plan, cell, cell_dir, slurm};
use std::collections::BTreeMap;
use std::path::Path;

/// One cell's state.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum State {
    Done,
    Failed(i32),
    /// Slurm holds its task (`PENDING`, `RUNNING`, …).
    Queued(String),
    /// Not finished and not queued: never run, or stopped on the way.
    NotRun,
}

impl State {
    pub fn label(&self) -> String {
        match self {
            State::Done => "done".into(),
            State::Failed(code) => format!("failed ({code})"),
            State::Queued(s) => s.to_lowercase(),
            State::NotRun => "not run".into(),
        }
    }
}

/// The cells without an exit code of 0, in order: what a run of the sweep runs.
pub fn unfinished(plan: &Plan, dir: &Path) -> Vec<usize> {
    (0..plan.cells.len()).filter(|k| cell::exit_code(dir, *k) != Some(0)).collect()
}

/// Every cell's state; `queue` is Slurm's (empty for a local sweep).
pub fn states(plan: &Plan, dir: &Path, queue: &BTreeMap<usize, String>) -> Vec<State> {
    (0..plan.cells.len())
        .map(|k| match (queue.get(&k), cell::exit_code(dir, k)) {
            // A task requeued after a failure is what counts.
            (Some(s), _) => State::Queued(s.clone()),
            (None, Some(0)) => State::Done,
            (None, Some(code)) => State::Failed(code),
            (None, None) => State::NotRun,
        })
        .collect()
}

/// `4 cells: 3 done, 1 failed`, counting each state.
pub fn summary(states: &[State]) -> String {
    let mut counts: BTreeMap<String, usize> = BTreeMap::new();
    for s in states {
        let key = match s {
            State::Failed(_) => "failed".to_owned(),
            other => other.label(),
        };
        *counts.entry(key).or_default() += 1;
    }
    let order = ["done", "failed", "running", "pending", "not run"];
    let mut parts: Vec<String> = order.iter().filter_map(|k| counts.remove(*k).map(|n| format!("{n} {k}"))).collect();
    parts.extend(counts.into_iter().map(|(k, n)| format!("{n} {k}")));
    format!("{}: {}", crate::text::count(states.len(), "cell", "cells"), parts.join(", "))
}

/// Whether no cell is queued: the sweep's tasks have all ended one way or another.
pub fn settled(states: &[State]) -> bool {
    !states.iter().any(|s| matches!(s, State::Queued(_)))
}

/// The table of every cell (markdown): its values, its state, and its result (the last line it
/// printed) or, for a failed one, the log to read.
pub fn table(plan: &Plan, dir: &Path, states: &[State]) -> String {
    let mut out = format!("| cell | {} | state | result |\n", plan.keys.join(" | "));
    out += &format!("|---|{}---|---|\n", "---|".repeat(plan.keys.len()));
    for (k, state) in states.iter().enumerate() {
        let result = match state {
            State::Failed(_) => format!("see {}", cell_dir(dir, k).join("stderr.log").display()),
            State::NotRun if slurm::log_of(dir, k).exists() => {
                format!("stopped; see {}", slurm::log_of(dir, k).display())
            }
            _ => cell::last_line(dir, k, 100).replace('|', "\\|"),
        };
        out += &format!("| {k} | {} | {} | {result} |\n", plan.cells[k].values.join(" | "), state.label());
    }
    out
}
