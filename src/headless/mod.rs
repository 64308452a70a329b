//! Headless mode: the same engine, driven by a script instead of a keyboard, reporting to a
//! JSON or text sink instead of a terminal.

mod report;
mod script;

pub use report::{RecordingReport, Report, ReportFormat};
pub use script::{Script, ScriptAction, ScriptStep};

use crate::clock::{NANOS_PER_SEC, SharedClock, VirtualClock, WallClock};
use crate::config::Library;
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

/// Control loop period: 10 ms, one sample at 100 Hz.
const TICK: u64 = NANOS_PER_SEC / 100;

pub fn run(lib: &Library, opts: HeadlessOptions) -> Result<Report> {
    let clock: SharedClock = match opts.speed {
        Speed::Max => Arc::new(VirtualClock::new()),
        Speed::Wall(f) => Arc::new(WallClock::with_speed(f)),
    };
    let wall_start = std::time::Instant::now();
    let mut cfg =
        EngineConfig::from_library(lib, &opts.protocol, &opts.subject, &opts.devices, &opts.data_dir, clock.clone())?;
    (cfg.seed, cfg.day, cfg.operator) = (opts.seed, opts.day, opts.operator.clone());
    let mut engine = Engine::start(cfg)?;
    if opts.progress {
        eprintln!("session {}", engine.session_dir().display());
    }
    let script = opts.script.unwrap_or_default();
    let mut steps = script.steps.iter().peekable();
    let mut started_recordings = 0usize;
    let mut last_synced = 0;
    let mut next_tick = clock.now();
    let mut signal = None;
    while !engine.is_finished() {
        if let Some(sig) = opts.interrupt.as_ref().and_then(crate::signals::Interrupt::received) {
            let name = crate::signals::name(sig);
            engine.handle(EngineAction::Terminate { signal: name.into() })?;
            signal = Some(sig);
            break;
        }
        // Script steps fire in order, each once, as soon as its trigger holds.
        while let Some(step) = steps.peek() {
            if !step.triggered(&engine.runner_view(), engine.clock().now(), started_recordings) {
                break;
            }
            for action in step.actions() {
                engine.handle(action)?;
            }
            steps.next();
        }
        if script.auto_continue
            && matches!(engine.phase(), Phase::Prompt { .. } | Phase::NotStarted | Phase::Review { ok: true })
        {
            engine.handle(EngineAction::Protocol(OperatorAction::Continue))?;
        }
        // On the virtual clock a job takes no session time: wait for it before time moves on,
        // so a run is the same every time (on the wall clock the session goes on meanwhile).
        if clock.is_virtual() {
            engine.wait_for_job();
        }
        next_tick += TICK;
        clock.wait_until(next_tick);
        // The runner's view is built only for whoever reads it: pending script steps or progress.
        let watching = opts.progress || steps.peek().is_some();
        let before = watching.then(|| engine.runner_view().recordings_done);
        engine.tick()?;
        if let Some(before) = before {
            let view = engine.runner_view();
            started_recordings = count_started(&view, started_recordings);
            if opts.progress {
                if engine.synced_rows() != last_synced {
                    last_synced = engine.synced_rows();
                    eprintln!(
                        "synced {} rows of {}",
                        last_synced,
                        view.recording.map(|r| r.file_stem()).unwrap_or_default()
                    );
                    let _ = std::io::stderr().flush();
                }
                if view.recordings_done != before {
                    eprintln!("recordings done: {}/{}", view.recordings_done, view.recordings_total);
                }
            }
        }
        if engine.is_finished() {
            break;
        }
        // A paused session with nothing left in the script would wait forever: end it, saved.
        if steps.peek().is_none() && matches!(engine.phase(), Phase::Paused { .. }) {
            engine.handle(EngineAction::Protocol(OperatorAction::Note("script ended while paused".into())))?;
            engine.handle(EngineAction::Protocol(OperatorAction::Abort))?;
        }
        // Nobody is left to answer a prompt or a failed training: end the session, saved.
        if (!script.auto_continue && steps.peek().is_none() && matches!(engine.phase(), Phase::Prompt { .. }))
            || (steps.peek().is_none() && matches!(engine.phase(), Phase::Review { ok: false }))
        {
            engine.handle(EngineAction::Protocol(OperatorAction::Abort))?;
        }
    }
    // A step that never fired did not do what the script asked: said, never silent.
    let unfired: Vec<String> = steps.map(|s| s.describe()).collect();
    let events = engine.events_logged();
    let motor_commands = engine.motor_commands();
    let alarms = engine.alarms().to_vec();
    let virtual_s = engine.elapsed_s();
    let dir = engine.session_dir().to_path_buf();
    let meta = engine.finish()?;
    let mut report = Report::new(dir.clone(), &meta, events, motor_commands, alarms, virtual_s, 0.0);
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
