//! The trials monitor's engine: one episode at a time at a chosen speed, pause and single steps,
//! an emergency stop that halts the robot, and replay of a finished episode: a simulated one from
//! its seed and stored moves, a real one (imported from a robot's logs) from its stored grids.
//! What is run is a [`Course`]: TANDEM's grid episodes in `tandem::course`, TANDEM3D's contact
//! clouds in `tandem3d::course`, GEOTACT's bin in `geotact::course`; the monitor owns the controls, the finished episodes and the run's file.
//! Knows nothing of the terminal: it gives a [`MonitorSnapshot`], which the console maps to
//! its view; it steps on a worker thread there (`jobs::Worker`), never on the UI's.

use super::discriminator::{CONFIDENCE, Judgement};
use super::runs::{RunStatus, RunWriter};
use super::scene::Scene;
use super::trials::EpisodeRecord;
use anyhow::Result;

/// How often the monitor ticks (on its worker in the console).
pub const TICK: std::time::Duration = std::time::Duration::from_millis(50);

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

/// What the monitor shows of the episode on screen.
pub struct Shown<'a> {
    pub scene: Scene,
    pub actions: usize,
    pub truth: usize,
    pub judgement: Option<&'a Judgement>,
}

/// The monitor as the screen shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct MonitorSnapshot {
    /// The stored run's id, when the episodes are stored.
    pub run: Option<String>,
    pub method: String,
    /// As the tables write it: `0.5 %`, `0.025 %`, `real robot`.
    pub noise: String,
    /// `episode 12 of 100`, or `replay of episode 7`.
    pub title: String,
    pub scene: Scene,
    pub actions: usize,
    pub max_actions: usize,
    /// Object names with their probabilities, in class order.
    pub probabilities: Vec<(String, f32)>,
    pub truth: Option<usize>,
    pub threshold: f32,
    pub finished: Vec<FinishedRow>,
    /// Highlighted row of the finished table (for replay).
    pub selected: Option<usize>,
    pub success: Option<f64>,
    pub mean_actions: Option<f64>,
    pub paused: bool,
    /// Steps per tick.
    pub speed: usize,
    pub stopped: bool,
    pub message: Option<String>,
}

/// A finished episode as the monitor's table lists it.
#[derive(Debug, Clone, PartialEq)]
pub struct FinishedRow {
    pub index: usize,
    pub object: String,
    pub prediction: String,
    pub correct: bool,
    pub confident: bool,
    pub actions: usize,
    pub explored: usize,
}

/// A task's episodes as the monitor runs them: one live episode at a time, or the replay of a
/// finished one.
pub trait Course {
    /// The objects' names, in class order.
    fn names(&self) -> Vec<String>;
    /// The noise as the tables write it.
    fn noise(&self) -> String;
    fn max_actions(&self) -> usize;
    /// Starts episode `index` live.
    fn begin(&mut self, index: usize) -> Result<()>;
    fn live(&self) -> bool;
    /// One step of the live episode: its judgement if due, then its end (the record; nothing is
    /// live after) or its next action.
    fn advance(&mut self) -> Result<Option<EpisodeRecord>>;
    /// Starts replaying `record`.
    fn replay(&mut self, record: &EpisodeRecord) -> Result<()>;
    /// One step of the replay of `record`; false once it has shown its last.
    fn replay_step(&mut self, record: &EpisodeRecord) -> Result<bool>;
    /// Closes the replay; whether one was open.
    fn leave_replay(&mut self) -> bool;
    fn replaying(&self) -> bool;
    /// The replay's episode if one is open, else the live one's.
    fn shown(&self) -> Option<Shown<'_>>;
    /// What the scene shows while no episode is.
    fn idle(&self) -> Scene;
    /// What the next episode's start is doing, said while it does it (GEOTACT's buries the
    /// object in the bed, seconds of physics).
    fn preparing(&self) -> &'static str {
        "starting"
    }
}

