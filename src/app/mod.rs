//! The console: typed actions from a data keymap, `update()` on the app state, and screens drawn
//! from view models built out of engine snapshots. The engine runs on its own thread so the
//! screen never waits on it.

mod browse;
mod check;
mod enrol;
mod keymap;
mod operator;
mod runner;
mod screen;
mod session;
#[cfg(test)]
mod snapshots;
pub mod trials;
mod trials_home;
mod views;

pub use keymap::{Keymap, Mode};
pub use runner::EngineThread;

use crate::config::Library;
use crate::engine::{EngineAction, EngineConfig};
use crate::headless::Speed;
use crate::protocol::OperatorAction;
use crate::session::{SessionInfo, SessionStore, recover};
use anyhow::Result;
use crossterm::event::{self, Event, KeyCode, KeyEvent, KeyEventKind};
use ratatui::Frame;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

/// Everything an operator can ask of the console.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    Quit,
    /// `?`: every key of the current screen, over it.
    ShowKeys,
    Up,
    Down,
    /// A list: a page up or down, its first or last row.
    PageUp,
    PageDown,
    First,
    Last,
    NextPanel,
    PreviousPanel,
    StartSession,
    Refresh,
    Recover,
    Dismiss,
    Confirm,
    Back,
    OpenNote,
    AskAbort,
    /// Device check: move the orthosis to see it respond.
    TestOpen,
    TestClose,
    /// Device check: a relax–open–relax–close round that says whether the band sits turned.
    CalibrateBand,
    /// `p`: pause when running, resume when paused.
    TogglePause,
    /// Trials monitor: one step, speed up or down, replay the selected episode.
    Step,
    Faster,
    Slower,
    Replay,
    /// Home: open the form that enrols a new subject.
    EnrolSubject,
    EditSubject,
    /// Home: filter the recent sessions by what is typed.
    Filter,
    /// Home: say who runs the sessions.
    ChangeOperator,
    /// A stored session: export it (a format chooser), write its report again, show the path.
    Export,
    Report,
    ShowPath,
    /// A stored session: its events in place of its recordings, and back.
    ShowEvents,
    /// Home: open the trials home.
    OpenTrials,
    /// Trials home: start the chosen run in the background, or watch it live in the monitor;
    /// stop the background run; change the selected setting's value.
    RunTrials,
    WatchTrials,
    Cancel,
    PreviousValue,
    NextValue,
    /// A training review: record the chosen recording again (↑/↓ choose it).
    RecordOneAgain,
    Engine(EngineAction),
}

/// Rows a page key moves in a list.
pub const PAGE: usize = 10;

/// Where a list's selection `at` (of `len` rows) goes on `action`, if it moves it: a row, a
/// page, or to either end.
pub fn moved(at: usize, len: usize, action: &Action) -> Option<usize> {
    let last = len.saturating_sub(1);
    Some(match action {
        Action::Up => at.saturating_sub(1),
        Action::Down => (at + 1).min(last),
        Action::PageUp => at.saturating_sub(PAGE),
        Action::PageDown => (at + PAGE).min(last),
        Action::First => 0,
        Action::Last => last,
        _ => return None,
    })
}

impl Action {
    /// Its name in a keymap.
    pub fn name(&self) -> Option<&'static str> {
        Action::BINDABLE.iter().find(|(_, a)| a == self).map(|(n, _)| *n)
    }

    /// Whether it moves a list's selection ([`moved`]).
    pub fn moves_in_list(&self) -> bool {
        moved(0, 0, self).is_some()
    }

    /// Every action a key can be bound to, by its name in a keymap: the one list that
    /// [`from_name`](Self::from_name) and the keymap's suggestions read.
    pub const BINDABLE: &'static [(&'static str, Action)] = &[
        ("quit", Action::Quit),
        ("keys", Action::ShowKeys),
        ("up", Action::Up),
        ("down", Action::Down),
        ("page-up", Action::PageUp),
        ("page-down", Action::PageDown),
        ("first", Action::First),
        ("last", Action::Last),
        ("next-panel", Action::NextPanel),
        ("previous-panel", Action::PreviousPanel),
        ("start-session", Action::StartSession),
        ("refresh", Action::Refresh),
        ("recover", Action::Recover),
        ("dismiss", Action::Dismiss),
        ("confirm", Action::Confirm),
        ("back", Action::Back),
        ("note", Action::OpenNote),
        ("abort", Action::AskAbort),
        ("pause", Action::TogglePause),
        ("test-open", Action::TestOpen),
        ("test-close", Action::TestClose),
        ("calibrate-band", Action::CalibrateBand),
        ("continue", Action::Engine(EngineAction::Protocol(OperatorAction::Continue))),
        ("redo", Action::Engine(EngineAction::Protocol(OperatorAction::Redo))),
        ("skip", Action::Engine(EngineAction::Protocol(OperatorAction::Skip))),
        ("record-again", Action::Engine(EngineAction::Protocol(OperatorAction::Back))),
        ("record-one-again", Action::RecordOneAgain),
        ("emergency-stop", Action::Engine(EngineAction::EmergencyStop)),
        ("release-emergency-stop", Action::Engine(EngineAction::ReleaseEmergencyStop)),
        ("marker", Action::Engine(EngineAction::Marker { label: None })),
        ("step", Action::Step),
        ("faster", Action::Faster),
        ("slower", Action::Slower),
        ("replay", Action::Replay),
        ("enrol-subject", Action::EnrolSubject),
        ("edit-subject", Action::EditSubject),
        ("filter", Action::Filter),
        ("change-operator", Action::ChangeOperator),
        ("export", Action::Export),
        ("report", Action::Report),
        ("show-path", Action::ShowPath),
        ("events", Action::ShowEvents),
        ("trials", Action::OpenTrials),
        ("run", Action::RunTrials),
        ("watch", Action::WatchTrials),
        ("cancel", Action::Cancel),
        ("previous-value", Action::PreviousValue),
        ("next-value", Action::NextValue),
    ];

    pub fn names() -> impl Iterator<Item = &'static str> {
        Action::BINDABLE.iter().map(|(name, _)| *name)
    }

    pub fn from_name(name: &str) -> Option<Action> {
        Action::BINDABLE.iter().find(|(n, _)| *n == name).map(|(_, a)| a.clone())
    }
}

