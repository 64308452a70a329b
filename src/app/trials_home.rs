//! The trials home in the console: a new run's settings chosen with the arrows, the run started
//! as a background job (the default discriminator trained first on a fresh install) or watched
//! live in the monitor, and the stored runs with their paper-style table. The work itself is
//! `tactile::setup`'s, as on the command line; this keeps the screen's state.

use super::Action;
use crate::jobs::Job;
use crate::tactile::geotact;
use crate::tactile::monitor::{Ended, Monitor};
use crate::tactile::runs::{self, RunMeta, RunStatus};
use crate::tactile::setup::{self, Finished, RunRequest, Start};
use crate::tactile::tandem::trials::METHODS;
use crate::tactile::task::Task;
use crate::tactile::trials::{DiscriminatorKind, Method, Row};
use crate::worker::Worker;
use orthotact_screens::KeyHint;
use orthotact_screens::trials_home::{JobLine, ResultRow, SettingRow, StoredRun, TrialsFocus, TrialsHomeView};
use std::path::{Path, PathBuf};

/// The preparation of a watched GEOTACT run. Settling cannot stop half-way: a cancel keeps the
/// run from opening, and the console does not wait for it when it closes.
const SETTLING: &str = "settling the bed";

/// Episodes per run offered; the paper ran 1000.
/// The episodes setting's steps; any count up to [`MAX_EPISODES`] can be typed.
pub const EPISODES: [usize; 6] = [1, 10, 100, 200, 500, 1000];
pub const MAX_EPISODES: usize = 100_000;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Setting {
    Task,
    Method,
    Noise,
    Bed,
    Episodes,
    Seed,
    Discriminator,
    Policy,
}

impl Setting {
    fn label(self) -> String {
        format!("{self:?}").to_lowercase()
    }
}

const SETTINGS: [Setting; 8] = [
    Setting::Task,
    Setting::Method,
    Setting::Noise,
    Setting::Bed,
    Setting::Episodes,
    Setting::Seed,
    Setting::Discriminator,
    Setting::Policy,
];

/// The work in the background.
enum Work {
    /// What a run needs before it opens (the default CNN trained, GEOTACT's bed settled); then
    /// that run starts.
    Prepare {
        title: &'static str,
        job: Job<f64>,
        then: Start,
        watch: bool,
    },
    Run(Job<Finished>),
}

impl Work {
    fn job_line(&self) -> JobLine {
        let (title, (fraction, what), left) = match self {
            Work::Prepare { title, job, .. } => (*title, job.progress(), job.left()),
            Work::Run(job) => ("run", job.progress(), job.left()),
        };
        JobLine {
            title: title.into(),
            fraction,
            what: what.to_owned(),
            left: left.map(|d| format!("about {} left", crate::jobs::human(d))),
        }
    }

    fn cancel(&self) {
        match self {
            Work::Prepare { job, .. } => job.cancel(),
            Work::Run(job) => job.cancel(),
        }
    }

    fn wait(&mut self) {
        match self {
            Work::Prepare { job, .. } => job.wait(),
            Work::Run(job) => job.wait(),
        }
    }
}

pub struct TrialsHome {
    data_dir: PathBuf,
    pub focus: TrialsFocus,
    setting: usize,
    task: usize,
    method: usize,
    noise: usize,
    /// GEOTACT's bed: `geotact::BEDS[bed]`.
    bed: usize,
    /// The run's episodes, stepped through [`EPISODES`] or typed.
    episodes: usize,
    /// Digits typed into the episodes setting since it was last stepped or left.
    typed: Option<String>,
    seed: u64,
    /// 0: the task's default discriminator; k: `task_models()[k - 1]`.
    discriminator: usize,
    policy: usize,
    /// Stored discriminator files with the task each judges.
    models: Vec<(PathBuf, Task)>,
    /// Stored checkpoints with their task, and for GEOTACT the method (variant) each trains.
    checkpoints: Vec<(PathBuf, Task, Option<&'static str>)>,
    runs: Vec<(PathBuf, RunMeta, usize)>,
    /// The stored run the monitor replays, if it replays one.
    replaying: Option<PathBuf>,
    selected_run: usize,
    results: Vec<Row>,
    work: Option<Work>,
    /// The run being watched live, when one is.
    pub monitor: Option<Worker<Monitor>>,
    message: Option<String>,
    /// Episodes a background run has side by side.
    pub parallel: usize,
    /// The default discriminator's training budget (tests make it small).
    pub first_use: setup::FirstUseBudget,
}

impl TrialsHome {
    pub fn open(data_dir: &Path) -> TrialsHome {
        let pick = |want: &str| METHODS.iter().position(|m| m.name == want).unwrap_or(0);
        let mut t = TrialsHome {
            data_dir: data_dir.to_path_buf(),
            focus: TrialsFocus::Settings,
            setting: 1,
            task: 0,
            method: pick(RunRequest::default().method.as_str()),
            noise: 1,
            bed: 0,
            episodes: 100,
            typed: None,
            seed: RunRequest::default().seed,
            discriminator: 0,
            policy: 0,
            models: Vec::new(),
            checkpoints: Vec::new(),
            runs: Vec::new(),
            replaying: None,
            selected_run: 0,
            results: Vec::new(),
            work: None,
            monitor: None,
            message: None,
            parallel: 32,
            first_use: setup::FirstUseBudget::default(),
        };
        t.message = t.refresh();
        t
    }

