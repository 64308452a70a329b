//! Which tactile task a run is of: the one typed name the runs, the batch runner, the monitor,
//! the console and the command line share (stored runs keep it as `"tandem"`, `"tandem3d"` or
//! `"geotact"`), and [`TrialTask`], what each task does for them. A new task is its folder (its
//! `setup` implements [`TrialTask`]) plus a variant here.

use super::monitor::Monitor;
use super::runs::RunMeta;
use super::setup::{FirstUse, RunRequest, Work};
use super::trials::{EpisodeRecord, Method};
use anyhow::Result;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// What one task does for the trials machinery, one impl per task folder (`tandem::setup`,
/// `tandem3d::setup`, `geotact::setup`): the setup, the tables, the console and the command line
/// reach a task's methods, models and episodes only through it.
pub trait TrialTask: Sync {
    /// What the task is, in a sentence or two, for the console's settings.
    fn about(&self) -> &'static str;
    /// What one of its methods does, in a sentence.
    fn about_method(&self, method: &str) -> &'static str;
    /// What its noise setting means.
    fn about_noise(&self) -> &'static str;
    /// The methods the task runs, in the paper's order.
    fn methods(&self) -> Vec<Method>;
    /// The noise levels the task's paper measured at, and none; the second (or the only one) is
    /// the default.
    fn noises(&self) -> &'static [f64];
    /// A noise level as tables, listings and the run's first line write it.
    fn noise_text(&self, noise: f64) -> String {
        super::trials::noise_text(noise)
    }
    /// The paper's (actions, success) for `method` in the condition a row is labelled with (its
    /// noise, or GEOTACT's bed); actions the paper does not give are NaN.
    fn paper(&self, method: &str, label: &str, noise: f64) -> Option<(f64, f64)>;
    /// The header format of the discriminator files the task's runs are judged by, if any.
    fn discriminator_format(&self) -> Option<&'static str>;
    /// Checks a request against what is stored, without opening anything; its method.
    fn check(&self, r: &RunRequest) -> Result<Method>;
    /// The default discriminator `r` needs when nobody has trained it yet.
    fn first_use(&self, r: &RunRequest, data_dir: &Path) -> Result<Option<FirstUse>>;
    /// A checked request's run description, before the run has a folder.
    fn describe(&self, r: &RunRequest, method: Method, data_dir: &Path) -> Result<RunMeta>;
    /// The stored run's episodes to play (in `dir`), `parallel` side by side.
    fn open(&self, meta: &RunMeta, dir: &Path, data_dir: &Path, parallel: usize) -> Result<Box<dyn Work>>;
    /// The stored run in the monitor, replaying `episodes` (judged by `discriminator` when given).
    fn replay(
        &self,
        meta: RunMeta,
        episodes: Vec<EpisodeRecord>,
        dir: &Path,
        data_dir: &Path,
        discriminator: Option<&Path>,
    ) -> Result<Monitor>;
}

/// Ordered as the tables show them: TANDEM, TANDEM3D, GEOTACT.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "lowercase")]
pub enum Task {
    /// TANDEM: identify a 2D polygon by touch on a 60 × 60 grid.
    #[default]
    Tandem,
    /// TANDEM3D: identify a YCB object with a 6-DOF finger.
    #[value(name = "tandem3d")]
    Tandem3d,
    /// GEOTACT: retrieve an object buried in granular media.
    Geotact,
}

impl Task {
    pub const ALL: [Task; 3] = [Task::Tandem, Task::Tandem3d, Task::Geotact];

    pub fn name(self) -> &'static str {
        match self {
            Task::Tandem => "tandem",
            Task::Tandem3d => "tandem3d",
            Task::Geotact => "geotact",
        }
    }

    /// What the task does for the trials machinery.
    pub fn trial(self) -> &'static dyn TrialTask {
        match self {
            Task::Tandem => &super::tandem::setup::Tandem2d,
            Task::Tandem3d => &super::tandem3d::setup::Tandem3d,
            Task::Geotact => &super::geotact::setup::Geotact,
        }
    }

    /// The methods the task runs, in the paper's order.
    pub fn methods(self) -> Vec<Method> {
        self.trial().methods()
    }

    /// The noise levels the task's paper measured at, and none; the second is the default (the
    /// console's noise setting starts there, as the command line's `--noise` does).
    pub fn noises(self) -> &'static [f64] {
        self.trial().noises()
    }

    /// The default noise: the higher of the paper's two levels (GEOTACT has one: its training's).
    pub fn default_noise(self) -> f64 {
        let levels = self.noises();
        levels[1.min(levels.len() - 1)]
    }

    /// A noise level as tables, listings and the run's first line write it.
    pub fn noise_text(self, noise: f64) -> String {
        self.trial().noise_text(noise)
    }

    /// Identification (TANDEM, TANDEM3D) or retrieval (GEOTACT).
    pub fn identifies(self) -> bool {
        self != Task::Geotact
    }
}

impl std::fmt::Display for Task {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Task {
    type Err = anyhow::Error;

    fn from_str(s: &str) -> anyhow::Result<Task> {
        Task::ALL.into_iter().find(|t| t.name() == s).ok_or_else(|| {
            let names: Vec<&str> = Task::ALL.iter().map(|t| t.name()).collect();
            anyhow::anyhow!("no task `{s}` (one of {})", names.join(", "))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_task_keeps_its_stored_name_both_ways() {
        for t in Task::ALL {
            assert_eq!(t.name().parse::<Task>().unwrap(), t);
            assert_eq!(serde_json::to_string(&t).unwrap(), format!("\"{}\"", t.name()));
            assert_eq!(serde_json::from_str::<Task>(&format!("\"{t}\"")).unwrap(), t);
            assert_eq!(<Task as clap::ValueEnum>::from_str(t.name(), false).unwrap(), t);
        }
        // The console starts at the second level: the command line's default, for every task.
        for t in Task::ALL {
            let levels = t.noises();
            assert_eq!(levels[1.min(levels.len() - 1)], t.default_noise(), "{t}");
        }
        let err = "tandem4d".parse::<Task>().unwrap_err().to_string();
        assert!(err.contains("tandem4d") && err.contains("tandem, tandem3d, geotact"), "{err}");
    }
}