pub struct Monitor {
    pub method: String,
    course: Box<dyn Course>,
    indices: Vec<usize>,
    next: usize,
    pub finished: Vec<EpisodeRecord>,
    writer: Option<RunWriter>,
    /// The finished episode being replayed.
    replay: Option<usize>,
    selected: Option<usize>,
    pub paused: bool,
    speed: usize,
    pub stopped: bool,
    message: Option<String>,
    /// libtorch's threads while the monitor runs, restored when it ends.
    _threads: Option<crate::learn::TorchThreads>,
}

impl Monitor {
    /// Runs episodes `indices` of `course`; each finished one goes to `writer` when given.
    pub fn of(method: &str, course: Box<dyn Course>, indices: Vec<usize>, writer: Option<RunWriter>) -> Monitor {
        Monitor {
            method: method.to_string(),
            course,
            indices,
            next: 0,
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

    /// A stored run's episodes to replay, nothing to run: the first one's replay starts.
    pub fn replaying(method: &str, course: Box<dyn Course>, finished: Vec<EpisodeRecord>) -> Result<Monitor> {
        let mut m = Monitor::of(method, course, Vec::new(), None);
        m.finished = finished;
        m.selected = (!m.finished.is_empty()).then_some(0);
        m.apply(MonitorAction::Replay)?;
        Ok(m)
    }

    /// Says `message` on the monitor's message line.
    pub fn say(&mut self, message: impl Into<String>) {
        self.message = Some(message.into());
    }

    /// The monitor holding libtorch's thread setting for as long as it runs.
    pub fn with_threads(self, threads: crate::learn::TorchThreads) -> Monitor {
        Monitor { _threads: Some(threads), ..self }
    }

    /// All episodes ended (and no replay is open).
    pub fn done(&self) -> bool {
        !self.course.live() && self.next >= self.indices.len() && self.replay.is_none()
    }

    /// Ends the stored run: completed when every episode ended, stopped (resumable) otherwise.
    /// Its folder and status; nothing when the monitor stored nothing.
    pub fn finish(self) -> Result<Option<(std::path::PathBuf, RunStatus)>> {
        let complete = !self.course.live() && self.next >= self.indices.len();
        let status = if complete { RunStatus::Completed } else { RunStatus::Stopped };
        self.writer.map(|w| Ok((w.finish(status)?, status))).transpose()
    }

    /// One tick: `speed` steps unless paused or stopped.
    pub fn tick(&mut self) -> Result<()> {
        self.tick_until(&|| false)
    }

    /// One tick, ended early once `waiting()` (an action, the stop perhaps, is waiting).
    fn tick_until(&mut self, waiting: &dyn Fn() -> bool) -> Result<()> {
        if self.paused || self.stopped {
            return Ok(());
        }
        for _ in 0..SPEEDS[self.speed] {
            if waiting() || !self.step()? {
                break;
            }
        }
        Ok(())
    }

    /// One step of the replay, or of the live episode; false when nothing is left to do.
    fn step(&mut self) -> Result<bool> {
        if let Some(k) = self.replay {
            let record = &self.finished[k];
            if !self.course.replay_step(record)? {
                self.message = Some(format!("replay of episode {} done: esc returns", record.index));
                return Ok(false);
            }
            return Ok(true);
        }
        if !self.course.live() {
            let Some(&i) = self.indices.get(self.next) else { return Ok(false) };
            self.next += 1;
            self.course.begin(i)?;
        }
        if let Some(record) = self.course.advance()? {
            if let Some(w) = &mut self.writer {
                w.append(&record)?;
            }
            self.finished.push(record);
        }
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
                self.course.replay(&self.finished[k])?;
                self.replay = Some(k);
                self.paused = false;
                self.message = Some(format!("replaying episode {}", self.finished[k].index));
            }
            A::Back => {
                if self.replay.take().is_some() && self.course.leave_replay() {
                    self.message = Some("back to the live episodes".into());
                }
            }
        }
        Ok(())
    }

