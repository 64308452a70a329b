//! The trials monitor in the terminal: keys through the keymap's `[trials]` section, the
//! monitor engine ticking at 20 Hz, and `screens::trials` drawing its view.

use super::{Action, Keymap, Mode};
use crate::engine::EngineAction;
use crate::tactile::monitor::{Ended, Monitor, MonitorAction, MonitorSnapshot, TICK};
use crate::tactile::scene::Scene;
use crate::worker::Worker;
use anyhow::Result;
use crossterm::event::KeyEvent;
use orthotact_screens::KeyHint;
use orthotact_screens::trials::{self as view, TrialsView};

/// What a key does in the monitor; `None` for keys it ignores, `Some(None)` to quit.
pub fn monitor_action(keymap: &Keymap, key: KeyEvent) -> Option<Option<MonitorAction>> {
    monitor_action_of(keymap.action(Mode::Trials, key)?)
}

/// The monitor's meaning of an action; `None` for those it ignores, `Some(None)` to leave.
pub fn monitor_action_of(action: Action) -> Option<Option<MonitorAction>> {
    use MonitorAction as M;
    Some(Some(match action {
        Action::Quit => return Some(None),
        Action::TogglePause => M::TogglePause,
        Action::Step => M::Step,
        Action::Faster => M::Faster,
        Action::Slower => M::Slower,
        Action::Up => M::Up,
        Action::Down => M::Down,
        Action::Replay => M::Replay,
        Action::Back => M::Back,
        Action::Engine(EngineAction::EmergencyStop) => M::EmergencyStop,
        Action::Engine(EngineAction::ReleaseEmergencyStop) => M::ReleaseStop,
        _ => return None,
    }))
}

/// The monitor's help bar; `quit` names what its quit key does where it runs.
pub fn help(keymap: &Keymap, m: &MonitorSnapshot, quit: &str) -> Vec<KeyHint> {
    let hint = |action: Action, label: &str| keymap.hint(Mode::Trials, &action, label);
    let pause = if m.paused { "run" } else { "pause" };
    [
        if m.stopped {
            hint(Action::Engine(EngineAction::ReleaseEmergencyStop), "release stop")
        } else {
            // It stops the robot (the run waits); quitting is what ends the run.
            hint(Action::Engine(EngineAction::EmergencyStop), "STOP robot")
        },
        hint(Action::TogglePause, pause),
        hint(Action::Step, "step"),
        hint(Action::Slower, "slower"),
        hint(Action::Faster, "faster"),
        hint(Action::Replay, "replay"),
        hint(Action::Back, "live"),
        hint(Action::Quit, quit),
    ]
    .into_iter()
    .flatten()
    .collect()
}

/// The monitor's snapshot as the screen draws it.
pub fn trials_view(s: &MonitorSnapshot, help: Vec<KeyHint>) -> TrialsView {
    let scene = match &s.scene {
        Scene::Grid(g) => {
            let mut grid: Vec<view::GridCell> = g
                .cells
                .iter()
                .map(|c| match c {
                    crate::tactile::tandem::world::Cell::Unexplored => view::GridCell::Unexplored,
                    crate::tactile::tandem::world::Cell::Free => view::GridCell::Free,
                    crate::tactile::tandem::world::Cell::Contact => view::GridCell::Contact,
                })
                .collect();
            if let Some((i, j)) = g.finger
                && let Some(cell) = grid.get_mut(j * g.side + i)
            {
                *cell = view::GridCell::Finger;
            }
            view::Scene::Grid { grid, side: g.side, explored: g.explored }
        }
        Scene::Cloud(c) => view::Scene::Cloud(view::CloudView {
            contacts: c.contacts.clone(),
            tip: c.tip,
            top: c.top,
            half: c.half,
            height: c.height,
            explored: c.explored,
        }),
        Scene::Bin(b) => view::Scene::Bin(view::BinView {
            density: b.density.clone(),
            side: b.side,
            half: b.half,
            fingers: b.fingers,
            object: b.object,
            forces: b.forces.clone(),
            threshold: b.threshold,
            action: b.action.clone(),
            lifted: b.lifted,
        }),
    };
    TrialsView {
        method: s.method.clone(),
        noise: s.noise.clone(),
        title: s.title.clone(),
        scene,
        actions: s.actions,
        max_actions: s.max_actions,
        probabilities: s.probabilities.clone(),
        truth: s.truth,
        threshold: s.threshold,
        finished: s
            .finished
            .iter()
            .map(|r| view::FinishedEpisode {
                index: r.index,
                object: r.object.clone(),
                prediction: r.prediction.clone(),
                correct: r.correct,
                confident: r.confident,
                actions: r.actions,
                explored: r.explored,
            })
            .collect(),
        selected: s.selected,
        success: s.success,
        mean_actions: s.mean_actions,
        paused: s.paused,
        speed: s.speed,
        stopped: s.stopped,
        message: s.message.clone(),
        help,
    }
}

