//! The local backend: the cells that have not finished, run on this machine, `jobs` at a time.

use super::{Plan, cell, status};
use anyhow::Result;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

/// What a local run did.
#[derive(Debug, Default)]
pub struct Outcome {
    /// Cells finished before (left as they were).
    pub skipped: usize,
    /// Cells run now, by index, with how they ended.
    pub ran: Vec<(usize, cell::Ended)>,
}

/// Runs every cell of `plan` in `dir` without an exit code of 0 (not run, stopped or failed),
/// `jobs` at a time, each as its own process of `exe`; `report` hears of each as it ends.
/// `stop` is asked before each cell starts (Ctrl-C: the cells under way finish, no new one starts).
pub fn run(
    plan: &Plan,
    dir: &Path,
    exe: &Path,
    jobs: usize,
    stop: &(dyn Fn() -> bool + Sync),
    report: &(dyn Fn(usize, &Result<cell::Ended>) + Sync),
) -> Result<Outcome> {
    plan.settle_in(dir)?;
    let todo = status::unfinished(plan, dir);
    let outcome = Arc::new(Mutex::new(Outcome { skipped: plan.cells.len() - todo.len(), ran: Vec::new() }));
    let next = AtomicUsize::new(0);
    let (dir, exe): (PathBuf, PathBuf) = (dir.to_path_buf(), exe.to_path_buf());
    let first_error = Mutex::new(None);
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, todo.len().max(1)) {
            scope.spawn(|| {
                loop {
                    if stop() {
                        return;
                    }
                    let Some(&k) = todo.get(next.fetch_add(1, Ordering::Relaxed)) else { return };
                    let ended = cell::run(plan, &dir, k, &exe);
                    report(k, &ended);
                    match ended {
                        Ok(e) => outcome.lock().expect("not poisoned").ran.push((k, e)),
                        // The cell could not start (the program is gone, the disk is full): the
                        // others would fail alike.
                        Err(e) => {
                            first_error.lock().expect("not poisoned").get_or_insert(e);
                            return;
                        }
                    }
                }
            });
        }
    });
    if let Some(e) = first_error.into_inner().expect("not poisoned") {
        return Err(e);
    }
    let mut outcome = Arc::try_unwrap(outcome).expect("the threads ended").into_inner().expect("not poisoned");
    outcome.ran.sort_by_key(|(k, _)| *k);
    Ok(outcome)
}