    /// Reads the stored runs, models and checkpoints again; says what could not be read.
    pub fn refresh(&mut self) -> Option<String> {
        self.models = files_in(&setup::models_dir(&self.data_dir), |p| p.extension().is_some_and(|e| e == "json"))
            .into_iter()
            .filter_map(|p| setup::model_task(&p).map(|task| (p, task)))
            .collect();
        self.checkpoints = Task::ALL
            .into_iter()
            .flat_map(|task| {
                let dir = crate::tactile::cotrain::default_dir(&self.data_dir, task, "");
                files_in(&dir, |p| p.join("checkpoint.json").exists()).into_iter().map(move |p| {
                    let variant = (task == Task::Geotact).then(|| geotact_variant(&p)).flatten();
                    (p, task, variant)
                })
            })
            .collect();
        self.discriminator = self.discriminator.min(self.task_models().len());
        self.policy = self.policy.min(self.task_checkpoints().len().saturating_sub(1));
        let listed = runs::list(&self.data_dir);
        let (list, unreadable) = match listed {
            Ok(l) => (l.runs, l.unreadable),
            Err(e) => return Some(format!("cannot list the runs: {e:#}")),
        };
        // Newest first: the run just made is on top. The selection stays on the run it was on
        // (a run finishing in the background must not move it).
        let selected = self.runs.get(self.selected_run).map(|(d, _, _)| d.clone());
        self.runs = list.into_iter().rev().collect();
        self.selected_run = selected
            .and_then(|d| self.runs.iter().position(|(r, _, _)| *r == d))
            .unwrap_or(self.selected_run)
            .min(self.runs.len().saturating_sub(1));
        let dirs: Vec<PathBuf> = self.runs.iter().map(|(d, _, _)| d.clone()).collect();
        match runs::table(&dirs) {
            Ok((rows, warnings)) => {
                self.results = rows;
                let skipped = unreadable.iter().map(|(d, why)| format!("{}: skipped: {why}", d.display()));
                warnings.into_iter().chain(skipped).next()
            }
            Err(e) => Some(format!("cannot read the runs: {e:#}")),
        }
    }

    fn task(&self) -> Task {
        Task::ALL[self.task]
    }

    /// The stored co-training checkpoints of the chosen task.
    /// GEOTACT's only for the chosen method, since a policy is of one variant.
    fn task_checkpoints(&self) -> Vec<&PathBuf> {
        let method = self.methods().get(self.method).map(|m| m.name);
        self.checkpoints
            .iter()
            .filter(|(_, t, variant)| *t == self.task() && (!self.geotact() || *variant == method))
            .map(|(p, _, _)| p)
            .collect()
    }

    /// The stored discriminators that judge the chosen task's episodes.
    fn task_models(&self) -> Vec<&PathBuf> {
        self.models.iter().filter(|(_, t)| *t == self.task()).map(|(p, _)| p).collect()
    }

    fn methods(&self) -> Vec<Method> {
        self.task().methods()
    }

    fn chosen_method(&self) -> Method {
        let methods = self.methods();
        methods[self.method.min(methods.len() - 1)]
    }

    fn chosen_noise(&self) -> f64 {
        // The index is kept across tasks with fewer levels (GEOTACT has one), so a return finds it.
        let noises = self.task().noises();
        noises[self.noise.min(noises.len() - 1)]
    }

    fn geotact(&self) -> bool {
        self.task() == Task::Geotact
    }

    /// Whether the chosen method reads a setting.
    fn uses(&self, s: Setting) -> bool {
        let m = self.chosen_method();
        match s {
            Setting::Discriminator => matches!(m.discriminator, DiscriminatorKind::Cnn | DiscriminatorKind::PointNet),
            Setting::Policy => m.explorer == "ppo",
            Setting::Noise => !self.geotact(),
            Setting::Bed => self.geotact(),
            _ => true,
        }
    }

    /// The new run the settings describe.
    pub fn request(&self) -> RunRequest {
        let m = self.chosen_method();
        let policy =
            if self.uses(Setting::Policy) { self.task_checkpoints().get(self.policy).copied().cloned() } else { None };
        let discriminator = match self.discriminator {
            k if k > 0 && self.uses(Setting::Discriminator) => self.task_models().get(k - 1).copied().cloned(),
            _ => None,
        };
        RunRequest {
            task: self.task(),
            method: m.name.into(),
            noise: self.chosen_noise(),
            episodes: self.episodes,
            seed: self.seed,
            discriminator,
            policy,
            objects: None,
            bed: self.geotact().then(|| geotact::BEDS[self.bed].into()),
        }
    }

    pub fn busy(&self) -> bool {
        self.work.is_some()
    }

