//! The whole console as `App::draw` puts it on screen, at the two sizes it is laid out for (80×24,
//! the smallest it fits; 160×48, a large terminal): every screen, reached by the keys an operator
//! presses where a key reaches it, and the session screens from a real engine stepped on the
//! virtual clock (a frozen copy of its view stands in for the engine's thread, so the picture is
//! the same every run). A change to any screen shows here as a reviewed snapshot diff.

use super::*;
use crate::clock::{NANOS_PER_SEC, VirtualClock};
use crate::engine::Engine;
use crate::protocol::Phase;
use crossterm::event::KeyModifiers;
use std::path::Path;

/// The two sizes every screen is drawn at.
const SIZES: [(u16, u16); 2] = [(80, 24), (160, 48)];

/// A console on its own store at a fixed path, so the paths it shows are the same every run.
struct Console {
    app: App,
    data: PathBuf,
}

impl Console {
    fn new(name: &str) -> Console {
        Console::with_store(name, |_| {})
    }

    /// A console opened on a store that `prepare` filled first.
    fn with_store(name: &str, prepare: impl FnOnce(&Path)) -> Console {
        let data = Path::new("/tmp").join(format!("orthotact-snapshot-{name}"));
        let _ = std::fs::remove_dir_all(&data);
        std::fs::create_dir_all(&data).unwrap();
        prepare(&data);
        let options = ConsoleOptions { config_dir: Some(data.join("config")), ..super::tests::options(&data) };
        let app = App::new(options).unwrap();
        Console { app, data }
    }

    fn press(&mut self, code: KeyCode) {
        for action in self.app.on_key(KeyEvent::new(code, KeyModifiers::NONE)) {
            self.app.update(action);
        }
    }

    fn typed(&mut self, text: &str) {
        for c in text.chars() {
            self.press(KeyCode::Char(c));
        }
    }

    /// The screen at both sizes, each as a snapshot named `<name>_<w>x<h>`. A trial run's folder
    /// and start are the wall clock's (the session screens' are the virtual clock's): their
    /// digits are masked, column for column, as are the classifier's measured latencies.
    fn assert_screens(&self, name: &str) {
        let mut settings = insta::Settings::clone_current();
        settings.add_filter(r"20\d\d-\d\d-\d\d", "YYYY-MM-DD");
        settings.add_filter(r"\d\d:\d\d:\d\d", "hh:mm:ss");
        // The classifier's decision latency is measured on the wall clock.
        settings.add_filter(r"p50 [\d.]+ [µm]?s · p99 [\d.]+ [µm]?s *", "p50 ‥ · p99 ‥ ");
        settings.bind(|| {
            for (w, h) in SIZES {
                insta::assert_snapshot!(format!("{name}_{w}x{h}"), drawn(&self.app, w, h));
            }
        });
    }
}

impl Drop for Console {
    fn drop(&mut self) {
        self.app.terminate("test end");
        let _ = std::fs::remove_dir_all(&self.data);
    }
}

/// What `App::draw` puts on a `w`×`h` terminal, a line per row, trailing blanks cut.
fn drawn(app: &App, w: u16, h: u16) -> String {
    let mut terminal = ratatui::Terminal::new(ratatui::backend::TestBackend::new(w, h)).unwrap();
    terminal.draw(|f| app.draw(f)).unwrap();
    let buffer = terminal.backend().buffer();
    let cells: Vec<&str> = buffer.content.iter().map(|c| c.symbol()).collect();
    cells.chunks(w as usize).map(|row| row.concat().trim_end().to_owned()).collect::<Vec<_>>().join("\n")
}

#[test]
fn the_home_screen_its_keys_and_its_forms() {
    let mut c = Console::new("home");
    c.assert_screens("home");
    c.press(KeyCode::Char('?'));
    c.assert_screens("home_keys");
    c.press(KeyCode::Esc);
    c.press(KeyCode::Char('a'));
    c.typed("qa7");
    c.assert_screens("home_enrol");
    c.press(KeyCode::Esc);
    c.press(KeyCode::Char('o'));
    c.assert_screens("home_operator");
}

