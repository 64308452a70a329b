//! Headless mode: the same engine, driven by a script instead of a keyboard, reporting to a
//! JSON or text sink instead of a terminal.

mod report;
mod script;

pub use report::{RecordingReport, Report, ReportFormat};
pub use script::{Script, ScriptAction, ScriptStep};

use crate::clock::{SharedClock, VirtualClock, WallClock};
use crate::config::Library;
use crate::engine::drive::{ActionSource, Driven, Sink, drive};
use crate::engine::{Engine, EngineAction, EngineConfig};
use crate::protocol::{OperatorAction, Phase};
use crate::report::{ReportOptions, write_final_report};
use anyhow::Result;
use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;

/// How fast time runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Speed {
    /// Virtual clock, as fast as the machine goes.
    Max,
    /// Wall clock, `factor` × real time (1 = real time).
    Wall(f64),
}

impl std::str::FromStr for Speed {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "max" => Ok(Speed::Max),
            "realtime" => Ok(Speed::Wall(1.0)),
            other => other
                .trim_end_matches('x')
                .parse::<f64>()
                .ok()
                .filter(|f| *f > 0.0)
                .map(Speed::Wall)
                .ok_or_else(|| format!("`{other}` is not a speed: use max, realtime, or a factor such as 10x")),
        }
    }
}

pub struct HeadlessOptions {
    pub protocol: String,
    pub subject: String,
    pub devices: String,
    pub seed: u64,
    pub day: u32,
    pub script: Option<Script>,
    pub data_dir: PathBuf,
    pub speed: Speed,
    pub operator: String,
    /// Print a line per recording and per sync to stderr (used by crash tests and long runs).
    pub progress: bool,
    /// Samples per intent in the final report's t-SNE figure (0: none).
    pub tsne_per_intent: usize,
    /// SIGTERM, SIGINT or SIGHUP end the session as an abort does.
    pub interrupt: Option<crate::signals::Interrupt>,
}

impl Default for HeadlessOptions {
    fn default() -> Self {
        HeadlessOptions {
            protocol: String::new(),
            subject: String::new(),
            devices: "sim".into(),
            seed: 1,
            day: 1,
            script: None,
            data_dir: crate::session::default_data_dir(),
            speed: Speed::Max,
            operator: "operator".into(),
            progress: false,
            tsne_per_intent: crate::report::TSNE_PER_INTENT,
            interrupt: None,
        }
    }
}

/// A script's steps, fired in order, each once, as soon as its trigger holds; a signal from
/// outside ends the session as an abort does.
struct ScriptSource<'a> {
    steps: std::iter::Peekable<std::slice::Iter<'a, ScriptStep>>,
    /// The fired step's actions not yet taken.
    pending: std::collections::VecDeque<EngineAction>,
    auto_continue: bool,
    /// Nothing more this tick: the steps that hold have fired and auto-continue had its turn.
    turn_over: bool,
    interrupt: Option<&'a crate::signals::Interrupt>,
    signal: Option<i32>,
    started_recordings: usize,
}

impl ActionSource for ScriptSource<'_> {
    fn next_action(&mut self, engine: &Engine) -> Option<EngineAction> {
        if self.signal.is_none()
            && let Some(sig) = self.interrupt.and_then(crate::signals::Interrupt::received)
        {
            self.signal = Some(sig);
            return Some(EngineAction::Terminate { signal: crate::signals::name(sig).into() });
        }
        if let Some(action) = self.pending.pop_front() {
            return Some(action);
        }
        if self.turn_over {
            return None;
        }
        // Each step is checked against the engine as the previous step's actions left it.
        if let Some(step) = self.steps.peek()
            && step.triggered(&engine.runner_view(), engine.clock().now(), self.started_recordings)
        {
            self.pending.extend(step.actions());
            self.steps.next();
            return self.next_action(engine);
        }
        self.turn_over = true;
        (self.auto_continue
            && matches!(engine.phase(), Phase::Prompt { .. } | Phase::NotStarted | Phase::Review { ok: true }))
        .then_some(EngineAction::Protocol(OperatorAction::Continue))
    }

    fn after_tick(&mut self, engine: &Engine) -> Vec<EngineAction> {
        self.turn_over = false;
        if self.steps.peek().is_some() {
            // Counted after each tick, as the steps' `recording` triggers mean it.
            self.started_recordings = count_started(&engine.runner_view(), self.started_recordings);
        }
        let view = engine.runner_view();
        // Nobody is left to answer: the session waits for the operator (a prompt, a review, a
        // pause, a latched stop), auto-continue cannot answer it and no step left can fire
        // while it waits. End it, saved, rather than wait forever.
        let waiting = matches!(view.phase, Phase::Prompt { .. } | Phase::Review { .. } | Phase::Paused { .. });
        let stopped = engine.emergency_stopped();
        let auto_answers =
            self.auto_continue && !stopped && matches!(view.phase, Phase::Prompt { .. } | Phase::Review { ok: true });
        let step_can_answer = self.steps.peek().is_some_and(|s| s.can_fire_while_waiting(&view));
        if waiting && !auto_answers && !step_can_answer {
            let why = match (&view.phase, stopped) {
                (_, true) => "the script ended with the emergency stop latched",
                (Phase::Paused { .. }, _) => "script ended while paused",
                (Phase::Review { ok: false }, _) => "the script has no answer to the failed training",
                _ => "the script has no answer to the prompt",
            };
            let why = match self.steps.peek() {
                Some(step) => format!("{why}; {} can no longer fire", step.describe()),
                None => why.to_owned(),
            };
            return vec![
                EngineAction::Protocol(OperatorAction::Note(why)),
                EngineAction::Protocol(OperatorAction::Abort),
            ];
        }
        Vec::new()
    }

    fn waits_for_jobs(&self) -> bool {
        true
    }
}