    /// Handles an action of the home (not of the monitor); true when the operator leaves.
    pub fn update(&mut self, action: Action) -> bool {
        // Typing a count ends with any key that means something here.
        self.typed = None;
        match action {
            a if a.moves_in_list() => {
                let (at, len) = match self.focus {
                    TrialsFocus::Settings => (&mut self.setting, SETTINGS.len()),
                    TrialsFocus::Runs => (&mut self.selected_run, self.runs.len()),
                };
                *at = super::moved(*at, len, &a).unwrap_or(*at);
            }
            Action::NextPanel | Action::PreviousPanel => {
                self.focus = match self.focus {
                    TrialsFocus::Settings if !self.runs.is_empty() => TrialsFocus::Runs,
                    _ => TrialsFocus::Settings,
                }
            }
            Action::PreviousValue | Action::NextValue if self.focus == TrialsFocus::Settings => {
                self.change(if action == Action::NextValue { 1 } else { -1 })
            }
            Action::RunTrials | Action::WatchTrials => {
                let watch = action == Action::WatchTrials;
                match self.focus {
                    TrialsFocus::Settings => self.start(Start::New(self.request()), watch),
                    TrialsFocus::Runs => match self.runs.get(self.selected_run) {
                        Some((dir, meta, _)) if meta.status == RunStatus::Stopped => {
                            self.start(Start::Resume(dir.clone()), watch)
                        }
                        // A completed run (or one imported from a robot's logs) is replayed.
                        Some((dir, _, n)) if *n > 0 => self.replay(dir.clone()),
                        Some((_, meta, _)) => {
                            self.message =
                                Some(format!("run {} is {} with no stored episode", meta.id, meta.status.name()))
                        }
                        None => {}
                    },
                }
            }
            // The stop on a screen without a robot: the simulated run stops, its episodes kept.
            Action::Cancel | Action::Engine(crate::engine::EngineAction::EmergencyStop) => match &self.work {
                Some(w) => {
                    w.cancel();
                    self.message = Some(
                        "stopping at the next episode's end: the finished ones are kept, those under way run again on resume"
                            .into(),
                    );
                }
                None => self.message = Some("nothing is running".into()),
            },
            Action::Refresh => self.message = self.refresh(),
            Action::Back if self.busy() => {
                self.message = Some("a run is going: c stops it (its episodes are kept), then esc".into())
            }
            Action::Back => return true,
            _ => {}
        }
        false
    }

    fn change(&mut self, step: i64) {
        let cycle = |at: usize, len: usize| (at as i64 + step).rem_euclid(len.max(1) as i64) as usize;
        let setting = SETTINGS[self.setting];
        if !self.uses(setting) {
            // A greyed row keeps its value for the task or method that reads it.
            self.message = Some(format!("{} does not use the {}", self.chosen_method().name, setting.label()));
            return;
        }
        match setting {
            Setting::Task => {
                // Each task has its own methods: the same one where both have it, else the first.
                let name = self.chosen_method().name;
                self.task = cycle(self.task, Task::ALL.len());
                // The other task's models do not judge this one's episodes, nor its policies drive them.
                self.discriminator = 0;
                self.policy = 0;
                self.method = self.methods().iter().position(|m| m.name == name).unwrap_or(0);
            }
            Setting::Method => {
                self.method = cycle(self.method.min(self.methods().len() - 1), self.methods().len());
                // GEOTACT's policies are per method.
                self.policy = self.policy.min(self.task_checkpoints().len().saturating_sub(1));
            }
            Setting::Noise => self.noise = cycle(self.noise, self.task().noises().len()),
            Setting::Bed => self.bed = cycle(self.bed, geotact::BEDS.len()),
            Setting::Episodes => {
                // The next step up or down from whatever was typed.
                let n = self.episodes;
                let next =
                    if step > 0 { EPISODES.iter().find(|e| **e > n) } else { EPISODES.iter().rev().find(|e| **e < n) };
                self.episodes = next.copied().unwrap_or(n);
                self.typed = None;
            }
            Setting::Seed => self.seed = self.seed.saturating_add_signed(step),
            Setting::Discriminator => self.discriminator = cycle(self.discriminator, self.task_models().len() + 1),
            Setting::Policy => self.policy = cycle(self.policy, self.task_checkpoints().len()),
        }
    }

    fn start(&mut self, start: Start, watch: bool) {
        if self.busy() || self.monitor.is_some() {
            self.message = Some("a run is already going: c stops it".into());
            return;
        }
        if let Start::New(r) = &start
            && let Err(e) = setup::check(r)
        {
            self.message = Some(format!("{e:#}"));
            return;
        }
        if watch && let Err(e) = setup::check_watch(&start) {
            self.message = Some(format!("{e:#}"));
            return;
        }
        // The monitor opens on this thread (then steps on its worker): a bed not settled yet is
        // settled first, in the background (the paper bed takes minutes), and kept for later runs.
        if watch
            && let Start::New(r) = &start
            && r.task == Task::Geotact
        {
            let (request, data) = (r.clone(), self.data_dir.clone());
            let bed = r.bed.clone().unwrap_or_else(|| geotact::DEFAULT_BED.into());
            self.message = Some(format!("preparing the {bed} bed (settled once, then kept), then the run opens"));
            let job = Job::start(SETTLING, move |p| {
                p.report(0.0, format!("the {bed} bed: grains poured and settling, the force filter calibrated"));
                let threshold = crate::tactile::geotact::setup::prepare_bed(&request, &data)?;
                p.stop_if_cancelled()?;
                Ok(threshold)
            });
            self.work = Some(Work::Prepare { title: SETTLING, job, then: start, watch });
            return;
        }
        match setup::needs_first_use(&start, &self.data_dir) {
            Ok(Some(first)) => {
                let budget = self.first_use.clone();
                self.message = Some(format!(
                    "no discriminator yet: training the default {} once, then the run starts",
                    first.network()
                ));
                let job = Job::start("training the first discriminator", move |p| {
                    setup::train_first_use(&first, None, budget, p)
                });
                self.work = Some(Work::Prepare { title: "training the first discriminator", job, then: start, watch });
            }
            Ok(None) => self.launch(start, watch),
            Err(e) => self.message = Some(format!("{e:#}")),
        }
    }