#[test]
fn the_trials_home_its_settings_and_a_stored_run_replayed() {
    let mut c = Console::new("trials");
    c.press(KeyCode::Char('t'));
    c.assert_screens("trials_home");
    // A stored run of two episodes, made as the console makes one (ICP needs no trained network).
    let mut c = Console::with_store("trials-run", |data| {
        let request = crate::tactile::setup::RunRequest {
            method: "edge-icp".into(),
            episodes: 2,
            noise: 0.0,
            ..Default::default()
        };
        let run = crate::tactile::setup::open(crate::tactile::setup::Start::New(request), data, 2).unwrap();
        run.run(&crate::jobs::Progress::unwatched()).unwrap();
    });
    c.press(KeyCode::Char('t'));
    c.assert_screens("trials_home_with_a_run");
    // A completed run is replayed, not resumed: its episodes open in the monitor, one picked with
    // ↑/↓; leaving it returns to the run, still chosen.
    c.press(KeyCode::Tab);
    c.assert_screens("trials_stored_runs");
    c.press(KeyCode::Enter);
    let Some(t) = c.app.top_mut::<trials_home::TrialsHome>() else { panic!("left the trials") };
    t.hold_replay();
    let title = t.monitor.as_ref().expect("the replay's monitor").settle().title.clone();
    assert!(title.starts_with("replay of episode"), "{title}");
    c.assert_screens("trials_replay");
    c.press(KeyCode::Char('q'));
    let Some(t) = c.app.top::<trials_home::TrialsHome>() else { panic!("left the trials") };
    assert!(t.monitor.is_none() && !t.chosen_run_resumes());
    assert!(drawn(&c.app, 160, 48).contains("Enter replay"), "{}", drawn(&c.app, 160, 48));
}

#[test]
fn the_monitor_replays_a_tandem3d_and_a_geotact_episode() {
    use crate::tactile::{setup, task::Task};
    for (name, request) in [
        (
            "trials_replay_tandem3d",
            setup::RunRequest {
                task: Task::Tandem3d,
                method: "edge-icp".into(),
                episodes: 1,
                noise: 0.001,
                ..Default::default()
            },
        ),
        (
            "trials_replay_geotact",
            setup::RunRequest {
                task: Task::Geotact,
                method: "a2g".into(),
                bed: Some("tabletop".into()),
                episodes: 1,
                noise: 0.0,
                ..Default::default()
            },
        ),
    ] {
        let mut c = Console::with_store(name, |data| {
            let run = setup::open(setup::Start::New(request), data, 1).unwrap();
            run.run(&crate::jobs::Progress::unwatched()).unwrap();
        });
        c.press(KeyCode::Char('t'));
        c.press(KeyCode::Tab);
        c.press(KeyCode::Enter);
        let Some(t) = c.app.top_mut::<trials_home::TrialsHome>() else { panic!("left the trials") };
        t.hold_replay();
        let title = t.monitor.as_ref().expect("the replay's monitor").settle().title.clone();
        assert!(title.starts_with("replay of episode"), "{title}");
        c.assert_screens(name);
    }
}

/// Steps a session of `protocol` on the virtual clock, as the headless driver does (prompts
/// answered, jobs waited for so they take no session time), until `stop` says so.
fn session_until(data: &Path, protocol: &str, stop: impl Fn(&Engine) -> bool) -> Engine {
    let lib = Library::load(None).unwrap();
    let clock = Arc::new(VirtualClock::starting_at(1_797_000_000_000_000_000));
    let cfg = EngineConfig::from_library(&lib, protocol, "S1", "sim", data, clock.clone()).unwrap();
    let mut engine = Engine::start(cfg).unwrap();
    for _ in 0..200_000 {
        if stop(&engine) {
            return engine;
        }
        if matches!(engine.phase(), Phase::Prompt { .. } | Phase::NotStarted | Phase::Review { ok: true }) {
            engine.handle(EngineAction::Protocol(OperatorAction::Continue)).unwrap();
        }
        engine.wait_for_job();
        clock.advance(NANOS_PER_SEC / 100);
        engine.tick().unwrap();
    }
    panic!("the session never reached the phase asked for: {:?}", engine.phase());
}

