//! The screen of a running session: the engine on its thread, a note being typed, a question
//! before an action that loses or skips data; the collection, training and practice screens
//! draw from the engine's snapshot.

use super::runner::EngineThread;
use super::screen::{Ctx, Screen, ShutDown, Transition};
use super::views::{self, Ask};
use super::{Action, App, Mode};
use crate::engine::EngineAction;
use crate::protocol::{OperatorAction, Phase};
use crossterm::event::{KeyCode, KeyEvent};
use ratatui::Frame;
use ratatui::layout::Rect;

pub struct SessionScreen {
    pub engine: EngineThread,
    /// A note being typed.
    pub note: Option<String>,
    /// A question on screen before an action that loses or skips data.
    pub ask: Option<Ask>,
    /// The recording chosen at a training review (to look at, or record again).
    pub chosen: usize,
}

impl SessionScreen {
    pub fn new(engine: EngineThread) -> SessionScreen {
        SessionScreen { engine, note: None, ask: None, chosen: 0 }
    }
}

impl Screen for SessionScreen {
    fn mode(&self) -> Mode {
        if self.ask.is_some() {
            Mode::Confirm
        } else if self.engine.is_done() {
            Mode::Finished
        } else {
            Mode::Collect
        }
    }

    fn typing(&self) -> bool {
        self.note.is_some()
    }

    fn text_key(&mut self, key: KeyEvent) -> Vec<Action> {
        let SessionScreen { engine, note, .. } = self;
        let Some(text) = note else { return Vec::new() };
        match key.code {
            KeyCode::Enter => {
                let t = std::mem::take(text);
                engine.send(EngineAction::Protocol(OperatorAction::Note(t)));
                *note = None;
            }
            KeyCode::Esc => *note = None,
            KeyCode::Backspace => {
                text.pop();
            }
            // Space on an empty note is still the emergency stop (F1 always is).
            KeyCode::Char(' ') if text.is_empty() => return vec![Action::Engine(EngineAction::EmergencyStop)],
            KeyCode::Char(c) => text.push(c),
            _ => {}
        }
        Vec::new()
    }

    fn update(&mut self, action: Action, _: &Ctx) -> Transition {
        let SessionScreen { engine, note, ask, chosen } = self;
        let reviewed = engine.snapshot().and_then(|s| s.review).map(|r| r.recordings).unwrap_or_default();
        if let Some(at) = super::moved(*chosen, reviewed.len(), &action) {
            *chosen = at;
            return Transition::Stay;
        }
        match action {
            Action::RecordOneAgain => {
                if let Some(r) = reviewed.get(*chosen) {
                    engine.send(EngineAction::Protocol(OperatorAction::RecordOneAgain {
                        condition: r.condition,
                        k: r.k,
                    }));
                    *chosen = 0;
                }
            }
            Action::Quit => return Transition::Quit,
            Action::OpenNote => *note = Some(String::new()),
            Action::AskAbort => *ask = Some(Ask::Abort),
            Action::Confirm if ask.is_some() => {
                if let Some(a) = ask.take() {
                    engine.send(EngineAction::Protocol(a.action()));
                }
            }
            Action::Dismiss => *ask = None,
            Action::TogglePause => match engine.snapshot().map(|s| s.runner.phase) {
                Some(Phase::Paused { .. }) => engine.send(EngineAction::Protocol(OperatorAction::Resume)),
                // Pausing a recording sets its attempt aside: said, and asked, first.
                Some(Phase::Recording { .. }) => *ask = Some(Ask::Pause),
                _ => engine.send(EngineAction::Protocol(OperatorAction::Pause)),
            },
            // Redoing or skipping a recording loses what it holds: asked first (one key).
            Action::Engine(EngineAction::Protocol(op @ (OperatorAction::Redo | OperatorAction::Skip))) => {
                match Ask::before(&op, engine.snapshot().map(|s| s.runner.phase).as_ref()) {
                    Some(question) => *ask = Some(question),
                    None => engine.send(EngineAction::Protocol(op)),
                }
            }
            Action::Engine(a) => engine.send(a),
            Action::Back if engine.is_done() => {
                return Transition::Back { message: Some(engine.outcome_message()), refresh: true };
            }
            _ => {}
        }
        Transition::Stay
    }

    fn draw(&self, frame: &mut Frame, area: Rect, app: &App) {
        let SessionScreen { engine, note, ask, chosen } = self;
        let view = views::collect(app, engine, note.as_deref(), *ask);
        // Dialogs (note, abort) and the end of the session keep the collection screen.
        let plain = note.is_none() && ask.is_none() && !engine.is_done();
        match engine.snapshot() {
            Some(snap) if plain && snap.live.is_some() => {
                orthotact_screens::practice::draw(frame, area, &views::practice(&snap, view))
            }
            Some(snap) if plain && matches!(snap.runner.phase, Phase::Job { .. } | Phase::Review { .. }) => {
                orthotact_screens::training::draw(frame, area, &views::training(&snap, view, *chosen))
            }
            _ => orthotact_screens::collect::draw(frame, area, &view),
        }
    }

    fn shut_down(&mut self, why: ShutDown) {
        match why {
            // Quitting mid-session aborts it with everything saved.
            ShutDown::Quit if !self.engine.is_done() => {
                self.engine.send(EngineAction::Protocol(OperatorAction::Abort));
                self.engine.wait();
            }
            ShutDown::Quit => {}
            ShutDown::Signal(signal) => {
                self.engine.send(EngineAction::Terminate { signal: signal.into() });
                self.engine.wait();
            }
        }
    }

    fn as_any(&self) -> &dyn std::any::Any {
        self
    }

    fn as_any_mut(&mut self) -> &mut dyn std::any::Any {
        self
    }
}