    /// Starts the run: in the monitor (on its worker thread, one episode at a time) or as a job.
    /// A stored run's episodes in the monitor: the experimenter picks one and replays it.
    fn replay(&mut self, dir: PathBuf) {
        if self.busy() || self.monitor.is_some() {
            self.message = Some("a run is going: c stops it (its episodes are kept), then replay".into());
            return;
        }
        let (run, data) = (dir.clone(), self.data_dir.clone());
        match super::trials::start_worker(move || setup::open_replay(&run, &data, None)) {
            Ok(worker) => {
                self.message = Some(format!("replaying {}: ↑/↓ picks an episode", dir.display()));
                self.replaying = Some(dir);
                self.monitor = Some(worker);
            }
            Err(e) => self.message = Some(format!("cannot replay the run: {e:#}")),
        }
    }

    /// The replay under way, opened again on a worker that steps only when asked: a snapshot of
    /// the screen is then the same every run.
    #[cfg(test)]
    pub fn hold_replay(&mut self) {
        let (Some(run), data) = (self.replaying.clone(), self.data_dir.clone()) else { return };
        self.monitor = Some(Worker::spawn("monitor", move || setup::open_replay(&run, &data, None), None).unwrap());
    }

    /// Whether the stored run chosen is stopped (Enter resumes it) rather than replayed.
    pub fn chosen_run_resumes(&self) -> bool {
        self.runs.get(self.selected_run).is_some_and(|(_, meta, _)| meta.status == RunStatus::Stopped)
    }

    fn launch(&mut self, start: Start, watch: bool) {
        if watch {
            let data = self.data_dir.clone();
            match super::trials::start_worker(move || setup::open(start, &data, 1)?.into_monitor()) {
                Ok(worker) => {
                    let id = worker.snapshot().run.clone().unwrap_or_default();
                    self.message = Some(format!("watching run {id}"));
                    self.monitor = Some(worker);
                }
                Err(e) => self.message = Some(format!("cannot start the run: {e:#}")),
            }
            return;
        }
        let (data, parallel) = (self.data_dir.clone(), self.parallel);
        let job = Job::start("trials", move |p| setup::open(start, &data, parallel)?.run(p));
        self.message = Some("run started: its episodes are stored as they end".into());
        self.work = Some(Work::Run(job));
    }

    /// Between frames: the job's notes and end, and the monitor's failure if it failed.
    pub fn tick(&mut self) {
        if let Some(e) = self.monitor.as_ref().and_then(Worker::error) {
            self.monitor_failed(anyhow::anyhow!(e));
        }
        let (ended, notes) = match &mut self.work {
            Some(Work::Prepare { job, .. }) => (job.poll().map(|r| r.map(|_| None)), job.take_notes()),
            Some(Work::Run(job)) => (job.poll().map(|r| r.map(Some)), job.take_notes()),
            None => (None, Vec::new()),
        };
        // A note (the run's folder, the CNN's held-out accuracy) stays until the next one.
        if let Some(note) = notes.into_iter().last() {
            self.message = Some(note);
        }
        let Some(result) = ended else { return };
        let work = self.work.take();
        self.refresh();
        match (result, work) {
            (Ok(None), Some(Work::Prepare { then, watch, .. })) => self.launch(then, watch),
            // The message names the run; the selection stays where the experimenter left it.
            (Ok(Some(f)), _) => self.message = Some(finished_message(&f)),
            (Ok(None), _) => {}
            (Err(e), _) => self.message = Some(format!("the run failed: {e:#}")),
        }
    }

    /// The monitor's run failed: stored as it is, and the error said with where it is.
    fn monitor_failed(&mut self, e: anyhow::Error) {
        self.close_monitor();
        let stored = self.message.take().map(|m| format!(" ({m})")).unwrap_or_default();
        self.message = Some(format!("the run failed: {e:#}{stored}"));
    }

    /// An action while the monitor shows: its keys, and quit, which returns to the home.
    pub fn update_monitor(&mut self, action: Action) {
        let Some(m) = &self.monitor else { return };
        match super::trials::monitor_action_of(action) {
            Some(Some(a)) => m.send(a),
            Some(None) => self.close_monitor(),
            None => {}
        }
    }

    /// Ends the watched run (completed, or stopped and resumable) and returns to the home.
    pub fn close_monitor(&mut self) {
        let Some(worker) = self.monitor.take() else { return };
        match worker.finish().and_then(|ended| ended) {
            Ok(Ended { episodes, stored: Some((dir, status)) }) => {
                self.message = Some(format!(
                    "{} stored in {}{}",
                    crate::text::count(episodes, "episode", "episodes"),
                    dir.display(),
                    if status == RunStatus::Stopped {
                        "; select it in the stored runs and Enter resumes it"
                    } else {
                        ""
                    }
                ))
            }
            Ok(Ended { stored: None, .. }) => {}
            Err(e) => self.message = Some(format!("storing the run failed: {e:#}")),
        }
        self.refresh();
        // A replayed run keeps its place; a new run is stored first in the list.
        let replayed = self.replaying.take();
        self.selected_run = replayed.and_then(|d| self.runs.iter().position(|(dir, _, _)| *dir == d)).unwrap_or(0);
    }

