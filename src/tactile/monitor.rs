//! The trials monitor's engine: one episode at a time at a chosen speed, pause and single steps,
//! an emergency stop that halts the robot, and replay of a finished episode: a simulated one from
//! its seed and stored moves, a real one (imported from a robot's logs) from its stored grids.
//! Knows nothing of the terminal; the console draws [`Monitor::view`].

use super::discriminator::{CONFIDENCE, Discriminator, Judgement};
use super::runs::{RunStatus, RunWriter};
use super::tandem2d::{Action, Cell, Episode, Grid, MAX_ACTIONS, Shape};
use super::trials::{Batch, EpisodeRecord, Trial, judge_pending};
use anyhow::Result;
use orthotact_screens::trials::{FinishedEpisode, GridCell, TrialsView};

/// Steps per tick the speed control goes through.
pub const SPEEDS: [usize; 7] = [1, 2, 5, 10, 25, 100, 500];

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MonitorAction {
    TogglePause,
    Step,
    Faster,
    Slower,
    Up,
    Down,
    /// Replay the selected finished episode.
    Replay,
    /// Leave the replay.
    Back,
    EmergencyStop,
    ReleaseStop,
}

struct Replay {
    record: usize,
    source: Replayed,
    at: usize,
    judgement: Option<Judgement>,
}

/// What a replay steps through.
enum Replayed {
    /// The simulated episode again, from its seed, by its stored moves.
    Simulated(Episode),
    /// A recorded episode's stored grids; the one shown and the finger's cell.
    Recorded { grid: Grid, finger: Option<(usize, usize)> },
}

pub struct Monitor {
    pub method: String,
    batch: Batch,
    discriminator: Box<dyn Discriminator>,
    indices: Vec<usize>,
    next: usize,
    live: Option<Trial>,
    pub finished: Vec<EpisodeRecord>,
    writer: Option<RunWriter>,
    replay: Option<Replay>,
    selected: Option<usize>,
    pub paused: bool,
    speed: usize,
    pub stopped: bool,
    message: Option<String>,
    /// libtorch's threads while the monitor runs, restored when it ends.
    _threads: Option<crate::learn::TorchThreads>,
}

impl Monitor {
    /// A stored run's episodes to replay, nothing to run: the first one's replay starts.
    pub fn replaying(
        method: &str,
        batch: Batch,
        discriminator: Box<dyn Discriminator>,
        finished: Vec<EpisodeRecord>,
    ) -> Result<Monitor> {
        let mut m = Monitor::new(method, batch, discriminator, Vec::new(), None);
        m.finished = finished;
        m.selected = (!m.finished.is_empty()).then_some(0);
        m.apply(MonitorAction::Replay)?;
        Ok(m)
    }

    /// Runs episodes `indices` of `batch`; each finished one goes to `writer` when given.
    pub fn new(
        method: &str,
        batch: Batch,
        discriminator: Box<dyn Discriminator>,
        indices: Vec<usize>,
        writer: Option<RunWriter>,
    ) -> Monitor {
        Monitor {
            method: method.to_string(),
            batch,
            discriminator,
            indices,
            next: 0,
            live: None,
            finished: Vec::new(),
            writer,
            replay: None,
            selected: None,
            paused: false,
            speed: 2,
            stopped: false,
            message: None,
            _threads: None,
        }
    }

    /// The monitor holding libtorch's thread setting for as long as it runs.
    pub fn with_threads(self, threads: crate::learn::TorchThreads) -> Monitor {
        Monitor { _threads: Some(threads), ..self }
    }

    /// All episodes ended (and no replay is open).
    pub fn done(&self) -> bool {
        self.live.is_none() && self.next >= self.indices.len() && self.replay.is_none()
    }

    /// Ends the stored run: completed when every episode ended, stopped (resumable) otherwise.
    /// Its folder and status; nothing when the monitor stored nothing.
    pub fn finish(self) -> Result<Option<(std::path::PathBuf, RunStatus)>> {
        let complete = self.live.is_none() && self.next >= self.indices.len();
        let status = if complete { RunStatus::Completed } else { RunStatus::Stopped };
        self.writer.map(|w| Ok((w.finish(status)?, status))).transpose()
    }

    /// One tick: `speed` steps unless paused or stopped.
    pub fn tick(&mut self) -> Result<()> {
        if self.paused || self.stopped {
            return Ok(());
        }
        for _ in 0..SPEEDS[self.speed] {
            if !self.step()? {
                break;
            }
        }
        Ok(())
    }