/// Opens the monitor on its worker thread (`open` runs there: its models stay there), ticking
/// at the monitor's rate.
pub fn start_worker(open: impl FnOnce() -> Result<Monitor> + Send + 'static) -> Result<Worker<Monitor>> {
    Worker::spawn("monitor", open, Some(TICK))
}

/// Runs the monitor until the operator quits (every episode done or not), a stopping signal
/// arrives or the terminal hangs up (raised again for the caller); the terminal is restored
/// either way. The monitor steps on its worker; the console's terminal loop only draws and
/// reads keys.
pub fn watch(
    open: impl FnOnce() -> Result<Monitor> + Send + 'static,
    keymap: &Keymap,
    interrupt: &crate::signals::Interrupt,
) -> Result<Ended> {
    let mut worker = start_worker(open)?;
    let drawn = super::terminal_loop(
        interrupt,
        &mut worker,
        |worker, terminal| {
            if let Some(e) = worker.error() {
                anyhow::bail!(e);
            }
            let snapshot = worker.snapshot();
            let view = trials_view(&snapshot, help(keymap, &snapshot, "quit, run kept"));
            terminal.draw(|f| orthotact_screens::trials::draw(f, f.area(), &view))?;
            Ok(true)
        },
        |worker, key| match monitor_action(keymap, key) {
            Some(Some(a)) => {
                worker.send(a);
                true
            }
            Some(None) => false,
            None => true,
        },
    );
    // The caller stores the run as stopped and exits as the signal says.
    if let Ok(Some(sig)) = drawn {
        interrupt.raise(sig);
    }
    // The run is stored as it is whatever ended the loop.
    let ended = worker.finish()??;
    drawn?;
    Ok(ended)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crossterm::event::{KeyCode, KeyModifiers};

    #[test]
    fn the_monitor_keys_come_from_the_keymap_and_space_stops_the_robot() {
        let km = Keymap::load(None).unwrap();
        let key = |c| KeyEvent::new(c, KeyModifiers::NONE);
        assert_eq!(monitor_action(&km, key(KeyCode::Char(' '))), Some(Some(MonitorAction::EmergencyStop)));
        assert_eq!(monitor_action(&km, key(KeyCode::F(1))), Some(Some(MonitorAction::EmergencyStop)));
        assert_eq!(monitor_action(&km, key(KeyCode::Char('s'))), Some(Some(MonitorAction::Step)));
        assert_eq!(monitor_action(&km, key(KeyCode::Enter)), Some(Some(MonitorAction::Replay)));
        assert_eq!(monitor_action(&km, key(KeyCode::Char('q'))), Some(None));
        assert_eq!(monitor_action(&km, key(KeyCode::Char('z'))), None);
        // A user keymap cannot take the stop away from the monitor.
        let err = Keymap::load(Some(("mine.toml", "[global]\nspace = \"pause\"\nf1 = \"pause\"\n"))).unwrap_err();
        assert!(err.to_string().contains("emergency-stop"), "{err}");
    }
}