pub struct ConsoleOptions {
    pub library: Library,
    pub data_dir: PathBuf,
    pub config_dir: Option<PathBuf>,
    pub subject: Option<String>,
    pub protocol: Option<String>,
    pub devices: Option<String>,
    pub seed: u64,
    pub day: u32,
    pub speed: Speed,
    /// Who runs the sessions (`--operator`); else the one remembered, else asked.
    pub operator: Option<String>,
}

/// The home screen's selection state.
#[derive(Debug, Default)]
pub struct Home {
    pub focus: orthotact_screens::HomeFocus,
    pub subject: usize,
    pub protocol: usize,
    pub device: usize,
    pub session: usize,
    pub sessions: Vec<SessionInfo>,
    pub crashed: Vec<SessionInfo>,
    pub show_recovery: bool,
    pub message: Option<String>,
    /// The enrolment form, while it is open.
    pub form: Option<enrol::EnrolForm>,
    /// Who runs the sessions, once known.
    pub operator: Option<String>,
    /// The operator question, while it is open.
    pub operator_form: Option<operator::OperatorForm>,
    /// What the recent sessions are filtered by (their id, subject, protocol or date), and
    /// whether it is being typed.
    pub filter: Option<(String, bool)>,
}

impl Home {
    /// The recent sessions the filter lets through, newest first.
    pub fn shown_sessions(&self) -> Vec<&SessionInfo> {
        let Some((text, _)) = self.filter.as_ref().filter(|(t, _)| !t.is_empty()) else {
            return self.sessions.iter().collect();
        };
        let text = text.to_lowercase();
        let hit = |s: &&SessionInfo| {
            let m = &s.meta;
            [m.id.as_str(), m.start.subject.as_str(), m.start.protocol_name.as_str(), m.start.started_at.as_str()]
                .iter()
                .any(|field| field.to_lowercase().contains(&text))
        };
        self.sessions.iter().filter(hit).collect()
    }

    /// A key while the filter is typed: text, Backspace, Enter (keep it), Esc (clear it).
    fn filter_key(&mut self, key: KeyEvent) {
        let Some((text, typing)) = &mut self.filter else { return };
        match key.code {
            KeyCode::Enter => *typing = false,
            KeyCode::Esc => self.filter = None,
            KeyCode::Backspace => {
                text.pop();
            }
            KeyCode::Char(c) if text.chars().count() < 40 => text.push(c),
            _ => {}
        }
        self.session = 0;
    }
}

pub struct App {
    pub opts: ConsoleOptions,
    pub keymap: Keymap,
    pub home: Home,
    /// The screens open over the home, the one on top last (none: the home).
    pub screens: Vec<Box<dyn screen::Screen>>,
    pub quit: bool,
    /// The `?` overlay is open.
    pub keys_shown: bool,
}

impl App {
    pub fn new(opts: ConsoleOptions) -> Result<App> {
        let keymap = Keymap::for_config_dir(opts.config_dir.as_deref())?;
        let mut home = Home::default();
        let pick = |list: Vec<&str>, want: &Option<String>, fallback: &str| {
            let want = want.as_deref().unwrap_or(fallback);
            list.iter().position(|n| *n == want).unwrap_or(0)
        };
        let lib = &opts.library;
        home.subject = pick(lib.subjects.iter().map(|e| e.name.as_str()).collect(), &opts.subject, "S1");
        home.protocol =
            pick(lib.protocols.iter().map(|e| e.name.as_str()).collect(), &opts.protocol, "four-conditions");
        home.device = pick(lib.devices.iter().map(|e| e.name.as_str()).collect(), &opts.devices, "sim");
        home.operator = opts.operator.clone().or_else(|| operator::remembered(opts.config_dir.as_deref()));
        let mut app = App { opts, keymap, home, screens: Vec::new(), quit: false, keys_shown: false };
        app.refresh_sessions();
        app.home.show_recovery = !app.home.crashed.is_empty();
        Ok(app)
    }

    fn refresh_sessions(&mut self) {
        match SessionStore::open(&self.opts.data_dir).and_then(|s| s.list()) {
            Ok(list) => {
                self.home.crashed = list.iter().filter(|s| s.crashed).cloned().collect();
                self.home.sessions = list;
            }
            Err(e) => self.home.message = Some(format!("cannot read sessions: {e:#}")),
        }
    }

    pub fn mode(&self) -> Mode {
        match self.screens.last() {
            Some(screen) => screen.mode(),
            None if self.home.show_recovery => Mode::Recovery,
            None => Mode::Home,
        }
    }

    /// Maps a key to actions; while a note is being typed, keys are text.
    pub fn on_key(&mut self, key: KeyEvent) -> Vec<Action> {
        if key.kind == KeyEventKind::Release {
            return vec![];
        }
        // While a note is typed, letters are text; any other key (F1, ctrl-…) keeps its meaning,
        // so the emergency stop and quit stay one key away.
        let is_text =
            matches!(key.code, KeyCode::Char(_)) && !key.modifiers.contains(crossterm::event::KeyModifiers::CONTROL);
        let typing = match self.screens.last() {
            Some(screen) => screen.typing(),
            None => {
                self.home.form.is_some()
                    || self.home.operator_form.is_some()
                    || self.home.filter.as_ref().is_some_and(|(_, typing)| *typing)
            }
        };
        if typing
            && !is_text
            && let Some(action @ (Action::Quit | Action::Engine(EngineAction::EmergencyStop))) =
                self.keymap.action(Mode::Collect, key)
        {
            return vec![action];
        }
        if self.screens.is_empty() && self.home.filter.as_ref().is_some_and(|(_, typing)| *typing) {
            self.home.filter_key(key);
            return vec![];
        }
        if let (true, Some(form)) = (self.screens.is_empty(), &mut self.home.operator_form) {
            match form.key(key) {
                operator::Outcome::Typing => {}
                operator::Outcome::Cancel => self.home.operator_form = None,
                operator::Outcome::Submit(name) => self.operator_named(name),
            }
            return vec![];
        }
        if let (true, Some(form)) = (self.screens.is_empty(), &mut self.home.form) {
            match form.key(key) {
                enrol::Outcome::Typing => {}
                enrol::Outcome::Cancel => self.home.form = None,
                enrol::Outcome::Submit(e) => self.enrol(e),
            }
            return vec![];
        }
        if typing && let Some(screen) = self.screens.last_mut() {
            return screen.text_key(key);
        }
        let mode = self.mode();
        match (self.keymap.action(mode, key), self.screens.last_mut()) {
            (Some(action), _) => vec![action],
            (None, Some(screen)) => screen.unmapped_key(key),
            (None, None) => Vec::new(),
        }
    }