    /// One step of the replay, or of the live episode; false when nothing is left to do.
    fn step(&mut self) -> Result<bool> {
        if let Some(r) = &mut self.replay {
            let record = &self.finished[r.record];
            let changed = match &mut r.source {
                Replayed::Simulated(episode) => {
                    let Some(ch) = record.moves.chars().nth(r.at).filter(|c| *c != super::trials::DECLARED) else {
                        self.message = Some(format!("replay of episode {} done: esc returns", record.index));
                        return Ok(false);
                    };
                    let Some(a) = Action::from_symbol(ch) else {
                        anyhow::bail!("episode {}: `{ch}` is not a move", record.index);
                    };
                    episode.step(a)?.revealed
                }
                Replayed::Recorded { grid, finger } => {
                    let Some(step) = record.steps.get(r.at) else {
                        self.message = Some(format!("replay of episode {} done: esc returns", record.index));
                        return Ok(false);
                    };
                    let next = Grid::from_text(&step.grid)
                        .map_err(|e| anyhow::anyhow!("episode {}, grid {}: {e}", record.index, r.at))?;
                    *finger = step.finger.map(|[i, j]| (i as usize, j as usize));
                    std::mem::replace(grid, next) != *grid
                }
            };
            if changed || r.judgement.is_none() {
                let grid = match &r.source {
                    Replayed::Simulated(e) => e.grid(),
                    Replayed::Recorded { grid, .. } => grid,
                };
                r.judgement = self.discriminator.judge(&[grid])?.pop();
            }
            r.at += 1;
            return Ok(true);
        }
        if self.live.is_none() {
            let Some(&i) = self.indices.get(self.next) else { return Ok(false) };
            self.next += 1;
            self.live = Some(Trial::new(&self.batch, i)?);
        }
        let trial = self.live.as_mut().expect("a live trial");
        judge_pending(std::slice::from_mut(trial), self.discriminator.as_mut())?;
        if trial.done() {
            let record = trial.record();
            if let Some(w) = &mut self.writer {
                w.append(&record)?;
            }
            self.finished.push(record);
            self.live = None;
            return Ok(true);
        }
        trial.advance(self.discriminator.as_mut())?;
        Ok(true)
    }

    pub fn apply(&mut self, action: MonitorAction) -> Result<()> {
        use MonitorAction as A;
        match action {
            A::EmergencyStop => {
                self.stopped = true;
                self.message = Some("robot stopped: no move is sent until the stop is released".into());
            }
            A::ReleaseStop => {
                self.stopped = false;
                self.paused = true;
                self.message = Some("stop released; paused — p resumes".into());
            }
            _ if self.stopped => self.message = Some("the robot is stopped: release the stop first".into()),
            A::TogglePause => {
                self.paused = !self.paused;
                self.message = None;
            }
            A::Step => {
                self.paused = true;
                self.step()?;
            }
            A::Faster => self.speed = (self.speed + 1).min(SPEEDS.len() - 1),
            A::Slower => self.speed = self.speed.saturating_sub(1),
            A::Up | A::Down if self.finished.is_empty() => {}
            A::Up => {
                self.selected =
                    Some(self.selected.map_or(self.finished.len() - 1, |s| (s + 1).min(self.finished.len() - 1)))
            }
            A::Down => self.selected = Some(self.selected.map_or(self.finished.len() - 1, |s| s.saturating_sub(1))),
            A::Replay => {
                let Some(k) = self.selected.or(self.finished.len().checked_sub(1)) else {
                    self.message = Some("no finished episode to replay yet".into());
                    return Ok(());
                };
                let r = &self.finished[k];
                let source = if r.steps.is_empty() {
                    Replayed::Simulated(Episode::new(&self.batch.shapes, r.object, r.seed, self.batch.noise)?)
                } else {
                    Replayed::Recorded { grid: Grid::default(), finger: None }
                };
                self.replay = Some(Replay { record: k, source, at: 0, judgement: None });
                self.paused = false;
                self.message = Some(format!("replaying episode {}", r.index));
            }
            A::Back => {
                if self.replay.take().is_some() {
                    self.message = Some("back to the live episodes".into());
                }
            }
        }
        Ok(())
    }