    fn setting_is(&self, setting: Setting) -> bool {
        self.focus == TrialsFocus::Settings && self.monitor.is_none() && SETTINGS.get(self.setting) == Some(&setting)
    }

    /// A key the keymap leaves alone: on the episodes setting, digits type its count and
    /// Backspace takes the last one back.
    pub fn type_key(&mut self, key: crossterm::event::KeyEvent) {
        use crossterm::event::KeyCode;
        if !self.setting_is(Setting::Episodes) {
            return;
        }
        let typed = self.typed.get_or_insert_with(String::new);
        match key.code {
            KeyCode::Char(d @ '0'..='9') if !(typed.is_empty() && d == '0') && typed.len() < 6 => typed.push(d),
            KeyCode::Backspace => {
                typed.pop();
            }
            _ => return,
        }
        if let Ok(n) = typed.parse::<usize>() {
            self.episodes = n.clamp(1, MAX_EPISODES);
        }
    }

    /// The console is closing: a run in the background stops after its episodes under way
    /// (everything stored), a watched one is stored as it is.
    pub fn shut_down(&mut self) {
        // Taken, not ticked: a first discriminator finishing now must not start its run.
        if let Some(mut work) = self.work.take() {
            work.cancel();
            // A bed being settled is left to the process's end (its cache file is written
            // whole or not at all); everything else stops at its next step.
            if !matches!(work, Work::Prepare { title: SETTLING, .. }) {
                work.wait();
            }
        }
        self.close_monitor();
    }

    /// Blocks until the background work has ended and its next step started (tests drive time
    /// so).
    #[cfg(test)]
    pub fn wait(&mut self) {
        while let Some(w) = &mut self.work {
            w.wait();
            self.tick();
        }
    }

    pub fn view(&self, help: Vec<KeyHint>) -> TrialsHomeView {
        let m = self.chosen_method();
        let file_name =
            |p: &PathBuf| p.file_name().map_or_else(|| p.display().to_string(), |n| n.to_string_lossy().into());
        let discriminator = match (m.discriminator, self.discriminator) {
            (DiscriminatorKind::Lift, _) => "none: the lift".into(),
            (DiscriminatorKind::Icp, _) => "icp".into(),
            (DiscriminatorKind::None, _) => "none".into(),
            (_, _) if self.uses(Setting::Policy) && self.discriminator == 0 => "checkpoint's".into(),
            (DiscriminatorKind::PointNet, 0) if setup::default_pointnet(&self.data_dir).exists() => {
                "pointnet-small".into()
            }
            (DiscriminatorKind::PointNet, 0) => "pointnet-small (first use)".into(),
            (_, 0) if setup::default_discriminator(&self.data_dir).exists() => "cnn-small".into(),
            (_, 0) => "cnn-small (first use)".into(),
            (_, k) => self.task_models().get(k - 1).map(|p| file_name(p)).unwrap_or_default(),
        };
        let policy = if !self.uses(Setting::Policy) {
            "—".into()
        } else {
            self.task_checkpoints().get(self.policy).map(|p| file_name(p)).unwrap_or_else(|| "(none yet)".into())
        };
        let noise = crate::tactile::trials::noise_text;
        let values = [
            self.task().name().to_owned(),
            m.name.to_owned(),
            if self.geotact() { "—".into() } else { noise(self.chosen_noise()) },
            if self.geotact() { geotact::BEDS[self.bed].into() } else { "—".into() },
            match &self.typed {
                Some(t) if self.setting_is(Setting::Episodes) => format!("{t}▏"),
                _ => self.episodes.to_string(),
            },
            self.seed.to_string(),
            discriminator,
            policy,
        ];
        let settings = SETTINGS
            .iter()
            .zip(values)
            .map(|(s, value)| SettingRow { label: s.label(), value, unused: !self.uses(*s) })
            .collect();
        TrialsHomeView {
            title: "Trials · identification and retrieval by touch".into(),
            settings,
            selected_setting: self.setting,
            about: self.about(),
            runs: self
                .runs
                .iter()
                .map(|(_, meta, n)| StoredRun {
                    id: meta.id.clone(),
                    status: meta.status.name().into(),
                    method: task_method(meta.task, &meta.method),
                    discriminator: meta.discriminator_label(),
                    noise: meta.noise_label(),
                    episodes: format!("{n}/{}", meta.episodes),
                })
                .collect(),
            selected_run: self.selected_run,
            results: self
                .results
                .iter()
                .map(|r| ResultRow {
                    method: task_method(r.task, &r.method),
                    discriminator: r.discriminator.clone(),
                    noise: r.noise_label(),
                    episodes: r.episodes.to_string(),
                    actions: (format!("{:.0}", r.actions.0), format!("{:.0}", r.actions.1)),
                    success: format!("{:.2}", r.success),
                    // Beside the paper's figure, how far a run of few episodes can be from it.
                    interval: crate::tactile::trials::interval(r.success, r.episodes),
                    paper: r.paper.map_or(("—".into(), "—".into()), |(a, s)| {
                        // The 3D paper gives success without actions for most methods.
                        (if a.is_nan() { "—".into() } else { format!("{a:.0}") }, format!("{s:.2}"))
                    }),
                })
                .collect(),
            focus: self.focus,
            job: self.work.as_ref().map(Work::job_line),
            data_dir: runs::runs_dir(&self.data_dir).display().to_string(),
            message: self.message.clone(),
            help,
        }
    }