    /// The process is asked to stop: a running session ends as an abort does (the motor held,
    /// everything saved), the device check lets go of its devices.
    pub fn terminate(&mut self, signal: &str) {
        while let Some(mut screen) = self.screens.pop() {
            screen.shut_down(screen::ShutDown::Signal(signal));
        }
        self.quit = true;
    }

    pub fn update(&mut self, action: Action) {
        // Any key closes the keys overlay; the stop acts as well (it acts on every screen).
        if std::mem::take(&mut self.keys_shown) && action != Action::Engine(EngineAction::EmergencyStop) {
            return;
        }
        if action == Action::ShowKeys {
            self.keys_shown = true;
            return;
        }
        let ctx = screen::Ctx { data_dir: &self.opts.data_dir, keymap: &self.keymap };
        let Some(top) = self.screens.last_mut() else {
            match action {
                Action::Quit => self.quit = true,
                // Nothing is connected on the home screen: the stop key is answered, not ignored.
                Action::Engine(EngineAction::EmergencyStop) => {
                    self.home.message =
                        Some("emergency stop: no orthosis is connected on this screen, nothing moves".into());
                }
                action => self.update_home(action),
            }
            return;
        };
        let transition = top.update(action, &ctx);
        self.follow(transition);
    }

    /// Does what a screen's update asked for.
    fn follow(&mut self, transition: screen::Transition) {
        use screen::Transition as T;
        match transition {
            T::Stay => {}
            T::Back { message, refresh } => {
                self.screens.pop();
                if message.is_some() {
                    self.home.message = message;
                }
                if refresh {
                    self.refresh_sessions();
                }
            }
            T::StartSession(band) => {
                self.screens.pop();
                self.start_session(band.map(|b| *b));
            }
            T::Quit => {
                while let Some(mut screen) = self.screens.pop() {
                    screen.shut_down(screen::ShutDown::Quit);
                }
                self.quit = true;
            }
        }
    }

    fn update_home(&mut self, action: Action) {
        use orthotact_screens::HomeFocus as F;
        let lib = &self.opts.library;
        let h = &mut self.home;
        let lens = [lib.subjects.len(), lib.protocols.len(), lib.devices.len(), h.shown_sessions().len()];
        let (sel, len) = match h.focus {
            F::Subject => (&mut h.subject, lens[0]),
            F::Protocol => (&mut h.protocol, lens[1]),
            F::Devices => (&mut h.device, lens[2]),
            F::Sessions => (&mut h.session, lens[3]),
        };
        if let Some(at) = moved(*sel, len, &action) {
            *sel = at;
            return;
        }
        match action {
            Action::NextPanel | Action::PreviousPanel => {
                let order = [F::Subject, F::Protocol, F::Devices, F::Sessions];
                let i = order.iter().position(|f| *f == h.focus).unwrap_or(0);
                let step = if action == Action::NextPanel { 1 } else { order.len() - 1 };
                h.focus = order[(i + step) % order.len()];
            }
            Action::Refresh => self.refresh_sessions(),
            Action::Dismiss => {
                h.show_recovery = false;
                h.message = Some(
                    "interrupted sessions left as they are: `orthotact sessions recover PATH` recovers them later"
                        .into(),
                );
            }
            Action::Recover => {
                let mut lines = Vec::new();
                for s in std::mem::take(&mut h.crashed) {
                    match recover(&s.dir) {
                        Ok(r) => lines.push(format!("{}: {} samples kept", s.meta.id, r.samples_kept)),
                        Err(e) => lines.push(format!("{}: {e:#}", s.meta.id)),
                    }
                }
                h.show_recovery = false;
                h.message = Some(format!("recovered {}", lines.join("; ")));
                self.refresh_sessions();
            }
            Action::StartSession if h.focus == F::Sessions => {
                let Some(s) = h.shown_sessions().get(h.session).copied() else { return };
                match browse::Browse::open(&s.dir) {
                    Ok(b) => self.screens.push(Box::new(b)),
                    Err(e) => h.message = Some(format!("cannot open {}: {e:#}", s.meta.id)),
                }
            }
            // Who runs it is asked once, before the first session, and remembered.
            Action::StartSession if h.operator.is_none() => {
                h.operator_form = Some(operator::OperatorForm::new(None, true))
            }
            Action::StartSession => self.open_check(),
            Action::ChangeOperator => h.operator_form = Some(operator::OperatorForm::new(h.operator.as_deref(), false)),
            Action::EnrolSubject => h.form = Some(enrol::EnrolForm::default()),
            // `/` types a filter for the recent sessions; on it again, the filter is typed on.
            Action::Filter => {
                h.focus = F::Sessions;
                h.filter = Some((h.filter.take().map(|(t, _)| t).unwrap_or_default(), true));
            }
            Action::Back if h.filter.is_some() => h.filter = None,
            Action::EditSubject => match self.opts.library.subjects.get(h.subject) {
                Some(s) => h.form = Some(enrol::EnrolForm::editing(&s.value)),
                None => h.message = Some("no subject to edit: a enrols one".into()),
            },
            Action::OpenTrials => self.screens.push(Box::new(trials_home::TrialsHome::open(&self.opts.data_dir))),
            _ => {}
        }
    }

    /// Writes the form's enrolment, reloads the library and selects the new subject; an error
    /// stays in the form with everything typed.
    fn enrol(&mut self, e: crate::subjects::Enrolment) {
        let Some(dir) = self.opts.config_dir.clone() else {
            if let Some(f) = &mut self.home.form {
                f.error =
                    Some("no config folder to enrol into: start with --config-dir DIR or set ORTHOTACT_CONFIG".into());
            }
            return;
        };
        let editing = self.home.form.as_ref().is_some_and(|f| f.editing);
        let write = if editing { crate::subjects::edit } else { crate::subjects::enrol };
        let written = write(&dir, &self.opts.library, &e).and_then(|path| Ok((path, Library::load(Some(&dir))?)));
        match written {
            Ok((path, lib)) => {
                self.opts.library = lib;
                self.home.subject = self.opts.library.subjects.iter().position(|s| s.name == e.id).unwrap_or(0);
                self.home.focus = orthotact_screens::HomeFocus::Subject;
                self.home.form = None;
                let done = if editing { "changed" } else { "enrolled" };
                self.home.message = Some(format!("{done} {} in {}", e.id, path.display()));
            }
            Err(err) => {
                if let Some(f) = &mut self.home.form {
                    f.error = Some(format!("{err:#}"));
                }
            }
        }
    }