    pub fn view(&self, help: Vec<orthotact_screens::KeyHint>) -> TrialsView {
        let names: Vec<String> = self.batch.shapes.iter().map(|s: &Shape| s.name.clone()).collect();
        // What is shown: the grid, the finger, actions, explored cells and the truth.
        struct Shown<'a> {
            grid: &'a Grid,
            finger: Option<(usize, usize)>,
            actions: usize,
            truth: usize,
        }
        let (shown, judgement, title) = match (&self.replay, &self.live) {
            (Some(r), _) => {
                let record = &self.finished[r.record];
                let shown = match &r.source {
                    Replayed::Simulated(e) => {
                        Shown { grid: e.grid(), finger: Some(e.finger()), actions: e.actions, truth: e.object }
                    }
                    // A recorded grid per action after the first.
                    Replayed::Recorded { grid, finger } => {
                        Shown { grid, finger: *finger, actions: r.at.saturating_sub(1), truth: record.object }
                    }
                };
                let what = if record.steps.is_empty() { "replay" } else { "recorded replay" };
                (Some(shown), r.judgement.as_ref(), format!("{what} of episode {}", record.index))
            }
            (None, Some(t)) => {
                let e = &t.episode;
                let shown = Shown { grid: e.grid(), finger: Some(e.finger()), actions: e.actions, truth: e.object };
                (Some(shown), t.judgement.as_ref(), format!("episode {} of {}", self.next, self.indices.len()))
            }
            (None, None) => (None, None, format!("{} of {} episodes done", self.finished.len(), self.indices.len())),
        };
        let side = super::tandem2d::GRID;
        let mut grid = vec![GridCell::Unexplored; side * side];
        if let Some(s) = &shown {
            for j in 0..side {
                for i in 0..side {
                    grid[j * side + i] = match s.grid.get(i, j) {
                        Cell::Unexplored => GridCell::Unexplored,
                        Cell::Free => GridCell::Free,
                        Cell::Contact => GridCell::Contact,
                    };
                }
            }
            if let Some((i, j)) = s.finger {
                grid[j * side + i] = GridCell::Finger;
            }
        }
        let probabilities = match judgement {
            Some(j) => names.iter().cloned().zip(j.probabilities.iter().copied()).collect(),
            None => names.iter().map(|n| (n.clone(), 0.0)).collect(),
        };
        let n = self.finished.len();
        TrialsView {
            method: self.method.clone(),
            noise: self.batch.noise,
            title,
            grid,
            side,
            actions: shown.as_ref().map_or(0, |s| s.actions),
            max_actions: MAX_ACTIONS,
            explored: shown.as_ref().map_or(0, |s| s.grid.explored()),
            probabilities,
            truth: shown.as_ref().map(|s| s.truth),
            threshold: CONFIDENCE,
            finished: self
                .finished
                .iter()
                .map(|r| FinishedEpisode {
                    index: r.index,
                    object: names.get(r.object).cloned().unwrap_or_default(),
                    prediction: names.get(r.prediction).cloned().unwrap_or_default(),
                    correct: r.correct,
                    confident: r.confident,
                    actions: r.actions,
                    explored: r.explored,
                })
                .collect(),
            selected: self.selected,
            success: (n > 0).then(|| self.finished.iter().filter(|r| r.correct).count() as f64 / n as f64),
            mean_actions: (n > 0).then(|| self.finished.iter().map(|r| r.actions as f64).sum::<f64>() / n as f64),
            paused: self.paused,
            speed: SPEEDS[self.speed],
            stopped: self.stopped,
            message: self.message.clone(),
            help,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::icp::{Icp, IcpConfig};
    use super::super::trials::{self, heuristic_factory};
    use super::*;

    #[test]
    fn the_monitor_runs_pauses_steps_stops_and_replays_the_same_episodes_as_a_batch() {
        let shapes = vec![Shape::rectangle("bar", 0.14, 0.03), Shape::rectangle("square", 0.06, 0.06)];
        let icp = Box::new(Icp::new(&shapes, IcpConfig::default()));
        let b = Batch {
            shapes: shapes.clone(),
            explorer: heuristic_factory("edge-follower"),
            noise: 0.0,
            seed: 4,
            parallel: 1,
        };
        let mut m = Monitor::new("edge-icp", b, icp, vec![0, 1, 2], None);
        m.apply(MonitorAction::TogglePause).unwrap();
        m.tick().unwrap();
        assert_eq!(m.view(vec![]).actions, 0, "paused: nothing moves");
        m.apply(MonitorAction::Step).unwrap();
        // The first step places the object, the approach reaches it (its moves not counted), and
        // the explorer takes its first action.
        let placed = m.view(vec![]).actions;
        assert_eq!(placed, 1);
        m.apply(MonitorAction::Step).unwrap();
        assert_eq!(m.view(vec![]).actions, placed + 1, "each later step is one action");
        // The stop holds the robot whatever else is pressed, until released.
        m.apply(MonitorAction::TogglePause).unwrap();
        m.apply(MonitorAction::EmergencyStop).unwrap();
        m.apply(MonitorAction::Step).unwrap();
        m.apply(MonitorAction::TogglePause).unwrap();
        m.tick().unwrap();
        let v = m.view(vec![]);
        assert!(v.stopped && v.actions == placed + 1, "{v:?}");
        m.apply(MonitorAction::ReleaseStop).unwrap();
        assert!(m.paused, "releasing the stop leaves the run paused");
        m.apply(MonitorAction::TogglePause).unwrap();
        for _ in 0..6 {
            m.apply(MonitorAction::Faster).unwrap();
        }
        while !m.done() {
            m.tick().unwrap();
        }
        // The same episodes as the batch runner gives.
        let mut icp = Icp::new(&shapes, IcpConfig::default());
        let mut batch_records = Vec::new();
        let b = trials::Batch {
            shapes: shapes.clone(),
            explorer: heuristic_factory("edge-follower"),
            noise: 0.0,
            seed: 4,
            parallel: 3,
        };
        trials::run(&b, &mut icp, &[0, 1, 2], |r| {
            batch_records.push(r);
            Ok(true)
        })
        .unwrap();
        batch_records.sort_by_key(|r| r.index);
        assert_eq!(m.finished, batch_records);
        // Replay of the first episode ends on its stored grid.
        m.apply(MonitorAction::Up).unwrap();
        m.apply(MonitorAction::Down).unwrap();
        m.apply(MonitorAction::Down).unwrap();
        m.apply(MonitorAction::Down).unwrap();
        m.apply(MonitorAction::Replay).unwrap();
        assert!(m.view(vec![]).title.starts_with("replay of episode 0"));
        for _ in 0..m.finished[0].actions + 1 {
            m.apply(MonitorAction::Step).unwrap();
        }
        let v = m.view(vec![]);
        let text: String = v
            .grid
            .iter()
            .map(|c| match c {
                GridCell::Unexplored => '?',
                GridCell::Free | GridCell::Finger => '.',
                GridCell::Contact => '#',
            })
            .collect();
        assert_eq!(text, m.finished[0].grid);
        m.apply(MonitorAction::Back).unwrap();
        assert!(m.done());
    }

    #[test]
    fn a_recorded_episode_replays_its_stored_grids_and_finger() {
        use super::super::trials::RecordedStep;
        let shapes = vec![Shape::rectangle("bar", 0.14, 0.03), Shape::rectangle("square", 0.06, 0.06)];
        let mut grids = vec![Grid::default()];
        let mut g = Grid::default();
        g.set(3, 4, Cell::Free);
        grids.push(g.clone());
        g.set(4, 4, Cell::Contact);
        grids.push(g);
        let steps: Vec<RecordedStep> = grids
            .iter()
            .enumerate()
            .map(|(k, g)| RecordedStep { grid: g.to_text(), finger: Some([3, (k as u16).min(4)]) })
            .collect();
        let record = EpisodeRecord { object: 1, actions: 2, steps, grid: grids[2].to_text(), ..Default::default() };
        let batch = Batch { shapes, explorer: heuristic_factory("random-walk"), noise: 0.0, seed: 0, parallel: 1 };
        let undecided = Box::new(super::super::discriminator::Undecided { objects: 2 });
        let mut m = Monitor::replaying("tandem", batch, undecided, vec![record]).unwrap();
        assert!(m.view(vec![]).title.starts_with("recorded replay of episode 0"));
        m.apply(MonitorAction::TogglePause).unwrap();
        for (k, shown) in grids.iter().enumerate() {
            m.apply(MonitorAction::Step).unwrap();
            let v = m.view(vec![]);
            assert_eq!(v.grid[k.min(4) * v.side + 3], GridCell::Finger, "step {k}");
            assert_eq!(v.explored, shown.explored());
            assert_eq!(v.truth, Some(1));
        }
        let v = m.view(vec![]);
        assert_eq!(v.grid[4 * v.side + 4], GridCell::Contact);
        assert_eq!(v.actions, 2);
        m.apply(MonitorAction::Step).unwrap();
        assert!(m.view(vec![]).message.unwrap().contains("done"));
        m.apply(MonitorAction::Back).unwrap();
        assert!(m.done(), "nothing is left to run");
    }
}