    /// The selected setting's value in full.
    fn about(&self) -> String {
        if self.focus == TrialsFocus::Runs {
            return match self.runs.get(self.selected_run) {
                Some((dir, meta, n)) => format!(
                    "{} · {} · seed {} · {n} of {} episodes · {}\n{}\n{}",
                    meta.id,
                    meta.status.name(),
                    meta.seed,
                    meta.episodes,
                    crate::clock::readable_stamp(&meta.started_at),
                    meta.discriminator.description,
                    dir.display()
                ),
                None => String::new(),
            };
        }
        let m = self.chosen_method();
        match SETTINGS[self.setting] {
            Setting::Task => self.task().trial().about().into(),
            Setting::Method => self.task().trial().about_method(m.name).into(),
            Setting::Noise => self.task().trial().about_noise().into(),
            Setting::Bed if !self.geotact() => "Only GEOTACT's retrieval has a granular bed.".into(),
            Setting::Bed => match geotact::BEDS[self.bed] {
                "paper" => "paper: the thesis's bed, 4000 grains of 14 mm (slower than real time here); settled \
                            once per seed, in the background, then kept."
                    .into(),
                "tabletop" => {
                    "tabletop: no grains, the object on the bin's floor (the curriculum's first stage).".into()
                }
                _ => "cpu: the same bin and depth in 1372 grains of 20 mm, faster than real time on one core; \
                      settled once per seed, then kept."
                    .into(),
            },
            Setting::Episodes => {
                "Episodes of the run: ← → step through 1, 10, 100, 200, 500 and 1000, or type a number; the paper's \
                 table has 1000 per method and noise."
                    .into()
            }
            Setting::Seed => "Episode i is fixed by the seed and i: the same objects, poses and noise for every \
                              method of one seed."
                .into(),
            Setting::Discriminator => match self.discriminator {
                _ if m.discriminator == DiscriminatorKind::Lift => {
                    "Nothing judges: an episode succeeds when its grasp lifts the object.".into()
                }
                _ if m.discriminator == DiscriminatorKind::Icp => {
                    format!("{} judges with ICP, matching the contact points to each object's outline: no CNN.", m.name)
                }
                _ if !self.uses(Setting::Discriminator) => format!("{}'s agent names the object itself.", m.name),
                0 if m.discriminator == DiscriminatorKind::PointNet => format!(
                    "The default PointNet++, {}; a fresh install trains it once with progress.",
                    setup::default_pointnet(&self.data_dir).display()
                ),
                0 => format!(
                    "The default CNN, {}; a fresh install trains it once with progress \
                     (`orthotact trials train-discriminator` trains a better one).",
                    setup::default_discriminator(&self.data_dir).display()
                ),
                k => self.task_models().get(k - 1).map(|p| p.display().to_string()).unwrap_or_default(),
            },
            Setting::Policy if !self.uses(Setting::Policy) => format!("{} does not use a learnt policy.", m.name),
            Setting::Policy => match self.task_checkpoints().get(self.policy) {
                Some(p) if self.geotact() => format!("the policy's checkpoint {}", p.display()),
                Some(p) => format!("the co-training checkpoint {}", p.display()),
                None if self.geotact() => format!(
                    "No {} policy yet: `orthotact trials train-geotact --variant {}` makes one.",
                    m.name, m.name
                ),
                None if self.task() == Task::Tandem3d => {
                    "No co-training checkpoint yet: `orthotact trials train-tandem --task tandem3d` makes one.".into()
                }
                None => "No co-training checkpoint yet: `orthotact trials train-tandem` makes one.".into(),
            },
        }
    }
}

impl super::screen::Screen for TrialsHome {
    fn mode(&self) -> super::Mode {
        if self.monitor.is_some() { super::Mode::Trials } else { super::Mode::TrialsHome }
    }

    fn update(&mut self, action: Action, _: &super::screen::Ctx) -> super::screen::Transition {
        use super::screen::Transition;
        if self.monitor.is_some() {
            // The monitor's quit returns to the trials home, with the run stored.
            self.update_monitor(action);
            return Transition::Stay;
        }
        if action == Action::Quit {
            return Transition::Quit;
        }
        if TrialsHome::update(self, action) { Transition::back() } else { Transition::Stay }
    }

    fn tick(&mut self) {
        TrialsHome::tick(self)
    }

    fn unmapped_key(&mut self, key: crossterm::event::KeyEvent) -> Vec<Action> {
        self.type_key(key);
        Vec::new()
    }

    fn draw(&self, frame: &mut ratatui::Frame, area: ratatui::layout::Rect, app: &super::App) {
        match self.monitor.as_ref() {
            Some(m) => {
                let snapshot = m.snapshot();
                let help = super::trials::help(&app.keymap, &snapshot, "back to trials");
                orthotact_screens::trials::draw(frame, area, &super::trials::trials_view(&snapshot, help))
            }
            None => orthotact_screens::trials_home::draw(frame, area, &self.view(super::views::trials_help(app, self))),
        }
    }

    fn shut_down(&mut self, _: super::screen::ShutDown) {
        TrialsHome::shut_down(self)
    }

    fn as_any(&self) -> &dyn std::any::Any {
        self
    }