    fn clock(&self) -> crate::clock::SharedClock {
        // The console needs time to pass by itself; the CLI refuses `max` before getting here.
        let factor = match self.opts.speed {
            Speed::Wall(f) => f,
            Speed::Max => 1.0,
        };
        Arc::new(crate::clock::WallClock::with_speed(factor))
    }

    /// Starts the selected devices for the check screen.
    fn open_check(&mut self) {
        let lib = &self.opts.library;
        let (Some(subject), Some(devices)) = (lib.subjects.get(self.home.subject), lib.devices.get(self.home.device))
        else {
            self.home.message = Some("choose a subject and a device profile first".into());
            return;
        };
        // The subject's band reference: the round of their newest session that made one.
        let reference = crate::session::SessionStore::open(&self.opts.data_dir)
            .ok()
            .and_then(|store| store.band_reference(&subject.value.id));
        let opened = crate::device::Rig::from_profile(&devices.value, &subject.value, self.opts.day, self.opts.seed)
            .and_then(|rig| crate::device::check::DeviceCheck::start(rig, self.clock()))
            .map(|check| check.with_reference(reference));
        match opened {
            Ok(check) => self.screens.push(Box::new(check::CheckScreen::new(check))),
            Err(e) => self.home.message = Some(format!("cannot start the devices: {e:#}")),
        }
    }

    /// Background work between frames: the device check polls its devices, jobs report.
    pub fn tick(&mut self) {
        if let Some(screen) = self.screens.last_mut() {
            screen.tick();
        }
    }

    /// The operator answered: remembered in the config folder (said if it cannot be), and the
    /// session that asked starts.
    fn operator_named(&mut self, name: String) {
        let Some(form) = self.home.operator_form.take() else { return };
        self.home.message = Some(match self.opts.config_dir.as_deref().map(|d| operator::remember(d, &name)) {
            Some(Ok(())) | None => format!("operator {name}"),
            Some(Err(e)) => format!("operator {name} (not remembered: {e:#})"),
        });
        self.home.operator = Some(name);
        if form.then_start {
            self.open_check();
        }
    }

    fn start_session(&mut self, band: Option<crate::signal::shift::BandCheck>) {
        let lib = &self.opts.library;
        let (Some(subject), Some(protocol), Some(devices)) = (
            lib.subjects.get(self.home.subject),
            lib.protocols.get(self.home.protocol),
            lib.devices.get(self.home.device),
        ) else {
            self.home.message = Some("choose a subject, a protocol and a device profile first".into());
            return;
        };
        let (protocol, subject, devices) = (&protocol.name, &subject.name, &devices.name);
        let operator = self.home.operator.clone().unwrap_or_else(|| "operator".into());
        let started = EngineConfig::from_library(lib, protocol, subject, devices, &self.opts.data_dir, self.clock())
            .and_then(|mut cfg| {
                (cfg.seed, cfg.day, cfg.band, cfg.operator) = (self.opts.seed, self.opts.day, band, operator);
                EngineThread::spawn(cfg)
            });
        match started {
            Ok(engine) => self.screens.push(Box::new(session::SessionScreen::new(engine))),
            Err(e) => self.home.message = Some(format!("cannot start the session: {e:#}")),
        }
    }

    pub fn draw(&self, frame: &mut Frame) {
        let area = frame.area();
        match self.screens.last() {
            Some(screen) => screen.draw(frame, area, self),
            None => orthotact_screens::home::draw(frame, area, &views::home(self)),
        }
        if self.keys_shown {
            let mode = self.mode();
            let view = orthotact_screens::keys::KeysView {
                screen: mode.section().replace('-', " "),
                keys: self.keymap.bindings(mode),
            };
            orthotact_screens::keys::draw(frame, area, &view);
        }
    }
}

#[cfg(test)]
impl App {
    /// The screen on top, when it is a `T`.
    fn top<T: 'static>(&self) -> Option<&T> {
        self.screens.last()?.as_any().downcast_ref()
    }

    fn top_mut<T: 'static>(&mut self) -> Option<&mut T> {
        self.screens.last_mut()?.as_any_mut().downcast_mut()
    }
}

/// Runs the console until the operator quits, or a stopping signal (SIGTERM, SIGINT, SIGHUP)
/// arrives or the terminal hangs up (as SIGHUP): then a running session ends as an abort ends
/// it, and the signal is returned. The terminal is restored on exit, on a signal, on error and
/// on panic.
pub fn run(opts: ConsoleOptions) -> Result<Option<i32>> {
    let interrupt = crate::signals::Interrupt::install()?;
    let mut app = App::new(opts)?;
    let ended = terminal_loop(
        &interrupt,
        &mut app,
        |app, terminal| {
            if app.quit {
                return Ok(false);
            }
            app.tick();
            terminal.draw(|f| app.draw(f))?;
            Ok(true)
        },
        |app, key| {
            for action in app.on_key(key) {
                app.update(action);
            }
            !app.quit
        },
    );
    if let Some(sig) = ended? {
        app.terminate(crate::signals::name(sig));
        return Ok(Some(sig));
    }
    Ok(None)
}

/// The one terminal loop of the console and of `trials watch`: `draw` the frame (false: the
/// loop ends), wait for a key at most 50 ms, hand it to `key` (false: the loop ends). A stopping
/// signal, or a terminal that hangs up (as SIGHUP), ends it with the signal, for the caller to
/// end its work as the signal says.
pub(crate) fn terminal_loop<S>(
    interrupt: &crate::signals::Interrupt,
    state: &mut S,
    mut draw: impl FnMut(&mut S, &mut ratatui::DefaultTerminal) -> Result<bool>,
    mut key: impl FnMut(&mut S, KeyEvent) -> bool,
) -> Result<Option<i32>> {
    let terminal_gone = crate::signals::HangUp::stdin();
    let hang_up = || {
        terminal_gone.silence();
        Ok(Some(crate::signals::SIGHUP))
    };
    in_terminal(|terminal| {
        // crossterm may hold keys it has already read: then the next turn does not wait.
        let mut keys_pending = false;
        loop {
            if let Some(sig) = terminal_gone.or_signal(interrupt) {
                if terminal_gone.hung_up() {
                    terminal_gone.silence();
                }
                return Ok(Some(sig));
            }
            match draw(state, terminal) {
                Ok(true) => {}
                Ok(false) => return Ok(None),
                // A terminal that hung up while this frame was drawn: end as a hang-up ends.
                Err(_) if terminal_gone.hung_up() => return hang_up(),
                Err(e) => return Err(e),
            }
            let patience = if keys_pending { Duration::ZERO } else { Duration::from_millis(50) };
            let Some(wait) = terminal_gone.wait_for_input(patience) else { return hang_up() };
            keys_pending = event::poll(wait)?;
            if keys_pending
                && let Event::Key(k) = event::read()?
                && !key(state, k)
            {
                return Ok(None);
            }
        }
    })
}

