//! The trials monitor in the terminal: keys through the keymap's `[trials]` section, the
//! monitor engine ticking at 20 Hz, and `screens::trials` drawing its view.

use super::{Action, Keymap, Mode};
use crate::engine::EngineAction;
use crate::tactile::monitor::{Monitor, MonitorAction};
use anyhow::Result;
use crossterm::event::{self, Event, KeyEvent};
use orthotact_screens::KeyHint;
use std::time::Duration;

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
pub fn help(keymap: &Keymap, m: &Monitor, quit: &str) -> Vec<KeyHint> {
    let hint = |action: Action, label: &str| keymap.hint(Mode::Trials, &action, label);
    let pause = if m.paused { "run" } else { "pause" };
    [
        if m.stopped {
            hint(Action::Engine(EngineAction::ReleaseEmergencyStop), "release stop")
        } else {
            hint(Action::Engine(EngineAction::EmergencyStop), "STOP")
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

/// Runs the monitor until the operator quits (every episode done or not), a stopping signal
/// arrives or the terminal hangs up; the terminal is restored either way.
pub fn watch(mut monitor: Monitor, keymap: &Keymap, interrupt: &crate::signals::Interrupt) -> Result<Monitor> {
    let terminal_gone = crate::signals::HangUp::stdin();
    super::in_terminal(|terminal| {
        // crossterm may hold keys it has already read: then the next turn does not wait.
        let mut keys_pending = false;
        loop {
            if let Some(sig) = terminal_gone.or_signal(interrupt) {
                // The caller stores the run as stopped and exits as the signal says.
                if terminal_gone.hung_up() {
                    terminal_gone.silence();
                }
                interrupt.raise(sig);
                return Ok(());
            }
            monitor.tick()?;
            let view = monitor.view(help(keymap, &monitor, "quit"));
            if let Err(e) = terminal.draw(|f| orthotact_screens::trials::draw(f, f.area(), &view)) {
                if terminal_gone.hung_up() {
                    terminal_gone.silence();
                    interrupt.raise(crate::signals::SIGHUP);
                    return Ok(());
                }
                return Err(e.into());
            }
            let patience = if keys_pending { Duration::ZERO } else { Duration::from_millis(50) };
            let Some(wait) = terminal_gone.wait_for_input(patience) else {
                terminal_gone.silence();
                interrupt.raise(crate::signals::SIGHUP);
                return Ok(());
            };
            keys_pending = event::poll(wait)?;
            if keys_pending && let Event::Key(key) = event::read()? {
                match monitor_action(keymap, key) {
                    Some(Some(a)) => monitor.apply(a)?,
                    Some(None) => return Ok(()),
                    None => {}
                }
            }
        }
    })?;
    Ok(monitor)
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