    fn as_any_mut(&mut self) -> &mut dyn std::any::Any {
        self
    }
}

fn finished_message(f: &Finished) -> String {
    let r = &f.row;
    let what = match f.status {
        RunStatus::Completed => "run complete",
        _ => "run stopped (Enter on it in the stored runs resumes it)",
    };
    format!(
        "{what}: {}, success {:.2}, {:.0} ± {:.0} actions; stored in {}",
        crate::text::count(r.episodes, "episode", "episodes"),
        r.success,
        r.actions.0,
        r.actions.1,
        f.dir.display()
    )
}

/// The method a stored GEOTACT policy trains (none when its header cannot be read).
fn geotact_variant(dir: &Path) -> Option<&'static str> {
    use crate::tactile::geotact::policy::{Checkpoint, FORMAT};
    crate::intent::store::load_header(&dir.join("checkpoint.json"), FORMAT, |c: &Checkpoint| &c.format)
        .ok()
        .map(|c: Checkpoint| c.variant())
}

/// Entries of `dir` that `keep` accepts, sorted; none when it does not exist.
fn files_in(dir: &Path, keep: impl Fn(&Path) -> bool) -> Vec<PathBuf> {
    let mut found: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|rd| rd.flatten().map(|e| e.path()).filter(|p| keep(p)).collect())
        .unwrap_or_default();
    found.sort();
    found
}