/// Runs `body` on the alternate screen; the terminal is restored on exit, on error and on panic.
pub(crate) fn in_terminal<T>(body: impl FnOnce(&mut ratatui::DefaultTerminal) -> Result<T>) -> Result<T> {
    let previous_hook = std::panic::take_hook();
    // A terminal that has hung up cannot be restored: its output goes to /dev/null first, or
    // ratatui's failed messages would panic (inside the hook: an abort).
    let terminal_gone = crate::signals::HangUp::stdin();
    let restore = move || {
        if terminal_gone.hung_up() {
            terminal_gone.silence();
        }
        ratatui::restore();
    };
    std::panic::set_hook(Box::new(move |info| {
        restore();
        previous_hook(info);
    }));
    let mut terminal = ratatui::init();
    let result = body(&mut terminal);
    restore();
    result
}

#[cfg(test)]
mod tests {
    use super::*;
    use crossterm::event::KeyModifiers;

    /// A console's options on the store `data`: the built-in library, operator `ot`.
    pub(super) fn options(data: &std::path::Path) -> ConsoleOptions {
        ConsoleOptions {
            library: Library::load(None).unwrap(),
            data_dir: data.to_path_buf(),
            config_dir: None,
            subject: None,
            protocol: None,
            devices: None,
            seed: 1,
            day: 1,
            speed: Speed::Wall(20.0),
            operator: Some("ot".into()),
        }
    }

    fn app(data: &std::path::Path) -> App {
        App::new(options(data)).unwrap()
    }

    fn key(code: KeyCode) -> KeyEvent {
        KeyEvent::new(code, KeyModifiers::NONE)
    }

    #[test]
    fn the_operator_is_asked_before_the_first_session_and_remembered_for_the_next_console() {
        let (data, config) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        let opts =
            || ConsoleOptions { config_dir: Some(config.path().into()), operator: None, ..app(data.path()).opts };
        let mut app = App::new(opts()).unwrap();
        let press = |app: &mut App, code: KeyCode| {
            for action in app.on_key(key(code)) {
                app.update(action);
            }
        };
        assert!(screen(&app).contains("operator: not yet asked"), "{}", screen(&app));
        press(&mut app, KeyCode::Enter);
        assert!(screen(&app).contains("Who runs this session?"), "{}", screen(&app));
        // Letters are text here (q does not quit); what is no pseudonym is refused, the
        // question stays with what was typed.
        for c in "qö".chars() {
            press(&mut app, KeyCode::Char(c));
        }
        press(&mut app, KeyCode::Enter);
        assert!(!app.quit && screen(&app).contains("never a name"), "{}", screen(&app));
        press(&mut app, KeyCode::Backspace);
        press(&mut app, KeyCode::Backspace);
        // Spaces are not taken: `a b` is `ab`.
        for c in "a b".chars() {
            press(&mut app, KeyCode::Char(c));
        }
        press(&mut app, KeyCode::Enter);
        assert_eq!(app.home.operator.as_deref(), Some("ab"));
        // Answered: remembered (0600) and the session's device check opens.
        let file = config.path().join("operator");
        assert_eq!(std::fs::read_to_string(&file).unwrap(), "ab\n");
        use std::os::unix::fs::PermissionsExt;
        assert_eq!(std::fs::metadata(&file).unwrap().permissions().mode() & 0o777, 0o600);
        assert!(app.top::<check::CheckScreen>().is_some() || screen(&app).contains("Device check"), "{}", screen(&app));
        // The next console knows who it is; `o` changes it.
        let mut again = App::new(opts()).unwrap();
        assert_eq!(again.home.operator.as_deref(), Some("ab"));
        assert!(screen(&again).contains("operator: ab"));
        press(&mut again, KeyCode::Char('o'));
        press(&mut again, KeyCode::Backspace);
        press(&mut again, KeyCode::Char('c'));
        press(&mut again, KeyCode::Enter);
        assert!(again.screens.is_empty(), "changing the operator starts nothing");
        assert_eq!(std::fs::read_to_string(&file).unwrap(), "ac\n");
    }

    #[test]
    fn question_mark_lists_every_key_of_the_screen_and_any_key_closes_it_the_stop_still_acting() {
        let data = tempfile::tempdir().unwrap();
        let mut app = app(data.path());
        let press = |app: &mut App, code: KeyCode| {
            for action in app.on_key(key(code)) {
                app.update(action);
            }
        };
        // At 80×24 the home's help bar keeps the stop, the keys overlay and the way out.
        let mut narrow = ratatui::Terminal::new(ratatui::backend::TestBackend::new(80, 24)).unwrap();
        narrow.draw(|f| app.draw(f)).unwrap();
        let bar: String = (0..80).map(|x| narrow.backend().buffer()[(x, 23)].symbol().to_owned()).collect();
        assert!(bar.contains("? keys") && bar.contains("q quit") && bar.contains("start session"), "{bar}");
        press(&mut app, KeyCode::Char('?'));
        let shown = screen(&app);
        assert!(shown.contains("Keys: home"), "{shown}");
        for words in ["start session", "enrol subject", "emergency stop", "page down", "quit"] {
            assert!(shown.contains(words), "{words}: {shown}");
        }
        // A key closes it and does nothing else: q does not quit here.
        press(&mut app, KeyCode::Char('q'));
        assert!(!app.quit && !screen(&app).contains("Keys: home"));
        // The stop acts through the overlay (on the home screen it says nothing is connected).
        press(&mut app, KeyCode::Char('?'));
        press(&mut app, KeyCode::Char(' '));
        assert!(!app.keys_shown);
        assert!(screen(&app).contains("no orthosis is connected"), "{}", screen(&app));
    }

