//! Which tactile task a run is of: the one typed name the runs, the batch runner, the monitor,
//! the console and the command line share (stored runs keep it as `"tandem"`, `"tandem3d"` or
//! `"geotact"`).

use super::trials::{self, Method};
use serde::{Deserialize, Serialize};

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

    /// The methods the task runs, in the paper's order.
    pub fn methods(self) -> Vec<Method> {
        match self {
            Task::Tandem => trials::METHODS.to_vec(),
            Task::Tandem3d => trials::METHODS_3D.to_vec(),
            Task::Geotact => {
                super::geotact::trials::METHODS.iter().filter_map(|m| super::geotact::trials::method(m).ok()).collect()
            }
        }
    }

    /// The noise levels the task's paper measured at, and none; the second is the default (the
    /// console's noise setting starts there, as the command line's `--noise` does).
    pub fn noises(self) -> &'static [f64] {
        match self {
            Task::Tandem => &[0.001, 0.005, 0.0],
            Task::Tandem3d => &[0.00025, 0.001, 0.0],
            // GEOTACT's trials read the fingers as they are: its noise is the training's.
            Task::Geotact => &[0.0],
        }
    }

    /// The default noise: the higher of the paper's two levels (GEOTACT evaluates noise-free).
    pub fn default_noise(self) -> f64 {
        match self {
            Task::Tandem => 0.005,
            Task::Tandem3d => 0.001,
            Task::Geotact => 0.0,
        }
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