/// A stored run's or row's method, with its task when it is not TANDEM's.
fn task_method(task: Task, method: &str) -> String {
    if task == Task::Tandem { method.to_owned() } else { format!("{method} ({task})") }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn choosing_tandem3d_offers_its_methods_noises_and_pointnet() {
        let dir = tempfile::tempdir().unwrap();
        let mut t = TrialsHome::open(dir.path());
        // From edge-follower to tandem3d: the same method where both tasks have it, its noise levels.
        t.setting = 0;
        t.update(Action::NextValue);
        let r = t.request();
        assert_eq!((r.task, r.method.as_str()), (Task::Tandem3d, "edge-follower"));
        t.setting = 1;
        t.update(Action::NextValue);
        assert_eq!(t.request().method, "edge-icp", "the 3D methods cycle, in the thesis's order");
        for _ in 0..4 {
            t.update(Action::NextValue);
        }
        assert_eq!(t.request().method, "random-walk", "round to the first");
        t.update(Action::NextValue);
        assert_eq!(t.request().method, "not-go-back");
        t.setting = 2;
        let mut noises = vec![t.request().noise];
        for _ in 0..2 {
            t.update(Action::NextValue);
            noises.push(t.request().noise);
        }
        noises.sort_by(f64::total_cmp);
        assert_eq!(noises, [0.0, 0.00025, 0.001], "the thesis's two 3D settings and none");
        let view = t.view(Vec::new());
        let value = |label: &str| view.settings.iter().find(|s| s.label == label).unwrap().value.clone();
        assert_eq!(value("discriminator"), "pointnet-small (first use)");
        for m in Task::Tandem3d.methods() {
            assert!(Task::Tandem3d.trial().about_method(m.name).starts_with(m.name), "{} says what it does", m.name);
        }
        // Back to tandem: not-go-back is kept where both tasks have it.
        t.setting = 0;
        t.update(Action::PreviousValue);
        assert_eq!((t.request().task, t.request().method.as_str()), (Task::Tandem, "not-go-back"));
    }

    #[test]
    fn choosing_geotact_offers_its_methods_beds_and_policies_and_runs_and_watches_a_run() {
        let dir = tempfile::tempdir().unwrap();
        // A stored policy (as `trials train-geotact` names its folders) is offered to the learnt methods.
        // Stored policies (as `trials train-geotact` names their folders) are offered to their
        // own method only: one of each learnt variant.
        use geotact::policy::{Checkpoint, Stage, TrainConfig};
        let stored = |name: &str, stages: Vec<Stage>| {
            let dir = crate::tactile::cotrain::default_dir(dir.path(), Task::Geotact, name);
            std::fs::create_dir_all(&dir).unwrap();
            let config = TrainConfig { stages, ..TrainConfig::curriculum("cpu", 10, 10) };
            let head = Checkpoint::fresh(config, Vec::new(), None);
            std::fs::write(dir.join("checkpoint.json"), serde_json::to_string(&head).unwrap()).unwrap();
            dir
        };
        let stage = |bed: &str| Stage { bed: bed.into(), steps: 10 };
        stored("geotact-cpu-seed1", vec![stage("tabletop"), stage("cpu")]);
        let policy = stored("tabletop-only-cpu-seed1", vec![stage("tabletop")]);
        let mut t = TrialsHome::open(dir.path());
        t.parallel = 2;
        t.setting = 0;
        t.update(Action::PreviousValue);
        let r = t.request();
        assert_eq!(
            (r.task, r.method.as_str(), r.noise, r.bed.as_deref()),
            (Task::Geotact, "a2g", 0.0, Some("cpu")),
            "the first method, the one noise setting, the default bed"
        );
        let setting =
            |t: &TrialsHome, label: &str| t.view(Vec::new()).settings.into_iter().find(|s| s.label == label).unwrap();
        assert!(setting(&t, "noise").unused && !setting(&t, "bed").unused);
        assert_eq!(setting(&t, "discriminator").value, "none: the lift");
        assert!(t.about().contains("pentagram"), "{}", t.about());
        t.setting = 1;
        let mut methods = vec![t.request().method];
        for _ in 0..4 {
            t.update(Action::NextValue);
            methods.push(t.request().method);
        }
        assert_eq!(methods, geotact::trials::METHODS, "the thesis's five, in its order");
        t.update(Action::PreviousValue);
        assert_eq!((t.request().method.as_str(), t.request().policy), ("tabletop-only", Some(policy)));
        t.update(Action::NextValue);
        t.update(Action::NextValue);
        assert_eq!((t.request().method.as_str(), t.request().policy), ("a2g", None), "a heuristic reads no policy");
        t.setting = SETTINGS.iter().position(|s| *s == Setting::Bed).unwrap();
        let mut beds = Vec::new();
        for _ in 0..3 {
            t.update(Action::NextValue);
            beds.push(t.request().bed.unwrap());
        }
        assert_eq!(beds, ["paper", "tabletop", "cpu"]);
        t.update(Action::NextValue);
        t.update(Action::NextValue);
        assert!(t.about().starts_with("tabletop"), "{}", t.about());
        t.setting = SETTINGS.iter().position(|s| *s == Setting::Episodes).unwrap();
        // Typed: a leading zero is nothing, Backspace takes a digit back, a step goes on from it.
        let typed = |t: &mut TrialsHome, code| t.type_key(crossterm::event::KeyEvent::from(code));
        for c in ['0', '2', '5', '0'] {
            typed(&mut t, crossterm::event::KeyCode::Char(c));
        }
        assert_eq!(t.request().episodes, 250);
        assert!(setting(&t, "episodes").value.starts_with("250"), "{:?}", setting(&t, "episodes"));
        typed(&mut t, crossterm::event::KeyCode::Backspace);
        assert_eq!(t.request().episodes, 25);
        t.update(Action::PreviousValue);
        assert_eq!((t.request().episodes, setting(&t, "episodes").value.as_str()), (10, "10"));
        t.update(Action::PreviousValue);
        assert_eq!(t.request().episodes, 1);
        // In the background, to its end; then watched, the bed prepared first.
        t.update(Action::RunTrials);
        t.wait();
        assert!(t.message.as_deref().unwrap_or("").starts_with("run complete: 1 episode"), "{:?}", t.message);
        t.update(Action::WatchTrials);
        t.wait();
        assert!(t.monitor.is_some(), "{:?}", t.message);
        t.close_monitor();
        let listed = runs::list(dir.path()).unwrap().runs;
        assert_eq!(listed.len(), 2);
        assert!(
            listed.iter().all(|(_, m, _)| m.task == Task::Geotact && m.bed.as_deref() == Some("tabletop")),
            "{listed:?}"
        );
        // Back to TANDEM: its noise level is where it was, and no bed.
        t.setting = 0;
        t.update(Action::NextValue);
        let r = t.request();
        assert_eq!((r.task, r.noise, r.bed), (Task::Tandem, 0.005, None));
    }

    #[test]
    fn each_task_offers_only_the_discriminators_that_judge_it() {
        let dir = tempfile::tempdir().unwrap();
        let models = setup::models_dir(dir.path());
        std::fs::create_dir_all(&models).unwrap();
        std::fs::write(models.join("cnn-long.json"), r#"{"format": "orthotact-tandem-cnn"}"#).unwrap();
        std::fs::write(models.join("pointnet-long.json"), r#"{"format": "orthotact-tandem3d-pointnet"}"#).unwrap();
        std::fs::write(models.join("notes.json"), r#"{"what": "not a model"}"#).unwrap();
        let mut t = TrialsHome::open(dir.path());
        let discriminator = SETTINGS.iter().position(|s| *s == Setting::Discriminator).unwrap();
        let offered = |t: &mut TrialsHome| {
            t.setting = discriminator;
            let mut seen = Vec::new();
            for _ in 0..3 {
                t.update(Action::NextValue);
                seen.push(t.request().discriminator.map(|p| p.file_name().unwrap().to_string_lossy().into_owned()));
            }
            seen
        };
        // tandem's edge-follower: the CNN file and the default, never the PointNet++ or the notes.
        assert_eq!(offered(&mut t), [Some("cnn-long.json".into()), None, Some("cnn-long.json".into())]);
        t.setting = 0;
        t.update(Action::NextValue);
        assert_eq!(t.request().task, Task::Tandem3d);
        assert_eq!(t.request().discriminator, None, "a task change goes back to its default");
        assert_eq!(offered(&mut t), [Some("pointnet-long.json".into()), None, Some("pointnet-long.json".into())]);
    }

    /// A run stored meanwhile (a background run finishing) goes on top without moving the
    /// selection off the run the experimenter had chosen.
    #[test]
    fn the_chosen_run_stays_chosen_when_another_is_stored() {
        let dir = tempfile::tempdir().unwrap();
        let req = crate::tactile::tandem::recorded::ImportRequest {
            source: std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/real-trials"),
            method: "tandem".into(),
            objects: None,
            skip_bad: false,
        };
        let store = || {
            crate::tactile::tandem::recorded::import(&req, dir.path(), &crate::jobs::Progress::unwatched()).unwrap().dir
        };
        let first = store();
        store();
        let mut t = TrialsHome::open(dir.path());
        t.selected_run = t.runs.iter().position(|(d, _, _)| *d == first).unwrap();
        assert_eq!(t.selected_run, 1, "newest first");
        store();
        t.refresh();
        assert_eq!(t.runs.len(), 3);
        assert_eq!(t.runs[t.selected_run].0, first, "still the run chosen before");
    }
}