    #[test]
    fn lists_move_by_a_row_a_page_or_to_either_end_by_the_keymaps_keys() {
        assert_eq!(moved(3, 25, &Action::Down), Some(4));
        assert_eq!(moved(3, 25, &Action::PageDown), Some(13));
        assert_eq!(moved(20, 25, &Action::PageDown), Some(24), "a page stops at the last row");
        assert_eq!(moved(3, 25, &Action::PageUp), Some(0));
        assert_eq!((moved(3, 25, &Action::First), moved(3, 25, &Action::Last)), (Some(0), Some(24)));
        assert_eq!(moved(0, 0, &Action::Last), Some(0), "an empty list stays at its top");
        assert_eq!(moved(3, 25, &Action::Quit), None);
        let km = Keymap::load(None).unwrap();
        for mode in [Mode::Home, Mode::Stored, Mode::TrialsHome] {
            assert_eq!(km.action(mode, key(KeyCode::PageDown)), Some(Action::PageDown), "{mode:?}");
            assert_eq!(km.action(mode, key(KeyCode::PageUp)), Some(Action::PageUp), "{mode:?}");
            assert_eq!(km.action(mode, key(KeyCode::Home)), Some(Action::First), "{mode:?}");
            assert_eq!(km.action(mode, key(KeyCode::End)), Some(Action::Last), "{mode:?}");
        }
    }

    /// The whole console on ratatui's test terminal: what `App::draw` puts on screen.
    #[test]
    fn the_device_check_offers_no_test_move_while_stopped_and_says_the_release() {
        let data = tempfile::tempdir().unwrap();
        let mut app = app(data.path());
        app.update(Action::StartSession);
        assert!(app.top::<check::CheckScreen>().is_some());
        assert!(screen(&app).contains("test open"), "{}", screen(&app));
        app.update(Action::Engine(EngineAction::EmergencyStop));
        app.update(Action::TestOpen);
        let stopped = screen(&app);
        assert!(stopped.contains("enable motor") && !stopped.contains("test open"), "{stopped}");
        app.update(Action::Engine(EngineAction::ReleaseEmergencyStop));
        let released = screen(&app);
        assert!(released.contains("test open") && !released.contains("enable motor"), "{released}");
        assert!(released.contains("released") && !released.contains("refused"), "no stale refusal: {released}");
        app.update(Action::Back);
    }

    fn screen(app: &App) -> String {
        let mut terminal = ratatui::Terminal::new(ratatui::backend::TestBackend::new(110, 34)).unwrap();
        terminal.draw(|f| app.draw(f)).unwrap();
        let buffer = terminal.backend().buffer();
        let width = buffer.area.width as usize;
        let cells: Vec<&str> = buffer.content.iter().map(|c| c.symbol()).collect();
        cells.chunks(width).map(|row| row.concat().trim_end().to_owned()).collect::<Vec<_>>().join("\n")
    }

    #[test]
    fn slash_filters_the_recent_sessions_by_what_is_typed_and_esc_clears_it() {
        let data = tempfile::tempdir().unwrap();
        let lib = Library::load(None).unwrap();
        let mut ids = Vec::new();
        for subject in ["S1", "S2"] {
            let opts = crate::experiment::options("abbreviated", subject, "sim", 1, data.path());
            ids.push(crate::headless::run(&lib, opts).unwrap().session_id);
        }
        let mut app = app(data.path());
        let press = |app: &mut App, code: KeyCode| {
            for action in app.on_key(key(code)) {
                app.update(action);
            }
        };
        let listed = |app: &App| views::home(app).recent_sessions.into_iter().map(|s| s.id).collect::<Vec<_>>();
        assert_eq!(listed(&app).len(), 2);
        press(&mut app, KeyCode::Char('/'));
        // Letters are the filter's while it is typed: `q` does not quit.
        for c in "s2".chars() {
            press(&mut app, KeyCode::Char(c));
        }
        assert!(!app.quit);
        assert_eq!(listed(&app), [ids[1].clone()], "by subject, whatever the case");
        assert!(screen(&app).contains("filter: s2"), "{}", screen(&app));
        // Enter keeps it and gives the keys back; Enter then opens the session shown.
        press(&mut app, KeyCode::Enter);
        press(&mut app, KeyCode::Enter);
        assert!(app.top::<browse::Browse>().is_some(), "{}", screen(&app));
        assert!(screen(&app).contains(&ids[1]), "{}", screen(&app));
        press(&mut app, KeyCode::Esc);
        press(&mut app, KeyCode::Char('/'));
        press(&mut app, KeyCode::Backspace);
        press(&mut app, KeyCode::Backspace);
        for c in "nobody".chars() {
            press(&mut app, KeyCode::Char(c));
        }
        assert!(listed(&app).is_empty());
        press(&mut app, KeyCode::Esc);
        assert_eq!(listed(&app).len(), 2, "esc clears the filter");
    }