#[test]
fn the_session_screens_collect_ask_note_training_practice_and_finished() {
    let mut c = Console::new("session");
    let show = show_session;
    let two_seconds_in = |e: &Engine| match e.phase() {
        Phase::Recording { cue_started, .. } => e.clock().now() >= *cue_started + 2 * NANOS_PER_SEC,
        _ => false,
    };
    let engine = session_until(&c.data, "quick-practice", two_seconds_in);
    show(&mut c, &engine, None, None);
    c.assert_screens("session_collect");
    show(&mut c, &engine, None, Some(views::Ask::Abort));
    c.assert_screens("session_ask_abort");
    show(&mut c, &engine, Some("subject yawns"), None);
    c.assert_screens("session_note");
    engine.finish().unwrap();

    let c = &mut Console::new("session-live");
    let training = |e: &Engine| e.job_pending();
    let engine = session_until(&c.data, "quick-practice", training);
    show(c, &engine, None, None);
    c.assert_screens("session_training");
    engine.finish().unwrap();

    let c = &mut Console::new("session-practice");
    let practising = |e: &Engine| match e.phase() {
        Phase::Live { cue_started, .. } => e.clock().now() >= *cue_started + 2 * NANOS_PER_SEC,
        _ => false,
    };
    let engine = session_until(&c.data, "quick-practice", practising);
    show(c, &engine, None, None);
    c.assert_screens("session_practice");
    let last = engine.snapshot();
    let meta = engine.finish().unwrap();
    let finished = runner::EngineThread::frozen(last, Some(Ok(meta)));
    c.app.screens = vec![Box::new(session::SessionScreen::new(finished))];
    c.assert_screens("session_finished");
}

/// The session screen over a frozen copy of `engine`'s view.
fn show_session(c: &mut Console, engine: &Engine, note: Option<&str>, ask: Option<views::Ask>) {
    c.app.screens = vec![Box::new(session::SessionScreen {
        engine: runner::EngineThread::frozen(engine.snapshot(), None),
        note: note.map(str::to_owned),
        ask,
        chosen: 1,
    })];
}

#[test]
fn the_emergency_stop_its_release_the_get_ready_and_the_training_review() {
    let c = &mut Console::new("session-stop");
    let two_seconds_in = |e: &Engine| match e.phase() {
        Phase::Recording { cue_started, .. } => e.clock().now() >= *cue_started + 2 * NANOS_PER_SEC,
        _ => false,
    };
    let mut engine = session_until(&c.data, "quick-practice", two_seconds_in);
    engine.handle(EngineAction::EmergencyStop).unwrap();
    engine.tick().unwrap();
    show_session(c, &engine, None, None);
    c.assert_screens("session_stopped");
    engine.handle(EngineAction::ReleaseEmergencyStop).unwrap();
    engine.tick().unwrap();
    show_session(c, &engine, None, None);
    c.assert_screens("session_paused");
    engine.handle(EngineAction::Protocol(OperatorAction::Resume)).unwrap();
    engine.tick().unwrap();
    show_session(c, &engine, None, None);
    c.assert_screens("session_get_ready");
    engine.finish().unwrap();

    let c = &mut Console::new("session-review");
    let engine = session_until(&c.data, "quick-practice", |e| matches!(e.phase(), Phase::Review { .. }));
    show_session(c, &engine, None, None);
    c.assert_screens("session_review");
    engine.finish().unwrap();
}

#[test]
fn the_device_check_ready_and_stopped() {
    let mut c = Console::new("check");
    c.app.update(Action::StartSession);
    c.assert_screens("device_check");
    c.app.update(Action::Engine(EngineAction::EmergencyStop));
    c.assert_screens("device_check_stopped");
}

#[test]
fn a_stored_session_listed_and_opened() {
    let mut c = Console::with_store("stored", |data| {
        let engine = session_until(data, "abbreviated", Engine::is_finished);
        engine.finish().unwrap();
    });
    for _ in 0..3 {
        c.press(KeyCode::Tab);
    }
    c.assert_screens("home_with_a_session");
    c.press(KeyCode::Enter);
    c.assert_screens("stored_session");
    c.press(KeyCode::Char('e'));
    c.assert_screens("stored_session_export");
    c.press(KeyCode::Esc);
    c.press(KeyCode::Char('l'));
    c.assert_screens("stored_session_events");
}
