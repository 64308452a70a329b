//! Where a session's files are. One type spells every path of a session folder, so the writer,
//! the training and evaluation jobs, the reports and recovery agree on them:
//!
//! ```text
//! <subject>/<YYYY-MM-DD>_<n>/
//!   session.json   events.jsonl   session.lock (while recording)
//!   recordings/<stem>.csv  recordings/<stem>.csv.partial  recordings/discarded/
//!   models/iteration-N.json (-2, -3 … for a retraining)
//!   reports/training-iteration-N.json  reports/iteration-N.json  reports/summary.md …
//! ```

use crate::vocab::Intent;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SessionLayout {
    dir: PathBuf,
}

impl SessionLayout {
    /// The folders a new session starts with.
    pub const FOLDERS: [&'static str; 3] = ["recordings", "models", "reports"];

    pub fn of(dir: impl Into<PathBuf>) -> SessionLayout {
        SessionLayout { dir: dir.into() }
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    pub fn meta(&self) -> PathBuf {
        self.dir.join("session.json")
    }

    /// Where recovery keeps a `session.json` it could not read.
    pub fn damaged_meta(&self) -> PathBuf {
        self.dir.join("session.json.damaged")
    }

    pub fn events(&self) -> PathBuf {
        self.dir.join("events.jsonl")
    }

    pub fn recordings(&self) -> PathBuf {
        self.dir.join("recordings")
    }

    /// A recording being written: it becomes `<stem>.csv` when it ends.
    pub fn partial(&self, stem: &str) -> PathBuf {
        self.recordings().join(format!("{stem}.csv.partial"))
    }

    pub fn models(&self) -> PathBuf {
        self.dir.join("models")
    }

    /// The file for a new model of `iteration`: `iteration-N.json`, or `-2`, `-3` … when the
    /// iteration was trained before (a retraining never overwrites).
    pub fn new_model(&self, iteration: u32) -> PathBuf {
        let mut path = self.models().join(format!("iteration-{iteration}.json"));
        let mut n = 2;
        // A neural model's weights lie beside it: a name is taken when either file exists.
        while path.exists() || path.with_extension("safetensors").exists() {
            path = self.models().join(format!("iteration-{iteration}-{n}.json"));
            n += 1;
        }
        path
    }

    pub fn reports(&self) -> PathBuf {
        self.dir.join("reports")
    }

    /// What the operator reviewed after training `iteration`.
    pub fn training_review(&self, iteration: u32) -> PathBuf {
        self.reports().join(format!("training-iteration-{iteration}.json"))
    }

    /// `iteration`'s evaluation metrics.
    pub fn iteration_report(&self, iteration: u32) -> PathBuf {
        self.reports().join(format!("iteration-{iteration}.json"))
    }

    /// A synthetic recording of `intent` for `iteration`, relative to the session (as
    /// `session.json` lists recordings).
    pub fn synthetic(iteration: u32, intent: Intent) -> String {
        format!("recordings/synthetic_it{iteration}_{}.csv", intent.name())
    }

    /// `path` relative to the session folder, as `session.json` and events name files.
    pub fn relative(&self, path: &Path) -> String {
        path.strip_prefix(&self.dir).unwrap_or(path).display().to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_retraining_gets_a_file_of_its_own() {
        let dir = tempfile::tempdir().unwrap();
        let layout = SessionLayout::of(dir.path());
        std::fs::create_dir_all(layout.models()).unwrap();
        let first = layout.new_model(1);
        assert_eq!(layout.relative(&first), "models/iteration-1.json");
        std::fs::write(&first, "{}").unwrap();
        assert_eq!(layout.relative(&layout.new_model(1)), "models/iteration-1-2.json");
        assert_eq!(layout.relative(&layout.training_review(1)), "reports/training-iteration-1.json");
        assert_eq!(SessionLayout::synthetic(2, Intent::Open), "recordings/synthetic_it2_open.csv");
    }
}