/// `--progress`: a line per sync and per recording done, on stderr (crash tests read them).
struct ProgressLines {
    on: bool,
    synced: u64,
    done: usize,
}

impl Sink for ProgressLines {
    fn ticked(&mut self, engine: &Engine) {
        if !self.on {
            return;
        }
        let view = engine.runner_view();
        if engine.synced_rows() != self.synced {
            self.synced = engine.synced_rows();
            eprintln!("synced {} rows of {}", self.synced, view.recording.map(|r| r.file_stem()).unwrap_or_default());
            let _ = std::io::stderr().flush();
        }
        if view.recordings_done != self.done {
            self.done = view.recordings_done;
            eprintln!("recordings done: {}/{}", view.recordings_done, view.recordings_total);
        }
    }
}

pub fn run(lib: &Library, opts: HeadlessOptions) -> Result<Report> {
    let clock: SharedClock = match opts.speed {
        Speed::Max => Arc::new(VirtualClock::new()),
        Speed::Wall(f) => Arc::new(WallClock::with_speed(f)),
    };
    let wall_start = std::time::Instant::now();
    let mut cfg =
        EngineConfig::from_library(lib, &opts.protocol, &opts.subject, &opts.devices, &opts.data_dir, clock.clone())?;
    (cfg.seed, cfg.day, cfg.operator) = (opts.seed, opts.day, opts.operator.clone());
    let engine = Engine::start(cfg)?;
    if opts.progress {
        eprintln!("session {}", engine.session_dir().display());
    }
    let script = opts.script.unwrap_or_default();
    let mut source = ScriptSource {
        steps: script.steps.iter().peekable(),
        pending: Default::default(),
        auto_continue: script.auto_continue,
        turn_over: false,
        interrupt: opts.interrupt.as_ref(),
        signal: None,
        started_recordings: 0,
    };
    let mut sink = ProgressLines { on: opts.progress, synced: 0, done: 0 };
    let driven = drive(engine, &mut source, &mut sink);
    // A step that never fired did not do what the script asked: said, never silent.
    let unfired: Vec<String> = source.steps.map(|s| s.describe()).collect();
    let signal = source.signal;
    let Driven { outcome, mut rig, dir, events, motor_commands, alarms, elapsed_s } = driven;
    let orthosis_at_end = crate::engine::drive::settle(&mut rig, clock.as_ref());
    drop(rig);
    if opts.progress {
        eprintln!("{orthosis_at_end}");
    }
    let meta = outcome.map_err(anyhow::Error::msg)?;
    let mut report = Report::new(dir.clone(), &meta, events, motor_commands, alarms, elapsed_s, 0.0);
    report.orthosis_at_end = orthosis_at_end;
    report.unfired_steps = unfired;
    report.signal = signal.map(|s| crate::signals::name(s).to_owned());
    if signal.is_some() {
        // Stopped from outside: no report figures (they take seconds), the session is saved.
        report.wall_seconds = wall_start.elapsed().as_secs_f64();
        return Ok(report);
    }
    let opts = ReportOptions { tsne_per_intent: opts.tsne_per_intent, seed: opts.seed };
    let layout = crate::session::SessionLayout::of(&dir);
    report.report_files = write_final_report(&dir, &meta, &opts)?.iter().map(|p| layout.relative(p)).collect();
    if !report.report_files.is_empty() {
        report.iterations = iteration_reports(&dir)?;
    }
    report.wall_seconds = wall_start.elapsed().as_secs_f64();
    Ok(report)
}

/// The evaluated iterations, from `reports/`.
fn iteration_reports(dir: &std::path::Path) -> Result<Vec<report::IterationReport>> {
    use crate::report::records::{IterationMetrics, TrainingReview};
    use crate::report::summary::numbered;
    let reports = crate::session::SessionLayout::of(dir).reports();
    let trainings: Vec<(u32, TrainingReview)> = numbered(&reports, "training-iteration-")?;
    let mut out = Vec::new();
    for (n, m) in numbered::<IterationMetrics>(&reports, "iteration-")? {
        let t = trainings.iter().find(|(i, _)| *i == n).map(|(_, t)| t);
        out.push(report::IterationReport {
            iteration: n,
            model: m.model,
            train_accuracy: t.map(|t| t.train_accuracy),
            test_accuracy: m.metrics.accuracy,
            motor_command_accuracy: m.metrics.motor_command_accuracy,
            open_weight_variance: m.separability.open_weight_variance,
            fisher_ratio: m.separability.fisher_ratio,
        });
    }
    Ok(out)
}

/// Recordings started so far: done ones plus the open one.
fn count_started(view: &crate::protocol::RunnerView, previous: usize) -> usize {
    let open = usize::from(matches!(view.phase, Phase::Recording { .. }));
    previous.max(view.recordings_done + open)
}