    #[test]
    fn a_stored_session_opens_from_the_home_screen_and_exports_in_the_chosen_format() {
        let data = tempfile::tempdir().unwrap();
        let lib = Library::load(None).unwrap();
        let opts = crate::experiment::options("abbreviated", "S1", "sim", 1, data.path());
        let report = crate::headless::run(&lib, opts).unwrap();
        let mut app = app(data.path());
        let press = |app: &mut App, code: KeyCode| {
            for action in app.on_key(key(code)) {
                app.update(action);
            }
        };
        for _ in 0..3 {
            press(&mut app, KeyCode::Tab);
        }
        assert!(screen(&app).contains("Enter open session"), "{}", screen(&app));
        press(&mut app, KeyCode::Enter);
        let shown = screen(&app);
        assert!(app.top::<browse::Browse>().is_some(), "{shown}");
        assert!(shown.contains(&report.session_id) && shown.contains("Recordings"), "{shown}");
        assert!(shown.contains("arm-off-table/motor-on") && shown.contains("completed"), "{shown}");
        assert!(shown.contains("emg0"), "the selected recording's channels: {shown}");
        // e opens the chooser; the second format is LibEMG's layout.
        press(&mut app, KeyCode::Char('e'));
        assert!(screen(&app).contains("Export as"), "{}", screen(&app));
        press(&mut app, KeyCode::Down);
        press(&mut app, KeyCode::Enter);
        let Some(b) = app.top_mut::<browse::Browse>() else { panic!("left the session screen") };
        b.wait_work();
        let stem = report.session_id.replace('/', "_");
        let out = data.path().join("exports").join(format!("{stem}-libemg"));
        assert!(screen(&app).contains("exported"), "{}", screen(&app));
        assert!(out.join("collection_details.json").exists(), "{}", out.display());
        // The chooser's last row anonymizes: the export folder says so and the subject's name
        // is nowhere in it.
        press(&mut app, KeyCode::Char('e'));
        for _ in 0..5 {
            press(&mut app, KeyCode::Down);
        }
        // On the checkbox Enter toggles it, and the help bar says so (export on the formats).
        assert!(screen(&app).contains("Enter toggle anonymized"), "{}", screen(&app));
        press(&mut app, KeyCode::Enter);
        assert!(screen(&app).contains("[x] anonymized"), "{}", screen(&app));
        press(&mut app, KeyCode::Up);
        assert!(screen(&app).contains("Enter export"), "{}", screen(&app));
        press(&mut app, KeyCode::Down);
        press(&mut app, KeyCode::Up);
        press(&mut app, KeyCode::Up);
        press(&mut app, KeyCode::Enter);
        let Some(b) = app.top_mut::<browse::Browse>() else { panic!("left the session screen") };
        b.wait_work();
        let key = crate::session::export::PseudonymKey::for_store(data.path()).unwrap();
        let anon = data.path().join("exports").join(format!(
            "{}_{}-xdf-anon",
            key.subject(&report.subject),
            key.session(&report.session_id)
        ));
        assert!(!anon.to_string_lossy().contains("S1") && !anon.to_string_lossy().contains(&stem[3..13]));
        assert!(screen(&app).contains("exported"), "{}", screen(&app));
        let files: Vec<_> = std::fs::read_dir(&anon).unwrap().flatten().map(|e| e.path()).collect();
        assert!(!files.is_empty());
        for f in files {
            let bytes = std::fs::read(&f).unwrap();
            let text = String::from_utf8_lossy(&bytes);
            assert!(!text.contains("S1/") && !text.contains("<id>S1<"), "{} names the subject", f.display());
        }
        press(&mut app, KeyCode::Char('p'));
        assert!(screen(&app).contains("reports:"), "{}", screen(&app));
        // l shows the session's events in place of its recordings, the cues counted; l again returns.
        press(&mut app, KeyCode::Char('l'));
        let shown = screen(&app);
        assert!(shown.contains("Events (1 of") && shown.contains("session started: abbreviated"), "{shown}");
        assert!(shown.contains(" cues"), "{shown}");
        press(&mut app, KeyCode::Char('l'));
        assert!(screen(&app).contains("Recordings"), "{}", screen(&app));
        // The report is written again in the background; the screen is not left while it runs.
        if let Some(b) = app.top_mut::<browse::Browse>() {
            b.tsne_per_intent = 0; // the figure that takes minutes in a debug build
        }
        press(&mut app, KeyCode::Char('r'));
        press(&mut app, KeyCode::Esc);
        assert!(screen(&app).contains("still being written"), "{}", screen(&app));
        let Some(b) = app.top_mut::<browse::Browse>() else { panic!("left the session screen") };
        b.wait_work();
        assert!(screen(&app).contains("report written"), "{}", screen(&app));
        assert!(report.session.join("reports/summary.md").exists());
        press(&mut app, KeyCode::Esc);
        assert!(app.screens.is_empty());
    }

    #[test]
    fn an_experimenter_runs_watches_stops_and_resumes_trials_from_the_console() {
        use crate::tactile::runs::{self, RunStatus};
        let data = tempfile::tempdir().unwrap();
        let mut app = app(data.path());
        let press = |app: &mut App, code: KeyCode| {
            for action in app.on_key(key(code)) {
                app.update(action);
            }
        };
        press(&mut app, KeyCode::Char('t'));
        let shown = screen(&app);
        assert!(shown.contains("New run") && shown.contains("none yet"), "{shown}");
        assert!(shown.contains("edge-follower") && shown.contains("contour"), "the method and what it is: {shown}");
        let Some(t) = app.top_mut::<trials_home::TrialsHome>() else { panic!("not the trials home") };
        t.parallel = 4;
        t.first_use = crate::tactile::setup::FirstUseBudget {
            cnn: crate::tactile::tandem::cnn::Collection {
                episodes: 6,
                per_episode: 4,
                max_actions: 60,
                ..crate::tactile::tandem::cnn::Collection::first_use()
            },
            ..Default::default()
        };
        // edge-icp (two to the right of the default), 10 episodes, started in the background.
        press(&mut app, KeyCode::Right);
        press(&mut app, KeyCode::Right);
        press(&mut app, KeyCode::Down);
        press(&mut app, KeyCode::Down);
        press(&mut app, KeyCode::Down);
        press(&mut app, KeyCode::Left);
        let shown = screen(&app);
        assert!(shown.contains("‹ 10 ›") && shown.contains("edge-icp") && shown.contains("icp"), "{shown}");
        press(&mut app, KeyCode::Enter);
        assert!(screen(&app).contains("stop the run"), "{}", screen(&app));
        press(&mut app, KeyCode::Esc);
        assert!(screen(&app).contains("a run is going"), "the home is not left while it runs: {}", screen(&app));
        let Some(t) = app.top_mut::<trials_home::TrialsHome>() else { panic!("left the trials home") };
        t.wait();
        let shown = screen(&app);
        assert!(shown.contains("run complete: 10 episodes") && shown.contains("completed"), "{shown}");
        assert!(shown.contains("edge-icp") && shown.contains("0.81"), "the paper beside ours: {shown}");
        // The stop key on the trials home stops a background run: stored as stopped, resumable.
        press(&mut app, KeyCode::Enter);
        press(&mut app, KeyCode::Char('c'));
        let Some(t) = app.top_mut::<trials_home::TrialsHome>() else { panic!("left the trials home") };
        t.wait();
        assert!(screen(&app).contains("run stopped"), "{}", screen(&app));
        let newest = runs::list(data.path()).unwrap().runs.pop().unwrap();
        assert!(newest.1.status == RunStatus::Stopped && newest.2 < 10, "{newest:?}");
        // edge-follower watched live: a fresh store trains its CNN first, then the monitor opens.
        press(&mut app, KeyCode::Up);
        press(&mut app, KeyCode::Up);
        press(&mut app, KeyCode::Up);
        press(&mut app, KeyCode::Left);
        press(&mut app, KeyCode::Left);
        press(&mut app, KeyCode::Char('w'));
        let Some(t) = app.top_mut::<trials_home::TrialsHome>() else { panic!("left the trials home") };
        t.wait();
        assert_eq!(app.mode(), Mode::Trials, "{}", screen(&app));
        assert!(screen(&app).contains("episode"), "{}", screen(&app));
        // q leaves the monitor for the trials home, the run stored as stopped.
        press(&mut app, KeyCode::Char('q'));
        assert!(!app.quit && app.mode() == Mode::TrialsHome, "{}", screen(&app));
        assert!(screen(&app).contains("Enter resumes it"), "{}", screen(&app));
        let listed = runs::list(data.path()).unwrap().runs;
        let stopped = listed.iter().find(|(_, m, _)| m.method == "edge-follower").expect("the watched run");
        assert_eq!(stopped.1.status, RunStatus::Stopped);
        // Resumed from the stored runs (newest first) in the background, to its end.
        press(&mut app, KeyCode::Tab);
        press(&mut app, KeyCode::Enter);
        let Some(t) = app.top_mut::<trials_home::TrialsHome>() else { panic!("left the trials home") };
        t.wait();
        assert!(screen(&app).contains("run complete"), "{}", screen(&app));
        let (meta, episodes, _) = runs::load(&stopped.0).unwrap();
        assert_eq!((meta.status, meta.episodes, episodes.len()), (RunStatus::Completed, 10, 10));
        press(&mut app, KeyCode::Esc);
        assert!(app.screens.is_empty());
    }