    /// What the screen shows now.
    pub fn snapshot(&self) -> MonitorSnapshot {
        let names = self.course.names();
        let title = match self.replay {
            Some(k) => {
                let record = &self.finished[k];
                let what = if record.steps.is_empty() { "replay" } else { "recorded replay" };
                format!("{what} of episode {}", record.index)
            }
            None if self.course.live() => format!("episode {} of {}", self.next, self.indices.len()),
            // The next tick begins the next episode: say so while it does, not an empty scene.
            None if self.next < self.indices.len() && !self.paused && !self.stopped => {
                format!("episode {} of {}: {}", self.next + 1, self.indices.len(), self.course.preparing())
            }
            None => format!("{} of {} episodes done", self.finished.len(), self.indices.len()),
        };
        let shown = self.course.shown();
        let probabilities = match shown.as_ref().and_then(|s| s.judgement) {
            Some(j) => names.iter().cloned().zip(j.probabilities.iter().copied()).collect(),
            None => names.iter().map(|n| (n.clone(), 0.0)).collect(),
        };
        let (actions, truth) = shown.as_ref().map_or((0, None), |s| (s.actions, Some(s.truth)));
        let scene = match shown {
            Some(s) => s.scene,
            None => self.course.idle(),
        };
        let n = self.finished.len();
        MonitorSnapshot {
            run: self.writer.as_ref().map(|w| w.meta.id.clone()),
            method: self.method.clone(),
            noise: self.course.noise(),
            title,
            scene,
            actions,
            max_actions: self.course.max_actions(),
            probabilities,
            truth,
            threshold: CONFIDENCE,
            finished: self
                .finished
                .iter()
                .map(|r| FinishedRow {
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
        }
    }
}

/// On a worker thread (`worker::Worker`): the console's keys are actions, its screen the snapshot.
impl crate::worker::Stepped for Monitor {
    type Action = MonitorAction;
    type Snapshot = MonitorSnapshot;
    type Outcome = Result<Ended>;

    fn apply(&mut self, action: MonitorAction) -> Result<()> {
        Monitor::apply(self, action)
    }

    fn tick(&mut self, waiting: &dyn Fn() -> bool) -> Result<()> {
        self.tick_until(waiting)
    }

    fn snapshot(&self) -> MonitorSnapshot {
        Monitor::snapshot(self)
    }

    fn end(self) -> Result<Ended> {
        let episodes = self.finished.len();
        Ok(Ended { episodes, stored: self.finish()? })
    }
}

/// What a watched run left: its episodes, and the stored run's folder and status.
#[derive(Debug)]
pub struct Ended {
    pub episodes: usize,
    pub stored: Option<(std::path::PathBuf, RunStatus)>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tactile::discriminator::Discriminator;
    use crate::tactile::tandem::course::GridCourse;
    use crate::tactile::tandem::icp::{Icp, IcpConfig};
    use crate::tactile::tandem::trials::{Batch, heuristic_factory};
    use crate::tactile::tandem::world::Grid;
    use crate::tactile::tandem::world::{Cell, Shape};
    use crate::tactile::trials;

    /// TANDEM's episodes `indices` of `batch` in the monitor.
    fn grid_monitor(method: &str, batch: Batch, judge: Box<dyn Discriminator>, indices: Vec<usize>) -> Monitor {
        Monitor::of(method, Box::new(GridCourse::new(batch, judge)), indices, None)
    }

    #[test]
    fn on_its_worker_the_monitor_steps_off_the_callers_thread_and_the_stop_holds_it() {
        use crate::worker::Worker;
        let open = || {
            let shapes = vec![Shape::rectangle("bar", 0.14, 0.03), Shape::rectangle("square", 0.06, 0.06)];
            let icp = Box::new(Icp::new(&shapes, IcpConfig::default()));
            let explorer = heuristic_factory("edge-follower");
            let b = Batch { shapes, explorer, noise: 0.0, seed: 4, parallel: 1 };
            Ok(grid_monitor("edge-icp", b, icp, vec![0, 1]))
        };
        let w = Worker::spawn("monitor", open, None).unwrap();
        assert_eq!(w.settle().actions, 0, "nothing moves before a tick");
        w.tick();
        let moved = w.settle().actions;
        assert!(moved > 0);
        w.send(MonitorAction::EmergencyStop);
        for _ in 0..5 {
            w.tick();
        }
        let s = w.settle();
        assert!(s.stopped && s.actions == moved, "the stop holds the robot: {s:?}");
        assert!(s.message.as_deref().is_some_and(|m| m.contains("robot stopped")));
        let ended = w.finish().unwrap().unwrap();
        assert_eq!((ended.episodes, ended.stored.is_none()), (0, true), "nothing stored without a writer");
    }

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
        let mut m = grid_monitor("edge-icp", b, icp, vec![0, 1, 2]);
        m.apply(MonitorAction::TogglePause).unwrap();
        m.tick().unwrap();
        assert_eq!(m.snapshot().actions, 0, "paused: nothing moves");
        m.apply(MonitorAction::Step).unwrap();
        // The first step places the object, the approach reaches it (its moves not counted), and
        // the explorer takes its first action.
        let placed = m.snapshot().actions;
        assert_eq!(placed, 1);
        m.apply(MonitorAction::Step).unwrap();
        assert_eq!(m.snapshot().actions, placed + 1, "each later step is one action");
        // The stop holds the robot whatever else is pressed, until released.
        m.apply(MonitorAction::TogglePause).unwrap();
        m.apply(MonitorAction::EmergencyStop).unwrap();
        m.apply(MonitorAction::Step).unwrap();
        m.apply(MonitorAction::TogglePause).unwrap();
        m.tick().unwrap();
        let v = m.snapshot();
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
        let b = Batch {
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
        assert!(m.snapshot().title.starts_with("replay of episode 0"));
        for _ in 0..m.finished[0].actions + 1 {
            m.apply(MonitorAction::Step).unwrap();
        }
        let Scene::Grid(shown) = m.snapshot().scene else { panic!("a grid") };
        let text: String = shown
            .cells
            .iter()
            .map(|c| match c {
                Cell::Unexplored => '?',
                Cell::Free => '.',
                Cell::Contact => '#',
            })
            .collect();
        assert_eq!(text, m.finished[0].grid);
        m.apply(MonitorAction::Back).unwrap();
        assert!(m.done());
    }

    #[test]
    fn a_recorded_episode_replays_its_stored_grids_and_finger() {
        use crate::tactile::trials::RecordedStep;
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
        let undecided = Box::new(crate::tactile::discriminator::Undecided { objects: 2 });
        let course = Box::new(GridCourse::new(batch, undecided));
        let mut m = Monitor::replaying("tandem", course, vec![record]).unwrap();
        assert!(m.snapshot().title.starts_with("recorded replay of episode 0"));
        m.apply(MonitorAction::TogglePause).unwrap();
        for (k, shown) in grids.iter().enumerate() {
            m.apply(MonitorAction::Step).unwrap();
            let v = m.snapshot();
            let Scene::Grid(g) = v.scene else { panic!("a grid") };
            assert_eq!(g.finger, Some((3, k.min(4))), "step {k}");
            assert_eq!(g.explored, shown.explored());
            assert_eq!(v.truth, Some(1));
        }
        let v = m.snapshot();
        let Scene::Grid(g) = v.scene else { panic!("a grid") };
        assert_eq!(g.cells[4 * g.side + 4], Cell::Contact);
        assert_eq!(v.actions, 2);
        m.apply(MonitorAction::Step).unwrap();
        assert!(m.snapshot().message.unwrap().contains("done"));
        m.apply(MonitorAction::Back).unwrap();
        assert!(m.done(), "nothing is left to run");
    }
}