    #[test]
    fn a_subject_enrolled_from_the_home_screen_is_written_private_and_selected() {
        let (data, config) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        let mut app = App {
            opts: ConsoleOptions { config_dir: Some(config.path().into()), ..app(data.path()).opts },
            ..app(data.path())
        };
        let press = |app: &mut App, code: KeyCode| {
            for action in app.on_key(key(code)) {
                app.update(action);
            }
        };
        let typed = |app: &mut App, text: &str| text.chars().for_each(|c| press(app, KeyCode::Char(c)));
        press(&mut app, KeyCode::Char('a'));
        assert!(screen(&app).contains("Enrol a subject"), "{}", screen(&app));
        // Letters are text in the form: `q` does not quit, `a` does not reopen it.
        typed(&mut app, "qa7");
        assert!(!app.quit);
        press(&mut app, KeyCode::Tab);
        typed(&mut app, "sideways");
        press(&mut app, KeyCode::Enter);
        let shown = screen(&app);
        assert!(shown.contains("left or right") && shown.contains("qa7"), "the error, and what was typed: {shown}");
        for _ in 0.."sideways".len() {
            press(&mut app, KeyCode::Backspace);
        }
        typed(&mut app, "right");
        press(&mut app, KeyCode::Tab);
        typed(&mut app, "33");
        press(&mut app, KeyCode::Enter);
        assert!(app.home.form.is_none(), "{:?}", app.home.form);
        let path = crate::subjects::profile_path(config.path(), "qa7");
        assert_eq!(crate::session::fsutil::mode(&path).unwrap(), 0o600);
        let s = &app.opts.library.subjects[app.home.subject];
        assert_eq!((s.name.as_str(), s.value.clinical.fm_ue), ("qa7", Some(33)));
        assert!(screen(&app).contains("enrolled qa7"), "{}", screen(&app));
        // Esc closes a form without writing anything.
        press(&mut app, KeyCode::Char('a'));
        typed(&mut app, "qa8");
        press(&mut app, KeyCode::Esc);
        assert!(app.home.form.is_none() && !crate::subjects::profile_path(config.path(), "qa8").exists());
        // e edits the selected subject: its score changed in its file, its pseudonym kept.
        press(&mut app, KeyCode::Char('e'));
        assert!(screen(&app).contains("Edit subject qa7"), "{}", screen(&app));
        press(&mut app, KeyCode::Tab);
        press(&mut app, KeyCode::Backspace);
        press(&mut app, KeyCode::Backspace);
        typed(&mut app, "41");
        press(&mut app, KeyCode::Enter);
        let s = &app.opts.library.subjects[app.home.subject];
        assert_eq!((s.name.as_str(), s.value.clinical.fm_ue), ("qa7", Some(41)));
        assert!(s.value.clinical.affected_side.is_some(), "what was not typed stays");
        assert!(screen(&app).contains("changed qa7"), "{}", screen(&app));
    }

    #[test]
    fn the_home_screen_lists_the_library_and_follows_the_keys() {
        let data = tempfile::tempdir().unwrap();
        // The store's folder is a fresh temporary one each run.
        let shown = |app: &App| screen(app).replace(&data.path().display().to_string(), "<data>");
        let mut app = app(data.path());
        let first = shown(&app);
        insta::assert_snapshot!("home", first);
        for action in app.on_key(key(KeyCode::Down)) {
            app.update(action);
        }
        let moved = shown(&app);
        assert_ne!(moved, first, "the selection moved");
        insta::assert_snapshot!("home_after_down", moved);
    }

    #[test]
    fn the_emergency_stop_and_quit_work_while_a_note_is_typed() {
        let data = tempfile::tempdir().unwrap();
        let mut app = app(data.path());
        // On the home screen nothing is connected: the stop key is answered, not ignored.
        for k in [KeyCode::Char(' '), KeyCode::F(1)] {
            for action in app.on_key(key(k)) {
                app.update(action);
            }
            assert!(app.home.message.as_deref().is_some_and(|m| m.contains("no orthosis is connected")));
            app.home.message = None;
        }
        app.update(Action::StartSession);
        assert!(app.top::<check::CheckScreen>().is_some(), "home leads to the device check");
        app.update(Action::Back);
        app.start_session(None);
        app.update(Action::OpenNote);
        assert!(app.on_key(key(KeyCode::Char('s'))).is_empty());
        assert!(app.on_key(key(KeyCode::Char(' '))).is_empty(), "a space inside a note is text");
        assert_eq!(app.on_key(key(KeyCode::F(1))), vec![Action::Engine(EngineAction::EmergencyStop)]);
        assert_eq!(app.on_key(KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL)), vec![Action::Quit]);
        assert!(app.top::<session::SessionScreen>().and_then(|s| s.note.as_deref()) == Some("s "), "the note is kept");
        // Quitting mid-session aborts it, saves everything and returns (the engine thread ends).
        app.update(Action::Quit);
        assert!(app.quit);
        let sessions = SessionStore::open(data.path()).unwrap().list().unwrap();
        assert_eq!(sessions[0].meta.status, crate::session::SessionStatus::Aborted);
    }
}
